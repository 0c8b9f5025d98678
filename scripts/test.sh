#!/usr/bin/env bash
# The test command: the whole suite in .venv, then the LeRobot tests in .venv-lerobot
# (where they must run, not skip).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/python -m pytest -q
bash scripts/setup_lerobot.sh
DGAIL_REQUIRE_LEROBOT=1 .venv-lerobot/bin/python -m pytest -q tests/test_lerobot.py
