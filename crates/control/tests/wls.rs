#![allow(clippy::needless_range_loop)] // index loops compare coefficient vectors
mod common;
use common::assert_close;
use control::{weighted_least_squares, ControlError, NormalEquations};
use nalgebra::{DMatrix, DVector};

fn three_points() -> (DMatrix<f64>, DVector<f64>) {
    let x = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 1.0, 1.0, 1.0, 2.0]);
    let y = DVector::from_column_slice(&[1.0, 2.0, 4.0]);
    (x, y)
}

#[test]
fn eq14_ordinary_three_points_by_hand() {
    // x̄ = 1, ȳ = 7/3, Sxy = 3, Sxx = 2 → β1 = 3/2, β0 = 7/3 − 3/2 = 5/6.
    let (x, y) = three_points();
    let b = weighted_least_squares(&x, &y, None).unwrap();
    assert_close(b[0], 5.0 / 6.0, 1e-12, "beta0");
    assert_close(b[1], 1.5, 1e-12, "beta1");
}

#[test]
fn eq14_weighted_three_points_by_hand_squares_the_weights() {
    // w = [1, 2, 1]; (14) as printed weights the squared residuals by w² = [1, 4, 1]:
    // x̄ = 6/6 = 1, ȳ = (1 + 8 + 4)/6 = 13/6, Sxy = 7/6 + 11/6 = 3, Sxx = 2
    // → β1 = 3/2, β0 = 13/6 − 3/2 = 2/3 (Σ w r² would give 3/4).
    let (x, y) = three_points();
    let w = DVector::from_column_slice(&[1.0, 2.0, 1.0]);
    let b = weighted_least_squares(&x, &y, Some(&w)).unwrap();
    assert_close(b[0], 2.0 / 3.0, 1e-12, "beta0");
    assert_close(b[1], 1.5, 1e-12, "beta1");
}

#[test]
fn eq14_recovers_coefficients_under_noise() {
    // m = 2000, x ~ U(0,1), σ = 0.01: the standard error of a slope is about
    // σ/√(m·var x) = 0.01/√(2000/12) ≈ 8e-4, so 5e-3 is > 6σ.
    let mut rng = dsp::Rng::new(7);
    let m = 2000;
    let mut x = DMatrix::zeros(m, 3);
    let mut y = DVector::zeros(m);
    let mut w = DVector::zeros(m);
    for k in 0..m {
        let (a, b) = (rng.uniform(), rng.uniform());
        x[(k, 0)] = 1.0;
        x[(k, 1)] = a;
        x[(k, 2)] = b;
        y[k] = 1.5 + 2.0 * a - 0.7 * b + 0.01 * rng.normal();
        w[k] = 0.5 + rng.uniform();
    }
    for wopt in [None, Some(&w)] {
        let beta = weighted_least_squares(&x, &y, wopt).unwrap();
        assert_close(beta[0], 1.5, 5e-3, "beta0");
        assert_close(beta[1], 2.0, 5e-3, "beta1");
        assert_close(beta[2], -0.7, 5e-3, "beta2");
    }
    // The online normal equations agree with the batch solve.
    let mut ne = NormalEquations::<3>::new();
    for k in 0..m {
        ne.add(&[1.0, x[(k, 1)], x[(k, 2)]], y[k], 1.0);
    }
    let b_ne = ne.solve().unwrap();
    let b = weighted_least_squares(&x, &y, None).unwrap();
    for i in 0..3 {
        assert_close(b_ne[i], b[i], 1e-9, "normal equations vs batch");
    }
}

#[test]
fn singular_regressions_are_reported() {
    let x = DMatrix::from_row_slice(3, 2, &[1.0, 1.0, 1.0, 1.0, 1.0, 1.0]);
    let y = DVector::from_column_slice(&[1.0, 2.0, 3.0]);
    assert!(matches!(
        weighted_least_squares(&x, &y, None),
        Err(ControlError::Singular { .. })
    ));
    let z = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 1.0, 0.0, 1.0, 0.0]);
    assert!(matches!(
        weighted_least_squares(&z, &y, None),
        Err(ControlError::Singular { .. })
    ));
    let mut ne = NormalEquations::<2>::new();
    for _ in 0..10 {
        ne.add(&[1.0, 2.0], 1.0, 1.0);
    }
    assert!(matches!(ne.solve(), Err(ControlError::Singular { .. })));
    let mut few = NormalEquations::<3>::new();
    few.add(&[1.0, 2.0, 3.0], 1.0, 1.0);
    assert_eq!(
        few.solve(),
        Err(ControlError::TooFewSamples {
            what: "NormalEquations::solve",
            needed: 3,
            got: 1
        })
    );
}

#[test]
fn bad_inputs_name_the_parameter() {
    let (x, y) = three_points();
    let mut xn = x.clone();
    xn[(1, 1)] = f64::NAN;
    assert_eq!(
        weighted_least_squares(&xn, &y, None),
        Err(ControlError::NonFinite { name: "x" })
    );
    let mut yn = y.clone();
    yn[0] = f64::INFINITY;
    assert_eq!(
        weighted_least_squares(&x, &yn, None),
        Err(ControlError::NonFinite { name: "y" })
    );
    let wneg = DVector::from_column_slice(&[1.0, -1.0, 1.0]);
    assert_eq!(
        common::invalid_name(weighted_least_squares(&x, &y, Some(&wneg)).unwrap_err()),
        "w"
    );
    let short = DVector::from_column_slice(&[1.0, 2.0]);
    assert_eq!(
        common::invalid_name(weighted_least_squares(&x, &short, None).unwrap_err()),
        "y"
    );
    let one = DMatrix::from_row_slice(1, 2, &[1.0, 2.0]);
    assert!(matches!(
        weighted_least_squares(&one, &DVector::from_element(1, 1.0), None),
        Err(ControlError::TooFewSamples {
            needed: 2,
            got: 1,
            ..
        })
    ));
}

#[test]
fn normal_equations_sliding_window_add_remove() {
    let mut a = NormalEquations::<2>::new();
    let mut b = NormalEquations::<2>::new();
    for k in 0..50 {
        let x = k as f64 * 0.1;
        a.add(&[1.0, x], 3.0 - 2.0 * x, 1.0);
        if k >= 10 {
            b.add(&[1.0, x], 3.0 - 2.0 * x, 1.0);
        }
    }
    for k in 0..10 {
        let x = k as f64 * 0.1;
        a.remove(&[1.0, x], 3.0 - 2.0 * x, 1.0);
    }
    assert_eq!(a.count(), 40);
    let (sa, sb) = (a.solve().unwrap(), b.solve().unwrap());
    assert_close(sa[0], 3.0, 1e-9, "intercept");
    assert_close(sa[1], -2.0, 1e-9, "slope");
    assert_close(sa[0], sb[0], 1e-9, "same as fresh");
    a.clear();
    assert_eq!(a.count(), 0);
}
