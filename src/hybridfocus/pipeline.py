"""Perception pipeline (L2): words -> topic model -> perplexity -> interpreter -> focus.

No I/O here: frames come in as arrays, results go out as :class:`StepResult` objects, and
the clock that times the stages is injected (a callable returning seconds), so that tests
are deterministic.

Per frame, :meth:`BottomUpPipeline.step` does what ROST's realtime loop does:

1. extract the frame's visual words;
2. ``model.partial_fit(words)`` (the new words get random topics);
3. ``model.refine(...)`` within the time budget (or a fixed amount of work);
4. take the topic perplexity of the *previous* frame's cells, whose topics have had a full
   frame of refinement (``perplexity_of="previous"``; ``"current"`` uses the new frame);
5. feed it to the perplexity interpreter, which returns the bottom-up focus.

The focus of step t therefore refers to the image of frame t-1 (its ``stamp_ns`` says so);
frame 0 has no focus.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol, runtime_checkable

import numpy as np

from ._validation import check_image_bgr, check_in, check_int, check_nonneg
from .focus.interpreter import Interpretation, PerplexityInterpreter
from .types import FocusPoint, PerplexityMap, WordObservations

__all__ = [
    "StepResult",
    "BottomUpPipeline",
    "build_bottom_up_pipeline",
    "STAGES",
    "FOCUS_MODES",
    "WordSource",
    "TopicModel",
]

#: stage names in ``StepResult.timings_ms`` (plus ``total``)
STAGES = ("words", "fit", "refine", "perplexity", "focus")
#: focus modes of ``hybridfocus run``: this module's loop alone, or with the detector and the
#: ego-motion in :class:`hybridfocus.hybrid_pipeline.HybridPipeline`
FOCUS_MODES = ("bottom-up", "hybrid")


@runtime_checkable
class WordSource(Protocol):
    """What the pipeline needs from a word extractor."""

    vocabulary_size: int

    def extract(self, image_bgr: np.ndarray, stamp_ns: int) -> WordObservations: ...


@runtime_checkable
class TopicModel(Protocol):
    """What the pipeline needs from the topic model (``SpatioTemporalTopicModel``)."""

    def partial_fit(self, words: WordObservations) -> Any: ...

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
    clock : callable returning float seconds
        Times the stages (default ``time.perf_counter``).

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
        clock: Callable[[], float] = time.perf_counter,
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
        if not callable(clock):
            raise TypeError("clock must be a callable returning seconds")
        self.clock = clock
        self.n_frames_ = 0
        self.image_wh_: tuple[int, int] | None = None
        self._stamps: list[int] = []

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
            The frame, BGR; every frame must have the first frame's size.
        stamp_ns : int
            Its timestamp, increasing from frame to frame.

        Returns
        -------
        StepResult
        """
        check_image_bgr("image_bgr", image_bgr)
        stamp_ns = check_int("stamp_ns", stamp_ns)
        h, w = image_bgr.shape[:2]
        if self.image_wh_ is None:
            self.image_wh_ = (w, h)
            if getattr(self.interpreter, "image_wh", "missing") is None:
                self.interpreter.image_wh = (w, h)
        elif self.image_wh_ != (w, h):
            raise ValueError(
                f"frame {self.n_frames_} is {w}x{h} but the pipeline started at {self.image_wh_[0]}x{self.image_wh_[1]}; "
                "all frames of a stream must have one size"
            )
        if self._stamps and stamp_ns <= self._stamps[-1]:
            raise ValueError(f"stamp_ns must increase: frame {self.n_frames_} has {stamp_ns} after {self._stamps[-1]}")
        clock = self.clock
        t0 = clock()
        words = self.extractor.extract(image_bgr, stamp_ns)
        t1 = clock()
        self.model.partial_fit(words)
        t2 = clock()
        n_resamples = self._refine()
        t3 = clock()
        index = self.n_frames_
        self.n_frames_ += 1
        self._stamps.append(stamp_ns)
        pmap: PerplexityMap | None = None
        pframe: int | None = None
        if self.perplexity_of == "current":
            pmap, pframe = self.model.perplexity_map(frame=-1, kind="topic"), index
        elif index >= 1:
            pmap, pframe = self.model.perplexity_map(frame=-2, kind="topic"), index - 1
        t4 = clock()
        interp: Interpretation | None = None
        if pmap is None:
            focus = FocusPoint.none(stamp_ns)
        elif callable(getattr(self.interpreter, "interpret", None)):
            interp = self.interpreter.interpret(pmap)
            focus = interp.focus
        else:
            focus = self.interpreter.update(pmap)
        t5 = clock()
        timings = {
            "words": (t1 - t0) * 1e3,
            "fit": (t2 - t1) * 1e3,
            "refine": (t3 - t2) * 1e3,
            "perplexity": (t4 - t3) * 1e3,
            "focus": (t5 - t4) * 1e3,
            "total": (t5 - t0) * 1e3,
        }
        return StepResult(index, stamp_ns, focus, pmap, pframe, interp, len(words), n_resamples, timings)

    def __repr__(self) -> str:
        budget = (
            f"refine_sweeps={self.refine_sweeps}"
            if self.refine_sweeps is not None
            else f"refine_samples={self.refine_samples}"
            if self.refine_samples is not None
            else f"refine_budget_s={self.refine_budget_s}"
        )
        return f"BottomUpPipeline({type(self.extractor).__name__}, {type(self.model).__name__}, {budget}, perplexity_of={self.perplexity_of!r})"


