#!/bin/sh
# Where in a long clip the acceleration spikes sit: over 10-second clips at 30 fps of
# every class, seeds 1-4, the frames whose root-relative joint acceleration (as
# `eval`'s long-clip table measures it) is over 8x their clip's median, counted by
# the second they fall in, and their share of all the clips' acceleration.
#   scripts/acceleration-spikes.sh [MODEL]   (default assets/bandai2.ckpt)
set -eu
model=${1:-assets/bandai2.ckpt}
bin=${MOTION_STUDIO:-target/release/motion-studio}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
classes=$("$bin" sample --model "$model" --mix '?' --frames 30 --out "$dir/x.json" 2>&1 |
  sed -n 's/.*the model.s classes are: //p' | tr -d ',')
for class in $classes; do
  for seed in 1 2 3 4; do
    "$bin" sample --model "$model" --mix "$class" --frames 300 --seed $seed \
      --out "$dir/$class-$seed.json" 2>"$dir/log" >/dev/null || { cat "$dir/log"; exit 1; }
  done
done
python3 - "$dir" <<'PY'
import collections, glob, json, math, sys
by_second, shares, clips = collections.Counter(), [], 0
for path in sorted(glob.glob(f"{sys.argv[1]}/*-*.json")):
    clip = json.load(open(path))
    pos, fps = clip["positions"], clip["fps"]
    rel = [[[c - r for c, r in zip(joint, f[0])] for joint in f[1:]] for f in pos]
    acc = [sum(math.dist([a + c for a, c in zip(p, n)], [2 * x for x in j])
               for p, j, n in zip(rel[t - 1], rel[t], rel[t + 1])) / len(rel[t]) * fps * fps
           for t in range(1, len(rel) - 1)]
    median = sorted(acc)[len(acc) // 2]
    spikes = [t for t, a in enumerate(acc, start=1) if a > 8 * median]
    by_second.update(int(t / fps) for t in spikes)
    shares.append(sum(acc[t - 1] for t in spikes) / sum(acc))
    clips += 1
seconds = max(by_second, default=0) + 1
print(f"{clips} clips; frames over 8x their clip's median acceleration, by second: "
      + " ".join(str(by_second[s]) for s in range(max(seconds, 10)))
      + f"; their share of all the acceleration {100 * sum(shares) / len(shares):.1f}%")
PY
