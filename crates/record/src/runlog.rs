//! A run log of the stack read as what it means: per winch, one row per cycle
//! (`t, θ_c, θ_s, θ_w, f, f_c`), the result figures, the CSV export, and what
//! `winch log info` prints.

use crate::timing::{LateStages, Stage};
use crate::{Damage, LogHeader, LogReader, RecordError};
use msgs::LogEntry;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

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
    /// What [`read_run`] did not read: skipped segment files, damaged frames and
    /// torn tails, one line each naming the file (and byte offset).
    pub notes: Vec<String>,
}

/// Reads a run log, tolerant of damage.
pub fn read(path: &Path) -> Result<RunLog, RecordError> {
    let r = LogReader::open(path)?;
    let mut log = RunLog {
        bytes: r.bytes().len() as u64,
        ..RunLog::of_header(r.header())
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
pub fn segment_path(path: &Path, seg: u32) -> PathBuf {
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

/// Files beside `path` named as its later segments (`run.N.wlog`, N ≥ 1), in
/// number order: a new run at `path` must find none (they would be an earlier run's).
pub fn segments_beside(path: &Path) -> Vec<PathBuf> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let stem = path.file_stem().map(|s| s.to_string_lossy().to_string());
    let ext = path.extension().map(|e| e.to_string_lossy().to_string());
    let mut found: Vec<(u32, PathBuf)> = entries
        .filter_map(Result::ok)
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().to_string();
            let rest = name.strip_prefix(stem.as_deref()?)?.strip_prefix('.')?;
            let num = match &ext {
                Some(x) => rest.strip_suffix(x.as_str())?.strip_suffix('.')?,
                None => rest,
            };
            let n: u32 = num.parse().ok().filter(|n| *n > 0)?;
            (segment_path(path, n).file_name()? == e.file_name())
                .then(|| (n, path.with_file_name(&name)))
        })
        .collect();
    found.sort();
    found.into_iter().map(|(_, p)| p).collect()
}

/// The files of a run: its segment 0 and the later segments of the same run, in
/// order, and a line for each file beside them that is not read.
#[derive(Clone, Debug)]
pub struct RunFiles {
    /// Segment 0's header.
    pub header: LogHeader,
    /// The run's segment files, segment 0 first.
    pub segments: Vec<PathBuf>,
    /// One line per segment file skipped: which and why (`skipped FILE: …`).
    pub skipped: Vec<String>,
}

/// The segments of the run logged at `path` (its segment 0). A later segment file is
/// taken only if its header carries segment 0's run identity and its own number; an
/// empty file (a logger that could not write even its header), a damaged header or a
/// stale segment of another run is skipped with a line in [`RunFiles::skipped`].
/// Fails only when segment 0 itself cannot be read.
pub fn run_files(path: &Path) -> Result<RunFiles, RecordError> {
    let header = LogReader::read_header(path)?;
    let mut files = RunFiles {
        header,
        segments: vec![path.to_path_buf()],
        skipped: Vec::new(),
    };
    for n in 1.. {
        let p = segment_path(path, n);
        let Ok(meta) = std::fs::metadata(&p) else {
            break;
        };
        let why = if meta.len() == 0 {
            format!(
                "skipped {}: empty (its logger could not write even the header)",
                p.display()
            )
        } else {
            match LogReader::read_header(&p) {
                Err(e) => format!("skipped {e}"),
                Ok(h) if h.run != files.header.run => format!(
                    "skipped {}: a segment of another run ({}), not of {} ({})",
                    p.display(),
                    h.describe(),
                    path.display(),
                    files.header.describe()
                ),
                Ok(h) if h.segment != n => format!(
                    "skipped {}: its header says segment {}, not {n}",
                    p.display(),
                    h.segment
                ),
                Ok(_) => {
                    files.segments.push(p);
                    continue;
                }
            }
        };
        files.skipped.push(why);
    }
    Ok(files)
}

