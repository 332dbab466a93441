//! Continuous-time blocks of the paper's diagram (eq. 1-5): tip-sample force, cantilever,
//! piezo stage under its P controller, haptic device and human operator. The slave-side blocks
//! are assembled in [`slave::SlaveSide`], the master-side blocks in [`master::MasterSide`];
//! both are advanced between samples by the schemes in [`crate::integrate`].

pub mod cantilever;
pub mod device;
pub mod master;
pub mod operator;
pub mod slave;
pub mod stage;
pub mod tip_sample;
