//! The end-effector and target-force trajectories of paper Table 2.

use crate::error::{finite, positive, PhysicsError};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// A phase-continuous sequence of harmonic segments: `count` periods of `period`
/// seconds each, one segment after the other. After the last segment the last period
/// goes on (or the whole schedule repeats, with `repeat`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PeriodSchedule {
    segments: Vec<(f64, u32)>,
    /// Start time of each segment.
    starts: Vec<f64>,
    repeat: bool,
}

impl PeriodSchedule {
    /// One period length, for ever.
    pub fn constant(period: f64) -> Result<Self, PhysicsError> {
        Self::new(vec![(period, 1)], false)
    }

    /// Segments of `(period [s], count)`.
    pub fn new(segments: Vec<(f64, u32)>, repeat: bool) -> Result<Self, PhysicsError> {
        if segments.is_empty() {
            return Err(PhysicsError::InvalidParameter {
                name: "trajectory.segments",
                value: 0.0,
                reason: "needs at least one segment",
            });
        }
        let mut starts = Vec::with_capacity(segments.len());
        let mut t = 0.0;
        for &(p, n) in &segments {
            positive("trajectory.period", p)?;
            starts.push(t);
            t += p * n as f64;
        }
        Ok(PeriodSchedule {
            segments,
            starts,
            repeat,
        })
    }

    /// Total duration of the segments [s].
    pub fn duration(&self) -> f64 {
        self.segments.iter().map(|&(p, n)| p * n as f64).sum()
    }

    /// The segments `(period, count)`.
    pub fn segments(&self) -> &[(f64, u32)] {
        &self.segments
    }

    /// Start time of each segment [s].
    pub fn starts(&self) -> &[f64] {
        &self.starts
    }

    /// The period in force at time `t`, and its segment index.
    pub fn period_at(&self, t: f64) -> (f64, usize) {
        let t = self.wrap(t);
        let i = match self.starts.partition_point(|&s| s <= t) {
            0 => 0,
            k => k - 1,
        };
        (self.segments[i].0, i)
    }

    fn wrap(&self, t: f64) -> f64 {
        if self.repeat {
            t.rem_euclid(self.duration())
        } else {
            t
        }
    }

    /// Phase `φ(t)` (continuous, every segment starts at a multiple of 2π) and
    /// angular frequency `φ̇` at time `t`.
    pub fn phase(&self, t: f64) -> (f64, f64) {
        let t = self.wrap(t.max(0.0));
        let (period, i) = self.period_at(t);
        let done: u32 = self.segments[..i].iter().map(|s| s.1).sum();
        let omega = 2.0 * PI / period;
        (2.0 * PI * done as f64 + omega * (t - self.starts[i]), omega)
    }
}

/// The end-effector trajectory, as the shaft command of Motor 2 (Table 2a):
/// `θ_c2 = Δ0 + Δθ_c2·cos(φ(t))`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EeTrajectory {
    /// Offset Δ0 [rad].
    pub offset: f64,
    /// Amplitude Δθ_c2 [rad].
    pub amplitude: f64,
    /// Periods `T_2`.
    pub schedule: PeriodSchedule,
}

impl EeTrajectory {
    /// Table 2a, slow: `T_2` = 600 s, Δθ_c2 = 10π/3.
    pub fn slow(offset: f64) -> Self {
        Self::harmonic(offset, 10.0 * PI / 3.0, 600.0)
    }

    /// Table 2a, fast: `T_2` = 4 s, Δθ_c2 = 2π/3.
    pub fn fast(offset: f64) -> Self {
        Self::harmonic(offset, 2.0 * PI / 3.0, 4.0)
    }

    /// Table 2a, sweeping: `T_2` from 10 s to 1 s in 75 steps, 10 periods each,
    /// Δθ_c2 = 2π/3 (`periods_per_step` lets a short run take fewer).
    pub fn sweeping(offset: f64, periods_per_step: u32) -> Self {
        let segments = (0..75)
            .map(|i| (10.0 - 9.0 * i as f64 / 74.0, periods_per_step.max(1)))
            .collect();
        EeTrajectory {
            offset,
            amplitude: 2.0 * PI / 3.0,
            schedule: PeriodSchedule::new(segments, false).expect("valid table 2 schedule"),
        }
    }

