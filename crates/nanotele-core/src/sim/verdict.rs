//! The stability verdict of a run, and Miller's margin beside it (`docs/model.md`, "The
//! stability verdict").
//!
//! The verdict reads the device velocity over `stability.analysis_s` after the first contact
//! (the start of the record without contact): the oscillation right after it is excited, before
//! a growing one saturates against the contact's nonlinearity. A longer record gives the same
//! samples to read, so the same verdict. The operator's own motion is removed by a centred moving average
//! (`stability.detrend_window_s`), evaluated only where its window lies wholly inside the
//! record, so the record's edges do not distort it. The envelope is the largest |detrended
//! velocity| in consecutive windows of `stability.envelope_window_s`; a least-squares line
//! through ln(envelope) against the windows' centre times gives the growth rate lambda [1/s]
//! and its standard error. Then, in order:
//!
//! 1. a run that diverged, or whose environment put out more than `stability.energy_bound_j`,
//!    is `unstable`;
//! 2. fewer than `stability.min_windows` windows is `undetermined` (too short);
//! 3. a last window's envelope below `stability.oscillation_threshold_m_per_s` is `stable`
//!    (the oscillation has died down, or never mattered);
//! 4. an envelope that grew by `stability.growth_factor` from its first window to its largest
//!    and is still at least half its largest in the last window is `unstable` (grown and
//!    sustained, possibly in a limit cycle);
//! 5. lambda - 2 sigma > `stability.rate_floor_per_s` is `unstable` (growing);
//!    lambda + 2 sigma < -floor is `stable` (decaying);
//! 6. otherwise `undetermined`: too close to call.
//!
//! The rate is a property of the dynamics, not of the record: a run of twice the length gives
//! the same lambda (to its uncertainty), so the verdict does not depend on how long a run is.

use super::summary::Failure;
use crate::scenario::StabilityParams;
use serde::Serialize;

/// The three outcomes of the verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    /// The loop is stable on this record.
    Stable,
    /// The loop is unstable on this record.
    Unstable,
    /// The record cannot tell (too short, or too close to call).
    Undetermined,
}

impl Outcome {
    /// The name written in tables and CSV (`stable`, `unstable`, `undetermined`).
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Stable => "stable",
            Outcome::Unstable => "unstable",
            Outcome::Undetermined => "undetermined",
        }
    }
}

impl std::fmt::Display for Outcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The verdict and its evidence.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verdict {
    /// Stable, unstable or undetermined.
    pub outcome: Outcome,
    /// Why, in words (which rule decided).
    pub reason: String,
    /// Fitted growth rate lambda of the envelope [1/s] (absent when fewer than two windows
    /// were above the numerical floor; `reason` says so).
    pub growth_rate_per_s: Option<f64>,
    /// Standard error of lambda [1/s].
    pub growth_rate_sigma_per_s: Option<f64>,
    /// Envelope windows analysed.
    pub windows: usize,
    /// Envelope in the first window [m/s] (0 without windows).
    pub envelope_first_m_per_s: f64,
    /// Largest envelope [m/s].
    pub envelope_max_m_per_s: f64,
    /// Envelope in the last window [m/s].
    pub envelope_last_m_per_s: f64,
}

/// Miller's margin over the run: the dissipation available (delta_available plus the injected
/// b*) minus alpha, at its smallest.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MillerMargin {
    /// Smallest delta_available + b* - alpha over the samples where alpha was defined
    /// [N s/m] (absent when alpha was never defined).
    pub min_n_s_per_m: Option<f64>,
    /// Time of that sample [s].
    pub time_s: Option<f64>,
    /// Whether Miller's condition (margin >= 0) was violated at any sample.
    pub violated: bool,
    /// Samples at which it was violated.
    pub violated_samples: usize,
}

/// Streaming minimum of the margin.
#[derive(Debug, Clone, Copy)]
pub(crate) struct MarginTracker {
    delta: f64,
    min: Option<(f64, f64)>,
    violated: usize,
}

impl MarginTracker {
    pub(crate) fn new(delta: f64) -> Self {
        Self {
            delta,
            min: None,
            violated: 0,
        }
    }

    pub(crate) fn push(&mut self, time: f64, alpha: f64, injected: f64, defined: bool) {
        if !defined || !alpha.is_finite() {
            return;
        }
        let m = self.delta + injected - alpha;
        if m < 0.0 {
            self.violated += 1;
        }
        if self.min.is_none_or(|(v, _)| m < v) {
            self.min = Some((m, time));
        }
    }

    pub(crate) fn finish(&self) -> MillerMargin {
        MillerMargin {
            min_n_s_per_m: self.min.map(|m| m.0),
            time_s: self.min.map(|m| m.1),
            violated: self.violated > 0,
            violated_samples: self.violated,
        }
    }
}

