//! Rotation of real spherical-harmonic coefficients, any `l_max`.
//!
//! # Convention (docs/CONVENTIONS.md, row "Rotation")
//! A rotation is **active**: rotating $f$ by $R$ gives $f'(\mathbf x) = f(R^{-1}\mathbf x)$.
//! Euler angles are **ZYZ** about fixed axes read right to left,
//! $R = R_z(\alpha)\,R_y(\beta)\,R_z(\gamma)$, right-handed, counter-clockwise for positive
//! angles seen from the tip of the axis. The coefficients of $f'$ are
//! $c' = Z(\alpha)\,Y(\beta)\,Z(\gamma)\,c$ band by band, where
//! - $Z(\varphi)$ mixes each pair $(c_{l,m}, c_{l,-m})$:
//!   $c'_{l,m} = c_{l,m}\cos m\varphi - c_{l,-m}\sin m\varphi$,
//!   $c'_{l,-m} = c_{l,m}\sin m\varphi + c_{l,-m}\cos m\varphi$ (O(L²) in all);
//! - $Y(\beta)$, the rotation about $y$, commutes with the mirror $y \to -y$, so it splits into
//!   a cosine block on $m \ge 0$ (size $l+1$) and a sine block on $m < 0$ (size $l$), built
//!   from Wigner's $d^l_{m'm}(\beta)$ (Condon–Shortley phase, as Edmonds / Varshalovich):
//!   $C_{m'm} = d_{m'm} + (-1)^m d_{m',-m}$ for $m', m > 0$, $C_{m'0} = \sqrt2\, d_{m'0}$,
//!   $C_{0m} = (d_{0m} + (-1)^m d_{0,-m})/\sqrt2$, $C_{00} = d_{00}$, and
//!   $S_{m'm} = d_{m'm} - (-1)^m d_{m',-m}$. Without the Condon–Shortley phase both blocks
//!   are conjugated by $\mathrm{diag}((-1)^m)$.
//!
//! # Wigner d by Risbo's recurrence
//! $d^j(\beta)$ for $j = 0, \tfrac12, 1, \ldots$ follows from $d^{j-1/2}$ by coupling a spin ½
//! (Risbo, "Fourier transform summation of Legendre series and D-functions", J. Geodesy 70
//! (1996) 383–396, eq. 9). With $p = \cos\frac\beta2$, $q = \sin\frac\beta2$ and indices
//! $i = j + m$, $k = j + m'$ in $0..=2j$:
//! $$ d^j_{ik} = \tfrac{1}{2j}\Big[\sqrt{ik}\,p\,d_{i-1,k-1} - \sqrt{i(2j-k)}\,q\,d_{i-1,k}
//!     + \sqrt{(2j-i)k}\,q\,d_{i,k-1} + \sqrt{(2j-i)(2j-k)}\,p\,d_{i,k}\Big] $$
//! with $d = d^{j-1/2}$ on the right. Each step is an exact composition of unitary maps, so
//! rounding errors grow only like $\sqrt{j}\,\varepsilon$ and nothing under- or overflows
//! (ducc0's `rotate_alm` uses the same recurrence); tested to $l = 1024$ here. Only the rows
//! $m \ge -1$ are computed; the one row below that the next step needs comes from the
//! symmetry $d_{-1,m'} = (-1)^{1+m'} d_{1,-m'}$.
//!
//! # Cost
//! Building the blocks is about $\tfrac{16}{3}L^3$ flops and stores $\tfrac23 L^3$ doubles;
//! applying is $\tfrac23 L^3$ multiply-adds per channel. Above [`STORE_LIMIT`] stored values
//! (l_max ≈ 115) the plan keeps only the angles and, during each `apply`, runs the
//! recurrence again and multiplies straight from its rows, so memory stays $O(L^2)$.

use crate::error::{CoreError, Result};
use crate::parallel::Threads;

/// Largest number of block entries (f64) a plan keeps under [`Storage::Auto`] (8 MiB,
/// l_max ≈ 115). Above it, filling fresh pages costs more than recomputing the rows during
/// each `apply` (measured: l_max = 128 builds in 2.9 ms stored, applies in 2.1 ms on the fly).
pub const STORE_LIMIT: usize = 1 << 20;

/// Tolerance on $\lVert R^\top R - I\rVert_{\max}$ and $|\det R - 1|$ for a matrix to count
/// as a rotation (float32 input rounded to f64 passes; anything visibly skewed does not).
pub const ORTHOGONALITY_TOLERANCE: f64 = 1e-6;

/// Number of stored entries for bands `0..l` (cosine block (k+1)² plus sine block k²).
fn block_offset(l: usize) -> usize {
    // Σ_{k<l} (2k² + 2k + 1) = (l−1)l(2l−1)/3 + l²
    if l == 0 {
        0
    } else {
        (l - 1) * l * (2 * l - 1) / 3 + l * l
    }
}

/// Elementary rotation matrices (active, right-handed).
pub fn rz(a: f64) -> [[f64; 3]; 3] {
    let (s, c) = a.sin_cos();
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}

