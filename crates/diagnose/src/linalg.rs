//! Small dense symmetric solves for the normal equations of a handful of columns.

/// Solves `A x = b` for symmetric positive (semi-)definite `A` (row-major `n×n`) by
/// Jacobi-scaled Cholesky with a tiny ridge; `None` if it is singular.
pub fn solve_spd(a: &[f64], b: &[f64], n: usize) -> Option<Vec<f64>> {
    if n == 0 {
        return Some(Vec::new());
    }
    let d: Vec<f64> = (0..n)
        .map(|i| {
            let v = a[i * n + i];
            if v > 0.0 && v.is_finite() {
                1.0 / v.sqrt()
            } else {
                0.0
            }
        })
        .collect();
    if d.contains(&0.0) {
        return None;
    }
    let mut l = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let mut s = a[i * n + j] * d[i] * d[j];
            if i == j {
                s += 1e-10;
            }
            for k in 0..j {
                s -= l[i * n + k] * l[j * n + k];
            }
            if i == j {
                if s <= 1e-9 {
                    return None;
                }
                l[i * n + i] = s.sqrt();
            } else {
                l[i * n + j] = s / l[j * n + j];
            }
        }
    }
    let mut y = vec![0.0; n];
    for i in 0..n {
        let mut s = b[i] * d[i];
        for k in 0..i {
            s -= l[i * n + k] * y[k];
        }
        y[i] = s / l[i * n + i];
    }
    let mut x = vec![0.0; n];
    for i in (0..n).rev() {
        let mut s = y[i];
        for k in i + 1..n {
            s -= l[k * n + i] * x[k];
        }
        x[i] = s / l[i * n + i];
    }
    Some(x.iter().zip(&d).map(|(x, d)| x * d).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_scaled_system_and_refuses_a_singular_one() {
        let a = [4.0, 2e3, 2e3, 2e6 + 1e6];
        let x = solve_spd(&a, &[6.0, 5e6], 2).unwrap();
        // 4x + 2000y = 6, 2000x + 3e6 y = 5e6 → det 8e6, x = −1247.75, y = 2.4985
        assert!(
            (x[1] - 2.4985).abs() < 1e-6 && (x[0] + 1247.75).abs() < 1e-3,
            "{x:?}"
        );
        assert!(solve_spd(&[1.0, 1.0, 1.0, 1.0], &[1.0, 1.0], 2).is_none());
    }
}
