//! A clip cut to a range of its frames, with what it carries frame by frame cut alike:
//! the latent path it records (`latent`, one row a frame) and its joint rotations.

use super::Clip;
use crate::kinematics::Motion;
use crate::skeleton::Skeleton;

/// The extra JSON keys that hold one entry a frame.
const PER_FRAME_KEYS: [&str; 1] = ["latent"];

impl Clip {
    /// Frames `first` to `last` (both included, clamped to the clip), and `rig` (the
    /// clip's joint rotations, when it has them) cut the same way. The `rig` key a clip
    /// JSON carried is dropped: the rig returned is the cut one.
    pub fn cut(
        &self,
        rig: Option<&(Skeleton, Motion)>,
        first: usize,
        last: usize,
    ) -> (Clip, Option<(Skeleton, Motion)>) {
        let frames = self.frames();
        let first = first.min(frames.saturating_sub(1));
        let last = last.clamp(first, frames.saturating_sub(1));
        let n = self.joints.len();
        let mut out = self.clone();
        out.positions = self.positions[first * n..(last + 1) * n].to_vec();
        for key in PER_FRAME_KEYS {
            if let Some(serde_json::Value::Array(rows)) = out.extra.get_mut(key)
                && rows.len() == frames
            {
                *rows = rows[first..=last].to_vec();
            }
        }
        out.drop_rig();
        let rig = rig.map(|(skeleton, motion)| {
            let m = motion.joints;
            let mut cut = motion.clone();
            cut.rotations = motion.rotations[first * m..(last + 1) * m].to_vec();
            cut.translations = motion.translations[first * m..(last + 1) * m].to_vec();
            (skeleton.clone(), cut)
        });
        (out, rig)
    }
}
