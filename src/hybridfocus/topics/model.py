"""Online spatiotemporal topic model with ROST semantics (L1).

Words are binned into spatiotemporal cells (t // cell_time, x // cell_px, y // cell_px); a
cell's topic mixture is pooled over its neighbours; topic labels are refined by exact
collapsed Gibbs sampling (numba kernels in :mod:`._kernels`) in a time budget between frames.
Only the most recent ``refine_window`` frames keep their labels and cell counts; older words
stay in the global topic-word counts as long-term memory, so memory stays bounded.
"""

from __future__ import annotations

import math
import time
from typing import Any, Callable

import numpy as np

from .._rng import check_random_state, make_xorshift_state
from .._validation import check_in, check_int, check_nonneg, check_positive
from ..types import PerplexityMap, WordObservations
from . import _gibbs
from . import _kernels as K_
from . import _novelty
from ._novelty import place_novelty, scene_words

__all__ = ["SpatioTemporalTopicModel", "NotFittedError", "NEIGHBOURHOODS", "MAP_KINDS", "MEMORY_WEIGHTINGS"]

NEIGHBOURHOODS = ("cross", "box")
#: kinds of :meth:`SpatioTemporalTopicModel.perplexity_map`
MAP_KINDS = ("topic", "local", "cell", "word", "predictive", "surprise", "predictive_z")
#: how the earlier frames of the refine window are weighted in a place's memory
MEMORY_WEIGHTINGS = ("age", "uniform")


class NotFittedError(RuntimeError):
    """Raised when a model is queried before any frame was added with ``partial_fit``."""


def neighbourhood_offsets(kind: str, radius_txy: tuple[int, int, int]) -> np.ndarray:
    """Neighbour offsets (dt, dx, dy), int64 (n, 3), excluding the cell itself.

    ``cross``: ROST's axis-aligned neighbours within the radius along each axis (6 at radius 1);
    ``box``: every offset in the (2G+1)^3 box (26 at radius 1).
    """
    gt, gx, gy = radius_txy
    offs = []
    for dt in range(-gt, gt + 1):
        for dx in range(-gx, gx + 1):
            for dy in range(-gy, gy + 1):
                if dt == dx == dy == 0:
                    continue
                if kind == "cross" and sum(v != 0 for v in (dt, dx, dy)) != 1:
                    continue
                offs.append((dt, dx, dy))
    return np.array(offs, dtype=np.int64).reshape(-1, 3)


