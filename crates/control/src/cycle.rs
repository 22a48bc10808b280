//! The per-winch, per-cycle loop: [`Estimator`] (prediction, delay, spring and
//! model estimation, mode, limits) and [`Controller`] ((7), (17) or (21)).
//!
//! The simulator runs both in-process; later they run in separate processes and
//! exchange [`Estimate`], a plain `Copy` struct of `f64`/`bool`.

use serde::{Deserialize, Serialize};

use crate::adaptive::{AdaptiveDelay, AdaptiveDelayConfig};
use crate::controller::{feedforward_eq7, model_correcting_eq21, predictive_eq17};
use crate::delay::sgn;
use crate::error::{check_bounds, check_non_negative, check_positive, invalid, ControlError};
use crate::limits::{ParamLimiter, ParamMode};
use crate::model::{ModelRegression, WindowedModelConfig, WindowedModelEstimator};
use crate::predictor::{PolyPredictor, PredictorConfig};
use crate::spring::{
    RlsConfig, RlsSpringEstimator, SpringEstimate, WindowedSpringConfig, WindowedSpringEstimator,
};

/// One sensor sample of one winch.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensorSample {
    /// `θw`: drum angle, rad.
    pub theta_w: f64,
    /// `θs`: motor shaft angle, rad.
    pub theta_s: f64,
    /// `f`: measured cable force, N.
    pub f: f64,
    /// Acquisition flagged the sample as good.
    pub valid: bool,
}

impl SensorSample {
    /// `valid` and every field finite.
    pub fn is_usable(&self) -> bool {
        self.valid && self.theta_w.is_finite() && self.theta_s.is_finite() && self.f.is_finite()
    }
}

/// Which feedforward controller computes `θc`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// Eq. (7): measured `θw`.
    Eq7,
    /// Eq. (17): predicted `θw`.
    Eq17,
    /// Eq. (21): predicted `θw` and the model correction (the paper's recommendation).
    #[default]
    Eq21,
}

/// Online spring estimation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SpringEstimation {
    /// No dedicated spring estimator (a Joint model estimate, if configured,
    /// supplies the spring instead).
    Off,
    /// Windowed least squares (IV-C1).
    Windowed(WindowedSpringConfig),
    /// Recursive least squares (footnote 3), started at the offline values.
    Rls(RlsConfig),
}

/// How `τ_pred` is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DelayMode {
    /// A constant prediction horizon (e.g. from (18)/(19) offline), s.
    Fixed {
        /// `τ_pred`, s (finite, ≥ 0).
        tau_pred: f64,
    },
    /// The adaptive procedure of IV-A2, eq. (20).
    Adaptive(AdaptiveDelayConfig),
}

/// Offline-identified parameters (mode 3 of IV-D c, and the start values).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OfflineParams {
    /// `k_θ,r`, N/rad.
    pub k_theta_r: f64,
    /// `θ0`, rad.
    pub theta_0: f64,
    /// `β_m = [β0 β_sin β_cos β_sgn]`, N.
    pub beta_m: [f64; 4],
}

impl Default for OfflineParams {
    /// `k_θ,r = 8.24 N/rad` (Test 5: `ΔF = Δτ·a·k` with 0.056 N, 5 ms,
    /// 1.36 rad/s), `θ0 = 0`, `β_m` from Table 4 (`[0.002, −0.02, −0.1, −0.03]`).
    fn default() -> Self {
        OfflineParams {
            k_theta_r: 8.24,
            theta_0: 0.0,
            beta_m: [0.002, -0.02, -0.1, -0.03],
        }
    }
}

