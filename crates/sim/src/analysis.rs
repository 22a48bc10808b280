//! Post-processing of logged runs, as the paper does it: zero-phase smoothing,
//! derivatives, delay estimates (18)/(19) on windows, harmonic amplitudes, MAE_f*.

use crate::closed_loop::DaqLog;
use control::ControlError;

/// Zero-phase 2nd-order Butterworth smoothing at `cutoff_hz` ("phase-free lowpass
/// filters" of section V).
pub fn smooth(x: &[f64], dt: f64, cutoff_hz: f64) -> Vec<f64> {
    dsp::filtfilt(2, cutoff_hz, 1.0 / dt, x).unwrap_or_else(|_| x.to_vec())
}

/// Derivative of a smoothed signal.
pub fn smooth_derivative(x: &[f64], dt: f64, cutoff_hz: f64) -> Vec<f64> {
    dsp::derivative(&smooth(x, dt, cutoff_hz), dt)
}

/// The index range of `t` within `[t0, t1)`.
pub fn window(t: &[f64], t0: f64, t1: f64) -> std::ops::Range<usize> {
    let a = t.partition_point(|&x| x < t0);
    let b = t.partition_point(|&x| x < t1);
    a..b.max(a)
}

/// The force error `f̃ = f − f_c` of a log.
pub fn force_error(d: &DaqLog) -> Vec<f64> {
    d.f.iter().zip(&d.f_c).map(|(f, c)| f - c).collect()
}

/// Delays of section IV-A1 estimated on one window of a log.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Delays {
    /// τ̂_wc by (18), θw → θc [s].
    pub tau_wc: f64,
    /// τ̂_cs by (18), θc → θs [s].
    pub tau_cs: f64,
    /// τ̂_ws by (18), θw → θs [s].
    pub tau_ws_eq18: f64,
    /// τ̃_ws by (19) with the sgn correction [s].
    pub tau_ws_eq19: f64,
}

/// Derivatives smoothed at this cut-off for the delay regressions [Hz].
pub const DELAY_SMOOTHING_HZ: f64 = 10.0;

/// Estimates the delays of a window by (18) and (19). `beta_sgn` is the identified
/// `β_sgn` (Test 3) used to correct (19); `k` the stiffness used in (19).
pub fn delays(
    d: &DaqLog,
    range: std::ops::Range<usize>,
    k: f64,
    beta_sgn: Option<f64>,
) -> Result<Delays, ControlError> {
    let dt = d.dt;
    let th_w = &d.theta_w[range.clone()];
    let th_c = &d.theta_c[range.clone()];
    let th_s = &d.theta_s[range.clone()];
    let w_dot = smooth_derivative(th_w, dt, DELAY_SMOOTHING_HZ);
    let c_dot = smooth_derivative(th_c, dt, DELAY_SMOOTHING_HZ);
    let ft: Vec<f64> = range.map(|i| d.f[i] - d.f_c[i]).collect();
    let ft = smooth(&ft, dt, DELAY_SMOOTHING_HZ);
    Ok(Delays {
        tau_wc: control::delay_eq18(th_w, &w_dot, th_c)?,
        tau_cs: control::delay_eq18(th_c, &c_dot, th_s)?,
        tau_ws_eq18: control::delay_eq18(th_w, &w_dot, th_s)?,
        tau_ws_eq19: control::delay_eq19(&ft, &w_dot, k, beta_sgn)?,
    })
}

/// Amplitude of the component of `x` at `omega` [rad/s] on a window.
pub fn amplitude(t: &[f64], x: &[f64], omega: f64) -> f64 {
    dsp::harmonic_fit(t, x, omega).map_or(f64::NAN, |h| h.0)
}

/// MAE_f* (6) of a window of a log (f filtered at 10 Hz zero-phase).
pub fn mae(d: &DaqLog, range: std::ops::Range<usize>) -> Result<f64, ControlError> {
    control::mae_f_star(&d.f[range.clone()], &d.f_c[range], 1.0 / d.dt)
}

/// Decimates a series for plotting: every `n`-th point.
pub fn every(x: &[f64], n: usize) -> Vec<f64> {
    x.iter().step_by(n.max(1)).copied().collect()
}
