//! Analytic lights projected exactly onto real SH, and lighting analysis (the optimal
//! linear direction and the dominant directional light of an SH environment).
//!
//! Every light returns the coefficients (n,) = ((l_max+1)²,) of *unit* radiance (or unit
//! intensity for the delta light); colours are a per-channel scale, see [`coloured`].
//! Directions are in ylm's frame (docs/CONVENTIONS.md, rows "Frame", "Direction ↔ angles"),
//! need not be unit length, and a zero or non-finite direction is an error.
//!
//! # Zonal lights about an axis (addition theorem)
//!
//! A light symmetric about the unit axis $\mathbf d$, with zonal coefficients $k_{l0}$ about
//! $+z$, has
//!
//! $$ c_{lm} = \sqrt{\frac{4\pi}{2l+1}}\;k_{l0}\;y_l^m(\mathbf d) $$
//!
//! by the addition theorem $\sum_m y_l^m(\mathbf a)y_l^m(\mathbf b) = \frac{2l+1}{4\pi}
//! P_l(\mathbf a\cdot\mathbf b)$ (\[1\] §"Zonal harmonics"; [`zonal_to_direction`]).
//!
//! - **Directional** (a delta of unit intensity): $c_{lm} = y_l^m(\mathbf d)$.
//! - **Cone / cap** of half-angle $\alpha$ and radiance 1:
//!   $k_{l0} = 2\pi\sqrt{\tfrac{2l+1}{4\pi}}\,J_l$ with $J_l = \int_{\cos\alpha}^1 P_l(t)\,dt$,
//!   $J_0 = 1 - \cos\alpha$ and, for $l \ge 1$,
//!   $J_l = \frac{P_{l-1}(x) - P_{l+1}(x)}{2l+1} = \frac{(1-x^2)\,P_l'(x)}{l(l+1)}$ at
//!   $x = \cos\alpha$ (Legendre's equation integrated once). ylm evaluates the second form,
//!   with $1 - x^2 = \sin^2\alpha$ and $P_l'$ from $P_l' = l P_{l-1} + x P_{l-1}'$: the first
//!   form loses $\log_{10}(1/\alpha^2)$ digits to cancellation for small caps, the second none.
//! - **Sphere light** of radius $r$ at $\mathbf c$, seen from the origin: the cap of
//!   $\sin\alpha = r/|\mathbf c|$ about $\mathbf c$.
//! - **Hemisphere** (sky/ground step): `top` where $\omega\cdot\mathbf u > 0$, `bottom`
//!   below: `bottom` × ambient + (`top` − `bottom`) × cap($\pi/2$).
//!
//! # Lighting analysis (\[1\] §"Optimal linear direction", §"Extracting a directional light")
//!
//! The $l = 1$ band of $f$ is the linear function $\mathbf v\cdot\omega$ with, with the
//! Condon–Shortley phase ($y_1^{1} \propto -x$, $y_1^{-1} \propto -y$, $y_1^0 \propto z$),
//! $\mathbf v \propto (-c_{1,1}, -c_{1,-1}, c_{1,0})$, and without it
//! $\mathbf v \propto (c_{1,1}, c_{1,-1}, c_{1,0})$; its direction is the optimal linear
//! direction. The dominant light is the delta light of intensity $I$ in that direction that
//! best fits the bands $l \ge 1$ in the L2 sense, plus a constant ambient radiance $A$:
//! $I = \sum_{l\ge1,m} c_{lm}y_l^m(\mathbf d) / \sum_{l\ge1,m} y_l^m(\mathbf d)^2$ and
//! $A = (c_{00} - I\,y_0^0)/\sqrt{4\pi}$.
//!
//! # DirectXMath
//!
//! [`Normalization::DirectXMath`] reproduces `XMSHEvalDirectionalLight` \[2\] (scale
//! $\pi/\sum_{l\le L}\hat a_l\frac{2l+1}{4\pi}$, $\hat a_l$ the clamped-cosine factors; for
//! $1 \le l_{max} \le 5$, DirectXMath's whole range (orders 2–6), this is its `CosWtInt`). DirectXMath's cone and
//! sphere lights carry other scale factors (its cone light is scaled by $1/\sin^2\alpha$);
//! ylm's are unit radiance. `XMSHEvalHemisphereLight` is the *linear* sky/ground interpolant
//! (degrees ≤ 1 only), provided here, unscaled, as [`hemisphere_linear`].
//!
//! # References
//! 1. P.-P. Sloan, "Stupid Spherical Harmonics (SH) Tricks", GDC 2008.
//! 2. Microsoft DirectXMath, SHMath `DirectXSH.cpp` (`XMSHEvalDirectionalLight`,
//!    `XMSHEvalConeLight`, `XMSHEvalSphericalLight`, `XMSHEvalHemisphereLight`).
//! 3. R. Ramamoorthi, P. Hanrahan, "An efficient representation for irradiance environment
//!    maps", SIGGRAPH 2001, eq. 9 (the clamped-cosine factors).

