//! A fixed-size matrix exponential with the same bits as nalgebra's dynamic one.
//!
//! `DMatrix::exp` (nalgebra 0.34, Higham's scaling and squaring with Pade approximants of
//! degree 3 to 13) allocates every intermediate and sends each matrix product of a matrix
//! wider than 5 to `matrixmultiply::dgemm`, whose x86-64 kernels with FMA accumulate every
//! entry as one fused multiply-add chain over the inner index, in order, from +0. This module
//! runs the same algorithm (the same steps, constants and order of operations, copied from
//! nalgebra's `linalg/exp.rs`) on stack matrices `SMatrix<f64, K, K>`, with that product as an
//! FMA chain of its own; every other operation (sums, scalings, the matrix-vector products of
//! the norm estimates, the LU solve) is nalgebra's generic code, the same for both shapes. The
//! result is bit for bit `DMatrix::exp`'s, which the tests check against it (and the product
//! against nalgebra's `DMatrix` product) on the slave side's matrices and random ones.
//!
//! Only where the dgemm kernel is known: x86-64 with AVX2 and FMA (matrixmultiply's
//! `KernelFmaAvx2`, whose epilogue `fma(1, ab, +0)` turns a -0 into +0) or AVX-512F (its
//! `KernelAvx512`, whose epilogue `1 * ab` keeps a -0; selected by matrixmultiply's default
//! `avx512` feature from Rust 1.89 on; that path is not exercised on the AVX2 machine these
//! were measured on). Elsewhere [`exp`] returns `None` and the caller keeps the dynamic path.

use nalgebra::{Const, DimMin, SMatrix};

/// How the entries of a product end, as matrixmultiply's kernel on this CPU ends them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Epilogue {
    /// `fma(1, ab, +0)`: a -0 becomes +0 (AVX2 + FMA).
    AddZero,
    /// `1 * ab`: a -0 stays (AVX-512F).
    Keep,
}

/// The epilogue of matrixmultiply's dgemm kernel on this CPU, None where it does not use an
/// FMA kernel (or on another architecture).
fn epilogue() -> Option<Epilogue> {
    #[cfg(target_arch = "x86_64")]
    {
        if avx512_kernel() {
            return Some(Epilogue::Keep);
        }
        if std::is_x86_feature_detected!("fma") && std::is_x86_feature_detected!("avx2") {
            return Some(Epilogue::AddZero);
        }
    }
    None
}

/// Whether matrixmultiply 0.3 selects its AVX-512F kernel: compiled from Rust 1.89 on (its
/// build script's `has_avx512`, with the default `avx512` feature) and the CPU has AVX-512F.
#[cfg(target_arch = "x86_64")]
#[rustversion::since(1.89)]
fn avx512_kernel() -> bool {
    std::is_x86_feature_detected!("avx512f")
}

#[cfg(target_arch = "x86_64")]
#[rustversion::before(1.89)]
fn avx512_kernel() -> bool {
    false
}

