#!/usr/bin/env bash
# A validation split of a data set that reads none of its test clips. For a split-folder
# data set (HDM05's layout): every 5th clip of each class of train/ (in name order, so every actor
# contributes) becomes the new test/; the rest the new train/. Symlinks only; the
# skeletons/ folder is linked beside them so the AMC files find their ASF.
#
#   scripts/validation-split.sh ../shared/data/hdm05 runs/hdm05-validation [EVERY]
#   scripts/validation-split.sh ../shared/data/bandai2 runs/bandai2-validation
#
# Then train and `eval --data` on the output as on any data set folder. Used to choose
# the shipped model's stage-2 length (assets/README.md) and most of the settings in docs/EXPERIMENTS.md.
set -euo pipefail
export LC_ALL=C # name order by bytes, whatever the locale
SRC="$(cd "$1" && pwd)"
OUT="$2"
EVERY="${3:-5}"
[ -e "$OUT" ] && { echo "$OUT: already exists; remove it first" >&2; exit 2; }
if [ ! -d "$SRC/train" ]; then
    # Bandai's layout: one folder, the take in each name (`..._005.bvh`), take 005 the
    # test split. Every take but 005 is linked; train on the output with
    # `[data] test_take = "004"` and take 004 is the validation split.
    ls "$SRC"/*_005.bvh >/dev/null 2>&1 || { echo "$SRC: neither train/<class>/ folders nor *_005.bvh takes" >&2; exit 2; }
    mkdir -p "$OUT"
    for f in "$SRC"/*.bvh; do
        case "$f" in *_005.bvh) ;; *) ln -s "$f" "$OUT/" ;; esac
    done
    echo "$OUT: $(find "$OUT" -type l | wc -l) clips of takes 001-004; set [data] test_take = \"004\""
    exit 0
fi
mkdir -p "$OUT"
[ -d "$SRC/skeletons" ] && ln -s "$SRC/skeletons" "$OUT/skeletons"
for class_dir in "$SRC"/train/*/; do
    class="$(basename "$class_dir")"
    mkdir -p "$OUT/train/$class" "$OUT/test/$class"
    i=0
    for f in "$class_dir"*; do
        [ -f "$f" ] || continue
        if [ $((i % EVERY)) -eq $((EVERY - 1)) ]; then
            ln -s "$f" "$OUT/test/$class/"
        else
            ln -s "$f" "$OUT/train/$class/"
        fi
        i=$((i + 1))
    done
done
echo "$OUT: $(find "$OUT/train" -type l | wc -l) train and $(find "$OUT/test" -type l | wc -l) validation clips"
