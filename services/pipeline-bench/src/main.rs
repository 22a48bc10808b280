//! pipeline-bench: end-to-end latency of the stack's inter-process paths, each role a
//! separate OS process, over iceoryx2 and over Unix domain sockets in the same run.
//!
//! Cases (`--cases`):
//! - `pipeline`: a sensor sample's publish in a sensor-acq role to the command's
//!   receipt in a servo-driver role, through an estimator role
//!   (`control::Estimator::step`) and a controller role (`control::Controller::step`).
//! - `paced`: the same pipeline with sensor-acq sleeping to each period boundary of
//!   `--paced-hz`.
//! - `fanout`: one publisher, `--subs` subscriber processes (the stack's logger,
//!   estimator and controller on sensor-acq's sample), each reading every sample;
//!   the latency of a sample is the largest over the subscribers.
//! - `large`: one publisher, one subscriber, a block of each of `--sizes` bytes (the
//!   lab's largest per-cycle payload, a cycle's messages of 8 winches, a log batch).
//!
//! Every case is ping-pong: the next sample goes out only when the last one's every
//! receiver has acked it, so no queue hides latency. Variants (`--variants`, see
//! `iox`), all but `uds` with the data over iceoryx2 publish-subscribe (the stack's
//! `runtime::{Pub, Sub}`, or the bench's block ports for the fan-out and large
//! blocks), differing only in the wake-up:
//! - `stack`: the stack's own ports as the services use them, `runtime::Pub::send`
//!   (the sample, then the topic's futex bell) and `runtime::Inputs::arm` +
//!   `Armed::wait` (`futex_waitv` on the bell): what the stack costs;
//! - `iox-waitset`: an iceoryx2 event service beside the topic, its listener waited
//!   on with an iceoryx2 WaitSet (the stack's way before its bells);
//! - `iox-listener`: the same event, waited on with the listener's own blocking wait;
//! - `iox-poll`: the same event, poll(2) on the listener's socket and its
//!   non-blocking drain;
//! - `uds`: Unix domain stream sockets with blocking reads.
//!
//! The tables' ratios are uds ÷ stack (p50 and p99). With `--repeat N` each case runs
//! N rounds, the variants' order rotated each round, and the table shows the medians
//! of the rounds. Every iceoryx2 run has its own iceoryx2 prefix and root path, and
//! leaves nothing behind (its nodes, the node counter and the bell table in
//! /dev/shm, its directory in the temp dir), also when the bench is interrupted.
//!
//! Usage: see [`USAGE`] and `pipeline-bench --help`.

mod fan;
mod iox;
mod roles;
mod wire;

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, ExitCode, Stdio};
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::time::{Duration, Instant};

const USAGE: &str = "usage: pipeline-bench [--cycles N] [--warmup N] [--paced-hz F] \
[--paced-cycles N] [--cases LIST] [--variants LIST] [--subs N] [--sizes LIST] [--repeat N] \
[--cpus LIST] [--fifo PRIO] [--json FILE]";

const HELP: &str = "
  --cycles N        recorded cycles of each run (default 100000)
  --warmup N        cycles before them, not recorded (default 2000)
  --paced-hz F      also run the pipeline paced at F Hz (the `paced` case)
  --paced-cycles N  recorded cycles of the paced runs (default: --cycles)
  --cases LIST      of pipeline, paced, fanout, large (default: pipeline, fanout, large,
                    and paced with --paced-hz)
  --variants LIST   of stack (the stack's ports: futex bell, Inputs/Armed::wait),
                    iox-waitset (iceoryx2 event, WaitSet), iox-listener (event,
                    Listener::timed_wait), iox-poll (event, poll on the listener and
                    try_wait), uds (default: stack,iox-waitset,iox-listener,iox-poll,uds)
  --subs N          subscriber processes of the fanout case, 1 to 8 (default 3)
  --sizes LIST      block sizes of the large case in bytes, multiples of 8 from 16 to
                    16M, k and M suffixes (default: size_of EstimateMsg, 4k, 64k)
  --repeat N        rounds of each case, the variants' order rotated; tables show the
                    medians of the rounds (default 1)
  --cpus LIST       pin the role processes, in spawn order, round-robin to these CPUs
                    (e.g. 0 or 0,1 or 0-1; default: not pinned)
  --fifo PRIO       run every role process under SCHED_FIFO at PRIO (1 to 99)
  --json FILE       also write every number to FILE as JSON";

fn main() -> ExitCode {
    // iceoryx2's own log: errors only (as runtime::init_tracing; its warning that no
    // config file exists is expected, every run sets its namespace in code)
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match parse(&args) {
        Ok(Cli::Help) => {
            emit(&format!("{USAGE}{HELP}\n"));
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

/// The transport (and wake-up) of one run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Transport {
    /// The stack's ports: iceoryx2 publish-subscribe, woken by the topic's futex bell
    /// (`runtime::Pub::send`, `runtime::Inputs::arm` + `Armed::wait`).
    Stack,
    /// iceoryx2 publish-subscribe and an event service beside it, waited on with a
    /// WaitSet (the stack's way before its bells).
    IoxWaitSet,
    /// iceoryx2 publish-subscribe and an event service, waited on with the listener's
    /// own blocking wait.
    IoxListener,
    /// iceoryx2 publish-subscribe and an event service, waited on with poll(2) on the
    /// listener's socket and the listener's non-blocking drain.
    IoxPoll,
    /// Unix domain stream sockets, fixed-size frames, blocking reads.
    Uds,
}

impl Transport {
    /// Every variant, in the tables' order (the default of `--variants`).
    const ALL: [Transport; 5] = [
        Transport::Stack,
        Transport::IoxWaitSet,
        Transport::IoxListener,
        Transport::IoxPoll,
        Transport::Uds,
    ];
    fn arg(self) -> &'static str {
        match self {
            Transport::Stack => "stack",
            Transport::IoxWaitSet => "iox-waitset",
            Transport::IoxListener => "iox-listener",
            Transport::IoxPoll => "iox-poll",
            Transport::Uds => "uds",
        }
    }
    fn label(self) -> &'static str {
        match self {
            Transport::Stack => "iceoryx2 + bell (the stack)",
            Transport::IoxWaitSet => "iceoryx2 + event, WaitSet",
            Transport::IoxListener => "iceoryx2 + event, blocking listener",
            Transport::IoxPoll => "iceoryx2 + event, poll + drain",
            Transport::Uds => "unix domain sockets",
        }
    }
    /// The data over iceoryx2 (any wake-up).
    pub fn is_iceoryx2(self) -> bool {
        self != Transport::Uds
    }
    /// Woken through an iceoryx2 event service (the bench's, beside the data topic),
    /// not the stack's bell.
    pub fn has_event_service(self) -> bool {
        matches!(
            self,
            Transport::IoxWaitSet | Transport::IoxListener | Transport::IoxPoll
        )
    }
    fn from_arg(v: &str) -> Option<Transport> {
        match v {
            // `iceoryx2`: the name before the listener variant existed (the WaitSet)
            "iceoryx2" => Some(Transport::IoxWaitSet),
            _ => Transport::ALL.into_iter().find(|t| t.arg() == v),
        }
    }
    /// The variants' names, for messages.
    fn names() -> String {
        let n: Vec<&str> = Transport::ALL.iter().map(|t| t.arg()).collect();
        n.join(", ")
    }
}

/// A role process.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// Publishes the sensor samples.
    SensorAcq,
    /// Runs `Estimator::step`.
    Estimator,
    /// Runs `Controller::step`.
    Controller,
    /// Receives the commands (the pipeline's end).
    ServoDriver,
    /// Publishes the blocks of the fan-out and large-sample cases.
    FanSource,
    /// Receives them (`--index` says which).
    FanSink,
}