/// Rotation by `b` about the y axis.
pub fn ry(b: f64) -> [[f64; 3]; 3] {
    let (s, c) = b.sin_cos();
    [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
}

/// Product of two 3×3 matrices.
pub fn matmul3(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

/// $R_z(\alpha) R_y(\beta) R_z(\gamma)$.
pub fn euler_zyz_matrix(alpha: f64, beta: f64, gamma: f64) -> [[f64; 3]; 3] {
    matmul3(&matmul3(&rz(alpha), &ry(beta)), &rz(gamma))
}

/// ZYZ Euler angles $(\alpha, \beta, \gamma)$, $\beta \in [0, \pi]$, of a rotation matrix.
///
/// $\alpha \pm \gamma$ are read from the upper 2×2 block,
/// $R_{11} + R_{22} = (1+\cos\beta)\cos(\alpha+\gamma)$,
/// $R_{21} - R_{12} = (1+\cos\beta)\sin(\alpha+\gamma)$,
/// $R_{22} - R_{11} = (1-\cos\beta)\cos(\alpha-\gamma)$,
/// $-(R_{21} + R_{12}) = (1-\cos\beta)\sin(\alpha-\gamma)$,
/// The well-conditioned one of the two (the sum for $\beta < \pi/2$, else the difference)
/// comes from that block, the other from $\operatorname{atan2}(R_{23}, R_{13})$ and
/// $\operatorname{atan2}(R_{32}, -R_{31})$, so the rebuilt matrix matches to rounding even
/// next to gimbal lock.
pub fn matrix_to_euler_zyz(r: &[[f64; 3]; 3]) -> (f64, f64, f64) {
    use std::f64::consts::{PI, TAU};
    let s1 = (r[0][2].hypot(r[1][2]) + r[2][0].hypot(r[2][1])) * 0.5;
    let beta = s1.atan2(r[2][2]);
    // each angle alone, from the third row and column (accurate to ε/sin β)
    let a1 = r[1][2].atan2(r[0][2]);
    let g1 = r[2][1].atan2(-r[2][0]);
    // the pair's sum or difference from the 2×2 block, whichever is well conditioned
    let near = |v: f64, target: f64| v + TAU * ((target - v) / TAU).round();
    let (sum, diff) = if beta < 0.5 * PI {
        let sum = (r[1][0] - r[0][1]).atan2(r[0][0] + r[1][1]);
        (near(sum, a1 + g1), a1 - g1)
    } else {
        let diff = (-(r[1][0] + r[0][1])).atan2(r[1][1] - r[0][0]);
        (a1 + g1, near(diff, a1 - g1))
    };
    ((sum + diff) * 0.5, beta, (sum - diff) * 0.5)
}

/// Rotation matrix of the unit quaternion $q = (w, x, y, z)$, scalar first. `q` is
/// normalised first; $q$ and $-q$ give the same rotation.
///
/// # Errors
/// [`CoreError::InvalidArgument`] for a zero or non-finite quaternion.
pub fn quaternion_matrix(q: [f64; 4]) -> Result<[[f64; 3]; 3]> {
    if q.iter().any(|v| !v.is_finite()) {
        return Err(CoreError::InvalidArgument {
            name: "quaternion",
            message: format!("expected four finite numbers (w, x, y, z), got {q:?}"),
        });
    }
    let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    if norm < 1e-150 {
        return Err(CoreError::InvalidArgument {
            name: "quaternion",
            message: format!(
                "the zero quaternion {q:?} is not a rotation; expected a non-zero (w, x, y, z), scalar first"
            ),
        });
    }
    let [w, x, y, z] = q.map(|v| v / norm);
    Ok([
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
        [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
        [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
    ])
}

/// Unit quaternion (w, x, y, z), w ≥ 0, of a rotation matrix (Shepperd's method).
pub fn matrix_quaternion(r: &[[f64; 3]; 3]) -> [f64; 4] {
    let t = r[0][0] + r[1][1] + r[2][2];
    let q = if t > r[0][0].max(r[1][1]).max(r[2][2]) {
        let s = (1.0 + t).sqrt() * 2.0;
        [0.25 * s, (r[2][1] - r[1][2]) / s, (r[0][2] - r[2][0]) / s, (r[1][0] - r[0][1]) / s]
    } else if r[0][0] >= r[1][1] && r[0][0] >= r[2][2] {
        let s = (1.0 + r[0][0] - r[1][1] - r[2][2]).sqrt() * 2.0;
        [(r[2][1] - r[1][2]) / s, 0.25 * s, (r[0][1] + r[1][0]) / s, (r[0][2] + r[2][0]) / s]
    } else if r[1][1] >= r[2][2] {
        let s = (1.0 + r[1][1] - r[0][0] - r[2][2]).sqrt() * 2.0;
        [(r[0][2] - r[2][0]) / s, (r[0][1] + r[1][0]) / s, 0.25 * s, (r[1][2] + r[2][1]) / s]
    } else {
        let s = (1.0 + r[2][2] - r[0][0] - r[1][1]).sqrt() * 2.0;
        [(r[1][0] - r[0][1]) / s, (r[0][2] + r[2][0]) / s, (r[1][2] + r[2][1]) / s, 0.25 * s]
    };
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    let sign = if q[0] < 0.0 { -1.0 } else { 1.0 };
    q.map(|v| sign * v / n)
}

/// Check that `r` is a proper rotation (orthogonal, det +1) within
/// [`ORTHOGONALITY_TOLERANCE`].
///
/// # Errors
/// [`CoreError::InvalidArgument`] naming the deviation found.
pub fn check_rotation_matrix(r: &[[f64; 3]; 3]) -> Result<()> {
    if r.iter().flatten().any(|v| !v.is_finite()) {
        return Err(CoreError::InvalidArgument {
            name: "matrix",
            message: "expected a finite 3×3 rotation matrix, got NaN or infinity".into(),
        });
    }
    let mut dev = 0.0f64;
    for i in 0..3 {
        for j in 0..3 {
            let g: f64 = (0..3).map(|k| r[k][i] * r[k][j]).sum();
            dev = dev.max((g - if i == j { 1.0 } else { 0.0 }).abs());
        }
    }
    if dev > ORTHOGONALITY_TOLERANCE {
        return Err(CoreError::InvalidArgument {
            name: "matrix",
            message: format!(
                "expected an orthogonal matrix (max |RᵀR − I| ≤ {ORTHOGONALITY_TOLERANCE:e}), got max |RᵀR − I| = {dev:.3e}"
            ),
        });
    }
    let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1]) - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
        + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
    if (det - 1.0).abs() > ORTHOGONALITY_TOLERANCE {
        return Err(CoreError::InvalidArgument {
            name: "matrix",
            message: format!(
                "expected a proper rotation (det = +1), got det = {det:.6}; a reflection (det = −1) cannot rotate SH coefficients"
            ),
        });
    }
    Ok(())
}

/// Wigner $d^l(\beta)$ for $l = 0, 1, 2, \ldots$ by Risbo's recurrence (module docs), rows
/// $m' \ge -1$ only.
pub struct WignerD {
    l: Option<usize>,
    l_max: usize,
    p: f64,
    q: f64,
    /// √k for k = 0..=2 l_max + 2
    sqrt: Vec<f64>,
    /// √(2 l_max + 2 − k), so √(j2 − k) for k = 0.. is the forward slice from 2 l_max + 2 − j2
    sqrt_rev: Vec<f64>,
    /// integer j: rows m' = −1..=l_max+1 (slot m'+1), columns k = m + l at k+1 (col 0 = 0)
    even: Vec<f64>,
    /// half-integer j: rows m' = −½..=l_max+½ (slot m'+½), same column layout
    odd: Vec<f64>,
    width: usize,
}

impl WignerD {
    /// A recurrence at angle `beta` that will produce bands up to `l_max`.
    pub fn new(beta: f64, l_max: usize) -> Self {
        let width = 2 * l_max + 3;
        let rows = l_max + 3;
        let (q, p) = (0.5 * beta).sin_cos();
        WignerD {
            l: None,
            l_max,
            p,
            q,
            sqrt: (0..=2 * l_max + 2).map(|k| (k as f64).sqrt()).collect(),
            sqrt_rev: (0..=2 * l_max + 2).map(|k| ((2 * l_max + 2 - k) as f64).sqrt()).collect(),
            even: vec![0.0; rows * width],
            odd: vec![0.0; rows * width],
            width,
        }
    }

    /// Advance to the next band and return its degree (0 first).
    ///
    /// # Panics
    /// Past `l_max` (an internal misuse).
    pub fn advance(&mut self) -> usize {
        let l = match self.l {
            None => {
                self.even[self.width + 1] = 1.0; // d^0_{00}, row m' = 0, column k = 0
                self.l = Some(0);
                return 0;
            }
            Some(l) => l + 1,
        };
        assert!(l <= self.l_max, "WignerD advanced past l_max");
        // half step j = l − ½ (2j = 2l − 1): rows m' = −½..=l−½ from even rows
        self.half_step(2 * l - 1);
        // full step j = l (2j = 2l): rows m' = 0..=l from odd rows
        self.half_step(2 * l);
        // row m' = −1 by symmetry: d_{−1,m} = (−1)^{1+m} d_{1,−m}
        let w = self.width;
        let (row_m1, rest) = self.even.split_at_mut(w);
        let row_p1 = &rest[w..2 * w];
        for k in 0..=2 * l {
            let sign = if (1 + k + l) % 2 == 0 { 1.0 } else { -1.0 }; // (−1)^{1+k−l}
            row_m1[k + 1] = sign * row_p1[2 * l - k + 1];
        }
        self.l = Some(l);
        l
    }

    /// One Risbo step to 2j = `j2` (module docs).
    fn half_step(&mut self, j2: usize) {
        let w = self.width;
        let (p, q) = (self.p, self.q);
        let inv = 1.0 / j2 as f64;
        let integer = j2 % 2 == 0;
        // new rows: integer j → m' = 0..=j (i = j..=2j); half-integer → m' = −½..=j (i = j−½..=2j)
        let i_lo = if integer { j2 / 2 } else { (j2 - 1) / 2 };
        let (src, dst) = if integer { (&self.odd, &mut self.even) } else { (&self.even, &mut self.odd) };
        let sq = &self.sqrt;
        let top = 2 * self.l_max + 2;
        let sq_rev = &self.sqrt_rev[top - j2..];
        RisboRows { src, dst, sq, sq_rev, w, j2, i_lo, integer, p, q, inv }.run();
    }

    /// $d^l_{m'm}(\beta)$ of the current band, for $m' \ge -1$, $|m| \le l$.
    #[inline]
    pub fn get(&self, m_row: i64, m_col: i64) -> f64 {
        let l = self.l.expect("WignerD::get before advance") as i64;
        debug_assert!(m_row >= -1 && m_row <= l && m_col.abs() <= l);
        self.even[(m_row + 1) as usize * self.width + (m_col + l) as usize + 1]
    }

    /// Row $m'$ of the current band: $d^l_{m',m}$ for $m = -l..=l$ (length 2l+1).
    #[inline]
    pub fn row(&self, m_row: i64) -> &[f64] {
        let l = self.l.expect("WignerD::row before advance");
        let start = (m_row + 1) as usize * self.width + 1;
        &self.even[start..start + 2 * l + 1]
    }
}

/// The rows of one Risbo step, as a SIMD job so the column loop compiles for the best
/// vector level of this CPU (pulp); the loop itself is plain slices LLVM vectorises.
struct RisboRows<'a> {
    src: &'a [f64],
    dst: &'a mut [f64],
    sq: &'a [f64],
    /// √(j2 − k), k = 0..=j2
    sq_rev: &'a [f64],
    w: usize,
    j2: usize,
    i_lo: usize,
    integer: bool,
    p: f64,
    q: f64,
    inv: f64,
}

impl RisboRows<'_> {
    fn run(self) {
        // `mul_add` is one instruction under x86-64-v3 (AVX2 + FMA); without FMA it would be
        // a libm call, so the portable fallback below uses plain multiply and add
        #[cfg(target_arch = "x86_64")]
        if let Some(v3) = pulp::x86::V3::try_new() {
            return v3.vectorize(move || pulp::WithSimd::with_simd(self, v3));
        }
        self.portable()
    }

    fn portable(self) {
        let RisboRows { src, dst, sq, sq_rev, w, j2, i_lo, integer, p, q, inv } = self;
        let n = j2 + 1;
        let (sk, sr) = (&sq[..n], &sq_rev[..n]);
        for i in i_lo..=j2 {
            let (new_slot, a_slot) = if integer { (i - j2 / 2 + 1, i - j2 / 2) } else { (i - (j2 - 1) / 2, i - (j2 - 1) / 2) };
            let a = &src[a_slot * w..a_slot * w + n + 1];
            let b = &src[(a_slot + 1) * w..(a_slot + 1) * w + n + 1];
            let out = &mut dst[new_slot * w + 1..new_slot * w + 1 + n];
            let (si, sji) = (sq[i], sq[j2 - i]);
            let (c1, c2, c3, c4) = (si * p * inv, sji * q * inv, sji * p * inv, si * q * inv);
            for k in 0..n {
                let left = c1 * a[k] + c2 * b[k];
                let right = c3 * b[k + 1] - c4 * a[k + 1];
                out[k] = sk[k] * left + sr[k] * right;
            }
        }
    }
}

