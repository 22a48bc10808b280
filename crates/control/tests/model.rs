#![allow(clippy::needless_range_loop)] // index loops compare coefficient vectors
mod common;
use common::{assert_close, invalid_name};
use control::{
    fit_columns, ControlError, ModelRegression, SpringEstimate, WindowedModelConfig,
    WindowedModelEstimator,
};
use std::f64::consts::PI;

const DT: f64 = 0.005;
const BETA: [f64; 4] = [0.05, -0.02, -0.1, -0.03];
const K: f64 = 8.0;
const TH0: f64 = 0.3;

/// Drum on the sweeping amplitude (±2 rad), deflection varying independently.
fn sample(t: f64, rng: &mut dsp::Rng) -> (f64, f64, f64, f64) {
    let w = 2.0 * PI / 4.0;
    let theta_w = 2.0 * (w * t).sin() + 0.3 * (2.0 * PI * t / 37.0).sin();
    let theta_w_dot = 2.0 * w * (w * t).cos() + 0.3 * 2.0 * PI / 37.0 * (2.0 * PI * t / 37.0).cos();
    let d = 1.2 + 0.4 * (2.0 * PI * t / 9.0).sin();
    let sg = theta_w_dot.signum();
    let f = K * (d - TH0)
        + BETA[0]
        + BETA[1] * theta_w.sin()
        + BETA[2] * theta_w.cos()
        + BETA[3] * sg
        + 0.005 * rng.normal();
    (theta_w, theta_w_dot, theta_w + d, f)
}

fn run(regression: ModelRegression) -> WindowedModelEstimator {
    let cfg = WindowedModelConfig {
        regression,
        ..WindowedModelConfig::default()
    };
    let mut est = WindowedModelEstimator::new(cfg).unwrap();
    let mut rng = dsp::Rng::new(13);
    let spring = SpringEstimate {
        k_theta_r: K,
        theta_0: TH0,
    };
    for i in 0..(80.0 / DT) as usize {
        let (w, wd, s, f) = sample(i as f64 * DT, &mut rng);
        est.update(w, wd, s, f, spring);
    }
    est
}

#[test]
fn separate_regression_recovers_beta_m() {
    // σ = 0.005 N over K = 1000 samples: σ_β ≈ 0.005/√1000·(a few) ≈ 5e-4; tol 3e-3.
    let e = run(ModelRegression::Separate).latest().unwrap();
    assert!(e.spring.is_none());
    for i in 0..4 {
        assert_close(e.beta_m[i], BETA[i], 3e-3, "beta_m");
    }
}

#[test]
fn joint_regression_recovers_beta_m_and_the_spring() {
    let e = run(ModelRegression::Joint).latest().unwrap();
    assert_eq!(e.beta_m[0], 0.0);
    for i in 1..4 {
        assert_close(e.beta_m[i], BETA[i], 3e-3, "beta_m");
    }
    let s = e.spring.unwrap();
    assert_close(s.k_theta_r, K, 0.01 * K, "k");
    // The intercept β0 is attributed to θ0: θ0' = θ0 − β0/k.
    assert_close(s.theta_0, TH0 - BETA[0] / K, 1e-3, "theta_0");
}

#[test]
fn no_estimate_without_motion() {
    let mut est = WindowedModelEstimator::new(WindowedModelConfig::default()).unwrap();
    let spring = SpringEstimate {
        k_theta_r: K,
        theta_0: TH0,
    };
    for i in 0..20000 {
        let d = 1.2 + 0.4 * (i as f64 * DT).sin();
        assert_eq!(est.update(0.5, 0.0, 0.5 + d, K * (d - TH0), spring), None);
    }
    assert_eq!(est.latest(), None);
}

#[test]
fn fit_columns_table4_shape() {
    // y = 0.002 − 0.02 sin − 0.1 cos − 0.03 sgn − 0.1 θ̇ − 0.006 θ̈ (Table 4), exact.
    let n = 4000;
    let w = 2.0 * PI / 3.0;
    let t: Vec<f64> = (0..n).map(|k| k as f64 * DT).collect();
    let th: Vec<f64> = t.iter().map(|&t| 2.0 * (w * t).sin() + 0.1 * t).collect();
    let thd: Vec<f64> = t.iter().map(|&t| 2.0 * w * (w * t).cos() + 0.1).collect();
    let thdd: Vec<f64> = t.iter().map(|&t| -2.0 * w * w * (w * t).sin()).collect();
    let s: Vec<f64> = th.iter().map(|v| v.sin()).collect();
    let c: Vec<f64> = th.iter().map(|v| v.cos()).collect();
    let g: Vec<f64> = thd.iter().map(|v| v.signum()).collect();
    let b = [0.002, -0.02, -0.1, -0.03, -0.1, -0.006];
    let y: Vec<f64> = (0..n)
        .map(|k| b[0] + b[1] * s[k] + b[2] * c[k] + b[3] * g[k] + b[4] * thd[k] + b[5] * thdd[k])
        .collect();
    let beta = fit_columns(&[&s, &c, &g, &thd, &thdd], &y).unwrap();
    assert_eq!(beta.len(), 6);
    for i in 0..6 {
        assert_close(beta[i], b[i], 1e-9, "table 4 coefficient");
    }
    assert_eq!(
        invalid_name(fit_columns(&[&s[1..]], &y).unwrap_err()),
        "columns"
    );
    assert!(matches!(
        fit_columns(&[&s, &s], &y),
        Err(ControlError::Singular { .. })
    ));
    let mut yn = y.clone();
    yn[0] = f64::NAN;
    assert_eq!(
        fit_columns(&[&s], &yn),
        Err(ControlError::NonFinite { name: "y" })
    );
}

#[test]
fn model_bad_configs() {
    let d = WindowedModelConfig::default();
    let n = |c| invalid_name(WindowedModelEstimator::new(c).unwrap_err());
    assert_eq!(n(WindowedModelConfig { k: 4, ..d }), "k");
    assert_eq!(
        n(WindowedModelConfig {
            min_samples: 4,
            ..d
        }),
        "min_samples"
    );
    assert_eq!(
        n(WindowedModelConfig {
            min_speed_fraction: 1.5,
            ..d
        }),
        "min_speed_fraction"
    );
    assert_eq!(
        n(WindowedModelConfig {
            t0: f64::INFINITY,
            ..d
        }),
        "t0"
    );
    assert_eq!(
        n(WindowedModelConfig {
            k: 5,
            regression: ModelRegression::Joint,
            ..d
        }),
        "k"
    );
}
