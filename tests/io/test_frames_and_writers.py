"""Frame sources and run-output writers, on real encoded files."""

from __future__ import annotations

import json

import numpy as np
import pytest

import cv2

from hybridfocus.io import (  # noqa: E402
    FOCUS_CSV_HEADER,
    FocusCsvWriter,
    FrameSourceError,
    H264Writer,
    PerplexityNpzWriter,
    partial_path_of,
    read_perplexity,
    open_source,
    probe_video,
    read_focus_csv,
    write_json_atomic,
    write_video,
)
from hybridfocus.types import FocusPoint  # noqa: E402


def frames(n, w=96, h=64):
    out = []
    for i in range(n):
        img = np.full((h, w, 3), 40, np.uint8)
        img[:, (i * 7) % w : (i * 7) % w + 12] = (30, 200, 90)
        out.append(img)
    return out


def test_h264_roundtrip_with_container_timestamps(tmp_path):
    path = tmp_path / "v.mp4"
    assert write_video(path, frames(8), fps=12.5) == 8
    info = probe_video(path)
    assert info["codec"] == "h264" and info["pix_fmt"] == "yuv420p"
    assert (info["width"], info["height"]) == (96, 64)
    with open_source(path) as src:
        got = list(src)
    assert [f.index for f in got] == list(range(8))
    np.testing.assert_allclose([f.stamp_ns for f in got], np.arange(8) * 80_000_000, atol=1_000_000)
    assert got[0].image.shape == (64, 96, 3) and got[0].image.dtype == np.uint8
    assert src.image_wh == (96, 64)


def test_fps_overrides_and_max_frames(tmp_path):
    path = tmp_path / "v.mp4"
    write_video(path, frames(6), fps=25)
    with open_source(str(path), fps=2.0, max_frames=3) as src:
        got = list(src)
    assert [f.stamp_ns for f in got] == [0, 500_000_000, 1_000_000_000]


def test_odd_size_is_padded(tmp_path):
    path = tmp_path / "odd.mp4"
    write_video(path, frames(3, 95, 63), fps=10)
    info = probe_video(path)
    assert (info["width"], info["height"]) == (96, 64)


def test_truncated_fragmented_mp4_still_readable(tmp_path):
    path = tmp_path / "v.mp4"
    w = H264Writer(path, fps=10)
    for f in frames(30):
        w.write(f)
    w.close()
    data = path.read_bytes()
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(data[: int(len(data) * 0.7)])
    with open_source(cut) as src:
        n = sum(1 for _ in src)
    assert n >= 1


def test_image_folder_sorted_and_converted(tmp_path):
    for i, img in enumerate(frames(3)):
        gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        cv2.imwrite(str(tmp_path / f"img_{i:03d}.png"), gray if i == 1 else img)
    (tmp_path / "notes.txt").write_text("not an image")
    with open_source(tmp_path, fps=10) as src:
        got = list(src)
    assert len(got) == 3 and all(f.image.shape == (64, 96, 3) for f in got)
    assert got[2].stamp_ns == 200_000_000
    np.testing.assert_array_equal(got[0].image, frames(3)[0])


def test_image_folder_needs_fps(tmp_path):
    cv2.imwrite(str(tmp_path / "a.png"), frames(1)[0])
    with pytest.raises(FrameSourceError, match="--fps"):
        open_source(tmp_path)


def test_an_odd_sized_or_corrupt_image_among_good_ones_is_skipped_and_reported(tmp_path, caplog):
    good = frames(4)
    for i, name in enumerate(("a", "c", "e", "f")):
        cv2.imwrite(str(tmp_path / f"{name}.png"), good[i])
    cv2.imwrite(str(tmp_path / "b.png"), frames(1, 80, 64)[0])  # odd size
    (tmp_path / "d.png").write_bytes(b"\x89PNG garbage")  # corrupt
    src = open_source(tmp_path, fps=5)
    got = list(src)
    assert [f.index for f in got] == [0, 1, 2, 3]
    # each image keeps its time slot (file i at i / fps)
    assert [f.stamp_ns for f in got] == [0, 400_000_000, 800_000_000, 1_000_000_000]
    np.testing.assert_array_equal(got[1].image, good[1])
    assert src.losses["skipped"] == 2
    assert [x["what"] for x in src.losses["items"]] == ["image 'b.png'", "image 'd.png'"]
    assert "80x64, but the stream is 96x64" in src.losses["items"][0]["why"]
    assert "b.png" in caplog.text and "d.png" in caplog.text


