"""Results of the hybrid focus (:mod:`hybridfocus.focus.hybrid`): the per-frame decision and the held target."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..egomotion import ImageMotion
from ..types import Detections, FocusPoint
from .interpreter import FocusGroup

__all__ = ["DECISIONS", "HybridDecision"]

#: per-frame decisions of the hybrid focus
DECISIONS = ("novel_target", "tracking", "known_object", "object_of_interest", "none")


@dataclass(frozen=True, eq=False)
class HybridDecision:
    """Everything :meth:`HybridFocus.decide` derived from one frame.

    Attributes
    ----------
    focus : FocusPoint
        The hybrid focus, with ``decision`` (and ``label`` for known objects and objects of
        interest) set.
    decision : str
        One of :data:`DECISIONS`.
    candidates : list of FocusGroup
        The bottom-up candidate groups, best first, as given.
    coverage : ndarray, shape (n,), float64
        Fraction of each candidate's perplexity mass inside a known object's box.
    suppressed : ndarray, shape (n,), bool
        Candidates skipped as known objects.
    suppressed_by : list of str
        For each candidate, the class of the known object covering it most ('' if none).
    detections : Detections
        Detections used in this frame, in this frame's pixels (fresh, or stored ones moved by
        the ego-motion); empty when none are available.
    detections_age : int
        Frames since the detector ran on what ``detections`` came from (0 fresh); -1 without any.
    motion : ImageMotion
        The ego-motion used.
    predicted_box_xyxy_px, predicted_xy_px : ndarray or None
        The previous target's region and centre moved into this frame (the motion-corrected
        ROI), shapes (4,) and (2,), float64; None without a previous target.
    target_id : int
        Identifier of the target being held (-1 without one).
    target_frames : int
        Frames the target has been supported by a candidate.
    new_goal : bool
        True on the frame the target became a novel target.
    """

    focus: FocusPoint
    decision: str
    candidates: list[FocusGroup] = field(default_factory=list)
    coverage: np.ndarray = field(default_factory=lambda: np.zeros(0))
    suppressed: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    suppressed_by: list[str] = field(default_factory=list)
    detections: Detections = field(default_factory=Detections.empty)
    detections_age: int = -1
    motion: ImageMotion = field(default_factory=ImageMotion.identity)
    predicted_box_xyxy_px: np.ndarray | None = None
    predicted_xy_px: np.ndarray | None = None
    target_id: int = -1
    target_frames: int = 0
    new_goal: bool = False


@dataclass
class _Track:
    ident: int
    xy: np.ndarray
    box: np.ndarray
    cells: np.ndarray
    points: np.ndarray  # centres of the target's cells, px, moved with the scene
    score: float
    hits: int = 1
    misses: int = 0
    confirmed: bool = False
