//! The high-gain observer against its closed-form behaviour, and Fig. 10 on the default run.

use nanotele_core::control::velocity::{
    HighGainObserver, HighGainObserverParams, VelocityEstimator, VelocityMethod,
};
use nanotele_core::scenario::Scenario;
use nanotele_lab::experiment::velocity_study::velocity_study;
use std::f64::consts::PI;

fn observer(eps: f64, a1: f64, a2: f64, t: f64) -> HighGainObserver {
    HighGainObserver::new(
        HighGainObserverParams {
            epsilon_s: eps,
            alpha1: a1,
            alpha2: a2,
        },
        t,
    )
}

/// y = a t^2 / 2: the error dynamics e1' = e2 - (a1/eps) e1, e2' = a - (a2/eps^2) e1 settle at
/// e1 = eps^2 a / a2, e2 = a1 eps a / a2 (2 eps a for a1 = 2, a2 = 1). The observer is driven
/// by the linear interpolant of the samples, which exceeds the parabola by a T^2 / 12 on
/// average, so at the samples y - x_hat = eps^2 a / a2 - a T^2 / 12 and the acceleration
/// estimate (a2 / eps^2)(y - x_hat) settles at a (1 - a2 T^2 / (12 eps^2)).
#[test]
fn steady_velocity_error_at_constant_acceleration_is_alpha1_eps_a_over_alpha2() {
    let t = 1e-3;
    for &(eps, a1, a2, a) in &[
        (1.5e-3, 2.0, 1.0, 0.8),
        (3e-3, 2.0, 1.0, -2.0),
        (2e-3, 3.0, 2.0, 1.0),
    ] {
        let mut o = observer(eps, a1, a2, t);
        let mut err = 0.0;
        // 200 eps of settling
        let n = (200.0 * eps / t) as usize;
        for k in 0..=n {
            let tk = k as f64 * t;
            let v = o.update(0.5 * a * tk * tk);
            err = a * tk - v;
        }
        let expected = a1 * eps * a / a2;
        assert!(
            (err - expected).abs() < 2e-3 * expected.abs(),
            "eps {eps}, a1 {a1}, a2 {a2}: error {err}, expected {expected}"
        );
        let acc = a * (1.0 - a2 * t * t / (12.0 * eps * eps));
        assert!(
            (o.acceleration() - acc).abs() < 2e-3 * a.abs(),
            "acceleration {} vs {acc}",
            o.acceleration()
        );
    }
}

/// The backward difference of a parabola is the velocity half a sample earlier: error a T / 2.
#[test]
fn backward_difference_lags_half_a_sample() {
    let (t, a) = (1e-3, 0.8);
    let mut e = VelocityEstimator::new(VelocityMethod::BackwardDifference, t);
    let mut err = 0.0;
    for k in 0..100 {
        let tk = k as f64 * t;
        err = a * tk - e.update(0.5 * a * tk * tk);
    }
    assert!((err - a * t / 2.0).abs() < 1e-9, "{err}");
}

/// A sine x = A sin(w t) comes out as A w g cos(w t - phi) with, for a1 = 2, a2 = 1, the
/// gain g = 1 / (1 + (eps w)^2) and the lag phi = 2 atan(eps w) of 1 / (eps s + 1)^2.
#[test]
fn tracks_a_sine_with_the_closed_form_gain_and_phase() {
    let t = 1e-3;
    for &(eps, f) in &[(1.5e-3, 5.0), (1.5e-3, 20.0), (4e-3, 10.0)] {
        let w = 2.0 * PI * f;
        let amp = 1e-3;
        let mut o = observer(eps, 2.0, 1.0, t);
        // skip 1 s of transients, then project on cos and sin over whole periods
        let periods = (f as usize).max(1) * 2;
        let n0 = 1000;
        let n1 = n0 + (periods as f64 / f / t).round() as usize;
        let (mut c, mut s) = (0.0, 0.0);
        for k in 0..n1 {
            let tk = k as f64 * t;
            let v = o.update(amp * (w * tk).sin());
            if k >= n0 {
                c += v * (w * tk).cos();
                s += v * (w * tk).sin();
            }
        }
        let m = (n1 - n0) as f64 / 2.0;
        let (c, s) = (c / m, s / m);
        let gain = (c * c + s * s).sqrt() / (amp * w);
        let lag = s.atan2(c); // v = G cos(w t - lag) -> c = G cos(lag), s = G sin(lag)
        let g_exp = 1.0 / (1.0 + (eps * w).powi(2));
        let lag_exp = 2.0 * (eps * w).atan();
        assert!(
            (gain - g_exp).abs() < 2e-3 * g_exp,
            "eps {eps}, f {f}: gain {gain} vs {g_exp}"
        );
        assert!(
            (lag - lag_exp).abs() < 2e-3,
            "eps {eps}, f {f}: lag {lag} vs {lag_exp}"
        );
    }
}

/// Fig. 10: on the default run the backward difference carries the quantisation noise, about
/// q / (T sqrt 6) RMS for a uniform rounding error of variance q^2 / 12 on both samples, and
/// the observer is several times closer to the true velocity.
#[test]
fn fig10_observer_is_smoother_than_differentiation() {
    let s = Scenario::default();
    let study = velocity_study(&s);
    let sm = &study.summary;
    let q = s.device.encoder_step_m;
    let t = s.period_s();
    let noise = q / (t * 6f64.sqrt());
    let d = sm.differentiated.rms_m_per_s;
    assert!(
        d > 0.8 * noise && d < 1.4 * noise,
        "differentiated {d} vs {noise}"
    );
    assert!(
        sm.observed.rms_m_per_s < d / 3.0,
        "observed {} vs differentiated {d}",
        sm.observed.rms_m_per_s
    );
    assert!(sm.observed.peak_m_per_s < sm.differentiated.peak_m_per_s);
    assert_eq!(study.rows.len(), sm.samples);
}
