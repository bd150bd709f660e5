//! Property tests: what `bvh::write` writes, `bvh::parse` reads back as the same
//! skeleton, channel layout and motion, for random trees, random channel orders
//! (every Tait-Bryan rotation order, position channels anywhere in the list) and
//! random Euler angles, gimbal lock included.
//!
//! 256 cases per property (proptest's default, set explicitly below).

use glam::{Quat, Vec3};
use motion_formats::formats::bvh::{self, BvhUnits, Channel};
use motion_formats::kinematics::{self, Motion};
use motion_formats::rotation::{self, Axis, EULER_ORDERS};
use motion_formats::skeleton::{Joint, Skeleton};
use proptest::prelude::*;
use std::path::Path;

const CASES: u32 = 256;
const AXES: [Axis; 3] = [Axis::X, Axis::Y, Axis::Z];

/// One joint as drawn: its place in the tree and its channel layout.
#[derive(Debug, Clone)]
struct JointSpec {
    /// Picks the parent among the joints before this one (modulo their count).
    parent: usize,
    /// A second (third...) root instead of a child.
    extra_root: bool,
    offset_cm: [f32; 3],
    rotates: bool,
    /// Which position channels a non-root joint carries (a root carries all three).
    positions: [bool; 3],
    /// Sort keys that shuffle the joint's channels into a random order.
    keys: [u32; 6],
}

fn joint_spec() -> impl Strategy<Value = JointSpec> {
    (
        any::<usize>(),
        prop::bool::weighted(0.1),
        prop::array::uniform3(-50.0f32..50.0),
        prop::bool::weighted(0.9),
        prop::array::uniform3(prop::bool::weighted(0.3)),
        prop::array::uniform6(any::<u32>()),
    )
        .prop_map(
            |(parent, extra_root, offset_cm, rotates, positions, keys)| JointSpec {
                parent,
                extra_root,
                offset_cm,
                rotates,
                positions,
                keys,
            },
        )
}

/// Euler angles in degrees; the middle one sits exactly on gimbal lock one time in
/// five, where only the sum or difference of the outer two is defined.
fn euler() -> impl Strategy<Value = [f64; 3]> {
    (
        -180.0f64..180.0,
        prop_oneof![8 => -90.0f64..90.0, 1 => Just(90.0), 1 => Just(-90.0)],
        -180.0f64..180.0,
    )
        .prop_map(|(a, b, c)| [a, b, c])
}

#[derive(Debug, Clone)]
struct Case {
    skeleton: Skeleton,
    channels: Vec<Vec<Channel>>,
    motion: Motion,
}

fn case() -> impl Strategy<Value = Case> {
    (
        prop::collection::vec(joint_spec(), 1..=8),
        1usize..=4,
        1u32..=240,
    )
        .prop_flat_map(|(specs, frames, fps)| {
            let values = prop::collection::vec(
                (euler(), prop::array::uniform3(-200.0f32..200.0)),
                specs.len() * frames,
            );
            (Just(specs), Just(fps), values)
        })
        .prop_map(|(specs, fps, values)| build_case(&specs, fps as f32, &values))
}

fn build_case(specs: &[JointSpec], fps: f32, values: &[([f64; 3], [f32; 3])]) -> Case {
    let mut joints: Vec<Joint> = specs
        .iter()
        .enumerate()
        .map(|(j, s)| Joint {
            // Names with spaces survive: the reader joins a name's words with one.
            name: if j % 3 == 2 {
                format!("Left Joint {j}")
            } else {
                format!("J{j}")
            },
            parent: (j > 0 && !s.extra_root).then(|| s.parent % j),
            offset: Vec3::from_array(s.offset_cm) / 100.0,
            end_site: None,
        })
        .collect();
    for j in 0..joints.len() {
        if !joints.iter().any(|c| c.parent == Some(j)) {
            joints[j].end_site = Some(joints[j].offset * 0.5 + Vec3::new(0.0, 0.05, 0.0));
        }
    }
    let channels: Vec<Vec<Channel>> = specs
        .iter()
        .zip(&joints)
        .map(|(s, joint)| {
            let mut list: Vec<(u32, Channel)> = Vec::new();
            for (k, axis) in AXES.into_iter().enumerate() {
                if joint.parent.is_none() || s.positions[k] {
                    list.push((s.keys[k], Channel::Position(axis)));
                }
                if s.rotates {
                    list.push((s.keys[3 + k], Channel::Rotation(axis)));
                }
            }
            list.sort_by_key(|&(key, _)| key);
            list.into_iter().map(|(_, c)| c).collect()
        })
        .collect();

    let n = joints.len();
    let mut rotations = Vec::with_capacity(values.len());
    let mut translations = Vec::with_capacity(values.len());
    for (i, (angles, position_cm)) in values.iter().enumerate() {
        let j = i % n;
        // The rotation is composed in the order the file lists the joint's rotation
        // channels, so gimbal-lock angles land on that order's singularity.
        let order: Vec<Axis> = channels[j]
            .iter()
            .filter_map(|c| match c {
                Channel::Rotation(a) => Some(*a),
                Channel::Position(_) => None,
            })
            .collect();
        rotations.push(if order.is_empty() {
            Quat::IDENTITY
        } else {
            rotation::to_f32(rotation::compose(&order, angles))
        });
        // Position channels replace the rest offset on their axes only.
        let mut t = joints[j].offset;
        for c in &channels[j] {
            if let Channel::Position(a) = c {
                t[a.index()] = position_cm[a.index()] / 100.0;
            }
        }
        translations.push(t);
    }
    Case {
        skeleton: Skeleton { joints },
        channels,
        motion: Motion {
            fps,
            joints: n,
            rotations,
            translations,
        },
    }
}

