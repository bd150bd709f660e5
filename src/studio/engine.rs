//! The studio's door to a model: open a checkpoint, list its classes, generate a clip
//! with its latent path in 2-D. The panels see only this, never the networks.

use crate::clip::Clip;
use crate::dataset::parts::BodyPart;
use crate::kinematics::Motion;
use crate::sample::{ClipCache, SampleRequest, Sampler, Timeline};
use crate::skeleton::Skeleton;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// The rate of the studio's clips, whatever the model's own (frames between the
/// model's are decoded from its latent path).
pub use crate::sample::CLIP_FPS;

/// A generated clip, and its latent path projected to the model's fixed 2-D plane.
#[derive(Debug, Clone)]
pub struct Generated {
    pub clip: Clip,
    pub latent_2d: Vec<[f64; 2]>,
    /// A rotation model's clip as joint rotations, what BVH and glTF export write.
    pub rig: Option<(Skeleton, Motion)>,
}

pub struct Model {
    pub name: String,
    pub path: PathBuf,
    sampler: Sampler,
    pca: Pca,
    /// The clips the studio's last part mix was made of: dragging one part's slider
    /// makes that part's clip again, not the body's and every other part's.
    clips: Mutex<ClipCache>,
    /// The model with half-precision LSTM weights, for the clips made while a slider
    /// is held ([`Sampler::preview`]), with its own kept clips; `None` where the CPU
    /// cannot run it.
    preview: Option<(Sampler, Mutex<ClipCache>)>,
    /// The checkpoint's `latent_smoothing`, which [`set_smoothing`](Self::set_smoothing)
    /// may have replaced.
    own_smoothing: f64,
}

/// A clip of a checkpoint being trained, for the Train tab's preview: `mix` where it
/// fits the model's classes, else its first class alone; no latent plane to fit.
pub fn preview(path: &Path, mix: &[f32], frames: usize, seed: u64) -> Result<Clip, String> {
    let sampler = Sampler::from_checkpoint(path).map_err(|e| e.to_string())?;
    let classes = sampler.classes().len();
    let mix = match mix.len() == classes && mix.iter().sum::<f32>() > 0.0 {
        true => mix.to_vec(),
        false => (0..classes)
            .map(|k| if k == 0 { 1.0 } else { 0.0 })
            .collect(),
    };
    let out = (sampler.sample_at(&mix, frames, CLIP_FPS, seed)).map_err(|e| e.to_string())?;
    Ok(sampler.to_clip(&out))
}

