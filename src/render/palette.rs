//! The body-side colours every picture of a skeleton shares (the 3-D player, the GIF
//! and PNG exports): left blue, right orange, as sRGB bytes.

use crate::skeleton::Side;

/// The left side of the body.
pub const LEFT: [u8; 3] = [37, 99, 235];
/// The right side of the body.
pub const RIGHT: [u8; 3] = [234, 88, 12];

/// The colour of a side, or `centre` for the middle of the body (each picture picks
/// its own, to stand out from its background).
pub fn side_rgb(side: Side, centre: [u8; 3]) -> [u8; 3] {
    match side {
        Side::Left => LEFT,
        Side::Right => RIGHT,
        Side::Centre => centre,
    }
}

/// Bytes as RGBA floats in 0..=1 (the same values, no gamma conversion), opaque.
pub fn rgba(rgb: [u8; 3]) -> [f32; 4] {
    [
        rgb[0] as f32 / 255.0,
        rgb[1] as f32 / 255.0,
        rgb[2] as f32 / 255.0,
        1.0,
    ]
}
