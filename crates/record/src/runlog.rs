//! A run log of the stack read as what it means: per winch, one row per cycle
//! (`t, θ_c, θ_s, θ_w, f, f_c`), the result figures, the CSV export, and what
//! `winch log info` prints.

use crate::timing::{LateStages, Stage};
use crate::{Damage, LogReader, RecordError};
use msgs::LogEntry;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// One cycle of one winch.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Row {
    /// Cycle.
    pub stamp: u64,
    /// Cycle start [s].
    pub t: f64,
    /// Shaft command at the servo input at `t` [rad], as the drive reports it (the
    /// command of the cycle before, held since); NaN where none was logged.
    pub theta_c: f64,
    /// Measured shaft angle [rad].
    pub theta_s: f64,
    /// Measured drum angle [rad].
    pub theta_w: f64,
    /// Measured force [N].
    pub f: f64,
    /// Target force at the sample instant [N].
    pub f_c: f64,
}

/// A run log, read.
#[derive(Clone, Debug, Default)]
pub struct RunLog {
    /// The deployment's name.
    pub name: String,
    /// The deployment file's text, as recorded.
    pub deployment: String,
    /// lockstep or realtime.
    pub mode: String,
    /// Seed.
    pub seed: u64,
    /// Segment number of this file.
    pub segment: u32,
    /// Services and versions.
    pub services: Vec<(String, String)>,
    /// Every entry, in file order.
    pub entries: Vec<LogEntry>,
    /// Damaged frames.
    pub damaged: Vec<Damage>,
    /// Where a torn tail starts, if the file ends inside a frame.
    pub torn_tail: Option<u64>,
    /// Size in bytes.
    pub bytes: u64,
}

/// Reads a run log, tolerant of damage.
pub fn read(path: &Path) -> Result<RunLog, RecordError> {
    let r = LogReader::open(path)?;
    let h = r.header().clone();
    let mut log = RunLog {
        name: h.deployment_name,
        deployment: h.deployment,
        mode: h.mode,
        seed: h.seed,
        segment: h.segment,
        services: h
            .services
            .into_iter()
            .map(|s| (s.name, s.version))
            .collect(),
        bytes: r.bytes().len() as u64,
        ..RunLog::default()
    };
    let mut frames = r.frames::<LogEntry>();
    for f in frames.by_ref() {
        match f {
            Ok(f) => log.entries.push(f.value),
            Err(Damage::Torn { offset }) => log.torn_tail = Some(offset),
            Err(d) => log.damaged.push(d),
        }
    }
    if log.torn_tail.is_none() {
        log.torn_tail = frames.torn_tail().map(|t| t.offset);
    }
    Ok(log)
}

/// The file of segment `seg` of the run log `path`: `run.wlog` itself for 0, then
/// `run.1.wlog`, `run.2.wlog`… (a restarted logger writes the next one).
pub fn segment_path(path: &Path, seg: u32) -> std::path::PathBuf {
    if seg == 0 {
        return path.to_path_buf();
    }
    let stem = path
        .file_stem()
        .map_or("run".into(), |s| s.to_string_lossy().to_string());
    let file = match path.extension() {
        Some(e) => format!("{stem}.{seg}.{}", e.to_string_lossy()),
        None => format!("{stem}.{seg}"),
    };
    path.with_file_name(file)
}

/// The segment files of a run that exist, in order.
pub fn segment_paths(path: &Path) -> Vec<std::path::PathBuf> {
    (0..)
        .map(|s| segment_path(path, s))
        .take_while(|p| p.exists())
        .collect()
}

