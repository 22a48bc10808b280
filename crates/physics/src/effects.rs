//! The named physical effects of the winch actuator (paper section II).
//!
//! Each effect is a small documented type with its parameters. The simulator switches
//! an effect on by setting it in [`Effects`]; the discrepancy tool names an effect by
//! its [`EffectId`]. Force-like parameters are in force units at the reference radius
//! `r0` (the paper's `(·)_r` convention: a moment divided by `r0`).

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The identifier of a physical effect: the contract shared by the simulator, the model
/// files and the discrepancy tool.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EffectId {
    /// Dry friction in the drum bearing and cable: `−c_s·sgn(θ̇w)` in f.
    CoulombFriction,
    /// Viscous damping of the drum: `−c_w·θ̇w` in f.
    ViscousDamping,
    /// Drum, spring and cable inertia: `−I·θ̈w` in f.
    DrumInertia,
    /// Clockspring mass imbalance and eccentricity: `b_sin·sin θw + b_cos·cos θw` in f.
    AngleDependentMoment,
    /// Drive delay: `θs(t) = θc(t − tau)`.
    ServoDelay,
    /// `k_θ,r` other than nominal, from time `at` on.
    StiffnessChange,
    /// `θ0` other than nominal, from time `at` on.
    SpringOffsetChange,
    /// Quadratic clockspring characteristic: `+k2·θ̃²` in f.
    SpringNonlinearity,
    /// Radius grows with wound cable, `r = r0 + k_r·θw`: f scaled by `r0/r`.
    WindingRadius,
    /// Dead band between motor shaft and spring end of full width `b`.
    Backlash,
    /// Load cell offset: `+b0` in f.
    ForceSensorBias,
    /// Extra dry friction at low drum speed (Stribeck):
    /// `−c_st·exp(−(θ̇w/v_st)²)·sgn(θ̇w)` in f.
    StribeckFriction,
    /// Second harmonic of the angle-dependent moment:
    /// `b2_sin·sin 2θw + b2_cos·cos 2θw` in f.
    SecondHarmonicMoment,
}

impl EffectId {
    /// Every effect, in a fixed order.
    pub const ALL: [EffectId; 13] = [
        EffectId::CoulombFriction,
        EffectId::ViscousDamping,
        EffectId::DrumInertia,
        EffectId::AngleDependentMoment,
        EffectId::ServoDelay,
        EffectId::StiffnessChange,
        EffectId::SpringOffsetChange,
        EffectId::SpringNonlinearity,
        EffectId::WindingRadius,
        EffectId::Backlash,
        EffectId::ForceSensorBias,
        EffectId::StribeckFriction,
        EffectId::SecondHarmonicMoment,
    ];

    /// The snake_case id used in files and reports.
    pub fn as_str(self) -> &'static str {
        match self {
            EffectId::CoulombFriction => "coulomb_friction",
            EffectId::ViscousDamping => "viscous_damping",
            EffectId::DrumInertia => "drum_inertia",
            EffectId::AngleDependentMoment => "angle_dependent_moment",
            EffectId::ServoDelay => "servo_delay",
            EffectId::StiffnessChange => "stiffness_change",
            EffectId::SpringOffsetChange => "spring_offset_change",
            EffectId::SpringNonlinearity => "spring_nonlinearity",
            EffectId::WindingRadius => "winding_radius",
            EffectId::Backlash => "backlash",
            EffectId::ForceSensorBias => "force_sensor_bias",
            EffectId::StribeckFriction => "stribeck_friction",
            EffectId::SecondHarmonicMoment => "second_harmonic_moment",
        }
    }

    /// The physics in a few plain words.
    pub fn describe(self) -> &'static str {
        match self {
            EffectId::CoulombFriction => "dry friction in the drum bearing and cable",
            EffectId::ViscousDamping => "viscous damping of the drum",
            EffectId::DrumInertia => "drum, spring and cable inertia",
            EffectId::AngleDependentMoment => "clockspring mass imbalance or drum eccentricity",
            EffectId::ServoDelay => "a drive delay other than the model's",
            EffectId::StiffnessChange => "a clockspring stiffness other than the model's",
            EffectId::SpringOffsetChange => {
                "a clockspring equilibrium offset other than the model's"
            }
            EffectId::SpringNonlinearity => "a quadratic clockspring characteristic",
            EffectId::WindingRadius => "drum radius growing with the wound cable",
            EffectId::Backlash => "a dead band between motor shaft and spring",
            EffectId::ForceSensorBias => "a load cell offset",
            EffectId::StribeckFriction => "extra dry friction at low drum speed (Stribeck)",
            EffectId::SecondHarmonicMoment => {
                "a second harmonic of the angle-dependent moment (drum out of round, spring mass)"
            }
        }
    }
}

