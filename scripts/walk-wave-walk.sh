#!/bin/sh
# The timeline target of the composition issue, on a Bandai model: 12-second clips
# at 30 fps, `--at 0:walk --at 4:wave-right-hand --at 8:walk`, seeds 1-8. Per segment
# (from 1 s after its key to the next key) the hips' mean planar speed and the share
# of frames with the right hand above the head; and the peak of the per-frame
# root-relative joint acceleration (the mean over the joints, as `eval` measures it)
# in the second around each switch, over real walking's 99th percentile (the test
# take 005 of class walk, on the model's joints), beside the same seconds of walk
# alone (same seeds, no switch). Reads the clip JSON `sample` and `convert` write.
#   scripts/walk-wave-walk.sh [MODEL] [DATA]   (default assets/bandai2.ckpt, ../shared/data/bandai2)
set -eu
model=${1:-assets/bandai2.ckpt}
data=${2:-../shared/data/bandai2}
bin=${MOTION_STUDIO:-target/release/motion-studio}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
run() { "$bin" "$@" 2>"$dir/log" >/dev/null || { cat "$dir/log"; exit 1; }; }
for take in "$data"/dataset-2_walk_*_005.bvh; do
  run convert "$take" "$dir/real-$(basename "$take" .bvh).json"
done
for seed in 1 2 3 4 5 6 7 8; do
  run sample --model "$model" --frames 360 --seed $seed --at 0:walk --at 4:wave-right-hand --at 8:walk --out "$dir/timeline-$seed.json"
  run sample --model "$model" --frames 360 --seed $seed --mix walk --out "$dir/walk-$seed.json"
done
python3 - "$dir" <<'PY'
import glob, json, math, sys
d = sys.argv[1]
def load(path):
    c = json.load(open(path))
    return c["joints"], c["fps"], c["positions"]
def accelerations(joints, pos, fps, names):
    idx = [joints.index(n) for n in names]
    rel = [[[f[j][k] - f[idx[0]][k] for k in range(3)] for j in idx[1:]] for f in pos]
    out = []
    for t in range(1, len(rel) - 1):
        s = sum(math.sqrt(sum((rel[t + 1][j][k] - 2 * rel[t][j][k] + rel[t - 1][j][k]) ** 2 for k in range(3)))
                for j in range(len(idx) - 1))
        out.append(s / (len(idx) - 1) * fps * fps)
    return out  # frame t + 1 of the clip at index t
names, fps, _ = load(f"{d}/timeline-1.json")
real = []
for path in glob.glob(f"{d}/real-*.json"):
    joints, rfps, pos = load(path)
    assert abs(rfps - fps) < 1e-3, f"{path}: {rfps} fps"
    real += accelerations(joints, pos, rfps, names)
real.sort()
p99 = real[int(0.99 * (len(real) - 1))]
def peaks(kind):
    out = []
    for path in sorted(glob.glob(f"{d}/{kind}-*.json")):
        joints, f, pos = load(path)
        acc = accelerations(joints, pos, f, names)
        for at in (4, 8):
            lo, hi = round((at - 0.5) * f), round((at + 0.5) * f)
            out.append(max(acc[lo - 1:hi - 1]))
    return out
sw, alone = peaks("timeline"), peaks("walk")
print(f"real walking p99 {p99:.1f} m/s^2 over {len(real)} frames")
print(f"switch peak / p99: mean {sum(sw) / len(sw) / p99:.2f}, worst {max(sw) / p99:.2f}; walk alone in the same seconds: mean {sum(alone) / len(alone) / p99:.2f}")
hips, head, hand = (names.index(n) for n in ("Hips", "Head", "Hand_R"))
for a, b, what in ((1, 4, "walk"), (5, 8, "wave-right-hand"), (9, 12, "walk")):
    speeds, up, n = [], 0, 0
    for path in sorted(glob.glob(f"{d}/timeline-*.json")):
        _, f, pos = load(path)
        seg = pos[round(a * f):round(b * f)]
        steps = [math.dist((p[hips][0], p[hips][2]), (q[hips][0], q[hips][2])) for p, q in zip(seg, seg[1:])]
        speeds.append(sum(steps) / len(steps) * f)
        up += sum(1 for p in seg if p[hand][1] > p[head][1])
        n += len(seg)
    print(f"{a:2}-{b:2} s ({what}): {sum(speeds) / len(speeds):.2f} m/s, right hand above the head in {100 * up / n:.1f}% of frames")
PY
