//! Levenberg-Marquardt (`trainlm` schedule) on reference problems with known answers, its
//! stopping rules, its invariants, and a comparison with the `levenberg-marquardt` crate.

use nanotele_core::surrogate::lm::{self, LeastSquares, LmError, LmOptions, StopReason};
use proptest::prelude::*;

/// Rosenbrock's function as residuals: r1 = 10 (y - x^2), r2 = 1 - x; optimum (1, 1).
struct Rosenbrock;

impl LeastSquares for Rosenbrock {
    fn n_params(&self) -> usize {
        2
    }
    fn n_residuals(&self) -> usize {
        2
    }
    fn residual(&self, i: usize, p: &[f64]) -> f64 {
        if i == 0 {
            10.0 * (p[1] - p[0] * p[0])
        } else {
            1.0 - p[0]
        }
    }
    fn residual_and_gradient(&self, i: usize, p: &[f64], g: &mut [f64]) -> f64 {
        if i == 0 {
            g[0] = -20.0 * p[0];
            g[1] = 10.0;
        } else {
            g[0] = -1.0;
            g[1] = 0.0;
        }
        self.residual(i, p)
    }
}

/// Fit of y = A exp(-k t) (+ C if `offset`) to given points; params [A, k, (C)].
struct ExpDecay {
    t: Vec<f64>,
    y: Vec<f64>,
    offset: bool,
}

impl ExpDecay {
    fn new(t: Vec<f64>, y: Vec<f64>, offset: bool) -> Self {
        Self { t, y, offset }
    }
}

impl LeastSquares for ExpDecay {
    fn n_params(&self) -> usize {
        if self.offset { 3 } else { 2 }
    }
    fn n_residuals(&self) -> usize {
        self.t.len()
    }
    fn residual(&self, i: usize, p: &[f64]) -> f64 {
        let c = if self.offset { p[2] } else { 0.0 };
        p[0] * (-p[1] * self.t[i]).exp() + c - self.y[i]
    }
    fn residual_and_gradient(&self, i: usize, p: &[f64], g: &mut [f64]) -> f64 {
        let e = (-p[1] * self.t[i]).exp();
        g[0] = e;
        g[1] = -p[0] * self.t[i] * e;
        if self.offset {
            g[2] = 1.0;
        }
        self.residual(i, p)
    }
}

/// Straight line y = a + b t: residuals a + b t_i - y_i.
struct Line {
    t: Vec<f64>,
    y: Vec<f64>,
}

impl LeastSquares for Line {
    fn n_params(&self) -> usize {
        2
    }
    fn n_residuals(&self) -> usize {
        self.t.len()
    }
    fn residual(&self, i: usize, p: &[f64]) -> f64 {
        p[0] + p[1] * self.t[i] - self.y[i]
    }
    fn residual_and_gradient(&self, i: usize, p: &[f64], g: &mut [f64]) -> f64 {
        g[0] = 1.0;
        g[1] = self.t[i];
        self.residual(i, p)
    }
}

/// A problem that lies about its gradient (sign flipped): no LM step can lower its error.
struct WrongGradient;

impl LeastSquares for WrongGradient {
    fn n_params(&self) -> usize {
        1
    }
    fn n_residuals(&self) -> usize {
        1
    }
    fn residual(&self, _: usize, p: &[f64]) -> f64 {
        p[0] - 3.0
    }
    fn residual_and_gradient(&self, i: usize, p: &[f64], g: &mut [f64]) -> f64 {
        g[0] = -1.0;
        self.residual(i, p)
    }
}

