"""``--rerun FILE.rrd``: the run as a Rerun recording (L3, rerun-sdk), the counterpart of
:mod:`hybridfocus.io.foxglove_mcap`.

Per frame, on two timelines: ``frame`` (the frame index given to :meth:`RerunWriter.write`) and
``stream_time``, the time of the frame the analysis describes (the previous one, see
docs/running.md), as the MCAP writer stamps its messages. Stamps on a wall clock (from 2001 on)
make ``stream_time`` a timestamp timeline, smaller ones (a video's time from its start) a
duration timeline; the first stamp decides for the whole file.

======================== ====================== ==============================================
entity                   archetype              content
======================== ====================== ==============================================
``camera/image``         ``EncodedImage``       the described frame, JPEG (scaled by ``scale``)
``camera/heatmap``       ``Image`` (RGB)        the score map, one pixel a cell (magma, NaN black)
``camera/focus``         ``Points2D``,          the focus point and its region box (image
                         ``Boxes2D``            pixels of the JPEG); an empty row without one
``camera/detections``    ``Boxes2D``            the detections, labelled ``"label conf"``; an
                                                empty row on a hybrid step without any
``plots/novelty``        ``Scalars``            the described frame's novelty (NaN: not logged)
``plots/score``          ``Scalars``            the focus score
``decision``             ``TextLog``            the hybrid decision, when there is one
======================== ====================== ==============================================

A robot run (:meth:`RerunWriter.write_robot`, a :class:`~hybridfocus.robot.RobotLoop`) and a
simulator (:meth:`RerunWriter.write_pose`) add, in the odometry frame ``world``:

======================== ====================== ==============================================
``world/robot``          ``Transform3D``        base_link at the described frame's pose (with a
                                                static heading arrow, ``world/robot/heading``)
``world/map``            ``GridMap``            the occupancy grid (ROS states, ``RvizMap``
                                                colours), once a second of stream time while
                                                it changes (an ``Image`` in SDKs before GridMap)
``world/landmarks``      ``Points3D``           confirmed landmarks, labelled ``"class (n)"``
                                                in class colours, when they change
``world/goal``           ``Arrows3D``           each new navigation goal, along its heading
======================== ====================== ==============================================

The file is written to ``FILE.rrd.part`` by a private :class:`rerun.RecordingStream` (not the
global one, so writers do not interfere) and renamed on :meth:`RerunWriter.close`. Nothing is
sent anywhere: no viewer is spawned or connected. Rerun's usage analytics live in its viewer
and CLI (``rerun FILE.rrd`` reports to Rerun unless ``rerun analytics disable`` was run); the
SDK that writes a file opens no socket and writes no analytics data (checked with strace on
rerun-sdk 0.46.1), and there is no environment variable that turns the analytics off (``CI``
does as a side effect), so the writer sets none.
"""

from __future__ import annotations

import logging
import math
import os
import uuid
from pathlib import Path
from typing import Any

import numpy as np

from ..mapping.landmarks import landmarks_key
from ..viz.overlay import score_map_rgb

__all__ = ["RerunWriter", "RERUN_ENTITIES", "ROBOT_ENTITIES"]

log = logging.getLogger(__name__)

RERUN_ENTITIES = ("camera/image", "camera/heatmap", "camera/focus", "camera/detections", "plots/novelty", "plots/score",
                  "decision")
ROBOT_ENTITIES = ("world/robot", "world/map", "world/landmarks", "world/goal")

_WALL_CLOCK_NS = 10**18  # 2001-09-09: stamps from here on are Unix time
_YELLOW, _BLUE = (255, 217, 0), (77, 153, 255)


def _rerun() -> Any:
    try:
        import rerun
    except ImportError as exc:
        raise ImportError("--rerun needs the Rerun SDK: pip install 'hybridfocus[rerun]'") from exc
    return rerun


def _boxes(rr: Any, xyxy: np.ndarray, colour: tuple[int, int, int], labels: list[str] | None, lengths: list[int]) -> Any:
    """Boxes2D columns (centre + half size) of stacked XYXY boxes, partitioned into rows."""
    b = np.asarray(xyxy, np.float64).reshape(-1, 4)
    kw = {} if labels is None else {"labels": labels}
    return rr.Boxes2D.columns(centers=(b[:, :2] + b[:, 2:]) / 2, half_sizes=(b[:, 2:] - b[:, :2]) / 2,
                              colors=[colour] * len(b), **kw).partition(lengths)


