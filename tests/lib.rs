//! Helpers of the end-to-end tests: the built binaries, a private iceoryx2 namespace
//! per test, and temporary directories that clean up after themselves.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A binary of the workspace, built beside this test (cargo builds every service's
/// binary for its own CLI test).
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("target/<profile>/deps/..");
    let p = dir.join(name);
    assert!(
        p.exists(),
        "{} is not built; run `cargo build --workspace` (or `cargo test --workspace`)",
        p.display()
    );
    p
}

/// A test's own directory and iceoryx2 namespace, removed when dropped.
pub struct Sandbox {
    /// The directory.
    pub dir: PathBuf,
    /// The iceoryx2 file prefix.
    pub prefix: String,
}

impl Sandbox {
    /// A fresh sandbox named after the test.
    pub fn new(test: &str) -> Sandbox {
        let tag = format!("{test}_{}", std::process::id());
        let dir = std::env::temp_dir().join(format!("winch-e2e-{tag}"));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("sandbox dir");
        Sandbox {
            dir,
            prefix: format!("e2e_{tag}_"),
        }
    }

    /// A path inside the sandbox.
    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// A command in this sandbox's namespace.
    pub fn command(&self, name: &str) -> Command {
        let mut c = Command::new(bin(name));
        c.env(runtime::ENV_PREFIX, &self.prefix)
            .env(runtime::ENV_ROOT, self.dir.join("iox2"));
        c
    }

    /// The run directory `winch up` uses in this sandbox (the supervisor's status).
    pub fn run_dir(&self) -> PathBuf {
        self.dir.join("run")
    }

    /// The supervisor's last status, once it has written one.
    pub fn status(&self) -> Option<runtime::supervision::Status> {
        let text = std::fs::read_to_string(self.run_dir().join("status.json")).ok()?;
        serde_json::from_str(&text).ok()
    }

