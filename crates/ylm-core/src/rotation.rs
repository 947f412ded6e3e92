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
//! # The algorithm: two fixed 90° turns
//! $R_y(\beta) = R_x(-\tfrac\pi2)\,R_z(\beta)\,R_x(\tfrac\pi2)$ and
//! $R_x(-\tfrac\pi2) = R_z(-\tfrac\pi2)R_y(-\tfrac\pi2)R_z(\tfrac\pi2)$ give
//! $$ R_z(\alpha)R_y(\beta)R_z(\gamma) = R_z(\alpha-\tfrac\pi2)\,R_y(-\tfrac\pi2)\,R_z(\beta)\,
//!    R_y(\tfrac\pi2)\,R_z(\gamma+\tfrac\pi2), $$
//! so with $J = Y(\tfrac\pi2)$ the coefficients rotate as
//! $c' = Z(\alpha-\tfrac\pi2)\,J^\top Z(\beta)\,J\,Z(\gamma+\tfrac\pi2)\,c$: three O(L²)
//! z-rotations and two products with one fixed matrix that does not depend on the rotation
//! (the "J matrix" route of pyshtools' `SHRotateRealCoef` and of Green's "Gritty Details").
//! $J$ is special:
//! - $d^l_{m',-m}(\tfrac\pi2) = (-1)^{l+m'} d^l_{m'm}(\tfrac\pi2)$, so $C_{m'm}$ vanishes
//!   unless $l+m'+m$ is even and $S_{m'm}$ unless it is odd: each block is a checkerboard,
//!   stored as two dense blocks by parity (about $l^2$ values per band, $L^3/3$ in all), and
//!   a product with $J$ costs $l^2$ multiply-adds per band and channel;
//! - $d_{mm'} = (-1)^{m-m'} d_{m'm}$ gives $J^\top = PJP$ with $P = \mathrm{diag}((-1)^m)$,
//!   which on the parity blocks is a sign: $J^\top$ is $J$ with $C$ negated for odd $l$ and
//!   $S$ for even $l$;
//! - its entries come from the Gumerov–Duraiswami recurrence ([`fill_j_band`]), each band
//!   alone from closed-form starting values, so bands are independent (parallel, and
//!   computable on the fly with O(l²) memory) and nothing under- or overflows at any degree
//!   (at β = π/2 no starting value is tiny; at a general β it would be $\sin^m\beta$).
//!
//! Without the Condon–Shortley phase both blocks are conjugated by $P$, i.e. $J \to J^\top$:
//! $c' = Z(\alpha-\tfrac\pi2)\,J\,Z(\beta)\,J^\top Z(\gamma+\tfrac\pi2)\,c$.
//!
//! # Cost
//! Applying is $\tfrac23 L^3$ multiply-adds per channel (two products with $J$). The blocks
//! live in a process-wide table up to [`J_TABLE_L_MAX`] (5.6 MB), built once; above it (or
//! with [`Storage::OnTheFly`]) each apply recomputes them band by band, about
//! $\tfrac13 L^3$ multiply-adds more, in O(L²) memory. A rotation about z alone (β = 0) is
//! O(L²). Building a plan is O(L) (the cos/sin of mα, mβ, mγ).
//!
//! # Wigner d by Risbo's recurrence
//! [`WignerD`] gives $d^l(\beta)$ at any angle, band after band, for dense band matrices of
//! a general β and as an independent oracle: $d^j(\beta)$ for $j = 0, \tfrac12, 1, \ldots$
//! follows from $d^{j-1/2}$ by coupling a spin ½ (Risbo, "Fourier transform summation of
//! Legendre series and D-functions", J. Geodesy 70 (1996) 383–396, eq. 9). With
//! $p = \cos\frac\beta2$, $q = \sin\frac\beta2$ and indices $i = j + m$, $k = j + m'$ in
//! $0..=2j$:
//! $$ d^j_{ik} = \tfrac{1}{2j}\Big[\sqrt{ik}\,p\,d_{i-1,k-1} - \sqrt{i(2j-k)}\,q\,d_{i-1,k}
//!     + \sqrt{(2j-i)k}\,q\,d_{i,k-1} + \sqrt{(2j-i)(2j-k)}\,p\,d_{i,k}\Big] $$
//! with $d = d^{j-1/2}$ on the right. Each step is an exact composition of unitary maps, so
//! rounding errors grow only like $\sqrt{j}\,\varepsilon$ and nothing under- or overflows
//! (ducc0's `rotate_alm` uses the same recurrence). Only the rows $m \ge -1$ are computed;
//! the one row below that the next step needs comes from the symmetry
//! $d_{-1,m'} = (-1)^{1+m'} d_{1,-m'}$.

