//! The actuator model of paper section II: servo (1), drum radius (2), clockspring,
//! and the end-effector force (4)/(5).

use crate::effects::*;
use crate::error::{at_most, finite, non_negative, positive, PhysicsError};
use serde::{Deserialize, Serialize};

/// Velocity scale [rad/s] of the smoothed sign used for dry friction: `tanh(θ̇/ε)`.
/// Keeps a resting drum from chattering between ±c_s.
pub const FRICTION_SMOOTHING: f64 = 2e-3;

/// The shape of [`StribeckFriction`]: `exp(−(θ̇w/v_st)²)·tanh(θ̇w/ε)` with the dry
/// friction's smoothed sign ([`FRICTION_SMOOTHING`]); the effect's force is
/// `−c_st` times it. The sign of the speed, decaying with `|θ̇w|` over `v_st`.
pub fn stribeck_shape(theta_w_dot: f64, v_st: f64) -> f64 {
    (-(theta_w_dot / v_st).powi(2)).exp() * (theta_w_dot / FRICTION_SMOOTHING).tanh()
}

/// A parameter's physical range: the largest magnitude and the reason given when beyond.
type Range = (f64, &'static str);
const FORCE: Range = (1e6, "beyond the physical range: at most 1e6 N in magnitude");
const STIFFNESS: Range = (1e6, "beyond the physical range: at most 1e6 N/rad");
const DAMPING: Range = (1e6, "beyond the physical range: at most 1e6 N·s/rad");
const INERTIA: Range = (1e6, "beyond the physical range: at most 1e6 N·s²/rad");
const QUADRATIC: Range = (
    1e6,
    "beyond the physical range: at most 1e6 N/rad² in magnitude",
);
const ANGLE: Range = (
    1e4,
    "beyond the physical range: at most 1e4 rad in magnitude",
);
const ANGLE_RATE: Range = (
    1e3,
    "beyond the physical range: at most 1e3 rad/s in magnitude",
);
const DELAY: Range = (
    1.0,
    "beyond the physical range of a position drive's delay: at most 1 s",
);
const TIME: Range = (1e7, "beyond the physical range: at most 1e7 s");
const RADIUS: Range = (10.0, "beyond the physical range of a drum: at most 10 m");
const WINDING: Range = (
    1.0,
    "beyond the physical range: at most 1 m/rad in magnitude",
);
const COMPLIANCE: Range = (1.0, "beyond the physical range: at most 1 m/N in magnitude");
const BACKLASH: Range = (
    std::f64::consts::TAU,
    "beyond the physical range: a dead band of at most one turn (6.28 rad)",
);
const FREQUENCY: Range = (1e6, "beyond the physical range: at most 1e6 rad/s");
const DAMPING_RATIO: Range = (1e3, "beyond the physical range: at most 1e3");
const RELATIVE_RATE: Range = (1.0, "beyond the physical range: at most 1 /s in magnitude");
const SPEED: Range = (1e4, "beyond the physical range: at most 1e4 rad/s");

/// A parameter's sign check (`positive`, `non_negative`, `finite`), then its range.
fn check(
    name: &'static str,
    value: f64,
    sign: fn(&'static str, f64) -> Result<(), PhysicsError>,
    range: Range,
) -> Result<(), PhysicsError> {
    sign(name, value)?;
    at_most(name, value, range.0, range.1)
}

/// The nominal actuator parameters: what a lab knows about its winch.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorParams {
    /// Clockspring stiffness at the reference radius `k_θ,r` [N/rad].
    pub k_theta_r: f64,
    /// Clockspring equilibrium offset `θ0` [rad].
    pub theta_0: f64,
    /// Servo delay `τ_cs` of eq. (1) [s].
    pub tau_cs: f64,
    /// Drum radius at initialisation `r0` [m].
    pub r0: f64,
}

impl ActuatorParams {
    /// The paper's rig: `r0` = 60 mm, `k_θ,r` = 8.235 N/rad (Remark 1: 0.056 N =
    /// 5 ms · 1.36 rad/s · k), `τ_cs` = 6.2 ms (Table 3), `θ0` = 0.3 rad.
    pub fn paper() -> Self {
        ActuatorParams {
            k_theta_r: 8.235,
            theta_0: 0.30,
            tau_cs: 0.0062,
            r0: 0.06,
        }
    }

    /// Checks every parameter: its sign and its physical range.
    pub fn validate(&self) -> Result<(), PhysicsError> {
        check("actuator.k_theta_r", self.k_theta_r, positive, STIFFNESS)?;
        check("actuator.theta_0", self.theta_0, finite, ANGLE)?;
        check("actuator.tau_cs", self.tau_cs, non_negative, DELAY)?;
        check("actuator.r0", self.r0, positive, RADIUS)
    }
}

/// A winch actuator: nominal parameters and the effects switched on. This is also the
/// model-file form (`[actuator]`, `[effects.<id>]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorModel {
    /// Nominal parameters.
    pub actuator: ActuatorParams,
    /// Effects switched on.
    #[serde(default)]
    pub effects: Effects,
}

