//! The run log under faults and bad input: one `--record` path for two runs, a stale
//! or foreign segment beside a log, a full disk, damaged frames in `export` and
//! `replay`, a logger restart in `log info`, and `log dump`'s range.

use e2e::{deployment, Sandbox};
use std::path::{Path, PathBuf};
use std::process::{Child, Output};
use std::time::{Duration, Instant};

fn text(out: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&out.stdout).to_string(),
        String::from_utf8_lossy(&out.stderr).to_string(),
    )
}

fn s(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 path")
}

/// Waits for a child, killing it (and failing) after `limit`.
fn finish(mut child: Child, limit: Duration) -> Output {
    let until = Instant::now() + limit;
    while matches!(child.try_wait(), Ok(None)) {
        if Instant::now() > until {
            let _ = child.kill();
            let out = child.wait_with_output().unwrap();
            panic!(
                "still running after {limit:?}: {}{}",
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

/// Overwrites `n` bytes at `at` of a file with 0xA5.
fn damage(path: &Path, at: usize, n: usize) {
    let mut bytes = std::fs::read(path).unwrap();
    bytes[at..at + n].fill(0xA5);
    std::fs::write(path, bytes).unwrap();
}

#[test]
fn one_record_path_is_one_run() {
    let a = Sandbox::new("logs_same_a");
    let b = Sandbox::new("logs_same_b");
    let cfg = deployment(&a, "d.toml", &[("duration_s = 30.0", "duration_s = 2.0")]);
    let log = a.path("same.wlog");
    // two runs at once, each in its own namespace, one path
    let runs: Vec<Child> = [(&a, "1"), (&b, "2")]
        .into_iter()
        .map(|(sb, seed)| sb.spawn_up(&cfg, &["--seed", seed, "--record", s(&log)]))
        .collect();
    let outs: Vec<Output> = runs
        .into_iter()
        .map(|c| finish(c, Duration::from_secs(60)))
        .collect();
    let ok: Vec<&Output> = outs.iter().filter(|o| o.status.success()).collect();
    let refused: Vec<&Output> = outs.iter().filter(|o| !o.status.success()).collect();
    assert_eq!((ok.len(), refused.len()), (1, 1), "{outs:?}");
    let (_, err) = text(refused[0]);
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(
        err.contains("same.wlog: exists") && err.contains("--record"),
        "{err}"
    );
    assert!(!a.path("same.1.wlog").exists(), "no second segment");
    // the log is the one run's, whole: its seed in the header, its result printed
    let (stdout, _) = text(ok[0]);
    let header = record::LogReader::read_header(&log).unwrap();
    let seed = if outs[0].status.success() { 1 } else { 2 };
    assert_eq!(header.seed, seed);
    let rows = record::runlog::read(&log).unwrap().rows(0);
    assert_eq!(rows.len(), 400, "{stdout}");

    // a stale segment of an earlier run beside a new path: refused before any
    // process starts, in one line naming it
    let next = a.path("next.wlog");
    std::fs::copy(&log, a.path("next.1.wlog")).unwrap();
    let started = Instant::now();
    let out = a.winch(&["up", s(&cfg), "--record", s(&next)]);
    let (_, err) = text(&out);
    assert!(!out.status.success());
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(
        err.contains("next.1.wlog: a segment of an earlier run's log"),
        "{err}"
    );
    assert!(!next.exists() && started.elapsed() < Duration::from_secs(2));

    // a foreign file taking a segment's name beside a log is not merged: log info
    // names it, export and dump leave it out
    let other = a.path("other.wlog");
    a.up(&cfg, &other, &["--seed", "7"]);
    std::fs::copy(&other, a.path("same.1.wlog")).unwrap();
    let out = a.winch(&["log", "info", s(&log)]);
    let (info, _) = text(&out);
    assert!(out.status.success(), "{info}");
    assert!(
        info.contains("same.1.wlog: a segment of another run (deployment single, lockstep, seed 7"),
        "{info}"
    );
    assert!(info.contains("cycles     0..=399 (400 cycles)"), "{info}");
    assert!(!info.contains("segment 1 "), "{info}");
    let csv = a.path("csv");
    let out = a.winch(&["export", s(&log), "--csv", s(&csv)]);
    let (stdout, err) = text(&out);
    assert!(out.status.success(), "{err}");
    assert!(stdout.contains("winch0.csv: 400 rows"), "{stdout}");
    assert!(
        err.contains("skipped") && err.contains("same.1.wlog"),
        "{err}"
    );
}

/// A 1 MB tmpfs mounted in the sandbox, unmounted when dropped.
struct Tmpfs(PathBuf);

impl Tmpfs {
    fn mount(dir: PathBuf) -> Option<Tmpfs> {
        std::fs::create_dir_all(&dir).unwrap();
        let out = std::process::Command::new("mount")
            .args(["-t", "tmpfs", "-o", "size=1m", "tmpfs", s(&dir)])
            .output();
        match out {
            Ok(o) if o.status.success() => Some(Tmpfs(dir)),
            Ok(o) => {
                println!(
                    "skipped: cannot mount a tmpfs at {}: {}",
                    dir.display(),
                    String::from_utf8_lossy(&o.stderr).trim()
                );
                None
            }
            Err(e) => {
                println!("skipped: cannot run mount: {e}");
                None
            }
        }
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = std::process::Command::new("umount").arg(&self.0).status();
    }
}

#[test]
fn a_full_disk_ends_the_run_and_what_was_written_reads() {
    let sb = Sandbox::new("logs_full");
    let Some(disk) = Tmpfs::mount(sb.path("disk")) else {
        return;
    };
    // 30 s of the paper's rig log about 2.4 MB: the disk fills after about 12 s
    let cfg = deployment(&sb, "d.toml", &[]);
    for mode in ["--lockstep", "--realtime"] {
        let log = disk.0.join(format!("full{mode}.wlog"));
        let mut args = vec![mode, "--record", s(&log)];
        if mode == "--realtime" {
            // what is left of the disk after the lockstep log
            let _ = std::fs::remove_file(disk.0.join("full--lockstep.wlog"));
            args.extend(["--duration", "20"]);
        }
        let out = finish(sb.spawn_up(&cfg, &args), Duration::from_secs(60));
        let (_, err) = text(&out);
        assert!(!out.status.success(), "{err}");
        let line = err
            .lines()
            .find(|l| l.contains("the disk is full"))
            .unwrap_or_else(|| panic!("no disk-full line: {err}"));
        // "… the log is saved up to cycle N (t = … s; this file holds cycles 0..=N) …"
        let upto: u64 = line
            .split("saved up to cycle ")
            .nth(1)
            .and_then(|r| r.split(' ').next())
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("no cycle in: {line}"));
        assert!(upto > 1000 && upto < 5999, "{line}");
        assert!(
            line.contains("no restart") || line.contains("the run ends"),
            "{line}"
        );
        assert!(
            !err.contains("restart in"),
            "the logger is not restarted: {err}"
        );
        assert!(
            err.contains("logger found its disk full; the run was ended"),
            "{err}"
        );
        // the written part reads and exports, up to that cycle
        let out = sb.winch(&["log", "info", s(&log)]);
        let (info, _) = text(&out);
        assert!(out.status.success(), "{info}");
        assert!(info.contains(&format!("cycles 0..={upto},")), "{info}");
        let csv = sb.path("csv");
        let out = sb.winch(&["export", s(&log), "--csv", s(&csv)]);
        let (stdout, err) = text(&out);
        assert!(out.status.success(), "{err}");
        let rows = std::fs::read_to_string(csv.join("winch0.csv"))
            .unwrap()
            .lines()
            .count() as u64
            - 1;
        assert!(rows >= upto, "{rows} rows, saved up to {upto}: {stdout}");
        // an empty segment beside it (a logger that could not write its header) is
        // skipped with a note
        let empty = record::runlog::segment_path(&log, 1);
        std::fs::write(&empty, b"").unwrap();
        let out = sb.winch(&["log", "info", s(&log)]);
        let (info, _) = text(&out);
        assert!(out.status.success(), "{info}");
        assert!(
            info.contains(&format!("skipped {}: empty", empty.display())),
            "{info}"
        );
        let out = sb.winch(&["export", s(&log), "--csv", s(&csv)]);
        let (_, err) = text(&out);
        assert!(out.status.success() && err.contains("empty"), "{err}");
        std::fs::remove_file(&empty).unwrap();
        assert!(sb.shm_leftovers().is_empty(), "{:?}", sb.shm_leftovers());
    }
}

#[test]
fn export_says_what_it_skipped_and_writes_a_fresh_set() {
    let sb = Sandbox::new("logs_export");
    let cfg = deployment(&sb, "d.toml", &[("duration_s = 30.0", "duration_s = 2.0")]);
    let log = sb.path("run.wlog");
    sb.up(&cfg, &log, &[]);
    let len = std::fs::metadata(&log).unwrap().len() as usize;
    damage(&log, len / 2, 3000);
    // an earlier export of a four-winch run beside a file of the user's
    let csv = sb.path("csv");
    std::fs::create_dir_all(&csv).unwrap();
    for f in ["winch0.csv", "winch3.csv", "platform.csv", "notes.txt"] {
        std::fs::write(csv.join(f), "old\n").unwrap();
    }
    let out = sb.winch(&["export", s(&log), "--csv", s(&csv)]);
    let (stdout, err) = text(&out);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("damaged frame"), "{err}");
    assert!(!csv.join("winch3.csv").exists() && !csv.join("platform.csv").exists());
    assert!(
        stdout.contains("winch3.csv: removed (of an earlier export)"),
        "{stdout}"
    );
    assert_eq!(
        std::fs::read_to_string(csv.join("notes.txt")).unwrap(),
        "old\n"
    );
    let rows: Vec<String> = std::fs::read_to_string(csv.join("winch0.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(String::from)
        .collect();
    // "…winch0.csv: no row for N cycles, X s (…): cycles A..=B"
    let line = err
        .lines()
        .find(|l| l.contains("winch0.csv: no row for"))
        .unwrap_or_else(|| panic!("no line of missing rows: {err}"));
    let n: usize = line
        .split("no row for ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap();
    assert!(
        n > 0 && rows.len() + n == 400,
        "{} rows: {line}",
        rows.len()
    );
    let secs = format!("{:.3} s", n as f64 * 0.005);
    assert!(line.contains(&secs), "{line}");
    // the step in t the skipped rows leave is where the line says
    let range = line.rsplit("cycles ").next().unwrap();
    let (a, b) = range.split_once("..=").unwrap();
    let (a, b): (u64, u64) = (a.parse().unwrap(), b.parse().unwrap());
    let t: Vec<f64> = rows
        .iter()
        .map(|r| r.split(',').next().unwrap().parse().unwrap())
        .collect();
    let step = t
        .windows(2)
        .position(|w| w[1] - w[0] > 0.0075)
        .expect("a step in t");
    assert!((t[step] / 0.005 - (a - 1) as f64).abs() < 1e-6, "{line}");
    assert!(
        (t[step + 1] / 0.005 - (b + 1) as f64).abs() < 1e-6,
        "{line}"
    );
}

#[test]
fn log_info_lists_every_segment_and_outage() {
    let sb = Sandbox::new("logs_info");
    let cfg = deployment(&sb, "d.toml", &[("duration_s = 30.0", "duration_s = 4.0")]);
    let log = sb.path("run.wlog");
    let child = sb.spawn_up(&cfg, &["--realtime", "--record", s(&log)]);
    // SIGKILL the logger once it has written a while
    let s0 = sb
        .wait_status(Duration::from_secs(20), |st| {
            st.processes
                .iter()
                .any(|p| p.label == "logger" && p.pid != 0)
                && st.uptime_s > 2.5
        })
        .expect("the run is up");
    e2e::signal(e2e::pid_of(&s0, "logger").unwrap(), libc::SIGKILL);
    let out = finish(child, Duration::from_secs(60));
    let (stdout, err) = text(&out);
    assert!(out.status.success(), "{stdout}{err}");
    let out = sb.winch(&["log", "info", s(&log)]);
    let (info, _) = text(&out);
    assert!(out.status.success(), "{info}");
    assert!(info.contains("segment 0  "), "{info}");
    assert!(
        info.contains("segment 1  ") && info.contains("run.1.wlog: cycles "),
        "{info}"
    );
    let outage = info
        .lines()
        .find(|l| l.starts_with("outage     cycles "))
        .unwrap_or_else(|| panic!("no outage: {info}"));
    assert!(
        outage.contains("the logger was down between segments 0 and 1"),
        "{outage}"
    );
    // "outage     cycles A..=B (N cycles, X s): …"
    let nums: Vec<&str> = outage
        .trim_start_matches("outage     cycles ")
        .split([' ', '(', ',', '.', '='])
        .filter(|x| !x.is_empty())
        .collect();
    let (a, b, n): (u64, u64, u64) = (
        nums[0].parse().unwrap(),
        nums[1].parse().unwrap(),
        nums[2].parse().unwrap(),
    );
    assert_eq!(b - a + 1, n, "{outage}");
    assert!(
        outage.contains(&format!("{:.3} s", n as f64 * 0.005)),
        "{outage}"
    );
    assert!(!info.contains("gaps       none"), "{info}");
    // dump reads across the segments, without the outage's cycles
    let out = sb.winch(&[
        "log",
        "dump",
        s(&log),
        "--from",
        &(a - 1).to_string(),
        "--to",
        &(b + 1).to_string(),
    ]);
    let (dump, _) = text(&out);
    assert!(out.status.success());
    let stamps = |k: u64| {
        dump.lines()
            .filter(|l| l.contains(&format!("stamp: {k},")))
            .count()
    };
    assert!(stamps(a - 1) > 0 && stamps(b + 1) > 0, "{dump}");
    assert_eq!(stamps(a), 0, "{dump}");
    // replay checks the cycles before the outage and names it
    let out = sb.winch(&["replay", s(&log), "--check"]);
    let (_, err) = text(&out);
    assert!(!out.status.success(), "{err}");
    let line = err.lines().last().unwrap();
    assert!(line.contains("identical bit for bit"), "{line}");
    let k: u64 = line
        .split("the log cannot supply cycles ")
        .nth(1)
        .and_then(|r| r.split("..=").next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{line}"));
    assert!(k <= a && k + 3 >= a, "{line}");
    if k == a {
        assert!(
            line.contains(&format!("the logger was down for cycles {a}..={b}")),
            "{line}"
        );
    }
}

#[test]
fn replay_of_a_damaged_log_names_the_cycles_it_cannot_supply() {
    let sb = Sandbox::new("logs_replay");
    let cfg = deployment(&sb, "d.toml", &[("duration_s = 30.0", "duration_s = 2.0")]);
    let log = sb.path("run.wlog");
    sb.up(&cfg, &log, &[]);
    let len = std::fs::metadata(&log).unwrap().len() as usize;
    damage(&log, len * 2 / 3, 700);
    let started = Instant::now();
    let out = sb.winch(&["replay", s(&log), "--check"]);
    let (_, err) = text(&out);
    assert!(!out.status.success(), "{err}");
    assert!(started.elapsed() < Duration::from_secs(20));
    assert!(!err.contains("produced no output"), "{err}");
    let line = err.lines().last().unwrap();
    assert!(line.contains("identical bit for bit"), "{line}");
    assert!(line.contains("damaged frame"), "{line}");
    assert!(
        line.contains("run.wlog: a damaged frame at byte ")
            || line.contains("run.wlog: damaged frames at bytes "),
        "{line}"
    );
    // "replayed N cycles before cycle K, … the log cannot supply cycles K..=399 (…"
    let k: u64 = line
        .split("the log cannot supply cycles ")
        .nth(1)
        .and_then(|r| r.split("..=").next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{line}"));
    assert!(k > 200 && k < 300, "{line}");
    assert!(
        line.contains(&format!("replayed {k} cycles before cycle {k}")),
        "{line}"
    );
    assert!(line.contains("..=399"), "{line}");
}

#[test]
fn log_dump_of_an_empty_range_is_an_error_naming_the_options() {
    let sb = Sandbox::new("logs_dump");
    let cfg = deployment(&sb, "d.toml", &[("duration_s = 30.0", "duration_s = 0.5")]);
    let log = sb.path("run.wlog");
    sb.up(&cfg, &log, &[]);
    let out = sb.winch(&["log", "dump", s(&log), "--from", "10", "--to", "5"]);
    let (stdout, err) = text(&out);
    assert!(!out.status.success() && stdout.is_empty());
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("--from 10") && err.contains("--to 5"), "{err}");
    let out = sb.winch(&["log", "dump", s(&log), "--from", "5", "--to", "5"]);
    let (stdout, _) = text(&out);
    assert!(
        out.status.success() && stdout.lines().count() >= 5,
        "{stdout}"
    );
}
