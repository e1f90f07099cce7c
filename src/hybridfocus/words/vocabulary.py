"""Binary visual vocabularies: the ``.npz`` file format, loading, saving and the default (L1).

File format (version 1), a NumPy ``.npz`` archive without pickled objects:

=================== ======================== =============================================
key                 value                    meaning
=================== ======================== =============================================
``format``          str ``"hybridfocus-vocabulary"`` marks the file as a vocabulary
``format_version``  int64 scalar             :data:`FORMAT_VERSION`
``descriptor_type`` str scalar               e.g. ``"orb"``
``size``            int64 scalar             number of words V
``words``           uint8 (V, B)             the binary words (ORB: B = 32)
``training_inputs`` str (m,)                 the inputs the vocabulary was trained on
``metadata_json``   str scalar               JSON object: training parameters, versions
=================== ======================== =============================================

Files are written atomically (temporary file in the same folder, then :func:`os.replace`).
"""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .._fileerrors import describe_read_error, reading
from .._atomic import atomic_path
from .._validation import as_array
from .quantize import HammingQuantizer

__all__ = [
    "Vocabulary",
    "FORMAT_VERSION",
    "DESCRIPTOR_BYTES",
    "DEFAULT_VOCABULARY_FILE",
    "default_vocabulary_path",
    "load_default_vocabulary",
    "as_vocabulary",
]

FORMAT_VERSION = 1
FORMAT_TAG = "hybridfocus-vocabulary"
#: Bytes per descriptor of the descriptor types whose length is fixed.
DESCRIPTOR_BYTES: dict[str, int] = {"orb": 32}
#: File name of the vocabulary shipped inside the package (``hybridfocus/data/``).
DEFAULT_VOCABULARY_FILE = "orb_vocab_5000.npz"
_KEYS = ("format", "format_version", "descriptor_type", "size", "words", "training_inputs", "metadata_json")


