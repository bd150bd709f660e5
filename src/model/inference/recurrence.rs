//! The generator's LSTM recurrence at batch 1, on one thread or split over two.
//!
//! A step reads the whole [Z + H, 4H] weight matrix (1.3 MB at the default sizes)
//! for a handful of multiply-adds per weight, so one core is bound by how fast its
//! cache delivers weights. Split by hidden unit, each half of the matrix stays in one
//! core's L2 and the two halves stream in parallel: a unit's four gates, its cell
//! and its output depend only on the previous hidden state, so the halves meet once
//! per step, to swap the new hidden state. Each output is the same sum in the same
//! order either way, so one thread and two give the same bits.

use std::ops::Range;
use std::sync::atomic::{AtomicU32, AtomicUsize, Ordering};

use super::panels::{Panels, matvec_acc};
use crate::model::fastmath::{sigmoid, tanh};

/// The LSTM weights of one range of hidden units: their four gates' columns.
#[derive(Debug, Clone)]
pub struct LstmHalf {
    /// The hidden units this half computes.
    units: Range<usize>,
    /// [Z + H, 4U] over x_t = [xi_t, hidden_{t-1}], gate-major (i, f, g, o of the
    /// half's U units).
    step: Panels,
    /// [K, 4U] the label rows, and the [4U] gate biases.
    label: Panels,
    bias: Vec<f32>,
}

impl LstmHalf {
    /// Gathers the columns of `units` from the fused matrices: step [rows, 4H] over
    /// [xi, hidden], label [K, 4H], bias [4H], gate order (i, f, g, o).
    pub fn new(
        units: Range<usize>,
        hidden: usize,
        (step, step_rows): (&[f32], usize),
        (label, label_rows): (&[f32], usize),
        bias: &[f32],
    ) -> Self {
        let columns: Vec<usize> = (0..4)
            .flat_map(|gate| units.clone().map(move |u| gate * hidden + u))
            .collect();
        let gather = |w: &[f32], rows: usize| {
            let picked: Vec<f32> = (0..rows)
                .flat_map(|r| columns.iter().map(move |&c| w[r * 4 * hidden + c]))
                .collect();
            Panels::new(&picked, rows, columns.len())
        };
        LstmHalf {
            step: gather(step, step_rows),
            label: gather(label, label_rows),
            bias: columns.iter().map(|&c| bias[c]).collect(),
            units,
        }
    }

    fn width(&self) -> usize {
        self.units.len()
    }

    /// The label's share of this half's gates, the same at every step: [4U].
    #[inline(always)]
    fn label_gates<const FMA: bool>(&self, y: &[f32]) -> Vec<f32> {
        let mut gates = self.bias.clone();
        matvec_acc::<FMA>(&mut gates, y, &self.label);
        gates
    }

