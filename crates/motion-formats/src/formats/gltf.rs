//! glTF 2.0 binary (`.glb`) export: a skeleton and its clip out, for Blender, Godot
//! and three.js. Writing only; the crate reads no glTF.
//!
//! What the file holds:
//! - one node per joint, in the skeleton's order (node `j` is joint `j`), named as the
//!   joint, its children as in the skeleton, its rest translation the joint's offset
//!   and its rest rotation the identity (the crate's rest pose, see `skeleton`);
//! - one skin over all those nodes, with inverse bind matrices of that rest pose, so
//!   importers that build armatures from skins (Blender, Godot) make one;
//! - one animation: for every joint a `rotation` channel, and a `translation` channel
//!   for the joints that translate (`Motion::translating_joints`: the roots and any
//!   other joint whose translation leaves its offset; a channel per joint of rounding
//!   noise would only clutter an importer's keys); LINEAR interpolation, key `f` at
//!   `f / fps` seconds.
//!
//! Units and axes need no conversion: the crate works in metres, Y up, right-handed,
//! as glTF does. A node's local transform `T * R` is the joint's translation then
//! its rotation in the parent's frame, the composition `kinematics::forward_frame`
//! uses, so a viewer's world positions are `kinematics::forward`'s.
//!
//! The JSON document is built with `gltf-json`; the container (12-byte header, JSON
//! chunk, BIN chunk) is written by `gltf::binary::Glb`.

use crate::error::{Error, Result};
use crate::kinematics::Motion;
use crate::skeleton::Skeleton;
use glam::{Quat, Vec3};
use gltf_json as json;
use json::validation::{Checked::Valid, USize64};
use std::borrow::Cow;

/// The whole `.glb` must fit the container's u32 length field.
const GLB_MAX_BYTES: u64 = u32::MAX as u64;

