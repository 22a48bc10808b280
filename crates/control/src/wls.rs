//! Least-squares estimation, paper section III-3, eq. (13)-(14).

// Index loops mirror the matrix formulas (Cholesky, triangular solves).
#![allow(clippy::needless_range_loop)]

use nalgebra::{DMatrix, DVector, SMatrix, SVector};
use serde::{Deserialize, Serialize};

use crate::error::{invalid, ControlError};

/// Relative condition threshold of the column-scaled `WX` in
/// [`weighted_least_squares`]: `σ_max/σ_min > 1e10` is reported as singular.
pub const WLS_MAX_CONDITION: f64 = 1e10;

/// Condition threshold (1-norm) of the Jacobi-scaled normal matrix in
/// [`NormalEquations::solve`]. Normal equations square the condition of `X`,
/// so `1e12` here corresponds to about `1e6` for the regressor matrix itself.
pub const NE_MAX_CONDITION: f64 = 1e12;

/// Footnote 2's operator `H = ((WX)ᵀ(WX))⁻¹ (WX)ᵀ W`, shape `l × m` for an `m × l`
/// regressor matrix `x`, so that `β = H y` solves paper eq. (14) for any `y`.
///
/// `w = None` means `W = I`. Computed by a thin SVD of the column-scaled `WX`;
/// a zero column or a condition number above [`WLS_MAX_CONDITION`] gives
/// [`ControlError::Singular`]. Allocates: offline / construction-time use only.
pub fn wls_operator(
    x: &DMatrix<f64>,
    w: Option<&DVector<f64>>,
) -> Result<DMatrix<f64>, ControlError> {
    let (m, l) = x.shape();
    if l == 0 {
        return Err(invalid("x", 0.0, "needs at least one column"));
    }
    if m < l {
        return Err(ControlError::TooFewSamples {
            what: "weighted_least_squares",
            needed: l,
            got: m,
        });
    }
    if x.iter().any(|v| !v.is_finite()) {
        return Err(ControlError::NonFinite { name: "x" });
    }
    let wv: DVector<f64> = match w {
        None => DVector::from_element(m, 1.0),
        Some(w) => {
            if w.len() != m {
                return Err(invalid(
                    "w",
                    w.len() as f64,
                    "length must equal the number of rows of x",
                ));
            }
            if let Some(bad) = w.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
                return Err(invalid("w", *bad, "weights must be finite and >= 0"));
            }
            w.clone()
        }
    };
    // A = W X, then scale its columns to unit norm (the condition test is then
    // independent of the units of each regressor).
    let mut a = x.clone();
    for (k, mut row) in a.row_iter_mut().enumerate() {
        row *= wv[k];
    }
    let mut scale = DVector::zeros(l);
    for j in 0..l {
        let n = a.column(j).norm();
        if !(n > 0.0 && n.is_finite()) {
            return Err(ControlError::Singular {
                what: "weighted_least_squares",
                detail: "a column of WX is zero",
            });
        }
        scale[j] = n;
        a.column_mut(j).unscale_mut(n);
    }
    let svd = a.svd(true, true);
    let s = &svd.singular_values;
    let smax = s.max();
    let smin = s.min();
    if !(smin > 0.0 && smax / smin <= WLS_MAX_CONDITION) {
        return Err(ControlError::Singular {
            what: "weighted_least_squares",
            detail: "WX is rank deficient (condition number above 1e10)",
        });
    }
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
        return Err(ControlError::Singular {
            what: "weighted_least_squares",
            detail: "SVD did not converge",
        });
    };
    // pinv(A) = V Σ⁻¹ Uᵀ; H = D⁻¹ pinv(A) W.
    let mut ut = u.transpose(); // l × m
    for i in 0..l {
        let inv = 1.0 / s[i];
        ut.row_mut(i).scale_mut(inv);
    }
    let mut h = vt.transpose() * ut; // l × m
    for i in 0..l {
        h.row_mut(i).unscale_mut(scale[i]);
    }
    for k in 0..m {
        h.column_mut(k).scale_mut(wv[k]);
    }
    if h.iter().any(|v| !v.is_finite()) {
        return Err(ControlError::Singular {
            what: "weighted_least_squares",
            detail: "non-finite solution",
        });
    }
    Ok(h)
}

/// Paper eq. (14), literally: `β = ((WX)ᵀ(WX))⁻¹ (WX)ᵀ W y`.
///
/// Note that, as written, (14) minimises `Σ w_k² r_k²` (the weights multiply the
/// residuals before squaring), not the `Σ w_k r_k²` the paper's text states; this
/// function follows the formula. `w = None` is ordinary least squares (`W = I`).
///
/// Solved by a thin SVD of the column-scaled `WX` (see [`wls_operator`]); rank
/// deficiency (relative condition above [`WLS_MAX_CONDITION`]) gives
/// [`ControlError::Singular`], non-finite data [`ControlError::NonFinite`].
pub fn weighted_least_squares(
    x: &DMatrix<f64>,
    y: &DVector<f64>,
    w: Option<&DVector<f64>>,
) -> Result<DVector<f64>, ControlError> {
    if y.len() != x.nrows() {
        return Err(invalid(
            "y",
            y.len() as f64,
            "length must equal the number of rows of x",
        ));
    }
    if y.iter().any(|v| !v.is_finite()) {
        return Err(ControlError::NonFinite { name: "y" });
    }
    let h = wls_operator(x, w)?;
    Ok(h * y)
}