/// Configuration of an [`Estimator`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EstimatorConfig {
    /// Control cycle time `T_d`, s; every sub-configuration's `dt` must equal it.
    pub dt: f64,
    /// Polynomial predictor (15)-(16).
    pub predictor: PredictorConfig,
    /// `τ_pred`: fixed or adaptive (20).
    pub delay: DelayMode,
    /// (20) uses `f̃ − β_sgn·sgn(θ̇w)` with the applied `β_sgn` (the paper's advice
    /// below (20)). Meant for controllers (7)/(17); with (21) the friction is
    /// already compensated in `f̃`, so leave this off.
    pub adaptive_friction_correction: bool,
    /// Online spring estimation.
    pub spring: SpringEstimation,
    /// Online model estimation (`None`: the offline `β_m` are the target).
    pub model: Option<WindowedModelConfig>,
    /// Offline parameters: start values, Offline-mode values, and the target of
    /// any parameter with no online estimate.
    pub offline: OfflineParams,
    /// Initial parameter mode.
    pub mode: ParamMode,
    /// Rate limit of the applied `k_θ,r`, (N/rad)/s.
    pub k_rate: f64,
    /// Rate limit of the applied `θ0`, rad/s.
    pub theta_0_rate: f64,
    /// Rate limit of each applied `β_m` entry, N/s.
    pub beta_m_rate: f64,
    /// Saturation of the applied `k_θ,r`, N/rad (lower bound > 0).
    pub k_bounds: (f64, f64),
    /// Saturation of the applied `θ0`, rad.
    pub theta_0_bounds: (f64, f64),
    /// Saturation `|β_i| ≤ beta_m_bound` of the applied `β_m`, N.
    pub beta_m_bound: f64,
}

impl Default for EstimatorConfig {
    /// The paper's values where it gives them (`T_d = 5 ms`, `N = 23`, `p = 3`,
    /// `K = 1000`, `t0 = 0.04 s`, `k_τ = 2e-3`, `θ_trunc = 0.05`), adaptive delay,
    /// windowed spring and separate model estimation; rates and bounds are
    /// placeholders to tune per rig.
    fn default() -> Self {
        EstimatorConfig {
            dt: 0.005,
            predictor: PredictorConfig::default(),
            delay: DelayMode::Adaptive(AdaptiveDelayConfig::default()),
            adaptive_friction_correction: false,
            spring: SpringEstimation::Windowed(WindowedSpringConfig::default()),
            model: Some(WindowedModelConfig::default()),
            offline: OfflineParams::default(),
            mode: ParamMode::Adaptive,
            k_rate: 0.1,
            theta_0_rate: 0.01,
            beta_m_rate: 0.05,
            k_bounds: (1.0, 100.0),
            theta_0_bounds: (-10.0, 10.0),
            beta_m_bound: 2.0,
        }
    }
}

/// Re-labels a sub-configuration's parameter name with its field path.
fn scoped(prefix: &'static str, e: ControlError) -> ControlError {
    let ControlError::InvalidParameter {
        name,
        value,
        reason,
    } = e
    else {
        return e;
    };
    let full: &'static str = match (prefix, name) {
        ("predictor", "n") => "predictor.n",
        ("predictor", "p") => "predictor.p",
        ("predictor", "dt") => "predictor.dt",
        ("delay", "k_tau") => "delay.k_tau",
        ("delay", "theta_trunc") => "delay.theta_trunc",
        ("delay", "tau_max") => "delay.tau_max",
        ("delay", "tau_init") => "delay.tau_init",
        ("delay", "lpf_time_constant") => "delay.lpf_time_constant",
        ("delay", "dt") => "delay.dt",
        ("spring", "k") => "spring.k",
        ("spring", "t0") => "spring.t0",
        ("spring", "dt") => "spring.dt",
        ("spring", "min_samples") => "spring.min_samples",
        ("spring", "min_deflection_std") => "spring.min_deflection_std",
        ("spring", "lambda") => "spring.lambda",
        ("spring", "p0") => "spring.p0",
        ("spring", "p_max") => "spring.p_max",
        ("spring", "min_deflection_rate") => "spring.min_deflection_rate",
        ("spring", "k_bounds") => "spring.k_bounds",
        ("spring", "theta_0_bounds") => "spring.theta_0_bounds",
        ("model", "k") => "model.k",
        ("model", "t0") => "model.t0",
        ("model", "dt") => "model.dt",
        ("model", "min_samples") => "model.min_samples",
        ("model", "min_speed_fraction") => "model.min_speed_fraction",
        _ => name,
    };
    ControlError::InvalidParameter {
        name: full,
        value,
        reason,
    }
}

fn same_dt(name: &'static str, sub: f64, dt: f64) -> Result<(), ControlError> {
    if (sub - dt).abs() <= 1e-9 * dt {
        Ok(())
    } else {
        Err(invalid(name, sub, "must equal the estimator's dt"))
    }
}

