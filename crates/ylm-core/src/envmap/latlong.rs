//! Pixel-exact projection of an equirectangular (lat-long) map, streaming row by row.
//!
//! # What is computed
//! The image is taken as the piecewise-constant function that equals each pixel's value over
//! its cell $[\theta_r, \theta_{r+1}] \times [\varphi_j, \varphi_{j+1}]$
//! ($\theta_r = r\pi/H$, $\varphi_j = 2\pi j/W$, the grid of [`crate::grid::RingGrid::equirect`]),
//! and projected exactly:
//! $$ c_{lm} = \sum_{r,j} v_{rj} \int_{\theta_r}^{\theta_{r+1}}\!\!\bar P_l^{|m|}(\cos\theta)\sin\theta\,d\theta
//!    \int_{\varphi_j}^{\varphi_{j+1}}\!\! \{\sqrt2\cos m\varphi,\ 1,\ \sqrt2\sin|m|\varphi\}\,d\varphi
//!    \times (-1)^m_{\text{CS}}. $$
//! So a constant map gives $c_{00} = \sqrt{4\pi}\,v$ and every other coefficient zero to
//! rounding (the cells tile the sphere exactly), and a single bright pixel gives the integral
//! of $y_l^m$ over its cell, which tends to $y_l^m(\mathbf d)\,\Omega$ as cells shrink.
//!
//! # How (separable, after the "best numpy" recipe, made exact)
//! - **φ:** $\int_{\text{cell}} \cos m\varphi\,d\varphi = \Delta\varphi\,\mathrm{sinc}(m\Delta\varphi/2)\cos m\varphi_c$
//!   at the cell centre $\varphi_c$ (likewise for sin), so each row needs the sums
//!   $A_m = \sum_j v_j \cos m\varphi_{c,j}$, $B_m = \sum_j v_j \sin m\varphi_{c,j}$. When
//!   $4 \mid W$ the symmetries $\varphi \to \varphi + \pi$ ($(-1)^m$) and $\varphi \to \pi - \varphi$
//!   fold each row to four vectors of length $W/4$ first (one pass of adds), so the sums cost
//!   $(2L+1)\,W/4$ multiply-adds per row and channel.
//! - **θ:** $\Lambda_{lm}(r) = \int_{\text{row}} \bar P_l^m(\cos\theta)\sin\theta\,d\theta$ by
//!   Gauss–Legendre in θ with $q$ nodes per row. $\bar P_l^m(\cos\theta)\sin\theta$ is a
//!   trigonometric polynomial of degree $l+1$ in θ, smooth on every row (in $z = \cos\theta$
//!   odd m would carry a square-root singularity at the poles), so the rule converges
//!   like $x^{2q}/(2q)!$ with $x = (L+1)\Delta\theta/2$; $q$ is the smallest that puts this
//!   below $10^{-17}$ (4 nodes for a 1024-row map at L = 8).
//! - **Kernels.** Rows of 2 to 4 channels (RGB, RGBA) with $4 \mid W$ take the *plane
//!   kernel*: the fold reads four consecutive columns at each of the pixels $j$,
//!   $W/2-1-j$, $W/2+j$, $W-1-j$ (vector loads of exactly those pixels), de-interleaves them
//!   into one four-column vector per channel (the mirrored runs reversed in the same
//!   shuffle), converts to f64 and folds, so that a folded vector holds four columns of one
//!   channel. The sums then run in blocks of at most [`max_block`] sums that read the same
//!   folded vectors: per block and four columns, one table load shared by the C channels and
//!   one fused multiply-add per sum and channel, accumulators in registers, four column
//!   lanes added at the end of the row. [`COLS_PER_PASS`] columns per pass keep the folded
//!   vectors in L1. Other rows (one channel, more than four, or $4 \nmid W$) go
//!   channel-major: the row to f64 per channel, then fold and dot products. Both sum in a
//!   fixed order and agree to rounding.
//! - Rows are processed in fixed chunks of [`ROWS_PER_CHUNK`]. A chunk keeps each row's
//!   $A_m, B_m$ and combines them with $\Lambda_{lm}$ once, as dot products over its rows;
//!   the chunks' partial sums are added in chunk order, so results do not depend on the
//!   thread count. Nothing of the size of the image is allocated: peak memory is the image
//!   itself plus O(L·W + L²·C) per thread.

use crate::error::{CoreError, Result};
use crate::legendre::{plm_column, qmm_seeds, SqrtTables};
use crate::parallel::Threads;
use crate::quadrature::gauss_legendre;

use super::NanPolicy;

/// A pixel value type the projection reads: `f32` (what the image readers return) or `f64`.
pub trait Pixel: Copy + Send + Sync + 'static {
    /// The value in f64 (exact for both types).
    fn to_f64(self) -> f64;
    /// The slice as f32 when it is one (the type the AVX2 fold reads), else `None`.
    fn as_f32(p: &[Self]) -> Option<&[f32]>;
}

impl Pixel for f32 {
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline(always)]
    fn as_f32(p: &[Self]) -> Option<&[f32]> {
        Some(p)
    }
}

impl Pixel for f64 {
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline(always)]
    fn as_f32(_: &[Self]) -> Option<&[f32]> {
        None
    }
}

/// Rows per work item (fixed, so the summation order never depends on threads).
pub const ROWS_PER_CHUNK: usize = 16;

/// Largest `l_max` of the pixel-exact path; above it [`super::project`] uses the ring
/// transform with exact φ integration (θ at row centres with exact band weights).
pub const PIXEL_EXACT_L_MAX: usize = 64;

/// Gauss–Legendre nodes per row for degree `l_max` on rows of height `dtheta`: the
/// smallest q whose error bound $x^{2q}/(2q)!$, $x = (L+1)\,\Delta\theta/2$, is below
/// $10^{-17}$ (the integrand is a trigonometric polynomial of degree L+1 in θ).
pub fn nodes_per_row(l_max: usize, dtheta: f64) -> usize {
    let x = (l_max as f64 + 1.0) * dtheta / 2.0;
    let mut bound = 1.0f64; // x^{2q} / (2q)!
    for q in 1..=MAX_NODES_PER_ROW {
        let k = 2 * q;
        bound *= x * x / ((k - 1) * k) as f64;
        if bound < 1e-17 {
            return q;
        }
    }
    MAX_NODES_PER_ROW
}

/// Cap on [`nodes_per_row`] (reached only when one row spans many wavelengths).
pub const MAX_NODES_PER_ROW: usize = 256;

/// $\mathrm{sinc}(m\Delta\varphi/2)$: the cell average of $\cos m\varphi$ relative to its centre value.
pub fn sinc_factor(m: usize, dphi: f64) -> f64 {
    if m == 0 {
        1.0
    } else {
        let x = m as f64 * dphi / 2.0;
        x.sin() / x
    }
}

/// cos/sin tables of the (folded) columns: `cos[m][j]`, `sin[m][j]` at the cell centres.
struct PhiTables {
    /// columns summed per row: W/4 when folded, else W
    len: usize,
    folded: bool,
    cos: Vec<f64>,
    sin: Vec<f64>,
    /// the same tables regrouped for the plane kernel (folded rows of 2 to 4 channels only)
    blocks: Vec<SumBlock>,
}

/// Which folded vector a φ sum reads (see [`Chunk::run`]): A_m of even m reads e⁺, B_m of
/// even m e⁻, A_m of odd m o⁻, B_m of odd m o⁺.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Fold {
    EvenPlus = 0,
    EvenMinus = 1,
    OddPlus = 2,
    OddMinus = 3,
}

