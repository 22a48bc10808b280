//! The "direct" bus: fake-hardware's typed drive messages (`winch/i/bus_tx`,
//! `winch/i/bus_rx`), no protocol. One driver process serves every winch of its bus.
//!
//! Consumption rule: drive command k is servo command k; the drive feedback of cycle
//! k is reported as servo state k. A non-finite command holds the last target.
//!
//! * Lockstep: once every winch's servo command k is in (the master waits for them),
//!   the drive commands of cycle k go out together.
//! * Realtime: cycle k's drive commands go out once every winch's servo command k
//!   is in, at the latest at the bus slot, `realtime.bus_phase` of the cycle after
//!   its release (the driver wakes once a cycle: when the gate its controllers pass
//!   rings, or at the slot). At the slot a winch whose command is not in gets the
//!   watchdog's target, flagged late (after `safety.watchdog_cycles` such cycles it
//!   holds the spring deflection and ramps it to `safety.safe_tension`; when
//!   commands come back it blends to them over `safety.handover_s`). A command that
//!   comes after its slot is dropped.
//!
//! Either way a cycle's drive commands go out quietly but for the last, which wakes
//! fake-hardware once for the bus.

use crate::limiter::Limiter;
use control::{DriveMode, Watchdog};
use msgs::{topic, DriveCmd, DriveState, Sensor, ServoCmd, NO_STAMP};
use runtime::clock::is_warmup;
use runtime::{DriverGroup, Fatal, Inputs, Mode, Pub, Service, Sub};
use std::time::Duration;

/// One winch's ports.
struct Ports {
    cmds: Sub<ServoCmd>,
    feedback: Sub<DriveState>,
    sensors: Sub<Sensor>,
    bus: Pub<DriveCmd>,
    state: Pub<DriveState>,
}

/// One winch's drive on the bus.
struct Axis {
    winch: usize,
    limiter: Limiter,
    /// Realtime only: the master does not wait for a lockstep command.
    watchdog: Option<Watchdog>,
    /// The newest servo command in, not yet sent.
    pending: Option<ServoCmd>,
    /// The newest servo command's cycle.
    last_cmd: Option<u64>,
    measured: Option<Sensor>,
}

impl Axis {
    /// Takes in what came: the drive feedback (reported on), then the newest
    /// sample and the servo commands (those of cycles already sent are too late).
    fn take_in(
        &mut self,
        p: &Ports,
        sent_for: Option<u64>,
        fail: &dyn Fn(String) -> Fatal,
    ) -> Result<(), Fatal> {
        self.take_feedback(p, fail)?;
        self.take_commands(p, sent_for, fail)
    }

    /// The drive feedback: reported on as the servo state; the first one seeds the
    /// limiter and the watchdog (so the first command cannot jump).
    fn take_feedback(&mut self, p: &Ports, fail: &dyn Fn(String) -> Fatal) -> Result<(), Fatal> {
        while let Some(fb) = p.feedback.receive().map_err(fail)? {
            if self.limiter.last.is_none() {
                self.limiter.last = Some(fb.theta_target);
            }
            if let Some(w) = self.watchdog.as_mut() {
                w.seed(fb.theta_target);
            }
            p.state.send_quiet(&fb).map_err(fail)?;
        }
        Ok(())
    }

    /// The newest sample (the watchdog's) and the servo commands.
    fn take_commands(
        &mut self,
        p: &Ports,
        sent_for: Option<u64>,
        fail: &dyn Fn(String) -> Fatal,
    ) -> Result<(), Fatal> {
        while let Some(s) = p.sensors.receive().map_err(fail)? {
            self.measured = Some(s);
        }
        while let Some(c) = p.cmds.receive().map_err(fail)? {
            self.last_cmd = Some(self.last_cmd.map_or(c.stamp, |l| l.max(c.stamp)));
            if sent_for.is_none_or(|s| c.stamp > s) {
                self.pending = Some(c);
            }
        }
        Ok(())
    }

