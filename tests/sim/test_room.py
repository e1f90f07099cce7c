"""The TurtleBot room in closed loop: the navigation machinery (goal -> planned path -> reach ->
look -> back to the tour) with a focus that knows where the new object is, then the whole loop
with the real bottom-up pipeline for a few seconds, and the CLI."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np
import pytest

from hybridfocus.cli import main
from hybridfocus.sim.room import NEW_OBJECT_SPOTS, PATROL_CORNERS, RoomRun, room_world
from hybridfocus.types import FocusPoint, PerplexityMap


@dataclass(frozen=True)
class _Step:
    frame_index: int
    focus: FocusPoint
    perplexity: PerplexityMap | None
    perplexity_frame: int | None
    detections: None = None


class _OracleFocus:
    """Stands in for the pipeline: at frame i the focus is on the new object as frame i-1 saw it
    (projected with the pinhole camera from the pose the run had then), none when out of view."""

    def __init__(self) -> None:
        self.run: RoomRun | None = None
        self.prev: tuple[int, object] | None = None
        self.i = 0

    def step(self, image, stamp_ns):
        run = self.run
        pose = run.robot.pose
        prev, self.prev = self.prev, (stamp_ns, pose)
        i, self.i = self.i, self.i + 1
        if prev is None:
            return _Step(i, FocusPoint(None, 0.0, "none", stamp_ns), None, None)
        stamp, p = prev
        cam = run.sim.camera_pose(p)
        k = run.sim.camera
        b = math.remainder(math.atan2(run.new.y_m - cam.y_m, run.new.x_m - cam.x_m) - cam.yaw_rad, 2 * math.pi)
        pm = PerplexityMap(np.zeros((15, 20), np.float32), 32, stamp)
        if abs(b) > math.radians(25) or math.hypot(run.new.x_m - cam.x_m, run.new.y_m - cam.y_m) > 3.4:
            return _Step(i, FocusPoint(None, 0.0, "none", stamp), pm, i - 1)
        x = k.cx_px - k.fx_px * math.tan(b)
        box = np.array([x - 20, 200, x + 20, 300], np.float64)
        return _Step(i, FocusPoint(np.array([x, 250.0]), 9.0, "bottom_up", stamp, box_xyxy_px=box), pm, i - 1)


def test_spots_are_off_the_tour_and_clear_of_the_other_objects():
    w = room_world(None)
    def to_segment(p, a, b):
        t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
        return float(np.hypot(*(p - (a + t * (b - a)))))

    for x, y in NEW_OBJECT_SPOTS:
        d = min(to_segment(np.array([x, y]), PATROL_CORNERS[j], PATROL_CORNERS[(j + 1) % 4]) for j in range(4))
        assert d - 0.22 >= 0.5 + 0.15 + 0.1, (x, y, d)  # the patrol never comes within reach by chance
        gaps = np.hypot(w.circles[:, 0] - x, w.circles[:, 1] - y) - w.circles[:, 2] - 0.22
        assert gaps.min() > 0.3, (x, y)


@pytest.mark.parametrize("seed", [0, 4])
def test_a_goal_on_the_new_object_takes_the_robot_there_around_the_pillars_and_back(seed):
    oracle = _OracleFocus()
    run = RoomRun("curious", oracle, seed=seed, duration_s=100.0)
    oracle.run = run
    modes, poses = [], []
    for s in run.run():
        modes.append(s.mode)
        poses.append((s.pose.x_m, s.pose.y_m))
    m = run.metrics.to_dict(run.standoff_m, run.reach_slack_m)
    assert m["reached_new_object"] and m["goals_at_new_object"] >= 1, m
    assert m["refused_moves"] == 0  # the planned paths never touch a pillar, an object or a wall
    xy = np.array(poses)
    c = run.world.circles
    gap = np.hypot(xy[:, None, 0] - c[None, :, 0], xy[:, None, 1] - c[None, :, 1]) - c[None, :, 2]
    assert gap.min() >= run.robot_radius_m - 1e-9
    assert "dwell" in modes and modes.index("dwell") < len(modes) - 1
    after = modes[modes.index("dwell"):]
    assert "patrol" in after  # back to the tour after the look
    assert m["curious_landmark_at_new_object"], m  # the semantic map records it


def test_without_curiosity_the_patrol_does_not_reach_it():
    oracle = _OracleFocus()
    run = RoomRun("patrol", oracle, seed=0, duration_s=40.0)
    oracle.run = run
    modes = [s.mode for s in run.run()]
    m = run.metrics.to_dict(run.standoff_m, run.reach_slack_m)
    assert not m["reached_new_object"] and m["goals_given"] == 0 and m["closest_to_new_object_m"] > 0.65
    assert "look" in modes  # the look around at the first corner


def test_cli_sim_room_with_the_real_pipeline_writes_metrics_and_map(tmp_path):
    out = tmp_path / "room"
    assert main(["sim", "room", "--out", str(out), "--duration-s", "6", "--focus", "bottom-up", "--no-video"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "complete" and m["frames"] == 30 and m["refused_moves"] == 0
    assert m["new_object_xy_m"] == list(NEW_OBJECT_SPOTS[0])
    assert (out / "map.png").stat().st_size > 1000 and (out / "map.yaml").exists()
    assert main(["sim", "room", "--out", str(out), "--new-object", "9,9"]) == 2
    assert main(["sim", "room", "--out", str(out), "--new-object", "one"]) == 2


@pytest.mark.parametrize("spot, match", [((0.55, -1.75), "on the robot's start"), ((0.7, -1.7), "on the robot's start"),
                                         ((0.0, 0.1), "inside 'cylinder_4'")])
def test_a_new_object_on_the_start_or_in_another_object_is_refused(spot, match):
    from hybridfocus.sim.room import NewObjectPlacementError

    with pytest.raises(NewObjectPlacementError, match=match):  # a ValueError, told apart by its type
        RoomRun("patrol", _OracleFocus(), new_xy_m=spot, duration_s=1.0)
    RoomRun("patrol", _OracleFocus(), new_xy_m=(1.1, -1.75), duration_s=1.0)  # clear of both


def test_cli_sim_room_refuses_a_run_shorter_than_a_frame_and_a_spot_on_the_start(tmp_path, caplog):
    out = tmp_path / "room"
    assert main(["sim", "room", "--out", str(out), "--duration-s", "0.05", "--no-video"]) == 2
    assert "shorter than one frame" in caplog.text and "occupancy map is empty" not in caplog.text
    assert main(["sim", "room", "--out", str(out), "--new-object", "0.55,-1.75", "--no-video"]) == 2
    assert "robot's start" in caplog.text and "--new-object 0.55,-1.75: new_xy_m" in caplog.text
