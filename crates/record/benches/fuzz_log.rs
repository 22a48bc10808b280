//! Fuzzing of the run log reader, run as a benchmark (stable Rust, no harness):
//! `cargo bench -p record --bench fuzz_log [-- INPUTS [SEED]]`.
//!
//! Seed logs are written by the [`LogWriter`] with the stack's own entries (one and
//! four winches, the lab's motion, dropped-sample records, a realtime header, stamps
//! of every varint width, a log of no frames; `FUZZ_LOG=FILE` adds a log of a real run). Each input is one of them
//! mutated by a seeded PRNG, one to three times: bit flips, byte inserts and deletes,
//! truncations, splices from another log, length-field edits, payload edits with the
//! frame's CRC made good again (so that the decoder, not only the integrity check,
//! sees the damage), frames duplicated or swapped, zero-filled regions. Every input
//! is opened, its frames iterated and summarised, its entries gathered into rows
//! (missing cycles, motion, the run's result figures); every 1000th is also written
//! to a file and read as a run (`log info`, export's rows, `log dump`'s merge) with a
//! segment beside it.
//!
//! Each input runs under `catch_unwind` (a panic is counted, the first few are shown
//! with how to reproduce them) and against a time bound (an input over it is run
//! again, and counted as a hang if it is over it again: the machine may have been
//! busy; a watchdog thread ends the bench if one never returns). It prints the
//! count, the panics, the hangs and the inputs per second, and fails unless both
//! are zero. `FUZZ_ONLY=I` runs input I alone, as the full run made it.

use msgs::{
    DriveState, DroppedMsg, EstimateMsg, ForceCmd, LogEntry, MotionMsg, Sensor, ServoCmd, Tick,
    TruthMsg,
};
use record::runlog::{self, RowsAcc};
use record::{LogHeader, LogReader, LogWriter, MODE_LOCKSTEP, MODE_REALTIME, PREAMBLE_LEN};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// An input taking longer than this is a hang.
const BOUND: Duration = Duration::from_millis(250);
/// A watchdog ends the bench if one input takes longer than this.
const NEVER: Duration = Duration::from_secs(20);

fn entries(k: u64, winches: u8, platform: bool) -> Vec<LogEntry> {
    let t = k as f64 * 0.005;
    let mut out = vec![LogEntry::Tick(Tick {
        stamp: k,
        t,
        release_ns: k * 5_000_000,
        ..Tick::default()
    })];
    if platform {
        out.push(LogEntry::Motion(MotionMsg {
            stamp: k,
            pose: [t.sin(), t.cos(), 0.01 * t],
            vel: [0.1, -0.2, 0.0],
            valid: 1,
            ..MotionMsg::default()
        }));
    }
    for i in 0..winches {
        let f = 100.0 + (t * 3.0 + f64::from(i)).sin() * 20.0;
        out.push(LogEntry::Sensor(
            i,
            Sensor {
                stamp: k,
                theta_w: 0.3 * t,
                theta_s: 0.31 * t,
                f,
                valid: 1,
                sent_us: 12.5,
                ..Sensor::default()
            },
        ));
        out.push(LogEntry::ForceCmd(
            i,
            ForceCmd {
                stamp: k + 2,
                f_c: f + 1.0,
                f_c_at_sample: f,
                ..ForceCmd::default()
            },
        ));
        out.push(LogEntry::Estimate(
            i,
            EstimateMsg {
                stamp: k,
                sensor_stamp: k,
                force_stamp: k,
                generation: 1,
                ..EstimateMsg::default()
            },
        ));
        out.push(LogEntry::ServoCmd(
            i,
            ServoCmd {
                stamp: k,
                theta_c: 0.32 * t,
                sensor_stamp: k,
                force_stamp: k,
                estimate_stamp: k,
                ..ServoCmd::default()
            },
        ));
        out.push(LogEntry::ServoState(
            i,
            DriveState {
                stamp: k,
                theta_target: 0.32 * t,
                ..DriveState::default()
            },
        ));
        out.push(LogEntry::Truth(
            i,
            TruthMsg {
                stamp: k,
                f,
                missed: u8::from(k % 17 == 3),
                release_lateness_us: 20.0,
                ..TruthMsg::default()
            },
        ));
    }
    if k % 9 == 4 {
        out.push(LogEntry::Dropped(DroppedMsg {
            stamp: k,
            topic: 1,
            winch: 0,
            count: 3,
        }));
    }
    out
}

