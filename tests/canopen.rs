//! The servo drivers speak CANopen (CiA 402, cyclic synchronous position mode) to
//! fake-hardware's emulated drives on an in-memory bus between processes: a lockstep
//! run over the bus matches the direct bus, its commands reach the drive quantised
//! to encoder counts, it repeats byte for byte; SocketCAN fails with one clear line
//! where the kernel has none; a killed driver's drive faults and holds, and the
//! restarted driver re-enables it without a jump; a driver of a whole bus drives
//! every axis on it with one SYNC (as the drivers of one winch each do), and when
//! it is killed every axis on its bus holds while the other bus runs on.

use e2e::{deployment, deployment_from, pid_of, signal, Sandbox};
use msgs::LogEntry;
use record::runlog;
use runtime::supervision::ProcState;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

const BUS: (&str, &str) = (
    "max_rate = 100.0",
    "max_rate = 100.0\nbus = \"memory:can0\"",
);

fn mae(log: &Path) -> f64 {
    let l = runlog::read(log).unwrap();
    runlog::tracking(&l.rows(0)).expect("enough rows").0
}

/// Per cycle, an entry of winch 0 picked by `f`.
fn per_cycle<T>(log: &runlog::RunLog, f: impl Fn(&LogEntry) -> Option<T>) -> BTreeMap<u64, T> {
    log.entries
        .iter()
        .filter_map(|e| f(e).map(|v| (e.stamp(), v)))
        .collect()
}

#[test]
fn lockstep_over_the_memory_bus_matches_the_direct_bus() {
    let sb = Sandbox::new("can_lockstep");
    let dur = ("duration_s = 30.0", "duration_s = 6.0");
    let direct = deployment(&sb, "direct.toml", &[dur]);
    let can = deployment(&sb, "can.toml", &[dur, BUS]);
    let (dlog, clog) = (sb.path("direct.wlog"), sb.path("can.wlog"));
    sb.up(&direct, &dlog, &["--lockstep"]);
    let out = sb.up(&can, &clog, &["--lockstep"]);
    assert!(out.contains("deadline misses 0"), "{out}");
    let (m_direct, m_can) = (mae(&dlog), mae(&clog));
    println!("MAE_f*: direct {m_direct:.6} N, CANopen over memory:can0 {m_can:.6} N");
    assert!(
        (m_can - m_direct).abs() <= 0.01 * m_direct,
        "MAE_f* {m_can} (CANopen) vs {m_direct} (direct)"
    );

    // every command the drive latched is the controller's, in encoder counts
    let text = std::fs::read_to_string(&can).unwrap();
    let dep = runtime::Deployment::parse(&text, "can.toml").unwrap();
    let scale = dep.position_scale().unwrap();
    let quantised = |x: f64| scale.to_rad(scale.to_counts(x).unwrap());
    let log = runlog::read(&clog).unwrap();
    let commands = log.commands(0);
    let applied = per_cycle(&log, |e| match e {
        LogEntry::Truth(0, t) => Some(t.theta_c_applied),
        _ => None,
    });
    let targets = per_cycle(&log, |e| match e {
        LogEntry::ServoState(0, s) => Some(s.theta_target),
        _ => None,
    });
    assert_eq!(applied.len(), 1200);
    assert_eq!(targets.len(), 1200, "a servo state every cycle");
    let mut checked = 0;
    for (&k, &t) in targets.range(1..) {
        // the drive tracks in cycle k the target it latched at the SYNC of cycle k − 1
        let c = commands[&(k - 1)];
        assert_eq!(
            t.to_bits(),
            quantised(c).to_bits(),
            "cycle {k}: target {t}, command {c}"
        );
        // which reaches the simulated servo's input at the start of cycle k + 1
        if let Some(&a) = applied.get(&(k + 1)) {
            assert_eq!(a.to_bits(), t.to_bits(), "applied in cycle {}", k + 1);
        }
        checked += 1;
    }
    assert_eq!(checked, 1199);
}

