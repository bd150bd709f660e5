//! The rotation representation on the real files: every clip of both data sets, as
//! joint rotations on its own rig, gives back the reader's positions by forward
//! kinematics, the code the sampler and exports use.

mod common;

use motion_studio::dataset::rig::Rig;
use motion_studio::dataset::{DataConfig, Dataset};

fn assert_rotations_rebuild_positions(ds: &Dataset, rig_joints: &[&str]) {
    assert_eq!(ds.rig.names.len(), ds.joints.len() + rig_joints.len());
    for name in rig_joints {
        assert!(
            ds.rig.names.iter().any(|n| n == name),
            "{name} is in the rig"
        );
    }
    let mut worst = 0.0f32;
    for sample in &ds.samples {
        // The clip's own actor: its bone offsets on the data set's rig.
        let rig = Rig {
            offsets: sample.rig_offsets.clone(),
            ..ds.rig.clone()
        };
        assert_eq!(sample.rotations.len(), sample.frames * rig.dim());
        let rebuilt = rig.position_features(&sample.rotations);
        assert_eq!(
            rebuilt.len(),
            sample.features.len(),
            "{}",
            sample.source.display()
        );
        let err = (rebuilt.iter().zip(&sample.features))
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(err <= 1e-5, "{}: off by {err} m", sample.source.display());
        worst = worst.max(err);
    }
    eprintln!(
        "{}: worst joint coordinate off by {worst:e} m",
        ds.root.display()
    );
}

#[test]
fn hdm05_rotations_rebuild_every_clips_positions() {
    let ds = Dataset::load(&common::hdm05(), &DataConfig::default()).unwrap();
    // The clavicles, lower back and upper neck rotate between kept joints; the hip
    // joints do not and are folded into the femurs.
    assert_rotations_rebuild_positions(&ds, &["lowerback", "upperneck", "lclavicle", "rclavicle"]);
    assert!(!ds.rig.names.iter().any(|n| n == "lhipjoint"));
}

#[test]
fn bandai_rotations_rebuild_every_clips_positions() {
    let ds = Dataset::load(&common::bandai2(), &DataConfig::default()).unwrap();
    assert_rotations_rebuild_positions(&ds, &["Shoulder_L", "Shoulder_R"]);
}
