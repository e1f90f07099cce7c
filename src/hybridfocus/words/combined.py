"""Several extractors in one global word-id space (L1).

The id space is the concatenation of the parts' spaces, in order: with the default parts,
``[orb | hue | intensity]`` = ``[0, V_orb) | [V_orb, V_orb + 180) | [V_orb + 180, V_orb + 436)``.
The topic model must be built with :attr:`CombinedWordExtractor.vocabulary_size` words.
"""

from __future__ import annotations

import os
from typing import Sequence

import numpy as np

from ..types import WordObservations
from .base import WordExtractor, clip_xy_px
from .color import ColorWordExtractor
from .orb import OrbWordExtractor
from .preprocess import Preprocessor, as_bgr
from .texture import TextureWordExtractor
from .vocabulary import Vocabulary

__all__ = ["CombinedWordExtractor", "default_extractor", "WORD_TYPES", "parse_word_types"]

#: word types :func:`default_extractor` can emit, in id order
WORD_TYPES = ("orb", "hue", "intensity", "texture")


def parse_word_types(spec: str | Sequence[str]) -> dict[str, bool]:
    """Turn ``"orb,hue,intensity"`` (or a sequence of names) into :func:`default_extractor` flags.

    Parameters
    ----------
    spec : str or sequence of str
        Comma-separated names from :data:`WORD_TYPES`, in any order, at least one.

    Returns
    -------
    dict of str to bool
        ``{"orb": ..., "hue": ..., "intensity": ..., "texture": ...}``.
    """
    names = [n.strip().lower() for n in (spec.split(",") if isinstance(spec, str) else spec)]
    names = [n for n in names if n]
    bad = [n for n in names if n not in WORD_TYPES]
    if bad or not names:
        raise ValueError(
            f"word types must be a comma-separated list of {', '.join(WORD_TYPES)} (at least one), got {spec!r}"
        )
    return {n: n in names for n in WORD_TYPES}


class CombinedWordExtractor:
    """Run several word extractors on a frame and join their words with per-type offsets.

    Parameters
    ----------
    extractors : sequence of WordExtractor, optional
        The parts, in id order. Default: ``[OrbWordExtractor(), ColorWordExtractor()]``
        (ORB words with the packaged vocabulary, then hue, then intensity words).
    preprocessor : Preprocessor, optional
        Applied once per frame before the parts run (CLAHE, downscaling). Word positions and
        ``image_wh`` always refer to the frame as passed to :meth:`extract`.

    Attributes
    ----------
    extractors : tuple of WordExtractor
    offsets : tuple of int
        First global id of each part.
    vocabulary_size : int
        Total number of word ids; build the topic model with this V.
    word_types : tuple of (str, int)
        ``(name, size)`` of every id range in order, e.g.
        ``(("orb", 5000), ("hue", 180), ("intensity", 256))``.
    word_type_ranges : dict
        ``name -> (start, stop)`` global id range of each word type.
    """

    def __init__(
        self,
        extractors: Sequence[WordExtractor] | None = None,
        *,
        preprocessor: Preprocessor | None = None,
    ) -> None:
        if extractors is None:
            extractors = (OrbWordExtractor(), ColorWordExtractor())
        parts = tuple(extractors)
        if not parts:
            raise ValueError("CombinedWordExtractor needs at least one extractor")
        for i, part in enumerate(parts):
            if not isinstance(part, WordExtractor):
                raise TypeError(
                    f"extractors[{i}] must have extract(image_bgr, stamp_ns), vocabulary_size and "
                    f"word_types, got {type(part).__name__}"
                )
        if preprocessor is not None and not isinstance(preprocessor, Preprocessor):
            raise TypeError(f"preprocessor must be a Preprocessor or None, got {type(preprocessor).__name__}")
        offsets = []
        types: list[tuple[str, int]] = []
        ranges: dict[str, tuple[int, int]] = {}
        total = 0
        for part in parts:
            offsets.append(total)
            start = total
            for name, n in part.word_types:
                if name in ranges:
                    raise ValueError(f"word type {name!r} appears in more than one extractor")
                ranges[name] = (start, start + int(n))
                types.append((name, int(n)))
                start += int(n)
            if start - total != part.vocabulary_size:
                raise ValueError(
                    f"{type(part).__name__}: word_types sum to {start - total} but vocabulary_size is "
                    f"{part.vocabulary_size}"
                )
            total += int(part.vocabulary_size)
        self.extractors = parts
        self.preprocessor = preprocessor
        self.offsets = tuple(offsets)
        self.vocabulary_size = total
        self.word_types: tuple[tuple[str, int], ...] = tuple(types)
        self.word_type_ranges = ranges

    def __repr__(self) -> str:
        return (
            f"CombinedWordExtractor(extractors={list(self.extractors)!r}, preprocessor={self.preprocessor!r}, "
            f"vocabulary_size={self.vocabulary_size})"
        )

    def word_type_of(self, word_ids: np.ndarray) -> np.ndarray:
        """Index into :attr:`word_types` of every global word id, shape (n,), int64."""
        ids = np.asarray(word_ids)
        stops = np.cumsum([n for _, n in self.word_types])
        if ids.size and (ids.min() < 0 or ids.max() >= self.vocabulary_size):
            raise ValueError(f"word_ids must lie in [0, {self.vocabulary_size})")
        return np.searchsorted(stops, ids, side="right")

    def extract(self, image_bgr: np.ndarray, stamp_ns: int) -> WordObservations:
        """Words of all parts for one frame in the global id space.

        Parameters
        ----------
        image_bgr : ndarray, shape (H, W, 3), uint8
            BGR frame; grayscale (H, W) and BGRA (H, W, 4) uint8 are accepted too.
        stamp_ns : int
            Frame timestamp, nanoseconds.

        Returns
        -------
        WordObservations
            Parts' words in order, ids shifted by :attr:`offsets`, positions in the input frame.
        """
        img = as_bgr(image_bgr, "image_bgr")
        h, w = img.shape[:2]
        scale = (1.0, 1.0)
        if self.preprocessor is not None:
            img, scale = self.preprocessor.apply(img)
        ids = []
        xys = []
        for part, offset in zip(self.extractors, self.offsets):
            obs = part.extract(img, stamp_ns)
            ids.append(obs.word_ids + np.int32(offset))
            xys.append(obs.xy_px)
        xy = np.concatenate(xys).reshape(-1, 2)
        if scale != (1.0, 1.0):
            xy = xy * np.asarray(scale, np.float32)
            clip_xy_px(xy, w, h)
        return WordObservations(np.concatenate(ids), xy, stamp_ns, self.vocabulary_size, (w, h))


