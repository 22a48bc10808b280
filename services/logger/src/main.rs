//! logger: subscribes to every topic and writes the run log. A cycle is written, in
//! a fixed order (topic, then winch), once its truth record is in: the master sends
//! that last, after every other message of the cycle was sent; the logger reads the
//! truth records first, then the rest. Nobody else depends on the logger but the
//! lockstep master, which lets it fall behind a bounded window; it polls every few
//! milliseconds rather than being woken.

use msgs::{
    topic, DriveState, EstimateMsg, ForceCmd, LogAck, LogEntry, Sensor, ServiceKind, ServoCmd,
    Tick, TruthMsg,
};
use record::{LogHeader, LogWriter, ServiceVersion};
use runtime::{Fatal, Mode, Service};
use std::collections::BTreeMap;
use std::time::Duration;

/// How often the logger takes in what was published. The subscribers' buffers
/// (`runtime::ports::BUFFER` samples) and the master's window (it lets the logger fall
/// this far behind in lockstep) hold several polls' worth of the fastest lockstep run.
const POLL: Duration = Duration::from_millis(5);

fn main() -> std::process::ExitCode {
    runtime::main_of(run)
}

fn run() -> Result<(), Fatal> {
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
    // a restarted logger starts a new segment beside the old file
    let (path, segment) = next_segment(&path);
    header.segment = segment;
    let mut log = LogWriter::create(&path, &header).map_err(|e| Fatal(format!("{name}: {e}")))?;

    let n = svc.deployment.winches();
    let ticks = svc.subscriber::<Tick>(topic::TICK)?;
    let w = |leaf: &str, i: usize| topic::winch(i, leaf);
    let sensors: Vec<_> = (0..n)
        .map(|i| svc.subscriber::<Sensor>(&w(topic::SENSOR, i)))
        .collect::<Result<_, _>>()?;
    let forces: Vec<_> = (0..n)
        .map(|i| svc.subscriber::<ForceCmd>(&w(topic::FORCE_CMD, i)))
        .collect::<Result<_, _>>()?;
    let estimates: Vec<_> = (0..n)
        .map(|i| svc.subscriber::<EstimateMsg>(&w(topic::ESTIMATE, i)))
        .collect::<Result<_, _>>()?;
    let cmds: Vec<_> = (0..n)
        .map(|i| svc.subscriber::<ServoCmd>(&w(topic::SERVO_CMD, i)))
        .collect::<Result<_, _>>()?;
    let motion = match svc.deployment.has_platform() {
        true => Some(svc.subscriber::<msgs::MotionMsg>(topic::MOTION)?),
        false => None,
    };
    let states: Vec<_> = (0..n)
        .map(|i| svc.subscriber::<DriveState>(&w(topic::SERVO_STATE, i)))
        .collect::<Result<_, _>>()?;
    let truths: Vec<_> = (0..n)
        .map(|i| svc.subscriber::<TruthMsg>(&w(topic::TRUTH, i)))
        .collect::<Result<_, _>>()?;
    let ack = svc.publisher::<LogAck>(topic::LOG_ACK)?;

    let mut pending: BTreeMap<(u64, u8, u8), LogEntry> = BTreeMap::new();
    let mut truth_seen: Vec<Option<u64>> = vec![None; n];
    let mut complete: Option<u64> = None;
    let mut written: Option<u64> = None;
    svc.beat(msgs::NO_STAMP, 0);
    while !svc.stopping() && written.is_none_or(|w| w < last_cycle) {
        // the logger polls: nobody waits for it to be woken, and a wake-up for every
        // message (or cycle) would cost the processes that do
        svc.pause(POLL);
        let err = |e: String| Fatal(format!("{name}: {e}"));
        // truth first: every other message of a cycle with truth was sent before it;
        // a cycle is complete when every winch's truth of it is here
        for (i, s) in truths.iter().enumerate() {
            while let Some(m) = s.receive().map_err(err)? {
                truth_seen[i] = truth_seen[i].max(Some(m.stamp));
                insert(&mut pending, LogEntry::Truth(i as u8, m));
            }
        }
        let newest_truth = truth_seen.iter().copied().min().flatten();
        while let Some(m) = ticks.receive().map_err(err)? {
            insert(&mut pending, LogEntry::Tick(m));
        }
        if let Some(sub) = &motion {
            while let Some(m) = sub.receive().map_err(err)? {
                insert(&mut pending, LogEntry::Motion(m));
            }
        }
        for i in 0..n {
            let b = i as u8;
            while let Some(m) = sensors[i].receive().map_err(err)? {
                insert(&mut pending, LogEntry::Sensor(b, m));
            }
            while let Some(m) = forces[i].receive().map_err(err)? {
                insert(&mut pending, LogEntry::ForceCmd(b, m));
            }
            while let Some(m) = estimates[i].receive().map_err(err)? {
                insert(&mut pending, LogEntry::Estimate(b, m));
            }
            while let Some(m) = cmds[i].receive().map_err(err)? {
                insert(&mut pending, LogEntry::ServoCmd(b, m));
            }
            while let Some(m) = states[i].receive().map_err(err)? {
                insert(&mut pending, LogEntry::ServoState(b, m));
            }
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
                .map_err(|e| Fatal(format!("{name}: {e}")))?;
        }
        pending = rest;
        log.flush().map_err(|e| Fatal(format!("{name}: {e}")))?;
        written = Some(upto);
        ack.send(&LogAck { stamp: upto }).map_err(err)?;
        svc.done(upto, 0);
    }
    // whatever is left (a partial last cycle after a stop)
    for entry in pending.values() {
        log.append(entry)
            .map_err(|e| Fatal(format!("{name}: {e}")))?;
    }
    log.flush().map_err(|e| Fatal(format!("{name}: {e}")))?;
    Ok(())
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

/// The first segment file of the run that does not exist yet, with its number.
fn next_segment(path: &std::path::Path) -> (std::path::PathBuf, u32) {
    let seg = record::runlog::segment_paths(path).len() as u32;
    (record::runlog::segment_path(path, seg), seg)
}
