//! The quasi-static elastic catenary of one mooring line in its vertical plane.
//!
//! A line of unstretched length `L`, submerged weight per unit length `w` and axial
//! stiffness `EA` runs from an anchor on a flat, frictionless seabed to a fairlead
//! at horizontal distance `x_F` and height `z_F` above the anchor. Its horizontal
//! tension `H` is the same all along the line; `V` is the vertical tension at the
//! fairlead. With `t = V/H`, `s(a) = √(1 + (a/H)²)`:
//!
//! **Fully suspended** (the anchor pulls up: `V ≥ wL`), with `V_A = V − wL`:
//!
//! ```text
//! x_F = (H/w)·[asinh(V/H) − asinh(V_A/H)] + H·L/EA
//! z_F = (H/w)·[s(V) − s(V_A)] + (V·L − w·L²/2)/EA
//! ```
//!
//! **Seabed contact** (`V < wL`: the length `L_B = L − V/w` lies on the seabed; no
//! seabed friction, `C_B = 0`):
//!
//! ```text
//! x_F = L − V/w + (H/w)·asinh(V/H) + H·L/EA
//! z_F = (H/w)·[s(V) − 1] + V²/(2·EA·w)
//! ```
//!
//! These are the standard elastic catenary equations as written in J. Jonkman,
//! *Dynamics Modeling and Loads Analysis of an Offshore Floating Wind Turbine*,
//! NREL/TP-500-41958 (2007), §4.2 (eqs. for `x_F`, `z_F` with `C_B = 0`), the same as
//! in MAP++ (Masciola, Jonkman, Robertson, *Implementation of a Multisegmented,
//! Quasi-Static Cable Model*, ISOPE 2013) and, inextensible (`EA → ∞`), in
//! O. Faltinsen, *Sea Loads on Ships and Offshore Structures* (1990), ch. 8. The two
//! branches meet with equal first derivatives at `V = wL` (touchdown at the anchor).
//!
//! Their Jacobian (the line's compliance, symmetric and positive definite):
//!
//! ```text
//! ∂x/∂H = (1/w)·[asinh(V/H) − (V/H)/s(V) − asinh(V_A/H) + (V_A/H)/s(V_A)] + L/EA
//! ∂x/∂V = ∂z/∂H = (1/w)·[1/s(V) − 1/s(V_A)]
//! ∂z/∂V = (1/w)·[(V/H)/s(V) − (V_A/H)/s(V_A)] + L/EA
//! ```
//!
//! with `V_A` replaced by 0 on the seabed branch except in `∂z/∂V`, whose elastic
//! term there is `V/(EA·w)`. The horizontal stiffness at constant height follows by
//! the implicit function theorem: `∂H/∂x_F = (∂z/∂V) / det J`.
//!
//! **Slack**: with `H = 0` the suspended part hangs vertically, its fairlead tension
//! `V₀` solving `z_F = V₀/w + V₀²/(2·EA·w)`, and the rest lies on the seabed. Any
//! `x_F ≤ L − V₀/w` leaves the laid part slack: `H = 0`, no horizontal stiffness.
//! `H(x_F)` is continuous there.
//!
//! **Taut**: a line whose chord `√(x_F² + z_F²)` exceeds `L` is stretched; it is
//! the fully suspended case with a large `H`, solved from the straight elastic bar as
//! initial guess.
//!
//! Solution: Newton on `(H, V)` with a backtracking line search keeping `H, V > 0`,
//! from the initial guess of Peyrot & Goulois (1979) that Jonkman uses; if it fails,
//! a nested bracketed solve (safeguarded Newton on `H`, whose `x_F(H)` is strictly
//! increasing, around a safeguarded Newton on `V` from the height equation). Both
//! are bounded; beyond them the solve returns [`CatenaryError::NoConvergence`].

/// Newton iterations on `(H, V)` before the bracketed fallback.
const NEWTON_ITERATIONS: u32 = 50;
/// Iterations of each level of the bracketed fallback.
const BRACKET_ITERATIONS: u32 = 100;
/// Halvings of a Newton step in the line search.
const LINE_SEARCH: u32 = 60;

