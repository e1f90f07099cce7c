"""``hybridfocus ros2 --image TOPIC``: the curiosity loop as a live ROS 2 node (rclpy).

The same options, topics and behaviour as ``hybridfocus ros1`` (docs/ros.md); ROS arguments
(``--ros-args -r __node:=name ...``) are passed to ``rclpy.init``.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading
import time
from typing import Any

from ._robot import robot_options
from ._run import FOCUS_BUILDERS
from ._ros1 import add_node_arguments, apply_ros_parameters, check_node_args, parameter_options, warm_up

__all__ = ["register"]

log = logging.getLogger("hybridfocus.ros2")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "ros2",
        help="run the curiosity loop as a ROS 2 node on a live image topic",
        description="Subscribe to an image topic, publish the focus (~/focus), the perplexity map (~/perplexity), "
        "the hybrid decision (~/decision) and, with a scan and odometry, navigation goals (~/goal).",
    )
    add_node_arguments(p)
    p.add_argument("--reliable", action="store_true",
                   help="reliable QoS for the images (lossless; the default best effort also matches reliable publishers)")
    p.add_argument("--ros-args", dest="ros_args", nargs=argparse.REMAINDER, default=[], metavar="ARG",
                   help="everything after it goes to rclpy.init: remapping (-r), parameters (-p topics:=16; they override "
                        "the options of the same names)")
    p.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    from ..ros.ros2 import CuriosityNode2, import_rclpy

    check_node_args(args)
    if hasattr(signal, "SIGUSR1"):  # `kill -USR1 PID`: every thread's stack on stderr (a node that does not stop)
        import faulthandler

        faulthandler.register(signal.SIGUSR1, all_threads=True)
    rclpy = import_rclpy()
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=["hybridfocus", *(["--ros-args", *args.ros_args] if args.ros_args else [])])
    node = rclpy.create_node(args.node_name)
    t0 = time.monotonic()
    try:
        # every option is a declared parameter (dynamically typed: an option without a default, or a
        # float given as an integer); one set by --ros-args -p or a launch file wins
        from rcl_interfaces.msg import ParameterDescriptor

        declared = {k: v for k, v in parameter_options(args).items() if v is None or isinstance(v, (bool, int, float, str))}
        for k, v in declared.items():
            node.declare_parameter(k, v, ParameterDescriptor(dynamic_typing=True))
        changed = apply_ros_parameters(args, lambda k, v: (k in declared, node.get_parameter(k).value if k in declared else None))
        if changed:
            log.info("from ROS parameters: %s", ", ".join(changed))
            check_node_args(args)
        # rclpy's SIGINT handler only marks the context shut down, and an exception raised into the
        # kernels' compiler (LLVM callbacks) comes out as numba's own error or an "Exception ignored"
        # report: Ctrl-C during the warm-up ends the process at once, before anything is published
        def on_sigint(signum: int, frame: Any) -> None:
            for stream in (sys.stdout, sys.stderr):
                stream.flush()
            os.write(2, b"INFO hybridfocus.ros2: interrupted during the warm-up: stopping\n")  # no logging lock here
            os._exit(130)

        # after it, Ctrl-C only asks the loop to stop: a KeyboardInterrupt raised wherever the main
        # thread happens to be can be lost inside rclpy (a node kept spinning for 60 s after SIGINT
        # in three full test suites, its main thread in spin_once), a flag cannot
        stop = threading.Event()
        signal.signal(signal.SIGINT, on_sigint)
        try:
            log.info("pipeline ready (kernels compiled or loaded in %.1f s)", warm_up(args))
            pipeline = FOCUS_BUILDERS[args.focus](args)
        finally:
            signal.signal(signal.SIGINT, lambda signum, frame: stop.set())
        if not rclpy.ok():  # shut down meanwhile (SIGTERM, an external shutdown)
            raise ExternalShutdownException()
        shell = CuriosityNode2(node, pipeline, args.image, compressed=args.compressed, reliable=args.reliable, scan_topic=args.scan,
                               odom_topic=args.odom, hfov_deg=args.hfov_deg, options=robot_options(args),
                               map_topic=args.map_topic)
        log.info("listening on %s (%s focus); publishing %s, %s", args.image, args.focus,
                 shell.pub_focus.topic_name, shell.pub_perplexity.topic_name)
        shell.max_frames = args.max_frames
        shell.start_worker()  # the newest frame whenever the loop is free: bounded latency under load
        while rclpy.ok() and not stop.is_set():
            rclpy.spin_once(node, timeout_sec=0.05)
            if args.max_frames is not None and shell.n_frames >= args.max_frames:
                if not shell.flush(2.0):
                    log.warning("stopping after %d frames before every subscriber acknowledged the last messages", shell.n_frames)
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if "shell" in locals():
            shell.stop_worker()
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    if "shell" not in locals():
        log.info("stopped before the node started listening")
        return 0
    log.info("%d frames (%d skipped, %d dropped) in %.1f s%s", shell.n_frames, shell.n_skipped, shell.n_dropped, time.monotonic() - t0,
             (f", {shell.n_goals} goals" if shell.goals is not None else "") + shell.core.bad_messages_note())
    return 0
