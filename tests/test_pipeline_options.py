"""CuriosityOptions / HybridOptions: one definition for the flags, the ROS parameters, the builders."""

from __future__ import annotations

import argparse

import pytest

from hybridfocus.cli import CLIError
from hybridfocus.cli._options import add_options, options_from_args
from hybridfocus.cli._run import add_pipeline_arguments
from hybridfocus.detect.base import DEFAULT_CONF
from hybridfocus.pipeline import PRESETS, build_bottom_up_pipeline
from hybridfocus.pipeline_options import CuriosityOptions, HybridOptions


def _parse(*argv, live=False):
    p = argparse.ArgumentParser()
    add_pipeline_arguments(p, live=live)
    return p.parse_args(list(argv))


def test_defaults_are_the_dataclasses_and_presets_resolve():
    args = _parse()
    c, h = options_from_args(CuriosityOptions, args), options_from_args(HybridOptions, args)
    assert c == CuriosityOptions() and h == HybridOptions()
    assert h.conf == DEFAULT_CONF  # restated in pipeline_options without importing the detector
    assert c.value("topics") == PRESETS["novelty"]["n_topics"] and c.value("cell_px") == PRESETS["novelty"]["cell_size_px"]
    t = options_from_args(CuriosityOptions, _parse("--preset", "thesis", "--k-lo", "1.5"))
    assert t.interpreter == "thesis" and t.value("topics") == 32 and t.value("k_hi") == PRESETS["thesis"]["k_hi"]
    assert t.value("k_lo") == 1.5


def test_build_kwargs_build_the_pipeline_the_flags_describe():
    c = options_from_args(CuriosityOptions, _parse("--topics", "5", "--cell-px", "48", "--isolation-z", "off", "--seed", "3"))
    assert c.isolation_z == "off"
    pipe = build_bottom_up_pipeline(**c.build_kwargs())
    assert pipe.model.n_topics == 5 and pipe.model.cell_size_px == 48
    assert getattr(pipe.interpreter, "isolation_z", None) is None
    # the novelty preset leaves the focus out of later memories and picks the peak's region
    d = build_bottom_up_pipeline(**options_from_args(CuriosityOptions, _parse()).build_kwargs())
    assert d.memory_exclude == "focus" and d.interpreter.focus_group == "peak"
    o = build_bottom_up_pipeline(**options_from_args(CuriosityOptions, _parse("--memory-exclude", "none", "--focus-group",
                                                                                "mass")).build_kwargs())
    assert o.memory_exclude is None and o.interpreter.focus_group == "mass"
    assert build_bottom_up_pipeline(preset="thesis").memory_exclude is None
    # the focus point where the region stands out: one cell around its peak by default, or as asked
    assert d.interpreter.focus_radius_cells == 1
    for flag, want in (("2", 2), ("off", None)):
        r = options_from_args(CuriosityOptions, _parse("--focus-radius-cells", flag))
        assert build_bottom_up_pipeline(**r.build_kwargs()).interpreter.focus_radius_cells == want
    for bad in ("-1", "1.5", "near"):
        with pytest.raises(CLIError, match="--focus-radius-cells"):
            options_from_args(CuriosityOptions, _parse("--focus-radius-cells", bad))
    with pytest.raises(ValueError, match="focus_radius_cells"):
        build_bottom_up_pipeline(focus_radius_cells=-2)
    with pytest.raises(ValueError, match="focus_radius_cells"):
        build_bottom_up_pipeline(preset="thesis", focus_radius_cells=1)
    # marine snow is opened away at 3 px by default; --speck-px sets it, 0 is off
    assert d._channel.change.speck_px == PRESETS["novelty"]["change_speck_px"] == 3
    # the channels' offsets in the sum come from the preset (twelfth round), or as the pipeline is told
    assert (d._channel.place_offset_z, d._channel.background_offset_z) == (1.5, 1.0)
    assert build_bottom_up_pipeline(change_place_offset_z=0.0)._channel.place_offset_z == 0.0
    for flag, want in (("0", 0), ("9", 9)):
        r = options_from_args(CuriosityOptions, _parse("--speck-px", flag))
        assert build_bottom_up_pipeline(**r.build_kwargs())._channel.change.speck_px == want
    c2 = options_from_args(CuriosityOptions, _parse("--isolation-z", "2.5"))
    assert c2.isolation_z == 2.5
    assert build_bottom_up_pipeline(**c2.build_kwargs()).interpreter.isolation_z == 2.5
    # the gate's hysteresis: off unless asked
    assert build_bottom_up_pipeline(**c.build_kwargs())._hold is None
    summed = build_bottom_up_pipeline(**options_from_args(CuriosityOptions, _parse("--channels", "sum", "--sum-gate-z", "7"))
                                      .build_kwargs())
    assert summed._channel.combine_mode == "sum" and summed.frame_gate_z == 7.0
    # the background channel: on by default, off with --no-background or with the larger channel deciding
    assert build_bottom_up_pipeline(**c.build_kwargs())._channel.background is not None
    for argv in (("--no-background",), ("--channels", "max")):
        off = build_bottom_up_pipeline(**options_from_args(CuriosityOptions, _parse(*argv)).build_kwargs())
        assert off._channel.background is None and off._channel.background_interpreter is None
    held = build_bottom_up_pipeline(**options_from_args(CuriosityOptions, _parse("--hold-z", "2.5")).build_kwargs())
    assert held._hold is not None and held._hold.hold_z == 2.5
    # the turn gate: the preset's threshold unless told; 0 turns it off
    assert build_bottom_up_pipeline(**c.build_kwargs()).min_motion_confidence == PRESETS["novelty"]["min_motion_confidence"]
    for v in ("0", "0.3"):
        got = build_bottom_up_pipeline(**options_from_args(CuriosityOptions, _parse("--min-motion-confidence", v)).build_kwargs())
        assert got.min_motion_confidence == float(v)
    assert build_bottom_up_pipeline(preset="thesis").min_motion_confidence is None


