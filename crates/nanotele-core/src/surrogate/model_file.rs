//! Versioned JSON file of a trained surrogate (the network MATLAB would keep as a `network`
//! object after `train`, paper section 4.2.1, with what is needed to trust it later).
//!
//! The file holds: format name and version, the input and output channels (name, unit and
//! the `mapminmax` range), the layer sizes `[inputs, hidden..., 1]`, the activations, the
//! flat weights (layout in [`crate::surrogate::mlp`]), training metadata, and a checksum
//! `sha256:<hex>` over the canonical form of everything else ([`checksum_of`]: compact JSON
//! with an empty checksum, object members sorted by key, numbers in shortest round-trip
//! form). The checksum is over content, not bytes: reformatting the file or reordering its
//! members does not break it, changing any value does.
//!
//! Loading checks, in this order: JSON syntax (a cut-off file is reported as truncated),
//! format name, version, weights all finite numbers (JSON writers put NaN as `null`), the
//! schema, layer sizes against channels and weight count, ranges, then the checksum.
//! [`ModelFile::save`] writes a temporary file in the target folder and renames it, so the
//! target is never half written.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::lm::StopReason;
use super::mlp::{Layout, Mlp, MlpError};
use super::norm::{MinMaxScaler, NormError, Normaliser, Range};
use super::train::TrainOutcome;

/// Format name written in every file.
pub const FORMAT: &str = "nanotele-surrogate-mlp";
/// Version of the format this crate writes and reads.
pub const VERSION: u32 = 1;
/// Hidden activation written (MATLAB name).
pub const HIDDEN_ACTIVATION: &str = "tansig";
/// Output activation written (MATLAB name).
pub const OUTPUT_ACTIVATION: &str = "purelin";

/// Errors reading, checking or writing a model file.
#[derive(Debug, thiserror::Error)]
pub enum ModelFileError {
    /// The file could not be read or written.
    #[error("cannot {action} {path}: {source}")]
    Io {
        /// "read", "write" or "rename".
        action: &'static str,
        /// File concerned.
        path: PathBuf,
        /// The system error.
        #[source]
        source: std::io::Error,
    },
    /// The JSON stops before the document is complete.
    #[error(
        "model file is truncated (JSON ends early at line {line}, column {column}); a complete JSON document is needed"
    )]
    Truncated {
        /// Line where the text ends.
        line: usize,
        /// Column where the text ends.
        column: usize,
    },
    /// The text is not JSON.
    #[error("model file is not valid JSON at line {line}, column {column}: {message}")]
    Syntax {
        /// Line of the error.
        line: usize,
        /// Column of the error.
        column: usize,
        /// What the parser said.
        message: String,
    },
    /// Not a file of this format.
    #[error("model file format is {found:?}; only {FORMAT:?} is read")]
    WrongFormat {
        /// The `format` field found (or "(missing)").
        found: String,
    },
    /// A version this crate does not read.
    #[error("model file version is {found}; only version {VERSION} is supported")]
    UnsupportedVersion {
        /// The `version` field found (as text).
        found: String,
    },
    /// A weight that is not a finite number of magnitude at most [`MAX_MAGNITUDE`].
    #[error("weight {index} is {found}; weights must be finite numbers of magnitude at most 1e100")]
    NonFiniteWeight {
        /// Index in `weights`.
        index: usize,
        /// What stands there (e.g. `null`, as JSON writers encode NaN).
        found: String,
    },
    /// A field missing, unknown or of the wrong type.
    #[error("model file field {path} is invalid: {message}")]
    Schema {
        /// Path of the field, e.g. `inputs[0].unit`.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// Layer sizes that do not describe a supported network.
    #[error("layers {layers:?} are invalid: {reason}")]
    Layers {
        /// Layer sizes found.
        layers: Vec<usize>,
        /// What is wrong and what is allowed.
        reason: String,
    },
    /// Weight count that does not match the layers.
    #[error("model file has {found} weights; layers {layers:?} need exactly {expected}")]
    WeightCount {
        /// Layer sizes.
        layers: Vec<usize>,
        /// Weights needed.
        expected: usize,
        /// Weights found.
        found: usize,
    },
    /// An activation other than the ones this crate implements.
    #[error("{which} activation is {found:?}; only {expected:?} is supported")]
    Activation {
        /// "hidden" or "output".
        which: &'static str,
        /// Name found.
        found: String,
        /// Name supported.
        expected: &'static str,
    },
    /// A channel with an invalid range.
    #[error("channel {channel:?}: {source}")]
    Range {
        /// Channel name.
        channel: String,
        /// What is wrong.
        #[source]
        source: NormError,
    },
    /// Channel descriptions that do not match the network.
    #[error("{found} input channels described; the network has {expected} inputs")]
    ChannelCount {
        /// Inputs of the network.
        expected: usize,
        /// Channels given.
        found: usize,
    },
    /// The content does not hash to the stored checksum.
    #[error(
        "checksum mismatch: file says {stored}, content hashes to {computed}; the file was altered or corrupted"
    )]
    Checksum {
        /// Checksum stored in the file.
        stored: String,
        /// Checksum of the content.
        computed: String,
    },
}

