//! Exact discretisation of the linear part `z' = A z + B u` for inputs affine in time
//! (first-order hold), from the exponential of the augmented matrix (Van Loan 1978):
//!
//! ```text
//! exp([[A, B, 0], [0, 0, I/h], [0, 0, 0]] h) = [[Phi, Gamma0, Gamma1], ...]
//! z(h) = Phi z(0) + Gamma0 u(0) + Gamma1 (u(h) - u(0))
//! ```

use nalgebra::{DMatrix, SMatrix, SVector};

/// Exact discretisation of `z' = A z + B u` over a step `h`, for inputs affine in time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Discretisation<const N: usize, const M: usize> {
    /// Step [s].
    pub h: f64,
    /// State transition exp(A h).
    pub phi: SMatrix<f64, N, N>,
    /// Response to a constant input: integral_0^h exp(A (h - s)) B ds.
    pub gamma0: SMatrix<f64, N, M>,
    /// Response to a unit input ramp over the step: integral_0^h exp(A (h - s)) B s/h ds.
    pub gamma1: SMatrix<f64, N, M>,
}

impl<const N: usize, const M: usize> Discretisation<N, M> {
    /// Discretise over step `h` [s]. The augmented matrix's exponential is nalgebra's
    /// `DMatrix::exp`, or where it is 8 x 8 (the slave side, N = 4, M = 2) and the CPU has the
    /// product kernel it reproduces, the same exponential on the stack with the same bits
    /// ([`super::expm`]), about 5 times faster.
    pub fn new(a: &SMatrix<f64, N, N>, b: &SMatrix<f64, N, M>, h: f64) -> Self {
        if N + 2 * M == 8 {
            if let Some(d) = Self::new_fixed::<8>(a, b, h) {
                return d;
            }
        }
        Self::new_dynamic(a, b, h)
    }

    /// [`Discretisation::new`] through nalgebra's dynamic exponential (the reference path).
    pub fn new_dynamic(a: &SMatrix<f64, N, N>, b: &SMatrix<f64, N, M>, h: f64) -> Self {
        let n = N + 2 * M;
        let e = Self::augmented::<nalgebra::Dyn>(a, b, h, DMatrix::zeros(n, n)).exp();
        Self::from_exponential(h, |i, j| e[(i, j)])
    }

    /// Through the fixed-size exponential of `K = N + 2 M` rows (checked here, since stable
    /// Rust cannot write `N + 2 * M` as a type): None where [`super::expm::exp`] is.
    fn new_fixed<const K: usize>(
        a: &SMatrix<f64, N, N>,
        b: &SMatrix<f64, N, M>,
        h: f64,
    ) -> Option<Self>
    where
        nalgebra::Const<K>: nalgebra::DimMin<nalgebra::Const<K>, Output = nalgebra::Const<K>>,
    {
        assert_eq!(
            K,
            N + 2 * M,
            "augmented matrix of {N} states and {M} inputs"
        );
        let big = Self::augmented::<nalgebra::Const<K>>(a, b, h, SMatrix::<f64, K, K>::zeros());
        let e = super::expm::exp(&big)?;
        Some(Self::from_exponential(h, |i, j| e[(i, j)]))
    }

    /// The augmented matrix `[[A, B, 0], [0, 0, I/h], [0, 0, 0]] h` written into `big`
    /// (zeros of N + 2 M rows).
    fn augmented<D: nalgebra::Dim>(
        a: &SMatrix<f64, N, N>,
        b: &SMatrix<f64, N, M>,
        h: f64,
        mut big: nalgebra::OMatrix<f64, D, D>,
    ) -> nalgebra::OMatrix<f64, D, D>
    where
        nalgebra::DefaultAllocator: nalgebra::allocator::Allocator<D, D>,
    {
        for i in 0..N {
            for j in 0..N {
                big[(i, j)] = a[(i, j)] * h;
            }
            for j in 0..M {
                big[(i, N + j)] = b[(i, j)] * h;
            }
        }
        for j in 0..M {
            big[(N + j, N + M + j)] = 1.0; // (I/h) * h
        }
        big
    }

