//! The master side of one position drive: bring-up (NMT, SDO configuration, the
//! CiA 402 enable sequence) and the cyclic RPDO, without owning time: the caller
//! passes the cycle number to every call.
//!
//! # Per cycle `k` (one bus, several axes)
//!
//! ```text
//! while let Some(f) = bus.recv()? { meter.record(&f); for a in &mut axes { a.on_frame(&f, k) } }
//! for (a, target) in axes.iter_mut().zip(targets) {        // RPDOs (or bring-up frames)
//!     if let Some(f) = a.poll(k, target) { bus.send(&f)?; meter.record(&f); }
//! }
//! bus.send(&sync_frame(None))?;                               // then SYNC: drives latch
//! if let Some(f) = master_heartbeat.poll(k, NmtState::Operational) { bus.send(&f)?; }
//! let load = meter.take();                                    // this cycle's bus load
//! ```
//!
//! The drives answer the SYNC with their TPDOs, which the next cycle's `recv`
//! delivers: the actual position read in cycle `k` is the one latched at the SYNC
//! of cycle `k − 1`.
//!
//! # Bring-up ([`Axis::start`])
//!
//! 1. NMT reset communication to the node; wait for its boot-up message.
//! 2. SDO expedited downloads, one per cycle, each response checked: 0x6060 = 8
//!    (then 0x6061 read back until it says 8), 0x1006 = cycle period (µs), 0x1017
//!    = the drive's heartbeat period, 0x1016:01 = the master's heartbeat (if
//!    configured), then (if [`AxisConfig::configure_pdos`]) RPDO1 and TPDO1
//!    invalidated, mapped as [`crate::pdo`] describes, transmission type 1, and
//!    valid again. An abort fails the bring-up naming object and abort code.
//! 3. NMT start; from the first TPDO on, one RPDO per cycle whose controlword walks
//!    the state machine ([`crate::cia402::controlword_toward_enabled`]): fault
//!    reset (at most [`AxisConfig::max_fault_resets`] edges) if the drive is in
//!    Fault, then Shutdown, SwitchOn, EnableOperation. Until the drive reports
//!    OperationEnabled, and in the first RPDO after, the target is the drive's own
//!    position actual value, so the shaft cannot jump when the power stage comes on.
//!
//! A drive that leaves OperationEnabled afterwards (a fault, a quick stop) is not
//! re-enabled on its own: the axis becomes [`Phase::Disabled`] and sends
//! controlword 0 with the actual position until the caller calls
//! [`Axis::enable`] (or [`Axis::start`]).

use crate::cia402::{controlword_toward_enabled, decode_statusword, Command, State};
use crate::emcy::Emcy;
use crate::frame::{CanFrame, Cob, NodeId};
use crate::nmt::{decode_heartbeat, ms_to_cycles, nmt_frame, NmtCommand, NmtState};
use crate::od;
use crate::pdo::{self, Rpdo1, Tpdo1};
use crate::sdo::{AbortCode, SdoRequest, SdoResponse};
use crate::units::{unwrap, wrap, PositionScale};
use thiserror::Error;

pub use crate::nmt::sync_frame;

/// The master's own heartbeat, which a drive consumes (0x1016:01).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MasterHeartbeat {
    /// The node id the master's heartbeat uses (not a drive's).
    pub node: NodeId,
    /// The drive's consumer time (ms): its heartbeat-error fault fires when the
    /// master's heartbeat is older (a few of the master's periods).
    pub consumer_ms: u16,
}

/// Parameters of one axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisConfig {
    /// The drive's node id.
    pub node: NodeId,
    /// Radians to counts.
    pub scale: PositionScale,
    /// Control cycle (µs) (written to 0x1006; turns the times below into cycles).
    pub cycle_us: u32,
    /// The drive's heartbeat period (ms) (0x1017; 0: none).
    pub drive_heartbeat_ms: u16,
    /// The drive's heartbeat older than this (ms) is a [`AxisError::HeartbeatTimeout`]
    /// (0: not monitored).
    pub heartbeat_timeout_ms: u32,
    /// The master's heartbeat for the drive to monitor (`None`: not configured).
    pub master_heartbeat: Option<MasterHeartbeat>,
    /// Write the PDO mapping (off for a drive whose default mapping is already
    /// the one of [`crate::pdo`]).
    pub configure_pdos: bool,
    /// Time for the boot-up message after the NMT reset (ms).
    pub boot_timeout_ms: u32,
    /// Time for one SDO response (and for 0x6061 to show mode 8) (ms).
    pub sdo_timeout_ms: u32,
    /// Time from NMT start (or [`Axis::enable`]) to OperationEnabled (ms).
    pub enable_timeout_ms: u32,
    /// Fault reset edges sent before giving up on a drive that stays in Fault.
    pub max_fault_resets: u32,
}

