//! `nanotele demo`: the design procedure of Fig. 9 end to end, and what adaptive damping buys.
//!
//! 1. Collect the training runs on the physics environment (both materials).
//! 2. Train both networks (position only; position and velocity) per material.
//! 3. For E = 10 GPa and 1 GPa perform the indentation task in four cases: (a) physics, no
//!    added damping; (b) physics, fixed ("blind") damping sized for the worst sample of the task;
//!    (c) the neural environment psi(x, v) rendered, adaptive damping from psi (the paper,
//!    Fig. 8); (d) physics rendered, adaptive damping with alpha from psi (the hybrid).
//! 4. The setting where the paper's stability margin is gone (docs/model.md): without damping,
//!    with adaptive damping from the physics alpha, and from psi.
//! 5. Figures, the self-contained report, `summary.json`, and the table on the terminal.
//!
//! The loop's velocity estimate is the high-gain observer in every case (the network's velocity
//! input is the observed velocity it was trained on).

use crate::experiment::collect::{self, CollectError};
use crate::experiment::dataset::{Dataset, DatasetError, Material};
use crate::experiment::force_curve::force_curve;
use crate::experiment::learn::{self, Evaluation, Inputs, LearnError, TrainRequest};
use crate::experiment::velocity_study;
use crate::figure::{Figure, render};
use crate::output::{OutputError, Reported, write_csv, write_json};
use crate::report::demo_text;
use crate::report::html::{
    CaseRow, CasesSection, DemoPage, FigureRef, NetworkRow, ProseSection, RenderedSection, Rerun,
    write_page,
};
use crate::report::run_figures;
use nanotele_core::control::damping::DampingMode;
use nanotele_core::control::velocity::VelocityMethod;
use nanotele_core::environment::{
    afm::AfmEnvironment, neural::NeuralEnvironment, shadow::Shadowed,
};
use nanotele_core::scenario::{Scenario, ScenarioError};
use nanotele_core::sim::{HapticLoop, Run, delta_available, run_loop};
use nanotele_core::surrogate::lm::LmOptions;
use nanotele_core::surrogate::model_file::ModelFile;
use rayon::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

/// The overrides of the setting where the stability margin is gone (docs/model.md): a 250 Hz
/// loop, a light fingertip grip, twice the paper's force scaling.
pub const UNSTABLE_SETTING: [&str; 4] = [
    "sampling.rate_hz=250",
    "operator.mass_kg=0.02",
    "operator.damping_n_s_per_m=0.5",
    "scaling.force=1.2e7",
];

/// Share of the operator's grip damping the demo counts as available dissipation [-].
pub const OPERATOR_SHARE: f64 = 0.4;

/// Velocity half-width of the finite differences on a learned psi [m/s].
pub const PSI_FD_VELOCITY_M_PER_S: f64 = 5e-3;
/// Position half-width of the finite differences on a learned psi [m].
pub const PSI_FD_POSITION_M: f64 = 1e-5;
/// Speed below which the analytic alpha of psi is taken on both hysteresis branches, at
/// +-this speed (`NeuralEnvironment::alpha_analytic`) [m/s]: the velocity scale over which
/// the network switches branches, the same 5 mm/s as the finite differences.
pub const PSI_BRANCH_SPEED_M_PER_S: f64 = 5e-3;

/// How cases (c) and (d) take Miller's alpha from psi.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PsiAlpha {
    /// Central differences over 5 mm/s and 10 um ([`PSI_FD_VELOCITY_M_PER_S`]).
    FiniteDifference,
    /// The network's analytic input gradient, both branches near v = 0
    /// ([`PSI_BRANCH_SPEED_M_PER_S`]).
    Analytic,
    /// The network's analytic stiffness sigma = d psi / dx only, beta = 0: the network's
    /// velocity derivative is an artefact of fitting the hysteresis (30 times the physics'
    /// identified beta in contact on 10 GPa, of the other sign on 1 GPa; docs/model.md,
    /// "Alpha from psi against the identified alpha"), so it is left out.
    #[default]
    Stiffness,
}

/// The cases whose runs identify the physics' alpha beside their own (issue 17).
const IDENTIFIED_CASES: [&str; 3] = ["a", "c", "d"];
/// They identify it at every this many samples (the identification costs about 60 contact
/// samples; every 4th keeps 400-500 contact samples per case for the statistics).
pub const IDENTIFY_EVERY: u32 = 4;

/// Errors of the demo.
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    /// Collecting the runs failed.
    #[error(transparent)]
    Collect(#[from] CollectError),
    /// Reading the dataset back failed.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// Training or evaluation failed.
    #[error(transparent)]
    Learn(#[from] LearnError),
    /// A model file could not be written or read.
    #[error(transparent)]
    Model(#[from] nanotele_core::surrogate::model_file::ModelFileError),
    /// The neural environment could not be built.
    #[error(transparent)]
    Neural(#[from] nanotele_core::environment::neural::NeuralError),
    /// A scenario override was refused.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// Writing outputs failed.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// A stability study failed.
    #[error(transparent)]
    Sweep(#[from] crate::sweep::SweepError),
    /// Stopped on request (a signal) before stage `before`; the stages before it are written.
    #[error("interrupted before stage {before}")]
    Interrupted {
        /// The stage not started.
        before: &'static str,
    },
}

/// What `summary.json` of an interrupted demo says.
#[derive(Debug, Serialize)]
pub struct InterruptedDemo {
    /// Always false.
    pub complete: bool,
    /// The stage not started.
    pub interrupted_before: &'static str,
}

/// Options of the demo.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DemoOptions {
    /// Small and fast: fewer runs, thinner training data, one restart, fewer epochs.
    pub quick: bool,
    /// Seed of the design of experiments and of the training.
    pub seed: u64,
    /// Also run the AFM stability study (`studies/afm`, 192 points, about a minute); the
    /// Z-width study of the sampled wall (4800 points, about a second) always runs.
    pub studies: bool,
    /// How cases (c) and (d) take alpha from psi.
    pub psi_alpha: PsiAlpha,
}

impl DemoOptions {
    /// Runs per material (both modes: the networks need the whole design).
    fn runs(&self) -> u32 {
        30
    }
    /// Every 10th sample (100 Hz) of the 1 kHz recordings (docs/model.md, "The demo").
    fn stride(&self) -> usize {
        10
    }
    fn restarts(&self) -> usize {
        if self.quick { 1 } else { 3 }
    }
    fn max_epochs(&self) -> usize {
        if self.quick { 400 } else { 1000 }
    }
}

/// The figures of merit of one case.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CaseMetrics {
    /// Stable by the documented criterion.
    pub stable: bool,
    /// Largest penetration [m].
    pub max_penetration_m: f64,
    /// Largest net energy the environment side put out [J].
    pub energy_generated_j: f64,
    /// Energy dissipated by the injected damping [J].
    pub dissipated_by_injection_j: f64,
    /// Largest injected damping [N s/m].
    pub injected_damping_max: f64,
    /// Largest alpha [N s/m].
    pub alpha_max: f64,
    /// RMS of the force felt (rendered + injected) against the ideal force of the physics
    /// chain at the same input [N].
    pub force_rms_error_n: f64,
    /// RMS of the slave position against the scaled master in free motion (h - a0 > 1 nm) [m].
    pub tracking_rms_error_m: f64,
    /// Injected damping is zero at every free-motion sample.
    pub damping_zero_in_free_motion: bool,
    /// Injected damping is zero at every free-motion sample before the first contact (the
    /// approach; after the pull-off a learned psi smears the adhesion jump and can ask for
    /// damping for a few samples, see docs/model.md).
    pub damping_zero_before_contact: bool,
    /// Fraction of the free-motion samples (h - a0 > 1 nm) with injected damping [-].
    pub free_motion_damped_fraction: f64,
    /// Some injected damping in contact.
    pub damping_in_contact: bool,
    /// The felt force shows attraction before contact (pull toward the sample, > 0).
    pub attraction_before_contact: bool,
    /// The felt force shows repulsion in contact (< 0).
    pub repulsion_in_contact: bool,
    /// The felt force shows adhesion on retraction (> 0 while retracting in contact).
    pub adhesion_on_retraction: bool,
    /// The verdict's reason, in words.
    pub verdict_reason: String,
    /// Smallest sampled tip force [N] (most attractive).
    pub min_tip_force_n: f64,
    /// Largest sampled tip force [N] (most repulsive).
    pub max_tip_force_n: f64,
    /// The task reached its target depth (it entered `dwell`).
    pub task_completed: bool,
    /// Time of the last sample [s].
    pub end_time_s: f64,
    /// Task phase at the last sample.
    pub end_phase: String,
    /// Tip-surface distance h - a0 at the last sample [m] (negative: in the sample).
    pub end_tip_surface_distance_m: f64,
}

/// One case of one material.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CaseResult {
    /// Material name.
    pub material: String,
    /// Case key: a, b, c, d (or unstable-*).
    pub case: String,
    /// What the case is.
    pub description: String,
    /// Its figures of merit.
    pub metrics: CaseMetrics,
}

/// A trained network and its test errors.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NetworkResult {
    /// Material.
    pub material: String,
    /// position | position-velocity.
    pub inputs: String,
    /// Model file.
    pub model: String,
    /// Epochs of the kept run.
    pub epochs: usize,
    /// Why it stopped.
    pub stop: String,
    /// Evaluation on the test runs.
    pub evaluation: Evaluation,
}

