//! An exact solver for the small, strictly convex box-constrained QP
//!
//! ```text
//! min ½·xᵀP·x + qᵀx   s.t.  lo ≤ x ≤ hi,   P symmetric positive definite, n ≤ 8
//! ```
//!
//! by the primal active-set method (Nocedal & Wright, *Numerical Optimization*, 2nd
//! ed., Algorithm 16.3) specialised to bounds: each iteration solves the equality
//! subproblem on the free variables by Cholesky, steps towards its minimiser until a
//! bound blocks, and, at a subproblem minimiser, frees the bound variable with the
//! most negative multiplier. Every iterate lies in the box. The result is the exact
//! minimiser up to rounding (no interior-point tolerance), it is computed from the
//! final free set alone (the last step assigns the subproblem solution, it does not
//! add an increment), and the arithmetic is a fixed sequence of operations on
//! fixed-size arrays: no allocation, same inputs → same bits.

/// Largest problem.
pub const MAX_N: usize = 8;

/// Iteration bound: far above what a problem of 8 variables takes (each bound is
/// typically added or dropped once; the tests see at most a handful).
const MAX_ITERATIONS: u32 = 100;

/// Where a variable sits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Bound {
    /// Strictly between its bounds (or at one, but not held there).
    Free,
    /// Held at its lower bound.
    Lower,
    /// Held at its upper bound.
    Upper,
}

/// The problem, in fixed-size arrays; entries beyond `n` are ignored.
#[derive(Debug, Clone, Copy)]
pub struct BoxQp {
    /// Number of variables, 1..=MAX_N.
    pub n: usize,
    /// Hessian, symmetric positive definite on the first `n` rows and columns.
    pub p: [[f64; MAX_N]; MAX_N],
    /// Linear term.
    pub q: [f64; MAX_N],
    /// Lower bounds.
    pub lo: [f64; MAX_N],
    /// Upper bounds, `≥ lo`.
    pub hi: [f64; MAX_N],
}

/// The solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxQpSolution {
    /// Minimiser (in the box).
    pub x: [f64; MAX_N],
    /// Which bounds hold at it.
    pub state: [Bound; MAX_N],
    /// Iterations taken.
    pub iterations: u32,
    /// Whether the KKT conditions hold (false: the iteration bound was hit or a
    /// pivot was not positive; `x` is then the last iterate, still in the box).
    pub converged: bool,
}

impl BoxQp {
    /// Solves from the feasible start `x0` (clamped into the box), all variables free.
    pub fn solve(&self, x0: &[f64; MAX_N]) -> BoxQpSolution {
        let n = self.n.min(MAX_N);
        let mut x = [0.0; MAX_N];
        for i in 0..n {
            x[i] = x0[i].clamp(self.lo[i], self.hi[i]);
        }
        let mut state = [Bound::Free; MAX_N];
        let mut free = [0usize; MAX_N];
        let mut z = [0.0; MAX_N];
        let mut chol = [[0.0; MAX_N]; MAX_N];
        let mut iterations = 0;
        while iterations < MAX_ITERATIONS {
            iterations += 1;
            // the equality subproblem on the free set
            let mut nf = 0;
            for i in 0..n {
                if state[i] == Bound::Free {
                    free[nf] = i;
                    nf += 1;
                }
            }
            for a in 0..nf {
                let i = free[a];
                let mut r = -self.q[i];
                for j in 0..n {
                    if state[j] != Bound::Free {
                        r -= self.p[i][j] * x[j];
                    }
                }
                z[a] = r;
            }
            if !cholesky_solve(&self.p, &free[..nf], &mut chol, &mut z[..nf]) {
                return BoxQpSolution {
                    x,
                    state,
                    iterations,
                    converged: false,
                };
            }
            // longest step towards the subproblem minimiser that stays in the box;
            // on a tie the lowest index blocks
            let mut alpha = 1.0;
            let mut block = None;
            for a in 0..nf {
                let i = free[a];
                let (zi, xi) = (z[a], x[i]);
                if zi < self.lo[i] {
                    let t = (self.lo[i] - xi) / (zi - xi);
                    if t < alpha {
                        alpha = t;
                        block = Some((i, Bound::Lower));
                    }
                } else if zi > self.hi[i] {
                    let t = (self.hi[i] - xi) / (zi - xi);
                    if t < alpha {
                        alpha = t;
                        block = Some((i, Bound::Upper));
                    }
                }
            }
            match block {
                Some((b, side)) => {
                    let alpha = alpha.max(0.0);
                    for a in 0..nf {
                        let i = free[a];
                        x[i] = (x[i] + alpha * (z[a] - x[i])).clamp(self.lo[i], self.hi[i]);
                    }
                    x[b] = if side == Bound::Lower {
                        self.lo[b]
                    } else {
                        self.hi[b]
                    };
                    state[b] = side;
                }
                None => {
                    for a in 0..nf {
                        x[free[a]] = z[a];
                    }
                    // multipliers of the held bounds: ∂f/∂x_i ≥ 0 at a lower bound,
                    // ≤ 0 at an upper one
                    let mut scale = 0.0f64;
                    let mut g = [0.0; MAX_N];
                    for i in 0..n {
                        if state[i] == Bound::Free {
                            continue;
                        }
                        let mut gi = self.q[i];
                        let mut mag = self.q[i].abs();
                        for j in 0..n {
                            gi += self.p[i][j] * x[j];
                            mag += (self.p[i][j] * x[j]).abs();
                        }
                        g[i] = gi;
                        scale = scale.max(mag);
                    }
                    let tol = 64.0 * f64::EPSILON * scale;
                    let mut worst = -tol;
                    let mut release = None;
                    for i in 0..n {
                        let lambda = match state[i] {
                            Bound::Free => continue,
                            Bound::Lower => g[i],
                            Bound::Upper => -g[i],
                        };
                        if lambda < worst {
                            worst = lambda;
                            release = Some(i);
                        }
                    }
                    match release {
                        Some(i) => state[i] = Bound::Free,
                        None => {
                            return BoxQpSolution {
                                x,
                                state,
                                iterations,
                                converged: true,
                            }
                        }
                    }
                }
            }
        }
        BoxQpSolution {
            x,
            state,
            iterations,
            converged: false,
        }
    }
}

