//! A simulated CiA 402 position drive for one node, answering with the frames a
//! real drive sends, so the simulated hardware and a real bus look the same to
//! the master.
//!
//! # Per cycle
//!
//! ```text
//! drive.set_actual(shaft_rad);            // the simulated shaft, before the SYNC
//! drive.poll(k);                          // boot-up, heartbeat, watchdogs, fault reaction
//! while let Some(f) = bus.recv()? { drive.on_frame(&f, k); }   // RPDO, SYNC, SDO, NMT
//! while let Some(f) = drive.pop_tx() { bus.send(&f)?; }          // TPDO, SDO, EMCY, heartbeat
//! servo.apply(drive.setpoint());          // what the power stage does now
//! ```
//!
//! # Behaviour
//!
//! * NMT: boots (boot-up message, Pre-operational) at the first [`DriveEmulator::poll`];
//!   SDO in Pre-operational and Operational; PDOs and SYNC only in Operational.
//!   Reset communication restores the communication objects (heartbeat times off,
//!   the default PDO mapping, which is the one [`crate::pdo`] describes) and sends
//!   boot-up again; reset node also restores the application (CiA 402 state, mode,
//!   fault). Leaving Operational while OperationEnabled is a fault (EMCY 0x8100,
//!   like abort connection option code 1).
//! * CSP: an RPDO is stored; at the next SYNC its controlword goes through the
//!   state machine and, in OperationEnabled and mode 8, its target is latched
//!   ([`Setpoint::Track`]); every SYNC is answered with TPDO1 (statusword and the
//!   position from [`DriveEmulator::set_actual`]). On entering OperationEnabled the
//!   latched target is the actual position, whatever the RPDO carried.
//! * Watchdog, in OperationEnabled only: no SYNC or no RPDO for more than
//!   [`DriveConfig::watchdog_cycles`] cycles → EMCY 0x8250 (RPDO timeout); the
//!   master's heartbeat (consumer 0x1016:01, monitored from its first heartbeat,
//!   and again from the next one after a timeout) older than its consumer time →
//!   EMCY 0x8130 (heartbeat error; outside OperationEnabled a timeout only ends
//!   the monitoring). A latched
//!   target stepping more than [`DriveConfig::max_step_counts`] → EMCY 0x8611
//!   (following error). Each fault: FaultReactionActive, the configured
//!   [`FaultReaction`], Fault one cycle later. A fault reset sends EMCY 0x0000.
//! * Supported objects: 0x1000, 0x1001, 0x1006, 0x1016:01, 0x1017, 0x1400/0x1600,
//!   0x1800/0x1A00 (the one mapping, transmission type 1), 0x603F, 0x6040, 0x6041,
//!   0x605E (0 disable, 1 or 2 hold), 0x6060 (0 or 8), 0x6061, 0x6064, 0x607A.
//!   Anything else aborts with the CiA 301 code (object / sub-index missing,
//!   read-only, length mismatch, invalid value, device state).

use crate::cia402::{
    decode_controlword, encode_statusword, transition, Command, State, SW_CSP_FOLLOWING, SW_REMOTE,
};
use crate::emcy::{self, Emcy};
use crate::frame::{CanFrame, Cob, NodeId};
use crate::nmt::{
    decode_nmt, heartbeat_frame, ms_to_cycles, HeartbeatProducer, NmtCommand, NmtState,
};
use crate::od;
use crate::pdo::{self, Rpdo1, Tpdo1};
use crate::units::{unwrap, wrap, PositionScale};

mod dictionary;

/// What the drive does when it faults.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FaultReaction {
    /// Quick stop: the target becomes the actual position and the drive holds it,
    /// in FaultReactionActive and in Fault (0x605E = 2, or 1).
    HoldPosition,
    /// Power stage off at once (0x605E = 0): [`Setpoint::Off`].
    Disable,
}

/// What the power stage does; the simulated servo applies it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Setpoint {
    /// Follow this position (rad) (OperationEnabled).
    Track(f64),
    /// Hold this position (rad) (quick stop, fault reaction HoldPosition).
    Hold(f64),
    /// No torque: power stage off (whether a brake holds is the simulation's
    /// business).
    Off,
}

