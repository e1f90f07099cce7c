"""Pipeline wiring with stand-in stages (deterministic), and with the real stages when present."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from hybridfocus.focus import PerplexityInterpreter
from hybridfocus.pipeline import STAGES, BottomUpPipeline, StepResult, build_bottom_up_pipeline
from hybridfocus.types import PerplexityMap, WordObservations

W, H, S = 160, 128, 32
SEC = 1_000_000_000


class GridWords:
    """One word per 16 px; the word id is 1 where the pixel is bright, else 0."""

    vocabulary_size = 2

    def extract(self, image_bgr, stamp_ns):
        ys, xs = np.mgrid[8:H:16, 8:W:16]
        ids = (image_bgr[ys, xs, 0] > 128).astype(np.int32).ravel()
        xy = np.stack([xs.ravel(), ys.ravel()], 1).astype(np.float32)
        return WordObservations(ids, xy, stamp_ns, 2, (W, H))


class CountingModel:
    """Perplexity of a cell = 1 + 9 x (fraction of rare words in it); records calls."""

    def __init__(self):
        self.frames = []
        self.refines = []

    def partial_fit(self, words):
        self.frames.append(words)
        return self

    def refine(self, n_sweeps=None, n_samples=None, time_budget_s=None):
        self.refines.append((n_sweeps, n_samples, time_budget_s))
        return 7

    def perplexity_map(self, frame=-1, kind="topic"):
        words = self.frames[frame]
        rows, cols = math.ceil(H / S), math.ceil(W / S)
        tot = np.zeros((rows, cols))
        rare = np.zeros((rows, cols))
        r = (words.xy_px[:, 1] // S).astype(int)
        c = (words.xy_px[:, 0] // S).astype(int)
        np.add.at(tot, (r, c), 1)
        np.add.at(rare, (r, c), words.word_ids)
        with np.errstate(invalid="ignore"):
            v = 1 + 9 * rare / tot
        v = v + 0.01 * np.arange(v.size).reshape(v.shape) / v.size  # small spread: sigma > 0
        return PerplexityMap(v.astype(np.float32), S, words.stamp_ns, kind)


def fake_clock():
    counter = itertools.count()
    return lambda: next(counter) * 1e-3  # every call advances 1 ms


def frame(bright=None):
    img = np.zeros((H, W, 3), np.uint8)
    if bright is not None:
        x0, y0 = bright
        img[y0 : y0 + 32, x0 : x0 + 32] = 255
    return img


def make(**kw):
    interp = PerplexityInterpreter(warmup_s=0.25, k_lo=1.0, k_hi=math.inf)
    return BottomUpPipeline(GridWords(), CountingModel(), interp, clock=fake_clock(), **kw)


def test_step_wiring_previous_frame_and_timings():
    pipe = make(refine_budget_s=0.004)
    results = [pipe.step(frame(), i * SEC // 10) for i in range(5)]
    r0 = results[0]
    assert isinstance(r0, StepResult)
    assert r0.perplexity is None and r0.perplexity_frame is None and not r0.focus.has_focus
    assert results[1].perplexity_frame == 0 and results[1].perplexity.stamp_ns == 0
    assert pipe.model.refines[0] == (None, None, 0.004)
    assert r0.n_words == 80 and r0.n_resamples == 7
    # six clock reads per step, one ms apart
    assert set(STAGES) | {"total"} == set(r0.timings_ms)
    assert all(r0.timings_ms[s] == pytest.approx(1.0) for s in STAGES)
    assert r0.timings_ms["total"] == pytest.approx(6.0)
    assert pipe.n_frames_ == 5 and pipe.image_wh_ == (W, H)
    assert pipe.interpreter.image_wh == (W, H)


def test_focus_follows_the_object_of_the_previous_frame():
    pipe = make(refine_sweeps=1)
    for i in range(4):  # warm-up: 0.0 .. 0.3 s
        pipe.step(frame(), i * SEC // 10)
    pipe.step(frame(bright=(96, 64)), 4 * SEC // 10)  # object appears in frame 4
    r = pipe.step(frame(bright=(96, 64)), 5 * SEC // 10)
    assert r.perplexity_frame == 4
    assert r.focus.has_focus and r.focus.stamp_ns == 4 * SEC // 10
    assert 96 <= r.focus.xy_px[0] < 128 and 64 <= r.focus.xy_px[1] < 96
    assert r.interpretation is not None and r.interpretation.groups
    assert pipe.model.refines[-1] == (1, None, None)


def test_current_frame_mode():
    pipe = make(refine_samples=100, perplexity_of="current")
    r = pipe.step(frame(), 0)
    assert r.perplexity_frame == 0 and r.perplexity is not None


def test_plain_update_interpreter_is_accepted():
    class Argmax:
        def update(self, pmap):
            from hybridfocus.focus import argmax_focus

            return argmax_focus(pmap)

    pipe = BottomUpPipeline(GridWords(), CountingModel(), Argmax(), clock=fake_clock())
    pipe.step(frame(bright=(0, 0)), 0)
    r = pipe.step(frame(), 1)
    assert r.interpretation is None and r.focus.has_focus
    assert tuple(r.focus.region_cells[0]) == (0, 0)


def test_bad_inputs():
    pipe = make()
    pipe.step(frame(), 10)
    with pytest.raises(ValueError, match="stamp_ns must increase"):
        pipe.step(frame(), 10)
    with pytest.raises(ValueError, match="frame 1 is 80x128"):
        pipe.step(np.zeros((H, 80, 3), np.uint8), 20)
    with pytest.raises(TypeError, match="uint8"):
        pipe.step(np.zeros((H, W, 3), np.float32), 30)
    for h, w in ((3, 3), (15, 640), (640, 15)):  # named, not "smaller than downscale=4" from the registration
        with pytest.raises(ValueError, match=f"image_bgr is {w}x{h} px; the pipeline needs at least 16x16"):
            build_bottom_up_pipeline().step(np.zeros((h, w, 3), np.uint8), 0)
    build_bottom_up_pipeline().step(np.zeros((16, 16, 3), np.uint8), 0)
    with pytest.raises(TypeError, match="extract"):
        BottomUpPipeline(object(), CountingModel())
    with pytest.raises(TypeError, match="partial_fit"):
        BottomUpPipeline(GridWords(), object())
    with pytest.raises(ValueError, match="perplexity_of"):
        make(perplexity_of="next")
    with pytest.raises(ValueError, match="refine_budget_s"):
        make(refine_budget_s=-1.0)
    with pytest.raises(ValueError, match="one of"):
        make(refine_budget_s=None)


def test_real_stages_are_deterministic_with_a_fixed_amount_of_work():
    import cv2  # noqa: F401  (a hard dependency: fail, never skip)
    from hybridfocus.pipeline import build_bottom_up_pipeline
    from hybridfocus.sim.underwater import make_survey

    survey = make_survey(image_wh=(192, 128), n_frames=8, onset=4, object_size_px=48, seed=1)
    frames = list(survey)

    def run():
        pipe = build_bottom_up_pipeline(n_topics=4, warmup_s=0.2, cell_size_px=32, refine_samples=3000, random_state=7, clock=fake_clock())
        return [pipe.step(f.image, f.stamp_ns) for f in frames]

    a, b = run(), run()
    assert a[0].perplexity is None and a[1].perplexity.shape == (4, 6)
    assert all(r.n_resamples >= 3000 and r.n_words > 0 for r in a)
    for ra, rb in zip(a, b):
        if ra.perplexity is not None:
            np.testing.assert_array_equal(ra.perplexity.values, rb.perplexity.values)
        assert ra.focus.has_focus == rb.focus.has_focus
        if ra.focus.has_focus:
            np.testing.assert_array_equal(ra.focus.xy_px, rb.focus.xy_px)
    assert any(r.focus.has_focus for r in a[3:])


def test_options_of_the_other_interpreter_are_refused_not_ignored():
    import pytest

    from hybridfocus.pipeline import build_bottom_up_pipeline

    with pytest.raises(ValueError, match="k_lo.*novelty interpreter.*preset='thesis'"):
        build_bottom_up_pipeline(k_lo=2.0)
    with pytest.raises(ValueError, match="gate_z.*thesis interpreter"):
        build_bottom_up_pipeline(preset="thesis", gate_z=5.0)
    assert build_bottom_up_pipeline(preset="thesis", k_lo=1.5).interpreter.k_lo == 1.5


def test_a_new_object_stays_new_past_the_memory_lag_with_the_defaults():
    """Default ``memory_exclude="focus"``: the focus region is left out of later place memories, so
    the object is still found 30+ frames after it came (its own frames no longer are its memory);
    with ``memory_exclude="none"`` it fades once the memory lag has passed. The background channel,
    which keeps it new by itself (its own test), is off here, to see the place memory alone."""
    from hybridfocus.focus import focus_hit
    from hybridfocus.pipeline import build_bottom_up_pipeline
    from hybridfocus.sim.underwater import make_survey

    frames = list(make_survey(texture="gravel", obj="crate", seed=1003, n_frames=62, onset=12, fps=10.0,
                              object_size_px=96, entry="appear"))

    def late_hits(**kw):
        pipe = build_bottom_up_pipeline(random_state=0, change_background=False, **kw)
        hits = []
        for f in frames:
            r = pipe.step(f.image, f.stamp_ns)
            d = r.perplexity_frame
            if d is not None and d >= 12 + 30:  # more than memory_lag (20) frames after the onset
                hits.append(r.focus.has_focus and focus_hit(frames[d].mask, r.focus.xy_px, 16))
        return float(np.mean(hits))

    kept, forgotten = late_hits(), late_hits(memory_exclude="none")
    assert kept >= 0.6 and kept >= forgotten + 0.3, (kept, forgotten)


def _textured(rng, h=240, w=320):
    import cv2

    img = cv2.GaussianBlur((rng.random((h, w, 3)) * 255).astype(np.uint8), (0, 0), 3)
    return cv2.normalize(img, None, 0, 255, cv2.NORM_MINMAX)


def _noisy(rng, img):
    return np.clip(img.astype(np.int16) + rng.integers(-3, 4, img.shape), 0, 255).astype(np.uint8)


def test_the_change_channel_finds_a_camouflaged_mover_the_words_miss():
    """A patch of the background's own texture statistics crosses a fixed view: the words see
    nothing new, the change between registered frames does (default ``change=True``)."""
    from hybridfocus.focus import focus_hit
    from hybridfocus.pipeline import build_bottom_up_pipeline

    rng = np.random.default_rng(0)
    bg, other = _textured(rng), _textured(rng)
    frames = []
    for i in range(60):
        img, mask = bg.copy(), np.zeros(bg.shape[:2], bool)
        if i >= 30:
            x = 10 + 8 * (i - 30)
            img[100:148, x:x + 48] = other[100:148, x:x + 48]
            mask[100:148, x:x + 48] = True
        frames.append((_noisy(rng, img), mask))

    def hits(**kw):
        pipe = build_bottom_up_pipeline(random_state=0, **kw)
        out = []
        for i, (img, _) in enumerate(frames):
            r = pipe.step(img, i * SEC // 10)
            d = r.perplexity_frame
            if d is not None and d >= 31:
                out.append((r.channel, bool(r.focus.has_focus and focus_hit(frames[d][1], r.focus.xy_px, 16))))
        return out

    # the background channel (default) sees the mover too: off here, to see the change channel's own part
    with_change, without = hits(change_background=False), hits(change=False)
    assert np.mean([h for _, h in with_change]) >= 0.7
    assert sum(c == "change" for c, _ in with_change) >= 0.6 * len(with_change)
    assert np.mean([h for _, h in hits()]) >= 0.7
    assert np.mean([h for _, h in without]) <= 0.2
    assert all(c is None or c == "place" for c, _ in without)


def test_what_always_moves_is_not_new_to_the_change_channel():
    """Something swinging in view from the first frame on changes its pixels in every frame, but
    at places where it always did: after a short habituation it is not a focus."""
    from hybridfocus.pipeline import build_bottom_up_pipeline

    rng = np.random.default_rng(1)
    bg = _textured(rng)
    pipe = build_bottom_up_pipeline(random_state=0)
    flagged = []
    for i in range(120):
        img = bg.copy()
        x = 140 + int(30 * math.sin(0.7 * i))
        img[90:138, x:x + 48] = (40, 200, 240)
        r = pipe.step(_noisy(rng, img), i * SEC // 10)
        if i >= 40:
            flagged.append(r.focus.has_focus)
    # without the habituation: about 0.95. With it, the background channel flags the swing's far
    # ends: 0.19, and 0.26 since its registration leaves out what is far from the places'
    # background (fixed-camera phase correlation follows the swing; the fit then differs a little)
    assert np.mean(flagged) <= 0.3


def test_the_change_channel_belongs_to_the_novelty_interpreter():
    from hybridfocus.focus import PerplexityInterpreter
    from hybridfocus.pipeline import build_bottom_up_pipeline

    with pytest.raises(ValueError, match="change.*thesis interpreter"):
        build_bottom_up_pipeline(preset="thesis", change=True)
    assert not build_bottom_up_pipeline(preset="thesis").change
    assert build_bottom_up_pipeline().change
    with pytest.raises(ValueError, match="novelty interpreter"):
        BottomUpPipeline(GridWords(), CountingModel(), PerplexityInterpreter(), change=True)


def test_the_hold_keeps_the_focus_on_an_object_whose_gate_flickers():
    """A camouflaged object whose novelty hovers around the gate: with ``hold_z`` the frames where
    the gate closes keep the focus at the object's registered place (channel ``"hold"``), and
    every other frame is as without the hold."""
    from hybridfocus.focus import focus_hit
    from hybridfocus.pipeline import build_bottom_up_pipeline
    from hybridfocus.sim.underwater import make_survey

    frames = list(make_survey(texture="grass", obj="cat", seed=1005, n_frames=50, onset=20, fps=10.0,
                              object_size_px=96, entry="appear", camouflage=True))

    def run(**kw):
        # without the background channel, which keeps this object new by itself (29 of 29 frames)
        pipe = build_bottom_up_pipeline(random_state=0, change_background=False, **kw)
        out = []
        for f in frames:
            r = pipe.step(f.image, f.stamp_ns)
            d = r.perplexity_frame
            if d is not None and d >= 20:
                out.append((r.channel, bool(r.focus.has_focus and focus_hit(frames[d].mask, r.focus.xy_px, 16))))
        return out

    plain, held = run(), run(hold_z=2.5)
    n_plain, n_held = sum(h for _, h in plain), sum(h for _, h in held)
    assert n_held >= n_plain + 3, (n_plain, n_held)
    holds = [h for c, h in held if c == "hold"]
    assert holds and all(holds)  # every held frame is on the object here
    assert all(c != "hold" for c, _ in plain)
    # the hold only fills frames whose gate is closed: what is held is learned as without it
    assert all(h == p for h, p in zip(held, plain) if h[0] != "hold")
    assert all(p == (None, False) for h, p in zip(held, plain) if h[0] == "hold")


def test_the_hold_needs_the_novelty_interpreter():
    from hybridfocus.focus import PerplexityInterpreter

    with pytest.raises(ValueError, match="hold_z needs the novelty interpreter"):
        BottomUpPipeline(GridWords(), CountingModel(), PerplexityInterpreter(), hold_z=2.5)


def test_the_frame_gate_is_the_sum_gate_when_the_channels_add():
    from hybridfocus.pipeline import build_bottom_up_pipeline

    assert build_bottom_up_pipeline(change_combine="max").frame_gate_z == 4.0
    assert build_bottom_up_pipeline(change_combine="sum", change_sum_gate_z=6.5).frame_gate_z == 6.5
    assert build_bottom_up_pipeline(preset="thesis").frame_gate_z is None


def test_the_background_channel_keeps_a_camouflaged_object_that_appeared_new():
    """A camouflaged object appears and stays on the seabed under a drifting, swaying camera: the
    change channel sees it in one frame, the words hardly; the background channel (default) keeps
    finding it; on the same surveys without the object the gate stays shut."""
    from hybridfocus.focus import focus_hit
    from hybridfocus.pipeline import build_bottom_up_pipeline
    from hybridfocus.sim.underwater import make_survey

    def run(seed, texture, obj, with_object=True, **kw):
        frames = list(make_survey(texture=texture, obj=obj, seed=seed, n_frames=45, onset=15, fps=10.0,
                                  object_size_px=48, camouflage=True, with_object=with_object, entry="appear"))
        pipe = build_bottom_up_pipeline(random_state=0, **kw)
        hits, focused = [], []
        for f in frames:
            r = pipe.step(f.image, f.stamp_ns)
            d = r.perplexity_frame
            if d is not None and 16 <= d < 44:
                focused.append(r.focus.has_focus)
                if with_object:
                    hits.append(r.focus.has_focus and focus_hit(frames[d].mask, r.focus.xy_px, 16))
        return float(np.mean(hits)) if with_object else float(np.mean(focused))

    scenes = ((77, "gravel", "crate"), (79, "brick", "coin"))
    with_bg = np.mean([run(*s) for s in scenes])
    without = np.mean([run(*s, change_background=False) for s in scenes])
    assert with_bg >= 0.5 and with_bg >= without + 0.3, (with_bg, without)
    assert max(run(*s, with_object=False) for s in scenes) <= 0.15


def _turning_survey(n_frames=60, turn=range(30, 41), seed=2):
    """A downward camera over an empty seabed (nothing is new): straight at 0.2 m a frame, then a
    turn on the spot of 0.29 rad a frame (a vehicle at 0.6 rad/s filmed at 2 frames/s), then straight."""
    from hybridfocus.sim.seabed import DownwardView, SeabedConfig, SeabedWorld
    from hybridfocus.types import Pose2D

    world = SeabedWorld(SeabedConfig(area_m=(10.0, 8.0), n_static=0, n_crabs=0), random_state=seed)
    view = DownwardView()
    x, y, yaw, frames = 2.0, 4.0, 0.0, []
    rng = np.random.default_rng(0)
    for i in range(n_frames):
        if i in turn:
            yaw += 0.29
        else:
            x, y = x + 0.2 * math.cos(yaw), y + 0.2 * math.sin(yaw)
        frames.append(view.render(world, Pose2D(x, y, yaw), 0.5 * i, rng))
    return frames, set(turn)


def test_frames_of_a_turn_on_the_spot_get_no_focus():
    """While the camera turns, the image motion is no shift: the phase correlation's peak drops
    (0.07-0.13 against >= 0.4 driving straight), the frame's places are unknown, and the channels,
    which compare a place with itself, would flag the whole turn. The default gate sets those frames
    aside; the frames before and after it are as without it."""
    from hybridfocus.pipeline import build_bottom_up_pipeline

    frames, turn = _turning_survey()
    foci, confidence = {}, []
    for gate in (None, 0.2):
        pipe = build_bottom_up_pipeline(random_state=0, **({} if gate == 0.2 else {"min_motion_confidence": None}))
        assert pipe.min_motion_confidence == gate
        update = pipe.motion.update

        def recorded(*a, _update=update, **k):
            moved = _update(*a, **k)
            confidence.append(moved.confidence)
            return moved

        pipe.motion.update = recorded
        foci[gate] = {r.perplexity_frame for r in (pipe.step(f, i * 500_000_000) for i, f in enumerate(frames))
                      if r.focus.has_focus}
    conf = np.asarray(confidence[:len(frames)])
    assert conf[sorted(turn)].max() < 0.2 < conf[[i for i in range(1, len(frames)) if i not in turn]].min()
    assert len(foci[None] & turn) >= 5  # without the gate the turn is "new"
    assert not foci[0.2] & turn
    before = set(range(min(turn)))
    assert foci[0.2] & before == foci[None] & before


def test_a_revote_without_the_focus_region_looks_elsewhere_and_learns_nothing():
    """``revote(mask)`` repeats the step's channel vote with the masked cells left out: an empty
    mask gives the step's own focus; the focus region (grown by a cell) masked, the focus is
    elsewhere or none; and a pipeline asked to revote every frame focuses exactly as a twin
    that is never asked."""
    from hybridfocus.pipeline import build_bottom_up_pipeline
    from hybridfocus.sim.underwater import make_survey

    frames = list(make_survey(texture="gravel", obj="crate", seed=1003, n_frames=36, onset=12, fps=10.0,
                              object_size_px=96, entry="appear"))
    asked, twin = build_bottom_up_pipeline(random_state=0), build_bottom_up_pipeline(random_state=0)
    revoted = elsewhere = 0
    for f in frames:
        r, t = asked.step(f.image, f.stamp_ns), twin.step(f.image, f.stamp_ns)
        assert (r.focus.xy_px is None) == (t.focus.xy_px is None)
        if r.focus.xy_px is not None:
            np.testing.assert_array_equal(r.focus.xy_px, t.focus.xy_px)
        if not r.focus.has_focus or r.interpretation is None:
            continue
        same = asked.revote(np.zeros(r.interpretation.accepted.shape, bool))
        np.testing.assert_array_equal(same.focus.region_cells, r.focus.region_cells)
        mask = np.zeros(r.interpretation.accepted.shape, bool)
        cells = r.focus.region_cells
        for dr, dc in itertools.product((-1, 0, 1), repeat=2):
            rr, cc = np.clip(cells[:, 0] + dr, 0, mask.shape[0] - 1), np.clip(cells[:, 1] + dc, 0, mask.shape[1] - 1)
            mask[rr, cc] = True
        other = asked.revote(mask)
        revoted += 1
        if other.focus.has_focus:
            elsewhere += 1
            assert not mask[other.focus.region_cells[:, 0], other.focus.region_cells[:, 1]].any()
    assert revoted >= 10, revoted
    with pytest.raises(ValueError, match="mask must have the grid's shape"):
        asked.revote(np.zeros((2, 2), bool))


def test_the_presets_module_imports_on_its_own():
    import subprocess
    import sys

    # a circular import failed when hybridfocus.presets came first
    for first in ("hybridfocus.presets", "hybridfocus.pipeline"):
        code = f"import {first}; from hybridfocus.pipeline import PRESETS, build_bottom_up_pipeline; print(sorted(PRESETS))"
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
        assert "novelty" in out and "thesis" in out
