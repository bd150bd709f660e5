//! CSV for spreadsheets: one row per frame, `frame,time_s,<joint>_x,<joint>_y,<joint>_z,...`
//! in metres, Y up.

use crate::clip::Clip;
use std::fmt::Write as _;

pub fn encode(clip: &Clip) -> String {
    let mut out = String::from("frame,time_s");
    for j in &clip.joints {
        // Joint names never hold commas in the formats we read; quote them anyway.
        let name = if j.contains(',') || j.contains('"') {
            format!("\"{}\"", j.replace('"', "\"\""))
        } else {
            j.clone()
        };
        let _ = write!(out, ",{name}_x,{name}_y,{name}_z");
    }
    out.push('\n');
    for f in 0..clip.frames() {
        let _ = write!(out, "{f},{:.6}", f as f64 / clip.fps as f64);
        for p in clip.frame(f) {
            let _ = write!(out, ",{:.6},{:.6},{:.6}", p.x, p.y, p.z);
        }
        out.push('\n');
    }
    out
}