use std::sync::Arc;

use crate::error::{CoreError, Result};
use crate::parallel::Threads;

/// Tolerance on $\lVert R^\top R - I\rVert_{\max}$ and $|\det R - 1|$ for a matrix to count
/// as a rotation (float32 input rounded to f64 passes; anything visibly skewed does not).
pub const ORTHOGONALITY_TOLERANCE: f64 = 1e-6;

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

/// Where a plan takes the blocks of $J = Y(\pi/2)$ from (they do not depend on the rotation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Storage {
    /// The process-wide table while `l_max <=` [`J_TABLE_L_MAX`] (L³/3 doubles: 5.6 MB at
    /// l_max = 128, built once per process), else each band's blocks afresh on every apply.
    #[default]
    Auto,
    /// Always the process-wide table, grown to this `l_max` (45 MB at l_max = 256): fastest
    /// for many rotations at one large `l_max`.
    Stored,
    /// Never the table: every apply recomputes each band's blocks (memory O(L²)).
    OnTheFly,
}

/// Largest `l_max` for which [`Storage::Auto`] keeps $J$ in the process-wide table.
pub const J_TABLE_L_MAX: usize = 128;

/// Largest `l_max` [`Storage::Stored`] accepts (its table is about 6 GB there).
pub const J_TABLE_STORED_L_MAX: usize = 1300;

/// Number of $m \equiv a \pmod 2$ with `lo <= m <= l`.
fn parity_count(l: usize, lo: usize, a: usize) -> usize {
    let first = if lo % 2 == a { lo } else { lo + 1 };
    if first > l {
        0
    } else {
        (l - first) / 2 + 1
    }
}

/// The four square parity blocks of band `l` of $J$, in the order $C_0, C_1, S_0, S_1$
/// (module docs): dimensions and offsets into the band's slice.
#[derive(Debug, Clone, Copy)]
struct JLayout {
    dim: [usize; 4],
    off: [usize; 5],
}

impl JLayout {
    fn new(l: usize) -> Self {
        let dim = [parity_count(l, 0, 0), parity_count(l, 0, 1), parity_count(l, 1, 0), parity_count(l, 1, 1)];
        let mut off = [0; 5];
        for k in 0..4 {
            off[k + 1] = off[k] + dim[k] * dim[k];
        }
        JLayout { dim, off }
    }
    fn len(&self) -> usize {
        self.off[4]
    }
}

/// $N_k^m = \sqrt{(k-m)!/(k+m)!}\,P_k^m(0)$ (no Condon–Shortley phase) for $m = 0..=k$ into
/// `out[..=k]`: zero where $k+m$ is odd, else $(-1)^{(k-m)/2}\,g_{k,m}$ with
/// $g_{k,m+2}/g_{k,m} = \sqrt{(k+m+1)(k-m)/((k-m-1)(k+m+2))}$ from
/// $g_{k,0} = (k-1)!!/k!!$ or $g_{k,1} = k!!/((k-1)!!\sqrt{k(k+1)})$: every factor is O(1),
/// so nothing under- or overflows at any degree.
fn legendre_at_equator(k: usize, out: &mut [f64]) {
    out[..=k].fill(0.0);
    let m0 = k % 2;
    let mut g = if m0 == 0 {
        (1..=k / 2).fold(1.0, |p, j| p * (2 * j - 1) as f64 / (2 * j) as f64)
    } else {
        (1..=(k - 1) / 2).fold(1.0, |p, j| p * (2 * j + 1) as f64 / (2 * j) as f64) / ((k * (k + 1)) as f64).sqrt()
    };
    let mut m = m0;
    loop {
        out[m] = if ((k - m) / 2) % 2 == 0 { g } else { -g };
        if m + 2 > k {
            break;
        }
        g *= (((k + m + 1) * (k - m)) as f64 / ((k - m - 1) * (k + m + 2)) as f64).sqrt();
        m += 2;
    }
}

/// Buffers of the Gumerov–Duraiswami recurrence for one band.
#[derive(Debug, Default)]
struct GdScratch {
    rows: [Vec<f64>; 3],
    next_band: Vec<f64>,
    dd: Vec<f64>,
}

