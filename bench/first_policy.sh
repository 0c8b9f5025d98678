#!/usr/bin/env bash
# The README's main job timed as a newcomer meets it: a fresh clone of this repository's HEAD, an
# empty demonstration cache, `bash scripts/setup.sh && .venv/bin/dgail train`, then the run's last
# checkpoint on 500 held-out tasks. Run it on an idle machine (~5 min on 2 cores).
#
#   bash bench/first_policy.sh [WORKDIR]      # default /tmp/dgail-first-policy
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
work=${1:-/tmp/dgail-first-policy}
rm -rf "$work" && mkdir -p "$work"
git clone -q "$repo" "$work/clone" && cd "$work/clone" && git log --oneline -1
export DGAIL_CACHE="$work/cache"
t0=$(date +%s)
bash scripts/setup.sh
t1=$(date +%s); echo "setup: $((t1 - t0)) s"
.venv/bin/dgail train --run-dir runs/main
t2=$(date +%s); echo "dgail train: $((t2 - t1)) s; total $((t2 - t0)) s"
.venv/bin/dgail eval runs/main --checkpoint last --episodes 500