use crate::convolution::{funk_hecke, ZonalKernel};
use crate::error::{CoreError, Result};
use crate::index::count;
use crate::parallel::Threads;
use crate::product::{check_channels, check_coeffs, check_finite};
use crate::sh::ShEval;
use std::f64::consts::PI;

/// How a directional light is scaled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Normalization {
    /// A delta light of unit intensity: $c_{lm} = y_l^m(\mathbf d)$.
    #[default]
    UnitIntensity,
    /// DirectXMath's `XMSHEvalDirectionalLight`: scaled by [`directxmath_scale`] so that a
    /// white Lambertian surface facing the light exits radiance 1 (through the degree-
    /// $l_{max}$ irradiance, see the module docs).
    DirectXMath,
}

/// The unit vector of `dir`.
///
/// # Errors
/// [`CoreError::NonFinite`] or [`CoreError::ZeroDirection`] (row 0).
pub fn unit_direction(dir: [f64; 3], what: &'static str) -> Result<[f64; 3]> {
    if !dir.iter().all(|v| v.is_finite()) {
        return Err(CoreError::NonFinite { what, row: 0 });
    }
    let s = dir[0].abs().max(dir[1].abs()).max(dir[2].abs());
    if s < f64::MIN_POSITIVE {
        return Err(CoreError::ZeroDirection { row: 0 });
    }
    let (x, y, z) = (dir[0] / s, dir[1] / s, dir[2] / s);
    let r = (x * x + y * y + z * z).sqrt();
    Ok([x / r, y / r, z / r])
}

/// $y_l^m(\mathbf d)$, (n,).
fn eval_dir(d: [f64; 3], l_max: usize, cs_phase: bool) -> Result<Vec<f64>> {
    let plan = ShEval::<f64>::new(l_max, cs_phase, false)?;
    let mut y = vec![0.0; count(l_max)];
    plan.eval_xyz_into(&d, &mut y, None, Threads::Count(1))?;
    Ok(y)
}

/// Rotate the zonal function with coefficients `k_l0` about $+z$ (l_max + 1 or more
/// entries) to the axis `dir`: $c_{lm} = \sqrt{4\pi/(2l+1)}\,k_{l0}\,y_l^m(\mathbf d)$.
///
/// # Shapes
/// `k_l0`: (≥ l_max + 1,); returns (n,) = ((l_max+1)²,).
///
/// # Errors
/// [`CoreError::ShapeMismatch`] if `k_l0` is too short; direction errors as
/// [`unit_direction`]; [`CoreError::LMaxOutOfRange`].
pub fn zonal_to_direction(k_l0: &[f64], dir: [f64; 3], l_max: usize, cs_phase: bool) -> Result<Vec<f64>> {
    if k_l0.len() <= l_max {
        return Err(CoreError::ShapeMismatch {
            what: "k_l0",
            expected: format!("at least l_max + 1 = {} zonal coefficients", l_max + 1),
            got: format!("{}", k_l0.len()),
        });
    }
    check_finite("k_l0", k_l0, 1)?;
    let d = unit_direction(dir, "direction")?;
    let mut y = eval_dir(d, l_max, cs_phase)?;
    for l in 0..=l_max {
        let s = funk_hecke(l) * k_l0[l];
        y[l * l..count(l)].iter_mut().for_each(|v| *v *= s);
    }
    Ok(y)
}

/// DirectXMath's directional-light scale $s = \pi / \sum_{l=0}^{l_{max}} \hat a_l (2l+1)/(4\pi)$
/// with $\hat a_l$ the clamped-cosine factors ($\frac14 + \frac12 + \frac5{16}$ for
/// $l_{max} = 2$, so $s = 16\pi/17$); tends to $\pi$ as $l_{max} \to \infty$.
pub fn directxmath_scale(l_max: usize) -> f64 {
    let a = ZonalKernel::clamped_cosine(l_max);
    let sum: f64 = a.a_hat().iter().enumerate().map(|(l, a)| a * (2 * l + 1) as f64 / (4.0 * PI)).sum();
    PI / sum
}

