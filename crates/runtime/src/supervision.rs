//! The supervisor's policies, from the deployment's `[supervisor]` table, and the
//! pure decision it takes when a process exits: restart now, restart after a
//! backoff, or give up. Time is passed in (seconds since the supervisor started), so
//! the decisions are tested without a clock.
//!
//! ```toml
//! [supervisor]
//! default = { restart = "on-failure", max_restarts = 5, window_s = 60.0 }
//! [supervisor.services.logger]
//! restart = "always"
//! [supervisor.services.fake-hardware]
//! restart = "never"
//! ```
//!
//! and where the processes run (CPU affinity):
//!
//! ```toml
//! [supervisor]
//! placement = "auto"        # auto | one-cpu | free
//! [supervisor.cpus]
//! logger = [1]              # a service's own CPUs, by binary name
//! ```

use msgs::ServiceKind;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, VecDeque};

/// When a process that exits is started again.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Restart {
    /// Never: its exit ends the deployment if it failed.
    Never,
    /// When it exits with a failure (a signal, a non-zero status, a hang).
    OnFailure,
    /// Whenever it exits before the run ends, even with success.
    Always,
}

/// One service's policy.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Policy {
    /// Restart policy.
    pub restart: Restart,
    /// Most restarts within `window_s`; one more gives up.
    pub max_restarts: u32,
    /// The window of `max_restarts` [s].
    pub window_s: f64,
    /// Wait before the first restart of a series [ms]; doubles with each restart
    /// that follows an unstable run, up to `backoff_max_ms`.
    pub backoff_initial_ms: u64,
    /// Longest backoff [ms].
    pub backoff_max_ms: u64,
    /// A run of this length [s] counts as stable: the next failure starts a new
    /// backoff series.
    pub stable_after_s: f64,
    /// How long a process may take to report ready (its first heartbeat) [ms].
    pub startup_timeout_ms: u64,
    /// A ready process silent for this long is hung: killed and restarted [ms].
    pub heartbeat_deadline_ms: u64,
}

impl Default for Policy {
    fn default() -> Self {
        Policy {
            restart: Restart::OnFailure,
            max_restarts: 10,
            window_s: 60.0,
            backoff_initial_ms: 20,
            backoff_max_ms: 2000,
            stable_after_s: 5.0,
            startup_timeout_ms: 15_000,
            heartbeat_deadline_ms: 1000,
        }
    }
}

/// A policy with every field optional: what a `[supervisor]` entry overrides.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyPatch {
    /// See [`Policy::restart`].
    pub restart: Option<Restart>,
    /// See [`Policy::max_restarts`].
    pub max_restarts: Option<u32>,
    /// See [`Policy::window_s`].
    pub window_s: Option<f64>,
    /// See [`Policy::backoff_initial_ms`].
    pub backoff_initial_ms: Option<u64>,
    /// See [`Policy::backoff_max_ms`].
    pub backoff_max_ms: Option<u64>,
    /// See [`Policy::stable_after_s`].
    pub stable_after_s: Option<f64>,
    /// See [`Policy::startup_timeout_ms`].
    pub startup_timeout_ms: Option<u64>,
    /// See [`Policy::heartbeat_deadline_ms`].
    pub heartbeat_deadline_ms: Option<u64>,
}

impl PolicyPatch {
    fn apply(&self, p: &mut Policy) {
        macro_rules! set {
            ($($f:ident),*) => { $( if let Some(v) = self.$f { p.$f = v; } )* };
        }
        set!(
            restart,
            max_restarts,
            window_s,
            backoff_initial_ms,
            backoff_max_ms,
            stable_after_s,
            startup_timeout_ms,
            heartbeat_deadline_ms
        );
    }
}

/// `[supervisor]`: a default for every service and overrides by binary name.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SupervisorSection {
    /// Applies to every service.
    #[serde(default)]
    pub default: PolicyPatch,
    /// Per service, keyed by binary name (`logger`, `winch-controller`, …).
    #[serde(default)]
    pub services: BTreeMap<String, PolicyPatch>,
    /// Where the processes without CPUs of their own run.
    #[serde(default)]
    pub placement: Placement,
    /// Per service binary name: the CPUs it may run on (sched_setaffinity).
    #[serde(default)]
    pub cpus: BTreeMap<String, Vec<usize>>,
}

/// Where a deployment's processes run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Placement {
    /// `free`. (It was `one-cpu` for lockstep while a wake-up went through an
    /// iceoryx2 event and cost tens of µs across CPUs; with the futex bells the
    /// 4-winch lab runs 14-16× real time on both CPUs against 13.5-14.3× on one,
    /// the 8-winch one 8.1-9.7× against 6.8-7.1×.)
    #[default]
    Auto,
    /// Every process on one CPU the supervisor picks: parallel lockstep runs
    /// spread over the CPUs.
    OneCpu,
    /// Wherever the scheduler puts them.
    Free,
}

