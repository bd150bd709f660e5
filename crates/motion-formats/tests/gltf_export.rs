//! `formats::gltf::write_glb` on real clips of both data sets, read back with the
//! `gltf` crate: the document validates, the nodes are the joints, and the animation,
//! evaluated at every key by walking the node tree here (f64, no code shared with the
//! library's FK), puts every joint where `kinematics::forward` does, within 1 mm.
//! Plus input the writer must refuse with an error, not a panic.

use glam::{DQuat, DVec3, Quat, Vec3};
use gltf::animation::util::ReadOutputs;
use motion_formats::Error;
use motion_formats::formats::{self, gltf::write_glb};
use motion_formats::kinematics::{self, Motion};
use motion_formats::skeleton::{Joint, Skeleton};
use std::path::PathBuf;

/// The real data sets: `$MOTION_STUDIO_DATA`, else `shared/data` beside the repo
/// (as the workspace tests find them).
fn data_dir() -> PathBuf {
    let dir = std::env::var_os("MOTION_STUDIO_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"));
    assert!(
        dir.join("hdm05").is_dir() && dir.join("bandai2").is_dir(),
        "real data not found at {} (set MOTION_STUDIO_DATA)",
        dir.display()
    );
    dir
}

/// Five actors, each with its own ASF, and clips that travel (jog), lie down and kick.
const HDM05: [&str; 5] = [
    "train/jogLeftCircle/HDM_bd_jogLeftCircle4StepsRstart_001_120.amc",
    "train/kickLFront/HDM_bk_kickLFront1Reps_007_120.amc",
    "train/depositFloorR/HDM_dg_depositFloorR_013_120.amc",
    "test/lieDownFloor/HDM_mm_lieDownFloor_015_120.amc",
    "test/depositFloorR/HDM_tr_depositFloorR_027_120.amc",
];

const BANDAI: [&str; 3] = [
    "dataset-2_walk_normal_001.bvh",
    "dataset-2_run_active_002.bvh",
    "dataset-2_wave-left-hand_feminine_003.bvh",
];

/// What one clip's check found.
struct Checked {
    max_error_m: f64,
    translation_channels: usize,
}

