"""Input/output adapters (L3): frame sources, run-output writers, H.264 video.

OpenCV, imageio-ffmpeg, rosbags and mcap are imported lazily, when a source or writer is used.
"""

from __future__ import annotations

from .frames import (
    IMAGE_SUFFIXES,
    CameraSource,
    Frame,
    FrameSource,
    FrameSourceError,
    ImageFolderSource,
    VideoFileSource,
)
from .bag import BagSource, is_bag
from .sources import open_source
from .video import H264Writer, probe_video, write_video
from .motion_csv import MotionFileError, read_motion_csv, write_motion_csv
from .writers import (
    FOCUS_CSV_HEADER,
    FOCUS_CSV_HEADER_V1,
    FocusCsvWriter,
    PerplexityNpzWriter,
    atomic_path,
    read_focus_csv,
    partial_path_of,
    read_perplexity,
    write_json_atomic,
)

__all__ = [
    "IMAGE_SUFFIXES",
    "BagSource",
    "is_bag",
    "CameraSource",
    "Frame",
    "FrameSource",
    "FrameSourceError",
    "ImageFolderSource",
    "VideoFileSource",
    "open_source",
    "H264Writer",
    "probe_video",
    "write_video",
    "FOCUS_CSV_HEADER",
    "FOCUS_CSV_HEADER_V1",
    "MotionFileError",
    "read_motion_csv",
    "write_motion_csv",
    "FocusCsvWriter",
    "PerplexityNpzWriter",
    "atomic_path",
    "read_focus_csv",
    "partial_path_of",
    "read_perplexity",
    "write_json_atomic",
]
