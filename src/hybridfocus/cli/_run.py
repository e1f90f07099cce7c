"""``hybridfocus run INPUT --out DIR``: the curiosity loop on a video, image folder, robot log
(ROS 1/2 bag, MCAP; ``--topic``) or camera.

Outputs (written as the run goes, so an interrupted run keeps everything up to the last frame):

* ``DIR/focus.csv`` - one row per input frame (flushed per row);
* ``DIR/perplexity.npz`` - ``topic`` float32 [frames, rows, cols], ``t_s`` float64 [frames]
  (appended per frame to ``perplexity.npz.part``, streamed into the npz at the end);
* ``DIR/overlay.mp4`` - H.264 overlay (unless ``--no-video``);
* ``DIR/summary.json`` - parameters, frames, frames per second, per-stage milliseconds.

With ``--scan TOPIC --odom TOPIC`` on a robot log the same loop runs inside a
:class:`~hybridfocus.robot.RobotLoop` and the folder also gets the occupancy grid, the
landmarks and goals.csv (:mod:`hybridfocus.cli._robot`).

Focus modes (``--focus``): ``hybrid`` (the default when a detector is available: the shipped
NanoDet needs onnxruntime) combines the curiosity loop with the detector, run every
``--detect-every`` frames, and the ego-motion (``--motion FILE`` or estimated from the images)
in :class:`hybridfocus.focus.hybrid.HybridFocus`; ``bottom-up`` is the curiosity loop alone.
focus.csv's ``label,decision`` columns are filled in hybrid mode only.

Row t of focus.csv and of perplexity.npz, and frame t of the overlay, hold the analysis
that the pipeline produced *at* input frame t: the topic perplexity of frame t-1's cells
(as ROST does) and the focus found in it. The overlay draws it on frame t-1's image, which
it describes; t_s is the time of input frame t.
"""

from __future__ import annotations

import argparse
import logging
import math
from pathlib import Path
from typing import Any, Callable

import numpy as np

from . import CLIError
from ._runner import execute_run, summarise_timings

__all__ = ["register", "execute_run", "FOCUS_BUILDERS", "summarise_timings"]

log = logging.getLogger("hybridfocus.run")


def _curiosity_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """Options of the bottom-up stages, shared by every focus mode: the preset, and the options
    given on the command line (None: the preset's value); :func:`_check_args` has checked them."""
    return {
        "preset": getattr(args, "preset", "novelty"),
        "n_topics": args.topics,
        "budget_ms": args.budget_ms,
        "refine_samples": getattr(args, "refine_samples", None),
        "warmup_s": args.warmup_s,
        "k_lo": args.k_lo,
        "k_hi": args.k_hi,
        "gate_z": getattr(args, "gate_z", None),
        "cell_z": getattr(args, "cell_z", None),
        "isolation_z": getattr(args, "isolation_z", None),
        "score": getattr(args, "score", None),
        "scoring": args.scoring,
        "cell_size_px": args.cell_px,
        "random_state": args.seed,
        "words": getattr(args, "words", None),
        "alpha": args.alpha,
        "beta": args.beta,
    }


def _build_bottom_up(args: argparse.Namespace) -> Any:
    from ..pipeline import build_bottom_up_pipeline

    return build_bottom_up_pipeline(**_curiosity_kwargs(args))


def _camera_factory(args: argparse.Namespace) -> Callable[[tuple[int, int]], Any]:
    """Check the camera options for a pose file now; build the camera once the frame size is known."""
    from ..egomotion import DownwardCamera, ForwardCamera

    where = f"--motion {args.motion} holds robot poses (t_s,x_m,y_m,yaw_rad)"
    if args.camera is None:
        raise CLIError(
            f"{where}: say how the camera sees that motion with --camera downward --altitude-m H "
            "or --camera forward, and its focal length with --focal-px F or --hfov-deg A"
        )
    if args.focal_px is None and args.hfov_deg is None:
        raise CLIError(f"{where}: give the camera's focal length with --focal-px F or its horizontal field of view with --hfov-deg A")
    if args.hfov_deg is not None and not 0 < args.hfov_deg < 180:
        raise CLIError(f"--hfov-deg must be in (0, 180), got {args.hfov_deg}")
    if args.camera == "downward" and args.altitude_m is None:
        raise CLIError(f"{where} and --camera downward: give the camera's height above the ground with --altitude-m H")

    def make(wh: tuple[int, int]) -> Any:
        from ..geometry import focal_px_from_hfov

        focal = args.focal_px if args.focal_px is not None else focal_px_from_hfov(args.hfov_deg, wh[0])
        if args.camera == "downward":
            return DownwardCamera(focal, args.altitude_m, wh)
        return ForwardCamera(focal, wh, depth_m=args.depth_m)

    return make


