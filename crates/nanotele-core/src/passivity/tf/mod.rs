//! Transfer functions and frequency-domain passivity indices (paper section 3.1-3.4, and the
//! notes on eq. 9 and 10).
//!
//! A [`Tf`] is a ratio of two real polynomials, continuous (in `s`) or discrete (in `z`, with a
//! sample time `T`). Coefficients are stored in **descending powers**, as in MATLAB and SciPy:
//! `[m, b]` is `m s + b`.
//!
//! # Frequency-domain passivity (notes, eq. 9 and 10)
//!
//! For a stable linear block `G` (no pole outside the closed stability region):
//!
//! * passive iff the Nyquist plot lies in the closed right half plane, `Re G >= 0`;
//! * input strictly passive with index `phi` (ISP) iff `Re G(jw) >= phi` for all `w`; the
//!   largest such `phi` is [`Tf::isp_index`] `= min_w Re G(jw)`;
//! * output strictly passive with index `rho` (OSP) iff the plot lies in the disk of radius
//!   `1 / (2 rho)` centred at `1 / (2 rho)`, i.e. `Re G >= rho |G|^2`, i.e.
//!   `Re (1 / G(jw)) >= rho`; the largest such `rho` is [`Tf::osp_index`]
//!   `= min_w Re G / |G|^2`, computed as `Re (den / num)` so that it stays well defined where
//!   `G -> 0` (a frequency where `G = 0` exactly puts no constraint on `rho` and is skipped).
//!
//! A negative index is a lack of passivity of that size. The minimum is searched on a dense
//! logarithmic grid (continuous: from `10^-4` times the smallest to `10^4` times the largest
//! pole or zero magnitude, plus `w = 0` and the limit `w -> inf` where they are finite;
//! discrete: the same lower end up to the Nyquist frequency `pi / T` inclusive, plus `w = 0`),
//! with the pole and zero frequencies inserted, and every local minimum of the grid refined by
//! golden-section search in `log w`. The result is accurate to far better than 0.1 % for
//! blocks whose extremum is smooth (see the tests).
//!
//! Poles on the boundary (for instance the pole at `s = 0` of a spring `k / s`) are accepted:
//! the passivity definition allows simple boundary poles with a positive residue (not checked
//! here), and the grid never lands on them.
//!
//! The module is split by concern: this file holds the transfer functions and their public
//! API, `poly` the real polynomials (products, sums, evaluation, roots) and `nyquist` the
//! frequency-grid search behind the ISP and OSP indices.

use nalgebra::{Complex, DMatrix};
use serde::Serialize;

use super::error::{PassivityError, Result, check_finite, check_scalar, check_step};

mod nyquist;
mod poly;

pub use nyquist::{FrequencyIndex, NyquistOptions};
use poly::{eigenvalues, horner, poly_add, poly_from_roots, poly_mul, roots, trim};

/// Whether a transfer function is in `s` (continuous time) or in `z` (sampled with step `dt`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Domain {
    /// Continuous time, variable `s` [1/s].
    Continuous,
    /// Discrete time, variable `z`, sample time `dt` \[s\].
    Discrete {
        /// Sample time `T` \[s\].
        dt: f64,
    },
}

impl Domain {
    fn describe(self) -> String {
        match self {
            Domain::Continuous => "a continuous-time (s) transfer function".to_string(),
            Domain::Discrete { dt } => format!("a discrete-time (z, T = {dt} s) transfer function"),
        }
    }

    fn same_as(self, other: Domain) -> bool {
        match (self, other) {
            (Domain::Continuous, Domain::Continuous) => true,
            (Domain::Discrete { dt: a }, Domain::Discrete { dt: b }) => {
                (a - b).abs() <= 1e-12 * a.abs().max(b.abs())
            }
            _ => false,
        }
    }
}

/// Where the poles of a transfer function lie.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Stability {
    /// Every pole strictly inside the stability region (`Re s < 0`, or `|z| < 1`).
    Stable,
    /// No pole outside, at least one on the boundary (`Re s = 0`, or `|z| = 1`), within a
    /// relative tolerance of `1e-8`.
    Marginal,
    /// At least one pole outside the stability region.
    Unstable,
}

/// A rational transfer function `num / den` in `s` or `z`, coefficients in descending powers.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Tf {
    num: Vec<f64>,
    den: Vec<f64>,
    domain: Domain,
}

impl Tf {
    /// A continuous-time transfer function `num(s) / den(s)`, coefficients in descending powers
    /// of `s`. Leading zero coefficients are dropped.
    ///
    /// # Errors
    /// [`PassivityError::EmptyPolynomial`], [`PassivityError::NonFinite`],
    /// [`PassivityError::ZeroDenominator`].
    pub fn continuous(num: &[f64], den: &[f64]) -> Result<Self> {
        Self::build(num, den, Domain::Continuous)
    }

