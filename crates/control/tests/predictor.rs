#![allow(clippy::needless_range_loop)] // index loops compare coefficient vectors
mod common;
use common::{assert_close, invalid_name};
use control::{
    predictor::predictor_weight, weighted_least_squares, PolyPredictor, PredictorConfig,
};
use nalgebra::{DMatrix, DVector};

fn poly(c: &[f64], t: f64) -> (f64, f64, f64) {
    let mut v = 0.0;
    let mut d = 0.0;
    let mut dd = 0.0;
    for (i, &ci) in c.iter().enumerate() {
        let i = i as i32;
        v += ci * t.powi(i);
        if i >= 1 {
            d += ci * i as f64 * t.powi(i - 1);
        }
        if i >= 2 {
            dd += ci * (i * (i - 1)) as f64 * t.powi(i - 2);
        }
    }
    (v, d, dd)
}

fn run(c: &[f64], cfg: PredictorConfig, steps: usize) -> (PolyPredictor, f64) {
    let mut p = PolyPredictor::new(cfg).unwrap();
    let mut t = 0.0;
    for k in 0..steps {
        t = k as f64 * cfg.dt;
        p.push(poly(c, t).0);
    }
    (p, t)
}

#[test]
fn exact_on_polynomials_up_to_degree_p() {
    let cfg = PredictorConfig::default();
    let cases: [&[f64]; 4] = [
        &[0.7],
        &[0.3, 1.2],
        &[0.3, 1.2, -0.8],
        &[0.3, 1.2, -0.8, 0.5],
    ];
    for c in cases {
        let (p, t_n) = run(c, cfg, 40);
        assert!(p.is_warm());
        let pr = p.predict(0.015);
        let (v, d, dd) = poly(c, t_n + 0.015);
        assert_close(pr.theta, v, 1e-9, "theta");
        assert_close(pr.theta_dot, d, 1e-9, "theta_dot");
        assert_close(pr.theta_ddot, dd, 1e-9, "theta_ddot");
    }
}

#[test]
fn degree_p_plus_one_is_not_exact() {
    let cfg = PredictorConfig::default();
    let c = [0.3, 1.2, -0.8, 0.5, 40.0];
    let (p, t_n) = run(&c, cfg, 40);
    let (v, _, _) = poly(&c, t_n + 0.015);
    let err = (p.predict(0.015).theta - v).abs();
    assert!(err > 1e-6, "quartic predicted too well: {err}");
}

#[test]
fn operator_matches_a_direct_weighted_least_squares_solve() {
    let cfg = PredictorConfig::default();
    let mut p = PolyPredictor::new(cfg).unwrap();
    let mut rng = dsp::Rng::new(3);
    let mut hist = Vec::new();
    for _ in 0..37 {
        let v = rng.normal();
        hist.push(v);
        p.push(v);
    }
    let n = cfg.n;
    let last = &hist[hist.len() - n..];
    let mut x = DMatrix::zeros(n, cfg.p + 1);
    let mut w = DVector::zeros(n);
    for k in 0..n {
        let tau = -((n - 1 - k) as f64) * cfg.dt;
        for i in 0..=cfg.p {
            x[(k, i)] = tau.powi(i as i32);
        }
        w[k] = predictor_weight((n - 1 - k) as f64 * cfg.dt);
    }
    let beta = weighted_least_squares(&x, &DVector::from_column_slice(last), Some(&w)).unwrap();
    let c = p.coefficients();
    for i in 0..=cfg.p {
        let scale = beta[i].abs().max(1.0);
        assert_close(c[i], beta[i], 1e-9 * scale, "beta_t");
    }
    assert!(c[cfg.p + 1..].iter().all(|&v| v == 0.0));
    // Weight of the newest sample: exp(−0.015²/0.02).
    assert_close(
        predictor_weight(0.0),
        (-0.000225f64 / 0.02).exp(),
        1e-15,
        "w_N",
    );
}

#[test]
fn warm_start_and_invalid_samples() {
    let mut p = PolyPredictor::new(PredictorConfig::default()).unwrap();
    p.push(1.25);
    assert!(!p.is_warm());
    assert_close(p.predict(0.015).theta, 1.25, 1e-12, "constant warm start");
    p.push(f64::NAN);
    assert_close(p.predict(0.015).theta, 1.25, 1e-12, "NaN ignored");
    assert!(p.predict(f64::NAN).theta.is_finite());
    p.reset_to(-0.5);
    assert!(p.is_warm());
    assert_close(p.predict(0.02).theta, -0.5, 1e-12, "reset_to");
    assert_close(p.predict(0.02).theta_dot, 0.0, 1e-9, "reset_to rate");
}

#[test]
fn invalid_configs_are_named() {
    let bad =
        |n, p, dt| invalid_name(PolyPredictor::new(PredictorConfig { n, p, dt }).unwrap_err());
    assert_eq!(bad(3, 3, 0.005), "n");
    assert_eq!(bad(2, 3, 0.005), "n");
    assert_eq!(bad(23, 0, 0.005), "p");
    assert_eq!(bad(23, 8, 0.005), "p");
    assert_eq!(bad(23, 3, 0.0), "dt");
    assert_eq!(bad(23, 3, -0.005), "dt");
    assert_eq!(bad(23, 3, f64::NAN), "dt");
    assert!(PolyPredictor::new(PredictorConfig {
        n: 8,
        p: 7,
        dt: 0.005
    })
    .is_ok());
}
