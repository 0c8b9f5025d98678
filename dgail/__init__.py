"""dgail: deterministic generative adversarial imitation learning on the Fetch robot tasks.

The Python API (dgail.api, imported on first use): `dgail.record`, `dgail.train`,
`dgail.evaluate`, the library calls behind `dgail demos record`, `dgail train` and `dgail eval`.
"""

from dgail.errors import DgailError
from dgail.versions import __version__

API = ("record", "train", "evaluate", "TrainResult")


def __getattr__(name: str):
    if name in API:  # lazily: `import dgail` stays light (no torch)
        from dgail import api

        return getattr(api, name)
    raise AttributeError(f"module 'dgail' has no attribute {name!r}")


__all__ = ["DgailError", "__version__", *API]
