"""The curiosity loop as a ROS 1 node: a thin shell around the pipeline.

Subscribes to an image topic (``sensor_msgs/Image`` or, with ``compressed=True``,
``sensor_msgs/CompressedImage``), runs every frame through the pipeline (``step(image_bgr,
stamp_ns)``) and publishes, in the node's private namespace:

* ``~focus`` ``geometry_msgs/PointStamped`` - the focus in image pixels (x, y) with its
  score (z), stamped with the frame it describes (the previous one, as ROST does); only
  when there is a focus;
* ``~perplexity`` ``sensor_msgs/Image`` 32FC1 - the topic perplexity map, one pixel a cell;
* ``~decision`` ``std_msgs/String`` - the hybrid focus's decision (hybrid pipelines only);
* ``~goal`` ``geometry_msgs/PoseStamped`` - with a LiDAR scan and odometry (``scan_topic``,
  ``odom_topic``, the camera's ``hfov_deg``): a navigation goal toward a new target, in the
  odometry frame. The focus (only a confirmed ``novel_target`` or ``object_of_interest`` in
  hybrid mode) is placed on the map with the latest scan and pose
  (:func:`~hybridfocus.mapping.semantic.locate_focus`), an occupancy grid is built from the
  scans, and :class:`~hybridfocus.navigate.CuriosityGoals` turns the target into a clear
  standoff pose; a goal is published when it changes.

The subscription keeps one frame (``queue_size=1``): when the loop falls behind the camera,
old frames are dropped rather than queued. A frame that cannot be used (unknown encoding,
a size change, a stamp going backwards) is logged and skipped.

``rospy`` is imported by :func:`import_rospy`, which also finds Debian/Ubuntu's system ROS 1
packages from a virtual environment.
"""

from __future__ import annotations

import logging
import sys
import threading
from pathlib import Path
from typing import Any

from ..io.bag import image_from_compressed, image_from_msg
from ..io.frames import FrameSourceError, _to_bgr
from ..mapping import CameraIntrinsics, OccupancyMapper
from ..mapping.semantic import locate_focus
from ..navigate import CuriosityGoals
from .convert import focus_to_msg, goal_to_msg, perplexity_to_msg, pose_from_odom, scan_from_msg, stamp_ns_of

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


