//! Runs the benchmark briefly: every variant (the stack's ports first, the iceoryx2
//! event-service waits, Unix domain sockets) has finite numbers in every table, and
//! the run leaves nothing in /dev/shm under its namespace (iceoryx2's files, the
//! stack's bell tables), nor its directory in the temp dir.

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
    let json =
        std::env::temp_dir().join(format!("pipeline-bench-smoke-{}.json", std::process::id()));
    let child = bin()
        .args(["--cycles", "300", "--warmup", "200", "--sizes", "4k"])
        .arg("--json")
        .arg(&json)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("pipeline-bench starts");
    let pid = child.id();
    let out = child.wait_with_output().expect("pipeline-bench runs");
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "failed: {stderr}\n{stdout}");
    // one table per case, each with every variant and the ratios
    let tables: Vec<&str> = stdout.split("\n\n").collect();
    for title in [
        "pipeline: sensor-acq -> estimator -> controller -> servo-driver, 4 processes, ping-pong, 300 cycles",
        "fanout: 1 publisher -> 3 subscriber processes",
        "large: 1 publisher -> 1 subscriber, 4 KiB sample",
    ] {
        let t = tables
            .iter()
            .find(|t| t.starts_with(title))
            .unwrap_or_else(|| panic!("no table `{title}` in:\n{stdout}"));
        // the stack's row first, under the header
        let first = t.lines().nth(2).unwrap_or_default();
        assert!(first.starts_with("iceoryx2 + bell (the stack)"), "{t}");
        for (label, n) in [
            ("iceoryx2 + bell (the stack)", 3),
            ("iceoryx2 + event, WaitSet", 3),
            ("iceoryx2 + event, blocking listener", 3),
            ("iceoryx2 + event, poll + drain", 3),
            ("unix domain sockets", 3),
            ("ratio uds / stack", 2),
        ] {
            let v = row(t, label);
            assert_eq!(v.len(), n, "{label}: {v:?}\n{t}");
            assert!(
                v.iter().all(|x| x.is_finite() && *x > 0.0),
                "{label}: {v:?}"
            );
        }
        assert_eq!(t.matches("ratio").count(), 1, "one ratio, uds / stack: {t}");
    }
    let j = std::fs::read_to_string(&json).expect("the --json file");
    let _ = std::fs::remove_file(&json);
    for case in ["\"pipeline\"", "\"fanout\"", "\"large\""] {
        assert!(
            j.contains(&format!("\"case\": {case}")),
            "{case} not in {j}"
        );
    }
    assert!(j.contains("\"uds_over\": \"stack\""), "{j}");
    for v in ["stack", "iox-waitset", "iox-listener", "iox-poll", "uds"] {
        assert!(
            j.contains(&format!("\"variant\": \"{v}\"")),
            "{v} not in {j}"
        );
    }
    assert!(!j.contains("iox-futex"), "{j}");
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
    for args in [
        &["--cycles", "x"][..],
        &["--paced-hz", "0"],
        &["--nope"],
        &["--sizes", "100"],
        &["--cases", "paced"],
        &["--variants", "tcp"],
        &["--variants", "iox-futex"],
        &["--cpus", "4096"],
        &["--fifo", "0"],
    ] {
        let out = bin().args(args).output().expect("pipeline-bench runs");
        assert!(!out.status.success(), "{args:?} succeeded");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(out.stdout.is_empty(), "{args:?}");
    }
}