/// What `summary.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DemoSummary {
    /// Crate version.
    pub version: String,
    /// Quick mode.
    pub quick: bool,
    /// Seed.
    pub seed: u64,
    /// Blind damping used in case (b), per material [N s/m].
    pub blind_damping_n_s_per_m: Vec<(String, f64)>,
    /// Every case.
    pub cases: Vec<CaseResult>,
    /// The networks.
    pub networks: Vec<NetworkResult>,
    /// Alpha in use against the alpha identified on the physics, per phase, for the cases
    /// (a), (c), (d) of both materials (issue 17).
    pub alpha_check: Vec<crate::experiment::alpha_check::AlphaPhase>,
}

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (mut n, mut s) = (0usize, 0.0);
    for x in v.filter(|x| x.is_finite()) {
        n += 1;
        s += x * x;
    }
    if n == 0 {
        f64::NAN
    } else {
        (s / n as f64).sqrt()
    }
}

/// The figures of merit of a run.
pub fn metrics(s: &Scenario, run: &Run) -> CaseMetrics {
    let sm = &run.summary;
    let rows = &run.rows;
    let free = |r: &&nanotele_core::sim::Row| r.tip_surface_distance_m > 1e-9;
    let in_contact = |r: &&nanotele_core::sim::Row| r.tip_surface_distance_m <= 0.0;
    let first_contact = rows
        .iter()
        .position(|r| r.tip_surface_distance_m <= 0.0)
        .unwrap_or(rows.len());
    let retracting =
        |r: &&nanotele_core::sim::Row| matches!(r.phase, nanotele_core::sim::task::Phase::Retract);
    let small = 1e-3 * sm.max_device_force_n.max(1e-12);
    CaseMetrics {
        stable: sm.stable,
        max_penetration_m: sm.max_penetration_m,
        energy_generated_j: sm.energy_generated_j,
        dissipated_by_injection_j: sm.dissipated_by_injection_j,
        injected_damping_max: sm.injected_damping_max,
        alpha_max: sm.alpha_max,
        force_rms_error_n: rms(rows.iter().map(|r| r.device_force_n - r.reference_force_n)),
        tracking_rms_error_m: rms(rows
            .iter()
            .take(first_contact)
            .filter(free)
            .map(|r| r.slave_position_m - s.scaling.position * r.master_position_m)),
        damping_zero_in_free_motion: rows
            .iter()
            .filter(free)
            .all(|r| r.injected_damping_n_s_per_m == 0.0),
        damping_zero_before_contact: rows[..first_contact]
            .iter()
            .filter(free)
            .all(|r| r.injected_damping_n_s_per_m == 0.0),
        free_motion_damped_fraction: {
            let n = rows.iter().filter(free).count().max(1) as f64;
            rows.iter()
                .filter(free)
                .filter(|r| r.injected_damping_n_s_per_m > 0.0)
                .count() as f64
                / n
        },
        damping_in_contact: rows
            .iter()
            .filter(in_contact)
            .any(|r| r.injected_damping_n_s_per_m > 0.0),
        attraction_before_contact: rows[..first_contact.saturating_add(1).min(rows.len())]
            .iter()
            .any(|r| r.rendered_force_n > small),
        repulsion_in_contact: rows
            .iter()
            .filter(in_contact)
            .any(|r| r.rendered_force_n < -small),
        adhesion_on_retraction: rows
            .iter()
            .filter(in_contact)
            .filter(retracting)
            .any(|r| r.rendered_force_n > small),
        verdict_reason: sm.verdict.reason.clone(),
        min_tip_force_n: sm.min_tip_force_n,
        max_tip_force_n: sm.max_tip_force_n,
        task_completed: sm
            .phases
            .iter()
            .any(|(p, _)| *p >= nanotele_core::sim::task::Phase::Dwell),
        end_time_s: rows.last().map_or(0.0, |r| r.time_s),
        end_phase: rows.last().map_or("approach", |r| r.phase.name()).into(),
        end_tip_surface_distance_m: rows.last().map_or(f64::NAN, |r| r.tip_surface_distance_m),
    }
}

/// What the device feels in a case.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rendered {
    /// The physics AFM chain (eq. 1-8).
    Physics,
    /// The trained network psi(x, v), the physics alongside for the display and the reference.
    Network,
}

/// Where a case's Miller alpha comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AlphaFrom {
    /// The rendered environment's own probe.
    Rendered,
    /// The trained network psi(x, v) (the hybrid: physics rendered, psi says how active it is).
    Network,
}

