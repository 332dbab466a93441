//! Velocity of the device from its sampled encoder positions. Backward differentiation,
//! v_k = (x_k - x_{k-1}) / T, is the classic haptic estimate (and the one Miller's and Colgate's
//! wall analyses assume).

use serde::{Deserialize, Serialize};

/// Which velocity estimate the loop uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum VelocityMethod {
    /// v_k = (x_k - x_{k-1}) / T.
    BackwardDifference,
}

/// A velocity estimator over sampled positions.
#[derive(Debug, Clone, PartialEq)]
pub struct VelocityEstimator {
    method: VelocityMethod,
    period: f64,
    last: Option<f64>,
}

impl VelocityEstimator {
    /// A new estimator at sample period `period` [s]; the first estimate is 0.
    pub fn new(method: VelocityMethod, period: f64) -> Self {
        Self {
            method,
            period,
            last: None,
        }
    }

    /// Feed the position measured at this sample [m]; returns the velocity estimate [m/s].
    #[inline]
    pub fn update(&mut self, x: f64) -> f64 {
        let v = match (self.method, self.last) {
            (VelocityMethod::BackwardDifference, Some(prev)) => (x - prev) / self.period,
            (_, None) => 0.0,
        };
        self.last = Some(x);
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backward_difference_of_a_ramp_is_its_slope() {
        let mut e = VelocityEstimator::new(VelocityMethod::BackwardDifference, 1e-3);
        assert_eq!(e.update(0.5), 0.0);
        for k in 1..10 {
            let v = e.update(0.5 + 0.02 * k as f64 * 1e-3);
            assert!((v - 0.02).abs() < 1e-12);
        }
    }
}
