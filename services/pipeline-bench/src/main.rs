//! pipeline-bench: end-to-end latency of the stack's 4-process pipeline, from a
//! sensor sample's publish in a sensor-acq role to the command's receipt in a
//! servo-driver role, through an estimator role (`control::Estimator::step`) and a
//! controller role (`control::Controller::step`), each a separate OS process;
//! first over iceoryx2 with WaitSets, then over Unix domain sockets, in the same run.
//!
//! Ping-pong: sensor-acq sends the next sample only when the servo-driver has acked
//! the previous command, so no queue hides latency. With `--paced-hz F` the same
//! pipelines run again with sensor-acq sleeping to the next period boundary.
//!
//! Usage: `pipeline-bench [--cycles N] [--warmup N] [--paced-hz F] [--paced-cycles N]`

mod roles;
mod wire;

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, ExitCode, Stdio};
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::time::{Duration, Instant};

const USAGE: &str =
    "usage: pipeline-bench [--cycles N] [--warmup N] [--paced-hz F] [--paced-cycles N]";

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match parse(&args) {
        Ok(Cli::Help) => {
            println!("{USAGE}");
            Ok(())
        }
        Ok(Cli::Bench(b)) => bench(&b),
        Ok(Cli::Role(r)) => roles::run(&r),
        Err(e) => Err(e),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("pipeline-bench: {e}");
            ExitCode::FAILURE
        }
    }
}

// ---------------------------------------------------------------------------------
// command line

/// The transport of one pipeline run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Transport {
    /// iceoryx2 publish-subscribe with event services, waited on with WaitSets.
    Iceoryx2,
    /// Unix domain stream sockets, fixed-size frames, blocking reads.
    Uds,
}

impl Transport {
    fn arg(self) -> &'static str {
        match self {
            Transport::Iceoryx2 => "iceoryx2",
            Transport::Uds => "uds",
        }
    }
    fn label(self) -> &'static str {
        match self {
            Transport::Iceoryx2 => "iceoryx2 + WaitSet",
            Transport::Uds => "unix domain sockets",
        }
    }
}

/// A role process of the pipeline.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// Publishes the sensor samples.
    SensorAcq,
    /// Runs `Estimator::step`.
    Estimator,
    /// Runs `Controller::step`.
    Controller,
    /// Receives the commands (the measurement's end).
    ServoDriver,
}

impl Role {
    const ALL: [Role; 4] = [
        Role::SensorAcq,
        Role::Estimator,
        Role::Controller,
        Role::ServoDriver,
    ];
    fn name(self) -> &'static str {
        match self {
            Role::SensorAcq => "sensor-acq",
            Role::Estimator => "estimator",
            Role::Controller => "controller",
            Role::ServoDriver => "servo-driver",
        }
    }
}

/// What the parent runs.
#[derive(Clone, Debug, PartialEq)]
struct BenchArgs {
    cycles: u64,
    warmup: u64,
    paced_hz: f64,
    paced_cycles: Option<u64>,
}

/// What a role process runs (the parent passes these; not for people).
#[derive(Clone, Debug, PartialEq)]
pub struct RoleArgs {
    /// Which role.
    pub role: Role,
    /// Over what.
    pub transport: Transport,
    /// Recorded cycles.
    pub cycles: u64,
    /// Cycles before them, not recorded.
    pub warmup: u64,
    /// Pacing of sensor-acq [Hz]; 0: ping-pong as fast as it goes.
    pub paced_hz: f64,
    /// The run's directory (socket files).
    pub dir: PathBuf,
}

#[derive(Debug, PartialEq)]
enum Cli {
    Help,
    Bench(BenchArgs),
    Role(RoleArgs),
}

