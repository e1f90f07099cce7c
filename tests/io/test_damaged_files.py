"""Every file reader against damaged files (hypothesis): truncated at any point, bytes flipped
or overwritten anywhere, emptied, or replaced by a file of another kind.

The promise (docs/reliability.md): a reader returns normally, or raises ``ValueError`` (or
``FileNotFoundError``) whose message names the file: never a traceback of another type
(``KeyError``, ``zlib.error``, ``struct.error``, ...), never a hang.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hybridfocus.detect.yolo_onnx import load_class_names
from hybridfocus.io import FocusCsvWriter, PerplexityNpzWriter, open_source, read_focus_csv, read_perplexity, write_video
from hybridfocus.io.maps import read_map_pgm_yaml, write_map_pgm_yaml
from hybridfocus.io.motion_csv import read_motion_csv
from hybridfocus.io.rawlog import read_rawlog
from hybridfocus.mapping import OccupancyGrid
from hybridfocus.topics import SpatioTemporalTopicModel
from hybridfocus.types import FocusPoint, WordObservations
from hybridfocus.words import Vocabulary

DAMAGE = st.one_of(
    st.tuples(st.just("truncate"), st.floats(0.0, 1.0)),
    st.tuples(st.just("flip"), st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(1, 255)), min_size=1, max_size=8)),
    st.tuples(st.just("overwrite"), st.floats(0.0, 1.0), st.binary(min_size=1, max_size=64)),
    st.tuples(st.just("empty")),
    st.tuples(st.just("other"), st.sampled_from([b"{\"not\": \"this\"}", b"\x89PNG\r\n\x1a\n" + bytes(40), b"a,b\n1,2\n",
                                                 b"PK\x03\x04" + bytes(60)])),
)


def damage(data: bytes, how) -> bytes:
    kind = how[0]
    if kind == "truncate":
        return data[: int(how[1] * len(data))]
    if kind == "flip":
        b = bytearray(data)
        for where, mask in how[1]:
            i = min(int(where * len(b)), len(b) - 1)
            b[i] ^= mask
        return bytes(b)
    if kind == "overwrite":
        i = int(how[1] * len(data))
        return data[:i] + how[2] + data[i + len(how[2]):]
    if kind == "empty":
        return b""
    return how[1]


def check_reader(read, path: Path, good: bytes, how) -> None:
    path.write_bytes(damage(good, how))
    try:
        out = read(path)
        if hasattr(out, "__next__"):  # generators: read them out
            for _ in out:
                pass
    except (ValueError, FileNotFoundError) as exc:
        assert path.name in str(exc), f"the error does not name the file: {type(exc).__name__}: {exc}"


FUZZ = settings(deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module")
def good_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("good")
    rng = np.random.default_rng(0)
    files = {}
    m = SpatioTemporalTopicModel(50, n_topics=3, cell_size_px=16, refine_window=4, random_state=0)
    for t in range(5):
        xy = rng.uniform(0, 60, (40, 2)).astype(np.float32)
        m.partial_fit(WordObservations(rng.integers(0, 50, 40).astype(np.int32), xy, t * 10**8, 50, (64, 64)))
        m.refine(n_sweeps=1)
    m.save(d / "model.npz")
    files["model"] = d / "model.npz"
    voc = Vocabulary(rng.integers(0, 256, (16, 32), dtype=np.uint8))
    voc.save(d / "vocab.npz")
    files["vocab"] = d / "vocab.npz"
    (d / "motion.csv").write_text("t_s,x_m,y_m,yaw_rad\n0.0,0,0,0\n0.1,0.1,0,0.01\n0.2,0.2,0.01,0.02\n")
    files["motion"] = d / "motion.csv"
    (d / "names.json").write_text(json.dumps({"names": ["fish", "diver", "rope"]}))
    files["names"] = d / "names.json"
    with FocusCsvWriter(d / "focus.csv") as w:
        for i in range(4):
            w.write(i, i * 0.1, FocusPoint(np.array([10.0 + i, 20.0]), 5.0, "bottom_up", i * 10**8), novelty=5.0)
    files["focus"] = d / "focus.csv"
    with PerplexityNpzWriter(d / "perplexity.npz") as w:
        for i in range(5):
            w.append(rng.random((3, 4)), i * 0.1, novelty=float(i))
    files["perplexity"] = d / "perplexity.npz"
    lo = np.zeros((30, 40), np.float32)
    lo[5:10, 5:30] = 4.0
    lo[15:25, :] = -4.0
    yaml_p, _ = write_map_pgm_yaml(OccupancyGrid(lo, 0.05), d / "map.yaml")
    files["map"] = yaml_p
    frames = [np.full((48, 64, 3), 40 * i, np.uint8) for i in range(6)]
    write_video(d / "clip.mp4", frames, fps=5)
    files["video"] = d / "clip.mp4"
    return files


def _read_video(path):
    with open_source(path) as src:
        return [f.index for f in src]


READERS = {
    "model": lambda p: SpatioTemporalTopicModel.load(p),
    "vocab": Vocabulary.load,
    "motion": read_motion_csv,
    "names": load_class_names,
    "focus": read_focus_csv,
    "perplexity": read_perplexity,
    "map": read_map_pgm_yaml,
}


@pytest.mark.parametrize("kind", sorted(READERS))
@FUZZ
@given(how=DAMAGE)
def test_damaged_file_gives_a_clear_error_or_a_result(good_files, tmp_path, kind, how):
    good = good_files[kind]
    target = tmp_path / good.name
    if kind == "map":  # the YAML names its image: damage the image next to an intact YAML, then the YAML
        pgm = good.with_suffix(".pgm")
        target.write_bytes(good.read_bytes())
        check_reader(lambda p: read_map_pgm_yaml(target), tmp_path / pgm.name, pgm.read_bytes(), how)
        (tmp_path / pgm.name).write_bytes(pgm.read_bytes())
    check_reader(READERS[kind], target, good.read_bytes(), how)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(how=DAMAGE)
def test_damaged_video_reads_what_it_can_or_says_which_file(good_files, tmp_path, how):
    check_reader(_read_video, tmp_path / "clip.mp4", good_files["video"].read_bytes(), how)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(how=DAMAGE)
def test_damaged_perplexity_records_of_a_killed_run(tmp_path, how):
    w = PerplexityNpzWriter(tmp_path / "perplexity.npz")
    for i in range(6):
        w.append(np.full((2, 3), float(i)), i * 0.1)
    w._fh.close()
    part = tmp_path / "perplexity.npz.part"
    good = part.read_bytes()
    check_reader(lambda p: read_perplexity(tmp_path / "perplexity.npz"), part, good, how)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(how=st.one_of(st.tuples(st.just("truncate"), st.floats(0.0, 0.99)), st.tuples(st.just("other"), st.sampled_from(
    [b"{\"not\": \"a model\"}", b"\x08\x07" + bytes(100)])), st.tuples(st.just("overwrite"), st.floats(0.0, 0.05), st.binary(min_size=8, max_size=64))))
def test_damaged_detector_model(tmp_path, how):
    from hybridfocus.detect import load_detector

    good = (Path(__file__).parents[2] / "src" / "hybridfocus" / "data" / "nanodet-m-416-coco.onnx").read_bytes()
    check_reader(lambda p: load_detector(p), tmp_path / "detector.onnx", good, how)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(how=DAMAGE)
def test_damaged_ros1_bag(tmp_path_factory, how):
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    d = tmp_path_factory.mktemp("bag")
    ts = get_typestore(Stores.ROS1_NOETIC)
    img_t, hdr_t, time_t = (ts.types[k] for k in ("sensor_msgs/msg/Image", "std_msgs/msg/Header", "builtin_interfaces/msg/Time"))
    good = d / "good.bag"
    w = Writer(good)
    w.chunk_threshold = 10_000
    with w:
        conn = w.add_connection("/cam", "sensor_msgs/msg/Image", typestore=ts)
        for i in range(8):
            msg = img_t(header=hdr_t(seq=i, stamp=time_t(sec=1, nanosec=i * 1000), frame_id="c"), height=32, width=48,
                        encoding="bgr8", is_bigendian=0, step=144, data=np.full(32 * 144, i, np.uint8))
            w.write(conn, 1_000_000_000 + i * 1000, ts.serialize_ros1(msg, "sensor_msgs/msg/Image"))
    check_reader(_read_video, d / "damaged.bag", good.read_bytes(), how)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(how=DAMAGE)
def test_damaged_mcap(tmp_path_factory, how):
    from mcap.writer import Writer
    from rosbags.typesys import Stores, get_typestore

    d = tmp_path_factory.mktemp("mcap")
    ts = get_typestore(Stores.LATEST)
    img_t, hdr_t, time_t = (ts.types[k] for k in ("sensor_msgs/msg/Image", "std_msgs/msg/Header", "builtin_interfaces/msg/Time"))
    good = d / "good.mcap"
    with open(good, "wb") as fh:
        w = Writer(fh, chunk_size=8_000)
        w.start()
        sid = w.register_schema(name="sensor_msgs/msg/Image", encoding="ros2msg",
                                data=ts.generate_msgdef("sensor_msgs/msg/Image", ros_version=2)[0].encode())
        cid = w.register_channel(topic="/cam", message_encoding="cdr", schema_id=sid)
        for i in range(8):
            msg = img_t(header=hdr_t(stamp=time_t(sec=1, nanosec=i * 1000), frame_id="c"), height=32, width=48,
                        encoding="bgr8", is_bigendian=0, step=144, data=np.full(32 * 144, i, np.uint8))
            w.add_message(cid, log_time=1_000_000_000 + i * 1000, data=bytes(ts.serialize_cdr(msg, "sensor_msgs/msg/Image")),
                          publish_time=0)
        w.finish()
    check_reader(_read_video, d / "damaged.mcap", good.read_bytes(), how)
