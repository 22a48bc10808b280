#![allow(clippy::needless_range_loop)] // index loops compare coefficient vectors
mod common;
use common::{assert_close, cycle, estimate_bits, invalid_name, Plant};
use control::*;
use std::f64::consts::PI;

#[test]
fn controllers_match_hand_computed_values() {
    // (7): 1.0 + 8/8.24 + 0.3, with 8/8.24 = 0.970873786407767 (= 100/103).
    assert_close(
        feedforward_eq7(1.0, 8.0, 8.24, 0.3),
        1.3 + 100.0 / 103.0,
        1e-12,
        "eq7",
    );
    assert_close(
        predictive_eq17(1.1, 8.0, 8.24, 0.3),
        1.4 + 100.0 / 103.0,
        1e-12,
        "eq17",
    );
    // (21) at θ̂w = π/6, θ̂̇w = 0.02, μ = 0.05 (sat = 0.4), β_m of Table 4:
    // x_m β_m = 0.002 − 0.02·0.5 − 0.1·(√3/2) − 0.03·0.4 = −0.02 − 0.05√3.
    let xb = -0.02 - 0.05 * 3f64.sqrt();
    let beta = [0.002, -0.02, -0.1, -0.03];
    let expect = PI / 6.0 + (8.0 - xb) / 8.24 + 0.3;
    assert_close(
        model_correcting_eq21(PI / 6.0, 0.02, 8.0, 8.24, 0.3, &beta, 0.05),
        expect,
        1e-12,
        "eq21",
    );
    assert_close(
        model_term(PI / 6.0, 0.02, &beta, 0.05),
        xb,
        1e-12,
        "x_m beta_m",
    );
    // Fast: sat saturates to sgn.
    let fast = PI / 6.0 + (8.0 - (xb + 0.012 - 0.03)) / 8.24 + 0.3;
    assert_close(
        model_correcting_eq21(PI / 6.0, 3.0, 8.0, 8.24, 0.3, &beta, 0.05),
        fast,
        1e-12,
        "eq21 fast",
    );
    assert_eq!(sat(2.0), 1.0);
    assert_eq!(sat(-3.0), -1.0);
    assert_eq!(sat(0.3), 0.3);
    assert_eq!(sat(f64::NAN), 0.0);
}

#[test]
fn controller_inverts_the_force_model() {
    // With θs = θc (no delay) and f = k θ̃ + x_m β_m the force equals f_c exactly,
    // when the velocity is beyond μ (sat = sgn).
    let (k, th0, beta) = (8.24, 0.3, [0.002, -0.02, -0.1, -0.03]);
    let (tw, twd, fc) = (0.7, 0.4, 8.0);
    let tc = model_correcting_eq21(tw, twd, fc, k, th0, &beta, 0.05);
    let f = k * (tc - tw - th0) + beta[0] + beta[1] * tw.sin() + beta[2] * tw.cos() + beta[3];
    assert_close(f, fc, 1e-12, "force");
}

#[test]
fn limiters_rate_then_saturate() {
    let r = RateLimiter::new(2.0).unwrap();
    assert_close(r.step(0.0, 1.0, 0.1), 0.2, 1e-15, "up");
    assert_close(r.step(0.0, -1.0, 0.1), -0.2, 1e-15, "down");
    assert_eq!(r.step(0.0, 0.05, 0.1), 0.05);
    assert_eq!(r.step(0.3, f64::NAN, 0.1), 0.3);
    assert_eq!(
        invalid_name(RateLimiter::new(-1.0).unwrap_err()),
        "max_rate"
    );
    let mut l = ParamLimiter::new([1.0, 10.0], [-0.5, 0.0], [0.5, 100.0], [0.0, 50.0]).unwrap();
    let mut seq = Vec::new();
    for _ in 0..8 {
        seq.push(l.apply([10.0, 0.0], 0.1)[0]);
    }
    let expect = [0.1, 0.2, 0.3, 0.4, 0.5, 0.5, 0.5, 0.5];
    for (a, b) in seq.iter().zip(expect) {
        assert_close(*a, b, 1e-12, "rate then saturate");
    }
    assert_close(l.value()[1], 50.0 - 8.0, 1e-9, "second channel rate 10/s");
    assert_eq!(l.apply([f64::NAN, 42.0], 0.1)[0], 0.5);
    assert_eq!(
        invalid_name(ParamLimiter::new([1.0], [1.0], [0.0], [0.5]).unwrap_err()),
        "lo"
    );
    assert_eq!(
        invalid_name(ParamLimiter::new([f64::NAN], [0.0], [1.0], [0.5]).unwrap_err()),
        "rate"
    );
}

