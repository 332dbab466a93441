//! The quasi-static force-distance curve of Fig. 3: the stage (cantilever base) moves slowly
//! toward the sample and back; at each base position the tip sits in a stable equilibrium
//! k_c xi = -F_e(h), h = g0 - x_s - xi. The branch followed is the stable one nearest the
//! previous state, so the curve shows the jump to contact on approach (where the van der
//! Waals gradient reaches k_c) and the pull-off on retraction (at h = a0 for DMT).

use crate::output::{OutputError, write_csv, write_json};
use nanotele_core::physics::tip_sample::{Dmt, TipSampleForce};
use nanotele_core::scenario::Scenario;
use serde::Serialize;
use std::path::Path;

/// One point of the curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CurvePoint {
    /// "approach" or "retract".
    pub branch: &'static str,
    /// Cantilever base (stage) position x_s [m].
    pub base_position_m: f64,
    /// Tip-sample separation h [m].
    pub separation_m: f64,
    /// Tip-surface distance h - a0 [m] (negative = penetration).
    pub tip_surface_distance_m: f64,
    /// Cantilever deflection xi [m] (positive toward the sample).
    pub deflection_m: f64,
    /// Tip force F_e [N] (positive repulsive).
    pub tip_force_n: f64,
}

/// The whole curve and its landmarks.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ForceCurve {
    /// Points, approach then retract.
    pub points: Vec<CurvePoint>,
    /// Separation just before the jump to contact [m].
    pub jump_to_contact_separation_m: f64,
    /// Base position at the jump [m].
    pub jump_to_contact_base_m: f64,
    /// Separation at pull-off (last contact point on retraction) [m].
    pub pull_off_separation_m: f64,
    /// Tip force at pull-off [N].
    pub pull_off_force_n: f64,
    /// Base position at pull-off [m].
    pub pull_off_base_m: f64,
}

/// Stable equilibria h for base position `x_s` (roots of g(h) = h - (g0 - x_s) - F(h)/k_c
/// with g'(h) > 0), found by scanning `grid` and bisection.
fn stable_roots(law: &Dmt, k_c: f64, g0: f64, x_s: f64, grid: &[f64], out: &mut Vec<f64>) {
    out.clear();
    let g = |h: f64| h - (g0 - x_s) - law.force(h) / k_c;
    let mut prev = (grid[0], g(grid[0]));
    for &h in &grid[1..] {
        let gh = g(h);
        if prev.1 == 0.0 || prev.1.signum() != gh.signum() {
            let (mut lo, mut hi) = (prev.0, h);
            for _ in 0..80 {
                let mid = 0.5 * (lo + hi);
                if g(mid).signum() == g(lo).signum() {
                    lo = mid
                } else {
                    hi = mid
                }
            }
            let r = 0.5 * (lo + hi);
            // rising through zero = stable (k_c - dF/dh > 0)
            if gh > prev.1 {
                out.push(r);
            }
        }
        prev = (h, gh);
    }
}

/// Bisect the base position between `x_keep` (where a stable root satisfying `keep` exists)
/// and `x_lose` (where none does); returns the last such position and that root.
fn refine(
    law: &Dmt,
    k_c: f64,
    g0: f64,
    grid: &[f64],
    mut x_keep: f64,
    mut x_lose: f64,
    keep: impl Fn(f64) -> bool,
) -> (f64, f64) {
    let mut roots = Vec::new();
    let mut best = f64::NAN;
    for _ in 0..60 {
        let mid = 0.5 * (x_keep + x_lose);
        stable_roots(law, k_c, g0, mid, grid, &mut roots);
        match roots.iter().copied().filter(|r| keep(*r)).reduce(f64::min) {
            Some(r) => {
                x_keep = mid;
                best = r;
            }
            None => x_lose = mid,
        }
    }
    if best.is_nan() {
        stable_roots(law, k_c, g0, x_keep, grid, &mut roots);
        best = roots
            .iter()
            .copied()
            .filter(|r| keep(*r))
            .reduce(f64::min)
            .unwrap_or(f64::NAN);
    }
    (x_keep, best)
}

