"""`--rerun FILE.rrd`: write a short real run (a bottom-up pipeline, then a robot loop on the
simulated TurtleBot) and read the file back with Rerun's own reader (`rerun.chunk.RrdReader`)."""

from __future__ import annotations

import importlib
import math
import sys
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pytest

import cv2

import pyarrow as pa  # noqa: E402  (rerun-sdk's own dependency)
import rerun as rr  # noqa: E402  (the rerun extra is part of the test extra: make test installs it)
from rerun.chunk import RrdReader  # noqa: E402

from hybridfocus.io.maps import class_colour_bgr  # noqa: E402
from hybridfocus.io.rerun_rrd import RERUN_ENTITIES, ROBOT_ENTITIES, RerunWriter  # noqa: E402
from hybridfocus.navigate import GoalDecision  # noqa: E402
from hybridfocus.pipeline import build_bottom_up_pipeline  # noqa: E402
from hybridfocus.robot import RobotLoop  # noqa: E402
from hybridfocus.sim.mixed import MixedScene  # noqa: E402
from hybridfocus.sim.turtlebot import Lds01Model, TurtleBotSim  # noqa: E402
from hybridfocus.types import FocusPoint, PerplexityMap, Pose2D  # noqa: E402

T0_NS = 1_700_000_000 * 10**9  # the robot run is on a wall clock


def read_rrd(path):
    """Entity path (without the leading /) -> rows (dicts of column -> value), in the order logged;
    time columns as int64 nanoseconds. Also the recording's store entries."""
    reader = RrdReader(path)
    rows: dict[str, list[dict]] = {}
    for chunk in reader.stream():
        rb = chunk.to_record_batch()
        cols = {}
        for name in rb.schema.names:
            a = rb.column(name)
            if pa.types.is_timestamp(a.type) or pa.types.is_duration(a.type):
                a = a.cast(pa.int64())
            cols[name] = a.to_pylist()
        for i in range(rb.num_rows):
            rows.setdefault(chunk.entity_path.lstrip("/"), []).append({k: v[i] for k, v in cols.items()})
    for r in rows.values():
        r.sort(key=lambda row: (row.get("frame", -1), row.get("stream_time", -1)))
    return rows, reader.recordings()


@pytest.fixture(scope="module")
def bottom_up_run(tmp_path_factory):
    """12 frames of the mixed scene through a real bottom-up pipeline, as the CLI's runner writes them."""
    path = tmp_path_factory.mktemp("rerun") / "run.rrd"
    scene = MixedScene(n_frames=12, onset=4, seed=3)
    pipe = build_bottom_up_pipeline(n_topics=4, refine_samples=2000, warmup_s=0.2, random_state=0)
    steps, prev = [], None
    with RerunWriter(path, recording_id="run-1") as w:
        for f in scene:
            step = pipe.step(f.image, f.stamp_ns)
            shown = prev if (step.perplexity_frame is not None and step.perplexity_frame != f.index) else f.image
            w.write(f.index, shown, step)
            steps.append(step)
            prev = f.image
        assert w.n_frames == 12 and not path.exists()  # written beside, moved in place on close
    return path, steps, scene


