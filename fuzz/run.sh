#!/usr/bin/env bash
# Fuzzes the motion-formats readers with cargo-fuzz (libFuzzer), one target at a time.
#
#   fuzz/run.sh [SECONDS] [TARGET...]      default: 600 s each for bvh, asf and amc
#
# Seeds: a handful of the real files in ../shared/data (or $MOTION_STUDIO_DATA),
# cut short, are copied into fuzz/corpus/<target>/ at run time; that folder is
# git-ignored, because the data sets' licences keep their files out of the
# repository. Crashes, timeouts and out-of-memory inputs land in
# fuzz/artifacts/<target>/; minimise one with
#   cargo +nightly fuzz tmin --target-dir "$CARGO_TARGET_DIR" <target> <artifact>
# and keep it as a test in crates/motion-formats/tests/fuzz-regressions/.
#
# Needs a nightly toolchain and cargo-fuzz (`cargo install cargo-fuzz`).
set -euo pipefail
cd "$(dirname "$0")"

SECS="${1:-600}"
shift || true
TARGETS=("$@")
[ ${#TARGETS[@]} -gt 0 ] || TARGETS=(bvh asf amc)

export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-/var/tmp/motion-fuzz-target}"
DATA="${MOTION_STUDIO_DATA:-../../shared/data}"
FIXTURES=../tests/fixtures
# A header claiming 10^9 frames or a channel count that allocates before the data is
# there trips the memory limits (-malloc_limit_mb defaults to -rss_limit_mb and
# catches one huge allocation); a hang or a quadratic blow-up trips -timeout.
FLAGS=(-rss_limit_mb=2048 -timeout=10 -max_len=32768 -print_final_stats=1)

if ! cargo +nightly fuzz --version >/dev/null 2>&1; then
  echo "cargo-fuzz is missing: cargo install cargo-fuzz" >&2
  exit 1
fi
if [ ! -d "$DATA/bandai2" ] || [ ! -d "$DATA/hdm05" ]; then
  echo "no data in $DATA (set MOTION_STUDIO_DATA); seeding from the repo's fixtures only" >&2
fi

# BVH seeds: the hierarchy and first 3 frames of a few Bandai clips (with `Frames:`
# set to match, so they parse), and the first 12 KB of one as a truncated file.
seed_bvh() {
  local dir=corpus/bvh n=0
  mkdir -p "$dir"
  cp "$FIXTURES/tiny.bvh" "$dir/fixture-tiny.bvh"
  for f in "$DATA"/bandai2/dataset-2_{walk_normal_001,run_active_002,wave-left-hand_elderly_003}.bvh; do
    [ -f "$f" ] || continue
    n=$((n + 1))
    awk 'BEGIN { data = -1 }
         /^Frames:/ { print "Frames: 3"; next }
         /^Frame Time:/ { print; data = 0; next }
         data >= 0 { if (++data > 3) exit }
         { print }' "$f" >"$dir/seed-$n.bvh"
  done
  for f in "$DATA"/bandai2/dataset-2_walk_normal_001.bvh; do
    [ -f "$f" ] && head -c 12288 "$f" >"$dir/seed-truncated.bvh"
  done
  return 0
}

# ASF seeds: two HDM05 skeletons whole (7 KB each), the repo's test skeleton and the
# AMC target's hand-written one.
seed_asf() {
  local dir=corpus/asf
  mkdir -p "$dir"
  cp "$FIXTURES/tiny.asf" "$dir/fixture-tiny.asf"
  cp skeletons/acclaim31.asf "$dir/acclaim31.asf"
  for actor in bd tr; do
    local f="$DATA/hdm05/skeletons/HDM_$actor.asf"
    [ -f "$f" ] && cp "$f" "$dir/HDM_$actor.asf"
  done
  return 0
}

# AMC seeds (read against skeletons/acclaim31.asf, which has the HDM05 bone names):
# the header and first 3 frames of a few clips, and the first 8 KB of one.
seed_amc() {
  local dir=corpus/amc n=0
  mkdir -p "$dir"
  cp "$FIXTURES/tiny.amc" "$dir/fixture-tiny.amc"
  for f in $(find "$DATA/hdm05/train" -name '*.amc' 2>/dev/null | sort | awk 'NR % 60 == 1'); do
    n=$((n + 1))
    awk '/^[0-9]+[ \t\r]*$/ && $1 + 0 > 3 { exit } { print }' "$f" >"$dir/seed-$n.amc"
  done
  local first
  first=$(find "$DATA/hdm05/test" -name '*.amc' 2>/dev/null | sort | awk 'NR == 1')
  [ -n "$first" ] && head -c 8192 "$first" >"$dir/seed-truncated.amc"
  return 0
}

mkdir -p logs
declare -A RESULT
for target in "${TARGETS[@]}"; do
  case "$target" in
    bvh) seed_bvh ;;
    asf) seed_asf ;;
    amc) seed_amc ;;
    *) echo "unknown target $target (bvh, asf, amc)" >&2; exit 2 ;;
  esac
  mkdir -p "artifacts/$target"
  echo "== $target: ${SECS}s, $(ls "corpus/$target" | wc -l) inputs in corpus/$target"
  # The full log goes to logs/<target>.log; the terminal skips the NEW/REDUCE
  # lines and the recommended dictionary.
  set +e
  cargo +nightly fuzz run --target-dir "$CARGO_TARGET_DIR" "$target" "corpus/$target" -- \
    "${FLAGS[@]}" -max_total_time="$SECS" -dict="dicts/$target.dict" \
    -artifact_prefix="artifacts/$target/" 2>&1 | tee "logs/$target.log" | grep -v $'^#[0-9]*\t\\(NEW\\|REDUCE\\)\\|^"'
  status=${PIPESTATUS[0]}
  set -e
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "logs/$target.log" | grep -o '[0-9]*$' | tail -1)
  RESULT[$target]="exit $status, ${execs:-?} executions"
done

echo
echo "== summary (${SECS}s per target; logs in fuzz/logs/, findings in fuzz/artifacts/)"
failed=0
for target in "${TARGETS[@]}"; do
  echo "$target: ${RESULT[$target]}"
  [[ ${RESULT[$target]} == "exit 0,"* ]] || failed=1
done
exit $failed