impl pulp::WithSimd for RisboRows<'_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let RisboRows { src, dst, sq, sq_rev, w, j2, i_lo, integer, p, q, inv } = self;
        let n = j2 + 1; // new columns k = 0..=j2
        let (sk, sr) = (&sq[..n], &sq_rev[..n]);
        for i in i_lo..=j2 {
            // row slots: new row i ↔ m' = i − j; old rows i−1 and i of d^{j−½}
            // integer j:   new slot m'+1 = i − j2/2 + 1;   old (odd) slot of m'−½ is i − j2/2
            // half j:      new slot m'+½ = i − (j2−1)/2;   old (even) slot of m'−½ is the same
            let (new_slot, a_slot) = if integer { (i - j2 / 2 + 1, i - j2 / 2) } else { (i - (j2 - 1) / 2, i - (j2 - 1) / 2) };
            let a = &src[a_slot * w..a_slot * w + n + 1]; // old row i−1, column k at k+1
            let b = &src[(a_slot + 1) * w..(a_slot + 1) * w + n + 1]; // old row i
            let (a0, a1, b0, b1) = (&a[..n], &a[1..n + 1], &b[..n], &b[1..n + 1]);
            let out = &mut dst[new_slot * w + 1..new_slot * w + 1 + n];
            let si = sq[i];
            let sji = sq[j2 - i];
            let c1 = si * p * inv;
            let c2 = sji * q * inv;
            let c3 = sji * p * inv;
            let c4 = si * q * inv;
            // new[k] = √k (c1 a[k−1] + c2 b[k−1]) + √(j2−k) (c3 b[k] − c4 a[k]); equal-length
            // forward slices, so the loop has no bounds checks and vectorises
            // (fused multiply-adds: this job runs with FMA enabled wherever the CPU has it)
            for k in 0..n {
                let left = c1.mul_add(a0[k], c2 * b0[k]);
                let right = c3.mul_add(b1[k], -(c4 * a1[k]));
                out[k] = sk[k].mul_add(left, sr[k] * right);
            }
        }
    }
}

