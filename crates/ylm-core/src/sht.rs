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
//! $(-1)^{l-m}$, so one recurrence serves both (even and odd l − m summed apart).
//!
//! # The Legendre step: a recurrence in $t = z^2$ (Ishioka \[2\], as in libsharp / ducc0)
//!
//! With $\epsilon_l = \sqrt{(l^2-m^2)/(4l^2-1)}$ the three-term recurrence is
//! $z\bar P_l = \epsilon_{l+1}\bar P_{l+1} + \epsilon_l\bar P_{l-1}$ (fixed m). Write the odd
//! members as $O_k = \bar P_{m+2k+1}/z$ and the even ones as $E_k = \bar P_{m+2k}$. The
//! recurrence at $l = m+2k$ gives $E_k = \epsilon_{m+2k+1}O_k + \epsilon_{m+2k}O_{k-1}$: two
//! terms. Using it at $l = m+2k+1$ as well gives a three-term recurrence in t alone,
//! $O_{k+1} = (A_k t + B_k)\,O_k - C_k O_{k-1}$, with
//! $A_k = 1/(\epsilon_{m+2k+2}\epsilon_{m+2k+3})$,
//! $B_k = -(\epsilon_{m+2k+1}^2 + \epsilon_{m+2k+2}^2)A_k$ and
//! $C_k = \epsilon_{m+2k}\epsilon_{m+2k+1}A_k$. Rescaled as $\lambda_k = O_k/D_k$, with
//! $D_0 = D_1 = 1$ and $D_{k+1} = -C_k D_{k-1}$, it becomes
//! $\lambda_{k+1} = (a_k t + b_k)\lambda_k + \lambda_{k-1}$: two fused multiply-adds per two
//! degrees. Then
//! $$\sum_l c_l\bar P_l = \sum_k (d_k + z\,e_k)\,\lambda_k,\quad
//! d_k = D_k(c_{m+2k}\epsilon_{m+2k+1} + c_{m+2k+2}\epsilon_{m+2k+2}),\quad e_k = D_k c_{m+2k+1}.$$
//! Synthesis accumulates $\sum d_k\lambda_k$ and $\sum e_k\lambda_k$ (re and im) per ring pair:
//! north $= S_d + zS_e$, south $= S_d - zS_e$. So one (degree, ring pair) costs three
//! FMAs, where the plain recurrence costs five operations. Analysis forms $\sum_r\lambda_k g_r$
//! and $\sum_r\lambda_k z g_r$ and maps them back with the same two-term relations. The seed
//! $\lambda_0 = \sqrt{2m+3}\,\bar P_m^m$, with $\bar P_m^m = \bar Q_m^m\sin^m\theta$, is carried
//! with an extra exponent (legendre.rs `Scaled`) until it is representable, so nothing
//! underflows to $l_{max} \ge 4096$. Rings where $\bar P_l^m < 10^{-150}$ for all $l \le L$
//! are skipped: $m > L\sin\theta + \max(100, L/100)$ (the criterion of libsharp / ducc0,
//! \[1\]). The kernels run on 8 ring pairs at once, in AVX-512 or AVX2 + FMA intrinsics where
//! the CPU has them (modules `avx512`, `avx2`); the portable code does the same operations in
//! the same order, so every level gives the same bits. (Analysis keeps four-lane partial sums,
//! the two halves of a block added in turn; the AVX-512 kernels hold two of those sums in one
//! register, [q | q + 1], against λ spread as [λ0..4 | λ0..4] and [λ4..8 | λ4..8].)
//! The tables of a column ($a_k, b_k$, $D_k$, $\epsilon_l$) are computed by the plan once
//! when all of them fit `COLUMN_TABLE_BYTES` (to l_max ≈ 1260), else per call and column.
//!
//! # Small l_max: a table of $\bar P_l^m$
//!
//! Where all the values $s_m\bar P_l^m(z_p)$ fit `PLM_TABLE_BYTES` (to l_max ≈ 150 on
//! Gauss–Legendre), the plan holds them and step 1 is a product with the table instead: per
//! block of ring pairs, synthesis sums the even and the odd degrees l − m apart (north =
//! even + odd, south = even − odd) and analysis sums north + south against the even degrees
//! and north − south against the odd ones. Two FMAs per degree and block half, against three
//! for the recurrence, and none of its fixed costs per column and block (seeds, coefficient
//! tables, the scaled phase), which dominate a transform this short.
//!
//! Parallelism: step 1 over fixed chunks of 16 m, step 2 over groups of 8 rings. Each output
//! element is computed by the same code in the same order whatever the thread count, so the
//! bits do not depend on it.
//!
//! 1. M. Reinecke, D. S. Seljebotn, "Libsharp – spherical harmonic transforms revisited",
//!    A&A 554 (2013) A112.
//! 2. K. Ishioka, "A new recurrence formula for efficient computation of spherical harmonic
//!    transform", J. Meteor. Soc. Japan 96 (2018) 241–249.

use crate::error::{CoreError, Result};
use crate::grid::RingGrid;
use crate::legendre::{qmm_seeds, Scaled, SqrtTables};
use crate::parallel::{install, Threads};
use rayon::prelude::*;
use crate::fft::lanes::{LaneBufs, RealFftLanes, Z, LANES};
use crate::fft::{Planner, RealFft};
use rustfft::num_complex::Complex;
use std::collections::HashMap;

/// SIMD lanes: ring pairs processed together.
const W: usize = 8;
/// m values per parallel task (fixed, so the split never depends on the thread count).
const M_CHUNK: usize = 16;
/// Blocks per group in the AVX2 analysis of one channel ([`ShtPlan::anal_groups`]): 16
/// blocks' state, 7 KB, stays in L1 with the rows it sums into.
const GROUP: usize = 16;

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
    /// per pair: z = cos θ of the north ring (ρ = sin θ below)
    z: Vec<f64>,
    /// per block of W pairs: the largest m limit of its pairs (`mlim`)
    block_mlim: Vec<usize>,
    /// seeds P̄_{m0}^{m0} at the chunk starts m0 = 16k, per pair: [k * n_pairs + p]
    checkpoints: Vec<Scaled>,
    rho: Vec<f64>,
    seed_ratio: Vec<f64>,
    sq: SqrtTables,
    /// one real FFT plan per ring length, and the plan of each ring (an index into `ffts`)
    ffts: Vec<RealFft>,
    /// the same lengths eight rings at a time, where [`RealFftLanes`] takes them
    ffts_lanes: Vec<Option<RealFftLanes>>,
    ring_fft: Vec<usize>,
    /// whether the AVX2 + FMA kernels run (same bits as the portable ones)
    simd: bool,
    /// with `simd`: whether the synthesis kernels run on AVX-512 (all W lanes in one
    /// register: the same operations per lane, so the same bits)
    avx512: bool,
    /// The tables of every column m = 0..=l_max, computed once where they total at most
    /// [`COLUMN_TABLE_BYTES`] (empty otherwise: each transform computes them per column).
    columns: Vec<Column>,
    /// $s_m\bar P_l^m(z_p)$ for every column m, degree l and ring pair p, where they total
    /// at most [`PLM_TABLE_BYTES`] (empty otherwise): column m at `plm_offs[m]`, laid out
    /// [block of W pairs][l − m][lane]. The transforms then read the values instead of
    /// running the recurrence.
    plm: Vec<f64>,
    plm_offs: Vec<usize>,
    /// per block of W pairs: the north and the south ring of each lane, `n_rings` (the
    /// analysis buffer's zero row) where a pair has no south ring or the lane no pair
    block_rings: Vec<[[usize; W]; 2]>,
    /// The Fourier work arrays of finished calls, kept for the next ones (one per call that
    /// ran at the same time; [`Self::work`]).
    work: std::sync::Mutex<Vec<Vec<f64>>>,
}

/// Most f64 of one Fourier work array a plan keeps for its next call (256 MB; at one channel
/// that is up to l_max ≈ 4000 on Gauss–Legendre). Fresh, the array costs a transform its
/// page faults and a zeroing pass (2–3 % of GL 1024 in alternating runs; on DH 1024, whose
/// 34 MB array glibc always maps afresh, 1.06 → 0.83 of ducc0's analysis time, bench/RESULTS.md
/// session 27); larger arrays are allocated per call rather than held.
const WORK_KEEP_LEN: usize = 32 << 20;

/// Most bytes of column tables a plan keeps (about 10 (L+1)² bytes: up to l_max ≈ 1260).
/// Computed per call they cost a transform a tenth of its time at low l_max and about 3 %
/// at l_max 1024 (bench/RESULTS.md); above the limit they are recomputed per call rather
/// than held.
const COLUMN_TABLE_BYTES: usize = 16 << 20;

