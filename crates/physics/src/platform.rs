//! The lab's moored platform: a floating model in the plane (surge, sway, yaw) held by
//! 1 to 8 cables, each pulled by a winch that is the paper's actuator (section II):
//! servo (1), clockspring and drum (2), (4)/(5) with the actuator's effects, and the
//! cable of eq. (3) with its stretch, creep and the [`CABLE_LAG`](crate::rig::CABLE_LAG)
//! of the drum on the stretch.
//!
//! Each drum follows its cable's span ([`CableGeometry::span`]) exactly as the 1-DOF
//! rig's drum follows `cable_length + y`, and its speed follows
//! [`CableGeometry::span_rate`]. The body is pulled by each tension along
//! [`CableGeometry::wrench_per_newton`] `a_i`; the drum inertia couples as the added
//! mass `Σ m_i a_i a_iᵀ` and is solved with the body's 3×3 mass matrix every step.
//!
//! # Lab defaults
//!
//! The `lab()` values are chosen for the paper's actuator (forces 2–16 N, `k_θ,r` ≈
//! 8.2 N/rad, `r0` = 60 mm, so a spring of `f_max` ≈ 16 N):
//!
//! - winches at the corners of a 4 m × 4 m square, fairleads at ±0.25 m on the body
//!   ([`lab_winches`]); each cable is 2.47 m long and pulls along a diagonal;
//! - a 15 kg body of yaw inertia 0.6 kg·m² (a 0.5 m square model), with 5 kg of added
//!   mass in surge and sway and 0.2 kg·m² in yaw;
//! - [`LAB_PRETENSION`] = 8 N per cable, the middle of the actuator's range;
//! - with every shaft held, one cable is a clockspring (`k_θ,r/r0` ≈ 137 N/m at the
//!   cable) in series with the cable (`EA/l` ≈ 3200 N/m), so the square moors the body
//!   with ≈ 270 N/m in surge and sway (natural period ≈ 1.7 s) and, through the cable
//!   tension alone, ≈ 13 N·m/rad in yaw;
//! - waves of 3 N significant force at a 1.5 s peak period from 30°, 0.2 N·m of
//!   significant yaw moment and a 0.5 N mean drift: with held shafts the body moves
//!   about ±3 cm in surge, ±2 cm in sway and ±2° in yaw, and each tension stays within
//!   4–12 N; with ideally force-controlled winches (constant tension, only the
//!   geometric stiffness `T/l` left) the mean drift takes it some 6 cm downwave and
//!   the excursions reach about 7 cm;
//! - linear damping 15 N·s/m (≈ 10 % of critical in surge with held shafts) and
//!   quadratic damping 30 N·s²/m² in surge and sway, 1 N·m·s/rad (≈ 16 % of critical)
//!   and 0.2 N·m·s² in yaw.

use crate::actuator::ActuatorModel;
use crate::cable_winch::{solve_shaft_for_force, Winch};
use crate::error::{finite, non_negative, positive, PhysicsError};
use crate::geometry::{CableGeometry, Motion, Pose};
use crate::rig::WinchState;
use dsp::Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

/// Pretension of each lab cable at rest [N]: the middle of the paper's 2–16 N range.
pub const LAB_PRETENSION: f64 = 8.0;

/// The most winches a platform takes.
pub const MAX_WINCHES: usize = 8;

/// The most harmonic components of a wave excitation.
pub const MAX_WAVE_COMPONENTS: usize = 1024;

/// Half the side of the lab's winch square [m] (a 4 m × 4 m square).
const LAB_HALF_SIDE: f64 = 2.0;

/// Half the side of the lab body's fairlead square [m] (fairleads at ±0.25 m).
const LAB_FAIRLEAD: f64 = 0.25;

/// The floating body and its cables.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlatformParams {
    /// Body mass [kg].
    pub mass: f64,
    /// Body yaw inertia about its origin [kg·m²].
    pub inertia: f64,
    /// Hydrodynamic added mass in the body frame: surge, sway [kg], yaw [kg·m²].
    pub added_mass: [f64; 3],
    /// Linear hydrodynamic damping in the body frame: surge, sway [N·s/m], yaw
    /// [N·m·s/rad].
    pub linear_damping: [f64; 3],
    /// Quadratic hydrodynamic damping `d·|ν|·ν` in the body frame: surge, sway
    /// [N·s²/m²], yaw [N·m·s²/rad²].
    pub quadratic_damping: [f64; 3],
    /// Cable axial stiffness `k0` of Hooke's law in eq. (3) (EA), every cable [N].
    pub cable_ea: f64,
    /// Cable creep rate `ζ̇_c = rate·f` of eq. (3), every cable [m/(N·s)].
    pub cable_creep: f64,
}

