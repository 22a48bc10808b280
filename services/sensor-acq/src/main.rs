//! sensor-acq: reads the DAQ (fake-hardware today) and publishes each winch's sensor
//! sample, flagged invalid when it is not finite, out of range, or not newer than the
//! last one. It wakes once a cycle, on the master's tick, which follows the cycle's
//! samples.

use msgs::{topic, Daq, MotionMsg, Sensor, ServiceKind, Tick};
use runtime::{Fatal, Inputs, Service};
use std::time::Duration;

/// Largest plausible angle [rad] and force [N] of the rig.
const MAX_ANGLE: f64 = 1e4;
const MAX_FORCE: f64 = 1e3;

fn main() -> std::process::ExitCode {
    runtime::main_of(run)
}

/// The acquisition check of one raw sample.
fn acquire(d: &Daq, last_stamp: Option<u64>) -> Sensor {
    let finite = d.theta_w.is_finite() && d.theta_s.is_finite() && d.f.is_finite();
    let in_range =
        d.theta_w.abs() < MAX_ANGLE && d.theta_s.abs() < MAX_ANGLE && d.f.abs() < MAX_FORCE;
    let fresh = last_stamp.is_none_or(|l| d.stamp > l);
    Sensor {
        stamp: d.stamp,
        theta_w: d.theta_w,
        theta_s: d.theta_s,
        f: d.f,
        valid: (d.valid == 1 && finite && in_range && fresh) as u8,
        _pad: [0; 3],
        sent_us: 0.0,
    }
}

fn run() -> Result<(), Fatal> {
    let mut svc = Service::start(ServiceKind::SensorAcq)?;
    let name = "sensor-acq";
    let n = svc.deployment.winches();
    let last_cycle = svc.deployment.total_cycles().saturating_sub(1);
    let daq: Vec<_> = (0..n)
        .map(|i| svc.subscriber::<Daq>(&topic::winch(i, topic::DAQ)))
        .collect::<Result<_, _>>()?;
    let out: Vec<_> = (0..n)
        .map(|i| svc.publisher::<Sensor>(&topic::winch(i, topic::SENSOR)))
        .collect::<Result<_, _>>()?;
    // the motion-capture system of a floating model, when the world has one
    let mocap = match svc.deployment.has_platform() {
        true => Some((
            svc.subscriber::<MotionMsg>(topic::MOCAP)?,
            svc.publisher::<MotionMsg>(topic::MOTION)?,
        )),
        false => None,
    };
    // the master sends a cycle's samples quietly and its tick last: one wake-up
    let ticks = svc.subscriber::<Tick>(topic::TICK)?;
    let inputs = Inputs::new().map_err(|e| Fatal(format!("{name}: {e}")))?;
    let inputs = inputs
        .arm([ticks.listener()])
        .map_err(|e| Fatal(format!("{name}: {e}")))?;
    let mut last_motion: Option<u64> = None;
    let realtime = svc.deployment.deployment.mode == runtime::Mode::Realtime;
    let mut handled: Option<u64> = None;
    let mut last: Vec<Option<u64>> = vec![None; n];
    svc.beat(msgs::NO_STAMP, 0);
    let mut done = vec![false; n];
    // done once every winch's and the motion capture's last sample is through
    let finished = |done: &[bool], motion: Option<u64>| {
        done.iter().all(|d| *d) && (mocap.is_none() || motion.is_some_and(|m| m >= last_cycle))
    };
    while !svc.stopping() && !finished(&done, last_motion) {
        svc.wait(&inputs, Duration::from_millis(100))?;
        while ticks
            .receive()
            .map_err(|e| Fatal(format!("{name}: {e}")))?
            .is_some()
        {}
        // realtime: the motion first (the outer loop's tensions take longest, and
        // no estimator waits for them); lockstep: last, so that a cycle's target
        // forces come after its samples and an estimator wakes once, on its force
        if realtime {
            relay_motion(&mocap, &mut last_motion)?;
        }
        // every winch's sample quietly, then one ring of their shared bell
        let mut sent = false;
        for i in 0..n {
            while let Some(d) = daq[i]
                .receive()
                .map_err(|e| Fatal(format!("{name}: {e}")))?
            {
                let mut s = acquire(&d, last[i]);
                s.sent_us = svc.sent_us(d.stamp);
                if s.valid == 0 {
                    tracing::warn!("winch {i}: invalid sample at cycle {}", d.stamp);
                }
                last[i] = Some(last[i].map_or(d.stamp, |l| l.max(d.stamp)));
                out[i]
                    .send_quiet(&s)
                    .map_err(|e| Fatal(format!("{name}: {e}")))?;
                sent = true;
                done[i] = d.stamp >= last_cycle;
                if i + 1 == n {
                    handled = Some(d.stamp);
                }
            }
        }
        if sent {
            out[0].notify().map_err(|e| Fatal(format!("{name}: {e}")))?;
        }
        if !realtime {
            relay_motion(&mocap, &mut last_motion)?;
        }
        if let Some(k) = handled.take() {
            svc.done(k, 0);
        }
    }
    Ok(())
}

