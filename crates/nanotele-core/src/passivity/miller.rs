//! Miller's lack of passivity `alpha` of a sampled environment (paper eq. 12, 14, 15 and the
//! notes on them) and the injected damping `b*` of the local controller (section 4.2.3).
//!
//! # Convention (notes, eq. 12)
//!
//! The environment closure returns `F(x, v)` \[N\], the force it puts on the device along `+x`
//! at device position `x` \[m\] and velocity `v` [m/s]. The force with which it resists motion
//! is `psi = -F`. Then, around the current state,
//!
//! * `sigma = d psi / dx` [N/m], the local stiffness (positive for a wall; negative in the van
//!   der Waals pull near the surface, the physical snap-in instability);
//! * `beta = -d psi / dv` [N s/m], the negative damping (positive when the environment
//!   produces energy);
//! * optionally `phi = d psi / da` \[kg\], the inertia, for a closure `F(x, v, a)`: positive for
//!   a rendered positive mass, whose sampled rendering needs dissipation (eq. 12's `2 phi / T`);
//! * `alpha = sigma T / 2 + beta (+ 2 phi / T)` [N s/m] (eq. 12 and 15).
//!
//! For the sampled linear wall `F = -K (x - x_w) - B v` (inside the wall) this gives
//! `alpha = K T / 2 - B`.
//!
//! # Finite-difference spacing
//!
//! Central differences `(psi(x + h) - psi(x - h)) / (2 h)`, with the step
//! `h = max(abs, rel |x|)` and the denominator taken as the representable difference
//! `(x + h) - (x - h)`. Defaults ([`FiniteDifference::default`]):
//!
//! * `dx_abs_m = 1e-6` m: the features of the environment seen at the master (position scaling
//!   `alpha_p = 0.6e-6`) have a length of about 0.1 mm (0.1 nm at the tip / `alpha_p`), so a
//!   1 um step is 1 % of it: truncation error `~ (h / L)^2 ~ 1e-4` relative, while the rounding
//!   error `~ eps |F| / h` is negligible, even for a network evaluated in `f32` (`1e-7 |F| / h`
//!   is about 0.1 N/m against a rendered stiffness of order 100 N/m).
//! * `dv_abs_m_per_s = 1e-4` m/s: well below operator speeds (1e-3 to 1e-1 m/s) so that
//!   `beta` is local, large enough for rounding to stay negligible. Near `v = 0` the step spans
//!   approach and retraction: a network whose output jumps with the sign of `v` (adhesion
//!   hysteresis) gives a large `beta` there, which is the conservative answer.
//! * `da_abs_m_per_s2 = 1e-2` m/s^2, for the inertia term.
//! * `rel = 6e-6 ~ eps^(1/3)`: the scale-free optimum of a central difference, used when
//!   `|x|` is large enough that the absolute step would be lost in rounding.
//!
//! The difference spans `[x - h, x + h]`: across a kink (the contact edge) it returns the mean
//! slope, across a jump a large value (jump / 2h), both on the safe side.

use serde::Serialize;

use super::error::{PassivityError, Result, check_scalar, check_step};

/// Finite-difference spacing of [`alpha`] and [`alpha_with_inertia`]: `h = max(abs, rel |.|)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FiniteDifference {
    /// Absolute position step \[m\]. Default: 1e-6 (1 % of the 0.1 mm feature length at the
    /// master).
    pub dx_abs_m: f64,
    /// Absolute velocity step [m/s]. Default: 1e-4 (below operator speeds).
    pub dv_abs_m_per_s: f64,
    /// Absolute acceleration step [m/s^2]. Default: 1e-2.
    pub da_abs_m_per_s2: f64,
    /// Relative step [-]. Default: 6e-6 (about eps^(1/3), optimal for central differences).
    pub rel: f64,
}

impl Default for FiniteDifference {
    fn default() -> Self {
        Self {
            dx_abs_m: 1e-6,
            dv_abs_m_per_s: 1e-4,
            da_abs_m_per_s2: 1e-2,
            rel: 6e-6,
        }
    }
}

impl FiniteDifference {
    fn validate(&self) -> Result<()> {
        for (name, value) in [
            ("dx_abs_m", self.dx_abs_m),
            ("dv_abs_m_per_s", self.dv_abs_m_per_s),
            ("da_abs_m_per_s2", self.da_abs_m_per_s2),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(PassivityError::InvalidParameter {
                    name,
                    value,
                    allowed: "finite and > 0",
                });
            }
        }
        if !(self.rel.is_finite() && self.rel >= 0.0) {
            return Err(PassivityError::InvalidParameter {
                name: "rel",
                value: self.rel,
                allowed: "finite and >= 0",
            });
        }
        Ok(())
    }
}

/// Miller's lack of passivity at one state, with its parts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MillerAlpha {
    /// Local stiffness `sigma = d psi / dx` [N/m].
    pub sigma_n_per_m: f64,
    /// Negative damping `beta = -d psi / dv` [N s/m].
    pub beta_n_s_per_m: f64,
    /// Inertia `phi = d psi / da` \[kg\]; 0 when not evaluated.
    pub phi_kg: f64,
    /// `alpha = sigma T / 2 + beta + 2 phi / T` [N s/m].
    pub alpha_n_s_per_m: f64,
    /// Half-width of the position difference actually used \[m\].
    pub dx_m: f64,
    /// Half-width of the velocity difference actually used [m/s].
    pub dv_m_per_s: f64,
}

