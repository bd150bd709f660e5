//! A clip made to loop, as a game engine plays a walk cycle: the stretch of it, at
//! least half its length, whose end flows best into its start, with its last quarter
//! second blended into the frames that lead into that start, so that played over and
//! over it has no seam.
//!
//! Where a stretch flows best is judged on the poses of the joints the travelling
//! joint carries, relative to it (in the world's axes, so a loop keeps its heading),
//! their velocities and the root's velocity over the ground. The blend works on the
//! clip's joint rotations (slerp) and translations, the root's travel blended as
//! steps, not places, so the clip still goes where it went; forward kinematics then
//! gives its positions, so its BVH and glTF are it.

use super::Clip;
use super::in_place::carrier;
use crate::kinematics::{Motion, forward};
use crate::skeleton::Skeleton;
use glam::Vec3;

/// Seconds over which a loop's end is blended into the frames before its start.
const BLEND_SECONDS: f32 = 0.25;

/// Velocities count in the match as metres moved in this many seconds.
const VELOCITY_SECONDS: f32 = 0.1;

/// The JSON key a looped clip records where it came from under.
const LOOP_KEY: &str = "loop";

const NO_ROTATIONS: &str = "a loop is made from the clip's joint rotations, and this clip \
    has positions only (a rotation model's clip or a BVH or AMC file has them)";

impl Clip {
    /// The clip's best loop, and its rig cut and blended alike; an error that says why
    /// for a clip without joint rotations (`rig`) or too short to loop.
    pub fn looped(
        &self,
        rig: Option<&(Skeleton, Motion)>,
    ) -> Result<(Clip, (Skeleton, Motion)), String> {
        let Some((skeleton, motion)) = rig else {
            return Err(NO_ROTATIONS.into());
        };
        let frames = self.frames();
        let blend = ((BLEND_SECONDS * self.fps).round() as usize).max(1);
        let shortest = frames.div_ceil(2).max(2);
        if motion.frames() != frames {
            return Err(format!(
                "its joint rotations have {} frames, the clip {frames}",
                motion.frames()
            ));
        }
        if frames < blend + shortest + 2 {
            return Err(format!(
                "{frames} frames are too few to loop: a loop takes at least half the clip, \
                 and {blend} frames before it to blend its end into"
            ));
        }
        let (first, length) = self.best_loop(blend, shortest);
        let root = &self.joints[self.travelling_joint()];
        let blended = blend_end(skeleton, motion, root, first, length, blend);
        let (mut clip, rig) = self.cut(
            Some(&(skeleton.clone(), blended)),
            first,
            first + length - 1,
        );
        let (skeleton, motion) = rig.expect("cut keeps the rig");
        let fk = forward(&skeleton, &motion);
        let m = skeleton.len();
        for (j, name) in self.joints.iter().enumerate() {
            let Some(k) = skeleton.joints.iter().position(|joint| &joint.name == name) else {
                return Err(format!("the clip's joint `{name}` is not in its rig"));
            };
            for f in 0..length {
                clip.positions[f * self.joints.len() + j] = fk[f * m + k];
            }
        }
        let record = serde_json::json!({"first_frame": first, "frames": length});
        clip.extra.insert(LOOP_KEY.into(), record);
        Ok((clip, (skeleton, motion)))
    }

    /// (first frame, frames) of the stretch whose next frame is most like its first:
    /// the first more than `blend` frames in (the frames before it, and the step into
    /// each, are what the end is blended into), at least `shortest` frames long.
    fn best_loop(&self, blend: usize, shortest: usize) -> (usize, usize) {
        let frames = self.frames();
        let root = self.travelling_joint();
        // The joints the root carries: a placeholder root left on the floor would
        // count the travel as a change of pose.
        let carried = self.carried_by(root);
        let relative = |f: usize| -> Vec<Vec3> {
            let frame = self.frame(f);
            (frame.iter().zip(&carried))
                .filter(|(_, c)| **c)
                .map(|(p, _)| *p - frame[root])
                .collect()
        };
        let poses: Vec<Vec<Vec3>> = (0..frames).map(relative).collect();
        let scale = VELOCITY_SECONDS * self.fps;
        let velocity = |f: usize| -> Vec<Vec3> {
            let g = (f + 1).min(frames - 1);
            let f = g - 1;
            let mut v: Vec<Vec3> = (poses[g].iter().zip(&poses[f]))
                .map(|(b, a)| (*b - *a) * scale)
                .collect();
            v.push((self.ground_travel_of(root, g) - self.ground_travel_of(root, f)) * scale);
            v
        };
        let velocities: Vec<Vec<Vec3>> = (0..frames).map(velocity).collect();
        let distance = |a: &[Vec3], b: &[Vec3]| -> f32 {
            a.iter().zip(b).map(|(p, q)| p.distance_squared(*q)).sum()
        };
        let mut best = (f32::INFINITY, blend + 1, shortest);
        for first in blend + 1..frames - shortest {
            for next in first + shortest..frames {
                let cost = distance(&poses[first], &poses[next])
                    + distance(&velocities[first], &velocities[next]);
                if cost < best.0 {
                    best = (cost, first, next - first);
                }
            }
        }
        (best.1, best.2)
    }
}

/// `motion` with the last `blend` frames of the loop `first..first + length` blended
/// into the `blend` frames before `first`, eased in: the loop's last frame then leads
/// into its first as the frame before `first` did. The joint carrying the travel
/// (`root`'s, see `in_place`) blends its steps over the ground, not its places.
fn blend_end(
    skeleton: &Skeleton,
    motion: &Motion,
    root: &str,
    first: usize,
    length: usize,
    blend: usize,
) -> Motion {
    let m = motion.joints;
    let carried = carrier(skeleton, motion, root);
    let mut out = motion.clone();
    let end = first + length;
    for t in end - blend..end {
        let source = t - length;
        let u = (t + 1 - (end - blend)) as f32 / (blend + 1) as f32;
        let w = u * u * (3.0 - 2.0 * u);
        for r in 0..m {
            let (at, from) = (t * m + r, source * m + r);
            out.rotations[at] = motion.rotations[at].slerp(motion.rotations[from], w);
            let (here, there) = (motion.translations[at], motion.translations[from]);
            out.translations[at] = match carried == Some(r) {
                // The step from the frame before, blended; the height, as a place.
                true => {
                    let step = motion.translations[at] - motion.translations[at - m];
                    let other = motion.translations[from] - motion.translations[from - m];
                    let step = step.lerp(other, w);
                    let mut place = out.translations[at - m] + step;
                    place.y = here.y + (there.y - here.y) * w;
                    place
                }
                false => here.lerp(there, w),
            };
        }
    }
    out
}