/// The checksum of a model file's JSON `value`: `sha256:` and the hex SHA-256 of its
/// canonical text, i.e. compact JSON with the `checksum` member emptied, the members of
/// every object sorted by key, and numbers in serde_json's shortest round-trip form.
pub fn checksum_of(value: &serde_json::Value) -> String {
    let mut text = String::new();
    let mut v = value.clone();
    if let Some(c) = v.get_mut("checksum") {
        *c = serde_json::Value::String(String::new());
    }
    canonical(&v, &mut text);
    let digest = Sha256::digest(text.as_bytes());
    let mut hex = String::with_capacity(7 + 64);
    hex.push_str("sha256:");
    for b in digest.iter() {
        hex.push_str(&format!("{b:02x}"));
    }
    hex
}

fn canonical(v: &serde_json::Value, out: &mut String) {
    use serde_json::Value;
    match v {
        Value::Array(items) => {
            out.push('[');
            for (k, item) in items.iter().enumerate() {
                if k > 0 {
                    out.push(',');
                }
                canonical(item, out);
            }
            out.push(']');
        }
        Value::Object(map) => {
            let mut keys: Vec<&String> = map.keys().collect();
            keys.sort();
            out.push('{');
            for (k, key) in keys.into_iter().enumerate() {
                if k > 0 {
                    out.push(',');
                }
                out.push_str(&Value::String(key.clone()).to_string());
                out.push(':');
                canonical(&map[key], out);
            }
            out.push('}');
        }
        scalar => out.push_str(&scalar.to_string()),
    }
}

/// Name and unit of a network input or output, given by the caller.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Quantity {
    /// Name, e.g. "x_m1".
    pub name: String,
    /// SI unit, e.g. "m".
    pub unit: String,
}

impl Quantity {
    /// A quantity from name and unit.
    pub fn new(name: impl Into<String>, unit: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            unit: unit.into(),
        }
    }
}

/// An input or output as stored: name, unit and `mapminmax` range.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Channel {
    /// Name.
    pub name: String,
    /// SI unit.
    pub unit: String,
    /// Smallest value in the training data (maps to -1).
    pub min: f64,
    /// Largest value in the training data (maps to +1).
    pub max: f64,
}

/// How the network was obtained.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainingMeta {
    /// Identifier of the dataset, chosen by the caller (e.g. a digest of the recordings).
    pub dataset_id: String,
    /// Seed of the kept run's initialisation (`None`: warm start).
    pub seed: Option<u64>,
    /// Number of runs (restarts) trained.
    pub restarts: usize,
    /// Epochs of the kept run.
    pub epochs: usize,
    /// Epoch of the kept parameters.
    pub best_epoch: usize,
    /// Why the kept run stopped.
    pub stop_reason: StopReason,
    /// Training mse, normalised units.
    pub train_mse: f64,
    /// Validation mse, normalised units.
    pub validation_mse: Option<f64>,
    /// Training RMS error, output's physical unit.
    pub train_rmse: f64,
    /// Validation RMS error, output's physical unit.
    pub validation_rmse: Option<f64>,
    /// Version of the crate that trained it.
    pub crate_version: String,
    /// False when training was interrupted (a signal): the network is the best so far, not
    /// the outcome of every requested run. Absent in older files: true.
    #[serde(default = "complete_by_default")]
    pub complete: bool,
}

fn complete_by_default() -> bool {
    true
}