/// Whether a plan keeps its per-band blocks or recomputes them on every apply.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Storage {
    /// Keep them while they fit in [`STORE_LIMIT`] values (they then stay in cache, so an
    /// apply is only the multiply-adds), else recompute.
    #[default]
    Auto,
    /// Always keep them ($\tfrac23 L^3$ values): fastest for many applies of one rotation.
    Stored,
    /// Never keep them: memory O(L²); every apply runs Risbo's recurrence again.
    OnTheFly,
}

/// How a plan holds its per-band matrices.
#[derive(Debug, Clone)]
enum Blocks {
    /// All bands' cosine and sine blocks, row-major, band l at [`block_offset`]`(l)`.
    Stored(Vec<f64>),
    /// β = 0 (a rotation about z only): no blocks at all.
    None,
    /// Too large to keep: recomputed by Risbo's recurrence on every apply.
    OnTheFly,
}

/// A rotation of real SH coefficients up to `l_max`: a plan built once (Wigner d blocks
/// plus the cos/sin of mα and mγ) and applied to many coefficient sets and channels.
/// Plans are immutable and `Sync`.
#[derive(Debug, Clone)]
pub struct Rotation {
    l_max: usize,
    cs_phase: bool,
    alpha: f64,
    beta: f64,
    gamma: f64,
    matrix: [[f64; 3]; 3],
    /// (cos mα, sin mα) and (cos mγ, sin mγ), m = 0..=l_max
    za: Vec<(f64, f64)>,
    zg: Vec<(f64, f64)>,
    blocks: Blocks,
}

impl Rotation {
    /// The rotation $R_z(\alpha)R_y(\beta)R_z(\gamma)$ (angles in radians).
    ///
    /// # Errors
    /// [`CoreError::InvalidArgument`] for non-finite angles; [`CoreError::LMaxOutOfRange`].
    pub fn from_euler_zyz(alpha: f64, beta: f64, gamma: f64, l_max: usize, cs_phase: bool) -> Result<Self> {
        crate::sh::check_l_max(l_max as i64)?;
        for (name, v) in [("alpha", alpha), ("beta", beta), ("gamma", gamma)] {
            if !v.is_finite() {
                return Err(CoreError::InvalidArgument {
                    name: "euler angles",
                    message: format!("expected finite angles in radians, got {name} = {v}"),
                });
            }
        }
        let matrix = euler_zyz_matrix(alpha, beta, gamma);
        Ok(Self::build(alpha, beta, gamma, matrix, l_max, cs_phase, Storage::Auto))
    }

    /// [`Self::from_euler_zyz`] with an explicit [`Storage`] policy.
    ///
    /// # Errors
    /// As [`Self::from_euler_zyz`].
    pub fn from_euler_zyz_with(alpha: f64, beta: f64, gamma: f64, l_max: usize, cs_phase: bool, storage: Storage) -> Result<Self> {
        let r = Self::from_euler_zyz(alpha, beta, gamma, 0, cs_phase)?;
        crate::sh::check_l_max(l_max as i64)?;
        Ok(Self::build(alpha, beta, gamma, r.matrix, l_max, cs_phase, storage))
    }

    /// The rotation with 3×3 matrix `r` (row-major, acting on column vectors).
    ///
    /// # Errors
    /// [`CoreError::InvalidArgument`] if `r` is not orthogonal with det +1 (within
    /// [`ORTHOGONALITY_TOLERANCE`]).
    pub fn from_matrix(r: [[f64; 3]; 3], l_max: usize, cs_phase: bool) -> Result<Self> {
        crate::sh::check_l_max(l_max as i64)?;
        check_rotation_matrix(&r)?;
        let (a, b, g) = matrix_to_euler_zyz(&r);
        Ok(Self::build(a, b, g, euler_zyz_matrix(a, b, g), l_max, cs_phase, Storage::Auto))
    }

    /// The rotation of the quaternion $q = (w, x, y, z)$, scalar first (normalised first).
    ///
    /// # Errors
    /// [`CoreError::InvalidArgument`] for a zero or non-finite quaternion.
    pub fn from_quaternion(q: [f64; 4], l_max: usize, cs_phase: bool) -> Result<Self> {
        crate::sh::check_l_max(l_max as i64)?;
        let r = quaternion_matrix(q)?;
        let (a, b, g) = matrix_to_euler_zyz(&r);
        Ok(Self::build(a, b, g, euler_zyz_matrix(a, b, g), l_max, cs_phase, Storage::Auto))
    }