/// Up to [`max_block`] φ sums that read the same folded vectors, with their table stored by
/// groups of four columns: `tab[(g·N + k)·4 + q]` is sum k's factor at column 4g + q (0 past
/// the last column), so one aligned vector load serves the C channels of a group.
struct SumBlock {
    fold: Fold,
    /// (m, sine?) of each sum
    sums: Vec<(usize, bool)>,
    tab: Vec<f64>,
}

/// Most sums per block for C channels: the N·C four-lane accumulators, the C folded vectors
/// of a group and its table vector fit AVX2's 16 registers (N·C ≤ 12).
pub const fn max_block(channels: usize) -> usize {
    match channels {
        2 => 6,
        3 => 4,
        _ => 3,
    }
}

/// Folded columns per pass of the plane kernel (a multiple of 4): the folded vectors of one
/// pass (4 kinds × C channels × 32 B per four columns) stay in L1 while every block reads them.
const COLS_PER_PASS: usize = 128;

impl PhiTables {
    fn new(width: usize, l_max: usize, channels: usize) -> Self {
        let folded = width % 4 == 0 && width >= 4;
        let len = if folded { width / 4 } else { width };
        let dphi = 2.0 * std::f64::consts::PI / width as f64;
        let mut cos = vec![0.0; (l_max + 1) * len];
        let mut sin = vec![0.0; (l_max + 1) * len];
        for m in 0..=l_max {
            for j in 0..len {
                let (s, c) = (m as f64 * (j as f64 + 0.5) * dphi).sin_cos();
                cos[m * len + j] = c;
                sin[m * len + j] = s;
            }
        }
        let mut blocks = Vec::new();
        if folded && (2..=4).contains(&channels) {
            let groups = len.div_ceil(4);
            for (fold, sine, first) in [(Fold::EvenPlus, false, 0), (Fold::EvenMinus, true, 2), (Fold::OddMinus, false, 1), (Fold::OddPlus, true, 1)] {
                let ms: Vec<usize> = (first..=l_max).step_by(2).collect();
                for group in ms.chunks(max_block(channels)) {
                    let table = if sine { &sin } else { &cos };
                    let n = group.len();
                    let mut tab = vec![0.0; groups * n * 4];
                    for j in 0..len {
                        for (k, &m) in group.iter().enumerate() {
                            tab[((j / 4) * n + k) * 4 + j % 4] = table[m * len + j];
                        }
                    }
                    blocks.push(SumBlock { fold, sums: group.iter().map(|&m| (m, sine)).collect(), tab });
                }
            }
        }
        PhiTables { len, folded, cos, sin, blocks }
    }
}

/// `$f::<C, N, U>(args)` for C channels and a block of run-time size `n`
/// (1..=[`max_block`]`(C)`), with U the number of interleaved accumulator sets: enough
/// independent FMA chains (N·C·U ≥ 8) to hide the FMA latency, at most 12 accumulators so
/// that they stay in registers. The one table of (N, U) for both [`block_sums`] and
/// [`avx2::block_sums`].
macro_rules! by_block_size {
    ($f:ident, $c:expr, $n:expr, $($arg:expr),*) => {
        match ($c, $n) {
            (2, 1) => $f::<2, 1, 4>($($arg),*),
            (2, 2) => $f::<2, 2, 2>($($arg),*),
            (2, 3) => $f::<2, 3, 2>($($arg),*),
            (2, 4) => $f::<2, 4, 1>($($arg),*),
            (2, 5) => $f::<2, 5, 1>($($arg),*),
            (2, _) => $f::<2, 6, 1>($($arg),*),
            (3, 1) => $f::<3, 1, 4>($($arg),*),
            (3, 2) => $f::<3, 2, 2>($($arg),*),
            (3, 3) => $f::<3, 3, 1>($($arg),*),
            (3, _) => $f::<3, 4, 1>($($arg),*),
            (_, 1) => $f::<4, 1, 2>($($arg),*),
            (_, 2) => $f::<4, 2, 1>($($arg),*),
            (_, _) => $f::<4, 3, 1>($($arg),*),
        }
    };
}

/// `acc[k·C + ch] += Σ_g tab[(g·N + k)·4 ..][lane] · fold[g·C + ch][lane]` for one block, lane
/// by lane (lane q holds the columns 4g + q): group g goes to accumulator set g mod U (U from
/// `by_block_size!`, set 0 starting from `acc`), the tail after the last full run of U
/// groups to set 0, then the sets are added pairwise. A fixed order, shared bit for bit with
/// [`avx2::block_sums`].
#[inline(always)]
fn block_sums<const C: usize, const N: usize, const U: usize>(fold: &[[f64; 4]], tab: &[f64], acc: &mut [[f64; 4]]) {
    let n_groups = fold.len() / C;
    let mut a = [[[[0.0f64; 4]; C]; N]; U];
    for k in 0..N {
        for ch in 0..C {
            a[0][k][ch] = acc[k * C + ch];
        }
    }
    let fma = |a: &mut [[[f64; 4]; C]; N], g: usize| {
        for k in 0..N {
            let t = &tab[(g * N + k) * 4..(g * N + k) * 4 + 4];
            for ch in 0..C {
                let f = &fold[g * C + ch];
                for q in 0..4 {
                    a[k][ch][q] = t[q].mul_add(f[q], a[k][ch][q]);
                }
            }
        }
    };
    let full = n_groups / U * U;
    for g in (0..full).step_by(U) {
        for u in 0..U {
            fma(&mut a[u], g + u);
        }
    }
    for g in full..n_groups {
        fma(&mut a[0], g);
    }
    for k in 0..N {
        for ch in 0..C {
            for q in 0..4 {
                acc[k * C + ch][q] = match U {
                    1 => a[0][k][ch][q],
                    2 => a[0][k][ch][q] + a[1][k][ch][q],
                    _ => (a[0][k][ch][q] + a[1][k][ch][q]) + (a[2 % U][k][ch][q] + a[3 % U][k][ch][q]),
                };
            }
        }
    }
}

/// [`block_sums`] for run-time C (2..=4) and N (1..=[`max_block`]`(C)`).
#[inline(always)]
fn block_sums_dyn(c: usize, n: usize, fold: &[[f64; 4]], tab: &[f64], acc: &mut [[f64; 4]]) {
    by_block_size!(block_sums, c, n, fold, tab, acc)
}

/// The folded vectors of the column groups `groups` (columns 4g..4g + 4) of one row (`row`
/// holds the row's W·C values), one four-column vector per channel: `out[kind][(g − base)·C
/// + ch]` for group g, columns past W/4 zero (portable version of
/// [`avx2::fold`]). With `zero_bad`, non-finite values are read as 0.
#[inline(always)]
fn fold_planes<T: Pixel, const C: usize>(row: &[T], width: usize, groups: std::ops::Range<usize>, base: usize, out: &mut [Vec<[f64; 4]>; 4], zero_bad: bool) {
    let (half, len) = (width / 2, width / 4);
    let [ep, em, op, om] = out;
    let read = |idx: usize, ch: usize| {
        let v = row[idx * C + ch].to_f64();
        if zero_bad && !v.is_finite() {
            0.0
        } else {
            v
        }
    };
    for g in groups {
        for ch in 0..C {
            let o = (g - base) * C + ch;
            for q in 0..4 {
                let j = 4 * g + q;
                if j >= len {
                    (ep[o][q], em[o][q], op[o][q], om[o][q]) = (0.0, 0.0, 0.0, 0.0);
                    continue;
                }
                let (p0, p1, p2, p3) = (read(j, ch), read(half - 1 - j, ch), read(half + j, ch), read(width - 1 - j, ch));
                let (s0, d0) = (p0 + p2, p0 - p2);
                let (s1, d1) = (p1 + p3, p1 - p3);
                ep[o][q] = s0 + s1;
                em[o][q] = s0 - s1;
                op[o][q] = d0 + d1;
                om[o][q] = d0 - d1;
            }
        }
    }
}

