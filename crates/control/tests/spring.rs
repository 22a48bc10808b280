#![allow(clippy::needless_range_loop)] // index loops compare coefficient vectors
mod common;
use common::{assert_close, invalid_name};
use control::{
    RlsConfig, RlsSpringEstimator, SpringEstimate, WindowedSpringConfig, WindowedSpringEstimator,
};
use std::f64::consts::PI;

const DT: f64 = 0.005;

/// Harmonic deflection (Test 1's force 9 + 7 sin(2πt/10) at k ≈ 8), a moving drum,
/// and a stiffness / offset step at t = 100 s: (8.24, 0.30) → (7.60, 0.33).
fn sample(t: f64, rng: &mut dsp::Rng) -> (f64, f64, f64) {
    let (k, th0) = if t < 100.0 {
        (8.24, 0.30)
    } else {
        (7.60, 0.33)
    };
    let d = 1.4 + 0.85 * (2.0 * PI * t / 10.0).sin();
    let theta_w = 0.5 * (2.0 * PI * t / 7.0).sin();
    let theta_s = theta_w + d;
    let f = k * (d - th0) + 0.02 * rng.normal();
    (theta_w, theta_s, f)
}

fn within(e: SpringEstimate, k: f64, th0: f64, what: &str) {
    assert!(
        (e.k_theta_r - k).abs() <= 0.02 * k,
        "{what}: k {} vs {k}",
        e.k_theta_r
    );
    assert!(
        (e.theta_0 - th0).abs() <= 0.02 * th0,
        "{what}: theta_0 {} vs {th0}",
        e.theta_0
    );
}

#[test]
fn windowed_tracks_a_stiffness_step() {
    let mut est = WindowedSpringEstimator::new(WindowedSpringConfig::default()).unwrap();
    let mut rng = dsp::Rng::new(5);
    let mut n_est = 0;
    for i in 0..(200.0 / DT) as usize {
        let t = i as f64 * DT;
        let (w, s, f) = sample(t, &mut rng);
        if let Some(e) = est.update(w, s, f) {
            n_est += 1;
            // The window (K·t0 = 40 s) is full and entirely on one side of the step.
            if (40.0..100.0).contains(&t) {
                within(e, 8.24, 0.30, "before step");
            }
            if t >= 140.0 {
                within(e, 7.60, 0.33, "after step");
            }
        }
    }
    // An estimate every t0 = 8 cycles once min_samples (100 · 0.04 s = 4 s) is reached.
    assert!(n_est > 4500, "{n_est}");
    // Tighter than 2 % in fact: σ_k ≈ 0.02 / (√1000 · 0.6) ≈ 1e-3 N/rad.
    let l = est.latest().unwrap();
    assert_close(l.k_theta_r, 7.60, 0.01, "final k");
    assert_close(l.theta_0, 0.33, 0.002, "final theta_0");
}

#[test]
fn windowed_no_update_without_excitation() {
    let mut est = WindowedSpringEstimator::new(WindowedSpringConfig::default()).unwrap();
    let mut rng = dsp::Rng::new(6);
    for i in 0..20000 {
        let theta_w = 0.3 * (i as f64 * DT).sin();
        // Constant deflection: f_c constant, the regression cannot separate k and θ0.
        let f = 8.24 * (1.4 - 0.3) + 0.02 * rng.normal();
        assert_eq!(est.update(theta_w, theta_w + 1.4, f), None);
    }
    assert_eq!(est.latest(), None);
    assert_eq!(est.len(), 1000);
}

fn rls_cfg() -> RlsConfig {
    // λ = 0.999 per t0 sample: a memory of ≈ 1000 samples = 40 s, like the window.
    RlsConfig {
        lambda: 0.999,
        ..RlsConfig::default()
    }
}

#[test]
fn rls_tracks_a_stiffness_step() {
    let init = SpringEstimate {
        k_theta_r: 7.0,
        theta_0: 0.0,
    };
    let mut est = RlsSpringEstimator::new(rls_cfg(), init).unwrap();
    let mut rng = dsp::Rng::new(8);
    let mut checked = 0;
    for i in 0..(400.0 / DT) as usize {
        let t = i as f64 * DT;
        let (w, s, f) = sample(t, &mut rng);
        if let Some(e) = est.update(w, s, f) {
            assert!(est.covariance_trace() <= rls_cfg().p_max);
            // Five memory lengths after start / after the step.
            if (80.0..100.0).contains(&t) {
                within(e, 8.24, 0.30, "rls before step");
                checked += 1;
            }
            if t >= 300.0 {
                within(e, 7.60, 0.33, "rls after step");
                checked += 1;
            }
        }
    }
    assert!(checked > 1000, "{checked}");
}

#[test]
fn rls_no_update_and_no_windup_without_excitation() {
    let init = SpringEstimate {
        k_theta_r: 8.0,
        theta_0: 0.3,
    };
    let mut est = RlsSpringEstimator::new(rls_cfg(), init).unwrap();
    let tr0 = est.covariance_trace();
    assert_eq!(tr0, 200.0);
    for i in 0..200_000 {
        let theta_w = 0.3 * (i as f64 * DT).sin();
        assert_eq!(est.update(theta_w, theta_w + 1.4, 8.8), None);
    }
    assert_eq!(est.covariance_trace(), tr0, "covariance wound up");
    assert_eq!(est.latest(), Some(init));
    // Weak but non-zero excitation: the trace stays bounded by p_max.
    let mut rng = dsp::Rng::new(2);
    for i in 0..200_000 {
        let t = i as f64 * DT;
        let d = 1.4 + 0.01 * (2.0 * PI * t / 10.0).sin() + 1e-3 * rng.normal();
        est.update(0.0, d, 8.0 * (d - 0.3));
        assert!(est.covariance_trace() <= 1e4 * (1.0 + 1e-12));
    }
}

