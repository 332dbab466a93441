//! nanotele: AFM-based nano-telemanipulation with guaranteed stability.
//!
//! The crate follows the block diagram of Samadzade et al. (Fig. 7 and 8): every block is one
//! type, the sampled loop wires them, and the design procedure (Fig. 9) is a pipeline of
//! commands. See `docs/architecture.md` for the layers and `docs/model.md` for the equations.

pub mod control;
pub mod environment;
pub mod experiment;
pub mod integrate;
pub mod passivity;
pub mod physics;
pub mod realtime;
pub mod report;
pub mod scenario;
pub mod sim;
pub mod surrogate;
pub mod table;
