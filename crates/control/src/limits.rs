//! Rate limitation and saturation of estimated parameters (paper IV-D b) and the
//! parameter mode switch (IV-D c).

use nalgebra::SVector;
use serde::{Deserialize, Serialize};

use crate::error::{invalid, ControlError};

/// A scalar rate limiter: moves a value toward a target by at most
/// `max_rate·dt` per call.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RateLimiter {
    /// Maximum rate of change, units per s (finite, ≥ 0).
    pub max_rate: f64,
}

impl RateLimiter {
    /// Validates `max_rate` (finite, ≥ 0).
    pub fn new(max_rate: f64) -> Result<Self, ControlError> {
        if !(max_rate.is_finite() && max_rate >= 0.0) {
            return Err(invalid("max_rate", max_rate, "must be finite and >= 0"));
        }
        Ok(RateLimiter { max_rate })
    }

    /// `current + clamp(target − current, ±max_rate·dt)`; a non-finite `target`
    /// or `dt` returns `current`.
    #[inline]
    pub fn step(&self, current: f64, target: f64, dt: f64) -> f64 {
        if !(target.is_finite() && dt.is_finite() && dt >= 0.0) {
            return current;
        }
        let lim = self.max_rate * dt;
        current + (target - current).clamp(-lim, lim)
    }
}

/// Stateful rate limiter + saturation for `P` parameters: each
/// [`apply`](Self::apply) moves the value toward the target by at most
/// `rate·dt`, then saturates it to `[lo, hi]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParamLimiter<const P: usize> {
    rate: SVector<f64, P>,
    lo: SVector<f64, P>,
    hi: SVector<f64, P>,
    value: SVector<f64, P>,
}

impl<const P: usize> ParamLimiter<P> {
    /// Validates rates (finite, ≥ 0) and bounds (finite, `lo ≤ hi`); the initial
    /// value is saturated into the bounds (it must be finite).
    pub fn new(
        rate: [f64; P],
        lo: [f64; P],
        hi: [f64; P],
        initial: [f64; P],
    ) -> Result<Self, ControlError> {
        for i in 0..P {
            if !(rate[i].is_finite() && rate[i] >= 0.0) {
                return Err(invalid("rate", rate[i], "must be finite and >= 0"));
            }
            if !(lo[i].is_finite() && hi[i].is_finite() && lo[i] <= hi[i]) {
                return Err(invalid("lo", lo[i], "bounds must be finite with lo <= hi"));
            }
            if !initial[i].is_finite() {
                return Err(invalid("initial", initial[i], "must be finite"));
            }
        }
        let mut l = ParamLimiter {
            rate: SVector::from(rate),
            lo: SVector::from(lo),
            hi: SVector::from(hi),
            value: SVector::from(initial),
        };
        l.reset_to(initial);
        Ok(l)
    }

    /// Rate-limits toward `target` over `dt`, then saturates. Non-finite target
    /// entries hold their value. Returns the new value.
    #[inline]
    pub fn apply(&mut self, target: [f64; P], dt: f64) -> [f64; P] {
        let dt = if dt.is_finite() && dt > 0.0 { dt } else { 0.0 };
        for (i, &t) in target.iter().enumerate() {
            let v = self.value[i];
            let nv = if t.is_finite() {
                let lim = self.rate[i] * dt;
                v + (t - v).clamp(-lim, lim)
            } else {
                v
            };
            self.value[i] = nv.clamp(self.lo[i], self.hi[i]);
        }
        self.value()
    }

    /// Sets the value (saturated; non-finite entries are ignored), no rate limit.
    pub fn reset_to(&mut self, value: [f64; P]) {
        for (i, &v) in value.iter().enumerate() {
            if v.is_finite() {
                self.value[i] = v.clamp(self.lo[i], self.hi[i]);
            }
        }
    }

    /// The current (limited) value.
    pub fn value(&self) -> [f64; P] {
        self.value.into()
    }
}

/// Parameter mode of the estimator (paper IV-D c).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ParamMode {
    /// 1) Update the applied values from the online estimates (rate-limited,
    ///    saturated).
    #[default]
    Adaptive,
    /// 2) Fix the applied values while the estimates keep being computed and
    ///    reported as `monitored_*`.
    Frozen,
    /// 3) Apply the offline values (approached through the same rate limiter, so
    ///    the switch is bumpless).
    Offline,
}
