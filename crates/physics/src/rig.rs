//! The paper's 1-DOF test rig (section II-D, Figure 9): a mass on a suspension spring,
//! pulled from below by Actuator 1 (the force-controlled winch) and, in Configuration
//! 2, by Actuator 2, which drives the motion by tracking a shaft angle trajectory.

use crate::actuator::{ActuatorModel, ActuatorParams};
use crate::cable_winch::{force_at_rest, solve_shaft_for_force, Winch};
use crate::effects::{CoulombFriction, DrumInertia, Effects, ViscousDamping};
use crate::error::{non_negative, positive, PhysicsError};
use dsp::Rng;
use serde::{Deserialize, Serialize};

/// Time constant [s] with which the drum follows the cable's stretch. The axial
/// cable-drum dynamics are fast, but not instant; without this lag the stretch rate
/// and dry friction form an algebraic loop that chatters at the step rate.
pub const CABLE_LAG: f64 = 0.05;

/// The two actuator configurations of Figure 9.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Configuration {
    /// Configuration 1: the end effector is fixed to the roof suspension point.
    FixedEndEffector,
    /// Configuration 2: Actuator 2 moves the mass.
    Driven,
}

/// Mechanical parameters of the rig.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigParams {
    /// Which configuration.
    pub configuration: Configuration,
    /// Moving mass [kg].
    pub mass: f64,
    /// Suspension spring stiffness [N/m].
    pub k_suspension: f64,
    /// Viscous damping of the mass [N·s/m].
    pub damping: f64,
    /// Cable length from drum to mass at rest [m].
    pub cable_length: f64,
    /// Cable axial stiffness `k0` of Hooke's law (force per unit strain, EA) [N].
    pub cable_ea: f64,
    /// Cable creep rate `ζ̇_c = rate·f` [m/(N·s)].
    pub cable_creep: f64,
}

impl RigParams {
    /// The rig used for the paper's tests. The mass and springs are chosen so that the
    /// fast trajectory of Table 2 gives Actuator 1 a drum speed amplitude of about
    /// 1.36 rad/s (Test 5) and the slow one an end effector amplitude of about 26 cm.
    pub fn paper(configuration: Configuration) -> Self {
        RigParams {
            configuration,
            mass: 1.0,
            k_suspension: 40.0,
            damping: 5.0,
            cable_length: 1.2,
            cable_ea: 8000.0,
            cable_creep: 1e-8,
        }
    }

    /// Checks every parameter.
    pub fn validate(&self) -> Result<(), PhysicsError> {
        positive("rig.mass", self.mass)?;
        non_negative("rig.k_suspension", self.k_suspension)?;
        non_negative("rig.damping", self.damping)?;
        positive("rig.cable_length", self.cable_length)?;
        positive("rig.cable_ea", self.cable_ea)?;
        non_negative("rig.cable_creep", self.cable_creep)
    }
}

/// Actuator 2 of the paper's rig, the motion driver: a smaller, stiffer winch.
pub fn driver_actuator() -> ActuatorModel {
    ActuatorModel {
        actuator: ActuatorParams {
            k_theta_r: 6.0,
            theta_0: 0.3,
            tau_cs: 0.006,
            r0: 0.03,
        },
        effects: Effects {
            coulomb_friction: Some(CoulombFriction { c_s: 0.05 }),
            viscous_damping: Some(ViscousDamping { c_w: 0.02 }),
            drum_inertia: Some(DrumInertia { inertia: 0.006 }),
            ..Effects::default()
        },
    }
}

/// What a winch's sensors would see if they were perfect, at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WinchState {
    /// Motor shaft angle θs [rad].
    pub theta_s: f64,
    /// Drum angle θw [rad].
    pub theta_w: f64,
    /// Drum speed θ̇w [rad/s].
    pub theta_w_dot: f64,
    /// Drum acceleration θ̈w [rad/s²].
    pub theta_w_ddot: f64,
    /// Cable force at the end effector f [N].
    pub f: f64,
}