/// Band `l` of $J = Y(\pi/2)$ (Condon–Shortley phase) as its four parity blocks
/// ([`JLayout`]) into `out`.
///
/// $d_{m'm} = d^l_{m'm}(\pi/2)$ on the triangle $0 \le m' \le m \le l$ by the recurrence of
/// Gumerov & Duraiswami ("Recursive computation of spherical harmonic rotation coefficients of
/// large degree", 2015, Sec. 5.1, their $H^{m',m}_n = (-1)^{m'+m} d_{m'm}$ here), which stays
/// stable to very high degree; at $\beta = \pi/2$ its starting values are closed forms:
/// - row 0: $d_{0m} = N_l^m$ ([`legendre_at_equator`]);
/// - row 1: $d_{1m} = \big[\tfrac12\sqrt{(l+m+1)(l+m+2)}\,N_{l+1}^{m+1}
///   + \tfrac12\sqrt{(l-m+1)(l-m+2)}\,N_{l+1}^{m-1} + \sqrt{(l+1)^2-m^2}\,N_{l+1}^m\big]/\sqrt{l(l+1)}$;
/// - then $e_{m'}\,d_{m'+1,m} = e_{m'-1}\,d_{m'-1,m} + e_{m-1}\,d_{m',m-1} - e_m\,d_{m',m+1}$
///   with $e_m = \tfrac12\sqrt{(l-m)(l+m+1)}$.
///
/// The rest follows by $d_{mm'} = (-1)^{m-m'} d_{m'm}$; the signs of the recurrence were
/// fixed against Wigner's explicit sum and are tested against Risbo's recurrence.
#[inline(always)]
fn fill_j_band(l: usize, out: &mut [f64], s: &mut GdScratch) {
    let lay = JLayout::new(l);
    let out = &mut out[..lay.len()];
    let w = l + 3;
    for r in s.rows.iter_mut() {
        r.clear();
        r.resize(w, 0.0);
    }
    s.next_band.clear();
    s.next_band.resize(w + 1, 0.0);
    s.dd.clear();
    s.dd.extend((0..=l + 1).map(|m| if m <= l { 0.5 * (((l - m) * (l + m + 1)) as f64).sqrt() } else { 0.0 }));
    legendre_at_equator(l, &mut s.rows[0]);
    scatter_j_row(l, &lay, out, 0, &s.rows[0]);
    if l == 0 {
        return;
    }
    legendre_at_equator(l + 1, &mut s.next_band);
    {
        let nb = &s.next_band;
        let inv = 1.0 / ((l * (l + 1)) as f64).sqrt();
        let row1 = &mut s.rows[1];
        for m in 1..=l {
            let a = 0.5 * (((l + m + 1) * (l + m + 2)) as f64).sqrt() * nb[m + 1];
            let b = 0.5 * (((l - m + 1) * (l - m + 2)) as f64).sqrt() * nb[m - 1];
            let c = (((l + 1) * (l + 1) - m * m) as f64).sqrt() * nb[m];
            row1[m] = (a + b + c) * inv;
        }
    }
    scatter_j_row(l, &lay, out, 1, &s.rows[1]);
    for mp in 1..l {
        // rows mp−1, mp, mp+1 live in rows[(mp−1)%3], rows[mp%3], rows[(mp+1)%3]
        let [r0, r1, r2] = &mut s.rows;
        let (prev, cur, next) = match mp % 3 {
            0 => (&*r2, &*r0, r1),
            1 => (&*r0, &*r1, r2),
            _ => (&*r1, &*r2, r0),
        };
        let dd = &s.dd;
        let (e_prev, inv) = (dd[mp - 1], 1.0 / dd[mp]);
        let lo = mp + 1;
        // equal-length forward slices: vectorises
        let (p, cm, cp) = (&prev[lo..=l], &cur[lo - 1..l], &cur[lo + 1..=l + 1]);
        let (em1, em) = (&dd[lo - 1..l], &dd[lo..=l]);
        let dst = &mut next[lo..=l];
        for k in 0..dst.len() {
            dst[k] = (e_prev * p[k] + em1[k] * cm[k] - em[k] * cp[k]) * inv;
        }
        next[l + 1] = 0.0;
        scatter_j_row(l, &lay, out, mp + 1, next);
    }
    mirror_j(l, &lay, out);
}

