//! The closed-loop simulator: the paper's rig (physics) driven by the estimator and
//! controller of the control crate, sampled as in Figure 10, and the paper's Tests 1-12
//! on it. Pure: no I/O, no clock; deterministic for a seed.

pub mod analysis;
pub mod closed_loop;
pub mod lab;
pub mod paper;
pub mod world;

pub use closed_loop::{
    run, CycleLog, CycleTimes, DaqLog, Event, Plant, Run, Scenario, SimError, Truth,
};
pub use lab::{LabPlant, LabScenario, MotionCapture};
pub use world::World;
