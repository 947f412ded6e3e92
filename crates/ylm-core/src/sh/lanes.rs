//! The point-parallel kernel: `W` directions at a time, each lane an independent
//! direction, so the recurrences of [`super`] run as `W`-wide SIMD operations.
//!
//! Every operation is lane-wise IEEE arithmetic (no reductions across lanes and no fused
//! multiply-add), so a direction gets the same bits whichever lane or chunk it lands in:
//! results do not depend on the thread count or on `N mod W`.

use crate::index::count;
use crate::legendre::{tri, QTables};
use crate::real::Real;

/// Directions per kernel call.
pub(crate) const W: usize = 8;

/// l_max known only at run time.
pub(crate) const DYN: usize = usize::MAX;

type L<C> = [C; W];

/// Scratch of the lane kernel, one per thread, `l_max + 2` entries per table.
pub(crate) struct LaneScratch<C> {
    q: [Vec<L<C>>; 3],
    cp: Vec<L<C>>,
    sp: Vec<L<C>>,
    xc: Vec<L<C>>,
    yc: Vec<L<C>>,
    tmp_vals: Vec<C>,
    tmp_grad: Vec<C>,
}

impl<C: Real> LaneScratch<C> {
    pub(crate) fn new(l_max: usize, grad: bool) -> Self {
        let v = || vec![[C::zero(); W]; l_max + 2];
        let n = count(l_max);
        LaneScratch {
            q: [v(), v(), v()],
            cp: v(),
            sp: v(),
            xc: if grad { v() } else { Vec::new() },
            yc: if grad { v() } else { Vec::new() },
            tmp_vals: vec![C::zero(); W * n],
            tmp_grad: if grad { vec![C::zero(); W * 3 * n] } else { Vec::new() },
        }
    }
}

/// Per-plan constants of the lane kernel.
pub(crate) struct LaneTables<'a, C> {
    pub q: &'a QTables<C>,
    /// σ_m = 1 (m = 0) or ±√2 with the phase, m = 0..=l_max.
    pub sigma: &'a [C],
    /// Whether σ_m carries the Condon–Shortley phase (the row kernel forms σ_m itself).
    pub cs_phase: bool,
}

#[inline(always)]
fn splat<C: Copy>(v: C) -> [C; W] {
    [v; W]
}

/// Evaluate `W` directions `p` into `vals` (W rows of n) and optionally `grad`
/// (W blocks of 3 × n). Rows of lanes beyond `live` are computed on padding and dropped.
#[inline(always)]
pub(crate) fn lanes<C: Real, const FIXED: usize>(
    t: &LaneTables<C>,
    l_max: usize,
    p: &[[C; 3]; W],
    vals: &mut [C],
    grad: Option<&mut [C]>,
    s: &mut LaneScratch<C>,
) {
    let l_max = if FIXED != DYN { FIXED } else { l_max };
    let n = count(l_max);
    let q = t.q;
    // unit vectors, exactly as every other kernel forms them (super::unit)
    let mut x = splat(C::zero());
    let mut y = splat(C::zero());
    let mut z = splat(C::zero());
    let mut inv = splat(C::zero());
    for w in 0..W {
        let (u, iv) = super::unit(p[w]);
        [x[w], y[w], z[w]] = u;
        inv[w] = iv;
    }
    let with_grad = grad.is_some();
    // C'_m = σ_m Re (x+iy)^m, S'_m = σ_m Im (x+iy)^m, flushed below FLUSH.
    {
        let mut cr = splat(C::one());
        let mut ci = splat(C::zero());
        let flush = C::FLUSH;
        for m in 0..=l_max {
            let sg = t.sigma[m];
            let (cpm, spm) = (&mut s.cp[m], &mut s.sp[m]);
            for w in 0..W {
                cpm[w] = sg * cr[w];
                spm[w] = sg * ci[w];
            }
            if with_grad && m < l_max {
                // derivative factors of column m+1: σ_{m+1}(m+1) C_m and σ_{m+1}(m+1) S_m
                let f = t.sigma[m + 1] * C::of((m + 1) as f64);
                let (xc, yc) = (&mut s.xc[m + 1], &mut s.yc[m + 1]);
                for w in 0..W {
                    xc[w] = f * cr[w];
                    yc[w] = f * ci[w];
                }
            }
            for w in 0..W {
                let nr = cr[w] * x[w] - ci[w] * y[w];
                let ni = cr[w] * y[w] + ci[w] * x[w];
                cr[w] = if nr.abs() < flush { C::zero() } else { nr };
                ci[w] = if ni.abs() < flush { C::zero() } else { ni };
            }
        }
    }
    let [b0, b1, b2] = &mut s.q;
    for v in b1.iter_mut().take(l_max + 2).chain(b2.iter_mut().take(l_max + 2)) {
        *v = splat(C::zero());
    }
    let (mut q0, mut q1, mut q2) = (b0, b1, b2);
    let mut grad = grad;
    for l in 0..=l_max {
        let base = tri(l, 0);
        let a = &q.a[base..base + l];
        let b = &q.b[base..base + l];
        // [1] eq. 11 (legendre.rs): Q̄_l^m = a (z Q̄_{l-1}^m) - (a b) Q̄_{l-2}^m
        for m in 0..l {
            let (am, bm) = (a[m], b[m]);
            let (r1, r2) = (q1[m], q2[m]);
            q0[m] = std::array::from_fn(|w| am * (z[w] * r1[w]) - bm * r2[w]);
        }
        q0[l] = splat(q.qmm[l]);
        let row0 = l * l + l;
        let rows: &mut [C] = &mut vals[..W * n];
        for m in 0..=l {
            let (qm, cm, sm) = (q0[m], s.cp[m], s.sp[m]);
            let vc: L<C> = std::array::from_fn(|w| qm[w] * cm[w]);
            let vs: L<C> = std::array::from_fn(|w| qm[w] * sm[w]);
            for (w, row) in rows.chunks_exact_mut(n).enumerate() {
                row[row0 + m] = vc[w];
                if m > 0 {
                    row[row0 - m] = vs[w];
                }
            }
        }
        if let Some(g) = grad.as_deref_mut() {
            let k = &q.k[base..=base + l];
            for m in 0..=l {
                let qm = &q0[m];
                // ∂z F = σ_m k_lm Q̄_l^{m+1} {C_m, S_m}
                let dz: L<C> = if m < l {
                    let (km, qn) = (k[m], &q0[m + 1]);
                    std::array::from_fn(|w| km * qn[w])
                } else {
                    splat(C::zero())
                };
                let (cm, sm) = (&s.cp[m], &s.sp[m]);
                // Store the tangential part (I - u uᵀ) ∇F / |r| directly, with the same
                // operations as super::tangential, so no second pass over the block.
                let mut put = |w: usize, i: usize, fx: C, fy: C, fz: C| {
                    let d = x[w] * fx + y[w] * fy + z[w] * fz;
                    let o = w * 3 * n + i;
                    g[o] = (fx - x[w] * d) * inv[w];
                    g[o + n] = (fy - y[w] * d) * inv[w];
                    g[o + 2 * n] = (fz - z[w] * d) * inv[w];
                };
                if m == 0 {
                    for w in 0..W {
                        put(w, row0, C::zero(), C::zero(), dz[w] * cm[w]);
                    }
                } else {
                    // ∂x C'_m = σ_m m C_{m-1}, ∂y C'_m = -σ_m m S_{m-1}; ∂x S'_m = σ_m m S_{m-1},
                    // ∂y S'_m = σ_m m C_{m-1}
                    let (xc, yc) = (&s.xc[m], &s.yc[m]);
                    for w in 0..W {
                        put(w, row0 + m, qm[w] * xc[w], -(qm[w] * yc[w]), dz[w] * cm[w]);
                        put(w, row0 - m, qm[w] * yc[w], qm[w] * xc[w], dz[w] * sm[w]);
                    }
                }
            }
        }
        std::mem::swap(&mut q2, &mut q1);
        std::mem::swap(&mut q1, &mut q0);
    }
    for w in 0..W {
        if x[w] == C::zero() && y[w] == C::zero() {
            super::pole_values(l_max, z[w], &mut vals[w * n..(w + 1) * n]);
        }
    }

}

