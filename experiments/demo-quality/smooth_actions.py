"""A copy of a demonstrations file with every episode's actions replaced by their centred moving
average over WINDOW steps (shorter at the episode's ends); states, goals, rewards and success as
recorded. The screen of section 7.5 ("On files without failures") trains on such a copy of the
noise0.3 file.

    python experiments/demo-quality/smooth_actions.py IN.h5 OUT.h5 [--window 5]
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import h5py
import numpy as np


def moving_average(actions: np.ndarray, window: int) -> np.ndarray:
    half = window // 2
    out = np.empty_like(actions)
    for t in range(len(actions)):
        out[t] = actions[max(0, t - half): t + half + 1].mean(axis=0)
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("src", type=Path)
    parser.add_argument("dst", type=Path)
    parser.add_argument("--window", type=int, default=5)
    args = parser.parse_args()
    if args.window < 1 or args.window % 2 == 0:
        print(f"--window must be an odd number >= 1, not {args.window}", file=sys.stderr)
        return 2
    if args.dst.exists():
        print(f"{args.dst} exists: not overwritten", file=sys.stderr)
        return 2
    shutil.copyfile(args.src, args.dst)
    with h5py.File(args.dst, "r+") as f:
        for name in f["data"]:
            actions = f["data"][name]["actions"]
            actions[...] = moving_average(actions[()], args.window)
        f.attrs["actions_smoothed_window"] = args.window
    return 0


if __name__ == "__main__":
    sys.exit(main())
