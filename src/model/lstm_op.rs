//! The whole-sequence LSTM as one burn op on the CPU backend: forward and backward
//! through time by [`lstm_kernel`](super::lstm_kernel), one autodiff node instead of
//! some thirty per step.
//!
//! Used when the tensors live on burn-flex (with or without autodiff); on any other
//! device (a GPU backend behind a feature flag) [`Lstm`](super::lstm::Lstm) falls back
//! to its step-by-step form, which any backend runs. tests/model_lstm_op.rs checks the
//! two give the same outputs and gradients.

use std::sync::Arc;

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::NoCheckpointing;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::backend::{Autodiff, Flex};
use burn::prelude::*;

use super::flex_buffers::{contiguous, flex_tensor, flex_vec, values};

use super::lstm_kernel::{self, LstmShape, LstmTape, LstmWeights, Wanted};

/// A tensor of the CPU backend with autodiff.
type AdTensor = <Autodiff<Flex> as burn::backend::BackendTypes>::FloatTensorPrimitive;

/// The LSTM's four inputs as burn tensors: x [B, S, I], W [I, 4H], b [4H], U [H, 4H].
pub struct LstmInputs {
    pub x: Tensor<3>,
    pub input: Tensor<2>,
    pub bias: Tensor<1>,
    pub recurrent: Tensor<2>,
}

/// The fused forward, or `None` when the tensors are not on the CPU backend.
///
/// -> hidden outputs [B, S, H]
pub fn fused_lstm(inputs: LstmInputs, reverse: bool) -> Option<Tensor<3>> {
    let LstmInputs {
        x,
        input,
        bias,
        recurrent,
    } = inputs;
    if x.dtype() != burn::tensor::DType::F32 {
        return None;
    }
    let [batch, steps, d_in] = x.dims();
    let hidden = recurrent.dims()[0];
    let shape = LstmShape {
        batch,
        steps,
        input: d_in,
        hidden,
    };
    if let Ok(x) = x.clone().try_into_primitive::<Autodiff<Flex>>() {
        let parts = [
            input.try_into_primitive::<Autodiff<Flex>>().ok()?,
            bias.try_into_primitive::<Autodiff<Flex>>().ok()?,
            recurrent.try_into_primitive::<Autodiff<Flex>>().ok()?,
        ];
        return Some(tracked(shape, x, parts, reverse));
    }
    let [x, w, b, u] = [
        x.try_into_primitive::<Flex>().ok()?,
        input.try_into_primitive::<Flex>().ok()?,
        bias.try_into_primitive::<Flex>().ok()?,
        recurrent.try_into_primitive::<Flex>().ok()?,
    ]
    .map(contiguous);
    let weights = LstmWeights {
        input: values(&w),
        bias: values(&b),
        recurrent: values(&u),
    };
    let (out, _) = lstm_kernel::forward(shape, weights, values(&x), reverse);
    Some(Tensor::from_primitive::<Flex>(flex_tensor(
        out,
        vec![batch, steps, hidden],
    )))
}

/// The op on the autodiff backend: records one node whose backward is BPTT.
fn tracked(
    shape: LstmShape,
    x: AdTensor,
    [input, bias, recurrent]: [AdTensor; 3],
    reverse: bool,
) -> Tensor<3> {
    let nodes = [x.node(), input.node(), bias.node(), recurrent.node()];
    // Handles on burn's buffers (shared, not copied) for the kernel and the backward.
    let [x_data, w_data, b_data, u_data] = [
        x.primitive().clone(),
        input.primitive().clone(),
        bias.primitive().clone(),
        recurrent.primitive().clone(),
    ]
    .map(contiguous);
    let weights = LstmWeights {
        input: values(&w_data),
        bias: values(&b_data),
        recurrent: values(&u_data),
    };
    let (out, tape) = lstm_kernel::forward(shape, weights, values(&x_data), reverse);
    let output = flex_tensor(out, vec![shape.batch, shape.steps, shape.hidden]);
    let result = match FusedLstm
        .prepare::<NoCheckpointing>(nodes)
        .compute_bound()
        .stateful()
    {
        OpsKind::Tracked(prep) => {
            let state = FusedLstmState(Arc::new(Saved {
                shape,
                reverse,
                x: x_data,
                input: w_data,
                bias: b_data,
                recurrent: u_data,
                tape,
                out: output.clone(),
            }));
            prep.finish(state, output)
        }
        OpsKind::UnTracked(prep) => prep.finish(output),
    };
    Tensor::from_primitive::<Autodiff<Flex>>(result)
}

#[derive(Debug)]
struct FusedLstm;

/// What the backward pass needs, shared (the state is cloned by the graph).
#[derive(Debug, Clone)]
struct FusedLstmState(Arc<Saved>);

#[derive(Debug)]
struct Saved {
    shape: LstmShape,
    reverse: bool,
    x: FlexTensor,
    input: FlexTensor,
    bias: FlexTensor,
    recurrent: FlexTensor,
    tape: LstmTape,
    out: FlexTensor,
}

impl Backward<Flex, 4> for FusedLstm {
    type State = FusedLstmState;

    fn backward(self, ops: Ops<Self::State, 4>, grads: &mut Gradients, _: &mut Checkpointer) {
        let s = &ops.state.0;
        let d_out = flex_vec(grads.consume::<Flex>(&ops.node));
        let weights = LstmWeights {
            input: values(&s.input),
            bias: values(&s.bias),
            recurrent: values(&s.recurrent),
        };
        let [px, pw, pb, pu] = ops.parents;
        let wanted = Wanted {
            x: px.is_some(),
            input: pw.is_some(),
            bias: pb.is_some(),
            recurrent: pu.is_some(),
        };
        let g = lstm_kernel::backward(
            s.shape,
            weights,
            values(&s.x),
            s.reverse,
            &s.tape,
            values(&s.out),
            &d_out,
            wanted,
        );
        let LstmShape {
            batch,
            steps,
            input,
            hidden,
        } = s.shape;
        let outputs = [
            (px, g.x, vec![batch, steps, input]),
            (pw, g.input, vec![input, 4 * hidden]),
            (pb, g.bias, vec![4 * hidden]),
            (pu, g.recurrent, vec![hidden, 4 * hidden]),
        ];
        for (parent, values, dims) in outputs {
            if let (Some(node), Some(values)) = (parent, values) {
                grads.register::<Flex>(node.id, flex_tensor(values, dims));
            }
        }
    }
}
