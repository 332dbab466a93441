//! A simulated device and operator standing in for hardware: the offline run's
//! [`Plant`] (device, hand, encoder, task), stepped one driver tick at a time.
//!
//! Per tick k: [`EmulatedDevice::measure`] lets the operator decide the intent from the
//! penetration last displayed and reads the encoder (the position to send);
//! [`EmulatedDevice::advance`] holds the force of the engine's reply over the period and
//! propagates the device and hand exactly. Given the reply to each tick's packet, this is the
//! offline run's sequence of operations, so the trajectory is the offline run's. A real
//! device applies a force when it arrives instead, a fraction of a period later.

use nanotele_core::scenario::Scenario;
use nanotele_core::sim::{Plant, task::Phase};

/// The emulated device and operator: a [`Plant`] plus what a driver holds between replies.
#[derive(Debug, Clone)]
pub struct EmulatedDevice {
    plant: Plant,
    penetration: f64,
    force: f64,
}

impl EmulatedDevice {
    /// The device, hand and task of scenario `s`, at rest at the initial position.
    pub fn new(s: &Scenario) -> Self {
        Self {
            plant: Plant::new(s),
            penetration: f64::NEG_INFINITY,
            force: 0.0,
        }
    }

    /// Start tick k: the operator picks the intent over the coming period, and the encoder is
    /// read. Returns the encoder position [m] to send.
    pub fn measure(&mut self) -> f64 {
        self.plant.measure(self.penetration).encoder_position_m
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
        self.plant.advance(self.force);
    }

    /// Device position [m] and velocity [m/s].
    pub fn state(&self) -> (f64, f64) {
        self.plant.state()
    }

    /// Ticks done.
    pub fn ticks(&self) -> u64 {
        self.plant.samples()
    }

    /// Task phase.
    pub fn phase(&self) -> Phase {
        self.plant.phase()
    }

    /// Whether the task is over (back at the start and holding).
    pub fn done(&self) -> bool {
        self.plant.done()
    }
}