/// A skeleton and its clip as a glTF 2.0 binary, ready to write to a `.glb` file.
///
/// Fails with [`Error::Invalid`] when the input cannot make a valid file: an empty
/// skeleton, a motion with another joint count or no frames, an fps that is not a
/// positive finite number, a non-finite or zero-length rotation, a non-finite
/// translation or offset, or a clip too large for the format.
pub fn write_glb(skeleton: &Skeleton, motion: &Motion) -> Result<Vec<u8>> {
    validate(skeleton, motion)?;
    let n = skeleton.len();
    let frames = motion.frames();

    let mut root = json::Root {
        asset: json::Asset {
            generator: Some(format!("motion-formats {}", env!("CARGO_PKG_VERSION"))),
            version: "2.0".into(),
            ..Default::default()
        },
        ..Default::default()
    };
    let mut bin = Bin::default();

    // Nodes: node j is joint j, so channel targets and skin joints are plain indices.
    let mut children = vec![Vec::new(); n];
    let mut roots = Vec::new();
    for (j, joint) in skeleton.joints.iter().enumerate() {
        match joint.parent {
            Some(p) => children[p].push(json::Index::new(j as u32)),
            None => roots.push(json::Index::new(j as u32)),
        }
    }
    for (joint, children) in skeleton.joints.iter().zip(children) {
        root.push(json::Node {
            name: Some(joint.name.clone()),
            translation: Some(joint.offset.to_array()),
            children: (!children.is_empty()).then_some(children),
            ..Default::default()
        });
    }
    let scene = root.push(json::Scene {
        extensions: None,
        extras: Default::default(),
        name: None,
        nodes: roots.clone(),
    });
    root.scene = Some(scene);

    // Skin: every rest rotation is the identity, so a joint's bind matrix is the
    // translation to its rest position and the inverse moves back from it.
    let mut rest = vec![Vec3::ZERO; n];
    let mut inverse_bind = Vec::with_capacity(n * 16);
    for (j, joint) in skeleton.joints.iter().enumerate() {
        rest[j] = joint.parent.map_or(Vec3::ZERO, |p| rest[p]) + joint.offset;
        inverse_bind.extend_from_slice(&glam::Mat4::from_translation(-rest[j]).to_cols_array());
    }
    let inverse_bind_matrices =
        bin.accessor(&mut root, &inverse_bind, json::accessor::Type::Mat4, None);
    root.push(json::Skin {
        extensions: None,
        extras: Default::default(),
        inverse_bind_matrices: Some(inverse_bind_matrices),
        joints: (0..n as u32).map(json::Index::new).collect(),
        name: Some("skeleton".into()),
        skeleton: (roots.len() == 1).then(|| roots[0]),
    });

    // Key times, shared by every sampler. Animation inputs must carry min and max.
    let times = key_times(frames, motion.fps)?;
    let duration = times[frames - 1];
    let input = bin.accessor(
        &mut root,
        &times,
        json::accessor::Type::Scalar,
        Some((vec![0.0], vec![duration])),
    );

    let mut animation = json::Animation {
        extensions: None,
        extras: Default::default(),
        channels: Vec::new(),
        name: Some("motion".into()),
        samplers: Vec::new(),
    };
    let mut values = Vec::with_capacity(frames * 4);
    let translating = motion.translating_joints(skeleton);
    for (j, translates) in translating.into_iter().enumerate() {
        values.clear();
        let mut previous = Quat::IDENTITY;
        for f in 0..frames {
            // Unit length (glTF requires it; FK renormalises anyway), and each key
            // in the previous one's hemisphere so no importer's slerp takes the long way.
            let mut q = motion.rotations[f * n + j].normalize();
            if q.dot(previous) < 0.0 {
                q = -q;
            }
            previous = q;
            values.extend_from_slice(&q.to_array());
        }
        let output = bin.accessor(&mut root, &values, json::accessor::Type::Vec4, None);
        channel(
            &mut animation,
            input,
            output,
            j,
            json::animation::Property::Rotation,
        );

        if translates {
            values.clear();
            for f in 0..frames {
                values.extend_from_slice(&motion.translations[f * n + j].to_array());
            }
            let output = bin.accessor(&mut root, &values, json::accessor::Type::Vec3, None);
            channel(
                &mut animation,
                input,
                output,
                j,
                json::animation::Property::Translation,
            );
        }
    }
    root.push(animation);

    let bin = bin.bytes;
    root.push(json::Buffer {
        byte_length: USize64::from(bin.len()),
        extensions: None,
        extras: Default::default(),
        name: None,
        uri: None,
    });

    let json = json::serialize::to_vec(&root)
        .map_err(|e| Error::Invalid(format!("glTF export: cannot write the JSON: {e}")))?;
    // Header 12, two chunk headers of 8, each chunk padded to 4 bytes.
    let total = 12 + 8 + pad4(json.len()) as u64 + 8 + pad4(bin.len()) as u64;
    if total > GLB_MAX_BYTES {
        return Err(too_large(total));
    }
    let glb = ::gltf::binary::Glb {
        header: ::gltf::binary::Header {
            magic: *b"glTF",
            version: 2,
            length: total as u32,
        },
        json: Cow::Owned(json),
        bin: Some(Cow::Owned(bin)),
    };
    glb.to_vec()
        .map_err(|e| Error::Invalid(format!("glTF export: cannot write the .glb: {e}")))
}

/// Checks everything `write_glb` relies on, before anything is allocated for the file.
fn validate(skeleton: &Skeleton, motion: &Motion) -> Result<()> {
    let invalid = |m: String| Err(Error::Invalid(format!("glTF export: {m}")));
    let n = skeleton.len();
    if n == 0 {
        return invalid("the skeleton has no joints".into());
    }
    if motion.joints != n {
        return invalid(format!(
            "the motion has {} joints per frame, the skeleton {n}",
            motion.joints
        ));
    }
    if !(motion.fps.is_finite() && motion.fps > 0.0) {
        return invalid(format!(
            "frame rate {} fps is not a positive finite number",
            motion.fps
        ));
    }
    if !motion.rotations.len().is_multiple_of(n)
        || motion.translations.len() != motion.rotations.len()
    {
        return invalid(format!(
            "the motion holds {} rotations and {} translations, not one of each per joint \
             and frame for {n} joints",
            motion.rotations.len(),
            motion.translations.len()
        ));
    }
    let frames = motion.frames();
    if frames == 0 {
        return invalid("the motion has no frames".into());
    }
    // Times, rotations and translations of every joint, plus one inverse bind matrix
    // per joint; the JSON comes on top and is checked once written.
    let bin = (frames as u64)
        .saturating_mul(4 + n as u64 * (16 + 12))
        .saturating_add(n as u64 * 64);
    if bin > GLB_MAX_BYTES {
        return Err(too_large(bin));
    }
    for (j, joint) in skeleton.joints.iter().enumerate() {
        if joint.parent.is_some_and(|p| p >= j) {
            return invalid(format!(
                "joint {j} `{}` has parent {}, not an earlier joint",
                joint.name,
                joint.parent.unwrap_or_default()
            ));
        }
        if !joint.offset.is_finite() {
            return invalid(format!(
                "joint {j} `{}` has a non-finite offset {}",
                joint.name, joint.offset
            ));
        }
    }
    for (i, (q, t)) in motion
        .rotations
        .iter()
        .zip(&motion.translations)
        .enumerate()
    {
        let (f, j) = (i / n, i % n);
        let name = &skeleton.joints[j].name;
        let length = q.length();
        // A length that is not normal also catches one too small to normalise.
        if !q.is_finite() || !length.is_normal() {
            return invalid(format!(
                "frame {f}, joint `{name}`: rotation {q} cannot be normalised"
            ));
        }
        if !t.is_finite() {
            return invalid(format!(
                "frame {f}, joint `{name}`: non-finite translation {t}"
            ));
        }
    }
    Ok(())
}

