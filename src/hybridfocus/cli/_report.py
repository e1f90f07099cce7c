"""``hybridfocus report DIR``: the self-contained ``report.html`` of a run folder (L3).

``run`` writes it at its end too (unless ``--no-report``), also after Ctrl-C or an error, from
what the folder holds: ``summary.json``, ``focus.csv``, the perplexity maps (or the records of a
killed run) and thumbnails from ``overlay.mp4`` (or, without one, from the input video with the
focus drawn).
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
from pathlib import Path
from typing import Any

import numpy as np

from . import CLIError

__all__ = ["register", "write_report", "N_THUMBNAILS"]

log = logging.getLogger("hybridfocus.report")

#: thumbnails in the report, spread evenly over the run
N_THUMBNAILS = 12


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("report", help="write report.html for a run folder",
                              description="Write DIR/report.html, a self-contained page (plots and thumbnails inline) of the run in DIR.")
    p.add_argument("dir", metavar="DIR", help="a folder written by `hybridfocus run` (or batch)")
    p.add_argument("--out", default=None, help="where to write the page (default DIR/report.html)")
    p.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    d = Path(args.dir)
    if not d.is_dir():
        raise CLIError(f"{str(d)!r} is not a folder: give a folder written by `hybridfocus run`")
    if not (d / "summary.json").is_file() and not (d / "focus.csv").is_file():
        raise CLIError(f"{str(d)!r} holds no summary.json or focus.csv: give a folder written by `hybridfocus run`")
    path = write_report(d, Path(args.out) if args.out else None)
    log.info("report %s", path)
    return 0


def _input_of(summary: dict[str, Any]) -> Path | None:
    """The run's input (a video, an image folder, a robot log): its absolute path in the summary,
    else its name as given (relative to the current folder); None when neither exists."""
    cands = []
    if summary.get("input_path"):
        cands.append(Path(summary["input_path"]))
    given = (summary.get("parameters") or {}).get("input")
    if given:
        cands.append(Path(str(given)))
    name = str(summary.get("input") or "")
    cands.append(Path(name.split("'")[1]) if name.count("'") >= 2 else Path(name))
    return next((c for c in cands if str(c) not in ("", ".") and c.exists()), None)


def _thumbnails(d: Path, summary: dict[str, Any], focus: dict[str, np.ndarray] | None) -> list[tuple[int, float, np.ndarray]]:
    """Evenly spread rows of focus.csv as the overlay video shows them: row *t* is frame *t* of
    the overlay (input frame *t* - 1 with the focus found in it), or without an overlay, input
    frame *t* - 1 with row *t*'s focus drawn."""
    import cv2

    from ..io import open_source

    params = summary.get("parameters") or {}
    overlay = d / "overlay.mp4"
    draw = not overlay.is_file()
    path = overlay if not draw else _input_of(summary)
    if path is None:
        log.warning("report: no overlay.mp4 in %s and the input (%s) is not found: no thumbnails", d,
                    summary.get("input_path") or summary.get("input") or "unknown")
        return []
    try:
        source = open_source(path, fps=None if not draw else (params.get("fps") or 1.0),
                             topic=params.get("topic") if draw else None)
    except (OSError, ValueError) as exc:
        log.warning("report: %s cannot be read for thumbnails (%s)", path, exc)
        return []
    with source:
        n = int(source.frame_count or 0) or (len(focus["frame"]) if focus is not None else 0)
        # overlay frame r is row r; the input's frame r - 1 is: rows from 1 on
        first = 1 if draw else 0
        if n <= first:
            return []
        want = sorted(set(np.linspace(first, n - 1, min(N_THUMBNAILS, n - first)).round().astype(int).tolist()))
        by_frame = {row - first: row for row in want}
        last = max(by_frame)
        out = []
        try:
            for frame in source:
                row = by_frame.get(frame.index)
                if row is None:
                    if frame.index > last:
                        break
                    continue
                img = frame.image
                if draw and focus is not None and row < len(focus["frame"]) and np.isfinite(focus["x_px"][row]):
                    img = img.copy()
                    c = (int(round(float(focus["x_px"][row]))), int(round(float(focus["y_px"][row]))))
                    cv2.circle(img, c, max(6, img.shape[1] // 40), (0, 255, 255), 2, cv2.LINE_AA)
                t = float(focus["t_s"][row]) if focus is not None and row < len(focus["t_s"]) else float(row)
                out.append((int(row), t, img))
        except (OSError, ValueError) as exc:  # a damaged input: the thumbnails read so far
            log.warning("report: %s: thumbnails stopped (%s)", path, exc)
        return out


def _topics(d: Path) -> tuple[dict[str, np.ndarray] | None, np.ndarray | None]:
    """topics.csv (t_s, shares) and topic_patches.png of a run folder, where they are readable."""
    topics = patches = None
    if (d / "topics.csv").is_file():
        try:
            with open(d / "topics.csv", encoding="utf-8") as fh:
                rows = [r for r in csv.reader(fh)][1:]
            a = np.array([[float(v) for v in r] for r in rows if r], dtype=np.float64).reshape(len(rows), -1) if rows else None
            if a is not None and a.shape[1] > 3:
                topics = {"t_s": a[:, 1], "share": a[:, 3:]}
        except (OSError, ValueError) as exc:
            log.warning("report: topics.csv unreadable (%s)", exc)
    if (d / "topic_patches.png").is_file():
        import cv2

        patches = cv2.imread(str(d / "topic_patches.png"), cv2.IMREAD_COLOR)
    return topics, patches


def write_report(d: Path, path: Path | None = None) -> Path:
    """Write the report of run folder ``d`` (atomically) and return its path."""
    from ..io import read_focus_csv, read_perplexity
    from ..io.writers import atomic_path
    from ..viz.report import build_report_html

    d = Path(d)
    try:
        summary = json.loads((d / "summary.json").read_text())
    except (OSError, ValueError):
        summary = {"status": "unknown (no readable summary.json)"}
    focus = None
    if (d / "focus.csv").is_file():
        try:
            focus = read_focus_csv(d / "focus.csv")
        except ValueError as exc:
            log.warning("report: %s", exc)
    try:
        pplx = read_perplexity(d)
    except (ValueError, FileNotFoundError) as exc:
        log.warning("report: no perplexity maps (%s)", exc)
        pplx = None
    robot_map, landmarks = None, []
    if (d / "map.png").is_file():
        import cv2

        robot_map = cv2.imread(str(d / "map.png"), cv2.IMREAD_COLOR)
    if (d / "landmarks.json").is_file():
        try:
            landmarks = json.loads((d / "landmarks.json").read_text())
        except ValueError as exc:
            log.warning("report: landmarks.json unreadable (%s)", exc)
    topics, patches = _topics(d)
    page = build_report_html(summary, focus, pplx, _thumbnails(d, summary, focus), title=f"hybridfocus run: {d.name}",
                             robot_map=robot_map, landmarks=landmarks, topics=topics, topic_patches=patches)
    path = d / "report.html" if path is None else Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text(page, encoding="utf-8")
    return path