def test_size_change_mid_video_stops_with_a_clear_error(tmp_path):
    from hybridfocus.io.frames import FrameSource

    class TwoSizes(FrameSource):
        name = "two-size stream"

        def _frames(self):
            yield 0, frames(1)[0]
            yield 1, frames(1, 80, 64)[0]

    it = iter(TwoSizes())
    next(it)
    with pytest.raises(FrameSourceError, match=r"frame 1 is 80x64 .* 96x64"):
        next(it)


def test_bad_inputs(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        open_source(tmp_path / "missing.mp4")
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(b"this is not a video" * 10)
    with pytest.raises(FrameSourceError, match="junk.mp4"):
        with open_source(junk) as src:
            list(src)
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(FrameSourceError, match="no images"):
        open_source(empty, fps=10)
    corrupt = tmp_path / "corrupt"
    corrupt.mkdir()
    (corrupt / "a.png").write_bytes(b"garbage")
    with pytest.raises(FrameSourceError, match=r"zero frames \(1 skipped, first image 'a.png': corrupt"):
        list(open_source(corrupt, fps=10))
    with pytest.raises(ValueError, match="fps"):
        open_source(empty, fps=-1)


def test_focus_csv(tmp_path):
    path = tmp_path / "focus.csv"
    with FocusCsvWriter(path) as w:
        w.write(0, 0.0, FocusPoint.none(0))
        # flushed per row: readable before close
        assert path.read_text().count("\n") == 2
        w.write(1, 0.1, FocusPoint(np.array([10.5, 20.25]), 3.5, "bottom_up", 100, box_xyxy_px=np.array([0, 0, 32, 64.0])), novelty=5.25)
    text = path.read_text().splitlines()
    # the bottom-up columns, the hybrid focus's label,decision (empty in bottom-up mode), the novelty
    assert text[0] == "frame,t_s,x_px,y_px,score,source,x0_px,y0_px,x1_px,y1_px,label,decision,novelty"
    assert text[1] == "0,0.000000,,,0,none,,,,,,,"
    cols = read_focus_csv(path)
    assert list(cols) == list(FOCUS_CSV_HEADER)
    assert np.isnan(cols["x_px"][0]) and cols["x_px"][1] == 10.5 and cols["y1_px"][1] == 64
    assert np.isnan(cols["novelty"][0]) and cols["novelty"][1] == 5.25
    assert cols["source"].tolist() == ["none", "bottom_up"]


def test_perplexity_npz_appends_records_then_streams_the_npz(tmp_path):
    path = tmp_path / "perplexity.npz"
    w = PerplexityNpzWriter(path, kind="predictive_z")
    part = partial_path_of(path)
    w.append(np.ones((2, 3)), 0.0, novelty=1.5)
    m = np.full((2, 3), np.nan)
    m[0, 0] = 5
    w.append(m, 0.5)
    # while the run goes on: no npz yet, the records are on disk and readable
    assert not path.exists() and part.exists()
    size = part.stat().st_size
    back = read_perplexity(tmp_path)
    assert back["recovered"] and back["kind"] == "predictive_z" and back["topic"].shape == (2, 2, 3)
    w.append(np.zeros((2, 3)), 1.0)
    assert part.stat().st_size - size == 12 + 4 * 6  # appended, not rewritten: one record per frame
    with pytest.raises(ValueError, match="shape changed"):
        w.append(np.zeros((3, 3)), 1.5)
    w.close()
    assert [p.name for p in tmp_path.iterdir()] == ["perplexity.npz"]
    with np.load(path) as z:
        assert z["topic"].shape == (3, 2, 3) and z["topic"].dtype == np.float32
        assert z["t_s"].dtype == np.float64 and z["t_s"].tolist() == [0.0, 0.5, 1.0]
        assert str(z["kind"]) == "predictive_z" and z["novelty"][0] == 1.5 and np.isnan(z["novelty"][1])
        np.testing.assert_array_equal(z["topic"][1], m.astype(np.float32))
    assert read_perplexity(path)["recovered"] is False


def test_perplexity_npz_of_many_frames_streams_in_chunks(tmp_path):
    rng = np.random.default_rng(0)
    maps = rng.random((700, 4, 5)).astype(np.float32)  # more than one chunk of records
    with PerplexityNpzWriter(tmp_path / "p.npz") as w:
        for i, v in enumerate(maps):
            w.append(v, i * 0.1, novelty=float(i))
    with np.load(tmp_path / "p.npz") as z:
        np.testing.assert_array_equal(z["topic"], maps)
        assert z["novelty"][-1] == 699 and z["t_s"].shape == (700,)


def test_a_killed_run_leaves_records_that_read_back_without_the_torn_one(tmp_path):
    path = tmp_path / "perplexity.npz"
    w = PerplexityNpzWriter(path)
    for i in range(4):
        w.append(np.full((3, 2), float(i)), i * 0.1)
    w._fh.close()  # the process dies: the OS closes its file, close() never runs
    part = partial_path_of(path)
    with open(part, "ab") as fh:  # the process died in the middle of a record
        fh.write(b"\x00" * 7)
    back = read_perplexity(path)
    assert back["recovered"] and back["topic"].shape == (4, 3, 2) and back["topic"][3, 0, 0] == 3.0
    part.write_bytes(b"garbage!" * 10)
    with pytest.raises(ValueError, match="not a hybridfocus perplexity record file"):
        read_perplexity(path)
    with pytest.raises(FileNotFoundError, match="run folder"):
        read_perplexity(tmp_path / "elsewhere")


def test_json_atomic(tmp_path):
    p = write_json_atomic(tmp_path / "s" / "summary.json", {"a": np.float32(1.5), "b": np.arange(3), "c": float("nan")})
    assert json.loads(p.read_text()) == {"a": 1.5, "b": [0, 1, 2], "c": None}


def test_missing_camera_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # "7" must not name a file here
    with pytest.raises(FrameSourceError, match="camera 7"):
        open_source("7")


def test_atomic_files_get_normal_permissions(tmp_path):
    import os
    import stat

    umask = os.umask(0o022)
    os.umask(umask)
    p = write_json_atomic(tmp_path / "s.json", {})
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~umask


def test_a_cut_off_video_gives_its_whole_frames_and_says_what_was_lost(tmp_path, caplog):
    rng = np.random.default_rng(0)
    imgs = [rng.integers(0, 255, (120, 160, 3), dtype=np.uint8) for _ in range(60)]
    path = tmp_path / "v.mp4"
    write_video(path, imgs, fps=10)
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(path.read_bytes()[: int(0.7 * path.stat().st_size)])
    src = open_source(cut)
    got = list(src)
    assert 20 < len(got) < 60  # fragmented MP4: the fragments before the cut decode
    assert src.losses["skipped"] == 1 and src.losses["items"][0]["what"] == "the end of the video"
    assert "cut.mp4" in caplog.text and "cut off or damaged" in caplog.text
    whole = open_source(path)
    assert len(list(whole)) == 60 and whole.losses["skipped"] == 0


def test_a_12_bit_camera_s_frames_use_the_8_bit_range_with_one_shift_for_the_stream(tmp_path):
    import cv2

    from hybridfocus.io.frames import ImageFolderSource, shift_for_16bit, to_bgr

    rng = np.random.default_rng(0)
    ramp = np.tile(np.linspace(0, 4095, 64).astype(np.uint16), (48, 1))  # a 12-bit sensor in 16-bit words
    folder = tmp_path / "thermal"
    folder.mkdir()
    cv2.imwrite(str(folder / "000.png"), np.zeros_like(ramp))  # no signal yet: decides nothing
    cv2.imwrite(str(folder / "001.png"), ramp)
    cv2.imwrite(str(folder / "002.png"), np.minimum(ramp.astype(np.int64) * 2, 65535).astype(np.uint16))
    cv2.imwrite(str(folder / "003.png"), (ramp // 2 + rng.integers(0, 2, ramp.shape)).astype(np.uint16))
    frames = [f.image for f in ImageFolderSource(folder, fps=5)]
    assert [int(f.max()) for f in frames] == [0, 255, 255, 128]  # high byte: 0, 15, 31, 8
    assert (frames[2][:, 32:] == 255).all()  # brighter than the first frame with signal: saturated, not rescaled
    np.testing.assert_array_equal(frames[1][:, :, 0], (ramp >> 4).astype(np.uint8))
    assert shift_for_16bit(np.zeros((2, 2), np.uint16)) is None and shift_for_16bit(np.full((2, 2), 65535, np.uint16)) == 8
    np.testing.assert_array_equal(to_bgr(np.full((2, 2), 0xABCD, np.uint16), "x")[..., 0], 0xAB)  # the default: high byte
