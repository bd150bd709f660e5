//! The AMC reader on arbitrary bytes, against one fixed skeleton.
//!
//! Why a fixed ASF rather than splitting the input into ASF and AMC text: AMC is
//! only meaningful against a skeleton, and most mutations of a split input would
//! break the ASF half (which the `asf` target already fuzzes), so most executions
//! would never reach the AMC reader. A fixed skeleton spends every execution on the
//! AMC code. It is `skeletons/acclaim31.asf`, written by hand with the CMU / HDM05
//! bone names, dof lists and tree, so the real HDM05 clips that `run.sh` copies in
//! are seeds that parse all the way through.
#![no_main]

use libfuzzer_sys::fuzz_target;
use motion_formats::formats::amc;
use motion_formats::formats::asf::{self, Asf};
use motion_formats::kinematics;
use std::path::Path;
use std::sync::LazyLock;

static ASF: LazyLock<Asf> = LazyLock::new(|| {
    asf::parse_asf(
        include_bytes!("../skeletons/acclaim31.asf"),
        Path::new("acclaim31.asf"),
    )
    .expect("the fixed skeleton parses")
});

fuzz_target!(|data: &[u8]| {
    let asf = &*ASF;
    let Ok(motion) = amc::parse_amc(data, Path::new("fuzz.amc"), asf, 120.0) else {
        return;
    };
    assert_eq!(motion.joints, asf.bones.len());
    assert_eq!(motion.rotations.len(), motion.translations.len());
    let world = kinematics::forward(&asf.skeleton(), &motion);
    assert_eq!(world.len(), motion.frames() * asf.bones.len());
});
