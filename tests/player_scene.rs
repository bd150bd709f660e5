//! What the player draws around a real walk (Bandai-Namco): trails through the hands
//! and feet, ghosts, the figure in place, feet marked on the ground on some frames
//! but not all, and a figure with a head and thicker bones near the torso.

mod common;

use glam::Vec3;
use motion_studio::clip::Clip;
use motion_studio::studio::player::Player;
use motion_studio::studio::player_scene::limb_ends;
use motion_studio::studio::real_clips::RealClips;

fn walk() -> Clip {
    let clips = RealClips::load(&common::bandai2()).unwrap();
    clips.clip_for("walk").expect("a walk")
}

/// A player showing nothing but the figure, at `frame`.
fn bare(clip: &Clip, frame: usize) -> Player {
    let mut player = Player {
        trails: false,
        ghosts: false,
        contacts: false,
        in_place: false,
        ..Player::default()
    };
    player.set_frame(clip, frame);
    player
}

#[test]
fn trails_run_through_the_hands_and_feet_a_second_each_way() {
    let clip = walk();
    let frame = clip.frames() / 2;
    let off = bare(&clip, frame).scene(&clip, None, &[], 1.5);
    let mut player = bare(&clip, frame);
    player.trails = true;
    let on = player.scene(&clip, None, &[], 1.5);
    let (ends, _) = limb_ends(&clip);
    assert_eq!(ends.len(), 4, "two hands and two feet: {ends:?}");
    let points = 2 * clip.fps.round() as usize + 1;
    assert_eq!(on.bones.len() - off.bones.len(), ends.len() * (points - 1));
    // Each trail passes through its joint at the current frame.
    let trails = &on.bones[off.bones.len()..];
    for &j in &ends {
        let at = clip.frame(frame)[j];
        let nearest = (trails.iter())
            .map(|v| Vec3::from_slice(&v.a[..3]).distance(at))
            .fold(f32::MAX, f32::min);
        assert!(
            nearest < 1e-6,
            "{}'s trail misses it by {nearest} m",
            clip.joints[j]
        );
    }
}

#[test]
fn ghosts_draw_the_poses_every_n_frames_around_this_one() {
    let clip = walk();
    let frame = clip.frames() / 2;
    let one = bare(&clip, frame).scene(&clip, None, &[], 1.5).bones.len();
    let mut player = bare(&clip, frame);
    player.ghosts = true;
    player.ghost_every = 5;
    assert!(frame >= 15 && frame + 15 < clip.frames());
    assert_eq!(
        player.scene(&clip, None, &[], 1.5).bones.len(),
        7 * one,
        "three each side"
    );
}

#[test]
fn in_place_takes_the_roots_travel_away() {
    let clip = walk();
    let last = clip.frames() - 1;
    let travel = (clip.frame(last)[0] - clip.frame(0)[0]) * Vec3::new(1.0, 0.0, 1.0);
    assert!(
        travel.length() > 0.5,
        "the walk travels {} m",
        travel.length()
    );
    let mut player = bare(&clip, last);
    player.in_place = true;
    let shifted = clip.frame(last)[0] + player.shift(&clip, last);
    assert!((shifted.x - clip.frame(0)[0].x).abs() < 1e-5);
    assert!((shifted.z - clip.frame(0)[0].z).abs() < 1e-5);
    assert_eq!(shifted.y, clip.frame(last)[0].y, "height is kept");
    // The figure is drawn there: its root joint's sphere is the first joint.
    let scene = player.scene(&clip, None, &[], 1.5);
    assert!(Vec3::from_slice(&scene.joints[0].a[..3]).distance(shifted) < 1e-5);
}

#[test]
fn feet_are_marked_on_the_ground_on_some_frames_of_a_walk_not_all() {
    let clip = walk();
    let figure = bare(&clip, 0).scene(&clip, None, &[], 1.5).joints.len();
    let mut marked = 0;
    for f in 0..clip.frames() {
        let mut player = bare(&clip, f);
        player.contacts = true;
        marked += player.scene(&clip, None, &[], 1.5).joints.len() - figure;
    }
    // Two feet: at most 2 markers a frame.
    let share = marked as f32 / (2 * clip.frames()) as f32;
    assert!(
        (0.2..0.95).contains(&share),
        "feet down {:.0}% of the time",
        100.0 * share
    );
}

#[test]
fn the_figure_has_a_head_and_thicker_bones_near_the_torso() {
    let clip = walk();
    let scene = bare(&clip, 0).scene(&clip, None, &[], 1.5);
    let head = clip
        .joints
        .iter()
        .position(|n| n.to_lowercase().contains("head"))
        .unwrap();
    let radius = |i: usize| scene.joints[i].a[3];
    assert!(
        radius(head) > 2.0 * radius(0),
        "the head is larger than a joint"
    );
    // Bones are drawn child by child: the first bone leaves the root, the last ends
    // at a limb's end.
    let (first, last) = (scene.bones[0].a[3], scene.bones.last().unwrap().a[3]);
    assert!(first > last, "torso {first} vs limb end {last}");
}

#[test]
fn four_clips_stand_in_a_row_in_step_on_one_timeline() {
    let clip = walk();
    let frame = clip.frames() / 3;
    let player = bare(&clip, frame);
    let alone = player.scene(&clip, None, &[], 1.5);
    let row = player.scene(&clip, None, &[&clip, &clip, &clip], 1.5);
    let n = alone.joints.len();
    assert_eq!(row.joints.len(), 4 * n);
    assert_eq!(row.bones.len(), 4 * alone.bones.len());
    // Each stands 1.2 m further along one line, at the same frame: the same pose
    // shifted, and each in its own colour.
    let at = |k: usize, j: usize| Vec3::from_slice(&row.joints[k * n + j].a[..3]);
    let step = at(1, 0) - at(0, 0);
    assert!((step.length() - 1.2).abs() < 1e-4, "{step}");
    for k in 1..4 {
        for j in 0..n {
            let off = at(k, j) - at(0, j) - step * k as f32;
            assert!(off.length() < 1e-4, "clip {k} joint {j} is {off} off");
        }
        assert_ne!(row.joints[k * n].colour, row.joints[0].colour);
    }
    let colours: Vec<_> = (1..4).map(|k| row.joints[k * n].colour).collect();
    assert!(colours[0] != colours[1] && colours[1] != colours[2]);
}
