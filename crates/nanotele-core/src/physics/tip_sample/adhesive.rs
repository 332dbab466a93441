//! Adhesive contact laws with hysteresis: Johnson-Kendall-Roberts (JKR) and Maugis-Dugdale
//! (MD), in Maugis' units (Maugis 1992; Johnson & Greenwood 1997; Maugis, *Contact, Adhesion
//! and Rupture of Elastic Solids*, 2000, ch. 5):
//!
//! ```text
//! K = (4/3) E*,  w = H / (12 pi a0^2)
//! a = A (pi w R^2 / K)^(1/3),  delta = Delta (pi^2 w^2 R / K^2)^(1/3),  F = P pi w R
//! JKR: Delta = A^2 - sqrt(8 A / 3),  P = A^3 - sqrt(6) A^(3/2)
//! MD, m = c / a, k = sqrt(m^2 - 1):
//!   (lambda A^2 / 2) [k + (m^2 - 2) atan k] + (4 lambda^2 A / 3) [k atan k - m + 1] = 1
//!   P = A^3 - lambda A^2 [k + m^2 atan k],  Delta = A^2 - (4/3) lambda A k
//! ```
//!
//! The indentation is delta = a0 - h (contact begins at h = a0, as in DMT). Under displacement
//! control the contact lives on the stable branch dDelta/dA > 0, from its start Delta_s (the
//! minimum of Delta(A), or the A -> 0 end where Delta(A) is monotone) upward; that branch is
//! tabulated once, at construction, as cubic Hermite pieces in u = sqrt(Delta - Delta_s) (so
//! the square-root end of the branch, where the contact stiffness is infinite, is smooth in the
//! table variable), with its exact integral for the potential.
//!
//! The contact state is carried by the law: out of contact it forms at zero radius, when delta
//! reaches delta_0 = Delta(A = 0) (0 for JKR: the tip touches; slightly negative for MD, whose
//! Dugdale zone pulls the surfaces together first); in contact it breaks when delta < delta_s
//! (the branch ends). Between the two (delta_s <= delta < delta_0) the force depends on the
//! state: that is the hysteresis. Out of
//! contact JKR has no force (all its adhesion is inside the contact); MD has the Dugdale
//! stress sigma_0 = w / h_0 over the area where the gap is below h_0, F = -2 pi w R (1 - g/h_0)
//! for a gap g = h - a0 < h_0 (a rigid sphere: the deformation by that stress is left out), with h_0 / delta-unit = 2 / (pi lambda).
//! At each change of state the potential jumps at fixed h; the jump is booked as dissipated
//! (the energy of the elastic waves of a snap-on or a snap-off).

use super::TipSampleForce;
use std::f64::consts::PI;
use std::sync::Arc;

/// Maugis' units of a sphere of radius R on a half-space of reduced modulus E* with work of
/// adhesion w.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MaugisUnits {
    /// Contact radius unit (pi w R^2 / K)^(1/3) [m], K = (4/3) E*.
    pub radius_m: f64,
    /// Indentation unit (pi^2 w^2 R / K^2)^(1/3) [m].
    pub indentation_m: f64,
    /// Force unit pi w R [N].
    pub force_n: f64,
}

impl MaugisUnits {
    /// Units for work of adhesion `w` [J/m^2], tip radius `r` [m], reduced modulus `e_star`
    /// [Pa].
    pub fn new(w: f64, r: f64, e_star: f64) -> Self {
        let k = 4.0 / 3.0 * e_star;
        let radius_m = (PI * w * r * r / k).cbrt();
        Self {
            radius_m,
            indentation_m: radius_m * radius_m / r,
            force_n: PI * w * r,
        }
    }
}

/// The JKR curve in Maugis' units: A -> (Delta, P).
pub fn jkr_curve(a: f64) -> (f64, f64) {
    (
        a * a - (8.0 * a / 3.0).sqrt(),
        a * a * a - 6f64.sqrt() * a * a.sqrt(),
    )
}

