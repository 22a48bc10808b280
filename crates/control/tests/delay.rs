#![allow(clippy::needless_range_loop)] // index loops compare coefficient vectors
mod common;
use common::{assert_close, invalid_name};
use control::{delay_eq18, delay_eq19, sgn_star, AdaptiveDelay, AdaptiveDelayConfig, ControlError};
use std::f64::consts::PI;

const DT: f64 = 0.005;

#[test]
fn eq18_recovers_the_delay_of_a_sine() {
    // Fast trajectory (T = 4 s). First-order Taylor bias is tan(ωτ)/ω − τ ≈ 3 µs.
    let (a, w, tau) = (2.0 * PI / 3.0, 2.0 * PI / 4.0, 0.0135);
    let n = 8000;
    let t: Vec<f64> = (0..n).map(|k| k as f64 * DT).collect();
    let th1: Vec<f64> = t.iter().map(|&t| 0.2 + a * (w * t).sin()).collect();
    let th1d: Vec<f64> = t.iter().map(|&t| a * w * (w * t).cos()).collect();
    let th2: Vec<f64> = t.iter().map(|&t| 0.2 + a * (w * (t - tau)).sin()).collect();
    let est = delay_eq18(&th1, &th1d, &th2).unwrap();
    assert_close(est, tau, 2e-4, "tau_hat");
    // Swapping the signals gives the negative delay.
    let th2d: Vec<f64> = t.iter().map(|&t| a * w * (w * (t - tau)).cos()).collect();
    assert_close(
        delay_eq18(&th2, &th2d, &th1).unwrap(),
        -tau,
        2e-4,
        "reverse",
    );
}

fn eq19_data(seed: u64) -> (Vec<f64>, Vec<f64>) {
    // f̃ = −k τ θ̇w − c_s sgn(θ̇w) + noise, k = 8.24, τ = 17.5 ms, c_s = 0.03 N.
    let (a, w) = (2.0 * PI / 3.0, 2.0 * PI / 4.0);
    let mut rng = dsp::Rng::new(seed);
    let n = 8000;
    let mut f = Vec::with_capacity(n);
    let mut wd = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 * DT;
        let v = a * w * (w * t).cos();
        let s = if v > 0.0 { 1.0 } else { -1.0 };
        f.push(-8.24 * 0.0175 * v - 0.03 * s + 0.01 * rng.normal());
        wd.push(v);
    }
    (f, wd)
}

#[test]
fn eq19_recovers_tau_with_the_sgn_correction_and_is_biased_without() {
    let (f, wd) = eq19_data(11);
    // β_sgn = −c_s (Table 3's correction).
    let corrected = delay_eq19(&f, &wd, 8.24, Some(-0.03)).unwrap();
    assert_close(corrected, 0.0175, 3e-4, "corrected");
    // Without it the sgn term projects onto θ̇w: bias c_s·4/(π a ω)/k ≈ 1.4 ms.
    let raw = delay_eq19(&f, &wd, 8.24, None).unwrap();
    let bias = raw - 0.0175;
    assert!(bias > 1e-3, "expected a positive bias, got {bias}");
    assert_close(
        bias,
        0.03 * 4.0 / (PI * (2.0 * PI / 3.0) * (PI / 2.0)) / 8.24,
        3e-4,
        "bias",
    );
}

#[test]
fn delay_bad_inputs() {
    let (f, wd) = eq19_data(1);
    assert_eq!(
        invalid_name(delay_eq19(&f, &wd, -1.0, None).unwrap_err()),
        "k_theta_r"
    );
    assert_eq!(
        invalid_name(delay_eq19(&f, &wd, f64::NAN, None).unwrap_err()),
        "k_theta_r"
    );
    assert_eq!(
        invalid_name(delay_eq19(&f, &wd[1..], 8.0, None).unwrap_err()),
        "theta_w_dot"
    );
    let mut fnan = f.clone();
    fnan[3] = f64::NAN;
    assert_eq!(
        delay_eq19(&fnan, &wd, 8.0, None),
        Err(ControlError::NonFinite { name: "f_tilde" })
    );
    assert_eq!(
        delay_eq18(&[1.0, f64::NAN, 2.0], &[0.0, 1.0, 2.0], &[1.0, 2.0, 3.0]),
        Err(ControlError::NonFinite { name: "theta1" })
    );
    assert_eq!(
        invalid_name(delay_eq18(&[1.0, 2.0, 3.0], &[1.0, 2.0], &[1.0, 2.0, 3.0]).unwrap_err()),
        "theta1_dot"
    );
    // θ2 uncorrelated with θ1 (constant): β_θ,1 = 0 → Singular, not inf.
    let t1: Vec<f64> = (0..100).map(|k| (k as f64 * 0.1).sin()).collect();
    let t1d: Vec<f64> = (0..100).map(|k| (k as f64 * 0.1).cos()).collect();
    let c = vec![2.0; 100];
    assert!(matches!(
        delay_eq18(&t1, &t1d, &c),
        Err(ControlError::Singular { .. })
    ));
}

