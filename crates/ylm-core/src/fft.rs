//! Real FFTs of any length, for the rings of [`crate::sht`].
//!
//! rustfft computes the smooth part of a length (its prime factors ≤ 31, which it has
//! butterflies for) very fast. For a larger prime p it runs Rader's algorithm, which turns the
//! p-point DFT into a cyclic convolution of length p − 1, but computes the permutation
//! g^r mod p with a 64-bit division per element: measured here, its 41-point transform costs
//! as much as 300 points of a power of two, and n_phi = 2 l_max + 2 rings meet such primes
//! often (2050 = 2·5²·41 at l_max 1024; 4098 = 2·3·683 at l_max 2048). This module keeps
//! rustfft for the smooth factors and uses its own Rader step, with the permutations and the
//! convolution kernel's spectrum tabulated once per plan, joined by rustfft's mixed-radix
//! step.
//!
//! [`RealFft`] is the real ↔ half-complex transform on top (the usual packing of a real
//! sequence of even length n into a complex one of length n/2), with realfft's conventions:
//! the forward transform gives X_k = Σ_j x_j e^{−2πijk/n} for k = 0..=n/2, the inverse is
//! unnormalised (it returns n·x from the X of x) and ignores the imaginary parts of X_0 and,
//! for even n, X_{n/2}.
//!
//! Rader, C. M. (1968), "Discrete Fourier transforms when the number of data samples is
//! prime", Proc. IEEE 56(6), 1107–1108.
use rustfft::num_complex::Complex;
use rustfft::algorithm::MixedRadix;
use rustfft::{Direction, Fft, FftDirection, FftPlanner, Length};
use std::collections::HashMap;
use std::sync::Arc;

pub(crate) mod lanes;

type C64 = Complex<f64>;

/// The SIMD levels the transforms and their lane FFTs run: (AVX2 + FMA, AVX-512F), the best
/// the CPU has, or fewer where the environment variable `YLM_SIMD` says `avx2` or `portable`
/// (for timing one against the other: every level gives the same bits).
pub(crate) fn simd_levels() -> (bool, bool) {
    #[cfg(target_arch = "x86_64")]
    let (simd, wide) = {
        let simd = is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma");
        (simd, simd && is_x86_feature_detected!("avx512f"))
    };
    #[cfg(not(target_arch = "x86_64"))]
    let (simd, wide) = (false, false);
    match std::env::var("YLM_SIMD").as_deref() {
        Ok("portable") => (false, false),
        Ok("avx2") => (simd, false),
        _ => (simd, wide),
    }
}

/// The largest prime rustfft has a butterfly for; larger primes go through [`Rader`].
const SMOOTH: usize = 31;

/// Plans complex FFTs of any length: rustfft's planner for smooth lengths, [`Rader`] steps
/// for the primes above 31, and rustfft's mixed-radix step between them. Caches by
/// (length, direction).
pub(crate) struct Planner {
    inner: FftPlanner<f64>,
    cache: HashMap<(usize, bool), Arc<dyn Fft<f64>>>,
}

impl Planner {
    pub(crate) fn new() -> Self {
        Planner {
            inner: FftPlanner::new(),
            cache: HashMap::new(),
        }
    }

    /// A complex FFT of length `n` ≥ 1 in direction `dir`.
    pub(crate) fn plan(&mut self, n: usize, dir: FftDirection) -> Arc<dyn Fft<f64>> {
        let key = (n, dir == FftDirection::Forward);
        if let Some(f) = self.cache.get(&key) {
            return f.clone();
        }
        let (smooth, big) = split_factors(n);
        let mut f: Option<Arc<dyn Fft<f64>>> =
            (smooth > 1 || big.is_empty()).then(|| self.inner.plan_fft(smooth, dir));
        for p in big {
            let r: Arc<dyn Fft<f64>> = Arc::new(Rader::new(p, dir, self));
            f = Some(match f {
                None => r,
                Some(g) => Arc::new(MixedRadix::new(g, r)),
            });
        }
        let f = f.expect("n ≥ 1 has a plan");
        self.cache.insert(key, f.clone());
        f
    }
}

