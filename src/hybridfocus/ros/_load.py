"""Live under load: the nodes' image mailbox, worker thread and diagnostics (no ROS import).

A camera at 60 Hz and a loop at 20 frames/s: if the transport queued every frame, the latency
from an image to its focus would grow without bound. So the image callback only drops the
message into a one-slot mailbox (:class:`LatestOnly`) and returns; a worker thread takes the
newest message whenever the loop is free. A message overwritten before the worker got to it is
counted as dropped. Latency then stays below about two loop periods plus the one frame by which
the focus lags (it describes the previous image), and memory stays flat.

:class:`LoadStats` keeps the counts and the recent latencies for the node's
``diagnostic_msgs/DiagnosticArray`` on ``/diagnostics`` (one status a second, see
:meth:`LoadStats.status`).
"""

from __future__ import annotations

import threading
import time
from collections import deque
from typing import Any

import numpy as np

__all__ = ["LatestOnly", "LoadStats", "DIAGNOSTICS_PERIOD_S", "WARN_DROPPED_FRACTION"]

#: seconds between two diagnostics messages
DIAGNOSTICS_PERIOD_S = 1.0
#: a period in which more than this fraction of the frames was dropped is reported as WARN
WARN_DROPPED_FRACTION = 0.5


class LatestOnly:
    """A one-slot mailbox: :meth:`put` replaces an item the consumer has not taken (and counts it)."""

    def __init__(self) -> None:
        self._cv = threading.Condition()
        self._item: Any = None
        self._closed = False
        self.dropped = 0
        self.received = 0

    def put(self, item: Any) -> None:
        with self._cv:
            self.received += 1
            if self._item is not None:
                self.dropped += 1
            self._item = item
            self._cv.notify()

    def get(self, timeout_s: float) -> Any:
        """The newest item, or None after ``timeout_s`` or once closed."""
        with self._cv:
            if self._item is None and not self._closed:
                self._cv.wait(timeout_s)
            item, self._item = self._item, None
            return item

    def close(self) -> None:
        with self._cv:
            self._closed = True
            self._cv.notify_all()

    @property
    def closed(self) -> bool:
        return self._closed


class LoadStats:
    """Frames processed and dropped, loop speed and latency, for the diagnostics (bounded)."""

    def __init__(self, window: int = 200) -> None:
        self.processed = 0
        self.latency_ms: deque[float] = deque(maxlen=window)
        self.loop_ms: deque[float] = deque(maxlen=window)
        self._last = (0, 0, time.monotonic())  # processed, dropped at the last status
        self._lock = threading.Lock()

    def record(self, loop_ms: float, latency_ms: float | None) -> None:
        with self._lock:
            self.processed += 1
            self.loop_ms.append(float(loop_ms))
            if latency_ms is not None:
                self.latency_ms.append(float(latency_ms))

    def status(self, mailbox: LatestOnly, skipped: int) -> dict[str, Any]:
        """Level (0 OK, 1 WARN), message and key/values of the period since the last call."""
        with self._lock:
            p0, d0, t0 = self._last
            now = time.monotonic()
            dp, dd = self.processed - p0, mailbox.dropped - d0
            self._last = (self.processed, mailbox.dropped, now)
            lat = np.asarray(self.latency_ms) if self.latency_ms else np.zeros(0)
            loop = np.asarray(self.loop_ms) if self.loop_ms else np.zeros(0)
        frac = dd / (dp + dd) if dp + dd else 0.0
        fps = dp / (now - t0) if now > t0 else 0.0
        values = {
            "frames processed": self.processed,
            "frames dropped": mailbox.dropped,
            "frames received": mailbox.received,
            "frames skipped (unusable)": skipped,
            "frames/s (last period)": round(fps, 2),
            "dropped fraction (last period)": round(frac, 3),
            "loop ms (median)": round(float(np.median(loop)), 2) if loop.size else "",
            "latency ms (median)": round(float(np.median(lat)), 2) if lat.size else "",
            "latency ms (max, recent)": round(float(lat.max()), 2) if lat.size else "",
        }
        level = 1 if frac > WARN_DROPPED_FRACTION else 0
        msg = f"{fps:.1f} frames/s, {100 * frac:.0f} % of the frames dropped (the loop is slower than the camera)" if level \
            else f"{fps:.1f} frames/s, {100 * frac:.0f} % dropped"
        return {"level": level, "message": msg, "values": values}
