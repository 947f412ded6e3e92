//! Fast spherical harmonic transforms on ring grids: `synthesis` (coefficients → samples),
//! `adjoint_synthesis` (its transpose) and `analysis` (samples → coefficients by the grid's
//! quadrature, exact on band-limited input for exact grids).
//!
//! # Operations (which is which)
//!
//! - **synthesis** $f(\theta_r, \phi_{rj}) = \sum_{lm} c_{lm}\,y_l^m(\theta_r, \phi_{rj})$.
//! - **adjoint_synthesis** $c_{lm} = \sum_{r,j} f_{rj}\,y_l^m(\theta_r,\phi_{rj})$: the
//!   transpose of synthesis (no weights).
//! - **analysis** $c_{lm} = \sum_{r,j} w_r\,f_{rj}\,y_l^m(\theta_r,\phi_{rj})$: the quadrature
//!   projection $\int f\,y_l^m\,d\omega$. On Gauss–Legendre, Driscoll–Healy, Clenshaw–Curtis and
//!   Fejér grids it is exact for band-limited f (so analysis∘synthesis = id); on pixel grids
//!   (equirect, HEALPix) it is the integral under the pixel rule — a true projection, not the
//!   least-squares inverse that ducc0's `analysis_2d` computes on such grids.
//!
//! # Algorithm, $O(L^3)$
//!
//! $y_l^m = s_m \bar P_l^m(\cos\theta)\,\{\cos m\phi, \sin|m|\phi\}$ with $s_0 = 1$,
//! $s_m = \sqrt2\,(-1)^m$ (with the Condon–Shortley phase) for $m > 0$. So synthesis is
//! 1. a Legendre transform per m: $A_m(\theta_r) = s_m\sum_l c_{l,m}\bar P_l^m$,
//!    $B_m(\theta_r) = s_m\sum_l c_{l,-m}\bar P_l^m$ — $O(L)$ per (m, ring);
//! 2. a real FFT per ring: $f(\phi) = \sum_m A_m\cos m\phi + B_m\sin m\phi$, with the ring's
//!    first azimuth $\phi_0$ as a phase $e^{im\phi_0}$ and $m \ge n_\phi/2$ folded (aliased)
//!    onto the ring's $n_\phi$ frequencies, so any grid takes any $l_{max}$.
//!
//! Analysis runs the same two steps transposed. Rings at $\pm z$ share $\bar P_l^m$ up to
//! $(-1)^{l-m}$, so one recurrence serves both (even and odd l − m summed apart). The
//! recurrence $\bar P_l^m = a_l^m (z \bar P_{l-1}^m - b_l^m \bar P_{l-2}^m)$ (legendre.rs)
//! runs on 8 ring pairs at once (SIMD lanes); its seed $\bar P_m^m = \bar Q_m^m \sin^m\theta$
//! is carried with an extra exponent (legendre.rs `Scaled`) until it is representable, so
//! nothing underflows to $l_{max} \ge 4096$. Rings where $\bar P_l^m < 10^{-150}$ for all
//! $l \le L$ are skipped: $m > L\sin\theta + \max(100, L/100)$ (the criterion of libsharp /
//! ducc0, \[1\]).
//!
//! Parallelism: step 1 over fixed chunks of 16 m, step 2 over rings; each output element is
//! computed by the same code in the same order whatever the thread count, so the bits do
//! not depend on it.
//!
//! 1. M. Reinecke, D. S. Seljebotn, "Libsharp – spherical harmonic transforms revisited",
//!    A&A 554 (2013) A112.

use crate::error::{CoreError, Result};
use crate::grid::RingGrid;
use crate::legendre::{qmm_seeds, Scaled, SqrtTables};
use crate::parallel::{install, Threads};
use rayon::prelude::*;
use realfft::num_complex::Complex;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use std::collections::HashMap;
use std::sync::Arc;

/// SIMD lanes: ring pairs processed together.
const W: usize = 8;
/// m values per parallel task (fixed, so the split never depends on the thread count).
const M_CHUNK: usize = 16;

#[derive(Debug, Clone, Copy)]
struct Pair {
    north: usize,
    south: Option<usize>,
}

/// A reusable transform plan for one grid and band limit. `Send + Sync`.
pub struct ShtPlan {
    grid: RingGrid,
    l_max: usize,
    cs_phase: bool,
    pairs: Vec<Pair>,
    /// per pair: z = cos θ of the north ring, ρ = sin θ, m limit
    z: Vec<f64>,
    mlim: Vec<usize>,
    /// seeds P̄_{m0}^{m0} at the chunk starts m0 = 16k, per pair: [k * n_pairs + p]
    checkpoints: Vec<Scaled>,
    rho: Vec<f64>,
    seed_ratio: Vec<f64>,
    sq: SqrtTables,
    r2c: HashMap<usize, Arc<dyn RealToComplex<f64>>>,
    c2r: HashMap<usize, Arc<dyn ComplexToReal<f64>>>,
}

