//! What every service of the stack shares: its command line, the deployment file,
//! the iceoryx2 node in the deployment's own namespace, typed publish/subscribe ports
//! with wake-up events, a wait on several inputs, heartbeats, shutdown on
//! SIGINT/SIGTERM, and tracing. A service is a thin `main` over these.

pub mod affinity;
pub mod bell;
pub mod can;
pub mod clock;
pub mod deployment;
pub mod inbox;
pub mod ports;
pub mod realtime;
pub mod signals;
pub mod supervision;

pub use bell::Bell;
pub use deployment::{
    BusChoice, Deployment, DeploymentError, DriveLink, DriverGroup, DriverProcesses, Mode,
};
pub use inbox::Inbox;
use msgs::topic as msgs_topic;
pub use ports::{Armed, Inputs, Pub, Sub};

/// This deployment's iceoryx2 node (one per process).
pub type IpcNode = iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>;

use iceoryx2::prelude::*;
use msgs::{Heartbeat, ServiceKind, Tick};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Environment variable with the iceoryx2 file prefix of the deployment.
pub const ENV_PREFIX: &str = "WINCH_IOX_PREFIX";
/// Environment variable with the iceoryx2 root path of the deployment.
pub const ENV_ROOT: &str = "WINCH_IOX_ROOT";
/// Environment variable with the run's directory, where the supervisor keeps
/// `status.json` (read by `winch status` and `winch top`).
pub const ENV_RUN_DIR: &str = "WINCH_RUN_DIR";

/// The exit code of a logger that found its disk full: the supervisor ends the run
/// (every winch to its fail-safe) instead of restarting the logger, which would find
/// the disk full again.
pub const EXIT_DISK_FULL: u8 = 28;

/// A service's failure: one line, then a non-zero exit.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Fatal(pub String);

impl Fatal {
    /// Builds from anything printable.
    pub fn new(msg: impl Into<String>) -> Self {
        Fatal(msg.into())
    }
}

/// The command line every service takes: `--config FILE [--winch N] [--log FILE]`.
#[derive(Clone, Debug)]
pub struct Args {
    /// Deployment file.
    pub config: PathBuf,
    /// Winch index, for per-winch services.
    pub winch: Option<usize>,
    /// Bus name, for a servo driver of a whole bus.
    pub bus: Option<String>,
    /// Output file, for the logger.
    pub log: Option<PathBuf>,
    /// Estimator generation, for the estimator.
    pub generation: u64,
    /// Consume inputs as a replay plan says (estimator, controller).
    pub replay: bool,
    /// Estimator: take over from the running generation below this one (hot swap).
    pub takeover: bool,
}

impl Args {
    /// Parses the process's arguments.
    pub fn parse(kind: ServiceKind) -> Result<Args, Fatal> {
        Self::parse_from(kind, std::env::args().skip(1))
    }

    /// Parses arguments (without the program name).
    pub fn parse_from(
        kind: ServiceKind,
        args: impl IntoIterator<Item = String>,
    ) -> Result<Args, Fatal> {
        let name = kind.binary();
        let mut config = None;
        let mut winch = None;
        let mut bus = None;
        let mut log = None;
        let mut generation = 1;
        let mut replay = false;
        let mut takeover = false;
        let mut it = args.into_iter();
        while let Some(a) = it.next() {
            let mut value = |flag: &str| {
                it.next()
                    .ok_or_else(|| Fatal(format!("{name}: {flag} needs a value")))
            };
            match a.as_str() {
                "--config" => config = Some(PathBuf::from(value("--config")?)),
                "--winch" => {
                    let v = value("--winch")?;
                    winch = Some(v.parse::<usize>().map_err(|_| {
                        Fatal(format!("{name}: --winch `{v}` is not a winch index"))
                    })?);
                }
                "--bus" if kind == ServiceKind::ServoDriver => bus = Some(value("--bus")?),
                "--log" => log = Some(PathBuf::from(value("--log")?)),
                "--generation" => {
                    let v = value("--generation")?;
                    generation = v.parse::<u64>().map_err(|_| {
                        Fatal(format!("{name}: --generation `{v}` is not a number"))
                    })?;
                }
                "--replay" => replay = true,
                "--takeover" => takeover = true,
                other => return Err(Fatal(format!("{name}: unknown argument `{other}`"))),
            }
        }
        let config = config.ok_or_else(|| {
            Fatal(format!(
                "{name}: missing --config FILE (the deployment, e.g. config/single.toml)"
            ))
        })?;
        match kind {
            ServiceKind::ServoDriver if winch.is_none() && bus.is_none() => {
                return Err(Fatal(format!(
                    "{name}: missing --bus NAME (or --winch N with a driver per winch)"
                )))
            }
            ServiceKind::ServoDriver => {}
            _ if kind.per_winch() && winch.is_none() => {
                return Err(Fatal(format!("{name}: missing --winch N")));
            }
            _ => {}
        }
        Ok(Args {
            config,
            winch,
            bus,
            log,
            generation,
            replay,
            takeover,
        })
    }
}