@dataclass(frozen=True, eq=False)
class Vocabulary:
    """A fixed set of binary visual words and how it was made.

    Parameters
    ----------
    words : ndarray, shape (V, B), uint8
        The words; ORB vocabularies have B = 32.
    descriptor_type : str
        Descriptor the words quantise, e.g. ``"orb"``.
    training_inputs : sequence of str
        The images, folders or videos the words were trained on.
    metadata : mapping
        JSON-serialisable training details (parameters, library versions).

    Attributes
    ----------
    size : int
        Number of words V.
    quantizer : HammingQuantizer
        Nearest-word search over these words.
    """

    words: np.ndarray
    descriptor_type: str = "orb"
    training_inputs: tuple[str, ...] = ()
    metadata: Mapping[str, Any] = field(default_factory=dict)
    quantizer: HammingQuantizer = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        words = as_array("words", self.words, dtype=np.uint8, ndim=2).copy()
        if words.shape[0] < 1 or words.shape[1] < 1:
            raise ValueError(f"words must have shape (V, B) with V >= 1 and B >= 1, got {words.shape}")
        if not isinstance(self.descriptor_type, str) or not self.descriptor_type:
            raise ValueError(f"descriptor_type must be a non-empty string, got {self.descriptor_type!r}")
        want = DESCRIPTOR_BYTES.get(self.descriptor_type)
        if want is not None and words.shape[1] != want:
            raise ValueError(
                f"{self.descriptor_type} words must have {want} bytes each, got words of shape {words.shape}"
            )
        if isinstance(self.training_inputs, str):
            raise TypeError("training_inputs must be a sequence of strings, not one string")
        inputs = tuple(str(s) for s in self.training_inputs)
        meta = dict(self.metadata)
        try:
            json.dumps(meta)
        except (TypeError, ValueError) as exc:
            raise TypeError(f"metadata must be JSON-serialisable: {exc}") from None
        words.setflags(write=False)
        object.__setattr__(self, "words", words)
        object.__setattr__(self, "training_inputs", inputs)
        object.__setattr__(self, "metadata", meta)
        object.__setattr__(self, "quantizer", HammingQuantizer(words))

    @property
    def size(self) -> int:
        """Number of words V."""
        return int(self.words.shape[0])

    @property
    def descriptor_bytes(self) -> int:
        """Bytes per word B."""
        return int(self.words.shape[1])

    def __len__(self) -> int:
        return self.size

    def __repr__(self) -> str:
        return (
            f"Vocabulary(descriptor_type={self.descriptor_type!r}, size={self.size}, "
            f"descriptor_bytes={self.descriptor_bytes}, training_inputs={len(self.training_inputs)} input(s))"
        )

    def quantize(self, descriptors: np.ndarray) -> np.ndarray:
        """Nearest word index per descriptor, shape (n,), int32 (see :class:`HammingQuantizer`)."""
        return self.quantizer.quantize(descriptors)

    # -- files -------------------------------------------------------------------------------

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the vocabulary to ``path`` (an ``.npz`` file) atomically.

        The archive is written to a temporary file in the same folder and then moved over
        ``path`` with :func:`os.replace`, so readers never see a half-written file.

        Returns
        -------
        pathlib.Path
            The path written.
        """
        path = Path(path)
        folder = path.parent
        if not folder.is_dir():
            raise FileNotFoundError(f"cannot write vocabulary {path}: folder {folder} does not exist")
        arrays = {
            "format": np.array(FORMAT_TAG),
            "format_version": np.array(FORMAT_VERSION, np.int64),
            "descriptor_type": np.array(self.descriptor_type),
            "size": np.array(self.size, np.int64),
            "words": self.words,
            "training_inputs": np.array(self.training_inputs, dtype=str).reshape(-1),
            "metadata_json": np.array(json.dumps(self.metadata, sort_keys=True)),
        }
        with atomic_path(path) as tmp, open(tmp, "wb") as fh:  # a file object: numpy adds no ".npz" to the name
            np.savez_compressed(fh, **arrays)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> "Vocabulary":
        """Read and validate a vocabulary file written by :meth:`save`.

        Raises
        ------
        FileNotFoundError
            If ``path`` does not exist.
        ValueError
            If the file is not a vocabulary ``.npz``, misses keys, has another format version or
            inconsistent contents. The message names the file and the problem.
        """
        path = Path(path)
        if path.is_dir():
            raise ValueError(f"vocabulary file {path} is a folder; give the .npz file 'hybridfocus vocab train' wrote")
        if not path.is_file():
            raise FileNotFoundError(f"vocabulary file {path} does not exist")
        with reading(path, "vocabulary file", "rebuild it with 'hybridfocus vocab train'"):
            return cls._load(path)

    @classmethod
    def _load(cls, path: Path) -> "Vocabulary":
        where = f"vocabulary file {path}"
        # Open the file ourselves so that it is closed even when numpy fails half way.
        with open(path, "rb") as fh:
            try:
                npz = np.load(fh, allow_pickle=False)
            except (ValueError, OSError, zipfile.BadZipFile, EOFError) as exc:
                raise ValueError(
                    f"{where} is not a readable .npz archive ({describe_read_error(exc)}); rebuild it with "
                    "'hybridfocus vocab train'"
                ) from None
            if not isinstance(npz, np.lib.npyio.NpzFile):
                raise ValueError(f"{where} holds a single array, not a vocabulary .npz archive")
            with npz:
                missing = [k for k in _KEYS if k not in npz.files]
                if missing:
                    raise ValueError(
                        f"{where} is missing key(s) {missing}; it is not a hybridfocus vocabulary "
                        "or was written by an incompatible version"
                    )
                try:
                    data = {k: npz[k] for k in _KEYS}
                except Exception as exc:  # zipfile, zlib and format errors of a damaged archive
                    raise ValueError(
                        f"{where} is corrupt ({type(exc).__name__}: {exc}); "
                        "rebuild it with 'hybridfocus vocab train'"
                    ) from None
        return cls._from_arrays(data, where)

    @classmethod
    def _from_arrays(cls, data: dict[str, np.ndarray], where: str) -> "Vocabulary":
        def scalar_str(key: str) -> str:
            v = data[key]
            if v.shape != () or v.dtype.kind != "U":
                raise ValueError(f"{where}: {key} must be a string scalar, got {v.dtype} of shape {v.shape}")
            return str(v)

        def scalar_int(key: str) -> int:
            v = data[key]
            if v.shape != () or v.dtype.kind not in "iu":
                raise ValueError(f"{where}: {key} must be an integer scalar, got {v.dtype} of shape {v.shape}")
            return int(v)

        if scalar_str("format") != FORMAT_TAG:
            raise ValueError(f"{where}: format is {str(data['format'])!r}, expected {FORMAT_TAG!r}")
        version = scalar_int("format_version")
        if version != FORMAT_VERSION:
            raise ValueError(
                f"{where} has format version {version}, this hybridfocus reads version {FORMAT_VERSION}; "
                "rebuild the vocabulary with 'hybridfocus vocab train' or use a matching hybridfocus"
            )
        descriptor_type = scalar_str("descriptor_type")
        size = scalar_int("size")
        words = data["words"]
        if words.dtype != np.uint8 or words.ndim != 2:
            raise ValueError(f"{where}: words must be a uint8 array of shape (V, B), got {words.dtype} {words.shape}")
        if words.shape[0] != size:
            raise ValueError(f"{where}: size says {size} words but words has shape {words.shape}")
        inputs = data["training_inputs"]
        if inputs.ndim != 1 or (inputs.size and inputs.dtype.kind != "U"):
            raise ValueError(f"{where}: training_inputs must be a 1-D string array, got {inputs.dtype} {inputs.shape}")
        try:
            meta = json.loads(scalar_str("metadata_json"))
        except json.JSONDecodeError as exc:
            raise ValueError(f"{where}: metadata_json is not valid JSON ({exc})") from None
        if not isinstance(meta, dict):
            raise ValueError(f"{where}: metadata_json must hold a JSON object, got {type(meta).__name__}")
        try:
            return cls(words, descriptor_type, tuple(inputs.tolist()), meta)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{where}: {exc}") from None


def default_vocabulary_path() -> Path:
    """Path of the ORB vocabulary shipped with the package (V = 5000)."""
    return Path(__file__).resolve().parent.parent / "data" / DEFAULT_VOCABULARY_FILE


@lru_cache(maxsize=1)
def load_default_vocabulary() -> Vocabulary:
    """The packaged ORB vocabulary (loaded once, cached; its arrays are read-only).

    See ``docs/words.md`` for the command that rebuilds it.
    """
    path = default_vocabulary_path()
    if not path.is_file():
        raise FileNotFoundError(
            f"the default vocabulary {path} is missing from the installation; reinstall hybridfocus "
            "or pass a vocabulary trained with 'hybridfocus vocab train'"
        )
    return Vocabulary.load(path)


def as_vocabulary(vocabulary: "Vocabulary | str | os.PathLike[str] | None", name: str = "vocabulary") -> Vocabulary:
    """Accept a :class:`Vocabulary`, a path to a vocabulary file, or ``None`` for the default."""
    if vocabulary is None:
        return load_default_vocabulary()
    if isinstance(vocabulary, Vocabulary):
        return vocabulary
    if isinstance(vocabulary, (str, os.PathLike)):
        return Vocabulary.load(vocabulary)
    raise TypeError(
        f"{name} must be a Vocabulary, a path to a vocabulary .npz file or None (default), "
        f"got {type(vocabulary).__name__}"
    )

