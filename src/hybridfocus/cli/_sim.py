"""``hybridfocus sim``: simulated worlds. ``hybridfocus sim turtlebot`` builds a semantic map.

``hybridfocus sim turtlebot --out DIR`` drives the simulated TurtleBot3 (LDS-01 LiDAR,
62.2 degree camera) around the nine-cylinder room, detects objects in every frame (the
simulator's ground-truth boxes with Gaussian edge noise by default, or the real detector on
the rendered frames with ``--detector``), places them on the map with the LiDAR and the
pose, and writes

- ``map.pgm`` + ``map.yaml`` (ROS map_server), ``map.png`` (markers, true positions as
  green circles, the robot's path),
- ``landmarks.json`` (``[{class, x_m, y_m, n, ...}]``) and ``landmarks.geojson``,
- ``truth.json`` (same shape, the simulator's objects),
- ``metrics.json``: position error per object, mean and max error, objects missed (in
  view but not mapped), duplicate landmarks, false positives, why boxes got no position.
  An object counts as in view when it was seen whole (at least ``--min-visible`` of it
  visible, not cut by the image border, within the LiDAR's range; with ``--detector``
  only classes the detector knows) in at least ``--min-sightings`` frames.
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path
from typing import Any

from ._options import nonneg_int
from . import CLIError

__all__ = ["register", "run_turtlebot"]

log = logging.getLogger("hybridfocus.cli.sim")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``sim`` subcommand and its ``turtlebot`` scene."""
    p = subparsers.add_parser("sim", help="run a simulated world (turtlebot: semantic mapping; survey, room: curiosity-driven navigation)",
                              description="Simulated worlds.")
    scenes = p.add_subparsers(dest="scene", metavar="SCENE")
    t = scenes.add_parser(
        "turtlebot",
        help="TurtleBot3 in a room with nine cylinders and COCO objects -> semantic map + metrics",
        description=(
            "Drive a simulated TurtleBot3 (LDS-01 LiDAR, 62.2 degree 640x480 camera) around a room with "
            "nine cylinders and COCO-class objects, detect objects, build the semantic map and score it. "
            "Writes map.pgm, map.yaml, map.png, landmarks.json, landmarks.geojson, truth.json and "
            "metrics.json to OUT."
        ),
    )
    t.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    t.add_argument("--detector", action="store_true",
                   help="run the real detector (hybridfocus.detect.load_detector) on the rendered frames "
                        "instead of using noisy ground-truth boxes")
    t.add_argument("--model", default=None, metavar="PATH", help="detector model for --detector (default: shipped)")
    from ..detect.base import DEFAULT_CONF

    t.add_argument("--conf", type=float, default=DEFAULT_CONF, help=f"detector score threshold (default {DEFAULT_CONF:g})")
    t.add_argument("--seed", type=nonneg_int, default=0, help="random seed for LiDAR and box noise (default 0)")
    t.add_argument("--noise", type=float, default=1.0, metavar="SCALE",
                   help="LiDAR noise as a multiple of the LDS-01 spec (10 mm below 0.5 m, 3.5%% above); 0: none")
    t.add_argument("--box-noise-px", type=float, default=2.0,
                   help="std of the ground-truth box edge noise in pixels (default 2)")
    t.add_argument("--min-visible", type=float, default=0.6,
                   help="ground-truth boxes of objects less visible than this fraction are not reported (default 0.6)")
    t.add_argument("--bearing", choices=("pinhole", "hfov"), default="pinhole",
                   help="pixel -> bearing: exact pinhole, or the thesis's linear field-of-view mapping")
    t.add_argument("--depth", choices=("centre", "surface"), default="centre",
                   help="object depth: cylinder-centre estimate, or the thesis's range to the surface")
    t.add_argument("--min-sightings", type=int, default=3, help="landmarks seen fewer times are dropped (default 3)")
    t.add_argument("--gate", type=float, default=0.4, help="landmark association gate in metres (default 0.4)")
    t.add_argument("--resolution", type=float, default=0.05, help="occupancy grid cell size in metres")
    t.add_argument("--dt", type=float, default=0.2, help="seconds between frames (default 0.2, the LDS-01's 5 Hz)")
    t.add_argument("--every", type=int, default=1, metavar="N", help="use every N-th frame (default 1)")
    t.add_argument("--max-frames", type=int, default=None, metavar="N", help="stop after N frames")
    t.add_argument("--bag", default=None, metavar="FILE",
                   help="also write the run as a ROS 1 bag (camera /camera/rgb/image_raw/compressed as lossless PNG, /scan, /odom, /tf, "
                        "/tf_static), "
                        "to replay with `hybridfocus run FILE --scan /scan --odom /odom --hfov-deg 62.2` or rosbag play")
    t.add_argument("--mcap", default=None, metavar="FILE",
                   help="also write the run as an MCAP file for Foxglove: the frames with their boxes, the robot's pose, the "
                        "occupancy grid and the landmarks (docs/report.md)")
    t.add_argument("--rerun", default=None, metavar="FILE.rrd", help="also write the run as a Rerun recording (the same content "
                   "as --mcap)")
    t.add_argument("--save-frames", type=int, default=0, metavar="N",
                   help="also write every N-th rendered frame with its boxes to OUT/frames/ (0: none)")
    t.set_defaults(func=run_turtlebot)
    from ._room import register_room
    from ._survey import register_survey

    register_survey(scenes)
    register_room(scenes)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _check(args: argparse.Namespace) -> None:
    if args.noise < 0:
        raise CLIError(f"--noise must be >= 0, got {args.noise}")
    if args.box_noise_px < 0:
        raise CLIError(f"--box-noise-px must be >= 0, got {args.box_noise_px}")
    if not 0.0 <= args.min_visible <= 1.0:
        raise CLIError(f"--min-visible must be in [0, 1], got {args.min_visible}")
    if not 0.0 <= args.conf <= 1.0:
        raise CLIError(f"--conf must be in [0, 1], got {args.conf}")
    for name in ("every", "min_sightings"):
        if getattr(args, name) < 1:
            raise CLIError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    if args.max_frames is not None and args.max_frames < 1:
        raise CLIError(f"--max-frames must be >= 1, got {args.max_frames}")
    for name in ("gate", "resolution", "dt"):
        if getattr(args, name) <= 0:
            raise CLIError(f"--{name} must be > 0, got {getattr(args, name)}")
    if args.save_frames < 0:
        raise CLIError(f"--save-frames must be >= 0, got {args.save_frames}")


