//! Spectra of SH coefficients: the power per degree and the L2 error of truncating an
//! expansion at each band limit ("how many bands does this function need?").
//!
//! With orthonormal $y_l^m$, Parseval gives $\int f^2\,d\omega = \sum_l P_l$ with the power
//! per degree $P_l = \sum_{m=-l}^{l} c_{lm}^2$; the mean per order is
//! $C_l = P_l/(2l+1)$ (the angular power spectrum of cosmology). Truncating at $L'$ leaves the
//! error $\|f - f_{L'}\|_2 = \big(\sum_{l > L'} P_l\big)^{1/2}$, or, when the function's own
//! $\|f\|^2$ is known (e.g. by quadrature), $\big(\|f\|^2 - \sum_{l\le L'} P_l\big)^{1/2}$.

use crate::error::{CoreError, Result};

fn l_max_of(n: usize) -> Result<usize> {
    let l = (n as f64).sqrt() as usize;
    for l in l.saturating_sub(1)..=l + 1 {
        if (l + 1) * (l + 1) == n {
            return Ok(l);
        }
    }
    Err(CoreError::ShapeMismatch {
        what: "coefficients",
        expected: "(l_max+1)² rows for some l_max".into(),
        got: format!("{n} rows"),
    })
}

/// Power per degree $P_l$, (l_max+1, C), from coefficients (n, C) row-major.
pub fn power_per_degree(coeffs: &[f64], channels: usize) -> Result<Vec<f64>> {
    if channels == 0 || coeffs.len() % channels != 0 {
        return Err(CoreError::ShapeMismatch { what: "coefficients", expected: "(n, C)".into(), got: format!("{} values", coeffs.len()) });
    }
    let l_max = l_max_of(coeffs.len() / channels)?;
    if let Some(i) = coeffs.iter().position(|v| !v.is_finite()) {
        return Err(CoreError::NonFinite { what: "coefficient", row: i / channels });
    }
    let mut p = vec![0.0; (l_max + 1) * channels];
    for l in 0..=l_max {
        for i in l * l..(l + 1) * (l + 1) {
            for k in 0..channels {
                let v = coeffs[i * channels + k];
                p[l * channels + k] += v * v;
            }
        }
    }
    Ok(p)
}

/// L2 error of truncating at each $L' = 0..=l_{max}$, (l_max+1, C): from the tail sums, or
/// from `total` = $\|f\|^2$ per channel when given.
pub fn truncation_error(power: &[f64], channels: usize, total: Option<&[f64]>) -> Result<Vec<f64>> {
    let nl = power.len() / channels.max(1);
    let mut out = vec![0.0; power.len()];
    for k in 0..channels {
        match total {
            Some(t) => {
                let mut acc = 0.0;
                for l in 0..nl {
                    acc += power[l * channels + k];
                    out[l * channels + k] = (t[k] - acc).max(0.0).sqrt();
                }
            }
            None => {
                let mut tail = 0.0f64;
                for l in (0..nl).rev() {
                    out[l * channels + k] = tail.sqrt();
                    tail += power[l * channels + k];
                }
            }
        }
    }
    Ok(out)
}