/// The plane kernel's two loops in AVX2 + FMA intrinsics: LLVM keeps `[f64; 4]` arrays in
/// scalar registers (measured: the portable fold compiled to `vaddsd` per lane, 3–4× slower).
/// Same operations in the same order as [`fold_planes`] and [`block_sums`], so the bits agree.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use std::arch::x86_64::*;

    /// The immediate of `_mm_shuffle_ps` that takes lanes w, x of its first operand and y, z
    /// of its second (`_MM_SHUFFLE(z, y, x, w)`, unstable in `std::arch`).
    const fn shuf(z: i32, y: i32, x: i32, w: i32) -> i32 {
        (z << 6) | (y << 4) | (x << 2) | w
    }

    /// Whether this CPU runs the kernels below.
    pub fn available() -> bool {
        is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")
    }

    /// The four pixels starting at `p` (4·C values) de-interleaved: one vector per channel,
    /// pixels in ascending order, or descending with `REV`.
    ///
    /// # Safety
    /// AVX2 available; `p[0..4·C]` readable.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn planes<const C: usize, const REV: bool>(p: *const f32) -> [__m128; C] {
        // SAFETY: the caller guarantees 4·C readable values; loadu has no alignment needs.
        unsafe {
            let mut out = [_mm_setzero_ps(); C];
            match C {
                2 => {
                    // a = [r0 g0 r1 g1], b = [r2 g2 r3 g3]
                    let (a, b) = (_mm_loadu_ps(p), _mm_loadu_ps(p.add(4)));
                    if REV {
                        out[0] = _mm_shuffle_ps::<{ shuf(0, 2, 0, 2) }>(b, a);
                        out[1] = _mm_shuffle_ps::<{ shuf(1, 3, 1, 3) }>(b, a);
                    } else {
                        out[0] = _mm_shuffle_ps::<{ shuf(2, 0, 2, 0) }>(a, b);
                        out[1] = _mm_shuffle_ps::<{ shuf(3, 1, 3, 1) }>(a, b);
                    }
                }
                3 => {
                    // a = [r0 g0 b0 r1], b = [g1 b1 r2 g2], c = [b2 r3 g3 b3]
                    let (a, b, c) = (_mm_loadu_ps(p), _mm_loadu_ps(p.add(4)), _mm_loadu_ps(p.add(8)));
                    let bc_r = _mm_blend_ps::<0b0010>(b, c); // [b0 c1 b2 b3]
                    let ab_g = _mm_blend_ps::<0b0001>(a, b); // [b0 a1 a2 a3]
                    let bc_g = _mm_blend_ps::<0b0100>(b, c); // [b0 b1 c2 b3]
                    let ab_b = _mm_blend_ps::<0b0010>(a, b); // [a0 b1 a2 a3]
                    if REV {
                        out[0] = _mm_shuffle_ps::<{ shuf(0, 3, 2, 1) }>(bc_r, a); // [c1 b2 a3 a0]
                        out[1] = _mm_shuffle_ps::<{ shuf(1, 0, 3, 2) }>(bc_g, ab_g); // [c2 b3 b0 a1]
                        out[2] = _mm_shuffle_ps::<{ shuf(2, 1, 0, 3) }>(c, ab_b); // [c3 c0 b1 a2]
                    } else {
                        out[0] = _mm_shuffle_ps::<{ shuf(1, 2, 3, 0) }>(a, bc_r); // [a0 a3 b2 c1]
                        out[1] = _mm_shuffle_ps::<{ shuf(2, 3, 0, 1) }>(ab_g, bc_g); // [a1 b0 b3 c2]
                        out[2] = _mm_shuffle_ps::<{ shuf(3, 0, 1, 2) }>(ab_b, c); // [a2 b1 c0 c3]
                    }
                }
                _ => {
                    // one pixel per vector: a 4 × 4 transpose
                    let (a, b, c, d) = (_mm_loadu_ps(p), _mm_loadu_ps(p.add(4)), _mm_loadu_ps(p.add(8)), _mm_loadu_ps(p.add(12)));
                    let (t0, t1) = (_mm_unpacklo_ps(a, b), _mm_unpacklo_ps(c, d)); // [r0 r1 g0 g1], [r2 r3 g2 g3]
                    let (t2, t3) = (_mm_unpackhi_ps(a, b), _mm_unpackhi_ps(c, d)); // [b0 b1 α0 α1], [b2 b3 α2 α3]
                    let v = [_mm_movelh_ps(t0, t1), _mm_movehl_ps(t1, t0), _mm_movelh_ps(t2, t3), _mm_movehl_ps(t3, t2)];
                    for ch in 0..C.min(4) {
                        out[ch] = if REV { _mm_shuffle_ps::<{ shuf(0, 1, 2, 3) }>(v[ch], v[ch]) } else { v[ch] };
                    }
                }
            }
            out
        }
    }

    /// [`super::fold_planes`] without `zero_bad`, for whole groups only, prefetching `next`
    /// (a later row, or empty) into L2.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA ([`available`]); `4·groups.end <= width/4`, `row`
    /// holds at least `width·C` values and every `out[kind]` at least `(groups.end − base)·C`
    /// (checked).
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn fold<const C: usize>(row: &[f32], next: &[f32], width: usize, groups: std::ops::Range<usize>, base: usize, out: &mut [Vec<[f64; 4]>; 4]) {
        let half = width / 2;
        assert!(base <= groups.start && 4 * groups.end <= width / 4 && row.len() >= width * C && out.iter().all(|o| o.len() >= (groups.end - base) * C));
        let [ep, em, op, om] = out;
        let p = row.as_ptr();
        for g in groups {
            let (i, j) = (g - base, 4 * g);
            // SAFETY: AVX2 is enabled on this function. The four runs of four pixels start at
            // pixels j, half − 4 − j, half + j and width − 4 − j, all with j + 4 <= width/4,
            // so they lie inside the row's width·C values; the stores write out[..][i·C + ch]
            // with i < groups.end − base (asserted above).
            unsafe {
                // the share of this group in `next` (a row PREFETCH_ROWS ahead), C cache
                // lines of its W·C values, into L2: two of the four runs read memory
                // downwards, which the hardware prefetcher follows less well (measured 7–15 %
                // faster than none; into L2 two rows ahead 15–25 % faster than into L1 one
                // row ahead, where the φ tables evict the row before it is read;
                // bench/RESULTS.md)
                if next.len() >= (j + 16) * C {
                    for k in 0..C {
                        _mm_prefetch::<_MM_HINT_T1>(next.as_ptr().add(j * 4 * C + 16 * k) as *const i8);
                    }
                }
                let p0 = planes::<C, false>(p.add(j * C));
                let p1 = planes::<C, true>(p.add((half - 4 - j) * C));
                let p2 = planes::<C, false>(p.add((half + j) * C));
                let p3 = planes::<C, true>(p.add((width - 4 - j) * C));
                for ch in 0..C {
                    let (v0, v1, v2, v3) = (_mm256_cvtps_pd(p0[ch]), _mm256_cvtps_pd(p1[ch]), _mm256_cvtps_pd(p2[ch]), _mm256_cvtps_pd(p3[ch]));
                    let (s0, d0) = (_mm256_add_pd(v0, v2), _mm256_sub_pd(v0, v2));
                    let (s1, d1) = (_mm256_add_pd(v1, v3), _mm256_sub_pd(v1, v3));
                    let o = i * C + ch;
                    _mm256_storeu_pd(ep.get_unchecked_mut(o).as_mut_ptr(), _mm256_add_pd(s0, s1));
                    _mm256_storeu_pd(em.get_unchecked_mut(o).as_mut_ptr(), _mm256_sub_pd(s0, s1));
                    _mm256_storeu_pd(op.get_unchecked_mut(o).as_mut_ptr(), _mm256_add_pd(d0, d1));
                    _mm256_storeu_pd(om.get_unchecked_mut(o).as_mut_ptr(), _mm256_sub_pd(d0, d1));
                }
            }
        }
    }

    /// [`super::block_sums`] (the same accumulator sets and order), accumulators in registers.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA; `fold.len()` a multiple of C, `tab.len() >=
    /// fold.len() / C · N · 4`, `acc.len() >= N·C`.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn block_sums<const C: usize, const N: usize, const U: usize>(fold: &[[f64; 4]], tab: &[f64], acc: &mut [[f64; 4]]) {
        let n_groups = fold.len() / C;
        assert!(tab.len() >= n_groups * N * 4 && acc.len() >= N * C);
        let (f, t) = (fold.as_ptr() as *const f64, tab.as_ptr());
        // SAFETY: AVX2 and FMA are enabled on this function; group g reads f[4(gC + ch)..][..4]
        // and t[4(gN + k)..][..4] with g < n_groups (asserted above); acc[kC + ch], k < N.
        unsafe {
            let mut a = [[[_mm256_setzero_pd(); C]; N]; U];
            for k in 0..N {
                for ch in 0..C {
                    a[0][k][ch] = _mm256_loadu_pd(acc[k * C + ch].as_ptr());
                }
            }
            let step = |a: &mut [[__m256d; C]; N], g: usize| {
                let mut fv = [_mm256_setzero_pd(); C];
                for ch in 0..C {
                    fv[ch] = _mm256_loadu_pd(f.add(4 * (g * C + ch)));
                }
                for k in 0..N {
                    let tv = _mm256_loadu_pd(t.add(4 * (g * N + k)));
                    for ch in 0..C {
                        a[k][ch] = _mm256_fmadd_pd(tv, fv[ch], a[k][ch]);
                    }
                }
            };
            let full = n_groups / U * U;
            let mut g = 0;
            while g < full {
                for u in 0..U {
                    step(&mut a[u], g + u);
                }
                g += U;
            }
            for g in full..n_groups {
                step(&mut a[0], g);
            }
            for k in 0..N {
                for ch in 0..C {
                    let r = match U {
                        1 => a[0][k][ch],
                        2 => _mm256_add_pd(a[0][k][ch], a[1][k][ch]),
                        _ => _mm256_add_pd(_mm256_add_pd(a[0][k][ch], a[1][k][ch]), _mm256_add_pd(a[2 % U][k][ch], a[3 % U][k][ch])),
                    };
                    _mm256_storeu_pd(acc[k * C + ch].as_mut_ptr(), r);
                }
            }
        }
    }

    /// [`block_sums`] for run-time C (2..=4) and N (1..=[`super::max_block`]`(C)`).
    ///
    /// # Safety
    /// As [`block_sums`].
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn block_sums_dyn(c: usize, n: usize, fold: &[[f64; 4]], tab: &[f64], acc: &mut [[f64; 4]]) {
        // SAFETY: forwarded.
        unsafe { by_block_size!(block_sums, c, n, fold, tab, acc) }
    }
}

