//! supervisor: starts the deployment's processes in order, each once the one before it
//! is ready (its first heartbeat), restarts one that dies unexpectedly (cleaning its
//! stale iceoryx2 resources first), and stops them in reverse order when the run ends
//! or on Ctrl-C.
//!
//! `supervisor --config FILE [--log FILE]`; exits 0 when the master (fake-hardware)
//! completed the run.

use msgs::{topic, Heartbeat, ServiceKind, NO_STAMP};
use runtime::{Args, Deployment, Fatal, Sub};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How long a process may take to send its first heartbeat.
const STARTUP_TIMEOUT: Duration = Duration::from_secs(15);
/// How often one process may be restarted in a run.
const MAX_RESTARTS: u32 = 3;

fn main() -> std::process::ExitCode {
    runtime::main_of(run)
}

/// One process of the deployment.
struct Proc {
    kind: ServiceKind,
    winch: Option<usize>,
    args: Vec<String>,
    child: Option<Child>,
    restarts: u32,
    finished: bool,
}

impl Proc {
    fn label(&self) -> String {
        match self.winch {
            Some(w) => format!("{}[{w}]", self.kind.binary()),
            None => self.kind.binary().to_string(),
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
    let child = Command::new(binary(dir, p.kind)?)
        .args(&p.args)
        .stdin(Stdio::null())
        .stdout(Stdio::inherit())
        .stderr(Stdio::inherit())
        .spawn()
        .map_err(|e| Fatal(format!("supervisor: cannot start {}: {e}", p.label())))?;
    p.child = Some(child);
    Ok(())
}

/// Waits until `p` reports ready (a heartbeat with no cycle yet) or fails.
fn await_ready(p: &mut Proc, beats: &Sub<Heartbeat>, stop: &AtomicBool) -> Result<(), Fatal> {
    let until = Instant::now() + STARTUP_TIMEOUT;
    let pid = p.child.as_ref().map_or(0, |c| c.id());
    loop {
        while let Some(b) = beats.receive().map_err(Fatal)? {
            if b.pid == pid && b.cycle == NO_STAMP {
                return Ok(());
            }
        }
        if let Some(c) = p.child.as_mut() {
            if let Ok(Some(status)) = c.try_wait() {
                return Err(Fatal(format!(
                    "supervisor: {} exited during start-up ({status})",
                    p.label()
                )));
            }
        }
        if Instant::now() > until {
            return Err(Fatal(format!(
                "supervisor: {} sent no heartbeat within {} s of starting",
                p.label(),
                STARTUP_TIMEOUT.as_secs()
            )));
        }
        if stop.load(Ordering::SeqCst) {
            return Err(Fatal("supervisor: interrupted during start-up".into()));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn terminate(procs: &mut [Proc]) {
    for p in procs.iter_mut().rev() {
        if let Some(c) = p.child.as_mut() {
            if matches!(c.try_wait(), Ok(None)) {
                // SAFETY: signalling our own child by pid
                unsafe {
                    libc::kill(c.id() as i32, libc::SIGTERM);
                }
                let until = Instant::now() + Duration::from_secs(2);
                while matches!(c.try_wait(), Ok(None)) && Instant::now() < until {
                    std::thread::sleep(Duration::from_millis(5));
                }
                if matches!(c.try_wait(), Ok(None)) {
                    let _ = c.kill();
                    let _ = c.wait();
                }
            }
        }
    }
}

fn run() -> Result<(), Fatal> {
    let args = Args::parse(ServiceKind::Supervisor)?;
    let (dep, _) = Deployment::load(&args.config).map_err(|e| Fatal(format!("supervisor: {e}")))?;
    runtime::init_tracing();
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        ctrlc::set_handler(move || stop.store(true, Ordering::SeqCst))
            .map_err(|e| Fatal(format!("supervisor: cannot handle Ctrl-C: {e}")))?;
    }
    let dir = std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
        .ok_or_else(|| Fatal("supervisor: cannot find its own directory".into()))?;
    let node = runtime::create_node("supervisor").map_err(|e| Fatal(format!("supervisor: {e}")))?;
    let beats = Sub::<Heartbeat>::new(&node, topic::HEARTBEAT).map_err(Fatal)?;
    let config = args.config.display().to_string();
    let log = args.log.as_ref().map(|p| p.display().to_string());
    let mut procs = Vec::new();
    let base = |kind, winch: Option<usize>, extra: Vec<String>| {
        let mut a = vec!["--config".to_string(), config.clone()];
        if let Some(w) = winch {
            a.extend(["--winch".to_string(), w.to_string()]);
        }
        a.extend(extra);
        Proc {
            kind,
            winch,
            args: a,
            child: None,
            restarts: 0,
            finished: false,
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
    for kind in [
        ServiceKind::Estimator,
        ServiceKind::WinchController,
        ServiceKind::ServoDriver,
    ] {
        for w in 0..dep.winches() {
            procs.push(base(kind, Some(w), vec![]));
        }
    }
    let fh_extra = log
        .iter()
        .flat_map(|l| ["--log".to_string(), l.clone()])
        .collect();
    procs.push(base(ServiceKind::FakeHardware, None, fh_extra));

    let cleaned = runtime::cleanup_dead_nodes().unwrap_or(0);
    if cleaned > 0 {
        tracing::info!("removed {cleaned} dead nodes before start");
    }
    for i in 0..procs.len() {
        let started = spawn(&dir, &mut procs[i]).and_then(|_| {
            let (p, beats, stop) = (&mut procs[i], &beats, &stop);
            await_ready(p, beats, stop)
        });
        if let Err(e) = started {
            terminate(&mut procs);
            return Err(e);
        }
    }
    // run: restart what dies, end when the master has finished
    let master = procs.len() - 1;
    let mut result = Ok(());
    loop {
        if stop.load(Ordering::SeqCst) {
            result = Err(Fatal("supervisor: stopped by Ctrl-C".into()));
            break;
        }
        while beats.receive().map_err(Fatal)?.is_some() {}
        for (i, p) in procs.iter_mut().enumerate() {
            if p.finished {
                continue;
            }
            let Some(c) = p.child.as_mut() else { continue };
            let Ok(Some(status)) = c.try_wait() else {
                continue;
            };
            if status.success() {
                p.finished = true;
                continue;
            }
            if i == master || p.restarts >= MAX_RESTARTS {
                result = Err(Fatal(format!(
                    "supervisor: {} failed ({status}) after {} restarts",
                    p.label(),
                    p.restarts
                )));
                break;
            }
            p.restarts += 1;
            tracing::warn!("{} exited ({status}); restarting", p.label());
            let _ = runtime::cleanup_dead_nodes();
            spawn(&dir, p)?;
        }
        if result.is_err() || procs[master].finished {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    // the others end on their own after the last cycle; give them a moment
    let until = Instant::now() + Duration::from_secs(5);
    while Instant::now() < until
        && procs.iter_mut().any(|p| {
            p.child
                .as_mut()
                .is_some_and(|c| matches!(c.try_wait(), Ok(None)))
        })
    {
        std::thread::sleep(Duration::from_millis(10));
    }
    terminate(&mut procs);
    drop(beats);
    drop(node);
    let _ = runtime::cleanup_dead_nodes();
    if let Err(e) = runtime::remove_domain_leftovers() {
        tracing::warn!("{e}");
    }
    result
}
