"""``hybridfocus detect``: run a detector over an image, a folder of images or a video.

Writes ``OUT/detections.csv`` (header ``frame,class,confidence,x0_px,y0_px,x1_px,y1_px``,
one row per detection, flushed after every frame so an interrupted run keeps its rows) and
annotated output: ``OUT/annotated/<image name>`` for image input, ``OUT/annotated.mp4``
(H.264) for video input.
"""

from __future__ import annotations

import argparse
import csv
import logging
import time
from pathlib import Path
import numpy as np

from ..types import Detections
from . import CLIError

__all__ = ["register", "run_detect", "CSV_HEADER", "draw_detections"]

log = logging.getLogger("hybridfocus.cli.detect")

CSV_HEADER = ("frame", "class", "confidence", "x0_px", "y0_px", "x1_px", "y1_px")
_WRITABLE_IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``detect`` subcommand."""
    p = subparsers.add_parser(
        "detect",
        help="detect objects (COCO-80 by default, offline) in an image, image folder or video",
        description=(
            "Detect objects with the shipped NanoDet-m COCO model, a YOLOv8/YOLO11 ONNX export or an "
            "ultralytics .pt model. Writes OUT/detections.csv and annotated images (OUT/annotated/) "
            "or an annotated H.264 video (OUT/annotated.mp4)."
        ),
    )
    p.add_argument("input", help="an image, a folder of images (processed in sorted name order) or a video file")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    p.add_argument("--model", default=None, metavar="PATH",
                   help="detector model: .onnx (NanoDet or YOLOv8/YOLO11 export) or .pt (needs ultralytics); "
                        "default: the shipped NanoDet-m COCO model")
    p.add_argument("--names", default=None, metavar="PATH",
                   help="class-names file (.txt one per line, .json, .yaml) for ONNX exports without names metadata")
    p.add_argument("--classes", default=None, metavar="LIST",
                   help="keep only these classes, comma separated names or ids (e.g. bottle,cup)")
    from ..detect.base import DEFAULT_CONF

    p.add_argument("--conf", type=float, default=DEFAULT_CONF, help=f"score threshold in [0, 1] (default {DEFAULT_CONF:g})")
    p.add_argument("--iou", type=float, default=0.5, help="NMS IoU threshold in [0, 1] (default 0.5)")
    p.add_argument("--threads", type=int, default=1, help="onnxruntime intra-op threads (default 1; 0: all cores)")
    p.add_argument("--max-frames", type=int, default=None, metavar="N", help="stop after N frames/images")
    p.add_argument("--no-annotate", action="store_true", help="write only detections.csv")
    p.set_defaults(func=run_detect)


def _cv2():
    try:
        import cv2
    except ImportError as exc:  # pragma: no cover - a dependency of the package
        raise ImportError("hybridfocus detect needs OpenCV: pip install opencv-python-headless") from exc
    return cv2


def _colour(class_id: int) -> tuple[int, int, int]:
    """A stable, saturated BGR colour per class id."""
    hue = (int(class_id) * 47) % 180
    cv2 = _cv2()
    bgr = cv2.cvtColor(np.uint8([[[hue, 220, 255]]]), cv2.COLOR_HSV2BGR)[0, 0]
    return int(bgr[0]), int(bgr[1]), int(bgr[2])


def draw_detections(image_bgr: np.ndarray, detections: Detections) -> np.ndarray:
    """Draw boxes with ``class confidence`` labels on a copy of ``image_bgr`` (H x W x 3 uint8 BGR)."""
    cv2 = _cv2()
    out = image_bgr.copy()
    h, w = out.shape[:2]
    scale = max(0.4, min(1.0, w / 1000.0))
    thick = max(1, int(round(w / 400.0)))
    for box, conf, cid, label in zip(detections.xyxy, detections.confidence, detections.class_id, detections.labels):
        x0, y0, x1, y1 = (int(round(float(v))) for v in box)
        colour = _colour(int(cid))
        cv2.rectangle(out, (x0, y0), (max(x0, x1 - 1), max(y0, y1 - 1)), colour, thick)
        text = f"{label} {float(conf):.2f}"
        (tw, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
        ty = y0 - 4 if y0 - th - base - 4 >= 0 else min(h - 1, y0 + th + 4)
        cv2.rectangle(out, (x0, ty - th - 2), (x0 + tw + 2, ty + base - 2), colour, -1)
        cv2.putText(out, text, (x0 + 1, ty - 2), cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 1, cv2.LINE_AA)
    return out


def _image_files(folder: Path) -> list[Path]:
    from ..io import IMAGE_SUFFIXES

    return sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)


def _annotated_name(path: Path) -> str:
    return path.name if path.suffix.lower() in _WRITABLE_IMAGE_SUFFIXES else path.stem + ".png"


def _check_args(args: argparse.Namespace) -> None:
    for name, value in (("--conf", args.conf), ("--iou", args.iou)):
        if not 0.0 <= value <= 1.0:
            raise CLIError(f"{name} must be in [0, 1], got {value}")
    if args.threads < 0:
        raise CLIError(f"--threads must be >= 0, got {args.threads}")
    if args.max_frames is not None and args.max_frames < 1:
        raise CLIError(f"--max-frames must be >= 1, got {args.max_frames}")


def run_detect(args: argparse.Namespace) -> int:
    """Implementation of ``hybridfocus detect`` (see the module docstring)."""
    from tqdm import tqdm

    from ..detect import load_detector
    from ..io import IMAGE_SUFFIXES

    _check_args(args)
    src = Path(args.input).expanduser()
    if not src.exists():
        raise FileNotFoundError(f"input {str(src)!r} does not exist; give an image, a folder of images or a video")
    source = None
    if src.is_dir():
        files = _image_files(src)
        if not files:
            raise CLIError(f"folder {str(src)!r} holds no images ({', '.join(IMAGE_SUFFIXES)})")
        kind = "images"
    elif src.suffix.lower() in IMAGE_SUFFIXES:
        files, kind = [src], "images"
    else:
        files, kind = [], "video"
        source = _open_video(src, args.max_frames)  # fail on an unreadable video before loading the model
    if args.max_frames is not None:
        files = files[: args.max_frames]

    try:
        detector = load_detector(
            args.model,
            names=args.names,
            conf_threshold=args.conf,
            iou_threshold=args.iou,
            classes=args.classes,
            intra_op_num_threads=args.threads,
        )
    except BaseException:
        if source is not None:
            source.close()
        raise
    log.info("detector: %r", detector)
    out_dir = Path(args.out).expanduser()
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path = out_dir / "detections.csv"

    n_frames = n_dets = 0
    t_detect = 0.0
    with open(csv_path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(CSV_HEADER)
        fh.flush()

        def process(index: int, image: np.ndarray) -> Detections:
            nonlocal n_frames, n_dets, t_detect
            t0 = time.perf_counter()
            dets = detector.detect(image)
            t_detect += time.perf_counter() - t0
            for box, conf, label in zip(dets.xyxy, dets.confidence, dets.labels):
                writer.writerow([index, label, f"{float(conf):.4f}", *(f"{float(v):.1f}" for v in box)])
            fh.flush()
            n_frames += 1
            n_dets += len(dets)
            return dets

        if kind == "images":
            _run_images(files, out_dir, process, not args.no_annotate, tqdm)
        else:
            _run_video(source, out_dir, process, not args.no_annotate, tqdm)

    ms = 1000.0 * t_detect / max(n_frames, 1)
    log.info("%d frame(s), %d detection(s), %.1f ms per frame; wrote %s", n_frames, n_dets, ms, csv_path)
    return 0


def _run_images(files: list[Path], out_dir: Path, process, annotate: bool, tqdm) -> None:
    cv2 = _cv2()
    ann_dir = out_dir / "annotated"
    if annotate:
        ann_dir.mkdir(parents=True, exist_ok=True)
    single = len(files) == 1
    for index, path in enumerate(tqdm(files, desc="detect", unit="image", disable=None)):
        image = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if image is None:
            if single:
                raise CLIError(f"cannot read image {str(path)!r}: corrupt or unsupported format")
            log.warning("skipping %s: cannot read it (corrupt or unsupported format)", path)
            continue
        dets = process(index, image)
        if annotate:
            target = ann_dir / _annotated_name(path)
            if not cv2.imwrite(str(target), draw_detections(image, dets)):
                raise CLIError(f"cannot write {str(target)!r}")


def _open_video(src: Path, max_frames: int | None):
    from ..io import FrameSourceError, VideoFileSource

    try:
        return VideoFileSource(src, max_frames=max_frames)
    except FrameSourceError as exc:
        raise CLIError(f"{exc} (an image needs a usual image suffix such as .jpg or .png)") from None


def _run_video(source, out_dir: Path, process, annotate: bool, tqdm) -> None:
    from ..io import H264Writer

    writer = None
    try:
        if annotate:
            from ._runner import _OverlayVideo  # at the source's frame rate, else the stamps'

            writer = _OverlayVideo(H264Writer, out_dir / "annotated.mp4", source.nominal_fps)
        for frame in tqdm(source, desc="detect", unit="frame", total=source.frame_count, disable=None):
            dets = process(frame.index, frame.image)
            if writer is not None:
                writer.write(draw_detections(frame.image, dets), frame.stamp_ns * 1e-9)
    finally:
        source.close()
        if writer is not None:
            writer.close()
