//! outer-loop: publishes each winch's target force for every cycle of the master's
//! clock. For the paper's rig it is the target trajectory of Table 2. For the moored
//! platform it is the numerical substructure: the mooring model turns the body's
//! measured motion into the reference load w_ref, and the force allocation turns
//! that into cable tensions within [f_min, f_max], smoothed and rate limited; an
//! infeasible w_ref is reported with what was applied instead.
//!
//! A trajectory's targets go out [`LEAD`] cycles ahead of the master's tick: each
//! cycle's target is then in well before its sensor sample, and the estimator, which
//! needs both, wakes once a cycle.
//!
//! Consumption rule (platform): cycle k's tensions use the motion of cycle k
//! (lockstep: waits for it); in realtime a motion older than the cycle before is
//! stale and the tensions are held. `f_c_at_sample` of cycle k is the target of
//! cycle k − 1, the one in force when cycle k's sample was taken.

use msgs::{topic, ForceCmd, MotionMsg, ServiceKind, Tick};
use runtime::{Fatal, Inbox, Inputs, Mode, Service};
use std::time::Duration;

/// How many cycles ahead of the tick a trajectory's targets are published.
const LEAD: u64 = 2;

fn main() -> std::process::ExitCode {
    runtime::main_of(run)
}

fn run() -> Result<(), Fatal> {
    let mut svc = Service::start(ServiceKind::OuterLoop)?;
    let name = "outer-loop";
    let err = |e: String| Fatal(format!("{name}: {e}"));
    let dep = svc.deployment.clone();
    let scen = dep.scenario();
    let td = dep.td();
    let n = dep.winches();
    let mode = dep.deployment.mode;
    let ticks = svc.subscriber::<Tick>(topic::TICK)?;
    let out: Vec<_> = (0..n)
        .map(|i| svc.publisher::<ForceCmd>(&topic::winch(i, topic::FORCE_CMD)))
        .collect::<Result<_, _>>()?;
    let (mut platform, motion) = match dep.has_platform() {
        true => (
            Some(dep.outer_loop().map_err(|e| err(e.to_string()))?),
            Some(svc.subscriber::<MotionMsg>(topic::MOTION)?),
        ),
        false => (None, None),
    };
    // a restarted outer loop continues from the tensions the winches hold now
    let sensors: Vec<_> = match dep.has_platform() {
        true => (0..n)
            .map(|i| svc.subscriber::<msgs::Sensor>(&topic::winch(i, topic::SENSOR)))
            .collect::<Result<_, _>>()?,
        false => Vec::new(),
    };
    let mut held: Vec<Option<f64>> = vec![None; sensors.len()];
    // one wake-up a cycle: the body's motion (it follows the tick), or for a
    // trajectory the tick; a motion that does not come is waited out for two cycles
    let inputs = Inputs::new().map_err(|e| err(e.to_string()))?;
    let inputs = inputs
        .arm([motion.as_ref().map_or(ticks.listener(), |m| m.listener())])
        .map_err(err)?;
    let timeout = match (mode, &motion) {
        (Mode::Realtime, Some(_)) => {
            Duration::from_secs_f64(2.0 * td).min(Duration::from_millis(100))
        }
        _ => Duration::from_millis(100),
    };
    let mut t_box: Inbox<Tick> = Inbox::new(64);
    let mut m_box: Inbox<MotionMsg> = Inbox::new(64);
    let mut last_m: Option<MotionMsg> = None;
    let mut prev: Vec<f64> = match &platform {
        Some(ol) => ol.output().f_c().to_vec(),
        None => Vec::new(),
    };
    let mut infeasible_since: Option<u64> = None;
    // the trajectory's: the cycle times, the last cycle whose target went out
    let times = scen.cycle_times().map_err(|e| err(e.to_string()))?;
    let last_cycle = dep.total_cycles().saturating_sub(1);
    let mut published: Option<u64> = None;
    let mut next = 0u64;
    let mut last = false;
    svc.beat(msgs::NO_STAMP, 0);
    while !svc.stopping() && !last {
        svc.wait(&inputs, timeout)?;
        while let Some(t) = ticks.receive().map_err(err)? {
            t_box.push(t);
        }
        if let Some(m) = &motion {
            while let Some(x) = m.receive().map_err(err)? {
                m_box.push(x);
            }
        }
        for (h, sub) in held.iter_mut().zip(&sensors) {
            while let Some(x) = sub.receive().map_err(err)? {
                if x.valid == 1 {
                    *h = Some(x.f);
                }
            }
        }
        while let Some(t) = t_box.first_from(next) {
            let k = t.stamp;
            if next == 0 && k > 0 {
                if let (Some(ol), Some(f)) = (
                    platform.as_mut(),
                    held.iter().copied().collect::<Option<Vec<f64>>>(),
                ) {
                    ol.start_from(&f).map_err(|e| err(e.to_string()))?;
                    prev = ol.output().f_c().to_vec();
                    tracing::info!(
                        "joined at cycle {k}: continuing from the measured tensions {f:.3?} N"
                    );
                }
            }
            match platform.as_mut() {
                None => {
                    // a trajectory: the targets up to LEAD cycles ahead, so that each
                    // cycle's target is in well before its sample
                    let first = match published {
                        Some(p) if p >= k => p + 1,
                        _ => k,
                    };
                    for j in first..=(k + LEAD).min(last_cycle) {
                        let t_j = times.start(j);
                        // ahead of its cycle: negative
                        let sent_us = svc.sent_us(j);
                        for o in &out {
                            // the command of cycle j takes effect at its end; the
                            // sample of cycle j shows the target at its start
                            o.send(&ForceCmd {
                                stamp: j,
                                f_c: scen.force.value(t_j + td),
                                f_c_at_sample: scen.force.value(t_j),
                                sent_us,
                                _pad: [0; 4],
                            })
                            .map_err(err)?;
                        }
                        published = Some(j);
                    }
                }
                Some(ol) => {
                    let m = match (m_box.get(k), mode) {
                        (Some(m), _) => Some(m),
                        (None, Mode::Lockstep) => break,
                        (None, Mode::Realtime) => last_m.filter(|m| m.stamp + 1 >= k),
                    };
                    if let Some(m) = m {
                        last_m = Some(m);
                    }
                    let o = ol.step(m.and_then(|m| m.motion()));
                    match (o.feasible, infeasible_since) {
                        (false, None) => {
                            infeasible_since = Some(k);
                            tracing::warn!(
                                "cycle {k}: w_ref ({:.3} N, {:.3} N, {:.3} N·m) is out of reach ({}); applied ({:.3} N, {:.3} N, {:.3} N·m)",
                                o.w_ref[0], o.w_ref[1], o.w_ref[2],
                                o.reason.map_or("-".to_string(), |r| r.to_string()),
                                o.applied[0], o.applied[1], o.applied[2],
                            );
                        }
                        (true, Some(since)) => {
                            infeasible_since = None;
                            tracing::warn!("cycle {k}: w_ref is within reach again (out of reach since cycle {since})");
                        }
                        _ => {}
                    }
                    let sent_us = svc.sent_us(k);
                    for (i, o_i) in out.iter().enumerate() {
                        o_i.send(&ForceCmd {
                            stamp: k,
                            f_c: o.f_c()[i],
                            f_c_at_sample: prev[i],
                            sent_us,
                            _pad: [0; 4],
                        })
                        .map_err(err)?;
                    }
                    prev.copy_from_slice(o.f_c());
                }
            }
            last |= t.last == 1;
            next = k + 1;
            svc.done(k, platform.as_ref().map_or(0, |ol| ol.infeasible_cycles()));
            t_box.drop_before(next);
            m_box.drop_before(next.saturating_sub(2));
        }
    }
    if let Some(ol) = &platform {
        if ol.infeasible_cycles() > 0 {
            tracing::warn!(
                "{} cycles had a w_ref out of the cables' reach",
                ol.infeasible_cycles()
            );
        }
    }
    Ok(())
}
