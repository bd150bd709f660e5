#!/usr/bin/env bash
# Rust against PyTorch in alternating rounds: each round times Rust's items
# (benches/model.rs through criterion: the old configuration's stage-2 iteration and
# 64-frame clip, the shipped model's stage-2 iteration and 64-frame clip at 30 fps),
# then PyTorch's (bench.py), and prints both and their ratio; the end prints the
# median of the rounds' ratios. An item missing on one side (say, the shipped
# iteration without HDM05's data) is left out of the table with a note.
# Both sides of a round see the same load, so on a shared machine the ratios spread
# less than either side's times do (BENCHMARKS.md).
#
#   benches/reference/rounds.sh [--rounds N] [--threads N]    (defaults 5 and 2)
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/../.." && pwd)"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-/var/tmp/motion-studio-target}"
VENV="${TORCH_VENV:-$CARGO_TARGET_DIR/torch-venv}"
ROUNDS=5
THREADS=2
while [ $# -gt 0 ]; do
    case "$1" in
        --rounds) ROUNDS="$2"; shift 2 ;;
        --threads) THREADS="$2"; shift 2 ;;
        *) echo "rounds.sh: unknown option $1" >&2; exit 2 ;;
    esac
done

TORCH_VENV="$VENV" bash "$HERE/setup.sh"
# The bench binary, built once (cargo prints its path as the last executable).
BENCH="$(cd "$REPO" && cargo bench -p motion-studio --bench model --no-run --message-format=json 2>/dev/null \
    | "$VENV/bin/python" -c 'import json, sys
exe = [m["executable"] for m in map(json.loads, sys.stdin) if m.get("executable")]
print(exe[-1])')"

OUT="$(mktemp -d)"
trap 'rm -rf "$OUT"' EXIT
for round in $(seq 1 "$ROUNDS"); do
    echo "rounds.sh: round $round of $ROUNDS" >&2
    (cd "$REPO" && RAYON_NUM_THREADS="$THREADS" "$BENCH" --bench --noplot \
        --measurement-time 15 --warm-up-time 2 \
        '^(stage2/stage2_iteration_b32_t32|stage2/stage2_iteration_b32_shipped_hdm05|sample_64_frames_b1|sample_64_frames_at_30fps_b1)$') \
        > "$OUT/rust$round.txt"
    # Only the headline (torch.nn.LSTM) enters the table: the fused cell is left out.
    "$VENV/bin/python" "$HERE/bench.py" --threads "$THREADS" --iters 30 --lstm torch \
        2>/dev/null > "$OUT/torch$round.json"
done

"$VENV/bin/python" - "$OUT" "$ROUNDS" <<'PY'
import json, os, re, statistics, sys

out, rounds = sys.argv[1], int(sys.argv[2])
unit = {"ns": 1e-9, "µs": 1e-6, "us": 1e-6, "ms": 1e-3, "s": 1.0}

def criterion_medians(text):
    """name -> the middle of criterion's [low estimate high] time, in seconds."""
    found, name = {}, None
    for line in text.splitlines():
        m = re.match(r"^(\S+)\s+time:\s+\[(.*)\]", line) or re.match(r"^\s+time:\s+\[(.*)\]", line)
        if not m:
            # A long name stands on its own line above its "time:" line.
            if re.fullmatch(r"\S+", line.strip() or " ") and not line.startswith("Benchmarking"):
                name = line.strip()
            continue
        if len(m.groups()) == 2:
            name, values = m.group(1), m.group(2)
        else:
            values = m.group(1)
        parts = values.split()
        found[name] = float(parts[2]) * unit[parts[3]]
    return found

items = [
    ("stage-2 iteration b32 T32", "stage2/stage2_iteration_b32_t32", "stage2_iteration_s"),
    ("sample 64 frames b1", "sample_64_frames_b1", "sample_64_b1_s"),
    # The shipped model: Rust on HDM05's clips, PyTorch on synthetic ones of its shape.
    ("stage-2 shipped b32 (rollout 96)", "stage2/stage2_iteration_b32_shipped_hdm05",
     "stage2_shipped_s"),
    ("sample 64 at 30 fps b1", "sample_64_frames_at_30fps_b1", "sample_64_at_30fps_b1_s"),
]
ratios = {label: [] for label, _, _ in items}
missing = set()
print(f"{'round':<7}{'item':<34}{'Rust (s)':>12}{'PyTorch (s)':>14}{'Rust/PyTorch':>14}  load")
for r in range(1, rounds + 1):
    rust = criterion_medians(open(os.path.join(out, f"rust{r}.txt")).read())
    torch_res = json.load(open(os.path.join(out, f"torch{r}.json")))
    for label, rust_name, key in items:
        if rust_name not in rust or key not in torch_res:
            missing.add((label, rust_name if rust_name not in rust else key))
            continue
        ours, theirs = rust[rust_name], torch_res[key]
        ratios[label].append(ours / theirs)
        print(f"{r:<7}{label:<34}{ours:>12.4g}{theirs:>14.4g}{ours / theirs:>14.2f}"
              f"  {torch_res['loadavg_1m_at_end']:.2f}")
for label, rs in ratios.items():
    if rs:
        print(f"median Rust/PyTorch, {label}: {statistics.median(rs):.2f} "
              f"(rounds {min(rs):.2f}-{max(rs):.2f})")
for label, what in sorted(missing):
    print(f"not measured, {label}: no {what}")
PY
