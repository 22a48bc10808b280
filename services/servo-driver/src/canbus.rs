//! The driver of a CANopen bus (CiA 402, cyclic synchronous position mode), as a
//! real CANopen master: one [`canopen::Axis`] per winch of its group, one port on
//! the bus (in-memory `memory:NAME` or SocketCAN), one bus-load meter, and one SYNC
//! per cycle from the SYNC producer, the process whose group has the bus's node 1
//! (its first winch). With `servo_driver.processes = "per-winch"` a group is one
//! winch, and the producer gates its SYNC on the other processes' drives.
//!
//! * Bring-up, at start (and so after this driver was killed): every axis together
//!   goes through NMT reset, SDO configuration, NMT start and the controlword walk
//!   (a fault reset first when its drive is in Fault, as after this driver was
//!   killed). A bring-up step is a bus cycle: each axis's frame, then the SYNC from
//!   the producer. It goes out once every axis still coming up has answered the step
//!   before (or after a cycle time without an answer; 100 ms while one is enabling),
//!   so a bus comes up in about the time one axis does. The first target after the
//!   enable is the actual position, and the limiter (and, in realtime, the watchdog,
//!   which after a fault blends over to the controller) starts from it: the shaft
//!   does not jump.
//! * An axis that fails later (a lost heartbeat, a rebooted drive) is brought up
//!   again, and one whose drive left operation enabled walked back through the state
//!   machine, a step per cycle inside the bus's cycles: the other axes run on. It
//!   resumes from its actual position as above.
//! * Cycle k: read the bus (the TPDOs answering SYNC k−1 are in: they were sent
//!   before the samples that led to the commands k), report `servo_state` k of every
//!   winch (actual position from its TPDO, the target latched at SYNC k−1), send
//!   every axis's RPDO with its target (servo command k through the watchdog and the
//!   limiter), then — the producer — the SYNC; then `bus_load` k of every winch (the
//!   bus's frames and bits of the cycle, that drive's statusword and EMCY).
//!   - Lockstep: once every winch's servo command k is in (woken by the commands).
//!     A producer with other processes' drives on its bus sends the SYNC once every
//!     one of their RPDOs of the cycle is on it (or the lockstep timeout passed).
//!   - Realtime: at the bus slot, `realtime.bus_phase` of the cycle after its
//!     release (a timed wake-up, as on the direct bus; a driver woken late skips the
//!     slots it slept through), and the warm-up's cycles, which have no deadline
//!     (`runtime::clock::WARMUP_CYCLES`), once their commands are in. A winch whose command is
//!     not in gets the watchdog's target (after `safety.watchdog_cycles` such cycles
//!     it holds the spring deflection and ramps it to `safety.safe_tension`; when
//!     commands come back it blends to them over `safety.handover_s`); a command
//!     after its slot is dropped. A producer with other processes' drives waits for
//!     their RPDOs for at most half the rest of the cycle.
//! * Killed, this driver leaves every drive of its group to its own RPDO watchdog:
//!   each faults (EMCY 0x8250) and holds its position until the successor's
//!   bring-up resets the fault.
//! * EMCY, fault and heartbeat loss are warned once per transition.
//!
//! `Driver` runs the bus (`run`, `bring_up`, `cycle`) over its `Link` (the port,
//! the SYNC gate, the meter) and a `Drive` per winch (its axis, limiter and
//! watchdog: `target`, `command_target`, `watchdog_target`).

use crate::direct::fresh_measurement;
use crate::limiter::Limiter;
use canopen::pdo::Tpdo1;
use canopen::{
    decode_statusword, sync_frame, Axis, AxisConfig, AxisError, BusLoadMeter, CanFrame, Cob,
    CycleLoad, NmtState, NodeId, Phase, PositionScale, State,
};
use control::{DriveMode, SafetyConfig, Watchdog};
use msgs::{topic, BusLoadMsg, DriveState, Sensor, ServoCmd, NO_STAMP};
use runtime::can::{open_bus, CanPort};
use runtime::clock::{is_warmup, now_ns, WARMUP_CYCLES};
use runtime::{
    Armed, Deployment, DriveLink, DriverGroup, DriverProcesses, Fatal, Inputs, Mode, Pub, Service,
    Sub,
};
use std::time::Duration;

/// How long the bring-up at start may take, waiting for the drives too (at the
/// run's start fake-hardware starts after this driver is ready) [ns].
const BRING_UP_NS: u64 = 60_000_000_000;
/// While enabling, how long a step waits for the drives' TPDOs [ns].
const ENABLE_PATIENCE_NS: u64 = 100_000_000;
/// How often a realtime driver looks for what it waits for outside its bus slots
/// (the first tick, the run's first cycle's commands, a cycle's tick).
const FIRST_CYCLE_POLL: Duration = Duration::from_micros(50);
/// Bring-up failures of an axis (other than a missing drive) before the driver
/// gives up.
const MAX_ATTEMPTS: u32 = 3;

