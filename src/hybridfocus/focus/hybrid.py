"""Hybrid focus: the most curious region that is not a known object, held steady while the robot moves (L1).

The seed thesis's figures 1.2 and 1.3: the bottom-up focus (the perplexity interpreter) proposes
curious regions; the top-down detector says whether a region is something already known; the
region's position in the next frame is predicted from the robot's own motion; prediction and
detection together decide whether to keep tracking, move on, or set a navigation goal.

One :meth:`HybridFocus.update` per frame, with the interpreter's ranked groups of that frame, the
detector's output for that frame's image (or ``None`` when the detector did not run) and the
image motion since the previous frame:

1. **Detections.** Fresh detections replace the stored ones; without fresh ones, the stored
   boxes are moved by the ego-motion and used for up to ``max_detection_age`` frames (so the
   detector can run every N frames).
2. **Object of interest.** When ``classes`` names a top-down task (e.g. ``"bottle"``) and such an
   object is detected, it becomes the focus (``source="top_down"``, decision
   ``object_of_interest``, ``label`` its class).
3. **Suppression.** A candidate group is *mostly covered by a known object* when at least
   ``overlap`` of its perplexity mass lies inside the union of the known boxes (each grown by
   ``box_margin_px``); such candidates are skipped and the next one is considered. The groups
   left are joined into candidate regions when they lie within ``merge_px`` of each other.
4. **Motion-corrected ROI.** The current target's region (box, centre and cells) is moved by
   the ego-motion to predict where it is in this frame. A candidate region agrees with the
   prediction when its box meets the predicted box grown by ``match_px``. The strongest agreeing
   region keeps the target (decision ``tracking``) unless another region is ``switch_ratio``
   times stronger (than it, or than a confirmed target's running score); a known object covering
   most of the predicted cells inhibits the target; without an agreeing region, a confirmed
   target is held at its prediction for up to ``max_coast_frames`` frames.
5. **Persistence.** A target held for ``confirm_frames`` frames is a novel target (decision
   ``novel_target``, a navigation goal; :attr:`HybridFocus.goals_` records it once).
6. Otherwise there is no focus: decision ``known_object`` when the only curious regions were
   known objects (``label`` says which), else ``none``.

The output is a :class:`~hybridfocus.types.FocusPoint` with ``decision`` set and ``source``
``hybrid`` (a candidate checked against detections), ``bottom_up`` (no detector output was
available yet, or it expired), ``top_down`` or ``none``.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from .._validation import check_int, check_nonneg, check_positive, check_probability
from ..egomotion import ImageMotion, as_image_motion
from ..geometry import cell_centres_xy_px, cells_of_points, grid_shape
from ..types import Detections, FocusPoint, PerplexityMap
from ._hybrid_geometry import (
    best_detection,
    boxes_meet,
    group_coverage,
    inside_image,
    known_coverage,
    merge_regions,
    points_in_boxes,
)
from ._hybrid_results import DECISIONS, HybridDecision, _Track
from .interpreter import FocusGroup, Interpretation, PerplexityInterpreter, core_cells
from .top_down import ClassSpec, match_class_ids, parse_class_list, top_down_focus_points

__all__ = ["DECISIONS", "HybridDecision", "HybridFocus", "known_coverage", "group_coverage"]

# --------------------------------------------------------------------------- the stage


class HybridFocus:
    """Combine bottom-up candidates, detections and ego-motion into one focus per frame.

    Parameters
    ----------
    classes : str, int, iterable, or None
        Objects of interest (top-down task), e.g. ``"bottle"`` or ``"bottle,cup"``; when one is
        detected it becomes the focus. None: no top-down task.
    known_classes : str, int, iterable, or None
        Classes that count as *known* for suppression; None: every detected class.
    min_confidence : float
        Detections below this confidence are ignored (the detector's own threshold applies first).
    overlap : float
        A candidate is suppressed when at least this fraction of its perplexity mass lies inside
        known boxes (default 0.5).
    box_margin_px : float
        Known boxes are grown by this much on each side before measuring overlap (default 16:
        the topic model's spatial pooling spreads an object's perplexity over neighbouring cells).
    core_cells : int or None
        The overlap is also measured over the candidate's cells within this many cells of its
        peak, where it stands out (default 1, as the novelty preset's focus point; None: all its
        cells only), and the larger of the two counts: a known object whose novelty spills over
        the ground around its box is still the known object.
    match_px : float
        A candidate region agrees with the predicted target when its box meets the predicted box
        grown by this much on each side (default 48).
    merge_px : float or None
        Candidate groups left after suppression whose boxes are at most this far apart form one
        candidate region (an object's perplexity often splits into several groups); the region's
        score is the sum of its groups', its position their score-weighted centroid. Default 0:
        groups whose boxes touch or overlap (diagonal neighbours); None keeps the groups apart.
    switch_ratio : float
        A region that does not agree with the target replaces it only when its score exceeds
        ``switch_ratio`` times that of the agreeing region (for a confirmed target: of the
        agreeing region or of the target's running score, whichever is larger). Default 1.5;
        1 switches to any stronger region.
    score_decay : float
        In [0, 1]: a target's running score is ``max(score of the agreeing region,
        score_decay * previous running score)``, and decays by this factor per frame while the
        target is held without support (default 0.95). A confirmed target thus keeps most of the
        curiosity it was found with for a while, even when the topic model has begun to learn it.
    confirm_frames : int
        Frames a target must be held before it becomes a ``novel_target`` (default 5).
    max_coast_frames : int
        Frames a confirmed target is held at its prediction when no candidate supports it
        (default 10: one second at 10 frames/s).
    max_detection_age : int
        Frames stored detections are moved by the ego-motion and reused when the detector does
        not run (default 10).
    smoothing : float
        In [0, 1): the published position and box of a held target are
        ``(1 - smoothing) * measured + smoothing * predicted`` (default 0.5).
    cell_size_px : int
        Cell size of the candidates' grid (taken from an :class:`Interpretation` when given).
    image_wh : (width, height), optional
        Image size (clips coverage and drops targets predicted outside the image).
    interpreter : PerplexityInterpreter, optional
        Used when :meth:`update` is given a :class:`PerplexityMap` (default: a new one).

    Attributes
    ----------
    last_ : HybridDecision or None
        Result of the most recent frame.
    goals_ : list of FocusPoint
        One focus point (decision ``novel_target``) per target that became a novel target.
    n_frames_ : int
        Frames seen.

    Examples
    --------
    >>> hybrid = HybridFocus(classes="bottle")                                    # doctest: +SKIP
    >>> focus = hybrid.update(step.interpretation, detector.detect(img), motion)  # doctest: +SKIP
    >>> focus.decision, focus.label                                               # doctest: +SKIP
    ('novel_target', '')
    """

    def __init__(
        self,
        classes: ClassSpec = None,
        *,
        known_classes: ClassSpec = None,
        min_confidence: float = 0.0,
        overlap: float = 0.5,
        box_margin_px: float = 16.0,
        core_cells: int | None = 1,
        match_px: float = 48.0,
        merge_px: float | None = 0.0,
        switch_ratio: float = 1.5,
        score_decay: float = 0.95,
        confirm_frames: int = 5,
        max_coast_frames: int = 10,
        max_detection_age: int = 10,
        smoothing: float = 0.5,
        cell_size_px: int = 32,
        image_wh: tuple[int, int] | None = None,
        interpreter: PerplexityInterpreter | None = None,
    ) -> None:
        self.classes = classes
        self.known_classes = known_classes
        self.min_confidence = min_confidence
        self.overlap = overlap
        self.box_margin_px = box_margin_px
        self.core_cells = core_cells
        self.match_px = match_px
        self.merge_px = merge_px
        self.switch_ratio = switch_ratio
        self.score_decay = score_decay
        self.confirm_frames = confirm_frames
        self.max_coast_frames = max_coast_frames
        self.max_detection_age = max_detection_age
        self.smoothing = smoothing
        self.cell_size_px = cell_size_px
        self.image_wh = image_wh
        self.interpreter = interpreter
        self._validate()
        self.reset()

    def _validate(self) -> None:
        self._classes = parse_class_list(self.classes)
        self._known = parse_class_list(self.known_classes)
        check_probability("min_confidence", self.min_confidence)
        ov = check_probability("overlap", self.overlap)
        if ov == 0:
            raise ValueError("overlap must be > 0 (0 would suppress every candidate); 0.5 suppresses mostly covered ones")
        check_nonneg("box_margin_px", self.box_margin_px)
        if self.core_cells is not None:
            check_int("core_cells", self.core_cells, minimum=0)
        check_nonneg("match_px", self.match_px)
        if self.merge_px is not None:
            check_nonneg("merge_px", self.merge_px)
        if check_positive("switch_ratio", self.switch_ratio) < 1:
            raise ValueError(f"switch_ratio must be >= 1, got {self.switch_ratio}")
        check_probability("score_decay", self.score_decay)
        check_int("confirm_frames", self.confirm_frames, minimum=1)
        check_int("max_coast_frames", self.max_coast_frames, minimum=0)
        check_int("max_detection_age", self.max_detection_age, minimum=0)
        sm = check_nonneg("smoothing", self.smoothing)
        if sm >= 1:
            raise ValueError(f"smoothing must be in [0, 1), got {sm}")
        check_int("cell_size_px", self.cell_size_px, minimum=1)
        if self.image_wh is not None:
            if len(self.image_wh) != 2:
                raise ValueError(f"image_wh must be (width, height), got {self.image_wh!r}")
            check_int("image_wh[0] (width)", self.image_wh[0], minimum=1)
            check_int("image_wh[1] (height)", self.image_wh[1], minimum=1)
        if self.interpreter is not None and not callable(getattr(self.interpreter, "interpret", None)):
            raise TypeError(f"interpreter must be a PerplexityInterpreter, got {type(self.interpreter).__name__}")

    def reset(self) -> "HybridFocus":
        """Forget the target, the stored detections and the goals."""
        self._track: _Track | None = None
        self._dets: Detections | None = None
        self._dets_age = -1
        self._next_id = 0
        self.last_: HybridDecision | None = None
        self.goals_: list[FocusPoint] = []
        self.n_frames_ = 0
        return self

    # -- inputs -------------------------------------------------------------------------

    def _candidates(self, candidates: Any, stamp_ns: int | None) -> tuple[list[FocusGroup], np.ndarray | None, int, int, tuple[int, int] | None]:
        """-> groups, per-cell weights, cell size, stamp, grid shape."""
        s = int(self.cell_size_px)
        if isinstance(candidates, PerplexityMap):
            if self.interpreter is None:
                self.interpreter = PerplexityInterpreter(image_wh=self.image_wh)
            candidates = self.interpreter.interpret(candidates)
        if isinstance(candidates, Interpretation):
            stamp = candidates.focus.stamp_ns if stamp_ns is None else stamp_ns
            s = candidates.cell_size_px or s
            vol = candidates.volume if candidates.volume.size else None
            shape = candidates.accepted.shape if candidates.accepted.size else None
            return list(candidates.groups), vol, s, check_int("stamp_ns", stamp), shape
        if candidates is None:
            groups: list[FocusGroup] = []
        elif isinstance(candidates, FocusGroup):
            groups = [candidates]
        elif isinstance(candidates, Sequence) and all(isinstance(g, FocusGroup) for g in candidates):
            groups = list(candidates)
        else:
            raise TypeError(
                "candidates must be an Interpretation, a PerplexityMap, a list of FocusGroup (best first) or None, "
                f"got {type(candidates).__name__}"
            )
        if stamp_ns is None:
            raise ValueError("stamp_ns is needed when the candidates are a list of groups (an Interpretation carries it)")
        return groups, None, s, check_int("stamp_ns", stamp_ns), None

    def _grid_shape(self, groups: list[FocusGroup], shape: tuple[int, int] | None, s: int) -> tuple[int, int]:
        if shape is not None:
            return shape
        if self.image_wh is not None:
            return grid_shape(self.image_wh, s)
        cells = [g.cells for g in groups if g.cells.size]
        if not cells:
            return (0, 0)
        mx = np.concatenate(cells).max(axis=0) + 1
        return int(mx[0]), int(mx[1])

    def _detections_now(self, detections: Detections | None, motion: ImageMotion) -> tuple[Detections | None, int]:
        """The detections this frame uses and their age, without storing them: fresh ones above
        ``min_confidence`` (age 0), else the stored ones a frame older and moved by the
        ego-motion, until older than ``max_detection_age`` (None, -1: none at hand)."""
        if detections is not None:
            if not isinstance(detections, Detections):
                raise TypeError(f"detections must be a hybridfocus.types.Detections or None, got {type(detections).__name__}")
            return detections[np.flatnonzero(detections.confidence >= float(self.min_confidence))], 0
        if self._dets is None or self._dets_age + 1 > self.max_detection_age:
            return None, -1
        dets = self._dets
        if len(dets) and not motion.is_identity:
            moved = motion.apply_box(dets.xyxy.astype(np.float64))
            dets = Detections(moved.astype(np.float32), dets.confidence, dets.class_id, dets.class_names)
        return dets, self._dets_age + 1

    def _update_detections(self, detections: Detections | None, motion: ImageMotion) -> tuple[Detections, int]:
        self._dets, self._dets_age = self._detections_now(detections, motion)
        if self._dets is None:
            return Detections.empty(), -1
        return self._dets, self._dets_age

    def known_coverage_preview(self, detections: Detections | None, ego_motion: Any, grid: tuple[int, int],
                               cell_size_px: int) -> np.ndarray | None:
        """Per cell (``grid``), the fraction inside the known objects' boxes (grown by
        ``box_margin_px``) that :meth:`decide` with these arguments would use, without changing
        any state; None when no known object is at hand."""
        dets, _ = self._detections_now(detections, as_image_motion(ego_motion))
        known = dets[np.flatnonzero(self._known_mask(dets))] if dets is not None and len(dets) else None
        if known is None or not len(known):
            return None
        return known_coverage(known.xyxy, grid, int(cell_size_px), self.image_wh, self.box_margin_px)

    def known_cover(self, cells: np.ndarray, coverage: np.ndarray, weights: np.ndarray | None = None) -> float:
        """How much of a candidate the known boxes cover: the larger :func:`group_coverage` of
        all its cells and of its :func:`core_cells` (within ``core_cells`` of its peak; weights:
        the interpreter's volume), so that a known object is known both when its novelty spills
        over the ground around its box and when its peak lies on the box's rim."""
        w = weights if weights is not None and weights.shape == coverage.shape else None
        whole = group_coverage(cells, coverage, w)
        if self.core_cells is None:
            return whole
        return max(whole, group_coverage(core_cells(cells, w, self.core_cells), coverage, w))

    def _known_mask(self, dets: Detections) -> np.ndarray:
        if self._known is None or not len(dets):
            return np.ones(len(dets), bool)
        ids = match_class_ids(dets.class_names, self._known)
        return np.isin(dets.class_id, ids)

    # -- the decision ---------------------------------------------------------------------

    def update(
        self,
        candidates: Interpretation | PerplexityMap | Sequence[FocusGroup] | None,
        detections: Detections | None = None,
        ego_motion: ImageMotion | tuple[float, float] | np.ndarray | None = None,
        *,
        stamp_ns: int | None = None,
    ) -> FocusPoint:
        """Decide the focus of one frame (see the module notes); returns :attr:`HybridDecision.focus`.

        Parameters
        ----------
        candidates : Interpretation, PerplexityMap, list of FocusGroup, or None
            The frame's bottom-up groups, best first (an :class:`Interpretation` also gives the
            cell volumes used as weights, the cell size and the stamp; a :class:`PerplexityMap`
            is interpreted first).
        detections : Detections or None
            Detector output for this frame's image; ``None`` when the detector did not run on it
            (stored detections are moved by the ego-motion and reused). ``Detections.empty()``
            means it ran and found nothing.
        ego_motion : ImageMotion, (dx_px, dy_px), (2, 3) matrix, or None
            Image motion from the previous frame to this one; None means none.
        stamp_ns : int, optional
            Frame stamp (required for a list of groups).

        Returns
        -------
        FocusPoint
        """
        return self.decide(candidates, detections, ego_motion, stamp_ns=stamp_ns).focus

    def decide(
        self,
        candidates: Interpretation | PerplexityMap | Sequence[FocusGroup] | None,
        detections: Detections | None = None,
        ego_motion: ImageMotion | tuple[float, float] | np.ndarray | None = None,
        *,
        stamp_ns: int | None = None,
    ) -> HybridDecision:
        """Like :meth:`update`, returning everything that went into the decision."""
        motion = as_image_motion(ego_motion)
        groups, weights, s, stamp, shape = self._candidates(candidates, stamp_ns)
        self.n_frames_ += 1
        dets, age = self._update_detections(detections, motion)
        checked = age >= 0
        src = "hybrid" if checked else "bottom_up"

        # the previous target, moved into this frame
        track = self._track
        pred_box = pred_xy = None
        if track is not None:
            track.box = motion.apply_box(track.box)
            track.xy = motion.apply(track.xy)
            track.points = motion.apply(track.points)
            pred_box, pred_xy = track.box.copy(), track.xy.copy()

        # suppression of known objects
        grid = self._grid_shape(groups, shape, s)
        known = dets[np.flatnonzero(self._known_mask(dets))] if len(dets) else dets
        n = len(groups)
        cover = np.zeros(n)
        by = [""] * n
        cov_map = None
        if len(known) and n:
            cov_map = known_coverage(known.xyxy, grid, s, self.image_wh, self.box_margin_px)
            for i, g in enumerate(groups):
                cover[i] = self.known_cover(g.cells, cov_map, weights)
                if cover[i] > 0:
                    by[i] = known.labels[best_detection(known, g.box_xyxy_px)]
        suppressed = cover >= float(self.overlap)
        free = [g for g, sup in zip(groups, suppressed) if not sup]

        def result(focus: FocusPoint, decision: str, new_goal: bool = False) -> HybridDecision:
            t = self._track
            out = HybridDecision(
                focus=focus,
                decision=decision,
                candidates=groups,
                coverage=cover,
                suppressed=suppressed,
                suppressed_by=by,
                detections=dets,
                detections_age=age,
                motion=motion,
                predicted_box_xyxy_px=pred_box,
                predicted_xy_px=pred_xy,
                target_id=-1 if t is None else t.ident,
                target_frames=0 if t is None else t.hits,
                new_goal=new_goal,
            )
            self.last_ = out
            return out

        # top-down task first
        if self._classes is not None and len(dets):
            pts = top_down_focus_points(dets, stamp, self._classes, rank="priority", max_points=1, cell_size_px=s, image_wh=self.image_wh)
            if pts:
                p = pts[0]
                focus = FocusPoint(p.xy_px, p.score, "top_down", stamp, p.region_cells, p.box_xyxy_px, p.label, "object_of_interest")
                return result(focus, "object_of_interest")

        # a known object over the predicted target (its cells, moved by the ego-motion) inhibits it
        inhibited: tuple[str, np.ndarray | None] | None = None
        if track is not None and len(known) and track.points.size:
            inside = points_in_boxes(track.points, known.xyxy, float(self.box_margin_px))
            if inside.mean() >= float(self.overlap):
                k = best_detection(known, track.box)
                inhibited = (known.labels[k], known.xyxy[k].astype(np.float64))
                self._track = track = None
        if track is not None and self.image_wh is not None and not inside_image(track.xy, self.image_wh):
            self._track = track = None

        regions = merge_regions(free, self.merge_px)
        ratio = float(self.switch_ratio)
        if track is not None:
            grown = track.box + np.array([-1.0, -1.0, 1.0, 1.0]) * float(self.match_px)
            agree = [boxes_meet(r.box, grown) for r in regions]
            matched = [r for r, ok in zip(regions, agree) if ok]
            rival = next((r for r, ok in zip(regions, agree) if not ok), None)  # strongest other region
            if matched:
                m = matched[0]  # the strongest agreeing region
                ref = max(m.score, track.score) if track.confirmed else m.score
                if rival is None or rival.score <= ratio * ref:
                    a = float(self.smoothing)
                    track.xy = (1.0 - a) * m.xy + a * track.xy
                    track.box = (1.0 - a) * m.box + a * track.box
                    track.cells = m.cells
                    track.points = cell_centres_xy_px(m.cells[:, 0], m.cells[:, 1], s)
                    track.score = max(m.score, float(self.score_decay) * track.score)
                    track.hits += 1
                    track.misses = 0
                    return self._target_result(result, track, stamp, src)
            elif track.confirmed and track.misses < int(self.max_coast_frames) and (rival is None or rival.score <= ratio * track.score):
                # nothing supports the target in this frame: hold it at its prediction
                track.misses += 1
                track.score *= float(self.score_decay)
                track.cells = cells_of_points(track.points, s, grid)
                return self._target_result(result, track, stamp, src)
            self._track = track = None
        best = regions[0] if regions else None
        if best is not None:
            self._track = track = _Track(self._next_id, best.xy.copy(), best.box.copy(), best.cells, cell_centres_xy_px(best.cells[:, 0], best.cells[:, 1], s), best.score)
            self._next_id += 1
            return self._target_result(result, track, stamp, src)
        if suppressed.any():
            i = int(np.flatnonzero(suppressed)[0])
            g = groups[i]
            k = best_detection(known, g.box_xyxy_px)
            box = None if k is None else known.xyxy[k].astype(np.float64)
            focus = FocusPoint(None, 0.0, "none", stamp, g.cells, box, by[i], "known_object")
            return result(focus, "known_object")
        if inhibited is not None:
            focus = FocusPoint(None, 0.0, "none", stamp, box_xyxy_px=inhibited[1], label=inhibited[0], decision="known_object")
            return result(focus, "known_object")
        return result(FocusPoint(None, 0.0, "none", stamp, decision="none"), "none")

    def wants_detection(
        self,
        candidates: Interpretation | PerplexityMap | Sequence[FocusGroup] | None,
        ego_motion: ImageMotion | tuple[float, float] | np.ndarray | None = None,
    ) -> bool:
        """Would this frame start a new target on a region no fresh detection has checked?

        Changes nothing. True when no detections are stored, or when, with the stored detections
        moved by ``ego_motion``, :meth:`decide` would start a new target (by the same rules), or
        a confirmed target's agreeing region is ``switch_ratio`` times more curious than its
        running score (something new came into view there). A pipeline that runs its detector only
        every N frames calls this to run it at once in that case, so a known object that has just
        come into view is not taken for a new target while the detections are stale.

        Parameters
        ----------
        candidates : Interpretation, list of FocusGroup, or None
            This frame's groups (a PerplexityMap counts as "yes": it is interpreted only in
            :meth:`decide`).
        ego_motion : ImageMotion, (dx_px, dy_px), (2, 3) matrix, or None
            Image motion since the previous frame.

        Returns
        -------
        bool
        """
        if self._dets is None or isinstance(candidates, PerplexityMap):
            return True
        motion = as_image_motion(ego_motion)
        if isinstance(candidates, Interpretation):
            groups, weights, s, shape = list(candidates.groups), candidates.volume, candidates.cell_size_px or int(self.cell_size_px), candidates.accepted.shape
        else:
            groups, weights, s, shape = self._candidates(candidates, 0)[0], None, int(self.cell_size_px), None
        if not groups:
            return False
        dets = self._dets
        known = dets[np.flatnonzero(self._known_mask(dets))] if len(dets) else dets
        free = groups
        if len(known):
            boxes = motion.apply_box(known.xyxy.astype(np.float64))
            grid = self._grid_shape(groups, shape if shape and all(shape) else None, s)
            cov = known_coverage(boxes, grid, s, self.image_wh, self.box_margin_px)
            free = [g for g in groups if self.known_cover(g.cells, cov, weights) < float(self.overlap)]
        regions = merge_regions(free, self.merge_px)
        if not regions:
            return False
        t = self._track
        if t is None:
            return True
        grown = motion.apply_box(t.box) + np.array([-1.0, -1.0, 1.0, 1.0]) * float(self.match_px)
        ratio = float(self.switch_ratio)
        agree = [boxes_meet(r.box, grown) for r in regions]
        rival = next((r for r, ok in zip(regions, agree) if not ok), None)
        matched = next((r for r, ok in zip(regions, agree) if ok), None)
        if matched is not None:
            if t.confirmed and matched.score > ratio * t.score:
                return True  # a sudden surge of curiosity on the target: something came into view there
            ref = max(matched.score, t.score) if t.confirmed else matched.score
            return rival is not None and rival.score > ratio * ref
        if t.confirmed and t.misses < int(self.max_coast_frames) and (rival is None or rival.score <= ratio * t.score):
            return False  # the target would be held at its prediction
        return rival is not None

    def _target_result(self, result: Any, track: _Track, stamp: int, src: str) -> HybridDecision:
        new_goal = False
        if not track.confirmed and track.hits >= int(self.confirm_frames):
            track.confirmed = True
            new_goal = True
        decision = "novel_target" if track.confirmed else "tracking"
        box = track.box.copy()
        if self.image_wh is not None:  # the track's box, moved by the ego-motion, may reach past the border
            box[[0, 2]] = np.clip(box[[0, 2]], 0.0, float(self.image_wh[0]))
            box[[1, 3]] = np.clip(box[[1, 3]], 0.0, float(self.image_wh[1]))
        focus = FocusPoint(track.xy.copy(), track.score, src, stamp, track.cells, box, "", decision)
        if new_goal:
            self.goals_.append(focus)
        return result(focus, decision, new_goal)

    @property
    def target_(self) -> dict[str, Any] | None:
        """The target being held: id, position, box, frames held, confirmed; None without one."""
        t = self._track
        if t is None:
            return None
        return {"id": t.ident, "xy_px": t.xy.copy(), "box_xyxy_px": t.box.copy(), "frames": t.hits, "confirmed": t.confirmed}

    def __repr__(self) -> str:
        return (
            f"HybridFocus(classes={self.classes!r}, overlap={self.overlap}, box_margin_px={self.box_margin_px}, "
            f"match_px={self.match_px}, merge_px={self.merge_px}, confirm_frames={self.confirm_frames}, max_coast_frames={self.max_coast_frames})"
        )


