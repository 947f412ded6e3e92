//! The flat index of real spherical harmonics: `i = l(l+1) + m`.
//!
//! Coefficients of all degrees `0 <= l <= l_max` are stored in one array of
//! `(l_max+1)^2` entries in the order
//! `(0,0), (1,-1), (1,0), (1,1), (2,-2), …` (see docs/CONVENTIONS.md, row "index").

use crate::error::{CoreError, Result};

/// Number of real SH of degree `0..=l_max`: `(l_max + 1)^2`.
#[inline]
pub const fn count(l_max: usize) -> usize {
    (l_max + 1) * (l_max + 1)
}

/// Flat index `i = l(l+1) + m` of `y_l^m`.
///
/// # Errors
/// [`CoreError::InvalidIndex`] if `l < 0` or `|m| > l`.
pub fn index(l: i64, m: i64) -> Result<usize> {
    if l < 0 || m.abs() > l {
        return Err(CoreError::InvalidIndex(format!(
            "(l, m) = ({l}, {m}) needs l >= 0 and -l <= m <= l"
        )));
    }
    Ok((l * (l + 1) + m) as usize)
}

/// Inverse of [`index`]: `l = floor(sqrt(i))`, `m = i - l(l+1)`.
pub fn lm(i: usize) -> (i64, i64) {
    let mut l = (i as f64).sqrt() as usize;
    // Correct the floating-point square root for very large i.
    while l * l > i {
        l -= 1;
    }
    while (l + 1) * (l + 1) <= i {
        l += 1;
    }
    let m = i as i64 - (l * (l + 1)) as i64;
    (l as i64, m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_round_trip() {
        let mut i = 0;
        for l in 0..200i64 {
            for m in -l..=l {
                assert_eq!(index(l, m).unwrap(), i);
                assert_eq!(lm(i), (l, m));
                i += 1;
            }
        }
        assert_eq!(i, count(199));
        assert!(index(2, 3).is_err());
        assert!(index(-1, 0).is_err());
        // Large indices, where f64 sqrt rounding matters.
        let l = 94_906_265usize;
        assert_eq!(lm(l * l), (l as i64, -(l as i64)));
        assert_eq!(lm(l * l - 1), (l as i64 - 1, l as i64 - 1));
    }
}