/// The drives of other processes on the bus, as the SYNC producer sees them.
struct SyncGate {
    others: Vec<Other>,
    /// Lockstep: every drive on the bus was enabled before cycle 0 (fake-hardware's
    /// power-on), so the SYNC of a cycle waits for every other drive's RPDO, whatever
    /// this driver has seen of their states yet.
    strict: bool,
    /// When this producer last sent a SYNC (CLOCK_MONOTONIC ns).
    last_sync_ns: u64,
}

struct Other {
    node: NodeId,
    enabled: bool,
    rpdo: bool,
}

impl SyncGate {
    fn on_frame(&mut self, f: &CanFrame, sent_ns: Option<u64>) {
        match f.cob() {
            Cob::Tpdo1(n) => {
                if let (Some(o), Some(t)) = (
                    self.others.iter_mut().find(|o| o.node == n),
                    Tpdo1::decode(f.payload()),
                ) {
                    o.enabled = decode_statusword(t.statusword) == State::OperationEnabled;
                }
            }
            // an RPDO counts for the next SYNC only if it was sent after the last
            // one (the bus's order: a frame sent before it answered an older SYNC)
            Cob::Rpdo1(n) if sent_ns.is_none_or(|t| t > self.last_sync_ns) => {
                if let Some(o) = self.others.iter_mut().find(|o| o.node == n) {
                    o.rpdo = true;
                }
            }
            _ => {}
        }
    }
    /// Every (enabled) other drive's RPDO since the last SYNC is on the bus.
    fn ready(&self) -> bool {
        self.others
            .iter()
            .all(|o| o.rpdo || (!self.strict && !o.enabled))
    }
    fn all_enabled(&self) -> bool {
        self.others.iter().all(|o| o.enabled)
    }
    fn synced(&mut self, at_ns: u64) {
        self.others.iter_mut().for_each(|o| o.rpdo = false);
        self.last_sync_ns = at_ns;
    }
}

/// This driver's port on the bus.
struct Link {
    bus: Box<dyn CanPort>,
    spec: String,
    who: String,
    producer: bool,
    gate: SyncGate,
    meter: BusLoadMeter,
    /// Bus cycles so far: the axes' clock.
    n: u64,
}

impl Link {
    fn fail(&self, e: impl std::fmt::Display) -> Fatal {
        Fatal(format!("{}: {e}", self.who))
    }

    /// Everything that came on the bus, to the meter, the gate and every axis.
    fn drain(&mut self, drives: &mut [Drive]) -> Result<(), Fatal> {
        while let Some((f, sent)) = self.bus.recv_sent().map_err(|e| self.fail(e))? {
            self.meter.record(&f);
            self.gate.on_frame(&f, sent);
            for d in drives.iter_mut() {
                d.on_frame(&f, self.n);
            }
        }
        Ok(())
    }

    fn send(&mut self, f: &CanFrame) -> Result<(), Fatal> {
        self.bus.send(f).map_err(|e| self.fail(e))?;
        self.meter.record(f);
        Ok(())
    }

    fn sync(&mut self) -> Result<(), Fatal> {
        // the boundary before the SYNC goes out: whatever is sent after it answers it
        let at = now_ns();
        self.send(&sync_frame(None))?;
        self.gate.synced(at);
        Ok(())
    }

    fn end_cycle(&mut self) -> CycleLoad {
        self.n += 1;
        self.meter.take()
    }
}

/// One winch's ports.
struct Ports {
    cmds: Sub<ServoCmd>,
    sensors: Sub<Sensor>,
    state: Pub<DriveState>,
    load: Pub<BusLoadMsg>,
}

impl Ports {
    fn open(svc: &Service, i: usize) -> Result<Ports, Fatal> {
        Ok(Ports {
            cmds: svc.subscriber(&topic::winch(i, topic::SERVO_CMD))?,
            sensors: svc.subscriber(&topic::winch(i, topic::SENSOR))?,
            state: svc.publisher(&topic::winch(i, topic::SERVO_STATE))?,
            load: svc.publisher(&topic::winch(i, topic::BUS_LOAD))?,
        })
    }
}

/// What the driver remembers of a drive, to warn once per transition.
#[derive(Default)]
struct Seen {
    emcy: u64,
    faulted: bool,
    enabled: bool,
}

