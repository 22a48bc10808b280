//! The deployment file every service reads: what runs, at which rate, for how long,
//! and the world fake-hardware simulates.

use crate::supervision::SupervisorSection;
use control::{ControllerKind, DelayMode};
use physics::{Configuration, EeTrajectory, ForceTrajectory};
use serde::{Deserialize, Serialize};
use sim::paper::{driver_offset, scenario};
use sim::Scenario;
use std::path::Path;

/// Why a deployment file cannot be used: one line naming the file and the key.
#[derive(Debug, thiserror::Error)]
pub enum DeploymentError {
    /// The file cannot be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not valid TOML for a deployment.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's message (line, column and key).
        message: String,
    },
    /// A value is out of range.
    #[error("{path}: key `{key}`: {reason}")]
    Invalid {
        /// The file.
        path: String,
        /// The key.
        key: String,
        /// What is wrong.
        reason: String,
    },
}

/// A TOML error as one line: `FILE: line L, column C: message`, placed in `text`.
fn parse_error(origin: &str, text: &str, e: &toml::de::Error) -> DeploymentError {
    let at = e.span().map(|span| {
        let before = &text[..span.start.min(text.len())];
        let line = before.matches('\n').count() + 1;
        let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
        format!("line {line}, column {column}: ")
    });
    DeploymentError::Parse {
        path: origin.to_string(),
        message: format!(
            "{}{}",
            at.unwrap_or_default(),
            e.message().replace('\n', " ").trim()
        ),
    }
}

/// The longest run a deployment may ask for [s]: a week (a longer campaign is
/// several runs; the run's result is computed from every cycle of its log).
pub const MAX_DURATION_S: f64 = 7.0 * 24.0 * 3600.0;

/// The fewest cycles a run may have (the warm-up and a few more).
pub const MIN_CYCLES: u64 = 10;

/// The shortest lockstep timeout [ms]: below it a loaded machine's slow cycle is
/// counted as missed.
pub const MIN_LOCKSTEP_TIMEOUT_MS: u64 = 100;

/// The longest prediction horizon τ_pred [s] (the paper's is 13.5 ms; a horizon of
/// a second extrapolates the cubic far past any data it fits).
pub const MAX_TAU_PRED_S: f64 = 1.0;

/// Lockstep (fake-hardware is the master, bit-for-bit repeatable) or realtime.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Cycle k+1 starts when every output of cycle k has arrived.
    Lockstep,
    /// Paced by the wall clock.
    Realtime,
}

impl Mode {
    /// The mode's name.
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Lockstep => "lockstep",
            Mode::Realtime => "realtime",
        }
    }
}

/// `[deployment]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeploymentSection {
    /// Name for logs and reports.
    pub name: String,
    /// Lockstep or realtime.
    pub mode: Mode,
    /// Control rate [Hz].
    pub rate_hz: f64,
    /// Run length [s].
    pub duration_s: f64,
    /// Seed of every random source.
    pub seed: u64,
    /// Wire protocol version; must equal msgs::PROTOCOL_VERSION.
    pub protocol: u32,
    /// Lockstep: how long the master waits for a cycle's outputs before it counts a
    /// miss and goes on [ms].
    #[serde(default = "default_lockstep_timeout_ms")]
    pub lockstep_timeout_ms: u64,
    /// Lockstep: at most this many simulated seconds per wall second (to watch a run
    /// with `winch top`, or to hot-swap during it); absent, as fast as it goes.
    #[serde(default)]
    pub lockstep_pace: Option<f64>,
}

fn default_lockstep_timeout_ms() -> u64 {
    10_000
}

/// The simulated world's presets (the paper's rig, section II-D).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WorldPreset {
    /// Configuration 2, Table 2's fast trajectory.
    PaperFast,
    /// Configuration 2, Table 2's sweeping trajectory.
    PaperSweep,
    /// Configuration 1 (fixed end effector).
    PaperFixed,
    /// The lab: a floating model in the plane held by several winches' cables,
    /// `[platform]`, `[waves]`, `[[winch]]`, `[mooring]`, `[allocation]`.
    MooredPlatform,
}

/// Target force shapes of Table 2b.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ForceShape {
    /// Constant `f_c`.
    Constant,
    /// 9 + 7 sin(2πt/10).
    Harmonic,
    /// 8 + 2 sin(2πt/T_c), T_c sweeping.
    Sweeping,
}

