//! Tip-sample interaction force, eq. 2 of the paper (DMT contact with van der Waals
//! attraction), behind a small trait so that other force laws slot in: Hertz, JKR and
//! Maugis-Dugdale ([`adhesive`]), a viscoelastic sample ([`viscoelastic`]), chosen by
//! `tip_sample.model` through [`ContactLaw`]; Tabor's parameter that says which applies; and the
//! optional capillary meniscus (reading notes: it forms at contact and breaks at a rupture
//! separation), which adds to whichever law is chosen.
//!
//! Sign convention: `h` is the tip-sample separation [m]; the force `F_e` [N] is positive when
//! repulsive (it pushes the tip away from the sample, toward smaller deflection).

pub mod adhesive;
pub mod viscoelastic;

pub use adhesive::{Adhesive, MaugisUnits};
pub use viscoelastic::Viscoelastic;

use crate::scenario::{ContactModel, TipSampleParams};
use std::f64::consts::PI;

/// A tip-sample force law F_e(h), possibly with an internal state (a contact that forms and
/// breaks at different separations, a relaxing sample). The state changes only in
/// [`TipSampleForce::update`], called by the slave side after each accepted sub-step; between
/// updates the force is a function of h alone. The defaults are those of a conservative,
/// memoryless law.
pub trait TipSampleForce {
    /// Force F_e(h) [N], positive repulsive.
    fn force(&self, h: f64) -> f64;
    /// Gradient dF_e/dh [N/m]. Note that the contact stiffness felt against penetration is
    /// `-gradient`.
    fn gradient(&self, h: f64) -> f64;
    /// Interaction potential U(h) = integral of F_e from h to infinity [J], so that
    /// F_e = -dU/dh... with our sign: dU/dh = -F_e. For a law with a state, that of the
    /// current state.
    fn potential(&self, h: f64) -> f64;
    /// Separation at which contact begins (out of contact) or ends (in contact) [m].
    fn contact_separation(&self) -> f64;
    /// Force and gradient together (one table look-up for the tabulated laws).
    #[inline]
    fn force_and_gradient(&self, h: f64) -> (f64, f64) {
        (self.force(h), self.gradient(h))
    }
    /// Whether the force at a given h changes with time between events (a sample with a
    /// memory, such as the viscoelastic one).
    #[inline]
    fn has_memory(&self) -> bool {
        false
    }
    /// Whether reaching `h` would change the law's contact state (an event the slave side
    /// resolves with fine sub-steps).
    #[inline]
    fn event_at(&self, _h: f64) -> bool {
        false
    }
    /// Advance the internal state to separation `h`, reached after `dt` [s].
    #[inline]
    fn update(&mut self, _h: f64, _dt: f64) {}
    /// Energy dissipated in the sample so far [J] (hysteresis jumps, viscous losses).
    #[inline]
    fn dissipated_j(&self) -> f64 {
        0.0
    }
}

/// Work of adhesion w = H / (12 pi a0^2) [J/m^2]: the value that makes DMT's pull-off
/// 2 pi w R equal eq. 2's H R / (6 a0^2) (Israelachvili, *Intermolecular and Surface Forces*,
/// ch. 13).
pub fn work_of_adhesion(p: &TipSampleParams) -> f64 {
    p.hamaker_j / (12.0 * PI * p.intermolecular_distance_m.powi(2))
}

/// Reduced modulus E* = E / (1 - nu^2) [Pa] (rigid tip; reading notes).
pub fn reduced_modulus(p: &TipSampleParams) -> f64 {
    p.youngs_modulus_pa / (1.0 - p.poisson_ratio * p.poisson_ratio)
}

/// Tabor's parameter mu = (R w^2 / (E*^2 z0^3))^(1/3) with z0 = a0 [-] (Tabor 1977; Johnson &
/// Greenwood 1997): DMT applies for mu < 0.1, JKR for mu > 5.
pub fn tabor_parameter(p: &TipSampleParams) -> f64 {
    let w = work_of_adhesion(p);
    let e = reduced_modulus(p);
    (p.tip_radius_m * w * w / (e * e * p.intermolecular_distance_m.powi(3))).cbrt()
}

/// Maugis' transition parameter lambda = `maugis_lambda_per_tabor` mu [-].
pub fn maugis_lambda(p: &TipSampleParams) -> f64 {
    p.maugis_lambda_per_tabor * tabor_parameter(p)
}

