//! Levenberg-Marquardt least squares, with the schedule of MATLAB's `trainlm` (the training
//! method of paper section 4.2.1).
//!
//! Minimises the mean squared residual `mse(p) = sum_i r_i(p)^2 / N` of a [`LeastSquares`]
//! problem. Each epoch accumulates `J^T J` and `J^T r` sample by sample at the current
//! parameters, then solves `(J^T J + mu I) dp = -J^T r` by Cholesky and tries `p + dp`:
//! a step is taken only if it lowers the training error (then `mu *= mu_dec`); otherwise
//! `mu *= mu_inc` and the step is solved again, within the same epoch, until one succeeds or
//! `mu > mu_max`. Stopping tests, in `trainlm`'s order, at the start of each epoch: training
//! mse `<= goal`, epoch count, gradient norm `<= min_grad`, `mu >= mu_max`, `max_fail`
//! validation failures in a row. With a validation problem the parameters returned are the
//! ones that were best on validation (as `trainlm` returns the best network).
//!
//! Determinism: the samples are cut into chunks of a fixed number of rows
//! ([`LmOptions::chunk_rows`]); rayon works on the chunks in parallel, each with its own
//! accumulator, and the chunk results are summed in chunk order. The result is therefore the
//! same bits whatever the number of threads or their scheduling. (`J^T J` is formed by
//! nalgebra's matrix product, whose `matrixmultiply` kernels are chosen by CPU features and may
//! use FMA: bitwise equality holds on one kind of CPU, not across kinds.)
//!
//! The gradient norm reported and tested against `min_grad` is that of the training mse,
//! `|2 J^T r / N|`, so it does not grow with the number of samples.

use std::ops::Range;
use std::sync::atomic::{AtomicBool, Ordering};

use nalgebra::{DMatrix, DMatrixView, DVector, DVectorView};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Rows of the Jacobian formed at once before they are folded into `J^T J` by a matrix
/// product (sized so that a block stays in cache).
const BLOCK_ROWS: usize = 256;

/// A nonlinear least-squares problem: residuals `r_i(p)`, `i < n_residuals`, and their
/// gradients. The trainer calls it from several threads at once, hence `Sync`.
pub trait LeastSquares: Sync {
    /// Number of parameters.
    fn n_params(&self) -> usize;

    /// Number of residuals (samples).
    fn n_residuals(&self) -> usize;

    /// Residual `r_i(p)`.
    fn residual(&self, i: usize, params: &[f64]) -> f64;

    /// Residual `r_i(p)`, and its gradient `d r_i / d p` written to `grad_row`
    /// (length [`LeastSquares::n_params`]).
    fn residual_and_gradient(&self, i: usize, params: &[f64], grad_row: &mut [f64]) -> f64;

    /// Residuals of the rows `rows` into `out` (`out.len() == rows.len()`). The default calls
    /// [`LeastSquares::residual`] per row; override it to share work between rows.
    fn residuals(&self, rows: Range<usize>, params: &[f64], out: &mut [f64]) {
        for (o, i) in out.iter_mut().zip(rows) {
            *o = self.residual(i, params);
        }
    }

    /// Residuals and Jacobian rows (row-major, `rows.len() * n_params` values) of the rows
    /// `rows`. The default calls [`LeastSquares::residual_and_gradient`] per row.
    fn residuals_and_jacobian(
        &self,
        rows: Range<usize>,
        params: &[f64],
        residuals: &mut [f64],
        jacobian: &mut [f64],
    ) {
        let n = self.n_params();
        for ((r, g), i) in residuals
            .iter_mut()
            .zip(jacobian.chunks_exact_mut(n))
            .zip(rows)
        {
            *r = self.residual_and_gradient(i, params, g);
        }
    }
}

/// Options of the trainer, named and defaulted as `trainlm`'s `trainParam`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LmOptions {
    /// Maximum number of epochs (`epochs`). Default 1000.
    pub max_epochs: usize,
    /// Training mse at or below which training stops (`goal`). Default 0.
    pub goal: f64,
    /// Gradient norm of the training mse at or below which training stops (`min_grad`).
    /// Default 1e-7.
    pub min_grad: f64,
    /// Initial damping mu (`mu`). Default 1e-3.
    pub mu: f64,
    /// Factor applied to mu after a successful step (`mu_dec`), in (0, 1). Default 0.1.
    pub mu_dec: f64,
    /// Factor applied to mu after a failed step (`mu_inc`), > 1. Default 10.
    pub mu_inc: f64,
    /// Largest mu (`mu_max`): training stops beyond it. Default 1e10.
    pub mu_max: f64,
    /// Validation failures in a row that stop training (`max_fail`). Default 6.
    pub max_fail: usize,
    /// Rows per parallel chunk. The results depend on it (summation order) but not on the
    /// number of threads. Default 2048.
    pub chunk_rows: usize,
}