impl AxisConfig {
    /// Defaults: drive heartbeat 100 ms, timeout 350 ms, no master heartbeat, PDO
    /// mapping written, boot 1 s, SDO 100 ms, enable 1 s, 3 fault resets.
    pub fn new(node: NodeId, scale: PositionScale, cycle_us: u32) -> Self {
        Self {
            node,
            scale,
            cycle_us,
            drive_heartbeat_ms: 100,
            heartbeat_timeout_ms: 350,
            master_heartbeat: None,
            configure_pdos: true,
            boot_timeout_ms: 1000,
            sdo_timeout_ms: 100,
            enable_timeout_ms: 1000,
            max_fault_resets: 3,
        }
    }
}

/// Why an axis is not running; one line naming the node (and object, code).
#[derive(Clone, Copy, Debug, PartialEq, Error)]
pub enum AxisError {
    /// No boot-up message after the NMT reset.
    #[error("drive node {node}: no boot-up message within {ms} ms of NMT reset communication")]
    BootTimeout {
        /// Node.
        node: NodeId,
        /// Timeout (ms).
        ms: u32,
    },
    /// The drive refused an SDO transfer.
    #[error("drive node {node}: SDO abort on 0x{index:04X}:{sub:02X}: {code}")]
    SdoAbort {
        /// Node.
        node: NodeId,
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
        /// The drive's abort code.
        code: AbortCode,
    },
    /// No SDO response in time.
    #[error("drive node {node}: no SDO response for 0x{index:04X}:{sub:02X} within {ms} ms")]
    SdoTimeout {
        /// Node.
        node: NodeId,
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
        /// Timeout (ms).
        ms: u32,
    },
    /// An object read back a value other than the one required.
    #[error("drive node {node}: 0x{index:04X}:{sub:02X} reads {got}, expected {expected}")]
    Mismatch {
        /// Node.
        node: NodeId,
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
        /// Required value.
        expected: u32,
        /// Value read.
        got: u32,
    },
    /// Not OperationEnabled in time.
    #[error("drive node {node}: not enabled within {ms} ms (state {state:?})")]
    EnableTimeout {
        /// Node.
        node: NodeId,
        /// Timeout (ms).
        ms: u32,
        /// Last state seen.
        state: Option<State>,
    },
    /// Still in Fault after the allowed fault resets.
    #[error(
        "drive node {node}: still in Fault after {resets} fault resets (last EMCY {code:#06X})"
    )]
    FaultPersists {
        /// Node.
        node: NodeId,
        /// Resets sent.
        resets: u32,
        /// Last EMCY error code (0: none seen).
        code: u16,
    },
    /// The drive's heartbeat stopped.
    #[error(
        "drive node {node}: heartbeat missing for {age_cycles} cycles (timeout {timeout_cycles})"
    )]
    HeartbeatTimeout {
        /// Node.
        node: NodeId,
        /// Cycles since the last heartbeat.
        age_cycles: u64,
        /// Allowed cycles.
        timeout_cycles: u64,
    },
    /// A boot-up message after configuration: the drive restarted.
    #[error("drive node {node}: rebooted (boot-up message) while running")]
    DriveRebooted {
        /// Node.
        node: NodeId,
    },
}

/// Where an axis is in its life.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Phase {
    /// Not started.
    Idle,
    /// NMT reset sent, waiting for boot-up.
    Booting,
    /// SDO configuration, step `n`.
    Configuring(usize),
    /// NMT started, walking the state machine to OperationEnabled.
    Enabling,
    /// OperationEnabled: RPDOs carry the caller's targets.
    Enabled,
    /// Was enabled, the drive left OperationEnabled; waiting for [`Axis::enable`].
    Disabled,
    /// Bring-up failed or the drive was lost; [`Axis::start`] retries.
    Failed(AxisError),
}

