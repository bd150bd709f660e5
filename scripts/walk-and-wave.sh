#!/bin/sh
# The README's walk-and-wave figures: over 10-second clips at 30 fps, seeds 1-8, of a
# Bandai model, the hips' mean planar speed and the share of frames with the right
# hand above the head, for walk, wave-right-hand, walk with the right arm waving
# (`--part`) and the 50/50 soft mix. Reads the clip JSON `sample` writes.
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
for kind in ["walk", "wave", "composed", "soft"]:
    speeds, up, frames = [], 0, 0
    for path in sorted(glob.glob(f"{sys.argv[1]}/{kind}-*.json")):
        clip = json.load(open(path))
        joints, fps, pos = clip["joints"], clip["fps"], clip["positions"]
        hips, head, hand = (joints.index(n) for n in ("Hips", "Head", "Hand_R"))
        steps = [math.dist((a[hips][0], a[hips][2]), (b[hips][0], b[hips][2]))
                 for a, b in zip(pos, pos[1:])]
        speeds.append(sum(steps) / len(steps) * fps)
        up += sum(1 for f in pos if f[hand][1] > f[head][1])
        frames += len(pos)
    print(f"{kind:9} {sum(speeds) / len(speeds):.2f} m/s, right hand above the head in {100 * up / frames:.1f}% of frames")
PY
