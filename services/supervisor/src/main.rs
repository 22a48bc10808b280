//! supervisor: starts the deployment's processes in three waves, each once the one
//! before it is ready (their first heartbeats): what only listens before the first
//! tick, the outer loop, the master; restarts one that exits or hangs as its policy in
//! `[supervisor]` says (on-failure / always / never, at most so many restarts in a
//! window, exponential backoff, startup timeout, heartbeat deadline), cleaning the
//! stale iceoryx2 resources of the dead process before its successor starts; stops
//! them all at once (SIGTERM to each process group) when the run ends, on Ctrl-C,
//! SIGTERM or SIGHUP, or when `winch` dies; a process it started dies with it. A hot
//! swap is a transaction (`swap`). With `WINCH_RUN_DIR` set it keeps `status.json`
//! there for `winch status` and `winch top`.
//!
//! `supervisor --config FILE [--log FILE]`; exits 0 when the master (fake-hardware)
//! completed the run.

use msgs::{topic, Heartbeat, ServiceKind, NO_STAMP};
use runtime::supervision::{
    Decision, ProcState, ProcStatus, RestartBudget, Status, SupervisorEvent, SwapRequest,
    SwapResult,
};
use runtime::{Args, Deployment, Fatal, Sub};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// How often the status file is rewritten.
const STATUS_PERIOD: Duration = Duration::from_millis(250);

mod swap;

fn main() -> std::process::ExitCode {
    runtime::main_of(run)
}

/// The last heartbeat of a process.
#[derive(Clone, Copy, Debug)]
struct Beat {
    at: Instant,
    hb: Heartbeat,
}

/// One process of the deployment.
struct Proc {
    kind: ServiceKind,
    winch: Option<usize>,
    /// A servo driver of a whole bus: the bus.
    bus: Option<String>,
    args: Vec<String>,
    child: Option<Child>,
    state: ProcState,
    started: Instant,
    restart_at: Option<Instant>,
    budget: RestartBudget,
    restarts: u32,
    beat: Option<Beat>,
    cpu: (u64, Instant, f64),
    /// Estimators: the generation the process runs (a hot swap raises it).
    generation: u64,
    /// Another binary than the one beside the supervisor (a hot swap may give one).
    binary: Option<PathBuf>,
    /// The next start takes over from the running generation (hot swap).
    takeover: bool,
    /// The CPUs it runs on (`None`: wherever the scheduler puts it).
    cpus: Option<Vec<usize>>,
    /// Its SCHED_FIFO priority (`None`: the normal class).
    priority: Option<i32>,
    /// A lockstep run's process: SCHED_BATCH.
    lockstep: bool,
}

impl Proc {
    fn label(&self) -> String {
        match (self.winch, &self.bus) {
            (Some(w), _) => format!("{}[{w}]", self.kind.binary()),
            (None, Some(b)) => format!("{}[{b}]", self.kind.binary()),
            (None, None) => self.kind.binary().to_string(),
        }
    }

    fn pid(&self) -> u32 {
        self.child.as_ref().map_or(0, Child::id)
    }

    /// Why a live process counts as hung, if it does: silent past its heartbeat
    /// deadline, or not ready within its start-up timeout.
    fn overdue(&self) -> Option<String> {
        let policy = self.budget.policy();
        let silent = self.beat.map_or(self.started, |b| b.at).elapsed();
        match self.state {
            ProcState::Running if silent > Duration::from_millis(policy.heartbeat_deadline_ms) => {
                Some(format!(
                    "hung: no heartbeat for {} ms (heartbeat_deadline_ms = {})",
                    silent.as_millis(),
                    policy.heartbeat_deadline_ms
                ))
            }
            ProcState::Starting if silent > Duration::from_millis(policy.startup_timeout_ms) => {
                Some(format!(
                    "hung: not ready within {} ms (startup_timeout_ms)",
                    policy.startup_timeout_ms
                ))
            }
            _ => None,
        }
    }

    fn alive(&mut self) -> bool {
        self.child
            .as_mut()
            .is_some_and(|c| matches!(c.try_wait(), Ok(None)))
    }
}

/// The supervisor's record of what happened, for the status file and the log.
struct Events {
    t0: Instant,
    list: Vec<SupervisorEvent>,
}