impl PlatformParams {
    /// The lab's model (see the module documentation for why these numbers): 15 kg,
    /// 0.6 kg·m², added mass (5 kg, 5 kg, 0.2 kg·m²), linear damping (15, 15, 1),
    /// quadratic damping (30, 30, 0.2), the 1-DOF rig's cable (EA 8000 N, creep
    /// 1e-8 m/(N·s)).
    pub fn lab() -> Self {
        PlatformParams {
            mass: 15.0,
            inertia: 0.6,
            added_mass: [5.0, 5.0, 0.2],
            linear_damping: [15.0, 15.0, 1.0],
            quadratic_damping: [30.0, 30.0, 0.2],
            cable_ea: 8000.0,
            cable_creep: 1e-8,
        }
    }

    /// Checks every parameter.
    pub fn validate(&self) -> Result<(), PhysicsError> {
        positive("platform.mass", self.mass)?;
        positive("platform.inertia", self.inertia)?;
        for v in self.added_mass {
            non_negative("platform.added_mass", v)?;
        }
        for v in self.linear_damping {
            non_negative("platform.linear_damping", v)?;
        }
        for v in self.quadratic_damping {
            non_negative("platform.quadratic_damping", v)?;
        }
        positive("platform.cable_ea", self.cable_ea)?;
        non_negative("platform.cable_creep", self.cable_creep)
    }
}

impl Default for PlatformParams {
    /// [`PlatformParams::lab`].
    fn default() -> Self {
        PlatformParams::lab()
    }
}

/// The wave excitation: long-crested waves from one direction give a force along it
/// and a yaw moment, each a seeded sum of harmonics whose amplitudes follow a
/// Pierson–Moskowitz shape `S(ω) ∝ ω⁻⁵·exp(−5/4·(ω_p/ω)⁴)` over 0.7–3 ω_p (the force
/// spectrum is taken of the wave spectrum's shape: a simple model, not a diffraction
/// analysis), plus an optional mean drift force. Frequencies are drawn at random
/// within equal bins, phases uniformly, so the series does not repeat.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WaveParams {
    /// Significant amplitude of the force along `direction` [N]: twice its standard
    /// deviation (the force analogue of `H_s/2`). 0: no first-order wave force.
    pub significant_force: f64,
    /// Significant amplitude of the yaw moment [N·m]. 0: no wave moment.
    pub significant_moment: f64,
    /// Peak period `T_p` of the spectrum [s].
    pub peak_period: f64,
    /// Harmonic components per series (force, moment).
    pub components: usize,
    /// Direction the waves travel towards, counter-clockwise from the basin x axis [rad].
    pub direction: f64,
    /// Mean (second-order) drift force along `direction` [N].
    pub mean_drift: f64,
    /// Time over which the excitation ramps in as a half cosine [s] (0: at once).
    pub ramp: f64,
}

impl WaveParams {
    /// The lab's sea state: 3 N significant force and 0.2 N·m significant yaw moment
    /// at a 1.5 s peak period, 32 components, from 30° (surge and sway both excited),
    /// a 0.5 N mean drift, ramped in over 2 s.
    pub fn lab() -> Self {
        WaveParams {
            significant_force: 3.0,
            significant_moment: 0.2,
            peak_period: 1.5,
            components: 32,
            direction: PI / 6.0,
            mean_drift: 0.5,
            ramp: 2.0,
        }
    }

    /// Calm water: the lab's spectrum with no force, moment or drift.
    pub fn calm() -> Self {
        WaveParams {
            significant_force: 0.0,
            significant_moment: 0.0,
            mean_drift: 0.0,
            ..WaveParams::lab()
        }
    }

    /// Checks every parameter.
    pub fn validate(&self) -> Result<(), PhysicsError> {
        non_negative("waves.significant_force", self.significant_force)?;
        non_negative("waves.significant_moment", self.significant_moment)?;
        positive("waves.peak_period", self.peak_period)?;
        if self.components == 0 || self.components > MAX_WAVE_COMPONENTS {
            return Err(PhysicsError::InvalidParameter {
                name: "waves.components",
                value: self.components as f64,
                reason: "must be between 1 and 1024",
            });
        }
        finite("waves.direction", self.direction)?;
        finite("waves.mean_drift", self.mean_drift)?;
        non_negative("waves.ramp", self.ramp)
    }
}

impl Default for WaveParams {
    /// [`WaveParams::lab`].
    fn default() -> Self {
        WaveParams::lab()
    }
}

