//! Passivity observer for one port (Hannaford and Ryu 2002) and the environment energy plot
//! (paper section 3.6, "plotting the environment's energy (input output product)").
//!
//! # Sign convention
//!
//! A port is described by the force `f` \[N\] that the outside applies **to** the port and the
//! velocity `v` [m/s] of the port along the same axis. The power `f v` \[W\] flowing **into** the
//! port is positive; the observed energy `E_k` \[J\] is positive when the port has absorbed energy
//! and negative when it has put energy out. A passive port started at rest has `E_k >= 0` for
//! every `k` (discrete form of eq. 9 and 10 with `rho = phi = 0` and `W(0) = 0`).
//!
//! For the environment seen from the haptic device (notes, "Units and signs"): the environment
//! puts a force `F` on the device along `+x`, so the device pushes on the environment with
//! `psi = -F`. Observe the environment with `f = psi = -F` and `v` the device velocity.
//!
//! Two estimates of the energy are offered:
//!
//! * [`cumulative_energy`]: `E_k = T sum_{j=0..=k} f_j v_j`, the observer of Hannaford and Ryu
//!   (rectangle rule on sampled force and velocity);
//! * [`cumulative_energy_held`]: `E_k = sum_{j=0..=k} f_j (x_{j+1} - x_j)`, exact when the force
//!   `f_j` is held constant (zero-order hold) over sample `j` and `x` is the true position at
//!   the sample instants, which is the case for a force computed at 1 kHz and rendered with a
//!   ZOH.

use serde::Serialize;

use super::error::{
    PassivityError, Result, check_equal_len, check_scalar, check_series, check_step,
};

/// Cumulative energy into the port, `E_k = T sum_{j=0..=k} f_j v_j` \[J\].
///
/// `force` \[N\] is the force applied to the port, `velocity` [m/s] its velocity (same axis),
/// `dt` \[s\] the sample time `T`. The result has one value per sample; `E_k` includes sample `k`.
///
/// # Errors
/// [`PassivityError::MissingData`] for empty series, [`PassivityError::LengthMismatch`],
/// [`PassivityError::NonFinite`], [`PassivityError::NonPositiveStep`].
pub fn cumulative_energy(force: &[f64], velocity: &[f64], dt: f64) -> Result<Vec<f64>> {
    check_series("force", force)?;
    check_series("velocity", velocity)?;
    check_equal_len("force", force, "velocity", velocity)?;
    check_step("dt", dt)?;
    let mut e = 0.0;
    Ok(force
        .iter()
        .zip(velocity)
        .map(|(f, v)| {
            e += f * v * dt;
            e
        })
        .collect())
}

/// Cumulative energy into the port with the force held over each sample:
/// `E_k = sum_{j=0..=k} f_j (x_{j+1} - x_j)` \[J\].
///
/// `force` \[N\] has `N` samples, `position` \[m\] has `N + 1`: `position[j]` is the port
/// position at the start of sample `j` and `position[j + 1]` at its end. Exact work of a
/// zero-order-held force, whatever happens between the sample instants.
///
/// # Errors
/// [`PassivityError::MissingData`], [`PassivityError::NonFinite`], and
/// [`PassivityError::LengthMismatch`] unless `position.len() == force.len() + 1`.
pub fn cumulative_energy_held(force: &[f64], position: &[f64]) -> Result<Vec<f64>> {
    check_series("force", force)?;
    check_series("position", position)?;
    if position.len() != force.len() + 1 {
        return Err(PassivityError::LengthMismatch {
            a: "force",
            a_len: force.len(),
            b: "position",
            b_len: position.len(),
            expected: "position = force + 1",
        });
    }
    let mut e = 0.0;
    Ok(force
        .iter()
        .zip(position.windows(2))
        .map(|(f, w)| {
            e += f * (w[1] - w[0]);
            e
        })
        .collect())
}

/// Input-output product `p_k = u_k y_k` per sample (paper section 3.6, the "environment energy
/// plot"). With `u` a velocity [m/s] and `y` a force \[N\] it is a power \[W\]; in general it has
/// the units of the supply rate of eq. 9.
///
/// # Errors
/// [`PassivityError::MissingData`], [`PassivityError::LengthMismatch`],
/// [`PassivityError::NonFinite`].
pub fn input_output_product(u: &[f64], y: &[f64]) -> Result<Vec<f64>> {
    check_series("u", u)?;
    check_series("y", y)?;
    check_equal_len("u", u, "y", y)?;
    Ok(u.iter().zip(y).map(|(a, b)| a * b).collect())
}

/// The largest net energy \[J\] the port has put out at any time: `max(0, max_k (-E_k))`.
///
/// `energy` is a cumulative energy series from [`cumulative_energy`] or
/// [`cumulative_energy_held`] (energy into the port positive). Zero for a port that never gave
/// out more than it received.
///
/// # Errors
/// [`PassivityError::MissingData`] for an empty series, [`PassivityError::NonFinite`].
pub fn energy_generated(energy: &[f64]) -> Result<f64> {
    check_series("energy", energy)?;
    Ok(energy.iter().fold(0.0_f64, |m, e| m.max(-e)))
}

/// Streaming passivity observer for use inside a sampled loop (Hannaford and Ryu 2002).
///
/// Same convention as [`cumulative_energy`]: `update(f, v)` adds `T f v`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PassivityObserver {
    /// Sample time `T` \[s\].
    dt: f64,
    /// Energy into the port so far \[J\].
    energy: f64,
    /// Largest net energy put out so far \[J\], >= 0.
    generated: f64,
    /// Number of samples seen.
    samples: usize,
}

impl PassivityObserver {
    /// A new observer at zero energy with sample time `dt` \[s\].
    ///
    /// # Errors
    /// [`PassivityError::NonPositiveStep`] when `dt` is not finite and > 0.
    pub fn new(dt: f64) -> Result<Self> {
        check_step("dt", dt)?;
        Ok(Self {
            dt,
            energy: 0.0,
            generated: 0.0,
            samples: 0,
        })
    }

    /// Add one sample: force on the port `f` \[N\] and its velocity `v` [m/s]. Returns the
    /// energy into the port so far \[J\].
    ///
    /// # Errors
    /// [`PassivityError::NonFinite`] for a NaN or infinite sample (the state is unchanged).
    pub fn update(&mut self, f: f64, v: f64) -> Result<f64> {
        check_scalar("f", f)?;
        check_scalar("v", v)?;
        self.energy += f * v * self.dt;
        self.generated = self.generated.max(-self.energy);
        self.samples += 1;
        Ok(self.energy)
    }

    /// Add one sample with the force held over it: force on the port `f` \[N\] and the
    /// port's displacement over the sample `dx` \[m\] (the exact work `f dx` of a zero-order
    /// held force, as [`cumulative_energy_held`]). Returns the energy into the port so far \[J\].
    ///
    /// # Errors
    /// [`PassivityError::NonFinite`] for a NaN or infinite sample (the state is unchanged).
    pub fn update_held(&mut self, f: f64, dx: f64) -> Result<f64> {
        check_scalar("f", f)?;
        check_scalar("dx", dx)?;
        self.energy += f * dx;
        self.generated = self.generated.max(-self.energy);
        self.samples += 1;
        Ok(self.energy)
    }

    /// Energy into the port so far \[J\].
    pub fn energy(&self) -> f64 {
        self.energy
    }

    /// Largest net energy the port has put out so far \[J\], floored at 0.
    pub fn generated(&self) -> f64 {
        self.generated
    }

    /// Number of samples seen.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// Sample time \[s\].
    pub fn dt(&self) -> f64 {
        self.dt
    }
}
