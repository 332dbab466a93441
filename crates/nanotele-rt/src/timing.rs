//! Timing statistics of a session (`DIR/timing.json`): p50, p99, p99.9 and max of the period
//! jitter, the compute time and the round trip.

use serde::Serialize;

/// Order statistics of a set of durations [us].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Percentiles {
    /// Number of values.
    pub count: usize,
    /// Median [us].
    pub p50_us: f64,
    /// 99th percentile [us].
    pub p99_us: f64,
    /// 99.9th percentile [us].
    pub p999_us: f64,
    /// Largest value [us].
    pub max_us: f64,
    /// Mean [us].
    pub mean_us: f64,
}

impl Percentiles {
    /// The statistics of `values` [us] (NaN ignored; all NaN or empty gives count 0 and NaN
    /// fields). The p-quantile is the value of rank ceil(p n) (nearest rank).
    pub fn of(values: impl IntoIterator<Item = f64>) -> Self {
        let mut v: Vec<f64> = values.into_iter().filter(|x| !x.is_nan()).collect();
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let q = |p: f64| {
            if n == 0 {
                f64::NAN
            } else {
                let rank = ((p * n as f64).ceil() as usize).clamp(1, n);
                v[rank - 1]
            }
        };
        Self {
            count: n,
            p50_us: q(0.5),
            p99_us: q(0.99),
            p999_us: q(0.999),
            max_us: q(1.0),
            mean_us: if n == 0 {
                f64::NAN
            } else {
                v.iter().sum::<f64>() / n as f64
            },
        }
    }
}

impl std::fmt::Display for Percentiles {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "p50 {:.1} us, p99 {:.1} us, p99.9 {:.1} us, max {:.1} us",
            self.p50_us, self.p99_us, self.p999_us, self.max_us
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles() {
        let p = Percentiles::of((1..=1000).map(f64::from));
        assert_eq!(
            (p.count, p.p50_us, p.p99_us, p.p999_us, p.max_us),
            (1000, 500.0, 990.0, 999.0, 1000.0)
        );
        assert_eq!(p.mean_us, 500.5);
        let p = Percentiles::of([3.0, f64::NAN, 1.0]);
        assert_eq!((p.count, p.p50_us, p.max_us), (2, 1.0, 3.0));
        let e = Percentiles::of([]);
        assert!(e.count == 0 && e.p50_us.is_nan());
    }
}