class _PoseMotion:
    """Odometry motion whose camera model is built from the first frame's size."""

    def __init__(self, trajectory: Any, make_camera: Callable[[tuple[int, int]], Any]) -> None:
        self.trajectory = trajectory
        self.make_camera = make_camera
        self.odometry: Any = None

    def update(self, stamp_ns: int, image_bgr: np.ndarray | None = None) -> Any:
        if self.odometry is None:
            from ..egomotion import OdometryMotion

            if image_bgr is None:
                raise ValueError("the first frame is needed to build the camera model")
            h, w = image_bgr.shape[:2]
            self.odometry = OdometryMotion(self.trajectory, self.make_camera((w, h)))
        return self.odometry.update(stamp_ns, image_bgr)

    def reset(self) -> "_PoseMotion":
        if self.odometry is not None:
            self.odometry.reset()
        return self

    def __repr__(self) -> str:
        return f"OdometryMotion({self.trajectory!r}, camera={self.odometry.camera if self.odometry else 'from the first frame'!r})"


def _motion_source(args: argparse.Namespace) -> Any:
    """None (estimate from the images), a ShiftTrajectory, or odometry for --motion FILE."""
    if args.motion is None:
        return None
    from ..egomotion import PoseTrajectory
    from ..io.motion_csv import read_motion_csv

    traj = read_motion_csv(args.motion)
    if isinstance(traj, PoseTrajectory):
        return _PoseMotion(traj, _camera_factory(args))
    return traj


def _build_hybrid(args: argparse.Namespace) -> Any:
    from ..detect import load_detector
    from ..hybrid_pipeline import build_hybrid_pipeline

    motion = _motion_source(args)
    detector = load_detector(args.model, conf_threshold=args.conf)
    return build_hybrid_pipeline(
        detector,
        classes=args.classes,
        detect_every=args.detect_every,
        detect_beside=args.detect_beside,
        motion=motion,
        hybrid_kwargs={"overlap": args.overlap, "confirm_frames": args.confirm_frames},
        **_curiosity_kwargs(args),
    )


def detector_available() -> bool:
    """True when the shipped detector can run (onnxruntime installed, model file present)."""
    try:
        import onnxruntime  # noqa: F401
    except ImportError:
        return False
    from ..detect import default_model_path

    return default_model_path().is_file()


#: ``--focus`` mode -> builder(args) returning an object with ``step(image_bgr, stamp_ns)``
#: giving a StepResult-like result.
FOCUS_BUILDERS: dict[str, Callable[[argparse.Namespace], Any]] = {"bottom-up": _build_bottom_up, "hybrid": _build_hybrid}


