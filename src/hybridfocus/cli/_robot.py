"""``hybridfocus run LOG --scan /scan --odom /odom``: a recorded robot's semantic map (L3).

The camera frames go through the same :class:`~hybridfocus.robot.RobotLoop` the ROS nodes run;
the scans and the odometry of the log are handed to it in the log's order. Besides the run's
own outputs (focus.csv, perplexity.npz, overlay, summary.json) the folder gets

- ``map.pgm`` + ``map.yaml`` (ROS map_server) and ``map.png`` (landmarks, robot path),
- ``landmarks.json`` and ``landmarks.geojson`` (the confirmed landmarks),
- ``goals.csv`` (one row per frame with a goal decision, flushed per row).

A log with scans and odometry but no camera (a laser-only recording) gives the grid alone.
"""

from __future__ import annotations

import argparse
import csv
import logging
import math
import time
from pathlib import Path
from typing import Any

from . import CLIError, make_output_dir

__all__ = ["add_robot_arguments", "robot_options", "run_robot_log", "MapSink", "write_map_outputs"]

log = logging.getLogger("hybridfocus.run")

GOALS_HEADER = ("frame", "t_s", "status", "goal_x_m", "goal_y_m", "goal_yaw_rad", "target_x_m", "target_y_m")


def add_robot_arguments(p: argparse.ArgumentParser) -> None:
    from ..robot.options import RobotOptions
    from ._options import add_options

    r = p.add_argument_group("robot logs (a bag or MCAP with a LiDAR and odometry): semantic map and goals")
    r.add_argument("--scan", default=None, metavar="TOPIC", help="sensor_msgs/LaserScan topic (with --odom): also build the "
                   "occupancy grid, place landmarks and goals (map.pgm/.yaml/.png, landmarks.json/.geojson, goals.csv)")
    r.add_argument("--odom", default=None, metavar="TOPIC", help="nav_msgs/Odometry topic (with --scan)")
    add_options(r, RobotOptions)


def robot_options(args: argparse.Namespace) -> Any:
    """The validated :class:`~hybridfocus.robot.options.RobotOptions` of the command line."""
    from ..robot.options import RobotOptions
    from ._options import options_from_args

    return options_from_args(RobotOptions, args)


def extend_path(path_xy: list[tuple[float, float]], pose: Any) -> None:
    """Append the robot's position when it has moved 5 cm since the last point (bounded by the distance driven)."""
    if pose is not None and (not path_xy or math.hypot(pose.x_m - path_xy[-1][0], pose.y_m - path_xy[-1][1]) >= 0.05):
        path_xy.append((pose.x_m, pose.y_m))


def _fmt(v: float | None) -> str:
    return "" if v is None else f"{v:.4f}"


class MapSink:
    """goals.csv per frame; the grid, map images and landmarks at the end (see the module docstring)."""

    name = "robot"

    def __init__(self, loop: Any, out: Path, info: dict[str, Any]) -> None:
        self.loop = loop
        self.out = Path(out)
        self.info = info
        self.outputs: dict[str, Path] = {"goals": self.out / "goals.csv"}
        self._fh = open(self.outputs["goals"], "w", newline="", encoding="utf-8")
        self._csv = csv.writer(self._fh)
        self._csv.writerow(GOALS_HEADER)
        self._fh.flush()
        self.path_xy: list[tuple[float, float]] = []
        self.n_goal_rows = 0

    def write(self, frame: Any, result: Any) -> None:
        extend_path(self.path_xy, self.loop.latest_pose)
        d = getattr(result, "goal", None)
        if d is None or d.status == "none":
            return
        g, t = d.goal, d.target_xy_m
        self._csv.writerow([frame.index, f"{frame.stamp_ns * 1e-9:.6f}", d.status,
                            _fmt(g.x_m if g else None), _fmt(g.y_m if g else None), _fmt(g.yaw_rad if g else None),
                            _fmt(None if t is None else float(t[0])), _fmt(None if t is None else float(t[1]))])
        self._fh.flush()
        self.n_goal_rows += 1

    def close(self, status: str) -> dict[str, Any]:
        if not self._fh.closed:
            self._fh.close()
        self.loop.flush()
        extend_path(self.path_xy, self.loop.latest_pose)
        self.outputs.update(write_map_outputs(self.loop, self.out, self.path_xy))
        return robot_summary(self.loop, self.info, goal_rows=self.n_goal_rows)


def write_map_outputs(loop: Any, out: Path, path_xy: list[tuple[float, float]]) -> dict[str, Path]:
    """map.pgm/.yaml/.png and landmarks.json/.geojson of ``loop``; nothing when no scan was mapped."""
    import numpy as np

    from ..io.maps import write_landmarks_geojson, write_landmarks_json, write_map_pgm_yaml, write_map_png

    outs: dict[str, Path] = {}
    lms = loop.landmarks
    recs = [lm.to_dict() for lm in lms]
    outs["landmarks"] = write_landmarks_json(recs, out / "landmarks.json")
    outs["landmarks_geojson"] = write_landmarks_geojson(recs, out / "landmarks.geojson")
    if loop.has_map:
        grid = loop.grid.cropped(0.5)
        write_map_pgm_yaml(grid, out / "map.yaml")
        outs["map"] = out / "map.yaml"
        xy = np.asarray(path_xy, dtype=np.float64).reshape(-1, 2)
        outs["map_png"] = write_map_png(grid, out / "map.png", lms, scale=4 if max(grid.shape) < 1000 else 1,
                                        path_xy_m=xy if len(xy) > 1 else None)
    return outs