impl EstimatorConfig {
    /// Checks every field; the error names the field path (e.g. `predictor.n`,
    /// `spring.t0`, `offline.k_theta_r`).
    pub fn validate(&self) -> Result<(), ControlError> {
        check_positive("dt", self.dt)?;
        self.predictor
            .validate()
            .map_err(|e| scoped("predictor", e))?;
        same_dt("predictor.dt", self.predictor.dt, self.dt)?;
        match self.delay {
            DelayMode::Fixed { tau_pred } => check_non_negative("delay.tau_pred", tau_pred)?,
            DelayMode::Adaptive(c) => {
                c.validate().map_err(|e| scoped("delay", e))?;
                same_dt("delay.dt", c.dt, self.dt)?;
            }
        }
        match self.spring {
            SpringEstimation::Off => {}
            SpringEstimation::Windowed(c) => {
                c.validate().map_err(|e| scoped("spring", e))?;
                same_dt("spring.dt", c.dt, self.dt)?;
            }
            SpringEstimation::Rls(c) => {
                c.validate().map_err(|e| scoped("spring", e))?;
                same_dt("spring.dt", c.dt, self.dt)?;
            }
        }
        if let Some(c) = self.model {
            c.validate().map_err(|e| scoped("model", e))?;
            same_dt("model.dt", c.dt, self.dt)?;
        }
        check_non_negative("k_rate", self.k_rate)?;
        check_non_negative("theta_0_rate", self.theta_0_rate)?;
        check_non_negative("beta_m_rate", self.beta_m_rate)?;
        check_bounds("k_bounds", self.k_bounds)?;
        if self.k_bounds.0 <= 0.0 {
            return Err(invalid(
                "k_bounds",
                self.k_bounds.0,
                "lower bound must be > 0",
            ));
        }
        check_bounds("theta_0_bounds", self.theta_0_bounds)?;
        check_non_negative("beta_m_bound", self.beta_m_bound)?;
        let o = &self.offline;
        check_positive("offline.k_theta_r", o.k_theta_r)?;
        if !(self.k_bounds.0..=self.k_bounds.1).contains(&o.k_theta_r) {
            return Err(invalid(
                "offline.k_theta_r",
                o.k_theta_r,
                "must lie within k_bounds",
            ));
        }
        if !(o.theta_0.is_finite()
            && (self.theta_0_bounds.0..=self.theta_0_bounds.1).contains(&o.theta_0))
        {
            return Err(invalid(
                "offline.theta_0",
                o.theta_0,
                "must be finite and within theta_0_bounds",
            ));
        }
        for &b in &o.beta_m {
            if !(b.is_finite() && b.abs() <= self.beta_m_bound) {
                return Err(invalid(
                    "offline.beta_m",
                    b,
                    "must be finite with |beta| <= beta_m_bound",
                ));
            }
        }
        Ok(())
    }
}

/// What the estimator publishes each cycle (plain `Copy` data for IPC).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// `θ̂w(t + τ_pred)`, rad.
    pub theta_w_pred: f64,
    /// `θ̂̇w(t + τ_pred)`, rad/s.
    pub theta_w_dot_pred: f64,
    /// `θ̂̈w(t + τ_pred)`, rad/s².
    pub theta_w_ddot_pred: f64,
    /// `θ̂̇w(t)` (the predictor's derivative at `τ = 0`), rad/s.
    pub theta_w_dot: f64,
    /// `τ_pred`, s.
    pub tau_pred: f64,
    /// Applied `k_θ,r` (after mode, rate limit, saturation), N/rad.
    pub k_theta_r: f64,
    /// Applied `θ0`, rad.
    pub theta_0: f64,
    /// Applied `β_m`, N.
    pub beta_m: [f64; 4],
    /// Latest online estimate of `k_θ,r` (offline value until one exists).
    pub monitored_k_theta_r: f64,
    /// Latest online estimate of `θ0`.
    pub monitored_theta_0: f64,
    /// Latest online estimate of `β_m`.
    pub monitored_beta_m: [f64; 4],
    /// The predictor has seen `N` samples.
    pub warm: bool,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
