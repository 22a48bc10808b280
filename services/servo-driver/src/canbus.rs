//! The driver on a CANopen bus (CiA 402, cyclic synchronous position mode): one
//! [`canopen::Axis`] for this winch's drive, in-memory (`memory:NAME`) or SocketCAN.
//!
//! * Bring-up, at start and whenever the axis fails (a lost heartbeat, a rebooted
//!   drive): NMT reset, SDO configuration, NMT start and the controlword walk (a
//!   fault reset first when the drive is in Fault, as after this driver was killed).
//!   A bring-up step goes out when the drive answered the one before (or after a
//!   cycle time without an answer; 100 ms while enabling), each with a SYNC from the
//!   SYNC producer. The first target after the enable is the actual position, and
//!   the limiter (and, in realtime, the watchdog, which then blends over to the
//!   controller) starts from it: the shaft does not jump.
//! * Cycle k (the controller's servo command k, or in realtime the watchdog's cycle
//!   when that command is missing): read the bus (the TPDO answering SYNC k−1 is in:
//!   it was sent before the sample that led to command k), report `servo_state` k
//!   (actual position from the TPDO, the target latched at SYNC k−1), send the RPDO
//!   with the target, then — the SYNC producer, node 1 of the bus — the SYNC: in
//!   lockstep once every other enabled drive's RPDO of the cycle is on the bus (or the
//!   lockstep timeout passed), in realtime at once. Then `bus_load` k.
//! * A drive that leaves operation enabled is walked back through the state machine;
//!   EMCY, fault and heartbeat loss are warned once per transition.

use crate::direct::fresh_measurement;
use crate::limiter::Limiter;
use canopen::pdo::Tpdo1;
use canopen::{
    decode_statusword, sync_frame, Axis, AxisConfig, AxisError, BusLoadMeter, BusSpec, CanFrame,
    Cob, CycleLoad, NmtState, NodeId, Phase, State,
};
use control::{DriveMode, SafetyConfig, Watchdog};
use msgs::{topic, BusLoadMsg, DriveState, Sensor, ServoCmd, NO_STAMP};
use runtime::can::{open_bus, CanPort};
use runtime::clock::now_ns;
use runtime::{Armed, Fatal, Inputs, Mode, Pub, Service, Sub};
use std::time::Duration;

/// How long the first bring-up may wait for the drive (fake-hardware starts after
/// this driver is ready) [ns].
const FIRST_BRING_UP_NS: u64 = 60_000_000_000;
/// How long a later bring-up may take [ns].
const BRING_UP_NS: u64 = 10_000_000_000;
/// While enabling, how long a step waits for the drive's TPDO [ns].
const ENABLE_PATIENCE_NS: u64 = 100_000_000;
/// Bring-up failures (other than a missing drive) before the driver gives up.
const MAX_ATTEMPTS: u32 = 3;

/// The other drives of the bus, as the SYNC producer sees them.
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
    /// Every enabled drive's RPDO since the last SYNC is on the bus.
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

/// This driver's port on the bus and its axis.
struct Link {
    bus: Box<dyn CanPort>,
    spec: String,
    who: String,
    axis: Axis,
    node: NodeId,
    producer: bool,
    gate: SyncGate,
    meter: BusLoadMeter,
    /// Bus cycles so far: the axis's clock.
    n: u64,
    /// The drive answered since the last bus cycle (SDO, TPDO, boot-up).
    replied: bool,
}

impl Link {
    fn fail(&self, e: impl std::fmt::Display) -> Fatal {
        Fatal(format!("{}: {e}", self.who))
    }

    fn drain(&mut self) -> Result<(), Fatal> {
        while let Some((f, sent)) = self.bus.recv_sent().map_err(|e| self.fail(e))? {
            self.meter.record(&f);
            self.axis.on_frame(&f, self.n);
            self.gate.on_frame(&f, sent);
            let node = self.node;
            match f.cob() {
                Cob::Tpdo1(n) | Cob::SdoTx(n) if n == node => self.replied = true,
                Cob::Heartbeat(n) if n == node && f.payload() == [NmtState::Initialising as u8] => {
                    self.replied = true
                }
                _ => {}
            }
        }
        Ok(())
    }

