//! The sampled-data loop at rate 1/T (Fig. 7 and 8).
//!
//! [`HapticLoop`] is one sample of the controller side, the same for offline runs and the
//! real-time engine: velocity estimate, Miller's alpha of the environment around its current
//! state, the local controller's damping b*, the virtual coupling (optional), and the
//! environment's step. [`run_with`] wraps it offline: the encoder reads the simulated device,
//! the operator decides the intent, the loop's force is held (zero-order hold) and the master
//! side is propagated exactly until the next sample.

use crate::control::{
    coupling::VirtualCoupling, damping::LocalController, velocity::VelocityEstimator,
};
use crate::environment::{
    Environment, EnvironmentError, afm::AfmEnvironment, curve::CurveEnvironment,
    wall::WallEnvironment,
};
use crate::experiment::task::{IndentationTask, Phase};
use crate::passivity::miller::{FiniteDifference, alpha};
use crate::physics::{device::Device, device::Encoder, master::MasterSide, operator::Operator};
use crate::scenario::{EnvironmentKind, Scenario, TaskKind};
use serde::Serialize;

/// What the loop computed at one sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LoopOutput {
    /// Velocity estimate [m/s].
    pub velocity: f64,
    /// Miller's alpha of the environment at this sample [N s/m].
    pub alpha: f64,
    /// Local stiffness sigma [N/m].
    pub sigma: f64,
    /// Negative damping beta [N s/m].
    pub beta: f64,
    /// Injected damping b* [N s/m].
    pub injected_damping: f64,
    /// Injected force -b* v [N].
    pub injected_force: f64,
    /// Force from the environment side (through the coupling if enabled) [N].
    pub environment_force: f64,
    /// Total force to command to the device [N].
    pub force: f64,
    /// Input given to the environment (proxy position with a coupling) [m].
    pub environment_input: f64,
}

/// A model of the environment, psi as the force on the device F(x, v) [N], that supplies
/// Miller's alpha instead of the environment's own probe (the hybrid architecture: the physics
/// is rendered, a learned psi says how active it is).
pub type AlphaModel = Box<dyn Fn(f64, f64) -> f64 + Send>;

/// One sample of the controller side of the haptic loop.
pub struct HapticLoop<E: Environment> {
    /// The environment.
    pub env: E,
    period: f64,
    velocity: VelocityEstimator,
    controller: LocalController,
    coupling: Option<VirtualCoupling>,
    fd: FiniteDifference,
    alpha_model: Option<AlphaModel>,
}

impl<E: Environment> HapticLoop<E> {
    /// The loop of a scenario around environment `env`.
    pub fn new(s: &Scenario, env: E) -> Self {
        let t = s.period_s();
        let delta = delta_available(s);
        Self {
            env,
            period: t,
            velocity: VelocityEstimator::from_params(&s.velocity, t),
            controller: LocalController {
                mode: s.damping.mode,
                fixed: s.damping.fixed_n_s_per_m,
                delta_available: delta,
                margin_fraction: s.damping.margin_fraction,
                cap: s.damping.max_n_s_per_m,
            },
            coupling: s
                .coupling
                .enabled
                .then(|| VirtualCoupling::new(delta, t, s.coupling.max_iterations)),
            fd: FiniteDifference {
                dx_abs_m: s.damping.fd_position_m,
                dv_abs_m_per_s: s.damping.fd_velocity_m_per_s,
                ..FiniteDifference::default()
            },
            alpha_model: None,
        }
    }

    /// Take Miller's alpha from `model` (force on the device F(x, v) [N]) instead of the
    /// environment's probe.
    pub fn with_alpha_model(mut self, model: AlphaModel) -> Self {
        self.alpha_model = Some(model);
        self
    }

    /// The local controller.
    pub fn controller(&self) -> &LocalController {
        &self.controller
    }

    /// One sample: `x` is the measured device position [m]. Returns the force to hold.
    pub fn sample(&mut self, x: f64) -> Result<LoopOutput, EnvironmentError> {
        let v = self.velocity.update(x);
        self.sample_given_velocity(x, v)
    }

    /// One sample with the velocity measured by the device `v` [m/s] in place of the
    /// estimate (the real-time engine, when the driver sends one); the estimator still sees
    /// `x`, so later [`sample`](Self::sample) calls difference against it.
    pub fn sample_with_velocity(&mut self, x: f64, v: f64) -> Result<LoopOutput, EnvironmentError> {
        self.velocity.update(x);
        self.sample_given_velocity(x, v)
    }

