#!/usr/bin/env bash
# Creates the PyTorch virtual environment the reference bench runs in, outside the
# repository's tracked files: ${CARGO_TARGET_DIR:-/var/tmp/motion-studio-target}/torch-venv.
# Idempotent: a venv that already imports torch is left as it is.
#
# Plain `pip install torch` (STACK.md): it brings the CUDA libraries (~3 GB) even for
# CPU use, and `--no-deps` leaves a torch that fails to import (it preloads libcublasLt).
set -euo pipefail

TARGET_DIR="${CARGO_TARGET_DIR:-/var/tmp/motion-studio-target}"
VENV="${TORCH_VENV:-$TARGET_DIR/torch-venv}"
PYTHON="${PYTHON:-python3}"

if [ -x "$VENV/bin/python" ] && "$VENV/bin/python" -c 'import torch, numpy' 2>/dev/null; then
    echo "setup.sh: torch $("$VENV/bin/python" -c 'import torch; print(torch.__version__)') already in $VENV" >&2
    exit 0
fi

mkdir -p "$TARGET_DIR"
if [ ! -x "$VENV/bin/python" ]; then
    "$PYTHON" -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install --upgrade pip >&2
# numpy only silences torch's "Failed to initialize NumPy" warning; nothing here uses it.
"$VENV/bin/python" -m pip install torch numpy >&2
"$VENV/bin/python" -c 'import torch; print("setup.sh: torch", torch.__version__, "in", "'"$VENV"'")' >&2
