//! A model of the rotation representation, trained briefly on real Bandai data: its
//! long clips keep every bone's length, and its BVH and glTF exports, read back by
//! the BVH reader and by the `gltf` crate, replay the clip's own positions.

mod common;

use glam::Vec3;
use motion_studio::export::{self, ExportOptions};
use motion_studio::formats::bvh::{self, BvhUnits};
use motion_studio::kinematics;
use motion_studio::sample::{Key, Sampler, Timeline};
use motion_studio::train::session::{self, Control, TrainRequest};
use std::path::Path;

/// Trains the tiny rotation model into `out`, returning its checkpoint.
fn train(out: &Path) -> std::path::PathBuf {
    let request = TrainRequest {
        data: common::bandai2(),
        out: out.to_path_buf(),
        config: Some(common::fixture("tiny_rotation.toml")),
        steps: None,
        seed: Some(5),
        resume: false,
        device: None,
    };
    session::run(&request, &Control::default(), &mut |_| {}).unwrap()
}

/// The largest distance between two `frames * joints` position tracks, metres.
fn max_distance(a: &[Vec3], b: &[Vec3]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(p, q)| p.distance(*q))
        .fold(0.0, f32::max)
}

/// The rows of the named joints out of `frames * names.len()` positions.
fn pick(positions: &[Vec3], names: &[String], wanted: &[String]) -> Vec<Vec3> {
    let index: Vec<usize> = wanted
        .iter()
        .map(|w| {
            names
                .iter()
                .position(|n| n == w)
                .unwrap_or_else(|| panic!("no {w}"))
        })
        .collect();
    positions
        .chunks(names.len())
        .flat_map(|frame| index.iter().map(move |&i| frame[i]))
        .collect()
}

#[test]
fn a_rotation_models_long_clips_stay_rigid_and_export_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let sampler = Sampler::from_checkpoint(&train(dir.path())).unwrap();
    assert!(sampler.model.rotations);
    let mix = sampler.parse_mix("walk=0.5,wave-right-hand=0.5").unwrap();
    // Ten seconds at 30 fps.
    let out = sampler.sample_at(&mix, 300, 30.0, 9).unwrap();
    let clip = sampler.to_clip(&out);
    let (skeleton, motion) = sampler.rig_motion(&out).expect("a rotation model's rig");
    assert_eq!(motion.frames(), 300);

    // Every bone of the rig keeps its length on every frame.
    let world = kinematics::forward(&skeleton, &motion);
    let n = skeleton.len();
    let mut worst = 0.0f32;
    for (j, joint) in skeleton.joints.iter().enumerate().skip(1) {
        let p = joint.parent.unwrap();
        for frame in world.chunks(n) {
            let stretch = (frame[j].distance(frame[p]) - joint.offset.length()).abs();
            worst = worst.max(stretch);
        }
    }
    assert!(worst <= 1e-5, "a bone's length moves by {worst} m");

    // The clip's positions are the rig's kinematics at the kept joints.
    let names: Vec<String> = skeleton.joints.iter().map(|j| j.name.clone()).collect();
    let rig_positions = pick(&world, &names, &clip.joints);
    let off = max_distance(&rig_positions, &clip.positions);
    assert!(off <= 1e-5, "the clip is {off} m off its rig");

    // BVH, read back by the reader: its kinematics give the clip's positions.
    let path = dir.path().join("clip.bvh");
    let options = ExportOptions {
        rest: sampler.rest_offsets(),
        rig: Some((skeleton.clone(), motion.clone())),
        ..Default::default()
    };
    export::write_clip(&path, &clip, &options).unwrap();
    let read = bvh::read_file(&path, BvhUnits::Auto).unwrap();
    let names_read = read.skeleton.names();
    assert_eq!(names_read, names, "the data's own joint names");
    let replayed = kinematics::forward(&read.skeleton, &read.motion);
    let off = max_distance(&pick(&replayed, &names_read, &clip.joints), &clip.positions);
    assert!(off <= 1e-3, "the BVH is {off} m off the clip");
    eprintln!("the BVH is off the clip by {off:e} m");

    // glTF, read back with the gltf crate.
    let path = dir.path().join("clip.glb");
    export::write_clip(&path, &clip, &options).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let (node_names, replayed) = (common::glb_node_names(&bytes), common::replay_glb(&bytes));
    let off = max_distance(&pick(&replayed, &node_names, &clip.joints), &clip.positions);
    assert!(off <= 1e-3, "the glTF is {off} m off the clip");
    eprintln!("bones stretch by at most {worst:e} m; the glTF is off by {off:e} m");
}