fn parse(args: &[String]) -> Result<Cli, String> {
    let mut b = BenchArgs {
        cycles: 100_000,
        warmup: 2_000,
        paced_hz: 0.0,
        paced_cycles: None,
    };
    let (mut role, mut transport, mut dir) = (None, None, None);
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = || {
            it.next()
                .ok_or_else(|| format!("{a} needs a value ({USAGE})"))
        };
        match a.as_str() {
            "-h" | "--help" => return Ok(Cli::Help),
            "--cycles" => b.cycles = count(a, value()?, 1)?,
            "--warmup" => b.warmup = count(a, value()?, 0)?,
            "--paced-cycles" => b.paced_cycles = Some(count(a, value()?, 1)?),
            "--paced-hz" => {
                let v = value()?;
                b.paced_hz = match v.parse::<f64>() {
                    Ok(f) if f.is_finite() && f > 0.0 && f <= 100_000.0 => f,
                    _ => {
                        return Err(format!(
                            "--paced-hz `{v}` is not a rate in Hz (0 < F <= 100000)"
                        ))
                    }
                }
            }
            "--role" => {
                let v = value()?;
                role = Some(
                    Role::ALL
                        .into_iter()
                        .find(|r| r.name() == v)
                        .ok_or_else(|| format!("--role `{v}` is not a role"))?,
                );
            }
            "--transport" => {
                let v = value()?;
                transport = Some(match v.as_str() {
                    "iceoryx2" => Transport::Iceoryx2,
                    "uds" => Transport::Uds,
                    _ => return Err(format!("--transport `{v}` is not iceoryx2 or uds")),
                });
            }
            "--dir" => dir = Some(PathBuf::from(value()?)),
            other => return Err(format!("unknown argument `{other}` ({USAGE})")),
        }
    }
    match role {
        None => Ok(Cli::Bench(b)),
        Some(role) => Ok(Cli::Role(RoleArgs {
            role,
            transport: transport.ok_or("--role needs --transport")?,
            cycles: b.cycles,
            warmup: b.warmup,
            paced_hz: b.paced_hz,
            dir: dir.ok_or("--role needs --dir")?,
        })),
    }
}

fn count(flag: &str, v: &str, min: u64) -> Result<u64, String> {
    match v.parse::<u64>() {
        Ok(n) if n >= min && n <= 100_000_000 => Ok(n),
        _ => Err(format!("{flag} `{v}` is not a count ({min} to 100000000)")),
    }
}

// ---------------------------------------------------------------------------------
// clock and statistics

/// CLOCK_MONOTONIC now [ns] (one clock for every process of the machine).
pub fn mono_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: a valid timespec to write; CLOCK_MONOTONIC always exists on Linux
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleeps until CLOCK_MONOTONIC reaches `ns`.
pub fn sleep_until(ns: u64) {
    let ts = libc::timespec {
        tv_sec: (ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: a valid timespec; no remainder is asked for with TIMER_ABSTIME
        let r = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        if r != libc::EINTR {
            return;
        }
    }
}

/// p50, p99 and max of a sample of latencies [ns] (nearest rank).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stats {
    /// Sample size.
    pub n: u64,
    /// Median.
    pub p50: u64,
    /// 99th percentile.
    pub p99: u64,
    /// Largest.
    pub max: u64,
}

impl Stats {
    /// Of an ascending sample.
    pub fn of_sorted(v: &[u64]) -> Stats {
        let rank = |q: f64| {
            let i = (q * v.len() as f64).ceil() as usize;
            v.get(i.saturating_sub(1)).copied().unwrap_or(0)
        };
        Stats {
            n: v.len() as u64,
            p50: rank(0.50),
            p99: rank(0.99),
            max: v.last().copied().unwrap_or(0),
        }
    }
}

// ---------------------------------------------------------------------------------
// the parent

/// Set by SIGINT/SIGTERM/SIGHUP: the run is abandoned, cleanly.
static STOP: AtomicBool = AtomicBool::new(false);
/// The running role processes, for the signal handler to kill.
static PIDS: [AtomicI32; 4] = [const { AtomicI32::new(0) }; 4];

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
    for p in &PIDS {
        let pid = p.load(Ordering::SeqCst);
        if pid > 0 {
            // SAFETY: kill is async-signal-safe; the pid is a child not yet reaped
            unsafe { libc::kill(pid, libc::SIGKILL) };
        }
    }
}

/// On SIGINT, SIGTERM or SIGHUP the parent kills its roles, cleans up and fails (a
/// handler, unlike an ignored signal, is reset to the default in the roles on exec).
fn handle_signals() {
    for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
        // SAFETY: a zeroed sigaction with a handler that only touches atomics and
        // calls kill (async-signal-safe)
        unsafe {
            let mut sa: libc::sigaction = std::mem::zeroed();
            sa.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
            libc::sigemptyset(&mut sa.sa_mask);
            libc::sigaction(sig, &sa, std::ptr::null_mut());
        }
    }
}