/// Stand-in on other architectures: never available.
#[cfg(not(target_arch = "x86_64"))]
mod avx2 {
    pub fn available() -> bool {
        false
    }
    pub unsafe fn fold<const C: usize>(_: &[f32], _: &[f32], _: usize, _: std::ops::Range<usize>, _: usize, _: &mut [Vec<[f64; 4]>; 4]) {
        unreachable!()
    }
    pub unsafe fn block_sums_dyn(_: usize, _: usize, _: &[[f64; 4]], _: &[f64], _: &mut [[f64; 4]]) {
        unreachable!()
    }
}
/// Dot product in a fixed order (four lanes, then (l0 + l2) + (l1 + l3), then the tail).
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let full = n / 4 * 4;
    let mut acc = [0.0f64; 4];
    for k in (0..full).step_by(4) {
        for q in 0..4 {
            acc[q] = a[k + q].mul_add(b[k + q], acc[q]);
        }
    }
    let mut s = (acc[0] + acc[2]) + (acc[1] + acc[3]);
    for k in full..n {
        s = a[k].mul_add(b[k], s);
    }
    s
}

/// $\Lambda_{lm}(r) = \sum_q w_q \bar P_l^m(\cos\theta_{rq})$ for the `n_rows` rows whose
/// `q = thetas.len() / n_rows` nodes are `thetas` (row-major) with weights `wsin`
/// (GL weight × sin θ × Δθ/2), as (tri, n_rows) with `tri` = (L+1)(L+2)/2: entry
/// `[k·n_rows + r]`, k running over m, then l − m (so that one (l, m) holds its rows in turn,
/// for the chunk's combine).
///
/// The recurrence of [`crate::legendre::scaled_column`] (Holmes & Featherstone 2002, eq. 11
/// and 12) run across all nodes at once, so that each step is one vector loop. Unscaled:
/// up to [`PIXEL_EXACT_L_MAX`] the smallest seed $\bar Q_m^m \sin^m\theta$ at a pole row's
/// node stays far above f64's range limit for any image the readers accept (above it the
/// scaled per-node columns are used).
fn row_integrals(thetas: &[f64], wsin: &[f64], n_rows: usize, l_max: usize) -> Vec<f64> {
    let nl = l_max + 1;
    let tri = nl * (nl + 1) / 2;
    let n = thetas.len();
    let q = n / n_rows.max(1);
    let mut lambda = vec![0.0; n_rows * tri];
    let mut col_start = 0;
    if l_max > PIXEL_EXACT_L_MAX {
        for m in 0..=l_max {
            let width_m = nl - m;
            let col = plm_column(m, l_max, thetas);
            for r in 0..n_rows {
                for k in 0..q {
                    let i = r * q + k;
                    for (j, v) in col[i * width_m..(i + 1) * width_m].iter().enumerate() {
                        lambda[(col_start + j) * n_rows + r] += wsin[i] * v;
                    }
                }
            }
            col_start += width_m;
        }
        return lambda;
    }
    let (rho, z): (Vec<f64>, Vec<f64>) = thetas.iter().map(|t| {
        let (s, c) = t.sin_cos();
        (s.abs(), c)
    }).unzip();
    let t = SqrtTables::new(l_max);
    let (sq, rs) = (&t.sq, &t.rsq);
    let qmm = qmm_seeds(l_max);
    let mut pmm = vec![qmm[0]; n];
    let (mut p1, mut p2, mut p) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for m in 0..=l_max {
        if m > 0 {
            let ratio = qmm[m] / qmm[m - 1];
            for (v, r) in pmm.iter_mut().zip(&rho) {
                *v *= r * ratio;
            }
        }
        p1.copy_from_slice(&pmm);
        for l in m..=l_max {
            if l == m {
                p.copy_from_slice(&p1);
            } else if l == m + 1 {
                let c = sq[2 * m + 3];
                for ((o, zi), a) in p.iter_mut().zip(&z).zip(&p1) {
                    *o = c * zi * a;
                }
            } else {
                let a = sq[2 * l - 1] * sq[2 * l + 1] * rs[l - m] * rs[l + m];
                let ab = a * sq[l - 1 - m] * sq[l - 1 + m] * rs[2 * l - 3] * rs[2 * l - 1];
                for (((o, zi), x1), x2) in p.iter_mut().zip(&z).zip(&p1).zip(&p2) {
                    *o = a * zi * x1 - ab * x2;
                }
            }
            let k = col_start + l - m;
            for r in 0..n_rows {
                let mut acc = 0.0;
                for (w, v) in wsin[r * q..(r + 1) * q].iter().zip(&p[r * q..(r + 1) * q]) {
                    acc += w * v;
                }
                lambda[k * n_rows + r] = acc;
            }
            if l > m {
                std::mem::swap(&mut p2, &mut p1);
                std::mem::swap(&mut p1, &mut p);
            }
        }
        col_start += nl - m;
    }
    lambda
}