#[test]
fn body_parts_take_their_rotations_from_their_own_mixture() {
    use motion_studio::dataset::parts::BodyPart;
    use motion_studio::dataset::rig::ROOT_VALUES;
    let dir = tempfile::tempdir().unwrap();
    let sampler = Sampler::from_checkpoint(&train(dir.path())).unwrap();
    let walk = sampler.parse_mix("walk").unwrap();
    let wave = sampler.parse_mix("wave-right-hand").unwrap();
    let parts = [(BodyPart::RightArm, wave.clone())];
    let mixed = sampler
        .sample_parts(&Timeline::constant(walk.clone()), &parts, 90, 30.0, 4)
        .unwrap();
    let walking = sampler.sample_at(&walk, 90, 30.0, 4).unwrap();
    let waving = sampler.sample_at(&wave, 90, 30.0, 4).unwrap();
    let rig = &sampler.data.rotations.as_ref().unwrap().rig;
    let of_joint = BodyPart::of_joints(&rig.names, &rig.parents);
    let dim = rig.dim();
    let rotations = |o: &motion_studio::sample::SampleOutput| o.rotations.clone().unwrap();
    let (m, w, v) = (rotations(&mixed), rotations(&walking), rotations(&waving));
    let arm = |j: usize| of_joint[j] == BodyPart::RightArm;
    // The arm hangs from a girdle (Bandai's `Shoulder_R`) on the walking chest, and
    // turns to the body's heading at the shoulder below it, the upper arm.
    let girdle = (0..rig.len()).find(|&j| arm(j)).expect("a right arm");
    assert!(!arm(rig.parents[girdle] as usize) && of_joint.contains(&BodyPart::Legs));
    let shoulder = (0..rig.len())
        .find(|&j| rig.parents[j] == girdle as i32)
        .expect("an upper arm");
    assert_eq!(
        (rig.names[girdle].as_str(), rig.names[shoulder].as_str()),
        ("Shoulder_R", "UpperArm_R")
    );
    let n = rig.len();
    let (mut rot, mut pos) = (vec![glam::Mat3::IDENTITY; n], vec![glam::Vec3::ZERO; n]);
    let mut arm_of = |frame: &[f32]| {
        rig.pose(frame, &mut rot, &mut pos);
        (0..n)
            .filter(|&j| arm(j) && j != girdle)
            .map(|j| pos[j] - pos[shoulder])
            .collect::<Vec<_>>()
    };
    for f in 0..90 {
        let frame = |r: &[f32]| r[f * dim..(f + 1) * dim].to_vec();
        let (m, w, v) = (frame(&m), frame(&w), frame(&v));
        assert_eq!(m[..ROOT_VALUES], w[..ROOT_VALUES], "the root walks");
        for (j, part) in of_joint.iter().enumerate() {
            let block = ROOT_VALUES + 6 * j..ROOT_VALUES + 6 * j + 6;
            let source = if *part == BodyPart::RightArm { &v } else { &w };
            if j != shoulder {
                assert_eq!(
                    m[block.clone()],
                    source[block],
                    "{} follows {part}'s clip",
                    rig.names[j]
                );
            }
        }
        // Below the shoulder, the arm moves as in the waving clip, relative to the way
        // the body faces: the same heights above the shoulder, the same reach over the
        // ground.
        for (mixed, waving) in arm_of(&m).into_iter().zip(arm_of(&v)) {
            let ground = |v: glam::Vec3| v.x.hypot(v.z);
            assert!(
                (mixed.y - waving.y).abs() < 1e-4,
                "frame {f}: {mixed} vs {waving}"
            );
            assert!((ground(mixed) - ground(waving)).abs() < 1e-4, "frame {f}");
        }
    }
    // Put together by forward kinematics: the positions are the rig's.
    assert_eq!(mixed.features, rig.position_features(&m));
    // A part's clip is decoded at the joints the mix reads alone: a short clip's
    // products, narrow and of few frames, sum as the whole clip's do.
    let short = |mix: &[f32]| sampler.sample_at(mix, 40, 30.0, 4).unwrap();
    let (w, v) = (rotations(&short(&walk)), rotations(&short(&wave)));
    let m = rotations(
        &(sampler.sample_parts(&Timeline::constant(walk.clone()), &parts, 40, 30.0, 4)).unwrap(),
    );
    for f in 0..40 {
        for (j, part) in of_joint.iter().enumerate().filter(|&(j, _)| j != shoulder) {
            let block = f * dim + ROOT_VALUES + 6 * j..f * dim + ROOT_VALUES + 6 * j + 6;
            let source = if *part == BodyPart::RightArm { &v } else { &w };
            assert_eq!(
                m[block.clone()],
                source[block],
                "40 frames: frame {f}, joint {j}"
            );
        }
    }
    // The clip JSON says which part did what.
    let clip = sampler.to_clip(&mixed);
    assert_eq!(clip.extra["parts"]["right_arm"]["wave-right-hand"], 1.0);
    assert_eq!(clip.extra["mix"]["walk"], 1.0);

    // A part named twice is an error.
    let twice = [
        (BodyPart::Head, walk.clone()),
        (BodyPart::Head, wave.clone()),
    ];
    let e = sampler
        .sample_parts(&Timeline::constant(walk.clone()), &twice, 90, 30.0, 4)
        .unwrap_err();
    assert!(e.to_string().contains("`head` is given twice"), "{e}");
}

