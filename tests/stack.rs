//! The stack as separate OS processes: a lockstep run against the in-process
//! simulation, determinism, export, log damage, and a clean namespace afterwards.

use e2e::{deployment, Sandbox};
use record::runlog;

#[test]
fn lockstep_run_reproduces_the_in_process_simulation() {
    let sb = Sandbox::new("inproc");
    let cfg = deployment(&sb, "d.toml", &[("duration_s = 30.0", "duration_s = 6.0")]);
    let log = sb.path("run.wlog");
    let stdout = sb.up(&cfg, &log, &["--lockstep"]);
    assert!(
        stdout.contains("MAE_f*") && stdout.contains("deadline misses 0"),
        "{stdout}"
    );

    let text = std::fs::read_to_string(&cfg).unwrap();
    let dep = runtime::Deployment::parse(&text, "d.toml").unwrap();
    let scen = dep.scenario();
    let sim = sim::run(&scen).unwrap();
    let stack = runlog::read(&log).unwrap();
    let rows = stack.rows(0);
    assert_eq!(rows.len(), sim.cycles.t.len(), "one row per cycle");
    // the same world and computations in separate processes: every command and
    // every measured force equal to the bit
    let commands = stack.commands(0);
    assert_eq!(commands.len(), sim.cycles.theta_c.len());
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(
            commands[&(i as u64)].to_bits(),
            sim.cycles.theta_c[i].to_bits(),
            "θc differs at cycle {i}"
        );
        if i > 0 {
            // the drive holds the command of the cycle before
            assert_eq!(r.theta_c.to_bits(), sim.cycles.theta_c[i - 1].to_bits());
        }
        assert_eq!(
            r.f.to_bits(),
            sim.cycles.sample[i].f.to_bits(),
            "f differs at cycle {i}"
        );
    }
    let in_process: Vec<runlog::Row> = (0..sim.cycles.t.len())
        .map(|i| runlog::Row {
            stamp: i as u64,
            t: sim.cycles.t[i],
            theta_c: sim.cycles.theta_c[i],
            theta_s: sim.cycles.sample[i].theta_s,
            theta_w: sim.cycles.sample[i].theta_w,
            f: sim.cycles.sample[i].f,
            f_c: scen.force.value(sim.cycles.t[i]),
        })
        .collect();
    let (mae_stack, _) = runlog::tracking(&rows).unwrap();
    let (mae_sim, _) = runlog::tracking(&in_process).unwrap();
    assert!(
        (mae_stack - mae_sim).abs() <= 0.01 * mae_sim,
        "MAE_f* {mae_stack} (processes) vs {mae_sim} (in-process)"
    );
    assert!(
        sb.shm_leftovers().is_empty(),
        "left in /dev/shm: {:?}",
        sb.shm_leftovers()
    );
}

#[test]
fn two_lockstep_runs_write_identical_logs() {
    let sb = Sandbox::new("determinism");
    let cfg = deployment(&sb, "d.toml", &[("duration_s = 30.0", "duration_s = 3.0")]);
    let (a, b) = (sb.path("a.wlog"), sb.path("b.wlog"));
    sb.up(&cfg, &a, &["--seed", "7"]);
    sb.up(&cfg, &b, &["--seed", "7"]);
    let x = std::fs::read(&a).unwrap();
    assert!(x.len() > 10_000, "a real log: {} bytes", x.len());
    e2e::assert_same_logs(&a, &b);
    // another seed is another run
    let c = sb.path("c.wlog");
    sb.up(&cfg, &c, &["--seed", "8"]);
    assert_ne!(x, std::fs::read(&c).unwrap());
}