def add_pipeline_arguments(p: argparse.ArgumentParser, focus: str | None = None, live: bool = False) -> None:
    """Options shared by ``run``, ``demo`` and the ROS nodes. Pipeline options default to the
    ``--preset``'s values (``focus=None``: hybrid when a detector is available, else bottom-up;
    ``live``: refine in a time budget by default, for sources that do not wait)."""
    from ..pipeline import PRESETS
    from ..types import PERPLEXITY_KINDS

    nov, th = PRESETS["novelty"], PRESETS["thesis"]
    g = p.add_argument_group("pipeline (defaults: the --preset's)")
    focus_help = "run: hybrid when a detector is available, else bottom-up; demo: bottom-up" if focus is None else focus
    g.add_argument("--focus", default=focus, help="focus mode: " + ", ".join(sorted(FOCUS_BUILDERS)) + f" (default: {focus_help})")
    g.add_argument("--preset", choices=tuple(PRESETS), default="novelty",
                   help="option set: novelty (default: place-novelty score, calibrated gate; docs/running.md) or thesis "
                        "(the seed thesis / ROST: topic perplexity, band k_lo..k_hi, 30 s warm-up)")
    g.add_argument("--score", default=None, choices=PERPLEXITY_KINDS,
                   help=f"curiosity score, a perplexity kind of the topic model (novelty: {nov['score']}; thesis: {th['score']})")
    budget_help = ("topic refinement time per frame, ms (default for live sources: the preset's "
                   f"{nov['budget_ms']:g}; files refine a fixed --refine-samples per frame, for identical replays)")
    g.add_argument("--budget-ms", type=float, default=nov["budget_ms"] if live else None, help=budget_help)
    g.add_argument("--refine-samples", type=int, default=None, metavar="N",
                   help=f"word resamples per frame for files (deterministic; default {nov['refine_samples']})")
    g.add_argument("--topics", type=int, default=None, metavar="K", help=f"number of topics (novelty: {nov['n_topics']}; thesis: {th['n_topics']})")
    g.add_argument("--warmup-s", type=float, default=None, help=f"warm-up of the interpreter's statistics, s of stream time (novelty: {nov['warmup_s']:g}; thesis: {th['warmup_s']:g})")
    g.add_argument("--gate-z", type=float, default=None, help=f"novelty gate: a frame has a focus only when its most novel cell is this many robust sigmas above the running statistics (default {nov['gate_z']:g}; novelty interpreter)")
    g.add_argument("--isolation-z", default=None, metavar="Z|off",
                   help=f"novelty gate: the most novel cell must also stand this many sigmas above everything outside its own region "
                        f"(a new object is one peak; a broad change lifts several) (default {nov['isolation_z']:g}; 'off': the peak alone; "
                        "novelty interpreter)")
    g.add_argument("--cell-z", type=float, default=None, help=f"cells above this many sigmas form the focus regions (default {nov['cell_z']:g}; novelty interpreter)")
    g.add_argument("--k-lo", type=float, default=None, help=f"thesis interpreter: lower band edge, sigmas above the mean (default {th['k_lo']:g})")
    g.add_argument("--k-hi", type=float, default=None, help=f"thesis interpreter: upper band edge (default {th['k_hi']:g}; 'inf' for none)")
    g.add_argument("--scoring", choices=("mass", "area", "peak"), default="mass", help="thesis interpreter: how groups of cells are ranked (default mass)")
    g.add_argument("--cell-px", type=int, default=None, help=f"cell size, pixels (novelty: {nov['cell_size_px']}; thesis: {th['cell_size_px']})")
    g.add_argument("--seed", type=int, default=0, help="random seed of the topic model (default 0)")
    g.add_argument("--words", default=None, help=f"visual word types, comma-separated from orb,hue,intensity,texture (novelty: {nov['words']}; thesis: {th['words']}, ROST's)")
    g.add_argument("--alpha", type=float, default=None, help="topic model: Dirichlet prior of the cell topic mixtures (default 0.1, ROST's)")
    g.add_argument("--beta", type=float, default=None, help=f"topic model: Dirichlet prior of the topic word distributions (novelty: {nov['beta']:g}; thesis: {th['beta']:g})")
    g.add_argument("--no-video", action="store_true", help="do not write overlay.mp4")
    g.add_argument("--max-frames", type=int, default=None, help="stop after this many frames")
    h = p.add_argument_group("hybrid focus (--focus hybrid)")
    h.add_argument("--detect-every", type=int, default=3, metavar="N", help="run the detector at least every N frames, and before a new target starts (default 3)")
    h.add_argument("--detect-beside", action="store_true", help="run the detector on a second core beside the loop (about twice the frames/s on two cores); "
                   "its detections are then --detect-every frames old, moved by the ego-motion, so a known object or an object of interest just come into view can be missed for that long")
    h.add_argument("--classes", default=None, help="objects of interest (top-down task), e.g. bottle,cup: when detected they are the focus")
    h.add_argument("--model", default=None, metavar="PATH", help="detector model (.onnx NanoDet/YOLO, .pt ultralytics); default: the shipped NanoDet-m COCO")
    from ..detect.base import DEFAULT_CONF

    h.add_argument("--conf", type=float, default=DEFAULT_CONF, help=f"detector confidence threshold (default {DEFAULT_CONF:g})")
    h.add_argument("--overlap", type=float, default=0.5, help="a curious region at least this much inside a known object's box is skipped (default 0.5)")
    h.add_argument("--confirm-frames", type=int, default=5, metavar="N", help="frames a target must be held to become a novel target (default 5)")
    h.add_argument("--motion", default=None, metavar="FILE", help="ego-motion CSV: t_s,x_m,y_m,yaw_rad (robot poses) or t_s,dx_px,dy_px (image shifts); default: estimated from the images")
    h.add_argument("--camera", choices=("downward", "forward"), default=None, help="camera model for a pose file: downward (metres -> pixels by altitude) or forward (yaw -> horizontal shift)")
    h.add_argument("--focal-px", type=float, default=None, help="focal length in pixels (pose files)")
    h.add_argument("--hfov-deg", type=float, default=None, help="horizontal field of view in degrees, instead of --focal-px")
    h.add_argument("--altitude-m", type=float, default=None, help="height of a downward camera above the ground, metres")
    h.add_argument("--depth-m", type=float, default=None, help="typical scene distance of a forward camera, metres (adds the sideways term)")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "run",
        help="find what is new in a video, image folder or camera",
        description="Run the curiosity loop (words -> topic model -> perplexity -> focus) on INPUT.",
    )
    p.add_argument("input", metavar="INPUT", help="video file, folder of images (sorted by name), ROS 1 .bag, ROS 2 bag folder, .mcap, or camera index (e.g. 0)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    p.add_argument("--topic", default=None, help="image topic of a bag or MCAP input (default: its only image topic)")
    p.add_argument("--fps", type=float, default=None, help="frame rate for inputs without timestamps (required for image folders)")
    add_pipeline_arguments(p)
    from ._robot import add_robot_arguments

    add_robot_arguments(p)
    p.add_argument("--no-report", action="store_true", help="do not write DIR/report.html (a self-contained page of the run)")
    p.add_argument("--mcap", default=None, metavar="FILE", help="also write the run as an MCAP file that Foxglove opens as it is "
                   "(frames, score heat map, focus and detections as image annotations; docs/report.md)")
    c = p.add_argument_group("checkpoints (file inputs, with --no-video)")
    c.add_argument("--checkpoint-every", type=int, default=None, metavar="N",
                   help="save the run's whole state to DIR/checkpoint.pkl every N frames (removed when the run completes)")
    c.add_argument("--resume", action="store_true",
                   help="go on from DIR/checkpoint.pkl (same input and options): the outputs are cut back to it and the run continues; "
                        "the result is byte-identical to an uninterrupted run")
    p.set_defaults(func=_main)


def _check_args(args: argparse.Namespace) -> None:
    if args.focus is None:
        # `run` and the ROS nodes default to the hybrid focus when they can; `demo` shows the bottom-up loop
        auto = getattr(args, "command", "run") in ("run", "ros1", "ros2")
        args.focus = "hybrid" if auto and detector_available() else "bottom-up"
        if auto and args.focus == "bottom-up":
            log.info("no detector available (onnxruntime missing): bottom-up focus")
    if args.focus not in FOCUS_BUILDERS:
        known = ", ".join(sorted(FOCUS_BUILDERS))
        raise CLIError(f"--focus {args.focus!r} is not available; choose one of: {known}")
    if args.detect_every < 1:
        raise CLIError(f"--detect-every must be >= 1, got {args.detect_every}")
    if not 0.0 <= args.conf <= 1.0:
        raise CLIError(f"--conf must be in [0, 1], got {args.conf}")
    if not 0.0 < args.overlap <= 1.0:
        raise CLIError(f"--overlap must be in (0, 1], got {args.overlap}")
    if args.confirm_frames < 1:
        raise CLIError(f"--confirm-frames must be >= 1, got {args.confirm_frames}")
    for name in ("focal_px", "altitude_m", "depth_m"):
        v = getattr(args, name)
        if v is not None and not (v > 0 and math.isfinite(v)):
            raise CLIError(f"--{name.replace('_', '-')} must be > 0, got {v}")
    if args.focus != "hybrid":
        used = [opt for opt, v in (("--motion", args.motion), ("--classes", args.classes), ("--model", args.model)) if v is not None]
        if used:
            raise CLIError(f"{', '.join(used)} only apply to --focus hybrid (this run uses --focus {args.focus})")
    if args.budget_ms is not None and not (args.budget_ms >= 0 and math.isfinite(args.budget_ms)):
        raise CLIError(f"--budget-ms must be >= 0, got {args.budget_ms}")
    if args.refine_samples is not None and args.refine_samples < 0:
        raise CLIError(f"--refine-samples must be >= 0, got {args.refine_samples}")
    if args.topics is not None and args.topics < 2:
        raise CLIError(f"--topics must be >= 2, got {args.topics}")
    if args.cell_px is not None and args.cell_px < 4:
        raise CLIError(f"--cell-px must be >= 4, got {args.cell_px}")
    if args.warmup_s is not None and not (args.warmup_s >= 0 and math.isfinite(args.warmup_s)):
        raise CLIError(f"--warmup-s must be >= 0, got {args.warmup_s}")
    for name in ("alpha", "beta"):
        v = getattr(args, name)
        if v is not None and not (v > 0 and math.isfinite(v)):
            raise CLIError(f"--{name} must be a finite number > 0, got {v}")
    for name in ("gate_z", "cell_z"):
        v = getattr(args, name, None)
        if v is not None and not math.isfinite(v):
            raise CLIError(f"--{name.replace('_', '-')} must be a finite number, got {v}")
    cell_z = args.cell_z if args.cell_z is not None else _preset_value(args, "cell_z")
    if args.gate_z is not None and cell_z is not None and args.gate_z < cell_z:
        raise CLIError(f"--gate-z ({args.gate_z}) must be >= --cell-z: the gate keeps the best of the accepted cells")
    if getattr(args, "words", None) is not None:
        from ..words import parse_word_types

        try:
            parse_word_types(args.words)
        except ValueError as exc:
            raise CLIError(f"--words: {exc}") from None
    interp = _preset_value(args, "interpreter")
    thesis_only = [o for o, v in (("--k-lo", args.k_lo), ("--k-hi", args.k_hi)) if v is not None]
    iso = getattr(args, "isolation_z", None)
    if iso is not None and iso != "off":
        try:
            args.isolation_z = float(iso)
        except ValueError:
            raise CLIError(f"--isolation-z takes a number or 'off', got {iso!r}") from None
        if not math.isfinite(args.isolation_z):
            raise CLIError(f"--isolation-z must be a finite number or 'off', got {iso!r}")
    novelty_only = [o for o, v in (("--gate-z", args.gate_z), ("--cell-z", args.cell_z), ("--isolation-z", iso)) if v is not None]
    if interp == "novelty" and thesis_only:
        raise CLIError(f"{', '.join(thesis_only)} set the thesis interpreter's band; this run uses --preset {args.preset} "
                       "(the novelty gate: --gate-z, --cell-z); use --preset thesis")
    if interp == "thesis" and novelty_only:
        raise CLIError(f"{', '.join(novelty_only)} set the novelty gate; --preset thesis uses the band --k-lo/--k-hi")
    if args.max_frames is not None and args.max_frames < 1:
        raise CLIError(f"--max-frames must be >= 1, got {args.max_frames}")
    if getattr(args, "fps", None) is not None and not (args.fps > 0 and math.isfinite(args.fps)):
        raise CLIError(f"--fps must be > 0, got {args.fps}")


def _preset_value(args: argparse.Namespace, key: str) -> Any:
    from ..pipeline import PRESETS

    return PRESETS[getattr(args, "preset", "novelty")].get(key)


def _main(args: argparse.Namespace) -> int:
    from ..io import open_source

    _check_args(args)
    if args.scan is not None or args.odom is not None:
        return _main_robot(args)
    source = open_source(args.input, fps=args.fps, max_frames=args.max_frames, topic=args.topic)
    if getattr(source, "is_live", False) and args.budget_ms is None:
        # a camera does not wait: refine in the time budget (files replay identically instead)
        args.budget_ms = _preset_value(args, "budget_ms")
    every = getattr(args, "checkpoint_every", None)
    resume = None
    if every is not None and every < 1:
        raise CLIError(f"--checkpoint-every must be >= 1, got {every}")
    if (every is not None or getattr(args, "resume", False)) and (not args.no_video or getattr(source, "is_live", False)):
        raise CLIError("--checkpoint-every and --resume need a file input and --no-video (an overlay video cannot be continued)")
    with source:
        if getattr(args, "resume", False):
            from ._checkpoint import load_checkpoint

            resume = load_checkpoint(Path(args.out), getattr(source, "name", str(source)), _params(args))
            pipeline = resume["pipeline"]
            log.info("resuming %s at frame %d", args.out, resume["counters"].next_frame)
        else:
            pipeline = FOCUS_BUILDERS[args.focus](args)
        try:
            summary = execute_run(source, Path(args.out), pipeline, video=not args.no_video, params=_params(args),
                                  checkpoint_every=every, resume=resume, mcap=None if args.mcap is None else Path(args.mcap))
        finally:
            if not getattr(args, "no_report", False) and (Path(args.out) / "summary.json").exists():
                _write_report(Path(args.out))
    _report(Path(args.out), summary)
    return 0


def _main_robot(args: argparse.Namespace) -> int:
    """``run LOG --scan --odom``: the robot loop (:mod:`hybridfocus.cli._robot`)."""
    from ._robot import run_robot_log

    def run(source: Any, out: Path, loop: Any, sinks: list) -> dict[str, Any]:
        return execute_run(source, out, loop, video=not args.no_video, params=_params(args),
                           mcap=None if args.mcap is None else Path(args.mcap), sinks=sinks)

    out = Path(args.out)
    try:
        summary = run_robot_log(args, FOCUS_BUILDERS[args.focus], run)
    finally:
        ran = (out / "perplexity.npz").exists() or (out / "perplexity.npz.part").exists()  # not for a laser-only log
        if not args.no_report and ran and (out / "summary.json").exists():
            _write_report(out)
    if summary.get("frames"):
        _report(Path(args.out), summary)
    return 0


def _write_report(out: Path) -> None:
    """report.html of the run; a failure here never costs the run's outputs."""
    from ._report import write_report

    try:
        log.info("%-10s %s", "report", write_report(out))
    except Exception as exc:  # the outputs are written; the page is a view of them
        log.warning("report.html could not be written: %s: %s (run `hybridfocus report %s` to retry)", type(exc).__name__, exc, out)


def _params(args: argparse.Namespace) -> dict[str, Any]:
    skip = {"func", "verbose", "command", "_argv"}
    return {k: v for k, v in vars(args).items() if k not in skip}


def _report(out: Path, summary: dict[str, Any]) -> None:
    log.info(
        "%d frames, %.1f frames/s (pipeline %.1f ms/frame); focus in %d frames",
        summary["frames"],
        summary["fps_wall"] or 0.0,
        summary["ms_per_frame"]["total"]["mean"] or 0.0,
        summary["frames_with_focus"],
    )
    for name, path in summary["outputs"].items():
        log.info("%-10s %s", name, path)
    warmup = summary.get("parameters", {}).get("warmup_s")
    if summary["frames_with_focus"] == 0 and warmup is not None and summary.get("stream_s", 0.0) < warmup:
        log.warning(
            "no focus: the input covers %.1f s of stream time, less than the %.1f s warm-up of the interpreter; "
            "use a shorter --warmup-s (or --fps to set the stream time of image folders)",
            summary.get("stream_s", 0.0), warmup,
        )


