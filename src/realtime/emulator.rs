//! A simulated device and operator standing in for hardware: the master side, encoder and
//! indentation task of the offline run, stepped one driver tick at a time.
//!
//! Per tick k: [`EmulatedDevice::measure`] lets the operator decide the intent from the
//! penetration last displayed and reads the encoder (the position to send);
//! [`EmulatedDevice::advance`] holds the force of the engine's reply over the period and
//! propagates the device and hand exactly. Given the reply to each tick's packet, this is the
//! offline run's sequence of operations, so the trajectory is the offline run's. A real
//! device applies a force when it arrives instead, a fraction of a period later.

use crate::experiment::task::{IndentationTask, Phase};
use crate::physics::{device::Device, device::Encoder, master::MasterSide, operator::Operator};
use crate::scenario::{Scenario, TaskKind};

/// The emulated device and operator.
#[derive(Debug, Clone)]
pub struct EmulatedDevice {
    master: MasterSide,
    encoder: Encoder,
    task: IndentationTask,
    kind: TaskKind,
    x0: f64,
    push: f64,
    period: f64,
    k: u64,
    intent: (f64, f64, f64),
    penetration: f64,
    force: f64,
}

impl EmulatedDevice {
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
            intent: (x0, x0, 0.0),
            penetration: f64::NEG_INFINITY,
            force: 0.0,
        }
    }

    /// Start tick k: the operator picks the intent over the coming period, and the encoder is
    /// read. Returns the encoder position [m] to send.
    pub fn measure(&mut self) -> f64 {
        let time = self.k as f64 * self.period;
        self.intent = match self.kind {
            TaskKind::Indentation => self.task.update(time, self.period, self.penetration),
            TaskKind::Hold => (self.x0, self.x0, 0.0),
        };
        self.encoder.read(self.master.state[0])
    }

    /// End the tick: hold `reply` = (force [N], displayed penetration [m]) over the period, or
    /// the last force if no reply came in time.
    pub fn advance(&mut self, reply: Option<(f64, f64)>) {
        if let Some((f, p)) = reply {
            self.force = f;
            if p.is_finite() {
                self.penetration = p;
            }
        }
        let (x_d0, x_d1, v_d) = self.intent;
        self.master.advance(self.force + self.push, x_d0, x_d1, v_d);
        self.k += 1;
    }

    /// Device position [m] and velocity [m/s].
    pub fn state(&self) -> (f64, f64) {
        (self.master.state[0], self.master.state[1])
    }

    /// Ticks done.
    pub fn ticks(&self) -> u64 {
        self.k
    }

    /// Task phase.
    pub fn phase(&self) -> Phase {
        self.task.phase
    }

    /// Whether the task is over (back at the start and holding).
    pub fn done(&self) -> bool {
        self.kind == TaskKind::Indentation && self.task.phase == Phase::Hold
    }
}