/// Writes the clip, reads it back and compares it with the library's FK.
fn check_roundtrip(skeleton: &Skeleton, motion: &Motion, label: &str) -> Checked {
    let n = skeleton.len();
    let frames = motion.frames();
    let bytes = write_glb(skeleton, motion).unwrap_or_else(|e| panic!("{label}: {e}"));
    assert_eq!(&bytes[..4], b"glTF", "{label}");
    assert_eq!(bytes.len() % 4, 0, "{label}");
    assert_eq!(
        u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize,
        bytes.len(),
        "{label}: header length"
    );

    // `from_slice` validates the document.
    let gltf = gltf::Gltf::from_slice(&bytes).unwrap_or_else(|e| panic!("{label}: {e}"));
    let blob = gltf.blob.as_deref().expect("a BIN chunk");
    let buffer = |b: gltf::Buffer| match b.source() {
        gltf::buffer::Source::Bin => Some(blob),
        gltf::buffer::Source::Uri(_) => None,
    };

    // Nodes: one per joint, in order, named as the joints, children as the skeleton's.
    let nodes: Vec<_> = gltf.nodes().collect();
    assert_eq!(nodes.len(), n, "{label}");
    let mut parent = vec![None; n];
    for node in &nodes {
        assert_eq!(
            node.name(),
            Some(skeleton.joints[node.index()].name.as_str()),
            "{label}"
        );
        for child in node.children() {
            parent[child.index()] = Some(node.index());
        }
        let (t, r, s) = node.transform().decomposed();
        assert_eq!(
            Vec3::from(t),
            skeleton.joints[node.index()].offset,
            "{label}"
        );
        assert_eq!(r, [0.0, 0.0, 0.0, 1.0], "{label}");
        assert_eq!(s, [1.0, 1.0, 1.0], "{label}");
    }
    let expected_parents: Vec<_> = skeleton.joints.iter().map(|j| j.parent).collect();
    assert_eq!(parent, expected_parents, "{label}");
    let scene = gltf.default_scene().expect("a default scene");
    let roots: Vec<_> = scene.nodes().map(|n| n.index()).collect();
    let expected_roots: Vec<_> = (0..n).filter(|&j| parent[j].is_none()).collect();
    assert_eq!(roots, expected_roots, "{label}");

    // The skin: every joint, and inverse bind matrices that undo the rest pose.
    let skin = gltf.skins().next().expect("a skin");
    let joints: Vec<_> = skin.joints().map(|j| j.index()).collect();
    assert_eq!(joints, (0..n).collect::<Vec<_>>(), "{label}");
    let ibm: Vec<_> = skin
        .reader(buffer)
        .read_inverse_bind_matrices()
        .unwrap()
        .collect();
    assert_eq!(ibm.len(), n);
    let mut rest = vec![DVec3::ZERO; n];
    for (j, joint) in skeleton.joints.iter().enumerate() {
        rest[j] = joint.parent.map_or(DVec3::ZERO, |p| rest[p]) + joint.offset.as_dvec3();
        let undone = glam::Mat4::from_cols_array_2d(&ibm[j]).transform_point3(rest[j].as_vec3());
        assert!(undone.length() < 1e-5, "{label}: joint {j} bind {undone}");
    }

    // The animation: per node, a rotation and maybe a translation per key.
    let animations: Vec<_> = gltf.animations().collect();
    assert_eq!(animations.len(), 1, "{label}");
    let mut rotations: Vec<Option<Vec<[f32; 4]>>> = vec![None; n];
    let mut translations: Vec<Option<Vec<[f32; 3]>>> = vec![None; n];
    let mut times: Option<Vec<f32>> = None;
    for channel in animations[0].channels() {
        let node = channel.target().node().index();
        let sampler = channel.sampler();
        assert_eq!(
            sampler.interpolation(),
            gltf::animation::Interpolation::Linear,
            "{label}"
        );
        let reader = channel.reader(buffer);
        let input: Vec<f32> = reader.read_inputs().unwrap().collect();
        assert_eq!(input.len(), frames, "{label}");
        // The input accessor's max is the clip's duration.
        let max = sampler.input().max().expect("input max")[0]
            .as_f64()
            .unwrap();
        assert!(
            (max - (frames - 1) as f64 / motion.fps as f64).abs() < 1e-5,
            "{label}: duration {max}"
        );
        match &times {
            Some(t) => assert_eq!(t, &input, "{label}"),
            None => times = Some(input),
        }
        match reader.read_outputs().unwrap() {
            ReadOutputs::Rotations(r) => {
                assert!(rotations[node].is_none(), "{label}: two rotation channels");
                rotations[node] = Some(r.into_f32().collect());
            }
            ReadOutputs::Translations(t) => {
                assert!(translations[node].is_none(), "{label}: two translations");
                translations[node] = Some(t.collect());
            }
            _ => panic!("{label}: unexpected channel"),
        }
    }
    let times = times.expect("some channel");
    for (f, &t) in times.iter().enumerate() {
        let expected = f as f64 / motion.fps as f64;
        assert!(
            (t as f64 - expected).abs() < 1e-6,
            "{label}: key {f} at {t}"
        );
    }
    assert!(
        rotations.iter().all(Option::is_some),
        "{label}: a joint without rotation"
    );
    let duration = *times.last().unwrap() as f64;
    assert!(
        (duration - (frames - 1) as f64 / motion.fps as f64).abs() < 1e-5,
        "{label}: duration {duration}"
    );

    // Evaluate every key: world = parent world * T * R, from the file's data alone.
    let fk = kinematics::forward(skeleton, motion);
    let mut max_error: f64 = 0.0;
    let mut world_pos = vec![DVec3::ZERO; n];
    let mut world_rot = vec![DQuat::IDENTITY; n];
    let order = depth_first(&nodes, &roots);
    for f in 0..frames {
        for &j in &order {
            let (rest_t, _, _) = nodes[j].transform().decomposed();
            let t = translations[j].as_ref().map_or(rest_t, |t| t[f]);
            let t = Vec3::from(t).as_dvec3();
            let r = rotations[j].as_ref().unwrap()[f];
            let r = DQuat::from_xyzw(r[0] as f64, r[1] as f64, r[2] as f64, r[3] as f64);
            assert!((r.length() - 1.0).abs() < 1e-5, "{label}: unit quaternion");
            match parent[j] {
                Some(p) => {
                    world_pos[j] = world_pos[p] + world_rot[p] * t;
                    world_rot[j] = world_rot[p] * r;
                }
                None => {
                    world_pos[j] = t;
                    world_rot[j] = r;
                }
            }
        }
        for j in 0..n {
            let error = world_pos[j].distance(fk[f * n + j].as_dvec3());
            assert!(
                error < 1e-3,
                "{label}: frame {f} joint {} off by {error} m",
                skeleton.joints[j].name
            );
            max_error = max_error.max(error);
        }
    }
    Checked {
        max_error_m: max_error,
        translation_channels: translations.iter().flatten().count(),
    }
}