#[test]
fn socketcan_without_kernel_support_fails_with_one_line() {
    if Path::new("/sys/class/net/can0").exists() {
        eprintln!("this machine has can0: skipped");
        return;
    }
    let sb = Sandbox::new("can_socketcan");
    let cfg = deployment(
        &sb,
        "d.toml",
        &[
            ("duration_s = 30.0", "duration_s = 2.0"),
            (
                "max_rate = 100.0",
                "max_rate = 100.0\nbus = \"socketcan:can0\"",
            ),
        ],
    );
    let log = sb.path("run.wlog");
    let out = sb.winch(&[
        "up",
        cfg.to_str().unwrap(),
        "--lockstep",
        "--record",
        log.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!out.status.success(), "succeeded: {err}");
    let lines: Vec<&str> = err
        .lines()
        .filter(|l| l.contains("socketcan:can0"))
        .collect();
    assert!(
        lines.iter().any(|l| l
            .contains("servo-driver[socketcan:can0]: socketcan:can0: cannot open CAN interface")),
        "{err}"
    );
    println!("{}", lines[0]);
    println!(
        "left in /dev/shm after the failed start: {:?}",
        sb.shm_leftovers()
    );
}

#[test]
fn a_killed_driver_leaves_the_drive_holding_and_its_successor_re_enables_it() {
    let sb = Sandbox::new("can_kill");
    // the successor starts after the drive's own watchdog (10 cycles) has fired
    let slow_restart = (
        "[servo_driver]",
        "[supervisor.services.servo-driver]\nbackoff_initial_ms = 200\n\n[servo_driver]",
    );
    let cfg = deployment(
        &sb,
        "d.toml",
        &[("duration_s = 30.0", "duration_s = 8.0"), slow_restart, BUS],
    );
    let log = sb.path("run.wlog");
    let child = sb.spawn_up(&cfg, &["--realtime", "--record", log.to_str().unwrap()]);
    let label = "servo-driver[memory:can0]";
    let s = sb
        .wait_status(Duration::from_secs(30), |s| {
            s.processes
                .iter()
                .any(|p| p.label == label && p.cycle.is_some_and(|c| c >= 500))
        })
        .expect("the driver runs 500 cycles");
    let old = pid_of(&s, label).unwrap();
    signal(old, libc::SIGKILL);
    sb.wait_status(Duration::from_secs(5), |s| {
        s.processes.iter().any(|p| {
            p.label == label && p.state == ProcState::Running && p.pid != old && p.pid != 0
        })
    })
    .expect("the driver is restarted");
    let out = child.wait_with_output().unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "the run failed: {text}");
    // the drive faulted by its own watchdog, the new driver re-enabled it
    assert!(text.contains("faulted (EMCY 0x8250"), "{text}");
    assert!(
        text.contains("fault reset, operation enabled again through the state machine"),
        "{text}"
    );

    let log = runlog::read(&log).unwrap();
    let states = per_cycle(&log, |e| match e {
        LogEntry::ServoState(0, s) => Some(*s),
        _ => None,
    });
    let truth = per_cycle(&log, |e| match e {
        LogEntry::Truth(0, t) => Some(*t),
        _ => None,
    });
    // the driver's silence: the longest gap between its reports
    let stamps: Vec<u64> = states.keys().copied().collect();
    let (dead_from, back) = stamps
        .windows(2)
        .map(|w| (w[0], w[1]))
        .max_by_key(|(a, b)| b - a)
        .unwrap();
    println!("driver silent from cycle {dead_from} to {back}");
    assert!(
        back - dead_from > 10,
        "the drive's watchdog had time to fire"
    );
    let at_kill = truth[&dead_from].theta_s;
    let band = (dead_from..back)
        .filter_map(|k| truth.get(&k))
        .map(|t| (t.theta_s - at_kill).abs())
        .fold(0.0, f64::max);
    println!("θs stayed within {band:.5} rad of {at_kill:.5} rad while the driver was dead");
    assert!(band < 0.05, "the shaft moved {band} rad while held");
    // the simulated servo's command stays put while the drive holds
    let held = truth[&(dead_from + 15)].theta_c_applied;
    for k in dead_from + 15..back {
        assert_eq!(
            truth[&k].theta_c_applied, held,
            "cycle {k}: the drive let go"
        );
    }
    // the first target after the re-enable is the actual position
    let first = states[&back];
    println!(
        "first report after restart: target {:.6} rad, actual {:.6} rad",
        first.theta_target, first.theta_actual
    );
    assert!(
        (first.theta_target - first.theta_actual).abs() < 1e-3,
        "{first:?}"
    );
    assert!((first.theta_target - at_kill).abs() < 0.05, "{first:?}");
    // and the shaft command never jumps by more than max_step (0.5 rad)
    let applied: Vec<(u64, f64)> = truth.iter().map(|(&k, t)| (k, t.theta_c_applied)).collect();
    let (at, jump) = applied
        .windows(2)
        .map(|w| (w[1].0, (w[1].1 - w[0].1).abs()))
        .fold((0, 0.0), |m, x| if x.1 > m.1 { x } else { m });
    println!("largest command step at cycle {at}");
    let after = (back..back + 40)
        .filter_map(|k| truth.get(&k))
        .map(|t| (t.theta_c_applied - at_kill).abs())
        .fold(0.0, f64::max);
    println!("largest command step {jump:.5} rad; within 40 cycles of the restart {after:.5} rad off the held position");
    assert!(jump <= 0.5, "a command step of {jump} rad");
    assert!(
        truth.keys().last() == Some(&1599),
        "the run completes: {:?}",
        truth.keys().last()
    );
}

