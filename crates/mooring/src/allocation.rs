//! Force allocation: the cable tensions `f_c` (one per winch) that apply the
//! reference wrench `w_ref` within the tension box.
//!
//! With `A(pose)` the 3×N allocation matrix (column `i` is
//! [`physics::CableGeometry::wrench_per_newton`] of cable `i`, exactly
//! [`physics::allocation_matrix`]), the allocator always solves the one strictly
//! convex QP
//!
//! ```text
//! min_f  ½·Σ_i W_i·(f_i − f_pre)²  +  ½·ρ·‖S·(A·f − w_ref)‖²    s.t.  f_min ≤ f_i ≤ f_max
//! ```
//!
//! with `S = diag(1, 1, 1/moment_arm)` putting the yaw moment residual in newtons, so
//! that `ρ` is a dimensionless ratio. There is no switching between a hard and a
//! soft formulation: the minimiser of a strictly convex QP is unique and Lipschitz
//! continuous in `(w_ref, A)`, so `f_c` is continuous in `w_ref` and the pose.
//! When `w_ref` is reachable inside the box, the residual is of order
//! `|f − f_pre| / (ρ·σ²)` (`σ` a singular value of `S·A`), well below `tol` for
//! `ρ = 10⁶`; when it is not, the same QP returns the in-box tensions of least
//! weighted residual, [`Allocation::feasible`] is false and
//! [`Allocation::saturation`] names the winches held at a bound.
//!
//! The QP is solved exactly by the active-set method of [`crate::boxqp`]: no
//! allocation, no tolerance-dependent interior point, same inputs → same bits, about
//! a microsecond for N = 8 (`cargo bench -p mooring`).

use crate::boxqp::{Bound, BoxQp, MAX_N};
use crate::error::{finite, non_negative, positive, AllocationError, ConfigError, Winches};
use physics::{CableGeometry, Pose};
use serde::{Deserialize, Serialize};
use std::fmt;

/// Most winches an allocator drives.
pub const MAX_CABLES: usize = MAX_N;

/// Tension limits and the allocation's weights, under `[allocation]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AllocationParams {
    /// Least cable tension [N] (a cable must never go slack).
    pub f_min: f64,
    /// Greatest cable tension [N].
    pub f_max: f64,
    /// Preferred tension (pretension) `f_pre` [N], in `[f_min, f_max]`.
    pub f_pre: f64,
    /// Per-winch weights `W_i > 0` of the deviation from `f_pre`; all 1 when absent.
    /// Length: the number of winches.
    pub weights: Option<Vec<f64>>,
    /// Weight `ρ` of the wrench residual relative to the tension deviation
    /// (dimensionless; 10⁴–10⁶).
    pub rho: f64,
    /// Length [m] dividing the yaw moment residual, so that it counts in newtons
    /// (about the fairleads' distance from the body origin).
    pub moment_arm: f64,
    /// Time constant of the second-order low pass on `w_ref` [s] (two first-order
    /// stages of `smoothing_time / 2` each); 0 for none.
    pub smoothing_time: f64,
    /// Largest rate of change of each `f_c` [N/s].
    pub rate_limit: f64,
    /// Feasibility tolerance on `‖S·(A·f − w_ref)‖` [N].
    pub tol: f64,
}

impl AllocationParams {
    /// Lab defaults: `f_min = 2 N`, `f_max = 15 N`, `f_pre = 8 N`, unit weights,
    /// `ρ = 10⁶`, `moment_arm = 0.35 m`, `smoothing_time = 0.02 s`,
    /// `rate_limit = 40 N/s`, `tol = 0.01 N`.
    pub fn lab() -> Self {
        AllocationParams {
            f_min: 2.0,
            f_max: 15.0,
            f_pre: 8.0,
            weights: None,
            rho: 1e6,
            moment_arm: 0.35,
            smoothing_time: 0.02,
            rate_limit: 40.0,
            tol: 0.01,
        }
    }

