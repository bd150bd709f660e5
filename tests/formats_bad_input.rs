//! Bad input gets an error that names the file and the line, never a panic, and
//! nothing partial is written.

use motion_studio::formats::{amc, asf, bvh};
use motion_studio::kinematics;
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

fn tiny_bvh() -> String {
    std::fs::read_to_string(fixture("tiny.bvh")).unwrap()
}

fn bvh_error(text: &str) -> String {
    let e = bvh::parse(text.as_bytes(), Path::new("bad.bvh"), bvh::BvhUnits::Auto)
        .expect_err("must be rejected");
    e.to_string()
}

#[test]
fn the_fixture_itself_is_good_and_rotates_as_written() {
    let b = bvh::parse(
        tiny_bvh().as_bytes(),
        Path::new("tiny.bvh"),
        bvh::BvhUnits::Auto,
    )
    .unwrap();
    assert_eq!(b.skeleton.names(), ["Hips", "Spine", "Leg_L"]);
    assert_eq!(b.motion.frames(), 3);
    assert!((b.motion.fps - 30.0).abs() < 1e-3);
    assert_eq!(
        b.scale, 0.01,
        "a 2 m tall skeleton in file units is centimetres"
    );
    let world = kinematics::forward(&b.skeleton, &b.motion);
    // Frame 1: Hips yawed 90 degrees about Y, so the leg's +X offset points to -Z.
    let leg = world[3 + 2];
    assert!(
        (leg - glam::Vec3::new(0.01, 0.9, -0.1)).length() < 1e-5,
        "{leg}"
    );
}

#[test]
fn truncated_motion_names_the_last_line() {
    let text = tiny_bvh();
    let cut = &text[..text.rfind("2.0 90.0").unwrap()];
    let e = bvh_error(cut);
    assert!(e.starts_with("bad.bvh:29:"), "{e}");
    assert!(e.contains("truncated"), "{e}");
    assert!(e.contains("declares 3 frames, the file holds 2"), "{e}");
}

#[test]
fn truncated_hierarchy_is_an_error() {
    let text = tiny_bvh();
    let e = bvh_error(&text[..text.find("JOINT Leg_L").unwrap()]);
    assert!(e.contains("file ends inside the hierarchy"), "{e}");
    let e = bvh_error(&text[..text.find("Frame Time").unwrap()]);
    assert!(e.contains("Frame Time"), "{e}");
}

#[test]
fn a_frame_with_too_few_values_is_reported_on_its_line() {
    let text = tiny_bvh().replace(
        "1.0 90.0 0.0 0.0 0.0 90.0 20.0",
        "1.0 90.0 0.0 0.0 90.0 20.0",
    );
    let e = bvh_error(&text);
    assert!(e.starts_with("bad.bvh:29:"), "{e}");
    assert!(
        e.contains("frame 2 has 11 values, the hierarchy declares 12 channels"),
        "{e}"
    );
}

#[test]
fn a_channel_list_shorter_than_its_count_is_an_error() {
    let text = tiny_bvh().replace(
        "CHANNELS 3 Zrotation Xrotation Yrotation",
        "CHANNELS 3 Zrotation Xrotation",
    );
    let e = bvh_error(&text);
    assert!(
        e.contains("CHANNELS declares 3 channels but lists 2"),
        "{e}"
    );
    let text = tiny_bvh().replace("CHANNELS 3 Zrotation", "CHANNELS 3 Wrotation");
    assert!(bvh_error(&text).contains("not a channel name"));
}

#[test]
fn non_numeric_and_nan_values_are_errors() {
    let text = tiny_bvh().replace("2.0 90.0 0.0 0.0", "2.0 abc 0.0 0.0");
    let e = bvh_error(&text);
    assert!(
        e.starts_with("bad.bvh:30:") && e.contains("expected a number, found `abc`"),
        "{e}"
    );
    let text = tiny_bvh().replace("2.0 90.0 0.0 0.0", "2.0 nan 0.0 0.0");
    let e = bvh_error(&text);
    assert!(
        e.starts_with("bad.bvh:30:") && e.contains("not a finite number"),
        "{e}"
    );
    let text = tiny_bvh().replace("OFFSET 10.0 0.0 0.0", "OFFSET 10.0 inf 0.0");
    assert!(bvh_error(&text).starts_with("bad.bvh:17:"));
}