#[test]
fn a_bus_that_cannot_carry_the_cycle_is_refused() {
    let sb = Sandbox::new("can_overload");
    // one drive at 200 Hz needs about 57 kbit/s
    let cfg = deployment(
        &sb,
        "d.toml",
        &[(
            "max_rate = 100.0",
            "max_rate = 100.0\nbus = \"memory:can0\"\nbitrate = 20000",
        )],
    );
    let out = sb.winch(&["up", cfg.to_str().unwrap(), "--lockstep"]);
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!out.status.success(), "an overloaded bus ran: {err}");
    assert!(
        err.contains("servo_driver.bus") && err.contains("20 kbit/s CAN bus"),
        "{err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
}

#[test]
fn two_lockstep_runs_over_the_memory_bus_write_identical_logs() {
    let sb = Sandbox::new("can_determinism");
    let cfg = deployment(
        &sb,
        "d.toml",
        &[("duration_s = 30.0", "duration_s = 3.0"), BUS],
    );
    let (a, b) = (sb.path("a.wlog"), sb.path("b.wlog"));
    sb.up(&cfg, &a, &["--lockstep", "--seed", "7"]);
    sb.up(&cfg, &b, &["--lockstep", "--seed", "7"]);
    let bytes = std::fs::metadata(&a).unwrap().len();
    assert!(bytes > 10_000, "a real log: {bytes} bytes");
    e2e::assert_same_logs(&a, &b);
    assert!(
        sb.shm_leftovers().is_empty(),
        "left in /dev/shm: {:?}",
        sb.shm_leftovers()
    );
}

/// The lab's four winches with `bus` as `servo_driver.bus`, for `duration` s.
fn lab(sb: &Sandbox, name: &str, duration: &str, bus: &str, extra: &[(&str, &str)]) -> PathBuf {
    let dur = format!("duration_s = {duration}");
    let bus = format!("bus = {bus} ");
    let mut edits = vec![
        ("duration_s = 30.0", dur.as_str()),
        ("bus = \"direct\" ", bus.as_str()),
    ];
    edits.extend_from_slice(extra);
    deployment_from(sb, "lab.toml", name, &edits)
}

