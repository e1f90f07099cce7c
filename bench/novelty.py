#!/usr/bin/env python
"""Benchmark: does the bottom-up curiosity focus land on what is NEW, and say "nothing" when nothing is new?

Everything runs at the library's defaults (``build_bottom_up_pipeline(preset="novelty")``); the
scene lists are in ``bench/_novelty_data.py``.

Strata
------
* ``underwater`` (``hybridfocus.sim.underwater``): a downward camera drifts over a seabed with
  familiar clutter; from frame 20 an object never seen before lies in view. Sizes 24, 48, 96,
  200 px, ``normal`` and ``camo`` (colours matched to the seabed).
* ``reef`` (``hybridfocus.sim.reef``): a second, independently written generator; from frame 30
  an object swims in across the border (``enter``) or is there (``appear``). Sizes 24, 48,
  100, 200 px, ``normal`` and ``camo``.
* ``real``: ``visp_mbt_cube`` (an arm enters over a desk; hand-checked boxes on every 5th
  frame) and ``stytra_zebrafish_free`` (a larva in a dish; background-subtraction truth dilated
  by 25 px, which covers about 40% of the 210x80 frame, so a strict hit is reported too: the
  undilated larva within 8 px). These clips are too few to split and are in BOTH splits: the
  real numbers are never held out.
* controls: the synthetic surveys without their object, and ``idtrackerai_zebrafish_tank``
  (zebrafish in view from the first frame, nothing new; first 250 frames, 640 px wide).

Methods
-------
* ``bottom_up``: the pipeline at ``--preset`` (default ``novelty``, the library default) with
  any ``--set key=value`` overrides; frame score: ``step.novelty`` (NaN counts as lowest).
* ``thesis``: ``preset="thesis"`` (the seed thesis / ROST loop) but with ``warmup_s=1.0``
  instead of its 30 s, because the sequences are only a few seconds long; frame score: the
  focus score (0 without a focus).
* ``spectral_residual``, ``colour_rarity``, ``random``: ``hybridfocus.focus`` baselines.
* ``frame_difference`` (here): |frame - previous frame| after aligning the previous frame by the
  global shift from phase correlation, blurred; the peak is the focus, its value the score.
* ``background_subtraction`` (here): OpenCV MOG2 (history 100, no shadows); the centroid of the
  largest foreground blob is the focus, its area the score. It assumes a fixed camera and is
  run and reported on the fixed-camera (real) strata only.

Metrics per stratum and method
------------------------------
* ``hit_rate``: over the frames from onset on whose truth mask is non-empty (unlabelled frames
  skipped), the fraction where the focus lies within the mask dilated by 16 px
  (``focus_hit(mask, xy, 16)``); no focus is a miss. Every method is scored against the mask
  of the frame its focus describes: the pipeline's focus describes ``step.perplexity_frame``
  (usually the previous frame), a baseline's the current frame. The last frame of each
  sequence is left out for every method (the pipeline describes it only one frame later).
* ``frames_to_first_hit``: mean over sequences of the frames from onset to the first hit (the
  number of frames scored when never hit; ``never_hit`` counts those sequences).
* ``auroc``: frame scores of the scored frames of the stratum's sequences against the frame
  scores of its generator's control sequences over the same frame range (real clips: against
  the idtracker control clip from frame 30 on).
* ``control_focus_fraction`` (control strata): fraction of control frames (same range) with a
  focus; 1.0 for baselines that always name a point.
* ``ms_per_frame``: the method's own compute per frame (not rendering or decoding; first frame
  of each sequence left out).

Targets (``targets``): per synthetic generator hit >= 0.90 normal and >= 0.75 camo; >= 0.85 on
each real fixed-camera clip; control frames with a focus <= 0.15 (each control stratum); AUROC
>= 0.95 (each novel stratum); ahead of every other method on hit rate in each stratum.

Options: ``--split dev|test`` (default ``test``, the held-out split; compare options on
``dev``), ``--quick`` (a few scenes, smoke test), ``--preset``, ``--set key=value`` (repeatable,
passed to ``build_bottom_up_pipeline``; numbers, ``inf``, ``true``/``false``/``none`` parsed),
``--seed`` (topic model and random baseline), ``--generators``, ``--out``. Progress goes to
stderr; one JSON document to stdout (and ``--out``).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

cv2.setNumThreads(1)

import _novelty_data as data  # noqa: E402  (bench/ is on sys.path when a script runs)
from _report import emit, machine_info  # noqa: E402

from hybridfocus.focus import (  # noqa: E402
    ColourRarity,
    NoveltyInterpreter,
    RandomFocus,
    SpectralResidualSaliency,
    auroc,
    focus_hit,
)
from hybridfocus.pipeline import PRESETS, build_bottom_up_pipeline  # noqa: E402
from hybridfocus.types import FocusPoint  # noqa: E402

METHODS = (
    "bottom_up",
    "thesis",
    "spectral_residual",
    "colour_rarity",
    "frame_difference",
    "background_subtraction",
    "random",
)
FIXED_CAMERA_ONLY = ("background_subtraction",)
THESIS_WARMUP_S = 1.0
DILATE_PX = 16.0
STRICT_RADIUS_PX = 8.0
TARGETS = {"normal": 0.90, "camo": 0.75, "real": 0.85, "control_focus": 0.15, "auroc": 0.95}


# --------------------------------------------------------------------------- bench baselines
def _focus(xy: tuple[float, float], score: float, stamp_ns: int) -> FocusPoint:
    return FocusPoint(xy_px=np.array([float(xy[0]), float(xy[1])]), score=float(score), source="bottom_up",
                      stamp_ns=int(stamp_ns))


class FrameDifference:
    """Motion-compensated frame difference: the peak of |frame - aligned previous frame|.

    The previous grey frame is shifted by the global translation that ``cv2.phaseCorrelate``
    (Hanning-windowed) finds between it and the current one; the absolute difference over the
    pixels both frames cover is blurred (Gaussian, ``blur_sigma_px``) and its peak is the focus,
    the peak value the score. Frames wider than ``max_width`` are block-reduced first (speed).
    The first frame has no focus.
    """

    def __init__(self, max_width: int = 320, blur_sigma_px: float = 8.0) -> None:
        self.max_width = int(max_width)
        self.blur_sigma_px = float(blur_sigma_px)
        self.reset()

    def reset(self) -> "FrameDifference":
        self._prev: np.ndarray | None = None
        self._window: np.ndarray | None = None
        return self

    def update(self, image_bgr: np.ndarray, stamp_ns: int = 0) -> FocusPoint:
        h, w = image_bgr.shape[:2]
        grey = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2GRAY).astype(np.float32)
        f = max(1, math.ceil(w / self.max_width))
        if f > 1:
            grey = cv2.resize(grey, (w // f, h // f), interpolation=cv2.INTER_AREA)
        gh, gw = grey.shape
        prev, self._prev = self._prev, grey
        if prev is None or prev.shape != grey.shape:
            return FocusPoint.none(stamp_ns)
        if self._window is None or self._window.shape != grey.shape:
            self._window = cv2.createHanningWindow((gw, gh), cv2.CV_32F)
        (dx, dy), _ = cv2.phaseCorrelate(prev, grey, self._window)
        m = np.float32([[1, 0, dx], [0, 1, dy]])
        aligned = cv2.warpAffine(prev, m, (gw, gh), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
        valid = cv2.warpAffine(np.ones_like(prev), m, (gw, gh), flags=cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_CONSTANT) > 0.999
        diff = np.where(valid, np.abs(grey - aligned), 0.0).astype(np.float32)
        diff = cv2.GaussianBlur(diff, (0, 0), max(0.5, self.blur_sigma_px / f))
        _, peak, _, loc = cv2.minMaxLoc(diff)
        x, y = (loc[0] + 0.5) * w / gw, (loc[1] + 0.5) * h / gh
        return _focus((min(x, w - 0.5), min(y, h - 0.5)), peak, stamp_ns)


class BackgroundSubtraction:
    """OpenCV MOG2 background subtraction: the largest foreground blob's centroid.

    ``cv2.createBackgroundSubtractorMOG2(history, detectShadows=False)`` on the BGR frame; the
    foreground is opened (3x3) against single-pixel noise; the centroid of the largest
    8-connected blob is the focus and its area (pixels) the score. No foreground: no focus.
    Assumes a fixed camera.
    """

    def __init__(self, history: int = 100) -> None:
        self.history = int(history)
        self.reset()

    def reset(self) -> "BackgroundSubtraction":
        self._mog = cv2.createBackgroundSubtractorMOG2(history=self.history, detectShadows=False)
        self._k3 = np.ones((3, 3), np.uint8)
        return self

    def update(self, image_bgr: np.ndarray, stamp_ns: int = 0) -> FocusPoint:
        fg = (self._mog.apply(image_bgr) > 0).astype(np.uint8)
        fg = cv2.morphologyEx(fg, cv2.MORPH_OPEN, self._k3)
        n, _, stats, cents = cv2.connectedComponentsWithStats(fg, connectivity=8)
        if n <= 1:
            return FocusPoint.none(stamp_ns)
        k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        return _focus(tuple(cents[k]), float(stats[k, cv2.CC_STAT_AREA]), stamp_ns)


# --------------------------------------------------------------------------- arguments
def _parse_value(text: str):
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    if low in ("none", "null"):
        return None
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)  # also inf, -inf, nan
    except ValueError:
        return text


def parse_overrides(items: list[str] | None) -> dict:
    out = {}
    for item in items or ():
        if "=" not in item:
            raise SystemExit(f"--set expects key=value, got {item!r}")
        k, v = item.split("=", 1)
        out[k.strip()] = _parse_value(v)
    return out


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--split", choices=("dev", "test"), default="test",
                   help="'dev': for choosing options; 'test': held-out scenes (default)")
    p.add_argument("--quick", action="store_true", help="a few scenes and short real clips (smoke test)")
    p.add_argument("--preset", choices=tuple(PRESETS), default="novelty", help="preset of the bottom_up method")
    p.add_argument("--set", dest="overrides", action="append", metavar="KEY=VALUE",
                   help="override passed to build_bottom_up_pipeline for bottom_up (repeatable)")
    p.add_argument("--generators", default="underwater,reef,real",
                   help="comma-separated subset of underwater,reef,real (default all)")
    p.add_argument("--seed", type=int, default=0, help="topic model seed (and the random baseline's)")
    p.add_argument("--out", default=None, help="also write the JSON here")
    args = p.parse_args(argv)
    args.set_kwargs = parse_overrides(args.overrides)
    gens = tuple(g.strip() for g in args.generators.split(",") if g.strip())
    bad = [g for g in gens if g not in ("underwater", "reef", "real")]
    if bad or not gens:
        p.error(f"--generators: unknown {bad}")
    args.generator_list = gens
    return args


# --------------------------------------------------------------------------- running
def render(scene: data.Scene) -> tuple[list, dict]:
    """Frames of a scene and its scoring info ``{"start", "strict_masks"}``."""
    if scene.generator == "underwater":
        from hybridfocus.sim.underwater import make_survey

        return list(make_survey(**scene.kwargs)), {"start": data.ONSET["underwater"]}
    if scene.generator == "reef":
        from hybridfocus.sim.reef import make_reef_survey

        return list(make_reef_survey(**scene.kwargs)), {"start": data.ONSET["reef"]}
    from _real import load_real_clip, real_clips, stytra_truth

    clip = scene.kwargs["clip"]
    frames = load_real_clip(clip, max_frames=scene.kwargs["max_frames"], max_width=scene.kwargs["max_width"])
    info = real_clips()[clip]
    start = data.REAL_CONTROL_FROM if info["onset"] is None else int(info["onset"])
    extra: dict = {"start": start}
    if clip == "stytra_zebrafish_free":
        extra["strict_masks"] = stytra_truth(0)
    return frames, extra


def _make_pipeline(preset: str, seed: int, overrides: dict):
    return build_bottom_up_pipeline(preset=preset, random_state=seed, **overrides)


def run_sequence(scene: data.Scene, frames: list, args: argparse.Namespace) -> dict[str, dict[int, tuple]]:
    """Per method: {index of the frame described -> (xy or None, frame score, ms)}."""
    methods = [m for m in METHODS if scene.fixed_camera or m not in FIXED_CAMERA_ONLY]
    out: dict[str, dict[int, tuple]] = {m: {} for m in methods}
    pipes = {
        "bottom_up": _make_pipeline(args.preset, args.seed, args.set_kwargs),
        "thesis": _make_pipeline("thesis", args.seed, {"warmup_s": THESIS_WARMUP_S}),
    }
    novelty_scored = {k: isinstance(p.interpreter, NoveltyInterpreter) for k, p in pipes.items()}
    baselines = {
        "spectral_residual": SpectralResidualSaliency(),
        "colour_rarity": ColourRarity(),
        "frame_difference": FrameDifference(),
        "background_subtraction": BackgroundSubtraction(),
        "random": RandomFocus(args.seed),
    }
    baselines = {k: v for k, v in baselines.items() if k in out}
    for f in frames:
        for name, pipe in pipes.items():
            step = pipe.step(f.image, f.stamp_ns)
            j = step.perplexity_frame
            if j is None:
                continue
            fp = step.focus
            if novelty_scored[name]:
                score = float(step.novelty) if math.isfinite(step.novelty) else -math.inf
            else:
                score = float(fp.score) if fp.has_focus else 0.0
            out[name][int(j)] = (fp.xy_px if fp.has_focus else None, score, float(step.timings_ms["total"]), f.index)
        for name, method in baselines.items():
            t0 = time.perf_counter()
            fp = method.update(f.image, f.stamp_ns)
            ms = (time.perf_counter() - t0) * 1e3
            out[name][f.index] = (fp.xy_px if fp.has_focus else None, float(fp.score) if fp.has_focus else 0.0, ms,
                                  f.index)
    return out


def score_sequence(scene: data.Scene, frames: list, extra: dict, res: dict) -> dict:
    """Per-method hits, first hit, frame scores, focus flags and timings of one sequence."""
    n = len(frames)
    start = int(extra["start"])
    window = range(start, n - 1)  # the last frame is described by the pipeline only one step later
    is_control = scene.variant == "control"
    scored = [j for j in window if frames[j].mask is not None and bool(np.any(frames[j].mask))]
    strict = extra.get("strict_masks")
    strict_frames = [j for j in window if strict is not None and j < len(strict) and bool(np.any(strict[j]))]
    rec: dict = {"name": scene.name, "generator": scene.generator, "variant": scene.variant,
                 "size_px": scene.size_px, "entry": scene.entry, "n_frames": n, "start": start, "methods": {}}
    for m, r in res.items():
        ms = [v[2] for v in r.values() if v[3] > 0]
        e: dict = {"ms": ms}
        if is_control:
            e["scores"] = [r[j][1] if j in r else -math.inf for j in window]
            e["focus"] = [bool(j in r and r[j][0] is not None) for j in window]
        else:
            hits = [bool(j in r and focus_hit(frames[j].mask, r[j][0], DILATE_PX)) for j in scored]
            e["hits"] = hits
            first = next((j - start for j, h in zip(scored, hits) if h), None)
            e["first_hit"] = first if first is not None else len(window)
            e["never_hit"] = first is None
            e["scores"] = [r[j][1] if j in r else -math.inf for j in scored]
            if strict is not None:
                e["strict_hits"] = [bool(j in r and focus_hit(strict[j], r[j][0], STRICT_RADIUS_PX))
                                    for j in strict_frames]
        rec["methods"][m] = e
    rec["n_scored_frames"] = len(window) if is_control else len(scored)
    return rec


# --------------------------------------------------------------------------- aggregation
def _clean(x):
    """JSON-safe: NaN and infinities become None."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, np.generic):
        return _clean(x.item())
    return x