def _columns(rr: Any, entity: str, values: list[Any]) -> list[Any]:
    """The component columns of one entity's batched rows (see :meth:`RerunWriter.write`)."""
    if entity == "camera/image":
        return list(rr.EncodedImage.columns(blob=values, media_type=["image/jpeg"] * len(values)))
    if entity == "camera/heatmap":
        fmts = [rr.components.ImageFormat(width=v.shape[1], height=v.shape[0], color_model="RGB", channel_datatype="U8")
                for v in values]
        return list(rr.Image.columns(buffer=[np.ascontiguousarray(v).tobytes() for v in values], format=fmts))
    if entity == "camera/focus":
        pts = [v[0] for v in values if v[0] is not None]
        boxes = [v[1] for v in values if v[1] is not None]
        p = rr.Points2D.columns(positions=np.asarray(pts, np.float64).reshape(-1, 2), radii=[6.0] * len(pts),
                                colors=[_YELLOW] * len(pts)).partition([int(v[0] is not None) for v in values])
        return [*p, *_boxes(rr, np.asarray(boxes).reshape(-1, 4), _YELLOW, None, [int(v[1] is not None) for v in values])]
    if entity == "camera/detections":
        xyxy = np.concatenate([v[0] for v in values]) if values else np.zeros((0, 4))
        labels = [t for v in values for t in v[1]]
        return list(_boxes(rr, xyxy, _BLUE, labels, [len(v[1]) for v in values]))
    if entity in ("plots/novelty", "plots/score"):
        return list(rr.Scalars.columns(scalars=np.asarray(values, np.float64)))
    if entity == "decision":
        return list(rr.TextLog.columns(text=values, level=["INFO"] * len(values)))
    if entity == "world/robot":
        v = np.asarray(values, np.float64).reshape(-1, 3)
        q = np.stack([np.zeros(len(v)), np.zeros(len(v)), np.sin(v[:, 2] / 2), np.cos(v[:, 2] / 2)], axis=1)
        return list(rr.Transform3D.columns(translation=np.stack([v[:, 0], v[:, 1], np.zeros(len(v))], axis=1), quaternion=q))
    raise KeyError(entity)