/// `[world]`: what fake-hardware simulates and the outer loop targets.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldSection {
    /// The rig and trajectory.
    pub preset: WorldPreset,
    /// The target force shape (the paper's rig).
    #[serde(default = "default_force")]
    pub force: ForceShape,
    /// Moored platform: the number of winches when no `[[winch]]` lists them (they
    /// are then spread evenly round the model, 4 at the corners of a 4 m square).
    #[serde(default)]
    pub winches: Option<usize>,
    /// Constant target force [N] (with `force = "constant"`).
    #[serde(default = "default_f_c")]
    pub f_c: f64,
    /// DAQ sample rate [Hz]; the control period must be a whole number of DAQ
    /// samples (1200 Hz, the paper's, suits 200 Hz; 2000 Hz suits 1 kHz). The
    /// simulation steps at twice this rate.
    #[serde(default = "default_daq_rate")]
    pub daq_rate_hz: f64,
}

fn default_force() -> ForceShape {
    ForceShape::Constant
}

fn default_daq_rate() -> f64 {
    1200.0
}

fn default_f_c() -> f64 {
    8.0
}

/// `[estimator]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorSection {
    /// Fixed prediction horizon τ_pred [s]; absent with `adaptive_delay`.
    #[serde(default)]
    pub tau_pred: f64,
    /// Use the adaptive delay law (20).
    #[serde(default)]
    pub adaptive_delay: bool,
    /// Online windowed spring estimation (IV-C1).
    #[serde(default)]
    pub spring_estimation: bool,
    /// Offline β_m = [β0 β_sin β_cos β_sgn] [N].
    #[serde(default)]
    pub beta_m: [f64; 4],
}

/// `[controller]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSection {
    /// eq7, eq17 or eq21.
    pub kind: ControllerKind,
    /// Width μ of sat(θ̇w/μ) [rad/s].
    #[serde(default = "default_mu")]
    pub mu: f64,
}

fn default_mu() -> f64 {
    sim::paper::MU
}

/// `[servo_driver]`: what the driver lets through to the drive, and the bus.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriverSection {
    /// Largest step of θ_c between two cycles [rad].
    pub max_step: f64,
    /// Largest rate of θ_c [rad/s].
    pub max_rate: f64,
    /// The servo bus: `"direct"` (fake-hardware's typed drive messages, no
    /// protocol), `"memory:NAME"` (CANopen CiA 402 on an in-memory bus between
    /// processes) or `"socketcan:IFACE"`; one for every winch, or a list with one
    /// per winch. Drives on one bus get node ids 1, 2, … in winch order.
    #[serde(default)]
    pub bus: BusChoice,
    /// CAN bit rate [bit/s].
    #[serde(default = "default_bitrate")]
    pub bitrate: u32,
    /// Drive encoder counts per motor revolution (default: the simulated motor
    /// encoder's resolution).
    #[serde(default)]
    pub counts_per_rev: Option<u32>,
    /// Motor revolutions per shaft revolution.
    #[serde(default = "default_gear")]
    pub gear_ratio: f64,
    /// One driver process per bus (the lab's shape: a master drives every axis on
    /// its bus with one SYNC) or one per winch.
    #[serde(default)]
    pub processes: DriverProcesses,
}

/// `servo_driver.processes`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DriverProcesses {
    /// One servo-driver process per bus, for every winch on it.
    #[default]
    PerBus,
    /// One servo-driver process per winch.
    PerWinch,
}

/// One servo-driver process: the bus it is on and the winches whose drives it
/// drives there (in node order).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DriverGroup {
    /// The bus as written in the file (`direct`, `direct:NAME`, `memory:NAME`, …).
    pub bus: String,
    /// Its winches.
    pub winches: Vec<usize>,
}

impl DriverGroup {
    /// The gate its winches' controllers pass with each command
    /// ([`crate::bell::Bell::arrive`]): its driver wakes once a cycle's commands
    /// are all in, not once a command. Named by its first winch (groups do not
    /// share winches).
    pub fn gate(&self) -> String {
        format!("gate/{}", self.winches.first().copied().unwrap_or(0))
    }

    /// The process's label: `servo-driver[BUS]` per bus, `servo-driver[i]` per winch.
    pub fn label(&self, per_winch: bool) -> String {
        match (per_winch, self.winches.as_slice()) {
            (true, [w]) => format!("servo-driver[{w}]"),
            _ => format!("servo-driver[{}]", self.bus),
        }
    }
}

fn default_bitrate() -> u32 {
    1_000_000
}

fn default_gear() -> f64 {
    1.0
}

/// `servo_driver.bus`: one bus for all winches or one per winch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum BusChoice {
    /// Every winch on this bus.
    All(String),
    /// Winch i on entry i.
    PerWinch(Vec<String>),
}

impl Default for BusChoice {
    fn default() -> Self {
        BusChoice::All("direct".into())
    }
}

