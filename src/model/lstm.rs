//! A one-layer LSTM with its four gates fused into one weight matrix.
//!
//! `burn::nn::Lstm` runs eight small matmuls per time step (one per gate and input);
//! this layer runs two (input and recurrent, all four gates at once). It also puts
//! the forget-gate bias at 1 (Jozefowicz et al. 2015; `../shared/docs/PAPER-NOTES.md`), which
//! `burn::nn::Lstm` has no option for. The initial state is zero.
//!
//! On the CPU backend [`Lstm::forward`] runs the whole sequence as one fused op
//! (`lstm_op.rs`: forward and backward through time on plain buffers); elsewhere,
//! and as the reference the op is tested against, [`Lstm::forward_steps`] builds it
//! from burn's ops step by step.

use burn::module::Param;
use burn::nn::{Initializer, Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::{sigmoid, tanh};

/// Sizes of an [`Lstm`].
#[derive(Config, Debug)]
pub struct LstmConfig {
    /// Features per input step.
    pub d_input: usize,
    /// Hidden units.
    pub d_hidden: usize,
}

/// One-layer LSTM, gate order (input, forget, cell, output) in the fused matrices.
#[derive(Module, Debug)]
pub struct Lstm {
    /// Input projection of all four gates, with the gate biases: [d_input, 4H].
    pub input: Linear,
    /// Recurrent projection of all four gates, no bias: [H, 4H].
    pub recurrent: Linear,
    /// H.
    pub d_hidden: usize,
}

impl LstmConfig {
    /// Weights U(-1/sqrt(H), 1/sqrt(H)) as in PyTorch/TF defaults; gate biases 0 except
    /// the forget gate's, which starts at 1 so early gradients flow through time.
    pub fn init(&self, device: &Device) -> Lstm {
        let h = self.d_hidden;
        let k = 1.0 / (h as f64).sqrt();
        let init = Initializer::Uniform { min: -k, max: k };
        let mut input = LinearConfig::new(self.d_input, 4 * h)
            .with_initializer(init.clone())
            .init(device);
        let bias: Vec<f32> = (0..4 * h)
            .map(|i| if (h..2 * h).contains(&i) { 1.0 } else { 0.0 })
            .collect();
        input.bias = Some(Param::from_tensor(Tensor::from_data(
            TensorData::new(bias, [4 * h]),
            device,
        )));
        let recurrent = LinearConfig::new(h, 4 * h)
            .with_bias(false)
            .with_initializer(init)
            .init(device);
        Lstm {
            input,
            recurrent,
            d_hidden: h,
        }
    }
}

impl Lstm {
    /// Runs over the sequence, backwards in time when `reverse` (the second direction
    /// of a BiLSTM); outputs stay aligned with the input steps either way.
    ///
    /// x: [B, S, d_input] -> hidden outputs [B, S, H]
    pub fn forward(&self, x: Tensor<3>, reverse: bool) -> Tensor<3> {
        if let Some(bias) = &self.input.bias {
            let inputs = super::lstm_op::LstmInputs {
                x: x.clone(),
                input: self.input.weight.val(),
                bias: bias.val(),
                recurrent: self.recurrent.weight.val(),
            };
            if let Some(out) = super::lstm_op::fused_lstm(inputs, reverse) {
                return out;
            }
        }
        self.forward_steps(x, reverse)
    }

    /// [`forward`](Self::forward) built from burn's ops, step by step: what runs on
    /// backends other than the CPU one, and the reference the fused op is tested
    /// against.
    ///
    /// x: [B, S, d_input] -> hidden outputs [B, S, H]
    pub fn forward_steps(&self, x: Tensor<3>, reverse: bool) -> Tensor<3> {
        let [batch, steps, _] = x.dims();
        let device = x.device();
        let mut hidden: Tensor<2> = Tensor::zeros([batch, self.d_hidden], &device);
        let mut cell: Tensor<2> = Tensor::zeros([batch, self.d_hidden], &device);
        let mut outputs = Vec::with_capacity(steps);
        let order: Vec<usize> = if reverse {
            (0..steps).rev().collect()
        } else {
            (0..steps).collect()
        };
        for t in order {
            // [B, 4H]. The input is sliced per step before projecting: in burn's
            // autodiff the backward of a slice writes into a zero tensor of the whole
            // source, so slicing a projected [B, S, 4H] tensor per step would cost
            // O(S^2 * 4H) in the backward pass; slicing the (narrower, and for G and
            // real clips untracked) input costs far less.
            let x_t = x.clone().narrow(1, t, 1).squeeze_dim::<2>(1);
            let gates = self.input.forward(x_t) + self.recurrent.forward(hidden);
            let mut parts = gates.chunk(4, 1).into_iter();
            let (i, f, g, o) = (
                sigmoid(parts.next().expect("4 gates")),
                sigmoid(parts.next().expect("4 gates")),
                tanh(parts.next().expect("4 gates")),
                sigmoid(parts.next().expect("4 gates")),
            );
            cell = f * cell + i * g;
            hidden = o * tanh(cell.clone());
            outputs.push(hidden.clone());
        }
        if reverse {
            outputs.reverse();
        }
        Tensor::stack(outputs, 1)
    }
}
