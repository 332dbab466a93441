//! Multilayer perceptron psi(x, v) -> force: the network of paper section 4.2.1, as MATLAB's
//! `feedforwardnet` (hidden layers `tansig`, output `purelin`, inputs and target through
//! `mapminmax`, weights initialised by `initnw`).
//!
//! [`Mlp::eval`] and [`Mlp::eval_with_input_gradient`] take and return physical units (the
//! normalisation is inside) and allocate nothing: the stability code calls them at every
//! sample for psi, d psi / dx and d psi / dv (paper eq. 14 and 15).
//!
//! # Parameter layout
//! The weights and biases are one flat, contiguous `Vec<f64>`, layer after layer (the hidden
//! layers in order, then the output). A layer with `fan_in` inputs and `width` neurons stores
//! its weight matrix input-major (`W[j][i]`, neuron `j`, input `i`, at `i * width + j`, so the
//! neurons of one input are contiguous and the forward pass vectorises over neurons), then
//! its `width` biases. [`Layout::n_params`] gives the total.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::norm::{MinMaxScaler, Normaliser};

/// Largest number of network inputs supported (the paper uses 1 or 2).
pub const MAX_INPUTS: usize = 8;
/// Largest total number of hidden neurons, summed over the hidden layers. Evaluation keeps the
/// activations on the stack, which is what this bound is for.
pub const MAX_HIDDEN_NEURONS: usize = 256;
/// Lanes of the blocked loops: neurons are processed this many at a time.
const LANES: usize = 8;

/// Errors building a network.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MlpError {
    /// Number of inputs out of range.
    #[error("network has {found} inputs; between 1 and {MAX_INPUTS} are allowed")]
    InputCount {
        /// Inputs asked for.
        found: usize,
    },
    /// No hidden layer was given.
    #[error("network has no hidden layer; at least one is required")]
    NoHiddenLayer,
    /// A hidden layer with no neuron.
    #[error("hidden layer {layer} has 0 neurons; each hidden layer needs at least 1")]
    EmptyLayer {
        /// Index of the hidden layer.
        layer: usize,
    },
    /// Too many hidden neurons in total.
    #[error(
        "network has {found} hidden neurons in total; at most {MAX_HIDDEN_NEURONS} are allowed"
    )]
    TooManyNeurons {
        /// Total asked for.
        found: usize,
    },
    /// Weight vector of the wrong length for the layout.
    #[error("network layout needs {expected} weights and biases, {found} were given")]
    ParamCount {
        /// Length the layout needs.
        expected: usize,
        /// Length given.
        found: usize,
    },
    /// A weight or bias is NaN or infinite.
    #[error("weight {index} is {value}; weights must be finite")]
    NonFinite {
        /// Index in the flat parameter vector.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// Input normalisation of the wrong width.
    #[error("input normalisation has {found} columns; the network has {expected} inputs")]
    NormWidth {
        /// Number of inputs of the network.
        expected: usize,
        /// Columns of the normalisation given.
        found: usize,
    },
}

/// Shape of a network: number of inputs and hidden layer widths (one linear output).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Layout {
    n_inputs: usize,
    hidden: Vec<usize>,
    /// Start of each layer's parameters (hidden layers, then output), and the total at the end.
    offsets: Vec<usize>,
}

impl Layout {
    /// A network with `n_inputs` inputs, hidden layers of the given widths, one output.
    pub fn new(n_inputs: usize, hidden: &[usize]) -> Result<Self, MlpError> {
        if n_inputs == 0 || n_inputs > MAX_INPUTS {
            return Err(MlpError::InputCount { found: n_inputs });
        }
        if hidden.is_empty() {
            return Err(MlpError::NoHiddenLayer);
        }
        if let Some(layer) = hidden.iter().position(|&w| w == 0) {
            return Err(MlpError::EmptyLayer { layer });
        }
        let total: usize = hidden.iter().fold(0usize, |a, &w| a.saturating_add(w));
        if total > MAX_HIDDEN_NEURONS {
            return Err(MlpError::TooManyNeurons { found: total });
        }
        let mut offsets = Vec::with_capacity(hidden.len() + 2);
        let mut fan_in = n_inputs;
        let mut p = 0;
        for &w in hidden.iter().chain(std::iter::once(&1)) {
            offsets.push(p);
            p += w * fan_in + w;
            fan_in = w;
        }
        offsets.push(p);
        Ok(Self {
            n_inputs,
            hidden: hidden.to_vec(),
            offsets,
        })
    }

