"""numba kernels of the spatiotemporal topic model.

State layout (all arrays owned by :class:`~hybridfocus.topics.SpatioTemporalTopicModel`),
with Kp = K rounded up to whole blocks of ``BLOCK`` topics:

- ``nwk`` int32 (V, Kp): topic-word counts, the padding columns zero.
- ``nk`` float64 (K,): topic totals (without prior).
- ``words_w`` / ``words_z`` int32 (S, cap): word ids / topic labels of each slot, grouped
  by cell; ``cell_start`` int32 (S, R*C + 1) delimits each cell's words.
- ``hist`` float32 (S*R*C + 1, Kp): topic counts of every cell (row ``slot * R*C + cell``), kept
  equal to its labels; the last row stays zero (stands for missing neighbours).
- ``slot_time`` int64 (S,): temporal index held by each slot, -1 when empty.
- ``nonempty`` int32 (S, R*C) / ``n_nonempty`` int32 (S,): cells of each slot that hold words.
- ``rng`` uint64 (1,): xorshift64* state, advanced in place.

The refine window is a ring of S temporal slots of R*C spatial cells each.

For Kp = ``LANES`` (32) the sampler has a kernel of its own (:mod:`._gibbs`) whose conditional is
four 8-lane vectors; its vector steps are the LLVM intrinsics below (``lanes_dense``,
``lanes_draw``, ``lanes_patch``) over one flat float32 scratch laid out as ``SC_MA`` (pool + α),
``SC_IDF``, ``SC_IMF`` (32 each), ``SC_P`` (two rows of 32: the conditionals of this and the next
word) and ``SC_BS`` (two rows of 4: their block sums).
"""

from __future__ import annotations

import math

import llvmlite.binding as llb
import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

BLOCK = 8
_MULT = np.uint64(0x2545F4914F6CDD1D)
_S12 = np.uint64(12)
_S25 = np.uint64(25)
_S27 = np.uint64(27)
_S11 = np.uint64(11)
_INV53 = 1.0 / 9007199254740992.0
_S40 = np.uint64(40)
_INV24 = np.float32(1.0 / 16777216.0)
#: topics of the 32-lane kernel, and its flat scratch (offsets in float32 items)
LANES = 32
SC_MA, SC_IDF, SC_IMF, SC_P, SC_BS = 0, 32, 64, 96, 160
SC_SIZE = 168


def padded_topics(n_topics: int) -> int:
    """K rounded up to whole blocks of ``BLOCK`` topics."""
    return (n_topics + BLOCK - 1) // BLOCK * BLOCK


@njit(cache=True, inline="always")
def xorshift(x):
    """One xorshift64* step: the next state of ``x`` (uint64) and a float64 uniform in [0, 1)."""
    x ^= x >> _S12
    x ^= x << _S25
    x ^= x >> _S27
    return x, float((x * _MULT) >> _S11) * _INV53


@njit(cache=True, inline="always")
def xorshift24(x):
    """One xorshift64* step: the next state of ``x`` and a float32 uniform in [0, 1) (24 bits)."""
    x ^= x >> _S12
    x ^= x << _S25
    x ^= x >> _S27
    return x, np.float32((x * _MULT) >> _S40) * _INV24


@njit(cache=True, inline="always")
def rand_uniform(rng):
    """Next float64 in [0, 1) from the xorshift64* state ``rng[0]``, advanced in place."""
    x, u = xorshift(rng[0])
    rng[0] = x
    return u


@njit(cache=True, inline="always")
def rand_below(rng, n):
    """Uniform integer in [0, n)."""
    i = int(rand_uniform(rng) * n)
    return i if i < n else n - 1