impl std::fmt::Debug for ShtPlan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ShtPlan")
            .field("grid", &self.grid.kind)
            .field("l_max", &self.l_max)
            .finish()
    }
}

fn mlim(l_max: usize, rho: f64) -> usize {
    let lf = l_max as f64;
    let ofs = (0.01 * lf).max(100.0);
    let m = (lf * rho + ofs).ceil();
    if m >= lf {
        l_max
    } else {
        m as usize
    }
}

impl ShtPlan {
    /// Build the tables for `grid` and `l_max` (cost O(L·rings)).
    ///
    /// # Errors
    /// [`CoreError::LMaxOutOfRange`] above [`crate::MAX_L_MAX`].
    pub fn new(grid: RingGrid, l_max: usize, cs_phase: bool) -> Result<Self> {
        crate::sh::check_l_max(l_max as i64)?;
        // pair rings at θ and π − θ with the same n_phi
        let mut order: Vec<usize> = (0..grid.n_rings()).collect();
        order.sort_by(|&a, &b| grid.theta[a].total_cmp(&grid.theta[b]).then(a.cmp(&b)));
        let mut pairs = Vec::new();
        let (mut i, mut j) = (0usize, order.len());
        while i < j {
            let a = order[i];
            if i + 1 == j {
                pairs.push(Pair {
                    north: a,
                    south: None,
                });
                break;
            }
            let b = order[j - 1];
            let s = grid.theta[a] + grid.theta[b] - std::f64::consts::PI;
            if s.abs() < 1e-12 && grid.n_phi[a] == grid.n_phi[b] {
                pairs.push(Pair {
                    north: a,
                    south: Some(b),
                });
                i += 1;
                j -= 1;
            } else if s < 0.0 {
                pairs.push(Pair {
                    north: a,
                    south: None,
                });
                i += 1;
            } else {
                pairs.push(Pair {
                    north: b,
                    south: None,
                });
                j -= 1;
            }
        }
        // process from the poles towards the equator (m limits grow)
        pairs.sort_by(|a, b| {
            let ta = grid.theta[a.north].min(std::f64::consts::PI - grid.theta[a.north]);
            let tb = grid.theta[b.north].min(std::f64::consts::PI - grid.theta[b.north]);
            ta.total_cmp(&tb).then(a.north.cmp(&b.north))
        });
        let z: Vec<f64> = pairs.iter().map(|p| grid.theta[p.north].cos()).collect();
        let rho: Vec<f64> = pairs
            .iter()
            .map(|p| grid.theta[p.north].sin().abs())
            .collect();
        let ml: Vec<usize> = rho.iter().map(|&r| mlim(l_max, r)).collect();
        let qmm = qmm_seeds(l_max);
        let seed_ratio: Vec<f64> = (0..=l_max)
            .map(|m| if m == 0 { qmm[0] } else { qmm[m] / qmm[m - 1] })
            .collect();
        let n_chunks = l_max / M_CHUNK + 1;
        let np = pairs.len();
        let mut checkpoints = vec![Scaled { mant: 0.0, exp: 0 }; n_chunks * np];
        for (p, &r) in rho.iter().enumerate() {
            let mut s = Scaled::new(qmm[0]);
            for m in 0..=l_max {
                if m > 0 {
                    s.mul(r * seed_ratio[m]);
                }
                if m % M_CHUNK == 0 {
                    checkpoints[(m / M_CHUNK) * np + p] = s;
                }
            }
        }
        let mut planner = RealFftPlanner::<f64>::new();
        let mut r2c = HashMap::new();
        let mut c2r = HashMap::new();
        for &n in &grid.n_phi {
            r2c.entry(n).or_insert_with(|| planner.plan_fft_forward(n));
            c2r.entry(n).or_insert_with(|| planner.plan_fft_inverse(n));
        }
        Ok(ShtPlan {
            sq: SqrtTables::new(l_max),
            grid,
            l_max,
            cs_phase,
            pairs,
            z,
            mlim: ml,
            checkpoints,
            rho,
            seed_ratio,
            r2c,
            c2r,
        })
    }

    /// The grid.
    pub fn grid(&self) -> &RingGrid {
        &self.grid
    }

    /// The band limit.
    pub fn l_max(&self) -> usize {
        self.l_max
    }

    /// Whether the Condon–Shortley phase is included.
    pub fn cs_phase(&self) -> bool {
        self.cs_phase
    }

    /// Number of coefficients (l_max + 1)².
    pub fn n_coeffs(&self) -> usize {
        (self.l_max + 1) * (self.l_max + 1)
    }

    fn scale(&self, m: usize) -> f64 {
        if m == 0 {
            1.0
        } else if self.cs_phase && m % 2 == 1 {
            -std::f64::consts::SQRT_2
        } else {
            std::f64::consts::SQRT_2
        }
    }

