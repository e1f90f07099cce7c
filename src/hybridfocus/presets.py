"""Named option sets of the bottom-up pipeline and its builder (L2).

:data:`PRESETS` (``novelty``, the default, and ``thesis``, the seed thesis / ROST) and
:func:`build_bottom_up_pipeline`, which builds the words, the topic model, the interpreter and
the :class:`~hybridfocus.pipeline.BottomUpPipeline` from a preset with any option overridden.
Both are also importable from :mod:`hybridfocus.pipeline`.
"""

from __future__ import annotations

import time
from typing import Any, Callable

from ._validation import check_in, check_nonneg
from .focus.interpreter import PerplexityInterpreter
from .pipeline import BottomUpPipeline, WordSource

__all__ = ["INTERPRETERS", "PRESETS", "build_bottom_up_pipeline"]

#: named option sets of :func:`build_bottom_up_pipeline` (and ``hybridfocus run --preset``).
#: ``novelty`` (the default) was chosen by ``bench/novelty.py`` on development data spanning two
#: scene generators and real footage (docs/running.md); ``thesis`` is the seed thesis / ROST
#: loop (topic perplexity, band μ+σ..μ+2σ, 30 s warm-up, 32 px cells, ROST's words).
PRESETS: dict[str, dict[str, Any]] = {
    "novelty": {
        "score": "predictive_z",
        "interpreter": "novelty",
        "n_topics": 8,
        "cell_size_px": 32,
        "words": "intensity,hue,texture",
        "alpha": 0.1,
        "beta": 0.2,
        "refine_window": 60,
        "memory_lag": 20,
        "warmup_s": 1.0,
        "warmup_max_frames": 25,
        "gate_z": 4.0,
        "isolation_z": 2.0,
        "cell_z": 2.0,
        "memory_exclude": "focus",
        "focus_group": "peak",
        "focus_radius_cells": 1,
        "change": True,
        "change_combine": "sum",
        "change_sum_gate_z": 6.0,
        "change_background": True,
        "change_background_offset_z": 1.0,
        "change_place_offset_z": 1.5,
        "change_agree_cells": 1,
        "change_speck_px": 3,
        "min_motion_confidence": 0.2,
        "refine_samples": 40000,
        "budget_ms": 4.0,
    },
    "thesis": {
        "score": "topic",
        "interpreter": "thesis",
        "n_topics": 32,
        "cell_size_px": 32,
        "words": "orb,hue,intensity",
        "alpha": 0.1,
        "beta": 1.0,
        "refine_window": 30,
        "memory_lag": 1,
        "memory_exclude": None,
        "change": False,
        "warmup_s": 30.0,
        "k_lo": 1.0,
        "k_hi": 2.0,
        "refine_samples": 40000,
        "budget_ms": 4.0,
    },
}
INTERPRETERS = ("novelty", "thesis")
#: how the channels decide a frame: pipeline keywords taken from the preset when not given
_CHANNEL_KEYS = ("change_combine", "change_sum_gate_z", "change_background", "change_background_offset_z",
                 "change_agree_cells", "change_speck_px", "change_place_offset_z")


def _radius(v: int | str | None) -> int | None:
    """A focus radius option: None or "off" -> None (the whole region), else a whole number of cells."""
    if v is None or (isinstance(v, str) and v.lower() == "off"):
        return None
    try:
        r = int(v)
        ok = r == float(v) and r >= 0
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError(f"focus_radius_cells must be a whole number of cells >= 0 or 'off', got {v!r}")
    return r