@njit(cache=True)
def pooled_counts(slot, cell, words_z, cell_start, slot_time, offsets_txy, g_sigma, n_rows, n_cols, own, pool):
    """A cell's own topic counts and its pool own + g_sigma * sum(neighbours'), float64 (K,) each.

    ``offsets_txy`` int64 (n, 3): neighbour offsets (dt, dx, dy), excluding (0, 0, 0).
    Neighbours outside the grid or the refine window count as empty.
    """
    n_slots = slot_time.shape[0]
    own[:] = 0.0
    for i in range(cell_start[slot, cell], cell_start[slot, cell + 1]):
        own[words_z[slot, i]] += 1.0
    pool[:] = own
    t = slot_time[slot]
    y = cell // n_cols
    x = cell - y * n_cols
    for j in range(offsets_txy.shape[0]):
        tt = t + offsets_txy[j, 0]
        xx = x + offsets_txy[j, 1]
        yy = y + offsets_txy[j, 2]
        if xx < 0 or yy < 0 or xx >= n_cols or yy >= n_rows or tt < 0:
            continue
        s2 = tt % n_slots
        if slot_time[s2] != tt:
            continue
        c2 = yy * n_cols + xx
        for i in range(cell_start[s2, c2], cell_start[s2, c2 + 1]):
            pool[words_z[s2, i]] += g_sigma


@njit(cache=True)
def add_words(slot, words_w, words_z, words_cell, start, stop, n_cells, hist, nwk, nk, active_k, rng):
    """Give words ``start:stop`` of ``slot`` random topics among the active ones and count them."""
    ka = active_k[0]
    for i in range(start, stop):
        z = rand_below(rng, ka)
        words_z[slot, i] = z
        nwk[words_w[slot, i], z] += 1
        nk[z] += 1.0
        hist[slot * n_cells + words_cell[slot, i], z] += 1.0


@njit(cache=True)
def slot_histograms(slot, words_z, cell_start, hist):
    """Rebuild the histogram rows of ``slot`` from its labels."""
    n_cells = cell_start.shape[1] - 1
    for c in range(n_cells):
        row = slot * n_cells + c
        hist[row] = 0.0
        for i in range(cell_start[slot, c], cell_start[slot, c + 1]):
            hist[row, words_z[slot, i]] += 1.0


@njit(cache=True)
def slot_perplexities(slot, words_w, words_z, cell_start, slot_time, nwk, nk, offsets_txy, g_sigma, alpha, beta,
                      beta_v, n_rows, n_cols, with_words, out_topic, out_local, out_cell, out_word, word_logp):
    """Per-cell perplexities of one slot (rostpy semantics, see DESIGN.md).

    ``out_*`` float64 (R*C,) are filled, NaN for empty cells (and the word kinds NaN unless
    ``with_words``): ``topic`` exp(-(1/N_c) sum_i
    log p(z_i)) with p(k) = (n_k + α) / (sum n + Kα); ``local``/``cell``/``word`` the word
    perplexity exp(-(1/N_c) sum_w log sum_k phi_kw theta_k) with theta from the pooled
    neighbourhood, the cell's own counts, or the global weights. ``word_logp`` float64 (cap,)
    receives, per word, log p(w) under the cell's own mixture (for the model perplexity).
    """
    K = nk.shape[0]
    total = 0.0
    for k in range(K):
        total += nk[k]
    log_pk = np.empty(K)
    theta_g = np.empty(K)
    inv_d = np.empty(K)
    for k in range(K):
        pk = (nk[k] + alpha) / (total + K * alpha)
        log_pk[k] = math.log(pk)
        theta_g[k] = pk
        inv_d[k] = 1.0 / (nk[k] + beta_v)
    own = np.empty(K)
    pool = np.empty(K)
    theta_l = np.empty(K)
    theta_c = np.empty(K)
    n_cells = cell_start.shape[1] - 1
    for c in range(n_cells):
        start = cell_start[slot, c]
        end = cell_start[slot, c + 1]
        if end <= start:
            out_topic[c] = np.nan
            out_local[c] = np.nan
            out_cell[c] = np.nan
            out_word[c] = np.nan
            continue
        n = end - start
        # the topic perplexity needs only the cell's own counts; the pool only the word kinds
        pooled_counts(slot, c, words_z, cell_start, slot_time, offsets_txy if with_words else offsets_txy[:0],
                      g_sigma, n_rows, n_cols, own, pool)
        acc = 0.0
        sl = 0.0
        sc = 0.0
        for k in range(K):
            acc += own[k] * log_pk[k]
            sl += pool[k] + alpha
            sc += own[k] + alpha
        out_topic[c] = math.exp(-acc / n)
        if not with_words:
            out_local[c] = np.nan
            out_cell[c] = np.nan
            out_word[c] = np.nan
            continue
        for k in range(K):
            theta_l[k] = (pool[k] + alpha) / sl
            theta_c[k] = (own[k] + alpha) / sc
        ll = 0.0
        lc = 0.0
        lw = 0.0
        for i in range(start, end):
            w = words_w[slot, i]
            pl = 0.0
            pc = 0.0
            pw = 0.0
            for k in range(K):
                phi = (nwk[w, k] + beta) * inv_d[k]
                pl += phi * theta_l[k]
                pc += phi * theta_c[k]
                pw += phi * theta_g[k]
            ll += math.log(pl)
            lc += math.log(pc)
            lw += math.log(pw)
            word_logp[i] = math.log(pc)
        out_local[c] = math.exp(-ll / n)
        out_cell[c] = math.exp(-lc / n)
        out_word[c] = math.exp(-lw / n)