/// Fixed-size normal equations `(Σ w x xᵀ) β = Σ w x y` for online least squares
/// without allocation: add and remove rows (sliding windows), then solve.
///
/// Here `w` weights the squared residual (`Σ w_k r_k²`), i.e. it is eq. (14) with
/// `W = diag(√w)`. With `w = 1` it is ordinary least squares.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NormalEquations<const P: usize> {
    a: SMatrix<f64, P, P>,
    b: SVector<f64, P>,
    count: usize,
}

impl<const P: usize> Default for NormalEquations<P> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const P: usize> NormalEquations<P> {
    /// Empty normal equations (no rows).
    pub fn new() -> Self {
        NormalEquations {
            a: SMatrix::zeros(),
            b: SVector::zeros(),
            count: 0,
        }
    }

    /// Adds the row `x` with response `y` and weight `w`.
    #[inline]
    pub fn add(&mut self, x: &[f64; P], y: f64, w: f64) {
        self.rank1(x, y, w);
        self.count += 1;
    }

    /// Removes a row previously added with the same `x`, `y`, `w`.
    #[inline]
    pub fn remove(&mut self, x: &[f64; P], y: f64, w: f64) {
        if self.count <= 1 {
            self.clear();
            return;
        }
        self.rank1(x, y, -w);
        self.count -= 1;
    }

    #[inline]
    fn rank1(&mut self, x: &[f64; P], y: f64, w: f64) {
        for j in 0..P {
            let wxj = w * x[j];
            for i in 0..P {
                self.a[(i, j)] += wxj * x[i];
            }
            self.b[j] += wxj * y;
        }
    }

    /// Number of rows currently in the sums.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Entry `(i, j)` of `Σ w x xᵀ` (0 when out of range).
    pub fn xtwx(&self, i: usize, j: usize) -> f64 {
        if i < P && j < P {
            self.a[(i, j)]
        } else {
            0.0
        }
    }

    /// Removes every row.
    pub fn clear(&mut self) {
        self.a.fill(0.0);
        self.b.fill(0.0);
        self.count = 0;
    }

    /// Solves the normal equations by Cholesky on the Jacobi-scaled matrix.
    ///
    /// Fewer than `P` rows gives [`ControlError::TooFewSamples`]; a 1-norm
    /// condition number of the scaled matrix above [`NE_MAX_CONDITION`] (or a
    /// non-positive pivot) gives [`ControlError::Singular`]. No allocation.
    pub fn solve(&self) -> Result<[f64; P], ControlError> {
        const WHAT: &str = "NormalEquations::solve";
        if self.count < P || P == 0 {
            return Err(ControlError::TooFewSamples {
                what: WHAT,
                needed: P.max(1),
                got: self.count,
            });
        }
        let singular = |detail| ControlError::Singular { what: WHAT, detail };
        let mut d = [0.0; P];
        for (i, di) in d.iter_mut().enumerate() {
            let aii = self.a[(i, i)];
            if !(aii > 0.0 && aii.is_finite()) {
                return Err(singular("a regressor column is zero"));
            }
            *di = aii.sqrt();
        }
        // S = D⁻¹ A D⁻¹ (unit diagonal), Cholesky S = L Lᵀ.
        let mut s = [[0.0; P]; P];
        for i in 0..P {
            for j in 0..P {
                s[i][j] = self.a[(i, j)] / (d[i] * d[j]);
            }
        }
        let mut l = [[0.0; P]; P];
        for j in 0..P {
            let mut diag = s[j][j];
            for k in 0..j {
                diag -= l[j][k] * l[j][k];
            }
            if !(diag > 1e-14 && diag.is_finite()) {
                return Err(singular("normal matrix is not positive definite"));
            }
            let ljj = diag.sqrt();
            l[j][j] = ljj;
            for i in (j + 1)..P {
                let mut v = s[i][j];
                for k in 0..j {
                    v -= l[i][k] * l[j][k];
                }
                l[i][j] = v / ljj;
            }
        }
        let chol_solve = |rhs: &[f64; P]| -> [f64; P] {
            let mut z = *rhs;
            for i in 0..P {
                let mut v = z[i];
                for k in 0..i {
                    v -= l[i][k] * z[k];
                }
                z[i] = v / l[i][i];
            }
            for i in (0..P).rev() {
                let mut v = z[i];
                for k in (i + 1)..P {
                    v -= l[k][i] * z[k];
                }
                z[i] = v / l[i][i];
            }
            z
        };
        // 1-norm condition number of S, exactly (P solves; P is small).
        let mut norm_s: f64 = 0.0;
        let mut norm_inv: f64 = 0.0;
        for j in 0..P {
            let mut e = [0.0; P];
            e[j] = 1.0;
            let col = chol_solve(&e);
            norm_inv = norm_inv.max(col.iter().map(|v| v.abs()).sum());
            norm_s = norm_s.max((0..P).map(|i| s[i][j].abs()).sum());
        }
        let cond = norm_s * norm_inv;
        if !(cond.is_finite() && cond <= NE_MAX_CONDITION) {
            return Err(singular("condition number above 1e12"));
        }
        let mut rhs = [0.0; P];
        for i in 0..P {
            rhs[i] = self.b[i] / d[i];
        }
        let mut beta = chol_solve(&rhs);
        for i in 0..P {
            beta[i] /= d[i];
        }
        if beta.iter().any(|v| !v.is_finite()) {
            return Err(singular("non-finite solution"));
        }
        Ok(beta)
    }
}
