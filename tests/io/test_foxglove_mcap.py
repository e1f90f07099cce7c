"""`run --mcap`: read the file back with the `mcap` reader and decode its messages from the
protobuf schemas the file carries (as Foxglove does)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import cv2
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader

from hybridfocus.cli import main
from hybridfocus.io import read_focus_csv, write_video
from hybridfocus.io.foxglove_mcap import MCAP_TOPICS, FoxgloveMcapWriter
from hybridfocus.sim.mixed import MixedScene


def decoder(schema):
    """A protobuf message class from an MCAP schema (a serialized FileDescriptorSet)."""
    fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    pool = descriptor_pool.DescriptorPool()
    for fd in fds.file:
        pool.Add(fd)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))


@pytest.fixture(scope="module")
def mcap_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("mcap")
    scene = MixedScene(n_frames=24, onset=8, seed=3)
    clip = d / "mixed.mp4"
    write_video(clip, (f.image for f in scene), fps=10)
    out = d / "out"
    assert main(["run", str(clip), "--out", str(out), "--focus", "hybrid", "--refine-samples", "3000", "--warmup-s", "0.3",
                 "--topics", "8", "--no-video", "--no-report", "--mcap", str(out / "run.mcap")]) == 0
    return out, scene


def test_the_mcap_holds_frames_heat_maps_annotations_and_focus_on_foxglove_schemas(mcap_run):
    out, scene = mcap_run
    with open(out / "run.mcap", "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        assert topics["/camera/image"] == "foxglove.CompressedImage"
        assert topics["/hybridfocus/heatmap"] == "foxglove.RawImage"
        assert topics["/hybridfocus/annotations"] == "foxglove.ImageAnnotations"
        assert set(topics) == set(MCAP_TOPICS)
        msgs: dict[str, list] = {t: [] for t in MCAP_TOPICS}
        classes = {}
        for schema, channel, message in reader.iter_messages():
            if channel.message_encoding == "protobuf":
                cls = classes.setdefault(schema.name, decoder(schema))
                msgs[channel.topic].append((message.log_time, cls.FromString(message.data)))
            else:
                msgs[channel.topic].append((message.log_time, json.loads(message.data)))
    n = 24
    assert len(msgs["/camera/image"]) == len(msgs["/hybridfocus/annotations"]) == len(msgs["/hybridfocus/focus"]) == n
    assert len(msgs["/hybridfocus/heatmap"]) == n - 1  # frame 0 describes nothing yet
    times = [t for t, _ in msgs["/camera/image"]]
    assert times == sorted(times)
    # the JPEG is the described frame at half size
    t, img = msgs["/camera/image"][10]
    assert img.format == "jpeg" and img.frame_id == "camera"
    dec = cv2.imdecode(np.frombuffer(img.data, np.uint8), cv2.IMREAD_COLOR)
    h, w = next(iter(scene)).image.shape[:2]
    assert dec.shape == (h // 2, w // 2, 3)
    assert img.timestamp.seconds * 1_000_000_000 + img.timestamp.nanos == t
    # the focus rows match focus.csv, and annotations carry a circle where there is a focus
    cols = read_focus_csv(out / "focus.csv")
    for i, (_, f) in enumerate(msgs["/hybridfocus/focus"]):
        has = np.isfinite(cols["x_px"][i])
        assert (f["x_px"] is not None) == has
        if has:
            assert f["x_px"] == pytest.approx(cols["x_px"][i], abs=0.01)
            circles = msgs["/hybridfocus/annotations"][i][1].circles
            assert len(circles) == 1 and circles[0].position.x == pytest.approx(f["x_px"] / 2, abs=0.01)
    # detections are drawn with their labels (NanoDet sees the known object)
    labels = [tx.text for _, a in msgs["/hybridfocus/annotations"] for tx in a.texts]
    assert any(lbl.split()[0] in ("person", "cat") for lbl in labels)
    heat = msgs["/hybridfocus/heatmap"][-1][1]
    assert heat.encoding == "rgb8" and heat.step == 3 * heat.width and len(heat.data) == heat.step * heat.height


def test_bad_scale_and_checkpoints_with_mcap_are_refused(tmp_path, mcap_run):
    with pytest.raises(ValueError, match="scale"):
        FoxgloveMcapWriter(tmp_path / "x.mcap", scale=0.0)
    out, _ = mcap_run
    clip = out.parent / "mixed.mp4"
    assert main(["run", str(clip), "--out", str(tmp_path / "o"), "--no-video", "--mcap", str(tmp_path / "o.mcap"),
                 "--checkpoint-every", "5"]) == 2


def test_the_foxglove_layout_names_the_topics_the_writer_writes():
    import json
    from pathlib import Path

    from hybridfocus.io.foxglove_mcap import MCAP_TOPICS, ROBOT_TOPICS

    layout = json.loads((Path(__file__).resolve().parents[2] / "docs" / "foxglove_layout.json").read_text())
    text = json.dumps(layout)
    for topic in (*MCAP_TOPICS, *ROBOT_TOPICS[1:]):
        assert topic in text, topic
    panels = set(layout["configById"])

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert set(leaves(layout["layout"])) == panels  # every panel is placed, and only those