/// Where a logger of the run described by `header` writes: segment 0 when `path` is
/// free or reserved (empty; [`crate::reserve`]), with no identity yet (`None`: the
/// logger makes one, [`LogHeader::identify`]); else the next free segment number of
/// the run segment 0 is of, and that run's identity (`Some`), which the new segment
/// carries. A segment 0 of another deployment, seed or mode is refused
/// ([`RecordError::Taken`]).
pub fn next_segment(
    path: &Path,
    header: &LogHeader,
) -> Result<(PathBuf, u32, Option<u64>), RecordError> {
    if std::fs::metadata(path).map_or(true, |m| m.len() == 0) {
        return Ok((path.to_path_buf(), 0, None));
    }
    let first = LogReader::read_header(path)?;
    let same = first.deployment == header.deployment
        && first.deployment_name == header.deployment_name
        && first.seed == header.seed
        && first.mode == header.mode;
    if !same {
        return Err(RecordError::Taken {
            path: path.display().to_string(),
            why: format!(
                "the log of another run ({}); refusing to add a segment to it",
                first.describe()
            ),
        });
    }
    let n = (1..)
        .find(|&n| !segment_path(path, n).exists())
        .unwrap_or(u32::MAX);
    Ok((segment_path(path, n), n, Some(first.run)))
}

/// What reading one segment found besides its entries.
#[derive(Clone, Debug)]
pub struct SegmentRead {
    /// The file.
    pub path: PathBuf,
    /// Its segment number.
    pub segment: u32,
    /// Its size in bytes.
    pub bytes: u64,
    /// Good frames.
    pub frames: u64,
    /// First and last cycle of its ticks.
    pub cycles: Option<(u64, u64)>,
    /// Damaged or undecodable frames.
    pub damaged: Vec<Damage>,
    /// Where its torn tail starts, if it ends inside a frame.
    pub torn_tail: Option<u64>,
    /// The earliest cycle its first damaged frame may be of: the cycle of the last
    /// good frame before it (the logger writes cycles in order; 0 when none is).
    pub damage_from: Option<u64>,
}

impl SegmentRead {
    /// One line per thing of this segment a reader could not read (damaged frames,
    /// the torn tail), naming the file and the byte offsets.
    pub fn notes(&self) -> Vec<String> {
        let file = self.path.display();
        let mut out = Vec::new();
        const SHOWN: usize = 5;
        match self.damaged.len() {
            0 => {}
            n if n <= SHOWN => out.extend(self.damaged.iter().map(|d| format!("{file}: {d}"))),
            n => {
                let at: Vec<String> = self.damaged[..SHOWN]
                    .iter()
                    .map(|d| d.offset().to_string())
                    .collect();
                out.push(format!(
                    "{file}: {n} damaged frames skipped, at bytes {} and {} more",
                    at.join(", "),
                    n - SHOWN
                ));
            }
        }
        if let Some(o) = self.torn_tail {
            out.push(format!(
                "{file}: ends inside the frame at byte {o} (torn tail): that partial frame is not read"
            ));
        }
        out
    }
}

/// Streams every entry of the run's segments, in file order, one segment in memory
/// at a time: `take(segment index, entry)`. Returns what each segment held.
pub fn for_each_entry(
    files: &RunFiles,
    mut take: impl FnMut(usize, &LogEntry),
) -> Result<Vec<SegmentRead>, RecordError> {
    let mut out = Vec::with_capacity(files.segments.len());
    for (i, p) in files.segments.iter().enumerate() {
        let r = LogReader::open(p)?;
        let mut seg = SegmentRead {
            path: p.clone(),
            segment: r.header().segment,
            bytes: r.bytes().len() as u64,
            frames: 0,
            cycles: None,
            damaged: Vec::new(),
            torn_tail: None,
            damage_from: None,
        };
        let mut before = None;
        let mut frames = r.frames::<LogEntry>();
        for f in frames.by_ref() {
            match f {
                Ok(f) => {
                    seg.frames += 1;
                    before = Some(f.value.stamp());
                    if let LogEntry::Tick(t) = &f.value {
                        seg.cycles = Some(seg.cycles.map_or((t.stamp, t.stamp), |(a, b)| {
                            (a.min(t.stamp), b.max(t.stamp))
                        }));
                    }
                    take(i, &f.value);
                }
                Err(Damage::Torn { offset }) => seg.torn_tail = Some(offset),
                Err(d) => {
                    seg.damage_from.get_or_insert(before.unwrap_or(0));
                    seg.damaged.push(d);
                }
            }
        }
        seg.torn_tail = seg.torn_tail.or(frames.torn_tail().map(|t| t.offset));
        out.push(seg);
    }
    Ok(out)
}