/// Compute the quasi-static curve with `n` base positions per branch, from x_s = 0 to the
/// position that indents the sample by twice the reference penetration.
pub fn force_curve(s: &Scenario, n: usize) -> ForceCurve {
    let law = Dmt::new(&s.tip_sample);
    let k_c = s.cantilever.stiffness_n_per_m;
    let g0 = s.tip_sample.initial_gap_m;
    let a0 = s.tip_sample.intermolecular_distance_m;
    let depth = 2.0 * s.force_modification.reference_penetration_m;
    let h_end = a0 - depth;
    let x_max = g0 - h_end + law.force(h_end) / k_c;
    let (h_lo, h_hi) = (h_end - depth, g0 + 1e-9);
    let m = 6000;
    let grid: Vec<f64> = (0..=m)
        .map(|i| h_lo + (h_hi - h_lo) * i as f64 / m as f64)
        .collect();
    let mut roots = Vec::new();
    let mut points = Vec::with_capacity(2 * n);
    let mut h_prev = g0;
    let mut jump = (f64::NAN, f64::NAN);
    let mut pull = (f64::NAN, f64::NAN, f64::NAN);
    for branch in ["approach", "retract"] {
        for i in 0..n {
            let f = i as f64 / (n - 1) as f64;
            let x_s = if branch == "approach" {
                f * x_max
            } else {
                (1.0 - f) * x_max
            };
            stable_roots(&law, k_c, g0, x_s, &grid, &mut roots);
            let Some(&h) = roots
                .iter()
                .min_by(|a, b| (*a - h_prev).abs().total_cmp(&(*b - h_prev).abs()))
            else {
                continue;
            };
            let was_contact = h_prev <= a0;
            let contact = h <= a0;
            let x_prev = points
                .last()
                .map_or(x_s, |p: &CurvePoint| p.base_position_m);
            if branch == "approach" && !was_contact && contact && jump.0.is_nan() {
                // refine the fold: the last base position with an out-of-contact equilibrium
                let (x, r) = refine(&law, k_c, g0, &grid, x_prev, x_s, |r| r > a0);
                jump = (r, x);
            }
            if branch == "retract" && was_contact && !contact && pull.0.is_nan() {
                let (x, r) = refine(&law, k_c, g0, &grid, x_prev, x_s, |r| r <= a0);
                pull = (r, law.force(r), x);
            }
            h_prev = h;
            let fe = law.force(h);
            points.push(CurvePoint {
                branch,
                base_position_m: x_s,
                separation_m: h,
                tip_surface_distance_m: h - a0,
                deflection_m: -fe / k_c,
                tip_force_n: fe,
            });
        }
    }
    ForceCurve {
        points,
        jump_to_contact_separation_m: jump.0,
        jump_to_contact_base_m: jump.1,
        pull_off_separation_m: pull.0,
        pull_off_force_n: pull.1,
        pull_off_base_m: pull.2,
    }
}

/// Landmarks written to `force_curve.json`.
#[derive(Serialize)]
struct Landmarks<'a> {
    jump_to_contact_separation_m: f64,
    jump_to_contact_base_m: f64,
    pull_off_separation_m: f64,
    pull_off_force_n: f64,
    pull_off_base_m: f64,
    scenario: &'a Scenario,
}

/// Write `force_curve.csv` and `force_curve.json` into `dir`.
pub fn write(dir: &Path, c: &ForceCurve, s: &Scenario) -> Result<(), OutputError> {
    std::fs::create_dir_all(dir).map_err(|source| OutputError::Io {
        path: dir.display().to_string(),
        source,
    })?;
    write_csv(&dir.join("force_curve.csv"), &c.points)?;
    write_json(
        &dir.join("force_curve.json"),
        &Landmarks {
            jump_to_contact_separation_m: c.jump_to_contact_separation_m,
            jump_to_contact_base_m: c.jump_to_contact_base_m,
            pull_off_separation_m: c.pull_off_separation_m,
            pull_off_force_n: c.pull_off_force_n,
            pull_off_base_m: c.pull_off_base_m,
            scenario: s,
        },
    )
}

impl std::fmt::Display for ForceCurve {
    /// The landmarks of the curve on one line.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "jump to contact at h = {:.4} nm, pull-off at h = {:.4} nm with F_e = {:.2} nN",
            self.jump_to_contact_separation_m * 1e9,
            self.pull_off_separation_m * 1e9,
            self.pull_off_force_n * 1e9,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn jump_and_pull_off_landmarks() {
        let s = Scenario::default();
        let c = force_curve(&s, 4000);
        let law = Dmt::new(&s.tip_sample);
        // the jump happens where the vdW gradient reaches k_c: h = (H R / (3 k_c))^(1/3)
        let h_jump = law.jump_to_contact_separation(40.0);
        assert!(
            (c.jump_to_contact_separation_m - h_jump).abs() < 0.01e-9,
            "{c:?}"
        );
        // DMT pull-off at h = a0 with F = -H R / (6 a0^2) = -33.3 nN
        assert!((c.pull_off_separation_m - 0.1e-9).abs() < 0.01e-9);
        assert_relative_eq!(c.pull_off_force_n, -33.33e-9, max_relative = 0.02);
        // hysteresis: the jump happens at a larger base position than the pull-off? No: the
        // jump happens at a smaller one (the tip reaches out), pull-off at a smaller one still
        // (adhesion holds it).
        assert!(c.pull_off_base_m < c.jump_to_contact_base_m);
        // equilibrium holds at every point
        for p in &c.points {
            assert_relative_eq!(
                p.deflection_m * 40.0,
                -p.tip_force_n,
                max_relative = 1e-9,
                epsilon = 1e-20
            );
            assert_relative_eq!(
                p.separation_m,
                s.tip_sample.initial_gap_m - p.base_position_m - p.deflection_m,
                epsilon = 1e-15
            );
        }
    }
}
