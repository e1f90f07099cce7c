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
