//! Real FFTs of eight signals of one length at once, one signal per SIMD lane.
//!
//! The rings of a ring grid share their length, so their FFTs can run side by side: each
//! complex value holds eight lanes, `Z { re: [f64; 8], im: [f64; 8] }`, and every operation
//! of the transform is one vector operation over the eight signals: one AVX-512 register, or
//! two AVX2 ones (eight lanes measured faster than four with AVX2 too: 4.4 against 5.6 µs per
//! signal at n = 2050, the twiddles loaded once per eight signals). Unlike one transform at a
//! time, this needs no shuffles, and a radix of any size vectorises as well as 2 or 4: the
//! 13-point butterflies of n_phi = 130 (l_max 64 on Gauss–Legendre) run as fast per point as
//! the radix-4 ones.
//!
//! The complex transform is the Stockham autosort form of the mixed-radix decimation in
//! frequency (the passes of FFTPACK, Swarztrauber 1982, as pocketfft keeps them): pass s of
//! radix p reads `cc[i + ido (q + p k)]` and writes `ch[i + ido (k + l1 j)]`, twiddled by
//! $e^{\pm 2\pi i\,j\,l_1 i/n}$, with l1 the product of the radices before it and
//! ido = n / (l1 p). Radices 4 and 2 have their own butterflies; an odd prime p pairs q with
//! p − q, so that a butterfly costs (p − 1)² real multiply-adds rather than 2p², unrolled for
//! p ≤ 13. Lengths with a
//! prime factor above [`MAX_PRIME`] are left to [`super::RealFft`].
//!
//! The lanes never mix: each lane's result is that of its signal alone, whatever the others
//! hold, and the same for the AVX-512, AVX2 and portable builds (one fixed order of
//! operations; the odd butterflies' multiply-adds are fused in all). `YLM_SIMD` caps the
//! level as for the transforms' kernels ([`super::simd_levels`]).
//!
//! Swarztrauber, P. N. (1982), "Vectorizing the FFTs", in Parallel Computations, ed.
//! G. Rodrigue, Academic Press, 51–83.
use std::f64::consts::PI;

/// Signals per batch.
pub(crate) const LANES: usize = 8;
/// The largest prime factor [`RealFftLanes`] takes. An odd-prime butterfly costs ~p real
/// products per point and lane, which at p ≤ 43 is still below one transform at a time.
pub(crate) const MAX_PRIME: usize = 43;

type V = [f64; LANES];

/// One complex value per lane.
#[derive(Clone, Copy, Default, Debug, PartialEq)]
pub(crate) struct Z {
    pub(crate) re: V,
    pub(crate) im: V,
}

#[inline(always)]
fn vadd(a: V, b: V) -> V {
    let mut r = [0.0; LANES];
    for i in 0..LANES {
        r[i] = a[i] + b[i];
    }
    r
}

#[inline(always)]
fn vsub(a: V, b: V) -> V {
    let mut r = [0.0; LANES];
    for i in 0..LANES {
        r[i] = a[i] - b[i];
    }
    r
}

#[inline(always)]
fn vscale(a: V, s: f64) -> V {
    let mut r = [0.0; LANES];
    for i in 0..LANES {
        r[i] = a[i] * s;
    }
    r
}

#[inline(always)]
fn zadd(a: Z, b: Z) -> Z {
    Z { re: vadd(a.re, b.re), im: vadd(a.im, b.im) }
}

#[inline(always)]
fn zsub(a: Z, b: Z) -> Z {
    Z { re: vsub(a.re, b.re), im: vsub(a.im, b.im) }
}

/// r + a · s, fused (one rounding; the same bits in the AVX2 and portable builds).
#[inline(always)]
fn vfma(a: V, s: f64, r: V) -> V {
    let mut o = [0.0; LANES];
    for i in 0..LANES {
        o[i] = a[i].mul_add(s, r[i]);
    }
    o
}

/// a · (c + i s) for a scalar c + i s.
#[inline(always)]
fn zmul(a: Z, (c, s): (f64, f64)) -> Z {
    Z {
        re: vsub(vscale(a.re, c), vscale(a.im, s)),
        im: vadd(vscale(a.re, s), vscale(a.im, c)),
    }
}

