//! Basic statistics and harmonic least-squares fitting.

/// Arithmetic mean; 0 for an empty slice.
pub fn mean(x: &[f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    x.iter().sum::<f64>() / x.len() as f64
}

/// Root mean square; 0 for an empty slice.
pub fn rms(x: &[f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

/// Population standard deviation (divides by `n`), computed in two passes;
/// 0 for an empty slice.
pub fn std_dev(x: &[f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    let m = mean(x);
    (x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / x.len() as f64).sqrt()
}

/// Amplitude and phase of the component of `x` at angular frequency `omega`
/// (rad/s), by linear least squares on the basis `[1, sin(ωt), cos(ωt)]`
/// with sample times `t`.
///
/// Returns `(amplitude, phase, offset)` with
/// `x ≈ offset + amplitude * sin(omega * t + phase)`, amplitude ≥ 0 and phase
/// in (−π, π]. Returns `None` if the lengths differ, there are fewer than 3
/// samples, any input is not finite, or the basis is degenerate (e.g.
/// `omega = 0` or all samples at the same phase).
pub fn harmonic_fit(t: &[f64], x: &[f64], omega: f64) -> Option<(f64, f64, f64)> {
    if t.len() != x.len() || t.len() < 3 || !omega.is_finite() {
        return None;
    }
    // Normal equations A^T A p = A^T x, accumulated around the mean of x to
    // reduce cancellation.
    let xm = mean(x);
    let mut m = [[0.0f64; 3]; 3];
    let mut r = [0.0f64; 3];
    for (&ti, &xi) in t.iter().zip(x) {
        if !(ti.is_finite() && xi.is_finite()) {
            return None;
        }
        let (s, c) = (omega * ti).sin_cos();
        let row = [1.0, s, c];
        let xv = xi - xm;
        for i in 0..3 {
            r[i] += row[i] * xv;
            for j in 0..3 {
                m[i][j] += row[i] * row[j];
            }
        }
    }
    let p = solve3(m, r)?;
    let (a, b) = (p[1], p[2]);
    Some((a.hypot(b), b.atan2(a), p[0] + xm))
}

/// Solves the symmetric 3×3 system by Gaussian elimination with partial
/// pivoting; `None` if it is (numerically) singular.
fn solve3(mut m: [[f64; 3]; 3], mut r: [f64; 3]) -> Option<[f64; 3]> {
    let scale = m[0][0].max(m[1][1]).max(m[2][2]);
    if scale.is_nan() || scale <= 0.0 {
        return None;
    }
    let tol = 1e-12 * scale;
    for col in 0..3 {
        let piv = (col..3).max_by(|&a, &b| m[a][col].abs().total_cmp(&m[b][col].abs()))?;
        if m[piv][col].abs() <= tol {
            return None;
        }
        m.swap(col, piv);
        r.swap(col, piv);
        for row in col + 1..3 {
            let f = m[row][col] / m[col][col];
            let pivot_row = m[col];
            for (v, p) in m[row].iter_mut().zip(pivot_row).skip(col) {
                *v -= f * p;
            }
            r[row] -= f * r[col];
        }
    }
    let mut p = [0.0; 3];
    for i in (0..3).rev() {
        let s: f64 = (i + 1..3).map(|k| m[i][k] * p[k]).sum();
        p[i] = (r[i] - s) / m[i][i];
    }
    p.iter().all(|v| v.is_finite()).then_some(p)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn basic_statistics() {
        let x = [2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0];
        assert_eq!(mean(&x), 5.0);
        assert_eq!(std_dev(&x), 2.0);
        assert!((rms(&x) - (232.0f64 / 8.0).sqrt()).abs() < 1e-12);
        assert_eq!(mean(&[]), 0.0);
        assert_eq!(rms(&[]), 0.0);
        assert_eq!(std_dev(&[]), 0.0);
        assert_eq!(std_dev(&[3.0]), 0.0);
        // rms of a sine over whole periods is 1/sqrt(2).
        let s: Vec<f64> = (0..1000)
            .map(|i| (2.0 * PI * i as f64 / 100.0).sin())
            .collect();
        assert!((rms(&s) - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12);
    }

    #[test]
    fn harmonic_fit_recovers_parameters() {
        let omega = 2.0 * PI * 0.7;
        // Non-integer number of periods, non-uniform start.
        let t: Vec<f64> = (0..537).map(|i| 0.3 + i as f64 * 0.013).collect();
        let x: Vec<f64> = t
            .iter()
            .map(|&t| 1.25 + 0.8 * (omega * t - 2.1).sin())
            .collect();
        let (a, p, o) = harmonic_fit(&t, &x, omega).unwrap();
        assert!((a - 0.8).abs() < 1e-10, "{a}");
        assert!((p + 2.1).abs() < 1e-10, "{p}");
        assert!((o - 1.25).abs() < 1e-10, "{o}");
    }

    #[test]
    fn harmonic_fit_rejects_other_frequency_and_noise() {
        let omega = 3.0;
        let t: Vec<f64> = (0..20_000).map(|i| i as f64 * 0.01).collect();
        let mut rng = crate::Rng::new(7);
        let x: Vec<f64> = t
            .iter()
            .map(|&t| 0.5 * (omega * t + 0.4).sin() + 2.0 * (7.3 * t).sin() + 0.1 * rng.normal())
            .collect();
        let (a, p, _) = harmonic_fit(&t, &x, omega).unwrap();
        assert!((a - 0.5).abs() < 0.01, "{a}");
        assert!((p - 0.4).abs() < 0.02, "{p}");
    }

    #[test]
    fn harmonic_fit_degenerate_inputs() {
        let t = [0.0, 1.0, 2.0, 3.0];
        let x = [1.0, 2.0, 3.0, 4.0];
        assert!(harmonic_fit(&t, &x, 0.0).is_none());
        assert!(harmonic_fit(&t, &x[..3], 1.0).is_none());
        assert!(harmonic_fit(&t[..2], &x[..2], 1.0).is_none());
        assert!(harmonic_fit(&t, &x, f64::NAN).is_none());
        assert!(harmonic_fit(&t, &[1.0, f64::NAN, 3.0, 4.0], 1.0).is_none());
        // Sampling exactly at the zeros of sin: sin column vanishes.
        let t: Vec<f64> = (0..10).map(|i| i as f64).collect();
        assert!(harmonic_fit(&t, &t, 2.0 * PI).is_none());
    }
}
