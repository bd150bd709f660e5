//! BVH (Biovision Hierarchy): reader and writer.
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

use crate::error::ParseError;
use crate::formats::text::{self, Tokens};
use crate::kinematics::Motion;
use crate::rotation::{self, Axis};
use crate::skeleton::{Joint, Skeleton};
use glam::Vec3;
use std::fmt::Write as _;
use std::path::Path;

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

/// The largest offset or position value accepted, in file units (a million km in
/// centimetres): far beyond any capture, far inside f32 even after unit scaling.
pub const MAX_LENGTH: f64 = 1e12;
/// The frame time range accepted, seconds.
pub const FRAME_TIME_RANGE: std::ops::RangeInclusive<f64> = 1e-6..=3600.0;
/// The largest `BvhUnits::Scale` accepted.
const MAX_SCALE: f32 = 1e6;

pub fn read_file(path: &Path, units: BvhUnits) -> crate::error::Result<Bvh> {
    let bytes = crate::fs::read_file(path)?;
    Ok(parse(&bytes, path, units)?)
}

pub fn parse(bytes: &[u8], path: &Path, units: BvhUnits) -> Result<Bvh, ParseError> {
    let err = |line: usize, msg: String| ParseError::new(path, Some(line), msg);
    if let BvhUnits::Scale(s) = units
        && !(s > 0.0 && s <= MAX_SCALE)
    {
        return Err(ParseError::new(
            path,
            None,
            format!("unit scale must be in (0, {MAX_SCALE}], got {s}"),
        ));
    }
    let mut tokens = Tokens::new(bytes);
    match tokens.next_token() {
        Some((w, _)) if w.eq_ignore_ascii_case(b"HIERARCHY") => {}
        Some((w, line)) => {
            return Err(err(
                line,
                format!("expected `HIERARCHY`, found `{}`", text::show(w)),
            ));
        }
        None => {
            return Err(ParseError::new(
                path,
                None,
                "empty file, expected `HIERARCHY`",
            ));
        }
    }

    let mut joints: Vec<Joint> = Vec::new();
    let mut channels: Vec<Vec<Channel>> = Vec::new();
    // Joints whose `{` is open; `None` marks an End Site block.
    let mut stack: Vec<Option<usize>> = Vec::new();
    let mut pending: Option<PendingBlock> = None;
    loop {
        let Some((word, line)) = tokens.next_token() else {
            return Err(err(
                tokens.line(),
                "file ends inside the hierarchy (truncated?)".into(),
            ));
        };
        let upper = word.to_ascii_uppercase();
        if let Some(block) = &pending
            && upper != b"{"
        {
            {
                let (what, at) = match block {
                    PendingBlock::Joint(j, at) => (format!("joint `{}`", joints[*j].name), *at),
                    PendingBlock::EndSite(at) => ("End Site".to_string(), *at),
                };
                return Err(err(
                    line,
                    format!("expected `{{` to open the {what} of line {at}"),
                ));
            }
        }
        match upper.as_slice() {
            b"ROOT" | b"JOINT" => {
                if upper == b"ROOT" && !stack.is_empty() {
                    return Err(err(line, "`ROOT` inside another joint".into()));
                }
                if upper == b"JOINT" && stack.is_empty() {
                    return Err(err(line, "`JOINT` outside any `ROOT`".into()));
                }
                if matches!(stack.last(), Some(None)) {
                    return Err(err(line, "a joint inside an End Site".into()));
                }
                let mut name_words = tokens.rest_of_line();
                let brace_on_line = name_words.last() == Some(&&b"{"[..]);
                if brace_on_line {
                    name_words.pop();
                }
                if name_words.is_empty() {
                    return Err(err(line, "joint without a name".into()));
                }
                let name = name_words
                    .iter()
                    .map(|w| text::show(w))
                    .collect::<Vec<_>>()
                    .join(" ");
                if joints.iter().any(|j| j.name == name) {
                    return Err(err(line, format!("joint `{name}` is defined twice")));
                }
                let parent = stack.last().copied().flatten();
                joints.push(Joint {
                    name,
                    parent,
                    offset: Vec3::ZERO,
                    end_site: None,
                });
                channels.push(Vec::new());
                pending = Some(PendingBlock::Joint(joints.len() - 1, line));
                if brace_on_line {
                    stack.push(Some(joints.len() - 1));
                    pending = None;
                }
            }
            b"END" => {
                let (site, line) = tokens
                    .next_token()
                    .ok_or_else(|| err(line, "`End` without `Site`".into()))?;
                if !site.eq_ignore_ascii_case(b"Site") {
                    return Err(err(
                        line,
                        format!("expected `End Site`, found `End {}`", text::show(site)),
                    ));
                }
                if !matches!(stack.last(), Some(Some(_))) {
                    return Err(err(line, "End Site outside a joint".into()));
                }
                pending = Some(PendingBlock::EndSite(line));
            }
            b"{" => match pending.take() {
                Some(PendingBlock::Joint(j, _)) => stack.push(Some(j)),
                Some(PendingBlock::EndSite(_)) => stack.push(None),
                None => {
                    return Err(err(
                        line,
                        "`{` without a joint or End Site before it".into(),
                    ));
                }
            },
            b"}" => {
                if stack.pop().is_none() {
                    return Err(err(line, "`}` without a matching `{`".into()));
                }
            }
            b"OFFSET" => {
                let mut v = [0.0f64; 3];
                for c in &mut v {
                    let (w, l) = tokens
                        .next_token()
                        .ok_or_else(|| err(line, "OFFSET needs 3 numbers".into()))?;
                    *c = text::number(w, path, l)?;
                    if c.abs() > MAX_LENGTH {
                        return Err(err(
                            l,
                            format!(
                                "OFFSET value `{}` is out of range (beyond ±{MAX_LENGTH:e})",
                                text::show(w)
                            ),
                        ));
                    }
                }
                let v = Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32);
                match stack.last() {
                    Some(Some(j)) => joints[*j].offset = v,
                    Some(None) => {
                        let owner = stack
                            .iter()
                            .rev()
                            .find_map(|s| *s)
                            .expect("End Site has an owner");
                        joints[owner].end_site = Some(v);
                    }
                    None => return Err(err(line, "OFFSET outside a joint".into())),
                }
            }
            b"CHANNELS" => {
                let Some(Some(j)) = stack.last().copied() else {
                    return Err(err(line, "CHANNELS outside a joint".into()));
                };
                let (w, l) = tokens
                    .next_token()
                    .ok_or_else(|| err(line, "CHANNELS needs a count".into()))?;
                let count = text::number(w, path, l)?;
                if count < 0.0 || count.fract() != 0.0 || count > 64.0 {
                    return Err(err(l, format!("bad channel count `{}`", text::show(w))));
                }
                let mut list = Vec::with_capacity(count as usize);
                for k in 0..count as usize {
                    let (w, l) = tokens.next_token().ok_or_else(|| {
                        err(
                            line,
                            format!("CHANNELS declares {count} channels, the file ends after {k}"),
                        )
                    })?;
                    let ch = Channel::parse(w).ok_or_else(|| {
                        err(
                            l,
                            format!(
                                "CHANNELS declares {count} channels but lists {k}: `{}` is not a channel name",
                                text::show(w)
                            ),
                        )
                    })?;
                    if list.contains(&ch) {
                        return Err(err(l, format!("channel {} listed twice", ch.name())));
                    }
                    list.push(ch);
                }
                channels[j] = list;
            }
            b"MOTION" => {
                if !stack.is_empty() {
                    return Err(err(
                        line,
                        "`MOTION` before every `{` of the hierarchy is closed".into(),
                    ));
                }
                break;
            }
            _ => {
                return Err(err(
                    line,
                    format!("unexpected `{}` in the hierarchy", text::show(word)),
                ));
            }
        }
    }
    if joints.is_empty() {
        return Err(err(tokens.line(), "the hierarchy has no joints".into()));
    }

    // MOTION header: `Frames: N` and `Frame Time: t`.
    let frames_line = tokens.line();
    let header = [
        tokens.next_token(),
        tokens.next_token(),
        tokens.next_token(),
        tokens.next_token(),
        tokens.next_token(),
    ];
    let word = |i: usize| header[i].map(|(w, _)| w).unwrap_or(b"");
    if !word(0).eq_ignore_ascii_case(b"Frames:") {
        return Err(err(
            frames_line,
            format!("expected `Frames:`, found `{}`", text::show(word(0))),
        ));
    }
    let line_of = |i: usize| header[i].map_or(frames_line, |(_, l)| l);
    let declared = text::number(word(1), path, line_of(1))?;
    if declared < 0.0 || declared.fract() != 0.0 {
        return Err(err(
            line_of(1),
            format!("bad frame count `{}`", text::show(word(1))),
        ));
    }
    if !(word(2).eq_ignore_ascii_case(b"Frame") && word(3).eq_ignore_ascii_case(b"Time:")) {
        return Err(err(line_of(2), "expected `Frame Time:`".into()));
    }
    let frame_time = text::number(word(4), path, line_of(4))?;
    if frame_time <= 0.0 {
        return Err(err(
            line_of(4),
            format!("frame time must be positive, found {frame_time}"),
        ));
    }
    if !FRAME_TIME_RANGE.contains(&frame_time) {
        return Err(err(
            line_of(4),
            format!(
                "frame time {frame_time} s is out of range ({:e} to {} s)",
                FRAME_TIME_RANGE.start(),
                FRAME_TIME_RANGE.end()
            ),
        ));
    }
    // As written, for the messages: a count past `usize` saturates when converted.
    let declared_text = text::show(word(1));
    let declared = declared as usize;

    // Frame data: one line per frame.
    let total: usize = channels.iter().map(Vec::len).sum();
    // Which values of a frame line are positions (lengths, bounded like offsets).
    let is_position: Vec<bool> = channels
        .iter()
        .flatten()
        .map(|c| matches!(c, Channel::Position(_)))
        .collect();
    let data_start = tokens.position();
    let mut values: Vec<f64> = Vec::new();
    let mut frames = 0usize;
    let mut last_line = line_of(4);
    let first_data_line = line_of(4);
    for (offset, line_bytes) in text::lines(&bytes[data_start..]) {
        let line = first_data_line + offset - 1;
        let before = values.len();
        for w in text::words(line_bytes) {
            let v = text::number(w, path, line)?;
            if v.abs() > MAX_LENGTH && is_position.get(values.len() - before) == Some(&true) {
                return Err(err(
                    line,
                    format!(
                        "frame {}: position value `{}` is out of range (beyond ±{MAX_LENGTH:e})",
                        frames + 1,
                        text::show(w)
                    ),
                ));
            }
            values.push(v);
        }
        let got = values.len() - before;
        if got == 0 {
            continue;
        }
        if frames == declared {
            return Err(err(
                line,
                format!("more frame lines than the {declared_text} that `Frames:` declares"),
            ));
        }
        if got != total {
            return Err(err(
                line,
                format!(
                    "frame {} has {got} values, the hierarchy declares {total} channels",
                    frames + 1
                ),
            ));
        }
        frames += 1;
        last_line = line;
    }
    if frames < declared {
        return Err(err(
            last_line,
            format!(
                "truncated: `Frames:` declares {declared_text} frames, the file holds {frames}"
            ),
        ));
    }

    let scale = match units {
        BvhUnits::Scale(s) => s,
        BvhUnits::Auto => {
            if rest_extent(&joints) > 10.0 {
                0.01
            } else {
                1.0
            }
        }
    };
    for j in &mut joints {
        j.offset *= scale;
        j.end_site = j.end_site.map(|e| e * scale);
    }
    let skeleton = Skeleton { joints };
    let motion = build_motion(
        &skeleton,
        &channels,
        &values,
        frames,
        1.0 / frame_time,
        scale as f64,
    );
    Ok(Bvh {
        skeleton,
        channels,
        motion,
        scale,
    })
}

