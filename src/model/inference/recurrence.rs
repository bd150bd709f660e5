//! The generator's LSTM recurrence, one clip or a few side by side.
//!
//! The noise is known up front, so its share of every step's gates is one matrix
//! product [S, Z] x [Z, 4H] before the loop (each weight read once, not once a step).
//! A step then reads the whole recurrent [H, 4H] matrix (1 MB at the default sizes)
//! for one multiply-add per weight, so it is bound by how fast the caches deliver
//! weights; the panels make that a sequential stream. Clips stepped together share
//! that stream: three 10-second clips of the shipped HDM05 model took 16.8 ms thus
//! against 22.3 ms one after another (one run, a host whose 1 MB L2 does not hold
//! the matrix).
//!
//! Splitting the hidden units over two threads, each half in its own core's L2 and
//! the halves meeting once a step, was tried and measured: 31 ms a clip against
//! 1.6 ms on one thread here, as a spin barrier per step waits whenever the VM's
//! second vCPU is descheduled. One thread it is; a batch runs its clips in parallel.
//!
//! Where 1 MB overflows the L2 cache (some of this project's hosts have 1 MB a
//! core), the matrix streams from L3 at every step. A preview copy of the weights
//! keeps the recurrent matrix in half precision (512 KB), for the studio's slider
//! drags, where a clip is made each frame and the exact one when the drag ends.
//! Both copies are swept back and forth, a step starting where the last one
//! ended ([`Sweep`]), so that the share still in L2 is read first: a 64-frame
//! clip at 30 fps took 0.84-0.89x as long in criterion (BENCHMARKS.md, session 25; a
//! 512 KB L2), the same bits.

