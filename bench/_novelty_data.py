"""Scene lists of ``bench/novelty.py``: a development split and a held-out split.

Strata
------
``underwater`` (:mod:`hybridfocus.sim.underwater`, ``entry="appear"``)
    Object sizes 24, 48, 96, 200 px, each ``normal`` and ``camo`` (colours matched to the
    seabed), plus ``control`` sequences (the same surveys without an object).
``reef`` (:mod:`hybridfocus.sim.reef`)
    Object sizes 24, 48, 100, 200 px, each ``normal`` and ``camo``, half of the scenes of each
    size with ``entry="enter"`` (swims in across the border) and half with ``entry="appear"``,
    plus ``control`` sequences.
``real`` (``bench/_real.py``)
    ``visp_mbt_cube`` and ``stytra_zebrafish_free`` (fixed camera, something new enters) and the
    control ``idtrackerai_zebrafish_tank``. The real clips are too few to split: the same clips
    are in BOTH splits, so the real numbers are never held out.

Every synthetic sequence is :data:`N_FRAMES` frames long; the object is in view from frame
:data:`ONSET` of its generator on. The development and held-out splits use disjoint scene seeds
(dev 1000-1999, test 2000-2999), so a held-out surface, placement and camera path never took
part in choosing an option.
"""

from __future__ import annotations

from typing import NamedTuple

__all__ = [
    "N_FRAMES",
    "ONSET",
    "FPS",
    "UNDERWATER_SIZES_PX",
    "REEF_SIZES_PX",
    "REAL_NOVEL",
    "REAL_CONTROL",
    "REAL_MAX_FRAMES",
    "REAL_MAX_WIDTH",
    "REAL_CONTROL_FROM",
    "Scene",
    "scenes",
    "quick_scenes",
]

N_FRAMES = 60
ONSET = {"underwater": 20, "reef": 30}
FPS = 10.0
DISTRACTORS = 12.0  # underwater familiar clutter per view
REEF_CLUTTER = 10.0  # reef familiar clutter per view
UNDERWATER_SIZES_PX = (24, 48, 96, 200)
REEF_SIZES_PX = (24, 48, 100, 200)
VARIANTS = ("normal", "camo")

#: real clips with something new, and the control clip (all of them fixed-camera)
REAL_NOVEL = ("visp_mbt_cube", "stytra_zebrafish_free")
REAL_CONTROL = "idtrackerai_zebrafish_tank"
#: frames read per real clip (None: all); the control is limited for time
REAL_MAX_FRAMES = {"visp_mbt_cube": None, "stytra_zebrafish_free": None, "idtrackerai_zebrafish_tank": 250}
REAL_MAX_WIDTH = {"visp_mbt_cube": None, "stytra_zebrafish_free": None, "idtrackerai_zebrafish_tank": 640}
#: the control clip's frames from this one on are scored (past a 1 s warm-up at 28 fps)
REAL_CONTROL_FROM = 30

# base scenes per split: underwater (texture, obj, seed, sizes); every base is rendered at
# two of the sizes, so that each size gets three bases and each base has one control
_UNDERWATER = {
    "dev": (
        ("gravel", "cup", 1001, (24, 96)),
        ("grass", "helmet", 1002, (48, 200)),
        ("brick", "crate", 1003, (24, 96)),
        ("gravel", "coin", 1004, (48, 200)),
        ("grass", "cat", 1005, (24, 96)),
        ("brick", "cup", 1006, (48, 200)),
    ),
    "test": (
        ("grass", "coin", 2001, (24, 96)),
        ("brick", "helmet", 2002, (48, 200)),
        ("gravel", "crate", 2003, (24, 96)),
        ("grass", "cup", 2004, (48, 200)),
        ("brick", "cat", 2005, (24, 96)),
        ("gravel", "helmet", 2006, (48, 200)),
    ),
}
# reef (seabed, obj, seed, path, entry, sizes): each size gets four bases, two of each entry
_REEF = {
    "dev": (
        ("sand", "fish", 1101, "straight", "enter", (24, 100)),
        ("rubble", "bottle", 1102, "curved", "appear", (24, 100)),
        ("seagrass", "starfish", 1103, "lawnmower", "enter", (48, 200)),
        ("coral", "knife", 1104, "varying", "appear", (48, 200)),
        ("mud", "litter", 1105, "straight", "appear", (24, 100)),
        ("sand", "knife", 1106, "curved", "enter", (24, 100)),
        ("rubble", "fish", 1107, "varying", "appear", (48, 200)),
        ("coral", "bottle", 1108, "straight", "enter", (48, 200)),
    ),
    "test": (
        ("coral", "fish", 2101, "curved", "enter", (24, 100)),
        ("sand", "starfish", 2102, "straight", "appear", (24, 100)),
        ("mud", "bottle", 2103, "varying", "enter", (48, 200)),
        ("seagrass", "litter", 2104, "curved", "appear", (48, 200)),
        ("rubble", "knife", 2105, "lawnmower", "appear", (24, 100)),
        ("seagrass", "fish", 2106, "straight", "enter", (24, 100)),
        ("sand", "litter", 2107, "curved", "appear", (48, 200)),
        ("mud", "knife", 2108, "straight", "enter", (48, 200)),
    ),
}


