//! The training dataset of the neural surrogate: `DIR/data.csv` (one row per loop sample of
//! every run) and `DIR/metadata.json` (format, version, seed, design of experiments, runs and
//! their parameters, the split of whole runs, units, the resolved scenario, and the SHA-256 of
//! `data.csv`). Written by [`crate::experiment::collect`], read and checked here.
//!
//! Loading checks, in this order, each failure a one-line [`DatasetError`]: `metadata.json`
//! readable, JSON, format and version, schema; `data.csv` not empty, every required column
//! present, every row complete (a cut-off last line is reported with its line number), every
//! value a finite number (NaN rows are refused), phases and materials known, runs listed in the
//! metadata with the number of rows it gives (a file cut at a line boundary is caught here),
//! then the checksum (when the metadata has one; a researcher's own data may leave it out).

use nanotele_core::scenario::Scenario;
use nanotele_core::sim::task::Phase;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Format name in `metadata.json`.
pub const FORMAT: &str = "nanotele-dataset";
/// Version of the format this crate writes and reads.
pub const VERSION: u32 = 1;

/// The columns of `data.csv`, in order, with unit and meaning.
pub const COLUMNS: [(&str, &str, &str); 11] = [
    ("run", "-", "run id (metadata.json runs[].id)"),
    (
        "material",
        "-",
        "sample material name (metadata.json materials[].name)",
    ),
    ("time_s", "s", "sample time t_k from the start of the run"),
    (
        "phase",
        "-",
        "task phase: approach, indent, dwell, retract, hold",
    ),
    (
        "position_m",
        "m",
        "encoder reading of the device position (master side; the environment's input, alpha_p times it is the slave command) [network input]",
    ),
    (
        "velocity_m_per_s",
        "m/s",
        "device velocity from the high-gain observer on the encoder [network input]",
    ),
    (
        "acceleration_m_per_s2",
        "m/s^2",
        "device acceleration from the high-gain observer, (alpha2 / eps^2)(y - x_hat)",
    ),
    (
        "rendered_force_n",
        "N",
        "force of the environment on the device along +x (positive toward the sample) [network target]",
    ),
    (
        "tip_surface_distance_m",
        "m",
        "h - a0 at the end of the sample (negative = penetration) [for the evaluation phases]",
    ),
    (
        "tip_force_n",
        "N",
        "tip force F_e, positive repulsive [for the evaluation phases]",
    ),
    (
        "master_velocity_m_per_s",
        "m/s",
        "true device velocity (simulation; reference only, not seen by the network)",
    ),
];

fn complete_by_default() -> bool {
    true
}

/// A sample material.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Name as written in `data.csv` and given to `--material`, e.g. `10GPa`.
    pub name: String,
    /// Young's modulus [Pa].
    pub youngs_modulus_pa: f64,
}

impl Material {
    /// The material of Young's modulus `e` [Pa], named by it in GPa (`10GPa`, `1GPa`,
    /// `12GPa`, `0.5GPa`).
    pub fn of_modulus(e: f64) -> Self {
        let gpa = (e / 1e9 * 1e6).round() / 1e6;
        Self {
            name: format!("{gpa}GPa"),
            youngs_modulus_pa: e,
        }
    }
}

/// A column of `data.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Column {
    /// Header name.
    pub name: String,
    /// SI unit ("-" for none).
    pub unit: String,
    /// Meaning.
    pub description: String,
}

/// Which set a run belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Split {
    /// Fitted on.
    Training,
    /// Early stopping (trainlm's validation stop).
    Validation,
    /// Held out: only `eval` looks at it.
    Test,
}