enum DelayState {
    Fixed(f64),
    Adaptive(AdaptiveDelay),
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
enum SpringState {
    Off,
    Windowed(WindowedSpringEstimator),
    Rls(RlsSpringEstimator),
}

/// The estimator of one winch: polynomial predictor, `τ_pred`, spring and model
/// estimators, parameter mode, rate limiters and saturation. All state is
/// allocated in [`Estimator::new`]; [`Estimator::step`] does not allocate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Estimator {
    cfg: EstimatorConfig,
    predictor: PolyPredictor,
    delay: DelayState,
    spring: SpringState,
    model: Option<WindowedModelEstimator>,
    spring_limiter: ParamLimiter<2>,
    model_limiter: ParamLimiter<4>,
    mode: ParamMode,
    monitored_spring: SpringEstimate,
    monitored_beta_m: [f64; 4],
    last: Estimate,
    /// Whether the adaptive law (20) integrates (Test 7 starts it after 50 s).
    adapting: bool,
}

impl Estimator {
    /// Validates `cfg` and builds every component.
    pub fn new(cfg: EstimatorConfig) -> Result<Self, ControlError> {
        cfg.validate()?;
        let predictor = PolyPredictor::new(cfg.predictor).map_err(|e| scoped("predictor", e))?;
        let delay = match cfg.delay {
            DelayMode::Fixed { tau_pred } => DelayState::Fixed(tau_pred),
            DelayMode::Adaptive(c) => {
                DelayState::Adaptive(AdaptiveDelay::new(c).map_err(|e| scoped("delay", e))?)
            }
        };
        let o = cfg.offline;
        let initial_spring = SpringEstimate {
            k_theta_r: o.k_theta_r,
            theta_0: o.theta_0,
        };
        let spring = match cfg.spring {
            SpringEstimation::Off => SpringState::Off,
            SpringEstimation::Windowed(c) => SpringState::Windowed(
                WindowedSpringEstimator::new(c).map_err(|e| scoped("spring", e))?,
            ),
            SpringEstimation::Rls(c) => SpringState::Rls(
                RlsSpringEstimator::new(c, initial_spring).map_err(|e| scoped("spring", e))?,
            ),
        };
        let model = match cfg.model {
            None => None,
            Some(c) => Some(WindowedModelEstimator::new(c).map_err(|e| scoped("model", e))?),
        };
        let spring_limiter = ParamLimiter::new(
            [cfg.k_rate, cfg.theta_0_rate],
            [cfg.k_bounds.0, cfg.theta_0_bounds.0],
            [cfg.k_bounds.1, cfg.theta_0_bounds.1],
            [o.k_theta_r, o.theta_0],
        )?;
        let b = cfg.beta_m_bound;
        let model_limiter = ParamLimiter::new([cfg.beta_m_rate; 4], [-b; 4], [b; 4], o.beta_m)?;
        let tau0 = match &delay {
            DelayState::Fixed(t) => *t,
            DelayState::Adaptive(a) => a.tau_pred(),
        };
        let last = Estimate {
            theta_w_pred: 0.0,
            theta_w_dot_pred: 0.0,
            theta_w_ddot_pred: 0.0,
            theta_w_dot: 0.0,
            tau_pred: tau0,
            k_theta_r: o.k_theta_r,
            theta_0: o.theta_0,
            beta_m: o.beta_m,
            monitored_k_theta_r: o.k_theta_r,
            monitored_theta_0: o.theta_0,
            monitored_beta_m: o.beta_m,
            warm: false,
        };
        Ok(Estimator {
            mode: cfg.mode,
            cfg,
            predictor,
            delay,
            spring,
            model,
            spring_limiter,
            model_limiter,
            monitored_spring: initial_spring,
            monitored_beta_m: o.beta_m,
            last,
            adapting: true,
        })
    }

