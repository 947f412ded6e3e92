//! Evaluation of real spherical harmonics $y_l^m$ of any degree, with optional gradients.
//!
//! # Definition (docs/CONVENTIONS.md, rows "definition", "normalisation", "phase")
//!
//! Orthonormal on the unit sphere, $\int y_l^m y_{l'}^{m'} d\omega = \delta_{ll'}\delta_{mm'}$:
//!
//! $$ y_l^m = \begin{cases}
//!   \sqrt2\,K_l^m \cos(m\phi)\,P_l^m(\cos\theta) & m > 0\\
//!   \sqrt2\,K_l^{|m|} \sin(|m|\phi)\,P_l^{|m|}(\cos\theta) & m < 0\\
//!   K_l^0\,P_l^0(\cos\theta) & m = 0 \end{cases},\qquad
//!   K_l^m = \sqrt{\frac{2l+1}{4\pi}\frac{(l-|m|)!}{(l+|m|)!}} $$
//!
//! where $P_l^m$ carries the Condon–Shortley phase $(-1)^m$ when `cs_phase` is true (the
//! default, as in Green \[1\], Sloan \[2\] and DirectXMath) and not otherwise
//! (Ramamoorthi–Hanrahan, three.js, sphericart).
//!
//! # Algorithm: Cartesian, trig-free
//!
//! For a unit vector $(x, y, z)$ with $\rho = \sqrt{x^2+y^2} = \sin\theta$,
//! $\rho^m\cos m\phi = \Re (x+iy)^m =: C_m$ and $\rho^m \sin m\phi = \Im (x+iy)^m =: S_m$, so
//!
//! $$ y_l^{m} = \sigma_m\,\bar Q_l^m(z)\,C_m,\quad y_l^{-m} = \sigma_m\,\bar Q_l^m(z)\,S_m,
//!    \quad \sigma_0 = 1,\ \sigma_{m>0} = \sqrt2\,(\pm1)^m, $$
//!
//! with $\bar Q_l^m$ the polynomial part of the normalised Legendre function (see
//! [`crate::legendre`]). $C_m, S_m$ come from one complex multiplication per $m$, the
//! $\bar Q$ from the three-term recurrence in $l$, which runs row by row (all $m$ of one
//! $l$ at a time) so that the inner loops are contiguous, vectorise, and write each row
//! of the output as one contiguous run.
//!
//! Above [`Real::NATIVE_MAX`] the scaled recurrence of [`crate::legendre::scaled_column`]
//! is used instead, with $\cos m\phi, \sin m\phi$ from powers of $(x+iy)/\rho$.
//!
//! # Gradients
//!
//! The polynomial $F = \sigma_m \bar Q_l^m(z)\,C_m(x,y)$ equals $y_l^m$ on the sphere, so the
//! surface gradient of $y_l^m(\mathbf r/|\mathbf r|)$ is
//! $\nabla y = (I - \hat r\hat r^T)\,\nabla F(\hat r)\,/\,|\mathbf r|$, with
//! $\partial_x C_m = m C_{m-1}$, $\partial_y C_m = -m S_{m-1}$, $\partial_x S_m = m S_{m-1}$,
//! $\partial_y S_m = m C_{m-1}$ and $\frac{d}{dz}\bar Q_l^m = \sqrt{(l+m+1)(l-m)}\,\bar Q_l^{m+1}$.
//!
//! # Poles
//! At $\rho = 0$ the values are exact: $y_l^0 = (\pm1)^l\sqrt{(2l+1)/4\pi}$, all $m \ne 0$ zero.
//!
//! # References
//! 1. R. Green, "Spherical Harmonic Lighting: The Gritty Details", GDC 2003, §"SH functions".
//! 2. P.-P. Sloan, "Stupid Spherical Harmonics (SH) Tricks", GDC 2008, appendix A1.
//! 3. F. Bigi, G. Fraux, N. Browning, M. Ceriotti, "Fast evaluation of spherical harmonics
//!    with sphericart", J. Chem. Phys. 159 (2023) 064802 (the Cartesian formulation).