/// The two brackets of the Maugis equation and their derivatives in k:
/// t1 = k + (k^2 - 1) atan k, t2 = k atan k - sqrt(1 + k^2) + 1 (series below k = 0.01).
fn md_terms(k: f64) -> (f64, f64, f64, f64) {
    if k < 1e-2 {
        let k2 = k * k;
        (
            k * k2 * (4.0 / 3.0 - k2 * (8.0 / 15.0 - k2 * 12.0 / 35.0)),
            k2 * (4.0 - k2 * (8.0 / 3.0 - k2 * 12.0 / 5.0)),
            k2 * (0.5 - k2 * (5.0 / 24.0 - k2 * 11.0 / 80.0)),
            k * (1.0 - k2 * (5.0 / 6.0 - k2 * 33.0 / 40.0)),
        )
    } else {
        let at = k.atan();
        let m = (1.0 + k * k).sqrt();
        (
            k + (k * k - 1.0) * at,
            2.0 * k * at + 2.0 * k * k / (1.0 + k * k),
            k * at - m + 1.0,
            at + k / (1.0 + k * k) - k / m,
        )
    }
}

/// k = sqrt(m^2 - 1) of the Maugis equation at contact radius `a` and `lambda` (Newton,
/// safeguarded by bisection; the left side grows with k from -1 at k = 0).
pub fn md_k(a: f64, lambda: f64) -> f64 {
    let c1 = lambda * a * a / 2.0;
    let c2 = 4.0 * lambda * lambda * a / 3.0;
    let f = |k: f64| {
        let (t1, d1, t2, d2) = md_terms(k);
        (c1 * t1 + c2 * t2 - 1.0, c1 * d1 + c2 * d2)
    };
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..400 {
        if f(hi).0 >= 0.0 {
            break;
        }
        lo = hi;
        hi *= 2.0;
    }
    let mut k = 0.5 * (lo + hi);
    for _ in 0..200 {
        let (r, dr) = f(k);
        if r > 0.0 {
            hi = k;
        } else {
            lo = k;
        }
        let mut next = k - r / dr;
        if !(next > lo && next < hi) {
            next = 0.5 * (lo + hi);
        }
        if (next - k).abs() <= 1e-15 * k.max(1e-300) || hi - lo <= 1e-15 * hi {
            return next;
        }
        k = next;
    }
    k
}

/// The Maugis-Dugdale curve in Maugis' units at `lambda`: A -> (Delta, P); A = 0 gives the
/// limit of a vanishing contact radius (the Dugdale zone radius c_0 solves
/// lambda pi c^2 / 4 + 4 lambda^2 (pi/2 - 1) c / 3 = 1).
pub fn md_curve(a: f64, lambda: f64) -> (f64, f64) {
    if a <= 0.0 {
        let (qa, qb) = (
            lambda * PI / 4.0,
            4.0 * lambda * lambda * (PI / 2.0 - 1.0) / 3.0,
        );
        let c0 = 2.0 / (qb + (qb * qb + 4.0 * qa).sqrt());
        return (-4.0 / 3.0 * lambda * c0, -lambda * PI * c0 * c0 / 2.0);
    }
    let k = md_k(a, lambda);
    let at = k.atan();
    (
        a * a - 4.0 / 3.0 * lambda * a * k,
        a * a * a - lambda * a * a * (k + (1.0 + k * k) * at),
    )
}

/// Root of `f` in [lo, hi] (f(lo) <= 0 <= f(hi)) by the Illinois variant of regula falsi.
fn illinois(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    let (mut fa, mut fb) = (f(a), f(b));
    if fa >= 0.0 {
        return a;
    }
    if fb <= 0.0 {
        return b;
    }
    let mut side = 0;
    for _ in 0..200 {
        let c = (a * fb - b * fa) / (fb - fa);
        let fc = f(c);
        if fc == 0.0 || (b - a).abs() <= 1e-15 * b.abs() {
            return c;
        }
        if fc > 0.0 {
            b = c;
            fb = fc;
            if side == -1 {
                fa *= 0.5;
            }
            side = -1;
        } else {
            a = c;
            fa = fc;
            if side == 1 {
                fb *= 0.5;
            }
            side = 1;
        }
        if (b - a).abs() <= 1e-14 * b.abs().max(1e-300) {
            return 0.5 * (a + b);
        }
    }
    0.5 * (a + b)
}

