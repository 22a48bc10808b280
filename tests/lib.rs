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
    let mut text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../config/single.toml"
    ))
    .expect("config/single.toml");
    for (a, b) in edits {
        assert!(text.contains(a), "{a} not in config/single.toml");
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
