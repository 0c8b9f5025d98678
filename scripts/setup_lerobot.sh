#!/usr/bin/env bash
# A second venv, .venv-lerobot, with dgail and the official lerobot package: the tests in
# tests/test_lerobot.py check our LeRobot export against it.
#
# lerobot 0.4.4 pins torch<2.11. On this project's machines that is several GB of CUDA wheels
# downloaded from PyPI (~5 min, and a download broken midway fails the whole setup). So by
# default this venv takes torch 2.14.1 and torchvision 0.29.1 from the machine's local wheel
# store, lerobot and dgail without their torch pins, and the torchcodec built for that torch
# (LeRobot's default video decoder; it loads the system's FFmpeg libraries, installed through
# apt when missing). DGAIL_LEROBOT_PINNED=1 instead installs lerobot with its own pins, which is
# what `pip install "dgail[lerobot]"` gives a user.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null || PY=python3
VPY=.venv-lerobot/bin/python
LEROBOT="lerobot==0.4.4"
# pip's own exit status, without its noise about the torch pins this venv overrides on purpose
quiet() {
    set +e
    "$@" 2>&1 | grep -v -e "^WARNING: Location" -e "dependency resolver" \
        -e "requires torch" -e "requires torchvision" -e "requires torchcodec"
    local rc=${PIPESTATUS[0]}
    set -e
    return "$rc"
}

if [ ! -x "$VPY" ]; then
    "$PY" -m venv .venv-lerobot
    "$VPY" -m pip install -q --upgrade pip
fi

if [ "${DGAIL_LEROBOT_PINNED:-0}" = 1 ]; then
    quiet "$VPY" -m pip install -q --resume-retries 10 -e ".[lerobot,test]"
else
    # torchcodec loads libavcodec, libavformat, ... (FFmpeg 4 to 7) from the system
    if ! ldconfig -p | grep -q "libavdevice\.so"; then
        if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
            DEBIAN_FRONTEND=noninteractive apt-get install -q -y --no-install-recommends \
                libavdevice59 libavfilter8 libavformat59 libavcodec59 libswscale6 \
                libswresample4 libavutil57 >/dev/null \
                || echo "setup_lerobot: could not install FFmpeg's libraries; LeRobot decodes" \
                        "video with torchcodec only where they are present" >&2
        else
            echo "setup_lerobot: no FFmpeg libraries found (install libavcodec and friends," \
                 "FFmpeg 4-7); LeRobot's torchcodec video decoder needs them" >&2
        fi
    fi
    quiet "$VPY" -m pip install -q "torch==2.14.1" "torchvision==0.29.1"
    quiet "$VPY" -m pip install -q --no-deps "torchcodec==0.14.0" "$LEROBOT"
    quiet "$VPY" -m pip install -q --no-deps -e .
    # every other requirement of lerobot and of dgail (with its test extra), torch's excluded
    "$VPY" - > .venv-lerobot/requirements.txt <<'EOF'
import importlib.metadata as md
import re
import tomllib

project = tomllib.load(open("pyproject.toml", "rb"))["project"]
requirements = [r for r in md.requires("lerobot") if "extra ==" not in r]
requirements += project["dependencies"] + project["optional-dependencies"]["test"]
for requirement in requirements:
    name = re.split(r"[\s\[<>=!~;]", requirement, maxsplit=1)[0].lower()
    if name not in ("torch", "torchvision", "torchcodec"):
        print(requirement)
EOF
    quiet "$VPY" -m pip install -q -r .venv-lerobot/requirements.txt
fi
"$VPY" -c "import lerobot, dgail, torch; print('lerobot', lerobot.__version__, '| torch', torch.__version__)"
