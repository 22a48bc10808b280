//! fake-hardware: the simulated world (the paper's rig or the lab's moored platform,
//! and the drives) in place of the DAQ and the servo bus. The clock master: in
//! lockstep, cycle k+1 starts only when every winch's drive command of cycle k has
//! arrived (or the deadline passed, a miss); in realtime, cycles follow the machine's
//! monotonic clock and a late command is a miss.
//!
//! A winch whose drive is on a CANopen bus (`servo_driver.bus = "memory:NAME"`) has
//! an emulated CiA 402 drive there instead of the typed drive messages ([`drives`]):
//! its command of cycle k is the setpoint the drive latched at the bus's SYNC of
//! cycle k (awaited like a direct drive command). Before cycle 0 the drives power on
//! and the servo drivers bring them up.

mod drives;

use drives::{command_of, Drives};
use msgs::{topic, Daq, DriveCmd, DriveState, LogAck, ServiceKind, Tick, TruthMsg};
use runtime::clock::{is_warmup, now_ns};
use runtime::{Fatal, Inputs, Mode, Service};
use std::time::Duration;

/// How far (cycles) the logger may fall behind in lockstep before the master waits:
/// well within the subscribers' buffers (`runtime::ports::BUFFER`), and more than the
/// fastest lockstep run makes between two of the logger's polls.
const LOG_WINDOW: u64 = 256;
/// Realtime: how soon after a warm-up cycle is through the next one is released
/// [ns] (the warm-up: [`runtime::clock::WARMUP_CYCLES`]).
const START_LEAD_NS: u64 = 200_000;
/// How long the drives may take to be brought up before cycle 0 [ns].
const POWER_ON_NS: u64 = 30_000_000_000;

fn main() -> std::process::ExitCode {
    runtime::main_of(run)
}

/// A drive's command of the cycle, as it came off the bus.
#[derive(Clone, Copy, Debug)]
struct Command {
    /// θ_c [rad].
    theta: f64,
    /// The driver's own target: the controller's command missed the bus.
    late: bool,
    /// When it was put on the bus, after the cycle's release [µs] (0 in lockstep).
    bus_us: f32,
}

