#!/usr/bin/env bash
# The CUDA check (<= 8 min), for a machine with an NVIDIA GPU whose python3 holds a CUDA build of
# PyTorch: the tests that need CUDA, a 3-epoch dgail push run on CUDA and on the CPU side by side
# (same seed, same demonstrations), and bench/bench_core.py's update on both, with ratios. The
# log goes to $OUT/gpu-check.txt (or docs/results/bench/); commit it under docs/results/bench/.
#
#   bash bench/gpu_wheels.sh            # here first, where pip reaches PyPI: wheels into .whl/
#   bash bench/gpu_check.sh             # there (the device tool: carry .whl)
set -uo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
dest=${OUT:-docs/results/bench}
mkdir -p "$dest"
log="$dest/gpu-check.txt"
export PYTHONPATH=$PWD MUJOCO_GL=${MUJOCO_GL:-egl} OMP_NUM_THREADS=${OMP_NUM_THREADS:-4}
work=$(mktemp -d)
{
    if [ -d .whl ]; then "$PY" -m pip install -q --no-deps --no-index .whl/*.whl || exit 2; fi
    "$PY" - <<'PY'
import torch
assert torch.cuda.is_available(), "torch sees no CUDA device"
print("torch", torch.__version__, "|", torch.cuda.get_device_name(0), "| CPU cores",
      __import__("os").cpu_count())
PY
    echo "== tests that need CUDA"
    timeout 240 "$PY" -m pytest -q -p no:cacheprovider tests/test_device.py -rs
    echo "== demonstrations (1000, builtin expert)"
    timeout 120 "$PY" -m dgail demos record --env push --n 1000 --workers 4 --out "$work/push.h5" \
        > "$work/record.log" 2>&1 || { tail -5 "$work/record.log"; exit 1; }
    for device in cuda cpu; do
        echo "== dgail train, push, 3 epochs, --device $device"
        timeout 300 "$PY" -m dgail train --demos "$work/push.h5" --epochs 3 --seed 0 \
            --pretrain-steps 2000 --workers 4 --device "$device" --run-dir "$work/$device" \
            > "$work/$device.log" 2>&1 || { tail -20 "$work/$device.log"; }
    done
    "$PY" - "$work" <<'PY'
import csv, sys
from pathlib import Path
rows = {}
for device in ("cuda", "cpu"):
    path = Path(sys.argv[1]) / device / "metrics.csv"
    rows[device] = list(csv.DictReader(path.open())) if path.exists() else []
    for r in rows[device]:
        print(f"{device:5s} epoch {r['epoch']}: success {r['eval/success_rate']}, "
              f"wall {float(r['time/wall_s']):.1f} s")
if all(len(v) == 3 for v in rows.values()):
    per = {d: (float(v[-1]["time/wall_s"]) - float(v[0]["time/wall_s"])) / 2 for d, v in rows.items()}
    print(f"epochs 1-2, s per epoch: cuda {per['cuda']:.1f}, cpu {per['cpu']:.1f}: "
          f"cpu / cuda = {per['cpu'] / per['cuda']:.2f}x")
else:
    print("a run did not finish 3 epochs: see its log above")
PY
    echo "== bench_core update, cuda against cpu"
    timeout 180 "$PY" bench/bench_core.py --device cuda --sb3-steps 500 --cycles 1
} 2>&1 | tee "$log"
rm -rf "$work"
