//! An environment rendered with the physics AFM chain running alongside ("in the shadow") on the
//! same inputs. The device feels the rendered environment (e.g. the neural surrogate of Fig. 8);
//! the shadow supplies what a user wants to see beside it: the tip-surface distance, the tip
//! force, and the ideal force the physics would have rendered (the reference for the felt
//! force's error). The operator sees the shadow's penetration, as on the real set-up.

use super::{Environment, EnvironmentError, EnvironmentRecord, afm::AfmEnvironment};

/// `rendered` felt by the device, the AFM physics in the shadow.
pub struct Shadowed<E: Environment> {
    /// The environment the device feels.
    pub rendered: E,
    /// The physics chain on the same inputs.
    pub shadow: AfmEnvironment,
}

impl<E: Environment> Environment for Shadowed<E> {
    fn step(&mut self, x: f64, v: f64) -> Result<f64, EnvironmentError> {
        self.shadow.step(x, v)?;
        self.rendered.step(x, v)
    }

    fn probe(&self, x: f64, v: f64) -> f64 {
        self.rendered.probe(x, v)
    }

    fn penetration(&self) -> f64 {
        self.shadow.penetration()
    }

    fn prefill(&self) -> usize {
        self.shadow.prefill() + self.rendered.prefill()
    }

    fn record(&self) -> EnvironmentRecord {
        self.shadow.record()
    }

    /// The physics' alpha, identified on a copy of the shadow.
    fn identify(
        &self,
        velocity: &crate::control::velocity::VelocityEstimator,
        x: f64,
        v: f64,
        period: f64,
        id: &crate::passivity::identify::Identification,
    ) -> Option<crate::passivity::identify::IdentifiedAlpha> {
        self.shadow.identify(velocity, x, v, period, id)
    }
}