/// n = smooth · Π big: the product of the prime factors ≤ 31 and the larger primes (with
/// multiplicity, ascending).
fn split_factors(mut n: usize) -> (usize, Vec<usize>) {
    let (mut smooth, mut big) = (1, Vec::new());
    let mut p = 2;
    while p * p <= n {
        while n % p == 0 {
            if p <= SMOOTH {
                smooth *= p;
            } else {
                big.push(p);
            }
            n /= p;
        }
        p += 1;
    }
    if n > 1 {
        if n <= SMOOTH {
            smooth *= n;
        } else {
            big.push(n);
        }
    }
    (smooth, big)
}

/// Whether every prime factor of n is ≤ 7, the lengths rustfft is fastest at.
fn small_factors(mut n: usize) -> bool {
    for p in [2, 3, 5, 7] {
        while n % p == 0 {
            n /= p;
        }
    }
    n == 1
}

/// x^e mod m for m < 2^32.
fn pow_mod(mut x: u64, mut e: u64, m: u64) -> u64 {
    let mut r = 1 % m;
    x %= m;
    while e > 0 {
        if e & 1 == 1 {
            r = r * x % m;
        }
        x = x * x % m;
        e >>= 1;
    }
    r
}

/// The smallest primitive root of the prime p: g whose powers g^{(p−1)/f} ≠ 1 for every
/// prime factor f of p − 1.
fn primitive_root(p: usize) -> usize {
    let (mut fs, mut r, mut f) = (Vec::new(), p - 1, 2);
    while f * f <= r {
        if r % f == 0 {
            fs.push(f);
            while r % f == 0 {
                r /= f;
            }
        }
        f += 1;
    }
    if r > 1 {
        fs.push(r);
    }
    (2..p)
        .find(|&g| {
            fs.iter()
                .all(|&f| pow_mod(g as u64, ((p - 1) / f) as u64, p as u64) != 1)
        })
        .expect("a prime has a primitive root")
}

/// Rader's algorithm for a prime length p with its index maps tabulated: with g a primitive
/// root, $y_{g^q} = x_0 + \sum_r x_{g^{-r}} w^{g^{q-r}}$ (w = e^{∓2πi/p}) is a cyclic
/// convolution of length p − 1, computed by two FFTs of length p − 1 against the stored
/// spectrum of $b_s = w^{g^s}$; $y_0 = x_0 + \sum_r x_{g^{-r}}$ is the convolution input's
/// DC term.
struct Rader {
    len: usize,
    /// length of the convolution: p − 1, or a power of two ≥ 2p − 3 (zero-padded)
    conv: usize,
    dir: FftDirection,
    fwd: Arc<dyn Fft<f64>>,
    inv: Arc<dyn Fft<f64>>,
    /// g^{−r} mod p, r = 0..p−1
    gather: Vec<u32>,
    /// g^q mod p, q = 0..p−1
    scatter: Vec<u32>,
    /// FFT(b) / conv (b wrapped where zero-padded)
    kernel: Vec<C64>,
    inner_scratch: usize,
}

impl Rader {
    fn new(p: usize, dir: FftDirection, planner: &mut Planner) -> Self {
        let q = p - 1;
        let g = primitive_root(p) as u64;
        let ginv = pow_mod(g, (p - 2) as u64, p as u64);
        let (mut gather, mut scatter) = (Vec::with_capacity(q), Vec::with_capacity(q));
        let (mut a, mut b) = (1u64, 1u64);
        for _ in 0..q {
            gather.push(a as u32);
            scatter.push(b as u32);
            a = a * ginv % p as u64;
            b = b * g % p as u64;
        }
        // the convolution: cyclic of length p − 1 where that length is smooth, else the
        // same cyclic convolution as a zero-padded linear one of length 2^k ≥ 2p − 3
        let m = if small_factors(q) {
            q
        } else {
            (2 * q - 1).next_power_of_two()
        };
        let fwd = planner.plan(m, FftDirection::Forward);
        let inv = planner.plan(m, FftDirection::Inverse);
        let sign = if dir == FftDirection::Forward { -1.0 } else { 1.0 };
        let bs = |s: usize| {
            let e = scatter[s % q];
            let (sn, c) = (sign * 2.0 * std::f64::consts::PI * e as f64 / p as f64).sin_cos();
            C64::new(c / m as f64, sn / m as f64)
        };
        // b'_s = b_s for s < q and b'_{m−t} = b_{q−t} (t = 1..q−1): wrapped, so that the
        // linear convolution's first q outputs are the cyclic ones
        let mut kernel = vec![C64::new(0.0, 0.0); m];
        for (s, v) in kernel.iter_mut().enumerate().take(q) {
            *v = bs(s);
        }
        if m > q {
            for t in 1..q {
                kernel[m - t] = bs(q - t);
            }
        }
        fwd.process(&mut kernel);
        let inner_scratch = fwd
            .get_inplace_scratch_len()
            .max(inv.get_inplace_scratch_len());
        Rader {
            len: p,
            conv: m,
            dir,
            fwd,
            inv,
            gather,
            scatter,
            kernel,
            inner_scratch,
        }
    }