    /// Phi, Gamma0 and Gamma1 read from the augmented exponential `e(i, j)`.
    fn from_exponential(h: f64, e: impl Fn(usize, usize) -> f64) -> Self {
        let mut phi = SMatrix::<f64, N, N>::zeros();
        let mut gamma0 = SMatrix::<f64, N, M>::zeros();
        let mut gamma1 = SMatrix::<f64, N, M>::zeros();
        for i in 0..N {
            for j in 0..N {
                phi[(i, j)] = e(i, j);
            }
            for j in 0..M {
                gamma0[(i, j)] = e(i, N + j);
                gamma1[(i, j)] = e(i, N + M + j);
            }
        }
        Self {
            h,
            phi,
            gamma0,
            gamma1,
        }
    }

    /// The bits of every entry (phi, gamma0, gamma1), for tests of bitwise equality.
    #[cfg(test)]
    pub(crate) fn bits(&self) -> Vec<u64> {
        self.phi
            .iter()
            .chain(&self.gamma0)
            .chain(&self.gamma1)
            .map(|x| x.to_bits())
            .collect()
    }

    /// Propagate one step with input `u0` at the start and `u1` at the end (affine between).
    #[inline]
    pub fn step(
        &self,
        z: &SVector<f64, N>,
        u0: &SVector<f64, M>,
        u1: &SVector<f64, M>,
    ) -> SVector<f64, N> {
        self.phi * z + self.gamma0 * u0 + self.gamma1 * (u1 - u0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::{Matrix2, Vector1, Vector2};

    /// Damped oscillator x'' = -w^2 x - 2 zeta w x' + u: closed-form free response.
    #[test]
    fn discretisation_matches_closed_form_oscillator() {
        let (w, zeta) = (2.0 * std::f64::consts::PI * 150e3, 1.0 / (2.0 * 673.0));
        let a = Matrix2::new(0.0, 1.0, -w * w, -2.0 * zeta * w);
        let b = SMatrix::<f64, 2, 1>::new(0.0, 1.0);
        let h = 1e-3;
        let d = Discretisation::new(&a, &b, h);
        let z = d.step(
            &Vector2::new(1e-9, 0.0),
            &Vector1::zeros(),
            &Vector1::zeros(),
        );
        let wd = w * (1.0 - zeta * zeta).sqrt();
        let env = (-zeta * w * h).exp();
        let x = 1e-9 * env * ((wd * h).cos() + zeta * w / wd * (wd * h).sin());
        assert_relative_eq!(z[0], x, max_relative = 1e-7, epsilon = 1e-22);
    }

    /// A constant and a ramp input on x' = -x/tau + u: closed forms.
    #[test]
    fn first_order_hold_inputs_are_exact() {
        let tau = 0.3;
        let a = SMatrix::<f64, 1, 1>::new(-1.0 / tau);
        let b = SMatrix::<f64, 1, 1>::new(1.0);
        let h = 0.1;
        let d = Discretisation::new(&a, &b, h);
        let e = (-h / tau).exp();
        // constant u = 2 from x0 = 1
        let z = d.step(&Vector1::new(1.0), &Vector1::new(2.0), &Vector1::new(2.0));
        assert_relative_eq!(z[0], e + 2.0 * tau * (1.0 - e), max_relative = 1e-12);
        // ramp u(t) = t/h from x0 = 0: x(h) = (1/h) (tau h - tau^2 (1 - e))
        let z = d.step(&Vector1::new(0.0), &Vector1::new(0.0), &Vector1::new(1.0));
        let exact = (tau * h - tau * tau * (1.0 - e)) / h;
        assert_relative_eq!(z[0], exact, max_relative = 1e-12);
    }
}
