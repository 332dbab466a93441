//! The ETD2 update (exponential time differencing of second order, Cox & Matthews 2002, in
//! predictor-corrector form) for `z' = A z + B (u, F)`: the linear part exact, the input `u`
//! (column 0 of `B`) held over the step and the force `F` (column 1) treated as affine in time
//! between its value at the start and at the predicted end:
//!
//! ```text
//! z_p  = Phi z(0) + Gamma0 (u, F(z(0)))
//! z(h) = z_p + Gamma1 (0, F(z_p) - F(z(0)))
//! ```
//!
//! with `Phi`, `Gamma0`, `Gamma1` from [`Discretisation`]. The scheme is exact for the linear
//! part and second order in the force.

use nalgebra::SVector;

use super::Discretisation;

/// One discretisation under one held input `u`, ready for ETD2 steps with an explicit force.
#[derive(Debug, Clone, Copy)]
pub struct Etd2<'a, const N: usize> {
    d: &'a Discretisation<N, 2>,
    /// `Gamma0 (u, 0)`: the held input's share of the step.
    held: SVector<f64, N>,
    /// Column of `Gamma0` for the force.
    g0f: SVector<f64, N>,
    /// Column of `Gamma1` for the force.
    g1f: SVector<f64, N>,
}

impl<'a, const N: usize> Etd2<'a, N> {
    /// Steps of `d` under the input `u` held over each step.
    #[inline]
    pub fn new(d: &'a Discretisation<N, 2>, u: f64) -> Self {
        Self {
            d,
            held: d.gamma0.column(0) * u,
            g0f: d.gamma0.column(1).into(),
            g1f: d.gamma1.column(1).into(),
        }
    }

    /// One step from `z` with the force `f0 = F(z)` at the start; `force` gives `F` at the
    /// predicted end state. Returns the corrected end state.
    #[inline]
    pub fn step(
        &self,
        z: &SVector<f64, N>,
        f0: f64,
        force: impl FnOnce(&SVector<f64, N>) -> f64,
    ) -> SVector<f64, N> {
        let pred = self.d.phi * z + self.held + self.g0f * f0;
        let f1 = force(&pred);
        pred + self.g1f * (f1 - f0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::{Matrix2, SMatrix, Vector1, Vector2};

    /// Damped oscillator driven by a held input and a force.
    fn oscillator(h: f64) -> Discretisation<2, 2> {
        let a = Matrix2::new(0.0, 1.0, -4.0, -0.1);
        let b = SMatrix::<f64, 2, 2>::new(0.0, 0.0, 1.0, -0.5);
        Discretisation::new(&a, &b, h)
    }

    /// A constant force is integrated exactly: the step equals the exact one.
    #[test]
    fn constant_force_is_exact() {
        let d = oscillator(0.05);
        let z = Vector2::new(0.3, -0.2);
        let (u, f) = (0.7, 1.3);
        let e = Etd2::new(&d, u).step(&z, f, |_| f);
        let exact = d.step(&z, &Vector2::new(u, f), &Vector2::new(u, f));
        assert_relative_eq!(e, exact, max_relative = 1e-14);
    }

    /// A force linear in the state (F = -k x): second order against the exact solution of the
    /// stiffened system.
    #[test]
    fn linear_force_is_second_order() {
        let k = 3.0;
        let exact = {
            let a = Matrix2::new(0.0, 1.0, -4.0 + 0.5 * k, -0.1);
            let b = SMatrix::<f64, 2, 1>::new(0.0, 1.0);
            Discretisation::new(&a, &b, 1.0).step(
                &Vector2::new(0.3, 0.0),
                &Vector1::new(0.7),
                &Vector1::new(0.7),
            )
        };
        let err = |n: usize| {
            let d = oscillator(1.0 / n as f64);
            let e = Etd2::new(&d, 0.7);
            let mut z = Vector2::new(0.3, 0.0);
            for _ in 0..n {
                z = e.step(&z, -k * z[0], |p| -k * p[0]);
            }
            (z - exact).norm()
        };
        let order = (err(20) / err(40)).log2();
        assert!((order - 2.0).abs() < 0.2, "order {order}");
    }
}
