"""``hybridfocus sim room``: the TurtleBot room in closed loop, steered by curiosity.

A new object (a cylinder wrapped in a stained-tissue photo, no COCO class) stands in the
simulated TurtleBot3 room (:mod:`hybridfocus.sim.room`); the robot patrols a loop around the
pillars and, with ``--policy curious``, leaves it for the goals its robot loop gives (the hybrid
focus with the shipped detector, or ``--focus bottom-up``), on paths planned on its own map.
Writes to OUT:

- ``metrics.json``: whether and when the new object was reached (robot within the standoff
  (0.5 m) + 0.15 m of its surface), the closest approach, the goals (time, target, distance to the new object),
  visits, goals given up, refused moves, path length, whether the map has a curious landmark at
  the object;
- ``map.pgm`` + ``map.yaml``, ``map.png`` (the path, the landmarks, the true objects),
  ``landmarks.json``;
- ``overlay.mp4``: each described frame with its heat map and focus, the mode (not with
  ``--no-video``); ``--mcap`` / ``--rerun``: the frames and the robot's topics for a viewer.
"""

from __future__ import annotations

import argparse
import logging
import math
import time
from pathlib import Path
from typing import Any

from ._options import nonneg_int
from . import CLIError, make_output_dir

__all__ = ["register_room", "run_room"]

log = logging.getLogger("hybridfocus.cli.sim")


def register_room(scenes: Any) -> None:
    r = scenes.add_parser(
        "room", help="the TurtleBot room in closed loop: does the robot go to the new object? -> metrics",
        description="Put a new object in the simulated TurtleBot room and let the robot patrol (--policy patrol) or follow its "
                    "curiosity goals (--policy curious); writes metrics.json, the map and overlay.mp4 to OUT.")
    r.add_argument("--policy", choices=("curious", "patrol"), default="curious",
                   help="curious: leave the patrol for the goals the focus gives; patrol: the pre-planned loop only")
    r.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    r.add_argument("--seed", type=nonneg_int, default=0, help="LiDAR noise and the new object's spot (default 0)")
    r.add_argument("--new-object", default=None, metavar="X,Y", help="where the new object stands, metres (default: by --seed)")
    r.add_argument("--duration-s", type=float, default=300.0, help="simulated seconds (default 300)")
    r.add_argument("--focus", choices=("hybrid", "bottom-up"), default="hybrid",
                   help="hybrid (the shipped detector: known objects are not new) or the curiosity loop alone")
    r.add_argument("--no-video", action="store_true", help="do not write overlay.mp4")
    r.add_argument("--mcap", default=None, metavar="FILE", help="also write the run as an MCAP file for Foxglove")
    r.add_argument("--rerun", default=None, metavar="FILE.rrd", help="also write the run as a Rerun recording")
    r.set_defaults(func=run_room)