/// Solves `P[idx, idx] · y = b` in place by Cholesky; `false` on a non-positive pivot.
fn cholesky_solve(
    p: &[[f64; MAX_N]; MAX_N],
    idx: &[usize],
    l: &mut [[f64; MAX_N]; MAX_N],
    b: &mut [f64],
) -> bool {
    let m = idx.len();
    for a in 0..m {
        for c in 0..=a {
            let mut s = p[idx[a]][idx[c]];
            for k in 0..c {
                s -= l[a][k] * l[c][k];
            }
            if a == c {
                if !(s > 0.0) || !s.is_finite() {
                    return false;
                }
                l[a][a] = s.sqrt();
            } else {
                l[a][c] = s / l[c][c];
            }
        }
    }
    for a in 0..m {
        let mut s = b[a];
        for k in 0..a {
            s -= l[a][k] * b[k];
        }
        b[a] = s / l[a][a];
    }
    for a in (0..m).rev() {
        let mut s = b[a];
        for k in a + 1..m {
            s -= l[k][a] * b[k];
        }
        b[a] = s / l[a][a];
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Rng(u64);
    impl Rng {
        fn uniform(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    fn random_problem(rng: &mut Rng, n: usize, cond: f64) -> BoxQp {
        // P = I + cond·BᵀB with B 3×n: the structure of the allocation QP
        let mut b = [[0.0; MAX_N]; 3];
        for row in &mut b {
            for v in row.iter_mut().take(n) {
                *v = 2.0 * rng.uniform() - 1.0;
            }
        }
        let mut p = [[0.0; MAX_N]; MAX_N];
        for i in 0..n {
            for j in 0..n {
                p[i][j] = (0..3).map(|k| b[k][i] * b[k][j]).sum::<f64>() * cond;
            }
            p[i][i] += 0.5 + rng.uniform();
        }
        let mut q = [0.0; MAX_N];
        for v in q.iter_mut().take(n) {
            *v = cond * 20.0 * (2.0 * rng.uniform() - 1.0);
        }
        BoxQp {
            n,
            p,
            q,
            lo: [2.0; MAX_N],
            hi: [15.0; MAX_N],
        }
    }

    fn objective(qp: &BoxQp, x: &[f64]) -> f64 {
        let n = qp.n;
        let mut f = 0.0;
        for i in 0..n {
            f += qp.q[i] * x[i];
            for j in 0..n {
                f += 0.5 * x[i] * qp.p[i][j] * x[j];
            }
        }
        f
    }

    /// Brute force: every assignment of {free, lower, upper}; the KKT point is the
    /// in-box subproblem minimiser of least objective.
    fn brute_force(qp: &BoxQp) -> [f64; MAX_N] {
        let n = qp.n;
        let mut best = [0.0; MAX_N];
        let mut best_f = f64::INFINITY;
        let total = 3usize.pow(n as u32);
        for code in 0..total {
            let mut c = code;
            let mut x = [0.0; MAX_N];
            let mut free = Vec::new();
            for i in 0..n {
                match c % 3 {
                    0 => free.push(i),
                    1 => x[i] = qp.lo[i],
                    _ => x[i] = qp.hi[i],
                }
                c /= 3;
            }
            let mut b: Vec<f64> = free
                .iter()
                .map(|&i| {
                    -qp.q[i]
                        - (0..n)
                            .filter(|j| !free.contains(j))
                            .map(|j| qp.p[i][j] * x[j])
                            .sum::<f64>()
                })
                .collect();
            let mut l = [[0.0; MAX_N]; MAX_N];
            assert!(cholesky_solve(&qp.p, &free, &mut l, &mut b));
            for (a, &i) in free.iter().enumerate() {
                x[i] = b[a];
            }
            if (0..n).all(|i| x[i] >= qp.lo[i] - 1e-9 && x[i] <= qp.hi[i] + 1e-9) {
                let f = objective(qp, &x[..n]);
                if f < best_f {
                    best_f = f;
                    best = x;
                }
            }
        }
        best
    }

    #[test]
    fn matches_brute_force_on_random_problems() {
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        let mut max_iter = 0;
        for trial in 0..3000 {
            let n = 1 + trial % 6;
            let cond = [1.0, 1e2, 1e4, 1e6][trial % 4];
            let qp = random_problem(&mut rng, n, cond);
            let s = qp.solve(&[8.0; MAX_N]);
            assert!(s.converged, "{trial}");
            max_iter = max_iter.max(s.iterations);
            let bf = brute_force(&qp);
            let (fs, fb) = (objective(&qp, &s.x[..n]), objective(&qp, &bf[..n]));
            assert!(fs <= fb + 1e-9 * (1.0 + fb.abs()), "{trial}: {fs} > {fb}");
            for i in 0..n {
                assert!(s.x[i] >= qp.lo[i] && s.x[i] <= qp.hi[i]);
                assert!(
                    (s.x[i] - bf[i]).abs() < 1e-6 * (1.0 + cond.sqrt() * 1e-3),
                    "{trial}: {:?} vs {:?}",
                    &s.x[..n],
                    &bf[..n]
                );
            }
        }
        assert!(max_iter <= 20, "{max_iter}");
    }

    #[test]
    fn kkt_holds_for_eight_variables() {
        let mut rng = Rng(7);
        for _ in 0..2000 {
            let qp = random_problem(&mut rng, 8, 1e5);
            let s = qp.solve(&[8.0; MAX_N]);
            assert!(s.converged);
            for i in 0..8 {
                let g: f64 = qp.q[i] + (0..8).map(|j| qp.p[i][j] * s.x[j]).sum::<f64>();
                let tol = 1e-7 * qp.q[i].abs().max(1.0) * 10.0;
                match s.state[i] {
                    Bound::Free => assert!(g.abs() < tol, "{g}"),
                    Bound::Lower => assert!(g > -tol && s.x[i] == qp.lo[i]),
                    Bound::Upper => assert!(g < tol && s.x[i] == qp.hi[i]),
                }
            }
        }
    }

    #[test]
    fn same_inputs_same_bits_whatever_the_start() {
        let mut rng = Rng(11);
        for _ in 0..500 {
            let qp = random_problem(&mut rng, 6, 1e6);
            let a = qp.solve(&[8.0; MAX_N]);
            let b = qp.solve(&[8.0; MAX_N]);
            assert_eq!(a, b);
            // a different start reaching the same (non-degenerate) active set gives
            // the same bits: the result is computed from the final free set alone
            let c = qp.solve(&[3.0; MAX_N]);
            if c.state == a.state {
                for i in 0..6 {
                    assert_eq!(a.x[i].to_bits(), c.x[i].to_bits());
                }
            }
        }
    }
}
