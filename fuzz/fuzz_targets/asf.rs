//! The ASF reader on arbitrary bytes: `Ok` or a `ParseError`, never a panic or a
//! hang. An accepted skeleton must also build its joint tree.
#![no_main]

use libfuzzer_sys::fuzz_target;
use motion_formats::formats::asf;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Ok(asf) = asf::parse_asf(data, Path::new("fuzz.asf")) else {
        return;
    };
    assert_eq!(asf.parents.len(), asf.bones.len());
    let skeleton = asf.skeleton();
    assert_eq!(skeleton.len(), asf.bones.len());
    for (i, joint) in skeleton.joints.iter().enumerate() {
        // Parents come before their children: forward kinematics relies on it.
        assert!(
            joint.parent.is_none_or(|p| p < i),
            "joint {i} before its parent"
        );
    }
});