use crate::error::{CoreError, Result};
use crate::index::count;
use crate::legendre::{qmm_seeds, scaled_column, QTables, Scaled, SqrtTables};
use crate::parallel::{for_each_chunk, for_each_chunk2, Threads};
use crate::real::Real;

mod lanes;
mod rows;
mod small;
mod stream;
use lanes::{run_points, LaneScratch, LaneTables, DYN};

/// Above this l_max the row kernel beats the lane kernel (measured, see bench/RESULTS.md).
const LANES_MAX: usize = 160;

/// The largest `l_max` ylm accepts: one point at this degree is already 2 GiB of f64 output.
pub const MAX_L_MAX: usize = 16_384;

/// Check `l_max` against [`MAX_L_MAX`] (and against negative values from bindings).
pub fn check_l_max(l_max: i64) -> Result<usize> {
    if l_max < 0 || l_max as u64 > MAX_L_MAX as u64 {
        return Err(CoreError::LMaxOutOfRange {
            l_max,
            limit: MAX_L_MAX,
            hint: "l_max is the largest degree l, and (l_max+1)^2 values are produced per point",
        });
    }
    Ok(l_max as usize)
}

/// Number of output elements `n_points * per_point`, refusing sizes that cannot be allocated.
pub fn checked_len(n_points: usize, per_point: usize, what: &'static str) -> Result<usize> {
    let elements = n_points as u128 * per_point as u128;
    // isize::MAX bytes of f64 is the hard limit of any Rust or numpy allocation.
    if elements > (isize::MAX as u128) / 8 {
        return Err(CoreError::OutputTooLarge { what, elements });
    }
    Ok(elements as usize)
}

#[derive(Debug, Clone)]
enum Engine<T> {
    /// Unscaled polynomial recurrence in T (tables and σ_m).
    Native(QTables<T>, Vec<T>),
    /// Unscaled polynomial recurrence in f64, rounded to T (f32 above its native range).
    Wide(QTables<f64>, Vec<f64>),
    /// Scaled recurrence in f64 (above f64's native range).
    Scaled(SqrtTables, Vec<f64>),
}

/// How the kernels store their output (results are the same bits either way).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Stores {
    /// Streaming (non-temporal) stores when a call's output exceeds 16 MiB, ordinary stores
    /// otherwise: best when the output memory is already mapped (a reused `out` array).
    #[default]
    Auto,
    /// Always ordinary stores: best for freshly allocated output, whose first touch maps
    /// and zeroes each page (streaming stores then measured 1.5x slower).
    Cached,
}

/// A plan for evaluating all $y_l^m$, $0 \le l \le l_{max}$: it owns the recurrence tables,
/// built once, and is `Send + Sync`, so one plan serves many calls and threads.
#[derive(Debug, Clone)]
pub struct ShEval<T: Real> {
    l_max: usize,
    cs_phase: bool,
    with_grad: bool,
    stores: Stores,
    engine: Engine<T>,
}

/// Per-thread scratch of the scaled kernel.
struct ScaledScratch {
    col: Vec<f64>,
    vals: Vec<f64>,
    grad: Vec<f64>,
}

impl ScaledScratch {
    fn new(l_max: usize, grad: bool) -> Self {
        let n = count(l_max);
        ScaledScratch {
            col: vec![0.0; l_max + 2],
            vals: vec![0.0; n],
            grad: if grad { vec![0.0; 3 * n] } else { Vec::new() },
        }
    }
}

/// $\sigma_m$: 1 for m = 0, otherwise $\sqrt2$ times the phase.
#[inline(always)]
pub(crate) fn sigma(m: usize, cs_phase: bool) -> f64 {
    if m == 0 {
        1.0
    } else if cs_phase && m % 2 == 1 {
        -std::f64::consts::SQRT_2
    } else {
        std::f64::consts::SQRT_2
    }
}

