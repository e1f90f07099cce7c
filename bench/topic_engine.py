#!/usr/bin/env python
"""Benchmark: hybridfocus SpatioTemporalTopicModel vs PyPI ``rostpy`` (modern ROST C++ core).

Both engines get the identical corpus (cells (t, x, y) of words), the same K, alpha, beta and
g_sigma, one thread each, in this one process. Ours runs both schedules on its own copy of the
corpus: ``refine(n_sweeps=S)`` and ROST's realtime schedule ``refine(n_samples=S * words)`` (the
same number of word resamples). rostpy exposes one refinement call to Python,
``parallel_refine(r, threads)`` (one sweep over every cell; ``ROST_txy.refine`` takes a C++
``Cell`` that Python cannot build), so its baseline for both schedules is S sweeps: the same
number of word resamples. Reports word resamples per second for both, their ratio per corpus x K x
schedule, and the training perplexity of both models computed by one formula from their counts:

    exp(-(1/N) sum_i log sum_k phi_kw theta_ck),
    phi_kw = (n_kw + beta) / (n_k + beta V), theta_ck = (n_ck + alpha) / (N_c + K alpha),

pooled over ``--repeats`` corpus seeds (both samplers have run-to-run variance). The perplexity
criterion (at most 5% above rostpy's) applies to the sweeps rows, where both engines run the same
schedule; the realtime rows start from random labels too and put half of their picks on the
newest frame, so the older frames are less refined after the same number of resamples and the
training perplexity of the whole corpus comes out higher (reported, not a criterion). Then a streaming
figure (300 cells x ~25 words per new frame, 60 000 word resamples per frame with ROST's realtime
schedule). Prints one JSON line (stdout) and the table (stderr).

Sampling rates use process CPU time (``time.process_time``), so that other load on the machine
does not skew the ratio; both engines are single-threaded CPU-bound loops, where CPU time and
wall time agree on a quiet machine. The streaming figure is wall time.

Corpora (frames of ROWS x COLS cells, a world of 4x4-cell patches with one dominant topic each
that drifts across the frames like a camera, 15% of a cell's words from one other topic):
``planted`` (12 topics owning disjoint blocks of V/12 words, Zipf-distributed within a block),
``planted20x400`` (20 topics on random 400-word supports, which overlap; uniform within),
``planted50`` (50 topics on random 200-word supports; uniform within) and ``uniform`` (random
words, no structure).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # numpy's BLAS threads must not spin beside the timed loops

import numpy as np  # noqa: E402

from hybridfocus.topics import SpatioTemporalTopicModel  # noqa: E402
from hybridfocus.types import WordObservations  # noqa: E402

COLS, ROWS, CELL = 20, 15, 32


CORPORA = ("planted", "planted20x400", "planted50", "uniform")
#: (topics, words per topic support) of the corpora with random overlapping supports
_SUPPORTED = {"planted20x400": (20, 400), "planted50": (50, 200)}


def make_corpus(kind: str, n_frames: int, words_per_cell: int, V: int, seed: int) -> list[list[np.ndarray]]:
    """Frames of cells (row-major, ROWS x COLS) of word ids (see the module docstring)."""
    rng = np.random.default_rng(seed)
    frames = []
    if kind == "uniform":
        for _ in range(n_frames):
            frames.append([rng.integers(0, V, words_per_cell) for _ in range(ROWS * COLS)])
        return frames
    if kind == "planted":
        n_true = 12
        vocab = rng.permutation(V)
        own = np.array_split(vocab, n_true)  # each planted topic owns a block of words

        def draw(k: int) -> int:
            return own[k][min(int(rng.zipf(1.6)) - 1, own[k].size - 1)]
    elif kind in _SUPPORTED:
        n_true, support = _SUPPORTED[kind]
        own = np.stack([rng.choice(V, support, replace=False) for _ in range(n_true)])

        def draw(k: int) -> int:
            return own[k, rng.integers(support)]
    else:
        raise ValueError(f"corpus must be one of {CORPORA}, got {kind!r}")
    world = rng.integers(0, n_true, size=(64, 64))
    for t in range(n_frames):
        ox, oy = t // 2, t // 3
        cells = []
        for r in range(ROWS):
            for c in range(COLS):
                main = world[(r + oy) // 4 % 64, (c + ox) // 4 % 64]
                n_minor = rng.binomial(words_per_cell, 0.15)
                minor = rng.integers(0, n_true)
                topics = np.r_[np.full(words_per_cell - n_minor, main), np.full(n_minor, minor)]
                cells.append(np.array([draw(k) for k in topics]))
        frames.append(cells)
    return frames


def to_observations(cells: list[np.ndarray], t: int, V: int) -> WordObservations:
    ids, xy = [], []
    for i, w in enumerate(cells):
        r, c = divmod(i, COLS)
        ids.append(w)
        xy.append(np.tile([[c * CELL + 16.0, r * CELL + 16.0]], (w.size, 1)))
    return WordObservations(np.concatenate(ids), np.concatenate(xy), t, V, (COLS * CELL, ROWS * CELL))


def perplexity(nkw: np.ndarray, cells: list[tuple[np.ndarray, np.ndarray]], alpha: float, beta: float) -> float:
    """The one formula applied to both models: nkw (K, V) counts, cells of (words, topic labels)."""
    K, V = nkw.shape
    phi = (nkw + beta) / (nkw.sum(axis=1, keepdims=True) + beta * V)
    total, n = 0.0, 0
    for words, z in cells:
        if words.size == 0:
            continue
        theta = (np.bincount(z, minlength=K) + alpha) / (z.size + K * alpha)
        total += np.log(theta @ phi[:, words]).sum()
        n += words.size
    return float(np.exp(-total / n))


def run_rost(frames, V, K, alpha, beta, g_sigma, sweeps, rostpy):
    r = rostpy.ROST_txy(V, K, alpha, beta, 0.0)
    r.g_sigma = g_sigma
    poses = []
    for t, cells in enumerate(frames):
        for i, w in enumerate(cells):
            rr, c = divmod(i, COLS)
            pose = [t, c, rr]
            r.add_observation(pose, w.tolist())
            poses.append((pose, w))
    n_words = sum(w.size for _, w in poses)
    t0 = time.process_time()
    for _ in range(sweeps):
        rostpy.parallel_refine(r, 1)
    dt = time.process_time() - t0
    nkw = np.array(r.get_topic_model(), dtype=np.float64)  # (K, V)
    if nkw.shape != (K, V):
        raise RuntimeError(f"rostpy topic model has shape {nkw.shape}, expected ({K}, {V})")
    cells = [(w, np.array(r.get_topics_for_pose(p), dtype=np.int64)) for p, w in poses]
    return n_words * sweeps / dt, perplexity(nkw, cells, alpha, beta)


def run_ours(frames, V, K, alpha, beta, g_sigma, sweeps, seed, schedule="sweeps"):
    """Our rate (words/s) and training perplexity after ``sweeps`` sweeps or as many realtime resamples."""
    m = SpatioTemporalTopicModel(V, K, alpha=alpha, beta=beta, g_sigma=g_sigma, refine_window=len(frames),
                                 random_state=seed)
    for t, cells in enumerate(frames):
        m.partial_fit(to_observations(cells, t, V))
    n_words = sum(w.size for f in frames for w in f)
    t0 = time.process_time()
    done = m.refine(n_sweeps=sweeps) if schedule == "sweeps" else m.refine(n_samples=sweeps * n_words)
    dt = time.process_time() - t0
    cells = []
    for s in m._window_slots():
        start = m._cell_start[s]
        for c in range(start.size - 1):
            a, b = start[c], start[c + 1]
            cells.append((m._words_w[s, a:b].astype(np.int64), m._words_z[s, a:b].astype(np.int64)))
    return done / dt, perplexity(m.topic_word_counts_, cells, alpha, beta)


def streaming(V, K, n_frames, seed):
    frames = make_corpus("planted", n_frames, 25, V, seed + 1)
    m = SpatioTemporalTopicModel(V, K, refine_window=30, random_state=seed)
    times = []
    for t, cells in enumerate(frames):
        obs = to_observations(cells, t, V)
        t0 = time.perf_counter()
        m.partial_fit(obs)
        m.refine(n_samples=60_000)
        times.append(time.perf_counter() - t0)
    ms = np.array(times[5:]) * 1e3
    return {"ms_per_frame_median": float(np.median(ms)), "ms_per_frame_p90": float(np.percentile(ms, 90)),
            "words_per_frame": int(sum(w.size for w in frames[0])), "resamples_per_frame": 60_000,
            "target_ms": 6.0}


SCHEDULES = ("sweeps", "realtime")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[1])
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--words-per-cell", type=int, default=8)
    ap.add_argument("--vocab", type=int, default=5436)
    ap.add_argument("--topics", type=int, nargs="+", default=[32, 100])
    ap.add_argument("--sweeps", type=int, default=20)
    ap.add_argument("--corpus", nargs="+", default=list(CORPORA), choices=CORPORA)
    ap.add_argument("--schedule", nargs="+", default=list(SCHEDULES), choices=SCHEDULES)
    ap.add_argument("--seed", type=int, default=0)
    # one run's training perplexity varies by about 4% (sd) between seeds, for both engines alike:
    # with 3 seeds the pooled excess still moved by about 2%, too much for a 5% criterion
    ap.add_argument("--repeats", type=int, default=10, help="corpora (seeds) per setting; rates and perplexities pooled")
    ap.add_argument("--stream-frames", type=int, default=60)
    args = ap.parse_args(argv)
    try:
        import rostpy
    except ImportError:
        print(json.dumps({"error": "rostpy is not installed: pip install rostpy (the bench extra)"}))
        return 2
    alpha, beta, g_sigma = 0.1, 1.0, 0.5
    V = args.vocab
    # compile the kernels outside the timed region
    warm = make_corpus("uniform", 2, 2, V, 99)
    for schedule in SCHEDULES:
        run_ours(warm, V, 4, alpha, beta, g_sigma, 1, 0, schedule)
    results = []
    for corpus in args.corpus:
        corpora = [make_corpus(corpus, args.frames, args.words_per_cell, V, args.seed + rep) for rep in range(args.repeats)]
        n_words = sum(w.size for f in corpora[0] for w in f)
        for K in args.topics:
            rost_t, rost_ppx = 0.0, []
            ours = {s: ([], []) for s in args.schedule}  # seconds, perplexities
            total = 0
            for rep, frames in enumerate(corpora):
                n = sum(w.size for f in frames for w in f) * args.sweeps
                total += n
                rate, ppx = run_rost(frames, V, K, alpha, beta, g_sigma, args.sweeps, rostpy)
                rost_t += n / rate
                rost_ppx.append(ppx)
                for schedule in args.schedule:
                    rate, ppx = run_ours(frames, V, K, alpha, beta, g_sigma, args.sweeps, args.seed + rep, schedule)
                    ours[schedule][0].append(n / rate)
                    ours[schedule][1].append(ppx)
            rost_rate = total / rost_t
            for schedule in args.schedule:
                secs, ppx = ours[schedule]
                our_rate = total / sum(secs)
                results.append({
                    "corpus": corpus, "K": K, "schedule": schedule, "sweeps": args.sweeps, "repeats": args.repeats,
                    "words": int(n_words),
                    "rost_words_per_s": round(rost_rate), "ours_words_per_s": round(our_rate),
                    "ratio": round(our_rate / rost_rate, 2),
                    "rost_perplexity": round(float(np.mean(rost_ppx)), 2),
                    "ours_perplexity": round(float(np.mean(ppx)), 2),
                    "perplexity_excess": round(float(np.mean(ppx) / np.mean(rost_ppx)) - 1.0, 4),
                })
            print_rows(results[-len(args.schedule):])
    out = {"bench": "topic_engine", "V": V, "alpha": alpha, "beta": beta, "g_sigma": g_sigma,
           "frames": args.frames, "cells_per_frame": ROWS * COLS, "threads": 1,
           "rost_schedule": "parallel_refine(r, 1) per sweep, for both of our schedules", "results": results,
           "streaming_K32": streaming(V, 32, args.stream_frames, args.seed) if args.stream_frames else None,
           "targets": {"ratio_min": 8.0, "ratio_min_uniform": 6.0, "perplexity_excess_max_sweeps": 0.05,
                       "stream_ms_max": 6.0}}
    print(json.dumps(out))
    return 0


def print_rows(rows: list[dict]) -> None:
    """The table, one line per corpus x K x schedule, on stderr (stdout holds the JSON line)."""
    for r in rows:
        print(f"{r['corpus']:>14} K={r['K']:<4} {r['schedule']:>8}  rostpy {r['rost_words_per_s'] / 1e6:6.2f} M/s  "
              f"ours {r['ours_words_per_s'] / 1e6:6.2f} M/s  ratio {r['ratio']:5.2f}  "
              f"perplexity {r['rost_perplexity']:.1f} / {r['ours_perplexity']:.1f} "
              f"({100 * r['perplexity_excess']:+.1f}%)", file=sys.stderr, flush=True)


if __name__ == "__main__":
    sys.exit(main())