/// Which contact law applies to a sample, as written to `summary.json` and `force_curve.json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ContactRegime {
    /// The chosen law (`tip_sample.model`).
    pub model: &'static str,
    /// Tabor's parameter mu = (R w^2 / (E*^2 a0^3))^(1/3) [-].
    pub tabor_parameter: f64,
    /// Work of adhesion w = H / (12 pi a0^2) [J/m^2].
    pub work_of_adhesion_j_per_m2: f64,
    /// Reduced modulus E* = E / (1 - nu^2) [Pa].
    pub reduced_modulus_pa: f64,
    /// Maugis' lambda = `maugis_lambda_per_tabor` mu [-] (used by maugis-dugdale).
    pub maugis_lambda: f64,
    /// One line when the chosen law is outside its regime, else null.
    pub regime_note: Option<String>,
}

impl ContactRegime {
    /// From the scenario's tip-sample section.
    pub fn of(p: &TipSampleParams) -> Self {
        Self {
            model: p.model.name(),
            tabor_parameter: tabor_parameter(p),
            work_of_adhesion_j_per_m2: work_of_adhesion(p),
            reduced_modulus_pa: reduced_modulus(p),
            maugis_lambda: maugis_lambda(p),
            regime_note: regime_note(p),
        }
    }
}

/// Tabor's mu below which DMT applies.
pub const DMT_TABOR_MAX: f64 = 0.1;
/// Tabor's mu above which JKR applies.
pub const JKR_TABOR_MIN: f64 = 5.0;

/// One line when the chosen model is outside the regime where it applies, else `None`.
pub fn regime_note(p: &TipSampleParams) -> Option<String> {
    let mu = tabor_parameter(p);
    let w = work_of_adhesion(p);
    let name = p.model.name();
    match p.model {
        ContactModel::Dmt if mu >= DMT_TABOR_MAX => Some(format!(
            "note: tip_sample.model = {name} is outside its regime: Tabor mu = {mu:.3} (DMT needs mu < {DMT_TABOR_MAX}); maugis-dugdale covers every mu"
        )),
        ContactModel::Jkr if mu <= JKR_TABOR_MIN => Some(format!(
            "note: tip_sample.model = {name} is outside its regime: Tabor mu = {mu:.3} (JKR needs mu > {JKR_TABOR_MIN}); maugis-dugdale covers every mu"
        )),
        ContactModel::Hertz | ContactModel::Viscoelastic if w > 0.0 => Some(format!(
            "note: tip_sample.model = {name} ignores adhesion: w = {w:.3} J/m^2, Tabor mu = {mu:.3}, DMT pull-off {:.1} nN",
            2.0 * PI * w * p.tip_radius_m * 1e9
        )),
        _ => None,
    }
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

/// Hertz: an elastic sphere on a half-space without adhesion (Hertz 1882; Johnson, *Contact
/// Mechanics*, 1985, sec. 4.2): F_e = (4/3) E* sqrt(R) d^(3/2) for d = a0 - h > 0, else 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hertz {
    /// a0 [m].
    a0: f64,
    /// (4/3) E* sqrt(R) [N/m^1.5].
    hertz: f64,
}

impl Hertz {
    /// Build from the scenario's tip-sample section.
    pub fn new(p: &TipSampleParams) -> Self {
        Self {
            a0: p.intermolecular_distance_m,
            hertz: 4.0 / 3.0 * reduced_modulus(p) * p.tip_radius_m.sqrt(),
        }
    }
}

impl TipSampleForce for Hertz {
    #[inline]
    fn force(&self, h: f64) -> f64 {
        if h >= self.a0 {
            0.0
        } else {
            let d = self.a0 - h;
            self.hertz * d * d.sqrt()
        }
    }

    #[inline]
    fn gradient(&self, h: f64) -> f64 {
        if h >= self.a0 {
            0.0
        } else {
            -1.5 * self.hertz * (self.a0 - h).sqrt()
        }
    }

    fn potential(&self, h: f64) -> f64 {
        if h >= self.a0 {
            0.0
        } else {
            let d = self.a0 - h;
            self.hertz * 0.4 * d * d * d.sqrt()
        }
    }

    fn contact_separation(&self) -> f64 {
        self.a0
    }
}

/// The force law of `tip_sample.model`, one enum so that the slave side stays one type.
#[derive(Debug, Clone, PartialEq)]
pub enum ContactLaw {
    /// DMT (eq. 2).
    Dmt(Dmt),
    /// Hertz, no adhesion.
    Hertz(Hertz),
    /// JKR or Maugis-Dugdale.
    Adhesive(Adhesive),
    /// Hertzian contact on a standard linear solid.
    Viscoelastic(Viscoelastic),
}