/// A directional (delta) light from `dir`: $c_{lm} = s\,y_l^m(\mathbf d)$, $s = 1$ or
/// [`directxmath_scale`].
///
/// # Shapes
/// Returns (n,) = ((l_max+1)²,).
///
/// # Errors
/// Direction errors as [`unit_direction`]; [`CoreError::LMaxOutOfRange`].
pub fn directional(dir: [f64; 3], l_max: usize, cs_phase: bool, normalization: Normalization) -> Result<Vec<f64>> {
    let d = unit_direction(dir, "direction")?;
    let mut y = eval_dir(d, l_max, cs_phase)?;
    if normalization == Normalization::DirectXMath {
        let s = directxmath_scale(l_max);
        y.iter_mut().for_each(|v| *v *= s);
    }
    Ok(y)
}

/// $J_l = \int_{\cos\alpha}^1 P_l(t)\,dt$, $l = 0..=l_{max}$, from $\cos\alpha$ and
/// $\sin\alpha \ge 0$ (module docs, "Cone / cap").
fn cap_legendre_integrals(cos_a: f64, sin_a: f64, l_max: usize) -> Vec<f64> {
    let x = cos_a;
    let s2 = sin_a * sin_a;
    let mut j = vec![0.0; l_max + 1];
    // 1 - x, without cancellation near x = 1
    j[0] = if x > 0.0 { s2 / (1.0 + x) } else { 1.0 - x };
    let (mut p1, mut p2, mut dp1) = (1.0, 0.0, 0.0); // P_{l-1}, P_{l-2}, P_{l-1}'
    for (l, jl) in j.iter_mut().enumerate().skip(1) {
        let lf = l as f64;
        let dp = lf * p1 + x * dp1; // P_l' = l P_{l-1} + x P_{l-1}'
        *jl = s2 * dp / (lf * (lf + 1.0));
        let p = ((2.0 * lf - 1.0) * x * p1 - (lf - 1.0) * p2) / lf; // Bonnet
        p2 = p1;
        p1 = p;
        dp1 = dp;
    }
    j
}

/// Zonal coefficients $k_{l0}$ (about $+z$) of the cap of unit radiance with the given
/// $\cos\alpha$, $\sin\alpha$.
fn cap_zonal(cos_a: f64, sin_a: f64, l_max: usize) -> Vec<f64> {
    cap_legendre_integrals(cos_a, sin_a, l_max)
        .into_iter()
        .enumerate()
        .map(|(l, j)| 2.0 * PI * j / funk_hecke(l))
        .collect()
}

/// Zonal coefficients $k_{l0}$ about $+z$ of a cap of unit radiance and half-angle
/// `half_angle` $\in (0, \pi]$: $k_{l0} = 2\pi\sqrt{(2l+1)/4\pi}\int_{\cos\alpha}^1 P_l$.
///
/// # Shapes
/// Returns (l_max + 1,).
///
/// # Errors
/// [`CoreError::InvalidArgument`] for a half-angle outside $(0, \pi]$ or not finite.
pub fn cap_zonal_coefficients(half_angle: f64, l_max: usize) -> Result<Vec<f64>> {
    check_half_angle(half_angle)?;
    crate::sh::check_l_max(l_max as i64)?;
    Ok(cap_zonal(half_angle.cos(), half_angle.sin().abs(), l_max))
}

fn check_half_angle(half_angle: f64) -> Result<()> {
    if !(half_angle.is_finite() && half_angle > 0.0 && half_angle <= PI) {
        return Err(CoreError::InvalidArgument {
            name: "half_angle",
            message: format!("half_angle = {half_angle}; expected a cap radius in (0, pi] radians"),
        });
    }
    Ok(())
}

/// A cone light: radiance 1 inside the cap of angular radius `half_angle` $\in (0, \pi]$
/// about `dir` (unit radiance, not DirectXMath's $1/\sin^2\alpha$-scaled cone).
///
/// # Shapes
/// Returns (n,) = ((l_max+1)²,).
///
/// # Errors
/// As [`cap_zonal_coefficients`] and [`unit_direction`].
pub fn cone(dir: [f64; 3], half_angle: f64, l_max: usize, cs_phase: bool) -> Result<Vec<f64>> {
    let k = cap_zonal_coefficients(half_angle, l_max)?;
    zonal_to_direction(&k, dir, l_max, cs_phase)
}

