"""Ego-motion in the image: how the scene moves between two frames because the robot moves (L1).

The hybrid focus predicts where the current focus region will be in the next frame. The robot's
own motion moves the whole scene in the image; this package turns it into an
:class:`ImageMotion` (an affine map ``x' = A x + b`` from pixel positions in the earlier frame to
positions in the later frame) from one of three sources:

* **odometry / INS poses** through a camera model: :class:`DownwardCamera` (metres -> pixels via
  the altitude and the focal length; yaw rotates the image) or :class:`ForwardCamera` (yaw ->
  horizontal shift; sideways motion too when the scene depth is known), driven by a
  :class:`PoseTrajectory` (:class:`OdometryMotion`), in :mod:`hybridfocus.egomotion.odometry`;
* **image shifts** recorded elsewhere: :class:`ShiftTrajectory` (per-row ``dx_px, dy_px``), in
  :mod:`hybridfocus.egomotion.image_motion`;
* **the images themselves**: :class:`PhaseCorrelationMotion` (phase correlation of consecutive
  frames, numpy FFT, or OpenCV's ``phaseCorrelate`` imported lazily), in
  :mod:`hybridfocus.egomotion.visual`.

All three are stateful stages with the same interface (:class:`EgoMotionSource`),
``update(stamp_ns, image_bgr=None) -> ImageMotion`` (the motion since the previous call) and
``reset()``; :class:`NoMotion` is the source for a still camera.

Modules import in one direction only: :mod:`~hybridfocus.egomotion.image_motion` (the shared
base) <- :mod:`~hybridfocus.egomotion.odometry`, :mod:`~hybridfocus.egomotion.visual`.

Conventions
-----------
Image points are (x, y) pixels, x right, y down. A scene point seen at ``p`` in the earlier frame
is seen at ``A p + b`` in the later one: a camera moving right makes the scene move left, so the
image shift ``dx_px`` is negative. Robot motion follows REP 103 (x forward, y left, yaw
counter-clockwise seen from above).
"""

from __future__ import annotations

from .image_motion import MOTION_SOURCES, EgoMotionSource, ImageMotion, NoMotion, ShiftTrajectory, as_image_motion
from .odometry import DownwardCamera, ForwardCamera, OdometryMotion, PoseTrajectory, relative_pose
from .visual import PhaseCorrelationMotion, phase_correlate

__all__ = [
    "MOTION_SOURCES",
    "ImageMotion",
    "as_image_motion",
    "relative_pose",
    "DownwardCamera",
    "ForwardCamera",
    "PoseTrajectory",
    "ShiftTrajectory",
    "OdometryMotion",
    "PhaseCorrelationMotion",
    "EgoMotionSource",
    "NoMotion",
    "phase_correlate",
]
