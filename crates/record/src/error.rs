//! Errors of opening, creating and writing logs, and the damage found in a log's frames.

use std::fmt;

/// Why a log could not be created, written or opened. Display is one line naming the
/// file (or `<bytes>` / `<writer>` when there is none) and the byte offset where one
/// applies.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The operating system refused a read or write.
    #[error("{path}: {source}")]
    Io {
        /// The file (or `<bytes>` / `<writer>`).
        path: String,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The input does not start with a log preamble (magic and format version).
    #[error("{path}: not a winch log: {reason}")]
    NotALog {
        /// The file.
        path: String,
        /// What was found instead, with its byte offset.
        reason: String,
    },
    /// The file is a log of a format version this reader does not know.
    #[error(
        "{path}: unsupported log format version {found} at byte 8 (this build reads version {})",
        crate::FORMAT_VERSION
    )]
    UnsupportedVersion {
        /// The file.
        path: String,
        /// The version found in the preamble.
        found: u32,
    },
    /// The header frame is cut, damaged, or does not decode.
    #[error("{path}: bad log header: {reason}")]
    BadHeader {
        /// The file.
        path: String,
        /// What is wrong, with its byte offset.
        reason: String,
    },
    /// A snapshot file is damaged or not a snapshot.
    #[error("{path}: bad snapshot: {why}")]
    Corrupt {
        /// The file.
        path: String,
        /// What is wrong, with its byte offset where it has one.
        why: String,
    },
    /// [`crate::LogWriter::create`] refused to overwrite an existing file.
    #[error("{path}: already exists (refusing to overwrite a log; use create_or_truncate)")]
    Exists {
        /// The file.
        path: String,
    },
    /// The path is the log of another run (a logger refuses to add a segment to it).
    #[error("{path}: {why}")]
    Taken {
        /// The file.
        path: String,
        /// Whose log it is.
        why: String,
    },
    /// A value could not be encoded, or its encoding exceeds [`crate::MAX_FRAME_LEN`].
    #[error("cannot encode log frame: {0}")]
    Encode(String),
}

impl RecordError {
    /// Whether the operating system refused a write because the disk (or the user's
    /// quota) is full: retrying, or a restarted writer, would fail the same way.
    pub fn is_disk_full(&self) -> bool {
        match self {
            RecordError::Io { source, .. } => matches!(
                source.kind(),
                std::io::ErrorKind::StorageFull | std::io::ErrorKind::QuotaExceeded
            ),
            _ => false,
        }
    }
}

/// Damage found while iterating a log's data frames. Display is one line naming the
/// byte offset (from the start of the file) of the frame concerned.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Damage {
    /// The frame at `offset` failed its integrity check (its CRC does not match, or its
    /// length is impossible); the reader skipped to the next whole good frame.
    BadCrc {
        /// Offset of the damaged frame's length field.
        offset: u64,
    },
    /// The frame at `offset` is intact (its CRC matches) but its payload does not
    /// decode as the requested type; the reader went on with the next frame.
    Undecodable {
        /// Offset of the frame's length field.
        offset: u64,
        /// The decoder's message.
        reason: String,
    },
    /// The log ends inside the frame at `offset` (the writer was stopped mid-write);
    /// this is the last item of an iteration.
    Torn {
        /// Offset of the incomplete frame.
        offset: u64,
    },
}

impl Damage {
    /// Byte offset of the frame concerned.
    pub fn offset(&self) -> u64 {
        match self {
            Damage::BadCrc { offset }
            | Damage::Undecodable { offset, .. }
            | Damage::Torn { offset } => *offset,
        }
    }
}

impl fmt::Display for Damage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Damage::BadCrc { offset } => write!(
                f,
                "damaged frame at byte {offset} (bad CRC or length); skipped to the next whole frame"
            ),
            Damage::Undecodable { offset, reason } => {
                write!(f, "frame at byte {offset} does not decode: {reason}")
            }
            Damage::Torn { offset } => {
                write!(f, "log ends inside the frame at byte {offset} (torn tail)")
            }
        }
    }
}

impl std::error::Error for Damage {}