/// One chunk of rows → its partial coefficients (n, C).
struct Chunk<'a, T: Pixel> {
    /// the chunk's own rows: (rows.len(), W, C)
    pixels: &'a [T],
    width: usize,
    height: usize,
    channels: usize,
    l_max: usize,
    cs_phase: bool,
    nan: NanPolicy,
    rows: std::ops::Range<usize>,
    phi: &'a PhiTables,
    /// GL nodes / weights on [−1, 1] for one row
    gl: &'a (Vec<f64>, Vec<f64>),
    /// the rows after the chunk's (up to [`PREFETCH_ROWS`], possibly none), only prefetched
    ahead: &'a [T],
}

/// How many rows ahead the AVX2 fold prefetches (into L2; see [`avx2::fold`]).
const PREFETCH_ROWS: usize = 2;

impl<T: Pixel> pulp::WithSimd for Chunk<'_, T> {
    type Output = Result<Vec<f64>>;
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Result<Vec<f64>> {
        self.run()
    }
}

impl<T: Pixel> Chunk<'_, T> {
    #[inline(always)]
    fn run(self) -> Result<Vec<f64>> {
        let Chunk { pixels, width, height, channels: c, l_max, cs_phase, nan, rows, phi, gl, ahead } = self;
        let n = (l_max + 1) * (l_max + 1);
        let nl = l_max + 1;
        let dtheta = std::f64::consts::PI / height as f64;
        let dphi = 2.0 * std::f64::consts::PI / width as f64;
        let mut out = vec![0.0; n * c];
        // θ: nodes of every row of the chunk, then Λ_lm(r) = Σ_q w_q sin θ_q P̄_l^m(cos θ_q)
        let q = gl.0.len();
        let thetas: Vec<f64> = rows
            .clone()
            .flat_map(|r| {
                let mid = (r as f64 + 0.5) * dtheta;
                gl.0.iter().map(move |x| mid + 0.5 * dtheta * x)
            })
            .collect();
        let wsin: Vec<f64> = thetas.iter().enumerate().map(|(i, t)| 0.5 * dtheta * gl.1[i % q] * t.sin()).collect();
        let n_rows = rows.len();
        // lambda[(m, l − m), r] (triangular in (l, m), the chunk's rows innermost)
        let lambda = row_integrals(&thetas, &wsin, n_rows, l_max);
        // φ: fold each row and take the sums A_m, B_m
        let len = phi.len;
        // the plane kernel: folded rows of 2 to 4 channels, four columns of one channel per
        // vector; otherwise the channel-major path (`phi_sums`)
        let planes = phi.folded && (2..=4).contains(&c);
        let simd = avx2::available();
        debug_assert!(!planes || phi.blocks[0].sums[0] == (0, false), "A_0 is the first sum");
        let mut vals = vec![0.0; if planes { 0 } else { width * c }];
        let mut fold = vec![0.0; if planes { 0 } else { 4 * len }];
        let mut a_m = vec![0.0; nl * c];
        let mut b_m = vec![0.0; nl * c];
        // every row's A_m, B_m: [(m·C + ch)·n_rows + r]
        let (mut a_rows, mut b_rows) = (vec![0.0; nl * c * n_rows], vec![0.0; nl * c * n_rows]);
        // the combine's factor per m: (−1)^m √2 Δφ sinc(mΔφ/2) (no √2 for m = 0)
        let factor: Vec<f64> = (0..=l_max)
            .map(|m| {
                let f = dphi * sinc_factor(m, dphi);
                match m {
                    0 => f,
                    _ if cs_phase && m % 2 == 1 => -(f * std::f64::consts::SQRT_2),
                    _ => f * std::f64::consts::SQRT_2,
                }
            })
            .collect();
        // column groups of four: the last may be partial (its missing columns read as 0)
        let (groups, whole) = (len.div_ceil(4), len / 4);
        let per_pass = COLS_PER_PASS / 4;
        let mut folds: [Vec<[f64; 4]>; 4] = std::array::from_fn(|_| if planes { vec![[0.0; 4]; per_pass.min(groups) * c] } else { Vec::new() });
        let n_sums: usize = phi.blocks.iter().map(|b| b.sums.len()).sum();
        let mut acc = vec![[0.0f64; 4]; if planes { n_sums * c } else { 0 }];
        for (ri, r) in rows.clone().enumerate() {
            if planes {
                let i = r - rows.start;
                let row = &pixels[i * width * c..(i + 1) * width * c];
                // the AVX2 fold reads f32 rows, and prefetches the row PREFETCH_ROWS ahead
                // (from `ahead` past the chunk's last row; none past the image's)
                let k = i + PREFETCH_ROWS;
                let next = match pixels.get(k * width * c..(k + 1) * width * c) {
                    Some(next) => next,
                    None => ahead.get((k - rows.len()) * width * c..(k - rows.len() + 1) * width * c).unwrap_or(&[]),
                };
                let (row32, next32) = (T::as_f32(row), T::as_f32(next).unwrap_or(&[]));
                // A_0 = Σ e⁺ (the first sum of the first block, table entries 1) is finite
                // iff every value of the row is (f32 or f64 values summed in f64 cannot
                // overflow, and a NaN or ±∞ propagates through the folds and the sum), so
                // bad pixels cost nothing until a row has one; that row is then redone
                // with the bad values read as 0, or reported.
                for zero_bad in [false, true] {
                    acc.fill([0.0; 4]);
                    let mut g0 = 0;
                    while g0 < groups {
                        let g1 = (g0 + per_pass).min(groups);
                        // whole groups by the AVX2 fold where it applies, the rest portable
                        let fast_end = match (row32, zero_bad) {
                            (Some(_), false) if simd => g1.min(whole),
                            _ => g0,
                        };
                        // (a match, not a closure: everything stays inlined in the SIMD entry point)
                        if fast_end > g0 {
                            let row32 = row32.unwrap_or(&[]);
                            // SAFETY: AVX2 and FMA checked (`simd`); 4·fast_end <= W/4, the row
                            // holds W·C values and every fold buffer per_pass·C vectors
                            unsafe {
                                match c {
                                    2 => avx2::fold::<2>(row32, next32, width, g0..fast_end, g0, &mut folds),
                                    3 => avx2::fold::<3>(row32, next32, width, g0..fast_end, g0, &mut folds),
                                    _ => avx2::fold::<4>(row32, next32, width, g0..fast_end, g0, &mut folds),
                                }
                            }
                        }
                        if g1 > fast_end {
                            match c {
                                2 => fold_planes::<T, 2>(row, width, fast_end..g1, g0, &mut folds, zero_bad),
                                3 => fold_planes::<T, 3>(row, width, fast_end..g1, g0, &mut folds, zero_bad),
                                _ => fold_planes::<T, 4>(row, width, fast_end..g1, g0, &mut folds, zero_bad),
                            }
                        }
                        let mut k0 = 0;
                        for b in &phi.blocks {
                            let nb = b.sums.len();
                            let f = &folds[b.fold as usize][..(g1 - g0) * c];
                            let (tab, dst) = (&b.tab[g0 * nb * 4..g1 * nb * 4], &mut acc[k0 * c..(k0 + nb) * c]);
                            if simd {
                                // SAFETY: AVX2 and FMA checked; tab holds nb·4 values per group of f
                                unsafe { avx2::block_sums_dyn(c, nb, f, tab, dst) }
                            } else {
                                block_sums_dyn(c, nb, f, tab, dst);
                            }
                            k0 += nb;
                        }
                        g0 = g1;
                    }
                    if acc[..c].iter().flatten().all(|v| v.is_finite()) {
                        break;
                    }
                    if nan == NanPolicy::Error {
                        return Err(first_bad(pixels, width * c, c, rows.clone()));
                    }
                }
                // the four column lanes of each sum, in a fixed order
                let mut k0 = 0;
                for b in &phi.blocks {
                    for (k, &(m, sine)) in b.sums.iter().enumerate() {
                        let dst = if sine { &mut b_m } else { &mut a_m };
                        for ch in 0..c {
                            let v = acc[(k0 + k) * c + ch];
                            dst[m * c + ch] = (v[0] + v[1]) + (v[2] + v[3]);
                        }
                    }
                    k0 += b.sums.len();
                }
            } else {
                Self::phi_sums(pixels, r, width, c, l_max, nan, phi, &rows, &mut vals, &mut fold, &mut a_m, &mut b_m)?;
            }
            // the row's sums, kept for the chunk's combine
            for (k, (a, b)) in a_m.iter().zip(&b_m).enumerate() {
                (a_rows[k * n_rows + ri], b_rows[k * n_rows + ri]) = (*a, *b);
            }
        }
        // combine, once per chunk: c_{l,±m} = (−1)^m √2 Δφ sinc_m Σ_r Λ_lm(r) {A_m(r), B_m(r)},
        // dot products over the chunk's rows
        let mut col_start = 0;
        for m in 0..=l_max {
            let f = factor[m];
            for l in m..=l_max {
                let lam = &lambda[(col_start + l - m) * n_rows..][..n_rows];
                let ip = (l * (l + 1) + m) * c;
                for ch in 0..c {
                    let k = (m * c + ch) * n_rows;
                    out[ip + ch] = f * dot(lam, &a_rows[k..k + n_rows]);
                    if m > 0 {
                        out[(l * (l + 1) - m) * c + ch] = f * dot(lam, &b_rows[k..k + n_rows]);
                    }
                }
            }
            col_start += nl - m;
        }
        Ok(out)
    }

    /// The φ sums A_m, B_m of row `r` for any channel count: the row to f64 channel-major
    /// (one pass that also finds bad pixels), then per channel the fold and the dot products.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn phi_sums(
        pixels: &[T],
        r: usize,
        width: usize,
        c: usize,
        l_max: usize,
        nan: NanPolicy,
        phi: &PhiTables,
        rows: &std::ops::Range<usize>,
        vals: &mut [f64],
        fold: &mut [f64],
        a_m: &mut [f64],
        b_m: &mut [f64],
    ) -> Result<()> {
        let len = phi.len;
        let row = &pixels[(r - rows.start) * width * c..(r - rows.start + 1) * width * c];
        let mut bad = false;
        for (j, px) in row.chunks_exact(c).enumerate() {
            for (ch, &v) in px.iter().enumerate() {
                let x = v.to_f64();
                let ok = x.is_finite();
                bad |= !ok;
                vals[ch * width + j] = if ok { x } else { 0.0 };
            }
        }
        if bad && nan == NanPolicy::Error {
            return Err(first_bad(pixels, width * c, c, rows.clone()));
        }
        for ch in 0..c {
            let v = &vals[ch * width..(ch + 1) * width];
            if phi.folded {
                // s_j = v_j + v_{j+W/2}, d_j = v_j − v_{j+W/2} (j < W/2); then with
                // j' = W/2 − 1 − j: e± = s_j ± s_j', o± = d_j ± d_j' (j < W/4)
                let half = width / 2;
                let (lo, hi) = v.split_at(half);
                let (ep, rest) = fold.split_at_mut(len);
                let (em, rest) = rest.split_at_mut(len);
                let (op, om) = rest.split_at_mut(len);
                for j in 0..len {
                    let jr = half - 1 - j;
                    let (s0, d0) = (lo[j] + hi[j], lo[j] - hi[j]);
                    let (s1, d1) = (lo[jr] + hi[jr], lo[jr] - hi[jr]);
                    ep[j] = s0 + s1;
                    em[j] = s0 - s1;
                    op[j] = d0 + d1;
                    om[j] = d0 - d1;
                }
                for m in 0..=l_max {
                    let (cs, sn) = (&phi.cos[m * len..(m + 1) * len], &phi.sin[m * len..(m + 1) * len]);
                    let (x, y) = if m % 2 == 0 { (ep as &[f64], em as &[f64]) } else { (om as &[f64], op as &[f64]) };
                    a_m[m * c + ch] = dot(x, cs);
                    b_m[m * c + ch] = dot(y, sn);
                }
            } else {
                for m in 0..=l_max {
                    a_m[m * c + ch] = dot(v, &phi.cos[m * len..(m + 1) * len]);
                    b_m[m * c + ch] = dot(v, &phi.sin[m * len..(m + 1) * len]);
                }
            }
        }
        Ok(())
    }
}

