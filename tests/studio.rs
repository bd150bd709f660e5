//! The studio driven headless with egui_kittest on wgpu (lavapipe in CI): the mixer,
//! reseed, scrubbing, the latent plot and the player, and a training run started (on
//! wgpu) and stopped from the Train tab, on a tiny model trained on real HDM05 data; the
//! shipped models' views (a part mix and a key on Bandai's is the README's screenshot); and bad
//! input (files, folders, export targets, a panicking training thread), each a
//! visible error that leaves the studio as it was.

mod common;

use eframe::egui;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use motion_studio::studio::{StudioApp, StudioOptions, UiState};
use motion_studio::train::session::{TrainEvent, TrainingSession};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// A folder for this process's tiny model named `prefix-<pid>` (the models outlive
/// every test, so no guard can remove them), after removing the folders that earlier
/// test processes left: a run refuses a folder with a model in it, and each left
/// behind would hold one on the disk for good.
fn tiny_model_dir(prefix: &str) -> PathBuf {
    let temp = std::env::temp_dir();
    let ours = std::process::id();
    let alive = |pid: u32| pid == ours || Path::new("/proc").join(pid.to_string()).exists();
    let proc_mounted = Path::new("/proc/self").exists();
    for entry in std::fs::read_dir(&temp).into_iter().flatten().flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let pid = name
            .strip_prefix(prefix)
            .and_then(|rest| rest.strip_prefix('-'));
        if let Some(pid) = pid.and_then(|p| p.parse::<u32>().ok())
            && (pid == ours || (proc_mounted && !alive(pid)))
        {
            let _ = std::fs::remove_dir_all(entry.path());
        }
    }
    temp.join(format!("{prefix}-{ours}"))
}

fn tiny_model() -> PathBuf {
    static MODEL: OnceLock<PathBuf> = OnceLock::new();
    MODEL
        .get_or_init(|| common::train_tiny(&tiny_model_dir("motion-studio-kittest"), None))
        .clone()
}

fn harness() -> Harness<'static, StudioApp> {
    harness_on(tiny_model())
}

/// The tiny model with the rotation decoder, which can mix by body part.
fn tiny_rotation_model() -> PathBuf {
    static MODEL: OnceLock<PathBuf> = OnceLock::new();
    MODEL
        .get_or_init(|| {
            let dir = tiny_model_dir("motion-studio-kittest-rot");
            common::train_tiny_with(&dir, None, "tiny_rotation.toml")
        })
        .clone()
}

fn harness_on(model: PathBuf) -> Harness<'static, StudioApp> {
    let mut h = Harness::builder()
        .with_size([1280.0, 800.0])
        .wgpu()
        .build_eframe(move |cc| {
            StudioApp::new(
                cc,
                StudioOptions {
                    model: Some(model),
                    screenshot: None,
                    fresh: true,
                },
            )
        });
    h.state_mut().state.player.playing = false;
    h.state_mut().state.player.time = 0.0;
    h.run_steps(3);
    h
}

fn positions(h: &Harness<'_, StudioApp>) -> Vec<glam::Vec3> {
    h.state()
        .current
        .as_ref()
        .expect("a clip")
        .clip
        .positions
        .clone()
}

#[test]
fn moving_a_class_slider_regenerates_and_keeps_the_mixture_on_the_simplex() {
    let mut h = harness();
    assert!(h.state().error.is_none(), "{:?}", h.state().error);
    let before = positions(&h);
    let others_before = h.state().others.clone();
    assert_eq!(h.state().state.mix[0], 1.0);
    // Click the middle of the third class's slider: its weight jumps to about half.
    h.get_by_label_contains("grabHighR").click();
    h.run_steps(2);
    let mix = h.state().state.mix.clone();
    assert!((mix.iter().sum::<f32>() - 1.0).abs() < 1e-5, "{mix:?}");
    assert!(mix[2] > 0.05 && mix[2] < 0.95, "{mix:?}");
    assert!(mix[0] > 0.0, "the others scale, not vanish: {mix:?}");
    assert_ne!(positions(&h), before, "the clip follows the mix");
    assert_ne!(
        h.state().others,
        others_before,
        "so do the other seeds' paths, once let go"
    );

    h.get_all_by_label("solo").nth(4).unwrap().click();
    h.run_steps(2);
    assert_eq!(h.state().state.mix[4], 1.0);
}

#[test]
fn reseed_changes_the_clip_and_the_seed() {
    let mut h = harness();
    let (seed, before) = (h.state().state.seed, positions(&h));
    h.get_by_label_contains("Reseed").click();
    h.run_steps(2);
    assert_ne!(h.state().state.seed, seed);
    assert_ne!(positions(&h), before);
    // R does the same from the keyboard.
    let seed = h.state().state.seed;
    h.key_press(egui::Key::R);
    h.run_steps(2);
    assert_ne!(h.state().state.seed, seed);
}

