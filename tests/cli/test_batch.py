"""`hybridfocus batch` on a real Dask LocalCluster (loopback, two worker processes)."""

from __future__ import annotations

import json

import pytest

from hybridfocus.cli import main
from hybridfocus.cli._batch import plan_outputs
from hybridfocus.io import write_video
from hybridfocus.sim.underwater import make_survey

OPTS = ("--focus", "bottom-up", "--no-video", "--refine-samples", "4000", "--warmup-s", "0.3")


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    d = tmp_path_factory.mktemp("dives")
    paths = []
    for i in range(3):
        s = make_survey(image_wh=(192, 128), n_frames=16, onset=6, object_size_px=40, seed=10 + i)
        p = d / f"dive{i}.mp4"
        write_video(p, (f.image for f in s), fps=10)
        paths.append(p)
    bad = d / "broken.mp4"
    bad.write_bytes(b"not a video at all" * 40)
    return paths, bad


def test_batch_runs_every_input_like_run_and_reports_a_broken_one(inputs, tmp_path):
    good, bad = inputs
    out = tmp_path / "batch"
    rc = main(["batch", str(good[0]), str(bad), str(good[1]), str(good[2]), "--out", str(out), "--workers", "2", *OPTS])
    assert rc == 1  # one input failed; the others are complete
    index = json.loads((out / "index.json").read_text())
    status = {r["input"]: r["status"] for r in index["records"]}
    assert [status[str(p)] for p in good] == ["complete"] * 3 and status[str(bad)] == "error"
    assert index["complete"] == 3 and index["failed"] == 1
    broken = next(r for r in index["records"] if r["input"] == str(bad))
    assert "broken.mp4" in broken["error"] and "OpenCV could not open it" in broken["error"]
    assert (out / "index.csv").read_text().splitlines()[0].startswith("input,output,status,frames")
    # each output is what a single `run` with the same options writes, byte for byte
    single = tmp_path / "single"
    assert main(["run", str(good[1]), "--out", str(single), *OPTS]) == 0
    for name in ("focus.csv", "perplexity.npz"):
        assert (out / "dive1" / name).read_bytes() == (single / name).read_bytes()
    # again: complete inputs are skipped, the broken one is tried again; --force redoes everything
    stamp = (out / "dive0" / "summary.json").stat().st_mtime_ns
    assert main(["batch", str(good[0]), str(bad), "--out", str(out), "--workers", "1", *OPTS]) == 1
    rec = {r["input"]: r for r in json.loads((out / "index.json").read_text())["records"]}
    assert rec[str(good[0])]["skipped"] is True and (out / "dive0" / "summary.json").stat().st_mtime_ns == stamp
    assert main(["batch", str(good[0]), "--out", str(out), "--workers", "1", "--force", *OPTS]) == 0
    assert (out / "dive0" / "summary.json").stat().st_mtime_ns != stamp


def test_batch_refuses_bad_options_and_missing_inputs_before_starting(inputs, tmp_path, caplog):
    good, _ = inputs
    assert main(["batch", str(good[0]), "--out", str(tmp_path / "o"), "--topics", "1"]) == 2
    assert main(["batch", str(tmp_path / "nope.mp4"), "--out", str(tmp_path / "o")]) == 2
    assert "nope.mp4" in caplog.text
    assert main(["batch", str(good[0]), "--out", str(tmp_path / "o"), "--workers", "0"]) == 2


def test_output_names_follow_the_inputs(tmp_path):
    plan = plan_outputs(["a/dive.mp4", "b/dive.mp4", "c/folder"], tmp_path)
    assert [p.name for _, p in plan] == ["dive", "dive-2", "folder"]
