"""H.264 MP4 writing through imageio-ffmpeg's bundled ffmpeg (L3, imported lazily).

Files are written as *fragmented* MP4 (``-movflags +frag_keyframe+empty_moov``) with a
keyframe every second, so a file cut short by a crash or a kill still plays up to its last
complete fragment (at most about a second is lost).
"""

from __future__ import annotations

import logging
import math
import os
import re
import subprocess
from pathlib import Path

import numpy as np

__all__ = ["H264Writer", "probe_video", "write_video"]

log = logging.getLogger(__name__)


def _ffmpeg_exe() -> str:
    try:
        import imageio_ffmpeg
    except ImportError as exc:  # pragma: no cover - a dependency of the package
        raise ImportError("writing video needs imageio-ffmpeg: pip install imageio-ffmpeg") from exc
    return imageio_ffmpeg.get_ffmpeg_exe()


class H264Writer:
    """Write BGR frames to an H.264 (libx264, yuv420p) MP4 file.

    Parameters
    ----------
    path : str or Path
        Output ``.mp4`` file (parent folders are created).
    fps : float
        Frame rate of the file.
    crf : int
        libx264 constant rate factor (lower is better quality; 23 is ffmpeg's default).
    preset : str
        libx264 speed preset.

    Notes
    -----
    The frame size is fixed by the first frame. Odd widths or heights are padded by one
    black pixel (yuv420p needs even sizes). Use as a context manager or call :meth:`close`.
    """

    def __init__(self, path: str | os.PathLike, fps: float, crf: int = 23, preset: str = "veryfast") -> None:
        fps = float(fps)
        if not math.isfinite(fps) or fps <= 0:
            raise ValueError(f"fps must be a positive number, got {fps}")
        self.path = Path(path)
        self.fps = fps
        self.crf = int(crf)
        self.preset = str(preset)
        self.size_wh: tuple[int, int] | None = None
        self.n_frames = 0
        self._gen = None

    def _open(self, w: int, h: int) -> None:
        import imageio_ffmpeg

        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.size_wh = (w, h)
        pw, ph = w + (w % 2), h + (h % 2)
        self._gen = imageio_ffmpeg.write_frames(
            str(self.path),
            (pw, ph),
            pix_fmt_in="bgr24",
            pix_fmt_out="yuv420p",
            fps=self.fps,
            quality=None,
            codec="libx264",
            macro_block_size=2,
            ffmpeg_log_level="error",
            output_params=[
                "-crf", str(self.crf), "-preset", self.preset,
                "-g", str(max(1, int(round(self.fps)))),  # a keyframe (and a fragment) every second
                "-movflags", "+frag_keyframe+empty_moov+default_base_moof",
            ],
        )
        self._gen.send(None)

    def write(self, image_bgr: np.ndarray) -> None:
        """Append one frame, shape (H, W, 3), uint8 BGR, of the first frame's size."""
        img = np.asarray(image_bgr)
        if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
            raise ValueError(f"frames must be H x W x 3 uint8 BGR, got shape {img.shape} and dtype {img.dtype}")
        h, w = img.shape[:2]
        if self._gen is None:
            self._open(w, h)
        elif (w, h) != self.size_wh:
            raise ValueError(f"frame {self.n_frames} is {w}x{h}, but {self.path} was started at {self.size_wh[0]}x{self.size_wh[1]}")
        if w % 2 or h % 2:
            img = np.pad(img, ((0, h % 2), (0, w % 2), (0, 0)))
        self._gen.send(np.ascontiguousarray(img))
        self.n_frames += 1

    def close(self) -> None:
        """Finish the file (safe to call twice)."""
        if self._gen is not None:
            gen, self._gen = self._gen, None
            gen.close()

    def __enter__(self) -> "H264Writer":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_video(path: str | os.PathLike, frames, fps: float, **kwargs) -> int:
    """Write an iterable of BGR frames to an H.264 MP4; return the number of frames written."""
    with H264Writer(path, fps, **kwargs) as w:
        for f in frames:
            w.write(f)
        return w.n_frames


def probe_video(path: str | os.PathLike) -> dict:
    """Codec, size and frame rate of a video file's first video stream, read with ffmpeg.

    Returns
    -------
    dict
        ``{"codec": "h264", "width": int, "height": int, "fps": float or None, "pix_fmt": str}``.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"video {str(p)!r} does not exist")
    out = subprocess.run([_ffmpeg_exe(), "-hide_banner", "-i", str(p)], capture_output=True, text=True)
    m = re.search(r"Stream #\S+.*?: Video: (\w+)[^,]*, (\w+)[^,]*?(?:\([^)]*\))?, (\d+)x(\d+)", out.stderr)
    if not m:
        raise ValueError(f"no video stream found in {str(p)!r}: {out.stderr.strip().splitlines()[-1:]}")
    fps_m = re.search(r"([\d.]+) fps", out.stderr)
    return {
        "codec": m.group(1),
        "pix_fmt": m.group(2),
        "width": int(m.group(3)),
        "height": int(m.group(4)),
        "fps": float(fps_m.group(1)) if fps_m else None,
    }