    /// Number of inputs.
    pub fn n_inputs(&self) -> usize {
        self.n_inputs
    }

    /// Widths of the hidden layers.
    pub fn hidden(&self) -> &[usize] {
        &self.hidden
    }

    /// All layer sizes, MATLAB style: `[n_inputs, hidden..., 1]`.
    pub fn layer_sizes(&self) -> Vec<usize> {
        let mut v = Vec::with_capacity(self.hidden.len() + 2);
        v.push(self.n_inputs);
        v.extend_from_slice(&self.hidden);
        v.push(1);
        v
    }

    /// Number of weights and biases.
    pub fn n_params(&self) -> usize {
        self.offsets[self.offsets.len() - 1]
    }

    /// Offset of the output layer's parameters.
    fn output_offset(&self) -> usize {
        self.offsets[self.hidden.len()]
    }
}

/// MATLAB's `tansig`, `2 / (1 + exp(-2 n)) - 1`, which is `tanh(n)`.
///
/// Written without branches or library calls so that the loops over neurons vectorise: it
/// is `(1 - e) / (1 + e)` with `e = exp(-2 |n|)` from a degree-13 Taylor polynomial after
/// reduction by powers of 2, summed by Estrin's scheme. Absolute error is below 4e-16 on the whole line (relative error
/// near 0 is larger, which does not matter to a sum of activations). `tansig(NaN)` is NaN.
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
    acts: [f64; MAX_HIDDEN_NEURONS],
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
fn forward(layout: &Layout, params: &[f64], u: &[f64], acts: &mut [f64]) -> f64 {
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
fn backward(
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

/// One hidden layer from packed parameters (see `Mlp::packed`), neurons `LANES` at a time,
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

/// Normalised outputs for rows of normalised inputs (`inputs` row-major, one output per row
/// into `out`); with `jacobian`, also the rows of d out / d params (row-major). This is the
/// trainer's inner loop; it picks the AVX-512F or AVX2 build once per call if the CPU has it
/// (no FMA in any build, so all give the same bits).
pub(crate) fn batch(
    layout: &Layout,
    params: &[f64],
    inputs: &[f64],
    out: &mut [f64],
    jacobian: Option<&mut [f64]>,
) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the function only needs AVX-512F, which the CPU was just found to have.
            unsafe { batch_avx512(layout, params, inputs, out, jacobian) };
            return;
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the function only needs AVX2, which the CPU was just found to have.
            unsafe { batch_avx2(layout, params, inputs, out, jacobian) };
            return;
        }
    }
    batch_portable(layout, params, inputs, out, jacobian);
}

/// [`batch_portable`] compiled for AVX-512F, without FMA (same rounding, same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn batch_avx512(
    layout: &Layout,
    params: &[f64],
    inputs: &[f64],
    out: &mut [f64],
    jacobian: Option<&mut [f64]>,
) {
    batch_portable(layout, params, inputs, out, jacobian);
}

/// [`batch_portable`] compiled for AVX2, without FMA (same rounding, same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn batch_avx2(
    layout: &Layout,
    params: &[f64],
    inputs: &[f64],
    out: &mut [f64],
    jacobian: Option<&mut [f64]>,
) {
    batch_portable(layout, params, inputs, out, jacobian);
}

#[inline(always)]
fn batch_portable(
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

/// `d out / d input` in physical units, of length [`Mlp::n_inputs`]; dereferences to `[f64]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputGradient {
    len: usize,
    values: [f64; MAX_INPUTS],
}

impl std::ops::Deref for InputGradient {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        &self.values[..self.len]
    }
}

/// A trained (or freshly initialised) network with its normalisation: physical units in and out.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    layout: Layout,
    params: Vec<f64>,
    input_norm: Normaliser,
    output_norm: MinMaxScaler,
    /// Single hidden layer only (else empty): the parameters regrouped for evaluation, per
    /// block of `LANES` neurons `[w_input0; LANES], ..., [bias; LANES], [w_out; LANES]`,
    /// the last block padded with zero neurons, then the output bias.
    packed: Vec<f64>,
}