    fn sample_given_velocity(&mut self, x: f64, v: f64) -> Result<LoopOutput, EnvironmentError> {
        let input = match &self.coupling {
            Some(c) => c.proxy(x, |xp| self.env.probe(xp, v)),
            None => x,
        };
        let a = match &self.alpha_model {
            Some(m) => alpha(m, input, v, self.period, &self.fd),
            None => alpha(
                |xx, vv| self.env.probe(xx, vv),
                input,
                v,
                self.period,
                &self.fd,
            ),
        }
        .map(|a| (a.alpha_n_s_per_m, a.sigma_n_per_m, a.beta_n_s_per_m))
        .unwrap_or((f64::NAN, f64::NAN, f64::NAN));
        let b = self.controller.damping(a.0);
        let f_env = self.env.step(input, v)?;
        let environment_force = match &self.coupling {
            Some(c) => c.force(x, input),
            None => f_env,
        };
        let injected_force = -b * v;
        Ok(LoopOutput {
            velocity: v,
            alpha: a.0,
            sigma: a.1,
            beta: a.2,
            injected_damping: b,
            injected_force,
            environment_force,
            force: environment_force + injected_force,
            environment_input: input,
        })
    }
}

/// The dissipation available without injection, delta_available [N s/m], computed (not typed
/// in) from the blocks' transfer functions: the OSP index of the device admittance
/// 1/(m_m s + b_m), or, when a lower bound of the operator's damping is counted, of the device
/// in feedback with the arm impedance (m_h s^2 + b_lb s + k_h)/s (appendix II, lemma 6). Falls
/// back to the sum of the dampings if the frequency-domain test fails.
pub fn delta_available(s: &Scenario) -> f64 {
    use crate::passivity::{lemmas::operator_device_dissipation, tf::Tf};
    let (m, b) = (s.device.mass_kg, s.device.damping_n_s_per_m);
    let lb = s.damping.operator_lower_bound_n_s_per_m;
    let fallback = b + lb;
    let device = match Tf::mass_damper(m, b) {
        Ok(d) => d,
        Err(_) => return fallback,
    };
    if lb > 0.0 {
        Tf::mass_spring_damper_impedance(s.operator.mass_kg, lb, s.operator.stiffness_n_per_m)
            .and_then(|z| operator_device_dissipation(&device, &z))
            .map_or(fallback, |d| d.delta)
    } else {
        device.osp_index().map_or(fallback, |i| i.value)
    }
}

/// One row of the time series: one sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Row {
    /// Sample time t_k [s].
    pub time_s: f64,
    /// Master (device) position x_m [m].
    pub master_position_m: f64,
    /// Master velocity [m/s].
    pub master_velocity_m_per_s: f64,
    /// Encoder reading of x_m [m].
    pub encoder_position_m: f64,
    /// Velocity estimate from the encoder [m/s].
    pub velocity_estimate_m_per_s: f64,
    /// Operator's intended hand position x_d [m].
    pub intent_m: f64,
    /// Scaled master command alpha_p x_m (encoder) [m] (AFM), or the environment input.
    pub command_m: f64,
    /// Slave position x_s [m] (at the end of the virtual slave's period).
    pub slave_position_m: f64,
    /// Cantilever deflection xi [m].
    pub deflection_m: f64,
    /// Tip-surface distance h - a0 [m], negative = penetration.
    pub tip_surface_distance_m: f64,
    /// Tip force F_e [N], positive repulsive.
    pub tip_force_n: f64,
    /// Force of the environment side on the device along +x [N].
    pub rendered_force_n: f64,
    /// Force the physics AFM chain renders for the same input [N] (equal to the rendered
    /// force on the AFM environment; the reference when a surrogate is rendered; NaN without
    /// a physics chain).
    pub reference_force_n: f64,
    /// Injected damping force -b* v [N].
    pub injected_force_n: f64,
    /// Total force commanded to the device [N] (held over the sample).
    pub device_force_n: f64,
    /// Force of the operator's hand on the device F_h [N].
    pub operator_force_n: f64,
    /// Miller's alpha at this sample [N s/m].
    pub alpha_n_s_per_m: f64,
    /// Injected damping b* [N s/m].
    pub injected_damping_n_s_per_m: f64,
    /// Cumulative energy the environment side delivered into the device port [J].
    pub environment_port_energy_j: f64,
    /// Cumulative energy the operator delivered into the device port [J] (observer
    /// T sum F_h v).
    pub operator_port_energy_j: f64,
    /// Task phase.
    pub phase: Phase,
}