#[test]
fn a_part_mix_made_again_from_the_cache_is_the_clip_made_afresh() {
    use motion_studio::dataset::parts::BodyPart;
    use motion_studio::sample::ClipCache;
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hdm05.ckpt");
    let sampler = Sampler::from_checkpoint(&path).unwrap();
    let mix = |name: &str| sampler.parse_mix(name).unwrap();
    let sneak_then_squat = Timeline {
        keys: vec![
            Key {
                seconds: 0.0,
                mix: mix("sneak"),
            },
            Key {
                seconds: 1.0,
                mix: mix("squat"),
            },
        ],
        transition: 0.5,
    };
    let mut cache = ClipCache::default();
    // A session of edits: each changes one thing the clips depend on, or nothing.
    let arm = |m: &str| vec![(BodyPart::RightArm, mix(m))];
    let legs_and_arm =
        |a: &str, l: &str| vec![(BodyPart::RightArm, mix(a)), (BodyPart::Legs, mix(l))];
    let sneak = Timeline::constant(mix("sneak"));
    type Parts = Vec<(BodyPart, Vec<f32>)>;
    let edits: Vec<(&Timeline, Parts, usize, f32, u64)> = vec![
        (&sneak, arm("throwBasketball"), 60, 30.0, 1),
        (&sneak, arm("throwBasketball"), 60, 30.0, 1),
        (&sneak, arm("rotateArmsBackward"), 60, 30.0, 1),
        (
            &sneak,
            legs_and_arm("rotateArmsBackward", "jogLeftCircle"),
            60,
            30.0,
            1,
        ),
        (
            &sneak,
            legs_and_arm("throwBasketball", "jogLeftCircle"),
            60,
            30.0,
            1,
        ),
        (
            &sneak_then_squat,
            legs_and_arm("throwBasketball", "jogLeftCircle"),
            60,
            30.0,
            1,
        ),
        (
            &sneak_then_squat,
            legs_and_arm("throwBasketball", "jogLeftCircle"),
            60,
            30.0,
            2,
        ),
        (
            &sneak_then_squat,
            legs_and_arm("throwBasketball", "jogLeftCircle"),
            75,
            30.0,
            2,
        ),
        (
            &sneak_then_squat,
            legs_and_arm("throwBasketball", "jogLeftCircle"),
            75,
            24.0,
            2,
        ),
    ];
    let mut previous = None;
    for (k, (body, parts, frames, fps, seed)) in edits.into_iter().enumerate() {
        let cached = sampler
            .sample_parts_cached(body, &parts, frames, fps, seed, &mut cache)
            .unwrap();
        let fresh = sampler
            .sample_parts(body, &parts, frames, fps, seed)
            .unwrap();
        assert_eq!(cached, fresh, "edit {k}");
        if k > 0 {
            assert_eq!(
                previous.as_ref() == Some(&fresh),
                k == 1,
                "edit {k} changes the clip"
            );
        }
        previous = Some(fresh);
    }
}