    fn check(&self, coeffs: usize, samples: usize, channels: usize) -> Result<()> {
        if channels == 0 {
            return Err(CoreError::InvalidArgument {
                name: "channels",
                message: "need at least one channel".into(),
            });
        }
        if coeffs != self.n_coeffs() * channels {
            return Err(CoreError::ShapeMismatch {
                what: "coefficients",
                expected: format!(
                    "({}, {channels}) for l_max = {}",
                    self.n_coeffs(),
                    self.l_max
                ),
                got: format!("{coeffs} values"),
            });
        }
        if samples != self.grid.n_samples() * channels {
            return Err(CoreError::ShapeMismatch {
                what: "samples",
                expected: format!(
                    "{} grid samples × {channels} channels",
                    self.grid.n_samples()
                ),
                got: format!("{samples} values"),
            });
        }
        Ok(())
    }

    /// Recurrence coefficients of column m: (a_l, a_l b_l) for l = m+2..=L at index l - m.
    fn column_coeffs(&self, m: usize, a: &mut Vec<f64>, ab: &mut Vec<f64>) {
        let (sq, rs) = (&self.sq.sq, &self.sq.rsq);
        a.clear();
        ab.clear();
        a.resize(self.l_max + 1 - m, 0.0);
        ab.resize(self.l_max + 1 - m, 0.0);
        if m < self.l_max {
            a[1] = sq[2 * m + 3];
        }
        for l in m + 2..=self.l_max {
            let av = sq[2 * l - 1] * sq[2 * l + 1] * rs[l - m] * rs[l + m];
            a[l - m] = av;
            ab[l - m] = av * sq[l - 1 - m] * sq[l - 1 + m] * rs[2 * l - 3] * rs[2 * l - 1];
        }
    }

    /// Lane seeds for block `b0..b0+W` of pairs at column m within a chunk, advanced from the
    /// chunk's checkpoint.
    fn advance_seeds(&self, seeds: &mut [Scaled; W], b0: usize, m: usize) {
        for (w, s) in seeds.iter_mut().enumerate() {
            let p = b0 + w;
            if p >= self.pairs.len() {
                *s = Scaled { mant: 0.0, exp: 0 };
            } else if m % M_CHUNK == 0 {
                *s = self.checkpoints[(m / M_CHUNK) * self.pairs.len() + p];
            } else {
                s.mul(self.rho[p] * self.seed_ratio[m]);
            }
        }
    }

    /// Coefficients (n, C) → samples (n_samples, C), row-major.
    pub fn synthesis(
        &self,
        coeffs: &[f64],
        samples: &mut [f64],
        channels: usize,
        threads: Threads,
    ) -> Result<()> {
        self.check(coeffs.len(), samples.len(), channels)?;
        if let Some(i) = coeffs.iter().position(|v| !v.is_finite()) {
            return Err(CoreError::NonFinite {
                what: "coefficient",
                row: i / channels,
            });
        }
        let (l_max, c, nr) = (self.l_max, channels, self.grid.n_rings());
        let per_m = nr * c * 2;
        let mut fm = vec![0.0; (l_max + 1) * per_m];
        // step 1: Legendre transforms, chunks of M_CHUNK columns
        for_chunks(threads, &mut fm, M_CHUNK * per_m, |chunk, out| {
            pulp::Arch::new().dispatch(SynthChunk {
                plan: self,
                chunk,
                out,
                coeffs,
                c,
            });
        });
        // step 2: one real FFT per ring
        self.rings_synthesis(&fm, samples, c, threads);
        Ok(())
    }