impl ContactLaw {
    /// The law `model` with the parameters of `p`.
    pub fn of_model(model: ContactModel, p: &TipSampleParams) -> Self {
        let (w, r, e, a0) = (
            work_of_adhesion(p),
            p.tip_radius_m,
            reduced_modulus(p),
            p.intermolecular_distance_m,
        );
        match model {
            ContactModel::Dmt => ContactLaw::Dmt(Dmt::new(p)),
            ContactModel::Hertz => ContactLaw::Hertz(Hertz::new(p)),
            ContactModel::Jkr => ContactLaw::Adhesive(Adhesive::jkr(w, r, e, a0)),
            ContactModel::MaugisDugdale => {
                ContactLaw::Adhesive(Adhesive::maugis_dugdale(w, r, e, a0, maugis_lambda(p)))
            }
            ContactModel::Viscoelastic => ContactLaw::Viscoelastic(Viscoelastic::new(
                p.youngs_modulus_pa,
                p.viscoelastic_modulus_ratio,
                p.viscoelastic_relaxation_time_s,
                p.poisson_ratio,
                r,
                a0,
            )),
        }
    }

    /// The law of the scenario's `tip_sample.model`.
    pub fn new(p: &TipSampleParams) -> Self {
        Self::of_model(p.model, p)
    }
}

macro_rules! each_law {
    ($self:expr, $l:ident => $e:expr) => {
        match $self {
            ContactLaw::Dmt($l) => $e,
            ContactLaw::Hertz($l) => $e,
            ContactLaw::Adhesive($l) => $e,
            ContactLaw::Viscoelastic($l) => $e,
        }
    };
}

impl TipSampleForce for ContactLaw {
    #[inline]
    fn force(&self, h: f64) -> f64 {
        each_law!(self, l => l.force(h))
    }
    #[inline]
    fn gradient(&self, h: f64) -> f64 {
        each_law!(self, l => l.gradient(h))
    }
    fn potential(&self, h: f64) -> f64 {
        each_law!(self, l => l.potential(h))
    }
    #[inline]
    fn contact_separation(&self) -> f64 {
        each_law!(self, l => l.contact_separation())
    }
    #[inline]
    fn force_and_gradient(&self, h: f64) -> (f64, f64) {
        each_law!(self, l => l.force_and_gradient(h))
    }
    #[inline]
    fn has_memory(&self) -> bool {
        each_law!(self, l => l.has_memory())
    }
    #[inline]
    fn event_at(&self, h: f64) -> bool {
        each_law!(self, l => l.event_at(h))
    }
    #[inline]
    fn update(&mut self, h: f64, dt: f64) {
        each_law!(self, l => l.update(h, dt))
    }
    fn dissipated_j(&self) -> f64 {
        each_law!(self, l => l.dissipated_j())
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

    fn params(e: f64, model: ContactModel) -> TipSampleParams {
        TipSampleParams {
            youngs_modulus_pa: e,
            model,
            ..TipSampleParams::default()
        }
    }

    fn adhesive(l: &ContactLaw) -> &Adhesive {
        match l {
            ContactLaw::Adhesive(a) => a,
            _ => panic!("not adhesive"),
        }
    }

    /// Tabor's mu of the two paper samples, from the scenario files: the "about 2.4"
    /// and "about 11" (closed form: w = 0.2653 J/m^2, E* = E / 0.96).
    #[test]
    fn tabor_parameter_of_the_paper_samples() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        let ten = crate::scenario::Scenario::from_file(&root.join("paper-10gpa.toml")).unwrap();
        let one = crate::scenario::Scenario::from_file(&root.join("paper-1gpa.toml")).unwrap();
        let w = work_of_adhesion(&ten.tip_sample);
        assert_relative_eq!(w, 1e-19 / (12.0 * PI * 1e-20), max_relative = 1e-12);
        assert_relative_eq!(w, 0.26526, max_relative = 1e-4);
        let mu10 = tabor_parameter(&ten.tip_sample);
        let mu1 = tabor_parameter(&one.tip_sample);
        let closed = |e: f64| (20e-9 * w * w / ((e / 0.96f64).powi(2) * 1e-30)).cbrt();
        assert_relative_eq!(mu10, closed(10e9), max_relative = 1e-12);
        assert_relative_eq!(mu10, 2.349, max_relative = 1e-3);
        assert_relative_eq!(mu1, 10.90, max_relative = 1e-3);
        // mu scales as E^(-2/3)
        assert_relative_eq!(mu1 / mu10, 10f64.powf(2.0 / 3.0), max_relative = 1e-12);
        // the paper's DMT is outside its regime on both samples; JKR applies on 1 GPa only
        assert!(regime_note(&ten.tip_sample).unwrap().contains("mu = 2.349"));
        assert!(regime_note(&one.tip_sample).is_some());
        assert!(regime_note(&params(10e9, ContactModel::Jkr)).is_some());
        assert!(regime_note(&params(1e9, ContactModel::Jkr)).is_none());
        assert!(regime_note(&params(1e9, ContactModel::MaugisDugdale)).is_none());
        assert!(
            regime_note(&params(1e9, ContactModel::Hertz))
                .unwrap()
                .contains("adhesion")
        );
    }