/// Put row `mp` of the triangle ($d_{m'm}$ for $m \ge m'$) into the blocks, contiguously:
/// $C_{m'm} = f\,d_{m'm}$ where $l+m'+m$ is even, $S_{m'm} = f\,d_{m'm}$ where it is odd,
/// with $f = 2$, or $\sqrt2$ if one of $m', m$ is 0, or 1 if both are. The entries below
/// the diagonal come afterwards from [`mirror_j`].
#[inline(always)]
fn scatter_j_row(l: usize, lay: &JLayout, out: &mut [f64], mp: usize, row: &[f64]) {
    let a = mp & 1;
    let even_l = l % 2 == 0;
    // cosine block: m ≡ l + m' (mod 2), slots m >> 1 from start >> 1 on
    let start = if even_l { mp } else { mp + 1 };
    let base = lay.off[a] + (mp >> 1) * lay.dim[a];
    if start <= l {
        let cnt = (l - start) / 2 + 1;
        let dst = &mut out[base + (start >> 1)..base + (start >> 1) + cnt];
        let src = &row[start..start + 2 * cnt - 1];
        if mp > 0 {
            for (t, d) in dst.iter_mut().enumerate() {
                *d = 2.0 * src[2 * t];
            }
        } else {
            for (t, d) in dst.iter_mut().enumerate() {
                *d = std::f64::consts::SQRT_2 * src[2 * t];
            }
            if start == 0 {
                dst[0] = row[0];
            }
        }
    }
    // sine block (m' ≥ 1): m ≡ l + m' + 1, slots (m − 1) >> 1
    if mp > 0 {
        let start = if even_l { mp + 1 } else { mp };
        if start <= l {
            let cnt = (l - start) / 2 + 1;
            let base = lay.off[2 + a] + ((mp - 1) >> 1) * lay.dim[2 + a] + ((start - 1) >> 1);
            let dst = &mut out[base..base + cnt];
            let src = &row[start..start + 2 * cnt - 1];
            for (t, d) in dst.iter_mut().enumerate() {
                *d = 2.0 * src[2 * t];
            }
        }
    }
}

/// Fill the entries below the diagonal ($m < m'$) from those above by
/// $d_{m'm} = (-1)^{m'-m} d_{mm'}$: block $X_a$ (rows of parity $a$) gets
/// $X_a[j][k] = \sigma\,X_b[k][j]$ from its partner $X_b$ (columns of parity $a$), with
/// $\sigma = (-1)^l$ for $C$ and $(-1)^{l+1}$ for $S$.
#[inline(always)]
fn mirror_j(l: usize, lay: &JLayout, out: &mut [f64]) {
    // slot k ↔ m = 2k + off: cosine off = a; sine off = 1 (odd) or 2 (even). Row j of X_a
    // has m' = 2j + off_a, so its entries below the diagonal are the k < (2j + off_a −
    // off_b + 1) / 2 of partner parity b.
    let sign_c = if l % 2 == 0 { 1.0 } else { -1.0 };
    for (first, sine, par, sigma) in [(0usize, false, l & 1, sign_c), (2, true, (l + 1) & 1, -sign_c)] {
        let off = |a: usize| if sine { 2 - a } else { a };
        for a in 0..2 {
            let b = a ^ par;
            let (xa, xb, n) = (lay.off[first + a], lay.off[first + b], lay.dim[first + a]);
            for j in 0..n {
                let count = ((2 * j + off(a) + 1).saturating_sub(off(b)) / 2).min(n);
                for k in 0..count {
                    out[xa + j * n + k] = sigma * out[xb + k * n + j];
                }
            }
        }
    }
}

/// Bands `0..=l_max` of $J$, contiguous, band `l` at `offsets[l]`.
#[derive(Debug)]
struct JTable {
    l_max: usize,
    offsets: Vec<usize>,
    data: Vec<f64>,
}

impl JTable {
    fn build(l_max: usize, reuse: Option<&JTable>) -> Self {
        let mut offsets = Vec::with_capacity(l_max + 2);
        let mut total = 0;
        for l in 0..=l_max {
            offsets.push(total);
            total += JLayout::new(l).len();
        }
        offsets.push(total);
        let mut data = vec![0.0; total];
        let mut s = GdScratch::default();
        let start = match reuse {
            Some(t) => {
                let n = t.offsets[t.l_max + 1];
                data[..n].copy_from_slice(&t.data[..n]);
                t.l_max + 1
            }
            None => 0,
        };
        for l in start..=l_max {
            fill_j_band(l, &mut data[offsets[l]..offsets[l + 1]], &mut s);
        }
        JTable { l_max, offsets, data }
    }