def default_extractor(
    vocabulary: Vocabulary | str | os.PathLike[str] | None = None,
    *,
    n_keypoints: int = 1000,
    n_levels: int = 8,
    thumbnail_width: int = 32,
    hue: bool = True,
    intensity: bool = True,
    clahe: bool = False,
    max_width_px: int | None = None,
    orb: bool = True,
    texture: bool = False,
) -> CombinedWordExtractor:
    """The ROST word set: ORB words, then hue and intensity words of a 32-column thumbnail.

    Optionally also (or instead) texture words of the same thumbnail
    (:class:`~hybridfocus.words.TextureWordExtractor`), after the others.

    Parameters
    ----------
    vocabulary : Vocabulary, path or None
        ORB vocabulary; ``None`` uses the packaged default (V = 5000).
    n_keypoints, n_levels : int
        ORB keypoints per frame and pyramid levels.
    thumbnail_width : int
        Thumbnail columns for the colour words.
    hue, intensity : bool
        Which colour words to emit.
    clahe : bool
        CLAHE on the L channel first (underwater footage).
    max_width_px : int, optional
        Downscale wider frames before extraction.
    orb : bool
        Emit ORB words (default True).
    texture : bool
        Emit texture words (default False), one per thumbnail pixel.

    At least one of ``orb``, ``hue``, ``intensity``, ``texture`` must be on.

    Returns
    -------
    CombinedWordExtractor
        Parts in the order ``[orb | hue | intensity | texture]`` (the enabled ones), with
        ``vocabulary_size = V_orb * orb + 180 * hue + 256 * intensity + 256 * texture``.
    """
    if not (orb or hue or intensity or texture):
        raise ValueError("default_extractor needs at least one of orb, hue, intensity, texture")
    parts: list[WordExtractor] = []
    if orb:
        parts.append(OrbWordExtractor(vocabulary, n_keypoints=n_keypoints, n_levels=n_levels))
    if hue or intensity:
        parts.append(ColorWordExtractor(thumbnail_width, hue=hue, intensity=intensity))
    if texture:
        parts.append(TextureWordExtractor(thumbnail_width))
    pre = None if (not clahe and max_width_px is None) else Preprocessor(max_width_px, clahe=clahe)
    return CombinedWordExtractor(parts, preprocessor=pre)