/// Most bytes of Legendre values a plan keeps: W · 8 · (L+1)(L+2)/2 per block of W ring
/// pairs, up to l_max ≈ 150 on Gauss–Legendre and ≈ 125 on Driscoll–Healy. There the
/// recurrence's fixed costs per column and block (seeds, coefficient tables, the scaled
/// phase) cost more than its arithmetic; a table read costs two FMAs per degree and block
/// half where the recurrence costs three. Measured on a Zen 4 with 1 MB of L2 and 32 MB of
/// L3 (bench/RESULTS.md, session 21): the table was faster up to 8 MB (−10 to −40 %) and
/// slower at 14 MB.
const PLM_TABLE_BYTES: usize = 8 << 20;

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
    /// Build the tables for `grid` and `l_max`, for repeated transforms: where it fits
    /// `PLM_TABLE_BYTES` this includes the table of $\bar P_l^m$ (module docs), which costs
    /// about 5–10 transforms to build and makes each transform faster. For a single transform
    /// use [`Self::one_shot`]; the two give the same values to rounding (not the same bits).
    ///
    /// # Errors
    /// [`CoreError::LMaxOutOfRange`] above [`crate::MAX_L_MAX`].
    pub fn new(grid: RingGrid, l_max: usize, cs_phase: bool) -> Result<Self> {
        Self::build(grid, l_max, cs_phase, true)
    }

    /// A plan for one or two transforms: the tables of [`Self::new`] without the table of
    /// $\bar P_l^m$ (cost O(L·rings)).
    ///
    /// # Errors
    /// As [`Self::new`].
    pub fn one_shot(grid: RingGrid, l_max: usize, cs_phase: bool) -> Result<Self> {
        Self::build(grid, l_max, cs_phase, false)
    }

    fn build(grid: RingGrid, l_max: usize, cs_phase: bool, table: bool) -> Result<Self> {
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
        let mut planner = Planner::new();
        let mut ffts: Vec<RealFft> = Vec::new();
        let mut slot: HashMap<usize, usize> = HashMap::new();
        let ring_fft: Vec<usize> = grid
            .n_phi
            .iter()
            .map(|&n| {
                *slot.entry(n).or_insert_with(|| {
                    ffts.push(RealFft::new(n, &mut planner));
                    ffts.len() - 1
                })
            })
            .collect();
        let ffts_lanes = ffts.iter().map(|f| RealFftLanes::new(f.len())).collect();
        let kernels = crate::fft::simd_levels();
        let nr = grid.n_rings();
        let block_rings = pairs
            .chunks(W)
            .map(|b| {
                let mut rings = [[nr; W]; 2];
                for (w, p) in b.iter().enumerate() {
                    rings[0][w] = p.north;
                    rings[1][w] = p.south.unwrap_or(nr);
                }
                rings
            })
            .collect();
        let mut plan = ShtPlan {
            sq: SqrtTables::new(l_max + 2),
            grid,
            l_max,
            cs_phase,
            pairs,
            z,
            block_mlim: ml.chunks(W).map(|b| b.iter().copied().max().unwrap_or(0)).collect(),
            checkpoints,
            rho,
            seed_ratio,
            ffts,
            ffts_lanes,
            ring_fft,
            simd: kernels.0,
            avx512: kernels.1,
            columns: Vec::new(),
            plm: Vec::new(),
            plm_offs: Vec::new(),
            block_rings,
            work: Default::default(),
        };
        // rec (16 B), d (8 B) and eps (16 B) per k ≈ (L − m)/2
        if 10 * (l_max + 1) * (l_max + 1) <= COLUMN_TABLE_BYTES {
            plan.columns = (0..=l_max)
                .map(|m| {
                    let mut col = Column::default();
                    plan.column(m, &mut col);
                    col
                })
                .collect();
        }
        if table {
            plan.plm_table();
        }
        Ok(plan)
    }

    /// Fills `plm` and `plm_offs` where the table fits [`PLM_TABLE_BYTES`], by the same x²
    /// recurrence as the transforms (seeds, scaled phase and all), on W pairs at once:
    /// with $O_k = D_k\lambda_k$, $\bar P_{m+2k+1} = z O_k$ and
    /// $\bar P_{m+2k} = \epsilon_{m+2k+1}O_k + \epsilon_{m+2k}O_{k-1}$ (module docs). Values below
    /// 2^-150 are zero, as in the recurrence. It costs a plan about 5–10 transforms
    /// (measured at l_max 64–150).
    fn plm_table(&mut self) {
        let (l_max, np) = (self.l_max, self.pairs.len());
        let n_values = np.div_ceil(W) * W * (l_max + 1) * (l_max + 2) / 2;
        if n_values * 8 > PLM_TABLE_BYTES {
            return;
        }
        // (compiled for the machine's SIMD level, as the transforms: FMA instructions rather
        // than calls to the libm fma)
        let (vals, offs) = pulp::Arch::new().dispatch(PlmBuild { plan: self });
        self.plm = vals;
        self.plm_offs = offs;
    }

    /// The body of [`Self::plm_table`]: (values, column offsets).
    #[inline(always)]
    fn plm_values(&self) -> (Vec<f64>, Vec<usize>) {
        let (l_max, np) = (self.l_max, self.pairs.len());
        let nb = np.div_ceil(W);
        let mut offs = Vec::with_capacity(l_max + 2);
        let mut o = 0;
        for m in 0..=l_max {
            offs.push(o);
            o += nb * (l_max + 1 - m) * W;
        }
        offs.push(o);
        let mut vals = vec![0.0; o];
        let mut seeds = vec![[Scaled { mant: 0.0, exp: 0 }; W]; nb];
        let mut scratch = Column::default();
        for m in 0..=l_max {
            let col = self.column_of(m, &mut scratch);
            let (len, s, lam0) = (l_max + 1 - m, self.scale(m), self.sq.sq[2 * m + 3]);
            for (bi, sd) in seeds.iter_mut().enumerate() {
                self.advance_seeds(sd, bi * W, m);
                let (z, t) = self.lanes_zt(bi * W);
                let out = &mut vals[offs[m] + bi * len * W..][..len * W];
                // degrees m + 2k and m + 2k + 1 from λ_k and λ_{k−1}
                let start = if sd.iter().all(|v| v.exp == 0) {
                    Some((0, sd.map(|v| v.mant * lam0), [0.0; W]))
                } else {
                    // λ_{k−1} as last visited; zero where step k − 1 was skipped (no lane
                    // representable there)
                    let mut last: Option<(usize, [f64; W])> = None;
                    scaled_phase(&col.rec, &t, sd, lam0, col.kmax, |k, v| {
                        let prev = match last {
                            Some((kp, p)) if kp + 1 == k => p,
                            _ => [0.0; W],
                        };
                        plm_put(out, col, s, &z, k, v, &prev);
                        last = Some((k, *v));
                    })
                };
                if let Some((k0, mut l0, mut l1)) = start {
                    for k in k0..=col.kmax {
                        plm_put(out, col, s, &z, k, &l0, &l1);
                        if k < col.kmax {
                            step(col.rec[k], &t, &mut l0, &mut l1);
                        }
                    }
                }
            }
        }
        (vals, offs)
    }

    /// Column m of the Legendre table, [block][l − m][lane] (empty without a table).
    #[inline(always)]
    fn plm_column(&self, m: usize) -> &[f64] {
        match self.plm_offs.get(m + 1) {
            Some(&end) => &self.plm[self.plm_offs[m]..end],
            None => &[],
        }
    }

    /// The tables of column m: the plan's own, or computed into `scratch`.
    #[inline(always)]
    fn column_of<'a>(&'a self, m: usize, scratch: &'a mut Column) -> &'a Column {
        match self.columns.get(m) {
            Some(col) => col,
            None => {
                self.column(m, scratch);
                scratch
            }
        }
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

    /// A Fourier work array of `len` f64: one a finished call left (its values stale: every
    /// entry a transform reads, it has written first) or a fresh one of zeros. Handed back to
    /// the plan when dropped.
    fn work(&self, len: usize) -> Work<'_> {
        let kept = self.work.lock().unwrap_or_else(|e| e.into_inner()).pop();
        let buf = match kept {
            Some(mut b) if b.capacity() >= len => {
                // (a shorter one is extended with zeros, a longer one cut: no pass over it)
                b.resize(len, 0.0);
                b
            }
            _ => vec![0.0; len],
        };
        Work { plan: self, buf }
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

    /// The tables of column m for the x² recurrence (module docs): (a_k, b_k), D_k and ε_l.
    fn column(&self, m: usize, col: &mut Column) {
        let (sq, rs) = (&self.sq.sq, &self.sq.rsq);
        let kmax = (self.l_max - m) / 2;
        col.kmax = kmax;
        // ε_l = √((l−m)(l+m)/((2l−1)(2l+1))) for l = m..=m+2K+3 (ε_m = 0)
        col.eps.clear();
        col.eps.push(0.0);
        for l in m + 1..=m + 2 * kmax + 3 {
            col.eps
                .push(sq[l - m] * sq[l + m] * rs[2 * l - 1] * rs[2 * l + 1]);
        }
        let e = &col.eps;
        // 1/ε_l, l > m
        let ie = |l: usize| rs[l - m] * rs[l + m] * sq[2 * l - 1] * sq[2 * l + 1];
        col.rec.clear();
        col.d.clear();
        col.d.push(1.0);
        let (mut d_prev, mut d_cur) = (1.0f64, 1.0f64);
        for k in 0..kmax {
            let j = 2 * k;
            // O_{k+1} = (A t + B) O_k − C O_{k−1}
            let a_big = ie(m + j + 2) * ie(m + j + 3);
            let b_big = -(e[j + 2] * e[j + 2] + e[j + 1] * e[j + 1]) * a_big;
            let d_next = if k == 0 {
                1.0
            } else {
                -(e[j + 1] * e[j] * a_big) * d_prev
            };
            let q = d_cur / d_next;
            let (ak, bk) = (a_big * q, b_big * q);
            col.rec.push([ak, bk]);
            col.d.push(d_next);
            d_prev = d_cur;
            d_cur = d_next;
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
        if let Some(i) = crate::error::first_non_finite(coeffs) {
            return Err(CoreError::NonFinite {
                what: "coefficient",
                row: i / channels,
            });
        }
        let (l_max, c, nr) = (self.l_max, channels, self.grid.n_rings());
        // Fourier coefficients (A_m, B_m) as [ring][channel][m][2]: each ring's run of m
        // contiguous for its FFT. The chunks of m write disjoint entries of every ring, all
        // of them (zeros where a block of rings is past its m limit): the work array is not
        // cleared.
        let mut fm = self.work(nr * c * (l_max + 1) * 2);
        // step 1: Legendre transforms, chunks of M_CHUNK columns
        let out = SharedOut {
            ptr: fm.as_mut_ptr(),
            len: fm.len(),
        };
        let column = |chunk: usize| {
            pulp::Arch::new().dispatch(SynthChunk {
                plan: self,
                chunk,
                out,
                coeffs,
                c,
            })
        };
        let n_chunks = l_max / M_CHUNK + 1;
        if threads.resolve() <= 1 {
            (0..n_chunks).for_each(column);
        } else {
            install(threads, || (0..n_chunks).into_par_iter().for_each(column));
        }
        // step 2: one real FFT per ring
        self.rings_synthesis(&fm, samples, c, threads);
        Ok(())
    }

    /// Step 1 of synthesis for the columns m0..m0+16, written into their entries of `out`
    /// (the Fourier coefficients [ring][channel][m][2]).
    #[inline(always)]
    fn synth_chunk(&self, chunk: usize, out: SharedOut, coeffs: &[f64], c: usize) {
        let m0 = chunk * M_CHUNK;
        let m1 = (m0 + M_CHUNK).min(self.l_max + 1);
        // the chunk's coefficients by order (walking the flat index per order instead jumps
        // ~2l values per degree, a cache miss each)
        let by_m = MMajor::new(self.l_max, c, coeffs, m0, m1);
        let offs = self.ring_offsets(c);
        let mut scratch = Column::default();
        let mut seeds = vec![[Scaled { mant: 0.0, exp: 0 }; W]; self.pairs.len().div_ceil(W)];
        for m in m0..m1 {
            let fm = out;
            let coeffs = by_m.row(m);
            if !self.plm.is_empty() {
                let mut ch0 = 0;
                while ch0 < c {
                    let cg = (c - ch0).min(4);
                    match cg {
                        1 => self.synth_table_column::<1>(m, ch0, &offs, coeffs, fm),
                        2 => self.synth_table_column::<2>(m, ch0, &offs, coeffs, fm),
                        3 => self.synth_table_column::<3>(m, ch0, &offs, coeffs, fm),
                        _ => self.synth_table_column::<4>(m, ch0, &offs, coeffs, fm),
                    }
                    ch0 += cg;
                }
                continue;
            }
            let col = self.column_of(m, &mut scratch);
            for (bi, sd) in seeds.iter_mut().enumerate() {
                self.advance_seeds(sd, bi * W, m);
            }
            let mut ch0 = 0;
            while ch0 < c {
                let cg = (c - ch0).min(4);
                match cg {
                    1 => self.synth_column::<1>(m, ch0, &offs, col, &seeds, coeffs, fm),
                    2 => self.synth_column::<2>(m, ch0, &offs, col, &seeds, coeffs, fm),
                    3 => self.synth_column::<3>(m, ch0, &offs, col, &seeds, coeffs, fm),
                    _ => self.synth_column::<4>(m, ch0, &offs, col, &seeds, coeffs, fm),
                }
                ch0 += cg;
            }
        }
    }

    /// Column m of synthesis for the channels ch0..ch0+CG, all ring pairs. `coeffs`:
    /// (c_{l,m}, c_{l,−m}) as [l − m][channel]. Writes (A_m, B_m) of each ring into `fm` at
    /// `((ring · c + channel) · (l_max + 1) + m) · 2`.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn synth_column<const CG: usize>(
        &self,
        m: usize,
        ch0: usize,
        offs: &RingOffsets,
        col: &Column,
        seeds: &[[Scaled; W]],
        coeffs: (&[f64], &[f64]),
        fm: SharedOut,
    ) {
        let s = self.scale(m);
        let c = offs.c;
        let (cpos, cneg) = coeffs;
        // per k and channel: D_k (c_{m+2k} ε_{m+2k+1} + c_{m+2k+2} ε_{m+2k+2}) and
        // D_k c_{m+2k+1}, each for (l, m) and (l, −m). One value each: the AVX2 kernel
        // broadcasts them from memory (a load µop), which keeps the table of a column at
        // l_max 1024 in L1 (16 KB per channel; 64 KB when each was stored four times).
        let mut coef: Vec<[[f64; 4]; CG]> = Vec::with_capacity(col.kmax + 1);
        for k in 0..=col.kmax {
            let (j, d) = (2 * k * c, s * col.d[k]);
            let (e1, e2) = (col.eps[2 * k + 1], col.eps[2 * k + 2]);
            let (p, q) = (&cpos[j..j + 3 * c], &cneg[j..j + 3 * c]);
            let mut v = [[0.0; 4]; CG];
            for (g, vg) in v.iter_mut().enumerate() {
                let ch = ch0 + g;
                *vg = [
                    d * (p[ch] * e1 + p[2 * c + ch] * e2),
                    d * (q[ch] * e1 + q[2 * c + ch] * e2),
                    d * p[c + ch],
                    d * q[c + ch],
                ];
            }
            coef.push(v);
        }
        let lam0 = self.sq.sq[2 * m + 3];
        // north: A + z B, south: A − z B (z → −z flips the odd part)
        let store = |(b0, b1): (usize, usize), z: &[f64; W], acc: &[[[f64; W]; 4]; CG]| {
            for w in 0..b1 - b0 {
                let [north, south] = offs.of[b0 + w];
                for (g, a) in acc.iter().enumerate() {
                    let d = (ch0 + g) * offs.row + 2 * m;
                    let (or, oi) = (z[w] * a[2][w], z[w] * a[3][w]);
                    // SAFETY: the orders m of this chunk are its own (SharedOut's docs).
                    unsafe { fm.write2(north + d, a[0][w] + or, a[1][w] + oi) };
                    if south != usize::MAX {
                        // SAFETY: as above.
                        unsafe { fm.write2(south + d, a[0][w] - or, a[1][w] - oi) };
                    }
                }
            }
        };
        let mut bi = 0;
        while bi < seeds.len() {
            let sd = &seeds[bi];
            let Some(range) = self.active_block(bi, m) else {
                self.store_zeros::<CG>(bi, m, ch0, offs, fm);
                bi += 1;
                continue;
            };
            let (z, t) = self.lanes_zt(range.0);
            if self.simd && self.avx512 && plain(sd) {
                // two blocks at once where both start unscaled: two independent recurrences
                // hide the latency of the FMAs (one block's chain takes 4 cycles a step)
                if let Some(range2) = self.plain_active_block(seeds, bi + 1, m) {
                    let (z2, t2) = self.lanes_zt(range2.0);
                    let l0 = [sd.map(|s| s.mant * lam0), seeds[bi + 1].map(|s| s.mant * lam0)];
                    let mut acc = [[[[0.0f64; W]; 4]; CG]; 2];
                    // SAFETY: `avx512` is set only where the CPU has AVX-512F, AVX2 and FMA.
                    unsafe { avx512::synth2::<CG>(&col.rec, &coef, [&t, &t2], &l0, &mut acc) };
                    store(range, &z, &acc[0]);
                    store(range2, &z2, &acc[1]);
                    bi += 2;
                    continue;
                }
            }
            let mut acc = [[[0.0f64; W]; 4]; CG];
            let start = if plain(sd) {
                Some((0, sd.map(|s| s.mant * lam0), [0.0; W]))
            } else {
                // (the body in an inline(always) function, so that it is compiled into this
                // SIMD context rather than as a closure without its target features)
                scaled_phase(&col.rec, &t, sd, lam0, col.kmax, #[inline(always)] |k, v| synth_visit::<CG>(&mut acc, &coef[k], v))
            };
            if let Some((k0, l0, l1)) = start {
                if self.simd && self.avx512 {
                    // SAFETY: `avx512` is set only where the CPU has AVX-512F, AVX2 and FMA.
                    unsafe { avx512::synth::<CG>(&col.rec, &coef, &t, k0, &l0, &l1, &mut acc) };
                } else if self.simd {
                    // SAFETY: `simd` is set only where the CPU has AVX2 and FMA.
                    unsafe { avx2::synth::<CG>(&col.rec, &coef, &t, k0, &l0, &l1, &mut acc) };
                } else {
                    synth_kernel::<CG>(&col.rec, &coef, &t, k0, l0, l1, &mut acc);
                }
            }
            store(range, &z, &acc);
            bi += 1;
        }
    }

    /// [`Self::synth_column`] from the Legendre table: per block, the even and the odd degrees
    /// (l − m) summed apart, $E = \sum_{l-m\ \rm even} s_m\bar P_l^m c_l$ and O likewise; then
    /// north = E + O, south = E − O ($\bar P_l^m(-z) = (-1)^{l-m}\bar P_l^m(z)$).
    #[inline(always)]
    fn synth_table_column<const CG: usize>(
        &self,
        m: usize,
        ch0: usize,
        offs: &RingOffsets,
        coeffs: (&[f64], &[f64]),
        fm: SharedOut,
    ) {
        let c = offs.c;
        let len = self.l_max + 1 - m;
        let col = self.plm_column(m);
        for bi in 0..self.pairs.len().div_ceil(W) {
            let Some((b0, b1)) = self.active_block(bi, m) else {
                self.store_zeros::<CG>(bi, m, ch0, offs, fm);
                continue;
            };
            let tab = &col[bi * len * W..(bi + 1) * len * W];
            // acc[ch]: even (re, im), odd (re, im)
            let mut acc = [[[0.0f64; W]; 4]; CG];
            if self.simd && self.avx512 {
                // SAFETY: `avx512` is set only where the CPU has AVX-512F, AVX2 and FMA.
                unsafe { avx512::synth_table::<CG>(tab, coeffs, ch0, c, &mut acc) };
            } else if self.simd {
                // SAFETY: `simd` is set only where the CPU has AVX2 and FMA.
                unsafe { avx2::synth_table::<CG>(tab, coeffs, ch0, c, &mut acc) };
            } else {
                synth_table_kernel::<CG>(tab, coeffs, ch0, c, &mut acc);
            }
            for w in 0..b1 - b0 {
                let [north, south] = offs.of[b0 + w];
                for (g, a) in acc.iter().enumerate() {
                    let d = (ch0 + g) * offs.row + 2 * m;
                    // SAFETY: the orders m of this chunk are its own (SharedOut's docs).
                    unsafe { fm.write2(north + d, a[0][w] + a[2][w], a[1][w] + a[3][w]) };
                    if south != usize::MAX {
                        // SAFETY: as above.
                        unsafe { fm.write2(south + d, a[0][w] - a[2][w], a[1][w] - a[3][w]) };
                    }
                }
            }
        }
    }

    /// Zeros for (A_m, B_m) of block `bi`'s rings, channels ch0..ch0+CG: the block is past
    /// its m limit (synthesis writes every entry of its work array).
    #[inline(always)]
    fn store_zeros<const CG: usize>(&self, bi: usize, m: usize, ch0: usize, offs: &RingOffsets, fm: SharedOut) {
        for p in bi * W..((bi + 1) * W).min(self.pairs.len()) {
            let [north, south] = offs.of[p];
            for g in 0..CG {
                let d = (ch0 + g) * offs.row + 2 * m;
                // SAFETY: the orders m of this chunk are its own (SharedOut's docs).
                unsafe { fm.write2(north + d, 0.0, 0.0) };
                if south != usize::MAX {
                    // SAFETY: as above.
                    unsafe { fm.write2(south + d, 0.0, 0.0) };
                }
            }
        }
    }

    /// Where analysis keeps the Fourier coefficients of order m of every ring (c channels;
    /// [`Self::transposed`]): blocked by the chunks of M_CHUNK orders,
    /// [m / M_CHUNK][ring][m mod M_CHUNK][channel][re, im], with n_rings + 1 rings per block
    /// (the last all zeros). Returns (the start of ring 0, the stride between rings).
    #[inline(always)]
    fn fourier_at(&self, c: usize, m: usize) -> (usize, usize) {
        let stride = M_CHUNK * c * 2;
        ((m / M_CHUNK) * (self.grid.n_rings() + 1) * stride + (m % M_CHUNK) * c * 2, stride)
    }

    /// Analysis inputs of the pairs `b0..b1` at order m for the channels ch0..ch0+CG, from
    /// `g` (laid out as [`Self::fourier_at`] says), as [channel][q][lane]: q = 0, 1 north +
    /// south (re, im), q = 2, 3 `odd` · (north − south).
    #[inline(always)]
    fn block_inputs<const CG: usize>(
        &self,
        (b0, b1): (usize, usize),
        m: usize,
        ch0: usize,
        c: usize,
        g: &[f64],
        odd: &[f64; W],
    ) -> [[[f64; W]; 4]; CG] {
        let mut x = [[[0.0f64; W]; 4]; CG];
        let (base, stride) = self.fourier_at(c, m);
        for w in 0..b1 - b0 {
            let pair = self.pairs[b0 + w];
            for (gi, xg) in x.iter_mut().enumerate() {
                let o = base + pair.north * stride + (ch0 + gi) * 2;
                let (nre, nim) = (g[o], g[o + 1]);
                let (sre, sim) = match pair.south {
                    Some(s) => {
                        let o = base + s * stride + (ch0 + gi) * 2;
                        (g[o], g[o + 1])
                    }
                    None => (0.0, 0.0),
                };
                xg[0][w] = nre + sre;
                xg[1][w] = nim + sim;
                xg[2][w] = odd[w] * (nre - sre);
                xg[3][w] = odd[w] * (nim - sim);
            }
        }
        x
    }

    /// Where each pair's rings start in the Fourier coefficients [ring][channel][m][2] of c
    /// channels (the south ring's start usize::MAX where the pair has none).
    fn ring_offsets(&self, c: usize) -> RingOffsets {
        let row = (self.l_max + 1) * 2;
        let of = self
            .pairs
            .iter()
            .map(|p| [p.north * c * row, p.south.map_or(usize::MAX, |s| s * c * row)])
            .collect();
        RingOffsets { c, row, of }
    }

    /// The pairs b0..b1 of block `bi`, or None where order m is past all their m limits.
    #[inline(always)]
    fn active_block(&self, bi: usize, m: usize) -> Option<(usize, usize)> {
        let b0 = bi * W;
        let b1 = (b0 + W).min(self.pairs.len());
        (m <= self.block_mlim[bi]).then_some((b0, b1))
    }

    /// [`Self::active_block`] where block `bi` exists and all its seeds are unscaled.
    #[inline(always)]
    fn plain_active_block(&self, seeds: &[[Scaled; W]], bi: usize, m: usize) -> Option<(usize, usize)> {
        seeds.get(bi).filter(|s| plain(s)).and_then(|_| self.active_block(bi, m))
    }

    /// z = cos θ of the north rings of block `b0..b0+W` and t = z² (zero past the last pair).
    #[inline(always)]
    fn lanes_zt(&self, b0: usize) -> ([f64; W], [f64; W]) {
        let mut z = [0.0; W];
        for (w, zw) in z.iter_mut().enumerate() {
            if b0 + w < self.pairs.len() {
                *zw = self.z[b0 + w];
            }
        }
        (z, z.map(|v| v * v))
    }

    /// The four-lane FFT of the rings `rings`, where they share one length it takes.
    fn lanes_fft(&self, rings: std::ops::Range<usize>) -> Option<&RealFftLanes> {
        let i = self.ring_fft[rings.start];
        let f = self.ffts_lanes[i].as_ref()?;
        rings.clone().all(|r| self.ring_fft[r] == i).then_some(f)
    }

    /// Step 2 of synthesis: one real FFT per ring and channel, in tasks of 8 consecutive
    /// rings. `fm`: (A_m, B_m) as [ring][channel][m][2].
    fn rings_synthesis(&self, fm: &[f64], samples: &mut [f64], c: usize, threads: Threads) {
        const RG: usize = 8;
        let nr = self.grid.n_rings();
        let l_max = self.l_max;
        let row = (l_max + 1) * 2;
        let mut groups: Vec<(usize, &mut [f64])> = Vec::with_capacity(nr.div_ceil(RG));
        let mut rest = samples;
        for r0 in (0..nr).step_by(RG) {
            let len: usize = self.grid.n_phi[r0..(r0 + RG).min(nr)].iter().sum::<usize>() * c;
            let (head, tail) = rest.split_at_mut(len);
            groups.push((r0, head));
            rest = tail;
        }
        let run = |bufs: &mut LaneBufs, (r0, out): (usize, &mut [f64])| {
            let rings = r0..(r0 + RG).min(nr);
            if let Some(f4) = self.lanes_fft(rings.clone()) {
                // every ring of the group one length: eight signals (ring, channel) at a time
                let n = f4.len();
                let phases: Vec<_> = rings.clone().map(|r| ring_phases(self.grid.phi0[r], l_max)).collect();
                let mut one = Vec::new();
                f4.inverse_each(
                    bufs,
                    rings.len() * c,
                    |s, l, spec| {
                        let (dr, k) = (s / c, s % c);
                        let f = &fm[((r0 + dr) * c + k) * row..][..row];
                        lane_spectrum(f, phases[dr].as_deref(), n, spec, l, &mut one);
                    },
                    |s0, live, z| {
                        if c == 1 {
                            // one channel: the live rings' rows written side by side, each
                            // value's lanes read together (one pass over z)
                            let rows = &mut out[s0 * n..(s0 + live) * n];
                            let mut rows: Vec<&mut [f64]> = rows.chunks_exact_mut(n).collect();
                            for (j, v) in z.iter().enumerate() {
                                for (l, r) in rows.iter_mut().enumerate() {
                                    r[2 * j] = v.re[l];
                                    r[2 * j + 1] = v.im[l];
                                }
                            }
                            return;
                        }
                        for l in 0..live {
                            let s = s0 + l;
                            let (dr, k) = (s / c, s % c);
                            for (j, v) in z.iter().enumerate() {
                                out[(dr * n + 2 * j) * c + k] = v.re[l];
                                out[(dr * n + 2 * j + 1) * c + k] = v.im[l];
                            }
                        }
                    },
                );
                return;
            }
            let nmax = rings.clone().map(|r| self.grid.n_phi[r]).max().unwrap_or(0);
            let mut spec_buf = vec![Complex::new(0.0, 0.0); nmax / 2 + 1];
            let mut buf = vec![0.0; if c == 1 { 0 } else { nmax }];
            let scratch_len = rings
                .clone()
                .map(|r| self.ffts[self.ring_fft[r]].scratch_len())
                .max()
                .unwrap_or(0);
            let mut scratch = vec![Complex::new(0.0, 0.0); scratch_len];
            let mut pos = 0;
            for r in rings {
                let n = self.grid.n_phi[r];
                let fft = &self.ffts[self.ring_fft[r]];
                let phases = ring_phases(self.grid.phi0[r], l_max);
                let spec = &mut spec_buf[..n / 2 + 1];
                for k in 0..c {
                    let f = &fm[(r * c + k) * row..][..row];
                    ring_spectrum(f, phases.as_deref(), n, spec);
                    if c == 1 {
                        // one channel: the ring's samples are contiguous, the FFT writes them
                        fft.inverse(spec, &mut out[pos..pos + n], &mut scratch);
                    } else {
                        let buf = &mut buf[..n];
                        fft.inverse(spec, buf, &mut scratch);
                        for (j, v) in buf.iter().enumerate() {
                            out[(pos + j) * c + k] = *v;
                        }
                    }
                }
                pos += n;
            }
        };
        let n_max = self.grid.n_phi.iter().copied().max().unwrap_or(0);
        if threads.resolve() <= 1 {
            let mut bufs = LaneBufs::new(n_max);
            groups.into_iter().for_each(|g| run(&mut bufs, g));
        } else {
            install(threads, || {
                groups
                    .into_par_iter()
                    .for_each_init(|| LaneBufs::new(n_max), |bufs, g| run(bufs, g))
            });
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
        if let Some(i) = crate::error::first_non_finite(samples) {
            return Err(CoreError::NonFinite {
                what: "sample",
                row: i / channels,
            });
        }
        let (l_max, c, nr) = (self.l_max, channels, self.grid.n_rings());
        // step 1: FFT per ring → w_r (Σ f cos mφ, Σ f sin mφ) into g, blocked by the chunks of
        // orders of step 2 (`fourier_at`): each chunk reads one contiguous block of all rings
        // (in rows [ring][m][k][re/im] the rings of one order lie a row apart, at l_max 1024
        // 16 KB: a TLB miss per ring and order with 4 KB pages)
        let n_chunks = l_max / M_CHUNK + 1;
        let (_, stride) = self.fourier_at(c, 0);
        let block = (nr + 1) * stride;
        let mut g = self.work(n_chunks * block);
        // (each block has one more ring, of zeros: the ring of lanes without one,
        // `block_rings`; the FFT stage writes every entry of the others that step 2 reads, so
        // the work array is not cleared)
        for zero in g[nr * stride..].chunks_mut(block) {
            zero[..stride].fill(0.0);
        }
        // groups of RG rings per task, each with one set of buffers: the group's blocks (g's
        // layout for its rings alone), then each copied into g in one run
        const RG: usize = 8;
        let n_max = self.grid.n_phi.iter().copied().max().unwrap_or(0);
        let scratch_max = self.ffts.iter().map(|f| f.scratch_len()).max().unwrap_or(0);
        let g_out = SharedOut {
            ptr: g.as_mut_ptr(),
            len: g.len(),
        };
        let init = || (LaneBufs::new(n_max), vec![0.0; n_chunks * RG * stride]);
        for_tasks(threads, nr.div_ceil(RG), init, |gi, (bufs, blocks)| {
            let rings = gi * RG..(gi * RG + RG).min(nr);
            let run = rings.len() * stride;
            let group = &mut blocks[..n_chunks * run];
            self.ring_group_fourier(samples, weighted, l_max, c, rings.clone(), group, bufs, (n_max, scratch_max));
            for (j, src) in group.chunks_exact(run).enumerate() {
                // SAFETY: the entries of the group's rings are this task's alone.
                unsafe { g_out.write_slice(j * block + rings.start * stride, src) };
            }
        });
        // step 2: Legendre transforms per chunk of m
        // each chunk writes its orders' coefficients straight into the flat index: the chunks'
        // index sets l(l+1) ± m are disjoint, and a chunk's 16 m share cache lines
        let out = SharedOut {
            ptr: coeffs.as_mut_ptr(),
            len: coeffs.len(),
        };
        let column = |chunk: usize| {
            pulp::Arch::new().dispatch(AnalChunk {
                plan: self,
                chunk,
                g: &g,
                c,
                out,
            })
        };
        if threads.resolve() <= 1 {
            (0..n_chunks).for_each(column);
        } else {
            install(threads, || (0..n_chunks).into_par_iter().for_each(column));
        }
        Ok(())
    }

    /// Step 1 of analysis for the consecutive rings `rings`: the weighted Fourier
    /// coefficients of each, into `group` laid out as g ([`Self::fourier_at`]) for these
    /// rings alone: [m / M_CHUNK][ring − rings.start][m mod M_CHUNK][k][re/im].
    #[allow(clippy::too_many_arguments)]
    fn ring_group_fourier(
        &self,
        samples: &[f64],
        weighted: bool,
        l_max: usize,
        c: usize,
        rings: std::ops::Range<usize>,
        group: &mut [f64],
        bufs: &mut LaneBufs,
        (n_max, scratch_max): (usize, usize),
    ) {
        let (_, stride) = self.fourier_at(c, 0);
        let chunk_stride = rings.len() * stride;
        let r0 = rings.start;
        if let Some(f4) = self.lanes_fft(rings.clone()) {
            // every ring of the group one length: eight signals (ring, channel) at a time
            let n = f4.len();
            let ring: Vec<_> = rings
                .map(|r| {
                    let wr = if weighted { self.grid.weights[r] } else { 1.0 };
                    (self.grid.offset(r), wr, ring_phases(self.grid.phi0[r], l_max))
                })
                .collect();
            let mut one = vec![Complex::new(0.0, 0.0); n / 2 + 1];
            f4.forward_each(
                bufs,
                ring.len() * c,
                |s0, live, z| {
                    if c == 1 && live == LANES {
                        // one channel, a full batch: the eight rings' rows read side by
                        // side, each value's lanes filled together (one pass over z)
                        let rows: [&[f64]; LANES] = std::array::from_fn(|l| &samples[ring[s0 + l].0..][..n]);
                        for (j, v) in z.iter_mut().enumerate() {
                            for (l, r) in rows.iter().enumerate() {
                                v.re[l] = r[2 * j];
                                v.im[l] = r[2 * j + 1];
                            }
                        }
                        return;
                    }
                    for l in 0..live {
                        let s = s0 + l;
                        let (off, k) = (ring[s / c].0, s % c);
                        if c == 1 {
                            Z::put_samples(z, l, |j| samples[off + j]);
                        } else {
                            Z::put_samples(z, l, |j| samples[(off + j) * c + k]);
                        }
                    }
                },
                |s, l, spec| {
                    let (dr, k) = (s / c, s % c);
                    let (_, wr, phases) = &ring[dr];
                    for (o, v) in one.iter_mut().zip(spec) {
                        *o = Complex::new(v.re[l], v.im[l]);
                    }
                    ring_fourier(&mut group[dr * stride..], chunk_stride, &one, n, k, c, *wr, phases.as_deref(), l_max);
                },
            );
            return;
        }
        let mut inp = vec![0.0; if c == 1 { 0 } else { n_max }];
        let mut spec_buf = vec![Complex::new(0.0, 0.0); n_max / 2 + 1];
        let mut scratch = vec![Complex::new(0.0, 0.0); scratch_max];
        for dr in 0..rings.len() {
            let out = &mut group[dr * stride..];
            let r = r0 + dr;
            let n = self.grid.n_phi[r];
            let fft = &self.ffts[self.ring_fft[r]];
            let spec = &mut spec_buf[..n / 2 + 1];
            let off = self.grid.offset(r);
            let wr = if weighted { self.grid.weights[r] } else { 1.0 };
            let phases = ring_phases(self.grid.phi0[r], l_max);
            for k in 0..c {
                if c == 1 {
                    // one channel: the ring's samples are contiguous, the FFT reads them
                    fft.forward(&samples[off..off + n], spec, &mut scratch);
                } else {
                    let inp = &mut inp[..n];
                    for (j, v) in inp.iter_mut().enumerate() {
                        *v = samples[(off + j) * c + k];
                    }
                    fft.forward(inp, spec, &mut scratch);
                }
                ring_fourier(out, chunk_stride, spec, n, k, c, wr, phases.as_deref(), l_max);
            }
        }
    }

    /// Step 2 of analysis for the columns m0..m0+16, written into `coeffs`.
    #[inline(always)]
    fn anal_chunk(&self, chunk: usize, g: &[f64], c: usize, coeffs: SharedOut) {
        let l_max = self.l_max;
        let m0 = chunk * M_CHUNK;
        let m1 = (m0 + M_CHUNK).min(l_max + 1);
        let mut out = Vec::new();
        let mut part_buf = Vec::new();
        let mut scratch = Column::default();
        let mut seeds = vec![[Scaled { mant: 0.0, exp: 0 }; W]; self.pairs.len().div_ceil(W)];
        for m in m0..m1 {
            let len = (l_max + 1 - m) * c;
            out.clear();
            out.resize(2 * len, 0.0);
            let (cre, cim) = out.split_at_mut(len);
            let table = !self.plm.is_empty();
            let col = if table {
                &scratch
            } else {
                for (bi, sd) in seeds.iter_mut().enumerate() {
                    self.advance_seeds(sd, bi * W, m);
                }
                self.column_of(m, &mut scratch)
            };
            let mut ch0 = 0;
            while table && ch0 < c {
                let cg = (c - ch0).min(4);
                match cg {
                    1 => self.anal_table_column::<1>(m, ch0, c, g, cre, cim, &mut part_buf),
                    2 => self.anal_table_column::<2>(m, ch0, c, g, cre, cim, &mut part_buf),
                    3 => self.anal_table_column::<3>(m, ch0, c, g, cre, cim, &mut part_buf),
                    _ => self.anal_table_column::<4>(m, ch0, c, g, cre, cim, &mut part_buf),
                }
                ch0 += cg;
            }
            while ch0 < c {
                let cg = (c - ch0).min(4);
                match cg {
                    1 => self.anal_column::<1>(m, ch0, c, col, &seeds, g, cre, cim),
                    2 => self.anal_column::<2>(m, ch0, c, col, &seeds, g, cre, cim),
                    3 => self.anal_column::<3>(m, ch0, c, col, &seeds, g, cre, cim),
                    _ => self.anal_column::<4>(m, ch0, c, col, &seeds, g, cre, cim),
                }
                ch0 += cg;
            }
            if c == 1 {
                // (one channel: no loop over channels, the order's sign tested once)
                for l in m..=l_max {
                    // SAFETY: as below.
                    unsafe { coeffs.write(l * (l + 1) + m, cre[l - m]) };
                }
                if m > 0 {
                    for l in m..=l_max {
                        // SAFETY: as below.
                        unsafe { coeffs.write(l * (l + 1) - m, cim[l - m]) };
                    }
                }
                continue;
            }
            for l in m..=l_max {
                let (base, i) = (l * (l + 1), (l - m) * c);
                for k in 0..c {
                    // SAFETY: the orders m of this chunk are its own (SharedOut's docs).
                    unsafe { coeffs.write((base + m) * c + k, cre[i + k]) };
                    if m > 0 {
                        // SAFETY: as above.
                        unsafe { coeffs.write((base - m) * c + k, cim[i + k]) };
                    }
                }
            }
        }
    }

    /// Column m of analysis for the channels ch0..ch0+CG: sums over all ring pairs into
    /// `cre[(l − m) c + ch]` (order m) and `cim` (order −m).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn anal_column<const CG: usize>(
        &self,
        m: usize,
        ch0: usize,
        c: usize,
        col: &Column,
        seeds: &[[Scaled; W]],
        g: &[f64],
        cre: &mut [f64],
        cim: &mut [f64],
    ) {
        let l_max = self.l_max;
        // lane-wise partial sums [k][channel][S re, S im, T re, T im][4 lanes]
        let mut part = vec![[[[0.0f64; 4]; 4]; CG]; col.kmax + 1];
        let lam0 = self.sq.sq[2 * m + 3];
        let mut bi = 0;
        if CG == 1 && self.simd && !self.avx512 {
            self.anal_groups::<CG>(m, ch0, c, col, seeds, g, &mut part);
            bi = seeds.len();
        }
        while bi < seeds.len() {
            let sd = &seeds[bi];
            let Some((b0, b1)) = self.active_block(bi, m) else {
                bi += 1;
                continue;
            };
            let (z, t) = self.lanes_zt(b0);
            // the odd part scaled by z: λ_k stands for P̄_{m+2k+1} / z
            let x = self.block_inputs::<CG>((b0, b1), m, ch0, c, g, &z);
            if CG <= 2 && self.simd && plain(sd) {
                // two blocks at once where both start unscaled (as in synthesis): on AVX-512
                // to hide the recurrence's latency (with more channels one block's FMAs
                // already do), on AVX2 to halve the traffic of the partial sums
                if let Some((c0, c1)) = self.plain_active_block(seeds, bi + 1, m) {
                    let (z2, t2) = self.lanes_zt(c0);
                    let x2 = self.block_inputs::<CG>((c0, c1), m, ch0, c, g, &z2);
                    let l0 = [sd.map(|s| s.mant * lam0), seeds[bi + 1].map(|s| s.mant * lam0)];
                    if self.avx512 {
                        // SAFETY: `avx512` is set only where the CPU has AVX-512F, AVX2 and FMA.
                        unsafe { avx512::anal2::<CG>(&col.rec, [&t, &t2], [&x, &x2], &l0, &mut part) };
                    } else {
                        // SAFETY: `simd` is set only where the CPU has AVX2 and FMA.
                        unsafe { avx2::anal2::<CG>(&col.rec, [&t, &t2], [&x, &x2], &l0, &mut part) };
                    }
                    bi += 2;
                    continue;
                }
            }
            bi += 1;
            let start = if plain(sd) {
                Some((0, sd.map(|s| s.mant * lam0), [0.0; W]))
            } else {
                // (as in synthesis: the body inlined into this SIMD context)
                scaled_phase(&col.rec, &t, sd, lam0, col.kmax, #[inline(always)] |k, v| anal_visit::<CG>(&mut part[k], &x, v))
            };
            if let Some((k0, l0, l1)) = start {
                if self.simd && self.avx512 {
                    // SAFETY: `avx512` is set only where the CPU has AVX-512F, AVX2 and FMA.
                    unsafe { avx512::anal::<CG>(&col.rec, &t, &x, k0, &l0, &l1, &mut part) };
                } else if self.simd {
                    // SAFETY: `simd` is set only where the CPU has AVX2 and FMA.
                    unsafe { avx2::anal::<CG>(&col.rec, &t, &x, (k0, col.kmax + 1), &l0, &l1, &mut part) };
                } else {
                    anal_kernel::<CG>(&col.rec, &t, &x, k0, l0, l1, &mut part);
                }
            }
        }
        // c_{m+2k+1} = D_k T_k, c_{m+2k} = ε_{m+2k+1} D_k S_k + ε_{m+2k} D_{k−1} S_{k−1}
        let s = self.scale(m);
        let mut prev = [[0.0f64; 2]; CG];
        for (k, pk) in part.iter().enumerate() {
            let (l, d) = (m + 2 * k, col.d[k]);
            let (e1, e0) = (col.eps[2 * k + 1], col.eps[2 * k]);
            for (gi, p) in pk.iter().enumerate() {
                let ch = ch0 + gi;
                let (sr, si) = (d * hsum4(&p[0]), d * hsum4(&p[1]));
                let i = (l - m) * c + ch;
                cre[i] = s * (e1 * sr + e0 * prev[gi][0]);
                cim[i] = s * (e1 * si + e0 * prev[gi][1]);
                if l < l_max {
                    cre[i + c] = s * (d * hsum4(&p[2]));
                    cim[i + c] = s * (d * hsum4(&p[3]));
                }
                prev[gi] = [sr, si];
            }
        }
    }
}

impl ShtPlan {
    /// [`Self::anal_column`]'s partial sums on AVX2 (`avx512` unset): the active blocks in
    /// groups of up to [`GROUP`], summed by [`avx2::anal_group`] with degrees outer, so that
    /// each row of `part` is read and written once per group rather than once per block (the
    /// rows outgrow L1 at low m: 128 CG bytes per k). Every block's scaled phase runs first
    /// (on AVX2), its contributions kept. Then per group, where its blocks turn plain no
    /// earlier than the blocks after them (the usual order, from the poles), all kept
    /// contributions are added and each block joins the group kernel at the step where it
    /// turns plain; otherwise each block adds its own and runs alone up to the group's latest
    /// start, and the group runs together from there. Either way the blocks' terms come in
    /// block order per row, as in the loop of [`Self::anal_column`] (the same bits). A block
    /// whose column ends in its scaled phase closes the group before it.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn anal_groups<const CG: usize>(
        &self,
        m: usize,
        ch0: usize,
        c: usize,
        col: &Column,
        seeds: &[[Scaled; W]],
        g: &[f64],
        part: &mut [[[[f64; 4]; 4]; CG]],
    ) {
        let lam0 = self.sq.sq[2 * m + 3];
        let mut group: Vec<GroupBlock<CG>> = Vec::with_capacity(GROUP);
        // per block of the group: the step where it turned plain, the end of its kept
        // contributions in `visits` (k, λ_k masked)
        let mut starts: Vec<(usize, usize)> = Vec::with_capacity(GROUP);
        let mut visits: Vec<(usize, [f64; W])> = Vec::new();
        let (base, stride) = self.fourier_at(c, m);
        let next = self.fourier_at(c, m + 1).0 + ch0 * 2;
        for (bi, sd) in seeds.iter().enumerate() {
            let Some((b0, _)) = self.active_block(bi, m) else {
                continue;
            };
            let (z, t) = self.lanes_zt(b0);
            let rings = &self.block_rings[bi];
            let inputs = BlockInputs { g, rings, stride, off: base + ch0 * 2 };
            // SAFETY: groups run only where `simd` is set (AVX2 and FMA).
            let x = unsafe { avx2::inputs::<CG>(&inputs, &z) };
            if (m + 1) % 4 == 0 {
                // the next column's inputs start a cache line (at one channel: four orders
                // a line): a hint to fetch it, since these reads missed every cache
                for r in rings.iter().flatten() {
                    prefetch(g, next + r * stride);
                }
            }
            let start = if plain(sd) {
                Some((0, sd.map(|s| s.mant * lam0), [0.0; W]))
            } else {
                // SAFETY: groups run only where `simd` is set (AVX2 and FMA).
                unsafe { avx2::scaled(&col.rec, &t, sd, lam0, col.kmax, &mut visits) }
            };
            match start {
                Some((k0, l0, l1)) => {
                    group.push(GroupBlock { t, lam: [l0, l1], x });
                    starts.push((k0, visits.len()));
                    if group.len() == GROUP {
                        self.run_group(col, &mut group, &mut starts, &visits, part);
                        visits.clear();
                    }
                }
                None => {
                    let v0 = starts.last().map_or(0, |s| s.1);
                    self.run_group(col, &mut group, &mut starts, &visits, part);
                    // SAFETY: groups run only where `simd` is set (AVX2 and FMA).
                    unsafe { avx2::replay::<CG>(&visits[v0..], &x, part) };
                    visits.clear();
                }
            }
        }
        self.run_group(col, &mut group, &mut starts, &visits, part);
    }

    /// One group of [`Self::anal_groups`], emptied.
    #[inline(always)]
    fn run_group<const CG: usize>(
        &self,
        col: &Column,
        group: &mut Vec<GroupBlock<CG>>,
        starts: &mut Vec<(usize, usize)>,
        visits: &[(usize, [f64; W])],
        part: &mut [[[[f64; 4]; 4]; CG]],
    ) {
        let Some(k_all) = starts.iter().map(|s| s.0).max() else {
            return;
        };
        let kmax = col.kmax;
        if starts.windows(2).all(|w| w[0].0 >= w[1].0) {
            // Blocks turn plain no earlier than those after them (the usual order, from the
            // poles): at each row the blocks with kept contributions come before the plain
            // ones, so all kept ones go first, and each block joins the group kernel where it
            // turns plain (the same order per row as block after block).
            let mut v0 = 0;
            for (b, &(_, v1)) in group.iter().zip(starts.iter()) {
                // SAFETY: groups run only where `simd` is set (AVX2 and FMA).
                unsafe { avx2::replay::<CG>(&visits[v0..v1], &b.x, part) };
                v0 = v1;
            }
            let mut j = group.len();
            let mut k = starts[j - 1].0;
            while k <= kmax {
                while j > 0 && starts[j - 1].0 <= k {
                    j -= 1;
                }
                let next = if j > 0 { starts[j - 1].0 } else { kmax + 1 };
                // SAFETY: groups run only where `simd` is set (AVX2 and FMA); k < next ≤ K + 1.
                unsafe { avx2::anal_group::<CG>(&col.rec, &mut group[j..], (k, next), part) };
                k = next;
            }
            group.clear();
            starts.clear();
            return;
        }
        let mut v0 = 0;
        for (b, &(k0, v1)) in group.iter_mut().zip(starts.iter()) {
            // SAFETY: groups run only where `simd` is set (AVX2 and FMA).
            unsafe { avx2::replay::<CG>(&visits[v0..v1], &b.x, part) };
            v0 = v1;
            if k0 < k_all {
                // SAFETY: groups run only where `simd` is set (AVX2 and FMA).
                let (l0, l1) = unsafe { avx2::anal::<CG>(&col.rec, &b.t, &b.x, (k0, k_all), &b.lam[0], &b.lam[1], part) };
                b.lam = [l0, l1];
            }
        }
        // SAFETY: as above; k_all ≤ K (a scaled phase that reaches K without turning plain
        // returns None).
        unsafe { avx2::anal_group::<CG>(&col.rec, group, (k_all, kmax + 1), part) };
        group.clear();
        starts.clear();
    }

    /// [`Self::anal_column`] from the Legendre table: the inputs of each pair as
    /// north + south (even degrees l − m) and north − south (odd), summed against the table
    /// lane-wise per degree, then across the four lanes.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn anal_table_column<const CG: usize>(
        &self,
        m: usize,
        ch0: usize,
        c: usize,
        g: &[f64],
        cre: &mut [f64],
        cim: &mut [f64],
        part_buf: &mut Vec<f64>,
    ) {
        let len = self.l_max + 1 - m;
        let col = self.plm_column(m);
        // lane-wise partial sums [l − m][channel][re, im][4 lanes], in the chunk's buffer (the
        // first block's kernel writes them, the others add: no zeroing pass per column)
        if part_buf.len() < len * 8 * CG {
            part_buf.resize(len * 8 * CG, 0.0);
        }
        // SAFETY: [[[f64; 4]; 2]; CG] is 8 CG f64 with the alignment of f64, and the buffer
        // holds len of them; the borrow of `part_buf` ends with this function.
        let part: &mut [[[[f64; 4]; 2]; CG]] =
            unsafe { std::slice::from_raw_parts_mut(part_buf.as_mut_ptr().cast(), len) };
        let mut first = true;
        for bi in 0..self.pairs.len().div_ceil(W) {
            let Some((b0, b1)) = self.active_block(bi, m) else {
                continue;
            };
            let tab = &col[bi * len * W..(bi + 1) * len * W];
            // (the AVX2 kernel gathers its inputs from g itself, in registers)
            let (base, stride) = self.fourier_at(c, m);
            let inputs = BlockInputs {
                g,
                rings: &self.block_rings[bi],
                stride,
                off: base + ch0 * 2,
            };
            match (self.simd, first) {
                // SAFETY: `avx512` is set only where the CPU has AVX-512F, AVX2 and FMA.
                (true, true) if self.avx512 => unsafe { avx512::anal_table::<CG, true>(tab, &inputs, part) },
                // SAFETY: as above.
                (true, false) if self.avx512 => unsafe { avx512::anal_table::<CG, false>(tab, &inputs, part) },
                // SAFETY: `simd` is set only where the CPU has AVX2 and FMA.
                (true, true) => unsafe { avx2::anal_table::<CG, true>(tab, &inputs, part) },
                // SAFETY: as above.
                (true, false) => unsafe { avx2::anal_table::<CG, false>(tab, &inputs, part) },
                (false, _) => {
                    // the odd part as it is (× 1, exact): the table holds P̄ itself
                    let x = self.block_inputs::<CG>((b0, b1), m, ch0, c, g, &[1.0; W]);
                    anal_table_kernel::<CG>(tab, &x, part, first)
                }
            }
            first = false;
        }
        if first {
            part.fill([[[0.0; 4]; 2]; CG]);
        }
        for (j, pj) in part.iter().enumerate() {
            for (gi, p) in pj.iter().enumerate() {
                let i = j * c + ch0 + gi;
                cre[i] = hsum4(&p[0]);
                cim[i] = hsum4(&p[1]);
            }
        }
    }
}

