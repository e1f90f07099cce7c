"""The curiosity loop as a ROS 1 node: a thin shell around the pipeline.

Subscribes to an image topic (``sensor_msgs/Image`` or, with ``compressed=True``,
``sensor_msgs/CompressedImage``), runs every frame through the pipeline (``step(image_bgr,
stamp_ns)``) and publishes, in the node's private namespace:

* ``~focus`` ``geometry_msgs/PointStamped`` - the focus in image pixels (x, y) with its
  score (z), stamped with the frame it describes (the previous one, as ROST does); only
  when there is a focus;
* ``~perplexity`` ``sensor_msgs/Image`` 32FC1 - the topic perplexity map, one pixel a cell;
* ``~decision`` ``std_msgs/String`` - the hybrid focus's decision (hybrid pipelines only).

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
from .convert import focus_to_msg, perplexity_to_msg, stamp_ns_of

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
                "the ROS 1 node needs rospy and the sensor_msgs, geometry_msgs and std_msgs messages: on Debian/Ubuntu "
                "`apt install ros-core python3-rospy python3-sensor-msgs python3-geometry-msgs python3-std-msgs`, "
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
    """

    def __init__(self, pipeline: Any, image_topic: str, *, compressed: bool = False, rospy: Any = None) -> None:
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