/// One recorded run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunMeta {
    /// Run id (the `run` column).
    pub id: u32,
    /// Material name.
    pub material: String,
    /// Index of the run's point in the design (the same points for every material).
    pub design_point: u32,
    /// Target penetration depth [m].
    pub target_depth_m: f64,
    /// Factor on the task's speeds [-].
    pub speed_factor: f64,
    /// Intended approach speed [m/s].
    pub approach_speed_m_per_s: f64,
    /// Intended indent speed [m/s].
    pub indent_speed_m_per_s: f64,
    /// Intended retract speed [m/s].
    pub retract_speed_m_per_s: f64,
    /// Time simulated before the cut [s].
    pub simulated_s: f64,
    /// Rows of this run in `data.csv`.
    pub samples: usize,
    /// Largest penetration reached [m].
    pub max_penetration_m: f64,
    /// Whether the operator got back to the start (task phase hold) within the run.
    pub reached_hold: bool,
    /// The set the run belongs to.
    pub split: Split,
}

/// The design of experiments, as recorded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Design {
    /// How the points were drawn.
    pub method: String,
    /// Points per material.
    pub points: u32,
    /// Depth range [m].
    pub depth_range_m: (f64, f64),
    /// Speed factor range [-] (sampled uniformly in its logarithm).
    pub speed_factor_range: (f64, f64),
}

/// How whole runs were split.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SplitRule {
    /// Fraction of each material's runs for validation.
    pub validation_fraction: f64,
    /// Fraction of each material's runs for the test.
    pub test_fraction: f64,
    /// The rule in words.
    pub rule: String,
    /// Run ids of each set.
    pub training: Vec<u32>,
    /// Run ids for validation.
    pub validation: Vec<u32>,
    /// Run ids for the test.
    pub test: Vec<u32>,
}

impl SplitRule {
    /// The rule with the run ids of each set read off `runs`.
    pub fn of_runs(
        validation_fraction: f64,
        test_fraction: f64,
        rule: &str,
        runs: &[RunMeta],
    ) -> Self {
        let ids = |which: Split| -> Vec<u32> {
            runs.iter()
                .filter(|r| r.split == which)
                .map(|r| r.id)
                .collect()
        };
        Self {
            validation_fraction,
            test_fraction,
            rule: rule.to_string(),
            training: ids(Split::Training),
            validation: ids(Split::Validation),
            test: ids(Split::Test),
        }
    }
}

/// [`COLUMNS`] as the metadata's column list.
pub fn column_list() -> Vec<Column> {
    COLUMNS
        .iter()
        .map(|(name, unit, d)| Column {
            name: name.to_string(),
            unit: unit.to_string(),
            description: d.to_string(),
        })
        .collect()
}

/// The content of `metadata.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Metadata {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`VERSION`].
    pub version: u32,
    /// Version of the crate that recorded it.
    pub crate_version: String,
    /// False when the recording was interrupted (a signal): the runs listed are the ones that
    /// finished, not the whole design. Absent in older files: true.
    #[serde(default = "complete_by_default")]
    pub complete: bool,
    /// Seed of the design and the split.
    pub seed: u64,
    /// The design of experiments.
    pub design: Design,
    /// The materials, in order.
    pub materials: Vec<Material>,
    /// The columns of `data.csv` with units.
    pub columns: Vec<Column>,
    /// The runs, in file order.
    pub runs: Vec<RunMeta>,
    /// The split of whole runs.
    pub split: SplitRule,
    /// `sha256:<hex>` of `data.csv` as written (optional for hand-made datasets).
    pub data_sha256: Option<String>,
    /// The resolved scenario of the recording (before the per-run changes of material,
    /// depth, speeds and duration).
    pub scenario: Scenario,
}

impl Metadata {
    /// The unit of a column, if listed.
    pub fn unit_of(&self, column: &str) -> Option<&str> {
        self.columns
            .iter()
            .find(|c| c.name == column)
            .map(|c| c.unit.as_str())
    }

    /// The material called `name`.
    pub fn material(&self, name: &str) -> Option<&Material> {
        self.materials.iter().find(|m| m.name == name)
    }

    /// Names of the materials, comma separated.
    pub fn material_names(&self) -> String {
        let v: Vec<&str> = self.materials.iter().map(|m| m.name.as_str()).collect();
        v.join(", ")
    }