/// One SDO configuration step.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Step {
    /// Download `value` (`size` bytes).
    Write {
        index: u16,
        sub: u8,
        value: u32,
        size: u8,
    },
    /// Upload and require `value`, retrying until the SDO timeout.
    Expect { index: u16, sub: u8, value: u32 },
}

impl Step {
    fn object(&self) -> (u16, u8) {
        match *self {
            Step::Write { index, sub, .. } | Step::Expect { index, sub, .. } => (index, sub),
        }
    }
}

/// The master's view of one CiA 402 drive in cyclic synchronous position mode.
#[derive(Clone, Debug)]
pub struct Axis {
    cfg: AxisConfig,
    steps: Vec<Step>,
    phase: Phase,
    since: u64,
    sdo_sent: bool,
    step_started: u64,
    statusword: Option<u16>,
    actual: Option<i64>,
    last_tpdo: Option<u64>,
    last_cw: u16,
    target: Option<i64>,
    first_enabled: bool,
    fault_resets: u32,
    nmt: Option<NmtState>,
    last_heartbeat: Option<u64>,
    last_emcy: Option<Emcy>,
    emcy_count: u64,
    ignored: u64,
    rejected_targets: u64,
}

impl Axis {
    /// An idle axis; [`Axis::start`] begins the bring-up.
    pub fn new(cfg: AxisConfig) -> Self {
        let w = |index, sub, value, size| Step::Write {
            index,
            sub,
            value,
            size,
        };
        let mut steps = vec![
            w(od::MODES_OF_OPERATION, 0, od::MODE_CSP as u32, 1),
            Step::Expect {
                index: od::MODES_OF_OPERATION_DISPLAY,
                sub: 0,
                value: od::MODE_CSP as u32,
            },
            w(od::COMMUNICATION_CYCLE_PERIOD, 0, cfg.cycle_us, 4),
            w(
                od::PRODUCER_HEARTBEAT_TIME,
                0,
                u32::from(cfg.drive_heartbeat_ms),
                2,
            ),
        ];
        if let Some(m) = cfg.master_heartbeat {
            let value = u32::from(m.node.get()) << 16 | u32::from(m.consumer_ms);
            steps.push(w(od::CONSUMER_HEARTBEAT_TIME, 1, value, 4));
        }
        if cfg.configure_pdos {
            let pdos = [
                (
                    od::RPDO1_COMMUNICATION,
                    od::RPDO1_MAPPING,
                    cfg.node.rpdo1(),
                    pdo::RPDO1_MAPPING,
                ),
                (
                    od::TPDO1_COMMUNICATION,
                    od::TPDO1_MAPPING,
                    cfg.node.tpdo1(),
                    pdo::TPDO1_MAPPING,
                ),
            ];
            for (comm, map, cob, entries) in pdos {
                let cob = u32::from(cob);
                steps.push(w(comm, 1, cob | pdo::COB_INVALID, 4));
                steps.push(w(map, 0, 0, 1));
                steps.push(w(map, 1, entries[0], 4));
                steps.push(w(map, 2, entries[1], 4));
                steps.push(w(map, 0, 2, 1));
                steps.push(w(comm, 2, u32::from(pdo::TRANSMISSION_SYNC), 1));
                steps.push(w(comm, 1, cob, 4));
            }
        }
        Self {
            cfg,
            steps,
            phase: Phase::Idle,
            since: 0,
            sdo_sent: false,
            step_started: 0,
            statusword: None,
            actual: None,
            last_tpdo: None,
            // As if a fault reset was just sent: a drive in Fault first gets 0,
            // then the rising edge, whatever it last received.
            last_cw: Command::FaultReset.controlword(),
            target: None,
            first_enabled: false,
            fault_resets: 0,
            nmt: None,
            last_heartbeat: None,
            last_emcy: None,
            emcy_count: 0,
            ignored: 0,
            rejected_targets: 0,
        }
    }