impl fmt::Display for EffectId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// An effect id that is not one of [`EffectId::ALL`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("unknown effect `{0}` (known: coulomb_friction, viscous_damping, drum_inertia, angle_dependent_moment, servo_delay, stiffness_change, spring_offset_change, spring_nonlinearity, winding_radius, backlash, force_sensor_bias, stribeck_friction, second_harmonic_moment)")]
pub struct UnknownEffect(pub String);

impl FromStr for EffectId {
    type Err = UnknownEffect;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        EffectId::ALL
            .into_iter()
            .find(|e| e.as_str() == s)
            .ok_or_else(|| UnknownEffect(s.to_string()))
    }
}

/// Dry friction in the drum bearing and cable, eq. (5): `−c_s,r·sgn(θ̇w)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoulombFriction {
    /// Friction force `c_s,r` [N].
    pub c_s: f64,
}

/// Viscous damping of the drum, eq. (5): `−c_w,r·θ̇w`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViscousDamping {
    /// Damping `c_w,r` [N·s/rad].
    pub c_w: f64,
}

/// Effective inertia of drum, spring and cable, eq. (5): `−I_w,r·θ̈w`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DrumInertia {
    /// Inertia `I_w,r` [N·s²/rad].
    pub inertia: f64,
}

/// Angle-dependent moment `f2(θw) = b_sin·sin θw + b_cos·cos θw` (section V-B, Test 3),
/// mainly the clockspring's unsymmetric mass distribution.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AngleDependentMoment {
    /// Sine coefficient [N].
    pub b_sin: f64,
    /// Cosine coefficient [N].
    pub b_cos: f64,
}

/// The drive's delay `τ_cs` of eq. (1): `θs(t) = θc(t − tau)`. The total delay, which
/// replaces the nominal one.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoDelay {
    /// Total delay [s].
    pub tau: f64,
}

/// A clockspring stiffness `k_θ,r` that takes effect at time `at` (0: from the start),
/// reached over `ramp` seconds (0: a step). Models creep, deformation and warm-up.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StiffnessChange {
    /// New stiffness [N/rad].
    pub k_theta_r: f64,
    /// Time of the change [s].
    pub at: f64,
    /// Duration of a linear transition [s].
    #[serde(default)]
    pub ramp: f64,
}

/// A clockspring equilibrium offset `θ0` that takes effect at time `at`, reached over
/// `ramp` seconds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpringOffsetChange {
    /// New offset [rad].
    pub theta_0: f64,
    /// Time of the change [s].
    pub at: f64,
    /// Duration of a linear transition [s].
    #[serde(default)]
    pub ramp: f64,
}

/// A quadratic clockspring characteristic: `+k2·θ̃²` in f.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpringNonlinearity {
    /// Quadratic coefficient [N/rad²].
    pub k2: f64,
}

/// The effective radius growing with wound cable, eq. (2): `r = r0 + k_r·θw`, so the
/// force at `r0` is scaled by `r0/r`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindingRadius {
    /// Winding slope `k_r = d_c/(2π n_w)` [m/rad].
    pub k_r: f64,
}

/// A dead band of full width `b` between motor shaft and spring: the spring end lags
/// `θs` by up to `b/2`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Backlash {
    /// Full width of the dead band [rad].
    pub b: f64,
}

/// A load cell offset: `+b0` in the measured force.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForceSensorBias {
    /// Offset [N].
    pub b0: f64,
}

/// Stribeck friction: dry friction that is larger near standstill and decays with the
/// drum speed, `−c_st·exp(−(θ̇w/v_st)²)·sgn(θ̇w)` in f, on top of any
/// [`CoulombFriction`] (same smoothed sign, see
/// [`crate::actuator::stribeck_shape`]). `v_st` must be > 0.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StribeckFriction {
    /// Extra friction force at standstill `c_st` [N].
    pub c_st: f64,
    /// Stribeck speed `v_st` [rad/s].
    pub v_st: f64,
}