/// One winch of the lab: where its cable runs and the true actuator that pulls it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabWinch {
    /// Winch anchor in the basin and fairlead on the body.
    pub geometry: CableGeometry,
    /// The true actuator, effects included (default: [`ActuatorModel::paper`]).
    #[serde(default = "ActuatorModel::paper")]
    pub actuator: ActuatorModel,
}

impl LabWinch {
    /// Checks the geometry and the actuator. The error names the key within the
    /// winch's table (`cable.geometry`, `actuator.k_theta_r`, `effects.…`).
    pub fn validate(&self) -> Result<(), PhysicsError> {
        self.geometry.validate()?;
        self.actuator.validate()
    }
}

/// How far each lab winch stands off its fairlead's ray [rad]: alternately to one
/// side and the other, so that the cables are not radial and tension differences
/// give the model a yaw moment (radial cables have no yaw authority at rest).
pub const LAB_YAW_OFFSET: f64 = 10.0 * PI / 180.0;

/// `n` lab winches, each the paper's actuator ([`ActuatorModel::paper`]), evenly on
/// the circle through the corners of the 4 m × 4 m square, the first near 45° and
/// the rest counter-clockwise, each turned [`LAB_YAW_OFFSET`] off its fairlead's ray,
/// alternately clockwise and counter-clockwise; each fairlead sits on the ray at the
/// radius of the ±0.25 m square. For even `n` the yaw moments of equal tensions
/// cancel. `n = 4` gives winches near the square's corners (+,+), (−,+), (−,−),
/// (+,−); `n = 8` adds the side midpoints' directions. Coordinates are rounded to the
/// picometre so that symmetric layouts cancel exactly.
pub fn lab_winches(n: usize) -> Vec<LabWinch> {
    lab_winches_with(n, LAB_YAW_OFFSET)
}

/// [`lab_winches`] with each winch `yaw_offset` [rad] off its fairlead's ray (0:
/// every cable radial).
pub fn lab_winches_with(n: usize, yaw_offset: f64) -> Vec<LabWinch> {
    let big = LAB_HALF_SIDE * std::f64::consts::SQRT_2;
    let small = LAB_FAIRLEAD * std::f64::consts::SQRT_2;
    let snap = |v: f64| (v * 1e12).round() / 1e12;
    (0..n)
        .map(|k| {
            let ang = PI / 4.0 + TAU * k as f64 / n as f64;
            let side = if k % 2 == 0 { -1.0 } else { 1.0 };
            let (s, c) = ang.sin_cos();
            let (sa, ca) = (ang + side * yaw_offset).sin_cos();
            LabWinch {
                geometry: CableGeometry {
                    anchor: [snap(big * ca), snap(big * sa)],
                    fairlead: [snap(small * c), snap(small * s)],
                },
                actuator: ActuatorModel::paper(),
            }
        })
        .collect()
}

/// The seeded harmonic series of a [`WaveParams`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct WaveSeries {
    /// Component frequencies [rad/s].
    omega: Vec<f64>,
    /// Force amplitudes [N] and phases [rad].
    force: Vec<(f64, f64)>,
    /// Moment amplitudes [N·m] and phases [rad].
    moment: Vec<(f64, f64)>,
    /// Unit vector of the wave direction.
    dir: [f64; 2],
    mean_drift: f64,
    ramp: f64,
}

impl WaveSeries {
    fn new(p: &WaveParams, rng: &mut Rng) -> WaveSeries {
        let n = p.components;
        let wp = TAU / p.peak_period;
        let (lo, hi) = (0.7 * wp, 3.0 * wp);
        let dw = (hi - lo) / n as f64;
        let omega: Vec<f64> = (0..n)
            .map(|k| lo + (k as f64 + rng.uniform()) * dw)
            .collect();
        let shape: Vec<f64> = omega
            .iter()
            .map(|&w| w.powi(-5) * (-1.25 * (wp / w).powi(4)).exp())
            .collect();
        let total: f64 = shape.iter().sum();
        // Σ a_k²/2 = σ² with σ = significant/2
        let series = |significant: f64, rng: &mut Rng| -> Vec<(f64, f64)> {
            shape
                .iter()
                .map(|&s| {
                    let a = 0.5 * significant * (2.0 * s / total).sqrt();
                    (a, TAU * rng.uniform())
                })
                .collect()
        };
        let force = series(p.significant_force, rng);
        let moment = series(p.significant_moment, rng);
        let (s, c) = p.direction.sin_cos();
        WaveSeries {
            omega,
            force,
            moment,
            dir: [c, s],
            mean_drift: p.mean_drift,
            ramp: p.ramp,
        }
    }