/// Parameters of one emulated drive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriveConfig {
    /// Node id.
    pub node: NodeId,
    /// Counts per radian of the simulated shaft.
    pub scale: PositionScale,
    /// Length of the simulation cycle (µs), to turn heartbeat times into cycles.
    pub cycle_us: u32,
    /// Cycles without SYNC or RPDO tolerated in OperationEnabled (0: no watchdog).
    pub watchdog_cycles: u32,
    /// Reaction to a fault (also settable through 0x605E).
    pub fault_reaction: FaultReaction,
    /// Largest step between consecutive latched targets (counts) before a
    /// following-error fault (`None`: no limit).
    pub max_step_counts: Option<u32>,
}

impl DriveConfig {
    /// Defaults: a 10-cycle watchdog, [`FaultReaction::HoldPosition`], no step limit.
    pub fn new(node: NodeId, scale: PositionScale, cycle_us: u32) -> Self {
        Self {
            node,
            scale,
            cycle_us,
            watchdog_cycles: 10,
            fault_reaction: FaultReaction::HoldPosition,
            max_step_counts: None,
        }
    }
}

/// 0x1000 device type: CiA 402 drive, servo.
const DEVICE_TYPE: u32 = 0x0002_0192;
/// Frames queued at most between two drains of [`DriveEmulator::pop_tx`].
const TX_CAPACITY: usize = 16;

/// One PDO's communication and mapping parameters.
#[derive(Clone, Copy, Debug)]
struct PdoParams {
    valid: bool,
    transmission: u8,
    count: u8,
    map: [u32; 8],
}

impl PdoParams {
    fn default_for(mapping: [u32; 2]) -> Self {
        let mut map = [0; 8];
        map[..2].copy_from_slice(&mapping);
        Self {
            valid: true,
            transmission: pdo::TRANSMISSION_SYNC,
            count: 2,
            map,
        }
    }
    fn active(&self) -> bool {
        self.valid && self.count == 2
    }
}

/// A fixed-capacity frame queue: no allocation per cycle.
#[derive(Clone, Debug)]
struct TxQueue {
    buf: [CanFrame; TX_CAPACITY],
    head: usize,
    len: usize,
    dropped: u64,
}

impl TxQueue {
    fn push(&mut self, f: CanFrame) {
        if self.len == TX_CAPACITY {
            self.dropped += 1;
            return;
        }
        self.buf[(self.head + self.len) % TX_CAPACITY] = f;
        self.len += 1;
    }
    fn pop(&mut self) -> Option<CanFrame> {
        (self.len > 0).then(|| {
            let f = self.buf[self.head];
            self.head = (self.head + 1) % TX_CAPACITY;
            self.len -= 1;
            f
        })
    }
}

/// One emulated CiA 402 drive in cyclic synchronous position mode.
#[derive(Clone, Debug)]
pub struct DriveEmulator {
    cfg: DriveConfig,
    now: u64,
    booted: bool,
    nmt: NmtState,
    state: State,
    fault_at: u64,
    mode: i8,
    controlword: u16,
    pending: Option<Rpdo1>,
    rx_target: Option<i64>,
    target: i64,
    actual: i64,
    hold: i64,
    last_sync: u64,
    last_rpdo: u64,
    producer_ms: u16,
    heartbeat: HeartbeatProducer,
    consumer: u32,
    last_master_hb: Option<u64>,
    comm_cycle_us: u32,
    rpdo: PdoParams,
    tpdo: PdoParams,
    error_code: u16,
    error_register: u8,
    reaction: FaultReaction,
    tx: TxQueue,
    ignored: u64,
    watchdog_armed: bool,
}

impl DriveEmulator {
    /// A drive just powered on (NotReadyToSwitchOn, NMT initialising, shaft at 0);
    /// it boots at its first [`DriveEmulator::poll`].
    pub fn new(cfg: DriveConfig) -> Self {
        Self {
            cfg,
            now: 0,
            booted: false,
            nmt: NmtState::Initialising,
            state: State::NotReadyToSwitchOn,
            fault_at: 0,
            mode: 0,
            controlword: 0,
            pending: None,
            rx_target: None,
            target: 0,
            actual: 0,
            hold: 0,
            last_sync: 0,
            last_rpdo: 0,
            producer_ms: 0,
            heartbeat: HeartbeatProducer::new(cfg.node, 0),
            consumer: 0,
            last_master_hb: None,
            comm_cycle_us: 0,
            rpdo: PdoParams::default_for(pdo::RPDO1_MAPPING),
            tpdo: PdoParams::default_for(pdo::TPDO1_MAPPING),
            error_code: 0,
            error_register: 0,
            reaction: cfg.fault_reaction,
            tx: TxQueue {
                buf: [CanFrame::default(); TX_CAPACITY],
                head: 0,
                len: 0,
                dropped: 0,
            },
            ignored: 0,
            watchdog_armed: true,
        }
    }

