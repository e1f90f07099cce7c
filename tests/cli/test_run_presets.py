"""`hybridfocus run` presets, the novelty gate and deterministic replay of files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hybridfocus.cli import main
from hybridfocus.io import read_focus_csv, write_video
from hybridfocus.pipeline import PRESETS
from hybridfocus.sim.underwater import make_survey

W, H = 256, 192


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    d = tmp_path_factory.mktemp("clip")
    s = make_survey(image_wh=(W, H), n_frames=24, onset=14, object_size_px=64, drift_px=(2.0, 1.0), wobble_px=1.0, seed=4)
    path = d / "survey.mp4"
    write_video(path, (f.image for f in s), fps=10)
    return path


def run(*argv):
    return main([str(a) for a in argv])


def test_two_runs_of_a_file_are_identical(clip, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for out in (a, b):
        assert run("run", clip, "--out", out, "--focus", "bottom-up", "--refine-samples", "5000") == 0
    assert (a / "focus.csv").read_bytes() == (b / "focus.csv").read_bytes()
    assert (a / "perplexity.npz").read_bytes() == (b / "perplexity.npz").read_bytes()
    # the overlay too: its frames carry no wall-clock time (the loop's ms made every run's differ)
    assert (a / "overlay.mp4").read_bytes() == (b / "overlay.mp4").read_bytes()
    with np.load(a / "perplexity.npz") as za:
        assert str(za["kind"]) == PRESETS["novelty"]["score"] == "predictive_z"
        assert np.isfinite(za["topic"][1:]).any()
    summary = json.loads((a / "summary.json").read_text())
    assert summary["resamples_per_frame"] >= 5000 and summary["parameters"]["budget_ms"] is None
    nov = summary["novelty"]
    cols = read_focus_csv(a / "focus.csv")
    scored = np.isfinite(cols["novelty"])
    pre = PRESETS["novelty"]  # the frame's gate: on the two channels' sum when they add
    gate = pre["change_sum_gate_z"] if pre["change_combine"] == "sum" else pre["gate_z"]
    assert nov["gate_z"] == gate and nov["frames_scored"] == int(scored.sum()) > 10
    # a focus only where the frame's novelty reached the gate
    has = cols["source"] == "bottom_up"
    assert np.all(cols["novelty"][has] >= gate)
    assert nov["frames_above_gate"] == int((cols["novelty"][scored] >= gate).sum()) >= int(has.sum())


@pytest.mark.parametrize("gate", [("--sum-gate-z", "1000"), ("--channels", "max", "--gate-z", "1000")])
def test_gate_threshold_option(clip, tmp_path, gate):
    """The frame's gate: on the channels' sum by default, on the larger channel with --channels max."""
    out = tmp_path / "strict"
    assert run("run", clip, "--out", out, "--focus", "bottom-up", "--no-video", "--refine-samples", "3000", *gate) == 0
    cols = read_focus_csv(out / "focus.csv")
    assert (cols["source"] == "none").all() and np.isfinite(cols["novelty"]).sum() > 10
    assert json.loads((out / "summary.json").read_text())["novelty"]["gate_z"] == 1000


def test_thesis_preset_is_one_option_away(clip, tmp_path):
    out = tmp_path / "thesis"
    assert run("run", clip, "--out", out, "--focus", "bottom-up", "--no-video", "--preset", "thesis",
               "--warmup-s", "0.5", "--refine-samples", "3000") == 0
    summary = json.loads((out / "summary.json").read_text())
    assert "score='topic'" in summary["pipeline"] and summary["novelty"]["gate_z"] is None
    cols = read_focus_csv(out / "focus.csv")
    assert np.isnan(cols["novelty"]).all()
    # the thesis band follows the frame itself: nearly every frame after the warm-up has a focus
    assert (cols["source"] == "bottom_up").sum() >= 0.8 * (len(cols["frame"]) - 6)
    with np.load(out / "perplexity.npz") as z:
        assert str(z["kind"]) == "topic" and z["topic"].shape[1:] == (6, 8)


def test_options_of_the_other_interpreter_are_refused(clip, tmp_path, caplog):
    assert run("run", clip, "--out", tmp_path / "x", "--k-lo", "2") == 2
    assert "use --preset thesis" in caplog.text
    assert run("run", clip, "--out", tmp_path / "y", "--preset", "thesis", "--gate-z", "5") == 2
    assert "set the novelty gate" in caplog.text
    assert run("run", clip, "--out", tmp_path / "z", "--gate-z", "1", "--cell-z", "2") == 2
    with pytest.raises(SystemExit) as exc:
        run("run", clip, "--out", tmp_path / "w", "--score", "nonsense")
    assert exc.value.code == 2
