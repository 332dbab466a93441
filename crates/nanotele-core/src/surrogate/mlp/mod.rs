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
//!
//! The module is split by concern: this file holds the network type and its public API,
//! `layout` the parameter layout (and the packed form of a single hidden layer), `kernels`
//! the numeric kernels and their CPU dispatch.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::norm::{MinMaxScaler, Normaliser};

mod batch;
mod kernels;
mod layout;

pub(crate) use batch::{forward_rows, jacobian_t_rows, padded};

/// The trainer's forward pass over rows of normalised inputs (one hidden layer): the path in
/// use, or with `baseline` the auto-vectorised one it replaced on AVX2 (the same bits). For
/// the benchmarks' same-run baseline, not for use.
#[doc(hidden)]
pub fn forward_rows_for_bench(
    layout: &Layout,
    params: &[f64],
    inputs: &[f64],
    out: &mut [f64],
    keep: Option<&mut [f64]>,
    baseline: bool,
) {
    if baseline {
        batch::forward_rows_baseline(layout, params, inputs, out, keep);
    } else {
        forward_rows(layout, params, inputs, out, keep);
    }
}
pub use kernels::tansig;
pub(crate) use kernels::{Workspace, batch};
pub use layout::Layout;

use kernels::{backward, forward, single_layer_value};
use layout::pack;