def _load_detector(args: argparse.Namespace, class_names: tuple[str, ...]):
    """The real detector, restricted to the world's COCO classes; a clear error when unavailable."""
    try:
        from ..detect import load_detector
    except ImportError as exc:
        raise CLIError(
            f"--detector needs hybridfocus.detect.load_detector, which could not be imported ({exc}); "
            "run without --detector to use noisy ground-truth boxes"
        ) from exc
    try:
        from ..detect import COCO_CLASSES
        wanted = [c for c in class_names if c in COCO_CLASSES]
    except ImportError:
        wanted = [c for c in class_names if c != "cylinder"]
    det = load_detector(args.model, conf_threshold=args.conf, classes=",".join(wanted) if wanted else None)
    return det, tuple(wanted)


def run_turtlebot(args: argparse.Namespace) -> int:
    """Implementation of ``hybridfocus sim turtlebot`` (see the module docstring)."""
    from tqdm import tqdm

    from ..io.maps import write_landmarks_geojson, write_landmarks_json, write_map_pgm_yaml, write_map_png
    from ..io.writers import write_json_atomic
    from ..mapping import NO_POSITION_REASONS
    from ..robot import RobotLoop
    from ..sim.turtlebot import Lds01Model, TurtleBotSim, default_drive
    from ..sim.turtlebot_eval import evaluate_landmarks

    _check(args)
    out = Path(args.out).expanduser()
    out.mkdir(parents=True, exist_ok=True)
    need_images = args.detector or args.save_frames > 0 or args.bag is not None or args.mcap is not None or args.rerun is not None
    sim = TurtleBotSim(lidar=Lds01Model(noise_scale=args.noise), render=need_images, random_state=args.seed)
    detector, detectable = None, sim.class_names
    if args.detector:
        detector, detectable = _load_detector(args, sim.class_names)
        log.info("detector: %r (classes %s)", detector, ", ".join(detectable))
    poses, stamps = default_drive(dt_s=args.dt)
    idx = list(range(0, len(poses), args.every))
    if args.max_frames is not None:
        idx = idx[: args.max_frames]
    # the robot loop the recordings and the live nodes run, fed with the simulator's boxes
    loop = RobotLoop(None, camera=sim.camera, mount=sim.mount, resolution_m=args.resolution, gate_m=args.gate,
                     min_sightings=args.min_sightings, goals=False,
                     locate_kwargs={"bearing_model": args.bearing, "depth": args.depth})
    reasons = {r: 0 for r in ("located",) + NO_POSITION_REASONS}
    views = {o.name: 0 for o in sim.world.objects}
    n_boxes = 0
    t0 = time.perf_counter()
    frames_dir = out / "frames"
    bag = _open_bag(args.bag, sim) if args.bag is not None else None
    from ._viewers import open_viewers

    viewers = open_viewers(args.mcap, args.rerun)
    for k, i in enumerate(tqdm(idx, desc="sim turtlebot", unit="frame", leave=False, disable=None)):
        f = sim.frame(poses[i], int(stamps[i]) + BAG_EPOCH_NS, i)
        if bag is not None:
            _record(bag, f)
        for oi, vis, trunc, in_range in zip(f.object_index, f.visible_fraction, f.truncated, f.in_lidar_range):
            o = sim.world.objects[int(oi)]
            if vis >= args.min_visible and not trunc and in_range and o.label in detectable:
                views[o.name] += 1
        if detector is not None:
            dets = detector.detect(f.image)
        else:
            dets = sim.noisy_detections(f, box_noise_px=args.box_noise_px, min_visible_fraction=args.min_visible)
        n_boxes += len(dets)
        loop.add_pose(f.stamp_ns, f.pose)
        loop.add_scan(f.scan)
        for _pose, _scan, located, _goal in loop.observe(f.stamp_ns, dets):
            for lb in located:
                reasons[lb.reason or "located"] += 1
        for viewer in viewers:
            _record_viewer(viewer, loop, f, dets)
        if args.save_frames and k % args.save_frames == 0 and f.image is not None:
            _save_frame(frames_dir / f"frame_{i:05d}.png", f.image, dets)
    elapsed = time.perf_counter() - t0
    if bag is not None:
        log.info("bag %s", bag.close())
    for viewer in viewers:
        viewer.close()
        log.info("%-6s %s", "rerun" if viewer.path.suffix == ".rrd" else "mcap", viewer.path)

    loop.flush()  # nothing waits here (each frame's pose and scan come with it); for the record
    smap = loop.mapper.semantic_map
    grid = smap.grid.cropped(0.5)
    lms = [lm.to_dict() for lm in smap.landmarks]
    truth = [{"class": t["class"], "x_m": t["x_m"], "y_m": t["y_m"], "n": 1, "name": t["name"]} for t in sim.world.truth()]
    # "in view": seen whole (visible, not cut by the image border, within LiDAR range) in at least
    # as many frames as a landmark needs sightings to be confirmed
    in_view = [name for name, n in views.items() if n >= args.min_sightings]
    metrics = evaluate_landmarks(lms, truth, in_view=in_view)
    metrics.update(
        {
            "frames": len(idx),
            "seconds": round(elapsed, 3),
            "detector": "real" if detector is not None else "ground_truth_noisy",
            "detectable_classes": list(detectable),
            "not_detectable": [o.name for o in sim.world.objects if o.label not in detectable],
            "frames_in_view": views,
            "in_view_min_frames": args.min_sightings,
            "boxes": n_boxes,
            "box_outcomes": reasons,
            "settings": {
                "seed": args.seed, "lidar_noise_scale": args.noise, "box_noise_px": args.box_noise_px,
                "min_visible": args.min_visible, "bearing_model": args.bearing, "depth": args.depth,
                "min_sightings": args.min_sightings, "gate_m": args.gate, "resolution_m": args.resolution,
                "dt_s": args.dt, "every": args.every,
            },
        }
    )
    path_xy = [[poses[i].x_m, poses[i].y_m] for i in idx]
    write_map_pgm_yaml(grid, out / "map.yaml")
    write_map_png(grid, out / "map.png", smap.landmarks, scale=4, path_xy_m=path_xy, truth=truth)
    write_landmarks_json(lms, out / "landmarks.json")
    write_landmarks_geojson(lms, out / "landmarks.geojson")
    for name, obj in (("truth.json", truth), ("metrics.json", metrics)):
        write_json_atomic(out / name, obj).chmod(0o644)
    log.info(
        "%d frames in %.1f s: %d landmarks, mean error %.4f m (max %.4f m), %d of %d objects in view mapped, "
        "missed %s, %d duplicates, %d false positives -> %s",
        len(idx), elapsed, len(lms), metrics["mean_error_m"], metrics["max_error_m"],
        sum(o["mapped"] for o in metrics["objects"] if o["in_view"]), len(in_view),
        metrics["missed"] or "none", len(metrics["duplicates"]), len(metrics["false_positives"]), out,
    )
    return 0


