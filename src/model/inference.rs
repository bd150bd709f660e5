//! A dedicated CPU inference path for the generator: the trained weights copied into
//! plain `f32` arrays and run one clip at a time with hand-written kernels.
//!
//! At batch 1 an LSTM step is a few matrix-vector products of a few hundred values;
//! burn's generic ops spend more time dispatching them (allocating, broadcasting,
//! launching a kernel per op) than computing. Here a step is one fused pass: the noise
//! and recurrent projections of all four gates in one sweep over a [Z + H, 4H]
//! matrix that stays in L2, then the gates and the cell in place. The label's part of
//! the LSTM input and of the decoder's first layer is the same at every step, so it is
//! folded into a per-clip bias once; BatchNorm's running statistics are folded into the
//! decoder's first layer. tests/model_inference.rs checks this path against
//! [`Generator::forward_bounded`] on the shipped model.

use burn::prelude::*;

use super::fastmath::{sigmoid, tanh};
use super::generator::Generator;

/// Matrix row-major [rows, cols] with its bias [cols]: y = x W + b.
#[derive(Debug, Clone)]
struct Dense {
    weight: Vec<f32>,
    bias: Vec<f32>,
    cols: usize,
}

impl Dense {
    fn rows(&self) -> usize {
        self.weight.len() / self.cols
    }

    /// The rows `range` of W (as a matrix of its own, no bias).
    fn row_block(&self, range: std::ops::Range<usize>) -> Vec<f32> {
        self.weight[range.start * self.cols..range.end * self.cols].to_vec()
    }
}

fn dense(linear: &burn::nn::Linear) -> Dense {
    let [_, cols] = linear.weight.dims();
    let weight = to_vec(linear.weight.val());
    let bias = match &linear.bias {
        Some(b) => to_vec(b.val()),
        None => vec![0.0; cols],
    };
    Dense { weight, bias, cols }
}

fn to_vec<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_into_vec::<f32>()
        .expect("f32 tensor data")
}

/// A latent-space generator (residual or plain) as plain arrays. The pose-space
/// baseline has no latent path and keeps burn's path.
#[derive(Debug, Clone)]
pub struct InferenceGenerator {
    /// Z, K, H, L, decoder width, D.
    noise: usize,
    classes: usize,
    hidden: usize,
    latent: usize,
    decoder_hidden: usize,
    pose_dim: usize,
    residual: bool,
    v_clip: f32,
    /// [Z + H, 4H]: the noise rows of the LSTM's input projection, then its recurrent
    /// projection, so x_t = [xi_t, hidden_t] meets all four gates in one sweep.
    step_weight: Vec<f32>,
    /// [K, 4H] the label rows of the input projection; [4H] its bias.
    label_weight: Vec<f32>,
    gate_bias: Vec<f32>,
    /// o_t -> v_t (or h_{t+1}): [H, L].
    head: Dense,
    /// [L, DH] and [K, DH]: the decoder's first layer with BatchNorm folded in.
    decoder_latent: Vec<f32>,
    decoder_label: Vec<f32>,
    decoder_bias: Vec<f32>,
    /// [DH, D].
    decoder_out: Dense,
}

/// What [`InferenceGenerator::generate`] returns for one clip.
#[derive(Debug, Clone, PartialEq)]
pub struct InferenceOutput {
    /// frames x D decoded poses (normalised feature space), frame-major.
    pub poses: Vec<f32>,
    /// frames x L latent path h_1..h_T, frame-major.
    pub latents: Vec<f32>,
}

