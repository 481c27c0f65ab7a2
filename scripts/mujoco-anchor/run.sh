#!/usr/bin/env bash
# The MuJoCo anchor of the pick scene: builds a venv at target/mujoco-venv (git-ignored, like
# everything under target/), installs requirements.txt and runs pick_scene.py, passing its
# arguments on (e.g. `scripts/mujoco-anchor/run.sh --repeats 5`; `--help` lists them).
#
# Usage: scripts/mujoco-anchor/run.sh [pick_scene.py options]
#        PYTHON=python3.12 scripts/mujoco-anchor/run.sh   (the interpreter the venv is made from)
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
VENV="$ROOT/target/mujoco-venv"
if [ ! -x "$VENV/bin/python" ]; then
    "${PYTHON:-python3}" -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check -r "$HERE/requirements.txt"
exec "$VENV/bin/python" "$HERE/pick_scene.py" "$@"
