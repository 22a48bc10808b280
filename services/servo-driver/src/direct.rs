//! The "direct" bus: fake-hardware's typed drive messages (`winch/i/bus_tx`,
//! `winch/i/bus_rx`), no protocol.
//!
//! Consumption rule: drive command k is servo command k; the drive feedback of cycle
//! k is reported as servo state k. A non-finite command holds the last target.

use crate::limiter::Limiter;
use control::{DriveMode, Watchdog};
use msgs::{topic, DriveCmd, DriveState, Sensor, ServoCmd, NO_STAMP};
use runtime::{Fatal, Inputs, Mode, Service};
use std::time::Duration;

pub fn run(mut svc: Service) -> Result<(), Fatal> {
    let name = "servo-driver";
    let i = svc.winch();
    let d = svc.deployment.servo_driver.clone();
    let td = svc.deployment.td();
    let mode = svc.deployment.deployment.mode;
    let last_cycle = svc.deployment.total_cycles().saturating_sub(1);
    let offline = svc.deployment.scenario().estimator.offline;
    let mut limiter = Limiter::new(d.max_step.min(d.max_rate * td));
    // the watchdog guards realtime runs; in lockstep the master waits for commands
    let mut watchdog = (mode == Mode::Realtime).then(|| {
        Watchdog::new(
            svc.deployment.safety,
            td,
            offline.k_theta_r,
            offline.theta_0,
        )
    });
    let cmds = svc.subscriber::<ServoCmd>(&topic::winch(i, topic::SERVO_CMD))?;
    let feedback = svc.subscriber::<DriveState>(&topic::winch(i, topic::BUS_RX))?;
    let sensors = svc.subscriber::<Sensor>(&topic::winch(i, topic::SENSOR))?;
    let bus = svc.publisher::<DriveCmd>(&topic::winch(i, topic::BUS_TX))?;
    let state = svc.publisher::<DriveState>(&topic::winch(i, topic::SERVO_STATE))?;
    let inputs = Inputs::new().map_err(|e| Fatal(format!("{name}: {e}")))?;
    // in realtime the drive's state starts the watchdog's cycle; in lockstep it came
    // before the command and is taken with it (a wake-up less per cycle)
    let wakers = match mode {
        Mode::Realtime => vec![cmds.listener(), feedback.listener()],
        Mode::Lockstep => vec![cmds.listener()],
    };
    let inputs = inputs
        .arm(wakers)
        .map_err(|e| Fatal(format!("{name}: {e}")))?;
    let mut done = false;
    let mut limited = 0u64;
    let mut last_cmd: Option<u64> = None;
    let mut sent_for: Option<u64> = None;
    let mut measured: Option<Sensor> = None;
    let mut queued: Vec<ServoCmd> = Vec::with_capacity(64);
    svc.beat(NO_STAMP, 0);
    while !svc.stopping() && !done {
        svc.wait(&inputs, Duration::from_millis(100))?;
        let err = |e: String| Fatal(format!("{name}: {e}"));
        while let Some(s) = sensors.receive().map_err(err)? {
            measured = Some(s);
        }
        while let Some(c) = cmds.receive().map_err(err)? {
            queued.push(c);
        }
        let mut feedbacks: Vec<DriveState> = Vec::new();
        while let Some(fb) = feedback.receive().map_err(err)? {
            feedbacks.push(fb);
        }
        // in time order: the drive state of cycle k starts the cycle, the commands of
        // the cycles before it came before it; one drive command per cycle
        let mut commands = queued.drain(..).peekable();
        for fb in feedbacks.iter().map(Some).chain([None]) {
            while let Some(c) = commands.next_if(|c| fb.is_none_or(|fb| c.stamp < fb.stamp)) {
                last_cmd = Some(last_cmd.map_or(c.stamp, |l| l.max(c.stamp)));
                if sent_for.is_some_and(|s| c.stamp <= s) {
                    // its cycle has gone out already (the watchdog's): too late
                    continue;
                }
                let wanted = match watchdog.as_mut() {
                    Some(w) => {
                        let was = w.mode();
                        let t = w
                            .target(Some(c.theta_c), fresh_measurement(measured, c.stamp))
                            .unwrap_or(c.theta_c);
                        if was == DriveMode::Watchdog {
                            tracing::warn!(
                                "winch {i}: commands are back at cycle {}: handing over",
                                c.stamp
                            );
                        }
                        t
                    }
                    None => c.theta_c,
                };
                let (target, was_limited) = limiter.apply(wanted);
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
                sent_for = Some(c.stamp);
                done = c.stamp >= last_cycle;
                svc.done(c.stamp, limited);
            }
            let Some(fb) = fb else { break };
            if limiter.last.is_none() {
                // start from where the drive is, so the first command cannot jump
                limiter.last = Some(fb.theta_target);
            }
            state.send(fb).map_err(err)?;
            let k = fb.stamp;
            let Some(w) = watchdog.as_mut() else { continue };
            w.seed(fb.theta_target);
            // no command for the cycle before: the watchdog's target for this one
            if last_cmd.is_none_or(|c| c + 1 < k) {
                let fresh = fresh_measurement(measured, k);
                let was = w.mode();
                if let Some(t) = w.target(None, fresh) {
                    let (target, was_limited) = limiter.apply(t);
                    if w.mode() == DriveMode::Watchdog && was != DriveMode::Watchdog {
                        tracing::warn!(
                            "winch {i}: no shaft command since cycle {}: the watchdog holds the tension",
                            last_cmd.map_or("-".into(), |c| c.to_string())
                        );
                    }
                    bus.send(&DriveCmd {
                        stamp: k,
                        theta_target: target,
                        limited: was_limited as u8,
                        _pad: [0; 7],
                    })
                    .map_err(err)?;
                    sent_for = Some(k);
                    done = k >= last_cycle;
                }
            }
        }
    }
    Ok(())
}

/// (θw, θs) of the sample of cycle `k` or the one before, if it is valid.
pub fn fresh_measurement(s: Option<Sensor>, k: u64) -> Option<(f64, f64)> {
    s.filter(|s| s.valid == 1 && s.stamp + 1 >= k)
        .map(|s| (s.theta_w, s.theta_s))
}
