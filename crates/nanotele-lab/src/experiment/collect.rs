//! Recording the training data of the neural surrogate (paper section 4.2.1): the operator
//! performs the indentation task on the physics (AFM) environment, with the target depth and
//! the speed varied from run to run, on every sample material.
//!
//! **Design of experiments.** For each material the same `n` design points (target depth d,
//! speed factor f) are drawn as a seeded Latin hypercube: the depth range and the logarithm
//! of the speed-factor range are each cut into `n` equal strata, each stratum is used by
//! exactly one point (independent random permutations), and the point sits at a uniformly
//! random place inside its stratum. So every depth band and every speed band is visited once,
//! whatever `n`, which a plain random draw of 30 points does not guarantee. The speed factor
//! multiplies the task's approach, indent and retract speeds together; it is spread in its
//! logarithm so that halving and doubling the speed are equally represented. Depths 1-3.5 nm
//! and factors 0.5-2 by default (`[collect]` in the scenario, where the reasons are given).
//!
//! **Each run** lasts `duration_factor * task.duration_s / f`, and is cut `hold_s` after the
//! operator is back at the start. The loop runs as in `nanotele run` (the scenario's velocity
//! method and damping); the velocity and acceleration recorded are the high-gain observer's
//! on the encoder record (`[velocity] observer_*`), whatever the loop's method.
//!
//! **Split.** Whole runs are the unit. Per material (the same assignment for every material,
//! since the design points are shared), `round(test_fraction n)` runs go to the test set and
//! `round(validation_fraction n)` to validation (at least one each), drawn by a seeded
//! shuffle; the runs holding the smallest and largest depth and speed factor are kept in the
//! training set first (as long as enough runs remain for the other sets), so that the
//! held-out runs lie inside the envelope the network was fitted on.

use crate::experiment::dataset::{
    Design, FORMAT, Material, Metadata, RunMeta, Split, SplitRule, VERSION, column_list, sha256,
};
use crate::experiment::velocity_study::estimates;
use crate::output::{OutputError, write_atomic, write_json};
use nanotele_core::control::velocity::HighGainObserverParams;
use nanotele_core::scenario::Scenario;
use nanotele_core::sim::task::Phase;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;
use std::sync::atomic::AtomicBool;

/// One row of `data.csv` (columns in [`COLUMNS`] order).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DataRow {
    /// Run id.
    pub run: u32,
    /// Material name.
    pub material: String,
    /// Time [s].
    pub time_s: f64,
    /// Task phase.
    pub phase: Phase,
    /// Encoder position [m].
    pub position_m: f64,
    /// Observed velocity [m/s].
    pub velocity_m_per_s: f64,
    /// Observed acceleration [m/s^2].
    pub acceleration_m_per_s2: f64,
    /// Rendered force [N].
    pub rendered_force_n: f64,
    /// h - a0 [m].
    pub tip_surface_distance_m: f64,
    /// F_e [N].
    pub tip_force_n: f64,
    /// True device velocity [m/s].
    pub master_velocity_m_per_s: f64,
}

/// One point of the design.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DesignPoint {
    /// Target depth [m].
    pub depth_m: f64,
    /// Speed factor [-].
    pub speed_factor: f64,
}

/// Errors of a collection.
#[derive(Debug, thiserror::Error)]
pub enum CollectError {
    /// Too few runs for a split.
    #[error(
        "--runs {0}: at least 3 runs per material are needed (one each for training, validation and test)"
    )]
    TooFewRuns(u32),
    /// A run diverged.
    #[error("run {run} ({material}, depth {depth_nm:.3} nm, speed factor {factor:.3}): {failure}")]
    Diverged {
        /// Run id.
        run: u32,
        /// Material name.
        material: String,
        /// Target depth [nm].
        depth_nm: f64,
        /// Speed factor.
        factor: f64,
        /// What happened.
        failure: String,
    },
    /// Writing failed.
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// The seeded Latin hypercube of `n` points over the scenario's `[collect]` ranges (module
/// doc). The speed factor is uniform in its logarithm.
pub fn latin_hypercube(s: &Scenario, n: u32, seed: u64) -> Vec<DesignPoint> {
    let c = &s.collect;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut depth: Vec<u32> = (0..n).collect();
    let mut speed: Vec<u32> = (0..n).collect();
    depth.shuffle(&mut rng);
    speed.shuffle(&mut rng);
    let (l0, l1) = (c.speed_factor_min.ln(), c.speed_factor_max.ln());
    (0..n as usize)
        .map(|k| {
            let ud: f64 = rng.random();
            let us: f64 = rng.random();
            let fd = (depth[k] as f64 + ud) / n as f64;
            let fs = (speed[k] as f64 + us) / n as f64;
            DesignPoint {
                depth_m: c.depth_min_m + (c.depth_max_m - c.depth_min_m) * fd,
                speed_factor: (l0 + (l1 - l0) * fs)
                    .exp()
                    .clamp(c.speed_factor_min, c.speed_factor_max),
            }
        })
        .collect()
}

