//! The generator's LSTM recurrence at batch 1.
//!
//! A step reads the whole [Z + H, 4H] weight matrix (1.3 MB at the default sizes,
//! inside one core's 2 MB L2) for one multiply-add per weight, so it is bound by how
//! fast the cache delivers weights; the panels make that a sequential stream.
//!
//! Splitting the hidden units over two threads, each half in its own core's L2 and
//! the halves meeting once a step, was tried and measured: 31 ms a clip against
//! 1.6 ms on one thread here, as a spin barrier per step waits whenever the VM's
//! second vCPU is descheduled. One thread it is; a batch runs its clips in parallel.

use super::panels::{Panels, matvec_acc};
use crate::model::fastmath::{sigmoid, tanh};

/// The LSTM's weights for the recurrence, gate order (i, f, g, o).
#[derive(Debug, Clone)]
pub struct GateWeights {
    /// H.
    hidden: usize,
    /// [Z + H, 4H] over x_t = [xi_t, hidden_{t-1}].
    step: Panels,
    /// [K, 4H] the label rows, and the [4H] gate biases.
    label: Panels,
    bias: Vec<f32>,
}

impl GateWeights {
    /// From the fused row-major matrices: step [rows, 4H] over [xi, hidden], label
    /// [K, 4H], bias [4H].
    pub fn new(
        hidden: usize,
        (step, step_rows): (&[f32], usize),
        (label, label_rows): (&[f32], usize),
        bias: &[f32],
    ) -> Self {
        GateWeights {
            hidden,
            step: Panels::new(step, step_rows, 4 * hidden),
            label: Panels::new(label, label_rows, 4 * hidden),
            bias: bias.to_vec(),
        }
    }

    /// The label's share of the gates, the same at every step: [4H].
    #[inline(always)]
    fn label_gates<const FMA: bool>(&self, y: &[f32]) -> Vec<f32> {
        let mut gates = self.bias.clone();
        matvec_acc::<FMA>(&mut gates, y, &self.label);
        gates
    }

    /// One step: gates from x = [xi_t, hidden_{t-1}], then the cell,
    /// writing the new hidden values into `out` [U].
    #[inline(always)]
    fn step<const FMA: bool>(
        &self,
        x: &[f32],
        label_gates: &[f32],
        gates: &mut [f32],
        cell: &mut [f32],
        out: &mut [f32],
    ) {
        gates.copy_from_slice(label_gates);
        matvec_acc::<FMA>(gates, x, &self.step);
        lstm_cell(gates, cell, out);
    }
}

/// The LSTM cell of H units from their gate pre-activations [4H] (i, f, g, o):
/// updates the cell and writes the new hidden state.
#[inline(always)]
fn lstm_cell(gates: &[f32], cell: &mut [f32], hidden: &mut [f32]) {
    let h = cell.len();
    let (i, rest) = gates.split_at(h);
    let (f, rest) = rest.split_at(h);
    let (g, o) = rest.split_at(h);
    for k in 0..h {
        let c = sigmoid(f[k]) * cell[k] + sigmoid(i[k]) * tanh(g[k]);
        cell[k] = c;
        hidden[k] = sigmoid(o[k]) * tanh(c);
    }
}

/// The hidden outputs o_1..o_S [S, H] of the recurrence over noise [S, Z] with label
/// y [K], zero initial state.
#[inline(always)]
pub fn run<const FMA: bool>(lstm: &GateWeights, y: &[f32], noise: &[f32], z: usize) -> Vec<f32> {
    let hidden = lstm.hidden;
    let steps = noise.len() / z;
    let label_gates = lstm.label_gates::<FMA>(y);
    let mut out = vec![0.0; steps * hidden];
    let mut x = vec![0.0; z + hidden]; // [xi_t, hidden_{t-1}]
    let (mut gates, mut cell) = (vec![0.0; 4 * hidden], vec![0.0; hidden]);
    for t in 0..steps {
        x[..z].copy_from_slice(&noise[t * z..(t + 1) * z]);
        let row = &mut out[t * hidden..(t + 1) * hidden];
        lstm.step::<FMA>(&x, &label_gates, &mut gates, &mut cell, row);
        x[z..].copy_from_slice(row);
    }
    out
}
