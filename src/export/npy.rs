//! NumPy `.npy` (format 1.0) of positions: float32, shape (frames, joints, 3), C order,
//! so `numpy.load("clip.npy")` gives the clip in metres, Y up.

use crate::clip::Clip;

pub fn encode(clip: &Clip) -> Vec<u8> {
    let header = format!(
        "{{'descr': '<f4', 'fortran_order': False, 'shape': ({}, {}, 3), }}",
        clip.frames(),
        clip.joints.len()
    );
    // Magic (6) + version (2) + header length (2) + header, padded with spaces and a
    // final newline to a multiple of 64 bytes, as the format asks.
    let unpadded = 10 + header.len() + 1;
    let padding = (64 - unpadded % 64) % 64;
    let header_len = header.len() + padding + 1;
    let mut out = Vec::with_capacity(10 + header_len + clip.positions.len() * 12);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header_len as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend(std::iter::repeat_n(b' ', padding));
    out.push(b'\n');
    for p in &clip.positions {
        for v in p.to_array() {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}
