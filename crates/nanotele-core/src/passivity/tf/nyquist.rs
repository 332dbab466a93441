//! The frequency-grid search behind [`Tf::isp_index`] and [`Tf::osp_index`]: the minimum of
//! `Re G(jw)` (ISP) or `Re (den / num)(jw)` (OSP) over the frequency axis (see the equations
//! in the parent module).
//!
//! The grid is logarithmic: continuous, from `10^-d` times the smallest to `10^d` times the
//! largest pole or zero magnitude (`d` = [`NyquistOptions::decades_beyond`]), plus `w = 0` and
//! the limit `w -> inf` where they are finite; discrete, the same lower end up to the Nyquist
//! frequency `pi / T` inclusive, plus `w = 0`. The pole and zero frequencies off the boundary
//! are inserted, and each of the 16 lowest local minima of the grid is refined by
//! golden-section search in `log w`.

use nalgebra::Complex;
use serde::Serialize;

use super::poly::horner;
use super::{Domain, Tf};
use crate::passivity::error::{PassivityError, Result};

/// Largest [`NyquistOptions::points_per_decade`]: with [`MAX_DECADES`] it bounds the grid.
pub const MAX_POINTS_PER_DECADE: usize = 10_000;
/// Most decades the grid spans, whatever the blocks' scales.
pub const MAX_DECADES: i32 = 60;
/// Lowest and highest grid frequencies [rad/s]: normal floating-point numbers with room for
/// the products of the evaluation.
const GRID_BOTTOM: f64 = 1e-300;
const GRID_TOP: f64 = 1e300;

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

impl Tf {
    /// The ISP (`osp == false`) or OSP index: minimum over the grid, refined.
    pub(super) fn index(&self, opts: &NyquistOptions, osp: bool) -> Result<FrequencyIndex> {
        if !(2..=MAX_POINTS_PER_DECADE).contains(&opts.points_per_decade) {
            return Err(PassivityError::InvalidParameter {
                name: "points_per_decade",
                value: opts.points_per_decade as f64,
                allowed: "an integer in [2, 10000]",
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
        // Keep the grid finite for absurdly scaled blocks (a subnormal pole underflows `lo`
        // to 0, which would ask for infinitely many points): both ends normal numbers, at
        // least one and at most MAX_DECADES decades apart, so the grid has at most
        // MAX_DECADES * MAX_POINTS_PER_DECADE + 1 points.
        hi = if hi.is_finite() { hi } else { GRID_TOP };
        hi = hi.clamp(GRID_BOTTOM * 10.0, GRID_TOP);
        lo = if lo.is_finite() { lo } else { GRID_BOTTOM };
        lo = lo.clamp((hi / 10f64.powi(MAX_DECADES)).max(GRID_BOTTOM), hi / 10.0);
        let decades = (hi / lo).log10().clamp(1.0, MAX_DECADES as f64);
        let n = ((decades * opts.points_per_decade as f64).ceil() as usize)
            .clamp(2, MAX_DECADES as usize * MAX_POINTS_PER_DECADE);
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
}

/// Most golden-section steps of one refinement.
const GOLDEN_SECTION_STEPS: usize = 200;

/// Golden-section search of the minimum of `f` over `[a, b]` in `log w`. Returns `(w, f(w))`.
fn golden_section_log(f: &impl Fn(f64) -> Option<f64>, a: f64, b: f64, tol: f64) -> (f64, f64) {
    let g = |lw: f64| f(lw.exp()).unwrap_or(f64::INFINITY);
    let inv_phi = (5f64.sqrt() - 1.0) / 2.0;
    let (mut lo, mut hi) = (a.ln(), b.ln());
    let mut x1 = hi - inv_phi * (hi - lo);
    let mut x2 = lo + inv_phi * (hi - lo);
    let (mut f1, mut f2) = (g(x1), g(x2));
    // bound: 200 golden-section steps shrink the bracket by 0.618^200 ~ 1e-42
    for _ in 0..GOLDEN_SECTION_STEPS {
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

#[cfg(test)]
mod tests {
    use super::super::Tf;

    /// OSP index of 1 / (m s + b) is b at every frequency; the grid stays bounded however far
    /// the pole -b/m lies from 1 rad/s (a subnormal b used to ask for usize::MAX points).
    #[test]
    fn extreme_poles_give_a_bounded_grid_and_the_exact_index() {
        for (m, b) in [
            (0.075, 5e-324),
            (0.075, 1e-310),
            (1e-300, 1e-300),
            (1e300, 1e-300),
            (1e-300, 1e300),
            (0.075, 1e200),
        ] {
            let tf = Tf::mass_damper(m, b).unwrap();
            let grid = tf.grid(&tf.poles().unwrap(), &[], &Default::default());
            assert!(
                grid.len() <= 6002,
                "m {m:e}, b {b:e}: {} points",
                grid.len()
            );
            assert!(
                grid.iter().all(|w| w.is_finite() && *w > 0.0),
                "{m:e} {b:e}"
            );
            let v = tf.osp_index().unwrap().value;
            assert!(
                (v - b).abs() <= 1e-9 * b.max(f64::MIN_POSITIVE),
                "m {m:e}, b {b:e}: rho {v:e}"
            );
        }
    }
}
