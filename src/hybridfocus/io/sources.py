"""Opening an input by what it is: a video file, an image folder, a camera or a recorded robot log (L3).

:func:`open_source` picks the frame source (:mod:`hybridfocus.io.frames` for videos, image
folders and cameras; :mod:`hybridfocus.io.bag` for ROS 1/2 bags and MCAP files). It lives apart
from both so that neither imports the other's module.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .bag import BagSource, is_bag
from .frames import CameraSource, FrameSource, ImageFolderSource, VideoFileSource

__all__ = ["open_source"]


def open_source(spec: str | os.PathLike | int, fps: float | None = None, max_frames: int | None = None,
                topic: str | None = None) -> FrameSource:
    """Open a video file, an image folder, a camera index (an integer or a string of digits), or
    a recorded robot log (ROS 1 ``.bag``, ROS 2 bag folder, ``.mcap``; see :mod:`hybridfocus.io.bag`).

    Parameters
    ----------
    spec : str, Path or int
        What to read.
    fps : float, optional
        Frame rate for timestamps (required for image folders).
    max_frames : int, optional
        Stop after this many frames.
    topic : str, optional
        Image topic of a robot log (default: its only image topic); an error for other inputs.

    Returns
    -------
    FrameSource
    """
    bag = not isinstance(spec, (int, np.integer)) and is_bag(spec)
    if topic is not None and not bag:
        raise ValueError(f"a topic ({topic!r}) only applies to ROS bags and MCAP files, not to {str(spec)!r}")
    if bag and Path(spec).exists():
        return BagSource(spec, topic, fps, max_frames)
    if isinstance(spec, (int, np.integer)) or (isinstance(spec, str) and spec.isdigit() and not Path(spec).exists()):
        return CameraSource(int(spec), fps, max_frames)
    path = Path(spec)
    if path.is_dir():
        return ImageFolderSource(path, fps, max_frames)
    if path.is_file():
        return VideoFileSource(path, fps, max_frames)
    raise FileNotFoundError(
        f"input {str(spec)!r} does not exist; give a video file, a folder of images, a ROS bag or MCAP file, "
        "or a camera index such as 0"
    )
