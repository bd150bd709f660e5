//! One LSTM direction over a whole sequence, forward and backward through time, on
//! plain `f32` buffers: the arithmetic behind [`Lstm`](super::lstm::Lstm)'s fused
//! autodiff op (src/model/lstm_op.rs).
//!
//! Built step by step from burn's ops, an LSTM step is about fifteen tensor ops
//! forward and as many backward, each allocating and recording a graph node; a
//! training iteration runs some 1,500 steps, and the bookkeeping cost more than the
//! arithmetic. Here the input projection of every step is one GEMM before the loop,
//! a step is one GEMM plus the gates in place, and the backward pass is one GEMM per
//! step plus up to three over the whole sequence for the weight and input gradients.
//! The recurrences split the batch between rayon's threads, each group of sequences
//! stepping through time on its own, with no meeting point per step; the gate loops
//! are compiled for AVX2 + FMA as well and picked at run time.
//!
//! Layout: sequences are batch-major, [B, S, *], as burn's tensors are; the gates of
//! (b, t) are row b * S + t of [B * S, 4H], in the gate order (i, f, g, o).

use rayon::prelude::*;

use super::fastmath::simd_dispatch;
use super::lstm_cell;
use crate::matmul::{Mat, Parallelism, Src, matmul, product};

/// Training batches are large enough to share between rayon's threads.
const THREADS: Parallelism = Parallelism::Rayon(0);
/// One step's product is too small to share: handing it to rayon and back each step
/// cost more than the second core gave. The threads take groups of sequences
/// instead, each running its own recurrence.
const STEP_THREADS: Parallelism = Parallelism::None;

/// Sizes of one LSTM direction over a batch of sequences.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LstmShape {
    /// B.
    pub batch: usize,
    /// S.
    pub steps: usize,
    /// I, features per input step.
    pub input: usize,
    /// H.
    pub hidden: usize,
}

/// Weights as burn's `Linear` holds them: y = x W + b.
#[derive(Debug, Clone, Copy)]
pub struct LstmWeights<'a> {
    /// [I, 4H].
    pub input: &'a [f32],
    /// [4H].
    pub bias: &'a [f32],
    /// [H, 4H].
    pub recurrent: &'a [f32],
}

/// What the forward pass keeps for the backward pass.
#[derive(Debug, Clone)]
pub struct LstmTape {
    /// Gate activations [B * S, 4H]: sigmoid(i), sigmoid(f), tanh(g), sigmoid(o).
    gates: Vec<f32>,
    /// Cell states [B * S, H].
    cells: Vec<f32>,
    /// tanh of the cell states [B * S, H].
    cells_tanh: Vec<f32>,
}

/// Gradients of what the layer reads, each `None` where it was not asked for.
#[derive(Debug, Clone)]
pub struct LstmGrads {
    /// [B, S, I].
    pub x: Option<Vec<f32>>,
    /// [I, 4H].
    pub input: Option<Vec<f32>>,
    /// [4H].
    pub bias: Option<Vec<f32>>,
    /// [H, 4H].
    pub recurrent: Option<Vec<f32>>,
}

/// Which gradients [`backward`] computes. The graph asks only for those of tracked
/// tensors: none for x when it is data (the first layer of C and D, the noise of G),
/// none for the weights of a network held constant (D while G trains). Each skipped
/// one saves a [B*S, 4H]-sized matrix product.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Wanted {
    pub x: bool,
    pub input: bool,
    pub bias: bool,
    pub recurrent: bool,
}

impl Wanted {
    pub const ALL: Wanted = Wanted {
        x: true,
        input: true,
        bias: true,
        recurrent: true,
    };
}

impl LstmShape {
    fn rows(&self) -> usize {
        self.batch * self.steps
    }

    /// The time steps in the order they are processed.
    fn order(&self, reverse: bool) -> Vec<usize> {
        if reverse {
            (0..self.steps).rev().collect()
        } else {
            (0..self.steps).collect()
        }
    }
}