impl TrainingMeta {
    /// Metadata of the run kept by [`crate::surrogate::train::train`].
    pub fn from_outcome(outcome: &TrainOutcome, dataset_id: impl Into<String>) -> Self {
        let b = outcome.best();
        Self {
            dataset_id: dataset_id.into(),
            seed: b.seed,
            restarts: outcome.restarts.len(),
            epochs: b.epochs,
            best_epoch: b.best_epoch,
            stop_reason: b.stop,
            train_mse: b.train_mse,
            validation_mse: b.validation_mse,
            train_rmse: b.train_rmse,
            validation_rmse: b.validation_rmse,
            crate_version: env!("CARGO_PKG_VERSION").to_string(),
            complete: !outcome.interrupted,
        }
    }
}

/// Largest magnitude of a weight or a range limit that a model file may hold. A network
/// with larger numbers gives forces whose squares, sums and plots leave the floating-point
/// range; trained networks on normalised data have weights of order 1 to 100.
pub const MAX_MAGNITUDE: f64 = 1e100;

/// `text` with its control characters escaped (`\n` for a line break).
fn escape_controls(text: &str) -> String {
    text.chars()
        .flat_map(|c| {
            if c.is_control() {
                c.escape_default().collect::<Vec<_>>()
            } else {
                vec![c]
            }
        })
        .collect()
}

fn within_magnitude(v: f64) -> bool {
    v.is_finite() && v.abs() <= MAX_MAGNITUDE
}

/// The document stored in a model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelFile {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`VERSION`].
    pub version: u32,
    /// Network inputs, in order.
    pub inputs: Vec<Channel>,
    /// Network output.
    pub output: Channel,
    /// Layer sizes `[inputs, hidden..., 1]`.
    pub layers: Vec<usize>,
    /// [`HIDDEN_ACTIVATION`].
    pub hidden_activation: String,
    /// [`OUTPUT_ACTIVATION`].
    pub output_activation: String,
    /// Flat weights and biases (layout in [`crate::surrogate::mlp`]).
    pub weights: Vec<f64>,
    /// Training metadata.
    pub training: TrainingMeta,
    /// `sha256:<hex>` of the canonical content (module doc).
    pub checksum: String,
}

fn channel(q: &Quantity, r: Range) -> Channel {
    Channel {
        name: q.name.clone(),
        unit: q.unit.clone(),
        min: r.min,
        max: r.max,
    }
}

impl ModelFile {
    /// The document for `mlp`, with the given input and output names and units, and the
    /// checksum filled in.
    pub fn new(
        mlp: &Mlp,
        inputs: &[Quantity],
        output: &Quantity,
        training: TrainingMeta,
    ) -> Result<Self, ModelFileError> {
        if inputs.len() != mlp.n_inputs() {
            return Err(ModelFileError::ChannelCount {
                expected: mlp.n_inputs(),
                found: inputs.len(),
            });
        }
        let mut file = Self {
            format: FORMAT.to_string(),
            version: VERSION,
            inputs: inputs
                .iter()
                .zip(mlp.input_norm().ranges())
                .map(|(q, r)| channel(q, r))
                .collect(),
            output: channel(output, mlp.output_norm().range()),
            layers: mlp.layout().layer_sizes(),
            hidden_activation: HIDDEN_ACTIVATION.to_string(),
            output_activation: OUTPUT_ACTIVATION.to_string(),
            weights: mlp.params().to_vec(),
            training,
            checksum: String::new(),
        };
        file.checksum = file.content_checksum();
        Ok(file)
    }

    /// `sha256:<hex>` of the canonical content (this document with an empty checksum).
    pub fn content_checksum(&self) -> String {
        // Serialising plain data (strings, numbers, options) into a Value cannot fail.
        let value = serde_json::to_value(self).unwrap_or(serde_json::Value::Null);
        checksum_of(&value)
    }

