//! The sampled-data loop at rate 1/T (Fig. 7): read the encoder, let the operator decide the
//! intent, evaluate the environment, hold its force (zero-order hold) and integrate the
//! continuous master side exactly until the next sample. One loop serves every environment.

use crate::environment::{Environment, afm::AfmEnvironment};
use crate::experiment::task::{IndentationTask, Phase};
use crate::physics::{device::Device, device::Encoder, master::MasterSide, operator::Operator};
use crate::scenario::Scenario;
use serde::Serialize;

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
    /// Operator's intended hand position x_d [m].
    pub intent_m: f64,
    /// Scaled master command alpha_p x_m (encoder) [m].
    pub command_m: f64,
    /// Slave position x_s [m] (at the end of the virtual slave's period).
    pub slave_position_m: f64,
    /// Cantilever deflection xi [m].
    pub deflection_m: f64,
    /// Tip-surface distance h - a0 [m], negative = penetration.
    pub tip_surface_distance_m: f64,
    /// Tip force F_e [N], positive repulsive.
    pub tip_force_n: f64,
    /// Force rendered to the device along +x [N] (held over the sample).
    pub rendered_force_n: f64,
    /// Force of the operator's hand on the device F_h [N].
    pub operator_force_n: f64,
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

/// Scalar results of a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Whether the run reached its duration.
    pub complete: bool,
    /// Why it stopped early, if it did.
    pub failure: Option<Failure>,
    /// Number of samples computed.
    pub samples: usize,
    /// Largest penetration depth a0 - h at the samples [m] (0 if never in contact).
    pub max_penetration_m: f64,
    /// Smallest sampled tip force [N] (most attractive).
    pub min_tip_force_n: f64,
    /// Largest sampled tip force [N] (most repulsive).
    pub max_tip_force_n: f64,
    /// Extremes of the tip force between samples (over the integration sub-steps) [N].
    pub tip_force_range_continuous_n: (f64, f64),
    /// Largest magnitude of the force rendered to the device [N].
    pub max_device_force_n: f64,
    /// Net energy delivered by the environment into the device port, sum of f_k (x_{k+1} -
    /// x_k) [J] (positive: the environment gave energy to the device).
    pub device_energy_in_j: f64,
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

/// Run the scenario's indentation task on the augmented AFM environment.
pub fn run_indentation(s: &Scenario) -> Run {
    let env = AfmEnvironment::new(s);
    run_with(s, env)
}

/// Run the scenario's indentation task on any environment.
pub fn run_with<E: Environment>(s: &Scenario, mut env: E) -> Run {
    let t = s.period_s();
    let n = (s.task.duration_s / t).round() as usize;
    let x0 = s.device.initial_position_m;
    let mut master = MasterSide::new(Device::new(&s.device), Operator::new(&s.operator), x0, t);
    let encoder = Encoder {
        step: s.device.encoder_step_m,
    };
    let mut task = IndentationTask::new(s.task, x0);
    let mut rows = Vec::with_capacity(n);
    let mut energy = 0.0;
    let mut failure = None;
    let mut in_contact = env.penetration() >= 0.0;
    let (mut first_contact, mut last_pull_off) = (None, None);
    let mut range = (f64::INFINITY, f64::NEG_INFINITY);
    for k in 0..n {
        let time = k as f64 * t;
        let x_meas = encoder.read(master.state[0]);
        let (x_d0, x_d1, v_d) = task.update(time, t, env.penetration());
        let force = match env.step(x_meas, f64::NAN) {
            Ok(f) => f,
            Err(e) => {
                failure = Some(Failure {
                    time_s: time,
                    block: e.block,
                    detail: e.detail,
                });
                break;
            }
        };
        let rec = env.record();
        range = (
            range.0.min(rec.tip_force_range_n.0),
            range.1.max(rec.tip_force_range_n.1),
        );
        let contact = env.penetration() >= 0.0;
        if contact && !in_contact && first_contact.is_none() {
            first_contact = Some(time);
        }
        if !contact && (in_contact || rec.contact_changes > 0) && first_contact.is_some() {
            last_pull_off = Some(time);
        }
        in_contact = contact;
        rows.push(Row {
            time_s: time,
            master_position_m: master.state[0],
            master_velocity_m_per_s: master.state[1],
            encoder_position_m: x_meas,
            intent_m: x_d0,
            command_m: rec.command_m,
            slave_position_m: rec.slave_position_m,
            deflection_m: rec.deflection_m,
            tip_surface_distance_m: rec.tip_surface_distance_m,
            tip_force_n: rec.tip_force_n,
            rendered_force_n: force,
            operator_force_n: master.operator_force(force, x_d0, v_d),
            phase: task.phase,
        });
        energy += master.advance(force, x_d0, x_d1, v_d);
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
    let summary = summarise(
        &rows,
        energy,
        failure,
        first_contact,
        last_pull_off,
        range,
        &task,
    );
    Run { rows, summary }
}

fn summarise(
    rows: &[Row],
    energy: f64,
    failure: Option<Failure>,
    first_contact_s: Option<f64>,
    last_pull_off_s: Option<f64>,
    range: (f64, f64),
    task: &IndentationTask,
) -> Summary {
    let fold = |f: fn(&Row) -> f64, init: f64, pick: fn(f64, f64) -> f64| {
        rows.iter().map(f).fold(init, pick)
    };
    Summary {
        complete: failure.is_none(),
        failure,
        samples: rows.len(),
        max_penetration_m: fold(|r| -r.tip_surface_distance_m, 0.0, f64::max),
        min_tip_force_n: fold(|r| r.tip_force_n, f64::INFINITY, f64::min),
        max_tip_force_n: fold(|r| r.tip_force_n, f64::NEG_INFINITY, f64::max),
        tip_force_range_continuous_n: range,
        max_device_force_n: fold(|r| r.rendered_force_n.abs(), 0.0, f64::max),
        device_energy_in_j: energy,
        first_contact_s,
        last_pull_off_s,
        phases: task.transitions.clone(),
    }
}
