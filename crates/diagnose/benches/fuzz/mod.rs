//! A small fuzz harness on stable Rust, shared by the fuzz benches of `diagnose`,
//! `canopen` and `runtime` (they include this file with `#[path]`): a seeded PRNG,
//! mutators of real text inputs, and a runner that counts inputs, panics (one
//! `catch_unwind` per input, the site of each kind kept with its first input) and
//! hangs (a watchdog thread bounds each input's time), and prints inputs/s.
//!
//! `FUZZ_INPUTS=N` overrides every target's count, `FUZZ_SEED=S` the seed,
//! `FUZZ_VERBOSE=1` lists the kinds of error messages seen. A panic or a
//! hang makes the bench exit non-zero after its summary; the inputs are written to
//! `$TMPDIR/winch-fuzz/`.

#![allow(dead_code)] // each bench uses part of it

use std::collections::BTreeMap;
use std::panic::{self, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// SplitMix64: small, fast, and the same stream on every machine.
pub struct Rng(u64);

impl Rng {
    /// A generator from `seed`.
    pub fn new(seed: u64) -> Self {
        Rng(seed ^ 0x9E37_79B9_7F4A_7C15)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (0 for `n == 0`).
    pub fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next_u64() % n as u64) as usize
        }
    }

    /// True with probability `1/n`.
    pub fn one_in(&mut self, n: usize) -> bool {
        self.below(n) == 0
    }

    /// One element of a non-empty slice.
    pub fn pick<'a, T>(&mut self, xs: &'a [T]) -> &'a T {
        &xs[self.below(xs.len())]
    }

    /// A number for a text file: an extreme, a random double (any bit pattern), or a
    /// random magnitude and sign.
    pub fn number(&mut self) -> String {
        match self.below(3) {
            0 => self.pick(EXTREMES).to_string(),
            1 => format!("{:?}", f64::from_bits(self.next_u64())),
            _ => {
                let m = 10f64.powi(self.below(40) as i32 - 20);
                let sign = if self.one_in(2) { -1.0 } else { 1.0 };
                format!("{}", sign * m * (self.below(1000) as f64 / 100.0))
            }
        }
    }
}

/// Numbers that break parsers and arithmetic: overflow, signed zero, NaN, infinities,
/// subnormals, integers beyond 64 bits, and things that only look like numbers.
pub const EXTREMES: &[&str] = &[
    "1e308",
    "-1e308",
    "1.7976931348623157e308",
    "1e309",
    "-1e400",
    "-0",
    "-0.0",
    "0",
    "NaN",
    "nan",
    "-nan",
    "inf",
    "-inf",
    "+inf",
    "infinity",
    "4.9e-324",
    "1e-320",
    "2.2250738585072014e-308",
    "18446744073709551615",
    "18446744073709551616",
    "9223372036854775807",
    "-9223372036854775809",
    "340282366920938463463374607431768211456",
    "4294967296",
    "65536",
    "256",
    "-1",
    "1e6",
    "1000001",
    "0x7FF",
    "1_000",
    "1e",
    "e5",
    ".",
    "+",
    "-",
    "\"\"",
    "\"1.0\"",
    "true",
    "[]",
    "{}",
];

/// Bytes worth inserting into text formats.
const SPECIAL: &[u8] = b"\n\r,=[]{}\"'#.-+e \t\x00\xEF\xBB\xBF\xFF\xC3";

/// Byte ranges of the numbers in `s` (runs of `[0-9.eE+-_]` holding a digit, or a
/// `nan`/`inf`), for swapping in extremes.
fn numbers(s: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < s.len() {
        let num = |b: u8| b.is_ascii_digit() || b"._eE+-".contains(&b);
        if num(s[i]) {
            let start = i;
            while i < s.len() && num(s[i]) {
                i += 1;
            }
            if s[start..i].iter().any(u8::is_ascii_digit) {
                out.push((start, i));
            }
        } else {
            i += 1;
        }
    }
    out
}