/// The single-hidden-layer parameters regrouped by blocks of neurons (see `Mlp::packed`).
fn pack(layout: &Layout, params: &[f64]) -> Vec<f64> {
    if layout.hidden.len() != 1 {
        return Vec::new();
    }
    let (n, h) = (layout.n_inputs, layout.hidden[0]);
    let blocks = h.div_ceil(LANES);
    let stride = (n + 2) * LANES;
    let mut packed = vec![0.0; blocks * stride + 1];
    for j in 0..h {
        let (b, k) = (j / LANES, j % LANES);
        let base = b * stride + k;
        for i in 0..n {
            packed[base + i * LANES] = params[i * h + j];
        }
        packed[base + n * LANES] = params[n * h + j];
        packed[base + (n + 1) * LANES] = params[n * h + h + j];
    }
    packed[blocks * stride] = params[n * h + 2 * h];
    packed
}

impl Mlp {
    /// Assembles a network; checks the parameter count, their finiteness and the
    /// normalisation width.
    pub fn new(
        layout: Layout,
        params: Vec<f64>,
        input_norm: Normaliser,
        output_norm: MinMaxScaler,
    ) -> Result<Self, MlpError> {
        if params.len() != layout.n_params() {
            return Err(MlpError::ParamCount {
                expected: layout.n_params(),
                found: params.len(),
            });
        }
        if let Some((index, &value)) = params.iter().enumerate().find(|(_, p)| !p.is_finite()) {
            return Err(MlpError::NonFinite { index, value });
        }
        if input_norm.len() != layout.n_inputs {
            return Err(MlpError::NormWidth {
                expected: layout.n_inputs,
                found: input_norm.len(),
            });
        }
        Ok(Self {
            packed: pack(&layout, &params),
            layout,
            params,
            input_norm,
            output_norm,
        })
    }

