//! Shared helpers for the integration tests: a tiny synthetic winch plant.
#![allow(dead_code)]

use control::{Controller, Estimate, Estimator, SensorSample};
use std::collections::VecDeque;

/// A one-winch plant: θw harmonic (+ noise), θs = θc delayed by `delay_cycles`,
/// f = k(θs − θw − θ0) + β_m x_m + noise.
pub struct Plant {
    pub dt: f64,
    pub t: f64,
    pub k: f64,
    pub theta_0: f64,
    pub beta_m: [f64; 4],
    pub amp: f64,
    pub omega: f64,
    pub queue: VecDeque<f64>,
    pub rng: dsp::Rng,
    pub noise_f: f64,
    pub noise_theta: f64,
    pub theta_w: f64,
    pub theta_w_dot: f64,
}

impl Plant {
    pub fn new(seed: u64, delay_cycles: usize) -> Self {
        Plant {
            dt: 0.005,
            t: 0.0,
            k: 8.24,
            theta_0: 0.3,
            beta_m: [0.002, -0.02, -0.1, -0.03],
            amp: 2.0 * std::f64::consts::PI / 3.0,
            omega: 2.0 * std::f64::consts::PI / 4.0,
            queue: std::iter::repeat_n(1.0, delay_cycles.max(1)).collect(),
            rng: dsp::Rng::new(seed),
            noise_f: 0.01,
            noise_theta: 1e-4,
            theta_w: 0.0,
            theta_w_dot: 0.0,
        }
    }

    /// Samples the plant at the current time (θs is the oldest queued command).
    pub fn sample(&mut self) -> SensorSample {
        self.theta_w = self.amp * (self.omega * self.t).sin();
        self.theta_w_dot = self.amp * self.omega * (self.omega * self.t).cos();
        let theta_s = *self.queue.front().unwrap();
        let (s, c) = self.theta_w.sin_cos();
        let sg = if self.theta_w_dot > 0.0 {
            1.0
        } else if self.theta_w_dot < 0.0 {
            -1.0
        } else {
            0.0
        };
        let xb = self.beta_m[0] + self.beta_m[1] * s + self.beta_m[2] * c + self.beta_m[3] * sg;
        let f = self.k * (theta_s - self.theta_w - self.theta_0)
            + xb
            + self.noise_f * self.rng.normal();
        SensorSample {
            theta_w: self.theta_w + self.noise_theta * self.rng.normal(),
            theta_s,
            f,
            valid: true,
        }
    }

    /// Applies a shaft command and advances time one cycle.
    pub fn command(&mut self, theta_c: f64) {
        self.queue.pop_front();
        self.queue.push_back(theta_c);
        self.t += self.dt;
    }
}

/// One closed-loop cycle; returns (estimate, θc).
pub fn cycle(
    plant: &mut Plant,
    est: &mut Estimator,
    ctl: &mut Controller,
    f_c: f64,
) -> (Estimate, f64) {
    let s = plant.sample();
    let e = est.step(&s, f_c);
    let theta_c = ctl.step(&s, f_c, &e).unwrap();
    plant.command(theta_c);
    (e, theta_c)
}

/// Every f64 of an estimate as bits.
pub fn estimate_bits(e: &Estimate) -> Vec<u64> {
    let mut v = vec![
        e.theta_w_pred,
        e.theta_w_dot_pred,
        e.theta_w_ddot_pred,
        e.theta_w_dot,
        e.tau_pred,
        e.k_theta_r,
        e.theta_0,
        e.monitored_k_theta_r,
        e.monitored_theta_0,
    ];
    v.extend_from_slice(&e.beta_m);
    v.extend_from_slice(&e.monitored_beta_m);
    let mut bits: Vec<u64> = v.iter().map(|x| x.to_bits()).collect();
    bits.push(e.warm as u64);
    bits
}

pub fn assert_close(a: f64, b: f64, tol: f64, what: &str) {
    assert!((a - b).abs() <= tol, "{what}: {a} vs {b} (tol {tol})");
}

pub fn invalid_name(e: control::ControlError) -> &'static str {
    match e {
        control::ControlError::InvalidParameter { name, .. } => name,
        other => panic!("expected InvalidParameter, got {other:?}"),
    }
}