/// Central difference of `g` around `c` with step `max(abs, rel |c|)`; returns (slope, half width).
fn central(g: impl Fn(f64) -> Result<f64>, c: f64, abs: f64, rel: f64) -> Result<(f64, f64)> {
    let h = abs.max(rel * c.abs());
    let (hi, lo) = (c + h, c - h);
    let width = hi - lo;
    Ok(((g(hi)? - g(lo)?) / width, width / 2.0))
}

fn checked(value: f64, x: f64, v: f64, a: f64) -> Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(PassivityError::NonFiniteForce { value, x, v, a })
    }
}

/// Miller's `alpha = sigma T / 2 + beta` [N s/m] (eq. 15) for the environment `force(x, v)`
/// (force on the device along `+x` \[N\]) around the state `(x, v)` (\[m\], [m/s]) with sample
/// time `dt` \[s\].
///
/// # Errors
/// [`PassivityError::NonFinite`] for a non-finite state, [`PassivityError::NonPositiveStep`],
/// [`PassivityError::InvalidParameter`] for a bad spacing, [`PassivityError::NonFiniteForce`]
/// when the closure returns NaN or an infinity.
pub fn alpha(
    force: impl Fn(f64, f64) -> f64,
    x: f64,
    v: f64,
    dt: f64,
    fd: &FiniteDifference,
) -> Result<MillerAlpha> {
    core(|x, v, _| force(x, v), x, v, 0.0, dt, fd, false)
}

/// Miller's `alpha = sigma T / 2 + beta + 2 phi / T` [N s/m] (eq. 12) for an environment
/// `force(x, v, a)` \[N\] that also depends on the acceleration `a` [m/s^2].
///
/// # Errors
/// As [`alpha`].
pub fn alpha_with_inertia(
    force: impl Fn(f64, f64, f64) -> f64,
    x: f64,
    v: f64,
    a: f64,
    dt: f64,
    fd: &FiniteDifference,
) -> Result<MillerAlpha> {
    core(force, x, v, a, dt, fd, true)
}

/// Shared body of [`alpha`] and [`alpha_with_inertia`]; the acceleration difference only when
/// `inertia` (saves two closure calls per sample otherwise).
#[allow(clippy::too_many_arguments)]
fn core(
    force: impl Fn(f64, f64, f64) -> f64,
    x: f64,
    v: f64,
    a: f64,
    dt: f64,
    fd: &FiniteDifference,
    inertia: bool,
) -> Result<MillerAlpha> {
    check_scalar("x", x)?;
    check_scalar("v", v)?;
    check_scalar("a", a)?;
    check_step("dt", dt)?;
    fd.validate()?;
    let psi = |x: f64, v: f64, a: f64| checked(force(x, v, a), x, v, a).map(|f| -f);
    let (sigma, dx) = central(|xx| psi(xx, v, a), x, fd.dx_abs_m, fd.rel)?;
    let (dpsi_dv, dv) = central(|vv| psi(x, vv, a), v, fd.dv_abs_m_per_s, fd.rel)?;
    let phi = if inertia {
        central(|aa| psi(x, v, aa), a, fd.da_abs_m_per_s2, fd.rel)?.0
    } else {
        0.0
    };
    let beta = -dpsi_dv;
    Ok(MillerAlpha {
        sigma_n_per_m: sigma,
        beta_n_s_per_m: beta,
        phi_kg: phi,
        alpha_n_s_per_m: sigma * dt / 2.0 + beta + 2.0 * phi / dt,
        dx_m: dx,
        dv_m_per_s: dv,
    })
}

/// Injected damping of the local controller [N s/m] (notes, eq. 15):
/// `b* = clamp(alpha - delta_available + margin, 0, cap)` when the deficit
/// `alpha - delta_available` is positive, and `0` otherwise.
///
/// The margin [N s/m] is added only when there is a deficit, so that `b* = 0` wherever the
/// system's own dissipation suffices (the paper's adaptive damping is zero there); the price is
/// a step of size `margin` when the deficit crosses zero. `cap` [N s/m] is the largest damping
/// the controller may inject (a device limit): when it binds, `b* < alpha - delta_available`
/// and the passivity argument no longer covers that sample.
///
/// # Errors
/// [`PassivityError::NonFinite`] for a non-finite `alpha` or `delta_available`;
/// [`PassivityError::InvalidParameter`] for a negative or non-finite `margin` or `cap`.
pub fn injected_damping(alpha: f64, delta_available: f64, margin: f64, cap: f64) -> Result<f64> {
    check_scalar("alpha", alpha)?;
    check_scalar("delta_available", delta_available)?;
    for (name, value) in [("margin", margin), ("cap", cap)] {
        if !(value.is_finite() && value >= 0.0) {
            return Err(PassivityError::InvalidParameter {
                name,
                value,
                allowed: "finite and >= 0 N s/m",
            });
        }
    }
    let deficit = alpha - delta_available;
    Ok(if deficit > 0.0 {
        (deficit + margin).min(cap)
    } else {
        0.0
    })
}
