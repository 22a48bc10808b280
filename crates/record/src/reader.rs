//! [`LogReader`]: reads a whole log, tolerant of damage and of a torn tail.

use std::io::Read;
use std::marker::PhantomData;
use std::path::Path;

use serde::de::DeserializeOwned;

use crate::frame::{self, Check, FRAME_HEADER_LEN};
use crate::{codec, Damage, LogHeader, RecordError, FORMAT_VERSION, MAGIC, PREAMBLE_LEN};

/// A whole log held in memory, its header already checked and decoded.
///
/// Opening fails only when the preamble or the header frame is missing, cut or
/// damaged; damage after the header is reported by [`frames`](LogReader::frames) and
/// [`summary`](LogReader::summary), never as an error.
#[derive(Debug, Clone)]
pub struct LogReader {
    bytes: Vec<u8>,
    name: String,
    header: LogHeader,
    data_start: usize,
}

/// One good data frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame<T> {
    /// Byte offset of the frame (its length field) from the start of the file.
    pub offset: u64,
    /// The decoded payload.
    pub value: T,
}

/// Where and how a log ends inside a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TornTail {
    /// Byte offset of the incomplete frame.
    pub offset: u64,
    /// At least this many more bytes would have completed it (exact when the frame's
    /// length field was complete).
    pub missing_bytes_at_least: u64,
}

/// What a pass over every data frame found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Summary {
    /// Good frames (intact and decodable as the requested type).
    pub frames: u64,
    /// Size of the log in bytes (preamble and header included).
    pub bytes: u64,
    /// Damaged or undecodable frames, in file order (a torn tail is not listed here).
    pub damaged: Vec<Damage>,
    /// Set when the log ends inside a frame.
    pub torn_tail: Option<TornTail>,
}

impl LogReader {
    /// Reads and checks the log at `path`.
    pub fn open(path: &Path) -> Result<Self, RecordError> {
        let name = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|source| RecordError::Io {
            path: name.clone(),
            source,
        })?;
        Self::from_bytes_named(bytes, name)
    }

    /// Reads and checks only the preamble and the header frame of the log at `path`
    /// (a long log is not read whole); the errors are [`LogReader::open`]'s.
    pub fn read_header(path: &Path) -> Result<LogHeader, RecordError> {
        let name = path.display().to_string();
        let io = |source| RecordError::Io {
            path: name.clone(),
            source,
        };
        let mut file = std::fs::File::open(path).map_err(io)?;
        let mut bytes = Vec::new();
        let head = (PREAMBLE_LEN + FRAME_HEADER_LEN) as u64;
        file.by_ref()
            .take(head)
            .read_to_end(&mut bytes)
            .map_err(io)?;
        if bytes.len() as u64 == head {
            let len = u32::from_le_bytes([bytes[12], bytes[13], bytes[14], bytes[15]]);
            if len <= crate::MAX_FRAME_LEN {
                file.take(u64::from(len))
                    .read_to_end(&mut bytes)
                    .map_err(io)?;
            }
        }
        Self::from_bytes_named(bytes, name).map(|r| r.header)
    }

    /// Reads a log from any reader to its end; `name` is what errors call it.
    pub fn from_reader<R: Read>(mut r: R, name: &str) -> Result<Self, RecordError> {
        let mut bytes = Vec::new();
        r.read_to_end(&mut bytes)
            .map_err(|source| RecordError::Io {
                path: name.to_string(),
                source,
            })?;
        Self::from_bytes_named(bytes, name.to_string())
    }

    /// Checks a log held in memory (errors call it `<bytes>`).
    pub fn from_bytes(bytes: Vec<u8>) -> Result<Self, RecordError> {
        Self::from_bytes_named(bytes, "<bytes>".to_string())
    }

    /// Checks a log held in memory; `name` is what errors call it.
    pub fn from_bytes_named(bytes: Vec<u8>, name: String) -> Result<Self, RecordError> {
        let not_a_log = |reason: String| RecordError::NotALog {
            path: name.clone(),
            reason,
        };
        if bytes.is_empty() {
            return Err(not_a_log("the file is empty".into()));
        }
        let magic_len = bytes.len().min(MAGIC.len());
        if bytes[..magic_len] != MAGIC[..magic_len] {
            return Err(not_a_log(format!(
                "does not start with {:?} (found {:?})",
                std::str::from_utf8(MAGIC).unwrap_or("WINCHLOG"),
                String::from_utf8_lossy(&bytes[..magic_len])
            )));
        }
        if bytes.len() < PREAMBLE_LEN {
            return Err(not_a_log(format!(
                "the file ends at byte {} inside its {PREAMBLE_LEN}-byte preamble (magic and format version)",
                bytes.len()
            )));
        }
        let mut version = [0u8; 4];
        version.copy_from_slice(&bytes[MAGIC.len()..PREAMBLE_LEN]);
        let found = u32::from_le_bytes(version);
        if found != FORMAT_VERSION {
            return Err(RecordError::UnsupportedVersion { path: name, found });
        }
        let bad_header = |reason: String| RecordError::BadHeader {
            path: name.clone(),
            reason,
        };
        let len = match frame::check(&bytes, PREAMBLE_LEN) {
            Check::Whole { len } => len,
            Check::Short { missing } => {
                return Err(bad_header(format!(
                    "the file ends at byte {} inside the header frame at byte {PREAMBLE_LEN} \
                     ({missing} more bytes needed at least)",
                    bytes.len()
                )))
            }
            Check::Bad => {
                return Err(bad_header(format!(
                    "the header frame at byte {PREAMBLE_LEN} is damaged (bad CRC or length)"
                )))
            }
        };
        let payload_at = PREAMBLE_LEN + FRAME_HEADER_LEN;
        let header: LogHeader =
            codec::decode(&bytes[payload_at..payload_at + len]).map_err(|e| {
                bad_header(format!(
                    "the header frame at byte {PREAMBLE_LEN} does not decode: {e}"
                ))
            })?;
        if header.format_version != found {
            return Err(bad_header(format!(
                "the header says format version {} but the preamble says {found}",
                header.format_version
            )));
        }
        Ok(LogReader {
            data_start: payload_at + len,
            bytes,
            name,
            header,
        })
    }

    /// The log's header.
    pub fn header(&self) -> &LogHeader {
        &self.header
    }

    /// The file's name as errors show it.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The whole log, as read.
    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }

    /// Byte offset of the first data frame (just after the header frame).
    pub fn data_start(&self) -> u64 {
        self.data_start as u64
    }

    /// The data frames' bytes (everything after the header frame).
    pub fn data_bytes(&self) -> &[u8] {
        &self.bytes[self.data_start..]
    }

    /// Whether two logs record the same run: equal headers except
    /// `wall_clock_unix_ms`, and byte-identical data frames.
    pub fn same_run_as(&self, other: &LogReader) -> bool {
        self.header.eq_ignoring_wall_clock(&other.header) && self.data_bytes() == other.data_bytes()
    }

    /// Iterates the data frames in file order.
    ///
    /// Yields `Ok(Frame)` for each good frame. A frame that fails its CRC or length
    /// check yields one [`Damage::BadCrc`] and the iteration resumes at the next
    /// position (scanning byte by byte) where a whole frame with a sane length and a
    /// matching CRC starts. An intact frame that does not decode as `T` yields
    /// [`Damage::Undecodable`] and the iteration goes on with the next frame. A log cut
    /// inside a frame yields [`Damage::Torn`] as its last item
    /// ([`Frames::torn_tail`] has the details).
    pub fn frames<T: DeserializeOwned>(&self) -> Frames<'_, T> {
        Frames {
            bytes: &self.bytes,
            pos: self.data_start,
            done: false,
            torn_tail: None,
            _t: PhantomData,
        }
    }

    /// One pass over every data frame, decoding each as `T`.
    pub fn summary<T: DeserializeOwned>(&self) -> Summary {
        let mut summary = Summary {
            frames: 0,
            bytes: self.bytes.len() as u64,
            damaged: Vec::new(),
            torn_tail: None,
        };
        let mut frames = self.frames::<T>();
        for item in frames.by_ref() {
            match item {
                Ok(_) => summary.frames += 1,
                Err(Damage::Torn { .. }) => {}
                Err(damage) => summary.damaged.push(damage),
            }
        }
        summary.torn_tail = frames.torn_tail();
        summary
    }
}