def _r(x, nd: int = 3):
    return None if x is None or not math.isfinite(x) else round(float(x), nd)


def strata_of(rec: dict) -> list[str]:
    g, v = rec["generator"], rec["variant"]
    if g == "real":
        return ["real/control"] if v == "control" else [rec["name"]]
    if v == "control":
        return [f"{g}/control"]
    out = [f"{g}/{v}", f"{g}/{rec['size_px']}px/{v}"]
    if g == "reef":
        out.append(f"reef/{rec['entry']}/{v}")
    return out


def control_of(stratum: str) -> str:
    return stratum.split("/")[0] + "/control"


def aggregate(records: list[dict]) -> dict:
    groups: dict[str, list[dict]] = {}
    for rec in records:
        for s in strata_of(rec):
            groups.setdefault(s, []).append(rec)
    strata: dict = {}
    for s in sorted(groups, key=_stratum_order):
        recs = groups[s]
        is_control = s.endswith("/control")
        methods = [m for m in METHODS if all(m in r["methods"] for r in recs)]
        entry: dict = {"kind": "control" if is_control else "novel", "n_sequences": len(recs),
                       "n_scored_frames": int(sum(r["n_scored_frames"] for r in recs)), "methods": {}}
        if not is_control:
            entry["control"] = control_of(s)
        for m in methods:
            ms = np.concatenate([np.asarray(r["methods"][m]["ms"], float) for r in recs])
            me: dict = {}
            if is_control:
                foc = np.concatenate([np.asarray(r["methods"][m]["focus"], bool) for r in recs])
                me["control_focus_fraction"] = float(foc.mean()) if foc.size else math.nan
            else:
                hits = np.concatenate([np.asarray(r["methods"][m]["hits"], bool) for r in recs])
                me["hit_rate"] = float(hits.mean()) if hits.size else math.nan
                if len(recs) > 1:
                    me["hit_rate_per_sequence"] = [_r(float(np.mean(r["methods"][m]["hits"])))
                                                   if r["methods"][m]["hits"] else None for r in recs]
                me["frames_to_first_hit"] = float(np.mean([r["methods"][m]["first_hit"] for r in recs]))
                me["never_hit"] = int(sum(r["methods"][m]["never_hit"] for r in recs))
                if all("strict_hits" in r["methods"][m] for r in recs):
                    sh = np.concatenate([np.asarray(r["methods"][m]["strict_hits"], bool) for r in recs])
                    me["hit_rate_strict"] = float(sh.mean()) if sh.size else math.nan
                ctrl = groups.get(control_of(s), [])
                pos = np.concatenate([np.asarray(r["methods"][m]["scores"], float) for r in recs])
                neg = [np.asarray(r["methods"][m]["scores"], float) for r in ctrl if m in r["methods"]]
                me["auroc"] = auroc(pos, np.concatenate(neg)) if neg else math.nan
            me["ms_per_frame"] = {"mean": float(ms.mean()) if ms.size else math.nan,
                                  "median": float(np.median(ms)) if ms.size else math.nan}
            entry["methods"][m] = me
        strata[s] = entry
    return strata


