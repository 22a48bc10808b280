//! Sensors of section II-D and III-1: the load cell with noise and a 200 Hz Butterworth
//! anti-aliasing filter, and quantised encoders.

use crate::error::{non_negative, positive, PhysicsError};
use dsp::{Butterworth, Rng};
use serde::{Deserialize, Serialize};

/// Sensor and DAQ parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorParams {
    /// DAQ sample rate [Hz] (the paper: 1200 Hz).
    pub daq_rate: f64,
    /// White force noise before the anti-aliasing filter, standard deviation [N].
    pub force_noise_std: f64,
    /// Anti-aliasing cut-off [Hz] (the paper: 200 Hz).
    pub aa_cutoff: f64,
    /// Anti-aliasing Butterworth order.
    pub aa_order: usize,
    /// Drum encoder counts per revolution.
    pub drum_encoder_counts: u32,
    /// Motor encoder counts per revolution.
    pub motor_encoder_counts: u32,
}

impl SensorParams {
    /// The paper's DAQ: 1200 Hz, 200 Hz 2nd-order Butterworth, 16-bit drum encoder,
    /// 20-bit motor encoder, force noise of 0.02 N (present, not significant).
    pub fn paper() -> Self {
        SensorParams {
            daq_rate: 1200.0,
            force_noise_std: 0.02,
            aa_cutoff: 200.0,
            aa_order: 2,
            drum_encoder_counts: 1 << 16,
            motor_encoder_counts: 1 << 20,
        }
    }

    /// Checks every parameter.
    pub fn validate(&self) -> Result<(), PhysicsError> {
        positive("sensors.daq_rate", self.daq_rate)?;
        non_negative("sensors.force_noise_std", self.force_noise_std)?;
        positive("sensors.aa_cutoff", self.aa_cutoff)?;
        positive("sensors.aa_order", self.aa_order as f64)?;
        positive(
            "sensors.drum_encoder_counts",
            self.drum_encoder_counts as f64,
        )?;
        positive(
            "sensors.motor_encoder_counts",
            self.motor_encoder_counts as f64,
        )
    }
}

/// The load cell: true force plus bias and white noise, through the analogue
/// anti-aliasing filter (simulated at the physics rate).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ForceSensor {
    aa: Butterworth,
    noise_std: f64,
    bias: f64,
    rng: Rng,
}

impl ForceSensor {
    /// A load cell at rest reading `f0`, stepped at `physics_rate` Hz.
    pub fn new(
        p: &SensorParams,
        bias: f64,
        physics_rate: f64,
        f0: f64,
        rng: Rng,
    ) -> Result<Self, PhysicsError> {
        p.validate()?;
        let mut aa = Butterworth::lowpass(p.aa_order, p.aa_cutoff, physics_rate)?;
        aa.reset_to(f0 + bias);
        Ok(ForceSensor {
            aa,
            noise_std: p.force_noise_std,
            bias,
            rng,
        })
    }

    /// One physics step: returns the filtered reading.
    pub fn step(&mut self, f_true: f64) -> f64 {
        let noise = self.noise_std * self.rng.normal();
        self.aa.process(f_true + self.bias + noise)
    }
}

/// An encoder reading of `theta`: rounded to whole counts.
pub fn quantize(theta: f64, counts_per_rev: u32) -> f64 {
    let q = std::f64::consts::TAU / counts_per_rev as f64;
    (theta / q).round() * q
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encoder_quantises_to_counts() {
        let q = std::f64::consts::TAU / 65536.0;
        assert_eq!(quantize(0.4 * q, 65536), 0.0);
        assert_eq!(quantize(2.6 * q, 65536), 3.0 * q);
        assert_eq!(quantize(-2.6 * q, 65536), -3.0 * q);
    }

    #[test]
    fn force_sensor_is_unbiased_and_filters_noise() {
        let p = SensorParams::paper();
        let mut s = ForceSensor::new(&p, 0.1, 2400.0, 8.0, Rng::new(7)).unwrap();
        let n = 48_000;
        let xs: Vec<f64> = (0..n).map(|_| s.step(8.0)).collect();
        let mean = dsp::mean(&xs);
        let std = dsp::std_dev(&xs);
        assert!((mean - 8.1).abs() < 2e-3, "{mean}");
        // 200 Hz of a 1200 Hz white band (Nyquist of 2400 Hz) passes ~ sqrt(0.26)
        assert!(
            std < 0.7 * p.force_noise_std && std > 0.3 * p.force_noise_std,
            "{std}"
        );
    }
}
