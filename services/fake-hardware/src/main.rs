//! fake-hardware: the simulated world (the paper's rig and its drives) in place of
//! the DAQ and the servo bus. The clock master: in lockstep, cycle k+1 starts only
//! when the drive command of cycle k has arrived (or the deadline passed, a miss);
//! in realtime, cycles follow the wall clock and a late command is a miss.

use msgs::{topic, Daq, DriveCmd, DriveState, LogAck, ServiceKind, Tick, TruthMsg};
use runtime::{Fatal, Inputs, Mode, Service};
use std::time::{Duration, Instant};

/// How far (cycles) the logger may fall behind in lockstep before the master waits.
const LOG_WINDOW: u64 = 64;

fn main() -> std::process::ExitCode {
    runtime::main_of(run)
}

fn run() -> Result<(), Fatal> {
    let mut svc = Service::start(ServiceKind::FakeHardware)?;
    let name = "fake-hardware";
    let dep = svc.deployment.clone();
    let scen = dep.scenario();
    let mut plant = sim::Plant::new(&scen).map_err(|e| Fatal(format!("{name}: {e}")))?;
    let tick = svc.publisher::<Tick>(topic::TICK)?;
    let daq = svc.publisher::<Daq>(&topic::winch(0, topic::DAQ))?;
    let truth = svc.publisher::<TruthMsg>(&topic::winch(0, topic::TRUTH))?;
    let bus_rx = svc.publisher::<DriveState>(&topic::winch(0, topic::BUS_RX))?;
    let bus_tx = svc.subscriber::<DriveCmd>(&topic::winch(0, topic::BUS_TX))?;
    let acks = svc.subscriber::<LogAck>(topic::LOG_ACK)?;
    let inputs = Inputs::new().map_err(|e| Fatal(format!("{name}: {e}")))?;
    let ws = inputs.waitset();
    let _g1 = ws
        .attach_notification(bus_tx.listener())
        .map_err(|e| Fatal(format!("{name}: cannot wait on bus: {e:?}")))?;
    let _g2 = ws
        .attach_notification(acks.listener())
        .map_err(|e| Fatal(format!("{name}: cannot wait on log acks: {e:?}")))?;
    let wait_for_log = svc.args.log.is_some();
    let mode = dep.deployment.mode;
    let td = dep.td();
    let lockstep_timeout = Duration::from_millis(dep.deployment.lockstep_timeout_ms);
    let total = plant.total_cycles();
    let started = Instant::now();
    let mut logged: Option<u64> = None;
    let mut misses = 0u64;
    svc.beat(msgs::NO_STAMP, 0);

    while !plant.finished() && !svc.stopping() {
        let k = plant.cycle();
        let lateness_us = match mode {
            Mode::Lockstep => 0.0,
            Mode::Realtime => {
                let due = started + Duration::from_secs_f64(k as f64 * td);
                Instant::now().saturating_duration_since(due).as_secs_f64() * 1e6
            }
        };
        let t = plant.time();
        let s = plant.sample();
        let w = plant.winch_state();
        let send = |r: Result<(), String>| r.map_err(|e| Fatal(format!("{name}: {e}")));
        send(bus_rx.send(&DriveState {
            stamp: k,
            theta_actual: w.theta_s,
            theta_target: plant.servo_input(),
        }))?;
        send(daq.send(&Daq {
            stamp: k,
            theta_w: s.theta_w,
            theta_s: s.theta_s,
            f: s.f,
            valid: s.valid as u8,
            _pad: [0; 7],
        }))?;
        send(tick.send(&Tick {
            stamp: k,
            t,
            last: (k + 1 == total) as u8,
            _pad: [0; 7],
        }))?;
        // the drive command of this cycle
        let deadline = match mode {
            Mode::Lockstep => Instant::now() + lockstep_timeout,
            Mode::Realtime => started + Duration::from_secs_f64((k as f64 + 0.999) * td),
        };
        let mut command = None;
        while command.is_none() && !svc.stopping() {
            while let Some(c) = bus_tx
                .receive()
                .map_err(|e| Fatal(format!("{name}: {e}")))?
            {
                if c.stamp == k {
                    command = Some(c.theta_target);
                }
            }
            if command.is_some() {
                break;
            }
            let now = Instant::now();
            if now >= deadline {
                break;
            }
            inputs
                .wait((deadline - now).min(Duration::from_millis(50)))
                .map_err(|e| Fatal(format!("{name}: {e}")))?;
        }
        let missed = command.is_none();
        if missed {
            misses += 1;
        }
        // a missing command holds the last one, as a drive does
        plant.command(command.unwrap_or(plant.applied()));
        send(truth.send(&TruthMsg {
            stamp: k,
            f: w.f,
            theta_w: w.theta_w,
            theta_s: w.theta_s,
            theta_c_applied: plant.applied(),
            release_lateness_us: lateness_us,
            missed: missed as u8,
            _pad: [0; 7],
        }))?;
        if wait_for_log && mode == Mode::Lockstep {
            let wait_until = Instant::now() + lockstep_timeout;
            loop {
                while let Some(a) = acks.receive().map_err(|e| Fatal(format!("{name}: {e}")))? {
                    logged = Some(logged.map_or(a.stamp, |l| l.max(a.stamp)));
                }
                let behind = logged.map_or(k + 1, |l| k.saturating_sub(l));
                if behind < LOG_WINDOW || Instant::now() >= wait_until || svc.stopping() {
                    break;
                }
                inputs
                    .wait(Duration::from_millis(20))
                    .map_err(|e| Fatal(format!("{name}: {e}")))?;
            }
        }
        plant.advance();
        if k % 50 == 0 {
            svc.beat(k, misses);
        }
        if mode == Mode::Realtime {
            let next = started + Duration::from_secs_f64((k + 1) as f64 * td);
            let now = Instant::now();
            if next > now {
                std::thread::sleep(next - now);
            }
        }
    }
    svc.beat(plant.cycle(), misses);
    // let the logger write the last cycles before the deployment ends
    if wait_for_log {
        let until = Instant::now() + Duration::from_secs(5);
        let last = plant.cycle().saturating_sub(1);
        while logged.is_none_or(|l| l < last) && Instant::now() < until && !svc.stopping() {
            while let Some(a) = acks.receive().map_err(|e| Fatal(format!("{name}: {e}")))? {
                logged = Some(logged.map_or(a.stamp, |l| l.max(a.stamp)));
            }
            let _ = inputs.wait(Duration::from_millis(20));
        }
    }
    if misses > 0 {
        tracing::warn!("{misses} cycles had no command in time");
    }
    Ok(())
}
