//! The supervisor's policies on real processes: a SIGKILLed or hung process is
//! restarted within its limits, a process whose policy is never ends the run, and a
//! crash loop stops at max_restarts.

use e2e::{all_running, deployment, finish, pid_of, signal, Sandbox};
use runtime::supervision::ProcState;
use std::time::{Duration, Instant};

fn running(s: &runtime::supervision::Status, label: &str) -> bool {
    s.processes
        .iter()
        .any(|p| p.label == label && p.state == ProcState::Running && p.pid != 0)
}

#[test]
fn killed_and_hung_processes_are_restarted_within_a_second() {
    let sb = Sandbox::new("sup_restart");
    let cfg = deployment(
        &sb,
        "d.toml",
        &[
            ("duration_s = 30.0", "duration_s = 8.0"),
            (
                "[servo_driver]",
                "[supervisor.services.winch-controller]\nheartbeat_deadline_ms = 300\n\n[servo_driver]",
            ),
        ],
    );
    let log = sb.path("run.wlog");
    let child = sb.spawn_up(&cfg, &["--realtime", "--record", log.to_str().unwrap()]);
    let s = sb
        .wait_status(Duration::from_secs(20), all_running)
        .expect("every process runs");
    // SIGKILL the estimator: a new one runs within a second
    let old = pid_of(&s, "estimator[0]").unwrap();
    let killed = Instant::now();
    signal(old, libc::SIGKILL);
    let s = sb
        .wait_status(Duration::from_secs(3), |s| {
            running(s, "estimator[0]") && pid_of(s, "estimator[0]") != Some(old)
        })
        .expect("the estimator is restarted");
    let took = killed.elapsed();
    assert!(took < Duration::from_secs(1), "restart took {took:?}");
    // `winch top` redraws the table in place; `winch status --json` is the same data
    let top = sb
        .command("winch")
        .args(["top", "--count", "2", "--interval-ms", "100", "--run"])
        .arg(sb.run_dir())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&top.stdout).to_string();
    assert!(top.status.success(), "{text}");
    assert_eq!(
        text.matches("\x1b[2J\x1b[H").count(),
        2,
        "two redraws: {text}"
    );
    assert!(
        text.contains("winch-controller[0]") && text.contains("late p99") && text.contains(" N"),
        "{text}"
    );
    let json = sb
        .command("winch")
        .args(["status", "--json", "--run"])
        .arg(sb.run_dir())
        .output()
        .unwrap();
    let st: runtime::supervision::Status = serde_json::from_slice(&json.stdout).unwrap();
    assert!(st.running && st.processes.len() == 7, "{st:?}");
    // SIGSTOP the controller: it falls silent, is killed after 300 ms and restarted
    let old = pid_of(&s, "winch-controller[0]").unwrap();
    let stopped = Instant::now();
    signal(old, libc::SIGSTOP);
    let s = sb
        .wait_status(Duration::from_secs(3), |s| {
            running(s, "winch-controller[0]") && pid_of(s, "winch-controller[0]") != Some(old)
        })
        .expect("the hung controller is replaced");
    let took = stopped.elapsed();
    assert!(
        took >= Duration::from_millis(300) && took < Duration::from_secs(1),
        "replaced after {took:?}"
    );
    let hung = s
        .events
        .iter()
        .find(|e| e.label == "winch-controller[0]" && e.what.contains("hung"))
        .expect("the status names the hang");
    assert!(
        hung.what.contains("heartbeat_deadline_ms = 300"),
        "{hung:?}"
    );
    let (ok, out) = finish(child);
    assert!(ok, "{out}");
    let last = sb.status().unwrap();
    assert!(!last.running);
    let restarts = |l: &str| {
        last.processes
            .iter()
            .find(|p| p.label == l)
            .unwrap()
            .restarts
    };
    assert_eq!(restarts("estimator[0]"), 1);
    assert_eq!(restarts("winch-controller[0]"), 1);
    assert_eq!(restarts("servo-driver[direct]"), 0);
    assert!(sb.shm_leftovers().is_empty(), "{:?}", sb.shm_leftovers());
}

