//! The lab deployment as separate OS processes: a floating model held by four (or
//! eight) winches, each with its own estimator, controller and servo driver, the
//! outer loop's mooring and force allocation; and a seeded chaos run.

use e2e::{deployment_from, Sandbox};
use msgs::LogEntry;
use record::runlog;

#[test]
fn four_winches_hold_the_moored_model_and_repeat_bit_for_bit() {
    let sb = Sandbox::new("lab4");
    let cfg = deployment_from(
        &sb,
        "lab.toml",
        "lab.toml",
        &[("duration_s = 30.0", "duration_s = 6.0")],
    );
    let (a, b) = (sb.path("a.wlog"), sb.path("b.wlog"));
    let stdout = sb.up(&cfg, &a, &["--lockstep"]);
    assert!(stdout.contains("winch 3: MAE_f*"), "{stdout}");
    assert!(stdout.contains("deadline misses 0"), "{stdout}");
    sb.up(&cfg, &b, &["--lockstep"]);
    let log = runlog::read(&a).unwrap();
    e2e::assert_same_logs(&a, &b);
    assert_eq!(log.winches(), vec![0, 1, 2, 3]);
    // the model's motion is in the log, one reading per cycle
    let motions = log
        .entries
        .iter()
        .filter(|e| matches!(e, LogEntry::Motion(m) if m.valid == 1))
        .count();
    assert_eq!(motions, 1200);
    // every true tension inside the allocation's bounds, and tracked closely
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for e in &log.entries {
        if let LogEntry::Truth(_, t) = e {
            lo = lo.min(t.f);
            hi = hi.max(t.f);
        }
    }
    assert!(lo >= 2.0 && hi <= 15.0, "tension {lo}..{hi} N");
    for w in 0..4 {
        let (mae, max) = runlog::tracking(&log.rows(w)).unwrap();
        assert!(
            mae < 0.05 && max < 0.25,
            "winch {w}: MAE_f* {mae} N, max {max} N"
        );
    }
    // the outer loop's targets move with the model: not the pretension throughout
    let targets: Vec<f64> = log
        .entries
        .iter()
        .filter_map(|e| match e {
            LogEntry::ForceCmd(0, f) => Some(f.f_c),
            _ => None,
        })
        .collect();
    let spread = targets.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        - targets.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!(spread > 0.2, "f_c of winch 0 spans {spread} N");
    assert!(sb.shm_leftovers().is_empty(), "{:?}", sb.shm_leftovers());
}

#[test]
fn eight_winches_come_up_and_run() {
    let sb = Sandbox::new("lab8");
    let cfg = deployment_from(
        &sb,
        "lab.toml",
        "lab8.toml",
        &[
            ("duration_s = 30.0", "duration_s = 3.0"),
            ("winches = 4", "winches = 8"),
        ],
    );
    let log = sb.path("run.wlog");
    let stdout = sb.up(&cfg, &log, &["--lockstep"]);
    assert!(stdout.contains("winch 7: MAE_f*"), "{stdout}");
    let log = runlog::read(&log).unwrap();
    assert_eq!(log.winches(), (0..8).collect::<Vec<u8>>());
    assert_eq!(log.missed(), 0);
}

#[test]
fn four_drives_share_one_canopen_bus_deterministically() {
    let sb = Sandbox::new("labcan");
    let cfg = deployment_from(
        &sb,
        "lab.toml",
        "labcan.toml",
        &[
            ("duration_s = 30.0", "duration_s = 3.0"),
            ("bus = \"direct\"", "bus = \"memory:can0\""),
        ],
    );
    let (a, b) = (sb.path("a.wlog"), sb.path("b.wlog"));
    let stdout = sb.up(&cfg, &a, &["--lockstep"]);
    assert!(stdout.contains("deadline misses 0"), "{stdout}");
    sb.up(&cfg, &b, &["--lockstep"]);
    e2e::assert_same_logs(&a, &b);
    let log = runlog::read(&a).unwrap();
    for w in 0..4 {
        let (mae, _) = runlog::tracking(&log.rows(w)).unwrap();
        assert!(mae < 0.05, "winch {w}: MAE_f* {mae} N");
    }
    assert!(sb.shm_leftovers().is_empty(), "{:?}", sb.shm_leftovers());
}

#[test]
fn lab_configs_that_cannot_work_are_refused_with_their_key() {
    let sb = Sandbox::new("labbad");
    let cases: [(&[(&str, &str)], &str); 4] = [
        (&[("winches = 4", "winches = 9")], "world.winches"),
        (&[("f_min = 2.0", "f_min = 20.0")], "allocation"),
        (
            &[("bus = \"direct\"", "bus = [\"direct\", \"direct\"]")],
            "servo_driver.bus",
        ),
        // five drives at 1 kHz do not fit on one classic CAN bus at 1 Mbit/s
        (
            &[
                ("winches = 4", "winches = 5"),
                ("rate_hz = 200.0", "rate_hz = 1000.0"),
                ("daq_rate_hz = 1200.0", "daq_rate_hz = 2000.0"),
                ("bus = \"direct\"", "bus = \"memory:can0\""),
            ],
            "servo_driver.bus",
        ),
    ];
    for (edits, key) in cases {
        let cfg = deployment_from(&sb, "lab.toml", "bad.toml", edits);
        let out = sb.winch(&["up", cfg.to_str().unwrap(), "--duration", "1"]);
        let err = String::from_utf8_lossy(&out.stderr).to_string();
        assert!(!out.status.success(), "{edits:?} was accepted");
        assert!(err.contains(key), "{edits:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    }
}

#[test]
fn a_chaos_run_keeps_every_promise() {
    let sb = Sandbox::new("chaos");
    let cfg = deployment_from(&sb, "lab.toml", "lab.toml", &[]);
    let json = sb.path("chaos.json");
    let out = sb.winch(&[
        "chaos",
        cfg.to_str().unwrap(),
        "--seed",
        "1",
        "--duration",
        "60",
        "--out",
        sb.path("chaos").to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ]);
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "{text}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(r["passed"], true, "{text}");
    // every kind of process was killed at least once
    let kills = r["kills"].as_array().unwrap();
    for kind in [
        "sensor-acq",
        "outer-loop",
        "estimator",
        "winch-controller",
        "servo-driver",
        "logger",
    ] {
        assert!(
            kills
                .iter()
                .any(|k| k["label"].as_str().unwrap().starts_with(kind)),
            "{kind} never killed: {text}"
        );
    }
    assert!(r["max_restart_s"].as_f64().unwrap() < 1.0, "{text}");
    assert!(sb.shm_leftovers().is_empty(), "{:?}", sb.shm_leftovers());
}
