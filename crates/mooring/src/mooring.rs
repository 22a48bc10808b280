//! The numerical substructure: the load `w_ref = (surge force, sway force, yaw
//! moment)` that the missing mooring applies to the body at its measured motion.
//!
//! Two kinds ([`MooringParams`]): a [`LinearMooring`] (stiffness and damping about an
//! equilibrium, plus a mean load) and a [`CatenaryMooring`] (virtual elastic
//! catenary lines, [`crate::catenary`]). [`Mooring`] is the validated model the
//! per-cycle path evaluates: [`Mooring::wrench`] allocates nothing and never panics.
//!
//! Frames and signs: the basin frame of [`physics::Pose`]; `w_ref` is the generalised
//! force on the body, the yaw moment about the body origin, positive
//! counter-clockwise. A line's direction and moment arm come from
//! [`physics::CableGeometry`] (`span`, `wrench_per_newton`, `span_rate`), the same
//! functions the allocation matrix is built from.

use crate::catenary::{CatenaryError, ElasticLine, LineState};
use crate::error::{finite, non_negative, positive, ConfigError, MooringError};
use physics::{CableGeometry, Motion, Pose};
use serde::{Deserialize, Serialize};

/// A 3×3 gain over (surge, sway, yaw): a diagonal `[k_x, k_y, k_psi]` or a full
/// row-major matrix `[[…], […], […]]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Gain3 {
    /// Diagonal entries.
    Diagonal([f64; 3]),
    /// Full matrix, row-major: `out[i] = Σ_j m[i][j]·in[j]`.
    Full([[f64; 3]; 3]),
}

impl Gain3 {
    /// The full matrix.
    pub fn matrix(&self) -> [[f64; 3]; 3] {
        match *self {
            Gain3::Diagonal(d) => [[d[0], 0.0, 0.0], [0.0, d[1], 0.0], [0.0, 0.0, d[2]]],
            Gain3::Full(m) => m,
        }
    }

    /// Finite, and a symmetric part that is positive semi-definite (the mooring
    /// takes energy out of the body, never puts it in).
    fn validate(&self, key: &str) -> Result<(), ConfigError> {
        let m = self.matrix();
        for (i, row) in m.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                finite(|| format!("{key}[{i}][{j}]"), *v)?;
            }
        }
        if let Gain3::Diagonal(d) = self {
            for (i, v) in d.iter().enumerate() {
                non_negative(|| format!("{key}[{i}]"), *v)?;
            }
            return Ok(());
        }
        let s = |i: usize, j: usize| 0.5 * (m[i][j] + m[j][i]);
        let norm = (0..3)
            .flat_map(|i| (0..3).map(move |j| (i, j)))
            .map(|(i, j)| s(i, j).abs())
            .fold(0.0, f64::max);
        let eps = 1e-12 * norm * norm * norm.max(1.0);
        let minor2 = |i: usize, j: usize| s(i, i) * s(j, j) - s(i, j) * s(i, j);
        let det = s(0, 0) * minor2(1, 2) - s(0, 1) * (s(1, 0) * s(2, 2) - s(1, 2) * s(2, 0))
            + s(0, 2) * (s(1, 0) * s(2, 1) - s(1, 1) * s(2, 0));
        let psd = (0..3).all(|i| s(i, i) >= 0.0)
            && minor2(0, 1) >= -eps
            && minor2(0, 2) >= -eps
            && minor2(1, 2) >= -eps
            && det >= -eps * norm.max(1.0);
        if psd {
            Ok(())
        } else {
            Err(ConfigError::Shape {
                key: key.to_string(),
                reason: "its symmetric part must be positive semi-definite".into(),
            })
        }
    }
}

/// A linear mooring about an equilibrium pose `q_eq`:
/// `w_ref = mean_load − K·(q − q_eq) − D·q̇`, `q = (x, y, psi)`.
///
/// A small-motion model: the yaw difference is not wrapped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinearMooring {
    /// Equilibrium pose `(x [m], y [m], psi [rad])`.
    pub equilibrium: [f64; 3],
    /// Stiffness `K` [N/m, N/rad; N·m/m, N·m/rad].
    pub stiffness: Gain3,
    /// Damping `D` [N·s/m, N·s/rad; N·m·s/m, N·m·s/rad].
    pub damping: Gain3,
    /// Constant mean load (surge [N], sway [N], yaw [N·m]), e.g. a current or wind.
    pub mean_load: [f64; 3],
}