#[test]
fn export_writes_the_rows_of_the_log() {
    let sb = Sandbox::new("export");
    let cfg = deployment(&sb, "d.toml", &[("duration_s = 30.0", "duration_s = 2.0")]);
    let log = sb.path("run.wlog");
    sb.up(&cfg, &log, &[]);
    let dir = sb.path("csv");
    let out = sb.winch(&[
        "export",
        log.to_str().unwrap(),
        "--csv",
        dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(dir.join("winch0.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("t,theta_c,theta_s,theta_w,f,f_c"));
    let rows = runlog::read(&log).unwrap().rows(0);
    let parsed: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|c| c.parse::<f64>().unwrap()).collect())
        .collect();
    assert_eq!(parsed.len(), rows.len());
    assert_eq!(parsed.len(), 400);
    for (p, r) in parsed.iter().zip(&rows) {
        let want = [r.t, r.theta_c, r.theta_s, r.theta_w, r.f, r.f_c];
        for (a, b) in p.iter().zip(want) {
            assert_eq!(a.to_bits(), b.to_bits(), "round trip is exact");
        }
    }
}

#[test]
fn a_log_cut_anywhere_reads_to_its_last_whole_frame() {
    let sb = Sandbox::new("torn");
    let cfg = deployment(&sb, "d.toml", &[("duration_s = 30.0", "duration_s = 1.0")]);
    let log = sb.path("run.wlog");
    sb.up(&cfg, &log, &[]);
    let bytes = std::fs::read(&log).unwrap();
    let whole = runlog::read(&log).unwrap();
    assert!(whole.torn_tail.is_none());
    let mut rng = dsp::Rng::new(11);
    // anywhere after the header (a log cut inside its header is not a log)
    let header_end = record::LogReader::open(&log).unwrap().data_start() as usize + 1;
    for _ in 0..40 {
        let cut = header_end + (rng.next_u64() as usize) % (bytes.len() - header_end);
        let p = sb.path("cut.wlog");
        std::fs::write(&p, &bytes[..cut]).unwrap();
        let r = runlog::read(&p).unwrap();
        assert!(r.entries.len() <= whole.entries.len());
        assert_eq!(
            r.entries[..],
            whole.entries[..r.entries.len()],
            "a prefix of the whole log"
        );
        let out = sb.winch(&["log", "info", p.to_str().unwrap()]);
        assert!(out.status.success());
        let info = String::from_utf8_lossy(&out.stdout);
        assert!(info.contains("torn tail"), "{info}");
    }
}

#[test]
fn replay_reproduces_lockstep_and_realtime_runs_bit_for_bit() {
    let sb = Sandbox::new("replay");
    let cfg = deployment(&sb, "d.toml", &[("duration_s = 30.0", "duration_s = 2.0")]);
    for mode in ["--lockstep", "--realtime"] {
        let log = sb.path(&format!("run{mode}.wlog"));
        sb.up(&cfg, &log, &[mode]);
        let out = sb.winch(&["replay", log.to_str().unwrap(), "--check"]);
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{mode}: {stdout}{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(stdout.contains("outputs identical bit for bit"), "{stdout}");
        // lockstep logs every output; in realtime an output that comes after the
        // master's deadline in the very last cycle may be missing from the log
        let cycles: usize = stdout
            .split(": ")
            .nth(1)
            .and_then(|s| s.split(' ').next())
            .and_then(|n| n.parse().ok())
            .unwrap_or(0);
        if mode == "--lockstep" {
            assert_eq!(cycles, 400, "{stdout}");
        } else {
            assert!(cycles >= 390, "{stdout}");
        }
    }
    // another estimator setting is caught at the first cycle, topic and field it changes
    let other = deployment(
        &sb,
        "other.toml",
        &[("tau_pred = 0.0159", "tau_pred = 0.0161")],
    );
    let log = sb.path("run--lockstep.wlog");
    let out = sb.winch(&[
        "replay",
        log.to_str().unwrap(),
        "--check",
        "--config",
        other.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(
        err.contains("cycle 0, topic winch/0/estimate, field tau_pred"),
        "{err}"
    );
    assert!(sb.shm_leftovers().is_empty(), "{:?}", sb.shm_leftovers());
}

#[test]
fn a_killed_logger_is_restarted_into_a_new_segment() {
    let sb = Sandbox::new("restart");
    let cfg = deployment(
        &sb,
        "restart.toml",
        &[("duration_s = 30.0", "duration_s = 4.0")],
    );
    let log = sb.path("run.wlog");
    let child = sb
        .command("winch")
        .args([
            "up",
            cfg.to_str().unwrap(),
            "--realtime",
            "--record",
            log.to_str().unwrap(),
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // find this run's logger (its arguments name our log file) and SIGKILL it
    let logger = (0..200).find_map(|_| {
        std::thread::sleep(std::time::Duration::from_millis(20));
        std::fs::read_dir("/proc")
            .ok()?
            .filter_map(|e| e.ok())
            .find_map(|e| {
                let cmd = std::fs::read(e.path().join("cmdline")).ok()?;
                let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
                (cmd.contains("logger") && cmd.contains(log.to_str().unwrap()))
                    .then(|| e.file_name().to_string_lossy().parse::<i32>().ok())
                    .flatten()
            })
    });
    let pid = logger.expect("the logger runs");
    std::thread::sleep(std::time::Duration::from_millis(1500));
    assert!(std::process::Command::new("kill")
        .args(["-9", &pid.to_string()])
        .status()
        .unwrap()
        .success());
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    // the first segment reads to its last whole frame; the restarted logger wrote a second
    let first = runlog::read(&log).unwrap();
    let second = runlog::read(&sb.path("run.1.wlog")).unwrap();
    assert_eq!(second.segment, 1);
    let (a, b) = (first.span().unwrap(), second.span().unwrap());
    assert!(a.last < b.last, "{a:?} {b:?}");
    assert!(b.last >= 790, "the new segment runs to the end: {b:?}");
    assert!(sb.shm_leftovers().is_empty(), "{:?}", sb.shm_leftovers());
}

#[test]
fn a_model_the_discrepancy_tool_wrote_runs_in_the_basin_and_then_fits_it() {
    let sb = Sandbox::new("stk_model");
    let cfg = deployment(&sb, "d.toml", &[]);
    let ok = |out: std::process::Output| {
        let text = format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(out.status.success(), "{text}");
        text
    };
    let path = |p: &std::path::Path| p.to_str().unwrap().to_string();
    // a run of the paper's winch, diagnosed against the bare nominal model
    let (a, csv_a) = (sb.path("a.wlog"), sb.path("csv_a"));
    sb.up(&cfg, &a, &[]);
    ok(sb.winch(&["export", &path(&a), "--csv", &path(&csv_a)]));
    let nominal = sb.path("nominal.toml");
    std::fs::write(
        &nominal,
        "[actuator]\nk_theta_r = 8.235\ntheta_0 = 0.30\ntau_cs = 0.0062\nr0 = 0.06\n",
    )
    .unwrap();
    let corrected = sb.path("corrected.toml");
    let csv = path(&csv_a.join("winch0.csv"));
    ok(sb.winch(&[
        "diagnose",
        &csv,
        "--model",
        &path(&nominal),
        "--write-model",
        &path(&corrected),
        "--quiet",
    ]));
    let model = std::fs::read_to_string(&corrected).unwrap();
    assert!(model.contains("[effects.coulomb_friction]"), "{model}");
    // the corrected model appended to the deployment is the basin's winch: a run of
    // it, diagnosed against it, leaves nothing to name
    let run = sb.path("run.toml");
    std::fs::write(&run, std::fs::read_to_string(&cfg).unwrap() + &model).unwrap();
    let (b, csv_b) = (sb.path("b.wlog"), sb.path("csv_b"));
    sb.up(&run, &b, &[]);
    ok(sb.winch(&["export", &path(&b), "--csv", &path(&csv_b)]));
    let json = sb.path("b.json");
    let csv = path(&csv_b.join("winch0.csv"));
    ok(sb.winch(&[
        "diagnose",
        &csv,
        "--model",
        &path(&corrected),
        "--json",
        &path(&json),
        "--quiet",
    ]));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["effects"].as_array().map(|e| e.len()), Some(0), "{v}");
    // the log's header has the winch the basin ran
    let header = runlog::read(&b).unwrap().deployment;
    assert!(
        header.contains("[effects.coulomb_friction]"),
        "the log records the winch it ran"
    );
}
