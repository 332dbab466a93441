//! Real polynomials in descending powers (`[m, b]` is `m s + b`): trimming, products, sums,
//! Horner evaluation at a complex point, the monic polynomial of given roots, and roots from
//! the eigenvalues of the balanced companion matrix.

use nalgebra::{Complex, DMatrix, Schur};

use crate::passivity::error::{PassivityError, Result};

/// Drop leading (highest-power) exact zeros, keeping at least one coefficient.
pub(super) fn trim(p: &[f64]) -> Vec<f64> {
    match p.iter().position(|c| *c != 0.0) {
        Some(i) => p[i..].to_vec(),
        None => vec![0.0],
    }
}

pub(super) fn poly_mul(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}

/// Sum of two descending-power polynomials (aligned at the constant term).
pub(super) fn poly_add(a: &[f64], b: &[f64]) -> Vec<f64> {
    let n = a.len().max(b.len());
    let mut out = vec![0.0; n];
    for (i, x) in a.iter().enumerate() {
        out[n - a.len() + i] += x;
    }
    for (i, x) in b.iter().enumerate() {
        out[n - b.len() + i] += x;
    }
    out
}

pub(super) fn horner(p: &[f64], z: Complex<f64>) -> Complex<f64> {
    p.iter().fold(Complex::new(0.0, 0.0), |acc, c| {
        acc * z + Complex::new(*c, 0.0)
    })
}

/// Monic real polynomial with the given roots (complex roots in conjugate pairs).
pub(super) fn poly_from_roots(roots: &[Complex<f64>]) -> Vec<f64> {
    let mut c = vec![Complex::new(1.0, 0.0)];
    for r in roots {
        let mut next = vec![Complex::new(0.0, 0.0); c.len() + 1];
        for (i, x) in c.iter().enumerate() {
            next[i] += x;
            next[i + 1] -= x * r;
        }
        c = next;
    }
    c.iter().map(|x| x.re).collect()
}

pub(super) fn eigenvalues(m: &DMatrix<f64>) -> Result<Vec<Complex<f64>>> {
    let n = m.nrows();
    match Schur::try_new(m.clone(), f64::EPSILON, 10_000 * n.max(1)) {
        Some(s) => Ok(s.complex_eigenvalues().iter().copied().collect()),
        None => Err(PassivityError::RootsDidNotConverge { degree: n }),
    }
}

/// Roots of a descending-power polynomial (after trimming): exact zero roots split off first,
/// the rest from the eigenvalues of the balanced companion matrix.
pub(super) fn roots(p: &[f64]) -> Result<Vec<Complex<f64>>> {
    let p = trim(p);
    let mut end = p.len();
    while end > 1 && p[end - 1] == 0.0 {
        end -= 1;
    }
    let mut out = vec![Complex::new(0.0, 0.0); p.len() - end];
    let q = &p[..end];
    let n = q.len() - 1;
    if n == 0 {
        return Ok(out);
    }
    if n == 1 {
        out.push(Complex::new(-q[1] / q[0], 0.0));
        return Ok(out);
    }
    let mut m = DMatrix::<f64>::zeros(n, n);
    for j in 0..n {
        m[(0, j)] = -q[j + 1] / q[0];
    }
    for i in 1..n {
        m[(i, i - 1)] = 1.0;
    }
    if m.iter().any(|c| !c.is_finite()) {
        return Err(PassivityError::RootsDidNotConverge { degree: n });
    }
    balance(&mut m);
    out.extend(eigenvalues(&m)?);
    Ok(out)
}

/// Most factor-4 steps of one balancing scale: the exponent range of f64 (about 2100
/// binary exponents) in steps of two.
const BALANCE_STEPS: usize = 1100;

/// Diagonal similarity balancing by powers of 2 (Parlett and Reinsch), which keeps the
/// eigenvalues and improves their accuracy for badly scaled companion matrices.
fn balance(m: &mut DMatrix<f64>) {
    let n = m.nrows();
    // bound: at most 100 balancing sweeps (LAPACK gebal converges in a few)
    for _ in 0..100 {
        let mut converged = true;
        for i in 0..n {
            let mut c = 0.0;
            let mut r = 0.0;
            for j in 0..n {
                if j != i {
                    c += m[(j, i)].abs();
                    r += m[(i, j)].abs();
                }
            }
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let s = c + r;
            let mut f = 1.0;
            let mut c2 = c;
            // bound: each step moves c2 by a factor 4, so BALANCE_STEPS cross the whole
            // exponent range of f64 (c and r are finite and > 0 here)
            for _ in 0..BALANCE_STEPS {
                if c2 >= r / 2.0 {
                    break;
                }
                c2 *= 4.0;
                f *= 2.0;
            }
            for _ in 0..BALANCE_STEPS {
                if c2 <= r * 2.0 {
                    break;
                }
                c2 /= 4.0;
                f /= 2.0;
            }
            if (c * f + r / f) < 0.95 * s {
                converged = false;
                for j in 0..n {
                    m[(i, j)] /= f;
                    m[(j, i)] *= f;
                }
            }
        }
        if converged {
            break;
        }
    }
}