/// The drum and spring-end state that enters the force model.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DrumState {
    /// Spring end on the motor side (θs after any backlash) [rad].
    pub theta_spring: f64,
    /// Drum angle θw [rad].
    pub theta_w: f64,
    /// Drum speed θ̇w [rad/s].
    pub theta_w_dot: f64,
}

/// The force of eq. (5) split as `f = base + inertia_gain·θ̈w`, so that a rig can solve
/// the drum inertia together with its own dynamics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceSplit {
    /// All of `f` but the inertia term [N].
    pub base: f64,
    /// `∂f/∂θ̈w = −(r0/r)·I_w,r` [N·s²/rad].
    pub inertia_gain: f64,
}

impl ActuatorModel {
    /// The paper's actuator with every effect at the size the paper reports (Table 4,
    /// section II): Coulomb friction 0.03 N, viscous damping, inertia 0.006 N·s²/rad,
    /// angle-dependent moment (−0.02, −0.1) N, cable winding, radius uncertainty,
    /// spring creep and a small lumped disturbance.
    pub fn paper() -> Self {
        ActuatorModel {
            actuator: ActuatorParams::paper(),
            effects: Effects {
                coulomb_friction: Some(CoulombFriction { c_s: 0.03 }),
                viscous_damping: Some(ViscousDamping { c_w: 0.02 }),
                drum_inertia: Some(DrumInertia { inertia: 0.006 }),
                angle_dependent_moment: Some(AngleDependentMoment {
                    b_sin: -0.02,
                    b_cos: -0.1,
                }),
                winding_radius: Some(WindingRadius { k_r: 3.2e-6 }),
                radius_uncertainty: Some(RadiusUncertainty {
                    per_newton: 2e-6,
                    settling_amplitude: 0.0,
                    settling_phase: 0.0,
                }),
                spring_creep: Some(SpringCreep {
                    k_rate: -2e-6,
                    theta_0_rate: 1e-6,
                }),
                lumped_disturbance: Some(LumpedDisturbance {
                    std: 0.004,
                    correlation_time: 0.3,
                }),
                ..Effects::default()
            },
        }
    }

    /// The nominal model only: no effect switched on.
    pub fn nominal(actuator: ActuatorParams) -> Self {
        ActuatorModel {
            actuator,
            effects: Effects::default(),
        }
    }

