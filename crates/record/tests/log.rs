//! End-to-end tests of the log format: round trip, truncation at every byte, damage,
//! determinism, and a seeded mutation fuzz loop.

use std::path::PathBuf;

use record::{
    Damage, Frame, LogHeader, LogReader, LogWriter, RecordError, ServiceVersion, TornTail,
    FORMAT_VERSION, MAX_FRAME_LEN, MODE_LOCKSTEP, PREAMBLE_LEN,
};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Serialize, Deserialize)]
enum Phase {
    Idle,
    Tracking { gain: f64 },
    Fault(String),
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct Sample {
    k: u64,
    t: f64,
    theta_w: f64,
    valid: bool,
    phase: Phase,
}

fn sample(k: u64) -> Sample {
    let theta_w = match k % 13 {
        0 => f64::from_bits(0x7ff8_0000_0000_0000 | (k & 0xffff) | 1), // quiet NaN, payload
        5 => f64::from_bits(0xfff0_0000_0000_0001),                    // signalling NaN, sign set
        7 => -0.0,
        9 => f64::INFINITY,
        _ => (k as f64 * 0.37).sin() * 1e3,
    };
    let phase = match k % 3 {
        0 => Phase::Idle,
        1 => Phase::Tracking {
            gain: 1.0 / (k as f64 + 1.0),
        },
        _ => Phase::Fault(format!("fault {k}")),
    };
    Sample {
        k,
        t: k as f64 * 1e-3,
        theta_w,
        valid: !k.is_multiple_of(5),
        phase,
    }
}

/// Bitwise equality (NaN payloads and signed zeros included).
fn same(a: &Sample, b: &Sample) -> bool {
    let phase = match (&a.phase, &b.phase) {
        (Phase::Idle, Phase::Idle) => true,
        (Phase::Tracking { gain: x }, Phase::Tracking { gain: y }) => x.to_bits() == y.to_bits(),
        (Phase::Fault(x), Phase::Fault(y)) => x == y,
        _ => false,
    };
    a.k == b.k
        && a.t.to_bits() == b.t.to_bits()
        && a.theta_w.to_bits() == b.theta_w.to_bits()
        && a.valid == b.valid
        && phase
}

fn header() -> LogHeader {
    let mut h = LogHeader::new(
        "[rig]\nkind = \"single\"\n[winch.0]\nk_theta = 1200.0\n",
        "single",
        42,
        MODE_LOCKSTEP,
    );
    h.services = vec![
        ServiceVersion {
            name: "logger".into(),
            version: "0.1.0".into(),
        },
        ServiceVersion {
            name: "estimator".into(),
            version: "0.1.0+abc".into(),
        },
    ];
    h
}

fn log_bytes(n: u64) -> Vec<u8> {
    let mut w = LogWriter::new(Vec::new(), &header()).unwrap();
    for k in 0..n {
        w.append(&sample(k)).unwrap();
    }
    w.into_inner().unwrap()
}

/// Offsets of every data frame, and the end of the last one.
fn boundaries(bytes: &[u8]) -> (Vec<u64>, u64) {
    let r = LogReader::from_bytes(bytes.to_vec()).unwrap();
    let offsets: Vec<u64> = r.frames::<Sample>().map(|f| f.unwrap().offset).collect();
    (offsets, bytes.len() as u64)
}

struct TempPath(PathBuf);

impl TempPath {
    fn new(tag: &str) -> Self {
        let p = std::env::temp_dir().join(format!("record-test-{}-{tag}.log", std::process::id()));
        let _ = std::fs::remove_file(&p);
        TempPath(p)
    }
}

impl Drop for TempPath {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

fn good<T>(items: impl Iterator<Item = Result<Frame<T>, Damage>>) -> Vec<Frame<T>> {
    items.filter_map(Result::ok).collect()
}

#[test]
fn round_trip_10000_frames_through_a_file() {
    let tmp = TempPath::new("roundtrip");
    let mut w = LogWriter::create(&tmp.0, &header()).unwrap();
    let after_header = w.bytes_written();
    assert_eq!(w.frames_written(), 0);
    for k in 0..10_000 {
        w.append(&sample(k)).unwrap();
    }
    assert_eq!(w.frames_written(), 10_000);
    let written = w.bytes_written();
    w.flush().unwrap();
    drop(w);
    assert_eq!(std::fs::metadata(&tmp.0).unwrap().len(), written);

    let r = LogReader::open(&tmp.0).unwrap();
    assert_eq!(r.header(), &header());
    assert_eq!(r.data_start(), after_header);
    let frames = good(r.frames::<Sample>());
    assert_eq!(frames.len(), 10_000);
    for (k, f) in frames.iter().enumerate() {
        assert!(same(&f.value, &sample(k as u64)), "frame {k} differs");
    }
    // Offsets are increasing, the first right after the header.
    assert_eq!(frames[0].offset, after_header);
    assert!(frames.windows(2).all(|w| w[0].offset < w[1].offset));
    let s = r.summary::<Sample>();
    assert_eq!(s.frames, 10_000);
    assert_eq!(s.bytes, written);
    assert!(s.damaged.is_empty());
    assert_eq!(s.torn_tail, None);
    // NaN payloads really were exercised.
    assert!(frames[0].value.theta_w.is_nan() && frames[5].value.theta_w.is_nan());
    assert_eq!(frames[5].value.theta_w.to_bits(), 0xfff0_0000_0000_0001);
}

#[test]
fn preamble_layout_is_as_documented() {
    let bytes = log_bytes(1);
    assert_eq!(&bytes[..8], b"WINCHLOG");
    assert_eq!(
        u32::from_le_bytes(bytes[8..12].try_into().unwrap()),
        FORMAT_VERSION
    );
    let len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let crc = u32::from_le_bytes(bytes[16..20].try_into().unwrap());
    let mut h = crc32fast::Hasher::new();
    h.update(&bytes[12..16]);
    h.update(&bytes[20..20 + len]);
    assert_eq!(h.finalize(), crc);
    let r = LogReader::from_bytes(bytes.clone()).unwrap();
    assert_eq!(r.data_start() as usize, PREAMBLE_LEN + 8 + len);
    // bincode standard: the header's first field (format_version = 2) is one varint byte.
    assert_eq!(bytes[20], FORMAT_VERSION as u8);
}

#[test]
fn truncation_at_every_byte() {
    let bytes = log_bytes(50);
    let (offsets, end) = boundaries(&bytes);
    assert_eq!(offsets.len(), 50);
    let data_start = offsets[0];
    let mut frame_ends: Vec<u64> = offsets[1..].to_vec();
    frame_ends.push(end);

    for cut in 0..=bytes.len() {
        let result = LogReader::from_bytes(bytes[..cut].to_vec());
        let cut = cut as u64;
        if cut < data_start {
            match result {
                Err(RecordError::NotALog { .. }) if cut < PREAMBLE_LEN as u64 => {}
                Err(RecordError::BadHeader { ref reason, .. }) if cut >= PREAMBLE_LEN as u64 => {
                    assert!(reason.contains("ends at byte"), "{reason}");
                }
                other => panic!("cut at {cut}: expected a header error, got {other:?}"),
            }
            continue;
        }
        let r = result.unwrap_or_else(|e| panic!("cut at {cut}: {e}"));
        let whole = frame_ends.iter().filter(|&&e| e <= cut).count();
        let frames = good(r.frames::<Sample>());
        assert_eq!(frames.len(), whole, "cut at {cut}");
        for (k, f) in frames.iter().enumerate() {
            assert!(same(&f.value, &sample(k as u64)));
            assert_eq!(f.offset, offsets[k]);
        }
        let s = r.summary::<Sample>();
        assert_eq!(s.frames, whole as u64);
        assert!(s.damaged.is_empty(), "cut at {cut}: {:?}", s.damaged);
        let on_boundary = cut == data_start || frame_ends.contains(&cut);
        if on_boundary {
            assert_eq!(s.torn_tail, None, "cut at {cut}");
        } else {
            let torn: TornTail = s
                .torn_tail
                .unwrap_or_else(|| panic!("cut at {cut}: no torn tail"));
            let start = offsets[whole];
            let frame_end = frame_ends[whole];
            assert_eq!(torn.offset, start, "cut at {cut}");
            assert!(torn.missing_bytes_at_least >= 1);
            assert!(torn.missing_bytes_at_least <= frame_end - cut);
            if cut - start >= 4 {
                assert_eq!(torn.missing_bytes_at_least, frame_end - cut);
            }
            // The iterator's last item says so too.
            let last = r.frames::<Sample>().last().unwrap();
            assert_eq!(last.err(), Some(Damage::Torn { offset: start }));
        }
    }
}

/// Reads `bytes` and returns the `k` of every good frame, and the damage.
fn read_ks(bytes: Vec<u8>) -> (Vec<u64>, Vec<Damage>) {
    let r = LogReader::from_bytes(bytes).unwrap();
    let mut ks = Vec::new();
    let mut damage = Vec::new();
    for item in r.frames::<Sample>() {
        match item {
            Ok(f) => {
                assert!(same(&f.value, &sample(f.value.k)));
                ks.push(f.value.k);
            }
            Err(d) => damage.push(d),
        }
    }
    (ks, damage)
}

fn all_but(n: u64, skip: &[u64]) -> Vec<u64> {
    (0..n).filter(|k| !skip.contains(k)).collect()
}

#[test]
fn flipped_payload_byte_is_reported_and_reading_goes_on() {
    let bytes = log_bytes(50);
    let (offsets, _) = boundaries(&bytes);
    let at = offsets[17] as usize + 8 + 3;
    let mut bad = bytes.clone();
    bad[at] ^= 0x10;
    let (ks, damage) = read_ks(bad.clone());
    assert_eq!(ks, all_but(50, &[17]));
    assert_eq!(
        damage,
        [Damage::BadCrc {
            offset: offsets[17]
        }]
    );
    let s = LogReader::from_bytes(bad).unwrap().summary::<Sample>();
    assert_eq!(s.frames, 49);
    assert_eq!(
        s.damaged,
        [Damage::BadCrc {
            offset: offsets[17]
        }]
    );
    assert_eq!(s.torn_tail, None);
    let line = s.damaged[0].to_string();
    assert!(
        line.contains(&offsets[17].to_string()) && !line.contains('\n'),
        "{line}"
    );
}

/// Damages a log in place.
type Damager = Box<dyn Fn(&mut Vec<u8>)>;

#[test]
fn flipped_length_or_crc_byte_resynchronises() {
    let bytes = log_bytes(50);
    let (offsets, end) = boundaries(&bytes);
    let f17 = offsets[17] as usize;
    let cases: Vec<(&str, Damager)> = vec![
        ("low length bit", Box::new(move |b| b[f17] ^= 0x01)),
        (
            "high length byte (> max)",
            Box::new(move |b| b[f17 + 3] ^= 0x80),
        ),
        ("length past the end", {
            let len = (end as u32 - f17 as u32) + 100;
            Box::new(move |b| b[f17..f17 + 4].copy_from_slice(&len.to_le_bytes()))
        }),
        ("zero length", Box::new(move |b| b[f17..f17 + 4].fill(0))),
        ("crc byte", Box::new(move |b| b[f17 + 6] ^= 0xff)),
    ];
    for (what, damage_it) in cases {
        let mut bad = bytes.clone();
        damage_it(&mut bad);
        let (ks, damage) = read_ks(bad);
        assert_eq!(ks.len(), 49, "{what}: recovered {ks:?}");
        assert_eq!(ks, all_but(50, &[17]), "{what}");
        assert_eq!(
            damage,
            [Damage::BadCrc {
                offset: offsets[17]
            }],
            "{what}"
        );
    }
}

#[test]
fn several_damaged_frames_and_an_overwritten_region() {
    let bytes = log_bytes(50);
    let (offsets, _) = boundaries(&bytes);
    let mut bad = bytes.clone();
    bad[offsets[5] as usize + 9] ^= 1;
    bad[offsets[6] as usize + 9] ^= 1;
    // Zero everything from the middle of frame 30 to the middle of frame 33.
    bad[offsets[30] as usize + 5..offsets[33] as usize + 10].fill(0);
    bad[offsets[40] as usize + 20] ^= 0x40;
    let (ks, damage) = read_ks(bad);
    assert_eq!(ks, all_but(50, &[5, 6, 30, 31, 32, 33, 40]));
    // One report per damaged region: where frame 6 started is not knowable once
    // frame 5 is damaged, so the scan that skips frame 5 skips frame 6 too.
    assert_eq!(
        damage,
        [
            Damage::BadCrc { offset: offsets[5] },
            Damage::BadCrc {
                offset: offsets[30]
            },
            Damage::BadCrc {
                offset: offsets[40]
            },
        ]
    );
}

#[test]
fn damaged_length_of_the_last_frame_reads_as_a_torn_tail() {
    // A last frame whose length now points past the end is indistinguishable from a
    // frame cut by a kill: nothing whole follows it.
    let bytes = log_bytes(50);
    let (offsets, _) = boundaries(&bytes);
    let mut bad = bytes.clone();
    bad[offsets[49] as usize + 2] ^= 0x40; // + 4 MiB
    let (ks, damage) = read_ks(bad.clone());
    assert_eq!(ks, all_but(50, &[49]));
    assert_eq!(
        damage,
        [Damage::Torn {
            offset: offsets[49]
        }]
    );
    let s = LogReader::from_bytes(bad).unwrap().summary::<Sample>();
    assert!(s.damaged.is_empty());
    assert_eq!(s.torn_tail.map(|t| t.offset), Some(offsets[49]));
    assert_eq!(s.torn_tail.unwrap().missing_bytes_at_least, 4 << 20);
}

#[test]
fn wrong_type_is_undecodable_not_a_crash() {
    let bytes = log_bytes(50);
    let r = LogReader::from_bytes(bytes).unwrap();
    let s = r.summary::<u8>();
    assert_eq!(s.frames, 0);
    assert_eq!(s.damaged.len(), 50);
    assert!(s
        .damaged
        .iter()
        .all(|d| matches!(d, Damage::Undecodable { .. })));

    // A payload whose first varint, read as a length, claims 2^56 bytes.
    let mut w = LogWriter::new(Vec::new(), &header()).unwrap();
    w.append(&(1u64 << 56)).unwrap();
    w.append(&"ok".to_string()).unwrap();
    let r = LogReader::from_bytes(w.into_inner().unwrap()).unwrap();
    for items in [
        r.frames::<String>().collect::<Vec<_>>(),
        r.frames::<Vec<u8>>()
            .map(|i| {
                i.map(|f| Frame {
                    offset: f.offset,
                    value: String::from_utf8(f.value).unwrap(),
                })
            })
            .collect(),
    ] {
        assert!(
            matches!(items[0], Err(Damage::Undecodable { .. })),
            "{items:?}"
        );
        assert_eq!(items[1].as_ref().unwrap().value, "ok");
    }
    let r2 = r.frames::<Vec<u64>>().next().unwrap();
    assert!(matches!(r2, Err(Damage::Undecodable { .. })));
}

#[test]
fn not_a_log_and_garbage_are_clean_errors() {
    let tmp = TempPath::new("csv");
    std::fs::write(&tmp.0, "t,theta_w,f\n0.000,0.1,12.5\n0.001,0.2,12.6\n").unwrap();
    let e = LogReader::open(&tmp.0).unwrap_err();
    assert!(matches!(e, RecordError::NotALog { .. }), "{e:?}");
    let line = e.to_string();
    assert!(
        line.contains(&tmp.0.display().to_string()) && !line.contains('\n'),
        "{line}"
    );

    let missing = TempPath::new("missing");
    assert!(matches!(
        LogReader::open(&missing.0),
        Err(RecordError::Io { .. })
    ));

    assert!(matches!(
        LogReader::from_bytes(Vec::new()),
        Err(RecordError::NotALog { .. })
    ));
    assert!(matches!(
        LogReader::from_bytes(b"WINCH".to_vec()),
        Err(RecordError::NotALog { .. })
    ));

    let mut v2 = b"WINCHLOG".to_vec();
    v2.extend(3u32.to_le_bytes());
    v2.extend(log_bytes(1)[12..].iter());
    let e = LogReader::from_bytes(v2).unwrap_err();
    assert!(
        matches!(e, RecordError::UnsupportedVersion { found: 3, .. }),
        "{e:?}"
    );

    let mut rng = XorShift(0x9e37_79b9_7f4a_7c15);
    for round in 0..500 {
        let mut bytes = b"WINCHLOG".to_vec();
        if round % 2 == 0 {
            bytes.extend(FORMAT_VERSION.to_le_bytes());
        }
        let n = rng.below(300) as usize;
        bytes.extend((0..n).map(|_| rng.next() as u8));
        match LogReader::from_bytes_named(bytes, format!("garbage-{round}")) {
            Err(
                e @ (RecordError::NotALog { .. }
                | RecordError::UnsupportedVersion { .. }
                | RecordError::BadHeader { .. }),
            ) => {
                let line = e.to_string();
                assert!(line.starts_with(&format!("garbage-{round}:")), "{line}");
                assert!(!line.contains('\n'));
            }
            other => panic!("round {round}: {other:?}"),
        }
    }

    // A damaged header is an error naming the header's offset.
    let mut bad = log_bytes(3);
    bad[25] ^= 0x01;
    let e = LogReader::from_bytes(bad).unwrap_err();
    assert!(
        matches!(e, RecordError::BadHeader { .. }) && e.to_string().contains("byte 12"),
        "{e}"
    );
}

#[test]
fn same_values_give_byte_identical_logs() {
    let tmp = TempPath::new("determinism");
    let mut a = LogWriter::new(Vec::new(), &header()).unwrap();
    let mut b = LogWriter::create(&tmp.0, &header()).unwrap();
    for k in 0..1000 {
        a.append(&sample(k)).unwrap();
        b.append(&sample(k)).unwrap();
    }
    assert_eq!(a.bytes_written(), b.bytes_written());
    let a = a.into_inner().unwrap();
    drop(b.into_inner().unwrap());
    assert_eq!(a, std::fs::read(&tmp.0).unwrap());
    let via_read = LogReader::from_reader(std::fs::File::open(&tmp.0).unwrap(), "file").unwrap();
    assert_eq!(via_read.bytes(), &a[..]);
    assert_eq!(via_read.summary::<Sample>().frames, 1000);

    // Only the wall clock differs: not the same bytes, the same run.
    let mut h = header();
    h.wall_clock_unix_ms = 1_765_000_000_000;
    let mut c = LogWriter::new(Vec::new(), &h).unwrap();
    for k in 0..1000 {
        c.append(&sample(k)).unwrap();
    }
    let c = c.into_inner().unwrap();
    assert_ne!(a, c);
    let (ra, rc) = (
        LogReader::from_bytes(a).unwrap(),
        LogReader::from_bytes(c).unwrap(),
    );
    assert!(ra.same_run_as(&rc));
    let mut h2 = header();
    h2.seed += 1;
    assert!(!header().eq_ignoring_wall_clock(&h2));
}

#[test]
fn create_refuses_to_overwrite() {
    let tmp = TempPath::new("exists");
    let mut w = LogWriter::create(&tmp.0, &header()).unwrap();
    w.append(&sample(1)).unwrap();
    drop(w);
    let e = LogWriter::create(&tmp.0, &header()).unwrap_err();
    assert!(matches!(e, RecordError::Exists { .. }), "{e:?}");
    assert!(e.to_string().contains(&tmp.0.display().to_string()));
    // The existing log is untouched.
    assert_eq!(
        LogReader::open(&tmp.0).unwrap().summary::<Sample>().frames,
        1
    );

    let mut h = header();
    h.segment = 1;
    let w = LogWriter::create_or_truncate(&tmp.0, &h).unwrap();
    drop(w);
    let r = LogReader::open(&tmp.0).unwrap();
    assert_eq!(r.header().segment, 1);
    assert_eq!(r.summary::<Sample>().frames, 0);
}

#[test]
fn oversized_frame_and_wrong_version_are_refused() {
    let mut h = header();
    h.format_version = 9;
    assert!(matches!(
        LogWriter::new(Vec::new(), &h),
        Err(RecordError::BadHeader { .. })
    ));

    let mut w = LogWriter::new(Vec::new(), &header()).unwrap();
    let before = w.bytes_written();
    let big = vec![7u8; MAX_FRAME_LEN as usize + 1];
    assert!(matches!(w.append(&big), Err(RecordError::Encode(_))));
    assert_eq!((w.frames_written(), w.bytes_written()), (0, before));
    w.append(&sample(3)).unwrap();
    let r = LogReader::from_bytes(w.into_inner().unwrap()).unwrap();
    let frames = good(r.frames::<Sample>());
    assert_eq!(frames.len(), 1);
    assert!(same(&frames[0].value, &sample(3)));
}

/// xorshift64* (Vigna), seeded; enough to drive a fuzz loop without a dependency.
struct XorShift(u64);

impl XorShift {
    fn next(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n.max(1)
    }
}

#[test]
fn fuzz_mutations_never_panic_and_never_invent_frames() {
    let base = log_bytes(30);
    let data_start = boundaries(&base).0[0] as usize;
    let mut rng = XorShift(0x2545_f491_4f6c_dd1d);
    let mut opened = 0;
    for round in 0..3000 {
        let mut bytes = base.clone();
        let edits = 1 + rng.below(8);
        for _ in 0..edits {
            let len = bytes.len() as u64;
            match rng.below(6) {
                // Mostly damage the data frames, sometimes anywhere.
                0..=2 => {
                    let at = data_start as u64 + rng.below(len - data_start as u64);
                    bytes[at as usize] = rng.next() as u8;
                }
                3 => {
                    let at = rng.below(len) as usize;
                    bytes[at] ^= 1 << rng.below(8);
                }
                4 => {
                    let at = rng.below(len + 1) as usize;
                    let n = rng.below(16) as usize;
                    let junk: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
                    bytes.splice(at..at, junk);
                }
                _ => {
                    let at = rng.below(len) as usize;
                    let n = (rng.below(16) as usize).min(bytes.len() - at);
                    bytes.drain(at..at + n);
                }
            }
        }
        if rng.below(4) == 0 {
            let cut = rng.below(bytes.len() as u64 + 1) as usize;
            bytes.truncate(cut);
        }
        let Ok(r) = LogReader::from_bytes(bytes) else {
            continue;
        };
        opened += 1;
        let mut last = 0;
        for f in good(r.frames::<Sample>()) {
            // A frame that passes its CRC is one the writer wrote, in order.
            assert!(
                f.value.k < 30 && same(&f.value, &sample(f.value.k)),
                "round {round}"
            );
            assert!(f.offset >= r.data_start() && f.offset >= last);
            last = f.offset;
        }
        let s = r.summary::<Sample>();
        for d in &s.damaged {
            assert!(d.offset() >= r.data_start() && d.offset() < s.bytes);
        }
        let _ = r.summary::<Vec<String>>();
        let _ = r.summary::<(u8, Option<Vec<u64>>)>();
    }
    assert!(opened > 1000, "only {opened} mutated logs opened");
}