    /// Step 1 of synthesis for the columns m0..m0+16 (`out`: their Fourier coefficients).
    #[inline(always)]
    fn synth_chunk(&self, chunk: usize, out: &mut [f64], coeffs: &[f64], c: usize) {
        let (l_max, per_m) = (self.l_max, self.grid.n_rings() * c * 2);
        let m0 = chunk * M_CHUNK;
        let mut a = Vec::new();
        let mut ab = Vec::new();
        let mut cre = Vec::new();
        let mut cim = Vec::new();
        let mut seeds = vec![[Scaled { mant: 0.0, exp: 0 }; W]; self.pairs.len().div_ceil(W)];
        for (dm, col) in out.chunks_mut(per_m).enumerate() {
            let m = m0 + dm;
            self.column_coeffs(m, &mut a, &mut ab);
            let s = self.scale(m);
            cre.clear();
            cim.clear();
            for l in m..=l_max {
                for k in 0..c {
                    cre.push(s * coeffs[(l * (l + 1) + m) * c + k]);
                    cim.push(if m > 0 {
                        s * coeffs[(l * (l + 1) - m) * c + k]
                    } else {
                        0.0
                    });
                }
            }
            for (bi, sd) in seeds.iter_mut().enumerate() {
                self.advance_seeds(sd, bi * W, m);
                let b0 = bi * W;
                if m > self.mlim[b0..(b0 + W).min(self.pairs.len())]
                    .iter()
                    .copied()
                    .max()
                    .unwrap_or(0)
                {
                    continue;
                }
                self.synth_block(m, b0, sd, &a, &ab, &cre, &cim, c, col);
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn synth_block(
        &self,
        m: usize,
        b0: usize,
        seeds: &[Scaled; W],
        a: &[f64],
        ab: &[f64],
        cre: &[f64],
        cim: &[f64],
        c: usize,
        col: &mut [f64],
    ) {
        let l_max = self.l_max;
        let mut z = [0.0; W];
        for w in 0..W {
            if b0 + w < self.pairs.len() {
                z[w] = self.z[b0 + w];
            }
        }
        if c == 1 {
            let acc = synth_c1(m, l_max, a, ab, cre, cim, &z, seeds);
            self.store_synth(b0, &acc, c, col);
            return;
        }
        // accumulators [parity][re/im][k][w]
        let mut acc = vec![[0.0f64; W]; 4 * c];
        // phase A: lanes whose seed is not yet representable (shared with the fast path)
        let start = if seeds.iter().all(|s| s.exp == 0) {
            let mut p1 = [0.0; W];
            for w in 0..W {
                p1[w] = seeds[w].mant;
            }
            Some((m, p1, [0.0; W]))
        } else {
            scaled_lanes::<false>(m, l_max, a, ab, &z, seeds, |l, v| {
                let par = (l - m) & 1;
                for k in 0..c {
                    let (vr, vi) = (cre[(l - m) * c + k], cim[(l - m) * c + k]);
                    for w in 0..W {
                        acc[(par * 2) * c + k][w] += v[w] * vr;
                        acc[(par * 2 + 1) * c + k][w] += v[w] * vi;
                    }
                }
            })
        };
        let Some((l_start, mut p1, mut p2)) = start else {
            self.store_synth(b0, &acc, c, col);
            return;
        };
        // phase B: all lanes together
        let mut l = l_start;
        while l <= l_max {
            let par = (l - m) & 1;
            let base = (l - m) * c;
            for k in 0..c {
                let (vr, vi) = (cre[base + k], cim[base + k]);
                let (ar, ai) = acc.split_at_mut((par * 2 + 1) * c);
                let r = &mut ar[par * 2 * c + k];
                let i = &mut ai[k];
                for w in 0..W {
                    r[w] += p1[w] * vr;
                    i[w] += p1[w] * vi;
                }
            }
            if l == l_max {
                break;
            }
            let (al, abl) = (a[l + 1 - m], ab[l + 1 - m]);
            for w in 0..W {
                let q = al * (z[w] * p1[w]) - abl * p2[w];
                p2[w] = p1[w];
                p1[w] = q;
            }
            l += 1;
        }
        self.store_synth(b0, &acc, c, col);
    }

    fn store_synth(&self, b0: usize, acc: &[[f64; W]], c: usize, col: &mut [f64]) {
        for w in 0..W {
            let p = b0 + w;
            if p >= self.pairs.len() {
                break;
            }
            let pair = self.pairs[p];
            for k in 0..c {
                let (er, ei) = (acc[k][w], acc[c + k][w]);
                let (or, oi) = (acc[2 * c + k][w], acc[3 * c + k][w]);
                let n = (pair.north * c + k) * 2;
                col[n] = er + or;
                col[n + 1] = ei + oi;
                if let Some(s) = pair.south {
                    let s = (s * c + k) * 2;
                    col[s] = er - or;
                    col[s + 1] = ei - oi;
                }
            }
        }
    }

    fn rings_synthesis(&self, fm: &[f64], samples: &mut [f64], c: usize, threads: Threads) {
        let nr = self.grid.n_rings();
        let per_m = nr * c * 2;
        let l_max = self.l_max;
        let mut slices: Vec<(usize, &mut [f64])> = Vec::with_capacity(nr);
        let mut rest = samples;
        for r in 0..nr {
            let (head, tail) = rest.split_at_mut(self.grid.n_phi[r] * c);
            slices.push((r, head));
            rest = tail;
        }
        let run = |(r, out): (usize, &mut [f64])| {
            let n = self.grid.n_phi[r];
            let fft = &self.c2r[&n];
            let mut spec = fft.make_input_vec();
            let mut buf = fft.make_output_vec();
            let mut scratch = fft.make_scratch_vec();
            let phi0 = self.grid.phi0[r];
            for k in 0..c {
                spec.iter_mut().for_each(|v| *v = Complex::new(0.0, 0.0));
                for m in 0..=l_max {
                    let o = m * per_m + (r * c + k) * 2;
                    let (am, bm) = (fm[o], fm[o + 1]);
                    if am == 0.0 && bm == 0.0 {
                        continue;
                    }
                    let x = if phi0 == 0.0 {
                        Complex::new(am, -bm)
                    } else {
                        let (s, co) = (m as f64 * phi0).sin_cos();
                        Complex::new(am, -bm) * Complex::new(co, s)
                    };
                    let b = m % n;
                    if m == 0 {
                        spec[0].re += x.re;
                    } else if b == 0 || 2 * b == n {
                        spec[b].re += x.re;
                    } else if 2 * b < n {
                        spec[b] += x * 0.5;
                    } else {
                        spec[n - b] += x.conj() * 0.5;
                    }
                }
                let _ = fft.process_with_scratch(&mut spec, &mut buf, &mut scratch);
                for (j, v) in buf.iter().enumerate() {
                    out[j * c + k] = *v;
                }
            }
        };
        if threads.resolve() <= 1 {
            slices.into_iter().for_each(run);
        } else {
            install(threads, || slices.into_par_iter().for_each(run));
        }
    }

    /// Samples (n_samples, C) → coefficients (n, C): the quadrature projection
    /// $c_{lm} = \sum w_r f\,y_l^m$ (see the module docs).
    pub fn analysis(
        &self,
        samples: &[f64],
        coeffs: &mut [f64],
        channels: usize,
        threads: Threads,
    ) -> Result<()> {
        self.transposed(samples, coeffs, channels, true, threads)
    }

    /// Samples (n_samples, C) → (n, C): the transpose of [`Self::synthesis`].
    pub fn adjoint_synthesis(
        &self,
        samples: &[f64],
        coeffs: &mut [f64],
        channels: usize,
        threads: Threads,
    ) -> Result<()> {
        self.transposed(samples, coeffs, channels, false, threads)
    }

    fn transposed(
        &self,
        samples: &[f64],
        coeffs: &mut [f64],
        channels: usize,
        weighted: bool,
        threads: Threads,
    ) -> Result<()> {
        self.check(coeffs.len(), samples.len(), channels)?;
        if let Some(i) = samples.iter().position(|v| !v.is_finite()) {
            return Err(CoreError::NonFinite {
                what: "sample",
                row: i / channels,
            });
        }
        let (l_max, c, nr) = (self.l_max, channels, self.grid.n_rings());
        // step 1: FFT per ring → g[r][m][k][re/im] = w_r (Σ f cos mφ, Σ f sin mφ)
        let per_r = (l_max + 1) * c * 2;
        let mut g = vec![0.0; nr * per_r];
        for_chunks(threads, &mut g, per_r, |r, out| {
            {
                let n = self.grid.n_phi[r];
                let fft = &self.r2c[&n];
                let mut inp = fft.make_input_vec();
                let mut spec = fft.make_output_vec();
                let mut scratch = fft.make_scratch_vec();
                let off = self.grid.offset(r);
                let wr = if weighted { self.grid.weights[r] } else { 1.0 };
                let phi0 = self.grid.phi0[r];
                for k in 0..c {
                    for (j, v) in inp.iter_mut().enumerate() {
                        *v = samples[(off + j) * c + k];
                    }
                    let _ = fft.process_with_scratch(&mut inp, &mut spec, &mut scratch);
                    for m in 0..=l_max {
                        let b = m % n;
                        // S_m = Σ_j f_j e^{-i m φ_j} = e^{-i m φ0} Z_b
                        let zb = if 2 * b <= n {
                            spec[b]
                        } else {
                            spec[n - b].conj()
                        };
                        let s = if phi0 == 0.0 {
                            zb
                        } else {
                            let (sn, co) = (m as f64 * phi0).sin_cos();
                            zb * Complex::new(co, -sn)
                        };
                        let o = (m * c + k) * 2;
                        out[o] = wr * s.re;
                        out[o + 1] = if m == 0 { 0.0 } else { -wr * s.im };
                    }
                }
            }
        });
        // step 2: Legendre transforms per chunk of m
        let n_chunks = l_max / M_CHUNK + 1;
        let column = |chunk: usize| {
            pulp::Arch::new().dispatch(AnalChunk {
                plan: self,
                chunk,
                g: &g,
                per_r,
                c,
            })
        };
        let columns: Vec<Vec<f64>> = if threads.resolve() <= 1 {
            (0..n_chunks).map(column).collect()
        } else {
            install(threads, || {
                (0..n_chunks).into_par_iter().map(column).collect()
            })
        };
        // scatter columns into the flat index l(l+1) ± m
        for (chunk, col) in columns.iter().enumerate() {
            let mut pos = 0;
            for m in chunk * M_CHUNK..((chunk + 1) * M_CHUNK).min(l_max + 1) {
                let len = (l_max + 1 - m) * c;
                let (cre, cim) = col[pos..pos + 2 * len].split_at(len);
                for l in m..=l_max {
                    for k in 0..c {
                        coeffs[(l * (l + 1) + m) * c + k] = cre[(l - m) * c + k];
                        if m > 0 {
                            coeffs[(l * (l + 1) - m) * c + k] = cim[(l - m) * c + k];
                        }
                    }
                }
                pos += 2 * len;
            }
        }
        Ok(())
    }

    /// Step 2 of analysis for the columns m0..m0+16: (cre, cim) per m, concatenated.
    #[inline(always)]
    fn anal_chunk(&self, chunk: usize, g: &[f64], per_r: usize, c: usize) -> Vec<f64> {
        let l_max = self.l_max;
        let m0 = chunk * M_CHUNK;
        let m1 = (m0 + M_CHUNK).min(l_max + 1);
        let mut out = Vec::new();
        let mut a = Vec::new();
        let mut ab = Vec::new();
        let mut part = Vec::new();
        let mut seeds = vec![[Scaled { mant: 0.0, exp: 0 }; W]; self.pairs.len().div_ceil(W)];
        for m in m0..m1 {
            self.column_coeffs(m, &mut a, &mut ab);
            let len = (l_max + 1 - m) * c;
            let start = out.len();
            out.resize(start + 2 * len, 0.0);
            let (cre, cim) = out[start..].split_at_mut(len);
            // lane-wise partial sums for c == 1, reduced once per column
            part.clear();
            if c == 1 {
                part.resize(2 * W * (l_max + 1 - m), 0.0);
            }
            for (bi, sd) in seeds.iter_mut().enumerate() {
                self.advance_seeds(sd, bi * W, m);
                let b0 = bi * W;
                if m > self.mlim[b0..(b0 + W).min(self.pairs.len())]
                    .iter()
                    .copied()
                    .max()
                    .unwrap_or(0)
                {
                    continue;
                }
                self.anal_block(m, b0, sd, &a, &ab, g, per_r, c, cre, cim, &mut part);
            }
            if c == 1 {
                for (j, v) in part.chunks_exact(2 * W).enumerate() {
                    let (r, i) = v.split_at(W);
                    cre[j] += hsum(r.try_into().unwrap());
                    cim[j] += hsum(i.try_into().unwrap());
                }
            }
            let s = self.scale(m);
            cre.iter_mut().for_each(|v| *v *= s);
            cim.iter_mut().for_each(|v| *v *= s);
        }
        out
    }

    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn anal_block(
        &self,
        m: usize,
        b0: usize,
        seeds: &[Scaled; W],
        a: &[f64],
        ab: &[f64],
        g: &[f64],
        per_r: usize,
        c: usize,
        cre: &mut [f64],
        cim: &mut [f64],
        part: &mut [f64],
    ) {
        let l_max = self.l_max;
        let mut z = [0.0; W];
        // inputs [parity][re/im][k][w]: even = north + south, odd = north - south
        let mut x = vec![[0.0f64; W]; 4 * c];
        for w in 0..W {
            let p = b0 + w;
            if p >= self.pairs.len() {
                continue;
            }
            z[w] = self.z[p];
            let pair = self.pairs[p];
            for k in 0..c {
                let o = pair.north * per_r + (m * c + k) * 2;
                let (nre, nim) = (g[o], g[o + 1]);
                let (sre, sim) = match pair.south {
                    Some(s) => {
                        let o = s * per_r + (m * c + k) * 2;
                        (g[o], g[o + 1])
                    }
                    None => (0.0, 0.0),
                };
                x[k][w] = nre + sre;
                x[c + k][w] = nim + sim;
                x[2 * c + k][w] = nre - sre;
                x[3 * c + k][w] = nim - sim;
            }
        }
        if c == 1 {
            anal_c1(m, l_max, a, ab, &x, &z, seeds, part);
            return;
        }
        // phase A (shared with the fast path): lanes still below 2^-150 contribute nothing
        let start = if seeds.iter().all(|s| s.exp == 0) {
            let mut p1 = [0.0; W];
            for w in 0..W {
                p1[w] = seeds[w].mant;
            }
            Some((m, p1, [0.0; W]))
        } else {
            scaled_lanes::<true>(m, l_max, a, ab, &z, seeds, |l, v| {
                let par = (l - m) & 1;
                for k in 0..c {
                    let mut sr = [0.0; W];
                    let mut si = [0.0; W];
                    for w in 0..W {
                        sr[w] = v[w] * x[par * 2 * c + k][w];
                        si[w] = v[w] * x[(par * 2 + 1) * c + k][w];
                    }
                    cre[(l - m) * c + k] += hsum(&sr);
                    cim[(l - m) * c + k] += hsum(&si);
                }
            })
        };
        let Some((l_start, mut p1, mut p2)) = start else {
            return;
        };
        let mut l = l_start;
        while l <= l_max {
            let par = (l - m) & 1;
            let base = (l - m) * c;
            for k in 0..c {
                let xr = &x[par * 2 * c + k];
                let xi = &x[(par * 2 + 1) * c + k];
                let mut sr = [0.0; W];
                let mut si = [0.0; W];
                for w in 0..W {
                    sr[w] = p1[w] * xr[w];
                    si[w] = p1[w] * xi[w];
                }
                cre[base + k] += hsum(&sr);
                cim[base + k] += hsum(&si);
            }
            if l == l_max {
                break;
            }
            let (al, abl) = (a[l + 1 - m], ab[l + 1 - m]);
            for w in 0..W {
                let q = al * (z[w] * p1[w]) - abl * p2[w];
                p2[w] = p1[w];
                p1[w] = q;
            }
            l += 1;
        }
    }
}

/// Phase B of synthesis for one channel: the recurrence on W lanes with l unrolled by two
/// (even l − m, then odd), accumulators in registers. Returns [even re, even im, odd re,
/// odd im] lane sums.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn synth_lanes_c1(
    m: usize,
    l_start: usize,
    l_max: usize,
    a: &[f64],
    ab: &[f64],
    cre: &[f64],
    cim: &[f64],
    z: &[f64; W],
    mut p1: [f64; W],
    mut p2: [f64; W],
) -> [[f64; W]; 4] {
    let (mut er, mut ei, mut or, mut oi) = ([0.0; W], [0.0; W], [0.0; W], [0.0; W]);
    let mut l = l_start;
    // P_l = (a z) P_{l-1} - (a b) P_{l-2}: one fused multiply-add on the dependency chain
    macro_rules! step {
        ($l:expr) => {{
            let (al, abl) = (a[$l - m], ab[$l - m]);
            for w in 0..W {
                let q = (al * z[w]).mul_add(p1[w], -(abl * p2[w]));
                p2[w] = p1[w];
                p1[w] = q;
            }
        }};
    }
    macro_rules! acc {
        ($r:ident, $i:ident, $l:expr) => {{
            let (vr, vi) = (cre[$l - m], cim[$l - m]);
            for w in 0..W {
                $r[w] = p1[w].mul_add(vr, $r[w]);
                $i[w] = p1[w].mul_add(vi, $i[w]);
            }
        }};
    }
    if (l - m) & 1 == 1 {
        acc!(or, oi, l);
        if l == l_max {
            return [er, ei, or, oi];
        }
        step!(l + 1);
        l += 1;
    }
    while l + 1 <= l_max {
        acc!(er, ei, l);
        step!(l + 1);
        acc!(or, oi, l + 1);
        if l + 2 <= l_max {
            step!(l + 2);
        }
        l += 2;
    }
    if l == l_max {
        acc!(er, ei, l);
    }
    [er, ei, or, oi]
}

/// Phase B of analysis for one channel: lane-wise partial sums `part[(l−m)][re/im][w]`
/// (reduced once per column by the caller, in a fixed order).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn anal_lanes_c1(
    m: usize,
    l_start: usize,
    l_max: usize,
    a: &[f64],
    ab: &[f64],
    x: &[[f64; W]],
    z: &[f64; W],
    mut p1: [f64; W],
    mut p2: [f64; W],
    part: &mut [f64],
) {
    let (xer, xei, xor, xoi) = (x[0], x[1], x[2], x[3]);
    let mut l = l_start;
    // P_l = (a z) P_{l-1} - (a b) P_{l-2}: one fused multiply-add on the dependency chain
    macro_rules! step {
        ($l:expr) => {{
            let (al, abl) = (a[$l - m], ab[$l - m]);
            for w in 0..W {
                let q = (al * z[w]).mul_add(p1[w], -(abl * p2[w]));
                p2[w] = p1[w];
                p1[w] = q;
            }
        }};
    }
    macro_rules! acc {
        ($xr:ident, $xi:ident, $l:expr) => {{
            let o = ($l - m) * 2 * W;
            let (pr, pi) = part[o..o + 2 * W].split_at_mut(W);
            for w in 0..W {
                pr[w] = p1[w].mul_add($xr[w], pr[w]);
                pi[w] = p1[w].mul_add($xi[w], pi[w]);
            }
        }};
    }
    if (l - m) & 1 == 1 {
        acc!(xor, xoi, l);
        if l == l_max {
            return;
        }
        step!(l + 1);
        l += 1;
    }
    while l + 1 <= l_max {
        acc!(xer, xei, l);
        step!(l + 1);
        acc!(xor, xoi, l + 1);
        if l + 2 <= l_max {
            step!(l + 2);
        }
        l += 2;
    }
    if l == l_max {
        acc!(xer, xei, l);
    }
}

/// Lanes whose values are below 2^-150 carry a binary exponent (in steps of 2^300) and do
/// not contribute; this runs the recurrence on all W lanes at once until every lane is
/// representable, checking for rescaling every 4 degrees (the recurrence grows by at most
/// ~√(2m+3) per step, far inside the 2^873 of headroom). Returns the degree reached and the
/// state (P at it, P before it).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn scaled_lanes<const SKIP_EMPTY: bool>(
    m: usize,
    l_max: usize,
    a: &[f64],
    ab: &[f64],
    z: &[f64; W],
    seeds: &[Scaled; W],
    mut visit: impl FnMut(usize, &[f64; W]),
) -> Option<(usize, [f64; W], [f64; W])> {
    let mut p1 = [0.0; W];
    let mut p2 = [0.0; W];
    let mut e = [0i32; W];
    let mut mask = [0.0; W];
    for w in 0..W {
        p1[w] = seeds[w].mant;
        e[w] = seeds[w].exp;
        mask[w] = if e[w] == 0 { 1.0 } else { 0.0 };
    }
    let mut l = m;
    let down = 2f64.powi(-300);
    loop {
        if e.iter().all(|&x| x == 0) {
            return Some((l, p1, p2));
        }
        if !SKIP_EMPTY || mask.iter().any(|&k| k != 0.0) {
            let mut v = [0.0; W];
            for w in 0..W {
                v[w] = p1[w] * mask[w];
            }
            visit(l, &v);
        }
        if l == l_max {
            return None;
        }
        let (al, abl) = (a[l + 1 - m], ab[l + 1 - m]);
        for w in 0..W {
            let q = (al * z[w]).mul_add(p1[w], -(abl * p2[w]));
            p2[w] = p1[w];
            p1[w] = q;
        }
        l += 1;
        if (l - m) % 4 == 0 {
            for w in 0..W {
                if e[w] < 0 && p1[w].abs() > 1.427_247_692_705_959_9e45 {
                    p1[w] *= down;
                    p2[w] *= down;
                    e[w] += 1;
                    if e[w] == 0 {
                        mask[w] = 1.0;
                    }
                }
            }
        }
    }
}