    /// The drive command of cycle `k`: servo command k through the watchdog and the
    /// limiter, or (realtime, none in) the watchdog's own target, flagged late.
    /// `None`: nothing to send (lockstep without the command, or nothing to hold).
    fn command(&mut self, k: u64, limited: &mut u64) -> Option<DriveCmd> {
        let cmd = self.pending.filter(|c| c.stamp == k);
        let i = self.winch;
        let fresh = fresh_measurement(self.measured, k);
        let (wanted, late) = match (self.watchdog.as_mut(), cmd) {
            (None, Some(c)) => (c.theta_c, false),
            (None, None) => return None,
            (Some(w), Some(c)) => {
                let was = w.mode();
                let t = w.target(Some(c.theta_c), fresh).unwrap_or(c.theta_c);
                if was == DriveMode::Watchdog {
                    tracing::warn!("winch {i}: commands are back at cycle {k}: handing over");
                }
                (t, false)
            }
            (Some(w), None) => {
                let was = w.mode();
                let t = w.target(None, fresh)?;
                if w.mode() == DriveMode::Watchdog && was != DriveMode::Watchdog {
                    tracing::warn!(
                        "winch {i}: no shaft command since cycle {}: the watchdog holds the tension",
                        self.last_cmd.map_or("-".into(), |c| c.to_string())
                    );
                }
                (t, true)
            }
        };
        let (target, was_limited) = self.limiter.apply(wanted);
        if was_limited && cmd.is_some_and(|c| c.theta_c.is_finite()) {
            *limited += 1;
            tracing::warn!("winch {i}: command of cycle {k} limited");
        }
        if cmd.is_some() {
            self.pending = None;
        }
        Some(DriveCmd {
            stamp: k,
            theta_target: target,
            limited: was_limited as u8,
            late: late as u8,
            _pad: [0; 2],
            sent_us: 0.0,
        })
    }
}

/// How often a realtime driver looks for what it waits for outside its bus slots
/// (the warm-up's commands, the schedule's first tick).
const FIRST_CYCLE_POLL: Duration = Duration::from_micros(50);