class SpatioTemporalTopicModel:
    """ROST-style online spatiotemporal LDA refined by collapsed Gibbs sampling.

    Parameters
    ----------
    vocabulary_size : int
        Size V of the word-id space (must equal ``WordObservations.vocabulary_size``).
    n_topics : int
        Maximum number of topics K.
    alpha, beta : float
        Dirichlet priors of the cell-topic and topic-word distributions.
    cell_size_px : int
        Spatial cell edge in pixels (cells are ``x // cell_size_px``, ``y // cell_size_px``).
    cell_time : int
        Frames per temporal cell.
    neighbourhood : {"cross", "box"}
        ``cross``: ROST's axis-aligned neighbours; ``box``: the full (2G+1)^3 box.
    neighbourhood_radius : tuple of int
        Radius G = (t, x, y) in cells, default (1, 1, 1).
    g_sigma : float
        Weight of neighbour counts in the pooled mixture (own cell weight 1).
    gamma : float
        Topic growth rate; 0 disables growth (all K topics live from the start).
    refine_window : int
        Frames whose cells stay refinable (and the place memory of the novelty kinds).
    memory_weighting : {"age", "uniform"}
        Weight of an earlier frame in a place's memory (``predictive``/``surprise`` kinds):
        its age in frames (older frames count more, so something that arrived recently stays
        new for longer) or 1.
    memory_lag : int
        Frames younger than this (relative to the described frame) are left out of a place's
        memory (>= 1): something that arrived less than ``memory_lag`` frames ago is compared
        with what the place showed before it came. At ``refine_window`` or more the memory is
        empty and places are judged by the topic weights alone.
    place_ring_weight : float
        Weight of the 8 cells around a place in its memory (the centre cell weighs 1).
    place_prior_words : float
        Pseudo-count of the global topic weights in a place's topic memory (> 0).
    place_word_prior : float
        Weight, in words, of the topic mixture against a place's own word counts in the
        ``predictive`` kind (> 0; large values leave only the topics).
    place_scene_prior : float
        Weight, in words, of the word frequencies of the whole memory in a place's
        ``predictive`` memory (>= 0): what a place that just came into view is judged against.
    random_state : None, int or numpy.random.Generator
        Seed; a fixed seed gives identical serial runs.
    """

    def __init__(
        self,
        vocabulary_size: int,
        n_topics: int = 32,
        alpha: float = 0.1,
        beta: float = 1.0,
        cell_size_px: int = 32,
        cell_time: int = 1,
        neighbourhood: str = "cross",
        neighbourhood_radius: tuple[int, int, int] = (1, 1, 1),
        g_sigma: float = 0.5,
        gamma: float = 0.0,
        refine_window: int = 30,
        memory_weighting: str = "age",
        memory_lag: int = 1,
        place_ring_weight: float = 0.5,
        place_prior_words: float = 8.0,
        place_word_prior: float = 8.0,
        place_scene_prior: float = 8.0,
        random_state: Any = None,
    ) -> None:
        self.vocabulary_size = vocabulary_size
        self.n_topics = n_topics
        self.alpha = alpha
        self.beta = beta
        self.cell_size_px = cell_size_px
        self.cell_time = cell_time
        self.neighbourhood = neighbourhood
        self.neighbourhood_radius = neighbourhood_radius
        self.g_sigma = g_sigma
        self.gamma = gamma
        self.refine_window = refine_window
        self.memory_weighting = memory_weighting
        self.memory_lag = memory_lag
        self.place_ring_weight = place_ring_weight
        self.place_prior_words = place_prior_words
        self.place_word_prior = place_word_prior
        self.place_scene_prior = place_scene_prior
        self.random_state = random_state

    # ------------------------------------------------------------------ parameters
    def get_params(self) -> dict[str, Any]:
        """Constructor parameters (scikit-learn contract)."""
        return {
            name: getattr(self, name)
            for name in (
                "vocabulary_size", "n_topics", "alpha", "beta", "cell_size_px", "cell_time", "neighbourhood",
                "neighbourhood_radius", "g_sigma", "gamma", "refine_window", "memory_weighting", "memory_lag", "place_ring_weight",
                "place_prior_words", "place_word_prior", "place_scene_prior", "random_state",
            )
        }

    def _validate_params(self) -> None:
        check_int("vocabulary_size", self.vocabulary_size, minimum=1)
        check_int("n_topics", self.n_topics, minimum=1, maximum=32767)
        check_positive("alpha", self.alpha)
        check_positive("beta", self.beta)
        check_int("cell_size_px", self.cell_size_px, minimum=1)
        check_int("cell_time", self.cell_time, minimum=1)
        check_in("neighbourhood", self.neighbourhood, NEIGHBOURHOODS)
        r = tuple(self.neighbourhood_radius)
        if len(r) != 3:
            raise ValueError(f"neighbourhood_radius must be (t, x, y), got {self.neighbourhood_radius!r}")
        for name, v in zip(("t", "x", "y"), r):
            check_int(f"neighbourhood_radius[{name}]", v, minimum=0)
        check_nonneg("g_sigma", self.g_sigma)
        check_nonneg("gamma", self.gamma)
        check_int("refine_window", self.refine_window, minimum=1)
        check_in("memory_weighting", self.memory_weighting, MEMORY_WEIGHTINGS)
        check_int("memory_lag", self.memory_lag, minimum=1)
        check_nonneg("place_ring_weight", self.place_ring_weight)
        check_positive("place_prior_words", self.place_prior_words)
        check_positive("place_word_prior", self.place_word_prior)
        check_nonneg("place_scene_prior", self.place_scene_prior)

    # ------------------------------------------------------------------ state
    def _init_state(self, words: WordObservations) -> None:
        self._validate_params()
        V, K = int(self.vocabulary_size), int(self.n_topics)
        w, h = words.image_wh
        cs = int(self.cell_size_px)
        self.image_wh_ = (w, h)
        self.grid_shape_ = (math.ceil(h / cs), math.ceil(w / cs))
        n_cells = self.grid_shape_[0] * self.grid_shape_[1]
        S = math.ceil(int(self.refine_window) / int(self.cell_time))
        self._n_slots = S
        self._beta_v = float(self.beta) * V
        kp = K_.padded_topics(K)
        self._nwk = np.zeros((V, kp), dtype=np.int32)
        self.nk_ = np.zeros(K, dtype=np.float64)
        self._cap = 64
        self._words_w = np.zeros((S, self._cap), dtype=np.int32)
        self._words_z = np.zeros((S, self._cap), dtype=np.int32)
        self._words_cell = np.zeros((S, self._cap), dtype=np.int32)
        self._cell_start = np.zeros((S, n_cells + 1), dtype=np.int32)
        self._slot_n = np.zeros(S, dtype=np.int64)
        self._slot_time = np.full(S, -1, dtype=np.int64)
        self._hist = np.zeros((S * n_cells + 1, kp), dtype=np.float32)
        self._nonempty = np.zeros((S, n_cells), dtype=np.int32)
        self._n_nonempty = np.zeros(S, dtype=np.int32)
        self._slot_stamp_ns = np.zeros(S, dtype=np.int64)
        self._slot_origin_px = np.zeros((S, 2), dtype=np.float64)
        self._slot_excluded = np.zeros((S, n_cells), dtype=np.uint8)
        self._active_k = np.array([K if self.gamma == 0 else 1], dtype=np.int64)
        self._offsets = neighbourhood_offsets(self.neighbourhood, tuple(int(v) for v in self.neighbourhood_radius))
        self._rng = make_xorshift_state(check_random_state(self.random_state))
        self._scratch = _gibbs.new_scratch(K, len(self._offsets), S)
        self.n_frames_ = 0
        self.n_words_seen_ = 0
        self.n_resampled_ = 0

    def _check_fitted(self) -> None:
        if not hasattr(self, "_nwk"):
            raise NotFittedError(
                "this SpatioTemporalTopicModel has no frames yet; call partial_fit(words) first"
            )

    def _grow(self, need: int) -> None:
        cap = self._cap
        while cap < need:
            cap *= 2
        if cap == self._cap:
            return
        S = self._n_slots
        for name in ("_words_w", "_words_z", "_words_cell"):
            old = getattr(self, name)
            new = np.zeros((S, cap), dtype=old.dtype)
            new[:, : self._cap] = old
            setattr(self, name, new)
        self._cap = cap

    def _clear_slot(self, s: int) -> None:
        """Drop a slot's labels and cell counts; its words stay in the global counts."""
        self._cell_start[s] = 0
        nc = self._cell_start.shape[1] - 1
        self._hist[s * nc : (s + 1) * nc] = 0.0
        self._slot_n[s] = 0
        self._n_nonempty[s] = 0
        self._slot_time[s] = -1
        if hasattr(self, "_slot_excluded"):
            self._slot_excluded[s] = 0

    # ------------------------------------------------------------------ learning
    def partial_fit(self, words: WordObservations, origin_px: Any = None) -> "SpatioTemporalTopicModel":
        """Add one frame of words; new words get random topics and are counted at once.

        Parameters
        ----------
        words : WordObservations
            The frame's words; ``vocabulary_size`` and ``image_wh`` must match the model.
        origin_px : (float, float), optional
            Where the frame's top-left pixel lies in a common image frame of the stream (the
            accumulated ego-motion: a scene point at ``p`` in this frame is at ``p + origin``
            in the common frame). It registers the frames for the place-novelty kinds; default
            (0, 0), a fixed camera.

        Returns
        -------
        self
        """
        if not isinstance(words, WordObservations):
            raise TypeError(f"words must be a WordObservations, got {type(words).__name__}")
        if not hasattr(self, "_nwk"):
            self._validate_params()
            if words.vocabulary_size != self.vocabulary_size:
                raise ValueError(
                    f"words.vocabulary_size must equal the model's vocabulary_size={self.vocabulary_size}, "
                    f"got {words.vocabulary_size}; build the model with the extractor's vocabulary_size"
                )
            self._init_state(words)
        if words.vocabulary_size != self.vocabulary_size:
            raise ValueError(
                f"words.vocabulary_size must equal the model's vocabulary_size={self.vocabulary_size}, "
                f"got {words.vocabulary_size}"
            )
        if words.image_wh != self.image_wh_:
            raise ValueError(
                f"words.image_wh must stay {self.image_wh_} (the first frame's size), got {words.image_wh}; "
                "resize frames to one size or start a new model"
            )
        if origin_px is None:
            origin = np.zeros(2)
        else:
            origin = np.asarray(origin_px, dtype=np.float64).reshape(-1)
            if origin.shape != (2,) or not np.all(np.isfinite(origin)):
                raise ValueError(f"origin_px must be two finite numbers (x, y) in pixels, got {origin_px!r}")
        t = self.n_frames_ // int(self.cell_time)
        s = t % self._n_slots
        if self._slot_time[s] != t:
            self._clear_slot(s)
            self._slot_time[s] = t
            self._slot_stamp_ns[s] = words.stamp_ns
            self._slot_origin_px[s] = origin
        n_new = len(words)
        if n_new:
            rows, cols = self.grid_shape_
            cs = int(self.cell_size_px)
            cx = np.minimum((words.xy_px[:, 0] // cs).astype(np.int32), cols - 1)
            cy = np.minimum((words.xy_px[:, 1] // cs).astype(np.int32), rows - 1)
            cell = cy * cols + cx
            n_old = int(self._slot_n[s])
            self._grow(n_old + n_new)
            self._words_w[s, n_old : n_old + n_new] = words.word_ids
            self._words_cell[s, n_old : n_old + n_new] = cell
            K_.add_words(s, self._words_w, self._words_z, self._words_cell, n_old, n_old + n_new, rows * cols,
                         self._hist, self._nwk, self.nk_, self._active_k, self._rng)
            n = n_old + n_new
            order = np.argsort(self._words_cell[s, :n], kind="stable")
            for name in ("_words_w", "_words_z", "_words_cell"):
                arr = getattr(self, name)
                arr[s, :n] = arr[s, :n][order]
            per_cell = np.bincount(self._words_cell[s, :n], minlength=rows * cols)
            self._cell_start[s, 0] = 0
            np.cumsum(per_cell, out=self._cell_start[s, 1:])
            ne = np.flatnonzero(per_cell).astype(np.int32)
            self._nonempty[s, : ne.size] = ne
            self._n_nonempty[s] = ne.size
            self._slot_n[s] = n
        self.n_frames_ += 1
        self.n_words_seen_ += n_new
        return self

    def _gibbs_state(self) -> _gibbs.GibbsState:
        """The samplers' view of the model (its arrays, updated in place)."""
        rows, cols = self.grid_shape_
        return _gibbs.GibbsState(
            self._words_w, self._words_z, self._cell_start, self._slot_time, self._nonempty, self._n_nonempty,
            self._hist, self._nwk, self.nk_, self._active_k, self._offsets, self._rng, *self._scratch,
            alpha=float(self.alpha), beta=float(self.beta), beta_v=float(self._beta_v), g_sigma=float(self.g_sigma),
            new_topic_weight=float(self.alpha) * float(self.gamma) / int(self.vocabulary_size),
            n_rows=int(rows), n_cols=int(cols),
        )

    def _window_slots(self) -> np.ndarray:
        """Slots of the refine window in time order (oldest first)."""
        valid = np.flatnonzero(self._slot_time >= 0)
        return valid[np.argsort(self._slot_time[valid])].astype(np.int64)

    def refine(
        self,
        n_sweeps: int | None = None,
        n_samples: int | None = None,
        time_budget_s: float | None = None,
        clock: Callable[[], float] = time.perf_counter,
    ) -> int:
        """Refine topic labels by collapsed Gibbs sampling.

        Exactly one of the arguments selects the amount of work:

        - ``n_sweeps=s``: every word in the refine window is resampled ``s`` times
          (systematic, the benchmark's unit);
        - ``n_samples=n``: at least ``n`` word resamples with ROST's realtime schedule;
        - ``time_budget_s=b``: the realtime schedule until ``b`` seconds have passed.

        Returns
        -------
        int
            Number of word resamples done.
        """
        self._check_fitted()
        given = [v is not None for v in (n_sweeps, n_samples, time_budget_s)]
        if sum(given) != 1:
            raise ValueError(
                "refine needs exactly one of n_sweeps, n_samples, time_budget_s; "
                f"got n_sweeps={n_sweeps}, n_samples={n_samples}, time_budget_s={time_budget_s}"
            )
        slots = self._window_slots()
        state = self._gibbs_state()
        if n_sweeps is not None:
            n = check_int("n_sweeps", n_sweeps, minimum=0)
            done = int(_gibbs.refine_sweeps(state, slots, n)) if n else 0
        elif n_samples is not None:
            n = check_int("n_samples", n_samples, minimum=0)
            done = int(_gibbs.refine_realtime(state, slots, n)) if n else 0
        else:
            budget = check_nonneg("time_budget_s", time_budget_s)
            done = 0
            chunk = 2000
            t0 = clock()
            while True:
                left = budget - (clock() - t0)
                if left <= 0:
                    break
                c0 = time.perf_counter()
                got = int(_gibbs.refine_realtime(state, slots, chunk))
                done += got
                if got == 0:
                    break
                dt = time.perf_counter() - c0
                # size the next chunk to about a quarter of the remaining budget
                rate = got / max(dt, 1e-7)
                chunk = int(max(64, min(rate * max(left - dt, 0.0) * 0.25, 10_000_000)))
        self.n_resampled_ += done
        return done

    # ------------------------------------------------------------------ queries
    def _slot_of_frame(self, frame: int) -> int:
        self._check_fitted()
        f = check_int("frame", frame)
        if f < 0:
            f += self.n_frames_
        if not 0 <= f < self.n_frames_:
            raise IndexError(f"frame must index the {self.n_frames_} frames added so far, got {frame}")
        t = f // int(self.cell_time)
        s = t % self._n_slots
        if self._slot_time[s] != t:
            raise IndexError(
                f"frame {frame} is older than the refine window ({self.refine_window} frames); "
                "only recent frames keep cell statistics"
            )
        return s

    def _slot_perplexities(self, s: int, with_words: bool = True) -> tuple[np.ndarray, ...]:
        n_cells = self._cell_start.shape[1] - 1
        outs = tuple(np.empty(n_cells) for _ in range(4))
        word_logp = np.zeros(self._cap)
        rows, cols = self.grid_shape_
        K_.slot_perplexities(s, self._words_w, self._words_z, self._cell_start, self._slot_time, self._nwk,
                             self.nk_, self._offsets, float(self.g_sigma), float(self.alpha), float(self.beta),
                             self._beta_v, rows, cols, with_words, *outs, word_logp)
        return outs + (word_logp[: self._slot_n[s]],)

    def perplexity_map(self, frame: int = -1, kind: str = "topic") -> PerplexityMap:
        """Perplexity of every cell of a frame.

        Parameters
        ----------
        frame : int
            Index of a frame added so far (negative counts from the newest).
        kind : {"topic", "local", "cell", "word", "predictive", "surprise", "predictive_z"}
            ``topic``: exp(-(1/N_c) sum_i log p(z_i)) under the global topic weights (ROST's
            topic perplexity, the seed thesis's score); ``local``: word perplexity under
            the neighbourhood mixture; ``cell``: under the cell's own mixture; ``word``: under
            the global topic weights (Sunshine's scene surprise); ``predictive``: under the
            mixture the same place had in the earlier frames of the window (registered by the
            frames' ``origin_px``; novelty in time at a place); ``surprise``: the Bayesian
            surprise KL(cell mixture || the place's earlier mixture), nats;
            ``predictive_z``: the predictive code length as a z-score against its value
            when the words are drawn from the place's distribution (the default score). See
            :mod:`hybridfocus.topics._novelty`.

        Returns
        -------
        PerplexityMap
            values float32 (rows, cols), NaN for cells without words.
        """
        check_in("kind", kind, MAP_KINDS)
        s = self._slot_of_frame(frame)
        if kind in ("predictive", "surprise", "predictive_z"):
            vals = self._place_novelty(s)[{"predictive": 0, "surprise": 1, "predictive_z": 3}[kind]]
        else:
            topic, local, cell, word, _ = self._slot_perplexities(s, with_words=kind != "topic")
            vals = {"topic": topic, "local": local, "cell": cell, "word": word}[kind]
        return PerplexityMap(
            values=vals.reshape(self.grid_shape_).astype(np.float32),
            cell_size_px=int(self.cell_size_px),
            stamp_ns=int(self._slot_stamp_ns[s]),
            kind=kind,
        )

    def _place_memory(self, s: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Earlier slots of the window, their weights and the cell offsets of slot ``s``'s places in them."""
        t = self._slot_time[s]
        lag = -(-int(self.memory_lag) // int(self.cell_time))
        past = np.flatnonzero((self._slot_time >= 0) & (self._slot_time <= t - lag)).astype(np.int64)
        age = (t - self._slot_time[past]).astype(np.float64)
        w = age if self.memory_weighting == "age" else np.ones_like(age)
        if w.size:
            w = w / w.sum()
        shift = (self._slot_origin_px[s] - self._slot_origin_px[past]) / float(self.cell_size_px)
        off = np.rint(shift).astype(np.int64).reshape(-1, 2)
        return past, w, off

    def _place_novelty(self, s: int) -> tuple[np.ndarray, ...]:
        n_cells = self._cell_start.shape[1] - 1
        outs = tuple(np.empty(n_cells) for _ in range(4))
        past, w, off = self._place_memory(s)
        rows, cols = self.grid_shape_
        V = int(self.vocabulary_size)
        scene = np.empty(V)
        scene_words(past, w, self._words_w, self._slot_n, np.zeros(V, dtype=np.int64), scene)
        if scene.sum() > 0:
            scene /= scene.sum()
        excl = getattr(self, "_slot_excluded", None)
        if excl is None or excl.shape != (self._n_slots, n_cells):
            excl = self._slot_excluded = np.zeros((self._n_slots, n_cells), dtype=np.uint8)
        place_novelty(s, past, w, off, float(self.place_ring_weight), self._words_w, self._cell_start, excl, self._hist,
                      self._nwk, self.nk_, float(self.alpha), float(self.beta), self._beta_v,
                      float(self.place_prior_words), float(self.place_word_prior), scene,
                      float(self.place_scene_prior), rows, cols,
                      np.zeros(int(self.vocabulary_size)), *outs, _novelty.GRID_ENTRIES)
        return outs

    def exclude_cells(self, mask: Any, frame: int = -1) -> None:
        """Leave a frame's cells (bool (rows, cols), True: leave out) out of every later place memory."""
        self._check_fitted()
        s = self._slot_of_frame(frame)
        m = np.asarray(mask, dtype=bool).reshape(-1)
        if m.size != self._slot_excluded.shape[1]:
            raise ValueError(f"mask must have {self._slot_excluded.shape[1]} cells, got {m.size}")
        self._slot_excluded[s] |= m.astype(np.uint8)

    def frame_perplexity(self, frame: int = -1) -> float:
        """Topic perplexity of all words of a frame's temporal cell, pooled over its cells."""
        s = self._slot_of_frame(frame)
        n = int(self._slot_n[s])
        if n == 0:
            return float("nan")
        counts = self._counts_of_slot(s).sum(axis=0)
        return float(np.exp(-(counts @ np.log(self.topic_weights_)) / n))

    def word_perplexity(self) -> float:
        """Model perplexity of the words in the refine window under each cell's own mixture."""
        self._check_fitted()
        total, n = 0.0, 0
        for s in self._window_slots():
            logp = self._slot_perplexities(int(s))[4]
            total += float(logp.sum())
            n += logp.size
        return float(np.exp(-total / n)) if n else float("nan")

    def cell_topics(self, frame: int = -1) -> np.ndarray:
        """Most frequent topic per cell, int32 (rows, cols); -1 for cells without words."""
        s = self._slot_of_frame(frame)
        counts = self._counts_of_slot(s)
        out = np.argmax(counts, axis=1).astype(np.int32)
        out[counts.sum(axis=1) == 0] = -1
        return out.reshape(self.grid_shape_)

    def cell_topic_counts(self, frame: int = -1) -> np.ndarray:
        """Topic counts per cell, float64 (rows, cols, K)."""
        s = self._slot_of_frame(frame)
        return self._counts_of_slot(s).reshape(*self.grid_shape_, -1)

    def frame_words(self, frame: int = -1) -> tuple[np.ndarray, np.ndarray]:
        """Word ids and cells (row-major in ``grid_shape_``) of a frame's temporal cell, int32 (n,) each."""
        s = self._slot_of_frame(frame)
        n = int(self._slot_n[s])
        return self._words_w[s, :n].copy(), self._words_cell[s, :n].copy()

    def _counts_of_slot(self, s: int) -> np.ndarray:
        nc = self._cell_start.shape[1] - 1
        return self._hist[s * nc : (s + 1) * nc, : int(self.n_topics)].astype(np.float64)

    @property
    def nwk_(self) -> np.ndarray:
        """Topic-word counts n_kw, int32 (V, K) (a view of the sampler's padded array)."""
        self._check_fitted()
        return self._nwk[:, : int(self.n_topics)]

    @property
    def topic_word_counts_(self) -> np.ndarray:
        """Topic-word counts n_kw, float64 (K, V) (without the prior)."""
        self._check_fitted()
        return self.nwk_.T.astype(np.float64)

    @property
    def topic_word_(self) -> np.ndarray:
        """Topic-word distributions phi_kw = (n_kw + beta) / (n_k + beta V), float64 (K, V)."""
        self._check_fitted()
        return (self.nwk_.T + float(self.beta)) / (self.nk_[:, None] + self._beta_v)

    @property
    def topic_weights_(self) -> np.ndarray:
        """Global topic weights p(k) = (n_k + alpha) / (sum_j n_j + K alpha), float64 (K,)."""
        self._check_fitted()
        a = float(self.alpha)
        return (self.nk_ + a) / (self.nk_.sum() + self.nk_.size * a)

    @property
    def n_active_topics_(self) -> int:
        self._check_fitted()
        return int(self._active_k[0])

    @property
    def nbytes_(self) -> int:
        """Bytes held by the model's arrays (bounded by V, K, grid and refine window)."""
        self._check_fitted()
        return int(sum(v.nbytes for v in vars(self).values() if isinstance(v, np.ndarray)))

    # ------------------------------------------------------------------ persistence
    def save(self, path: Any) -> None:
        """Write the model to ``path`` (npz with JSON metadata), atomically."""
        from ._store import save_model

        save_model(self, path)

    @classmethod
    def load(cls, path: Any, vocabulary_size: int | None = None) -> "SpatioTemporalTopicModel":
        """Read a model written by :meth:`save`; checks format version and, if given, V."""
        from ._store import load_model

        return load_model(cls, path, vocabulary_size=vocabulary_size)