/// a · (c − i s).
#[inline(always)]
fn zmulc(a: Z, (c, s): (f64, f64)) -> Z {
    Z {
        re: vadd(vscale(a.re, c), vscale(a.im, s)),
        im: vsub(vscale(a.im, c), vscale(a.re, s)),
    }
}

/// (cos, sin) of 2π k / n, with k reduced mod n first so that the angle is exact to rounding.
fn root(k: usize, n: usize) -> (f64, f64) {
    let (s, c) = (2.0 * PI * (k % n) as f64 / n as f64).sin_cos();
    (c, s)
}

/// One Stockham pass.
struct Pass {
    p: usize,
    l1: usize,
    ido: usize,
    /// $e^{2\pi i\,j\,l_1 i / n}$ at `(j − 1)(ido − 1) + i − 1`, j = 1..p, i = 1..ido
    tw: Vec<(f64, f64)>,
    /// odd p: (cos, sin) of 2π j q / p at `(j − 1) h + q − 1`, j, q = 1..=h = (p − 1)/2
    roots: Vec<(f64, f64)>,
}

/// The complex DFT of one length on [`LANES`] lanes, both directions.
struct CfftLanes {
    n: usize,
    passes: Vec<Pass>,
}

/// The factors of n in pass order (4s, then 2, then odd primes ascending), or None where a
/// prime factor exceeds [`MAX_PRIME`].
fn factors(mut n: usize) -> Option<Vec<usize>> {
    let mut f = Vec::new();
    while n % 4 == 0 {
        f.push(4);
        n /= 4;
    }
    if n % 2 == 0 {
        f.push(2);
        n /= 2;
    }
    let mut p = 3;
    while n > 1 {
        if p > MAX_PRIME {
            return None;
        }
        while n % p == 0 {
            f.push(p);
            n /= p;
        }
        p += 2;
    }
    Some(f)
}

impl CfftLanes {
    fn new(n: usize) -> Option<Self> {
        let mut l1 = 1;
        let mut passes = Vec::new();
        for p in factors(n)? {
            let ido = n / (l1 * p);
            let mut tw = Vec::with_capacity((p - 1) * ido.saturating_sub(1));
            for j in 1..p {
                for i in 1..ido {
                    tw.push(root(j * l1 * i, n));
                }
            }
            let h = (p - 1) / 2;
            let mut roots = Vec::new();
            if p % 2 == 1 {
                for j in 1..=h {
                    for q in 1..=h {
                        roots.push(root(j * q, p));
                    }
                }
            }
            passes.push(Pass { p, l1, ido, tw, roots });
            l1 *= p;
        }
        Some(CfftLanes { n, passes })
    }

    /// In place on `x` (n), with `scratch` (n); `INV`: the sign of the exponent is +.
    #[inline(always)]
    fn process<const INV: bool>(&self, x: &mut [Z], scratch: &mut [Z]) {
        if !self.process_to::<INV>(x, scratch) {
            x.copy_from_slice(&scratch[..self.n]);
        }
    }

    /// [`Self::process`] without the last copy: true where the result is in x, false where
    /// it is in `scratch[..n]`.
    #[inline(always)]
    fn process_to<const INV: bool>(&self, x: &mut [Z], scratch: &mut [Z]) -> bool {
        let n = self.n;
        assert!(x.len() == n && scratch.len() >= n);
        let scratch = &mut scratch[..n];
        let mut in_x = true;
        for pass in &self.passes {
            if in_x {
                pass.run::<INV>(x, scratch);
            } else {
                pass.run::<INV>(scratch, x);
            }
            in_x = !in_x;
        }
        in_x
    }
}

impl Pass {
    /// Output j of butterfly (i, k), with its twiddle (none at i = 0 or j = 0).
    #[inline(always)]
    fn put<const INV: bool>(&self, ch: &mut [Z], i: usize, k: usize, j: usize, v: Z) {
        let (l1, ido) = (self.l1, self.ido);
        ch[i + ido * (k + l1 * j)] = if i == 0 || j == 0 {
            v
        } else if INV {
            zmul(v, self.tw[(j - 1) * (ido - 1) + i - 1])
        } else {
            zmulc(v, self.tw[(j - 1) * (ido - 1) + i - 1])
        };
    }

