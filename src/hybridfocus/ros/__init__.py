"""ROS adapters (L3): message converters and the ROS 1 curiosity node.

:mod:`hybridfocus.ros.convert` needs no ROS installation (it fills message objects it is
given); :mod:`hybridfocus.ros.ros1` imports ``rospy`` when a node starts.
"""

from .convert import CONVERTERS, focus_from_msg, focus_to_msg, image_to_msg, perplexity_from_msg, perplexity_to_msg

__all__ = ["CONVERTERS", "focus_from_msg", "focus_to_msg", "image_to_msg", "perplexity_from_msg", "perplexity_to_msg"]