/// The local controller of a case.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Injection {
    /// No injected damping.
    None,
    /// Fixed "blind" damping, sized for the worst alpha the other cases saw over the task.
    Blind,
    /// Adaptive damping from Miller's alpha at every sample.
    Adaptive,
}

/// One case of the comparison: a row of the table the demo is driven by.
#[derive(Debug, Clone, Copy)]
pub struct CaseSpec {
    /// Key in file names and the table ("a", "unstable-none", ...).
    pub key: &'static str,
    /// Description in the table.
    pub description: &'static str,
    /// What the device feels.
    pub rendered: Rendered,
    /// Where alpha comes from.
    pub alpha: AlphaFrom,
    /// The controller.
    pub injection: Injection,
}

/// The four cases per material (Figs. 11-17).
pub const MATERIAL_CASES: [CaseSpec; 4] = [
    CaseSpec {
        key: "a",
        description: "physics, no added damping",
        rendered: Rendered::Physics,
        alpha: AlphaFrom::Rendered,
        injection: Injection::None,
    },
    CaseSpec {
        key: "b",
        description: "physics, fixed blind damping",
        rendered: Rendered::Physics,
        alpha: AlphaFrom::Rendered,
        injection: Injection::Blind,
    },
    CaseSpec {
        key: "c",
        description: "neural environment psi(x, v), adaptive damping from psi (the paper)",
        rendered: Rendered::Network,
        alpha: AlphaFrom::Rendered,
        injection: Injection::Adaptive,
    },
    CaseSpec {
        key: "d",
        description: "physics rendered, adaptive damping with alpha from psi (hybrid)",
        rendered: Rendered::Physics,
        alpha: AlphaFrom::Network,
        injection: Injection::Adaptive,
    },
];

/// The cases of the setting where the stability margin is gone ([`UNSTABLE_SETTING`]).
pub const MARGIN_GONE_CASES: [CaseSpec; 3] = [
    CaseSpec {
        key: "unstable-none",
        description: "margin gone: physics, no added damping",
        rendered: Rendered::Physics,
        alpha: AlphaFrom::Rendered,
        injection: Injection::None,
    },
    CaseSpec {
        key: "unstable-adaptive",
        description: "margin gone: physics, adaptive damping (physics alpha)",
        rendered: Rendered::Physics,
        alpha: AlphaFrom::Rendered,
        injection: Injection::Adaptive,
    },
    CaseSpec {
        key: "unstable-adaptive-psi",
        description: "margin gone: physics, adaptive damping with alpha from psi",
        rendered: Rendered::Physics,
        alpha: AlphaFrom::Network,
        injection: Injection::Adaptive,
    },
];

/// A trained position-velocity network as a case uses it: the network, the scenario it
/// renders at (the one it was trained on), and the ratio of the case's force scaling to that
/// scenario's (the rendered force is linear in alpha_f).
struct Psi<'a> {
    model: &'a ModelFile,
    scenario: &'a Scenario,
    force_ratio: f64,
    alpha: PsiAlpha,
}

/// The scenario of a case: `m` with the case's controller (`blind` [N s/m] for blind damping).
fn case_scenario(m: &Scenario, spec: &CaseSpec, blind: f64) -> Scenario {
    let mut c = m.clone();
    match spec.injection {
        Injection::None => {}
        Injection::Blind => {
            c.damping.mode = DampingMode::Fixed;
            c.damping.fixed_n_s_per_m = blind;
        }
        Injection::Adaptive => c.damping.mode = DampingMode::Adaptive,
    }
    c.damping.identify_alpha = IDENTIFIED_CASES.contains(&spec.key);
    c.damping.identify_every = IDENTIFY_EVERY;
    c
}

/// Perform the task of one case on scenario `sc`.
fn run_case(sc: &Scenario, spec: &CaseSpec, psi: &Psi) -> Result<Run, DemoError> {
    let net = || NeuralEnvironment::new(psi.model, psi.scenario);
    Ok(match (spec.rendered, spec.alpha) {
        (Rendered::Physics, AlphaFrom::Rendered) => {
            run_loop(sc, HapticLoop::new(sc, AfmEnvironment::new(sc)))
        }
        (Rendered::Network, AlphaFrom::Rendered) if psi.alpha == PsiAlpha::FiniteDifference => {
            let env = Shadowed {
                rendered: net()?,
                shadow: AfmEnvironment::new(sc),
            };
            run_loop(sc, HapticLoop::new(sc, env))
        }
        (rendered, _) if psi.alpha != PsiAlpha::FiniteDifference => {
            // psi's alpha by its analytic input gradient (for (c) the rendered network's own)
            let (n, ratio, stiffness_only) =
                (net()?, psi.force_ratio, psi.alpha == PsiAlpha::Stiffness);
            let model = Box::new(move |x, v, t| {
                let mut a = n.alpha_analytic(x, v, t, PSI_BRANCH_SPEED_M_PER_S);
                if stiffness_only {
                    a.alpha_n_s_per_m -= a.beta_n_s_per_m;
                    a.beta_n_s_per_m = 0.0;
                }
                a.sigma_n_per_m *= ratio;
                a.beta_n_s_per_m *= ratio;
                a.alpha_n_s_per_m *= ratio;
                a
            });
            match rendered {
                Rendered::Physics => run_loop(
                    sc,
                    HapticLoop::new(sc, AfmEnvironment::new(sc)).with_alpha_gradient(model),
                ),
                Rendered::Network => {
                    let env = Shadowed {
                        rendered: net()?,
                        shadow: AfmEnvironment::new(sc),
                    };
                    run_loop(sc, HapticLoop::new(sc, env).with_alpha_gradient(model))
                }
            }
        }
        (rendered, _) => {
            let (n, ratio) = (net()?, psi.force_ratio);
            let model = Box::new(move |x, v| {
                ratio * nanotele_core::environment::Environment::probe(&n, x, v)
            });
            match rendered {
                Rendered::Physics => run_loop(
                    sc,
                    HapticLoop::new(sc, AfmEnvironment::new(sc)).with_alpha_model(model),
                ),
                Rendered::Network => {
                    let env = Shadowed {
                        rendered: net()?,
                        shadow: AfmEnvironment::new(sc),
                    };
                    run_loop(sc, HapticLoop::new(sc, env).with_alpha_model(model))
                }
            }
        }
    })
}

/// A case performed: its scenario and run.
struct Performed {
    spec: CaseSpec,
    scenario: Scenario,
    run: Run,
}

