"""``hybridfocus vocab``: train and inspect visual vocabularies (L3).

``hybridfocus vocab train INPUT... --size 5000 --out vocab.npz`` reads images, folders (searched
recursively, in sorted order) and videos, collects ORB descriptors and clusters them into a
vocabulary by k-majority; ``hybridfocus vocab info FILE`` prints what a vocabulary file records.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from . import CLIError

__all__ = ["register", "iter_frames", "collect_descriptors"]

logger = logging.getLogger("hybridfocus.cli.vocab")

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".ppm", ".pgm", ".pbm", ".jp2")
VIDEO_EXTENSIONS = (".mp4", ".avi", ".mov", ".mkv", ".webm", ".m4v", ".mpg", ".mpeg", ".wmv", ".flv", ".ts")


def register(subparsers: Any) -> None:
    """Add the ``vocab`` subcommand to the top-level parser."""
    p = subparsers.add_parser("vocab", help="train or inspect ORB vocabularies", description=__doc__)
    sub = p.add_subparsers(dest="vocab_command", metavar="ACTION")
    t = sub.add_parser(
        "train",
        help="train a vocabulary from images, folders or videos",
        description="Collect ORB descriptors from INPUTs and cluster them into --size words (k-majority).",
    )
    t.add_argument("inputs", nargs="+", metavar="INPUT", help="image files, folders (recursive) or videos")
    t.add_argument("--size", type=int, default=5000, help="number of words (default 5000)")
    t.add_argument("--out", default="vocab.npz", help="output .npz file (default vocab.npz; written atomically)")
    t.add_argument("--keypoints", type=int, default=1000, help="ORB keypoints per frame (default 1000)")
    t.add_argument("--levels", type=int, default=8, help="ORB pyramid levels (default 8)")
    t.add_argument("--frame-step", type=int, default=15, help="use every N-th video frame (default 15)")
    t.add_argument("--max-frames", type=int, default=None, help="at most this many frames per video")
    t.add_argument(
        "--max-descriptors",
        type=int,
        default=500_000,
        help="subsample (seeded) to at most this many descriptors (default 500000)",
    )
    t.add_argument(
        "--scales",
        default="1",
        help="comma-separated image scales to extract descriptors at (augmentation; default 1)",
    )
    t.add_argument("--iterations", type=int, default=30, help="maximum k-majority iterations (default 30)")
    t.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    t.add_argument("--clahe", action="store_true", help="CLAHE on the L channel before ORB (underwater)")
    t.add_argument("--max-width", type=int, default=None, help="downscale wider frames to this width first")
    t.add_argument("--no-progress", action="store_true", help="no progress bars")
    t.set_defaults(func=_train)
    i = sub.add_parser("info", help="print what a vocabulary file records")
    i.add_argument("file", help="vocabulary .npz file")
    i.set_defaults(func=_info)
    p.set_defaults(func=lambda args: _missing_action(p))


def _missing_action(parser: argparse.ArgumentParser) -> int:
    parser.print_help()
    return 2


def _classify(path: Path) -> str:
    ext = path.suffix.lower()
    if ext in VIDEO_EXTENSIONS:
        return "video"
    return "image"


def _expand_inputs(inputs: list[str]) -> list[tuple[str, Path, str]]:
    """(label, path, kind) for every file the inputs name, folders expanded in sorted order."""
    out: list[tuple[str, Path, str]] = []
    for raw in inputs:
        path = Path(raw)
        if path.is_dir():
            found = sorted(
                p for p in path.rglob("*")
                if p.is_file() and p.suffix.lower() in IMAGE_EXTENSIONS + VIDEO_EXTENSIONS
            )
            if not found:
                raise CLIError(f"folder {raw} holds no images or videos ({', '.join(IMAGE_EXTENSIONS[:4])}, ...)")
            out.extend((str(p), p, _classify(p)) for p in found)
        elif path.is_file():
            out.append((raw, path, _classify(path)))
        else:
            raise FileNotFoundError(f"input {raw} does not exist")
    return out


def _video_frames(path: Path, frame_step: int, max_frames: int | None) -> Iterator[np.ndarray]:
    import cv2

    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise CLIError(f"cannot open video {path} (unsupported codec or not a video)")
    try:
        index = 0
        used = 0
        while max_frames is None or used < max_frames:
            if index % frame_step == 0:
                ok, frame = cap.read()
                if not ok:
                    break
                used += 1
                yield frame
            elif not cap.grab():
                break
            index += 1
    finally:
        cap.release()


def _count_video_frames(path: Path, frame_step: int, max_frames: int | None) -> int:
    import cv2

    cap = cv2.VideoCapture(str(path))
    try:
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) if cap.isOpened() else 0
    finally:
        cap.release()
    n = max(0, -(-n // frame_step))
    return n if max_frames is None else min(n, max_frames)


def iter_frames(
    inputs: list[str], *, frame_step: int = 15, max_frames: int | None = None
) -> Iterator[tuple[str, np.ndarray]]:
    """Yield ``(source, image_bgr)`` for every image and every ``frame_step``-th video frame.

    Parameters
    ----------
    inputs : list of str
        Image files, folders (searched recursively, sorted) or video files.
    frame_step : int
        Use every N-th frame of videos.
    max_frames : int, optional
        At most this many frames per video.
    """
    import cv2

    for label, path, kind in _expand_inputs(inputs):
        if kind == "video":
            for frame in _video_frames(path, frame_step, max_frames):
                yield label, frame
        else:
            image = cv2.imread(str(path), cv2.IMREAD_COLOR)
            if image is None:
                raise CLIError(f"cannot read image {path} (not an image OpenCV can decode)")
            yield label, image


def collect_descriptors(
    inputs: list[str],
    *,
    detector: Any,
    preprocessor: Any = None,
    frame_step: int = 15,
    max_frames: int | None = None,
    scales: tuple[float, ...] = (1.0,),
    progress: bool = False,
) -> tuple[np.ndarray, int]:
    """ORB descriptors of all frames of ``inputs``: (descriptors (n, 32) uint8, frames used).

    Every frame is (optionally) preprocessed, then described at each of ``scales``.
    """
    import cv2

    total = 0
    for _, path, kind in _expand_inputs(inputs):
        total += _count_video_frames(path, frame_step, max_frames) if kind == "video" else 1
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total or None, unit="frame", desc="descriptors", dynamic_ncols=True, disable=None)
    chunks = []
    n_frames = 0
    try:
        for label, frame in iter_frames(inputs, frame_step=frame_step, max_frames=max_frames):
            if preprocessor is not None:
                frame, _ = preprocessor.apply(frame)
            h, w = frame.shape[:2]
            for scale in scales:
                img = frame
                if scale != 1.0:
                    size = (max(1, int(round(w * scale))), max(1, int(round(h * scale))))
                    interp = cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR
                    img = cv2.resize(frame, size, interpolation=interp)
                _, desc = detector.detect_and_describe(img, f"frame of {label}")
                chunks.append(desc)
            n_frames += 1
            if bar is not None:
                bar.set_postfix(descriptors=sum(c.shape[0] for c in chunks), refresh=False)
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    if not chunks:
        raise CLIError("the inputs gave no frames")
    return np.concatenate(chunks, axis=0), n_frames


def _train(args: argparse.Namespace) -> int:
    from .. import __version__
    from ..words import OrbDetector, Preprocessor, train_vocabulary

    for name in ("size", "keypoints", "levels", "frame_step", "max_descriptors", "iterations"):
        if getattr(args, name) < 1:
            raise CLIError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    if args.max_frames is not None and args.max_frames < 1:
        raise CLIError(f"--max-frames must be >= 1, got {args.max_frames}")
    if args.seed < 0:
        raise CLIError(f"--seed must be >= 0, got {args.seed}")
    try:
        scales = tuple(float(x) for x in args.scales.split(",") if x.strip())
    except ValueError:
        raise CLIError(f"--scales must be comma-separated numbers, got {args.scales!r}") from None
    if not scales or any(not (0.05 <= x <= 8.0) for x in scales):
        raise CLIError(f"--scales must hold numbers in [0.05, 8], got {args.scales!r}")
    out = Path(args.out)
    if out.suffix.lower() != ".npz":
        raise CLIError(f"--out must name an .npz file, got {args.out}")
    if not (out.parent if str(out.parent) else Path(".")).is_dir():
        raise FileNotFoundError(f"output folder {out.parent} does not exist")
    import cv2

    detector = OrbDetector(args.keypoints, n_levels=args.levels)
    pre = None
    if args.clahe or args.max_width is not None:
        pre = Preprocessor(args.max_width, clahe=args.clahe)
    progress = not args.no_progress
    descriptors, n_frames = collect_descriptors(
        args.inputs,
        detector=detector,
        preprocessor=pre,
        frame_step=args.frame_step,
        max_frames=args.max_frames,
        scales=scales,
        progress=progress,
    )
    n_total = int(descriptors.shape[0])
    logger.info("%d descriptors from %d frame(s)", n_total, n_frames)
    if n_total > args.max_descriptors:
        rng = np.random.default_rng(args.seed)
        keep = np.sort(rng.choice(n_total, size=args.max_descriptors, replace=False))
        descriptors = descriptors[keep]
        logger.info("subsampled to %d descriptors", descriptors.shape[0])
    if descriptors.shape[0] < args.size:
        if n_total > args.max_descriptors:  # the subsample is what fell short
            fix = f"raise --max-descriptors (now {args.max_descriptors}; {n_total} were found) or lower --size"
        else:
            fix = "add inputs, raise --keypoints or lower --size"
        raise CLIError(f"only {descriptors.shape[0]} descriptors for --size {args.size}; {fix}")
    bar = None
    callback = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=args.iterations, unit="iter", desc="k-majority", dynamic_ncols=True, disable=None)

        def callback(p: Any) -> None:
            bar.set_postfix(changed=p["changed"], mean_dist=f"{p['mean_distance']:.2f}", refresh=False)
            bar.update(1)

    metadata = {
        "detector": detector.get_params(),
        "preprocessor": None if pre is None else {"max_width_px": pre.max_width_px, "clahe": pre.clahe},
        "scales": list(scales),
        "frame_step": args.frame_step,
        "max_frames": args.max_frames,
        "n_frames": n_frames,
        "n_descriptors_collected": n_total,
        "hybridfocus_version": __version__,
        "opencv_version": cv2.__version__,
    }
    try:
        vocab = train_vocabulary(
            descriptors,
            args.size,
            descriptor_type="orb",
            training_inputs=list(args.inputs),
            metadata=metadata,
            max_iter=args.iterations,
            random_state=args.seed,
            callback=callback,
        )
    finally:
        if bar is not None:
            bar.close()
    vocab.save(out)
    tr = vocab.metadata["training"]
    logger.info(
        "wrote %s: %d words from %d descriptors, %d iteration(s)%s, mean Hamming distance %.2f",
        out, vocab.size, tr["n_descriptors"], tr["iterations"], " (converged)" if tr["converged"] else "",
        tr["mean_distance"],
    )
    return 0


def _info(args: argparse.Namespace) -> int:
    from ..words import Vocabulary

    vocab = Vocabulary.load(args.file)
    info = {
        "file": os.fspath(args.file),
        "descriptor_type": vocab.descriptor_type,
        "size": vocab.size,
        "descriptor_bytes": vocab.descriptor_bytes,
        "training_inputs": list(vocab.training_inputs),
        "metadata": vocab.metadata,
    }
    print(json.dumps(info, indent=2, sort_keys=True))
    return 0
