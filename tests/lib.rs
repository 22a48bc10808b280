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