/// Perform `specs` on `m`: first every case that is not blind, then the blind ones, sized
/// for the worst alpha the others saw over the task; returned in the order of `specs`, with
/// the blind damping used. The cases of each group run in parallel (each run is independent
/// and deterministic, so the results do not depend on the threads).
fn perform(
    m: &Scenario,
    specs: &[CaseSpec],
    psi: &Psi,
) -> Result<(Vec<Performed>, Option<f64>), DemoError> {
    let group = |blind: Option<f64>| -> Result<Vec<Option<Performed>>, DemoError> {
        specs
            .par_iter()
            .map(|spec| {
                if (spec.injection == Injection::Blind) != blind.is_some() {
                    return Ok(None);
                }
                let sc = case_scenario(m, spec, blind.unwrap_or(0.0));
                let run = run_case(&sc, spec, psi)?;
                Ok(Some(Performed {
                    spec: *spec,
                    scenario: sc,
                    run,
                }))
            })
            .collect()
    };
    let mut done = group(None)?;
    let mut blind_used = None;
    if specs.iter().any(|c| c.injection == Injection::Blind) {
        let worst = done
            .iter()
            .flatten()
            .map(|p| p.run.summary.alpha_max)
            .fold(f64::NEG_INFINITY, f64::max);
        let blind = ((1.0 + m.damping.margin_fraction) * worst - delta_available(m)).max(0.0);
        blind_used = Some(blind);
        for (slot, b) in done.iter_mut().zip(group(Some(blind))?) {
            if b.is_some() {
                *slot = b;
            }
        }
    }
    Ok((done.into_iter().flatten().collect(), blind_used))
}

/// The scenario of the setting where the stability margin is gone ([`UNSTABLE_SETTING`]) on
/// the sample of Young's modulus `youngs_modulus_pa` [Pa], from the demo's scenario `s`.
fn margin_gone_scenario(s: &Scenario, youngs_modulus_pa: f64) -> Result<Scenario, DemoError> {
    let sets: Vec<String> = UNSTABLE_SETTING.iter().map(|x| x.to_string()).collect();
    let mut s0 = s.clone();
    s0.damping.operator_lower_bound_n_s_per_m = 0.0;
    let mut u = s0.with_overrides(&sets)?;
    u.tip_sample.youngs_modulus_pa = youngs_modulus_pa;
    u.damping.operator_lower_bound_n_s_per_m = OPERATOR_SHARE * u.operator.damping_n_s_per_m;
    Ok(u)
}

/// The colour of a case in every figure (index into [`crate::figure::LINE`]).
pub fn case_colour(key: &str) -> usize {
    match key {
        "a" | "unstable-none" => 0,
        "b" => 1,
        "c" | "unstable-adaptive" => 2,
        "d" | "unstable-adaptive-psi" => 3,
        _ => 7,
    }
}

/// The legend label of a case: its key and description (a figure used on its own says what
/// each line is).
pub fn case_label(spec: &CaseSpec) -> String {
    let d = spec
        .description
        .strip_prefix("margin gone: ")
        .unwrap_or(spec.description);
    match spec.key.strip_prefix("unstable-") {
        Some(_) => d.to_string(),
        None => format!("({}) {d}", spec.key),
    }
}

/// The run of `performed` with key `key` as a figure trace (empty if it did not run).
fn trace<'a>(performed: &'a [Performed], key: &str) -> run_figures::Trace<'a> {
    let p = performed.iter().find(|p| p.spec.key == key);
    let label = p.map_or(key.to_string(), |p| case_label(&p.spec));
    let rows = p.map_or(&[][..], |p| p.run.rows.as_slice());
    let t = run_figures::Trace::new(label, rows, case_colour(key));
    // (b) and (d) are close to (a) over most of the run: dashed, so that all stay visible
    if matches!(key, "b" | "d" | "unstable-adaptive-psi") {
        t.dashed()
    } else {
        t
    }
}

/// Where the demo writes.
struct Dirs {
    out: PathBuf,
    data: PathBuf,
    models: PathBuf,
    figures: PathBuf,
    cases: PathBuf,
}

impl Dirs {
    fn create(out: &Path) -> Result<Self, OutputError> {
        let d = Self {
            out: out.to_path_buf(),
            data: out.join("dataset"),
            models: out.join("models"),
            figures: out.join("figures"),
            cases: out.join("cases"),
        };
        for p in [&d.out, &d.models, &d.figures, &d.cases] {
            std::fs::create_dir_all(p).map_err(|source| OutputError::Io {
                path: p.display().to_string(),
                source,
            })?;
        }
        Ok(d)
    }
}

/// The scenario every case starts from (module doc): the observer's velocity, 40 % of the
/// grip's damping counted unless the scenario sets a bound, psi differenced over its scale.
fn demo_scenario(base: &Scenario) -> Scenario {
    let mut s = base.clone();
    s.velocity.method = VelocityMethod::HighGainObserver;
    // The paper counts "the system's own dissipation including inherent master and human
    // damping" before injecting any: unless the scenario sets its own bound, count a
    // conservative 40 % of the grip's damping as available (docs/model.md, "The demo").
    if s.damping.operator_lower_bound_n_s_per_m == 0.0 {
        s.damping.operator_lower_bound_n_s_per_m = OPERATOR_SHARE * s.operator.damping_n_s_per_m;
    }
    // a learned psi is smooth at the scale of its training data, not below: difference it
    // over 5 mm/s and 10 um (the physics cases are unaffected: their probe is smooth)
    s.damping.fd_velocity_m_per_s = PSI_FD_VELOCITY_M_PER_S;
    s.damping.fd_position_m = PSI_FD_POSITION_M;
    s
}

/// A material's position-velocity network.
struct MaterialPsi {
    name: String,
    youngs_modulus_pa: f64,
    model: ModelFile,
}

/// The stability maps of the built-in studies `names` (each a sweep, its verdict maps and its
/// report section). Independent of the trained networks, so the demo runs them beside the
/// training.
fn study_sections(
    names: &[&str],
    dirs: &Dirs,
    stop: &AtomicBool,
) -> Result<Vec<(String, ProseSection)>, DemoError> {
    let mut studies = Vec::new();
    for name in names {
        let (spec, info) = crate::sweep::studies::load(name)
            .map_err(|e| DemoError::Sweep(crate::sweep::SweepError::Spec(e)))?;
        let prepared = crate::sweep::prepare(spec)?;
        let dir = dirs.out.join("studies").join(name);
        let r = crate::sweep::run(&prepared, &dir, None, stop, &|_, _| {})?;
        let maps = crate::sweep::plot::plot_sweep(
            &dir,
            info.plot_x.as_deref(),
            info.plot_y.as_deref(),
            &info.description,
        )?;
        let mut figures = Vec::new();
        for m in maps
            .iter()
            .filter(|m| m.png.to_string_lossy().contains("_verdict"))
        {
            let f = FigureRef::load(
                &format!("{name}: {}", m.title),
                "Green stable, red unstable, grey undetermined (the criterion above the cases table); black: where Miller's margin delta + b* - alpha changes sign; blue line (wall): b = K T / 2 - B.",
                &m.png,
                &m.svg,
            )?;
            figures.push(f.under(&format!("studies/{name}/maps")));
        }
        let command = format!("nanotele sweep --study {name} --out DIR --plot");
        studies.push((
            name.to_string(),
            ProseSection {
                paragraphs: vec![format!(
                    "{}. {} points: {} stable, {} unstable, {} undetermined ({:.1} s).",
                    info.description,
                    r.counts.points,
                    r.counts.stable,
                    r.counts.unstable,
                    r.counts.undetermined,
                    r.wall_time_s
                )],
                definition: None,
                figures,
                reruns: vec![Rerun {
                    what: format!("the {name} study alone"),
                    command,
                    note: String::new(),
                }],
            },
        ));
    }
    Ok(studies)
}

