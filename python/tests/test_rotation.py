"""ylm.Rotation against independent libraries and identities.

Oracles: ducc0 ``rotate_alm`` (complex a_lm, converted as in docs/CONVENTIONS.md),
pyshtools ``SHRotateRealCoef`` (4π-normalised real coefficients without the
Condon–Shortley phase), moble/spherical's Wigner D (when installed), scipy's
``Rotation`` for the matrix / quaternion / Euler conventions, and the definition
f'(x) = f(R⁻¹x) evaluated with ylm.sh and projected on an exact grid.

Tolerances (float64): rotations are orthogonal maps built by a recurrence whose error
grows like √l·ε, so 1e-12 absolute holds to l = 256 with a wide margin; agreement with
ducc0/pyshtools is limited by their own rounding (1e-12 at l ≤ 32).
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation as SciRot

import ylm
from ylm.errors import ArgumentError, DTypeError, ShapeError


def rand_coeffs(l_max, c=None, seed=0):
    rng = np.random.default_rng(seed)
    n = (l_max + 1) ** 2
    return rng.standard_normal(n if c is None else (n, c))


def real_to_ducc(c, l_max):
    """ylm real (CS phase) → ducc0 complex a_lm, m-major triangular layout."""
    alm = np.zeros((l_max + 1) * (l_max + 2) // 2, dtype=np.complex128)
    for m in range(l_max + 1):
        for l in range(m, l_max + 1):
            k = m * (2 * l_max + 1 - m) // 2 + l
            if m == 0:
                alm[k] = c[l * (l + 1)]
            else:
                alm[k] = (c[l * (l + 1) + m] - 1j * c[l * (l + 1) - m]) / np.sqrt(2)
    return alm


def ducc_to_real(alm, l_max):
    c = np.zeros((l_max + 1) ** 2)
    for m in range(l_max + 1):
        for l in range(m, l_max + 1):
            k = m * (2 * l_max + 1 - m) // 2 + l
            if m == 0:
                c[l * (l + 1)] = alm[k].real
            else:
                c[l * (l + 1) + m] = np.sqrt(2) * alm[k].real
                c[l * (l + 1) - m] = -np.sqrt(2) * alm[k].imag
    return c


ANGLES = [(0.3, 1.1, -0.7), (2.5, 2.9, 1.0), (-1.0, 0.05, 0.4), (0.0, np.pi, 0.0), (1.0, 0.0, 0.5)]


class TestAgainstLibraries:
    @pytest.mark.parametrize("a,b,g", ANGLES)
    @pytest.mark.parametrize("l_max", [2, 8, 32])
    def test_ducc0_rotate_alm(self, a, b, g, l_max):
        ducc0 = pytest.importorskip("ducc0")
        c = rand_coeffs(l_max, seed=l_max)
        got = ylm.Rotation.from_euler_zyz(a, b, g, l_max).apply(c)
        alm = ducc0.sht.rotate_alm(real_to_ducc(c, l_max), l_max, psi=g, theta=b, phi=a)
        want = ducc_to_real(alm, l_max)
        np.testing.assert_allclose(got, want, atol=1e-12, rtol=0)

    @pytest.mark.parametrize("a,b,g", ANGLES)
    @pytest.mark.parametrize("l_max", [2, 8, 32])
    def test_pyshtools_shrotaterealcoef(self, a, b, g, l_max):
        shtools = pytest.importorskip("pyshtools.backends.shtools")
        c = rand_coeffs(l_max, seed=2 * l_max)
        got = ylm.Rotation.from_euler_zyz(a, b, g, l_max, cs_phase=False).apply(c)
        # ylm orthonormal without phase → pyshtools 4π: the scale cancels in a linear map
        cilm = np.zeros((2, l_max + 1, l_max + 1))
        for l in range(l_max + 1):
            for m in range(l + 1):
                cilm[0, l, m] = c[l * (l + 1) + m]
                if m > 0:
                    cilm[1, l, m] = c[l * (l + 1) - m]
        dj = shtools.djpi2(l_max)
        rot = shtools.SHRotateRealCoef(cilm, np.array([-g, -b, -a]), dj)
        want = np.zeros_like(c)
        for l in range(l_max + 1):
            for m in range(l + 1):
                want[l * (l + 1) + m] = rot[0, l, m]
                if m > 0:
                    want[l * (l + 1) - m] = rot[1, l, m]
        np.testing.assert_allclose(got, want, atol=1e-11, rtol=0)

    def test_spherical_wigner_rotate(self):
        spherical = pytest.importorskip("spherical")
        quaternionic = pytest.importorskip("quaternionic")
        l_max, (a, b, g) = 6, ANGLES[0]
        c = rand_coeffs(l_max, seed=5)
        got = ylm.Rotation.from_euler_zyz(a, b, g, l_max).apply(c)
        wigner = spherical.Wigner(l_max)
        # complex a_lm for all m (CS phase; a_{l,-m} = (-1)^m conj a_lm for a real function)
        modes = np.zeros(wigner.Ysize, dtype=complex)
        for l in range(l_max + 1):
            modes[wigner.Yindex(l, 0)] = c[l * (l + 1)]
            for m in range(1, l + 1):
                am = (c[l * (l + 1) + m] - 1j * c[l * (l + 1) - m]) / np.sqrt(2)
                modes[wigner.Yindex(l, m)] = am
                modes[wigner.Yindex(l, -m)] = (-1) ** m * np.conj(am)
        modes = spherical.Modes(modes, spin_weight=0, ell_min=0, ell_max=l_max)
        out = wigner.rotate(modes, quaternionic.array.from_euler_angles(-g, -b, -a))
        out = np.asarray(out)
        want = np.zeros_like(c)
        for l in range(l_max + 1):
            want[l * (l + 1)] = out[wigner.Yindex(l, 0)].real
            for m in range(1, l + 1):
                want[l * (l + 1) + m] = np.sqrt(2) * out[wigner.Yindex(l, m)].real
                want[l * (l + 1) - m] = -np.sqrt(2) * out[wigner.Yindex(l, m)].imag
        np.testing.assert_allclose(got, want, atol=1e-12)


class TestDefinition:
    @pytest.mark.parametrize("cs_phase", [True, False])
    def test_rotating_coefficients_equals_projecting_rotated_function(self, cs_phase):
        l_max = 10
        c = rand_coeffs(l_max, seed=3)
        R = SciRot.from_euler("ZYZ", [0.4, 1.2, -2.0]).as_matrix()
        rot = ylm.Rotation.from_matrix(R, l_max, cs_phase=cs_phase)
        # f'(x) = f(R⁻¹x): rows x of `dirs` pulled back as x·R = Rᵀx, on an exact GL grid
        grid = ylm.grid.gauss_legendre(l_max)
        dirs = grid.directions().reshape(-1, 3)
        vals = (ylm.sh.eval(dirs @ R, l_max, cs_phase=cs_phase) @ c).reshape(grid.shape)
        want = ylm.analysis(vals, grid, l_max, cs_phase=cs_phase)
        np.testing.assert_allclose(rot.apply(c), want, atol=1e-13, rtol=0)

    def test_docstring_example(self):
        rot = ylm.Rotation.from_euler_zyz(0.0, np.pi / 2, 0.0, l_max=1)
        c = np.zeros(4)
        c[2] = 1.0
        np.testing.assert_allclose(rot.apply(c), [0, 0, 0, -1], atol=1e-15)

    def test_constructors_agree_with_scipy_conventions(self):
        a, b, g = 0.9, 0.6, -2.2
        sci = SciRot.from_euler("ZYZ", [a, b, g])  # intrinsic ZYZ = Rz(a) Ry(b) Rz(g)
        e = ylm.Rotation.from_euler_zyz(a, b, g, 5)
        np.testing.assert_allclose(e.matrix, sci.as_matrix(), atol=1e-15)
        x, y, z, w = sci.as_quat()  # scipy is scalar-last
        q = ylm.Rotation.from_quaternion([w, x, y, z], 5)
        m = ylm.Rotation.from_matrix(sci.as_matrix(), 5)
        c = rand_coeffs(5, 3, seed=1)
        for other in (q, m):
            np.testing.assert_allclose(other.apply(c), e.apply(c), atol=1e-14)
        np.testing.assert_allclose(abs(np.dot(e.quaternion, [w, x, y, z])), 1.0, atol=1e-15)
        a2, b2, g2 = m.euler_zyz
        np.testing.assert_allclose(SciRot.from_euler("ZYZ", [a2, b2, g2]).as_matrix(), sci.as_matrix(), atol=1e-15)


class TestIdentities:
    @pytest.mark.parametrize("l", [2, 32, 256])
    def test_bands_orthogonal(self, l):
        rot = ylm.Rotation.from_euler_zyz(0.4, 1.3, -2.0, l)
        D = rot.band_matrix(l)
        np.testing.assert_allclose(D @ D.T, np.eye(2 * l + 1), atol=1e-12, rtol=0)

    def test_composition_and_inverse(self):
        l_max = 12
        A = ylm.Rotation.from_euler_zyz(0.2, 0.9, 1.4, l_max)
        B = ylm.Rotation.from_quaternion([0.5, -0.1, 0.7, 0.3], l_max)
        c = rand_coeffs(l_max, 3, seed=4)
        np.testing.assert_allclose((A @ B).apply(c), A.apply(B.apply(c)), atol=1e-13)
        np.testing.assert_allclose((A @ B).matrix, A.matrix @ B.matrix, atol=1e-15)
        np.testing.assert_allclose(A.inverse().apply(A.apply(c)), c, atol=1e-13)
        np.testing.assert_allclose(A.inverse().matrix, A.matrix.T, atol=1e-15)

    def test_z_rotation_closed_form(self):
        l_max, phi = 9, 0.77
        c = rand_coeffs(l_max, seed=6)
        got = ylm.Rotation.from_euler_zyz(phi, 0.0, 0.0, l_max).apply(c)
        for l in range(l_max + 1):
            i0 = l * (l + 1)
            assert got[i0] == c[i0]
            for m in range(1, l + 1):
                cm, sm = np.cos(m * phi), np.sin(m * phi)
                assert abs(got[i0 + m] - (c[i0 + m] * cm - c[i0 - m] * sm)) < 1e-15
                assert abs(got[i0 - m] - (c[i0 + m] * sm + c[i0 - m] * cm)) < 1e-15

    def test_zonal_fast_path(self):
        l_max = 16
        rng = np.random.default_rng(0)
        k = rng.standard_normal((l_max + 1, 2))
        full = np.zeros(((l_max + 1) ** 2, 2))
        full[[l * (l + 1) for l in range(l_max + 1)]] = k
        rot = ylm.Rotation.from_euler_zyz(0.5, 1.2, 2.0, l_max)
        np.testing.assert_allclose(rot.apply_zonal(k), rot.apply(full), atol=1e-14)

    def test_shapes_dtypes_and_threads(self):
        rot = ylm.Rotation.from_euler_zyz(0.1, 0.2, 0.3, 40)
        c = rand_coeffs(40, 4, seed=8)
        out = rot.apply(c)
        assert out.shape == c.shape and out.dtype == np.float64
        np.testing.assert_array_equal(out, rot.apply(c, threads=1))
        np.testing.assert_array_equal(out, rot.apply(c, threads=2))
        np.testing.assert_array_equal(out[:, 1], rot.apply(c[:, 1]))  # non-contiguous column
        o32 = rot.apply(c.astype(np.float32))
        assert o32.dtype == np.float32
        np.testing.assert_allclose(o32, out, atol=1e-5)
        assert rot.apply(np.zeros(41 * 41, dtype=np.int64)).dtype == np.float64


class TestBadInput:
    def test_non_orthogonal_matrix(self):
        with pytest.raises(ArgumentError, match="orthogonal"):
            ylm.Rotation.from_matrix([[1, 0.1, 0], [0, 1, 0], [0, 0, 1]], 2)

    def test_reflection(self):
        with pytest.raises(ArgumentError, match="det"):
            ylm.Rotation.from_matrix(np.diag([1.0, 1.0, -1.0]), 2)

    def test_zero_quaternion(self):
        with pytest.raises(ArgumentError, match="zero quaternion"):
            ylm.Rotation.from_quaternion([0, 0, 0, 0], 2)

    def test_wrong_shapes(self):
        with pytest.raises(ShapeError, match=r"\[3, 3\]"):
            ylm.Rotation.from_matrix(np.eye(4), 2)
        with pytest.raises(ShapeError):
            ylm.Rotation.from_quaternion([1, 0, 0], 2)
        rot = ylm.Rotation.from_euler_zyz(0.1, 0.2, 0.3, 2)
        with pytest.raises(ShapeError, match=r"\(9,\)"):
            rot.apply(np.zeros(16))
        with pytest.raises(DTypeError):
            rot.apply(np.zeros(9, dtype=complex))

    def test_mismatched_l_max(self):
        a = ylm.Rotation.from_euler_zyz(0.1, 0.2, 0.3, 2)
        b = ylm.Rotation.from_euler_zyz(0.1, 0.2, 0.3, 3)
        with pytest.raises(ArgumentError, match="l_max = 2"):
            a @ b

    def test_non_finite_angles(self):
        with pytest.raises(ArgumentError, match="finite"):
            ylm.Rotation.from_euler_zyz(np.nan, 0, 0, 2)
