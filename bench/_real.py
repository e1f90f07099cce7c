"""Shared by the bench scripts: real footage with ground truth of "what is new" per frame.

The clips live outside the repository (``../shared/data/real/`` beside the checkout, or the
folder named by ``HYBRIDFOCUS_REAL_DATA``); they are GPL-licensed recordings by other people
and must not be copied into the repository. Only the labels derived here are committed
(``bench/data/visp_arm_boxes.csv``; see ``bench/data/README.md``).

Clips
-----
``visp_mbt_cube``
    Desk with a cube and a tube (Debian ``visp-images-data``), 640x480, 218 frames, 25 fps.
    An arm and hand enter from the top left (first labelled frame with the arm: 25). Truth: a
    hand-checked box around everything of the arm in view, on every 5th frame; the other
    frames carry no truth (``mask is None``).
``stytra_zebrafish_free``
    Fixed camera over an empty dish (PyPI ``stytra``), 210x80, 385 frames, 50 fps. A larva
    appears at frame 5 (frames 0-4 are empty). Truth: background subtraction, dilated by
    25 px (see :func:`stytra_truth`).
``idtrackerai_zebrafish_tank``
    Control (PyPI ``idtrackerai``): fixed camera, about eight zebrafish swimming from the
    first frame, nothing new enters. Truth: all False on every frame.
"""

from __future__ import annotations

import csv
import functools
import os
import warnings
from pathlib import Path
from typing import NamedTuple

import cv2
import numpy as np

__all__ = [
    "REAL_DIR",
    "RealFrame",
    "real_clips",
    "load_real_clip",
    "visp_arm_boxes",
    "stytra_truth",
]

_REPO_ROOT = Path(__file__).resolve().parent.parent
REAL_DIR = Path(
    os.environ.get("HYBRIDFOCUS_REAL_DATA", _REPO_ROOT.parent / "shared" / "data" / "real")
)
_LABELS = Path(__file__).resolve().parent / "data" / "visp_arm_boxes.csv"

# stytra background subtraction: |frame - background| > threshold on 3x3-blurred grey levels
# (background ~202, larva head ~45, tail ~185; noise |d| <= ~13)
_STYTRA_THRESHOLD = 15.0
_STYTRA_MIN_AREA_PX = 20
_STYTRA_EMPTY_FRAMES = 5  # frames 0-4 hold no larva
_STYTRA_DILATE_PX = 25


class RealFrame(NamedTuple):
    """One frame of a real clip with its ground truth.

    Attributes
    ----------
    index : int
        Frame number in the clip, from 0.
    stamp_ns : int
        Time stamp, ``round(index * 1e9 / fps)``.
    image : ndarray, shape (H, W, 3), uint8
        BGR image.
    mask : ndarray, shape (H, W), bool, or None
        True where something new is in this frame; ``None`` when the frame is not labelled.
    """

    index: int
    stamp_ns: int
    image: np.ndarray
    mask: np.ndarray | None


def real_clips() -> dict[str, dict]:
    """The real clips, by name.

    Returns
    -------
    dict
        ``name -> {"path", "fps", "kind", "onset", "n_frames", "size", "labelled_every",
        "licence", "description"}``. ``kind`` is ``"fixed"`` (camera fixed, something new
        enters), ``"moving"`` or ``"control"`` (nothing new enters); ``onset`` is the first
        frame whose truth is non-empty (``None`` for the control); ``size`` is (W, H);
        ``labelled_every`` is the stride of labelled frames (1: every frame).
    """
    return {
        "visp_mbt_cube": {
            "path": REAL_DIR / "visp_mbt_cube.mp4",
            "fps": 25.0,
            "kind": "fixed",
            "onset": 25,
            "n_frames": 218,
            "size": (640, 480),
            "labelled_every": 5,
            "licence": "GPL-2 (Debian visp-images-data 3.5.0-1)",
            "description": (
                "Desk with a cube and a tube; the camera stays put (the phone and cable at the "
                "bottom do not shift) while an arm and hand enter from the top left (starting "
                "at about frame 23, first labelled at 25) and push the tube, its sheet and the "
                "cube about. A dark sleeve edge sits at the left border from frame 0 and is "
                "not labelled until the arm moves in. Truth: hand-checked box of the whole "
                "arm on every 5th frame."
            ),
        },
        "stytra_zebrafish_free": {
            "path": REAL_DIR / "stytra_zebrafish_free.mp4",
            "fps": 50.0,
            "kind": "fixed",
            "onset": _STYTRA_EMPTY_FRAMES,
            "n_frames": 385,
            "size": (210, 80),
            "labelled_every": 1,
            "licence": "GPL-3 (PyPI stytra 0.8.34)",
            "description": (
                "Fixed camera over an empty dish; a zebrafish larva is in view from frame 5 "
                "(frames 0-4 are empty), lies still until about frame 140, swims to the right "
                "until about frame 260 and lies still again. Truth: background subtraction "
                f"dilated by {_STYTRA_DILATE_PX} px (about 40% of the small frame)."
            ),
        },
        "idtrackerai_zebrafish_tank": {
            "path": REAL_DIR / "idtrackerai_zebrafish_tank.avi",
            "fps": 28.07,
            "kind": "control",
            "onset": None,
            "n_frames": 501,
            "size": (1160, 938),
            "labelled_every": 1,
            "licence": "GPL-3+ (PyPI idtrackerai 6.0.14)",
            "description": (
                "Control: top view of about eight zebrafish in a tank, fixed camera; the fish "
                "are there from the first frame and swim all over the tank (moving, but not "
                "new). Truth: all False."
            ),
        },
    }


