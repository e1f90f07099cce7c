"""``hybridfocus sim survey``: curiosity-driven navigation in closed loop over a simulated seabed.

A vehicle with a downward camera surveys a seabed of terrain patches with static novel objects
and a crab migration (:mod:`hybridfocus.sim.seabed`); the real bottom-up pipeline looks at every
frame and the ``--policy`` steers (:mod:`hybridfocus.navigate.survey`): ``curious`` leaves the
pre-planned lawnmower for what the focus finds, ``lawnmower`` keeps to the plan, ``random``
drives to random waypoints. Writes to OUT:

- ``overlay.mp4``: each frame with the score heat map, the focus and the policy's mode (not with ``--no-video``);
- ``trajectory.png``: the path over the terrain map, the area seen, the objects and their tracks, the visits;
- ``--mcap FILE``: the frames, the score heat map, the focus and the vehicle's pose for Foxglove;
- ``metrics.json``: ``novel_in_view_s``, ``novel_observed_fraction``, ``area_covered_m2``,
  ``path_length_m``, ``terrain_mutual_information`` (the topic labels after the path) and
  ``terrain_mutual_information_online`` (the labels when seen) (and per-object and
  per-path-length detail), the visits, the settings.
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

__all__ = ["register_survey", "run_survey"]

log = logging.getLogger("hybridfocus.cli.sim")


def register_survey(scenes: Any) -> None:
    s = scenes.add_parser(
        "survey", help="closed-loop curiosity over a simulated seabed: curious vs lawnmower vs random -> metrics",
        description="Survey a simulated seabed (terrain patches, novel objects, a crab migration) with a downward camera, "
                    "steered by --policy; writes overlay.mp4, trajectory.png and metrics.json to OUT.")
    s.add_argument("--policy", choices=("curious", "lawnmower", "random"), default="curious",
                   help="curious: leave the survey plan for what the focus finds; lawnmower: the plan; random: random waypoints")
    s.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    s.add_argument("--seed", type=nonneg_int, default=0, help="world, noise and random-policy seed (default 0)")
    s.add_argument("--duration-s", type=float, default=600.0, help="simulated seconds (default 600)")
    s.add_argument("--fps", type=float, default=2.0, help="camera frames per second (default 2)")
    s.add_argument("--no-video", action="store_true", help="do not write overlay.mp4")
    s.add_argument("--mcap", default=None, metavar="FILE", help="also write the run as an MCAP file for Foxglove (frames, "
                   "score heat map, focus; the vehicle's pose on /tf) (docs/report.md)")
    s.add_argument("--rerun", default=None, metavar="FILE.rrd", help="also write the run as a Rerun recording (the same content)")
    s.set_defaults(func=run_survey)


def run_survey(args: argparse.Namespace) -> int:
    """Implementation of ``hybridfocus sim survey`` (see the module docstring)."""
    import cv2
    from tqdm import tqdm

    from ..io import H264Writer, write_json_atomic
    from ..io.writers import atomic_path
    from ..pipeline import build_bottom_up_pipeline
    from ..sim.survey import SurveyRun
    from ..viz import render_step
    from ..viz.survey_map import draw_survey_map

    for name in ("duration_s", "fps"):
        v = getattr(args, name)
        if not (v > 0 and math.isfinite(v)):
            raise CLIError(f"--{name.replace('_', '-')} must be > 0, got {v}")
    if int(round(args.duration_s * args.fps)) < 1:
        raise CLIError(f"--duration-s {args.duration_s} at --fps {args.fps} is less than one frame: "
                       f"give at least {1.0 / args.fps:g} s")
    out = Path(args.out).expanduser()
    make_output_dir(out)
    run = SurveyRun(args.policy, build_bottom_up_pipeline(random_state=args.seed), seed=args.seed,
                    duration_s=args.duration_s, fps=args.fps)
    video = None if args.no_video else H264Writer(out / "overlay.mp4", fps=args.fps)
    from ._viewers import open_viewers

    viewers = open_viewers(args.mcap, args.rerun)
    path = []
    prev = None
    t0 = time.perf_counter()
    status = "running"
    try:
        n = int(round(args.duration_s * args.fps))
        for s in tqdm(run.run(), total=n, desc=f"sim survey ({args.policy})", unit="frame", leave=False, disable=None):
            path.append((s.pose.x_m, s.pose.y_m))
            shown = prev.image if prev is not None else s.image
            for viewer in viewers:
                viewer.write(s.index, shown, s.step)
                viewer.write_pose(prev.pose if prev is not None else s.pose, s.step)
            if video is not None:
                img = render_step(shown, s.step, text=False)
                label = f"t={s.t_s:5.1f}s {args.policy}: {s.mode}" + (f"  in view: {len(s.in_view)}" if s.in_view else "")
                cv2.putText(img, label, (4, img.shape[0] - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
                video.write(img)
            prev = s
        status = "complete"
    except KeyboardInterrupt:
        status = "interrupted"
        raise
    finally:
        if video is not None:
            video.close()
        for viewer in viewers:
            viewer.close()
        elapsed = time.perf_counter() - t0
        m = run.metrics.to_dict()
        visits = list(getattr(run.policy, "visits", []))
        m.update({
            "status": status, "policy": args.policy, "seed": args.seed, "wall_s": round(elapsed, 2), "visits": visits,
            "settings": {"duration_s": args.duration_s, "fps": args.fps, "area_m": list(run.world.config.area_m),
                         "altitude_m": run.view.altitude_m, "footprint_m": list(run.view.footprint_m),
                         "image_wh": list(run.view.image_wh), "max_speed_m_s": run.vehicle.max_speed_m_s,
                         "objects": [o.name for o in run.world.objects]},
        })
        write_json_atomic(out / "metrics.json", m)
        img = draw_survey_map(run.world.terrain, run.world.config.class_res_m, path, run.world.objects, args.duration_s,
                              coverage=run.coverage(), visits=visits,
                              title=f"{args.policy}, seed {args.seed}: novel in view {m['novel_in_view_s']:.0f} s, "
                                    f"seen {m['area_covered_m2']:.0f} m2")
        ok, buf = cv2.imencode(".png", img)
        if ok:
            with atomic_path(out / "trajectory.png") as tmp:
                tmp.write_bytes(buf.tobytes())
    log.info("%s, seed %d: %.0f s simulated in %.1f s; novel objects in view %.1f s (%d of %d seen >= 2 s), "
             "area seen %.0f m2, path %.0f m, terrain MI %.3f bits -> %s", args.policy, args.seed, args.duration_s, elapsed,
             m["novel_in_view_s"], len(m["novel_observed"]), len(run.metrics.present), m["area_covered_m2"],
             m["path_length_m"], m["terrain_mutual_information"], out)
    return 0
