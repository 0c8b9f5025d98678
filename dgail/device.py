"""Which torch device a run computes on: `--device auto|cpu|cuda[:N]`.

The networks, their optimisers, the discriminator and every update batch live on the run's
device; the input normalisers and the rollouts' policy (a numpy copy of the actor, see
dgail.numpy_policy) stay on the CPU, where a 3 x 256 MLP on a few rows is fastest.
"""

from __future__ import annotations

import re

from dgail.errors import DgailError

DEFAULT_DEVICE = "cpu"
"""The CLI's default until the CUDA path has been checked on hardware (bench/gpu_check.sh);
`--device auto` takes a GPU when torch sees one."""


def resolve_device(name: str | None, cuda_ok: bool = True) -> str:
    """A concrete device for `name`: 'auto' = 'cuda' when torch sees a GPU (and `cuda_ok`), else
    'cpu'; 'cpu', 'cuda' and 'cuda:N' are checked against what torch sees."""
    import torch

    name = (name or DEFAULT_DEVICE).strip().lower()
    if name == "auto":
        return "cuda" if cuda_ok and torch.cuda.is_available() else "cpu"
    if name == "cpu":
        return name
    match = re.fullmatch(r"cuda(?::(\d+))?", name)
    if match is None:
        raise DgailError(f"--device must be auto, cpu, cuda or cuda:N, not {name!r}")
    if not cuda_ok:
        raise DgailError("this method runs on the CPU only (its PPO generator is "
                         "Stable-Baselines3's at these network sizes); use --device cpu")
    if not torch.cuda.is_available():
        raise DgailError(f"--device {name}: torch sees no CUDA device on this machine "
                         f"(torch {torch.__version__}); use --device cpu or auto")
    index = int(match.group(1) or 0)
    if index >= torch.cuda.device_count():
        raise DgailError(f"--device {name}: torch sees {torch.cuda.device_count()} CUDA "
                         f"device(s)")
    return name