    /// One transform of `x` (p values) in place; `scratch` ≥ conv + inner scratch.
    fn one(&self, x: &mut [C64], scratch: &mut [C64]) {
        let (a, inner) = scratch.split_at_mut(self.conv);
        for (v, &i) in a.iter_mut().zip(&self.gather) {
            *v = x[i as usize];
        }
        a[self.len - 1..].iter_mut().for_each(|v| *v = C64::new(0.0, 0.0));
        self.fwd.process_with_scratch(a, &mut inner[..self.inner_scratch]);
        let x0 = x[0];
        x[0] = x0 + a[0];
        for (v, k) in a.iter_mut().zip(&self.kernel) {
            *v *= k;
        }
        self.inv.process_with_scratch(a, &mut inner[..self.inner_scratch]);
        for (v, &i) in a.iter().zip(&self.scatter) {
            x[i as usize] = x0 + v;
        }
    }
}

impl Length for Rader {
    fn len(&self) -> usize {
        self.len
    }
}

impl Direction for Rader {
    fn fft_direction(&self) -> FftDirection {
        self.dir
    }
}

impl Fft<f64> for Rader {
    fn process_with_scratch(&self, buffer: &mut [C64], scratch: &mut [C64]) {
        for x in buffer.chunks_exact_mut(self.len) {
            self.one(x, scratch);
        }
    }

    fn process_outofplace_with_scratch(
        &self,
        input: &mut [C64],
        output: &mut [C64],
        scratch: &mut [C64],
    ) {
        output.copy_from_slice(input);
        self.process_with_scratch(output, scratch);
    }

    fn process_immutable_with_scratch(
        &self,
        input: &[C64],
        output: &mut [C64],
        scratch: &mut [C64],
    ) {
        output.copy_from_slice(input);
        self.process_with_scratch(output, scratch);
    }

    fn get_inplace_scratch_len(&self) -> usize {
        self.conv + self.inner_scratch
    }

    fn get_outofplace_scratch_len(&self) -> usize {
        self.get_inplace_scratch_len()
    }

    fn get_immutable_scratch_len(&self) -> usize {
        self.get_inplace_scratch_len()
    }
}

/// The real ↔ half-complex DFT of length n (module docs for the conventions). Even n: one
/// complex FFT of length n/2 on $z_j = x_{2j} + i x_{2j+1}$ and the usual split
/// $X_k = E_k + w^k O_k$; odd n: a complex FFT of length n.
pub(crate) struct RealFft {
    n: usize,
    fwd: Arc<dyn Fft<f64>>,
    inv: Arc<dyn Fft<f64>>,
    /// even n: w^k = e^{−2πik/n}, k = 0..n/2
    tw: Vec<C64>,
    scratch: usize,
    /// whether the AVX2 split loops run (the same operations as the portable ones, so the
    /// same bits)
    simd: bool,
}