#[test]
fn rls_projects_onto_bounds() {
    // True k = 50 is outside k_bounds: the estimate must stay within the bounds
    // and reach the upper one (projection is a safety net, not a constrained LS:
    // with the truth out of bounds the estimate wanders inside them).
    let cfg = RlsConfig {
        k_bounds: (1.0, 20.0),
        theta_0_bounds: (-3.0, 3.0),
        lambda: 0.99,
        ..RlsConfig::default()
    };
    let mut est = RlsSpringEstimator::new(
        cfg,
        SpringEstimate {
            k_theta_r: 8.0,
            theta_0: 0.3,
        },
    )
    .unwrap();
    let mut k_max: f64 = 0.0;
    for i in 0..100_000 {
        let t = i as f64 * DT;
        let d = 1.4 + 0.85 * (2.0 * PI * t / 10.0).sin();
        if let Some(e) = est.update(0.0, d, 50.0 * (d - 0.3)) {
            assert!((1.0..=20.0).contains(&e.k_theta_r) && (-3.0..=3.0).contains(&e.theta_0));
            k_max = k_max.max(e.k_theta_r);
        }
    }
    assert_eq!(k_max, 20.0);
}

#[test]
fn spring_bad_configs() {
    let d = WindowedSpringConfig::default();
    let w = |c| invalid_name(WindowedSpringEstimator::new(c).unwrap_err());
    assert_eq!(w(WindowedSpringConfig { k: 1, ..d }), "k");
    assert_eq!(
        w(WindowedSpringConfig {
            min_samples: 1,
            ..d
        }),
        "min_samples"
    );
    assert_eq!(
        w(WindowedSpringConfig {
            min_samples: 2000,
            ..d
        }),
        "min_samples"
    );
    assert_eq!(w(WindowedSpringConfig { t0: 0.0, ..d }), "t0");
    assert_eq!(w(WindowedSpringConfig { t0: 0.001, ..d }), "t0");
    assert_eq!(w(WindowedSpringConfig { dt: -1.0, ..d }), "dt");
    assert_eq!(
        w(WindowedSpringConfig {
            min_deflection_std: f64::NAN,
            ..d
        }),
        "min_deflection_std"
    );
    let r = RlsConfig::default();
    let init = SpringEstimate {
        k_theta_r: 8.0,
        theta_0: 0.3,
    };
    let n = |c| invalid_name(RlsSpringEstimator::new(c, init).unwrap_err());
    assert_eq!(n(RlsConfig { lambda: 1.5, ..r }), "lambda");
    assert_eq!(n(RlsConfig { lambda: 0.0, ..r }), "lambda");
    assert_eq!(n(RlsConfig { p0: -1.0, ..r }), "p0");
    assert_eq!(n(RlsConfig { p_max: 0.0, ..r }), "p_max");
    assert_eq!(
        n(RlsConfig {
            k_bounds: (-1.0, 10.0),
            ..r
        }),
        "k_bounds"
    );
    assert_eq!(
        n(RlsConfig {
            theta_0_bounds: (1.0, -1.0),
            ..r
        }),
        "theta_0_bounds"
    );
    let bad_init = SpringEstimate {
        k_theta_r: -8.0,
        theta_0: 0.3,
    };
    assert_eq!(
        invalid_name(RlsSpringEstimator::new(r, bad_init).unwrap_err()),
        "initial.k_theta_r"
    );
    // NaN samples are skipped, never propagated.
    let mut est = WindowedSpringEstimator::new(d).unwrap();
    assert_eq!(est.update(f64::NAN, 1.0, 1.0), None);
}

#[test]
fn windowed_sums_do_not_drift() {
    // K = 50, t0 = dt: after 20000 inserts (400 windows, 400 accumulator swaps)
    // the sliding solution equals a batch solve on the last 50 samples.
    let cfg = WindowedSpringConfig {
        k: 50,
        t0: DT,
        min_samples: 10,
        ..WindowedSpringConfig::default()
    };
    let mut est = WindowedSpringEstimator::new(cfg).unwrap();
    let mut rng = dsp::Rng::new(21);
    let mut hist = Vec::new();
    let mut last = None;
    for i in 0..20_017 {
        let (w, s, f) = sample(i as f64 * DT * 7.3, &mut rng);
        hist.push((s - w, f));
        last = est.update(w, s, f).or(last);
    }
    let tail = &hist[hist.len() - 50..];
    let x = nalgebra::DMatrix::from_fn(50, 2, |k, j| if j == 0 { 1.0 } else { tail[k].0 });
    let y = nalgebra::DVector::from_fn(50, |k, _| tail[k].1);
    let b = control::weighted_least_squares(&x, &y, None).unwrap();
    let e = last.unwrap();
    assert_close(e.k_theta_r, b[1], 1e-9, "k");
    assert_close(e.theta_0, -b[0] / b[1], 1e-9, "theta_0");
}