/// Iterator over a log's data frames; see [`LogReader::frames`].
#[derive(Debug)]
pub struct Frames<'a, T> {
    bytes: &'a [u8],
    pos: usize,
    done: bool,
    torn_tail: Option<TornTail>,
    _t: PhantomData<fn() -> T>,
}

impl<T> Frames<'_, T> {
    /// The torn tail, once the iteration has reached it.
    pub fn torn_tail(&self) -> Option<TornTail> {
        self.torn_tail
    }
}

impl<T: DeserializeOwned> Iterator for Frames<'_, T> {
    type Item = Result<Frame<T>, Damage>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done || self.pos >= self.bytes.len() {
            self.done = true;
            return None;
        }
        let pos = self.pos;
        let offset = pos as u64;
        match frame::check(self.bytes, pos) {
            Check::Whole { len } => {
                let payload_at = pos + FRAME_HEADER_LEN;
                self.pos = payload_at + len;
                let payload = &self.bytes[payload_at..payload_at + len];
                Some(match codec::decode::<T>(payload) {
                    Ok(value) => Ok(Frame { offset, value }),
                    Err(reason) => Err(Damage::Undecodable { offset, reason }),
                })
            }
            Check::Short { missing } => match frame::resync(self.bytes, pos + 1) {
                // A length pointing past the end, yet whole frames follow: the length
                // was damaged, the log was not cut here.
                Some(next) => {
                    self.pos = next;
                    Some(Err(Damage::BadCrc { offset }))
                }
                None => {
                    self.done = true;
                    self.torn_tail = Some(TornTail {
                        offset,
                        missing_bytes_at_least: missing,
                    });
                    Some(Err(Damage::Torn { offset }))
                }
            },
            Check::Bad => {
                match frame::resync(self.bytes, pos + 1) {
                    Some(next) => self.pos = next,
                    None => self.done = true,
                }
                Some(Err(Damage::BadCrc { offset }))
            }
        }
    }
}
