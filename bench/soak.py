#!/usr/bin/env python
"""Benchmark: a long run in bounded memory, with a stable frame time (issue 16).

A synthetic 640x480 underwater stream (``hybridfocus.sim.underwater``: 300 distinct frames
rendered once, then replayed with a growing drift so the camera keeps moving) is fed through
the whole ``hybridfocus run`` path (``execute_run``: the default pipeline, focus.csv,
perplexity records, summary; ``--no-video``) as fast as the machine goes, pinned to one CPU (numba and OpenCV single-threaded). Timestamps are those
of a 30 frames/s camera, so ``--stream-minutes 60`` is one hour of stream (108 000 frames).

Sampled every ``--sample-every`` frames: the resident set size (``/proc/self/statm``) and the
per-frame loop time. Reported: RSS at the end of the first stream minute and at the end, the
growth between them (target < 5 %), the median and p99 of the frame time overall (target: p99
within 1.5x of the median) and per tenth of the run (a drift shows there), and the output
sizes (the record file grows by one record per frame; nothing is rewritten).

Where the slow tail comes from (``slow_frames``): per frame the bench also records each stage's
milliseconds (``step.timings_ms``), the thread's CPU time over the step
(``time.thread_time``), its involuntary context switches (``getrusage(RUSAGE_THREAD)``) and
the cyclic garbage collector's runs (``gc.callbacks``). Reported for the frames above the p99
against the frames near the median: the stages' mean milliseconds, wall minus CPU time (time
the thread was not running: preempted), the share preempted, and the collections; plus the
p99 / median of the CPU time alone and of the frames that were never preempted (what the
pipeline's own work varies by, the machine's noise left out).

Options: ``--stream-minutes`` (default 60; the issue's hour), ``--sample-every``, ``--out``,
``--no-pin`` (let the scheduler move the process between CPUs).
One JSON document to stdout.
"""

from __future__ import annotations

import argparse
import gc
import os
import sys
import tempfile
import resource
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from _report import emit, machine_info  # noqa: E402

FPS = 30.0
PAGE = os.sysconf("SC_PAGE_SIZE")


def rss_mb() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * PAGE / 2**20


class ReplayedSurvey:
    """A FrameSource-like stream of ``n`` frames at 30 frames/s replaying ``base`` frames, shifted by a slow drift."""

    name = "soak stream"
    is_live = False
    nominal_fps = FPS

    def __init__(self, base: list[np.ndarray], n: int) -> None:
        self.base, self.n = base, n
        self.image_wh = (base[0].shape[1], base[0].shape[0])
        self.losses = {"skipped": 0, "items": []}

    @property
    def frame_count(self) -> int:
        return self.n

    def __iter__(self):
        from hybridfocus.io.frames import Frame

        m = len(self.base)
        for i in range(self.n):
            k = i % (2 * m - 2)  # forwards, then backwards: no jump in the image motion
            img = self.base[k if k < m else 2 * m - 2 - k]
            yield Frame(i, int(round(i * 1e9 / FPS)), img)

    def close(self) -> None:
        pass


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--stream-minutes", type=float, default=60.0, help="stream length in minutes at 30 frames/s (default 60)")
    p.add_argument("--sample-every", type=int, default=300, help="frames between RSS samples (default 300)")
    p.add_argument("--out", default=None, help="also write the JSON here")
    p.add_argument("--no-pin", action="store_true", help="do not pin the process to one CPU")
    return p.parse_args(argv)


def _pin() -> int | None:
    """Run on one CPU (the last allowed), as bench/pipeline.py does: no migrations between cores."""
    if not hasattr(os, "sched_setaffinity"):
        return None
    c = sorted(os.sched_getaffinity(0))[-1]
    os.sched_setaffinity(0, {c})
    return c


STAGE_KEYS = ("words", "register", "fit", "refine", "perplexity", "focus", "total")


