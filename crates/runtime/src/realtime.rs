//! Real-time settings of a realtime deployment (`[realtime]`): the scheduling class
//! and priority of each service, memory locking, and the bus slot (the phase of the
//! cycle by which the servo drivers put the cycle's commands on the bus). Lockstep runs ignore the
//! scheduling and locking (they are paced by their data, not by the clock; their
//! processes run SCHED_BATCH).
//!
//! ```toml
//! [realtime]
//! scheduling = "fifo"        # or "other" (the default: the normal time-sharing class)
//! lock_memory = true         # mlockall in every process: no page fault in a cycle
//! bus_phase = 0.75           # the bus slot: the latest a driver waits for the commands
//! [realtime.priority]        # SCHED_FIFO priorities by binary name (1..=99)
//! logger = 20
//! ```
//!
//! The default priorities follow the cycle's chain: the clock master highest (its
//! wake-up is the cycle's release), then the bus slot, then each stage after the one
//! that feeds it (a winch's command is done as soon as its estimate is in, and in
//! an overload the commands, which have the deadline, win over the estimates, which
//! a controller can wait out), and the logger below the whole control path; the
//! supervisor keeps the normal class. A
//! refusal by the system (no privilege, no real-time budget) is one line naming the
//! service and the setting, never a silent fallback.

use msgs::ServiceKind;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::os::unix::process::CommandExt;
use std::process::Command;

/// The scheduling class of a realtime deployment's services.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scheduling {
    /// The normal time-sharing class (SCHED_OTHER).
    #[default]
    Other,
    /// SCHED_FIFO at each service's priority (the supervisor stays SCHED_OTHER).
    Fifo,
}

/// `[realtime]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RealtimeSection {
    /// The services' scheduling class.
    #[serde(default)]
    pub scheduling: Scheduling,
    /// Lock every process's memory (`mlockall(MCL_CURRENT | MCL_FUTURE)`).
    #[serde(default)]
    pub lock_memory: bool,
    /// The bus slot, as a fraction of the cycle after its release: the latest a
    /// servo driver waits for the cycle's commands (a direct-bus driver sends them
    /// once all are in; a CANopen master sends its SYNC at the slot). A command that
    /// comes later missed its cycle, and the driver's watchdog stood in.
    #[serde(default = "default_bus_phase")]
    pub bus_phase: f64,
    /// SCHED_FIFO priorities by binary name, over the defaults.
    #[serde(default)]
    pub priority: BTreeMap<String, i32>,
}

fn default_bus_phase() -> f64 {
    0.75
}

impl Default for RealtimeSection {
    fn default() -> Self {
        RealtimeSection {
            scheduling: Scheduling::Other,
            lock_memory: false,
            bus_phase: default_bus_phase(),
            priority: BTreeMap::new(),
        }
    }
}

/// The default SCHED_FIFO priority of a service (`None`: the normal class).
pub fn default_priority(kind: ServiceKind) -> Option<i32> {
    match kind {
        ServiceKind::FakeHardware => Some(80),
        ServiceKind::ServoDriver => Some(75),
        ServiceKind::SensorAcq => Some(70),
        ServiceKind::OuterLoop => Some(65),
        ServiceKind::WinchController => Some(60),
        ServiceKind::Estimator => Some(55),
        ServiceKind::Logger => Some(20),
        ServiceKind::Supervisor => None,
    }
}

impl RealtimeSection {
    /// Checks the section: `(key, reason)` of the first bad entry.
    pub fn check(&self) -> Result<(), (String, String)> {
        if !(self.bus_phase.is_finite() && self.bus_phase > 0.0 && self.bus_phase < 1.0) {
            return Err((
                "realtime.bus_phase".into(),
                format!(
                    "{} must be between 0 and 1 (a fraction of the cycle)",
                    self.bus_phase
                ),
            ));
        }
        for (name, &p) in &self.priority {
            let key = format!("realtime.priority.{name}");
            if !ServiceKind::ALL.iter().any(|k| k.binary() == name) {
                return Err((key, "is not a service's binary name".into()));
            }
            if !(1..=99).contains(&p) {
                return Err((key, format!("{p} is not a SCHED_FIFO priority (1 to 99)")));
            }
        }
        Ok(())
    }

    /// The SCHED_FIFO priority `kind` runs at in this deployment (`None`: normal
    /// class), given whether the run is realtime.
    pub fn priority(&self, kind: ServiceKind, realtime: bool) -> Option<i32> {
        if !realtime || self.scheduling != Scheduling::Fifo {
            return None;
        }
        self.priority
            .get(kind.binary())
            .copied()
            .or(default_priority(kind))
    }

    /// Whether the processes lock their memory in this run.
    pub fn locks_memory(&self, realtime: bool) -> bool {
        realtime && self.lock_memory
    }
}