#[test]
fn drivers_per_winch_on_one_bus_run_as_the_driver_of_the_bus() {
    let sb = Sandbox::new("can_per_winch");
    let bus = "\"memory:can0\"";
    let per_bus = lab(&sb, "bus.toml", "2.0", bus, &[]);
    let per_winch = lab(
        &sb,
        "winch.toml",
        "2.0",
        bus,
        &[("[safety]", "processes = \"per-winch\"\n\n[safety]")],
    );
    let (a, b) = (sb.path("bus.wlog"), sb.path("winch.wlog"));
    let out = sb.up(&per_bus, &a, &["--lockstep"]);
    assert!(out.contains("deadline misses 0"), "{out}");
    let out = sb.up(&per_winch, &b, &["--lockstep"]);
    assert!(out.contains("deadline misses 0"), "{out}");
    // one process for the bus, or one per winch gated by node 1's: the same cycles
    let (la, lb) = (runlog::read(&a).unwrap(), runlog::read(&b).unwrap());
    assert_eq!(la.winches(), vec![0, 1, 2, 3]);
    let first = la.entries.iter().zip(&lb.entries).position(|(p, q)| p != q);
    assert_eq!(first, None, "entries differ first at {first:?}");
    assert_eq!(la.entries.len(), lb.entries.len());
    assert!(sb.shm_leftovers().is_empty(), "{:?}", sb.shm_leftovers());
}

