//! `winch diagnose` through the real binary: a concealed effect is named, modelled and
//! the fit improves; every kind of bad input is one line naming the place, exit ≠ 0.

use diagnose::bench::{base_scenario, nominal_model};
use diagnose::Recording;
use physics::effects::CoulombFriction;
use std::path::{Path, PathBuf};
use std::process::Command;

const MODEL: &str = "[actuator]\nk_theta_r = 8.235   # N/rad\ntheta_0 = 0.30      # rad\ntau_cs = 0.0062     # s, servo delay\nr0 = 0.06           # m\n";

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("winch-diagnose-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn winch(args: &[&str]) -> (i32, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_winch"))
        .args(args)
        .output()
        .expect("winch runs");
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into(),
        String::from_utf8_lossy(&o.stderr).into(),
    )
}

fn recording_with_friction(path: &Path, c_s: f64) -> Recording {
    let mut s = base_scenario(40.0, 3);
    s.actuator.effects.coulomb_friction = Some(CoulombFriction { c_s });
    let r = sim::run(&s).unwrap();
    let rec = Recording::from_daq(&r.daq);
    std::fs::write(path, rec.to_csv()).unwrap();
    rec
}

#[test]
fn names_the_concealed_friction_writes_the_model_and_the_fit_improves() {
    let d = dir("friction");
    let csv = d.join("rec.csv");
    recording_with_friction(&csv, 0.01);
    let model = d.join("model.toml");
    std::fs::write(&model, MODEL).unwrap();
    let (json, out, corrected) = (d.join("d.json"), d.join("report"), d.join("corrected.toml"));
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let (code, stdout, stderr) = winch(&[
        "diagnose",
        &s(&csv),
        "--model",
        &s(&model),
        "--json",
        &s(&json),
        "--out",
        &s(&out),
        "--write-model",
        &s(&corrected),
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("coulomb_friction"), "{stdout}");
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let before = j["rms_before"].as_f64().unwrap();
    let after = j["rms_after"].as_f64().unwrap();
    assert!(after < 0.9 * before, "{before} → {after}");
    let effects = j["effects"].as_array().unwrap();
    assert_eq!(effects.len(), 1, "{effects:?}");
    assert_eq!(effects[0]["id"], "coulomb_friction");
    let c_s = effects[0]["params"]["c_s"].as_f64().unwrap();
    assert!((c_s / 0.01 - 1.0).abs() < 0.3, "c_s {c_s}");
    let ci = effects[0]["ci"]["c_s"].as_array().unwrap();
    assert!(ci[0].as_f64().unwrap() < c_s && ci[1].as_f64().unwrap() > c_s);
    assert!(j["rejected"]
        .as_array()
        .unwrap()
        .iter()
        .any(|r| r["id"] == "viscous_damping"));
    assert!(j["detection_limit"]["rms_force"].as_f64().unwrap() > 0.0);
    for f in [
        "report.md",
        "force.svg",
        "residual_time.svg",
        "residual_state.svg",
        "profiles.svg",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    // the corrected model is the same form, and with it nothing is missing any more
    let text = std::fs::read_to_string(&corrected).unwrap();
    assert!(text.contains("[effects.coulomb_friction]"), "{text}");
    let json2 = d.join("d2.json");
    let (code, _, stderr) = winch(&[
        "diagnose",
        &s(&csv),
        "--model",
        &s(&corrected),
        "--json",
        &s(&json2),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let j2: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json2).unwrap()).unwrap();
    assert!(
        j2["effects"].as_array().unwrap().is_empty(),
        "{}",
        j2["effects"]
    );
    assert!((j2["rms_before"].as_f64().unwrap() - after).abs() < 1e-9);
    let _ = nominal_model();
}

fn bad(csv_text: &str, model_text: &str, name: &str) -> (i32, String) {
    let d = dir(name);
    let csv = d.join("rec.csv");
    std::fs::write(&csv, csv_text).unwrap();
    let model = d.join("model.toml");
    std::fs::write(&model, model_text).unwrap();
    let (code, _, stderr) = winch(&[
        "diagnose",
        csv.to_str().unwrap(),
        "--model",
        model.to_str().unwrap(),
        "--quiet",
    ]);
    (code, stderr)
}

fn good_csv(rows: usize) -> String {
    let mut s = String::from("t,theta_c,theta_s,theta_w,f,f_c\n");
    for i in 0..rows {
        let t = i as f64 * 0.005;
        s.push_str(&format!(
            "{t},{},{},{},8,8\n",
            1.3 + t.sin(),
            1.3 + t.sin(),
            t.sin()
        ));
    }
    s
}

/// Replaces `from` by `to` on 1-based line `line`.
fn edit_line(text: &str, line: usize, from: &str, to: &str) -> String {
    text.lines()
        .enumerate()
        .map(|(i, l)| if i + 1 == line { l.replace(from, to) } else { l.to_string() } + "\n")
        .collect()
}

#[test]
fn bad_input_is_one_line_naming_the_place_and_a_failure_exit() {
    let ok = good_csv(800);
    let cases: Vec<(String, String, &str, &str)> = vec![
        (
            ok.replace("theta_w,", "theta_x,"),
            MODEL.into(),
            "rec.csv:1: header has no column `theta_w`",
            "missing-column",
        ),
        (
            edit_line(&ok, 41, ",8,8", ",eight,8"),
            MODEL.into(),
            "rec.csv:41: column `f` (byte ",
            "non-numeric",
        ),
        (
            edit_line(&ok, 12, ",8,8", ",NaN,8"),
            MODEL.into(),
            "rec.csv:12: column `f`",
            "nan",
        ),
        (
            ok.replace("\n1.5,", "\n1.4,"),
            MODEL.into(),
            "rec.csv:302: column `t`",
            "backwards",
        ),
        (
            good_csv(30),
            MODEL.into(),
            "rec.csv: 30 data rows, the method needs at least 500",
            "few-rows",
        ),
        (
            ok.clone(),
            MODEL.replace("r0", "radius"),
            "unknown field `radius`",
            "unknown-key",
        ),
        (
            ok.clone(),
            MODEL.replace("tau_cs = 0.0062     # s, servo delay\n", ""),
            "missing field `tau_cs`",
            "missing-key",
        ),
        (
            ok.clone(),
            format!("{MODEL}[effects.coulomb_friction]\nc_s = -1\n"),
            "effects.coulomb_friction.c_s",
            "bad-value",
        ),
    ];
    for (csv, model, expect, name) in cases {
        let (code, stderr) = bad(&csv, &model, name);
        assert_eq!(code, 1, "{name}: {stderr}");
        assert!(stderr.contains(expect), "{name}: {stderr}");
        assert_eq!(stderr.trim_end().lines().count(), 1, "{name}: {stderr}");
        let file = if name.contains("key") || name == "bad-value" {
            "model.toml"
        } else {
            "rec.csv"
        };
        assert!(stderr.contains(file), "{name}: {stderr}");
    }
}
