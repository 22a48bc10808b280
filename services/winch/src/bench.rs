//! `winch bench capacity`: what this machine carries in real time. The lab
//! deployment at each size × rate runs in realtime for a stated duration; each cell
//! reports its late cycles (and the stage they are owed to), the release lateness,
//! the CPU each kind of process took per cycle, the share of the machine's cores
//! the whole deployment took, and the force error. Beside them, the machine's own
//! floor: a cyclictest-style probe (a SCHED_FIFO thread on each CPU waking every
//! period, nothing else running) over the same duration, with its wake-up latency,
//! its stalls (wake-ups later than half a period: one that long anywhere in a
//! cycle's chain makes the cycle late) and the periods it overran. Late cycles are
//! read against the stalls: this VM is a guest whose CPUs the host takes away now
//! and then, which no setting inside it can prevent.

use crate::up;
use runtime::clock::{now_ns, sleep_until};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Options of `winch bench capacity`.
#[derive(clap::Args)]
pub struct CapacityArgs {
    /// The lab deployment each cell is made from.
    #[arg(long, default_value = "config/lab.toml")]
    pub config: PathBuf,
    /// Winch counts.
    #[arg(long, value_delimiter = ',', default_value = "1,2,4,8")]
    pub winches: Vec<usize>,
    /// Control rates [Hz].
    #[arg(long, value_delimiter = ',', default_value = "200,500,1000")]
    pub rates: Vec<f64>,
    /// Realtime seconds per cell (and per probe).
    #[arg(long, default_value_t = 30.0)]
    pub duration: f64,
    /// Where to write the table as JSON.
    #[arg(long, default_value = "out/capacity.json")]
    pub json: PathBuf,
    /// Skip the machine's probe.
    #[arg(long)]
    pub no_probe: bool,
}

/// `winch bench …`.
#[derive(clap::Subcommand)]
pub enum BenchCommand {
    /// Winches × rates in realtime beside the machine's floor: a capacity table.
    Capacity(CapacityArgs),
}

/// Runs it.
pub fn run(c: &BenchCommand) -> Result<(), String> {
    match c {
        BenchCommand::Capacity(a) => capacity(a),
    }
}

/// One cell of the table.
#[derive(Clone, Debug, Serialize)]
pub struct Cell {
    /// Winches.
    pub winches: usize,
    /// Control rate [Hz].
    pub rate_hz: f64,
    /// Realtime duration [s].
    pub duration_s: f64,
    /// Cycles run.
    pub cycles: u64,
    /// Cycles in which a winch's command missed its cycle.
    pub late_cycles: u64,
    /// Those by the stage they are owed to (`process stage`).
    pub late_at: Vec<(String, u64)>,
    /// Release lateness p50, p99, max [µs].
    pub release_us: [f64; 3],
    /// CPU per cycle by kind of process [µs] (each process of a per-winch kind).
    pub cpu_us_per_cycle: Vec<(String, f64, usize)>,
    /// CPU of every process of the run over its wall time, as a share of the cores.
    pub cpu_share: f64,
    /// Largest max |f − f_c| of the winches (f filtered at 10 Hz, after 2 s) [N].
    pub max_force_error_n: f64,
    /// Samples the logger could not take.
    pub dropped: u64,
}

/// The machine's floor at one period.
#[derive(Clone, Debug, Serialize)]
pub struct Probe {
    /// Rate [Hz].
    pub rate_hz: f64,
    /// Duration [s].
    pub duration_s: f64,
    /// Wake-ups (of every CPU's thread).
    pub wakeups: u64,
    /// Wake-up latency p50, p99, max [µs].
    pub latency_us: [f64; 3],
    /// Wake-ups later than half a period: a stall that long anywhere in a cycle's
    /// chain leaves the cycle too little of its period (the stack's p99 chain takes
    /// about half of a 1 kHz period).
    pub stalls: u64,
    /// Those by CPU.
    pub stalls_by_cpu: Vec<(usize, u64)>,
    /// Periods overrun: a wake-up later than a whole period.
    pub overruns: u64,
    /// Wake-ups later than 1 ms.
    pub over_1ms: u64,
}

/// The whole table.
#[derive(Clone, Debug, Serialize)]
pub struct Capacity {
    /// What the machine is.
    pub machine: String,
    /// When it ran (UTC, from the system clock).
    pub date: String,
    /// The base deployment.
    pub config: String,
    /// The cells.
    pub cells: Vec<Cell>,
    /// The probes, one per rate.
    pub probes: Vec<Probe>,
}

