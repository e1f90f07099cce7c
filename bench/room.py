#!/usr/bin/env python
"""Benchmark: does the robot go to the new object? The TurtleBot room in closed loop (issue 13).

For each seed (``--seeds``, default 0-4) a new object (a cylinder in a stained-tissue photo, no
COCO class) stands at the seed's spot (``hybridfocus.sim.room.NEW_OBJECT_SPOTS``: at least 1 m
off the patrol's loop) and the simulated TurtleBot3 runs ``--duration-s`` (300) under each
policy (``hybridfocus.sim.room.RoomRun``): ``curious`` (the patrol, left for the robot loop's
curiosity goals) and ``patrol`` (the loop alone), with the hybrid pipeline and the shipped
detector (``--focus bottom-up``: the curiosity loop alone), the library's defaults otherwise.

Reported per run: reached (robot centre within the standoff 0.5 m + 0.15 m of the object's
surface) and when, the closest approach, goals given and how many at the new object (target
within 0.5 m of it), visits, goals given up, moves refused (collisions avoided), path length,
and whether the semantic map holds a curious landmark at the object. Per policy: the fraction of
seeds reached (target for curious: every seed) and the mean time to reach.

Runs use two processes (``--jobs``). One JSON document to stdout.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import emit, machine_info  # noqa: E402

KEYS = ("reached_new_object", "reached_t_s", "closest_to_new_object_m", "goals_given", "goals_at_new_object",
        "first_goal_at_new_object_t_s", "visits", "abandoned", "refused_moves", "path_length_m",
        "curious_landmark_at_new_object", "new_object_in_view_s")


def one(job: tuple[str, int, float, str]) -> dict:
    import os

    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    from hybridfocus.pipeline import build_bottom_up_pipeline
    from hybridfocus.sim.room import PIPELINE_KWARGS, RoomRun

    policy, seed, duration, focus = job
    if focus == "hybrid":
        from hybridfocus.detect import load_detector
        from hybridfocus.hybrid_pipeline import build_hybrid_pipeline

        pipe = build_hybrid_pipeline(load_detector(), detect_every=3, random_state=seed, **PIPELINE_KWARGS)
    else:
        pipe = build_bottom_up_pipeline(random_state=seed, **PIPELINE_KWARGS)
    t0 = time.perf_counter()
    run = RoomRun(policy, pipe, seed=seed, duration_s=duration)
    for _ in run.run():
        pass
    m = run.metrics.to_dict(run.standoff_m, run.reach_slack_m)
    out = {k: m[k] for k in KEYS}
    out.update(policy=policy, seed=seed, new_object_xy_m=m["new_object_xy_m"], wall_s=round(time.perf_counter() - t0, 1),
               goals=m["goals"])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--duration-s", type=float, default=300.0)
    ap.add_argument("--policies", nargs="+", default=["curious", "patrol"], choices=["curious", "patrol"])
    ap.add_argument("--focus", choices=["hybrid", "bottom-up"], default="hybrid")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    jobs = [(p, s, args.duration_s, args.focus) for p in args.policies for s in args.seeds]
    with ProcessPoolExecutor(max_workers=args.jobs) as ex:
        runs = list(ex.map(one, jobs))
    summary = {}
    for p in args.policies:
        rs = [r for r in runs if r["policy"] == p]
        times = [r["reached_t_s"] for r in rs if r["reached_new_object"]]
        summary[p] = {"reached_fraction": sum(r["reached_new_object"] for r in rs) / len(rs),
                      "reached_t_s_mean": round(statistics.mean(times), 1) if times else None,
                      "goals_given_mean": round(statistics.mean(r["goals_given"] for r in rs), 1),
                      "curious_landmark_fraction": sum(r["curious_landmark_at_new_object"] for r in rs) / len(rs),
                      "refused_moves": sum(r["refused_moves"] for r in rs)}
    emit({"benchmark": "room", "duration_s": args.duration_s, "focus": args.focus, "seeds": args.seeds, "summary": summary,
          "targets": {"curious_reaches_in_every_seed": summary.get("curious", {}).get("reached_fraction") == 1.0},
          "runs": runs, "machine": machine_info()}, args.out)


if __name__ == "__main__":
    main()