    /// Ids of the runs of `material` in set `split`, in file order.
    pub fn runs_in(&self, material: &str, split: Split) -> Vec<u32> {
        self.runs
            .iter()
            .filter(|r| r.material == material && r.split == split)
            .map(|r| r.id)
            .collect()
    }
}

/// `sha256:<hex>` of some bytes.
pub fn sha256(bytes: &[u8]) -> String {
    let d = Sha256::digest(bytes);
    let mut s = String::with_capacity(71);
    s.push_str("sha256:");
    for b in d.iter() {
        s.push_str(&format!("{b:02x}"));
    }
    s
}

/// Errors reading or checking a dataset: one line each, naming the file and what is wrong.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// A file could not be read.
    #[error("cannot read {path}: {error}")]
    Io {
        /// The file.
        path: String,
        /// The system error.
        error: std::io::Error,
    },
    /// `metadata.json` is not valid.
    #[error("{path}: {detail}")]
    Metadata {
        /// The file.
        path: String,
        /// What is wrong.
        detail: String,
    },
    /// `data.csv` has no header or no row.
    #[error("{path} is empty ({detail}); a header line and at least one data row are needed")]
    Empty {
        /// The file.
        path: String,
        /// "no header" or "no data row".
        detail: &'static str,
    },
    /// A required column is missing.
    #[error("{path} has no column `{column}`; the header has: {found}")]
    MissingColumn {
        /// The file.
        path: String,
        /// The missing column.
        column: String,
        /// The columns present.
        found: String,
    },
    /// A row with the wrong number of fields (typically a cut-off file).
    #[error(
        "{path} line {line}: {found} fields, the header has {expected} (the file is truncated or damaged)"
    )]
    RowLength {
        /// The file.
        path: String,
        /// Line number (1-based, header = 1).
        line: u64,
        /// Fields in the header.
        expected: usize,
        /// Fields in this row.
        found: usize,
    },
    /// A value that is not a finite number, or an unknown name.
    #[error("{path} line {line}, column {column}: {value:?} {problem}")]
    Value {
        /// The file.
        path: String,
        /// Line number (1-based, header = 1).
        line: u64,
        /// Column name.
        column: String,
        /// The text found.
        value: String,
        /// What is allowed.
        problem: String,
    },
    /// Rows and metadata disagree.
    #[error("{path}: {detail}")]
    Inconsistent {
        /// The file.
        path: String,
        /// What disagrees.
        detail: String,
    },
    /// Other CSV error.
    #[error("{path}: {detail}")]
    Csv {
        /// The file.
        path: String,
        /// What the parser said.
        detail: String,
    },
}

/// A loaded, checked dataset (column-oriented).
#[derive(Debug, Clone)]
pub struct Dataset {
    /// Folder it was read from.
    pub dir: PathBuf,
    /// The metadata.
    pub metadata: Metadata,
    /// Run id of each row.
    pub run: Vec<u32>,
    /// Material index (into `metadata.materials`) of each row.
    pub material: Vec<usize>,
    /// Task phase of each row.
    pub phase: Vec<Phase>,
    numeric: HashMap<String, Vec<f64>>,
    header: Vec<String>,
}

/// The task phase of a name as written by `Phase::name`.
pub fn phase_of_name(s: &str) -> Option<Phase> {
    [
        Phase::Approach,
        Phase::Indent,
        Phase::Dwell,
        Phase::Retract,
        Phase::Hold,
    ]
    .into_iter()
    .find(|p| p.name() == s)
}