/// Synthesis of one channel on W lanes: [even re, even im, odd re, odd im] lane sums.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn synth_c1(
    m: usize,
    l_max: usize,
    a: &[f64],
    ab: &[f64],
    cre: &[f64],
    cim: &[f64],
    z: &[f64; W],
    seeds: &[Scaled; W],
) -> Vec<[f64; W]> {
    let mut acc = vec![[0.0; W]; 4];
    let start = if seeds.iter().all(|s| s.exp == 0) {
        let mut p1 = [0.0; W];
        for w in 0..W {
            p1[w] = seeds[w].mant;
        }
        Some((m, p1, [0.0; W]))
    } else {
        scaled_lanes::<false>(m, l_max, a, ab, z, seeds, |l, v| {
            let q = ((l - m) & 1) * 2;
            let (vr, vi) = (cre[l - m], cim[l - m]);
            for w in 0..W {
                acc[q][w] += v[w] * vr;
                acc[q + 1][w] += v[w] * vi;
            }
        })
    };
    if let Some((l, p1, p2)) = start {
        let r = synth_lanes_c1(m, l, l_max, a, ab, cre, cim, z, p1, p2);
        for q in 0..4 {
            for w in 0..W {
                acc[q][w] += r[q][w];
            }
        }
    }
    acc
}

