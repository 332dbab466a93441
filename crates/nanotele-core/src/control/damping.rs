//! The local controller (section 4.2.3, eq. 15 as the notes read it): the damping injected
//! into the device, b*_k, applied as the force -b*_k v_k with v_k the velocity estimate.
//!
//! - `none`: b* = 0;
//! - `fixed`: b* = a constant ("blind" damping, sized for the worst sample of the task);
//! - `adaptive`: b*_k = min(cap, alpha_k - delta_available + margin) where alpha_k exceeds the
//!   available dissipation delta_available, else 0. The margin is a fraction of alpha_k, so
//!   that where damping is injected the total dissipation is (1 + margin_fraction) alpha_k.

use crate::passivity::miller::injected_damping;

pub use crate::scenario::DampingMode;

/// The local controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalController {
    /// Mode.
    pub mode: DampingMode,
    /// Damping in `fixed` mode [N s/m].
    pub fixed: f64,
    /// Dissipation available without injection, delta_available [N s/m].
    pub delta_available: f64,
    /// Margin as a fraction of alpha [-].
    pub margin_fraction: f64,
    /// Largest damping injected [N s/m].
    pub cap: f64,
}

impl LocalController {
    /// Damping to inject [N s/m] given this sample's alpha [N s/m].
    #[inline]
    pub fn damping(&self, alpha: f64) -> f64 {
        match self.mode {
            DampingMode::None => 0.0,
            DampingMode::Fixed => self.fixed.min(self.cap),
            DampingMode::Adaptive => {
                let margin = self.margin_fraction * alpha.max(0.0);
                injected_damping(alpha, self.delta_available, margin, self.cap).unwrap_or(self.cap)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adaptive_damping_covers_the_deficit_with_margin() {
        let c = LocalController {
            mode: DampingMode::Adaptive,
            fixed: 0.0,
            delta_available: 0.01,
            margin_fraction: 0.1,
            cap: 1.0,
        };
        assert_eq!(c.damping(0.005), 0.0);
        assert!((c.damping(0.11) - 0.111).abs() < 1e-12); // deficit 0.1 + 10 % of alpha
        assert_eq!(c.damping(50.0), 1.0);
        // a non-finite alpha is treated as the worst case
        assert_eq!(c.damping(f64::NAN), 1.0);
        let f = LocalController {
            mode: DampingMode::Fixed,
            fixed: 0.3,
            ..c
        };
        assert_eq!(f.damping(0.0), 0.3);
        let n = LocalController {
            mode: DampingMode::None,
            ..c
        };
        assert_eq!(n.damping(10.0), 0.0);
    }
}
