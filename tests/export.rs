//! Export: BVH fitted to positions, NPY, CSV, GIF and PNG, on real clips.

mod common;

use glam::Vec3;
use motion_studio::clip::Clip;
use motion_studio::dataset::{DataConfig, Dataset, Split};
use motion_studio::export::{self, ExportOptions, bvh_fit};
use motion_studio::formats::{self, bvh};
use motion_studio::kinematics;
use motion_studio::rotation::{Axis, compose};

fn hdm05() -> Dataset {
    let cache = std::env::temp_dir().join("motion-studio-export-test");
    Dataset::load_with_cache(&common::hdm05(), &DataConfig::default(), Some(&cache)).unwrap()
}

/// Real clips as the model will produce them: the 17 learning joints, 30 fps.
fn learning_clips(ds: &Dataset) -> Vec<Clip> {
    ds.split(Split::Test)
        .map(|s| Clip {
            fps: ds.config.fps,
            joints: ds.joints.clone(),
            parents: ds.parents.clone(),
            positions: ds.decode(&s.features),
            extra: Default::default(),
        })
        .collect()
}

#[test]
fn fitted_bvh_reproduces_real_positions() {
    let ds = hdm05();
    let clips = learning_clips(&ds);
    assert_eq!(clips.len(), 99);
    let (mut sum, mut count, mut worst) = (0.0f64, 0usize, 0.0f32);
    let mut per_joint = vec![0.0f64; clips[0].joints.len()];
    for clip in &clips {
        let text = export::clip_to_bvh(clip, None).unwrap();
        let back = bvh::parse(
            text.as_bytes(),
            std::path::Path::new("fit.bvh"),
            bvh::BvhUnits::Auto,
        )
        .unwrap();
        // Same hierarchy, channel layout and frame count as written.
        assert_eq!(back.skeleton.names(), clip.joints);
        assert_eq!(back.skeleton.parent_indices(), clip.parents);
        assert_eq!(back.channels, bvh::standard_channels(&back.skeleton));
        assert_eq!(back.motion.frames(), clip.frames());
        assert_eq!(back.motion.fps, 30.0);
        let world = kinematics::forward(&back.skeleton, &back.motion);
        let (mean, max) = bvh_fit::position_error(&clip.positions, &world);
        for (i, (a, b)) in clip.positions.iter().zip(&world).enumerate() {
            per_joint[i % clip.joints.len()] += a.distance(*b) as f64 / clip.frames() as f64;
        }
        sum += mean as f64 * world.len() as f64;
        count += world.len();
        worst = worst.max(max);
        assert_continuous(&text);
    }
    let mean_cm = sum / count as f64 * 100.0;
    eprintln!(
        "BVH fit on 99 real HDM05 test clips: mean {mean_cm:.3} cm, max {:.3} cm",
        worst * 100.0
    );
    let joints: Vec<String> = clips[0]
        .joints
        .iter()
        .zip(&per_joint)
        .map(|(j, e)| format!("{j} {:.2}", e / clips.len() as f64 * 100.0))
        .collect();
    eprintln!("mean error per joint, cm: {}", joints.join(", "));
    // Rigid bones cannot follow children of one joint that move against each other
    // (spine against hips, shoulders on moving clavicles): centimetres, not metres.
    assert!(mean_cm < 1.5, "mean error {mean_cm} cm");
    assert!(worst < 0.15, "max error {worst} m");
}

/// Angles never wrap (no channel moves by 180 degrees or more between frames), and
/// away from gimbal lock (middle angle within 60 degrees of level) none moves by
/// more than 90 degrees, or twice the joint's real turn when it turns fast.
fn assert_continuous(bvh_text: &str) {
    let motion = &bvh_text[bvh_text.find("Frame Time:").unwrap()..];
    let rows: Vec<Vec<f64>> = motion
        .lines()
        .skip(1)
        .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
        .collect();
    for pair in rows.windows(2) {
        // Channels 0..3 are root positions (centimetres); then a Z Y X triple per joint.
        for (a, b) in pair[0][3..].chunks(3).zip(pair[1][3..].chunks(3)) {
            let near_lock = a[1].abs() > 60.0 || b[1].abs() > 60.0;
            // How far the joint really turned: a large jump in the angles must come
            // from a large rotation (a fast limb; generated clips at 15 fps have some),
            // never from a switch to another Euler triple of the same rotation.
            let zyx = [Axis::Z, Axis::Y, Axis::X];
            let (qa, qb) = (compose(&zyx, a), compose(&zyx, b));
            let turned = 2.0 * qa.dot(qb).abs().min(1.0).acos().to_degrees();
            for k in 0..3 {
                let jump = (a[k] - b[k]).abs();
                assert!(jump < 180.0, "angle wraps from {a:?} to {b:?}");
                assert!(
                    near_lock || jump < 90.0 || jump < 2.0 * turned,
                    "angle jumps from {a:?} to {b:?} for a turn of {turned:.1} degrees"
                );
            }
        }
    }
}