/// A spherical light of unit radiance, radius `radius`, centred at `center`, as seen from
/// the origin: the cap about `center` with $\sin\alpha = r/|\mathbf c|$ (and
/// $\cos\alpha = \sqrt{(|\mathbf c| - r)(|\mathbf c| + r)}/|\mathbf c|$, accurate for
/// grazing and for distant spheres).
///
/// # Shapes
/// Returns (n,) = ((l_max+1)²,).
///
/// # Errors
/// [`CoreError::InvalidArgument`] unless `radius` is finite and > 0 and the origin is
/// outside the sphere ($|\mathbf c| > r$); [`CoreError::NonFinite`] for `center`.
pub fn sphere(center: [f64; 3], radius: f64, l_max: usize, cs_phase: bool) -> Result<Vec<f64>> {
    if !(radius.is_finite() && radius > 0.0) {
        return Err(CoreError::InvalidArgument {
            name: "radius",
            message: format!("radius = {radius}; expected a finite radius > 0"),
        });
    }
    if !center.iter().all(|v| v.is_finite()) {
        return Err(CoreError::NonFinite { what: "sphere centre", row: 0 });
    }
    let s = center[0].abs().max(center[1].abs()).max(center[2].abs());
    let dist = if s > 0.0 {
        s * ((center[0] / s).powi(2) + (center[1] / s).powi(2) + (center[2] / s).powi(2)).sqrt()
    } else {
        0.0
    };
    if dist <= radius {
        return Err(CoreError::InvalidArgument {
            name: "center",
            message: format!(
                "the origin is inside the sphere light (|center| = {dist} <= radius = {radius}); \
                 a sphere light must be seen from outside"
            ),
        });
    }
    crate::sh::check_l_max(l_max as i64)?;
    let sin_a = radius / dist;
    let cos_a = ((dist - radius) * (dist + radius)).sqrt() / dist;
    zonal_to_direction(&cap_zonal(cos_a, sin_a, l_max), center, l_max, cs_phase)
}

/// A hemisphere (sky/ground) light: radiance `top` where $\omega\cdot\mathbf u > 0$ and
/// `bottom` where $\omega\cdot\mathbf u < 0$, a step at the horizon (for DirectXMath's
/// smooth interpolant see [`hemisphere_linear`]).
///
/// # Shapes
/// Returns (n,) = ((l_max+1)²,).
///
/// # Errors
/// [`CoreError::NonFinite`] for `top`/`bottom`; direction errors as [`unit_direction`].
pub fn hemisphere(up: [f64; 3], top: f64, bottom: f64, l_max: usize, cs_phase: bool) -> Result<Vec<f64>> {
    check_radiances(top, bottom)?;
    crate::sh::check_l_max(l_max as i64)?;
    let mut k = cap_zonal(0.0, 1.0, l_max);
    k.iter_mut().for_each(|v| *v *= top - bottom);
    k[0] += bottom * (4.0 * PI).sqrt();
    zonal_to_direction(&k, up, l_max, cs_phase)
}

fn check_radiances(top: f64, bottom: f64) -> Result<()> {
    if !top.is_finite() {
        return Err(CoreError::NonFinite { what: "top radiance", row: 0 });
    }
    if !bottom.is_finite() {
        return Err(CoreError::NonFinite { what: "bottom radiance", row: 0 });
    }
    Ok(())
}

/// The linear sky/ground light $L(\omega) = \text{bottom} + (\text{top} - \text{bottom})
/// \frac{1 + \omega\cdot\mathbf u}{2}$ (the light `D3DXSHEvalHemisphereLight` describes;
/// degrees ≤ 1 only, higher coefficients are zero), without DirectXMath's extra scale
/// factors: $c_{00} = \sqrt{4\pi}\,\frac{\text{top}+\text{bottom}}2$,
/// $c_{1m} = \frac{\text{top}-\text{bottom}}2\,\frac{4\pi}3\,y_1^m(\mathbf u)$
/// (from $\omega\cdot\mathbf u = \frac{4\pi}3\sum_m y_1^m(\mathbf u)\,y_1^m(\omega)$).
///
/// # Shapes
/// Returns (n,) = ((l_max+1)²,).
///
/// # Errors
/// As [`hemisphere`].
pub fn hemisphere_linear(up: [f64; 3], top: f64, bottom: f64, l_max: usize, cs_phase: bool) -> Result<Vec<f64>> {
    check_radiances(top, bottom)?;
    crate::sh::check_l_max(l_max as i64)?;
    let mut k = vec![0.0; l_max + 1];
    k[0] = (4.0 * PI).sqrt() * (top + bottom) / 2.0;
    if l_max >= 1 {
        // (1 + t)/2 has k_10 = 2π sqrt(3/4π) ∫ t²/2 dt = 2π sqrt(3/4π)/3
        k[1] = (top - bottom) * 2.0 * PI * (3.0 / (4.0 * PI)).sqrt() / 3.0;
    }
    zonal_to_direction(&k, up, l_max, cs_phase)
}

/// Constant radiance 1: $c_{00} = \sqrt{4\pi}$, all else zero.
///
/// # Shapes
/// Returns (n,) = ((l_max+1)²,).
pub fn ambient(l_max: usize) -> Vec<f64> {
    let mut c = vec![0.0; count(l_max)];
    c[0] = (4.0 * PI).sqrt();
    c
}

