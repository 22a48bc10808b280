//! `winch chaos`: a seeded chaos run. The deployment runs in realtime under its
//! supervisor while this command SIGKILLs its processes, one kind after another, at
//! random moments; then it reads the run's log and shows what the stack promised:
//! every process restarted within 1 s, every cable tension inside [f_min, f_max]
//! throughout, no θ_c step beyond the limit, the log complete except for the
//! logger's own outages (which it lists), and each winch's force error back to its
//! pre-kill level within 2 s.

use dsp::Rng;
use msgs::LogEntry;
use record::runlog;
use runtime::clock::now_ns;
use runtime::supervision::{ProcState, Status};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Options of `winch chaos`.
#[derive(clap::Args)]
pub struct ChaosArgs {
    /// The deployment file (e.g. config/lab.toml).
    pub config: PathBuf,
    /// Seed of the kill schedule (the deployment keeps its own seed).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Realtime run length [s].
    #[arg(long, default_value_t = 60.0)]
    pub duration: f64,
    /// Mean time between kills [s].
    #[arg(long, default_value_t = 4.0)]
    pub every: f64,
    /// Where to keep the run log and status (default: a new directory under out/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Also write the figures as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// The kinds of process a chaos run kills (fake-hardware is the basin itself).
const KINDS: [&str; 6] = [
    "sensor-acq",
    "outer-loop",
    "estimator",
    "winch-controller",
    "servo-driver",
    "logger",
];

/// Longest restart the stack promises [s].
const RESTART_LIMIT_S: f64 = 1.0;
/// Longest recovery of the force error after a restart [s].
const RECOVERY_LIMIT_S: f64 = 2.0;
/// The error is back when its 0.5 s mean is within this factor of the pre-kill
/// level (or this many newtons above it, for a level near the noise).
const RECOVERY_FACTOR: f64 = 1.5;
const RECOVERY_FLOOR_N: f64 = 0.02;

/// One kill and what followed.
#[derive(Clone, Debug, Serialize)]
pub struct Kill {
    /// The process.
    pub label: String,
    /// Since the run's cycle 0 [s].
    pub t_s: f64,
    /// Its pid.
    pub pid: u32,
    /// From the kill to the successor running [s] (None: never).
    pub restart_s: Option<f64>,
    /// Worst winch: mean |f − f_c| over the 2 s before the kill [N].
    pub error_before_n: f64,
    /// Worst winch: from the restart until the error is back [s] (None: never).
    pub recovery_s: Option<f64>,
}

/// The figures of a chaos run.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// Deployment.
    pub deployment: String,
    /// Kill schedule seed.
    pub seed: u64,
    /// Every kill.
    pub kills: Vec<Kill>,
    /// Longest restart [s].
    pub max_restart_s: f64,
    /// Lowest and highest true cable tension of any winch [N].
    pub tension_range_n: (f64, f64),
    /// The allowed range [N].
    pub tension_bounds_n: (f64, f64),
    /// Largest step of the drive target between two cycles [rad].
    pub max_theta_c_step: f64,
    /// The configured limit [rad].
    pub theta_c_step_limit: f64,
    /// Cycles of the run.
    pub cycles: u64,
    /// Cycles missing from the log outside the logger's own outages.
    pub missing_cycles: u64,
    /// The logger's outages: cycle ranges between its segments.
    pub logger_outages: Vec<(u64, u64)>,
    /// Longest recovery of the force error [s].
    pub max_recovery_s: f64,
    /// Whether every promise held.
    pub passed: bool,
    /// The promises that did not hold.
    pub failures: Vec<String>,
}

fn read_status(dir: &Path) -> Option<Status> {
    let text = std::fs::read_to_string(dir.join("status.json")).ok()?;
    serde_json::from_str(&text).ok()
}

fn running_pid(s: &Status, label: &str) -> Option<u32> {
    s.processes
        .iter()
        .find(|p| p.label == label && p.state == ProcState::Running && p.pid != 0)
        .map(|p| p.pid)
}

