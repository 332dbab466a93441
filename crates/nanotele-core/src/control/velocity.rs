//! Velocity of the device from its sampled encoder positions (paper section 5, Fig. 10).
//!
//! Two estimates, selectable in `[velocity] method`:
//!
//! - **Backward difference**, v_k = (x_k - x_{k-1}) / T: the classic haptic estimate (and the
//!   one Miller's and Colgate's wall analyses assume). With a 10 um encoder at 1 kHz its
//!   resolution is q / T = 10 mm/s, 40 % of the default approach speed: the noise of Fig. 10.
//! - **High-gain observer** (Khalil's two-state observer), on the measured position y:
//!
//!   ```text
//!   x_hat' = v_hat + (alpha1 / eps) (y - x_hat)
//!   v_hat' =         (alpha2 / eps^2) (y - x_hat)
//!   ```
//!
//!   Its poles are the roots of `eps^2 s^2 + alpha1 eps s + alpha2`; the defaults
//!   alpha1 = 2, alpha2 = 1 put a double pole at -1/eps (critically damped). From y to the
//!   velocity estimate it is `alpha2 s / (eps^2 s^2 + alpha1 eps s + alpha2)`, a derivative
//!   behind a second-order low pass of bandwidth about 1/eps: at a constant acceleration a the
//!   steady velocity error is `alpha1 eps a / alpha2` (2 eps a for the defaults), and a sine of
//!   frequency w comes out with gain `1 / (1 + (eps w)^2)` and phase lag `2 atan(eps w)`.
//!   The acceleration estimate is the observer's own `v_hat' = (alpha2 / eps^2) (y - x_hat)`,
//!   i.e. `alpha2 s^2 / (eps^2 s^2 + alpha1 eps s + alpha2)` applied to y.
//!
//! **Discretisation.** The observer is linear with the scalar input y, so it is discretised
//! *exactly* (matrix exponential of the augmented matrix, [`crate::integrate::Discretisation`])
//! for an input that is linear between samples (first-order hold): at sample k the state is
//! propagated from t_{k-1} to t_k with y interpolated between y_{k-1} and y_k. That is exact for
//! the piecewise-linear interpolant of the encoder samples, stable for every eps > 0 (discrete
//! poles e^{-T/eps}), and uses y_k at t_k, so the estimate has no extra sample of delay (a
//! zero-order hold would add a lag of T/2, i.e. an error a T / 2 at constant acceleration).
//!
//! **Default eps = 1.5 ms** for the 1 kHz loop and the 10 um encoder: see
//! [`VelocityParams::observer_epsilon_s`] and `docs/model.md` ("Learning the environment").

use crate::integrate::Discretisation;
use crate::scenario::VelocityParams;
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

pub use crate::scenario::VelocityMethod;

/// Parameters of the high-gain observer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HighGainObserverParams {
    /// Gain eps [s]; the bandwidth is about 1/eps.
    pub epsilon_s: f64,
    /// alpha1 [-] (coefficient of `eps s` in the characteristic polynomial).
    pub alpha1: f64,
    /// alpha2 [-] (constant coefficient of the characteristic polynomial).
    pub alpha2: f64,
}

impl Default for HighGainObserverParams {
    /// The `[velocity]` section's defaults: eps = 1.5 ms, alpha1 = 2, alpha2 = 1 (a double pole
    /// at -667 rad/s, 106 Hz); why 1.5 ms: [`VelocityParams::observer_epsilon_s`].
    fn default() -> Self {
        Self::from_section(&VelocityParams::default())
    }
}

impl HighGainObserverParams {
    /// The observer parameters of a `[velocity]` section.
    pub fn from_section(p: &VelocityParams) -> Self {
        Self {
            epsilon_s: p.observer_epsilon_s,
            alpha1: p.observer_alpha1,
            alpha2: p.observer_alpha2,
        }
    }
}

/// The two-state high-gain observer, discretised exactly for inputs linear between samples.
#[derive(Debug, Clone, PartialEq)]
pub struct HighGainObserver {
    params: HighGainObserverParams,
    disc: Discretisation<2, 1>,
    /// (x_hat, v_hat) at the last sample.
    state: SVector<f64, 2>,
    last_y: Option<f64>,
}

impl HighGainObserver {
    /// An observer at sample period `period` [s]. It starts at the first measurement with a
    /// zero velocity estimate.
    pub fn new(params: HighGainObserverParams, period: f64) -> Self {
        let HighGainObserverParams {
            epsilon_s: e,
            alpha1: a1,
            alpha2: a2,
        } = params;
        let a = SMatrix::<f64, 2, 2>::new(-a1 / e, 1.0, -a2 / (e * e), 0.0);
        let b = SMatrix::<f64, 2, 1>::new(a1 / e, a2 / (e * e));
        Self {
            params,
            disc: Discretisation::new(&a, &b, period),
            state: SVector::zeros(),
            last_y: None,
        }
    }

    /// Its parameters.
    pub fn params(&self) -> HighGainObserverParams {
        self.params
    }

