//! IIR filters: biquads, Butterworth low-pass, zero-phase filtering and a
//! first-order low-pass.

use serde::{Deserialize, Serialize};

use crate::DspError;

/// One second-order section, direct form II transposed.
///
/// Transfer function
/// `H(z) = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2)`.
/// A first-order section is a biquad with `b2 = a2 = 0`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Biquad {
    /// Numerator coefficient of `z^0`.
    pub b0: f64,
    /// Numerator coefficient of `z^-1`.
    pub b1: f64,
    /// Numerator coefficient of `z^-2`.
    pub b2: f64,
    /// Denominator coefficient of `z^-1` (the `z^0` coefficient is 1).
    pub a1: f64,
    /// Denominator coefficient of `z^-2`.
    pub a2: f64,
    z1: f64,
    z2: f64,
}

impl Biquad {
    /// A section with the given coefficients and zero state.
    pub fn new(b0: f64, b1: f64, b2: f64, a1: f64, a2: f64) -> Self {
        Biquad {
            b0,
            b1,
            b2,
            a1,
            a2,
            z1: 0.0,
            z2: 0.0,
        }
    }

    /// Filters one sample.
    #[inline]
    pub fn process(&mut self, x: f64) -> f64 {
        let y = self.b0 * x + self.z1;
        self.z1 = self.b1 * x - self.a1 * y + self.z2;
        self.z2 = self.b2 * x - self.a2 * y;
        y
    }

    /// Clears the internal state (as if the input had always been zero).
    pub fn reset(&mut self) {
        self.z1 = 0.0;
        self.z2 = 0.0;
    }

    /// Sets the state to the steady state reached for a constant input `x`,
    /// so that feeding `x` afterwards yields `dc_gain() * x` immediately.
    ///
    /// If the section has no finite DC gain (a pole at `z = 1`) the state is
    /// cleared instead.
    pub fn reset_to(&mut self, x: f64) {
        let g = self.dc_gain();
        if !g.is_finite() || !x.is_finite() {
            self.reset();
            return;
        }
        let y = g * x;
        self.z2 = self.b2 * x - self.a2 * y;
        self.z1 = self.b1 * x - self.a1 * y + self.z2;
    }

    /// Gain at zero frequency, `H(1) = (b0 + b1 + b2) / (1 + a1 + a2)`.
    pub fn dc_gain(&self) -> f64 {
        (self.b0 + self.b1 + self.b2) / (1.0 + self.a1 + self.a2)
    }

    /// Magnitude of the frequency response `|H(e^{jω})|` at normalised
    /// angular frequency `omega = 2π f / fs` (rad/sample).
    pub fn magnitude_at_omega(&self, omega: f64) -> f64 {
        // z^-1 = cos ω - j sin ω, z^-2 = cos 2ω - j sin 2ω
        let (s1, c1) = omega.sin_cos();
        let (s2, c2) = (2.0 * omega).sin_cos();
        let nr = self.b0 + self.b1 * c1 + self.b2 * c2;
        let ni = -(self.b1 * s1 + self.b2 * s2);
        let dr = 1.0 + self.a1 * c1 + self.a2 * c2;
        let di = -(self.a1 * s1 + self.a2 * s2);
        (nr.hypot(ni)) / (dr.hypot(di))
    }
}

/// Digital Butterworth low-pass (bilinear transform with frequency
/// prewarping), realised as a cascade of biquads plus one first-order
/// section (stored as a biquad with `b2 = a2 = 0`) for odd orders.
///
/// Allocates only in the constructor; [`Butterworth::process`] never
/// allocates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Butterworth {
    order: usize,
    cutoff_hz: f64,
    sample_rate_hz: f64,
    sections: Vec<Biquad>,
}

/// Highest supported Butterworth order.
const MAX_ORDER: usize = 8;

fn check_sample_rate(sample_rate_hz: f64) -> Result<(), DspError> {
    if !(sample_rate_hz.is_finite() && sample_rate_hz > 0.0) {
        return Err(DspError::invalid(
            "sample_rate_hz",
            sample_rate_hz,
            "must be finite and > 0",
        ));
    }
    Ok(())
}

