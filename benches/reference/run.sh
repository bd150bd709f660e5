#!/usr/bin/env bash
# Rust (criterion, benches/model.rs of the motion-studio package) against the PyTorch reference (bench.py) on the
# CPU, same thread count, in one run; prints a table of medians and the ratio.
#
#   benches/reference/run.sh [--threads N] [--no-cargo] [bench.py options...]
#
# --threads N  threads on both sides: RAYON_NUM_THREADS for Rust, torch.set_num_threads
#              for PyTorch (default 2, this machine's cores).
# --no-cargo   skip `cargo bench` and read the last criterion estimates.
# Anything else goes to bench.py (for example --lstm torch or --iters 10).
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/../.." && pwd)"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-/var/tmp/motion-studio-target}"
VENV="${TORCH_VENV:-$CARGO_TARGET_DIR/torch-venv}"
THREADS=2
RUN_CARGO=1
PY_ARGS=()
while [ $# -gt 0 ]; do
    case "$1" in
        --threads) THREADS="$2"; shift 2 ;;
        --threads=*) THREADS="${1#*=}"; shift ;;
        --no-cargo) RUN_CARGO=0; shift ;;
        *) PY_ARGS+=("$1"); shift ;;
    esac
done

TORCH_VENV="$VENV" bash "$HERE/setup.sh"

if [ "$RUN_CARGO" = 1 ]; then
    echo "run.sh: cargo bench --bench model (RAYON_NUM_THREADS=$THREADS, target $CARGO_TARGET_DIR)" >&2
    (cd "$REPO" && RAYON_NUM_THREADS="$THREADS" cargo bench -p motion-studio --bench model -- --noplot) >&2
fi

echo "run.sh: bench.py --threads $THREADS ${PY_ARGS[*]:-}" >&2
TORCH_JSON="$(mktemp)"
trap 'rm -f "$TORCH_JSON"' EXIT
"$VENV/bin/python" "$HERE/bench.py" --threads "$THREADS" ${PY_ARGS[@]+"${PY_ARGS[@]}"} > "$TORCH_JSON"

CRITERION_DIR="${CRITERION_HOME:-$CARGO_TARGET_DIR/criterion}" \
"$VENV/bin/python" - "$TORCH_JSON" <<'PY'
import json, os, sys

torch_res = json.load(open(sys.argv[1]))
crit = os.environ["CRITERION_DIR"]

def rust_median_s(*parts):
    path = os.path.join(crit, *parts, "new", "estimates.json")
    try:
        with open(path) as f:
            return json.load(f)["median"]["point_estimate"] / 1e9, path
    except FileNotFoundError:
        return None, path

rows = [
    ("stage-2 iteration b32 T32", ("stage2", "stage2_iteration_b32_t32"), "stage2_iteration_s"),
    ("sample 64 frames b1", ("sample_64_frames_b1",), "sample_64_b1_s"),
    ("stage-2 shipped b32", ("stage2", "stage2_iteration_b32_shipped_hdm05"), "stage2_shipped_s"),
    ("sample 64 at 30 fps b1", ("sample_64_frames_at_30fps_b1",), "sample_64_at_30fps_b1_s"),
]
rows = [row for row in rows if row[2] in torch_res]  # the items bench.py ran (--items)
head = torch_res["headline_lstm"]
others = [k for k in torch_res["by_lstm"] if k != head]
print(f"threads {torch_res['threads']}, torch {torch_res['torch_version']}, "
      f"headline LSTM: {head}; load average {torch_res['loadavg_1m_at_end']:.2f}")
hdr = f"{'item':<28}{'Rust (s)':>12}{'PyTorch (s)':>14}{'Rust/PyTorch':>14}"
for o in others:
    hdr += f"{'PyTorch ' + o + ' (s)':>22}"
print(hdr)
for name, parts, key in rows:
    rust, path = rust_median_s(*parts)
    torch_s = torch_res[key]
    line = f"{name:<28}"
    line += f"{rust:>12.4g}" if rust is not None else f"{'n/a':>12}"
    line += f"{torch_s:>14.4g}"
    line += f"{rust / torch_s:>14.2f}" if rust is not None else f"{'n/a':>14}"
    for o in others:
        line += f"{torch_res['by_lstm'][o][key]:>22.4g}"
    print(line)
    if rust is None:
        print(f"  (no criterion estimate at {path})")
print(f"generation FLOPs (64 frames, matmuls): {torch_res['generation_64_flops']['matmul_total']:,}")
PY
