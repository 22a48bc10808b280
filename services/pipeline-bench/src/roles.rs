//! The four role processes of the pipeline, over any transport (iceoryx2 woken by
//! the stack's bells, or by an event service waited on with a WaitSet, a blocking
//! listener or poll on the listener, see `iox`; Unix domain sockets):
//!
//! sensor-acq → estimator → controller → servo-driver, and an ack from servo-driver
//! back to sensor-acq that releases the next sample (ping-pong: one sample in flight).
//!
//! Each role talks to the parent on stdin/stdout: it prints `ready` once its ports
//! are connected, sensor-acq starts on `go`, servo-driver prints `result ...` and
//! sensor-acq `done ...` after the last cycle, every role `stalls N` (the lost
//! wake-ups, see `iox::Wait`), and every role then keeps its ports
//! open until the parent closes its stdin (so that no role's exit can drop a sample
//! still on its way downstream).

use crate::wire::{read_frame, write_frame, AckMsg, CommandMsg, EstimateStage, Frame, SampleMsg};
use crate::{iox, mono_ns, sleep_until, Role, RoleArgs, Transport};
use msgs::{EstimateMsg, Sensor, ServoCmd};
use runtime::ports::Payload;
use std::io::{BufRead, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// A role gives up when its input has been silent this long.
pub(crate) const IDLE: Duration = Duration::from_secs(10);
/// Connecting and accepting at start-up give up after this long.
const SETUP: Duration = Duration::from_secs(10);

/// The deployment the estimator and controller are configured from (the repository's
/// single-winch file, built in so the binary runs from anywhere).
const DEPLOYMENT: &str = include_str!("../../../config/single.toml");

/// iceoryx2 service names of the bench (in the run's own namespace).
mod topic {
    pub const SAMPLE: &str = "bench/sensor";
    pub const ESTIMATE: &str = "bench/estimate";
    pub const COMMAND: &str = "bench/servo_cmd";
    pub const ACK: &str = "bench/ack";
}

/// Socket file names of the bench (in the run's own directory): each is the input of
/// the role that listens on it.
mod sock {
    pub const SAMPLE: &str = "sensor.sock";
    pub const ESTIMATE: &str = "estimate.sock";
    pub const COMMAND: &str = "servo_cmd.sock";
    pub const ACK: &str = "ack.sock";
}

/// Runs one role process to its end.
pub fn run(a: &RoleArgs) -> Result<(), String> {
    die_with_parent();
    let total = a.warmup + a.cycles;
    crate::sched::apply(a.cpu, a.fifo).map_err(|e| format!("{}: {e}", a.role.name()))?;
    match a.role {
        Role::FanSource => crate::fan::source(a, total),
        Role::FanSink => crate::fan::sink(a, total),
        Role::SensorAcq => sensor_acq(a, total),
        Role::Estimator => middle(a, total, Stage::Estimator, &mut EstimatorWork(estimator()?)),
        Role::Controller => middle(
            a,
            total,
            Stage::Controller,
            &mut ControllerWork(controller()?),
        ),
        Role::ServoDriver => {
            let mut w = DriverWork {
                warmup: a.warmup,
                lat: Vec::with_capacity(a.cycles as usize),
                commands: 0,
            };
            middle(a, total, Stage::ServoDriver, &mut w)
        }
    }
    .map_err(|e| format!("{}: {e}", a.role.name()))
}

/// A role's per-cycle work: one output for each input.
trait Work<I, O> {
    /// The cycle.
    fn step(&mut self, m: &I) -> O;
    /// After the last cycle.
    fn done(&mut self) {}
}

/// The estimator role: `Estimator::step` on the sample.
struct EstimatorWork(control::Estimator);

impl Work<SampleMsg, EstimateStage> for EstimatorWork {
    fn step(&mut self, m: &SampleMsg) -> EstimateStage {
        let e = self.0.step(&m.sensor.sample(), m.f_c_at_sample);
        EstimateStage {
            seq: m.seq,
            t_pub_ns: m.t_pub_ns,
            f_c: m.f_c,
            sensor: m.sensor,
            estimate: EstimateMsg::new(m.seq, m.sensor.stamp, m.seq, 1, &e),
        }
    }
}

/// The controller role: `Controller::step` with the sample and the estimate.
struct ControllerWork(control::Controller);

impl Work<EstimateStage, CommandMsg> for ControllerWork {
    fn step(&mut self, m: &EstimateStage) -> CommandMsg {
        let s = m.sensor.sample();
        let (theta_c, held) = match self.0.step(&s, m.f_c, &m.estimate.estimate()) {
            Ok(th) => (th, !s.is_usable()),
            Err(_) => (f64::NAN, true),
        };
        CommandMsg {
            seq: m.seq,
            t_pub_ns: m.t_pub_ns,
            cmd: ServoCmd {
                stamp: m.seq,
                sensor_stamp: m.sensor.stamp,
                force_stamp: m.seq,
                estimate_stamp: m.estimate.stamp,
                estimate_generation: m.estimate.generation,
                theta_c,
                held: held as u8,
                ..ServoCmd::default()
            },
        }
    }
}

/// The servo-driver role: stamps the command's receipt and acks it.
struct DriverWork {
    warmup: u64,
    lat: Vec<u64>,
    commands: u64,
}

impl Work<CommandMsg, AckMsg> for DriverWork {
    fn step(&mut self, m: &CommandMsg) -> AckMsg {
        // the measurement: receipt of cycle seq's command, first thing
        let latency_ns = mono_ns().saturating_sub(m.t_pub_ns);
        if m.seq >= self.warmup {
            self.lat.push(latency_ns);
        }
        self.commands += m.cmd.theta_c.is_finite() as u64;
        AckMsg {
            seq: m.seq,
            latency_ns,
        }
    }

    /// Tells the parent `result FINITE N P50 P99 MAX` (FINITE: how many commands had
    /// a finite θ_c; latencies in ns).
    fn done(&mut self) {
        self.lat.sort_unstable();
        let s = crate::Stats::of_sorted(&self.lat);
        say(&format!(
            "result {} {} {} {} {}\n",
            self.commands, s.n, s.p50, s.p99, s.max
        ));
    }
}

/// Asks the kernel to kill this role if the parent dies (a failed parent must not
/// leave roles behind; the iceoryx2 files they leave are in the run's own namespace).
fn die_with_parent() {
    // SAFETY: prctl with an integer argument; getppid cannot fail
    unsafe {
        libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL as libc::c_ulong);
        if libc::getppid() == 1 {
            libc::_exit(1);
        }
    }
}