fn capacity(a: &CapacityArgs) -> Result<(), String> {
    if !(a.duration.is_finite() && a.duration >= 1.0) {
        return Err(format!("--duration {}: at least 1 s", a.duration));
    }
    if let Some(w) = a.winches.iter().find(|&&w| w == 0 || w > msgs::MAX_WINCHES) {
        return Err(format!(
            "--winches: {w} winches; 1 to {} are supported",
            msgs::MAX_WINCHES
        ));
    }
    if let Some(r) = a.rates.iter().find(|r| !(r.is_finite() && **r > 0.0)) {
        return Err(format!("--rates: {r} Hz is not a rate"));
    }
    let base = std::fs::read_to_string(&a.config)
        .map_err(|e| format!("{}: cannot read: {e}", a.config.display()))?;
    let work = std::env::temp_dir().join(format!("winch-capacity-{}", std::process::id()));
    std::fs::create_dir_all(&work).map_err(|e| format!("{}: {e}", work.display()))?;
    let result = cells_and_probes(a, &base, &work);
    let _ = std::fs::remove_dir_all(&work);
    let table = result?;
    print!("{}", render(&table));
    if let Some(p) = a.json.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(p).map_err(|e| format!("{}: cannot create: {e}", p.display()))?;
    }
    let text = serde_json::to_string_pretty(&table).map_err(|e| e.to_string())?;
    std::fs::write(&a.json, text)
        .map_err(|e| format!("{}: cannot write: {e}", a.json.display()))?;
    println!("written to {}", a.json.display());
    Ok(())
}

fn cells_and_probes(a: &CapacityArgs, base: &str, work: &Path) -> Result<Capacity, String> {
    let mut probes = Vec::new();
    if !a.no_probe {
        for &r in &a.rates {
            eprintln!("probe: {r} Hz for {} s", a.duration);
            probes.push(probe(r, a.duration, 80)?);
        }
    }
    let mut cells = Vec::new();
    for &r in &a.rates {
        for &w in &a.winches {
            eprintln!("cell: {w} winches at {r} Hz for {} s", a.duration);
            let cfg = work.join(format!("lab-{w}x{r}.toml"));
            std::fs::write(&cfg, cell_deployment(base, &a.config, w, r)?)
                .map_err(|e| format!("{}: {e}", cfg.display()))?;
            let log = work.join(format!("lab-{w}x{r}.wlog"));
            let o = up::execute(&up::UpArgs {
                config: cfg,
                lockstep: false,
                realtime: true,
                seed: None,
                duration: Some(a.duration),
                record: Some(log.clone()),
            })?;
            let _ = std::fs::remove_file(&log);
            cells.push(cell(&o, w, r, a.duration));
        }
    }
    Ok(Capacity {
        machine: machine(),
        date: date(),
        config: a.config.display().to_string(),
        cells,
        probes,
    })
}

/// The base deployment with `w` winches at `rate` Hz (the DAQ at a whole multiple).
fn cell_deployment(base: &str, path: &Path, w: usize, rate: f64) -> Result<String, String> {
    let mut doc: toml::Table = base.parse().map_err(|e: toml::de::Error| {
        format!("{}: {}", path.display(), e.to_string().replace('\n', " "))
    })?;
    let table = |doc: &mut toml::Table, name: &str| -> Result<toml::Table, String> {
        doc.get(name)
            .and_then(|t| t.as_table())
            .cloned()
            .ok_or_else(|| format!("{}: missing table [{name}]", path.display()))
    };
    let mut dep = table(&mut doc, "deployment")?;
    dep.insert("rate_hz".into(), rate.into());
    doc.insert("deployment".into(), dep.into());
    let mut world = table(&mut doc, "world")?;
    if world.get("preset").and_then(|p| p.as_str()) != Some("moored-platform") {
        return Err(format!(
            "{}: world.preset: the capacity table runs the lab (\"moored-platform\")",
            path.display()
        ));
    }
    world.insert("winches".into(), (w as i64).into());
    // the control period a whole number of DAQ samples, at least 1200 Hz
    let daq = (1200.0 / rate).ceil().max(2.0) * rate;
    world.insert("daq_rate_hz".into(), daq.into());
    doc.insert("world".into(), world.into());
    toml::to_string(&doc).map_err(|e| e.to_string())
}

