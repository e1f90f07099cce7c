#!/usr/bin/env python
"""Benchmark: does the hybrid focus look at what is new rather than at what is known, steadily?

Sequences (``hybridfocus.sim.mixed``, built from scikit-image's photos): a camera drifts over a
photo-textured floor for ``onset`` frames; then two objects lie fixed in the world, both in view
for ``n_post`` frames: a **known** one the shipped NanoDet COCO detector recognises at this scale
(a crop of ``astronaut``: ``person``, or of ``chelsea``: ``cat``) and an **unknown** painted crate
that no COCO class describes. A ``known_only`` variant leaves the crate out.

Methods, on the same frames and the same perplexity maps in the same run:

* ``bottom_up`` - the curiosity loop alone (words -> topic model -> topic perplexity ->
  interpreter), the focus ``hybridfocus run --focus bottom-up`` gives;
* ``hybrid`` - the same loop, the shipped NanoDet on every ``--detect-every``-th described frame,
  visual ego-motion (phase correlation; ``--motion truth`` uses the scene's exact shifts) and
  :class:`hybridfocus.focus.hybrid.HybridFocus`: what ``hybridfocus run --focus hybrid`` does.

Metrics per method (post-onset frames of all sequences; the focus of step t describes frame t-1
and is scored against that frame's masks):

* ``novel_hit_rate`` - focus inside the unknown object's mask dilated by 16 px (mixed variant);
* ``known_focus_rate`` - focus inside the known object's mask dilated by 16 px (each variant);
* ``jitter_px`` - how far the focus moves from frame to frame beyond the camera's own motion,
  ``|f_t - (f_{t-1} + shift_t)|`` with the true scene shift, over consecutive post-onset frames
  that both have a focus (median, mean, p95); a focus held on a world-fixed object scores ~0;
* ``ms_per_frame`` and ``fps`` - the method's compute per frame (``bottom_up``: its stages;
  ``hybrid``: those plus ego-motion, detection and the hybrid decision), excluding rendering;
* ``speed_640x480`` - wall-clock frames/s on a 640x480 survey of the bottom-up loop alone and of
  the hybrid loop with the detector inline and beside the loop (``detect_beside``, a worker
  thread on the second core), interleaved in ``--speed-rounds`` rounds (default 3; the median
  is reported with every round; target: beside >= 40 frames/s).

Also reported: the hybrid decisions' histogram, how often NanoDet found the known object, and the
visual ego-motion error against the true shifts. Targets (hybrid): novel hit rate >= 0.9 and
known-object focus rate <= 0.05. Prints one JSON document (and writes it to ``--out``).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections import Counter

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from _report import emit, machine_info  # noqa: E402  (bench/ is on sys.path when a script runs)

from hybridfocus.detect import load_detector  # noqa: E402
from hybridfocus.focus import focus_hit  # noqa: E402
from hybridfocus.hybrid_pipeline import build_hybrid_pipeline  # noqa: E402
from hybridfocus.sim.mixed import MixedScene  # noqa: E402

DEFAULT_SCENES = (
    ("gravel", "person", 0),
    ("grass", "cat", 1),
    ("brick", "person", 2),
    ("gravel", "cat", 3),
    ("grass", "person", 4),
    ("brick", "cat", 5),
    ("gravel", "person", 6),
    ("grass", "cat", 7),
)
METHODS = ("bottom_up", "hybrid")
VARIANTS = ("mixed", "known_only")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--onset", type=int, default=40, help="frames of background before the objects (default 40)")
    p.add_argument("--n-post", type=int, default=40, help="frames with the objects (default 40)")
    p.add_argument("--fps", type=float, default=10.0)
    p.add_argument("--scenes", type=int, default=len(DEFAULT_SCENES), help=f"how many of the {len(DEFAULT_SCENES)} scenes")
    p.add_argument("--variants", default=",".join(VARIANTS), help="comma-separated subset of " + ",".join(VARIANTS))
    p.add_argument("--topics", type=int, default=16)
    p.add_argument("--refine-samples", type=int, default=40000, help="word resamples per frame (deterministic)")
    p.add_argument("--budget-ms", type=float, default=None, help="refine for this long per frame instead")
    p.add_argument("--warmup-s", type=float, default=1.0)
    p.add_argument("--preset", choices=("novelty", "thesis"), default="novelty", help="bottom-up preset (default novelty, the library default)")
    p.add_argument("--k-lo", type=float, default=1.0, help="thesis band (--preset thesis only)")
    p.add_argument("--k-hi", type=float, default=math.inf, help="thesis band (--preset thesis only)")
    p.add_argument("--detect-every", type=int, default=3)
    p.add_argument("--model", default=None, help="detector model file (default: the shipped NanoDet)")
    p.add_argument("--detect-beside", action="store_true", help="score the hybrid focus with the detector beside the loop")
    p.add_argument("--speed-frames", type=int, default=150, help="frames per method of the 640x480 speed run (0: skip it)")
    p.add_argument("--speed-rounds", type=int, default=3, help="interleaved rounds of the speed run (default 3; the median is reported)")
    p.add_argument("--motion", choices=("visual", "truth"), default="visual", help="ego-motion source for the hybrid focus")
    p.add_argument("--dilate-px", type=float, default=16.0)
    p.add_argument("--seed", type=int, default=0, help="topic model seed")
    p.add_argument("--out", default=None, help="also write the JSON here")
    args = p.parse_args(argv)
    if args.speed_rounds < 1:
        p.error(f"--speed-rounds must be at least 1, got {args.speed_rounds}")
    return args


def run_sequence(scene: MixedScene, detector, args: argparse.Namespace) -> dict:
    """Per described frame: both methods' focus and ms, the decision, detection and motion."""
    kw = {"refine_budget_s": args.budget_ms / 1e3} if args.budget_ms is not None else {"refine_samples": args.refine_samples, "refine_budget_s": None}
    motion = scene.shift_trajectory() if args.motion == "truth" else None
    pipe = build_hybrid_pipeline(
        detector,
        detect_every=args.detect_every,
        detect_beside=args.detect_beside,
        motion=motion,
        n_topics=args.topics,
        warmup_s=args.warmup_s,
        **({"preset": "thesis", "k_lo": args.k_lo, "k_hi": args.k_hi} if args.preset == "thesis" else {}),
        random_state=args.seed,
        **kw,
    )
    rows = {}
    for f in scene:
        s = pipe.step(f.image, f.stamp_ns)
        if s.hybrid is None:
            continue
        t = s.timings_ms
        bu_ms = sum(t[k] for k in ("words", "fit", "refine", "perplexity", "focus"))
        rows[s.perplexity_frame] = {
            "bottom_up": (s.bottom_up_focus.xy_px, bu_ms),
            "hybrid": (s.focus.xy_px, t["total"]),
            "decision": s.decision,
            "detected_known": None if s.detections is None else scene.known_class in s.detections.labels,
            "detector_ran": s.detections is not None,
            "motion": s.motion.shift_px,
        }
    return rows