/// `cmd`'s process runs SCHED_FIFO at `priority` from before it executes; a refusal
/// fails its spawn with the system's error.
pub fn fifo(cmd: &mut Command, priority: i32) {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: between fork and exec the closure makes one system call
    // (async-signal-safe) on a parameter built before the fork.
    unsafe {
        cmd.pre_exec(move || {
            if libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
}

/// `cmd`'s process runs SCHED_BATCH from before it executes: a process it wakes does
/// not preempt it, so a lockstep cycle's chain on one CPU runs each process until
/// it waits (a switch per wake-up, not two). Needs no privilege; a refusal is
/// ignored (the normal class is as correct, only slower).
pub fn batch(cmd: &mut Command) {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: between fork and exec the closure makes one system call
    // (async-signal-safe) on a parameter built before the fork.
    unsafe {
        cmd.pre_exec(move || {
            libc::sched_setscheduler(0, libc::SCHED_BATCH, &param);
            Ok(())
        });
    }
}

/// Why a SCHED_FIFO spawn was refused, in one line naming `what` and the setting.
pub fn refusal(what: &str, priority: i32, e: &std::io::Error) -> String {
    let why = match e.raw_os_error() {
        Some(libc::EPERM) => {
            "the system refused it (no CAP_SYS_NICE, RLIMIT_RTPRIO too low, or no real-time budget in this cgroup)"
        }
        Some(libc::EINVAL) => "not a valid priority on this system",
        _ => "the system refused it",
    };
    format!("{what}: SCHED_FIFO priority {priority} (realtime.scheduling = \"fifo\"): {why}: {e}")
}

/// Locks this process's memory, now and to come (`[realtime] lock_memory`).
pub fn lock_memory() -> Result<(), String> {
    // SAFETY: mlockall takes flags only
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
        let e = std::io::Error::last_os_error();
        return Err(format!(
            "cannot lock memory (realtime.lock_memory = true): {e} (needs CAP_IPC_LOCK or a large enough RLIMIT_MEMLOCK)"
        ));
    }
    Ok(())
}

/// Timed waits of this process end when asked: the kernel's timer slack (50 µs
/// by default for the normal class) set to its least.
pub fn no_timer_slack() {
    // SAFETY: PR_SET_TIMERSLACK takes a plain value
    unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0) };
}

/// This process leaves the real-time class for the normal one, at a low weight
/// (its work is done: what it does now must not hold up those still working).
pub fn retire() {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: this process's own policy and nice value
    unsafe {
        libc::sched_setscheduler(0, libc::SCHED_OTHER, &param);
        libc::setpriority(libc::PRIO_PROCESS, 0, 10);
    }
}

/// This process's scheduling policy and priority, as the kernel has them.
pub fn current() -> (i32, i32) {
    // SAFETY: plain queries of this process
    let policy = unsafe { libc::sched_getscheduler(0) };
    let mut param = libc::sched_param { sched_priority: 0 };
    unsafe { libc::sched_getparam(0, &mut param) };
    (policy, param.sched_priority)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn section(text: &str) -> RealtimeSection {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn priorities_follow_the_chain_and_entries_override_them() {
        let s = section("scheduling = \"fifo\"\n[priority]\nlogger = 5\n");
        assert_eq!(s.priority(ServiceKind::Logger, true), Some(5));
        assert_eq!(s.priority(ServiceKind::FakeHardware, true), Some(80));
        assert_eq!(s.priority(ServiceKind::Supervisor, true), None);
        let chain = [
            ServiceKind::FakeHardware,
            ServiceKind::ServoDriver,
            ServiceKind::SensorAcq,
            ServiceKind::OuterLoop,
            ServiceKind::WinchController,
            ServiceKind::Estimator,
        ];
        for w in chain.windows(2) {
            assert!(s.priority(w[0], true) > s.priority(w[1], true), "{w:?}");
        }
        // lockstep, or the normal class: no priority
        assert_eq!(s.priority(ServiceKind::FakeHardware, false), None);
        assert_eq!(
            section("").priority(ServiceKind::FakeHardware, true),
            None,
            "the default is the normal class"
        );
        assert!(section("lock_memory = true").locks_memory(true));
        assert!(!section("lock_memory = true").locks_memory(false));
    }

    #[test]
    fn bad_entries_name_their_key() {
        let e = section("[priority]\nloger = 5\n").check().unwrap_err();
        assert_eq!(e.0, "realtime.priority.loger");
        let e = section("[priority]\nlogger = 100\n").check().unwrap_err();
        assert_eq!(e.0, "realtime.priority.logger");
        assert!(e.1.contains("1 to 99"), "{}", e.1);
        let e = section("bus_phase = 1.5").check().unwrap_err();
        assert_eq!(e.0, "realtime.bus_phase");
        assert!(section("bus_phase = 0.5").check().is_ok());
    }

    #[test]
    fn a_fifo_child_runs_at_its_priority() {
        // this machine, like CI's, runs as root: SCHED_FIFO is allowed
        let mut cmd = Command::new("sh");
        cmd.args(["-c", "grep -E '^(policy|prio) ' /proc/self/sched"]);
        fifo(&mut cmd, 7);
        let out = cmd.output().unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        let field = |name: &str| {
            text.lines()
                .find(|l| l.starts_with(name))
                .and_then(|l| l.split_whitespace().last())
                .map(str::to_string)
        };
        // policy 1 is SCHED_FIFO; the kernel's prio is 99 - priority
        assert_eq!(field("policy").as_deref(), Some("1"), "{text}");
        assert_eq!(field("prio").as_deref(), Some("92"), "{text}");
    }

    #[test]
    fn a_refusal_is_one_line_naming_the_service_and_the_setting() {
        let e = std::io::Error::from_raw_os_error(libc::EPERM);
        let line = refusal("supervisor: estimator 3", 55, &e);
        assert!(
            line.starts_with("supervisor: estimator 3: SCHED_FIFO priority 55"),
            "{line}"
        );
        assert!(
            line.contains("realtime.scheduling") && line.contains("CAP_SYS_NICE"),
            "{line}"
        );
        assert_eq!(line.lines().count(), 1);
    }
}