fn cell(o: &up::Outcome, w: usize, r: f64, d: f64) -> Cell {
    let s = &o.summary;
    let cycles = s.cycles.max(1) as f64;
    let cores = runtime::affinity::allowed().map_or(1, |c| c.len().max(1)) as f64;
    Cell {
        winches: w,
        rate_hz: r,
        duration_s: d,
        cycles: s.cycles,
        late_cycles: s.missed,
        late_at: s
            .late_by_stage
            .iter()
            .map(|(st, n)| (format!("{} {}", st.process(), st.what()), *n))
            .collect(),
        release_us: s.lateness_us,
        cpu_us_per_cycle: o
            .cpu_by_service
            .iter()
            .map(|(name, t, n)| (name.clone(), t / *n as f64 / cycles * 1e6, *n))
            .collect(),
        cpu_share: o.cpu_s / o.wall_s.max(1e-9) / cores,
        max_force_error_n: s
            .winches
            .iter()
            .map(|w| w.max_abs_error_n)
            .fold(0.0, f64::max),
        dropped: s.dropped,
    }
}

/// One SCHED_FIFO thread at `priority` on each CPU this process may use, each
/// waking every period for `duration_s`: their wake-up latency, stalls and
/// overruns (a cyclictest, `-t -a`).
pub fn probe(rate_hz: f64, duration_s: f64, priority: i32) -> Result<Probe, String> {
    let period = (1e9 / rate_hz) as u64;
    let n = (duration_s * rate_hz).round() as u64;
    let cpus = runtime::affinity::allowed()?;
    let start = now_ns() + 10 * period;
    let threads: Vec<_> = cpus
        .iter()
        .map(|&cpu| {
            std::thread::spawn(move || -> Result<(usize, Vec<u32>), String> {
                // SAFETY: this thread's own affinity and policy, from plain values
                unsafe {
                    let mut set: libc::cpu_set_t = std::mem::zeroed();
                    libc::CPU_SET(cpu, &mut set);
                    if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0
                    {
                        return Err(format!(
                            "winch bench: the probe cannot run on CPU {cpu}: {}",
                            std::io::Error::last_os_error()
                        ));
                    }
                    let param = libc::sched_param {
                        sched_priority: priority,
                    };
                    if libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) != 0 {
                        let e = std::io::Error::last_os_error();
                        return Err(runtime::realtime::refusal(
                            "winch bench: the probe",
                            priority,
                            &e,
                        ));
                    }
                }
                runtime::realtime::no_timer_slack();
                let mut lat = Vec::with_capacity(n as usize);
                for k in 0..n {
                    let due = start + k * period;
                    sleep_until(due);
                    lat.push(now_ns().saturating_sub(due).min(u32::MAX as u64) as u32);
                }
                Ok((cpu, lat))
            })
        })
        .collect();
    let mut lat = Vec::new();
    let mut stalls_by_cpu = Vec::new();
    for t in threads {
        let (cpu, l) = t
            .join()
            .map_err(|_| "winch bench: the probe thread failed".to_string())??;
        stalls_by_cpu.push((
            cpu,
            l.iter().filter(|&&x| 2 * x as u64 > period).count() as u64,
        ));
        lat.extend(l);
    }
    let overruns = lat.iter().filter(|&&l| l as u64 >= period).count() as u64;
    let over_1ms = lat.iter().filter(|&&l| l >= 1_000_000).count() as u64;
    lat.sort_unstable();
    let q = |p: f64| {
        lat.get(((lat.len() as f64 - 1.0) * p).round() as usize)
            .map_or(0.0, |&l| l as f64 * 1e-3)
    };
    Ok(Probe {
        rate_hz,
        duration_s,
        wakeups: lat.len() as u64,
        latency_us: [
            q(0.5),
            q(0.99),
            lat.last().map_or(0.0, |&l| l as f64 * 1e-3),
        ],
        stalls: stalls_by_cpu.iter().map(|(_, n)| n).sum(),
        stalls_by_cpu,
        overruns,
        over_1ms,
    })
}

