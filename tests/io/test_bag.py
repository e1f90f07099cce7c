"""Frames from real ROS 1 bags, ROS 2 bags (sqlite3 and MCAP storage) and bare MCAP files,
written here with rosbags / mcap and read back through ``open_source``."""

from __future__ import annotations

import json

import numpy as np
import pytest

import cv2
from mcap.writer import Writer as McapWriter
from rosbags.rosbag1 import Writer as Bag1Writer
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Bag2Writer
from rosbags.typesys import Stores, get_typestore

from hybridfocus.cli import main
from hybridfocus.io import BagSource, FrameSourceError, is_bag, open_source, read_focus_csv
from hybridfocus.io.bag import image_from_msg
from hybridfocus.sim.underwater import make_survey

TS2 = get_typestore(Stores.LATEST)
TS1 = get_typestore(Stores.ROS1_NOETIC)
IMG, CIMG = "sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage"
W, H = 96, 64


def frames_bgr(n=5, seed=0):
    rng = np.random.default_rng(seed)
    return [rng.integers(0, 256, (H, W, 3), dtype=np.uint8) for _ in range(n)]


def header(ts, stamp_ns, ros1):
    T = ts.types["builtin_interfaces/msg/Time"]
    Hd = ts.types["std_msgs/msg/Header"]
    t = T(sec=int(stamp_ns // 1_000_000_000), nanosec=int(stamp_ns % 1_000_000_000))
    return Hd(seq=0, stamp=t, frame_id="cam") if ros1 else Hd(stamp=t, frame_id="cam")


def image_msg(ts, img, stamp_ns, encoding="bgr8", ros1=False, pad=0, bigendian=False):
    """sensor_msgs/Image of ``img`` in ``encoding``, rows padded by ``pad`` bytes."""
    if encoding == "rgb8":
        img = img[:, :, ::-1]
    elif encoding in ("mono8", "mono16"):
        img = img[:, :, :1] if img.ndim == 3 else img[:, :, None]
    arr = np.ascontiguousarray(img)
    if bigendian:
        arr = arr.astype(">u2")
    rows = arr.reshape(arr.shape[0], -1).view(np.uint8)
    rows = np.concatenate([rows, np.zeros((rows.shape[0], pad), np.uint8)], 1)
    return ts.types[IMG](header=header(ts, stamp_ns, ros1), height=arr.shape[0], width=arr.shape[1], encoding=encoding,
                         is_bigendian=int(bigendian), step=rows.shape[1], data=rows.ravel())


def compressed_msg(ts, img, stamp_ns, ros1=False, ext=".png"):
    ok, buf = cv2.imencode(ext, img)
    assert ok
    return ts.types[CIMG](header=header(ts, stamp_ns, ros1), format=ext[1:], data=buf.ravel())


def stamps(n, t0=1_700_000_000_000_000_000, dt=100_000_000):
    return [t0 + i * dt for i in range(n)]


def write_bag1(path, topics):
    """topics: {topic: (msgtype, [msg], [log_ns])}; plus a non-image topic."""
    with Bag1Writer(path) as w:
        for topic, (msgtype, msgs, logs) in topics.items():
            conn = w.add_connection(topic, msgtype, typestore=TS1)
            for m, t in zip(msgs, logs):
                w.write(conn, t, TS1.serialize_ros1(m, msgtype))
        conn = w.add_connection("/chatter", "std_msgs/msg/String", typestore=TS1)
        w.write(conn, 1, TS1.serialize_ros1(TS1.types["std_msgs/msg/String"](data="hi"), "std_msgs/msg/String"))


def read_all(src):
    with src:
        return [(f.index, f.stamp_ns, f.image) for f in src]


def test_ros1_bag_raw_and_compressed_topics(tmp_path):
    imgs, st = frames_bgr(5), stamps(5)
    path = tmp_path / "run.bag"
    write_bag1(path, {
        "/cam/image_raw": (IMG, [image_msg(TS1, im, s, ros1=True, pad=4) for im, s in zip(imgs, st)], st),
        "/cam/image_raw/compressed": (CIMG, [compressed_msg(TS1, im, s, ros1=True) for im, s in zip(imgs, st)], st),
    })
    assert is_bag(path)
    with pytest.raises(FrameSourceError, match="several image topics.*--topic"):
        open_source(path)
    got = read_all(open_source(path, topic="/cam/image_raw"))
    assert [g[0] for g in got] == list(range(5))
    assert [g[1] for g in got] == [s - st[0] for s in st]  # header stamps, from the first frame
    for (_, _, im), ref in zip(got, imgs):
        np.testing.assert_array_equal(im, ref)  # row padding (step) skipped
    comp = read_all(open_source(path, topic="/cam/image_raw/compressed"))
    for (_, _, im), ref in zip(comp, imgs):
        np.testing.assert_array_equal(im, ref)  # PNG is lossless
    src = open_source(path, topic="/cam/image_raw", max_frames=3)
    assert isinstance(src, BagSource) and src.frame_count == 3
    with pytest.raises(FrameSourceError, match="no image topic '/nope'.*/cam/image_raw"):
        open_source(path, topic="/nope")


@pytest.mark.parametrize("storage", [StoragePlugin.SQLITE3, StoragePlugin.MCAP])
def test_ros2_bag_folder(tmp_path, storage):
    imgs, st = frames_bgr(4, 1), stamps(4)
    path = tmp_path / "bag2"
    with Bag2Writer(path, version=9, storage_plugin=storage) as w:
        conn = w.add_connection("/camera/color", IMG, typestore=TS2)
        for im, s in zip(imgs, st):
            w.write(conn, s + 5_000_000, TS2.serialize_cdr(image_msg(TS2, im, s, "rgb8"), IMG))
    assert is_bag(path)
    got = read_all(open_source(path))  # the only image topic
    assert [g[1] for g in got] == [s - st[0] for s in st]
    for (_, _, im), ref in zip(got, imgs):
        np.testing.assert_array_equal(im, ref)  # rgb8 -> BGR


def write_mcap(path, msgs, logs, msgtype=IMG, encoding="cdr", topic="/cam"):
    with open(path, "wb") as fh:
        w = McapWriter(fh)
        w.start()
        ros1 = encoding == "ros1"
        ts = TS1 if ros1 else TS2
        msgdef = ts.generate_msgdef(msgtype, ros_version=1 if ros1 else 2)[0]
        sid = w.register_schema(name=msgtype.replace("/msg/", "/") if ros1 else msgtype,
                                encoding="ros1msg" if ros1 else "ros2msg", data=msgdef.encode())
        cid = w.register_channel(topic=topic, message_encoding=encoding, schema_id=sid)
        for m, t in zip(msgs, logs):
            data = ts.serialize_ros1(m, msgtype) if ros1 else ts.serialize_cdr(m, msgtype)
            w.add_message(cid, log_time=t, data=bytes(data), publish_time=t)
        w.finish()


@pytest.mark.parametrize("encoding", ["cdr", "ros1"])
def test_bare_mcap_file(tmp_path, encoding):
    ros1 = encoding == "ros1"
    ts = TS1 if ros1 else TS2
    imgs, st = frames_bgr(4, 2), stamps(4)
    grey = [im[:, :, 1] for im in imgs]
    # zero header stamps: the log time is used
    msgs = [image_msg(ts, g, 0, "mono8", ros1=ros1) for g in grey]
    path = tmp_path / "cam.mcap"
    write_mcap(path, msgs, st, encoding=encoding)
    src = open_source(path)
    assert src.frame_count == 4
    got = read_all(src)
    assert [g[1] for g in got] == [s - st[0] for s in st]
    for (_, _, im), ref in zip(got, grey):
        assert im.shape == (H, W, 3)
        np.testing.assert_array_equal(im[:, :, 0], ref)  # grey to BGR


def test_sixteen_bit_and_yuv_and_bayer_encodings():
    rng = np.random.default_rng(3)
    depth = rng.integers(0, 65536, (H, W), dtype=np.uint16)
    for big in (False, True):
        m = image_msg(TS2, depth, 1, "mono16", bigendian=big)
        np.testing.assert_array_equal(image_from_msg(m, "m"), depth)
    # a flat colour survives YUV 4:2:2 and Bayer demosaicing
    bgr = np.full((H, W, 3), (40, 120, 200), np.uint8)
    b, g, r = 40, 120, 200  # BT.601 video range, as cameras send 4:2:2
    y, u, v = 16 + 0.257 * r + 0.504 * g + 0.098 * b, 128 - 0.148 * r - 0.291 * g + 0.439 * b, 128 + 0.439 * r - 0.368 * g - 0.071 * b
    uyvy = np.empty((H, W, 2), np.uint8)
    uyvy[:, :, 1] = round(y)
    uyvy[:, 0::2, 0] = round(u)
    uyvy[:, 1::2, 0] = round(v)
    m = TS2.types[IMG](header=header(TS2, 1, False), height=H, width=W, encoding="uyvy", is_bigendian=0, step=2 * W,
                       data=uyvy.ravel())
    assert np.abs(image_from_msg(m, "m").astype(int) - bgr).max() <= 3
    mosaic = np.empty((H, W), np.uint8)  # RGGB: R at (even, even), B at (odd, odd)
    mosaic[0::2, 0::2], mosaic[0::2, 1::2], mosaic[1::2, 0::2], mosaic[1::2, 1::2] = 200, 120, 120, 40
    m = TS2.types[IMG](header=header(TS2, 1, False), height=H, width=W, encoding="bayer_rggb8", is_bigendian=0, step=W,
                       data=mosaic.ravel())
    out = image_from_msg(m, "m")[4:-4, 4:-4]
    assert np.abs(out.astype(int) - (40, 120, 200)).max() <= 2  # B, G, R
    # an odd width cannot be 4:2:2 (OpenCV's assertion before), a row step shorter than a row is named as such
    odd = TS2.types[IMG](header=header(TS2, 1, False), height=H, width=W - 1, encoding="uyvy", is_bigendian=0,
                         step=2 * (W - 1), data=uyvy[:, :-1].ravel())
    with pytest.raises(FrameSourceError, match="width must be even"):
        image_from_msg(odd, "m")
    short = TS2.types[IMG](header=header(TS2, 1, False), height=H, width=W, encoding="uyvy", is_bigendian=0, step=W,
                           data=uyvy.ravel())
    with pytest.raises(FrameSourceError, match=f"needs a row step of at least {2 * W} bytes, the message says {W}"):
        image_from_msg(short, "m")


def test_damaged_inputs_name_what_is_wrong(tmp_path):
    imgs, st = frames_bgr(3), stamps(3)
    good = [image_msg(TS1, im, s, ros1=True) for im, s in zip(imgs, st)]
    short = image_msg(TS1, imgs[0], st[2], ros1=True)
    short.data = short.data[:100]
    path = tmp_path / "short.bag"
    write_bag1(path, {"/cam": (IMG, good[:2] + [short], st)})
    src = open_source(path)
    with src, pytest.raises(FrameSourceError, match=r"message 2: .*needs .* bytes but the message holds 100"):
        frames = []
        for f in src:
            frames.append(f)
    assert len(frames) == 2  # frames before the damaged one were delivered
    odd = image_msg(TS1, imgs[0], st[0], ros1=True)
    odd.encoding = "32FC1"
    write_bag1(tmp_path / "odd.bag", {"/cam": (IMG, [odd], st[:1])})
    with pytest.raises(FrameSourceError, match="encoding '32FC1' is not supported"):
        read_all(open_source(tmp_path / "odd.bag"))
    cut = tmp_path / "cut.bag"
    cut.write_bytes(path.read_bytes()[:200])
    with pytest.raises(FrameSourceError, match="cut.bag.*cannot be read"):
        open_source(cut)
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    with pytest.raises(FrameSourceError, match="junk.mcap.*cannot be read"):
        open_source(junk)
    write_bag1(tmp_path / "none.bag", {})
    with pytest.raises(FrameSourceError, match="no sensor_msgs/Image.*topics: /chatter"):
        open_source(tmp_path / "none.bag")
    with pytest.raises(ValueError, match="topic .* only applies to ROS bags"):
        open_source(tmp_path, topic="/cam")


def test_run_on_a_bag(tmp_path):
    survey = make_survey(image_wh=(192, 128), n_frames=12, onset=6, object_size_px=40, seed=4)
    imgs = [f.image for f in survey]
    st = stamps(12, dt=200_000_000)  # 5 frames/s in the header stamps
    path = tmp_path / "survey.bag"
    write_bag1(path, {"/camera/image_raw": (IMG, [image_msg(TS1, im, s, ros1=True) for im, s in zip(imgs, st)], st)})
    out = tmp_path / "out"
    rc = main(["run", str(path), "--out", str(out), "--topic", "/camera/image_raw", "--focus", "bottom-up",
               "--budget-ms", "1", "--topics", "4", "--warmup-s", "0.5", "--no-video"])
    assert rc == 0
    cols = read_focus_csv(out / "focus.csv")
    assert cols["frame"].tolist() == list(range(12))
    np.testing.assert_allclose(cols["t_s"], np.arange(12) * 0.2, atol=1e-6)
    assert json.loads((out / "summary.json").read_text())["frames"] == 12
    assert main(["run", str(path), "--out", str(tmp_path / "o2"), "--topic", "/nope"]) == 2


@pytest.mark.parametrize("compression", [None, "BZ2", "LZ4"])
def test_a_bag_cut_off_while_recording_is_read_as_rosbag_reindex_would(tmp_path, compression):
    imgs, st = frames_bgr(40, seed=3), stamps(40)
    path = tmp_path / "whole.bag"
    w = Bag1Writer(path)
    if compression:
        w.set_compression(getattr(Bag1Writer.CompressionFormat, compression))
    w.chunk_threshold = 60_000  # several chunks (a 96x64 image is 18 kB)
    with w:
        conn = w.add_connection("/cam", IMG, typestore=TS1)
        other = w.add_connection("/chatter", "std_msgs/msg/String", typestore=TS1)
        for im, s in zip(imgs, st):
            w.write(conn, s, TS1.serialize_ros1(image_msg(TS1, im, s, ros1=True), IMG))
            w.write(other, s, TS1.serialize_ros1(TS1.types["std_msgs/msg/String"](data="x"), "std_msgs/msg/String"))
    data = path.read_bytes()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: int(0.6 * len(data))])  # no index, no chunk infos, a torn last chunk
    src = open_source(cut)
    got = read_all(src)
    # what was whole is read, in order and bit-exact; a prefix of the recording
    assert 15 <= len(got) < 40
    for (i, stamp, im) in got:
        np.testing.assert_array_equal(im, imgs[i])
        assert stamp == st[i] - st[0]
    what = [x["what"] for x in src.losses["items"]]
    assert "the bag index" in what and "the end of the bag" in what
    # the whole bag reads as before, through its index
    whole = open_source(path)
    assert len(read_all(whole)) == 40 and whole.losses["skipped"] == 0


