//! estimator: one per winch. Polynomial prediction, spring and model estimation and
//! adaptive delay on the winch's sensor samples; publishes an estimate per cycle with
//! its generation and the stamps it consumed.
//!
//! Consumption rule: cycle k's estimate uses sensor k and force command k (lockstep:
//! waits for both); in realtime a missing force command k is replaced by the newest
//! one before it. In a replay (`--replay`) the plan of cycle k names the two stamps.

use msgs::{topic, EstimateMsg, ForceCmd, Plan, Sensor, ServiceKind};
use runtime::{Fatal, Inbox, Inputs, Mode, Service};
use std::time::Duration;

fn main() -> std::process::ExitCode {
    runtime::main_of(run)
}

fn run() -> Result<(), Fatal> {
    let mut svc = Service::start(ServiceKind::Estimator)?;
    let name = "estimator";
    let i = svc.winch();
    let generation = svc.args.generation;
    let mode = svc.deployment.deployment.mode;
    let last_cycle = svc.deployment.total_cycles().saturating_sub(1);
    let mut estimator = control::Estimator::new(svc.deployment.scenario().estimator)
        .map_err(|e| Fatal(format!("{name}: {e}")))?;
    let sensors = svc.subscriber::<Sensor>(&topic::winch(i, topic::SENSOR))?;
    let forces = svc.subscriber::<ForceCmd>(&topic::winch(i, topic::FORCE_CMD))?;
    let plans = svc.subscriber::<Plan>(&topic::winch(i, topic::PLAN_ESTIMATOR))?;
    let replay = svc.args.replay;
    let out = svc.publisher::<EstimateMsg>(&topic::winch(i, topic::ESTIMATE))?;
    let inputs = Inputs::new().map_err(|e| Fatal(format!("{name}: {e}")))?;
    let ws = inputs.waitset();
    let _g = [sensors.listener(), forces.listener(), plans.listener()]
        .into_iter()
        .map(|l| ws.attach_notification(l))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| Fatal(format!("{name}: cannot wait on inputs: {e:?}")))?;
    let mut s_box = Inbox::new(64);
    let mut f_box = Inbox::new(64);
    let mut p_box = Inbox::new(64);
    let mut next: u64 = 0;
    let mut done = false;
    svc.beat(msgs::NO_STAMP, 0);
    while !svc.stopping() && !done {
        inputs
            .wait(Duration::from_millis(100))
            .map_err(|e| Fatal(format!("{name}: {e}")))?;
        while let Some(s) = sensors
            .receive()
            .map_err(|e| Fatal(format!("{name}: {e}")))?
        {
            s_box.push(s);
        }
        while let Some(f) = forces
            .receive()
            .map_err(|e| Fatal(format!("{name}: {e}")))?
        {
            f_box.push(f);
        }
        while let Some(p) = plans.receive().map_err(|e| Fatal(format!("{name}: {e}")))? {
            p_box.push(p);
        }
        if replay {
            // the recorded estimate of cycle k names what it consumed
            while let Some(p) = p_box.first_from(next) {
                let (Some(s), Some(f)) = (s_box.get(p.sensor_stamp), f_box.get(p.force_stamp))
                else {
                    break;
                };
                let e = estimator.step(&s.sample(), f.f_c_at_sample);
                out.send(&EstimateMsg::new(p.stamp, s.stamp, f.stamp, generation, &e))
                    .map_err(|e| Fatal(format!("{name}: {e}")))?;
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
                (None, Mode::Realtime) => match f_box.latest_up_to(k) {
                    Some(f) => f,
                    None => break,
                },
                (None, Mode::Lockstep) => break,
            };
            let e = estimator.step(&s.sample(), f.f_c_at_sample);
            out.send(&EstimateMsg::new(k, s.stamp, f.stamp, generation, &e))
                .map_err(|e| Fatal(format!("{name}: {e}")))?;
            next = k + 1;
            done = k >= last_cycle;
            if k % 50 == 0 {
                svc.beat(k, 0);
            }
            s_box.drop_before(next);
            f_box.drop_before(next.saturating_sub(8));
        }
    }
    Ok(())
}
