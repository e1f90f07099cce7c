"""The curiosity loop as a ROS 2 node (rclpy): the same topics and behaviour as the ROS 1 node.

Subscribes to an image topic (``sensor_msgs/msg/Image`` or ``CompressedImage``; keep last 1,
so old frames are dropped when the loop falls behind; best effort by default, which also
matches reliable publishers, or reliable with ``reliable=True``) and publishes, under
the node's name: ``~/focus`` (``geometry_msgs/msg/PointStamped``), ``~/perplexity``
(``sensor_msgs/msg/Image`` 32FC1), ``~/decision`` (``std_msgs/msg/String``, hybrid only) and,
with a scan, odometry and the camera's field of view, ``~/goal``
(``geometry_msgs/msg/PoseStamped``, transient local like a latched ROS 1 topic). See
:mod:`hybridfocus.ros.ros1` for what each carries; both share
:class:`~hybridfocus.ros._core.CuriosityCore`.

ROS 1 and ROS 2 message packages have the same Python names (``sensor_msgs`` ...), so the two
cannot live in one environment: install ``hybridfocus[ros2]`` (rclpy wheels from PyPI) in an
environment of its own.
"""

from __future__ import annotations

from typing import Any

from ..io.bag import image_from_compressed, image_from_msg
from ..navigate import CuriosityGoals
from ._core import CuriosityCore
from .convert import focus_to_msg, goal_to_msg, perplexity_to_msg, pose_from_odom, scan_from_msg, stamp_ns_of

__all__ = ["CuriosityNode2", "import_rclpy"]


def import_rclpy() -> Any:
    """Import ``rclpy`` with a hint when it is missing."""
    try:
        import rclpy
    except ImportError:
        raise ImportError("the ROS 2 node needs rclpy and the sensor_msgs, geometry_msgs, std_msgs and nav_msgs "
                          "messages: pip install 'hybridfocus[ros2]' in an environment without ROS 1, or source a "
                          "ROS 2 installation") from None
    return rclpy


class CuriosityNode2:
    """Image topic in, focus / perplexity / decision / goal out, on an ``rclpy`` node.

    Parameters
    ----------
    node : rclpy.node.Node
        The node to create the subscriptions and publishers on.
    pipeline, image_topic, compressed, scan_topic, odom_topic, hfov_deg, goals, map_resolution_m
        As :class:`hybridfocus.ros.ros1.CuriosityNode`.
    reliable : bool
        Subscribe to the images with reliable QoS (lossless; does not match best-effort publishers).
    """

    def __init__(self, node: Any, pipeline: Any, image_topic: str, *, compressed: bool = False, reliable: bool = False,
                 scan_topic: str | None = None, odom_topic: str | None = None, hfov_deg: float | None = None,
                 goals: CuriosityGoals | None = None, map_resolution_m: float = 0.05) -> None:
        from geometry_msgs.msg import PointStamped
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
        from sensor_msgs.msg import CompressedImage, Image
        from std_msgs.msg import String

        if (scan_topic is None) != (odom_topic is None):
            raise ValueError("goals need both a scan topic and an odometry topic")
        if scan_topic is not None and hfov_deg is None:
            raise ValueError("goals need the camera's horizontal field of view (hfov_deg)")
        self.node = node
        self.core = CuriosityCore(pipeline, hfov_deg=hfov_deg if scan_topic else None, goals=goals,
                                  map_resolution_m=map_resolution_m)
        self.image_topic = image_topic
        self._Image, self._PointStamped, self._String = Image, PointStamped, String
        self.pub_focus = node.create_publisher(PointStamped, "~/focus", 10)
        self.pub_perplexity = node.create_publisher(Image, "~/perplexity", 2)
        self.pub_decision = node.create_publisher(String, "~/decision", 10)
        image_qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT)
        node.create_subscription(CompressedImage if compressed else Image, image_topic, self.on_image, image_qos)
        if scan_topic is not None:
            from geometry_msgs.msg import PoseStamped
            from nav_msgs.msg import Odometry
            from sensor_msgs.msg import LaserScan

            self._PoseStamped = PoseStamped
            self.pub_goal = node.create_publisher(PoseStamped, "~/goal",
                                                  QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
            node.create_subscription(Odometry, odom_topic, self.on_odom, 5)
            node.create_subscription(LaserScan, scan_topic, self.on_scan, qos_profile_sensor_data)

    @property
    def n_frames(self) -> int:
        return self.core.n_frames

    @property
    def n_skipped(self) -> int:
        return self.core.n_skipped

    @property
    def n_goals(self) -> int:
        return self.core.n_goals

    @property
    def goals(self) -> CuriosityGoals | None:
        return self.core.goals

    def on_odom(self, msg: Any) -> None:
        self.core.on_pose(pose_from_odom(msg), msg.header.frame_id)

    def on_scan(self, msg: Any) -> None:
        try:
            self.core.on_scan(scan_from_msg(msg))
        except ValueError as exc:
            self.node.get_logger().error(f"hybridfocus: skipping a scan: {exc}")

    def on_image(self, msg: Any) -> None:
        """Image callback: decode, step the pipeline, publish."""
        what = f"{self.image_topic}, frame {self.n_frames + self.n_skipped}"
        log = self.node.get_logger()
        try:
            raw = image_from_compressed(msg, what) if hasattr(msg, "format") else image_from_msg(msg, what)
        except ValueError as exc:
            self.core.n_skipped += 1
            log.error(f"hybridfocus: skipping {what}: {exc}")
            return
        try:
            stamp_ns = stamp_ns_of(msg.header) or self.node.get_clock().now().nanoseconds
            out = self.core.on_image(raw, stamp_ns, msg.header.frame_id, what)
        except ValueError as exc:  # counted by the core
            log.error(f"hybridfocus: skipping {what}: {exc}")
            return
        step = out.step
        if step.perplexity is not None:
            self.pub_perplexity.publish(perplexity_to_msg(step.perplexity, out.frame_id, self._Image))
        if step.focus.has_focus:
            self.pub_focus.publish(focus_to_msg(step.focus, out.frame_id, self._PointStamped))
        if out.decision is not None and step.perplexity is not None:
            self.pub_decision.publish(self._String(data=out.decision))
        d = out.goal
        if d is not None and d.status == "new":
            self.pub_goal.publish(goal_to_msg(d.goal, step.focus.stamp_ns, self.core.odom_frame, self._PoseStamped))
            log.info(f"hybridfocus: goal ({d.goal.x_m:.2f}, {d.goal.y_m:.2f}) toward a target at "
                     f"({d.target_xy_m[0]:.2f}, {d.target_xy_m[1]:.2f})")
