//! Radians to encoder counts and back, and the 32-bit wrap of positions on the wire.
//!
//! * `counts_per_rad = counts_per_rev · gear_ratio / 2π`, where `gear_ratio` is
//!   motor (encoder) revolutions per revolution of the axis whose angle the caller
//!   works in.
//! * To counts: `round(rad · counts_per_rad)`, halves away from zero (`f64::round`),
//!   kept in an `i64`; so a round trip is off by at most half a count.
//! * To radians: `counts / counts_per_rad`.
//! * On the wire positions are `i32`: the `i64` count modulo 2³² ([`wrap`]). A
//!   receiver [`unwrap`]s each value against its previous one, which is exact as
//!   long as consecutive positions differ by less than 2³¹ counts, so a drum may
//!   turn any number of revolutions.

use thiserror::Error;

/// A scale that is not a positive finite number.
#[derive(Clone, Copy, Debug, PartialEq, Error)]
#[error("position scale: {what} = {value} must be a positive finite number")]
pub struct ScaleError {
    /// Which parameter.
    pub what: &'static str,
    /// Its value.
    pub value: f64,
}

/// Largest count magnitude converted (2⁵³: beyond it `f64` skips integers).
const MAX_COUNTS: f64 = 9_007_199_254_740_992.0;

/// Encoder counts per radian of the axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PositionScale {
    counts_per_rad: f64,
}

impl PositionScale {
    /// From the encoder resolution and the gear ratio (motor revolutions per axis
    /// revolution).
    pub fn new(counts_per_rev: u32, gear_ratio: f64) -> Result<Self, ScaleError> {
        if counts_per_rev == 0 {
            return Err(ScaleError {
                what: "counts_per_rev",
                value: 0.0,
            });
        }
        if !(gear_ratio.is_finite() && gear_ratio > 0.0) {
            return Err(ScaleError {
                what: "gear_ratio",
                value: gear_ratio,
            });
        }
        Self::from_counts_per_rad(f64::from(counts_per_rev) * gear_ratio / std::f64::consts::TAU)
    }

    /// From counts per radian directly.
    pub fn from_counts_per_rad(counts_per_rad: f64) -> Result<Self, ScaleError> {
        if counts_per_rad.is_finite() && counts_per_rad > 0.0 {
            Ok(Self { counts_per_rad })
        } else {
            Err(ScaleError {
                what: "counts_per_rad",
                value: counts_per_rad,
            })
        }
    }

    /// Counts per radian.
    pub fn counts_per_rad(&self) -> f64 {
        self.counts_per_rad
    }

    /// `rad` in counts, rounded half away from zero; `None` if `rad` is not finite
    /// or the count exceeds 2⁵³ in magnitude.
    pub fn to_counts(&self, rad: f64) -> Option<i64> {
        let c = (rad * self.counts_per_rad).round();
        (c.is_finite() && c.abs() <= MAX_COUNTS).then_some(c as i64)
    }

    /// `counts` in radians.
    pub fn to_rad(&self, counts: i64) -> f64 {
        counts as f64 / self.counts_per_rad
    }
}

/// The wire form of a position: `counts` modulo 2³², as `i32`.
pub fn wrap(counts: i64) -> i32 {
    counts as i32
}

/// Undoes [`wrap`] against the previous unwrapped value (`None`: the first value,
/// taken as is).
pub fn unwrap(previous: Option<i64>, raw: i32) -> i64 {
    match previous {
        None => i64::from(raw),
        Some(p) => p + i64::from(raw.wrapping_sub(wrap(p))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounding_and_round_trip() {
        // 2^17 counts per motor revolution, gear 10: 208 611.7 counts per radian.
        let s = PositionScale::new(131_072, 10.0).unwrap();
        assert!((s.counts_per_rad() - 1_310_720.0 / std::f64::consts::TAU).abs() < 1e-9);
        for &rad in &[0.0, 1e-7, -1e-7, 0.5, -3.25, 1234.5678, -98_765.432_1] {
            let c = s.to_counts(rad).unwrap();
            assert!(
                (s.to_rad(c) - rad).abs() <= 0.5 / s.counts_per_rad() + 1e-15,
                "{rad}"
            );
        }
        let one = PositionScale::from_counts_per_rad(1.0).unwrap();
        assert_eq!(one.to_counts(2.5), Some(3));
        assert_eq!(one.to_counts(-2.5), Some(-3));
        assert_eq!(one.to_counts(2.4999), Some(2));
        assert_eq!(one.to_counts(f64::NAN), None);
        assert_eq!(one.to_counts(f64::INFINITY), None);
        assert_eq!(one.to_counts(1e300), None);
        assert!(PositionScale::new(0, 1.0).is_err());
        assert!(PositionScale::new(1000, -1.0).is_err());
        assert!(PositionScale::new(1000, f64::NAN).is_err());
        assert_eq!(
            PositionScale::from_counts_per_rad(0.0)
                .unwrap_err()
                .to_string(),
            "position scale: counts_per_rad = 0 must be a positive finite number"
        );
    }

    #[test]
    fn wrap_and_unwrap_across_the_32_bit_limit() {
        let mut prev = None;
        let mut c: i64 = i64::from(i32::MAX) - 1000;
        for _ in 0..5000 {
            let got = unwrap(prev, wrap(c));
            assert_eq!(got, c);
            prev = Some(got);
            c += 7919; // crosses i32::MAX, keeps going
        }
        assert!(c > i64::from(i32::MAX) + 1_000_000);
        assert_eq!(
            unwrap(Some(-2_000_000_000), wrap(-3_000_000_000)),
            -3_000_000_000
        );
    }
}