    /// Arms or disarms the RPDO watchdog (armed from the start). A drive being
    /// commissioned (the master brings the bus up, the SYNC producer ticking while
    /// other drives are still coming up) is disarmed; arming starts the count anew
    /// at the present cycle.
    pub fn arm_watchdog(&mut self, armed: bool) {
        if armed && !self.watchdog_armed {
            self.last_sync = self.now;
            self.last_rpdo = self.now;
        }
        self.watchdog_armed = armed;
    }

    /// Sets the position actual value from the simulation (rad); a non-finite
    /// value is ignored (and counted in [`DriveEmulator::ignored`]).
    pub fn set_actual(&mut self, rad: f64) {
        match self.cfg.scale.to_counts(rad) {
            Some(c) => self.actual = c,
            None => self.ignored += 1,
        }
    }

    /// Start of cycle `cycle`: boot-up at the first call, the end of a fault
    /// reaction, the heartbeat, the watchdogs. Returns the setpoint if it changed.
    pub fn poll(&mut self, cycle: u64) -> Option<Setpoint> {
        self.now = cycle;
        let before = self.setpoint();
        if !self.booted {
            self.booted = true;
            self.state = State::SwitchOnDisabled; // transition 1
            self.boot_up();
        }
        if self.state == State::FaultReactionActive && cycle > self.fault_at {
            self.set_state(State::Fault); // transition 14
        }
        if self.nmt != NmtState::Initialising {
            if let Some(f) = self.heartbeat.poll(cycle, self.nmt) {
                self.tx.push(f);
            }
        }
        let enabled = self.state == State::OperationEnabled;
        let wd = u64::from(self.cfg.watchdog_cycles);
        if enabled
            && wd > 0
            && self.watchdog_armed
            && (cycle.saturating_sub(self.last_sync) > wd
                || cycle.saturating_sub(self.last_rpdo) > wd)
        {
            self.fault(
                emcy::RPDO_TIMEOUT,
                emcy::REG_GENERIC | emcy::REG_COMMUNICATION,
            );
        }
        let hb_timeout = ms_to_cycles(self.consumer & 0xFFFF, self.cfg.cycle_us);
        if let (true, Some(hb)) = (hb_timeout > 0, self.last_master_hb) {
            if cycle.saturating_sub(hb) > hb_timeout {
                // A heartbeat event: monitoring rests until the next heartbeat
                // (CiA 301); a fault only while the power stage is enabled.
                self.last_master_hb = None;
                if enabled {
                    self.fault(
                        emcy::HEARTBEAT_ERROR,
                        emcy::REG_GENERIC | emcy::REG_COMMUNICATION,
                    );
                }
            }
        }
        let after = self.setpoint();
        (after != before).then_some(after)
    }

    /// Handles one received frame in cycle `cycle`. Returns the setpoint when a
    /// SYNC latched it, or when the frame changed it (a fault).
    pub fn on_frame(&mut self, f: &CanFrame, cycle: u64) -> Option<Setpoint> {
        self.now = cycle;
        let before = self.setpoint();
        let node = self.cfg.node;
        let operational = self.nmt == NmtState::Operational;
        let mut synced = false;
        match f.cob() {
            Cob::Nmt => self.on_nmt(f.payload()),
            Cob::Sync if operational => {
                self.on_sync();
                synced = true;
            }
            Cob::Rpdo1(n) if n == node && operational && self.rpdo.active() => {
                match Rpdo1::decode(f.payload()) {
                    Some(r) => {
                        self.pending = Some(r);
                        self.last_rpdo = cycle;
                    }
                    None => self.ignored += 1,
                }
            }
            Cob::SdoRx(n) if n == node && self.sdo_allowed() => self.on_sdo(f.payload()),
            Cob::Heartbeat(n)
                if self.consumer != 0 && u32::from(n.get()) == (self.consumer >> 16) & 0x7F =>
            {
                self.last_master_hb = Some(cycle);
            }
            _ => {}
        }
        let after = self.setpoint();
        (synced || after != before).then_some(after)
    }

