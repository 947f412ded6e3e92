//! Deterministic test inputs shared by the unit tests.

/// n values in [−0.5, 0.5) from a 64-bit LCG with the given seed (the same bits everywhere).
pub(crate) fn data(n: usize, seed: u64) -> Vec<f64> {
    let mut s = seed;
    (0..n)
        .map(|_| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        })
        .collect()
}
