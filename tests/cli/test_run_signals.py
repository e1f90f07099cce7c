"""A real `hybridfocus run` process stopped from outside: SIGTERM is handled like Ctrl-C
(outputs closed, summary written, exit status 143); after kill -9 the per-frame records of
the score maps are still on disk and read back."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from hybridfocus.io import partial_path_of, read_focus_csv, read_perplexity, write_video
from hybridfocus.sim.underwater import make_survey


@pytest.fixture(scope="module")
def long_video(tmp_path_factory):
    path = tmp_path_factory.mktemp("video") / "long.mp4"
    s = make_survey(image_wh=(160, 120), n_frames=400, onset=50, object_size_px=40, drift_px=(1.0, 0.5), seed=4)
    write_video(path, (f.image for f in s), fps=10)
    return path


def _start(video, out):
    cmd = [sys.executable, "-m", "hybridfocus", "run", str(video), "--out", str(out), "--focus", "bottom-up", "--no-video",
           "--refine-samples", "20000"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"))
    csv = out / "focus.csv"
    end = time.monotonic() + 120
    while time.monotonic() < end and proc.poll() is None:
        if csv.exists() and len(csv.read_text().splitlines()) > 20:
            return proc
        time.sleep(0.05)
    proc.kill()
    pytest.fail(f"the run did not get going: {proc.communicate()[0][-2000:]}")


def test_sigterm_closes_outputs_like_ctrl_c(long_video, tmp_path):
    out = tmp_path / "out"
    proc = _start(long_video, out)
    proc.send_signal(signal.SIGTERM)
    log, _ = proc.communicate(timeout=60)
    assert proc.returncode == 143, log[-2000:]
    assert "terminated (SIGTERM)" in log
    summary = json.loads((out / "summary.json").read_text())
    rows = read_focus_csv(out / "focus.csv")["frame"].size
    assert summary["status"] == "interrupted" and 20 <= summary["frames"] < 400
    with np.load(out / "perplexity.npz") as z:
        assert z["topic"].shape[0] == rows == summary["frames"]
    assert not partial_path_of(out / "perplexity.npz").exists()
    assert "interrupted" in (out / "report.html").read_text()  # the report of what it did


def test_kill_9_leaves_readable_records(long_video, tmp_path):
    out = tmp_path / "out"
    proc = _start(long_video, out)
    proc.kill()
    proc.communicate(timeout=60)
    assert not (out / "perplexity.npz").exists()
    back = read_perplexity(out)
    rows = read_focus_csv(out / "focus.csv")
    assert back["recovered"] and back["kind"] == "predictive_z"
    # every map on disk belongs to a row of focus.csv, at most a frame apart (the kill lands between the two writes)
    n = back["topic"].shape[0]
    assert n >= 19 and abs(n - rows["frame"].size) <= 1
    k = min(n, rows["frame"].size)
    np.testing.assert_allclose(back["t_s"][:k], rows["t_s"][:k], atol=1e-6)


def test_a_frames_records_are_not_split_by_a_signal():
    """A signal that lands while one frame's records are written is raised after them, not among
    them, and none is lost; outside the block and after the run the handlers are as before."""
    from hybridfocus.cli import Terminated, _on_sigterm
    from hybridfocus.cli._runner import _RecordGuard

    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    # the handlers the guard falls back to, whatever earlier tests of the session left
    previous_int = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        guard = _RecordGuard().install()
        written = []
        # to the main thread itself: a signal sent to the process may be taken by another thread
        # (numba's, onnxruntime's, a decoder's), and the main thread then sees it only when its
        # sleep ends, so "at once" would not be tested
        main = threading.main_thread().ident
        with pytest.raises(Terminated):
            with guard:
                signal.pthread_kill(main, signal.SIGTERM)
                time.sleep(0.05)  # a handler not deferred would have raised by now
                written.append("csv")
                written.append("npz")
        assert written == ["csv", "npz"]
        with pytest.raises(KeyboardInterrupt):  # outside the block a signal is raised at once
            signal.pthread_kill(main, signal.SIGINT)
            time.sleep(0.05)
        guard.uninstall()
        assert signal.getsignal(signal.SIGTERM) is _on_sigterm
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGTERM, previous)
        signal.signal(signal.SIGINT, previous_int)
