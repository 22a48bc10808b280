//! The outer loop, cycle by cycle: measured motion → mooring load `w_ref` → smoothed
//! target → allocated, rate-limited cable tensions `f_c`.
//!
//! The paper assumes `f_c` continuously differentiable. Three things keep it smooth:
//! the target is `w_ref` through a critically damped second-order low pass (two
//! first-order stages of `smoothing_time / 2`), whose output has a continuous
//! derivative; the allocation is one strictly convex QP, Lipschitz continuous in the
//! target and the pose ([`crate::allocation`]); and each `f_c` moves at most
//! `rate_limit · dt` per cycle. The loop starts from the pretension: before the
//! first measurement `f_c = f_pre`, and the filter starts at the wrench the
//! pretension applies at the first measured pose, so cycle 0 has no jump.
//! [`OuterLoop::start_from`] starts it from other tensions instead (a restarted
//! process re-seeding from the measured ones).
//!
//! A missing or stale measurement (`None`), a non-finite one, or a mooring that
//! fails to solve holds the last `f_c` ([`Output::held`], with the reason); the
//! filter resumes from its state when measurements return.

use crate::allocation::{AllocationParams, Allocator, Saturation, MAX_CABLES};
use crate::error::{positive, ConfigError, MooringError};
use crate::mooring::{Mooring, MooringParams};
use physics::{CableGeometry, Motion, Pose};
use serde::{Deserialize, Serialize};
use std::fmt;

/// The outer loop's configuration: `[mooring]` and `[allocation]` of a deployment.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OuterLoopParams {
    /// The numerical substructure.
    pub mooring: MooringParams,
    /// The force allocation.
    pub allocation: AllocationParams,
}

impl OuterLoopParams {
    /// Lab defaults: [`MooringParams::lab`] and [`AllocationParams::lab`].
    pub fn lab() -> Self {
        Self::default()
    }

    /// Checks both sections; errors name the dotted key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.mooring.validate()?;
        self.allocation.validate()
    }
}

/// Why an [`Output`] is not a plain feasible allocation. Its `Display` is the short
/// string for a log line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reason {
    /// The target is outside what the tension box allows; the tensions are the
    /// in-box best effort, holding these winches at a bound.
    Infeasible(Saturation),
    /// No measurement this cycle: `f_c` held.
    NoMotion,
    /// The mooring model failed (non-finite motion, a line that did not converge):
    /// `f_c` held.
    Mooring(MooringError),
    /// The allocation QP hit its iteration bound; the in-box iterate is used.
    NotConverged,
}

impl fmt::Display for Reason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Reason::Infeasible(s) if s.is_empty() => {
                f.write_str("infeasible: w_ref outside the span of the cables")
            }
            Reason::Infeasible(s) => write!(f, "infeasible: {s}"),
            Reason::NoMotion => f.write_str("no motion: f_c held"),
            Reason::Mooring(e) => write!(f, "mooring: {e}: f_c held"),
            Reason::NotConverged => f.write_str("allocation did not converge: best effort"),
        }
    }
}

/// What one cycle of the outer loop produces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Output {
    /// Cycles stepped so far, this one included.
    pub cycle: u64,
    /// Commanded tension per winch `f_c` [N]; entries from `winches` on are 0.
    pub tensions: [f64; MAX_CABLES],
    /// Number of winches.
    pub winches: usize,
    /// The mooring's load at the measured motion (surge [N], sway [N], yaw [N·m]).
    pub w_ref: [f64; 3],
    /// `w_ref` after the low pass: what the allocation aims at.
    pub w_target: [f64; 3],
    /// The wrench the commanded tensions apply at the measured pose, `A·f_c`.
    pub applied: [f64; 3],
    /// `‖S·(applied − w_target)‖` [N] (after the rate limit).
    pub residual_norm: f64,
    /// Whether this cycle's allocation reached the target within `tol` (before
    /// the rate limit). Unchanged while held.
    pub feasible: bool,
    /// Whether the rate limit cut some winch's step this cycle.
    pub rate_limited: bool,
    /// Whether `f_c` was held (no usable measurement).
    pub held: bool,
    /// Why the output is not a plain feasible allocation, if it is not.
    pub reason: Option<Reason>,
    /// Cycles so far whose allocation was infeasible.
    pub infeasible_cycles: u64,
}

