//! The one environment factory: the environment a scenario selects (`[environment] kind`), or
//! a trained network with the physics alongside, as one type that the offline loop, sweeps and
//! the real-time engine all take.

use super::{
    Environment, EnvironmentError, EnvironmentRecord,
    afm::AfmEnvironment,
    curve::CurveEnvironment,
    neural::{NeuralEnvironment, NeuralError},
    shadow::Shadowed,
    wall::WallEnvironment,
};
use crate::scenario::{EnvironmentKind, Scenario};
use crate::surrogate::model_file::ModelFile;

/// Errors in setting an environment up (before any sample).
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    /// `environment.kind = "curve"` without the curve's table.
    #[error(
        "environment.kind = curve needs the table of curve.file ({file}): read it with nanotele_lab::environments::load, or pass a CurveEnvironment"
    )]
    CurveTableMissing {
        /// The scenario's `curve.file`.
        file: String,
    },
    /// The model does not fit a neural environment for this scenario.
    #[error(transparent)]
    Neural(#[from] NeuralError),
}

/// An environment chosen at run time.
///
/// One value lives per run, so the AFM chain is held inline (no indirection in the hot path).
#[allow(clippy::large_enum_variant)]
pub enum AnyEnvironment {
    /// The augmented AFM chain (eq. 1-8).
    Afm(AfmEnvironment),
    /// A linear wall.
    Wall(WallEnvironment),
    /// A tabulated force-position curve.
    Curve(CurveEnvironment),
    /// A trained network psi(x, v) rendered, the AFM physics alongside.
    Neural(Box<Shadowed<NeuralEnvironment>>),
}

impl AnyEnvironment {
    /// The environment `s.environment.kind` selects. A curve takes its table from `curve`
    /// (`nanotele_lab::environments::load` reads `curve.file`); the AFM chain and the wall
    /// need nothing else.
    pub fn from_scenario(
        s: &Scenario,
        curve: Option<CurveEnvironment>,
    ) -> Result<Self, SetupError> {
        Ok(match s.environment.kind {
            EnvironmentKind::Afm => Self::Afm(AfmEnvironment::new(s)),
            EnvironmentKind::Wall => Self::Wall(WallEnvironment::new(&s.wall)),
            EnvironmentKind::Curve => {
                Self::Curve(curve.ok_or_else(|| SetupError::CurveTableMissing {
                    file: s.curve.file.clone(),
                })?)
            }
        })
    }

    /// The trained network `model` rendered (the paper's final architecture, Fig. 8), with
    /// the physics AFM chain of `s` alongside for the penetration shown and the reference
    /// force.
    pub fn neural(s: &Scenario, model: &ModelFile) -> Result<Self, SetupError> {
        Ok(Self::Neural(Box::new(Shadowed {
            rendered: NeuralEnvironment::new(model, s)?,
            shadow: AfmEnvironment::new(s),
        })))
    }
}

macro_rules! each {
    ($self:expr, $e:ident => $body:expr) => {
        match $self {
            AnyEnvironment::Afm($e) => $body,
            AnyEnvironment::Wall($e) => $body,
            AnyEnvironment::Curve($e) => $body,
            AnyEnvironment::Neural($e) => $body,
        }
    };
}

impl Environment for AnyEnvironment {
    #[inline]
    fn step(&mut self, x: f64, v: f64) -> Result<f64, EnvironmentError> {
        each!(self, e => e.step(x, v))
    }

    #[inline]
    fn probe(&self, x: f64, v: f64) -> f64 {
        each!(self, e => e.probe(x, v))
    }

    #[inline]
    fn penetration(&self) -> f64 {
        each!(self, e => e.penetration())
    }

    #[inline]
    fn identify(
        &self,
        velocity: &crate::control::velocity::VelocityEstimator,
        x: f64,
        v: f64,
        period: f64,
        id: &crate::passivity::identify::Identification,
    ) -> Option<crate::passivity::identify::IdentifiedAlpha> {
        each!(self, e => e.identify(velocity, x, v, period, id))
    }

    fn record(&self) -> EnvironmentRecord {
        each!(self, e => e.record())
    }

    fn prefill(&self) -> usize {
        each!(self, e => e.prefill())
    }
}
