//! Forward kinematics as one burn op on the CPU backend: the forward pass is the
//! sampler's own kinematics ([`Rig::position_features`](crate::dataset::rig::Rig)),
//! the backward pass is written out below, one autodiff node instead of some fifteen
//! per joint. On any other device [`PoseFk::forward`] falls back to burn's own ops;
//! tests/model_fk.rs checks the two give the same outputs and gradients.

use std::sync::Arc;

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::NoCheckpointing;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::backend::{Autodiff, Flex};
use burn::prelude::*;

use super::flex_buffers::{contiguous, flex_tensor, flex_vec, values};
use glam::{Mat3, Vec3};

use super::fk::PoseFk;
use crate::dataset::rig::ROOT_VALUES;

/// A tensor of the CPU backend with autodiff.
type AdTensor = <Autodiff<Flex> as burn::backend::BackendTypes>::FloatTensorPrimitive;

/// The fused forward, or `None` when the tensor is not f32 on the CPU backend.
///
/// x: [N, 3 + 6R] normalised rotation features -> [N, 3J] normalised positions
pub fn fused_fk(fk: &PoseFk, x: Tensor<2>) -> Option<Tensor<2>> {
    if x.dtype() != burn::tensor::DType::F32 {
        return None;
    }
    let rows = x.dims()[0];
    if let Ok(x) = x.clone().try_into_primitive::<Autodiff<Flex>>() {
        return Some(tracked(fk, x, rows));
    }
    let x = contiguous(x.try_into_primitive::<Flex>().ok()?);
    let out = fk.positions(values(&x));
    Some(Tensor::from_primitive::<Flex>(flex_tensor(
        out,
        vec![rows, fk.rig.position_dim()],
    )))
}

/// The op on the autodiff backend: records one node whose backward is [`backward`].
fn tracked(fk: &PoseFk, x: AdTensor, rows: usize) -> Tensor<2> {
    let nodes = [x.node()];
    let x_data = contiguous(x.primitive().clone());
    let output = flex_tensor(
        fk.positions(values(&x_data)),
        vec![rows, fk.rig.position_dim()],
    );
    let result = match FusedFk
        .prepare::<NoCheckpointing>(nodes)
        .compute_bound()
        .stateful()
    {
        OpsKind::Tracked(prep) => {
            let state = FusedFkState(Arc::new(Saved {
                fk: fk.clone(),
                x: x_data,
                rows,
            }));
            prep.finish(state, output)
        }
        OpsKind::UnTracked(prep) => prep.finish(output),
    };
    Tensor::from_primitive::<Autodiff<Flex>>(result)
}

#[derive(Debug)]
struct FusedFk;

/// What the backward pass needs, shared (the state is cloned by the graph).
#[derive(Debug, Clone)]
struct FusedFkState(Arc<Saved>);

#[derive(Debug)]
struct Saved {
    fk: PoseFk,
    x: FlexTensor,
    rows: usize,
}

impl Backward<Flex, 1> for FusedFk {
    type State = FusedFkState;

    fn backward(self, ops: Ops<Self::State, 1>, grads: &mut Gradients, _: &mut Checkpointer) {
        let s = &ops.state.0;
        let d_out = flex_vec(grads.consume::<Flex>(&ops.node));
        let [parent] = ops.parents;
        if let Some(node) = parent {
            let d_x = backward(&s.fk, values(&s.x), &d_out);
            grads.register::<Flex>(node.id, flex_tensor(d_x, vec![s.rows, s.fk.rig.dim()]));
        }
    }
}

/// One joint's Gram-Schmidt, kept for its backward: the two input vectors' norms and
/// the three columns.
struct Frame6d {
    b: Vec3,
    norm_a: f32,
    norm_b: f32,
    c: [Vec3; 3],
}

impl Frame6d {
    fn new(v: &[f32]) -> Self {
        let a = Vec3::new(v[0], v[1], v[2]);
        let b = Vec3::new(v[3], v[4], v[5]);
        let norm_a = a.length().max(f32::MIN_POSITIVE);
        let c0 = a / norm_a;
        let b_perp = b - c0 * c0.dot(b);
        let norm_b = b_perp.length().max(f32::MIN_POSITIVE);
        let c1 = b_perp / norm_b;
        Self {
            b,
            norm_a,
            norm_b,
            c: [c0, c1, c0.cross(c1)],
        }
    }

