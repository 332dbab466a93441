//! Parameter layout of a network and the packed form of a single hidden layer.
//!
//! # Flat layout
//! The weights and biases are one flat, contiguous `Vec<f64>`, layer after layer (the hidden
//! layers in order, then the output). A layer with `fan_in` inputs and `width` neurons stores
//! its weight matrix input-major (`W[j][i]`, neuron `j`, input `i`, at `i * width + j`, so the
//! neurons of one input are contiguous and the forward pass vectorises over neurons), then
//! its `width` biases. [`Layout::n_params`] gives the total.
//!
//! # Packed single hidden layer
//! For evaluation, a network with one hidden layer of `h` neurons and `n` inputs is regrouped
//! by blocks of [`LANES`] neurons, each block `[w_input0; LANES], ..., [w_input(n-1); LANES],
//! [bias; LANES], [w_out; LANES]` (stride `(n + 2) * LANES`), the last block padded with zero
//! neurons, then the output bias: `ceil(h / LANES) * (n + 2) * LANES + 1` values.

use super::{MAX_HIDDEN_NEURONS, MAX_INPUTS, MlpError};

/// Lanes of the blocked loops: neurons are processed this many at a time.
pub(super) const LANES: usize = 8;

/// Shape of a network: number of inputs and hidden layer widths (one linear output).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Layout {
    pub(super) n_inputs: usize,
    pub(super) hidden: Vec<usize>,
    /// Start of each layer's parameters (hidden layers, then output), and the total at the end.
    pub(super) offsets: Vec<usize>,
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
    pub(super) fn output_offset(&self) -> usize {
        self.offsets[self.hidden.len()]
    }
}

/// The single-hidden-layer parameters regrouped by blocks of neurons (module doc); empty for
/// a network with more than one hidden layer.
pub(super) fn pack(layout: &Layout, params: &[f64]) -> Vec<f64> {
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