/// `x y` as matrixmultiply's FMA kernels compute it: each entry the chain
/// `acc = fma(x[i, p], y[p, j], acc)` over p in order from +0, then the kernel's epilogue.
#[inline]
fn mul<const K: usize>(
    x: &SMatrix<f64, K, K>,
    y: &SMatrix<f64, K, K>,
    e: Epilogue,
) -> SMatrix<f64, K, K> {
    #[cfg(target_arch = "x86_64")]
    {
        // SAFETY: an epilogue is only handed out where the CPU has FMA (see `epilogue`).
        unsafe { mul_fma(x, y, e) }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        mul_chain(x, y, e)
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn mul_fma<const K: usize>(
    x: &SMatrix<f64, K, K>,
    y: &SMatrix<f64, K, K>,
    e: Epilogue,
) -> SMatrix<f64, K, K> {
    mul_chain(x, y, e)
}

/// The product's chains (column-major: column j of `x y` accumulates columns of `x`, so the
/// lanes are independent chains and vectorise without reassociation).
#[inline(always)]
fn mul_chain<const K: usize>(
    x: &SMatrix<f64, K, K>,
    y: &SMatrix<f64, K, K>,
    e: Epilogue,
) -> SMatrix<f64, K, K> {
    let mut c = SMatrix::<f64, K, K>::zeros();
    for j in 0..K {
        let mut acc = [0.0f64; K];
        for p in 0..K {
            let ypj = y[(p, j)];
            for (i, a) in acc.iter_mut().enumerate() {
                *a = x[(i, p)].mul_add(ypj, *a);
            }
        }
        for (i, a) in acc.iter().enumerate() {
            c[(i, j)] = match e {
                Epilogue::AddZero => *a + 0.0,
                Epilogue::Keep => *a,
            };
        }
    }
    c
}

/// 1-norm (largest column sum of magnitudes), as nalgebra's `one_norm`.
fn one_norm<const K: usize>(m: &SMatrix<f64, K, K>) -> f64 {
    let mut max = 0.0f64;
    for i in 0..K {
        max = max.max(m.column(i).iter().fold(0.0, |a, b| a + b.abs()));
    }
    max
}

/// 1-norm of the p-th power of a non-negative matrix, as nalgebra's
/// `onenorm_matrix_power_nonm` (matrix-vector products: nalgebra's generic code).
fn onenorm_matrix_power_nonm<const K: usize>(a: &SMatrix<f64, K, K>, p: usize) -> f64 {
    let mut v = nalgebra::SVector::<f64, K>::repeat(1.0);
    let m = a.transpose();
    for _ in 0..p {
        v = m * v;
    }
    v.max()
}

fn factorial(n: usize) -> u128 {
    (1..=n as u128).product()
}

/// nalgebra's `ell`.
fn ell<const K: usize>(a: &SMatrix<f64, K, K>, m: usize) -> u64 {
    let a_abs = a.map(|x| x.abs());
    let a_abs_onenorm = onenorm_matrix_power_nonm(&a_abs, 2 * m + 1);
    if a_abs_onenorm == 0.0 {
        return 0;
    }
    let m_factorial = factorial(m);
    let choose_2m_m = factorial(2 * m) / (m_factorial * m_factorial);
    let abs_c_recip = choose_2m_m * factorial(2 * m + 1);
    let alpha = a_abs_onenorm / one_norm(a);
    let alpha = alpha / abs_c_recip as f64;
    let u = 2_f64.powf(-53.0);
    let log2_alpha_div_u = (alpha / u).log2();
    let value = (log2_alpha_div_u / (2.0 * m as f64)).ceil();
    if value > 0.0 { value as u64 } else { 0 }
}

/// The powers of `a` and their norms, computed once each (nalgebra's `ExpmPadeHelper` with
/// exact norms).
struct Powers<const K: usize> {
    e: Epilogue,
    ident: SMatrix<f64, K, K>,
    a: SMatrix<f64, K, K>,
    a2: Option<SMatrix<f64, K, K>>,
    a4: Option<SMatrix<f64, K, K>>,
    a6: Option<SMatrix<f64, K, K>>,
    a8: Option<SMatrix<f64, K, K>>,
    a10: Option<SMatrix<f64, K, K>>,
}

impl<const K: usize> Powers<K> {
    fn a2(&mut self) -> SMatrix<f64, K, K> {
        if self.a2.is_none() {
            self.a2 = Some(mul(&self.a, &self.a, self.e));
        }
        self.a2.unwrap()
    }
    fn a4(&mut self) -> SMatrix<f64, K, K> {
        if self.a4.is_none() {
            let a2 = self.a2();
            self.a4 = Some(mul(&a2, &a2, self.e));
        }
        self.a4.unwrap()
    }
    fn a6(&mut self) -> SMatrix<f64, K, K> {
        if self.a6.is_none() {
            let (a2, a4) = (self.a2(), self.a4());
            self.a6 = Some(mul(&a4, &a2, self.e));
        }
        self.a6.unwrap()
    }
    fn a8(&mut self) -> SMatrix<f64, K, K> {
        if self.a8.is_none() {
            let (a2, a6) = (self.a2(), self.a6());
            self.a8 = Some(mul(&a6, &a2, self.e));
        }
        self.a8.unwrap()
    }
    fn a10(&mut self) -> SMatrix<f64, K, K> {
        if self.a10.is_none() {
            let (a4, a6) = (self.a4(), self.a6());
            self.a10 = Some(mul(&a6, &a4, self.e));
        }
        self.a10.unwrap()
    }
    fn d4(&mut self) -> f64 {
        one_norm(&self.a4()).powf(0.25)
    }
    fn d6(&mut self) -> f64 {
        one_norm(&self.a6()).powf(1.0 / 6.0)
    }
    fn d8(&mut self) -> f64 {
        one_norm(&self.a8()).powf(1.0 / 8.0)
    }
    fn d10(&mut self) -> f64 {
        one_norm(&self.a10()).powf(1.0 / 10.0)
    }

    /// `(u, v)` of the Pade approximant of degree `2 b.len() - 1` (3, 5, 7, 9).
    fn pade(&mut self, b: &[f64]) -> (SMatrix<f64, K, K>, SMatrix<f64, K, K>) {
        let a2 = self.a2();
        let (u_in, v) = match b.len() {
            4 => (a2 * b[3] + self.ident * b[1], a2 * b[2] + self.ident * b[0]),
            6 => {
                let a4 = self.a4();
                (
                    a4 * b[5] + a2 * b[3] + self.ident * b[1],
                    a4 * b[4] + a2 * b[2] + self.ident * b[0],
                )
            }
            8 => {
                let (a4, a6) = (self.a4(), self.a6());
                (
                    a6 * b[7] + a4 * b[5] + a2 * b[3] + self.ident * b[1],
                    a6 * b[6] + a4 * b[4] + a2 * b[2] + self.ident * b[0],
                )
            }
            _ => {
                let (a4, a6, a8) = (self.a4(), self.a6(), self.a8());
                (
                    a8 * b[9] + a6 * b[7] + a4 * b[5] + a2 * b[3] + self.ident * b[1],
                    a8 * b[8] + a6 * b[6] + a4 * b[4] + a2 * b[2] + self.ident * b[0],
                )
            }
        };
        (mul(&self.a, &u_in, self.e), v)
    }

    fn pade13_scaled(&mut self, s: u64) -> (SMatrix<f64, K, K>, SMatrix<f64, K, K>) {
        let b: [f64; 14] = [
            64_764_752_532_480_000.0,
            32_382_376_266_240_000.0,
            7_771_770_303_897_600.0,
            1_187_353_796_428_800.0,
            129_060_195_264_000.0,
            10_559_470_521_600.0,
            670_442_572_800.0,
            33_522_128_640.0,
            1_323_241_920.0,
            40_840_800.0,
            960_960.0,
            16_380.0,
            182.0,
            1.0,
        ];
        let s = s as f64;
        let e = self.e;
        let mb = self.a * 2.0_f64.powf(-s);
        let (a2, a4, a6) = (self.a2(), self.a4(), self.a6());
        let mb2 = a2 * 2.0_f64.powf(-2.0 * s);
        let mb4 = a4 * 2.0_f64.powf(-4.0 * s);
        let mb6 = a6 * 2.0_f64.powf(-6.0 * s);
        let u2 = mul(&mb6, &(mb6 * b[13] + mb4 * b[11] + mb2 * b[9]), e);
        let u = mul(
            &mb,
            &(u2 + mb6 * b[7] + mb4 * b[5] + mb2 * b[3] + self.ident * b[1]),
            e,
        );
        let v2 = mul(&mb6, &(mb6 * b[12] + mb4 * b[10] + mb2 * b[8]), e);
        let v = v2 + mb6 * b[6] + mb4 * b[4] + mb2 * b[2] + self.ident * b[0];
        (u, v)
    }
}

fn solve_p_q<const K: usize>(u: SMatrix<f64, K, K>, v: SMatrix<f64, K, K>) -> SMatrix<f64, K, K>
where
    Const<K>: DimMin<Const<K>, Output = Const<K>>,
{
    let p = u + v;
    let q = v - u;
    // nalgebra's `solve_p_q` unwraps the same solve
    q.lu().solve(&p).expect("Pade denominator is invertible")
}

/// `exp(a)` with the bits of `DMatrix::exp` of the same matrix, or None where the dynamic
/// product's kernel is not one this module reproduces (see the module doc) or `K <= 5`
/// (nalgebra's own product loops, not dgemm).
pub fn exp<const K: usize>(a: &SMatrix<f64, K, K>) -> Option<SMatrix<f64, K, K>>
where
    Const<K>: DimMin<Const<K>, Output = Const<K>>,
{
    // nalgebra multiplies matrices of at most 5 rows or columns with its own (unfused) loops
    if K <= 5 {
        return None;
    }
    let e = epilogue()?;
    let mut h = Powers {
        e,
        ident: SMatrix::identity(),
        a: *a,
        a2: None,
        a4: None,
        a6: None,
        a8: None,
        a10: None,
    };
    let eta_1 = h.d4().max(h.d6());
    if eta_1 < 1.495_585_217_958_292e-2 && ell(&h.a, 3) == 0 {
        let (u, v) = h.pade(&[120.0, 60.0, 12.0, 1.0]);
        return Some(solve_p_q(u, v));
    }
    let eta_2 = h.d4().max(h.d6());
    if eta_2 < 2.539_398_330_063_23e-1 && ell(&h.a, 5) == 0 {
        let (u, v) = h.pade(&[30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0]);
        return Some(solve_p_q(u, v));
    }
    let eta_3 = h.d6().max(h.d8());
    if eta_3 < 9.504_178_996_162_932e-1 && ell(&h.a, 7) == 0 {
        let (u, v) = h.pade(&[
            17_297_280.0,
            8_648_640.0,
            1_995_840.0,
            277_200.0,
            25_200.0,
            1_512.0,
            56.0,
            1.0,
        ]);
        return Some(solve_p_q(u, v));
    }
    if eta_3 < 2.097_847_961_257_068e0 && ell(&h.a, 9) == 0 {
        let (u, v) = h.pade(&[
            17_643_225_600.0,
            8_821_612_800.0,
            2_075_673_600.0,
            302_702_400.0,
            30_270_240.0,
            2_162_160.0,
            110_880.0,
            3_960.0,
            90.0,
            1.0,
        ]);
        return Some(solve_p_q(u, v));
    }
    let eta_4 = h.d8().max(h.d10());
    let eta_5 = eta_3.min(eta_4);
    let theta_13 = 4.25;
    let mut s = if eta_5 == 0.0 {
        0
    } else {
        let l2 = (eta_5 / theta_13).log2().ceil();
        if l2 < 0.0 { 0 } else { l2 as u64 }
    };
    s += ell(&(h.a * 2.0_f64.powf(-(s as f64))), 13);
    let (u, v) = h.pade13_scaled(s);
    let mut x = solve_p_q(u, v);
    for _ in 0..s {
        x = mul(&x, &x, e);
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;
    use rand::{Rng, SeedableRng};

    fn dynamic<const K: usize>(a: &SMatrix<f64, K, K>) -> DMatrix<f64> {
        DMatrix::from_column_slice(K, K, a.as_slice())
    }

    fn same_bits<const K: usize>(a: &SMatrix<f64, K, K>, b: &DMatrix<f64>) -> bool {
        a.iter()
            .zip(b.iter())
            .all(|(x, y)| x.to_bits() == y.to_bits())
    }

    fn random<const K: usize>(rng: &mut impl Rng, scale: f64) -> SMatrix<f64, K, K> {
        SMatrix::<f64, K, K>::from_fn(|_, _| {
            if rng.random_bool(0.3) {
                0.0
            } else {
                scale * rng.random_range(-1.0..1.0)
            }
        })
    }

    /// The product is nalgebra's `DMatrix` product (matrixmultiply's dgemm) bit for bit,
    /// including a -0 from an underflow (kept or not as the kernel's epilogue does).
    #[test]
    fn product_has_the_bits_of_the_dynamic_product() {
        let Some(e) = epilogue() else {
            eprintln!("no FMA kernel here: the dynamic path is used");
            return;
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(14);
        for k in 0..500 {
            let scale = 10f64.powi(k % 9 - 4);
            let (x, y) = (random::<8>(&mut rng, scale), random::<8>(&mut rng, 1.0));
            let c = mul(&x, &y, e);
            assert!(same_bits(&c, &(dynamic(&x) * dynamic(&y))), "case {k}");
        }
        // an entry whose chain underflows to -0 and stays there
        let mut x = SMatrix::<f64, 8, 8>::from_element(-0.0);
        let mut y = SMatrix::<f64, 8, 8>::from_element(0.0);
        x[(0, 0)] = -1e-200;
        y[(0, 0)] = 1e-200;
        let c = mul(&x, &y, e);
        assert!(same_bits(&c, &(dynamic(&x) * dynamic(&y))));
    }

    /// The exponential is `DMatrix::exp` bit for bit over every Pade degree and scaling
    /// (random matrices from 1e-4 to 1e3 in norm).
    #[test]
    fn exponential_has_the_bits_of_the_dynamic_exponential() {
        if epilogue().is_none() {
            assert!(exp(&SMatrix::<f64, 8, 8>::identity()).is_none());
            return;
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1414);
        let mut static_differs = 0;
        for k in 0..400 {
            let scale = 10f64.powf(-4.0 + 7.0 * (k as f64) / 400.0);
            let a = random::<8>(&mut rng, scale);
            let e = exp(&a).expect("FMA kernel");
            let reference = dynamic(&a).exp();
            assert!(same_bits(&e, &reference), "case {k}, scale {scale:e}");
            // nalgebra's own fixed-size exponential (unfused products) is not the same bits
            static_differs += usize::from(!same_bits(&a.exp(), &reference));
            let b = random::<6>(&mut rng, scale);
            assert!(same_bits(&exp(&b).unwrap(), &dynamic(&b).exp()), "6x6 {k}");
        }
        eprintln!("nalgebra's fixed-size exponential differs on {static_differs} of 400");
        assert!(static_differs > 100, "{static_differs} of 400");
        assert_eq!(
            exp(&SMatrix::<f64, 8, 8>::zeros()),
            Some(SMatrix::identity())
        );
        assert!(exp(&SMatrix::<f64, 5, 5>::zeros()).is_none());
    }
}
