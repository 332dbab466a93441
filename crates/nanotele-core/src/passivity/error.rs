//! Errors of the passivity toolkit (sections 3 and 4 of the paper, appendices I and II).
//!
//! One enum for the whole toolkit: every function of [`crate::passivity`] that can be given bad
//! input returns [`PassivityError`] instead of panicking. Each variant is one problem and its
//! message is one line naming it.

use thiserror::Error;

/// What went wrong in a passivity computation.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PassivityError {
    /// A series that must hold data is empty.
    #[error("no data: series `{series}` is empty")]
    MissingData {
        /// Name of the empty series.
        series: &'static str,
    },
    /// A data index needs at least two samples.
    #[error("too few samples: {len} given, at least 2 needed")]
    TooFewSamples {
        /// Number of samples given.
        len: usize,
    },
    /// Two series that go together have different lengths.
    #[error("unequal lengths: `{a}` has {a_len} samples, `{b}` has {b_len} (expected {expected})")]
    LengthMismatch {
        /// Name of the first series.
        a: &'static str,
        /// Its length.
        a_len: usize,
        /// Name of the second series.
        b: &'static str,
        /// Its length.
        b_len: usize,
        /// The relation that was expected, e.g. "equal" or "b = a + 1".
        expected: &'static str,
    },
    /// A value is NaN or infinite.
    #[error("non-finite value {value} in `{what}` at index {index}")]
    NonFinite {
        /// Which input (series name, coefficient list or parameter).
        what: &'static str,
        /// Index of the offending value (0 for a scalar).
        index: usize,
        /// The value itself.
        value: f64,
    },
    /// A parameter is outside its allowed range.
    #[error("invalid parameter `{name}` = {value}: must be {allowed}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// The value given.
        value: f64,
        /// The allowed range, in words.
        allowed: &'static str,
    },
    /// A sample step or sample time is zero, negative or non-finite.
    #[error("non-positive time step `{name}` = {value} s")]
    NonPositiveStep {
        /// Name of the step (dt, T).
        name: &'static str,
        /// The value given \[s\].
        value: f64,
    },
    /// A polynomial was given with no coefficients at all.
    #[error("empty coefficient list for the {which}")]
    EmptyPolynomial {
        /// "numerator" or "denominator".
        which: &'static str,
    },
    /// The denominator of a transfer function is identically zero.
    #[error("zero denominator: every denominator coefficient is 0")]
    ZeroDenominator,
    /// Two transfer functions of different domains (s vs z, or different T) were combined.
    #[error("domain mismatch: cannot combine {left} with {right}")]
    DomainMismatch {
        /// Domain of the left operand, in words.
        left: String,
        /// Domain of the right operand, in words.
        right: String,
    },
    /// The operation needs a proper transfer function (numerator degree <= denominator degree).
    #[error(
        "improper transfer function: numerator degree {num_degree} > denominator degree {den_degree}"
    )]
    Improper {
        /// Numerator degree.
        num_degree: usize,
        /// Denominator degree.
        den_degree: usize,
    },
    /// A pole lies outside the stability region and the test needs a stable block.
    #[error("unstable pole at {re} + {im}i: the passivity test needs a stable block")]
    UnstablePole {
        /// Real part of the pole.
        re: f64,
        /// Imaginary part of the pole.
        im: f64,
    },
    /// The eigenvalue iteration on the companion matrix did not converge.
    #[error("root finding did not converge for a polynomial of degree {degree}")]
    RootsDidNotConverge {
        /// Degree of the polynomial.
        degree: usize,
    },
    /// An interconnection lemma is used outside its precondition.
    #[error("lemma not applicable: delta1 + delta2 = {sum} must be > 0")]
    LemmaPrecondition {
        /// delta1 + delta2.
        sum: f64,
    },
    /// The signal that weights the index is zero on every sample, so the index is unbounded.
    #[error("series `{series}` is zero on every sample of the window: the index is unbounded")]
    ZeroSignal {
        /// Name of the all-zero series.
        series: &'static str,
    },
    /// The bound `(A_k + W0) / B_k` of the index is not a finite number at some sample (a
    /// huge `W0` against a small weighted energy, or sums of huge data that overflow).
    #[error(
        "the index bound (A + W0) / B at sample {sample} leaves the floating-point range (A = {supply:e} J, W0 = {initial_storage:e} J, B = {weighted:e}); no finite index"
    )]
    NonFiniteIndex {
        /// Sample where the bound left the floating-point range.
        sample: usize,
        /// The bound found there.
        value: f64,
        /// Running supply `A_k`.
        supply: f64,
        /// The initial storage bound `W0`.
        initial_storage: f64,
        /// Running weighted energy `B_k`.
        weighted: f64,
    },
    /// A window of samples does not fit the data.
    #[error(
        "window {start}..{end} does not fit {len} samples (need start < end <= len, end - start >= 2)"
    )]
    BadWindow {
        /// Window start (inclusive).
        start: usize,
        /// Window end (exclusive).
        end: usize,
        /// Number of samples available.
        len: usize,
    },
    /// An environment closure returned a non-finite force.
    #[error("environment force is non-finite ({value}) at x = {x} m, v = {v} m/s, a = {a} m/s^2")]
    NonFiniteForce {
        /// The force returned \[N\].
        value: f64,
        /// Position where it was evaluated \[m\].
        x: f64,
        /// Velocity where it was evaluated [m/s].
        v: f64,
        /// Acceleration where it was evaluated [m/s^2].
        a: f64,
    },
}

/// Result alias of the passivity toolkit.
pub type Result<T> = std::result::Result<T, PassivityError>;

/// Check that every value of a series is finite.
pub(crate) fn check_finite(what: &'static str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(PassivityError::NonFinite {
            what,
            index,
            value: values[index],
        }),
        None => Ok(()),
    }
}

/// Check that a scalar is finite.
pub(crate) fn check_scalar(what: &'static str, value: f64) -> Result<()> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(PassivityError::NonFinite {
            what,
            index: 0,
            value,
        })
    }
}

/// Check that a time step is finite and > 0.
pub(crate) fn check_step(name: &'static str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(PassivityError::NonPositiveStep { name, value })
    }
}

/// Check that a series is non-empty and finite.
pub(crate) fn check_series(series: &'static str, values: &[f64]) -> Result<()> {
    if values.is_empty() {
        return Err(PassivityError::MissingData { series });
    }
    check_finite(series, values)
}

/// Check that two series have equal length.
pub(crate) fn check_equal_len(
    a: &'static str,
    av: &[f64],
    b: &'static str,
    bv: &[f64],
) -> Result<()> {
    if av.len() == bv.len() {
        Ok(())
    } else {
        Err(PassivityError::LengthMismatch {
            a,
            a_len: av.len(),
            b,
            b_len: bv.len(),
            expected: "equal",
        })
    }
}
