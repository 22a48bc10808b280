//! The crate's error type.

/// Every fallible function of this crate returns this error. Nothing in the crate
/// panics on bad input; a parameter or sample is named in the error instead.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// A parameter is outside its valid range or not finite.
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// Name of the parameter (config field path, e.g. `predictor.dt`).
        name: &'static str,
        /// The rejected value (integers and lengths converted to `f64`).
        value: f64,
        /// The constraint that was violated.
        reason: &'static str,
    },
    /// A least-squares problem is rank deficient (or too badly conditioned).
    #[error("singular regression in {what}: {detail}")]
    Singular {
        /// Which regression.
        what: &'static str,
        /// Why it was rejected.
        detail: &'static str,
    },
    /// An input sample is NaN or infinite.
    #[error("non-finite input `{name}`")]
    NonFinite {
        /// Name of the input.
        name: &'static str,
    },
    /// Not enough samples for the requested computation.
    #[error("{what} needs at least {needed} samples, got {got}")]
    TooFewSamples {
        /// Which computation.
        what: &'static str,
        /// Minimum number of samples.
        needed: usize,
        /// Number of samples supplied.
        got: usize,
    },
    /// An error from the `dsp` crate (filter design).
    #[error(transparent)]
    Dsp(#[from] dsp::DspError),
}

/// Shorthand for an [`ControlError::InvalidParameter`].
pub(crate) fn invalid(name: &'static str, value: f64, reason: &'static str) -> ControlError {
    ControlError::InvalidParameter {
        name,
        value,
        reason,
    }
}

/// `Ok` when `x` is finite and `> 0`.
pub(crate) fn check_positive(name: &'static str, x: f64) -> Result<(), ControlError> {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(invalid(name, x, "must be finite and > 0"))
    }
}

/// `Ok` when `x` is finite and `>= 0`.
pub(crate) fn check_non_negative(name: &'static str, x: f64) -> Result<(), ControlError> {
    if x.is_finite() && x >= 0.0 {
        Ok(())
    } else {
        Err(invalid(name, x, "must be finite and >= 0"))
    }
}

/// `Ok` when `x` is finite.
pub(crate) fn check_finite(name: &'static str, x: f64) -> Result<(), ControlError> {
    if x.is_finite() {
        Ok(())
    } else {
        Err(invalid(name, x, "must be finite"))
    }
}

/// `Ok` when `lo <= hi`, both finite.
pub(crate) fn check_bounds(name: &'static str, b: (f64, f64)) -> Result<(), ControlError> {
    check_finite(name, b.0)?;
    check_finite(name, b.1)?;
    if b.0 <= b.1 {
        Ok(())
    } else {
        Err(invalid(name, b.0, "lower bound must be <= upper bound"))
    }
}

/// `Ok` when every sample of `x` is finite.
pub(crate) fn check_samples(name: &'static str, x: &[f64]) -> Result<(), ControlError> {
    if x.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(ControlError::NonFinite { name })
    }
}
