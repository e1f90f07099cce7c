"""ROS adapters (L3): message converters and the ROS 1 curiosity node.

:mod:`hybridfocus.ros.convert` needs no ROS installation (it fills message objects it is
given); :mod:`hybridfocus.ros.ros1` imports ``rospy`` when a node starts.
"""

from pathlib import Path

from .convert import CONVERTERS, focus_from_msg, focus_to_msg, image_to_msg, perplexity_from_msg, perplexity_to_msg

#: a folder to put on ROS_PACKAGE_PATH (ROS 1): the ``hybridfocus_ros`` package with the launch
#: files (ROS 1 XML, ROS 2 Python) and an RViz configuration
ROS_PACKAGE_DIR = Path(__file__).resolve().parent.parent / "data" / "ros"

__all__ = ["ROS_PACKAGE_DIR", "CONVERTERS", "focus_from_msg", "focus_to_msg", "image_to_msg", "perplexity_from_msg", "perplexity_to_msg"]
