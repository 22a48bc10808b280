//! The deployment file every service reads: what runs, at which rate, for how long,
//! and the world fake-hardware simulates.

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
    /// The target force shape.
    pub force: ForceShape,
    /// Constant target force [N] (with `force = "constant"`).
    #[serde(default = "default_f_c")]
    pub f_c: f64,
    /// DAQ sample rate [Hz]; the control period must be a whole number of DAQ
    /// samples (1200 Hz, the paper's, suits 200 Hz; 2000 Hz suits 1 kHz). The
    /// simulation steps at twice this rate.
    #[serde(default = "default_daq_rate")]
    pub daq_rate_hz: f64,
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

/// `[servo_driver]`: what the driver lets through to the drive.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriverSection {
    /// Largest step of θ_c between two cycles [rad].
    pub max_step: f64,
    /// Largest rate of θ_c [rad/s].
    pub max_rate: f64,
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
        let d: Deployment = toml::from_str(text).map_err(|e| DeploymentError::Parse {
            path: origin.to_string(),
            message: e.to_string().replace('\n', " ").trim().to_string(),
        })?;
        d.check(origin)?;
        Ok(d)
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
        if !(s.rate_hz.is_finite() && s.rate_hz > 0.0) {
            return Err(bad(
                "deployment.rate_hz",
                format!("{} must be > 0", s.rate_hz),
            ));
        }
        if !(s.duration_s.is_finite() && s.duration_s > 0.0) {
            return Err(bad(
                "deployment.duration_s",
                format!("{} must be > 0", s.duration_s),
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
        let sc = self.scenario();
        // the world and the estimator/controller must be buildable
        sim::Plant::new(&sc).map_err(|e| bad("world", e.to_string()))?;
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

    /// The number of winches (one in this deployment form).
    pub fn winches(&self) -> usize {
        1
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
            WorldPreset::PaperFixed => (Configuration::FixedEndEffector, EeTrajectory::fixed(0.0)),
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
protocol = 1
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
        assert!(e.contains("`world`") && e.contains("td"), "{e}");
        let e = Deployment::parse(&GOOD.replace("protocol = 1", "protocol = 9"), "x.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("deployment.protocol"), "{e}");
    }
}
