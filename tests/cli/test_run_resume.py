"""`run --checkpoint-every N` and `run --resume`: killed (-9) or interrupted at a random frame,
resumed, the outputs are byte-identical to an uninterrupted run's."""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
import time

import numpy as np
import pytest

from hybridfocus.cli import main
from hybridfocus.io import write_video
from hybridfocus.sim.mixed import MixedScene
from hybridfocus.sim.underwater import make_survey

OPTS = ["--no-video", "--refine-samples", "5000", "--warmup-s", "0.3"]


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    path = tmp_path_factory.mktemp("clip") / "dive.mp4"
    s = make_survey(image_wh=(192, 128), n_frames=150, onset=25, object_size_px=40, drift_px=(1.5, 0.5), seed=8)
    write_video(path, (f.image for f in s), fps=10)
    return path


@pytest.fixture(scope="module")
def reference(clip, tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "out"
    assert main(["run", str(clip), "--out", str(out), "--focus", "bottom-up", *OPTS]) == 0
    return out


def same_outputs(a, b):
    for name in ("focus.csv", "perplexity.npz"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


def test_kill_9_at_a_random_frame_then_resume_is_identical(clip, reference, tmp_path):
    out = tmp_path / "out"
    stop_after = random.Random(os.getpid()).randint(20, 100)
    cmd = [sys.executable, "-m", "hybridfocus", "run", str(clip), "--out", str(out), "--focus", "bottom-up", *OPTS,
           "--checkpoint-every", "6"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    end = time.monotonic() + 120
    while time.monotonic() < end and proc.poll() is None:
        if (out / "focus.csv").exists() and len((out / "focus.csv").read_text().splitlines()) > stop_after:
            break
        time.sleep(0.01)
    proc.kill()
    proc.wait()
    assert (out / "checkpoint.pkl").exists(), "no checkpoint was written before the kill"
    # compressed: the pickle of this pipeline is about 65 MB, most of it the mosaic's unseen raster
    assert (out / "checkpoint.pkl").stat().st_size < 5_000_000
    (out / ".checkpoint.k9x2a1.pkl").write_bytes(b"half a pickle")  # as a kill during a checkpoint write leaves it
    assert main(["run", str(clip), "--out", str(out), "--focus", "bottom-up", *OPTS, "--checkpoint-every", "6", "--resume"]) == 0
    same_outputs(out, reference)
    assert not (out / "checkpoint.pkl").exists() and not (out / "perplexity.npz.part").exists()
    assert not list(out.glob(".checkpoint.*"))  # the stale temporary checkpoint went with the next write
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "complete" and summary["frames"] == 150 and 0 < summary["resumed_at_frame"] < 150


def test_checkpoints_do_not_change_the_outputs_and_bad_resumes_are_refused(clip, reference, tmp_path, caplog):
    out = tmp_path / "out"
    assert main(["run", str(clip), "--out", str(out), "--focus", "bottom-up", *OPTS, "--checkpoint-every", "5"]) == 0
    same_outputs(out, reference)
    assert main(["run", str(clip), "--out", str(tmp_path / "none"), "--focus", "bottom-up", *OPTS, "--resume"]) == 2
    assert "no checkpoint.pkl" in caplog.text
    assert main(["run", str(clip), "--out", str(tmp_path / "v"), "--focus", "bottom-up", "--checkpoint-every", "5"]) == 2
    assert "--no-video" in caplog.text


def test_an_interrupted_hybrid_run_resumes_identically(tmp_path):
    from hybridfocus.cli._run import execute_run
    from hybridfocus.io import open_source

    scene = MixedScene(n_frames=30, onset=10, seed=2)
    path = tmp_path / "mixed.mp4"
    write_video(path, (f.image for f in scene), fps=10)
    opts = ["--focus", "hybrid", "--detect-beside", *OPTS, "--topics", "8"]
    ref = tmp_path / "ref"
    assert main(["run", str(path), "--out", str(ref), *opts]) == 0
    out = tmp_path / "out"
    # Ctrl-C at frame 17: the last checkpoint is at frame 15
    from hybridfocus.cli import build_parser
    from hybridfocus.cli._run import FOCUS_BUILDERS, _params

    args = build_parser().parse_args(["run", str(path), "--out", str(out), *opts, "--checkpoint-every", "5"])

    def stop(frame, step):
        if frame.index == 17:
            raise KeyboardInterrupt

    with open_source(path) as src, pytest.raises(KeyboardInterrupt):
        execute_run(src, out, FOCUS_BUILDERS["hybrid"](args), video=False, params=_params(args), checkpoint_every=5,
                    on_step=stop)
    assert json.loads((out / "summary.json").read_text())["status"] == "interrupted"
    assert main(["run", str(path), "--out", str(out), *opts, "--checkpoint-every", "5", "--resume"]) == 0
    same_outputs(out, ref)
    assert json.loads((out / "summary.json").read_text())["resumed_at_frame"] == 15
    assert np.isfinite(json.loads((out / "summary.json").read_text())["frames"])


def test_a_checkpoint_written_before_compression_still_loads(tmp_path):
    import pickle

    from hybridfocus.cli._checkpoint import _VERSION, load_checkpoint

    state = {"version": _VERSION, "input": "dive.mp4", "params": {"topics": 32, "out": "a"}, "pipeline": [1, 2],
             "counters": None, "csv_pos": (1, 2), "part_pos": 3}
    (tmp_path / "checkpoint.pkl").write_bytes(pickle.dumps(state))
    assert load_checkpoint(tmp_path, "dive.mp4", {"topics": 32, "out": "b"})["pipeline"] == [1, 2]