fn full_config() -> EstimatorConfig {
    EstimatorConfig {
        model: Some(WindowedModelConfig {
            regression: ModelRegression::Joint,
            ..WindowedModelConfig::default()
        }),
        offline: OfflineParams {
            k_theta_r: 8.0,
            theta_0: 0.25,
            beta_m: [0.0; 4],
        },
        k_rate: 0.5,
        theta_0_rate: 0.05,
        ..EstimatorConfig::default()
    }
}

#[test]
fn param_modes_frozen_and_offline() {
    let cfg = full_config();
    let mut est = Estimator::new(cfg).unwrap();
    let mut ctl = Controller::new(ControllerConfig {
        kind: ControllerKind::Eq7,
        mu: 0.05,
    })
    .unwrap();
    let mut plant = Plant::new(1, 3);
    let mut t = 0.0;
    let mut fc = |t: f64| 9.0 + 5.0 * (2.0 * PI * t / 10.0).sin();
    for _ in 0..(60.0 / 0.005) as usize {
        cycle(&mut plant, &mut est, &mut ctl, fc(t));
        t += 0.005;
    }
    let e = est.last();
    // Adaptive: the applied spring moved from the offline (8.0, 0.25) toward the truth.
    assert!((e.monitored_k_theta_r - 8.24).abs() < 0.1, "{e:?}");
    assert!((e.k_theta_r - 8.0).abs() > 0.1, "{e:?}");
    est.set_mode(ParamMode::Frozen);
    let frozen = est.last();
    let mut monitored_moved = false;
    for _ in 0..(60.0 / 0.005) as usize {
        plant.k = 7.6; // the plant drifts
        let (e, _) = cycle(&mut plant, &mut est, &mut ctl, fc(t));
        t += 0.005;
        assert_eq!(e.k_theta_r, frozen.k_theta_r);
        assert_eq!(e.theta_0, frozen.theta_0);
        assert_eq!(e.beta_m, frozen.beta_m);
        monitored_moved |= (e.monitored_k_theta_r - frozen.monitored_k_theta_r).abs() > 0.3;
    }
    assert!(
        monitored_moved,
        "monitored estimate did not follow the plant"
    );
    est.set_mode(ParamMode::Offline);
    for _ in 0..(30.0 / 0.005) as usize {
        cycle(&mut plant, &mut est, &mut ctl, fc(t));
        t += 0.005;
    }
    let e = est.last();
    assert_eq!(e.k_theta_r, 8.0);
    assert_eq!(e.theta_0, 0.25);
    assert_eq!(e.beta_m, [0.0; 4]);
    assert!((e.monitored_k_theta_r - 7.6).abs() < 0.1);
    let _ = &mut fc;
}

#[test]
fn nan_samples_never_give_nan() {
    let mut est = Estimator::new(full_config()).unwrap();
    let mut ctl = Controller::new(ControllerConfig::default()).unwrap();
    let bad = SensorSample {
        theta_w: f64::NAN,
        theta_s: 0.0,
        f: 1.0,
        valid: true,
    };
    let e = est.step(&bad, 8.0);
    assert!(!e.warm);
    assert_eq!(
        ctl.step(&bad, 8.0, &e),
        Err(ControlError::NonFinite { name: "sample" })
    );
    let mut plant = Plant::new(4, 3);
    let mut rng = dsp::Rng::new(99);
    let mut last = 0.0;
    for i in 0..20_000 {
        let mut s = plant.sample();
        let mut fc = 8.0;
        match (i + 5) % 97 {
            0 => s.theta_w = f64::NAN,
            1 => s.f = f64::INFINITY,
            2 => s.valid = false,
            3 => fc = f64::NAN,
            4 => s.theta_s = f64::NEG_INFINITY,
            _ => {}
        }
        if rng.uniform() < 0.01 {
            s.f = f64::NAN;
        }
        let e = est.step(&s, fc);
        for b in estimate_bits(&e) {
            assert!(f64::from_bits(b).is_finite() || b <= 1);
        }
        let tc = ctl.step(&s, fc, &e).unwrap();
        assert!(tc.is_finite());
        if !s.is_usable() || !fc.is_finite() {
            assert_eq!(tc, last, "held");
        }
        last = tc;
        plant.command(tc);
    }
    // A bad estimate is not used either.
    let mut e = est.last();
    e.k_theta_r = f64::NAN;
    assert_eq!(ctl.step(&plant.sample(), 8.0, &e), Ok(last));
}

