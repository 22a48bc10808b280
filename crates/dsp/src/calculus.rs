//! Finite-difference derivatives of uniformly sampled signals.

fn bad_dt(dt: f64) -> bool {
    !(dt.is_finite() && dt > 0.0)
}

/// First derivative of `x` sampled every `dt` seconds.
///
/// Central differences `(x[i+1] - x[i-1]) / (2 dt)` in the interior and
/// second-order one-sided differences at the ends, so the result is exact for
/// quadratics everywhere. The result always has the length of `x`:
/// fewer than 2 samples give zeros, exactly 2 give the forward difference
/// twice. A `dt` that is not finite and positive gives all-NaN output (never
/// a panic).
pub fn derivative(x: &[f64], dt: f64) -> Vec<f64> {
    let n = x.len();
    if n < 2 {
        return vec![0.0; n];
    }
    if bad_dt(dt) {
        return vec![f64::NAN; n];
    }
    if n == 2 {
        let d = (x[1] - x[0]) / dt;
        return vec![d, d];
    }
    let h2 = 2.0 * dt;
    let mut d = Vec::with_capacity(n);
    d.push((-3.0 * x[0] + 4.0 * x[1] - x[2]) / h2);
    d.extend(x.windows(3).map(|w| (w[2] - w[0]) / h2));
    d.push((3.0 * x[n - 1] - 4.0 * x[n - 2] + x[n - 3]) / h2);
    d
}

/// Second derivative of `x` sampled every `dt` seconds.
///
/// Central differences `(x[i+1] - 2 x[i] + x[i-1]) / dt²` in the interior;
/// the first and last values are copied from their neighbours. Fewer than 3
/// samples give zeros of the same length; a `dt` that is not finite and
/// positive gives all-NaN output.
pub fn second_derivative(x: &[f64], dt: f64) -> Vec<f64> {
    let n = x.len();
    if n < 3 {
        return vec![0.0; n];
    }
    if bad_dt(dt) {
        return vec![f64::NAN; n];
    }
    let h2 = dt * dt;
    let mut d = Vec::with_capacity(n);
    d.push(0.0);
    d.extend(x.windows(3).map(|w| (w[2] - 2.0 * w[1] + w[0]) / h2));
    d.push(d[n - 2]);
    d[0] = d[1];
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad(t: f64) -> f64 {
        3.0 * t * t - 2.0 * t + 0.5
    }

    #[test]
    fn derivative_exact_on_quadratic() {
        let dt = 0.05;
        let x: Vec<f64> = (0..40).map(|i| quad(i as f64 * dt)).collect();
        let d = derivative(&x, dt);
        assert_eq!(d.len(), x.len());
        for (i, v) in d.iter().enumerate() {
            let want = 6.0 * i as f64 * dt - 2.0;
            assert!((v - want).abs() < 1e-10, "i={i}: {v} vs {want}");
        }
        let dd = second_derivative(&x, dt);
        assert_eq!(dd.len(), x.len());
        for v in &dd {
            assert!((v - 6.0).abs() < 1e-8, "{v}");
        }
    }

    #[test]
    fn derivative_of_sine() {
        let dt = 1e-3;
        let x: Vec<f64> = (0..1000).map(|i| (i as f64 * dt).sin()).collect();
        let d = derivative(&x, dt);
        for (i, v) in d.iter().enumerate() {
            assert!((v - (i as f64 * dt).cos()).abs() < 1e-6);
        }
    }

    #[test]
    fn second_derivative_ends_copied() {
        let x = [0.0, 1.0, 4.0, 9.0, 17.0];
        let d = second_derivative(&x, 1.0);
        assert_eq!(d, vec![2.0, 2.0, 2.0, 3.0, 3.0]);
    }

    #[test]
    fn short_and_degenerate_inputs() {
        assert!(derivative(&[], 0.1).is_empty());
        assert_eq!(derivative(&[3.0], 0.1), vec![0.0]);
        assert_eq!(derivative(&[1.0, 2.0], 0.5), vec![2.0, 2.0]);
        assert_eq!(second_derivative(&[1.0, 2.0], 0.5), vec![0.0, 0.0]);
        assert!(derivative(&[1.0, 2.0, 3.0], -0.1)
            .iter()
            .all(|v| v.is_nan()));
        assert!(derivative(&[1.0, 2.0, 3.0], 0.0).iter().all(|v| v.is_nan()));
        assert!(second_derivative(&[1.0, 2.0, 3.0], f64::NAN)
            .iter()
            .all(|v| v.is_nan()));
    }
}
