//! Passivity indices from recorded data (paper eq. 10, discrete-time passivity with storage).
//!
//! Given records `u_k` (input) and `y_k` (output) with step `dt`, eq. 10 asks for a storage
//! `W >= 0` with
//!
//! ```text
//! W(k + 1) <= W(0) + sum_{j=s..=k} (y_j u_j - rho y_j^2 - phi u_j^2) dt,  every k in the window
//! ```
//!
//! (the sum is the supply of samples `s..=k`; `W(k + 1)` is the storage after sample `k`).
//!
//! # What "with a non-negative storage" means here
//!
//! Along one record the only thing the data can decide is whether *some* non-negative storage
//! exists. The smallest one consistent with eq. 10 is `W(k + 1) = W(0) + S_k` (equality), so a
//! non-negative storage exists iff the running supply
//! `S_k = sum_{j=s..=k} (y_j u_j - rho y_j^2 - phi u_j^2) dt` never drops below `-W(0)`.
//! `W(0)` is bounded by [`DataIndexOptions::initial_storage_bound_j`]:
//!
//! * default `0`: the block starts at rest (true when the window starts at the beginning of a
//!   record that starts at rest), so the cumulative supply must stay `>= 0` at every sample;
//! * a finite bound `W0 > 0` \[J\]: for a window that starts mid-record, when the energy stored
//!   at its start is known not to exceed `W0`.
//!
//! With `A_k = sum y u dt` and `B_k = sum y^2 dt` (OSP) or `sum u^2 dt` (ISP) the condition
//! `A_k - rho B_k >= -W0` for all `k` gives the largest index in closed form,
//! `min_{k : B_k > 0} (A_k + W0) / B_k`, attained at the reported critical sample. No bisection
//! is needed. A record can only show a lack of passivity, never prove passivity for all
//! inputs: the data index is an upper bound of the true index of the block, tight when the
//! record excites the worst case (rich inputs, many returns to rest).
//!
//! The rectangle rule `y_k u_k dt` is exact energy when `u` is held over each sample and `y_k` is
//! the mean of the output over that sample.

use std::ops::Range;

use serde::Serialize;

use super::error::{PassivityError, Result, check_equal_len, check_series, check_step};

/// Options of the data indices.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DataIndexOptions {
    /// Upper bound `W0` of the storage at the start of the window \[J\] (units of `u y dt`).
    /// Default: 0 (start at rest).
    pub initial_storage_bound_j: f64,
    /// Samples to evaluate, `start..end` (end exclusive). Default: `None`, the whole record.
    pub window: Option<Range<usize>>,
}

impl Default for DataIndexOptions {
    fn default() -> Self {
        Self {
            initial_storage_bound_j: 0.0,
            window: None,
        }
    }
}

/// A passivity index found from data.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DataIndex {
    /// The largest index (`rho` for OSP, `phi` for ISP) for which a non-negative storage
    /// exists along the record; negative means a lack of passivity of that size. Units:
    /// input/output (OSP) or output/input (ISP).
    pub value: f64,
    /// Sample `k` where the running supply with this index touches `-W0` (the critical sample).
    pub critical_sample: usize,
    /// Samples over which the condition was evaluated, `start..end`.
    pub window: Range<usize>,
    /// The storage bound `W0` used \[J\].
    pub initial_storage_bound_j: f64,
}

/// Largest OSP index `rho` (with `phi = 0`) for which eq. 10 holds along the record.
///
/// `u`, `y`: input and output samples (`u y` a power, e.g. N and m/s), `dt` \[s\].
///
/// # Errors
/// [`PassivityError::MissingData`], [`PassivityError::TooFewSamples`],
/// [`PassivityError::LengthMismatch`], [`PassivityError::NonFinite`],
/// [`PassivityError::NonPositiveStep`], [`PassivityError::BadWindow`],
/// [`PassivityError::InvalidParameter`] (negative `W0`), [`PassivityError::ZeroSignal`] when
/// `y` is zero over the whole window.
pub fn osp_index_from_data(
    u: &[f64],
    y: &[f64],
    dt: f64,
    opts: &DataIndexOptions,
) -> Result<DataIndex> {
    index_from_data(u, y, dt, opts, Weight::Output)
}

/// Largest ISP index `phi` (with `rho = 0`) for which eq. 10 holds along the record.
///
/// # Errors
/// As [`osp_index_from_data`]; [`PassivityError::ZeroSignal`] when `u` is zero over the window.
pub fn isp_index_from_data(
    u: &[f64],
    y: &[f64],
    dt: f64,
    opts: &DataIndexOptions,
) -> Result<DataIndex> {
    index_from_data(u, y, dt, opts, Weight::Input)
}

#[derive(Clone, Copy)]
enum Weight {
    Output,
    Input,
}

fn index_from_data(
    u: &[f64],
    y: &[f64],
    dt: f64,
    opts: &DataIndexOptions,
    weight: Weight,
) -> Result<DataIndex> {
    check_series("u", u)?;
    check_series("y", y)?;
    check_equal_len("u", u, "y", y)?;
    if u.len() < 2 {
        return Err(PassivityError::TooFewSamples { len: u.len() });
    }
    check_step("dt", dt)?;
    let w0 = opts.initial_storage_bound_j;
    if !(w0.is_finite() && w0 >= 0.0) {
        return Err(PassivityError::InvalidParameter {
            name: "initial_storage_bound_j",
            value: w0,
            allowed: "finite and >= 0 J",
        });
    }
    let window = opts.window.clone().unwrap_or(0..u.len());
    if window.start >= window.end || window.end > u.len() || window.end - window.start < 2 {
        return Err(PassivityError::BadWindow {
            start: window.start,
            end: window.end,
            len: u.len(),
        });
    }
    let mut supply = 0.0;
    let mut weighted = 0.0;
    let mut best: Option<(f64, usize)> = None;
    for k in window.clone() {
        supply += y[k] * u[k] * dt;
        let w = match weight {
            Weight::Output => y[k],
            Weight::Input => u[k],
        };
        weighted += w * w * dt;
        if weighted > 0.0 {
            let bound = (supply + w0) / weighted;
            if !bound.is_finite() {
                // a NaN would never compare below the best so far: refuse rather than skip
                return Err(PassivityError::NonFiniteIndex {
                    sample: k,
                    value: bound,
                    supply,
                    initial_storage: w0,
                    weighted,
                });
            }
            if best.is_none_or(|(b, _)| bound < b) {
                best = Some((bound, k));
            }
        }
    }
    match best {
        Some((value, critical_sample)) => Ok(DataIndex {
            value,
            critical_sample,
            window,
            initial_storage_bound_j: w0,
        }),
        None => Err(PassivityError::ZeroSignal {
            series: match weight {
                Weight::Output => "y",
                Weight::Input => "u",
            },
        }),
    }
}
