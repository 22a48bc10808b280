//! outer-loop: publishes each winch's target force for every cycle of the master's
//! clock. For the paper's rig it is the target trajectory of Table 2 (the numerical
//! substructure of a moored platform is the lab deployment's).

use msgs::{topic, ForceCmd, ServiceKind, Tick};
use runtime::{Fatal, Inputs, Service};
use std::time::Duration;

fn main() -> std::process::ExitCode {
    runtime::main_of(run)
}

fn run() -> Result<(), Fatal> {
    let mut svc = Service::start(ServiceKind::OuterLoop)?;
    let name = "outer-loop";
    let scen = svc.deployment.scenario();
    let td = svc.deployment.td();
    let n = svc.deployment.winches();
    let ticks = svc.subscriber::<Tick>(topic::TICK)?;
    let out: Vec<_> = (0..n)
        .map(|i| svc.publisher::<ForceCmd>(&topic::winch(i, topic::FORCE_CMD)))
        .collect::<Result<_, _>>()?;
    let inputs = Inputs::new().map_err(|e| Fatal(format!("{name}: {e}")))?;
    let _g = inputs
        .waitset()
        .attach_notification(ticks.listener())
        .map_err(|e| Fatal(format!("{name}: cannot wait on the clock: {e:?}")))?;
    svc.beat(msgs::NO_STAMP, 0);
    let mut last = false;
    while !svc.stopping() && !last {
        inputs
            .wait(Duration::from_millis(100))
            .map_err(|e| Fatal(format!("{name}: {e}")))?;
        while let Some(t) = ticks.receive().map_err(|e| Fatal(format!("{name}: {e}")))? {
            for o in &out {
                // the command of cycle k takes effect at its end; the sample of cycle
                // k shows the target at its start
                o.send(&ForceCmd {
                    stamp: t.stamp,
                    f_c: scen.force.value(t.t + td),
                    f_c_at_sample: scen.force.value(t.t),
                })
                .map_err(|e| Fatal(format!("{name}: {e}")))?;
            }
            last |= t.last == 1;
            if t.stamp % 50 == 0 {
                svc.beat(t.stamp, 0);
            }
        }
    }
    Ok(())
}
