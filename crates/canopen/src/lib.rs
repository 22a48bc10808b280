//! CANopen (CiA 301) and the CiA 402 drive profile, as much as it takes to run
//! position drives in cyclic synchronous position mode (CSP) from a servo-driver
//! process, and to emulate such a drive in the simulated hardware with the same
//! frames.
//!
//! * [`frame`]: [`CanFrame`] (11-bit, `#[repr(C)]`), [`NodeId`], the COB-IDs of the
//!   predefined connection set ([`Cob`]).
//! * [`bus`]: the [`Bus`] trait; [`MemoryBus`] (in-process broadcast), [`SocketCanBus`]
//!   (Linux), [`BusSpec`] (`socketcan:can0`, `memory:NAME`).
//! * [`bus_load`]: worst-case load per cycle and its capacity check; a meter of the
//!   bits actually sent and seen.
//! * [`nmt`], [`sdo`], [`emcy`], [`pdo`]: the CiA 301 services used, as codecs.
//! * [`cia402`], [`od`]: the drive state machine and object indices.
//! * [`units`]: radians to counts and back, and the 32-bit wrap on the wire.
//! * [`master`]: [`Axis`], the master's side of one drive: bring-up and cyclic RPDOs.
//! * [`drive`]: [`DriveEmulator`], a simulated drive answering on the bus.
//!
//! Nothing here reads a clock, spawns a thread or blocks: every cyclic call takes
//! the cycle number, and the per-cycle calls ([`Axis::on_frame`], [`Axis::poll`],
//! [`sync_frame`], [`DriveEmulator::on_frame`], [`DriveEmulator::poll`]) do not
//! allocate. Malformed frames are typed errors or ignored and counted, never a
//! panic.
//!
//! # One cycle on the bus
//!
//! The master sends, per axis, its RPDO1 (controlword, target), then one SYNC; at
//! the SYNC each drive latches the target it received and answers with its TPDO1
//! (statusword, position actual value), which the master reads at the start of the
//! next cycle. Heartbeats, EMCY and SDO traffic come in between. See [`master`]
//! and [`drive`] for the call order on each side.

#![warn(missing_docs)]

pub mod bus;
pub mod bus_load;
pub mod cia402;
pub mod drive;
pub mod emcy;
pub mod frame;
pub mod master;
pub mod nmt;
pub mod od;
pub mod pdo;
pub mod sdo;
pub mod units;

pub use bus::{Bus, BusError, BusSpec, MemoryBus, MemoryHub, SocketCanBus};
pub use bus_load::{BusLoadMeter, CapacityError, CycleLoad};
pub use cia402::{decode_statusword, Command, State};
pub use drive::{DriveConfig, DriveEmulator, FaultReaction, Setpoint};
pub use emcy::Emcy;
pub use frame::{CanFrame, Cob, FrameError, NodeId};
pub use master::{Axis, AxisConfig, AxisError, MasterHeartbeat, Phase};
pub use nmt::{sync_frame, HeartbeatProducer, NmtCommand, NmtState};
pub use sdo::AbortCode;
pub use units::PositionScale;
