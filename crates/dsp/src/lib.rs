//! Signal-processing helpers for winch measurement and simulation data.
//!
//! * [`Biquad`] / [`Butterworth`]: IIR filtering (direct form II transposed),
//!   [`filtfilt`] for zero-phase offline filtering.
//! * [`FirstOrderLowpass`]: the classic exponential smoother.
//! * [`derivative`] / [`second_derivative`]: finite differences.
//! * [`mean`], [`rms`], [`std_dev`], [`harmonic_fit`]: statistics.
//! * [`Rng`]: a small deterministic PRNG with serialisable state.
//!
//! Nothing in this crate panics on bad parameters: constructors return
//! [`DspError`] naming the offending parameter.
//!
//! ```
//! let fs = 1000.0;
//! let x: Vec<f64> = (0..2000).map(|i| (i as f64 / fs * 6.0).sin()).collect();
//! let smooth = dsp::filtfilt(4, 20.0, fs, &x).unwrap();
//! let speed = dsp::derivative(&smooth, 1.0 / fs);
//! assert_eq!(speed.len(), x.len());
//! assert!(dsp::Butterworth::lowpass(9, 20.0, fs).is_err());
//! ```

#![warn(missing_docs)]

mod calculus;
mod filter;
mod rng;
mod stats;

pub use calculus::{derivative, second_derivative};
pub use filter::{filtfilt, Biquad, Butterworth, FirstOrderLowpass};
pub use rng::Rng;
pub use stats::{harmonic_fit, mean, rms, std_dev};

/// Error returned by the fallible constructors and functions of this crate.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum DspError {
    /// A parameter is outside its valid range (or not finite).
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// Name of the parameter as it appears in the function signature.
        name: &'static str,
        /// The rejected value (integers are converted to `f64`).
        value: f64,
        /// Human-readable description of the constraint that was violated.
        reason: &'static str,
    },
}

impl DspError {
    pub(crate) fn invalid(name: &'static str, value: f64, reason: &'static str) -> Self {
        DspError::InvalidParameter {
            name,
            value,
            reason,
        }
    }
}
