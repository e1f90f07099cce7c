"""topics.csv and topic_patches.png of a run: what the topic model sees over time (a run sink, L3).

- ``topics.csv``: ``frame,t_s,words,topic_0,...`` — per input frame the share of its words the
  model gives each topic after the frame's refinement (flushed per row);
- ``topic_patches.png``: per topic (a row), the image cells where that topic took the largest
  share of the words (a cell of ``cell_size_px``, at most one per frame, ``per_topic`` of them):
  what each topic "looks like".

Both are bounded: one row per frame, and a fixed number of patches.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["TopicSink"]


class TopicSink:
    """See the module docstring. ``model``: a topic model with ``cell_topic_counts(frame)`` and ``cell_size_px``."""

    name = "topics"

    def __init__(self, out: Path, model: Any, per_topic: int = 6, min_words: int = 4) -> None:
        self.out = Path(out)
        self.model = model
        self.k = int(model.n_topics)
        self.s = int(model.cell_size_px)
        self.per_topic = int(per_topic)
        self.min_words = int(min_words)
        self.outputs: dict[str, Path] = {"topics": self.out / "topics.csv"}
        self._fh = open(self.outputs["topics"], "w", newline="", encoding="utf-8")
        self._csv = csv.writer(self._fh)
        self._csv.writerow(["frame", "t_s", "words", *[f"topic_{k}" for k in range(self.k)]])
        self._fh.flush()
        self._best: list[list[tuple[float, int, np.ndarray]]] = [[] for _ in range(self.k)]
        self._sum = np.zeros(self.k)

    def write(self, frame: Any, result: Any) -> None:
        try:
            counts = np.asarray(self.model.cell_topic_counts(-1), dtype=np.float64)  # (rows, cols, K)
        except Exception:  # no frame in the model yet
            return
        per_topic = counts.reshape(-1, counts.shape[-1]).sum(axis=0)
        n = float(per_topic.sum())
        share = per_topic / n if n > 0 else np.zeros_like(per_topic)
        self._sum += share
        self._csv.writerow([frame.index, f"{frame.stamp_ns * 1e-9:.6f}", int(n), *[f"{v:.4f}" for v in share]])
        self._fh.flush()
        words = counts.sum(axis=-1)
        ok = words >= self.min_words
        if not ok.any():
            return
        frac = np.where(ok[..., None], counts / np.maximum(words[..., None], 1.0), 0.0)
        img = frame.image
        for k in range(min(self.k, counts.shape[-1])):
            r, c = np.unravel_index(int(np.argmax(frac[..., k])), frac.shape[:2])
            score = float(frac[r, c, k])
            best = self._best[k]
            if score <= 0 or (len(best) >= self.per_topic and score <= best[-1][0]):
                continue
            patch = img[r * self.s:(r + 1) * self.s, c * self.s:(c + 1) * self.s]
            if patch.shape[:2] != (self.s, self.s):
                continue
            best.append((score, frame.index, patch.copy()))
            best.sort(key=lambda b: -b[0])
            del best[self.per_topic:]

    def close(self, status: str) -> dict[str, Any]:
        if not self._fh.closed:
            self._fh.close()
        self._write_patches()
        return {"topics": self.k, "mean_share": [round(float(v), 4) for v in self._sum / max(1.0, float(self._sum.sum()))]}

    def _write_patches(self) -> None:
        import cv2

        from ..io.writers import atomic_path

        if not any(self._best):
            return
        z = 3  # each cell shown three times its size
        tile = self.s * z
        label_w = 70
        canvas = np.full((self.k * (tile + 4) + 4, label_w + self.per_topic * (tile + 4) + 4, 3), 255, np.uint8)
        for k, best in enumerate(self._best):
            y = 4 + k * (tile + 4)
            cv2.putText(canvas, f"topic {k}", (6, y + tile // 2 + 5), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (40, 40, 40), 1, cv2.LINE_AA)
            for j, (_score, _f, patch) in enumerate(best):
                x = label_w + 4 + j * (tile + 4)
                canvas[y:y + tile, x:x + tile] = cv2.resize(patch, (tile, tile), interpolation=cv2.INTER_NEAREST)
        ok, buf = cv2.imencode(".png", canvas)
        if ok:
            path = self.out / "topic_patches.png"
            with atomic_path(path) as tmp:
                tmp.write_bytes(buf.tobytes())
            self.outputs["topic_patches"] = path