/// The split of the design points 0..n (module doc); `seed` drives the shuffle.
pub fn split(s: &Scenario, points: &[DesignPoint], seed: u64) -> Result<Vec<Split>, CollectError> {
    let n = points.len();
    if n < 3 {
        return Err(CollectError::TooFewRuns(n as u32));
    }
    let c = &s.collect;
    let n_test = ((c.test_fraction * n as f64).round() as usize).max(1);
    let n_val = ((c.validation_fraction * n as f64).round() as usize).max(1);
    if n_test + n_val >= n {
        return Err(CollectError::TooFewRuns(n as u32));
    }
    let arg = |key: fn(&DesignPoint) -> f64, max: bool| {
        let mut best = 0;
        for k in 1..n {
            let (a, b) = (key(&points[k]), key(&points[best]));
            if (max && a > b) || (!max && a < b) {
                best = k;
            }
        }
        best
    };
    let mut reserved: Vec<usize> = Vec::new();
    for k in [
        arg(|p| p.depth_m, false),
        arg(|p| p.depth_m, true),
        arg(|p| p.speed_factor, false),
        arg(|p| p.speed_factor, true),
    ] {
        if !reserved.contains(&k) && n - reserved.len() > n_test + n_val {
            reserved.push(k);
        }
    }
    let mut pool: Vec<usize> = (0..n).filter(|k| !reserved.contains(k)).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ SPLIT_STREAM);
    pool.shuffle(&mut rng);
    let mut out = vec![Split::Training; n];
    for (j, &k) in pool.iter().enumerate() {
        if j < n_test {
            out[k] = Split::Test;
        } else if j < n_test + n_val {
            out[k] = Split::Validation;
        }
    }
    Ok(out)
}

/// Mixed into the seed of the split's shuffle so that its random stream is not the design's.
const SPLIT_STREAM: u64 = 0x9e37_79b9_7f4a_7c15;

/// A recorded dataset in memory.
#[derive(Debug, Clone)]
pub struct Collection {
    /// The rows of `data.csv`.
    pub rows: Vec<DataRow>,
    /// The metadata (with `data_sha256` filled in by [`write`]).
    pub metadata: Metadata,
}

/// The scenario of one run: material, depth, speeds, duration.
pub fn run_scenario(s: &Scenario, e: f64, p: DesignPoint) -> Scenario {
    let mut r = s.clone();
    r.tip_sample.youngs_modulus_pa = e;
    r.task.target_depth_m = p.depth_m;
    r.task.approach_speed_m_per_s *= p.speed_factor;
    r.task.indent_speed_m_per_s *= p.speed_factor;
    r.task.retract_speed_m_per_s *= p.speed_factor;
    r.task.duration_s = s.collect.duration_factor * s.task.duration_s / p.speed_factor;
    r
}

/// Perform and record every run (in parallel, results in run order; deterministic).
pub fn collect(
    s: &Scenario,
    runs_per_material: u32,
    seed: u64,
) -> Result<Collection, CollectError> {
    collect_until(s, runs_per_material, seed, &AtomicBool::new(false))
}