    /// The generalised wave force (surge, sway [N], yaw [N·m]) at time `t`.
    fn excitation(&self, t: f64) -> [f64; 3] {
        let g = if self.ramp > 0.0 && t < self.ramp {
            0.5 * (1.0 - (PI * t / self.ramp).cos())
        } else {
            1.0
        };
        let mut f = self.mean_drift;
        let mut m = 0.0;
        for ((w, &(a, ph)), &(b, ch)) in self.omega.iter().zip(&self.force).zip(&self.moment) {
            f += a * (w * t + ph).cos();
            m += b * (w * t + ch).cos();
        }
        [g * f * self.dir[0], g * f * self.dir[1], g * m]
    }
}

/// The moored platform: body pose and velocity, its winches with their cables, time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MooredPlatform {
    params: PlatformParams,
    waves: WaveSeries,
    geometry: Vec<CableGeometry>,
    winches: Vec<Winch>,
    /// The lumped-disturbance generator of each winch.
    rngs: Vec<Rng>,
    /// `a_i`, the wrench per newton of each cable at the current pose.
    wrench: Vec<[f64; 3]>,
    /// The last shaft command of each winch (held if a step gives none).
    commands: Vec<f64>,
    pose: Pose,
    vel: [f64; 3],
    acc: [f64; 3],
    dt: f64,
    t: f64,
}

impl MooredPlatform {
    /// A platform at rest at the origin, winch `i` holding `initial_tension[i]` with its
    /// drum at θw = 0. Returns the platform and the shaft command of each winch that
    /// holds its initial tension at rest. Each winch's disturbance and the waves have
    /// their own generators split from `seed`.
    ///
    /// Errors name the parameter: `platform.*`, `waves.*`, `winches` (there must be 1
    /// to 8), `initial_tension` (one positive value per winch), or the key within a
    /// winch (`cable.geometry`, `actuator.*`, `effects.*`).
    pub fn new(
        params: PlatformParams,
        waves: WaveParams,
        winches: &[LabWinch],
        dt: f64,
        initial_tension: &[f64],
        seed: u64,
    ) -> Result<(Self, Vec<f64>), PhysicsError> {
        params.validate()?;
        waves.validate()?;
        positive("platform.dt", dt)?;
        let n = winches.len();
        if n == 0 || n > MAX_WINCHES {
            return Err(PhysicsError::InvalidParameter {
                name: "winches",
                value: n as f64,
                reason: "a platform has 1 to 8 winches",
            });
        }
        if initial_tension.len() != n {
            return Err(PhysicsError::InvalidParameter {
                name: "initial_tension",
                value: initial_tension.len() as f64,
                reason: "must give one tension per winch",
            });
        }
        let rest = Pose::default();
        let mut built = Vec::with_capacity(n);
        let mut shafts = Vec::with_capacity(n);
        for (lw, &f) in winches.iter().zip(initial_tension) {
            lw.validate()?;
            positive("initial_tension", f)?;
            let (span, _) = lw.geometry.span(&rest);
            if span.is_nan() || span <= 0.0 {
                return Err(PhysicsError::InvalidParameter {
                    name: "cable.geometry",
                    value: span,
                    reason: "the fairlead at rest coincides with its winch",
                });
            }
            // at rest with θw = 0 the winch holds f when θ̃ gives f in the static model
            let shaft = solve_shaft_for_force(&lw.actuator, f)?;
            built.push(Winch::new(
                lw.actuator,
                dt,
                shaft,
                f,
                span,
                params.cable_ea,
            )?);
            shafts.push(shaft);
        }
        let mut root = Rng::new(seed);
        let wave_series = WaveSeries::new(&waves, &mut root.split(0));
        let rngs = (0..n).map(|i| root.split(1 + i as u64)).collect();
        let geometry: Vec<CableGeometry> = winches.iter().map(|w| w.geometry).collect();
        let wrench = geometry
            .iter()
            .map(|g| g.wrench_per_newton(&rest))
            .collect();
        let mut platform = MooredPlatform {
            params,
            waves: wave_series,
            geometry,
            winches: built,
            rngs,
            wrench,
            commands: shafts.clone(),
            pose: rest,
            vel: [0.0; 3],
            acc: [0.0; 3],
            dt,
            t: 0.0,
        };
        platform.evaluate();
        Ok((platform, shafts))
    }

    /// Simulation time [s].
    pub fn time(&self) -> f64 {
        self.t
    }

    /// The physics step [s].
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Number of winches.
    pub fn winch_count(&self) -> usize {
        self.winches.len()
    }

    /// The true state of winch `i`; all zero for a winch that does not exist.
    pub fn winch(&self, i: usize) -> WinchState {
        self.winches
            .get(i)
            .map_or_else(WinchState::default, |w| w.state)
    }

