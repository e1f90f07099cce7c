"""Hybrid pipeline wiring with stand-in stages (deterministic), and with the real stages."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from hybridfocus.focus import PerplexityInterpreter
from hybridfocus.focus.hybrid import HybridFocus
from hybridfocus.egomotion import ImageMotion, NoMotion
from hybridfocus.hybrid_pipeline import HYBRID_STAGES, HybridPipeline, HybridStepResult, build_hybrid_pipeline
from hybridfocus.pipeline import BottomUpPipeline
from hybridfocus.types import Detections, FocusPoint, PerplexityMap, WordObservations

W, H, S = 320, 256, 32
SEC = 1_000_000_000
NAMES = ("person", "bottle")


class GridWords:
    """One word per 16 px; word 1 where the blue channel is bright, else 0."""

    vocabulary_size = 2

    def extract(self, image_bgr, stamp_ns):
        ys, xs = np.mgrid[8:H:16, 8:W:16]
        ids = (image_bgr[ys, xs, 0] > 128).astype(np.int32).ravel()
        xy = np.stack([xs.ravel(), ys.ravel()], 1).astype(np.float32)
        return WordObservations(ids, xy, stamp_ns, 2, (W, H))


class RareWordModel:
    """Perplexity of a cell = 1 + 9 x (fraction of rare words)."""

    cell_size_px = S

    def __init__(self):
        self.frames = []

    def partial_fit(self, words):
        self.frames.append(words)
        return self

    def refine(self, n_sweeps=None, n_samples=None, time_budget_s=None):
        return 0

    def perplexity_map(self, frame=-1, kind="topic"):
        words = self.frames[frame]
        rows, cols = math.ceil(H / S), math.ceil(W / S)
        tot, rare = np.zeros((rows, cols)), np.zeros((rows, cols))
        r = (words.xy_px[:, 1] // S).astype(int)
        c = (words.xy_px[:, 0] // S).astype(int)
        np.add.at(tot, (r, c), 1)
        np.add.at(rare, (r, c), words.word_ids)
        v = 1 + 9 * rare / tot + 0.01 * np.arange(rows * cols).reshape(rows, cols) / (rows * cols)
        return PerplexityMap(v.astype(np.float32), S, words.stamp_ns, kind)


class RedDetector:
    """'Detects' a person wherever the red channel is 200 (and records what it saw)."""

    class_names = NAMES

    def __init__(self):
        self.seen = []

    def detect(self, image_bgr):
        self.seen.append(image_bgr)
        ys, xs = np.nonzero(image_bgr[..., 2] == 200)
        if not len(xs):
            return Detections.empty(NAMES)
        box = [[xs.min(), ys.min(), xs.max() + 1, ys.max() + 1]]
        return Detections(np.array(box, np.float32), np.array([0.9], np.float32), np.array([0], np.int32), NAMES)


class ScriptedMotion:
    def __init__(self, shifts):
        self.shifts = shifts
        self.calls = []

    def update(self, stamp_ns, image_bgr=None):
        self.calls.append(stamp_ns)
        return ImageMotion.translation(*self.shifts.get(stamp_ns, (0.0, 0.0)))

    def reset(self):
        return self


def fake_clock():
    counter = itertools.count()
    return lambda: next(counter) * 1e-3


def frame(t, onset=3, shift_px=0):
    """Dark frame; from `onset` a known object (red 200) and an unknown one, both moving by -shift_px per frame."""
    img = np.zeros((H, W, 3), np.uint8)
    if t >= onset:
        dx = -shift_px * (t - onset)
        img[64:96, 192 + dx : 256 + dx] = (255, 0, 200)  # known, two cells: more curious
        img[160:192, 224 + dx : 256 + dx] = (255, 0, 0)  # unknown
    return img


def make(detector=None, motion=None, **kw):
    interp = PerplexityInterpreter(warmup_s=0.25, k_lo=1.0, k_hi=math.inf)
    bu = BottomUpPipeline(GridWords(), RareWordModel(), interp, refine_sweeps=0, clock=fake_clock())
    hybrid = HybridFocus(confirm_frames=2, **kw)
    return HybridPipeline(bu, hybrid, detector, NoMotion() if motion is None else motion, clock=fake_clock(), detect_every=1)


def test_known_object_suppressed_unknown_object_becomes_a_novel_target():
    det = RedDetector()
    pipe = make(det)
    steps = [pipe.step(frame(t), t * SEC // 10) for t in range(8)]
    assert all(isinstance(s, HybridStepResult) for s in steps)
    assert steps[0].focus.decision == "none" and steps[0].hybrid is None
    # the focus of step t describes frame t-1; frame 3 is the onset
    decisions = [s.decision for s in steps]
    assert decisions[4:] == ["tracking", "novel_target", "novel_target", "novel_target"]
    for s in steps[4:]:
        assert s.focus.stamp_ns == s.perplexity.stamp_ns == (s.frame_index - 1) * SEC // 10
        assert s.focus.source == "hybrid"
        np.testing.assert_allclose(s.focus.xy_px, [240, 176])  # the unknown object
        assert s.hybrid.suppressed.sum() == 1 and s.hybrid.suppressed_by[list(s.hybrid.suppressed).index(True)] == "person"
        assert s.bottom_up_focus is not None
    # the detector saw the described (previous) frames
    assert len(det.seen) == 7 and np.array_equal(det.seen[3], frame(3))
    assert set(HYBRID_STAGES) <= set(steps[5].timings_ms)
    assert steps[5].timings_ms["total"] >= steps[5].timings_ms["detect"]


def test_without_a_detector_the_known_object_can_win():
    pipe = make(None)
    steps = [pipe.step(frame(t), t * SEC // 10) for t in range(6)]
    s = steps[5]
    assert s.focus.source == "bottom_up" and s.hybrid.detections_age == -1
    np.testing.assert_allclose(s.focus.xy_px, [224, 80], atol=0.01)  # the known one: the larger perplexity mass


def test_detector_period_and_motion_source():
    det = RedDetector()
    shifts = {t * SEC // 10: (-8.0, 0.0) for t in range(4, 10)}
    motion = ScriptedMotion(shifts)
    pipe = make(det, motion)
    pipe.detect_every = 3
    pipe.detect_new_targets = False
    steps = [pipe.step(frame(t, shift_px=8), t * SEC // 10) for t in range(10)]
    ran = [s.detections is not None for s in steps]
    assert ran == [False, True, False, False, True, False, False, True, False, False]
    assert pipe.n_detections_ == 3
    assert motion.calls == [s.perplexity.stamp_ns for s in steps[1:]]
    # stored detections moved with the scene keep the known object suppressed between runs
    for s in steps[5:]:
        assert s.hybrid.suppressed.any()
        assert s.focus.has_focus and abs(s.focus.xy_px[1] - 176) < 1
    assert steps[-1].decision == "novel_target"
    assert steps[-1].motion.shift_px[0] == -8.0


def test_detector_runs_at_once_before_a_new_target_starts():
    det = RedDetector()
    pipe = make(det)
    pipe.detect_every = 100  # only the first described frame, by the period
    steps = [pipe.step(frame(t), t * SEC // 10) for t in range(8)]
    ran = [s.detections is not None for s in steps]
    # frames 1..3 described background without groups; frame 3 (the onset) is described at step 4
    assert ran[1] and ran[4] and sum(ran) == 2
    assert all(not s.focus.has_focus or abs(s.focus.xy_px[1] - 176) < 1 for s in steps)
    pipe = make(RedDetector())
    pipe.detect_every, pipe.detect_new_targets = 100, False
    late = [pipe.step(frame(t), t * SEC // 10) for t in range(6)]
    assert late[4].focus.has_focus and abs(late[4].focus.xy_px[1] - 80) < 1  # the known object, unchecked


def test_current_frame_perplexity_is_described_by_the_current_image():
    det = RedDetector()
    interp = PerplexityInterpreter(warmup_s=0.25, k_hi=math.inf)
    bu = BottomUpPipeline(GridWords(), RareWordModel(), interp, refine_sweeps=0, perplexity_of="current")
    pipe = HybridPipeline(bu, HybridFocus(), det, NoMotion(), detect_every=1)
    pipe.step(frame(0), 0)
    s = pipe.step(frame(4), 1)
    assert np.array_equal(det.seen[-1], frame(4)) and s.focus.stamp_ns == 1


def test_bad_components_give_clear_errors():
    bu = make().bottom_up
    with pytest.raises(TypeError, match="bottom_up must be"):
        HybridPipeline(object())
    with pytest.raises(TypeError, match="detector must have detect"):
        HybridPipeline(bu, detector=object())
    with pytest.raises(TypeError, match="motion must have update"):
        HybridPipeline(bu, motion=object())
    with pytest.raises(ValueError, match="detect_every must be >= 1"):
        HybridPipeline(bu, detect_every=0)
    with pytest.raises(ValueError, match="unknown class 'botle'"):
        build_hybrid_pipeline(RedDetector(), classes="botle", extractor=GridWords())


def test_real_stages_on_a_mixed_scene():
    import skimage  # noqa: F401  (a hard dependency: fail, never skip)
    import onnxruntime  # noqa: F401  (a hard dependency: fail, never skip)
    from hybridfocus.detect import NanoDetDetector
    from hybridfocus.sim.mixed import MixedScene

    scene = MixedScene(n_frames=16, onset=8, seed=0)
    pipe = build_hybrid_pipeline(NanoDetDetector(), detect_every=2, warmup_s=0.3, preset="thesis", k_hi=math.inf, n_topics=8, refine_samples=5000, refine_budget_s=None)
    steps = [pipe.step(f.image, f.stamp_ns) for f in scene]
    described = {s.perplexity_frame: s for s in steps if s.hybrid is not None}
    known_hits = 0
    for j in range(9, 15):
        s = described[j]
        # NanoDet sees the person in every described frame it ran on after the onset
        if s.detections is not None:
            assert "person" in s.detections.labels
        xy = s.focus.xy_px
        if xy is not None:
            known_hits += bool(scene.masks(j)[0][int(xy[1]), int(xy[0])])
        # the visual ego-motion is the scene's true shift
        np.testing.assert_allclose(s.motion.shift_px, scene.image_shift(j), atol=1.0)
    assert known_hits == 0


class ThreadRecordingDetector(RedDetector):
    """RedDetector that is slow and records the thread it ran on."""

    def __init__(self, delay_s=0.02):
        super().__init__()
        self.delay_s = delay_s
        self.threads = []

    def detect(self, image_bgr):
        import threading
        import time

        self.threads.append(threading.get_ident())
        time.sleep(self.delay_s)
        return super().detect(image_bgr)


def test_detector_beside_the_loop_consumes_fixed_frames_and_moves_the_boxes():
    import threading

    det = ThreadRecordingDetector()
    shifts = {t * SEC // 10: (-8.0, 0.0) for t in range(4, 14)}
    motion = ScriptedMotion(shifts)
    pipe = make(det, motion)
    pipe.detect_every, pipe.detect_new_targets, pipe.detect_beside = 3, False, True
    steps = [pipe.step(frame(t, shift_px=8), t * SEC // 10) for t in range(14)]
    pipe.close()
    assert det.threads and threading.get_ident() not in det.threads  # it ran on the worker
    # requests at described frames 0, 3, 6, 9, 12 (steps 1, 4, 7, 10, 13), each used 3 frames later
    ran = [s.detections is not None for s in steps]
    assert [i for i, r in enumerate(ran) if r] == [4, 7, 10, 13]
    assert pipe.n_detections_ == 5 and len(det.threads) == 5
    # detections of described frame 6 (the known object at x 192-8*3..) used at frame 9, moved by 3 x -8 px
    s = steps[10]
    box = s.detections.xyxy[0]
    dx = -8 * (9 - 3)
    np.testing.assert_allclose(box, [192 + dx, 64, 256 + dx, 96], atol=0.5)
    # so the known object stays suppressed and the unknown one is the target
    for s in steps[8:]:
        assert s.hybrid.suppressed.any() and s.focus.has_focus and abs(s.focus.xy_px[1] - 176) < 1


class FlakyDetector(RedDetector):
    """RedDetector whose third call raises (an onnxruntime or device error, once)."""

    def __init__(self):
        super().__init__()
        self.calls = 0

    def detect(self, image_bgr):
        self.calls += 1
        if self.calls == 3:
            raise RuntimeError("transient detector error")
        return super().detect(image_bgr)


@pytest.mark.parametrize("beside", [False, True])
def test_one_detector_failure_fails_one_step_and_the_loop_goes_on(beside):
    # beside the loop, the failed request stayed pending and every later step raised it again
    pipe = make(FlakyDetector())
    pipe.detect_every, pipe.detect_new_targets, pipe.detect_beside = 1, False, beside
    outcome = []
    for t in range(10):  # a caller that skips a failed frame and goes on, as the ROS nodes do
        try:
            pipe.step(frame(t), t * SEC // 10)
            outcome.append("ok")
        except RuntimeError:
            outcome.append("failed")
    pipe.close()
    assert outcome.count("failed") == 1 and outcome[-1] == "ok", outcome


@pytest.mark.parametrize("beside", [False, True])
def test_a_detector_returning_none_is_named(beside):
    class NoneDetector(RedDetector):
        def detect(self, image_bgr):
            return None

    pipe = make(NoneDetector())
    pipe.detect_every, pipe.detect_new_targets, pipe.detect_beside = 1, False, beside
    with pytest.raises(TypeError, match=r"NoneDetector.detect\(\) returned NoneType, not Detections"):
        for t in range(6):
            pipe.step(frame(t), t * SEC // 10)
    pipe.close()


def test_detector_beside_the_loop_starts_on_a_frame_as_it_comes_in():
    """The request for a due frame goes to the worker in the step the frame comes in, a step
    before the frame is described: the worker has that step's time on it, and what the loop uses
    (which frames, when, the boxes) is as before."""
    import threading
    import time

    class HeldDetector(RedDetector):
        """Holds its run on frame 3 until released, and records which frames it started."""

        def __init__(self):
            super().__init__()
            self.started, self.go = [], threading.Event()

        def detect(self, image_bgr):
            t = next((t for t in range(14) if np.array_equal(image_bgr, frame(t, shift_px=8))), None)
            self.started.append(t)
            if t == 3:
                assert self.go.wait(10)
            return super().detect(image_bgr)

    det = HeldDetector()
    pipe = make(det, ScriptedMotion({t * SEC // 10: (-8.0, 0.0) for t in range(4, 14)}))
    pipe.detect_every, pipe.detect_new_targets, pipe.detect_beside = 3, False, True
    steps = [pipe.step(frame(t, shift_px=8), t * SEC // 10) for t in range(4)]  # frame 3 comes in
    deadline = time.monotonic() + 5
    while 3 not in det.started and time.monotonic() < deadline:
        time.sleep(0.01)
    assert det.started == [0, 3]  # frame 0 was requested when described (no step before it had a map)
    det.go.set()
    steps += [pipe.step(frame(t, shift_px=8), t * SEC // 10) for t in range(4, 14)]
    pipe.close()
    assert [i for i, s in enumerate(steps) if s.detections is not None] == [4, 7, 10, 13]
    assert det.started == [0, 3, 6, 9, 12] and pipe.n_detections_ == 5
    np.testing.assert_allclose(steps[10].detections.xyxy[0], [192 - 48, 64, 256 - 48, 96], atol=0.5)


def test_detector_beside_the_loop_is_deterministic_with_the_real_detector():
    from hybridfocus.detect import NanoDetDetector
    from hybridfocus.sim.mixed import MixedScene

    scene = MixedScene(n_frames=14, onset=6, seed=1)
    runs = []
    for _ in range(2):
        pipe = build_hybrid_pipeline(NanoDetDetector(), detect_every=2, detect_beside=True, warmup_s=0.3, n_topics=8,
                                     refine_samples=3000)
        steps = [pipe.step(f.image, f.stamp_ns) for f in scene]
        pipe.close()
        runs.append([(s.decision, None if s.focus.xy_px is None else tuple(np.round(s.focus.xy_px, 6)),
                      None if s.detections is None else (s.detections.labels, s.detections.xyxy.round(4).tolist()))
                     for s in steps])
    assert runs[0] == runs[1]
    assert sum(r[2] is not None for r in runs[0]) >= 5
    assert any(r[2] is not None and "person" in r[2][0] for r in runs[0])


def test_coco_aliases_name_the_classes_of_interest():
    from hybridfocus.detect import NanoDetDetector

    pipe = build_hybrid_pipeline(NanoDetDetector(), classes="tvmonitor,Person", refine_samples=1000,
                                 hybrid_kwargs={"known_classes": ["aeroplane"]})
    assert list(pipe.hybrid.classes) == ["tv", "Person"] and list(pipe.hybrid.known_classes) == ["airplane"]
    with pytest.raises(ValueError, match="unknown class 'tvmonitr'"):
        build_hybrid_pipeline(NanoDetDetector(), classes="tvmonitr", refine_samples=1000)


class VotingBottomUp:
    """Scripted bottom-up loop with a channel vote: its focus is a known object's region (cells
    rows 2-3, cols 6-7); voted again without those cells, it finds a new thing at row 5, cols 1-2."""

    model = None

    def __init__(self):
        self.n_frames_ = 0
        self.masks = []

    @staticmethod
    def _interp(z, stamp):
        from hybridfocus.focus.interpreter import Interpretation, group_cells

        acc = np.nan_to_num(z, nan=0.0) > 2.0
        groups = group_cells(acc, z, S, (W, H))
        g = groups[0] if groups else None
        focus = (FocusPoint.none(stamp) if g is None else
                 FocusPoint(g.centroid_xy_px, float(np.nanmax(z)), "bottom_up", stamp, region_cells=g.cells, box_xyxy_px=g.box_xyxy_px))
        return Interpretation(focus=focus, groups=groups, accepted=acc, volume=z, novelty=float(np.nanmax(z)), cell_size_px=S)

    def _z(self):
        z = np.zeros((H // S, W // S))
        z[2:4, 6:8] = 9.0
        z[5, 1:3] = 5.0
        return z

    def _vote(self, z, stamp):
        """The step's interpretation of the frame's cell z-scores ``z`` and the map it shows."""
        only_known = np.where(z == 9.0, z, 0.0)  # the vote's focus and its only group: the known object
        return self._interp(only_known, stamp), only_known

    def step(self, image_bgr, stamp_ns):
        from hybridfocus.pipeline import StepResult

        i = self.n_frames_
        self.n_frames_ += 1
        if i == 0:
            return StepResult(i, stamp_ns, FocusPoint.none(stamp_ns), None, None, None, 0, 0)
        prev = stamp_ns - SEC // 10
        interp, shown = self._vote(self._z(), prev)
        return StepResult(i, stamp_ns, interp.focus, PerplexityMap(shown.astype(np.float32), S, prev, "predictive_z"),
                          i - 1, interp, 0, 0)

    def revote(self, mask):
        self.masks.append(mask.copy())
        z = self._z()
        z[mask] = np.nan
        return self._interp(z, self.n_frames_)


class PersonOnTheLeftCells:
    class_names = NAMES

    def detect(self, image_bgr):
        return Detections(np.array([[192, 64, 256, 128]], np.float32), np.array([0.9], np.float32), np.array([0], np.int32), NAMES)


def _seven_steps(bu, revote_known):
    """Seven steps of a hybrid pipeline over the scripted loop ``bu`` with a person on the left."""
    pipe = HybridPipeline(bu, HybridFocus(confirm_frames=2), PersonOnTheLeftCells(), NoMotion(), clock=fake_clock(),
                          detect_every=1, revote_known=revote_known)
    img = np.zeros((H, W, 3), np.uint8)
    return [pipe.step(img, t * SEC // 10) for t in range(7)], bu, pipe


def test_the_vote_without_the_known_object_gives_the_next_candidate():
    """The bottom-up focus lies on a person the detector knows: with ``revote_known`` the channels
    vote again without the person's cells and the hybrid focus takes the new thing that vote finds;
    without it the person, suppressed, was the only candidate: the focus names the known object."""
    with_vote, bu, pipe = _seven_steps(VotingBottomUp(), True)
    assert [s.decision for s in with_vote[3:]] == ["novel_target"] * 4
    for s in with_vote[3:]:
        np.testing.assert_allclose(s.focus.xy_px, [64.0, 176.0])  # cells (5, 1) and (5, 2)
        assert s.hybrid.suppressed[0] and s.hybrid.suppressed_by[0] == "person"
    assert pipe.n_revotes_ == 6 and all(m[2:4, 6:8].all() and not m[5, 1:3].any() for m in bu.masks)
    without, bu2, pipe2 = _seven_steps(VotingBottomUp(), False)
    assert all(s.decision == "known_object" for s in without[1:]) and not bu2.masks and pipe2.n_revotes_ == 0


class ShutByTwo(VotingBottomUp):
    """The gate is shut: the known object and a new thing stand out alike, so neither stands
    alone (the vote has no focus and no groups); voted again without the known object, the new
    thing stands alone and passes."""

    def _vote(self, z, stamp):
        from hybridfocus.focus.interpreter import Interpretation

        return Interpretation(FocusPoint.none(stamp), [], z > 2.0, z, novelty=2.5, cell_size_px=S), z


def test_a_known_object_that_shut_the_gate_is_voted_away():
    """Nothing stands alone while a known object is in view: the pipeline votes again without
    the known object's cells, and the new thing that then stands alone is the target; without
    ``revote_known`` nothing is asked and the focus stays none."""
    steps, bu, pipe = _seven_steps(ShutByTwo(), True)
    assert [s.decision for s in steps[3:]] == ["novel_target"] * 4
    for s in steps[3:]:
        np.testing.assert_allclose(s.focus.xy_px, [64.0, 176.0])
    assert pipe.n_revotes_ == 6 and all(m[2:4, 6:8].all() and not m[5, 1:3].any() for m in bu.masks)
    plain, bu2, _ = _seven_steps(ShutByTwo(), False)
    assert all(s.decision == "none" for s in plain[1:]) and not bu2.masks


class GateShutWithoutTheKnown(VotingBottomUp):
    """The vote's focus is the known object, and its leading channel also holds a weak group
    (row 5, cols 1-2, above ``cell_z`` but far below the gate); voted again without the known
    object, the gate stays shut: nothing else is new."""

    def _z(self):
        z = super()._z()
        z[5, 1:3] = 3.0
        return z

    def _vote(self, z, stamp):
        interp = self._interp(z, stamp)
        assert len(interp.groups) == 2 and interp.focus.region_cells.tolist() == [[2, 6], [2, 7], [3, 6], [3, 7]]
        return interp, z

    def revote(self, mask):
        from hybridfocus.focus.interpreter import Interpretation

        self.masks.append(mask.copy())
        z = self._z()
        z[mask] = np.nan
        return Interpretation(FocusPoint.none(self.n_frames_), [], np.zeros(z.shape, bool), z, novelty=3.0, cell_size_px=S)


def test_a_group_that_passed_no_gate_is_no_target_beside_a_known_object():
    """The frame's gate opened on a known object; the leading channel's other, weak group passed
    no gate of its own, and the vote without the known object finds nothing: the focus names the
    known object instead of chasing the weak group (without ``revote_known`` there is no vote to
    ask, and the weak group stays a candidate as the bottom-up groups always were)."""
    steps, bu, pipe = _seven_steps(GateShutWithoutTheKnown(), True)
    assert [s.decision for s in steps[1:]] == ["known_object"] * 6
    assert all(s.hybrid.suppressed.tolist() == [True] for s in steps[1:])
    assert len(bu.masks) == 6 and pipe.n_revotes_ == 0
    plain, _, _ = _seven_steps(GateShutWithoutTheKnown(), False)
    assert [s.decision for s in plain[3:]] == ["novel_target"] * 4
    for s in plain[3:]:
        np.testing.assert_allclose(s.focus.xy_px, [64.0, 176.0])