/// The rig: mass position `y` (up, away from the winches), both winches, and time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MassSpringRig {
    params: RigParams,
    winches: [Winch; 2],
    y: f64,
    y_dot: f64,
    preload: f64,
    dt: f64,
    t: f64,
    rng: Rng,
}

impl MassSpringRig {
    /// A rig at rest at `y = 0` with Actuator 1 holding `f1` and Actuator 2 commanded
    /// to `theta_c2` (ignored in Configuration 1). Returns the rig and the shaft
    /// command of Actuator 1 that holds `f1` at rest.
    pub fn new(
        params: RigParams,
        actuator1: ActuatorModel,
        actuator2: ActuatorModel,
        dt: f64,
        f1: f64,
        theta_c2: f64,
        seed: u64,
    ) -> Result<(Self, f64), PhysicsError> {
        params.validate()?;
        actuator1.validate()?;
        actuator2.validate()?;
        positive("rig.dt", dt)?;
        let mut rng = Rng::new(seed);
        let make = |model: ActuatorModel, theta_s: f64, f: f64| {
            Winch::new(model, dt, theta_s, f, params.cable_length, params.cable_ea)
        };
        // Actuator 1 at rest with θw = 0 holds f1 when θ̃ gives f1 in the static model.
        let theta_c1 = solve_shaft_for_force(&actuator1, f1)?;
        let f2 = if params.configuration == Configuration::Driven {
            force_at_rest(&actuator2, theta_c2, f1)
        } else {
            0.0
        };
        if params.configuration == Configuration::Driven && f2 <= 0.0 {
            return Err(PhysicsError::InvalidParameter {
                name: "trajectory.offset",
                value: theta_c2,
                reason: "Actuator 2 starts with a slack cable; raise its shaft offset",
            });
        }
        let w1 = make(actuator1, theta_c1, f1)?;
        let w2 = make(actuator2, theta_c2, f2)?;
        let mut rig = MassSpringRig {
            params,
            winches: [w1, w2],
            y: 0.0,
            y_dot: 0.0,
            preload: f1 + f2,
            dt,
            t: 0.0,
            rng: rng.split(1),
        };
        rig.evaluate(0.0);
        Ok((rig, theta_c1))
    }

    /// Simulation time [s].
    pub fn time(&self) -> f64 {
        self.t
    }

    /// The true state of winch `i` (0: Actuator 1, 1: Actuator 2).
    pub fn winch(&self, i: usize) -> WinchState {
        self.winches[i].state
    }

    /// The actuator model of winch `i`.
    pub fn model(&self, i: usize) -> &ActuatorModel {
        &self.winches[i].model
    }

    /// Mass position `y` [m] (up, away from the winches) and speed [m/s].
    pub fn mass_position(&self) -> (f64, f64) {
        (self.y, self.y_dot)
    }

    /// Advances one step with the shaft commands of both actuators.
    pub fn step(&mut self, theta_c1: f64, theta_c2: f64) {
        let dt = self.dt;
        let p = self.params;
        let driven = p.configuration == Configuration::Driven;
        // mass acceleration at t_n from the forces evaluated at t_n; the drum inertia
        // (θ̈w = −ÿ/r) acts as an added mass and is solved together with it
        let y_ddot = if driven {
            let added: f64 = self.winches.iter().map(|w| w.added_mass).sum();
            let base: f64 = self.winches.iter().map(|w| w.base).sum();
            let spring = -p.k_suspension * self.y - p.damping * self.y_dot;
            (self.preload + spring - base) / (p.mass + added)
        } else {
            0.0
        };
        if driven {
            self.y_dot += y_ddot * dt;
            self.y += self.y_dot * dt;
        }
        self.t += dt;
        // servos and disturbances to t_{n+1}
        for (w, cmd) in self.winches.iter_mut().zip([theta_c1, theta_c2]) {
            w.drive(cmd, dt, &mut self.rng);
        }
        self.evaluate(y_ddot);
    }

