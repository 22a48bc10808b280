//! The feedforward controllers (7), (17) and (21).
//!
//! These are the bare formulas; [`crate::Controller`] adds validation and the
//! hold-on-invalid behaviour. `k_theta_r` must be `> 0` (the callers check it).

/// `sat(x)`: `x` clamped to `[−1, 1]` (paper, below (21)); 0 for NaN.
#[inline]
pub fn sat(x: f64) -> f64 {
    if x.is_nan() {
        0.0
    } else {
        x.clamp(-1.0, 1.0)
    }
}

/// Paper eq. (7): the feedforward controller `θc = θw + f_c/k_θ,r + θ0`
/// (measured drum angle).
#[inline]
pub fn feedforward_eq7(theta_w: f64, f_c: f64, k_theta_r: f64, theta_0: f64) -> f64 {
    theta_w + f_c / k_theta_r + theta_0
}

/// Paper eq. (17): the predictive feedforward controller
/// `θc = θ̂w(t + τ_pred) + f_c/k_θ,r + θ0`.
#[inline]
pub fn predictive_eq17(theta_w_pred: f64, f_c: f64, k_theta_r: f64, theta_0: f64) -> f64 {
    theta_w_pred + f_c / k_theta_r + theta_0
}

/// `x_m β_m` of (21) with `x_m = [1 sin θ̂w cos θ̂w sat(θ̂̇w/μ)]`.
#[inline]
pub fn model_term(theta_w_pred: f64, theta_w_dot_pred: f64, beta_m: &[f64; 4], mu: f64) -> f64 {
    let (s, c) = theta_w_pred.sin_cos();
    beta_m[0] + beta_m[1] * s + beta_m[2] * c + beta_m[3] * sat(theta_w_dot_pred / mu)
}

/// Paper eq. (21): the model correcting, predictive feedforward controller
/// `θc = θ̂w(t + τ_pred) + f_c/k_θ,r + θ0 − x_m β_m / k_θ,r`,
/// `x_m = [1 sin θ̂w cos θ̂w sat(θ̂̇w/μ)]`, `β_m = [β0 β_sin β_cos β_sgn]`.
/// It inverts the force model `f = k_θ,r θ̃ + x_m β_m`.
#[inline]
pub fn model_correcting_eq21(
    theta_w_pred: f64,
    theta_w_dot_pred: f64,
    f_c: f64,
    k_theta_r: f64,
    theta_0: f64,
    beta_m: &[f64; 4],
    mu: f64,
) -> f64 {
    theta_w_pred
        + (f_c - model_term(theta_w_pred, theta_w_dot_pred, beta_m, mu)) / k_theta_r
        + theta_0
}