#[test]
fn fit_uses_given_rest_offsets_with_their_bone_lengths() {
    let ds = hdm05();
    let clip = &learning_clips(&ds)[3];
    // A rest pose from another clip: the bone lengths of the BVH are those.
    let other = &learning_clips(&ds)[40];
    let rest = motion_studio::kinematics::offsets_from_positions(&other.parents, other.frame(0));
    let text = export::clip_to_bvh(clip, Some(&rest)).unwrap();
    let back = bvh::parse(
        text.as_bytes(),
        std::path::Path::new("fit.bvh"),
        bvh::BvhUnits::Auto,
    )
    .unwrap();
    for (j, joint) in back.skeleton.joints.iter().enumerate() {
        assert!((joint.offset - rest[j]).length() < 1e-5, "{}", joint.name);
    }
    let wrong = vec![Vec3::ZERO; 3];
    assert!(export::clip_to_bvh(clip, Some(&wrong)).is_err());
}

#[test]
fn npy_and_csv_hold_the_positions() {
    let path = common::bandai2().join("dataset-2_run_normal_002.bvh");
    let m = formats::load_motion(&path, None).unwrap();
    let clip = Clip::new(
        m.motion.fps,
        &m.skeleton,
        kinematics::forward(&m.skeleton, &m.motion),
    );
    let dir = tempfile::tempdir().unwrap();

    let npy = dir.path().join("c.npy");
    export::write_clip(&npy, &clip, &ExportOptions::default()).unwrap();
    let bytes = std::fs::read(&npy).unwrap();
    assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00");
    let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    assert_eq!((10 + header_len) % 64, 0, "data is 64-byte aligned");
    let header = std::str::from_utf8(&bytes[10..10 + header_len]).unwrap();
    assert!(
        header.contains(&format!("'shape': ({}, 22, 3)", clip.frames())),
        "{header}"
    );
    assert!(header.contains("'descr': '<f4'"));
    let data = &bytes[10 + header_len..];
    assert_eq!(data.len(), clip.positions.len() * 12);
    let value = |i: usize| f32::from_le_bytes(data[4 * i..4 * i + 4].try_into().unwrap());
    let k = 5 * 22 + 3; // frame 5, joint 3
    assert_eq!(
        [value(3 * k), value(3 * k + 1), value(3 * k + 2)],
        clip.positions[k].to_array()
    );

    let csv = dir.path().join("c.csv");
    export::write_clip(&csv, &clip, &ExportOptions::default()).unwrap();
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), clip.frames() + 1);
    assert!(lines[0].starts_with("frame,time_s,joint_Root_x,joint_Root_y,joint_Root_z,Hips_x"));
    let row: Vec<f32> = lines[6].split(',').map(|v| v.parse().unwrap()).collect();
    assert_eq!(row.len(), 2 + 22 * 3);
    assert_eq!(row[0], 5.0);
    assert!((row[2 + 3 * 3 + 1] - clip.positions[k].y).abs() < 1e-5);
}

fn non_background(rgba: &[u8]) -> usize {
    rgba.chunks(4)
        .filter(|p| p[0] < 200 || p[1] < 200 || p[2] < 200)
        .count()
}

#[test]
fn gif_and_contact_sheet_decode_with_the_documented_sizes() {
    let ds = hdm05();
    let clip = &learning_clips(&ds)[10];
    let dir = tempfile::tempdir().unwrap();

    let gif_path = dir.path().join("c.gif");
    export::write_clip(&gif_path, clip, &ExportOptions::default()).unwrap();
    let file = std::fs::File::open(&gif_path).unwrap();
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options.read_info(std::io::BufReader::new(file)).unwrap();
    assert_eq!((decoder.width(), decoder.height()), (640, 480));
    let mut frames = 0;
    let mut inked = Vec::new();
    while let Some(frame) = decoder.read_next_frame().unwrap() {
        assert_eq!(frame.delay, 3, "30 fps is 3/100 s a frame");
        inked.push(non_background(&frame.buffer));
        frames += 1;
    }
    assert_eq!(frames, clip.frames());
    assert!(
        inked.iter().all(|&n| n > 2_000),
        "every frame shows the figure: {inked:?}"
    );

    let png_path = dir.path().join("c.png");
    export::write_clip(
        &png_path,
        clip,
        &ExportOptions {
            sheet_every: Some(5),
            ..Default::default()
        },
    )
    .unwrap();
    let img = image::open(&png_path).unwrap().to_rgba8();
    let cells = clip.frames().div_ceil(5) as u32;
    assert_eq!(img.width(), 640);
    assert_eq!(img.height(), 240 * cells.div_ceil(4));
    // Every cell has a figure in it.
    for k in 0..cells {
        let (x0, y0) = ((k % 4) * 160, (k / 4) * 240);
        let cell = image::imageops::crop_imm(&img, x0, y0, 160, 240).to_image();
        assert!(non_background(cell.as_raw()) > 300, "cell {k} is blank");
    }
}

