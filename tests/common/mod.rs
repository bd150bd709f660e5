#![allow(dead_code)]
use std::path::PathBuf;

/// The real data sets: `$MOTION_STUDIO_DATA`, else `../shared/data` beside the repo.
pub fn data_dir() -> PathBuf {
    let dir = std::env::var_os("MOTION_STUDIO_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data"));
    assert!(
        dir.join("hdm05").is_dir() && dir.join("bandai2").is_dir(),
        "real data not found at {} (set MOTION_STUDIO_DATA)",
        dir.display()
    );
    dir
}

pub fn hdm05() -> PathBuf {
    data_dir().join("hdm05")
}

pub fn bandai2() -> PathBuf {
    data_dir().join("bandai2")
}

/// Every file under `dir` with the extension, sorted.
pub fn files_with_ext(dir: &std::path::Path, ext: &str) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x.eq_ignore_ascii_case(ext)) {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

pub fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

/// Trains the tiny test model on HDM05 into `out` (a few seconds) and returns its
/// checkpoint.
pub fn train_tiny(out: &std::path::Path, steps: Option<usize>) -> PathBuf {
    train_tiny_with(out, steps, "tiny_train.toml")
}

/// [`train_tiny`] with another config of `tests/fixtures`.
pub fn train_tiny_with(out: &std::path::Path, steps: Option<usize>, config: &str) -> PathBuf {
    train_tiny_on(&hdm05(), out, steps, &fixture(config))
}

/// Trains the model of `config` (any path) on `data` into `out`, seed 3, and returns
/// its checkpoint.
pub fn train_tiny_on(
    data: &std::path::Path,
    out: &std::path::Path,
    steps: Option<usize>,
    config: &std::path::Path,
) -> PathBuf {
    use motion_studio::train::session::{self, Control, TrainRequest};
    let request = TrainRequest {
        data: data.to_path_buf(),
        out: out.to_path_buf(),
        config: Some(config.to_path_buf()),
        steps,
        seed: Some(3),
        resume: false,
        device: None,
    };
    session::run(&request, &Control::default(), &mut |_| {}).unwrap_or_else(|e| panic!("{e}"))
}

/// World positions (frames x joints) of a .glb's animation, replayed at its keys by
/// walking the node tree: each node's translation (animated or rest) and rotation in
/// its parent's frame.
pub fn replay_glb(bytes: &[u8]) -> Vec<glam::Vec3> {
    let gltf = gltf::Gltf::from_slice(bytes).expect("a valid glTF");
    let blob = gltf.blob.as_deref().expect("a BIN chunk");
    let nodes: Vec<_> = gltf.nodes().collect();
    let n = nodes.len();
    let mut parent = vec![None; n];
    for node in &nodes {
        for child in node.children() {
            parent[child.index()] = Some(node.index());
        }
    }
    let rest: Vec<glam::Vec3> = nodes
        .iter()
        .map(|node| glam::Vec3::from(node.transform().decomposed().0))
        .collect();
    let (mut rotations, mut translations) = (vec![Vec::new(); n], vec![Vec::new(); n]);
    let mut frames = 0;
    for channel in gltf.animations().next().expect("an animation").channels() {
        let j = channel.target().node().index();
        let reader = channel.reader(|_| Some(blob));
        match reader.read_outputs().expect("outputs") {
            gltf::animation::util::ReadOutputs::Rotations(r) => {
                rotations[j] = r.into_f32().map(glam::Quat::from_array).collect();
                frames = rotations[j].len();
            }
            gltf::animation::util::ReadOutputs::Translations(t) => {
                translations[j] = t.map(glam::Vec3::from).collect();
            }
            _ => panic!("only rotation and translation channels"),
        }
    }
    let mut out = Vec::with_capacity(frames * n);
    for f in 0..frames {
        let (mut world_pos, mut world_rot) =
            (vec![glam::Vec3::ZERO; n], vec![glam::Quat::IDENTITY; n]);
        for (j, (node_rotations, node_translations)) in
            rotations.iter().zip(&translations).enumerate()
        {
            let t = node_translations.get(f).copied().unwrap_or(rest[j]);
            let r = node_rotations[f];
            (world_pos[j], world_rot[j]) = match parent[j] {
                Some(p) => (world_pos[p] + world_rot[p] * t, world_rot[p] * r),
                None => (t, r),
            };
        }
        out.extend(world_pos);
    }
    out
}

/// The node names of a .glb, in node order (the order of [`replay_glb`]'s joints).
pub fn glb_node_names(bytes: &[u8]) -> Vec<String> {
    let gltf = gltf::Gltf::from_slice(bytes).expect("a valid glTF");
    gltf.nodes()
        .map(|n| n.name().unwrap_or("").to_string())
        .collect()
}
