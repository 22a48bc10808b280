//! logger: subscribes to every topic and writes the run log. A cycle is written, in
//! a fixed order (topic, then winch), once its truth record is in: the master sends
//! that last, after every other message of the cycle was sent; the logger reads the
//! truth records first, then the rest. Nobody else depends on the logger but the
//! lockstep master, which lets it fall behind a bounded window; it polls every few
//! milliseconds rather than being woken.

use msgs::{
    topic, DriveState, DroppedMsg, EstimateMsg, ForceCmd, LogAck, LogEntry, MotionMsg, Sensor,
    ServiceKind, ServoCmd, TruthMsg,
};
use record::{LogHeader, LogWriter, ServiceVersion};
use runtime::{Fatal, Mode, Service};
use std::collections::BTreeMap;
use std::time::Duration;

/// How often the logger takes in what was published: it wakes at most 100 times a
/// second, whatever the rate (its queues are sized from the rate, [`queue_len`]).
const POLL: Duration = Duration::from_millis(10);

fn main() -> std::process::ExitCode {
    let mut disk_full = false;
    let code = runtime::main_of(|| run(&mut disk_full));
    match disk_full {
        true => std::process::ExitCode::from(runtime::EXIT_DISK_FULL),
        false => code,
    }
}

/// The one line of a failed write; a full disk says what the file holds (read back:
/// a batch cut by the full disk is in it up to its last whole frame) and sets
/// `disk_full` (the exit code that ends the run instead of a restart).
fn write_failed(e: record::RecordError, file: &std::path::Path, disk_full: &mut bool) -> Fatal {
    if !e.is_disk_full() {
        return Fatal(format!("logger: {e}"));
    }
    *disk_full = true;
    let mut span: Option<(u64, u64, f64)> = None;
    if let Ok(r) = record::LogReader::open(file) {
        for f in r.frames::<LogEntry>().flatten() {
            if let LogEntry::Tick(t) = f.value {
                let first = span.map_or(t.stamp, |s| s.0.min(t.stamp));
                if span.is_none_or(|s| t.stamp >= s.1) {
                    span = Some((first, t.stamp, t.t));
                }
            }
        }
    }
    let held = match span {
        Some((a, b, t)) => format!(
            "the log is saved up to cycle {b} (t = {t:.3} s; this file holds cycles {a}..={b}, the last maybe in part), readable and exportable"
        ),
        None => "this file holds no cycle".to_string(),
    };
    Fatal(format!(
        "logger: {e}: the disk is full: {held}; the run ends (a new logger would find the disk full too)"
    ))
}