def test_run_on_a_cut_bag_exits_0_and_says_what_was_lost(tmp_path):
    imgs, st = frames_bgr(12, seed=5), stamps(12)
    path = tmp_path / "whole.bag"
    write_bag1(path, {"/cam": (IMG, [image_msg(TS1, im, s, ros1=True) for im, s in zip(imgs, st)], st)})
    data = path.read_bytes()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: int(0.7 * len(data))])
    out = tmp_path / "out"
    assert main(["run", str(cut), "--out", str(out), "--focus", "bottom-up", "--no-video", "--refine-samples", "2000",
                 "--warmup-s", "0.2"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "complete" and 0 < summary["frames"] < 12
    assert summary["input_losses"]["skipped"] >= 1
    assert any("index" in x["what"] for x in summary["input_losses"]["items"])


def test_an_mcap_cut_off_while_recording_is_read_up_to_the_cut(tmp_path):
    imgs, st = frames_bgr(30, seed=7), stamps(30)
    path = tmp_path / "whole.mcap"
    with open(path, "wb") as fh:
        w = McapWriter(fh, chunk_size=40_000)  # several chunks
        w.start()
        msgdef = TS2.generate_msgdef(IMG, ros_version=2)[0]
        sid = w.register_schema(name=IMG, encoding="ros2msg", data=msgdef.encode())
        cid = w.register_channel(topic="/cam", message_encoding="cdr", schema_id=sid)
        for im, s in zip(imgs, st):
            w.add_message(cid, log_time=s, data=bytes(TS2.serialize_cdr(image_msg(TS2, im, s), IMG)), publish_time=s)
        w.finish()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[: int(0.6 * path.stat().st_size)])  # no summary, no footer, a torn chunk
    src = open_source(cut)
    got = read_all(src)
    assert 10 <= len(got) < 30
    for i, stamp, im in got:
        np.testing.assert_array_equal(im, imgs[i])
        assert stamp == st[i] - st[0]
    what = [x["what"] for x in src.losses["items"]]
    assert "the MCAP summary and index" in what and "the end of the MCAP file" in what


def test_the_bag_writer_makes_its_folder_and_its_images_read_back(tmp_path):
    from hybridfocus.io.ros1_bag_writer import Ros1BagWriter

    img = np.random.default_rng(0).integers(0, 255, (24, 32, 3), dtype=np.uint8)
    w = Ros1BagWriter(tmp_path / "not" / "yet" / "run.bag")  # "No such file or directory: 'run.bag.part'" before
    w.image("/camera/image_raw", 1_000_000_000, "camera", img)
    path = w.close()
    assert path == tmp_path / "not" / "yet" / "run.bag" and not (path.parent / "run.bag.part").exists()
    frames = list(open_source(path, topic="/camera/image_raw"))
    assert len(frames) == 1 and np.array_equal(frames[0].image, img)
