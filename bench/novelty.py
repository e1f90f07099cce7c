#!/usr/bin/env python
"""Benchmark: does the bottom-up focus find what is new, sooner and more surely than baselines?

Sequences (``hybridfocus.sim.underwater``, built from scikit-image's photos): a downward camera
drifts over a seabed texture for ``onset`` frames, then an object that was never seen before
lies fixed on the seabed in view for ``n_post`` frames. Variants per (texture, object, seed):
``normal``; ``camo`` (object chroma and mean lightness matched to the seabed under it, only its
shape and texture differ); ``control`` (the same survey without any object).

Methods, all on the same frames in the same run:

* ``bottom_up`` - the pipeline (words -> topic model -> topic perplexity -> interpreter) with
  the parameters given here;
* ``bottom_up_thesis_band`` - the same perplexity maps through the interpreter with the
  thesis band k_lo=1, k_hi=2;
* ``argmax_perplexity`` - the same maps, the highest-perplexity cell (Sunshine's white dot);
* ``spectral_residual`` - Hou & Zhang spectral-residual saliency peak (numpy; OpenCV's
  version is contrib-only);
* ``colour_rarity`` - the cell whose colours were rarest in the frames before;
* ``random`` - a uniformly random point.

Metrics per method and variant: ``hit_rate`` (focus inside the object mask dilated by 16 px,
over all post-onset frames of all sequences), per-sequence hit rates, ``frames_to_first_hit``
(post-onset frames until the first hit; ``n_post`` when never), ``auroc`` (frame-level, the
focus score of post-onset frames against the same frames of the control sequences; no focus
scores 0), and ``ms_per_frame`` (the method's own compute, excluding rendering).

The pipeline's focus at frame t describes frame t-1 (ROST interprets the previous frame's
cells); every method is scored against the mask of the frame its focus describes, over the
same post-onset frames. By default refinement does a fixed number of word resamples per frame
(``--refine-samples``) so that results do not depend on how loaded the machine is; pass
``--budget-ms`` to use the realtime time budget instead.

The seabed carries familiar clutter (rocks, starfish, weed; ``--distractors``, per view) from
the first frame: salient but not new, the case where novelty and saliency part ways;
``--distractors 0`` gives bare textures, where saliency alone does well.

Parameters: the defaults (64 px cells, K=8, band 2 sigma..inf, 1 s warm-up, 40 000 word
resamples per frame) were chosen on ``--scene-set tune``; the word types and beta (ORB, hue and
texture words, beta=0.2) on 24 development scenes of seeds 30-53, disjoint from both sets, as
the setting that clears both hit-rate targets by the widest margin (docs/running.md); the
default ``--scene-set test`` holds scenes never used for choosing them.
``--words orb,hue,intensity --beta 1`` gives ROST's word set and prior.

Prints one JSON document (and writes it to ``--out`` when given).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from _report import emit, machine_info  # noqa: E402  (bench/ is on sys.path when a script runs)

from hybridfocus.focus import (  # noqa: E402
    ColourRarity,
    PerplexityInterpreter,
    RandomFocus,
    SpectralResidualSaliency,
    argmax_focus,
    auroc,
    focus_hit,
)
from hybridfocus.pipeline import build_bottom_up_pipeline  # noqa: E402
from hybridfocus.sim.underwater import make_survey  # noqa: E402
from hybridfocus.words import default_extractor, parse_word_types  # noqa: E402

DEFAULT_SCENES = (
    ("gravel", "cup", 0),
    ("grass", "helmet", 1),
    ("brick", "crate", 2),
    ("gravel", "coin", 3),
    ("grass", "cat", 4),
    ("brick", "cup", 5),
)
#: held-out scenes: never used to choose parameters; report these
TEST_SCENES = (
    ("grass", "cup", 10),
    ("brick", "helmet", 11),
    ("gravel", "crate", 12),
    ("grass", "coin", 13),
    ("brick", "cat", 14),
    ("gravel", "cat", 15),
)
METHODS = ("bottom_up", "bottom_up_thesis_band", "argmax_perplexity", "spectral_residual", "colour_rarity", "random")
VARIANTS = ("normal", "camo", "control")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--onset", type=int, default=40, help="frames of background before the object (default 40)")
    p.add_argument("--n-post", type=int, default=40, help="frames with the object (default 40)")
    p.add_argument("--fps", type=float, default=10.0)
    p.add_argument("--scene-set", choices=("tune", "test"), default="test",
                   help="'tune': the scenes the defaults were chosen on; 'test': held-out scenes (default)")
    p.add_argument("--scenes", type=int, default=6, help="how many scenes of the set (default all 6)")
    p.add_argument("--words", default="orb,hue,texture",
                   help="word types, comma-separated from orb,hue,intensity,texture (default orb,hue,texture; ROST: orb,hue,intensity)")
    p.add_argument("--topics", type=int, default=8)
    p.add_argument("--cell-px", type=int, default=64, help="cell size of the topic model (default 64)")
    p.add_argument("--gamma", type=float, default=0.0, help="topic growth rate of the model")
    p.add_argument("--alpha", type=float, default=0.1)
    p.add_argument("--beta", type=float, default=0.2, help="topic-word prior (default 0.2; ROST's 1.0)")
    p.add_argument("--refine-samples", type=int, default=40000, help="word resamples per frame (deterministic)")
    p.add_argument("--budget-ms", type=float, default=None, help="refine for this long per frame instead")
    p.add_argument("--warmup-s", type=float, default=1.0)
    p.add_argument("--k-lo", type=float, default=2.0)
    p.add_argument("--k-hi", type=float, default=math.inf)
    p.add_argument("--scoring", default="mass")
    p.add_argument("--dilate-px", type=float, default=16.0)
    p.add_argument("--distractors", type=float, default=12.0, help="familiar clutter per view (0: bare texture)")
    p.add_argument("--seed", type=int, default=0, help="topic model seed")
    p.add_argument("--out", default=None, help="also write the JSON here")
    return p.parse_args(argv)


def _pipeline(args: argparse.Namespace):
    kw = {"refine_budget_s": args.budget_ms / 1e3} if args.budget_ms is not None else {"refine_samples": args.refine_samples}
    return build_bottom_up_pipeline(
        extractor=default_extractor(**parse_word_types(args.words)),
        n_topics=args.topics,
        warmup_s=args.warmup_s,
        k_lo=args.k_lo,
        k_hi=args.k_hi,
        scoring=args.scoring,
        cell_size_px=args.cell_px,
        random_state=args.seed,
        model_kwargs={"gamma": args.gamma, "alpha": args.alpha, "beta": args.beta},
        **kw,
    )


def run_sequence(frames: list, args: argparse.Namespace) -> dict[str, dict[int, tuple]]:
    """Per method: {frame index described -> (xy or None, score, ms)}."""
    out: dict[str, dict[int, tuple]] = {m: {} for m in METHODS}
    pipe = _pipeline(args)
    thesis = PerplexityInterpreter(k_lo=1.0, k_hi=2.0, warmup_s=args.warmup_s, image_wh=frames[0].image.shape[1::-1])
    image_baselines = {
        "spectral_residual": SpectralResidualSaliency(),
        "colour_rarity": ColourRarity(),
        "random": RandomFocus(args.seed),
    }
    for f in frames:
        step = pipe.step(f.image, f.stamp_ns)
        if step.perplexity is not None:
            j = step.perplexity_frame
            ms = step.timings_ms["total"]
            out["bottom_up"][j] = (step.focus.xy_px, step.focus.score if step.focus.has_focus else 0.0, ms)
            t0 = time.perf_counter()
            tf = thesis.update(step.perplexity)
            t1 = time.perf_counter()
            am = argmax_focus(step.perplexity)
            t2 = time.perf_counter()
            base_ms = ms - step.timings_ms["focus"]
            out["bottom_up_thesis_band"][j] = (tf.xy_px, tf.score if tf.has_focus else 0.0, base_ms + (t1 - t0) * 1e3)
            out["argmax_perplexity"][j] = (am.xy_px, am.score if am.has_focus else 0.0, base_ms + (t2 - t1) * 1e3)
        for name, method in image_baselines.items():
            t0 = time.perf_counter()
            fp = method.update(f.image, f.stamp_ns)
            ms = (time.perf_counter() - t0) * 1e3
            out[name][f.index] = (fp.xy_px, fp.score if fp.has_focus else 0.0, ms)
    return out


def main(argv: list[str] | None = None) -> dict:
    args = parse_args(argv)
    try:
        import cv2

        cv2.setNumThreads(1)
    except ImportError:  # pragma: no cover
        pass
    n_frames = args.onset + args.n_post + 1  # +1: the pipeline's focus lags by one frame
    post = range(args.onset, args.onset + args.n_post)
    scenes = (DEFAULT_SCENES if args.scene_set == "tune" else TEST_SCENES)[: args.scenes]
    # results[variant][method] -> lists
    hits = {v: {m: [] for m in METHODS} for v in ("normal", "camo")}
    first = {v: {m: [] for m in METHODS} for v in ("normal", "camo")}
    scores = {v: {m: [] for m in METHODS} for v in VARIANTS}
    ms_all = {m: [] for m in METHODS}
    t_start = time.perf_counter()
    for texture, obj, seed in scenes:
        for variant in VARIANTS:
            survey = make_survey(
                texture=texture,
                obj=obj,
                seed=seed,
                camouflage=variant == "camo",
                with_object=variant != "control",
                n_frames=n_frames,
                onset=args.onset,
                fps=args.fps,
                distractors=args.distractors,
            )
            frames = list(survey)
            res = run_sequence(frames, args)
            for m in METHODS:
                sc = [res[m][j][1] if j in res[m] else 0.0 for j in post]
                scores[variant][m].append(sc)
                ms_all[m].extend(v[2] for k, v in res[m].items() if k > 0)
                if variant == "control":
                    continue
                h = [bool(j in res[m] and focus_hit(frames[j].mask, res[m][j][0], args.dilate_px)) for j in post]
                hits[variant][m].append(h)
                first[variant][m].append(h.index(True) if any(h) else args.n_post)
            print(f"{texture}/{obj}/{variant}: bottom_up hit rate "
                  f"{np.mean(hits[variant]['bottom_up'][-1]) if variant != 'control' else float('nan'):.2f}",
                  file=sys.stderr, flush=True)
    report: dict = {
        "benchmark": "novelty",
        "config": {k: (None if isinstance(v, float) and math.isinf(v) else v) for k, v in vars(args).items()},
        "k_hi_is_inf": math.isinf(args.k_hi),
        "scenes": [list(s) for s in scenes],
        "frames_per_sequence": n_frames,
        "post_onset_frames": args.n_post,
        "methods": {},
        "machine": machine_info(),
        "wall_s": None,
    }
    for m in METHODS:
        entry = {}
        for v in ("normal", "camo"):
            hv = hits[v][m]
            pos = np.concatenate(scores[v][m])
            neg = np.concatenate(scores["control"][m])
            entry[v] = {
                "hit_rate": float(np.mean(np.concatenate(hv))),
                "hit_rate_per_sequence": [round(float(np.mean(h)), 3) for h in hv],
                "frames_to_first_hit_mean": float(np.mean(first[v][m])),
                "frames_to_first_hit": first[v][m],
                "auroc": auroc(pos, neg),
            }
        ms = np.asarray(ms_all[m])
        entry["ms_per_frame"] = {"mean": float(ms.mean()), "median": float(np.median(ms))}
        report["methods"][m] = entry
    ours = report["methods"]["bottom_up"]
    others = [m for m in METHODS if m != "bottom_up"]
    report["targets"] = {
        "normal_hit_rate_ge_0.95": ours["normal"]["hit_rate"] >= 0.95,
        "camo_hit_rate_ge_0.75": ours["camo"]["hit_rate"] >= 0.75,
        "ahead_of_every_baseline_normal": all(ours["normal"]["hit_rate"] > report["methods"][m]["normal"]["hit_rate"] for m in others),
        "ahead_of_every_baseline_camo": all(ours["camo"]["hit_rate"] > report["methods"][m]["camo"]["hit_rate"] for m in others),
    }
    report["wall_s"] = time.perf_counter() - t_start
    return emit(report, args.out)


if __name__ == "__main__":
    main()