impl Dataset {
    /// Read `dir/metadata.json` and `dir/data.csv` and check them (module doc).
    pub fn load(dir: &Path) -> Result<Self, DatasetError> {
        let metadata = read_metadata(&dir.join("metadata.json"))?;
        let path = dir.join("data.csv");
        let p = path.display().to_string();
        let bytes = std::fs::read(&path).map_err(|error| DatasetError::Io {
            path: p.clone(),
            error,
        })?;
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(true)
            .from_reader(bytes.as_slice());
        let header: Vec<String> = match rdr.headers() {
            Ok(h) => h.iter().map(str::to_string).collect(),
            Err(e) => {
                return Err(DatasetError::Csv {
                    path: p,
                    detail: e.to_string(),
                });
            }
        };
        if header.is_empty() || (header.len() == 1 && header[0].is_empty()) {
            return Err(DatasetError::Empty {
                path: p,
                detail: "no header",
            });
        }
        let index = |name: &str| header.iter().position(|h| h == name);
        let mut idx = Vec::with_capacity(COLUMNS.len());
        for (name, _, _) in COLUMNS {
            match index(name) {
                Some(i) => idx.push(i),
                None if name == "master_velocity_m_per_s" => idx.push(usize::MAX),
                None => {
                    return Err(DatasetError::MissingColumn {
                        path: p,
                        column: name.to_string(),
                        found: crate::table::shown(&header.join(", ")),
                    });
                }
            }
        }
        let numeric_names: Vec<(usize, &str)> = header
            .iter()
            .enumerate()
            .filter(|(_, h)| !matches!(h.as_str(), "run" | "material" | "phase"))
            .map(|(i, h)| (i, h.as_str()))
            .collect();
        let mut numeric: Vec<Vec<f64>> = vec![Vec::new(); numeric_names.len()];
        let (mut run, mut material, mut phase) = (Vec::new(), Vec::new(), Vec::new());
        let material_index: HashMap<&str, usize> = metadata
            .materials
            .iter()
            .enumerate()
            .map(|(i, m)| (m.name.as_str(), i))
            .collect();
        let mut record = csv::StringRecord::new();
        loop {
            match rdr.read_record(&mut record) {
                Ok(false) => break,
                Ok(true) => {}
                Err(e) => {
                    return Err(match e.kind() {
                        csv::ErrorKind::UnequalLengths {
                            pos,
                            expected_len,
                            len,
                        } => DatasetError::RowLength {
                            path: p,
                            line: pos.as_ref().map_or(0, |p| p.line()),
                            expected: *expected_len as usize,
                            found: *len as usize,
                        },
                        _ => DatasetError::Csv {
                            path: p,
                            detail: e.to_string(),
                        },
                    });
                }
            }
            let line = record.position().map_or(0, |q| q.line());
            let bad = |column: &str, value: &str, problem: &str| DatasetError::Value {
                path: p.clone(),
                line,
                column: column.to_string(),
                value: crate::table::shown(value),
                problem: problem.to_string(),
            };
            let r = &record[idx[0]];
            run.push(
                r.parse::<u32>()
                    .map_err(|_| bad("run", r, "is not a run id (an integer >= 0)"))?,
            );
            let m = &record[idx[1]];
            material.push(*material_index.get(m).ok_or_else(|| {
                bad(
                    "material",
                    m,
                    &format!(
                        "is not a material of metadata.json ({})",
                        metadata.material_names()
                    ),
                )
            })?);
            let ph = &record[idx[3]];
            phase.push(phase_of_name(ph).ok_or_else(|| {
                bad(
                    "phase",
                    ph,
                    "is not a task phase (approach, indent, dwell, retract, hold)",
                )
            })?);
            for (col, &(i, name)) in numeric.iter_mut().zip(&numeric_names) {
                let text = &record[i];
                let v: f64 = text
                    .trim()
                    .parse()
                    .map_err(|_| bad(name, text, "is not a number"))?;
                if !crate::table::within_magnitude(v) {
                    return Err(bad(
                        name,
                        text,
                        "is not a finite number of magnitude at most 1e100; every value must be",
                    ));
                }
                col.push(v);
            }
        }
        if run.is_empty() {
            return Err(DatasetError::Empty {
                path: p,
                detail: "no data row",
            });
        }
        // rows against the metadata
        let mut counts: HashMap<u32, usize> = HashMap::new();
        for r in &run {
            *counts.entry(*r).or_default() += 1;
        }
        for (id, n) in &counts {
            if !metadata.runs.iter().any(|r| r.id == *id) {
                return Err(DatasetError::Inconsistent {
                    path: p,
                    detail: format!("run {id} ({n} rows) is not listed in metadata.json"),
                });
            }
        }
        for r in &metadata.runs {
            let n = counts.get(&r.id).copied().unwrap_or(0);
            if n != r.samples {
                return Err(DatasetError::Inconsistent {
                    path: p,
                    detail: format!(
                        "run {} has {n} rows, metadata.json lists {} (data.csv truncated or edited?)",
                        r.id, r.samples
                    ),
                });
            }
        }
        for (k, (&id, &m)) in run.iter().zip(&material).enumerate() {
            let meta = metadata.runs.iter().find(|r| r.id == id);
            if meta.is_some_and(|r| r.material != metadata.materials[m].name) {
                return Err(DatasetError::Inconsistent {
                    path: p,
                    detail: format!(
                        "line {}: run {id} is of material {} in metadata.json, not {}",
                        k + 2,
                        meta.map_or("", |r| r.material.as_str()),
                        metadata.materials[m].name
                    ),
                });
            }
        }
        if let Some(expected) = &metadata.data_sha256 {
            let found = sha256(&bytes);
            if &found != expected {
                return Err(DatasetError::Inconsistent {
                    path: p,
                    detail: format!(
                        "content hashes to {found}, metadata.json says {expected} (the file was changed; re-run collect, or remove data_sha256 from metadata.json for data edited on purpose)"
                    ),
                });
            }
        }
        let numeric = numeric_names
            .iter()
            .map(|(_, n)| n.to_string())
            .zip(numeric)
            .collect();
        Ok(Self {
            dir: dir.to_path_buf(),
            metadata,
            run,
            material,
            phase,
            numeric,
            header,
        })
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.run.len()
    }

