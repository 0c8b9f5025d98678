#!/usr/bin/env bash
# Run HERE, before bench/gpu_check.sh travels to a machine with a GPU: that machine has PyTorch,
# h5py, typer, rich, safetensors, matplotlib and pyarrow but not MuJoCo, gymnasium(-robotics) or
# Stable-Baselines3, and reaches no package index. This downloads their wheels for its Python
# (3.12, x86-64) into .whl/ (git-ignored; carry it: ~50 MB of the 64 MB that may travel).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-.venv/bin/python}
mkdir -p .whl
"$PY" -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
    --platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64 \
    --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64 -d .whl \
    "mujoco==3.11.0" "gymnasium-robotics==1.4.2" "gymnasium==1.4.0" "stable-baselines3==2.9.2" \
    glfw pyopengl farama-notifications cloudpickle pettingzoo
du -sh .whl
