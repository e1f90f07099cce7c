"""The run of a pipeline over a frame source into an output folder (L3): source -> loop -> sinks.

:func:`execute_run` is what ``hybridfocus run``, ``demo`` and ``batch`` share. The pipeline is a
:class:`~hybridfocus.pipeline.BottomUpPipeline`, a :class:`~hybridfocus.hybrid_pipeline.HybridPipeline`
or a :class:`~hybridfocus.robot.RobotLoop` around one (a robot log: scans and poses beside the
frames). The run always writes focus.csv, perplexity.npz and summary.json (and, on request, the
overlay video and an MCAP file); further *sinks* (the map of a robot log,
:class:`hybridfocus.cli._robot.MapSink`) get every frame's result and add their outputs.
"""

from __future__ import annotations

import logging
import math
import os
import signal
import threading
import time
from pathlib import Path
from typing import Any, Callable, Protocol

import numpy as np

from . import CLIError, make_output_dir
from .._stats import StageStats, StreamStats

__all__ = ["execute_run", "summarise_timings", "Sink"]

log = logging.getLogger("hybridfocus.run")


class Sink(Protocol):
    """An output beside the run's own: ``write`` per frame, ``close`` once (also after an error)."""

    outputs: dict[str, Path]

    def write(self, frame: Any, result: Any) -> None: ...

    def close(self, status: str) -> dict[str, Any]: ...


class _RecordGuard:
    """Ctrl-C and SIGTERM that land while one frame's records are written (focus.csv row,
    perplexity.npz row, counters) are raised when the block ends, so a frame is recorded all or
    not at all. Installed as the signals' handler for the run (main thread only); other signals and
    other threads are left alone. A per-thread signal mask would not do: the process's other threads
    (decoder, progress bar, numba) would take the signal."""

    _SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.active = False
        self.pending: tuple[int, Any] | None = None
        self._previous: dict[int, Any] = {}

    def install(self) -> "_RecordGuard":
        if threading.current_thread() is threading.main_thread():
            for sig in self._SIGNALS:
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def uninstall(self) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()

    def _handle(self, signum: int, frame: Any) -> None:
        if self.active:
            self.pending = (signum, frame)
        else:
            self._deliver(signum, frame)

    def _deliver(self, signum: int, frame: Any) -> None:
        handler = self._previous.get(signum)
        if callable(handler):
            handler(signum, frame)
        elif handler == signal.SIG_IGN:
            return
        elif signum == signal.SIGINT:
            raise KeyboardInterrupt
        else:  # the default action of SIGTERM: end the process, as it would have without the guard
            self.uninstall()
            os.kill(os.getpid(), signum)

    def __enter__(self) -> "_RecordGuard":
        self.active = True
        return self

    def __exit__(self, *exc: object) -> None:
        self.active = False
        if self.pending is not None:
            pending, self.pending = self.pending, None
            self._deliver(*pending)


def summarise_timings(timings: list[dict[str, float]], skip_first: int = 2) -> dict[str, dict[str, float]]:
    """Mean / median / p95 milliseconds per stage, leaving out the first ``skip_first`` frames
    (numba compiles or loads its kernels on frames 0 and 1) when there are more frames than that."""
    st = StageStats(skip_first)
    for row in timings:
        st.add(row)
    return st.summary()