#[test]
fn a_position_model_cannot_mix_by_part() {
    use motion_studio::dataset::parts::BodyPart;
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/baselines/hdm05-positions.ckpt");
    let sampler = Sampler::from_checkpoint(&path).unwrap();
    let squat = sampler.parse_mix("squat").unwrap();
    let e = sampler
        .sample_parts(
            &Timeline::constant(squat.clone()),
            &[(BodyPart::LeftArm, squat.clone())],
            30,
            30.0,
            1,
        )
        .unwrap_err();
    assert!(
        e.to_string()
            .contains("needs a model that decodes joint rotations"),
        "{e}"
    );
}

#[test]
fn a_timeline_runs_on_from_one_key_to_the_next_without_a_cut() {
    let dir = tempfile::tempdir().unwrap();
    let trained = train(dir.path());
    let sampler = Sampler::from_checkpoint(&trained).unwrap();
    let walk = sampler.parse_mix("walk").unwrap();
    let wave = sampler.parse_mix("wave-right-hand").unwrap();
    let key = |seconds: f32, mix: &Vec<f32>| Key {
        seconds,
        mix: mix.clone(),
    };
    let timeline = Timeline {
        keys: vec![key(0.0, &walk), key(2.0, &wave), key(4.0, &walk)],
        transition: 0.5,
    };
    let out = sampler.sample_timeline(&timeline, 180, 30.0, 6).unwrap();
    assert_eq!((out.frames, out.fps), (180, 30.0));
    // Before the first switch the clip is walk's own, bit for bit: the same latent
    // path, as the generator is causal.
    let walking = sampler.sample_at(&walk, 180, 30.0, 6).unwrap();
    let (d, l) = (sampler.model.pose_dim, sampler.model.latent);
    assert_eq!(out.features[..60 * d], walking.features[..60 * d]);
    assert_eq!(out.latent[..60 * l], walking.latent[..60 * l]);
    assert_ne!(
        out.features[90 * d..],
        walking.features[90 * d..],
        "the keys change the clip"
    );
    // No cut: the latent moves at the switches as it does anywhere else.
    let steps: Vec<f32> = out
        .latent
        .chunks(l)
        .collect::<Vec<_>>()
        .windows(2)
        .map(|w| {
            w[0].iter()
                .zip(w[1])
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f32>()
                .sqrt()
        })
        .collect();
    let typical = steps.iter().sum::<f32>() / steps.len() as f32;
    for switch in [60, 120] {
        let around = steps[switch - 3..switch + 3]
            .iter()
            .fold(0.0f32, |m, v| m.max(*v));
        assert!(
            around <= 4.0 * typical.max(1e-6),
            "a jump at frame {switch}: {around} against {typical}"
        );
    }
    // Over a transition the decoder's poses under both keys are crossfaded: each
    // joint turns along the arc from walk's pose to wave's of the same latent frame
    // (the shortest, where the two stay under half a turn apart, as here), by the
    // eased weight; once it is over, the pose is wave's.
    let checkpoint = motion_studio::checkpoint::Checkpoint::read(&trained).unwrap();
    let generator = checkpoint
        .generator(&motion_studio::device::inference_device())
        .unwrap();
    let fast = motion_studio::model::InferenceGenerator::from_generator(&generator).unwrap();
    let rig = &sampler.data.rotations.as_ref().unwrap().rig;
    let rotations = out.rotations.as_ref().unwrap();
    let dim = rig.dim();
    let quat =
        |s: &[f32]| glam::Quat::from_mat3(&motion_studio::rotation::from_6d(s.try_into().unwrap()));
    for (frame, w) in [(64, 4.0 / 15.0), (70, 10.0 / 15.0), (80, 1.0)] {
        let latent = &out.latent[frame * l..(frame + 1) * l];
        let (_, from) = fast.decode_frames(&walk, latent);
        let (_, to) = fast.decode_frames(&wave, latent);
        let (from, to) = (from.unwrap(), to.unwrap());
        let eased = w * w * (3.0 - 2.0 * w);
        for j in 0..rig.len() {
            let block = |r: &[f32]| {
                let start = motion_studio::dataset::rig::ROOT_VALUES + 6 * j;
                r[start..start + 6].to_vec()
            };
            let expected = quat(&block(&from)).slerp(quat(&block(&to)), eased);
            let got = quat(&block(&rotations[frame * dim..(frame + 1) * dim]));
            // (q and -q are one rotation; `angle_between` is acos near 1, too coarse.)
            let off = (got - expected).length().min((got + expected).length());
            assert!(
                off < 1e-4,
                "frame {frame}, {}: {got:?} against {expected:?}",
                rig.names[j]
            );
        }
    }
    // The clip JSON records the keys.
    let clip = sampler.to_clip(&out);
    assert_eq!(clip.extra["keys"][1]["at"], 2.0);
    assert_eq!(clip.extra["keys"][1]["mix"]["wave-right-hand"], 1.0);
    assert_eq!(clip.extra["transition"], 0.5);

    // Keys that do not make a timeline say what would.
    let bad = |keys: Vec<Key>, transition: f32| {
        let t = Timeline { keys, transition };
        sampler
            .sample_timeline(&t, 180, 30.0, 6)
            .unwrap_err()
            .to_string()
    };
    let e = bad(vec![key(0.0, &walk), key(7.0, &wave)], 0.5);
    assert!(e.contains("past the clip's end (6 s)"), "{e}");
    let e = bad(vec![key(0.0, &walk), key(3.0, &wave), key(2.0, &walk)], 0.5);
    assert!(e.contains("in time order"), "{e}");
    let e = bad(vec![key(0.0, &walk), key(0.0, &wave)], 0.5);
    assert!(e.contains("two keys at 0 s"), "{e}");
    let e = bad(vec![key(0.0, &walk), key(1.0, &wave), key(1.2, &walk)], 0.5);
    assert!(e.contains("at least the transition apart"), "{e}");
    let e = bad(vec![key(1.0, &walk)], 0.5);
    assert!(e.contains("starts at 0"), "{e}");
}

