#!/usr/bin/env bash
# A second venv, .venv-lerobot, with dgail and the official lerobot package. lerobot pins
# torch<2.11, so it gets its own torch build (about 8 GB, ~5 min the first time); the main .venv
# keeps the small CPU torch.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null || PY=python3
if [ ! -x .venv-lerobot/bin/python ]; then
    "$PY" -m venv .venv-lerobot
    .venv-lerobot/bin/python -m pip install -q --upgrade pip
fi
.venv-lerobot/bin/python -m pip install -q -e ".[lerobot,test]" 2>&1 | grep -v "^WARNING: Location" || true
.venv-lerobot/bin/python -c "import lerobot, dgail; print('lerobot', lerobot.__version__)"