/// The synthesis sums from the Legendre table on W lanes: `acc[ch]` = (even re, even im,
/// odd re, odd im) += tab[j] · (c_{m+j, m}, c_{m+j, −m}), j = l − m.
#[inline(always)]
fn synth_table_kernel<const CG: usize>(
    tab: &[f64],
    coeffs: (&[f64], &[f64]),
    ch0: usize,
    c: usize,
    acc: &mut [[[f64; W]; 4]; CG],
) {
    let (cpos, cneg) = coeffs;
    for (j, p) in tab.chunks_exact(W).enumerate() {
        let q = 2 * (j & 1);
        for (g, a) in acc.iter_mut().enumerate() {
            let (cr, ci) = (cpos[j * c + ch0 + g], cneg[j * c + ch0 + g]);
            for w in 0..W {
                a[q][w] = p[w].mul_add(cr, a[q][w]);
                a[q + 1][w] = p[w].mul_add(ci, a[q + 1][w]);
            }
        }
    }
}

/// The analysis sums from the Legendre table: `part[j][ch]` (re, im) += tab[j] · x (the
/// even inputs for even j, the odd ones for odd j), the two halves of the W lanes summed
/// into four.
#[inline(always)]
fn anal_table_kernel<const CG: usize>(
    tab: &[f64],
    x: &[[[f64; W]; 4]; CG],
    part: &mut [[[[f64; 4]; 2]; CG]],
    first: bool,
) {
    for (j, (p, pj)) in tab.chunks_exact(W).zip(part.iter_mut()).enumerate() {
        let q = 2 * (j & 1);
        for (pg, xg) in pj.iter_mut().zip(x) {
            for h in 0..2 {
                for i in 0..4 {
                    // (the first block adds to zero: part's old values unread)
                    let base = if first { 0.0 } else { pg[h][i] };
                    pg[h][i] = p[i + 4].mul_add(xg[q + h][i + 4], p[i].mul_add(xg[q + h][i], base));
                }
            }
        }
    }
}