    /// DMT's pull-off is -2 pi w R with w = H / (12 pi a0^2).
    #[test]
    fn dmt_pull_off_is_two_pi_w_r() {
        let p = params(10e9, ContactModel::Dmt);
        let w = work_of_adhesion(&p);
        let d = Dmt::new(&p);
        assert_relative_eq!(
            d.force(p.intermolecular_distance_m),
            -2.0 * PI * w * 20e-9,
            max_relative = 1e-12
        );
    }

    /// Hertz: F = (4/3) E* sqrt(R) d^(3/2), no force out of contact, potential consistent.
    #[test]
    fn hertz_known_answer() {
        let p = params(10e9, ContactModel::Hertz);
        let l = ContactLaw::new(&p);
        let a0 = 0.1e-9;
        // d = 2 nm: (4/3)(10e9/0.96) sqrt(20e-9) (2e-9)^1.5 = 175.7 nN
        let f = 4.0 / 3.0 * (10e9 / 0.96) * 20e-9f64.sqrt() * (2e-9f64).powf(1.5);
        assert_relative_eq!(l.force(a0 - 2e-9), f, max_relative = 1e-12);
        assert_relative_eq!(f, 175.7e-9, max_relative = 1e-3);
        assert_eq!(l.force(a0 + 1e-10), 0.0);
        assert_eq!(l.potential(a0 + 1e-10), 0.0);
        for &h in &[-2e-9, -0.5e-9, 0.05e-9] {
            let dh = 1e-15;
            let fd = (l.force(h + dh) - l.force(h - dh)) / (2.0 * dh);
            assert_relative_eq!(l.gradient(h), fd, max_relative = 1e-5);
            let du = (l.potential(h + dh) - l.potential(h - dh)) / (2.0 * dh);
            assert_relative_eq!(du, -l.force(h), max_relative = 1e-5);
        }
    }

    /// JKR: the pull-off at fixed load is -3/2 pi w R, the tabulated branch is the closed form,
    /// the contact forms at delta = 0 with F = -4/3 pi w R and breaks at delta_s (where
    /// F = -5/6 pi w R), and both jumps dissipate.
    #[test]
    fn jkr_pull_off_branch_and_hysteresis() {
        for e in [10e9, 1e9] {
            let p = params(e, ContactModel::Jkr);
            let w = work_of_adhesion(&p);
            let pwr = PI * w * p.tip_radius_m;
            let mut l = ContactLaw::new(&p);
            let j = adhesive(&l).clone();
            let u = j.units();
            assert_relative_eq!(j.pull_off_force(), -1.5 * pwr, max_relative = 1e-9);
            // the branch's minimum, scanned on the table itself
            let a0 = p.intermolecular_distance_m;
            let mut inside = j.clone();
            inside.update(a0, 0.0);
            assert!(inside.in_contact());
            let min = (0..20_000)
                .map(|i| {
                    let delta = j.break_indentation() + i as f64 * 1e-4 * u.indentation_m;
                    inside.force(a0 - delta)
                })
                .fold(f64::INFINITY, f64::min);
            assert_relative_eq!(min, -1.5 * pwr, max_relative = 1e-6);
            // table against the closed form
            // (within the table: 1.5 R of indentation, Delta = 15.5 on 1 GPa)
            for &a in &[0.6, 0.8, 1.0, 1.5, 3.0, 3.5] {
                let (dn, pn) = adhesive::jkr_curve(a);
                assert_relative_eq!(
                    inside.force(a0 - dn * u.indentation_m),
                    pn * pwr,
                    max_relative = 1e-8,
                    epsilon = 1e-8 * pwr
                );
            }
            // delta_s = -3/4 (1/4)^(1/3) ... in units: Delta_min = -(3/4)^(4/3) 4^(-1/3)... checked
            // numerically: dDelta/dA = 0 at A^(3/2) = sqrt(8/3)/4
            let a_min = (8f64 / 3.0).sqrt().powf(2.0 / 3.0) / 4f64.powf(2.0 / 3.0);
            assert_relative_eq!(
                j.break_indentation(),
                adhesive::jkr_curve(a_min).0 * u.indentation_m,
                max_relative = 1e-9
            );
            // out of contact: no force; approach to delta = 0 forms the contact
            assert_eq!(l.force(a0 + 1e-11), 0.0);
            l.update(a0 + 1e-11, 0.0);
            assert_eq!(l.dissipated_j(), 0.0);
            assert!(l.event_at(a0));
            l.update(a0, 0.0);
            assert_relative_eq!(l.force(a0), -4.0 / 3.0 * pwr, max_relative = 1e-7);
            let formed = l.dissipated_j();
            assert!(formed > 0.0, "{formed:e}");
            // retract: still in contact past a0, down to delta_s
            let h_break = a0 - j.break_indentation();
            assert!(!l.event_at(h_break - 1e-20));
            assert_relative_eq!(
                l.force(h_break - 1e-20),
                -5.0 / 6.0 * pwr,
                max_relative = 1e-4
            );
            assert!(l.event_at(h_break + 1e-13));
            l.update(h_break + 1e-13, 0.0);
            assert_eq!(l.force(h_break + 1e-13), 0.0);
            assert!(l.dissipated_j() > formed);
        }
    }