#[test]
fn empty_files_and_hierarchies_are_errors() {
    assert!(bvh_error("").contains("empty file"));
    let e = bvh_error("HIERARCHY\nMOTION\nFrames: 0\nFrame Time: 0.033\n");
    assert!(e.contains("no joints"), "{e}");
    assert!(bvh_error("HIERARCHY\nROOT Hips\n").contains("ends inside the hierarchy"));
    assert!(bvh_error("not a bvh file").contains("expected `HIERARCHY`"));
}

#[test]
fn huge_frame_counts_fail_without_allocating_them() {
    let text = tiny_bvh().replace("Frames: 3", "Frames: 999999999999");
    assert!(bvh_error(&text).contains("truncated"));
}

#[test]
fn the_bvh_file_reader_names_missing_files_and_folders() {
    let e = bvh::read_file(Path::new("/no/such/clip.bvh"), bvh::BvhUnits::Auto).unwrap_err();
    assert!(e.to_string().contains("/no/such/clip.bvh"), "{e}");
    let dir = tempfile::tempdir().unwrap();
    let e = bvh::read_file(dir.path(), bvh::BvhUnits::Auto).unwrap_err();
    assert!(e.to_string().contains("is a directory"), "{e}");
}

fn tiny_asf() -> asf::Asf {
    asf::read_asf(&fixture("tiny.asf")).unwrap()
}

fn amc_error(text: &[u8]) -> String {
    amc::parse_amc(text, Path::new("bad.amc"), &tiny_asf(), 120.0)
        .expect_err("must be rejected")
        .to_string()
}

#[test]
fn the_amc_fixture_reads_with_latin1_bytes_and_bends_the_knee() {
    let asf = tiny_asf();
    let m = amc::read_amc(&fixture("tiny.amc"), &asf).unwrap();
    assert_eq!(m.frames(), 2);
    let s = asf.skeleton();
    let world = kinematics::forward(&s, &m);
    let n = s.len();
    let unit = 0.0254 / 0.45;
    // Frame 2: lfemur rx = 90 turns the thigh (pointing down, -Y) to -Z, and the
    // root's 90 degrees about Y turn -Z into -X.
    let knee = world[n + s.index_of("ltibia").unwrap()];
    let expected = glam::Vec3::new(-18.0 * unit as f32, 40.0 * unit as f32, 0.0);
    assert!((knee - expected).length() < 1e-5, "{knee} vs {expected}");
}

#[test]
fn amc_unknown_bone_truncation_and_bad_values_are_errors() {
    let good = std::fs::read(fixture("tiny.amc")).unwrap();
    let text = String::from_utf8_lossy(&good).into_owned();

    let e = amc_error(text.replace("ltibia 90", "lknee 90").as_bytes());
    assert!(
        e.starts_with("bad.amc:12:") && e.contains("unknown bone `lknee` in frame 2"),
        "{e}"
    );

    let cut = &text[..text.rfind("lowerback").unwrap()];
    let e = amc_error(cut.as_bytes());
    assert!(
        e.contains("frame 2 has no values for bone `lowerback`"),
        "{e}"
    );

    let e = amc_error(text.replace("lfemur 90 0 0", "lfemur 90 0").as_bytes());
    assert!(
        e.starts_with("bad.amc:11:") && e.contains("has 2 values, its dof list has 3"),
        "{e}"
    );

    let e = amc_error(text.replace("ltibia 90", "ltibia NaN").as_bytes());
    assert!(
        e.starts_with("bad.amc:12:") && e.contains("not a finite number"),
        "{e}"
    );

    let e = amc_error(b":FULLY-SPECIFIED\n:DEGREES\n");
    assert!(e.contains("no frames"), "{e}");
}

#[test]
fn asf_errors_name_the_line() {
    let good = std::fs::read_to_string(fixture("tiny.asf")).unwrap();
    let parse = |t: &str| {
        asf::parse_asf(t.as_bytes(), Path::new("bad.asf"))
            .unwrap_err()
            .to_string()
    };
    let e = parse(&good.replace("length 17", "length seventeen"));
    assert!(
        e.starts_with("bad.asf:29:") && e.contains("expected a number"),
        "{e}"
    );
    let e = parse(&good.replace("lfemur ltibia", "lfemur lknee"));
    assert!(e.contains("unknown bone `lknee`"), "{e}");
    let e = parse(&good[..good.find("  end\n:hierarchy").unwrap()]);
    assert!(e.contains("ends inside a bone"), "{e}");
    let e = parse(":version 1.10\n:units\n  length 0.45\n");
    assert!(e.contains("no bones"), "{e}");
}