/// The scaled phase's synthesis sums: `acc[ch][q] += λ coef[ch][q]` (λ masked: zero on the
/// lanes still below 2^-150). Plain products and sums, not fused: the same bits from the
/// AVX2 and the portable paths, which both run it.
#[inline(always)]
fn synth_visit<const CG: usize>(acc: &mut [[[f64; W]; 4]; CG], coef: &[[f64; 4]; CG], v: &[f64; W]) {
    for (a, cf) in acc.iter_mut().zip(coef) {
        for q in 0..4 {
            for w in 0..W {
                a[q][w] += v[w] * cf[q];
            }
        }
    }
}

/// The scaled phase's analysis sums into the four-lane partials (plain products, as
/// [`synth_visit`]).
#[inline(always)]
fn anal_visit<const CG: usize>(part: &mut [[[f64; 4]; 4]; CG], x: &[[[f64; W]; 4]; CG], v: &[f64; W]) {
    for (p, xg) in part.iter_mut().zip(x) {
        for q in 0..4 {
            for j in 0..4 {
                p[q][j] += v[j] * xg[q][j] + v[j + 4] * xg[q][j + 4];
            }
        }
    }
}

/// Degrees m + 2k and m + 2k + 1 of one block's table column `out` ([l − m][lane]) from
/// λ_k and λ_{k−1}: $s_m\bar P_{m+2k} = s_m(\epsilon_{m+2k+1}D_k\lambda_k +
/// \epsilon_{m+2k}D_{k-1}\lambda_{k-1})$ and $s_m\bar P_{m+2k+1} = s_m z D_k\lambda_k$.
#[inline(always)]
fn plm_put(out: &mut [f64], col: &Column, s: f64, z: &[f64; W], k: usize, lam: &[f64; W], prev: &[f64; W]) {
    let j = 2 * k;
    let (dk, dp) = (col.d[k], if k > 0 { col.d[k - 1] } else { 0.0 });
    let (e1, e0) = (col.eps[j + 1], col.eps[j]);
    let ok: [f64; W] = std::array::from_fn(|w| dk * lam[w]);
    let even: &mut [f64; W] = (&mut out[j * W..(j + 1) * W]).try_into().unwrap();
    for w in 0..W {
        even[w] = s * (e1 * ok[w] + e0 * (dp * prev[w]));
    }
    if (j + 2) * W <= out.len() {
        let odd: &mut [f64; W] = (&mut out[(j + 1) * W..(j + 2) * W]).try_into().unwrap();
        for w in 0..W {
            odd[w] = s * (z[w] * ok[w]);
        }
    }
}

/// Tables of one column m for the x² recurrence, reused across blocks and channels.
#[derive(Debug, Default)]
struct Column {
    /// K = ⌊(L − m)/2⌋: λ_0..=λ_K are needed
    kmax: usize,
    /// (a_k, b_k), k = 0..K: λ_{k+1} = (a_k t + b_k) λ_k + λ_{k−1}
    rec: Vec<[f64; 2]>,
    /// D_k, k = 0..=K: $\bar P_{m+2k+1}^m = z D_k \lambda_k$
    d: Vec<f64>,
    /// ε_{m+j}, j = 0..=2K+3
    eps: Vec<f64>,
}

/// One step of the x² recurrence on W lanes: (λ_k, λ_{k−1}) → (λ_{k+1}, λ_k); two fused
/// multiply-adds per lane, one of them on the dependency chain.
#[inline(always)]
fn step(r: [f64; 2], t: &[f64; W], l0: &mut [f64; W], l1: &mut [f64; W]) {
    for w in 0..W {
        let f = r[0].mul_add(t[w], r[1]);
        let n = f.mul_add(l0[w], l1[w]);
        l1[w] = l0[w];
        l0[w] = n;
    }
}

/// Whether all lanes' seeds are representable (no scaled start).
#[inline(always)]
fn plain(seeds: &[Scaled; W]) -> bool {
    seeds.iter().all(|s| s.exp == 0)
}

/// Synthesis sums from k0 to K on W lanes, state (λ_{k0}, λ_{k0−1}):
/// `acc[ch][q] += λ_k coef[k][ch][q]`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn synth_kernel<const CG: usize>(
    rec: &[[f64; 2]],
    coef: &[[[f64; 4]; CG]],
    t: &[f64; W],
    k0: usize,
    mut l0: [f64; W],
    mut l1: [f64; W],
    acc: &mut [[[f64; W]; 4]; CG],
) {
    let kmax = coef.len() - 1;
    let mut a = *acc;
    let mut k = k0;
    loop {
        let cf = &coef[k];
        for g in 0..CG {
            for q in 0..4 {
                for w in 0..W {
                    a[g][q][w] = l0[w].mul_add(cf[g][q], a[g][q][w]);
                }
            }
        }
        if k == kmax {
            break;
        }
        step(rec[k], t, &mut l0, &mut l1);
        k += 1;
    }
    *acc = a;
}

/// `p[ch][q] += λ x[ch][q]`, the two halves of the W lanes summed into four.
#[inline(always)]
fn anal_acc<const CG: usize>(p: &mut [[[f64; 4]; 4]; CG], v: &[f64; W], x: &[[[f64; W]; 4]; CG]) {
    for g in 0..CG {
        for q in 0..4 {
            for j in 0..4 {
                p[g][q][j] = v[j + 4].mul_add(x[g][q][j + 4], v[j].mul_add(x[g][q][j], p[g][q][j]));
            }
        }
    }
}

/// Analysis sums from k0 to K on W lanes, state (λ_{k0}, λ_{k0−1}), into `part[k]`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn anal_kernel<const CG: usize>(
    rec: &[[f64; 2]],
    t: &[f64; W],
    x: &[[[f64; W]; 4]; CG],
    k0: usize,
    mut l0: [f64; W],
    mut l1: [f64; W],
    part: &mut [[[[f64; 4]; 4]; CG]],
) {
    let kmax = part.len() - 1;
    let mut k = k0;
    loop {
        anal_acc::<CG>(&mut part[k], &l0, x);
        if k == kmax {
            break;
        }
        step(rec[k], t, &mut l0, &mut l1);
        k += 1;
    }
}

/// Lanes whose λ is below 2^-150 carry a binary exponent in steps of 2^300 (legendre.rs
/// `Scaled`) and contribute nothing. This runs the recurrence on all W lanes until every
/// lane is representable, calling `visit(k, λ_k)` (unrepresentable lanes zeroed) whenever a
/// lane contributes, and rescales a lane when it passes 2^150 (the recurrence grows by at
/// most |a| + |b| + 1 ≲ 2^16 per step, checked every four steps, far inside the 2^873 of
/// headroom). Returns the step
/// reached and the state (λ_k, λ_{k−1}), or None if the column ends first.
#[inline(always)]
fn scaled_phase(
    rec: &[[f64; 2]],
    t: &[f64; W],
    seeds: &[Scaled; W],
    lam0: f64,
    kmax: usize,
    mut visit: impl FnMut(usize, &[f64; W]),
) -> Option<(usize, [f64; W], [f64; W])> {
    let mut l0 = seeds.map(|s| s.mant * lam0);
    let mut l1 = [0.0; W];
    let mut e = seeds.map(|s| s.exp);
    let mut mask = e.map(|x| if x == 0 { 1.0 } else { 0.0 });
    let down = 2f64.powi(-300);
    let mut k = 0;
    loop {
        if e.iter().all(|&x| x == 0) {
            return Some((k, l0, l1));
        }
        // four steps between checks: a lane found representable late has lost
        // contributions below 2^-150 · 2^64, far under rounding
        let active = mask.iter().any(|&v| v != 0.0);
        for _ in 0..4 {
            if active {
                let mut v = [0.0; W];
                for w in 0..W {
                    v[w] = l0[w] * mask[w];
                }
                visit(k, &v);
            }
            if k == kmax {
                return None;
            }
            step(rec[k], t, &mut l0, &mut l1);
            k += 1;
        }
        for w in 0..W {
            if e[w] < 0 && l0[w].abs() > 1.427_247_692_705_959_9e45 {
                l0[w] *= down;
                l1[w] *= down;
                e[w] += 1;
                if e[w] == 0 {
                    mask[w] = 1.0;
                }
            }
        }
    }
}

/// A plan's work array on loan ([`ShtPlan::work`]); back to the plan's pool when dropped,
/// unless longer than [`WORK_KEEP_LEN`].
struct Work<'a> {
    plan: &'a ShtPlan,
    buf: Vec<f64>,
}

impl Drop for Work<'_> {
    fn drop(&mut self) {
        if self.buf.len() <= WORK_KEEP_LEN {
            let buf = std::mem::take(&mut self.buf);
            self.plan.work.lock().unwrap_or_else(|e| e.into_inner()).push(buf);
        }
    }
}

impl std::ops::Deref for Work<'_> {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        &self.buf
    }
}

impl std::ops::DerefMut for Work<'_> {
    fn deref_mut(&mut self) -> &mut [f64] {
        &mut self.buf
    }
}

/// pulp entry points: the chunk bodies compiled for the best SIMD level of the machine.
struct SynthChunk<'a> {
    plan: &'a ShtPlan,
    chunk: usize,
    out: SharedOut,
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

struct PlmBuild<'a> {
    plan: &'a ShtPlan,
}

impl pulp::WithSimd for PlmBuild<'_> {
    type Output = (Vec<f64>, Vec<usize>);
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Self::Output {
        self.plan.plm_values()
    }
}

struct AnalChunk<'a> {
    plan: &'a ShtPlan,
    chunk: usize,
    g: &'a [f64],
    c: usize,
    out: SharedOut,
}

impl pulp::WithSimd for AnalChunk<'_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        self.plan
            .anal_chunk(self.chunk, self.g, self.c, self.out)
    }
}

/// Where a block's analysis inputs lie in `g` (the Fourier coefficients of one order, `stride`
/// values per ring, a ring of zeros last): lane w reads the north ring `rings[0][w]` and the
/// south ring `rings[1][w]`, channel ch at ring · `stride` + `off` + 2 ch.
struct BlockInputs<'a> {
    g: &'a [f64],
    rings: &'a [[usize; W]; 2],
    stride: usize,
    off: usize,
}

/// One block's state in [`ShtPlan::anal_groups`]: t = z² of its lanes, (λ_k, λ_{k−1}) and
/// its inputs [channel][q][lane] ([`ShtPlan::block_inputs`]), in this order
/// ([`avx2::anal_group`] reads it by offset).
#[derive(Clone, Copy)]
#[repr(C)]
struct GroupBlock<const CG: usize> {
    t: [f64; W],
    lam: [[f64; W]; 2],
    x: [[[f64; W]; 4]; CG],
}

/// [`ShtPlan::ring_offsets`]: per pair, the starts of its north and south rings' rows of
/// `row` = 2 (l_max + 1) values per channel, for c channels.
struct RingOffsets {
    c: usize,
    row: usize,
    of: Vec<[usize; 2]>,
}

/// An output written by the chunks of orders in parallel: the coefficients (n, c) of
/// analysis, or the Fourier coefficients of synthesis. Chunk j writes only the entries of its
/// own orders m ∈ 16j..16j+16 (l(l+1) ± m, or the (A_m, B_m) of each ring), so no two tasks
/// write the same element.
#[derive(Clone, Copy)]
struct SharedOut {
    ptr: *mut f64,
    len: usize,
}

// SAFETY: the pointer is only written through `write`, at indices that one task owns (see
// the type's docs); the borrow of the slice it came from outlives the tasks.
unsafe impl Send for SharedOut {}
unsafe impl Sync for SharedOut {}

impl SharedOut {
    /// # Safety
    /// No other task may read or write index `i` concurrently.
    #[inline(always)]
    unsafe fn write(self, i: usize, v: f64) {
        assert!(i < self.len);
        // SAFETY: in bounds (asserted); exclusive by the caller's contract.
        unsafe { *self.ptr.add(i) = v };
    }

