//! Acclaim ASF skeletons, as HDM05 and CMU use them (their motion files are AMC,
//! read by `formats::amc`).
//!
//! ASF bones are given by a direction and a length in the world rest frame, plus an
//! `axis` (a rotation C) in which the bone's degrees of freedom act. We map each bone
//! to a joint at the bone's *start*: its offset is the parent bone's vector, and a
//! leaf bone's tip becomes an End Site. That is exactly the BVH model, so the same FK
//! and the same writer serve both formats.
//!
//! Lengths: `:units length s` means file lengths are in 1/s inches (CMU, HDM05:
//! s = 0.45), so metres = value / s * 0.0254. Angles in degrees unless the ASF says
//! `angle rad`. `limits` are read past and ignored.

use crate::error::ParseError;
use crate::formats::text::{self, show};
use crate::rotation::{self, Axis};
use crate::skeleton::{Joint, Skeleton};
use glam::{DQuat, DVec3};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

const METRES_PER_INCH: f64 = 0.0254;

/// One degree of freedom of a bone (or of the root).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dof {
    Translate(Axis),
    Rotate(Axis),
}

#[derive(Debug, Clone)]
pub struct Bone {
    pub name: String,
    /// Unit direction in the world rest frame.
    pub direction: DVec3,
    /// Length in metres.
    pub length: f64,
    /// `C`, the frame in which the dofs act.
    pub axis: DQuat,
    pub dofs: Vec<Dof>,
}

/// A parsed ASF skeleton.
#[derive(Debug, Clone)]
pub struct Asf {
    pub path: PathBuf,
    /// Root first, then bones in depth-first order; `parents[0]` is `None`.
    pub bones: Vec<Bone>,
    pub parents: Vec<Option<usize>>,
    /// Layout of the root's values in an AMC line.
    pub root_order: Vec<Dof>,
    /// Axis order in which the root's rotation values compose.
    pub root_axis_order: Vec<Axis>,
    pub root_position: DVec3,
    /// Metres per ASF length unit.
    pub length_scale: f64,
    pub degrees: bool,
}

impl Asf {
    /// The joint tree, one joint per bone at the bone's start, metres.
    pub fn skeleton(&self) -> Skeleton {
        let mut joints: Vec<Joint> = Vec::with_capacity(self.bones.len());
        for (i, bone) in self.bones.iter().enumerate() {
            let parent = self.parents[i];
            let offset = parent.map_or(DVec3::ZERO, |p| {
                let pb = &self.bones[p];
                pb.direction * pb.length
            });
            let is_leaf = !self.parents.contains(&Some(i));
            let tip = bone.direction * bone.length;
            joints.push(Joint {
                name: bone.name.clone(),
                parent,
                offset: offset.as_vec3(),
                end_site: (is_leaf && i != 0).then(|| tip.as_vec3()),
            });
        }
        Skeleton { joints }
    }

    pub fn bone_index(&self, name: &str) -> Option<usize> {
        self.bones
            .iter()
            .position(|b| b.name.eq_ignore_ascii_case(name))
    }
}

pub fn read_asf(path: &Path) -> crate::error::Result<Asf> {
    let bytes = crate::fs::read_file(path)?;
    Ok(parse_asf(&bytes, path)?)
}

#[derive(Default)]
struct RawBone {
    name: Option<String>,
    direction: Option<DVec3>,
    length: Option<f64>,
    axis: Option<(DVec3, Vec<Axis>)>,
    dofs: Vec<Dof>,
    line: usize,
}

