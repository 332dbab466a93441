//! A dataset from recorded sessions (`nanotele collect --from-recording DIR ...`): the
//! `timeseries.csv` and `summary.json` of `nanotele serve` (a real device) or `nanotele run`
//! folders become runs of the same dataset format `collect` writes, so a network can be trained
//! on what an operator did on the real set-up.
//!
//! Per recording: the encoder positions give the observed velocity and acceleration (the
//! scenario's high-gain observer, as in `collect`); the force is the recorded `rendered_force_n`;
//! the material is the recording scenario's Young's modulus. A recording has no task phases,
//! so the phase column is `retract` where the observed velocity is negative and `approach`
//! elsewhere (enough for the evaluation's adhesion-on-retraction class); the device's true
//! velocity is unknown and recorded as the observed one. Split: whole recordings, per material
//! in the order given: the last round(test_fraction n) (at least 1) to test, the
//! round(validation_fraction n) (at least 1) before them to validation, the rest to training;
//! at least 3 recordings per material.

use crate::experiment::collect::{Collection, DataRow};
use crate::experiment::dataset::{
    Design, FORMAT, Material, Metadata, RunMeta, Split, SplitRule, VERSION, column_list,
};
use crate::experiment::velocity_study::estimates;
use crate::table::{TableError, read_columns};
use nanotele_core::control::velocity::HighGainObserverParams;
use nanotele_core::scenario::Scenario;
use nanotele_core::sim::task::Phase;
use std::path::{Path, PathBuf};

/// Errors reading recordings.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// A table could not be read.
    #[error(transparent)]
    Table(#[from] TableError),
    /// The summary is missing or has no scenario.
    #[error("recording {path}: {detail}")]
    Summary {
        /// Folder.
        path: String,
        /// What is wrong.
        detail: String,
    },
    /// Too few recordings for a split.
    #[error("material {material}: {n} recordings, at least 3 needed (training, validation, test)")]
    TooFew {
        /// Material.
        material: String,
        /// Recordings found.
        n: usize,
    },
}

fn scenario_of(dir: &Path) -> Result<Scenario, RecordingError> {
    let path = dir.join("summary.json");
    let bad = |detail: String| RecordingError::Summary {
        path: dir.display().to_string(),
        detail,
    };
    let text = std::fs::read_to_string(&path)
        .map_err(|e| bad(format!("cannot read summary.json: {e}")))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| bad(format!("summary.json: {e}")))?;
    let sc = v
        .get("scenario")
        .ok_or_else(|| bad("summary.json has no scenario".into()))?;
    serde_json::from_value(sc.clone()).map_err(|e| bad(format!("summary.json scenario: {e}")))
}

/// Build a dataset from recording folders; `s` supplies the observer and the split fractions.
pub fn from_recordings(s: &Scenario, dirs: &[PathBuf]) -> Result<Collection, RecordingError> {
    let mut materials: Vec<Material> = Vec::new();
    let mut per: Vec<(usize, Scenario, Vec<DataRow>, f64)> = Vec::new();
    let observer = HighGainObserverParams::from_section(&s.velocity);
    for (id, dir) in dirs.iter().enumerate() {
        let rec = scenario_of(dir)?;
        let mat = Material::of_modulus(rec.tip_sample.youngs_modulus_pa);
        if !materials.iter().any(|m| m.name == mat.name) {
            materials.push(mat.clone());
        }
        let cols = read_columns(
            &dir.join("timeseries.csv"),
            &[
                "time_s",
                "encoder_position_m",
                "rendered_force_n",
                "tip_surface_distance_m",
                "tip_force_n",
            ],
        )?;
        let est = estimates(&cols[1], rec.period_s(), observer);
        let rows: Vec<DataRow> = (0..cols[0].len())
            .map(|j| {
                let v = est.observed_m_per_s[j];
                DataRow {
                    run: id as u32,
                    material: mat.name.clone(),
                    time_s: cols[0][j],
                    phase: if v < 0.0 {
                        Phase::Retract
                    } else {
                        Phase::Approach
                    },
                    position_m: cols[1][j],
                    velocity_m_per_s: v,
                    acceleration_m_per_s2: est.observed_acceleration_m_per_s2[j],
                    rendered_force_n: cols[2][j],
                    tip_surface_distance_m: cols[3][j],
                    tip_force_n: cols[4][j],
                    master_velocity_m_per_s: v,
                }
            })
            .collect();
        let pen = cols[3].iter().map(|d| -d).fold(0.0, f64::max);
        per.push((id, rec, rows, pen));
    }
    let mut splits = vec![Split::Training; per.len()];
    for m in &materials {
        let ids: Vec<usize> = per
            .iter()
            .filter(|p| p.2.first().is_some_and(|r| r.material == m.name))
            .map(|p| p.0)
            .collect();
        let n = ids.len();
        if n < 3 {
            return Err(RecordingError::TooFew {
                material: m.name.clone(),
                n,
            });
        }
        let n_test = ((s.collect.test_fraction * n as f64).round() as usize).max(1);
        let n_val = ((s.collect.validation_fraction * n as f64).round() as usize)
            .max(1)
            .min(n - n_test - 1);
        for (k, &id) in ids.iter().enumerate() {
            splits[id] = if k >= n - n_test {
                Split::Test
            } else if k >= n - n_test - n_val {
                Split::Validation
            } else {
                Split::Training
            };
        }
    }
    let mut runs = Vec::new();
    let mut rows = Vec::new();
    for (id, rec, data, pen) in per {
        runs.push(RunMeta {
            id: id as u32,
            material: Material::of_modulus(rec.tip_sample.youngs_modulus_pa).name,
            design_point: id as u32,
            target_depth_m: pen,
            speed_factor: 1.0,
            approach_speed_m_per_s: rec.task.approach_speed_m_per_s,
            indent_speed_m_per_s: rec.task.indent_speed_m_per_s,
            retract_speed_m_per_s: rec.task.retract_speed_m_per_s,
            simulated_s: data.last().map_or(0.0, |r| r.time_s),
            samples: data.len(),
            max_penetration_m: pen,
            reached_hold: false,
            split: splits[id],
        });
        rows.extend(data);
    }
    let depths = runs.iter().map(|r| r.max_penetration_m);
    let depth_range_m = (
        depths.clone().fold(f64::INFINITY, f64::min),
        depths.fold(0.0, f64::max),
    );
    let metadata = Metadata {
        format: FORMAT.to_string(),
        version: VERSION,
        crate_version: env!("CARGO_PKG_VERSION").to_string(),
        complete: true,
        seed: 0,
        design: Design {
            method: format!(
                "recordings: {}",
                dirs.iter()
                    .map(|d| d.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            points: runs.len() as u32,
            depth_range_m,
            speed_factor_range: (1.0, 1.0),
        },
        materials,
        columns: column_list(),
        split: SplitRule::of_runs(
            s.collect.validation_fraction,
            s.collect.test_fraction,
            "whole recordings, per material in the order given: the last to test, the ones before them to validation, the rest to training",
            &runs,
        ),
        runs,
        data_sha256: None,
        scenario: s.clone(),
    };
    Ok(Collection { rows, metadata })
}