    /// Entries i..i + v.len() from `v`.
    ///
    /// # Safety
    /// As [`Self::write`], for each.
    #[inline(always)]
    unsafe fn write_slice(self, i: usize, v: &[f64]) {
        assert!(i + v.len() <= self.len);
        // SAFETY: in bounds (asserted); exclusive by the caller's contract; `v` is another
        // array (a task's own buffer).
        unsafe { std::ptr::copy_nonoverlapping(v.as_ptr(), self.ptr.add(i), v.len()) };
    }

    /// Entries i and i + 1.
    ///
    /// # Safety
    /// As [`Self::write`], for both.
    #[inline(always)]
    unsafe fn write2(self, i: usize, a: f64, b: f64) {
        assert!(i + 1 < self.len);
        // SAFETY: in bounds (asserted); exclusive by the caller's contract.
        unsafe {
            *self.ptr.add(i) = a;
            *self.ptr.add(i + 1) = b;
        }
    }
}

/// `f(i, state)` for the tasks i in 0..n: on the calling thread for one thread (no pool
/// hand-off), else in the pool of `threads`. `init` makes the work space `state`, once per
/// worker; a task's result may not depend on what an earlier task left in it.
fn for_tasks<T>(threads: Threads, n: usize, init: impl Fn() -> T + Sync + Send, f: impl Fn(usize, &mut T) + Sync + Send) {
    if threads.resolve() <= 1 {
        let mut state = init();
        (0..n).for_each(|i| f(i, &mut state));
    } else {
        install(threads, || (0..n).into_par_iter().for_each_init(&init, |state, i| f(i, state)));
    }
}