/// A whole run: every segment read and merged in cycle order, and the logger's own
/// outages, the cycles between one segment's last and the next one's first.
pub fn read_run(path: &Path) -> Result<(RunLog, Vec<(u64, u64)>), RecordError> {
    let mut merged = read(path)?;
    let mut outages = Vec::new();
    let mut last = merged.span().map(|s| s.last);
    for p in segment_paths(path).iter().skip(1) {
        let seg = read(p)?;
        let span = seg.span();
        if let (Some(l), Some(s)) = (last, &span) {
            if s.first > l + 1 {
                outages.push((l + 1, s.first - 1));
            }
        }
        last = span.map(|s| s.last).or(last);
        merged.entries.extend(seg.entries);
        merged.damaged.extend(seg.damaged);
        merged.torn_tail = merged.torn_tail.or(seg.torn_tail);
        merged.bytes += seg.bytes;
    }
    merged.entries.sort_by_key(|e| e.order_key());
    Ok((merged, outages))
}

impl RunLog {
    /// The winches that appear.
    pub fn winches(&self) -> Vec<u8> {
        let mut w: Vec<u8> = self
            .entries
            .iter()
            .filter_map(|e| match e {
                LogEntry::Sensor(i, _) => Some(*i),
                _ => None,
            })
            .collect();
        w.sort_unstable();
        w.dedup();
        w
    }

    /// The shaft commands winch `w`'s controller computed, by cycle.
    pub fn commands(&self, w: u8) -> BTreeMap<u64, f64> {
        self.entries
            .iter()
            .filter_map(|e| match e {
                LogEntry::ServoCmd(i, c) if *i == w => Some((c.stamp, c.theta_c)),
                _ => None,
            })
            .collect()
    }

    /// What the rows, misses, lateness and motion are made of.
    pub fn rows_acc(&self) -> RowsAcc {
        let mut acc = RowsAcc::default();
        self.entries.iter().for_each(|e| acc.add(e));
        acc
    }

    /// One row per cycle of winch `w` that has a sensor sample.
    pub fn rows(&self, w: u8) -> Vec<Row> {
        self.rows_acc().rows(w)
    }

    /// Cycles in which the master found no command in time for at least one winch.
    pub fn missed(&self) -> u64 {
        self.rows_acc().missed()
    }

    /// Stamps of the first and last cycle, and gaps (missing cycles) between.
    pub fn span(&self) -> Option<Span> {
        let mut stamps: Vec<u64> = self
            .entries
            .iter()
            .filter_map(|e| match e {
                LogEntry::Tick(t) => Some(t.stamp),
                _ => None,
            })
            .collect();
        stamps.sort_unstable();
        stamps.dedup();
        let (&first, &last) = (stamps.first()?, stamps.last()?);
        let gaps = stamps
            .windows(2)
            .filter(|w| w[1] > w[0] + 1)
            .map(|w| (w[0] + 1, w[1] - 1))
            .collect();
        Some(Span { first, last, gaps })
    }
}

/// Cycles past this are not gathered into rows (a stamp that large is no cycle of a
/// run: 24 days at 1 kHz).
const MAX_CYCLES: u64 = 1 << 31;

/// Marks a row slot that has no sensor sample.
const NO_ROW: Row = Row {
    stamp: u64::MAX,
    t: f64::NAN,
    theta_c: f64::NAN,
    theta_s: f64::NAN,
    theta_w: f64::NAN,
    f: f64::NAN,
    f_c: f64::NAN,
};

/// Rows, misses, release lateness and motion of a run, gathered one entry at a time
/// (no entry is kept; dense by cycle): what [`RunLog::rows`], the result of a run and
/// the CSV export are made of, so that a long run's log is read in a stream.
#[derive(Clone, Debug, Default)]
pub struct RowsAcc {
    times: Vec<f64>,
    winches: BTreeMap<u8, Vec<Row>>,
    missed: Vec<bool>,
    lateness: Vec<f64>,
    motion: Vec<Option<msgs::MotionMsg>>,
    late: LateStages,
}

/// The row slot of winch `i` at cycle `k`.
fn row(w: &mut BTreeMap<u8, Vec<Row>>, i: u8, k: u64) -> Option<&mut Row> {
    slot(w.entry(i).or_default(), k, NO_ROW)
}

/// The slot of cycle `k` in `v`, grown with `fill` as needed.
fn slot<T: Clone>(v: &mut Vec<T>, k: u64, fill: T) -> Option<&mut T> {
    if k >= MAX_CYCLES {
        return None;
    }
    let k = k as usize;
    if v.len() <= k {
        v.resize(k + 1, fill);
    }
    Some(&mut v[k])
}

