//! Offline delay estimation, paper section IV-A1, eq. (18)-(19).

use nalgebra::{DMatrix, DVector};

use crate::error::{check_positive, check_samples, invalid, ControlError};
use crate::wls::weighted_least_squares;

fn check_len(name: &'static str, len: usize, expected: usize) -> Result<(), ControlError> {
    if len == expected {
        Ok(())
    } else {
        Err(invalid(
            name,
            len as f64,
            "length must equal that of the first signal",
        ))
    }
}

/// Paper eq. (18): least squares (14) of `y = θ2` on `X = [1 θ1 θ̇1]`, and
/// `τ̂ = −β_θ̇,1 / β_θ,1`.
///
/// `θ2` is the later signal, `θ2(t) ≈ θ1(t − τ) ≈ θ1(t) − τ θ̇1(t)` by (9), so a
/// positive `τ̂` means `θ2` lags `θ1`. All three slices must have equal length
/// (at least 3 samples) and be finite.
pub fn delay_eq18(theta1: &[f64], theta1_dot: &[f64], theta2: &[f64]) -> Result<f64, ControlError> {
    let m = theta1.len();
    check_len("theta1_dot", theta1_dot.len(), m)?;
    check_len("theta2", theta2.len(), m)?;
    check_samples("theta1", theta1)?;
    check_samples("theta1_dot", theta1_dot)?;
    check_samples("theta2", theta2)?;
    if m < 3 {
        return Err(ControlError::TooFewSamples {
            what: "delay_eq18",
            needed: 3,
            got: m,
        });
    }
    let x = DMatrix::from_fn(m, 3, |k, j| match j {
        0 => 1.0,
        1 => theta1[k],
        _ => theta1_dot[k],
    });
    let y = DVector::from_column_slice(theta2);
    let beta = weighted_least_squares(&x, &y, None)?;
    let tau = -beta[2] / beta[1];
    // β_θ,1 must explain a non-negligible part of θ2 (relative to its size).
    let explained = beta[1].abs() * dsp::std_dev(theta1);
    if !(explained > 1e-9 * dsp::rms(theta2)) || !tau.is_finite() {
        return Err(ControlError::Singular {
            what: "delay_eq18",
            detail: "beta_theta_1 is (numerically) zero: theta2 does not follow theta1",
        });
    }
    Ok(tau)
}

/// Paper eq. (19): least squares (14) of `y = f̃` on `X = [1 θ̇w]`, and
/// `τ̃ws = −β_θ̇w / k_θ,r`.
///
/// The paper prints `y = ḟ`; it means the force tracking error `f̃ = f − f_c`
/// (Remark 1: a position-feedforward delay `τ` gives `f̃ ≈ −k_θ,r τ θ̇w`). With
/// `beta_sgn = Some(b)` the sgn-friction component is removed first,
/// `y = f̃ − b·sgn(θ̇w)` (the correction used for Table 3, with `b = β_sgn = −c_s,r`).
/// `sgn(0) = 0`.
pub fn delay_eq19(
    f_tilde: &[f64],
    theta_w_dot: &[f64],
    k_theta_r: f64,
    beta_sgn: Option<f64>,
) -> Result<f64, ControlError> {
    check_positive("k_theta_r", k_theta_r)?;
    let m = f_tilde.len();
    check_len("theta_w_dot", theta_w_dot.len(), m)?;
    check_samples("f_tilde", f_tilde)?;
    check_samples("theta_w_dot", theta_w_dot)?;
    if let Some(b) = beta_sgn {
        if !b.is_finite() {
            return Err(invalid("beta_sgn", b, "must be finite"));
        }
    }
    if m < 2 {
        return Err(ControlError::TooFewSamples {
            what: "delay_eq19",
            needed: 2,
            got: m,
        });
    }
    let b = beta_sgn.unwrap_or(0.0);
    let x = DMatrix::from_fn(m, 2, |k, j| if j == 0 { 1.0 } else { theta_w_dot[k] });
    let y = DVector::from_fn(m, |k, _| f_tilde[k] - b * sgn(theta_w_dot[k]));
    let beta = weighted_least_squares(&x, &y, None)?;
    Ok(-beta[1] / k_theta_r)
}

/// Sign with `sgn(0) = 0` (and 0 for NaN).
#[inline]
pub fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}
