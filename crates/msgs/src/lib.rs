//! The wire contract between the processes of the winch stack: `#[repr(C)]`
//! self-contained payloads with fixed type names, the service names, and one protocol
//! version. Every payload that comes out of a cycle names the stamps (and estimator
//! generation) of the inputs it consumed, so that a replay can feed a process exactly
//! what it saw.

use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

/// Version of this contract; a process refuses a deployment that names another.
pub const PROTOCOL_VERSION: u32 = 3;

/// Most winches a deployment can have.
pub const MAX_WINCHES: usize = 8;

/// No stamp: an input that was not (yet) available.
pub const NO_STAMP: u64 = u64::MAX;

/// The master's clock: cycle `stamp` starts at simulated time `t`.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[type_name("winch::Tick.v2")]
#[repr(C)]
pub struct Tick {
    /// Cycle number k.
    pub stamp: u64,
    /// Cycle start time [s].
    pub t: f64,
    /// Realtime: when the cycle was due to start, CLOCK_MONOTONIC [ns] (every process
    /// of the machine shares that clock and measures its own lateness against it).
    /// 0 in lockstep, so lockstep logs stay free of wall-clock facts.
    pub release_ns: u64,
    /// 1 when this is the last cycle: every process ends after it.
    pub last: u8,
    /// Padding.
    pub _pad: [u8; 7],
}

/// One DAQ sample of one winch, as the hardware delivers it.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[type_name("winch::Daq.v1")]
#[repr(C)]
pub struct Daq {
    /// Cycle whose start reads this sample.
    pub stamp: u64,
    /// Drum encoder θw [rad].
    pub theta_w: f64,
    /// Motor encoder θs [rad].
    pub theta_s: f64,
    /// Load cell f [N].
    pub f: f64,
    /// 1 if the hardware flags the sample good.
    pub valid: u8,
    /// Padding.
    pub _pad: [u8; 7],
}

/// A winch's sensor sample after acquisition (`winch/i/sensor`).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[type_name("winch::Sensor.v2")]
#[repr(C)]
pub struct Sensor {
    /// Cycle k.
    pub stamp: u64,
    /// θw [rad].
    pub theta_w: f64,
    /// θs [rad].
    pub theta_s: f64,
    /// f [N].
    pub f: f64,
    /// 1 if valid (finite, in range, fresh).
    pub valid: u8,
    /// Padding.
    pub _pad: [u8; 3],
    /// When sensor-acq sent it, after cycle k's release [µs] (see [`Tick::release_ns`]).
    pub sent_us: f32,
}

impl Sensor {
    /// The control crate's view of it.
    pub fn sample(&self) -> control::SensorSample {
        control::SensorSample {
            theta_w: self.theta_w,
            theta_s: self.theta_s,
            f: self.f,
            valid: self.valid == 1,
        }
    }
}

/// A winch's target force for cycle `stamp` (`winch/i/force_cmd`).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[type_name("winch::ForceCmd.v2")]
#[repr(C)]
pub struct ForceCmd {
    /// Cycle k.
    pub stamp: u64,
    /// f_c for the instant the cycle's command takes effect (its end) [N].
    pub f_c: f64,
    /// f_c at the cycle's start, which the sensor sample of cycle k should show [N].
    pub f_c_at_sample: f64,
    /// When the outer loop sent it, after cycle k's release [µs].
    pub sent_us: f32,
    /// Padding.
    pub _pad: [u8; 4],
}

impl ForceCmd {
    /// The target in force when the sample of cycle `k` was taken, from this
    /// command: its own `f_c_at_sample` when it is cycle k's; the newest before k's,
    /// its `f_c` (the target of its cycle, held since); with none before k's (a
    /// process that started after they went out), the oldest after k's, its
    /// `f_c_at_sample`. The estimator's rule in realtime and in a replay.
    pub fn target_at_sample(&self, k: u64) -> f64 {
        if self.stamp < k {
            self.f_c
        } else {
            self.f_c_at_sample
        }
    }
}