/// The demo's trainings: both networks per material of the dataset.
fn train_jobs(ds: &Dataset) -> Vec<(&Material, Inputs)> {
    ds.metadata
        .materials
        .iter()
        .flat_map(|mat| [Inputs::Position, Inputs::PositionVelocity].map(|inputs| (mat, inputs)))
        .collect()
}

/// Stage 2: both networks per material, saved and evaluated on the test runs. The four
/// trainings run in parallel (as do their restarts and the chunks of every epoch); each is
/// deterministic for its seed whatever the threads, so this changes only the wall time.
fn train_stage(
    ds: &Dataset,
    jobs: &[(&Material, Inputs)],
    dirs: &Dirs,
    opts: DemoOptions,
) -> Result<(Vec<NetworkResult>, Vec<MaterialPsi>), DemoError> {
    let trained: Vec<_> = jobs
        .par_iter()
        .map(|&(mat, inputs)| -> Result<_, DemoError> {
            let req = TrainRequest {
                inputs,
                material: Some(&mat.name),
                hidden: 10,
                restarts: opts.restarts(),
                seed: opts.seed,
                init: None,
                lm: LmOptions {
                    max_epochs: opts.max_epochs(),
                    ..LmOptions::default()
                },
                stride: opts.stride(),
                velocity_slope_penalty: None,
            };
            let trained = learn::train_network(ds, &req, |_| {})?;
            let path = dirs
                .models
                .join(format!("{}-{}.json", mat.name, inputs.name()));
            crate::output::save_model(&trained.model, &path)?;
            let (evaluation, _) = learn::evaluate(
                ds,
                &trained.model,
                &path.display().to_string(),
                Some(&mat.name),
                Some(inputs),
            )?;
            Ok((trained, path, evaluation))
        })
        .collect();
    let mut networks = Vec::new();
    let mut psi = Vec::new();
    for (&(mat, inputs), result) in jobs.iter().zip(trained) {
        let (trained, path, evaluation) = result?;
        let best = trained.outcome.best();
        networks.push(NetworkResult {
            material: mat.name.clone(),
            inputs: inputs.name().into(),
            model: path.display().to_string(),
            epochs: best.epochs,
            stop: format!("{:?}", best.stop),
            evaluation,
        });
        if inputs == Inputs::PositionVelocity {
            psi.push(MaterialPsi {
                name: mat.name.clone(),
                youngs_modulus_pa: mat.youngs_modulus_pa,
                model: trained.model,
            });
        }
    }
    Ok((networks, psi))
}

/// Write each performed case's time series and its row of the table.
fn record_cases(
    material: &str,
    performed: &[Performed],
    dirs: &Dirs,
    cases: &mut Vec<CaseResult>,
) -> Result<(), DemoError> {
    for p in performed {
        write_csv(
            &dirs.cases.join(format!("{material}_{}.csv", p.spec.key)),
            &p.run.rows,
        )?;
        // the resolved scenario beside the time series: `nanotele run` re-runs it
        let toml = p.scenario.to_toml_string()?;
        crate::output::write_atomic(
            &dirs.cases.join(format!("{material}_{}.toml", p.spec.key)),
            |w| {
                std::io::Write::write_all(w, scenario_header(material, &p.spec).as_bytes())
                    .and_then(|()| std::io::Write::write_all(w, toml.as_bytes()))
                    .map_err(|e| e.to_string())
            },
        )?;
        cases.push(CaseResult {
            material: material.into(),
            case: p.spec.key.into(),
            description: p.spec.description.into(),
            metrics: metrics(&p.scenario, &p.run),
        });
    }
    Ok(())
}

/// The comment at the top of a case's saved scenario: what it is and what `run` can and
/// cannot repeat of it.
fn scenario_header(material: &str, spec: &CaseSpec) -> String {
    let how = match (spec.rendered, spec.alpha) {
        (Rendered::Physics, AlphaFrom::Rendered) => {
            format!("re-run: nanotele run cases/{material}_{}.toml --out DIR", spec.key)
        }
        (Rendered::Network, AlphaFrom::Rendered) => format!(
            "re-run: nanotele run cases/{material}_{}.toml --model models/{material}-position-velocity.json --out DIR",
            spec.key
        ),
        (_, AlphaFrom::Network) => "alpha from psi with the physics rendered is a demo-only configuration: `nanotele run` renders and probes one environment, so it cannot re-run this case".into(),
    };
    format!(
        "# nanotele demo case ({}) on {material}: {}\n# {how}\n# damping.operator_lower_bound_n_s_per_m counts {:.0} % of the grip's damping as available dissipation\n# (the demo's choice; `nanotele run` with the defaults counts none: delta_available = the device's b_m)\n\n",
        spec.key,
        spec.description,
        100.0 * OPERATOR_SHARE
    )
}

/// Render figures into `dir` and load them for the page.
fn fig_refs(figs: &[Figure], dir: &Path) -> Result<Vec<FigureRef>, OutputError> {
    figs.iter().map(|f| fig_ref(f, dir)).collect()
}

/// Run the whole pipeline into `out`; `progress` is told each step.
pub fn run_demo(
    base: &Scenario,
    out: &Path,
    opts: DemoOptions,
    progress: impl FnMut(&str),
) -> Result<DemoSummary, DemoError> {
    run_demo_until(base, out, opts, &AtomicBool::new(false), progress)
}