/// The deployment's settings the driver runs by.
#[derive(Clone, Copy)]
struct Settings {
    mode: Mode,
    td: f64,
    rate_hz: f64,
    bitrate: u32,
    lockstep_timeout_ns: u64,
    bus_phase: f64,
    safety: SafetyConfig,
    /// The offline spring (k_θ,r, θ0): the watchdog's safe tension.
    spring: (f64, f64),
    last_cycle: u64,
}

impl Settings {
    fn of(dep: &Deployment) -> Settings {
        let offline = dep.scenario().estimator.offline;
        Settings {
            mode: dep.deployment.mode,
            td: dep.td(),
            rate_hz: dep.deployment.rate_hz,
            bitrate: dep.servo_driver.bitrate,
            lockstep_timeout_ns: dep.deployment.lockstep_timeout_ms * 1_000_000,
            bus_phase: dep.realtime.bus_phase,
            safety: dep.safety,
            spring: (offline.k_theta_r, offline.theta_0),
            last_cycle: dep.total_cycles().saturating_sub(1),
        }
    }
}

/// One winch's drive: the master's axis, and what decides its targets.
struct Drive {
    /// `servo-driver[BUS]: winch i`, for its warnings.
    who: String,
    node: NodeId,
    axis: Axis,
    limiter: Limiter,
    /// Realtime, once enabled (in lockstep the master waits for the commands).
    watchdog: Option<Watchdog>,
    /// The newest servo command in, not yet sent.
    pending: Option<ServoCmd>,
    /// The newest servo command's cycle.
    last_cmd: Option<u64>,
    measured: Option<Sensor>,
    /// The drive answered since the last bus cycle (SDO, TPDO, boot-up).
    replied: bool,
    /// The bus cycle its present bring-up began, and when (CLOCK_MONOTONIC ns).
    since: (u64, u64),
    /// In Fault during the present bring-up (with the EMCY code, if one came).
    saw_fault: Option<Option<u16>>,
    /// Failed bring-ups since it was last enabled (a missing drive not counted).
    attempts: u32,
    told_waiting: bool,
    seen: Seen,
}

impl Drive {
    fn new(who: String, node: NodeId, scale: PositionScale, td: f64, limiter: Limiter) -> Self {
        let cycle_us = ((td * 1e6).round() as u32).max(1);
        let mut cfg = AxisConfig::new(node, scale, cycle_us);
        // generous: a shared machine may stall a process for a while
        cfg.boot_timeout_ms = 2000;
        cfg.sdo_timeout_ms = 500;
        cfg.enable_timeout_ms = 2000;
        Drive {
            who,
            node,
            axis: Axis::new(cfg),
            limiter,
            watchdog: None,
            pending: None,
            last_cmd: None,
            measured: None,
            replied: false,
            since: (0, 0),
            saw_fault: None,
            attempts: 0,
            told_waiting: false,
            seen: Seen::default(),
        }
    }

    fn on_frame(&mut self, f: &CanFrame, n: u64) {
        self.axis.on_frame(f, n);
        let node = self.node;
        match f.cob() {
            Cob::Tpdo1(m) | Cob::SdoTx(m) if m == node => self.replied = true,
            Cob::Heartbeat(m) if m == node && f.payload() == [NmtState::Initialising as u8] => {
                self.replied = true
            }
            _ => {}
        }
    }

    /// Begins a bring-up at bus cycle `n`.
    fn begin(&mut self, n: u64) {
        self.axis.start(n);
        self.since = (n, now_ns());
        self.saw_fault = None;
        self.told_waiting = false;
        self.seen.enabled = false;
    }

    /// A failed bring-up step starts the bring-up again: a missing drive is waited
    /// for (warned once), any other failure counts; the error after the last allowed.
    fn retry(&mut self, n: u64, spec: &str) -> Result<(), String> {
        let Some(e) = self.axis.error() else {
            return Ok(());
        };
        if matches!(e, AxisError::BootTimeout { .. }) {
            if !self.told_waiting {
                let node = self.node;
                tracing::warn!("{}: {spec}: waiting for drive node {node}: {e}", self.who);
                self.told_waiting = true;
            }
        } else {
            self.attempts += 1;
            if self.attempts >= MAX_ATTEMPTS {
                return Err(format!("{spec}: {e}"));
            }
            tracing::warn!("{}: {spec}: {e}; again", self.who);
        }
        self.axis.start(n);
        Ok(())
    }