impl RowsAcc {
    /// Takes in one entry.
    pub fn add(&mut self, e: &LogEntry) {
        self.late.add(e);
        match e {
            LogEntry::Tick(t) => {
                if let Some(x) = slot(&mut self.times, t.stamp, f64::NAN) {
                    *x = t.t;
                }
            }
            LogEntry::Sensor(i, s) => {
                if let Some(r) = row(&mut self.winches, *i, s.stamp) {
                    r.stamp = s.stamp;
                    r.theta_s = s.theta_s;
                    r.theta_w = s.theta_w;
                    r.f = s.f;
                }
            }
            LogEntry::ServoState(i, d) => {
                if let Some(r) = row(&mut self.winches, *i, d.stamp) {
                    r.theta_c = d.theta_target;
                }
            }
            LogEntry::ForceCmd(i, c) => {
                if let Some(r) = row(&mut self.winches, *i, c.stamp) {
                    r.f_c = c.f_c_at_sample;
                }
            }
            LogEntry::Truth(i, t) => {
                if t.missed == 1 {
                    if let Some(m) = slot(&mut self.missed, t.stamp, false) {
                        *m = true;
                    }
                }
                if *i == 0 {
                    if let Some(l) = slot(&mut self.lateness, t.stamp, f64::NAN) {
                        *l = t.release_lateness_us;
                    }
                }
            }
            LogEntry::Motion(m) if m.valid == 1 => {
                if let Some(x) = slot(&mut self.motion, m.stamp, None) {
                    *x = Some(*m);
                }
            }
            _ => {}
        }
    }

    /// Late cycles by the stage they are owed to, in chain order.
    pub fn late_by_stage(&self) -> Vec<(Stage, u64)> {
        self.late.by_stage()
    }

    /// Samples the logger could not take (its queues overflowed).
    pub fn dropped(&self) -> u64 {
        self.late.dropped()
    }

    /// The winches that have sensor samples.
    pub fn winches(&self) -> Vec<u8> {
        self.winches
            .iter()
            .filter(|(_, v)| v.iter().any(|r| r.stamp != NO_ROW.stamp))
            .map(|(w, _)| *w)
            .collect()
    }

    fn time(&self, k: u64) -> f64 {
        self.times.get(k as usize).copied().unwrap_or(f64::NAN)
    }

    /// One row per cycle of winch `w` that has a sensor sample, in cycle order.
    pub fn rows(&self, w: u8) -> Vec<Row> {
        self.winches.get(&w).map_or_else(Vec::new, |v| {
            v.iter()
                .filter(|r| r.stamp != NO_ROW.stamp)
                .map(|r| Row {
                    t: self.time(r.stamp),
                    ..*r
                })
                .collect()
        })
    }

    /// Cycles in which the master found no command in time for at least one winch.
    pub fn missed(&self) -> u64 {
        self.missed.iter().filter(|m| **m).count() as u64
    }

    /// Release lateness of every cycle that has it [µs] (zeros in lockstep).
    pub fn lateness_us(&self) -> Vec<f64> {
        self.lateness
            .iter()
            .copied()
            .filter(|l| !l.is_nan())
            .collect()
    }

    /// The floating body's motion as CSV, one row per cycle that has it:
    /// `t,x,y,psi,u,v,r` (s, m, m, rad, m/s, m/s, rad/s); `None` when the log has none.
    pub fn motion_csv(&self) -> Option<String> {
        let mut out = String::from("t,x,y,psi,u,v,r\n");
        let mut any = false;
        for (k, m) in self.motion.iter().enumerate() {
            let Some(m) = m else { continue };
            any = true;
            let v: Vec<String> = std::iter::once(self.time(k as u64))
                .chain(m.pose)
                .chain(m.vel)
                .map(|x| format!("{x}"))
                .collect();
            out.push_str(&v.join(","));
            out.push('\n');
        }
        any.then_some(out)
    }
}

