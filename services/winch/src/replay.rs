//! `winch replay FILE --check`: re-runs the recorded estimator and controller inputs
//! through real estimator and controller processes and compares every output with
//! the recorded one, bit for bit. Each recorded output names the stamps it consumed;
//! the replay hands each process exactly those (a plan per cycle), so realtime logs
//! replay as exactly as lockstep ones.

use msgs::{topic, EstimateMsg, FieldDiff, ForceCmd, Heartbeat, LogEntry, Plan, Sensor, ServoCmd};
use record::runlog;
use runtime::{Inputs, Pub, Sub};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Options of `winch replay`.
#[derive(clap::Args)]
pub struct ReplayArgs {
    /// The run log.
    pub file: PathBuf,
    /// Compare every estimator and controller output with the recorded one.
    #[arg(long)]
    pub check: bool,
    /// Replay against this deployment instead of the recorded one (to see what a
    /// change of estimator or controller settings changes).
    #[arg(long)]
    pub config: Option<PathBuf>,
}

struct Procs(Vec<Child>);

impl Drop for Procs {
    fn drop(&mut self) {
        for c in &mut self.0 {
            // SAFETY: signalling our own child by pid
            unsafe {
                libc::kill(c.id() as i32, libc::SIGTERM);
            }
        }
        for c in &mut self.0 {
            let until = Instant::now() + Duration::from_secs(2);
            while matches!(c.try_wait(), Ok(None)) && Instant::now() < until {
                std::thread::sleep(Duration::from_millis(5));
            }
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// What one winch's recorded streams hold, by stamp.
#[derive(Default)]
struct Streams {
    sensors: BTreeMap<u64, Sensor>,
    forces: BTreeMap<u64, ForceCmd>,
    estimates: BTreeMap<u64, EstimateMsg>,
    commands: BTreeMap<u64, ServoCmd>,
}

/// Runs it.
pub fn run(a: &ReplayArgs) -> Result<(), String> {
    if !a.check {
        return Err("winch replay: give --check (compare outputs bit for bit)".into());
    }
    // every segment of the run; what the log cannot supply bounds the replay
    let files = runlog::run_files(&a.file).map_err(|e| e.to_string())?;
    let mut streams: BTreeMap<u8, Streams> = BTreeMap::new();
    let segments = runlog::for_each_entry(&files, |_, e| match *e {
        LogEntry::Sensor(i, m) => {
            streams.entry(i).or_default().sensors.insert(m.stamp, m);
        }
        LogEntry::ForceCmd(i, m) => {
            streams.entry(i).or_default().forces.insert(m.stamp, m);
        }
        LogEntry::Estimate(i, m) => {
            streams.entry(i).or_default().estimates.insert(m.stamp, m);
        }
        LogEntry::ServoCmd(i, m) => {
            streams.entry(i).or_default().commands.insert(m.stamp, m);
        }
        _ => {}
    })
    .map_err(|e| e.to_string())?;
    for n in &files.skipped {
        eprintln!("winch: note: {n}");
    }
    let deployment_text = match &a.config {
        Some(p) => {
            std::fs::read_to_string(p).map_err(|e| format!("{}: cannot read: {e}", p.display()))?
        }
        None => files.header.deployment.clone(),
    };
    let origin = a
        .config
        .as_ref()
        .map_or("the recorded deployment".to_string(), |p| {
            p.display().to_string()
        });
    let dep = runtime::Deployment::parse(&deployment_text, &origin).map_err(|e| e.to_string())?;
    if streams
        .values()
        .all(|s| s.estimates.is_empty() && s.commands.is_empty())
    {
        return Err(format!(
            "{}: no estimator or controller outputs to replay",
            a.file.display()
        ));
    }
    // another deployment must have the log's winches and rate
    let logged = streams.keys().max().map_or(0, |&w| w as usize + 1);
    if dep.winches() < logged {
        return Err(format!(
            "{origin}: {} winch(es), the log {} has {logged}; a replay needs a deployment with the log's winches (without --config it takes the recorded one)",
            dep.winches(),
            a.file.display()
        ));
    }
    if let Ok(rec) = runtime::Deployment::parse(&files.header.deployment, "the recorded deployment")
    {
        if rec.deployment.rate_hz != dep.deployment.rate_hz {
            return Err(format!(
                "{origin}: rate_hz = {} Hz, the log {} ran at {} Hz; a replay needs the log's rate",
                dep.deployment.rate_hz,
                a.file.display(),
                rec.deployment.rate_hz
            ));
        }
    }
    // a private namespace, and the deployment beside it
    let unique = format!("{}", std::process::id());
    let run_dir = std::env::temp_dir().join(format!("winch-replay-{unique}"));
    std::fs::create_dir_all(&run_dir).map_err(|e| format!("{}: {e}", run_dir.display()))?;
    let dep_file = run_dir.join("deployment.toml");
    std::fs::write(&dep_file, &deployment_text)
        .map_err(|e| format!("{}: {e}", dep_file.display()))?;
    // a caller (a test) may choose the namespace; otherwise it is this replay's own.
    // The process is single-threaded here; the children inherit the variables.
    if std::env::var(runtime::ENV_PREFIX).is_err() {
        std::env::set_var(runtime::ENV_PREFIX, format!("winch_replay_{unique}_"));
        std::env::set_var(runtime::ENV_ROOT, run_dir.join("iox2"));
    }
    let limit = unsupplied(&streams, &segments);
    let result = replay(&streams, &dep_file, limit.as_ref().map(|l| l.0));
    let _ = runtime::cleanup_dead_nodes();
    let _ = runtime::remove_domain_leftovers();
    let _ = std::fs::remove_dir_all(&run_dir);
    let (cycles, compared) = result?;
    let last = streams
        .values()
        .flat_map(|s| s.estimates.keys().chain(s.commands.keys()).max())
        .max()
        .copied()
        .unwrap_or(0);
    match limit {
        None => {
            println!(
                "replay {}: {cycles} cycles, {compared} estimator and controller outputs identical bit for bit",
                a.file.display()
            );
            Ok(())
        }
        Some((k, why)) if cycles == 0 => Err(format!(
            "{}: cannot replay: the log cannot supply cycle {k} on ({why}); no cycle before it to replay",
            a.file.display()
        )),
        Some((k, why)) => Err(format!(
            "{}: replayed {cycles} cycles before cycle {k}, {compared} outputs identical bit for bit; \
             the log cannot supply cycles {k}..={last} ({why}; the processes' state from there on is not in the log)",
            a.file.display()
        )),
    }
}

/// The first cycle the log cannot supply to a replay, and why: the first cycle a
/// damaged frame may be of (with the frames' byte offsets), the first cycle of a
/// logger's outage, or the first recorded output whose inputs are not in the log.
fn unsupplied(
    streams: &BTreeMap<u8, Streams>,
    segments: &[runlog::SegmentRead],
) -> Option<(u64, String)> {
    let mut found: Vec<(u64, String)> = Vec::new();
    for s in segments {
        if let Some(k) = s.damage_from {
            let at: Vec<String> = s
                .damaged
                .iter()
                .take(5)
                .map(|d| d.offset().to_string())
                .collect();
            let more = match s.damaged.len() {
                0..=5 => String::new(),
                n => format!(" and {} more", n - 5),
            };
            let frames = match s.damaged.len() {
                1 => "a damaged frame at byte",
                _ => "damaged frames at bytes",
            };
            found.push((
                k,
                format!(
                    "{}: {frames} {}{more}, after cycle {k}",
                    s.path.display(),
                    at.join(", ")
                ),
            ));
        }
    }
    for (_, a, b) in runlog::outages(segments) {
        found.push((a, format!("the logger was down for cycles {a}..={b}")));
    }
    for (w, s) in streams {
        let needs = |k: u64, what: &str, stamp: u64, has: bool| {
            (!has).then(|| {
                (
                    k,
                    format!(
                        "cycle {k} of winch {w} needs the {what} of cycle {stamp}, not in the log"
                    ),
                )
            })
        };
        let lack = s.estimates.iter().find_map(|(&k, e)| {
            needs(
                k,
                "sensor sample",
                e.sensor_stamp,
                s.sensors.contains_key(&e.sensor_stamp),
            )
            .or_else(|| {
                needs(
                    k,
                    "target force",
                    e.force_stamp,
                    s.forces.contains_key(&e.force_stamp),
                )
            })
        });
        let lack_c = s.commands.iter().find_map(|(&k, c)| {
            needs(
                k,
                "sensor sample",
                c.sensor_stamp,
                s.sensors.contains_key(&c.sensor_stamp),
            )
            .or_else(|| {
                needs(
                    k,
                    "target force",
                    c.force_stamp,
                    s.forces.contains_key(&c.force_stamp),
                )
            })
            .or_else(|| {
                let has = c.estimate_stamp == msgs::NO_STAMP
                    || s.estimates.contains_key(&c.estimate_stamp);
                needs(k, "estimate", c.estimate_stamp, has)
            })
        });
        found.extend(lack.into_iter().chain(lack_c));
    }
    found.into_iter().min_by_key(|(k, _)| *k)
}

/// Replays every winch's recorded outputs of the cycles before `limit`.
fn replay(
    streams: &BTreeMap<u8, Streams>,
    dep_file: &std::path::Path,
    limit: Option<u64>,
) -> Result<(usize, usize), String> {
    let node = runtime::create_node("replay")?;
    let beats = Sub::<Heartbeat>::new(&node, topic::HEARTBEAT)?;
    let mut children = Procs(vec![]);
    let mut ports = vec![];
    for (&w, s) in streams {
        let i = w as usize;
        let generation = s.estimates.values().next().map_or(1, |e| e.generation);
        for (bin, extra) in [
            (
                "estimator",
                vec!["--generation".to_string(), generation.to_string()],
            ),
            ("winch-controller", vec![]),
        ] {
            let mut cmd = Command::new(crate::up::sibling(bin)?);
            // a replay that dies takes its processes with it
            runtime::signals::dies_with_parent(&mut cmd);
            let child = cmd
                .args([
                    "--config",
                    &dep_file.display().to_string(),
                    "--winch",
                    &i.to_string(),
                    "--replay",
                ])
                .args(extra)
                .stdin(Stdio::null())
                .spawn()
                .map_err(|e| format!("cannot start {bin}: {e}"))?;
            children.0.push(child);
        }
        ports.push((
            w,
            Pub::<Sensor>::new(&node, &topic::winch(i, topic::SENSOR))?,
            Pub::<ForceCmd>::new(&node, &topic::winch(i, topic::FORCE_CMD))?,
            Pub::<Plan>::new(&node, &topic::winch(i, topic::PLAN_ESTIMATOR))?,
            Pub::<Plan>::new(&node, &topic::winch(i, topic::PLAN_CONTROLLER))?,
            Sub::<EstimateMsg>::new(&node, &topic::winch(i, topic::ESTIMATE))?,
            Sub::<ServoCmd>::new(&node, &topic::winch(i, topic::SERVO_CMD))?,
        ));
    }
    // every process ready
    let until = Instant::now() + Duration::from_secs(15);
    let mut ready = 0;
    while ready < children.0.len() {
        while let Some(b) = beats.receive()? {
            if b.cycle == msgs::NO_STAMP {
                ready += 1;
            }
        }
        for c in &mut children.0 {
            if let Ok(Some(st)) = c.try_wait() {
                return Err(format!("a replayed process exited during start-up ({st})"));
            }
        }
        if Instant::now() > until {
            return Err("the replayed processes did not start within 15 s".into());
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let inputs = Inputs::new()?;
    let inputs = inputs.arm(ports.iter().flat_map(|p| [p.5.listener(), p.6.listener()]))?;
    let mut compared = 0;
    let mut cycles = 0;
    for (w, sensor_pub, force_pub, est_plan, ctl_plan, est_sub, cmd_sub) in &ports {
        let s = &streams[w];
        let stamps: Vec<u64> = s
            .estimates
            .keys()
            .chain(s.commands.keys())
            .copied()
            .filter(|&k| limit.is_none_or(|l| k < l))
            .collect::<std::collections::BTreeSet<_>>()
            .into_iter()
            .collect();
        let (mut sent_s, mut sent_f) = (None::<u64>, None::<u64>);
        for &k in &stamps {
            // the inputs up to cycle k, in order, then the plans of cycle k
            for (&ks, m) in s.sensors.range(sent_s.map_or(0, |x| x + 1)..=k) {
                sensor_pub.send(m)?;
                sent_s = Some(ks);
            }
            let want_e = s.estimates.get(&k);
            let want_c = s.commands.get(&k);
            // a process started after the force of its cycle went out (a restart)
            // took the first one after it: that one goes out too
            let last_f = want_e
                .map(|e| e.force_stamp)
                .into_iter()
                .chain(want_c.map(|c| c.force_stamp))
                .filter(|&f| f != msgs::NO_STAMP)
                .fold(k, u64::max);
            let from_f = sent_f.map_or(0, |x| x + 1);
            for (&kf, m) in s.forces.range(from_f..).take_while(|(&kf, _)| kf <= last_f) {
                force_pub.send(m)?;
                sent_f = Some(kf);
            }
            if let Some(e) = want_e {
                est_plan.send(&Plan {
                    stamp: k,
                    sensor_stamp: e.sensor_stamp,
                    force_stamp: e.force_stamp,
                    estimate_stamp: msgs::NO_STAMP,
                    generation: e.generation,
                    cold: e.cold,
                    _pad: [0; 7],
                })?;
            }
            if let Some(c) = want_c {
                ctl_plan.send(&Plan {
                    stamp: k,
                    sensor_stamp: c.sensor_stamp,
                    force_stamp: c.force_stamp,
                    estimate_stamp: c.estimate_stamp,
                    generation: c.estimate_generation,
                    cold: c.cold,
                    _pad: [0; 7],
                })?;
            }
            let (mut got_e, mut got_c) = (want_e.is_none(), want_c.is_none());
            let until = Instant::now() + Duration::from_secs(5);
            while !(got_e && got_c) {
                while let Some(e) = est_sub.receive()? {
                    if let Some(want) = s.estimates.get(&e.stamp) {
                        compare(e.stamp, *w, "estimate", want, &e)?;
                        compared += 1;
                        got_e |= e.stamp == k;
                    }
                }
                while let Some(c) = cmd_sub.receive()? {
                    if let Some(want) = s.commands.get(&c.stamp) {
                        compare(c.stamp, *w, "servo_cmd", want, &c)?;
                        compared += 1;
                        got_c |= c.stamp == k;
                    }
                }
                if Instant::now() > until {
                    return Err(format!(
                        "cycle {k}: winch/{w}/{} produced no output within 5 s",
                        if got_e { "servo_cmd" } else { "estimate" }
                    ));
                }
                if !(got_e && got_c) {
                    inputs.wait(Duration::from_millis(50))?;
                }
            }
            cycles += 1;
        }
    }
    Ok((cycles, compared))
}

fn compare<T: FieldDiff>(
    k: u64,
    w: u8,
    leaf: &str,
    recorded: &T,
    replayed: &T,
) -> Result<(), String> {
    match recorded.first_difference(replayed) {
        None => Ok(()),
        Some((field, a, b)) => Err(format!(
            "replay differs first at cycle {k}, topic winch/{w}/{leaf}, field {field}: recorded {a}, replayed {b}"
        )),
    }
}
