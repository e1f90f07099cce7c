"""Frame sources: video files, sorted image folders and cameras (L3, OpenCV imported lazily).

Every source yields :class:`Frame` tuples ``(index, stamp_ns, image)`` with ``image`` an
H x W x 3 uint8 BGR array. Timestamps come from the video container, from the wall clock
(cameras), or from ``fps`` when given (``stamp_ns = round(index * 1e9 / fps)``), which
overrides the other two. Every frame must have the size of the first one.

Errors are :class:`FrameSourceError` (a ``ValueError``): they name the input and say how to
fix it.
"""

from __future__ import annotations

import logging
import math
import os
import time
from pathlib import Path
from typing import Iterator, NamedTuple

import numpy as np

__all__ = [
    "to_bgr",
    "StreamToBgr",
    "shift_for_16bit",
    "Frame",
    "FrameSource",
    "FrameSourceError",
    "VideoFileSource",
    "ImageFolderSource",
    "CameraSource",
    "IMAGE_SUFFIXES",
]

log = logging.getLogger(__name__)

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".ppm", ".pgm")


class FrameSourceError(ValueError):
    """Unreadable input, zero frames, or a frame size change mid-stream."""


class Frame(NamedTuple):
    """One input frame.

    Attributes
    ----------
    index : int
        0-based frame number.
    stamp_ns : int
        Timestamp, integer nanoseconds from the start of the stream.
    image : ndarray, shape (H, W, 3), uint8
        BGR image.
    """

    index: int
    stamp_ns: int
    image: np.ndarray


def _cv2():
    try:
        import cv2
    except ImportError as exc:  # pragma: no cover - a dependency of the package
        raise ImportError("reading frames needs OpenCV: pip install opencv-python-headless") from exc
    return cv2


def shift_for_16bit(image: np.ndarray) -> int | None:
    """Right shift that brings a 16-bit stream to 8 bits, from its first frame with any signal: a
    12-bit camera (values up to 4095) gets 4, a full-range one 8; None for an all-zero frame (decide
    on a later one). Fixed for the stream, so a scene's brightness never jumps between frames."""
    top = int(image.max())
    return None if top == 0 else max(0, top.bit_length() - 8)


class StreamToBgr:
    """:func:`to_bgr` for the frames of one stream: a 16-bit stream is shifted by
    :func:`shift_for_16bit` of its first frame with any signal (the high byte until then), fixed
    for the stream. ``shift16`` is that shift once known."""

    def __init__(self) -> None:
        self.shift16: int | None = None

    def __call__(self, image: np.ndarray, what: str) -> np.ndarray:
        if image.dtype == np.uint16 and self.shift16 is None:
            self.shift16 = shift_for_16bit(image)
            if self.shift16 is not None:
                log.info("%s: 16-bit frames, values up to %d: shifted right by %d to 8 bits", what, int(image.max()),
                         self.shift16)
        return to_bgr(image, what, 8 if self.shift16 is None else self.shift16)


def to_bgr(image: np.ndarray, what: str, shift16: int = 8) -> np.ndarray:
    """The one conversion of decoded images to the pipeline's BGR frames.

    Parameters
    ----------
    image : ndarray, shape (H, W), (H, W, 1), (H, W, 3) or (H, W, 4), uint8 or uint16
        Grey, BGR or BGRA.
    what : str
        Names the image in errors (file and frame, topic and stamp).
    shift16 : int
        16-bit images are shifted right by this and saturated at 255 (default 8: the high byte;
        sources pass :func:`shift_for_16bit` of their stream's first frame).

    Returns
    -------
    ndarray, shape (H, W, 3), uint8, C-contiguous, BGR

    Raises
    ------
    FrameSourceError
        Another pixel type or shape, naming ``what``.
    """
    cv2 = _cv2()
    if image.dtype == np.uint16:
        image = np.minimum(image >> int(shift16), 255).astype(np.uint8)
    elif image.dtype != np.uint8:
        raise FrameSourceError(f"{what}: unsupported pixel type {image.dtype}; convert it to 8-bit images")
    if image.ndim == 2:
        return cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    if image.ndim == 3 and image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    if image.ndim == 3 and image.shape[2] == 1:
        return cv2.cvtColor(image[:, :, 0], cv2.COLOR_GRAY2BGR)
    if image.ndim == 3 and image.shape[2] == 3:
        return np.ascontiguousarray(image)
    raise FrameSourceError(f"{what}: unsupported image shape {image.shape}")


