//! Runs the benchmark briefly: the table has finite numbers, and the run leaves
//! nothing in /dev/shm under its namespace (nor its directory in the temp dir).

use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pipeline-bench"))
}

/// The numbers of the table row that starts with `label`.
fn row(out: &str, label: &str) -> Vec<f64> {
    let line = out
        .lines()
        .find(|l| l.starts_with(label))
        .unwrap_or_else(|| panic!("no row `{label}` in:\n{out}"));
    line[label.len()..]
        .split_whitespace()
        .map(|x| x.parse::<f64>().unwrap_or(f64::NAN))
        .collect()
}

#[test]
fn a_short_run_prints_finite_numbers_and_leaves_nothing() {
    let child = bin()
        .args(["--cycles", "300", "--warmup", "200"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("pipeline-bench starts");
    let pid = child.id();
    let out = child.wait_with_output().expect("pipeline-bench runs");
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "failed: {stderr}\n{stdout}");
    assert!(
        stdout.contains("pipeline (4 processes, 300 cycles)"),
        "{stdout}"
    );
    for label in [
        "iceoryx2 + WaitSet",
        "unix domain sockets",
        "ratio (uds / iceoryx2)",
    ] {
        let v = row(&stdout, label);
        assert_eq!(v.len(), 3, "{label}: {v:?}\n{stdout}");
        assert!(
            v.iter().all(|x| x.is_finite() && *x > 0.0),
            "{label}: {v:?}"
        );
    }
    let prefix = format!("pbench_{pid}_");
    assert!(stdout.contains(&prefix), "namespace not named: {stdout}");
    let left: Vec<String> = std::fs::read_dir("/dev/shm")
        .expect("/dev/shm")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| n.starts_with(&prefix))
        .collect();
    assert!(left.is_empty(), "left in /dev/shm: {left:?}");
    let dir = std::env::temp_dir().join(format!("pipeline-bench-{pid}"));
    assert!(!dir.exists(), "{} left behind", dir.display());
}

#[test]
fn bad_arguments_give_one_line_and_a_failure() {
    for args in [&["--cycles", "x"][..], &["--paced-hz", "0"], &["--nope"]] {
        let out = bin().args(args).output().expect("pipeline-bench runs");
        assert!(!out.status.success(), "{args:?} succeeded");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(out.stdout.is_empty(), "{args:?}");
    }
}