    /// The true actuator of winch `i`.
    pub fn model(&self, i: usize) -> Option<&ActuatorModel> {
        self.winches.get(i).map(|w| &w.model)
    }

    /// The cables' geometry, winch by winch.
    pub fn geometry(&self) -> &[CableGeometry] {
        &self.geometry
    }

    /// The body's true pose and velocity (basin frame).
    pub fn motion(&self) -> Motion {
        Motion {
            pose: self.pose,
            vel: self.vel,
        }
    }

    /// The body's latest acceleration (surge, sway [m/s²], yaw [rad/s²], basin frame).
    pub fn acceleration(&self) -> [f64; 3] {
        self.acc
    }

    /// The wave excitation (surge, sway [N], yaw [N·m]) at the current time.
    pub fn wave_force(&self) -> [f64; 3] {
        self.waves.excitation(self.t)
    }

    /// The body and cable parameters.
    pub fn params(&self) -> &PlatformParams {
        &self.params
    }

    /// Advances one step with each winch's shaft command `theta_c[i]` [rad]. A winch
    /// without a command holds its previous one; extra commands are ignored.
    ///
    /// Semi-implicit Euler, as the 1-DOF rig: the body acceleration at `t_n` from the
    /// forces at `t_n`, `(M_rb + M_A + Σ m_i a_i a_iᵀ)·ν̇ = τ_waves + τ_damping +
    /// Σ base_i a_i` (the drum inertia `m_i` on the span acceleration `−a_i·ν̇`; the
    /// body-frame added mass and damping rotated to the basin frame, their Coriolis
    /// terms neglected), then the velocity and the pose, then the servos, and the
    /// drums and forces at `t_{n+1}`. A slack cable (`f ≤ 0`) pulls nothing.
    pub fn step(&mut self, theta_c: &[f64]) {
        let dt = self.dt;
        let p = self.params;
        let (s, c) = self.pose.psi.sin_cos();
        let mut rhs = self.waves.excitation(self.t);
        // hydrodynamic damping in the body frame, rotated to the basin frame
        let nu = [
            c * self.vel[0] + s * self.vel[1],
            -s * self.vel[0] + c * self.vel[1],
            self.vel[2],
        ];
        let d: [f64; 3] = std::array::from_fn(|j| {
            -(p.linear_damping[j] * nu[j] + p.quadratic_damping[j] * nu[j].abs() * nu[j])
        });
        rhs[0] += c * d[0] - s * d[1];
        rhs[1] += s * d[0] + c * d[1];
        rhs[2] += d[2];
        // rigid-body and added mass, R·diag·Rᵀ in surge and sway
        let mu = p.mass + p.added_mass[0];
        let mv = p.mass + p.added_mass[1];
        let mut m = [
            [c * c * mu + s * s * mv, c * s * (mu - mv), 0.0],
            [c * s * (mu - mv), s * s * mu + c * c * mv, 0.0],
            [0.0, 0.0, p.inertia + p.added_mass[2]],
        ];
        for (w, a) in self.winches.iter().zip(&self.wrench) {
            if w.base > 0.0 {
                for j in 0..3 {
                    rhs[j] += w.base * a[j];
                    for k in 0..3 {
                        m[j][k] += w.added_mass * a[j] * a[k];
                    }
                }
            }
        }
        let acc = solve3(m, rhs).unwrap_or([0.0; 3]);
        for (v, a) in self.vel.iter_mut().zip(acc) {
            *v += a * dt;
        }
        self.pose.x += self.vel[0] * dt;
        self.pose.y += self.vel[1] * dt;
        self.pose.psi += self.vel[2] * dt;
        self.acc = acc;
        self.t += dt;
        // servos and disturbances to t_{n+1}
        for (i, (w, rng)) in self.winches.iter_mut().zip(&mut self.rngs).enumerate() {
            if let Some(&cmd) = theta_c.get(i) {
                self.commands[i] = cmd;
            }
            w.drive(self.commands[i], dt, rng);
        }
        self.evaluate();
    }

    /// Drum kinematics and forces at the current time from the body state and the
    /// servo outputs: each drum follows its span, eq. (3), and the span acceleration
    /// `−a_i·ν̇` of the latest step (for the inertia term); then the new `a_i`.
    fn evaluate(&mut self) {
        let (t, dt) = (self.t, self.dt);
        let p = self.params;
        for ((w, g), a) in self
            .winches
            .iter_mut()
            .zip(&self.geometry)
            .zip(self.wrench.iter_mut())
        {
            let (span, _) = g.span(&self.pose);
            let rate = g.span_rate(&self.pose, self.vel);
            let span_acc = -(a[0] * self.acc[0] + a[1] * self.acc[1] + a[2] * self.acc[2]);
            w.follow(t, dt, span, rate, span_acc, p.cable_ea, p.cable_creep);
            *a = g.wrench_per_newton(&self.pose);
        }
    }
}

