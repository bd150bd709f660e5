//! A dedicated CPU inference path for the generator: the trained weights copied into
//! plain `f32` arrays and run one clip at a time with hand-written kernels.
//!
//! At batch 1 an LSTM step is a few matrix-vector products of a few hundred values;
//! burn's generic ops spend more time dispatching them (allocating, broadcasting,
//! launching a kernel per op) than computing. Here the noise's share of all four gates
//! at every step is one matrix product up front, and a step is then one sweep over
//! the recurrent [H, 4H] matrix (in L2 where L2 holds it; `recurrence` says what
//! happens where it does not), with the gates and the cell in place. The label's part of the LSTM input and of the decoder's first layer is the
//! same at every step, so it is folded into a per-clip bias once; BatchNorm's running
//! statistics are folded into the decoder's first layer, which then decodes all frames
//! in two matrix products; the head (o_t -> v_t) is one product over all steps too. tests/model_inference.rs checks this path against
//! [`Generator::forward_bounded`] on the shipped model.

use std::ops::Range;

use burn::prelude::*;

mod panels;
mod recurrence;

use super::fk::PoseFk;
use super::generator::Generator;
use crate::matmul::{Mat, Parallelism, Src, matmul};
use panels::{Panels, matvec_acc};
use recurrence::GateWeights;

/// The depth of the decoder's output sums one gemm call takes at most: gemm sums a
/// depth of up to 512 in one block on every path it takes, whatever the shape.
const DEPTH_BLOCK: usize = 512;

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
    decoder_dim: usize,
    residual: bool,
    v_clip: f32,
    /// 1 - lambda of the leaky residual path (1 for eq. 3).
    keep: f32,
    /// Sampling's low-pass on the path: its pole a and 1 - a (a = 0: none).
    smoothing: (f32, f32),
    /// LSTM steps run and dropped before a clip's first frame (see
    /// [`ModelConfig::lstm_warmup`](crate::model::ModelConfig)).
    warmup: usize,
    /// The LSTM's weights, gathered for the recurrence (see [`GateWeights`]).
    lstm: GateWeights,
    /// o_t -> v_t (or h_{t+1}): [H, L] row-major, and its bias.
    head: Vec<f32>,
    head_bias: Vec<f32>,
    /// [L, DH] row-major and [K, DH]: the decoder's first layer with BatchNorm
    /// folded in.
    decoder_latent: Vec<f32>,
    decoder_label: Panels,
    decoder_bias: Vec<f32>,
    /// [DH, D] row-major, and its bias (D: the rotation features, with `fk`).
    decoder_out: Vec<f32>,
    decoder_out_bias: Vec<f32>,
    /// The rotation decoder's forward kinematics.
    fk: Option<PoseFk>,
}

/// What [`InferenceGenerator::generate`] returns for one clip.
#[derive(Debug, Clone, PartialEq)]
pub struct InferenceOutput {
    /// frames x D decoded poses (normalised feature space), frame-major.
    pub poses: Vec<f32>,
    /// frames x (3 + 6R) rotation features (un-normalised) of a rotation decoder,
    /// which made `poses` by forward kinematics.
    pub rotations: Option<Vec<f32>>,
    /// frames x L latent path h_1..h_T, frame-major.
    pub latents: Vec<f32>,
}

impl InferenceGenerator {
    /// The same generator with its LSTM's recurrent matrix in half precision, for
    /// previews (see [`recurrence`]); `None` where the CPU cannot read half floats.
    pub fn preview(&self) -> Option<Self> {
        Some(InferenceGenerator {
            lstm: self.lstm.half_recurrent()?,
            ..self.clone()
        })
    }

