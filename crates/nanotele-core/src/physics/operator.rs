//! Passive human operator: a hand of mass m_h that grips the device, pulled toward the
//! intended hand trajectory x_d(t) by a grip spring-damper (k_h, b_h):
//! F_h = k_h (x_d - x_m) + b_h (v_d - v_m) - m_h x_m''. The paper (section 4.2.4) assumes a
//! passive operator and gives no values; ours are documented in the scenario.

use crate::scenario::OperatorParams;

/// The operator's arm and grip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Operator {
    /// Hand mass m_h [kg].
    pub mass: f64,
    /// Grip damping b_h [N s/m].
    pub damping: f64,
    /// Grip stiffness k_h [N/m].
    pub stiffness: f64,
}

impl Operator {
    /// Build from the scenario.
    pub fn new(p: &OperatorParams) -> Self {
        Self {
            mass: p.mass_kg,
            damping: p.damping_n_s_per_m,
            stiffness: p.stiffness_n_per_m,
        }
    }

    /// Force of the grip spring-damper toward the intent [N] (without the hand's inertia).
    #[inline]
    pub fn grip_force(&self, x_d: f64, v_d: f64, x: f64, v: f64) -> f64 {
        self.stiffness * (x_d - x) + self.damping * (v_d - v)
    }
}
