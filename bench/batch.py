#!/usr/bin/env python
"""Benchmark: `hybridfocus batch` throughput with 1 and 2 Dask workers (issue 15).

Eight synthetic dives (``hybridfocus.sim.underwater``, 320x240, ``--frames`` frames each (400),
encoded as H.264 once) are processed by ``hybridfocus batch`` (bottom-up focus, no overlay
video, fixed refinement) on a LocalCluster with 1 worker and with 2 workers, in separate
output folders. Reported: wall time and inputs per minute for each, the throughput ratio
(target >= 1.7x on this 2-core machine), and the peak resident memory of each worker process
(sampled from /proc while the batch runs). One JSON document to stdout.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from _report import emit, machine_info  # noqa: E402

PAGE = os.sysconf("SC_PAGE_SIZE")


def _worker_rss_mb() -> dict[int, float]:
    """RSS of the dask worker processes (their command line names distributed's spawn)."""
    out = {}
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes()
            if b"multiprocessing" in cmd and b"spawn" in cmd:
                out[int(pid)] = int(Path(f"/proc/{pid}/statm").read_text().split()[1]) * PAGE / 2**20
        except OSError:
            continue
    return out


def run_batch(inputs: list[Path], out: Path, workers: int) -> dict:
    peaks: dict[int, float] = {}
    stop = threading.Event()

    def sample():
        while not stop.is_set():
            for pid, mb in _worker_rss_mb().items():
                peaks[pid] = max(peaks.get(pid, 0.0), mb)
            time.sleep(0.2)

    th = threading.Thread(target=sample, daemon=True)
    th.start()
    t0 = time.perf_counter()
    cmd = [sys.executable, "-m", "hybridfocus", "batch", *map(str, inputs), "--out", str(out), "--workers", str(workers),
           "--focus", "bottom-up", "--no-video", "--quiet"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    stop.set()
    th.join()
    if res.returncode != 0:
        raise SystemExit(f"batch failed ({res.returncode}): {res.stderr[-2000:]}")
    return {"workers": workers, "wall_s": wall, "inputs_per_min": 60 * len(inputs) / wall,
            "worker_peak_rss_mb": sorted(round(v, 1) for v in peaks.values())}


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--inputs", type=int, default=8)
    p.add_argument("--frames", type=int, default=400, help="frames per dive (default 400: 40 s at 10 frames/s)")
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    from hybridfocus.io import write_video
    from hybridfocus.sim.underwater import make_survey

    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        inputs = []
        for i in range(args.inputs):
            s = make_survey(image_wh=(320, 240), n_frames=args.frames, onset=args.frames // 3, object_size_px=48, seed=100 + i)
            path = d / f"dive{i}.mp4"
            write_video(path, (f.image for f in s), fps=10)
            inputs.append(path)
        one = run_batch(inputs, d / "one", 1)
        two = run_batch(inputs, d / "two", 2)
        same = all((d / "one" / f"dive{i}" / "focus.csv").read_bytes() == (d / "two" / f"dive{i}" / "focus.csv").read_bytes()
                   for i in range(args.inputs))
    ratio = one["wall_s"] / two["wall_s"]
    report = {
        "benchmark": "batch",
        "inputs": args.inputs,
        "frames_per_input": args.frames,
        "one_worker": one,
        "two_workers": two,
        "throughput_ratio_2_over_1": ratio,
        "outputs_identical_across_worker_counts": same,
        "targets": {"throughput_ratio_ge_1.7": ratio >= 1.7, "identical_outputs": same},
        "machine": machine_info(),
    }
    return emit(report, args.out)


if __name__ == "__main__":
    main()
