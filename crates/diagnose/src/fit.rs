//! Least squares on per-segment Gram matrices: in-sample fits, block
//! cross-validation, block bootstrap and sign-flipped decoys, all without another
//! pass over the rows.

use crate::linalg::solve_spd;
use crate::stage::{col, SegmentGrams};
use std::sync::Arc;

/// One regressor (or target part): a variable, active from segment `gate` on, with an
/// optional per-segment sign pattern (a decoy).
#[derive(Clone, Debug, PartialEq)]
pub struct Term {
    /// Variable index (see [`col`]).
    pub var: usize,
    /// First segment where it is on.
    pub gate: usize,
    /// Per-segment signs (decoys only).
    pub flip: Option<Arc<Vec<f64>>>,
}

impl Term {
    /// An always-on term.
    pub fn plain(var: usize) -> Term {
        Term {
            var,
            gate: 0,
            flip: None,
        }
    }

    /// A term on from segment `gate`.
    pub fn gated(var: usize, gate: usize) -> Term {
        Term {
            var,
            gate,
            flip: None,
        }
    }

    fn w(&self, seg: usize) -> f64 {
        if seg < self.gate {
            0.0
        } else {
            self.flip.as_ref().map_or(1.0, |f| f[seg])
        }
    }
}

/// Regressors and the target `Σ coef·term`.
#[derive(Clone, Debug, PartialEq)]
pub struct Design {
    /// Regressors.
    pub regs: Vec<Term>,
    /// Target as a combination of terms (usually `y`, or `y − z` with backlash).
    pub target: Vec<(Term, f64)>,
}

impl Design {
    /// The force residual as target, no regressors.
    pub fn residual() -> Design {
        Design {
            regs: Vec::new(),
            target: vec![(Term::plain(col::Y), 1.0)],
        }
    }

    /// With more regressors.
    pub fn with(&self, extra: &[Term]) -> Design {
        let mut d = self.clone();
        d.regs.extend_from_slice(extra);
        d
    }
}

/// Normal equations `A β = b` and `c = target·target` over some rows.
#[derive(Clone, Debug, PartialEq)]
pub struct Normal {
    /// Size.
    pub p: usize,
    /// `XᵀX`, row-major.
    pub a: Vec<f64>,
    /// `Xᵀy`.
    pub b: Vec<f64>,
    /// `yᵀy`.
    pub c: f64,
}

impl Normal {
    fn zero(p: usize) -> Normal {
        Normal {
            p,
            a: vec![0.0; p * p],
            b: vec![0.0; p],
            c: 0.0,
        }
    }

    fn add(&mut self, o: &Normal, w: f64) {
        for (x, y) in self.a.iter_mut().zip(&o.a) {
            *x += w * y;
        }
        for (x, y) in self.b.iter_mut().zip(&o.b) {
            *x += w * y;
        }
        self.c += w * o.c;
    }

    /// Least-squares coefficients.
    pub fn solve(&self) -> Option<Vec<f64>> {
        solve_spd(&self.a, &self.b, self.p)
    }

    /// Residual sum of squares at `beta`.
    pub fn sse_at(&self, beta: &[f64]) -> f64 {
        let p = self.p;
        let mut q = self.c;
        for i in 0..p {
            q -= 2.0 * beta[i] * self.b[i];
            for j in 0..p {
                q += beta[i] * self.a[i * p + j] * beta[j];
            }
        }
        q
    }
}

/// Normal equations of a design on one segment.
pub fn segment_normal(g: &SegmentGrams, d: &Design, seg: usize) -> Normal {
    let p = d.regs.len();
    let m = col::M;
    let gs = &g.g[seg];
    let mut n = Normal::zero(p);
    let rw: Vec<f64> = d.regs.iter().map(|t| t.w(seg)).collect();
    let tw: Vec<f64> = d.target.iter().map(|(t, c)| c * t.w(seg)).collect();
    for i in 0..p {
        if rw[i] == 0.0 {
            continue;
        }
        let vi = d.regs[i].var;
        for j in i..p {
            let v = rw[i] * rw[j] * gs[vi * m + d.regs[j].var];
            n.a[i * p + j] = v;
            n.a[j * p + i] = v;
        }
        n.b[i] = d
            .target
            .iter()
            .zip(&tw)
            .map(|((t, _), w)| w * gs[vi * m + t.var])
            .sum::<f64>()
            * rw[i];
    }
    for (k, (tk, _)) in d.target.iter().enumerate() {
        for (l, (tl, _)) in d.target.iter().enumerate() {
            n.c += tw[k] * tw[l] * gs[tk.var * m + tl.var];
        }
    }
    n
}

/// Normal equations per cross-validation block (blocks are equal runs of segments).
pub fn block_normals(g: &SegmentGrams, d: &Design, blocks: usize) -> Vec<Normal> {
    let s = g.len();
    let p = d.regs.len();
    (0..blocks)
        .map(|k| {
            let mut n = Normal::zero(p);
            for seg in k * s / blocks..(k + 1) * s / blocks {
                n.add(&segment_normal(g, d, seg), 1.0);
            }
            n
        })
        .collect()
}

/// Sum of block normal equations with weights.
pub fn total(blocks: &[Normal], w: impl Fn(usize) -> f64) -> Normal {
    let p = blocks.first().map_or(0, |b| b.p);
    let mut n = Normal::zero(p);
    for (k, b) in blocks.iter().enumerate() {
        n.add(b, w(k));
    }
    n
}