impl<T: Real> ShEval<T> {
    /// Build a plan for degrees `0..=l_max`.
    ///
    /// `with_grad` also builds the derivative table needed by the `grad` outputs.
    ///
    /// # Errors
    /// [`CoreError::LMaxOutOfRange`] if `l_max > MAX_L_MAX`.
    pub fn new(l_max: usize, cs_phase: bool, with_grad: bool) -> Result<Self> {
        check_l_max(l_max as i64)?;
        let sig = |m: usize| sigma(m, cs_phase);
        let engine = if l_max <= T::NATIVE_MAX {
            Engine::Native(QTables::new(l_max, with_grad), (0..=l_max + 1).map(|m| T::of(sig(m))).collect())
        } else if l_max <= f64::NATIVE_MAX {
            Engine::Wide(QTables::new(l_max, with_grad), (0..=l_max + 1).map(sig).collect())
        } else {
            Engine::Scaled(SqrtTables::new(l_max), qmm_seeds(l_max))
        };
        Ok(ShEval { l_max, cs_phase, with_grad, stores: Stores::Auto, engine })
    }

    /// Choose how outputs are stored (see [`Stores`]); the values do not change.
    pub fn with_stores(mut self, stores: Stores) -> Self {
        self.stores = stores;
        self
    }

    pub fn l_max(&self) -> usize {
        self.l_max
    }
    pub fn cs_phase(&self) -> bool {
        self.cs_phase
    }
    /// Number of values per point, `(l_max+1)^2`.
    pub fn n(&self) -> usize {
        count(self.l_max)
    }

