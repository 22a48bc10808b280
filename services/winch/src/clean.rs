//! What a run leaves when its owner dies: the processes of a killed supervisor (they
//! get SIGTERM from the kernel and stop to their fail-safe; this waits for them and
//! kills the ones that do not), its iceoryx2 namespace in /dev/shm, and its run
//! directory. `winch up` cleans up after its own supervisor; `winch clean` (and the
//! start of every `winch up`) after runs whose `winch` is gone.

use runtime::supervision::Status;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// How long the processes of a dead supervisor get to stop on their own.
const GRACE: Duration = Duration::from_secs(3);

/// Options of `winch clean`.
#[derive(clap::Args)]
pub struct CleanArgs {
    /// Only say what would be removed.
    #[arg(long)]
    pub dry_run: bool,
}

/// Stops what is left of a run whose supervisor died of signal `sig` (the processes
/// its last `status` names) and removes its namespace (`prefix`, `root`); returns
/// the one line that says so.
pub fn reap(status: Option<&Status>, prefix: &str, root: &Path, sig: i32) -> String {
    let (stopped, killed, shm) = stop_and_clean(status, prefix, root);
    format!(
        "the supervisor died ({}); {stopped} of its processes stopped on their own, {killed} were killed after {} s; {shm}",
        runtime::signals::name(sig),
        GRACE.as_secs()
    )
}

/// Stops the processes a run's last `status` names (its supervisor too) and cleans
/// its namespace: how many stopped on their own, how many were killed, and what
/// was removed.
fn stop_and_clean(status: Option<&Status>, prefix: &str, root: &Path) -> (usize, usize, String) {
    let pids: Vec<u32> = status
        .iter()
        .flat_map(|s| s.processes.iter().map(|p| p.pid).chain([s.supervisor_pid]))
        .filter(|&p| p != 0)
        .collect();
    let (stopped, killed) = stop_all(&pids);
    (stopped, killed, clean_namespace(prefix, root))
}

/// Waits for `pids` to exit, then kills the process groups of the rest; returns how
/// many stopped on their own and how many were killed.
fn stop_all(pids: &[u32]) -> (usize, usize) {
    let alive = |pids: &[u32]| -> Vec<u32> {
        pids.iter()
            .copied()
            .filter(|&p| runtime::signals::alive(p))
            .collect()
    };
    let mut left = alive(pids);
    let n = left.len();
    let until = Instant::now() + GRACE;
    while !left.is_empty() && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(10));
        left = alive(&left);
    }
    for &p in &left {
        runtime::signals::kill_group(p, libc::SIGKILL);
    }
    let until = Instant::now() + Duration::from_secs(1);
    while !alive(&left).is_empty() && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(10));
    }
    (n - left.len(), left.len())
}

/// Removes what the dead nodes of namespace `prefix` / `root` left; says what.
fn clean_namespace(prefix: &str, root: &Path) -> String {
    let before = shm_files(prefix).len();
    // the namespace is this process's for the clean-up only: a run it starts next
    // keeps its own
    let saved = [runtime::ENV_PREFIX, runtime::ENV_ROOT].map(|k| (k, std::env::var_os(k)));
    std::env::set_var(runtime::ENV_PREFIX, prefix);
    std::env::set_var(runtime::ENV_ROOT, root);
    let nodes = runtime::cleanup_dead_nodes().unwrap_or(0);
    let _ = runtime::remove_domain_leftovers();
    for (k, v) in saved {
        match v {
            Some(v) => std::env::set_var(k, v),
            None => std::env::remove_var(k),
        }
    }
    // what iceoryx2 does not know of (a file of a node that never registered)
    for f in shm_files(prefix) {
        let _ = std::fs::remove_file(Path::new("/dev/shm").join(f));
    }
    format!(
        "removed {before} shared-memory files ({nodes} dead iceoryx2 nodes) of namespace {prefix}"
    )
}

/// The files of namespace `prefix` in /dev/shm.
fn shm_files(prefix: &str) -> Vec<String> {
    std::fs::read_dir("/dev/shm")
        .into_iter()
        .flatten()
        .filter_map(Result::ok)
        .filter_map(|e| e.file_name().into_string().ok())
        .filter(|n| n.starts_with(prefix))
        .collect()
}

/// A run whose `winch` has died: its run directory (named after that process) and
/// namespace (`winch_<pid>_`, the default, or a replay's `winch_replay_<pid>_`).
struct Stale {
    pid: u32,
    run_dir: Option<PathBuf>,
    prefix: String,
}

