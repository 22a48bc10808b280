//! Online estimation of the clockspring characteristics, paper section IV-C1
//! (windowed least squares) and footnote 3 (recursive least squares).

use serde::{Deserialize, Serialize};

use crate::error::{check_bounds, check_non_negative, check_positive, invalid, ControlError};
use crate::wls::NormalEquations;

/// Estimated spring characteristics: `f ≈ k_θ,r (θs − θw − θ0)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SpringEstimate {
    /// `k_θ,r`: stiffness referred to the cable force, N/rad.
    pub k_theta_r: f64,
    /// `θ0`: equilibrium offset, rad.
    pub theta_0: f64,
}

/// Decimation factor `round(t0/dt)` (≥ 1), validating both.
pub(crate) fn decimation(t0: f64, dt: f64) -> Result<usize, ControlError> {
    check_positive("t0", t0)?;
    check_positive("dt", dt)?;
    let m = (t0 / dt).round();
    if m < 1.0 {
        return Err(invalid("t0", t0, "buffer sampling interval must be >= dt"));
    }
    if m > 1e9 {
        return Err(invalid(
            "t0",
            t0,
            "buffer sampling interval is absurdly long",
        ));
    }
    Ok(m as usize)
}

/// Counts control cycles and says which ones sample the buffer: every
/// `round(t0/dt)`-th, starting with the first.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct Decimator {
    every: usize,
    phase: usize,
}

impl Decimator {
    /// One sample every `t0` at cycle time `dt` (see [`decimation`]).
    pub(crate) fn new(t0: f64, dt: f64) -> Result<Self, ControlError> {
        Ok(Decimator {
            every: decimation(t0, dt)?,
            phase: 0,
        })
    }

    /// Advances one cycle; true when this cycle samples.
    pub(crate) fn tick(&mut self) -> bool {
        let due = self.phase == 0;
        self.phase += 1;
        if self.phase >= self.every {
            self.phase = 0;
        }
        due
    }

    /// Cycles between samples.
    pub(crate) fn every(&self) -> usize {
        self.every
    }
}

/// Parameters of [`WindowedSpringEstimator`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WindowedSpringConfig {
    /// `K`: buffer length in samples (paper: 1000).
    pub k: usize,
    /// `t0`: buffer sampling interval, s (paper: 0.04); rounded to a whole number
    /// of cycles `round(t0/dt)`.
    pub t0: f64,
    /// Control cycle time, s (the interval between [`WindowedSpringEstimator::update`] calls).
    pub dt: f64,
    /// Minimum number of buffered samples before solving (2 ≤ · ≤ K).
    pub min_samples: usize,
    /// Excitation check: minimum standard deviation of the deflection
    /// `θs − θw` over the window, rad.
    pub min_deflection_std: f64,
}

impl Default for WindowedSpringConfig {
    /// `K = 1000`, `t0 = 0.04 s` (paper IV-D a), `dt = 5 ms`, 100 samples,
    /// 0.02 rad.
    fn default() -> Self {
        WindowedSpringConfig {
            k: 1000,
            t0: 0.04,
            dt: 0.005,
            min_samples: 100,
            min_deflection_std: 0.02,
        }
    }
}

impl WindowedSpringConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), ControlError> {
        if self.k < 2 {
            return Err(invalid(
                "k",
                self.k as f64,
                "window must hold at least 2 samples",
            ));
        }
        if self.min_samples < 2 || self.min_samples > self.k {
            return Err(invalid(
                "min_samples",
                self.min_samples as f64,
                "must lie in [2, k]",
            ));
        }
        check_non_negative("min_deflection_std", self.min_deflection_std)?;
        decimation(self.t0, self.dt).map(|_| ())
    }
}

/// Paper IV-C1: every `t0` buffer `(θw, θs, f)`; solve (14) with
/// `X = [1 (θs − θw)]`, `y = f` over the last `K` buffered samples;
/// `θ̂0 = −β0/β_k,θ`, `k̂_θ,r = β_k,θ`.
///
/// Sliding [`NormalEquations`] (add newest, remove oldest): no allocation per
/// cycle. To stop rounding drift the sums are rebuilt every `K` inserts; the
/// rebuild is spread over the cycles (a second accumulator adds every insert
/// and, after `K` of them, holds exactly the window and replaces the sliding
/// one), so no cycle pays for a full pass over the buffer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WindowedSpringEstimator {
    cfg: WindowedSpringConfig,
    decim: Decimator,
    defl: Vec<f64>,
    force: Vec<f64>,
    head: usize,
    len: usize,
    inserts: usize,
    ne: NormalEquations<2>,
    fresh: NormalEquations<2>,
    latest: Option<SpringEstimate>,
}

