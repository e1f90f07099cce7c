"""The ROS nodes' shared core (no ROS needed): what it hands the loop."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hybridfocus.ros._core import CuriosityCore
from hybridfocus.types import FocusPoint


@dataclass(frozen=True)
class _Step:
    frame_index: int
    focus: FocusPoint
    perplexity: None = None
    perplexity_frame: None = None
    detections: None = None


class _Recorder:
    """Stands in for the pipeline: keeps the frames it is given."""

    def __init__(self) -> None:
        self.images: list[np.ndarray] = []

    def step(self, image, stamp_ns):
        self.images.append(image)
        return _Step(len(self.images) - 1, FocusPoint(None, 0.0, "none", stamp_ns))


def test_a_12_bit_camera_s_frames_reach_the_loop_in_the_8_bit_range():
    rec = _Recorder()
    core = CuriosityCore(rec)
    ramp = np.tile(np.linspace(0, 4095, 64).astype(np.uint16), (48, 1))
    for i, img in enumerate((np.zeros_like(ramp), ramp, ramp // 2)):
        core.on_image(img, i * 100_000_000, "camera", f"frame {i}")
    assert [int(f.max()) for f in rec.images] == [0, 255, 127]  # the high byte gave 0, 15, 7
    assert rec.images[1].shape == (48, 64, 3) and rec.images[1].dtype == np.uint8


# ---- the node's callbacks (NodeShell) with stand-in messages: no ROS needed
import math  # noqa: E402
import types  # noqa: E402

from hybridfocus.ros._core import JUMP_GAP_NS, NodeShell  # noqa: E402
from hybridfocus.ros.convert import image_to_msg, odom_to_msg, scan_to_msg  # noqa: E402
from hybridfocus.types import LaserScan2D, Pose2D  # noqa: E402

_NS = types.SimpleNamespace


def _header():
    return _NS(stamp=_NS(secs=0, nsecs=0), frame_id="")


def _image_cls():
    return _NS(header=_header())


def _odom_cls():
    return _NS(header=_header(), child_frame_id="base_link",
               pose=_NS(pose=_NS(position=_NS(x=0.0, y=0.0, z=0.0), orientation=_NS(x=0.0, y=0.0, z=0.0, w=1.0))))


def _scan_cls():
    return _NS(header=_header())


T0 = 1_000_000_000_000


class _Pub:
    def __init__(self):
        self.n = 0

    def publish(self, msg):
        self.n += 1


class _Shell(NodeShell):
    def __init__(self, pipeline, wall_ns=T0 + 5_000_000_000):
        self.core = CuriosityCore.for_topics(pipeline, "/scan", "/odom", 60.0)
        self.image_topic = "/cam"
        self._Image, self._PointStamped, self._String = _image_cls, None, None
        self.pub_focus = self.pub_perplexity = self.pub_decision = self.pub_goal = _Pub()
        self.errors, self.infos, self.wall_ns = [], [], wall_ns

    def _log_error(self, text):
        self.errors.append(text)

    def _log_info(self, text):
        self.infos.append(text)

    def _now_ns(self):
        return self.wall_ns


def _feed(shell, t, i):
    img = np.full((48, 64, 3), 40 + i % 5, np.uint8)
    shell.on_odom(odom_to_msg(Pose2D(0.01 * i, 0.0, 0.0), t, "odom", _odom_cls))
    shell.on_scan(scan_to_msg(LaserScan2D(np.full(360, 2.0, np.float32), -math.pi, math.pi / 180, 0.1, 8.0, t),
                              "base_scan", _scan_cls))
    shell.on_image(image_to_msg(img, t, "cam", _image_cls))


def test_a_bag_played_in_a_loop_goes_on_instead_of_refusing_every_later_message():
    shell = _Shell(_Recorder())
    for lap in range(2):  # rosbag play -l: the same stamps again
        for i in range(10):
            _feed(shell, T0 + i * 200_000_000, i)
    assert shell.n_frames == 20 and shell.n_skipped == 0, shell.errors  # 10 and 10 skipped before
    assert shell.core.loop.counts["scans_mapped"] == 20 and not shell.errors
    assert shell.core.n_time_jumps == 1 and "time jumped back by 1.8 s" in shell.infos[0]
    t, _ = shell.core.node_time(T0, "x")
    assert t >= T0 + 1_800_000_000 + JUMP_GAP_NS  # the timeline goes on after its newest stamp


def test_an_unstamped_frame_among_stamped_ones_and_bad_odometry_do_not_stop_the_node():
    shell = _Shell(_Recorder(), wall_ns=T0 + 10**15)  # the wall clock far ahead of the bag's times
    for i in range(8):
        t = 0 if i == 3 else T0 + i * 100_000_000
        shell.on_image(image_to_msg(np.zeros((48, 64, 3), np.uint8), t, "cam", _image_cls))
    assert shell.n_frames == 8 and shell.n_skipped == 0  # 4 of 8 skipped, for good, before
    bad = odom_to_msg(Pose2D(0.0, 0.0, 0.0), T0, "odom", _odom_cls)
    bad.pose.pose.position.x = float("nan")
    shell.on_odom(bad)  # raised out of the callback: the ROS 2 node died of it
    assert shell.core.n_bad_messages == {"odometry": 1, "scan": 0} and "skipping an odometry message" in shell.errors[-1]
    assert shell.core.bad_messages_note() == ", 1 odometry message(s) unusable"


def test_a_frame_that_fails_in_the_pipeline_is_counted_with_the_skipped_ones():
    class Boom:
        def step(self, image, stamp_ns):
            raise RuntimeError("detector crashed")

    shell = _Shell(Boom())
    shell.on_image(image_to_msg(np.zeros((48, 64, 3), np.uint8), T0, "cam", _image_cls))
    assert shell.n_skipped == 1 and "frame failed: RuntimeError: detector crashed" in shell.errors[-1]


def test_a_skipped_image_is_named_once():
    shell = _Shell(_Recorder())
    msg = image_to_msg(np.zeros((48, 64, 3), np.uint8), T0, "cam", _image_cls)
    msg.encoding = "32FC4"
    shell.on_image(msg)
    assert shell.n_skipped == 1 and shell.errors[-1].count("/cam, frame 0") == 1, shell.errors


def test_a_camera_switched_to_another_resolution_goes_on_at_the_stream_s_size():
    from hybridfocus.pipeline import build_bottom_up_pipeline

    pipe = build_bottom_up_pipeline(refine_samples=500, refine_budget_s=None, n_topics=4, warmup_s=0.2)
    shell = _Shell(pipe)
    shell._PointStamped = lambda: _NS(header=_header(), point=_NS(x=0.0, y=0.0, z=0.0))
    rng = np.random.default_rng(0)
    base = rng.integers(0, 255, (96, 128, 3), dtype=np.uint8)
    sizes = [(128, 96)] * 4 + [(256, 192)] * 4 + [(64, 48)] * 2  # binning off, then 2x2 binning
    for i, (w, h) in enumerate(sizes):
        import cv2

        shell.on_image(image_to_msg(cv2.resize(base, (w, h)), T0 + i * 100_000_000, "cam", _image_cls))
    assert shell.n_frames == 10 and shell.n_skipped == 0, shell.errors  # every frame after the switch refused before
    assert pipe.image_wh_ == (128, 96)
    notes = [t for t in shell.infos if "resized to 128x96" in t]
    assert len(notes) == 2 and "256x192" in notes[0] and "64x48" in notes[1]  # once per new size
    # another aspect ratio is another field of view: refused, with what to do
    shell.on_image(image_to_msg(np.zeros((96, 200, 3), np.uint8), T0 + 10**9 + 10**8, "cam", _image_cls))
    assert shell.n_skipped == 1 and "another aspect ratio" in shell.errors[-1] and "restart the node" in shell.errors[-1]
