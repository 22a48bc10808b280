//! One winch of the paper's actuator with its cable, as every rig uses it: servo (1),
//! clockspring and drum (4)/(5) with their effects, and the cable of eq. (3) whose
//! span the rig dictates. The drum follows the span geometrically and, with the
//! [`CABLE_LAG`], the cable's stretch and creep; the drum inertia is handed to the rig
//! as an added mass on the span.

use crate::actuator::{ActuatorModel, DrumState};
use crate::error::PhysicsError;
use crate::rig::{WinchState, CABLE_LAG};
use crate::servo::Servo;
use dsp::Rng;
use serde::{Deserialize, Serialize};

/// One winch with its cable.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(crate) struct Winch {
    pub(crate) model: ActuatorModel,
    pub(crate) servo: Servo,
    pub(crate) state: WinchState,
    /// Unstretched cable length at θw = 0.
    pub(crate) l0: f64,
    /// Accumulated cable creep ζ_c [m].
    pub(crate) creep: f64,
    /// Lumped disturbance f4 (Gauss-Markov state) [N].
    pub(crate) f4: f64,
    /// The part of θw due to cable stretch and creep [rad].
    pub(crate) stretch: f64,
    /// The force without its inertia term at the current state [N].
    pub(crate) base: f64,
    /// The drum inertia seen along the span, `(r0/r)·I_w,r/r` [kg].
    pub(crate) added_mass: f64,
}

impl Winch {
    /// A winch at rest with θw = 0, its shaft (and servo) at `theta_s`, holding `f`
    /// on a cable of span `span` [m] and axial stiffness `ea` [N].
    pub(crate) fn new(
        model: ActuatorModel,
        dt: f64,
        theta_s: f64,
        f: f64,
        span: f64,
        ea: f64,
    ) -> Result<Winch, PhysicsError> {
        let servo = Servo::new(
            model.servo_delay(),
            model.effects.servo_dynamics,
            model.effects.backlash,
            dt,
            theta_s,
        )?;
        let mut w = Winch {
            model,
            servo,
            state: WinchState {
                theta_s,
                theta_w: 0.0,
                theta_w_dot: 0.0,
                theta_w_ddot: 0.0,
                f,
            },
            l0: span * (1.0 - f / ea),
            creep: 0.0,
            f4: 0.0,
            stretch: 0.0,
            base: f,
            added_mass: 0.0,
        };
        w.stretch = w.theta_w_for(span, f, ea, 0.0) - w.theta_w_for(span, 0.0, ea, 0.0);
        Ok(w)
    }

    /// The drum angle that makes the cable span `l_w` at force `f`, eq. (3):
    /// `l_w = l0 − r0θw − ½k_rθw² + f·l_w/k0 + ζ_c`.
    pub(crate) fn theta_w_for(&self, l_w: f64, f: f64, ea: f64, creep: f64) -> f64 {
        let r0 = self.model.actuator.r0;
        let k_r = self.model.k_r();
        let s = self.l0 - l_w + f * l_w / ea + creep;
        if k_r.abs() < 1e-12 {
            s / r0
        } else {
            let disc = (r0 * r0 + 2.0 * k_r * s).max(0.0);
            (disc.sqrt() - r0) / k_r
        }
    }

    /// Advances the drive one step with shaft command `theta_c` (servo, eq. (1)) and
    /// the lumped disturbance `f4` with `rng`.
    pub(crate) fn drive(&mut self, theta_c: f64, dt: f64, rng: &mut Rng) {
        self.state.theta_s = self.servo.step(theta_c);
        if let Some(d) = self.model.effects.lumped_disturbance {
            let a = (-dt / d.correlation_time).exp();
            self.f4 = a * self.f4 + d.std * (1.0 - a * a).sqrt() * rng.normal();
        }
    }

    /// Drum kinematics and force at time `t` for a cable span `l_w` [m] growing at
    /// `l_w_dot` [m/s] with acceleration `l_w_ddot` [m/s²] (for the inertia term):
    /// the drum follows the span by eq. (3) and, lagged by [`CABLE_LAG`], the stretch
    /// `f·l_w/k0` and creep `ζ_c`; then the force of eq. (5) and the creep to the
    /// next step at `creep_rate` [m/(N·s)].
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn follow(
        &mut self,
        t: f64,
        dt: f64,
        l_w: f64,
        l_w_dot: f64,
        l_w_ddot: f64,
        ea: f64,
        creep_rate: f64,
    ) {
        // the drum follows the cable geometry and, with a lag, its stretch
        let geometric = self.theta_w_for(l_w, 0.0, ea, 0.0);
        let target = self.theta_w_for(l_w, self.state.f, ea, self.creep) - geometric;
        let stretch = self.stretch + dt / (CABLE_LAG + dt) * (target - self.stretch);
        let theta_w = geometric + stretch;
        let r = self.model.radius(theta_w, self.state.f);
        let theta_w_dot = -l_w_dot / r + (stretch - self.stretch) / dt;
        self.stretch = stretch;
        let q = DrumState {
            theta_spring: self.servo.spring_end(),
            theta_w,
            theta_w_dot,
        };
        let s = self.model.force_split(t, &q, self.state.f, self.f4);
        self.base = s.base;
        self.added_mass = -s.inertia_gain / r;
        self.state.theta_w = theta_w;
        self.state.theta_w_dot = theta_w_dot;
        self.state.theta_w_ddot = -l_w_ddot / r;
        self.state.f = self.base + self.added_mass * l_w_ddot;
        self.creep += creep_rate * self.state.f.max(0.0) * dt;
    }
}

/// The force of `model` at rest with θw = 0 and the spring end at `theta_s`, with
/// `f_prev` the force the model's force-dependent terms see (eq. 5's static part).
pub(crate) fn force_at_rest(model: &ActuatorModel, theta_s: f64, f_prev: f64) -> f64 {
    model.force(
        0.0,
        &DrumState {
            theta_spring: theta_s,
            theta_w: 0.0,
            theta_w_dot: 0.0,
        },
        0.0,
        f_prev,
        0.0,
    )
}

/// The shaft angle at which the static force of `model` equals `f` (θw = 0, at rest),
/// by Newton's method on the monotone spring characteristic.
pub(crate) fn solve_shaft_for_force(model: &ActuatorModel, f: f64) -> Result<f64, PhysicsError> {
    let force = |m: &ActuatorModel, th: f64| force_at_rest(m, th, f);
    let a = model.actuator;
    let mut th = f / a.k_theta_r + a.theta_0;
    for _ in 0..50 {
        let g = force(model, th) - f;
        if g.abs() < 1e-12 {
            return Ok(th);
        }
        let h = 1e-6;
        let d = (force(model, th + h) - force(model, th - h)) / (2.0 * h);
        if !(d.is_finite() && d > 0.0) {
            break;
        }
        th -= g / d;
    }
    if (force(model, th) - f).abs() < 1e-6 {
        Ok(th)
    } else {
        Err(PhysicsError::InvalidParameter {
            name: "initial force",
            value: f,
            reason: "no shaft angle of the winch at rest gives this force (beyond its spring's range, or the spring characteristic is not monotone)",
        })
    }
}
