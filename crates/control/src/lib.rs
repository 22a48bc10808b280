//! Force tracking with position-controlled winches and a clockspring: the
//! estimation and control method of the paper (IEEE Access 2021), one function
//! per equation.
//!
//! * [`weighted_least_squares`] (14), [`NormalEquations`] (online LS)
//! * [`PolyPredictor`] (15)-(16), footnote 2
//! * [`delay_eq18`], [`delay_eq19`] (18)-(19)
//! * [`AdaptiveDelay`] (20)
//! * [`WindowedSpringEstimator`], [`RlsSpringEstimator`] (IV-C1, footnote 3)
//! * [`WindowedModelEstimator`], [`fit_columns`] (IV-C2, IV-D c)
//! * [`ParamLimiter`], [`ParamMode`] (IV-D b, c)
//! * [`feedforward_eq7`], [`predictive_eq17`], [`model_correcting_eq21`]
//! * [`mae_f_star`] (6)
//! * [`Estimator`], [`Controller`]: the per-cycle loop of one winch.
//! * [`Watchdog`], [`ForceFallback`]: what a winch does when part of its loop is gone.
//!
//! Pure library: no I/O, no clock; the per-cycle functions (`step`, `update`,
//! `push`, `predict`) neither allocate nor lock. Invalid parameters give a
//! [`ControlError`] naming the parameter; nothing panics on bad input.
//! Spring deflection `θ̃ = θs − θw − θ0`; the force model the controllers invert
//! is `f = k_θ,r θ̃ + x_m β_m`.

#![warn(missing_docs)]
// `!(x > 0.0)` is deliberate throughout: unlike `x <= 0.0` it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod adaptive;
pub mod controller;
pub mod cycle;
pub mod delay;
pub mod error;
pub mod failsafe;
pub mod limits;
pub mod metrics;
pub mod model;
pub mod predictor;
pub mod spring;
pub mod wls;

pub use adaptive::{sgn_star, AdaptiveDelay, AdaptiveDelayConfig};
pub use controller::{feedforward_eq7, model_correcting_eq21, model_term, predictive_eq17, sat};
pub use cycle::{
    Controller, ControllerConfig, ControllerKind, DelayMode, Estimate, Estimator, EstimatorConfig,
    OfflineParams, SensorSample, SpringEstimation,
};
pub use delay::{delay_eq18, delay_eq19, sgn};
pub use error::ControlError;
pub use failsafe::{DriveMode, ForceFallback, SafetyConfig, Watchdog};
pub use limits::{ParamLimiter, ParamMode, RateLimiter};
pub use metrics::mae_f_star;
pub use model::{
    fit_columns, ModelEstimate, ModelRegression, WindowedModelConfig, WindowedModelEstimator,
};
pub use predictor::{PolyPredictor, Prediction, PredictorConfig};
pub use spring::{
    RlsConfig, RlsSpringEstimator, SpringEstimate, WindowedSpringConfig, WindowedSpringEstimator,
};
pub use wls::{weighted_least_squares, wls_operator, NormalEquations};