    #[inline(always)]
    fn run<const INV: bool>(&self, cc: &[Z], ch: &mut [Z]) {
        let (p, l1, ido) = (self.p, self.l1, self.ido);
        match p {
            4 => {
                for k in 0..l1 {
                    for i in 0..ido {
                        let b = i + ido * 4 * k;
                        let (a0, a1, a2, a3) = (cc[b], cc[b + ido], cc[b + 2 * ido], cc[b + 3 * ido]);
                        let (s02, d02) = (zadd(a0, a2), zsub(a0, a2));
                        let (s13, d13) = (zadd(a1, a3), zsub(a1, a3));
                        // ω = ±i: ω (a1 − a3)
                        let r = if INV {
                            Z { re: vsub([0.0; LANES], d13.im), im: d13.re }
                        } else {
                            Z { re: d13.im, im: vsub([0.0; LANES], d13.re) }
                        };
                        self.put::<INV>(ch, i, k, 0, zadd(s02, s13));
                        self.put::<INV>(ch, i, k, 1, zadd(d02, r));
                        self.put::<INV>(ch, i, k, 2, zsub(s02, s13));
                        self.put::<INV>(ch, i, k, 3, zsub(d02, r));
                    }
                }
            }
            2 => {
                for k in 0..l1 {
                    for i in 0..ido {
                        let (a0, a1) = (cc[i + ido * 2 * k], cc[i + ido * (1 + 2 * k)]);
                        self.put::<INV>(ch, i, k, 0, zadd(a0, a1));
                        self.put::<INV>(ch, i, k, 1, zsub(a0, a1));
                    }
                }
            }
            3 => self.odd::<INV, 1>(cc, ch),
            5 => self.odd::<INV, 2>(cc, ch),
            7 => self.odd::<INV, 3>(cc, ch),
            11 => self.odd::<INV, 5>(cc, ch),
            13 => self.odd::<INV, 6>(cc, ch),
            _ => self.odd_any::<INV>(cc, ch),
        }
    }

    /// The sums (s_q, d_q) = a_q ± a_{p−q}, q = 1..=h, of butterfly (i, k) into `s`, `d`,
    /// and b_0 = Σ a_q.
    #[inline(always)]
    fn pairs(&self, cc: &[Z], b: usize, s: &mut [Z], d: &mut [Z]) -> Z {
        let (p, ido) = (self.p, self.ido);
        let mut b0 = cc[b];
        for q in 0..s.len() {
            let (u, v) = (cc[b + ido * (q + 1)], cc[b + ido * (p - 1 - q)]);
            s[q] = zadd(u, v);
            d[q] = zsub(u, v);
            b0 = zadd(b0, s[q]);
        }
        b0
    }

    /// b_j = a_0 + Σ_q s_q cos θ_jq + i σ Σ_q d_q sin θ_jq and b_{p−j} with −σ, from the
    /// sums r = a_0 + Σ s cos and t = Σ d sin.
    #[inline(always)]
    fn out_pair<const INV: bool>(&self, ch: &mut [Z], i: usize, k: usize, j: usize, r: Z, t: Z) {
        // i t = (−t.im, t.re)
        let it = Z { re: vsub([0.0; LANES], t.im), im: t.re };
        let (bj, bpj) = if INV { (zadd(r, it), zsub(r, it)) } else { (zsub(r, it), zadd(r, it)) };
        self.put::<INV>(ch, i, k, j, bj);
        self.put::<INV>(ch, i, k, self.p - j, bpj);
    }

