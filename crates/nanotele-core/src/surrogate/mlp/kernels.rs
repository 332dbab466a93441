//! The numeric kernels: `tansig`, the general forward and backward passes (any depth), the
//! packed single-hidden-layer pass, and the batched evaluation of the trainer.
//!
//! Every kernel fixes its summation order ([`LANES`] partial sums, added up pairwise), so the
//! general path, the packed path and the batch give the same bits. The hot entry points are
//! compiled several times by [`multiversion`] (AVX-512F, AVX2, and the portable baseline) and
//! dispatched on the CPU's features at run time. No build uses FMA and Rust does not contract
//! `a * b + c`, so every build rounds every operation as the portable code does: the builds
//! differ in speed only, never in the bits.
//!
//! The evaluation of one network (`single_layer_value`, `single_layer_gradient`, used by
//! `Mlp::eval` and `Mlp::eval_with_input_gradient`) has, on CPUs with AVX-512F, its own kernel
//! in intrinsics (module `avx512`, one register per block of 8 neurons and per partial-sum
//! array), the same IEEE operations in the same order as the portable code: the same bits
//! again. With 2 inputs and 10 neurons the evaluation with the input gradient takes 46 ns
//! against 69 ns for the auto-vectorised kernel (`cargo bench --bench surrogate -- eval`).
//! `tansig` itself is unchanged (absolute error below 4e-16): what is left is about 30 ns
//! fixed (one neuron: one block's chain of exp reduction, degree-13 polynomial, division and
//! partial sums, and the call around it) plus about 14 ns per further block of 8 neurons
//! (`docs/model.md`, "Speed of the stability machinery").
//!
//! On CPUs with AVX2 and without AVX-512F (most desktops) the same evaluation has kernels in
//! AVX2 intrinsics (module `avx2`, without FMA), again the portable code's operations in its
//! order: the same bits. For 1 or 2 inputs and 1 to 32 neurons, `single_layer_small`: all
//! neurons at once in `ceil(h / 4)` 4-lane registers, the registers of padding neurons only
//! left out (exact for finite normalised inputs; others take the block kernel), the sums
//! reduced in registers, nothing through memory on the way; otherwise `single_layer_avx2`, two
//! 4-lane registers per block of 8 neurons, two blocks side by side from 9 neurons on. On an
//! AMD EPYC (Zen 3 class, 2 cores shared with other builds), 2 inputs, same-run medians: with
//! the input gradient 29 / 43 / 54 ns for 1 / 10 / 20 neurons against 42 / 58 / 81 ns for the
//! block kernel and 55 / 88 / 122 ns for the auto-vectorised build; without it 22 / 32 / 45
//! ns. What bounds it now: `tansig`'s chain (about 57 cycles) and the chain around it (about
//! 55), the latency of these operations in this order; the 30 ns aim is not reached with 10
//! neurons (`docs/model.md`, which also has the prototype with a rational `tanh`, other bits,
//! not the default). The trainer's forward pass
//! ([`super::batch::forward_rows`]) has an AVX2 kernel too (`forward_rows_avx2`: two neurons
//! of 8 samples each, 16 lanes, at a time), 2.0 ns per sample-neuron against 2.9 ns.

use multiversion::multiversion;

use super::layout::{LANES, Layout, pack};
use super::{InputGradient, MAX_HIDDEN_NEURONS, MAX_INPUTS};
use crate::surrogate::norm::{MinMaxScaler, Normaliser};

/// MATLAB's `tansig`, `2 / (1 + exp(-2 n)) - 1`, which is `tanh(n)`.
///
/// Written without branches or library calls so that the loops over neurons vectorise: it
/// is `(1 - e) / (1 + e)` with `e = exp(-2 |n|)` from a degree-13 Taylor polynomial after
/// reduction by powers of 2, summed by Estrin's scheme. Absolute error is below 4e-16 on the
/// whole line (relative error near 0 is larger, which does not matter to a sum of activations). `tansig(NaN)` is NaN.
#[inline(always)]
pub fn tansig(n: f64) -> f64 {
    // Round-to-nearest magic: 1.5 * 2^52.
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    const LN2_HI: f64 = 6.931_471_803_691_238e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    let a = n.abs();
    // tanh(20) rounds to 1; clamping keeps 2^k normal (NaN passes through the comparison).
    let a = if a > 20.0 { 20.0 } else { a };
    let y = -2.0 * a;
    let s = y * std::f64::consts::LOG2_E + MAGIC;
    let k = s - MAGIC;
    let r = (y - k * LN2_HI) - k * LN2_LO;
    // exp(r), |r| <= ln2 / 2: Taylor polynomial of degree 13 (truncation < 5e-18), summed by
    // Estrin's scheme (a shallow dependency tree rather than Horner's chain).
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let q0 = 1.0 + r;
    let q1 = 1.0 / 2.0 + r * (1.0 / 6.0);
    let q2 = 1.0 / 24.0 + r * (1.0 / 120.0);
    let q3 = 1.0 / 720.0 + r * (1.0 / 5_040.0);
    let q4 = 1.0 / 40_320.0 + r * (1.0 / 362_880.0);
    let q5 = 1.0 / 3_628_800.0 + r * (1.0 / 39_916_800.0);
    let q6 = 1.0 / 479_001_600.0 + r * (1.0 / 6_227_020_800.0);
    let s0 = q0 + r2 * q1;
    let s1 = q2 + r2 * q3;
    let s2 = q4 + r2 * q5;
    let t0 = s0 + r4 * s1;
    let t1 = s2 + r4 * q6;
    let p = t0 + r8 * t1;
    // 2^k from the low bits of s (k in [-58, 0]).
    let two_k = f64::from_bits(s.to_bits().wrapping_add(1023) << 52);
    let e = p * two_k;
    ((1.0 - e) / (1.0 + e)).copysign(n)
}

/// psi(x) (and with `GRAD` d psi / dx) from a pass in normalised units: `x` normalised,
/// `pass(n, u)` on the `n` normalised inputs, its output and input gradient scaled back. Shared
/// by the AVX2 and AVX-512 evaluations (inlined into each, the closure defined inside their
/// `target_feature` functions, so each compiles it with its own features: the same operations
/// as the portable [`single_layer`], the same bits).
#[inline(always)]
fn scaled<const GRAD: bool, const N: usize>(
    input_norm: &Normaliser,
    output_norm: &MinMaxScaler,
    x: &[f64],
    pass: impl FnOnce(usize, &[f64; N]) -> (f64, [f64; N]),
) -> (f64, [f64; N]) {
    let n = if N < MAX_INPUTS { N } else { x.len() };
    let mut u = [0.0; N];
    for ((ui, &xi), c) in u.iter_mut().zip(&x[..n]).zip(input_norm.columns()) {
        *ui = c.forward(xi);
    }
    let (y, g) = pass(n, &u);
    let mut grad = [0.0; N];
    if GRAD {
        let out_slope = output_norm.inverse_slope();
        for ((gp, gn), c) in grad.iter_mut().zip(&g).zip(input_norm.columns()) {
            *gp = gn * (out_slope * c.forward_slope());
        }
    }
    (output_norm.inverse(y), grad)
}

/// Dot product with a fixed summation order: `LANES` partial sums (element `j` goes to
/// partial sum `j % LANES`), added up in index order. The single-layer fast path sums the
/// same way, so every evaluation path gives the same bits.
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; LANES];
    let mut ca = a.chunks_exact(LANES);
    let mut cb = b.chunks_exact(LANES);
    for (x, y) in (&mut ca).zip(&mut cb) {
        for k in 0..LANES {
            acc[k] += x[k] * y[k];
        }
    }
    for (k, (x, y)) in ca.remainder().iter().zip(cb.remainder()).enumerate() {
        acc[k] += x * y;
    }
    reduce(&acc)
}

#[inline(always)]
fn reduce(acc: &[f64; LANES]) -> f64 {
    ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))
}

/// Stack memory for the general forward and backward passes.
pub(crate) struct Workspace {
    pub(super) acts: [f64; MAX_HIDDEN_NEURONS],
    delta: [f64; MAX_HIDDEN_NEURONS],
    delta_prev: [f64; MAX_HIDDEN_NEURONS],
}

impl Workspace {
    pub(crate) fn new() -> Self {
        Self {
            acts: [0.0; MAX_HIDDEN_NEURONS],
            delta: [0.0; MAX_HIDDEN_NEURONS],
            delta_prev: [0.0; MAX_HIDDEN_NEURONS],
        }
    }
}

/// Forward pass in normalised units; the hidden activations are left in `acts`, layer after
/// layer. Returns the normalised output.
#[inline(always)]
pub(super) fn forward(layout: &Layout, params: &[f64], u: &[f64], acts: &mut [f64]) -> f64 {
    let mut start = 0; // start of the previous layer's activations in `acts`
    let mut a_off = 0;
    let mut fan_in = layout.n_inputs;
    for (l, &w) in layout.hidden.iter().enumerate() {
        let p = layout.offsets[l];
        let weights = &params[p..p + w * fan_in];
        let bias = &params[p + w * fan_in..p + w * fan_in + w];
        let (done, rest) = acts.split_at_mut(a_off);
        let input: &[f64] = if l == 0 { u } else { &done[start..] };
        let cur = &mut rest[..w];
        cur.copy_from_slice(bias);
        for (i, &x) in input.iter().enumerate() {
            for (c, &wt) in cur.iter_mut().zip(&weights[i * w..(i + 1) * w]) {
                *c += wt * x;
            }
        }
        for c in cur.iter_mut() {
            *c = tansig(*c);
        }
        start = a_off;
        a_off += w;
        fan_in = w;
    }
    let p = layout.output_offset();
    params[p + fan_in] + dot(&params[p..p + fan_in], &acts[start..a_off])
}

/// Backward pass after [`forward`]: if `grad` is given, fills it with d out / d params; if
/// `input_grad` is given, fills it with d out / d u (normalised units).
#[inline(always)]
pub(super) fn backward(
    layout: &Layout,
    params: &[f64],
    u: &[f64],
    ws: &mut Workspace,
    mut grad: Option<&mut [f64]>,
    input_grad: Option<&mut [f64]>,
) {
    let n_layers = layout.hidden.len();
    let total: usize = layout.hidden.iter().sum();
    let last_w = layout.hidden[n_layers - 1];
    let last_start = total - last_w;
    let po = layout.output_offset();
    if let Some(g) = grad.as_deref_mut() {
        g[po..po + last_w].copy_from_slice(&ws.acts[last_start..total]);
        g[po + last_w] = 1.0;
    }
    let Workspace {
        acts,
        delta,
        delta_prev,
    } = ws;
    let (mut delta, mut delta_prev) = (delta, delta_prev);
    for j in 0..last_w {
        let a = acts[last_start + j];
        delta[j] = params[po + j] * (1.0 - a * a);
    }
    let mut end = total;
    for l in (0..n_layers).rev() {
        let w = layout.hidden[l];
        let start = end - w;
        let fan_in = if l == 0 {
            layout.n_inputs
        } else {
            layout.hidden[l - 1]
        };
        let p = layout.offsets[l];
        let input: &[f64] = if l == 0 {
            u
        } else {
            &acts[start - fan_in..start]
        };
        let d = &delta[..w];
        if let Some(g) = grad.as_deref_mut() {
            for (i, &x) in input.iter().enumerate() {
                for (gij, &dj) in g[p + i * w..p + (i + 1) * w].iter_mut().zip(d) {
                    *gij = dj * x;
                }
            }
            g[p + w * fan_in..p + w * fan_in + w].copy_from_slice(d);
        }
        if l > 0 {
            for (i, &x) in input.iter().enumerate() {
                delta_prev[i] = dot(&params[p + i * w..p + (i + 1) * w], d) * (1.0 - x * x);
            }
            std::mem::swap(&mut delta, &mut delta_prev);
        } else if let Some(ig) = input_grad {
            for (i, gi) in ig.iter_mut().enumerate() {
                *gi = dot(&params[p + i * w..p + (i + 1) * w], d);
            }
            return;
        }
        end = start;
    }
}

