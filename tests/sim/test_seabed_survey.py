"""The seabed world, the downward camera, the vehicle, the metrics, and a short closed loop."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hybridfocus.cli import main
from hybridfocus.sim.seabed import TERRAIN_CLASSES, DownwardView, SeabedConfig, SeabedWorld, Unicycle
from hybridfocus.sim.survey import SurveyRun, mutual_information_bits, peak_over_far_cells, topic_labels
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


@pytest.mark.parametrize("kw, err, match", [
    (dict(area_m=(3.0, 2.0), world_res_m=5.0), ValueError, "too coarse"),
    (dict(area_m=(1000.0, 1000.0)), ValueError, "more than"),
    (dict(area_m=(math.inf, 2.0)), ValueError, "area_m"),
    (dict(n_static=2.5), TypeError, "n_static must be an integer"),
    (dict(n_static=-1), ValueError, "n_static must be >= 0"),
    (dict(n_crabs=-2), ValueError, "n_crabs must be >= 0"),
])
def test_bad_world_config_is_named(kw, err, match):
    with pytest.raises(err, match=match):
        SeabedConfig(**kw)


def test_a_transect_narrower_than_the_footprint_is_surveyed_along_its_middle():
    from hybridfocus.pipeline import build_bottom_up_pipeline

    for policy in ("lawnmower", "curious", "random"):  # the plan was empty: IndexError / "no waypoints"
        run = SurveyRun(policy, build_bottom_up_pipeline(), duration_s=3.0, world=SeabedConfig(area_m=(40.0, 2.0)), map_mi=False)
        for _ in run.run():
            pass
        assert run.metrics.path_length_m > 0.5 and run.metrics.area_covered_m2 > 2.0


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


def _joint(labels, truth, k):
    j = np.zeros((k, 4))
    np.add.at(j, (labels, truth), 1)
    return j


def test_topic_labels_on_planted_words():
    rng = np.random.default_rng(1)
    truth = rng.integers(0, 4, 3000)  # the class of each place
    h = -sum(p * math.log2(p) for p in np.bincount(truth) / truth.size)
    # each class draws its words from its own block of 5 words; topic k is class (k + 1) % 4's block
    V, K = 20, 4
    phi = np.full((K, V), 0.01)
    for k in range(K):
        phi[k, 5 * ((k + 1) % 4): 5 * ((k + 1) % 4) + 5] = 1.0
    phi /= phi.sum(axis=1, keepdims=True)
    counts = np.zeros((truth.size, V))
    for i, c in enumerate(truth):
        np.add.at(counts[i], 5 * c + rng.integers(0, 5, 12), 1)
    labels = topic_labels(counts, phi, np.full(K, 0.25))
    np.testing.assert_array_equal(labels, (truth - 1) % 4)
    assert mutual_information_bits(_joint(labels, truth, K)) == pytest.approx(h)  # one-to-one: the truth's entropy
    # words that do not depend on the place's class: labels that carry no information about it
    noise = np.zeros((truth.size, V))
    np.add.at(noise, (np.repeat(np.arange(truth.size), 12), rng.integers(0, V, truth.size * 12)), 1)
    assert mutual_information_bits(_joint(topic_labels(noise, phi), truth, K)) < 0.01
    # the prior decides between equally likely topics; a place without words has no label
    flat = np.full((K, V), 1.0 / V)
    assert topic_labels(np.array([[1.0] + [0.0] * (V - 1), [0.0] * V]), flat, np.array([0.1, 0.2, 0.6, 0.1])).tolist() == [2, -1]


class _DriftingModel:
    """A stub topic model: the word of an image cell is the terrain class under its centre, topic k
    is word k, until the last frame, when every topic becomes the same and the prior picks topic 0."""

    n_topics = cell_size_px = 32
    vocabulary_size = 4

    def __init__(self, last_frame):
        self.n_topics, self.last_frame, self.frames = 4, last_frame, 0
        self.topic_word_ = np.full((4, 4), 0.01) + np.eye(4)
        self.topic_word_ /= self.topic_word_.sum(axis=1, keepdims=True)
        self.topic_weights_ = np.full(4, 0.25)

    def see(self, run):
        self.frames += 1
        rr, cc = np.indices((6, 8))
        centres = np.stack([(cc.ravel() + 0.5) * 32, (rr.ravel() + 0.5) * 32], axis=1)
        self.words = np.clip(run.world.terrain_at(run.view.pixel_to_seabed(centres, run.vehicle.pose)), 0, 3).astype(np.int32)
        if self.frames == self.last_frame:
            self.topic_word_ = np.full((4, 4), 0.25)
            self.topic_weights_ = np.array([0.7, 0.1, 0.1, 0.1])

    def cell_topics(self, frame=-1):
        return np.argmax(self.topic_word_[:, self.words], axis=0).astype(np.int32).reshape(6, 8)

    def frame_words(self, frame=-1):
        return self.words, np.arange(48, dtype=np.int32)


class _StubPipeline:
    def __init__(self, last_frame):
        self.model, self.run = _DriftingModel(last_frame), None

    def step(self, image, stamp_ns):
        from types import SimpleNamespace

        self.model.see(self.run)
        return SimpleNamespace(focus=SimpleNamespace(has_focus=False), perplexity_frame=None)


def test_terrain_mi_after_the_path_uses_the_model_as_it_is_then():
    pipe = _StubPipeline(last_frame=60)
    run = SurveyRun("lawnmower", pipe, seed=3, duration_s=30.0, world=SeabedConfig(area_m=(8.0, 6.0), n_static=0, n_crabs=0))
    pipe.run = run
    for _ in run.run():
        pass
    m = run.metrics.to_dict()
    # at every checkpoint the model still maps words onto topics one to one: both measures see the terrain
    assert len(m["terrain_mi_by_path_m"]) >= 2
    for (d, after), (d2, online) in zip(m["terrain_mi_by_path_m"], m["terrain_mi_online_by_path_m"]):
        assert d == d2 and after > 0.5 and after == pytest.approx(online, abs=0.1)  # the majority vs the latest word at patch edges
    # at the end the model gives every place topic 0: the labels after the path carry nothing,
    # those given when the places were seen still do
    assert m["terrain_mutual_information"] == 0.0 and np.all(run.labels_after_path()[run.labels >= 0] == 0)
    assert m["terrain_mutual_information_online"] > 0.5
    np.testing.assert_array_equal(run.metrics.joint, run.terrain_joint())


def test_peak_over_far_cells():
    z = np.zeros((5, 6))
    z[2, 3] = 9.0
    z[2, 4] = 8.0  # next to the peak: part of it
    z[0, 0] = 3.0
    assert peak_over_far_cells(z) == pytest.approx(6.0)
    z[4, 0] = 8.5  # another rise far away: the peak no longer stands alone
    assert peak_over_far_cells(z) == pytest.approx(0.5)
    assert peak_over_far_cells(np.full((2, 2), np.nan)) == -math.inf


def test_sim_survey_refuses_less_than_a_frame_and_a_negative_seed(tmp_path, caplog, capsys):
    assert main(["sim", "survey", "--out", str(tmp_path / "a"), "--fps", "0.1", "--duration-s", "5", "--no-video"]) == 2
    assert "less than one frame: give at least 10 s" in caplog.text  # it ran 0 frames and exited 0
    with pytest.raises(SystemExit) as e:
        main(["sim", "survey", "--out", str(tmp_path / "b"), "--seed", "-1"])
    assert e.value.code == 2 and "argument --seed: must be an integer >= 0, got '-1'" in capsys.readouterr().err


def test_short_closed_loop_run_writes_its_outputs(tmp_path, capsys):
    out = tmp_path / "survey"
    assert main(["sim", "survey", "--policy", "curious", "--out", str(out), "--duration-s", "40", "--seed", "1"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    for k in ("novel_in_view_s", "novel_observed_fraction", "area_covered_m2", "path_length_m", "terrain_mutual_information"):
        assert k in m and m[k] >= 0
    assert m["frames"] == 80 and m["status"] == "complete" and 0 < m["path_length_m"] <= 0.4 * 40 + 1e-6
    assert 0 < m["terrain_mutual_information"] <= m["terrain_entropy_bits"] + 1e-9
    assert 0 < m["terrain_mutual_information_online"] <= m["terrain_entropy_bits"] + 1e-9
    assert len(m["terrain_mi_online_by_path_m"]) == len(m["terrain_mi_by_path_m"]) >= 1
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
    # no progress bar where stderr is not a terminal (a log, a CI job)
    assert "sim survey (" not in capsys.readouterr().err
    again = tmp_path / "again"
    assert main(["sim", "survey", "--policy", "curious", "--out", str(again), "--duration-s", "40", "--seed", "1", "--no-video"]) == 0
    m2 = json.loads((again / "metrics.json").read_text())
    assert {k: v for k, v in m2.items() if k != "wall_s"} == {k: v for k, v in m.items() if k != "wall_s"}  # deterministic


def test_whole_map_mi_scores_every_policy_on_the_same_cells():
    """The whole seabed's words come from views of their own, the same for every policy of a seed;
    the model never sees them (the run is as without them); the labels are the model's."""
    from hybridfocus.pipeline import build_bottom_up_pipeline

    cfg = SeabedConfig(area_m=(8.0, 6.0), n_static=1, n_crabs=0)
    runs = {}
    for policy, map_mi in (("lawnmower", True), ("random", True), ("lawnmower", False)):
        run = SurveyRun(policy, build_bottom_up_pipeline(random_state=0), seed=5, duration_s=15.0, world=cfg, map_mi=map_mi)
        poses = [(s.pose.x_m, s.pose.y_m, s.pose.yaw_rad) for s in run.run()]
        runs[policy, map_mi] = (run, poses, run.metrics.to_dict())
    (a, pa, ma), (b, _, mb), (c, pc, mc) = runs["lawnmower", True], runs["random", True], runs["lawnmower", False]
    np.testing.assert_array_equal(a.map_word_counts(), b.map_word_counts())
    assert pa == pc and ma["terrain_mutual_information"] == mc["terrain_mutual_information"]
    assert "terrain_mutual_information_map" in mc and mc["terrain_mi_map_by_path_m"] == []  # off: not measured
    words = a.map_word_counts()
    assert (words.sum(axis=1) > 0).mean() > 0.95  # (nearly) every cell of the seabed has words
    labels = a.labels_of_map()
    np.testing.assert_array_equal(labels.ravel(), topic_labels(words, a.pipeline.model.topic_word_,
                                                               a.pipeline.model.topic_weights_))
    # the whole map holds more cells than the short path saw, and its MI is bounded by its truth's entropy
    assert (labels >= 0).sum() > (a.labels_after_path() >= 0).sum()
    assert 0 < ma["terrain_mutual_information_map"] <= ma["terrain_entropy_map_bits"] + 1e-9
    assert len(ma["terrain_mi_map_by_path_m"]) == len(ma["terrain_mi_by_path_m"])
