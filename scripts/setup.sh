#!/usr/bin/env bash
# Create .venv with everything dgail needs (idempotent: re-running only checks).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null || PY=python3
if [ ! -x .venv/bin/python ]; then
    "$PY" -m venv .venv
    .venv/bin/python -m pip install -q --upgrade pip
fi
# pip with its "WARNING: Location" lines filtered out, keeping pip's exit status: a failed
# install fails this script (grep finding no line to print is not a failure)
pip_install() {
    .venv/bin/python -m pip install -q "$@" 2>&1 | { grep -v "^WARNING: Location" || true; }
}
# torch first and pinned: 2.13.0 is the CPU build on this project's machines; an unpinned torch
# would pull several GB of CUDA wheels.
pip_install "torch==2.13.0"
pip_install -e ".[test,sweep,minari]"
.venv/bin/python -c "import dgail, torch, mujoco, gymnasium_robotics; print('dgail', dgail.__version__, '| torch', torch.__version__, '| mujoco', mujoco.__version__)"