/// The half spectrum (n/2 + 1) of one ring from its Fourier coefficients `f` = (A_m, B_m),
/// m = 0..=l_max: X_b = Σ_{m ≡ ±b (mod n)} of ½ (A_m − i B_m) e^{imφ0} (its conjugate for
/// m ≡ −b), the terms m ≥ n/2 folded (aliased) onto the ring's n frequencies. Where
/// n > 2 l_max nothing folds and each X_m has one term.
#[inline(always)]
fn ring_spectrum(f: &[f64], phases: Option<&[Complex<f64>]>, n: usize, spec: &mut [Complex<f64>]) {
    let l_max = f.len() / 2 - 1;
    let term = |m: usize| {
        let x = Complex::new(f[2 * m], -f[2 * m + 1]);
        match phases {
            None => x,
            Some(ph) => x * ph[m],
        }
    };
    if 2 * l_max < n {
        spec[0] = Complex::new(term(0).re, 0.0);
        match phases {
            None => {
                for (s, x) in spec[1..=l_max].iter_mut().zip(f[2..].chunks_exact(2)) {
                    *s = Complex::new(x[0] * 0.5, -x[1] * 0.5);
                }
            }
            Some(_) => {
                for (m, s) in spec[1..=l_max].iter_mut().enumerate() {
                    *s = term(m + 1) * 0.5;
                }
            }
        }
        spec[l_max + 1..].fill(Complex::new(0.0, 0.0));
        return;
    }
    spec.fill(Complex::new(0.0, 0.0));
    // b = m mod n, kept by increments
    let mut b = 0;
    for m in 0..=l_max {
        if m > 0 {
            b += 1;
            if b == n {
                b = 0;
            }
        }
        let x = term(m);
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
}

/// [`ring_spectrum`] into lane l of `spec` (n/2 + 1 values), directly where nothing folds
/// and φ0 = 0 (the same values), else through `one`.
#[inline(always)]
fn lane_spectrum(
    f: &[f64],
    phases: Option<&[Complex<f64>]>,
    n: usize,
    spec: &mut [Z],
    l: usize,
    one: &mut Vec<Complex<f64>>,
) {
    let l_max = f.len() / 2 - 1;
    if 2 * l_max < n && phases.is_none() {
        spec[0].re[l] = f[0];
        spec[0].im[l] = 0.0;
        for (s, x) in spec[1..=l_max].iter_mut().zip(f[2..].chunks_exact(2)) {
            s.re[l] = x[0] * 0.5;
            s.im[l] = -x[1] * 0.5;
        }
        for s in &mut spec[l_max + 1..] {
            s.re[l] = 0.0;
            s.im[l] = 0.0;
        }
        return;
    }
    one.resize(n / 2 + 1, Complex::new(0.0, 0.0));
    ring_spectrum(f, phases, n, one);
    for (s, o) in spec.iter_mut().zip(one.iter()) {
        s.re[l] = o.re;
        s.im[l] = o.im;
    }
}

/// A ring's part of analysis step 1 for channel k: from its spectrum Z (n/2 + 1 values of
/// its real FFT of length n), $S_m = e^{-im\phi_0} Z_{m \bmod n}$ (Z_{n−b} conjugated past
/// n/2) times the ring weight, into `out` as [m / M_CHUNK][m mod M_CHUNK][channel][re, −im],
/// the runs of M_CHUNK orders `chunk_stride` apart (M_CHUNK · 2c: one row [m][channel]).
#[allow(clippy::too_many_arguments)]
fn ring_fourier(
    out: &mut [f64],
    chunk_stride: usize,
    spec: &[Complex<f64>],
    n: usize,
    k: usize,
    c: usize,
    wr: f64,
    phases: Option<&[Complex<f64>]>,
    l_max: usize,
) {
    let at = |m: usize| (m / M_CHUNK) * chunk_stride + (m % M_CHUNK) * 2 * c + 2 * k;
    if 2 * l_max < n && phases.is_none() {
        // nothing folds and φ0 = 0: S_m = Z_m, in runs of M_CHUNK orders
        for m0 in (0..=l_max).step_by(M_CHUNK) {
            let run = &spec[m0..=l_max.min(m0 + M_CHUNK - 1)];
            let o = &mut out[at(m0)..][..2 * c * (run.len() - 1) + 2];
            for (i, z) in run.iter().enumerate() {
                o[2 * c * i] = wr * z.re;
                o[2 * c * i + 1] = -wr * z.im;
            }
        }
        out[at(0) + 1] = 0.0;
        return;
    }
    // b = m mod n, kept by increments (a division per m costs more than the rest)
    let mut b = 0;
    for m in 0..=l_max {
        if m > 0 {
            b += 1;
            if b == n {
                b = 0;
            }
        }
        // S_m = Σ_j f_j e^{-i m φ_j} = e^{-i m φ0} Z_b
        let zb = if 2 * b <= n {
            spec[b]
        } else {
            spec[n - b].conj()
        };
        let s = match &phases {
            None => zb,
            Some(ph) => zb * ph[m].conj(),
        };
        let o = at(m);
        out[o] = wr * s.re;
        out[o + 1] = if m == 0 { 0.0 } else { -wr * s.im };
    }
}

/// $e^{im\phi_0}$ for m = 0..=l_max (None where φ0 = 0): one `sin_cos` per 16 m times a
/// table of $e^{id\phi_0}$, d < 16, so the error stays at a few ulp.
fn ring_phases(phi0: f64, l_max: usize) -> Option<Vec<Complex<f64>>> {
    if phi0 == 0.0 {
        return None;
    }
    let tw: Vec<Complex<f64>> = (0..M_CHUNK)
        .map(|d| {
            let (s, c) = (d as f64 * phi0).sin_cos();
            Complex::new(c, s)
        })
        .collect();
    let mut out = Vec::with_capacity(l_max + 1);
    for m0 in (0..=l_max).step_by(M_CHUNK) {
        let (s, c) = (m0 as f64 * phi0).sin_cos();
        let base = Complex::new(c, s);
        for d in 0..M_CHUNK.min(l_max + 1 - m0) {
            out.push(base * tw[d]);
        }
    }
    Some(out)
}

/// Up to this l_max (coefficients ≤ 200 KB, in L2), [`MMajor::new`] copies one channel
/// order by order.
const MMAJOR_BY_ORDER: usize = 160;

/// The coefficients (n, c) of the orders m0..m1 (one chunk) regrouped by order: for each m,
/// (c_{l,m}) and (c_{l,−m}) for l = m..=l_max as [l − m][channel], then two degrees of zeros
/// (read by the x² table). Built by the chunk's own task in one pass over the degrees: each
/// degree's orders ±(m0..m1) are contiguous in the flat index, so every cache line read is
/// used whole, and the regrouped rows (16 (L+3) c values each way) stay in L2 for the
/// columns that read them.
struct MMajor {
    m0: usize,
    pos: Vec<f64>,
    neg: Vec<f64>,
    /// start of row m0 + i, i = 0..=m1 − m0
    offs: Vec<usize>,
}

impl MMajor {
    fn new(l_max: usize, c: usize, coeffs: &[f64], m0: usize, m1: usize) -> Self {
        let mut offs = Vec::with_capacity(m1 - m0 + 1);
        let mut o = 0;
        for m in m0..m1 {
            offs.push(o);
            o += (l_max + 3 - m) * c;
        }
        offs.push(o);
        let (mut pos, mut neg) = (vec![0.0; o], vec![0.0; o]);
        if c == 1 && l_max <= MMAJOR_BY_ORDER {
            // small and one channel: the coefficients are in cache, so order by order, each row
            // written in turn (the degree-by-degree walk below scatters its stores)
            for m in m0..m1 {
                let o = offs[m - m0];
                let len = l_max + 1 - m;
                let (p, q) = (&mut pos[o..o + len], &mut neg[o..o + len]);
                // base = l (l + 1), l = m + j
                let mut base = m * (m + 1);
                for j in 0..len {
                    p[j] = coeffs[base + m];
                    if m > 0 {
                        q[j] = coeffs[base - m];
                    }
                    base += 2 * (m + j + 1);
                }
            }
            return MMajor { m0, pos, neg, offs };
        }
        for l in m0..=l_max {
            let base = l * (l + 1);
            let mhi = m1.min(l + 1);
            // the degrees are ~2l values apart, past the hardware prefetchers' reach: fetch
            // the orders ±m0 of degree l + 8 ahead (a hint only; no effect on the values)
            let ahead = base + 16 * l + 72;
            for d in [0, 8, 15] {
                prefetch(coeffs, (ahead + m0 + d) * c);
                prefetch(coeffs, (ahead - (m0 + d).min(l + 8)) * c);
            }
            if c == 1 {
                // (one channel: no loop over channels, which costs more than the copy)
                for m in m0..mhi {
                    let i = offs[m - m0] + l - m;
                    pos[i] = coeffs[base + m];
                    neg[i] = if m > 0 { coeffs[base - m] } else { 0.0 };
                }
                continue;
            }
            for m in m0..mhi {
                let i = offs[m - m0] + (l - m) * c;
                // (element loops: copy_from_slice calls memmove, slow for few channels)
                for k in 0..c {
                    pos[i + k] = coeffs[(base + m) * c + k];
                }
                if m > 0 {
                    for k in 0..c {
                        neg[i + k] = coeffs[(base - m) * c + k];
                    }
                }
            }
        }
        MMajor { m0, pos, neg, offs }
    }

    /// Row m: (positive, negative order), each [l − m][channel] for l = m..=l_max + 2.
    fn row(&self, m: usize) -> (&[f64], &[f64]) {
        let r = self.offs[m - self.m0]..self.offs[m - self.m0 + 1];
        (&self.pos[r.clone()], &self.neg[r])
    }
}

/// A hint to fetch the cache line of `v[i]` (nothing where i is out of range or the target
/// has no prefetch instruction).
#[inline(always)]
fn prefetch(v: &[f64], i: usize) {
    #[cfg(target_arch = "x86_64")]
    if i < v.len() {
        // SAFETY: prefetching an in-bounds address has no effect on memory.
        unsafe {
            std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(v.as_ptr().add(i).cast())
        };
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (v, i);
}

/// Fixed-order sum of four lanes, identical for every call.
#[inline(always)]
fn hsum4(v: &[f64; 4]) -> f64 {
    (v[0] + v[2]) + (v[1] + v[3])
}

/// The kernels above in AVX2 + FMA intrinsics, chosen at run time (LLVM turns the portable
/// `[f64; 8]` loops into 128-bit operations with stack spills). Same operations in the same
/// order, so the same bits.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{BlockInputs, W};
    use std::arch::x86_64::*;

    // (the plan runs these where crate::fft::simd_levels() finds AVX2 and FMA)

    /// Keeps the code that computes `a` and `b` before the memory reads that follow: an
    /// empty `asm` block that takes both in registers and may read memory, which the
    /// compiler's scheduler does not reorder. Its only effect is on the order of the
    /// instructions.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn issued_first(a: &mut __m256d, b: &mut __m256d) {
        // SAFETY: the block is empty: it changes no register, flag or memory.
        unsafe { std::arch::asm!("/* {0} {1} */", inout(ymm_reg) *a, inout(ymm_reg) *b, options(nostack, preserves_flags)) };
    }

    /// The W = 8 lanes of `v` as two ymm halves.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn halves(v: &[f64; W]) -> (__m256d, __m256d) {
        // SAFETY: `v` holds 8 values; loadu has no alignment needs.
        unsafe { (_mm256_loadu_pd(v.as_ptr()), _mm256_loadu_pd(v.as_ptr().add(4))) }
    }

    /// [`super::synth_kernel`]: the two four-lane halves of the block share each broadcast.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA ([`crate::fft::simd_levels`]).
    #[allow(clippy::too_many_arguments)]
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn synth<const CG: usize>(
        rec: &[[f64; 2]],
        coef: &[[[f64; 4]; CG]],
        t: &[f64; W],
        k0: usize,
        l0: &[f64; W],
        l1: &[f64; W],
        acc: &mut [[[f64; W]; 4]; CG],
    ) {
        let kmax = coef.len() - 1;
        assert!(k0 <= kmax && rec.len() >= kmax);
        const { assert!(W == 8) };
        let cp = coef.as_ptr() as *const f64;
        let rp = rec.as_ptr() as *const f64;
        // SAFETY: every lane array holds W = 8 values; coef has kmax + 1 rows of 4 CG values
        // and rec at least kmax rows of 2 (asserted above).
        unsafe {
            let (ta, tb) = halves(t);
            let (mut p0a, mut p0b) = halves(l0);
            let (mut p1a, mut p1b) = halves(l1);
            let mut a = [[[_mm256_setzero_pd(); 2]; 4]; CG];
            for g in 0..CG {
                for q in 0..4 {
                    a[g][q] = [
                        _mm256_loadu_pd(acc[g][q].as_ptr()),
                        _mm256_loadu_pd(acc[g][q].as_ptr().add(4)),
                    ];
                }
            }
            for k in k0..kmax {
                // the recurrence's step first: it is the loop's critical path (an FMA's
                // latency per step), and an out-of-order core that issues the oldest ready
                // operation first would otherwise queue it behind the step's 8 CG sums
                let r = rp.add(2 * k);
                let (ra, rb) = (_mm256_broadcast_sd(&*r), _mm256_broadcast_sd(&*r.add(1)));
                let mut na = _mm256_fmadd_pd(_mm256_fmadd_pd(ra, ta, rb), p0a, p1a);
                let mut nb = _mm256_fmadd_pd(_mm256_fmadd_pd(ra, tb, rb), p0b, p1b);
                issued_first(&mut na, &mut nb);
                let cf = cp.add(k * 4 * CG);
                for g in 0..CG {
                    for q in 0..4 {
                        let c = _mm256_broadcast_sd(&*cf.add(g * 4 + q));
                        a[g][q][0] = _mm256_fmadd_pd(p0a, c, a[g][q][0]);
                        a[g][q][1] = _mm256_fmadd_pd(p0b, c, a[g][q][1]);
                    }
                }
                p1a = p0a;
                p1b = p0b;
                p0a = na;
                p0b = nb;
            }
            let cf = cp.add(kmax * 4 * CG);
            for g in 0..CG {
                for q in 0..4 {
                    let c = _mm256_broadcast_sd(&*cf.add(g * 4 + q));
                    _mm256_storeu_pd(acc[g][q].as_mut_ptr(), _mm256_fmadd_pd(p0a, c, a[g][q][0]));
                    _mm256_storeu_pd(
                        acc[g][q].as_mut_ptr().add(4),
                        _mm256_fmadd_pd(p0b, c, a[g][q][1]),
                    );
                }
            }
        }
    }

    /// [`super::synth_table_kernel`]: degrees two at a time (even, odd), the two halves of
    /// the block sharing each broadcast.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA ([`crate::fft::simd_levels`]).
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn synth_table<const CG: usize>(
        tab: &[f64],
        coeffs: (&[f64], &[f64]),
        ch0: usize,
        c: usize,
        acc: &mut [[[f64; W]; 4]; CG],
    ) {
        const { assert!(W == 8) };
        let len = tab.len() / W;
        let (cpos, cneg) = coeffs;
        assert!(ch0 + CG <= c && cpos.len() >= len * c && cneg.len() >= len * c);
        let (tp, pp, np) = (tab.as_ptr(), cpos.as_ptr(), cneg.as_ptr());
        // SAFETY: tab holds len rows of W values, cpos and cneg len rows of c (asserted).
        unsafe {
            let mut a = [[[_mm256_setzero_pd(); 2]; 4]; CG];
            // degree j into the sums q, q + 1 (q = 0 for even j, 2 for odd: constant in
            // each unrolled half, so the sums stay in registers)
            #[inline(always)]
            unsafe fn one<const CG: usize, const Q: usize>(
                a: &mut [[[__m256d; 2]; 4]; CG],
                tp: *const f64,
                pp: *const f64,
                np: *const f64,
                j: usize,
                ch0: usize,
                c: usize,
            ) {
                // SAFETY: as in the caller.
                unsafe {
                    let (pa, pb) = (_mm256_loadu_pd(tp.add(j * W)), _mm256_loadu_pd(tp.add(j * W + 4)));
                    for g in 0..CG {
                        let cr = _mm256_broadcast_sd(&*pp.add(j * c + ch0 + g));
                        let ci = _mm256_broadcast_sd(&*np.add(j * c + ch0 + g));
                        a[g][Q][0] = _mm256_fmadd_pd(pa, cr, a[g][Q][0]);
                        a[g][Q][1] = _mm256_fmadd_pd(pb, cr, a[g][Q][1]);
                        a[g][Q + 1][0] = _mm256_fmadd_pd(pa, ci, a[g][Q + 1][0]);
                        a[g][Q + 1][1] = _mm256_fmadd_pd(pb, ci, a[g][Q + 1][1]);
                    }
                }
            }
            let mut j = 0;
            while j + 1 < len {
                one::<CG, 0>(&mut a, tp, pp, np, j, ch0, c);
                one::<CG, 2>(&mut a, tp, pp, np, j + 1, ch0, c);
                j += 2;
            }
            if j < len {
                one::<CG, 0>(&mut a, tp, pp, np, j, ch0, c);
            }
            for g in 0..CG {
                for q in 0..4 {
                    _mm256_storeu_pd(acc[g][q].as_mut_ptr(), a[g][q][0]);
                    _mm256_storeu_pd(acc[g][q].as_mut_ptr().add(4), a[g][q][1]);
                }
            }
        }
    }

    /// [`super::ShtPlan::block_inputs`] with odd = 1, built in registers: per channel, the
    /// lanes 0–3 and 4–7 of north + south (re, im) and north − south (re, im). The same
    /// sums as the scalar gather (same bits), without its stores and reloads.
    #[inline(always)]
    pub(super) unsafe fn gather<const CG: usize>(x: &BlockInputs<'_>) -> ([[__m256d; 4]; CG], [[__m256d; 4]; CG]) {
        let (stride, off) = (x.stride, x.off);
        assert!(x.rings.iter().flatten().all(|&r| r * stride + off + 2 * CG <= x.g.len()));
        let gp = x.g.as_ptr();
        let mut xa = [[_mm256_setzero_pd(); 4]; CG];
        let mut xb = [[_mm256_setzero_pd(); 4]; CG];
        // SAFETY: every read is within a ring's row of g (asserted above).
        unsafe {
            // lanes h..h+4 of ring set `s` for channel g: (re, im) pairs of lanes h, h + 2 in
            // one register and h + 1, h + 3 in the other, so that unpacking gives lane order
            let lanes = |s: usize, h: usize, g: usize| {
                let at = |w: usize| gp.add(x.rings[s][h + w] * stride + off + 2 * g);
                let a = _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(_mm_loadu_pd(at(0))), _mm_loadu_pd(at(2)));
                let b = _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(_mm_loadu_pd(at(1))), _mm_loadu_pd(at(3)));
                (_mm256_unpacklo_pd(a, b), _mm256_unpackhi_pd(a, b))
            };
            for g in 0..CG {
                for (h, xh) in [(0, &mut xa), (4, &mut xb)] {
                    let (nre, nim) = lanes(0, h, g);
                    let (sre, sim) = lanes(1, h, g);
                    xh[g] = [
                        _mm256_add_pd(nre, sre),
                        _mm256_add_pd(nim, sim),
                        _mm256_sub_pd(nre, sre),
                        _mm256_sub_pd(nim, sim),
                    ];
                }
            }
        }
        (xa, xb)
    }

    /// [`super::ShtPlan::block_inputs`] with odd = z, from [`gather`]: the same sums and
    /// products (the same bits).
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA ([`crate::fft::simd_levels`]).
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn inputs<const CG: usize>(x: &BlockInputs<'_>, z: &[f64; W]) -> [[[f64; W]; 4]; CG] {
        let mut out = [[[0.0; W]; 4]; CG];
        // SAFETY: `gather` checks its reads; every lane array holds 8 values.
        unsafe {
            let (xa, xb) = gather::<CG>(x);
            let (za, zb) = halves(z);
            for g in 0..CG {
                for q in 0..4 {
                    let (a, b) = if q < 2 {
                        (xa[g][q], xb[g][q])
                    } else {
                        (_mm256_mul_pd(za, xa[g][q]), _mm256_mul_pd(zb, xb[g][q]))
                    };
                    _mm256_storeu_pd(out[g][q].as_mut_ptr(), a);
                    _mm256_storeu_pd(out[g][q].as_mut_ptr().add(4), b);
                }
            }
        }
        out
    }

    /// [`super::anal_table_kernel`].
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA ([`crate::fft::simd_levels`]).
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn anal_table<const CG: usize, const FIRST: bool>(
        tab: &[f64],
        x: &BlockInputs<'_>,
        part: &mut [[[[f64; 4]; 2]; CG]],
    ) {
        const { assert!(W == 8) };
        let len = part.len();
        assert!(tab.len() >= len * W);
        let (tp, pp) = (tab.as_ptr(), part.as_mut_ptr() as *mut f64);
        // SAFETY: tab holds len rows of W values, part len rows of 8 CG (asserted); the
        // inputs' reads are checked by `gather`.
        unsafe {
            let (xa, xb) = gather::<CG>(x);
            // degree j from the inputs q, q + 1 (Q = 0 for even j, 2 for odd)
            // (FIRST: added to zero, part's old values unread)
            #[inline(always)]
            unsafe fn one<const CG: usize, const Q: usize, const FIRST: bool>(
                xa: &[[__m256d; 4]; CG],
                xb: &[[__m256d; 4]; CG],
                tp: *const f64,
                pp: *mut f64,
                j: usize,
            ) {
                // SAFETY: as in the caller.
                unsafe {
                    let (pa, pb) = (_mm256_loadu_pd(tp.add(j * W)), _mm256_loadu_pd(tp.add(j * W + 4)));
                    let row = pp.add(j * 8 * CG);
                    for g in 0..CG {
                        for h in 0..2 {
                            let ptr = row.add((g * 2 + h) * 4);
                            let old = if FIRST { _mm256_setzero_pd() } else { _mm256_loadu_pd(ptr) };
                            let v = _mm256_fmadd_pd(pa, xa[g][Q + h], old);
                            _mm256_storeu_pd(ptr, _mm256_fmadd_pd(pb, xb[g][Q + h], v));
                        }
                    }
                }
            }
            let mut j = 0;
            while j + 1 < len {
                one::<CG, 0, FIRST>(&xa, &xb, tp, pp, j);
                one::<CG, 2, FIRST>(&xa, &xb, tp, pp, j + 1);
                j += 2;
            }
            if j < len {
                one::<CG, 0, FIRST>(&xa, &xb, tp, pp, j);
            }
        }
    }

    /// [`super::anal_kernel`] (W = 8: two halves, summed into the four-lane partials) on the
    /// rows k0..k1 (k1 ≤ K + 1), returning the state (λ_{k1}, λ_{k1−1}) where k1 ≤ K.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA ([`crate::fft::simd_levels`]).
    #[allow(clippy::too_many_arguments)]
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn anal<const CG: usize>(
        rec: &[[f64; 2]],
        t: &[f64; W],
        x: &[[[f64; W]; 4]; CG],
        (k0, k1): (usize, usize),
        l0: &[f64; W],
        l1: &[f64; W],
        part: &mut [[[[f64; 4]; 4]; CG]],
    ) -> ([f64; W], [f64; W]) {
        const { assert!(W == 8) };
        let kmax = part.len() - 1;
        assert!(k0 <= k1 && k1 <= kmax + 1 && rec.len() >= kmax);
        let rp = rec.as_ptr() as *const f64;
        let pp = part.as_mut_ptr() as *mut f64;
        // SAFETY: all lane arrays hold W = 8 values; part has kmax + 1 rows of 16 CG values
        // and rec at least kmax rows of 2 (asserted above).
        unsafe {
            let (ta, tb) = halves(t);
            let (mut p0a, mut p0b) = halves(l0);
            let (mut p1a, mut p1b) = halves(l1);
            let mut xa = [[_mm256_setzero_pd(); 4]; CG];
            let mut xb = [[_mm256_setzero_pd(); 4]; CG];
            for g in 0..CG {
                for q in 0..4 {
                    xa[g][q] = _mm256_loadu_pd(x[g][q].as_ptr());
                    xb[g][q] = _mm256_loadu_pd(x[g][q].as_ptr().add(4));
                }
            }
            #[inline(always)]
            unsafe fn sums<const CG: usize>(row: *mut f64, p: (__m256d, __m256d), xa: &[[__m256d; 4]; CG], xb: &[[__m256d; 4]; CG]) {
                // SAFETY: the caller's row holds 16 CG values.
                unsafe {
                    for g in 0..CG {
                        for q in 0..4 {
                            let ptr = row.add((g * 4 + q) * 4);
                            let v = _mm256_fmadd_pd(p.0, xa[g][q], _mm256_loadu_pd(ptr));
                            _mm256_storeu_pd(ptr, _mm256_fmadd_pd(p.1, xb[g][q], v));
                        }
                    }
                }
            }
            for k in k0..k1.min(kmax) {
                // the recurrence's step first (as in `synth`: the critical path)
                let r = rp.add(2 * k);
                let (ra, rb) = (_mm256_broadcast_sd(&*r), _mm256_broadcast_sd(&*r.add(1)));
                let mut na = _mm256_fmadd_pd(_mm256_fmadd_pd(ra, ta, rb), p0a, p1a);
                let mut nb = _mm256_fmadd_pd(_mm256_fmadd_pd(ra, tb, rb), p0b, p1b);
                issued_first(&mut na, &mut nb);
                sums::<CG>(pp.add(k * 16 * CG), (p0a, p0b), &xa, &xb);
                p1a = p0a;
                p1b = p0b;
                p0a = na;
                p0b = nb;
            }
            if k1 > kmax {
                sums::<CG>(pp.add(kmax * 16 * CG), (p0a, p0b), &xa, &xb);
            }
            let mut state = ([0.0; W], [0.0; W]);
            _mm256_storeu_pd(state.0.as_mut_ptr(), p0a);
            _mm256_storeu_pd(state.0.as_mut_ptr().add(4), p0b);
            _mm256_storeu_pd(state.1.as_mut_ptr(), p1a);
            _mm256_storeu_pd(state.1.as_mut_ptr().add(4), p1b);
            state
        }
    }

    /// [`super::scaled_phase`] with the contributions kept in `visits` as (k, λ_k masked)
    /// rather than visited: the same operations lane by lane (the same bits), on two halves.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA ([`crate::fft::simd_levels`]).
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn scaled(
        rec: &[[f64; 2]],
        t: &[f64; W],
        seeds: &[super::Scaled; W],
        lam0: f64,
        kmax: usize,
        visits: &mut Vec<(usize, [f64; W])>,
    ) -> Option<(usize, [f64; W], [f64; W])> {
        const { assert!(W == 8) };
        assert!(rec.len() >= kmax);
        let rp = rec.as_ptr() as *const f64;
        // SAFETY: rec[k] is read for k < K only (asserted length); lane arrays hold 8 values.
        unsafe {
            let (ta, tb) = halves(t);
            let (mut l0a, mut l0b) = halves(&seeds.map(|s| s.mant * lam0));
            let (mut l1a, mut l1b) = (_mm256_setzero_pd(), _mm256_setzero_pd());
            // the binary exponents in steps of 2^300, as f64 (small integers: exact)
            let (mut ea, mut eb) = halves(&seeds.map(|s| s.exp as f64));
            let zero = _mm256_setzero_pd();
            let one = _mm256_set1_pd(1.0);
            let down = _mm256_set1_pd(2f64.powi(-300));
            let big = _mm256_set1_pd(1.427_247_692_705_959_9e45);
            let sign = _mm256_set1_pd(-0.0);
            let mut k = 0;
            loop {
                let (za, zb) = (_mm256_cmp_pd::<_CMP_EQ_OQ>(ea, zero), _mm256_cmp_pd::<_CMP_EQ_OQ>(eb, zero));
                if _mm256_movemask_pd(_mm256_and_pd(za, zb)) == 0xf {
                    let mut state = ([0.0; W], [0.0; W]);
                    _mm256_storeu_pd(state.0.as_mut_ptr(), l0a);
                    _mm256_storeu_pd(state.0.as_mut_ptr().add(4), l0b);
                    _mm256_storeu_pd(state.1.as_mut_ptr(), l1a);
                    _mm256_storeu_pd(state.1.as_mut_ptr().add(4), l1b);
                    return Some((k, state.0, state.1));
                }
                // the mask: 1 where the lane is representable (e = 0), else 0
                let (ma, mb) = (_mm256_and_pd(za, one), _mm256_and_pd(zb, one));
                let active = _mm256_movemask_pd(_mm256_or_pd(za, zb)) != 0;
                for _ in 0..4 {
                    if active {
                        let mut v = [0.0; W];
                        _mm256_storeu_pd(v.as_mut_ptr(), _mm256_mul_pd(l0a, ma));
                        _mm256_storeu_pd(v.as_mut_ptr().add(4), _mm256_mul_pd(l0b, mb));
                        visits.push((k, v));
                    }
                    if k == kmax {
                        return None;
                    }
                    let r = rp.add(2 * k);
                    let (ra, rb) = (_mm256_broadcast_sd(&*r), _mm256_broadcast_sd(&*r.add(1)));
                    let na = _mm256_fmadd_pd(_mm256_fmadd_pd(ra, ta, rb), l0a, l1a);
                    let nb = _mm256_fmadd_pd(_mm256_fmadd_pd(ra, tb, rb), l0b, l1b);
                    (l1a, l1b, l0a, l0b) = (l0a, l0b, na, nb);
                    k += 1;
                }
                // rescale where e < 0 and |λ_k| > 2^150
                let rescale = |e: __m256d, l0: __m256d| {
                    _mm256_and_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(e, zero), _mm256_cmp_pd::<_CMP_GT_OQ>(_mm256_andnot_pd(sign, l0), big))
                };
                let (ca, cb) = (rescale(ea, l0a), rescale(eb, l0b));
                l0a = _mm256_blendv_pd(l0a, _mm256_mul_pd(l0a, down), ca);
                l1a = _mm256_blendv_pd(l1a, _mm256_mul_pd(l1a, down), ca);
                ea = _mm256_add_pd(ea, _mm256_and_pd(ca, one));
                l0b = _mm256_blendv_pd(l0b, _mm256_mul_pd(l0b, down), cb);
                l1b = _mm256_blendv_pd(l1b, _mm256_mul_pd(l1b, down), cb);
                eb = _mm256_add_pd(eb, _mm256_and_pd(cb, one));
            }
        }
    }

    /// [`super::anal_visit`] of the kept contributions (k, λ_k masked) of a block with
    /// inputs `x`: the same products and sums (not fused), in the same order (the same bits).
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA ([`crate::fft::simd_levels`]).
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn replay<const CG: usize>(
        visits: &[(usize, [f64; W])],
        x: &[[[f64; W]; 4]; CG],
        part: &mut [[[[f64; 4]; 4]; CG]],
    ) {
        const { assert!(W == 8) };
        // SAFETY: every lane array holds 8 values, every row of part 16 CG (indexed, so
        // bounds-checked).
        unsafe {
            let mut xs = [[(_mm256_setzero_pd(), _mm256_setzero_pd()); 4]; CG];
            for g in 0..CG {
                for q in 0..4 {
                    xs[g][q] = halves(&x[g][q]);
                }
            }
            for (k, v) in visits {
                let (va, vb) = halves(v);
                let row = &mut part[*k];
                for g in 0..CG {
                    for q in 0..4 {
                        let p = row[g][q].as_mut_ptr();
                        let s = _mm256_add_pd(_mm256_mul_pd(va, xs[g][q].0), _mm256_mul_pd(vb, xs[g][q].1));
                        _mm256_storeu_pd(p, _mm256_add_pd(_mm256_loadu_pd(p), s));
                    }
                }
            }
        }
    }

    /// [`anal`] of a group of blocks at once from row k0 to K, degrees outer and blocks
    /// inner (ducc0's order): a row's sums stay in registers while the blocks' recurrences
    /// step in L1, two rows per pass over the group, which share each block's loads of t and
    /// of its inputs. Per row and four-lane sum the blocks' terms come in block order, lanes
    /// 0–3 before 4–7: the order of [`anal`] on one block after the other (the same bits).
    /// The rows k0..k1 (k1 ≤ K + 1); each block's `lam` goes from (λ_{k0}, λ_{k0−1}) to
    /// (λ_{k1}, λ_{k1−1}) where k1 ≤ K.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA ([`crate::fft::simd_levels`]).
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn anal_group<const CG: usize>(
        rec: &[[f64; 2]],
        blocks: &mut [super::GroupBlock<CG>],
        (k0, k1): (usize, usize),
        part: &mut [[[[f64; 4]; 4]; CG]],
    ) {
        const { assert!(W == 8) };
        let kmax = part.len() - 1;
        assert!(k0 < k1 && k1 <= kmax + 1 && rec.len() >= kmax);
        let rp = rec.as_ptr() as *const f64;
        let pp = part.as_mut_ptr() as *mut f64;
        // (the step past K, whose result is never read, multiplies by zero)
        let none = [0.0f64; 2];
        // a block's values: t at 0, λ_k at W, λ_{k−1} at 2 W, the inputs [channel][q][lane]
        // from 3 W (GroupBlock is repr(C))
        const T: usize = 0;
        const L0: usize = W;
        const L1: usize = 2 * W;
        const X: usize = 3 * W;
        // SAFETY: part has K + 1 rows of 16 CG values and rec at least K rows of 2 (asserted);
        // rows k and k + 1 < k1 ≤ K + 1 are read and written, and rec[k + 1] only where
        // k + 1 < K.
        unsafe {
            let mut k = k0;
            while k + 1 < k1 {
                let r0 = rp.add(2 * k);
                let r1 = if k + 1 < kmax { rp.add(2 * k + 2) } else { none.as_ptr() };
                let (ra0, rb0) = (_mm256_broadcast_sd(&*r0), _mm256_broadcast_sd(&*r0.add(1)));
                let (ra1, rb1) = (_mm256_broadcast_sd(&*r1), _mm256_broadcast_sd(&*r1.add(1)));
                let (row0, row1) = (pp.add(k * 16 * CG), pp.add((k + 1) * 16 * CG));
                let mut a0 = [[_mm256_setzero_pd(); 4]; CG];
                let mut a1 = [[_mm256_setzero_pd(); 4]; CG];
                for g in 0..CG {
                    for q in 0..4 {
                        a0[g][q] = _mm256_loadu_pd(row0.add((g * 4 + q) * 4));
                        a1[g][q] = _mm256_loadu_pd(row1.add((g * 4 + q) * 4));
                    }
                }
                for b in blocks.iter_mut() {
                    let bp = (b as *mut super::GroupBlock<CG>).cast::<f64>();
                    for h in [0, 4] {
                        let t = _mm256_loadu_pd(bp.add(T + h));
                        let la = _mm256_loadu_pd(bp.add(L0 + h));
                        let mut lb = _mm256_loadu_pd(bp.add(L1 + h));
                        for g in 0..CG {
                            for q in 0..4 {
                                let xq = _mm256_loadu_pd(bp.add(X + (g * 4 + q) * W + h));
                                a0[g][q] = _mm256_fmadd_pd(la, xq, a0[g][q]);
                            }
                        }
                        lb = _mm256_fmadd_pd(_mm256_fmadd_pd(ra0, t, rb0), la, lb);
                        for g in 0..CG {
                            for q in 0..4 {
                                let xq = _mm256_loadu_pd(bp.add(X + (g * 4 + q) * W + h));
                                a1[g][q] = _mm256_fmadd_pd(lb, xq, a1[g][q]);
                            }
                        }
                        let la = _mm256_fmadd_pd(_mm256_fmadd_pd(ra1, t, rb1), lb, la);
                        _mm256_storeu_pd(bp.add(L0 + h), la);
                        _mm256_storeu_pd(bp.add(L1 + h), lb);
                    }
                }
                for g in 0..CG {
                    for q in 0..4 {
                        _mm256_storeu_pd(row0.add((g * 4 + q) * 4), a0[g][q]);
                        _mm256_storeu_pd(row1.add((g * 4 + q) * 4), a1[g][q]);
                    }
                }
                k += 2;
            }
            if k < k1 {
                // the last row, and the step to λ_{k1} where k1 ≤ K (rec[k] exists: k < K)
                let row = pp.add(k * 16 * CG);
                let r0 = if k1 <= kmax { rp.add(2 * k) } else { none.as_ptr() };
                let (ra0, rb0) = (_mm256_broadcast_sd(&*r0), _mm256_broadcast_sd(&*r0.add(1)));
                let mut a0 = [[_mm256_setzero_pd(); 4]; CG];
                for g in 0..CG {
                    for q in 0..4 {
                        a0[g][q] = _mm256_loadu_pd(row.add((g * 4 + q) * 4));
                    }
                }
                for b in blocks.iter_mut() {
                    let bp = (b as *mut super::GroupBlock<CG>).cast::<f64>();
                    for h in [0, 4] {
                        let la = _mm256_loadu_pd(bp.add(L0 + h));
                        for g in 0..CG {
                            for q in 0..4 {
                                let xq = _mm256_loadu_pd(bp.add(X + (g * 4 + q) * W + h));
                                a0[g][q] = _mm256_fmadd_pd(la, xq, a0[g][q]);
                            }
                        }
                        if k1 <= kmax {
                            let t = _mm256_loadu_pd(bp.add(T + h));
                            let lb = _mm256_loadu_pd(bp.add(L1 + h));
                            let n = _mm256_fmadd_pd(_mm256_fmadd_pd(ra0, t, rb0), la, lb);
                            _mm256_storeu_pd(bp.add(L0 + h), n);
                            _mm256_storeu_pd(bp.add(L1 + h), la);
                        }
                    }
                }
                for g in 0..CG {
                    for q in 0..4 {
                        _mm256_storeu_pd(row.add((g * 4 + q) * 4), a0[g][q]);
                    }
                }
            }
        }
    }

    /// [`anal`] of two blocks at once, both from k = 0 with λ_{−1} = 0: per k and four-lane
    /// sum the first block's terms (lanes 0–3, 4–7), then the second's, the order of [`anal`]
    /// on one block after the other (the same bits). The rows of partial sums, which outgrow
    /// L1 at low m (128 CG bytes per k), are read and written once per two blocks; the
    /// inputs, which no longer fit in registers, are read from memory (L1).
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA ([`crate::fft::simd_levels`]).
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn anal2<const CG: usize>(
        rec: &[[f64; 2]],
        t: [&[f64; W]; 2],
        x: [&[[[f64; W]; 4]; CG]; 2],
        l0: &[[f64; W]; 2],
        part: &mut [[[[f64; 4]; 4]; CG]],
    ) {
        const { assert!(W == 8) };
        let kmax = part.len() - 1;
        assert!(rec.len() >= kmax);
        let rp = rec.as_ptr() as *const f64;
        let pp = part.as_mut_ptr() as *mut f64;
        let xp = [x[0].as_ptr() as *const f64, x[1].as_ptr() as *const f64];
        // SAFETY: as in `anal`; each x[b] holds 32 CG values.
        unsafe {
            let t = [halves(t[0]), halves(t[1])];
            let mut p0 = [halves(&l0[0]), halves(&l0[1])];
            let mut p1 = [(_mm256_setzero_pd(), _mm256_setzero_pd()); 2];
            #[inline(always)]
            unsafe fn sums<const CG: usize>(row: *mut f64, p: &[(__m256d, __m256d); 2], xp: &[*const f64; 2]) {
                // SAFETY: the caller's row holds 16 CG values, each xp[b] 32 CG.
                unsafe {
                    for g in 0..CG {
                        for q in 0..4 {
                            let ptr = row.add((g * 4 + q) * 4);
                            let mut v = _mm256_loadu_pd(ptr);
                            for (b, pb) in p.iter().enumerate() {
                                let xq = xp[b].add((g * 4 + q) * W);
                                v = _mm256_fmadd_pd(pb.0, _mm256_loadu_pd(xq), v);
                                v = _mm256_fmadd_pd(pb.1, _mm256_loadu_pd(xq.add(4)), v);
                            }
                            _mm256_storeu_pd(ptr, v);
                        }
                    }
                }
            }
            for k in 0..kmax {
                let r = rp.add(2 * k);
                let (ra, rb) = (_mm256_broadcast_sd(&*r), _mm256_broadcast_sd(&*r.add(1)));
                let mut n = [(_mm256_setzero_pd(), _mm256_setzero_pd()); 2];
                for b in 0..2 {
                    n[b].0 = _mm256_fmadd_pd(_mm256_fmadd_pd(ra, t[b].0, rb), p0[b].0, p1[b].0);
                    n[b].1 = _mm256_fmadd_pd(_mm256_fmadd_pd(ra, t[b].1, rb), p0[b].1, p1[b].1);
                }
                sums::<CG>(pp.add(k * 16 * CG), &p0, &xp);
                p1 = p0;
                p0 = n;
            }
            sums::<CG>(pp.add(kmax * 16 * CG), &p0, &xp);
        }
    }
}