/// Where and why a run stopped early.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Failure {
    /// Time of the sample at which the state left its bounds [s].
    pub time_s: f64,
    /// Block that diverged.
    pub block: String,
    /// What was out of bounds.
    pub detail: String,
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "run diverged at t = {:.6} s in the {}: {}",
            self.time_s, self.block, self.detail
        )
    }
}

/// The stability verdict and its evidence (criterion in `docs/model.md`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stability {
    /// Stable: no divergence, bounded energy, no sustained oscillation after contact.
    pub stable: bool,
    /// The run did not diverge.
    pub no_divergence: bool,
    /// energy_generated_j stayed within the bound.
    pub energy_bounded: bool,
    /// Largest RMS of the device velocity about its 20 ms moving average over the 100 ms
    /// windows of the first half of the time after the first contact [m/s].
    pub early_oscillation_rms_m_per_s: f64,
    /// The same RMS in the last window [m/s].
    pub last_oscillation_rms_m_per_s: f64,
    /// That RMS stayed under the threshold.
    pub no_sustained_oscillation: bool,
}

/// Scalar results of a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Whether the run reached its duration.
    pub complete: bool,
    /// Why it stopped early, if it did.
    pub failure: Option<Failure>,
    /// Number of samples computed.
    pub samples: usize,
    /// Stable by the documented criterion.
    pub stable: bool,
    /// The criterion's parts.
    pub stability: Stability,
    /// Largest penetration depth at the samples [m] (0 if never in contact).
    pub max_penetration_m: f64,
    /// Smallest sampled tip force [N] (most attractive).
    pub min_tip_force_n: f64,
    /// Largest sampled tip force [N] (most repulsive).
    pub max_tip_force_n: f64,
    /// Extremes of the tip force between samples (over the integration sub-steps) [N].
    pub tip_force_range_continuous_n: (f64, f64),
    /// Largest magnitude of the force of the environment side on the device [N].
    pub max_device_force_n: f64,
    /// Net energy delivered by the environment side into the device port over the run,
    /// sum of f_k (x_{k+1} - x_k) [J] (positive: the environment gave energy to the device).
    pub device_energy_in_j: f64,
    /// Largest net energy the environment side has put out at any time [J].
    pub energy_generated_j: f64,
    /// Largest Miller alpha over the run [N s/m].
    pub alpha_max: f64,
    /// Dissipation counted as available without injection, from the blocks' transfer
    /// functions [N s/m].
    pub delta_available_n_s_per_m: f64,
    /// Largest injected damping [N s/m].
    pub injected_damping_max: f64,
    /// Mean injected damping over all samples [N s/m].
    pub injected_damping_mean: f64,
    /// Energy dissipated by the injected damping, -sum f_inj (x_{k+1} - x_k) [J].
    pub dissipated_by_injection_j: f64,
    /// Time of the first snap-in (first sample in contact) [s].
    pub first_contact_s: Option<f64>,
    /// Time of the last pull-off (last sample that left contact) [s].
    pub last_pull_off_s: Option<f64>,
    /// Task phases entered, with their start times [s].
    pub phases: Vec<(Phase, f64)>,
}

/// A whole run: the rows and the summary.
#[derive(Debug, Clone)]
pub struct Run {
    /// One row per sample.
    pub rows: Vec<Row>,
    /// Scalar results.
    pub summary: Summary,
}

/// Errors in setting a run up (before any sample).
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    /// The curve file of a tabulated environment.
    #[error(transparent)]
    Curve(#[from] crate::environment::curve::CurveError),
}

/// Run the scenario's task on the environment its `[environment]` section selects.
pub fn run(s: &Scenario) -> Result<Run, SetupError> {
    Ok(match s.environment.kind {
        EnvironmentKind::Afm => run_with(s, AfmEnvironment::new(s)),
        EnvironmentKind::Wall => run_with(s, WallEnvironment::new(&s.wall)),
        EnvironmentKind::Curve => run_with(s, CurveEnvironment::from_params(&s.curve)?),
    })
}