    /// An odd prime radix p = 2H + 1 with H fixed, unrolled.
    #[inline(always)]
    fn odd<const INV: bool, const H: usize>(&self, cc: &[Z], ch: &mut [Z]) {
        let (p, l1, ido) = (self.p, self.l1, self.ido);
        let mut roots = [[(0.0, 0.0); H]; H];
        for j in 0..H {
            roots[j].copy_from_slice(&self.roots[j * H..(j + 1) * H]);
        }
        for k in 0..l1 {
            for i in 0..ido {
                let (mut s, mut d) = ([Z::default(); H], [Z::default(); H]);
                let b = i + ido * p * k;
                let b0 = self.pairs(cc, b, &mut s, &mut d);
                self.put::<INV>(ch, i, k, 0, b0);
                let a0 = cc[b];
                for j in 0..H {
                    let (mut r, mut t) = (a0, Z::default());
                    for q in 0..H {
                        let (c, sn) = roots[j][q];
                        r = Z { re: vfma(s[q].re, c, r.re), im: vfma(s[q].im, c, r.im) };
                        t = Z { re: vfma(d[q].re, sn, t.re), im: vfma(d[q].im, sn, t.im) };
                    }
                    self.out_pair::<INV>(ch, i, k, j + 1, r, t);
                }
            }
        }
    }

    /// An odd prime radix of any size (≤ [`MAX_PRIME`]).
    #[inline(always)]
    fn odd_any<const INV: bool>(&self, cc: &[Z], ch: &mut [Z]) {
        let (p, l1, ido) = (self.p, self.l1, self.ido);
        let h = (p - 1) / 2;
        let mut s = [Z::default(); MAX_PRIME / 2];
        let mut d = [Z::default(); MAX_PRIME / 2];
        for k in 0..l1 {
            for i in 0..ido {
                let b = i + ido * p * k;
                let b0 = self.pairs(cc, b, &mut s[..h], &mut d[..h]);
                self.put::<INV>(ch, i, k, 0, b0);
                let a0 = cc[b];
                for j in 0..h {
                    let roots = &self.roots[j * h..(j + 1) * h];
                    let (mut rr, mut ri, mut tr, mut ti) = (a0.re, a0.im, [0.0; LANES], [0.0; LANES]);
                    for ((&(c, sn), sq), dq) in roots.iter().zip(&s[..h]).zip(&d[..h]) {
                        rr = vfma(sq.re, c, rr);
                        ri = vfma(sq.im, c, ri);
                        tr = vfma(dq.re, sn, tr);
                        ti = vfma(dq.im, sn, ti);
                    }
                    self.out_pair::<INV>(ch, i, k, j + 1, Z { re: rr, im: ri }, Z { re: tr, im: ti });
                }
            }
        }
    }
}

/// Work space of the batched transforms, for lengths up to n_max.
pub(crate) struct LaneBufs(Vec<Z>);

impl LaneBufs {
    pub(crate) fn new(n_max: usize) -> Self {
        LaneBufs(vec![Z::default(); 3 * (n_max / 2 + 1)])
    }
}

impl Z {
    /// Lane l of the values `x` (n real samples) as $z_j = x_{2j} + i x_{2j+1}$ into `z`.
    #[inline(always)]
    pub(crate) fn put_samples(z: &mut [Z], l: usize, x: impl Fn(usize) -> f64) {
        for (j, v) in z.iter_mut().enumerate() {
            v.re[l] = x(2 * j);
            v.im[l] = x(2 * j + 1);
        }
    }
}

/// The real ↔ half-complex DFT of even length n on [`LANES`] lanes, with [`super::RealFft`]'s
/// conventions and split: one complex transform of length n/2 on $z_j = x_{2j} + i x_{2j+1}$.
pub(crate) struct RealFftLanes {
    n: usize,
    c: CfftLanes,
    /// w^k = e^{−2πik/n}, k = 0..=n/4
    tw: Vec<(f64, f64)>,
    /// AVX2 + FMA, and AVX-512 ([`super::simd_levels`]; the same operations per lane at
    /// every level: the same bits)
    simd: bool,
    wide: bool,
}

impl RealFftLanes {
    /// The plan for length n, or None where n is odd, n/2 has a prime factor above
    /// [`MAX_PRIME`], or none above 7 (rustfft's AVX2 passes take those lengths one signal at
    /// a time faster: 256 in 300 ns per signal here, against 340–430 ns).
    pub(crate) fn new(n: usize) -> Option<Self> {
        if n % 2 == 1 || n < 2 || super::small_factors(n / 2) {
            return None;
        }
        Self::any(n)
    }

