//! Outputs: CSV and JSON writers that never leave a half-written file (they write to a
//! temporary name in the same folder and rename), the run's files, and model files.

use nanotele_core::environment::force_modification::ForceModification;
use nanotele_core::physics::tip_sample::ContactRegime;
use nanotele_core::scenario::Scenario;
use nanotele_core::sim::{Run, Summary};
use nanotele_core::surrogate::model_file::ModelFile;
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Errors while writing outputs.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// File system error.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// Underlying error.
        source: std::io::Error,
    },
    /// CSV or JSON encoding error.
    #[error("cannot encode {path}: {detail}")]
    Encode {
        /// The file.
        path: String,
        /// What failed.
        detail: String,
    },
}

/// Write `path` atomically: `fill` writes into a temporary file next to it, which is renamed
/// over `path` only when `fill` succeeded.
pub fn write_atomic(
    path: &Path,
    fill: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> Result<(), String>,
) -> Result<(), OutputError> {
    let io = |source| OutputError::Io {
        path: path.display().to_string(),
        source,
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    let tmp: PathBuf = path.with_file_name(format!(".{name}.partial"));
    let file = std::fs::File::create(&tmp).map_err(io)?;
    let mut w = std::io::BufWriter::new(file);
    let result = fill(&mut w).and_then(|_| w.flush().map_err(|e| e.to_string()));
    drop(w);
    match result {
        Ok(()) => std::fs::rename(&tmp, path).map_err(io),
        Err(detail) => {
            let _ = std::fs::remove_file(&tmp);
            Err(OutputError::Encode {
                path: path.display().to_string(),
                detail,
            })
        }
    }
}

/// Write rows as CSV (header from the field names).
pub fn write_csv<T: Serialize>(path: &Path, rows: &[T]) -> Result<(), OutputError> {
    write_atomic(path, |w| {
        let mut c = csv::Writer::from_writer(w);
        for r in rows {
            c.serialize(r).map_err(|e| e.to_string())?;
        }
        c.flush().map_err(|e| e.to_string())
    })
}

/// Write a value as pretty JSON.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), OutputError> {
    write_atomic(path, |w| {
        serde_json::to_writer_pretty(&mut *w, value).map_err(|e| e.to_string())?;
        w.write_all(b"\n").map_err(|e| e.to_string())
    })
}

/// The content of `summary.json` for a run.
#[derive(Debug, Serialize)]
pub struct RunSummaryFile<'a> {
    /// Crate version that wrote it.
    pub version: &'a str,
    /// Scalar results.
    #[serde(flatten)]
    pub summary: &'a Summary,
    /// Force modification gains derived from the scenario (eq. 6-7).
    pub force_modification: ForceModification,
    /// The contact law, Tabor's parameter and the regime note.
    pub contact: ContactRegime,
    /// The resolved scenario (every parameter).
    pub scenario: &'a Scenario,
}

/// Write `timeseries.csv` and `summary.json` of a run into `dir` (created if missing).
pub fn write_run(dir: &Path, run: &Run, scenario: &Scenario) -> Result<(), OutputError> {
    std::fs::create_dir_all(dir).map_err(|source| OutputError::Io {
        path: dir.display().to_string(),
        source,
    })?;
    write_csv(&dir.join("timeseries.csv"), &run.rows)?;
    write_json(
        &dir.join("summary.json"),
        &RunSummaryFile {
            version: env!("CARGO_PKG_VERSION"),
            summary: &run.summary,
            force_modification: ForceModification::new(scenario),
            contact: ContactRegime::of(&scenario.tip_sample),
            scenario,
        },
    )
}

/// Write model file `path` atomically (temporary file in the same folder, flushed, renamed),
/// so a reader never sees a partial model.
pub fn save_model(model: &ModelFile, path: &Path) -> Result<(), OutputError> {
    write_atomic(path, |w| {
        w.write_all(model.to_json().as_bytes())
            .and_then(|()| w.write_all(b"\n"))
            .map_err(|e| e.to_string())
    })
}
