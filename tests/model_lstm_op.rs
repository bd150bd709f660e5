//! The fused whole-sequence LSTM op (src/model/lstm_op.rs) gives the outputs and the
//! gradients of the step-by-step LSTM built from burn's ops, both directions.

use burn::module::Module;
use burn::optim::GradientsParams;
use burn::prelude::*;
use motion_studio::device::{inference_device, training_device};
use motion_studio::model::lstm::{Lstm, LstmConfig};
use motion_studio::model::lstm_op::{LstmInputs, fused_lstm};

fn values(n: usize, seed: usize) -> Vec<f32> {
    (0..n)
        .map(|k| (((k + seed) * 7919 % 1000) as f32 / 500.0 - 1.0) * 1.5)
        .collect()
}

fn max_diff(a: Tensor<1>, b: Tensor<1>) -> f32 {
    let (a, b) = (
        a.into_data().try_into_vec::<f32>().unwrap(),
        b.into_data().try_into_vec::<f32>().unwrap(),
    );
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

fn inputs_of(lstm: &Lstm, x: Tensor<3>) -> LstmInputs {
    LstmInputs {
        x,
        input: lstm.input.weight.val(),
        bias: lstm.input.bias.as_ref().unwrap().val(),
        recurrent: lstm.recurrent.weight.val(),
    }
}

#[test]
fn the_fused_op_runs_on_the_cpu_backend_with_and_without_autodiff() {
    for device in [training_device(), inference_device()] {
        let lstm = LstmConfig::new(3, 4).init(&device);
        let x = Tensor::<3>::from_data(TensorData::new(values(2 * 5 * 3, 1), [2, 5, 3]), &device);
        let out = fused_lstm(inputs_of(&lstm, x.clone()), false).expect("fused on the CPU");
        let reference = lstm.forward_steps(x, false);
        assert!(max_diff(out.flatten(0, 2), reference.flatten(0, 2)) < 1e-5);
    }
}

#[test]
fn the_fused_op_gives_the_step_by_step_gradients() {
    let device = training_device();
    let (batch, steps, input, hidden) = (3, 7, 5, 6);
    for reverse in [false, true] {
        let lstm = LstmConfig::new(input, hidden).init(&device);
        let x_values = values(batch * steps * input, 3);
        // A loss that weighs every output differently, so a gradient in the wrong
        // place shows.
        let weights = Tensor::<3>::from_data(
            TensorData::new(values(batch * steps * hidden, 11), [batch, steps, hidden]),
            &device,
        );
        let run = |fused: bool| {
            let x = Tensor::<3>::from_data(
                TensorData::new(x_values.clone(), [batch, steps, input]),
                &device,
            )
            .require_grad();
            let out = if fused {
                lstm.forward(x.clone(), reverse)
            } else {
                lstm.forward_steps(x.clone(), reverse)
            };
            let loss = (out.clone() * weights.clone()).sum() + out.clone().square().sum();
            let mut grads = loss.backward();
            let dx = x.grad(&grads).expect("x has a gradient");
            let params = GradientsParams::from_module(&mut grads, &lstm);
            let matrix = |id| params.get::<2>(id).expect("a gradient").flatten::<1>(0, 1);
            let per_param = vec![
                dx.flatten::<1>(0, 2),
                matrix(lstm.input.weight.id),
                params
                    .get::<1>(lstm.input.bias.as_ref().unwrap().id)
                    .expect("a gradient"),
                matrix(lstm.recurrent.weight.id),
            ];
            (out.flatten::<1>(0, 2), per_param)
        };
        let (out_f, grads_f) = run(true);
        let (out_s, grads_s) = run(false);
        assert!(max_diff(out_f, out_s) < 1e-5, "outputs, reverse {reverse}");
        for (k, (f, s)) in grads_f.into_iter().zip(grads_s).enumerate() {
            let d = max_diff(f, s);
            assert!(
                d < 1e-4,
                "gradient {k} (x, W, b, U), reverse {reverse}: {d}"
            );
        }
    }
}

#[test]
fn a_frozen_lstm_still_passes_the_gradient_to_its_input() {
    // D in the generator's step: its weights take no gradient, the clips do.
    let device = training_device();
    let lstm = LstmConfig::new(3, 4).init(&device).no_grad();
    let x = Tensor::<3>::from_data(TensorData::new(values(2 * 4 * 3, 5), [2, 4, 3]), &device)
        .require_grad();
    let grads = lstm.forward(x.clone(), true).sum().backward();
    let reference = lstm.forward_steps(x.clone(), true).sum().backward();
    let (a, b) = (x.grad(&grads).unwrap(), x.grad(&reference).unwrap());
    assert!(max_diff(a.flatten(0, 2), b.flatten(0, 2)) < 1e-5);
}

#[test]
fn the_kernel_gives_the_same_numbers_on_any_number_of_threads() {
    use motion_studio::model::lstm_kernel::{self, LstmShape, LstmWeights, Wanted};
    // The recurrence runs one group of sequences per thread: 5 sequences over 1, 2
    // and 3 threads make groups of 5; 3 + 2; 2 + 2 + 1.
    let shape = LstmShape {
        batch: 5,
        steps: 6,
        input: 4,
        hidden: 3,
    };
    let (input, bias, recurrent) = (values(4 * 12, 1), values(12, 2), values(3 * 12, 3));
    let w = LstmWeights {
        input: &input,
        bias: &bias,
        recurrent: &recurrent,
    };
    let x = values(5 * 6 * 4, 4);
    let d_out = values(5 * 6 * 3, 5);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            [false, true].map(|reverse| {
                let (out, tape) = lstm_kernel::forward(shape, w, &x, reverse);
                let g =
                    lstm_kernel::backward(shape, w, &x, reverse, &tape, &out, &d_out, Wanted::ALL);
                let grads = [g.x, g.input, g.bias, g.recurrent].map(Option::unwrap);
                (out, grads)
            })
        })
    };
    // gemm picks its micro-kernel by the group's size, so the last bit may move.
    let max_diff = |a: &[f32], b: &[f32]| {
        assert_eq!(a.len(), b.len());
        (a.iter().zip(b))
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f32::max)
    };
    let one = run(1);
    for threads in [2, 3] {
        for (a, b) in one.iter().zip(&run(threads)) {
            let diff = max_diff(&a.0, &b.0);
            assert!(diff < 1e-5, "outputs on {threads} threads differ by {diff}");
            for (ga, gb) in a.1.iter().zip(&b.1) {
                let diff = max_diff(ga, gb);
                assert!(
                    diff < 1e-5,
                    "gradients on {threads} threads differ by {diff}"
                );
            }
        }
    }
}