    fn build(alpha: f64, beta: f64, gamma: f64, matrix: [[f64; 3]; 3], l_max: usize, cs_phase: bool, storage: Storage) -> Self {
        let trig = |a: f64| (0..=l_max).map(|m| { let (s, c) = (m as f64 * a).sin_cos(); (c, s) }).collect::<Vec<_>>();
        let blocks = if beta == 0.0 {
            Blocks::None
        } else if storage == Storage::Stored || (storage == Storage::Auto && block_offset(l_max + 1) <= STORE_LIMIT) {
            let mut data = vec![0.0; block_offset(l_max + 1)];
            let mut d = WignerD::new(beta, l_max);
            for l in 0..=l_max {
                d.advance();
                let off = block_offset(l);
                let (c, s) = data[off..off + (l + 1) * (l + 1) + l * l].split_at_mut((l + 1) * (l + 1));
                fill_blocks(&d, l, cs_phase, c, s);
            }
            Blocks::Stored(data)
        } else {
            Blocks::OnTheFly
        };
        Rotation { l_max, cs_phase, alpha, beta, gamma, matrix, za: trig(alpha), zg: trig(gamma), blocks }
    }

    /// Band limit of the plan.
    pub fn l_max(&self) -> usize {
        self.l_max
    }
    /// Whether the coefficients carry the Condon–Shortley phase.
    pub fn cs_phase(&self) -> bool {
        self.cs_phase
    }
    /// ZYZ Euler angles (α, β, γ) in radians.
    pub fn euler_zyz(&self) -> (f64, f64, f64) {
        (self.alpha, self.beta, self.gamma)
    }
    /// The 3×3 rotation matrix.
    pub fn matrix(&self) -> [[f64; 3]; 3] {
        self.matrix
    }
    /// The unit quaternion (w, x, y, z), w ≥ 0.
    pub fn quaternion(&self) -> [f64; 4] {
        matrix_quaternion(&self.matrix)
    }
    /// Whether the plan keeps its blocks (else they are recomputed on every apply).
    pub fn is_stored(&self) -> bool {
        !matches!(self.blocks, Blocks::OnTheFly)
    }

    /// The inverse rotation $R^{-1} = R_z(-\gamma)R_y(-\beta)R_z(-\alpha)$; stored blocks are
    /// transposed, not recomputed.
    pub fn inverse(&self) -> Rotation {
        let neg = |v: &Vec<(f64, f64)>| v.iter().map(|&(c, s)| (c, -s)).collect::<Vec<_>>();
        let blocks = match &self.blocks {
            Blocks::Stored(data) => {
                let mut t = vec![0.0; data.len()];
                for l in 0..=self.l_max {
                    let off = block_offset(l);
                    for (start, n) in [(off, l + 1), (off + (l + 1) * (l + 1), l)] {
                        for r in 0..n {
                            for c in 0..n {
                                t[start + c * n + r] = data[start + r * n + c];
                            }
                        }
                    }
                }
                Blocks::Stored(t)
            }
            Blocks::None => Blocks::None,
            Blocks::OnTheFly => Blocks::OnTheFly,
        };
        let m = self.matrix;
        let mt = [[m[0][0], m[1][0], m[2][0]], [m[0][1], m[1][1], m[2][1]], [m[0][2], m[1][2], m[2][2]]];
        Rotation {
            l_max: self.l_max,
            cs_phase: self.cs_phase,
            alpha: -self.gamma,
            beta: -self.beta,
            gamma: -self.alpha,
            matrix: mt,
            za: neg(&self.zg),
            zg: neg(&self.za),
            blocks,
        }
    }

    /// The rotation `self · other` (first `other`, then `self`), as a new plan.
    ///
    /// # Errors
    /// [`CoreError::InvalidArgument`] if the plans differ in `l_max` or phase convention.
    pub fn compose(&self, other: &Rotation) -> Result<Rotation> {
        if other.l_max != self.l_max || other.cs_phase != self.cs_phase {
            return Err(CoreError::InvalidArgument {
                name: "other",
                message: format!(
                    "expected a rotation with l_max = {} and cs_phase = {}, got l_max = {} and cs_phase = {}",
                    self.l_max, self.cs_phase, other.l_max, other.cs_phase
                ),
            });
        }
        let r = matmul3(&self.matrix, &other.matrix);
        let (a, b, g) = matrix_to_euler_zyz(&r);
        Ok(Self::build(a, b, g, euler_zyz_matrix(a, b, g), self.l_max, self.cs_phase, Storage::Auto))
    }

    /// The dense $(2l+1)\times(2l+1)$ matrix of band `l` in index order $m = -l..=l$
    /// (row-major): $c'_{l m'} = \sum_m D_{m'm} c_{lm}$.
    ///
    /// # Errors
    /// [`CoreError::InvalidArgument`] if `l > l_max`.
    pub fn band_matrix(&self, l: usize) -> Result<Vec<f64>> {
        if l > self.l_max {
            return Err(CoreError::InvalidArgument {
                name: "l",
                message: format!("expected l <= l_max = {}, got {l}", self.l_max),
            });
        }
        let n = 2 * l + 1;
        let mut out = vec![0.0; n * n];
        let mut col = vec![0.0; n];
        let mut res = vec![0.0; n];
        let mut scratch = Scratch::new(l, 1);
        let fresh;
        let blocks: Option<(&[f64], &[f64])> = match &self.blocks {
            Blocks::Stored(data) => {
                let off = block_offset(l);
                let (c, s) = data[off..off + (l + 1) * (l + 1) + l * l].split_at((l + 1) * (l + 1));
                Some((c, s))
            }
            Blocks::None => None,
            Blocks::OnTheFly => {
                fresh = self.blocks_for(l);
                let (c, s) = fresh.split_at((l + 1) * (l + 1));
                Some((c, s))
            }
        };
        for j in 0..n {
            col.fill(0.0);
            col[j] = 1.0;
            self.apply_band(l, blocks, &col, &mut res, 1, &mut scratch);
            for i in 0..n {
                out[i * n + j] = res[i];
            }
        }
        Ok(out)
    }

