//! The BVH reader: bytes to [`Bvh`], one section after the other. The HIERARCHY
//! section gives the joints, their rest offsets and channel layouts; the MOTION
//! section gives the frame count, the frame time and one line of values per frame.
//! Lengths are then scaled to metres and the values turned into joint transforms.

use super::{Bvh, BvhUnits, Channel};
use crate::error::ParseError;
use crate::formats::text::{self, Tokens};
use crate::kinematics::Motion;
use crate::rotation;
use crate::skeleton::{Joint, Skeleton};
use glam::Vec3;
use std::path::Path;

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
    check_units(units, path)?;
    let mut tokens = Tokens::new(bytes);
    let (mut joints, channels) = read_hierarchy(&mut tokens, path)?;
    let header = read_motion_header(&mut tokens, path)?;
    let (values, frames) = read_frames(&bytes[tokens.position()..], &header, &channels, path)?;

    let scale = unit_scale(units, &joints);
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
        1.0 / header.frame_time,
        scale as f64,
    );
    Ok(Bvh {
        skeleton,
        channels,
        motion,
        scale,
    })
}

/// An error on one line of the file.
fn at(path: &Path, line: usize, message: String) -> ParseError {
    ParseError::new(path, Some(line), message)
}

/// A `BvhUnits::Scale` must be positive and at most `MAX_SCALE`.
fn check_units(units: BvhUnits, path: &Path) -> Result<(), ParseError> {
    if let BvhUnits::Scale(s) = units
        && !(s > 0.0 && s <= MAX_SCALE)
    {
        return Err(ParseError::new(
            path,
            None,
            format!("unit scale must be in (0, {MAX_SCALE}], got {s}"),
        ));
    }
    Ok(())
}

/// Metres per file unit: the given scale, or for `Auto` centimetres when the rest
/// pose spans more than 10 units, else metres.
fn unit_scale(units: BvhUnits, joints: &[Joint]) -> f32 {
    match units {
        BvhUnits::Scale(s) => s,
        BvhUnits::Auto => {
            if rest_extent(joints) > 10.0 {
                0.01
            } else {
                1.0
            }
        }
    }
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

// ---- HIERARCHY ----

/// Reads the HIERARCHY section, from the `HIERARCHY` keyword through `MOTION`: the
/// joints (offsets and End Sites in file units) and each joint's channels.
fn read_hierarchy(
    tokens: &mut Tokens,
    path: &Path,
) -> Result<(Vec<Joint>, Vec<Vec<Channel>>), ParseError> {
    expect_hierarchy_keyword(tokens, path)?;
    let mut h = Hierarchy {
        path,
        joints: Vec::new(),
        channels: Vec::new(),
        stack: Vec::new(),
        pending: None,
    };
    loop {
        let Some((word, line)) = tokens.next_token() else {
            return Err(at(
                path,
                tokens.line(),
                "file ends inside the hierarchy (truncated?)".into(),
            ));
        };
        let upper = word.to_ascii_uppercase();
        if upper != b"{" {
            h.check_nothing_pending(line)?;
        }
        match upper.as_slice() {
            b"ROOT" => h.joint(true, tokens, line)?,
            b"JOINT" => h.joint(false, tokens, line)?,
            b"END" => h.end_site(tokens, line)?,
            b"{" => h.open_block(line)?,
            b"}" => h.close_block(line)?,
            b"OFFSET" => h.offset(tokens, line)?,
            b"CHANNELS" => h.channels(tokens, line)?,
            b"MOTION" => {
                if !h.stack.is_empty() {
                    return Err(at(
                        path,
                        line,
                        "`MOTION` before every `{` of the hierarchy is closed".into(),
                    ));
                }
                break;
            }
            _ => {
                return Err(at(
                    path,
                    line,
                    format!("unexpected `{}` in the hierarchy", text::show(word)),
                ));
            }
        }
    }
    if h.joints.is_empty() {
        return Err(at(
            path,
            tokens.line(),
            "the hierarchy has no joints".into(),
        ));
    }
    Ok((h.joints, h.channels))
}

/// The file must start with `HIERARCHY`.
fn expect_hierarchy_keyword(tokens: &mut Tokens, path: &Path) -> Result<(), ParseError> {
    match tokens.next_token() {
        Some((w, _)) if w.eq_ignore_ascii_case(b"HIERARCHY") => Ok(()),
        Some((w, line)) => Err(at(
            path,
            line,
            format!("expected `HIERARCHY`, found `{}`", text::show(w)),
        )),
        None => Err(ParseError::new(
            path,
            None,
            "empty file, expected `HIERARCHY`",
        )),
    }
}

/// The hierarchy read so far.
struct Hierarchy<'p> {
    path: &'p Path,
    joints: Vec<Joint>,
    channels: Vec<Vec<Channel>>,
    /// Joints whose `{` is open; `None` marks an End Site block.
    stack: Vec<Option<usize>>,
    /// A joint or End Site whose `{` must come next.
    pending: Option<PendingBlock>,
}

