"""Survey policies: the downward camera's goal projection, the lawnmower plan, and the curious
policy's confirmation, hysteresis, dwell, budget and return on scripted target sequences."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybridfocus.navigate.survey import CuriousPolicy, LawnmowerPolicy, RandomPolicy, Target, lawnmower_plan, seabed_point
from hybridfocus.types import Pose2D


def test_seabed_point_hand_computed():
    # f = 100 px, altitude 2 m: 2 cm per pixel; image 200 x 100, centre (100, 50)
    wh = (200, 100)
    assert np.allclose(seabed_point(np.array([100.0, 50.0]), Pose2D(3, 4, 0.7), 100, 2.0, wh), [3, 4])
    # 25 px above the centre = 0.5 m ahead; 50 px left of it = 1 m to the left (heading east: +y)
    assert np.allclose(seabed_point(np.array([50.0, 25.0]), Pose2D(0, 0, 0), 100, 2.0, wh), [0.5, 1.0])
    # heading north: ahead is +y, left is -x
    assert np.allclose(seabed_point(np.array([50.0, 25.0]), Pose2D(1, 1, math.pi / 2), 100, 2.0, wh), [0.0, 1.5])
    with pytest.raises(ValueError, match="altitude_m"):
        seabed_point(np.zeros(2), Pose2D(0, 0, 0), 100, 0.0, wh)


def test_lawnmower_plan_covers_the_area_in_lanes():
    plan = lawnmower_plan((0, 0, 10, 6), 2.0, margin_m=1.0)
    np.testing.assert_allclose(plan, [[1, 1], [9, 1], [9, 3], [1, 3], [1, 5], [9, 5]])
    pol = LawnmowerPolicy(plan)
    assert np.allclose(pol.waypoint(0, Pose2D(1, 1, 0)), [9, 1])  # the first waypoint is reached at the start


def test_a_strip_narrower_than_the_margins_gets_one_lane_along_its_middle():
    np.testing.assert_allclose(lawnmower_plan((0, 0, 40, 2), 2.0, margin_m=1.2), [[1.2, 1.0], [38.8, 1.0]])
    np.testing.assert_allclose(lawnmower_plan((0, 0, 2, 5), 2.0, margin_m=1.2), [[1.0, 1.2], [1.0, 1.2], [1.0, 3.2], [1.0, 3.2]])
    with pytest.raises(ValueError, match="area_m"):
        lawnmower_plan((0, 0, 0, 5), 1.0)


def test_random_policy_is_seeded_and_stays_in_the_area():
    a = RandomPolicy((0, 0, 10, 5), random_state=3)
    b = RandomPolicy((0, 0, 10, 5), random_state=3)
    wa = [a.waypoint(0, Pose2D(*w, 0)) if i else a.waypoint(0, Pose2D(0, 0, 0)) for i, w in enumerate([(0, 0)] * 3)]
    wb = [b.waypoint(0, Pose2D(0, 0, 0)) for _ in range(3)]
    assert np.allclose(wa[0], wb[0])
    assert all(0.5 <= w[0] <= 9.5 and 0.5 <= w[1] <= 4.5 for w in wa)


def T(x, y, t, score=8.0, iso=10.0):
    return Target(np.array([x, y], float), score, t, iso)


PLAN = np.array([[0.0, 0.0], [20.0, 0.0]])


def _policy(**kw):
    return CuriousPolicy(PLAN, warmup_s=0.0, **kw)


def test_a_target_needs_confirmation_score_and_isolation():
    p = _policy(confirm_n=3, confirm_window_s=2.0, confirm_radius_m=0.5)
    pose = Pose2D(5, 0, 0)
    p.waypoint(0.0, pose, T(6, 1, 0.0))
    p.waypoint(0.5, pose, T(6.2, 1, 0.5))
    assert p.mode == "survey"  # two sightings: not yet
    p.waypoint(0.9, pose, T(8, 3, 0.9))  # elsewhere: does not confirm the first place
    assert p.mode == "survey"
    wp = p.waypoint(1.0, pose, T(6.1, 1.1, 1.0))
    assert p.mode == "approach" and np.allclose(wp, [6.1, 1.1])
    q = _policy(confirm_n=1)
    q.waypoint(0, pose, T(6, 1, 0, score=4.0))  # below the gate's score
    q.waypoint(0, pose, T(6, 1, 0, iso=1.0))  # a broad rise, not a peak
    assert q.mode == "survey"
    r = CuriousPolicy(PLAN, confirm_n=1, warmup_s=10.0)
    r.waypoint(5.0, pose, T(6, 1, 5.0))  # during the warm-up
    assert r.mode == "survey"


def test_the_default_warm_up_outlasts_the_statistics_first_25_s():
    """With the defaults a target seen (and confirmed) at 25 s is not taken; the same at 31 s is."""
    pose = Pose2D(5, 0, 0)
    for t0, taken in ((24.0, False), (30.0, True)):
        p = CuriousPolicy(PLAN)
        for k in range(p.confirm_n):
            p.waypoint(t0 + 0.5 * k, pose, T(6, 1, t0 + 0.5 * k))
        assert (p.mode == "approach") is taken, (t0, p.mode)


def test_dwell_then_return_to_where_the_plan_was_left():
    p = _policy(confirm_n=1, dwell_s=5.0, arrive_m=0.3)
    here = Pose2D(5, 0, 0)
    assert np.allclose(p.waypoint(0.0, here, T(6, 1, 0.0)), [6, 1])
    at = Pose2D(6, 1, 0)
    assert p.waypoint(1.0, at) is None and p.mode == "dwell"  # hover over the target
    assert p.waypoint(5.9, at) is None  # no sightings needed while dwelling
    wp = p.waypoint(6.1, at)
    assert p.mode == "return" and np.allclose(wp, [5, 0]) and p.visits[-1]["why"] == "dwelt"
    # back where it left: the plan again, at the waypoint it was heading for (the plan's first,
    # not reached yet); the visited target is ignored from now on
    assert np.allclose(p.waypoint(7.0, Pose2D(5, 0, 0), T(6.2, 1.1, 7.0)), [0, 0]) and p.mode == "survey"


def test_hysteresis_follow_the_same_target_switch_only_for_a_much_better_one():
    p = _policy(confirm_n=1, track_radius_m=1.0, switch_ratio=1.5, min_switch_s=3.0)
    pose = Pose2D(0, 0, 0)
    p.waypoint(0.0, pose, T(4, 0, 0.0, score=6.0))
    assert np.allclose(p.waypoint(0.5, pose, T(4.5, 0.3, 0.5, score=6.0)), [4.5, 0.3])  # it moved: follow it
    p.waypoint(1.0, pose, T(0, 5, 1.0, score=20.0))  # far better, but too soon after the switch
    assert np.allclose(p.target.xy_m, [4.5, 0.3])
    p.waypoint(4.0, pose, T(0, 5, 4.0, score=8.0))  # later, but not 1.5 times better
    assert np.allclose(p.target.xy_m, [4.5, 0.3])
    p.waypoint(4.5, pose, T(0, 5, 4.5, score=20.0))
    assert np.allclose(p.target.xy_m, [0, 5]) and p.visits[-1]["why"] == "switched"


def test_budget_and_lost_targets_end_a_visit():
    p = _policy(confirm_n=1, budget_s=10.0, dwell_s=100.0, lost_s=3.0)
    p.waypoint(0.0, Pose2D(0, 0, 0), T(5, 0, 0.0))
    p.waypoint(2.0, Pose2D(1, 0, 0))
    p.waypoint(3.5, Pose2D(2, 0, 0))  # not seen again for 3.5 s on the way: a false alarm
    assert p.visits[-1]["why"] == "lost"
    q = _policy(confirm_n=1, budget_s=10.0, dwell_s=100.0, arrive_m=0.3)
    q.waypoint(0.0, Pose2D(0, 0, 0), T(1, 0, 0.0))
    q.waypoint(1.0, Pose2D(1, 0, 0))
    assert q.mode == "dwell"
    q.waypoint(10.5, Pose2D(1, 0, 0))
    assert q.visits[-1]["why"] == "budget"


def test_the_time_off_the_plan_is_capped_at_a_fraction_of_the_survey():
    p = _policy(confirm_n=1, dwell_s=10.0, arrive_m=0.3, max_off_plan_fraction=0.5)
    at = Pose2D(6, 1, 0)
    p.waypoint(0.0, Pose2D(5, 0, 0), T(6, 1, 0.0))  # the first visit: nothing spent yet
    assert p.mode == "approach"
    for t in np.arange(0.5, 11.0, 0.5):
        p.waypoint(float(t), at)
    assert p.visits[-1]["why"] == "dwelt"
    t = 11.0
    while p.mode != "survey":  # back to where the plan was left
        p.waypoint(t, Pose2D(5, 0, 0))
        t += 0.5
    spent = p.off_plan_s
    assert 10.0 <= spent <= 12.0
    p.waypoint(t, Pose2D(5, 0, 0), T(12, 4, t))  # 11 s off the plan in 11.5 s: no room for more
    assert p.mode == "survey"
    late = 2 * spent + 1.0
    p.waypoint(late, Pose2D(5, 0, 0), T(12, 4, late))  # later, the share is back under a half
    assert p.mode == "approach"
    with pytest.raises(ValueError, match="max_off_plan_fraction"):
        _policy(max_off_plan_fraction=0.0)
    assert _policy().max_off_plan_fraction is None  # no cap by default