    /// Checks the nominal parameters and every effect's.
    pub fn validate(&self) -> Result<(), PhysicsError> {
        self.actuator.validate()?;
        let e = &self.effects;
        if let Some(x) = e.coulomb_friction {
            check("effects.coulomb_friction.c_s", x.c_s, non_negative, FORCE)?;
        }
        if let Some(x) = e.viscous_damping {
            check("effects.viscous_damping.c_w", x.c_w, non_negative, DAMPING)?;
        }
        if let Some(x) = e.drum_inertia {
            check(
                "effects.drum_inertia.inertia",
                x.inertia,
                non_negative,
                INERTIA,
            )?;
        }
        if let Some(x) = e.angle_dependent_moment {
            check(
                "effects.angle_dependent_moment.b_sin",
                x.b_sin,
                finite,
                FORCE,
            )?;
            check(
                "effects.angle_dependent_moment.b_cos",
                x.b_cos,
                finite,
                FORCE,
            )?;
        }
        if let Some(x) = e.servo_delay {
            check("effects.servo_delay.tau", x.tau, non_negative, DELAY)?;
        }
        if let Some(x) = e.stiffness_change {
            check(
                "effects.stiffness_change.k_theta_r",
                x.k_theta_r,
                positive,
                STIFFNESS,
            )?;
            check("effects.stiffness_change.at", x.at, non_negative, TIME)?;
            check("effects.stiffness_change.ramp", x.ramp, non_negative, TIME)?;
        }
        if let Some(x) = e.spring_offset_change {
            check(
                "effects.spring_offset_change.theta_0",
                x.theta_0,
                finite,
                ANGLE,
            )?;
            check("effects.spring_offset_change.at", x.at, non_negative, TIME)?;
            check(
                "effects.spring_offset_change.ramp",
                x.ramp,
                non_negative,
                TIME,
            )?;
        }
        if let Some(x) = e.spring_nonlinearity {
            check("effects.spring_nonlinearity.k2", x.k2, finite, QUADRATIC)?;
        }
        if let Some(x) = e.winding_radius {
            check("effects.winding_radius.k_r", x.k_r, finite, WINDING)?;
        }
        if let Some(x) = e.backlash {
            check("effects.backlash.b", x.b, non_negative, BACKLASH)?;
        }
        if let Some(x) = e.force_sensor_bias {
            check("effects.force_sensor_bias.b0", x.b0, finite, FORCE)?;
        }
        if let Some(x) = e.servo_dynamics {
            check("effects.servo_dynamics.omega", x.omega, positive, FREQUENCY)?;
            check(
                "effects.servo_dynamics.zeta",
                x.zeta,
                positive,
                DAMPING_RATIO,
            )?;
        }
        if let Some(x) = e.radius_uncertainty {
            check(
                "effects.radius_uncertainty.per_newton",
                x.per_newton,
                finite,
                COMPLIANCE,
            )?;
            check(
                "effects.radius_uncertainty.settling_amplitude",
                x.settling_amplitude,
                finite,
                RADIUS,
            )?;
            check(
                "effects.radius_uncertainty.settling_phase",
                x.settling_phase,
                finite,
                ANGLE,
            )?;
        }
        if let Some(x) = e.spring_creep {
            check(
                "effects.spring_creep.k_rate",
                x.k_rate,
                finite,
                RELATIVE_RATE,
            )?;
            check(
                "effects.spring_creep.theta_0_rate",
                x.theta_0_rate,
                finite,
                ANGLE_RATE,
            )?;
        }
        if let Some(x) = e.lumped_disturbance {
            check("effects.lumped_disturbance.std", x.std, non_negative, FORCE)?;
            check(
                "effects.lumped_disturbance.correlation_time",
                x.correlation_time,
                positive,
                TIME,
            )?;
        }
        if let Some(x) = e.stribeck_friction {
            check(
                "effects.stribeck_friction.c_st",
                x.c_st,
                non_negative,
                FORCE,
            )?;
            check("effects.stribeck_friction.v_st", x.v_st, positive, SPEED)?;
        }
        if let Some(x) = e.second_harmonic_moment {
            check(
                "effects.second_harmonic_moment.b2_sin",
                x.b2_sin,
                finite,
                FORCE,
            )?;
            check(
                "effects.second_harmonic_moment.b2_cos",
                x.b2_cos,
                finite,
                FORCE,
            )?;
        }
        Ok(())
    }

    /// The true servo delay `τ_cs` of eq. (1): the [`ServoDelay`] effect if on, else nominal.
    pub fn servo_delay(&self) -> f64 {
        self.effects
            .servo_delay
            .map_or(self.actuator.tau_cs, |d| d.tau)
    }

    /// The winding slope `k_r` of eq. (2), 0 when the effect is off.
    pub fn k_r(&self) -> f64 {
        self.effects.winding_radius.map_or(0.0, |w| w.k_r)
    }

    /// Clockspring stiffness `k_θ,r` at time `t`: nominal, any [`StiffnessChange`], and
    /// [`SpringCreep`].
    pub fn k_theta_r_at(&self, t: f64) -> f64 {
        let mut k = self.actuator.k_theta_r;
        if let Some(c) = self.effects.stiffness_change {
            k += (c.k_theta_r - k) * ramp(t, c.at, c.ramp);
        }
        if let Some(c) = self.effects.spring_creep {
            k *= 1.0 + c.k_rate * t;
        }
        k
    }

