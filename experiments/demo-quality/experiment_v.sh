#!/usr/bin/env bash
# Experiment V: what imperfect demonstrations do to bc, dgail and ddpgfd (push, 100 demonstrations
# of each kind, seeds 0-1, each method at its `dgail train` defaults, the last checkpoint on 500
# held-out tasks). Every step skips what is done and resumes what was interrupted, so rerunning
# the same command continues the experiment.
#
#   bash experiments/demo-quality/experiment_v.sh ROOT [JOBS_AT_ONCE]
#
# ROOT/demos/   expert.h5      the builtin expert
#               noise0.3.h5    the same with Gaussian action noise 0.3
#               weak-all.h5    a weaker expert (a checkpoint of `dgail expert train` at 50-70 %
#                              monitor success), failures kept
#               weak-success.h5  the same recording, successful episodes only
#               keyboard.h5    the keyboard-style demonstrator (the teleop page's controls)
#               keyboard-success.h5  its successful episodes only (of 150 recorded)
# ROOT/weak-expert/            the expert training the weaker expert comes from
# ROOT/runs/<kind>/<method>/push/n100-s<seed>/   one `dgail train` run each (dgail sweep layout)
set -euo pipefail
root=${1:?usage: experiment_v.sh ROOT [JOBS_AT_ONCE]}
parallel=${2:-2}
dgail=${DGAIL:-dgail}
mkdir -p "$root/demos"
cd "$root"

record() {  # record OUT ARGS...: skip a finished file (a .parts directory resumes)
  local out=$1; shift
  [ -f "$out" ] || $dgail demos record --env push --seed 0 --out "$out" "$@"
}
record demos/expert.h5 --n 100
record demos/noise0.3.h5 --n 100 --noise 0.3
record demos/keyboard.h5 --n 100 --expert keyboard
record demos/keyboard-n150.h5 --n 150 --expert keyboard
[ -f demos/keyboard-success.h5 ] || $dgail demos filter demos/keyboard-n150.h5 --success-only \
  --out demos/keyboard-success.h5

# the weaker expert: an expert training with every epoch's policy kept, stopped once its monitor
# EWMA passes 0.5 (by then its raw success has passed 0.7); the first snapshot whose monitor success
# is in [0.5, 0.7] (metrics.csv row r -> checkpoints/epoch-r.safetensors)
pick_weak() {
  python3 - <<'EOF'
import csv, os
path = "weak-expert/metrics.csv"
rows = list(csv.DictReader(open(path))) if os.path.exists(path) else []
pick = [i for i, r in enumerate(rows) if 0.5 <= float(r["eval/success_rate"]) <= 0.7]
if pick:
    print(f"weak-expert/checkpoints/epoch-{pick[0]:04d}.safetensors")
EOF
}
weak=$(pick_weak)
if [ -z "$weak" ]; then
  if [ -d weak-expert ]; then
    $dgail expert train --resume weak-expert
  else
    $dgail expert train --env push --epochs 75 --snapshot-every 1 --seed 0 \
      --until-success 0.5 --patience 1 --workers 0 --run-dir weak-expert
  fi
  weak=$(pick_weak)
fi
[ -n "$weak" ] || { echo "no epoch of weak-expert/ has a monitor success in [0.5, 0.7]" >&2; exit 1; }
echo "weaker expert: $weak"
record demos/weak-all.h5 --n 250 --expert "$weak"
[ -f demos/weak-success.h5 ] || $dgail demos filter demos/weak-all.h5 --success-only \
  --out demos/weak-success.h5

# bc (cheap) on every kind first, then dgail, then ddpgfd: a partial experiment has whole columns
kinds=(expert noise0.3 weak-all weak-success keyboard keyboard-success)
for method in bc dgail ddpgfd; do
  epochs=40; [ "$method" = bc ] && epochs=10
  for kind in "${kinds[@]}"; do
    $dgail sweep --methods "$method" --epochs "$epochs" --tasks push --seeds 0,1 --num-demos 100 \
      --demos "demos/$kind.h5" --heldout 500 --parallel "$parallel" --out "runs/$kind"
  done
done
