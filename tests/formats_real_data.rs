//! The readers, FK and the BVH writer on every real file in ../shared/data.

mod common;

use glam::Vec3;
use motion_studio::formats::{self, amc, bvh};
use motion_studio::kinematics;
use rayon::prelude::*;

#[test]
fn every_amc_and_bvh_file_loads() {
    let amc = common::files_with_ext(&common::hdm05(), "amc");
    let bvh = common::files_with_ext(&common::bandai2(), "bvh");
    assert_eq!(amc.len(), 287);
    assert_eq!(bvh.len(), 350);
    let frames: usize = amc
        .par_iter()
        .chain(bvh.par_iter())
        .map(|p| {
            let m = formats::load_motion(p, None).unwrap_or_else(|e| panic!("{e}"));
            assert!(m.motion.frames() > 10, "{}", p.display());
            let world = kinematics::forward(&m.skeleton, &m.motion);
            assert!(world.iter().all(|v| v.is_finite()));
            m.motion.frames()
        })
        .sum();
    // HDM05 70,996 frames at 120 fps, Bandai 55,617 at 30 fps (the files' own counts).
    assert_eq!(frames, 70_996 + 55_617);
}

/// 3x3 matrices in f64, written out here so the check does not share code with the
/// library's quaternion FK.
type M3 = [[f64; 3]; 3];

fn rot(axis: char, deg: f64) -> M3 {
    let (s, c) = deg.to_radians().sin_cos();
    match axis {
        'X' => [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]],
        'Y' => [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]],
        'Z' => [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
        _ => unreachable!(),
    }
}

fn mul(a: M3, b: M3) -> M3 {
    let mut m = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

fn apply(a: M3, v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| (0..3).map(|k| a[i][k] * v[k]).sum())
}

fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn transpose(a: M3) -> M3 {
    [0, 1, 2].map(|i| [0, 1, 2].map(|j| a[j][i]))
}

fn close(a: Vec3, b: [f64; 3], tol: f64) -> bool {
    (a.x as f64 - b[0]).abs() < tol
        && (a.y as f64 - b[1]).abs() < tol
        && (a.z as f64 - b[2]).abs() < tol
}

#[test]
fn bvh_fk_matches_a_hand_computation() {
    // Bandai: every joint has `Xposition Yposition Zposition Zrotation Xrotation
    // Yrotation`, and positions replace offsets. Chain joint_Root > Hips > Spine >
    // Chest > Neck > Head, frame 10 of one take, centimetres in the file.
    let path = common::bandai2().join("dataset-2_walk_normal_001.bvh");
    let text = std::fs::read_to_string(&path).unwrap();
    let motion_at = text.find("Frame Time:").unwrap();
    let rows: Vec<Vec<f64>> = text[motion_at..]
        .lines()
        .skip(1)
        .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
        .collect();
    let frame = &rows[10];
    let (mut pos, mut rotm) = (
        [0.0; 3],
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
    );
    // Joints 0..=5 in file order are the chain; each has 6 values.
    for j in 0..=5 {
        let v = &frame[6 * j..6 * j + 6];
        let local_t = [v[0], v[1], v[2]];
        pos = add(pos, apply(rotm, local_t));
        let local_r = mul(mul(rot('Z', v[3]), rot('X', v[4])), rot('Y', v[5]));
        rotm = mul(rotm, local_r);
    }
    let expected_head = pos.map(|c| c / 100.0);

    let m = formats::load_motion(&path, None).unwrap();
    let world = kinematics::forward(&m.skeleton, &m.motion);
    let head = m.skeleton.index_of("Head").unwrap();
    let got = world[10 * m.skeleton.len() + head];
    assert!(
        close(got, expected_head, 1e-5),
        "{got} vs {expected_head:?}"
    );
    // And the person stands: head above 1.3 m.
    assert!(expected_head[1] > 1.3);
}