/// One hidden layer from packed parameters (see [`pack`]), neurons `LANES` at a time,
/// in normalised units; `n <= N` inputs in `u`. Returns the output and, if `IN_GRAD`,
/// d out / d u; fills `param_grad` (flat parameter layout, `h` hidden neurons) if given.
/// Same operations in the same order as [`forward`] and [`backward`], so the results are
/// bitwise equal to the general path (padding neurons only add exact zeros).
#[inline(always)]
fn packed_pass<const IN_GRAD: bool, const N: usize>(
    packed: &[f64],
    n: usize,
    u: &[f64; N],
    mut param_grad: Option<(&mut [f64], usize)>,
) -> (f64, [f64; N]) {
    let stride = (n + 2) * LANES;
    let (blocks, b_out) = packed.split_at(packed.len() - 1);
    let mut acc = [0.0; LANES];
    let mut gacc = [[0.0; LANES]; N];
    for (b, blk) in blocks.chunks_exact(stride).enumerate() {
        let (w_in, rest) = blk.split_at(n * LANES);
        let (bias, w_out) = rest.split_at(LANES);
        let mut a = [0.0; LANES];
        a.copy_from_slice(bias);
        for (wi, &ui) in w_in.chunks_exact(LANES).zip(&u[..n]) {
            for k in 0..LANES {
                a[k] += wi[k] * ui;
            }
        }
        for ak in a.iter_mut() {
            *ak = tansig(*ak);
        }
        for k in 0..LANES {
            acc[k] += w_out[k] * a[k];
        }
        if IN_GRAD || param_grad.is_some() {
            let mut d = [0.0; LANES];
            for k in 0..LANES {
                d[k] = w_out[k] * (1.0 - a[k] * a[k]);
            }
            if IN_GRAD {
                for (gi, wi) in gacc[..n].iter_mut().zip(w_in.chunks_exact(LANES)) {
                    for k in 0..LANES {
                        gi[k] += wi[k] * d[k];
                    }
                }
            }
            if let Some((g, h)) = param_grad.as_mut() {
                let h = *h;
                let j0 = b * LANES;
                let len = LANES.min(h - j0);
                for (i, &ui) in u[..n].iter().enumerate() {
                    for (gk, dk) in g[i * h + j0..i * h + j0 + len].iter_mut().zip(&d) {
                        *gk = dk * ui;
                    }
                }
                g[n * h + j0..n * h + j0 + len].copy_from_slice(&d[..len]);
                g[n * h + h + j0..n * h + h + j0 + len].copy_from_slice(&a[..len]);
            }
        }
    }
    if let Some((g, h)) = param_grad {
        g[n * h + 2 * h] = 1.0;
    }
    let mut grad = [0.0; N];
    if IN_GRAD {
        for (g, ga) in grad.iter_mut().zip(&gacc) {
            *g = reduce(ga);
        }
    }
    (b_out[0] + reduce(&acc), grad)
}

/// The single-hidden-layer pass in AVX-512F intrinsics, one 8-lane register per block of
/// neurons and per partial-sum array.
///
/// Why: the portable [`packed_pass`] with the input gradient is compiled badly by LLVM's
/// vectoriser, which pairs the inputs (the rows of the gradient's partial sums) instead of
/// the lanes and then moves every lane of `1 - a^2` through scalar registers (for 2 inputs
/// and 10 neurons: 71 ns, of which ~35 ns for that shuffling). Here every operation of
/// [`tansig`], of the sums and of the gradient is the same IEEE operation on the same
/// operands in the same order as the portable code (no FMA, min as the portable clamp,
/// copysign by bit masks, the partial sums reduced by [`reduce`]): the results are the same
/// bits (tests `avx512_pass_equals_portable_bitwise`, and `fast_path_equals_general_path_bitwise`
/// in `mlp`).
#[cfg(target_arch = "x86_64")]
#[rustversion::since(1.89)]
// compiled only from 1.89 on (the attribute above), so the workspace's MSRV of 1.85 holds
#[allow(clippy::incompatible_msrv)]
mod avx512 {
    use super::{LANES, MAX_INPUTS, MinMaxScaler, Normaliser, reduce};
    use std::arch::x86_64::*;

    /// 8 values from a slice of at least 8.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn load(s: &[f64]) -> __m512d {
        let s: &[f64; LANES] = s[..LANES].try_into().expect("8 lanes");
        // SAFETY: `s` holds 8 f64 (an unaligned load reads exactly those 64 bytes).
        unsafe { _mm512_loadu_pd(s.as_ptr()) }
    }

    #[inline]
    #[target_feature(enable = "avx512f")]
    fn store(v: __m512d) -> [f64; LANES] {
        let mut out = [0.0; LANES];
        // SAFETY: `out` holds 8 f64 (an unaligned store writes exactly those 64 bytes).
        unsafe { _mm512_storeu_pd(out.as_mut_ptr(), v) };
        out
    }

    #[inline]
    #[target_feature(enable = "avx512f")]
    fn add(a: __m512d, b: __m512d) -> __m512d {
        _mm512_add_pd(a, b)
    }

    #[inline]
    #[target_feature(enable = "avx512f")]
    fn sub(a: __m512d, b: __m512d) -> __m512d {
        _mm512_sub_pd(a, b)
    }

    #[inline]
    #[target_feature(enable = "avx512f")]
    fn mul(a: __m512d, b: __m512d) -> __m512d {
        _mm512_mul_pd(a, b)
    }

    /// `c0 + r c1`.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn lin(r: __m512d, c0: f64, c1: f64) -> __m512d {
        _mm512_add_pd(_mm512_set1_pd(c0), _mm512_mul_pd(r, _mm512_set1_pd(c1)))
    }

    /// [`tansig8`] on an array (for the tests).
    ///
    /// # Safety
    /// The CPU must have AVX-512F.
    #[cfg(test)]
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn tansig_lanes(x: &[f64; LANES]) -> [f64; LANES] {
        store(tansig8(load(x)))
    }

    /// [`super::tansig`] on 8 lanes, operation for operation.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn tansig8(n: __m512d) -> __m512d {
        const MAGIC: f64 = 6_755_399_441_055_744.0;
        const LN2_HI: f64 = 6.931_471_803_691_238e-1;
        const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
        let a = _mm512_abs_pd(n);
        // `if a > 20 { 20 } else { a }`: min(20, a) is a unless 20 < a (NaN gives a)
        let a = _mm512_min_pd(_mm512_set1_pd(20.0), a);
        let y = _mm512_mul_pd(_mm512_set1_pd(-2.0), a);
        let s = _mm512_add_pd(
            _mm512_mul_pd(y, _mm512_set1_pd(std::f64::consts::LOG2_E)),
            _mm512_set1_pd(MAGIC),
        );
        let k = _mm512_sub_pd(s, _mm512_set1_pd(MAGIC));
        let r = _mm512_sub_pd(
            _mm512_sub_pd(y, _mm512_mul_pd(k, _mm512_set1_pd(LN2_HI))),
            _mm512_mul_pd(k, _mm512_set1_pd(LN2_LO)),
        );
        let r2 = mul(r, r);
        let r4 = mul(r2, r2);
        let r8 = mul(r4, r4);
        let q0 = add(_mm512_set1_pd(1.0), r);
        let q1 = lin(r, 1.0 / 2.0, 1.0 / 6.0);
        let q2 = lin(r, 1.0 / 24.0, 1.0 / 120.0);
        let q3 = lin(r, 1.0 / 720.0, 1.0 / 5_040.0);
        let q4 = lin(r, 1.0 / 40_320.0, 1.0 / 362_880.0);
        let q5 = lin(r, 1.0 / 3_628_800.0, 1.0 / 39_916_800.0);
        let q6 = lin(r, 1.0 / 479_001_600.0, 1.0 / 6_227_020_800.0);
        let s0 = add(q0, mul(r2, q1));
        let s1 = add(q2, mul(r2, q3));
        let s2 = add(q4, mul(r2, q5));
        let t0 = add(s0, mul(r4, s1));
        let t1 = add(s2, mul(r4, q6));
        let p = add(t0, mul(r8, t1));
        let bits = _mm512_add_epi64(_mm512_castpd_si512(s), _mm512_set1_epi64(1023));
        let two_k = _mm512_castsi512_pd(_mm512_slli_epi64::<52>(bits));
        let e = mul(p, two_k);
        let one = _mm512_set1_pd(1.0);
        let t = _mm512_div_pd(sub(one, e), add(one, e));
        // copysign(t, n): the magnitude bits of t, the sign bit of n
        let sign = _mm512_set1_epi64(i64::MIN);
        _mm512_castsi512_pd(_mm512_or_si512(
            _mm512_andnot_si512(sign, _mm512_castpd_si512(t)),
            _mm512_and_si512(sign, _mm512_castpd_si512(n)),
        ))
    }

    /// [`single_layer_avx512`] if the CPU has AVX-512F, else None.
    #[inline(always)]
    pub(super) fn single_layer<const GRAD: bool, const N: usize>(
        packed: &[f64],
        input_norm: &Normaliser,
        output_norm: &MinMaxScaler,
        x: &[f64],
    ) -> Option<(f64, [f64; N])> {
        if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F (checked on the line above).
            Some(unsafe { single_layer_avx512::<GRAD, N>(packed, input_norm, output_norm, x) })
        } else {
            None
        }
    }

    /// [`super::single_layer`] with [`packed_pass`], operation for operation.
    ///
    /// # Safety
    /// The CPU must have AVX-512F.
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn single_layer_avx512<const GRAD: bool, const N: usize>(
        packed: &[f64],
        input_norm: &Normaliser,
        output_norm: &MinMaxScaler,
        x: &[f64],
    ) -> (f64, [f64; N]) {
        super::scaled::<GRAD, N>(input_norm, output_norm, x, |n, u| {
            packed_pass::<GRAD, N>(packed, n, u)
        })
    }

    /// [`super::packed_pass`] without the parameter gradient.
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn packed_pass<const IN_GRAD: bool, const N: usize>(
        packed: &[f64],
        n: usize,
        u: &[f64; N],
    ) -> (f64, [f64; N]) {
        let n = if N < MAX_INPUTS { N } else { n };
        let stride = (n + 2) * LANES;
        let (blocks, b_out) = packed.split_at(packed.len() - 1);
        let mut ub = [_mm512_setzero_pd(); N];
        for (b, &x) in ub.iter_mut().zip(u) {
            *b = _mm512_set1_pd(x);
        }
        let mut acc = _mm512_setzero_pd();
        let mut gacc = [_mm512_setzero_pd(); N];
        let one = _mm512_set1_pd(1.0);
        for blk in blocks.chunks_exact(stride) {
            let mut a = load(&blk[n * LANES..]);
            for (i, ui) in ub.iter().enumerate().take(n) {
                a = _mm512_add_pd(a, _mm512_mul_pd(load(&blk[i * LANES..]), *ui));
            }
            let a = tansig8(a);
            let w_out = load(&blk[(n + 1) * LANES..]);
            acc = _mm512_add_pd(acc, _mm512_mul_pd(w_out, a));
            if IN_GRAD {
                let d = _mm512_mul_pd(w_out, _mm512_sub_pd(one, _mm512_mul_pd(a, a)));
                for (i, g) in gacc.iter_mut().enumerate().take(n) {
                    *g = _mm512_add_pd(*g, _mm512_mul_pd(load(&blk[i * LANES..]), d));
                }
            }
        }
        let mut grad = [0.0; N];
        if IN_GRAD {
            for (g, ga) in grad.iter_mut().zip(&gacc).take(n) {
                *g = reduce(&store(*ga));
            }
        }
        (b_out[0] + reduce(&store(acc)), grad)
    }
}