fn run() -> Result<(), Fatal> {
    let mut svc = Service::start(ServiceKind::FakeHardware)?;
    let name = "fake-hardware";
    let dep = svc.deployment.clone();
    let mut world = dep.world().map_err(|e| Fatal(format!("{name}: {e}")))?;
    let n = world.winches();
    let err = |e: String| Fatal(format!("{name}: {e}"));
    let tick = svc.publisher::<Tick>(topic::TICK)?;
    // the motion-capture system of a floating model
    let mocap = match world.motion() {
        Some(_) => Some(svc.publisher::<msgs::MotionMsg>(topic::MOCAP)?),
        None => None,
    };
    let mut daq = Vec::new();
    let mut truth = Vec::new();
    let mut bus_rx = Vec::new();
    let mut bus_tx = Vec::new();
    for i in 0..n {
        daq.push(svc.publisher::<Daq>(&topic::winch(i, topic::DAQ))?);
        truth.push(svc.publisher::<TruthMsg>(&topic::winch(i, topic::TRUTH))?);
        bus_rx.push(svc.publisher::<DriveState>(&topic::winch(i, topic::BUS_RX))?);
        bus_tx.push(svc.subscriber::<DriveCmd>(&topic::winch(i, topic::BUS_TX))?);
    }
    let acks = svc.subscriber::<LogAck>(topic::LOG_ACK)?;
    let mut drives = Drives::open(&svc, &dep, n)?;
    let wakers = drives.wakers();
    // two waits: for the drives' commands, and (rarely) for the logger's progress,
    // so that the logger's acknowledgements do not wake the master every cycle
    let (bus_inputs, log_inputs) = (Inputs::new().map_err(err)?, Inputs::new().map_err(err)?);
    let bus_wait = bus_inputs
        .arm(
            bus_tx
                .iter()
                .map(|b| b.listener())
                .chain(wakers.iter().map(|w| w.listener())),
        )
        .map_err(err)?;
    let log_wait = log_inputs.arm([acks.listener()]).map_err(err)?;
    let wait_for_log = svc.args.log.is_some();
    let mode = dep.deployment.mode;
    let td_ns = dep.td() * 1e9;
    let lockstep_timeout_ns = dep.deployment.lockstep_timeout_ms * 1_000_000;
    let pace = dep.deployment.lockstep_pace;
    let slot_us = match mode {
        Mode::Realtime => (dep.realtime.bus_phase * td_ns * 1e-3) as f32,
        Mode::Lockstep => 0.0,
    };
    let total = world.total_cycles();
    // realtime: cycle k is due at epoch + k·T_d; the epoch is set again once each
    // warm-up cycle is through
    let mut epoch = now_ns();
    let due = |epoch: u64, k: u64| epoch + (k as f64 * td_ns) as u64;
    let mut logged: Option<u64> = None;
    let mut misses = 0u64;
    let mut commands: Vec<Option<Command>> = vec![None; n];
    svc.beat(msgs::NO_STAMP, 0);
    if drives.any() {
        // power-on: the servo drivers bring their drives up before cycle 0
        let shaft = |i: usize| world.winch_state(i).theta_s;
        drives.boot(shaft)?;
        let until = now_ns() + POWER_ON_NS;
        let quiet_ns = (2.0 * td_ns).max(10e6) as u64;
        let mut last_heard = now_ns();
        while !svc.stopping() {
            if drives.power_on_service(shaft)? {
                last_heard = now_ns();
            }
            let now = now_ns();
            // every drive enabled, and its master has seen it (it fell quiet)
            if drives.all_enabled() && now.saturating_sub(last_heard) >= quiet_ns {
                break;
            }
            if now >= until {
                return Err(err(format!(
                    "drives not operation enabled within {} s of power-on: {}",
                    POWER_ON_NS / 1_000_000_000,
                    drives.not_enabled()
                )));
            }
            svc.wait(&bus_wait, Duration::from_millis(1))?;
        }
    }

    while !world.finished() && !svc.stopping() {
        let k = world.cycle();
        let (release_ns, lateness_us) = match mode {
            Mode::Lockstep => (0, 0.0),
            Mode::Realtime => (
                due(epoch, k),
                now_ns().saturating_sub(due(epoch, k)) as f64 * 1e-3,
            ),
        };
        let t = world.time();
        drives.start_cycle(k, |i| world.winch_state(i).theta_s)?;
        // the cycle's samples go out quietly; its tick, after them, wakes those that
        // start the cycle (sensor-acq, a trajectory's outer loop): one wake-up each
        for (i, d) in daq.iter().enumerate() {
            let s = world.sample(i);
            d.send_quiet(&Daq {
                stamp: k,
                theta_w: s.theta_w,
                theta_s: s.theta_s,
                f: s.f,
                valid: s.valid as u8,
                _pad: [0; 7],
            })
            .map_err(err)?;
        }
        // the drives' feedback, for the servo drivers: in realtime after the tick
        // (they read it at their bus slots); in lockstep before it, so that it is
        // in before the cycle's commands that a driver wakes on
        let send_feedback = || -> Result<(), Fatal> {
            for (i, rx) in bus_rx.iter().enumerate() {
                if !drives.is_can(i) {
                    rx.send_quiet(&DriveState {
                        stamp: k,
                        theta_actual: world.winch_state(i).theta_s,
                        theta_target: world.servo_input(i),
                    })
                    .map_err(err)?;
                }
            }
            Ok(())
        };
        if mode == Mode::Lockstep {
            send_feedback()?;
        }
        if let (Some(p), Some(m)) = (&mocap, world.motion()) {
            p.send_quiet(&msgs::MotionMsg {
                stamp: k,
                pose: [m.pose.x, m.pose.y, m.pose.psi],
                vel: m.vel,
                valid: 1,
                _pad: [0; 7],
            })
            .map_err(err)?;
        }
        tick.send(&Tick {
            stamp: k,
            t,
            release_ns,
            last: (k + 1 == total) as u8,
            _pad: [0; 7],
        })
        .map_err(err)?;
        if mode == Mode::Realtime {
            send_feedback()?;
        }
        // every winch's drive command of this cycle
        let deadline = match mode {
            Mode::Realtime if !is_warmup(k) => due(epoch, k) + (0.999 * td_ns) as u64,
            // the warm-up's cycles have no deadline
            _ => now_ns() + lockstep_timeout_ns,
        };
        commands.iter_mut().for_each(|c| *c = None);
        while !svc.stopping() {
            for (i, b) in bus_tx.iter().enumerate() {
                while let Some(c) = b.receive().map_err(err)? {
                    if c.stamp == k && !drives.is_can(i) {
                        commands[i] = Some(Command {
                            theta: c.theta_target,
                            late: c.late == 1,
                            bus_us: c.sent_us,
                        });
                    }
                }
            }
            // a CANopen drive's command: the setpoint it latched at this cycle's SYNC
            drives.service(k)?;
            for (i, c) in commands.iter_mut().enumerate() {
                if let Some(sp) = drives.latched(i) {
                    *c = Some(Command {
                        theta: command_of(sp, world.servo_input(i)),
                        late: false,
                        bus_us: match mode {
                            Mode::Realtime => now_ns().saturating_sub(due(epoch, k)) as f32 * 1e-3,
                            Mode::Lockstep => 0.0,
                        },
                    });
                }
            }
            let now = now_ns();
            if commands.iter().all(Option::is_some) || now >= deadline {
                break;
            }
            let left = Duration::from_nanos(deadline - now).min(Duration::from_millis(50));
            svc.wait(&bus_wait, left)?;
        }
        let mut missed_any = false;
        for i in 0..n {
            let state = world.winch_state(i);
            // a missing command holds the last one, as a drive does; a driver's own
            // target in place of the controller's late one is a miss too
            let missed = commands[i].is_none_or(|c| c.late);
            missed_any |= missed;
            // the drive keeps the target it has: the last command, due now (not the
            // one before it, which the servo input still shows)
            let last = world.servo_input(i);
            world.command(i, commands[i].map_or(last, |c| c.theta));
            truth[i]
                .send_quiet(&TruthMsg {
                    stamp: k,
                    f: state.f,
                    theta_w: state.theta_w,
                    theta_s: state.theta_s,
                    theta_c_applied: world.applied(i),
                    release_lateness_us: lateness_us,
                    missed: missed as u8,
                    _pad: [0; 3],
                    bus_us: commands[i].map_or(0.0, |c| c.bus_us),
                    slot_us,
                    _pad2: [0; 4],
                })
                .map_err(err)?;
        }
        if missed_any {
            misses += 1;
        }
        if wait_for_log && mode == Mode::Lockstep {
            let wait_until = now_ns() + lockstep_timeout_ns;
            loop {
                while let Some(a) = acks.receive().map_err(err)? {
                    logged = Some(logged.map_or(a.stamp, |l| l.max(a.stamp)));
                }
                let behind = logged.map_or(k + 1, |l| k.saturating_sub(l));
                if behind < LOG_WINDOW || now_ns() >= wait_until || svc.stopping() {
                    break;
                }
                svc.wait(&log_wait, Duration::from_millis(20))?;
            }
        }
        world.advance();
        if mode == Mode::Realtime && is_warmup(k) {
            // the next cycle is due shortly; after the warm-up, the schedule goes on
            // from it
            epoch = (now_ns() + START_LEAD_NS).saturating_sub(((k + 1) as f64 * td_ns) as u64);
        }
        svc.done(k, misses);
        // realtime: the next cycle is due on the clock; a paced lockstep run goes no
        // faster than its pace
        let next = match (mode, pace) {
            (Mode::Realtime, _) => Some(due(epoch, k + 1)),
            (Mode::Lockstep, Some(p)) => Some(epoch + ((k + 1) as f64 * td_ns / p) as u64),
            (Mode::Lockstep, None) => None,
        };
        if let Some(next) = next {
            runtime::clock::sleep_until(next);
        }
    }
    svc.beat(world.cycle(), misses);
    // let the logger write the last cycles before the deployment ends
    if wait_for_log {
        let until = now_ns() + 5_000_000_000;
        let last = world.cycle().saturating_sub(1);
        while logged.is_none_or(|l| l < last) && now_ns() < until && !svc.stopping() {
            while let Some(a) = acks.receive().map_err(err)? {
                logged = Some(logged.map_or(a.stamp, |l| l.max(a.stamp)));
            }
            svc.wait(&log_wait, Duration::from_millis(20))?;
        }
    }
    if misses > 0 {
        tracing::warn!("{misses} cycles had no command in time");
    }
    Ok(())
}