/// Minimum of a unimodal `f` on [lo, hi] by golden-section search: (x, f(x)).
fn golden_min(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> (f64, f64) {
    let r = 0.5 * (5f64.sqrt() - 1.0);
    let (mut x1, mut x2) = (hi - r * (hi - lo), lo + r * (hi - lo));
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..200 {
        if f1 < f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - r * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + r * (hi - lo);
            f2 = f(x2);
        }
        if hi - lo < 1e-13 * hi.abs().max(1e-12) {
            break;
        }
    }
    let x = 0.5 * (lo + hi);
    (x, f(x))
}

/// The stable contact branch P(Delta) of an adhesive law, tabulated in u = sqrt(Delta -
/// Delta_s) (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct Branch {
    /// Delta_s, where the branch starts [-].
    pub start: f64,
    /// Delta at A = 0 [-] (Delta_s when the branch starts there).
    pub zero_radius: f64,
    /// Integral of P dDelta along the unstable part, from A = 0 to the start [-].
    pub unstable_energy: f64,
    /// Smallest P on the branch: the pull-off force at fixed load [-].
    pub pull_off: f64,
    du: f64,
    inv_du: f64,
    /// Monomial coefficients of P in t = u / du - i, per cell.
    coef: Vec<[f64; 4]>,
    /// Integral of P dDelta from the start to the beginning of each cell [-].
    integral: Vec<f64>,
}

