#!/usr/bin/env bash
# The training update side by side: `ramm bench update` (Rust over libtorch) and the same update
# in PyTorch from Python (ppo_update.py), on the same machine, one after the other, with the
# same sizes and threads. PyTorch needs the full torch wheel (about 3 GB) in .venv-pytorch
# (git-ignored), which this script creates; ramm needs libtorch (scripts/torch-env.sh).
#
# Usage: scripts/pytorch-anchor/run.sh [--repeats N] [--threads T]
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
VENV="$ROOT/.venv-pytorch"
if [ ! -x "$VENV/bin/python" ] || ! "$VENV/bin/python" -c 'import torch' 2>/dev/null; then
    "${PYTHON:-python3}" -m venv "$VENV"
    "$VENV/bin/pip" install --quiet --disable-pip-version-check torch==2.15.0 numpy
fi
cd "$ROOT"
. scripts/torch-env.sh
cargo build --release --locked -p ramm --features train
for round in 1 2; do
    echo "--- round $round"
    target/release/ramm bench update "$@"
    "$VENV/bin/python" "$HERE/ppo_update.py" "$@"
done