impl LinearMooring {
    /// Lab defaults, about the linearisation of [`CatenaryMooring::lab`]:
    /// `K = diag(25 N/m, 25 N/m, 7 N·m/rad)`, `D = diag(2 N·s/m, 2 N·s/m,
    /// 0.2 N·m·s/rad)`, no mean load: 2.5 N at 0.1 m of surge.
    pub fn lab() -> Self {
        LinearMooring {
            equilibrium: [0.0; 3],
            stiffness: Gain3::Diagonal([25.0, 25.0, 7.0]),
            damping: Gain3::Diagonal([2.0, 2.0, 0.2]),
            mean_load: [0.0; 3],
        }
    }

    /// Checks every entry; errors name the dotted key under `mooring`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (i, v) in self.equilibrium.iter().enumerate() {
            finite(|| format!("mooring.equilibrium[{i}]"), *v)?;
        }
        for (i, v) in self.mean_load.iter().enumerate() {
            finite(|| format!("mooring.mean_load[{i}]"), *v)?;
        }
        self.stiffness.validate("mooring.stiffness")?;
        self.damping.validate("mooring.damping")
    }
}

impl Default for LinearMooring {
    fn default() -> Self {
        Self::lab()
    }
}

/// One virtual mooring line.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CatenaryLine {
    /// Virtual anchor on the seabed, basin frame (x, y) [m]; may lie far outside
    /// the basin.
    pub anchor: [f64; 2],
    /// Fairlead on the body, body frame (x, y) [m].
    pub fairlead: [f64; 2],
    /// Unstretched length `L` [m].
    pub length: f64,
    /// Submerged weight per unit length `w` [N/m].
    pub weight: f64,
    /// Axial stiffness `EA` [N].
    pub ea: f64,
    /// Linear damping on the rate of the horizontal fairlead–anchor distance
    /// [N·s/m]; 0 (the default) for none.
    #[serde(default)]
    pub damping: f64,
}

/// A spread mooring of elastic catenary lines on a flat seabed. Each line pulls the
/// body with its horizontal tension `H` (plus `damping × span rate`, never below 0)
/// along the horizontal direction from its fairlead to its anchor; its vertical
/// tension acts on heave, roll and pitch, which this planar model leaves out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CatenaryMooring {
    /// Water depth at the anchors (seabed below the still water line) [m].
    pub water_depth: f64,
    /// Depth of the fairleads below the still water line [m]. The fairlead height
    /// above the anchors is `water_depth − fairlead_depth`.
    pub fairlead_depth: f64,
    /// The lines.
    pub lines: Vec<CatenaryLine>,
}

impl CatenaryMooring {
    /// Lab defaults: four lines along the diagonals of the 4 m winch square, from
    /// fairleads at (±0.25, ±0.25) m to anchors at (±25, ±25) m (35 m horizontal
    /// distance), `L = 36 m`, `w = 1 N/m`, `EA = 5·10⁴ N`, 3 m water depth. Each line
    /// then has `H ≈ 5.1 N` and `∂H/∂x ≈ 11.8 N/m` with 29 m on the seabed; the spread
    /// gives ≈ 24 N/m in surge and sway (≈ 2.4 N at 0.1 m) and ≈ 7 N·m/rad in yaw.
    pub fn lab() -> Self {
        let lines = [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
            .iter()
            .map(|&(sx, sy)| CatenaryLine {
                anchor: [25.0 * sx, 25.0 * sy],
                fairlead: [0.25 * sx, 0.25 * sy],
                length: 36.0,
                weight: 1.0,
                ea: 5e4,
                damping: 0.0,
            })
            .collect();
        CatenaryMooring {
            water_depth: 3.0,
            fairlead_depth: 0.0,
            lines,
        }
    }

    /// Fairlead height above the anchors [m].
    pub fn height(&self) -> f64 {
        self.water_depth - self.fairlead_depth
    }

    /// Checks every entry; errors name the dotted key under `mooring`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive(|| "mooring.water_depth".into(), self.water_depth)?;
        finite(|| "mooring.fairlead_depth".into(), self.fairlead_depth)?;
        if !(self.height() > 0.0) {
            return Err(ConfigError::Invalid {
                key: "mooring.fairlead_depth".into(),
                value: self.fairlead_depth,
                reason: "must be < mooring.water_depth",
            });
        }
        if self.lines.is_empty() {
            return Err(ConfigError::Shape {
                key: "mooring.lines".into(),
                reason: "needs at least one line".into(),
            });
        }
        for (i, l) in self.lines.iter().enumerate() {
            let k = |f: &'static str| move || format!("mooring.lines[{i}].{f}");
            for (j, v) in l.anchor.iter().enumerate() {
                finite(|| format!("mooring.lines[{i}].anchor[{j}]"), *v)?;
            }
            for (j, v) in l.fairlead.iter().enumerate() {
                finite(|| format!("mooring.lines[{i}].fairlead[{j}]"), *v)?;
            }
            positive(k("length"), l.length)?;
            positive(k("weight"), l.weight)?;
            positive(k("ea"), l.ea)?;
            non_negative(k("damping"), l.damping)?;
            if !(l.length > self.height()) {
                return Err(ConfigError::Invalid {
                    key: k("length")(),
                    value: l.length,
                    reason: "must exceed the fairlead height above the seabed \
                             (water_depth - fairlead_depth)",
                });
            }
        }
        Ok(())
    }
}