def _dish_with_a_crossing_blob(n=30):
    """A still camera over a plain dish (sensor noise) that a bright disc crosses at 3 px a frame."""
    import cv2
    import numpy as np

    rng = np.random.default_rng(0)
    for i in range(n):
        img = cv2.add(np.full((96, 160, 3), 110, np.uint8), rng.integers(0, 4, (96, 160, 3), dtype=np.uint8))
        cv2.circle(img, (20 + 3 * i, 48), 10, (230, 230, 230), -1)
        yield img, i * 100_000_000


def test_a_fixed_camera_is_registered_in_place_while_the_estimate_follows_what_moves():
    """The phase correlation of a plain view follows the one thing that moves in it (the origin
    travels with the disc, as the stytra and idtracker clips' did); --fixed-camera keeps every
    frame where it is, and is the default off."""
    import numpy as np

    from hybridfocus.egomotion import NoMotion, PhaseCorrelationMotion

    assert "motion" not in options_from_args(CuriosityOptions, _parse()).build_kwargs()
    kw = options_from_args(CuriosityOptions, _parse("--fixed-camera")).build_kwargs()
    assert isinstance(kw["motion"], NoMotion)
    origins = {}
    for name, extra in (("estimated", {}), ("fixed", {"motion": kw["motion"]})):
        pipe = build_bottom_up_pipeline(refine_samples=2000, n_topics=4, warmup_s=0.5, **extra)
        assert isinstance(pipe.motion, NoMotion if extra else PhaseCorrelationMotion)
        for img, t in _dish_with_a_crossing_blob():
            r = pipe.step(img, t)
        origins[name] = r.origin_px
    assert abs(origins["estimated"][0]) > 40, origins  # the disc moved 87 px
    np.testing.assert_array_equal(origins["fixed"], [0.0, 0.0])
    # the hybrid pipeline: both its ego-motion and the bottom-up loop's registration
    from hybridfocus.cli._run import _build_hybrid

    hybrid = _build_hybrid(_parse("--fixed-camera"))
    assert isinstance(hybrid.motion, NoMotion) and isinstance(hybrid.bottom_up.motion, NoMotion)
    default = _build_hybrid(_parse())
    assert isinstance(default.motion, PhaseCorrelationMotion) and isinstance(default.bottom_up.motion, PhaseCorrelationMotion)