impl Model {
    pub fn open(path: &Path) -> Result<Self, String> {
        let sampler = Sampler::from_checkpoint(path).map_err(|e| e.to_string())?;
        let pca = Pca::fit(&sampler);
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "model".into());
        Ok(Self {
            name,
            path: path.to_path_buf(),
            own_smoothing: sampler.model.latent_smoothing,
            preview: sampler.preview().map(|p| (p, Mutex::default())),
            sampler,
            pca,
            clips: Mutex::default(),
        })
    }

    pub fn classes(&self) -> &[String] {
        self.sampler.classes()
    }

    /// Frames per second of the clips it makes ([`CLIP_FPS`]).
    pub fn fps(&self) -> f32 {
        CLIP_FPS
    }

    /// Rest offsets of the data set's skeleton, for BVH export.
    pub fn rest_offsets(&self) -> Option<Vec<glam::Vec3>> {
        self.sampler.rest_offsets()
    }

    /// The data set folder it was trained on, where that folder exists here.
    pub fn trained_on(&self) -> Option<PathBuf> {
        let source = PathBuf::from(self.sampler.data.source.as_ref()?);
        source.is_dir().then_some(source)
    }

    /// The pole of the low-pass its clips' latent paths run through (see
    /// [`ModelConfig::latent_smoothing`](crate::model::ModelConfig)), and the
    /// checkpoint's own; `None` for a baseline without a latent path.
    pub fn smoothing(&self) -> Option<(f64, f64)> {
        (self.sampler.follows_timelines())
            .then_some((self.sampler.model.latent_smoothing, self.own_smoothing))
    }

    /// Makes the clips from here on with the low-pass at pole `a`; the clips kept for
    /// drags are dropped, as they were made with the old one.
    pub fn set_smoothing(&mut self, a: f64) -> Result<(), String> {
        self.sampler
            .set_latent_smoothing(a)
            .map_err(|e| e.to_string())?;
        if let Some((preview, clips)) = &mut self.preview {
            preview.set_latent_smoothing(a).map_err(|e| e.to_string())?;
            *clips = Mutex::default();
        }
        self.clips = Mutex::default();
        Ok(())
    }

    /// Whether its parts can follow mixtures of their own (a model of joint rotations).
    pub fn mixes_by_part(&self) -> bool {
        self.sampler.model.rotations
    }

    /// The studio's clip: it follows `body` (one mixture, or keys over time), the
    /// `parts` given following their own mixtures. The clips of the last call are kept
    /// (the body's and each part's), so a drag that moves one mixture makes one clip.
    pub fn generate(
        &self,
        body: &Timeline,
        parts: &[(BodyPart, Vec<f32>)],
        frames: usize,
        seed: u64,
    ) -> Result<Generated, String> {
        // (A cache left by a panic elsewhere holds whole clips or none: still good.)
        let mut cache = self.clips.lock().unwrap_or_else(|e| e.into_inner());
        self.make(
            &self.sampler,
            body,
            parts,
            frames,
            CLIP_FPS,
            seed,
            &mut cache,
        )
    }

    /// Whether [`generate_preview`](Self::generate_preview) makes a quicker clip
    /// than [`generate`](Self::generate) (else it makes the same one).
    pub fn previews(&self) -> bool {
        self.preview.is_some()
    }

    /// The studio's clip while a slider is held: [`generate`](Self::generate)'s
    /// request made by the half-precision preview model, quicker where the full LSTM
    /// weights overflow the CPU's L2 cache (a drag 0.73-0.85x as long, BENCHMARKS.md);
    /// within a couple of millimetres of the exact clip, which the studio makes when
    /// the drag ends.
    pub fn generate_preview(
        &self,
        body: &Timeline,
        parts: &[(BodyPart, Vec<f32>)],
        frames: usize,
        seed: u64,
    ) -> Result<Generated, String> {
        let Some((sampler, clips)) = &self.preview else {
            return self.generate(body, parts, frames, seed);
        };
        let mut cache = clips.lock().unwrap_or_else(|e| e.into_inner());
        self.make(sampler, body, parts, frames, CLIP_FPS, seed, &mut cache)
    }

    /// Another clip than the studio's (an export's rate, the clips beside it): the
    /// same as [`generate`](Self::generate)'s for the same request, and it leaves
    /// the studio's kept clips as they are.
    pub fn generate_at(
        &self,
        body: &Timeline,
        parts: &[(BodyPart, Vec<f32>)],
        frames: usize,
        fps: f32,
        seed: u64,
    ) -> Result<Generated, String> {
        let cache = &mut ClipCache::default();
        self.make(&self.sampler, body, parts, frames, fps, seed, cache)
    }

    #[allow(clippy::too_many_arguments)]
    fn make(
        &self,
        sampler: &Sampler,
        body: &Timeline,
        parts: &[(BodyPart, Vec<f32>)],
        frames: usize,
        fps: f32,
        seed: u64,
        cache: &mut ClipCache,
    ) -> Result<Generated, String> {
        let out = sampler
            .sample_parts_cached(body, parts, frames, fps, seed, cache)
            .map_err(|e| e.to_string())?;
        let latent_2d = self.pca.project_path(&out.latent);
        Ok(Generated {
            clip: sampler.to_clip(&out),
            latent_2d,
            rig: sampler.rig_motion(&out),
        })
    }

    /// Latent paths of other seeds over the clip's time span, for context in the plot:
    /// one batched pass at the model's own rate (a faint path needs no frames in
    /// between).
    pub fn other_paths(&self, mix: &[f32], frames: usize, seeds: &[u64]) -> Vec<Vec<[f64; 2]>> {
        let Ok(span) = self.sampler.span(frames, CLIP_FPS) else {
            return Vec::new();
        };
        let requests: Vec<SampleRequest> = seeds
            .iter()
            .map(|&seed| SampleRequest {
                mix: mix.to_vec(),
                seed,
            })
            .collect();
        self.sampler
            .latent_paths(&requests, span)
            .map(|paths| paths.iter().map(|p| self.pca.project_path(p)).collect())
            .unwrap_or_default()
    }
}

