//! `winch status` and `winch top`: what the supervisor of a running deployment says
//! about its processes (pid, state, restarts, uptime, cycle lateness, CPU) and each
//! winch's force error, read from the status file it keeps in its run directory.

use runtime::supervision::{ProcState, Status};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Options of `winch status` and `winch top`.
#[derive(clap::Args)]
pub struct StatusArgs {
    /// The run directory (default: the one running deployment of this machine).
    #[arg(long)]
    pub run: Option<PathBuf>,
    /// Print the status as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Options of `winch top`.
#[derive(clap::Args)]
pub struct TopArgs {
    /// The run directory (default: the one running deployment of this machine).
    #[arg(long)]
    pub run: Option<PathBuf>,
    /// Refresh period [ms].
    #[arg(long, default_value_t = 500)]
    pub interval_ms: u64,
    /// Stop after this many refreshes (default: until the deployment ends).
    #[arg(long)]
    pub count: Option<u64>,
}

/// Reads a run directory's status file.
pub fn read(run_dir: &Path) -> Result<Status, String> {
    let p = run_dir.join("status.json");
    let text =
        std::fs::read_to_string(&p).map_err(|e| format!("{}: cannot read: {e}", p.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", p.display()))
}

/// The control rate of the deployment running in `run_dir` [Hz].
pub fn rate_hz(run_dir: &Path) -> Result<f64, String> {
    let (d, _) =
        runtime::Deployment::load(&run_dir.join("deployment.toml")).map_err(|e| e.to_string())?;
    Ok(d.deployment.rate_hz)
}

/// The run directories of deployments running on this machine.
pub fn running() -> Vec<PathBuf> {
    let Ok(dir) = std::fs::read_dir(std::env::temp_dir()) else {
        return Vec::new();
    };
    let mut v: Vec<PathBuf> = dir
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("winch-run-"))
        })
        .filter(|p| read(p).is_ok_and(|s| s.running && runtime::signals::alive(s.supervisor_pid)))
        .collect();
    v.sort();
    v
}

/// The run directory: the one given, or the one deployment running here.
pub fn pick(run: &Option<PathBuf>) -> Result<PathBuf, String> {
    if let Some(r) = run {
        return Ok(r.clone());
    }
    let mut v = running();
    match v.len() {
        0 => Err(
            "no deployment is running on this machine (start one with `winch up CONFIG`)".into(),
        ),
        1 => Ok(v.remove(0)),
        _ => Err(format!(
            "{} deployments are running; choose one with --run: {}",
            v.len(),
            v.iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )),
    }
}

fn state(s: ProcState) -> &'static str {
    match s {
        ProcState::Starting => "starting",
        ProcState::Running => "running",
        ProcState::Backoff => "backoff",
        ProcState::Finished => "finished",
        ProcState::Failed => "FAILED",
        ProcState::Stopped => "stopped",
    }
}

/// The status as a table a person reads.
pub fn render(s: &Status) -> String {
    let mut out = format!(
        "{} ({}), supervisor pid {}, up {:.1} s{}\n",
        s.deployment,
        s.mode,
        s.supervisor_pid,
        s.uptime_s,
        if s.running { "" } else { ", ended" }
    );
    out.push_str(&format!(
        "{:<20} {:>7} {:<9} {:>8} {:>8} {:>9} {:>10} {:>10} {:>6} {:>8} {:>10}\n",
        "process",
        "pid",
        "state",
        "restarts",
        "uptime",
        "cycle",
        "late p99",
        "late max",
        "cpu",
        "cpu time",
        "|f-f_c|"
    ));
    for p in &s.processes {
        out.push_str(&format!(
            "{:<20} {:>7} {:<9} {:>8} {:>7.1}s {:>9} {:>8.0}µs {:>8.0}µs {:>5.1}% {:>7.1}s {:>10}\n",
            p.label,
            if p.pid == 0 {
                "-".to_string()
            } else {
                p.pid.to_string()
            },
            state(p.state),
            p.restarts,
            p.uptime_s,
            p.cycle.map_or("-".to_string(), |c| c.to_string()),
            p.lateness_p99_us,
            p.lateness_max_us,
            p.cpu_percent,
            p.cpu_total_s,
            p.force_error_rms
                .map_or(String::new(), |e| format!("{e:.4} N")),
        ));
    }
    if !s.events.is_empty() {
        out.push_str("recent events:\n");
        for e in s.events.iter().rev().take(8).rev() {
            out.push_str(&format!("  t={:>7.2} s  {}: {}\n", e.t_s, e.label, e.what));
        }
    }
    out
}

/// `winch status`.
pub fn status(a: &StatusArgs) -> Result<(), String> {
    let s = read(&pick(&a.run)?)?;
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&s).map_err(|e| e.to_string())?
        );
    } else {
        print!("{}", render(&s));
    }
    Ok(())
}

/// `winch top`: the status, redrawn in place until the deployment ends.
pub fn top(a: &TopArgs) -> Result<(), String> {
    let dir = pick(&a.run)?;
    let mut n = 0;
    loop {
        let s = read(&dir)?;
        // clear the screen and go home, as top does
        print!("\x1b[2J\x1b[H{}", render(&s));
        use std::io::Write;
        let _ = std::io::stdout().flush();
        n += 1;
        if !s.running || a.count.is_some_and(|c| n >= c) {
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(a.interval_ms.max(50)));
    }
}