    /// Drum kinematics and forces at the current time from the mass state and the
    /// servo outputs; `y_ddot` is the latest mass acceleration (for the inertia term).
    fn evaluate(&mut self, y_ddot: f64) {
        let dt = self.dt;
        let t = self.t;
        let p = self.params;
        let driven = p.configuration == Configuration::Driven;
        let l_w = p.cable_length + self.y;
        for (i, w) in self.winches.iter_mut().enumerate() {
            if i == 1 && !driven {
                continue;
            }
            w.follow(t, dt, l_w, self.y_dot, y_ddot, p.cable_ea, p.cable_creep);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::EeTrajectory;

    const DT: f64 = 1.0 / 2400.0;

    #[test]
    fn rig_at_rest_stays_at_rest() {
        let p = RigParams::paper(Configuration::Driven);
        let m1 = ActuatorModel::nominal(ActuatorParams::paper());
        let m2 = driver_actuator();
        let (mut rig, th1) = MassSpringRig::new(p, m1, m2, DT, 8.0, 3.0, 1).unwrap();
        for _ in 0..2400 {
            rig.step(th1, 3.0);
        }
        let w = rig.winch(0);
        // only cable creep (1e-8 m/(N·s)) moves it: 8 N·1 s → 8e-8 m → ~1e-5 N
        assert!((w.f - 8.0).abs() < 3e-5, "{}", w.f);
        assert!(rig.mass_position().0.abs() < 1e-6);
    }

    #[test]
    fn fast_trajectory_gives_the_papers_drum_speed() {
        let p = RigParams::paper(Configuration::Driven);
        let m1 = ActuatorModel::paper();
        let m2 = driver_actuator();
        let traj = EeTrajectory::fast(3.0);
        let (mut rig, th1) = MassSpringRig::new(p, m1, m2, DT, 8.0, traj.theta(0.0), 1).unwrap();
        let mut vmax: f64 = 0.0;
        for n in 0..(2400 * 20) {
            // Actuator 1 ideally force-controlled: shaft follows the drum
            let th = th1 + rig.winch(0).theta_w;
            rig.step(th, traj.theta(n as f64 * DT));
            if n > 2400 * 12 {
                vmax = vmax.max(rig.winch(0).theta_w_dot.abs());
            }
        }
        assert!((vmax - 1.36).abs() < 0.15, "drum speed amplitude {vmax}");
        assert!(rig.winch(1).f > 0.0);
    }

    #[test]
    fn dry_friction_and_cable_stretch_do_not_chatter() {
        // a loaded, still drum: its speed must stay at the (tiny) creep rate, not
        // flip sign from step to step
        let p = RigParams::paper(Configuration::FixedEndEffector);
        let (mut rig, th1) = MassSpringRig::new(
            p,
            ActuatorModel::paper(),
            driver_actuator(),
            DT,
            8.0,
            0.0,
            1,
        )
        .unwrap();
        let mut worst: f64 = 0.0;
        for n in 0..(2400 * 5) {
            rig.step(th1, 0.0);
            if n > 2400 {
                worst = worst.max(rig.winch(0).theta_w_dot.abs());
            }
        }
        assert!(worst < 1e-3, "drum speed {worst} rad/s on a still rig");
    }

    #[test]
    fn fixed_end_effector_drum_moves_only_by_cable_stretch() {
        let p = RigParams::paper(Configuration::FixedEndEffector);
        let m1 = ActuatorModel::nominal(ActuatorParams::paper());
        let (mut rig, th1) = MassSpringRig::new(p, m1, driver_actuator(), DT, 8.0, 0.0, 1).unwrap();
        for _ in 0..2400 {
            rig.step(th1 + 0.5, 0.0);
        }
        let w = rig.winch(0);
        // more tension: the cable stretches and the drum turns in by Δf·l/(EA·r0)
        let df = w.f - 8.0;
        assert!(df > 3.5 && df < 4.2, "{df}");
        let expect = df * 1.2 / (8000.0 * 0.06);
        assert!(
            (w.theta_w - expect).abs() < 0.2 * expect,
            "{} vs {expect}",
            w.theta_w
        );
    }
}