/// The rows of a run, read in a stream from every segment of its log (damaged frames
/// are skipped, as [`read_run`] does).
pub fn read_rows(path: &Path) -> Result<RowsAcc, RecordError> {
    let mut acc = RowsAcc::default();
    let mut paths = segment_paths(path);
    if paths.is_empty() {
        paths.push(path.to_path_buf());
    }
    for p in &paths {
        let r = LogReader::open(p)?;
        for f in r.frames::<LogEntry>().flatten() {
            acc.add(&f.value);
        }
    }
    Ok(acc)
}

/// The cycles a log covers.
#[derive(Clone, Debug, PartialEq)]
pub struct Span {
    /// First cycle.
    pub first: u64,
    /// Last cycle.
    pub last: u64,
    /// Missing cycles between, as inclusive ranges.
    pub gaps: Vec<(u64, u64)>,
}

/// What a run achieved, for one winch.
#[derive(Clone, Debug, PartialEq)]
pub struct WinchResult {
    /// Winch index.
    pub winch: u8,
    /// MAE_f* (6) [N].
    pub mae_n: f64,
    /// max |f' − f_c| with f' filtered at 10 Hz [N].
    pub max_abs_error_n: f64,
}

/// The result lines of `winch up`.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSummary {
    /// Simulated time covered [s].
    pub duration_s: f64,
    /// Cycles logged.
    pub cycles: u64,
    /// Deadline misses.
    pub missed: u64,
    /// Release lateness p50, p99 and max [µs].
    pub lateness_us: [f64; 3],
    /// Late cycles by the stage they are owed to.
    pub late_by_stage: Vec<(Stage, u64)>,
    /// Samples the logger could not take: not 0, and the log is incomplete.
    pub dropped: u64,
    /// Per winch.
    pub winches: Vec<WinchResult>,
}

/// Seconds skipped at the start of a run for its figures (start-up transient).
pub const SETTLE_S: f64 = 2.0;

/// MAE_f* and the max error of rows (after [`SETTLE_S`]).
pub fn tracking(rows: &[Row]) -> Option<(f64, f64)> {
    let rows: Vec<&Row> = rows
        .iter()
        .filter(|r| r.t >= SETTLE_S && r.f.is_finite() && r.f_c.is_finite())
        .collect();
    if rows.len() < 10 {
        return None;
    }
    let dt = (rows[rows.len() - 1].t - rows[0].t) / (rows.len() - 1) as f64;
    let f: Vec<f64> = rows.iter().map(|r| r.f).collect();
    let fc: Vec<f64> = rows.iter().map(|r| r.f_c).collect();
    let mae = control::mae_f_star(&f, &fc, 1.0 / dt).ok()?;
    let f10 = dsp::filtfilt(2, 10.0, 1.0 / dt, &f).ok()?;
    let max = f10
        .iter()
        .zip(&fc)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    Some((mae, max))
}

/// The result of a run log.
pub fn summarize(log: &RunLog) -> RunSummary {
    summarize_rows(&log.rows_acc())
}

/// [`summarize`] of gathered rows (see [`read_rows`]).
pub fn summarize_rows(acc: &RowsAcc) -> RunSummary {
    let mut winches = vec![];
    let mut duration_s = 0.0;
    let mut cycles = 0;
    for w in acc.winches() {
        let rows = acc.rows(w);
        if let (Some(a), Some(b)) = (rows.first(), rows.last()) {
            duration_s = b.t - a.t;
            cycles = rows.len() as u64;
        }
        if let Some((mae_n, max_abs_error_n)) = tracking(&rows) {
            winches.push(WinchResult {
                winch: w,
                mae_n,
                max_abs_error_n,
            });
        }
    }
    let mut late = acc.lateness_us();
    late.sort_by(|a, b| a.total_cmp(b));
    let q = |p: f64| {
        late.get(((late.len() as f64 - 1.0) * p).round() as usize)
            .copied()
            .unwrap_or(0.0)
    };
    RunSummary {
        duration_s,
        cycles,
        missed: acc.missed(),
        lateness_us: [q(0.5), q(0.99), late.last().copied().unwrap_or(0.0)],
        late_by_stage: acc.late_by_stage(),
        dropped: acc.dropped(),
        winches,
    }
}