/// The estimator's output for cycle `stamp` (`winch/i/estimate`).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[type_name("winch::Estimate.v2")]
#[repr(C)]
pub struct EstimateMsg {
    /// Cycle k.
    pub stamp: u64,
    /// Stamp of the sensor sample consumed.
    pub sensor_stamp: u64,
    /// Stamp of the force command consumed.
    pub force_stamp: u64,
    /// Estimator generation (a hot-swapped estimator has a higher one).
    pub generation: u64,
    /// θ̂w(t + τ_pred) [rad].
    pub theta_w_pred: f64,
    /// θ̂̇w(t + τ_pred) [rad/s].
    pub theta_w_dot_pred: f64,
    /// θ̂̈w(t + τ_pred) [rad/s²].
    pub theta_w_ddot_pred: f64,
    /// θ̂̇w(t) [rad/s].
    pub theta_w_dot: f64,
    /// τ_pred [s].
    pub tau_pred: f64,
    /// Applied k_θ,r [N/rad].
    pub k_theta_r: f64,
    /// Applied θ0 [rad].
    pub theta_0: f64,
    /// Applied β_m [N].
    pub beta_m: [f64; 4],
    /// Monitored k_θ,r [N/rad].
    pub monitored_k_theta_r: f64,
    /// Monitored θ0 [rad].
    pub monitored_theta_0: f64,
    /// Monitored β_m [N].
    pub monitored_beta_m: [f64; 4],
    /// 1 when the predictor is warm.
    pub warm: u8,
    /// 1 on the first estimate of a process that started without the state of one
    /// before it (a restart after a crash or hang): a replay starts its estimator
    /// afresh there, as the run did.
    pub cold: u8,
    /// Padding.
    pub _pad: [u8; 2],
    /// When the estimator sent it, after cycle k's release [µs].
    pub sent_us: f32,
}

impl EstimateMsg {
    /// Wraps an estimate with the stamps it was computed from.
    pub fn new(
        stamp: u64,
        sensor_stamp: u64,
        force_stamp: u64,
        generation: u64,
        e: &control::Estimate,
    ) -> Self {
        EstimateMsg {
            stamp,
            sensor_stamp,
            force_stamp,
            generation,
            theta_w_pred: e.theta_w_pred,
            theta_w_dot_pred: e.theta_w_dot_pred,
            theta_w_ddot_pred: e.theta_w_ddot_pred,
            theta_w_dot: e.theta_w_dot,
            tau_pred: e.tau_pred,
            k_theta_r: e.k_theta_r,
            theta_0: e.theta_0,
            beta_m: e.beta_m,
            monitored_k_theta_r: e.monitored_k_theta_r,
            monitored_theta_0: e.monitored_theta_0,
            monitored_beta_m: e.monitored_beta_m,
            warm: e.warm as u8,
            cold: 0,
            _pad: [0; 2],
            sent_us: 0.0,
        }
    }

    /// The control crate's view of it.
    pub fn estimate(&self) -> control::Estimate {
        control::Estimate {
            theta_w_pred: self.theta_w_pred,
            theta_w_dot_pred: self.theta_w_dot_pred,
            theta_w_ddot_pred: self.theta_w_ddot_pred,
            theta_w_dot: self.theta_w_dot,
            tau_pred: self.tau_pred,
            k_theta_r: self.k_theta_r,
            theta_0: self.theta_0,
            beta_m: self.beta_m,
            monitored_k_theta_r: self.monitored_k_theta_r,
            monitored_theta_0: self.monitored_theta_0,
            monitored_beta_m: self.monitored_beta_m,
            warm: self.warm == 1,
        }
    }
}

/// The controller's shaft command for cycle `stamp` (`winch/i/servo_cmd`).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[type_name("winch::ServoCmd.v2")]
#[repr(C)]
pub struct ServoCmd {
    /// Cycle k.
    pub stamp: u64,
    /// Stamp of the sensor sample consumed.
    pub sensor_stamp: u64,
    /// Stamp of the force command consumed.
    pub force_stamp: u64,
    /// Stamp of the estimate consumed (`NO_STAMP`: none, offline parameters).
    pub estimate_stamp: u64,
    /// Generation of that estimate.
    pub estimate_generation: u64,
    /// θ_c [rad].
    pub theta_c: f64,
    /// 1 if the controller held its last command instead of computing one.
    pub held: u8,
    /// 1 on the first command of a process that started afresh (a restart): a
    /// replay starts its controller afresh there, as the run did.
    pub cold: u8,
    /// Padding.
    pub _pad: [u8; 2],
    /// When the controller sent it, after cycle k's release [µs].
    pub sent_us: f32,
}

