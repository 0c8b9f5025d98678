#!/usr/bin/env bash
# The paper's open readings (docs/RESULTS.md, "The paper's open readings"): each named run is
# `dgail train --preset paper` with one reading changed (or a few-demonstration run at dgail's
# defaults), 40 epochs (100 for the `preset100` runs), float32, then its last checkpoint on 500
# held-out tasks. Every step skips
# what is done and resumes what was interrupted, so rerunning the same command continues.
#
#   bash experiments/paper-readings/paper_readings.sh ROOT NAME [NAME ...]  # the runs, in turn
#   bash experiments/paper-readings/paper_readings.sh ROOT --list           # names, options
#
# ROOT/demos/ holds the demonstrations (recorded on first use), ROOT/runs/<NAME>/ the runs.
# EXTRA="--compile" adds options to a new run (config.json records them; a resume reuses them).
# Two invocations with different names use the two cores of a 2-core machine.
set -euo pipefail
root=${1:?usage: paper_readings.sh ROOT NAME [NAME ...] | --list}
shift
dgail=${DGAIL:-dgail}
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}

# the options every run starts from: the preset, or dgail's own defaults for its demonstrations
declare -A base=(
  [preset]="--method dgail --preset paper --epochs 40 --seed 0 --workers 0 --matmul-dtype float32 --snapshot-every 10"
  [preset100]="--method dgail --preset paper --epochs 100 --workers 0 --matmul-dtype float32 --snapshot-every 10"
  [defaults]="--method dgail --epochs 40 --workers 0"
)
# name -> "demos file | base | options"
declare -A runs=(
  [dgail-push-paper-fp32-s0]="push-clean-n1000-s0.h5 | preset | --env push"
  [dgail-push-paper-logeps1e-8-s0]="push-clean-n1000-s0.h5 | preset | --env push --log-eps 1e-8"
  [dgail-push-paper-demostates-s0]="push-clean-n1000-s0.h5 | preset | --env push --disc-gen-action demo-states"
  [dgail-push-paper-minibatch-cycle-s0]="push-clean-n1000-s0.h5 | preset | --env push --minibatch-per cycle"
  [dgail-push-paper-relative-demos10k-logeps1e-8-s0]="push-clean-n10000-s0.h5 | preset | --env push --input-frame relative --num-demos 10000 --log-eps 1e-8"
  [dgail-push-paper-relative-demos10k-logit-s0]="push-clean-n10000-s0.h5 | preset | --env push --input-frame relative --num-demos 10000 --reward-form logit"
  [dgail-push-paper-relative-demos10k-pretrain10k-s0]="push-clean-n10000-s0.h5 | preset | --env push --input-frame relative --num-demos 10000 --pretrain-steps 10000"
  [dgail-pick-and-place-paper-clip10-s0]="pnp-clean-n1000-s0.h5 | preset | --env pick-and-place --norm-clip 10"
  [dgail-pick-and-place-paper-clip10-logeps1e-8-s0]="pnp-clean-n1000-s0.h5 | preset | --env pick-and-place --norm-clip 10 --log-eps 1e-8"
  [dgail-push-paper-clip10-logeps1e-8-s0]="push-clean-n1000-s0.h5 | preset100 | --env push --seed 0 --norm-clip 10 --log-eps 1e-8"
  [dgail-push-paper-relative-demos10k-clip10-logeps1e-8-s0]="push-clean-n10000-s0.h5 | preset100 | --env push --seed 0 --input-frame relative --num-demos 10000 --norm-clip 10 --log-eps 1e-8"
  [dgail-push-paper-relative-demos10k-logeps1e-8-s1]="push-clean-n10000-s0.h5 | preset100 | --env push --seed 1 --input-frame relative --num-demos 10000 --log-eps 1e-8"
  [dgail-pick-and-place-paper-relative-demos10k-logeps1e-8-s0]="pnp-clean-n10000-s0.h5 | preset100 | --env pick-and-place --seed 0 --input-frame relative --num-demos 10000 --log-eps 1e-8"
  [dgail-pick-and-place-paper-relative-demos10k-logeps1e-8-s1]="pnp-clean-n10000-s0.h5 | preset100 | --env pick-and-place --seed 1 --input-frame relative --num-demos 10000 --log-eps 1e-8"
  [dgail-push-paper-relative-demos10k-logit-disclr2e-4-s0]="push-clean-n10000-s0.h5 | preset100 | --env push --seed 0 --input-frame relative --num-demos 10000 --reward-form logit --disc-lr 2e-4"
  [dgail-push-paper-relative-demos10k-logit-logeps1e-8-s0]="push-clean-n10000-s0.h5 | preset100 | --env push --seed 0 --input-frame relative --num-demos 10000 --reward-form logit --log-eps 1e-8"
  [dgail-push-paper-relative-demos10k-logit-rclip5-s0]="push-clean-n10000-s0.h5 | preset100 | --env push --seed 0 --input-frame relative --num-demos 10000 --reward-form logit --reward-clip 5"
  [dgail-push-paper-relative-demos10k-logit-actordemos-s0]="push-clean-n10000-s0.h5 | preset100 | --env push --seed 0 --input-frame relative --num-demos 10000 --reward-form logit --actor-on-demos"
  [dgail-push-paper-relative-demos10k-logit-noise0.1-s0]="push-clean-n10000-s0.h5 | preset100 | --env push --seed 0 --input-frame relative --num-demos 10000 --reward-form logit --noise 0.1"
  [dgail-push-paper-relative-demos10k-logit-targetepisode-s0]="push-clean-n10000-s0.h5 | preset100 | --env push --seed 0 --input-frame relative --num-demos 10000 --reward-form logit --target-updates episode"
  [dgail-push-paper-relative-demos10k-logit-updates120-s0]="push-clean-n10000-s0.h5 | preset100 | --env push --seed 0 --input-frame relative --num-demos 10000 --reward-form logit --updates 120"
  [dgail-push-paper-relative-demos10k-logit-noise0.1-s1]="push-clean-n10000-s0.h5 | preset100 | --env push --seed 1 --input-frame relative --num-demos 10000 --reward-form logit --noise 0.1"
  [dgail-pick-and-place-paper-relative-demos10k-logit-noise0.1-s0]="pnp-clean-n10000-s0.h5 | preset100 | --env pick-and-place --seed 0 --input-frame relative --num-demos 10000 --reward-form logit --noise 0.1"
  [dgail-pick-and-place-paper-relative-demos10k-logit-noise0.1-s1]="pnp-clean-n10000-s0.h5 | preset100 | --env pick-and-place --seed 1 --input-frame relative --num-demos 10000 --reward-form logit --noise 0.1"
  [dgail-push-paper-relative-demos10k-logit-s1]="push-clean-n10000-s0.h5 | preset100 | --env push --seed 1 --input-frame relative --num-demos 10000 --reward-form logit"
  [dgail-pick-and-place-paper-relative-demos10k-logit-s0]="pnp-clean-n10000-s0.h5 | preset100 | --env pick-and-place --seed 0 --input-frame relative --num-demos 10000 --reward-form logit"
  [dgail-pick-and-place-paper-relative-demos10k-logit-s1]="pnp-clean-n10000-s0.h5 | preset100 | --env pick-and-place --seed 1 --input-frame relative --num-demos 10000 --reward-form logit"
  [dgail-pick-and-place-paper-clip10-logeps1e-8-s1]="pnp-clean-n1000-s0.h5 | preset100 | --env pick-and-place --seed 1 --norm-clip 10 --log-eps 1e-8"
  [dgail-push-n25-logeps1e-8-s0]="push-clean-n1000-s0.h5 | defaults | --env push --num-demos 25 --seed 0 --log-eps 1e-8"
  [dgail-push-n25-logeps1e-8-s1]="push-clean-n1000-s0.h5 | defaults | --env push --num-demos 25 --seed 1 --log-eps 1e-8"
)