impl InferenceGenerator {
    /// Copies a generator's weights (any backend; BatchNorm's running statistics are
    /// used, as in inference). `None` for the pose-space baseline.
    pub fn from_generator(generator: &Generator) -> Option<Self> {
        if generator.pose_space {
            return None;
        }
        generator.decoder.sync_running_stats();
        let lstm_in = dense(&generator.lstm.input);
        let recurrent = dense(&generator.lstm.recurrent);
        let (noise, hidden) = (generator.noise, generator.lstm.d_hidden);
        let classes = lstm_in.rows() - noise;
        let mut step_weight = lstm_in.row_block(0..noise);
        step_weight.extend_from_slice(&recurrent.weight);

        let fc1 = dense(&generator.decoder.fc1);
        let norm = &generator.decoder.norm;
        let gamma = to_vec(norm.gamma.val());
        let beta = to_vec(norm.beta.val());
        let mean = to_vec(norm.running_mean.value());
        let var = to_vec(norm.running_var.value());
        let width = fc1.cols;
        // BatchNorm in inference is an affine map per feature: scale s_j, shift
        // beta_j - mean_j s_j. Folding it into fc1 scales column j of W and b.
        let scale: Vec<f32> = (0..width)
            .map(|j| gamma[j] / (var[j] + norm.epsilon as f32).sqrt())
            .collect();
        let mut folded = fc1.weight.clone();
        for row in folded.chunks_mut(width) {
            for (w, s) in row.iter_mut().zip(&scale) {
                *w *= s;
            }
        }
        let decoder_bias = (0..width)
            .map(|j| (fc1.bias[j] - mean[j]) * scale[j] + beta[j])
            .collect();
        let latent = generator.latent;
        let decoder_out = dense(&generator.decoder.fc2);
        Some(Self {
            noise,
            classes,
            hidden,
            latent,
            decoder_hidden: width,
            pose_dim: decoder_out.cols,
            residual: generator.residual,
            v_clip: generator.v_clip as f32,
            step_weight,
            label_weight: lstm_in.row_block(noise..noise + classes),
            gate_bias: lstm_in.bias,
            head: dense(&generator.head),
            decoder_latent: folded[..latent * width].to_vec(),
            decoder_label: folded[latent * width..].to_vec(),
            decoder_bias,
            decoder_out,
        })
    }

    /// Multiply-adds of one clip of `frames` frames, counted from the sizes (the
    /// per-clip label folding and the element-wise gate work left out).
    pub fn multiply_adds(&self, frames: usize) -> usize {
        let steps = frames.saturating_sub(1);
        let lstm = (self.noise + self.hidden) * 4 * self.hidden;
        let head = self.hidden * self.latent;
        let decoder = self.latent * self.decoder_hidden + self.decoder_hidden * self.pose_dim;
        steps * (lstm + head) + frames * decoder
    }

    /// One clip of `noise.len() / Z + 1` frames, as
    /// [`Generator::forward_bounded`] computes it.
    ///
    /// y: [K], h0: [L], noise: [T-1, Z] frame-major -> poses [T, D], latents [T, L]
    pub fn generate(
        &self,
        y: &[f32],
        h0: &[f32],
        noise: &[f32],
        bound: Option<f32>,
    ) -> InferenceOutput {
        assert_eq!(y.len(), self.classes, "one weight per class");
        assert_eq!(h0.len(), self.latent, "h0 has L values");
        assert_eq!(noise.len() % self.noise, 0, "noise is [T-1, Z]");
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has both features, checked just above.
            return unsafe { self.generate_avx2(y, h0, noise, bound) };
        }
        self.generate_with::<false>(y, h0, noise, bound)
    }

    /// The same code compiled for AVX2 and FMA (8 floats a lane, fused multiply-add):
    /// the default x86-64 target only has SSE2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn generate_avx2(
        &self,
        y: &[f32],
        h0: &[f32],
        noise: &[f32],
        bound: Option<f32>,
    ) -> InferenceOutput {
        self.generate_with::<true>(y, h0, noise, bound)
    }

    #[inline(always)]
    fn generate_with<const FMA: bool>(
        &self,
        y: &[f32],
        h0: &[f32],
        noise: &[f32],
        bound: Option<f32>,
    ) -> InferenceOutput {
        let (z, hdim, l) = (self.noise, self.hidden, self.latent);
        let steps = noise.len() / z;
        let frames = steps + 1;
        // The label's share of the gates, the same at every step.
        let mut label_gates = self.gate_bias.clone();
        matvec_acc::<FMA>(&mut label_gates, y, &self.label_weight);

        let mut latents = Vec::with_capacity(frames * l);
        let clamp = |v: f32| match bound {
            Some(b) => v.clamp(-b, b),
            None => v,
        };
        if self.residual {
            latents.extend(h0.iter().map(|&v| clamp(v)));
        } else {
            latents.extend_from_slice(h0);
        }
        let mut input = vec![0.0; z + hdim]; // [xi_t, hidden_t]
        let mut cell = vec![0.0; hdim];
        let mut gates = vec![0.0; 4 * hdim];
        let mut step = vec![0.0; l];
        for t in 0..steps {
            input[..z].copy_from_slice(&noise[t * z..(t + 1) * z]);
            gates.copy_from_slice(&label_gates);
            matvec_acc::<FMA>(&mut gates, &input, &self.step_weight);
            lstm_cell(&gates, &mut cell, &mut input[z..]);
            step.copy_from_slice(&self.head.bias);
            matvec_acc::<FMA>(&mut step, &input[z..], &self.head.weight);
            let previous = latents.len() - l;
            for k in 0..l {
                let next = if self.residual {
                    let v = step[k].clamp(-self.v_clip, self.v_clip);
                    clamp(latents[previous + k] + v)
                } else {
                    step[k]
                };
                latents.push(next);
            }
        }
        InferenceOutput {
            poses: self.decode::<FMA>(y, &latents),
            latents,
        }
    }

    /// The frame decoder on every latent frame: latents [T, L] -> poses [T, D]
    #[inline(always)]
    fn decode<const FMA: bool>(&self, y: &[f32], latents: &[f32]) -> Vec<f32> {
        let mut label_bias = self.decoder_bias.clone();
        matvec_acc::<FMA>(&mut label_bias, y, &self.decoder_label);
        let mut act = vec![0.0; self.decoder_hidden];
        let mut poses = Vec::with_capacity(latents.len() / self.latent * self.pose_dim);
        let mut pose = vec![0.0; self.pose_dim];
        for h in latents.chunks(self.latent) {
            act.copy_from_slice(&label_bias);
            matvec_acc::<FMA>(&mut act, h, &self.decoder_latent);
            for a in &mut act {
                *a = a.max(0.0);
            }
            pose.copy_from_slice(&self.decoder_out.bias);
            matvec_acc::<FMA>(&mut pose, &act, &self.decoder_out.weight);
            poses.extend_from_slice(&pose);
        }
        poses
    }
}