class RerunWriter:
    """Write a run's frames, score maps, focus, detections and robot state to a Rerun ``.rrd`` file.

    Parameters
    ----------
    path : str or Path
        The ``.rrd`` file (overwritten on :meth:`close`).
    scale : float
        Size of the camera JPEG relative to the frame, in (0, 1] (default 0.5).
    jpeg_quality : int
        JPEG quality (default 80).
    application_id : str
        The recording's application id (the viewer groups recordings by it).
    recording_id : str, optional
        The recording id (default: a new random UUID).
    batch_frames : int
        The per-frame entities (camera, plots, decision, the robot's pose) are sent as columns
        every this many frames (``send_columns``: one SDK call per entity and batch instead of
        one per entity and frame, about a seventh of the cost) and at :meth:`close`; a crash
        loses at most this many frames of the recording. 1: every frame at once.
    """

    def __init__(self, path: str | os.PathLike, scale: float = 0.5, jpeg_quality: int = 80,
                 application_id: str = "hybridfocus", recording_id: str | None = None, batch_frames: int = 10) -> None:
        if not (0 < float(scale) <= 1):
            raise ValueError(f"scale must be in (0, 1], got {scale}")
        if int(batch_frames) != batch_frames or batch_frames < 1:
            raise ValueError(f"batch_frames must be an integer >= 1, got {batch_frames}")
        self.batch_frames = int(batch_frames)
        rr = _rerun()
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._part = self.path.with_name(self.path.name + ".part")
        self.scale = float(scale)
        self.jpeg_quality = int(jpeg_quality)
        self.recording_id = str(recording_id) if recording_id is not None else str(uuid.uuid4())
        self._rec = rr.RecordingStream(application_id, recording_id=self.recording_id)
        for name in ("set_log_time_enabled", "set_log_tick_enabled"):  # only the run's own timelines
            if hasattr(self._rec, name):
                getattr(self._rec, name)(False)
        self._rec.save(str(self._part))
        self.n_frames = 0
        self._closed = False
        self._wall_clock: bool | None = None
        self._frame: int | None = None
        self._t_map_ns: int | None = None
        self._mapped, self._lm_key, self._robot_shown = 0, (), False
        self._stamp_ns = 0
        # rows waiting to be sent, per entity: (frame, stamp_ns, value)
        self._rows: dict[str, list[tuple[int, int, Any]]] = {}

    # ---- time
    def _set_time(self, frame_index: int | None, stamp_ns: int) -> None:
        """Both timelines for what follows (``frame_index`` None: keep the last frame's)."""
        if frame_index is not None:
            self._frame = int(frame_index)
        self._stamp_ns = int(stamp_ns)
        if self._frame is not None:
            self._rec.set_time("frame", sequence=self._frame)
        if self._wall_clock is None:
            self._wall_clock = stamp_ns >= _WALL_CLOCK_NS
        if self._wall_clock:
            self._rec.set_time("stream_time", timestamp=np.datetime64(int(stamp_ns), "ns"))
        else:
            self._rec.set_time("stream_time", duration=np.timedelta64(int(stamp_ns), "ns"))

    @staticmethod
    def _stamp(step: Any) -> int:
        return int(step.perplexity.stamp_ns) if step.perplexity is not None else int(step.stamp_ns)

    # ---- camera
    def write(self, frame_index: int, image_bgr: np.ndarray, step: Any, frame_id: str = "camera") -> None:
        """One step: the described image and the pipeline's result for it.

        Parameters
        ----------
        frame_index : int
            The ``frame`` timeline's value (the source's frame index).
        image_bgr : ndarray, shape (H, W, 3), uint8
            The frame the step describes, BGR.
        step : StepResult
            The pipeline's result (``focus``, ``perplexity``, and ``detections``, ``novelty``,
            ``decision`` where it has them).
        frame_id : str
            Accepted for the MCAP writer's interface; the entities are ``camera/...``.
        """
        import cv2

        self._set_time(frame_index, self._stamp(step))
        s = self.scale
        img = image_bgr if s == 1.0 else cv2.resize(image_bgr, None, fx=s, fy=s, interpolation=cv2.INTER_AREA)
        ok, jpg = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
        if not ok:
            raise ValueError(f"could not encode frame {frame_index} as JPEG")
        self._add("camera/image", jpg.tobytes())
        if step.perplexity is not None:
            self._add("camera/heatmap", score_map_rgb(step.perplexity.values))
        f = step.focus
        if f.has_focus:
            box = None if f.box_xyxy_px is None else np.asarray(f.box_xyxy_px, np.float64).reshape(4) * s
            self._add("camera/focus", (np.asarray(f.xy_px, np.float64).reshape(2) * s, box))
        else:
            self._add("camera/focus", (None, None))  # an empty row: nothing shown from this frame on
        if hasattr(step, "detections"):  # a hybrid step: boxes, or none this frame
            dets = step.detections
            if dets is not None and len(dets.xyxy):
                self._add("camera/detections", (np.asarray(dets.xyxy, np.float64) * s,
                                                [f"{label} {conf:.2f}" for label, conf in zip(dets.labels, dets.confidence)]))
            else:
                self._add("camera/detections", (np.zeros((0, 4)), []))
        novelty = float(getattr(step, "novelty", math.nan))
        if math.isfinite(novelty):
            self._add("plots/novelty", novelty)
        self._add("plots/score", float(f.score))
        decision = getattr(step, "decision", None)
        if isinstance(decision, str):
            self._add("decision", decision)
        self.n_frames += 1
        if self.n_frames % self.batch_frames == 0:
            self.flush()

    # ---- batches
    def _add(self, entity: str, value: Any) -> None:
        self._rows.setdefault(entity, []).append((self._frame if self._frame is not None else 0, self._stamp_ns, value))

    def flush(self) -> None:
        """Send the rows waiting in the batch (one ``send_columns`` per entity)."""
        if not self._rows:
            return
        rr = _rerun()
        rows, self._rows = self._rows, {}
        for entity, got in rows.items():
            frames = np.array([r[0] for r in got], np.int64)
            stamps = np.array([r[1] for r in got], np.int64)
            when = ({"timestamp": stamps.astype("datetime64[ns]")} if self._wall_clock else {"duration": stamps.astype("timedelta64[ns]")})
            index = [rr.TimeColumn("frame", sequence=frames), rr.TimeColumn("stream_time", **when)]
            self._rec.send_columns(entity, index, _columns(rr, entity, [r[2] for r in got]))

    # ---- robot
    def _pose(self, pose: Any) -> None:
        rr = _rerun()
        if not self._robot_shown:
            self._robot_shown = True
            self._rec.log("world/robot/heading", rr.Arrows3D(vectors=[[0.3, 0.0, 0.0]], colors=[_YELLOW]), static=True)
        self._add("world/robot", (float(pose.x_m), float(pose.y_m), float(pose.yaw_rad)))

    def write_pose(self, pose: Any, step: Any, parent: str = "map", child: str = "base_link") -> None:
        """The vehicle's pose at the described frame (``world/robot``), for a simulator.

        ``parent`` and ``child`` are accepted for the MCAP writer's interface: Rerun places the
        pose by its entity path (``world`` -> ``world/robot``).
        """
        self._set_time(None, self._stamp(step))
        self._pose(pose)

    def write_robot(self, result: Any, loop: Any, map_period_s: float = 1.0) -> None:
        """A robot loop's step (:class:`~hybridfocus.robot.LoopResult`): pose, grid, landmarks, goal.

        Parameters
        ----------
        result : LoopResult
            The step. It goes on the ``frame`` of the last :meth:`write` (the runner writes the
            camera first, with the source's frame index); without one, on ``result.frame_index``.
        loop : RobotLoop
            The loop, for its grid, its landmarks and ``counts["scans_mapped"]``.
        map_period_s : float
            The grid is logged at most once per this much stream time, and only when scans were
            mapped since the last time.
        """
        rr = _rerun()
        stamp = int(result.described_stamp_ns if result.described_stamp_ns is not None else result.stamp_ns)
        self._set_time(None if self.n_frames else getattr(result, "frame_index", None), stamp)
        if result.pose is not None:
            self._pose(result.pose)
        mapped = loop.counts["scans_mapped"]
        if mapped != self._mapped and getattr(loop, "has_map", True) and (
                self._t_map_ns is None or stamp - self._t_map_ns >= round(map_period_s * 1e9)):
            self._t_map_ns, self._mapped = stamp, mapped  # integer ns: exact on a wall clock too
            self._grid(rr, loop.grid)
        lms = loop.landmarks
        key = landmarks_key(lms)
        if key != self._lm_key:
            self._lm_key = key
            from .maps import class_colour_bgr

            if lms:
                xyz = [[float(lm.mean_xy_m[0]), float(lm.mean_xy_m[1]), 0.15] for lm in lms]
                self._rec.log("world/landmarks", rr.Points3D(
                    xyz, radii=0.1, colors=[class_colour_bgr(lm.label)[::-1] for lm in lms],
                    labels=[f"{lm.label} ({lm.n})" for lm in lms]))
            else:
                self._rec.log("world/landmarks", rr.Clear(recursive=False))
        d = getattr(result, "goal", None)
        if d is not None and d.status == "new" and d.goal is not None:
            g = d.goal
            self._rec.log("world/goal", rr.Arrows3D(origins=[[float(g.x_m), float(g.y_m), 0.0]],
                                                    vectors=[[0.4 * math.cos(g.yaw_rad), 0.4 * math.sin(g.yaw_rad), 0.0]],
                                                    colors=[(0, 200, 80)], labels=["goal"]))

    def _grid(self, rr: Any, grid: Any) -> None:
        """The occupancy grid at ``world/map``: row 0 at the origin's y, as in ROS."""
        st = np.ascontiguousarray(grid.states(), dtype=np.int8)  # -1 unknown (255 as u8), 0 free, 100 occupied
        h, w = st.shape
        ox, oy = grid.origin_xy_m
        if hasattr(rr, "GridMap"):
            fmt = rr.components.ImageFormat(width=w, height=h, color_model="L", channel_datatype="U8")
            self._rec.log("world/map", rr.GridMap(data=st.view(np.uint8).tobytes(), format=fmt, cell_size=float(grid.resolution_m),
                                                  translation=[float(ox), float(oy), 0.0], colormap=rr.components.Colormap.RvizMap))
        else:  # an SDK before GridMap: the map as an image (north up), for a 2D view
            rgba = np.zeros((h, w, 4), np.uint8)
            rgba[st == 0] = (255, 255, 255, 200)
            rgba[st == 100] = (0, 0, 0, 255)
            self._rec.log("world/map", rr.Image(rgba[::-1].copy(), color_model="RGBA"))

    # ---- file
    def close(self) -> None:
        """Flush, finish the file (its footer) and move it into place; a second call does nothing."""
        if self._closed:
            return
        self._closed = True
        self.flush()
        self._rec.flush()
        self._rec.disconnect()
        os.replace(self._part, self.path)
        log.debug("rerun: %d frames in %s", self.n_frames, self.path)

    def __enter__(self) -> "RerunWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
