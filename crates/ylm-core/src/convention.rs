//! Conversions between ylm's real SH coefficients and the conventions of peer libraries:
//! pyshtools, healpy / ducc0, e3nn, sphericart; the Condon–Shortley phase; the +z / +y up
//! frames. Pure maths, no I/O (the files are `ylm convert`'s, in `crates/ylm-cli`).
//!
//! # ylm's side (docs/CONVENTIONS.md)
//! Coefficients are `(n, C)` row-major `f64`, `n = (l_max+1)²`, flat index $i = l(l+1)+m$,
//! channel index fastest; they describe $f_k(\mathbf r) = \sum_i c_{ik}\,y_i(\mathbf r)$ with
//! ylm's orthonormal real harmonics ($m<0$ the sine family), with the Condon–Shortley phase
//! when `cs_phase` is true, in the right-handed frame with $+z$ up.
//!
//! # The peers
//!
//! | Peer | Layout (per channel) | Basis | Here |
//! |---|---|---|---|
//! | pyshtools `cilm` | `(2, L+1, L+1)`: `[0,l,m]` cosine ($m\ge0$), `[1,l,m]` sine ($m\ge1$) | $\bar P_l^m(\cos\theta)\{\cos,\sin\}m\phi$, `'4pi'`, `'ortho'`, `'schmidt'`, `'unnorm'`; `csphase=1` (no CS, default) or `-1` | [`to_pyshtools`], [`from_pyshtools`] |
//! | healpy / ducc0 `alm` | complex `(n_alm,)`, $m \ge 0$ only, index $m(2L+1-m)/2 + l$ | orthonormal complex $Y_l^m$ with the CS phase, real field $a_{l,-m} = (-1)^m\bar a_{lm}$ | [`to_healpy`], [`from_healpy`] |
//! | e3nn | `(n,)`, ylm's order | real, no CS, polar axis $y$: $Y^{e3nn}_i(x,y,z) = y_i(z,x,y)$; `integral`, `component`, `norm` | [`to_e3nn`], [`from_e3nn`] |
//! | sphericart | `(n,)`, ylm's order | ylm's basis without the CS phase | [`to_sphericart`], [`from_sphericart`] |
//!
//! Every function here is a fixed linear map per degree (a diagonal scale, a sign, or an
//! exact rotation), so each pair `to_x` / `from_x` round-trips to rounding: the diagonal maps
//! to within one or two ulps per coefficient (a product and a quotient by the same factor),
//! the e3nn rotation to a few ulps of the band's norm.
//!
//! # References
//! 1. SHTOOLS, "Real spherical harmonics" (docs/pages/mydoc/real-spherical-harmonics.md):
//!    normalisations, `csphase`, the `cilm[i, l, m]` layout; `pyshtools.expand.MakeGridPoint`.
//! 2. healpy `healpy.sphtfunc.Alm.getidx` ($m(2L+1-m)/2 + l$); ducc0 `ducc0.sht` docstrings
//!    ("alm ... healpy order"); Górski et al. 2005, ApJ 622, 759, eq. 3 (the complex basis).
//! 3. e3nn `e3nn.o3.spherical_harmonics` / e3nn-jax `e3nn_jax.spherical_harmonics`
//!    (`normalization`: `'integral'` $\int Y^2 = 1$, `'component'` $\lVert Y^l\rVert^2 = 2l+1$,
//!    `'norm'` $\lVert Y^l\rVert = 1$); the axis order is e3nn's choice of $y$ as the polar
//!    axis, checked in `python/tests/test_conventions.py` against e3nn-jax itself.
//! 4. sphericart, `docs/src/maths.rst` (real harmonics without the CS phase), pinned by
//!    `python/tests/test_sh_oracles.py::test_against_sphericart`.

use crate::error::{CoreError, Result};
use crate::rotation::Rotation;
use crate::Threads;
use std::f64::consts::PI;

/// Degree $l \ge 0$ and order $m$ of every flat index below $(l_{max}+1)^2$, in order.
fn lm_iter(l_max: usize) -> impl Iterator<Item = (usize, i64)> {
    (0..=l_max).flat_map(|l| (-(l as i64)..=l as i64).map(move |m| (l, m)))
}

/// $(-1)^m$.
#[inline]
fn parity(m: i64) -> f64 {
    if m % 2 == 0 {
        1.0
    } else {
        -1.0
    }
}

/// Check `coeffs` is `(n, C)` for `l_max` and finite.
fn check_real(coeffs: &[f64], l_max: usize, channels: usize, what: &'static str) -> Result<()> {
    crate::sh::check_l_max(l_max as i64)?;
    let n = crate::count(l_max);
    if channels == 0 || coeffs.len() != n * channels {
        return Err(CoreError::ShapeMismatch {
            what,
            expected: format!("({n}, C) with C >= 1 for l_max = {l_max}"),
            got: format!("{} values for {channels} channel(s)", coeffs.len()),
        });
    }
    check_finite(coeffs, channels, what)
}

/// A NaN or infinity is a [`CoreError::NonFinite`] naming its row (the first axis).
fn check_finite(values: &[f64], row_len: usize, what: &'static str) -> Result<()> {
    match crate::error::first_non_finite(values) {
        Some(k) => Err(CoreError::NonFinite { what, row: k / row_len.max(1) }),
        None => Ok(()),
    }
}

// -------------------------------------------------------------------------------------------
// Condon–Shortley phase
// -------------------------------------------------------------------------------------------

