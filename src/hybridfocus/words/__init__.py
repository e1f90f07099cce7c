"""Visual words (L1): frames become word ids and positions for the topic model.

Extractors share one protocol, ``extract(image_bgr, stamp_ns) -> WordObservations``:

- :class:`OrbWordExtractor` - OpenCV ORB descriptors quantised to the nearest word of a binary
  :class:`Vocabulary` by exact Hamming distance (:class:`HammingQuantizer`, numba popcount).
- :class:`ColorWordExtractor` - hue (180) and intensity (256) words from a 32-column HSV
  thumbnail, as ROST's ColorBOW.
- :class:`TextureWordExtractor` - gradient-energy, coherence and orientation words (256), one
  per thumbnail pixel: texture that colour words miss (not part of ROST; optional).
- :class:`CombinedWordExtractor` / :func:`default_extractor` - one global id space
  ``[orb | hue | intensity]`` (``| texture`` with ``texture=True``); build the topic model with
  its ``vocabulary_size``.

Vocabularies are trained with :func:`train_vocabulary` (k-majority clustering) or the
``hybridfocus vocab train`` command; the package ships a default ORB vocabulary
(:func:`load_default_vocabulary`). OpenCV is imported lazily, only when frames are processed.
"""

from __future__ import annotations

from .base import WordExtractor
from .color import HUE_BINS, INTENSITY_BINS, ColorWordExtractor
from .combined import WORD_TYPES, CombinedWordExtractor, default_extractor, parse_word_types
from .kmajority import train_kmajority, train_vocabulary
from .orb import ORB_DESCRIPTOR_BYTES, OrbDetector, OrbWordExtractor
from .preprocess import Preprocessor, as_bgr, as_gray
from .quantize import HammingQuantizer, hamming_distances, pack_bits
from .texture import TextureWordExtractor
from .vocabulary import (
    FORMAT_VERSION,
    Vocabulary,
    as_vocabulary,
    default_vocabulary_path,
    load_default_vocabulary,
)

__all__ = [
    "WordExtractor",
    "OrbDetector",
    "OrbWordExtractor",
    "ColorWordExtractor",
    "TextureWordExtractor",
    "CombinedWordExtractor",
    "default_extractor",
    "parse_word_types",
    "WORD_TYPES",
    "Preprocessor",
    "as_bgr",
    "as_gray",
    "HammingQuantizer",
    "hamming_distances",
    "pack_bits",
    "Vocabulary",
    "FORMAT_VERSION",
    "as_vocabulary",
    "default_vocabulary_path",
    "load_default_vocabulary",
    "train_kmajority",
    "train_vocabulary",
    "HUE_BINS",
    "INTENSITY_BINS",
    "ORB_DESCRIPTOR_BYTES",
]