/// The synthesis kernels on AVX-512: [`avx2`]'s with the W = 8 lanes of a block in one
/// register instead of two halves. Each lane computes the same fused operations in the same
/// order, so the same bits; on CPUs whose FMA units are 512 bits wide (AMD Zen 5, Intel
/// server cores) half the instructions and twice the throughput.
#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::W;
    use std::arch::x86_64::*;

    // (the plan runs these where crate::fft::simd_levels() finds AVX-512F, AVX2 and FMA)

    /// [`super::synth_kernel`].
    ///
    /// # Safety
    /// The CPU must have AVX-512F, AVX2 and FMA ([`crate::fft::simd_levels`]).
    #[target_feature(enable = "avx512f,avx2,fma")]
    pub unsafe fn synth<const CG: usize>(
        rec: &[[f64; 2]],
        coef: &[[[f64; 4]; CG]],
        t: &[f64; W],
        k0: usize,
        l0: &[f64; W],
        l1: &[f64; W],
        acc: &mut [[[f64; W]; 4]; CG],
    ) {
        let kmax = coef.len() - 1;
        assert!(k0 <= kmax && rec.len() >= kmax);
        const { assert!(W == 8) };
        let cp = coef.as_ptr() as *const f64;
        let rp = rec.as_ptr() as *const f64;
        // SAFETY: every lane array holds W = 8 values; coef has kmax + 1 rows of 4 CG values
        // and rec at least kmax rows of 2 (asserted above).
        unsafe {
            let tv = _mm512_loadu_pd(t.as_ptr());
            let mut p0 = _mm512_loadu_pd(l0.as_ptr());
            let mut p1 = _mm512_loadu_pd(l1.as_ptr());
            let mut a = [[_mm512_setzero_pd(); 4]; CG];
            for g in 0..CG {
                for q in 0..4 {
                    a[g][q] = _mm512_loadu_pd(acc[g][q].as_ptr());
                }
            }
            for k in k0..kmax {
                let cf = cp.add(k * 4 * CG);
                for g in 0..CG {
                    for q in 0..4 {
                        a[g][q] = _mm512_fmadd_pd(p0, _mm512_set1_pd(*cf.add(g * 4 + q)), a[g][q]);
                    }
                }
                let r = rp.add(2 * k);
                let n = _mm512_fmadd_pd(_mm512_fmadd_pd(_mm512_set1_pd(*r), tv, _mm512_set1_pd(*r.add(1))), p0, p1);
                p1 = p0;
                p0 = n;
            }
            let cf = cp.add(kmax * 4 * CG);
            for g in 0..CG {
                for q in 0..4 {
                    let v = _mm512_fmadd_pd(p0, _mm512_set1_pd(*cf.add(g * 4 + q)), a[g][q]);
                    _mm512_storeu_pd(acc[g][q].as_mut_ptr(), v);
                }
            }
        }
    }

    /// [`synth`] of two blocks at once, both from k = 0 with λ_{−1} = 0 (the lanes of each
    /// compute what [`synth`] does, so the same bits): their two recurrences interleave.
    ///
    /// # Safety
    /// The CPU must have AVX-512F, AVX2 and FMA ([`crate::fft::simd_levels`]).
    #[target_feature(enable = "avx512f,avx2,fma")]
    pub unsafe fn synth2<const CG: usize>(
        rec: &[[f64; 2]],
        coef: &[[[f64; 4]; CG]],
        t: [&[f64; W]; 2],
        l0: &[[f64; W]; 2],
        acc: &mut [[[[f64; W]; 4]; CG]; 2],
    ) {
        let kmax = coef.len() - 1;
        assert!(rec.len() >= kmax);
        const { assert!(W == 8) };
        let cp = coef.as_ptr() as *const f64;
        let rp = rec.as_ptr() as *const f64;
        // SAFETY: as in `synth`.
        unsafe {
            let tv = [_mm512_loadu_pd(t[0].as_ptr()), _mm512_loadu_pd(t[1].as_ptr())];
            let mut p0 = [_mm512_loadu_pd(l0[0].as_ptr()), _mm512_loadu_pd(l0[1].as_ptr())];
            let mut p1 = [_mm512_setzero_pd(); 2];
            let mut a = [[[_mm512_setzero_pd(); 4]; CG]; 2];
            for k in 0..kmax {
                let cf = cp.add(k * 4 * CG);
                for g in 0..CG {
                    for q in 0..4 {
                        let c = _mm512_set1_pd(*cf.add(g * 4 + q));
                        for h in 0..2 {
                            a[h][g][q] = _mm512_fmadd_pd(p0[h], c, a[h][g][q]);
                        }
                    }
                }
                let r = rp.add(2 * k);
                let (ra, rb) = (_mm512_set1_pd(*r), _mm512_set1_pd(*r.add(1)));
                for h in 0..2 {
                    let n = _mm512_fmadd_pd(_mm512_fmadd_pd(ra, tv[h], rb), p0[h], p1[h]);
                    p1[h] = p0[h];
                    p0[h] = n;
                }
            }
            let cf = cp.add(kmax * 4 * CG);
            for h in 0..2 {
                for g in 0..CG {
                    for q in 0..4 {
                        let v = _mm512_fmadd_pd(p0[h], _mm512_set1_pd(*cf.add(g * 4 + q)), a[h][g][q]);
                        _mm512_storeu_pd(acc[h][g][q].as_mut_ptr(), v);
                    }
                }
            }
        }
    }

    /// [`super::synth_table_kernel`]: degrees two at a time (even, odd).
    ///
    /// # Safety
    /// The CPU must have AVX-512F, AVX2 and FMA ([`crate::fft::simd_levels`]).
    #[target_feature(enable = "avx512f,avx2,fma")]
    pub unsafe fn synth_table<const CG: usize>(
        tab: &[f64],
        coeffs: (&[f64], &[f64]),
        ch0: usize,
        c: usize,
        acc: &mut [[[f64; W]; 4]; CG],
    ) {
        const { assert!(W == 8) };
        let len = tab.len() / W;
        let (cpos, cneg) = coeffs;
        assert!(ch0 + CG <= c && cpos.len() >= len * c && cneg.len() >= len * c);
        let (tp, pp, np) = (tab.as_ptr(), cpos.as_ptr(), cneg.as_ptr());
        // SAFETY: tab holds len rows of W values, cpos and cneg len rows of c (asserted).
        unsafe {
            let mut a = [[_mm512_setzero_pd(); 4]; CG];
            // degree j into the sums q, q + 1 (q = 0 for even j, 2 for odd)
            #[inline(always)]
            unsafe fn one<const CG: usize, const Q: usize>(
                a: &mut [[__m512d; 4]; CG],
                tp: *const f64,
                pp: *const f64,
                np: *const f64,
                j: usize,
                ch0: usize,
                c: usize,
            ) {
                // SAFETY: as in the caller.
                unsafe {
                    let p = _mm512_loadu_pd(tp.add(j * W));
                    for g in 0..CG {
                        a[g][Q] = _mm512_fmadd_pd(p, _mm512_set1_pd(*pp.add(j * c + ch0 + g)), a[g][Q]);
                        a[g][Q + 1] = _mm512_fmadd_pd(p, _mm512_set1_pd(*np.add(j * c + ch0 + g)), a[g][Q + 1]);
                    }
                }
            }
            let mut j = 0;
            while j + 1 < len {
                one::<CG, 0>(&mut a, tp, pp, np, j, ch0, c);
                one::<CG, 2>(&mut a, tp, pp, np, j + 1, ch0, c);
                j += 2;
            }
            if j < len {
                one::<CG, 0>(&mut a, tp, pp, np, j, ch0, c);
            }
            for g in 0..CG {
                for q in 0..4 {
                    _mm512_storeu_pd(acc[g][q].as_mut_ptr(), a[g][q]);
                }
            }
        }
    }

    /// [`super::anal_kernel`] with the 8 lanes of a block in one register. The four-lane
    /// partial sums of two q at once fill one register, [q | q + 1], and λ is spread as
    /// [λ0..4 | λ0..4] and [λ4..8 | λ4..8]. So each partial sum takes lanes 0–3, then lanes
    /// 4–7, as in [`super::avx2::anal`]: the same bits, with half the loads, stores and FMAs.
    ///
    /// # Safety
    /// The CPU must have AVX-512F, AVX2 and FMA ([`crate::fft::simd_levels`]).
    #[allow(clippy::too_many_arguments)]
    #[target_feature(enable = "avx512f,avx2,fma")]
    pub unsafe fn anal<const CG: usize>(
        rec: &[[f64; 2]],
        t: &[f64; W],
        x: &[[[f64; W]; 4]; CG],
        k0: usize,
        l0: &[f64; W],
        l1: &[f64; W],
        part: &mut [[[[f64; 4]; 4]; CG]],
    ) {
        const { assert!(W == 8) };
        let kmax = part.len() - 1;
        assert!(k0 <= kmax && rec.len() >= kmax);
        let rp = rec.as_ptr() as *const f64;
        let pp = part.as_mut_ptr() as *mut f64;
        // SAFETY: all lane arrays hold W = 8 values; part has kmax + 1 rows of 16 CG values
        // and rec at least kmax rows of 2 (asserted above).
        unsafe {
            let tv = _mm512_loadu_pd(t.as_ptr());
            let mut p0 = _mm512_loadu_pd(l0.as_ptr());
            let mut p1 = _mm512_loadu_pd(l1.as_ptr());
            let xs = pairs::<CG>(x);
            let mut k = k0;
            loop {
                accumulate::<CG>(pp.add(k * 16 * CG), p0, &xs);
                if k == kmax {
                    break;
                }
                let r = rp.add(2 * k);
                let n = _mm512_fmadd_pd(_mm512_fmadd_pd(_mm512_set1_pd(*r), tv, _mm512_set1_pd(*r.add(1))), p0, p1);
                p1 = p0;
                p0 = n;
                k += 1;
            }
        }
    }

    /// [`anal`] of two blocks at once, both from k = 0 with λ_{−1} = 0: per k the first
    /// block's terms, then the second's, the order of [`anal`] on one block after the other
    /// (the same bits). Two independent recurrences hide the latency of the FMAs.
    ///
    /// # Safety
    /// The CPU must have AVX-512F, AVX2 and FMA ([`crate::fft::simd_levels`]).
    #[target_feature(enable = "avx512f,avx2,fma")]
    pub unsafe fn anal2<const CG: usize>(
        rec: &[[f64; 2]],
        t: [&[f64; W]; 2],
        x: [&[[[f64; W]; 4]; CG]; 2],
        l0: &[[f64; W]; 2],
        part: &mut [[[[f64; 4]; 4]; CG]],
    ) {
        const { assert!(W == 8) };
        let kmax = part.len() - 1;
        assert!(rec.len() >= kmax);
        let rp = rec.as_ptr() as *const f64;
        let pp = part.as_mut_ptr() as *mut f64;
        // SAFETY: as in `anal`.
        unsafe {
            let tv = [_mm512_loadu_pd(t[0].as_ptr()), _mm512_loadu_pd(t[1].as_ptr())];
            let mut p0 = [_mm512_loadu_pd(l0[0].as_ptr()), _mm512_loadu_pd(l0[1].as_ptr())];
            let mut p1 = [_mm512_setzero_pd(); 2];
            let xs = [pairs::<CG>(x[0]), pairs::<CG>(x[1])];
            let mut k = 0;
            loop {
                let row = pp.add(k * 16 * CG);
                let (la, ha) = spread(p0[0]);
                let (lb, hb) = spread(p0[1]);
                for g in 0..CG {
                    for h in 0..2 {
                        let ptr = row.add(g * 16 + h * 8);
                        let v = _mm512_fmadd_pd(la, xs[0][g][h][0], _mm512_loadu_pd(ptr));
                        let v = _mm512_fmadd_pd(ha, xs[0][g][h][1], v);
                        let v = _mm512_fmadd_pd(lb, xs[1][g][h][0], v);
                        _mm512_storeu_pd(ptr, _mm512_fmadd_pd(hb, xs[1][g][h][1], v));
                    }
                }
                if k == kmax {
                    break;
                }
                let r = rp.add(2 * k);
                let (ra, rb) = (_mm512_set1_pd(*r), _mm512_set1_pd(*r.add(1)));
                for h in 0..2 {
                    let n = _mm512_fmadd_pd(_mm512_fmadd_pd(ra, tv[h], rb), p0[h], p1[h]);
                    p1[h] = p0[h];
                    p0[h] = n;
                }
                k += 1;
            }
        }
    }

    /// λ as [λ0..4 | λ0..4] and [λ4..8 | λ4..8].
    #[inline(always)]
    unsafe fn spread(p: __m512d) -> (__m512d, __m512d) {
        (_mm512_shuffle_f64x2::<0x44>(p, p), _mm512_shuffle_f64x2::<0xEE>(p, p))
    }

    /// A block's inputs per channel as [q pair][lanes 0–3, lanes 4–7], each register
    /// [x_q | x_{q+1}] on those four lanes.
    #[inline(always)]
    unsafe fn pairs<const CG: usize>(x: &[[[f64; W]; 4]; CG]) -> [[[__m512d; 2]; 2]; CG] {
        // SAFETY: each x[g][q] holds W = 8 values.
        unsafe {
            let join = |a: &[f64; W], b: &[f64; W], h: usize| {
                let lo = _mm512_castpd256_pd512(_mm256_loadu_pd(a.as_ptr().add(h)));
                _mm512_insertf64x4::<1>(lo, _mm256_loadu_pd(b.as_ptr().add(h)))
            };
            let mut xs = [[[_mm512_setzero_pd(); 2]; 2]; CG];
            for g in 0..CG {
                for h in 0..2 {
                    xs[g][h] = [join(&x[g][2 * h], &x[g][2 * h + 1], 0), join(&x[g][2 * h], &x[g][2 * h + 1], 4)];
                }
            }
            xs
        }
    }

    /// One degree step of [`anal`]: row[g][q] += λ x[g][q], lanes 0–3 then 4–7.
    #[inline(always)]
    unsafe fn accumulate<const CG: usize>(row: *mut f64, p0: __m512d, xs: &[[[__m512d; 2]; 2]; CG]) {
        // SAFETY: the caller's row holds 16 CG values.
        unsafe {
            let (lo, hi) = spread(p0);
            for g in 0..CG {
                for h in 0..2 {
                    let ptr = row.add(g * 16 + h * 8);
                    let v = _mm512_fmadd_pd(lo, xs[g][h][0], _mm512_loadu_pd(ptr));
                    _mm512_storeu_pd(ptr, _mm512_fmadd_pd(hi, xs[g][h][1], v));
                }
            }
        }
    }

    /// [`super::anal_table_kernel`] ([`super::avx2::anal_table`] with the two sums (re, im)
    /// of a channel in one register, the table's four lanes loaded twice over: the same bits).
    ///
    /// # Safety
    /// The CPU must have AVX-512F, AVX2 and FMA ([`crate::fft::simd_levels`]).
    #[target_feature(enable = "avx512f,avx2,fma")]
    pub unsafe fn anal_table<const CG: usize, const FIRST: bool>(
        tab: &[f64],
        x: &super::BlockInputs<'_>,
        part: &mut [[[[f64; 4]; 2]; CG]],
    ) {
        const { assert!(W == 8) };
        let len = part.len();
        assert!(tab.len() >= len * W);
        let (tp, pp) = (tab.as_ptr(), part.as_mut_ptr() as *mut f64);
        // SAFETY: tab holds len rows of W values, part len rows of 8 CG (asserted); the
        // inputs' reads are checked by `gather`.
        unsafe {
            let (xa, xb) = super::avx2::gather::<CG>(x);
            let join = |a: __m256d, b: __m256d| _mm512_insertf64x4::<1>(_mm512_castpd256_pd512(a), b);
            // [q pair: even, odd][channel][lanes 0–3, 4–7]
            let mut xs = [[[_mm512_setzero_pd(); 2]; CG]; 2];
            for (e, xe) in xs.iter_mut().enumerate() {
                for g in 0..CG {
                    xe[g] = [join(xa[g][2 * e], xa[g][2 * e + 1]), join(xb[g][2 * e], xb[g][2 * e + 1])];
                }
            }
            #[inline(always)]
            unsafe fn one<const CG: usize, const FIRST: bool>(
                xs: &[[__m512d; 2]; CG],
                tp: *const f64,
                pp: *mut f64,
                j: usize,
            ) {
                // SAFETY: as in the caller.
                unsafe {
                    let pa = _mm512_broadcast_f64x4(_mm256_loadu_pd(tp.add(j * W)));
                    let pb = _mm512_broadcast_f64x4(_mm256_loadu_pd(tp.add(j * W + 4)));
                    let row = pp.add(j * 8 * CG);
                    for g in 0..CG {
                        let ptr = row.add(g * 8);
                        let old = if FIRST { _mm512_setzero_pd() } else { _mm512_loadu_pd(ptr) };
                        let v = _mm512_fmadd_pd(pa, xs[g][0], old);
                        _mm512_storeu_pd(ptr, _mm512_fmadd_pd(pb, xs[g][1], v));
                    }
                }
            }
            let mut j = 0;
            while j + 1 < len {
                one::<CG, FIRST>(&xs[0], tp, pp, j);
                one::<CG, FIRST>(&xs[1], tp, pp, j + 1);
                j += 2;
            }
            if j < len {
                one::<CG, FIRST>(&xs[0], tp, pp, j);
            }
        }
    }
}