def _clip(name: str) -> dict:
    clips = real_clips()
    if name not in clips:
        raise KeyError(f"unknown real clip {name!r}; known: {sorted(clips)}")
    info = clips[name]
    path = Path(info["path"])
    if not path.is_file():
        raise FileNotFoundError(
            f"real clip {name!r} not found at {path}; set HYBRIDFOCUS_REAL_DATA to the folder "
            f"holding the real footage (default: {_REPO_ROOT.parent / 'shared' / 'data' / 'real'})"
        )
    return info


def _read_frames(path: Path, max_frames: int | None = None) -> list[np.ndarray]:
    """Frames of a video as BGR uint8 images (all frames when ``max_frames`` is None)."""
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise OSError(f"OpenCV could not open {path}")
    frames: list[np.ndarray] = []
    try:
        while max_frames is None or len(frames) < max_frames:
            ok, img = cap.read()
            if not ok:
                break
            if img.ndim == 2:
                img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
            elif img.shape[2] == 4:
                img = cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
            frames.append(np.ascontiguousarray(img, dtype=np.uint8))
    finally:
        cap.release()
    return frames


def visp_arm_boxes() -> dict[int, tuple[int, int, int, int] | None]:
    """The hand-checked arm boxes of ``visp_mbt_cube``.

    Returns
    -------
    dict
        ``frame -> (x0, y0, x1, y1)`` in pixels of the 640x480 frame, half-open (the box is
        ``mask[y0:y1, x0:x1]``), or ``None`` for a labelled frame without the arm. Only the
        labelled frames (every 5th, from 0) are keys.
    """
    out: dict[int, tuple[int, int, int, int] | None] = {}
    with open(_LABELS, newline="") as fh:
        for row in csv.DictReader(fh):
            vals = [row[k].strip() for k in ("x0_px", "y0_px", "x1_px", "y1_px")]
            out[int(row["frame"])] = None if not any(vals) else tuple(int(v) for v in vals)
    return out


@functools.lru_cache(maxsize=1)
def _stytra_undilated() -> np.ndarray:
    """Undilated larva masks of every stytra frame, shape (N, H, W), bool, read-only."""
    info = _clip("stytra_zebrafish_free")
    grey = np.stack([f[:, :, 0] for f in _read_frames(Path(info["path"]))]).astype(np.float32)
    n_empty = _STYTRA_EMPTY_FRAMES
    blur = np.stack([cv2.GaussianBlur(g, (3, 3), 0) for g in grey])
    # background: per-pixel median over all frames, leaving out each frame's pixels near the
    # larva (found against the empty frames 0-4); the larva lies still for long stretches, so
    # a plain median over all frames would keep some of it
    empty_bg = np.median(blur[:n_empty], axis=0)
    near = np.abs(blur - empty_bg) > _STYTRA_THRESHOLD
    k7 = np.ones((7, 7), np.uint8)
    near = np.stack([cv2.dilate(m.astype(np.uint8), k7) > 0 for m in near])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a pixel covered in every frame
        bg = np.nanmedian(np.where(near, np.nan, blur), axis=0)
    bg = np.where(np.isfinite(bg), bg, empty_bg).astype(np.float32)

    k2 = np.ones((2, 2), np.uint8)
    k3 = np.ones((3, 3), np.uint8)
    out = np.zeros(grey.shape, dtype=bool)
    for i, b in enumerate(blur):
        fg = (np.abs(b - bg) > _STYTRA_THRESHOLD).astype(np.uint8)
        fg = cv2.morphologyEx(fg, cv2.MORPH_OPEN, k2)
        fg = cv2.morphologyEx(fg, cv2.MORPH_CLOSE, k3, iterations=2)
        n, lab, stats, _ = cv2.connectedComponentsWithStats(fg, connectivity=8)
        keep = np.flatnonzero(stats[1:, cv2.CC_STAT_AREA] >= _STYTRA_MIN_AREA_PX) + 1
        out[i] = np.isin(lab, keep)
    out.setflags(write=False)
    return out


