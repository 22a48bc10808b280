//! `supervisor` started alone with a missing or wrong deployment exits non-zero with one line.

use std::process::Command;

fn run(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_supervisor"))
        .args(args)
        .env(
            "WINCH_IOX_PREFIX",
            format!("clitest_{}_", std::process::id()),
        )
        .env(
            "WINCH_IOX_ROOT",
            std::env::temp_dir().join(format!("winch-clitest-supervisor-{}", std::process::id())),
        )
        .output()
        .expect("the binary runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).to_string(),
    )
}

fn one_line(err: &str) {
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err:?}");
}

#[test]
fn missing_config_is_one_line() {
    let (ok, err) = run(&["--winch", "0"]);
    assert!(!ok);
    one_line(&err);
    assert!(err.contains("--config"), "{err}");
}

#[test]
fn unreadable_config_names_the_file() {
    let (ok, err) = run(&["--config", "/nonexistent/deployment.toml", "--winch", "0"]);
    assert!(!ok);
    one_line(&err);
    assert!(err.contains("/nonexistent/deployment.toml"), "{err}");
}

#[test]
fn wrong_key_names_the_key() {
    let dir = std::env::temp_dir().join(format!("winch-cli-supervisor-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.toml");
    let good = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/single.toml"
    ))
    .unwrap();
    std::fs::write(
        &path,
        good.replace("rate_hz = 200.0", "rate_hz = 200.0\nrat_hz = 3"),
    )
    .unwrap();
    let (ok, err) = run(&["--config", path.to_str().unwrap(), "--winch", "0"]);
    assert!(!ok);
    one_line(&err);
    assert!(err.contains("rat_hz") && err.contains("bad.toml"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