    /// A discrete-time transfer function `num(z) / den(z)` with sample time `dt` \[s\],
    /// coefficients in descending powers of `z`.
    ///
    /// # Errors
    /// As [`Tf::continuous`], and [`PassivityError::NonPositiveStep`] for `dt <= 0`.
    pub fn discrete(num: &[f64], den: &[f64], dt: f64) -> Result<Self> {
        check_step("dt", dt)?;
        Self::build(num, den, Domain::Discrete { dt })
    }

    fn build(num: &[f64], den: &[f64], domain: Domain) -> Result<Self> {
        if num.is_empty() {
            return Err(PassivityError::EmptyPolynomial { which: "numerator" });
        }
        if den.is_empty() {
            return Err(PassivityError::EmptyPolynomial {
                which: "denominator",
            });
        }
        check_finite("numerator", num)?;
        check_finite("denominator", den)?;
        let den = trim(den);
        if den.len() == 1 && den[0] == 0.0 {
            return Err(PassivityError::ZeroDenominator);
        }
        Ok(Self {
            num: trim(num),
            den,
            domain,
        })
    }

    /// Mass-damper seen from force to velocity, `1 / (m s + b)` [m/(N s)]: a body of mass `m`
    /// \[kg\] with viscous damping `b` [N s/m]. OSP with `rho = b` when `b > 0`.
    ///
    /// # Errors
    /// [`PassivityError::InvalidParameter`] unless `m > 0`; [`PassivityError::NonFinite`].
    pub fn mass_damper(m: f64, b: f64) -> Result<Self> {
        check_scalar("m", m)?;
        check_scalar("b", b)?;
        if m <= 0.0 {
            return Err(PassivityError::InvalidParameter {
                name: "m",
                value: m,
                allowed: "> 0 kg",
            });
        }
        Self::continuous(&[1.0], &[m, b])
    }

    /// Pure damper from velocity to force, `b` [N s/m]. ISP with `phi = b`.
    ///
    /// # Errors
    /// [`PassivityError::NonFinite`].
    pub fn damper(b: f64) -> Result<Self> {
        check_scalar("b", b)?;
        Self::continuous(&[b], &[1.0])
    }

    /// Spring from velocity to force, `k / s` [N/m]: passive but neither ISP nor OSP.
    ///
    /// # Errors
    /// [`PassivityError::NonFinite`].
    pub fn spring(k: f64) -> Result<Self> {
        check_scalar("k", k)?;
        Self::continuous(&[k], &[1.0, 0.0])
    }

    /// Mass-spring-damper impedance from velocity to force, `(m s^2 + b s + k) / s`
    /// (`m` \[kg\], `b` [N s/m], `k` [N/m]), e.g. a linear model of the operator's arm. ISP with
    /// `phi = b`.
    ///
    /// # Errors
    /// [`PassivityError::NonFinite`]; [`PassivityError::ZeroDenominator`] never (den is `s`).
    pub fn mass_spring_damper_impedance(m: f64, b: f64, k: f64) -> Result<Self> {
        check_scalar("m", m)?;
        check_scalar("b", b)?;
        check_scalar("k", k)?;
        Self::continuous(&[m, b, k], &[1.0, 0.0])
    }

    /// A static gain `k` (continuous).
    ///
    /// # Errors
    /// [`PassivityError::NonFinite`].
    pub fn gain(k: f64) -> Result<Self> {
        check_scalar("k", k)?;
        Self::continuous(&[k], &[1.0])
    }

    /// Numerator coefficients, descending powers.
    pub fn num(&self) -> &[f64] {
        &self.num
    }

    /// Denominator coefficients, descending powers.
    pub fn den(&self) -> &[f64] {
        &self.den
    }

    /// The domain (s or z with its sample time).
    pub fn domain(&self) -> Domain {
        self.domain
    }

    /// Whether the numerator degree does not exceed the denominator degree.
    pub fn is_proper(&self) -> bool {
        self.num.len() <= self.den.len()
    }

    fn check_domain(&self, other: &Tf) -> Result<()> {
        if self.domain.same_as(other.domain) {
            Ok(())
        } else {
            Err(PassivityError::DomainMismatch {
                left: self.domain.describe(),
                right: other.domain.describe(),
            })
        }
    }

