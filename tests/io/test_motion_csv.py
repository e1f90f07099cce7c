"""Motion CSV files: both layouts, round trips, and errors that name the line and the fix."""

from __future__ import annotations

import numpy as np
import pytest

from hybridfocus.egomotion import PoseTrajectory, ShiftTrajectory
from hybridfocus.io.motion_csv import MotionFileError, read_motion_csv, write_motion_csv


def write(tmp_path, text: str, name: str = "motion.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_pose_file(tmp_path):
    p = write(tmp_path, "# odometry\nt_s,x_m,y_m,yaw_rad\n0.0,0,0,0\n0.5,0.1,0.0,0.05\n\n1.0,0.2,0.01,0.1\n")
    traj = read_motion_csv(p)
    assert isinstance(traj, PoseTrajectory) and len(traj) == 3
    np.testing.assert_allclose(traj.x_m, [0, 0.1, 0.2])
    assert str(p) in traj.name


def test_shift_file_with_extra_columns_in_any_order(tmp_path):
    p = write(tmp_path, "dy_px, frame ,t_s,dx_px\n0,0,0.0,0\n1.5,1,0.1,-3\n2.0,2,0.2,-3.5\n")
    traj = read_motion_csv(p)
    assert isinstance(traj, ShiftTrajectory)
    np.testing.assert_allclose(traj.between(0.0, 0.2).shift_px, [-6.5, 3.5])


def test_round_trip(tmp_path):
    poses = PoseTrajectory([0.0, 0.1, 0.25], [0.0, 1.0 / 3.0, 2.0], [0.0, 0.0, 1e-9], [0.0, -3.1, 3.1])
    back = read_motion_csv(write_motion_csv(tmp_path / "p.csv", poses))
    for name in ("t_s", "x_m", "y_m", "yaw_rad"):
        np.testing.assert_array_equal(getattr(back, name), getattr(poses, name))
    shifts = ShiftTrajectory([0.0, 0.1], [0.0, -2.25], [0.0, 1.0])
    back = read_motion_csv(write_motion_csv(tmp_path / "s.csv", shifts))
    np.testing.assert_array_equal(back.dx_px, shifts.dx_px)
    with pytest.raises(TypeError, match="PoseTrajectory or ShiftTrajectory"):
        write_motion_csv(tmp_path / "x.csv", [1, 2])


@pytest.mark.parametrize(
    "text, match",
    [
        ("", "is empty"),
        ("# only a comment\n", "is empty"),
        ("t_s,x_m,y_m\n0,0,0\n1,1,1\n", r"lacks column\(s\) yaw_rad"),
        ("t_s,dx_px\n0,0\n1,1\n", r"lacks column\(s\) dy_px"),
        ("0.0,1.0,2.0,0.1\n0.1,1.1,2.0,0.1\n", "looks like data: add the header line"),
        ("t_s,dx_px,dy_px\n0,0,0\n0.1,abc,0\n", r"line 3: dx_px='abc' is not a number"),
        ("t_s,dx_px,dy_px\n0,0,0\n0.1,nan,0\n", r"line 3: dx_px is nan; every value must be a finite number"),
        ("t_s,x_m,y_m,yaw_rad\n0,0,0,0\n0.1,inf,0,0\n", r"line 3: x_m is inf"),
        ("t_s,dx_px,dy_px\n0,0,0\n0.1,1\n", r"line 3: no value in column 'dy_px'"),
        ("t_s,dx_px,dy_px\n0,0,0\n", r"1 data row\(s\); at least two"),
        ("t_s,dx_px,dy_px\n0,0,0\n0.2,1,1\n0.1,1,1\n", r"line 4: t_s=0.1 is not after the previous row's t_s=0.2; rows must be sorted"),
        ("t_s,dx_px,dy_px\n0,0,0\n\n0,1,1\n", r"line 4: t_s=0 is not after"),
        ("t_s,dx_px,dy_px\n0,0,0\n0.1,1e300,0\n", r"line 3: dx_px=1e300 is beyond \+-1e\+12; check the file's units"),
    ],
)
def test_bad_files_name_the_line_and_the_fix(tmp_path, text, match):
    p = write(tmp_path, text)
    with pytest.raises(MotionFileError, match=match) as info:
        read_motion_csv(p)
    assert str(p) in str(info.value)
    assert isinstance(info.value, ValueError)


def test_missing_and_unreadable_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        read_motion_csv(tmp_path / "nope.csv")
    with pytest.raises(MotionFileError, match="is not a file"):
        read_motion_csv(tmp_path)
    p = tmp_path / "bin.csv"
    p.write_bytes(b"\xff\xfe\x00\x81garbage")
    with pytest.raises(MotionFileError, match="not a text CSV file"):
        read_motion_csv(p)
