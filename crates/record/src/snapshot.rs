//! A process's state in one file: what a hot-swapped estimator hands its successor.
//! `WINCHSNP`, then one frame (length, CRC, bincode payload) as in a run log; written
//! to a temporary name and renamed, so a reader sees the whole file or none.

use crate::{codec, frame, RecordError};
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::path::Path;

/// The first bytes of a snapshot file.
pub const SNAPSHOT_MAGIC: &[u8; 8] = b"WINCHSNP";

/// Writes `value` to `path` atomically.
pub fn write<T: Serialize>(path: &Path, value: &T) -> Result<(), RecordError> {
    let mut payload = Vec::new();
    codec::encode_into(value, &mut payload).map_err(|e| RecordError::Encode(e.to_string()))?;
    let len = u32::try_from(payload.len())
        .map_err(|_| RecordError::Encode(format!("a {} byte snapshot", payload.len())))?;
    let mut bytes = SNAPSHOT_MAGIC.to_vec();
    bytes.extend_from_slice(&len.to_le_bytes());
    bytes.extend_from_slice(&frame::frame_crc(len.to_le_bytes(), &payload).to_le_bytes());
    bytes.extend_from_slice(&payload);
    let tmp = path.with_extension("tmp");
    let io = |e: std::io::Error| RecordError::Io {
        path: path.display().to_string(),
        source: e,
    };
    std::fs::write(&tmp, &bytes).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

/// Reads a snapshot; a damaged or foreign file is an error naming the file.
pub fn read<T: DeserializeOwned>(path: &Path) -> Result<T, RecordError> {
    let p = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| RecordError::Io {
        path: p.clone(),
        source,
    })?;
    let bad = |why: String| RecordError::Corrupt {
        path: p.clone(),
        why,
    };
    if bytes.len() < 16 || &bytes[..8] != SNAPSHOT_MAGIC {
        return Err(bad("not a snapshot (no WINCHSNP magic)".into()));
    }
    let len_bytes: [u8; 4] = bytes[8..12].try_into().map_err(|_| bad("short".into()))?;
    let crc = u32::from_le_bytes(bytes[12..16].try_into().map_err(|_| bad("short".into()))?);
    let payload = &bytes[16..];
    if payload.len() != u32::from_le_bytes(len_bytes) as usize {
        return Err(bad(format!(
            "length {} but {} payload bytes",
            u32::from_le_bytes(len_bytes),
            payload.len()
        )));
    }
    if frame::frame_crc(len_bytes, payload) != crc {
        return Err(bad("CRC mismatch at byte offset 12".into()));
    }
    codec::decode(payload).map_err(bad)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_snapshot_round_trips_and_damage_is_named() {
        let dir = std::env::temp_dir().join(format!("winch-snap-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("s.bin");
        let v: Vec<f64> = vec![1.0, f64::MIN_POSITIVE, -3.25e-300];
        write(&p, &v).unwrap();
        let back: Vec<f64> = read(&p).unwrap();
        assert_eq!(
            v.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            back.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
        );
        let mut bytes = std::fs::read(&p).unwrap();
        let last = bytes.len() - 1;
        bytes[last] ^= 1;
        std::fs::write(&p, &bytes).unwrap();
        let e = read::<Vec<f64>>(&p).unwrap_err().to_string();
        assert!(e.contains("s.bin") && e.contains("CRC"), "{e}");
        std::fs::write(&p, b"hello").unwrap();
        assert!(read::<Vec<f64>>(&p)
            .unwrap_err()
            .to_string()
            .contains("magic"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