#[test]
fn amc_fk_matches_a_hand_computation() {
    // HDM05 actor bd, left knee (the start of `ltibia` = end of `lfemur`), worked out
    // with the ASF rule global = parent · C · M · C⁻¹ from numbers of HDM_bd.asf:
    //   lhipjoint: direction 0.567149 -0.783011 0.255413, length 2.28399, axis 0 0 0
    //   lfemur:    direction 0.34202 -0.939693 0, length 7.34031, axis 0 0 20 XYZ, dof rx ry rz
    //   root: order TX TY TZ RX RY RZ, axis XYZ; units: length 0.45 (1/0.45 inch), degrees.
    let path = common::hdm05().join("train/squat/HDM_bd_squat1Reps_001_120.amc");
    let text = String::from_utf8_lossy(&std::fs::read(&path).unwrap()).into_owned();
    let value_of = |bone: &str| -> Vec<f64> {
        text.lines()
            .find(|l| l.split_whitespace().next() == Some(bone))
            .unwrap()
            .split_whitespace()
            .skip(1)
            .map(|v| v.parse().unwrap())
            .collect()
    };
    let root = value_of("root");
    let lfemur = value_of("lfemur");
    let unit = 0.0254 / 0.45;
    let norm = |v: [f64; 3]| {
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        v.map(|c| c / n)
    };
    let scale = |v: [f64; 3], s: f64| v.map(|c| c * s);
    let g_root = mul(mul(rot('Z', root[5]), rot('Y', root[4])), rot('X', root[3]));
    let c = rot('Z', 20.0);
    let m = mul(
        mul(rot('Z', lfemur[2]), rot('Y', lfemur[1])),
        rot('X', lfemur[0]),
    );
    let g_femur = mul(g_root, mul(mul(c, m), transpose(c)));
    let hip = add(
        scale([root[0], root[1], root[2]], unit),
        apply(
            g_root,
            scale(norm([0.567149, -0.783011, 0.255413]), 2.28399 * unit),
        ),
    );
    let knee = add(
        hip,
        apply(
            g_femur,
            scale(norm([0.34202, -0.939693, 0.0]), 7.34031 * unit),
        ),
    );

    let loaded = formats::load_motion(&path, None).unwrap();
    let world = kinematics::forward(&loaded.skeleton, &loaded.motion);
    let s = &loaded.skeleton;
    assert!(close(world[s.index_of("lfemur").unwrap()], hip, 1e-5));
    let got = world[s.index_of("ltibia").unwrap()];
    assert!(close(got, knee, 1e-5), "{got} vs {knee:?}");
    // A knee is about half a metre above the ground when standing.
    assert!((0.3..0.7).contains(&knee[1]), "{knee:?}");
}

fn max_distance(a: &[Vec3], b: &[Vec3]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(p, q)| p.distance(*q))
        .fold(0.0, f32::max)
}

#[test]
fn bvh_write_then_read_keeps_world_positions() {
    let files = common::files_with_ext(&common::bandai2(), "bvh");
    let worst = files
        .par_iter()
        .map(|p| {
            let original = bvh::read_file(p, bvh::BvhUnits::Auto).unwrap();
            let text =
                bvh::write(&original.skeleton, &original.channels, &original.motion).unwrap();
            let back = bvh::parse(text.as_bytes(), p, bvh::BvhUnits::Auto).unwrap();
            assert_eq!(back.skeleton.names(), original.skeleton.names());
            assert_eq!(back.channels, original.channels, "channel orders kept");
            assert_eq!(back.motion.frames(), original.motion.frames());
            assert!((back.motion.fps - original.motion.fps).abs() < 1e-3);
            max_distance(
                &kinematics::forward(&original.skeleton, &original.motion),
                &kinematics::forward(&back.skeleton, &back.motion),
            )
        })
        .reduce(|| 0.0, f32::max);
    eprintln!("BVH write/read: worst position error {worst:e} m");
    assert!(worst < 1e-4, "worst position error {worst} m");
}

#[test]
fn amc_to_bvh_keeps_world_positions_within_a_millimetre() {
    let files = common::files_with_ext(&common::hdm05(), "amc");
    let worst = files
        .par_iter()
        .map(|p| {
            let m = formats::load_motion(p, None).unwrap();
            let channels = bvh::standard_channels(&m.skeleton);
            let text = bvh::write(&m.skeleton, &channels, &m.motion).unwrap();
            let back = bvh::parse(text.as_bytes(), p, bvh::BvhUnits::Auto).unwrap();
            assert_eq!(back.skeleton.names(), m.skeleton.names());
            assert_eq!(back.motion.frames(), m.motion.frames());
            let a = kinematics::forward(&m.skeleton, &m.motion);
            let b = kinematics::forward(&back.skeleton, &back.motion);
            max_distance(&a, &b)
        })
        .reduce(|| 0.0, f32::max);
    eprintln!("AMC -> BVH: worst position error {worst:e} m");
    assert!(worst < 1e-3, "worst position error {worst} m");
}

#[test]
fn each_hdm05_actor_finds_its_own_skeleton() {
    for actor in ["bd", "bk", "dg", "mm", "tr"] {
        let amc = common::files_with_ext(&common::hdm05(), "amc")
            .into_iter()
            .find(|p| {
                p.file_name()
                    .unwrap()
                    .to_string_lossy()
                    .starts_with(&format!("HDM_{actor}_"))
            })
            .unwrap();
        let asf = amc::find_skeleton(&amc).unwrap();
        assert_eq!(
            asf.file_name().unwrap(),
            format!("HDM_{actor}.asf").as_str()
        );
    }
}
