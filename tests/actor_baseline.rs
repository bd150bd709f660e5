//! The ACTOR baseline, trained briefly on real HDM05 data through the product's
//! training run: it learns (held-out reconstruction falls), resumes exactly, and its
//! checkpoints sample like the paper model's (seeded, mixed, at 30 fps, on a rigid
//! skeleton), with a clear error for what it cannot do.

mod common;

use motion_studio::checkpoint::Checkpoint;
use motion_studio::device::inference_device;
use motion_studio::sample::{Key, Sampler, Timeline};
use motion_studio::train::session::{self, Control, TrainRequest};

fn request(out: &std::path::Path, steps: Option<usize>, resume: bool) -> TrainRequest {
    TrainRequest {
        data: common::hdm05(),
        out: out.to_path_buf(),
        config: Some(common::fixture("tiny_actor.toml")),
        steps,
        seed: Some(2),
        resume,
        device: None,
    }
}

/// The values of `key` in a run's log, in step order.
fn logged(out: &std::path::Path, key: &str) -> Vec<f64> {
    std::fs::read_to_string(out.join("log.jsonl"))
        .unwrap()
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()[key].as_f64())
        .collect()
}

#[test]
fn actor_learns_on_held_out_clips_and_resumes_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let whole = dir.path().join("whole");
    let ckpt = session::run(
        &request(&whole, None, false),
        &Control::default(),
        &mut |_| {},
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let held_out = logged(&whole, "val_reconstruction");
    assert_eq!(held_out.len(), 5, "steps 1, 3, 6, 9 and 12 are logged");
    assert!(
        held_out[4] < 0.9 * held_out[0],
        "the reconstruction of held-out clips fell too little: {held_out:?}"
    );
    let header = &Checkpoint::read(&ckpt).unwrap().header;
    assert!(header.model.actor && header.model.rotations);
    assert_eq!(header.step, 12);

    // Half the steps, then resumed to the end: the same weights, so the same clips.
    let halves = dir.path().join("halves");
    session::run(
        &request(&halves, Some(6), false),
        &Control::default(),
        &mut |_| {},
    )
    .unwrap();
    let resumed = session::run(
        &request(&halves, None, true),
        &Control::default(),
        &mut |_| {},
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let a = Sampler::from_checkpoint(&ckpt).unwrap();
    let b = Sampler::from_checkpoint(&resumed).unwrap();
    let squat = a.parse_mix("squat").unwrap();
    assert_eq!(
        a.sample(&squat, 16, 4).unwrap().features,
        b.sample(&squat, 16, 4).unwrap().features
    );
    assert_eq!(logged(&whole, "loss"), logged(&halves, "loss"));
}

#[test]
fn actor_checkpoints_sample_seeded_mixed_and_rigid_at_30_fps() {
    let dir = tempfile::tempdir().unwrap();
    let ckpt = session::run(
        &request(dir.path(), None, false),
        &Control::default(),
        &mut |_| {},
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let sampler = Sampler::from_checkpoint(&ckpt).unwrap();
    let squat = sampler.parse_mix("squat").unwrap();
    let mix = sampler.parse_mix("squat=0.5,sneak=0.5").unwrap();

    // A seed gives one clip; another seed another; a mix another again.
    let one = sampler.sample_at(&squat, 300, 30.0, 1).unwrap();
    assert_eq!(one, sampler.sample_at(&squat, 300, 30.0, 1).unwrap());
    assert_ne!(
        one.features,
        sampler.sample_at(&squat, 300, 30.0, 2).unwrap().features
    );
    let mixed = sampler.sample_at(&mix, 300, 30.0, 1).unwrap();
    assert_ne!(one.features, mixed.features);
    assert!(one.features.iter().all(|v| v.is_finite()));
    assert_eq!((one.frames, one.fps), (300, 30.0));

    // Ten seconds at 30 fps on the data's rigid skeleton: every bone keeps its length.
    let (skeleton, motion) = sampler.rig_motion(&one).expect("a rotation model's rig");
    let world = motion_studio::kinematics::forward(&skeleton, &motion);
    let n = skeleton.len();
    for (j, joint) in skeleton.joints.iter().enumerate().skip(1) {
        let p = joint.parent.unwrap();
        for frame in world.chunks(n) {
            let stretch = (frame[j].distance(frame[p]) - joint.offset.length()).abs();
            assert!(stretch <= 1e-5, "{} stretches by {stretch} m", joint.name);
        }
    }
    // At the model's own rate: every other frame of the 30 fps clip. ACTOR decodes
    // each frame at its own time; its decoder's self-attention reads the other frames'
    // queries too, so the two agree closely, not to the bit.
    let own = sampler.sample_at(&squat, 150, 15.0, 1).unwrap();
    let dim = sampler.model.pose_dim;
    let travel = motion_studio::dataset::features::TRAVEL;
    for f in [0, 10, 70] {
        let (a, b) = (
            &own.features[f * dim..][..dim],
            &one.features[2 * f * dim..][..dim],
        );
        // The root's travel per frame halves at twice the rate; the pose agrees.
        let worst = (0..dim)
            .filter(|k| !travel.contains(k))
            .map(|k| (a[k] - b[k]).abs())
            .fold(0.0f32, f32::max);
        assert!(worst < 0.01, "frame {f} is {worst} m off");
    }

    // What ACTOR cannot do is an error that says why.
    let key = |seconds: f32, mix: &Vec<f32>| Key {
        seconds,
        mix: mix.clone(),
    };
    let timeline = Timeline {
        keys: vec![key(0.0, &squat), key(2.0, &mix)],
        transition: 0.5,
    };
    let e = sampler
        .sample_timeline(&timeline, 150, 30.0, 1)
        .unwrap_err();
    assert!(e.to_string().contains("ACTOR"), "{e}");
    let e = Checkpoint::read(&ckpt)
        .unwrap()
        .generator(&inference_device())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("holds the ACTOR baseline") && e.contains("checkpoint.ckpt"),
        "{e}"
    );
}
