//! Typed errors of the mooring crate: bad configuration (naming the dotted key) and
//! the run-time failures of the per-cycle path (which never panics).

use std::fmt;

/// A configuration value is invalid. `key` is the dotted path of the offending entry
/// as it appears in a deployment file, e.g. `allocation.f_min` or
/// `mooring.lines[2].length`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// A number is out of its valid range.
    #[error("invalid `{key}` = {value}: {reason}")]
    Invalid {
        /// Dotted path of the entry.
        key: String,
        /// The offending value.
        value: f64,
        /// What is required of it.
        reason: &'static str,
    },
    /// A list has the wrong length, or entries contradict each other.
    #[error("invalid `{key}`: {reason}")]
    Shape {
        /// Dotted path of the entry.
        key: String,
        /// What is wrong.
        reason: String,
    },
}

impl ConfigError {
    /// The dotted key the error is about.
    pub fn key(&self) -> &str {
        match self {
            ConfigError::Invalid { key, .. } | ConfigError::Shape { key, .. } => key,
        }
    }
}

/// Checks `value` is finite and `> 0`.
pub(crate) fn positive(key: impl Fn() -> String, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::Invalid {
            key: key(),
            value,
            reason: "must be finite and > 0",
        })
    }
}

/// Checks `value` is finite and `≥ 0`.
pub(crate) fn non_negative(key: impl Fn() -> String, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError::Invalid {
            key: key(),
            value,
            reason: "must be finite and >= 0",
        })
    }
}

/// Checks `value` is finite.
pub(crate) fn finite(key: impl Fn() -> String, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(ConfigError::Invalid {
            key: key(),
            value,
            reason: "must be finite",
        })
    }
}

/// A failure of the mooring model in the per-cycle path. `Copy`, so reporting it
/// allocates nothing.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum MooringError {
    /// The measured motion has a NaN or an infinity.
    #[error("motion is not finite")]
    NonFiniteMotion,
    /// The catenary equations of a line did not converge within the iteration bound.
    #[error(
        "catenary line {line} did not converge in {iterations} iterations \
         (horizontal distance {distance} m, height {height} m)"
    )]
    NoConvergence {
        /// Index of the line in `mooring.lines`.
        line: usize,
        /// Horizontal fairlead–anchor distance [m].
        distance: f64,
        /// Fairlead height above the anchor [m].
        height: f64,
        /// Iterations spent.
        iterations: u32,
    },
}

/// A failure of the force allocation in the per-cycle path.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum AllocationError {
    /// The pose or the requested wrench has a NaN or an infinity.
    #[error("allocation input is not finite")]
    NonFiniteInput,
}

/// Formats a winch bitmask as `0, 2, 3`.
pub(crate) struct Winches(pub u16);

impl fmt::Display for Winches {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut first = true;
        for i in 0..16 {
            if self.0 & (1 << i) != 0 {
                if !first {
                    f.write_str(", ")?;
                }
                write!(f, "{i}")?;
                first = false;
            }
        }
        Ok(())
    }
}