impl Default for CatenaryMooring {
    fn default() -> Self {
        Self::lab()
    }
}

/// Which mooring, chosen by `kind` under `[mooring]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum MooringParams {
    /// `kind = "linear"`.
    Linear(LinearMooring),
    /// `kind = "catenary"`.
    Catenary(CatenaryMooring),
}

impl MooringParams {
    /// Lab defaults: the catenary spread of [`CatenaryMooring::lab`].
    pub fn lab() -> Self {
        MooringParams::Catenary(CatenaryMooring::lab())
    }

    /// The linear lab mooring of [`LinearMooring::lab`].
    pub fn lab_linear() -> Self {
        MooringParams::Linear(LinearMooring::lab())
    }

    /// Checks every entry; errors name the dotted key (`mooring.…`).
    pub fn validate(&self) -> Result<(), ConfigError> {
        match self {
            MooringParams::Linear(p) => p.validate(),
            MooringParams::Catenary(p) => p.validate(),
        }
    }
}

impl Default for MooringParams {
    fn default() -> Self {
        Self::lab()
    }
}

/// One line as the model evaluates it.
#[derive(Debug, Clone, Copy)]
struct Line {
    geometry: CableGeometry,
    elastic: ElasticLine,
    damping: f64,
}

#[derive(Debug, Clone)]
enum Model {
    Linear {
        eq: [f64; 3],
        k: [[f64; 3]; 3],
        d: [[f64; 3]; 3],
        mean: [f64; 3],
    },
    Catenary {
        height: f64,
        lines: Vec<Line>,
    },
}

/// A validated mooring model, evaluated once per cycle.
#[derive(Debug, Clone)]
pub struct Mooring {
    model: Model,
}

fn mat_vec(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2])
}

impl Mooring {
    /// Validates `params` and builds the model.
    pub fn new(params: &MooringParams) -> Result<Self, ConfigError> {
        params.validate()?;
        let model = match params {
            MooringParams::Linear(p) => Model::Linear {
                eq: p.equilibrium,
                k: p.stiffness.matrix(),
                d: p.damping.matrix(),
                mean: p.mean_load,
            },
            MooringParams::Catenary(p) => Model::Catenary {
                height: p.height(),
                lines: p
                    .lines
                    .iter()
                    .map(|l| Line {
                        geometry: CableGeometry {
                            anchor: l.anchor,
                            fairlead: l.fairlead,
                        },
                        elastic: ElasticLine {
                            length: l.length,
                            weight: l.weight,
                            ea: l.ea,
                        },
                        damping: l.damping,
                    })
                    .collect(),
            },
        };
        Ok(Mooring { model })
    }

    /// Number of catenary lines (0 for a linear mooring).
    pub fn lines(&self) -> usize {
        match &self.model {
            Model::Linear { .. } => 0,
            Model::Catenary { lines, .. } => lines.len(),
        }
    }