/// A log written by the LogWriter: `cycles` of `winches` winches.
fn seed_log(
    cycles: std::ops::Range<u64>,
    winches: u8,
    platform: bool,
    mode: &str,
    segment: u32,
) -> Vec<u8> {
    let deployment = format!("[deployment]\nname = \"fuzz\"\nwinches = {winches}\n");
    let mut h = LogHeader::new(&deployment, "fuzz", 7, mode);
    h.segment = segment;
    h.wall_clock_unix_ms = if mode == MODE_REALTIME {
        1_765_000_000_000
    } else {
        0
    };
    h.identify(h.wall_clock_unix_ms);
    let mut w = LogWriter::new(Vec::new(), &h).expect("a header");
    for k in cycles {
        for e in entries(k, winches, platform) {
            w.append(&e).expect("an entry");
        }
    }
    w.into_inner().expect("bytes")
}

/// Byte offsets of the whole frames of an unmutated log (the header frame first).
fn frame_offsets(bytes: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut pos = PREAMBLE_LEN;
    while pos + 8 <= bytes.len() {
        let len = u32::from_le_bytes(bytes[pos..pos + 4].try_into().unwrap()) as usize;
        if pos + 8 + len > bytes.len() {
            break;
        }
        out.push((pos, len));
        pos += 8 + len;
    }
    out
}

fn fix_crc(bytes: &mut [u8], pos: usize, len: usize) {
    let mut h = crc32fast::Hasher::new();
    h.update(&bytes[pos..pos + 4]);
    h.update(&bytes[pos + 8..pos + 8 + len]);
    bytes[pos + 4..pos + 8].copy_from_slice(&h.finalize().to_le_bytes());
}

struct Seed {
    bytes: Vec<u8>,
    frames: Vec<(usize, usize)>,
}

/// A small xorshift PRNG seeded from `dsp::Rng` (one stream per input, so that an
/// input is reproduced from its index alone).
struct Prng(u64);

impl Prng {
    fn below(&mut self, n: usize) -> usize {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        if n == 0 {
            0
        } else {
            (self.0 % n as u64) as usize
        }
    }
    fn byte(&mut self) -> u8 {
        self.below(256) as u8
    }
}

