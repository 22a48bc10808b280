//! The numbers of `paper.json`: one struct per test, in SI units unless a field name
//! says `_ms`.

use serde::{Deserialize, Serialize};

/// Test 1: online spring estimation, harmonic force, fixed end effector, (7).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Test1 {
    /// Time of the spring change [s].
    pub change_at_s: f64,
    /// True and estimated stiffness before the change [N/rad].
    pub k_true_before: f64,
    /// Estimated stiffness just before the change [N/rad].
    pub k_est_before: f64,
    /// True stiffness at the end [N/rad].
    pub k_true_after: f64,
    /// Estimated stiffness at the end [N/rad].
    pub k_est_after: f64,
    /// True offset at the end [rad].
    pub theta_0_true_after: f64,
    /// Estimated offset at the end [rad].
    pub theta_0_est_after: f64,
    /// MAE_f* before the change [N].
    pub mae_before_n: f64,
    /// MAE_f* in the window after the change while the estimate moves [N].
    pub mae_transition_n: f64,
    /// MAE_f* at the end [N].
    pub mae_after_n: f64,
    /// Residual RMS of a linear deflection-to-force fit on the sample interval [N].
    pub residual_rms_linear_n: f64,
    /// Residual RMS of a second-order fit on the same interval [N].
    pub residual_rms_quadratic_n: f64,
}

/// Test 2: online spring estimation, sweeping force, fixed end effector, (7).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Test2 {
    /// Target force period of each analysed period [s].
    pub period_s: Vec<f64>,
    /// Amplitude of f̃ at that period [N].
    pub error_amplitude_n: Vec<f64>,
    /// Phase-lag error expected from τ_fs: 2π·A·τ_fs/T_c [N].
    pub expected_lag_error_n: Vec<f64>,
    /// Standard deviation of the applied k̂ over the run [N/rad].
    pub k_est_std: f64,
    /// MAE_f* over the run [N].
    pub mae_n: f64,
}

/// Test 3: f2(θw) and c_s,r at low speed, (7).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Test3 {
    /// Target forces of the runs [N].
    pub forces_n: Vec<f64>,
    /// β_m = [β0 β_sin β_cos β_sgn] fitted on each run [N].
    pub beta_m_by_force: Vec<[f64; 4]>,
    /// β_m fitted on all runs together [N].
    pub beta_m: [f64; 4],
    /// The simulator's [0, b_sin, b_cos, −c_s].
    pub beta_m_truth: [f64; 4],
    /// c_s,r = −β_sgn [N].
    pub c_s_r: f64,
}

/// Test 4: delays against the control cycle time.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Test4 {
    /// Cycle times [ms].
    pub td_ms: Vec<f64>,
    /// τ̂_wc by (18) [ms].
    pub tau_wc_ms: Vec<f64>,
    /// 1.5·T_d [ms].
    pub tau_wc_expected_ms: Vec<f64>,
    /// τ̂_ws by (18) [ms].
    pub tau_ws_ms: Vec<f64>,
    /// τ̂_cs by (18) [ms].
    pub tau_cs_ms: Vec<f64>,
    /// MAE_f* for each cycle time [N].
    pub mae_n: Vec<f64>,
}

/// Test 5: the effect of +5 ms of delay every 10th period.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Test5 {
    /// Artificial delay of each segment [ms].
    pub added_delay_ms: Vec<f64>,
    /// Amplitude of f̃ at the trajectory frequency, per segment [N].
    pub force_amplitude_n: Vec<f64>,
    /// Drum speed amplitude a per segment [rad/s].
    pub velocity_amplitude_rad_s: Vec<f64>,
    /// τ̂_ws (18) per segment [ms].
    pub tau_ws_ms: Vec<f64>,
    /// τ̂_wc (18) per segment [ms].
    pub tau_wc_ms: Vec<f64>,
    /// τ̂_cs (18) per segment [ms].
    pub tau_cs_ms: Vec<f64>,
    /// Measured increase of the force amplitude per +5 ms (mean step) [N].
    pub delta_force_amplitude_n: f64,
    /// Δτ·a·k_θ,r from the run's own a and k [N].
    pub expected_delta_force_amplitude_n: f64,
    /// Mean step of τ̂_ws [ms].
    pub delta_tau_ws_ms: f64,
    /// Mean step of τ̂_wc [ms].
    pub delta_tau_wc_ms: f64,
    /// Mean step of τ̂_cs [ms].
    pub delta_tau_cs_ms: f64,
}

/// Table 3: identified delays (T_d = 5 ms).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Table3 {
    /// τ̂_ws by (18) [ms].
    pub tau_ws_ms_eq18: f64,
    /// τ̃_ws by (19), corrected with c_s,r from Test 3 [ms].
    pub tau_ws_ms_eq19: f64,
    /// τ̂_wc [ms].
    pub tau_wc_ms: f64,
    /// τ̂_cs [ms].
    pub tau_cs_ms: f64,
    /// The simulator's values of the same four [ms].
    pub truth_ms: [f64; 4],
}

