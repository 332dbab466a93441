//! The device side of the loop (Fig. 7, left): the haptic device gripped by the operator's
//! hand, the encoder that measures it, and the operator's task that decides the intent.
//!
//! One sample k is two calls, in the diagram's order: [`Plant::measure`] (the operator picks
//! the intent over the coming period from the penetration shown, the encoder reads the
//! device; the position to hand to the controller side) and [`Plant::advance`] (the force the
//! controller side returned is held over the period, zero-order hold, and the device and hand
//! are propagated exactly). Offline runs ([`run_loop`](super::run_loop)) and the real-time
//! engine's emulated driver use the same plant, so their trajectories are the same.

use super::task::{IndentationTask, Phase};
use crate::physics::{device::Device, device::Encoder, master::MasterSide, operator::Operator};
use crate::scenario::{Scenario, TaskKind};

/// The intent over one period: hand target at its start and end [m] and its speed [m/s].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intent {
    /// x_d at the start of the period [m].
    pub start_m: f64,
    /// x_d at the end of the period [m].
    pub end_m: f64,
    /// v_d over the period [m/s].
    pub speed_m_per_s: f64,
}

/// What [`Plant::measure`] returns at the start of a sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Sample time t_k [s].
    pub time_s: f64,
    /// Encoder reading of the device position [m]: what the controller side sees.
    pub encoder_position_m: f64,
    /// The intent the operator chose for this period.
    pub intent: Intent,
}

/// The device left its bounds (1 m, 100 m/s) or became non-finite.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("x_m = {position_m:.3e} m, v_m = {velocity_m_per_s:.3e} m/s (bounds 1 m, 100 m/s)")]
pub struct DeviceOutOfBounds {
    /// Device position [m].
    pub position_m: f64,
    /// Device velocity [m/s].
    pub velocity_m_per_s: f64,
}

/// Device, hand, encoder and task, stepped one sample at a time.
#[derive(Debug, Clone)]
pub struct Plant {
    master: MasterSide,
    encoder: Encoder,
    task: IndentationTask,
    kind: TaskKind,
    x0: f64,
    push: f64,
    period: f64,
    k: u64,
    intent: Intent,
}

impl Plant {
    /// The device, hand and task of scenario `s`, at rest at the initial position.
    pub fn new(s: &Scenario) -> Self {
        let t = s.period_s();
        let x0 = s.device.initial_position_m;
        Self {
            master: MasterSide::new(Device::new(&s.device), Operator::new(&s.operator), x0, t),
            encoder: Encoder {
                step: s.device.encoder_step_m,
            },
            task: IndentationTask::new(s.task, x0),
            kind: s.task.kind,
            x0,
            push: s.operator.push_n,
            period: t,
            k: 0,
            intent: Intent {
                start_m: x0,
                end_m: x0,
                speed_m_per_s: 0.0,
            },
        }
    }

    /// Start sample k: the operator decides the intent over the coming period from the
    /// penetration depth shown to them (`shown_penetration_m`, positive in contact), and the
    /// encoder reads the device.
    pub fn measure(&mut self, shown_penetration_m: f64) -> Measurement {
        let time = self.time_s();
        let (start_m, end_m, speed_m_per_s) = match self.kind {
            TaskKind::Indentation => self.task.update(time, self.period, shown_penetration_m),
            TaskKind::Hold => (self.x0, self.x0, 0.0),
        };
        self.intent = Intent {
            start_m,
            end_m,
            speed_m_per_s,
        };
        Measurement {
            time_s: time,
            encoder_position_m: self.encoder.read(self.master.state[0]),
            intent: self.intent,
        }
    }

    /// Force of the operator's hand on the device at the start of the period, F_h [N] (the
    /// constant push included), when the loop holds `force` [N].
    pub fn hand_force(&self, force: f64) -> f64 {
        let i = self.intent;
        self.master
            .operator_force(force + self.push, i.start_m, i.speed_m_per_s)
            + self.push
    }

    /// End sample k: hold `force` [N] (from the controller side) over the period and propagate
    /// the device and hand exactly. Returns the device displacement over the period [m].
    pub fn advance(&mut self, force: f64) -> f64 {
        let i = self.intent;
        let before = self.master.state[0];
        self.master
            .advance(force + self.push, i.start_m, i.end_m, i.speed_m_per_s);
        self.k += 1;
        self.master.state[0] - before
    }

    /// Whether the device is within its bounds (finite, |x| < 1 m, |v| < 100 m/s).
    pub fn check_bounds(&self) -> Result<(), DeviceOutOfBounds> {
        let (x, v) = self.state();
        if x.is_finite() && v.is_finite() && x.abs() < 1.0 && v.abs() < 100.0 {
            Ok(())
        } else {
            Err(DeviceOutOfBounds {
                position_m: x,
                velocity_m_per_s: v,
            })
        }
    }

    /// Device position [m] and velocity [m/s].
    pub fn state(&self) -> (f64, f64) {
        (self.master.state[0], self.master.state[1])
    }

    /// Time of the next sample [s].
    pub fn time_s(&self) -> f64 {
        self.k as f64 * self.period
    }

    /// Samples done.
    pub fn samples(&self) -> u64 {
        self.k
    }

    /// Current task phase.
    pub fn phase(&self) -> Phase {
        self.task.phase
    }

    /// Task phases entered so far, with their start times [s].
    pub fn transitions(&self) -> &[(Phase, f64)] {
        &self.task.transitions
    }

    /// Whether the task is over (an indentation back at the start and holding).
    pub fn done(&self) -> bool {
        self.kind == TaskKind::Indentation && self.task.phase == Phase::Hold
    }
}