    /// One step for this half: gates from x = [xi_t, hidden_{t-1}], then the cell,
    /// writing the half's new hidden values into `out` [U].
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

/// The LSTM cell of U units from their gate pre-activations [4U] (i, f, g, o):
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
/// y [K], zero initial state, on one thread or two.
#[inline(always)]
pub fn run<const FMA: bool>(
    halves: &[LstmHalf; 2],
    y: &[f32],
    noise: &[f32],
    z: usize,
    two_threads: bool,
) -> Vec<f32> {
    let hidden = halves[1].units.end;
    let steps = noise.len() / z;
    let [a, b] = halves;
    if !two_threads {
        let (ga, gb) = (a.label_gates::<FMA>(y), b.label_gates::<FMA>(y));
        let mut out = vec![0.0; steps * hidden];
        let mut x = vec![0.0; z + hidden];
        let (mut gates, mut cells) = (vec![0.0; 4 * hidden], vec![0.0; hidden]);
        for t in 0..steps {
            x[..z].copy_from_slice(&noise[t * z..(t + 1) * z]);
            let row = &mut out[t * hidden..(t + 1) * hidden];
            let (ra, rb) = row.split_at_mut(a.width());
            let (ca, cb) = cells.split_at_mut(a.width());
            a.step::<FMA>(&x, &ga, &mut gates[..4 * a.width()], ca, ra);
            b.step::<FMA>(&x, &gb, &mut gates[..4 * b.width()], cb, rb);
            x[z..].copy_from_slice(row);
        }
        return out;
    }
    // Two threads: the hidden state of the step just done lives in `shared`, each
    // half writing its own units; the barrier orders those writes before the reads.
    let shared: Vec<AtomicU32> = (0..hidden).map(|_| AtomicU32::new(0)).collect();
    let barrier = SpinBarrier::default();
    let (shared, barrier) = (&shared[..], &barrier);
    let (out_a, out_b) = std::thread::scope(|scope| {
        let other = scope.spawn(move || run_half_dispatch::<FMA>(b, y, noise, z, shared, barrier));
        let mine = run_half::<FMA>(a, y, noise, z, shared, barrier);
        (
            mine,
            other.join().expect("the LSTM half thread does not panic"),
        )
    });
    let mut out = Vec::with_capacity(steps * hidden);
    for t in 0..steps {
        out.extend_from_slice(&out_a[t * a.width()..(t + 1) * a.width()]);
        out.extend_from_slice(&out_b[t * b.width()..(t + 1) * b.width()]);
    }
    out
}

/// [`run_half`] on a thread of its own: target features do not carry over into a
/// new thread, so the FMA build is entered again through its own wrapper.
fn run_half_dispatch<const FMA: bool>(
    half: &LstmHalf,
    y: &[f32],
    noise: &[f32],
    z: usize,
    shared: &[AtomicU32],
    barrier: &SpinBarrier,
) -> Vec<f32> {
    #[cfg(target_arch = "x86_64")]
    if FMA {
        // SAFETY: FMA is true only where the caller checked AVX2 and FMA at run time.
        return unsafe { run_half_avx2(half, y, noise, z, shared, barrier) };
    }
    run_half::<false>(half, y, noise, z, shared, barrier)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn run_half_avx2(
    half: &LstmHalf,
    y: &[f32],
    noise: &[f32],
    z: usize,
    shared: &[AtomicU32],
    barrier: &SpinBarrier,
) -> Vec<f32> {
    run_half::<true>(half, y, noise, z, shared, barrier)
}

/// One half's recurrence, meeting the other half at `barrier` every step: its
/// outputs [S, U].
#[inline(always)]
fn run_half<const FMA: bool>(
    half: &LstmHalf,
    y: &[f32],
    noise: &[f32],
    z: usize,
    shared: &[AtomicU32],
    barrier: &SpinBarrier,
) -> Vec<f32> {
    let (hidden, steps) = (shared.len(), noise.len() / z);
    let label_gates = half.label_gates::<FMA>(y);
    let u = half.width();
    let mut out = vec![0.0; steps * u];
    let mut x = vec![0.0; z + hidden];
    let (mut gates, mut cell) = (vec![0.0; 4 * u], vec![0.0; u]);
    for t in 0..steps {
        x[..z].copy_from_slice(&noise[t * z..(t + 1) * z]);
        let mine = &mut out[t * u..(t + 1) * u];
        half.step::<FMA>(&x, &label_gates, &mut gates, &mut cell, mine);
        // Everyone has read the previous state before anyone overwrites it.
        barrier.wait();
        for (slot, v) in shared[half.units.clone()].iter().zip(mine.iter()) {
            slot.store(v.to_bits(), Ordering::Relaxed);
        }
        barrier.wait();
        for (xv, slot) in x[z..].iter_mut().zip(shared) {
            *xv = f32::from_bits(slot.load(Ordering::Relaxed));
        }
    }
    out
}

/// A barrier for two threads that spins (a step is microseconds; a futex wake-up
/// costs as much), then yields, so a partner that lost its core is not starved.
#[derive(Default)]
struct SpinBarrier {
    arrived: AtomicUsize,
    generation: AtomicUsize,
}

impl SpinBarrier {
    fn wait(&self) {
        let generation = self.generation.load(Ordering::Acquire);
        if self.arrived.fetch_add(1, Ordering::AcqRel) == 1 {
            self.arrived.store(0, Ordering::Relaxed);
            self.generation.fetch_add(1, Ordering::Release);
            return;
        }
        let mut spins = 0u32;
        while self.generation.load(Ordering::Acquire) == generation {
            if spins < 20_000 {
                std::hint::spin_loop();
                spins += 1;
            } else {
                std::thread::yield_now();
            }
        }
    }
}