    /// A network initialised as MATLAB's `initnw` (Nguyen-Widrow) from `seed` (ChaCha8).
    ///
    /// Hidden layers: each neuron's weight row is a random direction (uniform in [-1, 1],
    /// normalised) of magnitude `2 * 0.7 * S^(1/R)` (S neurons, R non-constant inputs, 2 for
    /// the `tansig` active range [-2, 2]), biases spread evenly over the same magnitude with
    /// the sign of the first weight, so the neurons' active regions tile the normalised input
    /// range; inputs that are constant in the normalisation get weight 0. Output layer
    /// (`purelin`): uniform in [-1, 1], as `initnw` does for an unbounded active range.
    pub fn nguyen_widrow(
        layout: Layout,
        input_norm: Normaliser,
        output_norm: MinMaxScaler,
        seed: u64,
    ) -> Result<Self, MlpError> {
        if input_norm.len() != layout.n_inputs {
            return Err(MlpError::NormWidth {
                expected: layout.n_inputs,
                found: input_norm.len(),
            });
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut params = vec![0.0; layout.n_params()];
        let mut active: Vec<bool> = input_norm
            .columns()
            .iter()
            .map(|c| !c.is_constant())
            .collect();
        let mut fan_in = layout.n_inputs;
        for (l, &s) in layout.hidden.iter().enumerate() {
            let p = layout.offsets[l];
            let r = active.iter().filter(|&&a| a).count();
            let (weights, rest) = params[p..].split_at_mut(s * fan_in);
            let bias = &mut rest[..s];
            if r == 0 {
                for b in bias.iter_mut() {
                    *b = rng.random_range(-1.0..=1.0);
                }
            } else {
                let magnitude = 0.7 * (s as f64).powf(1.0 / r as f64);
                let mut row = vec![0.0; fan_in];
                for j in 0..s {
                    for (i, x) in row.iter_mut().enumerate() {
                        *x = if active[i] {
                            rng.random_range(-1.0..=1.0)
                        } else {
                            0.0
                        };
                    }
                    let norm = row.iter().map(|x| x * x).sum::<f64>().sqrt();
                    let first = active.iter().position(|&a| a).map_or(0.0, |i| row[i]);
                    for (i, &x) in row.iter().enumerate() {
                        let dir = if norm > 0.0 { x / norm } else { 0.0 };
                        weights[i * s + j] = 2.0 * magnitude * dir;
                    }
                    let spread = if s == 1 {
                        0.0
                    } else {
                        -1.0 + 2.0 * j as f64 / (s - 1) as f64
                    };
                    let sign = if first < 0.0 { -1.0 } else { 1.0 };
                    bias[j] = 2.0 * magnitude * spread * sign;
                }
            }
            active = vec![true; s];
            fan_in = s;
        }
        let po = layout.output_offset();
        for x in &mut params[po..] {
            *x = rng.random_range(-1.0..=1.0);
        }
        Self::new(layout, params, input_norm, output_norm)
    }

    /// The network's shape.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Number of inputs.
    pub fn n_inputs(&self) -> usize {
        self.layout.n_inputs
    }

    /// The flat weights and biases (layout in the module doc).
    pub fn params(&self) -> &[f64] {
        &self.params
    }

    /// Input normalisation.
    pub fn input_norm(&self) -> &Normaliser {
        &self.input_norm
    }

    /// Output (target) normalisation.
    pub fn output_norm(&self) -> &MinMaxScaler {
        &self.output_norm
    }

    /// Replaces the parameters (same checks as [`Mlp::new`]).
    pub fn set_params(&mut self, params: Vec<f64>) -> Result<(), MlpError> {
        let checked = Self::new(
            self.layout.clone(),
            params,
            self.input_norm.clone(),
            self.output_norm,
        )?;
        *self = checked;
        Ok(())
    }

    /// The same function under another normalisation: the first layer and the output layer
    /// are re-expressed so that `eval` is unchanged (up to rounding) wherever the new
    /// normalisation keeps the information, i.e. unless a column that varied becomes constant.
    ///
    /// This is how a warm start takes data beyond the old `min`/`max`: widen the ranges, then
    /// continue training from the re-expressed weights.
    pub fn renormalised(
        &self,
        input_norm: Normaliser,
        output_norm: MinMaxScaler,
    ) -> Result<Self, MlpError> {
        let layout = &self.layout;
        if input_norm.len() != layout.n_inputs {
            return Err(MlpError::NormWidth {
                expected: layout.n_inputs,
                found: input_norm.len(),
            });
        }
        let mut params = self.params.clone();
        // u_old = a * u_new + d for each input.
        let w = layout.hidden[0];
        for (i, (old, new)) in self
            .input_norm
            .columns()
            .iter()
            .zip(input_norm.columns())
            .enumerate()
        {
            let (a, d) = if old.is_constant() || new.is_constant() {
                (0.0, 0.0)
            } else {
                (
                    old.forward_slope() * new.inverse_slope(),
                    (new.centre() - old.centre()) * old.forward_slope(),
                )
            };
            for j in 0..w {
                let wij = params[i * w + j];
                params[layout.n_inputs * w + j] += wij * d;
                params[i * w + j] = wij * a;
            }
        }
        // y_new = g * y_old + q.
        let (old, new) = (&self.output_norm, &output_norm);
        let g = new.forward_slope() * old.inverse_slope();
        let q = (old.centre() - new.centre()) * new.forward_slope();
        let po = layout.output_offset();
        let last = layout.hidden[layout.hidden.len() - 1];
        for x in &mut params[po..po + last] {
            *x *= g;
        }
        params[po + last] = params[po + last] * g + q;
        Self::new(layout.clone(), params, input_norm, output_norm)
    }

    #[inline(always)]
    fn normalise_input(&self, x: &[f64]) -> [f64; MAX_INPUTS] {
        assert_eq!(x.len(), self.layout.n_inputs, "number of network inputs");
        let mut u = [0.0; MAX_INPUTS];
        for ((ui, &xi), c) in u.iter_mut().zip(x).zip(self.input_norm.columns()) {
            *ui = c.forward(xi);
        }
        u
    }

    /// psi(x): the network output in physical units for an input in physical units.
    ///
    /// # Panics
    /// If `x.len()` is not [`Mlp::n_inputs`].
    #[inline]
    pub fn eval(&self, x: &[f64]) -> f64 {
        assert_eq!(x.len(), self.layout.n_inputs, "number of network inputs");
        if self.layout.hidden.len() == 1 {
            match x.len() {
                1 => self.single_layer::<false, 1>(x).0,
                2 => self.single_layer::<false, 2>(x).0,
                _ => self.single_layer::<false, MAX_INPUTS>(x).0,
            }
        } else {
            let u = self.normalise_input(x);
            let mut acts = [0.0; MAX_HIDDEN_NEURONS];
            let y = forward(&self.layout, &self.params, &u[..x.len()], &mut acts);
            self.output_norm.inverse(y)
        }
    }

    /// psi(x) and d psi / d x (one entry per input), both in physical units.
    ///
    /// # Panics
    /// If `x.len()` is not [`Mlp::n_inputs`].
    #[inline]
    pub fn eval_with_input_gradient(&self, x: &[f64]) -> (f64, InputGradient) {
        let n = self.layout.n_inputs;
        assert_eq!(x.len(), n, "number of network inputs");
        let mut g = InputGradient {
            len: n,
            values: [0.0; MAX_INPUTS],
        };
        if self.layout.hidden.len() == 1 {
            let y = match n {
                1 => {
                    let (y, d) = self.single_layer::<true, 1>(x);
                    g.values[..1].copy_from_slice(&d);
                    y
                }
                2 => {
                    let (y, d) = self.single_layer::<true, 2>(x);
                    g.values[..2].copy_from_slice(&d);
                    y
                }
                _ => {
                    let (y, d) = self.single_layer::<true, MAX_INPUTS>(x);
                    g.values = d;
                    y
                }
            };
            return (y, g);
        }
        let u = self.normalise_input(x);
        let u = &u[..n];
        let mut ws = Workspace::new();
        let y = forward(&self.layout, &self.params, u, &mut ws.acts);
        backward(
            &self.layout,
            &self.params,
            u,
            &mut ws,
            None,
            Some(&mut g.values[..n]),
        );
        let out_slope = self.output_norm.inverse_slope();
        for (gi, c) in g.values[..n].iter_mut().zip(self.input_norm.columns()) {
            *gi *= out_slope * c.forward_slope();
        }
        (self.output_norm.inverse(y), g)
    }

    /// One hidden layer: output and (if `GRAD`) input gradient, physical units, for `N`
    /// inputs (`N == MAX_INPUTS` serves any count up to it). Picks an AVX-512F or AVX2 build
    /// if the CPU has it (no FMA in any build, so all give the same bits).
    #[inline(always)]
    fn single_layer<const GRAD: bool, const N: usize>(&self, x: &[f64]) -> (f64, [f64; N]) {
        #[cfg(target_arch = "x86_64")]
        if !GRAD && std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the function only needs AVX-512F, which the CPU was just found to have.
            return unsafe { self.single_layer_avx512::<GRAD, N>(x) };
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the function only needs AVX2, which the CPU was just found to have.
            return unsafe { self.single_layer_avx2::<GRAD, N>(x) };
        }
        self.single_layer_portable::<GRAD, N>(x)
    }