/// Run `job` in pulp's AVX2 + FMA entry point where the CPU has it (else pulp's best).
///
/// `job` goes to `V3::vectorize` as a [`pulp::WithSimd`] value, not inside a closure: every
/// step from pulp's `#[target_feature]` function down to the kernels is `#[inline(always)]`,
/// so the kernels are compiled with FMA. (A closure is an ordinary function that LLVM may
/// decline to inline when it is large; measured here, the whole chunk then ran without
/// target features and every `mul_add` became a call to `fma`: 3–6× slower.)
fn dispatch<J: pulp::WithSimd>(job: J) -> J::Output {
    #[cfg(target_arch = "x86_64")]
    if let Some(v3) = pulp::x86::V3::try_new() {
        // the trait method (V3's inherent `vectorize` takes a closure)
        return <pulp::x86::V3 as pulp::Simd>::vectorize(v3, job);
    }
    pulp::Arch::new().dispatch(job)
}

/// The error naming the first non-finite pixel (row-major index in the image) of the chunk
/// `pixels`, which holds the rows `rows`.
fn first_bad<T: Pixel>(pixels: &[T], row_len: usize, c: usize, rows: std::ops::Range<usize>) -> CoreError {
    let k = pixels.iter().position(|v| !v.to_f64().is_finite()).unwrap_or(0);
    CoreError::NonFinite { what: "pixel (row-major index)", row: (rows.start * row_len + k) / c }
}

/// The pixel-exact projection of lat-long maps of one size (module docs): the φ tables and θ
/// rule, and the fixed chunks of [`ROWS_PER_CHUNK`] rows whose partial sums, added in chunk
/// order, give the coefficients. [`project_latlong`] runs it on an image in memory,
/// [`project_latlong_stream`] on rows as a decoder produces them, with the same bits.
pub struct LatLongPlan {
    width: usize,
    height: usize,
    channels: usize,
    l_max: usize,
    cs_phase: bool,
    nan: NanPolicy,
    phi: PhiTables,
    gl: (Vec<f64>, Vec<f64>),
}

impl LatLongPlan {
    /// Plan for (H, W, C) = (`height`, `width`, `channels`) maps to degree `l_max`.
    ///
    /// # Errors
    /// [`CoreError::LMaxOutOfRange`] from [`crate::sh::check_l_max`];
    /// [`CoreError::ShapeMismatch`] when a size is 0.
    pub fn new(width: usize, height: usize, channels: usize, l_max: usize, cs_phase: bool, nan: NanPolicy) -> Result<Self> {
        crate::sh::check_l_max(l_max as i64)?;
        if width == 0 || height == 0 || channels == 0 {
            return Err(CoreError::ShapeMismatch {
                what: "lat-long size",
                expected: "height, width and channels ≥ 1".into(),
                got: format!("({height}, {width}, {channels})"),
            });
        }
        let q = nodes_per_row(l_max, std::f64::consts::PI / height as f64);
        Ok(LatLongPlan { width, height, channels, l_max, cs_phase, nan, phi: PhiTables::new(width, l_max, channels), gl: gauss_legendre(q) })
    }

