//! servo-driver: one per winch. Takes the controller's shaft commands to the drive,
//! limiting the step and rate of θ_c, and reports the drive's feedback. The drive is
//! on the "direct" bus (fake-hardware's typed messages, [`direct`]) or on a CANopen
//! bus, in-memory or SocketCAN ([`canbus`]): the same limiter and watchdog decide
//! the target, the bus carries it.
//!
//! Realtime watchdog: when no command came for the cycle before, the driver sends
//! its own target for the cycle; after `safety.watchdog_cycles` such cycles it holds
//! the spring deflection (constant tension) and ramps it to `safety.safe_tension`,
//! and when commands come back it blends to them over `safety.handover_s`.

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
    let i = svc.winch();
    match svc.deployment.drive_link(i) {
        Ok(DriveLink::Direct) => direct::run(svc),
        Ok(DriveLink::CanOpen {
            bus, node, winches, ..
        }) => canbus::run(svc, bus, node, winches),
        Err(e) => Err(Fatal(format!("servo-driver: winch {i}: {e}"))),
    }
}
