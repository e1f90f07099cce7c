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

from ..navigate import CuriosityGoals
from ._core import CuriosityCore, NodeShell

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


class CuriosityNode2(NodeShell):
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
                 goals: CuriosityGoals | None = None, map_resolution_m: float = 0.05, map_classes: Any = None,
                 mount: Any = None, options: Any = None, map_topic: str | None = None) -> None:
        from geometry_msgs.msg import PointStamped
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
        from sensor_msgs.msg import CompressedImage, Image
        from std_msgs.msg import String

        self.node = node
        self.core = CuriosityCore.for_topics(pipeline, scan_topic, odom_topic, hfov_deg, goals=goals,
                                             map_resolution_m=map_resolution_m, map_classes=map_classes, mount=mount,
                                             options=options)
        self.image_topic = image_topic
        self._Image, self._PointStamped, self._String = Image, PointStamped, String
        self.pub_focus = node.create_publisher(PointStamped, "~/focus", 10)
        self.pub_perplexity = node.create_publisher(Image, "~/perplexity", 2)
        self.pub_decision = node.create_publisher(String, "~/decision", 10)
        self.pub_overlay = node.create_publisher(Image, "~/overlay", 2)
        image_qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT)
        node.create_subscription(CompressedImage if compressed else Image, image_topic, self.on_image, image_qos)
        try:
            from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

            self._diag = (DiagnosticArray, DiagnosticStatus, KeyValue)
            self.pub_diagnostics = node.create_publisher(DiagnosticArray, "/diagnostics", 2)
        except ImportError:
            self._diag = None
            node.get_logger().warning("hybridfocus: no diagnostic_msgs (pip install ros-diagnostic-msgs): no /diagnostics")
        if scan_topic is not None:
            from geometry_msgs.msg import PoseStamped
            from nav_msgs.msg import Odometry
            from sensor_msgs.msg import LaserScan

            self._PoseStamped = PoseStamped
            latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
            self.pub_goal = node.create_publisher(PoseStamped, "~/goal", latched)
            from nav_msgs.msg import OccupancyGrid

            self._OccupancyGrid = OccupancyGrid
            self.pub_map = node.create_publisher(OccupancyGrid, "~/map", latched)
            if map_topic is not None:
                node.create_subscription(OccupancyGrid, map_topic, self.on_external_map,
                                         QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
            try:
                from visualization_msgs.msg import Marker, MarkerArray

                self._Marker, self._MarkerArray = Marker, MarkerArray
                self.pub_landmarks = node.create_publisher(MarkerArray, "~/landmarks", latched)
            except ImportError:
                node.get_logger().warning("hybridfocus: no visualization_msgs (pip install ros-visualization-msgs): no ~/landmarks")
            node.create_subscription(Odometry, odom_topic, self.on_odom, 5)
            try:
                from tf2_msgs.msg import TFMessage

                node.create_subscription(TFMessage, "/tf_static", self.on_tf_static,
                                         QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL))
                self.core.expect_tf(lambda: node.count_publishers("/tf_static") > 0)
            except ImportError:
                node.get_logger().info("hybridfocus: no tf2_msgs in this environment: sensor mount from the options only")
            node.create_subscription(LaserScan, scan_topic, self.on_scan, qos_profile_sensor_data)

    def _log_error(self, text: str) -> None:
        self.node.get_logger().error(text)

    def _log_info(self, text: str) -> None:
        self.node.get_logger().info(text)

    def _now_ns(self) -> int:
        return self.node.get_clock().now().nanoseconds

    def _publish_diagnostics(self, status: dict) -> None:
        if self._diag is None:
            return
        Array, Status, KeyValue = self._diag
        st = Status(level=bytes([status["level"]]), name=f"hybridfocus: {self.node.get_fully_qualified_name()} curiosity loop",
                    message=status["message"], hardware_id="",
                    values=[KeyValue(key=k, value=str(v)) for k, v in status["values"].items()])
        arr = Array(status=[st])
        arr.header.stamp = self.node.get_clock().now().to_msg()
        self.pub_diagnostics.publish(arr)

    def flush(self, timeout_s: float = 2.0) -> bool:
        """Wait until every subscriber has acknowledged what was published (reliable QoS), so that
        the last messages are not lost when the node stops; ``False`` if ``timeout_s`` ran out."""
        from rclpy.duration import Duration

        pubs = [self.pub_focus, self.pub_perplexity, self.pub_decision, self.pub_overlay]
        pubs += [p for p in (getattr(self, "pub_goal", None), self.pub_map, self.pub_landmarks) if p is not None]
        if getattr(self, "pub_diagnostics", None) is not None:
            pubs.append(self.pub_diagnostics)
        return all(p.wait_for_all_acked(Duration(nanoseconds=int(timeout_s * 1e9))) for p in pubs)
