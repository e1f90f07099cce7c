"""The curiosity loop as a ROS 1 node: a thin shell around the pipeline.

Subscribes to an image topic (``sensor_msgs/Image`` or, with ``compressed=True``,
``sensor_msgs/CompressedImage``), runs every frame through the pipeline (``step(image_bgr,
stamp_ns)``) and publishes, in the node's private namespace:

* ``~focus`` ``geometry_msgs/PointStamped`` - the focus in image pixels (x, y) with its
  score (z), stamped with the frame it describes (the previous one, as ROST does); only
  when there is a focus;
* ``~perplexity`` ``sensor_msgs/Image`` 32FC1 - the topic perplexity map, one pixel a cell;
* ``~decision`` ``std_msgs/String`` - the hybrid focus's decision (hybrid pipelines only);
* ``~overlay`` ``sensor_msgs/Image`` bgr8 - the described frame with the score heat map,
  boxes and focus (rendered only while someone subscribes);
* with a LiDAR scan and odometry (``scan_topic``, ``odom_topic``, the camera's ``hfov_deg``),
  the node runs the :class:`~hybridfocus.robot.RobotLoop`: scans and poses are matched to the
  described frame's stamp (poses interpolated, the nearest scan), boxes and the curious focus
  are placed on the map, and it publishes, in the odometry frame,

  * ``~goal`` ``geometry_msgs/PoseStamped`` - a navigation goal toward a new target (only a
    confirmed ``novel_target`` or ``object_of_interest`` in hybrid mode), a clear standoff pose
    from :class:`~hybridfocus.navigate.CuriosityGoals`, when it changes;
  * ``~landmarks`` ``visualization_msgs/MarkerArray`` - a sphere and a text label per
    confirmed landmark (latched; when they change);
  * ``~map`` ``nav_msgs/OccupancyGrid`` - the grid built from the scans (latched, once a second).

The subscription keeps one frame (``queue_size=1``): when the loop falls behind the camera,
old frames are dropped rather than queued. A frame that cannot be used (unknown encoding,
another aspect ratio than the stream's) is logged and skipped; frames of another size with the
same aspect ratio are resized to the stream's size (logged once per size).

``rospy`` is imported by :func:`import_rospy`, which also finds Debian/Ubuntu's system ROS 1
packages from a virtual environment.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path
from typing import Any

from ..navigate import CuriosityGoals
from ._core import CuriosityCore, NodeShell

__all__ = ["CuriosityNode", "import_rospy", "SYSTEM_DIST_PACKAGES"]

log = logging.getLogger(__name__)

#: where Debian and Ubuntu install ROS 1's Python packages (python3-rospy, python3-sensor-msgs)
SYSTEM_DIST_PACKAGES = Path("/usr/lib/python3/dist-packages")


def import_rospy() -> Any:
    """Import ``rospy``; from a virtual environment, fall back to the system ROS 1 packages.

    The system folder is appended to ``sys.path`` (after the environment's own packages) only
    when ``rospy`` is not importable otherwise and the folder holds it.
    """
    try:
        import rospy
    except ImportError:
        if not (SYSTEM_DIST_PACKAGES / "rospy").is_dir():
            raise ImportError(
                "the ROS 1 node needs rospy and the sensor_msgs, geometry_msgs, std_msgs and nav_msgs messages: on "
                "Debian/Ubuntu `apt install ros-core python3-rospy python3-sensor-msgs python3-geometry-msgs "
                "python3-std-msgs python3-nav-msgs`, "
                "or source your ROS installation's setup.bash"
            ) from None
        sys.path.append(str(SYSTEM_DIST_PACKAGES))
        import rospy
        log.info("using the system ROS 1 packages in %s", SYSTEM_DIST_PACKAGES)
    return rospy


class CuriosityNode(NodeShell):
    """Image topic in, focus / perplexity / decision / goal out (see the module docstring).

    Parameters
    ----------
    pipeline : object
        ``step(image_bgr, stamp_ns)`` returning a :class:`~hybridfocus.pipeline.StepResult`
        (a hybrid pipeline's result adds ``decision``).
    image_topic : str
        Topic to subscribe to.
    compressed : bool
        Subscribe to ``sensor_msgs/CompressedImage`` instead of ``sensor_msgs/Image``.
    rospy : module, optional
        Default: :func:`import_rospy`. ``rospy.init_node`` must have been called.
    scan_topic, odom_topic : str, optional
        ``sensor_msgs/LaserScan`` and ``nav_msgs/Odometry`` topics: with both, goals are published.
    hfov_deg : float, optional
        The camera's horizontal field of view (needed for goals).
    goals : CuriosityGoals, optional
        Goal policy (default: ``CuriosityGoals()``).
    map_resolution_m : float
        Cell size of the occupancy grid (``~map``).
    map_classes : str or iterable, optional
        Only these classes become landmarks (``~landmarks``); see :class:`~hybridfocus.robot.RobotLoop`.
    mount : SensorMount, optional
        Camera and LiDAR in the base frame where ``/tf_static`` has no transform for them.
    options : RobotOptions, optional
        All of the robot loop's options (instead of ``goals``, ``map_resolution_m``, ``map_classes``, ``mount``).
    map_topic : str, optional
        A ``nav_msgs/OccupancyGrid`` from elsewhere (gmapping, slam_toolbox) for the goals.
    """

    def __init__(self, pipeline: Any, image_topic: str, *, compressed: bool = False, rospy: Any = None,
                 scan_topic: str | None = None, odom_topic: str | None = None, hfov_deg: float | None = None,
                 goals: CuriosityGoals | None = None, map_resolution_m: float = 0.05, map_classes: Any = None,
                 mount: Any = None, options: Any = None, map_topic: str | None = None) -> None:
        self.rospy = r = import_rospy() if rospy is None else rospy
        from geometry_msgs.msg import PointStamped
        from sensor_msgs.msg import CompressedImage, Image
        from std_msgs.msg import String

        self.core = CuriosityCore.for_topics(pipeline, scan_topic, odom_topic, hfov_deg, goals=goals,
                                             map_resolution_m=map_resolution_m, map_classes=map_classes, mount=mount,
                                             options=options)
        self.image_topic = image_topic
        self._Image, self._PointStamped, self._String = Image, PointStamped, String
        self.pub_focus = r.Publisher("~focus", PointStamped, queue_size=10)
        self.pub_perplexity = r.Publisher("~perplexity", Image, queue_size=2)
        self.pub_decision = r.Publisher("~decision", String, queue_size=10)
        self.pub_overlay = r.Publisher("~overlay", Image, queue_size=2)
        self.sub = r.Subscriber(image_topic, CompressedImage if compressed else Image, self.on_image, queue_size=2,
                                buff_size=1 << 26)
        try:
            from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

            self._diag = (DiagnosticArray, DiagnosticStatus, KeyValue)
            self.pub_diagnostics = r.Publisher("/diagnostics", DiagnosticArray, queue_size=2)
        except ImportError:
            self._diag = None
            r.logwarn("hybridfocus: no diagnostic_msgs (apt install python3-diagnostic-msgs): no /diagnostics")
        if scan_topic is not None:
            from geometry_msgs.msg import PoseStamped
            from nav_msgs.msg import Odometry
            from sensor_msgs.msg import LaserScan

            self._PoseStamped = PoseStamped
            self.pub_goal = r.Publisher("~goal", PoseStamped, queue_size=2, latch=True)
            from nav_msgs.msg import OccupancyGrid

            self._OccupancyGrid = OccupancyGrid
            self.pub_map = r.Publisher("~map", OccupancyGrid, queue_size=1, latch=True)
            if map_topic is not None:
                r.Subscriber(map_topic, OccupancyGrid, self.on_external_map, queue_size=1)
            try:
                from visualization_msgs.msg import Marker, MarkerArray

                self._Marker, self._MarkerArray = Marker, MarkerArray
                self.pub_landmarks = r.Publisher("~landmarks", MarkerArray, queue_size=1, latch=True)
            except ImportError:
                r.logwarn("hybridfocus: no visualization_msgs (apt install python3-visualization-msgs): no ~landmarks")
            r.Subscriber(odom_topic, Odometry, self.on_odom, queue_size=5)
            try:
                from tf2_msgs.msg import TFMessage

                tf_sub = r.Subscriber("/tf_static", TFMessage, self.on_tf_static, queue_size=10)
                self.core.expect_tf(lambda: tf_sub.get_num_connections() > 0)
            except ImportError:
                r.logwarn("hybridfocus: no tf2_msgs (apt install python3-tf2-msgs): sensor mount from the options only")
            r.Subscriber(scan_topic, LaserScan, self.on_scan, queue_size=2)

    def _log_error(self, text: str) -> None:
        self.rospy.logerr(text)

    def _log_info(self, text: str) -> None:
        self.rospy.loginfo(text)

    def _now_ns(self) -> int:
        return self.rospy.Time.now().to_nsec()

    def _publish_diagnostics(self, status: dict) -> None:
        if self._diag is None:
            return
        Array, Status, KeyValue = self._diag
        st = Status(level=bytes([status["level"]]) if isinstance(Status().level, bytes) else status["level"],
                    name=f"hybridfocus: {self.rospy.get_name()} curiosity loop", message=status["message"],
                    hardware_id="", values=[KeyValue(key=k, value=str(v)) for k, v in status["values"].items()])
        arr = Array(status=[st])
        arr.header.stamp = self.rospy.Time.now()
        self.pub_diagnostics.publish(arr)
