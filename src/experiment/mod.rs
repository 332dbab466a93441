//! Tasks performed by the operator model, and (later) data collection and the reproduction
//! pipeline of Fig. 9.

pub mod force_curve;
pub mod task;