#[test]
fn the_shipped_models_forearms_shins_and_neck_do_not_spin_about_their_bones() {
    // An end joint (only a leaf below it) turns its bone and nothing else: what it
    // turns beyond the bone's swing is twist about the bone, which moves no joint the
    // player shows and spins a skinned mesh in the exported file. Ten-second clips of
    // every class at 30 fps, on the shipped HDM05 model, whose forearms spun half a
    // turn between two frames.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hdm05.ckpt");
    let sampler = Sampler::from_checkpoint(&path).unwrap();
    let rig = &sampler.data.rotations.as_ref().unwrap().rig;
    let ends = ["lradius", "rradius", "ltibia", "rtibia", "upperneck"];
    let rotation = |r: &[f32], f: usize, j: usize| {
        let s = &r[f * rig.dim() + 3 + 6 * j..][..6];
        glam::Quat::from_mat3(&motion_studio::rotation::from_6d(s.try_into().unwrap()))
    };
    let mut worst = (0.0f32, String::new());
    for class in 0..sampler.model.classes {
        let mut mix = vec![0.0; sampler.model.classes];
        mix[class] = 1.0;
        for seed in 1..=2 {
            let out = sampler.sample_at(&mix, 300, 30.0, seed).unwrap();
            let r = out.rotations.as_ref().unwrap();
            for name in ends {
                let j = rig.names.iter().position(|n| n == name).unwrap();
                let child = (0..rig.len())
                    .find(|&c| rig.parents[c] == j as i32)
                    .unwrap();
                let bone = Vec3::from(rig.offsets[child]).normalize();
                for f in 0..out.frames - 1 {
                    let (a, b) = (rotation(r, f, j), rotation(r, f + 1, j));
                    let turn = a.angle_between(b).to_degrees();
                    let swing = (a * bone).angle_between(b * bone).to_degrees();
                    if turn - swing > worst.0 {
                        worst = (
                            turn - swing,
                            format!("{name}, class {class}, seed {seed}, frame {f}"),
                        );
                    }
                }
            }
        }
    }
    eprintln!(
        "the most an end joint turns beyond its bone's swing in a frame: {:.2} degrees ({})",
        worst.0, worst.1
    );
    // The decoder's own twist spun a forearm 176 degrees in a frame; what is left is
    // the swing's own, a few degrees where the bone swings far.
    assert!(
        worst.0 < 10.0,
        "{} turns {:.1} degrees beyond its bone's swing",
        worst.1,
        worst.0
    );
}

