//! Piezo stage, eq. 3: x_s''/(2 pi f_p)^2 + x_s'/(2 pi f_p Q) + k_p x_s = tau_s - F_e, under
//! the slave P controller of eq. 4: tau_s = K (alpha_p x_m - x_s).
//!
//! Eq. 3 is a force balance with an effective mass m_p = 1/(2 pi f_p)^2 [kg] and damping
//! c_p = 1/(2 pi f_p Q) [N s/m] (the paper's normalisation, taken literally in SI units).

use crate::scenario::{SlaveControllerParams, StageLoad, StageParams};

/// The piezo stage with its P controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stage {
    /// Effective mass m_p = 1/(2 pi f_p)^2 [kg].
    pub mass: f64,
    /// Damping c_p = 1/(2 pi f_p Q) [N s/m].
    pub damping: f64,
    /// Stiffness k_p [N/m].
    pub stiffness: f64,
    /// Controller gain K [N/m].
    pub gain: f64,
    /// What load the stage feels from the tip.
    pub load: StageLoad,
}

impl Stage {
    /// Build from the scenario.
    pub fn new(p: &StageParams, c: &SlaveControllerParams) -> Self {
        let wp = 2.0 * std::f64::consts::PI * p.resonance_hz;
        Self {
            mass: 1.0 / (wp * wp),
            damping: 1.0 / (wp * p.quality_factor),
            stiffness: p.stiffness_n_per_m,
            gain: c.gain_n_per_m,
            load: p.load,
        }
    }

    /// Static gain of the closed loop from command to position, K / (K + k_p) [-].
    pub fn static_gain(&self) -> f64 {
        self.gain / (self.gain + self.stiffness)
    }

    /// Closed-loop natural angular frequency sqrt((K + k_p) / m_p) [rad/s].
    pub fn closed_loop_angular_frequency(&self) -> f64 {
        ((self.gain + self.stiffness) / self.mass).sqrt()
    }

    /// Closed-loop damping ratio c_p / (2 sqrt((K + k_p) m_p)) [-].
    pub fn closed_loop_damping_ratio(&self) -> f64 {
        self.damping / (2.0 * ((self.gain + self.stiffness) * self.mass).sqrt())
    }

    /// Controller force tau_s = K (command - x_s) [N] for a commanded position [m].
    #[inline]
    pub fn control_force(&self, command: f64, x_s: f64) -> f64 {
        self.gain * (command - x_s)
    }
}