/// Where one winch's drive is.
#[derive(Clone, Debug, PartialEq)]
pub enum DriveLink {
    /// fake-hardware's typed drive messages.
    Direct,
    /// CANopen: the bus and this drive's node id on it.
    CanOpen {
        /// The bus.
        bus: canopen::BusSpec,
        /// The bus as written in the file (its key for processes sharing it).
        name: String,
        /// Node id 1..=127.
        node: u8,
        /// Every winch on this bus, in node order (the first produces SYNC).
        winches: Vec<usize>,
    },
}

/// A whole deployment file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Deployment {
    /// `[deployment]`.
    pub deployment: DeploymentSection,
    /// `[world]`.
    pub world: WorldSection,
    /// `[estimator]`.
    pub estimator: EstimatorSection,
    /// `[controller]`.
    pub controller: ControllerSection,
    /// `[servo_driver]`.
    pub servo_driver: DriverSection,
    /// `[supervisor]`: restart policies (optional).
    #[serde(default)]
    pub supervisor: SupervisorSection,
    /// `[safety]`: what a winch does when part of its loop is gone (optional).
    #[serde(default)]
    pub safety: control::SafetyConfig,
    /// `[realtime]`: scheduling, memory locking and the bus slot (optional).
    #[serde(default)]
    pub realtime: crate::realtime::RealtimeSection,
    /// Moored platform: the floating model (`[platform]`, default the lab's).
    #[serde(default)]
    pub platform: Option<physics::PlatformParams>,
    /// Moored platform: the waves (`[waves]`, default the lab's).
    #[serde(default)]
    pub waves: Option<physics::WaveParams>,
    /// Moored platform: the winches and their cables (`[[winch]]`; default
    /// `world.winches` spread round the model).
    #[serde(default)]
    pub winch: Vec<physics::LabWinch>,
    /// Moored platform: the numerical mooring (`[mooring]`, default the lab's).
    #[serde(default)]
    pub mooring: Option<mooring::MooringParams>,
    /// Moored platform: the force allocation (`[allocation]`, default the lab's).
    #[serde(default)]
    pub allocation: Option<mooring::AllocationParams>,
    /// The rig's force-controlled winch as the simulated basin has it, in the
    /// discrepancy tool's model-file form (`[actuator]`, `[effects.<id>]`; default
    /// the paper's winch with its effects). A model `winch diagnose --write-model`
    /// wrote runs by appending it to a rig deployment.
    #[serde(default)]
    pub actuator: Option<physics::ActuatorParams>,
    /// The effects of that winch (`[effects.<id>]`, with `[actuator]`).
    #[serde(default)]
    pub effects: Option<physics::Effects>,
}

/// Whether `name` may name a run's files: 1 to 64 of `[A-Za-z0-9._-]`, not starting
/// with '.'.
fn valid_name(name: &str) -> bool {
    (1..=64).contains(&name.len())
        && !name.starts_with('.')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
}