/// What the servo driver puts on the (fake) bus for a drive (`winch/i/bus_tx`).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[type_name("winch::DriveCmd.v2")]
#[repr(C)]
pub struct DriveCmd {
    /// Cycle k.
    pub stamp: u64,
    /// Target position after the driver's step and rate limits [rad].
    pub theta_target: f64,
    /// 1 if the driver limited the command.
    pub limited: u8,
    /// 1 if the controller's command of the cycle missed the bus (realtime): this is
    /// the driver's own target (the watchdog's).
    pub late: u8,
    /// Padding.
    pub _pad: [u8; 2],
    /// When the driver put it on the bus, after cycle k's release [µs].
    pub sent_us: f32,
}

/// A drive's feedback on the bus (`winch/i/bus_rx`), and the driver's report of it
/// (`winch/i/servo_state`).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[type_name("winch::DriveState.v1")]
#[repr(C)]
pub struct DriveState {
    /// Cycle k.
    pub stamp: u64,
    /// Actual position θs [rad].
    pub theta_actual: f64,
    /// Target the drive is tracking [rad].
    pub theta_target: f64,
}

/// The floating body's measured motion (`platform/motion`, from the motion-capture
/// system through sensor-acq; `platform/mocap` from fake-hardware).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[type_name("winch::Motion.v1")]
#[repr(C)]
pub struct MotionMsg {
    /// Cycle k.
    pub stamp: u64,
    /// Surge, sway [m] and yaw [rad].
    pub pose: [f64; 3],
    /// Surge, sway speed [m/s] and yaw rate [rad/s].
    pub vel: [f64; 3],
    /// 1 when the measurement is usable.
    pub valid: u8,
    /// Padding.
    pub _pad: [u8; 7],
}

impl MotionMsg {
    /// The physics form, when valid.
    pub fn motion(&self) -> Option<physics::Motion> {
        (self.valid == 1 && self.pose.iter().chain(&self.vel).all(|v| v.is_finite())).then(|| {
            physics::Motion {
                pose: physics::Pose {
                    x: self.pose[0],
                    y: self.pose[1],
                    psi: self.pose[2],
                },
                vel: self.vel,
            }
        })
    }
}

/// One classic CAN frame on a shared-memory bus (`bus/{name}`): the in-memory
/// bus between processes. Every port sees every frame; `sender` tells a port its own.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[type_name("winch::CanFrame.v2")]
#[repr(C)]
pub struct CanFrameMsg {
    /// The sending port (unique per process and port).
    pub sender: u64,
    /// When it was sent, CLOCK_MONOTONIC [ns]: a receiver puts the frames of several
    /// senders back into the bus's order (one subscriber does not see different
    /// publishers' samples in send order, a CAN bus does).
    pub sent_ns: u64,
    /// 11-bit COB-ID.
    pub id: u16,
    /// Data length 0..=8.
    pub len: u8,
    /// Padding.
    pub _pad: [u8; 5],
    /// Data bytes.
    pub data: [u8; 8],
}

/// The servo driver's bus report of a cycle (`winch/i/bus_load`).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[type_name("winch::BusLoad.v1")]
#[repr(C)]
pub struct BusLoadMsg {
    /// Cycle k.
    pub stamp: u64,
    /// Frames seen on the bus in the cycle.
    pub frames: u32,
    /// Bits they took (with stuffing).
    pub bits: u32,
    /// Fraction of the bus capacity in the cycle.
    pub load: f64,
    /// CiA 402 state of the drive (statusword).
    pub statusword: u16,
    /// Last EMCY error code (0: none).
    pub emcy: u16,
    /// 1 while the drive is in operation enabled.
    pub enabled: u8,
    /// Padding.
    pub _pad: [u8; 3],
}