    /// Series connection: the output of `self` drives `next`, giving `next * self`.
    ///
    /// # Errors
    /// [`PassivityError::DomainMismatch`].
    pub fn series(&self, next: &Tf) -> Result<Tf> {
        self.check_domain(next)?;
        Tf::build(
            &poly_mul(&self.num, &next.num),
            &poly_mul(&self.den, &next.den),
            self.domain,
        )
    }

    /// Parallel connection: same input, outputs added, giving `self + other`.
    ///
    /// # Errors
    /// [`PassivityError::DomainMismatch`].
    pub fn parallel(&self, other: &Tf) -> Result<Tf> {
        self.check_domain(other)?;
        let num = poly_add(
            &poly_mul(&self.num, &other.den),
            &poly_mul(&other.num, &self.den),
        );
        Tf::build(&num, &poly_mul(&self.den, &other.den), self.domain)
    }

    /// Negative feedback: `self` in the forward path, `back` from the output to the summing
    /// junction, giving `self / (1 + self * back)`.
    ///
    /// # Errors
    /// [`PassivityError::DomainMismatch`]; [`PassivityError::ZeroDenominator`] when the loop
    /// cancels exactly.
    pub fn feedback(&self, back: &Tf) -> Result<Tf> {
        self.check_domain(back)?;
        let num = poly_mul(&self.num, &back.den);
        let den = poly_add(
            &poly_mul(&self.den, &back.den),
            &poly_mul(&self.num, &back.num),
        );
        Tf::build(&num, &den, self.domain)
    }

    /// Value at a complex point of the domain variable (`s` or `z`).
    pub fn eval(&self, p: Complex<f64>) -> Complex<f64> {
        horner(&self.num, p) / horner(&self.den, p)
    }

    /// Frequency response at `omega` [rad/s]: `G(j omega)`, or `G(exp(j omega T))` for a
    /// discrete block. Infinite or NaN at a pole on the boundary.
    pub fn freq_response(&self, omega: f64) -> Complex<f64> {
        self.eval(self.point(omega))
    }

    fn point(&self, omega: f64) -> Complex<f64> {
        match self.domain {
            Domain::Continuous => Complex::new(0.0, omega),
            Domain::Discrete { dt } => Complex::from_polar(1.0, omega * dt),
        }
    }

    /// Poles (roots of the denominator), from the eigenvalues of its balanced companion matrix.
    ///
    /// # Errors
    /// [`PassivityError::RootsDidNotConverge`].
    pub fn poles(&self) -> Result<Vec<Complex<f64>>> {
        roots(&self.den)
    }

    /// Zeros (roots of the numerator); empty for a zero or constant numerator.
    ///
    /// # Errors
    /// [`PassivityError::RootsDidNotConverge`].
    pub fn zeros(&self) -> Result<Vec<Complex<f64>>> {
        if self.num.iter().all(|c| *c == 0.0) {
            return Ok(Vec::new());
        }
        roots(&self.num)
    }

    /// Where the poles lie: [`Stability::Stable`], [`Stability::Marginal`] or
    /// [`Stability::Unstable`].
    ///
    /// # Errors
    /// [`PassivityError::RootsDidNotConverge`].
    pub fn stability(&self) -> Result<Stability> {
        let poles = self.poles()?;
        Ok(self.classify(&poles).0)
    }

    /// Classify poles; also return the worst unstable pole, if any.
    fn classify(&self, poles: &[Complex<f64>]) -> (Stability, Option<Complex<f64>>) {
        let scale = poles.iter().fold(0.0_f64, |m, p| m.max(p.norm()));
        let mut state = Stability::Stable;
        let mut worst: Option<(f64, Complex<f64>)> = None;
        for &p in poles {
            let (excess, tol) = match self.domain {
                Domain::Continuous => (p.re, 1e-8 * p.norm() + 1e-12 * scale),
                Domain::Discrete { .. } => (p.norm() - 1.0, 1e-8),
            };
            if excess > tol {
                state = Stability::Unstable;
                if worst.is_none_or(|(e, _)| excess > e) {
                    worst = Some((excess, p));
                }
            } else if excess >= -tol && state == Stability::Stable {
                state = Stability::Marginal;
            }
        }
        (state, worst.map(|(_, p)| p))
    }

    /// Largest `phi` with `Re G >= phi` on the whole frequency axis: the ISP index
    /// (`phi = min_w Re G`), with default [`NyquistOptions`].
    ///
    /// # Errors
    /// [`PassivityError::UnstablePole`] when a pole lies outside the stability region;
    /// [`PassivityError::RootsDidNotConverge`].
    pub fn isp_index(&self) -> Result<FrequencyIndex> {
        self.isp_index_with(&NyquistOptions::default())
    }