impl Output {
    /// The commanded tensions, one per winch.
    pub fn f_c(&self) -> &[f64] {
        &self.tensions[..self.winches]
    }
}

/// The stateful outer loop. Deterministic: the same sequence of inputs gives the
/// same outputs bit for bit. No allocation and no panic in [`OuterLoop::step`].
#[derive(Debug, Clone)]
pub struct OuterLoop {
    mooring: Mooring,
    allocator: Allocator,
    dt: f64,
    /// Gain of each first-order stage, `1 − exp(−dt / (τ/2))`.
    gain: f64,
    max_step: f64,
    stage: [[f64; 3]; 2],
    started: bool,
    out: Output,
}

impl OuterLoop {
    /// Validates the configuration against the cables and the cycle period `dt` [s].
    pub fn new(
        params: &OuterLoopParams,
        cables: &[CableGeometry],
        dt: f64,
    ) -> Result<Self, ConfigError> {
        positive(|| "dt".into(), dt)?;
        let mooring = Mooring::new(&params.mooring)?;
        let allocator = Allocator::new(&params.allocation, cables)?;
        let a = &params.allocation;
        let gain = if a.smoothing_time > 0.0 {
            -(-dt / (0.5 * a.smoothing_time)).exp_m1()
        } else {
            1.0
        };
        let n = cables.len();
        let mut tensions = [0.0; MAX_CABLES];
        tensions[..n].fill(a.f_pre);
        Ok(OuterLoop {
            mooring,
            allocator,
            dt,
            gain,
            max_step: a.rate_limit * dt,
            stage: [[0.0; 3]; 2],
            started: false,
            out: Output {
                cycle: 0,
                tensions,
                winches: n,
                w_ref: [0.0; 3],
                w_target: [0.0; 3],
                applied: [0.0; 3],
                residual_norm: 0.0,
                feasible: true,
                rate_limited: false,
                held: false,
                reason: None,
                infeasible_cycles: 0,
            },
        })
    }

    /// Starts again from `tensions` (one per winch, clamped into the box), as before
    /// the first measurement: the filter restarts at the wrench they apply at the next
    /// measured pose. For a restart that must continue from the tensions the winches
    /// hold now.
    pub fn start_from(&mut self, tensions: &[f64]) -> Result<(), ConfigError> {
        let n = self.allocator.winches();
        if tensions.len() != n || tensions.iter().any(|f| !f.is_finite()) {
            return Err(ConfigError::Shape {
                key: "tensions".into(),
                reason: format!("need {n} finite tensions, got {}", tensions.len()),
            });
        }
        let p = self.allocator.params();
        for (o, f) in self.out.tensions.iter_mut().zip(tensions) {
            *o = f.clamp(p.f_min, p.f_max);
        }
        self.started = false;
        Ok(())
    }

