//! The master side: haptic device (eq. 5) gripped by the operator, one rigid moving mass
//! m_m + m_h with damping b_m + b_h, pulled toward the intent x_d(t) by the grip spring.
//!
//! It is linear, so it is propagated exactly over each sample (first-order hold on the intent,
//! zero-order hold on the rendered force): no sub-steps are needed at any rate.

use super::{device::Device, operator::Operator};
use crate::integrate::Discretisation;
use nalgebra::{Matrix2, SMatrix, Vector2, Vector3};

/// Device and operator, assembled; state (x_m, v_m).
#[derive(Debug, Clone, PartialEq)]
pub struct MasterSide {
    /// The device block.
    pub device: Device,
    /// The operator block.
    pub operator: Operator,
    /// State (x_m [m], v_m [m/s]).
    pub state: Vector2<f64>,
    disc: Discretisation<2, 3>,
}

impl MasterSide {
    /// Assemble with initial position `x0` at rest, discretised at period `t` [s].
    pub fn new(device: Device, operator: Operator, x0: f64, t: f64) -> Self {
        let (a, b) = Self::matrices(&device, &operator);
        Self {
            device,
            operator,
            state: Vector2::new(x0, 0.0),
            disc: Discretisation::new(&a, &b, t),
        }
    }

    /// Linear model z' = A z + B u with u = (held force on device [N], x_d [m], v_d [m/s]).
    pub fn matrices(device: &Device, op: &Operator) -> (Matrix2<f64>, SMatrix<f64, 2, 3>) {
        let m = device.mass + op.mass;
        let a = Matrix2::new(
            0.0,
            1.0,
            -op.stiffness / m,
            -(device.damping + op.damping) / m,
        );
        let b = SMatrix::<f64, 2, 3>::new(0.0, 0.0, 0.0, 1.0 / m, op.stiffness / m, op.damping / m);
        (a, b)
    }

    /// Acceleration [m/s^2] under held force `f` and intent (x_d, v_d).
    #[inline]
    pub fn acceleration(&self, f: f64, x_d: f64, v_d: f64) -> f64 {
        let (x, v) = (self.state[0], self.state[1]);
        (f - self.device.damping * v + self.operator.grip_force(x_d, v_d, x, v))
            / (self.device.mass + self.operator.mass)
    }

    /// Force the operator's hand applies to the device, F_h [N], under held force `f`.
    #[inline]
    pub fn operator_force(&self, f: f64, x_d: f64, v_d: f64) -> f64 {
        let (x, v) = (self.state[0], self.state[1]);
        self.operator.grip_force(x_d, v_d, x, v)
            - self.operator.mass * self.acceleration(f, x_d, v_d)
    }

    /// Advance one sample under the held force `f`, with the intent moving linearly from
    /// `x_d0` to `x_d1` at speed `v_d`. Returns the work done by `f` on the device [J].
    #[inline]
    pub fn advance(&mut self, f: f64, x_d0: f64, x_d1: f64, v_d: f64) -> f64 {
        let x0 = self.state[0];
        let u0 = Vector3::new(f, x_d0, v_d);
        let u1 = Vector3::new(f, x_d1, v_d);
        self.state = self.disc.step(&self.state, &u0, &u1);
        f * (self.state[0] - x0)
    }

    /// Sample period the side was discretised at [s].
    pub fn period(&self) -> f64 {
        self.disc.h
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrate::rk4_step;
    use crate::scenario::{DeviceParams, OperatorParams};
    use approx::assert_relative_eq;
    use nalgebra::SVector;

    fn side(t: f64) -> MasterSide {
        MasterSide::new(
            Device::new(&DeviceParams::default()),
            Operator::new(&OperatorParams::default()),
            0.0,
            t,
        )
    }

    #[test]
    fn exact_step_matches_fine_rk4() {
        let t = 1e-3;
        let mut m = side(t);
        let (f, v_d) = (0.3, 0.02);
        let (a, b) = MasterSide::matrices(&m.device, &m.operator);
        let rhs = |tt: f64, z: &SVector<f64, 2>| a * z + b * Vector3::new(f, v_d * tt, v_d);
        let mut z = m.state;
        let n = 1000;
        for k in 0..n {
            z = rk4_step(&rhs, k as f64 * t / n as f64, &z, t / n as f64);
        }
        m.advance(f, 0.0, v_d * t, v_d);
        assert_relative_eq!(m.state[0], z[0], max_relative = 1e-9);
        assert_relative_eq!(m.state[1], z[1], max_relative = 1e-9);
    }

    /// Energy balance of the master side with a fixed intent: work of the held force equals
    /// the change of kinetic and grip-spring energy plus what the dampers dissipated.
    #[test]
    fn energy_balance() {
        let fine = 1e-5;
        let mut m = side(fine);
        let x_d = 0.01;
        let stored = |m: &MasterSide| {
            let mm = m.device.mass + m.operator.mass;
            0.5 * mm * m.state[1].powi(2) + 0.5 * m.operator.stiffness * (m.state[0] - x_d).powi(2)
        };
        let e0 = stored(&m);
        let (mut work, mut diss) = (0.0, 0.0);
        let c = m.device.damping + m.operator.damping;
        for k in 0..200_000 {
            let f = if k < 50_000 { 0.5 } else { -0.2 };
            let v0 = m.state[1];
            work += m.advance(f, x_d, x_d, 0.0);
            let v1 = m.state[1];
            diss += c * 0.5 * (v0 * v0 + v1 * v1) * fine;
        }
        let balance = work - (stored(&m) - e0) - diss;
        assert!(
            balance.abs() < 1e-4 * work.abs().max(diss),
            "balance {balance}, work {work}"
        );
    }
}