impl Default for LmOptions {
    fn default() -> Self {
        Self {
            max_epochs: 1000,
            goal: 0.0,
            min_grad: 1e-7,
            mu: 1e-3,
            mu_dec: 0.1,
            mu_inc: 10.0,
            mu_max: 1e10,
            max_fail: 6,
            chunk_rows: 2048,
        }
    }
}

impl LmOptions {
    /// Checks every option against its allowed range.
    pub fn validate(&self) -> Result<(), LmError> {
        let bad = |name: &'static str, value: f64, allowed: &'static str| {
            Err(LmError::InvalidOption {
                name,
                value,
                allowed,
            })
        };
        if !(self.goal.is_finite() && self.goal >= 0.0) {
            return bad("goal", self.goal, "finite and >= 0");
        }
        if !(self.min_grad.is_finite() && self.min_grad >= 0.0) {
            return bad("min_grad", self.min_grad, "finite and >= 0");
        }
        if !(self.mu.is_finite() && self.mu > 0.0) {
            return bad("mu", self.mu, "finite and > 0");
        }
        if !(self.mu_dec > 0.0 && self.mu_dec < 1.0) {
            return bad("mu_dec", self.mu_dec, "in (0, 1)");
        }
        if !(self.mu_inc.is_finite() && self.mu_inc > 1.0) {
            return bad("mu_inc", self.mu_inc, "finite and > 1");
        }
        if !(self.mu_max.is_finite() && self.mu_max > self.mu) {
            return bad("mu_max", self.mu_max, "finite and > mu");
        }
        if self.max_fail == 0 {
            return bad("max_fail", 0.0, ">= 1");
        }
        if self.chunk_rows == 0 {
            return bad("chunk_rows", 0.0, ">= 1");
        }
        Ok(())
    }
}

/// Errors that keep the trainer from starting.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LmError {
    /// An option outside its range.
    #[error("option {name} = {value} is invalid; allowed: {allowed}")]
    InvalidOption {
        /// Field of [`LmOptions`].
        name: &'static str,
        /// Value given.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
    /// Initial parameters of the wrong length.
    #[error("{found} initial parameters given; the problem has {expected}")]
    ParamCount {
        /// Parameters of the problem.
        expected: usize,
        /// Length of the initial vector.
        found: usize,
    },
    /// Validation problem with another number of parameters.
    #[error("validation problem has {found} parameters; the training problem has {expected}")]
    ValidationParamCount {
        /// Parameters of the training problem.
        expected: usize,
        /// Parameters of the validation problem.
        found: usize,
    },
    /// A problem with no residual.
    #[error("the {which} problem has no residual; at least one is needed")]
    NoResiduals {
        /// "training" or "validation".
        which: &'static str,
    },
    /// The error at the initial parameters is NaN or infinite.
    #[error("{which} error at the initial parameters is {mse}; it must be finite")]
    NonFiniteStart {
        /// "training" or "validation".
        which: &'static str,
        /// The mse found.
        mse: f64,
    },
}

/// Why the trainer stopped (`trainlm`'s `tr.stop`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum StopReason {
    /// Training mse reached [`LmOptions::goal`] ("Performance goal met").
    GoalReached,
    /// [`LmOptions::max_epochs`] epochs done ("Maximum epoch reached").
    MaxEpochs,
    /// Gradient norm at or below [`LmOptions::min_grad`] ("Minimum gradient reached").
    MinGradient,
    /// mu grew to [`LmOptions::mu_max`] without a successful step ("Maximum MU reached").
    MuMax,
    /// [`LmOptions::max_fail`] validation failures in a row ("Validation stop").
    ValidationStop,
    /// Stopped on request (a signal) before any other stop: the parameters so far are kept.
    Interrupted,
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::GoalReached => "performance goal met",
            Self::MaxEpochs => "maximum epoch reached",
            Self::MinGradient => "minimum gradient reached",
            Self::MuMax => "maximum mu reached",
            Self::ValidationStop => "validation stop",
            Self::Interrupted => "interrupted",
        })
    }
}

/// State after one epoch (epoch 0 is the initial state).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpochRecord {
    /// Epoch number (0 = before the first step).
    pub epoch: usize,
    /// mu after this epoch's update.
    pub mu: f64,
    /// Training mse at the current parameters.
    pub train_mse: f64,
    /// Validation mse at the current parameters, if there is a validation problem.
    pub validation_mse: Option<f64>,
    /// Norm of the gradient of the training mse at the current parameters.
    pub gradient_norm: f64,
    /// True if this epoch took a step (false for epoch 0 and when mu ran past mu_max).
    pub accepted: bool,
    /// Validation failures in a row so far.
    pub validation_fails: usize,
}

