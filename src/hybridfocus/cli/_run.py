"""``hybridfocus run INPUT --out DIR``: the curiosity loop on a video, image folder or camera.

Outputs (written as the run goes, so an interrupted run keeps everything up to the last frame):

* ``DIR/focus.csv`` - one row per input frame (flushed per row);
* ``DIR/perplexity.npz`` - ``topic`` float32 [frames, rows, cols], ``t_s`` float64 [frames]
  (rewritten atomically every 25 frames and at the end);
* ``DIR/overlay.mp4`` - H.264 overlay (unless ``--no-video``);
* ``DIR/summary.json`` - parameters, frames, frames per second, per-stage milliseconds.

Row t of focus.csv and of perplexity.npz, and frame t of the overlay, hold the analysis
that the pipeline produced *at* input frame t: the topic perplexity of frame t-1's cells
(as ROST does) and the focus found in it. The overlay draws it on frame t-1's image, which
it describes; t_s is the time of input frame t.
"""

from __future__ import annotations

import argparse
import logging
import math
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from . import CLIError

__all__ = ["register", "execute_run", "FOCUS_BUILDERS", "summarise_timings"]

log = logging.getLogger("hybridfocus.run")


def _build_bottom_up(args: argparse.Namespace) -> Any:
    from ..pipeline import build_bottom_up_pipeline

    return build_bottom_up_pipeline(
        n_topics=args.topics,
        budget_ms=args.budget_ms,
        warmup_s=args.warmup_s,
        k_lo=args.k_lo,
        k_hi=args.k_hi,
        scoring=args.scoring,
        cell_size_px=args.cell_px,
        random_state=args.seed,
    )


#: ``--focus`` mode -> builder(args) returning an object with ``step(image_bgr, stamp_ns)``
#: giving a StepResult-like result. The hybrid focus (issue 6) registers "hybrid" here.
FOCUS_BUILDERS: dict[str, Callable[[argparse.Namespace], Any]] = {"bottom-up": _build_bottom_up}