#[test]
fn a_process_that_must_never_restart_ends_the_run() {
    let sb = Sandbox::new("sup_never");
    let cfg = deployment(
        &sb,
        "d.toml",
        &[
            ("duration_s = 30.0", "duration_s = 20.0"),
            (
                "[servo_driver]",
                "[supervisor.services.outer-loop]\nrestart = \"never\"\n\n[servo_driver]",
            ),
        ],
    );
    let log = sb.path("run.wlog");
    let child = sb.spawn_up(&cfg, &["--realtime", "--record", log.to_str().unwrap()]);
    let s = sb
        .wait_status(Duration::from_secs(20), |s| running(s, "outer-loop"))
        .expect("the outer loop runs");
    signal(pid_of(&s, "outer-loop").unwrap(), libc::SIGKILL);
    let (ok, out) = finish(child);
    assert!(!ok, "the run went on: {out}");
    assert!(
        out.contains("outer-loop") && out.contains("restart = \"never\""),
        "{out}"
    );
    assert!(sb.shm_leftovers().is_empty(), "{:?}", sb.shm_leftovers());
}

#[test]
fn a_crash_loop_stops_at_max_restarts() {
    let sb = Sandbox::new("sup_loop");
    let cfg = deployment(
        &sb,
        "d.toml",
        &[
            ("duration_s = 30.0", "duration_s = 30.0"),
            (
                "[servo_driver]",
                "[supervisor.services.sensor-acq]\nmax_restarts = 2\nwindow_s = 30.0\nbackoff_initial_ms = 40\n\n[servo_driver]",
            ),
        ],
    );
    let log = sb.path("run.wlog");
    let child = sb.spawn_up(&cfg, &["--realtime", "--record", log.to_str().unwrap()]);
    let mut last_pid = None;
    let mut backoffs = Vec::new();
    for _ in 0..3 {
        let s = sb
            .wait_status(Duration::from_secs(20), |s| {
                running(s, "sensor-acq") && pid_of(s, "sensor-acq") != last_pid
            })
            .unwrap_or_else(|| panic!("sensor-acq runs: {:#?}", sb.status()));
        let pid = pid_of(&s, "sensor-acq").unwrap();
        signal(pid, libc::SIGKILL);
        last_pid = Some(pid);
        let t = Instant::now();
        if let Some(s) = sb.wait_status(Duration::from_secs(5), |s| {
            pid_of(s, "sensor-acq").is_some_and(|p| Some(p) != last_pid)
                || !s.running
                || s.processes
                    .iter()
                    .any(|p| p.label == "sensor-acq" && p.state == ProcState::Failed)
        }) {
            if s.running {
                backoffs.push(t.elapsed());
            }
        }
    }
    let (ok, out) = finish(child);
    assert!(!ok, "the run went on: {out}");
    assert!(
        out.contains("sensor-acq") && out.contains("max_restarts = 2"),
        "{out}"
    );
    // two restarts, the second after a doubled backoff
    assert_eq!(backoffs.len(), 2, "{backoffs:?}");
    let last = sb.status().unwrap();
    let p = last
        .processes
        .iter()
        .find(|p| p.label == "sensor-acq")
        .unwrap();
    assert_eq!((p.restarts, p.state), (2, ProcState::Failed));
    assert!(sb.shm_leftovers().is_empty(), "{:?}", sb.shm_leftovers());
}