    /// The load `w_ref` (surge [N], sway [N], yaw [N·m]) the mooring applies to the
    /// body at `motion`. No allocation; a non-finite motion or a line that does not
    /// converge is an error.
    pub fn wrench(&self, motion: &Motion) -> Result<[f64; 3], MooringError> {
        let p = &motion.pose;
        if !(p.x.is_finite() && p.y.is_finite() && p.psi.is_finite())
            || motion.vel.iter().any(|v| !v.is_finite())
        {
            return Err(MooringError::NonFiniteMotion);
        }
        match &self.model {
            Model::Linear { eq, k, d, mean } => {
                let dq = [p.x - eq[0], p.y - eq[1], p.psi - eq[2]];
                let kq = mat_vec(k, dq);
                let dv = mat_vec(d, motion.vel);
                Ok([0, 1, 2].map(|i| mean[i] - kq[i] - dv[i]))
            }
            Model::Catenary { height, lines } => {
                let mut w = [0.0; 3];
                for (i, line) in lines.iter().enumerate() {
                    let s = Self::solve(i, line, *height, p)?;
                    let mut t = s.h;
                    if line.damping > 0.0 {
                        t = (t + line.damping * line.geometry.span_rate(p, motion.vel)).max(0.0);
                    }
                    let a = line.geometry.wrench_per_newton(p);
                    for j in 0..3 {
                        w[j] += t * a[j];
                    }
                }
                Ok(w)
            }
        }
    }

    fn solve(i: usize, line: &Line, height: f64, pose: &Pose) -> Result<LineState, MooringError> {
        let (x, _) = line.geometry.span(pose);
        line.elastic.solve(x, height).map_err(|e| match e {
            CatenaryError::NoConvergence { iterations } => MooringError::NoConvergence {
                line: i,
                distance: x,
                height,
                iterations,
            },
            CatenaryError::BadInput => MooringError::NonFiniteMotion,
        })
    }

    /// The solved state of catenary line `i` at `pose`; `None` for a linear mooring
    /// or an index out of range.
    pub fn line_state(&self, i: usize, pose: &Pose) -> Option<Result<LineState, MooringError>> {
        match &self.model {
            Model::Linear { .. } => None,
            Model::Catenary { height, lines } => {
                lines.get(i).map(|l| Self::solve(i, l, *height, pose))
            }
        }
    }