    /// True if there is no row (never for a loaded dataset).
    pub fn is_empty(&self) -> bool {
        self.run.is_empty()
    }

    /// The header of `data.csv`.
    pub fn header(&self) -> &[String] {
        &self.header
    }

    /// A numeric column by name.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.numeric.get(name).map(Vec::as_slice)
    }

    /// A numeric column that [`Dataset::load`] guarantees (one of [`COLUMNS`] other than
    /// run, material, phase).
    pub fn required(&self, name: &str) -> &[f64] {
        self.column(name).unwrap_or(&[])
    }

    /// Row indices of the runs `ids`, in file order.
    pub fn rows_of(&self, ids: &[u32]) -> Vec<usize> {
        (0..self.len())
            .filter(|&k| ids.contains(&self.run[k]))
            .collect()
    }
}

fn read_metadata(path: &Path) -> Result<Metadata, DatasetError> {
    let p = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|error| DatasetError::Io {
        path: p.clone(),
        error,
    })?;
    let bad = |detail: String| DatasetError::Metadata {
        path: p.clone(),
        detail,
    };
    let value: serde_json::Value = serde_json::from_str(&text).map_err(|e| {
        if e.is_eof() {
            bad(format!(
                "JSON ends early at line {}, column {} (truncated file)",
                e.line(),
                e.column()
            ))
        } else {
            bad(format!("not valid JSON: {e}"))
        }
    })?;
    let format = value.get("format").and_then(|f| f.as_str());
    if format != Some(FORMAT) {
        return Err(bad(format!(
            "format is {}; only {FORMAT:?} is read",
            value
                .get("format")
                .map_or("(missing)".to_string(), |f| f.to_string())
        )));
    }
    let version = value.get("version");
    if version.and_then(|v| v.as_u64()) != Some(u64::from(VERSION)) {
        return Err(bad(format!(
            "version is {}; only version {VERSION} is supported",
            version.map_or("(missing)".to_string(), |v| v.to_string())
        )));
    }
    let m: Metadata = serde_path_to_error::deserialize(value).map_err(|e| {
        let inner = e.inner().to_string();
        bad(format!(
            "field {} is invalid: {}",
            e.path(),
            inner.lines().next().unwrap_or("")
        ))
    })?;
    m.scenario
        .validate()
        .map_err(|e| bad(format!("scenario: {e}")))?;
    Ok(m)
}