/// One line to the parent.
pub(crate) fn say(line: &str) {
    let mut out = std::io::stdout().lock();
    let _ = out.write_all(line.as_bytes());
    let _ = out.flush();
}

/// Blocks until the parent says `go`.
pub(crate) fn await_go() -> Result<(), String> {
    let mut line = String::new();
    std::io::stdin()
        .lock()
        .read_line(&mut line)
        .map_err(|e| format!("cannot read stdin: {e}"))?;
    if line.trim() == "go" {
        Ok(())
    } else {
        Err("the parent did not say go".into())
    }
}

/// Blocks until the parent closes stdin (the end of the run).
pub(crate) fn await_eof() {
    let mut sink = Vec::new();
    let _ = std::io::Read::read_to_end(&mut std::io::stdin().lock(), &mut sink);
}

fn estimator() -> Result<control::Estimator, String> {
    let dep =
        runtime::Deployment::parse(DEPLOYMENT, "config/single.toml").map_err(|e| e.to_string())?;
    control::Estimator::new(dep.scenario().estimator).map_err(|e| format!("estimator: {e}"))
}

fn controller() -> Result<control::Controller, String> {
    let dep =
        runtime::Deployment::parse(DEPLOYMENT, "config/single.toml").map_err(|e| e.to_string())?;
    control::Controller::new(dep.scenario().controller).map_err(|e| format!("controller: {e}"))
}

