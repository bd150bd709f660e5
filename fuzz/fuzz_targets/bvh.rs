//! The BVH reader on arbitrary bytes: it must return `Ok` or a `ParseError`, never
//! panic, hang or allocate more than the input can hold. What it accepts must also
//! go through forward kinematics and, for small skeletons, write out and read back
//! with the same joints and frames.
#![no_main]

use libfuzzer_sys::fuzz_target;
use motion_formats::formats::bvh::{self, BvhUnits};
use motion_formats::kinematics;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Ok(parsed) = bvh::parse(data, Path::new("fuzz.bvh"), BvhUnits::Auto) else {
        return;
    };
    assert_eq!(parsed.motion.joints, parsed.skeleton.len());
    assert_eq!(parsed.channels.len(), parsed.skeleton.len());
    let world = kinematics::forward(&parsed.skeleton, &parsed.motion);
    assert_eq!(world.len(), parsed.motion.frames() * parsed.skeleton.len());

    // The writer walks the tree recursively and indents by depth: keep it to
    // skeletons a real file has, so a 5,000-deep chain does not test the stack.
    if parsed.skeleton.len() > 64 {
        return;
    }
    // Layouts the writer does not support (two rotation axes, say) are its errors.
    let Ok(text) = bvh::write(&parsed.skeleton, &parsed.channels, &parsed.motion) else {
        return;
    };
    // The writer writes centimetres.
    let back = match bvh::parse(
        text.as_bytes(),
        Path::new("rewritten.bvh"),
        BvhUnits::Scale(0.01),
    ) {
        Ok(back) => back,
        Err(e) => panic!("the writer's output does not read back: {e}\n{text}"),
    };
    assert_eq!(back.skeleton.names(), parsed.skeleton.names());
    assert_eq!(back.motion.frames(), parsed.motion.frames());
    assert_eq!(back.channels, parsed.channels);
});