/// Without AVX-512F intrinsics (another CPU architecture, or Rust before 1.89): never.
#[rustversion::attr(since(1.89), cfg(not(target_arch = "x86_64")))]
mod avx512 {
    use super::{MinMaxScaler, Normaliser};

    #[inline(always)]
    pub(super) fn single_layer<const GRAD: bool, const N: usize>(
        _packed: &[f64],
        _input_norm: &Normaliser,
        _output_norm: &MinMaxScaler,
        _x: &[f64],
    ) -> Option<(f64, [f64; N])> {
        None
    }
}

/// The single-hidden-layer pass in AVX2 intrinsics (without FMA), for CPUs without AVX-512F:
/// each block of 8 neurons and each partial-sum array is two 4-lane registers (lanes 0-3 and
/// 4-7), every operation done on both halves.
///
/// Why: on AVX2 the portable [`packed_pass`] with the input gradient is compiled as badly as on
/// AVX-512F (the inputs paired instead of the lanes, `1 - a^2` through scalar registers). Here,
/// as in module `avx512`, every operation of [`tansig`], of the sums and of the gradient is the
/// same IEEE operation on the same operands in the same order as the portable code (no FMA
/// even though the CPUs with AVX2 have it, min as the portable clamp, abs and copysign by bit
/// masks, the partial sums reduced by [`reduce`]): the same bits (tests
/// `avx2_tansig_equals_portable_bitwise`, `avx2_pass_equals_portable_bitwise`).
#[cfg(target_arch = "x86_64")]
#[rustversion::since(1.87)]
// compiled only from 1.87 on (safe intrinsics in `target_feature` functions), so the
// workspace's MSRV of 1.85 holds
#[allow(clippy::incompatible_msrv)]
mod avx2 {
    use super::super::InputGradient;
    use super::super::batch::{GROUP, padded};
    use super::{LANES, Layout, MAX_INPUTS, MinMaxScaler, Normaliser, reduce};
    use std::arch::x86_64::*;

    /// `4 M` lanes in `M` AVX registers (lanes 0-3, 4-7, ...); [`V`] is 8 lanes.
    #[derive(Clone, Copy)]
    struct W<const M: usize>([__m256d; M]);

    /// 8 lanes as two AVX registers: lanes 0-3, lanes 4-7.
    type V = W<2>;

    /// `f` on every register.
    #[inline(always)]
    fn map<const M: usize>(a: W<M>, f: impl Fn(__m256d) -> __m256d) -> W<M> {
        let mut out = a;
        for r in out.0.iter_mut() {
            *r = f(*r);
        }
        out
    }

    /// `f` on the registers of `a` and `b` pair by pair.
    #[inline(always)]
    fn zip<const M: usize>(a: W<M>, b: W<M>, f: impl Fn(__m256d, __m256d) -> __m256d) -> W<M> {
        let mut out = a;
        for (r, &y) in out.0.iter_mut().zip(&b.0) {
            *r = f(*r, y);
        }
        out
    }

    /// 8 values from a slice of at least 8.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn load(s: &[f64]) -> V {
        let s: &[f64; LANES] = s[..LANES].try_into().expect("8 lanes");
        // SAFETY: `s` holds 8 f64; each unaligned load reads 4 of them (32 bytes), the second
        // from the fifth on.
        unsafe {
            W([
                _mm256_loadu_pd(s.as_ptr()),
                _mm256_loadu_pd(s.as_ptr().add(4)),
            ])
        }
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    fn store(v: V) -> [f64; LANES] {
        let mut out = [0.0; LANES];
        // SAFETY: `out` holds 8 f64; each unaligned store writes 4 of them (32 bytes).
        unsafe {
            _mm256_storeu_pd(out.as_mut_ptr(), v.0[0]);
            _mm256_storeu_pd(out.as_mut_ptr().add(4), v.0[1]);
        }
        out
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    fn splat<const M: usize>(x: f64) -> W<M> {
        W([_mm256_set1_pd(x); M])
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    fn zero<const M: usize>() -> W<M> {
        W([_mm256_setzero_pd(); M])
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    fn add<const M: usize>(a: W<M>, b: W<M>) -> W<M> {
        // (closures inherit the enclosing function's target features)
        zip(a, b, |x, y| _mm256_add_pd(x, y))
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    fn sub<const M: usize>(a: W<M>, b: W<M>) -> W<M> {
        zip(a, b, |x, y| _mm256_sub_pd(x, y))
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    fn mul<const M: usize>(a: W<M>, b: W<M>) -> W<M> {
        zip(a, b, |x, y| _mm256_mul_pd(x, y))
    }

    /// [`tansig`] on an array (for the tests).
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[cfg(test)]
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn tansig_lanes(x: &[f64; LANES]) -> [f64; LANES] {
        // SAFETY: the CPU has AVX2 (the contract of this function).
        store(unsafe { tansig(load(x)) })
    }

    /// [`tansig_k`] with `k` by rounding on an array (for the tests).
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[cfg(test)]
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn tansig_round_lanes(x: &[f64; LANES]) -> [f64; LANES] {
        // SAFETY: the CPU has AVX2 (the contract of this function).
        store(unsafe { tansig_k::<2, true>(load(x)) })
    }

    /// `c0 + r c1`.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn lin<const M: usize>(r: W<M>, c0: f64, c1: f64) -> W<M> {
        add(splat(c0), mul(r, splat(c1)))
    }

    /// The bits of `a` where `mask` has none, or'ed with the bits of `b` where it has them.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn select_bits<const M: usize>(mask: __m256d, a: W<M>, b: W<M>) -> W<M> {
        zip(a, b, |x, y| {
            _mm256_or_pd(_mm256_andnot_pd(mask, x), _mm256_and_pd(mask, y))
        })
    }

    /// [`super::tansig`] on `4 M` lanes, operation for operation (the registers step by step,
    /// so that their chains interleave).
    ///
    /// Always inlined (which a `target_feature` function cannot be; LLVM did not inline the
    /// 16-lane one at its four calls in the trainer's kernel, and the call cost 20 %): the
    /// intrinsics' helpers are inlined once it sits in its caller.
    ///
    /// # Safety
    /// The CPU must have AVX2 (every caller has the feature enabled).
    #[inline(always)]
    unsafe fn tansig<const M: usize>(n: W<M>) -> W<M> {
        // SAFETY: the CPU has AVX2 (the contract of this function).
        unsafe { tansig_k::<M, false>(n) }
    }

    /// [`tansig`] with `k` by rounding if `ROUND` (below): the same bits, one step less in the
    /// chain. Used by the single evaluation ([`single_layer_small`]), whose time is its chain;
    /// not by the trainer's kernel, which is bound by throughput and measured slower with it
    /// (`forward_rows_2048_rows`, 39-62 us against 39-56 us, noisy).
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[inline(always)]
    unsafe fn tansig_k<const M: usize, const ROUND: bool>(n: W<M>) -> W<M> {
        // SAFETY: the CPU has AVX2 (the contract of this function), which the helpers and
        // intrinsics below need.
        unsafe {
            const MAGIC: f64 = 6_755_399_441_055_744.0;
            const LN2_HI: f64 = 6.931_471_803_691_238e-1;
            const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
            let sign = _mm256_set1_pd(-0.0);
            // |n|: the bits of n without the sign bit
            let a = select_bits(sign, n, zero());
            // `if a > 20 { 20 } else { a }`: min(20, a) is a unless 20 < a (NaN gives a)
            let twenty = _mm256_set1_pd(20.0);
            let a = map(a, |x| _mm256_min_pd(twenty, x));
            let y = mul(splat(-2.0), a);
            // `y * LOG2_E` as `a * (-2 LOG2_E)`: both are the rounded exact product -2 a LOG2_E
            // (the factor -2 is exact on either side), so the same bits, one multiplication less
            // in the dependency chain
            let t = mul(a, splat(-2.0 * std::f64::consts::LOG2_E));
            let s = add(t, splat(MAGIC));
            // with ROUND: `k = s - MAGIC` is `t` rounded to the nearest integer, ties to even (|t| < 58, so
            // adding 1.5 * 2^52 rounds at the units and the subtraction is exact): the rounding
            // instruction gives the same k in one step instead of two (s is still needed for
            // 2^k, off the chain). One exception, harmless: t = -0 (a = +0) gives k = -0 for
            // +0, so r = +0 for -0, and r only enters p through `1 + r` and products added to
            // non-zero constants: the same p, the same bits (test
            // `avx2_tansig_equals_portable_bitwise`, which has +-0 and subnormals).
            let k = if ROUND {
                map(t, |x| {
                    _mm256_round_pd::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(x)
                })
            } else {
                sub(s, splat(MAGIC))
            };
            let r = sub(sub(y, mul(k, splat(LN2_HI))), mul(k, splat(LN2_LO)));
            let r2 = mul(r, r);
            let r4 = mul(r2, r2);
            let r8 = mul(r4, r4);
            let q0 = add(splat(1.0), r);
            let q1 = lin(r, 1.0 / 2.0, 1.0 / 6.0);
            let q2 = lin(r, 1.0 / 24.0, 1.0 / 120.0);
            let q3 = lin(r, 1.0 / 720.0, 1.0 / 5_040.0);
            let q4 = lin(r, 1.0 / 40_320.0, 1.0 / 362_880.0);
            let q5 = lin(r, 1.0 / 3_628_800.0, 1.0 / 39_916_800.0);
            let q6 = lin(r, 1.0 / 479_001_600.0, 1.0 / 6_227_020_800.0);
            let s0 = add(q0, mul(r2, q1));
            let s1 = add(q2, mul(r2, q3));
            let s2 = add(q4, mul(r2, q5));
            let t0 = add(s0, mul(r4, s1));
            let t1 = add(s2, mul(r4, q6));
            let p = add(t0, mul(r8, t1));
            // 2^k: (bits of s + 1023) << 52, wrapping, as the portable code
            let two_k = map(s, |x| {
                let bits = _mm256_add_epi64(_mm256_castpd_si256(x), _mm256_set1_epi64x(1023));
                _mm256_castsi256_pd(_mm256_slli_epi64::<52>(bits))
            });
            let e = mul(p, two_k);
            let one = splat(1.0);
            let t = zip(sub(one, e), add(one, e), |x, y| _mm256_div_pd(x, y));
            // copysign(t, n): the magnitude bits of t, the sign bit of n
            select_bits(sign, t, n)
        }
    }

    /// [`super::super::batch::forward_rows`] by [`forward_rows_avx2`] if the CPU has AVX2 (and
    /// returns true), else false.
    #[inline(always)]
    pub(super) fn forward_rows(
        layout: &Layout,
        params: &[f64],
        inputs: &[f64],
        out: &mut [f64],
        keep: Option<&mut [f64]>,
    ) -> bool {
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked on the line above).
            unsafe { forward_rows_avx2(layout, params, inputs, out, keep) };
            true
        } else {
            false
        }
    }

    /// The trainer's forward pass (`batch::forward_n`, one hidden layer, sample-major: the 8
    /// samples of a group in the lanes), operation for operation.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn forward_rows_avx2(
        layout: &Layout,
        params: &[f64],
        inputs: &[f64],
        out: &mut [f64],
        keep: Option<&mut [f64]>,
    ) {
        match layout.n_inputs {
            1 => forward_rows_n::<1>(layout, params, inputs, out, keep),
            2 => forward_rows_n::<2>(layout, params, inputs, out, keep),
            _ => forward_rows_n::<MAX_INPUTS>(layout, params, inputs, out, keep),
        }
    }