/// out += x W for W row-major [x.len(), out.len()].
///
/// Walks W row by row (its natural layout, so every load is contiguous) and keeps a
/// block of `out` in registers across all rows: each weight is used once, as it
/// must be, and `out` is loaded and stored once per block instead of once per row.
#[inline(always)]
fn matvec_acc<const FMA: bool>(out: &mut [f32], x: &[f32], w: &[f32]) {
    const BLOCK: usize = 64;
    let n = out.len();
    debug_assert_eq!(w.len(), x.len() * n);
    let mut start = 0;
    while start + BLOCK <= n {
        let mut acc = [0.0f32; BLOCK];
        acc.copy_from_slice(&out[start..start + BLOCK]);
        for (i, &a) in x.iter().enumerate() {
            let row = &w[i * n + start..i * n + start + BLOCK];
            for (s, &wv) in acc.iter_mut().zip(row) {
                *s = madd::<FMA>(a, wv, *s);
            }
        }
        out[start..start + BLOCK].copy_from_slice(&acc);
        start += BLOCK;
    }
    if start < n {
        for (i, &a) in x.iter().enumerate() {
            let row = &w[i * n + start..(i + 1) * n];
            for (s, &wv) in out[start..].iter_mut().zip(row) {
                *s = madd::<FMA>(a, wv, *s);
            }
        }
    }
}

/// a b + c, fused where the CPU has it (without FMA, `mul_add` is a slow libm call).
#[inline(always)]
fn madd<const FMA: bool>(a: f32, b: f32, c: f32) -> f32 {
    if FMA { a.mul_add(b, c) } else { a * b + c }
}

/// The LSTM cell from its gate pre-activations [4H] (i, f, g, o): updates the cell
/// and writes the new hidden state.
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matvec_matches_a_plain_loop_on_ragged_sizes() {
        for (rows, cols) in [(3, 5), (7, 64), (5, 130), (1, 1024)] {
            let w: Vec<f32> = (0..rows * cols)
                .map(|k| ((k * 37 % 11) as f32 - 5.0) * 0.1)
                .collect();
            let x: Vec<f32> = (0..rows).map(|k| k as f32 * 0.5 - 1.0).collect();
            let mut out: Vec<f32> = (0..cols).map(|k| k as f32).collect();
            let expected: Vec<f32> = (0..cols)
                .map(|j| j as f32 + (0..rows).map(|i| x[i] * w[i * cols + j]).sum::<f32>())
                .collect();
            matvec_acc::<false>(&mut out, &x, &w);
            for (a, b) in out.iter().zip(&expected) {
                assert!((a - b).abs() < 1e-4, "{rows}x{cols}: {a} vs {b}");
            }
        }
    }
}