/// Analysis of one channel on W lanes into the lane-wise partial sums `part`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn anal_c1(
    m: usize,
    l_max: usize,
    a: &[f64],
    ab: &[f64],
    x: &[[f64; W]],
    z: &[f64; W],
    seeds: &[Scaled; W],
    part: &mut [f64],
) {
    let start = if seeds.iter().all(|s| s.exp == 0) {
        let mut p1 = [0.0; W];
        for w in 0..W {
            p1[w] = seeds[w].mant;
        }
        Some((m, p1, [0.0; W]))
    } else {
        scaled_lanes::<true>(m, l_max, a, ab, z, seeds, |l, v| {
            let q = ((l - m) & 1) * 2;
            let o = (l - m) * 2 * W;
            for w in 0..W {
                part[o + w] += v[w] * x[q][w];
                part[o + W + w] += v[w] * x[q + 1][w];
            }
        })
    };
    if let Some((l, p1, p2)) = start {
        anal_lanes_c1(m, l, l_max, a, ab, x, z, p1, p2, part);
    }
}

/// pulp entry points: the chunk bodies compiled for the best SIMD level of the machine.
struct SynthChunk<'a> {
    plan: &'a ShtPlan,
    chunk: usize,
    out: &'a mut [f64],
    coeffs: &'a [f64],
    c: usize,
}

