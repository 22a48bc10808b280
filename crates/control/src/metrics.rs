//! Performance indicator, paper eq. (6).

use crate::error::{check_positive, check_samples, invalid, ControlError};

/// Cutoff of the post-processing low-pass of (6), Hz.
pub const MAE_LPF_CUTOFF_HZ: f64 = 10.0;

/// Paper eq. (6): the bias-adjusted mean absolute force tracking error
/// `MAE_f* = (1/M) Σ |f'(t_k) − f_c(t_k) − b0|`, `b0 = (1/M) Σ (f'(t_k) − f_c(t_k))`,
/// where `f'` is `f` through a 10 Hz zero-phase low-pass (2nd-order
/// Butterworth, forward-backward) at `sample_rate_hz` (> 20 Hz).
pub fn mae_f_star(f: &[f64], f_c: &[f64], sample_rate_hz: f64) -> Result<f64, ControlError> {
    check_positive("sample_rate_hz", sample_rate_hz)?;
    if sample_rate_hz <= 2.0 * MAE_LPF_CUTOFF_HZ {
        return Err(invalid(
            "sample_rate_hz",
            sample_rate_hz,
            "must exceed twice the 10 Hz cutoff",
        ));
    }
    if f_c.len() != f.len() {
        return Err(invalid(
            "f_c",
            f_c.len() as f64,
            "length must equal that of f",
        ));
    }
    if f.is_empty() {
        return Err(ControlError::TooFewSamples {
            what: "mae_f_star",
            needed: 1,
            got: 0,
        });
    }
    check_samples("f", f)?;
    check_samples("f_c", f_c)?;
    let fp = dsp::filtfilt(2, MAE_LPF_CUTOFF_HZ, sample_rate_hz, f)?;
    let m = f.len() as f64;
    let b0 = fp.iter().zip(f_c).map(|(a, b)| a - b).sum::<f64>() / m;
    Ok(fp
        .iter()
        .zip(f_c)
        .map(|(a, b)| (a - b - b0).abs())
        .sum::<f64>()
        / m)
}