impl WindowedSpringEstimator {
    /// Validates `cfg` and allocates the buffer.
    pub fn new(cfg: WindowedSpringConfig) -> Result<Self, ControlError> {
        cfg.validate()?;
        Ok(WindowedSpringEstimator {
            decim: Decimator::new(cfg.t0, cfg.dt)?,
            cfg,
            defl: vec![0.0; cfg.k],
            force: vec![0.0; cfg.k],
            head: 0,
            len: 0,
            inserts: 0,
            ne: NormalEquations::new(),
            fresh: NormalEquations::new(),
            latest: None,
        })
    }

    /// Called every control cycle. Returns a fresh estimate when one was solved
    /// this cycle (every `t0`), the window holds `min_samples`, is excited
    /// enough and gives `k̂ > 0`. Non-finite inputs are skipped.
    pub fn update(&mut self, theta_w: f64, theta_s: f64, f: f64) -> Option<SpringEstimate> {
        if !(theta_w.is_finite() && theta_s.is_finite() && f.is_finite()) {
            return None;
        }
        if !self.decim.tick() {
            return None;
        }
        let d = theta_s - theta_w;
        let k = self.cfg.k;
        if self.len == k {
            self.ne
                .remove(&[1.0, self.defl[self.head]], self.force[self.head], 1.0);
        } else {
            self.len += 1;
        }
        self.defl[self.head] = d;
        self.force[self.head] = f;
        self.head = if self.head + 1 == k { 0 } else { self.head + 1 };
        self.ne.add(&[1.0, d], f, 1.0);
        self.fresh.add(&[1.0, d], f, 1.0);
        self.inserts += 1;
        if self.inserts >= k {
            // `fresh` saw exactly the last K inserts: the window, without drift.
            self.ne = self.fresh.clone();
            self.fresh.clear();
            self.inserts = 0;
        }
        if self.len < self.cfg.min_samples {
            return None;
        }
        let n = self.ne.xtwx(0, 0);
        let mean = self.ne.xtwx(0, 1) / n;
        let var = self.ne.xtwx(1, 1) / n - mean * mean;
        if !(var.max(0.0).sqrt() >= self.cfg.min_deflection_std) {
            return None;
        }
        let beta = self.ne.solve().ok()?;
        let est = SpringEstimate {
            k_theta_r: beta[1],
            theta_0: -beta[0] / beta[1],
        };
        if !(est.k_theta_r > 0.0 && est.k_theta_r.is_finite() && est.theta_0.is_finite()) {
            return None;
        }
        self.latest = Some(est);
        Some(est)
    }

    /// The most recent estimate, if any.
    pub fn latest(&self) -> Option<SpringEstimate> {
        self.latest
    }

    /// Number of buffered samples.
    pub fn len(&self) -> usize {
        self.len
    }

    /// `true` when nothing is buffered.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// Parameters of [`RlsSpringEstimator`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RlsConfig {
    /// Forgetting factor per buffered sample, `0 < λ ≤ 1` (e.g. 0.9995: a memory
    /// of about 2000 samples, 80 s at `t0 = 0.04 s`).
    pub lambda: f64,
    /// Initial covariance `P = p0·I`.
    pub p0: f64,
    /// Upper bound on `trace(P)` (covariance clamp).
    pub p_max: f64,
    /// Excitation check: the update (and the forgetting) is skipped when the
    /// deflection `θs − θw` changed by less than this rate since the previous
    /// sample, rad/s.
    pub min_deflection_rate: f64,
    /// Projection bounds of `k_θ,r`, N/rad (lower bound > 0).
    pub k_bounds: (f64, f64),
    /// Projection bounds of `θ0`, rad.
    pub theta_0_bounds: (f64, f64),
    /// Sampling interval of the regression, s (rounded to whole cycles).
    pub t0: f64,
    /// Control cycle time, s.
    pub dt: f64,
}

impl Default for RlsConfig {
    /// `λ = 0.9995`, `p0 = 100`, `trace(P) ≤ 1e4`, 0.01 rad/s, `k ∈ [1, 100]`,
    /// `θ0 ∈ [−10, 10]`, `t0 = 0.04 s`, `dt = 5 ms`.
    fn default() -> Self {
        RlsConfig {
            lambda: 0.9995,
            p0: 100.0,
            p_max: 1e4,
            min_deflection_rate: 0.01,
            k_bounds: (1.0, 100.0),
            theta_0_bounds: (-10.0, 10.0),
            t0: 0.04,
            dt: 0.005,
        }
    }
}

impl RlsConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), ControlError> {
        if !(self.lambda.is_finite() && self.lambda > 0.0 && self.lambda <= 1.0) {
            return Err(invalid("lambda", self.lambda, "must lie in (0, 1]"));
        }
        check_positive("p0", self.p0)?;
        check_positive("p_max", self.p_max)?;
        check_non_negative("min_deflection_rate", self.min_deflection_rate)?;
        check_bounds("k_bounds", self.k_bounds)?;
        if self.k_bounds.0 <= 0.0 {
            return Err(invalid(
                "k_bounds",
                self.k_bounds.0,
                "lower bound must be > 0",
            ));
        }
        check_bounds("theta_0_bounds", self.theta_0_bounds)?;
        decimation(self.t0, self.dt).map(|_| ())
    }
}