/// The simulator's truth for a winch at a cycle (`winch/i/truth`, fake hardware only).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[type_name("winch::Truth.v2")]
#[repr(C)]
pub struct TruthMsg {
    /// Cycle k.
    pub stamp: u64,
    /// True cable force [N].
    pub f: f64,
    /// True drum angle [rad].
    pub theta_w: f64,
    /// True shaft angle [rad].
    pub theta_s: f64,
    /// Shaft command at the servo input [rad].
    pub theta_c_applied: f64,
    /// Realtime: how late the cycle was released against the wall-clock schedule
    /// [µs]; 0 in lockstep (wall-clock facts stay out of a lockstep log).
    pub release_lateness_us: f64,
    /// 1 if the master found no command for this cycle in time (lockstep deadline or
    /// realtime miss), or the drive's command was the driver's own because the
    /// controller's missed the bus.
    pub missed: u8,
    /// Padding.
    pub _pad: [u8; 3],
    /// Realtime: when the drive's command of the cycle was put on the bus, after the
    /// cycle's release [µs] (0 with none, and in lockstep).
    pub bus_us: f32,
    /// Realtime: when the bus slot of the cycle was due, after its release [µs]
    /// (`realtime.bus_phase` of the cycle; 0 in lockstep).
    pub slot_us: f32,
    /// Padding.
    pub _pad2: [u8; 4],
}

/// In a replay, which inputs a process consumes for cycle `stamp` (`winch/i/plan/...`):
/// the stamps its recorded output names.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[type_name("winch::Plan.v3")]
#[repr(C)]
pub struct Plan {
    /// Cycle k of the output.
    pub stamp: u64,
    /// Sensor sample to consume.
    pub sensor_stamp: u64,
    /// Force command to consume.
    pub force_stamp: u64,
    /// Estimate to consume (controller; `NO_STAMP`: none).
    pub estimate_stamp: u64,
    /// Estimator: the generation the recorded output carries (a hot swap raised it
    /// during the run); 0: the process's own.
    pub generation: u64,
    /// 1: the recorded output is the first of a process that started afresh (its
    /// `cold`): the replayed process starts afresh before this cycle.
    pub cold: u8,
    /// Padding.
    pub _pad: [u8; 7],
}

/// The hot-swap handshake of a winch's estimators (`winch/i/estimator_swap`).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[type_name("winch::Swap.v1")]
#[repr(C)]
pub struct SwapMsg {
    /// Cycle: of the state handed over (`STATE_READY`), or the first the new
    /// generation publishes in step with the inputs (`CAUGHT_UP`).
    pub stamp: u64,
    /// The generation handing over.
    pub from_generation: u64,
    /// The generation taking over.
    pub to_generation: u64,
    /// [`SwapMsg::REQUEST`], [`SwapMsg::STATE_READY`], [`SwapMsg::CAUGHT_UP`] or
    /// [`SwapMsg::ABORT`].
    pub kind: u8,
    /// Padding.
    pub _pad: [u8; 7],
}

impl SwapMsg {
    /// The new generation asks for the state.
    pub const REQUEST: u8 = 1;
    /// The old generation wrote its state after cycle `stamp`.
    pub const STATE_READY: u8 = 2;
    /// The new generation has worked through its backlog: it publishes cycle
    /// `stamp` on as the inputs come, and the old one stops publishing there.
    pub const CAUGHT_UP: u8 = 3;
    /// The supervisor called the swap from `from_generation` to `to_generation` off
    /// (the new one exited, hung or did not catch up): `from_generation` serves on.
    pub const ABORT: u8 = 4;

    /// A message of `kind` about cycle `stamp`, from generation `from` to `to`.
    pub fn new(kind: u8, stamp: u64, from: u64, to: u64) -> Self {
        SwapMsg {
            stamp,
            from_generation: from,
            to_generation: to,
            kind,
            _pad: [0; 7],
        }
    }
}

/// The logger's progress (`log/ack`): every cycle up to `stamp` is written.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[type_name("winch::LogAck.v1")]
#[repr(C)]
pub struct LogAck {
    /// Last cycle written.
    pub stamp: u64,
}

/// The logger's count of the samples of a topic it could not take (its queue
/// overflowed between two of its reads): a log with one is incomplete, and the run
/// that wrote it failed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DroppedMsg {
    /// The cycle up to which the logger had written when it found the gap.
    pub stamp: u64,
    /// The entry's topic order ([`LogEntry::order_key`]'s second field).
    pub topic: u8,
    /// Its winch (0 for deployment-wide topics).
    pub winch: u8,
    /// Samples lost, at least.
    pub count: u64,
}