#[test]
fn scrubbing_and_stepping_move_the_frame() {
    let mut h = harness();
    let clip = h.state().current.as_ref().unwrap().clip.clone();
    assert_eq!(h.state().state.player.frame(&clip), 0);
    h.key_press(egui::Key::ArrowRight);
    h.key_press(egui::Key::ArrowRight);
    h.run_steps(2);
    assert_eq!(h.state().state.player.frame(&clip), 2);
    h.key_press(egui::Key::ArrowLeft);
    h.run_steps(2);
    assert_eq!(h.state().state.player.frame(&clip), 1);
    // Space plays; time moves on.
    h.key_press(egui::Key::Space);
    h.run_steps(10);
    assert!(h.state().state.player.playing);
    assert!(h.state().state.player.frame(&clip) > 1);
    // The frame counter, the latent plot and the player are on screen.
    h.get_by_label_contains("Latent path");
    h.get_by_label("Loop");
    h.get_by_label("Follow");
    let latent = &h.state().current.as_ref().unwrap().latent_2d;
    assert_eq!(latent.len(), clip.frames());
    assert_eq!(h.state().others.len(), 4, "four other seeds drawn faintly");
}

#[test]
fn the_player_draws_the_skeleton() {
    let mut h = harness();
    let image = h.render().expect("wgpu renders");
    // The 3-D view fills the middle of the window: its dark background and the
    // skeleton's left (blue) and right (orange) bones must be there.
    let (w, hgt) = (image.width(), image.height());
    let mut blue = 0;
    let mut orange = 0;
    for y in hgt / 6..hgt * 5 / 6 {
        for x in w * 3 / 10..w * 7 / 10 {
            let p = image.get_pixel(x, y).0;
            if p[2] > 150 && p[0] < 90 {
                blue += 1;
            }
            if p[0] > 170 && p[1] < 120 && p[2] < 60 {
                orange += 1;
            }
        }
    }
    assert!(blue > 200 && orange > 200, "blue {blue} orange {orange}");
}