#[test]
fn failed_exports_leave_existing_files_alone() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("clip.bvh");
    std::fs::write(&out, "previous export").unwrap();
    let mut clip = Clip {
        fps: 30.0,
        joints: vec!["root".into(), "head".into()],
        parents: vec![-1, 0],
        positions: vec![Vec3::new(0.0, 1.0, 0.0), Vec3::new(0.0, f32::NAN, 0.0)],
        extra: Default::default(),
    };
    let e = export::write_clip(&out, &clip, &ExportOptions::default()).unwrap_err();
    assert!(e.to_string().contains("not finite"), "{e}");
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "previous export");
    clip.positions[1].y = 1.7;
    let e = export::write_clip(
        &dir.path().join("clip.mp4"),
        &clip,
        &ExportOptions::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("unknown output format"), "{e}");
    let e = export::write_clip(
        std::path::Path::new("/proc/no/clip.json"),
        &clip,
        &ExportOptions::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("/proc/no/clip.json"), "{e}");
    export::write_clip(&out, &clip, &ExportOptions::default()).unwrap();
    assert!(
        std::fs::read_to_string(&out)
            .unwrap()
            .starts_with("HIERARCHY")
    );
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        1,
        "no temporary files left"
    );
}

#[test]
fn generated_clips_round_trip_through_bvh() {
    // The position decoder (the paper's, the model the shipped one replaced): its
    // bones stretch a little from frame to frame (2 cm on average), which BVH's fixed
    // offsets cannot follow; the fit absorbs the rest. (A rotation model's clips need
    // no fit: tests/rotation_model.rs.)
    let ckpt = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/baselines/hdm05-positions.ckpt");
    let sampler = motion_studio::sample::Sampler::from_checkpoint(&ckpt).unwrap();
    let rest = sampler
        .rest_offsets()
        .expect("checkpoints carry the rest pose");
    let classes = sampler.classes().len();
    let (mut sum, mut count, mut worst) = (0.0f64, 0usize, 0.0f32);
    for seed in 0..20u64 {
        let mut mix = vec![0.0; classes];
        mix[seed as usize % classes] = 0.7;
        mix[(seed as usize + 3) % classes] = 0.3;
        let out = sampler.sample(&mix, 48, seed).unwrap();
        let clip = sampler.to_clip(&out);
        let text = export::clip_to_bvh(&clip, Some(&rest)).unwrap();
        let back = bvh::parse(
            text.as_bytes(),
            std::path::Path::new("gen.bvh"),
            bvh::BvhUnits::Auto,
        )
        .unwrap();
        assert_eq!(back.motion.frames(), 48);
        assert_continuous(&text);
        let world = kinematics::forward(&back.skeleton, &back.motion);
        let (mean, max) = bvh_fit::position_error(&clip.positions, &world);
        sum += mean as f64;
        count += 1;
        worst = worst.max(max);
    }
    let mean_cm = sum / count as f64 * 100.0;
    eprintln!(
        "BVH fit on 20 generated clips (the position decoder): mean {mean_cm:.2} cm, max {:.2} cm",
        worst * 100.0
    );
    // Measured: mean 2.5 cm, max 30 cm over 22 clips of 48 frames.
    assert!(mean_cm < 4.0, "mean {mean_cm} cm");
    assert!(worst.is_finite() && worst < 0.45, "max {worst} m");
}

#[test]
fn a_generated_clip_exports_the_same_motion_to_glb_as_to_bvh() {
    // Positions only (the fit path): the position decoder's clip.
    let ckpt = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/baselines/hdm05-positions.ckpt");
    let sampler = motion_studio::sample::Sampler::from_checkpoint(&ckpt).unwrap();
    let rest = sampler.rest_offsets().unwrap();
    let squat = sampler.parse_mix("squat").unwrap();
    let clip = sampler.to_clip(&sampler.sample(&squat, 60, 3).unwrap());
    let dir = tempfile::tempdir().unwrap();
    let options = ExportOptions {
        rest: Some(rest),
        ..Default::default()
    };
    let (glb, bvh_path) = (dir.path().join("clip.glb"), dir.path().join("clip.bvh"));
    export::write_clip(&glb, &clip, &options).unwrap();
    export::write_clip(&bvh_path, &clip, &options).unwrap();
    let from_glb = common::replay_glb(&std::fs::read(&glb).unwrap());
    let back = bvh::read_file(&bvh_path, bvh::BvhUnits::Auto).unwrap();
    let from_bvh = kinematics::forward(&back.skeleton, &back.motion);
    assert_eq!(from_glb.len(), clip.positions.len());
    let (_, worst) = bvh_fit::position_error(&from_glb, &from_bvh);
    assert!(worst < 1e-3, "glTF and BVH differ by up to {worst} m");
    // Both are the fit: near the clip, as the BVH test above measures.
    let (mean, _) = bvh_fit::position_error(&from_glb, &clip.positions);
    assert!(mean < 0.05, "mean {mean} m from the clip");
}