impl RealFft {
    /// The plan for length `n` ≥ 1.
    pub(crate) fn new(n: usize, planner: &mut Planner) -> Self {
        let m = if n % 2 == 0 { n / 2 } else { n };
        let fwd = planner.plan(m, FftDirection::Forward);
        let inv = planner.plan(m, FftDirection::Inverse);
        let tw = if n % 2 == 0 {
            (0..n / 2)
                .map(|k| {
                    let (s, c) = (-2.0 * std::f64::consts::PI * k as f64 / n as f64).sin_cos();
                    C64::new(c, s)
                })
                .collect()
        } else {
            Vec::new()
        };
        let scratch = m + fwd
            .get_inplace_scratch_len()
            .max(inv.get_inplace_scratch_len());
        RealFft {
            n,
            fwd,
            inv,
            tw,
            scratch,
            simd: split::available(),
        }
    }

    /// The length n.
    pub(crate) fn len(&self) -> usize {
        self.n
    }

    /// Length of the complex scratch buffer the transforms need.
    pub(crate) fn scratch_len(&self) -> usize {
        self.scratch
    }

    /// `x` (n) → `out` (n/2 + 1): X_k = Σ_j x_j e^{−2πijk/n}.
    pub(crate) fn forward(&self, x: &[f64], out: &mut [C64], scratch: &mut [C64]) {
        let n = self.n;
        assert!(x.len() == n && out.len() == n / 2 + 1 && scratch.len() >= self.scratch);
        if n % 2 == 1 {
            let (z, inner) = scratch.split_at_mut(n);
            for (v, &a) in z.iter_mut().zip(x) {
                *v = C64::new(a, 0.0);
            }
            self.fwd.process_with_scratch(z, inner);
            out.copy_from_slice(&z[..n / 2 + 1]);
            return;
        }
        let h = n / 2;
        let (z, inner) = scratch.split_at_mut(h);
        for (j, v) in z.iter_mut().enumerate() {
            *v = C64::new(x[2 * j], x[2 * j + 1]);
        }
        self.fwd.process_with_scratch(z, inner);
        // k and h − k together: E = (Z_k + Z*_{h−k})/2, O = (Z_k − Z*_{h−k})/(2i)
        let z0 = z[0];
        out[0] = C64::new(z0.re + z0.im, 0.0);
        out[h] = C64::new(z0.re - z0.im, 0.0);
        let mut k0 = 1;
        if self.simd {
            // SAFETY: `simd` is set only where split::available() said so.
            k0 = unsafe { split::forward(z, &self.tw, out) };
        }
        for k in k0..=h / 2 {
            let (a, b) = (z[k], z[h - k].conj());
            let e = (a + b) * 0.5;
            let d = (a - b) * 0.5;
            let o = C64::new(d.im, -d.re);
            let wo = self.tw[k] * o;
            out[k] = e + wo;
            // X_{h−k} = E*_k − (w^k O_k)*
            out[h - k] = (e - wo).conj();
        }
    }

    /// `spec` (n/2 + 1) → `x` (n): x_j = Σ_{k=0}^{n−1} X_k e^{2πijk/n} with X_{n−k} = X_k*
    /// (unnormalised; Im X_0 and, for even n, Im X_{n/2} ignored). `spec` is left as is.
    pub(crate) fn inverse(&self, spec: &[C64], x: &mut [f64], scratch: &mut [C64]) {
        let n = self.n;
        assert!(x.len() == n && spec.len() == n / 2 + 1 && scratch.len() >= self.scratch);
        if n % 2 == 1 {
            let (z, inner) = scratch.split_at_mut(n);
            z[0] = C64::new(spec[0].re, 0.0);
            for k in 1..=n / 2 {
                z[k] = spec[k];
                z[n - k] = spec[k].conj();
            }
            self.inv.process_with_scratch(z, inner);
            for (v, a) in x.iter_mut().zip(z.iter()) {
                *v = a.re;
            }
            return;
        }
        let h = n / 2;
        let (z, inner) = scratch.split_at_mut(h);
        // Z_k = E_k + i O_k, E_k = X_k + X*_{h−k}, O_k = (X_k − X*_{h−k}) / w^k (× 2 for n x)
        let (x0, xh) = (spec[0].re, spec[h].re);
        z[0] = C64::new(x0 + xh, x0 - xh);
        let mut k0 = 1;
        if self.simd {
            // SAFETY: `simd` is set only where split::available() said so.
            k0 = unsafe { split::inverse(spec, &self.tw, z) };
        }
        for k in k0..=h / 2 {
            let (a, b) = (spec[k], spec[h - k].conj());
            let e = a + b;
            let o = (a - b) * self.tw[k].conj();
            // Z_k = e + i o; Z_{h−k} = e* + i o* (the same split from h − k)
            z[k] = C64::new(e.re - o.im, e.im + o.re);
            z[h - k] = C64::new(e.re + o.im, -e.im + o.re);
        }
        self.inv.process_with_scratch(z, inner);
        for (j, v) in z.iter().enumerate() {
            x[2 * j] = v.re;
            x[2 * j + 1] = v.im;
        }
    }
}