    /// One cycle. `motion` is this cycle's measurement, `None` when it is missing or
    /// stale (the tensions are then held).
    pub fn step(&mut self, motion: Option<Motion>) -> &Output {
        self.out.cycle += 1;
        self.out.rate_limited = false;
        let Some(motion) = motion else {
            return self.hold(Reason::NoMotion);
        };
        let w_ref = match self.mooring.wrench(&motion) {
            Ok(w) => w,
            Err(e) => return self.hold(Reason::Mooring(e)),
        };
        let pose = motion.pose;
        let n = self.out.winches;
        if !self.started {
            let w0 = self.allocator.wrench(&pose, &self.out.tensions[..n]);
            self.stage = [w0, w0];
            self.started = true;
        }
        for j in 0..3 {
            self.stage[0][j] += self.gain * (w_ref[j] - self.stage[0][j]);
            self.stage[1][j] += self.gain * (self.stage[0][j] - self.stage[1][j]);
        }
        let target = self.stage[1];
        // the pose and the target are finite here (the mooring checked the motion)
        let alloc = match self.allocator.allocate(&pose, target) {
            Ok(a) => a,
            Err(_) => return self.hold(Reason::Mooring(MooringError::NonFiniteMotion)),
        };
        let mut limited = false;
        for i in 0..n {
            let prev = self.out.tensions[i];
            let step = (alloc.tensions[i] - prev).clamp(-self.max_step, self.max_step);
            if step != alloc.tensions[i] - prev {
                limited = true;
            }
            self.out.tensions[i] = prev + step;
        }
        let applied = self.allocator.wrench(&pose, &self.out.tensions[..n]);
        let residual = [0, 1, 2].map(|j| applied[j] - target[j]);
        self.out.w_ref = w_ref;
        self.out.w_target = target;
        self.out.applied = applied;
        self.out.residual_norm = self.allocator.residual_norm(residual);
        self.out.feasible = alloc.feasible;
        self.out.rate_limited = limited;
        self.out.held = false;
        self.out.reason = if !alloc.converged {
            Some(Reason::NotConverged)
        } else if !alloc.feasible {
            Some(Reason::Infeasible(alloc.saturation))
        } else {
            None
        };
        if !alloc.feasible {
            self.out.infeasible_cycles += 1;
        }
        &self.out
    }

    fn hold(&mut self, reason: Reason) -> &Output {
        self.out.held = true;
        self.out.reason = Some(reason);
        &self.out
    }

    /// The last output.
    pub fn output(&self) -> &Output {
        &self.out
    }

    /// Cycles so far whose allocation was infeasible.
    pub fn infeasible_cycles(&self) -> u64 {
        self.out.infeasible_cycles
    }

    /// The cycle period [s].
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The mooring model.
    pub fn mooring(&self) -> &Mooring {
        &self.mooring
    }

    /// The allocator.
    pub fn allocator(&self) -> &Allocator {
        &self.allocator
    }