def test_the_detector_runs_beside_live_sources_and_inline_for_files_unless_told():
    h = options_from_args(HybridOptions, _parse())
    assert h.build_kwargs(live=False)["detect_beside"] is False and h.build_kwargs(live=True)["detect_beside"] is True
    assert options_from_args(HybridOptions, _parse("--detect-beside")).build_kwargs(live=False)["detect_beside"] is True
    assert options_from_args(HybridOptions, _parse("--no-detect-beside")).build_kwargs(live=True)["detect_beside"] is False
    live = _parse(live=True)  # the ROS nodes' parser
    assert live.detect_beside is True and live.budget_ms == PRESETS["novelty"]["budget_ms"]


@pytest.mark.parametrize("cls, argv, message", [
    (CuriosityOptions, ("--topics", "1"), "--topics must be >= 2, got 1"),
    (CuriosityOptions, ("--budget-ms", "nan"), "--budget-ms must be >= 0"),
    (CuriosityOptions, ("--alpha", "0"), "--alpha must be a finite number > 0"),
    (CuriosityOptions, ("--gate-z", "1", "--cell-z", "2"), "--gate-z .* must be >= --cell-z"),
    (CuriosityOptions, ("--isolation-z", "high"), "--isolation-z takes a number or 'off'"),
    (CuriosityOptions, ("--k-lo", "2"), "--k-lo set the thesis interpreter's band"),
    (CuriosityOptions, ("--preset", "thesis", "--gate-z", "5"), "--gate-z set the novelty gate"),
    (CuriosityOptions, ("--words", "orb,smell"), "--words: "),
    (CuriosityOptions, ("--preset", "thesis", "--focus-group", "peak"), "--focus-group set the novelty gate"),
    (CuriosityOptions, ("--preset", "thesis", "--hold-z", "2.5"), "--hold-z set the novelty gate"),
    (CuriosityOptions, ("--hold-z", "nan"), "--hold-z must be a finite number"),
    (CuriosityOptions, ("--preset", "thesis", "--channels", "sum"), "--channels set the novelty gate"),
    (CuriosityOptions, ("--preset", "thesis", "--background"), "--background set the novelty gate"),
    (CuriosityOptions, ("--channels", "max", "--background"), "--background votes in the channels' sum"),
    (CuriosityOptions, ("--min-motion-confidence", "1.5"), r"--min-motion-confidence must be in \[0, 1\]"),
    (CuriosityOptions, ("--speck-px", "-2"), "--speck-px must be a whole number of pixels >= 0"),
    (CuriosityOptions, ("--preset", "thesis", "--speck-px", "5"), "--speck-px set the novelty gate"),
    (HybridOptions, ("--detect-every", "0"), "--detect-every must be >= 1"),
    (HybridOptions, ("--overlap", "0"), r"--overlap must be in \(0, 1\]"),
    (HybridOptions, ("--conf", "2"), r"--conf must be in \[0, 1\]"),
    (HybridOptions, ("--hfov-deg", "190"), r"--hfov-deg must be in \(0, 180\)"),
    (HybridOptions, ("--focal-px", "500", "--hfov-deg", "60"), "not both"),
    (HybridOptions, ("--altitude-m", "-1"), "--altitude-m must be > 0"),
])
def test_bad_values_are_named_once_by_their_flag(cls, argv, message):
    args = _parse(*argv)
    with pytest.raises(CLIError, match=message):
        options_from_args(cls, args)
    with pytest.raises(ValueError, match=message):  # the same check without the CLI
        cls.from_namespace(args)


def test_every_field_is_a_flag_and_a_ros_parameter_name():
    p = argparse.ArgumentParser()
    add_options(p, CuriosityOptions)
    add_options(p, HybridOptions)
    dests = {a.dest for a in p._actions}
    from dataclasses import fields

    assert {f.name for f in fields(CuriosityOptions)} | {f.name for f in fields(HybridOptions)} <= dests