/// `f / fps` seconds for every frame, strictly increasing as glTF requires.
fn key_times(frames: usize, fps: f32) -> Result<Vec<f32>> {
    let times: Vec<f32> = (0..frames)
        .map(|f| (f as f64 / fps as f64) as f32)
        .collect();
    if let Some(f) = times
        .windows(2)
        .position(|w| w[1] <= w[0] || !w[1].is_finite())
    {
        return Err(Error::Invalid(format!(
            "glTF export: at {fps} fps the key times of frames {f} and {} are not \
             distinct finite f32 seconds",
            f + 1
        )));
    }
    Ok(times)
}

fn channel(
    animation: &mut json::Animation,
    input: json::Index<json::Accessor>,
    output: json::Index<json::Accessor>,
    node: usize,
    property: json::animation::Property,
) {
    let sampler = json::Index::push(
        &mut animation.samplers,
        json::animation::Sampler {
            extensions: None,
            extras: Default::default(),
            input,
            interpolation: Valid(json::animation::Interpolation::Linear),
            output,
        },
    );
    animation.channels.push(json::animation::Channel {
        sampler,
        target: json::animation::Target {
            extensions: None,
            extras: Default::default(),
            node: json::Index::new(node as u32),
            path: Valid(property),
        },
        extensions: None,
        extras: Default::default(),
    });
}

/// The BIN chunk, built as accessors are added.
#[derive(Default)]
struct Bin {
    bytes: Vec<u8>,
}

impl Bin {
    /// Appends `data` (f32 components, little-endian as glTF stores them) in a buffer
    /// view of its own and returns an accessor over it. Every piece is a whole number
    /// of f32s, so each view starts 4-byte aligned.
    fn accessor(
        &mut self,
        root: &mut json::Root,
        data: &[f32],
        type_: json::accessor::Type,
        min_max: Option<(Vec<f32>, Vec<f32>)>,
    ) -> json::Index<json::Accessor> {
        let offset = self.bytes.len();
        self.bytes.reserve(data.len() * 4);
        for v in data {
            self.bytes.extend_from_slice(&v.to_le_bytes());
        }
        let view = root.push(json::buffer::View {
            buffer: json::Index::new(0),
            byte_length: USize64::from(data.len() * 4),
            byte_offset: Some(USize64::from(offset)),
            byte_stride: None,
            extensions: None,
            extras: Default::default(),
            name: None,
            target: None,
        });
        let (min, max) = match min_max {
            Some((min, max)) => (Some(min.into()), Some(max.into())),
            None => (None, None),
        };
        root.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64::from(data.len() / type_.multiplicity()),
            component_type: Valid(json::accessor::GenericComponentType(
                json::accessor::ComponentType::F32,
            )),
            extensions: None,
            extras: Default::default(),
            type_: Valid(type_),
            min,
            max,
            name: None,
            normalized: false,
            sparse: None,
        })
    }
}

fn pad4(n: usize) -> usize {
    n.div_ceil(4) * 4
}

fn too_large(bytes: u64) -> Error {
    Error::Invalid(format!(
        "glTF export: the clip needs {bytes} bytes, beyond the 4 GiB a .glb can hold"
    ))
}