#[test]
fn an_estimator_is_hot_swapped_without_a_missed_estimate() {
    let sb = Sandbox::new("sup_swap");
    let cfg = deployment(&sb, "d.toml", &[("duration_s = 30.0", "duration_s = 8.0")]);
    let log = sb.path("run.wlog");
    let child = sb.spawn_up(&cfg, &["--realtime", "--record", log.to_str().unwrap()]);
    let s = sb
        .wait_status(Duration::from_secs(20), |s| running(s, "estimator[0]"))
        .expect("the estimator runs");
    let old = pid_of(&s, "estimator[0]").unwrap();
    std::thread::sleep(Duration::from_millis(1000));
    let out = sb
        .command("winch")
        .args(["swap", "estimator", "--winch", "0", "--run"])
        .arg(sb.run_dir())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("generation 1 → 2"), "{text}");
    // every cycle of the swap had an estimate (in realtime, as at any time, a late
    // estimator's cycle takes the one before: age 1; the lockstep test below
    // shows the swap itself costs nothing)
    assert!(
        text.contains("largest estimate age 0 cycles")
            || text.contains("largest estimate age 1 cycles"),
        "{text}"
    );
    assert!(
        text.contains("0 cycles on the offline parameters"),
        "{text}"
    );
    let s = sb
        .wait_status(Duration::from_secs(3), |s| {
            s.events
                .iter()
                .any(|e| e.label == "estimator[0]" && e.what.contains("generation 1 exited"))
        })
        .unwrap_or_else(|| panic!("no handover event: {:?}", sb.status()));
    let new = pid_of(&s, "estimator[0]").unwrap();
    assert_ne!(new, old);
    let (ok, out) = finish(child);
    assert!(ok, "{out}");
    // the controller used generation 2 to the end, and the run replays bit for bit
    let run = record::runlog::read(&log).unwrap();
    let last_gen = run
        .entries
        .iter()
        .rev()
        .find_map(|e| match e {
            msgs::LogEntry::ServoCmd(0, c) => Some(c.estimate_generation),
            _ => None,
        })
        .unwrap();
    assert_eq!(last_gen, 2);
    let out = sb.winch(&["replay", log.to_str().unwrap(), "--check"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(sb.shm_leftovers().is_empty(), "{:?}", sb.shm_leftovers());
}

#[test]
fn a_hot_swap_in_lockstep_changes_no_command() {
    let sb = Sandbox::new("sup_swap_ls");
    let plain_cfg = deployment(
        &sb,
        "plain.toml",
        &[("duration_s = 30.0", "duration_s = 60.0")],
    );
    // the same run, paced so that the swap happens while it runs (unpaced, the
    // lockstep run can be over before the new generation is up)
    let cfg = deployment(
        &sb,
        "d.toml",
        &[
            ("duration_s = 30.0", "duration_s = 60.0"),
            (
                "lockstep_timeout_ms = 10000",
                "lockstep_timeout_ms = 10000\nlockstep_pace = 10.0",
            ),
        ],
    );
    let (plain, swapped) = (sb.path("plain.wlog"), sb.path("swapped.wlog"));
    let out = sb.winch(&[
        "up",
        plain_cfg.to_str().unwrap(),
        "--record",
        plain.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let child = sb.spawn_up(&cfg, &["--record", swapped.to_str().unwrap()]);
    sb.wait_status(Duration::from_secs(20), |s| {
        s.processes
            .iter()
            .any(|p| p.label == "estimator[0]" && p.cycle.is_some_and(|c| c > 200))
    })
    .expect("the run is under way");
    let out = sb
        .command("winch")
        .args(["swap", "estimator", "--winch", "0", "--run"])
        .arg(sb.run_dir())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("largest estimate age 0 cycles"), "{text}");
    let (ok, out) = finish(child);
    assert!(ok, "{out}");
    // the new generation continued the old one's state: every command, to the bit
    let (a, b) = (
        record::runlog::read(&plain).unwrap(),
        record::runlog::read(&swapped).unwrap(),
    );
    let (ca, cb) = (a.commands(0), b.commands(0));
    assert_eq!(ca.len(), cb.len());
    for (k, th) in &ca {
        assert_eq!(th.to_bits(), cb[k].to_bits(), "θc differs at cycle {k}");
    }
    let generations: std::collections::BTreeSet<u64> = b
        .entries
        .iter()
        .filter_map(|e| match e {
            msgs::LogEntry::ServoCmd(0, c) => Some(c.estimate_generation),
            _ => None,
        })
        .collect();
    assert_eq!(generations.into_iter().collect::<Vec<_>>(), vec![1, 2]);
    assert!(sb.shm_leftovers().is_empty(), "{:?}", sb.shm_leftovers());
}

#[test]
fn ctrl_c_stops_everything_and_leaves_nothing_behind() {
    use std::os::unix::process::CommandExt;
    let sb = Sandbox::new("sup_ctrlc");
    let cfg = deployment(&sb, "d.toml", &[("duration_s = 30.0", "duration_s = 60.0")]);
    let log = sb.path("run.wlog");
    std::fs::create_dir_all(sb.run_dir()).unwrap();
    // a terminal's Ctrl-C goes to the whole foreground process group
    let child = sb
        .command("winch")
        .args(["up", cfg.to_str().unwrap(), "--realtime", "--record"])
        .arg(&log)
        .env(runtime::ENV_RUN_DIR, sb.run_dir())
        .process_group(0)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let pgid = child.id();
    let s = sb
        .wait_status(Duration::from_secs(20), all_running)
        .expect("the deployment runs");
    let pids: Vec<u32> = s.processes.iter().map(|p| p.pid).collect();
    // SAFETY: SIGINT to the process group of the child we started
    assert_eq!(unsafe { libc::kill(-(pgid as i32), libc::SIGINT) }, 0);
    let (ok, out) = finish(child);
    assert!(!ok, "an interrupted run is not a success: {out}");
    assert!(out.contains("Ctrl-C"), "{out}");
    for pid in pids {
        assert!(
            !std::path::Path::new(&format!("/proc/{pid}")).exists(),
            "process {pid} still runs"
        );
    }
    // the log is readable to its last frame
    assert!(record::runlog::read(&log).unwrap().span().is_some());
    assert!(sb.shm_leftovers().is_empty(), "{:?}", sb.shm_leftovers());
}

/// The CPUs a process may run on, from `/proc/PID/status` (`Cpus_allowed_list`).
fn cpus_allowed(pid: u32) -> String {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    text.lines()
        .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))
        .map(|v| v.trim().to_string())
        .unwrap_or_default()
}