/// Change the Condon–Shortley phase of `(n, C)` coefficients in place: multiply every
/// $m \ne 0$ coefficient with odd $m$ by $-1$ when `from != to` (docs/CONVENTIONS.md,
/// "Condon–Shortley phase": the two bases differ by $(-1)^m$). Exact (sign flips only).
///
/// # Errors
/// [`CoreError::ShapeMismatch`] unless `coeffs.len() == (l_max+1)² · channels`;
/// [`CoreError::NonFinite`] for NaN or infinity (the row is the flat index).
pub fn set_cs_phase(coeffs: &mut [f64], l_max: usize, channels: usize, from: bool, to: bool) -> Result<()> {
    check_real(coeffs, l_max, channels, "coefficients")?;
    if from != to {
        flip_odd_m(coeffs, l_max, channels);
    }
    Ok(())
}

fn flip_odd_m(coeffs: &mut [f64], l_max: usize, c: usize) {
    for (i, (_, m)) in lm_iter(l_max).enumerate() {
        if m % 2 != 0 {
            for v in &mut coeffs[i * c..(i + 1) * c] {
                *v = -*v;
            }
        }
    }
}

/// sphericart's coefficients (its `SphericalHarmonics` basis: ylm's order and normalisation
/// **without** the CS phase; reference 4) from ylm's. Shape `(n, C)` in and out.
///
/// # Errors
/// As [`set_cs_phase`].
pub fn to_sphericart(coeffs: &[f64], l_max: usize, channels: usize, cs_phase: bool) -> Result<Vec<f64>> {
    let mut out = coeffs.to_vec();
    set_cs_phase(&mut out, l_max, channels, cs_phase, false)?;
    Ok(out)
}

/// ylm's coefficients (phase `cs_phase`) from sphericart's; the inverse of [`to_sphericart`].
///
/// # Errors
/// As [`set_cs_phase`].
pub fn from_sphericart(coeffs: &[f64], l_max: usize, channels: usize, cs_phase: bool) -> Result<Vec<f64>> {
    let mut out = coeffs.to_vec();
    set_cs_phase(&mut out, l_max, channels, false, cs_phase)?;
    Ok(out)
}

// -------------------------------------------------------------------------------------------
// pyshtools
// -------------------------------------------------------------------------------------------

/// pyshtools' normalisations of the real harmonics (reference 1).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PyshNorm {
    /// `'4pi'` (geodesy, pyshtools' default): $\int Y_{lm}^2\,d\omega = 4\pi$.
    FourPi,
    /// `'ortho'`: $\int Y_{lm}^2\,d\omega = 1$ (ylm's).
    Ortho,
    /// `'schmidt'` (semi-normalised): $\int Y_{lm}^2\,d\omega = 4\pi/(2l+1)$.
    Schmidt,
    /// `'unnorm'`: $Y_{lm} = P_l^m(\cos\theta)\{\cos, \sin\}(m\phi)$, no factor at all.
    /// Limited to $l \le$ [`UNNORM_L_MAX`].
    Unnorm,
}

impl PyshNorm {
    /// pyshtools' name: `4pi`, `ortho`, `schmidt`, `unnorm`.
    pub fn name(self) -> &'static str {
        match self {
            PyshNorm::FourPi => "4pi",
            PyshNorm::Ortho => "ortho",
            PyshNorm::Schmidt => "schmidt",
            PyshNorm::Unnorm => "unnorm",
        }
    }

    /// Parse pyshtools' name.
    ///
    /// # Errors
    /// [`CoreError::InvalidArgument`] naming the four accepted names.
    pub fn parse(s: &str) -> Result<Self> {
        Ok(match s {
            "4pi" => PyshNorm::FourPi,
            "ortho" => PyshNorm::Ortho,
            "schmidt" => PyshNorm::Schmidt,
            "unnorm" => PyshNorm::Unnorm,
            _ => {
                return Err(CoreError::InvalidArgument {
                    name: "normalization",
                    message: format!("expected '4pi', 'ortho', 'schmidt' or 'unnorm' (pyshtools' names), got {s:?}"),
                })
            }
        })
    }
}

/// The largest degree of the `'unnorm'` normalisation: the factor
/// $s_{lm} = \sqrt{(2-\delta_{m0})(2l+1)/4\pi}\,\sqrt{(l-m)!/(l+m)!}$ between the
/// unnormalised and the orthonormal coefficients spans $\sqrt{(2l)!}^{\pm1}$ at $m = l$:
/// $\sqrt{300!} \approx 1.8\times10^{307}$ at $l = 150$ (its inverse $5.6\times10^{-308}$ still
/// a normal `f64`), while $\sqrt{302!} \approx 5\times10^{309}$ overflows at $l = 151$. Above, the
/// conversion is refused ([`CoreError::LMaxOutOfRange`]) rather than written as 0 or ∞.
/// (The unnormalised functions themselves, $P_l^l \sim (2l-1)!!$, overflow f64 at about the
/// same degree, so no unnormalised expansion beyond it is usable in f64 anyway.)
pub const UNNORM_L_MAX: usize = 150;

/// $\sqrt{(l-m)!/(l+m)!}$ for $m = 0..=l$, by the ratio recurrence
/// $q_m = q_{m-1}/\sqrt{(l+m)(l-m+1)}$ (no factorial is formed, so nothing overflows before
/// the result itself; relative error below $2m\varepsilon$).
fn sqrt_factorial_ratios(l: usize) -> Vec<f64> {
    let mut q = Vec::with_capacity(l + 1);
    let mut v = 1.0f64;
    q.push(v);
    for m in 1..=l {
        v /= (((l + m) * (l - m + 1)) as f64).sqrt();
        q.push(v);
    }
    q
}

