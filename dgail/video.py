"""Video files: H.264 MP4 and GIF encoding, MP4 decoding (PyAV, PIL). Imports nothing of dgail
but its errors, so that rendering (dgail.render) and the dataset readers (dgail.data.lerobot)
both use it without importing each other."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from dgail.errors import DgailError

FPS = 25
"""Fetch's render_fps (1 / dt: 20 substeps of 2 ms)."""


def write_mp4(path: str | Path, frames: np.ndarray, fps: int = FPS) -> Path:
    """H.264 MP4 of (T, H, W, 3) uint8 frames (odd sizes are padded by one pixel: yuv420p)."""
    import av

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    t, height, width, _ = frames.shape
    pad = ((0, 0), (0, height % 2), (0, width % 2), (0, 0))
    frames = np.pad(frames, pad, mode="edge") if any(p[1] for p in pad) else frames
    tmp = path.with_name(path.name + ".tmp.mp4")
    with av.open(str(tmp), mode="w") as container:
        stream = container.add_stream(_h264_codec(), rate=fps)
        stream.width, stream.height = frames.shape[2], frames.shape[1]
        stream.pix_fmt = "yuv420p"
        for frame in frames:
            container.mux(stream.encode(av.VideoFrame.from_ndarray(frame, format="rgb24")))
        container.mux(stream.encode())
    os.replace(tmp, path)
    return path


def _h264_codec() -> str:
    import av

    for name in ("libx264", "libopenh264", "h264"):
        if name in av.codecs_available:
            return name
    raise DgailError("no H.264 encoder in this PyAV build (need libx264 or libopenh264)")


def read_video(path: str | Path) -> np.ndarray:
    """All frames of a video file as (T, H, W, 3) uint8."""
    import av

    with av.open(str(path)) as container:
        return np.stack([f.to_ndarray(format="rgb24") for f in container.decode(video=0)])


def write_gif(path: str | Path, frames: np.ndarray, fps: int = FPS, every: int = 2,
              width: int | None = 240) -> Path:
    """An animated GIF preview: every `every`-th frame, scaled to `width` pixels, looping."""
    from PIL import Image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    images = [Image.fromarray(f) for f in frames[::every]]
    if width is not None and images[0].width != width:
        height = round(images[0].height * width / images[0].width)
        images = [im.resize((width, height), Image.LANCZOS) for im in images]
    images[0].save(path, save_all=True, append_images=images[1:], loop=0,
                   duration=int(1000 * every / fps))
    return path