/// The split loops of [`RealFft`] two frequencies at a time in AVX2 (k, k + 1 with
/// h − k, h − k − 1). Products and sums in the order of the portable loop, without fused
/// multiply-adds, so the bits are the same. Each returns the first k left to the portable
/// loop.
#[cfg(target_arch = "x86_64")]
mod split {
    use super::C64;
    use std::arch::x86_64::*;

    pub fn available() -> bool {
        is_x86_feature_detected!("avx2")
    }

    /// [v_k, v_{k+1}] ↔ [v_{k+1}, v_k]
    #[inline]
    #[target_feature(enable = "avx2")]
    fn swap_halves(v: __m256d) -> __m256d {
        _mm256_permute2f128_pd::<0x01>(v, v)
    }

    /// Forward: `out[k]` and `out[h − k]` from the complex FFT `z` (length h) and the
    /// twiddles `tw` (w^k, k < h).
    ///
    /// # Safety
    /// The CPU must have AVX2 ([`available`]).
    #[target_feature(enable = "avx2")]
    pub unsafe fn forward(z: &[C64], tw: &[C64], out: &mut [C64]) -> usize {
        let h = z.len();
        assert!(tw.len() >= h && out.len() > h);
        let (zp, tp, op) = (z.as_ptr() as *const f64, tw.as_ptr() as *const f64, out.as_mut_ptr() as *mut f64);
        let im_sign = _mm256_setr_pd(0.0, -0.0, 0.0, -0.0);
        let half = _mm256_set1_pd(0.5);
        let mut k = 1;
        // lanes k, k + 1 and h − k, h − k − 1 distinct: k + 1 < h − k − 1
        while 2 * k + 2 < h {
            // SAFETY: k + 1 < h and h − k − 1 ≥ 1 index z, tw (≥ h entries) and out (h + 1).
            unsafe {
                let a = _mm256_loadu_pd(zp.add(2 * k));
                // conj(z_{h−k}), conj(z_{h−k−1})
                let b = _mm256_xor_pd(swap_halves(_mm256_loadu_pd(zp.add(2 * (h - k - 1)))), im_sign);
                let e = _mm256_mul_pd(_mm256_add_pd(a, b), half);
                let d = _mm256_mul_pd(_mm256_sub_pd(a, b), half);
                // o = (d.im, −d.re)
                let o = _mm256_xor_pd(_mm256_permute_pd::<0b0101>(d), im_sign);
                let t = _mm256_loadu_pd(tp.add(2 * k));
                let (tre, tim) = (_mm256_movedup_pd(t), _mm256_permute_pd::<0b1111>(t));
                // w o = (t.re o.re − t.im o.im, t.re o.im + t.im o.re)
                let p1 = _mm256_mul_pd(tre, o);
                let p2 = _mm256_mul_pd(tim, _mm256_permute_pd::<0b0101>(o));
                let wo = _mm256_addsub_pd(p1, p2);
                _mm256_storeu_pd(op.add(2 * k), _mm256_add_pd(e, wo));
                // out_{h−k} = conj(e − w o)
                let back = _mm256_xor_pd(_mm256_sub_pd(e, wo), im_sign);
                _mm256_storeu_pd(op.add(2 * (h - k - 1)), swap_halves(back));
            }
            k += 2;
        }
        k
    }