/// Solves the 3×3 system `m·x = b` by Gaussian elimination with partial pivoting;
/// `None` if `m` is singular.
fn solve3(mut m: [[f64; 3]; 3], mut b: [f64; 3]) -> Option<[f64; 3]> {
    for col in 0..3 {
        let piv = (col..3).max_by(|&i, &j| m[i][col].abs().total_cmp(&m[j][col].abs()))?;
        let p = m[piv][col].abs();
        if p.is_nan() || p == 0.0 {
            return None;
        }
        m.swap(col, piv);
        b.swap(col, piv);
        for row in col + 1..3 {
            let k = m[row][col] / m[col][col];
            let pivot_row = m[col];
            for (x, y) in m[row].iter_mut().zip(pivot_row).skip(col) {
                *x -= k * y;
            }
            b[row] -= k * b[col];
        }
    }
    let mut x = [0.0; 3];
    for row in (0..3).rev() {
        let mut s = b[row];
        for j in row + 1..3 {
            s -= m[row][j] * x[j];
        }
        x[row] = s / m[row][row];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actuator::ActuatorParams;

    const DT: f64 = 1.0 / 2400.0;

    fn nominal(n: usize) -> Vec<LabWinch> {
        lab_winches_with(n, 0.0)
            .into_iter()
            .map(|w| LabWinch {
                actuator: ActuatorModel::nominal(ActuatorParams::paper()),
                ..w
            })
            .collect()
    }

    fn build(winches: &[LabWinch], waves: WaveParams, seed: u64) -> (MooredPlatform, Vec<f64>) {
        let f = vec![LAB_PRETENSION; winches.len()];
        MooredPlatform::new(PlatformParams::lab(), waves, winches, DT, &f, seed).unwrap()
    }

    fn max_abs(v: &[f64]) -> f64 {
        v.iter().fold(0.0, |m, x| m.max(x.abs()))
    }

    #[test]
    fn lab_winches_make_the_square_and_the_octagon() {
        let w = lab_winches_with(4, 0.0);
        let want = [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)];
        for (w, (sx, sy)) in w.iter().zip(want) {
            assert_eq!(w.geometry.anchor, [2.0 * sx, 2.0 * sy]);
            assert_eq!(w.geometry.fairlead, [0.25 * sx, 0.25 * sy]);
        }
        for n in [4, 8] {
            let a = crate::allocation_matrix(
                &Pose::default(),
                &lab_winches(n)
                    .iter()
                    .map(|w| w.geometry)
                    .collect::<Vec<_>>(),
            );
            // equal tensions hold the model still ...
            for j in 0..3 {
                let sum: f64 = a.iter().map(|c| c[j]).sum();
                assert!(sum.abs() < 1e-12, "{n} winches, {j}: {sum}");
            }
            // ... and, the cables not radial, each has a yaw moment, alternating
            for (k, c) in a.iter().enumerate() {
                let sign = if k % 2 == 0 { -1.0 } else { 1.0 };
                assert!(sign * c[2] > 0.02, "{n} winches, {k}: {}", c[2]);
            }
        }
    }

    #[test]
    fn a_body_at_rest_stays_at_rest() {
        // nominal actuators: only cable creep (1e-8 m/(N·s), symmetric) acts
        let (mut p, th) = build(&nominal(4), WaveParams::calm(), 1);
        for _ in 0..4800 {
            p.step(&th);
        }
        let m = p.motion();
        assert!(max_abs(&[m.pose.x, m.pose.y, m.pose.psi]) < 1e-9, "{m:?}");
        for i in 0..4 {
            assert!(
                (p.winch(i).f - LAB_PRETENSION).abs() < 1e-4,
                "{}",
                p.winch(i).f
            );
        }
        // the paper's actuators: spring creep, friction and the lumped disturbance
        // (0.004 N) move it only a little
        let (mut p, th) = build(&lab_winches(4), WaveParams::calm(), 1);
        for _ in 0..4800 {
            p.step(&th);
        }
        let m = p.motion();
        assert!(max_abs(&[m.pose.x, m.pose.y]) < 2e-4, "{m:?}");
        assert!(m.pose.psi.abs() < 1e-3, "{m:?}");
        for i in 0..4 {
            assert!(
                (p.winch(i).f - LAB_PRETENSION).abs() < 0.03,
                "{}",
                p.winch(i).f
            );
        }
    }

    #[test]
    fn waves_move_it_boundedly_and_the_cables_stay_taut() {
        let (mut p, th) = build(&lab_winches(4), WaveParams::lab(), 3);
        let (mut xmax, mut psimax) = (0.0f64, 0.0f64);
        let (mut fmin, mut fmax) = (f64::MAX, f64::MIN);
        for _ in 0..(2400 * 20) {
            p.step(&th);
            let m = p.motion();
            xmax = xmax.max(m.pose.x.abs()).max(m.pose.y.abs());
            psimax = psimax.max(m.pose.psi.abs());
            for i in 0..4 {
                fmin = fmin.min(p.winch(i).f);
                fmax = fmax.max(p.winch(i).f);
            }
        }
        assert!(xmax > 0.005 && xmax < 0.2, "excursion {xmax} m");
        assert!(
            psimax > 1e-3 && psimax < 5f64.to_radians(),
            "yaw {psimax} rad"
        );
        assert!(fmin > 2.0 && fmax < 16.0, "tension {fmin}..{fmax} N");
    }

    #[test]
    fn the_drum_speed_follows_the_span_rate() {
        let (mut p, th) = build(&nominal(4), WaveParams::lab(), 4);
        let mut worst = 0.0f64;
        let mut vmax = 0.0f64;
        for n in 0..(2400 * 6) {
            p.step(&th);
            if n > 2400 * 3 {
                let m = p.motion();
                let rate = p.geometry()[1].span_rate(&m.pose, m.vel);
                let v = p.winch(1).theta_w_dot;
                // the stretch part is the tension rate over the cable stiffness
                worst = worst.max((v + rate / 0.06).abs());
                vmax = vmax.max(v.abs());
            }
        }
        assert!(vmax > 0.05, "{vmax}");
        assert!(worst < 0.05 * vmax, "{worst} vs {vmax}");
    }

    #[test]
    fn pulling_a_cable_in_moves_the_body_towards_its_winch() {
        let mut params = PlatformParams::lab();
        params.linear_damping = [60.0, 60.0, 2.0];
        let w = nominal(4);
        let f = [LAB_PRETENSION; 4];
        let (mut p, th) =
            MooredPlatform::new(params, WaveParams::calm(), &w, 1.0 / 1200.0, &f, 1).unwrap();
        let delta = 0.3;
        let mut cmd = th.clone();
        cmd[0] += delta;
        for _ in 0..(1200 * 8) {
            p.step(&cmd);
        }
        let m = p.motion();
        // along the diagonal towards winch 0 at (2, 2)
        assert!(m.pose.x > 0.0 && (m.pose.x - m.pose.y).abs() < 1e-6 * m.pose.x);
        assert!(m.pose.psi.abs() < 1e-9);
        // the cable: spring k_θ,r/r0 in series with EA/l; the side cables add T/l each
        let k_theta = ActuatorParams::paper().k_theta_r;
        let r0 = 0.06;
        let l = 1.75 * std::f64::consts::SQRT_2;
        let k = 1.0 / (r0 / k_theta + l / params.cable_ea);
        let kg = LAB_PRETENSION / l;
        let d = k * r0 * delta / (2.0 * k + 2.0 * kg);
        let df = k * r0 * delta - k * d;
        let moved = m.pose.x.hypot(m.pose.y);
        assert!((moved - d).abs() < 0.1 * d, "moved {moved} m, expected {d}");
        let got = p.winch(0).f - LAB_PRETENSION;
        assert!((got - df).abs() < 0.1 * df, "Δf {got} N, expected {df}");
        // the opposite cable is stretched by the motion: its tension rises by k·d
        let opp = p.winch(2).f - LAB_PRETENSION;
        assert!((opp - k * d).abs() < 0.1 * k * d, "{opp}");
    }

    #[test]
    fn one_to_eight_winches_build_and_run() {
        for n in [1, 2, 3, 8] {
            let (mut p, th) = build(&lab_winches(n), WaveParams::lab(), 5);
            for _ in 0..(2400 * 3) {
                p.step(&th);
            }
            let m = p.motion();
            assert!(m.pose.x.is_finite() && m.pose.y.is_finite() && m.pose.psi.is_finite());
            assert_eq!(p.winch_count(), n);
            if n == 8 {
                for i in 0..8 {
                    let f = p.winch(i).f;
                    assert!(f > 2.0 && f < 16.0, "{i}: {f}");
                }
                assert!(max_abs(&[m.pose.x, m.pose.y, 0.0]) < 0.1);
            }
        }
        // winches that do not exist read zero
        let (p, _) = build(&lab_winches(2), WaveParams::calm(), 5);
        assert_eq!(p.winch(7), WinchState::default());
        assert!(p.model(7).is_none());
    }

    #[test]
    fn a_run_is_deterministic_for_its_seed() {
        let run = |seed| {
            let (mut p, th) = build(&lab_winches(4), WaveParams::lab(), seed);
            for _ in 0..2400 * 3 {
                p.step(&th);
            }
            p
        };
        assert_eq!(run(7), run(7));
        assert_ne!(run(7).motion(), run(8).motion());
    }

    #[test]
    fn the_wave_force_has_its_significant_amplitude() {
        let w = WaveParams {
            mean_drift: 0.0,
            ramp: 0.0,
            ..WaveParams::lab()
        };
        let s = WaveSeries::new(&w, &mut Rng::new(9));
        let n = 20_000;
        let (mut fx2, mut m2) = (0.0, 0.0);
        for k in 0..n {
            let e = s.excitation(k as f64 * 0.05);
            fx2 += e[0] * e[0] + e[1] * e[1];
            m2 += e[2] * e[2];
        }
        let sf = 2.0 * (fx2 / n as f64).sqrt();
        let sm = 2.0 * (m2 / n as f64).sqrt();
        assert!((sf - 3.0).abs() < 0.3, "{sf}");
        assert!((sm - 0.2).abs() < 0.02, "{sm}");
        // the ramp starts from zero
        let r = WaveSeries::new(&WaveParams::lab(), &mut Rng::new(9));
        assert_eq!(r.excitation(0.0), [0.0; 3]);
    }

    #[test]
    fn bad_parameters_are_named() {
        let w = lab_winches(4);
        let f = [LAB_PRETENSION; 4];
        let err = |p: PlatformParams, waves: WaveParams, w: &[LabWinch], f: &[f64]| {
            MooredPlatform::new(p, waves, w, DT, f, 1)
                .unwrap_err()
                .to_string()
        };
        let mut p = PlatformParams::lab();
        p.mass = -1.0;
        assert!(err(p, WaveParams::lab(), &w, &f).contains("platform.mass"));
        let mut p = PlatformParams::lab();
        p.quadratic_damping[2] = f64::NAN;
        assert!(err(p, WaveParams::lab(), &w, &f).contains("platform.quadratic_damping"));
        let mut waves = WaveParams::lab();
        waves.peak_period = 0.0;
        assert!(err(PlatformParams::lab(), waves, &w, &f).contains("waves.peak_period"));
        waves = WaveParams::lab();
        waves.components = 0;
        assert!(err(PlatformParams::lab(), waves, &w, &f).contains("waves.components"));
        let nine = lab_winches(9);
        assert!(
            err(PlatformParams::lab(), WaveParams::lab(), &nine, &[8.0; 9]).contains("`winches`")
        );
        assert!(err(PlatformParams::lab(), WaveParams::lab(), &[], &[]).contains("`winches`"));
        assert!(
            err(PlatformParams::lab(), WaveParams::lab(), &w, &f[..3]).contains("initial_tension")
        );
        assert!(err(
            PlatformParams::lab(),
            WaveParams::lab(),
            &w,
            &[8.0, 8.0, -1.0, 8.0]
        )
        .contains("initial_tension"));
        let mut bad = w.clone();
        bad[1].geometry.anchor = bad[1].geometry.fairlead;
        assert!(err(PlatformParams::lab(), WaveParams::lab(), &bad, &f).contains("cable.geometry"));
        let mut bad = w.clone();
        bad[2].actuator.actuator.k_theta_r = 0.0;
        assert!(
            err(PlatformParams::lab(), WaveParams::lab(), &bad, &f).contains("actuator.k_theta_r")
        );
        let e = MooredPlatform::new(PlatformParams::lab(), WaveParams::lab(), &w, 0.0, &f, 1)
            .unwrap_err()
            .to_string();
        assert!(e.contains("platform.dt"), "{e}");
    }

    #[test]
    fn solve3_solves_and_refuses_singular() {
        let m = [[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]];
        let x = [1.0, -2.0, 0.5];
        let b: [f64; 3] = std::array::from_fn(|i| (0..3).map(|j| m[i][j] * x[j]).sum());
        let got = solve3(m, b).unwrap();
        for i in 0..3 {
            assert!((got[i] - x[i]).abs() < 1e-12);
        }
        assert!(solve3([[1.0, 2.0, 0.0], [2.0, 4.0, 0.0], [0.0, 0.0, 1.0]], b).is_none());
    }
}