    /// [`forward_rows_avx2`] for at most `N` inputs (exactly `N` if below [`MAX_INPUTS`]).
    #[target_feature(enable = "avx2")]
    #[inline]
    fn forward_rows_n<const N: usize>(
        layout: &Layout,
        params: &[f64],
        inputs: &[f64],
        out: &mut [f64],
        mut keep: Option<&mut [f64]>,
    ) {
        let n = if N < MAX_INPUTS { N } else { layout.n_inputs };
        assert!(layout.hidden.len() == 1 && n <= N && n == layout.n_inputs);
        let h = layout.hidden[0];
        let rows = out.len();
        let ld = padded(rows);
        assert!(inputs.len() >= rows * n && params.len() > n * h + 2 * h);
        let (w_in, rest) = params.split_at(n * h);
        let (bias, rest) = rest.split_at(h);
        let (w_out, b_out) = rest.split_at(h);
        let b_out = b_out[0];
        for g in 0..rows.div_ceil(GROUP) {
            let s0 = g * GROUP;
            let live = GROUP.min(rows - s0);
            // the inputs of the group, input-major; rows past the end are 0
            let mut u = [[0.0; GROUP]; N];
            for l in 0..live {
                let row = &inputs[(s0 + l) * n..(s0 + l + 1) * n];
                for (ui, &x) in u.iter_mut().zip(row) {
                    ui[l] = x;
                }
            }
            let mut uv: [V; N] = [zero(); N];
            for (v, ui) in uv.iter_mut().zip(&u).take(n) {
                *v = load(ui);
            }
            // acc[2 p] and acc[2 p + 1], the partial sums of the neurons j with j % 8 = 2 p
            // and 2 p + 1, in one value of 4 registers; indexed by constants only (with a
            // computed index they live on the stack, which measured 1.5 times slower)
            let mut acc: [W<4>; LANES / 2] = [zero(); LANES / 2];
            let mut keep_at = |j: usize, a: V| {
                if let Some(k) = keep.as_deref_mut() {
                    let dst: &mut [f64; GROUP] = (&mut k[j * ld + s0..j * ld + s0 + GROUP])
                        .try_into()
                        .expect("8 lanes");
                    *dst = store(a);
                }
            };
            // neurons j and j + 1 for even j (16 lanes, 4 registers: independent work for the
            // same step of `tansig`, its constants loaded once), into acc[(j % 8) / 2]; each
            // the operations of `forward_n` in its order. A macro over constant indices, not a
            // computed index or a closure (with those the sums lived on the stack, which
            // measured 1.3 to 1.6 times slower).
            let both = |v: &[f64], j: usize| {
                W([
                    _mm256_set1_pd(v[j]),
                    _mm256_set1_pd(v[j]),
                    _mm256_set1_pd(v[j + 1]),
                    _mm256_set1_pd(v[j + 1]),
                ])
            };
            let pairs = h / 2;
            for j0 in (0..2 * pairs).step_by(LANES) {
                macro_rules! pair {
                    ($p:literal) => {{
                        let j = j0 + 2 * $p;
                        if j + 1 < h {
                            let mut z = both(bias, j);
                            for (i, ui) in uv.iter().enumerate().take(n) {
                                let u4 = W([ui.0[0], ui.0[1], ui.0[0], ui.0[1]]);
                                z = add(z, mul(both(&w_in[i * h..], j), u4));
                            }
                            // SAFETY: the CPU has AVX2 (this function has the feature).
                            let a = unsafe { tansig(z) };
                            acc[$p] = add(acc[$p], mul(both(w_out, j), a));
                            keep_at(j, W([a.0[0], a.0[1]]));
                            keep_at(j + 1, W([a.0[2], a.0[3]]));
                        }
                    }};
                }
                pair!(0);
                pair!(1);
                pair!(2);
                pair!(3);
            }
            if h % 2 == 1 {
                // the last neuron alone, into the lower half of its partial sums
                let j = h - 1;
                let mut z: V = splat(bias[j]);
                for (i, ui) in uv.iter().enumerate().take(n) {
                    z = add(z, mul(splat(w_in[i * h + j]), *ui));
                }
                // SAFETY: the CPU has AVX2 (this function has the feature).
                let a = unsafe { tansig(z) };
                let c = mul(splat(w_out[j]), a);
                macro_rules! single {
                    ($p:literal) => {{
                        let lo = add(W([acc[$p].0[0], acc[$p].0[1]]), c);
                        acc[$p] = W([lo.0[0], lo.0[1], acc[$p].0[2], acc[$p].0[3]]);
                    }};
                }
                match (j % LANES) / 2 {
                    0 => single!(0),
                    1 => single!(1),
                    2 => single!(2),
                    _ => single!(3),
                }
                keep_at(j, a);
            }
            // `reduce` lane by lane, then the output bias
            let q: [V; LANES] = std::array::from_fn(|k| {
                W([acc[k / 2].0[(k % 2) * 2], acc[k / 2].0[(k % 2) * 2 + 1]])
            });
            let sum = add(
                add(add(q[0], q[1]), add(q[2], q[3])),
                add(add(q[4], q[5]), add(q[6], q[7])),
            );
            let y = store(add(splat(b_out), sum));
            out[s0..s0 + live].copy_from_slice(&y[..live]);
        }
    }