    /// Inverse: `z[k]` and `z[h − k]` from the half spectrum `spec` (h + 1) and `tw`.
    ///
    /// # Safety
    /// The CPU must have AVX2 ([`available`]).
    #[target_feature(enable = "avx2")]
    pub unsafe fn inverse(spec: &[C64], tw: &[C64], z: &mut [C64]) -> usize {
        let h = z.len();
        assert!(tw.len() >= h && spec.len() > h);
        let (sp, tp, zp) = (spec.as_ptr() as *const f64, tw.as_ptr() as *const f64, z.as_mut_ptr() as *mut f64);
        let im_sign = _mm256_setr_pd(0.0, -0.0, 0.0, -0.0);
        let mut k = 1;
        while 2 * k + 2 < h {
            // SAFETY: k + 1 < h and h − k − 1 ≥ 1 index spec (h + 1), tw (≥ h) and z (h).
            unsafe {
                let a = _mm256_loadu_pd(sp.add(2 * k));
                let b = _mm256_xor_pd(swap_halves(_mm256_loadu_pd(sp.add(2 * (h - k - 1)))), im_sign);
                let e = _mm256_add_pd(a, b);
                let d = _mm256_sub_pd(a, b);
                // o = d · conj(w) = (d.re t.re + d.im t.im, d.im t.re − d.re t.im)
                let t = _mm256_loadu_pd(tp.add(2 * k));
                let (tre, tim) = (_mm256_movedup_pd(t), _mm256_permute_pd::<0b1111>(t));
                let p1 = _mm256_mul_pd(d, tre);
                let p2 = _mm256_mul_pd(_mm256_permute_pd::<0b0101>(d), tim);
                let o = _mm256_add_pd(p1, _mm256_xor_pd(p2, im_sign));
                let os = _mm256_permute_pd::<0b0101>(o);
                // z_k = (e.re − o.im, e.im + o.re), z_{h−k} = (e.re + o.im, o.re − e.im)
                _mm256_storeu_pd(zp.add(2 * k), _mm256_addsub_pd(e, os));
                let back = _mm256_add_pd(_mm256_xor_pd(e, im_sign), os);
                _mm256_storeu_pd(zp.add(2 * (h - k - 1)), swap_halves(back));
            }
            k += 2;
        }
        k
    }
}

