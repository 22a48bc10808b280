//! "Nice" axis ticks and number formatting.

/// Tick values in `[lo, hi]` spaced by 1, 2 or 5 × 10^k, the smallest such
/// step giving at most `max_ticks` intervals over the range.
///
/// Returns an empty vector for a non-finite or empty range. Values are
/// computed as integer multiples of the step (no accumulated rounding), and
/// values within rounding of zero are exactly 0.
pub fn nice_ticks(lo: f64, hi: f64, max_ticks: usize) -> Vec<f64> {
    let step = nice_step(lo, hi, max_ticks);
    if step == 0.0 {
        return Vec::new();
    }
    let (lo, hi) = (lo.min(hi), lo.max(hi));
    let eps = step * 1e-9;
    let k0 = ((lo - eps) / step).ceil();
    let k1 = ((hi + eps) / step).floor();
    if !(k0.is_finite() && k1.is_finite()) || k1 - k0 > 1000.0 {
        return Vec::new();
    }
    let mut out = Vec::new();
    let mut k = k0;
    while k <= k1 {
        let v = k * step;
        out.push(if v.abs() < eps { 0.0 } else { v });
        k += 1.0;
    }
    out
}

/// The tick step [`nice_ticks`] uses (0 if the range is empty or not finite).
pub fn nice_step(lo: f64, hi: f64, max_ticks: usize) -> f64 {
    let span = (hi - lo).abs();
    if !(span.is_finite() && span > 0.0) {
        return 0.0;
    }
    let target = max_ticks.max(1) as f64;
    let raw = span / target;
    let mag = 10f64.powf(raw.log10().floor());
    for m in [1.0, 2.0, 5.0, 10.0] {
        let step = m * mag;
        if span / step <= target * (1.0 + 1e-9) {
            return step;
        }
    }
    10.0 * mag
}

/// Formats a tick value with just enough digits to distinguish ticks spaced
/// by `step`; switches to exponent notation for very large or very small
/// magnitudes.
pub fn format_tick(v: f64, step: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    let v = if v == 0.0 { 0.0 } else { v }; // no "-0"
    let step = step.abs();
    let a = v.abs();
    if a >= 1e6 || (step > 0.0 && step < 1e-5) || (step == 0.0 && a < 1e-4) {
        if v == 0.0 {
            return "0".into();
        }
        // Mantissa digits needed to resolve `step` at this value's exponent.
        let digits = if step > 0.0 {
            let exp = a.log10().floor();
            (-(step / 10f64.powf(exp)).log10() - 1e-9)
                .ceil()
                .clamp(0.0, 15.0) as usize
        } else {
            3
        };
        return format!("{:.*e}", digits, v);
    }
    let decimals = if step > 0.0 {
        (-step.log10() - 1e-9).ceil().clamp(0.0, 10.0) as usize
    } else {
        3
    };
    format!("{:.*}", decimals, v)
}

/// Formats a pixel coordinate with one decimal, dropping a trailing `.0`.
pub(crate) fn px(v: f64, out: &mut String) {
    use std::fmt::Write;
    let v = if v.is_finite() {
        v.clamp(-1e6, 1e6)
    } else {
        0.0
    };
    let r = (v * 10.0).round() as i64;
    let (sign, a) = if r < 0 { ("-", -r) } else { ("", r) };
    if a % 10 == 0 {
        let _ = write!(out, "{sign}{}", a / 10);
    } else {
        let _ = write!(out, "{sign}{}.{}", a / 10, a % 10);
    }
}

/// [`px`] into a fresh string.
pub(crate) fn pxs(v: f64) -> String {
    let mut s = String::new();
    px(v, &mut s);
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_for_0_to_7_3() {
        assert_eq!(nice_ticks(0.0, 7.3, 6), vec![0.0, 2.0, 4.0, 6.0]);
        assert_eq!(
            nice_ticks(0.0, 7.3, 8),
            vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]
        );
    }

    #[test]
    fn ticks_are_round_multiples() {
        assert_eq!(nice_ticks(-1.3, 1.3, 6), vec![-1.0, -0.5, 0.0, 0.5, 1.0]);
        assert_eq!(
            nice_ticks(0.0, 100.0, 5),
            vec![0.0, 20.0, 40.0, 60.0, 80.0, 100.0]
        );
        assert_eq!(
            nice_ticks(1234.0, 1290.0, 6),
            vec![1240.0, 1250.0, 1260.0, 1270.0, 1280.0, 1290.0]
        );
        assert_eq!(nice_ticks(1234.0, 1290.0, 4), vec![1240.0, 1260.0, 1280.0]);
        let t = nice_ticks(0.0, 0.3, 6);
        assert_eq!(t.len(), 7);
        assert!((t[3] - 0.15).abs() < 1e-15 && t[0] == 0.0);
        // Reversed bounds behave like sorted ones.
        assert_eq!(nice_ticks(7.3, 0.0, 6), vec![0.0, 2.0, 4.0, 6.0]);
        for (lo, hi) in [
            (-3.7e-4, 9.1e-3),
            (12.0, 13.0),
            (-5e7, 2e8),
            (0.001, 0.0011),
        ] {
            let t = nice_ticks(lo, hi, 7);
            let step = nice_step(lo, hi, 7);
            let mant = step / 10f64.powf(step.log10().floor());
            assert!(
                [1.0, 2.0, 5.0].iter().any(|m| (mant - m).abs() < 1e-9),
                "{step}"
            );
            assert!((2..=8).contains(&t.len()), "{lo}..{hi}: {t:?}");
            assert!(t.iter().all(|&v| v >= lo - 1e-12 && v <= hi + 1e-12));
        }
    }

    #[test]
    fn degenerate_ranges_give_no_ticks() {
        assert!(nice_ticks(1.0, 1.0, 5).is_empty());
        assert!(nice_ticks(f64::NAN, 1.0, 5).is_empty());
        assert!(nice_ticks(0.0, f64::INFINITY, 5).is_empty());
        assert_eq!(nice_step(0.0, 0.0, 5), 0.0);
    }

    #[test]
    fn tick_labels() {
        assert_eq!(format_tick(0.0, 0.5), "0.0");
        assert_eq!(format_tick(0.0, 2.0), "0");
        assert_eq!(format_tick(-0.0, 0.1), "0.0");
        assert_eq!(format_tick(0.0, 1e-6), "0");
        assert_eq!(format_tick(2.0, 2.0), "2");
        assert_eq!(format_tick(-0.5, 0.5), "-0.5");
        assert_eq!(format_tick(0.15, 0.05), "0.15");
        assert_eq!(format_tick(1260.0, 20.0), "1260");
        assert_eq!(format_tick(1.5e6, 5e5), "1.5e6");
        assert_eq!(format_tick(2e6, 2e5), "2.0e6");
        assert_eq!(format_tick(2e-6, 1e-6), "2e-6");
        assert_eq!(format_tick(-5e-7, 5e-7), "-5e-7");
        assert_eq!(format_tick(1.2e7, 2e5), "1.20e7");
    }

    #[test]
    fn pixel_formatting() {
        assert_eq!(pxs(12.0), "12");
        assert_eq!(pxs(12.34), "12.3");
        assert_eq!(pxs(-0.04), "0");
        assert_eq!(pxs(-3.45), "-3.5");
        assert_eq!(pxs(f64::NAN), "0");
        assert_eq!(pxs(1e300), "1000000");
    }
}