/// A fit: coefficients, in-sample SSE and cross-validated SSE.
#[derive(Clone, Debug, PartialEq)]
pub struct Fit {
    /// Coefficients (empty design: none).
    pub beta: Vec<f64>,
    /// In-sample residual sum of squares.
    pub sse: f64,
    /// Held-out-block residual sum of squares.
    pub cv: f64,
}

/// In-sample SSE only (for profiles and decoys).
pub fn sse(g: &SegmentGrams, d: &Design) -> Option<f64> {
    let mut n = Normal::zero(d.regs.len());
    for seg in 0..g.len() {
        n.add(&segment_normal(g, d, seg), 1.0);
    }
    let beta = n.solve()?;
    Some(n.sse_at(&beta))
}

/// Fit with block cross-validation.
pub fn fit(g: &SegmentGrams, d: &Design, blocks: usize) -> Option<Fit> {
    let bn = block_normals(g, d, blocks);
    let all = total(&bn, |_| 1.0);
    let beta = all.solve()?;
    let sse = all.sse_at(&beta);
    let mut cv = 0.0;
    for b in &bn {
        let mut train = all.clone();
        train.add(b, -1.0);
        let bk = train.solve()?;
        cv += b.sse_at(&bk);
    }
    Some(Fit { beta, sse, cv })
}

/// Block-bootstrap replicates of the coefficients (blocks resampled with replacement).
pub fn bootstrap(
    g: &SegmentGrams,
    d: &Design,
    blocks: usize,
    reps: usize,
    rng: &mut dsp::Rng,
) -> Vec<Vec<f64>> {
    let bn = block_normals(g, d, blocks);
    let mut out = Vec::with_capacity(reps);
    for _ in 0..reps {
        let mut w = vec![0.0; blocks];
        for _ in 0..blocks {
            w[(rng.next_u64() % blocks as u64) as usize] += 1.0;
        }
        if let Some(b) = total(&bn, |k| w[k]).solve() {
            out.push(b);
        }
    }
    out
}

/// A random ±1 pattern constant over `groups` equal runs of the `segments`.
pub fn flip_pattern(segments: usize, groups: usize, rng: &mut dsp::Rng) -> Arc<Vec<f64>> {
    let signs: Vec<f64> = (0..groups)
        .map(|_| if rng.next_u64() & 1 == 1 { 1.0 } else { -1.0 })
        .collect();
    Arc::new(
        (0..segments)
            .map(|s| signs[(s * groups / segments).min(groups - 1)])
            .collect(),
    )
}

/// 2.5 % and 97.5 % quantiles.
pub fn interval(mut xs: Vec<f64>) -> (f64, f64) {
    xs.retain(|x| x.is_finite());
    if xs.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    xs.sort_by(|a, b| a.total_cmp(b));
    let q = |p: f64| xs[((p * (xs.len() - 1) as f64).round() as usize).min(xs.len() - 1)];
    (q(0.025), q(0.975))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stage::{segment_bounds, SegmentGrams};

    #[test]
    fn gram_fit_matches_direct_least_squares_and_gates_work() {
        // y = 2·x0 + 0.5·x1·[t ≥ half] + noise
        let n = 4000;
        let mut rng = dsp::Rng::new(3);
        let mut cols: Vec<Vec<f64>> = vec![vec![0.0; n]; crate::stage::col::COLUMNS];
        let mut y = vec![0.0; n];
        for i in 0..n {
            cols[0][i] = (i as f64 * 0.01).sin();
            cols[1][i] = 1.0 + (i as f64 * 0.003).cos();
            let gate = if i >= n / 2 { 1.0 } else { 0.0 };
            y[i] = 2.0 * cols[0][i] + 0.5 * cols[1][i] * gate + 0.01 * rng.normal();
        }
        let g = SegmentGrams::accumulate(&cols, &y, segment_bounds(n, 40));
        let d = Design::residual().with(&[Term::plain(0), Term::gated(1, 20)]);
        let f = fit(&g, &d, 10).unwrap();
        assert!(
            (f.beta[0] - 2.0).abs() < 1e-3 && (f.beta[1] - 0.5).abs() < 1e-3,
            "{:?}",
            f.beta
        );
        assert!(f.sse < n as f64 * 1.1e-4 && f.cv > f.sse);
        // the wrong gate fits worse
        let wrong = Design::residual().with(&[Term::plain(0), Term::gated(1, 10)]);
        assert!(sse(&g, &wrong).unwrap() > 10.0 * f.sse);
        // a sign-flipped decoy of x0 explains little
        let mut rng = dsp::Rng::new(1);
        let dec = Term {
            flip: Some(flip_pattern(40, 20, &mut rng)),
            ..Term::plain(0)
        };
        let base = sse(&g, &Design::residual().with(&[Term::gated(1, 20)])).unwrap();
        let with_dec = sse(&g, &Design::residual().with(&[Term::gated(1, 20), dec])).unwrap();
        assert!(base - with_dec < 0.5 * (base - f.sse));
        let bs = bootstrap(&g, &d, 10, 50, &mut rng);
        let (lo, hi) = interval(bs.iter().map(|b| b[0]).collect());
        assert!(lo < 2.0 && hi > 2.0 && hi - lo < 0.01, "{lo} {hi}");
    }
}
