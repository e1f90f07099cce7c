"""A natural logarithm that LLVM can vectorise (numba kernels; float64 to within 2 ulp).

``math.log`` is a call into libm, so a loop over an array of logarithms runs one value at a
time. :func:`log_fast` is written from bit operations and one rational term, all of which
vectorise (with ``error_model="numpy"``: numba's default checks every division for zero, and
the branch stops vectorisation): x = 2^e m with m in [sqrt(1/2), sqrt(2)), and

    log m = 2 atanh(s) = 2 s (1 + s^2/3 + s^4/5 + ...),   s = (m - 1) / (m + 1),  |s| <= 0.1716,

summed to s^19 (the next term is below 1e-17 of the sum). Only for positive, finite, normal
x (0, negatives, denormals, inf and NaN give finite garbage): the callers' probabilities.
"""

from __future__ import annotations

from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

_MANTISSA = (1 << 52) - 1
_EXP_ONE = 1023 << 52
_SQRT2_BITS = 0x3FF6A09E667F3BCD
_LN2 = 0.6931471805599453
# 2^52 + 2048 as a double: an exponent e (|e| < 2048) added to its bit pattern gives 2^52 + 2048 + e
_MAGIC_BITS = 0x4330000000000000 + 2048
_MAGIC = 4503599627370496.0 + 2048.0


@intrinsic
def _as_float(typingctx, x):
    """Reinterpret an int64's bits as a float64."""
    sig = types.float64(types.int64)

    def codegen(context, builder, sig, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return sig, codegen


@intrinsic
def _as_int(typingctx, x):
    """Reinterpret a float64's bits as an int64."""
    sig = types.int64(types.float64)

    def codegen(context, builder, sig, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return sig, codegen


@njit(cache=True, inline="always", error_model="numpy")
def log_fast(x):
    """Natural logarithm of a positive normal float64 (within 2 ulp of ``math.log``)."""
    b = _as_int(x)
    m = (b & _MANTISSA) | _EXP_ONE
    big = m > _SQRT2_BITS
    m -= big * (1 << 52)
    f = _as_float(m) - 1.0
    e = _as_float(_MAGIC_BITS + ((b >> 52) - 1023 + big)) - _MAGIC
    s = f / (2.0 + f)
    z = s * s
    r = 1.0 / 19.0
    r = r * z + 1.0 / 17.0
    r = r * z + 1.0 / 15.0
    r = r * z + 1.0 / 13.0
    r = r * z + 1.0 / 11.0
    r = r * z + 1.0 / 9.0
    r = r * z + 1.0 / 7.0
    r = r * z + 1.0 / 5.0
    r = r * z + 1.0 / 3.0
    r = r * z + 1.0
    return e * _LN2 + 2.0 * s * r
