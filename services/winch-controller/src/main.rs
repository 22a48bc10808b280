//! winch-controller: one per winch. Computes the shaft command θ_c by (7), (17) or
//! (21) from the winch's sensor sample, target force and estimate, and publishes it
//! with the stamps (and estimate generation) it consumed.
//!
//! Consumption rule: cycle k uses sensor k, force command k and estimate k (lockstep:
//! waits for all three). It wakes on the estimate, which comes last. In realtime it
//! waits for estimate k until 40 % of cycle k after its release, then uses the newest
//! estimate younger than
//! `safety.estimate_max_age_s` without its prediction (or the offline parameters),
//! and the newest target force; one older than two cycles is the outer loop's
//! silence: the last one is held for `safety.force_hold_s`, then ramped to
//! `safety.safe_tension`. In a replay (`--replay`) the plan of cycle k names the
//! stamps, and the same rules give the same command.

use msgs::{topic, EstimateMsg, ForceCmd, Plan, Sensor, ServiceKind, ServoCmd, NO_STAMP};
use runtime::clock::now_ns;
use runtime::{Fatal, Inbox, Inputs, Mode, Service};
use std::time::{Duration, Instant};

fn main() -> std::process::ExitCode {
    runtime::main_of(run)
}

fn run() -> Result<(), Fatal> {
    let mut svc = Service::start(ServiceKind::WinchController)?;
    let name = "winch-controller";
    let i = svc.winch();
    let mode = svc.deployment.deployment.mode;
    let td = svc.deployment.td();
    let last_cycle = svc.deployment.total_cycles().saturating_sub(1);
    let scen = svc.deployment.scenario();
    let mut controller =
        control::Controller::new(scen.controller).map_err(|e| Fatal(format!("{name}: {e}")))?;
    // before any estimate: the offline parameters
    let offline = control::Estimator::new(scen.estimator)
        .map_err(|e| Fatal(format!("{name}: {e}")))?
        .last();
    let sensors = svc.subscriber::<Sensor>(&topic::winch(i, topic::SENSOR))?;
    let forces = svc.subscriber::<ForceCmd>(&topic::winch(i, topic::FORCE_CMD))?;
    let estimates = svc.subscriber::<EstimateMsg>(&topic::winch(i, topic::ESTIMATE))?;
    let plans = svc.subscriber::<Plan>(&topic::winch(i, topic::PLAN_CONTROLLER))?;
    let replay = svc.args.replay;
    let out = svc.publisher::<ServoCmd>(&topic::winch(i, topic::SERVO_CMD))?;
    // the gate of the driver of this winch's bus: it wakes when its last winch's
    // command of a cycle is in
    let (gate, on_bus) = match svc
        .deployment
        .driver_groups()
        .iter()
        .find(|g| g.winches.contains(&i))
    {
        Some(g) => (
            runtime::Bell::open(&g.gate()).map_err(|e| Fatal(format!("{name}: {e}")))?,
            g.winches.len() as u32,
        ),
        None => {
            return Err(Fatal(format!(
                "{name}: winch {i} is on no servo driver's bus"
            )))
        }
    };
    let inputs = Inputs::new().map_err(|e| Fatal(format!("{name}: {e}")))?;
    // what completes a cycle: the estimate always comes last (it needs the sensor
    // sample, and in lockstep the force command); in realtime a missing one is
    // waited out until ESTIMATE_WAIT of the way to the bus slot (a timed wake-up)
    let wakers = match svc.args.replay {
        true => vec![estimates.listener(), plans.listener()],
        false => vec![estimates.listener()],
    };
    let inputs = inputs
        .arm(wakers)
        .map_err(|e| Fatal(format!("{name}: {e}")))?;
    let idle = Duration::from_millis(100);
    let estimate_wait = ESTIMATE_WAIT * svc.deployment.realtime.bus_phase;
    let (mut s_box, mut f_box, mut e_box): (Inbox<Sensor>, Inbox<ForceCmd>, Inbox<EstimateMsg>) =
        (Inbox::new(64), Inbox::new(64), Inbox::new(64));
    let mut p_box = Inbox::new(64);
    let mut next: u64 = 0;
    let mut sensor_seen: Option<(u64, Instant)> = None;
    let mut done = false;
    let mut held = 0u64;
    let mut stale = 0u64;
    let safety = svc.deployment.safety;
    let mut force = control::ForceFallback::new(safety, td);
    let mut last_force: Option<ForceCmd> = None;
    let mut last_estimate: Option<EstimateMsg> = None;
    let mut generation = 0u64;
    // no command sent yet: the first is a fresh process's
    let mut fresh = true;
    svc.beat(NO_STAMP, 0);
    while !svc.stopping() && !done {
        // realtime: at the latest when the cycle under way gives up on its estimate
        let timeout = match (mode, replay) {
            (Mode::Realtime, false) => {
                let k = s_box.first_from(next).map_or(next, |s| s.stamp);
                svc.until_phase(k, estimate_wait)
                    .map_or(Duration::from_secs_f64(0.2 * td), |d| d.max(MIN_WAIT))
                    .min(idle)
            }
            _ => idle,
        };
        svc.wait(&inputs, timeout)?;
        let err = |e: String| Fatal(format!("{name}: {e}"));
        while let Some(m) = sensors.receive().map_err(err)? {
            s_box.push(m);
        }
        while let Some(m) = forces.receive().map_err(err)? {
            f_box.push(m);
        }
        while let Some(m) = estimates.receive().map_err(err)? {
            // a hot-swapped estimator's successor has a higher generation: once it
            // speaks, the controller listens to it only
            if m.generation >= generation {
                if m.generation > generation && generation > 0 {
                    tracing::info!(
                        "winch {i}: estimates of generation {} from cycle {} on",
                        m.generation,
                        m.stamp
                    );
                }
                generation = m.generation;
                e_box.push(m);
            }
        }
        while let Some(m) = plans.receive().map_err(err)? {
            p_box.push(m);
        }
        loop {
            let picked = if replay {
                // the recorded command of cycle k names what it consumed
                let Some(p) = p_box.first_from(next) else {
                    break;
                };
                // the recorded process started afresh here (a restart): so does this
                fresh = p.cold == 1;
                if fresh {
                    controller = control::Controller::new(scen.controller)
                        .map_err(|e| Fatal(format!("{name}: {e}")))?;
                    force = control::ForceFallback::new(safety, td);
                    (last_force, last_estimate) = (None, None);
                }
                let e = match p.estimate_stamp {
                    NO_STAMP => None,
                    k => match e_box.get(k).or(last_estimate.filter(|e| e.stamp == k)) {
                        Some(e) => Some(e),
                        None => break,
                    },
                };
                let f = f_box
                    .get(p.force_stamp)
                    .or(last_force.filter(|f| f.stamp == p.force_stamp));
                match (s_box.get(p.sensor_stamp), f) {
                    (Some(s), Some(f)) => (p.stamp, s, Some(f), e, Some(p.generation)),
                    _ => break,
                }
            } else {
                let Some(s) = s_box.first_from(next) else {
                    break;
                };
                let k = s.stamp;
                let (f, e) = match mode {
                    Mode::Lockstep => match (f_box.get(k), e_box.get(k)) {
                        (Some(f), Some(e)) => (Some(f), Some(e)),
                        _ => break,
                    },
                    Mode::Realtime => {
                        let e = e_box.get(k);
                        // the estimate's time is up at `estimate_wait` of the cycle (or,
                        // before the first tick, that long after the sample came)
                        let waited_out = match svc.due_ns(k) {
                            Some(due) => now_ns() >= due + (estimate_wait * td * 1e9) as u64,
                            None => {
                                let since = match sensor_seen {
                                    Some((sk, at)) if sk == k => at,
                                    _ => {
                                        let now = Instant::now();
                                        sensor_seen = Some((k, now));
                                        now
                                    }
                                };
                                since.elapsed().as_secs_f64() >= estimate_wait * td
                            }
                        };
                        if e.is_none() && !waited_out {
                            break;
                        }
                        // a missing estimate: the last one, while it is young enough
                        let e = e
                            .or(last_estimate)
                            .filter(|e| (k - e.stamp) as f64 * td <= safety.estimate_max_age_s);
                        // the newest up to k; a controller started after those
                        // went out (a trajectory's are sent ahead) has later ones only
                        let f = f_box.get(k).or(f_box.latest_up_to(k)).or(last_force);
                        (f.or(f_box.first_from(k)), e)
                    }
                };
                (k, s, f, e, None)
            };
            let (k, s, f, e, label) = picked;
            let Some(f) = f else { break };
            // the outer loop's target when it is fresh; else held, then ramped
            let Some(f_c) = force.f_c(fresh_force(k, &f)) else {
                break;
            };
            let est = choose_estimate(k, e.as_ref(), &offline);
            if e.is_none_or(|e| e.stamp != k) {
                stale += 1;
            }
            let (theta_c, was_held) = match controller.step(&s.sample(), f_c, &est) {
                Ok(th) => (th, !s.sample().is_usable()),
                Err(_) => (f64::NAN, true),
            };
            if was_held {
                held += 1;
            }
            // a hold goes out too (θ_c NaN): the driver keeps its target, and the
            // master's cycle is not left waiting
            let sent_us = svc.sent_us(k);
            out.send(&ServoCmd {
                stamp: k,
                sensor_stamp: s.stamp,
                force_stamp: f.stamp,
                estimate_stamp: e.map_or(NO_STAMP, |e| e.stamp),
                // a replay labels the estimate as the recorded command did (during a
                // hot swap two generations computed it, bit for bit the same)
                estimate_generation: label
                    .filter(|&g| g > 0 && e.is_some())
                    .unwrap_or(e.map_or(0, |e| e.generation)),
                theta_c,
                held: was_held as u8,
                cold: fresh as u8,
                _pad: [0; 2],
                sent_us,
            })
            .map_err(err)?;
            fresh = false;
            gate.arrive(k, on_bus);
            if last_force.is_none_or(|l| f.stamp > l.stamp) {
                last_force = Some(f);
            }
            if let Some(e) = e.filter(|e| e.stamp == k) {
                last_estimate = Some(e);
            }
            next = k + 1;
            done = k >= last_cycle;
            svc.force_error(f.f_c_at_sample - s.f);
            svc.done(k, held + stale);
            s_box.drop_before(next);
            f_box.drop_before(next.saturating_sub(8));
            e_box.drop_before(next.saturating_sub(8));
        }
    }
    if stale > 0 {
        tracing::warn!("winch {i}: {stale} cycles ran without a fresh estimate");
    }
    Ok(())
}

