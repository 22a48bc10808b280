//! A hot swap is a transaction. The new generation of an estimator runs beside the old
//! one, which serves until the new one has taken over (the controller used it, and the
//! old one exited: commit). A new generation that exits, falls silent, or has not
//! taken over within [`DEADLINE`] (it never caught up) is killed with its process
//! group, the old one is its process again and is told to carry on (`ABORT`), and the
//! request is answered with the reason (rollback).

use crate::{kill_child, spawn, Proc};
use msgs::{topic, ServiceKind, SwapMsg};
use runtime::supervision::{ProcState, SwapRequest};
use runtime::Pub;
use std::path::{Path, PathBuf};
use std::process::Child;
use std::time::{Duration, Instant};

/// How long a new generation has to take over.
pub const DEADLINE: Duration = Duration::from_secs(10);

/// A swap under way.
pub struct Swap {
    /// The request it answers.
    pub id: String,
    /// The process (index in the supervisor's list) that runs the new generation.
    pub proc_index: usize,
    /// Its label.
    pub label: String,
    /// The old generation (taken back into its process on a rollback).
    old: Option<Child>,
    old_binary: Option<PathBuf>,
    since: Instant,
    /// The generation that served.
    pub from: u64,
    /// The generation taking over.
    pub to: u64,
    /// The new generation's pid.
    pub new_pid: u32,
    /// Tells the old generation that the swap is off.
    abort: Pub<SwapMsg>,
}

/// How a swap ended.
pub enum End {
    /// The new generation took over and the old one exited.
    Committed(String),
    /// The old generation ended badly; the new one serves.
    OldFailed(String),
    /// The new generation was given up; the old one serves on.
    RolledBack(String),
}

impl End {
    /// Whether the swap did what was asked.
    pub fn ok(&self) -> bool {
        matches!(self, End::Committed(_))
    }

    /// The one line that says how it ended.
    pub fn message(&self) -> &str {
        match self {
            End::Committed(m) | End::OldFailed(m) | End::RolledBack(m) => m,
        }
    }
}

/// Starts the next generation of a running estimator beside it.
pub fn start(
    dir: &Path,
    node: &runtime::IpcNode,
    procs: &mut [Proc],
    busy: &[usize],
    id: String,
    req: &SwapRequest,
) -> Result<Swap, String> {
    if req.service != ServiceKind::Estimator.binary() {
        return Err(format!(
            "service `{}`: only the estimator can be swapped while it runs",
            req.service
        ));
    }
    let Some(proc_index) = procs
        .iter()
        .position(|p| p.kind == ServiceKind::Estimator && p.winch == Some(req.winch))
    else {
        return Err(format!(
            "the deployment has no estimator for winch {}",
            req.winch
        ));
    };
    let p = &mut procs[proc_index];
    if busy.contains(&proc_index) {
        return Err(format!("a swap of {} is under way", p.label()));
    }
    if p.state != ProcState::Running {
        return Err(format!("{} is not running ({:?})", p.label(), p.state));
    }
    let binary = match &req.binary {
        Some(b) => {
            let b = PathBuf::from(b);
            if !b.is_file() {
                return Err(format!("--binary {}: no such file", b.display()));
            }
            Some(b)
        }
        None => p.binary.clone(),
    };
    let abort = Pub::<SwapMsg>::new(node, &topic::winch(req.winch, topic::ESTIMATOR_SWAP))?;
    let Some(old) = p.child.take() else {
        return Err(format!("{} has no process", p.label()));
    };
    let from = p.generation;
    let old_binary = std::mem::replace(&mut p.binary, binary);
    p.generation += 1;
    p.takeover = true;
    if let Err(e) = spawn(dir, p) {
        // the old generation goes on
        p.generation = from;
        p.binary = old_binary;
        p.takeover = false;
        p.child = Some(old);
        p.state = ProcState::Running;
        return Err(e.to_string());
    }
    Ok(Swap {
        id,
        proc_index,
        label: p.label(),
        old: Some(old),
        old_binary,
        since: Instant::now(),
        from,
        to: p.generation,
        new_pid: p.pid(),
        abort,
    })
}

impl Swap {
    /// Seconds since the swap began.
    pub fn took_s(&self) -> f64 {
        self.since.elapsed().as_secs_f64()
    }

    /// Where the swap stands (`None`: under way). On a rollback the old generation is
    /// `p`'s process again.
    pub fn step(&mut self, p: &mut Proc) -> Option<End> {
        let old = self.old.as_mut()?;
        if let Some(st) = old.try_wait().ok().flatten() {
            return Some(match st.success() {
                true => End::Committed(format!(
                    "generation {} took over; generation {} exited",
                    self.to, self.from
                )),
                false => End::OldFailed(format!(
                    "generation {} ended badly ({st}); generation {} serves",
                    self.from, self.to
                )),
            });
        }
        let why = self.new_gone(p)?;
        self.roll_back(p);
        Some(End::RolledBack(format!(
            "generation {} {why}; killed; generation {} serves on",
            self.to, self.from
        )))
    }

    /// Why the new generation is to be given up, if it is.
    fn new_gone(&self, p: &mut Proc) -> Option<String> {
        if let Some(st) = p.child.as_mut().and_then(|c| c.try_wait().ok().flatten()) {
            return Some(format!("exited ({st}) before it took over"));
        }
        if let Some(why) = p.overdue() {
            return Some(why);
        }
        if self.since.elapsed() > DEADLINE {
            return Some(format!(
                "did not take over within {} s (it did not catch up)",
                DEADLINE.as_secs()
            ));
        }
        None
    }

    /// The old generation is the process again, and carries on.
    fn roll_back(&mut self, p: &mut Proc) {
        if let Some(mut c) = p.child.take() {
            kill_child(&mut c);
        }
        // what the new one may have started itself (a wrapper's children)
        runtime::signals::kill_group(self.new_pid, libc::SIGKILL);
        p.child = self.old.take();
        p.generation = self.from;
        p.binary = self.old_binary.take();
        p.state = ProcState::Running;
        p.started = Instant::now();
        p.beat = None;
        let _ = self
            .abort
            .send(&SwapMsg::new(SwapMsg::ABORT, 0, self.from, self.to));
    }

    /// The run ends during the swap: the old generation goes.
    pub fn abandon(mut self) {
        if let Some(c) = self.old.as_mut() {
            kill_child(c);
        }
    }
}