    /// Clockspring offset `θ0` at time `t`: nominal, any [`SpringOffsetChange`], and
    /// [`SpringCreep`].
    pub fn theta_0_at(&self, t: f64) -> f64 {
        let mut th = self.actuator.theta_0;
        if let Some(c) = self.effects.spring_offset_change {
            th += (c.theta_0 - th) * ramp(t, c.at, c.ramp);
        }
        if let Some(c) = self.effects.spring_creep {
            th += c.theta_0_rate * t;
        }
        th
    }

    /// Paper eq. (2): effective radius `r = r0 + k_r·θw + δ_f + δ_s`, with the
    /// force-dependent `δ_f` evaluated at the force `f`.
    pub fn radius(&self, theta_w: f64, f: f64) -> f64 {
        let a = &self.actuator;
        let mut r = a.r0 + self.k_r() * theta_w;
        if let Some(u) = self.effects.radius_uncertainty {
            r += -u.per_newton * f + u.settling_amplitude * (theta_w + u.settling_phase).sin();
        }
        r
    }

    /// Paper eq. (4)/(5), split into the part without inertia and the inertia gain.
    ///
    /// `f = (r0/r)·[k_θ,r·θ̃ + k2·θ̃² + f2(θw) − I_w,r·θ̈w − c_w,r·θ̇w − c_s,r·sgn(θ̇w)
    ///        − c_st·exp(−(θ̇w/v_st)²)·sgn(θ̇w) + f4]`
    /// with `θ̃ = θ_spring − θw − θ0`, `f2(θw) = b_sin·sin θw + b_cos·cos θw +
    /// b2_sin·sin 2θw + b2_cos·cos 2θw` and `sgn(x) = tanh(x/ε)` (see
    /// [`FRICTION_SMOOTHING`]); `f_prev` is the force of the previous instant (for the
    /// force-dependent radius), `f4` the lumped disturbance. Every effect that is off
    /// contributes nothing.
    pub fn force_split(&self, t: f64, q: &DrumState, f_prev: f64, f4: f64) -> ForceSplit {
        let e = &self.effects;
        let r = self.radius(q.theta_w, f_prev);
        let scale = self.actuator.r0 / r;
        let theta_tilde = q.theta_spring - q.theta_w - self.theta_0_at(t);
        let mut m = self.k_theta_r_at(t) * theta_tilde + f4;
        if let Some(n) = e.spring_nonlinearity {
            m += n.k2 * theta_tilde * theta_tilde;
        }
        if let Some(a) = e.angle_dependent_moment {
            m += a.b_sin * q.theta_w.sin() + a.b_cos * q.theta_w.cos();
        }
        if let Some(h) = e.second_harmonic_moment {
            let w2 = 2.0 * q.theta_w;
            m += h.b2_sin * w2.sin() + h.b2_cos * w2.cos();
        }
        if let Some(c) = e.viscous_damping {
            m -= c.c_w * q.theta_w_dot;
        }
        if let Some(c) = e.coulomb_friction {
            m -= c.c_s * (q.theta_w_dot / FRICTION_SMOOTHING).tanh();
        }
        if let Some(s) = e.stribeck_friction {
            // `validate` requires v_st > 0; a zero speed would be 0/0 at rest
            if s.v_st > 0.0 {
                m -= s.c_st * stribeck_shape(q.theta_w_dot, s.v_st);
            }
        }
        let inertia = e.drum_inertia.map_or(0.0, |i| i.inertia);
        ForceSplit {
            base: scale * m,
            inertia_gain: -scale * inertia,
        }
    }

    /// Paper eq. (5): the end-effector force at drum acceleration `theta_w_ddot`.
    pub fn force(&self, t: f64, q: &DrumState, theta_w_ddot: f64, f_prev: f64, f4: f64) -> f64 {
        let s = self.force_split(t, q, f_prev, f4);
        s.base + s.inertia_gain * theta_w_ddot
    }
}

