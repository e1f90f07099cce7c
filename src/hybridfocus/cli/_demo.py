"""``hybridfocus demo --out DIR``: a synthetic underwater survey, and the curiosity loop on it.

Generates ``DIR/survey.mp4`` (H.264; a downward camera drifting over a photo-textured
seabed with familiar clutter, water colour cast and haze; an object new to the scene
drifts into view) and ``DIR/truth.csv`` (the object's box per frame), then runs the same
loop as ``hybridfocus run`` on the video and writes its outputs next to them. Finally it
scores the focus against the truth and says where everything is.
"""

from __future__ import annotations

import argparse
import csv
import logging
from pathlib import Path

import numpy as np

from . import CLIError
from ._run import FOCUS_BUILDERS, _check_args, _params, _report, add_pipeline_arguments, execute_run

__all__ = ["register", "DEMO_DEFAULTS"]

log = logging.getLogger("hybridfocus.demo")

#: pipeline settings the demo uses unless told otherwise: none, the run's defaults (the novelty preset)
DEMO_DEFAULTS: dict = {}


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "demo",
        help="make a synthetic underwater survey and find the new object in it",
        description="Generate a short synthetic underwater survey video, run the curiosity loop on it, "
        "and report where the outputs are.",
    )
    p.add_argument("--out", default="demo_out", metavar="DIR", help="output folder (default demo_out)")
    g = p.add_argument_group("survey")
    g.add_argument("--frames", type=int, default=120, help="frames in the survey (default 120)")
    g.add_argument("--onset", type=int, default=None,
                   help="about when the object drifts into view (default 5/12 of --frames: 50 of 120)")
    g.add_argument("--survey-fps", type=float, default=10.0, help="frame rate of the survey (default 10)")
    g.add_argument("--texture", default="gravel", choices=("gravel", "grass", "brick"), help="seabed texture (default gravel)")
    g.add_argument("--object", default="crate", choices=("cup", "helmet", "coin", "cat", "crate"), help="the new object (default crate)")
    g.add_argument("--camouflage", action="store_true", help="match the object's colours to the seabed")
    g.add_argument("--survey-seed", type=int, default=2, help="seed of the survey (default 2)")
    g.add_argument("--size", default="640x480", help="frame size WxH (default 640x480)")
    add_pipeline_arguments(p)
    p.add_argument("--no-report", action="store_true", help="do not write DIR/report.html")
    p.set_defaults(func=_main)


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise CLIError(f"--size must look like 640x480, got {text!r}") from None
    if w < 64 or h < 64:
        raise CLIError(f"--size must be at least 64x64, got {text!r}")
    return w, h


def _main(args: argparse.Namespace) -> int:
    from ..focus import focus_hit
    from ..io import H264Writer, open_source
    from ..sim.underwater import UnderwaterSurvey, SurveyConfig

    args.fps = None
    _check_args(args)
    if args.frames < 2:
        raise CLIError(f"--frames must be >= 2, got {args.frames}")
    if args.onset is None:
        args.onset = args.frames * 5 // 12
    if not 0 <= args.onset < args.frames:
        raise CLIError(f"--onset must be in [0, --frames), got {args.onset}")
    if not 0.5 <= args.survey_fps <= 240:  # the H.264 encoder's range (ffmpeg fails below)
        raise CLIError(f"--survey-fps must be in [0.5, 240], got {args.survey_fps}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    w, h = _size(args.size)
    survey = UnderwaterSurvey(
        SurveyConfig(
            image_wh=(w, h),
            n_frames=args.frames,
            onset=args.onset,
            fps=args.survey_fps,
            texture=args.texture,
            obj=args.object,
            camouflage=args.camouflage,
            entry="drift",
            object_size_px=max(16, min(128, min(w, h) // 4)),
            distractors=12.0,
            seed=args.survey_seed,
        )
    )
    video = out / "survey.mp4"
    truth = out / "truth.csv"
    log.info("generating a %d-frame %dx%d survey: %s seabed, a %s%s drifts into view", args.frames, w, h, args.texture, args.object, " (camouflaged)" if args.camouflage else "")
    masks = []
    with H264Writer(video, fps=args.survey_fps, crf=18) as vw, open(truth, "w", newline="") as fh:
        tw = csv.writer(fh, lineterminator="\n")
        tw.writerow(["frame", "t_s", "visible", "x0_px", "y0_px", "x1_px", "y1_px"])
        for f in survey:
            vw.write(f.image)
            masks.append(np.packbits(f.mask))
            if f.mask.any():
                ys, xs = np.nonzero(f.mask)
                tw.writerow([f.index, f"{f.stamp_ns * 1e-9:.6f}", 1, xs.min(), ys.min(), xs.max() + 1, ys.max() + 1])
            else:
                tw.writerow([f.index, f"{f.stamp_ns * 1e-9:.6f}", 0, "", "", "", ""])
    hits: list[bool] = []

    def score(frame, step) -> None:
        j = step.perplexity_frame
        if j is None:
            return
        m = np.unpackbits(masks[j])[: w * h].reshape(h, w).astype(bool)
        if m.any():
            hits.append(focus_hit(m, step.focus.xy_px))

    source = open_source(video, max_frames=args.max_frames)
    with source:
        pipeline = FOCUS_BUILDERS[args.focus](args)
        summary = execute_run(source, out, pipeline, video=not args.no_video, params=_params(args), on_step=score)
    first = next((i for i, hh in enumerate(hits) if hh), None)
    demo = {
        "survey": str(video),
        "truth": str(truth),
        "frames_with_object": len(hits),
        "hit_rate": float(np.mean(hits)) if hits else None,
        "frames_to_first_hit": first,
    }
    summary["demo"] = demo
    from ..io import write_json_atomic

    write_json_atomic(out / "summary.json", summary)
    if not getattr(args, "no_report", False):
        from ._run import _write_report

        _write_report(out)
    _report(out, summary)
    log.info("survey     %s", video)
    log.info("truth      %s", truth)
    if hits:
        log.info("the focus was on the new object in %d of the %d frames it was in view (%.0f%%)", sum(hits), len(hits), 100 * np.mean(hits))
    print(f"demo outputs in {out.resolve()}: survey.mp4, truth.csv, focus.csv, perplexity.npz, summary.json"
          + ("" if args.no_video else ", overlay.mp4") + ("" if getattr(args, "no_report", False) else ", report.html"))
    return 0
