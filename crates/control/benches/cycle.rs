//! One control cycle of one winch (Estimator::step + Controller::step, Eq21,
//! adaptive delay, windowed spring and windowed joint model estimation) on a
//! synthetic moving θw, and the polynomial predictor alone.
//!
//! Besides criterion's report, prints the median ns per cycle over batches.

use std::f64::consts::PI;
use std::hint::black_box;
use std::time::Instant;

use control::{
    Controller, ControllerConfig, ControllerKind, DelayMode, Estimator, EstimatorConfig,
    ModelRegression, PolyPredictor, PredictorConfig, SensorSample, SpringEstimation,
    WindowedModelConfig, WindowedSpringConfig,
};
use criterion::Criterion;

const DT: f64 = 0.005;

struct Loop {
    est: Estimator,
    ctl: Controller,
    theta_w: Vec<f64>,
    noise: Vec<f64>,
    i: usize,
    theta_s: f64,
}

impl Loop {
    fn new() -> Self {
        let cfg = EstimatorConfig {
            delay: DelayMode::Adaptive(Default::default()),
            spring: SpringEstimation::Windowed(WindowedSpringConfig::default()),
            model: Some(WindowedModelConfig {
                regression: ModelRegression::Joint,
                ..Default::default()
            }),
            ..EstimatorConfig::default()
        };
        let est = Estimator::new(cfg).unwrap();
        let ctl = Controller::new(ControllerConfig {
            kind: ControllerKind::Eq21,
            mu: 0.05,
        })
        .unwrap();
        let n = 1 << 16;
        let mut rng = dsp::Rng::new(1);
        let theta_w = (0..n)
            .map(|k| {
                let t = k as f64 * DT;
                2.0 * PI / 3.0 * (2.0 * PI * t / 4.0).sin() + 1e-4 * rng.normal()
            })
            .collect();
        let noise = (0..n).map(|_| 0.01 * rng.normal()).collect();
        let mut l = Loop {
            est,
            ctl,
            theta_w,
            noise,
            i: 0,
            theta_s: 1.3,
        };
        // Warm up past the window fill so every estimator is solving.
        for _ in 0..20_000 {
            l.cycle();
        }
        l
    }

    #[inline]
    fn cycle(&mut self) -> f64 {
        let j = self.i & (self.theta_w.len() - 1);
        self.i += 1;
        let theta_w = self.theta_w[j];
        let f_c = 8.0 + 2.0 * (self.i as f64 * DT * 0.7).sin();
        let f = 8.24 * (self.theta_s - theta_w - 0.3) + self.noise[j];
        let s = SensorSample {
            theta_w,
            theta_s: self.theta_s,
            f,
            valid: true,
        };
        let e = self.est.step(&s, f_c);
        let theta_c = self.ctl.step(&s, f_c, &e).unwrap_or(self.theta_s);
        self.theta_s = theta_c;
        theta_c
    }
}

fn predictor_loop() -> (PolyPredictor, Vec<f64>) {
    let p = PolyPredictor::new(PredictorConfig::default()).unwrap();
    let x = (0..4096).map(|k| (k as f64 * DT * 1.5).sin()).collect();
    (p, x)
}

/// Median over `batches` of the mean ns per call within a batch of `per` calls.
fn median_ns(mut f: impl FnMut(), batches: usize, per: usize) -> f64 {
    let mut v: Vec<f64> = (0..batches)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..per {
                f();
            }
            t.elapsed().as_nanos() as f64 / per as f64
        })
        .collect();
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn main() {
    let mut c = Criterion::default().configure_from_args();
    {
        let mut l = Loop::new();
        c.bench_function("cycle_eq21_adaptive_windowed_joint", |b| {
            b.iter(|| black_box(l.cycle()))
        });
    }
    {
        let (mut p, x) = predictor_loop();
        let mut i = 0usize;
        c.bench_function("poly_predictor_push_predict", |b| {
            b.iter(|| {
                p.push(black_box(x[i & 4095]));
                i += 1;
                black_box(p.predict(black_box(0.015)))
            })
        });
    }
    c.final_summary();

    // Our own medians: batches of 8000 cycles (one full K-insert refresh period
    // of the windowed estimators is K·t0/dt = 8000 cycles).
    let mut l = Loop::new();
    let cycle = median_ns(
        || {
            black_box(l.cycle());
        },
        200,
        8000,
    );
    let (mut p, x) = predictor_loop();
    let mut i = 0usize;
    let pred = median_ns(
        || {
            p.push(black_box(x[i & 4095]));
            i += 1;
            black_box(p.predict(0.015));
        },
        200,
        8000,
    );
    // Worst single cycle (includes the solves every t0 and the K-insert refresh).
    let mut l = Loop::new();
    let mut single: Vec<u128> = (0..80_000)
        .map(|_| {
            let t = Instant::now();
            black_box(l.cycle());
            t.elapsed().as_nanos()
        })
        .collect();
    single.sort_unstable();
    let p999 = single[single.len() * 999 / 1000];
    let worst = single[single.len() - 1];
    let over5us = single.iter().filter(|&&v| v > 5_000).count();
    println!("median ns per cycle (Estimator::step + Controller::step, Eq21): {cycle:.0}");
    println!("median ns per PolyPredictor push+predict (N=23, p=3): {pred:.0}");
    println!(
        "single cycles over 80000 (timer overhead included): p99.9 {p999} ns, worst {worst} ns, {over5us} above 5 us"
    );
}