/// Table 4: the model fitted on Test 6, y = f̃, X = [1 sin cos sgn θ̇w θ̈w].
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Table4 {
    /// β_0 [N].
    pub beta_0: f64,
    /// β_sin [N].
    pub beta_sin: f64,
    /// β_cos [N].
    pub beta_cos: f64,
    /// β_sgn [N].
    pub beta_sgn: f64,
    /// β_θ̇w [N·s/rad].
    pub beta_dtheta: f64,
    /// β_θ̈w [N·s²/rad].
    pub beta_ddtheta: f64,
}

/// Test 6: model identification and predictor performance.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Test6 {
    /// T_2 of each step [s].
    pub period_s: Vec<f64>,
    /// MAE_f* per step [N].
    pub mae_n: Vec<f64>,
    /// MAE_f* per step of what the Table 4 model leaves [N].
    pub mae_after_model_n: Vec<f64>,
    /// τ̂_ws (18) per step [ms].
    pub tau_ws_ms: Vec<f64>,
    /// τ̃_ws (19) per step [ms].
    pub tau_ws_eq19_ms: Vec<f64>,
    /// Prediction horizon of the monitored predictor [ms].
    pub prediction_horizon_ms: f64,
    /// RMS error of θ̂w(t+τ) at T_2 = 1 s [rad].
    pub prediction_rms_rad: f64,
    /// RMS of the same motion over the horizon, θw(t+τ) − θw(t), for scale [rad].
    pub motion_over_horizon_rms_rad: f64,
    /// RMS errors of the predicted speed and acceleration at T_2 = 1 s against the
    /// smoothed benchmark [rad/s, rad/s²].
    pub velocity_rms_error: f64,
    /// See `velocity_rms_error`.
    pub acceleration_rms_error: f64,
}

/// Tests 7 and 8: adaptive delay.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Test7 {
    /// τ_pred at the end [ms].
    pub tau_pred_final_ms: f64,
    /// The delay τ_pred should find: θw→θs signal delay plus c_w,r/k [ms].
    pub tau_ws_true_ms: f64,
    /// The signal delay alone [ms].
    pub tau_ws_signal_ms: f64,
    /// MAE_f* in the first and the last 10 periods [N].
    pub mae_first_n: f64,
    /// See `mae_first_n`.
    pub mae_last_n: f64,
    /// τ̃_ws (19) in the last 10 periods: should be near zero once compensated [ms].
    pub tau_ws_eq19_final_ms: f64,
}

/// Test 8: adaptive delay with +5 ms every 80 s.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Test8 {
    /// τ_pred at the end of each segment [ms].
    pub tau_pred_ms: Vec<f64>,
    /// The delay to find in each segment [ms].
    pub tau_true_ms: Vec<f64>,
}

/// Test 9: controllers switched during one run.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Test9 {
    /// MAE_f* under (7), (17), (21) [N].
    pub mae_n: [f64; 3],
}

/// MAE_f* by controller on the sweeping trajectory (Tests 6, 10, 11).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MaeByController {
    /// Whole sweep under (7) [N].
    pub eq7: f64,
    /// Whole sweep under (17) [N].
    pub eq17: f64,
    /// Whole sweep under (21) [N].
    pub eq21: f64,
    /// T_2 of each step [s].
    pub period_s: Vec<f64>,
    /// Per step under (7) [N].
    pub eq7_by_period: Vec<f64>,
    /// Per step under (17) [N].
    pub eq17_by_period: Vec<f64>,
    /// Per step under (21) [N].
    pub eq21_by_period: Vec<f64>,
}

/// Test 12: moving end effector and variable target force, (21).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Test12 {
    /// max |f' − f_c| with f' filtered at 10 Hz, after the first 10 s [N].
    pub max_abs_error_n: f64,
    /// max |f' − f_c| where the target force period T_c has been ≥ 2 s for a second [N].
    pub max_abs_error_slow_force_n: f64,
    /// MAE_f* [N].
    pub mae_n: f64,
    /// 99th percentile of |f' − f_c| [N].
    pub p99_abs_error_n: f64,
}

/// Everything `paper.json` holds.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PaperNumbers {
    /// Short runs were used.
    pub quick: bool,
    /// Seed.
    pub seed: u64,
    /// Test 1.
    pub test1: Test1,
    /// Test 2.
    pub test2: Test2,
    /// Test 3.
    pub test3: Test3,
    /// Test 4.
    pub test4: Test4,
    /// Test 5.
    pub test5: Test5,
    /// Table 3.
    pub table3: Table3,
    /// Table 4.
    pub table4: Table4,
    /// The simulator's values of the Table 4 terms.
    pub table4_truth: Table4,
    /// Table 4 fitted on the same sweep of a plant without spring creep.
    pub table4_no_creep: Table4,
    /// Test 6.
    pub test6: Test6,
    /// Test 7.
    pub test7: Test7,
    /// Test 8.
    pub test8: Test8,
    /// Test 9.
    pub test9: Test9,
    /// Tests 6, 10, 11.
    pub mae_by_controller: MaeByController,
    /// Test 12.
    pub test12: Test12,
    /// Wall time of the whole reproduction [s] (filled in by the caller, which owns
    /// the clock).
    pub runtime_s: f64,
}