    /// The next frame to send, oldest first.
    pub fn pop_tx(&mut self) -> Option<CanFrame> {
        self.tx.pop()
    }

    /// What the power stage does now.
    pub fn setpoint(&self) -> Setpoint {
        let rad = |c| self.cfg.scale.to_rad(c);
        match self.state {
            State::OperationEnabled => Setpoint::Track(rad(self.target)),
            State::QuickStopActive => Setpoint::Hold(rad(self.hold)),
            State::FaultReactionActive | State::Fault
                if self.reaction == FaultReaction::HoldPosition =>
            {
                Setpoint::Hold(rad(self.hold))
            }
            _ => Setpoint::Off,
        }
    }

    /// The CiA 402 state.
    pub fn state(&self) -> State {
        self.state
    }
    /// The NMT state.
    pub fn nmt_state(&self) -> NmtState {
        self.nmt
    }
    /// The statusword as the TPDO carries it.
    pub fn statusword(&self) -> u16 {
        let mut sw = encode_statusword(self.state) | SW_REMOTE;
        if self.state == State::OperationEnabled && self.mode == od::MODE_CSP {
            sw |= SW_CSP_FOLLOWING;
        }
        sw
    }
    /// The last fault's error code (0x603F); 0 before any.
    pub fn error_code(&self) -> u16 {
        self.error_code
    }
    /// The latched target (rad).
    pub fn target_rad(&self) -> f64 {
        self.cfg.scale.to_rad(self.target)
    }
    /// The position actual value (counts), unwrapped.
    pub fn actual_counts(&self) -> i64 {
        self.actual
    }
    /// Malformed frames addressed to this node, and non-finite actual positions.
    pub fn ignored(&self) -> u64 {
        self.ignored
    }
    /// Frames lost because [`DriveEmulator::pop_tx`] was not drained.
    pub fn tx_dropped(&self) -> u64 {
        self.tx.dropped
    }

    fn sdo_allowed(&self) -> bool {
        matches!(self.nmt, NmtState::PreOperational | NmtState::Operational)
    }

    fn boot_up(&mut self) {
        self.tx
            .push(heartbeat_frame(self.cfg.node, NmtState::Initialising));
        self.nmt = NmtState::PreOperational;
    }

    fn set_state(&mut self, new: State) {
        if new == self.state {
            return;
        }
        if matches!(new, State::QuickStopActive | State::FaultReactionActive)
            || self.state == State::OperationEnabled
        {
            self.hold = self.actual;
        }
        if new == State::OperationEnabled {
            // Resume from where the shaft is; the watchdog starts now.
            self.target = self.actual;
            self.last_sync = self.now;
            self.last_rpdo = self.now;
        }
        self.state = new;
    }

    fn fault(&mut self, code: u16, register: u8) {
        if matches!(self.state, State::FaultReactionActive | State::Fault) {
            return;
        }
        self.set_state(State::FaultReactionActive); // transition 13
        self.fault_at = self.now;
        self.error_code = code;
        self.error_register = register;
        self.pending = None;
        self.send_emcy(code, register);
    }

    fn send_emcy(&mut self, code: u16, register: u8) {
        if self.sdo_allowed() {
            let e = Emcy {
                code,
                register,
                vendor: [0; 5],
            };
            self.tx.push(e.encode(self.cfg.node));
        }
    }

    fn apply_controlword(&mut self, cw: u16) {
        let cmd = decode_controlword(self.controlword, cw);
        self.controlword = cw;
        let Some(cmd) = cmd else { return };
        if let Some(next) = transition(self.state, cmd) {
            if cmd == Command::FaultReset {
                self.error_register = 0;
                self.send_emcy(emcy::NO_ERROR, 0);
            }
            self.set_state(next);
        }
    }

