//! The command line as a user runs it.

mod common;

use std::path::Path;
use std::process::{Command, Output};

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_motion-studio"))
        .args(args)
        .env(
            "MOTION_STUDIO_CACHE",
            std::env::temp_dir().join("motion-studio-cli-test"),
        )
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `convert`s the clip JSON `json` to BVH and to glTF beside it, and checks that each
/// is byte for byte `direct(ext)`, the file written from the clip itself.
fn assert_converts_as_written(json: &Path, direct: impl Fn(&str) -> std::path::PathBuf) {
    for ext in ["bvh", "glb"] {
        let out = json.with_file_name(format!("from-json.{ext}"));
        let o = run(&["convert", json.to_str().unwrap(), out.to_str().unwrap()]);
        assert!(
            o.status.success() && !stderr(&o).contains("note:"),
            "{}",
            stderr(&o)
        );
        assert!(
            std::fs::read(&out).unwrap() == std::fs::read(direct(ext)).unwrap(),
            "{ext} through {} differs from the file written directly",
            json.display()
        );
    }
}

#[test]
fn inspect_counts_the_classes_of_both_data_sets() {
    let o = run(&[
        "data",
        "inspect",
        common::hdm05().to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let classes = v["classes"].as_array().unwrap();
    assert_eq!(classes.len(), 11);
    assert_eq!(v["clips"], 287);
    let squat = classes.iter().find(|c| c["name"] == "squat").unwrap();
    assert_eq!(
        (squat["train_clips"].as_u64(), squat["test_clips"].as_u64()),
        (Some(36), Some(16))
    );
    assert_eq!(v["fps"][0], 120.0);
    assert_eq!(v["joints"].as_array().unwrap().len(), 31);

    let o = run(&["data", "inspect", common::bandai2().to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("10 classes, 350 clips"), "{text}");
    assert!(text.contains("wave-right-hand"), "{text}");
}

#[test]
fn convert_amc_to_bvh_to_json() {
    let dir = tempfile::tempdir().unwrap();
    let amc = common::hdm05().join("test/kickLFront");
    let amc = std::fs::read_dir(amc)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let bvh = dir.path().join("kick.bvh");
    let json = dir.path().join("kick.json");
    let o = run(&["convert", amc.to_str().unwrap(), bvh.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(&["convert", bvh.to_str().unwrap(), json.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let clip = motion_studio::clip::Clip::read(&json).unwrap();
    assert_eq!(clip.joints.len(), 31);
    assert_eq!(clip.fps, 120.0);
    assert!(clip.frames() > 50);
    // Y up, metres: the head is above 1.2 m on the first frame.
    let head = clip.joints.iter().position(|j| j == "head").unwrap();
    assert!(clip.frame(0)[head].y > 1.2);

    // The same clip as glTF: the reader's rotations, written as they are.
    let glb = dir.path().join("kick.glb");
    let o = run(&["convert", amc.to_str().unwrap(), glb.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let gltf = gltf::Gltf::from_slice(&std::fs::read(&glb).unwrap()).unwrap();
    assert_eq!(gltf.nodes().count(), 31);
    let channels = gltf.animations().next().unwrap().channels().count();
    assert!(
        channels > 31,
        "a rotation channel per joint and the root's travel"
    );

    // Through clip JSON and back out: the JSON carries the reader's rotations, so the
    // BVH and glTF written from it are the ones written from the AMC file itself.
    let via_json = dir.path().join("kick-amc.json");
    let o = run(&["convert", amc.to_str().unwrap(), via_json.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_converts_as_written(&via_json, |ext| dir.path().join(format!("kick.{ext}")));
}

#[test]
fn convert_a_bandai_take_keeps_the_hips_travel_through_bvh_and_json() {
    // Bandai's BVH files move the hips over a placeholder root on the floor: the hips'
    // position channels carry the travel, and every file written keeps them.
    use motion_studio::formats::bvh;
    use motion_studio::kinematics;
    let dir = tempfile::tempdir().unwrap();
    let take = common::bandai2().join("dataset-2_walk_normal_001.bvh");
    let path = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let convert = |from: &str, to: &str| {
        let o = run(&["convert", from, to]);
        assert!(
            o.status.success() && !stderr(&o).contains("note:"),
            "{}",
            stderr(&o)
        );
    };
    convert(take.to_str().unwrap(), &path("walk.bvh"));
    let read = |p: &Path| bvh::read_file(p, bvh::BvhUnits::Auto).unwrap();
    let original = read(&take);
    let written = read(Path::new(&path("walk.bvh")));
    let (a, b) = (
        kinematics::forward(&original.skeleton, &original.motion),
        kinematics::forward(&written.skeleton, &written.motion),
    );
    let worst = (a.iter().zip(&b))
        .map(|(p, q)| p.distance(*q))
        .fold(0.0, f32::max);
    assert!(worst < 1e-4, "the written BVH is {worst} m from the take");
    // Joint 1, the hips, from the first frame to the last.
    let joints = original.skeleton.len();
    let travel = (a[a.len() - joints + 1] - a[1]).length();
    assert!(travel > 1.0, "the take walks ({travel} m)");
    // Through clip JSON: its rig records the hips' translation too.
    convert(take.to_str().unwrap(), &path("walk.json"));
    convert(take.to_str().unwrap(), &path("walk.glb"));
    assert_converts_as_written(Path::new(&path("walk.json")), |ext| {
        dir.path().join(format!("walk.{ext}"))
    });
}

#[test]
fn bad_input_exits_non_zero_with_one_line_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.bvh");
    let good = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/tiny.bvh"),
    )
    .unwrap();
    std::fs::write(&bad, good.replace("2.0 90.0", "2.0 oops")).unwrap();
    let out = dir.path().join("out.json");
    let o = run(&["convert", bad.to_str().unwrap(), out.to_str().unwrap()]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert_eq!(e.trim().lines().count(), 1, "{e}");
    assert!(e.contains("bad.bvh:30:") && e.contains("oops"), "{e}");
    assert!(!out.exists(), "nothing partial is written");

    // An existing output survives a failed conversion untouched.
    std::fs::write(&out, "keep me").unwrap();
    let o = run(&["convert", bad.to_str().unwrap(), out.to_str().unwrap()]);
    assert!(!o.status.success());
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "keep me");
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        2,
        "no temp files left"
    );

    // Every subcommand, given a missing file, a folder where a file goes (or a folder
    // with nothing in it), and bad values: exits non-zero with one line naming what
    // is wrong, never a panic (a backtrace would show: RUST_BACKTRACE is on), and
    // writes nothing.
    let inputs = tempfile::tempdir().unwrap();
    let folder = inputs.path().to_str().unwrap();
    let bad_toml = inputs.path().join("bad.toml");
    std::fs::write(&bad_toml, "[train]\nwindow = = 16\n").unwrap();
    // Well-formed, but a schedule that cannot run: refused before stage 1, not after.
    let one_frame = inputs.path().join("one-frame.toml");
    std::fs::write(&one_frame, "[train]\nwindow = 1\n").unwrap();
    let one_frame = one_frame.to_str().unwrap();
    let no_steps = inputs.path().join("no-steps.toml");
    std::fs::write(&no_steps, "[train]\nstage1_steps = 0\nstage2_steps = 0\n").unwrap();
    let no_steps = no_steps.to_str().unwrap();
    let empty = inputs.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let none_ckpt = inputs.path().join("none.ckpt");
    let none_dir = inputs.path().join("none");
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hdm05.ckpt");
    let (out_run, out_eval) = (dir.path().join("run"), dir.path().join("eval"));
    let shot = dir.path().join("shot.jpg");
    let glb_nowhere = dir.path().join("no-folder").join("clip.glb");
    let p = |p: &Path| p.to_str().unwrap().to_string();
    let glb_nowhere = p(&glb_nowhere);
    let under_a_file = format!("{}/clip.bvh", p(&out));
    let (hdm05, tiny) = (p(&common::hdm05()), p(&common::fixture("tiny.bvh")));
    let positions =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/baselines/hdm05-positions.ckpt");
    let (model, none_ckpt, none_dir) = (p(&model), p(&none_ckpt), p(&none_dir));
    let positions = p(&positions);
    let (out, out_run, out_eval) = (p(&out), p(&out_run), p(&out_eval));
    let (bad, bad_toml, empty, shot) = (p(&bad), p(&bad_toml), p(&empty), p(&shot));
    let owned = |parts: &[&[&str]]| -> Vec<String> {
        parts.concat().into_iter().map(String::from).collect()
    };
    let v = |parts: &[&str]| owned(&[parts]);
    let train = |extra: &[&str]| owned(&[&["train", "--data"], extra]);
    let sample = |m: &str, extra: &[&str]| {
        owned(&[
            &["sample", "--model", m, "--mix", "squat", "--out", &out],
            extra,
        ])
    };
    // A squat from the shipped model written to `target`.
    let sample_to = |target: &str| {
        v(&[
            "sample", "--model", &model, "--mix", "squat", "--out", target,
        ])
    };
    let eval = |m: &str, extra: &[&str]| {
        owned(&[
            &["eval", "--model", m, "--data", &hdm05, "--out", &out_eval],
            extra,
        ])
    };
    // (arguments, what the line must name)
    let cases: Vec<(Vec<String>, &str)> = vec![
        // studio: checked before any window opens.
        (v(&["studio", "--model", &none_ckpt]), "none.ckpt"),
        (v(&["studio", "--model", folder]), folder),
        (
            v(&["studio", "--model", &model, "--screenshot", &shot]),
            "shot.jpg",
        ),
        (v(&["studio", "--model"]), "--model"),
        // train
        (train(&[&none_dir, "--out", &out_run]), &none_dir),
        (
            train(&[&hdm05, "--out", &out_run, "--config", folder]),
            folder,
        ),
        (
            train(&[&hdm05, "--out", &out_run, "--config", &bad_toml]),
            "bad.toml:2:",
        ),
        (
            train(&[&hdm05, "--out", &out_run, "--config", one_frame]),
            "one-frame.toml: window must be 2 frames or more",
        ),
        (
            train(&[&hdm05, "--out", &out_run, "--steps", "many"]),
            "many",
        ),
        // Nothing to train: an untrained model is not written as if it were one.
        (
            train(&[&hdm05, "--out", &out_run, "--steps", "0"]),
            "0 training steps",
        ),
        (
            train(&[&hdm05, "--out", &out_run, "--config", no_steps]),
            "no-steps.toml: stage1_steps and stage2_steps are both 0",
        ),
        // An unavailable device: nothing starts, and the line lists what there is.
        (
            train(&[&hdm05, "--out", &out_run, "--device", "wgpu:9"]),
            "available here: cpu",
        ),
        (
            train(&[&hdm05, "--out", &out_run, "--device", "cuda:1"]),
            "cuda:1",
        ),
        (
            train(&[&hdm05, "--out", &out_run, "--device", "tpu"]),
            "unknown device `tpu`",
        ),
        // Three devices cannot share the default batch of 32: no run folder is made.
        (
            train(&[&hdm05, "--out", &out_run, "--device", "cpu,cpu,cpu"]),
            "does not split evenly between 3 devices",
        ),
        // sample
        (sample(&none_ckpt, &[]), "none.ckpt"),
        (sample(folder, &[]), folder),
        (
            sample(&model, &["--frames", "5"]),
            "frames must be in 8..=600",
        ),
        // No frames at all: the frame count is wrong, not the keys.
        (
            sample(&model, &["--frames", "0"]),
            "frames must be in 8..=600, got 0",
        ),
        (sample(&model, &["--frames", "lots"]), "lots"),
        // A negative number reaches the range check rather than clap's "unexpected
        // argument".
        (
            sample(&model, &["--transition", "-1"]),
            "the transition must be 0 s or more, got -1",
        ),
        (
            sample(&model, &["--fps", "1000"]),
            "the frame rate must be in 1..=120 fps, got 1000",
        ),
        (
            v(&[
                "sample",
                "--model",
                &model,
                "--mix",
                "squat=-1,sneak=2",
                "--out",
                &out,
            ]),
            "got squat=-1",
        ),
        (
            sample(&model, &["--part", "tail:squat"]),
            "unknown body part `tail`",
        ),
        (sample(&model, &["--part", "legs"]), "PART:MIX"),
        (
            sample(&model, &["--at", "0:kickLFront"]),
            "--mix is already the clip's key at 0 s",
        ),
        (
            sample(&model, &["--part", "legs:hop"]),
            "unknown class `hop`",
        ),
        (
            sample_to(&glb_nowhere),
            "no-folder does not exist; nothing written",
        ),
        (sample_to(&under_a_file), "is not a folder; nothing written"),
        (
            v(&[
                "sample",
                "--model",
                &model,
                "--mix",
                "squat=lots",
                "--out",
                &out,
            ]),
            "squat=lots",
        ),
        // eval
        (eval(&none_ckpt, &[]), "none.ckpt"),
        (eval(folder, &[]), folder),
        (eval(&model, &["--samples", "1"]), "at least 2"),
        (eval(&model, &["--repeats", "-3"]), "-3"),
        // data inspect
        (v(&["data", "inspect", &none_dir]), &none_dir),
        (v(&["data", "inspect", &empty]), "no .bvh or .amc clips"),
        (v(&["data", "inspect", &bad]), "bad.bvh:30:"),
        (v(&["data", "inspect", &tiny, "--json=yes"]), "--json"),
        // convert
        (v(&["convert", "/no/such.bvh", &out]), "/no/such.bvh"),
        (v(&["convert", folder, &out]), folder),
        (v(&["convert", &tiny, "x.txt"]), "x.txt"),
        (v(&["convert", &tiny, &out, "--every", "often"]), "often"),
        // A loop needs joint rotations, and a clip long enough to blend.
        (
            v(&[
                "sample", "--model", &positions, "--mix", "squat", "--loop", "--out", &out,
            ]),
            "a loop is made from the clip's joint rotations",
        ),
        (
            v(&[
                "sample", "--model", &model, "--mix", "squat", "--frames", "8", "--loop", "--out",
                &out,
            ]),
            "8 frames are too few to loop",
        ),
    ];
    let covered: std::collections::BTreeSet<&str> =
        cases.iter().map(|(a, _)| a[0].as_str()).collect();
    for (args, names) in &cases {
        let o = Command::new(env!("CARGO_BIN_EXE_motion-studio"))
            .args(args)
            .env("RUST_BACKTRACE", "1")
            .env(
                "MOTION_STUDIO_CACHE",
                std::env::temp_dir().join("motion-studio-cli-test"),
            )
            .output()
            .unwrap();
        assert!(!o.status.success(), "{args:?}");
        let e = stderr(&o);
        assert_eq!(e.trim().lines().count(), 1, "{args:?}: {e}");
        assert!(
            e.starts_with("error: ") && e.contains(names),
            "{args:?}: {e}"
        );
        // The line gives the OS's reason once: an error that also passes it on as
        // its source printed it twice.
        assert!(e.matches("(os error").count() <= 1, "{args:?}: {e}");
    }
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "keep me");
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        2,
        "nothing written"
    );
    // Every subcommand main.rs has is in the table.
    let help = String::from_utf8(run(&["--help"]).stdout).unwrap();
    let listed: std::collections::BTreeSet<&str> = help
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .collect();
    assert_eq!(listed, covered);

    // An unwritable destination is an error, not a panic.
    let o = run(&[
        "convert",
        common::bandai2()
            .join("dataset-2_run_normal_001.bvh")
            .to_str()
            .unwrap(),
        "/proc/nope/out.json",
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("/proc/nope/out.json"), "{}", stderr(&o));
}

#[test]
fn train_then_sample_a_mix_to_every_format() {
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("run");
    let o = run(&[
        "train",
        "--data",
        common::hdm05().to_str().unwrap(),
        "--out",
        run_dir.to_str().unwrap(),
        "--config",
        common::fixture("tiny_train.toml").to_str().unwrap(),
        "--steps",
        "6",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let log = stderr(&o);
    assert!(log.contains("11 classes") && log.contains("done:"), "{log}");
    let model = run_dir.join("checkpoint.ckpt");
    let model = model.to_str().unwrap();
    let sample = |out: &Path, mix: &str| {
        run(&[
            "sample",
            "--model",
            model,
            "--mix",
            mix,
            "--frames",
            "24",
            "--seed",
            "7",
            "--out",
            out.to_str().unwrap(),
        ])
    };
    for ext in ["json", "bvh", "glb", "npy", "csv", "gif", "png"] {
        let out = dir.path().join(format!("clip.{ext}"));
        let o = sample(&out, "squat=0.5,kickLFront=0.5");
        assert!(o.status.success(), "{ext}: {}", stderr(&o));
        assert!(std::fs::metadata(&out).unwrap().len() > 100, "{ext}");
    }
    let clip = motion_studio::clip::Clip::read(&dir.path().join("clip.json")).unwrap();
    assert_eq!(clip.frames(), 24);
    assert_eq!(clip.extra["seed"], 7);
    assert_eq!(clip.extra["mix"]["squat"], 0.5);
    assert_eq!(clip.extra["latent"].as_array().unwrap().len(), 24);
    // A position model's clip JSON records the rest pose its BVH and glTF are fitted
    // on, so that they convert from the JSON as `sample` wrote them.
    assert_converts_as_written(&dir.path().join("clip.json"), |ext| {
        dir.path().join(format!("clip.{ext}"))
    });
    // The same command gives the same clip.
    let again = dir.path().join("again.json");
    assert!(sample(&again, "squat=0.5,kickLFront=0.5").status.success());
    assert_eq!(
        std::fs::read(&again).unwrap(),
        std::fs::read(dir.path().join("clip.json")).unwrap()
    );
    // An unknown class lists the model's classes.
    let o = sample(&again, "walk");
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("unknown class `walk`") && e.contains("squat") && e.contains("throwBasketball"),
        "{e}"
    );
    // A file that is not a checkpoint is a clear error naming it.
    let fake = common::fixture("tiny.bvh");
    let o = run(&[
        "sample",
        "--model",
        fake.to_str().unwrap(),
        "--mix",
        "squat",
        "--out",
        again.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("tiny.bvh"), "{}", stderr(&o));
}

#[test]
fn a_walk_in_place_walks_on_the_spot_in_every_file() {
    // A real Bandai walk (the hips travel over a placeholder root on the floor) and a
    // generated HDM05 one, each written in place as JSON, BVH and glTF: the BVH and
    // glTF, read back on their own, put every joint where the JSON does, and the
    // root stays over its first frame while it keeps its height.
    use motion_studio::clip::Clip;
    let dir = tempfile::tempdir().unwrap();
    let take = common::bandai2().join("dataset-2_walk_normal_001.bvh");
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hdm05.ckpt");
    let hdm05_walk = ["--model", model.to_str().unwrap(), "--mix", "jogLeftCircle"];
    let sources = [
        ("bandai", Source::File(take.to_str().unwrap())),
        ("hdm05", Source::Model(&hdm05_walk, "90")),
    ];
    for (name, source) in &sources {
        let out = |ext: &str| dir.path().join(format!("{name}.{ext}"));
        let write = |ext: &str, in_place: bool| {
            let target = match in_place {
                true => out(ext),
                false => out(&format!("travel.{ext}")),
            };
            write_walk(source, &target, in_place.then_some("--in-place"));
        };
        for ext in ["json", "bvh", "glb"] {
            write(ext, true);
        }
        write("json", false);
        let (placed, moving) = (
            Clip::read(&out("json")).unwrap(),
            Clip::read(&out("travel.json")).unwrap(),
        );
        let frames = placed.frames();
        let travel = moving.ground_travel(frames - 1).length();
        assert!(travel > 0.5, "{name}: the clip travels {travel} m");
        let walker = moving.travelling_joint();
        for f in 0..frames {
            let (root, start) = (placed.frame(f)[walker], placed.frame(0)[walker]);
            let drift = glam::Vec2::new(root.x - start.x, root.z - start.z).length();
            assert!(
                drift < 1e-5,
                "{name}: frame {f}'s root is {drift} m from its start"
            );
            let height = moving.frame(f)[walker].y;
            assert!((root.y - height).abs() < 1e-6, "{name}: the height is kept");
        }
        assert_files_replay(&placed, &out("bvh"), &out("glb"));
    }
}

/// Where [`write_walk`] takes a clip from: a real file (`convert FILE`), or a model's
/// arguments to `sample` and the frames to make.
enum Source<'a> {
    File(&'a str),
    Model(&'a [&'a str], &'a str),
}

/// Writes `target` from `source`, with `flag` (`--in-place`, `--loop`) when given;
/// asserts it succeeds with no note, and returns what it said.
fn write_walk(source: &Source, target: &Path, flag: Option<&str>) -> String {
    let target = target.to_str().unwrap();
    let mut args: Vec<&str> = match source {
        Source::File(file) => vec!["convert", file, target],
        Source::Model(model, frames) => [
            &["sample"][..],
            model,
            &["--frames", frames, "--out", target],
        ]
        .concat(),
    };
    args.extend(flag);
    let o = run(&args);
    assert!(
        o.status.success() && !stderr(&o).contains("note:"),
        "{}",
        stderr(&o)
    );
    stderr(&o)
}

/// The BVH and the glTF at `bvh` and `glb`, read back on their own, put every joint of
/// `clip` (matched by name) within a millimetre of where it is, on every frame.
fn assert_files_replay(clip: &motion_studio::clip::Clip, bvh: &Path, glb: &Path) {
    use motion_studio::formats::bvh;
    let read = bvh::read_file(bvh, bvh::BvhUnits::Auto).unwrap();
    let bvh_positions = motion_studio::kinematics::forward(&read.skeleton, &read.motion);
    let bytes = std::fs::read(glb).unwrap();
    let files = [
        (bvh, bvh_positions, read.skeleton.names()),
        (
            glb,
            common::replay_glb(&bytes),
            common::glb_node_names(&bytes),
        ),
    ];
    let (frames, n) = (clip.frames(), clip.joints.len());
    for (file, positions, names) in files {
        let m = names.len();
        assert_eq!(
            positions.len(),
            frames * m,
            "{}: its frames",
            file.display()
        );
        for (j, joint) in clip.joints.iter().enumerate() {
            let k = names.iter().position(|x| x == joint).unwrap();
            for f in 0..frames {
                let d = positions[f * m + k].distance(clip.positions[f * n + j]);
                assert!(
                    d < 1e-3,
                    "{}: {joint} on frame {f} is {d} m off",
                    file.display()
                );
            }
        }
    }
}

/// The largest acceleration (metres a frame squared) of any joint `clip`'s travelling
/// joint carries, relative to it, on each frame of the clip played on a loop: frame
/// f's from frames f - 1, f, f + 1, the last two wrapping round to the first.
fn looped_accelerations(clip: &motion_studio::clip::Clip) -> Vec<f32> {
    let root = clip.travelling_joint();
    let carried = |j: usize| {
        let mut k = j as i32;
        while k > root as i32 {
            k = clip.parents[k as usize];
        }
        k == root as i32
    };
    let frames = clip.frames();
    let pose = |f: usize| -> Vec<glam::Vec3> {
        let frame = clip.frame(f % frames);
        (0..frame.len())
            .filter(|&j| carried(j))
            .map(|j| frame[j] - frame[root])
            .collect()
    };
    (1..=frames)
        .map(|f| {
            let (a, b, c) = (pose(f - 1), pose(f), pose(f + 1));
            (0..a.len())
                .map(|j| (a[j] - 2.0 * b[j] + c[j]).length())
                .fold(0.0, f32::max)
        })
        .collect()
}

#[test]
fn a_loop_has_no_seam_and_every_file_is_the_loop() {
    // A real Bandai walk and a generated one, written as their best loops: at least
    // half of each, and played on a loop, the frames round the seam accelerate no
    // more than the loop's 90th percentile frame (the clip wrapped whole does: the
    // check can fail). Their BVH and glTF are the loop's JSON.
    use motion_studio::clip::Clip;
    let dir = tempfile::tempdir().unwrap();
    let take = common::bandai2().join("dataset-2_walk_normal_001.bvh");
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/bandai2.ckpt");
    let walk = [
        "--model",
        model.to_str().unwrap(),
        "--mix",
        "walk",
        "--seed",
        "1",
    ];
    let sources = [
        ("real", Source::File(take.to_str().unwrap())),
        ("generated", Source::Model(&walk, "150")),
    ];
    for (name, source) in &sources {
        let out = |ext: &str| dir.path().join(format!("{name}.{ext}"));
        let write =
            |target: &Path, looped: bool| write_walk(source, target, looped.then_some("--loop"));
        let said = write(&out("json"), true);
        assert!(said.contains("a loop of"), "{said}");
        write(&out("bvh"), true);
        write(&out("glb"), true);
        write(&out("whole.json"), false);
        let (looped, whole) = (
            Clip::read(&out("json")).unwrap(),
            Clip::read(&out("whole.json")).unwrap(),
        );
        assert!(
            2 * looped.frames() >= whole.frames(),
            "{name}: {} frames",
            looped.frames()
        );
        assert_eq!(looped.extra["loop"]["frames"], looped.frames());
        let p90 = |a: &[f32]| {
            let mut inner = a[..a.len() - 2].to_vec();
            inner.sort_by(f32::total_cmp);
            inner[inner.len() * 9 / 10]
        };
        let seam = |a: &[f32]| a[a.len() - 2..].iter().copied().fold(0.0, f32::max);
        let a = looped_accelerations(&looped);
        assert!(
            seam(&a) <= p90(&a),
            "{name}: seam {} against {}",
            seam(&a),
            p90(&a)
        );
        let a = looped_accelerations(&whole);
        assert!(
            seam(&a) > p90(&a),
            "{name}: the clip as it was loops already"
        );
        assert_files_replay(&looped, &out("bvh"), &out("glb"));
    }
}

#[test]
fn a_clip_json_converts_to_the_bvh_and_gltf_sample_writes() {
    // The shipped Bandai model: its rig has shoulders the model folds into the arms,
    // joints the clip's positions leave out.
    let dir = tempfile::tempdir().unwrap();
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/bandai2.ckpt");
    let sample = |ext: &str| {
        let out = dir.path().join(format!("clip.{ext}"));
        let o = run(&[
            "sample",
            "--model",
            model.to_str().unwrap(),
            "--mix",
            "walk",
            "--part",
            "right_arm:wave-right-hand",
            "--frames",
            "45",
            "--seed",
            "3",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{ext}: {}", stderr(&o));
    };
    for ext in ["json", "bvh", "glb"] {
        sample(ext);
    }
    let clip = motion_studio::clip::Clip::read(&dir.path().join("clip.json")).unwrap();
    assert!(!clip.joints.iter().any(|j| j.starts_with("Shoulder")));
    // A BVH or glTF converted from the clip JSON later is the one `sample` wrote: the
    // JSON carries the model's rotations, and nothing is fitted.
    assert_converts_as_written(&dir.path().join("clip.json"), |ext| {
        dir.path().join(format!("clip.{ext}"))
    });
    // Positions moved by another tool since: the rotations no longer give them, so
    // convert says so and fits rotations to the positions, which are the clip.
    let mut edited = clip.clone();
    edited.positions[5].y += 0.05;
    let edited_json = dir.path().join("edited.json");
    edited.write(&edited_json).unwrap();
    let edited_bvh = dir.path().join("edited.bvh");
    let o = run(&[
        "convert",
        edited_json.to_str().unwrap(),
        edited_bvh.to_str().unwrap(),
    ]);
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert!(
        e.contains("edited.json")
            && e.contains("50.0 mm from the clip's position")
            && e.contains("fitted"),
        "{e}"
    );
    // Fitted on the rig's rest pose: the BVH keeps the skeleton `sample` wrote, with
    // the shoulders the clip leaves out folded into the upper arms' offsets.
    assert!(e.contains("on the rig's rest pose"), "{e}");
    let rest = |p: &Path| {
        use motion_studio::formats::bvh;
        let skeleton = bvh::read_file(p, bvh::BvhUnits::Auto).unwrap().skeleton;
        let mut at: Vec<(String, glam::Vec3)> = Vec::new();
        for j in &skeleton.joints {
            let base = j.parent.map_or(glam::Vec3::ZERO, |p| at[p].1);
            at.push((j.name.clone(), base + j.offset));
        }
        at
    };
    let (fitted, sampled) = (rest(&edited_bvh), rest(&dir.path().join("clip.bvh")));
    assert_eq!(fitted.len(), clip.joints.len());
    for (name, p) in &fitted {
        let (_, q) = sampled.iter().find(|(n, _)| n == name).unwrap();
        assert!(p.distance(*q) < 1e-5, "{name}: {p} at rest, `sample`'s {q}");
    }
    // Written on as JSON, it no longer claims rotations that do not give its positions.
    let rewritten = dir.path().join("rewritten.json");
    let o = run(&[
        "convert",
        edited_json.to_str().unwrap(),
        rewritten.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rewritten = motion_studio::clip::Clip::read(&rewritten).unwrap();
    assert_eq!(rewritten.positions, edited.positions);
    assert!(clip.extra.contains_key("rig") && !rewritten.extra.contains_key("rig"));
    assert!(
        rewritten.extra.contains_key("rest"),
        "the rig's rest pose is kept"
    );
}

#[test]
fn the_validation_split_holds_out_training_clips_and_no_test_clip() {
    // scripts/validation-split.sh, as assets/README.md runs it to choose the shipped
    // model's length: its "test" clips must all come from the real training split.
    let out = tempfile::tempdir().unwrap();
    let split = out.path().join("validation");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/validation-split.sh");
    let split_hdm05 = || {
        Command::new("bash")
            .arg(&script)
            .arg(common::hdm05())
            .arg(&split)
            .output()
            .unwrap()
    };
    let o = split_hdm05();
    assert!(o.status.success(), "{}", stderr(&o));

    let train = std::fs::canonicalize(common::hdm05().join("train")).unwrap();
    let mut held_out = 0;
    for link in common::files_with_ext(&split, "amc") {
        let target = std::fs::canonicalize(&link).unwrap();
        assert!(
            target.starts_with(&train),
            "{} -> {}",
            link.display(),
            target.display()
        );
        held_out += usize::from(link.starts_with(split.join("test")));
    }
    assert_eq!(held_out, 33, "every 5th of each class's training clips");

    let o = run(&["data", "inspect", split.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        v["clips"], 188,
        "all of the training clips, none of the test ones"
    );
    let classes = v["classes"].as_array().unwrap();
    let squat = classes.iter().find(|c| c["name"] == "squat").unwrap();
    assert_eq!(
        (squat["train_clips"].as_u64(), squat["test_clips"].as_u64()),
        (Some(29), Some(7))
    );

    // A second run into the same folder refuses rather than mixing two splits.
    let again = split_hdm05();
    assert!(!again.status.success());
    assert!(
        stderr(&again).contains("already exists"),
        "{}",
        stderr(&again)
    );
}

#[test]
fn sample_smoothing_overrides_the_models_low_pass_or_says_what_is_valid() {
    let dir = tempfile::tempdir().unwrap();
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hdm05.ckpt");
    let sample = |out: &Path, smoothing: Option<&str>| {
        let mut args = vec![
            "sample",
            "--model",
            model.to_str().unwrap(),
            "--mix",
            "jogLeftCircle",
            "--frames",
            "120",
            "--seed",
            "3",
            "--out",
            out.to_str().unwrap(),
        ];
        if let Some(a) = smoothing {
            args.extend(["--smoothing", a]);
        }
        run(&args)
    };
    // Mean squared second difference of the clip's latent path.
    let roughness = |clip: &motion_studio::clip::Clip| {
        let rows: Vec<Vec<f64>> = serde_json::from_value(clip.extra["latent"].clone()).unwrap();
        let sum: f64 = (1..rows.len() - 1)
            .map(|t| {
                (0..rows[t].len())
                    .map(|k| (rows[t + 1][k] - 2.0 * rows[t][k] + rows[t - 1][k]).powi(2))
                    .sum::<f64>()
            })
            .sum();
        sum / (rows.len() - 2) as f64
    };
    let (shipped, raw) = (dir.path().join("shipped.json"), dir.path().join("raw.json"));
    assert!(sample(&shipped, None).status.success());
    let o = sample(&raw, Some("0"));
    assert!(o.status.success(), "{}", stderr(&o));
    let shipped = motion_studio::clip::Clip::read(&shipped).unwrap();
    let raw = motion_studio::clip::Clip::read(&raw).unwrap();
    assert_eq!(
        shipped.extra["latent_smoothing"], 0.45,
        "the shipped model's own (assets/hdm05.toml)"
    );
    assert_eq!(raw.extra["latent_smoothing"], 0.0);
    assert_eq!(
        shipped.extra["lstm_warmup"], 20,
        "the LSTM's warm-up, the model's own whatever the pole"
    );
    assert_eq!(raw.extra["lstm_warmup"], 20);
    // Two passes at the shipped pole take about half the path's second differences
    // (0.51 of them on this clip; 0.5 and under at session 17-22's 0.55).
    let (smooth, rough) = (roughness(&shipped), roughness(&raw));
    assert!(smooth < 0.7 * rough, "{smooth} against {rough}");

    for (a, says) in [
        ("1", "latent_smoothing must be in [0, 1), got 1"),
        ("-0.1", "latent_smoothing must be in [0, 1)"),
    ] {
        let out = dir.path().join("refused.json");
        let o = run(&[
            "sample",
            "--model",
            model.to_str().unwrap(),
            "--mix",
            "squat",
            &format!("--smoothing={a}"),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(!o.status.success());
        assert!(stderr(&o).contains(says), "{}", stderr(&o));
        assert!(!out.exists(), "nothing written");
    }
    let actor = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/baselines/hdm05-actor.ckpt");
    let out = dir.path().join("actor.json");
    let o = run(&[
        "sample",
        "--model",
        actor.to_str().unwrap(),
        "--mix",
        "squat",
        "--smoothing",
        "0.5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("no latent path"), "{}", stderr(&o));
    assert!(!out.exists());
}