#[test]
fn closed_loop_tracks_force_and_adapts_delay() {
    // 3-cycle delay in the loop (plus the cycle): (21) with adaptive τ_pred.
    let mut cfg = full_config();
    cfg.delay = DelayMode::Adaptive(AdaptiveDelayConfig {
        k_tau: 2e-2,
        ..AdaptiveDelayConfig::default()
    });
    let mut est = Estimator::new(cfg).unwrap();
    let mut ctl = Controller::new(ControllerConfig {
        kind: ControllerKind::Eq17,
        mu: 0.05,
    })
    .unwrap();
    let mut plant = Plant::new(2, 3);
    plant.beta_m = [0.0; 4];
    let (mut f, mut fcs) = (Vec::new(), Vec::new());
    let n = (200.0 / 0.005) as usize;
    for i in 0..n {
        let fc = 8.0 + 2.0 * (2.0 * PI * i as f64 * 0.005 / 10.0).sin();
        let s = plant.sample();
        let e = est.step(&s, fc);
        plant.command(ctl.step(&s, fc, &e).unwrap());
        if i > n - 8000 {
            f.push(s.f);
            fcs.push(fc);
        }
    }
    let e = est.last();
    // θs(t) = θc(t − 3 T_d): τ_ws = 15 ms.
    assert_close(e.tau_pred, 0.015, 1.5e-3, "tau_pred");
    let mae = mae_f_star(&f, &fcs, 200.0).unwrap();
    assert!(mae < 0.02, "MAE_f* = {mae}");
}

#[test]
fn config_validation_names_fields() {
    let d = EstimatorConfig::default();
    assert!(d.validate().is_ok());
    let n = |c: EstimatorConfig| invalid_name(Estimator::new(c).unwrap_err());
    assert_eq!(n(EstimatorConfig { dt: 0.0, ..d }), "dt");
    assert_eq!(
        n(EstimatorConfig {
            predictor: PredictorConfig {
                n: 3,
                ..d.predictor
            },
            ..d
        }),
        "predictor.n"
    );
    assert_eq!(
        n(EstimatorConfig {
            predictor: PredictorConfig {
                dt: 0.01,
                ..d.predictor
            },
            ..d
        }),
        "predictor.dt"
    );
    assert_eq!(
        n(EstimatorConfig {
            delay: DelayMode::Fixed { tau_pred: -0.01 },
            ..d
        }),
        "delay.tau_pred"
    );
    assert_eq!(
        n(EstimatorConfig {
            delay: DelayMode::Adaptive(AdaptiveDelayConfig {
                k_tau: f64::NAN,
                ..Default::default()
            }),
            ..d
        }),
        "delay.k_tau"
    );
    assert_eq!(
        n(EstimatorConfig {
            spring: SpringEstimation::Windowed(WindowedSpringConfig {
                t0: 0.0,
                ..Default::default()
            }),
            ..d
        }),
        "spring.t0"
    );
    assert_eq!(
        n(EstimatorConfig {
            spring: SpringEstimation::Rls(RlsConfig {
                dt: 0.001,
                ..Default::default()
            }),
            ..d
        }),
        "spring.dt"
    );
    assert_eq!(
        n(EstimatorConfig {
            model: Some(WindowedModelConfig {
                min_speed_fraction: 2.0,
                ..Default::default()
            }),
            ..d
        }),
        "model.min_speed_fraction"
    );
    assert_eq!(
        n(EstimatorConfig {
            offline: OfflineParams {
                k_theta_r: -8.0,
                ..d.offline
            },
            ..d
        }),
        "offline.k_theta_r"
    );
    assert_eq!(
        n(EstimatorConfig {
            offline: OfflineParams {
                theta_0: f64::NAN,
                ..d.offline
            },
            ..d
        }),
        "offline.theta_0"
    );
    assert_eq!(
        n(EstimatorConfig {
            offline: OfflineParams {
                beta_m: [5.0, 0.0, 0.0, 0.0],
                ..d.offline
            },
            ..d
        }),
        "offline.beta_m"
    );
    assert_eq!(n(EstimatorConfig { k_rate: -1.0, ..d }), "k_rate");
    assert_eq!(
        n(EstimatorConfig {
            k_bounds: (0.0, 10.0),
            ..d
        }),
        "k_bounds"
    );
    assert_eq!(
        n(EstimatorConfig {
            theta_0_bounds: (1.0, 0.0),
            ..d
        }),
        "theta_0_bounds"
    );
    assert_eq!(
        n(EstimatorConfig {
            beta_m_bound: f64::INFINITY,
            ..d
        }),
        "beta_m_bound"
    );
    assert_eq!(
        invalid_name(
            Controller::new(ControllerConfig {
                mu: 0.0,
                ..Default::default()
            })
            .unwrap_err()
        ),
        "mu"
    );
}