/// Run the scenario's indentation task on the augmented AFM environment.
pub fn run_indentation(s: &Scenario) -> Run {
    run_with(s, AfmEnvironment::new(s))
}

/// Run the scenario's task on any environment.
pub fn run_with<E: Environment>(s: &Scenario, env: E) -> Run {
    run_loop(s, HapticLoop::new(s, env))
}

/// Run the scenario's task through a prepared loop (e.g. one with an alpha model).
pub fn run_loop<E: Environment>(s: &Scenario, mut lp: HapticLoop<E>) -> Run {
    let t = s.period_s();
    let n = (s.task.duration_s / t).round() as usize;
    let x0 = s.device.initial_position_m;
    let mut master = MasterSide::new(Device::new(&s.device), Operator::new(&s.operator), x0, t);
    let encoder = Encoder {
        step: s.device.encoder_step_m,
    };
    let mut task = IndentationTask::new(s.task, x0);
    let push = s.operator.push_n;
    let mut rows = Vec::with_capacity(n);
    let (mut e_env, mut e_op, mut e_inj) = (0.0, 0.0, 0.0);
    let mut generated = 0.0f64;
    let mut failure = None;
    let mut in_contact = lp.env.penetration() >= 0.0;
    let (mut first_contact, mut last_pull_off) = (None, None);
    let mut range = (f64::INFINITY, f64::NEG_INFINITY);
    for k in 0..n {
        let time = k as f64 * t;
        let x_meas = encoder.read(master.state[0]);
        let (x_d0, x_d1, v_d) = match s.task.kind {
            TaskKind::Indentation => task.update(time, t, lp.env.penetration()),
            TaskKind::Hold => (x0, x0, 0.0),
        };
        let out = match lp.sample(x_meas) {
            Ok(o) => o,
            Err(e) => {
                failure = Some(Failure {
                    time_s: time,
                    block: e.block,
                    detail: e.detail,
                });
                break;
            }
        };
        let rec = lp.env.record();
        range = (
            range.0.min(rec.tip_force_range_n.0),
            range.1.max(rec.tip_force_range_n.1),
        );
        let contact = lp.env.penetration() >= 0.0;
        if contact && !in_contact && first_contact.is_none() {
            first_contact = Some(time);
        }
        if !contact && (in_contact || rec.contact_changes > 0) && first_contact.is_some() {
            last_pull_off = Some(time);
        }
        in_contact = contact;
        let f_hand = master.operator_force(out.force + push, x_d0, v_d) + push;
        rows.push(Row {
            time_s: time,
            master_position_m: master.state[0],
            master_velocity_m_per_s: master.state[1],
            encoder_position_m: x_meas,
            velocity_estimate_m_per_s: out.velocity,
            intent_m: x_d0,
            command_m: rec.command_m,
            slave_position_m: rec.slave_position_m,
            deflection_m: rec.deflection_m,
            tip_surface_distance_m: rec.tip_surface_distance_m,
            tip_force_n: rec.tip_force_n,
            rendered_force_n: out.environment_force,
            reference_force_n: rec.reference_force_n,
            injected_force_n: out.injected_force,
            device_force_n: out.force,
            operator_force_n: f_hand,
            alpha_n_s_per_m: out.alpha,
            injected_damping_n_s_per_m: out.injected_damping,
            environment_port_energy_j: e_env,
            operator_port_energy_j: e_op,
            phase: task.phase,
        });
        e_op += f_hand * master.state[1] * t;
        let x_before = master.state[0];
        master.advance(out.force + push, x_d0, x_d1, v_d);
        let dx = master.state[0] - x_before;
        e_env += out.environment_force * dx;
        e_inj += out.injected_force * dx;
        generated = generated.max(e_env);
        let (x, v) = (master.state[0], master.state[1]);
        if !(x.is_finite() && v.is_finite() && x.abs() < 1.0 && v.abs() < 100.0) {
            failure = Some(Failure {
                time_s: time + t,
                block: "haptic device".into(),
                detail: format!("x_m = {x:.3e} m, v_m = {v:.3e} m/s (bounds 1 m, 100 m/s)"),
            });
            break;
        }
    }
    let stability = stability(s, &rows, failure.is_none(), generated, first_contact);
    let fold = |f: fn(&Row) -> f64, init: f64, pick: fn(f64, f64) -> f64| {
        rows.iter().map(f).filter(|v| !v.is_nan()).fold(init, pick)
    };
    let nrows = rows.len().max(1) as f64;
    let summary = Summary {
        complete: failure.is_none(),
        failure,
        samples: rows.len(),
        stable: stability.stable,
        stability,
        max_penetration_m: fold(|r| -r.tip_surface_distance_m, 0.0, f64::max),
        min_tip_force_n: fold(|r| r.tip_force_n, f64::INFINITY, f64::min),
        max_tip_force_n: fold(|r| r.tip_force_n, f64::NEG_INFINITY, f64::max),
        tip_force_range_continuous_n: range,
        max_device_force_n: fold(|r| r.rendered_force_n.abs(), 0.0, f64::max),
        device_energy_in_j: e_env,
        energy_generated_j: generated,
        alpha_max: fold(|r| r.alpha_n_s_per_m, f64::NEG_INFINITY, f64::max),
        delta_available_n_s_per_m: lp.controller().delta_available,
        injected_damping_max: fold(|r| r.injected_damping_n_s_per_m, 0.0, f64::max),
        injected_damping_mean: rows
            .iter()
            .map(|r| r.injected_damping_n_s_per_m)
            .sum::<f64>()
            / nrows,
        dissipated_by_injection_j: 0.0 - e_inj, // not -e_inj: no "-0" in outputs
        first_contact_s: first_contact,
        last_pull_off_s: last_pull_off,
        phases: task.transitions.clone(),
    };
    Run { rows, summary }
}