/// A process's sign of life (`health/heartbeat`).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[type_name("winch::Heartbeat.v2")]
#[repr(C)]
pub struct Heartbeat {
    /// OS process id.
    pub pid: u32,
    /// Which service (see [`ServiceKind`]).
    pub kind: u8,
    /// Winch index, or 255 for a deployment-wide service.
    pub winch: u8,
    /// Padding.
    pub _pad: [u8; 2],
    /// Last cycle handled ([`NO_STAMP`] before the first: the process is ready).
    pub cycle: u64,
    /// The service's own count of cycles it could not handle normally so far
    /// (missed, held or limited, as the service defines it).
    pub late: u64,
    /// Realtime: p99 of this process's cycle lateness (its output for cycle k after
    /// cycle k's release) over its recent cycles [µs]; 0 in lockstep.
    pub lateness_p99_us: f32,
    /// Realtime: the largest of those [µs].
    pub lateness_max_us: f32,
    /// Controllers: RMS of f_c − f over their recent cycles [N]; otherwise 0.
    pub force_error_rms: f32,
    /// Padding.
    pub _pad2: [u8; 4],
}

/// The services of a deployment.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[repr(u8)]
pub enum ServiceKind {
    /// The simulated world and drives.
    FakeHardware = 0,
    /// Sensor acquisition.
    SensorAcq = 1,
    /// Prediction and estimation, one per winch.
    Estimator = 2,
    /// Force controller, one per winch.
    WinchController = 3,
    /// Servo bus driver.
    ServoDriver = 4,
    /// Run log.
    Logger = 5,
    /// Target forces.
    OuterLoop = 6,
    /// Process supervisor.
    Supervisor = 7,
}

impl ServiceKind {
    /// Every service, in start order.
    pub const ALL: [ServiceKind; 8] = [
        ServiceKind::Supervisor,
        ServiceKind::Logger,
        ServiceKind::FakeHardware,
        ServiceKind::SensorAcq,
        ServiceKind::OuterLoop,
        ServiceKind::Estimator,
        ServiceKind::WinchController,
        ServiceKind::ServoDriver,
    ];

    /// The binary's name.
    pub fn binary(self) -> &'static str {
        match self {
            ServiceKind::FakeHardware => "fake-hardware",
            ServiceKind::SensorAcq => "sensor-acq",
            ServiceKind::Estimator => "estimator",
            ServiceKind::WinchController => "winch-controller",
            ServiceKind::ServoDriver => "servo-driver",
            ServiceKind::Logger => "logger",
            ServiceKind::OuterLoop => "outer-loop",
            ServiceKind::Supervisor => "supervisor",
        }
    }

    /// Whether there is one per winch.
    pub fn per_winch(self) -> bool {
        matches!(
            self,
            ServiceKind::Estimator | ServiceKind::WinchController | ServiceKind::ServoDriver
        )
    }

    /// From the heartbeat's byte.
    pub fn from_u8(b: u8) -> Option<Self> {
        ServiceKind::ALL.into_iter().find(|k| *k as u8 == b)
    }
}

/// Service names. Every deployment has its own iceoryx2 prefix and root path, so
/// the names need not carry the deployment.
pub mod topic {
    /// The master's clock.
    pub const TICK: &str = "clock/tick";
    /// Logger progress.
    pub const LOG_ACK: &str = "log/ack";
    /// Heartbeats.
    pub const HEARTBEAT: &str = "health/heartbeat";

    /// `winch/{i}/{leaf}`.
    pub fn winch(i: usize, leaf: &str) -> String {
        format!("winch/{i}/{leaf}")
    }

    /// Leaf names of the per-winch topics.
    pub const DAQ: &str = "daq";
    /// Sensor sample.
    pub const SENSOR: &str = "sensor";
    /// Target force.
    pub const FORCE_CMD: &str = "force_cmd";
    /// Estimate.
    pub const ESTIMATE: &str = "estimate";
    /// Shaft command.
    pub const SERVO_CMD: &str = "servo_cmd";
    /// Driver → drive.
    pub const BUS_TX: &str = "bus_tx";
    /// Drive → driver.
    pub const BUS_RX: &str = "bus_rx";
    /// Driver's report.
    pub const SERVO_STATE: &str = "servo_state";
    /// Simulator truth.
    pub const TRUTH: &str = "truth";
    /// The servo driver's bus report.
    pub const BUS_LOAD: &str = "bus_load";
    /// The estimators' hot-swap handshake.
    pub const ESTIMATOR_SWAP: &str = "estimator_swap";
    /// The body's motion from sensor-acq.
    pub const MOTION: &str = "platform/motion";
    /// The motion-capture reading from fake-hardware.
    pub const MOCAP: &str = "platform/mocap";