    /// In a cycle at bus cycle `n`: warns of EMCY and fault transitions, brings an
    /// axis that failed up again, walks one whose drive left operation enabled back;
    /// returns whether the axis was enabled just now (it resumes from its actual
    /// position).
    fn watch(&mut self, n: u64, set: &Settings, spec: &str) -> Result<bool, String> {
        self.note();
        match self.axis.phase() {
            Phase::Failed(e) if self.seen.enabled => {
                tracing::warn!("{}: {spec}: {e}: bringing the drive up again", self.who);
                self.begin(n);
            }
            Phase::Failed(_) => self.retry(n, spec)?,
            Phase::Disabled => {
                tracing::warn!(
                    "{}: drive node {} left operation enabled ({:?}): enabling it again",
                    self.who,
                    self.node,
                    self.axis.drive_state()
                );
                self.axis.enable(n);
                self.since = (n, now_ns());
                self.saw_fault = None;
                self.seen.enabled = false;
            }
            _ => {}
        }
        if !self.seen.enabled && self.axis.is_faulted() && self.saw_fault.is_none() {
            self.saw_fault = Some(self.axis.last_emcy().map(|e| e.code));
        }
        let fresh = self.axis.is_enabled() && !self.seen.enabled;
        if fresh {
            self.enabled(n, set, spec);
        }
        Ok(fresh)
    }

    /// Warns of a new EMCY and of the drive going into Fault.
    fn note(&mut self) {
        let (who, node, a) = (&self.who, self.node, &self.axis);
        if a.emcy_count() != self.seen.emcy {
            self.seen.emcy = a.emcy_count();
            if let Some(e) = a.last_emcy() {
                let what = emcy_meaning(e.code);
                tracing::warn!("{who}: drive node {node}: EMCY {:#06X} ({what})", e.code);
            }
        }
        let faulted = a.is_faulted();
        if faulted && !self.seen.faulted {
            let state = a.drive_state().unwrap_or(State::Fault);
            tracing::warn!("{who}: drive node {node} is in {state:?}");
        }
        self.seen.faulted = faulted;
    }

    /// The axis is operation enabled (at bus cycle `n`): its limiter and watchdog
    /// start from the actual position, blending after a fault.
    fn enabled(&mut self, n: u64, set: &Settings, spec: &str) {
        self.seen.enabled = true;
        self.seen.faulted = self.axis.is_faulted();
        self.seen.emcy = self.axis.emcy_count();
        self.attempts = 0;
        self.restart_from_actual(self.saw_fault.is_some(), set);
        let (who, node) = (&self.who, self.node);
        let cycles = n - self.since.0;
        let ms = now_ns().saturating_sub(self.since.1) / 1_000_000;
        let actual = self.axis.actual_rad().unwrap_or(f64::NAN);
        match self.saw_fault {
            Some(code) => tracing::warn!(
                "{who}: drive node {node} was in Fault{}: fault reset, operation enabled again \
                 through the state machine after {cycles} bus cycles ({ms} ms); resuming from \
                 the actual position {actual} rad",
                code.map_or(String::new(), |c| format!(" (EMCY {c:#06X})"))
            ),
            None => tracing::info!(
                "{who}: drive node {node} on {spec}: operation enabled after {cycles} bus cycles \
                 ({ms} ms) at {actual} rad"
            ),
        }
    }

    /// The limiter and watchdog start from the drive's actual position; after a
    /// fault (`blend`), the realtime watchdog holds it and hands over to the
    /// controller's commands gradually.
    fn restart_from_actual(&mut self, blend: bool, set: &Settings) {
        let actual = self.axis.actual_rad();
        self.limiter.last = actual.filter(|a| a.is_finite());
        if set.mode != Mode::Realtime {
            return;
        }
        let mut w = Watchdog::new(set.safety, set.td, set.spring.0, set.spring.1);
        if let Some(a) = actual {
            w.seed(a);
            if blend {
                let m = self
                    .measured
                    .filter(|s| s.valid == 1)
                    .map(|s| (s.theta_w, s.theta_s));
                for _ in 0..=set.safety.watchdog_cycles {
                    w.target(None, m);
                }
            }
        }
        self.watchdog = Some(w);
    }

    /// The target of cycle `k`: servo command k through the watchdog and the
    /// limiter, or (realtime, none in) the watchdog's own; the actual position when
    /// the axis was enabled just now (`fresh`); the last target while it is not
    /// enabled (its RPDO is a bring-up frame then).
    fn target(&mut self, k: u64, fresh: bool, limited: &mut u64) -> f64 {
        let cmd = self.pending.filter(|c| c.stamp == k);
        if self.pending.is_some_and(|c| c.stamp <= k) {
            self.pending = None;
        }
        let last = self.axis.last_target_rad().unwrap_or(f64::NAN);
        if fresh {
            return self.axis.actual_rad().unwrap_or(last);
        }
        if !self.axis.is_enabled() {
            return last;
        }
        match cmd {
            Some(c) => self.command_target(&c, limited),
            None => self.watchdog_target(k).unwrap_or(last),
        }
    }