/// Realistic inputs: the sensor samples and target forces of a simulated run of the
/// deployment (the rig under the same estimator and controller), replayed in a loop.
fn recorded_samples() -> Result<Vec<SampleMsg>, String> {
    let mut dep =
        runtime::Deployment::parse(DEPLOYMENT, "config/single.toml").map_err(|e| e.to_string())?;
    dep.deployment.duration_s = 5.0;
    let sc = dep.scenario();
    let run = sim::run(&sc).map_err(|e| format!("simulation: {e}"))?;
    let c = &run.cycles;
    Ok(c.t
        .iter()
        .zip(&c.sample)
        .map(|(&t, s)| SampleMsg {
            seq: 0,
            t_pub_ns: 0,
            f_c: sc.force.value(t + sc.td),
            f_c_at_sample: sc.force.value(t),
            sensor: Sensor {
                stamp: 0,
                theta_w: s.theta_w,
                theta_s: s.theta_s,
                f: s.f,
                valid: s.valid as u8,
                ..Sensor::default()
            },
        })
        .collect())
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Stage {
    Estimator,
    Controller,
    ServoDriver,
}

impl Stage {
    fn node(self) -> &'static str {
        match self {
            Stage::Estimator => "pbench-estimator",
            Stage::Controller => "pbench-controller",
            Stage::ServoDriver => "pbench-servo-driver",
        }
    }
    fn topics(self) -> (&'static str, &'static str) {
        match self {
            Stage::Estimator => (topic::SAMPLE, topic::ESTIMATE),
            Stage::Controller => (topic::ESTIMATE, topic::COMMAND),
            Stage::ServoDriver => (topic::COMMAND, topic::ACK),
        }
    }
    fn sockets(self) -> (&'static str, &'static str) {
        match self {
            Stage::Estimator => (sock::SAMPLE, sock::ESTIMATE),
            Stage::Controller => (sock::ESTIMATE, sock::COMMAND),
            Stage::ServoDriver => (sock::COMMAND, sock::ACK),
        }
    }
}

/// A role that turns each input into one output: estimator, controller, and the
/// servo-driver (whose output is the ack).
fn middle<I, O>(
    a: &RoleArgs,
    total: u64,
    stage: Stage,
    work: &mut impl Work<I, O>,
) -> Result<(), String>
where
    I: Payload + Frame,
    O: Payload + Frame,
{
    match a.transport {
        Transport::Stack | Transport::IoxWaitSet | Transport::IoxListener | Transport::IoxPoll => {
            let node = runtime::create_node(stage.node())?;
            let (tin, tout) = stage.topics();
            let input = iox::Input::<I>::new(&node, tin, a.transport)?;
            let output = iox::Output::<O>::new(&node, tout, a.transport)?;
            iox::with_wait(a.transport, input.source()?, |wait| {
                say("ready\n");
                let (mut seen, mut stalls) = (0u64, 0u64);
                let mut last = Instant::now();
                while seen < total {
                    let timed_out = wait.wait(iox::SLICE)?;
                    let mut got = false;
                    while let Some(m) = input.receive()? {
                        output.send(&work.step(&m))?;
                        seen += 1;
                        got = true;
                    }
                    stalls += (timed_out && got) as u64;
                    if got {
                        last = Instant::now();
                    } else if last.elapsed() > IDLE {
                        return Err(format!("no input on `{tin}` for {IDLE:?} (cycle {seen})"));
                    }
                }
                work.done();
                say(&format!("stalls {stalls}\n"));
                await_eof();
                Ok(())
            })?;
            drop((input, output, node));
            Ok(())
        }
        Transport::Uds => {
            let (sin, sout) = stage.sockets();
            let listener = bind(&a.dir, sin)?;
            let mut output = connect(&a.dir, sout)?;
            let mut input = accept(&listener, sin)?;
            say("ready\n");
            for seen in 0..total {
                let m: I = read_frame(&mut input)
                    .map_err(|e| format!("cannot read `{sin}` (cycle {seen}): {e}"))?;
                write_frame(&mut output, &work.step(&m))
                    .map_err(|e| format!("cannot write `{sout}` (cycle {seen}): {e}"))?;
            }
            work.done();
            say("stalls 0\n");
            await_eof();
            Ok(())
        }
    }
}

