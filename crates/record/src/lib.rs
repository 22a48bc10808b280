//! The append-only run log: a preamble, a header frame, then data frames, each with
//! its length and a CRC, so that a log cut at any byte (the logger killed mid-write)
//! reads cleanly up to its last whole frame, and a damaged frame costs only itself.
//!
//! * [`LogWriter`] creates a log and appends frames of any `Serialize` type.
//! * [`LogReader`] opens one, checks its header, and iterates its frames
//!   ([`LogReader::frames`]) or summarises them ([`LogReader::summary`]).
//!
//! # Format, byte for byte (version 2)
//!
//! All integers of the framing are little endian.
//!
//! | offset | size | content |
//! |---|---|---|
//! | 0 | 8 | magic: the ASCII bytes `WINCHLOG` |
//! | 8 | 4 | format version, `u32` ([`FORMAT_VERSION`] = 2) |
//! | 12 | 8 + n | the header frame; its payload is a [`LogHeader`] |
//! | 20 + n | … | data frames, one per [`LogWriter::append`], back to back to the end of the file |
//!
//! Every frame, header or data:
//!
//! | offset in frame | size | content |
//! |---|---|---|
//! | 0 | 4 | `len`: payload length in bytes, `u32`; at most [`MAX_FRAME_LEN`] (16 MiB) |
//! | 4 | 4 | `crc`: CRC-32 (IEEE 802.3, the zlib / PNG one) of the 4 `len` bytes followed by the payload, `u32` |
//! | 8 | `len` | payload |
//!
//! The CRC covers the length bytes as well as the payload, so a damaged length is
//! detected directly and a zero-filled region (what a file system may leave after a
//! crash) is never taken for a run of empty frames. A length above [`MAX_FRAME_LEN`]
//! is damage, never an allocation.
//!
//! Payloads are bincode 2 in its `standard` configuration, through serde: fields in
//! declaration order without names; integers as varints (a value below 251 is one
//! byte; otherwise a tag byte 251 / 252 / 253 followed by a `u16` / `u32` / `u64`;
//! signed integers zig-zag first); `f32` / `f64` as their IEEE bits, 4 / 8 bytes (so
//! NaN payloads survive); `bool` one byte; `String` and sequences a varint length
//! then the elements; `Option` a byte 0 / 1 then the value; an enum a varint variant
//! index then its fields. bincode is not self-describing: a reader must know the
//! type (serde's `flatten`, `untagged` and `skip_serializing_if` do not work), and a
//! `HashMap` makes the bytes depend on its iteration order. Only the private `codec`
//! module names bincode.
//!
//! The header's `wall_clock_unix_ms` and `run` are the fields a comparison of two runs
//! skips ([`LogHeader::eq_ignoring_wall_clock`], [`LogReader::same_run_as`]); a lockstep
//! run writes 0 in the first and a `run` made of its deployment, seed and mode only, so
//! two lockstep logs of the same run are byte-for-byte identical.
//!
//! # A run's segments
//!
//! A restarted logger writes the next segment beside the first file (`run.wlog`,
//! `run.1.wlog`, … [`runlog::segment_path`]); every segment's header carries the run's
//! identity (`run`, copied from segment 0) and its number, and a reader takes only the
//! segments of segment 0's run ([`runlog::run_files`]): a stale or foreign file beside
//! it is skipped with a note, never merged.
//!
//! # Reading damaged logs
//!
//! * Cut, damaged or missing preamble or header: opening fails with a one-line
//!   [`RecordError`] naming the file ([`RecordError::NotALog`],
//!   [`RecordError::UnsupportedVersion`], [`RecordError::BadHeader`]).
//! * A data frame failing its CRC or length check: one [`Damage::BadCrc`] with its
//!   byte offset; reading resumes at the next position (scanning byte by byte) where
//!   a whole frame with a sane length and a matching CRC starts.
//! * The file ending inside a data frame: every whole frame before it is read, then
//!   [`Damage::Torn`] ends the iteration and [`Summary::torn_tail`] is set.
//!
//! No input panics the reader, and a corrupt length inside a payload cannot make the
//! decoder allocate more than a bounded multiple of [`MAX_FRAME_LEN`].
//!
//! # Crash behaviour of the writer
//!
//! [`LogWriter::append`] builds the whole frame in one reused buffer and hands it to
//! the inner writer in one `write_all`; the log is only ever appended to. A SIGKILL
//! loses at most what was not yet [`flush`](LogWriter::flush)ed to the OS, never an
//! earlier frame; a frame half written at the instant of the kill reads as a torn
//! tail. ([`LogWriter::sync_data`] also covers a power cut.)
//!
//! ```
//! use record::{LogHeader, LogReader, LogWriter};
//!
//! let header = LogHeader::new("[rig]\nkind = \"single\"\n", "single", 7, record::MODE_LOCKSTEP);
//! let mut w = LogWriter::new(Vec::new(), &header).unwrap();
//! for k in 0..3u64 {
//!     w.append(&(k, k as f64 * 0.5)).unwrap();
//! }
//! let bytes = w.into_inner().unwrap();
//!
//! let r = LogReader::from_bytes(bytes).unwrap();
//! assert_eq!(r.header().seed, 7);
//! let values: Vec<(u64, f64)> = r.frames().filter_map(Result::ok).map(|f| f.value).collect();
//! assert_eq!(values, [(0, 0.0), (1, 0.5), (2, 1.0)]);
//! assert!(r.summary::<(u64, f64)>().torn_tail.is_none());
//! ```