pub fn parse_asf(bytes: &[u8], path: &Path) -> Result<Asf, ParseError> {
    let err = |line: usize, msg: String| ParseError::new(path, Some(line), msg);
    let mut section = String::new();
    let mut length_unit = 1.0f64;
    let mut degrees = true;
    let mut root_order: Vec<Dof> = Vec::new();
    let mut root_axis: Vec<Axis> = vec![Axis::X, Axis::Y, Axis::Z];
    let mut root_position = DVec3::ZERO;
    let mut root_orientation = DVec3::ZERO;
    let mut raw: Vec<RawBone> = Vec::new();
    let mut current: Option<RawBone> = None;
    let mut hierarchy: Vec<(usize, Vec<String>)> = Vec::new();
    let mut in_hierarchy_block = false;
    let mut last_line = 1;

    let numbers =
        |words: &[&[u8]], n: usize, line: usize, what: &str| -> Result<Vec<f64>, ParseError> {
            if words.len() < n {
                return Err(err(
                    line,
                    format!("{what} needs {n} numbers, found {}", words.len()),
                ));
            }
            words[..n]
                .iter()
                .map(|w| text::number(w, path, line))
                .collect()
        };

    for (line, bytes) in text::lines(bytes) {
        last_line = line;
        let words: Vec<&[u8]> = text::words(bytes).collect();
        let Some(&first) = words.first() else {
            continue;
        };
        if first.starts_with(b"#") {
            continue;
        }
        if first.starts_with(b":") {
            section = show(&first[1..]).to_ascii_lowercase();
            // `:name VICON` and friends carry their value on the same line.
            continue;
        }
        let key = show(first).to_ascii_lowercase();
        let args = &words[1..];
        match section.as_str() {
            "units" => match key.as_str() {
                "length" => {
                    let s = numbers(args, 1, line, "length")?[0];
                    if s <= 0.0 {
                        return Err(err(
                            line,
                            format!("length unit must be positive, found {s}"),
                        ));
                    }
                    length_unit = s;
                }
                "angle" => {
                    let unit = args.first().map(|w| show(w).to_ascii_lowercase());
                    degrees = match unit.as_deref() {
                        Some("deg") | Some("degree") | Some("degrees") => true,
                        Some("rad") | Some("radian") | Some("radians") => false,
                        _ => return Err(err(line, "angle unit must be `deg` or `rad`".into())),
                    };
                }
                _ => {}
            },
            "root" => match key.as_str() {
                "order" => {
                    root_order = args
                        .iter()
                        .map(|w| {
                            parse_dof(w).ok_or_else(|| {
                                err(line, format!("unknown root order entry `{}`", show(w)))
                            })
                        })
                        .collect::<Result<_, _>>()?;
                }
                "axis" => {
                    let w = args
                        .first()
                        .ok_or_else(|| err(line, "root axis needs an order like XYZ".into()))?;
                    root_axis = parse_axis_order(w)
                        .ok_or_else(|| err(line, format!("bad axis order `{}`", show(w))))?;
                }
                "position" => {
                    let v = numbers(args, 3, line, "position")?;
                    root_position = DVec3::new(v[0], v[1], v[2]);
                }
                "orientation" => {
                    let v = numbers(args, 3, line, "orientation")?;
                    root_orientation = DVec3::new(v[0], v[1], v[2]);
                }
                _ => {}
            },
            "bonedata" => match key.as_str() {
                "begin" => {
                    if current.is_some() {
                        return Err(err(line, "`begin` inside a bone (missing `end`?)".into()));
                    }
                    current = Some(RawBone {
                        line,
                        ..Default::default()
                    });
                }
                "end" => {
                    let bone = current
                        .take()
                        .ok_or_else(|| err(line, "`end` without `begin`".into()))?;
                    raw.push(bone);
                }
                _ => {
                    let Some(bone) = current.as_mut() else {
                        return Err(err(line, format!("`{key}` outside a bone's begin/end")));
                    };
                    match key.as_str() {
                        "name" => bone.name = args.first().map(|w| show(w)),
                        "direction" => {
                            let v = numbers(args, 3, line, "direction")?;
                            bone.direction = Some(DVec3::new(v[0], v[1], v[2]));
                        }
                        "length" => bone.length = Some(numbers(args, 1, line, "length")?[0]),
                        "axis" => {
                            let v = numbers(args, 3, line, "axis")?;
                            let order =
                                args.get(3)
                                    .and_then(|w| parse_axis_order(w))
                                    .ok_or_else(|| {
                                        err(
                                            line,
                                            "axis needs 3 angles and an order like XYZ".into(),
                                        )
                                    })?;
                            bone.axis = Some((DVec3::new(v[0], v[1], v[2]), order));
                        }
                        "dof" => {
                            bone.dofs = args
                                .iter()
                                .map(|w| {
                                    parse_dof(w).ok_or_else(|| {
                                        err(line, format!("unknown dof `{}`", show(w)))
                                    })
                                })
                                .collect::<Result<_, _>>()?;
                        }
                        // id, bodymass, cofmass, limits and their continuation lines.
                        _ => {}
                    }
                }
            },
            "hierarchy" => match key.as_str() {
                "begin" => in_hierarchy_block = true,
                "end" => in_hierarchy_block = false,
                _ if in_hierarchy_block => {
                    hierarchy.push((line, words.iter().map(|w| show(w)).collect()));
                }
                _ => {}
            },
            _ => {}
        }
    }
    if current.is_some() {
        return Err(err(
            last_line,
            "file ends inside a bone (truncated?)".into(),
        ));
    }
    if root_order.is_empty() {
        root_order = vec![
            Dof::Translate(Axis::X),
            Dof::Translate(Axis::Y),
            Dof::Translate(Axis::Z),
            Dof::Rotate(Axis::X),
            Dof::Rotate(Axis::Y),
            Dof::Rotate(Axis::Z),
        ];
    }

    let to_deg = |v: f64| if degrees { v } else { v.to_degrees() };
    let length_scale = METRES_PER_INCH / length_unit;
    let mut bones = vec![Bone {
        name: "root".into(),
        direction: DVec3::ZERO,
        length: 0.0,
        axis: extrinsic(&root_axis, root_orientation.to_array().map(to_deg)),
        dofs: root_order.clone(),
    }];
    for rb in raw {
        let name = rb
            .name
            .ok_or_else(|| err(rb.line, "bone without a name".into()))?;
        let dir = rb
            .direction
            .ok_or_else(|| err(rb.line, format!("bone `{name}` has no direction")))?;
        let length = rb
            .length
            .ok_or_else(|| err(rb.line, format!("bone `{name}` has no length")))?;
        let dir = if dir.length() > 0.0 {
            dir.normalize()
        } else {
            dir
        };
        let axis = match rb.axis {
            Some((angles, order)) => extrinsic(&order, angles.to_array().map(to_deg)),
            None => DQuat::IDENTITY,
        };
        if bones.iter().any(|b| b.name == name) {
            return Err(err(rb.line, format!("bone `{name}` is defined twice")));
        }
        bones.push(Bone {
            name,
            direction: dir,
            length: length * length_scale,
            axis,
            dofs: rb.dofs,
        });
    }
    if bones.len() == 1 {
        return Err(ParseError::new(
            path,
            None,
            "no bones: the skeleton has no `:bonedata`",
        ));
    }

    // Parents from the hierarchy, then reorder depth first from the root.
    let index: HashMap<String, usize> = bones
        .iter()
        .enumerate()
        .map(|(i, b)| (b.name.clone(), i))
        .collect();
    let mut parent_of: Vec<Option<usize>> = vec![None; bones.len()];
    for (line, names) in &hierarchy {
        let p = *index.get(&names[0]).ok_or_else(|| {
            err(
                *line,
                format!("hierarchy names unknown bone `{}`", names[0]),
            )
        })?;
        for child in &names[1..] {
            let c = *index
                .get(child)
                .ok_or_else(|| err(*line, format!("hierarchy names unknown bone `{child}`")))?;
            if c == 0 || parent_of[c].is_some() {
                return Err(err(
                    *line,
                    format!("bone `{child}` is given a second parent"),
                ));
            }
            parent_of[c] = Some(p);
        }
    }
    let mut order = Vec::with_capacity(bones.len());
    let mut stack = vec![0usize];
    while let Some(b) = stack.pop() {
        order.push(b);
        let kids: Vec<usize> = (0..bones.len())
            .filter(|&c| parent_of[c] == Some(b))
            .collect();
        stack.extend(kids.into_iter().rev());
    }
    if order.len() != bones.len() {
        let orphan = (1..bones.len()).find(|i| !order.contains(i)).unwrap_or(0);
        return Err(ParseError::new(
            path,
            None,
            format!(
                "bone `{}` is not connected to the root in `:hierarchy`",
                bones[orphan].name
            ),
        ));
    }
    let new_index: HashMap<usize, usize> = order
        .iter()
        .enumerate()
        .map(|(new, &old)| (old, new))
        .collect();
    let parents = order
        .iter()
        .map(|&old| parent_of[old].map(|p| new_index[&p]))
        .collect();
    let bones = order.iter().map(|&old| bones[old].clone()).collect();
    Ok(Asf {
        path: path.to_path_buf(),
        bones,
        parents,
        root_order,
        root_axis_order: root_axis,
        root_position: root_position * length_scale,
        length_scale,
        degrees,
    })
}

/// ASF `axis a b c XYZ`: one angle (degrees) per letter, the first letter applied
/// first (extrinsic), i.e. `R_Z(c) · R_Y(b) · R_X(a)`.
pub(super) fn extrinsic(order: &[Axis], degrees: [f64; 3]) -> DQuat {
    order
        .iter()
        .zip(degrees)
        .fold(DQuat::IDENTITY, |q, (&axis, deg)| {
            rotation::axis_rotation(axis, deg) * q
        })
}

fn parse_axis_order(word: &[u8]) -> Option<Vec<Axis>> {
    if word.len() != 3 {
        return None;
    }
    let axes: Option<Vec<Axis>> = word.iter().map(|&c| Axis::from_letter(c)).collect();
    axes.filter(|a| a[0] != a[1] && a[1] != a[2] && a[0] != a[2])
}

fn parse_dof(word: &[u8]) -> Option<Dof> {
    let lower = word.to_ascii_lowercase();
    let (kind, axis) = match lower.as_slice() {
        [k, a] => (*k, Axis::from_letter(*a)?),
        _ => return None,
    };
    match kind {
        b'r' => Some(Dof::Rotate(axis)),
        b't' => Some(Dof::Translate(axis)),
        _ => None,
    }
}
