//! Estimation of the actuator model `x_m β_m`, paper sections IV-C2 and IV-D c.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::delay::sgn;
use crate::error::{check_samples, invalid, ControlError};
use crate::spring::{decimation, Decimator, SpringEstimate};
use crate::wls::{weighted_least_squares, NormalEquations};

/// Speed above which a sample counts as "moving" for the excitation check, rad/s
/// (the paper's `θ_trunc`).
pub const MOVING_SPEED: f64 = 0.05;

/// How the model coefficients are regressed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelRegression {
    /// IV-C2: `X_m = [1 sin θw cos θw sgn θ̇w]` on the plant residual
    /// `y = f − k̂(θs − θw − θ̂0)` with the spring estimate passed in.
    Separate,
    /// IV-D c: `X = [X_m (θs − θw)]`, `y = f`, spring and model together.
    Joint,
}

/// A model estimate: `β_m = [β0 β_sin β_cos β_sgn]`, and for
/// [`ModelRegression::Joint`] the spring characteristics found with it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ModelEstimate {
    /// `[β0, β_sin, β_cos, β_sgn]`, N.
    pub beta_m: [f64; 4],
    /// The jointly estimated spring (Joint only).
    pub spring: Option<SpringEstimate>,
}

/// Parameters of [`WindowedModelEstimator`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WindowedModelConfig {
    /// Buffer length `K`, samples.
    pub k: usize,
    /// Buffer sampling interval `t0`, s (rounded to whole cycles).
    pub t0: f64,
    /// Control cycle time, s.
    pub dt: f64,
    /// Minimum number of buffered samples before solving (`> `number of
    /// coefficients, `≤ K`).
    pub min_samples: usize,
    /// Which regression.
    pub regression: ModelRegression,
    /// Excitation check: fraction of the window with `|θ̇w| > 0.05 rad/s`
    /// required, in `[0, 1]`.
    pub min_speed_fraction: f64,
}

impl Default for WindowedModelConfig {
    /// `K = 1000`, `t0 = 0.04 s` (as for the spring), `dt = 5 ms`, 100 samples,
    /// separate regression, 20 % moving.
    fn default() -> Self {
        WindowedModelConfig {
            k: 1000,
            t0: 0.04,
            dt: 0.005,
            min_samples: 100,
            regression: ModelRegression::Separate,
            min_speed_fraction: 0.2,
        }
    }
}

impl WindowedModelConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), ControlError> {
        let p = match self.regression {
            ModelRegression::Separate => 4,
            ModelRegression::Joint => 5,
        };
        if self.k <= p {
            return Err(invalid(
                "k",
                self.k as f64,
                "window must exceed the number of coefficients",
            ));
        }
        if self.min_samples <= p || self.min_samples > self.k {
            return Err(invalid(
                "min_samples",
                self.min_samples as f64,
                "must exceed the number of coefficients and be <= k",
            ));
        }
        if !(self.min_speed_fraction.is_finite() && (0.0..=1.0).contains(&self.min_speed_fraction))
        {
            return Err(invalid(
                "min_speed_fraction",
                self.min_speed_fraction,
                "must lie in [0, 1]",
            ));
        }
        decimation(self.t0, self.dt).map(|_| ())
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
enum Accumulator {
    Separate(NormalEquations<4>),
    Joint(NormalEquations<5>),
}

/// Windowed estimation of `β_m` (IV-C2, IV-D c), same buffering as the spring
/// estimator (every `t0`, last `K` samples, sliding normal equations rebuilt
/// drift-free every `K` inserts by a second accumulator, no allocation per cycle).
///
/// * Separate: `X_m = [1 sin θw cos θw sgn θ̇w]`,
///   `y = f − k̂(θs − θw − θ̂0)` with the spring estimate passed to `update`
///   (the plant residual, independent of the controller and of `f_c`).
/// * Joint: `X = [X_m (θs − θw)]`, `y = f`; the intercept is attributed to `θ0`
///   (`β0 = 0` in the result, `θ̂0 = −intercept/k̂`) and `k̂` is the last coefficient.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WindowedModelEstimator {
    cfg: WindowedModelConfig,
    decim: Decimator,
    rows: Vec<[f64; 5]>,
    ys: Vec<f64>,
    moving: Vec<bool>,
    moving_count: usize,
    head: usize,
    len: usize,
    inserts: usize,
    acc: Accumulator,
    fresh: Accumulator,
    latest: Option<ModelEstimate>,
}

impl WindowedModelEstimator {
    /// Validates `cfg` and allocates the buffer.
    pub fn new(cfg: WindowedModelConfig) -> Result<Self, ControlError> {
        cfg.validate()?;
        let acc = match cfg.regression {
            ModelRegression::Separate => Accumulator::Separate(NormalEquations::new()),
            ModelRegression::Joint => Accumulator::Joint(NormalEquations::new()),
        };
        Ok(WindowedModelEstimator {
            fresh: acc.clone(),
            decim: Decimator::new(cfg.t0, cfg.dt)?,
            cfg,
            rows: vec![[0.0; 5]; cfg.k],
            ys: vec![0.0; cfg.k],
            moving: vec![false; cfg.k],
            moving_count: 0,
            head: 0,
            len: 0,
            inserts: 0,
            acc,
            latest: None,
        })
    }