impl Role {
    /// The pipeline's roles, in spawn order.
    const PIPELINE: [Role; 4] = [
        Role::SensorAcq,
        Role::Estimator,
        Role::Controller,
        Role::ServoDriver,
    ];
    const ALL: [Role; 6] = [
        Role::SensorAcq,
        Role::Estimator,
        Role::Controller,
        Role::ServoDriver,
        Role::FanSource,
        Role::FanSink,
    ];
    fn name(self) -> &'static str {
        match self {
            Role::SensorAcq => "sensor-acq",
            Role::Estimator => "estimator",
            Role::Controller => "controller",
            Role::ServoDriver => "servo-driver",
            Role::FanSource => "fan-source",
            Role::FanSink => "fan-sink",
        }
    }
}

/// A case of the bench.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Case {
    Pipeline,
    Paced,
    Fanout,
    Large,
}

impl Case {
    const ALL: [Case; 4] = [Case::Pipeline, Case::Paced, Case::Fanout, Case::Large];
    fn name(self) -> &'static str {
        match self {
            Case::Pipeline => "pipeline",
            Case::Paced => "paced",
            Case::Fanout => "fanout",
            Case::Large => "large",
        }
    }
}

/// Most subscribers of the fan-out case.
const MAX_SUBS: usize = 8;
/// Most role processes of a run.
const MAX_PROCS: usize = 1 + MAX_SUBS;
/// Largest block.
const MAX_SIZE: usize = 16 << 20;

/// The sample of the fan-out case: what sensor-acq publishes to the logger, the
/// estimator and the controller (the bench's sample, a `msgs::Sensor` inside).
const FANOUT_SIZE: usize = std::mem::size_of::<wire::SampleMsg>();

/// What the parent runs.
#[derive(Clone, Debug, PartialEq)]
struct BenchArgs {
    cycles: u64,
    warmup: u64,
    paced_hz: f64,
    paced_cycles: Option<u64>,
    cases: Vec<Case>,
    variants: Vec<Transport>,
    subs: usize,
    sizes: Vec<usize>,
    repeat: u32,
    cpus: Vec<usize>,
    fifo: Option<i32>,
    json: Option<PathBuf>,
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
    /// Block size [bytes] (fan roles).
    pub size: usize,
    /// Sinks of the run (fan roles).
    pub subs: usize,
    /// Which sink (fan-sink).
    pub index: usize,
    /// Pinned to this CPU.
    pub cpu: Option<usize>,
    /// Under SCHED_FIFO at this priority.
    pub fifo: Option<i32>,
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
        cases: Vec::new(),
        variants: Transport::ALL.to_vec(),
        subs: 3,
        sizes: vec![std::mem::size_of::<msgs::EstimateMsg>(), 4096, 65536],
        repeat: 1,
        cpus: Vec::new(),
        fifo: None,
        json: None,
    };
    let (mut role, mut transport, mut dir) = (None, None, None);
    let (mut size, mut index, mut cpu, mut subs_given) = (None, None, None, false);
    let mut cases = None;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = || {
            it.next()
                .map(String::as_str)
                .ok_or_else(|| format!("{a} needs a value ({USAGE})"))
        };
        match a.as_str() {
            "-h" | "--help" => return Ok(Cli::Help),
            "--cycles" => b.cycles = count(a, value()?, 1, 100_000_000)?,
            "--warmup" => b.warmup = count(a, value()?, 0, 100_000_000)?,
            "--paced-cycles" => b.paced_cycles = Some(count(a, value()?, 1, 100_000_000)?),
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
            "--cases" => {
                let v = value()?;
                cases = Some(list(a, v, |x| {
                    Case::ALL
                        .into_iter()
                        .find(|c| c.name() == x)
                        .ok_or_else(|| {
                            format!("--cases: `{x}` is not one of pipeline, paced, fanout, large")
                        })
                })?);
            }
            "--variants" => {
                let v = value()?;
                b.variants = list(a, v, |x| {
                    match (x, Transport::from_arg(x)) {
                    (_, Some(t)) => Ok(t),
                    ("iox-futex", None) => Err(
                        "--variants: `iox-futex` is gone: the stack's bell (`stack`) is that wake-up"
                            .to_string(),
                    ),
                    _ => Err(format!(
                        "--variants: `{x}` is not one of {}",
                        Transport::names()
                    )),
                }
                })?;
            }
            "--subs" => {
                b.subs = count(a, value()?, 1, MAX_SUBS as u64)? as usize;
                subs_given = true;
            }
            "--sizes" => b.sizes = list(a, value()?, |x| block_size("--sizes", x))?,
            "--repeat" => b.repeat = count(a, value()?, 1, 100)? as u32,
            "--cpus" => b.cpus = cpu_list(value()?)?,
            "--fifo" => b.fifo = Some(count(a, value()?, 1, 99)? as i32),
            "--json" => b.json = Some(PathBuf::from(value()?)),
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
                transport = Some(Transport::from_arg(v).ok_or_else(|| {
                    format!("--transport `{v}` is not an iceoryx2 variant or uds")
                })?);
            }
            "--dir" => dir = Some(PathBuf::from(value()?)),
            "--size" => size = Some(block_size(a, value()?)?),
            "--index" => index = Some(count(a, value()?, 0, MAX_SUBS as u64 - 1)? as usize),
            "--cpu" => cpu = Some(count(a, value()?, 0, 1023)? as usize),
            other => {
                return Err(format!(
                    "unknown argument `{other}` (pipeline-bench --help lists the flags)"
                ))
            }
        }
    }
    let Some(role) = role else {
        if let Some(f) = [
            ("--transport", transport.is_some()),
            ("--dir", dir.is_some()),
            ("--size", size.is_some()),
            ("--index", index.is_some()),
            ("--cpu", cpu.is_some()),
        ]
        .iter()
        .find(|f| f.1)
        {
            return Err(format!("{} is for role processes only (see --help)", f.0));
        }
        b.cases = match cases {
            Some(c) => c,
            None => {
                let mut c = vec![Case::Pipeline];
                if b.paced_hz > 0.0 {
                    c.push(Case::Paced);
                }
                c.extend([Case::Fanout, Case::Large]);
                c
            }
        };
        if b.cases.contains(&Case::Paced) && b.paced_hz <= 0.0 {
            return Err("--cases paced needs --paced-hz F".into());
        }
        return Ok(Cli::Bench(b));
    };
    let fan = matches!(role, Role::FanSource | Role::FanSink);
    let size = match (fan, size) {
        (true, Some(s)) => s,
        (true, None) => return Err("a fan role needs --size".into()),
        (false, _) => 0,
    };
    let index = index.unwrap_or(0);
    if fan && (!subs_given || index >= b.subs) {
        return Err(format!(
            "a fan role needs --subs, and --index below it ({index} of {})",
            b.subs
        ));
    }
    Ok(Cli::Role(RoleArgs {
        role,
        transport: transport.ok_or("--role needs --transport")?,
        cycles: b.cycles,
        warmup: b.warmup,
        paced_hz: b.paced_hz,
        dir: dir.ok_or("--role needs --dir")?,
        size,
        subs: b.subs,
        index,
        cpu,
        fifo: b.fifo,
    }))
}