    /// Number of chunks, ⌈H / [`ROWS_PER_CHUNK`]⌉.
    pub fn n_chunks(&self) -> usize {
        self.height.div_ceil(ROWS_PER_CHUNK)
    }

    /// The rows of chunk `k`.
    pub fn chunk_rows(&self, k: usize) -> std::ops::Range<usize> {
        let s = k * ROWS_PER_CHUNK;
        s.min(self.height)..(s + ROWS_PER_CHUNK).min(self.height)
    }

    /// Values per row, W·C.
    pub fn row_len(&self) -> usize {
        self.width * self.channels
    }

    /// Number of coefficients times channels of the result, (l_max+1)²·C.
    pub fn out_len(&self) -> usize {
        (self.l_max + 1) * (self.l_max + 1) * self.channels
    }

    /// The partial coefficients (n, C) of chunk `k` from its pixels (rows.len(), W, C).
    ///
    /// # Errors
    /// [`CoreError::ShapeMismatch`] for a wrong pixel count; [`CoreError::NonFinite`] naming
    /// the first bad pixel (row-major index in the image) under [`NanPolicy::Error`].
    pub fn project_chunk<T: Pixel>(&self, k: usize, pixels: &[T]) -> Result<Vec<f64>> {
        self.project_chunk_ahead(k, pixels, &[])
    }

    /// [`Self::project_chunk`], prefetching from `ahead` (the rows that follow the chunk,
    /// any number) while the last rows are projected. Same result.
    fn project_chunk_ahead<T: Pixel>(&self, k: usize, pixels: &[T], ahead: &[T]) -> Result<Vec<f64>> {
        let rows = self.chunk_rows(k);
        if pixels.len() != rows.len() * self.row_len() || rows.is_empty() {
            return Err(CoreError::ShapeMismatch {
                what: "lat-long chunk pixels",
                expected: format!("{} rows of {} values (chunk {k} of {})", rows.len(), self.row_len(), self.n_chunks()),
                got: format!("{} values", pixels.len()),
            });
        }
        let LatLongPlan { width, height, channels, l_max, cs_phase, nan, .. } = *self;
        let ahead = &ahead[..ahead.len().min(PREFETCH_ROWS * self.row_len())];
        dispatch(Chunk { pixels, width, height, channels, l_max, cs_phase, nan, rows, phi: &self.phi, gl: &self.gl, ahead })
    }

    /// The coefficients (n, C): the chunks' partial sums added in chunk order, the first
    /// error (in chunk order) returned.
    fn sum<E>(&self, parts: impl IntoIterator<Item = std::result::Result<Vec<f64>, E>>) -> std::result::Result<Vec<f64>, E> {
        let mut out = vec![0.0; self.out_len()];
        for p in parts {
            for (o, v) in out.iter_mut().zip(p?) {
                *o += v;
            }
        }
        Ok(out)
    }
}

/// [`project_latlong`] on rows produced as they are needed, as by a decoder: `fill(rows,
/// buf)` must write the f32 pixels of `rows` (top first, (rows.len(), W, C)) into `buf`, and
/// is called once per chunk, in order, on the calling thread. With more than one thread
/// each chunk is projected by the pool while the next is filled; with one, in turn. The
/// result has the bits of [`project_latlong`] on the whole image, for any thread count.
///
/// Peak memory: with one thread one chunk; with more, the chunks filled but not yet
/// projected (at most the image).
///
/// # Errors
/// The first error in chunk order: a chunk's projection error (a non-finite pixel), or
/// `fill`'s error, after which no more rows are asked for.
pub fn project_latlong_stream<E>(
    plan: &LatLongPlan,
    threads: Threads,
    mut fill: impl FnMut(std::ops::Range<usize>, &mut [f32]) -> std::result::Result<(), E> + Send,
) -> std::result::Result<Vec<f64>, E>
where
    E: From<CoreError> + Send,
{
    let n_chunks = plan.n_chunks();
    if threads.resolve() <= 1 || n_chunks == 1 {
        let mut buf = Vec::new();
        let mut parts = Vec::with_capacity(n_chunks);
        for k in 0..n_chunks {
            let rows = plan.chunk_rows(k);
            buf.resize(rows.len() * plan.row_len(), 0.0);
            if let Err(e) = fill(rows, &mut buf) {
                parts.push(Err(e));
                break;
            }
            parts.push(plan.project_chunk(k, &buf[..]).map_err(E::from));
        }
        return plan.sum(parts);
    }
    let results: Vec<std::sync::Mutex<Option<Result<Vec<f64>>>>> = (0..n_chunks).map(|_| std::sync::Mutex::new(None)).collect();
    let filled = crate::parallel::install(threads, || {
        rayon::scope(|s| {
            for k in 0..n_chunks {
                let rows = plan.chunk_rows(k);
                let mut buf = vec![0.0f32; rows.len() * plan.row_len()];
                if let Err(e) = fill(rows, &mut buf) {
                    return Err((k, e));
                }
                let slot = &results[k];
                s.spawn(move |_| {
                    let r = plan.project_chunk(k, &buf[..]);
                    *slot.lock().unwrap_or_else(|p| p.into_inner()) = Some(r);
                });
            }
            Ok(())
        })
    });
    let done = match &filled {
        Ok(()) => n_chunks,
        Err((k, _)) => *k,
    };
    let mut parts = Vec::with_capacity(done + 1);
    for slot in results.into_iter().take(done) {
        let r = slot.into_inner().unwrap_or_else(|p| p.into_inner()).expect("every spawned chunk ran before the scope ended");
        parts.push(r.map_err(E::from));
    }
    if let Err((_, e)) = filled {
        parts.push(Err(e));
    }
    plan.sum(parts)
}