fn check_stop() -> Result<(), String> {
    if STOP.load(Ordering::SeqCst) {
        Err("stopped by a signal".into())
    } else {
        Ok(())
    }
}

/// The run's own namespace: an iceoryx2 prefix and root path, and a directory for
/// the socket files, all named after the parent's pid.
struct Namespace {
    prefix: String,
    dir: PathBuf,
}

impl Namespace {
    fn new() -> Result<Namespace, String> {
        let pid = std::process::id();
        let prefix = format!("pbench_{pid}_");
        let dir = std::env::temp_dir().join(format!("pipeline-bench-{pid}"));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        // the parent's own cleanup calls (runtime::cleanup_dead_nodes and
        // remove_domain_leftovers) read the namespace from its environment; set it
        // while the process has one thread, before any child exists
        std::env::set_var(runtime::ENV_PREFIX, &prefix);
        std::env::set_var(runtime::ENV_ROOT, dir.join("iox2"));
        Ok(Namespace { prefix, dir })
    }

    /// What iceoryx2 left of the last run (every role has exited).
    fn clean_iceoryx2(&self) -> Result<(), String> {
        let dead = runtime::cleanup_dead_nodes()?;
        if dead > 0 {
            eprintln!("pipeline-bench: removed {dead} dead iceoryx2 node(s)");
        }
        runtime::remove_domain_leftovers()
    }
}