/// Deterministic pseudo-noise in [-1, 1] (a fixed hash, so tests do not depend on an RNG).
fn noise(i: usize) -> f64 {
    let x = (i as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    let x = (x ^ (x >> 31)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
}

fn no_progress(_: &lm::EpochRecord) {}

#[test]
fn rosenbrock_reaches_one_one_from_the_classic_start() {
    let r = lm::minimize(
        &Rosenbrock,
        None,
        &[-1.2, 1.0],
        &LmOptions::default(),
        no_progress,
    )
    .expect("valid problem");
    assert!((r.params[0] - 1.0).abs() < 1e-6, "{:?}", r.params);
    assert!((r.params[1] - 1.0).abs() < 1e-6, "{:?}", r.params);
    assert!(r.train_mse < 1e-12);
    assert!(
        matches!(r.stop, StopReason::MinGradient | StopReason::GoalReached),
        "{:?}",
        r.stop
    );
    assert!(r.epochs < 100, "took {} epochs", r.epochs);
}

#[test]
fn exponential_decay_recovers_amplitude_and_rate() {
    let (a, k) = (2.5, 1.3);
    let t: Vec<f64> = (0..50).map(|i| i as f64 * 0.1).collect();
    let y = t.iter().map(|&t| a * (-k * t).exp()).collect();
    let p = ExpDecay::new(t, y, false);
    let r = lm::minimize(&p, None, &[1.0, 0.5], &LmOptions::default(), no_progress)
        .expect("valid problem");
    assert!((r.params[0] - a).abs() < 1e-8 * a, "{:?}", r.params);
    assert!((r.params[1] - k).abs() < 1e-8 * k, "{:?}", r.params);
}

#[test]
fn straight_line_matches_the_closed_form_least_squares_solution() {
    let t: Vec<f64> = (0..40).map(|i| i as f64 * 0.25 - 3.0).collect();
    let y: Vec<f64> = t
        .iter()
        .enumerate()
        .map(|(i, &t)| 0.7 - 1.9 * t + 0.3 * noise(i))
        .collect();
    // Closed form: b = S_ty / S_tt, a = mean(y) - b mean(t).
    let n = t.len() as f64;
    let (tm, ym) = (t.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let stt: f64 = t.iter().map(|t| (t - tm) * (t - tm)).sum();
    let sty: f64 = t.iter().zip(&y).map(|(t, y)| (t - tm) * (y - ym)).sum();
    let b = sty / stt;
    let a = ym - b * tm;
    let r = lm::minimize(
        &Line { t, y },
        None,
        &[0.0, 0.0],
        &LmOptions::default(),
        no_progress,
    )
    .expect("valid problem");
    assert!((r.params[0] - a).abs() < 1e-9, "{} vs {a}", r.params[0]);
    assert!((r.params[1] - b).abs() < 1e-9, "{} vs {b}", r.params[1]);
}

#[test]
fn mu_follows_the_trainlm_schedule() {
    // A linear problem: the first Gauss-Newton-like step succeeds, so mu -> mu * mu_dec.
    let t: Vec<f64> = (0..10).map(|i| i as f64).collect();
    let y = t.iter().map(|t| 1.0 + 2.0 * t).collect();
    let mut mus = Vec::new();
    lm::minimize(
        &Line { t, y },
        None,
        &[0.0, 0.0],
        &LmOptions::default(),
        |r| mus.push((r.epoch, r.mu, r.accepted)),
    )
    .expect("valid problem");
    assert_eq!(mus[0], (0, 1e-3, false));
    assert_eq!(mus[1].0, 1);
    assert!(
        (mus[1].1 - 1e-4).abs() < 1e-18,
        "mu after a success: {}",
        mus[1].1
    );
    assert!(mus[1].2);
}

#[test]
fn hopeless_problem_stops_at_mu_max_without_moving() {
    let r = lm::minimize(
        &WrongGradient,
        None,
        &[0.0],
        &LmOptions::default(),
        no_progress,
    )
    .expect("valid problem");
    assert_eq!(r.stop, StopReason::MuMax);
    assert_eq!(r.epochs, 1);
    assert_eq!(r.params, vec![0.0]);
    let last = r.history.last().expect("history");
    assert!(!last.accepted);
    assert!(last.mu > 1e10, "mu = {}", last.mu);
    assert_eq!(last.train_mse, 9.0);
}

#[test]
fn max_epochs_is_respected() {
    let options = LmOptions {
        max_epochs: 3,
        ..LmOptions::default()
    };
    let r = lm::minimize(&Rosenbrock, None, &[-1.2, 1.0], &options, no_progress)
        .expect("valid problem");
    assert_eq!(r.stop, StopReason::MaxEpochs);
    assert_eq!(r.epochs, 3);
    assert_eq!(r.history.len(), 4);
}

#[test]
fn validation_stop_returns_the_parameters_best_on_validation() {
    // Training points of one decay, validation points of another: fitting the first drives
    // the validation error up after a while, so validation must stop it.
    let t: Vec<f64> = (0..30).map(|i| i as f64 * 0.1).collect();
    let y_train = t.iter().map(|&t| 2.0 * (-t).exp()).collect();
    let y_val = t.iter().map(|&t| 1.2 * (-0.6 * t).exp()).collect();
    let train = ExpDecay::new(t.clone(), y_train, false);
    let val = ExpDecay::new(t, y_val, false);
    let options = LmOptions {
        max_fail: 2,
        ..LmOptions::default()
    };
    let r = lm::minimize(&train, Some(&val), &[0.5, 0.3], &options, no_progress)
        .expect("valid problem");
    assert_eq!(r.stop, StopReason::ValidationStop);
    let best_val = r
        .history
        .iter()
        .filter_map(|h| h.validation_mse)
        .fold(f64::INFINITY, f64::min);
    assert_eq!(r.validation_mse, Some(best_val));
    // The returned parameters really have that validation error, and are not the last ones.
    let recomputed = lm::mse(&val, &r.params, &options);
    assert!((recomputed - best_val).abs() <= 1e-15 * best_val.max(1e-300));
    assert!(r.best_epoch < r.epochs);
    assert_eq!(r.history[r.epochs].validation_fails, 2);
}

#[test]
fn bad_arguments_are_reported() {
    let e = lm::minimize(
        &Rosenbrock,
        None,
        &[1.0],
        &LmOptions::default(),
        no_progress,
    );
    assert_eq!(
        e.expect_err("wrong length"),
        LmError::ParamCount {
            expected: 2,
            found: 1
        }
    );
    let options = LmOptions {
        mu_inc: 0.5,
        ..LmOptions::default()
    };
    let e = lm::minimize(&Rosenbrock, None, &[1.0, 1.0], &options, no_progress);
    assert!(matches!(
        e,
        Err(LmError::InvalidOption { name: "mu_inc", .. })
    ));
    let e = lm::minimize(
        &Rosenbrock,
        None,
        &[f64::NAN, 1.0],
        &LmOptions::default(),
        no_progress,
    );
    assert!(matches!(e, Err(LmError::NonFiniteStart { .. })));
}

#[test]
fn same_optimum_as_the_levenberg_marquardt_crate() {
    use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
    use nalgebra::{DMatrix, DVector, Dyn, Owned, U3, Vector3};

    // Noisy decay with offset: a non-zero-residual optimum that both must find.
    let t: Vec<f64> = (0..60).map(|i| i as f64 * 0.08).collect();
    let y: Vec<f64> = t
        .iter()
        .enumerate()
        .map(|(i, &t)| 3.0 * (-0.8 * t).exp() + 0.5 + 0.05 * noise(i))
        .collect();
    let ours = ExpDecay::new(t.clone(), y.clone(), true);
    let start = [1.0, 0.3, 0.0];
    let r = lm::minimize(&ours, None, &start, &LmOptions::default(), no_progress)
        .expect("valid problem");

    struct Theirs {
        p: Vector3<f64>,
        fit: ExpDecay,
    }
    impl LeastSquaresProblem<f64, Dyn, U3> for Theirs {
        type ResidualStorage = Owned<f64, Dyn>;
        type JacobianStorage = Owned<f64, Dyn, U3>;
        type ParameterStorage = Owned<f64, U3>;
        fn set_params(&mut self, p: &Vector3<f64>) {
            self.p = *p;
        }
        fn params(&self) -> Vector3<f64> {
            self.p
        }
        fn residuals(&self) -> Option<DVector<f64>> {
            let p = self.p.as_slice();
            Some(DVector::from_fn(self.fit.n_residuals(), |i, _| {
                self.fit.residual(i, p)
            }))
        }
        fn jacobian(&self) -> Option<nalgebra::OMatrix<f64, Dyn, U3>> {
            let p = self.p.as_slice();
            let n = self.fit.n_residuals();
            let mut j = DMatrix::zeros(n, 3);
            let mut g = [0.0; 3];
            for i in 0..n {
                self.fit.residual_and_gradient(i, p, &mut g);
                for (c, gc) in g.iter().enumerate() {
                    j[(i, c)] = *gc;
                }
            }
            Some(j.fixed_columns::<3>(0).into_owned())
        }
    }
    let (solved, report) = LevenbergMarquardt::new().minimize(Theirs {
        p: Vector3::from_column_slice(&start),
        fit: ExpDecay::new(t, y, true),
    });
    assert!(
        report.termination.was_successful(),
        "{:?}",
        report.termination
    );
    for (a, b) in r.params.iter().zip(solved.p.iter()) {
        assert!(
            (a - b).abs() < 1e-6 * b.abs().max(1.0),
            "{:?} vs {:?}",
            r.params,
            solved.p
        );
    }
}

/// A small random problem: a sum of two decays fitted from a random start.
#[derive(Debug, Clone)]
struct TwoDecays {
    t: Vec<f64>,
    y: Vec<f64>,
}

impl LeastSquares for TwoDecays {
    fn n_params(&self) -> usize {
        4
    }
    fn n_residuals(&self) -> usize {
        self.t.len()
    }
    fn residual(&self, i: usize, p: &[f64]) -> f64 {
        let t = self.t[i];
        p[0] * (-p[1] * t).exp() + p[2] * (-p[3] * t).exp() - self.y[i]
    }
    fn residual_and_gradient(&self, i: usize, p: &[f64], g: &mut [f64]) -> f64 {
        let t = self.t[i];
        let (e1, e2) = ((-p[1] * t).exp(), (-p[3] * t).exp());
        g.copy_from_slice(&[e1, -p[0] * t * e1, e2, -p[2] * t * e2]);
        self.residual(i, p)
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The training error never rises from one epoch to the next, and falls at every
    /// accepted step; it also never rises with several chunks (parallel accumulation).
    #[test]
    fn training_error_never_rises(
        amps in prop::array::uniform4(-3.0f64..3.0),
        start in prop::array::uniform4(-2.0f64..2.0),
        n in 3usize..40,
        chunk in 1usize..16,
    ) {
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 0.2).collect();
        let y = t.iter().enumerate()
            .map(|(i, &t)| amps[0] * (-amps[1].abs() * t).exp() + amps[2] * (-amps[3].abs() * t).exp() + 0.01 * noise(i))
            .collect();
        let problem = TwoDecays { t, y };
        let options = LmOptions { max_epochs: 60, chunk_rows: chunk, ..LmOptions::default() };
        let r = lm::minimize(&problem, None, &start, &options, no_progress).expect("finite start");
        for w in r.history.windows(2) {
            prop_assert!(w[1].train_mse <= w[0].train_mse, "{:?} -> {:?}", w[0], w[1]);
            if w[1].accepted {
                prop_assert!(w[1].train_mse < w[0].train_mse);
            } else {
                prop_assert_eq!(w[1].train_mse, w[0].train_mse);
            }
        }
        prop_assert_eq!(r.train_mse, r.history.last().map(|h| h.train_mse).unwrap_or(f64::NAN));
    }
}