impl Branch {
    /// Tabulate the branch of `curve` (A -> (Delta, P), valid at A = 0) up to Delta = `max`.
    pub fn new(curve: impl Fn(f64) -> (f64, f64), max: f64) -> Self {
        let delta = |a: f64| curve(a).0;
        let (zero_radius, _) = curve(0.0);
        let mut a_hi = 1.0;
        while delta(a_hi) < max.max(zero_radius + 1.0) {
            a_hi *= 2.0;
        }
        // where Delta(A) is smallest: scan, then refine
        let n_scan = 400;
        let scan: Vec<f64> = (0..=n_scan)
            .map(|i| a_hi * (i as f64 / n_scan as f64).powi(2))
            .collect();
        let i_min = (0..scan.len())
            .min_by(|&i, &j| delta(scan[i]).total_cmp(&delta(scan[j])))
            .unwrap_or(0);
        let a_s = if i_min == 0 {
            0.0
        } else {
            golden_min(delta, scan[i_min - 1], scan[(i_min + 1).min(n_scan)]).0
        };
        let start = if a_s == 0.0 { zero_radius } else { delta(a_s) };
        // the unstable part from A = 0 to A_s: integral of P dDelta (midpoint rule, dense)
        let m = 4000;
        let mut unstable_energy = 0.0;
        let mut prev = curve(0.0);
        for j in 1..=m {
            let p = curve(a_s * (j as f64 / m as f64).powi(2));
            unstable_energy += 0.5 * (p.1 + prev.1) * (p.0 - prev.0);
            prev = p;
        }
        // nodes uniform in u
        let u_max = (max - start).max(1.0).sqrt();
        let n = ((u_max / 0.005).ceil() as usize).max(16);
        let du = u_max / n as f64;
        let values: Vec<f64> = (0..=n)
            .map(|i| {
                let target = start + (i as f64 * du).powi(2);
                let a = if i == 0 {
                    a_s
                } else {
                    illinois(|a| delta(a) - target, a_s, a_hi)
                };
                curve(a).1
            })
            .collect();
        // node derivatives dP/du by five-point differences (one-sided at the ends)
        let d = |i: usize| -> f64 {
            let v = &values;
            if i < 2 {
                let j = 0;
                let f = |k: usize| v[j + k];
                let d0 = (-25.0 * f(0) + 48.0 * f(1) - 36.0 * f(2) + 16.0 * f(3) - 3.0 * f(4))
                    / (12.0 * du);
                if i == 0 {
                    d0
                } else {
                    (-3.0 * f(0) - 10.0 * f(1) + 18.0 * f(2) - 6.0 * f(3) + f(4)) / (12.0 * du)
                }
            } else if i + 2 > n {
                let j = n - 4;
                let f = |k: usize| v[j + k];
                if i == n {
                    (25.0 * f(4) - 48.0 * f(3) + 36.0 * f(2) - 16.0 * f(1) + 3.0 * f(0))
                        / (12.0 * du)
                } else {
                    (3.0 * f(4) + 10.0 * f(3) - 18.0 * f(2) + 6.0 * f(1) - f(0)) / (12.0 * du)
                }
            } else {
                (v[i - 2] - 8.0 * v[i - 1] + 8.0 * v[i + 1] - v[i + 2]) / (12.0 * du)
            }
        };
        let mut coef = Vec::with_capacity(n);
        let mut integral = Vec::with_capacity(n + 1);
        let mut acc = 0.0;
        for i in 0..n {
            let (p0, p1) = (values[i], values[i + 1]);
            let (m0, m1) = (d(i) * du, d(i + 1) * du);
            let c = [
                p0,
                m0,
                3.0 * (p1 - p0) - 2.0 * m0 - m1,
                2.0 * (p0 - p1) + m0 + m1,
            ];
            integral.push(acc);
            acc += cell_integral(&c, i as f64, du, 1.0);
            coef.push(c);
        }
        integral.push(acc);
        let (_, pull_off) = golden_min(|a| curve(a).1, a_s, a_hi.min(4.0).max(a_s + 1e-9));
        let pull_off = pull_off.min(values[0]);
        Self {
            start,
            zero_radius,
            unstable_energy,
            pull_off,
            du,
            inv_du: 1.0 / du,
            coef,
            integral,
        }
    }

    #[inline]
    fn cell(&self, delta: f64) -> (f64, usize, f64) {
        let u = (delta - self.start).max(0.0).sqrt();
        let s = u * self.inv_du;
        let i = (s as usize).min(self.coef.len() - 1);
        (u, i, s - i as f64)
    }

    /// P and dP/dDelta at Delta >= Delta_s [-] from one look-up.
    #[inline]
    pub fn force_and_slope(&self, delta: f64) -> (f64, f64) {
        let (u, i, t) = self.cell(delta);
        let c = &self.coef[i];
        let p = c[0] + t * (c[1] + t * (c[2] + t * c[3]));
        let dp_du = (c[1] + t * (2.0 * c[2] + 3.0 * t * c[3])) * self.inv_du;
        (p, dp_du / (2.0 * u.max(1e-3 * self.du)))
    }

    /// P at Delta >= Delta_s [-].
    #[inline]
    pub fn force(&self, delta: f64) -> f64 {
        let (_, i, t) = self.cell(delta);
        let c = &self.coef[i];
        c[0] + t * (c[1] + t * (c[2] + t * c[3]))
    }

    /// dP/dDelta at Delta >= Delta_s [-] (large but finite at the square-root start).
    #[inline]
    pub fn slope(&self, delta: f64) -> f64 {
        let (u, i, t) = self.cell(delta);
        let c = &self.coef[i];
        let dp_du = (c[1] + t * (2.0 * c[2] + 3.0 * t * c[3])) * self.inv_du;
        dp_du / (2.0 * u.max(1e-3 * self.du))
    }

