"""dgail: deterministic generative adversarial imitation learning on the Fetch robot tasks."""

import os
import sys

__version__ = "0.1.0"


def _default_gl() -> None:
    """MuJoCo binds its OpenGL backend when first imported, to glfw unless MUJOCO_GL says
    otherwise, and glfw needs a display: on a headless Linux machine with EGL, offscreen
    rendering (dgail.render) works only with MUJOCO_GL=egl, so that becomes the default there.
    An explicit MUJOCO_GL is always kept."""
    import ctypes.util

    if ("MUJOCO_GL" not in os.environ and sys.platform.startswith("linux")
            and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY")
            and ctypes.util.find_library("EGL")):
        os.environ["MUJOCO_GL"] = "egl"


_default_gl()

from dgail.errors import DgailError  # noqa: E402

__all__ = ["DgailError", "__version__"]
