"""Perception pipeline (L2): words -> topic model -> perplexity -> interpreter -> focus.

No I/O here: frames come in as arrays, results go out as :class:`StepResult` objects, and
the clock that times the stages is injected (a callable returning seconds), so that tests
are deterministic.

Per frame, :meth:`BottomUpPipeline.step` does what ROST's realtime loop does:

1. extract the frame's visual words;
2. ``model.partial_fit(words)`` (the new words get random topics);
3. ``model.refine(...)`` within the time budget (or a fixed amount of work);
4. take the score map (``score``: a kind of :meth:`SpatioTemporalTopicModel.perplexity_map`)
   of the *previous* frame's cells, whose topics have had a full frame of refinement
   (``perplexity_of="previous"``; ``"current"`` uses the new frame);
5. feed it to the interpreter, which returns the bottom-up focus (and, for the
   :class:`~hybridfocus.focus.novelty.NoveltyInterpreter`, the frame's novelty).

For the place-novelty scores (``predictive_z``, ``predictive``, ``surprise``) the frames are registered: an
ego-motion source (phase correlation of the images by default) gives the image shift between
frames, accumulated into each frame's ``origin_px``, so that the model compares a cell with
what the same place showed before, also when the camera moves.

The focus of step t therefore refers to the image of frame t-1 (its ``stamp_ns`` says so);
frame 0 has no focus.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Protocol, runtime_checkable

import numpy as np

from ._validation import check_image_bgr, check_in, check_int, check_nonneg
from .focus.interpreter import Interpretation, PerplexityInterpreter
from .types import PERPLEXITY_KINDS, FocusPoint, PerplexityMap, WordObservations

__all__ = [
    "StepResult",
    "BottomUpPipeline",
    "build_bottom_up_pipeline",
    "STAGES",
    "FOCUS_MODES",
    "WordSource",
    "TopicModel",
    "PLACE_SCORES",
    "PRESETS",
    "INTERPRETERS",
]

#: score kinds that compare a cell with the same place earlier (they need registered frames)
PLACE_SCORES = ("predictive", "surprise", "predictive_z")

#: stage names in ``StepResult.timings_ms`` (plus ``total``)
STAGES = ("words", "register", "fit", "refine", "perplexity", "focus")
#: focus modes of ``hybridfocus run``: this module's loop alone, or with the detector and the
#: ego-motion in :class:`hybridfocus.hybrid_pipeline.HybridPipeline`
FOCUS_MODES = ("bottom-up", "hybrid")
#: the smallest frame side the loop takes, pixels
MIN_IMAGE_PX = 16


@runtime_checkable
class WordSource(Protocol):
    """What the pipeline needs from a word extractor."""

    vocabulary_size: int

    def extract(self, image_bgr: np.ndarray, stamp_ns: int) -> WordObservations: ...


@runtime_checkable
class TopicModel(Protocol):
    """What the pipeline needs from the topic model (``SpatioTemporalTopicModel``)."""

    def partial_fit(self, words: WordObservations, origin_px: Any = None) -> Any: ...

    def refine(self, n_sweeps: int | None = None, n_samples: int | None = None, time_budget_s: float | None = None) -> int: ...

    def perplexity_map(self, frame: int = -1, kind: str = "topic") -> PerplexityMap: ...


@dataclass(frozen=True, eq=False)
class StepResult:
    """What one pipeline step produced.

    Attributes
    ----------
    frame_index : int
        Index of the input frame (0-based, in the order given to the pipeline).
    stamp_ns : int
        Timestamp of the input frame.
    focus : FocusPoint
        Bottom-up focus; it refers to frame ``perplexity_frame`` (its ``stamp_ns``).
    perplexity : PerplexityMap or None
        Topic perplexity the focus came from; None when there was none yet (frame 0).
    perplexity_frame : int or None
        Index of the frame whose cells ``perplexity`` describes.
    interpretation : Interpretation or None
        The interpreter's groups, accepted cells and band.
    n_words : int
        Words extracted from the frame.
    n_resamples : int
        Word resamples done by the refinement.
    timings_ms : dict of str to float
        Milliseconds per stage (:data:`STAGES`) and ``total``, by the injected clock.
    novelty : float
        The described frame's novelty (the novelty interpreter's largest cell z-score); NaN
        without one (thesis interpreter, warm-up, frame 0).
    origin_px : ndarray, shape (2,), float64 or None
        The input frame's registered origin (accumulated ego-motion); None without registration.
    channel : str or None
        Which channel gave the focus: ``place`` (the score map), ``change``
        (:mod:`hybridfocus.focus.change`, when on), ``background``
        (:mod:`hybridfocus.focus.background`, when on) or ``hold`` (a focus kept by ``hold_z``); None
        without a focus, or without the change channel and the hold.
    """

    frame_index: int
    stamp_ns: int
    focus: FocusPoint
    perplexity: PerplexityMap | None
    perplexity_frame: int | None
    interpretation: Interpretation | None
    n_words: int
    n_resamples: int
    timings_ms: dict[str, float] = field(default_factory=dict)
    novelty: float = float("nan")
    origin_px: np.ndarray | None = None
    channel: str | None = None


class BottomUpPipeline:
    """The bottom-up curiosity loop of the seed thesis.

    Parameters
    ----------
    extractor : WordSource
        Turns a BGR frame into :class:`~hybridfocus.types.WordObservations`.
    model : TopicModel
        Online spatiotemporal topic model, built with ``extractor.vocabulary_size`` words.
    interpreter : PerplexityInterpreter or object with ``update(pmap) -> FocusPoint``, optional
        Default: ``PerplexityInterpreter()``. When it has ``interpret`` (the interpreter), the
        step also carries its groups. Its ``image_wh`` is set from the first frame if unset.
    refine_budget_s : float, optional
        Refinement time per frame in seconds (default 0.004). Ignored when ``refine_sweeps``
        or ``refine_samples`` is given.
    refine_sweeps, refine_samples : int, optional
        A fixed amount of refinement per frame instead of a time budget (deterministic).
    perplexity_of : {"previous", "current"}
        Whose cells' perplexity is interpreted after refining (default: the previous frame's).
    score : str
        The map kind the interpreter reads, one of :data:`~hybridfocus.types.PERPLEXITY_KINDS`
        (default ``topic``, the seed thesis's).
    motion : EgoMotionSource, optional
        Registers the frames for the place scores (``update(stamp_ns, image_bgr) ->
        ImageMotion``). Default for the place scores: phase correlation of the images
        at quarter resolution; other scores use none.
    clock : callable returning float seconds
        Times the stages (default ``time.perf_counter``).
    change : bool
        Also score the change between registered frames per cell
        (:class:`~hybridfocus.focus.change.AlignedChange`), calibrated by a second copy of the
        interpreter (a :class:`~hybridfocus.focus.novelty.NoveltyInterpreter`, required), and take
        per frame the channel that stands out most (:func:`~hybridfocus.focus.change.combine_channels`):
        what the words miss (an object coloured like the ground, one moving through) can still
        change the pixels of its place. Default False here; the novelty preset's is True.
    change_habituation, change_flagged_rate, change_envelope_px, change_blur_px, change_gain, change_min_size_px, change_image_habituation, change_gate_z, change_combine, change_sum_gate_z, change_background, change_background_offset_z, change_agree_cells, change_speck_px, change_place_offset_z
        The change channel's :class:`~hybridfocus.focus.change.PlaceHabituation` ``rate`` (0: off)
        and ``flagged_rate`` (the focus region's cells are learned at it), and
        :class:`~hybridfocus.focus.change.AlignedChange`'s ``envelope_px``, ``blur_px``, ``gain`` and
        ``min_size_px``, and
        :class:`~hybridfocus.focus.change.ChangeChannel`'s ``image_habituation``, ``gate_z``
        (the change channel's own gate; None: the interpreter's), ``combine``, ``sum_gate_z``,
        ``background`` (the third channel, :class:`~hybridfocus.focus.background.BackgroundMosaic`:
        the frame against what its places looked like before; needs ``change_combine="sum"``)
        ``background_offset_z`` and ``agree_cells`` (the other channels vote with what they see
        within that many cells of the leading channel's peak; -1: wherever it is), and
        AlignedChange's ``speck_px`` (bright specks smaller than this, full-resolution pixels,
        are opened away before the frame is compared: marine snow; the novelty preset's 3), and
        ChangeChannel's ``place_offset_z`` (the place channel's offset in the sum).
    hold_z : float or None
        Hysteresis for the gate (:class:`~hybridfocus.focus.hold.FocusHold`): once the gate gave
        a focus, keep it at its registered place while that place still scores ``hold_z``
        and leads the rest of the frame (``StepResult.channel`` ``"hold"``); None: off. Needs the
        novelty interpreter. ``hold_lead_z`` (None: no lead needed) and ``hold_max_s`` are
        :class:`~hybridfocus.focus.hold.FocusHold`'s ``lead_z`` and ``max_hold_s``.
    min_motion_confidence : float or None
        A frame whose visual ego-motion estimate is less confident than this
        (``ImageMotion.confidence`` of a ``"visual"`` source, the phase correlation's peak: 0.3-0.5
        for a seabed passing under a camera, below 0.15 while the vehicle turns on the spot), when
        the frame before it was too, is *unregistered*, and so is that frame before: their places
        are unknown, so they get no focus (their novelty is still written), the change and the
        background do not measure or learn them, and the background of the places (the chain of
        shifts that placed them broke) starts again after the turn. One unsure frame alone is kept
        (a thing moving over a plain view). None (default here; the novelty preset's is 0.2):
        every frame counts as registered.
    memory_exclude : {"focus", "accepted"} or None
        After each frame is interpreted, leave these of its cells (the focus region's, or
        every accepted cell's) out of later place memories
        (:meth:`~hybridfocus.topics.SpatioTemporalTopicModel.exclude_cells`), so that a new thing
        stays new at its place while it is flagged; None (default here; the novelty preset's
        is ``focus``): every cell is remembered.

    Attributes
    ----------
    n_frames_ : int
        Frames processed.
    image_wh_ : (int, int) or None
        Size of the first frame.
    """

    def __init__(
        self,
        extractor: WordSource,
        model: TopicModel,
        interpreter: Any = None,
        *,
        refine_budget_s: float | None = 0.004,
        refine_sweeps: int | None = None,
        refine_samples: int | None = None,
        perplexity_of: str = "previous",
        score: str = "topic",
        motion: Any = None,
        clock: Callable[[], float] = time.perf_counter,
        memory_exclude: str | None = None,
        change: bool = False,
        change_habituation: float = 0.01,
        change_flagged_rate: float = 0.1,
        change_envelope_px: int = 0,
        change_blur_px: float = 0.0,
        change_gain: bool = False,
        change_min_size_px: int = 0,
        change_image_habituation: bool = False,
        change_gate_z: float | None = None,
        change_combine: str = "max",
        change_sum_gate_z: float = 6.0,
        change_background: bool = False,
        change_background_offset_z: float = 4.0,
        change_agree_cells: int = -1,
        change_speck_px: int = 0,
        change_place_offset_z: float = 0.0,
        hold_z: float | None = None,
        hold_lead_z: float | None = 0.0,
        hold_max_s: float | None = None,
        min_motion_confidence: float | None = None,
    ) -> None:
        if not callable(getattr(extractor, "extract", None)):
            raise TypeError(f"extractor must have extract(image_bgr, stamp_ns), got {type(extractor).__name__}")
        for name in ("partial_fit", "refine", "perplexity_map"):
            if not callable(getattr(model, name, None)):
                raise TypeError(f"model must have {name}(), got {type(model).__name__}")
        self.extractor = extractor
        self.model = model
        self.interpreter = PerplexityInterpreter() if interpreter is None else interpreter
        if not callable(getattr(self.interpreter, "update", None)):
            raise TypeError(f"interpreter must have update(pmap), got {type(self.interpreter).__name__}")
        if refine_budget_s is not None:
            check_nonneg("refine_budget_s", refine_budget_s)
        if refine_sweeps is not None:
            check_int("refine_sweeps", refine_sweeps, minimum=0)
        if refine_samples is not None:
            check_int("refine_samples", refine_samples, minimum=0)
        if refine_budget_s is None and refine_sweeps is None and refine_samples is None:
            raise ValueError("give one of refine_budget_s, refine_sweeps or refine_samples")
        self.refine_budget_s = refine_budget_s
        self.refine_sweeps = refine_sweeps
        self.refine_samples = refine_samples
        self.perplexity_of = check_in("perplexity_of", perplexity_of, ("previous", "current"))
        # leave the cells the interpreter flags out of later place memories, so that a new thing
        # stays new at its place while it is flagged (None: every cell is remembered)
        self.memory_exclude = None if memory_exclude in (None, "none", "off", False) else check_in(
            "memory_exclude", memory_exclude, ("focus", "accepted"))
        self.score = check_in("score", score, PERPLEXITY_KINDS)
        self.change = bool(change)
        # the place scores and the change channel compare a place with itself earlier: registered frames
        if motion is None and (self.score in PLACE_SCORES or self.change):
            from .egomotion import PhaseCorrelationMotion

            motion = PhaseCorrelationMotion(downscale=4)
        if motion is not None and not callable(getattr(motion, "update", None)):
            raise TypeError(f"motion must have update(stamp_ns, image_bgr), got {type(motion).__name__}")
        self._channel: Any = None
        if self.change:  # ChangeChannel refuses an interpreter without interpret_scores (the thesis one)
            from copy import deepcopy

            from .focus.change import ChangeChannel

            self._channel = ChangeChannel(deepcopy(self.interpreter), int(getattr(model, "cell_size_px", 32)),
                                          habituation=change_habituation, flagged_rate=change_flagged_rate,
                                          envelope_px=change_envelope_px, blur_px=change_blur_px, gain=change_gain,
                                          min_size_px=change_min_size_px,
                                          image_habituation=change_image_habituation, gate_z=change_gate_z,
                                          combine=change_combine, sum_gate_z=change_sum_gate_z,
                                          background=change_background, background_offset_z=change_background_offset_z,
                                          agree_cells=change_agree_cells, speck_px=change_speck_px,
                                          place_offset_z=change_place_offset_z)
        self._hold: Any = None
        if hold_z is not None:
            if not callable(getattr(self.interpreter, "interpret_scores", None)):
                raise ValueError(f"hold_z needs the novelty interpreter (calibrated gate), got {type(self.interpreter).__name__}")
            from .focus.hold import FocusHold

            self._hold = FocusHold(hold_z, lead_z=hold_lead_z, max_hold_s=hold_max_s)
        self._origins: dict[int, np.ndarray] = {}
        if min_motion_confidence is not None and not 0.0 <= float(min_motion_confidence) <= 1.0:
            raise ValueError(f"min_motion_confidence must be in [0, 1] or None, got {min_motion_confidence}")
        self.min_motion_confidence = None if min_motion_confidence is None else float(min_motion_confidence)
        self._unregistered: set[int] = set()  # recent frames whose ego-motion was not trusted
        self._low_last = False
        self._last_unregistered = False
        self.motion = motion
        if not callable(clock):
            raise TypeError("clock must be a callable returning seconds")
        self.clock = clock
        self.n_frames_ = 0
        self.image_wh_: tuple[int, int] | None = None
        self._last_stamp_ns: int | None = None
        self._origin_px = np.zeros(2)

    @property
    def frame_gate_z(self) -> float | None:
        """The threshold a frame's ``novelty`` must reach for a focus: the change channel's sum gate
        when the channels add (``change_combine="sum"``), else the interpreter's ``gate_z``
        (None for the thesis interpreter)."""
        ch = self._channel
        if ch is not None and getattr(ch, "combine_mode", "max") == "sum":
            return float(ch.sum_gate_z)
        g = getattr(self.interpreter, "gate_z", None)
        return None if g is None else float(g)

    def reset(self) -> "BottomUpPipeline":
        """Start a new stream: a fresh model state, interpreter statistics and registration."""
        from copy import deepcopy

        if hasattr(self.model, "get_params"):
            self.model = type(self.model)(**self.model.get_params())
        else:
            self.model = deepcopy(self.model)
        for stage in (self.interpreter, self.motion, self._channel, self._hold):
            if stage is not None and callable(getattr(stage, "reset", None)):
                stage.reset()
        self._origins = {}
        self._unregistered = set()
        self._low_last = False
        self._last_unregistered = False
        self.n_frames_ = 0
        self.image_wh_ = None
        self._last_stamp_ns = None
        self._origin_px = np.zeros(2)
        return self

    def _refine(self) -> int:
        if self.refine_sweeps is not None or self.refine_samples is not None:
            return int(self.model.refine(n_sweeps=self.refine_sweeps, n_samples=self.refine_samples))
        if self.refine_budget_s == 0:
            return 0
        return int(self.model.refine(time_budget_s=self.refine_budget_s))

    def step(self, image_bgr: np.ndarray, stamp_ns: int) -> StepResult:
        """Process one frame.

        Parameters
        ----------
        image_bgr : ndarray, shape (H, W, 3), uint8
            The frame, BGR, at least ``MIN_IMAGE_PX`` (16) pixels each way; every frame must have
            the first frame's size.
        stamp_ns : int
            Its timestamp, increasing from frame to frame.

        Returns
        -------
        StepResult
        """
        check_image_bgr("image_bgr", image_bgr)
        stamp_ns = check_int("stamp_ns", stamp_ns)
        h, w = image_bgr.shape[:2]
        if min(w, h) < MIN_IMAGE_PX:
            raise ValueError(f"image_bgr is {w}x{h} px; the pipeline needs at least {MIN_IMAGE_PX}x{MIN_IMAGE_PX} "
                             "(the registration's thumbnail, a cell of words): upscale the frames or crop less")
        if self.image_wh_ is None:
            self.image_wh_ = (w, h)
            for interp_ in (self.interpreter, getattr(self._channel, "interpreter", None)):
                if interp_ is not None and getattr(interp_, "image_wh", "missing") is None:
                    interp_.image_wh = (w, h)
        elif self.image_wh_ != (w, h):
            raise ValueError(
                f"frame {self.n_frames_} is {w}x{h} but the pipeline started at {self.image_wh_[0]}x{self.image_wh_[1]}; "
                "all frames of a stream must have one size"
            )
        if self._last_stamp_ns is not None and stamp_ns <= self._last_stamp_ns:
            raise ValueError(f"stamp_ns must increase: frame {self.n_frames_} has {stamp_ns} after {self._last_stamp_ns}")
        clock = self.clock
        t0 = clock()
        words = self.extractor.extract(image_bgr, stamp_ns)
        t_reg = clock()
        origin = None
        index = self.n_frames_
        if self.motion is not None:
            moved = self.motion.update(stamp_ns, image_bgr)
            shift = moved.shift_px
            # a turn: the visual estimate is unsure in two frames in a row (one unsure frame is
            # more often a thing moving over a plain view, as a larva entering an empty dish)
            low = (self.min_motion_confidence is not None and index > 0 and getattr(moved, "source", "") == "visual"
                   and float(moved.confidence) < self.min_motion_confidence)
            self._unregistered = {k for k in self._unregistered if k >= index - 2}
            registered = not (low and self._low_last)
            if not registered:
                self._unregistered.update((index - 1, index))
            self._low_last = low
            # a scene point moves by the shift, so the frame's origin in the common frame moves against it
            self._origin_px = self._origin_px - shift
            origin = self._origin_px.copy()
            if self._hold is not None:  # the hold needs the described frame's origin, a step later
                self._origins = {k: v for k, v in self._origins.items() if k >= index - 1}
                self._origins[index] = origin
            if self._channel is not None:
                self._channel.observe(index, image_bgr, shift, origin, registered=registered)
        t1 = clock()
        if origin is None:
            self.model.partial_fit(words)
        else:
            self.model.partial_fit(words, origin_px=origin)
        t2 = clock()
        n_resamples = self._refine()
        t3 = clock()
        self.n_frames_ += 1
        self._last_stamp_ns = stamp_ns
        pmap: PerplexityMap | None = None
        pframe: int | None = None
        if self.perplexity_of == "current":
            pmap, pframe = self.model.perplexity_map(frame=-1, kind=self.score), index
        elif index >= 1:
            pmap, pframe = self.model.perplexity_map(frame=-2, kind=self.score), index - 1
        t4 = clock()
        interp: Interpretation | None = None
        if pmap is None:
            focus = FocusPoint.none(stamp_ns)
        elif callable(getattr(self.interpreter, "interpret", None)):
            interp = self.interpreter.interpret(pmap)
            focus = interp.focus
        else:
            focus = self.interpreter.update(pmap)
        channel: str | None = None
        if interp is not None and self._channel is not None and pmap is not None:
            interp, channel = self._channel.combine(interp, pframe, pmap.cell_size_px, pmap.stamp_ns)
            focus = interp.focus
        if self.memory_exclude is not None and interp is not None and not interp.warming_up:
            self._exclude(interp, focus)
        if self._hold is not None and interp is not None:  # after the exclusion: what is held is learned
            interp, held = self._hold.update(interp, self._origins.get(pframe) if pframe is not None else None,
                                             self.image_wh_)
            if held:
                focus, channel = interp.focus, "hold"
        self._last_unregistered = pframe is not None and pframe in self._unregistered
        if pframe is not None and pframe in self._unregistered and focus.has_focus:
            focus, channel = FocusPoint.none(focus.stamp_ns), None  # the frame's places are not known
        t5 = clock()
        timings = {
            "words": (t_reg - t0) * 1e3,
            "register": (t1 - t_reg) * 1e3,
            "fit": (t2 - t1) * 1e3,
            "refine": (t3 - t2) * 1e3,
            "perplexity": (t4 - t3) * 1e3,
            "focus": (t5 - t4) * 1e3,
            "total": (t5 - t0) * 1e3,
        }
        novelty = float(getattr(interp, "novelty", float("nan"))) if interp is not None else float("nan")
        return StepResult(index, stamp_ns, focus, pmap, pframe, interp, len(words), n_resamples, timings, novelty, origin, channel)

    def revote(self, mask: np.ndarray) -> Interpretation | None:
        """The last step's channel vote again without the cells of ``mask`` (bool (rows, cols)):
        what else in the described frame is new (see
        :meth:`~hybridfocus.focus.change.ChangeChannel.revote`). Nothing is learnt; None
        without summed channels. A focus it finds on a frame set aside as unregistered is none."""
        if self._channel is None:
            return None
        got = self._channel.revote(mask)
        if got is None:
            return None
        interp = got[0]
        if self._last_unregistered and interp.focus.has_focus:
            interp = replace(interp, focus=FocusPoint.none(interp.focus.stamp_ns), groups=[])
        return interp

    def _exclude(self, interp: Any, focus: FocusPoint) -> None:
        mode = self.memory_exclude
        acc = getattr(interp, "accepted", None)
        if acc is None or not callable(getattr(self.model, "exclude_cells", None)):
            return
        if mode == "accepted":  # every accepted cell, gate open or not
            mask = np.asarray(acc, bool)
        else:  # "focus": the focus region's cells
            if not focus.has_focus or focus.region_cells is None:
                return
            mask = np.zeros(np.shape(acc), bool)
            cells = np.asarray(focus.region_cells).reshape(-1, 2)
            mask[cells[:, 0], cells[:, 1]] = True
        if mask.any():
            self.model.exclude_cells(mask, frame=-2 if self.perplexity_of == "previous" else -1)

    def __repr__(self) -> str:
        budget = (
            f"refine_sweeps={self.refine_sweeps}"
            if self.refine_sweeps is not None
            else f"refine_samples={self.refine_samples}"
            if self.refine_samples is not None
            else f"refine_budget_s={self.refine_budget_s}"
        )
        return (f"BottomUpPipeline({type(self.extractor).__name__}, {type(self.model).__name__}, {budget}, "
                f"perplexity_of={self.perplexity_of!r}, score={self.score!r})")


_FROM_PRESETS = ("INTERPRETERS", "PRESETS", "build_bottom_up_pipeline")


def __getattr__(name: str) -> Any:
    """The presets and the builder live in :mod:`.presets` (which imports this module), looked up
    on first use so that either module can be imported first."""
    if name in _FROM_PRESETS:
        from . import presets

        return getattr(presets, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