/// Factors $s_{lm}$, $m = 0..=l$, with pyshtools coefficient $= s_{lm}\times$ ylm's
/// orthonormal coefficient (same phase): $Y^{norm}_{lm} = y_{lm}/s_{lm}$.
fn pysh_factors(l: usize, norm: PyshNorm) -> Vec<f64> {
    let four_pi = 4.0 * PI;
    match norm {
        PyshNorm::Ortho => vec![1.0; l + 1],
        PyshNorm::FourPi => vec![1.0 / four_pi.sqrt(); l + 1],
        PyshNorm::Schmidt => vec![((2 * l + 1) as f64 / four_pi).sqrt(); l + 1],
        PyshNorm::Unnorm => {
            let base = ((2 * l + 1) as f64 / four_pi).sqrt();
            sqrt_factorial_ratios(l)
                .into_iter()
                .enumerate()
                .map(|(m, q)| if m == 0 { base * q } else { std::f64::consts::SQRT_2 * base * q })
                .collect()
        }
    }
}

fn check_pysh_l_max(l_max: usize, norm: PyshNorm) -> Result<()> {
    if norm == PyshNorm::Unnorm && l_max > UNNORM_L_MAX {
        return Err(CoreError::LMaxOutOfRange {
            l_max: l_max as i64,
            limit: UNNORM_L_MAX,
            hint: "pyshtools' 'unnorm' factors sqrt((l+m)!/(l-m)!) overflow f64 above l = 150; use '4pi', 'ortho' or 'schmidt'",
        });
    }
    Ok(())
}

/// pyshtools `cilm` arrays from ylm's coefficients.
///
/// - `coeffs`: `(n, C)` row-major f64, ylm's convention with phase `cs_phase`.
/// - `norm`, `pysh_cs`: pyshtools' `normalization` and `csphase` (`pysh_cs = true` is
///   `csphase=-1`, the CS phase included; pyshtools' default `csphase=1` is `false`).
/// - Returns `(C, 2, L+1, L+1)` row-major f64 (for one channel, the `(2, L+1, L+1)` array
///   that `pyshtools.SHCoeffs.from_array(cilm, normalization=..., csphase=...)` takes):
///   `cilm[k,0,l,m]` the coefficient of $\bar P_l^m\cos m\phi$ ($m \ge 0$),
///   `cilm[k,1,l,m]` of $\bar P_l^m\sin m\phi$ ($m \ge 1$); `cilm[k,1,l,0]` and every
///   $m > l$ entry are 0 (reference 1).
///
/// The map is $\text{cilm}[0,l,m] = \sigma_m s_{lm} c_{l,m}$,
/// $\text{cilm}[1,l,m] = \sigma_m s_{lm} c_{l,-m}$ with $\sigma_m = (-1)^m$ if the two
/// phases differ, else 1, and $s_{lm}$ $= 1$ (`ortho`), $1/\sqrt{4\pi}$ (`4pi`),
/// $\sqrt{(2l+1)/4\pi}$ (`schmidt`), $\sqrt{(2-\delta_{m0})(2l+1)/4\pi}\sqrt{(l-m)!/(l+m)!}$
/// (`unnorm`): with ylm's orthonormal $y_{lm}$, pyshtools' $Y_{lm} = y_{lm}/s_{lm}$.
///
/// # Errors
/// [`CoreError::ShapeMismatch`], [`CoreError::NonFinite`]; [`CoreError::LMaxOutOfRange`] for
/// `unnorm` above [`UNNORM_L_MAX`].
pub fn to_pyshtools(coeffs: &[f64], l_max: usize, channels: usize, cs_phase: bool, norm: PyshNorm, pysh_cs: bool) -> Result<Vec<f64>> {
    check_real(coeffs, l_max, channels, "coefficients")?;
    check_pysh_l_max(l_max, norm)?;
    let (c, w) = (channels, l_max + 1);
    let mut out = vec![0.0; c * 2 * w * w];
    for l in 0..=l_max {
        let s = pysh_factors(l, norm);
        for m in 0..=l {
            let f = s[m] * if cs_phase != pysh_cs { parity(m as i64) } else { 1.0 };
            let cos_i = l * (l + 1) + m;
            let sin_i = l * (l + 1) - m;
            for k in 0..c {
                out[((k * 2) * w + l) * w + m] = f * coeffs[cos_i * c + k];
                if m > 0 {
                    out[((k * 2 + 1) * w + l) * w + m] = f * coeffs[sin_i * c + k];
                }
            }
        }
    }
    Ok(out)
}