def robot_summary(loop: Any, info: dict[str, Any], **extra: Any) -> dict[str, Any]:
    g = loop.grid if loop.has_map else None  # no scan with a usable return (open space, or none matched a pose)
    return {
        **dict(loop.counts),
        "landmarks": len(loop.landmarks),
        "landmark_classes": sorted({lm.label for lm in loop.landmarks}),
        "grid_cells": None if g is None else list(g.shape),
        "resolution_m": loop.mapper.resolution_m if g is None else g.resolution_m,
        "camera": None if loop.camera is None else {"width_px": loop.camera.width_px, "height_px": loop.camera.height_px,
                                                    "fx_px": loop.camera.fx_px, "cx_px": loop.camera.cx_px},
        "sensors": info,
        **extra,
    }


def _check(args: argparse.Namespace) -> None:
    if (args.scan is None) != (args.odom is None):
        raise CLIError("--scan and --odom go together: the scans are placed with the odometry's poses")
    if getattr(args, "checkpoint_every", None) is not None or getattr(args, "resume", False):
        raise CLIError("--checkpoint-every and --resume are not available with --scan/--odom yet")
    if args.fps is not None:
        raise CLIError("--fps cannot be used with --scan/--odom: frames, scans and poses are matched by the log's own times")
    from ..io.bag import is_bag

    if Path(args.input).exists() and not is_bag(args.input):
        raise CLIError(f"--scan/--odom read a robot log (a ROS 1 .bag, a ROS 2 bag folder or an .mcap file); "
                       f"{args.input!r} is not one: drop --scan/--odom to run on it as a video or image folder")


def run_robot_log(args: argparse.Namespace, build_pipeline: Any, run: Any) -> dict[str, Any]:
    """``run LOG --scan --odom``: the robot loop over a log; returns the summary.

    ``build_pipeline(args)`` makes the pipeline, ``run(source, out, loop, sinks)`` runs it
    (:func:`hybridfocus.cli._runner.execute_run` with the run's options).
    """
    from ..io.robot_log import RobotLogSource
    from ..robot import RobotLoop

    _check(args)
    opts = robot_options(args)  # bad options fail before the log is opened
    out = Path(args.out)
    try:
        source = RobotLogSource(args.input, args.topic, scan_topic=args.scan, odom_topic=args.odom, max_frames=args.max_frames)
    except ImportError as exc:
        raise CLIError(str(exc)) from None
    with source:
        mount, info = source.mount_from_tf(opts.mount())
        log.info("sensors: base %s, LiDAR %s at %s (%s), camera %s at %s (%s)", info["base_frame"], info["scan_frame"] or "?",
                 info["lidar_pose"], info["lidar_from"], info["camera_frame"] or "-", info["camera_pose"], info["camera_from"])
        kw = {**opts.loop_kwargs(), "mount": mount}
        info["options"] = opts.to_dict()
        if not source.has_images:
            kw.update(goals=False, map_classes=None)
            return _map_only(source, RobotLoop(None, **kw), out, info)
        if args.hfov_deg is None and args.focal_px is None:
            log.warning("no --hfov-deg or --focal-px: the grid and the focus are written, but nothing is placed on the map "
                        "(landmarks and goals need the camera's field of view)")
        loop = RobotLoop(build_pipeline(args), hfov_deg=args.hfov_deg, focal_px=args.focal_px, **kw)
        source.listener = loop
        out.mkdir(parents=True, exist_ok=True)
        return run(source, out, loop, [MapSink(loop, out, info)])


def _map_only(source: Any, loop: Any, out: Path, info: dict[str, Any]) -> dict[str, Any]:
    from ..io import write_json_atomic

    log.warning("%s holds no camera topic: building the occupancy grid from its scans and odometry alone "
                "(no focus, landmarks or goals)", source.name)
    make_output_dir(out)
    t0 = time.perf_counter()
    path: list[tuple[float, float]] = []

    class _Path:
        def add_scan(self, scan: Any) -> None:
            loop.add_scan(scan)

        def add_pose(self, ns: int, pose: Any) -> None:
            loop.add_pose(ns, pose)
            extend_path(path, pose)

    source.listener = _Path()
    status = "running"
    try:
        source.replay_sensors()
        status = "complete"
    finally:
        loop.flush()
        outputs = write_map_outputs(loop, out, path)
        summary = {
            "status": status if status != "running" else "error",
            "input": source.name,
            "note": "no camera topic in the log: the occupancy grid only",
            "input_losses": source.losses,
            "frames": 0,
            "wall_s": time.perf_counter() - t0,
            "robot": robot_summary(loop, info),
            "outputs": {k: str(v) for k, v in {**outputs, "summary": out / "summary.json"}.items()},
        }
        write_json_atomic(out / "summary.json", summary)
    log.info("%d scans mapped (%d without a pose) -> %s", loop.counts["scans_mapped"], loop.counts["scans_without_pose"],
             outputs.get("map", out))
    return summary