/// [`run_demo`], stopping before the next stage once `stop` is set: the stages done stay
/// written (each file atomically), `summary.json` says `"complete": false` and the stage,
/// and the error is [`DemoError::Interrupted`].
pub fn run_demo_until(
    base: &Scenario,
    out: &Path,
    opts: DemoOptions,
    stop: &AtomicBool,
    mut progress: impl FnMut(&str),
) -> Result<DemoSummary, DemoError> {
    let before = |stage: &'static str| -> Result<(), DemoError> {
        if stop.load(Ordering::Relaxed) {
            write_json(
                &out.join("summary.json"),
                &InterruptedDemo {
                    complete: false,
                    interrupted_before: stage,
                },
            )?;
            return Err(DemoError::Interrupted { before: stage });
        }
        Ok(())
    };
    let dirs = Dirs::create(out)?;
    let s = demo_scenario(base);

    // 1. training data on the physics environment
    before("collect")?;
    progress(&format!(
        "collecting {} runs per material on the physics environment",
        opts.runs()
    ));
    let mut c = collect::collect(&s, opts.runs(), opts.seed)?;
    collect::write(&dirs.data, &mut c)?;
    let ds = Dataset::load(&dirs.data)?;

    // 2. both networks per material
    // and, beside them, the stability and delay studies, which need no network (each run is
    // deterministic, so running them together changes nothing but the wall time)
    before("train")?;
    let jobs = train_jobs(&ds);
    for (mat, inputs) in &jobs {
        progress(&format!(
            "training the {} network on {}",
            inputs.name(),
            mat.name
        ));
    }
    let names: &[&str] = if opts.studies {
        &["zwidth", "afm"]
    } else {
        &["zwidth"]
    };
    for name in names {
        progress(&format!("the {name} stability study"));
    }
    progress("the delay studies");
    let (trained, (studies, delay)) = rayon::join(
        || train_stage(&ds, &jobs, &dirs, opts),
        || {
            rayon::join(
                || study_sections(names, &dirs, stop),
                || crate::report::delay::section(&dirs.out, opts.studies, stop),
            )
        },
    );
    let (networks, psi) = trained?;

    // 3. the environment and the velocity estimate: Fig. 3 and Fig. 10
    before("environment figures")?;
    progress("force curve and velocity estimation");
    let curves: Vec<(String, crate::experiment::force_curve::ForceCurve)> = psi
        .iter()
        .map(|p| {
            let mut m = s.clone();
            m.tip_sample.youngs_modulus_pa = p.youngs_modulus_pa;
            (p.name.clone(), force_curve(&m, 1500))
        })
        .collect();
    let curve_refs: Vec<(&str, &crate::experiment::force_curve::ForceCurve)> =
        curves.iter().map(|(n, c)| (n.as_str(), c)).collect();
    let f3 = run_figures::force_curve(
        "fig03_force_curve",
        "Fig. 3: tip force on approach and retraction",
        &curve_refs,
    );
    let vel = velocity_study::velocity_study(&s);
    velocity_study::write(&dirs.figures, &vel)?;
    let f10 = FigureRef::load(
        "Fig. 10: velocity from differentiation and from the high-gain observer",
        &format!(
            "The default run's device velocity: RMS error {:.2} mm/s differentiated, {:.2} mm/s observed (10 um encoder, T = 1 ms). Positive = toward the sample.",
            vel.summary.differentiated.rms_m_per_s * 1e3,
            vel.summary.observed.rms_m_per_s * 1e3
        ),
        &dirs.figures.join("velocity.png"),
        &dirs.figures.join("velocity.svg"),
    )?
    .under("figures");
    let environment = ProseSection {
        paragraphs: vec![format!(
            "The quasi-static force curve of the tip-sample interaction (DMT with van der Waals attraction, Fig. 3) and the velocity estimates the network is trained on (Fig. 10). The backward difference of the {:.0} um encoder jumps by whole encoder steps per sample ({:.0} mm/s at T = {} ms), so it is drawn pale under the true velocity and the high-gain observer's estimate.",
            s.device.encoder_step_m * 1e6,
            s.device.encoder_step_m / s.period_s() * 1e3,
            s.period_s() * 1e3
        )],
        figures: vec![fig_ref(&f3, &dirs.figures)?, f10],
        ..ProseSection::default()
    };

    // 4. and 5. run first, all at once: the four cases per material and the setting where the
    // margin is gone (on the 10 GPa sample, or the first); each run is independent and
    // deterministic, so running them in parallel changes nothing but the wall time
    before("material cases")?;
    let material_scenarios: Vec<Scenario> = psi
        .iter()
        .map(|p| {
            let mut m = s.clone();
            m.tip_sample.youngs_modulus_pa = p.youngs_modulus_pa;
            m
        })
        .collect();
    let margin_psi = psi
        .iter()
        .find(|p| (p.youngs_modulus_pa - 10e9).abs() < 1e6)
        .or(psi.first());
    let margin_scenario = match margin_psi {
        Some(p) => Some(margin_gone_scenario(&s, p.youngs_modulus_pa)?),
        None => None,
    };
    for p in &psi {
        progress(&format!("four cases on {}", p.name));
    }
    if margin_psi.is_some() {
        progress("the setting where the stability margin is gone");
    }
    let (material_runs, margin_runs) = rayon::join(
        || {
            material_scenarios
                .par_iter()
                .zip(&psi)
                .map(|(m, p)| {
                    let net = Psi {
                        model: &p.model,
                        scenario: m,
                        force_ratio: 1.0,
                        alpha: opts.psi_alpha,
                    };
                    perform(m, &MATERIAL_CASES, &net)
                })
                .collect::<Vec<_>>()
        },
        || {
            margin_psi.zip(margin_scenario.as_ref()).map(|(p, u)| {
                // psi was trained at the paper's force scaling: the rendered force is linear
                // in alpha_f
                let net = Psi {
                    model: &p.model,
                    scenario: &s,
                    force_ratio: u.scaling.force / s.scaling.force,
                    alpha: opts.psi_alpha,
                };
                perform(u, &MARGIN_GONE_CASES, &net)
            })
        },
    );
    let mut cases = Vec::new();
    let mut blind = Vec::new();
    let mut materials = Vec::new();
    let mut alpha_check = Vec::new();
    for ((p, m), result) in psi.iter().zip(&material_scenarios).zip(material_runs) {
        let (performed, blind_used) = result?;
        let b_fixed = blind_used.unwrap_or(0.0);
        blind.push((p.name.clone(), b_fixed));
        let first = cases.len();
        record_cases(&p.name, &performed, &dirs, &mut cases)?;
        let mine: Vec<&CaseResult> = cases[first..].iter().collect();
        for q in performed
            .iter()
            .filter(|q| IDENTIFIED_CASES.contains(&q.spec.key))
        {
            let from = match (q.spec.key, opts.psi_alpha) {
                ("a", _) => "physics, quasi-static probe",
                (_, PsiAlpha::Analytic) => "psi, analytic gradient",
                (_, PsiAlpha::Stiffness) => "psi, analytic stiffness only",
                (_, PsiAlpha::FiniteDifference) => "psi, finite differences",
            };
            alpha_check.extend(crate::experiment::alpha_check::compare(
                &p.name,
                q.spec.key,
                from,
                &q.run.rows,
            ));
        }
        let name = &p.name;
        let tr = |k: &str| trace(&performed, k);
        let figs = [
            run_figures::positions(
                &format!("{name}_positions"),
                &format!("{name}: master and slave positions, case (c)"),
                tr("c").rows,
                m.scaling.position,
            ),
            run_figures::distance(
                &format!("{name}_distance"),
                &format!("{name}: tip-surface distance"),
                &[tr("a"), tr("b"), tr("c"), tr("d")],
            ),
            run_figures::reflected_force(
                &format!("{name}_force"),
                &format!("{name}: force reflected to the operator"),
                &[tr("a"), tr("b"), tr("c"), tr("d")],
            ),
            run_figures::damping(
                &format!("{name}_damping"),
                &format!("{name}: injected damping"),
                &[tr("b"), tr("c"), tr("d")],
            ),
        ];
        let find = |k: &str| mine.iter().copied().find(|c| c.case == k);
        let delta = delta_available(m);
        let mut paragraphs = vec![
            format!(
                "Case (c) is the paper's architecture: the network renders the environment, Miller's alpha comes from it at every sample and the missing dissipation is injected. delta_available = {delta:.4} N s/m: the device's damping b_m = {} N s/m and {:.0} % of the grip's {} N s/m (damping.operator_lower_bound_n_s_per_m = {}, saved in each case's scenario; `nanotele run` with the default scenario counts b_m alone).",
                m.device.damping_n_s_per_m,
                100.0 * OPERATOR_SHARE,
                m.operator.damping_n_s_per_m,
                m.damping.operator_lower_bound_n_s_per_m
            ),
            demo_text::blind(name, b_fixed, delta, m, find("b")),
            format!(
                "Verdicts (stable as defined above the table): {}",
                demo_text::verdicts(&mine)
            ),
        ];
        if let Some(a) = find("a") {
            paragraphs.extend(demo_text::contact_physics(name, m, a));
        }
        paragraphs.extend(demo_text::networks(
            &networks
                .iter()
                .filter(|n| &n.material == name)
                .cloned()
                .collect::<Vec<_>>(),
        ));
        let figures = fig_refs(&figs, &dirs.figures)?;
        materials.push((
            name.clone(),
            ProseSection {
                paragraphs,
                definition: None,
                figures,
                reruns: reruns(name, &performed),
            },
        ));
    }

    // 5. the setting where the margin is gone, on the 10 GPa sample (or the first)
    before("margin gone")?;
    let mut margin_gone = None;
    if let (Some(p), Some(u), Some(result)) = (margin_psi, margin_scenario.as_ref(), margin_runs) {
        let (performed, _) = result?;
        let first = cases.len();
        record_cases(&p.name, &performed, &dirs, &mut cases)?;
        let mine: Vec<&CaseResult> = cases[first..].iter().collect();
        let tr = |k: &str| trace(&performed, k);
        let name = &p.name;
        let figs = [
            run_figures::reflected_force(
                "unstable_force",
                &format!("{name}, margin gone: force on the device"),
                &[
                    tr("unstable-none"),
                    tr("unstable-adaptive"),
                    tr("unstable-adaptive-psi"),
                ],
            ),
            run_figures::damping(
                "unstable_damping",
                &format!("{name}, margin gone: injected damping"),
                &[tr("unstable-adaptive"), tr("unstable-adaptive-psi")],
            ),
        ];
        let alpha_max = mine
            .iter()
            .map(|c| c.metrics.alpha_max)
            .fold(f64::NEG_INFINITY, f64::max);
        margin_gone = Some(ProseSection {
            paragraphs: vec![
                format!(
                    "The paper chose alpha_f so that the loop is stable. Here it is not: {} ({}). Miller's alpha reaches {:.3} N s/m against delta_available = {:.3} N s/m.",
                    "a 250 Hz loop, a light fingertip grip and twice the paper's force scaling",
                    UNSTABLE_SETTING.join(", "),
                    alpha_max,
                    delta_available(u)
                ),
                format!("Verdicts: {}", demo_text::verdicts(&mine)),
            ],
            definition: None,
            figures: fig_refs(&figs, &dirs.figures)?,
            reruns: reruns(name, &performed),
        });
    }

    // 6. the stability maps of the built-in studies (run beside the training, above)
    before("stability studies")?;
    let studies = studies?;

    // 6b. the delay studies (issue 13): the wall always, the AFM task with --studies
    before("delay studies")?;
    let mut delay = delay?;
    // the 10 GPa network as a local model under 100 ms, beside tdpa-2port on the physics
    if let Some(p) = psi.first() {
        let mut m = s.clone();
        m.tip_sample.youngs_modulus_pa = p.youngs_modulus_pa;
        let sets = |kind: &str| {
            [
                "channel.enabled=true".to_string(),
                "channel.delay_s=0.1".into(),
                format!("stabiliser.kind={kind}"),
                format!("damping.fd_velocity_m_per_s={PSI_FD_VELOCITY_M_PER_S}"),
            ]
        };
        let local = m.with_overrides(&sets("adaptive"))?;
        let net = || -> Result<_, DemoError> {
            let n = NeuralEnvironment::new(&p.model, &local)?;
            Ok(Box::new(move |x: f64, v: f64| {
                nanotele_core::environment::Environment::probe(&n, x, v)
            }) as Box<dyn Fn(f64, f64) -> f64 + Send>)
        };
        let l = run_loop(
            &local,
            HapticLoop::new(&local, AfmEnvironment::new(&local))
                .with_reference(AfmEnvironment::new(&local))
                .with_local_model(net()?)
                .with_alpha_model(net()?),
        );
        let two = m.with_overrides(&sets("tdpa-2port"))?;
        let two = run_loop(
            &two,
            HapticLoop::new(&two, AfmEnvironment::new(&two))
                .with_reference(AfmEnvironment::new(&two)),
        );
        use crate::report::delay::LocalRow;
        delay.local = vec![
            LocalRow::of(
                &format!("{}: trained network at the device (local model)", p.name),
                &l.summary,
            ),
            LocalRow::of(
                &format!("{}: physics across the channel, tdpa-2port", p.name),
                &two.summary,
            ),
        ];
    }
    let delay = Some(delay);

    // 7. summary and report
    before("report")?;
    let summary = DemoSummary {
        version: env!("CARGO_PKG_VERSION").into(),
        quick: opts.quick,
        seed: opts.seed,
        blind_damping_n_s_per_m: blind,
        cases,
        networks,
        alpha_check,
    };
    progress("writing the report");
    write_json(&dirs.out.join("summary.json"), &summary)?;
    let html = |e: askama::Error| OutputError::Encode {
        path: dirs.out.join("report.html").display().to_string(),
        detail: e.to_string(),
    };
    let mut sections = vec![
        RenderedSection::new(
            "cases",
            "Cases compared",
            &CasesSection {
                paragraphs: vec![format!(
                    "{}. Force RMS error: felt force (including injected damping) against the physics force at the same input. Tracking: slave against scaled master in free motion.",
                    MATERIAL_CASES
                        .iter()
                        .map(|c| format!("({}) {}", c.key, c.description))
                        .collect::<Vec<_>>()
                        .join("; ")
                )],
                criterion: demo_text::criterion(&s),
                rows: summary.cases.iter().map(case_row).collect(),
                networks: summary.networks.iter().map(network_row).collect(),
                after: vec![],
            },
        )
        .map_err(html)?,
        RenderedSection::new(
            "environment",
            "The environment and the velocity estimate",
            &environment,
        )
        .map_err(html)?,
    ];
    for (name, sec) in &materials {
        sections.push(
            RenderedSection::new(
                format!("material-{name}"),
                format!("Indentation on {name} (Figs. 11-17)"),
                sec,
            )
            .map_err(html)?,
        );
    }
    sections.push(
        RenderedSection::new(
            "alpha-check",
            "Alpha from psi against the identified alpha",
            &crate::report::html::AlphaCheckSection {
                alpha_rows: summary.alpha_check.iter().map(alpha_row).collect(),
                psi_alpha: match opts.psi_alpha {
                    PsiAlpha::Stiffness => "psi's analytic stiffness only (beta = 0)",
                    PsiAlpha::Analytic => "psi's analytic input gradient",
                    PsiAlpha::FiniteDifference => {
                        "central differences of psi over 5 mm/s and 10 um"
                    }
                }
                .into(),
            },
        )
        .map_err(html)?,
    );
    if let Some(g) = &margin_gone {
        sections.push(
            RenderedSection::new("margin-gone", "When the stability margin is gone", g)
                .map_err(html)?,
        );
    }
    for (name, sec) in &studies {
        sections.push(
            RenderedSection::new(
                format!("study-{name}"),
                format!("Stability map: {name}"),
                sec,
            )
            .map_err(html)?,
        );
    }
    if let Some(d) = delay {
        sections.push(
            RenderedSection::new(
                "delay",
                "Communication delay: stabilisers compared",
                &crate::report::delay::DelayBody { d },
            )
            .map_err(html)?,
        );
    }
    if !opts.studies {
        sections.push(
            RenderedSection::new(
                "study-afm",
                "The AFM stability study",
                &ProseSection {
                    paragraphs: vec!["Force scaling against grip damping for no, blind and adaptive damping, 192 points, about a minute: with `nanotele demo --studies`, or alone:".into()],
                    reruns: vec![Rerun {
                        what: "the afm study".into(),
                        command: "nanotele sweep --study afm --out DIR --plot".into(),
                        note: String::new(),
                    }],
                    ..ProseSection::default()
                },
            )
            .map_err(html)?,
        );
    }
    let page = DemoPage {
        command: format!("nanotele demo{}", if opts.quick { " --quick" } else { "" }),
        runs: opts.runs(),
        sections,
    };
    write_page(&dirs.out.join("report.html"), &page)?;
    Ok(summary)
}