    /// Maugis-Dugdale: the DMT limit at small lambda and the JKR limit at large lambda, within
    /// 1 % (pull-off force and the force along the branch).
    #[test]
    fn maugis_dugdale_tends_to_dmt_and_jkr() {
        let p = params(10e9, ContactModel::MaugisDugdale);
        let w = work_of_adhesion(&p);
        let (r, e, a0) = (
            p.tip_radius_m,
            reduced_modulus(&p),
            p.intermolecular_distance_m,
        );
        let pwr = PI * w * r;
        let md = |lambda: f64| {
            let mut l = Adhesive::maugis_dugdale(w, r, e, a0, lambda);
            l.update(a0, 0.0);
            l
        };
        let small = md(0.01);
        let large = md(30.0);
        let u = small.units();
        assert_relative_eq!(small.pull_off_force(), -2.0 * pwr, max_relative = 0.01);
        assert_relative_eq!(large.pull_off_force(), -1.5 * pwr, max_relative = 0.01);
        let jkr = Adhesive::jkr(w, r, e, a0);
        assert_relative_eq!(
            large.break_indentation(),
            jkr.break_indentation(),
            max_relative = 0.01
        );
        // the branch: MD's contact edge delta_0 = -(8/3) sqrt(lambda / pi) moves to 0 as
        // sqrt(lambda), so the curve reaches DMT's within 1 % later than the pull-off does
        let tiny = md(1e-6);
        assert_relative_eq!(
            tiny.form_indentation() / u.indentation_m,
            -8.0 / 3.0 * (1e-6 / PI).sqrt(),
            max_relative = 1e-3
        );
        for &delta in &[0.5, 1.0, 2.0, 4.0] {
            let h = a0 - delta * u.indentation_m;
            // DMT in these units: P = Delta^(3/2) - 2
            let dmt = delta.powf(1.5) - 2.0;
            let f = tiny.force(h) / pwr;
            assert!(
                (f - dmt).abs() < 0.01 * dmt.abs().max(2.0),
                "{delta}: {f} against {dmt}"
            );
            let mut j = jkr.clone();
            j.update(a0, 0.0);
            let fj = j.force(h);
            assert!(
                (large.force(h) - fj).abs() < 0.01 * fj.abs().max(1.5 * pwr),
                "{delta}"
            );
        }
        // in between: the pull-off moves monotonically from -2 to -3/2 pi w R
        let mut last = small.pull_off_force();
        for lambda in [0.1, 0.5, 1.0, 2.0, 5.0, 30.0] {
            let f = md(lambda).pull_off_force();
            assert!(f > last - 1e-12 * pwr, "{lambda}: {f:e} after {last:e}");
            last = f;
        }
        // potential is consistent with the force on the branch and out of contact
        let l = md(2.7);
        for &h in &[a0 - 2e-9, a0 - 0.3e-9, a0 + 0.01e-9] {
            let dh = 1e-15;
            let du = (l.potential(h + dh) - l.potential(h - dh)) / (2.0 * dh);
            assert_relative_eq!(du, -l.force(h), max_relative = 1e-5);
        }
        let out = Adhesive::maugis_dugdale(w, r, e, a0, 2.7);
        let h = a0 + 0.5 * out.dugdale_range();
        let dh = 1e-15;
        let du = (out.potential(h + dh) - out.potential(h - dh)) / (2.0 * dh);
        assert_relative_eq!(du, -out.force(h), max_relative = 1e-5);
        // the Dugdale range from lambda = 1.16 mu is 0.97 a0
        let paper = Adhesive::maugis_dugdale(w, r, e, a0, maugis_lambda(&p));
        // lambda = 2 (9 / (16 pi))^(1/3) (a0 / h0) mu
        assert_relative_eq!(
            paper.dugdale_range() / a0,
            2.0 * (9.0 / (16.0 * PI)).cbrt() / 1.16,
            max_relative = 1e-9
        );
        assert_relative_eq!(paper.dugdale_range() / a0, 0.9718, max_relative = 1e-4);
    }

