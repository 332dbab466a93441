//! Tip-sample interaction force, eq. 2 of the paper (DMT contact with van der Waals
//! attraction), behind a small trait so that other force laws can be added, and the optional
//! capillary meniscus (reading notes: it forms at contact and breaks at a rupture separation).
//!
//! Sign convention: `h` is the tip-sample separation [m]; the force `F_e` [N] is positive when
//! repulsive (it pushes the tip away from the sample, toward smaller deflection).

use crate::scenario::TipSampleParams;

/// A conservative tip-sample force law F_e(h).
pub trait TipSampleForce {
    /// Force F_e(h) [N], positive repulsive.
    fn force(&self, h: f64) -> f64;
    /// Gradient dF_e/dh [N/m]. Note that the contact stiffness felt against penetration is
    /// `-gradient`.
    fn gradient(&self, h: f64) -> f64;
    /// Interaction potential U(h) = integral of F_e from h to infinity [J], so that
    /// F_e = -dU/dh... with our sign: dU/dh = -F_e.
    fn potential(&self, h: f64) -> f64;
    /// Separation at which contact begins [m].
    fn contact_separation(&self) -> f64;
}

/// DMT force law (eq. 2 as read in the notes):
/// h > a0: F_e = -H R / (6 h^2);
/// h <= a0: F_e = -H R / (6 a0^2) + (4/3) E* sqrt(R) (a0 - h)^(3/2), E* = E / (1 - nu^2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dmt {
    /// H R / 6 [J m].
    hr6: f64,
    /// a0 [m].
    a0: f64,
    /// (4/3) E* sqrt(R) [N/m^1.5].
    hertz: f64,
}

impl Dmt {
    /// Build from the scenario's tip-sample section.
    pub fn new(p: &TipSampleParams) -> Self {
        let e_star = p.youngs_modulus_pa / (1.0 - p.poisson_ratio * p.poisson_ratio);
        Self {
            hr6: p.hamaker_j * p.tip_radius_m / 6.0,
            a0: p.intermolecular_distance_m,
            hertz: 4.0 / 3.0 * e_star * p.tip_radius_m.sqrt(),
        }
    }

    /// Contact stiffness dF_e/d(penetration) [N/m] at penetration depth `d` = a0 - h >= 0:
    /// 2 E* sqrt(R) sqrt(d).
    pub fn contact_stiffness_at_depth(&self, d: f64) -> f64 {
        1.5 * self.hertz * d.max(0.0).sqrt()
    }

    /// Separation of the jump to contact of a cantilever of stiffness `k_c` [N/m]: where the
    /// van der Waals gradient H R / (3 h^3) equals k_c.
    pub fn jump_to_contact_separation(&self, k_c: f64) -> f64 {
        (2.0 * self.hr6 / k_c).cbrt()
    }

    /// Adhesion (pull-off) force magnitude H R / (6 a0^2) [N].
    pub fn adhesion_force(&self) -> f64 {
        self.hr6 / (self.a0 * self.a0)
    }
}

impl TipSampleForce for Dmt {
    #[inline]
    fn force(&self, h: f64) -> f64 {
        if h > self.a0 {
            -self.hr6 / (h * h)
        } else {
            let d = self.a0 - h;
            -self.hr6 / (self.a0 * self.a0) + self.hertz * d * d.sqrt()
        }
    }

    #[inline]
    fn gradient(&self, h: f64) -> f64 {
        if h > self.a0 {
            2.0 * self.hr6 / (h * h * h)
        } else {
            -1.5 * self.hertz * (self.a0 - h).sqrt()
        }
    }

    fn potential(&self, h: f64) -> f64 {
        if h > self.a0 {
            -self.hr6 / h
        } else {
            // U(a0) - integral_{a0}^{h} F_e dh' ... with dU/dh = -F_e:
            // U(h) = U(a0) + integral_h^{a0} F_e dh'.
            let d = self.a0 - h;
            -self.hr6 / self.a0 - self.hr6 / (self.a0 * self.a0) * d
                + self.hertz * 0.4 * d * d * d.sqrt()
        }
    }

    fn contact_separation(&self) -> f64 {
        self.a0
    }
}

/// Capillary meniscus: a constant attraction 4 pi R gamma_sl that exists only while the
/// meniscus is formed. It forms when the tip touches (h <= a0) and breaks when the separation
/// exceeds the rupture distance on retraction. Non-conservative by design (hysteresis).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Meniscus {
    /// Meniscus force magnitude 4 pi R gamma_sl [N].
    pub force_n: f64,
    /// Contact separation a0 [m].
    pub a0: f64,
    /// Rupture separation [m].
    pub rupture_m: f64,
    /// Whether the meniscus is currently formed.
    pub formed: bool,
}