    /// Evaluate at Cartesian directions.
    ///
    /// # Shapes
    /// - `xyz`: (N, 3) row-major; rows need not be unit length (they are normalised);
    /// - `values`: (N, (l_max+1)²) row-major, index `i = l(l+1)+m` last;
    /// - `grad`: optional (N, 3, (l_max+1)²): $\partial/\partial x, y, z$ of
    ///   $y_l^m(\mathbf r/|\mathbf r|)$ at each input point.
    ///
    /// # Errors
    /// [`CoreError::ShapeMismatch`] for wrong lengths, [`CoreError::ZeroDirection`] or
    /// [`CoreError::NonFinite`] naming the first bad row (nothing is computed then), and
    /// [`CoreError::InvalidArgument`] for `grad` on a plan built without gradients.
    pub fn eval_xyz_into(
        &self,
        xyz: &[T],
        values: &mut [T],
        grad: Option<&mut [T]>,
        threads: Threads,
    ) -> Result<()> {
        if xyz.len() % 3 != 0 {
            return Err(CoreError::ShapeMismatch {
                what: "xyz",
                expected: "(N, 3), a length divisible by 3".into(),
                got: format!("length {}", xyz.len()),
            });
        }
        let n_points = xyz.len() / 3;
        // One branch-free pass (it vectorises); the slow search only runs on bad input.
        let tiny = T::min_positive_value();
        let ok = xyz.chunks_exact(3).fold(true, |ok, p| {
            let big = p[0].abs().max(p[1].abs()).max(p[2].abs());
            // (max ignores NaN, hence the explicit finiteness test)
            ok & p[0].is_finite() & p[1].is_finite() & p[2].is_finite() & (big >= tiny)
        });
        if !ok {
            for (row, p) in xyz.chunks_exact(3).enumerate() {
                if !(p[0].is_finite() && p[1].is_finite() && p[2].is_finite()) {
                    return Err(CoreError::NonFinite { what: "direction", row });
                }
                let big = p[0].abs().max(p[1].abs()).max(p[2].abs());
                if big < tiny {
                    return Err(CoreError::ZeroDirection { row });
                }
            }
        }
        self.run(n_points, |i| [xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]], values, grad, threads)
    }

    /// Evaluate at polar angle `theta` (colatitude, 0 at +z) and azimuth `phi` (from +x
    /// towards +y), in radians: the direction is $(\sin\theta\cos\phi, \sin\theta\sin\phi, \cos\theta)$.
    ///
    /// # Shapes
    /// `theta`, `phi`: (N,); `values`, `grad` as in [`Self::eval_xyz_into`] (the gradient is
    /// the Cartesian surface gradient at that unit vector).
    pub fn eval_angles_into(
        &self,
        theta: &[T],
        phi: &[T],
        values: &mut [T],
        grad: Option<&mut [T]>,
        threads: Threads,
    ) -> Result<()> {
        if theta.len() != phi.len() {
            return Err(CoreError::ShapeMismatch {
                what: "phi",
                expected: format!("(N,) with N = len(theta) = {}", theta.len()),
                got: format!("({},)", phi.len()),
            });
        }
        for (row, (t, p)) in theta.iter().zip(phi).enumerate() {
            if !t.is_finite() {
                return Err(CoreError::NonFinite { what: "theta", row });
            }
            if !p.is_finite() {
                return Err(CoreError::NonFinite { what: "phi", row });
            }
        }
        self.run(
            theta.len(),
            |i| {
                // Directions are formed in f64 so that an f32 pole stays an exact pole.
                let (st, ct) = theta[i].f64().sin_cos();
                let (sp, cp) = phi[i].f64().sin_cos();
                let st = if theta[i] == T::zero() { 0.0 } else { st };
                [T::of(st * cp), T::of(st * sp), T::of(ct)]
            },
            values,
            grad,
            threads,
        )
    }

    fn run<P>(
        &self,
        n_points: usize,
        point: P,
        values: &mut [T],
        grad: Option<&mut [T]>,
        threads: Threads,
    ) -> Result<()>
    where
        P: Fn(usize) -> [T; 3] + Sync,
    {
        let n = self.n();
        let want = checked_len(n_points, n, "values")?;
        if values.len() != want {
            return Err(CoreError::ShapeMismatch {
                what: "values",
                expected: format!("({n_points}, {n}) = {want} elements"),
                got: format!("{} elements", values.len()),
            });
        }
        // Stream stores when the call's whole output is far larger than the caches.
        let out_bytes = std::mem::size_of_val(values) + grad.as_deref().map_or(0, std::mem::size_of_val);
        let streaming = self.stores == Stores::Auto && out_bytes >= stream::STREAM_BYTES;
        match grad {
            None => {
                for_each_chunk(values, n, threads, |start, vals| {
                    self.points(start, vals, None, &point, streaming);
                });
            }
            Some(g) => {
                if !self.with_grad {
                    return Err(CoreError::InvalidArgument {
                        name: "grad",
                        message: "this plan was built without gradients (with_grad = false)".into(),
                    });
                }
                let gwant = checked_len(n_points, 3 * n, "gradients")?;
                if g.len() != gwant {
                    return Err(CoreError::ShapeMismatch {
                        what: "grad",
                        expected: format!("({n_points}, 3, {n}) = {gwant} elements"),
                        got: format!("{} elements", g.len()),
                    });
                }
                for_each_chunk2(values, n, g, 3 * n, threads, |start, vals, gs| {
                    self.points(start, vals, Some(gs), &point, streaming);
                });
            }
        }
        Ok(())
    }

    /// Consecutive points `start..`: dispatch once to the engine and to the best SIMD
    /// level of this CPU (pulp), then loop.
    fn points<P>(&self, start: usize, vals: &mut [T], grads: Option<&mut [T]>, point: &P, streaming: bool)
    where
        P: Fn(usize) -> [T; 3] + Sync,
    {
        let l_max = self.l_max;
        let n_points = vals.len() / self.n();
        let with_grad = grads.is_some();
        match &self.engine {
            Engine::Native(q, sigma) => {
                let t = LaneTables { q, sigma, cs_phase: self.cs_phase };
                let mut s = LaneScratch::<T>::new(l_max, with_grad);
                let f = |i: usize| point(start + i);
                dispatch_v3(LaneJob { t: &t, l_max, n_points, point: &f, vals, grads, s: &mut s, streaming });
            }
            Engine::Wide(q, sigma) => {
                let t = LaneTables { q, sigma, cs_phase: self.cs_phase };
                let mut s = LaneScratch::<f64>::new(l_max, with_grad);
                let f = |i: usize| {
                    let p = point(start + i);
                    [p[0].f64(), p[1].f64(), p[2].f64()]
                };
                dispatch_v3(LaneJob { t: &t, l_max, n_points, point: &f, vals, grads, s: &mut s, streaming });
            }
            Engine::Scaled(t, qmm) => {
                let n = self.n();
                let mut sc = ScaledScratch::new(l_max, with_grad);
                let mut grads = grads;
                for (j, row) in vals.chunks_exact_mut(n).enumerate() {
                    let p = point(start + j);
                    let p64 = [p[0].f64(), p[1].f64(), p[2].f64()];
                    let g = grads.as_deref_mut().map(|g| &mut g[j * 3 * n..(j + 1) * 3 * n]);
                    let ScaledScratch { col, vals: wv, grad: wg } = &mut sc;
                    point_scaled(t, qmm, l_max, self.cs_phase, p64, wv, g.is_some().then_some(&mut wg[..]), col);
                    narrow(wv, row);
                    if let Some(g) = g {
                        narrow(wg, g);
                    }
                }
            }
        }
    }
}

