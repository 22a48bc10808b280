//! The position-controlled servo of eq. (1), `θs/θc = h(s)·e^{−τ_cs s}`, and the
//! backlash between motor shaft and spring.

use crate::effects::{Backlash, ServoDynamics};
use crate::error::{non_negative, positive, PhysicsError};
use serde::{Deserialize, Serialize};

/// A pure delay at a fixed step, with linear interpolation between steps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DelayLine {
    buf: Vec<f64>,
    head: usize,
    steps: f64,
}

impl DelayLine {
    /// A delay of `delay` seconds at step `dt`, filled with `initial`.
    pub fn new(delay: f64, dt: f64, initial: f64) -> Result<Self, PhysicsError> {
        non_negative("servo.delay", delay)?;
        positive("servo.dt", dt)?;
        let steps = delay / dt;
        if steps > 1e7 {
            return Err(PhysicsError::InvalidParameter {
                name: "servo.delay",
                value: delay,
                reason: "longer than 1e7 simulation steps",
            });
        }
        let len = steps.ceil() as usize + 2;
        Ok(DelayLine {
            buf: vec![initial; len],
            head: 0,
            steps,
        })
    }

    /// Pushes the input held over this step, `[t_n, t_n+1)`, and returns the output at
    /// the step's end, `x(t_n+1 − delay)` (linear between samples; the newest input
    /// for a delay under one step).
    pub fn step(&mut self, x: f64) -> f64 {
        let n = self.buf.len();
        self.head = (self.head + 1) % n;
        self.buf[self.head] = x;
        let back = (self.steps - 1.0).max(0.0);
        let i = back.floor() as usize;
        let frac = back - i as f64;
        let a = self.buf[(self.head + n - i) % n];
        if frac == 0.0 {
            return a;
        }
        let b = self.buf[(self.head + n - i - 1) % n];
        a + frac * (b - a)
    }
}

/// The servo: pure delay, optional second-order `h(s)`, then backlash to the spring end.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Servo {
    delay: DelayLine,
    dynamics: Option<ServoDynamics>,
    dt: f64,
    /// Shaft angle and rate of the second-order stage.
    pos: f64,
    vel: f64,
    backlash: Option<Backlash>,
    spring_end: f64,
}

impl Servo {
    /// A servo at rest at `theta_0`.
    pub fn new(
        tau_cs: f64,
        dynamics: Option<ServoDynamics>,
        backlash: Option<Backlash>,
        dt: f64,
        theta_0: f64,
    ) -> Result<Self, PhysicsError> {
        if let Some(d) = dynamics {
            positive("effects.servo_dynamics.omega", d.omega)?;
            positive("effects.servo_dynamics.zeta", d.zeta)?;
            if d.omega * dt > 0.5 {
                return Err(PhysicsError::InvalidParameter {
                    name: "effects.servo_dynamics.omega",
                    value: d.omega,
                    reason: "too fast for the simulation step (omega·dt must be <= 0.5)",
                });
            }
        }
        Ok(Servo {
            delay: DelayLine::new(tau_cs, dt, theta_0)?,
            dynamics,
            dt,
            pos: theta_0,
            vel: 0.0,
            backlash,
            spring_end: theta_0,
        })
    }

    /// Advances one step with command `theta_c`; returns the motor shaft angle θs.
    pub fn step(&mut self, theta_c: f64) -> f64 {
        let u = self.delay.step(theta_c);
        match self.dynamics {
            None => self.pos = u,
            Some(d) => {
                // semi-implicit Euler of θ̈ = ω²(u − θ) − 2ζω θ̇
                let acc = d.omega * d.omega * (u - self.pos) - 2.0 * d.zeta * d.omega * self.vel;
                self.vel += acc * self.dt;
                self.pos += self.vel * self.dt;
            }
        }
        if let Some(b) = self.backlash {
            let half = 0.5 * b.b;
            if self.pos - self.spring_end > half {
                self.spring_end = self.pos - half;
            } else if self.spring_end - self.pos > half {
                self.spring_end = self.pos + half;
            }
        } else {
            self.spring_end = self.pos;
        }
        self.pos
    }

    /// The spring's motor-side end after backlash.
    pub fn spring_end(&self) -> f64 {
        self.spring_end
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delay_line_delays_a_ramp_exactly() {
        let dt = 1e-3;
        let mut d = DelayLine::new(0.0062, dt, 0.0).unwrap();
        let mut out = 0.0;
        for n in 0..100 {
            out = d.step(n as f64 * dt);
        }
        // after the step holding input 0.099 the time is 0.1: delayed 6.2 ms → 0.0938
        assert!((out - 0.0938).abs() < 1e-12, "{out}");
    }

    #[test]
    fn second_order_servo_settles_and_backlash_lags() {
        let dt = 1.0 / 2400.0;
        let mut s = Servo::new(
            0.005,
            Some(ServoDynamics {
                omega: 300.0,
                zeta: 1.5,
            }),
            Some(Backlash { b: 0.02 }),
            dt,
            0.0,
        )
        .unwrap();
        let mut th = 0.0;
        for _ in 0..2400 {
            th = s.step(1.0);
        }
        assert!((th - 1.0).abs() < 1e-6);
        assert!((s.spring_end() - 0.99).abs() < 1e-6);
    }

    #[test]
    fn negative_delay_is_rejected() {
        let e = Servo::new(-0.001, None, None, 1e-3, 0.0).unwrap_err();
        assert!(e.to_string().contains("servo.delay"));
    }
}
