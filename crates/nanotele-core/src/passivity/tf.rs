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

use nalgebra::{Complex, DMatrix, Schur};
use serde::Serialize;

use super::error::{PassivityError, Result, check_finite, check_scalar, check_step};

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

/// Options of the frequency grid used by the passivity indices.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NyquistOptions {
    /// Grid points per decade of frequency. Default: 100.
    pub points_per_decade: usize,
    /// Decades of margin below the smallest and (continuous) above the largest pole or zero
    /// magnitude. Default: 4.
    pub decades_beyond: f64,
    /// Relative width in frequency at which the golden-section refinement stops. Default: 1e-10.
    pub refine_tolerance: f64,
}

impl Default for NyquistOptions {
    fn default() -> Self {
        Self {
            points_per_decade: 100,
            decades_beyond: 4.0,
            refine_tolerance: 1e-10,
        }
    }
}

/// A frequency-domain passivity index and the frequency where the bound is tight.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FrequencyIndex {
    /// The index (`phi` for ISP, `rho` for OSP), in the units of output/input (ISP) or
    /// input/output (OSP); negative means a lack of passivity of that size.
    pub value: f64,
    /// Frequency where the minimum is reached [rad/s]; `0` or `f64::INFINITY` for the limits.
    pub omega_rad_per_s: f64,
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

    fn index(&self, opts: &NyquistOptions, osp: bool) -> Result<FrequencyIndex> {
        if opts.points_per_decade < 2 {
            return Err(PassivityError::InvalidParameter {
                name: "points_per_decade",
                value: opts.points_per_decade as f64,
                allowed: ">= 2",
            });
        }
        if !(opts.decades_beyond.is_finite() && opts.decades_beyond >= 0.0) {
            return Err(PassivityError::InvalidParameter {
                name: "decades_beyond",
                value: opts.decades_beyond,
                allowed: "finite and >= 0",
            });
        }
        if !(opts.refine_tolerance.is_finite() && opts.refine_tolerance > 0.0) {
            return Err(PassivityError::InvalidParameter {
                name: "refine_tolerance",
                value: opts.refine_tolerance,
                allowed: "finite and > 0",
            });
        }
        let poles = self.poles()?;
        if let (_, Some(p)) = self.classify(&poles) {
            return Err(PassivityError::UnstablePole { re: p.re, im: p.im });
        }
        let zero_tf = self.num.iter().all(|c| *c == 0.0);
        if zero_tf {
            return Ok(FrequencyIndex {
                value: if osp { f64::INFINITY } else { 0.0 },
                omega_rad_per_s: 0.0,
            });
        }
        let zeros = self.zeros()?;

        // The quantity whose minimum is the index.
        let f = |omega: f64| -> Option<f64> {
            let p = self.point(omega);
            let (a, b) = if osp {
                (horner(&self.den, p), horner(&self.num, p))
            } else {
                (horner(&self.num, p), horner(&self.den, p))
            };
            if b.norm() == 0.0 {
                return None;
            }
            let v = (a / b).re;
            v.is_finite().then_some(v)
        };

        let mut best: Option<(f64, f64)> = None;
        let mut consider = |value: f64, omega: f64| {
            if best.is_none_or(|(v, _)| value < v) {
                best = Some((value, omega));
            }
        };

        // Limits w = 0 (both domains) and w -> inf (continuous, when finite).
        if let Some(v) = f(0.0) {
            consider(v, 0.0);
        }
        if self.domain == Domain::Continuous {
            let (top, bottom) = if osp {
                (&self.den, &self.num)
            } else {
                (&self.num, &self.den)
            };
            if top.len() < bottom.len() {
                consider(0.0, f64::INFINITY);
            } else if top.len() == bottom.len() {
                consider(top[0] / bottom[0], f64::INFINITY);
            }
        }

        let grid = self.grid(&poles, &zeros, opts);
        let values: Vec<Option<f64>> = grid.iter().map(|&w| f(w)).collect();
        let mut minima: Vec<(f64, usize)> = Vec::new();
        for (i, v) in values.iter().enumerate() {
            let Some(v) = *v else { continue };
            consider(v, grid[i]);
            let left = if i == 0 { None } else { values[i - 1] };
            let right = values.get(i + 1).copied().flatten();
            if let (Some(l), Some(r)) = (left, right)
                && v <= l
                && v <= r
            {
                minima.push((v, i));
            }
        }
        minima.sort_by(|a, b| a.0.total_cmp(&b.0));
        for &(_, i) in minima.iter().take(16) {
            let (w, v) = golden_section_log(&f, grid[i - 1], grid[i + 1], opts.refine_tolerance);
            consider(v, w);
        }
        let (value, omega) = best.unwrap_or((f64::INFINITY, 0.0));
        Ok(FrequencyIndex {
            value,
            omega_rad_per_s: omega,
        })
    }

    /// Logarithmic frequency grid [rad/s] for the index search.
    fn grid(
        &self,
        poles: &[Complex<f64>],
        zeros: &[Complex<f64>],
        opts: &NyquistOptions,
    ) -> Vec<f64> {
        let margin = 10f64.powf(opts.decades_beyond);
        // Characteristic frequencies of the roots, and whether each lies on the boundary.
        let chars: Vec<(f64, bool)> = poles
            .iter()
            .chain(zeros)
            .filter_map(|r| {
                let (w, boundary) = match self.domain {
                    Domain::Continuous => (r.norm(), r.re.abs() <= 1e-8 * r.norm()),
                    Domain::Discrete { dt } => {
                        if r.norm() == 0.0 {
                            return None;
                        }
                        let l = r.ln();
                        (l.norm() / dt, l.re.abs() <= 1e-8 * l.norm().max(1e-300))
                    }
                };
                (w.is_finite() && w > 0.0).then_some((w, boundary))
            })
            .collect();
        let (mut lo, mut hi) = chars
            .iter()
            .fold((f64::INFINITY, 0.0_f64), |(a, b), (w, _)| {
                (a.min(*w), b.max(*w))
            });
        if chars.is_empty() {
            lo = 1.0;
            hi = 1.0;
        }
        let nyquist = match self.domain {
            Domain::Continuous => None,
            Domain::Discrete { dt } => Some(std::f64::consts::PI / dt),
        };
        match nyquist {
            None => {
                lo /= margin;
                hi *= margin;
            }
            Some(wn) => {
                lo = lo.min(wn) / margin.max(10.0);
                hi = wn;
            }
        }
        // Keep the grid finite for absurdly scaled blocks: at most 60 decades.
        hi = hi.min(1e300);
        lo = lo.max(hi * 1e-60);
        let decades = (hi / lo).log10();
        let n = ((decades * opts.points_per_decade as f64).ceil() as usize).max(2);
        let mut grid: Vec<f64> = (0..=n)
            .map(|i| lo * 10f64.powf(decades * i as f64 / n as f64))
            .collect();
        if let Some(wn) = nyquist {
            if let Some(last) = grid.last_mut() {
                *last = wn;
            }
        }
        for (w, boundary) in chars {
            if !boundary && w > lo && w < hi {
                grid.push(w);
            }
        }
        grid.sort_by(f64::total_cmp);
        grid.dedup();
        grid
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

/// Drop leading (highest-power) exact zeros, keeping at least one coefficient.
fn trim(p: &[f64]) -> Vec<f64> {
    match p.iter().position(|c| *c != 0.0) {
        Some(i) => p[i..].to_vec(),
        None => vec![0.0],
    }
}

fn poly_mul(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}

/// Sum of two descending-power polynomials (aligned at the constant term).
fn poly_add(a: &[f64], b: &[f64]) -> Vec<f64> {
    let n = a.len().max(b.len());
    let mut out = vec![0.0; n];
    for (i, x) in a.iter().enumerate() {
        out[n - a.len() + i] += x;
    }
    for (i, x) in b.iter().enumerate() {
        out[n - b.len() + i] += x;
    }
    out
}

fn horner(p: &[f64], z: Complex<f64>) -> Complex<f64> {
    p.iter().fold(Complex::new(0.0, 0.0), |acc, c| {
        acc * z + Complex::new(*c, 0.0)
    })
}

/// Monic real polynomial with the given roots (complex roots in conjugate pairs).
fn poly_from_roots(roots: &[Complex<f64>]) -> Vec<f64> {
    let mut c = vec![Complex::new(1.0, 0.0)];
    for r in roots {
        let mut next = vec![Complex::new(0.0, 0.0); c.len() + 1];
        for (i, x) in c.iter().enumerate() {
            next[i] += x;
            next[i + 1] -= x * r;
        }
        c = next;
    }
    c.iter().map(|x| x.re).collect()
}

fn eigenvalues(m: &DMatrix<f64>) -> Result<Vec<Complex<f64>>> {
    let n = m.nrows();
    match Schur::try_new(m.clone(), f64::EPSILON, 10_000 * n.max(1)) {
        Some(s) => Ok(s.complex_eigenvalues().iter().copied().collect()),
        None => Err(PassivityError::RootsDidNotConverge { degree: n }),
    }
}

/// Roots of a descending-power polynomial (after trimming): exact zero roots split off first,
/// the rest from the eigenvalues of the balanced companion matrix.
fn roots(p: &[f64]) -> Result<Vec<Complex<f64>>> {
    let p = trim(p);
    let mut end = p.len();
    while end > 1 && p[end - 1] == 0.0 {
        end -= 1;
    }
    let mut out = vec![Complex::new(0.0, 0.0); p.len() - end];
    let q = &p[..end];
    let n = q.len() - 1;
    if n == 0 {
        return Ok(out);
    }
    if n == 1 {
        out.push(Complex::new(-q[1] / q[0], 0.0));
        return Ok(out);
    }
    let mut m = DMatrix::<f64>::zeros(n, n);
    for j in 0..n {
        m[(0, j)] = -q[j + 1] / q[0];
    }
    for i in 1..n {
        m[(i, i - 1)] = 1.0;
    }
    if m.iter().any(|c| !c.is_finite()) {
        return Err(PassivityError::RootsDidNotConverge { degree: n });
    }
    balance(&mut m);
    out.extend(eigenvalues(&m)?);
    Ok(out)
}

/// Diagonal similarity balancing by powers of 2 (Parlett and Reinsch), which keeps the
/// eigenvalues and improves their accuracy for badly scaled companion matrices.
fn balance(m: &mut DMatrix<f64>) {
    let n = m.nrows();
    for _ in 0..100 {
        let mut converged = true;
        for i in 0..n {
            let mut c = 0.0;
            let mut r = 0.0;
            for j in 0..n {
                if j != i {
                    c += m[(j, i)].abs();
                    r += m[(i, j)].abs();
                }
            }
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let s = c + r;
            let mut f = 1.0;
            let mut c2 = c;
            while c2 < r / 2.0 {
                c2 *= 4.0;
                f *= 2.0;
            }
            while c2 > r * 2.0 {
                c2 /= 4.0;
                f /= 2.0;
            }
            if (c * f + r / f) < 0.95 * s {
                converged = false;
                for j in 0..n {
                    m[(i, j)] /= f;
                    m[(j, i)] *= f;
                }
            }
        }
        if converged {
            break;
        }
    }
}

/// Golden-section search of the minimum of `f` over `[a, b]` in `log w`. Returns `(w, f(w))`.
fn golden_section_log(f: &impl Fn(f64) -> Option<f64>, a: f64, b: f64, tol: f64) -> (f64, f64) {
    let g = |lw: f64| f(lw.exp()).unwrap_or(f64::INFINITY);
    let inv_phi = (5f64.sqrt() - 1.0) / 2.0;
    let (mut lo, mut hi) = (a.ln(), b.ln());
    let mut x1 = hi - inv_phi * (hi - lo);
    let mut x2 = lo + inv_phi * (hi - lo);
    let (mut f1, mut f2) = (g(x1), g(x2));
    for _ in 0..200 {
        if hi - lo <= tol {
            break;
        }
        if f1 <= f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - inv_phi * (hi - lo);
            f1 = g(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + inv_phi * (hi - lo);
            f2 = g(x2);
        }
    }
    if f1 <= f2 {
        (x1.exp(), f1)
    } else {
        (x2.exp(), f2)
    }
}
