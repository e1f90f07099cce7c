"""`hybridfocus run` and `hybridfocus demo` end to end, on real encoded videos."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import cv2

from hybridfocus.cli import main  # noqa: E402
from hybridfocus.cli._run import execute_run  # noqa: E402
from hybridfocus.io import FOCUS_CSV_HEADER, open_source, probe_video, read_focus_csv, write_video  # noqa: E402
from hybridfocus.pipeline import build_bottom_up_pipeline  # noqa: E402
from hybridfocus.sim.underwater import make_survey  # noqa: E402

W, H = 192, 128


@pytest.fixture(scope="module")
def survey_video(tmp_path_factory):
    d = tmp_path_factory.mktemp("video")
    s = make_survey(image_wh=(W, H), n_frames=14, onset=8, object_size_px=48, drift_px=(2.0, 1.0), wobble_px=2.0, seed=2)
    path = d / "survey.mp4"
    write_video(path, (f.image for f in s), fps=10)
    return path


def run_cli(*argv):
    return main([str(a) for a in argv])


FAST = ("--budget-ms", "1", "--topics", "4", "--warmup-s", "0.3", "--cell-px", "32")


def test_run_writes_all_outputs(survey_video, tmp_path):
    out = tmp_path / "out"
    assert run_cli("run", survey_video, "--out", out, *FAST, "--focus", "bottom-up") == 0
    lines = (out / "focus.csv").read_text().splitlines()
    assert lines[0] == ",".join(FOCUS_CSV_HEADER)
    assert len(lines) == 15
    cols = read_focus_csv(out / "focus.csv")
    assert cols["frame"].tolist() == list(range(14))
    np.testing.assert_allclose(cols["t_s"], np.arange(14) / 10, atol=1e-3)
    assert set(cols["source"]) <= {"none", "bottom_up"}
    assert cols["source"][0] == "none"  # no previous frame yet
    has = cols["source"] == "bottom_up"
    assert np.isnan(cols["x_px"][~has]).all() and np.isfinite(cols["x_px"][has]).all()
    assert (cols["x0_px"][has] <= cols["x_px"][has]).all() and (cols["x_px"][has] <= cols["x1_px"][has]).all()
    with np.load(out / "perplexity.npz") as z:
        assert z["topic"].shape == (14, 4, 6) and z["topic"].dtype == np.float32
        assert z["t_s"].dtype == np.float64 and z["t_s"].shape == (14,)
        assert np.isnan(z["topic"][0]).all() and np.isfinite(z["topic"][1]).any()
    info = probe_video(out / "overlay.mp4")
    assert info["codec"] == "h264" and (info["width"], info["height"]) == (W, H)
    with open_source(out / "overlay.mp4") as src:
        assert sum(1 for _ in src) == 14
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "complete" and summary["frames"] == 14
    assert summary["fps_wall"] > 0 and set(summary["ms_per_frame"]) >= {"words", "fit", "refine", "perplexity", "focus", "total"}
    assert summary["parameters"]["topics"] == 4 and summary["parameters"]["focus"] == "bottom-up"


def test_run_no_video_and_max_frames(survey_video, tmp_path):
    out = tmp_path / "out"
    assert run_cli("run", survey_video, "--out", out, *FAST, "--no-video", "--max-frames", "5") == 0
    assert not (out / "overlay.mp4").exists()
    assert len((out / "focus.csv").read_text().splitlines()) == 6
    assert json.loads((out / "summary.json").read_text())["frames"] == 5


def test_image_folder_with_size_change_skips_it_and_an_error_mid_stream_keeps_outputs(tmp_path, caplog, survey_video):
    folder = tmp_path / "imgs"
    folder.mkdir()
    s = make_survey(image_wh=(W, H), n_frames=5, onset=3, object_size_px=48, seed=1)
    for f in s:
        cv2.imwrite(str(folder / f"{f.index:04d}.png"), f.image)
    cv2.imwrite(str(folder / "0005.png"), np.zeros((H, W + 32, 3), np.uint8))
    out = tmp_path / "out"
    assert run_cli("run", folder, "--out", out, "--fps", "5", *FAST) == 0
    assert "skipped image '0005.png': 224x128" in caplog.text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"] == 5 and summary["input_losses"]["skipped"] == 1

    def fail_at_four(frame, step):
        if frame.index == 4:
            raise RuntimeError("disk full")

    out2 = tmp_path / "out2"
    with open_source(survey_video) as src, pytest.raises(RuntimeError, match="disk full"):
        execute_run(src, out2, build_bottom_up_pipeline(n_topics=4, warmup_s=0.3), video=False, progress=False,
                    on_step=fail_at_four)
    assert len((out2 / "focus.csv").read_text().splitlines()) == 6  # header + 5 frames kept
    with np.load(out2 / "perplexity.npz") as z:
        assert z["topic"].shape[0] == 5
    summary = json.loads((out2 / "summary.json").read_text())
    assert summary["status"] == "error: disk full" and summary["frames"] == 5


def test_bad_inputs_exit_2(tmp_path, caplog):
    assert run_cli("run", tmp_path / "nope.mp4", "--out", tmp_path / "o") == 2
    assert "nope.mp4" in caplog.text and "does not exist" in caplog.text
    assert not (tmp_path / "o").exists()
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(b"\x00" * 2000)
    assert run_cli("run", junk, "--out", tmp_path / "o2") == 2
    assert "junk.mp4" in caplog.text
    folder = tmp_path / "imgs"
    folder.mkdir()
    cv2.imwrite(str(folder / "a.png"), np.zeros((H, W, 3), np.uint8))
    assert run_cli("run", folder, "--out", tmp_path / "o3") == 2
    assert "--fps" in caplog.text
    empty = tmp_path / "empty"
    empty.mkdir()
    assert run_cli("run", empty, "--out", tmp_path / "o4", "--fps", "5") == 2
    assert "no images" in caplog.text


def test_focus_modes(survey_video, tmp_path, caplog):
    assert run_cli("run", survey_video, "--out", tmp_path / "o", "--focus", "magic") == 2
    assert "hybrid" in caplog.text and "bottom-up" in caplog.text
    assert run_cli("run", survey_video, "--out", tmp_path / "o", "--topics", "1") == 2


def test_topic_priors_reach_the_model(survey_video, tmp_path, caplog):
    from hybridfocus.cli import build_parser
    from hybridfocus.cli._run import FOCUS_BUILDERS

    args = build_parser().parse_args(["run", str(survey_video), "--out", str(tmp_path), "--alpha", "0.5", "--beta", "0.3"])
    model = FOCUS_BUILDERS["bottom-up"](args).model
    assert (model.alpha, model.beta) == (0.5, 0.3)
    for bad in (("--beta", "0"), ("--alpha", "nan"), ("--beta", "-1")):
        caplog.clear()
        assert run_cli("run", survey_video, "--out", tmp_path / "o", *bad) == 2
        assert bad[0] in caplog.text and "> 0" in caplog.text


def test_interrupt_keeps_outputs(survey_video, tmp_path):
    calls = []

    def stop_after_three(frame, step):
        calls.append(frame.index)
        if len(calls) == 3:
            raise KeyboardInterrupt

    pipe = build_bottom_up_pipeline(n_topics=4, budget_ms=1.0, warmup_s=0.3)
    out = tmp_path / "out"
    with open_source(survey_video) as src, pytest.raises(KeyboardInterrupt):
        execute_run(src, out, pipe, video=True, progress=False, on_step=stop_after_three)
    assert len((out / "focus.csv").read_text().splitlines()) == 4
    with np.load(out / "perplexity.npz") as z:
        assert z["topic"].shape[0] == 3
    assert json.loads((out / "summary.json").read_text())["status"] == "interrupted"
    with open_source(out / "overlay.mp4") as src:
        assert sum(1 for _ in src) == 3


def test_a_writer_failing_to_close_costs_neither_the_summary_nor_the_other_outputs(survey_video, tmp_path):
    class BrokenSink:
        name = "broken"
        outputs: dict = {}

        def write(self, frame, result):
            pass

        def close(self, status):
            raise OSError("disk full")

    out = tmp_path / "out"
    with open_source(survey_video) as src, pytest.raises(OSError, match="disk full"):
        execute_run(src, out, build_bottom_up_pipeline(n_topics=4, warmup_s=0.3), video=True, progress=False,
                    sinks=[BrokenSink()])
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "error: closing the broken: disk full" and s["frames"] == 14
    assert (out / "topic_patches.png").exists()  # the topic sink closed too
    with open_source(out / "overlay.mp4") as src:
        assert sum(1 for _ in src) == 14


def test_a_recording_target_that_is_a_folder_is_refused_before_the_run(survey_video, tmp_path, caplog):
    (tmp_path / "rr").mkdir()
    for flag in ("--rerun", "--mcap"):
        assert run_cli("run", survey_video, "--out", tmp_path / "o", "--no-video", flag, tmp_path / "rr") == 2
        assert "is a folder; give a file name" in caplog.text
        assert run_cli("run", survey_video, "--out", tmp_path / "o", "--no-video", flag, "/dev/null") == 2
        assert "is not a regular file (a device, a pipe?)" in caplog.text  # it would have been replaced by the file
    assert not (tmp_path / "o" / "summary.json").exists()


def test_demo_small(tmp_path):
    out = tmp_path / "demo"
    rc = run_cli("demo", "--out", out, "--frames", "16", "--onset", "8", "--size", "192x128", "--budget-ms", "1", "--warmup-s", "0.4")
    assert rc == 0
    for name in ("survey.mp4", "truth.csv", "focus.csv", "perplexity.npz", "summary.json", "overlay.mp4"):
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"] == 16 and summary["demo"]["frames_with_object"] >= 1
    # the default preset, the one bench/novelty.py chose
    assert summary["parameters"]["preset"] == "novelty" and "predictive" in summary["pipeline"]
    assert probe_video(out / "survey.mp4")["codec"] == "h264"


def test_demo_onset_follows_frames_and_bad_survey_rates_are_named(tmp_path, caplog):
    out = tmp_path / "demo"  # "--onset must be in [0, --frames), got 50" for a flag never given, before
    assert run_cli("demo", "--out", out, "--frames", "12", "--size", "192x128", "--budget-ms", "1", "--warmup-s", "0.3") == 0
    truth = (out / "truth.csv").read_text().splitlines()[1:]
    visible = [row.split(",")[2] == "1" for row in truth]
    assert len(truth) == 12 and not visible[0] and visible[-1]  # it drifts in about frame 5 of 12
    assert run_cli("demo", "--out", tmp_path / "d2", "--survey-fps", "1e-9") == 2  # a BrokenPipe from ffmpeg before
    assert "--survey-fps must be in [0.5, 240]" in caplog.text


def test_run_shorter_than_warmup_warns(survey_video, tmp_path, caplog):
    out = tmp_path / "out"
    with caplog.at_level("WARNING"):
        assert run_cli("run", survey_video, "--out", out, "--budget-ms", "1", "--topics", "4", "--warmup-s", "60",
                       "--no-video", "--focus", "bottom-up") == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames_with_focus"] == 0 and summary["stream_s"] == pytest.approx(1.3, abs=0.01)
    assert "less than the 60.0 s warm-up" in caplog.text


def test_a_folder_with_one_bad_image_runs_and_reports_the_loss(tmp_path):
    folder = tmp_path / "imgs"
    folder.mkdir()
    s = make_survey(image_wh=(W, H), n_frames=8, onset=4, object_size_px=40, seed=3)
    for f in s:
        cv2.imwrite(str(folder / f"{f.index:03d}.png"), f.image)
    (folder / "004.png").write_bytes(b"truncated")
    out = tmp_path / "out"
    assert run_cli("run", folder, "--out", out, "--fps", "10", *FAST, "--focus", "bottom-up", "--no-video") == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "complete" and summary["frames"] == 7
    assert summary["input_losses"]["skipped"] == 1 and summary["input_losses"]["items"][0]["what"] == "image '004.png'"
    assert read_focus_csv(out / "focus.csv")["t_s"].tolist()[4] == pytest.approx(0.5)  # 004 left its slot empty
