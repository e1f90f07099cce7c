"""Simulated TurtleBot3 world: LDS-01 LiDAR, rendered camera, drives, end-to-end semantic map."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hybridfocus.cli import main
from hybridfocus.mapping import SemanticMapper
from hybridfocus.sim import (
    RPI_CAMERA,
    Lds01Model,
    SimObject,
    TurtleBotSim,
    TurtleBotWorld,
    default_drive,
    default_world,
    evaluate_landmarks,
    scripted_drive,
    simulate_scan,
)
from hybridfocus.mapping import SensorMount
from hybridfocus.types import Pose2D


def test_default_world_matches_the_thesis_room():
    w = default_world()
    cyl = [o for o in w.objects if o.label == "cylinder"]
    assert len(cyl) == 9
    xy = sorted((round(o.x_m, 2), round(o.y_m, 2)) for o in cyl)
    assert xy == sorted((1.1 * i, 1.1 * j) for i in (-1, 0, 1) for j in (-1, 0, 1))
    assert {"person", "cat", "cup", "motorcycle"} <= set(w.labels)
    assert RPI_CAMERA.width_px == 640 and RPI_CAMERA.hfov_deg == pytest.approx(62.2)


def test_lds01_geometry_limits_and_noise():
    model = Lds01Model()
    world = TurtleBotWorld((SimObject("near", "cylinder", 0.4, 0.0, 0.1, 0.5),), np.array([[-1.0, -5, -1.0, 5]]))
    mount = SensorMount()
    rng = np.random.default_rng(0)
    scans = [simulate_scan(world, Pose2D(0, 0, 0), mount=mount, model=model, rng=rng) for _ in range(400)]
    s = scans[0]
    assert s.ranges_m.shape == (360,) and s.angle_increment_rad == pytest.approx(math.radians(1))
    assert (s.range_min_m, s.range_max_m) == (0.12, 3.5)
    r = np.stack([x.ranges_m for x in scans]).astype(float)
    # beam 0 hits the cylinder at 0.3 m: +-10 mm; beam 180 the wall at 1 m: +-3.5 %
    assert r[:, 0].mean() == pytest.approx(0.3, abs=0.003) and r[:, 0].std() == pytest.approx(0.010, rel=0.15)
    assert r[:, 180].mean() == pytest.approx(1.0, abs=0.01) and r[:, 180].std() == pytest.approx(0.035, rel=0.15)
    # no echo (open side, or beyond 3.5 m) reads 0, as the LDS driver publishes it
    assert np.all(r[:, 90] == 0.0)
    exact = simulate_scan(world, Pose2D(0, 0, 0), mount=mount, model=Lds01Model(noise_scale=0))
    assert exact.ranges_m[0] == pytest.approx(0.3, abs=1e-6)


def test_scripted_drive():
    poses, stamps = scripted_drive([(0, 0), (1, 0), (1, 1)], dt_s=0.1, speed_mps=0.5, spin_at=(1,))
    assert np.all(np.diff(stamps) > 0)
    assert (poses[-1].x_m, poses[-1].y_m) == pytest.approx((1.0, 1.0))
    yaws = np.unwrap([p.yaw_rad for p in poses])
    assert yaws.max() - yaws.min() > 2 * math.pi  # the spin at waypoint 1
    steps = [math.hypot(b.x_m - a.x_m, b.y_m - a.y_m) for a, b in zip(poses, poses[1:])]
    assert max(steps) <= 0.05 + 1e-9
    with pytest.raises(ValueError, match="speed_mps"):
        scripted_drive([(0, 0), (1, 0)], speed_mps=0)


def test_rendered_frame_and_ground_truth_boxes():
    sim = TurtleBotSim(random_state=0)
    f = sim.frame(Pose2D(1.75, 1.75, math.pi), 0)  # looking west along the top row of cylinders
    assert f.image.shape == (480, 640, 3) and f.image.dtype == np.uint8
    assert len(f.truth) >= 2 and set(f.truth.labels) <= set(sim.class_names)
    for box, oi, vis in zip(f.truth.xyxy, f.object_index, f.visible_fraction):
        assert 0 <= box[0] < box[2] <= 640 and 0 <= box[1] < box[3] <= 480
        assert 0 < vis <= 1.0 + 1e-9
        o = sim.world.objects[oi]
        if not f.truncated[list(f.object_index).index(oi)] and vis > 0.99:
            # the box's column span is the cylinder's silhouette seen from the camera
            cam = sim.camera_pose(f.pose)
            d = math.hypot(o.x_m - cam.x_m, o.y_m - cam.y_m)
            b = math.atan2(o.y_m - cam.y_m, o.x_m - cam.x_m) - cam.yaw_rad
            hw = math.asin(o.radius_m / d)
            k = sim.camera
            x0 = k.cx_px - k.fx_px * math.tan(b + hw)
            x1 = k.cx_px - k.fx_px * math.tan(b - hw)
            assert box[0] == pytest.approx(x0, abs=1.01) and box[2] == pytest.approx(x1, abs=1.01)
    # the photo-textured objects are not flat colour
    cup = [i for i, oi in enumerate(f.object_index) if sim.world.objects[oi].texture]
    if cup:
        x0, y0, x1, y1 = f.truth.xyxy[cup[0]].astype(int)
        assert f.image[y0:y1, x0:x1].std() > 20
    noisy = sim.noisy_detections(f, box_noise_px=2.0)
    assert len(noisy) <= len(f.truth)


def _run(every: int, **kw) -> dict:
    sim = TurtleBotSim(random_state=1, render=False)
    poses, stamps = default_drive()
    mapper = SemanticMapper(sim.camera, mount=sim.mount, min_sightings=2, locate_kwargs=kw)
    seen = {}
    for i in range(0, len(poses), every):
        f = sim.frame(poses[i], int(stamps[i]), i)
        for oi, v, tr, ir in zip(f.object_index, f.visible_fraction, f.truncated, f.in_lidar_range):
            if v >= 0.6 and not tr and ir:
                seen[sim.world.objects[oi].name] = seen.get(sim.world.objects[oi].name, 0) + 1
        mapper.update(f.scan, f.pose, sim.noisy_detections(f, box_noise_px=2.0))
    lms = [lm.to_dict() for lm in mapper.semantic_map.landmarks]
    return evaluate_landmarks(lms, sim.world.truth(), in_view=[n for n, c in seen.items() if c >= 2])


def test_semantic_map_meets_the_targets():
    """LDS-01 noise, 2 px box noise: mean error <= 2 cm, everything in view mapped, no duplicates."""
    ev = _run(every=2)
    assert ev["mean_error_m"] <= 0.02
    assert ev["missed"] == [] and ev["duplicates"] == [] and ev["false_positives"] == []
    assert ev["n_mapped"] >= 12


def test_thesis_geometry_is_worse():
    """Linear FOV bearings and surface ranges (the thesis's equations) miss the 2 cm target."""
    ev = _run(every=2, bearing_model="hfov", depth="surface", reject_occluded=False, window_fraction=1.0)
    assert ev["mean_error_m"] > 0.05


def test_evaluate_landmarks_matching():
    truth = [{"name": "a", "class": "cup", "x_m": 0, "y_m": 0}, {"name": "b", "class": "cup", "x_m": 2, "y_m": 0},
             {"name": "c", "class": "cat", "x_m": 5, "y_m": 5}]
    lms = [{"class": "cup", "x_m": 0.01, "y_m": 0}, {"class": "cup", "x_m": -0.1, "y_m": 0},
           {"class": "cat", "x_m": 0, "y_m": 0}, {"class": "cup", "x_m": 2.0, "y_m": 0.03}]
    ev = evaluate_landmarks(lms, truth, in_view=["a", "b", "c"])
    assert [o["mapped"] for o in ev["objects"]] == [True, True, False]
    assert ev["mean_error_m"] == pytest.approx(0.02)
    assert ev["missed"] == ["c"] and ev["duplicates"] == [1] and ev["false_positives"] == [2]


def test_cli_sim_turtlebot(tmp_path):
    out = tmp_path / "run"
    assert main(["sim", "turtlebot", "--out", str(out), "--every", "3", "--min-sightings", "2", "--seed", "3"]) == 0
    for name in ("map.pgm", "map.yaml", "map.png", "landmarks.json", "landmarks.geojson", "truth.json", "metrics.json"):
        assert (out / name).stat().st_size > 0, name
    lms = json.loads((out / "landmarks.json").read_text())
    assert all({"class", "x_m", "y_m", "n"} <= set(d) for d in lms)
    truth = json.loads((out / "truth.json").read_text())
    assert len(truth) == 13 and all({"class", "x_m", "y_m", "n"} <= set(d) for d in truth)
    m = json.loads((out / "metrics.json").read_text())
    assert m["mean_error_m"] <= 0.02 and m["missed"] == [] and m["duplicates"] == []
    assert {"error_m", "name", "mapped"} <= set(m["objects"][0])
    assert (out / "map.yaml").read_text().startswith("image: map.pgm")


def test_cli_detector_unavailable_is_a_clear_error(tmp_path, monkeypatch, caplog):
    import builtins

    real_import = builtins.__import__

    def fake_import(name, globals=None, locals=None, fromlist=(), level=0):
        if level == 2 and name == "detect" or name == "hybridfocus.detect":
            raise ImportError("no detector yet")
        return real_import(name, globals, locals, fromlist, level)

    monkeypatch.setattr(builtins, "__import__", fake_import)
    assert main(["sim", "turtlebot", "--out", str(tmp_path), "--detector", "--max-frames", "2"]) == 2
    assert "without --detector" in caplog.text


def test_cli_rejects_bad_arguments(tmp_path):
    assert main(["sim", "turtlebot", "--out", str(tmp_path), "--noise", "-1"]) == 2
    assert main(["sim", "turtlebot", "--out", str(tmp_path), "--every", "0"]) == 2


def test_cli_sim_turtlebot_writes_an_mcap_for_foxglove(tmp_path):
    from mcap.reader import make_reader

    from hybridfocus.cli import main

    mc = tmp_path / "tb.mcap"
    assert main(["sim", "turtlebot", "--out", str(tmp_path / "o"), "--max-frames", "40", "--mcap", str(mc)]) == 0
    with open(mc, "rb") as fh:
        summ = make_reader(fh).get_summary()
    by_topic = {summ.channels[k].topic: v for k, v in summ.statistics.channel_message_counts.items()}
    assert by_topic["/camera/image"] == 40 and by_topic["/tf"] == 40 and by_topic["/hybridfocus/annotations"] == 40
    assert by_topic["/hybridfocus/map"] >= 7 and by_topic["/hybridfocus/landmarks"] >= 1
