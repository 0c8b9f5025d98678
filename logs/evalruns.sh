#!/bin/bash
# usage: evalruns.sh DEMOS RUN... : held-out success (500) and trajectory MSE vs DEMOS (500)
demos=$1; shift
for r in "$@"; do
  mkdir -p $r/eval
  [ -f $r/eval/heldout-500.json ] || OMP_NUM_THREADS=1 .venv/bin/dgail eval $r --episodes 500 --json $r/eval/heldout-500.json > /dev/null
  ls $r/eval/mse-*-n500.json >/dev/null 2>&1 || OMP_NUM_THREADS=1 .venv/bin/dgail eval $r --demos $demos --mse --episodes 500 > /dev/null
  echo "$r done"
done