/// Largest number of network inputs supported (the paper uses 1 or 2).
pub const MAX_INPUTS: usize = 8;
/// Largest total number of hidden neurons, summed over the hidden layers. Evaluation keeps the
/// activations on the stack, which is what this bound is for.
pub const MAX_HIDDEN_NEURONS: usize = 256;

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
                1 => self.single_layer_value::<1>(x),
                2 => self.single_layer_value::<2>(x),
                _ => self.single_layer_value::<MAX_INPUTS>(x),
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
        if self.layout.hidden.len() == 1 {
            return kernels::single_layer_input_gradient(
                &self.packed,
                self.layout.hidden[0],
                &self.input_norm,
                &self.output_norm,
                x,
            );
        }
        self.general_input_gradient(x)
    }

    /// [`Mlp::eval_with_input_gradient`] for more than one hidden layer (out of line, so that
    /// its stack workspace is not in the single-layer path's frame).
    #[inline(never)]
    fn general_input_gradient(&self, x: &[f64]) -> (f64, InputGradient) {
        let n = self.layout.n_inputs;
        let mut g = InputGradient {
            len: n,
            values: [0.0; MAX_INPUTS],
        };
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

    /// [`Mlp::eval_with_input_gradient`] by the kernel before issue 14 (auto-vectorised, AVX2
    /// at most) for a single hidden layer and 1 or 2 inputs, else the same as it; the same bits.
    /// For the benchmarks' same-run baseline, not for use.
    #[doc(hidden)]
    pub fn eval_with_input_gradient_baseline(&self, x: &[f64]) -> (f64, InputGradient) {
        let (p, i, o) = (&self.packed, &self.input_norm, &self.output_norm);
        let mut g = InputGradient {
            len: x.len(),
            values: [0.0; MAX_INPUTS],
        };
        match (self.layout.hidden.len(), self.layout.n_inputs, x.len()) {
            (1, 1, 1) => {
                let (y, d) = kernels::single_layer_portable_gradient::<1>(p, i, o, x);
                g.values[..1].copy_from_slice(&d);
                (y, g)
            }
            (1, 2, 2) => {
                let (y, d) = kernels::single_layer_portable_gradient::<2>(p, i, o, x);
                g.values[..2].copy_from_slice(&d);
                (y, g)
            }
            _ => self.eval_with_input_gradient(x),
        }
    }

    /// [`Mlp::eval_with_input_gradient`] by the AVX2 kernel over whole blocks of 8 neurons
    /// (the kernel before the one over 4-neuron registers) on CPUs with AVX2 and without
    /// AVX-512F, for a single hidden layer and 1 or 2 inputs, else the same as it; the same
    /// bits. For the benchmarks' same-run baseline, not for use.
    #[doc(hidden)]
    pub fn eval_with_input_gradient_blocks(&self, x: &[f64]) -> (f64, InputGradient) {
        let (p, i, o) = (&self.packed, &self.input_norm, &self.output_norm);
        let mut g = InputGradient {
            len: x.len(),
            values: [0.0; MAX_INPUTS],
        };
        match (self.layout.hidden.len(), self.layout.n_inputs, x.len()) {
            (1, 1, 1) => {
                let (y, d) = kernels::single_layer_blocks::<true, 1>(p, i, o, x);
                g.values[..1].copy_from_slice(&d);
                (y, g)
            }
            (1, 2, 2) => {
                let (y, d) = kernels::single_layer_blocks::<true, 2>(p, i, o, x);
                g.values[..2].copy_from_slice(&d);
                (y, g)
            }
            _ => self.eval_with_input_gradient(x),
        }
    }

    /// PROTOTYPE, not for use: [`Mlp::eval_with_input_gradient`] with a rational minimax `tanh`
    /// (max abs error 6.7e-16 against f64 `tanh`, `tansig`'s 3.3e-16 on the same grid; other
    /// bits than the default) where [`Mlp::has_rational_tanh_prototype`], else
    /// [`Mlp::eval_with_input_gradient`] itself. For the benchmark that measures what a cheaper
    /// `tanh` would give.
    #[doc(hidden)]
    pub fn eval_with_input_gradient_rational_tanh(&self, x: &[f64]) -> (f64, InputGradient) {
        if self.layout.hidden.len() != 1 {
            return self.eval_with_input_gradient(x);
        }
        assert_eq!(x.len(), self.layout.n_inputs, "number of network inputs");
        kernels::single_layer_input_gradient_rational(
            &self.packed,
            self.layout.hidden[0],
            &self.input_norm,
            &self.output_norm,
            x,
        )
    }

    /// Whether [`Mlp::eval_with_input_gradient_rational_tanh`] uses the rational `tanh` on this
    /// network and CPU (one hidden layer of 1 to 32 neurons, 2 inputs, AVX2 and FMA without
    /// AVX-512F).
    #[doc(hidden)]
    pub fn has_rational_tanh_prototype(&self) -> bool {
        self.layout.hidden.len() == 1
            && kernels::rational_fits(self.layout.hidden[0], self.layout.n_inputs)
    }

    /// [`Mlp::eval`] by the AVX2 kernel over whole blocks of 8 neurons, as
    /// [`Mlp::eval_with_input_gradient_blocks`]; the same bits. For the benchmarks' same-run
    /// baseline, not for use.
    #[doc(hidden)]
    pub fn eval_blocks(&self, x: &[f64]) -> f64 {
        let (p, i, o) = (&self.packed, &self.input_norm, &self.output_norm);
        match (self.layout.hidden.len(), self.layout.n_inputs, x.len()) {
            (1, 1, 1) => kernels::single_layer_blocks::<false, 1>(p, i, o, x).0,
            (1, 2, 2) => kernels::single_layer_blocks::<false, 2>(p, i, o, x).0,
            _ => self.eval(x),
        }
    }

    /// [`Mlp::eval`] by the kernel before issue 14 (auto-vectorised, AVX-512F or AVX2 at most)
    /// for a single hidden layer and 1 or 2 inputs, else the same as it; the same bits. For the
    /// benchmarks' same-run baseline, not for use.
    #[doc(hidden)]
    pub fn eval_baseline(&self, x: &[f64]) -> f64 {
        let (p, i, o) = (&self.packed, &self.input_norm, &self.output_norm);
        match (self.layout.hidden.len(), self.layout.n_inputs, x.len()) {
            (1, 1, 1) => kernels::single_layer_portable_value::<1>(p, i, o, x),
            (1, 2, 2) => kernels::single_layer_portable_value::<2>(p, i, o, x),
            _ => self.eval(x),
        }
    }

    /// [`kernels::single_layer_value`] on this network (one hidden layer, `N` inputs).
    #[inline(always)]
    fn single_layer_value<const N: usize>(&self, x: &[f64]) -> f64 {
        single_layer_value::<N>(
            &self.packed,
            self.layout.hidden[0],
            &self.input_norm,
            &self.output_norm,
            x,
        )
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
                let (portable, pg) = kernels::single_layer::<true, MAX_INPUTS>(
                    &m.packed,
                    &m.input_norm,
                    &m.output_norm,
                    x,
                );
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
            kernels::batch_portable(&m.layout, &m.params, &inputs, &mut out2, None);
            let mut ws = Workspace::new();
            for r in 0..7 {
                let u = &inputs[r * n_in..(r + 1) * n_in];
                let mut g = vec![0.0; np];
                let y = Mlp::forward_normalised(&m.layout, &m.params, u, &mut ws, Some(&mut g));
                assert_eq!(y.to_bits(), out[r].to_bits());
                assert_eq!(y.to_bits(), out2[r].to_bits());
                assert_eq!(g, jac[r * np..(r + 1) * np].to_vec(), "{hidden:?} row {r}");
            }
            if hidden.len() > 1 {
                continue;
            }
            // the trainer's sample-major kernels: the same bits, rows past the end zero
            let h = hidden[0];
            let ld = 16;
            let (mut out3, mut kept, mut jt) = (
                vec![0.0; 7],
                vec![0.0; h * padded(7)],
                vec![f64::NAN; np * ld],
            );
            forward_rows(&m.layout, &m.params, &inputs, &mut out3, Some(&mut kept));
            jacobian_t_rows(&m.layout, &m.params, &inputs, 7, &kept, &mut jt, ld);
            for r in 0..7 {
                assert_eq!(out3[r].to_bits(), out[r].to_bits(), "{hidden:?} row {r}");
                for k in 0..np {
                    assert_eq!(
                        jt[k * ld + r].to_bits(),
                        jac[r * np + k].to_bits(),
                        "{k} {r}"
                    );
                }
            }
            for k in 0..np {
                assert!(
                    jt[k * ld + 7..k * ld + 8].iter().all(|&x| x == 0.0),
                    "padding"
                );
            }
        }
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