/// Runs the layer (zero initial state), backwards in time when `reverse`.
///
/// x: [B, S, I] -> hidden outputs [B, S, H], and the tape for [`backward`]
pub fn forward(
    shape: LstmShape,
    w: LstmWeights<'_>,
    x: &[f32],
    reverse: bool,
) -> (Vec<f32>, LstmTape) {
    let LstmShape {
        batch,
        steps,
        input,
        hidden: h,
    } = shape;
    let (rows, g4) = (shape.rows(), 4 * h);
    assert_eq!(x.len(), rows * input, "x is [B, S, I]");
    // Every step's input projection at once: [B*S, I] x [I, 4H], plus the bias.
    let mut gates = w.bias.repeat(rows);
    matmul(
        Mat::rows(&mut gates, g4),
        Src::rows(x, input),
        Src::rows(w.input, g4),
        (rows, input, g4),
        true,
        THREADS,
    );
    let mut out = vec![0.0; rows * h];
    let mut cells = vec![0.0; rows * h];
    let mut cells_tanh = vec![0.0; rows * h];
    // The recurrence, one group of sequences per thread. Batch-major rows make each
    // group's rows one contiguous block of every buffer.
    let order = shape.order(reverse);
    let group = batch.div_ceil(rayon::current_num_threads()).max(1);
    gates
        .par_chunks_mut(group * steps * g4)
        .zip(out.par_chunks_mut(group * steps * h))
        .zip(cells.par_chunks_mut(group * steps * h))
        .zip(cells_tanh.par_chunks_mut(group * steps * h))
        .for_each(|(((gates, out), cells), cells_tanh)| {
            let chunk = Recurrence {
                batch: out.len() / (steps * h),
                steps,
                h,
                recurrent: w.recurrent,
                order: &order,
            };
            forward_steps(chunk, gates, out, cells, cells_tanh);
        });
    (
        out,
        LstmTape {
            gates,
            cells,
            cells_tanh,
        },
    )
}

/// What one thread's share of a recurrence reads: `batch` sequences of `steps`
/// steps, the recurrent weights (U [H, 4H] forward, U^T [4H, H] row-major backward)
/// and the processing order of the steps.
#[derive(Clone, Copy)]
struct Recurrence<'a> {
    batch: usize,
    steps: usize,
    h: usize,
    recurrent: &'a [f32],
    order: &'a [usize],
}

simd_dispatch! {
    /// The forward recurrence over one group of sequences, in place: gates [b*S, 4H]
    /// (the input projections on entry, the activations on return), out, cells and
    /// cells_tanh [b*S, H].
    fn forward_steps(
        r: Recurrence<'_>,
        gates: &mut [f32],
        out: &mut [f32],
        cells: &mut [f32],
        cells_tanh: &mut [f32],
    ) = forward_steps_any
}

/// [`forward_steps`] for whatever target features the caller was compiled with.
#[inline(always)]
fn forward_steps_any(
    r: Recurrence<'_>,
    gates: &mut [f32],
    out: &mut [f32],
    cells: &mut [f32],
    cells_tanh: &mut [f32],
) {
    let Recurrence {
        batch,
        steps,
        h,
        recurrent,
        order,
    } = r;
    let g4 = 4 * h;
    let (step_gates, step_h) = (steps * g4, steps * h); // row strides of one step's rows
    let mut previous: Option<usize> = None;
    let mut c_prev = vec![0.0; h];
    for &t in order {
        if let Some(p) = previous {
            // gates(t) += h(p) U: [b, H] x [H, 4H], rows b * S + t.
            matmul(
                Mat::strided(&mut gates[t * g4..], step_gates),
                Src::strided(&out[p * h..], step_h),
                Src::rows(recurrent, g4),
                (batch, h, g4),
                true,
                STEP_THREADS,
            );
        }
        for b in 0..batch {
            let row = b * steps + t;
            let gate = &mut gates[row * g4..(row + 1) * g4];
            lstm_cell::activate(gate);
            let at = row * h..(row + 1) * h;
            // The state before the step (zero at the first), then this step's.
            match previous {
                Some(p) => c_prev.copy_from_slice(&cells[(b * steps + p) * h..][..h]),
                None => c_prev.fill(0.0),
            }
            let (c_row, tc_row) = (&mut cells[at.clone()], &mut cells_tanh[at.clone()]);
            lstm_cell::update(gate, &c_prev, c_row, tc_row, &mut out[at]);
        }
        previous = Some(t);
    }
}

