"""`hybridfocus batch` on a real Dask LocalCluster (loopback, two worker processes)."""

from __future__ import annotations

import json
import logging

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
    page = (out / "index.html").read_text()
    assert page.count("report.html") == 3 and "broken.mp4" in page and (out / "dive0" / "report.html").exists()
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
    # an input named like another's numbered folder gets its own ("a-2" twice lost one run before)
    plan = plan_outputs(["in/a.mp4", "in/sub/a.mp4", "in/a-2.mp4", "..", "."], tmp_path)
    assert [p.name for _, p in plan] == ["a", "a-2", "a-2-2", "input", "input-2"]
    assert all(p.parent == tmp_path for _, p in plan)


def test_a_complete_folder_of_another_input_or_other_options_is_run_again(inputs, tmp_path, caplog):
    good, _ = inputs
    out = tmp_path / "batch"
    assert main(["batch", str(good[0]), "--out", str(out), "--workers", "1", *OPTS]) == 0
    stamp = (out / "dive0" / "summary.json").stat().st_mtime_ns
    other = tmp_path / "x" / "dive0.mp4"  # another clip of the same name: same folder, not its results
    other.parent.mkdir()
    other.write_bytes(good[1].read_bytes())
    with caplog.at_level(logging.INFO, logger="hybridfocus.batch"):
        assert main(["batch", str(other), "--out", str(out), "--workers", "1", *OPTS]) == 0
    assert "holds the run of another input or other options" in caplog.text
    assert json.loads((out / "dive0" / "summary.json").read_text())["input"] == f"video {str(other)!r}"
    assert (out / "dive0" / "summary.json").stat().st_mtime_ns != stamp


def test_a_worker_killed_mid_task_is_replaced_and_the_task_redone(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    long = tmp_path / "long.mp4"
    s = make_survey(image_wh=(192, 128), n_frames=300, onset=50, object_size_px=40, seed=21)
    write_video(long, (f.image for f in s), fps=10)
    out = tmp_path / "batch"
    proc = subprocess.Popen([sys.executable, "-m", "hybridfocus", "batch", str(long), "--out", str(out), "--workers", "1",
                             "--quiet", *OPTS, "--refine-samples", "20000"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    csv = out / "long" / "focus.csv"
    killed = None
    end = time.monotonic() + 180
    while time.monotonic() < end and proc.poll() is None and killed is None:
        if csv.exists() and len(csv.read_text().splitlines()) > 30:
            for pid in os.listdir("/proc"):
                if pid.isdigit():
                    try:
                        cmd = Path(f"/proc/{pid}/cmdline").read_bytes()
                        ppid = int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
                    except (OSError, ValueError, IndexError):
                        continue
                    if b"spawn" in cmd and ppid == proc.pid:
                        os.kill(int(pid), signal.SIGKILL)
                        killed = int(pid)
        time.sleep(0.05)
    log, _ = proc.communicate(timeout=240)
    assert killed is not None, "found no worker to kill"
    assert proc.returncode == 0, log[-3000:]
    index = json.loads((out / "index.json").read_text())
    assert index["records"][0]["status"] == "complete" and index["records"][0]["frames"] == 300


def test_inputs_finished_while_the_batch_stops_are_indexed_complete(inputs, tmp_path, monkeypatch, caplog):
    import dask.distributed

    good, _ = inputs

    def finish_then_interrupt(futures):
        dask.distributed.wait(list(futures))  # every input finished, none collected yet: then Ctrl-C
        raise KeyboardInterrupt
        yield  # a generator, as as_completed is

    monkeypatch.setattr(dask.distributed, "as_completed", finish_then_interrupt)
    out = tmp_path / "batch"
    assert main(["batch", str(good[0]), str(good[1]), "--out", str(out), "--workers", "2", *OPTS]) == 130
    index = json.loads((out / "index.json").read_text())
    assert [r["status"] for r in index["records"]] == ["complete", "complete"]
    assert not any(r["skipped"] for r in index["records"]) and index["complete"] == 2
    assert "interrupted" in caplog.text
