//! estimator: one per winch. Polynomial prediction, spring and model estimation and
//! adaptive delay on the winch's sensor samples; publishes an estimate per cycle with
//! its generation and the stamps it consumed.
//!
//! Consumption rule: cycle k's estimate uses sensor k and force command k (lockstep:
//! waits for both); in realtime it wakes on the sample only (once it has had a
//! target force), and a force command k
//! not in yet is replaced by the newest one before it, whose target was in force
//! when the sample was taken ([`msgs::ForceCmd::target_at_sample`]). In a replay
//! (`--replay`) the plan of cycle k names the two stamps.
//!
//! Hot swap (`--generation G+1 --takeover`): the new process asks generation G for
//! its state; G writes it after its next cycle k (a snapshot file) and says so; the
//! new one restores it and computes cycle k+1 on, from the inputs it has buffered
//! meanwhile, so its estimates equal G's to the bit. Once it has worked through that
//! backlog it says from which cycle on it keeps up (`CAUGHT_UP`); G publishes up to
//! that cycle, so the controller, which takes the higher generation, then has only
//! the new one's estimates (in lockstep the switch cannot hang on which process the
//! scheduler runs first). G exits when a command used the new generation, and
//! publishes again if the new one falls silent for [`HANDOVER_WAIT`] or the supervisor
//! calls the swap off (`ABORT`: the new one exited, hung or did not catch up). With no answer
//! within [`HANDOVER_WAIT`], the new one starts cold from the samples it has.

use msgs::{topic, EstimateMsg, ForceCmd, Plan, Sensor, ServiceKind, ServoCmd, SwapMsg};
use runtime::{Fatal, Inbox, Inputs, Mode, Service};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// How long a new generation waits for the old one's state.
const HANDOVER_WAIT: Duration = Duration::from_secs(2);

fn main() -> std::process::ExitCode {
    runtime::main_of(run)
}

/// Where generation `g` of winch `i` leaves its state of cycle `k`.
fn snapshot_path(i: usize, g: u64, k: u64) -> PathBuf {
    let dir = std::env::var(runtime::ENV_RUN_DIR)
        .map(PathBuf::from)
        .unwrap_or_else(|_| std::env::temp_dir());
    let ns = std::env::var(runtime::ENV_PREFIX).unwrap_or_default();
    dir.join(format!("{ns}estimator-{i}-gen{g}-cycle{k}.state"))
}

