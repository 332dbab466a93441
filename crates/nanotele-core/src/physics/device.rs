//! Haptic device (master), eq. 5: m_m x_m'' + b_m x_m' = tau_m + F_h, and its encoder.

use crate::scenario::DeviceParams;

/// The 1-DOF haptic device.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Device {
    /// Moving mass m_m [kg].
    pub mass: f64,
    /// Viscous damping b_m [N s/m].
    pub damping: f64,
}

impl Device {
    /// Build from the scenario.
    pub fn new(p: &DeviceParams) -> Self {
        Self {
            mass: p.mass_kg,
            damping: p.damping_n_s_per_m,
        }
    }
}

/// A position encoder with a uniform quantisation step (0 = ideal sensor).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Encoder {
    /// Quantisation step [m].
    pub step: f64,
}

impl Encoder {
    /// Read a position [m]: rounded to the nearest multiple of the step.
    #[inline]
    pub fn read(&self, x: f64) -> f64 {
        if self.step > 0.0 {
            (x / self.step).round() * self.step
        } else {
            x
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encoder_quantises_to_nearest_count() {
        let e = Encoder { step: 1e-5 };
        assert!((e.read(2.4e-5) - 2e-5).abs() < 1e-18);
        assert!((e.read(2.6e-5) - 3e-5).abs() < 1e-18);
        assert!((e.read(-2.6e-5) + 3e-5).abs() < 1e-18);
        for k in 0..1000 {
            let x = k as f64 * 1.37e-7 - 5e-5;
            assert!((e.read(x) - x).abs() <= 0.5e-5 + 1e-18);
        }
        assert_eq!(Encoder { step: 0.0 }.read(1.234e-7), 1.234e-7);
    }
}