/// The sensor-acq role: publishes a sample, waits for its ack, and again; paced, it
/// publishes at the next period boundary instead of at once.
fn sensor_acq(a: &RoleArgs, total: u64) -> Result<(), String> {
    let samples = recorded_samples()?;
    let period_ns = (a.paced_hz > 0.0).then(|| (1e9 / a.paced_hz).round() as u64);
    let missed = std::cell::Cell::new(0u64);
    let mut next_ns = 0u64;
    // the sample of cycle k, and (paced) the wait for its period boundary
    let mut prepare = |k: u64| {
        let mut m = samples[(k as usize) % samples.len()];
        m.seq = k;
        m.sensor.stamp = k;
        if let Some(p) = period_ns {
            let now = mono_ns();
            if k == 0 {
                next_ns = (now / p + 1) * p;
            } else {
                next_ns += p;
                if next_ns <= now {
                    missed.set(missed.get() + 1);
                    next_ns = (now / p + 1) * p;
                }
            }
            sleep_until(next_ns);
        }
        m.t_pub_ns = mono_ns();
        m
    };
    match a.transport {
        Transport::Stack | Transport::IoxWaitSet | Transport::IoxListener | Transport::IoxPoll => {
            let node = runtime::create_node("pbench-sensor-acq")?;
            let out = iox::Output::<SampleMsg>::new(&node, topic::SAMPLE, a.transport)?;
            let acks = iox::Input::<AckMsg>::new(&node, topic::ACK, a.transport)?;
            iox::with_wait(a.transport, acks.source()?, |wait| {
                say("ready\n");
                await_go()?;
                let mut stalls = 0u64;
                for k in 0..total {
                    let m = prepare(k);
                    out.send(&m)?;
                    let since = Instant::now();
                    'ack: loop {
                        let timed_out = wait.wait(iox::SLICE)?;
                        while let Some(ack) = acks.receive()? {
                            if ack.seq == k {
                                stalls += timed_out as u64;
                                break 'ack;
                            }
                        }
                        if since.elapsed() > IDLE {
                            return Err(format!("no ack of cycle {k} for {IDLE:?}"));
                        }
                    }
                }
                say(&format!("done {}\nstalls {stalls}\n", missed.get()));
                await_eof();
                Ok(())
            })?;
            drop((out, acks, node));
            Ok(())
        }
        Transport::Uds => {
            let listener = bind(&a.dir, sock::ACK)?;
            let mut out = connect(&a.dir, sock::SAMPLE)?;
            let mut acks = accept(&listener, sock::ACK)?;
            say("ready\n");
            await_go()?;
            for k in 0..total {
                let m = prepare(k);
                write_frame(&mut out, &m)
                    .map_err(|e| format!("cannot write `{}` (cycle {k}): {e}", sock::SAMPLE))?;
                let ack: AckMsg = read_frame(&mut acks)
                    .map_err(|e| format!("cannot read `{}` (cycle {k}): {e}", sock::ACK))?;
                if ack.seq != k {
                    return Err(format!("ack of cycle {} where {k} was due", ack.seq));
                }
            }
            say(&format!("done {}\nstalls 0\n", missed.get()));
            await_eof();
            Ok(())
        }
    }
}

pub(crate) fn bind(dir: &Path, name: &str) -> Result<UnixListener, String> {
    let p = dir.join(name);
    let _ = std::fs::remove_file(&p);
    UnixListener::bind(&p).map_err(|e| format!("cannot listen on {}: {e}", p.display()))
}

pub(crate) fn connect(dir: &Path, name: &str) -> Result<UnixStream, String> {
    let p: PathBuf = dir.join(name);
    let until = Instant::now() + SETUP;
    loop {
        match UnixStream::connect(&p) {
            Ok(s) => {
                s.set_write_timeout(Some(IDLE))
                    .map_err(|e| format!("{}: {e}", p.display()))?;
                return Ok(s);
            }
            Err(e) if Instant::now() > until => {
                return Err(format!("cannot connect to {}: {e}", p.display()))
            }
            Err(_) => std::thread::sleep(Duration::from_millis(2)),
        }
    }
}

pub(crate) fn accept(listener: &UnixListener, name: &str) -> Result<UnixStream, String> {
    listener
        .set_nonblocking(true)
        .map_err(|e| format!("{name}: {e}"))?;
    let until = Instant::now() + SETUP;
    loop {
        match listener.accept() {
            Ok((s, _)) => {
                s.set_nonblocking(false)
                    .and_then(|_| s.set_read_timeout(Some(IDLE)))
                    .map_err(|e| format!("{name}: {e}"))?;
                return Ok(s);
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock && Instant::now() < until => {
                std::thread::sleep(Duration::from_millis(2))
            }
            Err(e) => return Err(format!("no connection on {name}: {e}")),
        }
    }
}