fn run() -> Result<(), Fatal> {
    let mut svc = Service::start(ServiceKind::Estimator)?;
    let name = "estimator";
    let err = |e: String| Fatal(format!("{name}: {e}"));
    let i = svc.winch();
    let generation = svc.args.generation;
    let mode = svc.deployment.deployment.mode;
    let last_cycle = svc.deployment.total_cycles().saturating_sub(1);
    let mut estimator = control::Estimator::new(svc.deployment.scenario().estimator)
        .map_err(|e| err(e.to_string()))?;
    let sensors = svc.subscriber::<Sensor>(&topic::winch(i, topic::SENSOR))?;
    let forces = svc.subscriber::<ForceCmd>(&topic::winch(i, topic::FORCE_CMD))?;
    let plans = svc.subscriber::<Plan>(&topic::winch(i, topic::PLAN_ESTIMATOR))?;
    let swap_rx = svc.subscriber::<SwapMsg>(&topic::winch(i, topic::ESTIMATOR_SWAP))?;
    let swap_tx = svc.publisher::<SwapMsg>(&topic::winch(i, topic::ESTIMATOR_SWAP))?;
    let cmds = svc.subscriber::<ServoCmd>(&topic::winch(i, topic::SERVO_CMD))?;
    let replay = svc.args.replay;
    let out = svc.publisher::<EstimateMsg>(&topic::winch(i, topic::ESTIMATE))?;
    // waits for anything, and for the input that completes a cycle (the sample,
    // or the force), so that one wake-up a cycle is the rule
    let (any_inputs, sample_inputs) = (Inputs::new().map_err(err)?, Inputs::new().map_err(err)?);
    let force_inputs = Inputs::new().map_err(err)?;
    let any = any_inputs
        .arm([
            sensors.listener(),
            forces.listener(),
            plans.listener(),
            swap_rx.listener(),
        ])
        .map_err(err)?;
    let sample = sample_inputs
        .arm([sensors.listener(), plans.listener(), swap_rx.listener()])
        .map_err(err)?;
    // lockstep with a floating model: a cycle's target force comes after its sample
    // (the outer loop computes it from the motion sensor-acq sends last), so the
    // force is what completes the cycle
    let lockstep_platform = mode == Mode::Lockstep && !replay && svc.deployment.has_platform();
    let force = force_inputs
        .arm([forces.listener(), plans.listener(), swap_rx.listener()])
        .map_err(err)?;
    let mut s_box = Inbox::new(runtime::inbox::BACKLOG);
    let mut f_box = Inbox::new(runtime::inbox::BACKLOG);
    let mut p_box = Inbox::new(64);
    let mut next: u64 = 0;
    let mut done = false;
    // hot swap: a successor asking for the state, or this one waiting for it
    let mut handover = Handover::None;
    let mut waiting_since = (svc.args.takeover && generation > 1).then(Instant::now);
    let mut asked_at: Option<Instant> = None;
    // the new generation: whether it said it keeps up; the old one: from which cycle
    // the new one publishes, and since when
    let mut announced = !(svc.args.takeover && generation > 1);
    let mut quiet_from: Option<(u64, Instant)> = None;
    // no estimate sent yet, and no state taken over: the first is a fresh process's
    let mut fresh = true;
    svc.beat(msgs::NO_STAMP, 0);
    while !svc.stopping() && !done {
        // realtime: the sample only (the cycle's target force is taken as it is);
        // lockstep: the sample once the cycle's force is in
        let lacks_only_the_sample = !replay
            && match mode {
                // once it has had a target force (not before the outer loop's first)
                Mode::Realtime => f_box.first_from(0).is_some(),
                Mode::Lockstep => f_box.get(next).is_some() && s_box.get(next).is_none(),
            };
        let inputs = match (lockstep_platform, lacks_only_the_sample) {
            (true, _) => &force,
            (false, true) => &sample,
            (false, false) => &any,
        };
        svc.wait(inputs, Duration::from_millis(100))?;
        while let Some(s) = sensors.receive().map_err(err)? {
            s_box.push(s);
        }
        while let Some(f) = forces.receive().map_err(err)? {
            f_box.push(f);
        }
        while let Some(p) = plans.receive().map_err(err)? {
            p_box.push(p);
        }
        while let Some(m) = swap_rx.receive().map_err(err)? {
            match m.kind {
                SwapMsg::REQUEST
                    if m.from_generation == generation && handover == Handover::None =>
                {
                    handover = Handover::Asked(m.to_generation);
                }
                SwapMsg::CAUGHT_UP if m.from_generation == generation => {
                    quiet_from = Some((m.stamp, Instant::now()));
                }
                SwapMsg::ABORT if m.from_generation == generation => {
                    // the successor is gone: serve on, and take the next request
                    if let Handover::Written(_, k) = handover {
                        let _ = std::fs::remove_file(snapshot_path(i, generation, k));
                    }
                    tracing::warn!(
                        "winch {i}: the swap to generation {} is off; generation {generation} serves on",
                        m.to_generation
                    );
                    handover = Handover::None;
                    quiet_from = None;
                }
                SwapMsg::STATE_READY
                    if m.to_generation == generation && waiting_since.is_some() =>
                {
                    let path = snapshot_path(i, m.from_generation, m.stamp);
                    estimator = record::snapshot::read(&path).map_err(|e| err(e.to_string()))?;
                    let _ = std::fs::remove_file(&path);
                    next = m.stamp + 1;
                    waiting_since = None;
                    fresh = false;
                    tracing::info!(
                        "winch {i}: generation {generation} took the state of generation {} after cycle {}",
                        m.from_generation,
                        m.stamp
                    );
                }
                _ => {}
            }
        }
        if let Some(since) = waiting_since {
            // ask (again: the old one may not see a request sent before it listened)
            if asked_at.is_none_or(|t| t.elapsed() > Duration::from_millis(100)) {
                swap_tx
                    .send(&SwapMsg::new(
                        SwapMsg::REQUEST,
                        0,
                        generation - 1,
                        generation,
                    ))
                    .map_err(err)?;
                asked_at = Some(Instant::now());
            }
            if since.elapsed() < HANDOVER_WAIT {
                continue;
            }
            // no state: start cold from the oldest sample at hand
            tracing::warn!(
                "winch {i}: generation {} did not hand over its state; starting cold",
                generation - 1
            );
            waiting_since = None;
            next = s_box.first_from(0).map_or(0, |s| s.stamp);
        }
        // the controller uses the successor: this generation's work is done
        let mut switched = false;
        while let Some(c) = cmds.receive().map_err(err)? {
            if let Handover::Written(to, _) = handover {
                switched |= c.estimate_generation >= to;
            }
        }
        if switched {
            tracing::info!("winch {i}: generation {generation} handed over; exiting");
            return Ok(());
        }
        if quiet_from.is_some_and(|(_, since)| since.elapsed() > HANDOVER_WAIT) {
            tracing::warn!(
                "winch {i}: generation {} went silent after it caught up; generation {generation} carries on",
                generation + 1
            );
            quiet_from = None;
        }
        if replay {
            // the recorded estimate of cycle k names what it consumed
            while let Some(p) = p_box.first_from(next) {
                let (Some(s), Some(f)) = (s_box.get(p.sensor_stamp), f_box.get(p.force_stamp))
                else {
                    break;
                };
                if p.cold == 1 {
                    // the recorded process started afresh here (a restart): so does this
                    estimator = control::Estimator::new(svc.deployment.scenario().estimator)
                        .map_err(|e| err(e.to_string()))?;
                }
                let e = estimator.step(&s.sample(), f.target_at_sample(s.stamp));
                let g = if p.generation > 0 {
                    p.generation
                } else {
                    generation
                };
                let mut m = EstimateMsg::new(p.stamp, s.stamp, f.stamp, g, &e);
                m.cold = p.cold;
                out.send(&m).map_err(err)?;
                next = p.stamp + 1;
                done = p.stamp >= last_cycle;
            }
            continue;
        }
        // every sensor sample from `next` on, in order
        while let Some(s) = s_box.first_from(next) {
            let k = s.stamp;
            let f = match (f_box.get(k), mode) {
                (Some(f), _) => f,
                // the newest before it; a process started after those went out
                // (a trajectory's are sent ahead) has the oldest after it only
                (None, Mode::Realtime) => match f_box.latest_up_to(k).or(f_box.first_from(k)) {
                    Some(f) => f,
                    None => break,
                },
                (None, Mode::Lockstep) => break,
            };
            let e = estimator.step(&s.sample(), f.target_at_sample(k));
            if quiet_from.is_none_or(|(q, _)| k < q) {
                let mut m = EstimateMsg::new(k, s.stamp, f.stamp, generation, &e);
                m.sent_us = svc.sent_us(k);
                m.cold = std::mem::take(&mut fresh) as u8;
                out.send(&m).map_err(err)?;
            }
            next = k + 1;
            done = k >= last_cycle;
            svc.done(k, 0);
            s_box.drop_before(next);
            f_box.drop_before(next.saturating_sub(8));
            if let Handover::Asked(to) = handover {
                // hand the state of this cycle to the successor, and keep estimating
                // until the controller has switched
                let path = snapshot_path(i, generation, k);
                record::snapshot::write(&path, &estimator).map_err(|e| err(e.to_string()))?;
                swap_tx
                    .send(&SwapMsg::new(SwapMsg::STATE_READY, k, generation, to))
                    .map_err(err)?;
                tracing::info!(
                    "winch {i}: generation {generation} wrote its state of cycle {k} for generation {to}"
                );
                handover = Handover::Written(to, k);
            }
        }
        if !announced && s_box.first_from(next).is_none() {
            // a new generation through its backlog: from `next` on it keeps up
            swap_tx
                .send(&SwapMsg::new(
                    SwapMsg::CAUGHT_UP,
                    next,
                    generation - 1,
                    generation,
                ))
                .map_err(err)?;
            tracing::info!("winch {i}: generation {generation} keeps up from cycle {next}");
            announced = true;
        }
    }
    if done && handover != Handover::None {
        tracing::warn!(
            "winch {i}: the run ended before generation {} took over",
            generation + 1
        );
    }
    Ok(())
}

/// Where this generation is in a hot swap.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Handover {
    /// No successor.
    None,
    /// A successor of this generation asked for the state.
    Asked(u64),
    /// The state (of the cycle) is written; waiting for the controller to switch.
    Written(u64, u64),
}
