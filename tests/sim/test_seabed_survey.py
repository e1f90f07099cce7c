"""The seabed world, the downward camera, the vehicle, the metrics, and a short closed loop."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hybridfocus.cli import main
from hybridfocus.sim.seabed import TERRAIN_CLASSES, DownwardView, SeabedConfig, SeabedWorld, Unicycle
from hybridfocus.sim.survey import mutual_information_bits, peak_over_far_cells
from hybridfocus.types import Pose2D


@pytest.fixture(scope="module")
def world():
    return SeabedWorld(SeabedConfig(area_m=(8.0, 6.0), n_static=2, n_crabs=2, crab_speed_m_s=0.1), random_state=3)


def test_world_terrain_and_objects(world):
    assert world.terrain.shape == (60, 80) and set(np.unique(world.terrain)) <= set(range(len(TERRAIN_CLASSES)))
    assert world.image.shape == (600, 800, 3) and world.image.dtype == np.uint8
    assert world.terrain_at(np.array([[-1.0, 1.0], [1.0, 1.0]]))[0] == -1
    crab = next(o for o in world.objects if o.kind == "crab")
    p0, p1 = crab.position(crab.start_s), crab.position(crab.start_s + 10.0)
    assert np.hypot(*(p1 - p0)) == pytest.approx(1.0)  # 0.1 m/s for 10 s
    assert crab.position(crab.end_s + 1.0) is None


def test_camera_pixels_and_seabed_round_trip(world):
    v = DownwardView((160, 120), 60.0, 2.0)
    assert v.footprint_m[0] == pytest.approx(2 * 2.0 * math.tan(math.radians(30)))
    pose = Pose2D(3.0, 2.0, 0.8)
    px = np.array([[10.0, 20.0], [80.0, 60.0], [150.0, 100.0]])
    np.testing.assert_allclose(v.seabed_to_pixel(v.pixel_to_seabed(px, pose), pose), px, atol=1e-9)
    np.testing.assert_allclose(v.pixel_to_seabed(np.array([80.0, 60.0]), pose), [3.0, 2.0])
    assert v.in_view(np.array([3.0, 2.0]), pose) and not v.in_view(np.array([7.0, 5.5]), pose)


def test_rendered_object_is_where_the_camera_model_says(world):
    v = DownwardView((160, 120), 60.0, 2.0)
    obj = next(o for o in world.objects if o.kind != "crab")
    xy = np.array(obj.start_xy_m)
    for yaw in (0.0, 1.0, -2.0):
        pose = Pose2D(xy[0] + 0.3, xy[1] - 0.2, yaw)
        with_obj = v.render(world, pose, 0.0).astype(int)
        saved, world.objects = world.objects, [o for o in world.objects if o is not obj]
        try:
            without = v.render(world, pose, 0.0).astype(int)
        finally:
            world.objects = saved
        diff = np.abs(with_obj - without).sum(axis=2) > 30
        yy, xx = np.nonzero(diff)
        q = v.seabed_to_pixel(xy, pose)
        assert diff.any() and abs(xx.mean() - q[0]) < 4 and abs(yy.mean() - q[1]) < 4


def test_unicycle_limits():
    u = Unicycle(Pose2D(0, 0, 0), max_speed_m_s=0.5, max_turn_rad_s=0.5)
    p = u.step(np.array([10.0, 0.0]), 1.0)
    assert p.x_m == pytest.approx(0.5) and u.path_length_m == pytest.approx(0.5)
    q = u.step(np.array([p.x_m, 10.0]), 1.0)  # a target to the left: turn at most 0.5 rad in a second
    assert q.yaw_rad == pytest.approx(0.5)
    assert u.step(None, 1.0) == q  # hover
    b = Unicycle(Pose2D(0.9, 0.5, 0), max_speed_m_s=1.0, bounds_m=(0, 0, 1, 1))
    assert b.step(np.array([5.0, 0.5]), 1.0).x_m == 1.0  # kept inside the area


def test_mutual_information_on_planted_labels():
    rng = np.random.default_rng(0)
    truth = rng.integers(0, 4, 20000)
    same = np.zeros((4, 4))
    np.add.at(same, (truth, truth), 1)
    h = -sum(p * math.log2(p) for p in np.bincount(truth) / truth.size)
    assert mutual_information_bits(same) == pytest.approx(h)  # identical labels: the truth's entropy
    perm = np.zeros((6, 4))
    np.add.at(perm, ((truth + 2) % 4, truth), 1)  # renamed labels carry the same information
    assert mutual_information_bits(perm) == pytest.approx(h)
    indep = np.zeros((6, 4))
    np.add.at(indep, (rng.integers(0, 6, truth.size), truth), 1)
    assert mutual_information_bits(indep) < 0.01
    assert mutual_information_bits(np.zeros((3, 3))) == 0.0


def test_peak_over_far_cells():
    z = np.zeros((5, 6))
    z[2, 3] = 9.0
    z[2, 4] = 8.0  # next to the peak: part of it
    z[0, 0] = 3.0
    assert peak_over_far_cells(z) == pytest.approx(6.0)
    z[4, 0] = 8.5  # another rise far away: the peak no longer stands alone
    assert peak_over_far_cells(z) == pytest.approx(0.5)
    assert peak_over_far_cells(np.full((2, 2), np.nan)) == -math.inf


def test_short_closed_loop_run_writes_its_outputs(tmp_path):
    out = tmp_path / "survey"
    assert main(["sim", "survey", "--policy", "curious", "--out", str(out), "--duration-s", "40", "--seed", "1"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    for k in ("novel_in_view_s", "novel_observed_fraction", "area_covered_m2", "path_length_m", "terrain_mutual_information"):
        assert k in m and m[k] >= 0
    assert m["frames"] == 80 and m["status"] == "complete" and 0 < m["path_length_m"] <= 0.4 * 40 + 1e-6
    assert 0 < m["terrain_mutual_information"] <= m["terrain_entropy_bits"] + 1e-9
    assert (out / "trajectory.png").stat().st_size > 1000 and (out / "overlay.mp4").stat().st_size > 1000
    # --mcap: the frames and the vehicle's pose for Foxglove
    from mcap.reader import make_reader

    mc = tmp_path / "s.mcap"
    assert main(["sim", "survey", "--policy", "lawnmower", "--out", str(tmp_path / "mc"), "--duration-s", "10", "--no-video",
                 "--mcap", str(mc)]) == 0
    with open(mc, "rb") as fh:
        summ = make_reader(fh).get_summary()
    by_topic = {summ.channels[k].topic: v for k, v in summ.statistics.channel_message_counts.items()}
    assert by_topic["/camera/image"] == 20 and by_topic["/tf"] == 20
    again = tmp_path / "again"
    assert main(["sim", "survey", "--policy", "curious", "--out", str(again), "--duration-s", "40", "--seed", "1", "--no-video"]) == 0
    m2 = json.loads((again / "metrics.json").read_text())
    assert {k: v for k, v in m2.items() if k != "wall_s"} == {k: v for k, v in m.items() if k != "wall_s"}  # deterministic
