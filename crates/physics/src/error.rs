//! Typed errors of the physics crate.

/// A parameter of a physical model is out of its valid range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PhysicsError {
    /// A parameter value is invalid.
    #[error("invalid parameter `{name}` = {}: {reason}", Short(*value))]
    InvalidParameter {
        /// Dotted path of the parameter, e.g. `actuator.k_theta_r`.
        name: &'static str,
        /// The offending value.
        value: f64,
        /// What is required of it.
        reason: &'static str,
    },
    /// A filter could not be built.
    #[error(transparent)]
    Dsp(#[from] dsp::DspError),
}

/// A number as written in a file: plain, or with an exponent when far from 1 (so that
/// `1e300` is not three hundred digits).
pub struct Short(pub f64);

impl std::fmt::Display for Short {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let a = self.0.abs();
        if a == 0.0 || !a.is_finite() || (1e-4..1e9).contains(&a) {
            write!(f, "{}", self.0)
        } else {
            write!(f, "{:e}", self.0)
        }
    }
}

/// Checks `value` is finite and `> 0`.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<(), PhysicsError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(PhysicsError::InvalidParameter {
            name,
            value,
            reason: "must be finite and > 0",
        })
    }
}

/// Checks `value` is finite and `≥ 0`.
pub(crate) fn non_negative(name: &'static str, value: f64) -> Result<(), PhysicsError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(PhysicsError::InvalidParameter {
            name,
            value,
            reason: "must be finite and >= 0",
        })
    }
}

/// Checks `value` is finite.
pub(crate) fn finite(name: &'static str, value: f64) -> Result<(), PhysicsError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(PhysicsError::InvalidParameter {
            name,
            value,
            reason: "must be finite",
        })
    }
}

/// Checks `|value| ≤ limit` (after the sign checks above): the physical range of a model
/// parameter. `reason` names the limit and its unit.
pub(crate) fn at_most(
    name: &'static str,
    value: f64,
    limit: f64,
    reason: &'static str,
) -> Result<(), PhysicsError> {
    if value.abs() <= limit {
        Ok(())
    } else {
        Err(PhysicsError::InvalidParameter {
            name,
            value,
            reason,
        })
    }
}