def _stratum_order(s: str):
    gen_rank = {"underwater": 0, "reef": 1, "real": 2}
    parts = s.split("/")
    v = parts[-1]
    v_rank = {"normal": 0, "camo": 1, "control": 3}.get(v, 2)
    detail = 0 if len(parts) == 2 else 1
    sub = parts[1] if len(parts) > 2 else ""
    size = int(sub[:-2]) if sub.endswith("px") and sub[:-2].isdigit() else -1
    return (gen_rank.get(parts[0], 9), detail, v_rank if detail == 0 else 0, sub.endswith("px"), size, sub, v_rank)


def headline_strata(strata: dict) -> list[str]:
    """The strata the targets are judged on: generator x variant, each real clip, the controls."""
    out = []
    for s in strata:
        parts = s.split("/")
        if parts[0] == "real" or len(parts) == 2:
            out.append(s)
    return out


def targets(strata: dict) -> dict:
    t: dict = {}
    ours = "bottom_up"

    def add(key, value, threshold, ge=True):
        ok = value is not None and math.isfinite(value) and (value >= threshold if ge else value <= threshold)
        t[key] = {"value": _r(value), "threshold": threshold, "pass": bool(ok)}

    for s in headline_strata(strata):
        e = strata[s]
        if ours not in e["methods"]:
            continue
        me = e["methods"][ours]
        if e["kind"] == "control":
            add(f"{s}: control_focus_fraction<=", me["control_focus_fraction"], TARGETS["control_focus"], ge=False)
            continue
        v = s.split("/")[-1]
        thr = TARGETS["real"] if s.startswith("real/") else TARGETS.get(v)
        if thr is not None:
            add(f"{s}: hit_rate>=", me["hit_rate"], thr)
        add(f"{s}: auroc>=", me["auroc"], TARGETS["auroc"])
    # ahead of every other method on hit rate, in every novel stratum (fine ones included)
    behind: dict = {}
    for s, e in strata.items():
        if e["kind"] != "novel" or ours not in e["methods"]:
            continue
        h = e["methods"][ours]["hit_rate"]
        lost = [m for m, me in e["methods"].items() if m != ours and not (h > me["hit_rate"])]
        if lost:
            behind[s] = lost
        if s in headline_strata(strata):
            t[f"{s}: ahead_of_every_baseline"] = {"pass": not lost, "not_ahead_of": lost}
    t["all_pass"] = all(v["pass"] for v in t.values() if isinstance(v, dict))
    t["strata_not_ahead (incl. size/entry strata)"] = behind
    return t