def execute_run(
    source: Any,
    out: Path,
    pipeline: Any,
    *,
    video: bool = True,
    params: dict[str, Any] | None = None,
    progress: bool | None = None,
    on_step: Callable[[Any, Any], None] | None = None,
    checkpoint_every: int | None = None,
    resume: dict[str, Any] | None = None,
    mcap: Path | None = None,
    rerun: Path | None = None,
    sinks: list[Sink] | tuple[Sink, ...] = (),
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
    checkpoint_every : int, optional
        Write ``out/checkpoint.pkl`` every this many frames (:mod:`hybridfocus.cli._checkpoint`;
        not with ``video``). It is removed when the run completes.
    mcap : Path, optional
        Also write the run as an MCAP file for Foxglove (:mod:`hybridfocus.io.foxglove_mcap`).
    rerun : Path, optional
        Also write the run as a Rerun recording (:mod:`hybridfocus.io.rerun_rrd`).
    sinks : list, optional
        More outputs (:class:`Sink`): each gets ``(frame, result)`` per frame (``result`` is what
        ``pipeline.step`` returned: a :class:`~hybridfocus.robot.LoopResult` for a robot loop) and is
        closed at the end; the summary files what ``close`` returns under its ``name``.
    resume : dict, optional
        A checkpoint (``load_checkpoint``) to go on from: ``pipeline`` must be its pipeline, the
        outputs are cut back to its positions and the frames it has done are skipped.

    Returns
    -------
    dict
        The summary (also written to ``out/summary.json``). On an error or an interrupt the
        outputs so far are closed and the summary is written with ``status`` saying what
        happened, then the exception propagates.
    """
    from tqdm import tqdm

    from ..io import FocusCsvWriter, H264Writer, PerplexityNpzWriter, write_json_atomic
    from ._checkpoint import CHECKPOINT_NAME, RunCounters, save_checkpoint

    if (checkpoint_every is not None or resume is not None) and (video or mcap is not None or rerun is not None):
        raise CLIError("--checkpoint-every and --resume need --no-video and no --mcap or --rerun: a video or recording being written "
                       "cannot be continued")
    out = Path(out)
    make_output_dir(out)
    outputs = {"focus": out / "focus.csv", "perplexity": out / "perplexity.npz", "summary": out / "summary.json"}
    if video:
        outputs["overlay"] = out / "overlay.mp4"
    from ._viewers import open_viewers

    viewers = open_viewers(mcap, rerun)  # recordings for a viewer: Foxglove's MCAP, Rerun's .rrd
    outputs.update({k: Path(v) for k, v in (("mcap", mcap), ("rerun", rerun)) if v is not None})
    csv_w = FocusCsvWriter(outputs["focus"], resume_at=None if resume is None else resume["csv_pos"])
    bottom = getattr(pipeline, "bottom_up", pipeline)
    npz_w = PerplexityNpzWriter(outputs["perplexity"], kind=str(getattr(bottom, "score", "topic")),
                                resume_at=None if resume is None else resume["part_pos"])
    vid_w = None
    model = getattr(bottom, "model", None)
    if checkpoint_every is None and resume is None and callable(getattr(model, "cell_topic_counts", None)):
        from ._topics_sink import TopicSink  # what the topics look like and how they share each frame

        sinks = [TopicSink(out, model), *sinks]
    # bounded per-run statistics: nothing here grows with the number of frames
    c: RunCounters = RunCounters() if resume is None else resume["counters"]
    gate = getattr(bottom, "frame_gate_z", getattr(getattr(bottom, "interpreter", None), "gate_z", None))
    status = "running"
    t_wall0 = time.perf_counter()
    prev_image = None
    bar = tqdm(total=getattr(source, "frame_count", None), unit="frame", disable=(None if progress is None else not progress), leave=False)
    resume_from = c.next_frame
    bar.update(resume_from)
    guard = _RecordGuard().install()
    try:
        for frame in source:
            if frame.index < c.next_frame:  # done before the checkpoint
                continue
            result = pipeline.step(frame.image, frame.stamp_ns)
            step = getattr(result, "step", result)  # a robot loop's LoopResult holds the pipeline's result
            t_s = frame.stamp_ns * 1e-9
            with guard:  # one frame's records: all or none
                c.t_span = [min(c.t_span[0], t_s), max(c.t_span[1], t_s)]
                novelty = float(getattr(step, "novelty", math.nan))
                csv_w.write(frame.index, t_s, step.focus, novelty=novelty)
                if math.isfinite(novelty):
                    c.novelties.add(novelty)
                    c.n_above_gate += int(gate is not None and novelty >= gate)
                if step.perplexity is not None:
                    c.grid = step.perplexity.shape
                    npz_w.append(step.perplexity.values, t_s, novelty=novelty)
                else:
                    if c.grid is None:
                        c.grid = _grid_of(pipeline, frame.image)
                    npz_w.append(np.full(c.grid, np.nan, np.float32), t_s, novelty=novelty)
                c.timings.add(step.timings_ms)
                c.n_words.add(step.n_words)
                c.n_res.add(step.n_resamples)
                c.n_focus += int(step.focus.has_focus)
                decision = getattr(step, "decision", None)
                if isinstance(decision, str):  # a hybrid step; "none" too before the first described frame, as focus.csv
                    c.decisions[decision] = c.decisions.get(decision, 0) + 1
                if getattr(step, "hybrid", None) is not None:
                    c.n_detect += int(step.detections is not None)
                c.next_frame = frame.index + 1
            if video or viewers:
                described = step.perplexity_frame
                shown = prev_image if (described is not None and described != frame.index and prev_image is not None) else frame.image
                if video:
                    if vid_w is None:
                        vid_w = _OverlayVideo(H264Writer, outputs["overlay"], getattr(source, "nominal_fps", None))
                    vid_w.write(_overlay(shown, step), t_s)
                for viewer in viewers:
                    viewer.write(frame.index, shown, step)
                    if step is not result:  # a robot loop: pose, map, landmarks, goal
                        viewer.write_robot(result, pipeline)
                prev_image = frame.image
            if checkpoint_every is not None and c.next_frame % int(checkpoint_every) == 0:
                npz_w.flush()
                save_checkpoint(out, pipeline, c, (csv_w.tell(), csv_w.n_rows), npz_w.tell(), params,
                                getattr(source, "name", str(source)))
            for sink in sinks:
                sink.write(frame, result)
            if on_step is not None:
                on_step(frame, step)
            bar.update(1)
            if c.timings.count % 10 == 0:
                bar.set_postfix(ms=f"{step.timings_ms['total']:.1f}", focus=c.n_focus)
        status = "complete"
    except KeyboardInterrupt:
        status = "interrupted"
        raise
    except BaseException as exc:
        status = f"error: {exc}"
        raise
    finally:
        guard.uninstall()
        bar.close()
        wall = time.perf_counter() - t_wall0
        csv_w.close()
        checkpointed = (checkpoint_every is not None or resume is not None) and status != "complete"
        npz_w.close(keep_records=checkpointed)  # a checkpoint points into the records: keep them to resume
        if status == "complete":
            (out / CHECKPOINT_NAME).unlink(missing_ok=True)
        # a writer that fails to close must not cost the summary (nor the other writers their close)
        close_errors: list[tuple[str, Exception]] = []

        def _close(what: str, fn: Any, *args: Any) -> Any:
            try:
                return fn(*args)
            except Exception as e:  # reported in the summary, raised after it is written
                close_errors.append((what, e))
                return None

        if vid_w is not None:
            _close("overlay video", vid_w.close)
        for viewer in viewers:
            _close(f"recording {getattr(viewer, 'path', '')}", viewer.close)
        extra: dict[str, Any] = {}
        for sink in sinks:
            name = getattr(sink, "name", type(sink).__name__)
            extra[name] = _close(name, sink.close, status)
            outputs.update(sink.outputs)
        raise_close = bool(close_errors) and status == "complete"  # else the run's own exception goes on
        if raise_close:
            status = "error: " + "; ".join(f"closing the {w}: {e}" for w, e in close_errors)
        timings, n_focus, decisions, t_span = c.timings, c.n_focus, c.decisions, c.t_span
        n = timings.count
        ms = timings.summary() if n else {}
        summary = {
            "status": status,
            "input": getattr(source, "name", str(source)),
            "input_path": _input_path(source),
            "image_wh": getattr(source, "image_wh", None),
            "input_losses": getattr(source, "losses", {"skipped": 0, "items": []}),
            "frames": n,
            "frames_with_focus": n_focus,
            "stream_s": (t_span[1] - t_span[0]) if n else 0.0,
            "wall_s": wall,
            "fps_wall": n / wall if n and wall > 0 else None,
            "fps_pipeline": (1e3 / ms["total"]["mean"]) if n else None,
            "ms_per_frame": ms,
            "first_frames_ms": timings.first,
            "novelty": _novelty_summary(c.novelties, gate, c.n_above_gate),
            "words_per_frame": c.n_words.mean if n else None,
            "resamples_per_frame": c.n_res.mean if n else None,
            "parameters": params or {},
            "pipeline": repr(pipeline),
            **({"decisions": decisions, "detector_runs": int(getattr(pipeline, "n_detections_", c.n_detect))} if decisions else {}),
            **({"resumed_at_frame": resume_from} if resume is not None else {}),
            **extra,
            "outputs": {k: str(v) for k, v in outputs.items()},
        }
        write_json_atomic(outputs["summary"], summary)
        if raise_close:
            raise close_errors[0][1]
    return summary


def _novelty_summary(v: StreamStats, gate: float | None, n_above: int) -> dict[str, Any]:
    """The novelty gate's threshold and the frames' novelty scores (empty for the thesis interpreter)."""
    out: dict[str, Any] = {"gate_z": gate, "frames_scored": v.count}
    if v.count:
        out.update({"mean": v.mean, "median": v.quantile(0.5), "p95": v.quantile(0.95), "max": v.max,
                    "frames_above_gate": n_above if gate is not None else None})
    return out


def _grid_of(pipeline: Any, image: np.ndarray) -> tuple[int, int]:
    bottom_up = getattr(pipeline, "bottom_up", pipeline)
    s = int(getattr(getattr(bottom_up, "model", None), "cell_size_px", 32))
    from ..geometry import grid_shape

    return grid_shape(image.shape[1::-1], s)


def _input_path(source: Any) -> str | None:
    """The absolute path of a file input (for the report's thumbnails from any folder), else None."""
    path = getattr(source, "path", None) or getattr(source, "folder", None)
    if path is None:
        return None
    try:
        return str(Path(path).resolve())
    except (OSError, RuntimeError, TypeError):
        return None


class _OverlayVideo:
    """The overlay video at the stream's frame rate: the source's when it has one (a video file,
    ``--fps``), else measured from the first frames' stamps (a bag, a camera): up to
    ``PROBE_FRAMES`` frames wait for it, and are written when it is known (or at the close)."""

    PROBE_FRAMES = 10

    def __init__(self, writer_cls: Any, path: Path, fps: float | None) -> None:
        self._cls, self._path = writer_cls, path
        self._writer = writer_cls(path, fps=float(fps)) if fps else None
        self._held: list[tuple[np.ndarray, float]] = []

    def write(self, image: np.ndarray, t_s: float) -> None:
        if self._writer is None:
            self._held.append((image, float(t_s)))
            if len(self._held) >= self.PROBE_FRAMES:
                self._open_from_stamps()
            return
        self._writer.write(image)

    def _open_from_stamps(self) -> None:
        held, self._held = self._held, []
        span = held[-1][1] - held[0][1] if len(held) > 1 else 0.0
        fps = (len(held) - 1) / span if span > 0 else 30.0
        fps = float(min(max(fps, 0.5), 240.0))
        log.info("overlay video at %.3g frames/s, measured from the stamps of its first %d frames", fps, len(held))
        self._writer = self._cls(self._path, fps=fps)
        for image, _ in held:
            self._writer.write(image)

    def close(self) -> None:
        if self._writer is None:
            if not self._held:
                return
            self._open_from_stamps()
        self._writer.close()


def _overlay(image: np.ndarray, step: Any) -> np.ndarray:
    from ..viz import render_step

    return render_step(image, step, timing=False)  # no wall-clock time on the frames: the same video every run
