#!/usr/bin/env bash
# Install libtorch for ramm-train's `torch` feature (the `ramm` program's `train`), from PyPI only:
# the CPU subset of the pinned torch wheel into the git-ignored venv <repo>/.venv-torch.
#
#   torch 2.15.0 is the libtorch that tch 0.27.0 is pinned to; bump both together
#   (sim-host/Cargo.toml). The CUDA wheel's libtorch_cpu.so links libcudart and libcupti, which
#   come from two small wheels; libtorch_cuda.so is not needed on a CPU and is deleted.
#
# Idempotent. Prints the LIBTORCH path on its last line; scripts/torch-env.sh exports it.
# Usage: scripts/setup-torch.sh
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv-torch"
TORCH_VERSION="2.15.0"
CUDA_RT_VERSION="13.2.86"
PY="${PYTHON:-python3}"

log() { printf 'setup-torch: %s\n' "$*" >&2; }

if [ ! -x "$VENV/bin/python" ]; then
    log "creating $VENV"
    "$PY" -m venv "$VENV"
fi
SITE="$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
LIBTORCH="$SITE/torch"
have="$(sed -n 's/^Version: //p' "$SITE"/torch-*.dist-info/METADATA 2>/dev/null | head -n1 || true)"
if [ "$have" != "$TORCH_VERSION" ] || [ ! -f "$LIBTORCH/lib/libtorch_cpu.so" ]; then
    log "installing torch $TORCH_VERSION (CPU subset, about 555 MB)"
    "$VENV/bin/pip" install --quiet --disable-pip-version-check --no-deps \
        "torch==$TORCH_VERSION" \
        "nvidia-cuda-runtime==$CUDA_RT_VERSION" \
        "nvidia-cuda-cupti==$CUDA_RT_VERSION"
fi
rm -f "$LIBTORCH/lib/libtorch_cuda.so"
log "libtorch $TORCH_VERSION ready"
printf '%s\n' "$LIBTORCH"
