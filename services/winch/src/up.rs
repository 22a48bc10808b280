//! `winch up`: runs a deployment under the supervisor and prints a short result.

use crate::logfile;
use record::runlog;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Options of `winch up`.
#[derive(clap::Args)]
pub struct UpArgs {
    /// The deployment file (e.g. config/single.toml).
    pub config: PathBuf,
    /// Fake-hardware is the clock master; runs repeat bit for bit.
    #[arg(long, conflicts_with = "realtime")]
    pub lockstep: bool,
    /// Paced by the wall clock.
    #[arg(long)]
    pub realtime: bool,
    /// Seed of every random source (overrides the file).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Run length in seconds (overrides the file).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Where to write the run log (default: out/<name>-<seed>-<unix ms>.wlog).
    #[arg(long)]
    pub record: Option<PathBuf>,
}

/// What a run did: its result, and what its processes cost.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// The deployment as it ran.
    pub deployment: runtime::Deployment,
    /// The log's result.
    pub summary: runlog::RunSummary,
    /// Wall time, start-up and shut-down included [s].
    pub wall_s: f64,
    /// CPU time of every process of the run (the supervisor and all it started) [s].
    pub cpu_s: f64,
    /// CPU time by service over the run [s] and how many processes had it (the
    /// supervisor's last status; restarted processes count from their restart).
    pub cpu_by_service: Vec<(String, f64, usize)>,
    /// The run log.
    pub log: PathBuf,
}

/// Runs it and prints the result.
pub fn run(a: &UpArgs) -> Result<(), String> {
    let o = execute(a)?;
    print(&o);
    if o.summary.dropped > 0 {
        return Err(format!(
            "the logger could not take {} samples: the log {} is incomplete",
            o.summary.dropped,
            o.log.display()
        ));
    }
    Ok(())
}

/// CPU time of this process's waited-for descendants so far [s].
fn children_cpu_s() -> f64 {
    // SAFETY: a zeroed rusage is valid; getrusage fills it
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut ru) };
    let t = |tv: libc::timeval| tv.tv_sec as f64 + tv.tv_usec as f64 * 1e-6;
    t(ru.ru_utime) + t(ru.ru_stime)
}