# ---------------------------------------------------------------- prefetch hints (LLVM intrinsic)
_PREFETCH = "llvm.prefetch.p0" if llb.llvm_version_info[0] >= 15 else "llvm.prefetch.p0i8"


@intrinsic
def prefetch(typingctx, arr, i, j):
    """Hint the cache line of ``arr[i, j]`` (2-D array) into the caches; no effect on results."""

    def codegen(context, builder, sig, args):
        aryty = sig.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        idx = [context.cast(builder, v, t, types.intp) for v, t in zip(args[1:], sig.args[1:])]
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary, idx, wraparound=False)
        i8p = ir.IntType(8).as_pointer()
        i32 = ir.IntType(32)
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32]),
                                            _PREFETCH)
        builder.call(fn, [builder.bitcast(ptr, i8p), i32(0), i32(3), i32(1)])
        return context.get_dummy_value()

    return types.void(arr, i, j), codegen


@njit(cache=True, inline="always")
def prefetch_row(arr, row):
    """Prefetch every cache line of ``arr[row]`` (2-D, 4-byte items)."""
    for j in range(0, arr.shape[1], 16):  # 16 float32 / int32 per 64-byte line
        prefetch(arr, row, j)
    prefetch(arr, row, arr.shape[1] - 1)  # rows need not start on a line


# ---------------------------------------------------------------- 32-lane vector steps (LLVM IR)
_F32 = ir.FloatType()
_I32 = ir.IntType(32)
_I64 = ir.IntType(64)
_V8F = ir.VectorType(_F32, 8)
_V4F = ir.VectorType(_F32, 4)


def _c64(v):
    return ir.Constant(_I64, v)


def _mask(vals):
    return ir.Constant(ir.VectorType(_I32, len(vals)), vals)


def _splat(builder, x, n):
    vty = ir.VectorType(x.type, n)
    v = builder.insert_element(ir.Constant(vty, ir.Undefined), x, ir.Constant(_I32, 0))
    return builder.shuffle_vector(v, ir.Constant(vty, ir.Undefined), _mask([0] * n))


def _vload(builder, base, off, n):
    ptr = builder.gep(base, [off])
    return builder.load(builder.bitcast(ptr, ir.VectorType(ptr.type.pointee, n).as_pointer()), align=4)