/// Pixel-exact projection of a lat-long map (module docs), `l_max <=` [`PIXEL_EXACT_L_MAX`]
/// advised (any works; the θ quadrature grows with l_max).
///
/// # Shapes
/// `pixels`: (H, W, C) row-major from the top (row 0 at θ = 0, the +z pole), f32 linear
/// radiance; returns (n, C) f64, n = (l_max+1)².
///
/// # Errors
/// [`CoreError::ShapeMismatch`] for a wrong pixel count or an empty image; a non-finite pixel
/// under [`NanPolicy::Error`] is [`CoreError::NonFinite`] naming the first bad pixel (the
/// first in row order within the first chunk that has one).
#[allow(clippy::too_many_arguments)]
pub fn project_latlong<T: Pixel>(
    pixels: &[T],
    width: usize,
    height: usize,
    channels: usize,
    l_max: usize,
    cs_phase: bool,
    nan: NanPolicy,
    threads: Threads,
) -> Result<Vec<f64>> {
    crate::sh::check_l_max(l_max as i64)?;
    if width == 0 || height == 0 || channels == 0 || pixels.len() != width * height * channels {
        return Err(CoreError::ShapeMismatch {
            what: "lat-long pixels",
            expected: format!("({height}, {width}, C) = {} values for C = {channels}, all sizes ≥ 1", width * height * channels),
            got: format!("{} values", pixels.len()),
        });
    }
    let plan = LatLongPlan::new(width, height, channels, l_max, cs_phase, nan)?;
    let row_len = plan.row_len();
    let job = |k: usize| {
        let rows = plan.chunk_rows(k);
        let (chunk, ahead) = pixels[rows.start * row_len..].split_at((rows.end - rows.start) * row_len);
        plan.project_chunk_ahead(k, chunk, ahead)
    };
    // the calling thread projects chunks from the start, the pool's helpers as they wake
    plan.sum(crate::parallel::map_indexed(plan.n_chunks(), threads, job))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pixels(n: usize, seed: u64) -> Vec<f32> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((s >> 40) as f32 / (1u64 << 24) as f32) * 4.0 - 1.0
            })
            .collect()
    }

    fn run<T: Pixel>(px: &[T], w: usize, h: usize, c: usize, l_max: usize, nan: NanPolicy, t: usize) -> Result<Vec<f64>> {
        project_latlong(px, w, h, c, l_max, true, nan, Threads::Count(t))
    }

    #[test]
    fn plane_kernel_matches_the_channel_major_path() {
        // every channel of a C-channel map (plane kernel) against that channel alone (the
        // channel-major path), including widths whose last pass is one column
        for (w, h, c, l_max) in [(64, 32, 3, 8), (16, 8, 2, 5), (40, 20, 4, 12), (8, 4, 3, 3), (4, 2, 3, 2), (1028, 7, 3, 17), (2 * 260, 260, 3, 0)] {
            let px = pixels(w * h * c, (w * c) as u64);
            let all = run(&px, w, h, c, l_max, NanPolicy::Error, 1).unwrap();
            let n = (l_max + 1) * (l_max + 1);
            for ch in 0..c {
                let one: Vec<f32> = px.iter().skip(ch).step_by(c).copied().collect();
                let want = run(&one, w, h, 1, l_max, NanPolicy::Error, 1).unwrap();
                let scale = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                for i in 0..n {
                    assert!((all[i * c + ch] - want[i]).abs() <= 1e-14 * scale, "{w}x{h}x{c} l_max {l_max}: coefficient {i}, channel {ch}");
                }
            }
        }
    }

    #[test]
    fn avx2_plane_kernels_agree_bit_for_bit_with_the_portable_code() {
        if !avx2::available() {
            return;
        }
        // 96 columns: W/4 = 24 folded columns, 6 groups; groups 1..6 written from base 1,
        // so both folds are offset, and 5 groups leave a tail for every U
        let width = 96;
        let groups = width / 16;
        for c in 2..=4 {
            let row = pixels(width * c, 7 + c as u64);
            let mut fast: [Vec<[f64; 4]>; 4] = std::array::from_fn(|_| vec![[0.0; 4]; (groups - 1) * c]);
            let mut portable = fast.clone();
            // SAFETY: AVX2 checked above; 4·groups <= W/4, the row holds W·C values
            unsafe {
                match c {
                    2 => avx2::fold::<2>(&row, &row, width, 1..groups, 1, &mut fast),
                    3 => avx2::fold::<3>(&row, &row, width, 1..groups, 1, &mut fast),
                    _ => avx2::fold::<4>(&row, &row, width, 1..groups, 1, &mut fast),
                }
            }
            match c {
                2 => fold_planes::<f32, 2>(&row, width, 1..groups, 1, &mut portable, false),
                3 => fold_planes::<f32, 3>(&row, width, 1..groups, 1, &mut portable, false),
                _ => fold_planes::<f32, 4>(&row, width, 1..groups, 1, &mut portable, false),
            }
            assert_eq!(fast, portable, "fold, {c} channels");
            for n in 1..=max_block(c) {
                let tab: Vec<f64> = pixels((groups - 1) * n * 4, n as u64).iter().map(|&v| v as f64).collect();
                let start: Vec<[f64; 4]> = pixels(n * c * 4, 99).chunks(4).map(|v| [v[0], v[1], v[2], v[3]].map(f64::from)).collect();
                for f in &fast {
                    let (mut a, mut b) = (start.clone(), start.clone());
                    // SAFETY: AVX2 checked; tab holds n·4 values per group of f
                    unsafe { avx2::block_sums_dyn(c, n, f, &tab, &mut a) };
                    block_sums_dyn(c, n, f, &tab, &mut b);
                    assert_eq!(a, b, "sums, {c} channels, block of {n}");
                }
            }
        }
    }

    #[test]
    fn streamed_rows_give_the_bits_of_the_image_in_memory() {
        // 37 rows: three chunks of 16, 16 and 5
        let (w, h, c, l_max) = (64, 37, 3, 6);
        let px = pixels(w * h * c, 21);
        let whole = run(&px, w, h, c, l_max, NanPolicy::Error, 1).unwrap();
        let plan = LatLongPlan::new(w, h, c, l_max, true, NanPolicy::Error).unwrap();
        assert_eq!(plan.n_chunks(), 3);
        for t in [1, 2, 3] {
            let mut asked = Vec::new();
            let got = project_latlong_stream(&plan, Threads::Count(t), |rows, buf: &mut [f32]| {
                asked.push(rows.clone());
                buf.copy_from_slice(&px[rows.start * w * c..rows.end * w * c]);
                Ok::<(), CoreError>(())
            })
            .unwrap();
            assert_eq!(got, whole, "{t} threads");
            assert_eq!(asked, vec![0..16, 16..32, 32..37]);
        }
        // a failing source stops at its chunk; an earlier chunk's bad pixel is reported first
        let mut bad = px.clone();
        bad[3 * (20 * w + 5)] = f32::NAN;
        for t in [1, 2] {
            let mut calls = 0;
            let e = project_latlong_stream(&plan, Threads::Count(t), |rows, buf: &mut [f32]| {
                calls += 1;
                if rows.start == 32 {
                    return Err(CoreError::FunctionFailed("source failed".into()));
                }
                buf.copy_from_slice(&bad[rows.start * w * c..rows.end * w * c]);
                Ok(())
            })
            .unwrap_err()
            .to_string();
            assert!(e.contains(&format!("row {}", 20 * w + 5)), "{e}");
            assert_eq!(calls, 3);
            let e = project_latlong_stream(&plan, Threads::Count(t), |rows, buf: &mut [f32]| {
                if rows.start == 16 {
                    return Err(CoreError::FunctionFailed("source failed".into()));
                }
                buf.copy_from_slice(&px[rows.start * w * c..rows.end * w * c]);
                Ok(())
            })
            .unwrap_err()
            .to_string();
            assert!(e.contains("source failed"), "{e}");
        }
    }

    #[test]
    fn bits_do_not_depend_on_threads_or_the_pixel_type() {
        let (w, h, c) = (128, 64, 3);
        let px = pixels(w * h * c, 9);
        let one = run(&px, w, h, c, 8, NanPolicy::Error, 1).unwrap();
        assert_eq!(one, run(&px, w, h, c, 8, NanPolicy::Error, 3).unwrap());
        let px64: Vec<f64> = px.iter().map(|&v| v as f64).collect();
        assert_eq!(one, run(&px64, w, h, c, 8, NanPolicy::Error, 2).unwrap());
    }

    #[test]
    fn non_finite_pixels_in_the_plane_kernel() {
        let (w, h, c) = (32, 16, 3);
        for (k, bad) in [(0usize, f32::NAN), (3 * (5 * w + 17) + 2, f32::INFINITY), (w * h * c - 1, f32::NEG_INFINITY)] {
            let mut px = pixels(w * h * c, 4);
            px[k] = bad;
            let e = run(&px, w, h, c, 4, NanPolicy::Error, 2).unwrap_err().to_string();
            assert!(e.contains(&format!("row {}", k / c)), "{e}");
            let zeroed = run(&px, w, h, c, 4, NanPolicy::Zero, 2).unwrap();
            px[k] = 0.0;
            assert_eq!(zeroed, run(&px, w, h, c, 4, NanPolicy::Error, 2).unwrap());
        }
    }
}
