#!/bin/sh
# The README's walk-and-wave figures: over 10-second clips at 30 fps, seeds 1-8, of a
# Bandai model, the hips' mean planar speed and the share of frames with the right
# hand above the head, for walk, wave-right-hand, walk with the right arm waving
# (`--part`) and the 50/50 soft mix; then each one's bone-length variation and its
# root-relative joint acceleration second by second (as `eval`'s long-clip table
# measures them), and the composed clips' over walk alone's. Reads the clip JSON
# `sample` writes.
#   scripts/walk-and-wave.sh [MODEL]   (default assets/bandai2.ckpt)
set -eu
model=${1:-assets/bandai2.ckpt}
bin=${MOTION_STUDIO:-target/release/motion-studio}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
sample() { "$bin" sample --model "$model" --frames 300 "$@" 2>"$dir/log" >/dev/null || { cat "$dir/log"; exit 1; }; }
for seed in 1 2 3 4 5 6 7 8; do
  sample --mix walk --seed $seed --out "$dir/walk-$seed.json"
  sample --mix wave-right-hand --seed $seed --out "$dir/wave-$seed.json"
  sample --mix walk --part right_arm:wave-right-hand --seed $seed --out "$dir/composed-$seed.json"
  sample --mix walk=0.5,wave-right-hand=0.5 --seed $seed --out "$dir/soft-$seed.json"
done
python3 - "$dir" <<'PY'
import glob, json, math, sys
def bone_cv(pos, parents):
    cvs = []
    for j, p in enumerate(parents):
        if p < 0:
            continue
        lengths = [math.dist(f[j], f[p]) for f in pos]
        mean = sum(lengths) / len(lengths)
        if mean > 1e-9:
            cvs.append(math.sqrt(sum((l - mean) ** 2 for l in lengths) / len(lengths)) / mean)
    return sum(cvs) / len(cvs)

def accelerations(pos, fps):
    # Root-relative: each frame's mean over joints of |second difference| * fps^2.
    rel = [[[c - r for c, r in zip(joint, f[0])] for joint in f[1:]] for f in pos]
    return [sum(math.dist([a + c for a, c in zip(p, n)], [2 * x for x in j])
                for p, j, n in zip(rel[t - 1], rel[t], rel[t + 1])) / len(rel[t]) * fps * fps
            for t in range(1, len(rel) - 1)]

per_second = {}
for kind in ["walk", "wave", "composed", "soft"]:
    speeds, up, frames, cvs, sums = [], 0, 0, [], {}
    for path in sorted(glob.glob(f"{sys.argv[1]}/{kind}-*.json")):
        clip = json.load(open(path))
        joints, fps, pos = clip["joints"], clip["fps"], clip["positions"]
        hips, head, hand = (joints.index(n) for n in ("Hips", "Head", "Hand_R"))
        steps = [math.dist((a[hips][0], a[hips][2]), (b[hips][0], b[hips][2]))
                 for a, b in zip(pos, pos[1:])]
        speeds.append(sum(steps) / len(steps) * fps)
        up += sum(1 for f in pos if f[hand][1] > f[head][1])
        frames += len(pos)
        cvs.append(bone_cv(pos, clip["parents"]))
        for t, a in enumerate(accelerations(pos, fps), start=1):
            s, n = sums.get(int(t / fps), (0.0, 0))
            sums[int(t / fps)] = (s + a, n + 1)
    per_second[kind] = [s / n for _, (s, n) in sorted(sums.items())]
    print(f"{kind:9} {sum(speeds) / len(speeds):.2f} m/s, right hand above the head in {100 * up / frames:.1f}% of frames, "
          f"bone-length CV {100 * sum(cvs) / len(cvs):.2f}%")
for kind, acc in per_second.items():
    print(f"{kind:9} acceleration per second, m/s^2: " + " ".join(f"{a:.1f}" for a in acc))
print("composed / walk alone, per second: " + " ".join(
    f"{c / w:.2f}" for c, w in zip(per_second["composed"], per_second["walk"])))
PY