    /// Checks every entry; errors name the dotted key (`allocation.…`).
    pub fn validate(&self) -> Result<(), ConfigError> {
        non_negative(|| "allocation.f_min".into(), self.f_min)?;
        finite(|| "allocation.f_max".into(), self.f_max)?;
        if !(self.f_max > self.f_min) {
            return Err(ConfigError::Invalid {
                key: "allocation.f_max".into(),
                value: self.f_max,
                reason: "must be > allocation.f_min",
            });
        }
        finite(|| "allocation.f_pre".into(), self.f_pre)?;
        if !(self.f_pre >= self.f_min && self.f_pre <= self.f_max) {
            return Err(ConfigError::Invalid {
                key: "allocation.f_pre".into(),
                value: self.f_pre,
                reason: "must lie in [allocation.f_min, allocation.f_max]",
            });
        }
        if let Some(w) = &self.weights {
            for (i, v) in w.iter().enumerate() {
                positive(|| format!("allocation.weights[{i}]"), *v)?;
            }
        }
        positive(|| "allocation.rho".into(), self.rho)?;
        positive(|| "allocation.moment_arm".into(), self.moment_arm)?;
        non_negative(|| "allocation.smoothing_time".into(), self.smoothing_time)?;
        if !(self.rate_limit > 0.0) {
            return Err(ConfigError::Invalid {
                key: "allocation.rate_limit".into(),
                value: self.rate_limit,
                reason: "must be > 0 (inf for none)",
            });
        }
        positive(|| "allocation.tol".into(), self.tol)
    }

    /// [`Self::validate`], and that the weights (if given) and the cables match.
    pub fn validate_for(&self, cables: &[CableGeometry]) -> Result<(), ConfigError> {
        self.validate()?;
        if cables.is_empty() || cables.len() > MAX_CABLES {
            return Err(ConfigError::Shape {
                key: "cables".into(),
                reason: format!("{} cables; 1 to {MAX_CABLES} are supported", cables.len()),
            });
        }
        for (i, c) in cables.iter().enumerate() {
            for v in c.anchor.iter().chain(&c.fairlead) {
                finite(|| format!("cables[{i}]"), *v)?;
            }
        }
        if let Some(w) = &self.weights {
            if w.len() != cables.len() {
                return Err(ConfigError::Shape {
                    key: "allocation.weights".into(),
                    reason: format!("{} weights for {} winches", w.len(), cables.len()),
                });
            }
        }
        Ok(())
    }
}

impl Default for AllocationParams {
    fn default() -> Self {
        Self::lab()
    }
}

/// Which winches the allocation holds at a bound: bit `i` is winch `i`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Saturation {
    /// Winches at `f_min`.
    pub at_min: u16,
    /// Winches at `f_max`.
    pub at_max: u16,
}

impl Saturation {
    /// No winch at a bound.
    pub fn is_empty(&self) -> bool {
        self.at_min == 0 && self.at_max == 0
    }

    /// Whether winch `i` is at `f_min`.
    pub fn is_at_min(&self, i: usize) -> bool {
        i < 16 && self.at_min & (1 << i) != 0
    }

    /// Whether winch `i` is at `f_max`.
    pub fn is_at_max(&self, i: usize) -> bool {
        i < 16 && self.at_max & (1 << i) != 0
    }
}

/// `winch 1 at f_max; winches 0, 3 at f_min`, or `no winch at a bound`.
impl fmt::Display for Saturation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_empty() {
            return f.write_str("no winch at a bound");
        }
        let part = |f: &mut fmt::Formatter<'_>, mask: u16, bound: &str, sep: bool| {
            if mask == 0 {
                return Ok(sep);
            }
            if sep {
                f.write_str("; ")?;
            }
            let noun = if mask.count_ones() == 1 {
                "winch"
            } else {
                "winches"
            };
            write!(f, "{noun} {} at {bound}", Winches(mask))?;
            Ok(true)
        };
        let sep = part(f, self.at_max, "f_max", false)?;
        part(f, self.at_min, "f_min", sep)?;
        Ok(())
    }
}