/// Relays the motion-capture readings, checked.
fn relay_motion(
    mocap: &Option<(runtime::Sub<MotionMsg>, runtime::Pub<MotionMsg>)>,
    last_motion: &mut Option<u64>,
) -> Result<(), Fatal> {
    let Some((rx, tx)) = mocap else {
        return Ok(());
    };
    while let Some(m) = rx
        .receive()
        .map_err(|e| Fatal(format!("sensor-acq: {e}")))?
    {
        let m = check_motion(&m, *last_motion);
        *last_motion = Some(last_motion.map_or(m.stamp, |l| l.max(m.stamp)));
        tx.send(&m).map_err(|e| Fatal(format!("sensor-acq: {e}")))?;
    }
    Ok(())
}

/// The motion reading, invalid when not finite, absurd, or not newer than the last.
fn check_motion(m: &MotionMsg, last_stamp: Option<u64>) -> MotionMsg {
    let sane = m
        .pose
        .iter()
        .chain(&m.vel)
        .all(|v| v.is_finite() && v.abs() < MAX_ANGLE);
    let fresh = last_stamp.is_none_or(|l| m.stamp > l);
    MotionMsg {
        valid: (m.valid == 1 && sane && fresh) as u8,
        ..*m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn acquisition_flags_bad_samples() {
        let good = Daq {
            stamp: 5,
            theta_w: 0.1,
            theta_s: 1.0,
            f: 8.0,
            valid: 1,
            _pad: [0; 7],
        };
        assert_eq!(acquire(&good, Some(4)).valid, 1);
        assert_eq!(acquire(&good, Some(5)).valid, 0, "stale");
        assert_eq!(
            acquire(
                &Daq {
                    f: f64::NAN,
                    ..good
                },
                None
            )
            .valid,
            0
        );
        assert_eq!(
            acquire(
                &Daq {
                    theta_w: 1e5,
                    ..good
                },
                None
            )
            .valid,
            0
        );
        assert_eq!(acquire(&Daq { valid: 0, ..good }, None).valid, 0);
    }

    #[test]
    fn motion_readings_are_checked() {
        let good = MotionMsg {
            stamp: 3,
            pose: [0.1, -0.2, 0.03],
            vel: [0.0; 3],
            valid: 1,
            _pad: [0; 7],
        };
        assert_eq!(check_motion(&good, Some(2)).valid, 1);
        assert_eq!(check_motion(&good, Some(3)).valid, 0, "stale");
        let mut nan = good;
        nan.vel[1] = f64::NAN;
        assert_eq!(check_motion(&nan, None).valid, 0);
        assert!(check_motion(&nan, None).motion().is_none());
    }
}