/// Runs it.
pub fn run(a: &ChaosArgs) -> Result<(), String> {
    let mut dep = runtime::Deployment::load(&a.config)
        .map_err(|e| e.to_string())?
        .0;
    // the run is this long, whatever the file says
    dep.deployment.duration_s = a.duration;
    if a.duration < 10.0 {
        return Err(format!(
            "--duration {} s: a chaos run needs at least 10 s",
            a.duration
        ));
    }
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from("out").join(format!(
            "chaos-{}-{}-{}",
            dep.deployment.name,
            a.seed,
            std::process::id()
        ))
    });
    let run_dir = out.join("run");
    std::fs::create_dir_all(&run_dir)
        .map_err(|e| format!("{}: cannot create: {e}", run_dir.display()))?;
    let log = out.join("run.wlog");
    if log.exists() {
        return Err(format!("{}: exists; give another --out", log.display()));
    }
    let me = std::env::current_exe().map_err(|e| format!("cannot find winch: {e}"))?;
    let mut cmd = std::process::Command::new(me);
    // a chaos run that dies takes its deployment with it
    runtime::signals::dies_with_parent(&mut cmd);
    let mut child = cmd
        .arg("up")
        .arg(&a.config)
        .args(["--realtime", "--duration", &a.duration.to_string()])
        .arg("--record")
        .arg(&log)
        .env(runtime::ENV_RUN_DIR, &run_dir)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot start winch up: {e}"))?;
    // every process running and through its first cycles
    let started = Instant::now();
    let status = loop {
        if let Some(s) = read_status(&run_dir) {
            if s.processes
                .iter()
                .all(|p| p.state == ProcState::Running && p.cycle.is_some())
            {
                break s;
            }
        }
        if started.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            return Err("the deployment did not come up within 60 s".into());
        }
        if let Ok(Some(st)) = child.try_wait() {
            return Err(format!("the deployment ended during start-up ({st})"));
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let run_start = Instant::now();
    let labels: Vec<String> = status.processes.iter().map(|p| p.label.clone()).collect();
    let mut rng = Rng::new(a.seed);
    let mut order: Vec<&str> = KINDS.to_vec();
    let mut kills: Vec<(String, u64, u32, Option<f64>)> = Vec::new();
    let end = a.duration - 6.0;
    let mut next_at = 3.0 + rng.uniform() * a.every;
    let mut kind_i = 0;
    while run_start.elapsed().as_secs_f64() < end {
        if run_start.elapsed().as_secs_f64() < next_at {
            std::thread::sleep(Duration::from_millis(10));
            continue;
        }
        if kind_i % KINDS.len() == 0 {
            // a new round, each kind once, in a seeded order
            for i in (1..order.len()).rev() {
                order.swap(i, (rng.next_u64() % (i as u64 + 1)) as usize);
            }
        }
        let kind = order[kind_i % KINDS.len()];
        kind_i += 1;
        let candidates: Vec<&String> = labels
            .iter()
            .filter(|l| l.as_str() == kind || l.starts_with(&format!("{kind}[")))
            .collect();
        let label = candidates[(rng.next_u64() % candidates.len() as u64) as usize].clone();
        let Some(pid) = read_status(&run_dir).and_then(|s| running_pid(&s, &label)) else {
            next_at += 0.5;
            continue;
        };
        let killed_ns = now_ns();
        let killed = Instant::now();
        // SAFETY: kill(2) on a pid the supervisor reported as its running child
        unsafe {
            libc::kill(pid as i32, libc::SIGKILL);
        }
        // the successor: another pid, running
        let mut restart = None;
        while killed.elapsed() < Duration::from_secs(5) {
            if let Some(p) = read_status(&run_dir).and_then(|s| running_pid(&s, &label)) {
                if p != pid {
                    restart = Some(killed.elapsed().as_secs_f64());
                    break;
                }
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        kills.push((label, killed_ns, pid, restart));
        next_at = run_start.elapsed().as_secs_f64() + a.every * (0.5 + rng.uniform());
    }
    let output = child
        .wait_with_output()
        .map_err(|e| format!("winch up: {e}"))?;
    if !output.status.success() {
        return Err(format!(
            "the deployment failed under chaos ({})",
            output.status
        ));
    }
    let report = analyse(&dep, &log, a.seed, &kills)?;
    print!("{}", render(&report));
    if let Some(j) = &a.json {
        let text = serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?;
        std::fs::write(j, text).map_err(|e| format!("{}: cannot write: {e}", j.display()))?;
    }
    if report.passed {
        Ok(())
    } else {
        Err(format!("chaos run failed: {}", report.failures.join("; ")))
    }
}

/// Per cycle: release instant [ns], true tension and drive target of every winch,
/// and the target force.
struct Cycles {
    release_ns: BTreeMap<u64, u64>,
    f: BTreeMap<(u8, u64), f64>,
    theta_c: BTreeMap<(u8, u64), f64>,
    f_c: BTreeMap<(u8, u64), f64>,
}

fn cycles(log: &runlog::RunLog) -> Cycles {
    let mut c = Cycles {
        release_ns: BTreeMap::new(),
        f: BTreeMap::new(),
        theta_c: BTreeMap::new(),
        f_c: BTreeMap::new(),
    };
    for e in &log.entries {
        match e {
            LogEntry::Tick(t) => {
                c.release_ns.insert(t.stamp, t.release_ns);
            }
            LogEntry::Truth(i, t) => {
                c.f.insert((*i, t.stamp), t.f);
                c.theta_c.insert((*i, t.stamp), t.theta_c_applied);
            }
            LogEntry::ForceCmd(i, f) => {
                c.f_c.insert((*i, f.stamp), f.f_c_at_sample);
            }
            _ => {}
        }
    }
    c
}

/// Mean |f − f_c| of winch `w` over cycles `from..to`.
fn mean_error(c: &Cycles, w: u8, from: u64, to: u64) -> Option<f64> {
    let v: Vec<f64> = (from..to)
        .filter_map(|k| Some((c.f.get(&(w, k))? - c.f_c.get(&(w, k))?).abs()))
        .collect();
    (v.len() > 10).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

fn analyse(
    dep: &runtime::Deployment,
    log: &Path,
    seed: u64,
    kills: &[(String, u64, u32, Option<f64>)],
) -> Result<Report, String> {
    let (run, outages) = runlog::read_run(log).map_err(|e| e.to_string())?;
    let c = cycles(&run);
    let td = dep.td();
    let n = dep.winches() as u8;
    let total = dep.total_cycles();
    let cycle_at = |ns: u64| c.release_ns.iter().find(|(_, &r)| r >= ns).map(|(&k, _)| k);
    let (f_min, f_max) = match dep.has_platform() {
        true => {
            let a = dep.outer_loop_params().allocation;
            (a.f_min, a.f_max)
        }
        false => (0.0, f64::INFINITY),
    };
    // tensions and steps over the whole run
    let (lo, hi) =
        c.f.values()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &f| {
                (a.min(f), b.max(f))
            });
    let mut max_step: f64 = 0.0;
    for w in 0..n {
        let mut prev: Option<(u64, f64)> = None;
        for (&(i, k), &th) in c.theta_c.range((w, 0)..(w + 1, 0)) {
            debug_assert_eq!(i, w);
            if let Some((pk, pt)) = prev {
                if k == pk + 1 {
                    max_step = max_step.max((th - pt).abs());
                }
            }
            prev = Some((k, th));
        }
    }
    let limit = dep
        .servo_driver
        .max_step
        .min(dep.servo_driver.max_rate * td);
    // the log: every cycle has its tick, but for the logger's outages
    let in_outage = |k: u64| outages.iter().any(|&(a, b)| k >= a && k <= b);
    let missing = (0..total)
        .filter(|k| !c.release_ns.contains_key(k) && !in_outage(*k))
        .count() as u64;
    // each kill: restart, and the force error before and after
    let per_s = (1.0 / td).round() as u64;
    let mut out = Vec::new();
    for (label, ns, pid, restart) in kills {
        let k_kill = cycle_at(*ns).unwrap_or(total);
        let t_s = k_kill as f64 * td;
        let mut before: f64 = 0.0;
        let mut recovery: Option<f64> = Some(0.0);
        let k_restart = k_kill + restart.map_or(total, |r| (r / td).ceil() as u64);
        for w in 0..n {
            let Some(pre) = mean_error(&c, w, k_kill.saturating_sub(2 * per_s), k_kill) else {
                continue;
            };
            before = before.max(pre);
            let level = (pre * RECOVERY_FACTOR).max(pre + RECOVERY_FLOOR_N);
            let half = per_s / 2;
            let back = (k_restart..total.saturating_sub(half))
                .find(|&k| mean_error(&c, w, k, k + half).is_some_and(|e| e <= level));
            recovery = match (recovery, back) {
                (Some(r), Some(b)) => Some(r.max(b.saturating_sub(k_restart) as f64 * td)),
                _ => None,
            };
        }
        out.push(Kill {
            label: label.clone(),
            t_s,
            pid: *pid,
            restart_s: *restart,
            error_before_n: before,
            recovery_s: recovery,
        });
    }
    let max_restart = out
        .iter()
        .map(|k| k.restart_s.unwrap_or(f64::INFINITY))
        .fold(0.0, f64::max);
    let max_recovery = out
        .iter()
        .map(|k| k.recovery_s.unwrap_or(f64::INFINITY))
        .fold(0.0, f64::max);
    let mut failures = Vec::new();
    if out.is_empty() {
        failures.push("no process was killed".to_string());
    }
    for k in &out {
        match k.restart_s {
            None => failures.push(format!("{} was not restarted", k.label)),
            Some(r) if r > RESTART_LIMIT_S => {
                failures.push(format!("{} took {r:.2} s to restart", k.label))
            }
            _ => {}
        }
        match k.recovery_s {
            None => failures.push(format!(
                "the force error did not come back after {} was killed at {:.1} s",
                k.label, k.t_s
            )),
            Some(r) if r > RECOVERY_LIMIT_S => failures.push(format!(
                "the force error took {r:.2} s to come back after {} was killed",
                k.label
            )),
            _ => {}
        }
    }
    if lo < f_min || hi > f_max {
        failures.push(format!(
            "a tension left [{f_min}, {f_max}] N: {lo:.3}..{hi:.3} N"
        ));
    }
    if max_step > limit + 1e-12 {
        failures.push(format!(
            "a θ_c step of {max_step:.4} rad beyond the limit {limit:.4} rad"
        ));
    }
    if missing > 0 {
        failures.push(format!(
            "{missing} cycles missing from the log outside the logger's outages"
        ));
    }
    Ok(Report {
        deployment: dep.deployment.name.clone(),
        seed,
        kills: out,
        max_restart_s: max_restart,
        tension_range_n: (lo, hi),
        tension_bounds_n: (f_min, f_max),
        max_theta_c_step: max_step,
        theta_c_step_limit: limit,
        cycles: total,
        missing_cycles: missing,
        logger_outages: outages,
        max_recovery_s: max_recovery,
        passed: failures.is_empty(),
        failures,
    })
}

fn opt(v: Option<f64>, unit: &str) -> String {
    v.map_or("never".into(), |v| format!("{v:.3} {unit}"))
}

/// The report as a person reads it.
pub fn render(r: &Report) -> String {
    let mut s = format!(
        "chaos run of {} (kill seed {}): {} kills\n{:<22} {:>8} {:>8} {:>12} {:>13} {:>12}\n",
        r.deployment,
        r.seed,
        r.kills.len(),
        "process",
        "t [s]",
        "pid",
        "restart",
        "|f-f_c| before",
        "recovered"
    );
    for k in &r.kills {
        s.push_str(&format!(
            "{:<22} {:>8.2} {:>8} {:>12} {:>11.4} N {:>12}\n",
            k.label,
            k.t_s,
            k.pid,
            opt(k.restart_s, "s"),
            k.error_before_n,
            opt(k.recovery_s, "s"),
        ));
    }
    s.push_str(&format!(
        "restart: max {:.3} s (limit {RESTART_LIMIT_S} s)\n\
         tension: {:.3}..{:.3} N (bounds {}..{} N)\n\
         θ_c step: max {:.4} rad (limit {:.4} rad)\n\
         log: {} cycles, {} missing outside the logger's outages; logger outages {:?}\n\
         force error: back within {:.3} s of each restart (limit {RECOVERY_LIMIT_S} s)\n\
         {}\n",
        r.max_restart_s,
        r.tension_range_n.0,
        r.tension_range_n.1,
        r.tension_bounds_n.0,
        r.tension_bounds_n.1,
        r.max_theta_c_step,
        r.theta_c_step_limit,
        r.cycles,
        r.missing_cycles,
        r.logger_outages,
        r.max_recovery_s,
        if r.passed {
            "PASSED".to_string()
        } else {
            format!("FAILED: {}", r.failures.join("; "))
        }
    ));
    s
}