/// Realtime: how far into its cycle a controller waits for the cycle's estimate
/// before it goes on without (with the newest, or the offline parameters), as a
/// share of the time to the bus slot: the rest is for the commands of every winch.
const ESTIMATE_WAIT: f64 = 2.0 / 3.0;
/// The shortest timed wait (a deadline just past is acted on at the next look).
const MIN_WAIT: Duration = Duration::from_micros(20);

/// Cycles a target force may lag its cycle and still count as the outer loop's
/// (it is computed on the master's tick, which comes after the samples).
const FORCE_LAG: u64 = 2;

/// The target force of cycle `k` from `f`, if `f` is fresh enough to be the outer
/// loop's; otherwise the fallback holds, then ramps. A replay applies the same rule
/// to the force its plan names.
fn fresh_force(k: u64, f: &ForceCmd) -> Option<f64> {
    (f.stamp + FORCE_LAG >= k).then_some(f.f_c)
}

/// The estimate a cycle `k` uses: the estimator's of cycle k; an older one with its
/// prediction dropped (its parameters still hold, its predicted drum angle does
/// not: the controller then uses the measured one, as (7)); with none, the offline
/// parameters. The same rule serves a replay, which names the estimate it had.
fn choose_estimate(
    k: u64,
    e: Option<&EstimateMsg>,
    offline: &control::Estimate,
) -> control::Estimate {
    match e {
        Some(e) if e.stamp == k => e.estimate(),
        Some(e) => control::Estimate {
            warm: false,
            ..e.estimate()
        },
        None => control::Estimate {
            warm: false,
            ..*offline
        },
    }
}