fn run(disk_full: &mut bool) -> Result<(), Fatal> {
    let mut svc = Service::start(ServiceKind::Logger)?;
    let name = "logger";
    let path = svc.args.log.clone().ok_or_else(|| {
        Fatal(format!(
            "{name}: missing --log FILE (where to write the run log)"
        ))
    })?;
    let dep = &svc.deployment.deployment;
    let last_cycle = svc.deployment.total_cycles().saturating_sub(1);
    let mut header = LogHeader::new(&svc.deployment_text, &dep.name, dep.seed, dep.mode.as_str());
    let version = env!("CARGO_PKG_VERSION");
    header.services = ServiceKind::ALL
        .iter()
        .map(|k| ServiceVersion {
            name: k.binary().to_string(),
            version: version.to_string(),
        })
        .collect();
    if dep.mode == Mode::Realtime {
        header.wall_clock_unix_ms = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_millis() as u64);
    }
    // the first logger of a run writes segment 0 (into the file `winch up` reserved);
    // a restarted one the next segment beside it, with the run's identity
    let (path, segment, run) =
        record::runlog::next_segment(&path, &header).map_err(|e| Fatal(format!("{name}: {e}")))?;
    header.segment = segment;
    let mut log = match run {
        Some(run) => {
            header.run = run;
            LogWriter::create(&path, &header)
        }
        None => {
            // lockstep: the log is a function of the deployment and seed, byte for
            // byte; realtime: this start's wall clock and pid make the run unique
            let nonce = match dep.mode {
                Mode::Lockstep => 0,
                Mode::Realtime => header.wall_clock_unix_ms ^ (u64::from(std::process::id()) << 44),
            };
            header.identify(nonce);
            LogWriter::create_or_fill(&path, &header)
        }
    }
    .map_err(|e| write_failed(e, &path, disk_full))?;
    // the header reaches the file now: a full disk shows before the first cycle
    log.flush().map_err(|e| write_failed(e, &path, disk_full))?;

    let n = svc.deployment.winches();
    // each queue holds several polls of the run's rate (a lockstep run: the
    // master's window, which it never lets the logger fall behind by)
    let buffer = queue_len(dep.mode, dep.rate_hz);
    let w = |i: usize, leaf: &str| topic::winch(i, leaf);
    let ticks = Tap::new(&svc, buffer, topic::TICK.to_string())?;
    let sensors: Vec<Tap<Sensor>> = (0..n)
        .map(|i| Tap::new(&svc, buffer, w(i, topic::SENSOR)))
        .collect::<Result<_, _>>()?;
    let forces: Vec<Tap<ForceCmd>> = (0..n)
        .map(|i| Tap::new(&svc, buffer, w(i, topic::FORCE_CMD)))
        .collect::<Result<_, _>>()?;
    let estimates: Vec<Tap<EstimateMsg>> = (0..n)
        .map(|i| Tap::new(&svc, buffer, w(i, topic::ESTIMATE)))
        .collect::<Result<_, _>>()?;
    let cmds: Vec<Tap<ServoCmd>> = (0..n)
        .map(|i| Tap::new(&svc, buffer, w(i, topic::SERVO_CMD)))
        .collect::<Result<_, _>>()?;
    let motion: Option<Tap<MotionMsg>> = match svc.deployment.has_platform() {
        true => Some(Tap::new(&svc, buffer, topic::MOTION.to_string())?),
        false => None,
    };
    let states: Vec<Tap<DriveState>> = (0..n)
        .map(|i| Tap::new(&svc, buffer, w(i, topic::SERVO_STATE)))
        .collect::<Result<_, _>>()?;
    let truths: Vec<Tap<TruthMsg>> = (0..n)
        .map(|i| Tap::new(&svc, buffer, w(i, topic::TRUTH)))
        .collect::<Result<_, _>>()?;
    let ack = svc.publisher::<LogAck>(topic::LOG_ACK)?;

    let mut pending: BTreeMap<(u64, u8, u8), LogEntry> = BTreeMap::new();
    let mut truth_seen: Vec<Option<u64>> = vec![None; n];
    let mut complete: Option<u64> = None;
    let mut written: Option<u64> = None;
    let mut lost = 0u64;
    svc.beat(msgs::NO_STAMP, 0);
    while !svc.stopping() && written.is_none_or(|w| w < last_cycle) {
        // the logger polls: nobody waits for it to be woken, and a wake-up for every
        // message (or cycle) would cost the processes that do
        svc.pause(POLL);
        let mut gaps: Vec<DroppedMsg> = Vec::new();
        // truth first: every other message of a cycle with truth was sent before it;
        // a cycle is complete when every winch's truth of it is here
        for (i, t) in truths.iter().enumerate() {
            t.drain(&mut gaps, (6, i as u8), |m| {
                truth_seen[i] = truth_seen[i].max(Some(m.stamp));
                insert(&mut pending, LogEntry::Truth(i as u8, m));
            })?;
        }
        let newest_truth = truth_seen.iter().copied().min().flatten();
        ticks.drain(&mut gaps, (0, 0), |m| {
            insert(&mut pending, LogEntry::Tick(m))
        })?;
        if let Some(t) = &motion {
            t.drain(&mut gaps, (7, 0), |m| {
                insert(&mut pending, LogEntry::Motion(m))
            })?;
        }
        for i in 0..n {
            let b = i as u8;
            sensors[i].drain(&mut gaps, (1, b), |m| {
                insert(&mut pending, LogEntry::Sensor(b, m))
            })?;
            forces[i].drain(&mut gaps, (2, b), |m| {
                insert(&mut pending, LogEntry::ForceCmd(b, m))
            })?;
            estimates[i].drain(&mut gaps, (3, b), |m| {
                insert(&mut pending, LogEntry::Estimate(b, m))
            })?;
            cmds[i].drain(&mut gaps, (4, b), |m| {
                insert(&mut pending, LogEntry::ServoCmd(b, m))
            })?;
            states[i].drain(&mut gaps, (5, b), |m| {
                insert(&mut pending, LogEntry::ServoState(b, m))
            })?;
        }
        for mut g in gaps {
            lost += g.count;
            g.stamp = written.map_or(0, |w| w + 1);
            tracing::error!(
                "at least {} samples of topic {} (winch {}) came faster than the logger took them; the log misses them",
                g.count, g.topic, g.winch
            );
            insert(&mut pending, LogEntry::Dropped(g));
        }
        if let Some(t) = newest_truth {
            complete = complete.max(Some(t));
        }
        let Some(upto) = complete else { continue };
        if written.is_some_and(|w| w >= upto) {
            continue;
        }
        let rest = pending.split_off(&(upto + 1, 0, 0));
        for entry in pending.values() {
            log.append(entry)
                .map_err(|e| write_failed(e, &path, disk_full))?;
        }
        pending = rest;
        log.flush().map_err(|e| write_failed(e, &path, disk_full))?;
        written = Some(upto);
        ack.send(&LogAck { stamp: upto })
            .map_err(|e| Fatal(format!("{name}: {e}")))?;
        svc.done(upto, lost);
    }
    // whatever is left (a partial last cycle after a stop)
    for entry in pending.values() {
        log.append(entry)
            .map_err(|e| write_failed(e, &path, disk_full))?;
    }
    log.flush().map_err(|e| write_failed(e, &path, disk_full))?;
    if lost > 0 {
        tracing::error!("{lost} samples were lost: the log is incomplete");
    }
    Ok(())
}