    /// Begins (or restarts) the bring-up at cycle `cycle`; the frames come from
    /// [`Axis::poll`].
    pub fn start(&mut self, cycle: u64) {
        self.phase = Phase::Booting;
        self.since = cycle;
        self.sdo_sent = false;
        self.target = None;
        self.last_heartbeat = None;
        self.nmt = None;
    }

    /// Walks a configured drive (NMT Operational) to OperationEnabled again, with
    /// fault resets: after [`Phase::Disabled`].
    pub fn enable(&mut self, cycle: u64) {
        if matches!(self.phase, Phase::Disabled | Phase::Enabled) {
            self.phase = Phase::Enabling;
            self.since = cycle;
            self.fault_resets = 0;
        }
    }

    /// Handles one received frame (frames for other nodes are ignored).
    pub fn on_frame(&mut self, f: &CanFrame, cycle: u64) {
        let node = self.cfg.node;
        match f.cob() {
            Cob::Tpdo1(n) if n == node => match Tpdo1::decode(f.payload()) {
                Some(t) => self.on_tpdo(t, cycle),
                None => self.ignored += 1,
            },
            Cob::Heartbeat(n) if n == node => match decode_heartbeat(f.payload()) {
                Some(s) => self.on_heartbeat(s, cycle),
                None => self.ignored += 1,
            },
            Cob::Emcy(n) if n == node => match Emcy::decode(f.payload()) {
                Some(e) => {
                    self.last_emcy = Some(e);
                    self.emcy_count += 1;
                }
                None => self.ignored += 1,
            },
            Cob::SdoTx(n) if n == node => match SdoResponse::decode(f.payload()) {
                Ok(r) => self.on_sdo(r, cycle),
                Err(_) => self.ignored += 1,
            },
            _ => {}
        }
    }

    /// The frame this axis sends in cycle `cycle`, if any: a bring-up frame (NMT,
    /// SDO), or the RPDO. `target_rad` is used once the axis is [`Phase::Enabled`]
    /// (except in the first enabled cycle, which repeats the actual position); a
    /// non-finite or unrepresentable target repeats the last one (counted in
    /// [`Axis::rejected_targets`]).
    pub fn poll(&mut self, cycle: u64, target_rad: f64) -> Option<CanFrame> {
        let node = self.cfg.node;
        let ms = |t| ms_to_cycles(t, self.cfg.cycle_us);
        if self.monitors_heartbeat() {
            if let Some(age) = self.heartbeat_age(cycle) {
                let timeout = ms(self.cfg.heartbeat_timeout_ms);
                if age > timeout {
                    let e = AxisError::HeartbeatTimeout {
                        node,
                        age_cycles: age,
                        timeout_cycles: timeout,
                    };
                    self.phase = Phase::Failed(e);
                }
            }
        }
        match self.phase {
            Phase::Idle | Phase::Failed(_) => None,
            Phase::Booting if !self.sdo_sent => {
                self.sdo_sent = true; // the reset is out
                Some(nmt_frame(NmtCommand::ResetCommunication, Some(node)))
            }
            Phase::Booting => {
                if cycle.saturating_sub(self.since) > ms(self.cfg.boot_timeout_ms) {
                    let ms = self.cfg.boot_timeout_ms;
                    self.phase = Phase::Failed(AxisError::BootTimeout { node, ms });
                }
                None
            }
            Phase::Configuring(i) => self.configure(i, cycle),
            Phase::Enabling => {
                if cycle.saturating_sub(self.since) > ms(self.cfg.enable_timeout_ms) {
                    let state = self.drive_state();
                    let ms = self.cfg.enable_timeout_ms;
                    self.phase = Phase::Failed(AxisError::EnableTimeout { node, ms, state });
                    return None;
                }
                let (sw, actual) = (self.statusword?, self.actual?);
                let state = decode_statusword(sw);
                let cw = controlword_toward_enabled(state, self.last_cw);
                if cw == Command::FaultReset.controlword() {
                    if self.fault_resets >= self.cfg.max_fault_resets {
                        let resets = self.fault_resets;
                        let code = self.last_emcy.map_or(0, |e| e.code);
                        self.phase = Phase::Failed(AxisError::FaultPersists { node, resets, code });
                        return None;
                    }
                    self.fault_resets += 1;
                }
                self.target = Some(actual);
                Some(self.rpdo(cw, actual))
            }
            Phase::Enabled => {
                let last = self.target.or(self.actual).unwrap_or(0);
                let t = if self.first_enabled {
                    self.first_enabled = false;
                    self.actual.unwrap_or(last)
                } else {
                    match self.cfg.scale.to_counts(target_rad) {
                        Some(c) => c,
                        None => {
                            self.rejected_targets += 1;
                            last
                        }
                    }
                };
                self.target = Some(t);
                Some(self.rpdo(Command::EnableOperation.controlword(), t))
            }
            Phase::Disabled => {
                let actual = self.actual?;
                self.target = Some(actual);
                Some(self.rpdo(Command::DisableVoltage.controlword(), actual))
            }
        }
    }

