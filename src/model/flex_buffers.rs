//! Plain `f32` buffers of burn-flex tensors, for the fused ops (`lstm_op`, `fk_op`)
//! whose kernels run on slices: borrowed where the tensor is contiguous, copied only
//! where it is a strided view.

use burn::backend::flex::FlexTensor;
use burn::prelude::*;

/// The values of a CPU tensor, row-major (a copy only when it is a strided view).
/// The caller has checked it holds f32.
pub(super) fn flex_vec(t: FlexTensor) -> Vec<f32> {
    t.into_data()
        .try_into_vec::<f32>()
        .expect("checked f32 on entry")
}

/// `t` with its values in row-major order from offset 0 (a copy only when it is a
/// strided view), so [`values`] can borrow them.
pub(super) fn contiguous(t: FlexTensor) -> FlexTensor {
    if t.as_slice::<f32>().is_some() {
        t
    } else {
        t.to_contiguous()
    }
}

/// The values of a tensor made by [`contiguous`], borrowed. The caller has checked
/// it holds f32.
pub(super) fn values(t: &FlexTensor) -> &[f32] {
    t.as_slice::<f32>()
        .expect("contiguous f32, checked on entry")
}

pub(super) fn flex_tensor(values: Vec<f32>, dims: Vec<usize>) -> FlexTensor {
    FlexTensor::from_data(TensorData::new(values, dims))
}