/// The result of one allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Allocation {
    /// Cable tensions [N]; entries from `winches` on are 0.
    pub tensions: [f64; MAX_CABLES],
    /// Number of winches.
    pub winches: usize,
    /// The wrench the tensions apply, `A·f` (surge [N], sway [N], yaw [N·m]).
    pub applied: [f64; 3],
    /// `A·f − w_ref`.
    pub residual: [f64; 3],
    /// `‖S·(A·f − w_ref)‖` [N].
    pub residual_norm: f64,
    /// `residual_norm ≤ tol` (and the solver converged).
    pub feasible: bool,
    /// The winches held at a bound.
    pub saturation: Saturation,
    /// Active-set iterations.
    pub iterations: u32,
    /// Whether the QP solver met its optimality conditions (always, in the tests).
    pub converged: bool,
}

impl Allocation {
    /// The tensions, one per winch.
    pub fn f_c(&self) -> &[f64] {
        &self.tensions[..self.winches]
    }
}

/// The allocator of a fixed set of cables: validated once, then
/// [`Allocator::allocate`] per cycle (no allocation, no panics).
#[derive(Debug, Clone)]
pub struct Allocator {
    params: AllocationParams,
    cables: [CableGeometry; MAX_CABLES],
    n: usize,
    weights: [f64; MAX_CABLES],
}

impl Allocator {
    /// Validates `params` against `cables` (1 to [`MAX_CABLES`]).
    pub fn new(params: &AllocationParams, cables: &[CableGeometry]) -> Result<Self, ConfigError> {
        params.validate_for(cables)?;
        let none = CableGeometry {
            anchor: [0.0; 2],
            fairlead: [0.0; 2],
        };
        let mut c = [none; MAX_CABLES];
        c[..cables.len()].copy_from_slice(cables);
        let mut weights = [1.0; MAX_CABLES];
        if let Some(w) = &params.weights {
            weights[..w.len()].copy_from_slice(w);
        }
        Ok(Allocator {
            params: params.clone(),
            cables: c,
            n: cables.len(),
            weights,
        })
    }

    /// Number of winches.
    pub fn winches(&self) -> usize {
        self.n
    }

    /// The parameters.
    pub fn params(&self) -> &AllocationParams {
        &self.params
    }

    /// The cables.
    pub fn cables(&self) -> &[CableGeometry] {
        &self.cables[..self.n]
    }

    /// The allocation matrix `A(pose)`, column `i` for winch `i`: the columns of
    /// [`physics::allocation_matrix`], without its `Vec`.
    pub fn columns(&self, pose: &Pose) -> [[f64; 3]; MAX_CABLES] {
        let mut a = [[0.0; 3]; MAX_CABLES];
        for (col, c) in a.iter_mut().zip(self.cables()) {
            *col = c.wrench_per_newton(pose);
        }
        a
    }

    /// The wrench `A(pose)·f` of tensions `f` (one per winch).
    pub fn wrench(&self, pose: &Pose, f: &[f64]) -> [f64; 3] {
        Self::apply(&self.columns(pose), f)
    }

    fn apply(a: &[[f64; 3]; MAX_CABLES], f: &[f64]) -> [f64; 3] {
        let mut w = [0.0; 3];
        for (col, fi) in a.iter().zip(f) {
            for j in 0..3 {
                w[j] += col[j] * fi;
            }
        }
        w
    }

    /// `‖S·r‖`: the residual norm with the moment divided by `moment_arm` [N].
    pub fn residual_norm(&self, r: [f64; 3]) -> f64 {
        let m = r[2] / self.params.moment_arm;
        (r[0] * r[0] + r[1] * r[1] + m * m).sqrt()
    }

