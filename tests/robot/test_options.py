"""RobotOptions: one definition for the CLI flags, the ROS parameters and the loop's arguments."""

from __future__ import annotations

import argparse
import math

import pytest

from hybridfocus.cli import CLIError
from hybridfocus.cli._options import add_options, options_from_args
from hybridfocus.robot.options import RobotOptions


def _parse(*argv):
    p = argparse.ArgumentParser()
    add_options(p, RobotOptions)
    return p.parse_args(list(argv))


def test_flags_come_from_the_fields_with_their_defaults():
    args = _parse()
    assert options_from_args(RobotOptions, args) == RobotOptions()
    o = options_from_args(RobotOptions, _parse("--map-resolution", "0.1", "--min-sightings", "5", "--camera-pose", "0.076,0,90",
                                               "--map-classes", "person,cup", "--standoff-m", "0.8"))
    assert (o.map_resolution, o.min_sightings, o.map_classes) == (0.1, 5, "person,cup")
    kw = o.loop_kwargs()
    assert kw["resolution_m"] == 0.1 and kw["min_sightings"] == 5 and kw["map_classes"] == "person,cup"
    assert kw["mount"].camera.x_m == 0.076 and kw["mount"].camera.yaw_rad == pytest.approx(math.pi / 2)
    assert kw["goals"].standoff_m == 0.8 and kw["goals"].max_standoff_m == pytest.approx(2.4)
    assert o.to_dict()["camera_pose"] == "0.076,0,90"


@pytest.mark.parametrize("argv, message", [
    (("--map-resolution", "0"), "--map-resolution must be > 0"),
    (("--scan-tolerance-s", "-1"), "--scan-tolerance-s must be >= 0"),
    (("--min-sightings", "0"), "--min-sightings must be an integer >= 1"),
    (("--standoff-m", "nan"), "--standoff-m must be > 0"),
    (("--lidar-pose", "1,2"), "--lidar-pose takes X,Y,YAW_DEG"),
])
def test_bad_values_are_named_once_by_their_flag(argv, message):
    with pytest.raises(CLIError, match=message):
        options_from_args(RobotOptions, _parse(*argv))
    with pytest.raises(ValueError, match=message):  # the same check without the CLI
        RobotOptions(**{k: v for k, v in vars(_parse(*argv)).items()})