/// The CSV of one winch: header `t,theta_c,theta_s,theta_w,f,f_c`, one row per cycle.
pub fn csv(rows: &[Row]) -> String {
    let mut s = String::with_capacity(rows.len() * 96 + 40);
    s.push_str("t,theta_c,theta_s,theta_w,f,f_c\n");
    for r in rows {
        // shortest round-trip formatting: the export reads back exactly
        let _ = writeln!(
            s,
            "{},{},{},{},{},{}",
            r.t, r.theta_c, r.theta_s, r.theta_w, r.f, r.f_c
        );
    }
    s
}

/// What `log info` learns from the entries, one at a time (no entry is kept).
#[derive(Default)]
struct InfoAcc {
    topics: BTreeMap<&'static str, u64>,
    winches: std::collections::BTreeSet<u8>,
    ticks: Vec<u64>,
    t0: f64,
    t1: f64,
    missed: Vec<u64>,
    frames: u64,
    late: LateStages,
}

impl InfoAcc {
    fn new() -> Self {
        InfoAcc {
            t0: f64::INFINITY,
            t1: f64::NEG_INFINITY,
            ..InfoAcc::default()
        }
    }

    fn add(&mut self, e: &LogEntry) {
        self.frames += 1;
        self.late.add(e);
        *self.topics.entry(e.topic()).or_default() += 1;
        match e {
            LogEntry::Sensor(i, _) => {
                self.winches.insert(*i);
            }
            LogEntry::Tick(t) => {
                self.ticks.push(t.stamp);
                self.t0 = self.t0.min(t.t);
                self.t1 = self.t1.max(t.t);
            }
            LogEntry::Truth(_, t) if t.missed == 1 => self.missed.push(t.stamp),
            _ => {}
        }
    }
}

/// The header facts `log info` shows.
struct InfoHead<'a> {
    name: &'a str,
    mode: &'a str,
    seed: u64,
    segment: u32,
    services: &'a [(String, String)],
}

fn render_info(
    path: &Path,
    h: &InfoHead,
    mut acc: InfoAcc,
    bytes: u64,
    damaged: &[Damage],
    torn_tail: Option<u64>,
) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "log        {}", path.display());
    let _ = writeln!(
        s,
        "deployment {} ({} mode, seed {}, segment {})",
        h.name, h.mode, h.seed, h.segment
    );
    let services: Vec<String> = h.services.iter().map(|(n, v)| format!("{n} {v}")).collect();
    let _ = writeln!(s, "services   {}", services.join(", "));
    let t: Vec<String> = acc
        .topics
        .iter()
        .map(|(k, v)| format!("{k} ({v})"))
        .collect();
    let _ = writeln!(s, "topics     {}", t.join(", "));
    let _ = writeln!(s, "winches    {:?}", acc.winches.iter().collect::<Vec<_>>());
    acc.ticks.sort_unstable();
    acc.ticks.dedup();
    match (acc.ticks.first(), acc.ticks.last()) {
        (Some(&a), Some(&b)) => {
            let _ = writeln!(
                s,
                "cycles     {a}..={b} ({} cycles), t {:.3}..{:.3} s",
                b - a + 1,
                acc.t0,
                acc.t1
            );
            let gaps: Vec<String> = acc
                .ticks
                .windows(2)
                .filter(|w| w[1] > w[0] + 1)
                .map(|w| format!("{}..={}", w[0] + 1, w[1] - 1))
                .collect();
            if gaps.is_empty() {
                let _ = writeln!(s, "gaps       none");
            } else {
                let _ = writeln!(s, "gaps       {}", gaps.join(", "));
            }
        }
        _ => {
            let _ = writeln!(s, "cycles     none");
        }
    }
    acc.missed.sort_unstable();
    acc.missed.dedup();
    let _ = writeln!(s, "misses     {}", acc.missed.len());
    let stages = acc.late.by_stage();
    if !stages.is_empty() {
        let _ = writeln!(s, "late at    {}", crate::timing::describe(&stages));
    }
    if acc.late.dropped() > 0 {
        let _ = writeln!(
            s,
            "dropped    {} samples the logger could not take: the log is incomplete",
            acc.late.dropped()
        );
    }
    let _ = writeln!(s, "frames     {} ({} bytes)", acc.frames, bytes);
    for d in damaged {
        let _ = writeln!(s, "damaged    {d}");
    }
    match torn_tail {
        Some(o) => {
            let _ = writeln!(s, "torn tail  at byte {o} (the writer stopped mid-frame; everything before is intact)");
        }
        None => {
            let _ = writeln!(s, "torn tail  none");
        }
    }
    s
}