    /// `bus/{name}`: an in-memory CAN bus between processes.
    pub fn can_bus(name: &str) -> String {
        format!("bus/{name}")
    }
    /// Replay plan of the estimator.
    pub const PLAN_ESTIMATOR: &str = "plan/estimator";
    /// Replay plan of the controller.
    pub const PLAN_CONTROLLER: &str = "plan/controller";
}

/// One record of the run log: every message of a cycle, tagged with its topic.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum LogEntry {
    /// A clock tick.
    Tick(Tick),
    /// A sensor sample of winch `.0`.
    Sensor(u8, Sensor),
    /// A force command.
    ForceCmd(u8, ForceCmd),
    /// An estimate.
    Estimate(u8, EstimateMsg),
    /// A servo command.
    ServoCmd(u8, ServoCmd),
    /// The driver's report.
    ServoState(u8, DriveState),
    /// Simulator truth.
    Truth(u8, TruthMsg),
    /// The floating body's measured motion (the lab).
    Motion(MotionMsg),
    /// Samples the logger could not take.
    Dropped(DroppedMsg),
}

impl LogEntry {
    /// The cycle stamp of the entry.
    pub fn stamp(&self) -> u64 {
        match self {
            LogEntry::Tick(m) => m.stamp,
            LogEntry::Sensor(_, m) => m.stamp,
            LogEntry::ForceCmd(_, m) => m.stamp,
            LogEntry::Estimate(_, m) => m.stamp,
            LogEntry::ServoCmd(_, m) => m.stamp,
            LogEntry::ServoState(_, m) => m.stamp,
            LogEntry::Truth(_, m) => m.stamp,
            LogEntry::Motion(m) => m.stamp,
            LogEntry::Dropped(m) => m.stamp,
        }
    }

    /// A total order within a cycle (topic, then winch), so that a lockstep log does
    /// not depend on arrival order.
    pub fn order_key(&self) -> (u64, u8, u8) {
        let (topic, winch) = match self {
            LogEntry::Tick(_) => (0, 0),
            LogEntry::Sensor(i, _) => (1, *i),
            LogEntry::ForceCmd(i, _) => (2, *i),
            LogEntry::Estimate(i, _) => (3, *i),
            LogEntry::ServoCmd(i, _) => (4, *i),
            LogEntry::ServoState(i, _) => (5, *i),
            LogEntry::Truth(i, _) => (6, *i),
            LogEntry::Motion(_) => (7, 0),
            LogEntry::Dropped(m) => (8, m.topic.saturating_mul(16).saturating_add(m.winch)),
        };
        (self.stamp(), topic, winch)
    }