/// Outcome of [`minimize`].
#[derive(Debug, Clone, PartialEq)]
pub struct LmReport {
    /// Parameters returned: best on validation if there was a validation problem, else last.
    pub params: Vec<f64>,
    /// Why training stopped.
    pub stop: StopReason,
    /// Epochs run.
    pub epochs: usize,
    /// Epoch at which `params` were reached.
    pub best_epoch: usize,
    /// Training mse at `params`.
    pub train_mse: f64,
    /// Validation mse at `params`.
    pub validation_mse: Option<f64>,
    /// One record per epoch, from epoch 0.
    pub history: Vec<EpochRecord>,
}

/// Normal equations accumulated at one parameter vector.
struct Normal {
    jtj: DMatrix<f64>,
    jtr: DVector<f64>,
    sse: f64,
}

fn chunk_ranges(n: usize, chunk: usize) -> Vec<Range<usize>> {
    (0..n.div_ceil(chunk))
        .map(|c| c * chunk..((c + 1) * chunk).min(n))
        .collect()
}

fn accumulate<P: LeastSquares + ?Sized>(problem: &P, params: &[f64], chunk: usize) -> Normal {
    let n = problem.n_params();
    let parts: Vec<Normal> = chunk_ranges(problem.n_residuals(), chunk)
        .into_par_iter()
        .map(|rows| {
            let mut jac = vec![0.0; BLOCK_ROWS.min(rows.len()) * n];
            let mut res = vec![0.0; BLOCK_ROWS.min(rows.len())];
            let mut part = Normal {
                jtj: DMatrix::zeros(n, n),
                jtr: DVector::zeros(n),
                sse: 0.0,
            };
            let mut start = rows.start;
            while start < rows.end {
                let end = (start + BLOCK_ROWS).min(rows.end);
                let m = end - start;
                let (j, r) = (&mut jac[..m * n], &mut res[..m]);
                problem.residuals_and_jacobian(start..end, params, r, j);
                // J_b^T (n x m, column-major view of the row-major block) and J_b (m x n).
                let jt = DMatrixView::from_slice_with_strides(j, n, m, 1, n);
                let jb = DMatrixView::from_slice_with_strides(j, m, n, n, 1);
                part.jtj.gemm(1.0, &jt, &jb, 1.0);
                part.jtr.gemv(1.0, &jt, &DVectorView::from_slice(r, m), 1.0);
                part.sse += r.iter().map(|x| x * x).sum::<f64>();
                start = end;
            }
            part
        })
        .collect();
    let mut it = parts.into_iter();
    let mut total = it.next().unwrap_or_else(|| Normal {
        jtj: DMatrix::zeros(n, n),
        jtr: DVector::zeros(n),
        sse: 0.0,
    });
    for p in it {
        total.jtj += p.jtj;
        total.jtr += p.jtr;
        total.sse += p.sse;
    }
    total
}

fn sum_of_squares<P: LeastSquares + ?Sized>(problem: &P, params: &[f64], chunk: usize) -> f64 {
    let parts: Vec<f64> = chunk_ranges(problem.n_residuals(), chunk)
        .into_par_iter()
        .map(|rows| {
            let mut res = vec![0.0; BLOCK_ROWS.min(rows.len())];
            let mut sse = 0.0;
            let mut start = rows.start;
            while start < rows.end {
                let end = (start + BLOCK_ROWS).min(rows.end);
                let r = &mut res[..end - start];
                problem.residuals(start..end, params, r);
                sse += r.iter().map(|x| x * x).sum::<f64>();
                start = end;
            }
            sse
        })
        .collect();
    parts.iter().sum()
}

/// Mean squared residual of `problem` at `params` (the quantity [`minimize`] lowers), computed
/// with the same chunking as the trainer.
pub fn mse<P: LeastSquares + ?Sized>(problem: &P, params: &[f64], options: &LmOptions) -> f64 {
    sum_of_squares(problem, params, options.chunk_rows.max(1)) / problem.n_residuals().max(1) as f64
}

/// Minimises the training mse of `problem` from `initial` by Levenberg-Marquardt with
/// `trainlm`'s schedule (module doc), stopping early on `validation` if given.
/// `progress` is called after every epoch, epoch 0 included; the library prints nothing.
pub fn minimize<P: LeastSquares + ?Sized>(
    problem: &P,
    validation: Option<&dyn LeastSquares>,
    initial: &[f64],
    options: &LmOptions,
    progress: impl FnMut(&EpochRecord),
) -> Result<LmReport, LmError> {
    minimize_until(
        problem,
        validation,
        initial,
        options,
        &AtomicBool::new(false),
        progress,
    )
}

