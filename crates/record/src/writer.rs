//! [`LogWriter`]: appends frames to a log.

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::Path;

use serde::Serialize;

use crate::frame::{frame_crc, FRAME_HEADER_LEN};
use crate::{codec, LogHeader, RecordError, FORMAT_VERSION, MAGIC, MAX_FRAME_LEN};

/// Appends frames to a log: the preamble and the header frame on creation, then one
/// data frame per [`append`](LogWriter::append).
///
/// Crash behaviour: a frame is built in a reused buffer and handed to the inner writer
/// in one `write_all`, and nothing already written is ever rewritten. If the process
/// is killed (SIGKILL), the log loses at most what had not been pushed to the OS
/// ([`flush`](LogWriter::flush)); every frame before that reads back intact, and a
/// frame caught half-written shows as a torn tail. (Surviving a power cut also needs
/// [`sync_data`](LogWriter::sync_data).) After an I/O error the log may end in a
/// partial frame; readers skip it.
#[derive(Debug)]
pub struct LogWriter<W: Write> {
    inner: W,
    name: String,
    buf: Vec<u8>,
    frames: u64,
    bytes: u64,
}

impl LogWriter<BufWriter<File>> {
    /// Creates a new log file at `path` and writes its preamble and header.
    /// Refuses ([`RecordError::Exists`]) if the file exists.
    pub fn create(path: &Path, header: &LogHeader) -> Result<Self, RecordError> {
        let file = create_new(path)?;
        Self::start(path, file, header)
    }

    /// Creates a new log file at `path`, or writes into the file there if it is
    /// empty (a path [`reserve`]d for the run). Refuses ([`RecordError::Exists`]) a
    /// file that has anything in it.
    pub fn create_or_fill(path: &Path, header: &LogHeader) -> Result<Self, RecordError> {
        let file = OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(false)
            .open(path)
            .map_err(|source| io_err(path, source))?;
        let len = file
            .metadata()
            .map_err(|source| io_err(path, source))?
            .len();
        if len > 0 {
            return Err(RecordError::Exists {
                path: path.display().to_string(),
            });
        }
        Self::start(path, file, header)
    }

    /// Creates the log file at `path`, truncating it if it exists.
    pub fn create_or_truncate(path: &Path, header: &LogHeader) -> Result<Self, RecordError> {
        let file = OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(true)
            .open(path)
            .map_err(|source| io_err(path, source))?;
        Self::start(path, file, header)
    }

    fn start(path: &Path, file: File, header: &LogHeader) -> Result<Self, RecordError> {
        Self::named(
            BufWriter::with_capacity(64 * 1024, file),
            path.display().to_string(),
            header,
        )
    }

    /// Flushes, then asks the OS to put the file's data on the disk (`fdatasync`).
    pub fn sync_data(&mut self) -> Result<(), RecordError> {
        self.flush()?;
        let name = &self.name;
        self.inner
            .get_ref()
            .sync_data()
            .map_err(|source| RecordError::Io {
                path: name.clone(),
                source,
            })
    }
}

/// Takes `path` for a new run's log: creates it, empty, atomically refusing
/// ([`RecordError::Exists`]) a path that exists (another run's log, or a run that is
/// starting there now). The run's logger then writes into it
/// ([`LogWriter::create_or_fill`]).
pub fn reserve(path: &Path) -> Result<(), RecordError> {
    create_new(path).map(drop)
}

/// Creates the file at `path`, refusing ([`RecordError::Exists`]) one that exists.
fn create_new(path: &Path) -> Result<File, RecordError> {
    OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(path)
        .map_err(|source| {
            if source.kind() == std::io::ErrorKind::AlreadyExists {
                RecordError::Exists {
                    path: path.display().to_string(),
                }
            } else {
                io_err(path, source)
            }
        })
}

fn io_err(path: &Path, source: std::io::Error) -> RecordError {
    RecordError::Io {
        path: path.display().to_string(),
        source,
    }
}

impl<W: Write> LogWriter<W> {
    /// Starts a log on any writer: writes the preamble and the header frame.
    /// `header.format_version` must be [`FORMAT_VERSION`].
    pub fn new(w: W, header: &LogHeader) -> Result<Self, RecordError> {
        Self::named(w, "<writer>".to_string(), header)
    }

    fn named(inner: W, name: String, header: &LogHeader) -> Result<Self, RecordError> {
        if header.format_version != FORMAT_VERSION {
            return Err(RecordError::BadHeader {
                path: name,
                reason: format!(
                    "header.format_version is {}, this writer writes version {FORMAT_VERSION}",
                    header.format_version
                ),
            });
        }
        let mut w = LogWriter {
            inner,
            name,
            buf: Vec::with_capacity(256),
            frames: 0,
            bytes: 0,
        };
        w.buf.extend_from_slice(MAGIC);
        w.buf.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        w.push_frame(header)?;
        Ok(w)
    }

    /// Appends one data frame holding `value`.
    ///
    /// The frame is encoded into a buffer reused from call to call and written with
    /// one `write_all`; no allocation once the buffer has grown to the largest frame.
    pub fn append<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), RecordError> {
        self.buf.clear();
        self.push_frame(value)?;
        self.frames += 1;
        Ok(())
    }

    /// Encodes `value` as a frame after what `buf` already holds, then writes `buf`.
    fn push_frame<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), RecordError> {
        let start = self.buf.len();
        self.buf.extend_from_slice(&[0u8; FRAME_HEADER_LEN]);
        let payload_at = self.buf.len();
        if let Err(e) = codec::encode_into(value, &mut self.buf) {
            self.buf.truncate(start);
            return Err(RecordError::Encode(e));
        }
        let payload_len = self.buf.len() - payload_at;
        let len = match u32::try_from(payload_len) {
            Ok(len) if len <= MAX_FRAME_LEN => len,
            _ => {
                self.buf.truncate(start);
                return Err(RecordError::Encode(format!(
                    "payload of {payload_len} bytes exceeds the maximum frame of {MAX_FRAME_LEN} bytes"
                )));
            }
        };
        let len_bytes = len.to_le_bytes();
        let crc = frame_crc(len_bytes, &self.buf[payload_at..]);
        self.buf[start..start + 4].copy_from_slice(&len_bytes);
        self.buf[start + 4..payload_at].copy_from_slice(&crc.to_le_bytes());
        self.inner
            .write_all(&self.buf)
            .map_err(|source| RecordError::Io {
                path: self.name.clone(),
                source,
            })?;
        self.bytes += self.buf.len() as u64;
        Ok(())
    }

    /// Pushes everything appended so far to the inner writer's destination (the OS,
    /// for a file): after this returns, a SIGKILL loses nothing already appended.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.inner.flush().map_err(|source| RecordError::Io {
            path: self.name.clone(),
            source,
        })
    }

    /// Data frames appended so far (the header frame is not counted).
    pub fn frames_written(&self) -> u64 {
        self.frames
    }

    /// Bytes handed to the inner writer so far: preamble, header frame and data frames.
    /// Once flushed, a file's size.
    pub fn bytes_written(&self) -> u64 {
        self.bytes
    }

    /// The file's name as errors show it (`<writer>` for [`LogWriter::new`]).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Flushes and returns the inner writer.
    pub fn into_inner(mut self) -> Result<W, RecordError> {
        self.flush()?;
        Ok(self.inner)
    }
}
