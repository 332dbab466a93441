//! Force modification of section 2.3, as the reading notes take it:
//! eq. 6 transparency F_t = (K_s / K_eq) F_e with K_eq = K_s k_c / (K_s + k_c) (springs in
//! series); eq. 7 comfortable stiffness k_map = k_min + (k_max - k_min)(K_s - k_e_min) /
//! (k_e_max - k_e_min), F_ct = (k_map / K_s) F_t; eq. 8 scaling tau_m = -alpha_f F_ct.
//! K_s is the DMT contact stiffness at the reference penetration (2.5 nm).

use crate::physics::tip_sample::Dmt;
use crate::scenario::Scenario;
use serde::Serialize;

/// The constant gains of the force modification chain.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ForceModification {
    /// Surface stiffness K_s at the reference penetration [N/m].
    pub surface_stiffness_n_per_m: f64,
    /// Series stiffness of cantilever and surface K_eq [N/m].
    pub series_stiffness_n_per_m: f64,
    /// Mapped comfortable stiffness k_map [N/m] (clamped to [k_min, k_max]).
    pub mapped_stiffness_n_per_m: f64,
    /// F_ct / F_e [-].
    pub gain: f64,
    /// Force scaling alpha_f [-].
    pub force_scaling: f64,
}

impl ForceModification {
    /// Compute the gains for a scenario.
    pub fn new(s: &Scenario) -> Self {
        let m = &s.force_modification;
        let k_s = Dmt::new(&s.tip_sample).contact_stiffness_at_depth(m.reference_penetration_m);
        let k_c = s.cantilever.stiffness_n_per_m;
        let k_eq = k_s * k_c / (k_s + k_c);
        let k_map = (m.k_min_n_per_m
            + (m.k_max_n_per_m - m.k_min_n_per_m) * (k_s - m.k_e_min_n_per_m)
                / (m.k_e_max_n_per_m - m.k_e_min_n_per_m))
            .clamp(m.k_min_n_per_m, m.k_max_n_per_m);
        let mut gain = 1.0;
        if m.transparency {
            gain *= k_s / k_eq;
        }
        if m.comfort_map {
            gain *= k_map / k_s;
        }
        Self {
            surface_stiffness_n_per_m: k_s,
            series_stiffness_n_per_m: k_eq,
            mapped_stiffness_n_per_m: k_map,
            gain,
            force_scaling: s.scaling.force,
        }
    }

    /// Force rendered to the device [N] for a tip force F_e [N]: -alpha_f F_ct (a repulsive
    /// tip force pushes the master back).
    #[inline]
    pub fn rendered(&self, f_e: f64) -> f64 {
        -self.force_scaling * self.gain * f_e
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn paper_gains_for_both_samples() {
        // 10 GPa: K_s = 147.3, K_eq = 147.3*40/187.3 = 31.46, k_map = 40 + 160 (147.3 - 0.002)
        // / 1999.998 = 51.78 (reading notes: about 52); gain k_map / K_eq = 1.646.
        let m = ForceModification::new(&Scenario::default());
        assert_relative_eq!(m.series_stiffness_n_per_m, 31.46, epsilon = 0.01);
        assert_relative_eq!(m.mapped_stiffness_n_per_m, 51.78, epsilon = 0.01);
        assert_relative_eq!(m.gain, 51.78 / 31.46, max_relative = 1e-3);
        // 1 GPa: K_s = 14.73, K_eq = 10.77, k_map = 41.18 (notes: about 41).
        let mut s = Scenario::default();
        s.tip_sample.youngs_modulus_pa = 1e9;
        let m = ForceModification::new(&s);
        assert_relative_eq!(m.series_stiffness_n_per_m, 10.77, epsilon = 0.01);
        assert_relative_eq!(m.mapped_stiffness_n_per_m, 41.18, epsilon = 0.01);
        // a repulsive tip force pushes the master back (negative)
        assert!(m.rendered(1e-7) < 0.0);
    }

    #[test]
    fn switches_off_each_stage() {
        let mut s = Scenario::default();
        s.force_modification.comfort_map = false;
        let m = ForceModification::new(&s);
        assert_relative_eq!(
            m.gain,
            m.surface_stiffness_n_per_m / m.series_stiffness_n_per_m,
            max_relative = 1e-12
        );
        s.force_modification.transparency = false;
        assert_eq!(ForceModification::new(&s).gain, 1.0);
    }
}