/// What `winch log info` prints, of a log read whole.
pub fn info(log: &RunLog, path: &Path) -> String {
    let mut acc = InfoAcc::new();
    for e in &log.entries {
        acc.add(e);
    }
    let head = InfoHead {
        name: &log.name,
        mode: &log.mode,
        seed: log.seed,
        segment: log.segment,
        services: &log.services,
    };
    render_info(path, &head, acc, log.bytes, &log.damaged, log.torn_tail)
}

/// [`info`] of a log file, streamed: no entry is kept, so an hour at 1 kHz of eight
/// winches needs about the file's size in memory, not several times it.
pub fn info_file(path: &Path) -> Result<String, RecordError> {
    let r = LogReader::open(path)?;
    let h = r.header().clone();
    let services: Vec<(String, String)> = h
        .services
        .iter()
        .map(|s| (s.name.clone(), s.version.clone()))
        .collect();
    let mut acc = InfoAcc::new();
    let mut damaged = Vec::new();
    let mut torn = None;
    let mut frames = r.frames::<LogEntry>();
    for f in frames.by_ref() {
        match f {
            Ok(f) => acc.add(&f.value),
            Err(Damage::Torn { offset }) => torn = Some(offset),
            Err(d) => damaged.push(d),
        }
    }
    let torn = torn.or(frames.torn_tail().map(|t| t.offset));
    let head = InfoHead {
        name: &h.deployment_name,
        mode: &h.mode,
        seed: h.seed,
        segment: h.segment,
        services: &services,
    };
    Ok(render_info(
        path,
        &head,
        acc,
        r.bytes().len() as u64,
        &damaged,
        torn,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{LogHeader, LogWriter};
    use msgs::{Sensor, Tick, TruthMsg};

    #[test]
    fn the_streamed_info_is_the_whole_read_info() {
        let dir = std::env::temp_dir().join(format!("winch-info-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("run.wlog");
        let mut w =
            LogWriter::create(&path, &LogHeader::new("x = 1\n", "t", 3, "lockstep")).unwrap();
        for k in (0..50u64).filter(|k| !(20..25).contains(k)) {
            w.append(&LogEntry::Tick(Tick {
                stamp: k,
                t: k as f64 * 0.005,
                ..Tick::default()
            }))
            .unwrap();
            for i in [0u8, 2] {
                w.append(&LogEntry::Sensor(
                    i,
                    Sensor {
                        stamp: k,
                        ..Sensor::default()
                    },
                ))
                .unwrap();
                w.append(&LogEntry::Truth(
                    i,
                    TruthMsg {
                        stamp: k,
                        missed: (k % 7 == 0) as u8,
                        ..TruthMsg::default()
                    },
                ))
                .unwrap();
            }
        }
        w.flush().unwrap();
        drop(w);
        // a torn tail too
        let mut bytes = std::fs::read(&path).unwrap();
        bytes.truncate(bytes.len() - 3);
        std::fs::write(&path, &bytes).unwrap();
        let streamed = info_file(&path).unwrap();
        assert_eq!(streamed, info(&read(&path).unwrap(), &path));
        assert!(streamed.contains("gaps       20..=24"), "{streamed}");
        assert!(streamed.contains("winches    [0, 2]"), "{streamed}");
        // cycles 0, 7, …, 49 without 21: seven cycles with a miss
        assert!(streamed.contains("misses     7"), "{streamed}");
        assert!(streamed.contains("torn tail  at byte"), "{streamed}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn rows_are_gathered_from_every_segment_in_a_stream() {
        use msgs::{DriveState, ForceCmd};
        let dir = std::env::temp_dir().join(format!("winch-rows-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("run.wlog");
        // cycles 0..10 in the first segment, 13..20 in the second (a logger outage)
        for (seg, cycles) in [(0u32, 0..10u64), (1, 13..20)] {
            let mut h = LogHeader::new("x = 1\n", "t", 3, "realtime");
            h.segment = seg;
            let mut w = LogWriter::create(&segment_path(&path, seg), &h).unwrap();
            for k in cycles {
                let tick = Tick {
                    stamp: k,
                    t: k as f64 * 0.005,
                    ..Tick::default()
                };
                w.append(&LogEntry::Tick(tick)).unwrap();
                let sensor = Sensor {
                    stamp: k,
                    f: 8.0 + k as f64,
                    theta_s: 0.1 * k as f64,
                    ..Sensor::default()
                };
                w.append(&LogEntry::Sensor(1, sensor)).unwrap();
                // the drive's state on even cycles only; targets two cycles ahead
                if k % 2 == 0 {
                    let d = DriveState {
                        stamp: k,
                        theta_target: -(k as f64),
                        ..DriveState::default()
                    };
                    w.append(&LogEntry::ServoState(1, d)).unwrap();
                }
                let f = ForceCmd {
                    stamp: k + 2,
                    f_c: 0.0,
                    f_c_at_sample: 100.0 + (k + 2) as f64,
                    ..ForceCmd::default()
                };
                w.append(&LogEntry::ForceCmd(1, f)).unwrap();
                let truth = TruthMsg {
                    stamp: k,
                    missed: (k == 4 || k == 15) as u8,
                    release_lateness_us: k as f64,
                    ..TruthMsg::default()
                };
                w.append(&LogEntry::Truth(0, truth)).unwrap();
                w.append(&LogEntry::Truth(1, truth)).unwrap();
            }
            w.flush().unwrap();
        }
        let acc = read_rows(&path).unwrap();
        assert_eq!(acc.winches(), vec![1]);
        let rows = acc.rows(1);
        let stamps: Vec<u64> = rows.iter().map(|r| r.stamp).collect();
        assert_eq!(stamps, (0..10).chain(13..20).collect::<Vec<_>>());
        let r = rows.iter().find(|r| r.stamp == 14).unwrap();
        assert_eq!(
            (r.t, r.f, r.theta_s, r.theta_c),
            (14.0 * 0.005, 22.0, 0.1 * 14.0, -14.0)
        );
        // its target went out two cycles ahead, in the outage
        assert!(r.f_c.is_nan());
        assert_eq!(rows.iter().find(|r| r.stamp == 16).unwrap().f_c, 116.0);
        let r = rows.iter().find(|r| r.stamp == 15).unwrap();
        assert!(r.theta_c.is_nan(), "no drive state at cycle 15");
        // cycles 0 and 1 had no target sent for them (the first went out for cycle 2)
        assert!(rows[0].f_c.is_nan() && rows[1].f_c.is_nan() && rows[2].f_c == 102.0);
        // a miss counts once per cycle, however many winches report it
        assert_eq!(acc.missed(), 2);
        // whose: winch 0 had no sample, winch 1 no command and no estimate
        assert_eq!(
            acc.late_by_stage(),
            vec![(Stage::SensorAcq, 2), (Stage::Estimator, 2)]
        );
        assert_eq!(acc.lateness_us().len(), 17);
        // the same as the whole run read at once
        let (log, outages) = read_run(&path).unwrap();
        assert_eq!(outages, vec![(10, 12)]);
        assert_eq!(summarize(&log), summarize_rows(&acc));
        assert_eq!(acc.motion_csv(), None);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
