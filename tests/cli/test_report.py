"""report.html: written by `run` (also when interrupted) and by `hybridfocus report`, self-contained,
and checked in a real headless browser (Debian's chromium driven by Playwright)."""

from __future__ import annotations

import json
import re
import shutil

import numpy as np
import pytest

from hybridfocus.cli import main
from hybridfocus.cli._run import execute_run
from hybridfocus.io import open_source, write_video
from hybridfocus.pipeline import build_bottom_up_pipeline
from hybridfocus.sim.mixed import MixedScene
from hybridfocus.sim.underwater import make_survey

SECTIONS = ("run", "thumbnails", "novelty", "track", "score-map", "topics", "timings", "parameters")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    clip = d / "dive.mp4"
    s = make_survey(image_wh=(256, 192), n_frames=40, onset=12, object_size_px=64, drift_px=(2.0, 1.0), seed=4)
    write_video(clip, (f.image for f in s), fps=10)
    out = d / "out"
    assert main(["run", str(clip), "--out", str(out), "--focus", "bottom-up", "--refine-samples", "5000"]) == 0
    return out


def test_run_writes_a_self_contained_report(run_dir):
    page = (run_dir / "report.html").read_text()
    for sid in SECTIONS:
        assert f"id='{sid}'" in page, sid
    # nothing to fetch: every image is a data: URI, no script, no external style sheet or font
    assert not re.search(r"(src|href)\s*=\s*['\"](?!data:)", page)
    assert "<script" not in page and "@import" not in page and "url(" not in page
    assert page.count("data:image/jpeg;base64,") == 13  # the thumbnails and the topics' patches
    assert "complete" in page and "predictive_z" in page
    # topics.csv: one row per frame, the shares of each frame's words sum to 1
    import csv

    with open(run_dir / "topics.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:3] == ["frame", "t_s", "words"] and len(rows) == 41
    shares = np.array([[float(v) for v in r[3:]] for r in rows[1:]])
    assert shares.shape[1] == 8 and np.allclose(shares.sum(axis=1), 1.0, atol=1e-3)
    assert (run_dir / "topic_patches.png").stat().st_size > 1000


def test_report_command_and_an_interrupted_run(tmp_path, run_dir, caplog):
    copy = tmp_path / "copy"
    shutil.copytree(run_dir, copy)
    (copy / "report.html").unlink()
    assert main(["report", str(copy)]) == 0 and (copy / "report.html").exists()
    (tmp_path / "empty").mkdir()
    assert main(["report", str(tmp_path / "empty")]) == 2
    assert "no summary.json" in caplog.text
    assert main(["report", str(tmp_path / "missing")]) == 2
    assert "'" + str(tmp_path / "missing") + "' is not a folder" in caplog.text
    # a hybrid run stopped by Ctrl-C: `run` writes the report of what it did
    scene = MixedScene(n_frames=20, onset=6, seed=0)
    clip = tmp_path / "mixed.mp4"
    write_video(clip, (f.image for f in scene), fps=10)
    out = tmp_path / "stopped"
    from hybridfocus.cli._report import write_report

    calls = []

    def stop(frame, step):
        calls.append(frame.index)
        if frame.index == 12:
            raise KeyboardInterrupt

    with open_source(clip) as src, pytest.raises(KeyboardInterrupt):
        execute_run(src, out, build_bottom_up_pipeline(refine_samples=3000, warmup_s=0.3), video=True, progress=False,
                    on_step=stop)
    write_report(out)
    page = (out / "report.html").read_text()
    assert "interrupted" in page and page.count("data:image/jpeg;base64,") == 13
    assert len((out / "topics.csv").read_text().splitlines()) == 14  # header + the 13 frames done
    assert json.loads((out / "summary.json").read_text())["frames"] == 13


def test_report_in_a_headless_browser(run_dir, tmp_path):
    from playwright.sync_api import sync_playwright

    chromium = shutil.which("chromium")
    assert chromium, "no chromium: `make test` installs it (tools/install_browser.sh)"
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        try:
            page = browser.new_page(viewport={"width": 1200, "height": 900})
            errors, requests = [], []
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("request", lambda r: requests.append(r.url))
            page.goto((run_dir / "report.html").as_uri())
            page.wait_for_load_state("load")
            assert errors == []
            assert [u for u in requests if not u.startswith(("data:", "file:"))] == []
            assert [s.get_attribute("id") for s in page.query_selector_all("section")] == list(SECTIONS)
            # every image decoded (a broken data: URI has naturalWidth 0)
            widths = page.eval_on_selector_all("img", "els => els.map(e => e.naturalWidth)")
            assert len(widths) >= 16 and min(widths) > 0
            shot = tmp_path / "report.png"
            page.screenshot(path=str(shot))
        finally:
            browser.close()
    import cv2

    img = cv2.imread(str(shot))
    assert img is not None and img.std() > 20  # not blank


def test_thumbnails_without_an_overlay_show_the_frame_each_focus_was_found_in_from_any_folder(tmp_path, monkeypatch, caplog):
    from hybridfocus.cli._report import _thumbnails
    from hybridfocus.io import read_focus_csv

    s = make_survey(image_wh=(256, 192), n_frames=30, onset=8, object_size_px=64, drift_px=(3.0, 1.0), seed=5)
    (tmp_path / "in").mkdir()
    write_video(tmp_path / "in" / "dive.mp4", (f.image for f in s), fps=10)
    monkeypatch.chdir(tmp_path)
    assert main(["run", "in/dive.mp4", "--out", "out", "--focus", "bottom-up", "--no-video", "--refine-samples", "3000",
                 "--warmup-s", "0.3"]) == 0
    with open_source(tmp_path / "in" / "dive.mp4") as src:
        frames = [f.image for f in src]
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # the summary names the input relative to where `run` ran
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    focus = read_focus_csv(tmp_path / "out" / "focus.csv")
    thumbs = _thumbnails(tmp_path / "out", summary, focus)
    assert len(thumbs) >= 8 and all(row >= 1 for row, _, _ in thumbs)
    for row, _, img in thumbs:
        # row t's focus was found in frame t-1: that frame is shown (the ring aside)
        ring = np.zeros(img.shape[:2], bool)
        if np.isfinite(focus["x_px"][row]):
            yy, xx = np.mgrid[:img.shape[0], :img.shape[1]]
            ring = np.hypot(xx - focus["x_px"][row], yy - focus["y_px"][row]) < 12
        diff = np.abs(img.astype(int) - frames[row - 1].astype(int)).max(axis=2)
        assert diff[~ring].max() == 0, row
    assert main(["report", str(tmp_path / "out")]) == 0
    assert (tmp_path / "out" / "report.html").read_text().count("data:image/jpeg;base64,") >= 9
    summary["input_path"] = None  # as a run of before wrote it: the relative name is not found from here
    caplog.clear()
    assert _thumbnails(tmp_path / "out", summary, focus) == []
    assert "no thumbnails" in caplog.text and "in/dive.mp4" in caplog.text


def test_thumbnails_of_an_image_folder_run_without_an_overlay(tmp_path):
    import cv2

    from hybridfocus.cli._report import _thumbnails
    from hybridfocus.io import read_focus_csv

    s = make_survey(image_wh=(256, 192), n_frames=20, onset=6, object_size_px=64, drift_px=(3.0, 1.0), seed=6)
    folder = tmp_path / "frames"
    folder.mkdir()
    frames = [f.image for f in s]
    for i, img in enumerate(frames):
        cv2.imwrite(str(folder / f"{i:04d}.png"), img)
    out = tmp_path / "out"
    assert main(["run", str(folder), "--fps", "10", "--out", str(out), "--focus", "bottom-up", "--no-video",
                 "--refine-samples", "2000", "--warmup-s", "0.3"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    thumbs = _thumbnails(out, summary, read_focus_csv(out / "focus.csv"))
    assert len(thumbs) >= 8  # "no frames to show (... the input could not be read)" before
    for row, _, img in thumbs:
        assert np.count_nonzero(np.abs(img.astype(int) - frames[row - 1].astype(int)).max(axis=2)) < 0.05 * img[..., 0].size