def _jitter(xy: list, shifts: list) -> list[float]:
    out = []
    for k in range(1, len(xy)):
        if xy[k] is not None and xy[k - 1] is not None:
            out.append(float(np.hypot(*(np.asarray(xy[k]) - (np.asarray(xy[k - 1]) + shifts[k])))))
    return out


def _stats(v: list[float]) -> dict:
    if not v:
        return {"median": None, "mean": None, "p95": None, "n": 0}
    a = np.asarray(v)
    return {"median": float(np.median(a)), "mean": float(a.mean()), "p95": float(np.percentile(a, 95)), "n": int(a.size)}


def speed_report(n_frames: int, detector, detect_every: int, rounds: int = 3) -> dict:
    """Wall-clock frames/s at 640x480 (an underwater survey) of the bottom-up loop alone and of the
    hybrid loop with the detector inline and beside (a worker thread), interleaved in rounds."""
    from hybridfocus.pipeline import build_bottom_up_pipeline
    from hybridfocus.sim.underwater import make_survey

    frames = list(make_survey(image_wh=(640, 480), n_frames=n_frames + 10, onset=n_frames // 3, seed=3))
    builders = {
        "bottom_up": lambda: build_bottom_up_pipeline(),
        "hybrid_inline": lambda: build_hybrid_pipeline(detector, detect_every=detect_every),
        "hybrid_beside": lambda: build_hybrid_pipeline(detector, detect_every=detect_every, detect_beside=True),
    }
    fps: dict[str, list[float]] = {k: [] for k in builders}
    for _ in range(rounds):
        for name, build in builders.items():
            pipe = build()
            for f in frames[:10]:  # kernels loaded, statistics warm
                pipe.step(f.image, f.stamp_ns)
            t0 = time.perf_counter()
            for f in frames[10:]:
                pipe.step(f.image, f.stamp_ns)
            fps[name].append(n_frames / (time.perf_counter() - t0))
            if hasattr(pipe, "close"):
                pipe.close()
    out = {k: {"fps_median": float(np.median(v)), "fps_rounds": [round(x, 1) for x in v]} for k, v in fps.items()}
    out["beside_over_inline"] = out["hybrid_beside"]["fps_median"] / out["hybrid_inline"]["fps_median"]
    out["image_wh"], out["frames"], out["detect_every"], out["cpu_count"] = [640, 480], n_frames, detect_every, os.cpu_count()
    return out


def main(argv: list[str] | None = None) -> dict:
    args = parse_args(argv)
    variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    bad = [v for v in variants if v not in VARIANTS]
    if bad:
        raise SystemExit(f"unknown variant(s) {bad}; choose from {list(VARIANTS)}")
    try:
        import cv2

        cv2.setNumThreads(1)
    except ImportError:  # pragma: no cover
        pass
    detector = load_detector(args.model)
    n_frames = args.onset + args.n_post + 1  # +1: the focus lags by one frame
    post = range(args.onset, args.onset + args.n_post)
    scenes = DEFAULT_SCENES[: args.scenes]
    novel = {m: [] for m in METHODS}
    known = {v: {m: [] for m in METHODS} for v in variants}
    jitter = {m: [] for m in METHODS}
    ms = {m: [] for m in METHODS}
    decisions = {v: Counter() for v in variants}
    detected, motion_err, ran = [], [], []
    t_start = time.perf_counter()
    for texture, known_obj, seed in scenes:
        for variant in variants:
            scene = MixedScene(
                texture=texture, known=known_obj, seed=seed, n_frames=n_frames, onset=args.onset, fps=args.fps,
                with_unknown=variant == "mixed",
            )
            rows = run_sequence(scene, detector, args)
            masks = {j: scene.masks(j) for j in post}
            shifts = [scene.image_shift(j) for j in post]
            for m in METHODS:
                xy = [rows[j][m][0] if j in rows else None for j in post]
                known[variant][m].append([focus_hit(masks[j][0], p, args.dilate_px) for j, p in zip(post, xy)])
                if variant == "mixed":
                    novel[m].append([focus_hit(masks[j][1], p, args.dilate_px) for j, p in zip(post, xy)])
                    jitter[m].extend(_jitter(xy, shifts))
                ms[m].extend(r[m][1] for j, r in rows.items() if j > 0)
            decisions[variant].update(rows[j]["decision"] for j in post if j in rows)
            detected.extend(rows[j]["detected_known"] for j in post if j in rows and rows[j]["detected_known"] is not None)
            ran.extend(r["detector_ran"] for r in rows.values())
            motion_err.extend(float(np.hypot(*(rows[j]["motion"] - scene.image_shift(j)))) for j in rows if j > 0)
            line = " ".join(f"{m} known {np.mean(known[variant][m][-1]):.2f}" + (f" novel {np.mean(novel[m][-1]):.2f}" if variant == "mixed" else "") for m in METHODS)
            print(f"{texture}/{known_obj}/{seed}/{variant}: {line}", file=sys.stderr, flush=True)
    report: dict = {
        "benchmark": "hybrid",
        "config": {k: (None if isinstance(v, float) and math.isinf(v) else v) for k, v in vars(args).items()},
        "k_hi_is_inf": math.isinf(args.k_hi),
        "scenes": [list(s) for s in scenes],
        "variants": variants,
        "frames_per_sequence": n_frames,
        "post_onset_frames": args.n_post,
        "methods": {},
        "hybrid_decisions": {v: dict(decisions[v]) for v in variants},
        "known_object_detected_rate": float(np.mean(detected)) if detected else None,
        "detector_runs_per_frame": float(np.mean(ran)) if ran else None,
        "ego_motion_error_px": _stats(motion_err) | {"max": max(motion_err) if motion_err else None},
        "machine": machine_info(),
        "wall_s": None,
    }
    for m in METHODS:
        a = np.asarray(ms[m])
        entry: dict = {"ms_per_frame": {"mean": float(a.mean()), "median": float(np.median(a))}, "fps": float(1e3 / a.mean())}
        if novel[m]:
            entry["novel_hit_rate"] = float(np.mean(np.concatenate(novel[m])))
            entry["novel_hit_rate_per_sequence"] = [round(float(np.mean(h)), 3) for h in novel[m]]
            entry["jitter_px"] = _stats(jitter[m])
        for v in variants:
            entry[f"known_focus_rate_{v}"] = float(np.mean(np.concatenate(known[v][m])))
            entry[f"known_focus_rate_{v}_per_sequence"] = [round(float(np.mean(h)), 3) for h in known[v][m]]
        report["methods"][m] = entry
    hy = report["methods"]["hybrid"]
    targets = {}
    if "novel_hit_rate" in hy:
        targets["hybrid_novel_hit_rate_ge_0.9"] = hy["novel_hit_rate"] >= 0.9
    for v in variants:
        targets[f"hybrid_known_focus_rate_{v}_le_0.05"] = hy[f"known_focus_rate_{v}"] <= 0.05
    if args.speed_frames > 0:
        report["speed_640x480"] = speed_report(args.speed_frames, detector, args.detect_every, rounds=args.speed_rounds)
        targets["hybrid_beside_ge_40_fps"] = report["speed_640x480"]["hybrid_beside"]["fps_median"] >= 40
    report["targets"] = targets
    report["wall_s"] = time.perf_counter() - t_start
    return emit(report, args.out)


if __name__ == "__main__":
    main()