    fn rpdo(&mut self, controlword: u16, target: i64) -> CanFrame {
        self.last_cw = controlword;
        let r = Rpdo1 {
            controlword,
            target: wrap(target),
        };
        r.encode(self.cfg.node)
    }

    fn configure(&mut self, i: usize, cycle: u64) -> Option<CanFrame> {
        let node = self.cfg.node;
        let Some(&step) = self.steps.get(i) else {
            self.phase = Phase::Enabling;
            self.since = cycle;
            self.fault_resets = 0;
            self.statusword = None; // wait for a TPDO from the started node
            self.last_heartbeat = Some(cycle); // a full timeout for the first heartbeat
            return Some(nmt_frame(NmtCommand::Start, Some(node)));
        };
        let (index, sub) = step.object();
        if cycle.saturating_sub(self.step_started) > self.sdo_timeout_cycles() {
            let ms = self.cfg.sdo_timeout_ms;
            self.phase = Phase::Failed(AxisError::SdoTimeout {
                node,
                index,
                sub,
                ms,
            });
            return None;
        }
        if self.sdo_sent {
            return None;
        }
        self.sdo_sent = true;
        let req = match step {
            Step::Write {
                index,
                sub,
                value,
                size,
            } => SdoRequest::Download {
                index,
                sub,
                value,
                size,
            },
            Step::Expect { index, sub, .. } => SdoRequest::Upload { index, sub },
        };
        Some(req.encode(node))
    }

    fn on_sdo(&mut self, r: SdoResponse, cycle: u64) {
        let Phase::Configuring(i) = self.phase else {
            self.ignored += 1;
            return;
        };
        let Some(&step) = self.steps.get(i) else {
            return;
        };
        let node = self.cfg.node;
        let (index, sub) = step.object();
        if !self.sdo_sent || r.object() != (index, sub) {
            self.ignored += 1; // a stale answer, not to our request
            return;
        }
        self.sdo_sent = false;
        let next = |a: &mut Self| {
            a.phase = Phase::Configuring(i + 1);
            a.step_started = cycle;
        };
        match (step, r) {
            (_, SdoResponse::Abort { code, .. }) => {
                self.phase = Phase::Failed(AxisError::SdoAbort {
                    node,
                    index,
                    sub,
                    code,
                });
            }
            (Step::Write { .. }, SdoResponse::Downloaded { .. }) => next(self),
            (Step::Expect { value, .. }, SdoResponse::Uploaded { value: got, .. }) => {
                if got == value {
                    next(self);
                } else if cycle.saturating_sub(self.step_started) >= self.sdo_timeout_cycles() {
                    let expected = value;
                    self.phase = Phase::Failed(AxisError::Mismatch {
                        node,
                        index,
                        sub,
                        expected,
                        got,
                    });
                } // else: asked again next cycle
            }
            _ => self.ignored += 1, // wrong kind of answer: the timeout decides
        }
    }

    fn on_tpdo(&mut self, t: Tpdo1, cycle: u64) {
        self.actual = Some(unwrap(self.actual, t.position));
        self.statusword = Some(t.statusword);
        self.last_tpdo = Some(cycle);
        let enabled = decode_statusword(t.statusword) == State::OperationEnabled;
        match self.phase {
            Phase::Enabling if enabled => {
                self.phase = Phase::Enabled;
                self.first_enabled = true;
            }
            Phase::Enabled if !enabled => self.phase = Phase::Disabled,
            _ => {}
        }
    }

