//! A Hertzian tip on a viscoelastic sample: the standard linear solid (a spring E_inf in
//! parallel with a Maxwell arm E_1 = E_0 - E_inf, relaxation time tau) under a rigid sphere,
//! by the Lee-Radok correspondence (Lee & Radok 1960; Ting 1966) on chi = d^(3/2):
//!
//! ```text
//! F = c [E_inf chi + E_1 (chi - chi_v)],  c = 4 sqrt(R) / (3 (1 - nu^2)),  d = a0 - h
//! chi_v' = (chi - chi_v) / tau
//! ```
//!
//! which is F(t) = c integral E(t - s) dchi/ds ds with E(t) = E_inf + E_1 e^{-t/tau}: at
//! constant indentation the force relaxes from c E_0 chi to c E_inf chi with time constant tau.
//! Lee-Radok holds while the contact grows; on unloading we keep the same internal variable
//! and cut the force at zero (the tip leaves a surface that recovers more slowly than it
//! retracts), a stand-in for Ting's unloading solution. No adhesion.
//!
//! chi_v is advanced exactly for chi linear over each accepted sub-step; the work done on the
//! sample (trapezoid over the sub-steps) minus the relaxed elastic energy
//! c E_inf (2/5) d^(5/2) (the `potential`) is booked as dissipated.

use super::TipSampleForce;

/// Hertzian contact on a standard linear solid (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct Viscoelastic {
    a0: f64,
    /// c = 4 sqrt(R) / (3 (1 - nu^2)) [m^0.5].
    c: f64,
    /// Relaxed modulus E_inf [Pa].
    e_inf: f64,
    /// Maxwell-arm modulus E_1 = E_0 - E_inf [Pa].
    e_1: f64,
    /// Relaxation time tau [s].
    tau: f64,
    /// Dashpot variable chi_v [m^1.5].
    chi_v: f64,
    last: Option<Last>,
    work: f64,
    /// Last sub-step length dt, e^{-dt/tau} and (tau/dt)(1 - e^{-dt/tau}).
    decay: (f64, f64, f64),
}

/// State at the last update.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Last {
    chi: f64,
    d: f64,
    f: f64,
}

impl Viscoelastic {
    /// Relaxed modulus `e_inf` [Pa], instantaneous over relaxed `ratio` >= 1, relaxation time
    /// `tau` [s] > 0, Poisson ratio `nu`, tip radius `r` [m], contact at h = `a0` [m].
    pub fn new(e_inf: f64, ratio: f64, tau: f64, nu: f64, r: f64, a0: f64) -> Self {
        Self {
            a0,
            c: 4.0 * r.sqrt() / (3.0 * (1.0 - nu * nu)),
            e_inf,
            e_1: (ratio - 1.0) * e_inf,
            tau,
            chi_v: 0.0,
            last: None,
            work: 0.0,
            decay: (f64::NAN, f64::NAN, f64::NAN),
        }
    }

    /// Relaxation time tau [s].
    pub fn relaxation_time(&self) -> f64 {
        self.tau
    }

    /// Work done on the sample so far [J].
    pub fn work_j(&self) -> f64 {
        self.work
    }

    #[inline]
    fn chi(&self, h: f64) -> f64 {
        let d = self.a0 - h;
        if d > 0.0 { d * d.sqrt() } else { 0.0 }
    }

    #[inline]
    fn raw(&self, chi: f64) -> f64 {
        self.c * (self.e_inf * chi + self.e_1 * (chi - self.chi_v))
    }
}

impl TipSampleForce for Viscoelastic {
    #[inline]
    fn force(&self, h: f64) -> f64 {
        if h >= self.a0 {
            return 0.0;
        }
        self.raw(self.chi(h)).max(0.0)
    }

    #[inline]
    fn gradient(&self, h: f64) -> f64 {
        if h >= self.a0 || self.raw(self.chi(h)) <= 0.0 {
            return 0.0;
        }
        -1.5 * self.c * (self.e_inf + self.e_1) * (self.a0 - h).sqrt()
    }

    /// The relaxed elastic energy c E_inf (2/5) d^(5/2) [J].
    fn potential(&self, h: f64) -> f64 {
        let d = self.a0 - h;
        if d > 0.0 {
            self.c * self.e_inf * 0.4 * d * d * d.sqrt()
        } else {
            0.0
        }
    }

    fn contact_separation(&self) -> f64 {
        self.a0
    }

    #[inline]
    fn has_memory(&self) -> bool {
        true
    }

    #[inline]
    fn update(&mut self, h: f64, dt: f64) {
        let chi = self.chi(h);
        let d = self.a0 - h;
        if let Some(last) = self.last {
            if self.decay.0 != dt {
                let x = dt / self.tau;
                let one_minus_e = -(-x).exp_m1();
                let ratio = if x > 0.0 { one_minus_e / x } else { 1.0 };
                self.decay = (dt, 1.0 - one_minus_e, ratio);
            }
            let (_, e, ratio) = self.decay;
            // exact for chi linear in time over the step: (tau / dt)(1 - e^{-dt/tau}) = ratio
            let ramp = (chi - last.chi) * ratio;
            self.chi_v = chi - ramp - (last.chi - self.chi_v) * e;
            let f = self.force(h);
            self.work += 0.5 * (last.f + f) * (d - last.d);
            self.last = Some(Last { chi, d, f });
        } else {
            let f = self.force(h);
            self.last = Some(Last { chi, d, f });
        }
    }

    fn dissipated_j(&self) -> f64 {
        match self.last {
            Some(l) => self.work - self.potential(self.a0 - l.d),
            None => 0.0,
        }
    }
}
