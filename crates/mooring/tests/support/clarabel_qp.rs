//! The allocation QP written out in the tensions `f` (not the allocator's deviation
//! form) and handed to clarabel's interior-point solver: an independent check of
//! both the formulation and the active-set solver, and the speed comparison.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT,
    SolverStatus,
};
use mooring::Allocator;
use physics::Pose;

/// Clarabel's default settings, quiet.
#[allow(dead_code)] // used by the bench
pub fn default_settings() -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .build()
        .unwrap()
}

/// Tight settings for the cross-check.
#[allow(dead_code)] // used by the tests
pub fn tight_settings() -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-12)
        .tol_gap_rel(1e-12)
        .tol_feas(1e-12)
        .tol_ktratio(1e-10)
        .max_iter(500)
        .build()
        .unwrap()
}

/// `min ½·fᵀ(W + ρ·AᵀS²A)·f − (W·f_pre + ρ·AᵀS²·w)ᵀf  s.t.  f_min ≤ f ≤ f_max`.
/// Returns the tensions and clarabel's status.
#[allow(non_snake_case)]
pub fn solve(
    al: &Allocator,
    pose: &Pose,
    w: [f64; 3],
    settings: DefaultSettings<f64>,
) -> (Vec<f64>, SolverStatus) {
    let n = al.winches();
    let p = al.params();
    let a = al.columns(pose);
    let s2 = [1.0, 1.0, 1.0 / (p.moment_arm * p.moment_arm)];
    let weights = p.weights.clone().unwrap_or_else(|| vec![1.0; n]);
    // P: upper triangle, compressed sparse column
    let mut colptr = vec![0];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for j in 0..n {
        for i in 0..=j {
            let mut v: f64 = (0..3).map(|k| s2[k] * a[i][k] * a[j][k]).sum::<f64>() * p.rho;
            if i == j {
                v += weights[i];
            }
            rowval.push(i);
            nzval.push(v);
        }
        colptr.push(rowval.len());
    }
    let P = CscMatrix::new(n, n, colptr, rowval, nzval);
    let q: Vec<f64> = (0..n)
        .map(|i| {
            -weights[i] * p.f_pre - p.rho * (0..3).map(|k| s2[k] * a[i][k] * w[k]).sum::<f64>()
        })
        .collect();
    // f ≤ f_max: [ I] f + s = f_max;  −f ≤ −f_min: [−I] f + s = −f_min;  s ≥ 0
    let colptr: Vec<usize> = (0..=n).map(|j| 2 * j).collect();
    let rowval: Vec<usize> = (0..n).flat_map(|j| [j, n + j]).collect();
    let nzval: Vec<f64> = (0..n).flat_map(|_| [1.0, -1.0]).collect();
    let A = CscMatrix::new(2 * n, n, colptr, rowval, nzval);
    let b: Vec<f64> = (0..n)
        .map(|_| p.f_max)
        .chain((0..n).map(|_| -p.f_min))
        .collect();
    let cones = [NonnegativeConeT(2 * n)];
    let mut solver = DefaultSolver::new(&P, &q, &A, &b, &cones, settings).unwrap();
    solver.solve();
    (solver.solution.x.clone(), solver.solution.status)
}