/// Second harmonic of the angle-dependent moment, `b2_sin·sin 2θw + b2_cos·cos 2θw` in
/// f: a drum out of round, a spring mass distribution with two lobes.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SecondHarmonicMoment {
    /// Sine coefficient [N].
    pub b2_sin: f64,
    /// Cosine coefficient [N].
    pub b2_cos: f64,
}

/// Second-order servo dynamics `h(s) = ω²/(s² + 2ζωs + ω²)` of eq. (1), on top of the
/// pure delay. The paper finds `h(s) = 1` on its rig.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoDynamics {
    /// Natural frequency ω [rad/s].
    pub omega: f64,
    /// Damping ratio ζ.
    pub zeta: f64,
}

/// The radius uncertainties of eq. (2): force-dependent `δ_f = −c_f·f` (the cable digs
/// into the layers under tension) and settling `δ_s = a_s·sin(θw + φ_s)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RadiusUncertainty {
    /// `c_f` [m/N].
    pub per_newton: f64,
    /// `a_s` [m].
    pub settling_amplitude: f64,
    /// `φ_s` [rad].
    pub settling_phase: f64,
}

/// Slow linear drift of the clockspring characteristics (material creep, warm-up).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpringCreep {
    /// Relative stiffness drift [1/s].
    pub k_rate: f64,
    /// Offset drift [rad/s].
    pub theta_0_rate: f64,
}

/// The lumped unmodelled disturbance `f4` of eq. (5), as coloured (first-order
/// Gauss-Markov) noise.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LumpedDisturbance {
    /// Standard deviation [N].
    pub std: f64,
    /// Correlation time [s].
    pub correlation_time: f64,
}

/// The effects switched on in an actuator. `None` is off. The first eleven fields and
/// the last two are the named effects of [`EffectId`]; the rest are further physics
/// the simulator carries.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Effects {
    /// See [`CoulombFriction`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coulomb_friction: Option<CoulombFriction>,
    /// See [`ViscousDamping`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub viscous_damping: Option<ViscousDamping>,
    /// See [`DrumInertia`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drum_inertia: Option<DrumInertia>,
    /// See [`AngleDependentMoment`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle_dependent_moment: Option<AngleDependentMoment>,
    /// See [`ServoDelay`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub servo_delay: Option<ServoDelay>,
    /// See [`StiffnessChange`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stiffness_change: Option<StiffnessChange>,
    /// See [`SpringOffsetChange`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spring_offset_change: Option<SpringOffsetChange>,
    /// See [`SpringNonlinearity`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spring_nonlinearity: Option<SpringNonlinearity>,
    /// See [`WindingRadius`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub winding_radius: Option<WindingRadius>,
    /// See [`Backlash`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub backlash: Option<Backlash>,
    /// See [`ForceSensorBias`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub force_sensor_bias: Option<ForceSensorBias>,
    /// See [`ServoDynamics`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub servo_dynamics: Option<ServoDynamics>,
    /// See [`RadiusUncertainty`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius_uncertainty: Option<RadiusUncertainty>,
    /// See [`SpringCreep`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spring_creep: Option<SpringCreep>,
    /// See [`LumpedDisturbance`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lumped_disturbance: Option<LumpedDisturbance>,
    /// See [`StribeckFriction`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stribeck_friction: Option<StribeckFriction>,
    /// See [`SecondHarmonicMoment`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub second_harmonic_moment: Option<SecondHarmonicMoment>,
}

impl Effects {
    /// The named effects that are switched on, in [`EffectId::ALL`] order.
    pub fn enabled(&self) -> Vec<EffectId> {
        EffectId::ALL
            .into_iter()
            .filter(|&id| self.is_enabled(id))
            .collect()
    }

    /// Whether the named effect is on.
    pub fn is_enabled(&self, id: EffectId) -> bool {
        match id {
            EffectId::CoulombFriction => self.coulomb_friction.is_some(),
            EffectId::ViscousDamping => self.viscous_damping.is_some(),
            EffectId::DrumInertia => self.drum_inertia.is_some(),
            EffectId::AngleDependentMoment => self.angle_dependent_moment.is_some(),
            EffectId::ServoDelay => self.servo_delay.is_some(),
            EffectId::StiffnessChange => self.stiffness_change.is_some(),
            EffectId::SpringOffsetChange => self.spring_offset_change.is_some(),
            EffectId::SpringNonlinearity => self.spring_nonlinearity.is_some(),
            EffectId::WindingRadius => self.winding_radius.is_some(),
            EffectId::Backlash => self.backlash.is_some(),
            EffectId::ForceSensorBias => self.force_sensor_bias.is_some(),
            EffectId::StribeckFriction => self.stribeck_friction.is_some(),
            EffectId::SecondHarmonicMoment => self.second_harmonic_moment.is_some(),
        }
    }