/// A running service: its deployment, node, shutdown flag and heartbeat.
pub struct Service {
    /// Which service.
    pub kind: ServiceKind,
    /// Its arguments.
    pub args: Args,
    /// The deployment.
    pub deployment: Deployment,
    /// The deployment file's text (for the log header).
    pub deployment_text: String,
    /// The iceoryx2 node.
    pub node: Node<ipc::Service>,
    stop: Arc<AtomicBool>,
    heartbeat: Pub<Heartbeat>,
    beat: Heartbeat,
    last_beat_ns: u64,
    ticks: Option<Sub<Tick>>,
    clock: clock::CycleClock,
    lateness: clock::Lateness,
    force_sq: f64,
    force_n: u32,
    retired: bool,
}

/// How often a service says it is alive [ns], whether or not cycles run.
pub const HEARTBEAT_PERIOD_NS: u64 = 50_000_000;

impl Service {
    /// Starts a service: arguments, deployment, tracing, signals, node, heartbeat.
    pub fn start(kind: ServiceKind) -> Result<Service, Fatal> {
        let args = Args::parse(kind)?;
        Self::start_with(kind, args)
    }

    /// Starts a service with given arguments.
    pub fn start_with(kind: ServiceKind, args: Args) -> Result<Service, Fatal> {
        let name = kind.binary();
        let (deployment, deployment_text) =
            Deployment::load(&args.config).map_err(|e| Fatal(format!("{name}: {e}")))?;
        if let Some(w) = args.winch {
            if w >= deployment.winches() {
                return Err(Fatal(format!(
                    "{name}: --winch {w}: the deployment has {} winch(es)",
                    deployment.winches()
                )));
            }
        }
        init_tracing();
        if deployment.deployment.mode == Mode::Realtime {
            // timed waits end when asked, not up to 50 µs later (the default slack)
            realtime::no_timer_slack();
        }
        if deployment
            .realtime
            .locks_memory(deployment.deployment.mode == Mode::Realtime)
        {
            realtime::lock_memory().map_err(|e| Fatal(format!("{name}: {e}")))?;
        }
        let stop = Arc::new(AtomicBool::new(false));
        {
            let stop = stop.clone();
            // a second handler (tests run several services in one process) is fine
            let _ = ctrlc::set_handler(move || stop.store(true, Ordering::SeqCst));
        }
        let node = create_node(name).map_err(|e| Fatal(format!("{name}: {e}")))?;
        let heartbeat =
            Pub::new(&node, msgs::topic::HEARTBEAT).map_err(|e| Fatal(format!("{name}: {e}")))?;
        let beat = Heartbeat {
            pid: std::process::id(),
            kind: kind as u8,
            winch: args.winch.map_or(255, |w| w as u8),
            ..Heartbeat::default()
        };
        // in realtime every process learns from the master's ticks when each cycle
        // was due, and measures its own lateness against that
        let ticks = match deployment.deployment.mode {
            Mode::Realtime if kind != ServiceKind::FakeHardware => Some(
                Sub::new(&node, msgs::topic::TICK).map_err(|e| Fatal(format!("{name}: {e}")))?,
            ),
            _ => None,
        };
        let clock = clock::CycleClock::new(deployment.td());
        Ok(Service {
            kind,
            args,
            deployment,
            deployment_text,
            node,
            stop,
            heartbeat,
            beat,
            last_beat_ns: 0,
            ticks,
            clock,
            lateness: clock::Lateness::default(),
            force_sq: 0.0,
            force_n: 0,
            retired: false,
        })
    }

    /// This service's winch (per-winch services).
    pub fn winch(&self) -> usize {
        self.args.winch.unwrap_or(0)
    }

    /// Whether SIGINT/SIGTERM asked it to stop.
    pub fn stopping(&self) -> bool {
        self.stop.load(Ordering::SeqCst)
    }

    /// Publishes a heartbeat for cycle `cycle` now (`msgs::NO_STAMP` before the
    /// first cycle: the service is ready).
    pub fn beat(&mut self, cycle: u64, late: u64) {
        self.beat.cycle = cycle;
        self.beat.late = late;
        self.send_beat(clock::now_ns());
    }

