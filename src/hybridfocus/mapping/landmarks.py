"""Landmark fusion: repeated sightings of an object become one map landmark (L1, numpy only).

A sighting (label, map position, optional 2x2 covariance, timestamp) is associated with
the nearest existing landmark of the *same label and kind* within a gate; different
classes never merge. Otherwise it starts a new landmark. A landmark keeps

- an information-weighted running mean of its sightings (each sighting weighted by the
  inverse of its covariance; equal weights without one), with the covariance of that
  mean (``cov_xy_m2``),
- the weighted sample covariance of the sightings around the mean (``spread_cov_m2``),
- the number of sightings and the first and last time it was seen.

Curious objects (the hybrid focus's unlabelled regions) are landmarks of kind
``curious``; they only merge with other curious landmarks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable

import numpy as np

from .._validation import as_array, check_finite, check_int, check_positive

__all__ = ["Landmark", "LandmarkMap", "Sighting", "LANDMARK_KINDS", "CURIOUS_LABEL", "landmarks_key"]

LANDMARK_KINDS = ("object", "curious")
CURIOUS_LABEL = "curious"


@dataclass(frozen=True, eq=False)
class Sighting:
    """One observation of an object in the map frame.

    Attributes
    ----------
    label : str
        Class name (``"curious"`` for unlabelled curious objects).
    xy_m : ndarray, shape (2,), float64
        Position in the map frame.
    stamp_ns : int
        Time of the observation.
    cov_m2 : ndarray, shape (2, 2), float64, or None
        Measurement covariance; ``None`` for equal weights.
    kind : str
        ``object`` or ``curious``.
    confidence : float
        Detector confidence (kept for reporting).
    """

    label: str
    xy_m: np.ndarray
    stamp_ns: int
    cov_m2: np.ndarray | None = None
    kind: str = "object"
    confidence: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.label, str) or not self.label:
            raise ValueError(f"label must be a non-empty string, got {self.label!r}")
        xy = as_array("xy_m", self.xy_m, dtype=np.float64, shape=(2,))
        check_finite("xy_m", xy)
        object.__setattr__(self, "xy_m", xy)
        if self.cov_m2 is not None:
            cov = as_array("cov_m2", self.cov_m2, dtype=np.float64, shape=(2, 2))
            check_finite("cov_m2", cov)
            if not np.allclose(cov, cov.T) or np.linalg.eigvalsh(cov).min() <= 0:
                raise ValueError("cov_m2 must be symmetric positive definite")
            object.__setattr__(self, "cov_m2", cov)
        if self.kind not in LANDMARK_KINDS:
            raise ValueError(f"kind must be one of {list(LANDMARK_KINDS)}, got {self.kind!r}")
        object.__setattr__(self, "stamp_ns", check_int("stamp_ns", self.stamp_ns))


@dataclass(eq=False)
class Landmark:
    """A fused object on the map.

    Attributes
    ----------
    landmark_id : int
        Unique id within its :class:`LandmarkMap`.
    label : str
        Class name, or ``"curious"``.
    kind : str
        ``object`` or ``curious``.
    mean_xy_m : ndarray, shape (2,), float64
        Weighted mean position in the map frame.
    cov_xy_m2 : ndarray, shape (2, 2), float64
        Covariance of the mean (inverse of the summed information).
    spread_cov_m2 : ndarray, shape (2, 2), float64
        Weighted sample covariance of the sightings (zeros after one sighting).
    n : int
        Number of sightings.
    first_seen_ns, last_seen_ns : int
        Timestamps of the first and last sighting.
    max_confidence : float
        Highest detector confidence among the sightings.
    """

    landmark_id: int
    label: str
    kind: str
    mean_xy_m: np.ndarray
    cov_xy_m2: np.ndarray
    spread_cov_m2: np.ndarray
    n: int
    first_seen_ns: int
    last_seen_ns: int
    max_confidence: float = 0.0
    _info: np.ndarray = field(default_factory=lambda: np.zeros((2, 2)), repr=False)
    _w_sum: float = field(default=0.0, repr=False)
    _m2: np.ndarray = field(default_factory=lambda: np.zeros((2, 2)), repr=False)
    _wmean: np.ndarray = field(default_factory=lambda: np.zeros(2), repr=False)

    def to_dict(self) -> dict:
        """JSON-ready summary: ``{class, kind, x_m, y_m, n, cov_xy_m2, first_seen_ns, last_seen_ns, id}``."""
        return {
            "id": int(self.landmark_id),
            "class": self.label,
            "kind": self.kind,
            "x_m": float(self.mean_xy_m[0]),
            "y_m": float(self.mean_xy_m[1]),
            "n": int(self.n),
            "cov_xy_m2": self.cov_xy_m2.tolist(),
            "spread_cov_m2": self.spread_cov_m2.tolist(),
            "first_seen_ns": int(self.first_seen_ns),
            "last_seen_ns": int(self.last_seen_ns),
            "max_confidence": float(self.max_confidence),
        }



def landmarks_key(landmarks: "list[Landmark]") -> tuple:
    """What identifies a set of confirmed landmarks for its viewers: ``(id, sightings)`` of each.
    Publishers and recorders send the landmarks again only when this changes."""
    return tuple((lm.landmark_id, lm.n) for lm in landmarks)


class LandmarkMap:
    """Fuses sightings into landmarks (stateful stage: :meth:`update` and :meth:`reset`).

    Parameters
    ----------
    gate_m : float
        Largest distance between a sighting and a landmark of the same class for them to merge.
    curious_gate_m : float, optional
        Gate for curious landmarks (default: ``gate_m``).
    mahalanobis_gate : float, optional
        If given, a sighting must also lie within this many standard deviations of the
        landmark (using the sum of the landmark's spread and the sighting's covariance).
    default_sigma_m : float
        Standard deviation assumed for sightings without a covariance.

    Notes
    -----
    Sightings must arrive in time order (non-decreasing ``stamp_ns``); an older sighting
    raises ``ValueError`` instead of silently rewriting the landmark's history.
    """

    def __init__(
        self,
        gate_m: float = 0.5,
        *,
        curious_gate_m: float | None = None,
        mahalanobis_gate: float | None = None,
        default_sigma_m: float = 0.05,
    ) -> None:
        self.gate_m = gate_m
        self.curious_gate_m = curious_gate_m
        self.mahalanobis_gate = mahalanobis_gate
        self.default_sigma_m = default_sigma_m
        self._validate()
        self.reset()

    def _validate(self) -> None:
        check_positive("gate_m", self.gate_m)
        if self.curious_gate_m is not None:
            check_positive("curious_gate_m", self.curious_gate_m)
        if self.mahalanobis_gate is not None:
            check_positive("mahalanobis_gate", self.mahalanobis_gate)
        check_positive("default_sigma_m", self.default_sigma_m)

    def reset(self) -> "LandmarkMap":
        """Forget all landmarks."""
        self.landmarks_: list[Landmark] = []
        self.last_stamp_ns_: int | None = None
        self._next_id = 0
        return self

    def __len__(self) -> int:
        return len(self.landmarks_)

    def confirmed(self, min_sightings: int = 1, kind: str | None = None) -> list[Landmark]:
        """Landmarks seen at least ``min_sightings`` times (optionally of one kind)."""
        check_int("min_sightings", min_sightings, minimum=1)
        return [lm for lm in self.landmarks_ if lm.n >= min_sightings and (kind is None or lm.kind == kind)]

    def _gate(self, kind: str) -> float:
        return float(self.curious_gate_m if kind == "curious" and self.curious_gate_m else self.gate_m)

    def associate(self, sighting: Sighting) -> Landmark | None:
        """The landmark ``sighting`` would merge into, or ``None`` for a new landmark."""
        best, best_d = None, math.inf
        gate = self._gate(sighting.kind)
        for lm in self.landmarks_:
            if lm.label != sighting.label or lm.kind != sighting.kind:
                continue
            diff = sighting.xy_m - lm.mean_xy_m
            d = float(np.hypot(diff[0], diff[1]))
            if d > gate or d >= best_d:
                continue
            if self.mahalanobis_gate is not None and lm.n > 1:
                s = lm.spread_cov_m2 + lm.cov_xy_m2 + self._cov(sighting)
                m2 = float(diff @ np.linalg.solve(s, diff))
                if m2 > self.mahalanobis_gate**2:
                    continue
            best, best_d = lm, d
        return best

    def _cov(self, s: Sighting) -> np.ndarray:
        return s.cov_m2 if s.cov_m2 is not None else np.eye(2) * self.default_sigma_m**2

    def update(self, sightings: Sighting | Iterable[Sighting]) -> list[Landmark]:
        """Fuse sightings (in time order) and return the landmarks they went to, in order."""
        if isinstance(sightings, Sighting):
            sightings = [sightings]
        out = []
        for s in sightings:
            if not isinstance(s, Sighting):
                raise TypeError(f"update expects Sighting objects, got {type(s).__name__}")
            if self.last_stamp_ns_ is not None and s.stamp_ns < self.last_stamp_ns_:
                raise ValueError(
                    f"sightings must arrive in time order: stamp_ns {s.stamp_ns} is older than "
                    f"the last one fused ({self.last_stamp_ns_})"
                )
            self.last_stamp_ns_ = s.stamp_ns
            lm = self.associate(s)
            out.append(self._new(s) if lm is None else self._merge(lm, s))
        return out

    def add(
        self,
        label: str,
        xy_m: np.ndarray | tuple[float, float],
        stamp_ns: int,
        *,
        cov_m2: np.ndarray | None = None,
        kind: str = "object",
        confidence: float = 1.0,
    ) -> Landmark:
        """Fuse one sighting given by its parts (see :class:`Sighting`)."""
        return self.update(Sighting(label, np.asarray(xy_m), stamp_ns, cov_m2, kind, confidence))[0]

    def add_curious(self, xy_m: np.ndarray | tuple[float, float], stamp_ns: int, **kw) -> Landmark:
        """Fuse a curious (unlabelled) object seen by the hybrid focus."""
        return self.add(CURIOUS_LABEL, xy_m, stamp_ns, kind="curious", **kw)

    def _new(self, s: Sighting) -> Landmark:
        cov = self._cov(s)
        info = np.linalg.inv(cov)
        w = float(np.trace(info)) / 2.0
        lm = Landmark(
            landmark_id=self._next_id,
            label=s.label,
            kind=s.kind,
            mean_xy_m=s.xy_m.copy(),
            cov_xy_m2=cov.copy(),
            spread_cov_m2=np.zeros((2, 2)),
            n=1,
            first_seen_ns=s.stamp_ns,
            last_seen_ns=s.stamp_ns,
            max_confidence=float(s.confidence),
            _info=info,
            _w_sum=w,
            _m2=np.zeros((2, 2)),
            _wmean=s.xy_m.copy(),
        )
        self._next_id += 1
        self.landmarks_.append(lm)
        return lm

    def _merge(self, lm: Landmark, s: Sighting) -> Landmark:
        info_s = np.linalg.inv(self._cov(s))
        info = lm._info + info_s
        cov = np.linalg.inv(info)
        mean = cov @ (lm._info @ lm.mean_xy_m + info_s @ s.xy_m)
        # weighted sample covariance (West's incremental algorithm, scalar weight = mean information)
        w = float(np.trace(info_s)) / 2.0
        w_sum = lm._w_sum + w
        d_old = s.xy_m - lm._wmean
        lm._wmean = lm._wmean + (w / w_sum) * d_old
        d_new = s.xy_m - lm._wmean
        lm._m2 = lm._m2 + w * np.outer(d_old, d_new)
        lm._m2 = 0.5 * (lm._m2 + lm._m2.T)
        lm._w_sum, lm._info = w_sum, info
        lm.mean_xy_m, lm.cov_xy_m2 = mean, cov
        lm.spread_cov_m2 = lm._m2 / w_sum
        lm.n += 1
        lm.last_seen_ns = s.stamp_ns
        lm.max_confidence = max(lm.max_confidence, float(s.confidence))
        return lm