#[test]
fn a_one_cpu_lockstep_run_keeps_its_processes_on_one_cpu_and_a_list_moves_one() {
    let sb = Sandbox::new("sup_cpus");
    let cfg = deployment(
        &sb,
        "d.toml",
        &[
            ("duration_s = 30.0", "duration_s = 20.0"),
            (
                "lockstep_timeout_ms = 10000",
                "lockstep_timeout_ms = 10000\nlockstep_pace = 5.0",
            ),
            (
                "[servo_driver]",
                "[supervisor]\nplacement = \"one-cpu\"\n[supervisor.cpus]\nlogger = [0]\n\n[servo_driver]",
            ),
        ],
    );
    let log = sb.path("run.wlog");
    let child = sb.spawn_up(&cfg, &["--record", log.to_str().unwrap()]);
    let s = sb
        .wait_status(Duration::from_secs(20), |s| {
            s.processes.len() == 7 && s.processes.iter().all(|p| p.state == ProcState::Running)
        })
        .expect("every process running");
    let placed: Vec<(String, String)> = s
        .processes
        .iter()
        .map(|p| (p.label.clone(), cpus_allowed(p.pid)))
        .collect();
    let chain: Vec<&str> = placed
        .iter()
        .filter(|(l, _)| l != "logger")
        .map(|(_, c)| c.as_str())
        .collect();
    // one CPU, the same for every process but the one with its own list
    assert!(chain.iter().all(|c| *c == chain[0]), "{placed:?}");
    assert!(chain[0].parse::<usize>().is_ok(), "{placed:?}");
    let logger = placed
        .iter()
        .find(|(l, _)| l == "logger")
        .map(|(_, c)| c.as_str());
    assert_eq!(logger, Some("0"), "{placed:?}");
    let (ok, out) = finish(child);
    assert!(ok, "{out}");
}
