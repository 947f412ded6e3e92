"""The Python API of ylm.sh: shapes, dtypes, memory order, out=, threads, gradients and
bad input. Bad input must raise a ylm.errors exception, never crash."""

import numpy as np
import pytest
from conftest import TOL_F32, random_dirs
from hypothesis import given, settings
from hypothesis import strategies as st

import ylm
from ylm.errors import DirectionError, DTypeError, LMaxError, ShapeError, YlmError


def test_index_round_trip():
    i = 0
    for l in range(30):
        for m in range(-l, l + 1):
            assert ylm.sh.index(l, m) == i
            assert ylm.sh.lm(i) == (l, m)
            i += 1
    assert ylm.sh.count(29) == i
    with pytest.raises(IndexError):
        ylm.sh.index(2, 3)
    with pytest.raises(YlmError):
        ylm.sh.lm(-1)


def test_shapes_and_dtypes(rng):
    d = random_dirs(rng, 7)
    for dt in (np.float32, np.float64):
        v = ylm.sh.eval(d.astype(dt), 3)
        assert v.shape == (7, 16) and v.dtype == dt
        v, g = ylm.sh.eval(d.astype(dt), 3, grad=True)
        assert g.shape == (7, 3, 16) and g.dtype == dt
    # integer input is converted to float64 (documented)
    assert ylm.sh.eval(np.array([[0, 0, 1]]), 2).dtype == np.float64


def test_empty_input():
    v = ylm.sh.eval(np.zeros((0, 3)), 4)
    assert v.shape == (0, 25)
    v, g = ylm.sh.eval(np.zeros((0, 3), np.float32), 4, grad=True)
    assert v.shape == (0, 25) and g.shape == (0, 3, 25) and g.dtype == np.float32
    assert ylm.sh.eval_angles(np.zeros(0), np.zeros(0), 2).shape == (0, 9)


def test_non_contiguous_and_fortran(rng):
    d = random_dirs(rng, 20)
    want = ylm.sh.eval(d, 5)
    big = np.zeros((40, 6))
    big[::2, ::2] = d
    np.testing.assert_array_equal(ylm.sh.eval(big[::2, ::2], 5), want)
    np.testing.assert_array_equal(ylm.sh.eval(np.asfortranarray(d), 5), want)


def test_out_is_filled_and_returned(rng):
    d = random_dirs(rng, 9)
    out = np.empty((9, 36))
    r = ylm.sh.eval(d, 5, out=out)
    assert r is out
    np.testing.assert_array_equal(out, ylm.sh.eval(d, 5))
    vo, go = np.empty((9, 36)), np.empty((9, 3, 36))
    v, g = ylm.sh.eval(d, 5, grad=True, out=(vo, go))
    assert v is vo and g is go
    with pytest.raises(ShapeError):
        ylm.sh.eval(d, 5, out=np.empty((9, 35)))
    with pytest.raises(DTypeError):
        ylm.sh.eval(d, 5, out=np.empty((9, 36), np.float32))
    with pytest.raises(ShapeError):
        ylm.sh.eval(d, 5, out=np.empty((36, 9)).T)


def test_threads_bit_identical(rng):
    d = random_dirs(rng, 3001)
    for l_max in (2, 9, 30):
        a = ylm.sh.eval(d, l_max, threads=1, grad=True)
        b = ylm.sh.eval(d, l_max, threads=2, grad=True)
        c = ylm.sh.eval(d, l_max, grad=True)
        for x, y in ((a, b), (a, c)):
            assert np.array_equal(x[0], y[0]) and np.array_equal(x[1], y[1])


@pytest.mark.parametrize("l_max", [2, 8, 16, 17, 32, 100, 256])
def test_f32_against_f64(rng, l_max):
    d = random_dirs(rng, 200).astype(np.float32)
    a = ylm.sh.eval(d, l_max)
    b = ylm.sh.eval(d.astype(np.float64), l_max)
    l = np.floor(np.sqrt(np.arange(b.shape[1])))
    scale = np.sqrt((2 * l + 1) / (4 * np.pi))
    assert (np.abs(a - b) / scale).max() < TOL_F32