/// The documented stability criterion: no divergence; the energy the environment put out
/// stays under `stability.energy_bound_j`; and no sustained oscillation after contact. For the
/// last, the time after the first contact (the whole run without contact) is cut into 100 ms
/// windows and in each the RMS of the device velocity about its 20 ms moving average is taken;
/// the oscillation is sustained when the last window's RMS exceeds
/// `stability.oscillation_threshold_m_per_s` and has not decayed to half the largest RMS of
/// the first half of the windows.
fn stability(
    s: &Scenario,
    rows: &[Row],
    complete: bool,
    generated: f64,
    first_contact: Option<f64>,
) -> Stability {
    let t = s.period_s();
    let v: Vec<f64> = rows.iter().map(|r| r.master_velocity_m_per_s).collect();
    let half = ((0.010 / t).round() as usize).max(1);
    let start = first_contact.map_or(0, |tc| ((tc / t) as usize).min(v.len()));
    let win = ((0.1 / t).round() as usize).max(1);
    let mut rms = Vec::new();
    let mut i = start;
    while i + win <= v.len() {
        let mut sum = 0.0;
        for j in i..i + win {
            let (a, b) = (j.saturating_sub(half), (j + half + 1).min(v.len()));
            let mean = v[a..b].iter().sum::<f64>() / (b - a) as f64;
            sum += (v[j] - mean).powi(2);
        }
        rms.push((sum / win as f64).sqrt());
        i += win;
    }
    let last = rms.last().copied().unwrap_or(0.0);
    let early = rms[..rms.len().div_ceil(2)]
        .iter()
        .copied()
        .fold(0.0, f64::max);
    let sustained = last > s.stability.oscillation_threshold_m_per_s && last > 0.5 * early;
    let energy_bounded = generated <= s.stability.energy_bound_j;
    Stability {
        stable: complete && energy_bounded && !sustained,
        no_divergence: complete,
        energy_bounded,
        early_oscillation_rms_m_per_s: early,
        last_oscillation_rms_m_per_s: last,
        no_sustained_oscillation: !sustained,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delta_available_is_computed_from_the_blocks() {
        // device alone: OSP index of 1/(m s + b) is b
        let s = Scenario::default();
        assert!(
            (delta_available(&s) - 0.01).abs() < 1e-6 * 0.01,
            "{}",
            delta_available(&s)
        );
        // with 2 N s/m of the grip counted: b + b_lb (lemma 6, exact for this pair)
        let s =
            Scenario::load(None, &["damping.operator_lower_bound_n_s_per_m=2.0".into()]).unwrap();
        assert!(
            (delta_available(&s) - 2.01).abs() < 1e-3 * 2.01,
            "{}",
            delta_available(&s)
        );
    }
}