/// The logger's outages: the cycles between one segment's last cycle and the next
/// one's first, as inclusive ranges, with the segment before each.
pub fn outages(segments: &[SegmentRead]) -> Vec<(u32, u64, u64)> {
    let mut out = Vec::new();
    let mut last: Option<u64> = None;
    for s in segments {
        if let (Some(l), Some((first, end))) = (last, s.cycles) {
            if first > l + 1 {
                out.push((s.segment.saturating_sub(1), l + 1, first - 1));
            }
            last = Some(l.max(end));
        } else if let Some((_, end)) = s.cycles {
            last = Some(end);
        }
    }
    out
}

/// A whole run: every segment of its run ([`run_files`]) read and merged in cycle
/// order, and the logger's outages, the cycles between one segment's last and the
/// next one's first. [`RunLog::notes`] says what was skipped.
pub fn read_run(path: &Path) -> Result<(RunLog, Vec<(u64, u64)>), RecordError> {
    let files = run_files(path)?;
    let mut merged = RunLog::of_header(&files.header);
    let segs = for_each_entry(&files, |_, e| merged.entries.push(*e))?;
    merged.entries.sort_by_key(|e| e.order_key());
    merged.bytes = segs.iter().map(|s| s.bytes).sum();
    merged.torn_tail = segs.iter().find_map(|s| s.torn_tail);
    merged.damaged = segs.iter().flat_map(|s| s.damaged.clone()).collect();
    merged.notes = files.skipped.clone();
    merged
        .notes
        .extend(segs.iter().flat_map(SegmentRead::notes));
    let outages = outages(&segs).into_iter().map(|(_, a, b)| (a, b)).collect();
    Ok((merged, outages))
}

impl RunLog {
    /// A log of no entries yet, with the header's facts.
    fn of_header(h: &LogHeader) -> RunLog {
        RunLog {
            name: h.deployment_name.clone(),
            deployment: h.deployment.clone(),
            mode: h.mode.clone(),
            seed: h.seed,
            segment: h.segment,
            services: h
                .services
                .iter()
                .map(|s| (s.name.clone(), s.version.clone()))
                .collect(),
            ..RunLog::default()
        }
    }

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

/// How far past the furthest cycle gathered so far (past cycle 0, for the first
/// entry) an entry's cycle may be. The rows are dense by cycle: a damaged stamp must
/// not make them allocate gigabytes. 2^20 cycles are 17 min at 1 kHz and 87 min at
/// 200 Hz, far beyond a logger's outage (the supervisor restarts it within seconds).
const MAX_JUMP: u64 = 1 << 20;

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
    reach: u64,
    far: u64,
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
        let k = e.stamp();
        if k >= MAX_CYCLES || k > self.reach.saturating_add(MAX_JUMP) {
            self.far += 1;
            return;
        }
        self.reach = self.reach.max(k);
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

