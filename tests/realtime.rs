//! Real time as a deployment's property: the processes run at the scheduling the
//! deployment sets (SCHED_FIFO along the cycle's chain, memory locked), a system
//! that refuses it says so on one line, and a driver of a whole bus that dies takes
//! that bus's axes to their fail-safe together while the other bus runs on.

use e2e::{deployment_from, pid_of, signal, Sandbox};
use msgs::LogEntry;
use record::runlog;
use runtime::supervision::ProcState;
use std::collections::BTreeMap;
use std::time::Duration;

/// (policy, rt_priority) of a process, from /proc/PID/stat (fields 41 and 40).
fn scheduling(pid: u32) -> Option<(u32, u32)> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let f: Vec<&str> = stat[stat.rfind(')')? + 2..].split_whitespace().collect();
    // after the name, field n of the line is f[n - 3]
    Some((f.get(38)?.parse().ok()?, f.get(37)?.parse().ok()?))
}

/// Locked memory of a process [kB].
fn locked_kb(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status
        .lines()
        .find(|l| l.starts_with("VmLck:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

#[test]
fn a_realtime_run_takes_its_scheduling_from_the_deployment() {
    let sb = Sandbox::new("rt_sched");
    let cfg = deployment_from(
        &sb,
        "lab.toml",
        "lab.toml",
        &[
            ("duration_s = 30.0", "duration_s = 4.0"),
            (
                "bus_phase = 0.75",
                "bus_phase = 0.75\n[realtime.priority]\nlogger = 12",
            ),
        ],
    );
    let child = sb.spawn_up(
        &cfg,
        &[
            "--realtime",
            "--record",
            sb.path("r.wlog").to_str().unwrap(),
        ],
    );
    let s = sb
        .wait_status(Duration::from_secs(30), e2e::all_running)
        .expect("every process runs");
    let mut seen = BTreeMap::new();
    for p in &s.processes {
        let (policy, prio) = scheduling(p.pid).expect("/proc/PID/stat");
        let kind = msgs::ServiceKind::ALL
            .into_iter()
            .find(|k| k.binary() == p.service)
            .unwrap();
        let want = match kind {
            msgs::ServiceKind::Logger => 12,
            k => runtime::realtime::default_priority(k).unwrap() as u32,
        };
        assert_eq!(
            (policy, prio),
            (1, want),
            "{}: SCHED_FIFO at {want}",
            p.label
        );
        assert!(
            locked_kb(p.pid).unwrap_or(0) > 0,
            "{}: memory not locked",
            p.label
        );
        seen.insert(p.service.clone(), prio);
    }
    assert_eq!(
        scheduling(s.supervisor_pid).unwrap().0,
        0,
        "the supervisor keeps the normal class"
    );
    assert!(
        seen["fake-hardware"] > seen["servo-driver"] && seen["servo-driver"] > seen["sensor-acq"]
    );
    println!("priorities: {seen:?}");
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(sb.shm_leftovers().is_empty(), "{:?}", sb.shm_leftovers());
}

#[test]
fn a_refused_priority_is_one_line_naming_the_service_and_the_setting() {
    let sb = Sandbox::new("rt_refused");
    let cfg = deployment_from(
        &sb,
        "single.toml",
        "d.toml",
        &[("duration_s = 30.0", "duration_s = 2.0")],
    );
    // without CAP_SYS_NICE (root's RLIMIT_RTPRIO is 0): SCHED_FIFO is refused
    let out = std::process::Command::new("setpriv")
        .args(["--bounding-set", "-sys_nice", "--inh-caps", "-sys_nice"])
        .arg(e2e::bin("winch"))
        .args(["up", cfg.to_str().unwrap(), "--realtime", "--record"])
        .arg(sb.path("r.wlog"))
        .env(runtime::ENV_PREFIX, &sb.prefix)
        .env(runtime::ENV_ROOT, sb.dir.join("iox2"))
        .env(runtime::ENV_RUN_DIR, sb.run_dir())
        .output()
        .expect("setpriv (util-linux) runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    // the supervisor's one line says who, what and why (the run's end repeats it
    // in the events it lists)
    let line: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("supervisor: logger: SCHED_FIFO priority 20"))
        .collect();
    assert_eq!(line.len(), 1, "{err}");
    assert!(
        line[0].contains("realtime.scheduling") && line[0].contains("Operation not permitted"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(sb.shm_leftovers().is_empty(), "{:?}", sb.shm_leftovers());
}

#[test]
fn a_killed_bus_driver_holds_its_axes_and_leaves_the_other_bus_alone() {
    let sb = Sandbox::new("rt_bus_kill");
    let cfg = deployment_from(
        &sb,
        "lab.toml",
        "lab.toml",
        &[
            ("duration_s = 30.0", "duration_s = 8.0"),
            (
                "bus = \"direct\" ",
                "bus = [\"direct:a\", \"direct:a\", \"direct:b\", \"direct:b\"] ",
            ),
            (
                "[supervisor.services.logger]",
                "[supervisor.services.servo-driver]\nbackoff_initial_ms = 300\n[supervisor.services.logger]",
            ),
        ],
    );
    let log = sb.path("run.wlog");
    let child = sb.spawn_up(&cfg, &["--realtime", "--record", log.to_str().unwrap()]);
    let label = "servo-driver[direct:a]";
    let s = sb
        .wait_status(Duration::from_secs(30), |s| {
            s.processes
                .iter()
                .any(|p| p.label == label && p.cycle.is_some_and(|c| c >= 600))
        })
        .expect("bus a's driver runs 600 cycles");
    assert!(
        pid_of(&s, "servo-driver[direct:b]").is_some(),
        "two drivers: {:?}",
        s.processes
    );
    let old = pid_of(&s, label).unwrap();
    signal(old, libc::SIGKILL);
    sb.wait_status(Duration::from_secs(5), |s| {
        s.processes.iter().any(|p| {
            p.label == label && p.state == ProcState::Running && p.pid != old && p.pid != 0
        })
    })
    .expect("bus a's driver is restarted");
    let out = child.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "the run failed: {text}");

    let log = runlog::read(&log).unwrap();
    let mut truth: BTreeMap<(u8, u64), msgs::TruthMsg> = BTreeMap::new();
    for e in &log.entries {
        if let LogEntry::Truth(i, t) = e {
            truth.insert((*i, t.stamp), *t);
        }
    }
    let missed = |w: u8| -> Vec<u64> {
        truth
            .iter()
            .filter(|((i, _), t)| *i == w && t.missed == 1)
            .map(|((_, k), _)| *k)
            .collect()
    };
    // the outage: the longest run of cycles in which no drive command of bus a
    // reached its drive (the truth has no bus time)
    let dead = |w: u8| -> Vec<u64> {
        truth
            .iter()
            .filter(|((i, _), t)| *i == w && t.missed == 1 && t.bus_us == 0.0)
            .map(|((_, k), _)| *k)
            .collect()
    };
    let longest_run = |v: &[u64]| -> (u64, u64) {
        let mut best = (0, 0);
        let mut start = 0;
        for j in 0..v.len() {
            if j == 0 || v[j] != v[j - 1] + 1 {
                start = j;
            }
            if v[j] - v[start] > best.1 - best.0 {
                best = (v[start], v[j]);
            }
        }
        best
    };
    let (from, to) = longest_run(&dead(0));
    println!(
        "bus a dead from cycle {from} to {to}; winch 0 missed {:?}",
        missed(0)
    );
    assert!(
        to - from >= 20,
        "the outage shows on winch 0: {:?}",
        dead(0)
    );
    assert_eq!(longest_run(&dead(1)), (from, to), "winch 1 with it");
    // the other bus ran on
    for w in [2u8, 3] {
        let m: Vec<u64> = missed(w)
            .into_iter()
            .filter(|k| (from..=to).contains(k))
            .collect();
        assert!(
            m.is_empty(),
            "winch {w} (bus b) missed cycles {m:?} during bus a's outage"
        );
    }
    // the held axes keep their tension within the lab's bounds, the shaft still
    for w in [0u8, 1] {
        // (the servo input lags the held command by the servo's delay, 3 cycles)
        let held = truth[&(w, from + 5)].theta_c_applied;
        let mut f_range = (f64::INFINITY, f64::NEG_INFINITY);
        for k in from + 5..=to {
            let t = truth[&(w, k)];
            assert_eq!(
                t.theta_c_applied, held,
                "winch {w} cycle {k}: the drive let go"
            );
            f_range = (f_range.0.min(t.f), f_range.1.max(t.f));
        }
        println!(
            "winch {w}: tension {:.3}..{:.3} N while its driver was dead",
            f_range.0, f_range.1
        );
        assert!(
            f_range.0 > 2.0 && f_range.1 < 15.0,
            "winch {w}: {f_range:?}"
        );
        // and come back: half a second after the restart its commands go through
        // again (a loaded machine may still drop the odd one), without a jump
        let after: Vec<&msgs::TruthMsg> = truth
            .iter()
            .filter(|((i, k), _)| *i == w && *k > to + 100)
            .map(|(_, t)| t)
            .collect();
        let late = after.iter().filter(|t| t.missed == 1).count();
        assert!(
            after.len() > 200 && late * 50 <= after.len(),
            "winch {w}: {late} of {} cycles after the restart missed",
            after.len()
        );
        let steps = (from.saturating_sub(1)..to + 200)
            .map(|k| (truth[&(w, k + 1)].theta_c_applied - truth[&(w, k)].theta_c_applied).abs())
            .fold(0.0, f64::max);
        assert!(
            steps <= 0.5,
            "winch {w}: a command step of {steps} rad (max_step 0.5)"
        );
    }
    assert!(sb.shm_leftovers().is_empty(), "{:?}", sb.shm_leftovers());
}