/// Byte ranges of identifiers that are keys: a TOML `key =`, a `[table]` name part, or
/// a CSV header cell (line 1 split at commas).
fn keys(s: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut line_start = 0;
    for (ln, line) in s.split(|&b| b == b'\n').enumerate() {
        let ident = |b: u8| b.is_ascii_alphanumeric() || b == b'_';
        let mut i = 0;
        while i < line.len() {
            if ident(line[i]) && !line[i].is_ascii_digit() {
                let start = i;
                while i < line.len() && ident(line[i]) {
                    i += 1;
                }
                let rest = line[i..].iter().find(|b| !b.is_ascii_whitespace());
                let before = line[..start]
                    .iter()
                    .rev()
                    .find(|b| !b.is_ascii_whitespace());
                let is_key = ln == 0
                    || matches!(rest, Some(b'=') | Some(b']') | Some(b'.'))
                    || matches!(before, Some(b'[') | Some(b'.'));
                if is_key {
                    out.push((line_start + start, line_start + i));
                }
            } else {
                i += 1;
            }
        }
        line_start += line.len() + 1;
    }
    out
}

/// Byte offsets of line starts.
fn line_starts(s: &[u8]) -> Vec<usize> {
    std::iter::once(0)
        .chain(
            s.iter()
                .enumerate()
                .filter(|(_, &b)| b == b'\n')
                .map(|(i, _)| i + 1),
        )
        .filter(|&i| i <= s.len())
        .collect()
}

/// Largest input a mutation grows to.
const MAX_LEN: usize = 1 << 20;

/// One to four mutations of `seed` (another of `seeds` may be spliced in): bit flips,
/// byte and line inserts, deletions, truncation, numbers swapped for extremes, key
/// renames, line swaps, splices, repeats.
pub fn mutate(rng: &mut Rng, seeds: &[Vec<u8>], seed: &[u8]) -> Vec<u8> {
    let mut s = seed.to_vec();
    for _ in 0..1 + rng.below(4) {
        mutate_once(rng, seeds, &mut s);
        s.truncate(MAX_LEN);
    }
    s
}

fn mutate_once(rng: &mut Rng, seeds: &[Vec<u8>], s: &mut Vec<u8>) {
    let len = s.len();
    match rng.below(12) {
        0 if len > 0 => {
            let i = rng.below(len);
            s[i] ^= 1 << rng.below(8);
        }
        1 => {
            let b = if rng.one_in(2) {
                *rng.pick(SPECIAL)
            } else {
                rng.next_u64() as u8
            };
            s.insert(rng.below(len + 1), b);
        }
        2 if len > 0 => {
            let i = rng.below(len);
            let n = (1 + rng.below(8)).min(len - i);
            s.drain(i..i + n);
        }
        3 => {
            // a line of this or another seed, or of junk, at a line start
            let starts = line_starts(s);
            let at = *rng.pick(&starts);
            let other = rng.pick(seeds);
            let ls = line_starts(other);
            let from = *rng.pick(&ls);
            let to = other[from..]
                .iter()
                .position(|&b| b == b'\n')
                .map_or(other.len(), |p| from + p + 1);
            let mut line = other[from..to].to_vec();
            if rng.one_in(4) {
                line = format!("{} = {}\n", rng.number(), rng.number()).into_bytes();
            }
            s.splice(at..at, line);
        }
        4 => {
            let starts = line_starts(s);
            let at = *rng.pick(&starts);
            let end = s[at..]
                .iter()
                .position(|&b| b == b'\n')
                .map_or(len, |p| at + p + 1);
            s.drain(at..end);
        }
        5 => s.truncate(rng.below(len + 1)),
        6 | 7 => {
            let nums = numbers(s);
            if !nums.is_empty() {
                let (a, b) = *rng.pick(&nums);
                s.splice(a..b, rng.number().into_bytes());
            }
        }
        8 => {
            let ks = keys(s);
            if !ks.is_empty() {
                let (a, b) = *rng.pick(&ks);
                let new: Vec<u8> = match rng.below(4) {
                    0 => {
                        let (c, d) = *rng.pick(&ks);
                        s[c..d].to_vec()
                    }
                    1 => s[a..b].iter().map(|c| c.to_ascii_uppercase()).collect(),
                    2 => s[a..b - 1].to_vec(),
                    _ => [&s[a..b], b"x".as_slice()].concat(),
                };
                s.splice(a..b, new);
            }
        }
        9 => {
            let starts = line_starts(s);
            if starts.len() > 2 {
                let i = rng.below(starts.len() - 1);
                let j = rng.below(starts.len() - 1);
                let line = |k: usize| s[starts[k]..starts[k + 1]].to_vec();
                let (li, lj) = (line(i), line(j));
                if i != j {
                    let (lo, hi) = if i < j { (i, j) } else { (j, i) };
                    let (a, b) = if i < j { (li, lj) } else { (lj, li) };
                    s.splice(starts[hi]..starts[hi + 1], a);
                    s.splice(starts[lo]..starts[lo + 1], b);
                }
            }
        }
        10 => {
            let other = rng.pick(seeds);
            let a = rng.below(other.len() + 1);
            let b = (a + rng.below(256)).min(other.len());
            let at = rng.below(len + 1);
            let end = (at + rng.below(64)).min(len);
            s.splice(at..end, other[a..b].to_vec());
        }
        _ if len > 0 => {
            let a = rng.below(len);
            let b = (a + 1 + rng.below(64)).min(len);
            let chunk = s[a..b].to_vec();
            for _ in 0..rng.below(200) {
                s.splice(a..a, chunk.iter().copied());
            }
        }
        _ => s.push(rng.next_u64() as u8),
    }
}