    /// [`Tf::isp_index`] with explicit grid options.
    ///
    /// # Errors
    /// As [`Tf::isp_index`], and [`PassivityError::InvalidParameter`] for bad options.
    pub fn isp_index_with(&self, opts: &NyquistOptions) -> Result<FrequencyIndex> {
        self.index(opts, false)
    }

    /// Largest `rho` with `Re G >= rho |G|^2` on the whole frequency axis: the OSP index
    /// (`rho = min_w Re G / |G|^2 = min_w Re (1 / G)`), with default [`NyquistOptions`].
    /// `f64::INFINITY` for the zero transfer function.
    ///
    /// # Errors
    /// As [`Tf::isp_index`].
    pub fn osp_index(&self) -> Result<FrequencyIndex> {
        self.osp_index_with(&NyquistOptions::default())
    }

    /// [`Tf::osp_index`] with explicit grid options.
    ///
    /// # Errors
    /// As [`Tf::isp_index_with`].
    pub fn osp_index_with(&self, opts: &NyquistOptions) -> Result<FrequencyIndex> {
        self.index(opts, true)
    }

    /// Whether the block is passive: stable (boundary poles allowed) and `min_w Re G >= -tol`.
    ///
    /// # Errors
    /// [`PassivityError::RootsDidNotConverge`]; [`PassivityError::NonFinite`] for a NaN `tol`.
    pub fn is_passive(&self, tol: f64) -> Result<bool> {
        check_scalar("tol", tol)?;
        match self.isp_index() {
            Ok(ix) => Ok(ix.value >= -tol),
            Err(PassivityError::UnstablePole { .. }) => Ok(false),
            Err(e) => Err(e),
        }
    }
    /// Zero-order-hold discretisation with sample time `dt` \[s\]: the exact sampled response of
    /// the continuous block to an input held constant over each sample,
    /// `G(z) = (1 - z^-1) Z{G(s) / s}`. Computed from the controllable canonical state space
    /// with the matrix exponential of `[[A, B], [0, 0]] dt`; the poles map as `z = exp(p dt)`.
    ///
    /// # Errors
    /// [`PassivityError::DomainMismatch`] for a block that is already discrete,
    /// [`PassivityError::Improper`], [`PassivityError::NonPositiveStep`],
    /// [`PassivityError::RootsDidNotConverge`].
    pub fn to_discrete_zoh(&self, dt: f64) -> Result<Tf> {
        check_step("dt", dt)?;
        if self.domain != Domain::Continuous {
            return Err(PassivityError::DomainMismatch {
                left: self.domain.describe(),
                right: Domain::Continuous.describe(),
            });
        }
        if !self.is_proper() {
            return Err(PassivityError::Improper {
                num_degree: self.num.len() - 1,
                den_degree: self.den.len() - 1,
            });
        }
        let n = self.den.len() - 1;
        let lead = self.den[0];
        if n == 0 {
            return Tf::discrete(&[self.num[0] / lead], &[1.0], dt);
        }
        // Monic denominator s^n + a[1] s^(n-1) + ... + a[n]; numerator padded to n + 1.
        let a: Vec<f64> = self.den.iter().map(|c| c / lead).collect();
        let mut b = vec![0.0; n + 1 - self.num.len()];
        b.extend(self.num.iter().map(|c| c / lead));
        let d = b[0];
        // Controllable canonical form: x' = A x + B u, y = C x + D u, state x_i = s^(i) X.
        let mut m = DMatrix::<f64>::zeros(n + 1, n + 1);
        for i in 0..n - 1 {
            m[(i, i + 1)] = 1.0;
        }
        for j in 0..n {
            m[(n - 1, j)] = -a[n - j];
        }
        m[(n - 1, n)] = 1.0;
        let mdt = m * dt;
        check_finite("zoh state matrix", mdt.as_slice())?;
        let e = mdt.exp();
        check_finite("zoh matrix exponential", e.as_slice())?;
        let phi = e.view((0, 0), (n, n)).into_owned();
        let gamma = e.view((0, n), (n, 1)).into_owned();
        // C_j = b[n - j] - d a[n - j] (coefficient of s^j in the strictly proper part).
        let c = DMatrix::from_fn(1, n, |_, j| b[n - j] - d * a[n - j]);
        let cp_phi = poly_from_roots(&eigenvalues(&phi)?);
        let cp_closed = poly_from_roots(&eigenvalues(&(&phi - &gamma * &c))?);
        // num = det(zI - Phi + Gamma C) + (D - 1) det(zI - Phi).
        let num = poly_add(
            &cp_closed,
            &cp_phi.iter().map(|x| (d - 1.0) * x).collect::<Vec<_>>(),
        );
        Tf::discrete(&num, &cp_phi, dt)
    }
}