/// One call of the lane kernel over a run of points, as a pulp job: `with_simd` is inlined
/// into pulp's `#[target_feature]` entry points, so the lane loops compile to AVX2 / AVX-512
/// where the CPU has them and to SSE2 otherwise.
struct LaneJob<'a, C: Real, O: Real, F> {
    t: &'a LaneTables<'a, C>,
    l_max: usize,
    n_points: usize,
    point: &'a F,
    vals: &'a mut [O],
    grads: Option<&'a mut [O]>,
    s: &'a mut LaneScratch<C>,
    /// Stream the stores (the whole call's output is far larger than the caches).
    streaming: bool,
}

impl<C: Real, O: Real, F: Fn(usize) -> [C; 3]> pulp::WithSimd for LaneJob<'_, C, O, F> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let LaneJob { t, l_max, n_points, point, vals, grads, s, streaming } = self;
        if l_max > LANES_MAX {
            let mut rs = rows::RowScratch::<C>::new(l_max);
            let n = count(l_max);
            let mut wide = (vec![C::zero(); n], vec![C::zero(); if grads.is_some() { 3 * n } else { 0 }]);
            let cs = t.cs_phase;
            rows::run_points(t.q, l_max, cs, point, vals, grads, &mut rs, &mut wide, streaming);
            return;
        }
        // Small degrees get a kernel with l_max fixed at compile time (fully unrolled).
        macro_rules! go {
            ($fixed:expr) => {
                run_points::<C, { $fixed }, F, O>(t, l_max, n_points, point, vals, grads, s, streaming)
            };
        }
        if grads.is_none() && l_max <= small::SMALL_MAX && same_type::<C, O>() {
            let v = lanes::cast_mut::<O, C>(vals);
            macro_rules! small {
                ($l:expr) => {
                    small::run_points::<C, { $l }, F>(t, point, v, streaming)
                };
            }
            match l_max {
                0 => small!(0),
                1 => small!(1),
                2 => small!(2),
                3 => small!(3),
                4 => small!(4),
                5 => small!(5),
                6 => small!(6),
                7 => small!(7),
                8 => small!(8),
                9 => small!(9),
                10 => small!(10),
                11 => small!(11),
                12 => small!(12),
                13 => small!(13),
                14 => small!(14),
                15 => small!(15),
                _ => small!(16),
            }
            return;
        }
        match l_max {
            0 => go!(0),
            1 => go!(1),
            2 => go!(2),
            3 => go!(3),
            4 => go!(4),
            5 => go!(5),
            6 => go!(6),
            8 => go!(8),
            _ => go!(DYN),
        }
    }
}

fn same_type<A: 'static, B: 'static>() -> bool {
    std::any::TypeId::of::<A>() == std::any::TypeId::of::<B>()
}