def summary_table(strata: dict) -> dict:
    """Compact view: stratum -> method -> hit rate (novel) or control focus fraction (control)."""
    rows = {}
    for s, e in strata.items():
        key = "control_focus_fraction" if e["kind"] == "control" else "hit_rate"
        rows[s] = {m: _r(me[key]) for m, me in e["methods"].items()}
    return rows


# --------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> dict:
    args = parse_args(argv)
    scene_list = (data.quick_scenes if args.quick else data.scenes)(args.split, args.generator_list)
    t_start = time.perf_counter()
    records = []
    for i, scene in enumerate(scene_list):
        t0 = time.perf_counter()
        try:
            frames, extra = render(scene)
        except FileNotFoundError as exc:  # real footage not installed here
            print(f"[{i + 1}/{len(scene_list)}] {scene.name}: skipped ({exc})", file=sys.stderr, flush=True)
            continue
        t1 = time.perf_counter()
        res = run_sequence(scene, frames, args)
        rec = score_sequence(scene, frames, extra, res)
        records.append(rec)
        bu = rec["methods"]["bottom_up"]
        if scene.variant == "control":
            msg = f"focus on {np.mean(bu['focus']) if bu['focus'] else float('nan'):.2f} of control frames"
        else:
            msg = f"hit {np.mean(bu['hits']) if bu['hits'] else float('nan'):.2f}"
            if "strict_hits" in bu:
                msg += f" (strict {np.mean(bu['strict_hits']) if bu['strict_hits'] else float('nan'):.2f})"
        print(f"[{i + 1}/{len(scene_list)}] {scene.name}: bottom_up {msg}; render {t1 - t0:.1f} s, "
              f"run {time.perf_counter() - t1:.1f} s, total {time.perf_counter() - t_start:.0f} s",
              file=sys.stderr, flush=True)
        del frames, res
    strata = aggregate(records)
    report: dict = {
        "benchmark": "novelty",
        "split": args.split,
        "quick": args.quick,
        "config": {
            "preset": args.preset,
            "overrides": args.set_kwargs,
            "preset_options": PRESETS[args.preset],
            "seed": args.seed,
            "generators": list(args.generator_list),
            "thesis": {"preset": "thesis", "warmup_s": THESIS_WARMUP_S,
                       "note": "the thesis preset's 30 s warm-up is longer than the sequences; 1 s used instead"},
            "dilate_px": DILATE_PX,
            "stytra_strict": {"truth": "stytra_truth(0) (undilated)", "radius_px": STRICT_RADIUS_PX},
        },
        "protocol": {
            "frames_per_synthetic_sequence": data.N_FRAMES,
            "onset": dict(data.ONSET),
            "fps_synthetic": data.FPS,
            "scored_frames": "from onset to the second-to-last frame, non-empty truth only (unlabelled skipped); "
                             "controls: the same frame range (idtracker: from frame "
                             f"{data.REAL_CONTROL_FROM})",
            "described_frame": "bottom_up/thesis: step.perplexity_frame; baselines: the current frame",
            "frame_scores": "bottom_up: step.novelty (NaN lowest) for the novelty interpreter, else focus score; "
                            "thesis: focus score (0 without focus); baselines: focus score (0 without focus)",
            "auroc": "scored frames of a novel stratum vs control frames of the same generator "
                     "(real clips vs the idtracker control clip)",
            "background_subtraction": "fixed-camera strata (real) only",
            "ahead_of_every_baseline": "bottom_up's hit rate strictly above every other method's in the stratum, "
                                       "the thesis method included",
            "hit_rate_strict": "stytra only: the undilated larva mask (stytra_truth(0)) within 8 px",
            "real_clips": "visp_mbt_cube and stytra_zebrafish_free (and the idtracker control) are in BOTH splits "
                          "(too few to split); real numbers are not held out",
            "split_seeds": data.split_seeds(args.split),
            "real_max_frames": data.REAL_MAX_FRAMES,
        },
        "n_sequences": len(records),
        "sequences": [{"name": r["name"], "n_frames": r["n_frames"], "n_scored_frames": r["n_scored_frames"]}
                      for r in records],
        "summary": summary_table(strata),
        "strata": strata,
        "targets": targets(strata),
        "machine": machine_info(),
        "wall_s": time.perf_counter() - t_start,
    }
    return emit(_clean(report), args.out)


if __name__ == "__main__":
    main()