#: the simulated clock starts here (a ROS time of zero reads as "no stamp")
BAG_EPOCH_NS = 1_000_000_000
#: TurtleBot3 frame names
BASE_FRAME, LIDAR_FRAME, CAMERA_FRAME = "base_footprint", "base_scan", "camera_rgb_optical_frame"


def _open_bag(path: str, sim: Any) -> Any:
    import math

    from ..io.ros1_bag_writer import Ros1BagWriter
    from ..sim.turtlebot import WAFFLE_PI_CAMERA_HEIGHT_M

    try:
        bag = Ros1BagWriter(path)
    except (ValueError, ImportError) as exc:
        raise CLIError(f"--bag: {exc}") from None
    lid, cam = sim.mount.lidar, sim.mount.camera
    bag.transforms("/tf_static", BAG_EPOCH_NS, [
        (BASE_FRAME, LIDAR_FRAME, (lid.x_m, lid.y_m, 0.132), (0.0, 0.0, lid.yaw_rad)),
        # an optical frame looks along its z axis, x to the right, y down (REP 103)
        (BASE_FRAME, CAMERA_FRAME, (cam.x_m, cam.y_m, WAFFLE_PI_CAMERA_HEIGHT_M), (-math.pi / 2, 0.0, cam.yaw_rad - math.pi / 2)),
    ])
    return bag