    /// One cycle: push `θw`, update `τ_pred` from `f̃ = f − f_c` (once the
    /// predictor is warm), update the spring/model estimates on the sensor
    /// sample, apply the mode + rate limits + saturation, predict at `τ_pred`.
    ///
    /// `f_c` is the command the measured `f` should be tracking. An invalid or
    /// non-finite sample (or non-finite `f_c`) holds everything and returns the
    /// last estimate (the predictor is not pushed): no error, no NaN.
    pub fn step(&mut self, s: &SensorSample, f_c: f64) -> Estimate {
        if !(s.is_usable() && f_c.is_finite()) {
            return self.last;
        }
        let dt = self.cfg.dt;
        self.predictor.push(s.theta_w);
        let warm = self.predictor.is_warm();
        let theta_w_dot = self.predictor.predict(0.0).theta_dot;

        // τ_pred, eq. (20).
        let tau_pred = match &mut self.delay {
            DelayState::Fixed(t) => *t,
            DelayState::Adaptive(a) => {
                if warm && self.adapting {
                    let mut f_tilde = s.f - f_c;
                    if self.cfg.adaptive_friction_correction {
                        f_tilde -= self.model_limiter.value()[3] * sgn(theta_w_dot);
                    }
                    a.update(f_tilde, theta_w_dot)
                } else {
                    a.tau_pred()
                }
            }
        };

        // Spring (IV-C1 / footnote 3).
        let have_spring_estimator = !matches!(self.spring, SpringState::Off);
        let new_spring = match &mut self.spring {
            SpringState::Off => None,
            SpringState::Windowed(e) => e.update(s.theta_w, s.theta_s, s.f),
            SpringState::Rls(e) => e.update(s.theta_w, s.theta_s, s.f),
        };
        if let Some(e) = new_spring {
            self.monitored_spring = e;
        }

        // Model (IV-C2 / IV-D c), residual against the applied spring.
        let applied = self.spring_limiter.value();
        if let Some(m) = &mut self.model {
            let spring = SpringEstimate {
                k_theta_r: applied[0],
                theta_0: applied[1],
            };
            if let Some(e) = m.update(s.theta_w, theta_w_dot, s.theta_s, s.f, spring) {
                self.monitored_beta_m = e.beta_m;
                if let (Some(js), false) = (e.spring, have_spring_estimator) {
                    self.monitored_spring = js;
                }
            }
        }

        // Mode, rate limits, saturation (IV-D b, c).
        let (k_theta_r, theta_0, beta_m) = match self.mode {
            ParamMode::Adaptive => {
                let sp = self.spring_limiter.apply(
                    [
                        self.monitored_spring.k_theta_r,
                        self.monitored_spring.theta_0,
                    ],
                    dt,
                );
                let bm = self.model_limiter.apply(self.monitored_beta_m, dt);
                (sp[0], sp[1], bm)
            }
            ParamMode::Frozen => {
                let sp = self.spring_limiter.value();
                (sp[0], sp[1], self.model_limiter.value())
            }
            ParamMode::Offline => {
                let o = self.cfg.offline;
                let sp = self.spring_limiter.apply([o.k_theta_r, o.theta_0], dt);
                let bm = self.model_limiter.apply(o.beta_m, dt);
                (sp[0], sp[1], bm)
            }
        };

        let pred = self.predictor.predict(tau_pred);
        let est = Estimate {
            theta_w_pred: pred.theta,
            theta_w_dot_pred: pred.theta_dot,
            theta_w_ddot_pred: pred.theta_ddot,
            theta_w_dot,
            tau_pred,
            k_theta_r,
            theta_0,
            beta_m,
            monitored_k_theta_r: self.monitored_spring.k_theta_r,
            monitored_theta_0: self.monitored_spring.theta_0,
            monitored_beta_m: self.monitored_beta_m,
            warm,
        };
        let finite = [
            est.theta_w_pred,
            est.theta_w_dot_pred,
            est.theta_w_ddot_pred,
            est.theta_w_dot,
        ]
        .iter()
        .all(|v| v.is_finite());
        if finite {
            self.last = est;
        }
        self.last
    }

    /// Switches the parameter mode (takes effect at the next step).
    pub fn set_mode(&mut self, mode: ParamMode) {
        self.mode = mode;
    }

    /// Switches the adaptive delay law (20) on or off; while off, `τ_pred` holds.
    /// Without [`DelayMode::Adaptive`] this does nothing.
    pub fn set_adaptation(&mut self, on: bool) {
        self.adapting = on;
    }

    /// The current parameter mode.
    pub fn mode(&self) -> ParamMode {
        self.mode
    }