impl pulp::WithSimd for SynthChunk<'_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        self.plan
            .synth_chunk(self.chunk, self.out, self.coeffs, self.c)
    }
}

struct AnalChunk<'a> {
    plan: &'a ShtPlan,
    chunk: usize,
    g: &'a [f64],
    per_r: usize,
    c: usize,
}

impl pulp::WithSimd for AnalChunk<'_> {
    type Output = Vec<f64>;
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Vec<f64> {
        self.plan.anal_chunk(self.chunk, self.g, self.per_r, self.c)
    }
}

/// `f(i, chunk)` over consecutive chunks of `len` values: on the calling thread for one
/// thread (no pool hand-off), else in the pool of `threads`. The chunks are the same either
/// way, so the bits are too.
fn for_chunks(
    threads: Threads,
    data: &mut [f64],
    len: usize,
    f: impl Fn(usize, &mut [f64]) + Sync + Send,
) {
    if threads.resolve() <= 1 {
        data.chunks_mut(len.max(1))
            .enumerate()
            .for_each(|(i, c)| f(i, c));
    } else {
        install(threads, || {
            data.par_chunks_mut(len.max(1))
                .enumerate()
                .for_each(|(i, c)| f(i, c))
        });
    }
}

/// Fixed-order lane sum (pairwise), identical for every call.
#[inline(always)]
fn hsum(v: &[f64; W]) -> f64 {
    ((v[0] + v[4]) + (v[2] + v[6])) + ((v[1] + v[5]) + (v[3] + v[7]))
}