/// One mutation of `b` (which started as `seeds[s]`), by kind.
fn mutate(b: &mut Vec<u8>, seed: &Seed, other: &Seed, r: &mut Prng) -> &'static str {
    let n = b.len().max(1);
    match r.below(10) {
        0 => {
            for _ in 0..1 + r.below(8) {
                let i = r.below(b.len());
                if let Some(x) = b.get_mut(i) {
                    *x ^= 1 << r.below(8);
                }
            }
            "bit flips"
        }
        1 => {
            let at = r.below(n);
            let k = 1 + r.below(16);
            let ins: Vec<u8> = (0..k).map(|_| r.byte()).collect();
            b.splice(at.min(b.len())..at.min(b.len()), ins);
            "byte insert"
        }
        2 => {
            let at = r.below(n).min(b.len());
            let end = (at + 1 + r.below(64)).min(b.len());
            b.drain(at..end);
            "byte delete"
        }
        3 => {
            b.truncate(r.below(n + 1));
            "truncation"
        }
        4 => {
            let from = r.below(other.bytes.len());
            let end = (from + 1 + r.below(2048)).min(other.bytes.len());
            let at = r.below(n).min(b.len());
            let cut = (at + r.below(2048)).min(b.len());
            b.splice(at..cut, other.bytes[from..end].iter().copied());
            "splice"
        }
        5 => {
            if let Some(&(pos, len)) = seed.frames.get(r.below(seed.frames.len())) {
                if pos + 4 <= b.len() {
                    let v: u32 = match r.below(6) {
                        0 => 0,
                        1 => record::MAX_FRAME_LEN,
                        2 => record::MAX_FRAME_LEN + 1,
                        3 => u32::MAX,
                        4 => (len as u32)
                            .wrapping_add(r.below(16) as u32)
                            .wrapping_sub(8),
                        _ => r.below(1 << 20) as u32,
                    };
                    b[pos..pos + 4].copy_from_slice(&v.to_le_bytes());
                    if r.below(2) == 0 {
                        // a length that agrees with its CRC: only the sizes are wrong
                        let end = (pos + 8 + v as usize).min(b.len());
                        if end >= pos + 8 {
                            let mut h = crc32fast::Hasher::new();
                            h.update(&b[pos..pos + 4]);
                            h.update(&b[pos + 8..end]);
                            b[pos + 4..pos + 8].copy_from_slice(&h.finalize().to_le_bytes());
                        }
                    }
                }
            }
            "length edit"
        }
        6 => {
            // the payload damaged, the CRC made good: the decoder sees it
            if let Some(&(pos, len)) = seed.frames.get(r.below(seed.frames.len())) {
                if len > 0 && pos + 8 + len <= b.len() {
                    for _ in 0..1 + r.below(4) {
                        let i = pos + 8 + r.below(len);
                        b[i] = match r.below(3) {
                            0 => b[i] ^ (1 << r.below(8)),
                            1 => 0xff,
                            _ => r.byte(),
                        };
                    }
                    fix_crc(b, pos, len);
                }
            }
            "payload edit, CRC fixed"
        }
        7 => {
            // a whole frame twice, or two swapped: intact frames out of order
            let f = &seed.frames;
            if f.len() > 2 {
                let (i, j) = (1 + r.below(f.len() - 1), 1 + r.below(f.len() - 1));
                let (a, b_) = (f[i.min(j)], f[i.max(j)]);
                let (ae, be) = (a.0 + 8 + a.1, b_.0 + 8 + b_.1);
                if be <= b.len() {
                    let fa = b[a.0..ae].to_vec();
                    let fb = b[b_.0..be].to_vec();
                    if r.below(2) == 0 || i == j {
                        b.splice(ae..ae, fa);
                    } else {
                        b.splice(b_.0..be, fa);
                        b.splice(a.0..ae, fb);
                    }
                }
            }
            "frames duplicated or swapped"
        }
        8 => {
            let at = r.below(n).min(b.len());
            let end = (at + 1 + r.below(4096)).min(b.len());
            b[at..end].fill(0);
            "zero fill"
        }
        _ => {
            let i = r.below(b.len().max(1));
            if let Some(x) = b.get_mut(i) {
                *x = [0, 0xff, 0x7f, 0x80, 251, 252, 253][r.below(7)];
            }
            "interesting byte"
        }
    }
}

/// How deep the inputs reached: opened as a log, with a frame failing its CRC or
/// length check, with an intact frame that does not decode, with a torn tail, with a
/// stamp too far to be gathered into rows.
static REACHED: [AtomicU64; 5] = [const { AtomicU64::new(0) }; 5];

/// What the reader does with one input (the result is kept from the optimiser).
fn read(bytes: Vec<u8>) -> u64 {
    let Ok(r) = LogReader::from_bytes(bytes) else {
        return 1;
    };
    let mut acc = RowsAcc::default();
    let mut n = 0u64;
    let mut seen = [true, false, false, false, false];
    for f in r.frames::<LogEntry>() {
        match f {
            Ok(f) => {
                acc.add(&f.value);
                n += f.offset & 0xff;
            }
            Err(d) => {
                seen[match d {
                    record::Damage::BadCrc { .. } => 1,
                    record::Damage::Undecodable { .. } => 2,
                    record::Damage::Torn { .. } => 3,
                }] = true;
                n += (d.offset() & 0xf) + d.to_string().len() as u64;
            }
        }
    }
    seen[4] = acc.far() > 0;
    for (c, s) in REACHED.iter().zip(seen) {
        c.fetch_add(u64::from(s), Ordering::Relaxed);
    }
    let s = r.summary::<LogEntry>();
    n += s.frames + s.damaged.len() as u64;
    for w in acc.winches() {
        n += acc.rows(w).len() as u64 + acc.missing(w).len() as u64;
    }
    n += acc.motion_csv().map_or(0, |m| m.len() as u64);
    n += acc.dt().map_or(0, |d| d.to_bits() & 1);
    let sum = runlog::summarize_rows(&acc);
    n + sum.cycles + sum.missed
}