fn count(flag: &str, v: &str, min: u64, max: u64) -> Result<u64, String> {
    match v.parse::<u64>() {
        Ok(n) if n >= min && n <= max => Ok(n),
        _ => Err(format!("{flag} `{v}` is not a count ({min} to {max})")),
    }
}

/// A comma-separated list, each item by `item`, without repeats, not empty.
fn list<T: PartialEq>(
    flag: &str,
    v: &str,
    item: impl Fn(&str) -> Result<T, String>,
) -> Result<Vec<T>, String> {
    let mut out = Vec::new();
    for x in v.split(',').map(str::trim) {
        if x.is_empty() {
            return Err(format!("{flag} `{v}` has an empty item"));
        }
        let t = item(x)?;
        if !out.contains(&t) {
            out.push(t);
        }
    }
    Ok(out)
}

/// A block size: bytes, with an optional k (KiB) or M (MiB) suffix, a multiple of 8
/// from 16 (the block's header) to 16 MiB.
fn block_size(flag: &str, v: &str) -> Result<usize, String> {
    let (num, mul) = match v.as_bytes().last() {
        Some(b'k' | b'K') => (&v[..v.len() - 1], 1024),
        Some(b'm' | b'M') => (&v[..v.len() - 1], 1 << 20),
        _ => (v, 1),
    };
    match num.parse::<usize>().ok().and_then(|n| n.checked_mul(mul)) {
        Some(n) if (16..=MAX_SIZE).contains(&n) && n % 8 == 0 => Ok(n),
        _ => Err(format!(
            "{flag}: `{v}` is not a size in bytes (a multiple of 8 from 16 to 16M; k, M suffixes)"
        )),
    }
}