    /// [`Self::new`] without the rule against 7-smooth lengths.
    fn any(n: usize) -> Option<Self> {
        if n % 2 == 1 || n < 2 {
            return None;
        }
        let c = CfftLanes::new(n / 2)?;
        let tw = (0..=n / 4).map(|k| {
            let (c, s) = root(k, n);
            (c, -s)
        }).collect();
        let (simd, wide) = super::simd_levels();
        Some(RealFftLanes { n, c, tw, simd, wide })
    }

    /// The length n.
    pub(crate) fn len(&self) -> usize {
        self.n
    }

    /// `z` (n/2): $z_j = x_{2j} + i x_{2j+1}$ per lane, overwritten → `out` (n/2 + 1):
    /// X_k = Σ_j x_j e^{−2πijk/n}. `scratch`: n/2.
    pub(crate) fn forward(&self, z: &mut [Z], out: &mut [Z], scratch: &mut [Z]) {
        if self.wide {
            // SAFETY: `wide` is set only where the CPU has AVX-512F, AVX2 and FMA.
            unsafe { forward_avx512(self, z, out, scratch) }
        } else if self.simd {
            // SAFETY: `simd` is set only where the CPU has AVX2.
            unsafe { forward_avx2(self, z, out, scratch) }
        } else {
            forward_body(self, z, out, scratch)
        }
    }

    /// `spec` (n/2 + 1) → `z` (n/2): the unnormalised inverse, $x_{2j} + i x_{2j+1}$ per
    /// lane (Im X_0 and Im X_{n/2} ignored). `scratch`: n/2.
    pub(crate) fn inverse(&self, spec: &[Z], z: &mut [Z], scratch: &mut [Z]) {
        if self.wide {
            // SAFETY: as in forward.
            unsafe { inverse_avx512(self, spec, z, scratch) }
        } else if self.simd {
            // SAFETY: as in forward.
            unsafe { inverse_avx2(self, spec, z, scratch) }
        } else {
            inverse_body(self, spec, z, scratch)
        }
    }

    /// Forward transforms of `count` signals, [`LANES`] at a time, in `bufs` (from
    /// [`LaneBufs::new`] with n_max ≥ n). `input(s0, live, z)` writes the signals
    /// s0..s0 + live into lanes 0..live of `z` (n/2 values, [`Z::put_samples`]; all at once,
    /// so that the caller can fill each value's lanes together); `out(s, l, spec)` reads lane
    /// l of its spectrum (n/2 + 1 values). Lanes past `count` hold stale finite values, which
    /// never reach the live ones.
    pub(crate) fn forward_each(
        &self,
        bufs: &mut LaneBufs,
        count: usize,
        mut input: impl FnMut(usize, usize, &mut [Z]),
        mut out: impl FnMut(usize, usize, &[Z]),
    ) {
        let h = self.n / 2;
        let (z, rest) = bufs.0.split_at_mut(h);
        let (spec, scratch) = rest.split_at_mut(h + 1);
        for s0 in (0..count).step_by(LANES) {
            let live = (count - s0).min(LANES);
            input(s0, live, z);
            self.forward(z, spec, &mut scratch[..h]);
            for l in 0..live {
                out(s0 + l, l, spec);
            }
        }
    }

    /// Inverse transforms of `count` signals, [`LANES`] at a time, in `bufs`: `spec(s, l, X)`
    /// writes the n/2 + 1 values X_k of signal s into lane l, and `out(s0, live, z)` reads
    /// lanes 0..live of the result, signals s0..s0 + live (n/2 values $x_{2j} + i x_{2j+1}$,
    /// unnormalised; all at once, so that the caller can read each value's lanes together).
    pub(crate) fn inverse_each(
        &self,
        bufs: &mut LaneBufs,
        count: usize,
        mut spec: impl FnMut(usize, usize, &mut [Z]),
        mut out: impl FnMut(usize, usize, &[Z]),
    ) {
        let h = self.n / 2;
        let (z, rest) = bufs.0.split_at_mut(h);
        let (spec4, scratch) = rest.split_at_mut(h + 1);
        for s0 in (0..count).step_by(LANES) {
            let live = (count - s0).min(LANES);
            for l in 0..live {
                spec(s0 + l, l, spec4);
            }
            self.inverse(spec4, z, &mut scratch[..h]);
            out(s0, live, z);
        }
    }