    /// Blocks of one band computed afresh (for on-the-fly plans; O(l³)).
    fn blocks_for(&self, l: usize) -> Vec<f64> {
        let mut d = WignerD::new(self.beta, l);
        for _ in 0..=l {
            d.advance();
        }
        let mut data = vec![0.0; (l + 1) * (l + 1) + l * l];
        let (c, s) = data.split_at_mut((l + 1) * (l + 1));
        fill_blocks(&d, l, self.cs_phase, c, s);
        data
    }

    fn check(&self, len: usize, channels: usize) -> Result<()> {
        let n = (self.l_max + 1) * (self.l_max + 1);
        if channels == 0 || len != n * channels {
            return Err(CoreError::ShapeMismatch {
                what: "coefficients",
                expected: format!("({n},) or ({n}, C) for l_max = {}", self.l_max),
                got: format!("{len} values for {channels} channel(s)"),
            });
        }
        Ok(())
    }

    /// Rotate coefficients (n, C), n = (l_max+1)², into `out` (same shape).
    ///
    /// # Errors
    /// [`CoreError::ShapeMismatch`] for other lengths.
    pub fn apply_into(&self, coeffs: &[f64], out: &mut [f64], channels: usize, threads: Threads) -> Result<()> {
        self.check(coeffs.len(), channels)?;
        self.check(out.len(), channels)?;
        let c = channels;
        match &self.blocks {
            Blocks::Stored(data) => {
                // bands are independent: split the output by band, largest first for balance
                let mut bands: Vec<(usize, &mut [f64])> = Vec::with_capacity(self.l_max + 1);
                let mut rest = &mut out[..];
                for l in 0..=self.l_max {
                    let (band, tail) = rest.split_at_mut((2 * l + 1) * c);
                    bands.push((l, band));
                    rest = tail;
                }
                let work = |l: usize, band: &mut [f64], scratch: &mut Scratch| {
                    let off = block_offset(l);
                    let (cb, sb) = data[off..off + (l + 1) * (l + 1) + l * l].split_at((l + 1) * (l + 1));
                    self.apply_band(l, Some((cb, sb)), &coeffs[l * l * c..(l + 1) * (l + 1) * c], band, c, scratch);
                };
                let nt = threads.resolve();
                let flops = block_offset(self.l_max + 1) * c;
                if nt <= 1 || flops < 1 << 16 {
                    let mut scratch = Scratch::new(self.l_max, c);
                    for (l, band) in bands {
                        work(l, band, &mut scratch);
                    }
                } else {
                    use rayon::prelude::*;
                    bands.reverse();
                    crate::parallel::install(threads, || {
                        bands.into_par_iter().for_each_init(
                            || Scratch::new(self.l_max, c),
                            |scratch, (l, band)| work(l, band, scratch),
                        );
                    });
                }
            }
            Blocks::None => {
                let mut scratch = Scratch::new(self.l_max, c);
                let mut start = 0;
                for l in 0..=self.l_max {
                    let len = (2 * l + 1) * c;
                    self.apply_band(l, None, &coeffs[start..start + len], &mut out[start..start + len], c, &mut scratch);
                    start += len;
                }
            }
            Blocks::OnTheFly => {
                let mut d = WignerD::new(self.beta, self.l_max);
                let mut scratch = Scratch::new(self.l_max, c);
                let mut start = 0;
                for l in 0..=self.l_max {
                    d.advance();
                    let len = (2 * l + 1) * c;
                    self.apply_band_rows(l, &d, &coeffs[start..start + len], &mut out[start..start + len], c, &mut scratch);
                    start += len;
                }
            }
        }
        Ok(())
    }

    /// Rotate coefficients (n, C) into a new vector of the same shape.
    ///
    /// # Errors
    /// As [`Self::apply_into`].
    pub fn apply(&self, coeffs: &[f64], channels: usize, threads: Threads) -> Result<Vec<f64>> {
        let mut out = vec![0.0; coeffs.len()];
        self.apply_into(coeffs, &mut out, channels, threads)?;
        Ok(out)
    }

    /// Rotate a **zonal** function given by its $m = 0$ coefficients $k_l$ (shape (l_max+1, C)):
    /// the result (n, C) is $c_{lm} = \sqrt{4\pi/(2l+1)}\,k_l\,y_l^m(R\hat z)$ (addition
    /// theorem), O(L²) instead of O(L³).
    ///
    /// # Errors
    /// [`CoreError::ShapeMismatch`] unless `zonal.len() == (l_max+1)·channels`.
    pub fn apply_zonal(&self, zonal: &[f64], channels: usize) -> Result<Vec<f64>> {
        let nl = self.l_max + 1;
        if channels == 0 || zonal.len() != nl * channels {
            return Err(CoreError::ShapeMismatch {
                what: "zonal coefficients",
                expected: format!("({nl},) or ({nl}, C) for l_max = {}", self.l_max),
                got: format!("{} values for {channels} channel(s)", zonal.len()),
            });
        }
        let axis = [self.matrix[0][2], self.matrix[1][2], self.matrix[2][2]];
        let y = crate::sh::eval_xyz(&axis, self.l_max, self.cs_phase, Threads::Count(1))?;
        let mut out = vec![0.0; nl * nl * channels];
        for l in 0..nl {
            let f = (4.0 * std::f64::consts::PI / (2 * l + 1) as f64).sqrt();
            for m in -(l as i64)..=(l as i64) {
                let i = (l as i64 * (l as i64 + 1) + m) as usize;
                for ch in 0..channels {
                    out[i * channels + ch] = f * zonal[l * channels + ch] * y[i];
                }
            }
        }
        Ok(out)
    }