    fn send(&mut self, f: &CanFrame) -> Result<(), Fatal> {
        self.bus.send(f).map_err(|e| self.fail(e))?;
        self.meter.record(f);
        Ok(())
    }

    /// The axis's frame of this bus cycle (bring-up or RPDO with `target`).
    fn poll(&mut self, target: f64) -> Result<(), Fatal> {
        if let Some(f) = self.axis.poll(self.n, target) {
            self.send(&f)?;
        }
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
        self.replied = false;
        self.meter.take()
    }
}

/// What the driver remembers of the drive, to warn once per transition.
#[derive(Default)]
struct Seen {
    emcy: u64,
    faulted: bool,
    enabled: bool,
    gate_late: bool,
}

struct Driver<'a> {
    svc: Service,
    inputs: Armed<'a>,
    cmds: &'a Sub<ServoCmd>,
    sensors: &'a Sub<Sensor>,
    state: Pub<DriveState>,
    load: Pub<BusLoadMsg>,
    link: Link,
    mode: Mode,
    td: f64,
    rate_hz: f64,
    bitrate: u32,
    lockstep_timeout_ns: u64,
    limiter: Limiter,
    safety: SafetyConfig,
    spring: (f64, f64),
    watchdog: Option<Watchdog>,
    measured: Option<Sensor>,
    last_cmd: Option<u64>,
    last_sent: Option<u64>,
    last_cycle_ns: u64,
    first_sensor: Option<u64>,
    limited: u64,
    seen: Seen,
    stats: LoadStats,
}

/// The bus load of the run's cycles, reported at the end.
#[derive(Default)]
struct LoadStats {
    cycles: u64,
    frames: u64,
    bits: u64,
    max_bits: u64,
}

/// Runs the driver of winch `i` as node `node` of bus `spec`, shared with
/// `winches` (in node order).
pub fn run(
    svc: Service,
    i: usize,
    spec: BusSpec,
    node: u8,
    winches: Vec<usize>,
) -> Result<(), Fatal> {
    let who = format!("servo-driver: winch {i}");
    let fail = |e: String| Fatal(format!("{who}: {e}"));
    let dep = svc.deployment.clone();
    let td = dep.td();
    let node_id = NodeId::new(node).map_err(|e| fail(format!("{spec}: {e}")))?;
    let scale = dep.position_scale().map_err(&fail)?;
    let bus = open_bus(&svc.node, &spec).map_err(&fail)?;
    let waker = bus.waker();
    let cmds = svc.subscriber::<ServoCmd>(&topic::winch(i, topic::SERVO_CMD))?;
    let sensors = svc.subscriber::<Sensor>(&topic::winch(i, topic::SENSOR))?;
    let state = svc.publisher::<DriveState>(&topic::winch(i, topic::SERVO_STATE))?;
    let load = svc.publisher::<BusLoadMsg>(&topic::winch(i, topic::BUS_LOAD))?;
    let inputs = Inputs::new().map_err(&fail)?;
    let mut listeners = vec![cmds.listener(), sensors.listener()];
    if let Some(w) = &waker {
        listeners.push(w.listener());
    }
    let inputs = inputs.arm(listeners).map_err(&fail)?;

    let cycle_us = ((td * 1e6).round() as u32).max(1);
    let mut cfg = AxisConfig::new(node_id, scale, cycle_us);
    // generous: a shared machine may stall a process for a while
    cfg.boot_timeout_ms = 2000;
    cfg.sdo_timeout_ms = 500;
    cfg.enable_timeout_ms = 2000;
    let others = winches
        .iter()
        .enumerate()
        .filter(|&(_, &w)| w != i)
        .filter_map(|(j, _)| NodeId::new(j as u8 + 1).ok())
        .map(|node| Other {
            node,
            enabled: false,
            rpdo: false,
        })
        .collect();
    let d = &dep.servo_driver;
    let mode = dep.deployment.mode;
    let offline = dep.scenario().estimator.offline;
    let mut driver = Driver {
        inputs,
        cmds: &cmds,
        sensors: &sensors,
        state,
        load,
        link: Link {
            bus,
            spec: spec.to_string(),
            who: who.clone(),
            axis: Axis::new(cfg),
            node: node_id,
            producer: node == 1,
            gate: SyncGate {
                others,
                strict: dep.deployment.mode == Mode::Lockstep,
                last_sync_ns: 0,
            },
            meter: BusLoadMeter::new(),
            n: 0,
            replied: false,
        },
        mode,
        td,
        rate_hz: dep.deployment.rate_hz,
        bitrate: d.bitrate,
        lockstep_timeout_ns: dep.deployment.lockstep_timeout_ms * 1_000_000,
        limiter: Limiter::new(d.max_step.min(d.max_rate * td)),
        safety: dep.safety,
        spring: (offline.k_theta_r, offline.theta_0),
        watchdog: None,
        measured: None,
        last_cmd: None,
        last_sent: None,
        last_cycle_ns: 0,
        first_sensor: None,
        limited: 0,
        seen: Seen::default(),
        stats: LoadStats::default(),
        svc,
    };
    // ready: fake-hardware, whose drive answers, starts after this
    driver.svc.beat(NO_STAMP, 0);
    driver.run(dep.total_cycles().saturating_sub(1))
}

