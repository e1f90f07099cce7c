#!/usr/bin/env python
"""Benchmark: cost of the perception loop against OpenCV ORB extraction alone, on one core.

Frames: a 640x480 synthetic underwater survey (``hybridfocus.sim.underwater``), rendered
once beforehand. The process is pinned to one CPU (``sched_setaffinity``), numba and OpenCV
use one thread.

Measured, interleaved in rounds so that a change of machine load hits both alike:

* ``orb`` - ``cv2.cvtColor`` to grey + ``cv2.ORB_create(1000).detectAndCompute`` per frame;
* ``loop`` - ``BottomUpPipeline.step`` per frame (words, partial_fit, refine within the
  budget, perplexity, interpreter; what ``hybridfocus run --no-video`` does per frame), with
  per-stage milliseconds;
* ``run_no_video`` - the whole ``hybridfocus run --no-video`` on the survey encoded as H.264
  (decoding, the loop, focus.csv / perplexity.npz writing), frames per second; the same with
  ``--mcap`` (``mcap_cost_fraction``, target <= 0.10), with ``--rerun`` (``rerun_cost_fraction``,
  target <= 0.10; each the median over the rounds of its run against the plain run of the same
  round, ``run_s`` holds every run's seconds) and the time ``report.html`` takes at the end
  (``report_cost_fraction`` of the run).

Targets (issue 4): loop <= 3 x orb, and >= 30 frames/s. Prints one JSON document.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from _report import emit, machine_info  # noqa: E402  (bench/ is on sys.path when a script runs)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--frames", type=int, default=120, help="frames per round (default 120)")
    p.add_argument("--rounds", type=int, default=3, help="interleaved rounds (default 3)")
    p.add_argument("--preset", default="novelty", help="pipeline preset (default novelty, as hybridfocus run)")
    p.add_argument("--budget-ms", type=float, default=None, help="refinement budget per frame (default: the preset's fixed resamples per frame, as hybridfocus run on a file)")
    p.add_argument("--topics", type=int, default=None, help="topics K (default: the preset's)")
    p.add_argument("--cell-px", type=int, default=None, help="cell size (default: the preset's)")
    p.add_argument("--words", default=None, help="word types (default: the preset's)")
    p.add_argument("--beta", type=float, default=None, help="topic-word prior (default: the preset's)")
    p.add_argument("--cpu", type=int, default=None, help="CPU to pin to (default: the last one allowed)")
    p.add_argument("--out", default=None, help="also write the JSON here")
    return p.parse_args(argv)


def _pin(cpu: int | None) -> int | None:
    if not hasattr(os, "sched_setaffinity"):
        return None
    allowed = sorted(os.sched_getaffinity(0))
    c = allowed[-1] if cpu is None else cpu
    os.sched_setaffinity(0, {c})
    return c


def _stats(ms: list[float]) -> dict[str, float]:
    a = np.asarray(ms, dtype=np.float64)
    return {"mean": float(a.mean()), "median": float(np.median(a)), "p95": float(np.percentile(a, 95))}


def main(argv: list[str] | None = None) -> dict:
    args = parse_args(argv)
    cpu = _pin(args.cpu)
    import cv2

    cv2.setNumThreads(1)
    from hybridfocus.cli._run import execute_run
    from hybridfocus.io import open_source, write_video
    from hybridfocus.pipeline import build_bottom_up_pipeline
    from hybridfocus.sim.underwater import make_survey

    def build():
        return build_bottom_up_pipeline(preset=args.preset, n_topics=args.topics, budget_ms=args.budget_ms, warmup_s=1.0,
                                        cell_size_px=args.cell_px, words=args.words, beta=args.beta)

    survey = make_survey(n_frames=args.frames, onset=args.frames // 2, distractors=12.0, seed=3)
    frames = [f.image for f in survey]
    orb = cv2.ORB_create(nfeatures=1000)
    # warm-up: numba compilation / cache loading and OpenCV first-call costs stay out
    warm = build()
    for i, img in enumerate(frames[:3]):
        warm.step(img, i)
        orb.detectAndCompute(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY), None)

    orb_ms: list[float] = []
    loop_ms: list[float] = []
    stages: dict[str, list[float]] = {}
    n_kp: list[int] = []
    resamples: list[int] = []
    for _ in range(args.rounds):
        for img in frames:
            t0 = time.perf_counter()
            kps, _desc = orb.detectAndCompute(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY), None)
            orb_ms.append((time.perf_counter() - t0) * 1e3)
            n_kp.append(len(kps))
        pipe = build()
        for i, img in enumerate(frames):
            t0 = time.perf_counter()
            step = pipe.step(img, int(i * 1e8))
            loop_ms.append((time.perf_counter() - t0) * 1e3)
            resamples.append(step.n_resamples)
            for k, v in step.timings_ms.items():
                stages.setdefault(k, []).append(v)

    with tempfile.TemporaryDirectory() as tmp:
        video = Path(tmp) / "survey.mp4"
        write_video(video, frames, fps=10, crf=18)
        # the whole run without and with the viewers' outputs, interleaved (report.html: once at the end)
        from hybridfocus.cli._report import write_report

        run_s: dict[str, list[float]] = {"plain": [], "mcap": [], "rerun": [], "report": []}
        # the writers' libraries are imported once per process (rerun's takes about half a second):
        # out of the rounds, as the loop's compilation is, so that a round measures the writing
        import mcap.writer  # noqa: F401
        import rerun  # noqa: F401
        for r in range(max(2, args.rounds)):
            for kind in ("plain", "mcap", "rerun"):
                pipe = build()
                out = Path(tmp) / f"out-{kind}-{r}"
                with open_source(video) as src:
                    t0 = time.perf_counter()
                    summary = execute_run(src, out, pipe, video=False, progress=False,
                                          mcap=out / "run.mcap" if kind == "mcap" else None,
                                          rerun=out / "run.rrd" if kind == "rerun" else None)
                    run_s[kind].append(time.perf_counter() - t0)
                if kind == "plain":
                    t0 = time.perf_counter()
                    write_report(out)
                    run_s["report"].append(time.perf_counter() - t0)
        plain, with_mcap, with_rerun, report_s = (float(np.median(run_s[k])) for k in ("plain", "mcap", "rerun", "report"))
        # each writer's cost against the plain run of its own round (the machine's speed drifts
        # between rounds by more than a writer costs), the median over the rounds
        paired = {k: float(np.median([(a - b) / b for a, b in zip(run_s[k], run_s["plain"])])) for k in ("mcap", "rerun")}

    orb_med = float(np.median(orb_ms))
    loop_med = float(np.median(loop_ms))
    report = {
        "benchmark": "pipeline",
        "image_wh": list(frames[0].shape[1::-1]),
        "frames_per_round": len(frames),
        "rounds": args.rounds,
        "budget_ms": args.budget_ms,
        "topics": args.topics,
        "cell_px": args.cell_px,
        "words": args.words,
        "beta": args.beta,
        "orb_ms": _stats(orb_ms),
        "orb_keypoints_mean": float(np.mean(n_kp)),
        "loop_ms": _stats(loop_ms),
        "loop_stage_ms": {k: _stats(v) for k, v in stages.items()},
        "resamples_per_frame_mean": float(np.mean(resamples)),
        "loop_over_orb": loop_med / orb_med,
        "loop_fps": 1e3 / loop_med,
        "run_no_video_fps": summary["frames"] / plain,
        "run_mcap_fps": summary["frames"] / with_mcap,
        "mcap_cost_fraction": paired["mcap"],
        "run_rerun_fps": summary["frames"] / with_rerun,
        "rerun_cost_fraction": paired["rerun"],
        "run_s": {k: [round(v, 4) for v in run_s[k]] for k in ("plain", "mcap", "rerun")},
        "report_s": report_s,
        "report_cost_fraction": report_s / plain,
        "targets": {"loop_le_3x_orb": loop_med <= 3 * orb_med, "loop_ge_30_fps": 1e3 / loop_med >= 30,
                    "mcap_le_10pct": paired["mcap"] <= 0.10, "rerun_le_10pct": paired["rerun"] <= 0.10},
        "machine": machine_info(pinned_cpu=cpu, opencv=cv2.__version__),
    }
    return emit(report, args.out)


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