/// Numerical floor of the envelope [m/s]: below it an oscillation has decayed to round-off.
const ENVELOPE_FLOOR_M_PER_S: f64 = 1e-12;

/// The verdict of a record (module doc): device velocity `v` [m/s] at period `t` [s], analysed
/// from sample `start` (the first contact).
pub fn verdict(
    p: &StabilityParams,
    t: f64,
    v: &[f64],
    start: usize,
    failure: Option<&Failure>,
    energy_generated_j: f64,
) -> Verdict {
    let env = envelope(p, t, v, start);
    let n = env.len();
    let first = env.first().map_or(0.0, |e| e.1);
    let last = env.last().map_or(0.0, |e| e.1);
    let max = env.iter().map(|e| e.1).fold(0.0, f64::max);
    let fit = fit_rate(&env);
    let make = |outcome, reason: String| Verdict {
        outcome,
        reason,
        growth_rate_per_s: fit.map(|f| f.0),
        growth_rate_sigma_per_s: fit.map(|f| f.1),
        windows: n,
        envelope_first_m_per_s: first,
        envelope_max_m_per_s: max,
        envelope_last_m_per_s: last,
    };
    if let Some(f) = failure {
        return make(Outcome::Unstable, format!("diverged: {f}"));
    }
    if energy_generated_j > p.energy_bound_j {
        return make(
            Outcome::Unstable,
            format!(
                "the environment put out {energy_generated_j:.3e} J, more than the bound of {:.3e} J",
                p.energy_bound_j
            ),
        );
    }
    if n < p.min_windows as usize {
        return make(
            Outcome::Undetermined,
            format!(
                "too short: {n} envelope windows of {} s after the first contact, {} needed",
                p.envelope_window_s, p.min_windows
            ),
        );
    }
    if last < p.oscillation_threshold_m_per_s {
        return make(
            Outcome::Stable,
            format!(
                "the oscillation is below {:.1e} m/s at the end of the record",
                p.oscillation_threshold_m_per_s
            ),
        );
    }
    if first > 0.0 && max >= p.growth_factor * first && last >= 0.5 * max {
        return make(
            Outcome::Unstable,
            format!(
                "the oscillation grew {:.3}-fold from its first window and stays there",
                max / first
            ),
        );
    }
    let floor = p.rate_floor_per_s;
    match fit {
        Some((rate, sigma)) if rate - 2.0 * sigma > floor => make(
            Outcome::Unstable,
            format!("growing at {rate:.4} +- {sigma:.1e} 1/s"),
        ),
        Some((rate, sigma)) if rate + 2.0 * sigma < -floor => make(
            Outcome::Stable,
            format!("decaying at {rate:.4} +- {sigma:.1e} 1/s"),
        ),
        Some((rate, sigma)) => make(
            Outcome::Undetermined,
            format!(
                "too close to call: growth rate {rate:.4} +- {sigma:.1e} 1/s within {floor} 1/s of zero (two sigma)"
            ),
        ),
        None => make(
            Outcome::Undetermined,
            "too close to call: fewer than two envelope windows above round-off".into(),
        ),
    }
}

/// The envelope windows (centre time [s], largest |detrended velocity| [m/s]) over the
/// analysis span after `start`.
fn envelope(p: &StabilityParams, t: f64, v: &[f64], start: usize) -> Vec<(f64, f64)> {
    let half = (p.detrend_window_s / (2.0 * t)).round() as usize;
    // detrended samples exist where the whole centred window lies inside the record
    let lo = start.max(half);
    let span = (p.analysis_s / t).round() as usize;
    let hi = v.len().saturating_sub(half).min(start.saturating_add(span));
    if hi <= lo {
        return Vec::new();
    }
    // running sum for the centred moving average
    let mut prefix = Vec::with_capacity(v.len() + 1);
    prefix.push(0.0);
    for x in v {
        prefix.push(prefix.last().copied().unwrap_or(0.0) + x);
    }
    let detrended = |k: usize| {
        if half == 0 {
            return v[k];
        }
        let (a, b) = (k - half, k + half + 1);
        v[k] - (prefix[b] - prefix[a]) / (b - a) as f64
    };
    let win = ((p.envelope_window_s / t).round() as usize).max(1);
    let mut out = Vec::new();
    let mut i = lo;
    while i + win <= hi {
        let m = (i..i + win).map(|k| detrended(k).abs()).fold(0.0, f64::max);
        out.push(((i as f64 + win as f64 / 2.0) * t, m));
        i += win;
    }
    out
}