/// Two principal axes of the model's latent trajectories, fitted once per model on
/// one-hot clips of every class over a few seeds, so paths of any mix and seed are
/// drawn in the same plane and can be compared. With L <= 2 the axes are the
/// latent's own.
pub struct Pca {
    dim: usize,
    mean: Vec<f64>,
    axes: [Vec<f64>; 2],
}

impl Pca {
    fn fit(sampler: &Sampler) -> Self {
        let classes = sampler.classes().len();
        let mut points: Vec<Vec<f64>> = Vec::new();
        let mut dim = 0;
        for c in 0..classes {
            let mut mix = vec![0.0f32; classes];
            mix[c] = 1.0;
            for seed in 0..4u64 {
                if let Ok(out) = sampler.sample(&mix, 64, 1_000 + seed) {
                    dim = out.latent.len() / out.frames.max(1);
                    points.extend(
                        out.latent
                            .chunks(dim.max(1))
                            .map(|p| p.iter().map(|&v| v as f64).collect()),
                    );
                }
            }
        }
        Self::from_points(&points, dim)
    }

    pub fn from_points(points: &[Vec<f64>], dim: usize) -> Self {
        let unit = |k: usize| {
            (0..dim)
                .map(|i| if i == k { 1.0 } else { 0.0 })
                .collect::<Vec<f64>>()
        };
        if dim <= 2 || points.len() < 3 {
            return Self {
                dim,
                mean: vec![0.0; dim],
                axes: [unit(0), unit(1.min(dim.saturating_sub(1)))],
            };
        }
        let n = points.len() as f64;
        let mean: Vec<f64> = (0..dim)
            .map(|i| points.iter().map(|p| p[i]).sum::<f64>() / n)
            .collect();
        let mut cov = vec![vec![0.0; dim]; dim];
        for p in points {
            for i in 0..dim {
                for j in 0..dim {
                    cov[i][j] += (p[i] - mean[i]) * (p[j] - mean[j]) / n;
                }
            }
        }
        // The two leading eigenvectors of the (L x L) covariance, each turned to point
        // along (1, 1.01, 1.02, ...) so that a path keeps its orientation from one
        // model load to the next.
        let eigen = nalgebra::DMatrix::from_fn(dim, dim, |i, j| cov[i][j]).symmetric_eigen();
        let mut order: Vec<usize> = (0..dim).collect();
        order.sort_by(|&a, &b| eigen.eigenvalues[b].total_cmp(&eigen.eigenvalues[a]));
        let axis = |k: usize| {
            let v = eigen.eigenvectors.column(order[k]);
            let along: f64 = (0..dim).map(|i| v[i] * (1.0 + i as f64 * 0.01)).sum();
            let sign = if along < 0.0 { -1.0 } else { 1.0 };
            (0..dim).map(|i| sign * v[i]).collect::<Vec<f64>>()
        };
        let axes = [axis(0), axis(1)];
        Self { dim, mean, axes }
    }

    pub fn project_path(&self, latent: &[f32]) -> Vec<[f64; 2]> {
        if self.dim == 0 {
            return Vec::new();
        }
        latent
            .chunks(self.dim)
            .map(|p| {
                let c = |axis: &Vec<f64>| {
                    p.iter()
                        .zip(&self.mean)
                        .zip(axis)
                        .map(|((&x, m), a)| (x as f64 - m) * a)
                        .sum::<f64>()
                };
                [c(&self.axes[0]), c(&self.axes[1])]
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pca_finds_the_spread_directions() {
        // Points spread along (1, 1, 0) strongly and (0, 0, 1) weakly.
        let points: Vec<Vec<f64>> = (0..100)
            .map(|i| {
                let t = i as f64 / 10.0 - 5.0;
                let s = ((i * 7) % 11) as f64 / 11.0 - 0.5;
                vec![t, t, s]
            })
            .collect();
        let pca = Pca::from_points(&points, 3);
        let a = &pca.axes[0];
        assert!(
            (a[0].abs() - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-3
                && (a[1].abs() - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-3,
            "{a:?}"
        );
        assert!(pca.axes[1][2].abs() > 0.99, "{:?}", pca.axes[1]);
        let p = pca.project_path(&[1.0, 1.0, 0.0]);
        assert_eq!(p.len(), 1);
    }
}