/// The table as text.
pub fn render(t: &Capacity) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "capacity of {} ({}), cells from {}",
        t.machine, t.date, t.config
    );
    let _ = writeln!(
        s,
        "winches   rate  cycles   late release p50/p99/max µs  CPU % max|f-fc|  dropped  CPU µs per cycle"
    );
    for c in &t.cells {
        let cpu: Vec<String> = c
            .cpu_us_per_cycle
            .iter()
            .map(|(n, us, k)| match k {
                1 => format!("{} {us:.0}", short(n)),
                _ => format!("{} {us:.0}×{k}", short(n)),
            })
            .collect();
        let _ = writeln!(
            s,
            "{:>7} {:>6.0} {:>7} {:>6} {:>22} {:>6.1} {:>9.3} {:>8}  {}",
            c.winches,
            c.rate_hz,
            c.cycles,
            c.late_cycles,
            format!(
                "{:.0}/{:.0}/{:.0}",
                c.release_us[0], c.release_us[1], c.release_us[2]
            ),
            100.0 * c.cpu_share,
            c.max_force_error_n,
            c.dropped,
            cpu.join(" ")
        );
        if !c.late_at.is_empty() {
            let at: Vec<String> = c
                .late_at
                .iter()
                .map(|(st, n)| format!("{st} {n}"))
                .collect();
            let _ = writeln!(s, "{:>16} late at: {}", "", at.join(", "));
        }
    }
    if !t.probes.is_empty() {
        let _ = writeln!(
            s,
            "machine floor (a SCHED_FIFO thread on each CPU, nothing else running):"
        );
        for p in &t.probes {
            let by_cpu: Vec<String> = p
                .stalls_by_cpu
                .iter()
                .map(|(c, n)| format!("CPU {c} {n}"))
                .collect();
            let _ = writeln!(
                s,
                "{:>14.0} Hz {:>7} wake-ups, latency p50/p99/max {:.0}/{:.0}/{:.0} µs, {} stalls over half a period ({}), {} periods overrun, {} over 1 ms",
                p.rate_hz,
                p.wakeups,
                p.latency_us[0],
                p.latency_us[1],
                p.latency_us[2],
                p.stalls,
                by_cpu.join(", "),
                p.overruns,
                p.over_1ms
            );
        }
    }
    s
}

/// A column name for a service.
fn short(name: &str) -> &str {
    match name {
        "fake-hardware" => "fh",
        "sensor-acq" => "acq",
        "outer-loop" => "outer",
        "estimator" => "est",
        "winch-controller" => "ctl",
        "servo-driver" => "drv",
        "logger" => "log",
        other => other,
    }
}

/// The machine, as /proc says.
fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = runtime::affinity::allowed().map_or(0, |c| c.len());
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease")
        .map(|k| k.trim().to_string())
        .unwrap_or_default();
    format!("{cores} × {cpu}, Linux {kernel}")
}

/// Today's date, UTC.
fn date() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs() as i64);
    civil(secs)
}

/// The UTC date of a Unix time (Howard Hinnant's days-to-civil).
fn civil(secs: i64) -> String {
    let z = secs.div_euclid(86_400) + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + (m <= 2) as i64;
    format!("{y:04}-{m:02}-{d:02}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cell_is_the_lab_at_its_size_and_rate() {
        let base = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../config/lab.toml"
        ))
        .unwrap();
        let text = cell_deployment(&base, Path::new("lab.toml"), 8, 1000.0).unwrap();
        let d = runtime::Deployment::parse(&text, "cell").unwrap();
        assert_eq!(d.winches(), 8);
        assert_eq!(d.deployment.rate_hz, 1000.0);
        assert_eq!(d.world.daq_rate_hz, 2000.0);
        let d = runtime::Deployment::parse(
            &cell_deployment(&base, Path::new("l"), 2, 500.0).unwrap(),
            "c",
        )
        .unwrap();
        assert_eq!(d.world.daq_rate_hz, 1500.0);
        let rig = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../config/single.toml"
        ))
        .unwrap();
        let e = cell_deployment(&rig, Path::new("single.toml"), 1, 200.0).unwrap_err();
        assert!(e.contains("world.preset"), "{e}");
    }

    #[test]
    fn the_probe_measures_its_wake_ups() {
        // short: a smoke test of the measurement, not the machine's floor
        let p = probe(1000.0, 0.2, 10).unwrap();
        let cpus = runtime::affinity::allowed().unwrap();
        // a thread on each CPU, 200 wake-ups each
        assert_eq!(p.wakeups, 200 * cpus.len() as u64);
        assert_eq!(
            p.stalls_by_cpu.iter().map(|(c, _)| *c).collect::<Vec<_>>(),
            cpus
        );
        assert_eq!(
            p.stalls,
            p.stalls_by_cpu.iter().map(|(_, n)| n).sum::<u64>()
        );
        assert!(p.latency_us[0] <= p.latency_us[1] && p.latency_us[1] <= p.latency_us[2]);
        assert!(p.overruns <= p.stalls && p.stalls <= p.wakeups);
    }

    #[test]
    fn dates_are_civil() {
        assert_eq!(civil(0), "1970-01-01");
        assert_eq!(civil(951_782_400), "2000-02-29");
        assert_eq!(civil(1_797_379_200 + 86_399), "2026-12-16");
    }
}
