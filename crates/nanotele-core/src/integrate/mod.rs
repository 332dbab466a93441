//! Integration of the continuous-time blocks between samples: the one place where it lives.
//!
//! The continuous side is linear except for the tip-sample force. Its linear part
//! `z' = A z + B u` is propagated exactly over a step `h` with an input that is affine in time
//! (first-order hold), using the matrix exponential of an augmented matrix (Van Loan 1978):
//!
//! ```text
//! exp([[A, B, 0], [0, 0, I/h], [0, 0, 0]] h) = [[Phi, Gamma0, Gamma1], ...]
//! z(h) = Phi z(0) + Gamma0 u(0) + Gamma1 (u(h) - u(0))
//! ```
//!
//! The tip force enters as one of the inputs; the exponential time-differencing scheme ETD2
//! (Cox & Matthews 2002, predictor-corrector form) treats it as affine over each sub-step:
//! predictor with the force at the start, corrector with the change of force to the predicted
//! end. The scheme is exact for the linear part (the 150 kHz cantilever and 5.5 kHz stage ring
//! without numerical damping) and second order in the force. The convergence study that fixed
//! the default sub-step is in `docs/model.md`. A classical RK4 is provided as a reference for
//! tests.
//!
//! # Layout
//! - `exact`: [`Discretisation`], the exact (Van Loan) step of the linear part;
//! - `etd2`: [`Etd2`], the ETD2 predictor-corrector update with an explicit force input;
//! - `stiffness_table`: [`StiffnessTable`], lazily built discretisations of the linear part
//!   with a tabulated reference stiffness folded in (the coarse sub-steps of the slave side);
//! - `rk4`: [`rk4_step`], the reference integrator.

mod etd2;
mod exact;
mod expm;
mod rk4;
mod stiffness_table;

pub use etd2::Etd2;
pub use exact::Discretisation;
pub use rk4::rk4_step;
pub use stiffness_table::{
    StiffnessTable, TABLE_CACHE_CAPACITY, TABLE_RANGE_N_PER_M, clear_table_cache, table_cache_len,
};