#[test]
fn a_training_run_starts_and_stops_from_the_train_tab() {
    let mut h = harness();
    h.get_by_label("Train").click();
    h.run_steps(2);
    h.state_mut().state.data_folder = Some(common::hdm05());
    h.state_mut().training.config = Some(common::fixture("tiny_train.toml"));
    h.state_mut().training.steps = 2_000;
    let run_dir = tempfile::tempdir().unwrap(); // removed when the test ends
    let out = run_dir.path().to_path_buf();
    h.state_mut().training.out_dir = Some(out.clone());
    h.run_steps(2);
    // The run goes to wgpu (lavapipe here), picked in the Device box.
    h.get_by_value("as the config says (CPU if it says none)")
        .click();
    h.run_steps(2);
    h.get_by_label("wgpu:0").click();
    h.run_steps(2);
    h.get_by_label("Start").click();
    h.run_steps(2);
    assert!(h.state().training.is_running());
    // Wait (bounded) until progress arrives, then stop.
    for _ in 0..600 {
        h.run_steps(1);
        if h.state().training.progress.is_some() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    assert!(
        h.state().training.progress.is_some(),
        "progress reached the tab"
    );
    assert!(
        !h.state().training.history.is_empty(),
        "loss charts have points"
    );
    h.get_by_label("Stop").click();
    for _ in 0..600 {
        h.run_steps(1);
        if !h.state().training.is_running() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    assert!(!h.state().training.is_running());
    assert!(h.state().training.latest_checkpoint.is_some());
    let ran = std::fs::read_to_string(out.join("config.toml")).unwrap();
    assert!(ran.contains("device = \"wgpu:0\""), "{ran}");
    // The studio still works: back to Generate, a clip is there.
    h.get_by_label("Generate").click();
    h.run_steps(2);
    assert!(h.state().current.is_some());
}

/// How far a snapshot may differ from the committed image. Lavapipe renders the
/// same pixels run after run; the tolerance absorbs anti-aliasing differences
/// between Mesa versions.
fn snapshot_tolerance() -> egui_kittest::SnapshotOptions {
    egui_kittest::SnapshotOptions::new()
        .threshold(2.0)
        .max_failed_pixels(400)
}

#[test]
fn the_window_matches_its_snapshot_on_a_fixed_seed() {
    let mut h = harness();
    h.state_mut().state.seed = 7;
    h.state_mut().mark_dirty();
    h.run_steps(2);
    let clip = h.state().current.as_ref().unwrap().clip.clone();
    h.state_mut().state.player.set_frame(&clip, 20);
    // The Open field shows the model's path, which is a temporary folder's.
    h.state_mut().model_text = "checkpoint.ckpt".into();
    h.run_steps(2);
    h.snapshot_options("studio_seed_7_frame_20", &snapshot_tolerance());
}

#[test]
fn a_real_clip_of_the_main_class_can_stand_beside_the_generated_one() {
    let mut h = harness();
    assert!(h.state().real.is_none(), "no data folder, no real clip");
    h.state_mut().state.data_folder = Some(common::hdm05());
    h.state_mut().mark_dirty();
    h.run_steps(2);
    let real = h
        .state()
        .real
        .clone()
        .expect("a real clip once a folder is set");
    assert_eq!(real.joints, h.state().current.as_ref().unwrap().clip.joints);
    h.get_by_label("Real clip").click();
    h.run_steps(2);
    assert!(h.state().state.player.show_real);
    // Soloing another class swaps the real clip for one of that class.
    h.get_all_by_label("solo").nth(9).unwrap().click();
    h.run_steps(2);
    assert_ne!(h.state().real.as_ref().unwrap().positions, real.positions);
}

/// What a failed action must leave as it was: the model, the mix, the seed and the
/// clip, the data folder and its real clip.
#[derive(Debug, PartialEq)]
struct Snapshot {
    model: Option<PathBuf>,
    mix: Vec<f32>,
    seed: u64,
    clip: Vec<glam::Vec3>,
    data_folder: Option<PathBuf>,
    real: Option<Vec<glam::Vec3>>,
}

fn snapshot(h: &Harness<'_, StudioApp>) -> Snapshot {
    let app = h.state();
    Snapshot {
        model: app.model.as_ref().map(|m| m.path.clone()),
        mix: app.state.mix.clone(),
        seed: app.state.seed,
        clip: positions(h),
        data_folder: app.state.data_folder.clone(),
        real: app.real.as_ref().map(|c| c.positions.clone()),
    }
}

/// The status line shows an error containing `text`; dismissing it clears it.
fn shows_error(h: &mut Harness<'_, StudioApp>, text: &str) {
    h.run_steps(2);
    let error = h.state().error.clone().unwrap_or_default();
    assert!(
        error.contains(text),
        "expected an error with `{text}`, got {error:?}"
    );
    h.get_by_label(&error);
    h.get_by_label("dismiss").click();
    h.run_steps(2);
    assert!(h.state().error.is_none());
}

#[test]
fn an_unreadable_file_chosen_in_open_is_an_error_and_the_model_and_clip_stay() {
    let mut h = harness();
    let before = snapshot(&h);
    let dir = tempfile::tempdir().unwrap();
    let garbage = dir.path().join("garbage.ckpt");
    std::fs::write(&garbage, b"MSCKPT\r\n not really").unwrap();
    let cut = dir.path().join("cut.ckpt");
    let model = std::fs::read(tiny_model()).unwrap();
    std::fs::write(&cut, &model[..model.len() / 2]).unwrap();
    let missing = dir.path().join("gone.ckpt");
    let bvh = common::fixture("tiny.bvh");
    // What the Open button does with the file its dialog returns.
    for path in [&garbage, &cut, &missing, &bvh, &dir.path().to_path_buf()] {
        h.state_mut().open_model(path);
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        shows_error(&mut h, &name);
        assert_eq!(snapshot(&h), before, "{}", path.display());
    }
    // The studio still works.
    h.get_by_label_contains("Reseed").click();
    h.run_steps(2);
    assert_ne!(positions(&h), before.clip);
}

/// A folder of two classes whose clips have other skeletons: the three-joint BVH
/// fixture, and a Bandai-Namco take.
fn mixed_skeleton_folder(root: &Path) -> PathBuf {
    let folder = root.join("mixed");
    for (class, file) in [
        ("a", common::fixture("tiny.bvh")),
        (
            "b",
            common::bandai2().join("dataset-2_raise-up-both-hands_active_001.bvh"),
        ),
    ] {
        std::fs::create_dir_all(folder.join(class)).unwrap();
        std::fs::copy(&file, folder.join(class).join(file.file_name().unwrap())).unwrap();
    }
    folder
}

#[test]
fn a_data_folder_with_no_clips_or_mixed_skeletons_is_an_error_and_the_real_clip_stays() {
    let mut h = harness();
    // What the Train tab's Choose... does with the folder its dialog returns.
    h.state_mut().choose_data_folder(&common::hdm05());
    h.run_steps(2);
    assert!(h.state().real.is_some() && h.state().error.is_none());
    let before = snapshot(&h);
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    std::fs::write(empty.join("notes.txt"), "no clips here").unwrap();
    h.state_mut().choose_data_folder(&empty);
    shows_error(&mut h, "no .bvh or .amc clips");
    assert_eq!(snapshot(&h), before);
    h.state_mut()
        .choose_data_folder(&mixed_skeleton_folder(dir.path()));
    shows_error(&mut h, "mixed skeletons");
    assert_eq!(snapshot(&h), before);
    h.state_mut().choose_data_folder(&dir.path().join("absent"));
    shows_error(&mut h, "absent");
    assert_eq!(snapshot(&h), before);
}

#[test]
fn an_export_that_cannot_be_written_is_an_error_and_nothing_changes() {
    let mut h = harness();
    let before = snapshot(&h);
    let dir = tempfile::tempdir().unwrap();
    // Tests run as root, who writes through a read-only mode: these paths cannot be
    // written for other reasons (a folder that is a regular file; /proc).
    let file = dir.path().join("a-file");
    std::fs::write(&file, "not a folder").unwrap();
    for target in [
        file.join("clip.bvh"),
        PathBuf::from("/proc/motion-studio/clip.json"),
    ] {
        // What Export does with the path its save dialog returns.
        h.state_mut().export_current(&target);
        shows_error(&mut h, &target.display().to_string());
        assert_eq!(snapshot(&h), before);
        assert!(!target.exists());
    }
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    // A writable place works, and says so.
    let good = dir.path().join("clip.json");
    h.state_mut().export_current(&good);
    h.run_steps(2);
    assert!(h.state().error.is_none(), "{:?}", h.state().error);
    assert!(
        h.state()
            .notice
            .as_deref()
            .unwrap_or("")
            .contains("Exported")
    );
    assert_eq!(
        motion_studio::clip::Clip::read(&good).unwrap().positions,
        before.clip
    );
}

#[test]
fn a_panic_in_the_training_thread_is_an_error_and_the_studio_keeps_working() {
    let mut h = harness();
    h.get_by_label("Train").click();
    h.run_steps(2);
    let session = TrainingSession::spawn(|_, emit| {
        emit(TrainEvent::Started {
            total: 10,
            classes: vec![],
            clips: 0,
            padded: vec![],
        });
        panic!("injected failure at step {}", 3)
    });
    h.state_mut()
        .training
        .attach(session, "Training a stand-in".into());
    // Up to 10 s: on a loaded machine the thread may take a while to start.
    for _ in 0..500 {
        h.run_steps(1);
        if !h.state().training.is_running() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    h.run_steps(2);
    let status = h.state().training.status.clone();
    let Some(Err(e)) = status else {
        panic!("expected a failure, got {status:?}")
    };
    assert!(
        e.contains("panicked") && e.contains("injected failure at step 3"),
        "{e}"
    );
    h.get_by_label(&e);
    // A run can start again, and the generator still answers.
    assert!(!h.state().training.is_running());
    h.get_by_label("Generate").click();
    h.run_steps(2);
    let before = positions(&h);
    h.get_by_label_contains("Reseed").click();
    h.run_steps(2);
    assert_ne!(positions(&h), before);
}

#[test]
fn a_remembered_mix_off_the_simplex_is_replaced_when_the_model_opens() {
    // A NaN weight passed the old sum check (NaN compares false) and jammed every
    // clip with an error; negative weights, likewise.
    for mix in [vec![f32::NAN; 11], {
        let mut m = vec![0.0; 11];
        m[0] = 1.5;
        m[1] = -0.5;
        m
    }] {
        let state = UiState {
            mix,
            ..UiState::default()
        };
        let mut app = StudioApp::with_state(state, None);
        app.open_model(&tiny_model());
        assert!(app.error.is_none(), "{:?}", app.error);
        assert_eq!(app.state.mix[0], 1.0);
        app.regenerate_if_needed(false);
        assert!(
            app.error.is_none() && app.current.is_some(),
            "{:?}",
            app.error
        );
    }
}

#[test]
fn picking_a_body_part_makes_the_sliders_mix_that_part_alone() {
    use motion_studio::dataset::parts::BodyPart;
    let mut h = harness_on(tiny_rotation_model());
    assert!(h.state().error.is_none(), "{:?}", h.state().error);
    let joints = h.state().current.as_ref().unwrap().clip.joints.clone();
    let at = |name: &str| joints.iter().position(|j| j == name).unwrap();
    let (foot, wrist) = (at("lfoot"), at("rwrist"));
    let track = |h: &Harness<'_, StudioApp>, j: usize| -> Vec<glam::Vec3> {
        positions(h).chunks(joints.len()).map(|f| f[j]).collect()
    };
    let (feet, hands, body) = (
        track(&h, foot),
        track(&h, wrist),
        h.state().state.mix.clone(),
    );

    h.get_by_label("Right arm").click();
    h.run_steps(2);
    assert_eq!(h.state().state.editing, Some(BodyPart::RightArm));
    h.get_all_by_label("solo").nth(4).unwrap().click();
    h.run_steps(2);
    let state = &h.state().state;
    assert_eq!(
        state.parts[&BodyPart::RightArm][4],
        1.0,
        "the sliders mix the arm"
    );
    assert_eq!(state.mix, body, "the body's mixture stays");
    assert_eq!(track(&h, foot), feet, "the legs still follow the body");
    assert_ne!(
        track(&h, wrist),
        hands,
        "the right arm follows its own mixture"
    );
    // The picker marks a part that has a mixture of its own.
    h.get_by_label("Right arm *");

    h.get_by_label("Follow body").click();
    h.run_steps(2);
    assert!(h.state().state.parts.is_empty() && h.state().state.editing.is_none());
    assert_eq!(track(&h, wrist), hands, "back with the body");
}

#[test]
fn a_key_on_the_strip_changes_the_clip_from_its_time_on() {
    let mut h = harness();
    let clip = h.state().current.as_ref().unwrap().clip.clone();
    let (joints, fps) = (clip.joints.len(), clip.fps);
    let before = positions(&h);
    let body = h.state().state.mix.clone();
    // The playhead at 3 s, then a key there.
    h.state_mut().state.player.time = 3.0;
    h.run_steps(1);
    h.get_by_label("Add key").click();
    h.run_steps(2);
    let strip = h.state().state.strip.clone();
    assert_eq!(strip.keys.len(), 1);
    assert!(
        (strip.keys[0].seconds - 3.0).abs() < 1e-3,
        "{:?}",
        strip.keys
    );
    assert_eq!(strip.editing, Some(0));
    h.get_by_label_contains("Mixing the key at 3.00 s");
    // The sliders now mix the key: all of it on class 4.
    h.get_all_by_label("solo").nth(4).unwrap().click();
    h.run_steps(2);
    assert_eq!(h.state().state.strip.keys[0].mix[4], 1.0);
    assert_eq!(h.state().state.mix, body, "the mixture from 0 s stays");
    let after = positions(&h);
    let switch = (3.0 * fps) as usize * joints;
    assert_eq!(
        after[..switch],
        before[..switch],
        "before the key, the clip as it was"
    );
    assert_ne!(
        after[switch..],
        before[switch..],
        "from the key on, its mixture"
    );

    h.get_by_label("Delete key").click();
    h.run_steps(2);
    assert!(h.state().state.strip.keys.is_empty());
    assert_eq!(positions(&h), before);
}

/// Types `text` into the path field named `label` and presses Enter.
fn type_path(h: &mut Harness<'_, StudioApp>, label: &str, text: &str) {
    h.get_by_label(label).focus();
    h.run_steps(1);
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::A);
    h.get_by_label(label).type_text(text);
    h.run_steps(1);
    h.key_press(egui::Key::Enter);
    h.run_steps(2);
}

#[test]
fn paths_typed_in_the_fields_open_a_model_and_pick_a_folder_and_bad_ones_are_errors() {
    let mut h = harness();
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("copy.ckpt");
    std::fs::copy(tiny_model(), &copy).unwrap();
    // The top bar's Open field takes a checkpoint's path.
    type_path(&mut h, "Open", &copy.display().to_string());
    assert_eq!(
        h.state().model.as_ref().map(|m| m.path.clone()),
        Some(copy.clone())
    );
    let before = snapshot(&h);
    // A missing file, and a file that is not a checkpoint, are errors; nothing changes.
    type_path(
        &mut h,
        "Open",
        &dir.path().join("gone.ckpt").display().to_string(),
    );
    shows_error(&mut h, "gone.ckpt: no such file");
    let bvh = common::fixture("tiny.bvh").display().to_string();
    type_path(&mut h, "Open", &bvh);
    shows_error(&mut h, "expected a .ckpt file");
    assert_eq!(snapshot(&h), before);

    // The Train tab's folder field picks the data set folder...
    h.get_by_label("Train").click();
    h.run_steps(2);
    type_path(
        &mut h,
        "Data set folder",
        &common::hdm05().display().to_string(),
    );
    assert_eq!(h.state().state.data_folder, Some(common::hdm05()));
    // ... and a path that is no folder is an error that keeps the folder.
    type_path(&mut h, "Data set folder", &bvh);
    shows_error(&mut h, "is not a folder");
    assert_eq!(h.state().state.data_folder, Some(common::hdm05()));
    // The config field takes a TOML file.
    let config = common::fixture("tiny_train.toml");
    type_path(&mut h, "Config (TOML)", &config.display().to_string());
    assert_eq!(h.state().training.config, Some(config));
}

/// A file dropped on the window, as the windowing layer hands it to egui.
#[derive(Debug)]
struct Dropped(PathBuf);

impl egui::DroppedFile for Dropped {
    fn path(&self) -> &Path {
        &self.0
    }
    fn bytes(&self) -> Result<Vec<u8>, String> {
        std::fs::read(&self.0).map_err(|e| e.to_string())
    }
}

fn drop_on(h: &mut Harness<'_, StudioApp>, path: PathBuf) {
    h.input_mut()
        .dropped_files
        .push(std::sync::Arc::new(Dropped(path)));
    h.run_steps(2);
}

#[test]
fn a_checkpoint_dropped_on_the_window_opens_and_a_folder_becomes_the_data_folder() {
    let mut h = harness();
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("dropped.ckpt");
    std::fs::copy(tiny_model(), &copy).unwrap();
    drop_on(&mut h, copy.clone());
    assert_eq!(h.state().model.as_ref().map(|m| m.path.clone()), Some(copy));
    assert!(h.state().error.is_none());
    h.get_by_label("Train").click();
    h.run_steps(2);
    drop_on(&mut h, common::hdm05());
    assert_eq!(h.state().state.data_folder, Some(common::hdm05()));
    // The Train tab's field shows it.
    assert_eq!(
        h.get_by_label("Data set folder").value(),
        Some(common::hdm05().display().to_string())
    );
    let before = snapshot(&h);
    drop_on(&mut h, common::fixture("tiny.bvh"));
    shows_error(&mut h, "drop a .ckpt checkpoint to open it");
    assert_eq!(snapshot(&h), before);
}

#[test]
fn trails_and_ghosts_show_in_the_view_of_the_shipped_model() {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hdm05.ckpt");
    let mut h = harness_on(shipped);
    let jog = h
        .state()
        .model
        .as_ref()
        .unwrap()
        .classes()
        .iter()
        .position(|c| c == "jogLeftCircle");
    let mut mix = vec![0.0; h.state().state.mix.len()];
    mix[jog.expect("HDM05 has jogLeftCircle")] = 1.0;
    h.state_mut().state.mix = mix;
    h.state_mut().state.seed = 3;
    h.state_mut().state.player.ghosts = true;
    h.state_mut().state.player.ghost_every = 8;
    h.state_mut().mark_dirty();
    h.run_steps(2);
    let clip = h.state().current.as_ref().unwrap().clip.clone();
    h.state_mut().state.player.set_frame(&clip, 60);
    h.state_mut().model_text = "assets/hdm05.ckpt".into();
    h.run_steps(2);
    h.snapshot_options("studio_trails_and_ghosts", &snapshot_tolerance());
}

/// What the README's screenshot shows: the shipped Bandai model walking with its
/// right arm waving (the body-part picker), then standing to wave from a key at 6 s.
#[test]
fn a_walk_with_a_waving_right_arm_shows_on_the_shipped_bandai_model() {
    use motion_studio::dataset::parts::BodyPart;
    use motion_studio::studio::key_strip::StripKey;
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/bandai2.ckpt");
    let mut h = harness_on(shipped);
    let classes = h.state().model.as_ref().unwrap().classes().to_vec();
    let solo = |name: &str| -> Vec<f32> {
        let at = classes.iter().position(|c| c == name);
        let mut mix = vec![0.0; classes.len()];
        mix[at.unwrap_or_else(|| panic!("Bandai has {name}"))] = 1.0;
        mix
    };
    let state = &mut h.state_mut().state;
    state.mix = solo("walk");
    state
        .parts
        .insert(BodyPart::RightArm, solo("wave-right-hand"));
    state.editing = Some(BodyPart::RightArm);
    state.strip.keys = vec![StripKey {
        seconds: 6.0,
        mix: solo("wave-right-hand"),
    }];
    state.seed = 2;
    state.frames = 300;
    state.player.trails = true;
    state.player.ghosts = false;
    h.state_mut().mark_dirty();
    h.run_steps(2);
    assert!(h.state().error.is_none(), "{:?}", h.state().error);

    // Before the key the hips walk (real walking: 1.15 m/s) and the right hand is
    // up; from a second after it the body stands and waves.
    let clip = h.state().current.as_ref().unwrap().clip.clone();
    let at = |name: &str| clip.joints.iter().position(|j| j == name).unwrap();
    let (hips, head, hand) = (at("Hips"), at("Head"), at("Hand_R"));
    let frames: Vec<&[glam::Vec3]> = clip.positions.chunks(clip.joints.len()).collect();
    let seconds =
        |from: f32, to: f32| &frames[(from * clip.fps) as usize..(to * clip.fps) as usize];
    let speed = |span: &[&[glam::Vec3]]| {
        let planar = |p: glam::Vec3| glam::Vec2::new(p.x, p.z);
        let path: f32 = span
            .windows(2)
            .map(|w| planar(w[1][hips]).distance(planar(w[0][hips])))
            .sum();
        path * clip.fps / (span.len() - 1) as f32
    };
    let hand_up = |span: &[&[glam::Vec3]]| {
        span.iter().filter(|f| f[hand].y > f[head].y).count() as f32 / span.len() as f32
    };
    let (walking, waving) = (seconds(0.0, 5.5), seconds(7.0, 10.0));
    assert!(speed(walking) > 1.0, "walks at {} m/s", speed(walking));
    assert!(hand_up(walking) > 0.9, "hand up {}", hand_up(walking));
    assert!(speed(waving) < 0.3, "stands at {} m/s", speed(waving));
    assert!(hand_up(waving) > 0.9, "hand up {}", hand_up(waving));

    h.state_mut().state.player.set_frame(&clip, 75);
    h.state_mut().model_text = "assets/bandai2.ckpt".into();
    h.run_steps(2);
    h.snapshot_options("studio_walk_with_a_waving_arm", &snapshot_tolerance());
}

#[test]
fn the_train_tab_previews_each_checkpoint_beside_the_charts() {
    let mut h = harness();
    h.get_by_label("Train").click();
    h.run_steps(2);
    h.state_mut().state.data_folder = Some(common::hdm05());
    // 12 steps, a checkpoint every 4.
    h.state_mut().training.config = Some(common::fixture("tiny_train.toml"));
    let run_dir = tempfile::tempdir().unwrap(); // removed when the test ends
    h.state_mut().training.out_dir = Some(run_dir.path().to_path_buf());
    h.run_steps(2);
    h.get_by_label("Start").click();
    let mut seen = Vec::new();
    for _ in 0..1200 {
        h.run_steps(1);
        if let Some(p) = &h.state().training.preview
            && seen.last() != Some(&p.step)
        {
            seen.push(p.step);
        }
        if seen.last() == Some(&12) {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    assert_eq!(seen.last(), Some(&12), "previews seen: {seen:?}");
    assert!(seen.len() >= 2, "the preview refreshed: {seen:?}");
    let preview = h.state().training.preview.as_ref().unwrap();
    assert_eq!(preview.clip.frames(), 90);
    assert!(preview.clip.positions.iter().all(|p| p.is_finite()));
    h.get_by_label_contains("Preview of step 12");
    // The charts' options.
    h.get_by_label("Log scale (log10 |value|)").click();
    h.run_steps(2);
    assert!(h.state().training.log_scale);
}

#[test]
fn the_train_tab_starts_on_the_folder_the_open_model_learnt_from() {
    let mut h = harness();
    assert!(h.state().state.data_folder.is_none());
    h.get_by_label("Train").click();
    h.run_steps(2);
    assert_eq!(
        h.get_by_label("Data set folder").value(),
        Some(common::hdm05().display().to_string())
    );
    use egui_kittest::kittest::NodeT;
    let start = h.get_by_label("Start");
    assert!(
        !start.accesskit_node().is_disabled(),
        "ready to train on it"
    );
}

#[test]
fn the_export_dialog_writes_the_chosen_range_at_the_chosen_rate() {
    let mut h = harness();
    h.get_by_label("Export...").click();
    h.run_steps(2);
    assert!(h.state().export_dialog.open);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cut.json");
    {
        let dialog = &mut h.state_mut().export_dialog;
        dialog.format = motion_studio::export::Format::of(&path).unwrap();
        (dialog.fps, dialog.from, dialog.to) = (15.0, 1.0, 2.0);
    }
    h.run_steps(1);
    type_path(&mut h, "File", &path.display().to_string());
    // The window's title is "Export" too: the button is the one to press.
    use egui_kittest::kittest::NodeT;
    (h.get_all_by_label("Export"))
        .find(|n| n.accesskit_node().role() == egui::accesskit::Role::Button)
        .expect("an Export button")
        .click();
    h.run_steps(2);
    assert!(h.state().error.is_none(), "{:?}", h.state().error);
    assert!(
        !h.state().export_dialog.open,
        "the dialog closes once written"
    );
    let clip = motion_studio::clip::Clip::read(&path).unwrap();
    assert_eq!(clip.fps, 15.0);
    assert_eq!(clip.frames(), 16, "1 s to 2 s at 15 fps, both ends");
    let latent = clip.extra["latent"].as_array().unwrap();
    assert_eq!(latent.len(), 16, "the latent path is cut with the clip");
    // A position model's clip: the JSON records the rest pose its BVH is fitted on.
    let rest = clip.rest().unwrap().expect("the model's rest pose");
    assert_eq!(rest.len(), clip.joints.len());
    // The same motion as the clip on screen at 30 fps, a frame in two.
    let shown = h.state().current.as_ref().unwrap().clip.clone();
    let j = shown.joints.len();
    let (a, b) = (&clip.positions[..j], &shown.positions[30 * j..31 * j]);
    let off = a
        .iter()
        .zip(b)
        .map(|(p, q)| p.distance(*q))
        .fold(0.0f32, f32::max);
    assert!(
        off < 0.02,
        "the exported frame is {off} m off the shown one"
    );
}

#[test]
fn in_place_in_the_player_is_in_place_in_the_exported_file() {
    let mut h = harness();
    h.get_by_label("In place").click();
    h.run_steps(2);
    assert!(h.state().state.player.in_place);
    // The Export dialog opens as the player shows the clip.
    h.get_by_label("Export...").click();
    h.run_steps(2);
    assert!(h.state().export_dialog.open && h.state().export_dialog.in_place);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("on-the-spot.json");
    h.state_mut().export_current(&path);
    h.run_steps(1);
    assert!(h.state().error.is_none(), "{:?}", h.state().error);
    let written = motion_studio::clip::Clip::read(&path).unwrap();
    let g = h.state().current.as_ref().unwrap();
    let (clip, player) = (&g.clip, &h.state().state.player);
    assert!(
        clip.ground_travel(clip.frames() - 1).length() > 0.1,
        "the clip travels"
    );
    for f in 0..clip.frames() {
        for (drawn, file) in clip.frame(f).iter().zip(written.frame(f)) {
            let shown = *drawn + player.shift(clip, f);
            assert!(
                shown.distance(*file) < 1e-6,
                "frame {f}: {shown} drawn, {file} written"
            );
        }
    }
}

#[test]
fn the_export_dialog_writes_a_loop_or_says_why_it_cannot() {
    use motion_studio::studio::export_dialog::ExportRequest;
    let dir = tempfile::tempdir().unwrap();
    let request = |h: &Harness<'static, StudioApp>, name: &str| {
        let clip = &h.state().current.as_ref().unwrap().clip;
        ExportRequest {
            path: dir.path().join(name),
            fps: clip.fps,
            from: 0.0,
            to: clip.frames() as f32 / clip.fps,
            in_place: false,
            looped: true,
        }
    };
    // A model of joint rotations: the loop is written, and the notice says so.
    let mut h = harness_on(tiny_rotation_model());
    let wanted = request(&h, "loop.json");
    h.state_mut().export(&wanted);
    h.run_steps(1);
    assert!(h.state().error.is_none(), "{:?}", h.state().error);
    let notice = h.state().notice.clone().unwrap_or_default();
    assert!(notice.contains("a loop of"), "{notice}");
    let written = motion_studio::clip::Clip::read(&wanted.path).unwrap();
    let shown = h.state().current.as_ref().unwrap().clip.frames();
    assert!(2 * written.frames() >= shown && written.frames() < shown);
    // A model of positions has no rotations to blend: a visible error, nothing written.
    let mut h = harness();
    let refused = request(&h, "positions.json");
    h.state_mut().export(&refused);
    h.run_steps(1);
    let error = h.state().error.clone().unwrap_or_default();
    assert!(error.contains("joint rotations"), "{error}");
    assert!(!refused.path.exists());
}

#[test]
fn other_seeds_stand_beside_the_clip_and_export_one_file_each() {
    use motion_studio::studio::player::Beside;
    let mut h = harness();
    h.state_mut().state.player.beside = Beside::Seeds;
    h.run_steps(2);
    let main = h.state().current.as_ref().unwrap().clip.clone();
    let beside: Vec<(String, Vec<glam::Vec3>)> = (h.state().beside.iter())
        .map(|(name, g)| (name.clone(), g.clip.positions.clone()))
        .collect();
    assert_eq!(beside.len(), 3);
    for (name, positions) in &beside {
        assert_eq!(
            positions.len(),
            main.positions.len(),
            "{name}: the clip's length"
        );
        assert_ne!(positions, &main.positions, "{name} is another clip");
    }
    // Exporting the set writes one file per clip.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("set.json");
    h.state_mut().export_current(&path);
    h.run_steps(1);
    assert!(h.state().error.is_none(), "{:?}", h.state().error);
    let mut files: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    assert_eq!(files.len(), 4, "{files:?}");
    for (name, positions) in &beside {
        let file = dir
            .path()
            .join(format!("set-{}.json", name.replace(' ', "-")));
        let read = motion_studio::clip::Clip::read(&file).unwrap();
        assert_eq!(&read.positions, positions, "{}", file.display());
    }
    // Back to the clip alone.
    h.state_mut().state.player.beside = Beside::Nothing;
    h.run_steps(2);
    assert!(h.state().beside.is_empty());
}

#[test]
fn choose_on_a_machine_without_a_dialog_says_so_and_the_field_still_works() {
    // This machine (and CI's) has no desktop portal and no zenity: no dialog opens.
    let mut h = harness();
    h.get_by_label("Train").click();
    h.run_steps(2);
    let buttons: Vec<_> = h.get_all_by_label("Choose...").collect();
    assert_eq!(buttons.len(), 3, "Open, the data set folder and the config");
    buttons[1].click();
    h.run_steps(2);
    let error = h.state().error.clone().unwrap_or_default();
    assert!(error.contains("No file dialog could open"), "{error:?}");
    assert!(error.contains("type the path"), "{error:?}");
    type_path(
        &mut h,
        "Data set folder",
        &common::hdm05().display().to_string(),
    );
    assert_eq!(h.state().state.data_folder, Some(common::hdm05()));
}

#[test]
fn a_held_slider_shows_the_preview_and_letting_go_the_exact_clip() {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hdm05.ckpt");
    let open = || {
        let mut app = StudioApp::with_state(UiState::default(), None);
        app.open_model(&shipped);
        app.regenerate_if_needed(false);
        assert!(app.error.is_none(), "{:?}", app.error);
        app
    };
    let clip = |app: &StudioApp| app.current.as_ref().unwrap().clip.positions.clone();
    let mut app = open();
    assert!(
        app.model.as_ref().unwrap().previews(),
        "this CPU runs previews"
    );
    // A slider held and moved: each frame's clip is the preview's.
    app.state.mix = vec![0.0; app.state.mix.len()];
    app.state.mix[2] = 0.6;
    app.state.mix[5] = 0.4;
    app.mark_dirty();
    app.regenerate_if_needed(true);
    let held = clip(&app);
    app.regenerate_if_needed(true);
    assert_eq!(clip(&app), held, "nothing moved: the same preview");
    // Let go: the exact clip, the one a studio opened on this mix shows (and exports).
    app.regenerate_if_needed(false);
    let released = clip(&app);
    assert_ne!(released, held, "the exact clip replaces the preview");
    let mut fresh = open();
    fresh.state.mix = app.state.mix.clone();
    fresh.mark_dirty();
    fresh.regenerate_if_needed(false);
    assert_eq!(clip(&fresh), released);
    let worst = (held.iter().zip(&released))
        .map(|(a, b)| a.distance(*b))
        .fold(0.0f32, f32::max);
    assert!(worst < 1e-3, "the preview {worst} m off the exact clip");
}

#[test]
fn the_smoothing_slider_remakes_the_clip_and_the_models_value_restores_it() {
    let mut h = harness();
    let own = h.state().model.as_ref().unwrap().smoothing().unwrap().1;
    let before = positions(&h);
    // Click the middle of the slider: the pole jumps to about half its range.
    h.get_by_role_and_label(egui::accesskit::Role::Slider, "smoothing")
        .click();
    h.run_steps(2);
    let (a, _) = h.state().model.as_ref().unwrap().smoothing().unwrap();
    assert!(a > 0.2 && a < 0.7 && a != own, "{a}");
    assert_ne!(positions(&h), before, "the clip follows the smoothing");
    h.get_by_label("model's").click();
    h.run_steps(2);
    assert_eq!(
        h.state().model.as_ref().unwrap().smoothing().unwrap().0,
        own
    );
    assert_eq!(
        positions(&h),
        before,
        "the model's own value gives its clip back"
    );
}
