"""Hybrid perception pipeline (L2): bottom-up curiosity + detector + ego-motion -> hybrid focus.

Per frame, :meth:`HybridPipeline.step`:

1. runs the bottom-up pipeline (:class:`~hybridfocus.pipeline.BottomUpPipeline`): words, topic
   model, refinement, the topic perplexity of the *described* frame (the previous one, as ROST
   does) and the interpreter's ranked groups;
2. estimates the ego-motion from the previously described frame to this one (an
   :class:`~hybridfocus.egomotion.EgoMotionSource`: odometry, recorded shifts, or phase
   correlation of the images);
3. runs the detector on the described frame's image every ``detect_every`` described frames,
   and in between when a new target would start on a region no detection has checked (stored
   detections are moved by the ego-motion in between);
4. asks :class:`~hybridfocus.focus.hybrid.HybridFocus` for the focus and the decision.

Everything refers to the described frame, so detections, perplexity and the image agree. The
detector is injected (anything with ``detect(image_bgr) -> Detections``); no I/O happens here
and the stage clock is injected.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any, Callable, Protocol, runtime_checkable

import numpy as np

from ._validation import check_image_bgr, check_int
from .egomotion import EgoMotionSource, ImageMotion, PhaseCorrelationMotion
from .focus.hybrid import HybridDecision, HybridFocus
from .focus.interpreter import Interpretation
from .pipeline import BottomUpPipeline, StepResult, build_bottom_up_pipeline
from .types import Detections, FocusPoint

__all__ = ["HYBRID_STAGES", "Detector", "HybridStepResult", "HybridPipeline", "build_hybrid_pipeline"]

#: stages the hybrid pipeline adds to ``StepResult.timings_ms``
HYBRID_STAGES = ("motion", "detect", "hybrid")


@runtime_checkable
class Detector(Protocol):
    """What the pipeline needs from a detector (:mod:`hybridfocus.detect`)."""

    def detect(self, image_bgr: np.ndarray) -> Detections: ...


@dataclass(frozen=True, eq=False)
class HybridStepResult(StepResult):
    """A :class:`~hybridfocus.pipeline.StepResult` with the hybrid focus in ``focus``, plus:

    Attributes
    ----------
    bottom_up_focus : FocusPoint or None
        What the bottom-up interpreter alone chose for the described frame.
    hybrid : HybridDecision or None
        The hybrid focus's candidates, suppression, predicted ROI and decision; None for frame 0.
    detections : Detections or None
        Detections of the described frame when the detector ran in this step, else None.
    motion : ImageMotion or None
        Ego-motion from the previously described frame to this one.
    detected : Detections or None
        The boxes as the detector gave them, on the image of ``detected_stamp_ns``: the same as
        ``detections`` when the detector ran inline; with the detector beside the loop, the
        earlier frame's boxes before they were moved to this one (what a map places, with the
        pose and scan of that earlier time).
    detected_stamp_ns : int or None
        The stamp of the image ``detected`` was found on.
    """

    bottom_up_focus: FocusPoint | None = None
    hybrid: HybridDecision | None = None
    detections: Detections | None = None
    motion: ImageMotion | None = None
    detected: Detections | None = None
    detected_stamp_ns: int | None = None

    @property
    def decision(self) -> str:
        """The hybrid decision of this step (``none`` before the first described frame)."""
        return self.hybrid.decision if self.hybrid is not None else "none"


class HybridPipeline:
    """Bottom-up pipeline, detector and ego-motion combined by a :class:`HybridFocus`.

    Parameters
    ----------
    bottom_up : BottomUpPipeline
        The curiosity loop; its interpreter's groups are the candidates.
    hybrid : HybridFocus, optional
        Default ``HybridFocus()``; its ``image_wh`` is set from the first frame when unset.
    detector : Detector, optional
        ``detect(image_bgr) -> Detections``. Without one the focus is the bottom-up candidate,
        still motion-corrected (source ``bottom_up``).
    motion : EgoMotionSource, optional
        ``update(stamp_ns, image_bgr) -> ImageMotion``; default
        :class:`~hybridfocus.egomotion.PhaseCorrelationMotion` (estimated from the images).
    detect_every : int
        Run the detector at least on every this many described frames (default 3; 1: every
        frame); the count restarts whenever it runs.
    detect_new_targets : bool
        Also run it, between those frames, when the hybrid focus would otherwise start a new
        target on a region the stored detections have not checked
        (:meth:`HybridFocus.wants_detection`), so that a known object just come into view is
        recognised before it is tracked (default True).
    detect_beside : bool
        Run the detector on a worker thread beside the loop (default False: inline). A request
        for described frame *i* is sent to the worker in the step frame *i* comes in (one step
        before it is described) and consumed at frame *i* + ``detect_every`` (waiting for it
        there if it is not done), its boxes moved by the ego-motion from frame *i* to that frame.
        A new target on a region no detection has checked is still checked at once
        (``detect_new_targets``): with that early request's result when there is one for the
        frame, else inline. Fixed frames in, fixed frames out: file inputs stay deterministic.
    revote_known : bool
        When the bottom-up focus lies on a known object (its region at least the hybrid focus's
        ``overlap`` inside the known boxes it will use), the channels vote again without those
        cells (:meth:`~hybridfocus.pipeline.BottomUpPipeline.revote`) and their groups join the
        candidates after the known one, which is suppressed as always: the top-down knowledge
        steers the bottom-up vote to what else is new. The leading channel's other groups are
        then no candidates: they passed no gate of their own (the frame's opened on the known
        object), and in `bench/hybrid.py`'s scenes where only a known object appears they kept a
        target on the view's entering border in 312 of 320 frames. What the vote without the
        known object finds is what else stands out. The vote is also asked when the gate is shut
        while known objects are in view: a known object and a new one that stand out alike
        leave neither standing alone, and without the known one the new one may (in the same
        bench's mixed scenes a known cat and a new crate kept the gate shut in 35 of 40 frames)
        (default True; False: the leading channel's groups are the candidates, as they are where
        the bottom-up pipeline cannot vote again).
    clock : callable returning float seconds
        Times the added stages (default ``time.perf_counter``; ``detect`` is the time spent
        waiting for the detector).

    Attributes
    ----------
    n_detections_ : int
        Times the detector ran.
    n_revotes_ : int
        Frames whose candidates gained a vote without the known objects (``revote_known``).
    """

    def __init__(
        self,
        bottom_up: BottomUpPipeline,
        hybrid: HybridFocus | None = None,
        detector: Detector | None = None,
        motion: EgoMotionSource | None = None,
        *,
        detect_every: int = 3,
        detect_new_targets: bool = True,
        detect_beside: bool = False,
        revote_known: bool = True,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        if not callable(getattr(bottom_up, "step", None)):
            raise TypeError(f"bottom_up must be a BottomUpPipeline (with step()), got {type(bottom_up).__name__}")
        self.bottom_up = bottom_up
        self.hybrid = HybridFocus() if hybrid is None else hybrid
        if not callable(getattr(self.hybrid, "decide", None)):
            raise TypeError(f"hybrid must be a HybridFocus, got {type(self.hybrid).__name__}")
        if detector is not None and not callable(getattr(detector, "detect", None)):
            raise TypeError(f"detector must have detect(image_bgr) -> Detections, got {type(detector).__name__}")
        self.detector = detector
        self.motion = PhaseCorrelationMotion() if motion is None else motion
        if not callable(getattr(self.motion, "update", None)):
            raise TypeError(f"motion must have update(stamp_ns, image_bgr) -> ImageMotion, got {type(self.motion).__name__}")
        self.detect_every = check_int("detect_every", detect_every, minimum=1)
        self.detect_new_targets = bool(detect_new_targets)
        self.detect_beside = bool(detect_beside)
        self.revote_known = bool(revote_known)
        self.n_revotes_ = 0
        self._pool: Any = None
        # a request on the worker: (future, frame it describes, that frame's stamp, motion since then, frame it is used at)
        self._pending: tuple[Any, int, int, ImageMotion, int] | None = None
        # a request sent a step early, with the frame as it came in, before it is described:
        # (future, input frame); taken over when that frame is described
        self._ahead: tuple[Any, int] | None = None
        self._latest_detected = -1  # described frame of the newest detections handed to the hybrid focus
        if not callable(clock):
            raise TypeError("clock must be a callable returning seconds")
        self.clock = clock
        self.n_detections_ = 0
        self._since_detection: int | None = None  # described frames since the detector last ran
        self._prev: tuple[int, np.ndarray] | None = None

    @property
    def model(self) -> Any:
        """The bottom-up pipeline's topic model (for callers that read its cell size)."""
        return self.bottom_up.model

    @property
    def n_frames_(self) -> int:
        return int(getattr(self.bottom_up, "n_frames_", 0))

    def step(self, image_bgr: np.ndarray, stamp_ns: int) -> HybridStepResult:
        """Process one frame (see the module notes).

        Parameters
        ----------
        image_bgr : ndarray, shape (H, W, 3), uint8
            The frame, BGR.
        stamp_ns : int
            Its timestamp, increasing.

        Returns
        -------
        HybridStepResult
            ``focus`` is the hybrid focus of the described frame (``focus.decision`` set).
        """
        check_image_bgr("image_bgr", image_bgr)
        r = self.bottom_up.step(image_bgr, stamp_ns)
        if self.hybrid.image_wh is None:
            h, w = image_bgr.shape[:2]
            self.hybrid.image_wh = (w, h)
        described = self._described_image(r, image_bgr)
        self._prev = (int(r.frame_index), image_bgr)
        timings = dict(r.timings_ms)
        if r.perplexity is None or described is None:
            for k in HYBRID_STAGES:
                timings[k] = 0.0
            none = FocusPoint(None, 0.0, "none", int(stamp_ns), decision="none")
            return _result(r, none, timings, bottom_up_focus=r.focus)
        stamp = int(r.perplexity.stamp_ns)
        clock = self.clock
        t0 = clock()
        motion = self.motion.update(stamp, described)
        t1 = clock()
        dets = None
        detected: tuple[Detections, int] | None = None
        candidates = r.interpretation if r.interpretation is not None else r.perplexity
        if self.detector is not None and self.detect_beside:
            dets, detected = self._detect_beside(described, int(r.perplexity_frame), stamp, motion, candidates)
            self._request_ahead(int(r.frame_index), image_bgr)
        elif self.detector is not None:
            if self._due() or (self.detect_new_targets and self.hybrid.wants_detection(candidates, motion)):
                dets = self._detect(described)
                detected = (dets, stamp)
                self.n_detections_ += 1
                self._since_detection = 0
            else:
                self._since_detection += 1
        if self.revote_known and isinstance(candidates, Interpretation):
            candidates = self._revote_known(candidates, dets, motion)
        t2 = clock()
        decision = self.hybrid.decide(candidates, dets, motion, stamp_ns=stamp)
        t3 = clock()
        timings["motion"] = (t1 - t0) * 1e3
        timings["detect"] = (t2 - t1) * 1e3
        timings["hybrid"] = (t3 - t2) * 1e3
        timings["total"] = timings.get("total", 0.0) + (t3 - t0) * 1e3
        extra = {} if detected is None else {"detected": detected[0], "detected_stamp_ns": int(detected[1])}
        return _result(r, decision.focus, timings, bottom_up_focus=r.focus, hybrid=decision, detections=dets, motion=motion,
                       **extra)

    def _revote_known(self, interp: Interpretation, dets: Detections | None, motion: ImageMotion) -> Interpretation:
        """The channels' vote without the known objects' cells, when the bottom-up focus lies on
        a known object (as the hybrid focus will judge it) or when the gate is shut while known
        objects are in view: the candidates are then the known groups (suppressed as always) and
        that vote's groups, what else is new in the frame if anything passes its gate."""
        f = interp.focus
        if not interp.accepted.size or interp.warming_up:
            return interp
        shut = not f.has_focus
        if not shut and (f.region_cells is None or not len(f.region_cells)):
            return interp
        grid = interp.accepted.shape
        cov = self.hybrid.known_coverage_preview(dets, motion, grid, interp.cell_size_px or self.hybrid.cell_size_px)
        if cov is None or not cov.any():
            return interp

        def on_known(cells: np.ndarray) -> bool:  # as the hybrid focus will suppress it
            return self.hybrid.known_cover(cells, cov, interp.volume) >= float(self.hybrid.overlap)

        if not shut and not on_known(f.region_cells):
            return interp
        other = self.bottom_up.revote(cov > 0) if callable(getattr(self.bottom_up, "revote", None)) else None
        if other is None:  # no vote to repeat (no summed channels): the groups as they are
            return interp
        known = [g for g in interp.groups if on_known(g.cells)]
        if not other.focus.has_focus or not other.groups:
            return interp if shut else replace(interp, groups=known)
        self.n_revotes_ += 1
        vol = np.where(np.isfinite(other.volume), other.volume, interp.volume) if other.volume.shape == grid else interp.volume
        return replace(interp, groups=known + list(other.groups), volume=vol)

    def _detect_beside(self, image: np.ndarray, frame: int, stamp_ns: int, motion: ImageMotion,
                       candidates: Any) -> tuple[Detections | None, tuple[Detections, int] | None]:
        """Collect the worker's detections when they are due here, check a new target at once
        (inline: it must be recognised before it is tracked), and send the next periodic request.
        Returns the detections for this frame and ``(boxes as detected, their image's stamp)``."""
        dets = None
        detected = None
        if self._pending is not None:
            fut, asked_at, asked_stamp, since, use_at = self._pending
            since = since.then(motion)
            if frame >= use_at:
                self._pending = None  # before the result: a detector that raised once must not fail every later step
                found = fut.result()
                if asked_at > self._latest_detected:  # not superseded by a newer inline check
                    dets = _moved(found, since, self.hybrid.image_wh)
                    detected = (found, asked_stamp)
                    self._latest_detected = asked_at
            else:
                self._pending = (fut, asked_at, asked_stamp, since, use_at)
        ahead = self._ahead if self._ahead is not None and self._ahead[1] == frame else None
        if self._ahead is not None and self._ahead[1] <= frame:
            self._ahead = None  # taken now, or sent for a frame that was never described
        # the collected detections are older than this frame: a new target is checked on this one
        # (with the request sent for it a step early, when there is one: the same image)
        if self.detect_new_targets and self.hybrid.wants_detection(candidates, motion):
            dets = ahead[0].result() if ahead is not None else self._detect(image)
            self.n_detections_ += 1
            self._latest_detected = frame
            self._since_detection = 0
            return dets, (dets, stamp_ns)
        if self._pending is None and self._due():
            fut = ahead[0] if ahead is not None else self._submit(image)
            self._pending = (fut, frame, stamp_ns, ImageMotion.identity(motion.source, 1.0), frame + self.detect_every)
            self.n_detections_ += 1
            self._since_detection = 0
        else:
            self._since_detection = 0 if self._since_detection is None else self._since_detection + 1
        return dets, detected

    def _submit(self, image: np.ndarray) -> Any:
        """A detection of ``image`` on the worker thread (started on first use); the image is the
        caller's, so the worker gets its own copy."""
        if self._pool is None:
            from concurrent.futures import ThreadPoolExecutor

            self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="hybridfocus-detector")
        return self._pool.submit(self._detect, image.copy())

    def _detect(self, image: np.ndarray) -> Detections:
        """The detector's result, which must be a Detections (None read as "not run" before)."""
        dets = self.detector.detect(image)
        if not isinstance(dets, Detections):
            raise TypeError(f"{type(self.detector).__name__}.detect() returned {type(dets).__name__}, not Detections; "
                            "return Detections.empty(class_names) when nothing is found")
        return dets

    def _due(self) -> bool:
        """Whether the next described frame is due for a periodic detection."""
        return self._since_detection is None or self._since_detection + 1 >= self.detect_every

    def _request_ahead(self, frame: int, image: np.ndarray) -> None:
        """Send the request the next step will make for the input ``frame`` now, a loop iteration
        early: the frame is described (and its request decided) one step after it came in, and by
        then the worker has had that step's time on it. Sent only when the next step's rule will
        ask for it (no request in flight by then, and due); a new-target check that comes first
        takes its result too, so the results stay those of requests at the described frames."""
        if self._ahead is not None:
            return
        free = self._pending is None or frame >= self._pending[4]  # collected before the next step decides
        if free and self._due():
            self._ahead = (self._submit(image), frame)

    def close(self) -> None:
        """Stop the detector worker (waiting for a request in flight); the pipeline can still step."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        self._pending = None
        self._ahead = None

    def __getstate__(self) -> dict:
        # for a checkpoint: no worker thread; a request in flight is waited for and kept as done
        state = dict(self.__dict__)
        state["_pool"] = None
        if self._pending is not None:
            fut, *rest = self._pending
            state["_pending"] = (_Done(fut.result()), *rest)
        if self._ahead is not None:
            fut, *rest = self._ahead
            state["_ahead"] = (_Done(fut.result()), *rest)
        return state

    def __del__(self) -> None:
        pool = getattr(self, "_pool", None)
        if pool is not None:
            pool.shutdown(wait=False)

    def _described_image(self, r: StepResult, image_bgr: np.ndarray) -> np.ndarray | None:
        if r.perplexity_frame is None:
            return None
        if r.perplexity_frame == r.frame_index:
            return image_bgr
        if self._prev is not None and self._prev[0] == r.perplexity_frame:
            return self._prev[1]
        return None

    def __repr__(self) -> str:
        det = "none" if self.detector is None else type(self.detector).__name__
        return f"HybridPipeline({self.bottom_up!r}, {self.hybrid!r}, detector={det}, motion={self.motion!r}, detect_every={self.detect_every})"


class _Done:
    """A finished detector request (what a checkpoint keeps of a future)."""

    def __init__(self, value: Detections) -> None:
        self.value = value

    def result(self) -> Detections:
        return self.value


def _moved(dets: Detections, motion: ImageMotion, image_wh: tuple[int, int] | None) -> Detections:
    """Detections of an earlier frame moved by the ego-motion since (clipped to the image; boxes moved out are dropped)."""
    if len(dets) == 0 or motion.is_identity:
        return dets
    box = motion.apply_box(dets.xyxy.astype(np.float64))
    if image_wh is not None:
        w, h = image_wh
        box[:, [0, 2]] = np.clip(box[:, [0, 2]], 0, w)
        box[:, [1, 3]] = np.clip(box[:, [1, 3]], 0, h)
    keep = (box[:, 2] > box[:, 0]) & (box[:, 3] > box[:, 1])
    return Detections(box[keep].astype(np.float32), dets.confidence[keep], dets.class_id[keep], dets.class_names)


def _result(r: StepResult, focus: FocusPoint, timings: dict[str, float], **extra: Any) -> HybridStepResult:
    return HybridStepResult(
        r.frame_index,
        r.stamp_ns,
        focus,
        r.perplexity,
        r.perplexity_frame,
        r.interpretation,
        r.n_words,
        r.n_resamples,
        timings,
        r.novelty,
        r.origin_px,
        **extra,
    )


def build_hybrid_pipeline(
    detector: Detector | None = None,
    *,
    classes: Any = None,
    detect_every: int = 3,
    detect_new_targets: bool = True,
    detect_beside: bool = False,
    revote_known: bool = True,
    motion: EgoMotionSource | None = None,
    bottom_up_motion: EgoMotionSource | None = None,
    hybrid_kwargs: dict[str, Any] | None = None,
    clock: Callable[[], float] = time.perf_counter,
    **bottom_up_kwargs: Any,
) -> HybridPipeline:
    """Build the default hybrid pipeline around :func:`~hybridfocus.pipeline.build_bottom_up_pipeline`.

    Parameters
    ----------
    detector : Detector, optional
        E.g. ``hybridfocus.detect.load_detector()`` (the shipped NanoDet).
    classes : str, int, iterable, or None
        Objects of interest (top-down task), checked against ``detector.class_names`` now.
    detect_every : int
        Detector period in described frames.
    detect_new_targets : bool
        Run the detector at once before a new target starts (see :class:`HybridPipeline`).
    detect_beside : bool
        Run the detector on a worker thread beside the loop (see :class:`HybridPipeline`).
    revote_known : bool
        Vote again without the known objects when the bottom-up focus is on one (see
        :class:`HybridPipeline`).
    motion : EgoMotionSource, optional
        The hybrid focus's ego-motion (moving detections and targets between frames). Default:
        phase correlation of the images.
    bottom_up_motion : EgoMotionSource, optional
        The bottom-up loop's (its registration of the places; default: its own phase
        correlation). A fixed camera gives :class:`~hybridfocus.egomotion.NoMotion` to both.
    hybrid_kwargs : dict, optional
        More :class:`~hybridfocus.focus.hybrid.HybridFocus` parameters (``overlap``, ...).
    clock : callable
        Stage clock (shared with the bottom-up pipeline).
    **bottom_up_kwargs
        Passed to :func:`~hybridfocus.pipeline.build_bottom_up_pipeline`.

    Returns
    -------
    HybridPipeline

    Raises
    ------
    ValueError
        If a class of interest is unknown to the detector (with close matches).
    """
    hk = dict(hybrid_kwargs or {})
    # the detector's spellings for the user's (COCO's "tvmonitor" is NanoDet's "tv"), once, here
    aliases = dict(getattr(detector, "class_aliases", None) or {})
    classes = _spelled_as_detector(classes, aliases)
    if hk.get("known_classes") is not None:
        hk["known_classes"] = _spelled_as_detector(hk["known_classes"], aliases)
    if bottom_up_motion is not None:
        bottom_up_kwargs["motion"] = bottom_up_motion
    bottom_up = build_bottom_up_pipeline(clock=clock, **bottom_up_kwargs)
    hk.setdefault("cell_size_px", int(bottom_up.model.cell_size_px))
    hybrid = HybridFocus(classes=classes, **hk)
    names = tuple(getattr(detector, "class_names", ()) or ())
    if names:
        from .focus.top_down import match_class_ids

        if classes is not None:
            match_class_ids(names, classes)
        if hk.get("known_classes") is not None:
            match_class_ids(names, hk["known_classes"])
    return HybridPipeline(bottom_up, hybrid, detector, motion, detect_every=detect_every, detect_new_targets=detect_new_targets,
                          detect_beside=detect_beside, revote_known=revote_known, clock=clock)


def _spelled_as_detector(classes: Any, aliases: dict[str, str]) -> Any:
    """A class specification with each alias replaced by the detector's name for it."""
    if classes is None or not aliases:
        return classes
    from .focus.top_down import normalize_class_name, parse_class_list

    norm = {normalize_class_name(k): v for k, v in aliases.items()}
    return [norm.get(normalize_class_name(c), c) if isinstance(c, str) else c for c in parse_class_list(classes) or []]