    /// The wrench the current tensions apply at `pose`.
    pub fn applied_at(&self, pose: &Pose) -> [f64; 3] {
        self.allocator.wrench(pose, self.out.f_c())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::{eight, square};
    use crate::mooring::LinearMooring;

    fn motion(x: f64, y: f64, psi: f64) -> Motion {
        Motion {
            pose: Pose { x, y, psi },
            vel: [0.0; 3],
        }
    }

    const DT: f64 = 0.001;

    #[test]
    fn cycle_zero_has_no_jump_and_settles_on_the_allocation() {
        let mut ol = OuterLoop::new(&OuterLoopParams::lab(), &square(), DT).unwrap();
        assert!(ol.output().f_c().iter().all(|f| *f == 8.0));
        // the body starts displaced: w_ref ≠ the pretension wrench
        let m = motion(0.1, -0.05, 0.02);
        let out = *ol.step(Some(m));
        for f in out.f_c() {
            assert!((f - 8.0).abs() <= 40.0 * DT + 1e-12, "{f}");
        }
        let mut last = out;
        for _ in 0..2000 {
            let o = *ol.step(Some(m));
            for i in 0..4 {
                assert!((o.f_c()[i] - last.f_c()[i]).abs() <= 40.0 * DT + 1e-12);
            }
            last = o;
        }
        assert!(last.feasible && last.reason.is_none(), "{last:?}");
        for j in 0..3 {
            assert!((last.w_target[j] - last.w_ref[j]).abs() < 1e-9);
            assert!((last.applied[j] - last.w_ref[j]).abs() < 1e-3, "{last:?}");
        }
        assert!(!last.rate_limited);
    }

    #[test]
    fn missing_motion_holds_the_tensions() {
        let mut ol = OuterLoop::new(&OuterLoopParams::lab(), &square(), DT).unwrap();
        // before the first measurement: the pretension, held
        let o = *ol.step(None);
        assert!(o.held && o.reason == Some(Reason::NoMotion));
        assert!(o.f_c().iter().all(|f| *f == 8.0));
        for _ in 0..300 {
            ol.step(Some(motion(0.2, 0.0, 0.0)));
        }
        let before = *ol.output();
        for _ in 0..50 {
            let o = *ol.step(None);
            assert_eq!(o.tensions, before.tensions);
            assert!(o.held);
            assert_eq!(o.reason.unwrap().to_string(), "no motion: f_c held");
        }
        // a NaN measurement holds too
        let o = *ol.step(Some(motion(f64::NAN, 0.0, 0.0)));
        assert!(o.held && matches!(o.reason, Some(Reason::Mooring(_))));
        assert_eq!(o.tensions, before.tensions);
        // and measurements coming back resume without a jump
        let o = *ol.step(Some(motion(0.2, 0.0, 0.0)));
        assert!(!o.held);
        for i in 0..4 {
            assert!((o.f_c()[i] - before.f_c()[i]).abs() <= 40.0 * DT + 1e-12);
        }
        assert_eq!(o.cycle, 300 + 50 + 1 + 1 + 1);
    }

    #[test]
    fn rate_limit_is_honoured() {
        let mut p = OuterLoopParams {
            mooring: MooringParams::Linear(LinearMooring {
                mean_load: [10.0, 0.0, 0.0],
                ..LinearMooring::lab()
            }),
            ..OuterLoopParams::lab()
        };
        p.allocation.smoothing_time = 0.0;
        p.allocation.rate_limit = 5.0;
        let mut ol = OuterLoop::new(&p, &square(), DT).unwrap();
        let mut last = ol.output().tensions;
        let mut limited = 0;
        for _ in 0..3000 {
            let o = *ol.step(Some(motion(0.0, 0.0, 0.0)));
            for i in 0..4 {
                assert!((o.tensions[i] - last[i]).abs() <= 5.0 * DT * (1.0 + 1e-12));
            }
            limited += o.rate_limited as usize;
            last = o.tensions;
        }
        // 10 N of surge needs ±3.54 N per winch: 0.7 s at 5 N/s
        assert!(limited > 600 && limited < 800, "{limited}");
        assert!(ol.output().feasible && !ol.output().rate_limited);
        assert!((ol.output().applied[0] - 10.0).abs() < 1e-3);
    }

    /// A slow ramp of w_ref that crosses into infeasibility: the allocation alone
    /// (no smoothing, no rate limit) has no jump larger than a fixed multiple of the
    /// ramp step, and the loop reports and counts the infeasible cycles.
    #[test]
    fn ramp_into_infeasibility_is_lipschitz() {
        for cables in [square(), eight()] {
            let al = Allocator::new(&AllocationParams::lab(), &cables).unwrap();
            let pose = Pose {
                x: 0.05,
                y: -0.03,
                psi: 0.02,
            };
            // from the pretension's own wrench (feasible: the square's radial cables
            // have little yaw authority, so w = 0 is not), along dir
            let w0 = al.wrench(&pose, &vec![8.0; cables.len()]);
            let dir = [0.8, 0.5, 0.02];
            let dw = 1e-3; // N per step along dir
            let mut last = al.allocate(&pose, w0).unwrap();
            assert!(last.feasible);
            let mut max_ratio = 0.0f64;
            let mut crossed = false;
            for k in 1..40_000 {
                let s = k as f64 * dw;
                let w = [0, 1, 2].map(|j| w0[j] + dir[j] * s);
                let r = al.allocate(&pose, w).unwrap();
                let df = (0..cables.len())
                    .map(|i| (r.f_c()[i] - last.f_c()[i]).abs())
                    .fold(0.0, f64::max);
                let step = al.residual_norm([dir[0] * dw, dir[1] * dw, dir[2] * dw]);
                max_ratio = max_ratio.max(df / step);
                if last.feasible && !r.feasible {
                    crossed = true;
                }
                last = r;
            }
            assert!(crossed && !last.feasible);
            assert!(!last.saturation.is_empty());
            // the measured Lipschitz ratio ‖Δf‖∞ / ‖S·Δw‖
            println!(
                "{} cables: max ‖Δf‖∞ / ‖S·Δw‖ over the ramp = {max_ratio:.3}",
                cables.len()
            );
            assert!(max_ratio < 5.0, "{} cables: {max_ratio}", cables.len());
        }
    }

    #[test]
    fn outer_loop_through_infeasibility_names_the_winches_and_counts() {
        // surge mean load ramped through a linear mooring's pose: w = −K·x
        let p = OuterLoopParams {
            mooring: MooringParams::lab_linear(),
            ..OuterLoopParams::lab()
        };
        let mut ol = OuterLoop::new(&p, &square(), DT).unwrap();
        let mut last = *ol.output();
        let mut max_jump = 0.0f64;
        let mut first_infeasible = None;
        for k in 0..20_000 {
            let x = 1.2 * k as f64 / 20_000.0; // to 1.2 m: 30 N
            let o = *ol.step(Some(motion(x, 0.0, 0.0)));
            for i in 0..4 {
                max_jump = max_jump.max((o.tensions[i] - last.tensions[i]).abs());
            }
            if !o.feasible && first_infeasible.is_none() {
                first_infeasible = Some(o);
            }
            last = o;
        }
        assert!(max_jump <= 40.0 * DT * (1.0 + 1e-12));
        let o = first_infeasible.expect("the ramp crosses into infeasibility");
        assert!(o.w_ref[0] < -15.0, "{o:?}");
        let text = last.reason.unwrap().to_string();
        assert_eq!(
            text,
            "infeasible: winches 1, 2 at f_max; winches 0, 3 at f_min"
        );
        assert!(ol.infeasible_cycles() > 1000 && ol.infeasible_cycles() < 20_000);
        assert_eq!(last.infeasible_cycles, ol.infeasible_cycles());
        for f in last.f_c() {
            assert!(*f >= 2.0 && *f <= 15.0);
        }
    }

    #[test]
    fn eight_cables_follow_a_moving_body() {
        let mut ol = OuterLoop::new(&OuterLoopParams::lab(), &eight(), DT).unwrap();
        let mut infeasible = 0;
        for k in 0..5000 {
            let t = k as f64 * DT;
            let m = Motion {
                pose: Pose {
                    x: 0.1 * (0.5 * t).sin(),
                    y: 0.05 * (0.3 * t).sin(),
                    psi: 0.03 * (0.4 * t).sin(),
                },
                vel: [
                    0.05 * (0.5 * t).cos(),
                    0.015 * (0.3 * t).cos(),
                    0.012 * (0.4 * t).cos(),
                ],
            };
            let o = ol.step(Some(m));
            infeasible += !o.feasible as usize;
            assert_eq!(o.f_c().len(), 8);
            assert!(o.f_c().iter().all(|f| *f >= 2.0 && *f <= 15.0));
            if k > 200 {
                assert!(o.residual_norm < 0.05, "{k}: {o:?}");
            }
        }
        assert_eq!(infeasible, 0);
    }

    #[test]
    fn same_inputs_same_bits() {
        let run = || {
            let mut ol = OuterLoop::new(&OuterLoopParams::lab(), &eight(), DT).unwrap();
            let mut bits = Vec::new();
            for k in 0..3000 {
                let t = k as f64 * DT;
                let m = (k % 97 != 0).then(|| motion(0.3 * t.sin(), 0.2 * t.cos() - 0.2, 0.1 * t));
                let o = ol.step(m);
                bits.extend(o.f_c().iter().map(|f| f.to_bits()));
                bits.extend(o.applied.iter().map(|f| f.to_bits()));
            }
            bits
        };
        assert_eq!(run(), run());
    }

    #[test]
    fn start_from_reseeds_without_a_jump() {
        let mut ol = OuterLoop::new(&OuterLoopParams::lab(), &square(), DT).unwrap();
        let held = [5.0, 9.0, 11.0, 6.0];
        ol.start_from(&held).unwrap();
        let o = *ol.step(Some(motion(0.0, 0.0, 0.0)));
        for i in 0..4 {
            assert!((o.f_c()[i] - held[i]).abs() <= 40.0 * DT + 1e-12);
        }
        assert_eq!(ol.start_from(&[1.0]).unwrap_err().key(), "tensions");
    }

    #[test]
    fn bad_dt_names_the_key() {
        let e = OuterLoop::new(&OuterLoopParams::lab(), &square(), 0.0).unwrap_err();
        assert_eq!(e.key(), "dt");
    }
}