/// Runs the driver of the direct bus `group`.
pub fn run(mut svc: Service, group: DriverGroup) -> Result<(), Fatal> {
    let who = format!("servo-driver[{}]", group.bus);
    let fail = |e: String| Fatal(format!("{who}: {e}"));
    let d = svc.deployment.servo_driver.clone();
    let td = svc.deployment.td();
    let mode = svc.deployment.deployment.mode;
    let phase = svc.deployment.realtime.bus_phase;
    let last_cycle = svc.deployment.total_cycles().saturating_sub(1);
    let offline = svc.deployment.scenario().estimator.offline;
    let safety = svc.deployment.safety;
    let mut ports = Vec::new();
    let mut axes = Vec::new();
    for &i in &group.winches {
        ports.push(Ports {
            cmds: svc.subscriber::<ServoCmd>(&topic::winch(i, topic::SERVO_CMD))?,
            feedback: svc.subscriber::<DriveState>(&topic::winch(i, topic::BUS_RX))?,
            sensors: svc.subscriber::<Sensor>(&topic::winch(i, topic::SENSOR))?,
            bus: svc.publisher::<DriveCmd>(&topic::winch(i, topic::BUS_TX))?,
            state: svc.publisher::<DriveState>(&topic::winch(i, topic::SERVO_STATE))?,
        });
        axes.push(Axis {
            winch: i,
            limiter: Limiter::new(d.max_step.min(d.max_rate * td)),
            // the watchdog guards realtime runs; in lockstep the master waits
            watchdog: (mode == Mode::Realtime)
                .then(|| Watchdog::new(safety, td, offline.k_theta_r, offline.theta_0)),
            pending: None,
            last_cmd: None,
            measured: None,
        });
    }
    // woken once a cycle's commands are all in (the controllers pass the gate, the
    // last rings it); realtime: at the latest at the bus slot
    let gate = runtime::Bell::open(&group.gate()).map_err(fail)?;
    let inputs = Inputs::new().map_err(fail)?;
    let inputs = inputs.arm([Ok(&gate)]).map_err(fail)?;
    let mut limited = 0u64;
    let mut sent_for: Option<u64> = None;
    let mut out: Vec<(usize, DriveCmd)> = Vec::with_capacity(axes.len());
    svc.beat(NO_STAMP, 0);
    while !svc.stopping() && sent_for.is_none_or(|s| s < last_cycle) {
        // the cycle to serve now, if any
        let k = match mode {
            Mode::Lockstep => {
                svc.wait(&inputs, Duration::from_millis(100))?;
                for (a, p) in axes.iter_mut().zip(&ports) {
                    a.take_in(p, sent_for, &fail)?;
                }
                match complete(&axes, sent_for.map_or(0, |s| s + 1)) {
                    Some(k) => k,
                    None => continue,
                }
            }
            Mode::Realtime => {
                let next = sent_for.map_or(0, |s| s + 1);
                match (svc.newest_cycle(), next) {
                    // before the first tick
                    (None, _) => {
                        svc.pause(FIRST_CYCLE_POLL);
                        continue;
                    }
                    // the warm-up's cycles have no deadline (runtime::clock::
                    // WARMUP_CYCLES): their commands are awaited, as in lockstep, and
                    // so is the schedule's first tick
                    (Some(n), _) if is_warmup(n) => {
                        for (a, p) in axes.iter_mut().zip(&ports) {
                            a.take_in(p, sent_for, &fail)?;
                        }
                        match complete(&axes, next) {
                            Some(k) => k,
                            None => {
                                svc.wait(&inputs, FIRST_CYCLE_POLL)?;
                                continue;
                            }
                        }
                    }
                    _ => {
                        // the commands now, the feedback once they are on the bus
                        for (a, p) in axes.iter_mut().zip(&ports) {
                            a.take_commands(p, sent_for, &fail)?;
                        }
                        // the newest cycle whose slot has come (a driver woken late
                        // skips the slots it slept through: their drives held, a miss
                        // each); before the slot, the cycle once all its commands are in
                        match svc.cycle_at_phase(phase).filter(|&k| k >= next) {
                            Some(k) => k,
                            None if complete(&axes, next) == Some(next) => next,
                            None => {
                                if let Some(wait) = svc.until_phase(next, phase) {
                                    svc.wait(&inputs, wait)?;
                                }
                                continue;
                            }
                        }
                    }
                }
            }
        };
        out.clear();
        for (j, a) in axes.iter_mut().enumerate() {
            if let Some(c) = a.command(k, &mut limited) {
                out.push((j, c));
            }
        }
        let sent_us = svc.sent_us(k);
        send(&ports, &mut out, sent_us, &fail)?;
        if mode == Mode::Realtime {
            for (a, p) in axes.iter_mut().zip(&ports) {
                a.take_feedback(p, &fail)?;
            }
        }
        sent_for = Some(k);
        svc.done(k, limited);
    }
    Ok(())
}

/// The cycle from `next` on whose command every winch has in, if any (the newest:
/// a master that gave up on a cycle after its timeout went on without it).
fn complete(axes: &[Axis], next: u64) -> Option<u64> {
    let k = axes.first()?.pending?.stamp;
    (k >= next && axes.iter().all(|a| a.pending.is_some_and(|c| c.stamp == k))).then_some(k)
}

/// Puts a cycle's drive commands (each with its axis) on the bus: all quietly but
/// the last, which wakes fake-hardware once for the bus.
fn send(
    ports: &[Ports],
    out: &mut [(usize, DriveCmd)],
    sent_us: f32,
    fail: &dyn Fn(String) -> Fatal,
) -> Result<(), Fatal> {
    for (j, c) in out.iter_mut() {
        c.sent_us = sent_us;
        ports[*j].bus.send_quiet(c).map_err(fail)?;
    }
    if let Some((j, _)) = out.last() {
        ports[*j].bus.notify().map_err(fail)?;
    }
    Ok(())
}

/// (θw, θs) of the sample of cycle `k` or the one before, if it is valid.
pub fn fresh_measurement(s: Option<Sensor>, k: u64) -> Option<(f64, f64)> {
    s.filter(|s| s.valid == 1 && s.stamp + 1 >= k)
        .map(|s| (s.theta_w, s.theta_s))
}