def _vstore(builder, val, base, off):
    builder.store(val, builder.bitcast(builder.gep(base, [off]), val.type.as_pointer()), align=4)


def _args(context, builder, sig, args):
    """Data pointers of the array arguments, int64 of the integer ones, the rest as they are."""
    out = []
    for ty, v in zip(sig.args, args):
        if isinstance(ty, types.Array):
            out.append(context.make_array(ty)(context, builder, v).data)
        elif isinstance(ty, types.Integer):
            out.append(context.cast(builder, v, ty, types.int64))
        else:
            out.append(v)
    return out


def _scan8(builder, x):
    """Running sums of the 8 lanes of ``x`` (in-lane shifts, then the low half's total)."""
    zero = ir.Constant(_V8F, [0.0] * 8)
    x = builder.fadd(x, builder.shuffle_vector(x, zero, _mask([8, 0, 1, 2, 8, 4, 5, 6])))
    x = builder.fadd(x, builder.shuffle_vector(x, zero, _mask([8, 8, 0, 1, 8, 8, 4, 5])))
    return builder.fadd(x, builder.shuffle_vector(x, zero, _mask([8, 8, 8, 8, 3, 3, 3, 3])))


@intrinsic
def lanes_dense(typingctx, nwk, w, sc, row, beta):
    """``sc[SC_P + 32 row:][:32] = (nwk[w] + beta) * ma * idf`` (``nwk`` C-contiguous, 32 columns),
    its four block sums into ``sc[SC_BS + 4 row:][:4]``; returns the total (float32)."""

    def codegen(context, builder, sig, args):
        nwk_p, w_, s, r, b = _args(context, builder, sig, args)
        nrow = builder.gep(nwk_p, [builder.mul(w_, _c64(LANES))])
        prow = builder.add(builder.mul(r, _c64(LANES)), _c64(SC_P))
        bv = _splat(builder, b, 8)
        halves = []
        for j in range(4):
            f = builder.fadd(builder.sitofp(_vload(builder, nrow, _c64(8 * j), 8), _V8F), bv)
            f = builder.fmul(f, _vload(builder, s, _c64(SC_MA + 8 * j), 8))
            f = builder.fmul(f, _vload(builder, s, _c64(SC_IDF + 8 * j), 8))
            _vstore(builder, f, s, builder.add(prow, _c64(8 * j)))
            halves.append(builder.fadd(builder.shuffle_vector(f, f, _mask([0, 1, 2, 3])),
                                       builder.shuffle_vector(f, f, _mask([4, 5, 6, 7]))))

        def pair_sums(x, y, m0, m1):  # lanes m0 of (x, y) plus lanes m1
            return builder.fadd(builder.shuffle_vector(x, y, _mask(m0)), builder.shuffle_vector(x, y, _mask(m1)))

        a = pair_sums(halves[0], halves[1], [0, 1, 4, 5], [2, 3, 6, 7])
        c = pair_sums(halves[2], halves[3], [0, 1, 4, 5], [2, 3, 6, 7])
        bs = pair_sums(a, c, [0, 2, 4, 6], [1, 3, 5, 7])  # the four block sums
        _vstore(builder, bs, s, builder.add(builder.mul(r, _c64(4)), _c64(SC_BS)))
        h = builder.fadd(bs, builder.shuffle_vector(bs, bs, _mask([2, 3, 0, 1])))
        h = builder.fadd(h, builder.shuffle_vector(h, h, _mask([1, 0, 3, 2])))
        return builder.extract_element(h, ir.Constant(_I32, 0))

    return types.float32(nwk, w, sc, row, beta), codegen