/// Runs a deployment under the supervisor and reads its result.
pub fn execute(a: &UpArgs) -> Result<Outcome, String> {
    let text = std::fs::read_to_string(&a.config)
        .map_err(|e| format!("{}: cannot read: {e}", a.config.display()))?;
    let mut overrides: Vec<(&str, &str, toml::Value)> = Vec::new();
    if a.lockstep {
        overrides.push(("deployment", "mode", "lockstep".into()));
    }
    if a.realtime {
        overrides.push(("deployment", "mode", "realtime".into()));
    }
    if let Some(s) = a.seed {
        let s = i64::try_from(s).map_err(|_| format!("--seed {s} is too large"))?;
        overrides.push(("deployment", "seed", s.into()));
    }
    if let Some(d) = a.duration {
        overrides.push(("deployment", "duration_s", d.into()));
    }
    let (dep, effective) = runtime::Deployment::parse_with_overrides(
        &text,
        &a.config.display().to_string(),
        &overrides,
    )
    .map_err(|e| match (&e, a.duration) {
        // an override's error names its option
        (runtime::DeploymentError::Invalid { key, reason, .. }, Some(d))
            if key == "deployment.duration_s" =>
        {
            format!("--duration {d}: {reason}")
        }
        _ => e.to_string(),
    })?;
    let name = dep.deployment.name.clone();
    let unique = format!(
        "{}-{}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_millis())
    );
    let record = a.record.clone().unwrap_or_else(|| {
        PathBuf::from("out").join(format!("{name}-{}-{unique}.wlog", dep.deployment.seed))
    });
    if let Some(parent) = record.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .map_err(|e| format!("{}: cannot create: {e}", parent.display()))?;
    }
    let supervisor = sibling("supervisor")?;
    // what runs of a dead `winch` left goes first (a note on stdout for each)
    crate::clean::before_run();
    // the path is this run's from here (taken atomically: of two runs started at once
    // one is refused), and no segment of an earlier run lies beside it
    if let Some(stale) = runlog::segments_beside(&record).first() {
        return Err(format!(
            "{}: a segment of an earlier run's log at {}; give another --record path or remove it",
            stale.display(),
            record.display()
        ));
    }
    record::reserve(&record).map_err(|e| match e {
        record::RecordError::Exists { .. } => format!(
            "{}: exists (another run's log, or a run starting there now); give another --record path or remove it",
            record.display()
        ),
        e => e.to_string(),
    })?;
    // the run's own directory (a caller, a test, may choose it) with the effective
    // deployment and the supervisor's status, and its own iceoryx2 namespace
    let chosen_dir = std::env::var(runtime::ENV_RUN_DIR).ok().map(PathBuf::from);
    let run_dir = chosen_dir
        .clone()
        .unwrap_or_else(|| std::env::temp_dir().join(format!("winch-run-{unique}")));
    std::fs::create_dir_all(&run_dir)
        .map_err(|e| format!("{}: cannot create: {e}", run_dir.display()))?;
    let dep_file = run_dir.join("deployment.toml");
    std::fs::write(&dep_file, &effective)
        .map_err(|e| format!("{}: cannot write: {e}", dep_file.display()))?;
    // a caller (a test) may choose the namespace; otherwise it is this run's own
    let iox_prefix = std::env::var(runtime::ENV_PREFIX)
        .unwrap_or_else(|_| format!("winch_{}_", std::process::id()));
    let iox_root = std::env::var(runtime::ENV_ROOT)
        .map(PathBuf::from)
        .unwrap_or_else(|_| run_dir.join("iox2"));
    // SIGTERM and SIGHUP stop the run as Ctrl-C does: the supervisor is told and
    // ends it; if this process dies anyway, the supervisor gets SIGTERM
    runtime::signals::handle_stop_signals()?;
    let started = std::time::Instant::now();
    let cpu_before = children_cpu_s();
    let mut cmd = Command::new(&supervisor);
    cmd.arg("--config")
        .arg(&dep_file)
        .arg("--log")
        .arg(&record)
        .env(runtime::ENV_PREFIX, &iox_prefix)
        .env(runtime::ENV_ROOT, &iox_root)
        .env(runtime::ENV_RUN_DIR, &run_dir);
    runtime::signals::dies_with_parent(&mut cmd);
    let mut child = cmd.spawn().map_err(|e| {
        format!(
            "cannot start {}: {e}; {}",
            supervisor.display(),
            log_so_far(&record)
        )
    })?;
    let status = wait_forwarding_signals(&mut child)?;
    let wall = started.elapsed().as_secs_f64();
    let cpu_s = children_cpu_s() - cpu_before;
    let last_status = crate::status::read(&run_dir).ok();
    // a supervisor that did not end on its own (killed) leaves its processes to
    // stop on their own and its namespace to clean: see to both before the run
    // directory goes
    let reaped = std::os::unix::process::ExitStatusExt::signal(&status)
        .map(|sig| crate::clean::reap(last_status.as_ref(), &iox_prefix, &iox_root, sig));
    if chosen_dir.is_none() {
        let _ = std::fs::remove_dir_all(&run_dir);
    }
    if let Some(s) = &last_status {
        for e in &s.events {
            eprintln!("  t={:.2} s {}: {}", e.t_s, e.label, e.what);
        }
    }
    if let Some(line) = reaped {
        return Err(format!("{line}; {}", log_so_far(&record)));
    }
    if let Some(sig) = runtime::signals::received() {
        return Err(format!(
            "stopped by {}; {}",
            runtime::signals::name(sig),
            log_so_far(&record)
        ));
    }
    if !status.success() {
        return Err(format!(
            "the deployment failed ({status}); {}",
            log_so_far(&record)
        ));
    }
    let summary = logfile::summarize(&record)?;
    let mut cpu_by_service: Vec<(String, f64, usize)> = Vec::new();
    for p in last_status.iter().flat_map(|s| &s.processes) {
        match cpu_by_service.iter_mut().find(|(n, _, _)| *n == p.service) {
            Some((_, t, k)) => {
                *t += p.cpu_total_s;
                *k += 1;
            }
            None => cpu_by_service.push((p.service.clone(), p.cpu_total_s, 1)),
        }
    }
    Ok(Outcome {
        deployment: dep,
        summary,
        wall_s: wall,
        cpu_s,
        cpu_by_service,
        log: record,
    })
}