#[cfg(not(target_arch = "x86_64"))]
mod avx512 {
    use super::W;
    pub unsafe fn synth_table<const CG: usize>(_: &[f64], _: (&[f64], &[f64]), _: usize, _: usize, _: &mut [[[f64; W]; 4]; CG]) {
        unreachable!()
    }
    #[allow(clippy::too_many_arguments)]
    pub unsafe fn synth<const CG: usize>(
        _: &[[f64; 2]],
        _: &[[[f64; 4]; CG]],
        _: &[f64; W],
        _: usize,
        _: &[f64; W],
        _: &[f64; W],
        _: &mut [[[f64; W]; 4]; CG],
    ) {
        unreachable!()
    }
    pub unsafe fn synth2<const CG: usize>(
        _: &[[f64; 2]],
        _: &[[[f64; 4]; CG]],
        _: [&[f64; W]; 2],
        _: &[[f64; W]; 2],
        _: &mut [[[[f64; W]; 4]; CG]; 2],
    ) {
        unreachable!()
    }
    #[allow(clippy::too_many_arguments)]
    pub unsafe fn anal<const CG: usize>(
        _: &[[f64; 2]],
        _: &[f64; W],
        _: &[[[f64; W]; 4]; CG],
        _: usize,
        _: &[f64; W],
        _: &[f64; W],
        _: &mut [[[[f64; 4]; 4]; CG]],
    ) {
        unreachable!()
    }
    pub unsafe fn anal2<const CG: usize>(
        _: &[[f64; 2]],
        _: [&[f64; W]; 2],
        _: [&[[[f64; W]; 4]; CG]; 2],
        _: &[[f64; W]; 2],
        _: &mut [[[[f64; 4]; 4]; CG]],
    ) {
        unreachable!()
    }
    pub unsafe fn anal_table<const CG: usize, const FIRST: bool>(
        _: &[f64],
        _: &super::BlockInputs<'_>,
        _: &mut [[[[f64; 4]; 2]; CG]],
    ) {
        unreachable!()
    }
}

#[cfg(not(target_arch = "x86_64"))]
mod avx2 {
    use super::W;
    pub unsafe fn synth_table<const CG: usize>(
        _: &[f64],
        _: (&[f64], &[f64]),
        _: usize,
        _: usize,
        _: &mut [[[f64; W]; 4]; CG],
    ) {
        unreachable!()
    }
    pub unsafe fn anal2<const CG: usize>(
        _: &[[f64; 2]],
        _: [&[f64; W]; 2],
        _: [&[[[f64; W]; 4]; CG]; 2],
        _: &[[f64; W]; 2],
        _: &mut [[[[f64; 4]; 4]; CG]],
    ) {
        unreachable!()
    }
    pub unsafe fn anal_table<const CG: usize, const FIRST: bool>(
        _: &[f64],
        _: &super::BlockInputs<'_>,
        _: &mut [[[[f64; 4]; 2]; CG]],
    ) {
        unreachable!()
    }
    #[allow(clippy::too_many_arguments)]
    pub unsafe fn synth<const CG: usize>(
        _: &[[f64; 2]],
        _: &[[[f64; 4]; CG]],
        _: &[f64; W],
        _: usize,
        _: &[f64; W],
        _: &[f64; W],
        _: &mut [[[f64; W]; 4]; CG],
    ) {
        unreachable!()
    }
    #[allow(clippy::too_many_arguments)]
    pub unsafe fn anal<const CG: usize>(
        _: &[[f64; 2]],
        _: &[f64; W],
        _: &[[[f64; W]; 4]; CG],
        _: (usize, usize),
        _: &[f64; W],
        _: &[f64; W],
        _: &mut [[[[f64; 4]; 4]; CG]],
    ) -> ([f64; W], [f64; W]) {
        unreachable!()
    }
    pub unsafe fn scaled(
        _: &[[f64; 2]],
        _: &[f64; W],
        _: &[super::Scaled; W],
        _: f64,
        _: usize,
        _: &mut Vec<(usize, [f64; W])>,
    ) -> Option<(usize, [f64; W], [f64; W])> {
        unreachable!()
    }
    pub unsafe fn replay<const CG: usize>(_: &[(usize, [f64; W])], _: &[[[f64; W]; 4]; CG], _: &mut [[[[f64; 4]; 4]; CG]]) {
        unreachable!()
    }
    pub unsafe fn anal_group<const CG: usize>(
        _: &[[f64; 2]],
        _: &mut [super::GroupBlock<CG>],
        _: (usize, usize),
        _: &mut [[[[f64; 4]; 4]; CG]],
    ) {
        unreachable!()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::GridKind;
    use crate::test_data::data;


    /// The AVX2 and AVX-512 kernels and the portable ones give the same bits: synthesis and
    /// analysis, one and five channels (channel groups 4 + 1), a grid with φ0 ≠ 0, and
    /// l_max = 300 on Gauss–Legendre, whose polar rings run the scaled phase.
    #[test]
    fn simd_and_portable_kernels_agree_bit_for_bit() {
        // (the CPU's, whatever YLM_SIMD says: the test sets the levels itself)
        #[cfg(target_arch = "x86_64")]
        let simd = is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma");
        #[cfg(not(target_arch = "x86_64"))]
        let simd = false;
        if !simd {
            return;
        }
        // (l_max 300 and up on the recurrence: blocks in groups, with scaled starts and
        // columns that end scaled; the Driscoll–Healy grid has a ring on the pole)
        let grids = [
            (RingGrid::gauss_legendre(301, 602).unwrap(), 300),
            (RingGrid::gauss_legendre(601, 1202).unwrap(), 600),
            (RingGrid::equiangular(GridKind::DriscollHealy, 402, 402).unwrap(), 200),
            (RingGrid::equirect(40, 80).unwrap(), 25),
        ];
        for (grid, l_max) in grids {
            let mut fast = ShtPlan::new(grid, l_max, true).unwrap();
            let avx512 = fast.avx512;
            for c in [1, 3, 6] {
                let coeffs = data(fast.n_coeffs() * c, 7);
                let samples = data(fast.grid().n_samples() * c, 11);
                // portable, AVX2, and AVX-512 where the CPU has it
                let levels = [(false, false), (true, false), (true, true)];
                let mut out = vec![vec![0.0; samples.len()]; 3];
                let mut back = vec![vec![0.0; coeffs.len()]; 3];
                for (i, &(simd, wide)) in levels.iter().enumerate().take(if avx512 { 3 } else { 2 }) {
                    (fast.simd, fast.avx512) = (simd, wide);
                    fast.synthesis(&coeffs, &mut out[i], c, Threads::Count(1)).unwrap();
                    fast.analysis(&samples, &mut back[i], c, Threads::Count(1)).unwrap();
                }
                (fast.simd, fast.avx512) = (true, avx512);
                for i in 1..if avx512 { 3 } else { 2 } {
                    let same = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
                    assert!(same(&out[i], &out[0]), "synthesis, kernels {:?}, l_max {l_max}, c {c}", levels[i]);
                    assert!(same(&back[i], &back[0]), "analysis, kernels {:?}, l_max {l_max}, c {c}", levels[i]);
                }
            }
        }
    }

    /// The Legendre table and the recurrence give the same transforms to rounding: f64
    /// round-off of ~(L+1) terms of size ≤ 1 per degree, so 1e-13 relative is ample at
    /// l_max ≤ 64 (measured: a few 1e-16). Gauss–Legendre and a φ0 ≠ 0 equirect grid, one
    /// and three channels, both kernels.
    #[test]
    fn legendre_table_matches_the_recurrence() {
        let grids = [
            (RingGrid::gauss_legendre(65, 130).unwrap(), 64),
            (RingGrid::equirect(30, 60).unwrap(), 20),
        ];
        for (grid, l_max) in grids {
            let mut plan = ShtPlan::new(grid, l_max, true).unwrap();
            assert!(!plan.plm.is_empty(), "l_max {l_max} is within PLM_TABLE_BYTES");
            // the table against legendre.rs's three-term recurrence in l (another algorithm):
            // 1e-12 absolute, as |P̄| ≤ √((2l+1)/4π) < 2.3 here and the two recurrences round
            // differently, by ~l² ε near the poles where P̄ is steepest in z (seen: 1.1e-13)
            for m in [0, 1, 7, l_max / 2, l_max] {
                let len = l_max + 1 - m;
                for (p, pair) in plan.pairs.iter().enumerate() {
                    let want = crate::legendre::plm_column(m, l_max, &[plan.grid.theta[pair.north]]);
                    for j in 0..len {
                        let got = plan.plm[plan.plm_offs[m] + (p / W) * len * W + j * W + p % W];
                        let w = plan.scale(m) * want[j];
                        assert!((got - w).abs() < 1e-12, "m {m}, l {}, pair {p}: {got} vs {w}", m + j);
                    }
                }
            }
            assert!(ShtPlan::one_shot(plan.grid.clone(), l_max, true).unwrap().plm.is_empty());
            let (simd, avx512) = (plan.simd, plan.avx512);
            for c in [1, 3] {
                let coeffs = data(plan.n_coeffs() * c, 13);
                let samples = data(plan.grid().n_samples() * c, 17);
                let run = |plan: &ShtPlan| {
                    let mut out = vec![0.0; samples.len()];
                    let mut back = vec![0.0; coeffs.len()];
                    plan.synthesis(&coeffs, &mut out, c, Threads::Count(1)).unwrap();
                    plan.analysis(&samples, &mut back, c, Threads::Count(1)).unwrap();
                    (out, back)
                };
                let rel = |a: &[f64], b: &[f64]| {
                    let d: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
                    let n: f64 = b.iter().map(|y| y * y).sum();
                    (d / n).sqrt()
                };
                let tables = (std::mem::take(&mut plan.plm), std::mem::take(&mut plan.plm_offs));
                let reference = run(&plan);
                (plan.plm, plan.plm_offs) = tables;
                for kernel in [true, false] {
                    plan.simd = kernel && simd;
                    plan.avx512 = kernel && avx512;
                    let table = run(&plan);
                    assert!(rel(&table.0, &reference.0) < 1e-13, "synthesis, l_max {l_max}, c {c}");
                    assert!(rel(&table.1, &reference.1) < 1e-13, "analysis, l_max {l_max}, c {c}");
                }
                (plan.simd, plan.avx512) = (simd, avx512);
            }
        }
    }

    /// The spectrum of a ring where nothing folds (n > 2 l_max) equals the general folding
    /// loop's, with and without a phase φ0; and the folding loop sums the aliased terms.
    #[test]
    fn ring_spectrum_fast_path_equals_the_folding_loop() {
        let l_max = 20;
        let f = data(2 * (l_max + 1), 23);
        for phi0 in [0.0, 0.37] {
            let ph = ring_phases(phi0, l_max);
            for n in [42, 43, 64] {
                let mut fast = vec![Complex::new(9.0, 9.0); n / 2 + 1];
                ring_spectrum(&f, ph.as_deref(), n, &mut fast);
                // the folding loop alone: a longer coefficient run whose tail is zero
                let mut g = f.clone();
                g.resize(2 * (n / 2 + 1).max(l_max + 1) + 2 * n, 0.0);
                let mut slow = vec![Complex::new(9.0, 9.0); n / 2 + 1];
                let ph_long = ring_phases(phi0, g.len() / 2 - 1);
                ring_spectrum(&g, ph_long.as_deref(), n, &mut slow);
                for (a, b) in fast.iter().zip(&slow) {
                    assert!((a - b).norm() <= 1e-15 * (1.0 + b.norm()), "n {n}, φ0 {phi0}: {a} vs {b}");
                }
            }
        }
    }

    /// A plan's own column tables and tables computed per call give the same bits, and the
    /// one-channel paths (regrouping, scatter) agree with the general ones: each channel of a
    /// two-channel transform equals the one-channel transform of that channel.
    #[test]
    fn held_column_tables_and_one_channel_paths_change_no_bit() {
        let (grid, l_max) = (RingGrid::gauss_legendre(61, 122).unwrap(), 60);
        let mut plan = ShtPlan::new(grid, l_max, true).unwrap();
        assert_eq!(plan.columns.len(), l_max + 1, "l_max 60 is within COLUMN_TABLE_BYTES");
        // the recurrence path (l_max 60 would read the Legendre table)
        plan.plm.clear();
        plan.plm_offs.clear();
        let (n, ns) = (plan.n_coeffs(), plan.grid().n_samples());
        let (coeffs, samples) = (data(2 * n, 3), data(2 * ns, 5));
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let run = |plan: &ShtPlan, c: usize, coeffs: &[f64], samples: &[f64]| {
            let (mut out, mut back) = (vec![0.0; ns * c], vec![0.0; n * c]);
            plan.synthesis(coeffs, &mut out, c, Threads::Count(1)).unwrap();
            plan.analysis(samples, &mut back, c, Threads::Count(1)).unwrap();
            (out, back)
        };
        let held = run(&plan, 2, &coeffs, &samples);
        let columns = std::mem::take(&mut plan.columns);
        let per_call = run(&plan, 2, &coeffs, &samples);
        plan.columns = columns;
        assert_eq!(bits(&held.0), bits(&per_call.0), "synthesis");
        assert_eq!(bits(&held.1), bits(&per_call.1), "analysis");
        for ch in 0..2 {
            let c1: Vec<f64> = coeffs.iter().skip(ch).step_by(2).copied().collect();
            let s1: Vec<f64> = samples.iter().skip(ch).step_by(2).copied().collect();
            let one = run(&plan, 1, &c1, &s1);
            let two_out: Vec<f64> = held.0.iter().skip(ch).step_by(2).copied().collect();
            let two_back: Vec<f64> = held.1.iter().skip(ch).step_by(2).copied().collect();
            assert_eq!(bits(&one.0), bits(&two_out), "synthesis, channel {ch}");
            assert_eq!(bits(&one.1), bits(&two_back), "analysis, channel {ch}");
        }
    }

    /// A plan's kept work arrays hold the last call's values: every entry a call reads, it
    /// writes first. Kept arrays of NaN (part of each cut off, so that the next call extends
    /// it) must change no bit of the results, on the recurrence and the table paths, with
    /// blocks of rings past their m limit, at one channel and at three.
    #[test]
    fn kept_work_arrays_change_no_bit() {
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for (l_max, table) in [(60, true), (60, false), (140, true), (200, false)] {
            let grid = RingGrid::gauss_legendre(l_max + 1, 2 * l_max + 2).unwrap();
            let mut plan = ShtPlan::new(grid, l_max, true).unwrap();
            if !table {
                plan.plm.clear();
                plan.plm_offs.clear();
            }
            assert_eq!(plan.plm.is_empty(), !table, "l_max {l_max}: the Legendre table");
            // (m limits l_max ρ + 100 start below l_max above l_max 100)
            assert_eq!(plan.block_mlim.iter().any(|&b| b < l_max), l_max > 100, "a block past its m limit");
            let (n, ns) = (plan.n_coeffs(), plan.grid().n_samples());
            for c in [1, 3] {
                let (coeffs, samples) = (data(n * c, 3), data(ns * c, 4));
                // the work array the next call takes: NaN, or none kept (a fresh one)
                let keep = |poison: bool| {
                    let mut kept = plan.work.lock().unwrap();
                    kept.clear();
                    if poison {
                        let len = (plan.grid().n_rings() + 1) * (l_max + 1) * 2 * c;
                        let mut b = vec![f64::NAN; len];
                        b.truncate(len / 2);
                        kept.push(b);
                    }
                };
                let run = |poison: bool| {
                    let (mut out, mut back) = (vec![0.0; ns * c], vec![0.0; n * c]);
                    keep(poison);
                    plan.synthesis(&coeffs, &mut out, c, Threads::Count(1)).unwrap();
                    keep(poison);
                    plan.analysis(&samples, &mut back, c, Threads::Count(1)).unwrap();
                    (bits(&out), bits(&back))
                };
                let fresh = run(false);
                assert_eq!(run(true), fresh, "l_max {l_max}, table {table}, {c} channels");
            }
        }
    }
}