/// CPUs: `0`, `0,1`, `0-3`, `0-1,3`.
fn cpu_list(v: &str) -> Result<Vec<usize>, String> {
    let bad = || format!("--cpus `{v}` is not a list of CPU numbers (e.g. 0 or 0,1 or 0-3)");
    let mut out = Vec::new();
    for x in v.split(',').map(str::trim) {
        let (a, b) = match x.split_once('-') {
            Some((a, b)) => (a, b),
            None => (x, x),
        };
        let (a, b) = (
            a.parse::<usize>().map_err(|_| bad())?,
            b.parse::<usize>().map_err(|_| bad())?,
        );
        if a > b || b > 1023 {
            return Err(bad());
        }
        out.extend(a..=b);
    }
    Ok(out)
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

/// The largest of each cycle's latencies over the receivers (`lat[r][k]`: receiver
/// r's latency of recorded cycle k); as long as the shortest receiver's list.
pub fn max_per_sample(lat: &[Vec<u64>]) -> Vec<u64> {
    let n = lat.iter().map(Vec::len).min().unwrap_or(0);
    (0..n)
        .map(|k| lat.iter().map(|l| l[k]).max().unwrap_or(0))
        .collect()
}

/// The median of values (nearest rank: the lower middle of an even count).
fn median(mut v: Vec<u64>) -> u64 {
    v.sort_unstable();
    v.get(v.len().saturating_sub(1) / 2).copied().unwrap_or(0)
}

/// Each statistic's median over rounds.
fn median_of(rounds: &[Stats]) -> Stats {
    let m = |f: fn(&Stats) -> u64| median(rounds.iter().map(f).collect());
    Stats {
        n: m(|s| s.n),
        p50: m(|s| s.p50),
        p99: m(|s| s.p99),
        max: m(|s| s.max),
    }
}

/// `result FINITE N P50 P99 MAX [N P50 P99 MAX]...` of a role: FINITE and the groups.
fn parse_result(line: &str) -> Option<(u64, Vec<Stats>)> {
    let f: Vec<u64> = line
        .strip_prefix("result ")?
        .split(' ')
        .map(|x| x.parse().ok())
        .collect::<Option<_>>()?;
    let (finite, rest) = f.split_first()?;
    if rest.is_empty() || rest.len() % 4 != 0 {
        return None;
    }
    let groups = rest
        .chunks(4)
        .map(|c| Stats {
            n: c[0],
            p50: c[1],
            p99: c[2],
            max: c[3],
        })
        .collect();
    Some((*finite, groups))
}

// ---------------------------------------------------------------------------------
// scheduling of the role processes

mod sched {
    /// The CPUs this process may run on.
    pub fn allowed() -> Result<Vec<usize>, String> {
        // SAFETY: a zeroed cpu_set_t is an empty set; sched_getaffinity writes at most
        // its size
        unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
                return Err(format!(
                    "cannot read the CPU affinity: {}",
                    std::io::Error::last_os_error()
                ));
            }
            Ok((0..libc::CPU_SETSIZE as usize)
                .filter(|&c| libc::CPU_ISSET(c, &set))
                .collect())
        }
    }

    fn set_fifo(prio: i32) -> Result<(), String> {
        let p = libc::sched_param {
            sched_priority: prio,
        };
        // SAFETY: a valid sched_param for this process
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &p) } != 0 {
            return Err(format!(
                "cannot run under SCHED_FIFO at priority {prio}: {} (needs root or CAP_SYS_NICE and an RLIMIT_RTPRIO of at least {prio})",
                std::io::Error::last_os_error()
            ));
        }
        Ok(())
    }

    /// Whether this process may use SCHED_FIFO at `prio` (tried, then undone).
    pub fn check_fifo(prio: i32) -> Result<(), String> {
        set_fifo(prio)?;
        let p = libc::sched_param { sched_priority: 0 };
        // SAFETY: a valid sched_param for this process
        unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &p) };
        Ok(())
    }

    /// Pins this process to `cpu` and puts it under SCHED_FIFO at `fifo`.
    pub fn apply(cpu: Option<usize>, fifo: Option<i32>) -> Result<(), String> {
        if let Some(c) = cpu {
            // SAFETY: a zeroed cpu_set_t with one CPU below CPU_SETSIZE set
            let r = unsafe {
                let mut set: libc::cpu_set_t = std::mem::zeroed();
                libc::CPU_SET(c, &mut set);
                libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
            };
            if r != 0 {
                return Err(format!(
                    "cannot pin to CPU {c}: {}",
                    std::io::Error::last_os_error()
                ));
            }
        }
        if let Some(p) = fifo {
            set_fifo(p)?;
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------
// the parent

/// Set by SIGINT/SIGTERM/SIGHUP: the run is abandoned, cleanly.
static STOP: AtomicBool = AtomicBool::new(false);
/// The running role processes, for the signal handler to kill.
static PIDS: [AtomicI32; MAX_PROCS] = [const { AtomicI32::new(0) }; MAX_PROCS];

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

/// The bench's namespace: a directory for the runs (socket files, iceoryx2 root
/// paths), and for each iceoryx2 run its own iceoryx2 prefix and root path, all
/// named after the parent's pid.
struct Namespace {
    /// The prefix of every run's iceoryx2 prefix.
    prefix: String,
    dir: PathBuf,
    runs: u32,
    /// An iceoryx2 run is under way (its namespace not yet cleaned).
    iox_active: bool,
}

impl Namespace {
    fn new() -> Result<Namespace, String> {
        let pid = std::process::id();
        let dir = std::env::temp_dir().join(format!("pipeline-bench-{pid}"));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        Ok(Namespace {
            prefix: format!("pbench_{pid}_"),
            dir,
            runs: 0,
            iox_active: false,
        })
    }

    /// The next run's directory; for an iceoryx2 run, its own namespace: the roles
    /// inherit it from the environment, and the parent's cleanup calls
    /// (runtime::cleanup_dead_nodes, remove_domain_leftovers) read it from there too,
    /// the bell table's path (`runtime::bell::table_path`) among it. The parent never
    /// opens a bell itself: a process maps one table, the first it used, for its
    /// life, and `remove_domain_leftovers` would then remove that one every run.
    fn begin(&mut self, t: Transport) -> Result<PathBuf, String> {
        self.runs += 1;
        let dir = self.dir.join(format!("run-{}-{}", self.runs, t.arg()));
        std::fs::create_dir_all(&dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        if t.is_iceoryx2() {
            // the parent never starts a thread: setting its environment is sound
            std::env::set_var(
                runtime::ENV_PREFIX,
                format!("{}{}_", self.prefix, self.runs),
            );
            std::env::set_var(runtime::ENV_ROOT, dir.join("iox2"));
            self.iox_active = true;
        }
        Ok(dir)
    }

    /// What iceoryx2 left of the run (every role has exited).
    fn clean_iceoryx2(&mut self) -> Result<(), String> {
        self.iox_active = false;
        let dead = runtime::cleanup_dead_nodes()?;
        if dead > 0 {
            eprintln!("pipeline-bench: removed {dead} dead iceoryx2 node(s)");
        }
        runtime::remove_domain_leftovers()
    }
}

impl Drop for Namespace {
    fn drop(&mut self) {
        // what an interrupted iceoryx2 run left (the others were cleaned after it)
        if self.iox_active {
            let _ = runtime::cleanup_dead_nodes();
            let _ = runtime::remove_domain_leftovers();
        }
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

    fn say(&mut self, line: &str) -> Result<(), String> {
        let r = match self.stdin.as_mut() {
            Some(s) => s.write_all(line.as_bytes()).and_then(|_| s.flush()),
            None => Ok(()),
        };
        r.map_err(|e| format!("cannot talk to {}: {e}", self.role.name()))
    }
}

/// One run: a case over a transport.
#[derive(Clone, Debug, PartialEq)]
struct RunSpec {
    case: Case,
    transport: Transport,
    cycles: u64,
    paced_hz: f64,
    /// Block size (fan-out and large cases).
    size: usize,
    /// Receivers of the block.
    subs: usize,
}

impl RunSpec {
    /// The role processes in spawn order: the first starts on `go`.
    fn procs(&self) -> Vec<(Role, usize)> {
        match self.case {
            Case::Pipeline | Case::Paced => Role::PIPELINE.iter().map(|&r| (r, 0)).collect(),
            Case::Fanout | Case::Large => std::iter::once((Role::FanSource, 0))
                .chain((0..self.subs).map(|i| (Role::FanSink, i)))
                .collect(),
        }
    }
}

/// What one run measured.
#[derive(Clone, Debug, Default, PartialEq)]
struct RunResult {
    /// Per cycle (fan-out: the largest over the receivers).
    stats: Stats,
    /// Of each receiver (fan-out and large).
    per_sub: Vec<Stats>,
    /// Periods sensor-acq missed (paced).
    missed: u64,
    /// Cycles whose sample iceoryx2 lost for a subscriber, published again and
    /// left out of the statistics (fan-out and large).
    lost: u64,
    /// Waits that timed out and then found their input: lost wake-ups.
    stalls: u64,
}

/// The role processes of one run; killed if the run fails (drop without `finish`).
struct Procs {
    procs: Vec<RoleProc>,
}

impl Procs {
    fn spawn(spec: &RunSpec, b: &BenchArgs, dir: &Path) -> Result<Procs, String> {
        let exe = std::env::current_exe().map_err(|e| format!("cannot find myself: {e}"))?;
        let mut p = Procs { procs: Vec::new() };
        for (i, (role, index)) in spec.procs().into_iter().enumerate() {
            let mut cmd = Command::new(&exe);
            cmd.args(["--role", role.name(), "--transport", spec.transport.arg()])
                .args(["--cycles", &spec.cycles.to_string()])
                .args(["--warmup", &b.warmup.to_string()])
                .arg("--dir")
                .arg(dir);
            if spec.paced_hz > 0.0 {
                cmd.args(["--paced-hz", &spec.paced_hz.to_string()]);
            }
            if matches!(role, Role::FanSource | Role::FanSink) {
                cmd.args(["--size", &spec.size.to_string()])
                    .args(["--subs", &spec.subs.to_string()])
                    .args(["--index", &index.to_string()]);
            }
            if !b.cpus.is_empty() {
                cmd.args(["--cpu", &b.cpus[i % b.cpus.len()].to_string()]);
            }
            if let Some(f) = b.fifo {
                cmd.args(["--fifo", &f.to_string()]);
            }
            let mut child = cmd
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

    /// Waits for every role to be ready, starts the first, and reads the results.
    fn run(&mut self, spec: &RunSpec) -> Result<RunResult, String> {
        for p in &mut self.procs {
            let l = p.line("ready")?;
            if l != "ready" {
                return Err(format!("{} said `{l}` instead of ready", p.role.name()));
            }
        }
        self.procs[0].say("go\n")?;
        let mut r = self.results(spec)?;
        for p in &mut self.procs {
            let l = p.line("stalls")?;
            r.stalls += l
                .strip_prefix("stalls ")
                .and_then(|n| n.parse::<u64>().ok())
                .ok_or_else(|| format!("{} said `{l}`", p.role.name()))?;
        }
        Ok(r)
    }

    fn results(&mut self, spec: &RunSpec) -> Result<RunResult, String> {
        match spec.case {
            Case::Pipeline | Case::Paced => {
                let done = self.procs[0].line("done")?;
                let missed = done
                    .strip_prefix("done ")
                    .and_then(|m| m.parse::<u64>().ok())
                    .ok_or_else(|| format!("sensor-acq said `{done}`"))?;
                let res = self.procs[3].line("result")?;
                let Some((finite, groups)) = parse_result(&res) else {
                    return Err(format!("servo-driver said `{res}`"));
                };
                if finite == 0 {
                    return Err("the controller sent no finite command".into());
                }
                Ok(RunResult {
                    stats: groups[0],
                    per_sub: Vec::new(),
                    missed,
                    lost: 0,
                    stalls: 0,
                })
            }
            Case::Fanout | Case::Large => {
                let res = self.procs[0].line("result")?;
                match parse_result(&res) {
                    Some((lost, g)) if g.len() == 1 + spec.subs => Ok(RunResult {
                        stats: g[0],
                        per_sub: g[1..].to_vec(),
                        missed: 0,
                        lost,
                        stalls: 0,
                    }),
                    _ => Err(format!("fan-source said `{res}`")),
                }
            }
        }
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

impl Drop for Procs {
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

/// One run, in its own directory (and iceoryx2 namespace), cleaned up after it.
fn one_run(ns: &mut Namespace, b: &BenchArgs, spec: &RunSpec) -> Result<RunResult, String> {
    let dir = ns.begin(spec.transport)?;
    let result = Procs::spawn(spec, b, &dir).and_then(|mut p| {
        let r = p.run(spec);
        let end = p.finish();
        let r = r?;
        end.map(|_| r)
    });
    // every role has exited (or was killed) here
    let cleaned = if spec.transport.is_iceoryx2() {
        ns.clean_iceoryx2()
    } else {
        Ok(())
    };
    std::fs::remove_dir_all(&dir).map_err(|e| format!("cannot remove {}: {e}", dir.display()))?;
    check_stop()?;
    let r = result?;
    cleaned?;
    Ok(r)
}

// ---------------------------------------------------------------------------------
// what the parent prints

fn us(ns: u64) -> f64 {
    ns as f64 / 1000.0
}

fn ratio(a: u64, b: u64) -> f64 {
    if b == 0 {
        f64::NAN
    } else {
        a as f64 / b as f64
    }
}

/// One case's runs: its spec (transport aside) and, per variant, each round's result.
struct CaseResult {
    spec: RunSpec,
    title: String,
    /// (variant, the rounds in order).
    variants: Vec<(Transport, Vec<RunResult>)>,
    /// The variants' order in each round.
    orders: Vec<Vec<Transport>>,
}

impl CaseResult {
    fn median(&self, t: Transport) -> Option<(Stats, Vec<Stats>)> {
        let (_, rounds) = self.variants.iter().find(|v| v.0 == t)?;
        let stats = median_of(&rounds.iter().map(|r| r.stats).collect::<Vec<_>>());
        let subs = rounds.first().map_or(0, |r| r.per_sub.len());
        let per_sub = (0..subs)
            .map(|i| median_of(&rounds.iter().map(|r| r.per_sub[i]).collect::<Vec<_>>()))
            .collect();
        Some((stats, per_sub))
    }

    /// uds ÷ stack, p50 and p99 (medians of the rounds): how many times the stack's
    /// ports beat Unix domain sockets; none without either variant.
    fn ratios(&self) -> Vec<(Transport, f64, f64)> {
        let (Some((uds, _)), Some((stack, _))) =
            (self.median(Transport::Uds), self.median(Transport::Stack))
        else {
            return Vec::new();
        };
        vec![(
            Transport::Stack,
            ratio(uds.p50, stack.p50),
            ratio(uds.p99, stack.p99),
        )]
    }

    fn table(&self) -> String {
        let rounds = self.orders.len();
        let mut s = format!("{}\n", self.title);
        s += &format!(
            "{:<40}{:>9}{:>9}{:>9}\n",
            if rounds > 1 {
                format!("  (medians of {rounds} rounds)")
            } else {
                String::new()
            },
            "p50 µs",
            "p99 µs",
            "max µs"
        );
        for (t, _) in &self.variants {
            if let Some((st, _)) = self.median(*t) {
                s += &format!(
                    "{:<40}{:>9.1}{:>9.1}{:>9.1}\n",
                    t.label(),
                    us(st.p50),
                    us(st.p99),
                    us(st.max)
                );
            }
        }
        for (t, p50, p99) in self.ratios() {
            s += &format!(
                "{:<40}{:>9.2}{:>9.2}\n",
                format!("ratio uds / {}", t.arg()),
                p50,
                p99
            );
        }
        if self.spec.subs > 1 {
            s += "  each subscriber, p50/p99 µs:";
            for (t, _) in &self.variants {
                if let Some((_, per)) = self.median(*t) {
                    let each: Vec<String> = per
                        .iter()
                        .map(|p| format!("{:.1}/{:.1}", us(p.p50), us(p.p99)))
                        .collect();
                    s += &format!(" {} {};", t.arg(), each.join(" "));
                }
            }
            s.pop();
            s += "\n";
        }
        if self.spec.case == Case::Paced {
            let missed: Vec<String> = self
                .variants
                .iter()
                .map(|(t, r)| format!("{} {}", t.arg(), r.iter().map(|x| x.missed).sum::<u64>()))
                .collect();
            s += &format!(
                "  periods sensor-acq missed (woken too late), all rounds: {}\n",
                missed.join(", ")
            );
        }
        let lost: Vec<String> = self
            .variants
            .iter()
            .filter_map(|(t, r)| {
                let n: u64 = r.iter().map(|x| x.lost).sum();
                (n > 0).then(|| format!("{} {n}", t.arg()))
            })
            .collect();
        if !lost.is_empty() {
            s += &format!(
                "  cycles whose sample iceoryx2 lost for a subscriber (published again, left out), all rounds: {}\n",
                lost.join(", ")
            );
        }
        let stalls: Vec<String> = self
            .variants
            .iter()
            .filter_map(|(t, r)| {
                let n: u64 = r.iter().map(|x| x.stalls).sum();
                (n > 0).then(|| format!("{} {n}", t.arg()))
            })
            .collect();
        if !stalls.is_empty() {
            s += &format!(
                "  lost wake-ups (input found after a {} ms timeout), all rounds: {}\n",
                iox::SLICE.as_millis(),
                stalls.join(", ")
            );
        }
        if rounds > 1 {
            for (i, order) in self.orders.iter().enumerate() {
                let each: Vec<String> = order
                    .iter()
                    .filter_map(|t| {
                        let (_, r) = self.variants.iter().find(|v| v.0 == *t)?;
                        let st = r.get(i)?.stats;
                        Some(format!("{} {:.1}/{:.1}", t.arg(), us(st.p50), us(st.p99)))
                    })
                    .collect();
                s += &format!("  round {} p50/p99 µs: {}\n", i + 1, each.join(", "));
            }
        }
        s
    }

    fn json(&self) -> String {
        let st = |s: &Stats| {
            format!(
                "\"n\": {}, \"p50_us\": {:.3}, \"p99_us\": {:.3}, \"max_us\": {:.3}",
                s.n,
                us(s.p50),
                us(s.p99),
                us(s.max)
            )
        };
        let mut variants = Vec::new();
        for (t, rounds) in &self.variants {
            let Some((m, per)) = self.median(*t) else {
                continue;
            };
            let rs: Vec<String> = rounds
                .iter()
                .map(|r| {
                    format!(
                        "{{{}, \"missed\": {}, \"lost\": {}, \"stalls\": {}}}",
                        st(&r.stats),
                        r.missed,
                        r.lost,
                        r.stalls
                    )
                })
                .collect();
            let ps: Vec<String> = per.iter().map(|p| format!("{{{}}}", st(p))).collect();
            variants.push(format!(
                "{{\"variant\": \"{}\", \"label\": \"{}\", {}, \"per_subscriber\": [{}], \"rounds\": [{}]}}",
                t.arg(),
                t.label(),
                st(&m),
                ps.join(", "),
                rs.join(", ")
            ));
        }
        let ratios: Vec<String> = self
            .ratios()
            .iter()
            .map(|(t, p50, p99)| {
                format!(
                    "{{\"uds_over\": \"{}\", \"p50\": {}, \"p99\": {}}}",
                    t.arg(),
                    json_num(*p50),
                    json_num(*p99)
                )
            })
            .collect();
        let orders: Vec<String> = self
            .orders
            .iter()
            .map(|o| {
                let names: Vec<String> = o.iter().map(|t| format!("\"{}\"", t.arg())).collect();
                format!("[{}]", names.join(", "))
            })
            .collect();
        format!(
            "{{\"case\": \"{}\", \"title\": \"{}\", \"cycles\": {}, \"paced_hz\": {}, \"size_bytes\": {}, \"subscribers\": {}, \"round_orders\": [{}], \"variants\": [{}], \"ratios\": [{}]}}",
            self.spec.case.name(),
            json_escape(&self.title),
            self.spec.cycles,
            json_num(self.spec.paced_hz),
            self.spec.size,
            self.spec.subs,
            orders.join(", "),
            variants.join(", "),
            ratios.join(", ")
        )
    }
}

fn json_num(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.4}")
    } else {
        "null".into()
    }
}

fn json_escape(s: &str) -> String {
    let mut o = String::new();
    for c in s.chars() {
        match c {
            '"' => o += "\\\"",
            '\\' => o += "\\\\",
            c if (c as u32) < 0x20 => o += &format!("\\u{:04x}", c as u32),
            c => o.push(c),
        }
    }
    o
}

/// Writes to stdout; a closed stdout (`| head`) is not an error of the bench.
fn emit(s: &str) {
    let mut o = std::io::stdout().lock();
    let _ = o.write_all(s.as_bytes()).and_then(|_| o.flush());
}

fn emit_line(s: String) {
    emit(&(s + "\n"));
}

fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|l| l.split(' ').next().map(str::to_string))
        .unwrap_or_else(|| "?".into())
}

/// The runs of the bench: each case (its sizes) with its cycles and title.
fn plan(b: &BenchArgs) -> Vec<(RunSpec, String)> {
    let spec = |case, cycles, paced_hz, size, subs| RunSpec {
        case,
        transport: Transport::Uds,
        cycles,
        paced_hz,
        size,
        subs,
    };
    let mut out = Vec::new();
    for &case in &b.cases {
        match case {
            Case::Pipeline => out.push((
                spec(case, b.cycles, 0.0, 0, 1),
                format!(
                    "pipeline: sensor-acq -> estimator -> controller -> servo-driver, 4 processes, ping-pong, {} cycles",
                    b.cycles
                ),
            )),
            Case::Paced => {
                let n = b.paced_cycles.unwrap_or(b.cycles);
                out.push((
                    spec(case, n, b.paced_hz, 0, 1),
                    format!("paced: the pipeline at {} Hz, {n} cycles", b.paced_hz),
                ))
            }
            Case::Fanout => out.push((
                spec(case, b.cycles, 0.0, FANOUT_SIZE, b.subs),
                format!(
                    "fanout: 1 publisher -> {} subscriber processes, {FANOUT_SIZE} B sample, ping-pong, {} cycles; latency: the last subscriber's",
                    b.subs, b.cycles
                ),
            )),
            Case::Large => {
                for &size in &b.sizes {
                    out.push((
                        spec(case, b.cycles, 0.0, size, 1),
                        format!(
                            "large: 1 publisher -> 1 subscriber, {} sample, ping-pong, {} cycles",
                            size_label(size),
                            b.cycles
                        ),
                    ))
                }
            }
        }
    }
    out
}

fn size_label(n: usize) -> String {
    if n >= 1 << 20 && n.is_multiple_of(1 << 20) {
        format!("{} MiB", n >> 20)
    } else if n >= 1024 && n.is_multiple_of(1024) {
        format!("{} KiB", n >> 10)
    } else {
        format!("{n} B")
    }
}

/// The variants' order in round `r`: rotated by `r`, so that each goes first in turn.
fn round_order(variants: &[Transport], r: usize) -> Vec<Transport> {
    let mut v = variants.to_vec();
    if !v.is_empty() {
        let n = r % v.len();
        v.rotate_left(n);
    }
    v
}

fn bench(b: &BenchArgs) -> Result<(), String> {
    let cpus_allowed = sched::allowed()?;
    if let Some(c) = b.cpus.iter().find(|c| !cpus_allowed.contains(c)) {
        return Err(format!(
            "--cpus: CPU {c} is not one this process may use ({cpus_allowed:?})"
        ));
    }
    if let Some(p) = b.fifo {
        sched::check_fifo(p).map_err(|e| format!("--fifo: {e}"))?;
    }
    let mut ns = Namespace::new()?;
    handle_signals();
    let load_start = loadavg();
    emit_line(format!(
        "pipeline-bench: each role a process; ping-pong (the next sample after the last one's acks); {} warm-up cycles; {} CPUs, load average {load_start} at start; roles {}{}; iceoryx2 namespaces {}<run>_",
        b.warmup,
        cpus_allowed.len(),
        if b.cpus.is_empty() {
            "not pinned".to_string()
        } else {
            format!("pinned round-robin to CPUs {:?}", b.cpus)
        },
        b.fifo
            .map_or(String::new(), |p| format!(", under SCHED_FIFO {p}")),
        ns.prefix
    ));
    emit("\n");
    let started = Instant::now();
    let mut done: Vec<CaseResult> = Vec::new();
    for (spec, title) in plan(b) {
        let mut c = CaseResult {
            spec: spec.clone(),
            title,
            variants: b.variants.iter().map(|&t| (t, Vec::new())).collect(),
            orders: Vec::new(),
        };
        for r in 0..b.repeat as usize {
            let order = round_order(&b.variants, r);
            for &t in &order {
                let s = RunSpec {
                    transport: t,
                    ..spec.clone()
                };
                let res = one_run(&mut ns, b, &s)
                    .map_err(|e| format!("{} over {}: {e}", spec.case.name(), t.arg()))?;
                if let Some(v) = c.variants.iter_mut().find(|v| v.0 == t) {
                    v.1.push(res);
                }
            }
            c.orders.push(order);
        }
        emit(&format!("{}\n", c.table()));
        done.push(c);
    }
    let wall = started.elapsed().as_secs_f64();
    let load_end = loadavg();
    emit_line(format!(
        "{wall:.1} s wall, load average {load_end} at the end; a shared, noisy machine: compare the rows of one table, not runs"
    ));
    if let Some(path) = &b.json {
        let cases: Vec<String> = done.iter().map(CaseResult::json).collect();
        let cpus: Vec<String> = b.cpus.iter().map(|c| c.to_string()).collect();
        let j = format!(
            "{{\n\"bench\": \"pipeline-bench\", \"cpus_allowed\": {}, \"load_start\": \"{load_start}\", \"load_end\": \"{load_end}\", \"wall_s\": {wall:.1},\n\"settings\": {{\"warmup\": {}, \"repeat\": {}, \"pinned_cpus\": [{}], \"fifo\": {}}},\n\"cases\": [\n{}\n]\n}}\n",
            cpus_allowed.len(),
            b.warmup,
            b.repeat,
            cpus.join(", "),
            b.fifo.map_or("null".into(), |p| p.to_string()),
            cases.join(",\n")
        );
        std::fs::write(path, j).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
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

    fn bench_args(s: &str) -> BenchArgs {
        match parse(&args(s)) {
            Ok(Cli::Bench(b)) => b,
            other => panic!("`{s}`: {other:?}"),
        }
    }

    #[test]
    fn the_command_line_parses_and_rejects() {
        let b = bench_args("--cycles 300 --paced-hz 1000");
        assert_eq!((b.cycles, b.paced_hz, b.warmup), (300, 1000.0, 2000));
        assert_eq!(
            b.cases,
            [Case::Pipeline, Case::Paced, Case::Fanout, Case::Large]
        );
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
        // the old transport name still means the WaitSet variant
        assert!(matches!(
            parse(&args("--role estimator --transport iceoryx2 --dir /tmp")),
            Ok(Cli::Role(RoleArgs {
                transport: Transport::IoxWaitSet,
                ..
            }))
        ));
    }

    #[test]
    fn the_new_flags_parse_and_reject() {
        let b = bench_args("");
        assert_eq!(b.cases, [Case::Pipeline, Case::Fanout, Case::Large]);
        assert_eq!(b.variants, Transport::ALL);
        let names: Vec<&str> = b.variants.iter().map(|t| t.arg()).collect();
        assert_eq!(
            names.join(","),
            "stack,iox-waitset,iox-listener,iox-poll,uds"
        );
        assert_eq!(b.variants[0].label(), "iceoryx2 + bell (the stack)");
        assert_eq!(
            b.sizes,
            [std::mem::size_of::<msgs::EstimateMsg>(), 4096, 65536]
        );
        assert_eq!((b.subs, b.repeat, b.fifo, b.cpus.len()), (3, 1, None, 0));
        let b = bench_args(
            "--cases fanout,large --variants uds,iox-listener --subs 2 --sizes 64,4k,1M \
             --repeat 3 --cpus 0-1,3 --fifo 50 --json /tmp/x.json",
        );
        assert_eq!(b.cases, [Case::Fanout, Case::Large]);
        assert_eq!(b.variants, [Transport::Uds, Transport::IoxListener]);
        assert_eq!(
            bench_args("--variants stack,iox-poll").variants,
            [Transport::Stack, Transport::IoxPoll]
        );
        assert!(matches!(
            parse(&args(
                "--role fan-source --transport stack --dir /tmp --size 64 --subs 1"
            )),
            Ok(Cli::Role(RoleArgs {
                transport: Transport::Stack,
                ..
            }))
        ));
        assert!(Transport::ALL
            .iter()
            .all(|t| t.has_event_service() == t.arg().starts_with("iox-")));
        assert_eq!((b.subs, b.repeat, b.fifo), (2, 3, Some(50)));
        assert_eq!(b.sizes, [64, 4096, 1 << 20]);
        assert_eq!(b.cpus, [0, 1, 3]);
        assert_eq!(b.json, Some(PathBuf::from("/tmp/x.json")));
        assert_eq!(bench_args("--cases large,large").cases, [Case::Large]);
        for bad in [
            "--cases paced",
            "--cases pipeline,,large",
            "--cases foo",
            "--variants tcp",
            "--variants stack,iox-futex",
            "--subs 0",
            "--subs 9",
            "--sizes 12",
            "--sizes 100",
            "--sizes 32M",
            "--sizes 4q",
            "--sizes k",
            "--repeat 0",
            "--cpus 1-0",
            "--cpus a",
            "--cpus 0,",
            "--fifo 0",
            "--fifo 100",
            "--json",
            "--cpu 1",
            "--size 64",
        ] {
            let e = parse(&args(bad));
            assert!(matches!(&e, Err(m) if !m.contains('\n')), "`{bad}`: {e:?}");
        }
    }

    #[test]
    fn fan_roles_need_their_size_and_place() {
        let r = parse(&args(
            "--role fan-sink --transport iox-listener --dir /tmp --size 4k --subs 3 --index 2 --cpu 1 --fifo 10",
        ));
        let Ok(Cli::Role(r)) = r else {
            panic!("{r:?}");
        };
        assert_eq!(
            (r.role, r.size, r.subs, r.index, r.cpu, r.fifo),
            (Role::FanSink, 4096, 3, 2, Some(1), Some(10))
        );
        assert!(parse(&args("--role fan-sink --transport uds --dir /tmp --subs 3")).is_err());
        assert!(parse(&args(
            "--role fan-sink --transport uds --dir /tmp --size 64 --subs 2 --index 2"
        ))
        .is_err());
    }

    #[test]
    fn percentiles_are_nearest_rank() {
        let v: Vec<u64> = (1..=1000).collect();
        let s = Stats::of_sorted(&v);
        assert_eq!((s.n, s.p50, s.p99, s.max), (1000, 500, 990, 1000));
        assert_eq!(Stats::of_sorted(&[]), Stats::default());
    }

    #[test]
    fn rounds_are_summarised_by_their_medians() {
        let s = |p50, p99, max| Stats {
            n: 10,
            p50,
            p99,
            max,
        };
        let m = median_of(&[s(30, 90, 500), s(10, 70, 900), s(20, 80, 100)]);
        assert_eq!((m.n, m.p50, m.p99, m.max), (10, 20, 80, 500));
        // an even count: the lower middle
        assert_eq!(median(vec![4, 1, 3, 2]), 2);
        assert_eq!(median(Vec::new()), 0);
    }

    #[test]
    fn a_fanout_cycle_counts_its_last_subscriber() {
        let lat = vec![vec![5, 1, 9], vec![2, 8, 3], vec![4, 4, 4, 7]];
        assert_eq!(max_per_sample(&lat), [5, 8, 9]);
        assert!(max_per_sample(&[]).is_empty());
    }

    #[test]
    fn result_lines_parse() {
        let (f, g) = parse_result("result 7 100 5 9 12 100 4 8 11").unwrap();
        assert_eq!(f, 7);
        assert_eq!(g.len(), 2);
        assert_eq!((g[1].n, g[1].p50, g[1].p99, g[1].max), (100, 4, 8, 11));
        assert!(parse_result("result 7 100 5 9").is_none());
        assert!(parse_result("result 7").is_none());
        assert!(parse_result("result 7 1 2 x 4").is_none());
        assert!(parse_result("done 0").is_none());
    }

    #[test]
    fn each_variant_goes_first_in_turn() {
        let v = [Transport::Stack, Transport::IoxWaitSet, Transport::Uds];
        assert_eq!(round_order(&v, 0), v);
        assert_eq!(
            round_order(&v, 1),
            [Transport::IoxWaitSet, Transport::Uds, Transport::Stack]
        );
        assert_eq!(round_order(&v, 3), v);
        assert!(round_order(&[], 2).is_empty());
    }

    #[test]
    fn the_plan_has_a_run_per_case_and_size() {
        let b = bench_args("--paced-hz 1000 --paced-cycles 50 --sizes 64,4k --subs 2");
        let p = plan(&b);
        let kinds: Vec<(Case, usize, usize, u64)> = p
            .iter()
            .map(|(s, _)| (s.case, s.size, s.subs, s.cycles))
            .collect();
        assert_eq!(
            kinds,
            [
                (Case::Pipeline, 0, 1, 100_000),
                (Case::Paced, 0, 1, 50),
                (Case::Fanout, FANOUT_SIZE, 2, 100_000),
                (Case::Large, 64, 1, 100_000),
                (Case::Large, 4096, 1, 100_000),
            ]
        );
        assert_eq!(p[2].0.procs().len(), 3);
        assert_eq!(p[0].0.procs()[3], (Role::ServoDriver, 0));
    }

    #[test]
    fn tables_and_json_show_medians_and_ratios() {
        let s = |p50, p99| Stats {
            n: 100,
            p50,
            p99,
            max: 2 * p99,
        };
        let spec = RunSpec {
            case: Case::Fanout,
            transport: Transport::Uds,
            cycles: 100,
            paced_hz: 0.0,
            size: 72,
            subs: 2,
        };
        let r = |a: Stats| RunResult {
            stats: a,
            per_sub: vec![a, a],
            missed: 0,
            lost: 1,
            stalls: 2,
        };
        let c = CaseResult {
            spec,
            title: "t \"q\"".into(),
            variants: vec![
                (Transport::Stack, vec![r(s(20_000, 40_000))]),
                (Transport::IoxWaitSet, vec![r(s(60_000, 80_000))]),
                (Transport::Uds, vec![r(s(30_000, 100_000))]),
            ],
            orders: vec![vec![
                Transport::Stack,
                Transport::IoxWaitSet,
                Transport::Uds,
            ]],
        };
        // one ratio: uds over the stack
        let rs = c.ratios();
        assert_eq!(rs.len(), 1);
        assert_eq!((rs[0].0, rs[0].1, rs[0].2), (Transport::Stack, 1.5, 2.5));
        let t = c.table();
        let lines: Vec<&str> = t.lines().collect();
        assert!(lines[2].starts_with("iceoryx2 + bell (the stack)"), "{t}");
        assert!(t.contains("ratio uds / stack"), "{t}");
        assert!(!t.contains("ratio uds / iox-waitset"), "{t}");
        assert!(t.contains("stack 20.0/40.0"), "{t}");
        assert!(
            t.contains("all rounds: stack 1, iox-waitset 1, uds 1"),
            "{t}"
        );
        assert!(
            t.contains("all rounds: stack 2, iox-waitset 2, uds 2"),
            "{t}"
        );
        let j = c.json();
        assert!(j.contains("\"title\": \"t \\\"q\\\"\""), "{j}");
        assert!(
            j.contains("\"variant\": \"stack\", \"label\": \"iceoryx2 + bell (the stack)\""),
            "{j}"
        );
        assert!(
            j.contains("\"uds_over\": \"stack\", \"p50\": 1.5000, \"p99\": 2.5000"),
            "{j}"
        );
        // without the stack (or uds) there is no ratio
        let no_stack = CaseResult {
            variants: c.variants[1..].to_vec(),
            orders: vec![c.orders[0][1..].to_vec()],
            ..c
        };
        assert!(no_stack.ratios().is_empty());
        assert!(!no_stack.table().contains("ratio"));
        assert_eq!(json_num(f64::NAN), "null");
        assert_eq!(size_label(65536), "64 KiB");
        assert_eq!(size_label(176), "176 B");
    }
}