/// Colour a unit light: $c_{i,ch} = c_i\,\text{colour}_{ch}$.
///
/// # Shapes
/// `coeffs`: (n,); `colour`: (C,); returns (n, C) row-major.
///
/// # Errors
/// [`CoreError::InvalidArgument`] for an empty colour, [`CoreError::NonFinite`].
pub fn coloured(coeffs: &[f64], colour: &[f64]) -> Result<Vec<f64>> {
    check_channels(colour.len())?;
    check_finite("colour", colour, 1)?;
    Ok(coeffs.iter().flat_map(|c| colour.iter().map(move |k| c * k)).collect())
}

/// Channel weights: `None` is 1 for every channel.
fn weights(channel_weights: Option<&[f64]>, channels: usize) -> Result<Vec<f64>> {
    match channel_weights {
        None => Ok(vec![1.0; channels]),
        Some(w) => {
            if w.len() != channels {
                return Err(CoreError::ShapeMismatch {
                    what: "channel_weights",
                    expected: format!("({channels},), one weight per channel"),
                    got: format!("({},)", w.len()),
                });
            }
            check_finite("channel weight", w, 1)?;
            Ok(w.to_vec())
        }
    }
}

/// Sloan's optimal linear direction \[1\]: the unit direction of the (channel-weighted)
/// $l = 1$ band, $\mathbf v = \sum_{ch} w_{ch}\,\mathbf v_{ch}$ with
/// $\mathbf v_{ch} = (-c_{1,1}, -c_{1,-1}, c_{1,0})$ with the Condon–Shortley phase and
/// $(c_{1,1}, c_{1,-1}, c_{1,0})$ without. For RGB pass e.g. the luminance weights
/// (0.2126, 0.7152, 0.0722); `None` weighs all channels 1.
///
/// # Shapes
/// `coeffs`: $((l_{max}+1)^2, C)$ row-major; `channel_weights`: (C,).
///
/// # Errors
/// [`CoreError::InvalidArgument`] if `l_max < 1`, `channels = 0`, or the weighted $l = 1$
/// band is zero (no direction); [`CoreError::ShapeMismatch`]; [`CoreError::NonFinite`].
pub fn optimal_linear_direction(
    coeffs: &[f64],
    l_max: usize,
    channels: usize,
    cs_phase: bool,
    channel_weights: Option<&[f64]>,
) -> Result<[f64; 3]> {
    check_channels(channels)?;
    if l_max < 1 {
        return Err(CoreError::InvalidArgument {
            name: "l_max",
            message: "the optimal linear direction needs the l = 1 band (l_max >= 1), got l_max = 0".into(),
        });
    }
    check_coeffs("coefficients", coeffs, l_max, channels)?;
    check_finite("coefficient", coeffs, channels)?;
    let w = weights(channel_weights, channels)?;
    let c = channels;
    let s = if cs_phase { -1.0 } else { 1.0 };
    let mut v = [0.0; 3];
    for (ch, w) in w.iter().enumerate() {
        // flat indices 1, 2, 3 = (1,-1), (1,0), (1,1)
        v[0] += w * s * coeffs[3 * c + ch];
        v[1] += w * s * coeffs[c + ch];
        v[2] += w * coeffs[2 * c + ch];
    }
    if v.iter().all(|x| x.abs() < f64::MIN_POSITIVE) {
        return Err(CoreError::InvalidArgument {
            name: "coefficients",
            message: "the (weighted) l = 1 band is zero, so there is no linear direction".into(),
        });
    }
    unit_direction(v, "l = 1 band")
}

/// The dominant directional light of an SH environment (see [`dominant_light`]).
#[derive(Debug, Clone, PartialEq)]
pub struct DominantLight {
    /// Unit direction towards the light: the optimal linear direction.
    pub direction: [f64; 3],
    /// (C,): intensity of the delta light per channel (as [`directional`] with
    /// [`Normalization::UnitIntensity`]; divide by [`directxmath_scale`] for a DirectXMath
    /// light colour).
    pub colour: Vec<f64>,
    /// (C,): the constant radiance that, added to the delta light, matches $c_{00}$.
    pub ambient: Vec<f64>,
}