def _new_object(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise CLIError(f"--new-object takes X,Y in metres, e.g. 2.7,-2.3; got {text!r}") from None
    if not (math.isfinite(x) and math.isfinite(y) and abs(x) < 3.2 and abs(y) < 2.7):
        raise CLIError(f"--new-object {text}: the room spans x in (-3.5, 3.5), y in (-3, 3); keep the object 0.3 m off the walls")
    return x, y


def run_room(args: argparse.Namespace) -> int:
    """Implementation of ``hybridfocus sim room`` (see the module docstring)."""
    import cv2
    from tqdm import tqdm

    from ..io import H264Writer, write_json_atomic
    from ..io.maps import write_landmarks_json, write_map_pgm_yaml, write_map_png
    from ..pipeline import build_bottom_up_pipeline
    from ..sim.room import PIPELINE_KWARGS, RoomRun
    from ..viz import render_step
    from ._viewers import open_viewers

    if not (args.duration_s > 0 and math.isfinite(args.duration_s)):
        raise CLIError(f"--duration-s must be > 0, got {args.duration_s}")
    spot = _new_object(args.new_object)
    out = Path(args.out).expanduser()
    make_output_dir(out)
    if args.focus == "hybrid":
        from ..detect import load_detector
        from ..hybrid_pipeline import build_hybrid_pipeline

        pipeline: Any = build_hybrid_pipeline(load_detector(), detect_every=3, random_state=args.seed, **PIPELINE_KWARGS)
    else:
        pipeline = build_bottom_up_pipeline(random_state=args.seed, **PIPELINE_KWARGS)
    from ..sim.room import NewObjectPlacementError

    try:
        run = RoomRun(args.policy, pipeline, seed=args.seed, new_xy_m=spot, duration_s=args.duration_s)
    except NewObjectPlacementError as e:
        raise CLIError(f"--new-object {args.new_object}: {e}" if args.new_object else str(e)) from None
    except ValueError as e:
        raise CLIError(str(e)) from None
    if int(round(args.duration_s / run.dt_s)) < 1:
        raise CLIError(f"--duration-s {args.duration_s} is shorter than one frame ({run.dt_s} s): give at least {run.dt_s}")
    viewers = open_viewers(args.mcap, args.rerun)
    video = None if args.no_video else H264Writer(out / "overlay.mp4", fps=1.0 / run.dt_s)
    path = []
    t0 = time.perf_counter()
    status = "running"
    try:
        n = int(round(args.duration_s / run.dt_s))
        for s in tqdm(run.run(), total=n, desc=f"sim room ({args.policy})", unit="frame", leave=False, disable=None):
            path.append((s.pose.x_m, s.pose.y_m))
            res = s.result
            shown = res.described_image if res.described_image is not None else s.frame.image
            for viewer in viewers:
                viewer.write(s.index, shown, res.step)
                viewer.write_robot(res, run.loop)
            if video is not None:
                img = render_step(shown, res.step, text=False)
                label = f"t={s.t_s:5.1f}s {args.policy}: {s.mode}" + (f"  {res.decision}" if res.decision else "")
                cv2.putText(img, label, (4, img.shape[0] - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
                video.write(img)
        status = "complete"
    except KeyboardInterrupt:
        status = "interrupted"
        raise
    finally:
        if video is not None:
            video.close()
        for viewer in viewers:
            viewer.close()
        close = getattr(pipeline, "close", None)
        if callable(close):
            close()
        elapsed = time.perf_counter() - t0
        m = run.metrics.to_dict(run.standoff_m, run.reach_slack_m)
        m.update({"status": status, "policy": args.policy, "seed": args.seed, "focus": args.focus, "wall_s": round(elapsed, 2),
                  "settings": {"duration_s": args.duration_s, "dt_s": run.dt_s, "standoff_m": run.standoff_m,
                               "approach_budget_s": run.approach_budget_s, "robot_radius_m": run.robot_radius_m}})
        write_json_atomic(out / "metrics.json", m)
        lms = [lm.to_dict() for lm in run.loop.landmarks]
        write_landmarks_json(lms, out / "landmarks.json")
        if run.loop.has_map:  # else stopped before the first scan reached the map (the error that stopped it goes on)
            grid = run.loop.grid.cropped(0.5)
            truth = [{"class": t["class"], "x_m": t["x_m"], "y_m": t["y_m"], "n": 1, "name": t["name"]} for t in run.world.truth()]
            write_map_pgm_yaml(grid, out / "map.yaml")
            write_map_png(grid, out / "map.png", run.loop.landmarks, scale=4, path_xy_m=path, truth=truth)
        else:
            log.warning("no LiDAR scan reached the map; map.yaml and map.png not written")
    log.info("%s, seed %d: %.0f s simulated in %.1f s; new object at (%.2f, %.2f) %s (closest %.2f m), %d goals "
             "(%d at it), %d visits, %d given up -> %s", args.policy, args.seed, args.duration_s, elapsed, *m["new_object_xy_m"],
             f"reached at {m['reached_t_s']:.1f} s" if m["reached_new_object"] else "not reached", m["closest_to_new_object_m"],
             m["goals_given"], m["goals_at_new_object"], m["visits"], m["abandoned"], out)
    return 0