/// The queue of each of the logger's subscribers, from the run's rate and the
/// logger's batch: four polls' worth, and room besides for the largest burst a
/// publisher makes (a restarted or hot-swapped estimator publishes its backlog at
/// once, up to `runtime::inbox::BACKLOG` estimates; a lockstep master lets the logger fall its
/// window of 256 cycles behind) — in practice the most a queue can have.
fn queue_len(mode: Mode, rate_hz: f64) -> usize {
    let polls = (4.0 * rate_hz * POLL.as_secs_f64()).ceil() as usize;
    let burst = match mode {
        Mode::Realtime => runtime::inbox::BACKLOG,
        Mode::Lockstep => runtime::ports::BUFFER,
    };
    (polls + burst).min(runtime::ports::BUFFER)
}

/// One of the logger's subscribers and the stamp it last took.
struct Tap<T: runtime::ports::Payload> {
    sub: runtime::Sub<T>,
    last: std::cell::Cell<Option<u64>>,
}

impl<T: runtime::ports::Payload + msgs::Stamped> Tap<T> {
    fn new(svc: &Service, buffer: usize, topic: String) -> Result<Self, Fatal> {
        Ok(Tap {
            sub: svc.subscriber_with_buffer::<T>(&topic, buffer)?,
            last: std::cell::Cell::new(None),
        })
    }

    /// Takes every sample in. A read that finds the queue full may have lost the
    /// oldest: the gap in the stamps since the last one taken is counted in `gaps`.
    fn drain(
        &self,
        gaps: &mut Vec<DroppedMsg>,
        (topic, winch): (u8, u8),
        mut take: impl FnMut(T),
    ) -> Result<(), Fatal> {
        let prev = self.last.get();
        let mut n = 0;
        let mut first = None;
        while let Some(m) = self
            .sub
            .receive()
            .map_err(|e| Fatal(format!("logger: {e}")))?
        {
            n += 1;
            first.get_or_insert(m.stamp());
            self.last.set(Some(
                self.last.get().map_or(m.stamp(), |l| l.max(m.stamp())),
            ));
            take(m);
        }
        if n >= self.sub.buffer() {
            if let (Some(p), Some(f)) = (prev, first) {
                if f > p + 1 {
                    gaps.push(DroppedMsg {
                        stamp: 0,
                        topic,
                        winch,
                        count: f - p - 1,
                    });
                }
            }
        }
        Ok(())
    }
}

fn insert(pending: &mut BTreeMap<(u64, u8, u8), LogEntry>, e: LogEntry) {
    // during a hot swap two estimator generations publish the same cycle: the log
    // keeps the newer one's, the one the controller uses
    if let (LogEntry::Estimate(_, new), Some(LogEntry::Estimate(_, old))) =
        (&e, pending.get(&e.order_key()))
    {
        if old.generation > new.generation {
            return;
        }
    }
    pending.insert(e.order_key(), e);
}