    /// [`single_layer_avx2`] if the CPU has AVX2, else None.
    #[inline(always)]
    pub(super) fn single_layer<const GRAD: bool, const N: usize>(
        packed: &[f64],
        input_norm: &Normaliser,
        output_norm: &MinMaxScaler,
        x: &[f64],
    ) -> Option<(f64, [f64; N])> {
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked on the line above).
            Some(unsafe { single_layer_avx2::<GRAD, N>(packed, input_norm, output_norm, x) })
        } else {
            None
        }
    }

    /// Whether [`value_small`] and [`gradient_small`] serve a network of `hidden` neurons in
    /// one hidden layer and `n` inputs on this CPU: 1 to 32 neurons, 1 or 2 inputs, AVX2 and
    /// not AVX-512F (which has its own kernel).
    #[inline(always)]
    pub(super) fn small_fits(hidden: usize, n: usize) -> bool {
        (1..=32).contains(&hidden)
            && (n == 1 || n == 2)
            && std::is_x86_feature_detected!("avx2")
            && !std::is_x86_feature_detected!("avx512f")
    }

    /// `$f::<N, R>(p, i, o, x)` for `n` inputs (1 or 2) and `r` registers (1 to 8), the
    /// monomorphised kernels of [`single_layer_small`] (what `small_fits` admits).
    macro_rules! small_dispatch {
        ($f:ident, $n:expr, $r:expr, $p:ident, $i:ident, $o:ident, $x:ident) => {
            match ($n, $r) {
                (1, 1) => $f::<1, 1>($p, $i, $o, $x),
                (1, 2) => $f::<1, 2>($p, $i, $o, $x),
                (1, 3) => $f::<1, 3>($p, $i, $o, $x),
                (1, 4) => $f::<1, 4>($p, $i, $o, $x),
                (1, 5) => $f::<1, 5>($p, $i, $o, $x),
                (1, 6) => $f::<1, 6>($p, $i, $o, $x),
                (1, 7) => $f::<1, 7>($p, $i, $o, $x),
                (1, _) => $f::<1, 8>($p, $i, $o, $x),
                (_, 1) => $f::<2, 1>($p, $i, $o, $x),
                (_, 2) => $f::<2, 2>($p, $i, $o, $x),
                (_, 3) => $f::<2, 3>($p, $i, $o, $x),
                (_, 4) => $f::<2, 4>($p, $i, $o, $x),
                (_, 5) => $f::<2, 5>($p, $i, $o, $x),
                (_, 6) => $f::<2, 6>($p, $i, $o, $x),
                (_, 7) => $f::<2, 7>($p, $i, $o, $x),
                (_, _) => $f::<2, 8>($p, $i, $o, $x),
            }
        };
    }

    /// psi(x) by [`single_layer_small`].
    ///
    /// # Safety
    /// Only where [`small_fits`] (which checks the CPU's features) holds.
    #[inline(always)]
    pub(super) unsafe fn value_small(
        packed: &[f64],
        hidden: usize,
        input_norm: &Normaliser,
        output_norm: &MinMaxScaler,
        x: &[f64],
    ) -> f64 {
        debug_assert!(small_fits(hidden, x.len()));
        let (p, i, o) = (packed, input_norm, output_norm);
        // SAFETY: the CPU has AVX2 (`small_fits`, the contract of this function).
        unsafe { small_dispatch!(value_small_avx2, x.len(), hidden.div_ceil(4), p, i, o, x) }
    }

    /// psi(x) and d psi / dx by [`single_layer_small`], the gradient written where it is
    /// returned (no copy of it).
    ///
    /// # Safety
    /// Only where [`small_fits`] (which checks the CPU's features) holds.
    #[inline(always)]
    pub(super) unsafe fn gradient_small(
        packed: &[f64],
        hidden: usize,
        input_norm: &Normaliser,
        output_norm: &MinMaxScaler,
        x: &[f64],
    ) -> (f64, InputGradient) {
        debug_assert!(small_fits(hidden, x.len()));
        let (p, i, o) = (packed, input_norm, output_norm);
        // SAFETY: the CPU has AVX2 (`small_fits`, the contract of this function).
        unsafe { small_dispatch!(gradient_small_avx2, x.len(), hidden.div_ceil(4), p, i, o, x) }
    }

    /// [`single_layer_small`] without the gradient.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[target_feature(enable = "avx2")]
    unsafe fn value_small_avx2<const N: usize, const M: usize>(
        packed: &[f64],
        input_norm: &Normaliser,
        output_norm: &MinMaxScaler,
        x: &[f64],
    ) -> f64 {
        // SAFETY: the CPU has AVX2 (this function has the feature).
        unsafe { single_layer_small::<false, N, M>(packed, input_norm, output_norm, x).0 }
    }

    /// [`single_layer_small`] with the gradient, as [`super::InputGradient`].
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[target_feature(enable = "avx2")]
    unsafe fn gradient_small_avx2<const N: usize, const M: usize>(
        packed: &[f64],
        input_norm: &Normaliser,
        output_norm: &MinMaxScaler,
        x: &[f64],
    ) -> (f64, InputGradient) {
        // SAFETY: the CPU has AVX2 (this function has the feature).
        let (y, d) =
            unsafe { single_layer_small::<true, N, M>(packed, input_norm, output_norm, x) };
        // built in place (a zeroed array with the gradient copied in was stored twice and
        // reloaded across the two stores, which the CPU cannot forward)
        let values = std::array::from_fn(|i| if i < N { d[i] } else { 0.0 });
        (y, InputGradient { len: N, values })
    }

    /// [`single_layer_avx2`] if the CPU has AVX2 and not AVX-512F, else None.
    #[inline(always)]
    pub(super) fn single_layer_blocks<const GRAD: bool, const N: usize>(
        packed: &[f64],
        input_norm: &Normaliser,
        output_norm: &MinMaxScaler,
        x: &[f64],
    ) -> Option<(f64, [f64; N])> {
        if std::is_x86_feature_detected!("avx2") && !std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX2 (checked on the line above).
            Some(unsafe { single_layer_avx2::<GRAD, N>(packed, input_norm, output_norm, x) })
        } else {
            None
        }
    }

    /// [`super::single_layer`] with [`packed_pass`], operation for operation.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) unsafe fn single_layer_avx2<const GRAD: bool, const N: usize>(
        packed: &[f64],
        input_norm: &Normaliser,
        output_norm: &MinMaxScaler,
        x: &[f64],
    ) -> (f64, [f64; N]) {
        super::scaled::<GRAD, N>(input_norm, output_norm, x, |n, u| {
            packed_pass::<GRAD, N>(packed, n, u)
        })
    }

    /// [`super::packed_pass`] without the parameter gradient.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn packed_pass<const IN_GRAD: bool, const N: usize>(
        packed: &[f64],
        n: usize,
        u: &[f64; N],
    ) -> (f64, [f64; N]) {
        let n = if N < MAX_INPUTS { N } else { n };
        let stride = (n + 2) * LANES;
        let (blocks, b_out) = packed.split_at(packed.len() - 1);
        let mut ub = [zero(); N];
        for (b, &x) in ub.iter_mut().zip(u) {
            *b = splat(x);
        }
        let mut acc = zero();
        let mut gacc = [zero(); N];
        let one = splat(1.0);
        // one block: [`super::packed_pass`]'s loop body
        macro_rules! block {
            ($blk:expr) => {{
                let blk: &[f64] = $blk;
                let mut a = load(&blk[n * LANES..]);
                for (i, ui) in ub.iter().enumerate().take(n) {
                    a = add(a, mul(load(&blk[i * LANES..]), *ui));
                }
                // SAFETY: the CPU has AVX2 (this function has the feature).
                let a = unsafe { tansig(a) };
                let w_out = load(&blk[(n + 1) * LANES..]);
                acc = add(acc, mul(w_out, a));
                if IN_GRAD {
                    let d = mul(w_out, sub(one, mul(a, a)));
                    for (i, g) in gacc.iter_mut().enumerate().take(n) {
                        *g = add(*g, mul(load(&blk[i * LANES..]), d));
                    }
                }
            }};
        }
        if blocks.len() < 2 * stride {
            // one block (up to 8 neurons): apart from the pairs' code below, which made this
            // case 20 % slower when it ran through it
            for blk in blocks.chunks_exact(stride) {
                block!(blk);
            }
        } else {
            // two blocks at a time (16 lanes, 4 registers: the two chains of `tansig` side by
            // side), each block's sums added in block order, then a last odd block alone
            let cat = |x: V, y: V| W([x.0[0], x.0[1], y.0[0], y.0[1]]);
            let lo = |x: W<4>| W([x.0[0], x.0[1]]);
            let hi = |x: W<4>| W([x.0[2], x.0[3]]);
            let mut pairs = blocks.chunks_exact(2 * stride);
            for two in &mut pairs {
                let (b0, b1) = two.split_at(stride);
                let at = |i: usize| cat(load(&b0[i * LANES..]), load(&b1[i * LANES..]));
                let mut a = at(n);
                for (i, ui) in ub.iter().enumerate().take(n) {
                    a = add(a, mul(at(i), cat(*ui, *ui)));
                }
                // SAFETY: the CPU has AVX2 (this function has the feature).
                let a = unsafe { tansig(a) };
                let w_out = at(n + 1);
                let c = mul(w_out, a);
                acc = add(add(acc, lo(c)), hi(c));
                if IN_GRAD {
                    let d = mul(w_out, sub(splat(1.0), mul(a, a)));
                    for (i, g) in gacc.iter_mut().enumerate().take(n) {
                        let c = mul(at(i), d);
                        *g = add(add(*g, lo(c)), hi(c));
                    }
                }
            }
            for blk in pairs.remainder().chunks_exact(stride) {
                block!(blk);
            }
        }
        let mut grad = [0.0; N];
        if IN_GRAD {
            for (g, ga) in grad.iter_mut().zip(&gacc).take(n) {
                *g = reduce(&store(*ga));
            }
        }
        (b_out[0] + reduce(&store(acc)), grad)
    }

    /// [`reduce`] of the 8 lanes of `v` in registers (no round trip through memory), every
    /// addition with `reduce`'s operands in `reduce`'s order: `((s0 + s1) + (s2 + s3)) +
    /// ((s4 + s5) + (s6 + s7))`.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn reduce_v(v: V) -> f64 {
        let (lo, hi) = (v.0[0], v.0[1]);
        // [s0, s4, s2, s6] + [s1, s5, s3, s7]
        let p = _mm256_add_pd(_mm256_unpacklo_pd(lo, hi), _mm256_unpackhi_pd(lo, hi));
        // [s0 + s1, s4 + s5] + [s2 + s3, s6 + s7]
        let q = _mm_add_pd(_mm256_castpd256_pd128(p), _mm256_extractf128_pd::<1>(p));
        _mm_cvtsd_f64(_mm_add_sd(q, _mm_unpackhi_pd(q, q)))
    }

    /// The partial sums of [`super::packed_pass`] from the contributions of `4 M` neurons
    /// (register `r` holds neurons `4 r .. 4 r + 4`, lanes `4 (r % 2) ..` of block `r / 2`):
    /// lane `k` is `((0 + c[k]) + c[8 + k]) + ...` in block order, as there; the lanes of the
    /// registers not given (neurons past `4 M`, all padding) stay 0.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn fold<const M: usize>(c: W<M>) -> V {
        let mut acc = [_mm256_setzero_pd(); 2];
        for (r, &x) in c.0.iter().enumerate() {
            acc[r % 2] = _mm256_add_pd(acc[r % 2], x);
        }
        W(acc)
    }

    /// [`single_layer_avx2`] for `N < MAX_INPUTS` inputs and at most `4 M` neurons (`M` from
    /// 1 to 8, so one to four blocks): all neurons in `M` registers at once, one `tansig` over
    /// them, the registers that hold padding neurons only (neurons `4 M` to the end of the
    /// last block) left out, the sums reduced in registers.
    ///
    /// The same bits as [`single_layer_avx2`]: a padding neuron (all its weights +0) adds
    /// exactly +0 to its partial sums (its pre-activation is `+0 + (+0) u_i = +0` for finite
    /// `u_i`, `tansig(+0) = +0`, `+0 * +0 = +0`), and a partial sum, which starts at +0, is
    /// never -0 after its first addition, so `s + (+0) = s` (NaN included): leaving the
    /// padding registers out changes no bit. Inputs that normalise to a non-finite value (where
    /// `+0 * u_i` is NaN) take [`packed_pass`] over every lane, as before.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) unsafe fn single_layer_small<const GRAD: bool, const N: usize, const M: usize>(
        packed: &[f64],
        input_norm: &Normaliser,
        output_norm: &MinMaxScaler,
        x: &[f64],
    ) -> (f64, [f64; N]) {
        // SAFETY: the CPU has AVX2 (this function has the feature).
        unsafe { small_body::<GRAD, N, M, false>(packed, input_norm, output_norm, x) }
    }

    /// [`single_layer_small`]'s body, with `tansig` or (`RATIONAL`, the prototype) with
    /// [`tanh_rational`]; always inlined, so compiled with its caller's features.
    ///
    /// # Safety
    /// The CPU must have AVX2, and FMA if `RATIONAL`.
    #[inline(always)]
    unsafe fn small_body<const GRAD: bool, const N: usize, const M: usize, const RATIONAL: bool>(
        packed: &[f64],
        input_norm: &Normaliser,
        output_norm: &MinMaxScaler,
        x: &[f64],
    ) -> (f64, [f64; N]) {
        // SAFETY: the CPU has AVX2, and FMA if RATIONAL (the contract of this function).
        unsafe {
            // as [`super::scaled`], with `u` kept in registers (the pass over every lane, which
            // takes it by reference, is out of line)
            let columns = &input_norm.columns()[..N];
            let x = &x[..N];
            // the normalisation on x broadcast to every lane (the operations of
            // `MinMaxScaler::forward`, so the same u in every lane): the broadcast is a load, not
            // a step after a scalar normalisation; each x read alone (a caller's `[x, v]` is two
            // 8-byte stores, which one 16-byte load cannot take forwarded: +25 ns measured)
            let mut ub = [_mm256_setzero_pd(); N];
            let mut finite = _mm256_setzero_pd();
            for ((b, &xi), c) in ub.iter_mut().zip(x).zip(columns) {
                *b = _mm256_mul_pd(
                    _mm256_sub_pd(_mm256_set1_pd(xi), _mm256_set1_pd(c.centre())),
                    _mm256_set1_pd(c.forward_slope()),
                );
                // u - u is 0 for finite u, NaN for an infinity or NaN
                finite = _mm256_add_pd(finite, _mm256_sub_pd(*b, *b));
            }
            if _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_EQ_OQ>(finite, _mm256_setzero_pd())) != 0xf {
                return not_finite::<GRAD, N>(packed, input_norm, output_norm, x);
            }
            let (y, g) = pass_small::<GRAD, N, M, RATIONAL>(packed, &ub);
            let mut grad = [0.0; N];
            if GRAD {
                let out_slope = output_norm.inverse_slope();
                for ((gp, gn), c) in grad.iter_mut().zip(&g).zip(columns) {
                    *gp = gn * (out_slope * c.forward_slope());
                }
            }
            (output_norm.inverse(y), grad)
        }
    }

    /// [`single_layer_small`] where an input normalises to a non-finite value: the pass over
    /// every lane ([`single_layer_avx2`]).
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[cold]
    #[inline(never)]
    #[target_feature(enable = "avx2")]
    unsafe fn not_finite<const GRAD: bool, const N: usize>(
        packed: &[f64],
        input_norm: &Normaliser,
        output_norm: &MinMaxScaler,
        x: &[f64],
    ) -> (f64, [f64; N]) {
        // SAFETY: the CPU has AVX2 (this function has the feature).
        unsafe { single_layer_avx2::<GRAD, N>(packed, input_norm, output_norm, x) }
    }

    /// PROTOTYPE, not used by default: `tanh(n)` as `a P(a^2) / Q(a^2)`, `a = min(|n|, 10)`,
    /// sign restored, `P` and `Q` of degree 4 in `a^2` (fitted to minimax on [0, 10] by
    /// Lawson's iteration in 40-digit arithmetic, `Q(0) = 1`), evaluated by Estrin's scheme
    /// with FMA. Max abs error against f64 `tanh` 4.9e-8 (the fit's; test
    /// `rational_tanh_error_bound`), where `tansig`'s is below 4e-16: float class, not double.
    /// One division as in `tansig`, but no exp reduction: 20 operations instead of 47, a chain
    /// of about 35 cycles instead of 57. (Degree 6 on [0, 18], 3.7e-10, and degree 10 on
    /// [0, 18.5], 6.7e-16, measured no faster than `tansig` with 10 neurons: their
    /// temporaries spill; docs/model.md.)
    pub(super) const TANH_P: [f64; 5] = [
        0.999_999_759_989_145_3,
        0.133_045_058_381_132_84,
        0.003_406_000_582_292_399,
        1.918_990_278_080_707_6e-5,
        1.150_102_507_756_882_5e-8,
    ];
    /// The denominator of [`TANH_P`]'s rational.
    pub(super) const TANH_Q: [f64; 5] = [
        1.0,
        0.466_377_508_521_075_73,
        0.025_532_790_144_859_89,
        0.000_314_144_712_646_352_8,
        6.993_477_157_082_262e-7,
    ];
    /// Where [`TANH_P`]'s rational is clamped (`1 - tanh(10) = 4.1e-9`).
    pub(super) const TANH_CLAMP: f64 = 10.0;

    /// `c[0] + ... + c[4] t^4` by Estrin's scheme with FMA.
    #[inline(always)]
    unsafe fn estrin5<const M: usize>(t: W<M>, c: &[f64; 5]) -> W<M> {
        // SAFETY: the CPU has AVX2 and FMA (every caller has the features).
        unsafe {
            let t2 = mul(t, t);
            let t4 = mul(t2, t2);
            let e0 = fma(splat(c[1]), t, splat(c[0]));
            let e1 = fma(splat(c[3]), t, splat(c[2]));
            let f0 = fma(e1, t2, e0);
            fma(splat(c[4]), t4, f0)
        }
    }

    /// `a b + c` lane by lane (FMA).
    #[inline(always)]
    unsafe fn fma<const M: usize>(a: W<M>, b: W<M>, c: W<M>) -> W<M> {
        // SAFETY: the CPU has AVX2 and FMA (every caller has the features).
        unsafe {
            let mut out = a;
            for ((o, &y), &z) in out.0.iter_mut().zip(&b.0).zip(&c.0) {
                *o = _mm256_fmadd_pd(*o, y, z);
            }
            out
        }
    }

    /// PROTOTYPE (see [`TANH_P`]): the rational `tanh` on `4 M` lanes.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA.
    #[inline(always)]
    unsafe fn tanh_rational<const M: usize>(n: W<M>) -> W<M> {
        // SAFETY: the CPU has AVX2 and FMA (the contract of this function).
        unsafe {
            let sign = _mm256_set1_pd(-0.0);
            let clamp = _mm256_set1_pd(TANH_CLAMP);
            let a = map(select_bits(sign, n, zero()), |x| _mm256_min_pd(clamp, x));
            let t = mul(a, a);
            let p = estrin5(t, &TANH_P);
            let q = estrin5(t, &TANH_Q);
            let r = zip(mul(a, p), q, |x, y| _mm256_div_pd(x, y));
            // near the clamp the rational can round to one ulp above 1
            let one = _mm256_set1_pd(1.0);
            select_bits(sign, map(r, |x| _mm256_min_pd(one, x)), n)
        }
    }

    /// [`tanh_rational`] on an array (for the tests).
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA.
    #[cfg(test)]
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn tanh_rational_lanes(x: &[f64; LANES]) -> [f64; LANES] {
        // SAFETY: the CPU has AVX2 and FMA (the contract of this function).
        store(unsafe { tanh_rational(load(x)) })
    }

    /// Whether [`gradient_rational`] serves `hidden` neurons and `n` inputs on this CPU.
    #[inline(always)]
    pub(super) fn rational_fits(hidden: usize, n: usize) -> bool {
        small_fits(hidden, n) && n == 2 && std::is_x86_feature_detected!("fma")
    }

    /// PROTOTYPE: [`gradient_small`] with [`tanh_rational`] for `tansig` (other bits).
    ///
    /// # Safety
    /// Only where [`rational_fits`] holds.
    #[inline(always)]
    pub(super) unsafe fn gradient_rational(
        packed: &[f64],
        hidden: usize,
        input_norm: &Normaliser,
        output_norm: &MinMaxScaler,
        x: &[f64],
    ) -> (f64, InputGradient) {
        let (p, i, o) = (packed, input_norm, output_norm);
        // SAFETY: the CPU has AVX2 and FMA (`rational_fits`, the contract of this function).
        unsafe {
            match hidden.div_ceil(4) {
                1 => gradient_rational_avx2::<1>(p, i, o, x),
                2 => gradient_rational_avx2::<2>(p, i, o, x),
                3 => gradient_rational_avx2::<3>(p, i, o, x),
                4 => gradient_rational_avx2::<4>(p, i, o, x),
                5 => gradient_rational_avx2::<5>(p, i, o, x),
                6 => gradient_rational_avx2::<6>(p, i, o, x),
                7 => gradient_rational_avx2::<7>(p, i, o, x),
                _ => gradient_rational_avx2::<8>(p, i, o, x),
            }
        }
    }

    /// PROTOTYPE: [`single_layer_small`] (2 inputs, gradient) with [`tanh_rational`].
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA.
    #[target_feature(enable = "avx2,fma")]
    unsafe fn gradient_rational_avx2<const M: usize>(
        packed: &[f64],
        input_norm: &Normaliser,
        output_norm: &MinMaxScaler,
        x: &[f64],
    ) -> (f64, InputGradient) {
        // SAFETY: the CPU has AVX2 and FMA (this function has the features).
        let (y, d) = unsafe { small_body::<true, 2, M, true>(packed, input_norm, output_norm, x) };
        let values = std::array::from_fn(|i| if i < 2 { d[i] } else { 0.0 });
        (y, InputGradient { len: 2, values })
    }

    /// [`packed_pass`] over `M` registers of neurons ([`single_layer_small`]); with
    /// `RATIONAL` (the prototype), [`tanh_rational`] for `tansig`.
    ///
    /// # Safety
    /// The CPU must have AVX2, and FMA if `RATIONAL`.
    #[inline(always)]
    unsafe fn pass_small<const GRAD: bool, const N: usize, const M: usize, const RATIONAL: bool>(
        packed: &[f64],
        u: &[__m256d; N],
    ) -> (f64, [f64; N]) {
        // SAFETY: the CPU has AVX2, and FMA if RATIONAL (the contract of this function).
        unsafe {
            const { assert!(M >= 1 && M <= 8) };
            // (instantiated for N = MAX_INPUTS too, never called with it: a constant test)
            assert!(N < MAX_INPUTS, "fewer than MAX_INPUTS inputs");
            let stride = (N + 2) * LANES;
            assert_eq!(packed.len(), M.div_ceil(2) * stride + 1, "packed layout");
            // row `row` (input i, then the bias, then the output weight) of register `r`
            let reg = |row: usize| -> W<M> {
                W(std::array::from_fn(|r| {
                    let s: &[f64; 4] = packed[(r / 2) * stride + row * LANES + (r % 2) * 4..][..4]
                        .try_into()
                        .expect("4 lanes");
                    // (`s` holds 4 f64: an unaligned load reads exactly those 32 bytes)
                    _mm256_loadu_pd(s.as_ptr())
                }))
            };
            let mut z = reg(N);
            for (i, &ui) in u.iter().enumerate() {
                z = add(z, mul(reg(i), W([ui; M])));
            }
            let a = if RATIONAL {
                tanh_rational(z)
            } else {
                tansig_k::<M, true>(z)
            };
            let w_out = reg(N + 1);
            let y = packed[packed.len() - 1] + reduce_v(fold(mul(w_out, a)));
            let mut grad = [0.0; N];
            if GRAD {
                let d = mul(w_out, sub(splat(1.0), mul(a, a)));
                for (i, g) in grad.iter_mut().enumerate() {
                    *g = reduce_v(fold(mul(reg(i), d)));
                }
            }
            (y, grad)
        }
    }
}