class FrameSource:
    """Base class: iterate to get :class:`Frame` objects; use as a context manager.

    Parameters
    ----------
    fps : float, optional
        Frame rate that defines timestamps (overrides the source's own).
    max_frames : int, optional
        Stop after this many frames.
    """

    #: human-readable name of the input, used in errors
    name: str = "input"

    #: True for sources that do not wait for the consumer (cameras): refine in a time budget
    is_live: bool = False

    #: True where one bad frame can be skipped and the rest read (image folders): an odd-sized
    #: or unreadable image is recorded in :attr:`losses` instead of stopping the stream
    skips_bad_frames: bool = False

    #: at most this many skipped inputs are listed in :attr:`losses` (all are counted)
    MAX_LISTED_LOSSES = 20

    def __init__(self, fps: float | None = None, max_frames: int | None = None) -> None:
        if fps is not None and (not math.isfinite(float(fps)) or float(fps) <= 0):
            raise ValueError(f"fps must be a positive number, got {fps!r}")
        if max_frames is not None and (int(max_frames) != max_frames or max_frames < 1):
            raise ValueError(f"max_frames must be a positive integer, got {max_frames!r}")
        self.fps = None if fps is None else float(fps)
        self.max_frames = None if max_frames is None else int(max_frames)
        self.image_wh: tuple[int, int] | None = None
        #: what could not be read: ``{"skipped": count, "items": [{"what", "why"}, ...]}``
        self.losses: dict = {"skipped": 0, "items": []}
        self._to_bgr = StreamToBgr()

    def _lose(self, what: str, why: str) -> None:
        """Record (and log) one skipped input."""
        self.losses["skipped"] += 1
        if len(self.losses["items"]) < self.MAX_LISTED_LOSSES:
            self.losses["items"].append({"what": what, "why": why})
        log.warning("%s: skipped %s: %s", self.name, what, why)

    # subclasses implement _frames() yielding (stamp_ns or None, image)
    def _frames(self) -> Iterator[tuple[int | None, np.ndarray]]:  # pragma: no cover - abstract
        raise NotImplementedError

    @property
    def nominal_fps(self) -> float | None:
        """Frame rate used for timestamps when the source has none (``fps`` or the container's)."""
        return self.fps

    @property
    def frame_count(self) -> int | None:
        """Number of frames if known in advance (for progress bars), else None."""
        return None

    def close(self) -> None:
        """Release the underlying device or file."""

    def __enter__(self) -> "FrameSource":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __iter__(self) -> Iterator[Frame]:
        n = 0
        last_ns: int | None = None
        for stamp_ns, image in self._frames():
            if self.max_frames is not None and n >= self.max_frames:
                break
            if image is None:  # a skipping source could not read this one (it recorded why)
                continue
            try:
                image = self._to_bgr(image, f"{self.name}, frame {n}")
            except FrameSourceError as exc:
                if not self.skips_bad_frames:
                    raise
                self._lose(self._current_item(), str(exc))
                continue
            h, w = image.shape[:2]
            if self.image_wh is None:
                self.image_wh = (w, h)
            elif self.image_wh != (w, h) and self.skips_bad_frames:
                self._lose(self._current_item(), f"{w}x{h}, but the stream is {self.image_wh[0]}x{self.image_wh[1]}")
                continue
            elif self.image_wh != (w, h):
                raise FrameSourceError(
                    f"{self.name}: frame {n} is {w}x{h} but the stream started at "
                    f"{self.image_wh[0]}x{self.image_wh[1]}; all frames must have one size "
                    "(resize the input, e.g. ffmpeg -vf scale=W:H, or split it)"
                )
            if self.fps is not None and not self.skips_bad_frames:
                stamp_ns = int(round(n * 1e9 / self.fps))
            elif stamp_ns is None or (last_ns is not None and stamp_ns <= last_ns):
                fps = self.nominal_fps
                if fps is None:
                    raise FrameSourceError(f"{self.name} has no timestamps; pass the frame rate with --fps")
                stamp_ns = int(round(n * 1e9 / fps))
                if last_ns is not None and stamp_ns <= last_ns:
                    stamp_ns = last_ns + 1
            last_ns = stamp_ns
            yield Frame(n, int(stamp_ns), image)
            n += 1
        if n == 0:
            first = self.losses["items"][0] if self.losses["items"] else None
            lost = f" ({self.losses['skipped']} skipped, first {first['what']}: {first['why']})" if first else ""
            raise FrameSourceError(f"{self.name} produced zero frames{lost}; check that it holds images or video")

    def _current_item(self) -> str:
        """Name of the input item being read (for :attr:`losses`)."""
        return "a frame"


