//! Adaptive delay prediction, paper section IV-A2, eq. (20) and steps 2-3.

use dsp::FirstOrderLowpass;
use serde::{Deserialize, Serialize};

use crate::error::{check_non_negative, check_positive, invalid, ControlError};

/// Parameters of the adaptive delay procedure.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AdaptiveDelayConfig {
    /// `k_τ`: integral gain, s/(N·s) (paper: 2·10⁻³, Test 8: 2·10⁻²).
    pub k_tau: f64,
    /// `θ_trunc`: speed below which `sgn*` is 0, rad/s (paper: 0.05).
    pub theta_trunc: f64,
    /// `τ_max`: upper saturation of `τ_pred,0`, s (0.05: the expected upper limit).
    pub tau_max: f64,
    /// Initial `τ_pred,0` and `τ_pred`, s, in `[0, τ_max]`.
    pub tau_init: f64,
    /// Time constant of the smoothing low-pass (step 3), s; 0 disables it.
    pub lpf_time_constant: f64,
    /// Update interval (the control cycle `T_d`), s.
    pub dt: f64,
}

impl Default for AdaptiveDelayConfig {
    /// `k_τ = 2e-3`, `θ_trunc = 0.05 rad/s` (paper), `τ_max = 50 ms`,
    /// `τ_init = 0`, LPF 1 s, `T_d = 5 ms`.
    fn default() -> Self {
        AdaptiveDelayConfig {
            k_tau: 2e-3,
            theta_trunc: 0.05,
            tau_max: 0.05,
            tau_init: 0.0,
            lpf_time_constant: 1.0,
            dt: 0.005,
        }
    }
}

impl AdaptiveDelayConfig {
    /// Checks every field (names as in the struct).
    pub fn validate(&self) -> Result<(), ControlError> {
        check_non_negative("k_tau", self.k_tau)?;
        check_non_negative("theta_trunc", self.theta_trunc)?;
        check_positive("tau_max", self.tau_max)?;
        if !(self.tau_init.is_finite() && (0.0..=self.tau_max).contains(&self.tau_init)) {
            return Err(invalid(
                "tau_init",
                self.tau_init,
                "must lie in [0, tau_max]",
            ));
        }
        check_non_negative("lpf_time_constant", self.lpf_time_constant)?;
        check_positive("dt", self.dt)
    }
}

/// Truncated sign of (20): `sgn*(x) = 0` for `|x| < trunc`, else `±1` (0 for NaN).
#[inline]
pub fn sgn_star(x: f64, trunc: f64) -> f64 {
    if x.abs() < trunc || x.is_nan() {
        0.0
    } else if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Paper eq. (20) + steps 2-3: `τ̇_pred,0 = −k_τ f̃ sgn*(θ̇w)` integrated by forward
/// Euler over `dt`, saturated to `[0, τ_max]`, then `τ_pred = LPF(τ_pred,0)`.
///
/// With `f̃ = f − f_c ≈ −k_θ,r (τ_ws − τ_pred) θ̇w` (Remark 1), `τ_pred,0` rises
/// while the prediction is too short and settles at `τ_ws`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AdaptiveDelay {
    cfg: AdaptiveDelayConfig,
    tau_pred_0: f64,
    lpf: FirstOrderLowpass,
}

impl AdaptiveDelay {
    /// Validates `cfg` and starts at `τ_init`.
    pub fn new(cfg: AdaptiveDelayConfig) -> Result<Self, ControlError> {
        cfg.validate()?;
        let mut lpf = FirstOrderLowpass::new(cfg.lpf_time_constant, cfg.dt)?;
        lpf.reset_to(cfg.tau_init);
        Ok(AdaptiveDelay {
            cfg,
            tau_pred_0: cfg.tau_init,
            lpf,
        })
    }

    /// Paper eq. (20), one cycle. Returns the new `τ_pred`. Non-finite inputs
    /// leave the state unchanged (the current `τ_pred` is returned).
    #[inline]
    pub fn update(&mut self, f_tilde: f64, theta_w_dot: f64) -> f64 {
        if !(f_tilde.is_finite() && theta_w_dot.is_finite()) {
            return self.tau_pred();
        }
        let rate = -self.cfg.k_tau * f_tilde * sgn_star(theta_w_dot, self.cfg.theta_trunc);
        self.tau_pred_0 = (self.tau_pred_0 + rate * self.cfg.dt).clamp(0.0, self.cfg.tau_max);
        self.lpf.process(self.tau_pred_0)
    }

    /// `τ_pred` (after the low-pass), s.
    pub fn tau_pred(&self) -> f64 {
        self.lpf.value()
    }

    /// `τ_pred,0` (the saturated integrator, before the low-pass), s.
    pub fn tau_pred_0(&self) -> f64 {
        self.tau_pred_0
    }

    /// The configuration.
    pub fn config(&self) -> &AdaptiveDelayConfig {
        &self.cfg
    }
}
