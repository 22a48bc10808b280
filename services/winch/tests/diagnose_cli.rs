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
        // issue 11, finding 13: absurd magnitudes are named where they are
        (
            edit_line(&ok, 42, ",8,8", ",1e300,8"),
            MODEL.into(),
            "rec.csv:42: column `f` (byte ",
            "huge-cell",
        ),
        (
            edit_line(&ok, 42, ",8,8", ",inf,8"),
            MODEL.into(),
            "rec.csv:42: column `f`",
            "inf-cell",
        ),
        (
            ok.clone(),
            format!("{MODEL}[effects.coulomb_friction]\nc_s = 1e300\n"),
            "model.toml: invalid parameter `effects.coulomb_friction.c_s` = 1e300: beyond the physical range: at most 1e6 N in magnitude",
            "huge-key",
        ),
        (
            ok.clone(),
            MODEL.replace("0.0062", "1e9"),
            "model.toml: invalid parameter `actuator.tau_cs` = 1e9: beyond the physical range of a position drive's delay: at most 1 s",
            "huge-delay-key",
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

/// Issue 11, finding 13: a model in range that breaks down on the recorded state (a
/// winding slope that takes the drum radius to zero at θw = 1 rad) is an error naming
/// the row, and nothing is written.
#[test]
fn a_model_that_breaks_down_on_the_recording_names_the_row_and_writes_nothing() {
    let lines: Vec<String> = good_csv(800)
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i + 1 == 302 {
                let mut c: Vec<&str> = l.split(',').collect();
                c[3] = "1";
                c.join(",")
            } else {
                l.to_string()
            }
        })
        .collect();
    let d = dir("breakdown");
    let (csv, model, json) = (d.join("rec.csv"), d.join("model.toml"), d.join("d.json"));
    std::fs::write(&csv, lines.join("\n") + "\n").unwrap();
    std::fs::write(
        &model,
        format!("{MODEL}[effects.winding_radius]\nk_r = -0.06\n"),
    )
    .unwrap();
    let (code, stdout, stderr) = winch(&[
        "diagnose",
        csv.to_str().unwrap(),
        "--model",
        model.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 1, "{stdout}{stderr}");
    assert!(
        stderr.contains("rec.csv: the given model's force is ")
            && stderr.contains(" at data row 301 (t = 1.5 s)"),
        "{stderr}"
    );
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    assert!(stdout.is_empty(), "{stdout}");
    assert!(!json.exists());
}

/// Issue 11, finding 14: a UTF-8 byte-order mark and CRLF line ends read as the plain file.
#[test]
fn a_csv_with_a_byte_order_mark_and_crlf_reads_as_the_plain_one() {
    let d = dir("bom");
    let plain = good_csv(800);
    let (a, b, model) = (d.join("plain.csv"), d.join("bom.csv"), d.join("model.toml"));
    std::fs::write(&a, &plain).unwrap();
    std::fs::write(
        &b,
        [
            b"\xEF\xBB\xBF".as_slice(),
            plain.replace('\n', "\r\n").as_bytes(),
        ]
        .concat(),
    )
    .unwrap();
    std::fs::write(&model, MODEL).unwrap();
    let run = |p: &Path| {
        winch(&[
            "diagnose",
            p.to_str().unwrap(),
            "--model",
            model.to_str().unwrap(),
            "--quiet",
        ])
    };
    let (code_a, out_a, err_a) = run(&a);
    let (code_b, out_b, err_b) = run(&b);
    assert_eq!((code_a, code_b), (0, 0), "{err_a}{err_b}");
    assert!(out_a.starts_with("800 rows"), "{out_a}");
    assert_eq!(out_a, out_b);
}

/// Issue 11, finding 16: a run log (told by its magic bytes, whatever its name) without
/// `--winch` says so and lists its winches; `--winch` on a CSV says it needs a run log.
#[test]
fn a_run_log_without_winch_and_a_csv_with_winch_say_what_to_do() {
    use msgs::{LogEntry, Sensor, Tick};
    let d = dir("runlog");
    let log = d.join("x.wlog");
    let header = record::LogHeader::new("", "two", 1, record::MODE_LOCKSTEP);
    let mut w = record::LogWriter::create(&log, &header).unwrap();
    for stamp in 0..3u64 {
        w.append(&LogEntry::Tick(Tick {
            stamp,
            t: stamp as f64 * 0.005,
            ..Tick::default()
        }))
        .unwrap();
        for i in [0u8, 2] {
            w.append(&LogEntry::Sensor(
                i,
                Sensor {
                    stamp,
                    valid: 1,
                    ..Sensor::default()
                },
            ))
            .unwrap();
        }
    }
    w.flush().unwrap();
    drop(w);
    let disguised = d.join("x.csv");
    std::fs::copy(&log, &disguised).unwrap();
    let model = d.join("model.toml");
    std::fs::write(&model, MODEL).unwrap();
    let m = model.to_str().unwrap();
    for p in [&log, &disguised] {
        let (code, _, stderr) = winch(&["diagnose", p.to_str().unwrap(), "--model", m]);
        assert_eq!(code, 1, "{stderr}");
        assert!(
            stderr.contains(&format!(
                "{}: this is a run log (winches [0, 2]), not a CSV: give --winch N",
                p.display()
            )),
            "{stderr}"
        );
        assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    }
    let csv = d.join("rec.csv");
    std::fs::write(&csv, good_csv(800)).unwrap();
    let (code, _, stderr) = winch(&[
        "diagnose",
        csv.to_str().unwrap(),
        "--model",
        m,
        "--winch",
        "0",
    ]);
    assert_eq!(code, 1, "{stderr}");
    assert!(
        stderr.contains("rec.csv: --winch 0 reads a run log, and this file is not one (it does not start with \"WINCHLOG\"); for a CSV leave out --winch"),
        "{stderr}"
    );
}