#[test]
fn a_transition_between_far_apart_poses_never_swings_a_limb_across() {
    // Bandai's walk, wave-right-hand at 4 s, walk at 8 s: over the walk-to-wave
    // transition the crossfade of the two keys' poses took the shortest arc between
    // them at every frame, and where a walking arm and one raised above the head
    // pass 180 degrees apart that arc swaps sides: the right arm swung 173 degrees
    // between two frames (seed 1; a thigh 104 degrees in seed 2, 49 in seed 6), where
    // everything else in these transitions turns under 30 degrees a frame.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/bandai2.ckpt");
    let sampler = Sampler::from_checkpoint(&path).unwrap();
    let key = |seconds: f32, name: &str| Key {
        seconds,
        mix: sampler.parse_mix(name).unwrap(),
    };
    let timeline = Timeline {
        keys: vec![
            key(0.0, "walk"),
            key(4.0, "wave-right-hand"),
            key(8.0, "walk"),
        ],
        transition: 0.5,
    };
    for seed in [1, 2, 6] {
        let out = sampler.sample_timeline(&timeline, 360, 30.0, seed).unwrap();
        let clip = sampler.to_clip(&out);
        let (joints, parents) = (clip.joints.len(), &clip.parents);
        let frames: Vec<&[Vec3]> = clip.positions.chunks(joints).collect();
        let bone = |f: &[Vec3], j: usize| f[j] - f[parents[j] as usize];
        let mut worst = (0.0f32, 0, 0);
        // The two transitions and a frame either side.
        for t in (119..136).chain(239..256) {
            for j in (0..joints).filter(|&j| parents[j] >= 0) {
                let turn = bone(frames[t], j).angle_between(bone(frames[t + 1], j));
                if turn.to_degrees() > worst.0 {
                    worst = (turn.to_degrees(), t, j);
                }
            }
        }
        let (degrees, t, j) = worst;
        assert!(
            degrees < 45.0,
            "seed {seed}: {} turned {degrees:.0} degrees at frame {t}",
            clip.joints[j]
        );
    }
}
