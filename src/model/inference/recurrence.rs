//! The generator's LSTM recurrence at batch 1.
//!
//! The noise is known up front, so its share of every step's gates is one matrix
//! product [S, Z] x [Z, 4H] before the loop (each weight read once, not once a step).
//! A step then reads the whole recurrent [H, 4H] matrix (1 MB at the default sizes,
//! inside one core's 2 MB L2) for one multiply-add per weight, so it is bound by how
//! fast the cache delivers weights; the panels make that a sequential stream.
//!
//! Splitting the hidden units over two threads, each half in its own core's L2 and
//! the halves meeting once a step, was tried and measured: 31 ms a clip against
//! 1.6 ms on one thread here, as a spin barrier per step waits whenever the VM's
//! second vCPU is descheduled. One thread it is; a batch runs its clips in parallel.

use super::panels::{Panels, matvec_acc};
use crate::matmul::{Mat, Parallelism, Src, matmul};
use crate::model::lstm_cell;

/// The LSTM's weights for the recurrence, gate order (i, f, g, o).
#[derive(Debug, Clone)]
pub struct GateWeights {
    /// H.
    hidden: usize,
    /// Z, and the noise rows [Z, 4H] row-major (for the up-front product).
    noise: usize,
    noise_rows: Vec<f32>,
    /// [H, 4H] over hidden_{t-1}.
    recurrent: Panels,
    /// K, [K, 4H] the label rows, and the [4H] gate biases.
    classes: usize,
    label: Panels,
    bias: Vec<f32>,
}

impl GateWeights {
    /// From row-major matrices over the LSTM's inputs: noise [Z, 4H], recurrent
    /// [H, 4H], label [K, 4H], and the bias [4H].
    pub fn new(
        hidden: usize,
        (noise_rows, noise): (&[f32], usize),
        recurrent: &[f32],
        (label, label_rows): (&[f32], usize),
        bias: &[f32],
    ) -> Self {
        GateWeights {
            hidden,
            noise,
            noise_rows: noise_rows.to_vec(),
            recurrent: Panels::new(recurrent, hidden, 4 * hidden),
            classes: label_rows,
            label: Panels::new(label, label_rows, 4 * hidden),
            bias: bias.to_vec(),
        }
    }

    /// Every step's gates before the recurrent term: xi_t W_noise + y_t W_label + b,
    /// y [K] (every step) or [S, K] (one label a step), noise [S, Z] -> [S, 4H].
    fn input_gates<const FMA: bool>(&self, y: &[f32], noise: &[f32]) -> Vec<f32> {
        let g4 = 4 * self.hidden;
        let steps = noise.len() / self.noise;
        let mut gates = if y.len() == self.classes {
            self.label_gates::<FMA>(y).repeat(steps)
        } else {
            debug_assert_eq!(y.len(), steps * self.classes);
            (y.chunks_exact(self.classes))
                .flat_map(|y| self.label_gates::<FMA>(y))
                .collect()
        };
        matmul(
            Mat::rows(&mut gates, g4),
            Src::rows(noise, self.noise),
            Src::rows(&self.noise_rows, g4),
            (steps, self.noise, g4),
            true,
            // Batch-1 calls run one per rayon task already.
            Parallelism::None,
        );
        gates
    }

    /// The label's share of the gates, the same at every step: [4H].
    #[inline(always)]
    fn label_gates<const FMA: bool>(&self, y: &[f32]) -> Vec<f32> {
        let mut gates = self.bias.clone();
        matvec_acc::<FMA>(&mut gates, y, &self.label);
        gates
    }

    /// One step: the recurrent term added to the step's input gates [4H], then the
    /// cell, writing the new hidden values into `out` [H].
    #[inline(always)]
    fn step<const FMA: bool>(
        &self,
        previous: &[f32],
        gates: &mut [f32],
        state: &mut CellState,
        out: &mut [f32],
    ) {
        matvec_acc::<FMA>(gates, previous, &self.recurrent);
        state.advance(gates, out);
    }
}

/// The cell of H units between steps, with the buffers one update writes.
struct CellState {
    cell: Vec<f32>,
    next: Vec<f32>,
    cell_tanh: Vec<f32>,
}

impl CellState {
    /// The zero state.
    fn new(hidden: usize) -> Self {
        CellState {
            cell: vec![0.0; hidden],
            next: vec![0.0; hidden],
            cell_tanh: vec![0.0; hidden],
        }
    }

    /// One update from the gate pre-activations [4H] (activated in place), writing
    /// the new hidden state [H].
    #[inline(always)]
    fn advance(&mut self, gates: &mut [f32], hidden: &mut [f32]) {
        lstm_cell::activate(gates);
        lstm_cell::update(
            gates,
            &self.cell,
            &mut self.next,
            &mut self.cell_tanh,
            hidden,
        );
        std::mem::swap(&mut self.cell, &mut self.next);
    }
}

/// The hidden outputs o_1..o_S [S, H] of the recurrence over noise [S, Z] with label
/// y [K] (or one a step, [S, K]), zero initial state.
#[inline(always)]
pub fn run<const FMA: bool>(lstm: &GateWeights, y: &[f32], noise: &[f32]) -> Vec<f32> {
    let hidden = lstm.hidden;
    let mut gates = lstm.input_gates::<FMA>(y, noise);
    let steps = gates.len() / (4 * hidden);
    let mut out = vec![0.0; steps * hidden];
    let mut previous = vec![0.0; hidden]; // hidden_{t-1}, zero at the start
    let mut state = CellState::new(hidden);
    for (t, step_gates) in gates.chunks_exact_mut(4 * hidden).enumerate() {
        let row = &mut out[t * hidden..(t + 1) * hidden];
        if t == 0 {
            // The state starts at zero: no recurrent term to add.
            state.advance(step_gates, row);
        } else {
            lstm.step::<FMA>(&previous, step_gates, &mut state, row);
        }
        previous.copy_from_slice(row);
    }
    out
}