/// A kind of panic: where, and the first input that raised it.
struct PanicSite {
    count: u64,
    message: String,
    input: Vec<u8>,
}

/// What one target's run found.
pub struct Summary {
    /// Target name.
    pub name: String,
    /// Inputs run.
    pub inputs: u64,
    /// Inputs the parser accepted.
    pub accepted: u64,
    /// Inputs that panicked.
    pub panics: u64,
    /// Inputs over the time bound.
    pub hangs: u64,
    /// Inputs that aborted the process (only [`run_isolated`] survives them).
    pub crashes: u64,
    /// Errors that are not one line.
    pub bad_messages: u64,
    /// Wall time.
    pub elapsed: Duration,
    /// Slowest input.
    pub slowest: Duration,
}

impl Summary {
    /// Whether nothing was found.
    pub fn clean(&self) -> bool {
        self.panics == 0 && self.hangs == 0 && self.crashes == 0 && self.bad_messages == 0
    }
}

/// The message and place of the last panic on this thread (the hook keeps them; the
/// default hook's print is silenced).
static LAST_PANIC: Mutex<Option<(String, String)>> = Mutex::new(None);

/// Escapes an input for printing, at most `max` bytes of it.
pub fn excerpt(input: &[u8], max: usize) -> String {
    let cut = &input[..input.len().min(max)];
    let mut s = String::new();
    for chunk in cut.utf8_chunks() {
        for c in chunk.valid().chars() {
            match c {
                '\n' => s.push_str("\\n"),
                '\r' => s.push_str("\\r"),
                c if c.is_control() => s.push_str(&format!("\\u{{{:x}}}", c as u32)),
                c => s.push(c),
            }
        }
        for b in chunk.invalid() {
            s.push_str(&format!("\\x{b:02X}"));
        }
    }
    if input.len() > max {
        s.push_str(&format!("… ({} bytes)", input.len()));
    }
    s
}

fn save(name: &str, what: &str, k: usize, input: &[u8]) -> String {
    let dir = std::env::temp_dir().join("winch-fuzz");
    let _ = std::fs::create_dir_all(&dir);
    let p = dir.join(format!("{name}-{what}-{k}.bin"));
    let _ = std::fs::write(&p, input);
    p.display().to_string()
}