class Scene(NamedTuple):
    """One sequence of the benchmark.

    Attributes
    ----------
    name : str
        Unique, e.g. ``underwater/gravel-cup-1001/48px/camo``.
    generator : str
        ``underwater``, ``reef`` or ``real``.
    variant : str
        ``normal``, ``camo``, ``control`` (synthetic) or ``real`` / ``control`` (real clips).
    size_px : int or None
        Object size (synthetic).
    entry : str or None
        How the object enters (synthetic).
    kwargs : dict
        Arguments of the generator (``make_survey`` / ``make_reef_survey``), or for real clips
        ``{"clip", "max_frames", "max_width"}``.
    """

    name: str
    generator: str
    variant: str
    size_px: int | None
    entry: str | None
    kwargs: dict

    @property
    def fixed_camera(self) -> bool:
        return self.generator == "real"


def _underwater(base, size: int | None, variant: str) -> Scene:
    texture, obj, seed, _ = base
    kw = dict(texture=texture, obj=obj, seed=seed, camouflage=variant == "camo", with_object=variant != "control",
              n_frames=N_FRAMES, onset=ONSET["underwater"], fps=FPS, distractors=DISTRACTORS, entry="appear")
    if size is not None:
        kw["object_size_px"] = int(size)
    tag = f"{texture}-{obj}-{seed}"
    name = f"underwater/{tag}/{size}px/{variant}" if size is not None else f"underwater/{tag}/{variant}"
    return Scene(name, "underwater", variant, size, "appear" if variant != "control" else None, kw)


def _reef(base, size: int | None, variant: str) -> Scene:
    seabed, obj, seed, path, entry, _ = base
    kw = dict(image_wh=(640, 480), n_frames=N_FRAMES, onset=ONSET["reef"], fps=FPS, seabed=seabed, obj=obj,
              with_object=variant != "control", camouflage=variant == "camo", entry=entry, path=path, seed=seed,
              clutter=REEF_CLUTTER)
    if size is not None:
        kw["object_size_px"] = int(size)
    tag = f"{seabed}-{obj}-{path}-{seed}"
    if size is not None:
        name = f"reef/{tag}/{entry}/{size}px/{variant}"
    else:
        name = f"reef/{tag}/{variant}"
    return Scene(name, "reef", variant, size, entry if variant != "control" else None, kw)


def _real(max_frames_cap: int | None = None) -> list[Scene]:
    out = []
    for clip in (*REAL_NOVEL, REAL_CONTROL):
        mf = REAL_MAX_FRAMES[clip]
        if max_frames_cap is not None:
            mf = max_frames_cap if mf is None else min(mf, max_frames_cap)
        variant = "control" if clip == REAL_CONTROL else "real"
        out.append(Scene(f"real/{clip}", "real", variant, None, None,
                         {"clip": clip, "max_frames": mf, "max_width": REAL_MAX_WIDTH[clip]}))
    return out


def scenes(split: str, generators: tuple[str, ...] = ("underwater", "reef", "real")) -> list[Scene]:
    """All sequences of ``split`` (``"dev"`` or ``"test"``), controls included."""
    if split not in ("dev", "test"):
        raise ValueError(f"split must be 'dev' or 'test', got {split!r}")
    out: list[Scene] = []
    if "underwater" in generators:
        for base in _UNDERWATER[split]:
            for size in base[3]:
                for v in VARIANTS:
                    out.append(_underwater(base, size, v))
            out.append(_underwater(base, None, "control"))
    if "reef" in generators:
        for base in _REEF[split]:
            for size in base[5]:
                for v in VARIANTS:
                    out.append(_reef(base, size, v))
            out.append(_reef(base, None, "control"))
    if "real" in generators:
        out.extend(_real())
    return out


def quick_scenes(split: str, generators: tuple[str, ...] = ("underwater", "reef", "real")) -> list[Scene]:
    """A smoke-test subset: one base per synthetic generator at one size, and short real clips."""
    out: list[Scene] = []
    if "underwater" in generators:
        base = _UNDERWATER[split][1]
        out += [_underwater(base, 48, "normal"), _underwater(base, 48, "camo"), _underwater(base, None, "control")]
    if "reef" in generators:
        base = _REEF[split][0]
        out += [_reef(base, 100, "normal"), _reef(base, 100, "camo"), _reef(base, None, "control")]
    if "real" in generators:
        out += _real(max_frames_cap=80)
    return out


def split_seeds(split: str) -> dict[str, list[int]]:
    """Scene seeds of a split per synthetic generator (for the report)."""
    return {"underwater": [b[2] for b in _UNDERWATER[split]], "reef": [b[2] for b in _REEF[split]]}
