//! What fake-hardware drives, cycle by cycle: a simulated world of one or more
//! winches. The paper's rig ([`Plant`]) and the moored platform of the lab both are one.

use crate::Plant;
use control::SensorSample;
use physics::{Motion, WinchState};

/// A simulated world of winches, advanced one control cycle at a time. Winch `i` is
/// the deployment's winch `i`; the protocol per cycle is: read `sample`s (and
/// `motion`), give each winch its `command`, then `advance`.
pub trait World {
    /// Number of force-controlled winches.
    fn winches(&self) -> usize;
    /// The control cycle about to start.
    fn cycle(&self) -> u64;
    /// Cycles in the whole run.
    fn total_cycles(&self) -> u64;
    /// Time of this cycle's start [s].
    fn time(&self) -> f64;
    /// Whether the run's duration is over.
    fn finished(&self) -> bool;
    /// The DAQ sample of winch `i` a cycle starting now reads.
    fn sample(&self, i: usize) -> SensorSample;
    /// The true state of winch `i` now.
    fn winch_state(&self, i: usize) -> WinchState;
    /// The shaft command at winch `i`'s servo input from now on (a command due now
    /// included) [rad]: what its drive reports as its target.
    fn servo_input(&self, i: usize) -> f64;
    /// The shaft command at winch `i`'s servo input now [rad].
    fn applied(&self, i: usize) -> f64;
    /// The shaft command of winch `i` computed in this cycle (it reaches the servo
    /// at the cycle's end, τ_cc = T_d).
    fn command(&mut self, i: usize, theta_c: f64);
    /// Runs the physics and the DAQ over one control cycle.
    fn advance(&mut self);
    /// The floating body's measured motion at this cycle's start, if the world has one.
    fn motion(&self) -> Option<Motion>;
}

impl World for Plant {
    fn winches(&self) -> usize {
        1
    }
    fn cycle(&self) -> u64 {
        Plant::cycle(self)
    }
    fn total_cycles(&self) -> u64 {
        Plant::total_cycles(self)
    }
    fn time(&self) -> f64 {
        Plant::time(self)
    }
    fn finished(&self) -> bool {
        Plant::finished(self)
    }
    fn sample(&self, _i: usize) -> SensorSample {
        Plant::sample(self)
    }
    fn winch_state(&self, _i: usize) -> WinchState {
        Plant::winch_state(self)
    }
    fn servo_input(&self, _i: usize) -> f64 {
        Plant::servo_input(self)
    }
    fn applied(&self, _i: usize) -> f64 {
        Plant::applied(self)
    }
    fn command(&mut self, _i: usize, theta_c: f64) {
        Plant::command(self, theta_c)
    }
    fn advance(&mut self) {
        Plant::advance(self)
    }
    fn motion(&self) -> Option<Motion> {
        None
    }
}