/// ylm's coefficients `(n, C)` (phase `cs_phase`) from pyshtools `cilm` arrays
/// `(C, 2, L+1, L+1)` (see [`to_pyshtools`], whose inverse this is: the same factors
/// divided out). `l_max` is `L`.
///
/// # Errors
/// [`CoreError::ShapeMismatch`] for another length; [`CoreError::NonFinite`] (the row is
/// the flat element index divided by L+1, i.e. `(k, i, l)` flattened);
/// [`CoreError::InvalidArgument`] if an entry that has no harmonic (`cilm[k,1,l,0]`, or
/// `m > l`) is not zero, a sign that the array is not in pyshtools' layout;
/// [`CoreError::LMaxOutOfRange`] for `unnorm` above [`UNNORM_L_MAX`].
pub fn from_pyshtools(cilm: &[f64], l_max: usize, channels: usize, norm: PyshNorm, pysh_cs: bool, cs_phase: bool) -> Result<Vec<f64>> {
    crate::sh::check_l_max(l_max as i64)?;
    let (c, w) = (channels, l_max + 1);
    if c == 0 || cilm.len() != c * 2 * w * w {
        return Err(CoreError::ShapeMismatch {
            what: "pyshtools cilm",
            expected: format!("(C, 2, {w}, {w}) with C >= 1 for l_max = {l_max}"),
            got: format!("{} values for {c} channel(s)", cilm.len()),
        });
    }
    check_finite(cilm, w, "pyshtools cilm")?;
    check_pysh_l_max(l_max, norm)?;
    for k in 0..c {
        for i in 0..2 {
            for l in 0..w {
                for m in 0..w {
                    let v = cilm[((k * 2 + i) * w + l) * w + m];
                    if v != 0.0 && (m > l || (i == 1 && m == 0)) {
                        return Err(CoreError::InvalidArgument {
                            name: "cilm",
                            message: format!(
                                "cilm[{k}, {i}, {l}, {m}] = {v:e} but has no harmonic ({}); expected 0 as in pyshtools' layout (2, L+1, L+1): [0,l,m] cosine for 0 <= m <= l, [1,l,m] sine for 1 <= m <= l",
                                if m > l { "m > l" } else { "there is no sine term for m = 0" }
                            ),
                        });
                    }
                }
            }
        }
    }
    let mut out = vec![0.0; crate::count(l_max) * c];
    for l in 0..=l_max {
        let s = pysh_factors(l, norm);
        for m in 0..=l {
            let sg = if cs_phase != pysh_cs { parity(m as i64) } else { 1.0 };
            for k in 0..c {
                out[(l * (l + 1) + m) * c + k] = sg * cilm[((k * 2) * w + l) * w + m] / s[m];
                if m > 0 {
                    out[(l * (l + 1) - m) * c + k] = sg * cilm[((k * 2 + 1) * w + l) * w + m] / s[m];
                }
            }
        }
    }
    Ok(out)
}

// -------------------------------------------------------------------------------------------
// healpy / ducc0
// -------------------------------------------------------------------------------------------

/// Number of healpy $a_{lm}$ ($0 \le m \le l \le L$): $(L+1)(L+2)/2$.
pub const fn n_alm(l_max: usize) -> usize {
    (l_max + 1) * (l_max + 2) / 2
}

/// healpy's index of $a_{lm}$, $m(2L+1-m)/2 + l$ (`healpy.Alm.getidx`; m-major, reference 2).
pub const fn alm_index(l_max: usize, l: usize, m: usize) -> usize {
    m * (2 * l_max + 1 - m) / 2 + l
}

/// The `L` with [`n_alm`]`(L) == n`, if any.
pub fn l_max_of_n_alm(n: usize) -> Option<usize> {
    // (L+1)(L+2) = 2n: L ≈ sqrt(2n) - 1.5, then correct
    let mut l = ((2.0 * n as f64).sqrt() - 1.5).max(0.0) as usize;
    while n_alm(l) < n {
        l += 1;
    }
    while l > 0 && n_alm(l) > n {
        l -= 1;
    }
    (n_alm(l) == n && n > 0).then_some(l)
}

/// healpy / ducc0 complex $a_{lm}$ of the real functions ylm's coefficients describe.
///
/// - `coeffs`: `(n, C)` row-major f64, ylm's convention with phase `cs_phase`.
/// - Returns `(C, n_alm, 2)` row-major f64: the real and imaginary parts of the
///   `(C, n_alm)` complex128 array healpy and ducc0 take (`np.ndarray.view(np.complex128)`
///   of it), $m \ge 0$ only, index [`alm_index`].
///
/// Their basis is the orthonormal complex $Y_l^m = N_{lm}P_l^m(\cos\theta)e^{im\phi}$ with the
/// CS phase and $a_{l,-m} = (-1)^m\bar a_{lm}$ for a real field, so with ylm's CS basis
/// (docs/CONVENTIONS.md, "Transforms")
/// $a_{l0} = c_{l0}$, $a_{lm} = (c_{l,m} - i\,c_{l,-m})/\sqrt2$ for $m > 0$:
/// $2\,\mathrm{Re}(a_{lm}Y_l^m) = c_{l,m}y_{l,m} + c_{l,-m}y_{l,-m}$.
///
/// # Errors
/// [`CoreError::ShapeMismatch`], [`CoreError::NonFinite`].
pub fn to_healpy(coeffs: &[f64], l_max: usize, channels: usize, cs_phase: bool) -> Result<Vec<f64>> {
    check_real(coeffs, l_max, channels, "coefficients")?;
    let (c, na) = (channels, n_alm(l_max));
    let mut out = vec![0.0; c * na * 2];
    let r = std::f64::consts::FRAC_1_SQRT_2;
    for l in 0..=l_max {
        for m in 0..=l {
            let sg = if cs_phase { 1.0 } else { parity(m as i64) };
            let j = alm_index(l_max, l, m);
            for k in 0..c {
                let o = (k * na + j) * 2;
                if m == 0 {
                    out[o] = coeffs[l * (l + 1) * c + k];
                } else {
                    out[o] = sg * r * coeffs[(l * (l + 1) + m) * c + k];
                    out[o + 1] = -sg * r * coeffs[(l * (l + 1) - m) * c + k];
                }
            }
        }
    }
    Ok(out)
}