/// A block declared but not yet opened, with the line it was declared on.
enum PendingBlock {
    /// The joint's index and line.
    Joint(usize, usize),
    EndSite(usize),
}

impl Hierarchy<'_> {
    fn err(&self, line: usize, message: String) -> ParseError {
        at(self.path, line, message)
    }

    /// Anything but `{` after a joint's name or `End Site` is an error.
    fn check_nothing_pending(&self, line: usize) -> Result<(), ParseError> {
        let Some(block) = &self.pending else {
            return Ok(());
        };
        let (what, declared_on) = match block {
            PendingBlock::Joint(j, l) => (format!("joint `{}`", self.joints[*j].name), *l),
            PendingBlock::EndSite(l) => ("End Site".to_string(), *l),
        };
        Err(self.err(
            line,
            format!("expected `{{` to open the {what} of line {declared_on}"),
        ))
    }

    /// `ROOT name` or `JOINT name`, the name running to the end of the line (an
    /// opening `{` there opens the joint at once).
    fn joint(&mut self, is_root: bool, tokens: &mut Tokens, line: usize) -> Result<(), ParseError> {
        if is_root && !self.stack.is_empty() {
            return Err(self.err(line, "`ROOT` inside another joint".into()));
        }
        if !is_root && self.stack.is_empty() {
            return Err(self.err(line, "`JOINT` outside any `ROOT`".into()));
        }
        if matches!(self.stack.last(), Some(None)) {
            return Err(self.err(line, "a joint inside an End Site".into()));
        }
        let mut name_words = tokens.rest_of_line();
        let brace_on_line = name_words.last() == Some(&&b"{"[..]);
        if brace_on_line {
            name_words.pop();
        }
        if name_words.is_empty() {
            return Err(self.err(line, "joint without a name".into()));
        }
        let name = name_words
            .iter()
            .map(|w| text::show(w))
            .collect::<Vec<_>>()
            .join(" ");
        if self.joints.iter().any(|j| j.name == name) {
            return Err(self.err(line, format!("joint `{name}` is defined twice")));
        }
        let parent = self.stack.last().copied().flatten();
        self.joints.push(Joint::new(name, parent, Vec3::ZERO));
        self.channels.push(Vec::new());
        let j = self.joints.len() - 1;
        if brace_on_line {
            self.stack.push(Some(j));
        } else {
            self.pending = Some(PendingBlock::Joint(j, line));
        }
        Ok(())
    }

    /// `End Site`, inside a joint.
    fn end_site(&mut self, tokens: &mut Tokens, line: usize) -> Result<(), ParseError> {
        let (site, line) = tokens
            .next_token()
            .ok_or_else(|| self.err(line, "`End` without `Site`".into()))?;
        if !site.eq_ignore_ascii_case(b"Site") {
            return Err(self.err(
                line,
                format!("expected `End Site`, found `End {}`", text::show(site)),
            ));
        }
        if !matches!(self.stack.last(), Some(Some(_))) {
            return Err(self.err(line, "End Site outside a joint".into()));
        }
        self.pending = Some(PendingBlock::EndSite(line));
        Ok(())
    }

    /// `{`: opens the pending joint or End Site.
    fn open_block(&mut self, line: usize) -> Result<(), ParseError> {
        match self.pending.take() {
            Some(PendingBlock::Joint(j, _)) => self.stack.push(Some(j)),
            Some(PendingBlock::EndSite(_)) => self.stack.push(None),
            None => {
                return Err(self.err(line, "`{` without a joint or End Site before it".into()));
            }
        }
        Ok(())
    }

    /// `}`: closes the innermost open block.
    fn close_block(&mut self, line: usize) -> Result<(), ParseError> {
        if self.stack.pop().is_none() {
            return Err(self.err(line, "`}` without a matching `{`".into()));
        }
        Ok(())
    }

    /// `OFFSET x y z`: the open joint's rest offset, or its End Site's.
    fn offset(&mut self, tokens: &mut Tokens, line: usize) -> Result<(), ParseError> {
        let mut v = [0.0f64; 3];
        for c in &mut v {
            let (w, l) = tokens
                .next_token()
                .ok_or_else(|| self.err(line, "OFFSET needs 3 numbers".into()))?;
            *c = text::number(w, self.path, l)?;
            if c.abs() > MAX_LENGTH {
                return Err(self.err(
                    l,
                    format!(
                        "OFFSET value `{}` is out of range (beyond ±{MAX_LENGTH:e})",
                        text::show(w)
                    ),
                ));
            }
        }
        let v = Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32);
        match self.stack.last() {
            Some(Some(j)) => self.joints[*j].offset = v,
            Some(None) => {
                let owner = self
                    .stack
                    .iter()
                    .rev()
                    .find_map(|s| *s)
                    .expect("End Site has an owner");
                self.joints[owner].end_site = Some(v);
            }
            None => return Err(self.err(line, "OFFSET outside a joint".into())),
        }
        Ok(())
    }

    /// `CHANNELS n name...`: the open joint's channel layout.
    fn channels(&mut self, tokens: &mut Tokens, line: usize) -> Result<(), ParseError> {
        let Some(Some(j)) = self.stack.last().copied() else {
            return Err(self.err(line, "CHANNELS outside a joint".into()));
        };
        let (w, l) = tokens
            .next_token()
            .ok_or_else(|| self.err(line, "CHANNELS needs a count".into()))?;
        let count = text::number(w, self.path, l)?;
        if count < 0.0 || count.fract() != 0.0 || count > 64.0 {
            return Err(self.err(l, format!("bad channel count `{}`", text::show(w))));
        }
        let mut list = Vec::with_capacity(count as usize);
        for k in 0..count as usize {
            let (w, l) = tokens.next_token().ok_or_else(|| {
                self.err(
                    line,
                    format!("CHANNELS declares {count} channels, the file ends after {k}"),
                )
            })?;
            let ch = Channel::parse(w).ok_or_else(|| {
                self.err(
                    l,
                    format!(
                        "CHANNELS declares {count} channels but lists {k}: `{}` is not a channel name",
                        text::show(w)
                    ),
                )
            })?;
            if list.contains(&ch) {
                return Err(self.err(l, format!("channel {} listed twice", ch.name())));
            }
            list.push(ch);
        }
        self.channels[j] = list;
        Ok(())
    }
}

