"""``run --mcap FILE``: the run as an MCAP file that Foxglove opens as it is (L3, foxglove-sdk).

Per frame, stamped with the time of the frame the analysis describes (the previous one, see
docs/running.md), on the Foxglove SDK's own schemas (protobuf), so no converter is needed:

========================== ================================ ==========================================
topic                      schema                           content
========================== ================================ ==========================================
``/camera/image``          ``foxglove.CompressedImage``     the described frame, JPEG (scaled by ``scale``)
``/hybridfocus/heatmap``   ``foxglove.RawImage`` (rgb8)     the score map, one pixel a cell (magma)
``/hybridfocus/annotations`` ``foxglove.ImageAnnotations``  the focus (circle and region box), the
                                                            detections (boxes and labels), the decision
``/hybridfocus/focus``     JSON                             frame, focus x/y (px, full size), score,
                                                            novelty, source, decision (for Plot panels)
========================== ================================ ==========================================

A robot run (``run LOG --scan --odom``: a :class:`~hybridfocus.robot.RobotLoop`) adds, in the
odometry frame ``odom`` (:meth:`FoxgloveMcapWriter.write_robot`):

========================== ================================ ==========================================
``/tf``                    ``foxglove.FrameTransform``      odom -> base_link at the described frame's pose
``/hybridfocus/map``       ``foxglove.Grid``                the occupancy grid (RGBA: free white,
                                                            occupied black, unknown clear), once a
                                                            second of stream time while it changes
``/hybridfocus/landmarks`` ``foxglove.SceneUpdate``         a sphere and a label per confirmed landmark,
                                                            when they change
``/hybridfocus/goal``      ``foxglove.PoseInFrame``         each new navigation goal
========================== ================================ ==========================================

The annotations are in the JPEG's pixels, so they line up in Foxglove's Image panel with
``/camera/image`` selected and ``/hybridfocus/annotations`` ticked. The default ``scale=0.5``
keeps the JPEG encoding to about a tenth of the loop's time at 640x480 (``bench/pipeline.py``).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..mapping.landmarks import landmarks_key
from ..viz.overlay import score_map_rgb

__all__ = ["FoxgloveMcapWriter", "MCAP_TOPICS", "ROBOT_TOPICS"]

MCAP_TOPICS = ("/camera/image", "/hybridfocus/heatmap", "/hybridfocus/annotations", "/hybridfocus/focus")
ROBOT_TOPICS = ("/tf", "/hybridfocus/map", "/hybridfocus/landmarks", "/hybridfocus/goal")

_FOCUS_SCHEMA = {
    "type": "object",
    "properties": {
        "frame": {"type": "integer"}, "x_px": {"type": ["number", "null"]}, "y_px": {"type": ["number", "null"]},
        "score": {"type": "number"}, "novelty": {"type": ["number", "null"]}, "source": {"type": "string"},
        "decision": {"type": "string"},
    },
}


def _foxglove() -> Any:
    try:
        import foxglove
    except ImportError as exc:
        raise ImportError("--mcap needs the Foxglove SDK: pip install 'hybridfocus[foxglove]'") from exc
    return foxglove


class FoxgloveMcapWriter:
    """Write a run's frames, score maps, focus and detections to an MCAP file for Foxglove.

    Parameters
    ----------
    path : str or Path
        The ``.mcap`` file (overwritten).
    scale : float
        Size of the camera JPEG relative to the frame, in (0, 1] (default 0.5).
    jpeg_quality : int
        JPEG quality (default 80).
    """

    def __init__(self, path: str | os.PathLike, scale: float = 0.5, jpeg_quality: int = 80) -> None:
        if not (0 < float(scale) <= 1):
            raise ValueError(f"scale must be in (0, 1], got {scale}")
        fg = _foxglove()
        from foxglove.channels import CompressedImageChannel, ImageAnnotationsChannel, RawImageChannel

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.scale = float(scale)
        self.jpeg_quality = int(jpeg_quality)
        self._ctx = fg.Context()
        self._writer = fg.open_mcap(str(self.path), context=self._ctx, allow_overwrite=True)
        self._image = CompressedImageChannel(MCAP_TOPICS[0], context=self._ctx)
        self._heat = RawImageChannel(MCAP_TOPICS[1], context=self._ctx)
        self._ann = ImageAnnotationsChannel(MCAP_TOPICS[2], context=self._ctx)
        self._focus = fg.Channel(MCAP_TOPICS[3], schema=_FOCUS_SCHEMA, message_encoding="json", context=self._ctx)
        self.n_frames = 0
        self._closed = False

    def write(self, frame_index: int, image_bgr: np.ndarray, step: Any, frame_id: str = "camera") -> None:
        """One step: the described image (H, W, 3) uint8 and the pipeline's result for it."""
        import cv2
        from foxglove.messages import (CircleAnnotation, Color, CompressedImage, ImageAnnotations, Point2, PointsAnnotation,
                                       PointsAnnotationType, RawImage, TextAnnotation, Timestamp)

        stamp = int(step.perplexity.stamp_ns) if step.perplexity is not None else int(step.stamp_ns)
        ts = Timestamp(stamp // 1_000_000_000, stamp % 1_000_000_000)
        s = self.scale
        img = image_bgr if s == 1.0 else cv2.resize(image_bgr, None, fx=s, fy=s, interpolation=cv2.INTER_AREA)
        ok, jpg = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
        self._image.log(CompressedImage(timestamp=ts, frame_id=frame_id, data=jpg.tobytes(), format="jpeg"), log_time=stamp)
        if step.perplexity is not None:
            rgb = score_map_rgb(step.perplexity.values)
            h, w = rgb.shape[:2]
            self._heat.log(RawImage(timestamp=ts, frame_id=frame_id, width=w, height=h, encoding="rgb8", step=3 * w,
                                    data=np.ascontiguousarray(rgb).tobytes()), log_time=stamp)
        yellow, white = Color(r=1.0, g=0.85, b=0.0, a=1.0), Color(r=1.0, g=1.0, b=1.0, a=1.0)
        circles, points, texts = [], [], []
        f = step.focus
        if f.has_focus:
            x, y = float(f.xy_px[0]) * s, float(f.xy_px[1]) * s
            circles.append(CircleAnnotation(timestamp=ts, position=Point2(x=x, y=y), diameter=24.0, thickness=2.0,
                                            outline_color=yellow))
            if f.box_xyxy_px is not None:
                points.append(self._box(f.box_xyxy_px, s, ts, yellow, Point2, PointsAnnotation, PointsAnnotationType))
        dets = getattr(step, "detections", None)
        if dets is not None:
            blue = Color(r=0.3, g=0.6, b=1.0, a=1.0)
            for box, label, conf in zip(dets.xyxy, dets.labels, dets.confidence):
                points.append(self._box(box, s, ts, blue, Point2, PointsAnnotation, PointsAnnotationType))
                texts.append(TextAnnotation(timestamp=ts, position=Point2(x=float(box[0]) * s, y=float(box[1]) * s),
                                            text=f"{label} {conf:.2f}", font_size=12.0, text_color=white))
        novelty = float(getattr(step, "novelty", math.nan))
        decision = getattr(step, "decision", None)
        label = ("" if not isinstance(decision, str) else decision + "  ") + (f"novelty {novelty:.1f}" if math.isfinite(novelty) else "")
        if label:
            texts.append(TextAnnotation(timestamp=ts, position=Point2(x=4.0, y=14.0), text=label, font_size=12.0, text_color=white))
        self._ann.log(ImageAnnotations(circles=circles, points=points, texts=texts), log_time=stamp)
        self._focus.log({"frame": int(frame_index), "x_px": float(f.xy_px[0]) if f.has_focus else None,
                         "y_px": float(f.xy_px[1]) if f.has_focus else None, "score": float(f.score),
                         "novelty": novelty if math.isfinite(novelty) else None, "source": f.source,
                         "decision": decision if isinstance(decision, str) else ""}, log_time=stamp)
        self.n_frames += 1

    def write_pose(self, pose: Any, step: Any, parent: str = "map", child: str = "base_link") -> None:
        """The vehicle's pose at the described frame (``/tf``: ``parent`` -> ``child``), for a simulator."""
        from foxglove.channels import FrameTransformChannel
        from foxglove.messages import FrameTransform, Quaternion, Timestamp, Vector3

        if not hasattr(self, "_tf"):
            self._tf = FrameTransformChannel(ROBOT_TOPICS[0], context=self._ctx)
        stamp = int(step.perplexity.stamp_ns) if step.perplexity is not None else int(step.stamp_ns)
        self._tf.log(FrameTransform(timestamp=Timestamp(stamp // 1_000_000_000, stamp % 1_000_000_000), parent_frame_id=parent,
                                    child_frame_id=child, translation=Vector3(x=pose.x_m, y=pose.y_m, z=0.0),
                                    rotation=Quaternion(x=0.0, y=0.0, z=math.sin(pose.yaw_rad / 2), w=math.cos(pose.yaw_rad / 2))),
                     log_time=stamp)

    def write_robot(self, result: Any, loop: Any, map_period_s: float = 1.0) -> None:
        """A robot loop's step (:class:`~hybridfocus.robot.LoopResult`): pose, grid, landmarks, goal."""
        from foxglove.channels import FrameTransformChannel, GridChannel, PoseInFrameChannel, SceneUpdateChannel
        from foxglove.messages import (Color, FrameTransform, Grid, PackedElementField, PackedElementFieldNumericType, Pose,
                                       PoseInFrame, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, TextPrimitive,
                                       Timestamp, Vector2, Vector3)

        if not hasattr(self, "_grid"):
            if not hasattr(self, "_tf"):
                self._tf = FrameTransformChannel(ROBOT_TOPICS[0], context=self._ctx)
            self._grid = GridChannel(ROBOT_TOPICS[1], context=self._ctx)
            self._lms = SceneUpdateChannel(ROBOT_TOPICS[2], context=self._ctx)
            self._goal = PoseInFrameChannel(ROBOT_TOPICS[3], context=self._ctx)
            self._t_map, self._mapped, self._lm_key = -math.inf, 0, ()
        stamp = int(result.described_stamp_ns if result.described_stamp_ns is not None else result.stamp_ns)
        ts = Timestamp(stamp // 1_000_000_000, stamp % 1_000_000_000)

        def quat(yaw: float) -> Any:
            return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))

        if result.pose is not None:
            p = result.pose
            self._tf.log(FrameTransform(timestamp=ts, parent_frame_id="odom", child_frame_id="base_link",
                                        translation=Vector3(x=p.x_m, y=p.y_m, z=0.0), rotation=quat(p.yaw_rad)), log_time=stamp)
        mapped = loop.counts["scans_mapped"]
        if mapped != self._mapped and getattr(loop, "has_map", True) and stamp * 1e-9 - self._t_map >= map_period_s:
            self._t_map, self._mapped = stamp * 1e-9, mapped
            g = loop.grid
            st = g.states()
            rgba = np.zeros(st.shape + (4,), np.uint8)
            rgba[st == 0] = (255, 255, 255, 200)
            rgba[st == 100] = (0, 0, 0, 255)
            u8 = PackedElementFieldNumericType.Uint8
            fields = [PackedElementField(name=n, offset=i, type=u8) for i, n in enumerate(("red", "green", "blue", "alpha"))]
            ox, oy = g.origin_xy_m
            self._grid.log(Grid(timestamp=ts, frame_id="odom", pose=Pose(position=Vector3(x=ox, y=oy, z=0.0), orientation=quat(0.0)),
                                column_count=st.shape[1], cell_size=Vector2(x=g.resolution_m, y=g.resolution_m),
                                row_stride=4 * st.shape[1], cell_stride=4, fields=fields, data=rgba.tobytes()), log_time=stamp)
        lms = loop.landmarks
        key = landmarks_key(lms)
        if key != self._lm_key:
            self._lm_key = key
            from .maps import class_colour_bgr

            spheres, texts = [], []
            for lm in lms:
                b, gr, r = class_colour_bgr(lm.label)
                x, y = (float(v) for v in lm.mean_xy_m)
                spheres.append(SpherePrimitive(pose=Pose(position=Vector3(x=x, y=y, z=0.15), orientation=quat(0.0)),
                                               size=Vector3(x=0.2, y=0.2, z=0.2), color=Color(r=r / 255, g=gr / 255, b=b / 255, a=1.0)))
                texts.append(TextPrimitive(pose=Pose(position=Vector3(x=x, y=y, z=0.45), orientation=quat(0.0)), billboard=True,
                                           font_size=14.0, scale_invariant=True, color=Color(r=1.0, g=1.0, b=1.0, a=1.0),
                                           text=f"{lm.label} ({lm.n})"))
            self._lms.log(SceneUpdate(entities=[SceneEntity(timestamp=ts, frame_id="odom", id="landmarks", spheres=spheres,
                                                            texts=texts)]), log_time=stamp)
        d = result.goal
        if d is not None and d.status == "new" and d.goal is not None:
            self._goal.log(PoseInFrame(timestamp=ts, frame_id="odom", pose=Pose(position=Vector3(x=d.goal.x_m, y=d.goal.y_m, z=0.0),
                                                                                 orientation=quat(d.goal.yaw_rad))), log_time=stamp)

    @staticmethod
    def _box(box: Any, s: float, ts: Any, colour: Any, Point2: Any, PointsAnnotation: Any, kind: Any) -> Any:
        x0, y0, x1, y1 = (float(v) * s for v in box)
        return PointsAnnotation(timestamp=ts, type=kind.LineLoop, thickness=2.0, outline_color=colour,
                                points=[Point2(x=x0, y=y0), Point2(x=x1, y=y0), Point2(x=x1, y=y1), Point2(x=x0, y=y1)])

    def close(self) -> None:
        if not self._closed:
            self._writer.close()
            self._closed = True

    def __enter__(self) -> "FoxgloveMcapWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