    /// [`Mlp::single_layer_portable`] compiled for AVX-512F (used without the gradient only:
    /// with it, this build measured slower than AVX2). No FMA, same bits.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn single_layer_avx512<const GRAD: bool, const N: usize>(&self, x: &[f64]) -> (f64, [f64; N]) {
        self.single_layer_portable::<GRAD, N>(x)
    }

    /// [`Mlp::single_layer_portable`] compiled for AVX2 (4 lanes instead of SSE2's 2).
    /// No FMA: every operation rounds as in the portable code, so the bits are the same.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn single_layer_avx2<const GRAD: bool, const N: usize>(&self, x: &[f64]) -> (f64, [f64; N]) {
        self.single_layer_portable::<GRAD, N>(x)
    }

    /// Normalises the input, runs [`packed_pass`], maps the results to physical units.
    #[inline(always)]
    fn single_layer_portable<const GRAD: bool, const N: usize>(
        &self,
        x: &[f64],
    ) -> (f64, [f64; N]) {
        let n = if N < MAX_INPUTS { N } else { x.len() };
        let mut u = [0.0; N];
        for ((ui, &xi), c) in u.iter_mut().zip(&x[..n]).zip(self.input_norm.columns()) {
            *ui = c.forward(xi);
        }
        let (y, g) = packed_pass::<GRAD, N>(&self.packed, n, &u, None);
        let mut grad = [0.0; N];
        if GRAD {
            let out_slope = self.output_norm.inverse_slope();
            for ((gp, gn), c) in grad.iter_mut().zip(&g).zip(self.input_norm.columns()) {
                *gp = gn * (out_slope * c.forward_slope());
            }
        }
        (self.output_norm.inverse(y), grad)
    }

    /// Network output in normalised units for a normalised input, by the general (any depth)
    /// path; with `grad`, also d out / d params. This is what the trainer differentiates.
    #[inline]
    pub(crate) fn forward_normalised(
        layout: &Layout,
        params: &[f64],
        u: &[f64],
        ws: &mut Workspace,
        grad: Option<&mut [f64]>,
    ) -> f64 {
        let y = forward(layout, params, u, &mut ws.acts);
        if grad.is_some() {
            backward(layout, params, u, ws, grad, None);
        }
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn net(hidden: &[usize], n_in: usize, seed: u64) -> Mlp {
        let ranges: Vec<_> = (0..n_in)
            .map(|i| MinMaxScaler::from_range(-1.0 - i as f64, 2.0).expect("valid"))
            .collect();
        let layout = Layout::new(n_in, hidden).expect("valid layout");
        Mlp::nguyen_widrow(
            layout,
            Normaliser::new(ranges),
            MinMaxScaler::from_range(-3.0, 5.0).expect("valid"),
            seed,
        )
        .expect("valid net")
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

    #[test]
    fn fast_path_equals_general_path_bitwise() {
        for n_in in [1, 2, 3] {
            for &h in &[1, 7, 8, 13, 20] {
                let m = net(&[h], n_in, h as u64);
                let x = [0.3, -0.7, 1.1];
                let x = &x[..n_in];
                let u = m.normalise_input(x);
                let mut ws = Workspace::new();
                let y = forward(&m.layout, &m.params, &u[..n_in], &mut ws.acts);
                let mut ig = [0.0; 3];
                backward(
                    &m.layout,
                    &m.params,
                    &u[..n_in],
                    &mut ws,
                    None,
                    Some(&mut ig[..n_in]),
                );
                let general = m.output_norm.inverse(y);
                let (fast, fg) = m.eval_with_input_gradient(x);
                assert_eq!(general.to_bits(), m.eval(x).to_bits());
                assert_eq!(general.to_bits(), fast.to_bits());
                let (portable, pg) = m.single_layer_portable::<true, MAX_INPUTS>(x);
                assert_eq!(general.to_bits(), portable.to_bits());
                for i in 0..n_in {
                    let s =
                        m.output_norm.inverse_slope() * m.input_norm.columns()[i].forward_slope();
                    assert_eq!((ig[i] * s).to_bits(), fg[i].to_bits());
                    assert_eq!(fg[i].to_bits(), pg[i].to_bits());
                }
            }
        }
    }

    #[test]
    fn batch_equals_general_path_bitwise() {
        for (n_in, hidden) in [
            (1, vec![9]),
            (2, vec![8]),
            (2, vec![13]),
            (3, vec![5]),
            (2, vec![4, 3]),
        ] {
            let m = net(&hidden, n_in, 3);
            let inputs: Vec<f64> = (0..7 * n_in)
                .map(|k| -1.1 + 0.37 * k as f64 % 2.2)
                .collect();
            let np = m.layout.n_params();
            let (mut out, mut jac) = (vec![0.0; 7], vec![0.0; 7 * np]);
            batch(&m.layout, &m.params, &inputs, &mut out, Some(&mut jac));
            let mut out2 = vec![0.0; 7];
            batch_portable(&m.layout, &m.params, &inputs, &mut out2, None);
            let mut ws = Workspace::new();
            for r in 0..7 {
                let u = &inputs[r * n_in..(r + 1) * n_in];
                let mut g = vec![0.0; np];
                let y = Mlp::forward_normalised(&m.layout, &m.params, u, &mut ws, Some(&mut g));
                assert_eq!(y.to_bits(), out[r].to_bits());
                assert_eq!(y.to_bits(), out2[r].to_bits());
                assert_eq!(g, jac[r * np..(r + 1) * np].to_vec(), "{hidden:?} row {r}");
            }
        }
    }

    #[test]
    fn layout_counts_parameters() {
        let l = Layout::new(2, &[10]).expect("valid");
        assert_eq!(l.n_params(), 2 * 10 + 10 + 10 + 1);
        let l = Layout::new(1, &[4, 3]).expect("valid");
        assert_eq!(l.n_params(), (4 + 4) + (12 + 3) + (3 + 1));
        assert_eq!(l.layer_sizes(), vec![1, 4, 3, 1]);
        assert!(matches!(
            Layout::new(0, &[3]),
            Err(MlpError::InputCount { .. })
        ));
        assert!(matches!(Layout::new(2, &[]), Err(MlpError::NoHiddenLayer)));
        assert!(matches!(
            Layout::new(2, &[3, 0]),
            Err(MlpError::EmptyLayer { layer: 1 })
        ));
        assert!(matches!(
            Layout::new(2, &[200, 100]),
            Err(MlpError::TooManyNeurons { found: 300 })
        ));
    }

    #[test]
    fn nguyen_widrow_is_deterministic_and_spread() {
        let a = net(&[10], 1, 42);
        let b = net(&[10], 1, 42);
        let c = net(&[10], 1, 43);
        assert_eq!(a.params, b.params);
        assert_ne!(a.params, c.params);
        // One input: |w| = 2 * 0.7 * S, biases spread over [-|w|, |w|].
        for j in 0..10 {
            assert!((a.params[j].abs() - 14.0).abs() < 1e-12);
        }
    }
}