@functools.lru_cache(maxsize=4)
def stytra_truth(dilate_px: int = _STYTRA_DILATE_PX) -> np.ndarray:
    """Truth masks of ``stytra_zebrafish_free``: the larva by background subtraction.

    Background: the per-pixel median over all frames of the 3x3-blurred grey levels, leaving
    out each frame's pixels within 3 px of where it differs from the empty frames 0-4 by more
    than the threshold. Foreground: ``|frame - background| > 15`` grey levels, opened (2x2),
    closed (3x3, twice), components of at least 20 px kept, then dilated by a disc of radius
    ``dilate_px``.

    Parameters
    ----------
    dilate_px : int
        Dilation radius in pixels; 0 gives the undilated larva mask.

    Returns
    -------
    ndarray, shape (385, 80, 210), bool
        One mask per frame of the whole clip (read-only; cached).
    """
    und = _stytra_undilated()
    r = int(dilate_px)
    if r < 0:
        raise ValueError(f"dilate_px must be >= 0, got {dilate_px}")
    if r == 0:
        return und
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    out = np.stack([cv2.dilate(m.astype(np.uint8), disc) > 0 for m in und])
    out.setflags(write=False)
    return out


def _resize(img: np.ndarray, size: tuple[int, int], nearest: bool) -> np.ndarray:
    interp = cv2.INTER_NEAREST if nearest else cv2.INTER_AREA
    return cv2.resize(img, size, interpolation=interp)


def load_real_clip(
    name: str, max_frames: int | None = None, max_width: int | None = None
) -> list[RealFrame]:
    """Frames of a real clip with their truth masks.

    Parameters
    ----------
    name : str
        A key of :func:`real_clips`.
    max_frames : int, optional
        Read at most this many frames from the start.
    max_width : int, optional
        Frames wider than this are scaled down (aspect kept, ``INTER_AREA``); masks are scaled
        with nearest neighbour.

    Returns
    -------
    list of RealFrame
        ``visp_mbt_cube``: the labelled box filled True on labelled frames (all False where
        the arm is out of view), ``None`` on the others; ``stytra_zebrafish_free``:
        :func:`stytra_truth` (25 px); ``idtrackerai_zebrafish_tank``: all False.

    Raises
    ------
    FileNotFoundError
        When the clip is not in ``REAL_DIR`` (set ``HYBRIDFOCUS_REAL_DATA``).
    """
    info = _clip(name)
    if max_frames is not None and max_frames < 0:
        raise ValueError(f"max_frames must be >= 0, got {max_frames}")
    if max_width is not None and max_width < 1:
        raise ValueError(f"max_width must be >= 1, got {max_width}")
    images = _read_frames(Path(info["path"]), max_frames)
    fps = float(info["fps"])
    boxes = visp_arm_boxes() if name == "visp_mbt_cube" else None
    stytra = stytra_truth() if name == "stytra_zebrafish_free" else None

    frames: list[RealFrame] = []
    for i, img in enumerate(images):
        h, w = img.shape[:2]
        mask: np.ndarray | None
        if boxes is not None:
            if i not in boxes:
                mask = None
            else:
                mask = np.zeros((h, w), dtype=bool)
                box = boxes[i]
                if box is not None:
                    x0, y0, x1, y1 = box
                    mask[y0:y1, x0:x1] = True
        elif stytra is not None:
            mask = stytra[i].copy() if i < len(stytra) else np.zeros((h, w), dtype=bool)
        else:
            mask = np.zeros((h, w), dtype=bool)
        if max_width is not None and w > max_width:
            size = (int(max_width), max(1, int(round(h * max_width / w))))
            img = _resize(img, size, nearest=False)
            if mask is not None:
                mask = _resize(mask.astype(np.uint8), size, nearest=True).astype(bool)
        stamp_ns = int(round(i * 1e9 / fps))
        frames.append(RealFrame(i, stamp_ns, img, mask))
    return frames