    /// The tensions that apply `w_ref` at `pose`: the QP of the module documentation.
    /// A pure function of its inputs.
    pub fn allocate(&self, pose: &Pose, w_ref: [f64; 3]) -> Result<Allocation, AllocationError> {
        if !(pose.x.is_finite() && pose.y.is_finite() && pose.psi.is_finite())
            || w_ref.iter().any(|v| !v.is_finite())
        {
            return Err(AllocationError::NonFiniteInput);
        }
        let n = self.n;
        let p = &self.params;
        let a = self.columns(pose);
        let s = [1.0, 1.0, 1.0 / p.moment_arm];
        let mut sa = [[0.0; 3]; MAX_CABLES];
        for i in 0..n {
            for j in 0..3 {
                sa[i][j] = s[j] * a[i][j];
            }
        }
        // in the deviation δ = f − f_pre, so that rounding scales with |δ|, not |f|:
        // min ½·Σ W_i·δ_i² + ½·ρ·‖S·A·δ − r₀‖², r₀ = S·(w_ref − A·f_pre)
        let mut r0 = [0.0; 3];
        for j in 0..3 {
            let mut af = 0.0;
            for col in &a[..n] {
                af += col[j] * p.f_pre;
            }
            r0[j] = s[j] * (w_ref[j] - af);
        }
        let mut qp = BoxQp {
            n,
            p: [[0.0; MAX_N]; MAX_N],
            q: [0.0; MAX_N],
            lo: [p.f_min - p.f_pre; MAX_N],
            hi: [p.f_max - p.f_pre; MAX_N],
        };
        for i in 0..n {
            for k in 0..=i {
                let d = sa[i][0] * sa[k][0] + sa[i][1] * sa[k][1] + sa[i][2] * sa[k][2];
                qp.p[i][k] = p.rho * d;
                qp.p[k][i] = qp.p[i][k];
            }
            qp.p[i][i] += self.weights[i];
            let d = sa[i][0] * r0[0] + sa[i][1] * r0[1] + sa[i][2] * r0[2];
            qp.q[i] = -p.rho * d;
        }
        let sol = qp.solve(&[0.0; MAX_N]);
        let mut tensions = [0.0; MAX_CABLES];
        let mut saturation = Saturation::default();
        for i in 0..n {
            // a held bound is the bound itself, bit for bit
            tensions[i] = match sol.state[i] {
                Bound::Lower => {
                    saturation.at_min |= 1 << i;
                    p.f_min
                }
                Bound::Upper => {
                    saturation.at_max |= 1 << i;
                    p.f_max
                }
                Bound::Free => (p.f_pre + sol.x[i]).clamp(p.f_min, p.f_max),
            };
        }
        let applied = Self::apply(&a, &tensions[..n]);
        let residual = [0, 1, 2].map(|j| applied[j] - w_ref[j]);
        let residual_norm = self.residual_norm(residual);
        Ok(Allocation {
            tensions,
            winches: n,
            applied,
            residual,
            residual_norm,
            feasible: sol.converged && residual_norm <= p.tol,
            saturation,
            iterations: sol.iterations,
            converged: sol.converged,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::{eight, square};

    fn allocator(cables: &[CableGeometry]) -> Allocator {
        Allocator::new(&AllocationParams::lab(), cables).unwrap()
    }

    #[test]
    fn columns_are_the_physics_allocation_matrix() {
        let al = allocator(&eight());
        let pose = Pose {
            x: 0.1,
            y: -0.2,
            psi: 0.3,
        };
        let a = al.columns(&pose);
        let b = physics::allocation_matrix(&pose, &eight());
        for i in 0..8 {
            for j in 0..3 {
                assert_eq!(a[i][j].to_bits(), b[i][j].to_bits());
            }
        }
    }

    #[test]
    fn symmetric_square_at_rest_gives_the_pretension() {
        let al = allocator(&square());
        let r = al.allocate(&Pose::default(), [0.0; 3]).unwrap();
        assert!(r.feasible && r.saturation.is_empty());
        // exactly: the QP is solved in the deviation from f_pre
        assert_eq!(r.f_c(), &[8.0; 4]);
        assert!(r.residual_norm < 1e-12);
    }

    #[test]
    fn feasible_wrenches_are_reproduced_within_bounds() {
        for cables in [square(), eight()] {
            let al = allocator(&cables);
            for (pose, w) in [
                (Pose::default(), [3.0, 0.0, 0.0]),
                (Pose::default(), [-2.0, 4.0, 0.0]),
                (
                    Pose {
                        x: 0.1,
                        y: 0.05,
                        psi: 0.05,
                    },
                    [-2.5, -1.0, -0.4],
                ),
                (
                    Pose {
                        x: -0.2,
                        y: 0.1,
                        psi: -0.1,
                    },
                    [5.0, -2.0, 0.8],
                ),
            ] {
                let r = al.allocate(&pose, w).unwrap();
                assert!(r.feasible, "{pose:?} {w:?}: {r:?}");
                assert!(r.residual_norm <= 1e-3, "{r:?}");
                for f in r.f_c() {
                    assert!(*f >= 2.0 && *f <= 15.0);
                }
                let aw = al.wrench(&pose, r.f_c());
                assert_eq!(aw, r.applied);
            }
        }
    }

    #[test]
    fn infeasible_wrench_is_best_effort_and_names_the_bounds() {
        let al = allocator(&square());
        // 40 N of surge: the square gives at most (15 − 2)·2·cos 45° ≈ 18 N
        let r = al.allocate(&Pose::default(), [40.0, 0.0, 0.0]).unwrap();
        assert!(!r.feasible);
        for f in r.f_c() {
            assert!(*f >= 2.0 && *f <= 15.0);
        }
        // winches 0 and 3 are on the +x side
        assert!(
            r.saturation.is_at_max(0) && r.saturation.is_at_max(3),
            "{r:?}"
        );
        assert!(
            r.saturation.is_at_min(1) && r.saturation.is_at_min(2),
            "{r:?}"
        );
        assert_eq!(
            r.saturation.to_string(),
            "winches 0, 3 at f_max; winches 1, 2 at f_min"
        );
        assert!((r.applied[0] - 13.0 * 2f64.sqrt()).abs() < 1e-9, "{r:?}");
        // a yaw moment at rest is outside the span of radial cables: infeasible
        // without any bound
        let r = al.allocate(&Pose::default(), [0.0, 0.0, 1.0]).unwrap();
        assert!(!r.feasible && r.saturation.is_empty(), "{r:?}");
        assert!(r.f_c().iter().all(|f| (f - 8.0).abs() < 1e-9));
    }

    #[test]
    fn non_finite_input_is_an_error() {
        let al = allocator(&square());
        assert_eq!(
            al.allocate(&Pose::default(), [f64::NAN, 0.0, 0.0]),
            Err(AllocationError::NonFiniteInput)
        );
    }

    #[test]
    fn weights_shift_the_effort() {
        let mut p = AllocationParams::lab();
        p.weights = Some(vec![1.0, 1.0, 1.0, 100.0]);
        let al = Allocator::new(&p, &square()).unwrap();
        let r = al.allocate(&Pose::default(), [2.0, 0.0, 0.0]).unwrap();
        assert!(r.feasible);
        // the heavily weighted winch stays near f_pre
        assert!((r.f_c()[3] - 8.0).abs() < 0.05, "{r:?}");
    }

    #[test]
    fn bad_allocation_config_names_the_key() {
        let check = |f: &dyn Fn(&mut AllocationParams), key: &str| {
            let mut p = AllocationParams::lab();
            f(&mut p);
            let e = Allocator::new(&p, &square()).unwrap_err();
            assert_eq!(e.key(), key, "{e}");
        };
        check(&|p| p.f_min = -1.0, "allocation.f_min");
        check(&|p| p.f_max = 1.0, "allocation.f_max");
        check(&|p| p.f_pre = 20.0, "allocation.f_pre");
        check(&|p| p.rho = 0.0, "allocation.rho");
        check(&|p| p.tol = f64::NAN, "allocation.tol");
        check(&|p| p.rate_limit = -1.0, "allocation.rate_limit");
        check(&|p| p.smoothing_time = -0.1, "allocation.smoothing_time");
        check(&|p| p.moment_arm = 0.0, "allocation.moment_arm");
        check(&|p| p.weights = Some(vec![1.0; 3]), "allocation.weights");
        check(
            &|p| p.weights = Some(vec![1.0, 0.0, 1.0, 1.0]),
            "allocation.weights[1]",
        );
        let e = Allocator::new(&AllocationParams::lab(), &[]).unwrap_err();
        assert_eq!(e.key(), "cables");
        let e = Allocator::new(&AllocationParams::lab(), &[square()[0]; 9]).unwrap_err();
        assert_eq!(e.key(), "cables");
    }
}