    /// Sets sampling's low-pass to pole `a` (see
    /// [`ModelConfig::latent_smoothing`](crate::model::ModelConfig)).
    pub fn set_latent_smoothing(&mut self, a: f64) {
        self.smoothing = (a as f32, (1.0 - a) as f32);
    }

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
        let lstm = GateWeights::new(
            hidden,
            (&lstm_in.row_block(0..noise), noise),
            &recurrent.weight,
            (&lstm_in.row_block(noise..noise + classes), classes),
            &lstm_in.bias,
        );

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
        let head = dense(&generator.head);
        let decoder_dim = decoder_out.cols;
        Some(Self {
            noise,
            classes,
            hidden,
            latent,
            decoder_hidden: width,
            decoder_dim,
            residual: generator.residual,
            v_clip: generator.v_clip as f32,
            keep: (1.0 - generator.latent_leak) as f32,
            smoothing: (
                generator.latent_smoothing as f32,
                (1.0 - generator.latent_smoothing) as f32,
            ),
            warmup: generator.lstm_warmup,
            lstm,
            head: head.weight,
            head_bias: head.bias,
            decoder_latent: folded[..latent * width].to_vec(),
            decoder_label: Panels::new(&folded[latent * width..], classes, width),
            decoder_bias,
            decoder_out: decoder_out.weight,
            decoder_out_bias: decoder_out.bias,
            fk: generator.decoder.fk.clone(),
        })
    }

    /// One clip of `noise.len() / Z - W + 1` frames (W the LSTM's warm-up steps), as
    /// [`Generator::forward_bounded`] computes it. The label may change over the clip
    /// (a timeline): LSTM step t, which makes h_{t+1}, reads frame t's row, and frame
    /// t's decoder too; the warm-up steps read frame 0's.
    ///
    /// y: [K] or [T, K], h0: [L], noise: [W + T - 1, Z] frame-major -> poses [T, D],
    /// latents [T, L]
    pub fn generate(
        &self,
        y: &[f32],
        h0: &[f32],
        noise: &[f32],
        bound: Option<f32>,
    ) -> InferenceOutput {
        let frames = self.steps_of(noise) + 1;
        assert!(
            y.len() == self.classes || y.len() == frames * self.classes,
            "one weight per class, for the clip or for each frame"
        );
        assert_eq!(h0.len(), self.latent, "h0 has L values");
        #[cfg(target_arch = "x86_64")]
        if crate::model::fastmath::avx2_fma() {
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
        let latents = (self.latent_paths_with::<FMA>(&[(y, h0, noise)], bound)).remove(0);
        let (poses, rotations) = self.kinematics(self.decode::<FMA>(y, &latents, None));
        InferenceOutput {
            poses,
            rotations,
            latents,
        }
    }

    /// The clip's LSTM steps in `noise` ([W + T - 1, Z]): T - 1, the warm-up's left out.
    fn steps_of(&self, noise: &[f32]) -> usize {
        assert_eq!(noise.len() % self.noise, 0, "noise is [W + T - 1, Z]");
        let run = noise.len() / self.noise;
        assert!(
            run >= self.warmup,
            "the noise holds the LSTM's warm-up steps"
        );
        run - self.warmup
    }

    /// The latent paths h_1..h_T alone (no decoding) of several clips of one length,
    /// each (y, h0, noise) as [`generate`](Self::generate) takes them, their LSTMs
    /// stepped together so that a step reads the recurrent weights once for up to
    /// four clips. Each path is the same bit for bit as `generate`'s `latents`.
    ///
    /// clips: ([K] or [T, K], [L], [W + T - 1, Z]) each -> [T, L] each
    pub fn latent_paths(
        &self,
        clips: &[(&[f32], &[f32], &[f32])],
        bound: Option<f32>,
    ) -> Vec<Vec<f32>> {
        #[cfg(target_arch = "x86_64")]
        if crate::model::fastmath::avx2_fma() {
            // SAFETY: the CPU has both features, checked just above.
            return unsafe { self.latent_paths_avx2(clips, bound) };
        }
        self.latent_paths_with::<false>(clips, bound)
    }

    /// [`latent_paths`](Self::latent_paths) compiled for AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn latent_paths_avx2(
        &self,
        clips: &[(&[f32], &[f32], &[f32])],
        bound: Option<f32>,
    ) -> Vec<Vec<f32>> {
        self.latent_paths_with::<true>(clips, bound)
    }

    #[inline(always)]
    fn latent_paths_with<const FMA: bool>(
        &self,
        clips: &[(&[f32], &[f32], &[f32])],
        bound: Option<f32>,
    ) -> Vec<Vec<f32>> {
        let mut labels = Vec::with_capacity(clips.len());
        for &(y, h0, noise) in clips {
            let steps = self.steps_of(noise);
            assert!(
                y.len() == self.classes || y.len() == (steps + 1) * self.classes,
                "one weight per class, for the clip or for each frame"
            );
            assert_eq!(h0.len(), self.latent, "h0 has L values");
            // The LSTM's input is noise and label only, so its recurrence runs alone
            // first; the head and the latent path then read its outputs. Step t
            // (making h_{t+1}) reads frame t's label; the last frame's only decodes;
            // the warm-up's steps read frame 0's.
            labels.push(if y.len() == self.classes {
                y.to_vec()
            } else {
                let mut rows = y[..self.classes].repeat(self.warmup);
                rows.extend_from_slice(&y[..steps * self.classes]);
                rows
            });
        }
        let inputs: Vec<(&[f32], &[f32])> = (labels.iter().zip(clips))
            .map(|(y, &(_, _, noise))| (y.as_slice(), noise))
            .collect();
        let hidden = recurrence::run_batch::<FMA>(&self.lstm, &inputs);
        let mut paths = Vec::with_capacity(clips.len());
        for (hidden, &(_, h0, _)) in hidden.iter().zip(clips) {
            paths.push(self.path(&hidden[self.warmup * self.hidden..], h0, bound));
        }
        paths
    }

    /// The latent path h_1..h_T from h0 [L] and the LSTM's outputs o_1..o_{T-1}
    /// [T-1, H]: each step's v_t from the head, added to the path (eq. 3) or taken as
    /// the next latent, inside the box `bound`; then through the sampler's low-pass
    /// (as [`Generator::forward_bounded`]).
    fn path(&self, hidden: &[f32], h0: &[f32], bound: Option<f32>) -> Vec<f32> {
        let l = self.latent;
        let steps = hidden.len() / self.hidden;
        let mut latents = Vec::with_capacity((steps + 1) * l);
        let clamp = |v: f32| match bound {
            Some(b) => v.clamp(-b, b),
            None => v,
        };
        if self.residual {
            latents.extend(h0.iter().map(|&v| clamp(v)));
        } else {
            latents.extend_from_slice(h0);
        }
        // The head reads only o_t, so every step's v_t is one product: [S, H] x [H, L].
        let mut head_out = self.head_bias.repeat(steps);
        matmul(
            Mat::rows(&mut head_out, l),
            Src::rows(hidden, self.hidden),
            Src::rows(&self.head, l),
            (steps, self.hidden, l),
            true,
            Parallelism::None,
        );
        for step in head_out.chunks_exact(l) {
            let previous = latents.len() - l;
            for k in 0..l {
                let next = if self.residual {
                    let v = step[k].clamp(-self.v_clip, self.v_clip);
                    clamp(self.keep * latents[previous + k] + v)
                } else {
                    step[k]
                };
                latents.push(next);
            }
        }
        self.smooth(&mut latents);
        latents
    }

    /// Two passes of s_t = a s_{t-1} + (1 - a) h_t from s_1 = h_1, in place on a path
    /// [T, L]: what [`Generator::forward_bounded`] does to it, in the same float
    /// operations.
    fn smooth(&self, latents: &mut [f32]) {
        let (a, b) = self.smoothing;
        if a == 0.0 || latents.is_empty() {
            return;
        }
        let l = self.latent;
        for _ in 0..crate::model::generator::SMOOTHING_PASSES {
            for t in 1..latents.len() / l {
                let (before, row) = latents.split_at_mut(t * l);
                let state = &before[(t - 1) * l..];
                for (h, s) in row[..l].iter_mut().zip(state) {
                    *h = s * a + *h * b;
                }
            }
        }
    }

    /// The frame decoder alone, on any latent frames (points between the path's
    /// frames, say) with label y, one for all frames or one a frame.
    ///
    /// y [K] or [T, K], latents [T, L] -> poses [T, D], and a rotation decoder's
    /// rotation features [T, 3 + 6R] (see [`InferenceOutput::rotations`])
    pub fn decode_frames(&self, y: &[f32], latents: &[f32]) -> (Vec<f32>, Option<Vec<f32>>) {
        self.kinematics(self.decoded(y, latents, None))
    }

    /// [`decode_frames`](Self::decode_frames)' rotation features alone, without the
    /// forward kinematics to positions: what a part mix takes from each of its clips
    /// (it poses the mixed rotations itself). With `columns`, only those feature
    /// columns are decoded (the same values as a whole decode's), the others left at
    /// their bias: a part's clip needs its own joints and the chain to the root.
    /// `None` for a position decoder.
    ///
    /// y [K] or [T, K], latents [T, L] -> [T, 3 + 6R]
    pub fn decode_rotation_frames(
        &self,
        y: &[f32],
        latents: &[f32],
        columns: Option<&[Range<usize>]>,
    ) -> Option<Vec<f32>> {
        let fk = self.fk.as_ref()?;
        Some(fk.output_rotations(&self.decoded(y, latents, columns)))
    }

    /// The decoder's output frames (normalised), on the fastest code the CPU runs.
    fn decoded(&self, y: &[f32], latents: &[f32], columns: Option<&[Range<usize>]>) -> Vec<f32> {
        assert_eq!(latents.len() % self.latent, 0, "latents are [T, L]");
        let frames = latents.len() / self.latent;
        assert!(
            y.len() == self.classes || y.len() == frames * self.classes,
            "one weight per class, for the clip or for each frame"
        );
        #[cfg(target_arch = "x86_64")]
        if crate::model::fastmath::avx2_fma() {
            // SAFETY: the CPU has both features, checked just above.
            return unsafe { self.decode_avx2(y, latents, columns) };
        }
        self.decode::<false>(y, latents, columns)
    }

    /// The decoder's output frames as poses: as they are, or through forward
    /// kinematics (with the rotation features kept beside them).
    fn kinematics(&self, decoded: Vec<f32>) -> (Vec<f32>, Option<Vec<f32>>) {
        match &self.fk {
            // Posed from the rotations the clip carries, so that its positions are
            // its exports' to the bit.
            Some(fk) => {
                let rotations = fk.output_rotations(&decoded);
                (fk.positions_of(&rotations), Some(rotations))
            }
            None => (decoded, None),
        }
    }

    /// [`decode_frames`](Self::decode_frames) compiled for AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn decode_avx2(
        &self,
        y: &[f32],
        latents: &[f32],
        columns: Option<&[Range<usize>]>,
    ) -> Vec<f32> {
        self.decode::<true>(y, latents, columns)
    }

    /// The label's share of the decoder's first layer, with its bias: y [K] -> [DH].
    #[inline(always)]
    fn label_bias<const FMA: bool>(&self, y: &[f32]) -> Vec<f32> {
        let mut bias = self.decoder_bias.clone();
        matvec_acc::<FMA>(&mut bias, y, &self.decoder_label);
        bias
    }

    /// The frame decoder's layers on every latent frame: latents [T, L] -> [T, D] (the
    /// rotation features, normalised, of a rotation decoder).
    #[inline(always)]
    fn decode<const FMA: bool>(
        &self,
        y: &[f32],
        latents: &[f32],
        columns: Option<&[Range<usize>]>,
    ) -> Vec<f32> {
        let (l, width, d) = (self.latent, self.decoder_hidden, self.decoder_dim);
        let frames = latents.len() / l;
        let mut act = if y.len() == self.classes {
            self.label_bias::<FMA>(y).repeat(frames)
        } else {
            // A loop and a method, not `flat_map` and a closure: see
            // `recurrence::GateWeights::input_gates`.
            let mut act = Vec::with_capacity(frames * width);
            for y in y.chunks_exact(self.classes) {
                act.extend_from_slice(&self.label_bias::<FMA>(y));
            }
            act
        };
        // Batch-1 calls run one per rayon task already: no threads inside. (A lone
        // clip's products split over the pool made a 6-second clip 1.3-1.4x as long:
        // `slider_move` in BENCHMARKS.md, session 15.)
        matmul(
            Mat::rows(&mut act, width),
            Src::rows(latents, l),
            Src::rows(&self.decoder_latent, width),
            (frames, l, width),
            true,
            Parallelism::None,
        );
        for a in &mut act {
            *a = a.max(0.0);
        }
        let mut poses = self.decoder_out_bias.repeat(frames);
        // The sums run over the width in blocks of DEPTH_BLOCK, cut here rather than
        // by gemm: gemm picks its own blocks by the product's shape (a narrow product
        // of a short clip takes another path than a wide one), and a column decoded
        // alone must be summed as in the whole product, bit for bit.
        let whole = [Range { start: 0, end: d }];
        for range in columns.unwrap_or(&whole) {
            let mut depth = 0;
            while depth < width {
                let block = DEPTH_BLOCK.min(width - depth);
                matmul(
                    Mat::strided(&mut poses[range.start..], d),
                    Src::strided(&act[depth..], width),
                    Src::strided(&self.decoder_out[depth * d + range.start..], d),
                    (frames, block, range.len()),
                    true,
                    Parallelism::None,
                );
                depth += block;
            }
        }
        poses
    }
}
