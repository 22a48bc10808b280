//! servo-driver: one per bus (or, with `servo_driver.processes = "per-winch"`, one
//! per winch). Takes the controllers' shaft commands to the drives, limiting the
//! step and rate of θ_c, and reports the drives' feedback. The drives are on the
//! "direct" bus (fake-hardware's typed messages, [`direct`]) or on a CANopen bus,
//! in-memory or SocketCAN ([`canbus`]): the same limiter and watchdog decide each
//! target, the bus carries them. A driver that dies takes its bus's axes to their
//! fail-safe together: the drives hold, and its successor brings them back.
//!
//! Realtime watchdog: when a winch's command of a cycle did not come in time, the
//! driver sends its own target for the cycle; after `safety.watchdog_cycles` such
//! cycles it holds the spring deflection (constant tension) and ramps it to
//! `safety.safe_tension`, and when commands come back it blends to them over
//! `safety.handover_s`.

mod canbus;
mod direct;
mod limiter;

use msgs::ServiceKind;
use runtime::{DriveLink, Fatal, Service};

fn main() -> std::process::ExitCode {
    runtime::main_of(run)
}

fn run() -> Result<(), Fatal> {
    let svc = Service::start(ServiceKind::ServoDriver)?;
    let group = svc
        .deployment
        .driver_group(svc.args.bus.as_deref(), svc.args.winch)
        .map_err(|e| Fatal(format!("servo-driver: {e}")))?;
    match svc.deployment.drive_link(group.winches[0]) {
        Ok(DriveLink::Direct) => direct::run(svc, group),
        Ok(DriveLink::CanOpen { .. }) => canbus::run(svc, group),
        Err(e) => Err(Fatal(format!("servo-driver[{}]: {e}", group.bus))),
    }
}