    /// One band: Z(γ), then the Y(β) blocks (if any), then Z(α). `x`, `y`: (2l+1, C).
    fn apply_band(&self, l: usize, blocks: Option<(&[f64], &[f64])>, x: &[f64], y: &mut [f64], c: usize, s: &mut Scratch) {
        let li = l as i64;
        let at = |m: i64| ((m + li) as usize) * c;
        // gather after Z(γ): xc[m] (m = 0..=l) and xs[m-1] (m = 1..=l, the −m row)
        let (xc, xs) = (&mut s.xc[..(l + 1) * c], &mut s.xs[..l * c]);
        xc[..c].copy_from_slice(&x[at(0)..at(0) + c]);
        for m in 1..=l {
            let (cg, sg) = self.zg[m];
            let (p, n) = (at(m as i64), at(-(m as i64)));
            for ch in 0..c {
                let (a, b) = (x[p + ch], x[n + ch]);
                xc[m * c + ch] = a * cg - b * sg;
                xs[(m - 1) * c + ch] = a * sg + b * cg;
            }
        }
        let (yc, ys) = (&mut s.yc[..(l + 1) * c], &mut s.ys[..l * c]);
        match blocks {
            Some((cb, sb)) => {
                matmul(cb, xc, yc, l + 1, c);
                matmul(sb, xs, ys, l, c);
            }
            None => {
                yc.copy_from_slice(xc);
                ys.copy_from_slice(xs);
            }
        }
        // Z(α), scatter
        y[at(0)..at(0) + c].copy_from_slice(&yc[..c]);
        for m in 1..=l {
            let (ca, sa) = self.za[m];
            let (p, n) = (at(m as i64), at(-(m as i64)));
            for ch in 0..c {
                let (a, b) = (yc[m * c + ch], ys[(m - 1) * c + ch]);
                y[p + ch] = a * ca - b * sa;
                y[n + ch] = a * sa + b * ca;
            }
        }
    }
}

impl Rotation {
    /// One band straight from Wigner's rows, without forming the blocks (on-the-fly plans):
    /// $C_{m'\cdot}\,x_c = d_{m'\cdot}\cdot u$ and $S_{m'\cdot}\,x_s = d_{m'\cdot}\cdot v$ with the
    /// symmetrised vectors $u_{\pm m} = (\pm1)^m x_{c,m}$, $u_0 = \sqrt2\,x_{c,0}$ and
    /// $v_{\pm m} = \pm(\pm1)^m x_{s,m}$, $v_0 = 0$ (the block formulas in the module docs
    /// regrouped): two contiguous dot products of length 2l+1 per output row.
    fn apply_band_rows(&self, l: usize, d: &WignerD, x: &[f64], y: &mut [f64], c: usize, s: &mut Scratch) {
        let li = l as i64;
        let at = |m: i64| ((m + li) as usize) * c;
        let flip = |m: usize| if !self.cs_phase && m % 2 == 1 { -1.0 } else { 1.0 };
        let w = (2 * l + 1) * c;
        let (u, v) = (&mut s.u[..w], &mut s.v[..w]);
        // Z(γ), the phase flip, and the symmetrised vectors
        for ch in 0..c {
            u[l * c + ch] = std::f64::consts::SQRT_2 * x[at(0) + ch];
            v[l * c + ch] = 0.0;
        }
        let mut sign = -1.0;
        for m in 1..=l {
            let (cg, sg) = self.zg[m];
            let (p, n) = (at(m as i64), at(-(m as i64)));
            let f = flip(m);
            for ch in 0..c {
                let (a, b) = (x[p + ch], x[n + ch]);
                let xc = (a * cg - b * sg) * f;
                let xs = (a * sg + b * cg) * f;
                u[(l + m) * c + ch] = xc;
                u[(l - m) * c + ch] = sign * xc;
                v[(l + m) * c + ch] = xs;
                v[(l - m) * c + ch] = -sign * xs;
            }
            sign = -sign;
        }
        let (yc, ys) = (&mut s.yc[..(l + 1) * c], &mut s.ys[..l.max(1) * c]);
        for mp in 0..=l {
            let row = d.row(mp as i64);
            matmul(row, u, &mut yc[mp * c..(mp + 1) * c], 2 * l + 1, c);
            if mp == 0 {
                yc[..c].iter_mut().for_each(|t| *t *= std::f64::consts::FRAC_1_SQRT_2);
            } else {
                matmul(row, v, &mut ys[(mp - 1) * c..mp * c], 2 * l + 1, c);
            }
        }
        // phase flip back, Z(α), scatter
        y[at(0)..at(0) + c].copy_from_slice(&yc[..c]);
        for m in 1..=l {
            let (ca, sa) = self.za[m];
            let (p, n) = (at(m as i64), at(-(m as i64)));
            let f = flip(m);
            for ch in 0..c {
                let (a, b) = (yc[m * c + ch] * f, ys[(m - 1) * c + ch] * f);
                y[p + ch] = a * ca - b * sa;
                y[n + ch] = a * sa + b * ca;
            }
        }
    }
}

/// Per-thread buffers of one band.
struct Scratch {
    xc: Vec<f64>,
    xs: Vec<f64>,
    yc: Vec<f64>,
    ys: Vec<f64>,
    /// (2l+1, C) symmetrised inputs of [`Rotation::apply_band_rows`]
    u: Vec<f64>,
    v: Vec<f64>,
}

impl Scratch {
    fn new(l_max: usize, c: usize) -> Self {
        let n = (l_max + 1) * c;
        let w = (2 * l_max + 1) * c;
        Scratch { xc: vec![0.0; n], xs: vec![0.0; n], yc: vec![0.0; n], ys: vec![0.0; n], u: vec![0.0; w], v: vec![0.0; w] }
    }
}

/// y (n, C) = A (n, n) · x (n, C), row-major.
fn matmul(a: &[f64], x: &[f64], y: &mut [f64], n: usize, c: usize) {
    if n == 0 {
        return;
    }
    if c == 1 {
        for (row, out) in a.chunks_exact(n).zip(y.iter_mut()) {
            *out = dot(row, x);
        }
    } else {
        // the same summation order as `dot`, channel by channel, so one channel of a
        // multi-channel input rotates to the same bits as that channel alone
        let mut acc = vec![0.0f64; 4 * c];
        let full = n / 4 * 4;
        for (row, out) in a.chunks_exact(n).zip(y.chunks_exact_mut(c)) {
            acc.fill(0.0);
            for k in (0..full).step_by(4) {
                for q in 0..4 {
                    let r = row[k + q];
                    let xr = &x[(k + q) * c..(k + q + 1) * c];
                    for (o, &v) in acc[q * c..(q + 1) * c].iter_mut().zip(xr) {
                        *o += r * v;
                    }
                }
            }
            for ch in 0..c {
                out[ch] = (acc[ch] + acc[2 * c + ch]) + (acc[c + ch] + acc[3 * c + ch]);
            }
            for k in full..n {
                let r = row[k];
                for (o, &v) in out.iter_mut().zip(&x[k * c..(k + 1) * c]) {
                    *o += r * v;
                }
            }
        }
    }
}

