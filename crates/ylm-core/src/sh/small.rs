//! The small-degree kernel: `K` directions at a time, `l_max = L <= SMALL_MAX` fixed at
//! compile time, column by column in m with the two previous values of the three-term
//! recurrence held in registers (no arrays: stack round trips stall store forwarding).
//! The `K` directions are independent chains, which hides the latency of each chain.
//! At these degrees output bandwidth dominates, so each value costs one multiplication
//! and one store; values only (gradients use the lanes kernel).
//!
//! Same recurrences and the same rounding of every value as [`super::lanes`] (see
//! `legendre.rs`), in column order.

use crate::legendre::tri;
use crate::real::Real;

use super::lanes::LaneTables;

/// Largest l_max served by this kernel.
pub(crate) const SMALL_MAX: usize = 16;
const M: usize = SMALL_MAX + 1;
const T: usize = M * (M + 1) / 2;
/// Directions in flight.
const K: usize = 4;

#[inline(always)]
pub(crate) fn run_points<C: Real, const L: usize, F>(t: &LaneTables<C>, point: &F, vals: &mut [C], streaming: bool)
where
    F: Fn(usize) -> [C; 3],
{
    debug_assert!(L <= SMALL_MAX);
    let n = (L + 1) * (L + 1);
    let mut a = [C::zero(); T];
    let mut b = [C::zero(); T];
    let k = tri(L, L) + 1;
    a[..k].copy_from_slice(&t.q.a[..k]);
    b[..k].copy_from_slice(&t.q.b[..k]);
    let mut sig = [C::zero(); M];
    let mut qmm = [C::zero(); M];
    sig[..=L].copy_from_slice(&t.sigma[..=L]);
    qmm[..=L].copy_from_slice(&t.q.qmm[..=L]);
    let n_points = vals.len() / n;
    let mut groups = vals.chunks_exact_mut(K * n);
    let mut j = 0;
    // For outputs far larger than the caches, each group is formed in an L1-resident
    // buffer and streamed out (stream.rs); otherwise it is written in place.
    let mut buf = [C::zero(); K * M * M];
    let buf = &mut buf[..K * n];
    for g in &mut groups {
        let mut pts = [[C::zero(); 3]; K];
        for (i, p) in pts.iter_mut().enumerate() {
            *p = point(j + i);
        }
        if streaming {
            group::<C, L, K>(&a, &b, &sig, &qmm, &pts, buf, n);
            super::stream::copy(g, buf);
        } else {
            group::<C, L, K>(&a, &b, &sig, &qmm, &pts, g, n);
        }
        j += K;
    }
    if streaming {
        super::stream::fence();
    }
    let rest = groups.into_remainder();
    for (i, row) in rest.chunks_exact_mut(n).enumerate() {
        group::<C, L, 1>(&a, &b, &sig, &qmm, &[point(j + i)], row, n);
    }
    debug_assert_eq!(j + rest.len() / n.max(1), n_points);
}

#[inline(always)]
fn group<C: Real, const L: usize, const G: usize>(
    a: &[C; T],
    b: &[C; T],
    sig: &[C; M],
    qmm: &[C; M],
    pts: &[[C; 3]; G],
    rows: &mut [C],
    n: usize,
) {
    let mut x = [C::zero(); G];
    let mut y = [C::zero(); G];
    let mut z = [C::zero(); G];
    for i in 0..G {
        [x[i], y[i], z[i]] = super::unit(pts[i]).0;
    }
    let flush = C::FLUSH;
    let mut cr = [C::one(); G];
    let mut ci = [C::zero(); G];
    for m in 0..=L {
        let cm: [C; G] = std::array::from_fn(|i| sig[m] * cr[i]);
        let sm: [C; G] = std::array::from_fn(|i| sig[m] * ci[i]);
        let mut p2 = [C::zero(); G];
        let mut p1 = [qmm[m]; G];
        let r0 = m * m + m;
        for i in 0..G {
            rows[i * n + r0 + m] = p1[i] * cm[i];
            if m > 0 {
                rows[i * n + r0 - m] = p1[i] * sm[i];
            }
        }
        for l in m + 1..=L {
            let (al, bl) = (a[tri(l, m)], b[tri(l, m)]);
            let r0 = l * l + l;
            for i in 0..G {
                let p = al * (z[i] * p1[i]) - bl * p2[i];
                p2[i] = p1[i];
                p1[i] = p;
                rows[i * n + r0 + m] = p * cm[i];
                if m > 0 {
                    rows[i * n + r0 - m] = p * sm[i];
                }
            }
        }
        for i in 0..G {
            let nr = cr[i] * x[i] - ci[i] * y[i];
            let ni = cr[i] * y[i] + ci[i] * x[i];
            cr[i] = if nr.abs() < flush { C::zero() } else { nr };
            ci[i] = if ni.abs() < flush { C::zero() } else { ni };
        }
    }
    for i in 0..G {
        if x[i] == C::zero() && y[i] == C::zero() {
            super::pole_values(L, z[i], &mut rows[i * n..(i + 1) * n]);
        }
    }
}