/// Least-squares slope of ln(envelope) against time over the windows above the floor, and its
/// standard error; `None` with fewer than two such windows.
fn fit_rate(env: &[(f64, f64)]) -> Option<(f64, f64)> {
    let pts: Vec<(f64, f64)> = env
        .iter()
        .filter(|e| e.1 > ENVELOPE_FLOOR_M_PER_S)
        .map(|e| (e.0, e.1.ln()))
        .collect();
    let n = pts.len();
    if n < 2 {
        return None;
    }
    let nf = n as f64;
    let mt = pts.iter().map(|p| p.0).sum::<f64>() / nf;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / nf;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mt).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mt) * (p.1 - my)).sum();
    let slope = sxy / sxx;
    let sigma = if n > 2 {
        let ss: f64 = pts
            .iter()
            .map(|p| (p.1 - my - slope * (p.0 - mt)).powi(2))
            .sum();
        (ss / (nf - 2.0) / sxx).sqrt()
    } else {
        f64::INFINITY
    };
    Some((slope, sigma))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> StabilityParams {
        StabilityParams::default()
    }

    /// A sampled v = A e^{rate t} sin(2 pi f t) plus a slow ramp (the operator's motion).
    fn signal(rate: f64, amp: f64, seconds: f64) -> Vec<f64> {
        let t = 1e-3;
        (0..(seconds / t) as usize)
            .map(|k| {
                let time = k as f64 * t;
                amp * (rate * time).exp() * (2.0 * std::f64::consts::PI * 20.0 * time).sin()
                    + 0.01 * time
            })
            .collect()
    }

    #[test]
    fn fitted_rate_is_the_exponential_rate_whatever_the_length() {
        for rate in [-2.0, -0.3, 0.3, 1.5] {
            for seconds in [2.0, 8.0] {
                let v = signal(rate, 0.05, seconds);
                let p = StabilityParams {
                    analysis_s: seconds,
                    ..params()
                };
                let vd = verdict(&p, 1e-3, &v, 0, None, 0.0);
                let got = vd.growth_rate_per_s.unwrap();
                assert!(
                    (got - rate).abs() < 0.02 * rate.abs(),
                    "{rate} {seconds}: {vd:?}"
                );
            }
        }
    }

    #[test]
    fn outcomes_by_rule() {
        let p = params();
        let decaying = verdict(&p, 1e-3, &signal(-0.5, 0.05, 2.0), 0, None, 0.0);
        assert_eq!(decaying.outcome, Outcome::Stable, "{decaying:?}");
        let growing = verdict(&p, 1e-3, &signal(0.2, 0.05, 2.0), 0, None, 0.0);
        assert_eq!(growing.outcome, Outcome::Unstable, "{growing:?}");
        let flat = verdict(&p, 1e-3, &signal(0.0, 0.05, 2.0), 0, None, 0.0);
        assert_eq!(flat.outcome, Outcome::Undetermined, "{flat:?}");
        let tiny = verdict(&p, 1e-3, &signal(0.2, 1e-4, 2.0), 0, None, 0.0);
        assert_eq!(tiny.outcome, Outcome::Stable, "below threshold: {tiny:?}");
        // grew, then decayed below the threshold: stable
        let v: Vec<f64> = signal(0.0, 0.05, 2.0)
            .iter()
            .enumerate()
            .map(|(k, x)| {
                x * if k < 500 {
                    k as f64 / 100.0
                } else {
                    (-(k as f64 - 500.0) / 100.0).exp() * 5.0
                }
            })
            .collect();
        let settled = verdict(&p, 1e-3, &v, 0, None, 0.0);
        assert_eq!(settled.outcome, Outcome::Stable, "{settled:?}");
        let short = verdict(&p, 1e-3, &signal(-0.5, 0.05, 0.5), 0, None, 0.0);
        assert_eq!(short.outcome, Outcome::Undetermined, "{short:?}");
        let saturated: Vec<f64> = signal(3.0, 0.01, 2.0)
            .iter()
            .map(|x| x.clamp(-0.1, 0.1))
            .collect();
        let grown = verdict(&p, 1e-3, &saturated, 0, None, 0.0);
        assert_eq!(grown.outcome, Outcome::Unstable, "{grown:?}");
        let energetic = verdict(&p, 1e-3, &signal(-0.5, 0.05, 2.0), 0, None, 1.0);
        assert_eq!(energetic.outcome, Outcome::Unstable);
    }

    #[test]
    fn margin_tracks_the_smallest_and_counts_violations() {
        let mut m = MarginTracker::new(0.1);
        m.push(0.0, 0.05, 0.0, true);
        m.push(0.001, 0.3, 0.1, true);
        m.push(0.002, f64::NAN, 0.0, false);
        m.push(0.003, 0.25, 0.0, true);
        let r = m.finish();
        assert_eq!(r.min_n_s_per_m, Some(0.1 - 0.25));
        assert_eq!(r.time_s, Some(0.003));
        assert_eq!(r.violated_samples, 2);
        assert!(r.violated);
    }
}