    fn band(&self, l: usize) -> &[f64] {
        &self.data[self.offsets[l]..self.offsets[l + 1]]
    }
}

/// The process-wide table of $J$, grown on demand (never shrunk).
static J_TABLE: std::sync::Mutex<Option<Arc<JTable>>> = std::sync::Mutex::new(None);

fn j_table(l_max: usize) -> Arc<JTable> {
    let mut guard = J_TABLE.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(t) = guard.as_ref() {
        if t.l_max >= l_max {
            return t.clone();
        }
    }
    // grow geometrically inside the automatic range, so a sweep over l_max builds O(1) times
    let old = guard.as_ref().map_or(0, |t| t.l_max);
    let target = l_max.max((2 * old).min(J_TABLE_L_MAX));
    let t = Arc::new(JTable::build(target, guard.as_deref()));
    *guard = Some(t.clone());
    t
}

/// How a plan gets its blocks.
#[derive(Debug, Clone)]
enum Blocks {
    /// β = 0 (a rotation about z only): $Z(\alpha+\gamma)$, no $J$ at all.
    ZOnly,
    /// $J$ from the process-wide table.
    Table(Arc<JTable>),
    /// $J$ recomputed band by band on every apply.
    OnTheFly,
}

/// A rotation of real SH coefficients up to `l_max`: a plan (the cos/sin of the three angles
/// per m, and a handle on $J$) built once and applied to many coefficient sets and channels.
/// Plans are immutable and `Sync`.
#[derive(Debug, Clone)]
pub struct Rotation {
    l_max: usize,
    cs_phase: bool,
    alpha: f64,
    beta: f64,
    gamma: f64,
    matrix: [[f64; 3]; 3],
    /// (cos mφ, sin mφ), m = 0..=l_max, for φ = α − π/2, β, γ + π/2 (or α, 0, γ when β = 0)
    za: Vec<(f64, f64)>,
    zb: Vec<(f64, f64)>,
    zg: Vec<(f64, f64)>,
    storage: Storage,
    blocks: Blocks,
}

impl Rotation {
    /// The rotation $R_z(\alpha)R_y(\beta)R_z(\gamma)$ (angles in radians).
    ///
    /// # Errors
    /// [`CoreError::InvalidArgument`] for non-finite angles; [`CoreError::LMaxOutOfRange`].
    pub fn from_euler_zyz(alpha: f64, beta: f64, gamma: f64, l_max: usize, cs_phase: bool) -> Result<Self> {
        Self::from_euler_zyz_with(alpha, beta, gamma, l_max, cs_phase, Storage::Auto)
    }