#![warn(missing_docs)]

mod codec;
mod error;
mod frame;
mod reader;
pub mod runlog;
pub mod snapshot;
pub mod timing;
mod writer;

use serde::{Deserialize, Serialize};

pub use error::{Damage, RecordError};
pub use reader::{Frame, Frames, LogReader, Summary, TornTail};
pub use writer::{reserve, LogWriter};

/// The 8 bytes every log starts with.
pub const MAGIC: &[u8; 8] = b"WINCHLOG";

/// The format version this crate writes and reads (bytes 8..12 of a log).
pub const FORMAT_VERSION: u32 = 2;

/// Largest payload of one frame, in bytes (16 MiB). A larger length is damage.
pub const MAX_FRAME_LEN: u32 = 16 * 1024 * 1024;

/// Bytes before the header frame: magic and format version.
pub const PREAMBLE_LEN: usize = 12;

/// [`LogHeader::mode`] of a lockstep (simulated-time) run.
pub const MODE_LOCKSTEP: &str = "lockstep";

/// [`LogHeader::mode`] of a realtime run.
pub const MODE_REALTIME: &str = "realtime";

/// The payload of a log's first frame: what a run was made of.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LogHeader {
    /// The format version; must equal the preamble's ([`FORMAT_VERSION`]).
    pub format_version: u32,
    /// The deployment config, verbatim (TOML text).
    pub deployment: String,
    /// The deployment's name.
    pub deployment_name: String,
    /// The run's seed (every random source derives from it).
    pub seed: u64,
    /// [`MODE_LOCKSTEP`] or [`MODE_REALTIME`].
    pub mode: String,
    /// Each service's name and version.
    pub services: Vec<ServiceVersion>,
    /// 0 for the first file of a run; the logger starts a new segment (file) when it
    /// restarts, numbered on.
    pub segment: u32,
    /// The run's identity, the same in each of its segments ([`LogHeader::identify`]):
    /// a reader merges only the segments of one run.
    pub run: u64,
    /// Wall-clock time the file was started, ms since the Unix epoch; 0 in lockstep
    /// runs. The one field a comparison of two logs skips.
    pub wall_clock_unix_ms: u64,
}

/// A service's name and version, as recorded in a [`LogHeader`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ServiceVersion {
    /// The service's name.
    pub name: String,
    /// Its version string.
    pub version: String,
}

impl LogHeader {
    /// A header of the current [`FORMAT_VERSION`] for segment 0, with no services and
    /// a wall clock of 0 (set the public fields for the rest).
    pub fn new(deployment: &str, deployment_name: &str, seed: u64, mode: &str) -> Self {
        LogHeader {
            format_version: FORMAT_VERSION,
            deployment: deployment.to_string(),
            deployment_name: deployment_name.to_string(),
            seed,
            mode: mode.to_string(),
            services: Vec::new(),
            segment: 0,
            run: 0,
            wall_clock_unix_ms: 0,
        }
    }

    /// Sets `run`, the identity of a new run: a hash of the deployment text and name,
    /// the seed, the mode and `nonce`. A lockstep run passes 0 as its nonce (its log
    /// is a function of the deployment and seed, byte for byte); a realtime run
    /// something of its own start (its wall clock and process id).
    pub fn identify(&mut self, nonce: u64) {
        let mut h = Fnv64::new();
        for part in [
            self.deployment.as_bytes(),
            self.deployment_name.as_bytes(),
            self.mode.as_bytes(),
        ] {
            h.write(&(part.len() as u64).to_le_bytes());
            h.write(part);
        }
        h.write(&self.seed.to_le_bytes());
        h.write(&nonce.to_le_bytes());
        self.run = h.0;
    }

    /// Equality of every field except `wall_clock_unix_ms` and `run` (the fields that
    /// differ between two realtime runs of the same deployment and seed).
    pub fn eq_ignoring_wall_clock(&self, other: &LogHeader) -> bool {
        LogHeader {
            wall_clock_unix_ms: other.wall_clock_unix_ms,
            run: other.run,
            ..self.clone()
        } == *other
    }

    /// What a note about this log says it is: `deployment NAME, MODE, seed S, run R`.
    pub fn describe(&self) -> String {
        format!(
            "deployment {}, {}, seed {}, run {:016x}",
            self.deployment_name, self.mode, self.seed, self.run
        )
    }
}

/// FNV-1a, 64 bits: a stable hash (the standard library's may change between builds).
struct Fnv64(u64);

impl Fnv64 {
    fn new() -> Self {
        Fnv64(0xcbf2_9ce4_8422_2325)
    }

    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 = (self.0 ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3);
        }
    }
}
