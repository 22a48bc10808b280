//! Polynomial prediction of the drum angle, paper section III-4, eq. (15)-(16).

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::error::{check_positive, invalid, ControlError};
use crate::wls::wls_operator;

/// Highest polynomial order supported by [`PolyPredictor`] (`β_t` has 8 entries).
pub const MAX_ORDER: usize = 7;

/// Parameters of the polynomial predictor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PredictorConfig {
    /// `N`: number of past drum angles in the regression (paper: 23).
    pub n: usize,
    /// `p`: polynomial order, `1 ≤ p ≤ 7`, `p < N` (paper: 3).
    pub p: usize,
    /// `T_d`: sampling interval of the drum angle, s (paper: 0.005).
    pub dt: f64,
}

impl Default for PredictorConfig {
    /// The paper's values: `N = 23`, `p = 3`, `T_d = 5 ms`.
    fn default() -> Self {
        PredictorConfig {
            n: 23,
            p: 3,
            dt: 0.005,
        }
    }
}

impl PredictorConfig {
    /// Checks `p ∈ [1, 7]`, `N > p`, `T_d > 0` (finite).
    pub fn validate(&self) -> Result<(), ControlError> {
        if self.p == 0 {
            return Err(invalid("p", 0.0, "polynomial order must be >= 1"));
        }
        if self.p > MAX_ORDER {
            return Err(invalid("p", self.p as f64, "polynomial order must be <= 7"));
        }
        if self.n <= self.p {
            return Err(invalid(
                "n",
                self.n as f64,
                "number of samples N must exceed the order p",
            ));
        }
        check_positive("dt", self.dt)
    }
}

/// A predicted drum angle and its first two time derivatives.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Prediction {
    /// `θ̂w(t + τ_pred)`, rad.
    pub theta: f64,
    /// `θ̂̇w(t + τ_pred)`, rad/s.
    pub theta_dot: f64,
    /// `θ̂̈w(t + τ_pred)`, rad/s².
    pub theta_ddot: f64,
}

/// Gaussian-like weight of the paper, `w_k = exp(-(0.015 + (t_N − t_k))² / 0.02)`
/// (times in s), for a sample `age = t_N − t_k` seconds old.
pub fn predictor_weight(age: f64) -> f64 {
    let a = 0.015 + age;
    (-(a * a) / 0.02).exp()
}

/// Paper eq. (15)-(16): polynomial prediction of `θw` from the last `N` samples,
/// fitted by the weighted least squares (14) with the Gaussian weights of
/// [`predictor_weight`].
///
/// Per footnote 2, `H = ((WX)ᵀ(WX))⁻¹(WX)ᵀW` (shape `(p+1) × N`) is computed once
/// in [`PolyPredictor::new`]; each [`PolyPredictor::push`] computes
/// `β_t = H θw` (`(p+1)·N` multiply-adds, no allocation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolyPredictor {
    cfg: PredictorConfig,
    /// Row-major `(p+1) × N`; column `k` multiplies the `k`-th oldest sample.
    h: Vec<f64>,
    /// Ring buffer of the last `N` drum angles; `head` is the oldest.
    buf: Vec<f64>,
    head: usize,
    seen: usize,
    beta: [f64; 8],
}

impl PolyPredictor {
    /// Builds the predictor and precomputes `H`. Errors: `p = 0`, `p > 7`,
    /// `N ≤ p`, `T_d ≤ 0` or non-finite, or a singular regression.
    pub fn new(cfg: PredictorConfig) -> Result<Self, ControlError> {
        cfg.validate()?;
        let (n, p) = (cfg.n, cfg.p);
        // Regress on scaled time u = (t_k − t_N)/s, s = (N−1)·T_d, so u ∈ [−1, 0]
        // (well conditioned for every p ≤ 7), then rescale β_i by 1/s^i.
        let s = (n - 1) as f64 * cfg.dt;
        let mut x = DMatrix::zeros(n, p + 1);
        let mut w = DVector::zeros(n);
        for k in 0..n {
            let age_steps = (n - 1 - k) as f64;
            let u = -age_steps / (n - 1) as f64;
            let mut ui = 1.0;
            for i in 0..=p {
                x[(k, i)] = ui;
                ui *= u;
            }
            w[k] = predictor_weight(age_steps * cfg.dt);
        }
        let hs = wls_operator(&x, Some(&w))?;
        let mut h = vec![0.0; (p + 1) * n];
        let mut si = 1.0;
        for i in 0..=p {
            for k in 0..n {
                h[i * n + k] = hs[(i, k)] / si;
            }
            si *= s;
        }
        if h.iter().any(|v| !v.is_finite()) {
            return Err(invalid(
                "dt",
                cfg.dt,
                "gives a non-finite predictor operator",
            ));
        }
        Ok(PolyPredictor {
            cfg,
            h,
            buf: vec![0.0; n],
            head: 0,
            seen: 0,
            beta: [0.0; 8],
        })
    }

