//! `winch paper --quick` end to end: the real binary writes a report whose images
//! exist and a paper.json with every key the reproduction promises.

use std::path::PathBuf;
use std::process::Command;

fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("winch-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn quick_paper_run_writes_report_json_and_figures() {
    let out = out_dir("paper");
    let run = Command::new(env!("CARGO_BIN_EXE_winch"))
        .args(["paper", "--quick", "--out"])
        .arg(&out)
        .output()
        .expect("winch runs");
    assert!(
        run.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(stdout.contains("checks hold"), "{stdout}");
    // progress was shown
    assert!(String::from_utf8_lossy(&run.stderr).contains("test 12"));

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("paper.json")).unwrap()).unwrap();
    for key in [
        "test4.td_ms",
        "test4.tau_wc_ms",
        "test5.delta_force_amplitude_n",
        "test5.expected_delta_force_amplitude_n",
        "test5.delta_tau_ws_ms",
        "test5.delta_tau_wc_ms",
        "test5.delta_tau_cs_ms",
        "table3.tau_ws_ms_eq18",
        "table3.tau_ws_ms_eq19",
        "table3.tau_wc_ms",
        "table3.tau_cs_ms",
        "table4.beta_0",
        "table4.beta_sin",
        "table4.beta_cos",
        "table4.beta_sgn",
        "table4.beta_dtheta",
        "table4.beta_ddtheta",
        "table4_truth.beta_sin",
        "table4_truth.beta_ddtheta",
        "test7.tau_pred_final_ms",
        "test7.tau_ws_true_ms",
        "mae_by_controller.eq7",
        "mae_by_controller.eq17",
        "mae_by_controller.eq21",
        "test12.max_abs_error_n",
        "test12.mae_n",
        "runtime_s",
    ] {
        let mut v = &json;
        for part in key.split('.') {
            v = v
                .get(part)
                .unwrap_or_else(|| panic!("paper.json lacks {key}"));
        }
        let ok = v.as_f64().is_some_and(f64::is_finite)
            || v.as_array().is_some_and(|a| {
                !a.is_empty() && a.iter().all(|x| x.as_f64().is_some_and(f64::is_finite))
            });
        assert!(ok, "{key} = {v} is not a finite number or list");
    }
    assert_eq!(json["test4"]["td_ms"].as_array().unwrap().len(), 3);

    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    for fig in 12..=24 {
        assert!(
            report.contains(&format!("### Figure {fig} ")),
            "report lacks figure {fig}"
        );
    }
    assert!(report.contains("## Table 3") && report.contains("## Table 4"));
    let mut images = 0;
    for line in report.lines().filter(|l| l.starts_with("![")) {
        let file = line.split('(').nth(1).unwrap().trim_end_matches(')');
        let svg = std::fs::read_to_string(out.join(file)).unwrap();
        assert!(
            svg.starts_with("<svg") || svg.starts_with("<?xml"),
            "{file}"
        );
        images += 1;
    }
    assert!(images >= 13, "{images} images");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn unwritable_output_directory_is_one_clear_error() {
    let run = Command::new(env!("CARGO_BIN_EXE_winch"))
        .args(["paper", "--quick", "--out", "/proc/forbidden/paper"])
        .output()
        .expect("winch runs");
    assert!(!run.status.success());
    let err = String::from_utf8_lossy(&run.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("/proc/forbidden/paper"), "{err}");
}