    /// Entries not gathered: their cycle is more than 2^20 past the furthest one
    /// before them (a damaged stamp, or a log that does not start near cycle 0).
    pub fn far(&self) -> u64 {
        self.far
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

    /// The cycle time [s]: from the first and last tick's times; `None` with fewer
    /// than two ticks.
    pub fn dt(&self) -> Option<f64> {
        let known = |(k, t): (usize, &f64)| (!t.is_nan()).then_some((k, *t));
        let (k0, t0) = self.times.iter().enumerate().find_map(known)?;
        let (k1, t1) = self.times.iter().enumerate().rev().find_map(known)?;
        (k1 > k0).then(|| (t1 - t0) / (k1 - k0) as f64)
    }

    /// The cycles of the run without a row of winch `w`, as inclusive ranges: between
    /// the run's first and last cycle (of any tick or row), those with no sensor
    /// sample of `w` (lost in damaged frames, in a logger's outage, or never sent).
    pub fn missing(&self, w: u8) -> Vec<(u64, u64)> {
        let has = |v: &Vec<Row>| -> Vec<u64> {
            v.iter()
                .filter(|r| r.stamp != NO_ROW.stamp)
                .map(|r| r.stamp)
                .collect()
        };
        let ticks: Vec<u64> = (0..self.times.len() as u64)
            .filter(|&k| !self.times[k as usize].is_nan())
            .collect();
        let all: Vec<u64> = self.winches.values().flat_map(has).chain(ticks).collect();
        let (Some(&lo), Some(&hi)) = (all.iter().min(), all.iter().max()) else {
            return Vec::new();
        };
        let rows = self.winches.get(&w).map(has).unwrap_or_default();
        let mut out = Vec::new();
        let mut next = lo;
        for k in rows.into_iter().chain(std::iter::once(hi + 1)) {
            if k > next {
                out.push((next, k - 1));
            }
            next = next.max(k + 1);
        }
        out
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

/// The rows of a run, read in a stream from every segment of its run (damaged frames
/// are skipped, as [`read_run`] does), and one line for each thing not read
/// (skipped segment files, damaged frames, torn tails).
pub fn read_rows(path: &Path) -> Result<(RowsAcc, Vec<String>), RecordError> {
    let files = run_files(path)?;
    let mut acc = RowsAcc::default();
    let segs = for_each_entry(&files, |_, e| acc.add(e))?;
    let mut notes = files.skipped;
    notes.extend(segs.iter().flat_map(SegmentRead::notes));
    if acc.far > 0 {
        notes.push(format!(
            "{}: {} entries not gathered: their cycle is more than {MAX_JUMP} past the furthest one before them",
            path.display(),
            acc.far
        ));
    }
    Ok((acc, notes))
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

/// What `winch log info` prints of the run logged at `path`: its header, every
/// segment of the run (and every file beside it skipped, with why), the logger's
/// outages in cycles and seconds, topics, cycles, gaps, misses, damage. Streamed: no
/// entry is kept, so an hour at 1 kHz of eight winches needs about the largest
/// segment's size in memory, not several times it.
pub fn info_file(path: &Path) -> Result<String, RecordError> {
    let files = run_files(path)?;
    let mut acc = InfoAcc::new();
    let segs = for_each_entry(&files, |_, e| acc.add(e))?;
    let h = &files.header;
    let mut s = String::new();
    let _ = writeln!(s, "log        {}", path.display());
    let _ = writeln!(
        s,
        "deployment {} ({} mode, seed {}, run {:016x})",
        h.deployment_name, h.mode, h.seed, h.run
    );
    let services: Vec<String> = h
        .services
        .iter()
        .map(|v| format!("{} {}", v.name, v.version))
        .collect();
    let _ = writeln!(s, "services   {}", services.join(", "));
    for seg in &segs {
        let cycles = seg.cycles.map_or("no cycles".to_string(), |(a, b)| {
            format!("cycles {a}..={b}")
        });
        let _ = writeln!(
            s,
            "segment {:<2} {}: {cycles}, {} frames, {} bytes",
            seg.segment,
            seg.path.display(),
            seg.frames,
            seg.bytes
        );
    }
    for skipped in &files.skipped {
        let _ = writeln!(s, "note       {skipped}");
    }
    let t: Vec<String> = acc
        .topics
        .iter()
        .map(|(k, v)| format!("{k} ({v})"))
        .collect();
    let _ = writeln!(s, "topics     {}", t.join(", "));
    let _ = writeln!(s, "winches    {:?}", acc.winches.iter().collect::<Vec<_>>());
    acc.ticks.sort_unstable();
    acc.ticks.dedup();
    let mut dt = None;
    match (acc.ticks.first(), acc.ticks.last()) {
        (Some(&a), Some(&b)) => {
            if b > a {
                dt = Some((acc.t1 - acc.t0) / (b - a) as f64);
            }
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
    let outages = outages(&segs);
    if outages.is_empty() {
        let _ = writeln!(s, "outages    none");
    }
    for (seg, a, b) in outages {
        let n = b - a + 1;
        let secs = dt.map_or(String::new(), |dt| format!(", {:.3} s", n as f64 * dt));
        let _ = writeln!(
            s,
            "outage     cycles {a}..={b} ({n} cycles{secs}): the logger was down between segments {seg} and {}",
            seg + 1
        );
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
    let bytes: u64 = segs.iter().map(|g| g.bytes).sum();
    let _ = writeln!(s, "frames     {} ({} bytes)", acc.frames, bytes);
    let many = segs.len() > 1;
    let file = |g: &SegmentRead| match many {
        true => format!("{}: ", g.path.display()),
        false => String::new(),
    };
    for g in &segs {
        for d in &g.damaged {
            let _ = writeln!(s, "damaged    {}{d}", file(g));
        }
    }
    let torn: Vec<&SegmentRead> = segs.iter().filter(|g| g.torn_tail.is_some()).collect();
    if torn.is_empty() {
        let _ = writeln!(s, "torn tail  none");
    }
    for g in torn {
        let _ = writeln!(
            s,
            "torn tail  {}at byte {} (the writer stopped mid-frame; everything before is intact)",
            file(g),
            g.torn_tail.unwrap_or(0)
        );
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{LogHeader, LogWriter};
    use msgs::{Sensor, Tick, TruthMsg};

    #[test]
    fn info_names_gaps_misses_and_the_torn_tail() {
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
        assert!(streamed.contains("segment 0  "), "{streamed}");
        assert!(streamed.contains("outages    none"), "{streamed}");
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
        let (acc, notes) = read_rows(&path).unwrap();
        assert!(notes.is_empty(), "{notes:?}");
        assert_eq!(acc.missing(1), vec![(10, 12)]);
        assert_eq!(acc.dt(), Some(0.005));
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

    /// Segments 0 and 1 of run A with an outage between, then an empty file, a stale
    /// segment of run B and a file numbered wrong.
    #[test]
    fn only_the_segments_of_segment_0s_run_are_read_and_the_rest_are_named() {
        let dir = std::env::temp_dir().join(format!("winch-segs-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("run.wlog");
        let header = |seed: u64, seg: u32| {
            let mut h = LogHeader::new("x = 1\n", "t", seed, "realtime");
            h.identify(seed * 1000);
            h.segment = seg;
            h
        };
        let write = |file: &Path, h: &LogHeader, cycles: std::ops::Range<u64>| {
            let mut w = LogWriter::create(file, h).unwrap();
            for k in cycles {
                let tick = Tick {
                    stamp: k,
                    t: k as f64 * 0.005,
                    ..Tick::default()
                };
                w.append(&LogEntry::Tick(tick)).unwrap();
                let sensor = Sensor {
                    stamp: k,
                    ..Sensor::default()
                };
                w.append(&LogEntry::Sensor(0, sensor)).unwrap();
            }
            w.flush().unwrap();
        };
        write(&path, &header(2, 0), 0..10);
        write(&segment_path(&path, 1), &header(2, 1), 13..20);
        std::fs::write(segment_path(&path, 2), b"").unwrap();
        write(&segment_path(&path, 3), &header(1, 3), 0..30);
        write(&segment_path(&path, 4), &header(2, 7), 40..50);
        let files = run_files(&path).unwrap();
        assert_eq!(files.segments.len(), 2);
        assert_eq!(files.skipped.len(), 3, "{:?}", files.skipped);
        assert!(
            files.skipped[0].contains("run.2.wlog: empty"),
            "{:?}",
            files.skipped
        );
        assert!(
            files.skipped[1]
                .contains("run.3.wlog: a segment of another run (deployment t, realtime, seed 1"),
            "{:?}",
            files.skipped
        );
        assert!(
            files.skipped[2].contains("says segment 7, not 4"),
            "{:?}",
            files.skipped
        );
        let (log, outages) = read_run(&path).unwrap();
        assert_eq!(outages, vec![(10, 12)]);
        assert_eq!(
            log.span().unwrap().last,
            19,
            "nothing of the stale segments"
        );
        assert_eq!(log.notes.len(), 3);
        let (acc, notes) = read_rows(&path).unwrap();
        assert_eq!(acc.rows(0).len(), 17);
        assert_eq!(notes, files.skipped);
        let info = info_file(&path).unwrap();
        for want in [
            "segment 0  ",
            "segment 1  ",
            "run.1.wlog: cycles 13..=19, 14 frames",
            "outage     cycles 10..=12 (3 cycles, 0.015 s): the logger was down between segments 0 and 1",
            "note       skipped ",
            "gaps       10..=12",
        ] {
            assert!(info.contains(want), "{want:?} not in\n{info}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_stamp_far_past_the_run_is_not_gathered_into_rows() {
        let mut acc = RowsAcc::default();
        for k in [0u64, 1, 2, 1 << 30, 3, (1 << 20) + 4, (1 << 20) + 3] {
            acc.add(&LogEntry::Sensor(
                0,
                Sensor {
                    stamp: k,
                    ..Sensor::default()
                },
            ));
        }
        let stamps: Vec<u64> = acc.rows(0).iter().map(|r| r.stamp).collect();
        assert_eq!(stamps, vec![0, 1, 2, 3, (1 << 20) + 3]);
        assert_eq!(acc.far(), 2);
    }

    #[test]
    fn a_logger_writes_segment_0_into_a_reserved_path_and_a_restarted_one_the_next() {
        let dir = std::env::temp_dir().join(format!("winch-next-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("run.wlog");
        let mut h = LogHeader::new("x = 1\n", "t", 3, "realtime");
        // free, then reserved (empty): segment 0, no identity yet
        assert_eq!(next_segment(&path, &h).unwrap(), (path.clone(), 0, None));
        crate::reserve(&path).unwrap();
        assert!(matches!(
            crate::reserve(&path),
            Err(RecordError::Exists { .. })
        ));
        assert_eq!(next_segment(&path, &h).unwrap(), (path.clone(), 0, None));
        h.identify(42);
        LogWriter::create_or_fill(&path, &h)
            .unwrap()
            .flush()
            .unwrap();
        assert!(matches!(
            LogWriter::create_or_fill(&path, &h),
            Err(RecordError::Exists { .. })
        ));
        // a restart: the next segment, with segment 0's identity
        let fresh = LogHeader::new("x = 1\n", "t", 3, "realtime");
        let one = segment_path(&path, 1);
        assert_eq!(
            next_segment(&path, &fresh).unwrap(),
            (one.clone(), 1, Some(h.run))
        );
        std::fs::write(&one, b"").unwrap();
        assert_eq!(next_segment(&path, &fresh).unwrap().1, 2);
        // another run's segment 0 is refused
        let other = LogHeader::new("x = 1\n", "t", 4, "realtime");
        let e = next_segment(&path, &other).unwrap_err().to_string();
        assert!(
            e.contains("run.wlog: the log of another run (deployment t, realtime, seed 3"),
            "{e}"
        );
        assert_eq!(segments_beside(&path), vec![one]);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_full_disk_is_told_apart_from_other_write_errors() {
        let io = |kind| RecordError::Io {
            path: "x".into(),
            source: std::io::Error::from(kind),
        };
        assert!(io(std::io::ErrorKind::StorageFull).is_disk_full());
        assert!(io(std::io::ErrorKind::QuotaExceeded).is_disk_full());
        assert!(!io(std::io::ErrorKind::PermissionDenied).is_disk_full());
        assert!(std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .and_then(|mut f| std::io::Write::write_all(&mut f, b"x"))
            .map_err(|source| RecordError::Io {
                path: "/dev/full".into(),
                source
            })
            .unwrap_err()
            .is_disk_full());
    }
}