/// Distance between two rotations' quaternions, up to their sign.
fn quat_distance(a: Quat, b: Quat) -> f32 {
    (a - b).length().min((a + b).length())
}

fn round_trip(case: &Case) -> Result<(), TestCaseError> {
    let text = bvh::write(&case.skeleton, &case.channels, &case.motion)
        .map_err(|e| TestCaseError::fail(format!("write: {e}")))?;
    let back = bvh::parse(
        text.as_bytes(),
        Path::new("roundtrip.bvh"),
        BvhUnits::Scale(0.01),
    )
    .map_err(|e| TestCaseError::fail(format!("read: {e}\n{text}")))?;

    // The file lists joints depth first: back joint k is the case's joint order[k].
    let order = bvh::depth_first(&case.skeleton);
    let n = order.len();
    prop_assert_eq!(back.skeleton.len(), n);
    let mut new_index = vec![0; n];
    for (k, &j) in order.iter().enumerate() {
        new_index[j] = k;
    }
    for (k, &j) in order.iter().enumerate() {
        let (orig, read) = (&case.skeleton.joints[j], &back.skeleton.joints[k]);
        prop_assert_eq!(&read.name, &orig.name);
        prop_assert_eq!(read.parent, orig.parent.map(|p| new_index[p]));
        prop_assert!((read.offset - orig.offset).abs().max_element() < 1e-6);
        let (re, oe) = (read.end_site.unwrap_or_default(), orig.end_site);
        prop_assert!((re - oe.unwrap_or_default()).abs().max_element() < 1e-6);
        prop_assert_eq!(&back.channels[k], &case.channels[j]);
    }
    prop_assert_eq!(back.motion.frames(), case.motion.frames());
    prop_assert!((back.motion.fps / case.motion.fps - 1.0).abs() < 1e-5);

    for f in 0..case.motion.frames() {
        let (rots, back_rots) = (
            case.motion.frame_rotations(f),
            back.motion.frame_rotations(f),
        );
        let (trans, back_trans) = (
            case.motion.frame_translations(f),
            back.motion.frame_translations(f),
        );
        for (k, &j) in order.iter().enumerate() {
            let d = quat_distance(rots[j], back_rots[k]);
            prop_assert!(d < 1e-5, "frame {f} joint {j}: rotation off by {d}");
            let d = (trans[j] - back_trans[k]).abs().max_element();
            prop_assert!(d < 1e-5, "frame {f} joint {j}: translation off by {d}");
        }
    }

    // And what the studio actually shows: joint positions after forward kinematics.
    let world = kinematics::forward(&case.skeleton, &case.motion);
    let back_world = kinematics::forward(&back.skeleton, &back.motion);
    for f in 0..case.motion.frames() {
        for (k, &j) in order.iter().enumerate() {
            let d = (world[f * n + j] - back_world[f * n + k]).length();
            prop_assert!(d < 1e-4, "frame {f} joint {j}: position off by {d} m");
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(CASES))]

    /// Random trees (up to 8 joints, several roots), random channel orders and
    /// random rotations survive write -> read.
    #[test]
    fn write_then_read_keeps_skeleton_channels_and_motion(case in case()) {
        round_trip(&case)?;
    }

    /// Cutting a written file anywhere gives an error naming the file (and the line)
    /// or, where the cut falls inside the last number, a file that still reads;
    /// never a panic.
    #[test]
    fn any_prefix_of_a_written_file_is_read_or_rejected(
        case in case(),
        cut in any::<prop::sample::Index>(),
    ) {
        let text = bvh::write(&case.skeleton, &case.channels, &case.motion)
            .map_err(|e| TestCaseError::fail(format!("write: {e}")))?;
        let prefix = &text.as_bytes()[..cut.index(text.len())];
        if let Err(e) = bvh::parse(prefix, Path::new("cut.bvh"), BvhUnits::Auto) {
            prop_assert!(e.to_string().starts_with("cut.bvh:"), "{}", e);
            prop_assert!(!e.message.is_empty());
        }
    }
}

/// One joint spun through gimbal lock in every rotation order, frame after frame:
/// the continuous decomposition must still rebuild each frame's rotation.
#[test]
fn gimbal_lock_in_every_order_round_trips() {
    for order in EULER_ORDERS {
        let mut spec = JointSpec {
            parent: 0,
            extra_root: false,
            offset_cm: [0.0, 10.0, 0.0],
            rotates: true,
            positions: [false; 3],
            // Rotation channels in `order`, positions first.
            keys: [0, 1, 2, 0, 0, 0],
        };
        for (rank, axis) in order.iter().enumerate() {
            spec.keys[3 + axis.index()] = 10 + rank as u32;
        }
        let values: Vec<([f64; 3], [f32; 3])> = (0..12u32)
            .map(|f| {
                let middle = if f.is_multiple_of(2) { 90.0 } else { -90.0 };
                let f = f64::from(f);
                (
                    [f * 31.0 - 170.0, middle, 170.0 - f * 17.0],
                    [1.0, 90.0, -3.0],
                )
            })
            .collect();
        let case = build_case(&[spec], 30.0, &values);
        if let Err(e) = round_trip(&case) {
            panic!("{order:?}: {e}");
        }
    }
}