/// The most CPUs a CPU list may name (the size of the kernel's `cpu_set_t`).
pub const MAX_CPUS: usize = 1024;

impl SupervisorSection {
    /// Checks names and values; the error names the key.
    pub fn check(&self) -> Result<(), (String, String)> {
        let all = std::iter::once(("supervisor.default".to_string(), &self.default)).chain(
            self.services
                .iter()
                .map(|(k, v)| (format!("supervisor.services.{k}"), v)),
        );
        for (key, patch) in all {
            let mut p = Policy::default();
            patch.apply(&mut p);
            if !(p.window_s.is_finite() && p.window_s > 0.0) {
                return Err((format!("{key}.window_s"), "must be > 0".into()));
            }
            if !(p.stable_after_s.is_finite() && p.stable_after_s >= 0.0) {
                return Err((format!("{key}.stable_after_s"), "must be >= 0".into()));
            }
            if p.backoff_max_ms < p.backoff_initial_ms {
                return Err((
                    format!("{key}.backoff_max_ms"),
                    "must be >= backoff_initial_ms".into(),
                ));
            }
            if p.heartbeat_deadline_ms == 0 || p.startup_timeout_ms == 0 {
                return Err((key, "timeouts must be > 0".into()));
            }
        }
        let services = self.services.keys().map(|k| ("services", k));
        for (table, name) in services.chain(self.cpus.keys().map(|k| ("cpus", k))) {
            if !ServiceKind::ALL
                .iter()
                .any(|k| k.binary() == name && *k != ServiceKind::Supervisor)
            {
                return Err((
                    format!("supervisor.{table}.{name}"),
                    "is not a service of the stack (fake-hardware, sensor-acq, estimator, \
                     winch-controller, servo-driver, logger, outer-loop)"
                        .into(),
                ));
            }
        }
        for (name, cpus) in &self.cpus {
            if cpus.is_empty() {
                return Err((format!("supervisor.cpus.{name}"), "lists no CPU".into()));
            }
            if let Some(c) = cpus.iter().find(|c| **c >= MAX_CPUS) {
                return Err((
                    format!("supervisor.cpus.{name}"),
                    format!("CPU {c} is out of range (0 to {})", MAX_CPUS - 1),
                ));
            }
        }
        Ok(())
    }

    /// The CPUs a service runs on (`None`: wherever the scheduler puts it), given the
    /// run's mode and the CPU the supervisor picked for `one-cpu` placement.
    pub fn cpus(&self, kind: ServiceKind, lockstep: bool, picked: usize) -> Option<Vec<usize>> {
        if let Some(c) = self.cpus.get(kind.binary()) {
            return Some(c.clone());
        }
        match (self.placement, lockstep) {
            (Placement::OneCpu, _) => Some(vec![picked]),
            (Placement::Free | Placement::Auto, _) => None,
        }
    }

    /// The policy of one service. Unless its own entry says otherwise, fake-hardware
    /// (the simulated basin itself, the clock master) is never restarted.
    pub fn policy(&self, kind: ServiceKind) -> Policy {
        let mut p = Policy::default();
        self.default.apply(&mut p);
        if kind == ServiceKind::FakeHardware {
            // the basin does not restart because the default says so
            p.restart = Restart::Never;
        }
        if let Some(o) = self.services.get(kind.binary()) {
            o.apply(&mut p);
        }
        p
    }
}

/// What the supervisor does about a process that exited.
#[derive(Clone, Debug, PartialEq)]
pub enum Decision {
    /// Start it again after this many seconds.
    RestartAfter(f64),
    /// It is done (a successful exit its policy does not restart).
    Finished,
    /// Stop the deployment: the reason.
    GiveUp(String),
}

/// One service's restart history under its policy.
#[derive(Clone, Debug)]
pub struct RestartBudget {
    policy: Policy,
    restarts: VecDeque<f64>,
    series: u32,
}

impl RestartBudget {
    /// A budget for `policy`.
    pub fn new(policy: Policy) -> Self {
        RestartBudget {
            policy,
            restarts: VecDeque::new(),
            series: 0,
        }
    }

    /// The policy.
    pub fn policy(&self) -> &Policy {
        &self.policy
    }

    /// Restarts within the window ending at `now` [s].
    pub fn recent(&self, now: f64) -> usize {
        self.restarts
            .iter()
            .filter(|&&t| now - t <= self.policy.window_s)
            .count()
    }