    /// Integral of P dDelta from Delta_s to `delta` [-].
    pub fn integral(&self, delta: f64) -> f64 {
        let (_, i, t) = self.cell(delta);
        self.integral[i] + cell_integral(&self.coef[i], i as f64, self.du, t)
    }
}

/// Integral of P dDelta over the first `t` of cell `i`: dDelta = 2 u du, u = (i + t) du.
fn cell_integral(c: &[f64; 4], i: f64, du: f64, t: f64) -> f64 {
    let (t2, t3) = (t * t, t * t * t);
    let (t4, t5) = (t3 * t, t3 * t2);
    2.0 * du
        * du
        * (i * (c[0] * t + c[1] * t2 / 2.0 + c[2] * t3 / 3.0 + c[3] * t4 / 4.0)
            + (c[0] * t2 / 2.0 + c[1] * t3 / 3.0 + c[2] * t4 / 4.0 + c[3] * t5 / 5.0))
}

/// JKR or Maugis-Dugdale with its contact state (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct Adhesive {
    /// a0 [m]: the tip touches at h = a0.
    a0: f64,
    units: MaugisUnits,
    branch: Arc<Branch>,
    /// Dugdale range h_0 [m] (0 for JKR: no force out of contact).
    dugdale_range_m: f64,
    /// delta_0 and delta_s [m] (the branch's ends, kept here for the hot path).
    form_m: f64,
    break_m: f64,
    /// 1 / the indentation unit [1/m].
    inv_indentation: f64,
    /// Whether the tip is in contact (on the branch).
    contact: bool,
    dissipated: f64,
}

impl Adhesive {
    /// Largest indentation tabulated, in tip radii (the slave stops at one radius).
    const DEPTH_IN_RADII: f64 = 1.5;

    /// JKR for work of adhesion `w` [J/m^2], radius `r` [m], reduced modulus `e_star` [Pa],
    /// contact at h = `a0` [m].
    pub fn jkr(w: f64, r: f64, e_star: f64, a0: f64) -> Self {
        let units = MaugisUnits::new(w, r, e_star);
        let max = Self::DEPTH_IN_RADII * r / units.indentation_m;
        Self::from_branch(a0, units, Branch::new(jkr_curve, max), 0.0)
    }

    /// Maugis-Dugdale with transition parameter `lambda` [-].
    pub fn maugis_dugdale(w: f64, r: f64, e_star: f64, a0: f64, lambda: f64) -> Self {
        let units = MaugisUnits::new(w, r, e_star);
        let max = Self::DEPTH_IN_RADII * r / units.indentation_m;
        let branch = Branch::new(|a| md_curve(a, lambda), max);
        let h0 = 2.0 / (PI * lambda) * units.indentation_m;
        Self::from_branch(a0, units, branch, h0)
    }

    fn from_branch(a0: f64, units: MaugisUnits, branch: Branch, dugdale_range_m: f64) -> Self {
        Self {
            a0,
            units,
            form_m: branch.zero_radius * units.indentation_m,
            break_m: branch.start * units.indentation_m,
            inv_indentation: 1.0 / units.indentation_m,
            branch: Arc::new(branch),
            dugdale_range_m,
            contact: false,
            dissipated: 0.0,
        }
    }

    /// Maugis' units of this contact.
    pub fn units(&self) -> MaugisUnits {
        self.units
    }

    /// The tabulated branch.
    pub fn branch(&self) -> &Branch {
        &self.branch
    }

    /// Pull-off force at fixed load: the smallest force of the branch [N] (JKR -3/2 pi w R).
    pub fn pull_off_force(&self) -> f64 {
        self.branch.pull_off * self.units.force_n
    }

    /// Indentation delta_s = a0 - h [m] below which the contact breaks (negative).
    pub fn break_indentation(&self) -> f64 {
        self.break_m
    }

    /// Whether the tip is in contact.
    pub fn in_contact(&self) -> bool {
        self.contact
    }

    /// Dugdale range h_0 [m] (0 for JKR).
    pub fn dugdale_range(&self) -> f64 {
        self.dugdale_range_m
    }