    /// Waits up to `timeout` for a status in which `pred` holds.
    pub fn wait_status(
        &self,
        timeout: std::time::Duration,
        pred: impl Fn(&runtime::supervision::Status) -> bool,
    ) -> Option<runtime::supervision::Status> {
        let until = std::time::Instant::now() + timeout;
        while std::time::Instant::now() < until {
            if let Some(s) = self.status().filter(|s| pred(s)) {
                return Some(s);
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        None
    }

    /// Starts `winch up CONFIG ARGS…` in the background, with its run directory in
    /// the sandbox.
    pub fn spawn_up(&self, config: &Path, args: &[&str]) -> std::process::Child {
        std::fs::create_dir_all(self.run_dir()).expect("run dir");
        self.command("winch")
            .arg("up")
            .arg(config)
            .args(args)
            .env(runtime::ENV_RUN_DIR, self.run_dir())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("winch up starts")
    }

    /// Runs `winch up CONFIG --record LOG EXTRA…`, which must succeed; returns its
    /// standard output (the run's result).
    pub fn up(&self, config: &Path, log: &Path, extra: &[&str]) -> String {
        let mut args = vec![
            "up",
            config.to_str().expect("a UTF-8 path"),
            "--record",
            log.to_str().expect("a UTF-8 path"),
        ];
        args.extend_from_slice(extra);
        let out = self.winch(&args);
        assert!(out.status.success(), "winch up failed: {}", text(&out));
        String::from_utf8_lossy(&out.stdout).to_string()
    }

    /// Runs `winch` with arguments and returns its output.
    pub fn winch(&self, args: &[&str]) -> Output {
        self.command("winch")
            .args(args)
            .output()
            .expect("winch runs")
    }

    /// Files in /dev/shm that belong to this sandbox's namespace.
    pub fn shm_leftovers(&self) -> Vec<String> {
        std::fs::read_dir("/dev/shm")
            .map(|d| {
                d.filter_map(|e| e.ok())
                    .map(|e| e.file_name().to_string_lossy().to_string())
                    .filter(|n| n.starts_with(&self.prefix))
                    .collect()
            })
            .unwrap_or_default()
    }
}

impl Drop for Sandbox {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// The repository's deployment file, with `edits` applied as (from, to) text swaps.
pub fn deployment(sb: &Sandbox, name: &str, edits: &[(&str, &str)]) -> PathBuf {
    deployment_from(sb, "single.toml", name, edits)
}

/// A deployment file of the repository's config/ (`single.toml`, `lab.toml`), with
/// `edits` applied as (from, to) text swaps, written into the sandbox as `name`.
pub fn deployment_from(sb: &Sandbox, base: &str, name: &str, edits: &[(&str, &str)]) -> PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../config")
        .join(base);
    let mut text = std::fs::read_to_string(&src).expect("a config/ file");
    for (a, b) in edits {
        assert!(text.contains(a), "{a} not in config/{base}");
        text = text.replace(a, b);
    }
    let p = sb.path(name);
    std::fs::write(&p, text).expect("write deployment");
    p
}

/// The start-up contract every service binary keeps: with a missing `--config`, an
/// unreadable file or an unknown key it exits non-zero with one line that names
/// what is wrong. `exe` is the binary (`env!("CARGO_BIN_EXE_<name>")`).
pub fn check_config_errors(exe: &str) {
    let tag = format!(
        "clitest_{}_{}",
        Path::new(exe)
            .file_name()
            .map_or("bin".into(), |n| n.to_string_lossy().replace('-', "_")),
        std::process::id()
    );
    let dir = std::env::temp_dir().join(format!("winch-{tag}"));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let run = |args: &[&str]| {
        let out = Command::new(exe)
            .args(args)
            .env(runtime::ENV_PREFIX, format!("{tag}_"))
            .env(runtime::ENV_ROOT, dir.join("iox2"))
            .output()
            .expect("the binary runs");
        let err = String::from_utf8_lossy(&out.stderr).to_string();
        assert!(!out.status.success(), "{exe} {args:?} succeeded");
        assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err:?}");
        err
    };
    let err = run(&["--winch", "0"]);
    assert!(err.contains("--config"), "{err}");
    let err = run(&["--config", "/nonexistent/deployment.toml", "--winch", "0"]);
    assert!(err.contains("/nonexistent/deployment.toml"), "{err}");
    let good = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../config/single.toml"
    ))
    .expect("config/single.toml");
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        good.replace("rate_hz = 200.0", "rate_hz = 200.0\nrat_hz = 3"),
    )
    .unwrap();
    let err = run(&["--config", bad.to_str().unwrap(), "--winch", "0"]);
    assert!(err.contains("rat_hz") && err.contains("bad.toml"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A finished command's standard output and error, in that order.
pub fn text(out: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// Waits for a started child; returns whether it succeeded and what it said.
pub fn finish(child: std::process::Child) -> (bool, String) {
    let out = child.wait_with_output().expect("the child is waited for");
    (out.status.success(), text(&out))
}

/// Whether every process of the deployment runs and has done a cycle.
pub fn all_running(s: &runtime::supervision::Status) -> bool {
    s.processes
        .iter()
        .all(|p| p.state == runtime::supervision::ProcState::Running && p.cycle.is_some())
}

/// Sends `signal` to a process.
pub fn signal(pid: u32, signal: i32) {
    // SAFETY: kill(2) on a pid the test read from the supervisor's status
    let r = unsafe { libc::kill(pid as i32, signal) };
    assert_eq!(r, 0, "kill({pid}, {signal})");
}

/// The pid of a running process of the deployment, by its label (`estimator[0]`).
pub fn pid_of(s: &runtime::supervision::Status, label: &str) -> Option<u32> {
    s.processes
        .iter()
        .find(|p| p.label == label && p.pid != 0)
        .map(|p| p.pid)
}

/// Asserts two run logs are byte-identical; if not, names the first byte and the
/// first entry where they differ.
pub fn assert_same_logs(a: &Path, b: &Path) {
    let (x, y) = (
        std::fs::read(a).expect("log a"),
        std::fs::read(b).expect("log b"),
    );
    if x == y {
        return;
    }
    let i = x
        .iter()
        .zip(&y)
        .position(|(p, q)| p != q)
        .unwrap_or(x.len().min(y.len()));
    let (la, lb) = (
        record::runlog::read(a).unwrap(),
        record::runlog::read(b).unwrap(),
    );
    let first = la.entries.iter().zip(&lb.entries).position(|(p, q)| p != q);
    panic!(
        "logs differ first at byte {i} ({} and {} bytes), entry {first:?}: {:?} vs {:?}; misses {} and {}",
        x.len(),
        y.len(),
        first.map(|j| la.entries[j]),
        first.map(|j| lb.entries[j]),
        la.missed(),
        lb.missed()
    );
}