/// Backpropagation through time: the gradients of a loss with respect to x and the
/// weights, given its gradient with respect to the outputs.
///
/// d_out: [B, S, H] -> [`LstmGrads`] (those `wanted`)
#[allow(clippy::too_many_arguments)] // the saved forward state, passed as it is kept
pub fn backward(
    shape: LstmShape,
    w: LstmWeights<'_>,
    x: &[f32],
    reverse: bool,
    tape: &LstmTape,
    out: &[f32],
    d_out: &[f32],
    wanted: Wanted,
) -> LstmGrads {
    let LstmShape {
        batch,
        steps,
        input,
        hidden: h,
    } = shape;
    let (rows, g4) = (shape.rows(), 4 * h);
    assert_eq!(d_out.len(), rows * h, "d_out is [B, S, H]");
    let order = shape.order(reverse);
    // Pre-activation gate gradients [B*S, 4H], one group of sequences per thread.
    let mut d_gates = vec![0.0; rows * g4];
    // U^T [4H, H] row-major, once: read through strides instead, gemm re-packed the
    // whole matrix at every step (a strided left operand is copied first).
    let mut recurrent_t = vec![0.0; g4 * h];
    for (r, row) in w.recurrent.chunks_exact(g4).enumerate() {
        for (c, &v) in row.iter().enumerate() {
            recurrent_t[c * h + r] = v;
        }
    }
    let group = batch.div_ceil(rayon::current_num_threads()).max(1);
    let (gate_block, h_block) = (group * steps * g4, group * steps * h);
    d_gates
        .par_chunks_mut(gate_block)
        .zip(tape.gates.par_chunks(gate_block))
        .zip(tape.cells.par_chunks(h_block))
        .zip(tape.cells_tanh.par_chunks(h_block))
        .zip(d_out.par_chunks(h_block))
        .for_each(|((((d_gates, gates), cells), cells_tanh), d_out)| {
            let chunk = Recurrence {
                batch: d_out.len() / (steps * h),
                steps,
                h,
                recurrent: &recurrent_t,
                order: &order,
            };
            let tape = TapeChunk {
                gates,
                cells,
                cells_tanh,
            };
            backward_steps(chunk, tape, d_out, d_gates);
        });
    // h(previous step) per row, zero where there is none: U's gradient is its
    // transpose times the gate gradients, summed over every row.
    let d_recurrent = wanted.recurrent.then(|| {
        let mut h_prev = vec![0.0; rows * h];
        for k in 1..steps {
            let (t, p) = (order[k], order[k - 1]);
            for b in 0..batch {
                let (row, prow) = (b * steps + t, b * steps + p);
                h_prev[row * h..(row + 1) * h].copy_from_slice(&out[prow * h..(prow + 1) * h]);
            }
        }
        let h_prev_t = Src::transposed(&h_prev, h);
        product(h_prev_t, Src::rows(&d_gates, g4), (h, rows, g4), THREADS)
    });
    let d_input = wanted.input.then(|| {
        let x_t = Src::transposed(x, input);
        product(x_t, Src::rows(&d_gates, g4), (input, rows, g4), THREADS)
    });
    let d_x = wanted.x.then(|| {
        let w_t = Src::transposed(w.input, g4);
        product(Src::rows(&d_gates, g4), w_t, (rows, g4, input), THREADS)
    });
    let d_bias = wanted.bias.then(|| {
        let mut d_bias = vec![0.0; g4];
        for row in d_gates.chunks(g4) {
            for (s, v) in d_bias.iter_mut().zip(row) {
                *s += v;
            }
        }
        d_bias
    });
    LstmGrads {
        x: d_x,
        input: d_input,
        bias: d_bias,
        recurrent: d_recurrent,
    }
}