impl Butterworth {
    /// Designs a low-pass filter of `order` (1..=8) with its −3 dB point at
    /// `cutoff_hz` (0 < `cutoff_hz` < `sample_rate_hz`/2).
    ///
    /// The state starts at zero; call [`Butterworth::reset_to`] to start in
    /// steady state for a known initial value.
    pub fn lowpass(order: usize, cutoff_hz: f64, sample_rate_hz: f64) -> Result<Self, DspError> {
        if !(1..=MAX_ORDER).contains(&order) {
            return Err(DspError::invalid("order", order as f64, "must be in 1..=8"));
        }
        check_sample_rate(sample_rate_hz)?;
        if !(cutoff_hz.is_finite() && cutoff_hz > 0.0) {
            return Err(DspError::invalid(
                "cutoff_hz",
                cutoff_hz,
                "must be finite and > 0",
            ));
        }
        if cutoff_hz >= 0.5 * sample_rate_hz {
            return Err(DspError::invalid(
                "cutoff_hz",
                cutoff_hz,
                "must be below the Nyquist frequency (sample_rate_hz / 2)",
            ));
        }

        // Prewarped analog cutoff, normalised: K = tan(π fc / fs).
        let k = (std::f64::consts::PI * cutoff_hz / sample_rate_hz).tan();
        let k2 = k * k;
        let mut sections = Vec::with_capacity(order.div_ceil(2));
        // Conjugate pole pairs: s² + d s + 1 with d = 2 sin((2i-1)π / (2n)).
        for i in 1..=order / 2 {
            let d = 2.0 * ((2 * i - 1) as f64 * std::f64::consts::PI / (2 * order) as f64).sin();
            let norm = 1.0 / (1.0 + d * k + k2);
            let b0 = k2 * norm;
            sections.push(Biquad::new(
                b0,
                2.0 * b0,
                b0,
                2.0 * (k2 - 1.0) * norm,
                (1.0 - d * k + k2) * norm,
            ));
        }
        if order % 2 == 1 {
            // Real pole: 1 / (s + 1).
            let norm = 1.0 / (1.0 + k);
            let b0 = k * norm;
            sections.push(Biquad::new(b0, b0, 0.0, (k - 1.0) * norm, 0.0));
        }
        Ok(Butterworth {
            order,
            cutoff_hz,
            sample_rate_hz,
            sections,
        })
    }

    /// Filters one sample through the cascade.
    #[inline]
    pub fn process(&mut self, x: f64) -> f64 {
        self.sections.iter_mut().fold(x, |v, s| s.process(v))
    }

    /// Sets every section to the steady state for a constant input `x`.
    pub fn reset_to(&mut self, x: f64) {
        let mut v = x;
        for s in &mut self.sections {
            s.reset_to(v);
            v *= s.dc_gain();
        }
    }

    /// Clears the state of every section.
    pub fn reset(&mut self) {
        self.sections.iter_mut().for_each(Biquad::reset);
    }

    /// Filter order (number of poles).
    pub fn order(&self) -> usize {
        self.order
    }

    /// Design cutoff frequency in Hz.
    pub fn cutoff_hz(&self) -> f64 {
        self.cutoff_hz
    }

    /// Design sample rate in Hz.
    pub fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_hz
    }

    /// The second-order sections of the cascade (the first-order section of
    /// an odd order comes last).
    pub fn sections(&self) -> &[Biquad] {
        &self.sections
    }

    /// Magnitude of the frequency response at `freq_hz` for a signal sampled
    /// at `sample_rate_hz` (normally the design sample rate), computed
    /// analytically from the coefficients.
    pub fn magnitude_at(&self, freq_hz: f64, sample_rate_hz: f64) -> f64 {
        let omega = 2.0 * std::f64::consts::PI * freq_hz / sample_rate_hz;
        self.sections
            .iter()
            .map(|s| s.magnitude_at_omega(omega))
            .product()
    }
}