/// Footnote 3 alternative: recursive least squares with exponential forgetting
/// on the regression of IV-C1 (`X = [1 (θs − θw)]`, `y = f`), with a bounded
/// covariance (trace clamp at `p_max`), an excitation check (no update and no
/// forgetting without deflection change, so no covariance wind-up) and
/// projection of `(k_θ,r, θ0)` onto their bounds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RlsSpringEstimator {
    cfg: RlsConfig,
    decim: Decimator,
    beta: [f64; 2],
    p: [[f64; 2]; 2],
    last_defl: Option<f64>,
    latest: SpringEstimate,
}

impl RlsSpringEstimator {
    /// Validates `cfg` and `initial` (projected onto the bounds) and starts with
    /// `P = p0·I`.
    pub fn new(cfg: RlsConfig, initial: SpringEstimate) -> Result<Self, ControlError> {
        cfg.validate()?;
        check_positive("initial.k_theta_r", initial.k_theta_r)?;
        if !initial.theta_0.is_finite() {
            return Err(invalid(
                "initial.theta_0",
                initial.theta_0,
                "must be finite",
            ));
        }
        let mut s = RlsSpringEstimator {
            decim: Decimator::new(cfg.t0, cfg.dt)?,
            cfg,
            beta: [0.0; 2],
            p: [[cfg.p0, 0.0], [0.0, cfg.p0]],
            last_defl: None,
            latest: initial,
        };
        s.clamp_trace();
        s.project(initial.k_theta_r, initial.theta_0);
        Ok(s)
    }

    fn project(&mut self, k: f64, theta_0: f64) {
        let k = k.clamp(self.cfg.k_bounds.0, self.cfg.k_bounds.1);
        let theta_0 = theta_0.clamp(self.cfg.theta_0_bounds.0, self.cfg.theta_0_bounds.1);
        self.beta = [-k * theta_0, k];
        self.latest = SpringEstimate {
            k_theta_r: k,
            theta_0,
        };
    }

    fn clamp_trace(&mut self) {
        let tr = self.p[0][0] + self.p[1][1];
        if tr > self.cfg.p_max {
            let s = self.cfg.p_max / tr;
            for row in self.p.iter_mut() {
                for v in row.iter_mut() {
                    *v *= s;
                }
            }
        }
    }

    /// Called every control cycle; every `t0` one RLS step is taken if the
    /// deflection moved. Returns the new estimate when an update happened.
    pub fn update(&mut self, theta_w: f64, theta_s: f64, f: f64) -> Option<SpringEstimate> {
        if !(theta_w.is_finite() && theta_s.is_finite() && f.is_finite()) {
            return None;
        }
        if !self.decim.tick() {
            return None;
        }
        let d = theta_s - theta_w;
        let prev = self.last_defl.replace(d)?;
        let rate = (d - prev).abs() / (self.decim.every() as f64 * self.cfg.dt);
        if rate < self.cfg.min_deflection_rate {
            return None;
        }
        let x = [1.0, d];
        let p = self.p;
        let px = [p[0][0] + p[0][1] * d, p[1][0] + p[1][1] * d];
        let lambda = self.cfg.lambda;
        let denom = lambda + x[0] * px[0] + x[1] * px[1];
        if !(denom > 0.0 && denom.is_finite()) {
            self.p = [[self.cfg.p0, 0.0], [0.0, self.cfg.p0]];
            self.clamp_trace();
            return None;
        }
        let gain = [px[0] / denom, px[1] / denom];
        let e = f - (self.beta[0] + self.beta[1] * d);
        let b0 = self.beta[0] + gain[0] * e;
        let b1 = self.beta[1] + gain[1] * e;
        let mut np = [[0.0; 2]; 2];
        for (i, row) in np.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = (p[i][j] - gain[i] * px[j]) / lambda;
            }
        }
        let off = 0.5 * (np[0][1] + np[1][0]);
        np[0][1] = off;
        np[1][0] = off;
        let det = np[0][0] * np[1][1] - off * off;
        if !(np[0][0] > 0.0 && np[1][1] > 0.0 && det > 0.0 && det.is_finite()) {
            np = [[self.cfg.p0, 0.0], [0.0, self.cfg.p0]];
        }
        self.p = np;
        self.clamp_trace();
        if !(b1 > 0.0 && b0.is_finite() && b1.is_finite()) {
            // Keep the previous parameters (self.beta is untouched).
            return None;
        }
        self.project(b1, -b0 / b1);
        Some(self.latest)
    }

    /// The current estimate (the projected initial value before any update).
    pub fn latest(&self) -> Option<SpringEstimate> {
        Some(self.latest)
    }

    /// The current covariance trace.
    pub fn covariance_trace(&self) -> f64 {
        self.p[0][0] + self.p[1][1]
    }
}