def test_the_recording_holds_frames_heat_maps_focus_and_plots(bottom_up_run):
    path, steps, scene = bottom_up_run
    assert not path.with_name(path.name + ".part").exists()
    rows, recs = read_rrd(path)
    assert [(r.application_id, r.recording_id) for r in recs] == [("hybridfocus", "run-1")]
    for e in ("camera/image", "camera/heatmap", "camera/focus", "plots/novelty", "plots/score"):  # no detections, no decisions
        assert e in rows, (e, sorted(rows))
    assert "decision" not in rows
    # one JPEG a frame, on both timelines (and no others: no wall-clock log_time)
    img = rows["camera/image"]
    assert len(img) == len(steps) == 12
    assert {k for k in img[0] if k not in ("rerun.controls.RowId",) and ":" not in k} == {"frame", "stream_time"}
    assert [r["frame"] for r in img] == list(range(12))
    described = [s.perplexity.stamp_ns if s.perplexity is not None else s.stamp_ns for s in steps]
    assert [r["stream_time"] for r in img] == described
    jpg = cv2.imdecode(np.frombuffer(bytes(img[5]["EncodedImage:blob"][0]), np.uint8), cv2.IMREAD_COLOR)
    h, w = next(iter(scene)).image.shape[:2]
    assert jpg.shape == (h // 2, w // 2, 3) and img[5]["EncodedImage:media_type"] == ["image/jpeg"]
    # the score map, one pixel a cell, from frame 1 on
    heat = rows["camera/heatmap"]
    assert [r["frame"] for r in heat] == list(range(1, 12))
    fmt = heat[-1]["Image:format"][0]
    assert (fmt["height"], fmt["width"]) == steps[-1].perplexity.values.shape
    assert len(heat[-1]["Image:buffer"][0]) == fmt["height"] * fmt["width"] * 3
    # novelty where finite, the score every frame
    nov = {r["frame"]: r["Scalars:scalars"][0] for r in rows["plots/novelty"]}
    want = {i: s.novelty for i, s in enumerate(steps) if math.isfinite(s.novelty)}
    assert len(want) >= 5 and set(nov) == set(want)
    for i in want:
        assert nov[i] == pytest.approx(want[i], rel=1e-6)
    assert [r["Scalars:scalars"][0] for r in rows["plots/score"]] == pytest.approx([s.focus.score for s in steps], rel=1e-6)
    # the focus point and its box in the JPEG's pixels; an empty row on a frame without a focus
    focus = {r["frame"]: r for r in rows["camera/focus"]}
    with_focus = [i for i, s in enumerate(steps) if s.focus.has_focus]
    assert set(focus) == set(range(12))
    assert with_focus and len(with_focus) < 12
    i = with_focus[-1]
    np.testing.assert_allclose(focus[i]["Points2D:positions"][0], np.asarray(steps[i].focus.xy_px) * 0.5, rtol=1e-6)
    box = steps[i].focus.box_xyxy_px
    centre, half = focus[i]["Boxes2D:centers"][0], focus[i]["Boxes2D:half_sizes"][0]
    np.testing.assert_allclose([centre[0] - half[0], centre[1] - half[1], centre[0] + half[0], centre[1] + half[1]],
                               np.asarray(box) * 0.5, rtol=1e-6)
    for j in set(range(12)) - set(with_focus):
        assert focus[j]["Points2D:positions"] == [] and focus[j]["Boxes2D:centers"] == []
    assert "camera/detections" not in rows  # a bottom-up pipeline detects nothing


@dataclass(frozen=True)
class _Step:
    frame_index: int
    stamp_ns: int
    focus: FocusPoint
    perplexity: PerplexityMap | None
    perplexity_frame: int | None
    detections: object
    novelty: float = float("nan")
    decision: str | None = None


class _TruthPipeline:
    """At frame i it reports frame i-1's true boxes (the real pipeline's one-frame lag), with the
    first box's centre as the focus and a hybrid decision."""

    def __init__(self, truth: dict[int, object]) -> None:
        self.truth, self.prev, self.i = truth, None, 0

    def step(self, image, stamp_ns):
        prev, self.prev = self.prev, stamp_ns
        i, self.i = self.i, self.i + 1
        if prev is None:
            return _Step(i, stamp_ns, FocusPoint(None, 0.0, "none", stamp_ns), None, None, None)
        dets = self.truth[prev]
        focus = FocusPoint(None, 0.0, "none", prev)
        if len(dets):
            x0, y0, x1, y1 = (float(v) for v in dets.xyxy[0])
            focus = FocusPoint(np.array([(x0 + x1) / 2, (y0 + y1) / 2]), 1.0, "bottom_up", prev,
                               box_xyxy_px=np.array([x0, y0, x1, y1]))
        pm = PerplexityMap(np.full((3, 4), np.nan, np.float32), 32, prev)
        return _Step(i, stamp_ns, focus, pm, i - 1, dets, novelty=float(i), decision="novel_target")


@pytest.fixture(scope="module")
def robot_run(tmp_path_factory):
    """A TurtleBot turning on the spot among the cylinders for 2 s (camera 30 Hz, odometry 50 Hz,
    LiDAR 5 Hz), through a RobotLoop, written as the runner does (write, then write_robot)."""
    sim = TurtleBotSim(lidar=Lds01Model(noise_scale=0.0), render=False, random_state=0)

    def pose(t: int) -> Pose2D:
        return Pose2D(-0.55, 0.55, math.remainder(1.2 * t * 1e-9, 2 * math.pi))

    end = 2_000_000_000
    events = [(t, 0, "pose") for t in range(0, end, 20_000_000)] + [(t, 1, "scan") for t in range(70_000_000, end, 200_000_000)]
    truth = {}
    for t in range(0, end, 33_333_333):
        f = sim.frame(pose(t), T0_NS + t)
        keep = [k for k in range(len(f.truth)) if f.visible_fraction[k] > 0.9 and not f.truncated[k]]
        truth[T0_NS + t] = f.truth[np.array(keep, dtype=np.int64)]
        events.append((t, 2, "image"))
    events.sort()
    loop = RobotLoop(_TruthPipeline(truth), camera=sim.camera, mount=sim.mount, min_sightings=2)
    image = np.zeros((sim.camera.height_px, sim.camera.width_px, 3), np.uint8)
    path = tmp_path_factory.mktemp("rerun") / "robot.rrd"
    results, landmarks = [], []
    with RerunWriter(path, scale=1.0) as w:
        for t, _, kind in events:
            if kind == "pose":
                loop.add_pose(T0_NS + t, pose(t))
            elif kind == "scan":
                loop.add_scan(sim.frame(pose(t), T0_NS + t).scan)
            else:
                r = loop.step(image, T0_NS + t)
                w.write(r.frame_index, image, r.step)
                w.write_robot(r, loop)
                results.append(r)
                landmarks.append(tuple((lm.label, lm.n) for lm in loop.landmarks))
    return path, loop, results, landmarks


def test_the_robot_recording_holds_pose_map_landmarks_goals_and_detections(robot_run):
    path, loop, results, landmarks = robot_run
    rows, _ = read_rrd(path)
    for e in (*RERUN_ENTITIES, *ROBOT_ENTITIES):
        assert e in rows, (e, sorted(rows))
    # stamps on a wall clock: a timestamp timeline
    assert rows["world/robot"][0]["stream_time"] >= T0_NS
    # the robot at each placed frame's pose
    placed = [r for r in results if r.pose is not None]
    poses = rows["world/robot"]
    assert len(poses) == len(placed) > 10
    p, row = placed[-1].pose, poses[-1]
    np.testing.assert_allclose(row["Transform3D:translation"][0], [p.x_m, p.y_m, 0.0], atol=1e-6)
    np.testing.assert_allclose(row["Transform3D:quaternion"][0], [0, 0, math.sin(p.yaw_rad / 2), math.cos(p.yaw_rad / 2)], atol=1e-6)
    assert "Arrows3D:vectors" in rows["world/robot/heading"][0]
    # the grid: at most once a second of stream time, as a ROS-state GridMap at the grid's origin
    maps = rows["world/map"]
    assert 1 <= len(maps) <= 3
    ts = [m["stream_time"] for m in maps]
    assert all(b - a >= 1_000_000_000 for a, b in zip(ts, ts[1:]))
    fmt = maps[-1]["GridMap:format"][0]
    assert fmt["color_model"] is not None and fmt["width"] > 10 and fmt["height"] > 10
    cells = np.frombuffer(bytes(maps[-1]["GridMap:data"][0]), np.int8)
    assert set(np.unique(cells)) <= {-1, 0, 100} and (cells == 100).any() and (cells == 0).any()
    # landmarks: logged when (id, n) change; the last row is the loop's landmarks, labelled and coloured
    lms = rows["world/landmarks"]
    assert len(lms) == len({k for k in landmarks if k}) and loop.landmarks
    assert lms[-1]["Points3D:labels"] == [f"{lm.label} ({lm.n})" for lm in loop.landmarks]
    r, g, b = (np.array([class_colour_bgr(lm.label)[::-1] for lm in loop.landmarks], np.uint32).T)
    assert lms[-1]["Points3D:colors"] == list((r << 24) | (g << 16) | (b << 8) | 0xFF)
    np.testing.assert_allclose(np.array(lms[-1]["Points3D:positions"])[:, :2], [lm.mean_xy_m for lm in loop.landmarks], atol=1e-6)
    # each new goal once
    new = [r for r in results if r.goal is not None and r.goal.status == "new"]
    assert len(rows.get("world/goal", [])) == len(new)
    if new:
        np.testing.assert_allclose(rows["world/goal"][0]["Arrows3D:origins"][0][:2], [new[0].goal.goal.x_m, new[0].goal.goal.y_m],
                                   atol=1e-6)
    # detections as XYXY boxes with "label conf", in full-size pixels (scale=1)
    with_dets = [r for r in results if r.step.detections is not None and len(r.step.detections)]
    row = next(x for x in rows["camera/detections"] if x["frame"] == with_dets[-1].frame_index)
    d = with_dets[-1].step.detections
    assert row["Boxes2D:labels"] == [f"{lb} {c:.2f}" for lb, c in zip(d.labels, d.confidence)]
    c, hs = np.array(row["Boxes2D:centers"]), np.array(row["Boxes2D:half_sizes"])
    np.testing.assert_allclose(np.hstack([c - hs, c + hs]), d.xyxy, atol=1e-3)
    # the decision, and the all-NaN heat map black
    assert {x["TextLog:text"][0] for x in rows["decision"]} == {"novel_target"}
    assert set(rows["camera/heatmap"][-1]["Image:buffer"][0]) == {0}


class _Grid:
    def __init__(self, states):
        self._s, self.origin_xy_m, self.resolution_m = np.asarray(states, np.int8), (-1.0, 2.0), 0.05

    def states(self):
        return self._s


def _map_rows(path, monkeypatch=None):
    grid = _Grid([[-1, 0, 100], [0, 0, -1]])
    loop = SimpleNamespace(counts={"scans_mapped": 0}, grid=grid, landmarks=[])
    with RerunWriter(path) as w:
        for k, (t_s, mapped) in enumerate([(0.0, 0), (0.1, 1), (0.5, 2), (1.2, 3), (1.3, 3), (2.0, 3), (2.3, 4)]):
            loop.counts["scans_mapped"] = mapped
            goal = GoalDecision(Pose2D(1.0, 2.0, math.pi / 2), "new") if k == 4 else None
            w.write_robot(SimpleNamespace(frame_index=k, described_stamp_ns=int(t_s * 1e9), stamp_ns=0, pose=None, goal=goal), loop)
    return read_rrd(path)[0]


def test_the_map_is_logged_when_it_changed_at_most_once_per_period(tmp_path, monkeypatch):
    rows = _map_rows(tmp_path / "m.rrd")
    maps = rows["world/map"]
    assert [m["frame"] for m in maps] == [1, 3, 6]  # changed, and a second after the last one
    m = maps[0]
    assert bytes(m["GridMap:data"][0]) == np.array([[-1, 0, 100], [0, 0, -1]], np.int8).tobytes()
    assert (m["GridMap:format"][0]["width"], m["GridMap:format"][0]["height"]) == (3, 2)
    assert m["GridMap:cell_size"] == [pytest.approx(0.05)] and m["GridMap:translation"][0] == [-1.0, 2.0, 0.0]
    assert "world/landmarks" not in rows and "world/robot" not in rows
    goal = rows["world/goal"]
    assert [g["frame"] for g in goal] == [4]
    np.testing.assert_allclose(goal[0]["Arrows3D:vectors"][0], [0.0, 0.4, 0.0], atol=1e-6)
    # an SDK without GridMap: the map as an image, north up
    monkeypatch.delattr(rr, "GridMap")
    img = _map_rows(tmp_path / "old.rrd")["world/map"][0]
    fmt = img["Image:format"][0]
    px = np.frombuffer(bytes(img["Image:buffer"][0]), np.uint8).reshape(fmt["height"], fmt["width"], 4)
    assert px[1, 2, 3] == 255 and tuple(px[1, 2, :3]) == (0, 0, 0) and px[0, 2, 3] == 0  # occupied; unknown clear


def test_an_unused_writer_leaves_an_empty_valid_recording(tmp_path):
    path = tmp_path / "sub" / "empty.rrd"
    w = RerunWriter(path, application_id="hf_test")
    w.close()
    w.close()  # twice is fine
    assert path.exists() and not (tmp_path / "sub" / "empty.rrd.part").exists()
    rows, recs = read_rrd(path)
    assert [r.application_id for r in recs] == ["hf_test"]
    assert not [e for e in rows if not e.startswith("__")], sorted(rows)
    assert w.n_frames == 0


def test_two_writers_do_not_share_a_recording(tmp_path):
    step = SimpleNamespace(perplexity=None, stamp_ns=5, focus=FocusPoint(None, 0.0, "none", 5), detections=None)
    img = np.zeros((8, 8, 3), np.uint8)
    with RerunWriter(tmp_path / "a.rrd") as a, RerunWriter(tmp_path / "b.rrd") as b:
        a.write(0, img, step)
        a.write(1, img, step)
        b.write(0, img, step)
        b.write_pose(Pose2D(1.0, 2.0, math.pi), step)
    assert len(read_rrd(tmp_path / "a.rrd")[0]["camera/image"]) == 2
    rows = read_rrd(tmp_path / "b.rrd")[0]
    assert len(rows["camera/image"]) == 1 and "world/robot" not in read_rrd(tmp_path / "a.rrd")[0]
    pose = rows["world/robot"][0]
    assert (pose["frame"], pose["stream_time"]) == (0, 5)  # a duration timeline: stamps from 0
    np.testing.assert_allclose(pose["Transform3D:translation"][0], [1.0, 2.0, 0.0])
    np.testing.assert_allclose(pose["Transform3D:quaternion"][0], [0.0, 0.0, 1.0, 0.0], atol=1e-7)


def test_bad_scale_and_a_missing_sdk_are_refused(tmp_path, monkeypatch):
    with pytest.raises(ValueError, match="scale"):
        RerunWriter(tmp_path / "x.rrd", scale=0.0)
    monkeypatch.setitem(sys.modules, "rerun", None)
    import hybridfocus.io.rerun_rrd as mod

    importlib.reload(mod)  # importing the module does not need rerun
    with pytest.raises(ImportError, match=r"--rerun needs the Rerun SDK: pip install 'hybridfocus\[rerun\]'"):
        mod.RerunWriter(tmp_path / "x.rrd")
    assert not (tmp_path / "x.rrd.part").exists()


def test_run_and_sims_write_a_recording_with_rerun(tmp_path):
    """`--rerun` on `run`, `sim turtlebot` and `sim survey`: one camera image per frame, the robot's pose per frame."""
    from hybridfocus.cli import main
    from hybridfocus.io import write_video

    scene = MixedScene(n_frames=14, onset=5, seed=2)
    clip = tmp_path / "mixed.mp4"
    write_video(clip, (f.image for f in scene), fps=10)
    assert main(["run", str(clip), "--out", str(tmp_path / "run"), "--focus", "bottom-up", "--refine-samples", "2000",
                 "--topics", "4", "--warmup-s", "0.3", "--no-video", "--no-report", "--rerun", str(tmp_path / "run.rrd")]) == 0
    rows, _ = read_rrd(tmp_path / "run.rrd")
    assert len(rows["camera/image"]) == 14
    assert main(["sim", "turtlebot", "--out", str(tmp_path / "tb"), "--max-frames", "12", "--rerun", str(tmp_path / "tb.rrd")]) == 0
    rows, _ = read_rrd(tmp_path / "tb.rrd")
    assert len(rows["camera/image"]) == 12 and len(rows["world/robot"]) == 12 and rows["world/map"]
    assert main(["sim", "survey", "--out", str(tmp_path / "sv"), "--duration-s", "4", "--no-video",
                 "--rerun", str(tmp_path / "sv.rrd")]) == 0
    rows, _ = read_rrd(tmp_path / "sv.rrd")
    assert len(rows["camera/image"]) == 8 and len(rows["world/robot"]) >= 8
    # an unwritable recording is refused by its option before anything runs
    assert main(["run", str(clip), "--out", str(tmp_path / "bad"), "--no-video", "--rerun", "/proc/nope/x.rrd"]) == 2