def _record_viewer(viewer: Any, loop: Any, f: Any, dets: Any) -> None:
    """One simulated frame in a viewer's recording: the image with its boxes, then the robot's topics."""
    from types import SimpleNamespace

    from ..types import FocusPoint

    step = SimpleNamespace(perplexity=None, stamp_ns=f.stamp_ns, focus=FocusPoint(None, 0.0, "none", f.stamp_ns),
                           detections=dets, novelty=float("nan"), decision=None)
    viewer.write(f.index, f.image, step, frame_id=CAMERA_FRAME)
    viewer.write_robot(SimpleNamespace(described_stamp_ns=f.stamp_ns, stamp_ns=f.stamp_ns, pose=f.pose, goal=None), loop)


def _record(bag: Any, f: Any) -> None:
    bag.odometry("/odom", f.stamp_ns, f.pose, "odom", BASE_FRAME)
    bag.scan("/scan", f.scan, LIDAR_FRAME)
    bag.compressed_image("/camera/rgb/image_raw/compressed", f.stamp_ns, CAMERA_FRAME, f.image)


def _save_frame(path: Path, image, dets) -> None:
    import cv2

    from ..io.writers import atomic_path

    img = image.copy()
    for box, label in zip(dets.xyxy, dets.labels):
        x0, y0, x1, y1 = (int(round(float(v))) for v in box)
        cv2.rectangle(img, (x0, y0), (max(x0, x1 - 1), max(y0, y1 - 1)), (0, 255, 0), 1)
        cv2.putText(img, label, (x0 + 2, y0 + 12), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 255, 255), 1, cv2.LINE_AA)
    ok, buf = cv2.imencode(".png", img)
    if ok:
        with atomic_path(path) as tmp:
            tmp.write_bytes(buf.tobytes())