class CuriosityNode:
    """Image topic in, focus / perplexity / decision out (see the module docstring).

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
        Cell size of the occupancy grid built for the goals.
    """

    #: hybrid decisions worth driving to
    GOAL_DECISIONS = ("novel_target", "object_of_interest")

    def __init__(self, pipeline: Any, image_topic: str, *, compressed: bool = False, rospy: Any = None,
                 scan_topic: str | None = None, odom_topic: str | None = None, hfov_deg: float | None = None,
                 goals: CuriosityGoals | None = None, map_resolution_m: float = 0.05) -> None:
        self.rospy = import_rospy() if rospy is None else rospy
        from geometry_msgs.msg import PointStamped
        from sensor_msgs.msg import CompressedImage, Image
        from std_msgs.msg import String

        self.pipeline = pipeline
        self.image_topic = image_topic
        self._Image, self._PointStamped, self._String = Image, PointStamped, String
        self._lock = threading.Lock()
        self._frame_ids: dict[int, str] = {}
        self.n_frames = 0
        self.n_skipped = 0
        r = self.rospy
        self.pub_focus = r.Publisher("~focus", PointStamped, queue_size=10)
        self.pub_perplexity = r.Publisher("~perplexity", Image, queue_size=2)
        self.pub_decision = r.Publisher("~decision", String, queue_size=10)
        self.sub = r.Subscriber(image_topic, CompressedImage if compressed else Image, self.on_image, queue_size=1,
                                buff_size=1 << 26)
        self.goals: CuriosityGoals | None = None
        if (scan_topic is None) != (odom_topic is None):
            raise ValueError("goals need both a scan topic and an odometry topic")
        if scan_topic is not None:
            if hfov_deg is None:
                raise ValueError("goals need the camera's horizontal field of view (hfov_deg)")
            from geometry_msgs.msg import PoseStamped
            from nav_msgs.msg import Odometry
            from sensor_msgs.msg import LaserScan

            self.goals = CuriosityGoals() if goals is None else goals
            self.hfov_deg = float(hfov_deg)
            self.mapper = OccupancyMapper(map_resolution_m)
            self._PoseStamped = PoseStamped
            self._scan = self._pose = None
            self._odom_frame = "odom"
            self.n_goals = 0
            self.pub_goal = r.Publisher("~goal", PoseStamped, queue_size=2, latch=True)
            r.Subscriber(odom_topic, Odometry, self.on_odom, queue_size=5)
            r.Subscriber(scan_topic, LaserScan, self.on_scan, queue_size=2)

    def on_odom(self, msg: Any) -> None:
        """Odometry callback: the latest robot pose (in the odometry frame)."""
        self._pose = pose_from_odom(msg)
        self._odom_frame = msg.header.frame_id or self._odom_frame

    def on_scan(self, msg: Any) -> None:
        """Scan callback: the latest scan, integrated into the occupancy grid at the latest pose."""
        try:
            scan = scan_from_msg(msg)
        except ValueError as exc:
            self.rospy.logerr("hybridfocus: skipping a scan: %s", exc)
            return
        with self._lock:
            self._scan = scan
            if self._pose is not None:
                self.mapper.update(scan, self._pose)

    def _seek(self, step: Any, image_wh: tuple[int, int]) -> None:
        """Place a worthwhile focus on the map and publish a goal when the goal changes."""
        if self._scan is None or self._pose is None:
            return
        decision = getattr(step, "decision", None)
        target = None
        if step.focus.has_focus and (not isinstance(decision, str) or decision in self.GOAL_DECISIONS):
            cam = CameraIntrinsics.from_hfov(self.hfov_deg, *image_wh)
            located = locate_focus(step.focus, self._scan, self._pose, cam)
            target = None if located.sighting is None else located.sighting.xy_m
        with self._lock:
            d = self.goals.update(target, self._pose, self.mapper.grid)
        if d.status == "new":
            self.n_goals += 1
            self.pub_goal.publish(goal_to_msg(d.goal, step.focus.stamp_ns, self._odom_frame, self._PoseStamped))
            self.rospy.loginfo("hybridfocus: goal (%.2f, %.2f) toward a target at (%.2f, %.2f)",
                               d.goal.x_m, d.goal.y_m, d.target_xy_m[0], d.target_xy_m[1])

    def on_image(self, msg: Any) -> None:
        """Subscriber callback: decode, step the pipeline, publish."""
        what = f"{self.image_topic}, frame {self.n_frames + self.n_skipped}"
        try:
            raw = image_from_compressed(msg, what) if hasattr(msg, "format") else image_from_msg(msg, what)
            image = _to_bgr(raw, what)
            stamp_ns = stamp_ns_of(msg.header) or self.rospy.Time.now().to_nsec()
            with self._lock:
                step = self.pipeline.step(image, stamp_ns)
        except (FrameSourceError, ValueError) as exc:
            self.n_skipped += 1
            self.rospy.logerr("hybridfocus: skipping %s: %s", what, exc)
            return
        frame_id = msg.header.frame_id
        self._frame_ids[step.frame_index] = frame_id
        self.n_frames += 1
        described = self._frame_ids.pop(step.perplexity_frame, frame_id) if step.perplexity_frame is not None else frame_id
        for k in [k for k in self._frame_ids if k < step.frame_index]:
            del self._frame_ids[k]
        if step.perplexity is not None:
            self.pub_perplexity.publish(perplexity_to_msg(step.perplexity, described, self._Image))
        if step.focus.has_focus:
            self.pub_focus.publish(focus_to_msg(step.focus, described, self._PointStamped))
        decision = getattr(step, "decision", None)
        if isinstance(decision, str) and step.perplexity is not None:
            self.pub_decision.publish(self._String(data=decision))
        if self.goals is not None:
            self._seek(step, image.shape[1::-1])