    /// The target of servo command `c` (watchdog handover and limiter applied).
    fn command_target(&mut self, c: &ServoCmd, limited: &mut u64) -> f64 {
        let wanted = match self.watchdog.as_mut() {
            Some(w) => {
                let was = w.mode();
                let t = w
                    .target(Some(c.theta_c), fresh_measurement(self.measured, c.stamp))
                    .unwrap_or(c.theta_c);
                if was == DriveMode::Watchdog {
                    let k = c.stamp;
                    tracing::warn!("{}: commands are back at cycle {k}: handing over", self.who);
                }
                t
            }
            None => c.theta_c,
        };
        let (target, was_limited) = self.limiter.apply(wanted);
        if was_limited && c.theta_c.is_finite() {
            *limited += 1;
            tracing::warn!("{}: command of cycle {} limited", self.who, c.stamp);
        }
        target
    }

    /// Realtime: the watchdog's target for cycle `k`, whose command did not come by
    /// its slot.
    fn watchdog_target(&mut self, k: u64) -> Option<f64> {
        let w = self.watchdog.as_mut()?;
        let was = w.mode();
        let t = w.target(None, fresh_measurement(self.measured, k))?;
        if w.mode() == DriveMode::Watchdog && was != DriveMode::Watchdog {
            tracing::warn!(
                "{}: no shaft command since cycle {}: the watchdog holds the tension",
                self.who,
                self.last_cmd.map_or("-".into(), |c| c.to_string())
            );
        }
        Some(self.limiter.apply(t).0)
    }
}

/// The bus load of the run's cycles, reported at the end.
#[derive(Default)]
struct LoadStats {
    cycles: u64,
    frames: u64,
    bits: u64,
    max_bits: u64,
}

struct Driver<'a> {
    svc: Service,
    ports: &'a [Ports],
    /// Lockstep: the commands (realtime's slot is a timed wake-up).
    commands: Armed<'a>,
    /// The bus, if it can wake a wait (a memory bus; SocketCAN is polled).
    bus_wait: Option<Armed<'a>>,
    link: Link,
    drives: Vec<Drive>,
    set: Settings,
    /// The last cycle sent.
    sent_for: Option<u64>,
    limited: u64,
    /// When the last bus cycle went out (CLOCK_MONOTONIC ns).
    last_bus_ns: u64,
    gate_late: bool,
    stats: LoadStats,
}

/// The drives of `winches` (node ids in the order of `on_bus`, every winch on bus
/// `spec`), and the other drives of the bus.
fn drives_of(
    dep: &Deployment,
    who: &str,
    winches: &[usize],
    on_bus: &[usize],
    spec: &str,
) -> Result<(Vec<Drive>, Vec<Other>), String> {
    let node_of = |i: usize| {
        let node = on_bus.iter().position(|&w| w == i).map_or(0, |p| p + 1);
        NodeId::new(node as u8).map_err(|e| format!("{spec}: {e}"))
    };
    let (d, td) = (&dep.servo_driver, dep.td());
    let scale = dep.position_scale()?;
    let mut drives = Vec::with_capacity(winches.len());
    for &i in winches {
        let limiter = Limiter::new(d.max_step.min(d.max_rate * td));
        drives.push(Drive::new(
            format!("{who}: winch {i}"),
            node_of(i)?,
            scale,
            td,
            limiter,
        ));
    }
    let mut others = Vec::new();
    for &w in on_bus.iter().filter(|w| !winches.contains(w)) {
        let node = node_of(w)?;
        others.push(Other {
            node,
            enabled: false,
            rpdo: false,
        });
    }
    Ok((drives, others))
}

/// Runs the driver of `group`'s CANopen bus, for every drive of its winches (node ids
/// in the winch order of the whole bus).
pub fn run(svc: Service, group: DriverGroup) -> Result<(), Fatal> {
    let dep = svc.deployment.clone();
    let who = group.label(dep.servo_driver.processes == DriverProcesses::PerWinch);
    let err = |e: String| Fatal(format!("{who}: {e}"));
    let Ok(DriveLink::CanOpen {
        bus: spec,
        winches: on_bus,
        ..
    }) = dep.drive_link(group.winches[0])
    else {
        return Err(err(format!("{}: not a CANopen bus", group.bus)));
    };
    let set = Settings::of(&dep);
    let bus = open_bus(&svc.node, &spec).map_err(&err)?;
    let waker = bus.waker();
    let ports = group
        .winches
        .iter()
        .map(|&i| Ports::open(&svc, i))
        .collect::<Result<Vec<_>, _>>()?;
    let (drives, others) =
        drives_of(&dep, &who, &group.winches, &on_bus, &spec.to_string()).map_err(&err)?;
    let (cmd_inputs, bus_inputs) = (Inputs::new().map_err(&err)?, Inputs::new().map_err(&err)?);
    let lockstep = ports.iter().filter(|_| set.mode == Mode::Lockstep);
    let commands = cmd_inputs
        .arm(lockstep.map(|p| p.cmds.listener()))
        .map_err(&err)?;
    let bus_wait = match &waker {
        Some(w) => Some(bus_inputs.arm([w.listener()]).map_err(&err)?),
        None => None,
    };
    let link = Link {
        bus,
        spec: spec.to_string(),
        who: who.clone(),
        producer: group.winches.contains(&on_bus[0]),
        gate: SyncGate {
            others,
            strict: set.mode == Mode::Lockstep,
            last_sync_ns: 0,
        },
        meter: BusLoadMeter::new(),
        n: 0,
    };
    let mut driver = Driver {
        svc,
        ports: &ports,
        commands,
        bus_wait,
        link,
        drives,
        set,
        sent_for: None,
        limited: 0,
        last_bus_ns: 0,
        gate_late: false,
        stats: LoadStats::default(),
    };
    // ready: fake-hardware, whose drives answer, starts after this
    driver.svc.beat(NO_STAMP, 0);
    driver.run()
}