/// Extract a directional light plus ambient from SH lighting (\[1\], "Extracting a
/// directional light"): the direction is [`optimal_linear_direction`]; per channel the
/// intensity $I$ minimises $\sum_{l=1}^{l_{max}}\sum_m (c_{lm} - I\,y_l^m(\mathbf d))^2$, so
/// $I = \sum_{l\ge1,m} c_{lm}\,y_l^m(\mathbf d) / \sum_{l\ge1,m} y_l^m(\mathbf d)^2$ (the
/// denominator is $((l_{max}+1)^2 - 1)/4\pi$); the ambient radiance is
/// $A = (c_{00} - I\,y_0^0)/\sqrt{4\pi}$. For input that *is* `I` × directional + `A` ×
/// ambient this recovers d, I and A exactly (to rounding).
///
/// # Shapes
/// `coeffs`: $((l_{max}+1)^2, C)$ row-major; `channel_weights`: (C,) (see
/// [`optimal_linear_direction`]).
///
/// # Errors
/// As [`optimal_linear_direction`].
pub fn dominant_light(
    coeffs: &[f64],
    l_max: usize,
    channels: usize,
    cs_phase: bool,
    channel_weights: Option<&[f64]>,
) -> Result<DominantLight> {
    let d = optimal_linear_direction(coeffs, l_max, channels, cs_phase, channel_weights)?;
    let y = eval_dir(d, l_max, cs_phase)?;
    let c = channels;
    let den: f64 = y[1..].iter().map(|v| v * v).sum();
    let mut colour = vec![0.0; c];
    for (i, yi) in y.iter().enumerate().skip(1) {
        for (ch, col) in colour.iter_mut().enumerate() {
            *col += coeffs[i * c + ch] * yi;
        }
    }
    colour.iter_mut().for_each(|v| *v /= den);
    let sqrt_4pi = (4.0 * PI).sqrt();
    let ambient = (0..c).map(|ch| (coeffs[ch] - colour[ch] * y[0]) / sqrt_4pi).collect();
    Ok(DominantLight { direction: d, colour, ambient })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::RingGrid;
    use crate::eval_xyz;

    /// Exact quadratures and closed forms of O(1) values.
    const EXACT: f64 = 1e-13;

    fn directions(n: usize, seed: u64) -> Vec<[f64; 3]> {
        let mut s = seed;
        let mut u = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        (0..n).map(|_| [u(), u(), u()]).collect()
    }

    fn max_abs(a: &[f64], b: &[f64]) -> f64 {
        assert_eq!(a.len(), b.len());
        a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
    }

    /// $\int_{\text{cap}} y_l^m\,d\omega$ over the cap $\omega\cdot\mathbf d \ge 1 - h$
    /// ($h = 1 - \cos\alpha$, passed directly to keep small caps accurate), by quadrature in
    /// the cap's own frame: $\omega = u\mathbf d + \sqrt{1-u^2}(\cos\phi\,\mathbf e_1 +
    /// \sin\phi\,\mathbf e_2)$, Gauss–Legendre in $u$ and uniform in $\phi$, evaluating
    /// $y_l^m$ with `eval_xyz`. $y_l^m$ restricted to the cap integrates over $\phi$ to a
    /// polynomial of degree $\le l$ in $u$, so the rule is exact: independent of the Legendre
    /// integrals and of the addition theorem.
    fn cap_quadrature(d: [f64; 3], h: f64, l_max: usize, cs: bool) -> Vec<f64> {
        let d = unit_direction(d, "d").unwrap();
        let a = if d[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
        let dot = a[0] * d[0] + a[1] * d[1] + a[2] * d[2];
        let e1 = unit_direction([a[0] - dot * d[0], a[1] - dot * d[1], a[2] - dot * d[2]], "e1").unwrap();
        let e2 = [d[1] * e1[2] - d[2] * e1[1], d[2] * e1[0] - d[0] * e1[2], d[0] * e1[1] - d[1] * e1[0]];
        let (x, w) = crate::quadrature::gauss_legendre(l_max / 2 + 3);
        let n_phi = l_max + 3;
        let mut pts = Vec::new();
        let mut wts = Vec::new();
        for (x, w) in x.iter().zip(&w) {
            let v = h * (1.0 + x) / 2.0; // 1 - u in [0, h]
            let (u, s) = (1.0 - v, (v * (2.0 - v)).max(0.0).sqrt());
            for j in 0..n_phi {
                let (sp, cp) = (2.0 * PI * j as f64 / n_phi as f64).sin_cos();
                for c in 0..3 {
                    pts.push(u * d[c] + s * (cp * e1[c] + sp * e2[c]));
                }
                wts.push(w * h / 2.0 * 2.0 * PI / n_phi as f64);
            }
        }
        let n = count(l_max);
        let y = eval_xyz(&pts, l_max, cs, Threads::Count(1)).unwrap();
        (0..n).map(|i| wts.iter().enumerate().map(|(p, w)| w * y[p * n + i]).sum()).collect()
    }

    #[test]
    fn cone_matches_cap_quadrature() {
        let l_max = 12;
        for cs in [true, false] {
            for (t, d) in directions(4, 7).into_iter().enumerate() {
                for alpha in [0.05, 0.6, PI / 2.0, 2.5, PI] {
                    let c = cone(d, alpha, l_max, cs).unwrap();
                    let q = cap_quadrature(d, 2.0 * (alpha / 2.0).sin().powi(2), l_max, cs);
                    let e = max_abs(&c, &q);
                    assert!(e < EXACT, "cs={cs} dir {t} alpha={alpha}: {e:e}");
                }
            }
        }
        // tiny caps keep full relative accuracy (no cancellation in ∫ P_l)
        let (d, alpha) = ([0.2, -0.3, 0.9], 1e-4);
        let c = cone(d, alpha, 20, true).unwrap();
        let q = cap_quadrature(d, 2.0 * (alpha / 2.0).sin().powi(2), 20, true);
        let scale = q.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(max_abs(&c, &q) < 1e-13 * scale, "{:e} of {scale:e}", max_abs(&c, &q));
        // the whole sphere is the ambient light
        assert!(max_abs(&cone(d, PI, 6, true).unwrap(), &ambient(6)) < EXACT);
    }

    #[test]
    fn sphere_light_is_the_subtended_cap() {
        for cs in [true, false] {
            for d in directions(3, 11) {
                let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                let center = [3.0 * d[0] / r, 3.0 * d[1] / r, 3.0 * d[2] / r];
                let s = sphere(center, 1.0, 10, cs).unwrap();
                // sin α = 1/3: 1 - cos α = 1 - sqrt(8)/3
                let q = cap_quadrature(d, 1.0 - 8f64.sqrt() / 3.0, 10, cs);
                assert!(max_abs(&s, &q) < EXACT, "{:e}", max_abs(&s, &q));
                let c = cone(d, (1.0f64 / 3.0).asin(), 10, cs).unwrap();
                assert!(max_abs(&s, &c) < EXACT);
            }
        }
        assert!(matches!(sphere([0.0, 0.0, 1.0], 1.0, 2, true), Err(CoreError::InvalidArgument { name: "center", .. })));
        assert!(matches!(sphere([0.0, 0.0, 2.0], 0.0, 2, true), Err(CoreError::InvalidArgument { name: "radius", .. })));
        assert!(matches!(sphere([0.0, 0.0, 0.0], 1.0, 2, true), Err(CoreError::InvalidArgument { .. })));
    }

    #[test]
    fn hemisphere_lights_match_quadrature() {
        let l_max = 9;
        for cs in [true, false] {
            for d in directions(3, 5) {
                let (top, bottom) = (2.5, -0.75);
                let h = hemisphere(d, top, bottom, l_max, cs).unwrap();
                let up = cap_quadrature(d, 1.0, l_max, cs);
                let down = cap_quadrature([-d[0], -d[1], -d[2]], 1.0, l_max, cs);
                let q: Vec<f64> = up.iter().zip(&down).map(|(u, v)| top * u + bottom * v).collect();
                assert!(max_abs(&h, &q) < EXACT, "{:e}", max_abs(&h, &q));
                // the linear interpolant, on an exact grid (it is a degree-1 polynomial)
                let lin = hemisphere_linear(d, top, bottom, l_max, cs).unwrap();
                let grid = RingGrid::gauss_legendre(l_max + 2, 2 * l_max + 4).unwrap();
                let dirs = grid.directions();
                let w = grid.sample_weights();
                let n = count(l_max);
                let y = eval_xyz(&dirs, l_max, cs, Threads::Count(1)).unwrap();
                let u = unit_direction(d, "d").unwrap();
                let q: Vec<f64> = (0..n)
                    .map(|i| {
                        (0..w.len())
                            .map(|p| {
                                let t = u[0] * dirs[3 * p] + u[1] * dirs[3 * p + 1] + u[2] * dirs[3 * p + 2];
                                w[p] * (bottom + (top - bottom) * (1.0 + t) / 2.0) * y[p * n + i]
                            })
                            .sum()
                    })
                    .collect();
                assert!(max_abs(&lin, &q) < EXACT, "{:e}", max_abs(&lin, &q));
            }
            let flat = hemisphere([0.0, 1.0, 0.0], 1.0, 1.0, 4, cs).unwrap();
            assert!(max_abs(&flat, &ambient(4)) < EXACT);
        }
    }

    #[test]
    fn directional_and_directxmath_normalisation() {
        assert!((directxmath_scale(2) - 16.0 * PI / 17.0).abs() < EXACT);
        assert!((directxmath_scale(1) - 4.0 * PI / 3.0).abs() < EXACT);
        for cs in [true, false] {
            for d in directions(3, 3) {
                let u = unit_direction(d, "d").unwrap();
                for l_max in 0..=8 {
                    let y = eval_xyz(&u, l_max, cs, Threads::Count(1)).unwrap();
                    let c = directional(d, l_max, cs, Normalization::UnitIntensity).unwrap();
                    assert!(max_abs(&c, &y) < EXACT);
                    // exit radiance of a white Lambertian surface facing the light:
                    // (1/π) Σ_l â_l Σ_m c_lm y_lm(d) = 1
                    let c = directional(d, l_max, cs, Normalization::DirectXMath).unwrap();
                    let a = ZonalKernel::clamped_cosine(l_max);
                    let e: f64 = (0..count(l_max))
                        .map(|i| a.a_hat()[(i as f64).sqrt() as usize] * c[i] * y[i])
                        .sum::<f64>()
                        / PI;
                    assert!((e - 1.0).abs() < EXACT, "cs={cs} l_max={l_max}: {e}");
                }
            }
        }
    }

    #[test]
    fn zonal_to_direction_along_z_is_the_identity_on_m0() {
        let k = [0.5, -1.0, 2.0, 0.25];
        let c = zonal_to_direction(&k, [0.0, 0.0, 5.0], 3, true).unwrap();
        for (i, v) in c.iter().enumerate() {
            let (l, m) = crate::index::lm(i);
            let want = if m == 0 { k[l as usize] } else { 0.0 };
            assert!((v - want).abs() < EXACT, "i={i}");
        }
        assert!(matches!(zonal_to_direction(&k, [0.0, 0.0, 1.0], 4, true), Err(CoreError::ShapeMismatch { .. })));
    }

    #[test]
    fn dominant_light_recovers_directional_plus_ambient() {
        let l_max = 4;
        let c = 3;
        let lum = [0.2126, 0.7152, 0.0722];
        for cs in [true, false] {
            for d in directions(5, 17) {
                let u = unit_direction(d, "d").unwrap();
                let (colour, amb) = ([1.5, 0.5, 2.0], [0.1, 0.3, -0.2]);
                let sun = coloured(&directional(d, l_max, cs, Normalization::UnitIntensity).unwrap(), &colour).unwrap();
                let sky = coloured(&ambient(l_max), &amb).unwrap();
                let env: Vec<f64> = sun.iter().zip(&sky).map(|(a, b)| a + b).collect();
                let dl = dominant_light(&env, l_max, c, cs, Some(&lum)).unwrap();
                assert!(max_abs(&dl.direction, &u) < EXACT, "{:?} vs {u:?}", dl.direction);
                assert!(max_abs(&dl.colour, &colour) < EXACT, "{:?}", dl.colour);
                assert!(max_abs(&dl.ambient, &amb) < EXACT, "{:?}", dl.ambient);
                let o = optimal_linear_direction(&env, l_max, c, cs, None).unwrap();
                assert!(max_abs(&o, &u) < EXACT);
                // the wrong phase convention mirrors x and y
                let w = optimal_linear_direction(&env, l_max, c, !cs, None).unwrap();
                assert!(max_abs(&w, &[-u[0], -u[1], u[2]]) < EXACT);
            }
        }
    }

    #[test]
    fn bad_inputs_are_typed_errors() {
        assert!(matches!(directional([0.0; 3], 2, true, Normalization::UnitIntensity), Err(CoreError::ZeroDirection { .. })));
        assert!(matches!(cone([f64::NAN, 0.0, 1.0], 0.5, 2, true), Err(CoreError::NonFinite { .. })));
        for a in [0.0, -0.1, 3.5, f64::NAN] {
            assert!(matches!(cone([0.0, 0.0, 1.0], a, 2, true), Err(CoreError::InvalidArgument { name: "half_angle", .. })));
        }
        assert!(matches!(hemisphere([0.0, 0.0, 1.0], f64::INFINITY, 0.0, 2, true), Err(CoreError::NonFinite { .. })));
        let amb = ambient(2);
        assert!(matches!(optimal_linear_direction(&amb, 2, 1, true, None), Err(CoreError::InvalidArgument { name: "coefficients", .. })));
        assert!(matches!(optimal_linear_direction(&amb[..1], 0, 1, true, None), Err(CoreError::InvalidArgument { name: "l_max", .. })));
        assert!(matches!(dominant_light(&amb, 2, 1, true, Some(&[1.0, 2.0])), Err(CoreError::ShapeMismatch { .. })));
        assert!(matches!(dominant_light(&amb, 3, 1, true, None), Err(CoreError::ShapeMismatch { .. })));
        assert!(coloured(&amb, &[]).is_err());
    }
}