/// Why a line could not be solved.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum CatenaryError {
    /// The distance or height is not finite, or the height not positive.
    #[error("catenary input is not finite or the height is not > 0")]
    BadInput,
    /// Neither the Newton solve nor the bracketed fallback converged.
    #[error("catenary did not converge in {iterations} iterations")]
    NoConvergence {
        /// Equation evaluations spent.
        iterations: u32,
    },
}

/// The constants of one elastic line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElasticLine {
    /// Unstretched length `L` [m].
    pub length: f64,
    /// Submerged weight per unit length `w` [N/m].
    pub weight: f64,
    /// Axial stiffness `EA` [N].
    pub ea: f64,
}

/// How a solved line lies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LineRegime {
    /// `H = 0`: the suspended part hangs vertically, the laid part is slack.
    Slack,
    /// Part of the line lies on the seabed, taut.
    SeabedContact,
    /// The whole line is off the seabed (the anchor pulls upwards or the line is taut).
    Suspended,
}

/// A solved line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineState {
    /// Horizontal tension `H` [N].
    pub h: f64,
    /// Vertical tension at the fairlead `V` [N].
    pub v: f64,
    /// Horizontal stiffness `∂H/∂x_F` at constant height [N/m].
    pub dh_dx: f64,
    /// Unstretched length lying on the seabed [m].
    pub laid_length: f64,
    /// How the line lies.
    pub regime: LineRegime,
    /// Equation evaluations the solve took.
    pub iterations: u32,
}

/// The fairlead offsets of the equations above and their Jacobian.
#[derive(Debug, Clone, Copy)]
struct Eval {
    x: f64,
    z: f64,
    xh: f64,
    xv: f64,
    zv: f64,
}

impl Eval {
    fn det(&self) -> f64 {
        self.xh * self.zv - self.xv * self.xv
    }
}

impl ElasticLine {
    /// The fairlead offset `(x_F, z_F)` [m] of a line carrying horizontal tension
    /// `h > 0` and fairlead vertical tension `v > 0` [N]: the forward catenary
    /// equations of the module documentation.
    pub fn offset(&self, h: f64, v: f64) -> (f64, f64) {
        let e = self.eval(h, v);
        (e.x, e.z)
    }

    fn eval(&self, h: f64, v: f64) -> Eval {
        let (w, l, ea) = (self.weight, self.length, self.ea);
        let t = v / h;
        let sf = t.hypot(1.0);
        if v < w * l {
            // seabed contact; s − 1 written without cancellation
            Eval {
                x: l - v / w + h / w * t.asinh() + h * l / ea,
                z: h / w * (t * t / (sf + 1.0)) + v * v / (2.0 * ea * w),
                xh: (t.asinh() - t / sf) / w + l / ea,
                xv: -(t * t) / (sf * (sf + 1.0)) / w,
                zv: t / sf / w + v / (ea * w),
            }
        } else {
            let a = (v - w * l) / h;
            let sa = a.hypot(1.0);
            Eval {
                x: h / w * (t.asinh() - a.asinh()) + h * l / ea,
                z: h / w * ((t - a) * (t + a) / (sf + sa)) + (v * l - w * l * l / 2.0) / ea,
                xh: (t.asinh() - t / sf - a.asinh() + a / sa) / w + l / ea,
                xv: (1.0 / sf - 1.0 / sa) / w,
                zv: (t / sf - a / sa) / w + l / ea,
            }
        }
    }

    /// Vertical fairlead tension of the vertically hanging (slack, `H = 0`) line at
    /// height `z` [N]: the positive root of `V²/(2·EA) + V − w·z = 0`, written without
    /// cancellation.
    pub fn hanging_tension(&self, z: f64) -> f64 {
        let q = 2.0 * self.weight * z / self.ea;
        2.0 * self.weight * z / (1.0 + (1.0 + q).sqrt())
    }