impl Meniscus {
    /// Build from the scenario (force 0 when gamma_sl = 0: never acts).
    pub fn new(p: &TipSampleParams) -> Self {
        Self {
            force_n: 4.0 * std::f64::consts::PI * p.tip_radius_m * p.surface_energy_j_per_m2,
            a0: p.intermolecular_distance_m,
            rupture_m: p.meniscus_rupture_m,
            formed: false,
        }
    }

    /// Whether the meniscus can act at all.
    #[inline]
    pub fn enabled(&self) -> bool {
        self.force_n > 0.0
    }

    /// Update the formed/broken state for separation `h`.
    #[inline]
    pub fn update(&mut self, h: f64) {
        if h <= self.a0 {
            self.formed = true;
        } else if h > self.rupture_m {
            self.formed = false;
        }
    }

    /// Its contribution to F_e [N] (negative: attraction) in the current state.
    #[inline]
    pub fn force(&self) -> f64 {
        if self.formed { -self.force_n } else { 0.0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn dmt(e: f64) -> Dmt {
        Dmt::new(&TipSampleParams {
            youngs_modulus_pa: e,
            ..TipSampleParams::default()
        })
    }

    #[test]
    fn force_at_a0_is_minus_33_3_nn() {
        // H R / (6 a0^2) = 1e-19 * 20e-9 / (6 * 1e-20) = 33.33 nN (reading notes check).
        let d = dmt(10e9);
        assert_relative_eq!(d.force(0.1e-9), -33.333e-9, max_relative = 1e-4);
        assert_relative_eq!(d.adhesion_force(), 33.333e-9, max_relative = 1e-4);
    }

    #[test]
    fn contact_stiffness_at_2_5_nm() {
        // 2 E* sqrt(R) sqrt(d), E* = E / 0.96 (notes: 147.3 and 14.73 N/m).
        assert_relative_eq!(
            dmt(10e9).contact_stiffness_at_depth(2.5e-9),
            147.3,
            epsilon = 0.05
        );
        assert_relative_eq!(
            dmt(1e9).contact_stiffness_at_depth(2.5e-9),
            14.73,
            epsilon = 0.005
        );
        // and it is minus the gradient of the force law
        let d = dmt(10e9);
        assert_relative_eq!(-d.gradient(0.1e-9 - 2.5e-9), 147.3, epsilon = 0.05);
    }

    #[test]
    fn jump_to_contact_near_0_255_nm() {
        let d = dmt(10e9);
        let h = d.jump_to_contact_separation(40.0);
        assert!((h - 0.255e-9).abs() < 0.002e-9, "h = {h}");
        assert_relative_eq!(d.gradient(h), 40.0, max_relative = 1e-9);
    }

    #[test]
    fn force_is_continuous_at_contact_and_gradient_matches() {
        let d = dmt(10e9);
        let a0 = 0.1e-9;
        assert_relative_eq!(d.force(a0 + 1e-18), d.force(a0), max_relative = 1e-6);
        for &h in &[5e-9, 1e-9, 0.3e-9, 0.05e-9, -1e-9, -2.4e-9] {
            let dh = 1e-15;
            let fd = (d.force(h + dh) - d.force(h - dh)) / (2.0 * dh);
            assert_relative_eq!(d.gradient(h), fd, max_relative = 1e-5);
        }
    }

    #[test]
    fn potential_derivative_is_minus_force() {
        let d = dmt(1e9);
        for &h in &[5e-9, 1e-9, 0.3e-9, 0.05e-9, -1e-9, -2.4e-9] {
            let dh = 1e-15;
            let du = (d.potential(h + dh) - d.potential(h - dh)) / (2.0 * dh);
            assert_relative_eq!(du, -d.force(h), max_relative = 1e-5);
        }
        assert_relative_eq!(
            d.potential(0.1e-9 + 1e-20),
            d.potential(0.1e-9),
            max_relative = 1e-9
        );
    }

    #[test]
    fn meniscus_hysteresis() {
        let mut m = Meniscus::new(&TipSampleParams {
            surface_energy_j_per_m2: 0.072,
            ..TipSampleParams::default()
        });
        assert!(m.enabled());
        m.update(1e-9);
        assert_eq!(m.force(), 0.0, "no meniscus before first contact");
        m.update(0.05e-9);
        assert!(m.force() < 0.0);
        m.update(1.5e-9);
        assert!(m.force() < 0.0, "still formed below rupture");
        m.update(2.5e-9);
        assert_eq!(m.force(), 0.0);
        // 4 pi R gamma = 4 pi 20e-9 0.072 = 18.1 nN
        assert_relative_eq!(m.force_n, 18.096e-9, max_relative = 1e-3);
    }
}
