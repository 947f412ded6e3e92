//! Deterministic test inputs shared by the modules.

/// `n` values uniform in [-1, 1) from a 64-bit LCG started at `seed` (the same sequence
/// for every run and platform).
pub fn uniform(n: usize, seed: u64) -> Vec<f64> {
    let mut s = seed;
    (0..n)
        .map(|_| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        })
        .collect()
}

/// Random coefficients of degree ≤ `l_max` for `c` channels, ((l_max+1)², c) row-major.
pub fn coeffs(l_max: usize, c: usize, seed: u64) -> Vec<f64> {
    uniform((l_max + 1) * (l_max + 1) * c, seed)
}