/// ylm's coefficients `(n, C)` (phase `cs_phase`) from healpy / ducc0 $a_{lm}$ given as
/// `(C, n_alm, 2)` f64 (real, imaginary), the inverse of [`to_healpy`]:
/// $c_{l0} = \mathrm{Re}\,a_{l0}$, $c_{l,m} = \sqrt2\,\mathrm{Re}\,a_{lm}$,
/// $c_{l,-m} = -\sqrt2\,\mathrm{Im}\,a_{lm}$.
///
/// A real field has real $a_{l0}$; an imaginary part is the imaginary function
/// $i\,\mathrm{Im}(a_{l0})Y_l^0$, which real coefficients cannot hold. It is refused when
/// $\lvert\mathrm{Im}\,a_{l0}\rvert >$ `m0_imag_tol` $\times \max_{lm}\lvert a_{lm}\rvert$ (per
/// channel) and dropped otherwise; pass `f64::INFINITY` to always drop it. healpy's
/// `map2alm` of a real map gives exact zeros there.
///
/// # Errors
/// [`CoreError::ShapeMismatch`], [`CoreError::NonFinite`]; [`CoreError::InvalidArgument`]
/// naming (l, channel) for an imaginary $a_{l0}$ beyond the tolerance.
pub fn from_healpy(alm: &[f64], l_max: usize, channels: usize, cs_phase: bool, m0_imag_tol: f64) -> Result<Vec<f64>> {
    crate::sh::check_l_max(l_max as i64)?;
    let (c, na) = (channels, n_alm(l_max));
    if c == 0 || alm.len() != c * na * 2 {
        return Err(CoreError::ShapeMismatch {
            what: "healpy alm",
            expected: format!("(C, {na}) complex with C >= 1 for l_max = {l_max} (n_alm = (l_max+1)(l_max+2)/2)"),
            got: format!("{} complex values for {c} channel(s)", alm.len() / 2),
        });
    }
    check_finite(alm, na * 2, "healpy alm (channel)")?;
    if m0_imag_tol.is_nan() || m0_imag_tol < 0.0 {
        return Err(CoreError::InvalidArgument { name: "m0_imag_tol", message: format!("expected a tolerance >= 0, got {m0_imag_tol}") });
    }
    for k in 0..c {
        let ch = &alm[k * na * 2..(k + 1) * na * 2];
        let scale = ch.chunks_exact(2).map(|z| z[0].hypot(z[1])).fold(0.0, f64::max);
        for l in 0..=l_max {
            let im = ch[alm_index(l_max, l, 0) * 2 + 1];
            if im.abs() > m0_imag_tol * scale {
                return Err(CoreError::InvalidArgument {
                    name: "alm",
                    message: format!(
                        "Im a_({l},0) = {im:e} in channel {k}, above {m0_imag_tol:e} × max|a_lm| = {:e}; a real field has real m = 0 coefficients (a_l,-m = (-1)^m conj(a_lm))",
                        m0_imag_tol * scale
                    ),
                });
            }
        }
    }
    let mut out = vec![0.0; crate::count(l_max) * c];
    let s2 = std::f64::consts::SQRT_2;
    for l in 0..=l_max {
        for m in 0..=l {
            let sg = if cs_phase { 1.0 } else { parity(m as i64) };
            let j = alm_index(l_max, l, m);
            for k in 0..c {
                let (re, im) = (alm[(k * na + j) * 2], alm[(k * na + j) * 2 + 1]);
                if m == 0 {
                    out[l * (l + 1) * c + k] = re;
                } else {
                    out[(l * (l + 1) + m) * c + k] = sg * s2 * re;
                    out[(l * (l + 1) - m) * c + k] = -sg * s2 * im;
                }
            }
        }
    }
    Ok(out)
}

// -------------------------------------------------------------------------------------------
// e3nn
// -------------------------------------------------------------------------------------------

/// e3nn's normalisations (reference 3); the argument `normalization` of
/// `e3nn.o3.spherical_harmonics` (default `'integral'`) and `e3nn_jax.spherical_harmonics`
/// (default `'component'`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum E3nnNorm {
    /// `'integral'`: $\int (Y^e_{lm})^2\,d\omega = 1$, orthonormal as ylm.
    Integral,
    /// `'component'`: $\sum_m (Y^e_{lm})^2 = 2l+1$, i.e. $Y^e = \sqrt{4\pi}\,y$.
    Component,
    /// `'norm'`: $\sum_m (Y^e_{lm})^2 = 1$, i.e. $Y^e = \sqrt{4\pi/(2l+1)}\,y$.
    Norm,
}

impl E3nnNorm {
    /// e3nn's name.
    pub fn name(self) -> &'static str {
        match self {
            E3nnNorm::Integral => "integral",
            E3nnNorm::Component => "component",
            E3nnNorm::Norm => "norm",
        }
    }

    /// Parse e3nn's name.
    ///
    /// # Errors
    /// [`CoreError::InvalidArgument`] naming the three accepted names.
    pub fn parse(s: &str) -> Result<Self> {
        Ok(match s {
            "integral" => E3nnNorm::Integral,
            "component" => E3nnNorm::Component,
            "norm" => E3nnNorm::Norm,
            _ => {
                return Err(CoreError::InvalidArgument {
                    name: "normalization",
                    message: format!("expected 'integral', 'component' or 'norm' (e3nn's names), got {s:?}"),
                })
            }
        })
    }

    /// e3nn coefficient $= $ factor $\times$ orthonormal coefficient, degree `l`.
    fn factor(self, l: usize) -> f64 {
        match self {
            E3nnNorm::Integral => 1.0,
            E3nnNorm::Component => 1.0 / (4.0 * PI).sqrt(),
            E3nnNorm::Norm => ((2 * l + 1) as f64 / (4.0 * PI)).sqrt(),
        }
    }
}

/// The matrix $P$ of e3nn's axis order, $P(x, y, z) = (z, x, y)$:
/// $Y^{e3nn}_i(\mathbf r) = y_i^{\text{no CS}}(P\mathbf r)$ (scaled by the normalisation).
/// A cyclic permutation, $\det P = +1$: a proper rotation (by 120° about $(1,1,1)$).
pub const E3NN_AXES: [[f64; 3]; 3] = [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];

