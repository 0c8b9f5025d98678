#!/usr/bin/env bash
# The test command: the whole suite in .venv, then the LeRobot tests in .venv-lerobot
# (where they must run, not skip).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# the teleoperation page's browser test drives Debian's chromium through its chromedriver
if ! command -v chromium >/dev/null || ! command -v chromedriver >/dev/null; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
        chromium chromium-driver >/dev/null
fi
.venv/bin/python -m pytest -q
bash scripts/setup_lerobot.sh
DGAIL_REQUIRE_LEROBOT=1 .venv-lerobot/bin/python -m pytest -q tests/test_lerobot.py