/// [`collect`], stopping at the next sample once `stop` is set: the runs that finished are
/// kept, the metadata says `complete: false`.
pub fn collect_until(
    s: &Scenario,
    runs_per_material: u32,
    seed: u64,
    stop: &AtomicBool,
) -> Result<Collection, CollectError> {
    if runs_per_material < 3 {
        return Err(CollectError::TooFewRuns(runs_per_material));
    }
    let points = latin_hypercube(s, runs_per_material, seed);
    let splits = split(s, &points, seed)?;
    let materials: Vec<Material> = s
        .collect
        .youngs_moduli_pa
        .iter()
        .map(|&e| Material::of_modulus(e))
        .collect();
    let observer = HighGainObserverParams::from_section(&s.velocity);
    let n = runs_per_material as usize;
    let jobs: Vec<(u32, usize, usize)> = (0..materials.len())
        .flat_map(|m| (0..n).map(move |k| ((m * n + k) as u32, m, k)))
        .collect();
    // per run: its metadata and rows, or None when it was interrupted
    type Recorded = Option<(RunMeta, Vec<DataRow>)>;
    let results: Vec<Result<Recorded, CollectError>> = jobs
        .par_iter()
        .map(|&(id, m, k)| {
            let mat = &materials[m];
            let p = points[k];
            let rs = run_scenario(s, mat.youngs_modulus_pa, p);
            let env = nanotele_core::environment::afm::AfmEnvironment::new(&rs);
            let run = nanotele_core::sim::run_with_until(&rs, env, stop);
            if run.summary.interrupted {
                return Ok(None);
            }
            if let Some(f) = &run.summary.failure {
                return Err(CollectError::Diverged {
                    run: id,
                    material: mat.name.clone(),
                    depth_nm: p.depth_m * 1e9,
                    factor: p.speed_factor,
                    failure: f.to_string(),
                });
            }
            let t = rs.period_s();
            let hold_samples = (s.collect.hold_s / t).round() as usize;
            let end = run
                .rows
                .iter()
                .position(|r| r.phase == Phase::Hold)
                .map_or(run.rows.len(), |k| {
                    (k + hold_samples + 1).min(run.rows.len())
                });
            let rows = &run.rows[..end];
            let enc: Vec<f64> = rows.iter().map(|r| r.encoder_position_m).collect();
            let est = estimates(&enc, t, observer);
            let data: Vec<DataRow> = rows
                .iter()
                .enumerate()
                .map(|(j, r)| DataRow {
                    run: id,
                    material: mat.name.clone(),
                    time_s: r.time_s,
                    phase: r.phase,
                    position_m: r.encoder_position_m,
                    velocity_m_per_s: est.observed_m_per_s[j],
                    acceleration_m_per_s2: est.observed_acceleration_m_per_s2[j],
                    rendered_force_n: r.rendered_force_n,
                    tip_surface_distance_m: r.tip_surface_distance_m,
                    tip_force_n: r.tip_force_n,
                    master_velocity_m_per_s: r.master_velocity_m_per_s,
                })
                .collect();
            let meta = RunMeta {
                id,
                material: mat.name.clone(),
                design_point: k as u32,
                target_depth_m: p.depth_m,
                speed_factor: p.speed_factor,
                approach_speed_m_per_s: rs.task.approach_speed_m_per_s,
                indent_speed_m_per_s: rs.task.indent_speed_m_per_s,
                retract_speed_m_per_s: rs.task.retract_speed_m_per_s,
                simulated_s: rs.task.duration_s,
                samples: data.len(),
                max_penetration_m: rows
                    .iter()
                    .map(|r| -r.tip_surface_distance_m)
                    .fold(0.0, f64::max),
                reached_hold: rows.iter().any(|r| r.phase == Phase::Hold),
                split: splits[k],
            };
            Ok(Some((meta, data)))
        })
        .collect();
    let mut runs = Vec::with_capacity(jobs.len());
    let mut rows = Vec::new();
    let mut interrupted = false;
    for r in results {
        match r? {
            Some((meta, data)) => {
                runs.push(meta);
                rows.extend(data);
            }
            None => interrupted = true,
        }
    }
    let c = &s.collect;
    let metadata = Metadata {
        format: FORMAT.to_string(),
        version: VERSION,
        crate_version: env!("CARGO_PKG_VERSION").to_string(),
        complete: !interrupted,
        seed,
        design: Design {
            method: "latin-hypercube: n strata of depth and of ln(speed factor), one point each, uniform inside its stratum (ChaCha8, seed)".into(),
            points: runs_per_material,
            depth_range_m: (c.depth_min_m, c.depth_max_m),
            speed_factor_range: (c.speed_factor_min, c.speed_factor_max),
        },
        materials,
        columns: column_list(),
        split: SplitRule::of_runs(c.validation_fraction, c.test_fraction, "whole runs; per material the same design points: round(fraction * n) (at least 1) to test and to validation by a seeded shuffle, the runs with the extreme depths and speed factors kept in training", &runs),
        runs,
        data_sha256: None,
        scenario: s.clone(),
    };
    Ok(Collection { rows, metadata })
}

/// Write `dir/data.csv` and `dir/metadata.json` (each atomically; the checksum of the CSV
/// goes into the metadata).
pub fn write(dir: &Path, c: &mut Collection) -> Result<(), OutputError> {
    std::fs::create_dir_all(dir).map_err(|source| OutputError::Io {
        path: dir.display().to_string(),
        source,
    })?;
    let path = dir.join("data.csv");
    let mut w = csv::Writer::from_writer(Vec::with_capacity(c.rows.len() * 200));
    for r in &c.rows {
        w.serialize(r).map_err(|e| OutputError::Encode {
            path: path.display().to_string(),
            detail: e.to_string(),
        })?;
    }
    let bytes = w.into_inner().map_err(|e| OutputError::Encode {
        path: path.display().to_string(),
        detail: e.to_string(),
    })?;
    c.metadata.data_sha256 = Some(sha256(&bytes));
    write_atomic(&path, |f| {
        use std::io::Write;
        f.write_all(&bytes).map_err(|e| e.to_string())
    })?;
    write_json(&dir.join("metadata.json"), &c.metadata)
}

impl std::fmt::Display for Collection {
    /// Runs, samples and split on one line.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let m = &self.metadata;
        let hold = m.runs.iter().filter(|r| !r.reached_hold).count();
        write!(
            f,
            "{} runs ({} per material: {}), {} samples; split {} training, {} validation, {} test runs",
            m.runs.len(),
            m.runs.len() / m.materials.len().max(1),
            m.material_names(),
            self.rows.len(),
            m.split.training.len(),
            m.split.validation.len(),
            m.split.test.len(),
        )?;
        if hold > 0 {
            write!(f, "; {hold} runs did not get back to the start")?;
        }
        Ok(())
    }
}
