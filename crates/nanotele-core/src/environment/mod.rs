//! What the device touches, behind one trait: given the device-side position and velocity at a
//! sample, the force to render. Implemented by the augmented AFM environment (the paper's
//! eq. 1-8 chain); the linear wall, tabulated curves and the neural surrogate follow the same
//! trait, so the passivity analysis (Miller's alpha) works for every environment.

pub mod afm;
pub mod curve;
pub mod force_modification;
pub mod neural;
pub mod select;
pub mod shadow;
pub mod wall;

pub use select::{AnyEnvironment, SetupError};

/// An environment failed: its state left physical bounds.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{block} diverged: {detail}")]
pub struct EnvironmentError {
    /// Which block diverged.
    pub block: crate::physics::Block,
    /// What was out of bounds.
    pub detail: String,
}

/// Quantities of the environment's internal state that a run records (NaN where an
/// environment has no such quantity).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvironmentRecord {
    /// Commanded slave position alpha_p x_m [m].
    pub command_m: f64,
    /// Slave (piezo stage) position x_s [m].
    pub slave_position_m: f64,
    /// Cantilever deflection xi [m].
    pub deflection_m: f64,
    /// Tip-surface distance h - a0 [m] (negative = penetration).
    pub tip_surface_distance_m: f64,
    /// Tip force F_e [N], positive repulsive.
    pub tip_force_n: f64,
    /// Extremes of the tip force inside the last sample [N].
    pub tip_force_range_n: (f64, f64),
    /// Contact changes inside the last sample.
    pub contact_changes: u32,
    /// Force the physics AFM chain renders for the same input [N] (the reference for the felt
    /// force; NaN where there is no physics chain).
    pub reference_force_n: f64,
}

impl EnvironmentRecord {
    /// A record with only the command and the tip-surface distance (for environments without
    /// a slave side).
    pub fn empty(command: f64, distance: f64) -> Self {
        Self {
            command_m: command,
            slave_position_m: f64::NAN,
            deflection_m: f64::NAN,
            tip_surface_distance_m: distance,
            tip_force_n: f64::NAN,
            tip_force_range_n: (f64::NAN, f64::NAN),
            contact_changes: 0,
            reference_force_n: f64::NAN,
        }
    }
}

/// A sampled environment seen from the device port.
pub trait Environment {
    /// Advance one sample. `x` is the device position as measured [m], `v` its velocity
    /// estimate [m/s]. Returns the force on the device along +x [N] (held until the next
    /// sample).
    fn step(&mut self, x: f64, v: f64) -> Result<f64, EnvironmentError>;

    /// The force [N] that `step` would render for input (x, v) from the current state,
    /// without changing it: the environment function psi(x, v) = -probe(x, v) of Miller's
    /// analysis (eq. 12, 14), probed by finite differences at every sample.
    fn probe(&self, x: f64, v: f64) -> f64;

    /// Penetration depth the operator sees [m]: positive in contact.
    fn penetration(&self) -> f64;

    /// Internal quantities for the record.
    fn record(&self) -> EnvironmentRecord;

    /// Build ahead whatever the environment would otherwise build lazily inside a sample
    /// (the slave side's stiffness-table entries, [`crate::physics::slave::SlaveSide::prefill_tables`]),
    /// so that no sample of a real-time loop pays for it. Returns how many items were built (0
    /// by default: nothing to build).
    fn prefill(&self) -> usize {
        0
    }

    /// Miller's alpha identified from the environment's own response on copies of it (and of
    /// the loop's velocity estimator `velocity`, as it was before this sample), around device
    /// position `x` [m] and velocity `v` [m/s] ([`crate::passivity::identify`]); `None` where
    /// an environment has no ground truth to offer (the default: a network, a table).
    fn identify(
        &self,
        _velocity: &crate::control::velocity::VelocityEstimator,
        _x: f64,
        _v: f64,
        _period: f64,
        _id: &crate::passivity::identify::Identification,
    ) -> Option<crate::passivity::identify::IdentifiedAlpha> {
        None
    }
}

/// The body of [`Environment::identify`] for an environment that can be copied.
#[macro_export]
#[doc(hidden)]
macro_rules! identify_by_copy {
    () => {
        fn identify(
            &self,
            velocity: &$crate::control::velocity::VelocityEstimator,
            x: f64,
            v: f64,
            period: f64,
            id: &$crate::passivity::identify::Identification,
        ) -> Option<$crate::passivity::identify::IdentifiedAlpha> {
            $crate::passivity::identify::identify(self, velocity, x, v, period, id)
        }
    };
}