/// Dot product with four independent accumulators (so it vectorises and pipelines); the
/// summation order is fixed, so results never depend on threads.
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let (ac, ar) = a.split_at(a.len() / 4 * 4);
    let (bc, br) = b[..a.len()].split_at(a.len() / 4 * 4);
    for (x, y) in ac.chunks_exact(4).zip(bc.chunks_exact(4)) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut s = (acc[0] + acc[2]) + (acc[1] + acc[3]);
    for (x, y) in ar.iter().zip(br) {
        s += x * y;
    }
    s
}

/// The cosine block (l+1)² and sine block l² of band `l` from Wigner's d (module docs).
fn fill_blocks(d: &WignerD, l: usize, cs_phase: bool, c: &mut [f64], s: &mut [f64]) {
    let n = l + 1;
    let sqrt2 = std::f64::consts::SQRT_2;
    for mp in 0..=l {
        let row = d.row(mp as i64); // d_{m', m} at m + l
        let (neg, pos) = (&row[..l], &row[l + 1..]); // m = −l..−1 and 1..=l
        let crow = &mut c[mp * n..(mp + 1) * n];
        // (−1)^{m'+m} conjugates both blocks when the phase is off
        let flip = |m: usize| if !cs_phase && (mp + m) % 2 == 1 { -1.0 } else { 1.0 };
        crow[0] = if mp == 0 { row[l] } else { sqrt2 * row[l] * flip(0) };
        let scale = if mp == 0 { std::f64::consts::FRAC_1_SQRT_2 } else { 1.0 };
        let mut sign = -1.0; // (−1)^m for m = 1
        for m in 1..=l {
            let (a, b) = (pos[m - 1], sign * neg[l - m]);
            crow[m] = (a + b) * scale * flip(m);
            if mp > 0 {
                s[(mp - 1) * l + (m - 1)] = (a - b) * flip(m);
            }
            sign = -sign;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Closed form d^1 and d^2 (Varshalovich 4.16).
    #[test]
    fn wigner_d_small_closed_forms() {
        let b = 0.7f64;
        let (s, c) = b.sin_cos();
        let mut d = WignerD::new(b, 2);
        d.advance();
        assert!((d.get(0, 0) - 1.0).abs() < 1e-15);
        d.advance();
        let r2 = std::f64::consts::SQRT_2;
        let want1 = [
            (1, 1, (1.0 + c) / 2.0),
            (1, 0, -s / r2),
            (1, -1, (1.0 - c) / 2.0),
            (0, 1, s / r2),
            (0, 0, c),
            (0, -1, -s / r2),
            (-1, 1, (1.0 - c) / 2.0),
            (-1, 0, s / r2),
            (-1, -1, (1.0 + c) / 2.0),
        ];
        for (mp, m, v) in want1 {
            assert!((d.get(mp, m) - v).abs() < 1e-15, "d1[{mp}][{m}] = {} vs {v}", d.get(mp, m));
        }
        d.advance();
        let want2 = [
            (2, 2, (1.0 + c).powi(2) / 4.0),
            (2, 1, -(1.0 + c) * s / 2.0),
            (2, 0, (3.0f64 / 8.0).sqrt() * s * s),
            (1, 1, (2.0 * c * c + c - 1.0) / 2.0),
            (1, 0, -(1.5f64).sqrt() * s * c),
            (0, 0, (3.0 * c * c - 1.0) / 2.0),
            (1, -1, (-2.0 * c * c + c + 1.0) / 2.0),
            (0, 2, (3.0f64 / 8.0).sqrt() * s * s),
            (-1, 0, (1.5f64).sqrt() * s * c),
        ];
        for (mp, m, v) in want2 {
            assert!((d.get(mp, m) - v).abs() < 1e-15, "d2[{mp}][{m}] = {} vs {v}", d.get(mp, m));
        }
    }

    #[test]
    fn euler_round_trip_near_gimbal() {
        for &(a, b, g) in &[(0.3, 1e-9, -1.2), (2.0, std::f64::consts::PI - 1e-9, 0.4), (0.1, 0.0, 0.2), (-3.0, 1.3, 3.1)] {
            let r = euler_zyz_matrix(a, b, g);
            let (a2, b2, g2) = matrix_to_euler_zyz(&r);
            let r2 = euler_zyz_matrix(a2, b2, g2);
            for i in 0..3 {
                for j in 0..3 {
                    assert!((r[i][j] - r2[i][j]).abs() < 1e-14, "{a} {b} {g}: {:?} vs {:?}", r, r2);
                }
            }
        }
    }

    #[test]
    fn quaternion_round_trip() {
        let q = [0.3f64, -0.5, 0.7, 0.2];
        let r = quaternion_matrix(q).unwrap();
        let q2 = matrix_quaternion(&r);
        let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        for k in 0..4 {
            assert!((q2[k] - q[k] / n).abs() < 1e-15);
        }
        assert!(quaternion_matrix([0.0; 4]).is_err());
    }

    #[test]
    fn l1_block_is_the_matrix() {
        // with the CS phase y_1^{-1}, y_1^0, y_1^1 ∝ −y, z, −x: D^1 = P R P⁻¹ with P the permutation/sign
        let rot = Rotation::from_euler_zyz(0.4, 1.1, -0.8, 1, true).unwrap();
        let d = rot.band_matrix(1).unwrap();
        let r = rot.matrix();
        // basis vectors: index 0 → −y, 1 → z, 2 → −x
        let basis = [(1usize, -1.0), (2usize, 1.0), (0usize, -1.0)];
        for (i, &(ai, si)) in basis.iter().enumerate() {
            for (j, &(aj, sj)) in basis.iter().enumerate() {
                assert!((d[i * 3 + j] - si * sj * r[ai][aj]).abs() < 1e-15);
            }
        }
    }
}