    /// Feed the position measured at this sample [m]; returns the velocity estimate [m/s].
    #[inline]
    pub fn update(&mut self, y: f64) -> f64 {
        match self.last_y {
            None => self.state = SVector::<f64, 2>::new(y, 0.0),
            Some(prev) => {
                self.state = self.disc.step(
                    &self.state,
                    &SVector::<f64, 1>::new(prev),
                    &SVector::<f64, 1>::new(y),
                );
            }
        }
        self.last_y = Some(y);
        self.state[1]
    }

    /// Position estimate x_hat at the last sample [m].
    pub fn position(&self) -> f64 {
        self.state[0]
    }

    /// Velocity estimate v_hat at the last sample [m/s].
    pub fn velocity(&self) -> f64 {
        self.state[1]
    }

    /// Acceleration estimate v_hat' = (alpha2 / eps^2) (y - x_hat) at the last sample
    /// [m/s^2] (0 before the first sample). At a constant acceleration a it settles at
    /// a (1 - alpha2 T^2 / (12 eps^2)) (3.7 % low at the defaults): the linear interpolant the
    /// observer is driven by exceeds the parabola by a T^2 / 12 on average.
    pub fn acceleration(&self) -> f64 {
        let p = &self.params;
        self.last_y.map_or(0.0, |y| {
            p.alpha2 / (p.epsilon_s * p.epsilon_s) * (y - self.state[0])
        })
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Inner {
    Backward { period: f64, last: Option<f64> },
    Observer(HighGainObserver),
}

/// A velocity estimator over sampled positions.
#[derive(Debug, Clone, PartialEq)]
pub struct VelocityEstimator {
    inner: Inner,
}

impl VelocityEstimator {
    /// A new estimator at sample period `period` [s], the observer (if chosen) with its
    /// default parameters; the first estimate is 0.
    pub fn new(method: VelocityMethod, period: f64) -> Self {
        Self::with_observer(method, HighGainObserverParams::default(), period)
    }

    /// A new estimator with the given observer parameters (used if `method` is the observer).
    pub fn with_observer(
        method: VelocityMethod,
        observer: HighGainObserverParams,
        period: f64,
    ) -> Self {
        let inner = match method {
            VelocityMethod::BackwardDifference => Inner::Backward { period, last: None },
            VelocityMethod::HighGainObserver => {
                Inner::Observer(HighGainObserver::new(observer, period))
            }
        };
        Self { inner }
    }

    /// The estimator a scenario's `[velocity]` section describes.
    pub fn from_params(p: &VelocityParams, period: f64) -> Self {
        Self::with_observer(p.method, HighGainObserverParams::from_section(p), period)
    }

    /// Feed the position measured at this sample [m]; returns the velocity estimate [m/s].
    #[inline]
    pub fn update(&mut self, x: f64) -> f64 {
        match &mut self.inner {
            Inner::Backward { period, last } => {
                let v = last.map_or(0.0, |prev| (x - prev) / *period);
                *last = Some(x);
                v
            }
            Inner::Observer(o) => o.update(x),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn observer_default_is_the_velocity_section_default() {
        let o = HighGainObserverParams::default();
        assert_eq!((o.epsilon_s, o.alpha1, o.alpha2), (1.5e-3, 2.0, 1.0));
        let v = VelocityParams::default();
        assert_eq!(HighGainObserverParams::from_section(&v), o);
    }

    #[test]
    fn backward_difference_of_a_ramp_is_its_slope() {
        let mut e = VelocityEstimator::new(VelocityMethod::BackwardDifference, 1e-3);
        assert_eq!(e.update(0.5), 0.0);
        for k in 1..10 {
            let v = e.update(0.5 + 0.02 * k as f64 * 1e-3);
            assert!((v - 0.02).abs() < 1e-12);
        }
    }

    /// From rest on a ramp y = c t the continuous observer (double pole at -1/eps) has the
    /// closed form v_hat(t) = c (1 - (1 + t / eps) e^{-t / eps}); a ramp is linear between
    /// samples, so the discretisation must reproduce it to rounding.
    #[test]
    fn observer_is_exact_on_a_ramp() {
        let (t, eps, c) = (1e-3, 2e-3, 0.03);
        let mut o = HighGainObserver::new(
            HighGainObserverParams {
                epsilon_s: eps,
                ..Default::default()
            },
            t,
        );
        assert_eq!(o.update(0.0), 0.0);
        for k in 1..50 {
            let tk = k as f64 * t;
            let v = o.update(c * tk);
            let exact = c * (1.0 - (1.0 + tk / eps) * (-tk / eps).exp());
            assert!((v - exact).abs() < 1e-12 * c, "k = {k}: {v} vs {exact}");
        }
    }

    #[test]
    fn estimator_selects_the_observer() {
        let p = VelocityParams {
            method: VelocityMethod::HighGainObserver,
            observer_epsilon_s: 5e-3,
            ..Default::default()
        };
        let mut e = VelocityEstimator::from_params(&p, 1e-3);
        let mut o = HighGainObserver::new(
            HighGainObserverParams {
                epsilon_s: 5e-3,
                ..Default::default()
            },
            1e-3,
        );
        for k in 0..20 {
            let x = (k as f64 * 0.1).sin();
            assert_eq!(e.update(x), o.update(x));
        }
    }
}
