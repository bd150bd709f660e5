//! Inputs the fuzz targets (`fuzz/`) found, minimised, kept in
//! `tests/fuzz-regressions/`: each goes through its reader and must come back as the
//! expected `Ok` or `ParseError`, never a panic. Plus headers that claim far more
//! data than the file holds, which must fail with a clear error (and at once: the
//! readers only allocate for data they have read).

use motion_formats::formats::amc;
use motion_formats::formats::asf::{self, Asf};
use motion_formats::formats::bvh::{self, BvhUnits};
use std::path::{Path, PathBuf};

fn regression(name: &str) -> (PathBuf, Vec<u8>) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fuzz-regressions")
        .join(name);
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    (path, bytes)
}

/// The skeleton the `amc` fuzz target reads every input against.
fn fuzz_skeleton() -> Asf {
    asf::parse_asf(
        include_bytes!("../../../fuzz/skeletons/acclaim31.asf"),
        Path::new("acclaim31.asf"),
    )
    .expect("the fuzz target's skeleton parses")
}

/// Checks an error's `path:line: message` form and its message.
fn assert_error(e: impl std::fmt::Display, file: &str, line: Option<usize>, message: &str) {
    let e = e.to_string();
    let prefix = match line {
        Some(line) => format!("{file}:{line}: "),
        None => format!("{file}: "),
    };
    assert!(e.contains(&prefix), "expected `{prefix}` in: {e}");
    assert!(e.contains(message), "expected `{message}` in: {e}");
}

fn bvh_error(name: &str, line: usize, message: &str) {
    let (path, bytes) = regression(name);
    match bvh::parse(&bytes, &path, BvhUnits::Auto) {
        Ok(_) => panic!("{name}: must be rejected"),
        Err(e) => assert_error(e, name, Some(line), message),
    }
}

/// Found by the `bvh` target (its write-then-read check): an offset that fits f64 but
/// not f32 was read as infinity, written as `inf` and could not be read back.
#[test]
fn an_offset_beyond_f32_is_an_error() {
    bvh_error(
        "bvh-offset-overflows-f32.bvh",
        4,
        "OFFSET value `1e39` is out of range (beyond ±1e12)",
    );
}

/// The same overflow through a position channel in the frame data.
#[test]
fn a_position_value_beyond_f32_is_an_error() {
    bvh_error(
        "bvh-position-overflows-f32.bvh",
        10,
        "frame 1: position value `1e39` is out of range (beyond ±1e12)",
    );
}

/// A frame time of 1e-12 s gave 10^12 fps, which the writer's ten decimals turn into
/// `Frame Time: 0.0000000000`, a file that reads back as an error.
#[test]
fn a_frame_time_beyond_the_writer_is_an_error() {
    bvh_error(
        "bvh-tiny-frame-time.bvh",
        9,
        "frame time 0.000000000001 s is out of range (1e-6 to 3600 s)",
    );
}

/// Frame number `usize::MAX` followed by another frame overflowed `prev + 1` (a
/// panic with overflow checks on, as the fuzz build has them).
#[test]
fn the_largest_frame_number_followed_by_another_is_an_error() {
    let (path, bytes) = regression("amc-frame-number-overflow.amc");
    let e = amc::parse_amc(&bytes, &path, &fuzz_skeleton(), 120.0)
        .expect_err("frame 0 does not follow frame usize::MAX");
    assert_error(
        e,
        "amc-frame-number-overflow.amc",
        Some(33),
        "frame 0 follows frame 18446744073709551615",
    );
}

/// Every regression input goes through the reader of its extension without a panic.
#[test]
fn every_kept_input_is_read_without_a_panic() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz-regressions");
    let asf = fuzz_skeleton();
    let mut seen = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let bytes = std::fs::read(&path).unwrap();
        match path.extension().and_then(|e| e.to_str()) {
            Some("bvh") => drop(bvh::parse(&bytes, &path, BvhUnits::Auto)),
            Some("asf") => drop(asf::parse_asf(&bytes, &path)),
            Some("amc") => drop(amc::parse_amc(&bytes, &path, &asf, 120.0)),
            _ => continue,
        }
        seen += 1;
    }
    assert!(seen >= 4, "only {seen} inputs in {}", dir.display());
}

const ONE_JOINT: &str = "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n  End Site\n  {\n    OFFSET 0 10 0\n  }\n}\nMOTION\n";

fn parse_bvh(text: &str) -> Result<bvh::Bvh, motion_formats::ParseError> {
    bvh::parse(text.as_bytes(), Path::new("huge.bvh"), BvhUnits::Auto)
}

/// A trillion frames declared, none there: an error naming the count as written, not
/// a trillion-frame allocation.
#[test]
fn a_huge_frame_count_without_data_is_an_error() {
    let e = parse_bvh(&format!(
        "{ONE_JOINT}Frames: 1000000000000\nFrame Time: 0.033\n"
    ))
    .unwrap_err();
    assert_error(
        e,
        "huge.bvh",
        Some(13),
        "truncated: `Frames:` declares 1000000000000 frames, the file holds 0",
    );

    // Past usize, the count is still shown as the file writes it.
    let e = parse_bvh(&format!(
        "{ONE_JOINT}Frames: 1e300\nFrame Time: 0.033\n0 0 0 0 0 0\n"
    ))
    .unwrap_err();
    assert_error(
        e,
        "huge.bvh",
        Some(14),
        "`Frames:` declares 1e300 frames, the file holds 1",
    );
}

#[test]
fn a_huge_channel_count_is_an_error() {
    let e = parse_bvh("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 4000000000 Xposition\n")
        .unwrap_err();
    assert_error(e, "huge.bvh", Some(5), "bad channel count `4000000000`");

    // A count the parser accepts, with the names missing.
    let e = parse_bvh("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 64 Xposition\n")
        .unwrap_err();
    assert_error(
        e,
        "huge.bvh",
        Some(5),
        "CHANNELS declares 64 channels, the file ends after 1",
    );
}

/// A huge AMC frame number with nothing behind it: an error for the missing bones.
#[test]
fn a_huge_amc_frame_number_without_data_is_an_error() {
    let e = amc::parse_amc(
        b":FULLY-SPECIFIED\n:DEGREES\n4294967295\n",
        Path::new("huge.amc"),
        &fuzz_skeleton(),
        120.0,
    )
    .unwrap_err();
    assert_error(
        e,
        "huge.amc",
        Some(3),
        "frame 4294967295 has no values for bone `root` (truncated?)",
    );
}