fn transpose(r: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    [[r[0][0], r[1][0], r[2][0]], [r[0][1], r[1][1], r[2][1]], [r[0][2], r[1][2], r[2][2]]]
}

/// e3nn coefficients from ylm's: `(n, C)` in and out, both in ylm's flat order (e3nn
/// concatenates the irreps $0, 1, \ldots, L$, each $m = -l..=l$; the coefficients of
/// $f = Y^{e3nn}\cdot e$ for e3nn's `(N, n)` output $Y^{e3nn}$).
///
/// $f(\mathbf r) = \sum_i e_i\,Y^e_i(\mathbf r) = g(P\mathbf r)$ with $g = \sum_i e_i\,y_i$, i.e.
/// $f$ is $g$ rotated actively by $P^{-1}$ (docs/CONVENTIONS.md, "Rotation"), so
/// $e = D(P)\,c^{\text{no CS}}$ band by band ([`crate::rotation::Rotation`]), then scaled per
/// degree by the normalisation.
///
/// # Errors
/// [`CoreError::ShapeMismatch`], [`CoreError::NonFinite`], [`CoreError::LMaxOutOfRange`].
pub fn to_e3nn(coeffs: &[f64], l_max: usize, channels: usize, cs_phase: bool, norm: E3nnNorm) -> Result<Vec<f64>> {
    check_real(coeffs, l_max, channels, "coefficients")?;
    let rot = Rotation::from_matrix(E3NN_AXES, l_max, cs_phase)?;
    let mut e = rot.apply(coeffs, channels, Threads::All)?;
    if cs_phase {
        flip_odd_m(&mut e, l_max, channels);
    }
    scale_bands(&mut e, l_max, channels, |l| norm.factor(l));
    Ok(e)
}

/// ylm's coefficients (phase `cs_phase`) from e3nn's, the inverse of [`to_e3nn`]:
/// $c = D(P^\top)\,e/\text{factor}$.
///
/// # Errors
/// As [`to_e3nn`].
pub fn from_e3nn(e: &[f64], l_max: usize, channels: usize, norm: E3nnNorm, cs_phase: bool) -> Result<Vec<f64>> {
    check_real(e, l_max, channels, "e3nn coefficients")?;
    let mut x = e.to_vec();
    scale_bands(&mut x, l_max, channels, |l| 1.0 / norm.factor(l));
    if cs_phase {
        flip_odd_m(&mut x, l_max, channels);
    }
    let rot = Rotation::from_matrix(transpose(&E3NN_AXES), l_max, cs_phase)?;
    rot.apply(&x, channels, Threads::All)
}

fn scale_bands(x: &mut [f64], l_max: usize, c: usize, f: impl Fn(usize) -> f64) {
    for l in 0..=l_max {
        let s = f(l);
        if s != 1.0 {
            for v in &mut x[l * l * c..(l + 1) * (l + 1) * c] {
                *v *= s;
            }
        }
    }
}

// -------------------------------------------------------------------------------------------
// Frames
// -------------------------------------------------------------------------------------------

/// The matrix $M$ taking engine $(x, y, z)$ ($+y$ up, right-handed) to ylm's $(x, -z, y)$
/// (docs/CONVENTIONS.md, "Frame").
pub const ENGINE_TO_YLM: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]];

/// Turn `(n, C)` coefficients from ylm's $+z$-up frame to the $+y$-up engine frame:
/// $\sum_i d_i\,y_i(\mathbf e) = \sum_i c_i\,y_i(M\mathbf e)$ for every engine direction
/// $\mathbf e$, i.e. $d = D(M^\top)c$ (the same turn as `ylm light --up y` and
/// `ylm_io::export::z_up_to_y_up_band`). Exact up to rounding, any `l_max`.
///
/// # Errors
/// [`CoreError::ShapeMismatch`], [`CoreError::NonFinite`], [`CoreError::LMaxOutOfRange`].
pub fn z_up_to_y_up(coeffs: &[f64], l_max: usize, channels: usize, cs_phase: bool) -> Result<Vec<f64>> {
    check_real(coeffs, l_max, channels, "coefficients")?;
    Rotation::from_matrix(transpose(&ENGINE_TO_YLM), l_max, cs_phase)?.apply(coeffs, channels, Threads::All)
}

