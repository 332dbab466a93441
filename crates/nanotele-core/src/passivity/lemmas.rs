//! Interconnection lemmas of appendix II (lemma 5: parallel, lemma 6: feedback) and the
//! dissipation of the operator/haptic-device pair (section 3.6, second rule; appendix I).
//!
//! A block is `delta`-dissipative here when `u y >= delta w^2` in the sense of eq. 9, with `w`
//! the signal the lemma names below; `delta < 0` is a lack of passivity.
//!
//! * [`parallel_index`] (lemma 5): two OSP blocks with the same input and their outputs added,
//!   `y = y1 + y2`, `u y1 >= d1 y1^2`, `u y2 >= d2 y2^2`. Then
//!   `u y >= min_{y1 + y2 = y} (d1 y1^2 + d2 y2^2) = d1 d2 / (d1 + d2) y^2`, a bound that holds
//!   iff `d1 + d2 > 0` (the quadratic in `y1` is then convex; one of the two may be negative).
//!   This is the "resistors in parallel" rule of appendix I (device D and virtual coupling).
//! * [`feedback_index`] (lemma 6): forward block `G1` (OSP `d1`, output `y`), feedback block
//!   `G2` driven by `y` (ISP `d2`, output `z`), `e = u - z`. Then
//!   `u y = e y + z y >= (d1 + d2) y^2`: the loop is `(d1 + d2)`-OSP, exactly as printed.
//!   If instead `d2` is the OSP index of `G2`, `d1 + d2` is only an upper bound on what the
//!   loop can be credited with (the paper's `delta <= delta1 + delta2`); the frequency-domain
//!   index of the loop can be as low as `d1` (see the tests).

use serde::Serialize;

use super::error::{PassivityError, Result, check_scalar};
use super::tf::{FrequencyIndex, Tf};

/// Lemma 5: index of the parallel connection of a `delta1`- and a `delta2`-dissipative block,
/// `delta1 delta2 / (delta1 + delta2)` (units of the indices, e.g. N s/m).
///
/// # Errors
/// [`PassivityError::LemmaPrecondition`] unless `delta1 + delta2 > 0`;
/// [`PassivityError::NonFinite`].
pub fn parallel_index(delta1: f64, delta2: f64) -> Result<f64> {
    check_scalar("delta1", delta1)?;
    check_scalar("delta2", delta2)?;
    let sum = delta1 + delta2;
    if sum <= 0.0 {
        return Err(PassivityError::LemmaPrecondition { sum });
    }
    Ok(delta1 * delta2 / sum)
}

/// Lemma 6: index of the feedback connection, `delta1 + delta2`. Exact when `delta1` is the
/// OSP index of the forward block and `delta2` the ISP index of the feedback block; an upper
/// bound (as the paper states it) when both are OSP indices.
///
/// # Errors
/// [`PassivityError::LemmaPrecondition`] unless `delta1 + delta2 > 0` (the paper's
/// precondition); [`PassivityError::NonFinite`].
pub fn feedback_index(delta1: f64, delta2: f64) -> Result<f64> {
    check_scalar("delta1", delta1)?;
    check_scalar("delta2", delta2)?;
    let sum = delta1 + delta2;
    if sum <= 0.0 {
        return Err(PassivityError::LemmaPrecondition { sum });
    }
    Ok(sum)
}

/// Dissipation of the operator holding the haptic device, computed from their transfer
/// functions (not typed in).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct OperatorDeviceDissipation {
    /// OSP index `delta` of the coupled admittance (force on the handle -> velocity) [N s/m],
    /// from the Nyquist test of the combined transfer function.
    pub delta: f64,
    /// Frequency where the OSP bound of the coupled admittance is tight [rad/s].
    pub omega_rad_per_s: f64,
    /// Lemma 6 value for comparison: OSP index of the device plus ISP index of the operator
    /// [N s/m].
    pub lemma_value: f64,
}

/// The coupled admittance of the device held by the operator: the device admittance
/// `Y_d` (force -> velocity, e.g. [`Tf::mass_damper`]) in negative feedback with the operator's
/// arm impedance `Z_h` (velocity -> resisting force, e.g.
/// [`Tf::mass_spring_damper_impedance`]): `Y = Y_d / (1 + Y_d Z_h)`. The hand and the handle
/// move together, so their impedances add: `Y = 1 / (Z_d + Z_h)`.
///
/// # Errors
/// [`PassivityError::DomainMismatch`], [`PassivityError::ZeroDenominator`].
pub fn coupled_admittance(device_admittance: &Tf, operator_impedance: &Tf) -> Result<Tf> {
    device_admittance.feedback(operator_impedance)
}

/// Operator-plus-device dissipation `delta` (section 3.6): the OSP index of
/// [`coupled_admittance`], found by the frequency-domain test, with the lemma 6 value
/// (OSP of the device + ISP of the operator) beside it. For a device `1 / (m s + b)` and an arm
/// `(m_h s^2 + b_h s + k_h) / s` both equal `b + b_h`.
///
/// # Errors
/// [`PassivityError::UnstablePole`] if the device or the coupled admittance is unstable (the
/// operator impedance may have boundary poles); errors of [`Tf::osp_index`].
pub fn operator_device_dissipation(
    device_admittance: &Tf,
    operator_impedance: &Tf,
) -> Result<OperatorDeviceDissipation> {
    let coupled = coupled_admittance(device_admittance, operator_impedance)?;
    let ix: FrequencyIndex = coupled.osp_index()?;
    let lemma_value = device_admittance.osp_index()?.value + operator_impedance.isp_index()?.value;
    Ok(OperatorDeviceDissipation {
        delta: ix.value,
        omega_rad_per_s: ix.omega_rad_per_s,
        lemma_value,
    })
}