    fn send_beat(&mut self, now: u64) {
        self.beat.lateness_p99_us = self.lateness.p99();
        self.beat.lateness_max_us = self.lateness.max();
        if self.force_n > 0 {
            self.beat.force_error_rms = (self.force_sq / self.force_n as f64).sqrt() as f32;
            self.force_sq = 0.0;
            self.force_n = 0;
        }
        let _ = self.heartbeat.send(&self.beat);
        self.last_beat_ns = now;
    }

    /// Says the service is alive if it has not for a heartbeat period: every wait
    /// of a service's loop ends with this, so a hung loop falls silent.
    pub fn alive(&mut self) {
        let now = clock::now_ns();
        if now.saturating_sub(self.last_beat_ns) >= HEARTBEAT_PERIOD_NS {
            self.send_beat(now);
        }
    }

    /// Waits on `inputs` up to `timeout`, then says it is alive.
    pub fn wait(&mut self, inputs: &Armed, timeout: std::time::Duration) -> Result<(), Fatal> {
        let r = inputs
            .wait(timeout)
            .map(|_| ())
            .map_err(|e| Fatal(format!("{}: {e}", self.kind.binary())));
        self.alive();
        r
    }

    /// Sleeps `d` (a service that polls instead of waiting), then says it is alive.
    pub fn pause(&mut self, d: std::time::Duration) {
        std::thread::sleep(d);
        self.alive();
    }

    /// Takes in the master's ticks: in realtime they say when each cycle was due.
    fn take_ticks(&mut self) {
        if let Some(t) = self.ticks.as_ref() {
            while let Ok(Some(tick)) = t.receive() {
                self.clock.calibrate(tick.stamp, tick.release_ns);
            }
        }
    }

    /// Realtime: the newest cycle the master has released (`None` in lockstep and
    /// before the first tick).
    pub fn newest_cycle(&mut self) -> Option<u64> {
        self.take_ticks();
        self.clock.newest()
    }

    /// Realtime: when cycle `k` is (or was) released, CLOCK_MONOTONIC [ns], once a
    /// tick of the master has told; `None` in lockstep and before the first tick.
    pub fn due_ns(&mut self, k: u64) -> Option<u64> {
        self.take_ticks();
        self.clock.due_ns(k)
    }

    /// Realtime: how long until `frac` of a cycle after the release of cycle `k` (or,
    /// once that is past, of the first later cycle whose is still to come); `None`
    /// in lockstep and before the first tick.
    pub fn until_phase(&mut self, k: u64, frac: f64) -> Option<std::time::Duration> {
        self.take_ticks();
        let now = clock::now_ns();
        self.clock
            .next_phase_ns(k, frac, now)
            .map(|at| std::time::Duration::from_nanos(at.saturating_sub(now)))
    }

    /// Realtime: the newest cycle whose point `frac` of a cycle after its release has
    /// come (`None` in lockstep, before the first tick, and before cycle 0's).
    pub fn cycle_at_phase(&mut self, frac: f64) -> Option<u64> {
        self.take_ticks();
        self.clock.cycle_at_phase(frac, clock::now_ns())
    }

    /// Sleeps until CLOCK_MONOTONIC `ns`, then says it is alive.
    pub fn sleep_until(&mut self, ns: u64) {
        clock::sleep_until(ns);
        self.alive();
    }

    /// How long after cycle `k`'s release now is [µs]: the `sent_us` of a message of
    /// cycle k (0 in lockstep, where wall-clock facts stay out of the log, and
    /// before the first tick).
    pub fn sent_us(&mut self, k: u64) -> f32 {
        self.take_ticks();
        self.clock.lateness_us(k, clock::now_ns()).unwrap_or(0.0)
    }

    /// Marks cycle `k` handled (its output sent): records its lateness in realtime,
    /// and `late`, the service's own count of abnormal cycles, for the heartbeat.
    /// After the run's last cycle the process leaves the real-time class: what it
    /// does then (its teardown, the unlocking of its memory) must not hold up the
    /// others' last cycle.
    pub fn done(&mut self, k: u64, late: u64) {
        if k + 1 >= self.deployment.total_cycles() && !self.retired {
            realtime::retire();
            self.retired = true;
        }
        self.take_ticks();
        let now = clock::now_ns();
        if let Some(us) = self.clock.lateness_us(k, now) {
            self.lateness.record(us);
        }
        self.beat.cycle = k;
        self.beat.late = late;
        if now.saturating_sub(self.last_beat_ns) >= HEARTBEAT_PERIOD_NS {
            self.send_beat(now);
        }
    }

    /// A controller's force error of one cycle (f_c − f) [N], for the heartbeat's RMS.
    pub fn force_error(&mut self, e: f64) {
        if e.is_finite() {
            self.force_sq += e * e;
            self.force_n += 1;
        }
    }