enum PendingBlock {
    Joint(usize, usize),
    EndSite(usize),
}

/// Size of the rest pose, in file units: the largest distance between joints.
fn rest_extent(joints: &[Joint]) -> f32 {
    let mut pos: Vec<Vec3> = Vec::with_capacity(joints.len());
    for j in joints {
        let p = j.parent.map_or(Vec3::ZERO, |p| pos[p]) + j.offset;
        pos.push(p);
    }
    let ends = joints
        .iter()
        .zip(&pos)
        .filter_map(|(j, p)| j.end_site.map(|e| *p + e));
    let all: Vec<Vec3> = pos.iter().copied().chain(ends).collect();
    let (min, max) = all.iter().fold(
        (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    (max - min).max_element()
}

fn build_motion(
    skeleton: &Skeleton,
    channels: &[Vec<Channel>],
    values: &[f64],
    frames: usize,
    fps: f64,
    scale: f64,
) -> Motion {
    let n = skeleton.len();
    let mut rotations = Vec::with_capacity(frames * n);
    let mut translations = Vec::with_capacity(frames * n);
    let mut cursor = 0;
    for _ in 0..frames {
        for (joint, chans) in skeleton.joints.iter().zip(channels) {
            let mut t = joint.offset.as_dvec3();
            let mut q = glam::DQuat::IDENTITY;
            for ch in chans {
                let v = values[cursor];
                cursor += 1;
                match ch {
                    Channel::Position(a) => t[a.index()] = v * scale,
                    Channel::Rotation(a) => q *= rotation::axis_rotation(*a, v),
                }
            }
            rotations.push(rotation::to_f32(q));
            translations.push(t.as_vec3());
        }
    }
    Motion {
        fps: fps as f32,
        joints: n,
        rotations,
        translations,
    }
}

/// The layout the writer uses when none is given: the root gets positions plus
/// Z-Y-X rotations, every other joint Z-Y-X rotations (the `amc2bvh` convention,
/// which Blender and MotionBuilder read).
pub fn standard_channels(skeleton: &Skeleton) -> Vec<Vec<Channel>> {
    use Axis::*;
    let rot = [
        Channel::Rotation(Z),
        Channel::Rotation(Y),
        Channel::Rotation(X),
    ];
    skeleton
        .joints
        .iter()
        .map(|j| {
            let mut c = Vec::new();
            if j.parent.is_none() {
                c.extend([
                    Channel::Position(X),
                    Channel::Position(Y),
                    Channel::Position(Z),
                ]);
            }
            c.extend(rot);
            c
        })
        .collect()
}

/// Writes a BVH file, Y up, in centimetres, with each joint's channels in the given
/// order and the frame time `1 / fps`. Euler angles are kept continuous over time.
///
/// Every joint's rotation channels must be three different axes, or none (then the
/// joint must not rotate).
pub fn write(
    skeleton: &Skeleton,
    channels: &[Vec<Channel>],
    motion: &Motion,
) -> crate::error::Result<String> {
    const CM: f32 = 100.0;
    let invalid = |m: String| crate::error::Error::Invalid(m);
    if skeleton.is_empty() {
        return Err(invalid("cannot write a BVH file without joints".into()));
    }
    if channels.len() != skeleton.len() || motion.joints != skeleton.len() {
        return Err(invalid(
            "skeleton, channels and motion disagree on the joint count".into(),
        ));
    }
    let mut orders: Vec<Option<[Axis; 3]>> = Vec::with_capacity(skeleton.len());
    for (joint, chans) in skeleton.joints.iter().zip(channels) {
        let axes: Vec<Axis> = chans
            .iter()
            .filter_map(|c| match c {
                Channel::Rotation(a) => Some(*a),
                Channel::Position(_) => None,
            })
            .collect();
        match axes.as_slice() {
            [] => orders.push(None),
            &[a, b, c] if rotation::is_tait_bryan(&[a, b, c]) => orders.push(Some([a, b, c])),
            _ => {
                return Err(invalid(format!(
                    "joint `{}`: the writer needs three different rotation axes, got {:?}",
                    joint.name, axes
                )));
            }
        }
    }

    let mut out = String::from("HIERARCHY\n");
    write_joint_tree(skeleton, channels, &mut out, CM);
    let _ = writeln!(out, "MOTION\nFrames: {}", motion.frames());
    let _ = writeln!(out, "Frame Time: {:.10}", 1.0 / motion.fps as f64);

    // Values follow the hierarchy as written: depth first.
    let order = depth_first(skeleton);
    let mut previous: Vec<Option<[f64; 3]>> = vec![None; skeleton.len()];
    for f in 0..motion.frames() {
        let rots = motion.frame_rotations(f);
        let trans = motion.frame_translations(f);
        let mut first = true;
        for &j in &order {
            let angles = orders[j].map(|order| {
                let a =
                    rotation::decompose_continuous(rotation::to_f64(rots[j]), order, previous[j]);
                previous[j] = Some(a);
                a
            });
            let mut rot_index = 0;
            for ch in &channels[j] {
                let v = match ch {
                    Channel::Position(a) => (trans[j] * CM)[a.index()] as f64,
                    Channel::Rotation(_) => {
                        let v = angles.expect("rotation channels have an order")[rot_index];
                        rot_index += 1;
                        v
                    }
                };
                if !first {
                    out.push(' ');
                }
                first = false;
                let _ = write!(out, "{}", Fixed(v));
            }
        }
        out.push('\n');
    }
    Ok(out)
}

/// Six decimals, no `-0.000000`.
struct Fixed(f64);

impl std::fmt::Display for Fixed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let v = if self.0.abs() < 5e-7 { 0.0 } else { self.0 };
        write!(f, "{v:.6}")
    }
}