def build_bottom_up_pipeline(
    *,
    preset: str = "novelty",
    n_topics: int | None = None,
    budget_ms: float | None = None,
    refine_samples: int | None = None,
    warmup_s: float | None = None,
    warmup_frames: int = 1,
    k_lo: float | None = None,
    k_hi: float | None = None,
    scoring: str = "mass",
    gate_z: float | None = None,
    cell_z: float | None = None,
    isolation_z: float | None = None,
    focus_group: str | None = None,
    focus_radius_cells: int | str | None = None,
    memory_exclude: str | None = None,
    score: str | None = None,
    interpreter: str | None = None,
    words: str | None = None,
    alpha: float | None = None,
    beta: float | None = None,
    cell_size_px: int | None = None,
    refine_window: int | None = None,
    memory_lag: int | None = None,
    change: bool | None = None,
    random_state: int | None = 0,
    extractor: WordSource | None = None,
    model_kwargs: dict | None = None,
    clock: Callable[[], float] = time.perf_counter,
    **pipeline_kwargs: Any,
) -> BottomUpPipeline:
    """Build the bottom-up pipeline from a preset, with any option overridden.

    Parameters
    ----------
    preset : {"novelty", "thesis"}
        Option set (:data:`PRESETS`); every other argument left at None takes the preset's value.
    n_topics, cell_size_px, alpha, beta, refine_window, memory_lag
        Topic model parameters (:class:`~hybridfocus.topics.SpatioTemporalTopicModel`).
    budget_ms : float, optional
        Refine for this long per frame (realtime; live sources). When not given, a fixed
        ``refine_samples`` word resamples per frame (deterministic replay of files).
    refine_samples : int, optional
        Word resamples per frame.
    score : str, optional
        Map kind the interpreter reads (:data:`~hybridfocus.types.PERPLEXITY_KINDS`).
    interpreter : {"novelty", "thesis"}, optional
        :class:`~hybridfocus.focus.novelty.NoveltyInterpreter` (calibrated gate) or the
        thesis's :class:`~hybridfocus.focus.PerplexityInterpreter` (band k_lo..k_hi).
    warmup_s, warmup_frames, k_lo, k_hi, scoring, gate_z, cell_z
        Interpreter parameters (k_lo, k_hi, scoring: thesis; gate_z, cell_z: novelty).
    isolation_z : float, False or "off", optional
        Novelty interpreter only: also require the peak's isolation to reach this
        (:class:`~hybridfocus.focus.novelty.NoveltyInterpreter`); default: the preset's
        (novelty: 1.5); ``False`` / ``"off"``: the peak alone.
    focus_group : {"peak", "mass"}, optional
        Novelty interpreter: the focus is the accepted group holding the peak cell the gate was
        decided on (``peak``, the novelty preset's) or the group of the largest z-mass (``mass``).
    focus_radius_cells : int or "off", optional
        Novelty interpreter: the focus point is the centroid of the focus region's cells within
        this many cells of its peak ("off": the whole region's; the novelty preset's: 1).
    memory_exclude : {"focus", "accepted", "none"}, optional
        Cells left out of later place memories once the interpreter has flagged them: the focus
        region's (``focus``, the novelty preset's), every accepted cell's, or none; what is
        flagged stays new at its place instead of becoming its own memory after ``memory_lag``.
    change : bool, optional
        Novelty interpreter: also score the change between registered frames (the second
        channel, :class:`BottomUpPipeline`'s ``change``); default: the preset's (novelty: True).
    words : str, optional
        Word types, comma-separated (``hue,texture``; ROST: ``orb,hue,intensity``); ignored
        when ``extractor`` is given.
    random_state : int, optional
        Seed of the topic model.
    extractor : WordSource, optional
        Word extractor (default: ``hybridfocus.words.default_extractor`` for ``words``).
    model_kwargs : dict, optional
        More ``SpatioTemporalTopicModel`` parameters (g_sigma, gamma, ...).
    clock : callable
        Stage clock.
    **pipeline_kwargs
        Passed to :class:`BottomUpPipeline` (``refine_sweeps``, ``perplexity_of``, ``motion``, ...).

    Returns
    -------
    BottomUpPipeline
    """
    from .topics import SpatioTemporalTopicModel

    check_in("preset", preset, tuple(PRESETS))
    opts = dict(PRESETS[preset])
    given = {
        "n_topics": n_topics, "warmup_s": warmup_s, "k_lo": k_lo, "k_hi": k_hi, "gate_z": gate_z, "cell_z": cell_z,
        "score": score, "interpreter": interpreter, "words": words, "alpha": alpha, "beta": beta,
        "cell_size_px": cell_size_px, "refine_window": refine_window, "memory_lag": memory_lag,
        "focus_group": focus_group, "memory_exclude": memory_exclude, "change": change,
        "focus_radius_cells": focus_radius_cells,
    }
    opts.update({k: v for k, v in given.items() if v is not None})
    check_in("interpreter", opts["interpreter"], INTERPRETERS)
    # options of the other interpreter would be silently ignored: refuse them
    other = {"novelty": {"k_lo": k_lo, "k_hi": k_hi, "scoring": None if scoring == "mass" else scoring},
             "thesis": {"gate_z": gate_z, "cell_z": cell_z, "isolation_z": isolation_z, "focus_group": focus_group, "change": change or None,
                        "focus_radius_cells": focus_radius_cells}}[opts["interpreter"]]
    if any(v is not None for v in other.values()):
        names = ", ".join(k for k, v in other.items() if v is not None)
        raise ValueError(f"{names} do(es) not apply to the {opts['interpreter']} interpreter (preset {preset!r}); "
                         f"use preset={'thesis' if opts['interpreter'] == 'novelty' else 'novelty'!r} or leave it out")
    if extractor is None:
        from .words import default_extractor, parse_word_types

        extractor = default_extractor(**parse_word_types(opts["words"]))
    mk = {"alpha": opts["alpha"], "beta": opts["beta"], "refine_window": opts["refine_window"],
          "memory_lag": opts["memory_lag"], **(model_kwargs or {})}
    model = SpatioTemporalTopicModel(
        vocabulary_size=int(extractor.vocabulary_size),
        n_topics=opts["n_topics"],
        cell_size_px=opts["cell_size_px"],
        random_state=random_state,
        **mk,
    )
    if opts["interpreter"] == "novelty":
        from .focus.novelty import NoveltyInterpreter

        iso = opts.get("isolation_z") if isolation_z is None else (None if isolation_z is False or isolation_z == "off" else isolation_z)
        iso_kw = {} if iso is None else {"isolation_z": float(iso)}
        # the preset's warm-up ends after its frames at a high frame rate; a warm-up given in
        # seconds is kept as given
        cap = opts.get("warmup_max_frames") if warmup_s is None else None
        interp: Any = NoveltyInterpreter(gate_z=opts["gate_z"], cell_z=opts["cell_z"], warmup_s=opts["warmup_s"],
                                         warmup_frames=max(warmup_frames, 3), focus_group=opts.get("focus_group", "mass"),
                                         warmup_max_frames=cap,
                                         focus_radius_cells=_radius(opts.get("focus_radius_cells")), **iso_kw)
    else:
        interp = PerplexityInterpreter(k_lo=opts.get("k_lo", 1.0), k_hi=opts.get("k_hi", 2.0), warmup_s=opts["warmup_s"],
                                       warmup_frames=warmup_frames, scoring=scoring)
    if refine_samples is not None:
        pipeline_kwargs["refine_samples"] = refine_samples
        pipeline_kwargs.setdefault("refine_budget_s", None)
    elif not any(k in pipeline_kwargs for k in ("refine_budget_s", "refine_sweeps")):
        if budget_ms is not None:
            check_nonneg("budget_ms", budget_ms)
            pipeline_kwargs["refine_budget_s"] = budget_ms / 1e3
        else:
            pipeline_kwargs["refine_budget_s"] = None
            pipeline_kwargs["refine_samples"] = int(opts["refine_samples"])
    pipeline_kwargs.setdefault("score", opts["score"])
    if opts.get("memory_exclude") is not None:
        pipeline_kwargs.setdefault("memory_exclude", opts["memory_exclude"])
    if opts.get("min_motion_confidence") is not None:
        pipeline_kwargs.setdefault("min_motion_confidence", opts["min_motion_confidence"])
    for key in _CHANNEL_KEYS:  # None: the preset's
        if key in pipeline_kwargs and pipeline_kwargs[key] is None:
            del pipeline_kwargs[key]
    if opts.get("change") and opts["interpreter"] == "novelty":
        pipeline_kwargs.setdefault("change", True)
        user_background = "change_background" in pipeline_kwargs
        for key in _CHANNEL_KEYS:  # how the channels decide
            if key in opts:
                pipeline_kwargs.setdefault(key, opts[key])
        if not user_background and pipeline_kwargs.get("change_combine") != "sum":
            pipeline_kwargs["change_background"] = False  # the background votes in the sum only
    return BottomUpPipeline(extractor, model, interp, clock=clock, **pipeline_kwargs)
