import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from hybridfocus.topics._fastlog import log_fast


@njit(error_model="numpy")
def _logs(x, out):
    for i in range(x.shape[0]):
        out[i] = log_fast(x[i])


def _ulps(x):
    out = np.empty_like(x)
    _logs(x, out)
    ref = np.log(x)
    return np.abs(out - ref) / np.spacing(np.maximum(np.abs(ref), 1e-300)), out


@settings(max_examples=300, deadline=None)
@given(st.floats(min_value=2.2250738585072014e-308, max_value=1.7976931348623157e308, allow_nan=False,
                 allow_infinity=False))
def test_within_two_ulp_of_libm(x):
    ulps, out = _ulps(np.array([x]))
    assert ulps[0] <= 2.0, (x, out[0], math.log(x))


def test_exact_where_the_logarithm_is_a_multiple_of_log2_and_across_the_mantissa_split():
    powers = np.ldexp(1.0, np.arange(-1022, 1024))
    ulps, out = _ulps(powers)
    assert np.all(ulps <= 1.0)
    assert out[1022] == 0.0  # log 1
    split = np.sqrt(2.0)
    around = np.array([np.nextafter(split, 0.0), split, np.nextafter(split, 4.0)]) * np.array([1.0, 2.0 ** 40, 2.0 ** -40])[:, None]
    ulps, _ = _ulps(around.ravel())
    assert np.all(ulps <= 2.0)


def test_dense_probabilities_like_the_place_kernels():
    rng = np.random.default_rng(3)
    q = rng.dirichlet(np.full(700, 0.3), size=20).ravel()
    q = q[q > 1e-300]
    ulps, _ = _ulps(q)
    assert ulps.max() <= 2.0
