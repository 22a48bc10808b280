//! The paper's Tests 1-12 (Table 1) on the simulator: scenarios, the analysis the
//! paper does on each, its figures 12-24 and tables 3-4 as ours, and the checks of
//! what the reproduction must show.

mod numbers;
mod report;
mod tests;

pub use numbers::*;
pub use report::{Check, FigureEntry, PaperResults};
pub use tests::run_all;

use control::{
    ControllerConfig, ControllerKind, DelayMode, EstimatorConfig, OfflineParams, ParamMode,
    PredictorConfig, SpringEstimation, WindowedSpringConfig,
};
use physics::{
    driver_actuator, ActuatorModel, Configuration, EeTrajectory, ForceTrajectory, RigParams,
    SensorParams,
};

use crate::closed_loop::Scenario;

/// How to run the reproduction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PaperOptions {
    /// Short runs (a smoke test of every test and figure; the numbers are not the
    /// paper's claims).
    pub quick: bool,
    /// Seed of every run.
    pub seed: u64,
    /// Worker threads.
    pub threads: usize,
}

impl Default for PaperOptions {
    fn default() -> Self {
        PaperOptions {
            quick: false,
            seed: 1,
            threads: 2,
        }
    }
}

/// Control cycle of the paper, 5 ms.
pub const TD: f64 = 0.005;
/// Physics step rate [Hz]: two steps per DAQ sample.
pub const PHYSICS_RATE: f64 = 2400.0;
/// Width μ of `sat(θ̇w/μ)` in (21) [rad/s]. The paper does not give it.
pub const MU: f64 = 0.1;

/// Motor 2's offset Δ0 for a Table 2 amplitude: enough pretension that Actuator 2's
/// cable stays taut over the whole stroke.
pub fn driver_offset(amplitude: f64) -> f64 {
    let a = driver_actuator().actuator;
    let f_start = 6.0 + 2.5 * amplitude;
    f_start / a.k_theta_r + a.theta_0 - amplitude
}

/// The estimator the lab starts from: nominal spring parameters, no online
/// estimation, τ_pred fixed at `tau_pred`.
pub fn base_estimator(td: f64, tau_pred: f64) -> EstimatorConfig {
    let nominal = ActuatorModel::paper().actuator;
    EstimatorConfig {
        dt: td,
        predictor: PredictorConfig {
            n: 23,
            p: 3,
            dt: td,
        },
        delay: DelayMode::Fixed { tau_pred },
        adaptive_friction_correction: false,
        spring: SpringEstimation::Off,
        model: None,
        offline: OfflineParams {
            k_theta_r: nominal.k_theta_r,
            theta_0: nominal.theta_0,
            beta_m: [0.0; 4],
        },
        mode: ParamMode::Adaptive,
        k_rate: 0.05,
        theta_0_rate: 0.01,
        beta_m_rate: 0.02,
        k_bounds: (4.0, 16.0),
        theta_0_bounds: (-1.0, 2.0),
        beta_m_bound: 1.0,
    }
}

/// The windowed spring estimator of IV-C1 with the paper's K = 1000, t0 = 0.04 s.
pub fn windowed_spring(td: f64) -> SpringEstimation {
    SpringEstimation::Windowed(WindowedSpringConfig {
        dt: td,
        ..WindowedSpringConfig::default()
    })
}

/// A scenario on the paper's rig with the paper's actuator.
pub fn scenario(
    configuration: Configuration,
    ee: EeTrajectory,
    force: ForceTrajectory,
    kind: ControllerKind,
    duration: f64,
    seed: u64,
) -> Scenario {
    Scenario {
        duration,
        seed,
        td: TD,
        physics_rate: PHYSICS_RATE,
        rig: RigParams::paper(configuration),
        actuator: ActuatorModel::paper(),
        driver: driver_actuator(),
        sensors: SensorParams::paper(),
        ee,
        force,
        estimator: base_estimator(TD, 0.0),
        controller: ControllerConfig { kind, mu: MU },
        events: Vec::new(),
        log_every: 1,
    }
}