/// The count to run: `FUZZ_INPUTS` or `default`.
pub fn count(default: u64) -> u64 {
    std::env::var("FUZZ_INPUTS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

/// The seed: `FUZZ_SEED` or 1.
pub fn seed() -> u64 {
    std::env::var("FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1)
}

/// Runs `target` on `n` inputs from `gen` (input `i` from its own generator, so one
/// input is reproduced by its number), each within `bound`. `target` returns `Ok` for
/// an accepted input and `Err(message)` for a rejected one; a message must be one
/// line. Prints the summary line and each panic site.
pub fn run(
    name: &str,
    n: u64,
    bound: Duration,
    mut gen: impl FnMut(&mut Rng) -> Vec<u8>,
    target: impl Fn(&[u8]) -> Result<(), String>,
) -> Summary {
    panic::set_hook(Box::new(|info| {
        let msg = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_default();
        let mut at = info.location().map_or("?".into(), |l| {
            format!("{}:{}:{}", l.file(), l.line(), l.column())
        });
        if at.starts_with("/rustc/") {
            // a panic inside std: the callers in the stack's own crates say where
            let bt = std::backtrace::Backtrace::force_capture().to_string();
            let ours: Vec<&str> = bt
                .lines()
                .map(str::trim)
                .filter(|l| {
                    l.starts_with("at ")
                        && !l.contains("/rustc/")
                        && !l.contains("/benches/")
                        && !l.contains("/.cargo/")
                })
                .map(|l| l.trim_start_matches("at "))
                .take(2)
                .collect();
            if !ours.is_empty() {
                at = format!("{} (in std, {at})", ours.join(" via "));
            }
        }
        *LAST_PANIC.lock().unwrap_or_else(|e| e.into_inner()) = Some((at, msg));
    }));
    // the watchdog: the current input's start (ns since `t0`, 0 idle) and bytes
    let t0 = Instant::now();
    let started = Arc::new(AtomicU64::new(0));
    let current: Arc<Mutex<Vec<u8>>> = Arc::default();
    let done = Arc::new(AtomicBool::new(false));
    let watchdog = {
        let (started, current, done) = (started.clone(), current.clone(), done.clone());
        let name = name.to_string();
        std::thread::spawn(move || {
            while !done.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(50));
                let s = started.load(Ordering::Relaxed);
                if s != 0 && t0.elapsed().saturating_sub(Duration::from_nanos(s)) > 4 * bound {
                    let input = current.lock().unwrap_or_else(|e| e.into_inner()).clone();
                    let p = save(&name, "hang", 0, &input);
                    println!(
                        "fuzz {name}: HANG: an input has run for more than {:?} (4× the bound); saved as {p}: {}",
                        4 * bound,
                        excerpt(&input, 300)
                    );
                    std::process::exit(2);
                }
            }
        })
    };
    let mut sum = Summary {
        name: name.to_string(),
        inputs: 0,
        accepted: 0,
        panics: 0,
        hangs: 0,
        crashes: 0,
        bad_messages: 0,
        elapsed: Duration::ZERO,
        slowest: Duration::ZERO,
    };
    let mut sites: BTreeMap<String, PanicSite> = BTreeMap::new();
    let mut slow: Vec<(Duration, Vec<u8>)> = Vec::new();
    let mut bad_msg: Option<(String, Vec<u8>)> = None;
    let verbose = std::env::var_os("FUZZ_VERBOSE").is_some();
    let mut errors: BTreeMap<String, u64> = BTreeMap::new();
    let base = seed();
    let child = child_range(name);
    let (from, to) = child.unwrap_or((0, n));
    for i in from..to {
        let mut rng = Rng::new(base.wrapping_mul(0x1000_0000_01B3) ^ i);
        let input = gen(&mut rng);
        if child.is_some() {
            // what the parent needs if this input takes the process down
            println!(
                "FUZZP {i} {} {} {} {} {} {}",
                sum.inputs,
                sum.accepted,
                sum.panics,
                sum.hangs,
                sum.bad_messages,
                sum.slowest.as_nanos()
            );
        }
        current
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone_from(&input);
        let t = Instant::now();
        started.store((t - t0).as_nanos().max(1) as u64, Ordering::Relaxed);
        let r = panic::catch_unwind(AssertUnwindSafe(|| target(&input)));
        started.store(0, Ordering::Relaxed);
        let took = t.elapsed();
        sum.inputs += 1;
        sum.slowest = sum.slowest.max(took);
        if took > bound {
            sum.hangs += 1;
            if slow.len() < 3 {
                slow.push((took, input.clone()));
            }
        }
        match r {
            Ok(Ok(())) => sum.accepted += 1,
            Ok(Err(e)) => {
                if verbose {
                    let kind: String = e.chars().take(70).collect();
                    if errors.len() < 40 || errors.contains_key(&kind) {
                        *errors.entry(kind).or_default() += 1;
                    }
                }
                if e.trim().is_empty() || e.trim_end().contains('\n') {
                    sum.bad_messages += 1;
                    bad_msg.get_or_insert((e, input.clone()));
                }
            }
            Err(_) => {
                sum.panics += 1;
                let (site, msg) = LAST_PANIC
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .take()
                    .unwrap_or_default();
                let message = format!("{site}: {msg}");
                let k = sites.len();
                let entry = sites.entry(site).or_insert_with(|| {
                    // said at once: a later abort of the process must not lose it
                    let p = save(name, "panic", k, &input);
                    println!(
                        "  panic: {message}\n    first input ({p}): {}",
                        excerpt(&input, 300)
                    );
                    PanicSite {
                        count: 0,
                        message: message.clone(),
                        input: input.clone(),
                    }
                });
                entry.count += 1;
            }
        }
    }
    sum.elapsed = t0.elapsed();
    done.store(true, Ordering::Relaxed);
    let _ = watchdog.join();
    let _ = panic::take_hook();
    if child.is_some() {
        println!(
            "FUZZSUM {} {} {} {} {} {}",
            sum.inputs,
            sum.accepted,
            sum.panics,
            sum.hangs,
            sum.bad_messages,
            sum.slowest.as_nanos()
        );
    } else {
        print_summary(&sum, bound);
    }
    for (e, n) in &errors {
        println!("  error ×{n}: {e}");
    }
    if child.is_none() {
        for s in sites.values() {
            println!("  panic ×{}: {}", s.count, s.message);
        }
    }
    for (k, (took, input)) in slow.iter().enumerate() {
        let p = save(name, "slow", k, input);
        println!("  slow {took:.3?} ({p}): {}", excerpt(input, 200));
    }
    if let Some((e, input)) = bad_msg {
        let p = save(name, "message", 0, &input);
        println!("  error not one line ({p}): {:?}", e);
    }
    sum
}

fn print_summary(sum: &Summary, bound: Duration) {
    println!(
        "fuzz {}: {} inputs, {} panics, {} hangs (bound {:?}, slowest {:.3?}), {} crashes, {} errors not one line, {:.1} % accepted, {:.1} s, {:.0} inputs/s",
        sum.name,
        sum.inputs,
        sum.panics,
        sum.hangs,
        bound,
        sum.slowest,
        sum.crashes,
        sum.bad_messages,
        100.0 * sum.accepted as f64 / sum.inputs.max(1) as f64,
        sum.elapsed.as_secs_f64(),
        sum.inputs as f64 / sum.elapsed.as_secs_f64().max(1e-9)
    );
}

/// In a child of [`run_isolated`] for target `name`: the inputs it runs.
fn child_range(name: &str) -> Option<(u64, u64)> {
    let v = std::env::var("FUZZ_CHILD").ok()?;
    let mut it = v.split(' ');
    if it.next()? != name {
        return Some((0, 0));
    }
    Some((it.next()?.parse().ok()?, it.next()?.parse().ok()?))
}

/// [`run`] in child processes of this bench, so that an input that aborts the
/// process (an allocation failure, a stack overflow: no `catch_unwind` catches them) is
/// counted as a crash, kept with its stderr's first line and the first frame in the
/// stack's own crates, and the run goes on after it.
pub fn run_isolated(
    name: &str,
    n: u64,
    bound: Duration,
    mut gen: impl FnMut(&mut Rng) -> Vec<u8>,
    target: impl Fn(&[u8]) -> Result<(), String>,
) -> Summary {
    if std::env::var_os("FUZZ_CHILD").is_some() {
        return run(name, n, bound, gen, target);
    }
    let t0 = Instant::now();
    let mut sum = Summary {
        name: name.to_string(),
        inputs: 0,
        accepted: 0,
        panics: 0,
        hangs: 0,
        crashes: 0,
        bad_messages: 0,
        elapsed: Duration::ZERO,
        slowest: Duration::ZERO,
    };
    let add = |sum: &mut Summary, f: &[u64]| {
        sum.inputs += f[0];
        sum.accepted += f[1];
        sum.panics += f[2];
        sum.hangs += f[3];
        sum.bad_messages += f[4];
        sum.slowest = sum.slowest.max(Duration::from_nanos(f[5]));
    };
    let mut crashes: BTreeMap<String, (u64, String)> = BTreeMap::new();
    let mut relayed = std::collections::BTreeSet::new();
    let mut from = 0;
    while from < n {
        let exe = std::env::current_exe().expect("the bench's own path");
        let out = std::process::Command::new(exe)
            .args(std::env::args_os().skip(1))
            .env("FUZZ_CHILD", format!("{name} {from} {n}"))
            .env("RUST_BACKTRACE", "1")
            .output()
            .expect("the bench runs itself");
        let stdout = String::from_utf8_lossy(&out.stdout);
        let mut lines = stdout.lines().peekable();
        while let Some(l) = lines.next() {
            if l.starts_with("  panic: ") {
                let first = lines.next().unwrap_or("");
                if relayed.insert(l.to_string()) {
                    println!("{l}\n{first}");
                }
            } else if !l.starts_with("FUZZP ") && !l.starts_with("FUZZSUM ") {
                println!("{l}");
            }
        }
        let nums = |l: &str| -> Vec<u64> { l.split(' ').filter_map(|x| x.parse().ok()).collect() };
        if let Some(l) = stdout.lines().find(|l| l.starts_with("FUZZSUM ")) {
            add(&mut sum, &nums(l));
            break;
        }
        let f = stdout
            .lines()
            .rev()
            .find(|l| l.starts_with("FUZZP "))
            .map(nums)
            .unwrap_or_default();
        if f.len() < 7 || f[0] < from {
            println!(
                "fuzz {name}: the child failed before its first input: {:?}",
                out.status
            );
            sum.crashes += 1;
            break;
        }
        add(&mut sum, &f[1..]);
        sum.inputs += 1;
        if stdout.contains(": HANG: ") {
            // the child's watchdog ended it; the input is said above
            sum.hangs += 1;
            from = f[0] + 1;
            continue;
        }
        sum.crashes += 1;
        let input = gen(&mut Rng::new(seed().wrapping_mul(0x1000_0000_01B3) ^ f[0]));
        let stderr = String::from_utf8_lossy(&out.stderr);
        let why = stderr.lines().next().unwrap_or("").to_string();
        let at = stderr
            .lines()
            .filter(|l| l.contains("/src/") && !l.contains("/rustc/") && !l.contains("/benches/"))
            .take(2)
            .map(|l| l.trim().trim_start_matches("at ").to_string())
            .collect::<Vec<_>>()
            .join(" via ");
        let k = crashes.len();
        let e = crashes.entry(at.clone()).or_insert((0, String::new()));
        e.0 += 1;
        if e.1.is_empty() {
            let p = save(name, "crash", k, &input);
            e.1 = format!(
                "  crash ({:?}), first: {why}\n    {at}\n    input #{} ({p}): {}",
                out.status,
                f[0],
                excerpt(&input, 300)
            );
        }
        from = f[0] + 1;
    }
    sum.elapsed = t0.elapsed();
    print_summary(&sum, bound);
    for (count, text) in crashes.values() {
        println!("{text}\n    ×{count}");
    }
    sum
}

/// Exits non-zero when any summary found something.
pub fn finish(summaries: &[Summary]) {
    if summaries.iter().any(|s| !s.clean()) {
        std::process::exit(1);
    }
}