/// Without AVX2 intrinsics (another CPU architecture, or Rust before 1.87): never.
#[rustversion::attr(since(1.87), cfg(not(target_arch = "x86_64")))]
mod avx2 {
    use super::{Layout, MinMaxScaler, Normaliser};

    #[inline(always)]
    pub(super) fn forward_rows(
        _layout: &Layout,
        _params: &[f64],
        _inputs: &[f64],
        _out: &mut [f64],
        _keep: Option<&mut [f64]>,
    ) -> bool {
        false
    }

    #[inline(always)]
    pub(super) fn single_layer<const GRAD: bool, const N: usize>(
        _packed: &[f64],
        _input_norm: &Normaliser,
        _output_norm: &MinMaxScaler,
        _x: &[f64],
    ) -> Option<(f64, [f64; N])> {
        None
    }

    #[inline(always)]
    pub(super) fn single_layer_blocks<const GRAD: bool, const N: usize>(
        _packed: &[f64],
        _input_norm: &Normaliser,
        _output_norm: &MinMaxScaler,
        _x: &[f64],
    ) -> Option<(f64, [f64; N])> {
        None
    }

    #[inline(always)]
    pub(super) fn small_fits(_hidden: usize, _n: usize) -> bool {
        false
    }

    #[inline(always)]
    pub(super) fn rational_fits(_hidden: usize, _n: usize) -> bool {
        false
    }

    pub(super) unsafe fn gradient_rational(
        _packed: &[f64],
        _hidden: usize,
        _input_norm: &Normaliser,
        _output_norm: &MinMaxScaler,
        _x: &[f64],
    ) -> (f64, super::InputGradient) {
        unreachable!("rational_fits is false without AVX2")
    }

    pub(super) unsafe fn value_small(
        _packed: &[f64],
        _hidden: usize,
        _input_norm: &Normaliser,
        _output_norm: &MinMaxScaler,
        _x: &[f64],
    ) -> f64 {
        unreachable!("small_fits is false without AVX2")
    }

    pub(super) unsafe fn gradient_small(
        _packed: &[f64],
        _hidden: usize,
        _input_norm: &Normaliser,
        _output_norm: &MinMaxScaler,
        _x: &[f64],
    ) -> (f64, super::InputGradient) {
        unreachable!("small_fits is false without AVX2")
    }
}

/// [`super::batch::forward_rows`] by the AVX2 kernel in intrinsics (module `avx2`) if the
/// CPU has AVX2, returning true; else false (and nothing done).
#[inline(always)]
pub(super) fn forward_rows_avx2(
    layout: &Layout,
    params: &[f64],
    inputs: &[f64],
    out: &mut [f64],
    keep: Option<&mut [f64]>,
) -> bool {
    avx2::forward_rows(layout, params, inputs, out, keep)
}

/// Normalised outputs for rows of normalised inputs (`inputs` row-major, one output per row
/// into `out`); with `jacobian`, also the rows of d out / d params (row-major). This is the
/// trainer's inner loop: [`batch_portable`] built for AVX-512F or AVX2 when the CPU has it,
/// picked once per call (same bits in every build, module doc).
#[multiversion(targets("x86_64+avx512f", "x86_64+avx2"))]
pub(crate) fn batch(
    layout: &Layout,
    params: &[f64],
    inputs: &[f64],
    out: &mut [f64],
    jacobian: Option<&mut [f64]>,
) {
    batch_portable(layout, params, inputs, out, jacobian);
}

/// [`batch`] in the portable build.
#[inline(always)]
pub(super) fn batch_portable(
    layout: &Layout,
    params: &[f64],
    inputs: &[f64],
    out: &mut [f64],
    jacobian: Option<&mut [f64]>,
) {
    let n = layout.n_inputs;
    if layout.hidden.len() == 1 {
        let packed = pack(layout, params);
        match n {
            1 => batch_packed::<1>(layout, &packed, inputs, out, jacobian),
            2 => batch_packed::<2>(layout, &packed, inputs, out, jacobian),
            _ => batch_packed::<MAX_INPUTS>(layout, &packed, inputs, out, jacobian),
        }
        return;
    }
    let mut ws = Workspace::new();
    match jacobian {
        Some(jac) => {
            for ((o, u), g) in out
                .iter_mut()
                .zip(inputs.chunks_exact(n))
                .zip(jac.chunks_exact_mut(layout.n_params()))
            {
                *o = forward(layout, params, u, &mut ws.acts);
                backward(layout, params, u, &mut ws, Some(g), None);
            }
        }
        None => {
            for (o, u) in out.iter_mut().zip(inputs.chunks_exact(n)) {
                *o = forward(layout, params, u, &mut ws.acts);
            }
        }
    }
}

#[inline(always)]
fn batch_packed<const N: usize>(
    layout: &Layout,
    packed: &[f64],
    inputs: &[f64],
    out: &mut [f64],
    jacobian: Option<&mut [f64]>,
) {
    let n = layout.n_inputs;
    let h = layout.hidden[0];
    let row = |x: &[f64]| {
        let mut u = [0.0; N];
        u[..n].copy_from_slice(x);
        u
    };
    match jacobian {
        Some(jac) => {
            for ((o, x), g) in out
                .iter_mut()
                .zip(inputs.chunks_exact(n))
                .zip(jac.chunks_exact_mut(layout.n_params()))
            {
                *o = packed_pass::<false, N>(packed, n, &row(x), Some((g, h))).0;
            }
        }
        None => {
            for (o, x) in out.iter_mut().zip(inputs.chunks_exact(n)) {
                *o = packed_pass::<false, N>(packed, n, &row(x), None).0;
            }
        }
    }
}

/// The hand-written kernel for this CPU: [`avx512::single_layer`] where it has AVX-512F, else
/// [`avx2::single_layer`] where it has AVX2, else None (same bits as the portable path).
#[inline(always)]
fn single_layer_simd<const GRAD: bool, const N: usize>(
    packed: &[f64],
    input_norm: &Normaliser,
    output_norm: &MinMaxScaler,
    x: &[f64],
) -> Option<(f64, [f64; N])> {
    avx512::single_layer::<GRAD, N>(packed, input_norm, output_norm, x)
        .or_else(|| avx2::single_layer::<GRAD, N>(packed, input_norm, output_norm, x))
}

