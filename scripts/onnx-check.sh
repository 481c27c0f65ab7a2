#!/usr/bin/env bash
# Exports the shipped navigation student as ONNX (`ramm export onnx`) and runs it in ONNX
# Runtime from PyPI, step after step against ramm-core's own outputs (scripts/onnx-check.py).
# ONNX Runtime and numpy go into the git-ignored venv <repo>/.venv-ort.
#
# Usage: scripts/onnx-check.sh [--bench N]   (--bench: also time one ONNX Runtime step)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv-ort"
ORT_VERSION="1.31.1"
NUMPY_VERSION="2.3.5"
PY="${PYTHON:-python3}"
OUT="$ROOT/target/onnx"

log() { printf 'onnx-check: %s\n' "$*" >&2; }
if [ ! -x "$VENV/bin/python" ]; then
    log "creating $VENV"
    "$PY" -m venv "$VENV"
fi
if ! "$VENV/bin/python" -c "import onnxruntime, numpy; assert onnxruntime.__version__ == '$ORT_VERSION'" 2>/dev/null; then
    log "installing onnxruntime $ORT_VERSION and numpy $NUMPY_VERSION"
    "$VENV/bin/pip" install --quiet --disable-pip-version-check \
        "onnxruntime==$ORT_VERSION" "numpy==$NUMPY_VERSION"
fi
cd "$ROOT"
cargo build --release -q -p ramm
target/release/ramm export onnx --weights weights/blobs/nav-student-cpu.rmw --out "$OUT" --force
"$VENV/bin/python" scripts/onnx-check.py "$OUT/nav-student-cpu.onnx" "$OUT/nav-student-cpu.onnx-check.json" "$@"
log "PASS"