    /// [`Self::from_euler_zyz`] with an explicit [`Storage`] policy.
    ///
    /// # Errors
    /// As [`Self::from_euler_zyz`].
    pub fn from_euler_zyz_with(alpha: f64, beta: f64, gamma: f64, l_max: usize, cs_phase: bool, storage: Storage) -> Result<Self> {
        crate::sh::check_l_max(l_max as i64)?;
        if storage == Storage::Stored && l_max > J_TABLE_STORED_L_MAX {
            return Err(CoreError::InvalidArgument {
                name: "storage",
                message: format!(
                    "Storage::Stored keeps J for every band (about l_max³/3 doubles); expected l_max <= {J_TABLE_STORED_L_MAX} (6 GB), got {l_max}: use Storage::Auto or OnTheFly"
                ),
            });
        }
        for (name, v) in [("alpha", alpha), ("beta", beta), ("gamma", gamma)] {
            if !v.is_finite() {
                return Err(CoreError::InvalidArgument {
                    name: "euler angles",
                    message: format!("expected finite angles in radians, got {name} = {v}"),
                });
            }
        }
        let matrix = euler_zyz_matrix(alpha, beta, gamma);
        Ok(Self::build(alpha, beta, gamma, matrix, l_max, cs_phase, storage))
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

    #[allow(clippy::too_many_arguments)]
    fn build(alpha: f64, beta: f64, gamma: f64, matrix: [[f64; 3]; 3], l_max: usize, cs_phase: bool, storage: Storage) -> Self {
        let trig = |a: f64| (0..=l_max).map(|m| { let (s, c) = (m as f64 * a).sin_cos(); (c, s) }).collect::<Vec<_>>();
        let half_pi = std::f64::consts::FRAC_PI_2;
        let (blocks, za, zb, zg) = if beta == 0.0 {
            (Blocks::ZOnly, trig(alpha), Vec::new(), trig(gamma))
        } else {
            let blocks = match storage {
                Storage::Stored => Blocks::Table(j_table(l_max)),
                Storage::Auto if l_max <= J_TABLE_L_MAX => Blocks::Table(j_table(l_max)),
                _ => Blocks::OnTheFly,
            };
            (blocks, trig(alpha - half_pi), trig(beta), trig(gamma + half_pi))
        };
        Rotation { l_max, cs_phase, alpha, beta, gamma, matrix, za, zb, zg, storage, blocks }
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
    /// Whether the plan reads $J$ from the process-wide table (else it recomputes $J$ on
    /// every apply, or needs none for a rotation about z).
    pub fn is_stored(&self) -> bool {
        matches!(self.blocks, Blocks::Table(_))
    }

    /// The inverse rotation $R^{-1} = R_z(-\gamma)R_y(-\beta)R_z(-\alpha)$ (O(L) to build).
    pub fn inverse(&self) -> Rotation {
        let m = self.matrix;
        let mt = [[m[0][0], m[1][0], m[2][0]], [m[0][1], m[1][1], m[2][1]], [m[0][2], m[1][2], m[2][2]]];
        Self::build(-self.gamma, -self.beta, -self.alpha, mt, self.l_max, self.cs_phase, self.storage)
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
        Ok(Self::build(a, b, g, euler_zyz_matrix(a, b, g), self.l_max, self.cs_phase, self.storage))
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
        // the band's columns are its images of the unit vectors: one (n, n) apply
        let mut eye = vec![0.0; n * n];
        for j in 0..n {
            eye[j * n + j] = 1.0;
        }
        let mut out = vec![0.0; n * n];
        let mut scratch = Scratch::default();
        self.apply_band(l, &eye, &mut out, n, &mut scratch);
        Ok(out)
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
    /// Bands are independent and each is computed the same way whatever the split, so the
    /// result has the same bits for any thread count, and one channel of a multi-channel
    /// input rotates to the same bits as that channel alone.
    ///
    /// # Errors
    /// [`CoreError::ShapeMismatch`] for other lengths.
    pub fn apply_into(&self, coeffs: &[f64], out: &mut [f64], channels: usize, threads: Threads) -> Result<()> {
        self.check(coeffs.len(), channels)?;
        self.check(out.len(), channels)?;
        let c = channels;
        let nt = threads.resolve();
        // work ≈ Σ l² (channels + recurrence) multiply-adds
        let work = (self.l_max + 1).pow(3) / 3 * (c + usize::from(matches!(self.blocks, Blocks::OnTheFly)) * 2);
        if nt <= 1 || work < 1 << 17 {
            crate::sh::dispatch_v3(SerialApply { rot: self, coeffs, out, c });
        } else {
            let mut bands: Vec<(usize, &mut [f64])> = Vec::with_capacity(self.l_max + 1);
            let mut rest = &mut out[..];
            for l in 0..=self.l_max {
                let (band, tail) = rest.split_at_mut((2 * l + 1) * c);
                bands.push((l, band));
                rest = tail;
            }
            bands.reverse(); // largest first, for balance
            use rayon::prelude::*;
            crate::parallel::install(threads, || {
                bands.into_par_iter().for_each_init(Scratch::default, |scratch, (l, band)| {
                    crate::sh::dispatch_v3(BandApply { rot: self, l, x: &coeffs[l * l * c..(l + 1) * (l + 1) * c], y: band, c, s: scratch });
                });
            });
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

    /// One band, `x` and `y` of shape (2l+1, C):
    /// $Z(\alpha-\tfrac\pi2)\,J^\top Z(\beta)\,J\,Z(\gamma+\tfrac\pi2)$ with the phase, or
    /// $Z(\alpha-\tfrac\pi2)\,J\,Z(\beta)\,J^\top Z(\gamma+\tfrac\pi2)$ without it (module docs).
    #[inline(always)]
    fn apply_band(&self, l: usize, x: &[f64], y: &mut [f64], c: usize, s: &mut Scratch) {
        let li = l as i64;
        let at = |m: i64| ((m + li) as usize) * c;
        let lay = JLayout::new(l);
        s.resize(&lay, c);
        let dim = lay.dim;
        // gather after Z(γ'): cosine part into xv[m & 1] at slot m >> 1, sine part (the −m
        // rows) into xv[2 + (m & 1)] at slot (m − 1) >> 1; channel-major
        for ch in 0..c {
            s.xv[0][ch * dim[0]] = x[at(0) + ch];
        }
        for m in 1..=l {
            let (cg, sg) = self.zg[m];
            let (p, n) = (at(m as i64), at(-(m as i64)));
            let (a, kc, ks) = (m & 1, m >> 1, (m - 1) >> 1);
            for ch in 0..c {
                let (u, v) = (x[p + ch], x[n + ch]);
                s.xv[a][ch * dim[a] + kc] = u * cg - v * sg;
                s.xv[2 + a][ch * dim[2 + a] + ks] = u * sg + v * cg;
            }
        }
        let sign = if let Blocks::ZOnly = self.blocks {
            // no J: y = x
            for k in 0..4 {
                let (src, dst) = (&s.xv[k], &mut s.yv[k]);
                dst[..dim[k] * c].copy_from_slice(&src[..dim[k] * c]);
            }
            (1.0, 1.0)
        } else {
            let fresh;
            let j: &[f64] = match &self.blocks {
                Blocks::Table(t) => t.band(l),
                _ => {
                    if s.j.len() < lay.len() {
                        s.j.resize(lay.len(), 0.0);
                    }
                    fill_j_band(l, &mut s.j, &mut s.gd);
                    fresh = &s.j[..lay.len()];
                    fresh
                }
            };
            // J^T = P J P with P = diag((−1)^m): the same blocks, C negated for odd l and S
            // for even l (module docs)
            let sign_c = if l % 2 == 0 { 1.0 } else { -1.0 };
            let t = (sign_c, -sign_c);
            let (first, second) = if self.cs_phase { ((1.0, 1.0), t) } else { (t, (1.0, 1.0)) };
            j_mul(&lay, j, l, &s.xv, &mut s.yv, c);
            // Z(β) in the middle, with the first J's signs, back into xv
            for ch in 0..c {
                s.xv[0][ch * dim[0]] = s.yv[0][ch * dim[0]] * first.0;
            }
            for m in 1..=l {
                let (cb, sb) = self.zb[m];
                let (a, kc, ks) = (m & 1, m >> 1, (m - 1) >> 1);
                for ch in 0..c {
                    let u = s.yv[a][ch * dim[a] + kc] * first.0;
                    let v = s.yv[2 + a][ch * dim[2 + a] + ks] * first.1;
                    s.xv[a][ch * dim[a] + kc] = u * cb - v * sb;
                    s.xv[2 + a][ch * dim[2 + a] + ks] = u * sb + v * cb;
                }
            }
            j_mul(&lay, j, l, &s.xv, &mut s.yv, c);
            second
        };
        // Z(α'), scatter
        for ch in 0..c {
            y[at(0) + ch] = s.yv[0][ch * dim[0]] * sign.0;
        }
        for m in 1..=l {
            let (cz, sz) = self.za[m];
            let (p, n) = (at(m as i64), at(-(m as i64)));
            let (a, kc, ks) = (m & 1, m >> 1, (m - 1) >> 1);
            for ch in 0..c {
                let u = s.yv[a][ch * dim[a] + kc] * sign.0;
                let v = s.yv[2 + a][ch * dim[2 + a] + ks] * sign.1;
                y[p + ch] = u * cz - v * sz;
                y[n + ch] = u * sz + v * cz;
            }
        }
    }
}

/// yv = J · xv for one band: each output parity block reads the input block of the parity
/// its nonzeros sit in ($C_a$: columns of parity $a \oplus l$; $S_a$: $a \oplus (l+1)$).
#[inline(always)]
fn j_mul(lay: &JLayout, j: &[f64], l: usize, xv: &[Vec<f64>; 4], yv: &mut [Vec<f64>; 4], c: usize) {
    for a in 0..2 {
        let (n, b) = (lay.dim[a], a ^ (l & 1));
        gemv(&j[lay.off[a]..lay.off[a + 1]], n, &xv[b][..n * c], &mut yv[a][..n * c], c);
        let (n, b) = (lay.dim[2 + a], 2 + (a ^ ((l + 1) & 1)));
        gemv(&j[lay.off[2 + a]..lay.off[3 + a]], n, &xv[b][..n * c], &mut yv[2 + a][..n * c], c);
    }
}

/// y (C, n) = A (n, n) · x (C, n) per channel, channel-major. Four rows at a time share each
/// load of x; every row sums in the same fixed order (four lanes of fused multiply-adds,
/// then (l0 + l2) + (l1 + l3), then the tail), so a result never depends on how rows are
/// grouped, on threads, or on the channel count.
#[inline(always)]
fn gemv(a: &[f64], n: usize, x: &[f64], y: &mut [f64], c: usize) {
    if n == 0 {
        return;
    }
    let full = n / 4 * 4;
    let finish = |acc: [f64; 4], row: &[f64], xv: &[f64]| {
        let mut s = (acc[0] + acc[2]) + (acc[1] + acc[3]);
        for k in full..n {
            s = row[k].mul_add(xv[k], s);
        }
        s
    };
    let mut r = 0;
    while r + 4 <= n {
        let rows = [&a[r * n..(r + 1) * n], &a[(r + 1) * n..(r + 2) * n], &a[(r + 2) * n..(r + 3) * n], &a[(r + 3) * n..(r + 4) * n]];
        for ch in 0..c {
            let xv = &x[ch * n..(ch + 1) * n];
            let mut acc = [[0.0f64; 4]; 4];
            // exact chunks (no bounds checks), so the four lanes become one vector register
            let it = xv[..full]
                .chunks_exact(4)
                .zip(rows[0][..full].chunks_exact(4))
                .zip(rows[1][..full].chunks_exact(4))
                .zip(rows[2][..full].chunks_exact(4))
                .zip(rows[3][..full].chunks_exact(4));
            for ((((xk, a0), a1), a2), a3) in it {
                for (i, ak) in [a0, a1, a2, a3].into_iter().enumerate() {
                    for q in 0..4 {
                        acc[i][q] = ak[q].mul_add(xk[q], acc[i][q]);
                    }
                }
            }
            for i in 0..4 {
                y[ch * n + r + i] = finish(acc[i], rows[i], xv);
            }
        }
        r += 4;
    }
    while r < n {
        let row = &a[r * n..(r + 1) * n];
        for ch in 0..c {
            let xv = &x[ch * n..(ch + 1) * n];
            let mut acc = [0.0f64; 4];
            for (xk, ak) in xv[..full].chunks_exact(4).zip(row[..full].chunks_exact(4)) {
                for q in 0..4 {
                    acc[q] = ak[q].mul_add(xk[q], acc[q]);
                }
            }
            y[ch * n + r] = finish(acc, row, xv);
        }
        r += 1;
    }
}

/// All bands in order on this thread, as one SIMD job.
struct SerialApply<'a> {
    rot: &'a Rotation,
    coeffs: &'a [f64],
    out: &'a mut [f64],
    c: usize,
}

impl pulp::WithSimd for SerialApply<'_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let SerialApply { rot, coeffs, out, c } = self;
        let mut s = Scratch::default();
        for l in 0..=rot.l_max {
            let band = l * l * c..(l + 1) * (l + 1) * c;
            rot.apply_band(l, &coeffs[band.clone()], &mut out[band], c, &mut s);
        }
    }
}

/// One band as a SIMD job (the parallel path).
struct BandApply<'a> {
    rot: &'a Rotation,
    l: usize,
    x: &'a [f64],
    y: &'a mut [f64],
    c: usize,
    s: &'a mut Scratch,
}

impl pulp::WithSimd for BandApply<'_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let BandApply { rot, l, x, y, c, s } = self;
        rot.apply_band(l, x, y, c, s);
    }
}

/// Per-thread buffers of one band: the parity vectors (channel-major) before and after each
/// $J$, and the on-the-fly blocks with their recurrence.
#[derive(Debug, Default)]
struct Scratch {
    xv: [Vec<f64>; 4],
    yv: [Vec<f64>; 4],
    j: Vec<f64>,
    gd: GdScratch,
}

impl Scratch {
    fn resize(&mut self, lay: &JLayout, c: usize) {
        for k in 0..4 {
            let n = lay.dim[k] * c;
            if self.xv[k].len() < n {
                self.xv[k].resize(n, 0.0);
                self.yv[k].resize(n, 0.0);
            }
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