/// The AVX2 kernel over whole blocks of 8 neurons ([`avx2::single_layer_avx2`], the kernel
/// before [`avx2::single_layer_small`]) if the CPU has AVX2 and not AVX-512F, else
/// [`single_layer_simd`]; the same bits. For the benchmarks' same-run baseline.
#[inline]
pub(super) fn single_layer_blocks<const GRAD: bool, const N: usize>(
    packed: &[f64],
    input_norm: &Normaliser,
    output_norm: &MinMaxScaler,
    x: &[f64],
) -> (f64, [f64; N]) {
    if let Some(r) = avx2::single_layer_blocks::<GRAD, N>(packed, input_norm, output_norm, x) {
        return r;
    }
    single_layer_simd::<GRAD, N>(packed, input_norm, output_norm, x).unwrap_or_else(|| {
        if GRAD {
            single_layer_portable_gradient::<N>(packed, input_norm, output_norm, x)
        } else {
            (
                single_layer_portable_value::<N>(packed, input_norm, output_norm, x),
                [0.0; N],
            )
        }
    })
}

/// psi(x) of a single-hidden-layer network of `hidden` neurons without the gradient:
/// [`avx2::value_small`] where it fits, else [`single_layer_simd`], else
/// [`single_layer_portable_value`] (same bits everywhere).
#[inline]
pub(super) fn single_layer_value<const N: usize>(
    packed: &[f64],
    hidden: usize,
    input_norm: &Normaliser,
    output_norm: &MinMaxScaler,
    x: &[f64],
) -> f64 {
    if avx2::small_fits(hidden, x.len()) {
        // SAFETY: `small_fits` holds (checked on the line above).
        return unsafe { avx2::value_small(packed, hidden, input_norm, output_norm, x) };
    }
    match single_layer_simd::<false, N>(packed, input_norm, output_norm, x) {
        Some(r) => r.0,
        None => single_layer_portable_value::<N>(packed, input_norm, output_norm, x),
    }
}

/// psi(x) and d psi / dx of a single-hidden-layer network of `hidden` neurons:
/// [`avx2::gradient_small`] where it fits, else [`single_layer_simd`], else
/// [`single_layer_portable_gradient`] (same bits everywhere).
#[inline]
pub(super) fn single_layer_gradient<const N: usize>(
    packed: &[f64],
    hidden: usize,
    input_norm: &Normaliser,
    output_norm: &MinMaxScaler,
    x: &[f64],
) -> (f64, [f64; N]) {
    if N < MAX_INPUTS && avx2::small_fits(hidden, x.len()) {
        // SAFETY: `small_fits` holds (checked on the line above).
        let (y, g) = unsafe { avx2::gradient_small(packed, hidden, input_norm, output_norm, x) };
        let mut d = [0.0; N];
        d.copy_from_slice(&g[..N]);
        return (y, d);
    }
    single_layer_simd::<true, N>(packed, input_norm, output_norm, x)
        .unwrap_or_else(|| single_layer_portable_gradient::<N>(packed, input_norm, output_norm, x))
}

/// PROTOTYPE, not the default: [`single_layer_input_gradient`] with the rational `tanh` of
/// `avx2::tanh_rational` (other bits) where the AVX2 register kernel serves 2 inputs and the
/// CPU has FMA, else [`single_layer_input_gradient`] itself.
#[inline(always)]
pub(super) fn single_layer_input_gradient_rational(
    packed: &[f64],
    hidden: usize,
    input_norm: &Normaliser,
    output_norm: &MinMaxScaler,
    x: &[f64],
) -> (f64, InputGradient) {
    if avx2::rational_fits(hidden, x.len()) {
        // SAFETY: `rational_fits` holds (checked on the line above).
        return unsafe { avx2::gradient_rational(packed, hidden, input_norm, output_norm, x) };
    }
    single_layer_input_gradient(packed, hidden, input_norm, output_norm, x)
}

/// Whether [`single_layer_input_gradient_rational`] uses the rational `tanh` here.
pub(super) fn rational_fits(hidden: usize, n: usize) -> bool {
    avx2::rational_fits(hidden, n)
}

/// [`single_layer_gradient`] as [`InputGradient`] for 1 to [`MAX_INPUTS`] inputs:
/// [`avx2::gradient_small`] (which writes the gradient where it is returned) where it fits.
#[inline(always)]
pub(super) fn single_layer_input_gradient(
    packed: &[f64],
    hidden: usize,
    input_norm: &Normaliser,
    output_norm: &MinMaxScaler,
    x: &[f64],
) -> (f64, InputGradient) {
    if avx2::small_fits(hidden, x.len()) {
        // SAFETY: `small_fits` holds (checked on the line above).
        return unsafe { avx2::gradient_small(packed, hidden, input_norm, output_norm, x) };
    }
    let (p, i, o) = (packed, input_norm, output_norm);
    let mut g = InputGradient {
        len: x.len(),
        values: [0.0; MAX_INPUTS],
    };
    let y = match x.len() {
        1 => {
            let (y, d) = single_layer_gradient::<1>(p, hidden, i, o, x);
            g.values[..1].copy_from_slice(&d);
            y
        }
        2 => {
            let (y, d) = single_layer_gradient::<2>(p, hidden, i, o, x);
            g.values[..2].copy_from_slice(&d);
            y
        }
        _ => {
            let (y, d) = single_layer_gradient::<MAX_INPUTS>(p, hidden, i, o, x);
            g.values = d;
            y
        }
    };
    (y, g)
}

/// [`single_layer`] without the gradient, built for AVX-512F or AVX2 when the CPU has it: the
/// path before issue 14 (auto-vectorised), kept for CPUs without AVX2 (and as the benches'
/// baseline).
#[multiversion(targets("x86_64+avx512f", "x86_64+avx2"))]
#[inline]
pub(super) fn single_layer_portable_value<const N: usize>(
    packed: &[f64],
    input_norm: &Normaliser,
    output_norm: &MinMaxScaler,
    x: &[f64],
) -> f64 {
    single_layer::<false, N>(packed, input_norm, output_norm, x).0
}

/// [`single_layer`] with the gradient, built for AVX2 when the CPU has it (the auto-vectorised
/// AVX-512F build of it measured slower): the path before issue 14, kept for CPUs without
/// AVX2 and as the benchmarks' baseline.
#[multiversion(targets("x86_64+avx2"))]
#[inline]
pub(super) fn single_layer_portable_gradient<const N: usize>(
    packed: &[f64],
    input_norm: &Normaliser,
    output_norm: &MinMaxScaler,
    x: &[f64],
) -> (f64, [f64; N]) {
    single_layer::<true, N>(packed, input_norm, output_norm, x)
}