@intrinsic
def lanes_draw(typingctx, sc, row, z, pz_old, u):
    """The topic whose interval holds ``u`` (float32) under the conditional of ``row`` with topic
    ``z`` (mass ``pz_old``) removed: the block by its running block sums, then the topic by the
    running sums inside the block, both counted by comparisons (no branches). int64 in [0, 32)."""

    def codegen(context, builder, sig, args):
        s, r, z64, pzo, uf = _args(context, builder, sig, args)
        z32 = builder.trunc(z64, _I32)
        zero4 = ir.Constant(_V4F, [0.0] * 4)
        bs = _vload(builder, s, builder.add(builder.mul(r, _c64(4)), _c64(SC_BS)), 4)
        z_blk = _splat(builder, builder.lshr(z32, ir.Constant(_I32, 3)), 4)
        in_z = builder.icmp_unsigned("==", _mask([0, 1, 2, 3]), z_blk)
        bs = builder.fsub(bs, builder.select(in_z, _splat(builder, pzo, 4), zero4))
        run = builder.fadd(bs, builder.shuffle_vector(bs, zero4, _mask([4, 0, 1, 2])))
        run = builder.fadd(run, builder.shuffle_vector(run, zero4, _mask([4, 4, 0, 1])))
        le = builder.fcmp_ordered("<=", run, _splat(builder, uf, 4))
        b = builder.ctpop(builder.zext(builder.bitcast(le, ir.IntType(4)), _I32))
        b = builder.select(builder.icmp_unsigned(">", b, ir.Constant(_I32, 3)), ir.Constant(_I32, 3), b)
        u2 = builder.fsub(uf, builder.extract_element(builder.fsub(run, bs), b))
        b8 = builder.mul(b, ir.Constant(_I32, 8))
        off = builder.add(builder.add(builder.mul(r, _c64(LANES)), _c64(SC_P)), builder.zext(b8, _I64))
        lane = builder.add(_mask(list(range(8))), _splat(builder, b8, 8))
        pv = builder.select(builder.icmp_unsigned("==", lane, _splat(builder, z32, 8)), ir.Constant(_V8F, [0.0] * 8),
                            _vload(builder, s, off, 8))
        le = builder.fcmp_ordered("<=", _scan8(builder, pv), _splat(builder, u2, 8))
        c = builder.ctpop(builder.zext(builder.bitcast(le, ir.IntType(8)), _I32))
        c = builder.select(builder.icmp_unsigned(">", c, ir.Constant(_I32, 7)), ir.Constant(_I32, 7), c)
        return builder.zext(builder.add(b8, c), _I64)

    return types.int64(sc, row, z, pz_old, u), codegen


@intrinsic
def lanes_patch(typingctx, sc, row, z, vz, zn, vzn):
    """Set the conditional of ``row`` to ``vz`` at topic ``z`` and ``vzn`` at ``zn`` (z != zn) and
    patch its block sums; returns the change of its total (float32)."""

    def codegen(context, builder, sig, args):
        s, r, z1, v1, z2, v2 = _args(context, builder, sig, args)
        prow = builder.add(builder.mul(r, _c64(LANES)), _c64(SC_P))
        deltas = []
        for zz, v in ((z1, v1), (z2, v2)):
            idx = builder.add(prow, zz)
            ptr = builder.gep(s, [idx])
            deltas.append(builder.fsub(v, builder.load(ptr, align=4)))
            builder.store(v, ptr, align=4)
        io = _mask([0, 1, 2, 3])
        zero4 = ir.Constant(_V4F, [0.0] * 4)
        add = zero4
        for zz, d in zip((z1, z2), deltas):
            blk = _splat(builder, builder.trunc(builder.lshr(zz, _c64(3)), _I32), 4)
            add = builder.fadd(add, builder.select(builder.icmp_unsigned("==", io, blk), _splat(builder, d, 4), zero4))
        boff = builder.add(builder.mul(r, _c64(4)), _c64(SC_BS))
        _vstore(builder, builder.fadd(_vload(builder, s, boff, 4), add), s, boff)
        return builder.fadd(deltas[0], deltas[1])

    return types.float32(sc, row, z, vz, zn, vzn), codegen