#[test]
fn sgn_star_truncates() {
    assert_eq!(sgn_star(0.04, 0.05), 0.0);
    assert_eq!(sgn_star(-0.049, 0.05), 0.0);
    assert_eq!(sgn_star(0.05, 0.05), 1.0);
    assert_eq!(sgn_star(-1.3, 0.05), -1.0);
    assert_eq!(sgn_star(f64::NAN, 0.05), 0.0);
    assert_eq!(sgn_star(0.0, 0.0), 0.0);
}

#[test]
fn eq20_converges_to_the_true_delay_in_closed_loop() {
    // f̃ = −k (τ_true − τ_pred) θ̇w (Remark 1) with θw the fast trajectory.
    let cfg = AdaptiveDelayConfig {
        k_tau: 2e-2,
        ..AdaptiveDelayConfig::default()
    };
    let mut ad = AdaptiveDelay::new(cfg).unwrap();
    let (a, w, k, tau_true) = (2.0 * PI / 3.0, 2.0 * PI / 4.0, 8.24, 0.0155);
    let mut tau_pred = ad.tau_pred();
    assert_eq!(tau_pred, 0.0);
    for i in 0..(300.0 / DT) as usize {
        let t = i as f64 * DT;
        let wd = a * w * (w * t).cos();
        let f_tilde = -k * (tau_true - tau_pred) * wd;
        tau_pred = ad.update(f_tilde, wd);
    }
    assert_close(tau_pred, tau_true, 5e-4, "tau_pred");
    assert_close(ad.tau_pred_0(), tau_true, 5e-4, "tau_pred_0");
}

#[test]
fn eq20_saturates_to_zero_and_tau_max() {
    let cfg = AdaptiveDelayConfig {
        k_tau: 1.0,
        tau_init: 0.01,
        ..AdaptiveDelayConfig::default()
    };
    let mut ad = AdaptiveDelay::new(cfg).unwrap();
    for _ in 0..1000 {
        ad.update(1.0, 1.0); // τ̇ = −1 s/s
    }
    assert_eq!(ad.tau_pred_0(), 0.0);
    assert!(ad.tau_pred() >= 0.0 && ad.tau_pred() < 1e-3);
    for _ in 0..4000 {
        ad.update(-1.0, 1.0);
    }
    assert_eq!(ad.tau_pred_0(), 0.05);
    assert!(ad.tau_pred() <= 0.05 && ad.tau_pred() > 0.049);
    // Below θ_trunc nothing moves; NaN holds.
    let before = ad.tau_pred_0();
    ad.update(5.0, 0.01);
    ad.update(f64::NAN, 1.0);
    assert_eq!(ad.tau_pred_0(), before);
}

#[test]
fn eq20_bad_configs() {
    let d = AdaptiveDelayConfig::default();
    let name = |c| invalid_name(AdaptiveDelay::new(c).unwrap_err());
    assert_eq!(name(AdaptiveDelayConfig { k_tau: -1.0, ..d }), "k_tau");
    assert_eq!(
        name(AdaptiveDelayConfig {
            theta_trunc: f64::NAN,
            ..d
        }),
        "theta_trunc"
    );
    assert_eq!(name(AdaptiveDelayConfig { tau_max: 0.0, ..d }), "tau_max");
    assert_eq!(
        name(AdaptiveDelayConfig {
            tau_init: 0.06,
            ..d
        }),
        "tau_init"
    );
    assert_eq!(
        name(AdaptiveDelayConfig {
            lpf_time_constant: -1.0,
            ..d
        }),
        "lpf_time_constant"
    );
    assert_eq!(name(AdaptiveDelayConfig { dt: 0.0, ..d }), "dt");
}