/// 0 before `at`, 1 after `at + ramp`, linear between.
fn ramp(t: f64, at: f64, ramp: f64) -> f64 {
    if t < at {
        0.0
    } else if ramp <= 0.0 || t >= at + ramp {
        1.0
    } else {
        (t - at) / ramp
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn still(theta_spring: f64, theta_w: f64) -> DrumState {
        DrumState {
            theta_spring,
            theta_w,
            theta_w_dot: 0.0,
        }
    }

    #[test]
    fn nominal_force_is_linear_spring() {
        let m = ActuatorModel::nominal(ActuatorParams::paper());
        // θ̃ = 1.5 − 0.2 − 0.3 = 1.0 rad → f = 8.235 N
        let f = m.force(0.0, &still(1.5, 0.2), 0.0, 8.0, 0.0);
        assert!((f - 8.235).abs() < 1e-12);
    }

    #[test]
    fn effects_enter_with_paper_signs() {
        let mut m = ActuatorModel::nominal(ActuatorParams::paper());
        m.effects.coulomb_friction = Some(CoulombFriction { c_s: 0.03 });
        m.effects.viscous_damping = Some(ViscousDamping { c_w: 0.02 });
        m.effects.drum_inertia = Some(DrumInertia { inertia: 0.006 });
        m.effects.angle_dependent_moment = Some(AngleDependentMoment {
            b_sin: -0.02,
            b_cos: -0.1,
        });
        let q = DrumState {
            theta_spring: 1.5,
            theta_w: 0.2,
            theta_w_dot: 1.0,
        };
        let f = m.force(0.0, &q, 2.0, 8.0, 0.0);
        let expect = 8.235 - 0.006 * 2.0 - 0.02 * 1.0 - 0.03 * (1.0f64 / 2e-3).tanh()
            + (-0.02 * 0.2f64.sin() - 0.1 * 0.2f64.cos());
        assert!((f - expect).abs() < 1e-12, "{f} vs {expect}");
    }

    fn moving(theta_w: f64, theta_w_dot: f64) -> DrumState {
        DrumState {
            theta_spring: theta_w + 1.3,
            theta_w,
            theta_w_dot,
        }
    }

    #[test]
    fn second_harmonic_moment_adds_its_two_lobed_term() {
        let nominal = ActuatorModel::nominal(ActuatorParams::paper());
        let mut m = nominal;
        m.effects.second_harmonic_moment = Some(SecondHarmonicMoment {
            b2_sin: 0.03,
            b2_cos: -0.05,
        });
        for (w, wd) in [(0.2, 0.0), (0.2, 1.0), (-1.1, -0.3), (3.0, 0.05)] {
            let q = moving(w, wd);
            let df = m.force(0.0, &q, 0.5, 8.0, 0.0) - nominal.force(0.0, &q, 0.5, 8.0, 0.0);
            let expect = 0.03 * (2.0 * w).sin() - 0.05 * (2.0 * w).cos();
            assert!((df - expect).abs() < 1e-12, "θw {w}: {df} vs {expect}");
        }
        // at θw = π/4 only the sine lobe, + b2_sin; at θw = 0 only the cosine, + b2_cos
        let at = |w: f64| {
            m.force(0.0, &moving(w, 0.0), 0.0, 8.0, 0.0)
                - nominal.force(0.0, &moving(w, 0.0), 0.0, 8.0, 0.0)
        };
        assert!((at(std::f64::consts::FRAC_PI_4) - 0.03).abs() < 1e-12);
        assert!((at(0.0) + 0.05).abs() < 1e-12);
        // period π, not 2π: the second harmonic, not the first
        assert!((at(0.7) - at(0.7 + std::f64::consts::PI)).abs() < 1e-12);
        assert!(at(0.7).abs() > 0.02);
        assert!((at(0.7 + std::f64::consts::FRAC_PI_2) + at(0.7)).abs() < 1e-12);
        // inside the radius scaling, like every moment: (r0/r)·term
        m.effects.winding_radius = Some(WindingRadius { k_r: 0.001 });
        let mut wound = nominal;
        wound.effects.winding_radius = m.effects.winding_radius;
        let q = still(11.3, 10.0);
        let df = m.force(0.0, &q, 0.0, 8.0, 0.0) - wound.force(0.0, &q, 0.0, 8.0, 0.0);
        let expect = 0.06 / 0.07 * (0.03 * 20.0f64.sin() - 0.05 * 20.0f64.cos());
        assert!((df - expect).abs() < 1e-12, "{df} vs {expect}");
    }

    #[test]
    fn stribeck_friction_opposes_motion_and_decays_with_speed() {
        let nominal = ActuatorModel::nominal(ActuatorParams::paper());
        let mut m = nominal;
        m.effects.stribeck_friction = Some(StribeckFriction {
            c_st: 0.04,
            v_st: 0.2,
        });
        let df = |wd: f64| {
            let q = moving(0.4, wd);
            m.force(0.0, &q, 1.5, 8.0, 0.0) - nominal.force(0.0, &q, 1.5, 8.0, 0.0)
        };
        // the form: −c_st·exp(−(θ̇w/v_st)²)·tanh(θ̇w/ε)
        for wd in [-0.5, -0.2, -0.01, 0.001, 0.05, 0.2, 0.3, 1.0] {
            let expect = -0.04 * (-(wd / 0.2f64).powi(2)).exp() * (wd / FRICTION_SMOOTHING).tanh();
            assert!(
                (df(wd) - expect).abs() < 1e-12,
                "θ̇w {wd}: {} vs {expect}",
                df(wd)
            );
            assert!((stribeck_shape(wd, 0.2) + expect / 0.04).abs() < 1e-15);
        }
        // opposes the drum speed, odd in it, zero at rest
        assert!(df(0.05) < 0.0 && df(-0.05) > 0.0);
        assert!((df(0.05) + df(-0.05)).abs() < 1e-15);
        assert_eq!(df(0.0), 0.0);
        // nearly c_st just above the smoothing speed; c_st/e at v_st; gone well above
        assert!((df(0.02) + 0.04).abs() < 0.04 * 0.011, "{}", df(0.02));
        assert!((df(0.2) + 0.04 / std::f64::consts::E).abs() < 1e-12);
        assert!(df(1.0).abs() < 0.04 * 1e-10);
        // on top of Coulomb friction with the same smoothed sign: the two add
        let mut both = m;
        both.effects.coulomb_friction = Some(CoulombFriction { c_s: 0.03 });
        let mut coulomb = nominal;
        coulomb.effects.coulomb_friction = both.effects.coulomb_friction;
        let q = moving(0.4, 0.1);
        let d = both.force(0.0, &q, 0.0, 8.0, 0.0) - coulomb.force(0.0, &q, 0.0, 8.0, 0.0);
        assert!((d - df(0.1)).abs() < 1e-12);
        // not an inertia term
        assert_eq!(
            m.force_split(0.0, &q, 8.0, 0.0).inertia_gain,
            nominal.force_split(0.0, &q, 8.0, 0.0).inertia_gain
        );
    }

    #[test]
    fn new_effects_off_or_zero_leave_the_force_unchanged() {
        let paper = ActuatorModel::paper();
        let mut zero = paper;
        zero.effects.stribeck_friction = Some(StribeckFriction {
            c_st: 0.0,
            v_st: 0.2,
        });
        zero.effects.second_harmonic_moment = Some(SecondHarmonicMoment {
            b2_sin: 0.0,
            b2_cos: 0.0,
        });
        let mut on = zero;
        on.effects.stribeck_friction = Some(StribeckFriction {
            c_st: 0.01,
            v_st: 0.2,
        });
        on.effects.second_harmonic_moment = Some(SecondHarmonicMoment {
            b2_sin: 0.01,
            b2_cos: 0.01,
        });
        let mut off = on;
        off.effects.disable(EffectId::StribeckFriction);
        off.effects.disable(EffectId::SecondHarmonicMoment);
        assert_eq!(off, paper);
        for (w, wd) in [(0.2, 0.0), (0.2, 0.1), (-2.0, -0.4), (5.0, 1.3)] {
            let q = moving(w, wd);
            let f = |m: &ActuatorModel| m.force(3.0, &q, 0.7, 8.0, 0.002);
            assert_eq!(f(&zero).to_bits(), f(&paper).to_bits(), "θw {w} θ̇w {wd}");
            assert_eq!(f(&off).to_bits(), f(&paper).to_bits());
            assert_ne!(f(&on), f(&paper));
        }
    }

    #[test]
    fn winding_radius_scales_force() {
        let mut m = ActuatorModel::nominal(ActuatorParams::paper());
        m.effects.winding_radius = Some(WindingRadius { k_r: 0.001 });
        let f = m.force(0.0, &still(11.3, 10.0), 0.0, 8.0, 0.0);
        // θ̃ = 1.0, r = 0.06 + 0.01 → f = 8.235·0.06/0.07
        assert!((f - 8.235 * 0.06 / 0.07).abs() < 1e-12);
    }

    #[test]
    fn stiffness_and_offset_changes_ramp_in() {
        let mut m = ActuatorModel::nominal(ActuatorParams::paper());
        m.effects.stiffness_change = Some(StiffnessChange {
            k_theta_r: 7.6,
            at: 300.0,
            ramp: 20.0,
        });
        m.effects.spring_offset_change = Some(SpringOffsetChange {
            theta_0: 0.36,
            at: 300.0,
            ramp: 0.0,
        });
        assert_eq!(m.k_theta_r_at(299.0), 8.235);
        assert!((m.k_theta_r_at(310.0) - (8.235 + 7.6) / 2.0).abs() < 1e-12);
        assert_eq!(m.k_theta_r_at(400.0), 7.6);
        assert_eq!(m.theta_0_at(299.9), 0.30);
        assert_eq!(m.theta_0_at(300.0), 0.36);
    }

    #[test]
    fn bad_parameters_are_named() {
        let mut m = ActuatorModel::paper();
        m.actuator.k_theta_r = -1.0;
        let e = m.validate().unwrap_err();
        assert!(e.to_string().contains("actuator.k_theta_r"), "{e}");
        let mut m = ActuatorModel::paper();
        m.effects.backlash = Some(Backlash { b: f64::NAN });
        assert!(m
            .validate()
            .unwrap_err()
            .to_string()
            .contains("effects.backlash.b"));
        let mut m = ActuatorModel::paper();
        m.effects.stribeck_friction = Some(StribeckFriction {
            c_st: 0.01,
            v_st: 0.0,
        });
        let e = m.validate().unwrap_err().to_string();
        assert!(e.contains("effects.stribeck_friction.v_st"), "{e}");
        m.effects.stribeck_friction = Some(StribeckFriction {
            c_st: -0.01,
            v_st: 0.2,
        });
        let e = m.validate().unwrap_err().to_string();
        assert!(e.contains("effects.stribeck_friction.c_st"), "{e}");
        m.effects.stribeck_friction = None;
        m.effects.second_harmonic_moment = Some(SecondHarmonicMoment {
            b2_sin: 0.0,
            b2_cos: f64::INFINITY,
        });
        let e = m.validate().unwrap_err().to_string();
        assert!(e.contains("effects.second_harmonic_moment.b2_cos"), "{e}");
        assert!(ActuatorModel::paper().validate().is_ok());
    }

    #[test]
    fn parameters_beyond_the_physical_range_are_named_with_the_limit() {
        let mut m = ActuatorModel::paper();
        m.effects.coulomb_friction = Some(CoulombFriction { c_s: 1e300 });
        assert_eq!(
            m.validate().unwrap_err().to_string(),
            "invalid parameter `effects.coulomb_friction.c_s` = 1e300: beyond the physical range: at most 1e6 N in magnitude"
        );
        m.effects.coulomb_friction = Some(CoulombFriction { c_s: 1e6 });
        assert!(m.validate().is_ok());
        let mut m = ActuatorModel::paper();
        m.effects.angle_dependent_moment = Some(AngleDependentMoment {
            b_sin: -2e6,
            b_cos: 0.0,
        });
        let e = m.validate().unwrap_err().to_string();
        assert!(
            e.contains("`effects.angle_dependent_moment.b_sin` = -2000000:"),
            "{e}"
        );
        let mut m = ActuatorModel::paper();
        m.actuator.tau_cs = 5.0;
        let e = m.validate().unwrap_err().to_string();
        assert!(
            e.contains("`actuator.tau_cs` = 5") && e.contains("at most 1 s"),
            "{e}"
        );
        let mut m = ActuatorModel::paper();
        m.actuator.r0 = 60.0;
        let e = m.validate().unwrap_err().to_string();
        assert!(
            e.contains("`actuator.r0` = 60") && e.contains("at most 10 m"),
            "{e}"
        );
    }
}