#[test]
fn controller_kind_serde_names() {
    assert_eq!(
        serde_json::to_string(&ControllerKind::Eq7).unwrap(),
        "\"eq7\""
    );
    assert_eq!(
        serde_json::to_string(&ControllerKind::Eq17).unwrap(),
        "\"eq17\""
    );
    assert_eq!(
        serde_json::from_str::<ControllerKind>("\"eq21\"").unwrap(),
        ControllerKind::Eq21
    );
}

fn restore_bit_exact(cfg: EstimatorConfig, kind: ControllerKind) {
    let mut est = Estimator::new(cfg).unwrap();
    let mut ctl = Controller::new(ControllerConfig { kind, mu: 0.05 }).unwrap();
    let mut plant = Plant::new(42, 3);
    let fc = |i: usize| 8.0 + 2.0 * (2.0 * PI * i as f64 * 0.005 / 3.0).sin();
    for i in 0..500 {
        cycle(&mut plant, &mut est, &mut ctl, fc(i));
    }
    let est_json = serde_json::to_string(&est).unwrap();
    let ctl_json = serde_json::to_string(&ctl).unwrap();
    let mut est2: Estimator = serde_json::from_str(&est_json).unwrap();
    let mut ctl2: Controller = serde_json::from_str(&ctl_json).unwrap();
    assert_eq!(est2, est);
    assert_eq!(ctl2, ctl);
    for i in 500..1500 {
        let s = plant.sample();
        let (e1, e2) = (est.step(&s, fc(i)), est2.step(&s, fc(i)));
        assert_eq!(estimate_bits(&e1), estimate_bits(&e2), "cycle {i}");
        let (c1, c2) = (
            ctl.step(&s, fc(i), &e1).unwrap(),
            ctl2.step(&s, fc(i), &e2).unwrap(),
        );
        assert_eq!(c1.to_bits(), c2.to_bits(), "cycle {i}");
        plant.command(c1);
    }
    assert_eq!(est2, est);
}

#[test]
fn serde_restore_is_bit_exact() {
    // Small windows so that the spring/model estimators are solving by cycle 500.
    let mut cfg = full_config();
    cfg.spring = SpringEstimation::Windowed(WindowedSpringConfig {
        k: 60,
        min_samples: 20,
        ..Default::default()
    });
    cfg.model = Some(WindowedModelConfig {
        k: 60,
        min_samples: 20,
        regression: ModelRegression::Joint,
        ..Default::default()
    });
    restore_bit_exact(cfg, ControllerKind::Eq21);
    let mut cfg = full_config();
    cfg.spring = SpringEstimation::Rls(RlsConfig::default());
    cfg.model = Some(WindowedModelConfig {
        k: 60,
        min_samples: 20,
        ..Default::default()
    });
    cfg.adaptive_friction_correction = true;
    restore_bit_exact(cfg, ControllerKind::Eq17);
}

#[test]
fn mae_f_star_of_a_known_signal() {
    // f = f_c + bias + a sin(2π·0.5 t) + 0.5 sin(2π·100 t): MAE_f* = (2/π)·a (the
    // bias is removed by b0, the 100 Hz line by the 10 Hz low-pass).
    let fs = 1000.0;
    let n = 20_000;
    let a = 0.1;
    let fc: Vec<f64> = (0..n)
        .map(|k| 8.0 + 2.0 * (2.0 * PI * 0.1 * k as f64 / fs).sin())
        .collect();
    let f: Vec<f64> = (0..n)
        .map(|k| {
            let t = k as f64 / fs;
            fc[k] + 0.05 + a * (2.0 * PI * 0.5 * t).sin() + 0.5 * (2.0 * PI * 100.0 * t).sin()
        })
        .collect();
    let m = mae_f_star(&f, &fc, fs).unwrap();
    assert!(
        (m - 2.0 * a / PI).abs() < 0.01 * 2.0 * a / PI,
        "MAE_f* = {m}"
    );
    assert_eq!(
        invalid_name(mae_f_star(&f, &fc, 15.0).unwrap_err()),
        "sample_rate_hz"
    );
    assert_eq!(
        invalid_name(mae_f_star(&f, &fc[1..], fs).unwrap_err()),
        "f_c"
    );
    let mut fnan = f.clone();
    fnan[7] = f64::NAN;
    assert_eq!(
        mae_f_star(&fnan, &fc, fs),
        Err(ControlError::NonFinite { name: "f" })
    );
}