    /// Solves the line for its tensions given the horizontal fairlead–anchor distance
    /// `x` and the fairlead height above the anchor `z` [m]. A pure function of its
    /// inputs; bounded work; never panics.
    pub fn solve(&self, x: f64, z: f64) -> Result<LineState, CatenaryError> {
        if !(x.is_finite() && z.is_finite() && z > 0.0) {
            return Err(CatenaryError::BadInput);
        }
        let x = x.max(0.0);
        let (w, l) = (self.weight, self.length);
        let v0 = self.hanging_tension(z);
        if v0 < w * l && x <= l - v0 / w {
            return Ok(LineState {
                h: 0.0,
                v: v0,
                dh_dx: 0.0,
                laid_length: l - v0 / w,
                regime: LineRegime::Slack,
                iterations: 0,
            });
        }
        let scale = l + x + z;
        let (h, v, iterations) = match self.newton(x, z, scale) {
            Ok(s) => s,
            Err(spent) => self
                .bracketed(x, z, scale)
                .map(|(h, v, n)| (h, v, n + spent))
                .ok_or(CatenaryError::NoConvergence {
                    iterations: spent + 2 * BRACKET_ITERATIONS * BRACKET_ITERATIONS,
                })?,
        };
        let e = self.eval(h, v);
        let det = e.det();
        let dh_dx = if det > 0.0 { e.zv / det } else { 0.0 };
        let (regime, laid_length) = if v < w * l {
            (LineRegime::SeabedContact, l - v / w)
        } else {
            (LineRegime::Suspended, 0.0)
        };
        Ok(LineState {
            h,
            v,
            dh_dx,
            laid_length,
            regime,
            iterations,
        })
    }

    /// Damped Newton on `(H, V)`. `Err(evaluations)` when it does not converge.
    fn newton(&self, x: f64, z: f64, scale: f64) -> Result<(f64, f64, u32), u32> {
        let (w, l, ea) = (self.weight, self.length, self.ea);
        let chord = x.hypot(z);
        let (mut h, mut v) = if chord > l {
            // taut: the straight elastic bar, plus half the weight at the fairlead
            let t = ea * (chord / l - 1.0);
            (t * x / chord, t * z / chord + w * l / 2.0)
        } else {
            // Peyrot & Goulois (1979), as in Jonkman (2007) §4.2
            let lambda = if x <= 0.0 {
                1e6
            } else {
                (3.0 * ((l * l - z * z) / (x * x) - 1.0)).sqrt().max(1e-3)
            };
            (
                (w * x / (2.0 * lambda)).abs().max(1e-9 * w * l),
                w / 2.0 * (z / lambda.tanh() + l),
            )
        };
        let mut evals = 0u32;
        let mut e = self.eval(h, v);
        evals += 1;
        for _ in 0..NEWTON_ITERATIONS {
            let (rx, rz) = (e.x - x, e.z - z);
            let n0 = rx.hypot(rz);
            if !n0.is_finite() {
                return Err(evals);
            }
            if n0 <= 1e-12 * scale {
                return Ok((h, v, evals));
            }
            let det = e.det();
            if !(det > 0.0) {
                return Err(evals);
            }
            let dh = -(e.zv * rx - e.xv * rz) / det;
            let dv = -(-e.xv * rx + e.xh * rz) / det;
            if dh.abs() <= 4e-16 * h && dv.abs() <= 4e-16 * (v.abs() + w * l) {
                return Ok((h, v, evals));
            }
            let mut alpha = 1.0;
            let mut next = None;
            for _ in 0..LINE_SEARCH {
                let (hn, vn) = (h + alpha * dh, v + alpha * dv);
                if hn > 0.0 && vn > 0.0 {
                    let en = self.eval(hn, vn);
                    evals += 1;
                    if (en.x - x).hypot(en.z - z) < (1.0 - 1e-4 * alpha) * n0 {
                        next = Some((hn, vn, en));
                        break;
                    }
                }
                alpha *= 0.5;
            }
            match next {
                Some((hn, vn, en)) => {
                    h = hn;
                    v = vn;
                    e = en;
                }
                // no decrease left: at the rounding floor, or stuck
                None if n0 <= 1e-9 * scale => return Ok((h, v, evals)),
                None => return Err(evals),
            }
        }
        Err(evals)
    }