impl Drop for Namespace {
    fn drop(&mut self) {
        let _ = runtime::cleanup_dead_nodes();
        let _ = runtime::remove_domain_leftovers();
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// A running role process and its pipes.
struct RoleProc {
    role: Role,
    child: Child,
    stdin: Option<ChildStdin>,
    stdout: BufReader<ChildStdout>,
}

impl RoleProc {
    /// The role's next line to the parent.
    fn line(&mut self, what: &str) -> Result<String, String> {
        let mut l = String::new();
        match self.stdout.read_line(&mut l) {
            Ok(0) => Err(format!(
                "{} exited before it said {what} ({})",
                self.role.name(),
                self.child
                    .wait()
                    .map_or("status unknown".into(), |s| s.to_string())
            )),
            Ok(_) => Ok(l.trim().to_string()),
            Err(e) => Err(format!("cannot read from {}: {e}", self.role.name())),
        }
    }
}

/// The four roles of one run; killed if the run fails (drop without `finish`).
struct Pipeline {
    procs: Vec<RoleProc>,
}

impl Pipeline {
    fn spawn(
        t: Transport,
        cycles: u64,
        b: &BenchArgs,
        paced_hz: f64,
        dir: &Path,
    ) -> Result<Pipeline, String> {
        let exe = std::env::current_exe().map_err(|e| format!("cannot find myself: {e}"))?;
        let mut p = Pipeline { procs: Vec::new() };
        for role in Role::ALL {
            let mut child = Command::new(&exe)
                .args(["--role", role.name(), "--transport", t.arg()])
                .args(["--cycles", &cycles.to_string()])
                .args(["--warmup", &b.warmup.to_string()])
                .args(["--dir"])
                .arg(dir)
                .args(if paced_hz > 0.0 {
                    vec!["--paced-hz".to_string(), paced_hz.to_string()]
                } else {
                    vec![]
                })
                .stdin(Stdio::piped())
                .stdout(Stdio::piped())
                .stderr(Stdio::inherit())
                .spawn()
                .map_err(|e| format!("cannot start the {} role: {e}", role.name()))?;
            PIDS[p.procs.len()].store(child.id() as i32, Ordering::SeqCst);
            let stdin = child.stdin.take();
            let stdout = BufReader::new(child.stdout.take().ok_or("no stdout pipe")?);
            p.procs.push(RoleProc {
                role,
                child,
                stdin,
                stdout,
            });
        }
        Ok(p)
    }

    fn get(&mut self, role: Role) -> &mut RoleProc {
        let i = Role::ALL.iter().position(|&r| r == role).unwrap_or(0);
        &mut self.procs[i]
    }

    /// Waits for every role to be ready, starts sensor-acq, and reads the results.
    fn run(&mut self) -> Result<(Stats, u64), String> {
        for p in &mut self.procs {
            let l = p.line("ready")?;
            if l != "ready" {
                return Err(format!("{} said `{l}` instead of ready", p.role.name()));
            }
        }
        let acq = self.get(Role::SensorAcq);
        acq.stdin
            .as_mut()
            .ok_or("no stdin pipe")?
            .write_all(b"go\n")
            .and_then(|_| acq.stdin.as_mut().map_or(Ok(()), |s| s.flush()))
            .map_err(|e| format!("cannot start sensor-acq: {e}"))?;
        let done = acq.line("done")?;
        let missed = done
            .strip_prefix("done ")
            .and_then(|m| m.parse::<u64>().ok())
            .ok_or_else(|| format!("sensor-acq said `{done}`"))?;
        let res = self.get(Role::ServoDriver).line("result")?;
        let f: Vec<u64> = res
            .strip_prefix("result ")
            .map(|r| r.split(' ').filter_map(|x| x.parse().ok()).collect())
            .unwrap_or_default();
        let [n, p50, p99, max, finite] = f[..] else {
            return Err(format!("servo-driver said `{res}`"));
        };
        if finite == 0 {
            return Err("the controller sent no finite command".into());
        }
        Ok((Stats { n, p50, p99, max }, missed))
    }

    /// Ends the run: closes every stdin, and waits for the roles to exit.
    fn finish(mut self) -> Result<(), String> {
        for (p, pid) in self.procs.iter_mut().zip(&PIDS) {
            p.stdin = None;
            pid.store(0, Ordering::SeqCst);
        }
        let until = Instant::now() + Duration::from_secs(10);
        let mut failed = Vec::new();
        for p in &mut self.procs {
            loop {
                match p.child.try_wait() {
                    Ok(Some(s)) if s.success() => break,
                    Ok(Some(s)) => {
                        failed.push(format!("{} {s}", p.role.name()));
                        break;
                    }
                    Ok(None) if Instant::now() < until => {
                        std::thread::sleep(Duration::from_millis(5))
                    }
                    _ => {
                        let _ = p.child.kill();
                        let _ = p.child.wait();
                        failed.push(format!("{} did not exit", p.role.name()));
                        break;
                    }
                }
            }
        }
        self.procs.clear();
        if failed.is_empty() {
            Ok(())
        } else {
            Err(format!("roles failed at the end: {}", failed.join(", ")))
        }
    }
}

impl Drop for Pipeline {
    fn drop(&mut self) {
        for (p, pid) in self.procs.iter_mut().zip(&PIDS) {
            let _ = p.child.kill();
            pid.store(0, Ordering::SeqCst);
        }
        for p in &mut self.procs {
            let _ = p.child.wait();
        }
    }
}

/// One pipeline run over one transport.
fn one_run(
    ns: &Namespace,
    t: Transport,
    cycles: u64,
    b: &BenchArgs,
    paced_hz: f64,
) -> Result<(Stats, u64), String> {
    let dir = ns.dir.join(format!(
        "{}-{}",
        t.arg(),
        if paced_hz > 0.0 { "paced" } else { "pingpong" }
    ));
    std::fs::create_dir_all(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let result = Pipeline::spawn(t, cycles, b, paced_hz, &dir).and_then(|mut p| {
        let r = p.run();
        let end = p.finish();
        let r = r?;
        end.map(|_| r)
    });
    // every role has exited (or was killed) here
    let cleaned = match t {
        Transport::Iceoryx2 => ns.clean_iceoryx2(),
        Transport::Uds => Ok(()),
    };
    std::fs::remove_dir_all(&dir).map_err(|e| format!("cannot remove {}: {e}", dir.display()))?;
    check_stop()?;
    let r = result?;
    cleaned?;
    Ok(r)
}

fn us(ns: u64) -> f64 {
    ns as f64 / 1000.0
}

fn table(title: &str, iox: Stats, uds: Stats) -> String {
    let ratio = |a: u64, b: u64| {
        if b == 0 {
            f64::NAN
        } else {
            a as f64 / b as f64
        }
    };
    let mut s = format!("{title:<40}{:>8}{:>9}{:>9}\n", "p50 µs", "p99 µs", "max µs");
    for (t, st) in [(Transport::Iceoryx2, iox), (Transport::Uds, uds)] {
        s += &format!(
            "{:<40}{:>8.1}{:>9.1}{:>9.1}\n",
            t.label(),
            us(st.p50),
            us(st.p99),
            us(st.max)
        );
    }
    s += &format!(
        "{:<40}{:>8.2}{:>9.2}{:>9.2}\n",
        "ratio (uds / iceoryx2)",
        ratio(uds.p50, iox.p50),
        ratio(uds.p99, iox.p99),
        ratio(uds.max, iox.max)
    );
    s
}

fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|l| l.split(' ').next().map(str::to_string))
        .unwrap_or_else(|| "?".into())
}

fn bench(b: &BenchArgs) -> Result<(), String> {
    let ns = Namespace::new()?;
    handle_signals();
    let cpus = std::thread::available_parallelism().map_or(0, |n| n.get());
    println!(
        "pipeline-bench: sensor-acq -> estimator -> controller -> servo-driver, one process each; \
         ping-pong (next sample after the previous command's receipt); {} warm-up cycles; \
         {cpus} CPUs, load average {} at start; iceoryx2 namespace {}",
        b.warmup,
        loadavg(),
        ns.prefix
    );
    let started = Instant::now();
    let mut runs = vec![(0.0, b.cycles)];
    if b.paced_hz > 0.0 {
        runs.push((b.paced_hz, b.paced_cycles.unwrap_or(b.cycles)));
    }
    for (hz, cycles) in runs {
        let (iox, iox_missed) = one_run(&ns, Transport::Iceoryx2, cycles, b, hz)?;
        let (uds, uds_missed) = one_run(&ns, Transport::Uds, cycles, b, hz)?;
        let title = if hz > 0.0 {
            format!("paced {hz} Hz (4 processes, {cycles} cycles)")
        } else {
            format!("pipeline (4 processes, {cycles} cycles)")
        };
        let t = table(&title, iox, uds);
        print!("{t}");
        if hz > 0.0 {
            println!(
                "(periods sensor-acq missed, woken too late: iceoryx2 {iox_missed}, uds {uds_missed})"
            );
        }
        println!();
        let _ = std::io::stdout().flush();
    }
    println!(
        "{:.1} s wall, load average {} at the end; a shared, noisy machine: compare the two rows of one run, not runs",
        started.elapsed().as_secs_f64(),
        loadavg()
    );
    let prefix = ns.prefix.clone();
    drop(ns);
    let left = shm_leftovers(&prefix);
    if !left.is_empty() {
        return Err(format!("left in /dev/shm: {}", left.join(", ")));
    }
    Ok(())
}

/// Files in /dev/shm whose names start with `prefix`.
fn shm_leftovers(prefix: &str) -> Vec<String> {
    std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().to_string())
                .filter(|n| n.starts_with(prefix))
                .collect()
        })
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(s: &str) -> Vec<String> {
        s.split_whitespace().map(str::to_string).collect()
    }

    #[test]
    fn the_command_line_parses_and_rejects() {
        let Ok(Cli::Bench(b)) = parse(&args("--cycles 300 --paced-hz 1000")) else {
            panic!("bench args");
        };
        assert_eq!((b.cycles, b.paced_hz, b.warmup), (300, 1000.0, 2000));
        assert!(parse(&args("--cycles x")).is_err());
        assert!(parse(&args("--cycles 0")).is_err());
        assert!(parse(&args("--paced-hz -1")).is_err());
        assert!(parse(&args("--cycles")).is_err());
        assert!(parse(&args("--frobnicate")).is_err());
        assert!(parse(&args("--role estimator --dir /tmp")).is_err());
        assert!(matches!(
            parse(&args("--role servo-driver --transport uds --dir /tmp")),
            Ok(Cli::Role(RoleArgs {
                role: Role::ServoDriver,
                transport: Transport::Uds,
                ..
            }))
        ));
    }

    #[test]
    fn percentiles_are_nearest_rank() {
        let v: Vec<u64> = (1..=1000).collect();
        let s = Stats::of_sorted(&v);
        assert_eq!((s.n, s.p50, s.p99, s.max), (1000, 500, 990, 1000));
        assert_eq!(Stats::of_sorted(&[]), Stats::default());
    }
}
