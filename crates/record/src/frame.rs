//! Frame-level checks shared by the writer and the reader: the CRC, whether a whole
//! good frame starts at a position, and the forward scan that resynchronises after
//! damage. Nothing here decodes payloads.

use crate::MAX_FRAME_LEN;

/// Bytes before a frame's payload: `len: u32 LE`, `crc: u32 LE`.
pub(crate) const FRAME_HEADER_LEN: usize = 8;

/// CRC-32 (IEEE, as zlib / PNG) of the frame's four length bytes followed by its payload.
pub(crate) fn frame_crc(len_bytes: [u8; 4], payload: &[u8]) -> u32 {
    let mut hasher = crc32fast::Hasher::new();
    hasher.update(&len_bytes);
    hasher.update(payload);
    hasher.finalize()
}

/// What is found at a position of the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Check {
    /// A whole frame whose CRC matches; its payload is `len` bytes.
    Whole { len: usize },
    /// The file ends before the frame does (its length, if readable, is sane):
    /// at least `missing` more bytes would be needed.
    Short { missing: u64 },
    /// The length is impossible or the CRC does not match.
    Bad,
}

fn u32_at(buf: &[u8], pos: usize) -> Option<[u8; 4]> {
    let end = pos.checked_add(4)?;
    buf.get(pos..end)?.try_into().ok()
}

/// Checks the frame that would start at `pos` (`pos` may be at or past the end).
pub(crate) fn check(buf: &[u8], pos: usize) -> Check {
    let rest = buf.len().saturating_sub(pos);
    let Some(len_bytes) = u32_at(buf, pos) else {
        return Check::Short {
            missing: (FRAME_HEADER_LEN - rest.min(FRAME_HEADER_LEN)) as u64,
        };
    };
    let len = u32::from_le_bytes(len_bytes);
    if len > MAX_FRAME_LEN {
        return Check::Bad;
    }
    let len = len as usize;
    let total = FRAME_HEADER_LEN + len;
    let Some(crc_bytes) = u32_at(buf, pos + 4).filter(|_| rest >= total) else {
        return Check::Short {
            missing: (total - rest.min(total)) as u64,
        };
    };
    let start = pos + FRAME_HEADER_LEN;
    match buf.get(start..start + len) {
        Some(payload) if frame_crc(len_bytes, payload) == u32::from_le_bytes(crc_bytes) => {
            Check::Whole { len }
        }
        _ => Check::Bad,
    }
}

/// The first position at or after `from` where a whole good frame starts.
///
/// Byte by byte; a position is only CRC-checked when its length is sane and fits in
/// the file, so scanning garbage is cheap in practice (worst case, crafted input,
/// `O(n * min(n, MAX_FRAME_LEN))`).
pub(crate) fn resync(buf: &[u8], from: usize) -> Option<usize> {
    let last = buf.len().checked_sub(FRAME_HEADER_LEN)?;
    (from..=last).find(|&p| matches!(check(buf, p), Check::Whole { .. }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(payload: &[u8]) -> Vec<u8> {
        let len = (payload.len() as u32).to_le_bytes();
        let mut out = len.to_vec();
        out.extend_from_slice(&frame_crc(len, payload).to_le_bytes());
        out.extend_from_slice(payload);
        out
    }

    #[test]
    fn whole_short_bad() {
        let f = frame(b"hello");
        assert_eq!(check(&f, 0), Check::Whole { len: 5 });
        assert_eq!(check(&f[..3], 0), Check::Short { missing: 5 });
        assert_eq!(check(&f[..8], 0), Check::Short { missing: 5 });
        assert_eq!(check(&f, 13), Check::Short { missing: 8 });
        assert_eq!(check(&f, usize::MAX), Check::Short { missing: 8 });
        let mut bad = f.clone();
        bad[10] ^= 1;
        assert_eq!(check(&bad, 0), Check::Bad);
        let mut huge = f;
        huge[3] = 0xff;
        assert_eq!(check(&huge, 0), Check::Bad);
    }

    #[test]
    fn zero_filled_region_is_not_a_frame() {
        // A zero length with a zero CRC would match a CRC of the payload alone;
        // covering the length bytes too is what rules it out.
        assert_eq!(check(&[0u8; 64], 0), Check::Bad);
        assert_eq!(resync(&[0u8; 64], 0), None);
    }

    #[test]
    fn resync_finds_next_frame() {
        let mut buf = vec![0xAAu8; 37];
        let at = buf.len();
        buf.extend(frame(b"abc"));
        assert_eq!(resync(&buf, 0), Some(at));
        assert_eq!(resync(&buf, at + 1), None);
        assert_eq!(resync(&[], 0), None);
    }
}