impl Driver<'_> {
    fn run(&mut self) -> Result<(), Fatal> {
        self.bring_up(BRING_UP_NS)?;
        while !self.svc.stopping() && self.sent_for.is_none_or(|s| s < self.set.last_cycle) {
            let k = match self.set.mode {
                Mode::Lockstep => self.next_lockstep()?,
                Mode::Realtime => self.next_realtime()?,
            };
            if let Some(k) = k {
                self.cycle(k)?;
            }
        }
        self.report();
        Ok(())
    }

    /// Lockstep: the cycle whose servo commands are all in, once they are (a cycle
    /// the master gave up on is superseded by the next).
    fn next_lockstep(&mut self) -> Result<Option<u64>, Fatal> {
        let idle = self.idling();
        let timeout = match idle {
            true => Duration::from_secs_f64(self.set.td),
            false => Duration::from_millis(100),
        };
        self.svc.wait(&self.commands, timeout)?;
        self.take_in()?;
        if idle {
            self.idle()?;
        }
        let newest = self
            .drives
            .iter()
            .filter_map(|d| d.pending)
            .map(|c| c.stamp);
        Ok(newest.max().filter(|&k| self.all_in(k)))
    }

    /// Realtime: sleeps until the next bus slot; the newest cycle whose slot has come
    /// (a driver woken late skips the slots it slept through: its drives hold).
    fn next_realtime(&mut self) -> Result<Option<u64>, Fatal> {
        let next = self.sent_for.map_or(0, |s| s + 1);
        let phase = self.set.bus_phase;
        match (self.svc.newest_cycle(), next) {
            // the warm-up's cycles have no deadline (runtime::clock::WARMUP_CYCLES):
            // their commands are awaited, as in lockstep
            (Some(n), k) if is_warmup(k) && is_warmup(n) && n >= k => {
                self.take_in()?;
                if self.all_in(k) {
                    return Ok(Some(k));
                }
            }
            // before a warm-up cycle's tick, and before the schedule's first
            (n, k) if n.is_none_or(|n| n < k) && k <= WARMUP_CYCLES => {
                if self.idling() {
                    self.idle()?;
                }
            }
            _ => {
                if let Some(wait) = self.svc.until_phase(next, phase) {
                    self.svc.sleep_until(now_ns() + wait.as_nanos() as u64);
                }
                let k = self.svc.cycle_at_phase(phase).filter(|&k| k >= next);
                if k.is_some() {
                    self.take_in()?;
                }
                return Ok(k);
            }
        }
        self.svc.pause(FIRST_CYCLE_POLL);
        Ok(None)
    }

    /// Every winch's servo command `k` is in.
    fn all_in(&self, k: u64) -> bool {
        self.drives
            .iter()
            .all(|d| d.pending.is_some_and(|c| c.stamp == k))
    }

    /// Takes in the newest samples and the servo commands (those of cycles already
    /// sent are too late).
    fn take_in(&mut self) -> Result<(), Fatal> {
        let link = &self.link;
        for (d, p) in self.drives.iter_mut().zip(self.ports) {
            while let Some(s) = p.sensors.receive().map_err(|e| link.fail(e))? {
                d.measured = Some(s);
            }
            while let Some(c) = p.cmds.receive().map_err(|e| link.fail(e))? {
                d.last_cmd = Some(d.last_cmd.map_or(c.stamp, |l| l.max(c.stamp)));
                if self.sent_for.is_none_or(|s| c.stamp > s) {
                    d.pending = Some(c);
                }
            }
        }
        Ok(())
    }

    /// The bus cycle of control cycle `k` (see the module documentation).
    fn cycle(&mut self, k: u64) -> Result<(), Fatal> {
        // the TPDOs answering SYNC k−1 preceded the samples of cycle k: they are in
        self.link.drain(&mut self.drives)?;
        let n = self.link.n;
        for (d, p) in self.drives.iter_mut().zip(self.ports) {
            let link = &mut self.link;
            let fresh = d
                .watch(n, &self.set, &link.spec)
                .map_err(|e| link.fail(e))?;
            let a = &d.axis;
            p.state
                .send_quiet(&DriveState {
                    stamp: k,
                    theta_actual: a.actual_rad().unwrap_or(f64::NAN),
                    theta_target: a.last_target_rad().unwrap_or(f64::NAN),
                })
                .map_err(|e| link.fail(e))?;
            let target = d.target(k, fresh, &mut self.limited);
            if let Some(f) = d.axis.poll(n, target) {
                link.send(&f)?;
            }
        }
        if self.link.producer {
            self.gate(k)?;
            self.link.sync()?;
        }
        let load = self.link.end_cycle();
        let st = &mut self.stats;
        st.cycles += 1;
        st.frames += u64::from(load.frames);
        st.bits += load.bits;
        st.max_bits = st.max_bits.max(load.bits);
        let fraction = load.fraction(self.set.bitrate, self.set.rate_hz);
        for (d, p) in self.drives.iter().zip(self.ports) {
            let a = &d.axis;
            p.load
                .send_quiet(&BusLoadMsg {
                    stamp: k,
                    frames: load.frames,
                    bits: u32::try_from(load.bits).unwrap_or(u32::MAX),
                    load: fraction,
                    statusword: a.statusword().unwrap_or(0),
                    emcy: a.last_emcy().map_or(0, |e| e.code),
                    enabled: a.is_enabled() as u8,
                    _pad: [0; 3],
                })
                .map_err(|e| self.link.fail(e))?;
        }
        self.sent_for = Some(k);
        self.last_bus_ns = now_ns();
        self.svc.done(k, self.limited);
        Ok(())
    }

    /// A producer with other processes' drives on its bus waits for their RPDOs of
    /// cycle `k`: in lockstep every one, up to the lockstep timeout; in realtime
    /// those of enabled drives, up to half the rest of the cycle (cycle 0, which has
    /// no deadline, up to the lockstep timeout).
    fn gate(&mut self, k: u64) -> Result<(), Fatal> {
        if self.link.gate.others.is_empty() {
            return Ok(());
        }
        let patience = match self.set.mode {
            Mode::Realtime if !is_warmup(k) => {
                ((1.0 - self.set.bus_phase) * 0.5 * self.set.td * 1e9) as u64
            }
            // the warm-up's cycles have no deadline
            _ => self.set.lockstep_timeout_ns,
        };
        let until = now_ns() + patience;
        loop {
            self.link.drain(&mut self.drives)?;
            if self.link.gate.ready() || self.svc.stopping() {
                self.gate_late = false;
                return Ok(());
            }
            let now = now_ns();
            if now >= until {
                if !self.gate_late {
                    tracing::warn!(
                        "{}: {}: cycle {k}: not every drive's RPDO came: SYNC without it",
                        self.link.who,
                        self.link.spec
                    );
                    self.gate_late = true;
                }
                return Ok(());
            }
            self.wait_bus(Duration::from_nanos(until - now).min(Duration::from_millis(1)))?;
        }
    }

    /// Waits up to `left` for frames (SocketCAN: a short sleep).
    fn wait_bus(&mut self, left: Duration) -> Result<(), Fatal> {
        match &self.bus_wait {
            Some(w) => self.svc.wait(w, left),
            None => {
                self.svc.pause(left.min(Duration::from_micros(200)));
                Ok(())
            }
        }
    }

    /// Before the first cycle, a producer whose bus has other processes' drives still
    /// coming up: they need SYNCs for their TPDOs.
    fn idling(&self) -> bool {
        self.sent_for.is_none() && self.link.producer && !self.link.gate.all_enabled()
    }

    /// An idle bus cycle every other cycle time while [`Driver::idling`].
    fn idle(&mut self) -> Result<(), Fatal> {
        self.link.drain(&mut self.drives)?;
        let quiet = now_ns().saturating_sub(self.last_bus_ns) as f64 > 2e9 * self.set.td;
        if quiet && !self.link.gate.all_enabled() {
            self.step()?;
            self.last_bus_ns = now_ns();
        }
        Ok(())
    }

    /// One bus cycle of the bring-up (or idle): every axis's frame (an enabled axis
    /// holds its target), then the SYNC from the producer.
    fn step(&mut self) -> Result<(), Fatal> {
        let n = self.link.n;
        for d in &mut self.drives {
            let hold = d.axis.last_target_rad().unwrap_or(f64::NAN);
            if let Some(f) = d.axis.poll(n, hold) {
                self.link.send(&f)?;
            }
            d.replied = false;
        }
        if self.link.producer {
            self.link.sync()?;
        }
        self.link.end_cycle();
        Ok(())
    }

    /// Brings every axis up to operation enabled together (see the module
    /// documentation), within `budget_ns`.
    fn bring_up(&mut self, budget_ns: u64) -> Result<(), Fatal> {
        let start = now_ns();
        let first = self.link.n;
        let td_ns = (self.set.td * 1e9) as u64;
        let mut last_step = 0u64;
        self.drives.iter_mut().for_each(|d| d.begin(first));
        loop {
            if self.svc.stopping() {
                return Ok(());
            }
            self.link.drain(&mut self.drives)?;
            // commands are dropped, the newest samples kept
            self.take_in()?;
            let (n, link) = (self.link.n, &self.link);
            let (mut all, mut waiting, mut enabling) = (true, false, false);
            let any_enabled = self.drives.iter().any(|d| d.axis.is_enabled());
            for d in &mut self.drives {
                if d.axis.is_faulted() && d.saw_fault.is_none() {
                    d.saw_fault = Some(d.axis.last_emcy().map(|e| e.code));
                }
                d.pending = None;
                d.retry(n, &link.spec).map_err(|e| link.fail(e))?;
                if !d.axis.is_enabled() {
                    all = false;
                    waiting |= !d.replied;
                    enabling |= !d.replied && d.axis.phase() == Phase::Enabling;
                }
            }
            if all {
                break;
            }
            let now = now_ns();
            if now.saturating_sub(start) > budget_ns {
                return Err(self.not_enabled(budget_ns));
            }
            // an enabled drive needs its cycle (its RPDO watchdog runs)
            let patience = match enabling && !any_enabled {
                true => ENABLE_PATIENCE_NS,
                false => td_ns,
            };
            let since = now.saturating_sub(last_step);
            if !waiting || since >= patience {
                self.step()?;
                last_step = now;
                continue;
            }
            let left = (patience - since).clamp(200_000, td_ns.max(200_000));
            self.wait_bus(Duration::from_nanos(left))?;
        }
        let n = self.link.n;
        for d in &mut self.drives {
            // the controlword walk's last RPDO carried the actual position, which the
            // drive latched on entering operation enabled: the axis's first enabled
            // RPDO (the same position again) is not needed
            let hold = d.axis.last_target_rad().unwrap_or(f64::NAN);
            let _ = d.axis.poll(n, hold);
            d.enabled(n, &self.set, &self.link.spec);
        }
        self.last_bus_ns = now_ns();
        Ok(())
    }

    /// The bring-up's failure: the drives not enabled in time, on one line.
    fn not_enabled(&self, budget_ns: u64) -> Fatal {
        let late: Vec<String> = self
            .drives
            .iter()
            .filter(|d| !d.axis.is_enabled())
            .map(|d| {
                format!(
                    "drive node {} (phase {:?}, state {:?})",
                    d.node,
                    d.axis.phase(),
                    d.axis.drive_state()
                )
            })
            .collect();
        self.link.fail(format!(
            "{}: {} not operation enabled within {} s",
            self.link.spec,
            late.join(", "),
            budget_ns / 1_000_000_000
        ))
    }

    /// The run's bus load, on one line.
    fn report(&self) {
        let st = &self.stats;
        if st.cycles == 0 {
            return;
        }
        let mean = st.bits as f64 / st.cycles as f64;
        let pct = |bits: f64| bits * self.set.rate_hz / f64::from(self.set.bitrate.max(1)) * 100.0;
        tracing::info!(
            "{}: {}: {} cycles, {:.2} frames and {mean:.1} bits per cycle ({:.2} % of {} kbit/s; \
             busiest cycle {} bits, {:.2} %)",
            self.link.who,
            self.link.spec,
            st.cycles,
            st.frames as f64 / st.cycles as f64,
            pct(mean),
            self.set.bitrate / 1000,
            st.max_bits,
            pct(st.max_bits as f64)
        );
    }
}

/// What an EMCY error code means, in a few words.
fn emcy_meaning(code: u16) -> &'static str {
    match code {
        canopen::emcy::NO_ERROR => "error reset",
        canopen::emcy::COMMUNICATION => "communication",
        canopen::emcy::HEARTBEAT_ERROR => "heartbeat error",
        canopen::emcy::RPDO_TIMEOUT => "RPDO timeout",
        canopen::emcy::FOLLOWING_ERROR => "following error",
        _ => "drive error",
    }
}