/// The command that re-runs each case with `nanotele run` (paths relative to the demo's
/// folder), or why there is none.
fn reruns(material: &str, performed: &[Performed]) -> Vec<Rerun> {
    performed
        .iter()
        .map(|p| {
            let k = p.spec.key;
            let out = format!("--out rerun/{material}_{k}");
            let (command, note) = match (p.spec.rendered, p.spec.alpha) {
                (Rendered::Physics, AlphaFrom::Rendered) => (
                    format!("nanotele run cases/{material}_{k}.toml {out}"),
                    String::new(),
                ),
                (Rendered::Network, AlphaFrom::Rendered) => (
                    format!(
                        "nanotele run cases/{material}_{k}.toml --model models/{material}-position-velocity.json {out}"
                    ),
                    String::new(),
                ),
                (_, AlphaFrom::Network) => (
                    String::new(),
                    "none with `run`: alpha from psi while the physics is rendered is a demo-only configuration (its scenario is saved as cases/".to_string()
                        + &format!("{material}_{k}.toml)"),
                ),
            };
            Rerun {
                what: format!("({k}) {}", p.spec.description),
                command,
                note,
            }
        })
        .collect()
}

fn fig_ref(f: &Figure, dir: &Path) -> Result<FigureRef, OutputError> {
    let (png, svg) = render(f, dir)?;
    Ok(FigureRef::load(&f.title, &f.caption, &png, &svg)?.under("figures"))
}

