//! What the player draws around the figure, built on the CPU from joint positions:
//! motion trails of chosen joints, foot-contact markers and a soft ground shadow.
//! Like the rest of `render`, it knows clips only as positions per frame.

use super::scene::{Instance, LineVertex};
use glam::Vec3;

/// Radius of a trail's tube: thin beside the bones, but more than a pixel's line.
const TRAIL_RADIUS: f32 = 0.007;

/// A thin tube through `points` (oldest first), one segment per pair, the colour
/// fading towards `background` with the distance in frames from `now` (an index
/// into `points`).
pub fn trail(points: &[Vec3], now: usize, colour: [f32; 4], background: [f32; 4]) -> Vec<Instance> {
    let span = points.len().max(2) as f32 / 2.0;
    let shade = |i: usize| {
        let fade = 1.0 - ((i as f32 - now as f32).abs() / span).min(1.0) * 0.8;
        let mix = |k: usize| background[k] + (colour[k] - background[k]) * fade;
        [mix(0), mix(1), mix(2), 1.0]
    };
    (points.windows(2).enumerate())
        .map(|(i, pair)| Instance {
            a: [pair[0].x, pair[0].y, pair[0].z, TRAIL_RADIUS],
            b: [pair[1].x, pair[1].y, pair[1].z, 0.0],
            colour: shade(i),
        })
        .collect()
}

/// Whether a foot at `position` touches the ground on a frame: within `height` of
/// the floor and moving slower than `speed` metres a second (`velocity` in m/s).
pub fn in_contact(position: Vec3, velocity: Vec3, floor: f32, height: f32, speed: f32) -> bool {
    position.y - floor <= height && velocity.length() <= speed
}

/// The marker of a foot in contact: a flat green disc on the floor under it.
pub fn contact_marker(position: Vec3, floor: f32) -> Instance {
    Instance {
        a: [position.x, floor + 0.005, position.z, 0.045],
        b: [position.x, floor + 0.005, position.z, 0.0],
        colour: [0.35, 0.85, 0.45, 1.0],
    }
}

/// A soft shadow on the floor under `centre`: rings of `radius` and less, darkest
/// in the middle and fading into `background` at the edge.
pub fn shadow(centre: Vec3, floor: f32, radius: f32, background: [f32; 4]) -> Vec<LineVertex> {
    const RINGS: usize = 24;
    const SEGMENTS: usize = 48;
    let mut out = Vec::with_capacity(RINGS * SEGMENTS * 2);
    for ring in 1..=RINGS {
        let t = ring as f32 / RINGS as f32;
        let r = radius * t;
        // Darker than the background towards the middle.
        let dark = 0.55 * (1.0 - t * t);
        let colour = [
            background[0] * (1.0 - dark),
            background[1] * (1.0 - dark),
            background[2] * (1.0 - dark),
            1.0,
        ];
        let at = |k: usize| {
            let a = k as f32 / SEGMENTS as f32 * std::f32::consts::TAU;
            [
                centre.x + r * a.cos(),
                floor + 0.002,
                centre.z + r * a.sin(),
            ]
        };
        for k in 0..SEGMENTS {
            out.push(LineVertex {
                position: at(k),
                colour,
            });
            out.push(LineVertex {
                position: at(k + 1),
                colour,
            });
        }
    }
    out
}