    fn matrix(&self) -> Mat3 {
        Mat3::from_cols(self.c[0], self.c[1], self.c[2])
    }

    /// The gradient of the matrix (columns `g`) back to the six inputs.
    fn backward(&self, g: Mat3, out: &mut [f32]) {
        let [c0, c1, _] = self.c;
        // c2 = c0 x c1
        let mut g0 = g.x_axis + c1.cross(g.z_axis);
        let g1 = g.y_axis + g.z_axis.cross(c0);
        // c1 = unit(b_perp), b_perp = b - c0 (c0 . b)
        let g_perp = (g1 - c1 * c1.dot(g1)) / self.norm_b;
        let g_b = g_perp - c0 * c0.dot(g_perp);
        g0 -= g_perp * c0.dot(self.b) + self.b * c0.dot(g_perp);
        // c0 = unit(a)
        let g_a = (g0 - c0 * c0.dot(g0)) / self.norm_a;
        out[..3].copy_from_slice(&g_a.to_array());
        out[3..6].copy_from_slice(&g_b.to_array());
    }
}

/// d(positions)/d(x) applied to `d_out`: the chain rule through the normalisations,
/// the joint chain (children first) and each joint's Gram-Schmidt.
fn backward(fk: &PoseFk, x: &[f32], d_out: &[f32]) -> Vec<f32> {
    let rig = &fk.rig;
    let (dim, pos_dim, joints) = (rig.dim(), rig.position_dim(), rig.len());
    let raw = fk.rotation_features(x);
    let mut d_x = vec![0.0f32; x.len()];
    let mut world = vec![Mat3::IDENTITY; joints];
    let mut g_world = vec![Mat3::ZERO; joints];
    let mut g_pos = vec![Vec3::ZERO; joints];
    let (r_std, p_std) = (&fk.rotation.std, &fk.position.std);
    for ((frame, d_frame), g_out) in raw
        .chunks_exact(dim)
        .zip(d_x.chunks_exact_mut(dim))
        .zip(d_out.chunks_exact(pos_dim))
    {
        let local: Vec<Frame6d> = (0..joints)
            .map(|j| Frame6d::new(&frame[ROOT_VALUES + 6 * j..ROOT_VALUES + 6 * j + 6]))
            .collect();
        world[0] = local[0].matrix();
        for j in 1..joints {
            world[j] = world[rig.parents[j] as usize] * local[j].matrix();
        }
        // The root's height and travel pass straight through.
        for k in 0..ROOT_VALUES {
            d_frame[k] = g_out[k] / p_std[k];
        }
        g_world.fill(Mat3::ZERO);
        g_pos.fill(Vec3::ZERO);
        for (i, &j) in rig.subset[1..].iter().enumerate() {
            let k = ROOT_VALUES + 3 * i;
            g_pos[j] += Vec3::new(
                g_out[k] / p_std[k],
                g_out[k + 1] / p_std[k + 1],
                g_out[k + 2] / p_std[k + 2],
            );
        }
        for j in (1..joints).rev() {
            let p = rig.parents[j] as usize;
            let o = Vec3::from_array(rig.offsets[j]);
            // p_j = p_p + G_p o_j
            let (gp, gw) = (g_pos[j], g_world[j]);
            g_pos[p] += gp;
            g_world[p] += Mat3::from_cols(gp * o.x, gp * o.y, gp * o.z);
            // G_j = G_p L_j
            g_world[p] += gw * local[j].matrix().transpose();
            let g_local = world[p].transpose() * gw;
            local[j].backward(
                g_local,
                &mut d_frame[ROOT_VALUES + 6 * j..ROOT_VALUES + 6 * j + 6],
            );
        }
        local[0].backward(g_world[0], &mut d_frame[ROOT_VALUES..ROOT_VALUES + 6]);
        for (d, s) in d_frame.iter_mut().zip(r_std) {
            *d *= s;
        }
    }
    d_x
}