/// Nodes in an order where every parent comes before its children.
fn depth_first(nodes: &[gltf::Node], roots: &[usize]) -> Vec<usize> {
    let mut order = Vec::new();
    let mut stack: Vec<usize> = roots.iter().rev().copied().collect();
    while let Some(j) = stack.pop() {
        order.push(j);
        let children: Vec<_> = nodes[j].children().map(|c| c.index()).collect();
        stack.extend(children.into_iter().rev());
    }
    assert_eq!(order.len(), nodes.len(), "every node reached once");
    order
}

#[test]
fn hdm05_clips_export_and_replay_as_forward_kinematics() {
    let dir = data_dir().join("hdm05");
    let mut worst: f64 = 0.0;
    for name in HDM05 {
        let loaded = formats::load_motion(&dir.join(name), None).unwrap_or_else(|e| panic!("{e}"));
        let checked = check_roundtrip(&loaded.skeleton, &loaded.motion, name);
        // AMC animates the root's position only; every other joint keeps its offset.
        assert_eq!(checked.translation_channels, 1, "{name}");
        worst = worst.max(checked.max_error_m);
    }
    println!("HDM05: max position error {:.3e} m", worst);
}

#[test]
fn bandai_clips_export_and_replay_as_forward_kinematics() {
    let dir = data_dir().join("bandai2");
    let mut worst: f64 = 0.0;
    for name in BANDAI {
        let loaded = formats::load_motion(&dir.join(name), None).unwrap_or_else(|e| panic!("{e}"));
        let checked = check_roundtrip(&loaded.skeleton, &loaded.motion, name);
        // Every joint has position channels, but only `joint_Root` (a root) and
        // `Hips` move; the others repeat their offsets, up to the reader's rounding.
        assert_eq!(checked.translation_channels, 2, "{name}");
        worst = worst.max(checked.max_error_m);
        println!(
            "{name}: {} of {} joints with a translation channel",
            checked.translation_channels,
            loaded.skeleton.len()
        );
    }
    println!("Bandai: max position error {:.3e} m", worst);
}

/// A root with two children: `spine` moves along its bone on the second frame, `leg`
/// only by rounding noise.
fn small_clip() -> (Skeleton, Motion) {
    let skeleton = Skeleton {
        joints: vec![
            Joint::new("hips", None, Vec3::new(0.0, 1.0, 0.0)),
            Joint::new("spine", Some(0), Vec3::new(0.0, 0.2, 0.0)),
            Joint::new("leg", Some(0), Vec3::new(0.1, -0.1, 0.0)),
        ],
    };
    let offsets: Vec<Vec3> = skeleton.joints.iter().map(|j| j.offset).collect();
    let mut translations = offsets.clone();
    translations.extend(&offsets);
    translations[3] = Vec3::new(0.5, 1.0, 0.0);
    translations[4] = Vec3::new(0.0, 0.25, 0.0);
    translations[5].x += 2e-7;
    let rotations = vec![
        Quat::IDENTITY,
        Quat::from_rotation_y(0.5),
        Quat::from_rotation_x(-0.3),
        // Not unit length and in the far hemisphere: the writer normalises and flips.
        -Quat::from_rotation_z(1.0) * 2.0,
        Quat::from_rotation_y(0.7),
        Quat::from_rotation_x(0.4),
    ];
    let motion = Motion {
        fps: 24.0,
        joints: 3,
        rotations,
        translations,
    };
    (skeleton, motion)
}

