//! The picture the player draws of a frame: the figure, its motion trails, ghosts,
//! foot contacts and shadow, and the real clip beside it, as the renderer's plain
//! draw data. Separate from the widget so that it is built (and tested) without a
//! window.

use super::player::Player;
use crate::clip::Clip;
use crate::dataset::parts::BodyPart;
use crate::render::Scene;
use crate::render::overlays::{contact_marker, in_contact, shadow, trail};
use crate::render::scene::{ground_grid, side_colour, skeleton_instances};
use glam::Vec3;

/// The view's background.
pub const BACKGROUND: [f32; 4] = [0.09, 0.10, 0.12, 1.0];
/// Trails reach this far before and after the current frame.
const TRAIL_SECONDS: f32 = 1.0;
/// Ghosts on each side of the current frame.
const GHOSTS: usize = 3;
/// A foot is on the ground within this height of its lowest point in the clip and
/// below this speed.
const CONTACT_HEIGHT: f32 = 0.05;
const CONTACT_SPEED: f32 = 0.6;

/// The colour of the k-th clip beside the generated one.
pub fn beside_colour(k: usize) -> [f32; 4] {
    const COLOURS: [[f32; 4]; 3] = [
        [0.45, 0.80, 0.45, 1.0],
        [0.72, 0.55, 0.90, 1.0],
        [0.35, 0.78, 0.82, 1.0],
    ];
    COLOURS[k % COLOURS.len()]
}

/// The joints a trail follows and the feet: the ends of the arms and of the legs.
pub fn limb_ends(clip: &Clip) -> (Vec<usize>, Vec<usize>) {
    let parts = BodyPart::of_joints(&clip.joints, &clip.parents);
    let mut has_child = vec![false; clip.joints.len()];
    for &p in &clip.parents {
        if p >= 0 {
            has_child[p as usize] = true;
        }
    }
    let ends = |want: &[BodyPart]| -> Vec<usize> {
        (0..clip.joints.len())
            .filter(|&j| !has_child[j] && want.contains(&parts[j]))
            .collect()
    };
    let hands = ends(&[BodyPart::LeftArm, BodyPart::RightArm]);
    let feet = ends(&[BodyPart::Legs]);
    (
        hands.into_iter().chain(feet.iter().copied()).collect(),
        feet,
    )
}

impl Player {
    /// Where frame `f`'s pose is drawn: as recorded, or with the root's travel since
    /// the first frame taken away (in place, as `Clip::in_place` writes it).
    pub fn shift(&self, clip: &Clip, f: usize) -> Vec3 {
        match self.in_place {
            true => -clip.ground_travel(f),
            false => Vec3::ZERO,
        }
    }

    /// Frame `f`'s joint positions as drawn.
    fn drawn(&self, clip: &Clip, f: usize) -> Vec<Vec3> {
        let shift = self.shift(clip, f);
        clip.frame(f).iter().map(|p| *p + shift).collect()
    }

    /// The scene of the current frame at `aspect` (width / height): the clip, then
    /// `real` (dimmer) and the `beside` clips (each in its own colour) in a row to its
    /// right, all on the clip's clock.
    pub fn scene(&self, clip: &Clip, real: Option<&Clip>, beside: &[&Clip], aspect: f32) -> Scene {
        let frame = self.frame(clip);
        let pose = self.drawn(clip, frame);
        let eye = self.camera.eye();
        let mut scene = Scene {
            view_proj: self.camera.view_proj(aspect),
            eye,
            bones: Vec::new(),
            joints: Vec::new(),
            lines: ground_grid(self.camera.target, 12),
            background: BACKGROUND,
        };
        if let Some(root) = pose.first() {
            scene.lines.extend(shadow(*root, 0.0, 0.45, BACKGROUND));
        }
        let frames = clip.frames();
        if self.ghosts && self.ghost_every > 0 {
            for k in 1..=GHOSTS {
                let step = k * self.ghost_every;
                let around = [frame.checked_sub(step), Some(frame + step)];
                for f in around.into_iter().flatten().filter(|&f| f < frames) {
                    let ghost = self.drawn(clip, f);
                    let tint = 0.35 - 0.08 * k as f32;
                    let (bones, joints) = (&mut scene.bones, &mut scene.joints);
                    skeleton_instances(
                        &clip.joints,
                        &clip.parents,
                        &ghost,
                        Vec3::ZERO,
                        tint,
                        bones,
                        joints,
                    );
                }
            }
        }
        skeleton_instances(
            &clip.joints,
            &clip.parents,
            &pose,
            Vec3::ZERO,
            1.0,
            &mut scene.bones,
            &mut scene.joints,
        );
        let (ends, feet) = limb_ends(clip);
        if self.trails && frames > 1 {
            let reach = (TRAIL_SECONDS * clip.fps).round() as usize;
            let (lo, hi) = (frame.saturating_sub(reach), (frame + reach).min(frames - 1));
            for &j in &ends {
                let points: Vec<Vec3> = (lo..=hi)
                    .map(|f| clip.frame(f)[j] + self.shift(clip, f))
                    .collect();
                let colour = side_colour(&clip.joints[j]);
                let tube = trail(&points, frame - lo, colour, BACKGROUND);
                scene.bones.extend(tube);
            }
        }
        if self.contacts && frames > 1 {
            for &j in &feet {
                let lowest = (0..frames)
                    .map(|f| clip.frame(f)[j].y)
                    .fold(f32::MAX, f32::min);
                let next = (frame + 1).min(frames - 1);
                let prev = next - 1;
                let velocity = (clip.frame(next)[j] - clip.frame(prev)[j]) * clip.fps;
                if in_contact(pose[j], velocity, lowest, CONTACT_HEIGHT, CONTACT_SPEED) {
                    scene.joints.push(contact_marker(pose[j], 0.0));
                }
            }
        }
        // Side by side: each further clip stands another 1.2 m to the right, its root
        // level with this clip's, on the same clock (looping over its own length).
        let right = (self.camera.target - eye)
            .cross(Vec3::Y)
            .normalize_or_zero();
        let root = pose.first().copied().unwrap_or_default();
        let mut slot = 0;
        let mut stand = |other: &Clip, colour: Option<[f32; 4]>, scene: &mut Scene| {
            if other.frames() == 0 {
                return;
            }
            slot += 1;
            let f = ((self.time * other.fps) as usize) % other.frames();
            let other_pose = self.drawn(other, f);
            let shift = root - other_pose[0] + right * (1.2 * slot as f32);
            let shift = Vec3::new(shift.x, 0.0, shift.z);
            let (bones, joints) = (&mut scene.bones, &mut scene.joints);
            let (names, parents) = (&other.joints, &other.parents);
            let start = (bones.len(), joints.len());
            skeleton_instances(names, parents, &other_pose, shift, 0.6, bones, joints);
            if let Some(colour) = colour {
                for i in bones[start.0..].iter_mut().chain(&mut joints[start.1..]) {
                    i.colour = colour;
                }
            }
        };
        if let (true, Some(real)) = (self.show_real, real) {
            stand(real, None, &mut scene);
        }
        for (k, other) in beside.iter().enumerate() {
            stand(other, Some(beside_colour(k)), &mut scene);
        }
        scene
    }
}