    /// The quasi-static stiffness `K = −∂w_ref/∂q` at `pose` (velocity zero), row
    /// `i` = component of `w_ref`, column `j` = pose coordinate (x, y, psi).
    ///
    /// Catenary: per line `w = H(ℓ)·a(q)` with `ℓ` the span and `a` the allocation
    /// column, so `∂w/∂q = −H'(ℓ)·a·aᵀ + H·∂a/∂q` (`∂ℓ/∂q = −aᵀ`), `∂a/∂q` from
    /// `u = d/ℓ`, `∂u/∂q = −(I − u·uᵀ)·G/ℓ`, `G = ∂p/∂q = [[1, 0, −r_y], [0, 1, r_x]]`.
    pub fn stiffness(&self, pose: &Pose) -> Result<[[f64; 3]; 3], MooringError> {
        match &self.model {
            Model::Linear { k, .. } => Ok(*k),
            Model::Catenary { height, lines } => {
                let mut kmat = [[0.0; 3]; 3];
                let (s, c) = pose.psi.sin_cos();
                for (i, line) in lines.iter().enumerate() {
                    let st = Self::solve(i, line, *height, pose)?;
                    let (l, u) = line.geometry.span(pose);
                    let a = line.geometry.wrench_per_newton(pose);
                    let fb = line.geometry.fairlead;
                    let r = [c * fb[0] - s * fb[1], s * fb[0] + c * fb[1]];
                    let g = [[1.0, 0.0, -r[1]], [0.0, 1.0, r[0]]];
                    // ∂u/∂q (2×3)
                    let mut du = [[0.0; 3]; 2];
                    if l > 0.0 {
                        for j in 0..3 {
                            let ug = u[0] * g[0][j] + u[1] * g[1][j];
                            for m in 0..2 {
                                du[m][j] = -(g[m][j] - u[m] * ug) / l;
                            }
                        }
                    }
                    // ∂(r × u)/∂q: r depends on psi only, ∂r/∂psi × u = −r·u
                    let mut dm = [0.0; 3];
                    for (j, dmj) in dm.iter_mut().enumerate() {
                        *dmj = r[0] * du[1][j] - r[1] * du[0][j];
                    }
                    dm[2] -= r[0] * u[0] + r[1] * u[1];
                    let da = [du[0], du[1], dm];
                    for m in 0..3 {
                        for j in 0..3 {
                            // K = −∂w/∂q
                            kmat[m][j] += st.dh_dx * a[m] * a[j] - st.h * da[m][j];
                        }
                    }
                }
                Ok(kmat)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn motion(x: f64, y: f64, psi: f64) -> Motion {
        Motion {
            pose: Pose { x, y, psi },
            vel: [0.0; 3],
        }
    }

    #[test]
    fn lab_catenary_gives_a_few_newtons_at_a_tenth_of_a_metre() {
        let m = Mooring::new(&MooringParams::lab()).unwrap();
        let w0 = m.wrench(&motion(0.0, 0.0, 0.0)).unwrap();
        assert!(w0.iter().all(|v| v.abs() < 1e-9), "{w0:?}");
        let w = m.wrench(&motion(0.1, 0.0, 0.0)).unwrap();
        assert!(w[0] < -1.5 && w[0] > -4.0, "{w:?}");
        assert!(w[1].abs() < 1e-9 && w[2].abs() < 1e-9, "{w:?}");
        let k = m.stiffness(&Pose::default()).unwrap();
        assert!(k[0][0] > 20.0 && k[0][0] < 30.0, "{k:?}");
        assert!((k[0][0] - k[1][1]).abs() < 1e-9);
        assert!(k[2][2] > 5.0 && k[2][2] < 9.0, "{k:?}");
    }

    #[test]
    fn lab_linear_gives_a_few_newtons_at_a_tenth_of_a_metre() {
        let m = Mooring::new(&MooringParams::lab_linear()).unwrap();
        let w = m
            .wrench(&Motion {
                pose: Pose {
                    x: 0.1,
                    y: -0.1,
                    psi: 0.02,
                },
                vel: [0.1, 0.0, 0.0],
            })
            .unwrap();
        assert!((w[0] - (-2.5 - 0.2)).abs() < 1e-12, "{w:?}");
        assert!((w[1] - 2.5).abs() < 1e-12);
        assert!((w[2] - (-0.14)).abs() < 1e-12);
    }

    #[test]
    fn linear_full_matrix_and_mean_load() {
        let p = MooringParams::Linear(LinearMooring {
            equilibrium: [0.1, 0.0, 0.0],
            stiffness: Gain3::Full([[10.0, 2.0, 0.0], [2.0, 10.0, 0.0], [0.0, 0.0, 3.0]]),
            damping: Gain3::Diagonal([0.0; 3]),
            mean_load: [1.0, -1.0, 0.5],
        });
        let m = Mooring::new(&p).unwrap();
        let w = m.wrench(&motion(0.2, 0.1, 0.0)).unwrap();
        assert!((w[0] - (1.0 - 1.0 - 0.2)).abs() < 1e-12);
        assert!((w[1] - (-1.0 - 0.2 - 1.0)).abs() < 1e-12);
        assert!((w[2] - 0.5).abs() < 1e-12);
        assert_eq!(m.stiffness(&Pose::default()).unwrap()[0][1], 2.0);
    }

    #[test]
    fn catenary_stiffness_is_the_numeric_derivative() {
        let m = Mooring::new(&MooringParams::lab()).unwrap();
        for pose in [
            Pose::default(),
            Pose {
                x: 0.3,
                y: -0.2,
                psi: 0.15,
            },
            Pose {
                x: -0.5,
                y: 0.4,
                psi: -0.3,
            },
        ] {
            let k = m.stiffness(&pose).unwrap();
            let h = [1e-6, 1e-6, 1e-6];
            for j in 0..3 {
                let mut qp = [pose.x, pose.y, pose.psi];
                let mut qm = qp;
                qp[j] += h[j];
                qm[j] -= h[j];
                let wp = m.wrench(&motion(qp[0], qp[1], qp[2])).unwrap();
                let wm = m.wrench(&motion(qm[0], qm[1], qm[2])).unwrap();
                for i in 0..3 {
                    let numeric = -(wp[i] - wm[i]) / (2.0 * h[j]);
                    assert!(
                        (numeric - k[i][j]).abs() < 1e-4 * (1.0 + k[i][j].abs()),
                        "{pose:?} K[{i}][{j}] {} vs {numeric}",
                        k[i][j]
                    );
                }
            }
        }
    }

    #[test]
    fn catenary_spread_is_symmetric() {
        let m = Mooring::new(&MooringParams::lab()).unwrap();
        for (x, y, psi) in [
            (0.1, 0.0, 0.0),
            (0.05, 0.12, 0.0),
            (0.0, 0.0, 0.05),
            (0.1, -0.1, 0.1),
        ] {
            let w = m.wrench(&motion(x, y, psi)).unwrap();
            // the spread is invariant under a half turn about the origin: forces
            // turn with it, the moment does not
            let wn = m.wrench(&motion(-x, -y, psi)).unwrap();
            assert!((w[0] + wn[0]).abs() < 1e-9 && (w[1] + wn[1]).abs() < 1e-9);
            assert!((w[2] - wn[2]).abs() < 1e-9, "{x} {y} {psi}: {w:?} {wn:?}");
            // mirror x → −x: surge flips, sway stays, yaw flips
            let wm = m.wrench(&motion(-x, y, -psi)).unwrap();
            assert!((w[0] + wm[0]).abs() < 1e-9 && (w[1] - wm[1]).abs() < 1e-9);
            assert!((w[2] + wm[2]).abs() < 1e-9);
        }
        // restoring in every coordinate
        let w = m.wrench(&motion(0.1, 0.1, 0.1)).unwrap();
        assert!(w.iter().all(|v| *v < 0.0), "{w:?}");
    }

    #[test]
    fn line_damping_opposes_the_motion() {
        let mut p = CatenaryMooring::lab();
        for l in &mut p.lines {
            l.damping = 5.0;
        }
        let m = Mooring::new(&MooringParams::Catenary(p)).unwrap();
        let still = m.wrench(&motion(0.05, 0.0, 0.0)).unwrap();
        let moving = m
            .wrench(&Motion {
                pose: Pose {
                    x: 0.05,
                    y: 0.0,
                    psi: 0.0,
                },
                vel: [0.1, 0.0, 0.0],
            })
            .unwrap();
        // 4 lines at 45°: surge damping ≈ 4·c·cos²45° = 2c
        let c = (moving[0] - still[0]) / 0.1;
        assert!((c + 10.0).abs() < 0.1, "{c}");
    }

    #[test]
    fn non_finite_motion_is_an_error() {
        let m = Mooring::new(&MooringParams::lab()).unwrap();
        assert_eq!(
            m.wrench(&motion(f64::NAN, 0.0, 0.0)),
            Err(MooringError::NonFiniteMotion)
        );
        let lin = Mooring::new(&MooringParams::lab_linear()).unwrap();
        let mut mo = motion(0.0, 0.0, 0.0);
        mo.vel[2] = f64::INFINITY;
        assert_eq!(lin.wrench(&mo), Err(MooringError::NonFiniteMotion));
    }

    #[test]
    fn bad_mooring_config_names_the_key() {
        let mut p = CatenaryMooring::lab();
        p.lines[2].length = 2.0;
        let e = MooringParams::Catenary(p).validate().unwrap_err();
        assert_eq!(e.key(), "mooring.lines[2].length");
        let mut p = CatenaryMooring::lab();
        p.lines[1].ea = -1.0;
        assert_eq!(
            MooringParams::Catenary(p).validate().unwrap_err().key(),
            "mooring.lines[1].ea"
        );
        let mut p = CatenaryMooring::lab();
        p.fairlead_depth = 4.0;
        assert_eq!(
            MooringParams::Catenary(p).validate().unwrap_err().key(),
            "mooring.fairlead_depth"
        );
        let mut p = CatenaryMooring::lab();
        p.lines.clear();
        assert_eq!(
            MooringParams::Catenary(p).validate().unwrap_err().key(),
            "mooring.lines"
        );
        let mut p = LinearMooring::lab();
        p.stiffness = Gain3::Diagonal([1.0, -1.0, 1.0]);
        assert_eq!(
            MooringParams::Linear(p).validate().unwrap_err().key(),
            "mooring.stiffness[1]"
        );
        let mut p = LinearMooring::lab();
        p.damping = Gain3::Full([[1.0, 0.0, 0.0], [0.0, 1.0, 5.0], [0.0, 5.0, 1.0]]);
        assert_eq!(
            MooringParams::Linear(p).validate().unwrap_err().key(),
            "mooring.damping"
        );
        let mut p = LinearMooring::lab();
        p.mean_load[2] = f64::NAN;
        assert_eq!(
            MooringParams::Linear(p).validate().unwrap_err().key(),
            "mooring.mean_load[2]"
        );
    }
}