impl Deployment {
    /// Reads and checks a deployment file.
    pub fn load(path: &Path) -> Result<(Deployment, String), DeploymentError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| DeploymentError::Io {
            path: p.clone(),
            source,
        })?;
        let d = Self::parse(&text, &p)?;
        Ok((d, text))
    }

    /// Parses and checks deployment text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Deployment, DeploymentError> {
        let d: Deployment = toml::from_str(text).map_err(|e| parse_error(origin, text, &e))?;
        d.check(origin)?;
        Ok(d)
    }

    /// Parses deployment text with `overrides` (`(table, key, value)`, what a command
    /// line sets) and checks the result; returns it and its text. An error in the
    /// text names its line and column in `origin`, as the user wrote it.
    pub fn parse_with_overrides(
        text: &str,
        origin: &str,
        overrides: &[(&str, &str, toml::Value)],
    ) -> Result<(Deployment, String), DeploymentError> {
        let parse = |message: String| DeploymentError::Parse {
            path: origin.to_string(),
            message,
        };
        let mut doc: toml::Table =
            toml::from_str(text).map_err(|e| parse_error(origin, text, &e))?;
        for (table, key, value) in overrides {
            doc.entry(table.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                .as_table_mut()
                .ok_or_else(|| parse(format!("`{table}` is not a table")))?
                .insert(key.to_string(), value.clone());
        }
        let effective = toml::to_string(&doc).map_err(|e| parse(e.to_string()))?;
        let d: Deployment = match toml::from_str(&effective) {
            Ok(d) => d,
            // the user's own text places the error; failing that (what is missing
            // was given on the command line) the effective text's message, unplaced
            Err(e) => {
                return Err(match toml::from_str::<Deployment>(text) {
                    Err(e) => parse_error(origin, text, &e),
                    Ok(_) => parse(e.message().to_string()),
                })
            }
        };
        d.check(origin)?;
        Ok((d, effective))
    }

    fn check(&self, origin: &str) -> Result<(), DeploymentError> {
        let bad = |key: &str, reason: String| DeploymentError::Invalid {
            path: origin.to_string(),
            key: key.to_string(),
            reason,
        };
        let s = &self.deployment;
        if s.protocol != msgs::PROTOCOL_VERSION {
            return Err(bad(
                "deployment.protocol",
                format!(
                    "is {}, this build speaks {}",
                    s.protocol,
                    msgs::PROTOCOL_VERSION
                ),
            ));
        }
        // first: what follows builds per-winch things
        let n = self.winches();
        if n == 0 || n > msgs::MAX_WINCHES {
            return Err(bad(
                "world.winches",
                format!("{n} winches; 1 to {} are supported", msgs::MAX_WINCHES),
            ));
        }
        if !(s.rate_hz.is_finite() && s.rate_hz > 0.0) {
            return Err(bad(
                "deployment.rate_hz",
                format!("{} must be > 0", s.rate_hz),
            ));
        }
        if let Some(p) = s.lockstep_pace {
            if !(p.is_finite() && p > 0.0) {
                return Err(bad(
                    "deployment.lockstep_pace",
                    format!("{p} must be > 0 (times real time)"),
                ));
            }
        }
        if !(s.duration_s.is_finite() && s.duration_s > 0.0) {
            return Err(bad(
                "deployment.duration_s",
                format!("{} must be > 0", s.duration_s),
            ));
        }
        if s.duration_s > MAX_DURATION_S {
            return Err(bad(
                "deployment.duration_s",
                format!(
                    "{} s is longer than a week ({MAX_DURATION_S} s), the longest run; a longer campaign is several runs",
                    s.duration_s
                ),
            ));
        }
        if self.total_cycles() < MIN_CYCLES {
            return Err(bad(
                "deployment.duration_s",
                format!(
                    "{} s is {} cycles at {} Hz; a run has at least {MIN_CYCLES} ({} s)",
                    s.duration_s,
                    self.total_cycles(),
                    s.rate_hz,
                    MIN_CYCLES as f64 / s.rate_hz
                ),
            ));
        }
        if s.lockstep_timeout_ms < MIN_LOCKSTEP_TIMEOUT_MS {
            return Err(bad(
                "deployment.lockstep_timeout_ms",
                format!(
                    "{} ms: at least {MIN_LOCKSTEP_TIMEOUT_MS} (how long a lockstep cycle waits for every process; shorter, a slow cycle counts as missed)",
                    s.lockstep_timeout_ms
                ),
            ));
        }
        if !valid_name(&s.name) {
            return Err(bad(
                "deployment.name",
                format!(
                    "{:?}: a name is 1 to 64 letters, digits, '-', '_' or '.', not starting with '.' (it names the run's log file)",
                    s.name
                ),
            ));
        }
        let w = &self.world;
        if !(w.daq_rate_hz.is_finite() && w.daq_rate_hz > 0.0) {
            return Err(bad(
                "world.daq_rate_hz",
                format!("{} must be > 0", w.daq_rate_hz),
            ));
        }
        let per_cycle = w.daq_rate_hz / s.rate_hz;
        if per_cycle < 1.0 - 1e-9 || (per_cycle - per_cycle.round()).abs() > 1e-9 {
            return Err(bad(
                "deployment.rate_hz",
                format!(
                    "{} Hz: a control period must be a whole number of DAQ samples (world.daq_rate_hz = {} Hz gives {per_cycle} per cycle)",
                    s.rate_hz, w.daq_rate_hz
                ),
            ));
        }
        if w.force == ForceShape::Constant && !(w.f_c.is_finite() && w.f_c > 0.0) {
            return Err(bad("world.f_c", format!("{} N must be > 0", w.f_c)));
        }
        let tau = self.estimator.tau_pred;
        if !(tau.is_finite() && (0.0..=MAX_TAU_PRED_S).contains(&tau)) {
            return Err(bad(
                "estimator.tau_pred",
                format!(
                    "{tau} s: a prediction horizon is 0 to {MAX_TAU_PRED_S} s (the paper's is 0.0135 s)"
                ),
            ));
        }
        let d = &self.servo_driver;
        if !(d.max_step.is_finite() && d.max_step > 0.0) {
            return Err(bad(
                "servo_driver.max_step",
                format!("{} must be > 0", d.max_step),
            ));
        }
        if !(d.max_rate.is_finite() && d.max_rate > 0.0) {
            return Err(bad(
                "servo_driver.max_rate",
                format!("{} must be > 0", d.max_rate),
            ));
        }
        self.check_buses()
            .map_err(|(key, reason)| bad(&key, reason))?;
        self.safety
            .validate()
            .map_err(|(key, reason)| bad(key, reason))?;
        self.supervisor
            .check()
            .map_err(|(key, reason)| bad(&key, reason))?;
        self.realtime
            .check()
            .map_err(|(key, reason)| bad(&key, reason))?;
        let sc = self.scenario();
        // the world and the estimator/controller must be buildable
        if self.has_platform() {
            if self.actuator.is_some() || self.effects.is_some() {
                return Err(bad(
                    "actuator",
                    "[actuator] and [effects] set the rig's winch; the lab's winches take theirs in [[winch]]".into(),
                ));
            }
            self.check_outer_loop()
                .map_err(|(key, reason)| bad(&key, reason))?;
            sim::LabPlant::new(&self.lab_scenario()).map_err(|e| bad("world", e.to_string()))?;
        } else {
            if !self.winch.is_empty()
                || self.platform.is_some()
                || self.waves.is_some()
                || self.mooring.is_some()
                || self.allocation.is_some()
            {
                return Err(bad(
                    "world.preset",
                    "[platform], [waves], [[winch]], [mooring] and [allocation] need preset = \"moored-platform\"".into(),
                ));
            }
            if self.effects.is_some() && self.actuator.is_none() {
                return Err(bad(
                    "effects",
                    "[effects.<id>] describe the winch of an [actuator] table: give both".into(),
                ));
            }
            sc.actuator
                .validate()
                .map_err(|e| bad("actuator", e.to_string()))?;
            sim::Plant::new(&sc).map_err(|e| {
                let e = e.to_string();
                // the constant force is the one the winch starts at
                match self.world.force == ForceShape::Constant && e.contains("initial force") {
                    true => bad("world.f_c", e),
                    false => bad("world", e),
                }
            })?;
        }
        control::Estimator::new(sc.estimator).map_err(|e| bad("estimator", e.to_string()))?;
        control::Controller::new(sc.controller).map_err(|e| bad("controller", e.to_string()))?;
        Ok(())
    }

    /// Control cycle time T_d [s].
    pub fn td(&self) -> f64 {
        1.0 / self.deployment.rate_hz
    }

    /// Control cycles in the run: every service stops after the last.
    pub fn total_cycles(&self) -> u64 {
        (self.deployment.duration_s * self.deployment.rate_hz).round() as u64
    }

    /// The number of force-controlled winches.
    pub fn winches(&self) -> usize {
        match (self.has_platform(), self.winch.len()) {
            (false, _) => 1,
            (true, 0) => self.world.winches.unwrap_or(4),
            (true, n) => n,
        }
    }

    /// Whether the world is the moored platform (with a motion-capture system and
    /// a numerical mooring in the outer loop).
    pub fn has_platform(&self) -> bool {
        self.world.preset == WorldPreset::MooredPlatform
    }

    /// The lab's winches: `[[winch]]`, or `world.winches` spread round the model.
    pub fn lab_winches(&self) -> Vec<physics::LabWinch> {
        if self.winch.is_empty() {
            physics::lab_winches(self.world.winches.unwrap_or(4))
        } else {
            self.winch.clone()
        }
    }

    /// The outer loop's numerical substructure and force allocation.
    pub fn outer_loop_params(&self) -> mooring::OuterLoopParams {
        let lab = mooring::OuterLoopParams::lab();
        mooring::OuterLoopParams {
            mooring: self.mooring.clone().unwrap_or(lab.mooring),
            allocation: self.allocation.clone().unwrap_or(lab.allocation),
        }
    }

    /// The outer loop of the moored platform, at rest before its first cycle.
    pub fn outer_loop(&self) -> Result<mooring::OuterLoop, mooring::ConfigError> {
        let cables: Vec<_> = self.lab_winches().iter().map(|w| w.geometry).collect();
        mooring::OuterLoop::new(&self.outer_loop_params(), &cables, self.td())
    }

    /// The tensions the winches hold at rest: the outer loop's preferred tension,
    /// where it starts too, so that cycle 0 has no jump.
    fn initial_tensions(&self) -> Vec<f64> {
        vec![self.outer_loop_params().allocation.f_pre; self.lab_winches().len()]
    }

    fn check_outer_loop(&self) -> Result<(), (String, String)> {
        let p = self.outer_loop_params();
        p.validate()
            .and_then(|_| self.outer_loop().map(|_| ()))
            .map_err(|e| (e.key().to_string(), e.to_string()))
    }

    /// The moored platform's world as the simulator knows it.
    pub fn lab_scenario(&self) -> sim::LabScenario {
        let winches = self.lab_winches();
        let n = winches.len();
        let mut s = sim::LabScenario::lab(n, self.deployment.duration_s, self.deployment.seed);
        s.td = self.td();
        s.sensors.daq_rate = self.world.daq_rate_hz;
        s.physics_rate = 2.0 * self.world.daq_rate_hz;
        if let Some(p) = self.platform {
            s.platform = p;
        }
        if let Some(w) = self.waves {
            s.waves = w;
        }
        s.winches = winches;
        s.initial_tension = self.initial_tensions();
        s
    }

    /// The bus of winch `i` as written.
    fn bus_name(&self, i: usize) -> &str {
        match &self.servo_driver.bus {
            BusChoice::All(b) => b,
            BusChoice::PerWinch(v) => v.get(i).map_or("direct", String::as_str),
        }
    }

    /// The servo-driver processes, in the order of their first winch.
    pub fn driver_groups(&self) -> Vec<DriverGroup> {
        let mut groups: Vec<DriverGroup> = Vec::new();
        for i in 0..self.winches() {
            let bus = self.bus_name(i);
            let shared = self.servo_driver.processes == DriverProcesses::PerBus;
            match groups.iter_mut().find(|g| shared && g.bus == bus) {
                Some(g) => g.winches.push(i),
                None => groups.push(DriverGroup {
                    bus: bus.to_string(),
                    winches: vec![i],
                }),
            }
        }
        groups
    }

    /// The servo-driver process a driver's arguments name: `--bus NAME` (one per
    /// bus) or `--winch N` (one per winch).
    pub fn driver_group(
        &self,
        bus: Option<&str>,
        winch: Option<usize>,
    ) -> Result<DriverGroup, String> {
        let groups = self.driver_groups();
        let per_winch = self.servo_driver.processes == DriverProcesses::PerWinch;
        let found = match (bus, winch) {
            (Some(b), _) if !per_winch => groups.into_iter().find(|g| g.bus == b),
            (None, Some(w)) if per_winch => groups.into_iter().find(|g| g.winches == [w]),
            (Some(_), _) => {
                return Err("--bus: the deployment runs a driver per winch (servo_driver.processes = \"per-winch\"): give --winch N".into())
            }
            (None, Some(_)) => {
                return Err("--winch: the deployment runs a driver per bus (servo_driver.processes = \"per-bus\"): give --bus NAME".into())
            }
            (None, None) => return Err("missing --bus NAME (or --winch N with a driver per winch)".into()),
        };
        found.ok_or_else(|| match bus {
            Some(b) => format!("--bus {b}: no winch of the deployment is on that bus"),
            None => "--winch: no such winch".into(),
        })
    }

    /// Where winch `i`'s drive is.
    pub fn drive_link(&self, i: usize) -> Result<DriveLink, String> {
        let name = self.bus_name(i);
        if name == "direct" || name.starts_with("direct:") {
            return Ok(DriveLink::Direct);
        }
        let bus = canopen::BusSpec::parse(name).map_err(|e| e.to_string())?;
        let winches: Vec<usize> = (0..self.winches())
            .filter(|&j| self.bus_name(j) == name)
            .collect();
        let node = winches.iter().position(|&j| j == i).unwrap_or(0) + 1;
        Ok(DriveLink::CanOpen {
            bus,
            name: name.to_string(),
            node: node as u8,
            winches,
        })
    }

    /// Encoder scale of the drives.
    pub fn position_scale(&self) -> Result<canopen::PositionScale, String> {
        let cpr = self
            .servo_driver
            .counts_per_rev
            .unwrap_or(self.scenario().sensors.motor_encoder_counts);
        canopen::PositionScale::new(cpr, self.servo_driver.gear_ratio).map_err(|e| e.to_string())
    }

    /// Checks the servo bus settings: every bus named well, one list entry per
    /// winch, and no bus asked to carry more drives at this rate than it can.
    fn check_buses(&self) -> Result<(), (String, String)> {
        if let BusChoice::PerWinch(v) = &self.servo_driver.bus {
            if v.len() != self.winches() {
                return Err((
                    "servo_driver.bus".into(),
                    format!("lists {} buses for {} winches", v.len(), self.winches()),
                ));
            }
        }
        for i in 0..self.winches() {
            match self.drive_link(i) {
                Err(e) => return Err(("servo_driver.bus".into(), e)),
                Ok(DriveLink::CanOpen {
                    node: 1, winches, ..
                }) => {
                    canopen::bus_load::check(
                        winches.len() as u32,
                        self.deployment.rate_hz,
                        self.servo_driver.bitrate,
                    )
                    .map_err(|e| ("servo_driver.bus".to_string(), e.to_string()))?;
                }
                Ok(_) => {}
            }
        }
        self.position_scale()
            .map(|_| ())
            .map_err(|e| ("servo_driver.counts_per_rev".into(), e))
    }

    /// The simulated world fake-hardware runs, at rest at cycle 0.
    pub fn world(&self) -> Result<Box<dyn sim::World>, sim::SimError> {
        if self.has_platform() {
            Ok(Box::new(sim::LabPlant::new(&self.lab_scenario())?))
        } else {
            Ok(Box::new(sim::Plant::new(&self.scenario())?.without_log()))
        }
    }

    /// The whole world as the simulator knows it, estimator and controller included.
    pub fn scenario(&self) -> Scenario {
        let amp = 2.0 * std::f64::consts::PI / 3.0;
        let (configuration, ee) = match self.world.preset {
            WorldPreset::PaperFast => (
                Configuration::Driven,
                EeTrajectory::fast(driver_offset(amp)),
            ),
            WorldPreset::PaperSweep => (
                Configuration::Driven,
                EeTrajectory::sweeping(driver_offset(amp), 10),
            ),
            // the lab's world is `lab_scenario`; from this one its winches take the
            // estimator, controller and sensor settings, which the rig does not touch
            WorldPreset::PaperFixed | WorldPreset::MooredPlatform => {
                (Configuration::FixedEndEffector, EeTrajectory::fixed(0.0))
            }
        };
        let force = match self.world.force {
            ForceShape::Constant => ForceTrajectory::constant(self.world.f_c),
            ForceShape::Harmonic => ForceTrajectory::harmonic(),
            ForceShape::Sweeping => ForceTrajectory::sweeping(true),
        };
        let mut s = scenario(
            configuration,
            ee,
            force,
            self.controller.kind,
            self.deployment.duration_s,
            self.deployment.seed,
        );
        let td = self.td();
        s.td = td;
        s.sensors.daq_rate = self.world.daq_rate_hz;
        s.physics_rate = 2.0 * self.world.daq_rate_hz;
        s.estimator = sim::paper::base_estimator(td, self.estimator.tau_pred);
        if self.estimator.adaptive_delay {
            s.estimator.delay = DelayMode::Adaptive(control::AdaptiveDelayConfig {
                dt: td,
                tau_init: self.estimator.tau_pred,
                ..control::AdaptiveDelayConfig::default()
            });
            s.estimator.adaptive_friction_correction = self.controller.kind != ControllerKind::Eq21;
        }
        if self.estimator.spring_estimation {
            s.estimator.spring = sim::paper::windowed_spring(td);
        }
        s.estimator.offline.beta_m = self.estimator.beta_m;
        s.controller.mu = self.controller.mu;
        if let Some(actuator) = self.actuator {
            // the basin's winch only: the estimator and controller keep what they know
            s.actuator = physics::ActuatorModel {
                actuator,
                effects: self.effects.unwrap_or_default(),
            };
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
[deployment]
name = "t"
mode = "lockstep"
rate_hz = 200.0
duration_s = 2.0
seed = 3
protocol = 3
[world]
preset = "paper-fast"
force = "constant"
[estimator]
tau_pred = 0.0159
[controller]
kind = "eq21"
[servo_driver]
max_step = 0.5
max_rate = 100.0
"#;

    #[test]
    fn a_model_file_appended_to_a_rig_deployment_is_the_basins_winch() {
        let model = "[actuator]\nk_theta_r = 8.0\ntheta_0 = 0.25\ntau_cs = 0.007\nr0 = 0.06\n[effects.coulomb_friction]\nc_s = 0.05\n";
        let d = Deployment::parse(&format!("{GOOD}{model}"), "run.toml").unwrap();
        let sc = d.scenario();
        assert_eq!(sc.actuator.actuator.k_theta_r, 8.0);
        assert_eq!(sc.actuator.actuator.tau_cs, 0.007);
        assert_eq!(
            sc.actuator.effects.coulomb_friction.map(|c| c.c_s),
            Some(0.05)
        );
        // only what the model lists: the paper's other effects are gone
        assert!(sc.actuator.effects.angle_dependent_moment.is_none());
        // the estimator keeps the nominal parameters it knows
        let plain = Deployment::parse(GOOD, "good.toml").unwrap().scenario();
        assert_eq!(sc.estimator, plain.estimator);
        assert!(plain.actuator.effects.angle_dependent_moment.is_some());
        // effects without their winch, and a bad parameter, name their key
        let e = Deployment::parse(
            &format!("{GOOD}[effects.coulomb_friction]\nc_s = 0.05\n"),
            "x.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("effects") && e.contains("x.toml"), "{e}");
        let e = Deployment::parse(
            &format!("{GOOD}{}", model.replace("c_s = 0.05", "c_s = -1.0")),
            "x.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("coulomb_friction.c_s"), "{e}");
    }

    #[test]
    fn a_good_file_builds_its_scenario() {
        let d = Deployment::parse(GOOD, "good.toml").unwrap();
        let s = d.scenario();
        assert_eq!(s.td, 0.005);
        assert_eq!(s.seed, 3);
        assert_eq!(s.controller.kind, ControllerKind::Eq21);
    }

    #[test]
    fn errors_name_the_file_and_key() {
        let e = Deployment::parse(&GOOD.replace("rate_hz = 200.0", "rate_hz = -1.0"), "x.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("x.toml") && e.contains("deployment.rate_hz"),
            "{e}"
        );
        let e = Deployment::parse(&GOOD.replace("seed = 3", "seed = 3\nsed = 4"), "x.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown field `sed`"), "{e}");
        assert_eq!(e.lines().count(), 1, "{e}");
        let e = Deployment::parse(
            &GOOD.replace("rate_hz = 200.0", "rate_hz = 190.0"),
            "x.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("deployment.rate_hz") && e.contains("whole number of DAQ samples"),
            "{e}"
        );
        let e = Deployment::parse(&GOOD.replace("protocol = 3", "protocol = 9"), "x.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("deployment.protocol"), "{e}");
    }

    fn error(text: &str) -> String {
        Deployment::parse(text, "x.toml").unwrap_err().to_string()
    }

    #[test]
    fn errors_of_the_text_name_the_users_line_and_column() {
        // line 15 of GOOD (it starts with a newline) is `kind = "eq21"`
        let e = error(&GOOD.replace("kind = \"eq21\"", "kind = \"pid\""));
        assert!(
            e.starts_with("x.toml: line 15, column 8: unknown variant `pid`"),
            "{e}"
        );
        let e = error(&GOOD.replace("seed = 3", "seed = 3\nmas = 15.0"));
        assert!(
            e.starts_with("x.toml: line 8, column 1: unknown field `mas`"),
            "{e}"
        );
        // and so do they with overrides, which are applied to the user's text
        let over = [("deployment", "duration_s", toml::Value::from(5.0))];
        let text = GOOD.replace("kind = \"eq21\"", "kind = \"pid\"");
        let e = Deployment::parse_with_overrides(&text, "x.toml", &over)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("x.toml: line 15, column 8:"), "{e}");
        let (d, effective) = Deployment::parse_with_overrides(GOOD, "x.toml", &over).unwrap();
        assert_eq!(d.deployment.duration_s, 5.0);
        assert_eq!(Deployment::parse(&effective, "e").unwrap(), d);
        // a key the file lacks but the command line gives
        let text = GOOD.replace("duration_s = 2.0\n", "");
        assert!(Deployment::parse_with_overrides(&text, "x.toml", &over).is_ok());
        let e = Deployment::parse_with_overrides(&text, "x.toml", &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("duration_s"), "{e}");
    }

    #[test]
    fn sizes_and_names_are_range_checked_with_the_reason() {
        let cases = [
            (
                "duration_s = 2.0",
                "duration_s = 1e9",
                "deployment.duration_s",
                "a week",
            ),
            (
                "duration_s = 2.0",
                "duration_s = 1e-9",
                "deployment.duration_s",
                "0 cycles",
            ),
            (
                "protocol = 3",
                "protocol = 3\nlockstep_timeout_ms = 0",
                "deployment.lockstep_timeout_ms",
                "at least 100",
            ),
            (
                "tau_pred = 0.0159",
                "tau_pred = 1e9",
                "estimator.tau_pred",
                "0 to 1 s",
            ),
            (
                "tau_pred = 0.0159",
                "tau_pred = -0.1",
                "estimator.tau_pred",
                "0 to 1 s",
            ),
            (
                "rate_hz = 200.0",
                "rate_hz = 1e9",
                "deployment.rate_hz",
                "DAQ samples",
            ),
            (
                "name = \"t\"",
                "name = \"../../escape\"",
                "deployment.name",
                "letters",
            ),
            (
                "name = \"t\"",
                "name = \"a\\nb\"",
                "deployment.name",
                "letters",
            ),
            ("name = \"t\"", "name = \"\"", "deployment.name", "letters"),
            (
                "force = \"constant\"",
                "force = \"constant\"\nf_c = 1e12",
                "world.f_c",
                "initial force",
            ),
            (
                "force = \"constant\"",
                "force = \"constant\"\nf_c = -1.0",
                "world.f_c",
                "> 0",
            ),
        ];
        for (from, to, key, why) in cases {
            let e = error(&GOOD.replace(from, to));
            assert!(
                e.contains(&format!("`{key}`")) && e.contains(why),
                "{to}: {e}"
            );
            assert_eq!(e.lines().count(), 1, "{e}");
        }
        assert!(
            Deployment::parse(&GOOD.replace("name = \"t\"", "name = \"lab-2.b_c\""), "x").is_ok()
        );
    }
}
