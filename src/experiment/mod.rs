//! Tasks performed by the operator model, the recording of training data, and (later) the
//! reproduction pipeline of Fig. 9.

pub mod collect;
pub mod dataset;
pub mod demo;
pub mod force_curve;
pub mod learn;
pub mod recording;
pub mod task;
pub mod velocity_study;
