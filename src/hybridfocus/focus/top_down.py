"""Top-down focus: objects of interest picked from detector output by class name (L1, numpy only).

The thesis used a COCO detector as the robot's knowledge of *known* objects and marked an
object of interest (a bottle) with its bounding box. Here a :class:`~hybridfocus.types.Detections`
(from any backend in :mod:`hybridfocus.detect`) is filtered by class name and confidence, ranked,
and turned into :class:`~hybridfocus.types.FocusPoint` objects with ``source="top_down"``, the
class name as ``label``, the box as ``box_xyxy_px``, the box centre as ``xy_px``, the confidence as
``score`` and the spatiotemporal grid cells the box overlaps as ``region_cells`` (so a hybrid
focus can tell a bottom-up region from an already known object).

Class names are matched case-insensitively with ``_`` and runs of spaces treated as one space
(``"Dining_Table"`` matches ``"dining table"``); integer class ids are accepted too.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from typing import Iterable, Mapping, Sequence

import numpy as np

from .._validation import as_array, check_in, check_int, check_probability
from ..types import Detections, FocusPoint

__all__ = [
    "RANKINGS",
    "normalize_class_name",
    "parse_class_list",
    "match_class_ids",
    "objects_of_interest",
    "box_cells",
    "top_down_focus_points",
    "top_down_focus",
    "TopDownFocus",
]

#: Orders in which objects of interest become focus points.
RANKINGS = ("confidence", "area", "priority")

ClassSpec = str | int | Iterable[str | int] | None


def normalize_class_name(name: str) -> str:
    """Lower-case ``name``, turn ``_`` into spaces and collapse whitespace."""
    return " ".join(str(name).strip().lower().replace("_", " ").split())


def parse_class_list(classes: ClassSpec) -> list[str | int] | None:
    """Turn a class specification into a list of names and ids, in the order given.

    Parameters
    ----------
    classes : str, int, iterable of str or int, or None
        ``"bottle,cup"`` (comma separated), ``["bottle", "cup"]``, ``[39, 41]`` or ``None``
        (no filter).

    Returns
    -------
    list of str or int, or None
        ``None`` when ``classes`` is ``None``; otherwise the entries with blanks dropped.
    """
    if classes is None:
        return None
    if isinstance(classes, (str, int, np.integer)):
        items: list = [classes]
    else:
        items = list(classes)
    out: list[str | int] = []
    for item in items:
        if isinstance(item, bool):
            raise TypeError(f"classes must hold class names or integer ids, got {item!r}")
        if isinstance(item, (int, np.integer)):
            out.append(int(item))
        elif isinstance(item, str):
            out.extend(part.strip() for part in item.split(",") if part.strip())
        else:
            raise TypeError(f"classes must hold class names or integer ids, got {item!r} ({type(item).__name__})")
    if not out:
        raise ValueError("classes is empty: give at least one class name (e.g. 'bottle') or None for all")
    return out


def match_class_ids(
    class_names: Sequence[str],
    classes: ClassSpec,
    *,
    aliases: Mapping[str, str] | None = None,
) -> np.ndarray | None:
    """Resolve class names or ids against a detector's class list.

    Parameters
    ----------
    class_names : sequence of str
        All class names the detector knows, indexed by class id. May be empty, in which
        case only integer ids (or digit strings) can be matched.
    classes : str, int, iterable of str or int, or None
        Classes wanted (see :func:`parse_class_list`).
    aliases : mapping of str to str, optional
        Alternative spellings (normalised) mapped to names in ``class_names``.

    Returns
    -------
    ndarray, shape (k,), int32, or None
        Class ids in the order requested, duplicates removed; ``None`` when ``classes`` is None.

    Raises
    ------
    ValueError
        If a name is unknown (the message suggests close matches) or an id is out of range.
    """
    wanted = parse_class_list(classes)
    if wanted is None:
        return None
    lookup = {normalize_class_name(n): i for i, n in reversed(list(enumerate(class_names)))}
    alias_map = {normalize_class_name(k): normalize_class_name(v) for k, v in (aliases or {}).items()}
    n_classes = len(class_names)
    ids: list[int] = []
    for item in wanted:
        if isinstance(item, str) and item.strip().isdigit() and (not class_names or normalize_class_name(item) not in lookup):
            item = int(item)
        if isinstance(item, int):
            if n_classes and not 0 <= item < n_classes:
                raise ValueError(f"class id {item} is out of range for a detector with {n_classes} classes")
            if item < 0:
                raise ValueError(f"class id must be >= 0, got {item}")
            cid = item
        else:
            if not class_names:
                raise ValueError(f"cannot match class name {item!r}: the detections carry no class names (use ids)")
            key = normalize_class_name(item)
            key = alias_map.get(key, key)
            if key not in lookup:
                close = difflib.get_close_matches(key, list(lookup), n=3, cutoff=0.6)
                hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
                raise ValueError(f"unknown class {item!r} for this detector ({n_classes} classes){hint}")
            cid = lookup[key]
        if cid not in ids:
            ids.append(cid)
    return np.asarray(ids, dtype=np.int32)


def objects_of_interest(
    detections: Detections,
    classes: ClassSpec = None,
    *,
    min_confidence: float = 0.0,
) -> Detections:
    """Keep the detections of the wanted classes at or above ``min_confidence``.

    Parameters
    ----------
    detections : Detections
        Detector output for one image.
    classes : str, int, iterable, or None
        Objects of interest by class name or id; ``None`` keeps every class.
    min_confidence : float
        Minimum confidence in [0, 1].

    Returns
    -------
    Detections
        The kept detections, sorted by decreasing confidence (stable).
    """
    if not isinstance(detections, Detections):
        raise TypeError(f"detections must be a hybridfocus.types.Detections, got {type(detections).__name__}")
    min_confidence = check_probability("min_confidence", min_confidence)
    keep = detections.confidence >= min_confidence
    ids = match_class_ids(detections.class_names, classes)
    if ids is not None:
        keep &= np.isin(detections.class_id, ids)
    idx = np.flatnonzero(keep)
    idx = idx[np.argsort(-detections.confidence[idx], kind="stable")]
    return detections[idx]


def box_cells(
    box_xyxy_px: np.ndarray | Sequence[float],
    cell_size_px: int,
    image_wh: tuple[int, int] | None = None,
) -> np.ndarray:
    """Grid cells (row, col) overlapped by a box.

    Cell (row, col) of size s covers x in [col*s, (col+1)*s), y in [row*s, (row+1)*s). A box
    [x0, x1] overlaps columns floor(x0/s) .. ceil(x1/s) - 1 (at least one column); rows alike.

    Parameters
    ----------
    box_xyxy_px : array_like, shape (4,)
        Box (x0, y0, x1, y1) in pixels.
    cell_size_px : int
        Cell edge length s in pixels.
    image_wh : tuple of int, optional
        (width, height); when given, cells are clipped to the ceil(H/s) x ceil(W/s) grid.

    Returns
    -------
    ndarray, shape (m, 2), int32
        Cells in row-major order.
    """
    s = check_int("cell_size_px", cell_size_px, minimum=1)
    box = as_array("box_xyxy_px", box_xyxy_px, dtype=np.float64, shape=(4,))
    if not np.all(np.isfinite(box)):
        raise ValueError(f"box_xyxy_px must be finite, got {box.tolist()}")
    x0, y0, x1, y1 = box.tolist()
    c0, r0 = max(math.floor(x0 / s), 0), max(math.floor(y0 / s), 0)
    c1, r1 = max(math.ceil(x1 / s) - 1, c0), max(math.ceil(y1 / s) - 1, r0)
    if image_wh is not None:
        w = check_int("image_wh[0] (width)", image_wh[0], minimum=1)
        h = check_int("image_wh[1] (height)", image_wh[1], minimum=1)
        max_c, max_r = math.ceil(w / s) - 1, math.ceil(h / s) - 1
        c0, c1 = min(c0, max_c), min(c1, max_c)
        r0, r1 = min(r0, max_r), min(r1, max_r)
    rows, cols = np.meshgrid(np.arange(r0, r1 + 1), np.arange(c0, c1 + 1), indexing="ij")
    return np.stack([rows.ravel(), cols.ravel()], axis=1).astype(np.int32)


def _order(dets: Detections, rank: str, wanted: np.ndarray | None) -> np.ndarray:
    conf = dets.confidence.astype(np.float64)
    if rank == "confidence":
        return np.lexsort((np.arange(len(dets)), -conf))
    if rank == "area":
        wh = np.clip(dets.xyxy[:, 2:] - dets.xyxy[:, :2], 0, None).astype(np.float64)
        return np.lexsort((np.arange(len(dets)), -conf, -(wh[:, 0] * wh[:, 1])))
    # priority: the order of the classes list first, then confidence
    if wanted is None:
        return np.lexsort((np.arange(len(dets)), -conf))
    prio = {int(c): i for i, c in enumerate(wanted)}
    p = np.array([prio[int(c)] for c in dets.class_id], dtype=np.int64)
    return np.lexsort((np.arange(len(dets)), -conf, p))


def top_down_focus_points(
    detections: Detections,
    stamp_ns: int,
    classes: ClassSpec = None,
    *,
    min_confidence: float = 0.0,
    rank: str = "confidence",
    max_points: int | None = None,
    cell_size_px: int = 32,
    image_wh: tuple[int, int] | None = None,
) -> list[FocusPoint]:
    """One top-down focus point per object of interest, best first.

    Parameters
    ----------
    detections : Detections
        Detector output for the frame.
    stamp_ns : int
        Frame timestamp, nanoseconds.
    classes : str, int, iterable, or None
        Objects of interest (``"bottle"``, ``"bottle,cup"``, ``["bottle", 41]``); None: all.
    min_confidence : float
        Minimum detection confidence in [0, 1].
    rank : {"confidence", "area", "priority"}
        Order of the points: by confidence; by box area (largest first); or by the position of
        the class in ``classes`` (first listed first), then confidence. Ties keep detector order.
    max_points : int, optional
        Keep at most this many points.
    cell_size_px : int
        Cell size used for ``region_cells`` (32 px gives the 20 x 15 grid at 640 x 480).
    image_wh : tuple of int, optional
        (width, height) to clip ``region_cells`` to the image grid.

    Returns
    -------
    list of FocusPoint
        ``source="top_down"``, ``xy_px`` the box centre (float64 (2,)), ``score`` the
        confidence, ``label`` the class name, ``box_xyxy_px`` the box (float64 (4,)),
        ``region_cells`` int32 (m, 2). Empty when no object of interest is detected.
    """
    check_in("rank", rank, RANKINGS)
    stamp_ns = check_int("stamp_ns", stamp_ns)
    if max_points is not None:
        max_points = check_int("max_points", max_points, minimum=1)
    check_int("cell_size_px", cell_size_px, minimum=1)
    wanted = match_class_ids(detections.class_names, classes) if isinstance(detections, Detections) else None
    dets = objects_of_interest(detections, wanted, min_confidence=min_confidence)
    order = _order(dets, rank, wanted)
    if max_points is not None:
        order = order[:max_points]
    labels = dets.labels
    points = []
    for i in order.tolist():
        box = dets.xyxy[i].astype(np.float64)
        centre = np.array([(box[0] + box[2]) / 2.0, (box[1] + box[3]) / 2.0])
        points.append(
            FocusPoint(
                xy_px=centre,
                score=float(dets.confidence[i]),
                source="top_down",
                stamp_ns=stamp_ns,
                region_cells=box_cells(box, cell_size_px, image_wh),
                box_xyxy_px=box,
                label=labels[i],
            )
        )
    return points


def top_down_focus(
    detections: Detections,
    stamp_ns: int,
    classes: ClassSpec = None,
    **kwargs,
) -> FocusPoint:
    """The best top-down focus point, or ``FocusPoint.none(stamp_ns)`` when there is none.

    Takes the same arguments as :func:`top_down_focus_points` (``max_points`` excepted).
    """
    if "max_points" in kwargs:
        raise TypeError("top_down_focus returns one point; use top_down_focus_points for max_points")
    points = top_down_focus_points(detections, stamp_ns, classes, max_points=1, **kwargs)
    return points[0] if points else FocusPoint.none(check_int("stamp_ns", stamp_ns))


@dataclass(frozen=True)
class TopDownFocus:
    """Configured top-down focus stage: objects of interest -> focus point(s).

    Parameters
    ----------
    classes : str, int, iterable, or None
        Objects of interest by class name or id; None: any detected object.
    min_confidence : float
        Minimum confidence in [0, 1].
    rank : {"confidence", "area", "priority"}
        Order of the points (see :func:`top_down_focus_points`).
    max_points : int, optional
        Cap on the number of points returned by :meth:`points`.
    cell_size_px : int
        Cell size for ``region_cells``.

    Examples
    --------
    >>> stage = TopDownFocus(classes="bottle,cup")            # doctest: +SKIP
    >>> focus = stage.update(detector.detect(frame), stamp_ns)  # doctest: +SKIP
    """

    classes: ClassSpec = None
    min_confidence: float = 0.0
    rank: str = "confidence"
    max_points: int | None = None
    cell_size_px: int = 32

    def __post_init__(self) -> None:
        parsed = parse_class_list(self.classes)
        object.__setattr__(self, "classes", None if parsed is None else tuple(parsed))
        object.__setattr__(self, "min_confidence", check_probability("min_confidence", self.min_confidence))
        check_in("rank", self.rank, RANKINGS)
        if self.max_points is not None:
            check_int("max_points", self.max_points, minimum=1)
        check_int("cell_size_px", self.cell_size_px, minimum=1)

    def points(self, detections: Detections, stamp_ns: int, image_wh: tuple[int, int] | None = None) -> list[FocusPoint]:
        """All focus points for the frame, best first (see :func:`top_down_focus_points`)."""
        return top_down_focus_points(
            detections,
            stamp_ns,
            self.classes,
            min_confidence=self.min_confidence,
            rank=self.rank,
            max_points=self.max_points,
            cell_size_px=self.cell_size_px,
            image_wh=image_wh,
        )

    def update(self, detections: Detections, stamp_ns: int, image_wh: tuple[int, int] | None = None) -> FocusPoint:
        """The best focus point for the frame, or a ``source="none"`` point."""
        pts = self.points(detections, stamp_ns, image_wh)
        return pts[0] if pts else FocusPoint.none(check_int("stamp_ns", stamp_ns))

    def reset(self) -> None:
        """Stateless: nothing to reset (kept for the stage interface)."""