    /// Nested bracketed solve: `x_F(H)` at the height-consistent `V(H)` is strictly
    /// increasing in `H` (the compliance is positive definite), bracketed by
    /// `0 < H ≤ EA·x_F/L` because `x_F ≥ H·L/EA`.
    fn bracketed(&self, x: f64, z: f64, scale: f64) -> Option<(f64, f64, u32)> {
        let mut lo = 0.0;
        let mut hi = self.ea * x / self.length;
        let mut h = 0.5 * hi;
        let mut evals = 0;
        for _ in 0..BRACKET_ITERATIONS {
            let (v, n) = self.height_consistent_v(h, z)?;
            evals += n;
            let e = self.eval(h, v);
            evals += 1;
            let r = e.x - x;
            if r.abs() <= 1e-12 * scale {
                return Some((h, v, evals));
            }
            if r > 0.0 {
                hi = h;
            } else {
                lo = h;
            }
            let dxdh = e.det() / e.zv;
            let mut hn = h - r / dxdh;
            if !(hn > lo && hn < hi) {
                hn = 0.5 * (lo + hi);
            }
            if hi - lo <= 1e-15 * hi {
                return Some((hn, self.height_consistent_v(hn, z)?.0, evals));
            }
            h = hn;
        }
        None
    }

    /// `V` with `z_F(H, V) = z`: `z_F` grows strictly with `V` from 0 at `V = 0`, and
    /// `z_F ≥ (V·L − w·L²/2)/EA` bounds it.
    fn height_consistent_v(&self, h: f64, z: f64) -> Option<(f64, u32)> {
        let (w, l, ea) = (self.weight, self.length, self.ea);
        let mut lo = 0.0;
        let mut hi = (z * ea / l + w * l / 2.0).max(w * l);
        let mut v = 0.5 * hi;
        for n in 0..BRACKET_ITERATIONS {
            let e = self.eval(h, v);
            let r = e.z - z;
            if r.abs() <= 1e-13 * (z + l) {
                return Some((v, n + 1));
            }
            if r > 0.0 {
                hi = v;
            } else {
                lo = v;
            }
            let mut vn = v - r / e.zv;
            if !(vn > lo && vn < hi) {
                vn = 0.5 * (lo + hi);
            }
            if hi - lo <= 1e-15 * hi {
                return Some((vn, n + 1));
            }
            v = vn;
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lab() -> ElasticLine {
        ElasticLine {
            length: 36.0,
            weight: 1.0,
            ea: 5e4,
        }
    }

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()))
    }

    #[test]
    fn solution_satisfies_the_equations() {
        let line = lab();
        for &x in &[33.2, 33.5, 34.0, 35.0, 35.5, 35.9, 36.2, 37.0] {
            let s = line.solve(x, 3.0).unwrap();
            let (xf, zf) = line.offset(s.h, s.v);
            assert!(
                (xf - x).abs() < 1e-9 && (zf - 3.0).abs() < 1e-9,
                "{x}: {s:?}"
            );
            assert!(s.h > 0.0 && s.dh_dx > 0.0);
        }
    }

    #[test]
    fn lab_line_numbers() {
        // the default lab line at its equilibrium distance: about 5 N, 12 N/m
        let s = lab().solve(35.0, 3.0).unwrap();
        assert_eq!(s.regime, LineRegime::SeabedContact);
        assert!(s.h > 4.5 && s.h < 5.6, "{s:?}");
        assert!(s.dh_dx > 10.0 && s.dh_dx < 14.0, "{s:?}");
        assert!(s.laid_length > 25.0, "{s:?}");
        assert!(s.iterations < 30);
    }

    /// Inextensible seabed catenary in closed form for a given `H`:
    /// `L_s = √(z² + 2zH/w)`, `x = L − L_s + (H/w)·asinh(w·L_s/H)` (Faltinsen 1990, ch. 8).
    #[test]
    fn inextensible_limit_matches_the_closed_form() {
        let line = ElasticLine {
            length: 36.0,
            weight: 1.0,
            ea: 1e13,
        };
        let z = 3.0;
        for &h in &[0.2, 1.0, 5.0, 12.0] {
            let ls: f64 = (z * z + 2.0 * z * h / line.weight).sqrt();
            let x = line.length - ls + h / line.weight * (line.weight * ls / h).asinh();
            let s = line.solve(x, z).unwrap();
            assert!(close(s.h, h, 1e-8), "{h}: {s:?}");
            assert!(close(s.v, line.weight * ls, 1e-8), "{h}: {s:?}");
            assert!(close(s.laid_length, line.length - ls, 1e-8));
        }
    }

    /// Inextensible fully suspended catenary: for a chosen `H` and anchor angle, the
    /// classic `x = (H/w)(asinh t_F − asinh t_A)`, `z = (H/w)(cosh… )` parametrisation.
    #[test]
    fn inextensible_suspended_matches_the_closed_form() {
        let line = ElasticLine {
            length: 10.0,
            weight: 2.0,
            ea: 1e13,
        };
        let (h, va) = (8.0, 3.0); // anchor pulls up with 3 N
        let v = va + line.weight * line.length;
        let x = h / line.weight * ((v / h).asinh() - (va / h).asinh());
        let z = h / line.weight * ((v / h).hypot(1.0) - (va / h).hypot(1.0));
        let s = line.solve(x, z).unwrap();
        assert_eq!(s.regime, LineRegime::Suspended);
        assert!(close(s.h, h, 1e-8) && close(s.v, v, 1e-8), "{s:?}");
    }

    #[test]
    fn vertical_hanging_limit() {
        // At the slack boundary and below it H = 0 and the fairlead carries the weight
        // of the vertically hanging length (w·z, inextensible).
        let line = ElasticLine {
            length: 36.0,
            weight: 1.0,
            ea: 1e12,
        };
        let z = 3.0;
        let s = line.solve(20.0, z).unwrap();
        assert_eq!(s.regime, LineRegime::Slack);
        assert_eq!(s.h, 0.0);
        assert!(close(s.v, line.weight * z, 1e-9));
        // just beyond the boundary: H small, V → w·z, stiffness → 0
        let xs = line.length - s.v / line.weight;
        let mut last_h = 0.0;
        for k in 1..6 {
            let eps = 10f64.powi(-k);
            let s = line.solve(xs + eps, z).unwrap();
            assert_eq!(s.regime, LineRegime::SeabedContact);
            assert!(s.h > 0.0 && (k == 1 || s.h < last_h), "{eps}: {s:?}");
            assert!(
                (s.v - line.weight * z).abs() < 2.0 * eps.sqrt(),
                "{eps}: {s:?}"
            );
            last_h = s.h;
        }
        assert!(last_h < 1e-3);
    }

    #[test]
    fn elastic_hanging_tension_is_the_root() {
        let line = ElasticLine {
            length: 5.0,
            weight: 3.0,
            ea: 20.0,
        };
        let v = line.hanging_tension(2.0);
        let z = v / line.weight + v * v / (2.0 * line.ea * line.weight);
        assert!((z - 2.0).abs() < 1e-12);
    }

    #[test]
    fn taut_line_is_a_stretched_bar() {
        // a nearly weightless line stretched 1 %: tension EA·ε along the chord
        let line = ElasticLine {
            length: 10.0,
            weight: 1e-6,
            ea: 1e4,
        };
        let (x, z) = (8.0 * 1.01, 6.0 * 1.01);
        let s = line.solve(x, z).unwrap();
        assert_eq!(s.regime, LineRegime::Suspended);
        let t = 1e4 * 0.01;
        assert!(close(s.h, t * 0.8, 1e-4), "{s:?}");
        assert!(close(s.v, t * 0.6, 1e-4), "{s:?}");
    }

    #[test]
    fn stiffness_is_the_numeric_derivative() {
        for line in [
            lab(),
            ElasticLine {
                length: 10.0,
                weight: 2.0,
                ea: 500.0,
            },
        ] {
            for &x in &[
                0.93 * line.length,
                0.96 * line.length,
                0.99 * line.length,
                1.01 * line.length,
            ] {
                let z = 0.1 * line.length;
                let s = line.solve(x, z).unwrap();
                if s.regime == LineRegime::Slack {
                    continue;
                }
                let d = 1e-6 * line.length;
                let hp = line.solve(x + d, z).unwrap().h;
                let hm = line.solve(x - d, z).unwrap().h;
                let numeric = (hp - hm) / (2.0 * d);
                assert!(
                    close(s.dh_dx, numeric, 1e-5),
                    "{x}: {} vs {numeric}",
                    s.dh_dx
                );
            }
        }
    }

    #[test]
    fn branches_join_smoothly_at_touchdown() {
        let line = ElasticLine {
            length: 10.0,
            weight: 2.0,
            ea: 500.0,
        };
        let h = 7.0;
        let v = line.weight * line.length;
        let below = line.eval(h, v * (1.0 - 1e-12));
        let above = line.eval(h, v);
        for (a, b) in [
            (below.x, above.x),
            (below.z, above.z),
            (below.xh, above.xh),
            (below.xv, above.xv),
            (below.zv, above.zv),
        ] {
            assert!((a - b).abs() < 1e-9, "{a} vs {b}");
        }
    }

    #[test]
    fn horizontal_tension_grows_with_distance() {
        let line = lab();
        let mut last = -1.0;
        let mut x = 30.0;
        while x < 36.6 {
            let s = line.solve(x, 3.0).unwrap();
            assert!(s.h >= last, "{x}");
            last = s.h;
            x += 0.01;
        }
    }

    #[test]
    fn solver_converges_over_a_wide_parameter_sweep() {
        // deterministic pseudo-random lines, distances from slack to 5 % stretched
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut uniform = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut max_evals, mut total_evals) = (0u32, 0u64);
        for _ in 0..20_000 {
            let w = 10f64.powf(-2.0 + 4.0 * uniform());
            let l = 10f64.powf(-0.5 + 2.5 * uniform());
            let ea = 10f64.powf(1.0 + 6.0 * uniform()) * (w * l).max(1.0);
            let line = ElasticLine {
                length: l,
                weight: w,
                ea,
            };
            let z = (0.05 + 0.94 * uniform()) * l;
            let v0 = line.hanging_tension(z);
            let xs = l - v0 / w;
            let x = if uniform() < 0.2 {
                xs + 10f64.powf(-9.0 + 6.0 * uniform()) * l
            } else {
                xs + uniform() * ((l * l - z * z).sqrt() * 1.05 + 0.01 - xs)
            };
            let s = line
                .solve(x, z)
                .unwrap_or_else(|e| panic!("{line:?} x={x} z={z}: {e}"));
            if s.regime != LineRegime::Slack {
                let (xf, zf) = line.offset(s.h, s.v);
                let scale = l + x + z;
                assert!(
                    (xf - x).abs() + (zf - z).abs() < 1e-8 * scale,
                    "{line:?} x={x} z={z}: {s:?}"
                );
            }
            assert!(s.h >= 0.0 && s.v > 0.0);
            max_evals = max_evals.max(s.iterations);
            total_evals += s.iterations as u64;
        }
        println!(
            "catenary sweep: mean {:.1}, max {max_evals} equation evaluations per solve",
            total_evals as f64 / 20_000.0
        );
    }

    #[test]
    fn bad_input_is_an_error() {
        let line = lab();
        assert_eq!(line.solve(f64::NAN, 3.0), Err(CatenaryError::BadInput));
        assert_eq!(line.solve(30.0, 0.0), Err(CatenaryError::BadInput));
    }
}