    /// The decision for a process that exited at `now` [s] after running `uptime`
    /// [s]; `failed` is false for a successful exit.
    pub fn on_exit(&mut self, now: f64, uptime: f64, failed: bool) -> Decision {
        let p = self.policy;
        let restart = match p.restart {
            Restart::Never => false,
            Restart::OnFailure => failed,
            Restart::Always => true,
        };
        if !restart {
            return if failed {
                Decision::GiveUp("it failed and its policy is restart = \"never\"".into())
            } else {
                Decision::Finished
            };
        }
        while self.restarts.front().is_some_and(|&t| now - t > p.window_s) {
            self.restarts.pop_front();
        }
        if self.restarts.len() as u32 >= p.max_restarts {
            return Decision::GiveUp(format!(
                "{} restarts within {} s (max_restarts = {})",
                self.restarts.len(),
                p.window_s,
                p.max_restarts
            ));
        }
        if uptime >= p.stable_after_s {
            self.series = 0;
        }
        let backoff = (p.backoff_initial_ms as f64 * 2f64.powi(self.series.min(30) as i32))
            .min(p.backoff_max_ms as f64);
        self.series += 1;
        self.restarts.push_back(now);
        Decision::RestartAfter(backoff / 1e3)
    }
}

/// What a process is doing, as the supervisor sees it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ProcState {
    /// Started, not yet ready (no first heartbeat).
    Starting,
    /// Ready and beating.
    Running,
    /// Exited; waiting out its backoff before the restart.
    Backoff,
    /// Exited after its work, as it should.
    Finished,
    /// Exited and not restarted.
    Failed,
    /// Stopped by the supervisor at the end.
    Stopped,
}

/// One process in the supervisor's status.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProcStatus {
    /// `estimator[2]`, `logger`, …
    pub label: String,
    /// Binary name.
    pub service: String,
    /// Winch, for per-winch services.
    pub winch: Option<usize>,
    /// OS process id (0 when not running).
    pub pid: u32,
    /// State.
    pub state: ProcState,
    /// Restarts so far.
    pub restarts: u32,
    /// Since the current process started [s].
    pub uptime_s: f64,
    /// Last cycle it reported.
    pub cycle: Option<u64>,
    /// Its own count of abnormal cycles.
    pub late: u64,
    /// Cycle lateness p99 [µs] (realtime).
    pub lateness_p99_us: f64,
    /// Cycle lateness max [µs] (realtime).
    pub lateness_max_us: f64,
    /// CPU use over the last status period [% of one core].
    pub cpu_percent: f64,
    /// CPU time of the current process so far [s].
    #[serde(default)]
    pub cpu_total_s: f64,
    /// Controllers: RMS force error [N].
    pub force_error_rms: Option<f64>,
    /// Since its last heartbeat [ms].
    pub heartbeat_age_ms: f64,
}

/// Something the supervisor did or saw.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SupervisorEvent {
    /// Since the supervisor started [s].
    pub t_s: f64,
    /// The process.
    pub label: String,
    /// What happened.
    pub what: String,
}

/// The supervisor's status file (`status.json` in the run directory).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Status {
    /// Deployment name.
    pub deployment: String,
    /// lockstep or realtime.
    pub mode: String,
    /// The supervisor's pid.
    pub supervisor_pid: u32,
    /// Since the supervisor started [s].
    pub uptime_s: f64,
    /// Whether the deployment still runs.
    pub running: bool,
    /// Every process, in start order.
    pub processes: Vec<ProcStatus>,
    /// Restarts, kills and failures, oldest first (the last 100).
    pub events: Vec<SupervisorEvent>,
    /// The deployment's iceoryx2 file prefix (for tools that join it).
    #[serde(default)]
    pub iox_prefix: String,
    /// The deployment's iceoryx2 root path.
    #[serde(default)]
    pub iox_root: String,
}

/// A request to the supervisor (`requests/<id>.json` in the run directory).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SwapRequest {
    /// The service to swap (`estimator`).
    pub service: String,
    /// Its winch.
    pub winch: usize,
    /// Another binary for the new generation (default: the same).
    #[serde(default)]
    pub binary: Option<String>,
}