fn case_row(c: &CaseResult) -> CaseRow {
    let m = &c.metrics;
    CaseRow {
        material: c.material.clone(),
        case: format!("({}) {}", c.case, c.description),
        stable: m.stable,
        max_penetration_nm: format!("{:.3}", m.max_penetration_m * 1e9),
        energy_generated_j: format!("{:.3e}", m.energy_generated_j),
        dissipated_by_injection_j: format!("{:.3e}", m.dissipated_by_injection_j),
        injected_damping_max: format!("{:.4}", m.injected_damping_max),
        force_rms_error_n: format!("{:.4}", m.force_rms_error_n),
        tracking_rms_error_nm: format!("{:.4}", m.tracking_rms_error_m * 1e9),
    }
}

fn alpha_row(p: &crate::experiment::alpha_check::AlphaPhase) -> crate::report::html::AlphaRow {
    // a relative error of an identified alpha near 0 (free motion) says nothing
    let pct = |v: f64, identified: f64| {
        if v.is_finite() && identified.abs() >= 1e-3 {
            format!("{:+.0} %", 100.0 * v)
        } else {
            "- (identified ~ 0)".into()
        }
    };
    crate::report::html::AlphaRow {
        material: p.material.clone(),
        case: format!("({}) {}", p.case, p.alpha_from),
        phase: p.phase.clone(),
        samples: p.samples.to_string(),
        median: format!("{:.4}", p.alpha_median),
        identified_median: format!("{:.4}", p.identified_median),
        median_error: pct(p.median_error, p.identified_median),
        p95: format!("{:.4}", p.alpha_p95),
        identified_p95: format!("{:.4}", p.identified_p95),
        p95_error: pct(p.p95_error, p.identified_p95),
        beta: format!("{:.4} / {:.4}", p.beta_median, p.identified_beta_median),
        damped: format!("{:.1} %", 100.0 * p.damped_fraction),
    }
}

fn network_row(n: &NetworkResult) -> NetworkRow {
    let pct = |v: &Reported| v.show(0, |v| format!("{:.2} %", 100.0 * v));
    let phase = |name: &str| {
        n.evaluation
            .phases
            .iter()
            .find(|p| p.phase == name)
            .map_or("-".into(), |p| pct(&p.normalised_rms))
    };
    NetworkRow {
        name: format!("{}, {}", n.material, n.inputs),
        hidden: "10".into(),
        epochs: n.epochs.to_string(),
        stop: n.stop.clone(),
        overall: pct(&n.evaluation.overall.normalised_rms),
        free: phase("free-motion"),
        vdw: phase("van-der-waals"),
        contact: phase("contact"),
        adhesion: phase("adhesion-on-retraction"),
    }
}

/// The cases as a plain-text table for the terminal.
pub fn table(summary: &DemoSummary) -> String {
    let mut t = format!(
        "{:<8} {:<22} {:>7} {:>9} {:>10} {:>10} {:>8} {:>9} {:>9}\n",
        "material",
        "case",
        "stable",
        "pen [nm]",
        "E_gen [J]",
        "E_inj [J]",
        "b* max",
        "F rms[N]",
        "trk [nm]"
    );
    for c in &summary.cases {
        let m = &c.metrics;
        t += &format!(
            "{:<8} {:<22} {:>7} {:>9.3} {:>10.3e} {:>10.3e} {:>8.4} {:>9.4} {:>9.4}\n",
            c.material,
            c.case,
            if m.stable { "yes" } else { "NO" },
            m.max_penetration_m * 1e9,
            m.energy_generated_j,
            m.dissipated_by_injection_j,
            m.injected_damping_max,
            m.force_rms_error_n,
            m.tracking_rms_error_m * 1e9
        );
    }
    for n in &summary.networks {
        t += &format!(
            "network {} {}: test NRMSE {} ({} epochs, {})\n",
            n.material,
            n.inputs,
            n.evaluation
                .overall
                .normalised_rms
                .show(0, |v| format!("{:.2} %", 100.0 * v)),
            n.epochs,
            n.stop
        );
    }
    t
}