#[test]
fn a_killed_bus_driver_holds_every_axis_on_its_bus_and_the_other_bus_runs_on() {
    let sb = Sandbox::new("can_bus_kill");
    let cfg = lab(
        &sb,
        "lab.toml",
        "8.0",
        "[\"memory:can0\", \"memory:can0\", \"memory:can1\", \"memory:can1\"]",
        &[(
            "[supervisor.services.logger]",
            "[supervisor.services.servo-driver]\nbackoff_initial_ms = 300\n[supervisor.services.logger]",
        )],
    );
    let log = sb.path("run.wlog");
    let child = sb.spawn_up(&cfg, &["--realtime", "--record", log.to_str().unwrap()]);
    let label = "servo-driver[memory:can0]";
    let s = sb
        .wait_status(Duration::from_secs(30), |s| {
            s.processes
                .iter()
                .any(|p| p.label == label && p.cycle.is_some_and(|c| c >= 600))
        })
        .expect("can0's driver runs 600 cycles");
    assert!(
        pid_of(&s, "servo-driver[memory:can1]").is_some(),
        "a driver per bus: {:?}",
        s.processes
    );
    let old = pid_of(&s, label).unwrap();
    signal(old, libc::SIGKILL);
    sb.wait_status(Duration::from_secs(5), |s| {
        s.processes.iter().any(|p| {
            p.label == label && p.state == ProcState::Running && p.pid != old && p.pid != 0
        })
    })
    .expect("can0's driver is restarted");
    let out = child.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "the run failed: {text}");
    // both drives of can0 faulted by their own watchdogs; the successor reset both
    for node in [1, 2] {
        assert!(
            text.contains(&format!(
                "drive node {node} on memory:can0 faulted (EMCY 0x8250"
            )),
            "{text}"
        );
    }
    for (w, node) in [(0, 1), (1, 2)] {
        let reset = format!(
            "servo-driver[memory:can0]: winch {w}: drive node {node} was in Fault: fault reset, \
             operation enabled again through the state machine"
        );
        assert!(text.contains(&reset), "{text}");
    }

    let log = runlog::read(&log).unwrap();
    let mut truth: BTreeMap<(u8, u64), msgs::TruthMsg> = BTreeMap::new();
    let mut states: BTreeMap<(u8, u64), msgs::DriveState> = BTreeMap::new();
    for e in &log.entries {
        match e {
            LogEntry::Truth(i, t) => {
                truth.insert((*i, t.stamp), *t);
            }
            LogEntry::ServoState(i, s) => {
                states.insert((*i, s.stamp), *s);
            }
            _ => {}
        }
    }
    let missed = |w: u8, from: u64, to: u64| -> Vec<u64> {
        truth
            .range((w, from)..=(w, to))
            .filter(|(_, t)| t.missed == 1)
            .map(|((_, k), _)| *k)
            .collect()
    };
    let last = truth.keys().map(|(_, k)| *k).max().unwrap();
    assert_eq!(last, 1599, "the run completes");
    let silence = |w: u8| {
        let stamps: Vec<u64> = states.range((w, 0)..(w + 1, 0)).map(|(k, _)| k.1).collect();
        stamps
            .windows(2)
            .map(|p| (p[0], p[1]))
            .max_by_key(|(a, b)| b - a)
            .unwrap()
    };
    // the driver's silence on each of can0's winches: the longest gap of its reports
    // (the last one or two before the kill may be lost with the dead process's
    // shared memory, cleaned before its successor starts)
    let (dead, back) = silence(0);
    assert_eq!(silence(1).1, back, "one driver, one outage");
    // the drives missed their SYNCs from the kill to the successor's bring-up
    let outage = |w: u8| {
        let m = missed(w, dead, back);
        let from = *m.first().expect("the outage shows");
        let to = (from..).take_while(|k| m.contains(k)).last().unwrap();
        (from, to)
    };
    let (from, to) = outage(0);
    println!("can0's driver silent from cycle {dead} to {back}, its drives missed {from}..={to}");
    assert_eq!(outage(1), (from, to), "the axes of can0 held together");
    assert!(to - from >= 20, "the drives' watchdogs had time to fire");
    for w in [0u8, 1] {
        // no SYNC, no command: the drive holds
        let held = truth[&(w, from + 2)].theta_c_applied;
        let mut f = (f64::INFINITY, f64::NEG_INFINITY);
        for k in from + 2..=to {
            let t = truth[&(w, k)];
            assert_eq!(
                t.theta_c_applied, held,
                "winch {w} cycle {k}: the drive let go"
            );
            f = (f.0.min(t.f), f.1.max(t.f));
        }
        println!("winch {w}: tension {:.3}..{:.3} N while held", f.0, f.1);
        assert!(f.0 > 2.0 && f.1 < 15.0, "winch {w}: {f:?}");
        // back from the actual position: no jump, then no miss
        let first = states[&(w, back)];
        println!(
            "winch {w}: first report after the restart: target {:.6} rad, actual {:.6} rad",
            first.theta_target, first.theta_actual
        );
        assert!(
            (first.theta_target - first.theta_actual).abs() < 1e-3,
            "winch {w}: {first:?}"
        );
        assert!(
            (first.theta_target - held).abs() < 0.05,
            "winch {w}: {first:?}"
        );
        let applied: Vec<f64> = truth
            .range((w, 0)..(w + 1, 0))
            .map(|(_, t)| t.theta_c_applied)
            .collect();
        let jump = applied
            .windows(2)
            .map(|p| (p[1] - p[0]).abs())
            .fold(0.0, f64::max);
        println!("winch {w}: largest command step {jump:.5} rad");
        assert!(jump <= 0.5, "winch {w}: a command step of {jump} rad");
        // back to normal: a late cycle now and then is the loaded machine's (the
        // suite runs its tests side by side), a run of them would be the driver's
        let late = missed(w, last - 400, last);
        assert!(
            late.len() <= 8,
            "winch {w} still missed {late:?} after the restart"
        );
    }
    // the other bus ran on
    for w in [2u8, 3] {
        let m = missed(w, from, to);
        assert!(
            m.is_empty(),
            "winch {w} (can1) missed cycles {m:?} during can0's outage"
        );
    }
    assert!(sb.shm_leftovers().is_empty(), "{:?}", sb.shm_leftovers());
}