    fn on_heartbeat(&mut self, s: NmtState, cycle: u64) {
        self.last_heartbeat = Some(cycle);
        self.nmt = Some(s);
        if s != NmtState::Initialising {
            return;
        }
        let node = self.cfg.node;
        match self.phase {
            // The answer to our reset (a boot-up before it is not one), or the
            // drive lost its configuration mid-way: configure (again).
            Phase::Booting if self.sdo_sent => {
                self.phase = Phase::Configuring(0);
                self.sdo_sent = false;
                self.step_started = cycle;
            }
            Phase::Configuring(_) => {
                self.phase = Phase::Configuring(0);
                self.sdo_sent = false;
                self.step_started = cycle;
            }
            Phase::Enabling | Phase::Enabled | Phase::Disabled => {
                self.phase = Phase::Failed(AxisError::DriveRebooted { node });
            }
            Phase::Idle | Phase::Booting | Phase::Failed(_) => {}
        }
    }

    fn sdo_timeout_cycles(&self) -> u64 {
        ms_to_cycles(self.cfg.sdo_timeout_ms, self.cfg.cycle_us)
    }

    fn monitors_heartbeat(&self) -> bool {
        self.cfg.heartbeat_timeout_ms > 0
            && self.cfg.drive_heartbeat_ms > 0
            && matches!(
                self.phase,
                Phase::Enabling | Phase::Enabled | Phase::Disabled
            )
    }

    /// The configuration.
    pub fn config(&self) -> &AxisConfig {
        &self.cfg
    }
    /// Where the axis is.
    pub fn phase(&self) -> Phase {
        self.phase
    }
    /// OperationEnabled and following the caller's targets.
    pub fn is_enabled(&self) -> bool {
        self.phase == Phase::Enabled
    }
    /// The drive reports Fault or FaultReactionActive.
    pub fn is_faulted(&self) -> bool {
        matches!(
            self.drive_state(),
            Some(State::Fault | State::FaultReactionActive)
        )
    }
    /// Why the axis failed, if it did.
    pub fn error(&self) -> Option<AxisError> {
        match self.phase {
            Phase::Failed(e) => Some(e),
            _ => None,
        }
    }
    /// The drive's CiA 402 state from its last TPDO.
    pub fn drive_state(&self) -> Option<State> {
        self.statusword.map(decode_statusword)
    }
    /// The last statusword received.
    pub fn statusword(&self) -> Option<u16> {
        self.statusword
    }
    /// The drive's NMT state from its last heartbeat.
    pub fn nmt_state(&self) -> Option<NmtState> {
        self.nmt
    }
    /// The position actual value (rad) from the last TPDO.
    pub fn actual_rad(&self) -> Option<f64> {
        self.actual.map(|c| self.cfg.scale.to_rad(c))
    }
    /// The position actual value (counts), unwrapped.
    pub fn actual_counts(&self) -> Option<i64> {
        self.actual
    }
    /// The target of the last RPDO (rad) (seed a rate limiter from it on enable).
    pub fn last_target_rad(&self) -> Option<f64> {
        self.target.map(|c| self.cfg.scale.to_rad(c))
    }
    /// The last EMCY from the drive.
    pub fn last_emcy(&self) -> Option<Emcy> {
        self.last_emcy
    }
    /// EMCY messages received (to notice a new one).
    pub fn emcy_count(&self) -> u64 {
        self.emcy_count
    }
    /// Cycles since the drive's last heartbeat (since NMT start before the first).
    pub fn heartbeat_age(&self, cycle: u64) -> Option<u64> {
        self.last_heartbeat.map(|h| cycle.saturating_sub(h))
    }
    /// Cycles since the last TPDO.
    pub fn tpdo_age(&self, cycle: u64) -> Option<u64> {
        self.last_tpdo.map(|t| cycle.saturating_sub(t))
    }
    /// Malformed frames from the drive and stale SDO answers.
    pub fn ignored(&self) -> u64 {
        self.ignored
    }
    /// Targets that were not finite or not representable, replaced by the last one.
    pub fn rejected_targets(&self) -> u64 {
        self.rejected_targets
    }
}