impl Events {
    fn push(&mut self, label: String, what: String) {
        tracing::warn!("{label}: {what}");
        self.record(label, what);
    }

    /// Keeps an event for the status without logging it.
    fn record(&mut self, label: String, what: String) {
        self.list.push(SupervisorEvent {
            t_s: self.t0.elapsed().as_secs_f64(),
            label,
            what,
        });
        if self.list.len() > 100 {
            self.list.remove(0);
        }
    }
}

fn binary(dir: &Path, kind: ServiceKind) -> Result<PathBuf, Fatal> {
    let p = dir.join(kind.binary());
    if p.exists() {
        Ok(p)
    } else {
        Err(Fatal(format!(
            "supervisor: {} not found beside the supervisor ({}); build every binary with `cargo build --release --workspace`",
            kind.binary(),
            dir.display()
        )))
    }
}

fn spawn(dir: &Path, p: &mut Proc) -> Result<(), Fatal> {
    let exe = match &p.binary {
        Some(b) => b.clone(),
        None => binary(dir, p.kind)?,
    };
    let mut args = p.args.clone();
    if p.generation > 1 {
        args.extend(["--generation".to_string(), p.generation.to_string()]);
    }
    if std::mem::take(&mut p.takeover) {
        args.push("--takeover".to_string());
    }
    let mut cmd = Command::new(exe);
    // it stops when the supervisor dies, and its group goes with it
    runtime::signals::dies_with_parent(&mut cmd);
    if let Some(cpus) = &p.cpus {
        runtime::affinity::pin(&mut cmd, cpus);
    }
    match (p.priority, p.lockstep) {
        (Some(prio), _) => runtime::realtime::fifo(&mut cmd, prio),
        (None, true) => runtime::realtime::batch(&mut cmd),
        (None, false) => {}
    }
    let child = cmd
        .args(&args)
        .stdin(Stdio::null())
        .stdout(Stdio::inherit())
        .stderr(Stdio::inherit())
        .spawn()
        .map_err(|e| match p.priority {
            Some(prio) if e.raw_os_error().is_some() => Fatal(runtime::realtime::refusal(
                &format!("supervisor: {}", p.label()),
                prio,
                &e,
            )),
            _ => Fatal(format!("supervisor: cannot start {}: {e}", p.label())),
        })?;
    p.child = Some(child);
    p.state = ProcState::Starting;
    p.started = Instant::now();
    p.restart_at = None;
    p.beat = None;
    Ok(())
}

/// Takes in every heartbeat, ready ones move their process to Running.
fn take_beats(procs: &mut [Proc], beats: &Sub<Heartbeat>) -> Result<(), Fatal> {
    let now = Instant::now();
    while let Some(hb) = beats.receive().map_err(Fatal)? {
        if let Some(p) = procs.iter_mut().find(|p| p.pid() == hb.pid && hb.pid != 0) {
            p.beat = Some(Beat { at: now, hb });
            if p.state == ProcState::Starting {
                p.state = ProcState::Running;
            }
        }
    }
    Ok(())
}