class VideoFileSource(FrameSource):
    """Frames of a video file via OpenCV; timestamps from the container.

    Parameters
    ----------
    path : str or Path
        Video file.
    fps, max_frames
        See :class:`FrameSource`.
    """

    def __init__(self, path: str | os.PathLike, fps: float | None = None, max_frames: int | None = None) -> None:
        super().__init__(fps, max_frames)
        self.path = Path(path)
        self.name = f"video {str(self.path)!r}"
        if not self.path.is_file():
            raise FileNotFoundError(f"input {str(self.path)!r} does not exist; give a video file, an image folder or a camera index")
        cv2 = _cv2()
        self._cap = cv2.VideoCapture(str(self.path))
        if not self._cap.isOpened():
            raise FrameSourceError(
                f"cannot read {self.name}: OpenCV could not open it (not a video, or an unsupported codec); "
                "convert it, e.g. ffmpeg -i IN -c:v libx264 OUT.mp4"
            )
        fps_c = float(self._cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self._container_fps = fps_c if math.isfinite(fps_c) and 0 < fps_c < 1000 else None
        count = int(self._cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        self._count = count if count > 0 else None

    @property
    def nominal_fps(self) -> float | None:
        return self.fps if self.fps is not None else self._container_fps

    @property
    def frame_count(self) -> int | None:
        if self._count is None:
            return self.max_frames
        return min(self._count, self.max_frames) if self.max_frames else self._count

    def _frames(self) -> Iterator[tuple[int | None, np.ndarray]]:
        cv2 = _cv2()
        first_ms: float | None = None
        n_read = 0
        while True:
            ok, image = self._cap.read()
            if not ok or image is None:
                if self._count is not None and n_read < self._count:
                    self._lose("the end of the video", f"the container lists {self._count} frames but only {n_read} "
                               "could be decoded: the file is cut off or damaged after that")
                return
            n_read += 1
            ms = float(self._cap.get(cv2.CAP_PROP_POS_MSEC))
            if not math.isfinite(ms) or ms < 0:
                yield None, image
                continue
            if first_ms is None:
                first_ms = ms
            yield int(round((ms - first_ms) * 1e6)), image

    def close(self) -> None:
        self._cap.release()


class ImageFolderSource(FrameSource):
    """Images of a folder, sorted by file name; timestamps from ``fps`` (required).

    Parameters
    ----------
    folder : str or Path
        Folder holding the images (suffixes in :data:`IMAGE_SUFFIXES`).
    fps : float
        Frame rate; image folders carry no timestamps.
    max_frames : int, optional
        Stop after this many images.
    """

    def __init__(self, folder: str | os.PathLike, fps: float | None = None, max_frames: int | None = None) -> None:
        super().__init__(fps, max_frames)
        self.folder = Path(folder)
        self.name = f"image folder {str(self.folder)!r}"
        if not self.folder.is_dir():
            raise FileNotFoundError(f"input {str(self.folder)!r} is not a folder")
        self.files = sorted(p for p in self.folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
        if not self.files:
            raise FrameSourceError(
                f"{self.name} holds no images ({', '.join(IMAGE_SUFFIXES)}); check the path"
            )
        if self.fps is None:
            raise FrameSourceError(f"{self.name} has no timestamps; pass the frame rate with --fps (e.g. --fps 10)")

    @property
    def frame_count(self) -> int | None:
        return min(len(self.files), self.max_frames) if self.max_frames else len(self.files)

    skips_bad_frames = True

    def _current_item(self) -> str:
        return f"image {self._path.name!r}"

    def _frames(self) -> Iterator[tuple[int | None, np.ndarray | None]]:
        cv2 = _cv2()
        for i, path in enumerate(self.files):
            self._path = path
            # image i is at i / fps: a skipped image leaves its time slot empty
            stamp_ns = int(round(i * 1e9 / self.fps))
            image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
            if image is None or image.size == 0:
                self._lose(self._current_item(), "corrupt or unsupported image (OpenCV cannot decode it)")
                yield stamp_ns, None
                continue
            yield stamp_ns, image


class CameraSource(FrameSource):
    """Frames of a camera by OpenCV index; timestamps from the monotonic clock (or ``fps``).

    Parameters
    ----------
    index : int
        Camera index (0 for the first camera).
    fps, max_frames
        See :class:`FrameSource`.
    """

    is_live = True

    def __init__(self, index: int, fps: float | None = None, max_frames: int | None = None) -> None:
        super().__init__(fps, max_frames)
        self.index = int(index)
        self.name = f"camera {self.index}"
        cv2 = _cv2()
        self._cap = cv2.VideoCapture(self.index)
        if not self._cap.isOpened():
            raise FrameSourceError(f"cannot open {self.name}; check that it is connected (ls /dev/video*) and not in use")

    @property
    def frame_count(self) -> int | None:
        return self.max_frames

    def _frames(self) -> Iterator[tuple[int | None, np.ndarray]]:
        t0 = time.monotonic_ns()
        while True:
            ok, image = self._cap.read()
            if not ok or image is None:
                return
            yield time.monotonic_ns() - t0, image

    def close(self) -> None:
        self._cap.release()