/// The runs of this machine whose `winch` is gone.
fn stale_runs() -> Vec<Stale> {
    let mut out: Vec<Stale> = Vec::new();
    let tmp = std::env::temp_dir();
    let dirs = std::fs::read_dir(&tmp).into_iter().flatten().flatten();
    for e in dirs {
        let name = e.file_name().to_string_lossy().to_string();
        // winch-run-<pid>-<unix ms> (a run), winch-replay-<pid> (a replay)
        let (kind, rest) = match (
            name.strip_prefix("winch-run-"),
            name.strip_prefix("winch-replay-"),
        ) {
            (Some(r), _) => ("winch_", r),
            (_, Some(r)) => ("winch_replay_", r),
            _ => continue,
        };
        let pid = rest.split('-').next().and_then(|p| p.parse::<u32>().ok());
        if let Some(pid) = pid.filter(|&p| !runtime::signals::alive(p)) {
            out.push(Stale {
                pid,
                run_dir: Some(e.path()),
                prefix: format!("{kind}{pid}_"),
            });
        }
    }
    // namespaces without a run directory: winch_<pid>_…, winch_replay_<pid>_…
    for f in shm_files("winch_") {
        let rest = f.strip_prefix("winch_").unwrap_or_default();
        let (kind, rest) = match rest.strip_prefix("replay_") {
            Some(r) => ("winch_replay_", r),
            None => ("winch_", rest),
        };
        let pid = rest.split('_').next().and_then(|p| p.parse::<u32>().ok());
        if let Some(pid) = pid.filter(|&p| !runtime::signals::alive(p)) {
            let prefix = format!("{kind}{pid}_");
            if !out.iter().any(|s| s.prefix == prefix) {
                // (a run directory's namespace is cleaned with it)
                out.push(Stale {
                    pid,
                    run_dir: None,
                    prefix,
                });
            }
        }
    }
    out.sort_by_key(|s| s.pid);
    out
}

/// Cleans up after every run whose `winch` is gone; returns one line per run.
fn clean_stale(dry_run: bool) -> Vec<String> {
    let mut lines = Vec::new();
    for s in stale_runs() {
        let status = s.run_dir.as_ref().and_then(|d| crate::status::read(d).ok());
        let prefix = status
            .as_ref()
            .map(|st| st.iox_prefix.clone())
            .filter(|p| !p.is_empty())
            .unwrap_or_else(|| s.prefix.clone());
        let root = status
            .as_ref()
            .map(|st| PathBuf::from(&st.iox_root))
            .filter(|r| !r.as_os_str().is_empty())
            .or_else(|| s.run_dir.as_ref().map(|d| d.join("iox2")))
            .unwrap_or_else(|| std::env::temp_dir().join("iceoryx2"));
        let what = match &s.run_dir {
            Some(d) => format!("run of winch pid {} ({})", s.pid, d.display()),
            None => format!("namespace of winch pid {}", s.pid),
        };
        if dry_run {
            lines.push(format!(
                "would remove the {what}: {} shared-memory files",
                shm_files(&prefix).len()
            ));
            continue;
        }
        let (stopped, killed, shm) = stop_and_clean(status.as_ref(), &prefix, &root);
        if let Some(d) = &s.run_dir {
            let _ = std::fs::remove_dir_all(d);
        }
        let procs = match stopped + killed {
            0 => String::new(),
            _ => format!("{stopped} processes stopped, {killed} killed; "),
        };
        lines.push(format!("removed the {what}: {procs}{shm}"));
    }
    lines
}

/// Before a run: cleans up after earlier runs whose `winch` is gone, one line each
/// on stdout (an error of the run stays the one line on stderr).
pub fn before_run() {
    for l in clean_stale(false) {
        println!("winch: {l}");
    }
}

/// `winch clean`.
pub fn run(a: &CleanArgs) -> Result<(), String> {
    let lines = clean_stale(a.dry_run);
    if lines.is_empty() {
        println!("nothing to clean: no run of a dead winch left anything");
    }
    for l in lines {
        println!("{l}");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cleaning_a_namespace_leaves_this_process_in_its_own() {
        // a dead run's clean-up must not leave its prefix to the run started next
        // (it did: a `winch up` ran in the namespace of a dead replay it had cleaned)
        std::env::set_var(runtime::ENV_PREFIX, "clean_test_own_");
        let dir = std::env::temp_dir().join(format!("winch-clean-test-{}", std::process::id()));
        let line = clean_namespace("clean_test_dead_", &dir.join("iox2"));
        assert!(line.contains("clean_test_dead_"), "{line}");
        assert_eq!(
            std::env::var(runtime::ENV_PREFIX).as_deref(),
            Ok("clean_test_own_")
        );
        assert!(std::env::var_os(runtime::ENV_ROOT).is_none());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