/// The inverse of [`z_up_to_y_up`]: $c = D(M)\,d$.
///
/// # Errors
/// As [`z_up_to_y_up`].
pub fn y_up_to_z_up(coeffs: &[f64], l_max: usize, channels: usize, cs_phase: bool) -> Result<Vec<f64>> {
    check_real(coeffs, l_max, channels, "coefficients")?;
    Rotation::from_matrix(ENGINE_TO_YLM, l_max, cs_phase)?.apply(coeffs, channels, Threads::All)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sh::eval_xyz;

    fn random(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (0..n)
            .map(|_| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
            })
            .collect()
    }

    fn dirs(k: usize) -> Vec<[f64; 3]> {
        random(3 * k, 99)
            .chunks_exact(3)
            .map(|v| {
                let r = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                [v[0] / r, v[1] / r, v[2] / r]
            })
            .collect()
    }

    fn eval(c: &[f64], l_max: usize, cs: bool, r: [f64; 3]) -> f64 {
        let y = eval_xyz(&r, l_max, cs, Threads::Count(1)).unwrap();
        y.iter().zip(c).map(|(a, b)| a * b).sum()
    }

    fn max_rel(a: &[f64], b: &[f64]) -> f64 {
        let s = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        a.iter().zip(b).fold(0.0f64, |m, (x, y)| m.max((x - y).abs())) / s
    }

    fn factorial(n: usize) -> f64 {
        (1..=n).map(|k| k as f64).product()
    }

    /// Unnormalised $P_l^m(z)$, no CS phase, closed forms for l <= 3.
    fn p_closed(l: usize, m: usize, z: f64) -> f64 {
        let s = (1.0 - z * z).sqrt();
        match (l, m) {
            (0, 0) => 1.0,
            (1, 0) => z,
            (1, 1) => s,
            (2, 0) => 0.5 * (3.0 * z * z - 1.0),
            (2, 1) => 3.0 * z * s,
            (2, 2) => 3.0 * s * s,
            (3, 0) => 0.5 * (5.0 * z * z * z - 3.0 * z),
            (3, 1) => 1.5 * (5.0 * z * z - 1.0) * s,
            (3, 2) => 15.0 * z * s * s,
            (3, 3) => 15.0 * s * s * s,
            _ => unreachable!(),
        }
    }

    #[test]
    fn unnorm_factors_match_factorials_and_closed_forms() {
        for l in 0..=3 {
            let q = sqrt_factorial_ratios(l);
            for m in 0..=l {
                let want = (factorial(l - m) / factorial(l + m)).sqrt();
                assert!((q[m] - want).abs() <= 1e-15 * want, "l = {l}, m = {m}");
            }
        }
        // a random l <= 3 function through the 'unnorm' coefficients, evaluated by the
        // closed-form P_l^m, equals ylm's evaluation
        let l_max = 3;
        let c = random(16, 1);
        for &cs in &[false, true] {
            for &pcs in &[false, true] {
                let cilm = to_pyshtools(&c, l_max, 1, cs, PyshNorm::Unnorm, pcs).unwrap();
                for r in dirs(20) {
                    let (z, phi) = (r[2], r[1].atan2(r[0]));
                    let mut f = 0.0;
                    for l in 0..=l_max {
                        for m in 0..=l {
                            let p = p_closed(l, m, z) * if pcs { parity(m as i64) } else { 1.0 };
                            f += cilm[l * 4 + m] * p * (m as f64 * phi).cos();
                            f += cilm[16 + l * 4 + m] * p * (m as f64 * phi).sin();
                        }
                    }
                    let want = eval(&c, l_max, cs, r);
                    assert!((f - want).abs() < 1e-14, "cs {cs} pysh cs {pcs}: {f} vs {want}");
                }
            }
        }
    }

    #[test]
    fn unnorm_limit_is_representable_and_refused_beyond() {
        let s = pysh_factors(UNNORM_L_MAX, PyshNorm::Unnorm);
        let (lo, hi) = (s[UNNORM_L_MAX], 1.0 / s[UNNORM_L_MAX]);
        assert!(lo.is_normal() && hi.is_finite(), "{lo:e} {hi:e}");
        let next = pysh_factors(UNNORM_L_MAX + 1, PyshNorm::Unnorm)[UNNORM_L_MAX + 1];
        assert!(!(1.0 / next).is_finite() || !next.is_normal(), "l = 151 would still fit: {next:e}");
        let l = UNNORM_L_MAX + 1;
        let c = vec![0.0; crate::count(l)];
        assert!(matches!(to_pyshtools(&c, l, 1, true, PyshNorm::Unnorm, false), Err(CoreError::LMaxOutOfRange { limit: UNNORM_L_MAX, .. })));
        assert!(to_pyshtools(&c, l, 1, true, PyshNorm::FourPi, false).is_ok());
        // the ratio recurrence at l = 150 against a sum of logarithms
        let q = sqrt_factorial_ratios(150);
        let log_want: f64 = -(1..=300).map(|k| (k as f64).ln()).sum::<f64>() / 2.0;
        assert!((q[150].ln() - log_want).abs() < 1e-12);
    }

    #[test]
    fn pyshtools_round_trips_and_scales() {
        let l_max = 12;
        let c = random(crate::count(l_max) * 3, 2);
        for norm in [PyshNorm::FourPi, PyshNorm::Ortho, PyshNorm::Schmidt, PyshNorm::Unnorm] {
            for &(cs, pcs) in &[(true, false), (true, true), (false, false), (false, true)] {
                let cilm = to_pyshtools(&c, l_max, 3, cs, norm, pcs).unwrap();
                let back = from_pyshtools(&cilm, l_max, 3, norm, pcs, cs).unwrap();
                assert!(max_rel(&back, &c) < 4e-16, "{norm:?} {cs} {pcs}");
            }
        }
        // ortho with matching phase is a pure re-layout
        let cilm = to_pyshtools(&c, l_max, 3, false, PyshNorm::Ortho, false).unwrap();
        let w = l_max + 1;
        assert_eq!(cilm[(2 * 2 * w + 5) * w + 3], c[(5 * 6 + 3) * 3 + 2]);
        assert_eq!(cilm[((2 * 2 + 1) * w + 5) * w + 3], c[(5 * 6 - 3) * 3 + 2]);
    }

    #[test]
    fn pyshtools_bad_layouts_are_typed_errors() {
        let mut cilm = vec![0.0; 2 * 3 * 3];
        cilm[9 + 3 * 2] = 1.0; // cilm[1, 2, 0]
        assert!(matches!(from_pyshtools(&cilm, 2, 1, PyshNorm::Ortho, false, true), Err(CoreError::InvalidArgument { .. })));
        assert!(matches!(from_pyshtools(&cilm[1..], 2, 1, PyshNorm::Ortho, false, true), Err(CoreError::ShapeMismatch { .. })));
        cilm[9 + 3 * 2] = f64::NAN;
        assert!(matches!(from_pyshtools(&cilm, 2, 1, PyshNorm::Ortho, false, true), Err(CoreError::NonFinite { .. })));
        assert!(PyshNorm::parse("4PI").is_err());
        assert!(E3nnNorm::parse("integral").is_ok());
    }

    #[test]
    fn healpy_index_and_round_trip() {
        assert_eq!(alm_index(3, 0, 0), 0);
        assert_eq!(alm_index(3, 3, 0), 3);
        assert_eq!(alm_index(3, 1, 1), 4);
        assert_eq!(alm_index(3, 3, 3), n_alm(3) - 1);
        for l in 0..300 {
            assert_eq!(l_max_of_n_alm(n_alm(l)), Some(l));
            if n_alm(l) > 1 {
                assert_eq!(l_max_of_n_alm(n_alm(l) - 1), None);
            }
        }
        assert_eq!(l_max_of_n_alm(0), None);
        let l_max = 9;
        let c = random(crate::count(l_max) * 2, 3);
        for cs in [true, false] {
            let a = to_healpy(&c, l_max, 2, cs).unwrap();
            let back = from_healpy(&a, l_max, 2, cs, 0.0).unwrap();
            assert!(max_rel(&back, &c) < 4e-16);
        }
    }

    #[test]
    fn healpy_evaluates_like_ylm() {
        // f = Σ_{m>=0} (2 - δ_m0) Re(a_lm Y_lm), Y_lm = N_lm P_l^m (CS) e^{imφ}
        let l_max = 3;
        let c = random(16, 4);
        let a = to_healpy(&c, l_max, 1, true).unwrap();
        for r in dirs(20) {
            let (z, phi) = (r[2], r[1].atan2(r[0]));
            let mut f = 0.0;
            for l in 0..=l_max {
                for m in 0..=l {
                    let n = ((2 * l + 1) as f64 / (4.0 * PI) * factorial(l - m) / factorial(l + m)).sqrt();
                    let y = n * parity(m as i64) * p_closed(l, m, z);
                    let j = alm_index(l_max, l, m);
                    let (re, im) = (a[2 * j], a[2 * j + 1]);
                    let v = y * (re * (m as f64 * phi).cos() - im * (m as f64 * phi).sin());
                    f += if m == 0 { v } else { 2.0 * v };
                }
            }
            assert!((f - eval(&c, l_max, true, r)).abs() < 1e-14);
        }
    }

    #[test]
    fn healpy_imaginary_m0_is_refused() {
        let mut a = to_healpy(&[1.0, 0.5, -0.25, 2.0], 1, 1, true).unwrap();
        a[1] = 1e-3;
        let e = from_healpy(&a, 1, 1, true, 1e-10).unwrap_err();
        assert!(e.to_string().contains("Im a_(0,0)"), "{e}");
        assert!(from_healpy(&a, 1, 1, true, f64::INFINITY).is_ok());
        assert!(matches!(from_healpy(&a[2..], 1, 1, true, 0.0), Err(CoreError::ShapeMismatch { .. })));
    }

    #[test]
    fn e3nn_is_ylm_at_permuted_axes() {
        let l_max = 4;
        let c = random(crate::count(l_max), 5);
        for norm in [E3nnNorm::Integral, E3nnNorm::Component, E3nnNorm::Norm] {
            for cs in [true, false] {
                let e = to_e3nn(&c, l_max, 1, cs, norm).unwrap();
                for r in dirs(10) {
                    // e3nn's basis at r: the no-CS y at (z, x, y), times the normalisation
                    let y = eval_xyz(&[r[2], r[0], r[1]], l_max, false, Threads::Count(1)).unwrap();
                    let f: f64 = (0..y.len()).map(|i| e[i] * y[i] / norm.factor(crate::lm(i).0 as usize)).sum();
                    assert!((f - eval(&c, l_max, cs, r)).abs() < 1e-13, "{norm:?}");
                }
                let back = from_e3nn(&e, l_max, 1, norm, cs).unwrap();
                assert!(max_rel(&back, &c) < 1e-14);
            }
        }
    }

    #[test]
    fn frames_turn_the_function() {
        let l_max = 5;
        let c = random(crate::count(l_max) * 2, 6);
        for cs in [true, false] {
            let d = z_up_to_y_up(&c, l_max, 2, cs).unwrap();
            for e in dirs(10) {
                let m = [e[0], -e[2], e[1]];
                let y_e = eval_xyz(&e, l_max, cs, Threads::Count(1)).unwrap();
                let y_m = eval_xyz(&m, l_max, cs, Threads::Count(1)).unwrap();
                for k in 0..2 {
                    let fd: f64 = (0..y_e.len()).map(|i| d[i * 2 + k] * y_e[i]).sum();
                    let fc: f64 = (0..y_m.len()).map(|i| c[i * 2 + k] * y_m[i]).sum();
                    assert!((fd - fc).abs() < 1e-13);
                }
            }
            let back = y_up_to_z_up(&d, l_max, 2, cs).unwrap();
            assert!(max_rel(&back, &c) < 1e-14);
        }
    }

    #[test]
    fn sphericart_and_phase() {
        let c = random(9, 7);
        let s = to_sphericart(&c, 2, 1, true).unwrap();
        assert_eq!(s[3], -c[3]);
        assert_eq!(s[2], c[2]);
        assert_eq!(from_sphericart(&s, 2, 1, true).unwrap(), c);
        let mut bad = c.clone();
        bad[4] = f64::INFINITY;
        assert!(matches!(set_cs_phase(&mut bad, 2, 1, true, false), Err(CoreError::NonFinite { row: 4, .. })));
        assert!(matches!(to_sphericart(&c, 3, 1, true), Err(CoreError::ShapeMismatch { .. })));
    }
}