/// The file-based readers, on an input written as a log with a segment beside it.
fn read_files(dir: &std::path::Path, bytes: &[u8], segment: &[u8]) -> u64 {
    let p = dir.join("fuzz.wlog");
    let _ = std::fs::write(&p, bytes);
    let _ = std::fs::write(runlog::segment_path(&p, 1), segment);
    let mut n = 0;
    if let Ok(i) = runlog::info_file(&p) {
        n += i.len() as u64;
    }
    if let Ok((acc, notes)) = runlog::read_rows(&p) {
        n += acc.winches().len() as u64 + notes.len() as u64;
    }
    if let Ok((log, outages)) = runlog::read_run(&p) {
        n += log.entries.len() as u64 + outages.len() as u64;
    }
    if let Ok(h) = LogReader::read_header(&p) {
        n += h.seed;
    }
    n
}

fn main() {
    let mut args = std::env::args().skip(1).filter(|a| !a.starts_with("--"));
    let inputs: u64 = args
        .next()
        .and_then(|a| a.parse().ok())
        .unwrap_or(1_000_000);
    let seed: u64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(1);

    let mut logs = vec![
        seed_log(0..6, 1, false, MODE_LOCKSTEP, 0),
        seed_log(0..20, 1, false, MODE_REALTIME, 0),
        seed_log(0..4, 4, true, MODE_LOCKSTEP, 0),
        seed_log(3000..3003, 2, false, MODE_REALTIME, 1),
        // stamps of two-, four- and eight-byte varints
        seed_log(248..254, 1, false, MODE_LOCKSTEP, 0),
        seed_log((1 << 32) - 2..(1 << 32) + 1, 1, false, MODE_REALTIME, 0),
        seed_log(0..0, 1, false, MODE_LOCKSTEP, 0),
    ];
    if let Ok(p) = std::env::var("FUZZ_LOG") {
        logs.push(std::fs::read(&p).unwrap_or_else(|e| panic!("FUZZ_LOG={p}: {e}")));
    }
    let seeds: Vec<Seed> = logs
        .into_iter()
        .map(|bytes| Seed {
            frames: frame_offsets(&bytes),
            bytes,
        })
        .collect();
    let sizes: Vec<String> = seeds.iter().map(|s| s.bytes.len().to_string()).collect();
    println!(
        "fuzz_log: {inputs} inputs from seed {seed}, {} seed logs ({} bytes), time bound {} ms per input",
        seeds.len(),
        sizes.join(", "),
        BOUND.as_millis()
    );
    let dir = std::env::temp_dir().join(format!("winch-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temp dir");

    // a panic is counted here, not printed by the default hook
    let panics = Arc::new(AtomicU64::new(0));
    std::panic::set_hook(Box::new(|_| {}));
    // the watchdog: the input running and since when (ms since start; 0: none)
    let start = Instant::now();
    let running = Arc::new((AtomicU64::new(u64::MAX), AtomicU64::new(0)));
    {
        let running = running.clone();
        std::thread::spawn(move || loop {
            std::thread::sleep(Duration::from_millis(500));
            let (input, since) = (
                running.0.load(Ordering::SeqCst),
                running.1.load(Ordering::SeqCst),
            );
            let now = start.elapsed().as_millis() as u64;
            if input != u64::MAX
                && since > 0
                && now.saturating_sub(since) > NEVER.as_millis() as u64
            {
                eprintln!(
                    "fuzz_log: input {input} has run for over {} s: a hang (reproduce: FUZZ_ONLY={input} cargo bench -p record --bench fuzz_log -- {inputs} {seed})",
                    NEVER.as_secs()
                );
                std::process::exit(2);
            }
        });
    }
    let mut hangs = 0u64;
    let mut ran = 0u64;
    let mut shown = 0;
    let mut sink = 0u64;
    let mut by_kind: std::collections::BTreeMap<&str, u64> = Default::default();
    // FUZZ_ONLY=I runs input I alone (as it was in the full run), to reproduce it
    let only: Option<u64> = std::env::var("FUZZ_ONLY").ok().and_then(|v| v.parse().ok());
    let mut rng = dsp::Rng::new(seed);
    for i in 0..inputs {
        let mut r = Prng(rng.next_u64() | 1);
        if only.is_some_and(|o| o != i) {
            continue;
        }
        let s = r.below(seeds.len());
        let o = r.below(seeds.len());
        let mut b = seeds[s].bytes.clone();
        let mut kinds = Vec::new();
        for _ in 0..1 + r.below(3) {
            let k = mutate(&mut b, &seeds[s], &seeds[o], &mut r);
            *by_kind.entry(k).or_default() += 1;
            kinds.push(k);
        }
        running
            .1
            .store(start.elapsed().as_millis() as u64 + 1, Ordering::SeqCst);
        running.0.store(i, Ordering::SeqCst);
        let files = i % 1000 == 0;
        let run = || {
            let t0 = Instant::now();
            let result = catch_unwind(AssertUnwindSafe(|| {
                let mut n = read(b.clone());
                let t_read = t0.elapsed();
                if files {
                    n += read_files(&dir, &b, &seeds[o].bytes);
                }
                if only.is_some() {
                    eprintln!(
                        "fuzz_log: input {i} ({kinds:?} of seed log {s}, {} bytes): read {t_read:?}, in all {:?}",
                        b.len(),
                        t0.elapsed()
                    );
                }
                n
            }));
            (result, t0.elapsed())
        };
        let (mut result, mut took) = run();
        if took > BOUND {
            // this machine is shared: an input over the bound once may have been
            // descheduled; a hang is over it twice
            (result, took) = run();
        }
        running.0.store(u64::MAX, Ordering::SeqCst);
        ran += 1;
        match result {
            Ok(n) => sink = sink.wrapping_add(n),
            Err(e) => {
                panics.fetch_add(1, Ordering::SeqCst);
                if shown < 5 {
                    shown += 1;
                    let msg = e
                        .downcast_ref::<String>()
                        .cloned()
                        .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
                        .unwrap_or_default();
                    eprintln!(
                        "fuzz_log: input {i} ({kinds:?} of seed log {s}) panicked: {msg} (reproduce: FUZZ_ONLY={i} cargo bench -p record --bench fuzz_log -- {inputs} {seed})"
                    );
                }
            }
        }
        if took > BOUND {
            hangs += 1;
            if hangs <= 5 {
                eprintln!(
                    "fuzz_log: input {i} ({kinds:?} of seed log {s}) took {} ms twice (reproduce: FUZZ_ONLY={i} cargo bench -p record --bench fuzz_log -- {inputs} {seed})",
                    took.as_millis()
                );
            }
        }
    }
    let secs = start.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&dir);
    let kinds: Vec<String> = by_kind.iter().map(|(k, n)| format!("{k} {n}")).collect();
    println!("fuzz_log: mutations: {}", kinds.join(", "));
    let r: Vec<u64> = REACHED.iter().map(|c| c.load(Ordering::Relaxed)).collect();
    println!(
        "fuzz_log: inputs that opened as a log {}, with a bad CRC or length {}, an intact frame that does not decode {}, a torn tail {}, a stamp too far for the rows {}",
        r[0], r[1], r[2], r[3], r[4]
    );
    let panics = panics.load(Ordering::SeqCst);
    println!(
        "fuzz_log: {ran} inputs, {panics} panics, {hangs} hangs (over {} ms twice), {:.1} s, {:.0} inputs/s (checksum {:x})",
        BOUND.as_millis(),
        secs,
        ran as f64 / secs,
        sink & 0xffff
    );
    if panics > 0 || hangs > 0 {
        std::process::exit(1);
    }
}
