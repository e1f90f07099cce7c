"""``hybridfocus ros1 --image TOPIC``: the curiosity loop as a live ROS 1 node.

Publishes ``~focus`` (geometry_msgs/PointStamped: pixel x, y and score z), ``~perplexity``
(sensor_msgs/Image 32FC1, one pixel a cell) and, with the hybrid focus, ``~decision``
(std_msgs/String), and with ``--scan``/``--odom``/``--hfov-deg`` navigation goals toward new
targets (``~goal``, geometry_msgs/PoseStamped); see :mod:`hybridfocus.ros.ros1`. The master comes from ``ROS_MASTER_URI``
as for every ROS 1 node; ROS remapping arguments (``name:=value``) are passed through.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from typing import Any, Callable

from . import CLIError
from ._robot import robot_options
from ._run import FOCUS_BUILDERS, _check_args, add_pipeline_arguments

__all__ = ["register", "add_node_arguments", "check_node_args", "warm_up"]

log = logging.getLogger("hybridfocus.ros1")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "ros1",
        help="run the curiosity loop as a ROS 1 node on a live image topic",
        description="Subscribe to an image topic, publish the focus (~focus), the perplexity map (~perplexity) "
        "and the hybrid decision (~decision).",
    )
    add_node_arguments(p)
    p.add_argument("ros_args", nargs="*", metavar="name:=value",
                   help="ROS remapping and private parameter arguments, e.g. image:=/cam/image_raw _topics:=16 __name:=seeker")
    p.set_defaults(func=_main)


def add_node_arguments(p: argparse.ArgumentParser) -> None:
    """Options of the ROS 1 and ROS 2 nodes."""
    p.add_argument("--image", required=True, metavar="TOPIC", help="image topic, e.g. /camera/image_raw")
    p.add_argument("--compressed", action="store_true", help="the topic carries sensor_msgs/CompressedImage")
    p.add_argument("--node-name", default="hybridfocus", help="ROS node name (default hybridfocus)")
    from ..robot.options import RobotOptions
    from ._options import add_options

    g = p.add_argument_group("robot: map (~map), landmarks (~landmarks) and goals (~goal) with a LiDAR and odometry")
    g.add_argument("--scan", default=None, metavar="TOPIC", help="sensor_msgs/LaserScan topic; with --odom and --hfov-deg: publish goals toward new targets")
    g.add_argument("--odom", default=None, metavar="TOPIC", help="nav_msgs/Odometry topic (goals are in its frame)")
    g.add_argument("--map-topic", default=None, metavar="TOPIC",
                   help="nav_msgs/OccupancyGrid from a SLAM node (gmapping, slam_toolbox), e.g. /map: the goals check "
                        "clearance on it instead of the node's own grid (which ~map still publishes)")
    add_options(g, RobotOptions)
    add_pipeline_arguments(p, live=True)


#: options that say how the process starts, not how the loop runs: not ROS parameters
_NOT_PARAMETERS = {"func", "command", "verbose", "ros_args", "node_name", "image", "compressed", "reliable"}


def parameter_options(args: argparse.Namespace) -> dict[str, Any]:
    """The options that are also ROS parameters (same names, dashes as underscores) and their values."""
    return {k: v for k, v in vars(args).items() if k not in _NOT_PARAMETERS and not k.startswith("_")}


def apply_ros_parameters(args: argparse.Namespace, get: Callable[[str, Any], tuple[bool, Any]]) -> list[str]:
    """Options overridden by ROS parameters: ``get(name, current)`` returns ``(set, value)``. A
    parameter that is set wins over the command line; its value takes the option's type.
    Returns ``name=value`` of what changed."""
    changed = []
    for k, v in parameter_options(args).items():
        found, val = get(k, v)
        if not found or val == v or (v is None and val == ""):
            continue
        try:
            if isinstance(v, bool):
                val = val if isinstance(val, bool) else str(val).strip().lower() in ("1", "true", "yes", "on")
            elif isinstance(v, int):
                val = int(val)
            elif isinstance(v, float):
                val = float(val)
            elif v is None and val == "":
                val = None
        except (TypeError, ValueError):
            raise CLIError(f"ROS parameter {k!r}: {val!r} is not a {type(v).__name__}") from None
        setattr(args, k, val)
        changed.append(f"{k}={val!r}")
    return changed


def check_node_args(args: argparse.Namespace) -> None:
    _check_args(args)
    if (args.scan is None) != (args.odom is None):
        raise CLIError("goals need both --scan and --odom")
    if args.scan is not None and args.hfov_deg is None:
        raise CLIError("goals need the camera's horizontal field of view: --hfov-deg")
    robot_options(args)
    if getattr(args, "map_topic", None) is not None and args.scan is None:
        raise CLIError("--map-topic is used for the goals: give --scan, --odom and --hfov-deg too")


def warm_up(args: argparse.Namespace) -> float:
    """Compile (or load from numba's cache) the pipeline's kernels on a throwaway pipeline and a
    few noise frames, so that the first camera frames do not wait for it. Returns seconds."""
    import numpy as np

    t0 = time.monotonic()
    pipe = FOCUS_BUILDERS[args.focus](args)
    rng = np.random.default_rng(0)
    for i in range(3):
        pipe.step(rng.integers(0, 256, (240, 320, 3), dtype=np.uint8), i * 100_000_000)
    return time.monotonic() - t0


def _main(args: argparse.Namespace) -> int:
    from ..ros.ros1 import CuriosityNode, import_rospy

    check_node_args(args)
    rospy = import_rospy()
    import rosgraph

    uri = rosgraph.get_master_uri()
    if not rosgraph.Master(f"/{args.node_name}", master_uri=uri).is_online():
        raise CLIError(f"no ROS master at {uri} (ROS_MASTER_URI); start roscore or point ROS_MASTER_URI at the robot's")
    bad = [a for a in args.ros_args if ":=" not in a]
    if bad:
        raise CLIError(f"unexpected arguments {' '.join(bad)}: ROS arguments look like name:=value")
    handlers = list(logging.getLogger().handlers)
    rospy.init_node(args.node_name, argv=[sys.argv[0], *args.ros_args])
    # rospy's logging setup (fileConfig) disables the loggers that existed before it and
    # replaces the root handlers: give hybridfocus's logs their terminal back
    for name, lg in logging.root.manager.loggerDict.items():
        if name.startswith("hybridfocus") and isinstance(lg, logging.Logger):
            lg.disabled = False
    top = logging.getLogger("hybridfocus")
    for h in handlers:
        if h not in logging.getLogger().handlers and h not in top.handlers:
            top.addHandler(h)
    top.propagate = not top.handlers
    # private parameters (~name: from _name:=value, a launch file or rosparam) override the options
    changed = apply_ros_parameters(args, lambda k, v: (rospy.has_param("~" + k), rospy.get_param("~" + k, None)))
    if changed:
        log.info("from ROS parameters: %s", ", ".join(changed))
        check_node_args(args)
    # the effective configuration, for rosparam get; what the node adds it takes away when it stops,
    # else the parameters (which win over the command line) would set the next run's options
    written = []
    for k, v in parameter_options(args).items():
        if v is not None and isinstance(v, (bool, int, float, str)):
            if not rospy.has_param("~" + k):
                written.append(k)
            rospy.set_param("~" + k, v)
    log.info("pipeline ready (kernels compiled or loaded in %.1f s)", warm_up(args))
    pipeline = FOCUS_BUILDERS[args.focus](args)
    node = CuriosityNode(pipeline, args.image, compressed=args.compressed, rospy=rospy, scan_topic=args.scan,
                         odom_topic=args.odom, hfov_deg=args.hfov_deg, options=robot_options(args), map_topic=args.map_topic)
    log.info("listening on %s (%s focus); publishing %s, %s", args.image, args.focus,
             node.pub_focus.resolved_name, node.pub_perplexity.resolved_name)
    node.max_frames = args.max_frames
    node.start_worker()  # the newest frame whenever the loop is free: bounded latency under load
    t0 = time.monotonic()
    try:
        while not rospy.is_shutdown():
            if args.max_frames is not None and node.n_frames >= args.max_frames:
                node.stop_worker()  # the last frame's messages go out before the topics close
                rospy.signal_shutdown(f"{args.max_frames} frames done")
                break
            time.sleep(0.01)
    finally:
        node.stop_worker()
        for k in written:
            try:
                rospy.delete_param("~" + k)
            except Exception:  # the master is gone, or someone else took the parameter away
                pass
    dt = time.monotonic() - t0
    log.info("%d frames (%d skipped, %d dropped) in %.1f s%s", node.n_frames, node.n_skipped, node.n_dropped, dt,
             (f", {node.n_goals} goals" if node.goals is not None else "") + node.core.bad_messages_note())
    return 0
