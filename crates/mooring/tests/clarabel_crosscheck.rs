//! The active-set allocation against clarabel's interior-point solution of the same
//! QP, over random poses and wrenches (feasible and not), for 4 and 8 cables.

mod support;

use clarabel::solver::SolverStatus;
use mooring::fixtures::{eight, square};
use mooring::{AllocationParams, Allocator};
use physics::Pose;
use support::clarabel_qp;

struct Rng(u64);
impl Rng {
    fn sym(&mut self, a: f64) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        a * (2.0 * ((self.0 >> 11) as f64 / (1u64 << 53) as f64) - 1.0)
    }
}

fn objective(al: &Allocator, pose: &Pose, w: [f64; 3], f: &[f64]) -> f64 {
    let p = al.params();
    let r = al.wrench(pose, f);
    let res = al.residual_norm([r[0] - w[0], r[1] - w[1], r[2] - w[2]]);
    0.5 * f.iter().map(|fi| (fi - p.f_pre).powi(2)).sum::<f64>() + 0.5 * p.rho * res * res
}

#[test]
fn active_set_matches_clarabel() {
    let mut rng = Rng(0xdead_beef_cafe_f00d);
    let mut worst = 0.0f64;
    let mut worst_gap = 0.0;
    let mut worst_feasible = 0.0f64;
    let mut infeasible = 0;
    let mut cases = 0;
    let mut solved = 0;
    for cables in [square(), eight()] {
        let al = Allocator::new(&AllocationParams::lab(), &cables).unwrap();
        for _ in 0..300 {
            let pose = Pose {
                x: rng.sym(0.3),
                y: rng.sym(0.3),
                psi: rng.sym(0.2),
            };
            let w = [rng.sym(25.0), rng.sym(25.0), rng.sym(2.0)];
            let ours = al.allocate(&pose, w).unwrap();
            assert!(ours.converged);
            infeasible += !ours.feasible as usize;
            cases += 1;
            let (theirs, status) = clarabel_qp::solve(&al, &pose, w, clarabel_qp::tight_settings());
            match status {
                SolverStatus::Solved => solved += 1,
                SolverStatus::AlmostSolved => {}
                s => panic!("{pose:?} {w:?}: clarabel {s:?}"),
            }
            // ours is optimal: never worse than clarabel's point (projected into the box)
            let clipped: Vec<f64> = theirs.iter().map(|f| f.clamp(2.0, 15.0)).collect();
            let (jo, jt) = (
                objective(&al, &pose, w, ours.f_c()),
                objective(&al, &pose, w, &clipped),
            );
            assert!(
                jo <= jt * (1.0 + 1e-9) + 1e-9,
                "{pose:?} {w:?}: {jo} > {jt}"
            );
            // J is 1-strongly convex (W = I), so if ours is the minimiser f*, any
            // in-box point f has ½‖f − f*‖² ≤ J(f) − J(f*): clarabel's distance from
            // ours is explained by its own objective gap
            let d2: f64 = ours
                .f_c()
                .iter()
                .zip(&clipped)
                .map(|(a, b)| (a - b).powi(2))
                .sum();
            assert!(
                0.5 * d2 <= (jt - jo) + 1e-9 * (1.0 + jo.abs()),
                "{pose:?} {w:?}: ½‖Δf‖² = {} > gap {}",
                0.5 * d2,
                jt - jo
            );
            let d = ours
                .f_c()
                .iter()
                .zip(&theirs)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            if ours.feasible {
                worst_feasible = worst_feasible.max(d);
            }
            if d > worst {
                worst = d;
                worst_gap = jt - jo;
            }
        }
    }
    println!(
        "max |f_active_set − f_clarabel| = {worst:.2e} N (objective gap there {worst_gap:.2e}) \
         over {cases} cases ({infeasible} infeasible); {worst_feasible:.2e} N over the feasible ones; clarabel status Solved in {solved} of {cases}"
    );
    assert!(worst < 0.02, "{worst}");
    assert!(infeasible > 50 && infeasible < cases - 50);
}