fn write_joint_tree(skeleton: &Skeleton, channels: &[Vec<Channel>], out: &mut String, cm: f32) {
    fn offset(out: &mut String, indent: &str, v: Vec3) {
        let v = v.as_dvec3();
        let _ = writeln!(
            out,
            "{indent}OFFSET {} {} {}",
            Fixed(v.x),
            Fixed(v.y),
            Fixed(v.z)
        );
    }
    fn recurse(
        s: &Skeleton,
        ch: &[Vec<Channel>],
        j: usize,
        depth: usize,
        out: &mut String,
        cm: f32,
    ) {
        let indent = "\t".repeat(depth);
        let joint = &s.joints[j];
        let kind = if joint.parent.is_none() {
            "ROOT"
        } else {
            "JOINT"
        };
        let _ = writeln!(out, "{indent}{kind} {}\n{indent}{{", joint.name);
        let inner = format!("{indent}\t");
        offset(out, &inner, joint.offset * cm);
        let names: Vec<String> = ch[j].iter().map(|c| c.name()).collect();
        let _ = writeln!(out, "{inner}CHANNELS {} {}", names.len(), names.join(" "));
        let children: Vec<usize> = s.children(j).collect();
        for c in &children {
            recurse(s, ch, *c, depth + 1, out, cm);
        }
        if children.is_empty() {
            let _ = writeln!(out, "{inner}End Site\n{inner}{{");
            offset(
                out,
                &format!("{inner}\t"),
                joint.end_site.unwrap_or(Vec3::ZERO) * cm,
            );
            let _ = writeln!(out, "{inner}}}");
        }
        let _ = writeln!(out, "{indent}}}");
    }
    for (j, joint) in skeleton.joints.iter().enumerate() {
        if joint.parent.is_none() {
            recurse(skeleton, channels, j, 0, out, cm);
        }
    }
}

/// Joint indices in depth-first pre-order, roots in index order: the order in which
/// BVH lists joints and their channel values.
pub fn depth_first(skeleton: &Skeleton) -> Vec<usize> {
    fn visit(s: &Skeleton, j: usize, out: &mut Vec<usize>) {
        out.push(j);
        for c in s.children(j) {
            visit(s, c, out);
        }
    }
    let mut out = Vec::with_capacity(skeleton.len());
    for (j, joint) in skeleton.joints.iter().enumerate() {
        if joint.parent.is_none() {
            visit(skeleton, j, &mut out);
        }
    }
    out
}
