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

pub use slave::SlaveBlock;

/// A block of the diagram that can leave its physical bounds and stop a run: typed end to end,
/// written as its name (`"piezo stage"`, `"haptic device"`, ...) in messages and JSON.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Block {
    /// A block of the slave side (stage, cantilever, tip-sample contact).
    Slave(SlaveBlock),
    /// The trained network rendered as the environment.
    Network,
    /// The haptic device (master side).
    Device,
}

impl std::fmt::Display for Block {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Block::Slave(b) => b.fmt(f),
            Block::Network => f.write_str("neural environment"),
            Block::Device => f.write_str("haptic device"),
        }
    }
}

impl serde::Serialize for Block {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}
