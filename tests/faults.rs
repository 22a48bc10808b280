//! Faults of the stack's owners and of a hot swap, on real processes: a hot swap to a
//! binary that exits or hangs rolls back (the old generation serves on); SIGKILL of
//! the supervisor, SIGTERM or SIGHUP to `winch` and SIGKILL of `winch` leave no
//! process running and nothing in /dev/shm; `winch clean` removes what a dead
//! `winch` left.

use e2e::{all_running, deployment, finish, pid_of, signal, text, Sandbox};
use runtime::supervision::Status;
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

/// Waits up to `timeout` until none of `pids` runs; returns the ones that still do.
fn wait_gone(pids: &[u32], timeout: Duration) -> Vec<u32> {
    let until = Instant::now() + timeout;
    loop {
        let left: Vec<u32> = pids
            .iter()
            .copied()
            .filter(|&p| runtime::signals::alive(p))
            .collect();
        if left.is_empty() || Instant::now() > until {
            return left;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn swap(sb: &Sandbox, binary: Option<&Path>) -> (bool, String) {
    let mut c = sb.command("winch");
    c.args(["swap", "estimator", "--winch", "0", "--run"])
        .arg(sb.run_dir());
    if let Some(b) = binary {
        c.arg("--binary").arg(b);
    }
    let out = c.output().unwrap();
    (out.status.success(), text(&out))
}

/// The largest estimate age [cycles] of winch 0's commands from cycle `from` on.
fn max_estimate_age(log: &Path, from: u64) -> u64 {
    let run = record::runlog::read(log).unwrap();
    run.entries
        .iter()
        .filter_map(|e| match e {
            msgs::LogEntry::ServoCmd(0, c) if c.stamp >= from => Some(match c.estimate_stamp {
                msgs::NO_STAMP => u64::MAX,
                k => c.stamp.saturating_sub(k),
            }),
            _ => None,
        })
        .max()
        .unwrap()
}

#[test]
fn a_hot_swap_to_a_binary_that_exits_or_hangs_rolls_back() {
    let sb = Sandbox::new("fault_swap");
    let cfg = deployment(
        &sb,
        "d.toml",
        &[
            ("duration_s = 30.0", "duration_s = 14.0"),
            (
                "[servo_driver]",
                "[supervisor.services.estimator]\nstartup_timeout_ms = 1500\n\n[servo_driver]",
            ),
        ],
    );
    // a wrapper that hangs, and starts a child of its own
    let children = sb.path("children");
    let hang = sb.path("hang.sh");
    std::fs::write(
        &hang,
        format!(
            "#!/bin/sh\nsleep 600 &\necho $! > {}\nwait\n",
            children.display()
        ),
    )
    .unwrap();
    std::process::Command::new("chmod")
        .args(["+x", hang.to_str().unwrap()])
        .status()
        .unwrap();
    let log = sb.path("run.wlog");
    let child = sb.spawn_up(&cfg, &["--realtime", "--record", log.to_str().unwrap()]);
    let s = sb
        .wait_status(Duration::from_secs(20), all_running)
        .expect("the deployment runs");
    let old = pid_of(&s, "estimator[0]").unwrap();
    std::thread::sleep(Duration::from_millis(500));

    // a binary that exits at once: the old generation serves on
    let (ok, out) = swap(&sb, Some(Path::new("/bin/false")));
    assert!(!ok, "{out}");
    assert!(
        out.contains("generation 2 exited") && out.contains("generation 1 serves on"),
        "{out}"
    );
    assert_eq!(out.lines().filter(|l| l.contains("failed")).count(), 1);
    // a binary that hangs: killed with its child after the start-up timeout
    let (ok, out) = swap(&sb, Some(&hang));
    assert!(!ok, "{out}");
    assert!(
        out.contains("generation 2 hung") && out.contains("generation 1 serves on"),
        "{out}"
    );
    let grandchild: u32 = std::fs::read_to_string(&children)
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    assert!(
        wait_gone(&[grandchild], Duration::from_secs(2)).is_empty(),
        "the wrapper's child {grandchild} runs on"
    );
    // (the status is rewritten every 250 ms)
    let back = sb.wait_status(Duration::from_secs(2), |s| {
        pid_of(s, "estimator[0]") == Some(old)
    });
    assert!(back.is_some(), "{:?}", sb.status());
    // and the old generation still hands over to a good one
    let (ok, out) = swap(&sb, None);
    assert!(ok, "{out}");
    assert!(out.contains("generation 1 → 2"), "{out}");

    let (ok, out) = finish(child);
    assert!(ok, "{out}");
    let s = sb.status().unwrap();
    let est = s
        .processes
        .iter()
        .find(|p| p.label == "estimator[0]")
        .unwrap();
    assert_eq!(est.restarts, 0, "{s:?}");
    // every command after the first 2 s had a fresh estimate (one of the last few
    // cycles, however loaded the machine), through both failed swaps
    let age = max_estimate_age(&log, 400);
    assert!(age <= 20, "an estimate {age} cycles old");
    assert!(sb.shm_leftovers().is_empty(), "{:?}", sb.shm_leftovers());
}

#[test]
fn sigkill_of_the_supervisor_stops_every_process_and_leaves_no_shared_memory() {
    let sb = Sandbox::new("fault_supkill");
    let cfg = deployment(&sb, "d.toml", &[]);
    let log = sb.path("run.wlog");
    let child = sb.spawn_up(&cfg, &["--realtime", "--record", log.to_str().unwrap()]);
    let s = sb
        .wait_status(Duration::from_secs(20), all_running)
        .expect("the deployment runs");
    let pids: Vec<u32> = s.processes.iter().map(|p| p.pid).collect();
    let t = Instant::now();
    signal(s.supervisor_pid, libc::SIGKILL);
    let (ok, out) = finish(child);
    assert!(!ok, "{out}");
    assert!(out.contains("the supervisor died (SIGKILL)"), "{out}");
    assert!(t.elapsed() < Duration::from_secs(10), "{:?}", t.elapsed());
    assert_eq!(wait_gone(&pids, Duration::ZERO), Vec::<u32>::new(), "{out}");
    assert!(sb.shm_leftovers().is_empty(), "{:?}", sb.shm_leftovers());
    // what was written stays readable
    assert!(record::runlog::read(&log).unwrap().span().is_some());
}

/// `winch up` with the default run directory (`/tmp/winch-run-<pid>-…`), which it
/// is found by; returns the child, the directory and the status once all runs.
#[allow(clippy::zombie_processes)] // a failed start panics the test; the test waits
fn up_default_dir(sb: &Sandbox, log: &Path) -> (Child, PathBuf, Status) {
    let cfg = deployment(sb, "d.toml", &[]);
    let child = sb
        .command("winch")
        .args(["up", cfg.to_str().unwrap(), "--realtime", "--record"])
        .arg(log)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let tag = format!("winch-run-{}-", child.id());
    let until = Instant::now() + Duration::from_secs(20);
    loop {
        let dir = std::fs::read_dir(std::env::temp_dir())
            .unwrap()
            .filter_map(Result::ok)
            .map(|e| e.path())
            .find(|p| p.file_name().unwrap().to_string_lossy().starts_with(&tag));
        let status = dir.as_ref().and_then(|d| {
            let text = std::fs::read_to_string(d.join("status.json")).ok()?;
            serde_json::from_str::<Status>(&text).ok()
        });
        if let (Some(d), Some(s)) = (dir, status.filter(all_running)) {
            return (child, d, s);
        }
        assert!(Instant::now() < until, "the deployment did not come up");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn sigterm_or_sighup_to_winch_stops_the_run_as_ctrl_c_does() {
    for (sig, name) in [(libc::SIGTERM, "SIGTERM"), (libc::SIGHUP, "SIGHUP")] {
        let sb = Sandbox::new(&format!("fault_{name}"));
        let log = sb.path("run.wlog");
        let (child, dir, s) = up_default_dir(&sb, &log);
        let mut pids: Vec<u32> = s.processes.iter().map(|p| p.pid).collect();
        pids.push(s.supervisor_pid);
        signal(child.id(), sig);
        let (ok, out) = finish(child);
        assert!(!ok, "{name}: {out}");
        assert!(out.contains(&format!("stopped by {name}")), "{out}");
        assert_eq!(wait_gone(&pids, Duration::ZERO), Vec::<u32>::new(), "{out}");
        assert!(!dir.exists(), "{} stays", dir.display());
        assert!(sb.shm_leftovers().is_empty(), "{:?}", sb.shm_leftovers());
        assert!(record::runlog::read(&log).unwrap().span().is_some());
    }
}

#[test]
fn sigkill_of_winch_ends_the_run_and_winch_clean_removes_its_directory() {
    let sb = Sandbox::new("fault_winchkill");
    let log = sb.path("run.wlog");
    let (mut child, dir, s) = up_default_dir(&sb, &log);
    let mut pids: Vec<u32> = s.processes.iter().map(|p| p.pid).collect();
    pids.push(s.supervisor_pid);
    let winch_pid = child.id();
    signal(winch_pid, libc::SIGKILL);
    let _ = child.wait();
    // the supervisor gets SIGTERM and ends the run
    assert_eq!(wait_gone(&pids, Duration::from_secs(10)), Vec::<u32>::new());
    assert!(sb.shm_leftovers().is_empty(), "{:?}", sb.shm_leftovers());
    // the run directory of the dead winch is left for `winch clean` (or the next
    // `winch up`, which a parallel test may start first)
    let existed = dir.exists();
    let out = sb.winch(&["clean"]);
    let said = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(out.status.success(), "{said}");
    assert!(!dir.exists(), "{} stays: {said}", dir.display());
    if existed {
        assert!(said.contains(&format!("winch pid {winch_pid}")), "{said}");
    }
}

/// Runs `winch ARGS…`, which must fail with one line; returns it.
fn one_line_error(sb: &Sandbox, args: &[&str]) -> String {
    let out = sb.winch(args);
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!out.status.success(), "{args:?} succeeded");
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    assert!(!err.contains("panicked"), "{err}");
    err
}

#[test]
fn bad_deployments_and_options_are_one_line_at_the_users_line_or_key() {
    let sb = Sandbox::new("fault_input");
    let lab = |name: &str, from: &str, to: &str| {
        e2e::deployment_from(&sb, "lab.toml", name, &[(from, to)])
            .display()
            .to_string()
    };
    let line_of = |file: &str, needle: &str| {
        std::fs::read_to_string(file)
            .unwrap()
            .lines()
            .position(|l| l.starts_with(needle))
            .unwrap()
            + 1
    };
    // the user's line and column, not those of a re-written text
    let f = lab("w.toml", "winches = 4 ", "winches = -1 ");
    let e = one_line_error(&sb, &["up", &f, "--lockstep", "--duration", "1"]);
    let at = format!("{f}: line {}, column 11:", line_of(&f, "winches = -1"));
    assert!(e.contains(&at), "{e}");
    let f = lab("m.toml", "mass = 15.0", "mas = 15.0");
    let e = one_line_error(&sb, &["up", &f, "--lockstep"]);
    let at = format!(
        "{f}: line {}, column 1: unknown field `mas`",
        line_of(&f, "mas =")
    );
    assert!(e.contains(&at), "{e}");
    let f = lab("k.toml", "kind = \"eq21\"", "kind = \"pid\"");
    let e = one_line_error(&sb, &["up", &f, "--lockstep"]);
    assert!(
        e.contains(&format!("line {}, column 8", line_of(&f, "kind = \"pid\""))),
        "{e}"
    );
    // sizes the user gives: bounded, named, before anything starts
    let single = deployment(&sb, "s.toml", &[]).display().to_string();
    for (d, why) in [
        ("1e9", "longer than a week"),
        ("3e6", "longer than a week"),
        ("1e-9", "0 cycles"),
    ] {
        let e = one_line_error(&sb, &["up", &single, "--lockstep", "--duration", d]);
        assert!(e.contains("--duration") && e.contains(why), "{e}");
    }
    for (from, to, key) in [
        (
            "lockstep_timeout_ms = 10000",
            "lockstep_timeout_ms = 0",
            "deployment.lockstep_timeout_ms",
        ),
        ("tau_pred = ", "tau_pred = 1e9 #", "estimator.tau_pred"),
        ("rate_hz = 200.0", "rate_hz = 1e9", "deployment.rate_hz"),
        (
            "name = \"single\"",
            "name = \"../../escape\"",
            "deployment.name",
        ),
        ("name = \"single\"", "name = \"a\\nb\"", "deployment.name"),
        ("f_c = 8.0", "f_c = 1e12", "world.f_c"),
    ] {
        let f = deployment(&sb, "bad.toml", &[(from, to)])
            .display()
            .to_string();
        let x = sb.path("x.wlog").display().to_string();
        let e = one_line_error(&sb, &["up", &f, "--lockstep", "--record", &x]);
        assert!(e.contains(&format!("`{key}`")), "{to}: {e}");
    }
    // refused before anything was written
    assert!(!sb.path("x.wlog").exists());
    // a replay against a deployment without the log's winches says so, up front
    let lab_cfg = e2e::deployment_from(&sb, "lab.toml", "lab.toml", &[]);
    let lab_log = sb.path("lab.wlog");
    sb.up(&lab_cfg, &lab_log, &["--lockstep", "--duration", "0.5"]);
    let lab_log = lab_log.display().to_string();
    let e = one_line_error(&sb, &["replay", &lab_log, "--check", "--config", &single]);
    assert!(e.contains("1 winch(es)") && e.contains("has 4"), "{e}");
    // a command that cannot be swapped is named as given
    let e = one_line_error(&sb, &["swap", "controller", "--winch", "0"]);
    assert!(e.contains("swap controller: only the estimator"), "{e}");
}

#[test]
fn a_run_whose_estimator_hung_and_controller_crashed_replays_bit_for_bit() {
    let sb = Sandbox::new("fault_replay_restart");
    let cfg = deployment(
        &sb,
        "d.toml",
        &[
            ("duration_s = 30.0", "duration_s = 6.0"),
            (
                "[servo_driver]",
                "[supervisor.services.estimator]\nheartbeat_deadline_ms = 300\n\n[servo_driver]",
            ),
        ],
    );
    let log = sb.path("run.wlog");
    let child = sb.spawn_up(&cfg, &["--realtime", "--record", log.to_str().unwrap()]);
    let s = sb
        .wait_status(Duration::from_secs(20), all_running)
        .expect("the deployment runs");
    std::thread::sleep(Duration::from_millis(800));
    // the estimator hangs (killed and restarted), the controller crashes (restarted)
    signal(pid_of(&s, "estimator[0]").unwrap(), libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(1200));
    let s = sb.status().unwrap();
    signal(pid_of(&s, "winch-controller[0]").unwrap(), libc::SIGKILL);
    let (ok, out) = finish(child);
    assert!(ok, "{out}");
    let s = sb.status().unwrap();
    for label in ["estimator[0]", "winch-controller[0]"] {
        let p = s.processes.iter().find(|p| p.label == label).unwrap();
        assert!(p.restarts >= 1, "{label} was not restarted: {s:?}");
    }
    // the restarted processes' first outputs say they started afresh
    let run = record::runlog::read(&log).unwrap();
    let cold_estimates = run
        .entries
        .iter()
        .filter(|e| matches!(e, msgs::LogEntry::Estimate(0, m) if m.cold == 1))
        .count();
    let cold_commands = run
        .entries
        .iter()
        .filter(|e| matches!(e, msgs::LogEntry::ServoCmd(0, c) if c.cold == 1))
        .count();
    assert!(
        cold_estimates >= 2 && cold_commands >= 2,
        "{cold_estimates} {cold_commands}"
    );
    let out = sb.winch(&["replay", log.to_str().unwrap(), "--check"]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(sb.shm_leftovers().is_empty(), "{:?}", sb.shm_leftovers());
}