use super::panels::{HalfPanels, Panels, Sweep, matvec_acc, matvec_acc_batch};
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
    recurrent: Recurrent,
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
            recurrent: Recurrent::Full(Panels::new(recurrent, hidden, 4 * hidden)),
            classes: label_rows,
            label: Panels::new(label, label_rows, 4 * hidden),
            bias: bias.to_vec(),
        }
    }

    /// The same weights with the recurrent matrix in half precision, where the CPU
    /// reads half-precision floats (x86-64 with AVX2, FMA and F16C); `None` elsewhere.
    pub fn half_recurrent(&self) -> Option<Self> {
        #[cfg(target_arch = "x86_64")]
        if crate::model::fastmath::avx2_fma() && std::is_x86_feature_detected!("f16c") {
            let Recurrent::Full(full) = &self.recurrent else {
                return Some(self.clone());
            };
            // Past half's largest finite value a weight would round to infinity.
            if full.max_abs() > f32::from(half::f16::MAX) {
                return None;
            }
            return Some(GateWeights {
                recurrent: Recurrent::Half(HalfPanels::new(full)),
                ..self.clone()
            });
        }
        None
    }

    /// Every step's gates before the recurrent term: xi_t W_noise + y_t W_label + b,
    /// y [K] (every step) or [S, K] (one label a step), noise [S, Z] -> [S, 4H].
    #[inline(always)]
    fn input_gates<const FMA: bool>(&self, y: &[f32], noise: &[f32]) -> Vec<f32> {
        let g4 = 4 * self.hidden;
        let steps = noise.len() / self.noise;
        let mut gates = if y.len() == self.classes {
            self.label_gates::<FMA>(y).repeat(steps)
        } else {
            debug_assert_eq!(y.len(), steps * self.classes);
            // A plain loop, not an iterator adapter or a closure: those are compiled
            // as functions of their own, without the caller's AVX2 and FMA, where
            // `mul_add` is a libm call (a 10-second timeline ran 4x slower for it).
            let mut gates = Vec::with_capacity(steps * g4);
            for y in y.chunks_exact(self.classes) {
                gates.extend_from_slice(&self.label_gates::<FMA>(y));
            }
            gates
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
}

/// The recurrent matrix, as trained or rounded to half precision.
#[derive(Debug, Clone)]
enum Recurrent {
    Full(Panels),
    /// Made only where the CPU has AVX2, FMA and F16C ([`GateWeights::half_recurrent`]).
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    Half(HalfPanels),
}

impl Recurrent {
    /// `out[b] += x[b] W` for B vectors at once.
    #[inline(always)]
    fn matvec_acc_batch<const FMA: bool, const B: usize>(
        &self,
        out: [&mut [f32]; B],
        x: [&[f32]; B],
        sweep: Sweep,
    ) {
        match self {
            Recurrent::Full(w) => matvec_acc_batch::<FMA, B>(out, x, w, sweep),
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Half` is made only where the CPU has AVX2, FMA and F16C.
            Recurrent::Half(w) => unsafe {
                super::panels::matvec_acc_batch_half::<B>(out, x, w, sweep)
            },
            #[cfg(not(target_arch = "x86_64"))]
            Recurrent::Half(_) => unreachable!("half-precision weights are made on x86-64 alone"),
        }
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

/// The hidden outputs o_1..o_S [S, H] of the recurrence, from a zero state, of each
/// clip (y [K] or one a step [S, K], noise [S, Z]), all of one length. Up to four
/// clips step together, a step reading the recurrent weights once for all; each
/// clip's outputs are the same bit for bit as alone.
#[inline(always)]
pub fn run_batch<const FMA: bool>(lstm: &GateWeights, clips: &[(&[f32], &[f32])]) -> Vec<Vec<f32>> {
    let mut out = Vec::with_capacity(clips.len());
    for group in clips.chunks(4) {
        match *group {
            [a] => out.extend(run_group::<FMA, 1>(lstm, [a])),
            [a, b] => out.extend(run_group::<FMA, 2>(lstm, [a, b])),
            [a, b, c] => out.extend(run_group::<FMA, 3>(lstm, [a, b, c])),
            [a, b, c, d] => out.extend(run_group::<FMA, 4>(lstm, [a, b, c, d])),
            _ => unreachable!("groups of one to four clips"),
        }
    }
    out
}

/// B clips' recurrences side by side. (Loops, not closures or iterator adapters,
/// around anything that computes: see [`GateWeights::input_gates`].)
#[inline(always)]
fn run_group<const FMA: bool, const B: usize>(
    lstm: &GateWeights,
    clips: [(&[f32], &[f32]); B],
) -> [Vec<f32>; B] {
    let (hidden, g4) = (lstm.hidden, 4 * lstm.hidden);
    let mut gates: [Vec<f32>; B] = std::array::from_fn(|_| Vec::new());
    for b in 0..B {
        gates[b] = lstm.input_gates::<FMA>(clips[b].0, clips[b].1);
    }
    let steps = gates[0].len() / g4;
    for g in &gates {
        assert_eq!(g.len(), steps * g4, "clips of one length");
    }
    let mut out: [Vec<f32>; B] = std::array::from_fn(|_| vec![0.0; steps * hidden]);
    // hidden_{t-1}, zero at the start
    let mut previous: [Vec<f32>; B] = std::array::from_fn(|_| vec![0.0; hidden]);
    let mut state: [CellState; B] = std::array::from_fn(|_| CellState::new(hidden));
    for t in 0..steps {
        let at = t * g4..(t + 1) * g4;
        // The state starts at zero: no recurrent term to add at the first step.
        if t > 0 {
            let step_gates = gates.each_mut().map(|g| &mut g[at.clone()]);
            let inputs = previous.each_ref().map(Vec::as_slice);
            // Back and forth over the matrix (see [`Sweep`]).
            lstm.recurrent
                .matvec_acc_batch::<FMA, B>(step_gates, inputs, Sweep::of_step(t));
        }
        for b in 0..B {
            let row = &mut out[b][t * hidden..(t + 1) * hidden];
            state[b].advance(&mut gates[b][at.clone()], row);
            previous[b].copy_from_slice(row);
        }
    }
    out
}