if [ "${1:-}" = "--list" ]; then
  for name in "${!runs[@]}"; do echo "$name: ${runs[$name]}"; done | sort
  exit 0
fi
for name in "$@"; do
  [ -n "${runs[$name]:-}" ] || { echo "unknown run '$name' (--list shows the names)" >&2; exit 2; }
done

mkdir -p "$root/demos" "$root/runs"
cd "$root"
record() {  # demos/FILE: recorded once (a .parts directory resumes)
  local file=$1 env n
  [ -f "demos/$file" ] && return
  case $file in
    push-*) env=push ;;
    pnp-*) env=pick-and-place ;;
  esac
  n=${file##*-n}; n=${n%%-*}
  $dgail demos record --env "$env" --n "$n" --seed 0 --out "demos/$file"
}

for name in "$@"; do
  IFS='|' read -r file start rest <<< "${runs[$name]}"
  file=${file// /}
  read -ra options <<< "${base[${start// /}]} $rest ${EXTRA:-}"
  record "$file"
  run=runs/$name
  if [ -f "$run/config.json" ]; then
    $dgail train --resume "$run"
  else
    $dgail train "${options[@]}" --demos "demos/$file" --run-dir "$run"
  fi
  [ -f "$run/eval/heldout-last-n500-s0.json" ] || $dgail eval "$run" --checkpoint last --episodes 500
done
