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

from ..pipeline_options import CuriosityOptions, HybridOptions
from . import CLIError
from ._options import add_options, options_from_args
from ._runner import execute_run, summarise_timings

__all__ = ["register", "execute_run", "FOCUS_BUILDERS", "summarise_timings"]

log = logging.getLogger("hybridfocus.run")


def _curiosity_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """Keyword arguments of the bottom-up builder, from the :class:`CuriosityOptions` of ``args``."""
    return options_from_args(CuriosityOptions, args).build_kwargs()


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
    if args.camera == "downward" and args.altitude_m is None:
        raise CLIError(f"{where} and --camera downward: give the camera's height above the ground with --altitude-m H")

    def make(wh: tuple[int, int]) -> Any:
        from ..geometry import PinholeCamera

        pinhole = PinholeCamera.from_focal_or_hfov(wh, args.focal_px, args.hfov_deg)
        if args.camera == "downward":
            return DownwardCamera.from_pinhole(pinhole, args.altitude_m)
        return ForwardCamera.from_pinhole(pinhole, depth_m=args.depth_m)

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
    curiosity = _curiosity_kwargs(args)
    bottom_up_motion = curiosity.pop("motion", None)  # a fixed camera's (_check_args refused it beside --motion FILE)
    if bottom_up_motion is not None:
        motion = bottom_up_motion
    opts = options_from_args(HybridOptions, args)
    detector = load_detector(opts.model, conf_threshold=opts.conf)
    return build_hybrid_pipeline(detector, motion=motion, bottom_up_motion=bottom_up_motion,
                                 **opts.build_kwargs(live=bool(getattr(args, "live_source", False))), **curiosity)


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
    """Options shared by ``run``, ``demo``, ``batch`` and the ROS nodes: the fields of
    :class:`~hybridfocus.pipeline_options.CuriosityOptions` and
    :class:`~hybridfocus.pipeline_options.HybridOptions` (defaults: the ``--preset``'s), the focus
    mode and the run's length (``focus=None``: hybrid when a detector is available, else
    bottom-up; ``live``: refine in a time budget and detect beside the loop by default, for
    sources that do not wait)."""
    from ..pipeline import PRESETS

    g = p.add_argument_group("pipeline (defaults: the --preset's)")
    focus_help = "run: hybrid when a detector is available, else bottom-up; demo: bottom-up" if focus is None else focus
    g.add_argument("--focus", default=focus, help="focus mode: " + ", ".join(sorted(FOCUS_BUILDERS)) + f" (default: {focus_help})")
    add_options(g, CuriosityOptions, {"budget_ms": PRESETS["novelty"]["budget_ms"]} if live else None)
    g.add_argument("--no-video", action="store_true", help="do not write overlay.mp4")
    g.add_argument("--max-frames", type=int, default=None, help="stop after this many frames")
    h = p.add_argument_group("hybrid focus (--focus hybrid)")
    add_options(h, HybridOptions, {"detect_beside": True} if live else None)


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
    p.add_argument("--rerun", default=None, metavar="FILE.rrd", help="also write the run as a Rerun recording (the same content; "
                   "needs the rerun extra: pip install 'hybridfocus[rerun]'; docs/report.md)")
    c = p.add_argument_group("checkpoints (file inputs, with --no-video)")
    c.add_argument("--checkpoint-every", type=int, default=None, metavar="N",
                   help="save the run's whole state to DIR/checkpoint.pkl every N frames (removed when the run completes)")
    c.add_argument("--resume", action="store_true",
                   help="go on from DIR/checkpoint.pkl (same input and options): the outputs are cut back to it and the run continues; "
                        "the result is byte-identical to an uninterrupted run")
    p.set_defaults(func=_main)


def _check_args(args: argparse.Namespace) -> None:
    """Resolve the focus mode and check the options once (:class:`CuriosityOptions`,
    :class:`HybridOptions`; a bad value is a CLIError naming its flag)."""
    if args.focus is None:
        # `run` and the ROS nodes default to the hybrid focus when they can; `demo` shows the bottom-up loop
        auto = getattr(args, "command", "run") in ("run", "ros1", "ros2")
        args.focus = "hybrid" if auto and detector_available() else "bottom-up"
        if auto and args.focus == "bottom-up":
            log.info("no detector available (onnxruntime missing): bottom-up focus")
    if args.focus not in FOCUS_BUILDERS:
        known = ", ".join(sorted(FOCUS_BUILDERS))
        raise CLIError(f"--focus {args.focus!r} is not available; choose one of: {known}")
    curiosity = options_from_args(CuriosityOptions, args)
    args.isolation_z = curiosity.isolation_z  # normalised: a number or "off"
    hybrid = options_from_args(HybridOptions, args)
    opts = hybrid.set_options()
    if args.focus != "hybrid" and opts:
        raise CLIError(f"{', '.join(opts)} only appl{'ies' if len(opts) == 1 else 'y'} to --focus hybrid "
                       f"(this run uses --focus {args.focus})")
    if curiosity.fixed_camera and getattr(args, "motion", None) is not None:
        raise CLIError(f"--fixed-camera and --motion {args.motion}: a fixed camera has no ego-motion to read; give one of them")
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
    args.live_source = bool(getattr(source, "is_live", False))  # the detector runs beside a live loop by default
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
                                  checkpoint_every=every, resume=resume, mcap=None if args.mcap is None else Path(args.mcap),
                                  rerun=None if getattr(args, "rerun", None) is None else Path(args.rerun))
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
                           mcap=None if args.mcap is None else Path(args.mcap),
                           rerun=None if args.rerun is None else Path(args.rerun), sinks=sinks)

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
    skip = {"func", "verbose", "command", "_argv", "live_source"}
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