    /// The network described, after the consistency checks of loading (checksum excepted).
    pub fn to_mlp(&self) -> Result<Mlp, ModelFileError> {
        let layers = self.layers.clone();
        let bad = |reason: String| ModelFileError::Layers {
            layers: layers.clone(),
            reason,
        };
        if self.layers.len() < 3 {
            return Err(bad(format!(
                "{} sizes given; at least 3 are needed (inputs, one or more hidden layers, output)",
                self.layers.len()
            )));
        }
        if self.layers[0] != self.inputs.len() {
            return Err(bad(format!(
                "the first size must equal the {} input channels described",
                self.inputs.len()
            )));
        }
        let last = self.layers[self.layers.len() - 1];
        if last != 1 {
            return Err(bad(format!(
                "the network has {last} outputs; exactly 1 is supported"
            )));
        }
        let layout = Layout::new(self.layers[0], &self.layers[1..self.layers.len() - 1])
            .map_err(|e| bad(e.to_string()))?;
        if self.weights.len() != layout.n_params() {
            return Err(ModelFileError::WeightCount {
                layers: self.layers.clone(),
                expected: layout.n_params(),
                found: self.weights.len(),
            });
        }
        if self.hidden_activation != HIDDEN_ACTIVATION {
            return Err(ModelFileError::Activation {
                which: "hidden",
                found: self.hidden_activation.clone(),
                expected: HIDDEN_ACTIVATION,
            });
        }
        if self.output_activation != OUTPUT_ACTIVATION {
            return Err(ModelFileError::Activation {
                which: "output",
                found: self.output_activation.clone(),
                expected: OUTPUT_ACTIVATION,
            });
        }
        let scaler = |c: &Channel| {
            MinMaxScaler::from_range(c.min, c.max).map_err(|source| ModelFileError::Range {
                channel: c.name.clone(),
                source,
            })
        };
        let inputs = self
            .inputs
            .iter()
            .map(scaler)
            .collect::<Result<Vec<_>, _>>()?;
        let output = scaler(&self.output)?;
        Mlp::new(
            layout,
            self.weights.clone(),
            Normaliser::new(inputs),
            output,
        )
        .map_err(|e| match e {
            MlpError::NonFinite { index, value } => ModelFileError::NonFiniteWeight {
                index,
                found: value.to_string(),
            },
            other => bad(other.to_string()),
        })
    }

    /// Pretty JSON text of the document (as stored; the checksum is not recomputed).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Parses and checks a document (module doc for the checks and their order).
    pub fn from_json(text: &str) -> Result<Self, ModelFileError> {
        let value: serde_json::Value = serde_json::from_str(text).map_err(|e| {
            if e.is_eof() {
                ModelFileError::Truncated {
                    line: e.line(),
                    column: e.column(),
                }
            } else {
                ModelFileError::Syntax {
                    line: e.line(),
                    column: e.column(),
                    message: e.to_string(),
                }
            }
        })?;
        let format = value.get("format");
        if format.and_then(|f| f.as_str()) != Some(FORMAT) {
            return Err(ModelFileError::WrongFormat {
                found: format.map_or("(missing)".to_string(), |f| match f.as_str() {
                    Some(s) => s.to_string(),
                    None => f.to_string(),
                }),
            });
        }
        let version = value.get("version");
        if version.and_then(|v| v.as_u64()) != Some(u64::from(VERSION)) {
            return Err(ModelFileError::UnsupportedVersion {
                found: version.map_or("(missing)".to_string(), |v| v.to_string()),
            });
        }
        if let Some(weights) = value.get("weights").and_then(|w| w.as_array()) {
            for (index, w) in weights.iter().enumerate() {
                if !w.as_f64().is_some_and(within_magnitude) {
                    return Err(ModelFileError::NonFiniteWeight {
                        index,
                        found: w.to_string(),
                    });
                }
            }
        }
        let computed = checksum_of(&value);
        let file: Self =
            serde_path_to_error::deserialize(value).map_err(|e| ModelFileError::Schema {
                // a key of the file may hold a line break: escaped, the error stays one line
                path: escape_controls(&e.path().to_string()),
                message: escape_controls(&e.inner().to_string()),
            })?;
        for (c, at) in file
            .inputs
            .iter()
            .zip((0..).map(|i| format!("inputs[{i}]")))
            .chain(std::iter::once((&file.output, "output".to_string())))
        {
            for (v, end) in [(c.min, "min"), (c.max, "max")] {
                if !within_magnitude(v) {
                    return Err(ModelFileError::Schema {
                        path: format!("{at}.{end}"),
                        message: format!(
                            "{v:e} is out of range: a finite number of magnitude at most 1e100 is allowed"
                        ),
                    });
                }
            }
        }
        file.to_mlp()?;
        if computed != file.checksum {
            return Err(ModelFileError::Checksum {
                stored: file.checksum,
                computed,
            });
        }
        Ok(file)
    }

    /// Reads and checks a model file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ModelFileError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ModelFileError::Io {
            action: "read",
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_json(&text)
    }
}
