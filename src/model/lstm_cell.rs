//! The LSTM cell, written once: gate activations and the state update from them,
//! shared by the fused training kernel (`lstm_kernel`) and the batch-1 inference
//! path (`inference`), so both compute the same numbers in the same order.
//!
//! Gates are [4H] in the order (i, f, g, o).

use super::fastmath::{sigmoid, tanh};

/// Gate pre-activations [4H] to activations, in place: sigmoid for i, f and o, tanh
/// for g.
#[inline(always)]
pub fn activate(gate: &mut [f32]) {
    let h = gate.len() / 4;
    let (ifg, o) = gate.split_at_mut(3 * h);
    let (i_f, g) = ifg.split_at_mut(2 * h);
    // Separate loops (not a chained iterator) so each one vectorises.
    for v in i_f.iter_mut() {
        *v = sigmoid(*v);
    }
    for v in o.iter_mut() {
        *v = sigmoid(*v);
    }
    for v in g {
        *v = tanh(*v);
    }
}

/// One state update from activated gates [4H] and the previous cell [H]: the cell
/// c = f c_prev + i g, its tanh, and the hidden output o tanh(c), each [H].
#[inline(always)]
pub fn update(
    gate: &[f32],
    c_prev: &[f32],
    cell: &mut [f32],
    cell_tanh: &mut [f32],
    hidden: &mut [f32],
) {
    let h = cell.len();
    let (i, rest) = gate.split_at(h);
    let (f, rest) = rest.split_at(h);
    let (g, o) = rest.split_at(h);
    for k in 0..h {
        let c = f[k] * c_prev[k] + i[k] * g[k];
        let tc = tanh(c);
        cell[k] = c;
        cell_tanh[k] = tc;
        hidden[k] = o[k] * tc;
    }
}