#[inline]
fn narrow<T: Real>(src: &[f64], dst: &mut [T]) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d = T::of(*s);
    }
}

/// Normalise a direction: returns the unit vector and $1/|\mathbf r|$.
#[inline(always)]
pub(crate) fn unit<C: Real>(p: [C; 3]) -> ([C; 3], C) {
    let r2 = p[0] * p[0] + p[1] * p[1] + p[2] * p[2];
    // Fast path: r² far from overflow and underflow.
    if r2 > C::FLUSH && r2 < C::one() / C::FLUSH {
        let inv = C::one() / r2.sqrt();
        return ([p[0] * inv, p[1] * inv, p[2] * inv], inv);
    }
    // Scale first so that huge or tiny (but finite, non-zero) inputs cannot overflow.
    let s = p[0].abs().max(p[1].abs()).max(p[2].abs());
    let (x, y, z) = (p[0] / s, p[1] / s, p[2] / s);
    let r = (x * x + y * y + z * z).sqrt();
    let inv = C::one() / r;
    ([x * inv, y * inv, z * inv], inv / s)
}

/// Exact pole values $y_l^0 = (\pm1)^l\sqrt{(2l+1)/4\pi}$ (all other m are already zero).
#[inline]
pub(crate) fn pole_values<C: Real>(l_max: usize, z: C, vals: &mut [C]) {
    for l in 0..=l_max {
        let v = ((2 * l + 1) as f64 / (4.0 * std::f64::consts::PI)).sqrt();
        let v = if z < C::zero() && l % 2 == 1 { -v } else { v };
        vals[l * (l + 1)] = C::of(v);
    }
}

/// Project the raw Cartesian gradient rows onto the tangent plane and divide by |r|.
#[inline(always)]
pub(crate) fn tangential<C: Real>(u: [C; 3], inv_r: C, g: &mut [C], n: usize) {
    let (gx, rest) = g.split_at_mut(n);
    let (gy, gz) = rest.split_at_mut(n);
    // iterators, not indices: no bounds checks, so the loop vectorises along i
    for ((x, y), z) in gx.iter_mut().zip(gy.iter_mut()).zip(gz.iter_mut()) {
        let d = u[0] * *x + u[1] * *y + u[2] * *z;
        *x = (*x - u[0] * d) * inv_r;
        *y = (*y - u[1] * d) * inv_r;
        *z = (*z - u[2] * d) * inv_r;
    }
}