/// The supervisor's answer (`requests/<id>.result.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SwapResult {
    /// Whether the new generation took over and the old one exited.
    pub ok: bool,
    /// The generation that ran.
    pub from_generation: u64,
    /// The generation that runs now.
    pub to_generation: u64,
    /// The new process.
    pub pid: u32,
    /// From the request to the old generation's exit [s].
    pub took_s: f64,
    /// What happened, in words.
    pub message: String,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn section(text: &str) -> SupervisorSection {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn overrides_apply_by_binary_name() {
        let s = section(
            r#"
default = { max_restarts = 4, restart = "always" }
[services.logger]
heartbeat_deadline_ms = 300
[services.sensor-acq]
restart = "on-failure"
"#,
        );
        s.check().unwrap();
        let l = s.policy(ServiceKind::Logger);
        assert_eq!(l.restart, Restart::Always);
        assert_eq!(l.max_restarts, 4);
        assert_eq!(l.heartbeat_deadline_ms, 300);
        assert_eq!(s.policy(ServiceKind::Estimator).restart, Restart::Always);
        assert_eq!(s.policy(ServiceKind::SensorAcq).restart, Restart::OnFailure);
        // the default does not make the basin restart; only its own entry could
        assert_eq!(s.policy(ServiceKind::FakeHardware).restart, Restart::Never);
    }

    #[test]
    fn bad_entries_name_their_key() {
        let e = section("[services.estimatr]\nrestart = \"always\"\n")
            .check()
            .unwrap_err();
        assert_eq!(e.0, "supervisor.services.estimatr");
        let e = section("default = { backoff_initial_ms = 500, backoff_max_ms = 100 }")
            .check()
            .unwrap_err();
        assert_eq!(e.0, "supervisor.default.backoff_max_ms");
        assert!(
            toml::from_str::<SupervisorSection>("default = { restart = \"sometimes\" }").is_err()
        );
    }

    #[test]
    fn placement_is_free_unless_one_cpu_and_lists_win() {
        let auto = section("");
        assert_eq!(auto.placement, Placement::Auto);
        assert_eq!(auto.cpus(ServiceKind::Estimator, true, 1), None);
        assert_eq!(auto.cpus(ServiceKind::Estimator, false, 1), None);
        let s = section("placement = \"free\"\n[cpus]\nlogger = [0, 1]\n");
        s.check().unwrap();
        assert_eq!(s.cpus(ServiceKind::FakeHardware, true, 1), None);
        assert_eq!(s.cpus(ServiceKind::Logger, false, 1), Some(vec![0, 1]));
        let one = section("placement = \"one-cpu\"");
        assert_eq!(one.cpus(ServiceKind::Logger, false, 0), Some(vec![0]));
        assert_eq!(
            section("[cpus]\nlogger = []").check().unwrap_err().0,
            "supervisor.cpus.logger"
        );
        assert_eq!(
            section("[cpus]\nloger = [0]").check().unwrap_err().0,
            "supervisor.cpus.loger"
        );
        let e = section("[cpus]\nlogger = [4096]").check().unwrap_err();
        assert_eq!(e.0, "supervisor.cpus.logger");
        assert!(e.1.contains("4096"), "{}", e.1);
        assert!(toml::from_str::<SupervisorSection>("placement = \"spread\"").is_err());
    }

    #[test]
    fn backoff_doubles_and_resets_after_a_stable_run() {
        let mut b = RestartBudget::new(Policy {
            backoff_initial_ms: 100,
            backoff_max_ms: 350,
            stable_after_s: 5.0,
            ..Policy::default()
        });
        assert_eq!(b.on_exit(1.0, 1.0, true), Decision::RestartAfter(0.1));
        assert_eq!(b.on_exit(1.5, 0.4, true), Decision::RestartAfter(0.2));
        assert_eq!(b.on_exit(2.0, 0.3, true), Decision::RestartAfter(0.35));
        // a stable run starts a new series
        assert_eq!(b.on_exit(20.0, 15.0, true), Decision::RestartAfter(0.1));
    }

    #[test]
    fn the_window_bounds_restarts() {
        let mut b = RestartBudget::new(Policy {
            max_restarts: 2,
            window_s: 10.0,
            ..Policy::default()
        });
        assert!(matches!(
            b.on_exit(0.0, 0.0, true),
            Decision::RestartAfter(_)
        ));
        assert!(matches!(
            b.on_exit(1.0, 0.0, true),
            Decision::RestartAfter(_)
        ));
        assert!(matches!(b.on_exit(2.0, 0.0, true), Decision::GiveUp(_)));
        assert_eq!(b.recent(2.0), 2);
        // once the old restarts leave the window there is budget again
        assert!(matches!(
            b.on_exit(12.0, 0.0, true),
            Decision::RestartAfter(_)
        ));
    }

    #[test]
    fn policies_decide_on_success_and_failure() {
        let mut never = RestartBudget::new(Policy {
            restart: Restart::Never,
            ..Policy::default()
        });
        assert_eq!(never.on_exit(0.0, 1.0, false), Decision::Finished);
        assert!(matches!(never.on_exit(0.0, 1.0, true), Decision::GiveUp(_)));
        let mut on_failure = RestartBudget::new(Policy::default());
        assert_eq!(on_failure.on_exit(0.0, 1.0, false), Decision::Finished);
        let mut always = RestartBudget::new(Policy {
            restart: Restart::Always,
            ..Policy::default()
        });
        assert!(matches!(
            always.on_exit(0.0, 1.0, false),
            Decision::RestartAfter(_)
        ));
    }
}