    fn acc_add(acc: &mut Accumulator, row: &[f64; 5], y: f64, sign: f64) {
        match acc {
            Accumulator::Separate(ne) => {
                let x = [row[0], row[1], row[2], row[3]];
                if sign > 0.0 {
                    ne.add(&x, y, 1.0)
                } else {
                    ne.remove(&x, y, 1.0)
                }
            }
            Accumulator::Joint(ne) => {
                if sign > 0.0 {
                    ne.add(row, y, 1.0)
                } else {
                    ne.remove(row, y, 1.0)
                }
            }
        }
    }

    /// Called every control cycle with the measured sample, the drum speed and
    /// the spring estimate used for the Separate residual. Returns a fresh
    /// estimate when one was solved this cycle (every `t0`), the window holds
    /// `min_samples`, enough of it is moving and the regression is regular.
    /// Non-finite inputs (or `k̂ ≤ 0`) are skipped.
    pub fn update(
        &mut self,
        theta_w: f64,
        theta_w_dot: f64,
        theta_s: f64,
        f: f64,
        spring: SpringEstimate,
    ) -> Option<ModelEstimate> {
        let sep = matches!(self.acc, Accumulator::Separate(_));
        if !(theta_w.is_finite() && theta_w_dot.is_finite() && theta_s.is_finite() && f.is_finite())
        {
            return None;
        }
        if sep
            && !(spring.k_theta_r.is_finite()
                && spring.k_theta_r > 0.0
                && spring.theta_0.is_finite())
        {
            return None;
        }
        if !self.decim.tick() {
            return None;
        }
        let d = theta_s - theta_w;
        let (s, c) = theta_w.sin_cos();
        let row = [1.0, s, c, sgn(theta_w_dot), d];
        let y = if sep {
            f - spring.k_theta_r * (d - spring.theta_0)
        } else {
            f
        };
        let mv = theta_w_dot.abs() > MOVING_SPEED;
        let k = self.cfg.k;
        let h = self.head;
        if self.len == k {
            let old = self.rows[h];
            Self::acc_add(&mut self.acc, &old, self.ys[h], -1.0);
            if self.moving[h] {
                self.moving_count -= 1;
            }
        } else {
            self.len += 1;
        }
        self.rows[h] = row;
        self.ys[h] = y;
        self.moving[h] = mv;
        if mv {
            self.moving_count += 1;
        }
        Self::acc_add(&mut self.acc, &row, y, 1.0);
        Self::acc_add(&mut self.fresh, &row, y, 1.0);
        self.head = if h + 1 == k { 0 } else { h + 1 };
        self.inserts += 1;
        if self.inserts >= k {
            // `fresh` saw exactly the last K inserts: the window, without drift.
            self.acc = self.fresh.clone();
            match &mut self.fresh {
                Accumulator::Separate(ne) => ne.clear(),
                Accumulator::Joint(ne) => ne.clear(),
            }
            self.inserts = 0;
        }
        if self.len < self.cfg.min_samples {
            return None;
        }
        if (self.moving_count as f64) < self.cfg.min_speed_fraction * self.len as f64 {
            return None;
        }
        let est = match &self.acc {
            Accumulator::Separate(ne) => {
                let b = ne.solve().ok()?;
                ModelEstimate {
                    beta_m: b,
                    spring: None,
                }
            }
            Accumulator::Joint(ne) => {
                let b = ne.solve().ok()?;
                let k_hat = b[4];
                if !(k_hat > 0.0) {
                    return None;
                }
                ModelEstimate {
                    beta_m: [0.0, b[1], b[2], b[3]],
                    spring: Some(SpringEstimate {
                        k_theta_r: k_hat,
                        theta_0: -b[0] / k_hat,
                    }),
                }
            }
        };
        let finite = est.beta_m.iter().all(|v| v.is_finite())
            && est
                .spring
                .is_none_or(|s| s.k_theta_r.is_finite() && s.theta_0.is_finite());
        if !finite {
            return None;
        }
        self.latest = Some(est);
        Some(est)
    }

    /// The most recent estimate, if any.
    pub fn latest(&self) -> Option<ModelEstimate> {
        self.latest
    }
}

/// Offline model identification on arrays (Tests 3 and 6): least squares (14)
/// of `y` on `[1 columns…]` (the intercept column is added first). Returns
/// `[β0, β_1, …]`. For Table 4 pass `[sin θw, cos θw, sgn θ̇w, θ̇w, θ̈w]`.
pub fn fit_columns(columns: &[&[f64]], y: &[f64]) -> Result<Vec<f64>, ControlError> {
    let m = y.len();
    check_samples("y", y)?;
    for c in columns {
        if c.len() != m {
            return Err(invalid(
                "columns",
                c.len() as f64,
                "every column must have the length of y",
            ));
        }
        check_samples("columns", c)?;
    }
    let l = columns.len() + 1;
    if m < l {
        return Err(ControlError::TooFewSamples {
            what: "fit_columns",
            needed: l,
            got: m,
        });
    }
    let x = DMatrix::from_fn(m, l, |k, j| if j == 0 { 1.0 } else { columns[j - 1][k] });
    let yv = DVector::from_column_slice(y);
    Ok(weighted_least_squares(&x, &yv, None)?
        .iter()
        .copied()
        .collect())
}
