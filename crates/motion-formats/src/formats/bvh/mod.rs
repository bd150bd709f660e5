//! BVH (Biovision Hierarchy): the types a BVH file is read into and written from.
//! The reader lives in `read`, the writer in `write`; both are re-exported here, so
//! every item is `formats::bvh::X`.
//!
//! Reading: any rotation order per joint, 0 to 6 channels on any joint, End Sites,
//! several roots. Position channels *replace* the joint's rest offset on their axis
//! (what MotionBuilder, Blender and the Bandai files do: their joints carry 6 channels
//! whose positions equal the offsets). Units are not stored in BVH: a skeleton taller
//! than 10 units is read as centimetres, anything smaller as metres (`BvhUnits`).
//! Frames are one line each, as every exporter writes them, so a short line is
//! reported where it is instead of shifting every later value.
//!
//! Lengths (offsets, position channels) beyond ±1e12 file units and frame times
//! outside 1 µs to 1 hour are errors: past those bounds lengths stop fitting the f32
//! that joint transforms are stored in, or the frame rate stops surviving a write,
//! and no capture comes anywhere near them.

mod read;
mod write;

pub use read::{FRAME_TIME_RANGE, MAX_LENGTH, parse, read_file};
pub use write::{channels_translating, depth_first, motion_channels, standard_channels, write};

use crate::kinematics::Motion;
use crate::rotation::Axis;
use crate::skeleton::Skeleton;

/// One value per frame of a joint: a position along, or a rotation about, one axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Channel {
    Position(Axis),
    Rotation(Axis),
}

impl Channel {
    fn parse(word: &[u8]) -> Option<Channel> {
        let lower = word.to_ascii_lowercase();
        let (axis, kind) = lower.split_first()?;
        let axis = Axis::from_letter(*axis)?;
        match kind {
            b"position" => Some(Channel::Position(axis)),
            b"rotation" => Some(Channel::Rotation(axis)),
            _ => None,
        }
    }

    pub fn name(self) -> String {
        match self {
            Channel::Position(a) => format!("{}position", a.letter()),
            Channel::Rotation(a) => format!("{}rotation", a.letter()),
        }
    }
}

/// How to turn file units into metres.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum BvhUnits {
    /// Centimetres if the rest skeleton spans more than 10 units, else metres.
    #[default]
    Auto,
    /// Multiply every length by this to get metres.
    Scale(f32),
}

/// A parsed BVH file: the skeleton in metres, each joint's channel layout, and the
/// motion as local joint transforms.
#[derive(Debug, Clone)]
pub struct Bvh {
    pub skeleton: Skeleton,
    pub channels: Vec<Vec<Channel>>,
    pub motion: Motion,
    /// Metres per file unit that was applied.
    pub scale: f32,
}