/// [`minimize`], stopping with [`StopReason::Interrupted`] before the next epoch once `stop`
/// is set.
pub fn minimize_until<P: LeastSquares + ?Sized>(
    problem: &P,
    validation: Option<&dyn LeastSquares>,
    initial: &[f64],
    options: &LmOptions,
    stop: &AtomicBool,
    mut progress: impl FnMut(&EpochRecord),
) -> Result<LmReport, LmError> {
    options.validate()?;
    let n = problem.n_params();
    if initial.len() != n {
        return Err(LmError::ParamCount {
            expected: n,
            found: initial.len(),
        });
    }
    let n_res = problem.n_residuals();
    if n_res == 0 {
        return Err(LmError::NoResiduals { which: "training" });
    }
    if let Some(v) = validation {
        if v.n_params() != n {
            return Err(LmError::ValidationParamCount {
                expected: n,
                found: v.n_params(),
            });
        }
        if v.n_residuals() == 0 {
            return Err(LmError::NoResiduals {
                which: "validation",
            });
        }
    }
    let chunk = options.chunk_rows;
    let val_mse =
        |p: &[f64]| validation.map(|v| sum_of_squares(v, p, chunk) / v.n_residuals() as f64);
    let grad_norm = |normal: &Normal| 2.0 * normal.jtr.norm() / n_res as f64;

    let mut params = initial.to_vec();
    let mut normal = accumulate(problem, &params, chunk);
    let train0 = normal.sse / n_res as f64;
    if !train0.is_finite() {
        return Err(LmError::NonFiniteStart {
            which: "training",
            mse: train0,
        });
    }
    let mut vmse = val_mse(&params);
    if let Some(v) = vmse.filter(|v| !v.is_finite()) {
        return Err(LmError::NonFiniteStart {
            which: "validation",
            mse: v,
        });
    }
    let mut mu = options.mu;
    let mut gradient = grad_norm(&normal);
    let mut val_fails = 0;
    // Best on validation: parameters, epoch, training and validation mse.
    let mut best = (params.clone(), 0usize, train0, vmse);
    let first = EpochRecord {
        epoch: 0,
        mu,
        train_mse: train0,
        validation_mse: vmse,
        gradient_norm: gradient,
        accepted: false,
        validation_fails: 0,
    };
    progress(&first);
    let mut history = vec![first];
    let mut epoch = 0;
    let mut trial = vec![0.0; n];
    // bound: at most max_epochs epochs; within one, mu grows by mu_inc > 1 from at least
    // 1e-20 up to mu_max, so the inner loop ends too
    let stop = loop {
        let train = normal.sse / n_res as f64;
        if stop.load(Ordering::Relaxed) {
            break StopReason::Interrupted;
        } else if train <= options.goal {
            break StopReason::GoalReached;
        } else if epoch >= options.max_epochs {
            break StopReason::MaxEpochs;
        } else if gradient <= options.min_grad {
            break StopReason::MinGradient;
        } else if mu >= options.mu_max {
            break StopReason::MuMax;
        } else if validation.is_some() && val_fails >= options.max_fail {
            break StopReason::ValidationStop;
        }
        let minus_jtr = -&normal.jtr;
        let mut accepted = false;
        while mu <= options.mu_max {
            let mut a = normal.jtj.clone();
            for i in 0..n {
                a[(i, i)] += mu;
            }
            if let Some(chol) = a.cholesky() {
                let dp = chol.solve(&minus_jtr);
                for ((t, p), d) in trial.iter_mut().zip(&params).zip(dp.iter()) {
                    *t = p + d;
                }
                let sse = sum_of_squares(problem, &trial, chunk);
                if sse.is_finite() && sse < normal.sse {
                    accepted = true;
                    mu = (mu * options.mu_dec).max(1e-20);
                    break;
                }
            }
            mu *= options.mu_inc;
        }
        epoch += 1;
        if accepted {
            std::mem::swap(&mut params, &mut trial);
            normal = accumulate(problem, &params, chunk);
            gradient = grad_norm(&normal);
            vmse = val_mse(&params);
        }
        let train = normal.sse / n_res as f64;
        match (vmse, best.3) {
            (Some(v), Some(b)) if v < b => {
                best = (params.clone(), epoch, train, vmse);
                val_fails = 0;
            }
            (Some(v), Some(b)) if v > b || v.is_nan() => val_fails += 1,
            (Some(_), _) => {}
            // No validation: the last parameters are the best (training error never rises).
            (None, _) => {
                best.1 = epoch;
                best.2 = train;
            }
        }
        let record = EpochRecord {
            epoch,
            mu,
            train_mse: train,
            validation_mse: vmse,
            gradient_norm: gradient,
            accepted,
            validation_fails: val_fails,
        };
        progress(&record);
        history.push(record);
    };
    let (best_params, best_epoch, train_mse, validation_mse) = best;
    Ok(LmReport {
        params: if validation.is_some() {
            best_params
        } else {
            params
        },
        stop,
        epochs: epoch,
        best_epoch,
        train_mse,
        validation_mse,
        history,
    })
}
