//! The one place that names bincode: every payload (header and data frames) is
//! encoded and decoded here, with one fixed configuration.
//!
//! The configuration is `bincode::config::standard()` (little endian, variable-length
//! integers) with a decode limit of [`DECODE_LIMIT`] bytes, so a corrupt (or
//! mistyped) length prefix inside a payload is an error, never a huge allocation.
//! The limit only affects decoding; encoded bytes are plain `standard()`.

use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::MAX_FRAME_LEN;

/// Upper bound on what decoding one payload may claim to allocate.
///
/// bincode claims `len * size_of::<T>()` for a container before filling it, which can
/// exceed the payload's own size (a varint `u64` is one byte on the wire, eight in
/// memory), so the bound is a multiple of the largest frame.
pub(crate) const DECODE_LIMIT: usize = 4 * MAX_FRAME_LEN as usize;

const CONFIG: bincode::config::Configuration<
    bincode::config::LittleEndian,
    bincode::config::Varint,
    bincode::config::Limit<DECODE_LIMIT>,
> = bincode::config::standard().with_limit::<DECODE_LIMIT>();

/// Appends the encoding of `value` to `out`.
pub(crate) fn encode_into<T: Serialize + ?Sized>(
    value: &T,
    out: &mut Vec<u8>,
) -> Result<(), String> {
    bincode::serde::encode_into_std_write(value, out, CONFIG)
        .map(|_| ())
        .map_err(|e| e.to_string())
}

/// Decodes a `T` that must occupy exactly all of `bytes`.
pub(crate) fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, String> {
    let (value, used) =
        bincode::serde::decode_from_slice::<T, _>(bytes, CONFIG).map_err(|e| e.to_string())?;
    if used != bytes.len() {
        return Err(format!(
            "payload has {} trailing bytes after the value ({} of {} used)",
            bytes.len() - used,
            used,
            bytes.len()
        ));
    }
    Ok(value)
}