/// Zero-phase forward-backward filtering (like scipy `filtfilt`) with a
/// Butterworth low-pass of `order`.
///
/// The signal is extended at each end by odd reflection
/// (`2*x[0] - x[i]`) of `3 * (2 * order)` samples (fewer if the signal is
/// shorter: at most `len - 1`), and each pass starts from the steady state
/// for its first sample. The result has the same length as `x`; the
/// effective magnitude response is `|H|²` with no phase shift.
pub fn filtfilt(
    order: usize,
    cutoff_hz: f64,
    sample_rate_hz: f64,
    x: &[f64],
) -> Result<Vec<f64>, DspError> {
    let mut filt = Butterworth::lowpass(order, cutoff_hz, sample_rate_hz)?;
    let n = x.len();
    if n == 0 {
        return Ok(Vec::new());
    }
    let pad = (3 * 2 * order).min(n - 1);
    let mut ext = Vec::with_capacity(n + 2 * pad);
    let (first, last) = (x[0], x[n - 1]);
    ext.extend((1..=pad).rev().map(|i| 2.0 * first - x[i]));
    ext.extend_from_slice(x);
    ext.extend((1..=pad).map(|i| 2.0 * last - x[n - 1 - i]));

    filt.reset_to(ext[0]);
    for v in ext.iter_mut() {
        *v = filt.process(*v);
    }
    filt.reset_to(ext[ext.len() - 1]);
    for v in ext.iter_mut().rev() {
        *v = filt.process(*v);
    }
    ext.truncate(pad + n);
    ext.drain(..pad);
    Ok(ext)
}

/// First-order low-pass `y += (dt / (tc + dt)) * (x - y)`.
///
/// A time constant of zero passes the input through unchanged. The output
/// starts at 0; use [`FirstOrderLowpass::reset_to`] to start elsewhere.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FirstOrderLowpass {
    alpha: f64,
    y: f64,
}