    /// The configuration.
    pub fn config(&self) -> &PredictorConfig {
        &self.cfg
    }

    /// The precomputed operator `H` (row-major `(p+1) × N`, column `k`
    /// multiplies the `k`-th oldest sample).
    pub fn operator(&self) -> &[f64] {
        &self.h
    }

    /// Pushes the newest drum angle and refits `β_t`. The very first sample also
    /// fills the buffer (a constant warm start). A non-finite `theta_w` is
    /// ignored (state held): the per-cycle path never errors.
    pub fn push(&mut self, theta_w: f64) {
        if !theta_w.is_finite() {
            return;
        }
        if self.seen == 0 {
            self.reset_to(theta_w);
            self.seen = 1;
            return;
        }
        let n = self.cfg.n;
        self.buf[self.head] = theta_w;
        self.head += 1;
        if self.head == n {
            self.head = 0;
        }
        if self.seen < n {
            self.seen += 1;
        }
        self.refit();
    }

    fn refit(&mut self) {
        let n = self.cfg.n;
        let (newer, older) = self.buf.split_at(self.head);
        // Oldest first: buf[head..], then buf[..head].
        let split = older.len();
        for i in 0..=self.cfg.p {
            let row = &self.h[i * n..(i + 1) * n];
            let (r_old, r_new) = row.split_at(split);
            let mut acc = 0.0;
            for (h, x) in r_old.iter().zip(older) {
                acc += h * x;
            }
            for (h, x) in r_new.iter().zip(newer) {
                acc += h * x;
            }
            self.beta[i] = acc;
        }
    }

    /// `true` once `N` samples have been pushed since construction or the first
    /// push (a [`reset_to`](Self::reset_to) counts as warm).
    pub fn is_warm(&self) -> bool {
        self.seen >= self.cfg.n
    }

    /// Fills the buffer with the constant `theta_w` (warm start); non-finite
    /// values are ignored.
    pub fn reset_to(&mut self, theta_w: f64) {
        if !theta_w.is_finite() {
            return;
        }
        self.buf.fill(theta_w);
        self.head = 0;
        self.seen = self.cfg.n;
        self.refit();
    }

    /// `β_t` of (16) in seconds (`θ = Σ β_i τ^i`); entries above `p` are 0.
    pub fn coefficients(&self) -> [f64; 8] {
        self.beta
    }

    /// Paper eq. (16): `θ̂w(t + τ) = x_t(τ) β_t`, and the derivatives with the
    /// element-wise derivatives `ẋ_t`, `ẍ_t` of (15). A non-finite `tau_pred` is
    /// treated as 0.
    #[inline]
    pub fn predict(&self, tau_pred: f64) -> Prediction {
        let tau = if tau_pred.is_finite() { tau_pred } else { 0.0 };
        let b = &self.beta;
        // Horner for the polynomial and its derivatives.
        let (mut v, mut d1, mut d2) = (0.0, 0.0, 0.0);
        for i in (0..=self.cfg.p).rev() {
            d2 = d2 * tau + 2.0 * d1;
            d1 = d1 * tau + v;
            v = v * tau + b[i];
        }
        Prediction {
            theta: v,
            theta_dot: d1,
            theta_ddot: d2,
        }
    }
}
