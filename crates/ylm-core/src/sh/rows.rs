//! The degree-parallel kernel: one direction at a time, the recurrence vectorised along
//! m within each row l, and each output row written as one contiguous run. Faster than
//! the lane kernel ([`super::lanes`]) once rows are long (l_max > 16).

use crate::index::count;
use crate::legendre::{tri, QTables};
use crate::real::Real;

/// Scratch of the row kernel, `l_max + 2` entries per table.
pub(crate) struct RowScratch<C> {
    q: [Vec<C>; 3],
    cp: Vec<C>,
    sp: Vec<C>,
    dz: Vec<C>,
    xc: Vec<C>,
    yc: Vec<C>,
    xs: Vec<C>,
    ys: Vec<C>,
}

impl<C: Real> RowScratch<C> {
    pub(crate) fn new(l_max: usize) -> Self {
        let v = || vec![C::zero(); l_max + 2];
        RowScratch { q: [v(), v(), v()], cp: v(), sp: v(), dz: v(), xc: v(), yc: v(), xs: v(), ys: v() }
    }
}

/// Run the row kernel over consecutive points, rounding to the output type `O`.
#[inline(always)]
pub(crate) fn run_points<C: Real, F, O: Real>(
    t: &QTables<C>,
    l_max: usize,
    cs: bool,
    point: &F,
    vals: &mut [O],
    mut grad: Option<&mut [O]>,
    s: &mut RowScratch<C>,
    wide: &mut (Vec<C>, Vec<C>),
    streaming: bool,
) where
    F: Fn(usize) -> [C; 3],
{
    let n = count(l_max);
    let same = std::any::TypeId::of::<C>() == std::any::TypeId::of::<O>();
    for (j, row) in vals.chunks_exact_mut(n).enumerate() {
        let g = grad.as_deref_mut().map(|g| &mut g[j * 3 * n..(j + 1) * 3 * n]);
        if same && streaming {
            let (wv, wg) = (&mut wide.0, &mut wide.1);
            point_q(t, l_max, cs, point(j), wv, g.is_some().then_some(&mut wg[..]), s);
            super::stream::copy(super::lanes::cast_mut::<O, C>(row), wv);
            if let Some(g) = g {
                super::stream::copy(super::lanes::cast_mut::<O, C>(g), wg);
            }
        } else if same {
            let row = super::lanes::cast_mut::<O, C>(row);
            let g = g.map(super::lanes::cast_mut::<O, C>);
            point_q(t, l_max, cs, point(j), row, g, s);
        } else {
            let (wv, wg) = (&mut wide.0, &mut wide.1);
            point_q(t, l_max, cs, point(j), wv, g.is_some().then_some(&mut wg[..]), s);
            for (d, v) in row.iter_mut().zip(wv.iter()) {
                *d = O::of(v.f64());
            }
            if let Some(g) = g {
                for (d, v) in g.iter_mut().zip(wg.iter()) {
                    *d = O::of(v.f64());
                }
            }
        }
    }
    if streaming {
        super::stream::fence();
    }
}

/// The unscaled polynomial kernel for one point (see the module docs).
#[inline(always)]
pub(crate) fn point_q<C: Real>(
    t: &QTables<C>,
    l_max: usize,
    cs: bool,
    p: [C; 3],
    vals: &mut [C],
    grad: Option<&mut [C]>,
    s: &mut RowScratch<C>,
) {
    let (u, inv_r) = super::unit(p);
    let [x, y, z] = u;
    let n = count(l_max);
    let flush = C::FLUSH;
    // C'_m = σ_m C_m, S'_m = σ_m S_m from (x + i y)^m, flushed below FLUSH (no subnormals).
    {
        let (mut cr, mut ci) = (C::one(), C::zero());
        let (mut pr, mut pi) = (C::zero(), C::zero()); // C_{m-1}, S_{m-1}
        for m in 0..=l_max {
            let sg = C::of(super::sigma(m, cs));
            s.cp[m] = sg * cr;
            s.sp[m] = sg * ci;
            if grad.is_some() {
                let mf = C::of(m as f64) * sg;
                s.xc[m] = mf * pr;
                s.yc[m] = -(mf * pi);
                s.xs[m] = mf * pi;
                s.ys[m] = mf * pr;
            }
            pr = cr;
            pi = ci;
            let nr = cr * x - ci * y;
            let ni = cr * y + ci * x;
            cr = if nr.abs() < flush { C::zero() } else { nr };
            ci = if ni.abs() < flush { C::zero() } else { ni };
        }
    }
    let [q0, q1, q2] = &mut s.q;
    for v in q1.iter_mut().chain(q2.iter_mut()) {
        *v = C::zero();
    }
    let (mut q0, mut q1, mut q2) = (q0, q1, q2);
    let mut grad = grad;
    for l in 0..=l_max {
        let base = tri(l, 0);
        {
            let a = &t.a[base..base + l];
            let b = &t.b[base..base + l];
            let (q0s, q1s, q2s) = (&mut q0[..l], &q1[..l], &q2[..l]);
            // [1] eq. 11: Q̄_l^m = a (z Q̄_{l-1}^m) - (a b) Q̄_{l-2}^m
            for m in 0..l {
                q0s[m] = a[m] * (z * q1s[m]) - b[m] * q2s[m];
            }
            q0[l] = t.qmm[l];
        }
        let row = &mut vals[l * l..(l + 1) * (l + 1)];
        let (neg, pos) = row.split_at_mut(l);
        for m in 0..=l {
            pos[m] = q0[m] * s.cp[m];
        }
        for j in 0..l {
            let m = l - j;
            neg[j] = q0[m] * s.sp[m];
        }
        if let Some(g) = grad.as_deref_mut() {
            let k = &t.k[base..=base + l];
            for m in 0..l {
                s.dz[m] = k[m] * q0[m + 1];
            }
            s.dz[l] = C::zero();
            let (gx, rest) = g.split_at_mut(n);
            let (gy, gz) = rest.split_at_mut(n);
            let r = l * l..(l + 1) * (l + 1);
            let (gxn, gxp) = gx[r.clone()].split_at_mut(l);
            let (gyn, gyp) = gy[r.clone()].split_at_mut(l);
            let (gzn, gzp) = gz[r].split_at_mut(l);
            for m in 0..=l {
                gxp[m] = q0[m] * s.xc[m];
                gyp[m] = q0[m] * s.yc[m];
                gzp[m] = s.dz[m] * s.cp[m];
            }
            for j in 0..l {
                let m = l - j;
                gxn[j] = q0[m] * s.xs[m];
                gyn[j] = q0[m] * s.ys[m];
                gzn[j] = s.dz[m] * s.sp[m];
            }
        }
        // rotate: q2 <- q1 (row l-1), q1 <- q0 (row l), q0 <- old q2 (reused)
        std::mem::swap(&mut q2, &mut q1);
        std::mem::swap(&mut q1, &mut q0);
    }
    if x == C::zero() && y == C::zero() {
        super::pole_values(l_max, z, vals);
    }
    if let Some(g) = grad {
        super::tangential(u, inv_r, g, n);
    }
}