    /// The parameters of a named effect as `(name, value)` pairs, `None` if it is off.
    pub fn params(&self, id: EffectId) -> Option<Vec<(&'static str, f64)>> {
        Some(match id {
            EffectId::CoulombFriction => vec![("c_s", self.coulomb_friction?.c_s)],
            EffectId::ViscousDamping => vec![("c_w", self.viscous_damping?.c_w)],
            EffectId::DrumInertia => vec![("inertia", self.drum_inertia?.inertia)],
            EffectId::AngleDependentMoment => {
                let e = self.angle_dependent_moment?;
                vec![("b_sin", e.b_sin), ("b_cos", e.b_cos)]
            }
            EffectId::ServoDelay => vec![("tau", self.servo_delay?.tau)],
            EffectId::StiffnessChange => {
                let e = self.stiffness_change?;
                vec![("k_theta_r", e.k_theta_r), ("at", e.at)]
            }
            EffectId::SpringOffsetChange => {
                let e = self.spring_offset_change?;
                vec![("theta_0", e.theta_0), ("at", e.at)]
            }
            EffectId::SpringNonlinearity => vec![("k2", self.spring_nonlinearity?.k2)],
            EffectId::WindingRadius => vec![("k_r", self.winding_radius?.k_r)],
            EffectId::Backlash => vec![("b", self.backlash?.b)],
            EffectId::ForceSensorBias => vec![("b0", self.force_sensor_bias?.b0)],
            EffectId::StribeckFriction => {
                let e = self.stribeck_friction?;
                vec![("c_st", e.c_st), ("v_st", e.v_st)]
            }
            EffectId::SecondHarmonicMoment => {
                let e = self.second_harmonic_moment?;
                vec![("b2_sin", e.b2_sin), ("b2_cos", e.b2_cos)]
            }
        })
    }

    /// Switch a named effect off.
    pub fn disable(&mut self, id: EffectId) {
        match id {
            EffectId::CoulombFriction => self.coulomb_friction = None,
            EffectId::ViscousDamping => self.viscous_damping = None,
            EffectId::DrumInertia => self.drum_inertia = None,
            EffectId::AngleDependentMoment => self.angle_dependent_moment = None,
            EffectId::ServoDelay => self.servo_delay = None,
            EffectId::StiffnessChange => self.stiffness_change = None,
            EffectId::SpringOffsetChange => self.spring_offset_change = None,
            EffectId::SpringNonlinearity => self.spring_nonlinearity = None,
            EffectId::WindingRadius => self.winding_radius = None,
            EffectId::Backlash => self.backlash = None,
            EffectId::ForceSensorBias => self.force_sensor_bias = None,
            EffectId::StribeckFriction => self.stribeck_friction = None,
            EffectId::SecondHarmonicMoment => self.second_harmonic_moment = None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_round_trip_through_strings() {
        for id in EffectId::ALL {
            assert_eq!(id.as_str().parse::<EffectId>().unwrap(), id);
        }
        let err = "stribeck".parse::<EffectId>().unwrap_err();
        assert!(err.to_string().contains("unknown effect `stribeck`"));
    }

    #[test]
    fn params_and_enabled_agree() {
        let mut e = Effects {
            coulomb_friction: Some(CoulombFriction { c_s: 0.03 }),
            angle_dependent_moment: Some(AngleDependentMoment {
                b_sin: -0.02,
                b_cos: -0.1,
            }),
            ..Effects::default()
        };
        assert_eq!(
            e.enabled(),
            vec![EffectId::CoulombFriction, EffectId::AngleDependentMoment]
        );
        assert_eq!(
            e.params(EffectId::AngleDependentMoment).unwrap(),
            vec![("b_sin", -0.02), ("b_cos", -0.1)]
        );
        assert!(e.params(EffectId::Backlash).is_none());
        e.disable(EffectId::CoulombFriction);
        assert_eq!(e.enabled(), vec![EffectId::AngleDependentMoment]);
    }
}