// ---- MOTION ----

/// The MOTION section's header, `Frames: N` and `Frame Time: t`.
struct MotionHeader {
    /// The frame count declared (saturated to `usize`).
    declared: usize,
    /// The frame count as written, for the messages.
    declared_text: String,
    /// Seconds per frame.
    frame_time: f64,
    /// The line of the frame time: frame lines are counted from it.
    frame_time_line: usize,
}

/// Reads `Frames: N` and `Frame Time: t` after the `MOTION` keyword.
fn read_motion_header(tokens: &mut Tokens, path: &Path) -> Result<MotionHeader, ParseError> {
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
        return Err(at(
            path,
            frames_line,
            format!("expected `Frames:`, found `{}`", text::show(word(0))),
        ));
    }
    let line_of = |i: usize| header[i].map_or(frames_line, |(_, l)| l);
    let declared = text::number(word(1), path, line_of(1))?;
    if declared < 0.0 || declared.fract() != 0.0 {
        return Err(at(
            path,
            line_of(1),
            format!("bad frame count `{}`", text::show(word(1))),
        ));
    }
    if !(word(2).eq_ignore_ascii_case(b"Frame") && word(3).eq_ignore_ascii_case(b"Time:")) {
        return Err(at(path, line_of(2), "expected `Frame Time:`".into()));
    }
    let frame_time = text::number(word(4), path, line_of(4))?;
    if frame_time <= 0.0 {
        return Err(at(
            path,
            line_of(4),
            format!("frame time must be positive, found {frame_time}"),
        ));
    }
    if !FRAME_TIME_RANGE.contains(&frame_time) {
        return Err(at(
            path,
            line_of(4),
            format!(
                "frame time {frame_time} s is out of range ({:e} to {} s)",
                FRAME_TIME_RANGE.start(),
                FRAME_TIME_RANGE.end()
            ),
        ));
    }
    Ok(MotionHeader {
        // A count past `usize` saturates when converted.
        declared: declared as usize,
        declared_text: text::show(word(1)),
        frame_time,
        frame_time_line: line_of(4),
    })
}

/// Reads the frame data, one line per frame, from `data` (the bytes after the
/// header): every frame's values in file order, and the number of frames.
fn read_frames(
    data: &[u8],
    header: &MotionHeader,
    channels: &[Vec<Channel>],
    path: &Path,
) -> Result<(Vec<f64>, usize), ParseError> {
    let declared = header.declared;
    let declared_text = &header.declared_text;
    let frame_time_line = header.frame_time_line;
    let total: usize = channels.iter().map(Vec::len).sum();
    // Which values of a frame line are positions (lengths, bounded like offsets).
    let is_position: Vec<bool> = channels
        .iter()
        .flatten()
        .map(|c| matches!(c, Channel::Position(_)))
        .collect();
    let mut values: Vec<f64> = Vec::new();
    let mut frames = 0usize;
    let mut last_line = frame_time_line;
    for (offset, line_bytes) in text::lines(data) {
        let line = frame_time_line + offset - 1;
        let before = values.len();
        for w in text::words(line_bytes) {
            let v = text::number(w, path, line)?;
            if v.abs() > MAX_LENGTH && is_position.get(values.len() - before) == Some(&true) {
                return Err(at(
                    path,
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
            return Err(at(
                path,
                line,
                format!("more frame lines than the {declared_text} that `Frames:` declares"),
            ));
        }
        if got != total {
            return Err(at(
                path,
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
        return Err(at(
            path,
            last_line,
            format!(
                "truncated: `Frames:` declares {declared_text} frames, the file holds {frames}"
            ),
        ));
    }
    Ok((values, frames))
}

/// Turns the frames' values into joint transforms: positions (scaled to metres)
/// replace the rest offset on their axis, rotations compose in channel order.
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