/// One hidden layer in physical units: normalises the input, runs [`packed_pass`] on the
/// packed parameters, maps the output and (if `GRAD`) the input gradient back, for `N` inputs
/// (`N == MAX_INPUTS` serves any count up to it). The portable build of the two above.
#[inline(always)]
pub(super) fn single_layer<const GRAD: bool, const N: usize>(
    packed: &[f64],
    input_norm: &Normaliser,
    output_norm: &MinMaxScaler,
    x: &[f64],
) -> (f64, [f64; N]) {
    // not through [`scaled`]: its closure would be compiled outside the multiversioned
    // targets' features (the pass then runs as baseline SSE2 code, twice as slow)
    let n = if N < MAX_INPUTS { N } else { x.len() };
    let mut u = [0.0; N];
    for ((ui, &xi), c) in u.iter_mut().zip(&x[..n]).zip(input_norm.columns()) {
        *ui = c.forward(xi);
    }
    let (y, g) = packed_pass::<GRAD, N>(packed, n, &u, None);
    let mut grad = [0.0; N];
    if GRAD {
        let out_slope = output_norm.inverse_slope();
        for ((gp, gn), c) in grad.iter_mut().zip(&g).zip(input_norm.columns()) {
            *gp = gn * (out_slope * c.forward_slope());
        }
    }
    (output_norm.inverse(y), grad)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The AVX-512F kernel gives the portable kernel's bits: `tansig` lane by lane on values
    /// across and beyond its range (the clamp at 20, +-0, subnormals, infinities, NaN), and
    /// whole single-layer passes (value and gradient, 1, 2 and 5 inputs, 1 to 33 neurons,
    /// inputs inside and far outside the normalised range, where the units saturate).
    #[test]
    #[cfg(target_arch = "x86_64")]
    #[rustversion::since(1.89)]
    fn avx512_pass_equals_portable_bitwise() {
        use rand::{Rng, SeedableRng};
        if !std::is_x86_feature_detected!("avx512f") {
            eprintln!("no AVX-512F on this CPU: the portable kernel is the only one");
            return;
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(14);
        let mut values: Vec<f64> = vec![
            0.0,
            -0.0,
            1e-310,
            -1e-310,
            1e-8,
            0.5,
            19.999,
            20.0,
            20.001,
            40.0,
            1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        values.extend((0..4000).map(|_| rng.random_range(-25.0..25.0)));
        for chunk in values.chunks(LANES) {
            let mut lanes = [0.0; LANES];
            lanes[..chunk.len()].copy_from_slice(chunk);
            // SAFETY: the CPU has AVX-512F (checked above).
            let got = unsafe { avx512::tansig_lanes(&lanes) };
            for (x, g) in lanes.iter().zip(got) {
                let want = tansig(*x);
                assert!(
                    want.to_bits() == g.to_bits() || (want.is_nan() && g.is_nan()),
                    "tansig({x:e}): {g:e} vs {want:e}"
                );
            }
        }
        fn check<const N: usize>(rng: &mut rand_chacha::ChaCha8Rng, n: usize, h: usize) {
            let layout = Layout::new(n, &[h]).expect("valid");
            let params: Vec<f64> = (0..layout.n_params())
                .map(|_| rng.random_range(-3.0..3.0))
                .collect();
            let packed = pack(&layout, &params);
            let input_norm = Normaliser::new(vec![
                MinMaxScaler::from_range(-2e-9, 8e-9)
                    .expect("valid");
                n
            ]);
            let output_norm = MinMaxScaler::from_range(-1e-7, 3e-7).expect("valid");
            for _ in 0..200 {
                let x: Vec<f64> = (0..n).map(|_| rng.random_range(-1e-7..1e-7)).collect();
                let value = single_layer_value::<N>(&packed, h, &input_norm, &output_norm, &x);
                let (y, g) = single_layer_gradient::<N>(&packed, h, &input_norm, &output_norm, &x);
                let (py, pg) = single_layer::<true, N>(&packed, &input_norm, &output_norm, &x);
                assert_eq!(value.to_bits(), py.to_bits(), "{n} inputs, {h} neurons");
                assert_eq!(y.to_bits(), py.to_bits(), "{n} inputs, {h} neurons");
                for (a, b) in g.iter().zip(&pg) {
                    assert_eq!(a.to_bits(), b.to_bits(), "{n} inputs, {h} neurons");
                }
            }
        }
        for h in 1..=33 {
            check::<1>(&mut rng, 1, h);
            check::<2>(&mut rng, 2, h);
            check::<MAX_INPUTS>(&mut rng, 5, h);
        }
    }

    /// Values across and beyond `tansig`'s range: the clamp at 20, +-0, subnormals,
    /// infinities, NaN, then uniform on [-25, 25) and log-uniform magnitudes of both signs.
    #[cfg(target_arch = "x86_64")]
    fn tansig_probe_values(rng: &mut rand_chacha::ChaCha8Rng) -> Vec<f64> {
        use rand::Rng;
        let mut values: Vec<f64> = vec![
            0.0,
            -0.0,
            1e-310,
            -1e-310,
            1e-8,
            -1e-8,
            0.5,
            -0.5,
            19.999,
            -19.999,
            20.0,
            -20.0,
            20.001,
            -20.001,
            40.0,
            1e300,
            -1e300,
            f64::MAX,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            -f64::NAN,
        ];
        values.extend((0..8000).map(|_| rng.random_range(-25.0..25.0)));
        values.extend((0..2000).map(|_| {
            let m = 10f64.powf(rng.random_range(-12.0..3.0));
            if rng.random_bool(0.5) { m } else { -m }
        }));
        values
    }

    /// The AVX2 kernel's `tansig` gives the portable `tansig`'s bits lane by lane (NaN for
    /// NaN, with its sign). Runs on any CPU with AVX2 (the usual desktop), AVX-512F or not.
    #[test]
    #[cfg(target_arch = "x86_64")]
    #[rustversion::since(1.87)]
    fn avx2_tansig_equals_portable_bitwise() {
        use rand::SeedableRng;
        if !std::is_x86_feature_detected!("avx2") {
            eprintln!("no AVX2 on this CPU: the portable kernel is the only one");
            return;
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1402);
        let values = tansig_probe_values(&mut rng);
        let mut checked = 0;
        for chunk in values.chunks(LANES) {
            let mut lanes = [0.0; LANES];
            lanes[..chunk.len()].copy_from_slice(chunk);
            // SAFETY: the CPU has AVX2 (checked above).
            let got = unsafe { avx2::tansig_lanes(&lanes) };
            // SAFETY: as above.
            let got_round = unsafe { avx2::tansig_round_lanes(&lanes) };
            for (x, g) in lanes.iter().zip(got).chain(lanes.iter().zip(got_round)) {
                let want = tansig(*x);
                let same = want.to_bits() == g.to_bits()
                    || (want.is_nan()
                        && g.is_nan()
                        && want.is_sign_negative() == g.is_sign_negative());
                assert!(same, "tansig({x:e}): {g:e} vs {want:e}");
                checked += 1;
            }
        }
        assert!(checked >= 20_000);
    }

    /// The AVX2 kernel (called directly, so that it is tested on AVX-512F machines too) gives
    /// the portable pass's bits: value and input gradient, 1, 2 and 5 inputs, 1 to 33 neurons
    /// (1, 10 and 20 among them), inputs inside and far outside the normalised range, where the
    /// units saturate; and the dispatched entry points agree with both.
    #[test]
    #[cfg(target_arch = "x86_64")]
    #[rustversion::since(1.87)]
    fn avx2_pass_equals_portable_bitwise() {
        use rand::{Rng, SeedableRng};
        if !std::is_x86_feature_detected!("avx2") {
            eprintln!("no AVX2 on this CPU: the portable kernel is the only one");
            return;
        }
        fn check<const N: usize>(rng: &mut rand_chacha::ChaCha8Rng, n: usize, h: usize) {
            let layout = Layout::new(n, &[h]).expect("valid");
            let params: Vec<f64> = (0..layout.n_params())
                .map(|_| rng.random_range(-3.0..3.0))
                .collect();
            let packed = pack(&layout, &params);
            let input_norm = Normaliser::new(vec![
                MinMaxScaler::from_range(-2e-9, 8e-9)
                    .expect("valid");
                n
            ]);
            let output_norm = MinMaxScaler::from_range(-1e-7, 3e-7).expect("valid");
            for t in 0..200 {
                let x: Vec<f64> = (0..n)
                    .map(|_| {
                        if t % 2 == 0 {
                            rng.random_range(-2e-9..8e-9)
                        } else {
                            rng.random_range(-1e-7..1e-7)
                        }
                    })
                    .collect();
                // SAFETY: the CPU has AVX2 (checked by the caller).
                let (ay, ag) = unsafe {
                    avx2::single_layer_avx2::<true, N>(&packed, &input_norm, &output_norm, &x)
                };
                // SAFETY: as above.
                let (av, _) = unsafe {
                    avx2::single_layer_avx2::<false, N>(&packed, &input_norm, &output_norm, &x)
                };
                let (py, pg) = single_layer::<true, N>(&packed, &input_norm, &output_norm, &x);
                let value = single_layer_value::<N>(&packed, h, &input_norm, &output_norm, &x);
                let (y, g) = single_layer_gradient::<N>(&packed, h, &input_norm, &output_norm, &x);
                assert!(py.is_finite(), "{n} inputs, {h} neurons");
                for v in [ay, av, value, y] {
                    assert_eq!(v.to_bits(), py.to_bits(), "{n} inputs, {h} neurons, {x:?}");
                }
                for i in 0..n {
                    assert_eq!(ag[i].to_bits(), pg[i].to_bits(), "{n} inputs, {h} neurons");
                    assert_eq!(g[i].to_bits(), pg[i].to_bits(), "{n} inputs, {h} neurons");
                }
            }
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1403);
        for h in 1..=33 {
            check::<1>(&mut rng, 1, h);
            check::<2>(&mut rng, 2, h);
            check::<MAX_INPUTS>(&mut rng, 5, h);
        }
    }

    /// The AVX2 kernel over 4-neuron registers (`avx2::single_layer_small`, called directly
    /// for every register count it is built for, and through the dispatch) gives the portable
    /// pass's bits (NaN for NaN): 1 and 2 inputs, 1 to 32 neurons (10 and 20 among them),
    /// inputs inside and far outside the normalised range, and inputs whose normalised value
    /// is not finite (infinities, NaN, 1e308 past the range), where the padding neurons are NaN
    /// and the kernel must take the pass over every lane. Parameters include exact zeros, so
    /// that real neurons look like padding ones.
    #[test]
    #[cfg(target_arch = "x86_64")]
    #[rustversion::since(1.87)]
    fn avx2_small_equals_portable_bitwise() {
        use rand::{Rng, SeedableRng};
        if !std::is_x86_feature_detected!("avx2") {
            eprintln!("no AVX2 on this CPU: the portable kernel is the only one");
            return;
        }
        // NaN for NaN: Rust leaves the sign and payload of a NaN result unspecified (LLVM
        // may commute an addition's operands), so the portable build promises no NaN bits
        fn same(a: f64, b: f64) -> bool {
            a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
        }
        fn check<const N: usize, const M: usize>(rng: &mut rand_chacha::ChaCha8Rng, h: usize) {
            let layout = Layout::new(N, &[h]).expect("valid");
            let params: Vec<f64> = (0..layout.n_params())
                .map(|k| {
                    if k % 7 == 3 {
                        0.0
                    } else {
                        rng.random_range(-3.0..3.0)
                    }
                })
                .collect();
            let packed = pack(&layout, &params);
            let input_norm = Normaliser::new(vec![
                MinMaxScaler::from_range(-2e-9, 8e-9)
                    .expect("valid");
                N
            ]);
            let output_norm = MinMaxScaler::from_range(-1e-7, 3e-7).expect("valid");
            let special = [
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NAN,
                1e308,
                -1e308,
                3e-9,
            ];
            let mut checked = 0;
            for t in 0..240 {
                let x: Vec<f64> = (0..N)
                    .map(|_| match t % 3 {
                        0 => rng.random_range(-2e-9..8e-9),
                        1 => rng.random_range(-1e-7..1e-7),
                        _ => special[rng.random_range(0..special.len())],
                    })
                    .collect();
                // SAFETY: the CPU has AVX2 (checked by the caller).
                let (sy, sg) = unsafe {
                    avx2::single_layer_small::<true, N, M>(&packed, &input_norm, &output_norm, &x)
                };
                // SAFETY: as above.
                let (sv, _) = unsafe {
                    avx2::single_layer_small::<false, N, M>(&packed, &input_norm, &output_norm, &x)
                };
                let (py, pg) = single_layer::<true, N>(&packed, &input_norm, &output_norm, &x);
                let (dy, dg) =
                    single_layer_input_gradient(&packed, h, &input_norm, &output_norm, &x);
                let dv = single_layer_value::<N>(&packed, h, &input_norm, &output_norm, &x);
                for v in [sy, sv, dy, dv] {
                    assert!(
                        same(v, py),
                        "{N} inputs, {h} neurons, {x:?}: {v:e} vs {py:e}"
                    );
                }
                assert_eq!(dg.len(), N);
                for i in 0..N {
                    assert!(same(sg[i], pg[i]), "{N} inputs, {h} neurons, {x:?}");
                    assert!(same(dg[i], pg[i]), "{N} inputs, {h} neurons, {x:?}");
                }
                checked += usize::from(py.is_finite());
            }
            assert!(checked >= 160, "{checked} finite results");
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1404);
        for h in 1..=32_usize {
            match h.div_ceil(4) {
                1 => (check::<1, 1>(&mut rng, h), check::<2, 1>(&mut rng, h)),
                2 => (check::<1, 2>(&mut rng, h), check::<2, 2>(&mut rng, h)),
                3 => (check::<1, 3>(&mut rng, h), check::<2, 3>(&mut rng, h)),
                4 => (check::<1, 4>(&mut rng, h), check::<2, 4>(&mut rng, h)),
                5 => (check::<1, 5>(&mut rng, h), check::<2, 5>(&mut rng, h)),
                6 => (check::<1, 6>(&mut rng, h), check::<2, 6>(&mut rng, h)),
                7 => (check::<1, 7>(&mut rng, h), check::<2, 7>(&mut rng, h)),
                _ => (check::<1, 8>(&mut rng, h), check::<2, 8>(&mut rng, h)),
            };
        }
        assert!(avx2::small_fits(10, 2) != std::is_x86_feature_detected!("avx512f"));
        assert!(!avx2::small_fits(10, 3) && !avx2::small_fits(0, 2) && !avx2::small_fits(33, 2));
    }

    /// The prototype rational `tanh` (not the default) within its stated bound of f64 `tanh`:
    /// 4.9e-8 on a dense grid over [-25, 25] and at the clamp, odd, at most 1 in magnitude.
    #[test]
    #[cfg(target_arch = "x86_64")]
    #[rustversion::since(1.87)]
    fn rational_tanh_error_bound() {
        if !(std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")) {
            eprintln!("no AVX2 and FMA on this CPU: the prototype does not run");
            return;
        }
        let mut worst: f64 = 0.0;
        let mut worst_tansig: f64 = 0.0;
        let xs: Vec<f64> = (0..=2_000_000)
            .map(|k| -25.0 + 50.0 * k as f64 / 2e6)
            .chain([
                0.0,
                -0.0,
                4.173_937_5,
                9.999,
                10.0,
                10.001,
                1e300,
                -1e300,
                f64::INFINITY,
            ])
            .collect();
        for chunk in xs.chunks(LANES) {
            let mut lanes = [0.0; LANES];
            lanes[..chunk.len()].copy_from_slice(chunk);
            // SAFETY: the CPU has AVX2 and FMA (checked above).
            let got = unsafe { avx2::tanh_rational_lanes(&lanes) };
            for (&x, g) in lanes.iter().zip(got) {
                worst = worst.max((g - x.tanh()).abs());
                worst_tansig = worst_tansig.max((tansig(x) - x.tanh()).abs());
                assert_eq!(g.is_sign_negative(), x.is_sign_negative(), "odd at {x:e}");
                assert!(g.abs() <= 1.0, "{x:e}: {g:e}");
            }
        }
        eprintln!("rational tanh max abs error {worst:e} (tansig {worst_tansig:e})");
        assert!(worst < 4.9e-8, "worst abs error {worst:e}");
        assert!(
            worst > 4.8e-8,
            "{worst:e}: the fit's error is 4.899e-8 near 4.17"
        );
    }

    #[test]
    fn tansig_matches_tanh() {
        let mut worst: f64 = 0.0;
        let mut x = -25.0;
        while x < 25.0 {
            worst = worst.max((tansig(x) - x.tanh()).abs());
            x += 0.001_37;
        }
        assert!(worst < 4e-16, "worst abs error {worst}");
        assert_eq!(tansig(0.0), 0.0);
        assert_eq!(tansig(1e300), 1.0);
        assert_eq!(tansig(-f64::INFINITY), -1.0);
        assert!(tansig(f64::NAN).is_nan());
    }
}