/// The scaled kernel for one point, in f64 (any l_max up to [`MAX_L_MAX`]).
///
/// Column by column in m, it forms $W_m(l) = \bar Q_l^m \rho^{m-1}$ ($m \ge 1$) with
/// [`scaled_column`]; then $y_l^{\pm m} = \sigma_m\,\rho\,W_m(l)\{\cos,\sin\}(m\phi)$, the
/// x/y derivatives of column m are $\sigma_m m W_m(l)\{\cdot\}((m-1)\phi)$ and the z derivative
/// of column m-1 is $\sqrt{(l+m)(l-m+1)}\,W_m(l)\,\sigma_{m-1}\{\cdot\}((m-1)\phi)$.
#[allow(clippy::too_many_arguments)]
fn point_scaled(
    t: &SqrtTables,
    qmm: &[f64],
    l_max: usize,
    cs: bool,
    p: [f64; 3],
    vals: &mut [f64],
    grad: Option<&mut [f64]>,
    col: &mut [f64],
) {
    let (u, inv_r) = unit(p);
    let [x, y, z] = u;
    let n = count(l_max);
    let rho = x.hypot(y);
    let (ux, uy) = if rho > 0.0 { (x / rho, y / rho) } else { (1.0, 0.0) };
    let mut grad = grad;
    if let Some(g) = grad.as_deref_mut() {
        g.fill(0.0);
    }
    // m = 0: Q̄_l^0(z), no power of rho.
    scaled_column(0, l_max, z, Scaled::new(qmm[0]), t, col);
    for l in 0..=l_max {
        vals[l * (l + 1)] = col[l];
    }
    // seed W_m = Q̄_m^m rho^(m-1)
    let mut seed = Scaled::new(qmm[1.min(l_max)]);
    let (mut cm, mut sm) = (1.0, 0.0); // cos((m-1)φ), sin((m-1)φ)
    for m in 1..=l_max {
        if m > 1 {
            seed.mul(rho * qmm[m] / qmm[m - 1]);
        }
        scaled_column(m, l_max, z, seed, t, col);
        let (cprev, sprev) = (cm, sm);
        let (c, sn) = (cm * ux - sm * uy, cm * uy + sm * ux); // cos(mφ), sin(mφ)
        cm = c;
        sm = sn;
        let sg = sigma(m, cs);
        let sgp = sigma(m - 1, cs);
        for l in m..=l_max {
            let w = col[l];
            let v = sg * rho * w;
            vals[l * (l + 1) + m] = v * c;
            vals[l * (l + 1) - m] = v * sn;
        }
        if let Some(g) = grad.as_deref_mut() {
            let (gx, rest) = g.split_at_mut(n);
            let (gy, gz) = rest.split_at_mut(n);
            let mf = m as f64;
            for l in m..=l_max {
                let w = col[l];
                let (ip, im) = (l * (l + 1) + m, l * (l + 1) - m);
                gx[ip] = sg * mf * w * cprev;
                gy[ip] = -sg * mf * w * sprev;
                gx[im] = sg * mf * w * sprev;
                gy[im] = sg * mf * w * cprev;
                // z-derivative of column m-1 at degree l.
                let k = (((l + m) * (l - m + 1)) as f64).sqrt() * sgp * w;
                let j = l * (l + 1);
                gz[j + m - 1] = k * cprev;
                if m > 1 {
                    gz[j - (m - 1)] = k * sprev;
                }
            }
        }
    }
    if rho == 0.0 {
        pole_values(l_max, z, vals);
    }
    if let Some(g) = grad {
        tangential(u, inv_r, g, n);
    }
}

/// Convenience: evaluate at Cartesian directions into a new array (N, (l_max+1)²).
pub fn eval_xyz<T: Real>(xyz: &[T], l_max: usize, cs_phase: bool, threads: Threads) -> Result<Vec<T>> {
    let plan = ShEval::<T>::new(l_max, cs_phase, false)?;
    let len = checked_len(xyz.len() / 3, plan.n(), "values")?;
    let mut out = vec![T::zero(); len];
    plan.eval_xyz_into(xyz, &mut out, None, threads)?;
    Ok(out)
}

/// Convenience: values and gradients at Cartesian directions, (N, n) and (N, 3, n).
pub fn eval_xyz_grad<T: Real>(
    xyz: &[T],
    l_max: usize,
    cs_phase: bool,
    threads: Threads,
) -> Result<(Vec<T>, Vec<T>)> {
    let plan = ShEval::<T>::new(l_max, cs_phase, true)?;
    let np = xyz.len() / 3;
    let mut out = vec![T::zero(); checked_len(np, plan.n(), "values")?];
    let mut g = vec![T::zero(); checked_len(np, 3 * plan.n(), "gradients")?];
    plan.eval_xyz_into(xyz, &mut out, Some(&mut g), threads)?;
    Ok((out, g))
}

/// Run a SIMD job at AVX2 (x86-64-v3) at most: the evaluation kernels were tuned there and
/// measured 10–40 % slower with AVX-512 (wider stores, lower clocks), which the transforms
/// in `sht.rs` do use. Elsewhere (and on machines without AVX2), pulp's best level.
#[inline(always)]
pub(crate) fn dispatch_v3<J: pulp::WithSimd>(job: J) -> J::Output {
    #[cfg(target_arch = "x86_64")]
    if let Some(v3) = pulp::x86::V3::try_new() {
        return v3.vectorize(move || job.with_simd(v3));
    }
    pulp::Arch::new().dispatch(job)
}