    fn on_sync(&mut self) {
        self.last_sync = self.now;
        if let Some(r) = self.pending.take() {
            let t = unwrap(self.rx_target, r.target);
            self.rx_target = Some(t);
            let was_enabled = self.state == State::OperationEnabled;
            self.apply_controlword(r.controlword);
            if was_enabled && self.state == State::OperationEnabled && self.mode == od::MODE_CSP {
                match self.cfg.max_step_counts {
                    Some(max) if (t - self.target).unsigned_abs() > u64::from(max) => {
                        self.fault(emcy::FOLLOWING_ERROR, emcy::REG_GENERIC | emcy::REG_PROFILE);
                    }
                    _ => self.target = t,
                }
            }
        }
        if self.tpdo.active() {
            let t = Tpdo1 {
                statusword: self.statusword(),
                position: wrap(self.actual),
            };
            self.tx.push(t.encode(self.cfg.node));
        }
    }

    fn on_nmt(&mut self, p: &[u8]) {
        let Some((cmd, addr)) = decode_nmt(p) else {
            self.ignored += 1;
            return;
        };
        if addr != 0 && addr != self.cfg.node.get() {
            return;
        }
        if self.nmt == NmtState::Initialising {
            return; // not booted yet
        }
        let to = match cmd {
            NmtCommand::Start => NmtState::Operational,
            NmtCommand::Stop => NmtState::Stopped,
            NmtCommand::EnterPreOperational
            | NmtCommand::ResetNode
            | NmtCommand::ResetCommunication => NmtState::PreOperational,
        };
        if self.nmt == NmtState::Operational
            && to != NmtState::Operational
            && self.state == State::OperationEnabled
        {
            self.fault(
                emcy::COMMUNICATION,
                emcy::REG_GENERIC | emcy::REG_COMMUNICATION,
            );
        }
        match cmd {
            NmtCommand::ResetNode => {
                self.reset_application();
                self.reset_communication();
                self.boot_up();
            }
            NmtCommand::ResetCommunication => {
                self.reset_communication();
                self.boot_up();
            }
            _ => self.nmt = to,
        }
    }

    fn reset_application(&mut self) {
        self.state = State::SwitchOnDisabled; // through NotReadyToSwitchOn, transition 1
        self.mode = 0;
        self.controlword = 0;
        self.error_code = 0;
        self.error_register = 0;
        self.reaction = self.cfg.fault_reaction;
        self.target = self.actual;
    }

    fn reset_communication(&mut self) {
        self.producer_ms = 0;
        self.heartbeat.set_period(0);
        self.consumer = 0;
        self.last_master_hb = None;
        self.comm_cycle_us = 0;
        self.rpdo = PdoParams::default_for(pdo::RPDO1_MAPPING);
        self.tpdo = PdoParams::default_for(pdo::TPDO1_MAPPING);
        self.pending = None;
        self.rx_target = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sdo::SdoRequest;

    fn drive() -> DriveEmulator {
        let node = NodeId::new(1).unwrap();
        let scale = PositionScale::from_counts_per_rad(1000.0).unwrap();
        DriveEmulator::new(DriveConfig::new(node, scale, 1000))
    }

    #[test]
    fn boots_into_pre_operational_with_a_boot_up_message() {
        let mut d = drive();
        assert_eq!(d.nmt_state(), NmtState::Initialising);
        assert_eq!(d.poll(0), None); // Off before and after
        assert_eq!(
            d.pop_tx().map(|f| (f.id, f.len, f.data[0])),
            Some((0x701, 1, 0))
        );
        assert_eq!(
            (d.nmt_state(), d.state()),
            (NmtState::PreOperational, State::SwitchOnDisabled)
        );
        assert_eq!(d.setpoint(), Setpoint::Off);
    }

    #[test]
    fn tx_queue_is_bounded() {
        let mut d = drive();
        d.poll(0);
        let node = NodeId::new(1).unwrap();
        let req = SdoRequest::Upload {
            index: 0x6041,
            sub: 0,
        }
        .encode(node);
        for _ in 0..40 {
            d.on_frame(&req, 0);
        }
        assert_eq!(d.tx_dropped(), 41 - TX_CAPACITY as u64);
        let mut n = 0;
        while d.pop_tx().is_some() {
            n += 1;
        }
        assert_eq!(n, TX_CAPACITY);
    }
}