/// Prints a run's result.
pub fn print(o: &Outcome) {
    let dep = &o.deployment;
    let summary = &o.summary;
    let wall = o.wall_s;
    println!(
        "{}: {} mode, {:.1} s simulated in {wall:.2} s wall ({:.1}× real time, start-up and shut-down included)",
        dep.deployment.name,
        dep.deployment.mode.as_str(),
        summary.duration_s,
        summary.duration_s / wall.max(1e-9)
    );
    for w in &summary.winches {
        println!(
            "  winch {}: MAE_f* {:.4} N, max |f - f_c| {:.4} N (f filtered at 10 Hz, after 2 s)",
            w.winch, w.mae_n, w.max_abs_error_n
        );
    }
    println!(
        "  deadline misses {} (cycles in which a winch's command came late), cycles {}, log {}",
        summary.missed,
        summary.cycles,
        o.log.display()
    );
    if dep.deployment.mode == runtime::Mode::Realtime {
        let [p50, p99, max] = summary.lateness_us;
        println!("  release lateness p50 {p50:.0} µs, p99 {p99:.0} µs, max {max:.0} µs");
        if !summary.late_by_stage.is_empty() {
            println!(
                "  late at: {}",
                record::timing::describe(&summary.late_by_stage)
            );
        }
        let cores = runtime::affinity::allowed().map_or(1, |c| c.len().max(1));
        let cycles = summary.cycles.max(1) as f64;
        let per: Vec<String> = o
            .cpu_by_service
            .iter()
            .map(|(name, t, n)| match n {
                1 => format!("{name} {:.0}", t / cycles * 1e6),
                _ => format!("{name} {:.0} ×{n}", t / *n as f64 / cycles * 1e6),
            })
            .collect();
        println!(
            "  CPU {:.1} % of {cores} cores ({:.2} s in {wall:.2} s); µs per cycle: {}",
            100.0 * o.cpu_s / wall.max(1e-9) / cores as f64,
            o.cpu_s,
            per.join(", ")
        );
    }
    if summary.dropped > 0 {
        println!(
            "  dropped {} samples the logger could not take: the log is incomplete",
            summary.dropped
        );
    }
}

/// What a failed run left of its log: the path, or, when the logger never wrote to
/// the file reserved for it, nothing (the empty file is removed, so that the path
/// can be used again).
fn log_so_far(record: &Path) -> String {
    match std::fs::metadata(record) {
        Ok(m) if m.len() == 0 => {
            let _ = std::fs::remove_file(record);
            format!(
                "no log was written (the empty {} is removed)",
                record.display()
            )
        }
        _ => format!("log so far: {}", record.display()),
    }
}

/// Waits for the supervisor, passing on a stop signal this process receives.
fn wait_forwarding_signals(
    child: &mut std::process::Child,
) -> Result<std::process::ExitStatus, String> {
    let mut forwarded = None;
    loop {
        if let Some(st) = child
            .try_wait()
            .map_err(|e| format!("cannot wait for the supervisor: {e}"))?
        {
            return Ok(st);
        }
        let sig = runtime::signals::received();
        if sig.is_some() && sig != forwarded {
            // the supervisor ends the run as on its own Ctrl-C
            // SAFETY: signalling our own child by pid
            unsafe { libc::kill(child.id() as i32, sig.unwrap_or(libc::SIGTERM)) };
            forwarded = sig;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}

/// A binary beside this one.
pub fn sibling(name: &str) -> Result<PathBuf, String> {
    let me = std::env::current_exe().map_err(|e| format!("cannot find the winch binary: {e}"))?;
    let dir = me.parent().unwrap_or(Path::new("."));
    let p = dir.join(name);
    if p.exists() {
        Ok(p)
    } else {
        Err(format!(
            "{} not found beside winch; build every binary with `cargo build --release --workspace`",
            p.display()
        ))
    }
}
