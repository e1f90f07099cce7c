"""``report.html`` of a run: one self-contained page (L3, matplotlib + OpenCV).

Everything is inline: the plots are PNGs (matplotlib, Agg) and the thumbnails JPEGs, as
``data:`` URIs; no script, no style sheet and no font are fetched. Nothing is loaded from
the network when the page is viewed. PNG plots keep a report of a long run small: each plot's
size depends on its pixels, not on the number of frames (an SVG or a plotly figure of an hour
at 30 frames/s would carry 100 000 points per curve).

Sections: the run (input, status, frames, speed, input losses), thumbnails with the focus, the
novelty score over time with the gate, the focus track, the hybrid decisions over time, the score
map of the most novel frame, the topic mixture over time with each topic's image patches, for
robot runs the occupancy grid with the landmarks and the path,
per-stage timings, and the parameters.
"""

from __future__ import annotations

import base64
import html
import io
import math
from typing import Any, Sequence

import numpy as np

__all__ = ["build_report_html", "DECISION_COLOURS"]

#: colours of the hybrid decisions in the timeline
DECISION_COLOURS = {"none": "#d0d0d0", "tracking": "#f0c040", "novel_target": "#d03030", "known_object": "#4070d0",
                    "object_of_interest": "#30a050"}

_CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:24px auto;max-width:1100px;color:#222}
h1{font-size:1.5em;margin-bottom:0.2em} h2{font-size:1.15em;border-bottom:1px solid #ddd;padding-bottom:4px;margin-top:1.6em}
table{border-collapse:collapse;font-size:0.9em} td,th{border:1px solid #ddd;padding:3px 8px;text-align:left;vertical-align:top}
.thumbs{display:flex;flex-wrap:wrap;gap:6px} .thumbs figure{margin:0;font-size:0.8em;text-align:center}
.thumbs img{width:170px;border:1px solid #ccc} img.plot{max-width:100%} .muted{color:#777}
"""


def _png(fig: Any) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _jpeg(image_bgr: np.ndarray, width: int = 340) -> str:
    import cv2

    h, w = image_bgr.shape[:2]
    if w > width:
        image_bgr = cv2.resize(image_bgr, (width, max(1, round(h * width / w))), interpolation=cv2.INTER_AREA)
    ok, buf = cv2.imencode(".jpg", image_bgr, [cv2.IMWRITE_JPEG_QUALITY, 80])
    return "data:image/jpeg;base64," + base64.b64encode(buf.tobytes()).decode("ascii")


def _figure(w: float = 10.0, h: float = 2.6):
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt.subplots(figsize=(w, h))


def _novelty_plot(t_s: np.ndarray, novelty: np.ndarray, gate: float | None, has_focus: np.ndarray) -> str:
    fig, ax = _figure()
    ok = np.isfinite(novelty)
    ax.plot(t_s[ok], novelty[ok], lw=1.0, color="#333", label="novelty (largest cell z)")
    if gate is not None and math.isfinite(gate):
        ax.axhline(gate, color="#d03030", lw=1.0, ls="--", label=f"gate {gate:g}")
    if has_focus.any():
        ax.scatter(t_s[has_focus & ok], novelty[has_focus & ok], s=6, color="#d03030", label="frames with a focus", zorder=3)
    ax.set_xlabel("stream time, s")
    ax.set_ylabel("z")
    ax.legend(loc="upper left", fontsize=8)
    ax.grid(alpha=0.3)
    return _png(fig)


def _track_plot(t_s: np.ndarray, x: np.ndarray, y: np.ndarray, image_wh: Sequence[int] | None) -> str:
    fig, ax = _figure()
    ax.plot(t_s, x, ".", ms=2.5, label="focus x, px")
    ax.plot(t_s, y, ".", ms=2.5, label="focus y, px")
    if image_wh:
        ax.set_ylim(0, max(image_wh))
    ax.set_xlabel("stream time, s")
    ax.legend(loc="upper left", fontsize=8)
    ax.grid(alpha=0.3)
    return _png(fig)


def _decision_plot(t_s: np.ndarray, decisions: Sequence[str]) -> str:
    fig, ax = _figure(h=1.3)
    names = [d if d in DECISION_COLOURS else "none" for d in decisions]
    colours = [DECISION_COLOURS[d] for d in names]
    dt = np.diff(t_s).min() if t_s.size > 1 else 1.0
    ax.bar(t_s, np.ones(len(t_s)), width=max(dt, 1e-3), color=colours, align="edge", linewidth=0)
    ax.set_yticks([])
    ax.set_xlabel("stream time, s")
    from matplotlib.patches import Patch

    seen = [d for d in DECISION_COLOURS if d in set(names)]
    ax.legend(handles=[Patch(color=DECISION_COLOURS[d], label=d) for d in seen], loc="upper center",
              bbox_to_anchor=(0.5, -0.6), ncol=len(seen) or 1, fontsize=8)
    return _png(fig)


def _timings_plot(ms: dict[str, dict[str, float]]) -> str:
    stages = [k for k in ms if k != "total"]
    fig, ax = _figure(h=2.2)
    means = [ms[k].get("mean") or 0.0 for k in stages]
    p95 = [ms[k].get("p95") or 0.0 for k in stages]
    ax.barh(stages, p95, color="#c8d8f0", label="p95")
    ax.barh(stages, means, color="#4070d0", label="mean")
    ax.invert_yaxis()
    ax.set_xlabel("ms per frame")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="x")
    return _png(fig)


def _map_plot(values: np.ndarray, title: str) -> str:
    fig, ax = _figure(w=5.0, h=3.6)
    im = ax.imshow(values, cmap="magma", interpolation="nearest")
    fig.colorbar(im, ax=ax, shrink=0.8)
    ax.set_title(title, fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])
    return _png(fig)


def _topic_plot(t_s: np.ndarray, share: np.ndarray) -> str:
    fig, ax = _figure(10.0, 2.8)
    k = share.shape[1]
    ax.stackplot(t_s, share.T, labels=[f"topic {i}" for i in range(k)], linewidth=0)
    ax.set_xlim(float(t_s[0]), float(t_s[-1]) if len(t_s) > 1 else float(t_s[0]) + 1)
    ax.set_ylim(0, 1)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("share of the words")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7, frameon=False)
    return _png(fig)


def _table(rows: Sequence[tuple[str, Any]]) -> str:
    return "<table>" + "".join(f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(str(v))}</td></tr>" for k, v in rows) + "</table>"


def build_report_html(summary: dict[str, Any], focus: dict[str, np.ndarray] | None, perplexity: dict[str, Any] | None,
                      thumbnails: Sequence[tuple[int, float, np.ndarray]], title: str = "hybridfocus run",
                      robot_map: np.ndarray | None = None, landmarks: Sequence[dict] = (),
                      topics: dict[str, np.ndarray] | None = None, topic_patches: np.ndarray | None = None) -> str:
    """The page, as a string.

    Parameters
    ----------
    summary : dict
        ``summary.json``.
    focus : dict of arrays, optional
        ``read_focus_csv`` columns.
    perplexity : dict, optional
        ``read_perplexity`` arrays (``topic`` float32 (frames, rows, cols), ``novelty``, ``t_s``, ``kind``).
    thumbnails : sequence of (frame, t_s, image_bgr uint8 (H, W, 3))
        Frames to show, with the focus already drawn.
    robot_map : ndarray, shape (H, W, 3), uint8, optional
        A robot run's map image (``map.png``: the occupancy grid, landmarks, path).
    landmarks : sequence of dict
        Its landmarks (``landmarks.json`` records).
    topics : dict, optional
        ``topics.csv``: ``t_s`` (frames,) and ``share`` (frames, K), the words' topic shares per frame.
    topic_patches : ndarray, shape (H, W, 3), uint8, optional
        ``topic_patches.png``: the cells each topic took most of.
    """
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
             f"<style>{_CSS}</style></head><body>", f"<h1>{html.escape(title)}</h1>"]
    fps = summary.get("fps_pipeline")
    losses = summary.get("input_losses") or {}
    rows = [("input", summary.get("input")), ("status", summary.get("status")), ("frames", summary.get("frames")),
            ("frames with a focus", summary.get("frames_with_focus")),
            ("stream", f"{summary.get('stream_s') or 0:.1f} s"),
            ("loop", f"{fps:.1f} frames/s" if fps else "–"), ("wall", f"{summary.get('wall_s') or 0:.1f} s")]
    if losses.get("skipped"):
        rows.append(("input losses", "; ".join(f"{x['what']}: {x['why']}" for x in losses.get("items", []))))
    if summary.get("decisions"):
        rows.append(("hybrid decisions", ", ".join(f"{k} {v}" for k, v in sorted(summary["decisions"].items()))))
    parts += ["<section id='run'><h2>Run</h2>", _table(rows), "</section>"]
    parts.append("<section id='thumbnails'><h2>Frames and focus</h2><div class='thumbs'>")
    if thumbnails:
        for idx, t, img in thumbnails:
            parts.append(f"<figure><img alt='frame {idx}' src='{_jpeg(img)}'><figcaption>frame {idx}, {t:.1f} s</figcaption></figure>")
    else:
        parts.append("<p class='muted'>no frames to show (no overlay video, and the input could not be read)</p>")
    parts.append("</div></section>")
    if focus is not None and len(focus.get("frame", [])):
        t_s = focus["t_s"]
        nov = focus["novelty"]
        has = focus["source"] != "none"
        gate = (summary.get("novelty") or {}).get("gate_z")
        parts.append("<section id='novelty'><h2>Novelty over time</h2>")
        if np.isfinite(nov).any():
            parts.append(f"<img class='plot' alt='novelty over time' src='{_novelty_plot(t_s, nov, gate, has)}'>")
        else:
            parts.append("<p class='muted'>no novelty score (thesis interpreter, or the run ended in its warm-up)</p>")
        parts.append("</section><section id='track'><h2>Focus track</h2>")
        parts.append(f"<img class='plot' alt='focus track' src='{_track_plot(t_s, focus['x_px'], focus['y_px'], summary.get('image_wh'))}'>")
        parts.append("</section>")
        dec = [str(d) for d in focus["decision"]]
        if any(dec):
            parts.append("<section id='decisions'><h2>Hybrid decisions</h2>")
            parts.append(f"<img class='plot' alt='decisions over time' src='{_decision_plot(t_s, [d or 'none' for d in dec])}'></section>")
    if perplexity is not None and perplexity["topic"].size:
        maps, nov = perplexity["topic"], np.asarray(perplexity["novelty"], dtype=np.float64)
        k = int(np.nanargmax(np.where(np.isfinite(nov), nov, -np.inf))) if np.isfinite(nov).any() else maps.shape[0] - 1
        v = maps[k]
        if np.isfinite(v).any():
            parts.append("<section id='score-map'><h2>Score map of the most novel frame</h2>")
            label = f"{perplexity.get('kind', '')} map, row {k}"
            parts.append(f"<img class='plot' alt='score map' src='{_map_plot(v, label)}'></section>")
    if topics is not None and len(topics.get("t_s", ())):
        parts.append("<section id='topics'><h2>Topics</h2>")
        parts.append(f"<img class='plot' alt='topic mixture over time' src='{_topic_plot(topics['t_s'], topics['share'])}'>")
        if topic_patches is not None:
            parts.append("<p class='muted'>Where each topic took the largest share of a cell's words (one cell per frame at most):</p>")
            parts.append(f"<img alt='image patches per topic' src='{_jpeg(topic_patches, 700)}'>")
        parts.append("</section>")
    robot = summary.get("robot") or {}
    if robot_map is not None or robot:
        parts.append("<section id='map'><h2>Map and landmarks</h2>")
        if robot_map is not None:
            parts.append(f"<img class='plot' alt='occupancy grid with landmarks and path' src='{_jpeg(robot_map, 900)}'>")
        keys = ("scans", "scans_mapped", "frames_without_scan", "frames_without_pose", "sightings", "goals_new", "landmarks")
        parts.append(_table([(k.replace("_", " "), robot[k]) for k in keys if k in robot]))
        if landmarks:
            parts.append(_table([(f"{r.get('class')} #{r.get('id', '')}", f"({r['x_m']:.2f}, {r['y_m']:.2f}) m, "
                                  f"{r.get('n', '?')} sightings") for r in landmarks]))
        parts.append("</section>")
    ms = summary.get("ms_per_frame") or {}
    if ms:
        parts.append("<section id='timings'><h2>Time per stage</h2>")
        parts.append(f"<img class='plot' alt='stage timings' src='{_timings_plot(ms)}'>")
        parts.append(_table([(k, f"mean {v.get('mean', 0):.2f} ms, p95 {v.get('p95', 0):.2f} ms") for k, v in ms.items()]))
        parts.append("</section>")
    params = summary.get("parameters") or {}
    parts += ["<section id='parameters'><h2>Parameters</h2>", _table(sorted(params.items())),
              f"<p class='muted'>pipeline: {html.escape(str(summary.get('pipeline', '')))}</p></section>"]
    parts.append("</body></html>")
    return "\n".join(parts)
