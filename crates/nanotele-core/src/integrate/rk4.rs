//! The classical fourth-order Runge-Kutta step, the reference integrator of the tests and the
//! convergence study.

use nalgebra::SVector;

/// One classical fourth-order Runge-Kutta step of `z' = f(t, z)`.
pub fn rk4_step<const N: usize>(
    f: &impl Fn(f64, &SVector<f64, N>) -> SVector<f64, N>,
    t: f64,
    z: &SVector<f64, N>,
    h: f64,
) -> SVector<f64, N> {
    let k1 = f(t, z);
    let k2 = f(t + 0.5 * h, &(z + k1 * (0.5 * h)));
    let k3 = f(t + 0.5 * h, &(z + k2 * (0.5 * h)));
    let k4 = f(t + h, &(z + k3 * h));
    z + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rk4_is_fourth_order() {
        let f = |_t: f64, z: &SVector<f64, 1>| SVector::<f64, 1>::new(-z[0]);
        let err = |n: usize| {
            let h = 1.0 / n as f64;
            let mut z = SVector::<f64, 1>::new(1.0);
            for k in 0..n {
                z = rk4_step(&f, k as f64 * h, &z, h);
            }
            (z[0] - (-1.0f64).exp()).abs()
        };
        let order = (err(10) / err(20)).log2();
        assert!((order - 4.0).abs() < 0.2, "order {order}");
    }
}