    /// A publisher on a topic of this deployment.
    pub fn publisher<T: ports::Payload>(&self, topic: &str) -> Result<Pub<T>, Fatal> {
        Pub::new(&self.node, topic).map_err(|e| Fatal(format!("{}: {e}", self.kind.binary())))
    }

    /// A subscriber on a topic of this deployment.
    pub fn subscriber<T: ports::Payload>(&self, topic: &str) -> Result<Sub<T>, Fatal> {
        Sub::new(&self.node, topic).map_err(|e| Fatal(format!("{}: {e}", self.kind.binary())))
    }

    /// A subscriber with a queue of `buffer` samples.
    pub fn subscriber_with_buffer<T: ports::Payload>(
        &self,
        topic: &str,
        buffer: usize,
    ) -> Result<Sub<T>, Fatal> {
        Sub::with_buffer(&self.node, topic, buffer)
            .map_err(|e| Fatal(format!("{}: {e}", self.kind.binary())))
    }
}

impl Drop for Service {
    /// A last heartbeat with the last cycle handled: the supervisor then knows a
    /// service that exits has done its work (it sends one only now and then).
    fn drop(&mut self) {
        self.send_beat(clock::now_ns());
    }
}

/// The iceoryx2 configuration of this deployment: its own prefix and root path from
/// the environment (set by the supervisor, or by a test), so that deployments and
/// parallel tests never share a namespace.
pub fn iceoryx_config() -> Result<Config, String> {
    let mut cfg = Config::default();
    if let Ok(prefix) = std::env::var(ENV_PREFIX) {
        cfg.global.prefix = FileName::new(prefix.as_bytes())
            .map_err(|e| format!("{ENV_PREFIX}=`{prefix}` is not a valid file prefix: {e:?}"))?;
    }
    if let Ok(root) = std::env::var(ENV_ROOT) {
        let mut root = root;
        if !root.ends_with('/') {
            root.push('/');
        }
        std::fs::create_dir_all(&root)
            .map_err(|e| format!("{ENV_ROOT}=`{root}`: cannot create: {e}"))?;
        let path = iceoryx2::prelude::Path::new(root.as_bytes())
            .map_err(|e| format!("{ENV_ROOT}=`{root}` is not a valid path: {e:?}"))?;
        cfg.global.set_root_path(&path);
    }
    Ok(cfg)
}

/// A node in this deployment's namespace; signals are left to the service.
pub fn create_node(name: &str) -> Result<Node<ipc::Service>, String> {
    let cfg = iceoryx_config()?;
    let node_name = NodeName::new(name).map_err(|e| format!("bad node name `{name}`: {e:?}"))?;
    NodeBuilder::new()
        .name(&node_name)
        .config(&cfg)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| format!("cannot create the iceoryx2 node: {e:?}"))
}

/// Removes what dead nodes of this deployment left in shared memory; returns how
/// many were cleaned.
pub fn cleanup_dead_nodes() -> Result<usize, String> {
    let cfg = iceoryx_config()?;
    let mut dead = Vec::new();
    Node::<ipc::Service>::list(&cfg, |state| {
        if let NodeState::Dead(view) = state {
            dead.push(view);
        }
        CallbackProgression::Continue
    })
    .map_err(|e| format!("cannot list iceoryx2 nodes: {e:?}"))?;
    let n = dead.len();
    for view in dead {
        let _ = view.try_remove_stale_resources();
    }
    Ok(n)
}

/// Logs to stderr, filtered by `RUST_LOG` (default `warn`), once per process.
/// iceoryx2's own log says only errors unless `IOX2_LOG_LEVEL` asks for more (its
/// warning that no iceoryx2 config file exists is expected: every deployment sets its
/// namespace in code).
pub fn init_tracing() {
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .try_init();
}

/// The `main` of every service: runs `body`, prints a failure as one line, exits
/// non-zero on failure.
pub fn main_of(body: impl FnOnce() -> Result<(), Fatal>) -> std::process::ExitCode {
    match body() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{e}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// Removes the deployment's last shared-memory file, iceoryx2's node counter, once no
/// process of the deployment runs any more (the supervisor's last act): a stopped
/// deployment leaves nothing in /dev/shm.
pub fn remove_domain_leftovers() -> Result<(), String> {
    let cfg = iceoryx_config()?;
    bell::remove_table()?;
    // SAFETY: called by the supervisor after every process of this deployment's own
    // namespace (its unique prefix) has exited and its own node is dropped
    unsafe { iceoryx2::testing::remove_global_mgmt_segment::<ipc::Service>(&cfg) }
        .map(|_| ())
        .map_err(|e| format!("cannot remove the node counter: {e:?}"))
}