    /// The last estimate returned by [`step`](Self::step) (the offline values and
    /// zeros before the first usable sample).
    pub fn last(&self) -> Estimate {
        self.last
    }

    /// The configuration.
    pub fn config(&self) -> &EstimatorConfig {
        &self.cfg
    }

    /// The model regression in use, if any.
    pub fn model_regression(&self) -> Option<ModelRegression> {
        self.cfg.model.map(|m| m.regression)
    }
}

/// Configuration of a [`Controller`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ControllerConfig {
    /// Which controller.
    pub kind: ControllerKind,
    /// `μ`: width of `sat(θ̂̇w/μ)` in (21), rad/s (finite, > 0; e.g. 0.05).
    pub mu: f64,
}

impl Default for ControllerConfig {
    /// (21) with `μ = 0.05 rad/s`.
    fn default() -> Self {
        ControllerConfig {
            kind: ControllerKind::Eq21,
            mu: 0.05,
        }
    }
}

/// The shaft-angle controller of one winch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Controller {
    cfg: ControllerConfig,
    last_theta_c: Option<f64>,
}

impl Controller {
    /// Validates `mu`.
    pub fn new(cfg: ControllerConfig) -> Result<Self, ControlError> {
        check_positive("mu", cfg.mu)?;
        Ok(Controller {
            cfg,
            last_theta_c: None,
        })
    }

    /// `θc` by (7) (measured `θw`), (17) or (21) (predicted `θw`, `θ̇w` from the
    /// estimate; while the estimate is not `warm` the measured `θw` is used
    /// instead, i.e. (7)), with the estimate's `k_θ,r`, `θ0`, `β_m`.
    ///
    /// An invalid sample, a non-finite `f_c` or an unusable estimate holds the
    /// last `θc`; with nothing to hold yet it returns
    /// [`ControlError::NonFinite`] naming the input. Never returns NaN.
    pub fn step(
        &mut self,
        s: &SensorSample,
        f_c: f64,
        est: &Estimate,
    ) -> Result<f64, ControlError> {
        match self.compute(s, f_c, est) {
            Ok(theta_c) => {
                self.last_theta_c = Some(theta_c);
                Ok(theta_c)
            }
            Err(name) => self.last_theta_c.ok_or(ControlError::NonFinite { name }),
        }
    }

    fn compute(&self, s: &SensorSample, f_c: f64, est: &Estimate) -> Result<f64, &'static str> {
        if !s.is_usable() {
            return Err("sample");
        }
        if !f_c.is_finite() {
            return Err("f_c");
        }
        let k = est.k_theta_r;
        if !(k.is_finite() && k > 0.0 && est.theta_0.is_finite()) {
            return Err("estimate");
        }
        let predicted =
            est.warm && est.theta_w_pred.is_finite() && est.theta_w_dot_pred.is_finite();
        let theta_c = match (self.cfg.kind, predicted) {
            (ControllerKind::Eq7, _) | (_, false) => {
                feedforward_eq7(s.theta_w, f_c, k, est.theta_0)
            }
            (ControllerKind::Eq17, true) => predictive_eq17(est.theta_w_pred, f_c, k, est.theta_0),
            (ControllerKind::Eq21, true) => model_correcting_eq21(
                est.theta_w_pred,
                est.theta_w_dot_pred,
                f_c,
                k,
                est.theta_0,
                &est.beta_m,
                self.cfg.mu,
            ),
        };
        if theta_c.is_finite() {
            Ok(theta_c)
        } else {
            Err("estimate")
        }
    }

    /// Switches the controller (takes effect at the next step).
    pub fn set_kind(&mut self, kind: ControllerKind) {
        self.cfg.kind = kind;
    }

    /// The controller in use.
    pub fn kind(&self) -> ControllerKind {
        self.cfg.kind
    }

    /// Seeds the held command (e.g. a restarted controller re-seeding from the
    /// measured shaft angle so the first invalid cycle holds there). Non-finite
    /// values are ignored.
    pub fn seed(&mut self, theta_c: f64) {
        if theta_c.is_finite() {
            self.last_theta_c = Some(theta_c);
        }
    }

    /// The last `θc` returned, if any.
    pub fn last_theta_c(&self) -> Option<f64> {
        self.last_theta_c
    }
}