def add_pipeline_arguments(
    p: argparse.ArgumentParser,
    warmup_s: float = 30.0,
    topics: int = 32,
    k_lo: float = 1.0,
    k_hi: float = 2.0,
    cell_px: int = 32,
) -> None:
    """Options shared by ``run`` and ``demo`` (the keywords are their defaults)."""
    g = p.add_argument_group("pipeline")
    g.add_argument("--focus", default="bottom-up", help="focus mode: " + ", ".join(sorted(FOCUS_BUILDERS)) + " (default bottom-up)")
    g.add_argument("--budget-ms", type=float, default=4.0, help="topic refinement time per frame, ms (default 4)")
    g.add_argument("--topics", type=int, default=topics, metavar="K", help=f"number of topics (default {topics})")
    g.add_argument("--warmup-s", type=float, default=warmup_s, help=f"warm-up of the interpreter's statistics, s of stream time (default {warmup_s:g})")
    g.add_argument("--k-lo", type=float, default=k_lo, help=f"lower band edge, sigmas above the mean (default {k_lo:g})")
    g.add_argument("--k-hi", type=float, default=k_hi, help=f"upper band edge, sigmas above the mean (default {k_hi:g}; 'inf' for none)")
    g.add_argument("--scoring", choices=("mass", "area", "peak"), default="mass", help="how groups of cells are ranked (default mass)")
    g.add_argument("--cell-px", type=int, default=cell_px, help=f"cell size, pixels (default {cell_px})")
    g.add_argument("--seed", type=int, default=0, help="random seed of the topic model (default 0)")
    g.add_argument("--no-video", action="store_true", help="do not write overlay.mp4")
    g.add_argument("--max-frames", type=int, default=None, help="stop after this many frames")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "run",
        help="find what is new in a video, image folder or camera",
        description="Run the curiosity loop (words -> topic model -> perplexity -> focus) on INPUT.",
    )
    p.add_argument("input", metavar="INPUT", help="video file, folder of images (sorted by name), or camera index (e.g. 0)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    p.add_argument("--fps", type=float, default=None, help="frame rate for inputs without timestamps (required for image folders)")
    add_pipeline_arguments(p)
    p.set_defaults(func=_main)


def _check_args(args: argparse.Namespace) -> None:
    if args.focus not in FOCUS_BUILDERS:
        known = ", ".join(sorted(FOCUS_BUILDERS))
        hint = " (the hybrid focus is not part of this version yet)" if args.focus == "hybrid" else ""
        raise CLIError(f"--focus {args.focus!r} is not available{hint}; choose one of: {known}")
    if not (args.budget_ms >= 0 and math.isfinite(args.budget_ms)):
        raise CLIError(f"--budget-ms must be >= 0, got {args.budget_ms}")
    if args.topics < 2:
        raise CLIError(f"--topics must be >= 2, got {args.topics}")
    if not (args.warmup_s >= 0 and math.isfinite(args.warmup_s)):
        raise CLIError(f"--warmup-s must be >= 0, got {args.warmup_s}")
    if args.max_frames is not None and args.max_frames < 1:
        raise CLIError(f"--max-frames must be >= 1, got {args.max_frames}")
    if getattr(args, "fps", None) is not None and not (args.fps > 0 and math.isfinite(args.fps)):
        raise CLIError(f"--fps must be > 0, got {args.fps}")


def _main(args: argparse.Namespace) -> int:
    from ..io import open_source

    _check_args(args)
    source = open_source(args.input, fps=args.fps, max_frames=args.max_frames)
    with source:
        pipeline = FOCUS_BUILDERS[args.focus](args)
        summary = execute_run(source, Path(args.out), pipeline, video=not args.no_video, params=_params(args))
    _report(Path(args.out), summary)
    return 0


def _params(args: argparse.Namespace) -> dict[str, Any]:
    skip = {"func", "verbose", "command"}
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


def summarise_timings(timings: list[dict[str, float]], skip_first: int = 2) -> dict[str, dict[str, float | None]]:
    """Mean / median / p95 milliseconds per stage, leaving out the first ``skip_first`` frames
    (numba compiles or loads its kernels on frames 0 and 1) when there are more frames than that."""
    rows = timings[skip_first:] if len(timings) > skip_first else timings
    out: dict[str, dict[str, float | None]] = {}
    keys = list(rows[0]) if rows else []
    for k in keys:
        v = np.array([r[k] for r in rows], dtype=np.float64)
        out[k] = {"mean": float(v.mean()), "median": float(np.median(v)), "p95": float(np.percentile(v, 95))}
    return out


def execute_run(
    source: Any,
    out: Path,
    pipeline: Any,
    *,
    video: bool = True,
    params: dict[str, Any] | None = None,
    progress: bool | None = None,
    on_step: Callable[[Any, Any], None] | None = None,
) -> dict[str, Any]:
    """Run ``pipeline`` over ``source`` and write the outputs into ``out``.

    Parameters
    ----------
    source : FrameSource
        Yields ``(index, stamp_ns, image)``.
    out : Path
        Output folder (created).
    pipeline : object with ``step(image_bgr, stamp_ns) -> StepResult``
    video : bool
        Write ``overlay.mp4``.
    params : dict, optional
        Recorded in ``summary.json``.
    progress : bool, optional
        Show a tqdm bar (default: only on a terminal).
    on_step : callable(frame, step), optional
        Called after every frame (e.g. to collect results).

    Returns
    -------
    dict
        The summary (also written to ``out/summary.json``). On an error or an interrupt the
        outputs so far are closed and the summary is written with ``status`` saying what
        happened, then the exception propagates.
    """
    from tqdm import tqdm

    from ..io import FocusCsvWriter, H264Writer, PerplexityNpzWriter, write_json_atomic

    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CLIError(f"cannot create output folder {str(out)!r}: {exc.strerror}") from exc
    outputs = {"focus": out / "focus.csv", "perplexity": out / "perplexity.npz", "summary": out / "summary.json"}
    if video:
        outputs["overlay"] = out / "overlay.mp4"
    csv_w = FocusCsvWriter(outputs["focus"])
    npz_w = PerplexityNpzWriter(outputs["perplexity"])
    vid_w = None
    timings: list[dict[str, float]] = []
    n_focus = 0
    n_words: list[int] = []
    n_res: list[int] = []
    status = "running"
    grid: tuple[int, int] | None = None
    t_wall0 = time.perf_counter()
    prev_image = None
    bar = tqdm(total=getattr(source, "frame_count", None), unit="frame", disable=(None if progress is None else not progress), leave=False)
    try:
        for frame in source:
            step = pipeline.step(frame.image, frame.stamp_ns)
            t_s = frame.stamp_ns * 1e-9
            csv_w.write(frame.index, t_s, step.focus)
            if step.perplexity is not None:
                grid = step.perplexity.shape
                npz_w.append(step.perplexity.values, t_s)
            else:
                if grid is None:
                    grid = _grid_of(pipeline, frame.image)
                npz_w.append(np.full(grid, np.nan, np.float32), t_s)
            if video:
                if vid_w is None:
                    vid_w = H264Writer(outputs["overlay"], fps=_video_fps(source))
                described = step.perplexity_frame
                shown = prev_image if (described is not None and described != frame.index and prev_image is not None) else frame.image
                vid_w.write(_overlay(shown, step))
                prev_image = frame.image
            timings.append(dict(step.timings_ms))
            n_words.append(step.n_words)
            n_res.append(step.n_resamples)
            n_focus += int(step.focus.has_focus)
            if on_step is not None:
                on_step(frame, step)
            bar.update(1)
            if len(timings) % 10 == 0:
                bar.set_postfix(ms=f"{step.timings_ms['total']:.1f}", focus=n_focus)
        status = "complete"
    except KeyboardInterrupt:
        status = "interrupted"
        raise
    except BaseException as exc:
        status = f"error: {exc}"
        raise
    finally:
        bar.close()
        wall = time.perf_counter() - t_wall0
        csv_w.close()
        npz_w.close()
        if vid_w is not None:
            vid_w.close()
        n = len(timings)
        summary = {
            "status": status,
            "input": getattr(source, "name", str(source)),
            "image_wh": getattr(source, "image_wh", None),
            "frames": n,
            "frames_with_focus": n_focus,
            "wall_s": wall,
            "fps_wall": n / wall if n and wall > 0 else None,
            "fps_pipeline": (1e3 / summarise_timings(timings)["total"]["mean"]) if n else None,
            "ms_per_frame": summarise_timings(timings) if n else {},
            "first_frames_ms": timings[:2],
            "words_per_frame": float(np.mean(n_words)) if n else None,
            "resamples_per_frame": float(np.mean(n_res)) if n else None,
            "parameters": params or {},
            "pipeline": repr(pipeline),
            "outputs": {k: str(v) for k, v in outputs.items()},
        }
        write_json_atomic(outputs["summary"], summary)
    return summary


def _grid_of(pipeline: Any, image: np.ndarray) -> tuple[int, int]:
    s = int(getattr(getattr(pipeline, "model", None), "cell_size_px", 32))
    h, w = image.shape[:2]
    return -(-h // s), -(-w // s)


def _video_fps(source: Any) -> float:
    fps = getattr(source, "nominal_fps", None)
    return float(fps) if fps else 30.0


def _overlay(image: np.ndarray, step: Any) -> np.ndarray:
    from ..viz import render_step

    return render_step(image, step)