impl FirstOrderLowpass {
    /// Creates the filter; `time_constant_s` must be finite and ≥ 0, `dt_s`
    /// finite and > 0.
    pub fn new(time_constant_s: f64, dt_s: f64) -> Result<Self, DspError> {
        if !(time_constant_s.is_finite() && time_constant_s >= 0.0) {
            return Err(DspError::invalid(
                "time_constant_s",
                time_constant_s,
                "must be finite and >= 0",
            ));
        }
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(DspError::invalid("dt_s", dt_s, "must be finite and > 0"));
        }
        Ok(FirstOrderLowpass {
            alpha: dt_s / (time_constant_s + dt_s),
            y: 0.0,
        })
    }

    /// Filters one sample and returns the new output.
    #[inline]
    pub fn process(&mut self, x: f64) -> f64 {
        self.y += self.alpha * (x - self.y);
        self.y
    }

    /// Current output.
    pub fn value(&self) -> f64 {
        self.y
    }

    /// Sets the output (the state) to `x`.
    pub fn reset_to(&mut self, x: f64) {
        self.y = x;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_1_SQRT_2, PI};

    #[test]
    fn order2_magnitude_at_dc_and_cutoff() {
        let f = Butterworth::lowpass(2, 200.0, 1200.0).unwrap();
        assert!((f.magnitude_at(0.0, 1200.0) - 1.0).abs() < 1e-12);
        assert!((f.magnitude_at(200.0, 1200.0) - FRAC_1_SQRT_2).abs() < 1e-9);
        // Bilinear transform: zero at Nyquist.
        assert!(f.magnitude_at(600.0, 1200.0) < 1e-12);
        assert_eq!(f.order(), 2);
    }

    #[test]
    fn simulated_sine_matches_analytic_magnitude() {
        let fs = 1200.0;
        let f0 = 200.0;
        let mut f = Butterworth::lowpass(2, f0, fs).unwrap();
        let n = 24_000;
        let mut peak: f64 = 0.0;
        for i in 0..n {
            let y = f.process((2.0 * PI * f0 * i as f64 / fs).sin());
            if i > n / 2 {
                peak = peak.max(y.abs());
            }
        }
        // 6 samples per period: the sampled peak is a lower bound within
        // cos(π/6) of the true amplitude; use a least-squares fit instead.
        let mut f = Butterworth::lowpass(2, f0, fs).unwrap();
        let t: Vec<f64> = (0..n).map(|i| i as f64 / fs).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&t| f.process((2.0 * PI * f0 * t).sin()))
            .collect();
        let (amp, _, _) = crate::harmonic_fit(&t[n / 2..], &y[n / 2..], 2.0 * PI * f0).unwrap();
        assert!((amp - FRAC_1_SQRT_2).abs() < 1e-9, "amp {amp}");
        assert!(peak <= amp + 1e-9);
    }

    #[test]
    fn order2_coefficients_match_scipy() {
        // scipy.signal.butter(2, 0.4): Wn = fc / (fs/2) = 200 / 500.
        let f = Butterworth::lowpass(2, 200.0, 1000.0).unwrap();
        let s = &f.sections()[0];
        assert_eq!(f.sections().len(), 1);
        for (got, want) in [
            (s.b0, 0.2065720838),
            (s.b1, 0.4131441677),
            (s.b2, 0.2065720838),
            (s.a1, -0.3695273774),
            (s.a2, 0.1958157127),
        ] {
            assert!((got - want).abs() < 1e-9, "{got} vs {want}");
        }
        // scipy.signal.butter(2, 200/600) (fs = 1200 Hz).
        let f = Butterworth::lowpass(2, 200.0, 1200.0).unwrap();
        let s = &f.sections()[0];
        for (got, want) in [
            (s.b0, 0.1550510257),
            (s.b1, 0.3101020514),
            (s.b2, 0.1550510257),
            (s.a1, -0.6202041029),
            (s.a2, 0.2404082058),
        ] {
            assert!((got - want).abs() < 1e-9, "{got} vs {want}");
        }
    }

    #[test]
    fn first_order_coefficients() {
        // scipy.signal.butter(1, 0.5): b = [0.5, 0.5], a = [1, 0].
        let f = Butterworth::lowpass(1, 250.0, 1000.0).unwrap();
        let s = &f.sections()[0];
        assert!((s.b0 - 0.5).abs() < 1e-12 && (s.b1 - 0.5).abs() < 1e-12);
        assert!(s.a1.abs() < 1e-12 && s.b2 == 0.0 && s.a2 == 0.0);
    }

    #[test]
    fn all_orders_monotone_with_minus3db_at_cutoff() {
        let fs = 1200.0;
        let fc = 100.0;
        for order in 1..=8 {
            let f = Butterworth::lowpass(order, fc, fs).unwrap();
            assert_eq!(f.order(), order);
            assert_eq!(f.sections().len(), order.div_ceil(2));
            assert!((f.magnitude_at(0.0, fs) - 1.0).abs() < 1e-12);
            assert!((f.magnitude_at(fc, fs) - FRAC_1_SQRT_2).abs() < 1e-9);
            let mut prev = f64::INFINITY;
            for i in 0..=600 {
                let m = f.magnitude_at(i as f64, fs);
                assert!(m <= prev + 1e-12, "order {order} not monotone at {i} Hz");
                assert!(m <= 1.0 + 1e-12);
                prev = m;
            }
            // Steeper with order: at 2 fc the analog value is 1/sqrt(1+2^(2n)),
            // the bilinear transform only makes it smaller.
            let m2 = f.magnitude_at(2.0 * fc, fs);
            assert!(m2 < 1.0 / (1.0 + 4f64.powi(order as i32)).sqrt() + 1e-12);
        }
    }

    #[test]
    fn reset_to_gives_steady_state() {
        let mut f = Butterworth::lowpass(5, 30.0, 1000.0).unwrap();
        f.reset_to(3.5);
        for _ in 0..50 {
            assert!((f.process(3.5) - 3.5).abs() < 1e-12);
        }
        let mut b = Biquad::new(0.1, 0.2, 0.3, -0.5, 0.2);
        let g = b.dc_gain();
        assert!((g - 0.6 / 0.7).abs() < 1e-15);
        b.reset_to(2.0);
        assert!((b.process(2.0) - 2.0 * g).abs() < 1e-12);
        b.reset();
        assert!((b.process(1.0) - 0.1).abs() < 1e-15);
    }

    #[test]
    fn step_response_converges() {
        let mut f = Butterworth::lowpass(4, 10.0, 1000.0).unwrap();
        let mut y = 0.0;
        for _ in 0..2000 {
            y = f.process(1.0);
        }
        assert!((y - 1.0).abs() < 1e-9);
    }

    #[test]
    fn filtfilt_zero_phase_and_amplitude() {
        let fs = 1200.0;
        let n = 12_000;
        let t: Vec<f64> = (0..n).map(|i| i as f64 / fs).collect();
        let x: Vec<f64> = t.iter().map(|&t| (2.0 * PI * t).sin()).collect();
        let y = filtfilt(4, 10.0, fs, &x).unwrap();
        assert_eq!(y.len(), n);
        // Cross-correlation over the interior peaks at lag 0.
        let m = 600;
        let corr = |lag: i64| -> f64 {
            (m..n - m)
                .map(|i| x[i] * y[(i as i64 + lag) as usize])
                .sum()
        };
        let best = (-100..=100)
            .max_by(|&a, &b| corr(a).total_cmp(&corr(b)))
            .unwrap();
        assert_eq!(best, 0);
        let (amp, phase, off) = crate::harmonic_fit(&t, &y, 2.0 * PI).unwrap();
        assert!((amp - 1.0).abs() < 0.01, "amp {amp}");
        assert!(phase.abs() < 1e-3, "phase {phase}");
        assert!(off.abs() < 1e-3);
        // Pointwise in the interior as well.
        let err = (m..n - m).map(|i| (y[i] - x[i]).abs()).fold(0.0, f64::max);
        assert!(err < 0.01, "err {err}");
    }

    #[test]
    fn filtfilt_attenuates_50hz_by_more_than_40db() {
        let fs = 1200.0;
        let n = 12_000;
        let t: Vec<f64> = (0..n).map(|i| i as f64 / fs).collect();
        let x: Vec<f64> = t
            .iter()
            .map(|&t| (2.0 * PI * t).sin() + (2.0 * PI * 50.0 * t).sin())
            .collect();
        let y = filtfilt(4, 10.0, fs, &x).unwrap();
        let (a50, _, _) = crate::harmonic_fit(&t, &y, 2.0 * PI * 50.0).unwrap();
        let (a1, _, _) = crate::harmonic_fit(&t, &y, 2.0 * PI).unwrap();
        assert!(
            20.0 * a50.log10() < -40.0,
            "50 Hz at {} dB",
            20.0 * a50.log10()
        );
        assert!((a1 - 1.0).abs() < 0.01);
        // Even a 2nd-order filter manages it twice over: |H(50)|² ≈ (10/50)^4.
        let y2 = filtfilt(2, 10.0, fs, &x).unwrap();
        let (a50, _, _) = crate::harmonic_fit(&t, &y2, 2.0 * PI * 50.0).unwrap();
        assert!(20.0 * a50.log10() < -40.0);
    }

    #[test]
    fn filtfilt_constant_and_ramp_edges() {
        let x = vec![2.5; 100];
        let y = filtfilt(3, 5.0, 100.0, &x).unwrap();
        assert!(y.iter().all(|v| (v - 2.5).abs() < 1e-12));
        // A ramp passes unchanged away from the ends (forward lag cancels
        // backward lead); odd reflection keeps the end error small (the
        // residual is the decayed start-up transient of a slow filter).
        let ramp: Vec<f64> = (0..200).map(|i| 0.1 * i as f64).collect();
        let y = filtfilt(2, 5.0, 100.0, &ramp).unwrap();
        let err = |r: std::ops::Range<usize>| r.map(|i| (y[i] - ramp[i]).abs()).fold(0.0, f64::max);
        assert!(err(60..140) < 1e-6, "interior err {}", err(60..140));
        assert!(err(0..200) < 0.05, "edge err {}", err(0..200));
    }

    #[test]
    fn filtfilt_short_signals() {
        assert!(filtfilt(2, 5.0, 100.0, &[]).unwrap().is_empty());
        let y = filtfilt(2, 5.0, 100.0, &[4.0]).unwrap();
        assert_eq!(y.len(), 1);
        assert!((y[0] - 4.0).abs() < 1e-12);
        let y = filtfilt(8, 5.0, 100.0, &[1.0, 2.0, 3.0]).unwrap();
        assert_eq!(y.len(), 3);
        assert!(y.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn filtfilt_rejects_bad_parameters() {
        assert!(matches!(
            filtfilt(0, 5.0, 100.0, &[1.0]),
            Err(DspError::InvalidParameter { name: "order", .. })
        ));
    }

    #[test]
    fn lowpass_errors_name_the_parameter() {
        let name = |r: Result<Butterworth, DspError>| match r {
            Err(DspError::InvalidParameter { name, .. }) => name,
            Ok(_) => "ok",
        };
        assert_eq!(name(Butterworth::lowpass(0, 10.0, 100.0)), "order");
        assert_eq!(name(Butterworth::lowpass(9, 10.0, 100.0)), "order");
        assert_eq!(name(Butterworth::lowpass(2, 50.0, 100.0)), "cutoff_hz");
        assert_eq!(name(Butterworth::lowpass(2, 80.0, 100.0)), "cutoff_hz");
        assert_eq!(name(Butterworth::lowpass(2, f64::NAN, 100.0)), "cutoff_hz");
        assert_eq!(name(Butterworth::lowpass(2, 0.0, 100.0)), "cutoff_hz");
        assert_eq!(name(Butterworth::lowpass(2, -1.0, 100.0)), "cutoff_hz");
        assert_eq!(
            name(Butterworth::lowpass(2, 10.0, -100.0)),
            "sample_rate_hz"
        );
        assert_eq!(
            name(Butterworth::lowpass(2, 10.0, f64::INFINITY)),
            "sample_rate_hz"
        );
        assert_eq!(name(Butterworth::lowpass(8, 49.9, 100.0)), "ok");
        let e = Butterworth::lowpass(9, 10.0, 100.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "invalid parameter `order` = 9: must be in 1..=8"
        );
    }

    #[test]
    fn first_order_lowpass() {
        let mut f = FirstOrderLowpass::new(0.9, 0.1).unwrap();
        assert_eq!(f.value(), 0.0);
        assert!((f.process(1.0) - 0.1).abs() < 1e-15);
        assert!((f.process(1.0) - 0.19).abs() < 1e-15);
        assert!((f.value() - 0.19).abs() < 1e-15);
        f.reset_to(5.0);
        assert_eq!(f.value(), 5.0);
        assert!((f.process(5.0) - 5.0).abs() < 1e-15);

        let mut p = FirstOrderLowpass::new(0.0, 0.01).unwrap();
        assert_eq!(p.process(3.25), 3.25);
        assert_eq!(p.process(-1.5), -1.5);

        let name = |r: Result<FirstOrderLowpass, DspError>| match r {
            Err(DspError::InvalidParameter { name, .. }) => name,
            Ok(_) => "ok",
        };
        assert_eq!(name(FirstOrderLowpass::new(1.0, -0.01)), "dt_s");
        assert_eq!(name(FirstOrderLowpass::new(1.0, 0.0)), "dt_s");
        assert_eq!(name(FirstOrderLowpass::new(1.0, f64::NAN)), "dt_s");
        assert_eq!(name(FirstOrderLowpass::new(-1.0, 0.01)), "time_constant_s");
        assert_eq!(
            name(FirstOrderLowpass::new(f64::NAN, 0.01)),
            "time_constant_s"
        );
    }

    #[test]
    fn serde_round_trip_is_derivable() {
        fn assert_serde<T: Serialize + for<'de> Deserialize<'de>>() {}
        assert_serde::<Biquad>();
        assert_serde::<Butterworth>();
        assert_serde::<FirstOrderLowpass>();
    }
}