/// Run the lane kernel over consecutive points, padding the last group.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn run_points<C: Real, const FIXED: usize, F, O: Real>(
    t: &LaneTables<C>,
    l_max: usize,
    n_points: usize,
    point: &F,
    vals: &mut [O],
    mut grad: Option<&mut [O]>,
    s: &mut LaneScratch<C>,
    streaming: bool,
) where
    F: Fn(usize) -> [C; 3],
{
    let n = count(l_max);
    let same = std::any::TypeId::of::<C>() == std::any::TypeId::of::<O>();
    let mut tv = std::mem::take(&mut s.tmp_vals);
    let mut tg = std::mem::take(&mut s.tmp_grad);
    let mut i = 0;
    while i < n_points {
        let live = (n_points - i).min(W);
        let mut pts = [[C::zero(), C::zero(), C::one()]; W];
        for (w, p) in pts.iter_mut().enumerate().take(live) {
            *p = point(i + w);
        }
        let direct = same && live == W && !streaming;
        if same && live == W && streaming {
            // full group, large output: form in scratch, stream out (stream.rs)
            let g = grad.is_some().then_some(&mut tg[..]);
            lanes::<C, FIXED>(t, l_max, &pts, &mut tv, g, s);
            super::stream::copy(cast_mut::<O, C>(&mut vals[i * n..(i + W) * n]), &tv);
            if let Some(g) = grad.as_deref_mut() {
                super::stream::copy(cast_mut::<O, C>(&mut g[i * 3 * n..(i + W) * 3 * n]), &tg);
            }
        } else if direct {
            // SAFETY-free reinterpretation: C and O are the same type here.
            let v = cast_mut::<O, C>(&mut vals[i * n..(i + W) * n]);
            let g = grad.as_deref_mut().map(|g| cast_mut::<O, C>(&mut g[i * 3 * n..(i + W) * 3 * n]));
            lanes::<C, FIXED>(t, l_max, &pts, v, g, s);
        } else {
            let g = grad.is_some().then_some(&mut tg[..]);
            lanes::<C, FIXED>(t, l_max, &pts, &mut tv, g, s);
            for (d, v) in vals[i * n..(i + live) * n].iter_mut().zip(&tv) {
                *d = O::of(v.f64());
            }
            if let Some(g) = grad.as_deref_mut() {
                for (d, v) in g[i * 3 * n..(i + live) * 3 * n].iter_mut().zip(&tg) {
                    *d = O::of(v.f64());
                }
            }
        }
        i += live;
    }
    if streaming {
        super::stream::fence();
    }
    s.tmp_vals = tv;
    s.tmp_grad = tg;
}

/// View `&mut [O]` as `&mut [C]` when the two are the same type (checked by TypeId).
#[inline(always)]
pub(crate) fn cast_mut<O: 'static, C: 'static>(v: &mut [O]) -> &mut [C] {
    assert_eq!(std::any::TypeId::of::<O>(), std::any::TypeId::of::<C>());
    // SAFETY: O and C are the same type (asserted above), so layout and validity agree.
    unsafe { std::slice::from_raw_parts_mut(v.as_mut_ptr() as *mut C, v.len()) }
}
