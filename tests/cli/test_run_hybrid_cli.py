"""`hybridfocus run --focus hybrid` end to end: real NanoDet, a mixed scene, motion files, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

import cv2
import onnxruntime  # noqa: F401  (a hard dependency: fail, never skip)
import skimage  # noqa: F401  (a hard dependency: fail, never skip)

from hybridfocus.cli import main  # noqa: E402
from hybridfocus.focus.hybrid import DECISIONS  # noqa: E402
from hybridfocus.egomotion import PoseTrajectory  # noqa: E402
from hybridfocus.io import FOCUS_CSV_HEADER, open_source, read_focus_csv, write_motion_csv  # noqa: E402
from hybridfocus.sim.mixed import MixedScene  # noqa: E402

N, ONSET = 12, 5
FAST = ("--budget-ms", "1", "--topics", "8", "--warmup-s", "0.3", "--fps", "10")


@pytest.fixture(scope="module")
def scene_folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("mixed")
    scene = MixedScene(n_frames=N, onset=ONSET, seed=0)
    for f in scene:
        cv2.imwrite(str(d / f"{f.index:04d}.png"), f.image)
    write_motion_csv(d.parent / "shifts.csv", scene.shift_trajectory())
    return d, scene


def run_cli(*argv):
    return main([str(a) for a in argv])


def test_hybrid_is_the_default_and_fills_label_and_decision(scene_folder, tmp_path):
    folder, scene = scene_folder
    out = tmp_path / "out"
    assert run_cli("run", folder, "--out", out, *FAST) == 0
    lines = (out / "focus.csv").read_text().splitlines()
    assert lines[0] == ",".join(FOCUS_CSV_HEADER) and lines[0].endswith(",label,decision,novelty")
    cols = read_focus_csv(out / "focus.csv")
    assert len(cols["frame"]) == N
    assert set(cols["source"]) <= {"hybrid", "top_down", "bottom_up", "none"}
    assert set(cols["decision"]) <= set(DECISIONS)
    assert cols["decision"][0] == "none"
    # row t describes frame t-1: the hybrid focus (almost) never lands on the detected person
    # (a curious region straddling the person's box may be less than half covered by it)
    on_person = 0
    for t in range(ONSET + 1, N):
        if np.isfinite(cols["x_px"][t]):
            x, y = int(cols["x_px"][t]), int(cols["y_px"][t])
            on_person += bool(scene.masks(t - 1)[0][y, x])
    assert on_person <= 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["parameters"]["focus"] == "hybrid" and summary["detector_runs"] >= N // 3
    # the summary's decisions are focus.csv's, frame 0's "none" included
    from collections import Counter

    assert summary["decisions"] == dict(Counter(cols["decision"])) and sum(summary["decisions"].values()) == N
    assert {"motion", "detect", "hybrid"} <= set(summary["ms_per_frame"])
    with open_source(out / "overlay.mp4") as src:
        assert sum(1 for _ in src) == N


def test_objects_of_interest_and_a_shift_file(scene_folder, tmp_path):
    folder, _ = scene_folder
    out = tmp_path / "out"
    shifts = folder.parent / "shifts.csv"
    assert run_cli("run", folder, "--out", out, *FAST, "--classes", "person", "--motion", shifts, "--no-video", "--detect-every", "1") == 0
    cols = read_focus_csv(out / "focus.csv")
    top = cols["source"] == "top_down"
    assert top[ONSET + 1 :].all()
    assert set(cols["label"][top]) == {"person"} and set(cols["decision"][top]) == {"object_of_interest"}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["parameters"]["motion"] == str(shifts)
    assert "ShiftTrajectory" in summary["pipeline"]


def test_pose_files_need_a_camera_model(scene_folder, tmp_path, caplog):
    folder, _ = scene_folder
    poses = tmp_path / "poses.csv"
    write_motion_csv(poses, PoseTrajectory(np.arange(N) / 10, np.linspace(0, 0.5, N), np.zeros(N), np.zeros(N)))
    assert run_cli("run", folder, "--out", tmp_path / "o", *FAST, "--motion", poses) == 2
    assert "--camera downward --altitude-m" in caplog.text
    assert run_cli("run", folder, "--out", tmp_path / "o", *FAST, "--motion", poses, "--camera", "downward", "--hfov-deg", "60") == 2
    assert "--altitude-m H" in caplog.text
    out = tmp_path / "ok"
    rc = run_cli("run", folder, "--out", out, *FAST, "--motion", poses, "--camera", "downward", "--hfov-deg", "60", "--altitude-m", "2", "--no-video", "--max-frames", "4")
    assert rc == 0 and "DownwardCamera" in json.loads((out / "summary.json").read_text())["pipeline"]


def test_bad_hybrid_options_exit_2(scene_folder, tmp_path, caplog):
    folder, _ = scene_folder
    bad = tmp_path / "bad.csv"
    bad.write_text("t_s,dx_px,dy_px\n0,0,0\n0.1,x,0\n")
    assert run_cli("run", folder, "--out", tmp_path / "o", *FAST, "--motion", bad) == 2
    assert "line 3: dx_px='x' is not a number" in caplog.text
    assert run_cli("run", folder, "--out", tmp_path / "o", *FAST, "--classes", "persn") == 2
    assert "did you mean 'person'" in caplog.text
    assert run_cli("run", folder, "--out", tmp_path / "o", *FAST, "--focus", "bottom-up", "--motion", bad) == 2
    assert "--motion only applies to --focus hybrid" in caplog.text
    for opt, val, msg in (("--detect-every", "0", "--detect-every must be >= 1"), ("--overlap", "0", "--overlap must be in (0, 1]"), ("--conf", "2", "--conf must be in [0, 1]")):
        assert run_cli("run", folder, "--out", tmp_path / "o", *FAST, opt, val) == 2
        assert msg in caplog.text
    assert run_cli("run", folder, "--out", tmp_path / "o", *FAST, "--model", tmp_path / "none.onnx") == 2
    assert "none.onnx" in caplog.text


def test_detector_beside_the_loop_gives_the_same_outputs_twice(scene_folder, tmp_path):
    folder, _ = scene_folder
    outs = [tmp_path / "a", tmp_path / "b"]
    for out in outs:
        assert run_cli("run", folder, "--out", out, "--refine-samples", "3000", "--topics", "8", "--warmup-s", "0.3",
                       "--fps", "10", "--detect-beside", "--no-video") == 0
    assert (outs[0] / "focus.csv").read_bytes() == (outs[1] / "focus.csv").read_bytes()
    summary = json.loads((outs[0] / "summary.json").read_text())
    assert "detect_every=3" in summary["pipeline"] and summary["detector_runs"] >= N // 3
    assert summary["parameters"]["detect_beside"] is True


def test_a_fixed_camera_has_no_ego_motion_and_refuses_a_motion_file(scene_folder, tmp_path, caplog):
    folder, _ = scene_folder
    out = tmp_path / "out"
    assert run_cli("run", folder, "--out", out, *FAST, "--fixed-camera", "--no-video") == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["parameters"]["fixed_camera"] is True
    assert "motion=NoMotion()" in summary["pipeline"]  # the hybrid focus's ego-motion
    assert run_cli("run", folder, "--out", tmp_path / "o", *FAST, "--fixed-camera", "--motion", folder.parent / "shifts.csv") == 2
    assert "--fixed-camera and --motion" in caplog.text