    /// Indentation delta_0 = a0 - h [m] where the contact forms on approach: the zero-radius
    /// end of the curve (0 for JKR, slightly negative for MD, where the Dugdale zone has
    /// already pulled the surfaces together).
    pub fn form_indentation(&self) -> f64 {
        self.form_m
    }

    #[inline]
    fn on_branch(&self, h: f64) -> bool {
        let delta = self.a0 - h;
        delta
            >= if self.contact {
                self.break_m
            } else {
                self.form_m
            }
    }

    /// Potential on the branch at indentation `delta` [J].
    fn branch_potential(&self, delta: f64) -> f64 {
        let u = self.units;
        let b = &self.branch;
        self.noncontact_potential(-b.zero_radius * u.indentation_m)
            + u.force_n
                * u.indentation_m
                * (b.unstable_energy + b.integral(delta / u.indentation_m))
    }

    /// Energy lost when the contact forms at delta_0 [J]: the drop of the potential there.
    pub fn snap_on_loss(&self) -> f64 {
        let d = self.form_indentation();
        self.noncontact_potential(-d) - self.branch_potential(d)
    }

    /// Energy lost when the contact breaks at delta_s [J].
    pub fn snap_off_loss(&self) -> f64 {
        let d = self.break_indentation();
        self.branch_potential(d) - self.noncontact_potential(-d)
    }

    fn noncontact_potential(&self, g: f64) -> f64 {
        let h0 = self.dugdale_range_m;
        if g < h0 {
            -self.units.force_n * (h0 - g) * (h0 - g) / h0
        } else {
            0.0
        }
    }
}

impl TipSampleForce for Adhesive {
    #[inline]
    fn force(&self, h: f64) -> f64 {
        if self.on_branch(h) {
            self.units.force_n * self.branch.force((self.a0 - h) * self.inv_indentation)
        } else {
            let g = h - self.a0;
            let h0 = self.dugdale_range_m;
            if g < h0 {
                -2.0 * self.units.force_n * (1.0 - g / h0)
            } else {
                0.0
            }
        }
    }

    #[inline]
    fn gradient(&self, h: f64) -> f64 {
        if self.on_branch(h) {
            let u = self.units;
            -u.force_n
                * self.inv_indentation
                * self.branch.slope((self.a0 - h) * self.inv_indentation)
        } else if h - self.a0 < self.dugdale_range_m {
            2.0 * self.units.force_n / self.dugdale_range_m
        } else {
            0.0
        }
    }

    #[inline]
    fn force_and_gradient(&self, h: f64) -> (f64, f64) {
        if self.on_branch(h) {
            let u = self.units;
            let (p, slope) = self
                .branch
                .force_and_slope((self.a0 - h) * self.inv_indentation);
            (u.force_n * p, -u.force_n * self.inv_indentation * slope)
        } else {
            (self.force(h), self.gradient(h))
        }
    }

    fn potential(&self, h: f64) -> f64 {
        if self.on_branch(h) {
            self.branch_potential(self.a0 - h)
        } else {
            self.noncontact_potential(h - self.a0)
        }
    }

    #[inline]
    fn contact_separation(&self) -> f64 {
        if self.contact {
            self.a0 - self.break_indentation()
        } else {
            self.a0 - self.form_indentation()
        }
    }

    #[inline]
    fn event_at(&self, h: f64) -> bool {
        self.on_branch(h) != self.contact
    }

    #[inline]
    fn update(&mut self, h: f64, _dt: f64) {
        // the potential of a state jumps where the state changes (at delta = 0 out of contact,
        // at delta_s in contact); crossing it is the snap, its drop is lost
        if self.event_at(h) {
            self.dissipated += if self.contact {
                self.snap_off_loss()
            } else {
                self.snap_on_loss()
            };
            self.contact = !self.contact;
        }
    }

    fn dissipated_j(&self) -> f64 {
        self.dissipated
    }
}
