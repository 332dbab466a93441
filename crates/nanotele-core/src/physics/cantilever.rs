//! AFM cantilever, eq. 1: m_c xi'' + b_c xi' + k_c xi = -F_e(h), with the deflection xi
//! positive toward the sample and the damping read as in the notes (Q about 673 at 150 kHz).

use crate::scenario::CantileverParams;

/// The cantilever as a lumped mass-spring-damper.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cantilever {
    /// m_c [kg].
    pub mass: f64,
    /// k_c [N/m].
    pub stiffness: f64,
    /// b_c [N s/m].
    pub damping: f64,
}

impl Cantilever {
    /// Build from the scenario.
    pub fn new(p: &CantileverParams) -> Self {
        Self {
            mass: p.mass_kg,
            stiffness: p.stiffness_n_per_m,
            damping: p.damping_n_s_per_m,
        }
    }

    /// Undamped natural angular frequency sqrt(k_c / m_c) [rad/s].
    pub fn natural_angular_frequency(&self) -> f64 {
        (self.stiffness / self.mass).sqrt()
    }

    /// Quality factor m_c w_n / b_c [-].
    pub fn quality_factor(&self) -> f64 {
        self.mass * self.natural_angular_frequency() / self.damping
    }

    /// Acceleration xi'' [m/s^2] for deflection `xi`, its rate `w` and tip force `f_e`.
    #[inline]
    pub fn acceleration(&self, xi: f64, w: f64, f_e: f64) -> f64 {
        (-self.stiffness * xi - self.damping * w - f_e) / self.mass
    }
}