    #[cfg(test)]
    fn portable(mut self) -> Self {
        self.simd = false;
        self.wide = false;
        self
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn forward_avx2(f: &RealFftLanes, z: &mut [Z], out: &mut [Z], scratch: &mut [Z]) {
    forward_body(f, z, out, scratch)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn inverse_avx2(f: &RealFftLanes, spec: &[Z], z: &mut [Z], scratch: &mut [Z]) {
    inverse_body(f, spec, z, scratch)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
unsafe fn forward_avx512(f: &RealFftLanes, z: &mut [Z], out: &mut [Z], scratch: &mut [Z]) {
    forward_body(f, z, out, scratch)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
unsafe fn inverse_avx512(f: &RealFftLanes, spec: &[Z], z: &mut [Z], scratch: &mut [Z]) {
    inverse_body(f, spec, z, scratch)
}

#[cfg(not(target_arch = "x86_64"))]
unsafe fn forward_avx512(f: &RealFftLanes, z: &mut [Z], out: &mut [Z], scratch: &mut [Z]) {
    forward_body(f, z, out, scratch)
}

#[cfg(not(target_arch = "x86_64"))]
unsafe fn inverse_avx512(f: &RealFftLanes, spec: &[Z], z: &mut [Z], scratch: &mut [Z]) {
    inverse_body(f, spec, z, scratch)
}

#[cfg(not(target_arch = "x86_64"))]
unsafe fn forward_avx2(f: &RealFftLanes, z: &mut [Z], out: &mut [Z], scratch: &mut [Z]) {
    forward_body(f, z, out, scratch)
}

#[cfg(not(target_arch = "x86_64"))]
unsafe fn inverse_avx2(f: &RealFftLanes, spec: &[Z], z: &mut [Z], scratch: &mut [Z]) {
    inverse_body(f, spec, z, scratch)
}

#[inline(always)]
fn conj(a: Z) -> Z {
    Z { re: a.re, im: vsub([0.0; LANES], a.im) }
}

#[inline(always)]
fn forward_body(f: &RealFftLanes, z: &mut [Z], out: &mut [Z], scratch: &mut [Z]) {
    let h = f.n / 2;
    assert!(z.len() == h && out.len() == h + 1);
    // the forward transform as the conjugate of the inverse one of the conjugate: one set of
    // passes, whose machine code measured 1.5× faster than the forward instance's
    // (the conjugations by index, one register each: iterated, LLVM's AVX-512 code went
    // through gathers and scatters across eight values at a time; the second one is taken
    // where the loop below reads each value)
    for j in 0..h {
        // (black_box: each j alone, so that the loop is not vectorised across values)
        let v = &mut z[std::hint::black_box(j)];
        v.im = vsub([0.0; LANES], v.im);
    }
    let z: &[Z] = if f.c.process_to::<true>(z, scratch) { z } else { scratch };
    // k and h − k together: E = (Z_k + Z*_{h−k})/2, O = (Z_k − Z*_{h−k})/(2i)
    let z0 = conj(z[0]);
    out[0] = Z { re: vadd(z0.re, z0.im), im: [0.0; LANES] };
    out[h] = Z { re: vsub(z0.re, z0.im), im: [0.0; LANES] };
    for k in 1..=h / 2 {
        // (z[h − k] conjugated twice, as by the pass and then here before: the same bits
        // where its imaginary part is −0)
        let (a, b) = (conj(z[k]), conj(conj(z[h - k])));
        let s = zadd(a, b);
        let e = Z { re: vscale(s.re, 0.5), im: vscale(s.im, 0.5) };
        let df = zsub(a, b);
        let d = Z { re: vscale(df.re, 0.5), im: vscale(df.im, 0.5) };
        let o = Z { re: d.im, im: vsub([0.0; LANES], d.re) };
        let wo = zmul(o, f.tw[k]);
        out[k] = zadd(e, wo);
        out[h - k] = conj(zsub(e, wo));
    }
}

#[inline(always)]
fn inverse_body(f: &RealFftLanes, spec: &[Z], z: &mut [Z], scratch: &mut [Z]) {
    let h = f.n / 2;
    assert!(z.len() == h && spec.len() == h + 1);
    // Z_k = E_k + i O_k, E_k = X_k + X*_{h−k}, O_k = (X_k − X*_{h−k}) / w^k (× 2 for n x)
    let (x0, xh) = (spec[0].re, spec[h].re);
    z[0] = Z { re: vadd(x0, xh), im: vsub(x0, xh) };
    for k in 1..=h / 2 {
        let (a, b) = (spec[k], conj(spec[h - k]));
        let e = zadd(a, b);
        let o = zmulc(zsub(a, b), f.tw[k]);
        z[k] = Z { re: vsub(e.re, o.im), im: vadd(e.im, o.re) };
        z[h - k] = Z { re: vadd(e.re, o.im), im: vsub(o.re, e.im) };
    }
    f.c.process::<true>(z, scratch);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fft::{Planner, RealFft};
    use crate::test_data::data;

    type C64 = rustfft::num_complex::Complex<f64>;

    #[test]
    fn factors_in_pass_order() {
        assert_eq!(factors(65), Some(vec![5, 13]));
        assert_eq!(factors(1025), Some(vec![5, 5, 41]));
        assert_eq!(factors(96), Some(vec![4, 4, 2, 3]));
        assert_eq!(factors(1), Some(vec![]));
        assert_eq!(factors(257), None);
        assert_eq!(factors(2 * 47), None);
    }

    /// Each lane against [`RealFft`] (rustfft and this crate's Rader steps, an independent
    /// algorithm), forward and inverse, for lengths with each kind of pass: radix 4, 2, small
    /// and large odd primes, repeated factors. Tolerance 1e-14 relative to the largest value:
    /// both are O(ε log n) accurate and n ≤ 4100 here. Also: the AVX2 and portable builds give
    /// the same bits, and a lane's result does not depend on the other lanes.
    #[test]
    fn lanes_match_the_one_signal_transform() {
        let mut planner = Planner::new();
        for n in [2usize, 4, 6, 8, 10, 26, 30, 130, 258, 2 * 43, 2 * 41 * 25, 512, 2 * 3 * 3 * 3 * 19, 4 * 7 * 11 * 3] {
            let f4 = RealFftLanes::any(n).unwrap();
            let p4 = RealFftLanes::any(n).unwrap().portable();
            let f1 = RealFft::new(n, &mut planner);
            let h = n / 2;
            let x: Vec<Vec<f64>> = (0..LANES).map(|l| data(n, (31 * n + l) as u64)).collect();
            let mut z = vec![Z::default(); h];
            for j in 0..h {
                for l in 0..LANES {
                    z[j].re[l] = x[l][2 * j];
                    z[j].im[l] = x[l][2 * j + 1];
                }
            }
            let (mut out, mut out_p) = (vec![Z::default(); h + 1], vec![Z::default(); h + 1]);
            let mut scratch = vec![Z::default(); h];
            f4.forward(&mut z.clone(), &mut out, &mut scratch);
            p4.forward(&mut z.clone(), &mut out_p, &mut scratch);
            assert_eq!(out, out_p, "n {n}: AVX2 and portable forward differ");
            let mut sc1 = vec![C64::default(); f1.scratch_len()];
            for l in 0..LANES {
                let mut want = vec![C64::default(); h + 1];
                f1.forward(&x[l], &mut want, &mut sc1);
                let scale = want.iter().map(|v| v.norm()).fold(0.0, f64::max);
                for k in 0..=h {
                    let e = (C64::new(out[k].re[l], out[k].im[l]) - want[k]).norm() / scale;
                    assert!(e < 1e-14, "n {n} lane {l} k {k}: forward {e:e}");
                }
            }
            // inverse of the forward result: n x
            let (mut back, mut back_p) = (vec![Z::default(); h], vec![Z::default(); h]);
            f4.inverse(&out, &mut back, &mut scratch);
            p4.inverse(&out, &mut back_p, &mut scratch);
            assert_eq!(back, back_p, "n {n}: AVX2 and portable inverse differ");
            for l in 0..LANES {
                let spec: Vec<C64> = (0..=h).map(|k| C64::new(out[k].re[l], out[k].im[l])).collect();
                let mut want = vec![0.0; n];
                f1.inverse(&spec, &mut want, &mut sc1);
                let scale = want.iter().map(|v| v.abs()).fold(0.0, f64::max);
                for j in 0..h {
                    let e = (back[j].re[l] - want[2 * j]).abs().max((back[j].im[l] - want[2 * j + 1]).abs()) / scale;
                    assert!(e < 1e-14, "n {n} lane {l} j {j}: inverse {e:e}");
                    let e = (back[j].re[l] / n as f64 - x[l][2 * j]).abs();
                    assert!(e < 1e-13, "n {n}: round trip {e:e}");
                }
            }
            // lane independence: lane 0's signal alone (other lanes zero) gives lane 0's bits
            let mut z0 = vec![Z::default(); h];
            for j in 0..h {
                z0[j].re[0] = z[j].re[0];
                z0[j].im[0] = z[j].im[0];
            }
            let mut out0 = vec![Z::default(); h + 1];
            f4.forward(&mut z0, &mut out0, &mut scratch);
            for k in 0..=h {
                assert_eq!((out0[k].re[0], out0[k].im[0]), (out[k].re[0], out[k].im[0]), "n {n}: lanes mix");
            }
        }
        assert!(RealFftLanes::new(7).is_none() && RealFftLanes::new(2 * 257).is_none() && RealFftLanes::new(256).is_none());
        assert!(RealFftLanes::new(130).is_some() && RealFftLanes::new(2050).is_some());
    }
}

#[cfg(test)]
mod timing {
    use super::*;
    use crate::fft::{Planner, RealFft};
    use rustfft::num_complex::Complex;
    use std::time::Instant;

    /// `cargo test --release -p ylm-core --lib fft::lanes::timing -- --ignored --nocapture`:
    /// ns per signal, LANES signals one at a time (RealFft) against one batch of LANES.
    #[test]
    #[ignore]
    fn lanes_against_one_at_a_time() {
        let mut planner = Planner::new();
        for n in [130usize, 256, 258, 1026, 2050] {
            let f1 = RealFft::new(n, &mut planner);
            let f4 = RealFftLanes::any(n);
            let h = n / 2;
            let x = crate::test_data::data(n, 3);
            let mut spec = vec![Complex::new(0.0, 0.0); h + 1];
            let mut sc = vec![Complex::new(0.0, 0.0); f1.scratch_len()];
            let mut y = vec![0.0; n];
            let (mut z, mut s4, mut sc4) = (vec![Z::default(); h], vec![Z::default(); h + 1], vec![Z::default(); h]);
            let reps = 2_000_000 / n;
            let mut best = [f64::INFINITY; 4];
            for _ in 0..7 {
                let t = Instant::now();
                for _ in 0..reps * LANES {
                    f1.forward(&x, &mut spec, &mut sc);
                }
                best[0] = best[0].min(t.elapsed().as_secs_f64() / (reps * LANES) as f64);
                let t = Instant::now();
                for _ in 0..reps * LANES {
                    f1.inverse(&spec, &mut y, &mut sc);
                }
                best[1] = best[1].min(t.elapsed().as_secs_f64() / (reps * LANES) as f64);
                if let Some(f4) = &f4 {
                    let t = Instant::now();
                    for _ in 0..reps {
                        for (j, v) in z.iter_mut().enumerate() {
                            *v = Z { re: [x[2 * j]; LANES], im: [x[2 * j + 1]; LANES] };
                        }
                        f4.forward(&mut z, &mut s4, &mut sc4);
                    }
                    best[2] = best[2].min(t.elapsed().as_secs_f64() / (reps * LANES) as f64);
                    let t = Instant::now();
                    for _ in 0..reps {
                        f4.inverse(&s4, &mut z, &mut sc4);
                    }
                    best[3] = best[3].min(t.elapsed().as_secs_f64() / (reps * LANES) as f64);
                }
            }
            println!(
                "n {n:5}: one at a time fwd {:7.0} inv {:7.0} ns; lanes fwd {:7.0} inv {:7.0} ns per signal",
                best[0] * 1e9, best[1] * 1e9, best[2] * 1e9, best[3] * 1e9
            );
        }
    }
}