impl Driver<'_> {
    fn fail(&self, e: impl std::fmt::Display) -> Fatal {
        self.link.fail(e)
    }

    fn run(&mut self, last_cycle: u64) -> Result<(), Fatal> {
        self.bring_up(FIRST_BRING_UP_NS)?;
        let mut done = false;
        while !self.svc.stopping() && !done {
            let idle = self.link.producer && !self.link.gate.all_enabled();
            let timeout = if idle {
                Duration::from_secs_f64(self.td)
            } else {
                Duration::from_millis(100)
            };
            self.svc.wait(&self.inputs, timeout)?;
            let mut samples = Vec::new();
            while let Some(s) = self.sensors.receive().map_err(|e| self.fail(e))? {
                samples.push(s);
            }
            self.link.drain()?;
            self.watch_axis();
            if let Some(e) = self.link.axis.error() {
                tracing::warn!(
                    "{}: {}: {e}: bringing the drive up again",
                    self.link.who,
                    self.link.spec
                );
                self.bring_up(BRING_UP_NS)?;
                continue;
            }
            let mut newest: Option<u64> = None;
            for s in samples {
                self.first_sensor.get_or_insert(s.stamp);
                newest = Some(s.stamp);
                self.measured = Some(s);
            }
            while let Some(c) = self.cmds.receive().map_err(|e| self.fail(e))? {
                self.last_cmd = Some(self.last_cmd.map_or(c.stamp, |l| l.max(c.stamp)));
                if self.last_sent.is_some_and(|s| s >= c.stamp) {
                    continue; // too late: the watchdog's target of that cycle is out
                }
                let target = self.command_target(&c);
                self.cycle(c.stamp, target)?;
                done |= c.stamp >= last_cycle;
                self.svc.done(c.stamp, self.limited);
            }
            if let Some(k) = newest {
                if let Some(target) = self.watchdog_target(k) {
                    self.cycle(k, target)?;
                    done |= k >= last_cycle;
                    self.svc.done(k, self.limited);
                }
            }
            // lockstep: only before cycle 0 (a slow cycle is not an idle bus)
            let may_idle = self.mode == Mode::Realtime || self.first_sensor.is_none();
            if idle
                && may_idle
                && now_ns().saturating_sub(self.last_cycle_ns) as f64 > 2e9 * self.td
            {
                // another drive is still coming up: it needs SYNCs for its TPDOs
                let hold = self.link.axis.last_target_rad().unwrap_or(f64::NAN);
                self.link.poll(hold)?;
                self.link.sync()?;
                self.link.end_cycle();
                self.last_cycle_ns = now_ns();
            }
        }
        let st = &self.stats;
        if st.cycles > 0 {
            let mean = st.bits as f64 / st.cycles as f64;
            let pct = |bits: f64| bits * self.rate_hz / f64::from(self.bitrate.max(1)) * 100.0;
            tracing::info!(
                "{}: {}: {} cycles, {:.2} frames and {mean:.1} bits per cycle ({:.2} % of {} kbit/s; \
                 busiest cycle {} bits, {:.2} %)",
                self.link.who,
                self.link.spec,
                st.cycles,
                st.frames as f64 / st.cycles as f64,
                pct(mean),
                self.bitrate / 1000,
                st.max_bits,
                pct(st.max_bits as f64)
            );
        }
        Ok(())
    }

    /// The target of servo command `c` (watchdog handover and limiter applied).
    fn command_target(&mut self, c: &ServoCmd) -> f64 {
        let wanted = match self.watchdog.as_mut() {
            Some(w) => {
                let was = w.mode();
                let t = w
                    .target(Some(c.theta_c), fresh_measurement(self.measured, c.stamp))
                    .unwrap_or(c.theta_c);
                if was == DriveMode::Watchdog {
                    tracing::warn!(
                        "{}: commands are back at cycle {}: handing over",
                        self.link.who,
                        c.stamp
                    );
                }
                t
            }
            None => c.theta_c,
        };
        let (target, was_limited) = self.limiter.apply(wanted);
        if was_limited && c.theta_c.is_finite() {
            self.limited += 1;
            tracing::warn!("{}: command of cycle {} limited", self.link.who, c.stamp);
        }
        target
    }

    /// Realtime: the watchdog's target for cycle `k` (sample `k` came) when the
    /// command of the cycle before did not.
    fn watchdog_target(&mut self, k: u64) -> Option<f64> {
        let w = self.watchdog.as_mut()?;
        let expected = self
            .last_cmd
            .or_else(|| self.first_sensor.map(|s| s.saturating_sub(1)))?;
        if expected + 1 >= k || self.last_sent.is_some_and(|s| s >= k) {
            return None;
        }
        let was = w.mode();
        let t = w.target(None, fresh_measurement(self.measured, k))?;
        if w.mode() == DriveMode::Watchdog && was != DriveMode::Watchdog {
            tracing::warn!(
                "{}: no shaft command since cycle {}: the watchdog holds the tension",
                self.link.who,
                self.last_cmd.map_or("-".into(), |c| c.to_string())
            );
        }
        Some(self.limiter.apply(t).0)
    }

    /// One bus cycle for control cycle `k` with `target`.
    fn cycle(&mut self, k: u64, target: f64) -> Result<(), Fatal> {
        // the TPDO answering SYNC k−1 preceded the sample of cycle k: it is in
        self.link.drain()?;
        let target = if self.watch_axis() {
            // enabled again just now: this RPDO repeats the actual position
            self.link.axis.actual_rad().unwrap_or(target)
        } else {
            target
        };
        let a = &self.link.axis;
        self.state
            .send(&DriveState {
                stamp: k,
                theta_actual: a.actual_rad().unwrap_or(f64::NAN),
                theta_target: a.last_target_rad().unwrap_or(f64::NAN),
            })
            .map_err(|e| self.fail(e))?;
        self.link.poll(target)?;
        if self.link.producer {
            if self.mode == Mode::Lockstep {
                self.wait_for_rpdos(k)?;
            }
            self.link.sync()?;
        }
        let load = self.link.end_cycle();
        let st = &mut self.stats;
        st.cycles += 1;
        st.frames += u64::from(load.frames);
        st.bits += load.bits;
        st.max_bits = st.max_bits.max(load.bits);
        let a = &self.link.axis;
        self.load
            .send(&BusLoadMsg {
                stamp: k,
                frames: load.frames,
                bits: u32::try_from(load.bits).unwrap_or(u32::MAX),
                load: load.fraction(self.bitrate, self.rate_hz),
                statusword: a.statusword().unwrap_or(0),
                emcy: a.last_emcy().map_or(0, |e| e.code),
                enabled: a.is_enabled() as u8,
                _pad: [0; 3],
            })
            .map_err(|e| self.fail(e))?;
        self.last_sent = Some(k);
        self.last_cycle_ns = now_ns();
        Ok(())
    }

    /// Lockstep SYNC producer: waits for the RPDO of every other enabled drive.
    fn wait_for_rpdos(&mut self, k: u64) -> Result<(), Fatal> {
        let until = now_ns() + self.lockstep_timeout_ns;
        while !self.link.gate.ready() && !self.svc.stopping() {
            let now = now_ns();
            if now >= until {
                if !self.seen.gate_late {
                    tracing::warn!(
                        "{}: {}: cycle {k}: not every drive's RPDO came: SYNC without it",
                        self.link.who,
                        self.link.spec
                    );
                    self.seen.gate_late = true;
                }
                return Ok(());
            }
            let left = Duration::from_nanos(until - now).min(Duration::from_millis(1));
            self.svc.wait(&self.inputs, left)?;
            self.link.drain()?;
        }
        self.seen.gate_late = false;
        Ok(())
    }

    /// Warns of EMCY, fault and state transitions; walks a drive that left operation
    /// enabled back; returns whether the axis was enabled just now (the limiter and
    /// watchdog start again from the actual position).
    fn watch_axis(&mut self) -> bool {
        let who = &self.link.who;
        let node = self.link.node;
        let a = &self.link.axis;
        if a.emcy_count() != self.seen.emcy {
            self.seen.emcy = a.emcy_count();
            if let Some(e) = a.last_emcy() {
                tracing::warn!(
                    "{who}: drive node {node}: EMCY {:#06X} ({})",
                    e.code,
                    emcy_meaning(e.code)
                );
            }
        }
        let faulted = a.is_faulted();
        if faulted && !self.seen.faulted {
            tracing::warn!(
                "{who}: drive node {node} is in {:?}",
                a.drive_state().unwrap_or(State::Fault)
            );
        }
        self.seen.faulted = faulted;
        if a.phase() == Phase::Disabled {
            tracing::warn!(
                "{who}: drive node {node} left operation enabled ({:?}): enabling it again",
                a.drive_state()
            );
            self.link.axis.enable(self.link.n);
        }
        let enabled = self.link.axis.is_enabled();
        let fresh = enabled && !self.seen.enabled;
        self.seen.enabled = enabled;
        if fresh {
            self.restart_from_actual(false);
        }
        fresh
    }

    /// The limiter and watchdog start from the drive's actual position; after a
    /// fault (`blend`), the realtime watchdog holds it and hands over to the
    /// controller's commands gradually.
    fn restart_from_actual(&mut self, blend: bool) {
        let actual = self.link.axis.actual_rad();
        self.limiter.last = actual.filter(|a| a.is_finite());
        if self.mode != Mode::Realtime {
            return;
        }
        let mut w = Watchdog::new(self.safety, self.td, self.spring.0, self.spring.1);
        if let Some(a) = actual {
            w.seed(a);
            if blend {
                let m = self
                    .measured
                    .filter(|s| s.valid == 1)
                    .map(|s| (s.theta_w, s.theta_s));
                for _ in 0..=self.safety.watchdog_cycles {
                    w.target(None, m);
                }
            }
        }
        self.watchdog = Some(w);
    }

    /// Drops commands, keeps the newest sample (while bringing up).
    fn drain_inputs(&mut self) -> Result<(), Fatal> {
        while let Some(s) = self.sensors.receive().map_err(|e| self.fail(e))? {
            self.measured = Some(s);
        }
        while let Some(c) = self.cmds.receive().map_err(|e| self.fail(e))? {
            self.last_cmd = Some(self.last_cmd.map_or(c.stamp, |l| l.max(c.stamp)));
        }
        Ok(())
    }

    /// Brings the drive up to operation enabled (see the module documentation).
    fn bring_up(&mut self, budget_ns: u64) -> Result<(), Fatal> {
        let start = now_ns();
        let first = self.link.n;
        let mut attempts = 0;
        let mut told_waiting = false;
        let mut saw_fault = None;
        let mut last_step = 0u64;
        let td_ns = (self.td * 1e9) as u64;
        self.link.axis.start(self.link.n);
        self.seen.enabled = false;
        loop {
            if self.svc.stopping() {
                return Ok(());
            }
            self.link.drain()?;
            self.drain_inputs()?;
            let a = &self.link.axis;
            if a.is_faulted() && saw_fault.is_none() {
                saw_fault = Some(a.last_emcy().map(|e| e.code));
            }
            if a.is_enabled() {
                break;
            }
            let now = now_ns();
            if let Some(e) = a.error() {
                if matches!(e, AxisError::BootTimeout { .. }) {
                    if !told_waiting {
                        tracing::warn!(
                            "{}: {}: waiting for drive node {}: {e}",
                            self.link.who,
                            self.link.spec,
                            self.link.node
                        );
                        told_waiting = true;
                    }
                } else {
                    attempts += 1;
                    if attempts >= MAX_ATTEMPTS {
                        return Err(self.fail(format!("{}: {e}", self.link.spec)));
                    }
                    tracing::warn!("{}: {}: {e}; again", self.link.who, self.link.spec);
                }
                self.link.axis.start(self.link.n);
            }
            if now.saturating_sub(start) > budget_ns {
                return Err(self.fail(format!(
                    "{}: drive node {} not operation enabled within {} s (phase {:?}, state {:?})",
                    self.link.spec,
                    self.link.node,
                    budget_ns / 1_000_000_000,
                    self.link.axis.phase(),
                    self.link.axis.drive_state()
                )));
            }
            let patience = if self.link.axis.phase() == Phase::Enabling {
                ENABLE_PATIENCE_NS
            } else {
                td_ns
            };
            let since = now.saturating_sub(last_step);
            if self.link.replied || since >= patience {
                self.link.poll(f64::NAN)?;
                if self.link.producer {
                    self.link.sync()?;
                }
                self.link.end_cycle();
                last_step = now;
                continue;
            }
            let left = Duration::from_nanos((patience - since).clamp(200_000, td_ns.max(200_000)));
            self.svc.wait(&self.inputs, left)?;
        }
        // the controlword walk's last RPDO carried the actual position, which the
        // drive latched on entering operation enabled: the axis's first enabled RPDO
        // (the same position again) is not needed
        let _ = self.link.axis.poll(self.link.n, f64::NAN);
        self.seen.enabled = true;
        self.seen.faulted = self.link.axis.is_faulted();
        self.seen.emcy = self.link.axis.emcy_count();
        self.restart_from_actual(saw_fault.is_some());
        self.first_sensor = None;
        self.last_cycle_ns = now_ns();
        let cycles = self.link.n - first;
        let actual = self.link.axis.actual_rad().unwrap_or(f64::NAN);
        match saw_fault {
            Some(code) => tracing::warn!(
                "{}: drive node {} was in Fault{}: fault reset, operation enabled again through \
                 the state machine after {cycles} bus cycles; resuming from the actual position \
                 {actual} rad",
                self.link.who,
                self.link.node,
                code.map_or(String::new(), |c| format!(" (EMCY {c:#06X})"))
            ),
            None => tracing::info!(
                "{}: drive node {} on {}: operation enabled after {cycles} bus cycles at {actual} rad",
                self.link.who,
                self.link.node,
                self.link.spec
            ),
        }
        Ok(())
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