    /// A single harmonic.
    pub fn harmonic(offset: f64, amplitude: f64, period: f64) -> Self {
        EeTrajectory {
            offset,
            amplitude,
            schedule: PeriodSchedule::constant(period).expect("positive period"),
        }
    }

    /// A still end effector at `offset`.
    pub fn fixed(offset: f64) -> Self {
        Self::harmonic(offset, 0.0, 1.0)
    }

    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), PhysicsError> {
        finite("trajectory.offset", self.offset)?;
        finite("trajectory.amplitude", self.amplitude)
    }

    /// `θ_c2(t)`.
    pub fn theta(&self, t: f64) -> f64 {
        self.offset + self.amplitude * self.schedule.phase(t).0.cos()
    }
}

/// The target force `f_c(t) = mean + amplitude·sin(φ(t))` (Table 2b).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ForceTrajectory {
    /// Mean force [N].
    pub mean: f64,
    /// Amplitude [N].
    pub amplitude: f64,
    /// Periods `T_c`.
    pub schedule: PeriodSchedule,
}

impl ForceTrajectory {
    /// A constant target force.
    pub fn constant(f: f64) -> Self {
        ForceTrajectory {
            mean: f,
            amplitude: 0.0,
            schedule: PeriodSchedule::constant(1.0).expect("positive period"),
        }
    }

    /// Table 2b, harmonic: `9 + 7 sin(2πt/10)` N.
    pub fn harmonic() -> Self {
        ForceTrajectory {
            mean: 9.0,
            amplitude: 7.0,
            schedule: PeriodSchedule::constant(10.0).expect("positive period"),
        }
    }

    /// Table 2b, sweeping: `8 + 2 sin(2πt/T_c)` N with `T_c` decreasing after each
    /// period, geometrically from 10 s to 0.7 s (1.4 Hz, the paper's bandwidth) in 40
    /// periods. `repeat` starts the sweep over when it ends.
    pub fn sweeping(repeat: bool) -> Self {
        let n = 40;
        let ratio = (0.7f64 / 10.0).powf(1.0 / (n - 1) as f64);
        let segments = (0..n).map(|i| (10.0 * ratio.powi(i), 1)).collect();
        ForceTrajectory {
            mean: 8.0,
            amplitude: 2.0,
            schedule: PeriodSchedule::new(segments, repeat).expect("valid table 2 schedule"),
        }
    }

    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), PhysicsError> {
        finite("force.mean", self.mean)?;
        finite("force.amplitude", self.amplitude)
    }

    /// `f_c(t)` [N].
    pub fn value(&self, t: f64) -> f64 {
        self.mean + self.amplitude * self.schedule.phase(t).0.sin()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schedule_phase_is_continuous_across_segments() {
        let s = PeriodSchedule::new(vec![(2.0, 3), (1.0, 2)], false).unwrap();
        assert_eq!(s.duration(), 8.0);
        let (a, _) = s.phase(6.0 - 1e-9);
        let (b, w) = s.phase(6.0 + 1e-9);
        assert!((a - b).abs() < 1e-6);
        assert!((a - 6.0 * PI).abs() < 1e-6);
        assert!((w - 2.0 * PI).abs() < 1e-12);
        assert_eq!(s.period_at(7.5).0, 1.0);
    }

    #[test]
    fn table2_trajectories() {
        let fast = EeTrajectory::fast(1.0);
        assert!((fast.theta(0.0) - (1.0 + 2.0 * PI / 3.0)).abs() < 1e-12);
        assert!((fast.theta(2.0) - (1.0 - 2.0 * PI / 3.0)).abs() < 1e-9);
        let sweep = EeTrajectory::sweeping(0.0, 10);
        let d: f64 = sweep.schedule.duration();
        assert!((d - 10.0 * 75.0 * 5.5).abs() < 1e-6, "{d}");
        let h = ForceTrajectory::harmonic();
        assert!((h.value(2.5) - 16.0).abs() < 1e-12);
        let s = ForceTrajectory::sweeping(true);
        assert!((s.schedule.segments()[39].0 - 0.7).abs() < 1e-9);
        let total = s.schedule.duration();
        assert!((s.value(total + 2.5) - s.value(2.5)).abs() < 1e-9);
    }
}