    /// The topic's name for reports.
    pub fn topic(&self) -> &'static str {
        match self {
            LogEntry::Tick(_) => topic::TICK,
            LogEntry::Sensor(..) => topic::SENSOR,
            LogEntry::ForceCmd(..) => topic::FORCE_CMD,
            LogEntry::Estimate(..) => topic::ESTIMATE,
            LogEntry::ServoCmd(..) => topic::SERVO_CMD,
            LogEntry::ServoState(..) => topic::SERVO_STATE,
            LogEntry::Truth(..) => topic::TRUTH,
            LogEntry::Motion(_) => topic::MOTION,
            LogEntry::Dropped(_) => "log/dropped",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use iceoryx2::prelude::ZeroCopySend;

    #[test]
    fn type_names_are_fixed_and_versioned() {
        // processes built separately must agree on these
        unsafe {
            assert_eq!(Sensor::type_name(), "winch::Sensor.v2");
            assert_eq!(EstimateMsg::type_name(), "winch::Estimate.v2");
            assert_eq!(ServoCmd::type_name(), "winch::ServoCmd.v2");
        }
    }

    #[test]
    fn estimate_round_trips_through_the_wire_form() {
        let e = control::Estimate {
            theta_w_pred: 1.0,
            theta_w_dot_pred: 2.0,
            theta_w_ddot_pred: 3.0,
            theta_w_dot: 4.0,
            tau_pred: 0.015,
            k_theta_r: 8.2,
            theta_0: 0.3,
            beta_m: [0.1, 0.2, 0.3, 0.4],
            monitored_k_theta_r: 8.1,
            monitored_theta_0: 0.31,
            monitored_beta_m: [0.5, 0.6, 0.7, 0.8],
            warm: true,
        };
        let m = EstimateMsg::new(7, 7, 6, 1, &e);
        assert_eq!(m.estimate(), e);
    }

    #[test]
    fn field_differences_are_named_bit_for_bit() {
        let a = ServoCmd {
            theta_c: 1.0,
            ..ServoCmd::default()
        };
        assert!(a.first_difference(&a).is_none());
        let b = ServoCmd {
            theta_c: 1.0 + f64::EPSILON,
            ..a
        };
        assert_eq!(a.first_difference(&b).unwrap().0, "theta_c");
        let n = ServoCmd {
            theta_c: f64::NAN,
            ..a
        };
        assert!(
            n.first_difference(&n).is_none(),
            "NaN equals itself bit for bit"
        );
    }

    #[test]
    fn entries_order_by_stamp_then_topic_then_winch() {
        let a = LogEntry::Sensor(
            1,
            Sensor {
                stamp: 3,
                ..Sensor::default()
            },
        );
        let b = LogEntry::Sensor(
            0,
            Sensor {
                stamp: 3,
                ..Sensor::default()
            },
        );
        let c = LogEntry::Tick(Tick {
            stamp: 4,
            ..Tick::default()
        });
        let mut v = vec![c, a, b];
        v.sort_by_key(|e| e.order_key());
        assert_eq!(v, vec![b, a, c]);
    }
}

/// A message of a cycle.
pub trait Stamped {
    /// Its cycle.
    fn stamp(&self) -> u64;
}

macro_rules! stamped {
    ($($t:ty),*) => {$(impl Stamped for $t { fn stamp(&self) -> u64 { self.stamp } })*};
}
stamped!(
    Tick,
    MotionMsg,
    BusLoadMsg,
    Daq,
    Sensor,
    ForceCmd,
    EstimateMsg,
    ServoCmd,
    DriveCmd,
    DriveState,
    TruthMsg,
    LogAck,
    Plan
);

/// The first field in which two messages differ (f64 compared bit for bit).
pub trait FieldDiff {
    /// `None` when identical.
    fn first_difference(&self, other: &Self) -> Option<(&'static str, String, String)>;
}

macro_rules! field_diff {
    ($t:ty { $($f:ident),* }) => {
        impl FieldDiff for $t {
            fn first_difference(&self, o: &Self) -> Option<(&'static str, String, String)> {
                $(
                    if !same(&self.$f, &o.$f) {
                        return Some((stringify!($f), format!("{:?}", self.$f), format!("{:?}", o.$f)));
                    }
                )*
                None
            }
        }
    };
}

/// Bit-for-bit equality of message fields.
trait Same {
    fn same_as(&self, o: &Self) -> bool;
}
impl Same for f64 {
    fn same_as(&self, o: &Self) -> bool {
        self.to_bits() == o.to_bits()
    }
}
impl Same for u64 {
    fn same_as(&self, o: &Self) -> bool {
        self == o
    }
}
impl Same for u8 {
    fn same_as(&self, o: &Self) -> bool {
        self == o
    }
}
impl Same for [f64; 4] {
    fn same_as(&self, o: &Self) -> bool {
        self.iter().zip(o).all(|(a, b)| a.to_bits() == b.to_bits())
    }
}
fn same<T: Same>(a: &T, b: &T) -> bool {
    a.same_as(b)
}

field_diff!(EstimateMsg {
    stamp,
    sensor_stamp,
    force_stamp,
    generation,
    theta_w_pred,
    theta_w_dot_pred,
    theta_w_ddot_pred,
    theta_w_dot,
    tau_pred,
    k_theta_r,
    theta_0,
    beta_m,
    monitored_k_theta_r,
    monitored_theta_0,
    monitored_beta_m,
    warm,
    cold
});
field_diff!(ServoCmd {
    stamp,
    sensor_stamp,
    force_stamp,
    estimate_stamp,
    estimate_generation,
    theta_c,
    held,
    cold
});