def test_gradients_finite_differences(rng):
    l_max = 10
    d = random_dirs(rng, 30) * rng.uniform(0.5, 2.0, (30, 1))
    _, g = ylm.sh.eval(d, l_max, grad=True)
    h = 1e-6
    for c in range(3):
        e = np.zeros(3)
        e[c] = h
        fd = (ylm.sh.eval(d + e, l_max) - ylm.sh.eval(d - e, l_max)) / (2 * h)
        np.testing.assert_allclose(g[:, c, :], fd, atol=1e-6)


def test_gradients_are_tangential(rng):
    d = random_dirs(rng, 50)
    _, g = ylm.sh.eval(d, 12, grad=True)
    radial = np.einsum("kc,kci->ki", d, g)
    assert np.abs(radial).max() < 1e-12


def test_angles_match_cartesian(rng):
    t = rng.uniform(0, np.pi, 100)
    p = rng.uniform(-np.pi, 3 * np.pi, 100)
    d = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=1)
    np.testing.assert_allclose(ylm.sh.eval_angles(t, p, 15), ylm.sh.eval(d, 15), atol=1e-13)


@pytest.mark.parametrize(
    "dirs, l_max, err",
    [
        (np.zeros((2, 2)), 2, ShapeError),
        (np.zeros(3), 2, ShapeError),
        (np.zeros((2, 3, 1)), 2, ShapeError),
        (np.array([[1.0, 0, 0], [0, 0, 0]]), 2, DirectionError),
        (np.array([[1.0, 0, 0], [np.nan, 0, 0]]), 2, DirectionError),
        (np.array([[1.0, np.nan, 0]]), 2, DirectionError),
        (np.array([[1.0, 0, -np.inf]]), 2, DirectionError),
        (np.array([[5e-324, 0, 0]]), 2, DirectionError),
        (np.array([[np.inf, 0, 0]]), 2, DirectionError),
        (np.array([[1, 0, 0]], dtype=np.complex128), 2, DTypeError),
        (np.array([[1, 0, 0]], dtype=np.float16), 2, DTypeError),
        (np.array([["a", "b", "c"]]), 2, DTypeError),
        (np.array([[1.0, 0, 0]]), -1, LMaxError),
        (np.array([[1.0, 0, 0]]), 10**6, LMaxError),
        (np.array([[1.0, 0, 0]]), 2.5, DTypeError),
    ],
)
def test_bad_inputs(dirs, l_max, err):
    with pytest.raises(err) as info:
        ylm.sh.eval(dirs, l_max)
    assert str(info.value)


def test_error_names_the_row():
    d = np.ones((10, 3))
    d[7] = 0
    with pytest.raises(DirectionError, match="row 7"):
        ylm.sh.eval(d, 3)
    with pytest.raises(ValueError):  # also a ValueError
        ylm.sh.eval(d, 3)


def test_absurd_size_refused_before_allocation():
    # 10^5 points at l_max = 16384 would be 2e14 bytes: numpy refuses before touching memory
    with pytest.raises((MemoryError, ValueError)):
        ylm.sh.eval(np.ones((100_000, 3)), 16_384)


@settings(max_examples=60, deadline=None)
@given(
    x=st.floats(-1, 1), y=st.floats(-1, 1), z=st.floats(-1, 1),
    scale=st.floats(1e-30, 1e30), l_max=st.integers(0, 120),
)
def test_addition_theorem_property(x, y, z, scale, l_max):
    if x * x + y * y + z * z < 1e-8:
        return
    v = ylm.sh.eval(np.array([[x, y, z]]) * scale, l_max)[0]
    for l in range(l_max + 1):
        s = (v[l * l:(l + 1) ** 2] ** 2).sum()
        assert abs(s - (2 * l + 1) / (4 * np.pi)) < 1e-12 * (2 * l + 1)
