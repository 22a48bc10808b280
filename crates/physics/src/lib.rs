//! Winch physics (paper section II): the actuator model (1)-(5), its named effects, the
//! 1-DOF test rig in both configurations, the lab's moored platform, the trajectories
//! of Table 2, and the sensors.
//! Pure: no I/O, no clock. Deterministic for a seed.

pub mod actuator;
mod cable_winch;
pub mod effects;
pub mod error;
pub mod geometry;
pub mod platform;
pub mod rig;
pub mod sensors;
pub mod servo;
pub mod trajectory;

pub use actuator::{ActuatorModel, ActuatorParams, DrumState, ForceSplit};
pub use effects::{EffectId, Effects};
pub use error::PhysicsError;
pub use geometry::{allocation_matrix, CableGeometry, Motion, Pose};
pub use platform::{
    lab_winches, lab_winches_with, LabWinch, MooredPlatform, PlatformParams, WaveParams,
    LAB_PRETENSION,
};
pub use rig::{driver_actuator, Configuration, MassSpringRig, RigParams, WinchState};
pub use sensors::{quantize, ForceSensor, SensorParams};
pub use servo::{DelayLine, Servo};
pub use trajectory::{EeTrajectory, ForceTrajectory, PeriodSchedule};