def build_bottom_up_pipeline(
    *,
    n_topics: int = 32,
    budget_ms: float = 4.0,
    warmup_s: float = 30.0,
    warmup_frames: int = 1,
    k_lo: float = 1.0,
    k_hi: float = 2.0,
    scoring: str = "mass",
    cell_size_px: int = 32,
    random_state: int | None = 0,
    extractor: WordSource | None = None,
    model_kwargs: dict | None = None,
    clock: Callable[[], float] = time.perf_counter,
    **pipeline_kwargs: Any,
) -> BottomUpPipeline:
    """Build the default pipeline: packaged word extractor, topic model, interpreter.

    Parameters
    ----------
    n_topics : int
        Topics K of the model.
    budget_ms : float
        Refinement time per frame, milliseconds.
    warmup_s, warmup_frames, k_lo, k_hi, scoring
        :class:`~hybridfocus.focus.PerplexityInterpreter` parameters.
    cell_size_px : int
        Cell size of the topic model.
    random_state : int, optional
        Seed of the topic model.
    extractor : WordSource, optional
        Default: ``hybridfocus.words.default_extractor()``.
    model_kwargs : dict, optional
        More ``SpatioTemporalTopicModel`` parameters (alpha, beta, g_sigma, ...).
    clock : callable
        Stage clock.
    **pipeline_kwargs
        Passed to :class:`BottomUpPipeline` (``refine_sweeps``, ``perplexity_of``, ...).

    Returns
    -------
    BottomUpPipeline
    """
    from .topics import SpatioTemporalTopicModel

    if extractor is None:
        from .words import default_extractor

        extractor = default_extractor()
    check_nonneg("budget_ms", budget_ms)
    model = SpatioTemporalTopicModel(
        vocabulary_size=int(extractor.vocabulary_size),
        n_topics=n_topics,
        cell_size_px=cell_size_px,
        random_state=random_state,
        **(model_kwargs or {}),
    )
    interpreter = PerplexityInterpreter(k_lo=k_lo, k_hi=k_hi, warmup_s=warmup_s, warmup_frames=warmup_frames, scoring=scoring)
    pipeline_kwargs.setdefault("refine_budget_s", budget_ms / 1e3)
    return BottomUpPipeline(extractor, model, interpreter, clock=clock, **pipeline_kwargs)