#[test]
fn translation_channels_only_where_the_translation_moves() {
    let (skeleton, motion) = small_clip();
    let checked = check_roundtrip(&skeleton, &motion, "small");
    // The root always, `spine` because it moves, not `leg` (0.2 µm is noise).
    assert_eq!(checked.translation_channels, 2);
    assert!(checked.max_error_m < 1e-6, "{}", checked.max_error_m);
}

#[test]
fn a_single_frame_exports() {
    let (skeleton, mut motion) = small_clip();
    motion.rotations.truncate(3);
    motion.translations.truncate(3);
    check_roundtrip(&skeleton, &motion, "one frame");
}

fn invalid(skeleton: &Skeleton, motion: &Motion, expected: &str) {
    match write_glb(skeleton, motion) {
        Err(Error::Invalid(m)) => assert!(m.contains(expected), "`{expected}` not in: {m}"),
        Err(e) => panic!("expected Error::Invalid, got {e}"),
        Ok(_) => panic!("expected an error containing `{expected}`"),
    }
}

#[test]
fn bad_input_is_an_error() {
    let (skeleton, motion) = small_clip();

    let mut empty = motion.clone();
    empty.rotations.clear();
    empty.translations.clear();
    invalid(&skeleton, &empty, "the motion has no frames");

    // A real motion, against a skeleton with another joint count.
    let dir = data_dir().join("bandai2");
    let bandai = formats::load_motion(&dir.join(BANDAI[0]), None).unwrap();
    invalid(
        &skeleton,
        &bandai.motion,
        "the motion has 22 joints per frame, the skeleton 3",
    );

    invalid(&Skeleton::default(), &motion, "the skeleton has no joints");

    for fps in [0.0, -30.0, f32::NAN, f32::INFINITY] {
        let mut m = motion.clone();
        m.fps = fps;
        invalid(&skeleton, &m, "is not a positive finite number");
    }

    let mut ragged = motion.clone();
    ragged.rotations.pop();
    invalid(&skeleton, &ragged, "not one of each per joint");
    let mut ragged = motion.clone();
    ragged.translations.pop();
    invalid(&skeleton, &ragged, "not one of each per joint");

    let mut m = motion.clone();
    m.rotations[4] = Quat::from_xyzw(0.0, 0.0, 0.0, 0.0);
    invalid(&skeleton, &m, "frame 1, joint `spine`: rotation");
    m.rotations[4] = Quat::from_xyzw(f32::NAN, 0.0, 0.0, 1.0);
    invalid(&skeleton, &m, "cannot be normalised");

    let mut m = motion.clone();
    m.translations[5] = Vec3::new(f32::INFINITY, 0.0, 0.0);
    invalid(
        &skeleton,
        &m,
        "frame 1, joint `leg`: non-finite translation",
    );

    let mut s = skeleton.clone();
    s.joints[1].offset.y = f32::NAN;
    invalid(&s, &motion, "joint 1 `spine` has a non-finite offset");

    let mut s = skeleton.clone();
    s.joints[1].parent = Some(2);
    invalid(&s, &motion, "not an earlier joint");

    // A rate so low (the smallest positive f32) that frame 1 lies beyond f32 seconds.
    let mut m = motion.clone();
    m.fps = f32::from_bits(1);
    invalid(&skeleton, &m, "are not distinct finite f32 seconds");
}