/// Starts the processes `wave` of `procs` at once and waits until each is ready
/// (its first heartbeat); on failure, which one failed and why.
fn start_wave(
    dir: &Path,
    procs: &mut [Proc],
    wave: &[usize],
    beats: &Sub<Heartbeat>,
) -> Result<(), (usize, Fatal)> {
    for &i in wave {
        spawn(dir, &mut procs[i]).map_err(|e| (i, e))?;
    }
    loop {
        take_beats(procs, beats).map_err(|e| (wave[0], e))?;
        let mut ready = true;
        for &i in wave {
            let p = &mut procs[i];
            if p.state == ProcState::Running {
                continue;
            }
            ready = false;
            if let Some(Ok(Some(status))) = p.child.as_mut().map(|c| c.try_wait()) {
                let why = format!(
                    "supervisor: {} exited during start-up ({status})",
                    p.label()
                );
                return Err((i, Fatal(why)));
            }
            if let Some(why) = p.overdue() {
                return Err((i, Fatal(format!("supervisor: {} {why}", p.label()))));
            }
        }
        if ready {
            return Ok(());
        }
        if let Some(sig) = runtime::signals::received() {
            let why = format!(
                "supervisor: interrupted during start-up by {}",
                runtime::signals::name(sig)
            );
            return Err((wave[0], Fatal(why)));
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Kills a process and what it started (its process group), and reaps it.
fn kill_child(c: &mut Child) {
    runtime::signals::kill_group(c.id(), libc::SIGKILL);
    let _ = c.wait();
}

fn kill(p: &mut Proc) {
    if let Some(c) = p.child.as_mut() {
        kill_child(c);
    }
}

/// Asks every running process to stop (SIGTERM to its group, all at once, as a
/// terminal's Ctrl-C would), waits up to 2 s, then kills the rest.
fn terminate(procs: &mut [Proc]) {
    let mut asked = Vec::new();
    for (i, p) in procs.iter_mut().enumerate() {
        if p.alive() {
            runtime::signals::kill_group(p.pid(), libc::SIGTERM);
            asked.push(i);
            if p.state == ProcState::Running || p.state == ProcState::Starting {
                p.state = ProcState::Stopped;
            }
        }
    }
    let until = Instant::now() + Duration::from_secs(2);
    while asked.iter().any(|&i| procs[i].alive()) && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(5));
    }
    for i in asked {
        if procs[i].alive() {
            kill(&mut procs[i]);
        }
    }
}

/// CPU time of a process so far [clock ticks], from /proc.
fn cpu_ticks(pid: u32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // the command name may hold spaces: fields count from the last ')'
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    // utime and stime are fields 14 and 15 of the line, 12 and 13 after the name
    Some(f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?)
}

fn status(dep: &Deployment, procs: &mut [Proc], events: &Events, running: bool) -> Status {
    // SAFETY: sysconf has no preconditions
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as f64;
    let now = Instant::now();
    let processes = procs
        .iter_mut()
        .map(|p| {
            let pid = p.pid();
            let live = matches!(p.state, ProcState::Running | ProcState::Starting);
            if live {
                if let Some(ticks) = cpu_ticks(pid) {
                    let (last, at, _) = p.cpu;
                    let dt = now.duration_since(at).as_secs_f64();
                    if dt > 0.0 && ticks >= last {
                        p.cpu = (ticks, now, 100.0 * (ticks - last) as f64 / hz / dt);
                    } else {
                        p.cpu = (ticks, now, p.cpu.2);
                    }
                }
            }
            let hb = p.beat.map(|b| b.hb);
            ProcStatus {
                label: p.label(),
                service: p.kind.binary().to_string(),
                winch: p.winch,
                pid: if live { pid } else { 0 },
                state: p.state,
                restarts: p.restarts,
                uptime_s: if live {
                    p.started.elapsed().as_secs_f64()
                } else {
                    0.0
                },
                cycle: hb.map(|h| h.cycle).filter(|&c| c != NO_STAMP),
                late: hb.map_or(0, |h| h.late),
                lateness_p99_us: hb.map_or(0.0, |h| h.lateness_p99_us as f64),
                lateness_max_us: hb.map_or(0.0, |h| h.lateness_max_us as f64),
                cpu_percent: if live { p.cpu.2 } else { 0.0 },
                cpu_total_s: p.cpu.0 as f64 / hz,
                force_error_rms: (p.kind == ServiceKind::WinchController)
                    .then(|| hb.map_or(0.0, |h| h.force_error_rms as f64)),
                heartbeat_age_ms: p
                    .beat
                    .map_or(0.0, |b| now.duration_since(b.at).as_secs_f64() * 1e3),
            }
        })
        .collect();
    Status {
        deployment: dep.deployment.name.clone(),
        mode: dep.deployment.mode.as_str().to_string(),
        supervisor_pid: std::process::id(),
        uptime_s: events.t0.elapsed().as_secs_f64(),
        running,
        processes,
        events: events.list.clone(),
        iox_prefix: std::env::var(runtime::ENV_PREFIX).unwrap_or_default(),
        iox_root: std::env::var(runtime::ENV_ROOT).unwrap_or_default(),
    }
}

/// Writes the status file atomically (a reader never sees half a file).
fn write_status(dir: &Path, s: &Status) {
    let tmp = dir.join("status.json.tmp");
    let Ok(text) = serde_json::to_string_pretty(s) else {
        return;
    };
    if std::fs::write(&tmp, text).is_ok() {
        let _ = std::fs::rename(&tmp, dir.join("status.json"));
    }
}

fn run() -> Result<(), Fatal> {
    let args = Args::parse(ServiceKind::Supervisor)?;
    let (dep, _) = Deployment::load(&args.config).map_err(|e| Fatal(format!("supervisor: {e}")))?;
    runtime::init_tracing();
    // Ctrl-C, SIGTERM and SIGHUP end the run; the death of `winch` sends SIGTERM
    runtime::signals::handle_stop_signals().map_err(|e| Fatal(format!("supervisor: {e}")))?;
    let stopping = runtime::signals::received;
    let dir = std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
        .ok_or_else(|| Fatal("supervisor: cannot find its own directory".into()))?;
    let run_dir = std::env::var(runtime::ENV_RUN_DIR).ok().map(PathBuf::from);
    let node = runtime::create_node("supervisor").map_err(|e| Fatal(format!("supervisor: {e}")))?;
    let beats = Sub::<Heartbeat>::new(&node, topic::HEARTBEAT).map_err(Fatal)?;
    let config = args.config.display().to_string();
    let log = args.log.as_ref().map(|p| p.display().to_string());
    // where each process runs
    let allowed = runtime::affinity::allowed().map_err(|e| Fatal(format!("supervisor: {e}")))?;
    let picked = runtime::affinity::pick(&allowed, std::process::id()).unwrap_or(0);
    for (name, cpus) in &dep.supervisor.cpus {
        runtime::affinity::check(&format!("{config}: supervisor.cpus.{name}"), cpus, &allowed)
            .map_err(|e| Fatal(format!("supervisor: {e}")))?;
    }
    let lockstep = dep.deployment.mode == runtime::Mode::Lockstep;
    let mut procs = Vec::new();
    let base = |kind: ServiceKind, winch: Option<usize>, extra: Vec<String>| {
        let mut a = vec!["--config".to_string(), config.clone()];
        if let Some(w) = winch {
            a.extend(["--winch".to_string(), w.to_string()]);
        }
        let bus = extra
            .iter()
            .position(|x| x == "--bus")
            .and_then(|j| extra.get(j + 1).cloned());
        a.extend(extra);
        Proc {
            kind,
            winch,
            bus,
            args: a,
            child: None,
            state: ProcState::Starting,
            started: Instant::now(),
            restart_at: None,
            budget: RestartBudget::new(dep.supervisor.policy(kind)),
            restarts: 0,
            beat: None,
            cpu: (0, Instant::now(), 0.0),
            generation: 1,
            binary: None,
            takeover: false,
            cpus: dep.supervisor.cpus(kind, lockstep, picked),
            priority: dep.realtime.priority(kind, !lockstep),
            lockstep,
        }
    };
    if let Some(l) = &log {
        procs.push(base(
            ServiceKind::Logger,
            None,
            vec!["--log".into(), l.clone()],
        ));
    }
    procs.push(base(ServiceKind::SensorAcq, None, vec![]));
    procs.push(base(ServiceKind::OuterLoop, None, vec![]));
    for kind in [ServiceKind::Estimator, ServiceKind::WinchController] {
        for w in 0..dep.winches() {
            procs.push(base(kind, Some(w), vec![]));
        }
    }
    // a driver per bus (or per winch)
    let per_winch = dep.servo_driver.processes == runtime::DriverProcesses::PerWinch;
    for g in dep.driver_groups() {
        procs.push(match per_winch {
            true => base(ServiceKind::ServoDriver, Some(g.winches[0]), vec![]),
            false => base(ServiceKind::ServoDriver, None, vec!["--bus".into(), g.bus]),
        });
    }
    let fh_extra = log
        .iter()
        .flat_map(|l| ["--log".to_string(), l.clone()])
        .collect();
    procs.push(base(ServiceKind::FakeHardware, None, fh_extra));
    let master = procs.len() - 1;
    let mut events = Events {
        t0: Instant::now(),
        list: Vec::new(),
    };

    let cleaned = runtime::cleanup_dead_nodes().unwrap_or(0);
    if cleaned > 0 {
        tracing::info!("removed {cleaned} dead nodes before start");
    }
    // the start in waves, each once the one before it is ready: everything that
    // only listens before the first tick at once; then the outer loop, which may send
    // a trajectory's targets ahead; then the master
    let outer = procs.iter().position(|p| p.kind == ServiceKind::OuterLoop);
    let first: Vec<usize> = (0..master).filter(|&i| Some(i) != outer).collect();
    let waves = [first, outer.into_iter().collect(), vec![master]];
    for wave in &waves {
        if let Err((i, e)) = start_wave(&dir, &mut procs, wave, &beats) {
            terminate(&mut procs);
            if let Some(d) = &run_dir {
                // the error is the supervisor's last line: the status has it too
                let label = procs[i].label();
                let what =
                    e.0.trim_start_matches(&format!("supervisor: {label}: "))
                        .to_string();
                events.record(label, what);
                write_status(d, &status(&dep, &mut procs, &events, false));
            }
            drop(beats);
            drop(node);
            clean_namespace();
            return Err(e);
        }
    }
    // run: restart what dies or hangs, end when the master has finished
    let total = dep.total_cycles();
    let mut result = Ok(());
    let mut swaps: Vec<swap::Swap> = Vec::new();
    let mut last_status = Instant::now() - STATUS_PERIOD;
    loop {
        if let Some(sig) = stopping() {
            result = Err(Fatal(format!(
                "supervisor: stopped by {}",
                runtime::signals::name(sig)
            )));
            break;
        }
        take_beats(&mut procs, &beats)?;
        let master_done = procs[master].state == ProcState::Finished;
        // a swap ends before the new generation's process is looked at as any other
        swaps.retain_mut(|w| {
            let Some(end) = w.step(&mut procs[w.proc_index]) else {
                return true;
            };
            events.push(w.label.clone(), format!("hot swap: {}", end.message()));
            if let Some(d) = &run_dir {
                let (from, to, pid, took) = (w.from, w.to, w.new_pid, w.took_s());
                answer(
                    d,
                    &w.id,
                    end.ok(),
                    from,
                    to,
                    pid,
                    took,
                    end.message().into(),
                );
            }
            false
        });
        for (i, p) in procs.iter_mut().enumerate() {
            if swaps.iter().any(|w| w.proc_index == i) {
                continue;
            }
            let now = Instant::now();
            match p.state {
                ProcState::Finished | ProcState::Failed | ProcState::Stopped => continue,
                ProcState::Backoff => {
                    if p.restart_at.is_some_and(|t| now >= t) && !master_done {
                        // the dead process's ports and nodes go before its successor
                        let _ = runtime::cleanup_dead_nodes();
                        spawn(&dir, p)?;
                        p.restarts += 1;
                        events.push(p.label(), format!("restarted (pid {})", p.pid()));
                    }
                    continue;
                }
                ProcState::Starting | ProcState::Running => {}
            }
            let exit = p.child.as_mut().and_then(|c| c.try_wait().ok().flatten());
            let (failed, why) = match (exit, p.overdue()) {
                (Some(status), _) => (!status.success(), format!("exited ({status})")),
                (None, Some(why)) => {
                    kill(p);
                    (true, format!("{why}; killed"))
                }
                (None, None) => continue,
            };
            // a logger whose disk is full ends the run: a restart would find it full
            if p.kind == ServiceKind::Logger
                && exit.and_then(|s| s.code()) == Some(i32::from(runtime::EXIT_DISK_FULL))
            {
                p.state = ProcState::Failed;
                events.push(p.label(), format!("{why}: its disk is full; the run ends"));
                result = Err(Fatal(format!(
                    "supervisor: {} found its disk full; the run was ended (every winch to its fail-safe)",
                    p.label()
                )));
                continue;
            }
            let its_work_done = p
                .beat
                .is_some_and(|b| b.hb.cycle != NO_STAMP && b.hb.cycle + 1 >= total);
            if !failed && (its_work_done || master_done) {
                p.state = ProcState::Finished;
                continue;
            }
            let uptime = p.started.elapsed().as_secs_f64();
            let t = events.t0.elapsed().as_secs_f64();
            match p.budget.on_exit(t, uptime, failed) {
                Decision::Finished => p.state = ProcState::Finished,
                Decision::RestartAfter(s) => {
                    p.state = ProcState::Backoff;
                    p.restart_at = Some(now + Duration::from_secs_f64(s));
                    events.push(p.label(), format!("{why}; restart in {:.0} ms", s * 1e3));
                }
                Decision::GiveUp(reason) => {
                    p.state = ProcState::Failed;
                    events.push(p.label(), format!("{why}; not restarted: {reason}"));
                    result = Err(Fatal(format!(
                        "supervisor: {} {why}; not restarted: {reason}",
                        p.label()
                    )));
                }
            }
        }
        if let Some(d) = &run_dir {
            for (id, req) in take_requests(d) {
                let busy: Vec<usize> = swaps.iter().map(|w| w.proc_index).collect();
                match swap::start(&dir, &node, &mut procs, &busy, id.clone(), &req) {
                    Ok(w) => {
                        events.push(
                            w.label.clone(),
                            format!(
                                "hot swap: generation {} started (pid {}) beside generation {}",
                                w.to, w.new_pid, w.from
                            ),
                        );
                        swaps.push(w);
                    }
                    Err(message) => answer(d, &id, false, 0, 0, 0, 0.0, message),
                }
            }
            if last_status.elapsed() >= STATUS_PERIOD {
                write_status(d, &status(&dep, &mut procs, &events, true));
                last_status = Instant::now();
            }
        }
        if result.is_err() || procs[master].state == ProcState::Finished {
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    // the others end on their own after the last cycle: give them a moment (a run
    // that failed or was stopped ends at once)
    let until = Instant::now() + Duration::from_secs(if result.is_ok() { 5 } else { 0 });
    while Instant::now() < until && procs.iter_mut().any(|p| p.alive()) {
        std::thread::sleep(Duration::from_millis(10));
    }
    terminate(&mut procs);
    for w in swaps {
        if let Some(d) = &run_dir {
            let message = "the run ended during the swap".to_string();
            answer(d, &w.id, false, w.from, w.to, w.new_pid, 0.0, message);
        }
        w.abandon();
    }
    for p in procs.iter_mut() {
        if matches!(p.state, ProcState::Running | ProcState::Starting) {
            p.state = ProcState::Finished;
        }
    }
    if let Some(d) = &run_dir {
        write_status(d, &status(&dep, &mut procs, &events, false));
    }
    drop(beats);
    drop(node);
    clean_namespace();
    result
}

/// Swap requests waiting in the run directory (each taken once).
fn take_requests(run_dir: &Path) -> Vec<(String, SwapRequest)> {
    let dir = run_dir.join("requests");
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for e in entries.filter_map(Result::ok) {
        let p = e.path();
        let Some(name) = p.file_name().and_then(|n| n.to_str()) else {
            continue;
        };
        let Some(id) = name.strip_suffix(".request.json") else {
            continue;
        };
        let taken = dir.join(format!("{id}.taken.json"));
        if std::fs::rename(&p, &taken).is_err() {
            continue;
        }
        match std::fs::read_to_string(&taken)
            .map_err(|e| e.to_string())
            .and_then(|t| serde_json::from_str::<SwapRequest>(&t).map_err(|e| e.to_string()))
        {
            Ok(r) => out.push((id.to_string(), r)),
            Err(e) => answer(
                run_dir,
                id,
                false,
                0,
                0,
                0,
                0.0,
                format!("bad request: {e}"),
            ),
        }
    }
    out
}

/// Writes the answer to request `id`.
#[allow(clippy::too_many_arguments)]
fn answer(
    run_dir: &Path,
    id: &str,
    ok: bool,
    from: u64,
    to: u64,
    pid: u32,
    took_s: f64,
    message: String,
) {
    let r = SwapResult {
        ok,
        from_generation: from,
        to_generation: to,
        pid,
        took_s,
        message,
    };
    let dir = run_dir.join("requests");
    let tmp = dir.join(format!("{id}.result.tmp"));
    if let Ok(text) = serde_json::to_string_pretty(&r) {
        if std::fs::write(&tmp, text).is_ok() {
            let _ = std::fs::rename(&tmp, dir.join(format!("{id}.result.json")));
        }
    }
}

/// The supervisor's last act: what the deployment's processes left in shared memory.
fn clean_namespace() {
    let _ = runtime::cleanup_dead_nodes();
    if let Err(e) = runtime::remove_domain_leftovers() {
        tracing::warn!("{e}");
    }
}
