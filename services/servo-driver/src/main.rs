//! servo-driver: one per winch. Takes the controller's shaft commands to the drive
//! (the fake bus today; CANopen over SocketCAN is the lab deployment's), limiting the
//! step and rate of θ_c, and reports the drive's feedback.
//!
//! Consumption rule: drive command k is servo command k; the drive feedback of cycle
//! k is reported as servo state k. A non-finite command holds the last target.

use msgs::{topic, DriveCmd, DriveState, ServiceKind, ServoCmd, NO_STAMP};
use runtime::{Fatal, Inputs, Service};
use std::time::Duration;

fn main() -> std::process::ExitCode {
    runtime::main_of(run)
}

/// Step and rate limit of the drive target.
#[derive(Clone, Copy, Debug)]
struct Limiter {
    max_step: f64,
    last: Option<f64>,
}

impl Limiter {
    /// The target for command `theta_c`, and whether it was limited.
    fn apply(&mut self, theta_c: f64) -> (f64, bool) {
        let Some(last) = self.last else {
            if theta_c.is_finite() {
                self.last = Some(theta_c);
            }
            return (theta_c, false);
        };
        if !theta_c.is_finite() {
            return (last, true);
        }
        let step = theta_c - last;
        // within the limits the command passes through untouched, to the bit
        let out = if step.abs() <= self.max_step {
            theta_c
        } else {
            last + step.signum() * self.max_step
        };
        self.last = Some(out);
        (out, out != theta_c)
    }
}

fn run() -> Result<(), Fatal> {
    let mut svc = Service::start(ServiceKind::ServoDriver)?;
    let name = "servo-driver";
    let i = svc.winch();
    let d = svc.deployment.servo_driver.clone();
    let td = svc.deployment.td();
    let last_cycle = svc.deployment.total_cycles().saturating_sub(1);
    let mut limiter = Limiter {
        max_step: d.max_step.min(d.max_rate * td),
        last: None,
    };
    let cmds = svc.subscriber::<ServoCmd>(&topic::winch(i, topic::SERVO_CMD))?;
    let feedback = svc.subscriber::<DriveState>(&topic::winch(i, topic::BUS_RX))?;
    let bus = svc.publisher::<DriveCmd>(&topic::winch(i, topic::BUS_TX))?;
    let state = svc.publisher::<DriveState>(&topic::winch(i, topic::SERVO_STATE))?;
    let inputs = Inputs::new().map_err(|e| Fatal(format!("{name}: {e}")))?;
    let ws = inputs.waitset();
    let _g = [cmds.listener(), feedback.listener()]
        .into_iter()
        .map(|l| ws.attach_notification(l))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| Fatal(format!("{name}: cannot wait on inputs: {e:?}")))?;
    let mut done = false;
    let mut limited = 0u64;
    svc.beat(NO_STAMP, 0);
    while !svc.stopping() && !done {
        inputs
            .wait(Duration::from_millis(100))
            .map_err(|e| Fatal(format!("{name}: {e}")))?;
        let err = |e: String| Fatal(format!("{name}: {e}"));
        // feedback first: the drive state of cycle k precedes its command
        while let Some(fb) = feedback.receive().map_err(err)? {
            if limiter.last.is_none() {
                // start from where the drive is, so the first command cannot jump
                limiter.last = Some(fb.theta_target);
            }
            state.send(&fb).map_err(err)?;
        }
        while let Some(c) = cmds.receive().map_err(err)? {
            let (target, was_limited) = limiter.apply(c.theta_c);
            if was_limited && c.theta_c.is_finite() {
                limited += 1;
                tracing::warn!("winch {i}: command of cycle {} limited", c.stamp);
            }
            bus.send(&DriveCmd {
                stamp: c.stamp,
                theta_target: target,
                limited: was_limited as u8,
                _pad: [0; 7],
            })
            .map_err(err)?;
            done = c.stamp >= last_cycle;
            if c.stamp % 50 == 0 {
                svc.beat(c.stamp, limited);
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_are_limited_and_nan_holds() {
        let mut l = Limiter {
            max_step: 0.125,
            last: Some(1.0),
        };
        assert_eq!(l.apply(1.0625), (1.0625, false));
        assert_eq!(l.apply(2.0), (1.1875, true));
        assert_eq!(l.apply(f64::NAN), (1.1875, true));
        // within the limit a command passes to the bit
        let c = 1.1875 - 0.1 + 1e-12;
        assert_eq!(l.apply(c).0.to_bits(), c.to_bits());
    }
}
