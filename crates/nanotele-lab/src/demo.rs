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
use crate::experiment::dataset::{Dataset, DatasetError};
use crate::experiment::force_curve::force_curve;
use crate::experiment::learn::{self, Evaluation, Inputs, LearnError, TrainRequest};
use crate::experiment::velocity_study;
use crate::figure::{Figure, render};
use crate::output::{OutputError, write_csv, write_json};
use crate::report::html::{CaseRow, FigureRef, NetworkRow, ReportPage, Section, write_report};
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
use serde::Serialize;
use std::path::{Path, PathBuf};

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
}

/// Options of the demo.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DemoOptions {
    /// Small and fast: fewer runs, thinner training data, one restart, fewer epochs.
    pub quick: bool,
    /// Seed of the design of experiments and of the training.
    pub seed: u64,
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
    }
}

/// Run the demo, writing into `out`; `progress` receives one line per step.
pub fn run_demo(
    base: &Scenario,
    out: &Path,
    opts: DemoOptions,
    mut progress: impl FnMut(&str),
) -> Result<DemoSummary, DemoError> {
    std::fs::create_dir_all(out).map_err(|source| OutputError::Io {
        path: out.display().to_string(),
        source,
    })?;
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

    progress(&format!(
        "collecting {} runs per material on the physics environment",
        opts.runs()
    ));
    let mut c = collect::collect(&s, opts.runs(), opts.seed)?;
    let data_dir = out.join("dataset");
    collect::write(&data_dir, &mut c)?;
    let ds = Dataset::load(&data_dir)?;

    let models_dir = out.join("models");
    std::fs::create_dir_all(&models_dir).map_err(|source| OutputError::Io {
        path: models_dir.display().to_string(),
        source,
    })?;
    let mut networks = Vec::new();
    let mut psi: Vec<(String, f64, ModelFile)> = Vec::new();
    for mat in ds.metadata.materials.clone() {
        for inputs in [Inputs::Position, Inputs::PositionVelocity] {
            progress(&format!(
                "training the {} network on {}",
                inputs.name(),
                mat.name
            ));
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
            };
            let trained = learn::train_network(&ds, &req, |_| {})?;
            let path = models_dir.join(format!("{}-{}.json", mat.name, inputs.name()));
            crate::output::save_model(&trained.model, &path)?;
            let (evaluation, _) = learn::evaluate(
                &ds,
                &trained.model,
                &path.display().to_string(),
                Some(&mat.name),
                Some(inputs),
            )?;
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
                psi.push((mat.name.clone(), mat.youngs_modulus_pa, trained.model));
            }
        }
    }

    let figs_dir = out.join("figures");
    std::fs::create_dir_all(&figs_dir).map_err(|source| OutputError::Io {
        path: figs_dir.display().to_string(),
        source,
    })?;
    let cases_dir = out.join("cases");
    std::fs::create_dir_all(&cases_dir).map_err(|source| OutputError::Io {
        path: cases_dir.display().to_string(),
        source,
    })?;
    let mut cases = Vec::new();
    let mut blind = Vec::new();
    let mut sections = Vec::new();
    // Fig. 3 and Fig. 10
    progress("force curve and velocity estimation");
    let mut curves = Vec::new();
    for (name, e, _) in &psi {
        let mut m = s.clone();
        m.tip_sample.youngs_modulus_pa = *e;
        curves.push((name.clone(), force_curve(&m, 1500)));
    }
    let curve_refs: Vec<(&str, &crate::experiment::force_curve::ForceCurve)> =
        curves.iter().map(|(n, c)| (n.as_str(), c)).collect();
    let f3 = run_figures::force_curve(
        "fig03_force_curve",
        "Fig. 3: tip force on approach and retraction",
        &curve_refs,
    );
    let vel = velocity_study::velocity_study(&s);
    velocity_study::write(&figs_dir, &vel)?;
    let f10 = FigureRef::load(
        "Fig. 10: velocity from differentiation and from the high-gain observer",
        &format!(
            "The default run's device velocity: RMS error {:.2} mm/s differentiated, {:.2} mm/s observed (10 um encoder, T = 1 ms). Positive = toward the sample.",
            vel.summary.differentiated.rms_m_per_s * 1e3,
            vel.summary.observed.rms_m_per_s * 1e3
        ),
        &figs_dir.join("velocity.png"),
        &figs_dir.join("velocity.svg"),
    )?;
    sections.push(Section {
        heading: "The environment and the velocity estimate".into(),
        text: "The quasi-static force curve of the tip-sample interaction (DMT with van der Waals attraction) and the velocity estimates the network is trained on.".into(),
        figures: vec![fig_ref(&f3, &figs_dir)?, f10],
    });

    for (name, e, model) in &psi {
        let mut m = s.clone();
        m.tip_sample.youngs_modulus_pa = *e;
        progress(&format!("four cases on {name}"));
        let delta = delta_available(&m);
        // (a) physics, no damping
        let a = run_loop(&m, HapticLoop::new(&m, AfmEnvironment::new(&m)));
        // (c) the neural environment with adaptive damping from psi
        let mut mc = m.clone();
        mc.damping.mode = DampingMode::Adaptive;
        let net = NeuralEnvironment::new(model, &mc)?;
        let cenv = Shadowed {
            rendered: net.clone(),
            shadow: AfmEnvironment::new(&mc),
        };
        let c = run_loop(&mc, HapticLoop::new(&mc, cenv));
        // (d) physics rendered, alpha from psi
        let net_d = net.clone();
        let d = run_loop(
            &mc,
            HapticLoop::new(&mc, AfmEnvironment::new(&mc)).with_alpha_model(Box::new(
                move |x, v| nanotele_core::environment::Environment::probe(&net_d, x, v),
            )),
        );
        // (b) blind damping: enough for the worst sample of the task, at all times
        // the worst alpha any of the controllers saw over the task
        let worst = a
            .summary
            .alpha_max
            .max(c.summary.alpha_max)
            .max(d.summary.alpha_max);
        let b_fixed = ((1.0 + m.damping.margin_fraction) * worst - delta).max(0.0);
        blind.push((name.clone(), b_fixed));
        let mut mb = m.clone();
        mb.damping.mode = DampingMode::Fixed;
        mb.damping.fixed_n_s_per_m = b_fixed;
        let b = run_loop(&mb, HapticLoop::new(&mb, AfmEnvironment::new(&mb)));
        let runs = [
            ("a", "physics, no added damping", &a, &m),
            ("b", "physics, fixed blind damping", &b, &mb),
            (
                "c",
                "neural environment psi(x, v), adaptive damping from psi (the paper)",
                &c,
                &mc,
            ),
            (
                "d",
                "physics rendered, adaptive damping with alpha from psi (hybrid)",
                &d,
                &mc,
            ),
        ];
        for (key, desc, run, sc) in runs {
            write_csv(&cases_dir.join(format!("{name}_{key}.csv")), &run.rows)?;
            cases.push(CaseResult {
                material: name.clone(),
                case: key.into(),
                description: desc.into(),
                metrics: metrics(sc, run),
            });
        }
        let lab = |k: &str| format!("({k})");
        let figs = [
            run_figures::positions(
                &format!("{name}_positions"),
                &format!("{name}: master and scaled slave positions, case (c)"),
                &c.rows,
                m.scaling.position,
            ),
            run_figures::distance(
                &format!("{name}_distance"),
                &format!("{name}: tip-surface distance"),
                &[
                    (&lab("c"), &c.rows),
                    (&lab("a"), &a.rows),
                    (&lab("d"), &d.rows),
                ],
            ),
            run_figures::reflected_force(
                &format!("{name}_force"),
                &format!("{name}: force reflected to the operator"),
                &[(&lab("c"), &c.rows), (&lab("a"), &a.rows)],
            ),
            run_figures::damping(
                &format!("{name}_damping"),
                &format!("{name}: injected damping"),
                &[
                    (&lab("c"), &c.rows),
                    (&lab("d"), &d.rows),
                    (&lab("b"), &b.rows),
                ],
            ),
        ];
        let mut refs = Vec::new();
        for f in &figs {
            refs.push(fig_ref(f, &figs_dir)?);
        }
        sections.push(Section {
            heading: format!("Indentation on {name} (Figs. 11-17)"),
            text: format!(
                "Case (c) is the paper's architecture: the network renders the environment, Miller's alpha comes from it at every sample and the missing dissipation is injected. Blind damping (b) is {b_fixed:.4} N s/m at all times. delta_available = {delta:.4} N s/m (the device's damping and 40 % of the grip's, from their transfer functions)."
            ),
            figures: refs,
        });
    }

    // the setting where the margin is gone
    if let Some((name, e, model)) = psi
        .iter()
        .find(|p| (p.1 - 10e9).abs() < 1e6)
        .or(psi.first())
    {
        progress("the setting where the stability margin is gone");
        let sets: Vec<String> = UNSTABLE_SETTING.iter().map(|x| x.to_string()).collect();
        let mut s0 = s.clone();
        s0.damping.operator_lower_bound_n_s_per_m = 0.0;
        let mut u = s0.with_overrides(&sets)?;
        u.tip_sample.youngs_modulus_pa = *e;
        u.damping.operator_lower_bound_n_s_per_m = OPERATOR_SHARE * u.operator.damping_n_s_per_m;
        let none = run_loop(&u, HapticLoop::new(&u, AfmEnvironment::new(&u)));
        let mut ua = u.clone();
        ua.damping.mode = DampingMode::Adaptive;
        let phys = run_loop(&ua, HapticLoop::new(&ua, AfmEnvironment::new(&ua)));
        // psi was trained at the paper's force scaling: the rendered force is linear in alpha_f
        let ratio = u.scaling.force / s.scaling.force;
        let net = NeuralEnvironment::new(model, &s)?;
        let hyb = run_loop(
            &ua,
            HapticLoop::new(&ua, AfmEnvironment::new(&ua)).with_alpha_model(Box::new(
                move |x, v| ratio * nanotele_core::environment::Environment::probe(&net, x, v),
            )),
        );
        for (key, desc, run, sc) in [
            (
                "unstable-none",
                "margin gone: physics, no added damping",
                &none,
                &u,
            ),
            (
                "unstable-adaptive",
                "margin gone: physics, adaptive damping (physics alpha)",
                &phys,
                &ua,
            ),
            (
                "unstable-adaptive-psi",
                "margin gone: physics, adaptive damping with alpha from psi",
                &hyb,
                &ua,
            ),
        ] {
            write_csv(&cases_dir.join(format!("{name}_{key}.csv")), &run.rows)?;
            cases.push(CaseResult {
                material: name.clone(),
                case: key.into(),
                description: desc.into(),
                metrics: metrics(sc, run),
            });
        }
        let figs = [
            run_figures::reflected_force(
                "unstable_force",
                &format!("{name}, margin gone: force on the device"),
                &[("no damping", &none.rows), ("adaptive", &phys.rows)],
            ),
            run_figures::damping(
                "unstable_damping",
                &format!("{name}, margin gone: injected damping"),
                &[
                    ("adaptive (physics alpha)", &phys.rows),
                    ("adaptive (alpha from psi)", &hyb.rows),
                ],
            ),
        ];
        let mut refs = Vec::new();
        for f in &figs {
            refs.push(fig_ref(f, &figs_dir)?);
        }
        sections.push(Section {
            heading: "When the stability margin is gone".into(),
            text: "The paper chose alpha_f so that the loop is stable. Here it is not: a 250 Hz loop, a light fingertip grip (0.02 kg, 0.5 N s/m) and twice the paper's force scaling make alpha = sigma T / 2 exceed what device and hand dissipate. Without damping the contact chatters and the environment puts out energy; with adaptive damping it settles.".into(),
            figures: refs,
        });
    }

    let summary = DemoSummary {
        version: env!("CARGO_PKG_VERSION").into(),
        quick: opts.quick,
        seed: opts.seed,
        blind_damping_n_s_per_m: blind,
        cases,
        networks,
    };
    progress("writing the report");
    write_json(&out.join("summary.json"), &summary)?;
    let page = ReportPage {
        title: "nanotele: stable nano-telemanipulation by adaptive tuning of the haptic interface dissipation".into(),
        intro: format!(
            "The design procedure of Samadzade et al. (Fig. 9), reproduced by `nanotele demo{}`: {} training runs per material recorded on the physics environment, two networks trained per material by Levenberg-Marquardt, then the indentation task in four cases per material.",
            if opts.quick { " --quick" } else { "" },
            opts.runs()
        ),
        cases_text: "(a) physics, no added damping; (b) physics, fixed blind damping sized for the worst alpha of the task; (c) the neural environment psi(x, v) with adaptive damping from psi (the paper); (d) physics rendered with adaptive damping from psi. Force RMS error: felt force (including injected damping) against the physics force at the same input. Tracking: slave against scaled master in free motion.".into(),
        rows: summary.cases.iter().map(case_row).collect(),
        networks: summary.networks.iter().map(network_row).collect(),
        sections,
    };
    write_report(&out.join("report.html"), &page)?;
    Ok(summary)
}

fn fig_ref(f: &Figure, dir: &Path) -> Result<FigureRef, OutputError> {
    let (png, svg) = render(f, dir)?;
    let svg_rel: PathBuf = Path::new("figures").join(svg.file_name().unwrap_or_default());
    let mut r = FigureRef::load(&f.title, &f.caption, &png, &svg)?;
    r.svg = svg_rel.display().to_string();
    Ok(r)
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

fn network_row(n: &NetworkResult) -> NetworkRow {
    let pct = |v: f64| format!("{:.2} %", 100.0 * v);
    let phase = |name: &str| {
        n.evaluation
            .phases
            .iter()
            .find(|p| p.phase == name)
            .map_or("-".into(), |p| pct(p.normalised_rms))
    };
    NetworkRow {
        name: format!("{}, {}", n.material, n.inputs),
        hidden: "10".into(),
        epochs: n.epochs.to_string(),
        stop: n.stop.clone(),
        overall: pct(n.evaluation.overall.normalised_rms),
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
            "network {} {}: test NRMSE {:.2} % ({} epochs, {})\n",
            n.material,
            n.inputs,
            100.0 * n.evaluation.overall.normalised_rms,
            n.epochs,
            n.stop
        );
    }
    t
}
