//! Winch physics (paper section II): the actuator model (1)-(5), its named effects, the
//! 1-DOF test rig in both configurations, the trajectories of Table 2, and the sensors.
//! Pure: no I/O, no clock. Deterministic for a seed.

pub mod actuator;
pub mod effects;
pub mod error;
pub mod rig;
pub mod sensors;
pub mod servo;
pub mod trajectory;

pub use actuator::{ActuatorModel, ActuatorParams, DrumState, ForceSplit};
pub use effects::{EffectId, Effects};
pub use error::PhysicsError;
pub use rig::{driver_actuator, Configuration, MassSpringRig, RigParams, WinchState};
pub use sensors::{quantize, ForceSensor, SensorParams};
pub use servo::{DelayLine, Servo};
pub use trajectory::{EeTrajectory, ForceTrajectory, PeriodSchedule};