#[cfg(not(target_arch = "x86_64"))]
mod split {
    use super::C64;
    pub fn available() -> bool {
        false
    }
    pub unsafe fn forward(_: &[C64], _: &[C64], _: &mut [C64]) -> usize {
        unreachable!()
    }
    pub unsafe fn inverse(_: &[C64], _: &[C64], _: &mut [C64]) -> usize {
        unreachable!()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_data::data;

    /// The DFT by its definition, in f64 with exact twiddle angles (2π·(jk mod n)/n).
    fn naive(x: &[C64], sign: f64) -> Vec<C64> {
        let n = x.len();
        (0..n)
            .map(|k| {
                x.iter()
                    .enumerate()
                    .map(|(j, v)| {
                        let a = sign * 2.0 * std::f64::consts::PI * ((j * k) % n) as f64 / n as f64;
                        v * C64::new(a.cos(), a.sin())
                    })
                    .sum()
            })
            .collect()
    }


    fn max_err(a: &[C64], b: &[C64]) -> f64 {
        let scale = b.iter().map(|v| v.norm()).fold(0.0, f64::max);
        a.iter().zip(b).map(|(x, y)| (x - y).norm()).fold(0.0, f64::max) / scale
    }

    #[test]
    fn factors_and_roots() {
        assert_eq!(split_factors(2050), (50, vec![41]));
        assert_eq!(split_factors(4098), (6, vec![683]));
        assert_eq!(split_factors(37 * 37 * 4), (4, vec![37, 37]));
        assert_eq!(split_factors(1), (1, vec![]));
        for p in [37usize, 41, 43, 257, 683, 1031] {
            let g = primitive_root(p) as u64;
            let mut seen = vec![false; p];
            let mut a = 1u64;
            for _ in 0..p - 1 {
                assert!(!seen[a as usize], "{g} is not a primitive root of {p}");
                seen[a as usize] = true;
                a = a * g % p as u64;
            }
        }
    }

    /// Complex plans with Rader steps (alone, nested through p − 1 = 2·... with a large
    /// prime, repeated, and beside smooth factors) against the definition, both directions.
    /// Tolerance 1e-13 relative to the largest output: rounding grows like log n, and these
    /// lengths are ≤ 4098.
    #[test]
    fn complex_plans_match_the_definition() {
        let mut planner = Planner::new();
        for n in [1usize, 2, 7, 37, 41, 82, 1025, 683, 2049, 37 * 37, 1031, 3 * 47 * 2] {
            let re = data(n, n as u64);
            let im = data(n, 7 + n as u64);
            let x: Vec<C64> = re.iter().zip(&im).map(|(&a, &b)| C64::new(a, b)).collect();
            for (dir, sign) in [(FftDirection::Forward, -1.0), (FftDirection::Inverse, 1.0)] {
                let f = planner.plan(n, dir);
                let mut y = x.clone();
                f.process(&mut y);
                let e = max_err(&y, &naive(&x, sign));
                assert!(e < 1e-13, "n {n} {dir:?}: {e:e}");
            }
        }
    }

    /// RealFft against realfft (an independent implementation), even and odd lengths, both
    /// directions; the inverse also checked as n·x after the forward.
    #[test]
    fn real_transforms_match_realfft() {
        let mut planner = Planner::new();
        let mut oracle = realfft::RealFftPlanner::<f64>::new();
        for n in [1usize, 2, 3, 4, 5, 6, 130, 131, 514, 2050, 4098, 82] {
            let f = RealFft::new(n, &mut planner);
            let mut scratch = vec![C64::new(0.0, 0.0); f.scratch_len()];
            let x = data(n, 3 + n as u64);
            let mut spec = vec![C64::new(0.0, 0.0); n / 2 + 1];
            f.forward(&x, &mut spec, &mut scratch);
            let r2c = oracle.plan_fft_forward(n);
            let (mut xi, mut want) = (x.clone(), r2c.make_output_vec());
            r2c.process(&mut xi, &mut want).unwrap();
            let e = max_err(&spec, &want);
            assert!(e < 1e-13, "forward n {n}: {e:e}");
            // inverse of a half spectrum with non-zero Im X_0 (and Im X_{n/2}): ignored
            let mut s2 = spec.clone();
            s2[0].im = 0.25;
            if n % 2 == 0 {
                s2[n / 2].im = -0.5;
            }
            let mut back = vec![0.0; n];
            f.inverse(&s2, &mut back, &mut scratch);
            let scale = n as f64;
            let e = x
                .iter()
                .zip(&back)
                .map(|(a, b)| (a * scale - b).abs())
                .fold(0.0, f64::max)
                / scale;
            assert!(e < 1e-13, "inverse n {n}: {e:e}");
        }
    }

    /// The AVX2 split loops and the portable ones give the same bits, for lengths whose
    /// halves are even and odd, short and long.
    #[test]
    fn simd_split_loops_change_no_bit() {
        if !split::available() {
            return;
        }
        let mut planner = Planner::new();
        for n in [2usize, 4, 6, 8, 10, 12, 14, 130, 132, 514, 2050] {
            let mut f = RealFft::new(n, &mut planner);
            let mut scratch = vec![C64::new(0.0, 0.0); f.scratch_len()];
            let x = data(n, 5 + n as u64);
            let mut spec = [vec![C64::new(0.0, 0.0); n / 2 + 1], vec![C64::new(0.0, 0.0); n / 2 + 1]];
            let mut back = [vec![0.0; n], vec![0.0; n]];
            for (i, simd) in [true, false].into_iter().enumerate() {
                f.simd = simd;
                f.forward(&x, &mut spec[i], &mut scratch);
                f.inverse(&spec[0], &mut back[i], &mut scratch);
            }
            let bits = |v: &[C64]| v.iter().flat_map(|c| [c.re.to_bits(), c.im.to_bits()]).collect::<Vec<_>>();
            assert_eq!(bits(&spec[0]), bits(&spec[1]), "forward n {n}");
            let b = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(b(&back[0]), b(&back[1]), "inverse n {n}");
        }
    }
}
