"""The versions of the software a result was computed with, for the record (eval JSON)."""

from __future__ import annotations

from importlib import metadata

__version__ = "0.1.0"
"""dgail's version (pyproject.toml says the same); `dgail.__version__` re-exports it."""

PACKAGES = {"torch": "torch", "mujoco": "mujoco", "gymnasium": "gymnasium",
            "gymnasium_robotics": "gymnasium-robotics", "numpy": "numpy"}
"""Key in the record -> the distribution's name."""


def software_versions() -> dict[str, str | None]:
    """dgail's version and those of PACKAGES (None for one not installed)."""
    found: dict[str, str | None] = {"dgail": __version__}
    for key, dist in PACKAGES.items():
        try:
            found[key] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            found[key] = None
    return found
