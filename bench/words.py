"""Benchmark of the visual-word extractors (prints one JSON line).

Measures, on one core (``cv2.setNumThreads(1)``, ``NUMBA_NUM_THREADS=1``):

- ``combined_ms_per_frame``: the full combined extractor (ORB, 1000 keypoints, packaged
  vocabulary V = 5000, plus hue and intensity words) on a 640 x 480 mosaic of four
  scikit-image photos (astronaut, coffee, chelsea, rocket), median over repeats;
- ``combined_ms_per_photo``: the same on each photo resized to 640 x 480 alone;
- ``orb_ms`` / ``quantize_ms``: the ORB detector and the quantiser alone on the mosaic;
- ``*_min``: the fastest repeat (closest to the uncontended cost on a shared machine);
- ``quantize_speedup_vs_bfmatcher``: ``cv2.BFMatcher(NORM_HAMMING).match`` time divided by
  the quantiser's time on the same descriptors and vocabulary (the results are checked equal).

Usage: ``python bench/words.py [--repeats 50]``. Targets: <= 8 ms per frame, >= 5x.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

os.environ["NUMBA_NUM_THREADS"] = "1"
os.environ.setdefault(
    "NUMBA_CACHE_DIR", os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), ".numba_cache")
)

import cv2  # noqa: E402
import numpy as np  # noqa: E402
import skimage.data  # noqa: E402

from hybridfocus.words import default_extractor  # noqa: E402

PHOTOS = ("astronaut", "coffee", "chelsea", "rocket")


def _photo_bgr(name: str, wh: tuple[int, int]) -> np.ndarray:
    rgb = getattr(skimage.data, name)()
    return cv2.resize(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), wh, interpolation=cv2.INTER_AREA)


def mosaic_640x480() -> np.ndarray:
    """2 x 2 mosaic of four bundled photos, 640 x 480 BGR."""
    tiles = [_photo_bgr(n, (320, 240)) for n in PHOTOS]
    return np.ascontiguousarray(np.vstack([np.hstack(tiles[:2]), np.hstack(tiles[2:])]))


def _times_ms(fn, repeats: int) -> np.ndarray:
    fn()
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return np.asarray(times) * 1e3


def _median_ms(fn, repeats: int) -> float:
    return float(np.median(_times_ms(fn, repeats)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=50)
    args = parser.parse_args()
    cv2.setNumThreads(1)

    extractor = default_extractor(n_keypoints=1000)
    orb = extractor.extractors[0]
    quantizer = orb.vocabulary.quantizer
    frame = mosaic_640x480()

    combined = _times_ms(lambda: extractor.extract(frame, 0), args.repeats)
    per_photo = {
        name: round(_median_ms(lambda img=_photo_bgr(name, (640, 480)): extractor.extract(img, 0), args.repeats), 3)
        for name in PHOTOS
    }
    _, descriptors = orb.detector.detect_and_describe(frame)
    orb_t = _times_ms(lambda: orb.detector.detect_and_describe(frame), args.repeats)
    quantize_t = _times_ms(lambda: quantizer.quantize(descriptors), args.repeats)
    quantize_ms = float(np.median(quantize_t))

    words = orb.vocabulary.words
    matcher = cv2.BFMatcher(cv2.NORM_HAMMING)
    # Interleave the two so that load from other processes hits both alike.
    pairs = []
    for _ in range(max(5, args.repeats // 4)):
        t0 = time.perf_counter()
        quantizer.quantize(descriptors)
        t1 = time.perf_counter()
        matcher.match(descriptors, words)
        t2 = time.perf_counter()
        pairs.append((t1 - t0, t2 - t1))
    q_pair, bf_pair = (np.asarray(x) * 1e3 for x in zip(*pairs))
    bf_ms = float(np.median(bf_pair))
    bf_ids = np.array([m.trainIdx for m in matcher.match(descriptors, words)], np.int32)
    ids, dist = quantizer.quantize(descriptors, return_distance=True)
    bf_dist = np.array([m.distance for m in matcher.match(descriptors, words)])
    # BFMatcher may break distance ties differently; the distances must agree exactly.
    agree = bool(np.array_equal(bf_dist.astype(np.int32), dist))

    out = {
        "bench": "words",
        "image": "640x480 mosaic of skimage " + "/".join(PHOTOS),
        "n_keypoints": orb.detector.n_keypoints,
        "n_descriptors": int(descriptors.shape[0]),
        "vocabulary_size_orb": orb.vocabulary_size,
        "vocabulary_size_total": extractor.vocabulary_size,
        "combined_ms_per_frame": round(float(np.median(combined)), 3),
        "combined_ms_per_frame_min": round(float(combined.min()), 3),
        "combined_ms_per_photo": per_photo,
        "orb_ms": round(float(np.median(orb_t)), 3),
        "orb_ms_min": round(float(orb_t.min()), 3),
        "quantize_ms": round(quantize_ms, 3),
        "quantize_ms_min": round(float(quantize_t.min()), 3),
        "bfmatcher_ms": round(bf_ms, 3),
        "quantize_speedup_vs_bfmatcher": round(float(np.median(bf_pair / q_pair)), 2),
        "same_nearest_distances_as_bfmatcher": agree,
        "same_ids_as_bfmatcher_fraction": round(float(np.mean(bf_ids == ids)), 4),
        "target_ms_per_frame": 8.0,
        "target_speedup": 5.0,
        "threads": 1,
        "opencv": cv2.__version__,
        "machine": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "load_average_1min": round(os.getloadavg()[0], 2) if hasattr(os, "getloadavg") else None,
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
