"""The perception pipeline's options, in one place (L2): the flags of ``run``, ``demo``, ``batch``
and the ROS nodes, their ROS parameters, summary.json and the builders' arguments all derive from
:class:`CuriosityOptions` (the bottom-up loop) and :class:`HybridOptions` (detector, ego-motion and
hybrid focus).

Each field carries its command-line spelling and help in its metadata
(:func:`hybridfocus.cli._options.add_options` turns them into argparse flags whose dest is the
field's name, which is also the ROS parameter's name). A field left at None takes the
``preset``'s value (:data:`hybridfocus.pipeline.PRESETS`), resolved by
:meth:`CuriosityOptions.value`. Values are validated once, when the options are built, and an
error names the flag.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any

from .pipeline import PRESETS
from .types import PERPLEXITY_KINDS

__all__ = ["CuriosityOptions", "HybridOptions", "flag_of"]

# the shipped detector's confidence threshold (hybridfocus.detect.base.DEFAULT_CONF), restated
# here so that this module does not import the detector stack; a test keeps the two equal
_DEFAULT_CONF = 0.35


def _opt(flag: str, help: str, *, metavar: str | None = None, preset: str | None = None, **extra: Any) -> dict[str, Any]:
    """Field metadata: the flag, its help, and for preset-dependent options the preset key."""
    return {"flag": flag, "help": help, "metavar": metavar, "preset_key": preset, **extra}


def flag_of(cls: type, name: str) -> str:
    """The command-line spelling of field ``name`` of an options class."""
    return next(f.metadata["flag"] for f in fields(cls) if f.name == name)


def _finite(v: Any) -> bool:
    return v is not None and math.isfinite(float(v))


def _fixed_camera() -> Any:
    """The ego-motion of a camera that does not move (:class:`~hybridfocus.egomotion.NoMotion`)."""
    from .egomotion import NoMotion

    return NoMotion()


def _parse_isolation(v: Any) -> float | str | None:
    if v is None or v is False or (isinstance(v, str) and v.strip().lower() == "off"):
        return None if v is None else "off"
    try:
        z = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"--isolation-z takes a number or 'off', got {v!r}") from None
    if not math.isfinite(z):
        raise ValueError(f"--isolation-z must be a finite number or 'off', got {v!r}")
    return z


@dataclass(frozen=True)
class CuriosityOptions:
    """Options of the bottom-up curiosity loop (:func:`~hybridfocus.pipeline.build_bottom_up_pipeline`)."""

    preset: str = field(default="novelty", metadata=_opt(
        "--preset", "option set: novelty (place-novelty score, calibrated gate; docs/running.md) or thesis "
        "(the seed thesis / ROST: topic perplexity, band k_lo..k_hi, 30 s warm-up)", choices=tuple(PRESETS)))
    score: str | None = field(default=None, metadata=_opt(
        "--score", "curiosity score, a perplexity kind of the topic model", preset="score", choices=PERPLEXITY_KINDS))
    budget_ms: float | None = field(default=None, metadata=_opt(
        "--budget-ms", "topic refinement time per frame, ms (live sources; files refine a fixed --refine-samples per "
        "frame, for identical replays)", preset="budget_ms", metavar="MS"))
    refine_samples: int | None = field(default=None, metadata=_opt(
        "--refine-samples", "word resamples per frame for files (deterministic)", preset="refine_samples", metavar="N"))
    topics: int | None = field(default=None, metadata=_opt("--topics", "number of topics", preset="n_topics", metavar="K"))
    warmup_s: float | None = field(default=None, metadata=_opt(
        "--warmup-s", "warm-up of the interpreter's statistics, s of stream time", preset="warmup_s", metavar="S"))
    gate_z: float | None = field(default=None, metadata=_opt(
        "--gate-z", "novelty gate: a channel's most novel cell must be this many robust sigmas above its running statistics "
        "(the frame's gate without the change channel or with --channels max; with --channels sum the frame's gate is "
        "--sum-gate-z) (novelty interpreter)", preset="gate_z", metavar="Z"))
    isolation_z: float | str | None = field(default=None, metadata=_opt(
        "--isolation-z", "novelty gate: the most novel cell must also stand this many sigmas above everything outside its own "
        "region (a new object is one peak; a broad change lifts several); 'off': the peak alone (novelty interpreter)",
        preset="isolation_z", metavar="Z|off", type=str))
    cell_z: float | None = field(default=None, metadata=_opt(
        "--cell-z", "cells above this many sigmas form the focus regions (novelty interpreter)", preset="cell_z", metavar="Z"))
    focus_group: str | None = field(default=None, metadata=_opt(
        "--focus-group", "which accepted region is the focus: the one holding the peak the gate was decided on, or the one of "
        "the largest z-mass (novelty interpreter)", preset="focus_group", choices=("peak", "mass")))
    focus_radius_cells: str | None = field(default=None, metadata=_opt(
        "--focus-radius-cells", "the focus point is the centroid of the focus region's cells within this many cells of its "
        "peak (where the region stands out most); 'off': of the whole region (novelty interpreter)",
        preset="focus_radius_cells", metavar="N|off", type=str))
    memory_exclude: str | None = field(default=None, metadata=_opt(
        "--memory-exclude", "cells left out of later place memories once flagged, so that what is new stays new at its place: "
        "the focus region's, every accepted cell's, or none", preset="memory_exclude", choices=("focus", "accepted", "none")))
    change: bool | None = field(default=None, metadata=_opt(
        "--change", "second novelty channel: also flag what changes between registered frames at a place that is usually "
        "quiet (the aligned frame difference, calibrated like the score, the same gate): an object coloured like the ground "
        "or moving through, which the words miss (novelty interpreter; --no-change: the score alone, e.g. for a forward camera "
        "on a robot that turns: the channel assumes the image motion is one shift)", preset="change",
        boolean_optional=True))
    channels: str | None = field(default=None, metadata=_opt(
        "--channels", "with --change: how the two channels decide a frame: 'sum' (their novelties add, the frame's gate is "
        "--sum-gate-z on the sum) or 'max' (the one that stands out most, gated at --gate-z) (novelty interpreter)",
        preset="change_combine", choices=("sum", "max")))
    sum_gate_z: float | None = field(default=None, metadata=_opt(
        "--sum-gate-z", "with --channels sum: the frame's gate on the sum of the two channels' novelties",
        preset="change_sum_gate_z", metavar="Z"))
    background: bool | None = field(default=None, metadata=_opt(
        "--background", "with --change and --channels sum: third channel, the frame against what each place looked like "
        "before (a registered background of the places seen, in units of each pixel's own variation), so that what appeared "
        "and stays still is new for tens of frames (novelty interpreter; --no-background: off)", preset="change_background",
        boolean_optional=True))
    speck_px: int | None = field(default=None, metadata=_opt(
        "--speck-px", "with --change: bright specks smaller than this many pixels (marine snow lit by the lamp, "
        "backscatter, hot pixels) are opened away from each frame before the change and background channels compare it "
        "with earlier ones (0: off; novelty interpreter)", preset="change_speck_px", metavar="PX"))
    hold_z: float | None = field(default=None, metadata=_opt(
        "--hold-z", "hysteresis of the novelty gate: once the gate gave a focus, keep it at its registered place while "
        "that place still scores this many sigmas and leads the rest of the frame (default off: on the development split it "
        "adds about as many false focuses as hits, like a lower gate; docs/running.md; novelty interpreter)", metavar="Z"))
    min_motion_confidence: float | None = field(default=None, metadata=_opt(
        "--min-motion-confidence", "frames of a turn get no focus: where the visual ego-motion's confidence (the phase "
        "correlation's peak) is below this in two frames in a row, the camera turned rather than shifted, so those frames' "
        "places are unknown; the change and background channels skip them and the background starts again after the turn "
        "(0: off; docs/running.md)", preset="min_motion_confidence", metavar="C"))
    fixed_camera: bool = field(default=False, metadata=_opt(
        "--fixed-camera", "the camera does not move (a tripod, a lab or traffic camera): every frame is registered at the "
        "same place instead of by the image shift the phase correlation estimates, which something large moving over a "
        "plain view pulls along (on the stytra and idtracker clips the estimated origin drifted by about 90 px in 250 "
        "frames); with --focus hybrid its ego-motion too (not with --motion FILE)", boolean_optional=True))
    k_lo: float | None = field(default=None, metadata=_opt(
        "--k-lo", "thesis interpreter: lower band edge, sigmas above the mean", preset="k_lo", metavar="K"))
    k_hi: float | None = field(default=None, metadata=_opt(
        "--k-hi", "thesis interpreter: upper band edge ('inf' for none)", preset="k_hi", metavar="K"))
    scoring: str = field(default="mass", metadata=_opt(
        "--scoring", "thesis interpreter: how groups of cells are ranked", choices=("mass", "area", "peak")))
    cell_px: int | None = field(default=None, metadata=_opt("--cell-px", "cell size, pixels", preset="cell_size_px", metavar="PX"))
    seed: int = field(default=0, metadata=_opt("--seed", "random seed of the topic model", metavar="N"))
    words: str | None = field(default=None, metadata=_opt(
        "--words", "visual word types, comma-separated from orb,hue,intensity,texture", preset="words", metavar="LIST"))
    alpha: float | None = field(default=None, metadata=_opt(
        "--alpha", "topic model: Dirichlet prior of the cell topic mixtures", preset="alpha", metavar="A"))
    beta: float | None = field(default=None, metadata=_opt(
        "--beta", "topic model: Dirichlet prior of the topic word distributions", preset="beta", metavar="B"))

    def __post_init__(self) -> None:
        if self.preset not in PRESETS:
            raise ValueError(f"--preset must be one of {sorted(PRESETS)}, got {self.preset!r}")
        if self.score is not None and self.score not in PERPLEXITY_KINDS:
            raise ValueError(f"--score must be one of {list(PERPLEXITY_KINDS)}, got {self.score!r}")
        if self.focus_group is not None and self.focus_group not in ("peak", "mass"):
            raise ValueError(f"--focus-group must be peak or mass, got {self.focus_group!r}")
        if self.memory_exclude is not None and self.memory_exclude not in ("focus", "accepted", "none"):
            raise ValueError(f"--memory-exclude must be focus, accepted or none, got {self.memory_exclude!r}")
        if self.scoring not in ("mass", "area", "peak"):
            raise ValueError(f"--scoring must be one of ['mass', 'area', 'peak'], got {self.scoring!r}")
        object.__setattr__(self, "isolation_z", _parse_isolation(self.isolation_z))
        if self.focus_radius_cells is not None:
            from .presets import _radius

            try:
                r = _radius(self.focus_radius_cells)
            except ValueError:
                raise ValueError(f"--focus-radius-cells must be a whole number of cells >= 0 or 'off', "
                                 f"got {self.focus_radius_cells!r}") from None
            object.__setattr__(self, "focus_radius_cells", "off" if r is None else r)
        if self.speck_px is not None and not (isinstance(self.speck_px, int) and self.speck_px >= 0):
            raise ValueError(f"--speck-px must be a whole number of pixels >= 0 (0: off), got {self.speck_px!r}")
        if self.budget_ms is not None and not (self.budget_ms >= 0 and _finite(self.budget_ms)):
            raise ValueError(f"--budget-ms must be >= 0, got {self.budget_ms}")
        if self.refine_samples is not None and self.refine_samples < 0:
            raise ValueError(f"--refine-samples must be >= 0, got {self.refine_samples}")
        if self.topics is not None and self.topics < 2:
            raise ValueError(f"--topics must be >= 2, got {self.topics}")
        if self.cell_px is not None and self.cell_px < 4:
            raise ValueError(f"--cell-px must be >= 4, got {self.cell_px}")
        if self.warmup_s is not None and not (self.warmup_s >= 0 and _finite(self.warmup_s)):
            raise ValueError(f"--warmup-s must be >= 0, got {self.warmup_s}")
        if self.min_motion_confidence is not None and not (_finite(self.min_motion_confidence)
                                                           and 0 <= self.min_motion_confidence <= 1):
            raise ValueError(f"--min-motion-confidence must be in [0, 1] (0: off), got {self.min_motion_confidence}")
        for name in ("alpha", "beta"):
            v = getattr(self, name)
            if v is not None and not (v > 0 and _finite(v)):
                raise ValueError(f"--{name} must be a finite number > 0, got {v}")
        for name in ("gate_z", "cell_z", "hold_z", "sum_gate_z"):
            v = getattr(self, name)
            if v is not None and not _finite(v):
                raise ValueError(f"{flag_of(CuriosityOptions, name)} must be a finite number, got {v}")
        if self.gate_z is not None and self.gate_z < self.value("cell_z", 0.0):
            raise ValueError(f"--gate-z ({self.gate_z}) must be >= --cell-z: the gate keeps the best of the accepted cells")
        if self.words is not None:
            from .words import parse_word_types

            try:
                parse_word_types(self.words)
            except ValueError as exc:
                raise ValueError(f"--words: {exc}") from None
        thesis_only = [o for o, v in (("--k-lo", self.k_lo), ("--k-hi", self.k_hi)) if v is not None]
        novelty_only = [o for o, v in (("--gate-z", self.gate_z), ("--cell-z", self.cell_z), ("--isolation-z", self.isolation_z),
                                       ("--focus-group", self.focus_group), ("--change", self.change or None),
                                       ("--focus-radius-cells", self.focus_radius_cells),
                                       ("--hold-z", self.hold_z), ("--channels", self.channels),
                                       ("--sum-gate-z", self.sum_gate_z), ("--background", self.background or None),
                                       ("--speck-px", self.speck_px))
                        if v is not None]
        if self.background and self.value("channels") == "max":
            raise ValueError("--background votes in the channels' sum: use --channels sum (or leave --channels out)")
        if self.interpreter == "novelty" and thesis_only:
            raise ValueError(f"{', '.join(thesis_only)} set the thesis interpreter's band; this run uses --preset {self.preset} "
                             "(the novelty gate: --gate-z, --cell-z); use --preset thesis")
        if self.interpreter == "thesis" and novelty_only:
            raise ValueError(f"{', '.join(novelty_only)} set the novelty gate; --preset thesis uses the band --k-lo/--k-hi")

    @property
    def interpreter(self) -> str:
        """``novelty`` or ``thesis``: the preset's interpreter."""
        return str(PRESETS[self.preset]["interpreter"])

    def value(self, name: str, default: Any = None) -> Any:
        """Field ``name``, or the preset's value when the field is None (the preset key of the field)."""
        f = next((f for f in fields(self) if f.name == name), None)
        key = name if f is None else (f.metadata.get("preset_key") or name)
        v = getattr(self, name, None)
        return PRESETS[self.preset].get(key, default) if v is None else v

    @classmethod
    def from_namespace(cls, ns: Any) -> "CuriosityOptions":
        """The options from an object with attributes of the fields' names (an argparse Namespace)."""
        return cls(**{f.name: getattr(ns, f.name) for f in fields(cls) if hasattr(ns, f.name)})

    def build_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of :func:`~hybridfocus.pipeline.build_bottom_up_pipeline`."""
        return {
            "preset": self.preset, "n_topics": self.topics, "budget_ms": self.budget_ms, "refine_samples": self.refine_samples,
            "warmup_s": self.warmup_s, "k_lo": self.k_lo, "k_hi": self.k_hi, "gate_z": self.gate_z, "cell_z": self.cell_z,
            "isolation_z": self.isolation_z, "focus_group": self.focus_group, "memory_exclude": self.memory_exclude,
            "focus_radius_cells": self.focus_radius_cells,
            "change": self.change, "hold_z": self.hold_z, "change_combine": self.channels,
            "change_sum_gate_z": self.sum_gate_z, "change_background": self.background,
            "change_speck_px": self.speck_px,
            "score": self.score, "scoring": self.scoring, "cell_size_px": self.cell_px,
            "random_state": self.seed, "words": self.words, "alpha": self.alpha, "beta": self.beta,
            **({} if self.min_motion_confidence is None else {"min_motion_confidence": float(self.min_motion_confidence)}),
            **({"motion": _fixed_camera()} if self.fixed_camera else {}),
        }

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class HybridOptions:
    """Options of the hybrid focus (:func:`~hybridfocus.hybrid_pipeline.build_hybrid_pipeline`) and of
    the camera model a pose file's ego-motion needs."""

    detect_every: int = field(default=3, metadata=_opt(
        "--detect-every", "run the detector at least every N frames, and before a new target starts", metavar="N"))
    detect_beside: bool | None = field(default=None, metadata=_opt(
        "--detect-beside", "run the detector on a second core beside the loop (about twice the frames/s on two cores); its "
        "detections are then --detect-every frames old, moved by the ego-motion, so a known object just come into view can be "
        "missed for that long (default: beside for live sources, inline for files; --no-detect-beside: inline)",
        boolean_optional=True))
    classes: str | None = field(default=None, metadata=_opt(
        "--classes", "objects of interest (top-down task), e.g. bottle,cup: when detected they are the focus", metavar="LIST"))
    model: str | None = field(default=None, metadata=_opt(
        "--model", "detector model (.onnx NanoDet/YOLO, .pt ultralytics); default: the shipped NanoDet-m COCO", metavar="PATH"))
    conf: float = field(default=_DEFAULT_CONF, metadata=_opt("--conf", "detector confidence threshold", metavar="P"))
    overlap: float = field(default=0.5, metadata=_opt(
        "--overlap", "a curious region at least this much inside a known object's box is skipped", metavar="F"))
    confirm_frames: int = field(default=5, metadata=_opt(
        "--confirm-frames", "frames a target must be held to become a novel target", metavar="N"))
    motion: str | None = field(default=None, metadata=_opt(
        "--motion", "ego-motion CSV: t_s,x_m,y_m,yaw_rad (robot poses) or t_s,dx_px,dy_px (image shifts); default: estimated "
        "from the images", metavar="FILE"))
    camera: str | None = field(default=None, metadata=_opt(
        "--camera", "camera model for a pose file: downward (metres -> pixels by altitude) or forward (yaw -> horizontal shift)",
        choices=("downward", "forward")))
    focal_px: float | None = field(default=None, metadata=_opt("--focal-px", "focal length in pixels", metavar="F"))
    hfov_deg: float | None = field(default=None, metadata=_opt(
        "--hfov-deg", "horizontal field of view in degrees, instead of --focal-px", metavar="A"))
    altitude_m: float | None = field(default=None, metadata=_opt(
        "--altitude-m", "height of a downward camera above the ground, metres", metavar="H"))
    depth_m: float | None = field(default=None, metadata=_opt(
        "--depth-m", "typical scene distance of a forward camera, metres (adds the sideways term)", metavar="D"))

    def __post_init__(self) -> None:
        if int(self.detect_every) != self.detect_every or self.detect_every < 1:
            raise ValueError(f"--detect-every must be >= 1, got {self.detect_every}")
        if not 0.0 <= self.conf <= 1.0:
            raise ValueError(f"--conf must be in [0, 1], got {self.conf}")
        if not 0.0 < self.overlap <= 1.0:
            raise ValueError(f"--overlap must be in (0, 1], got {self.overlap}")
        if int(self.confirm_frames) != self.confirm_frames or self.confirm_frames < 1:
            raise ValueError(f"--confirm-frames must be >= 1, got {self.confirm_frames}")
        if self.camera is not None and self.camera not in ("downward", "forward"):
            raise ValueError(f"--camera must be downward or forward, got {self.camera!r}")
        for name in ("focal_px", "altitude_m", "depth_m"):
            v = getattr(self, name)
            if v is not None and not (v > 0 and _finite(v)):
                raise ValueError(f"{flag_of(HybridOptions, name)} must be > 0, got {v}")
        if self.hfov_deg is not None and not (_finite(self.hfov_deg) and 0 < self.hfov_deg < 180):
            raise ValueError(f"--hfov-deg must be in (0, 180), got {self.hfov_deg}")
        if self.focal_px is not None and self.hfov_deg is not None:
            raise ValueError("give the camera's --focal-px or its --hfov-deg, not both")

    @classmethod
    def from_namespace(cls, ns: Any) -> "HybridOptions":
        """The options from an object with attributes of the fields' names (an argparse Namespace)."""
        return cls(**{f.name: getattr(ns, f.name) for f in fields(cls) if hasattr(ns, f.name)})

    def set_options(self) -> list[str]:
        """Flags of the options that only the hybrid focus uses and that are set (for a bottom-up run's refusal)."""
        return [flag_of(HybridOptions, n) for n in ("motion", "classes", "model") if getattr(self, n) is not None]

    def build_kwargs(self, live: bool = False) -> dict[str, Any]:
        """Keyword arguments of :func:`~hybridfocus.hybrid_pipeline.build_hybrid_pipeline` (without the
        detector and the motion source, which need I/O); ``live``: the source does not wait."""
        beside = live if self.detect_beside is None else bool(self.detect_beside)
        return {"classes": self.classes, "detect_every": int(self.detect_every), "detect_beside": beside,
                "hybrid_kwargs": {"overlap": float(self.overlap), "confirm_frames": int(self.confirm_frames)}}

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)