    /// The standard linear solid at constant indentation relaxes from c E_0 chi to c E_inf chi
    /// with its time constant.
    #[test]
    fn viscoelastic_relaxation_follows_its_time_constant() {
        let mut p = params(1e9, ContactModel::Viscoelastic);
        p.viscoelastic_modulus_ratio = 3.0;
        p.viscoelastic_relaxation_time_s = 2e-3;
        let mut l = ContactLaw::new(&p);
        let a0 = p.intermolecular_distance_m;
        let h = a0 - 2e-9;
        l.update(a0, 0.0);
        // a step in 1 ns
        l.update(h, 1e-9);
        let hertz = Hertz::new(&p).force(h);
        assert_relative_eq!(l.force(h), 3.0 * hertz, max_relative = 1e-5);
        let dt = 1e-5;
        let mut t = 1e-9;
        let mut at_tau = f64::NAN;
        for _ in 0..10_000 {
            l.update(h, dt);
            t += dt;
            // F(t) = c chi (E_inf + E_1 e^{-t/tau})
            let exact = hertz * (1.0 + 2.0 * (-t / 2e-3).exp());
            assert_relative_eq!(l.force(h), exact, max_relative = 1e-5);
            if (t - 2e-3).abs() < 0.5 * dt {
                at_tau = l.force(h);
            }
        }
        // one time constant: (F - F_inf) / (F_0 - F_inf) = 1/e
        assert_relative_eq!(
            (at_tau - hertz) / (2.0 * hertz),
            (-1f64).exp(),
            max_relative = 1e-4
        );
        assert_relative_eq!(l.force(h), hertz, max_relative = 1e-4);
    }

    /// A loading-unloading cycle: the viscoelastic sample absorbs energy (booked as dissipated,
    /// equal to the loop's work), Hertz returns all of it.
    #[test]
    fn viscoelastic_cycle_dissipates_and_hertz_does_not() {
        let mut p = params(1e9, ContactModel::Viscoelastic);
        p.viscoelastic_relaxation_time_s = 0.1;
        let a0 = p.intermolecular_distance_m;
        let cycle = |mut l: ContactLaw| {
            let n = 20_000;
            let dt = 1e-5; // 0.1 s in, 0.1 s out: the rate of the relaxation
            let mut work = 0.0;
            let mut prev = (a0 + 1e-10, 0.0);
            l.update(prev.0, 0.0);
            for k in 1..=2 * n {
                let x = if k <= n { k } else { 2 * n - k } as f64 / n as f64;
                let h = a0 + 1e-10 - 3e-9 * x;
                l.update(h, dt);
                let f = l.force(h);
                work += 0.5 * (f + prev.1) * (prev.0 - h);
                prev = (h, f);
            }
            (work, l.dissipated_j())
        };
        let (w_visco, d_visco) = cycle(ContactLaw::new(&p));
        p.model = ContactModel::Hertz;
        let (w_hertz, d_hertz) = cycle(ContactLaw::new(&p));
        let scale = Hertz::new(&p).potential(a0 - 3e-9);
        assert!(w_visco > 0.05 * scale, "{w_visco:e} of {scale:e}");
        assert_relative_eq!(d_visco, w_visco, max_relative = 1e-9);
        assert!(w_hertz.abs() < 1e-6 * scale, "{w_hertz:e}");
        assert_eq!(d_hertz, 0.0);
    }
}