class StepProbe:
    """Wraps ``pipeline.step``: per frame the stages' ms, the thread's CPU ms, involuntary context
    switches and cyclic-GC runs (all generations) during the step."""

    def __init__(self, pipeline, n: int) -> None:
        self.pipeline, self._step = pipeline, pipeline.step
        self.stages = np.zeros((n, len(STAGE_KEYS)), np.float32)
        self.cpu_ms = np.zeros(n, np.float32)
        self.preempt = np.zeros(n, np.int32)
        self.gc_runs = np.zeros((n, 3), np.int32)  # collections per generation, step or loop around it
        self._i = 0
        self._thread = getattr(resource, "RUSAGE_THREAD", resource.RUSAGE_SELF)
        gc.callbacks.append(self._on_gc)
        pipeline.step = self.step

    def _on_gc(self, phase: str, info: dict) -> None:
        if phase == "stop" and self._i < len(self.cpu_ms):
            self.gc_runs[self._i, info["generation"]] += 1

    def step(self, image, stamp_ns):
        i = self._i = self.pipeline.n_frames_
        r0, c0 = resource.getrusage(self._thread).ru_nivcsw, time.thread_time()
        result = self._step(image, stamp_ns)
        self.cpu_ms[i] = (time.thread_time() - c0) * 1e3
        self.preempt[i] = resource.getrusage(self._thread).ru_nivcsw - r0
        self.stages[i] = [result.timings_ms.get(k, 0.0) for k in STAGE_KEYS]
        return result

    def close(self) -> None:
        gc.callbacks.remove(self._on_gc)
        self.pipeline.step = self._step

    def report(self, skip: int = 2) -> dict:
        """The slow frames (above the p99 of the total) against the frames within 5 % of the median."""
        st, cpu, pre, gcr = self.stages[skip:], self.cpu_ms[skip:], self.preempt[skip:], self.gc_runs[skip:]
        tot = st[:, -1]
        med, p99 = float(np.median(tot)), float(np.percentile(tot, 99))
        slow, mid = tot > p99, np.abs(tot - med) <= 0.05 * med
        quiet = tot[pre == 0]

        def group(m):
            return {"frames": int(m.sum()),
                    "stage_ms": {k: round(float(st[m, j].mean()), 2) for j, k in enumerate(STAGE_KEYS)},
                    "cpu_ms": round(float(cpu[m].mean()), 2),
                    "not_running_ms": round(float((tot - cpu)[m].mean()), 2),
                    "share_preempted": round(float((pre[m] > 0).mean()), 3),
                    "gc_runs_per_frame": [round(float(g), 4) for g in gcr[m].mean(0)]}

        return {
            "above_p99": group(slow), "near_median": group(mid),
            "cpu_ms": {"median": float(np.median(cpu)), "p99": float(np.percentile(cpu, 99)),
                       "p99_over_median": float(np.percentile(cpu, 99) / np.median(cpu))},
            "never_preempted": {"share": float(quiet.size / tot.size),
                                "p99_over_median": float(np.percentile(quiet, 99) / np.median(quiet)) if quiet.size else None},
            "gc_collections_in_loop": gcr.sum(0).tolist(),
        }


def main(argv: list[str] | None = None) -> dict:
    args = parse_args(argv)
    cpu = None if args.no_pin else _pin()
    import cv2

    cv2.setNumThreads(1)
    from hybridfocus.cli._run import execute_run
    from hybridfocus.pipeline import build_bottom_up_pipeline
    from hybridfocus.sim.underwater import make_survey

    n = int(round(args.stream_minutes * 60 * FPS))
    base = [f.image for f in make_survey(image_wh=(640, 480), n_frames=300, onset=150, drift_px=(1.5, 0.7), seed=7)]
    pipe = build_bottom_up_pipeline()
    probe = StepProbe(pipe, n)
    samples: list[tuple[int, float, float]] = []  # frame, stream s, RSS MB
    frame_ms = np.zeros(n, np.float32)
    t_last = [time.perf_counter()]

    def on_step(frame, step):
        frame_ms[frame.index] = step.timings_ms["total"]
        if frame.index % args.sample_every == 0 or frame.index == n - 1:
            samples.append((frame.index, frame.stamp_ns * 1e-9, rss_mb()))
            if time.perf_counter() - t_last[0] > 30:
                t_last[0] = time.perf_counter()
                print(f"frame {frame.index}/{n}, RSS {samples[-1][2]:.0f} MB", file=sys.stderr)

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:
        summary = execute_run(ReplayedSurvey(base, n), Path(d) / "out", pipe, video=False, progress=False, on_step=on_step)
        sizes = {p.name: p.stat().st_size for p in (Path(d) / "out").iterdir()}
    wall = time.perf_counter() - t0
    probe.close()
    minute = next((s for s in samples if s[1] >= 60.0), samples[-1])
    growth = (samples[-1][2] - minute[2]) / minute[2]
    ms = frame_ms[2:]
    med = float(np.median(ms))
    tenths = [{"frames": [int(c[0]), int(c[-1])], "median_ms": float(np.median(ms[c])), "p99_ms": float(np.percentile(ms[c], 99))}
              for c in np.array_split(np.arange(ms.size), 10)]
    p99 = float(np.percentile(ms, 99))
    report = {
        "benchmark": "soak",
        "stream_minutes": args.stream_minutes,
        "frames": n,
        "wall_s": wall,
        "fps": n / wall,
        "rss_mb": {"after_first_stream_minute": minute[2], "end": samples[-1][2], "max": max(s[2] for s in samples)},
        "rss_growth_after_first_minute": growth,
        "frame_ms": {"median": med, "p99": p99, "p99_over_median": p99 / med, "per_tenth": tenths},
        "slow_frames": probe.report(),
        "rss_samples": [[s[0], round(s[2], 1)] for s in samples[:: max(1, len(samples) // 60)]],
        "output_bytes": sizes,
        "summary_status": summary["status"],
        "targets": {"rss_growth_lt_5pct": growth < 0.05, "p99_le_1.5x_median": p99 <= 1.5 * med},
        "machine": machine_info(pinned_cpu=cpu),
    }
    return emit(report, args.out)


if __name__ == "__main__":
    main()
