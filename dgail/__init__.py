"""dgail: deterministic generative adversarial imitation learning on the Fetch robot tasks."""

__version__ = "0.1.0"

from dgail.errors import DgailError  # noqa: E402

__all__ = ["DgailError", "__version__"]