/// One group's rows of the forward tape.
#[derive(Clone, Copy)]
struct TapeChunk<'a> {
    gates: &'a [f32],
    cells: &'a [f32],
    cells_tanh: &'a [f32],
}

simd_dispatch! {
    /// The backward recurrence over one group of sequences: d_out [b*S, H] -> the
    /// pre-activation gate gradients d_gates [b*S, 4H].
    fn backward_steps(r: Recurrence<'_>, tape: TapeChunk<'_>, d_out: &[f32], d_gates: &mut [f32]) = backward_steps_any
}

/// [`backward_steps`] for whatever target features the caller was compiled with.
#[inline(always)]
fn backward_steps_any(r: Recurrence<'_>, tape: TapeChunk<'_>, d_out: &[f32], d_gates: &mut [f32]) {
    let Recurrence {
        batch,
        steps,
        h,
        recurrent,
        order,
    } = r;
    let g4 = 4 * h;
    let mut d_h = vec![0.0; batch * h]; // from step t+1 (in processing order) into h(t)
    let mut d_c = vec![0.0; batch * h];
    let mut c_prev = vec![0.0; h];
    for (k, &t) in order.iter().enumerate().rev() {
        let previous = k.checked_sub(1).map(|j| order[j]);
        for b in 0..batch {
            let row = b * steps + t;
            match previous {
                Some(p) => c_prev.copy_from_slice(&tape.cells[(b * steps + p) * h..][..h]),
                None => c_prev.fill(0.0),
            }
            cell_backward(
                &tape.gates[row * g4..(row + 1) * g4],
                &tape.cells_tanh[row * h..(row + 1) * h],
                &c_prev,
                (&d_out[row * h..(row + 1) * h], &d_h[b * h..(b + 1) * h]),
                &mut d_gates[row * g4..(row + 1) * g4],
                &mut d_c[b * h..(b + 1) * h],
            );
        }
        if previous.is_some() {
            // d h(previous) = d gates(t) U^T: [b, 4H] x [4H, H].
            matmul(
                Mat::rows(&mut d_h, h),
                Src::strided(&d_gates[t * g4..], steps * g4),
                Src::rows(recurrent, h),
                (batch, g4, h),
                false,
                STEP_THREADS,
            );
        }
    }
}

/// One row of one step backwards: the gate activations `gates` [4H] (i, f, g, o), the
/// cell's tanh `tc` [H], the cell before the step `c_prev` [H] and the hidden state's
/// gradient (from the output and from the next step) -> the pre-activation gate
/// gradients `d_gates` [4H]; `d_c` [H] carries the cell's gradient one step back, in
/// place.
///
/// Written with `d_gates` indexed as one slice (its four gates h apart) rather than
/// split in four: split, the compiler could not rule out that the quarters overlap
/// and checked at run time, with checks that failed, so the loop ran one float at a
/// time. One slice needs only h >= the vector width.
#[inline(always)]
fn cell_backward(
    gates: &[f32],
    tc: &[f32],
    c_prev: &[f32],
    (d_out, d_h_next): (&[f32], &[f32]),
    d_gates: &mut [f32],
    d_c: &mut [f32],
) {
    let h = d_c.len();
    let (gates, d_gates) = (&gates[..4 * h], &mut d_gates[..4 * h]);
    let (tc, c_prev, d_out, d_h_next) = (&tc[..h], &c_prev[..h], &d_out[..h], &d_h_next[..h]);
    for j in 0..h {
        let (i, f, g, o) = (gates[j], gates[h + j], gates[2 * h + j], gates[3 * h + j]);
        let dh = d_out[j] + d_h_next[j];
        let dc = dh * o * (1.0 - tc[j] * tc[j]) + d_c[j];
        d_gates[j] = dc * g * i * (1.0 - i);
        d_gates[h + j] = dc * c_prev[j] * f * (1.0 - f);
        d_gates[2 * h + j] = dc * i * (1.0 - g * g);
        d_gates[3 * h + j] = dh * tc[j] * o * (1.0 - o);
        d_c[j] = dc * f;
    }
}
