//! Expedited SDO transfers (CiA 301 §7.2.4): at most 4 data bytes in one request
//! and one response. Segmented and block transfers are not implemented; a server
//! answers them with [`AbortCode::COMMAND_UNKNOWN`].
//!
//! Byte 0 is the command specifier, bytes 1–2 the index (little endian), byte 3
//! the sub-index, bytes 4–7 the data or the abort code.
//!
//! | frame | byte 0 |
//! |---|---|
//! | download request, 4 / 3 / 2 / 1 bytes | `0x23` / `0x27` / `0x2B` / `0x2F` |
//! | download response | `0x60` |
//! | upload request | `0x40` |
//! | upload response, 4 / 3 / 2 / 1 bytes (size unindicated: `0x42`) | `0x43` / `0x47` / `0x4B` / `0x4F` |
//! | abort (either direction) | `0x80` |

use crate::frame::{CanFrame, NodeId};
use std::fmt;

/// An SDO abort code (CiA 301 table 22), with the codes this crate uses named.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct AbortCode(pub u32);

impl AbortCode {
    /// SDO protocol timed out.
    pub const TIMEOUT: Self = Self(0x0504_0000);
    /// Client/server command specifier not valid or unknown.
    pub const COMMAND_UNKNOWN: Self = Self(0x0504_0001);
    /// Unsupported access to an object.
    pub const UNSUPPORTED_ACCESS: Self = Self(0x0601_0000);
    /// Attempt to read a write-only object.
    pub const WRITE_ONLY: Self = Self(0x0601_0001);
    /// Attempt to write a read-only object.
    pub const READ_ONLY: Self = Self(0x0601_0002);
    /// Object does not exist in the object dictionary.
    pub const NO_OBJECT: Self = Self(0x0602_0000);
    /// Object cannot be mapped to the PDO.
    pub const CANNOT_MAP: Self = Self(0x0604_0041);
    /// Data type does not match, length of service parameter does not match.
    pub const LENGTH_MISMATCH: Self = Self(0x0607_0010);
    /// Sub-index does not exist.
    pub const NO_SUBINDEX: Self = Self(0x0609_0011);
    /// Invalid value for parameter (download only).
    pub const INVALID_VALUE: Self = Self(0x0609_0030);
    /// General error.
    pub const GENERAL: Self = Self(0x0800_0000);
    /// Data cannot be transferred or stored because of the present device state.
    pub const DEVICE_STATE: Self = Self(0x0800_0022);

    /// The standard's wording, for the codes named above.
    pub fn description(self) -> &'static str {
        match self {
            Self::TIMEOUT => "SDO protocol timed out",
            Self::COMMAND_UNKNOWN => "command specifier not valid or unknown",
            Self::UNSUPPORTED_ACCESS => "unsupported access to an object",
            Self::WRITE_ONLY => "attempt to read a write-only object",
            Self::READ_ONLY => "attempt to write a read-only object",
            Self::NO_OBJECT => "object does not exist in the object dictionary",
            Self::CANNOT_MAP => "object cannot be mapped to the PDO",
            Self::LENGTH_MISMATCH => "data type or length does not match",
            Self::NO_SUBINDEX => "sub-index does not exist",
            Self::INVALID_VALUE => "invalid value for parameter",
            Self::GENERAL => "general error",
            Self::DEVICE_STATE => "not possible in the present device state",
            _ => "unlisted abort code",
        }
    }
}

impl fmt::Display for AbortCode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "0x{:08X} ({})", self.0, self.description())
    }
}

/// An SDO request (client to server, COB-ID `0x600 + node`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SdoRequest {
    /// Expedited download (write) of `size` (1..=4) bytes of `value`, little endian.
    Download {
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
        /// Value, little endian in its `size` low bytes.
        value: u32,
        /// Number of bytes, 1..=4.
        size: u8,
    },
    /// Upload (read) initiate.
    Upload {
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
    },
    /// The client aborts a transfer.
    Abort {
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
        /// Why.
        code: AbortCode,
    },
}

/// An SDO response (server to client, COB-ID `0x580 + node`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SdoResponse {
    /// The download was accepted.
    Downloaded {
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
    },
    /// Expedited upload response.
    Uploaded {
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
        /// Value (little endian bytes 4–7).
        value: u32,
        /// Number of valid bytes, if the server indicated it.
        size: Option<u8>,
    },
    /// The server refused or aborted the transfer.
    Abort {
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
        /// Why.
        code: AbortCode,
    },
}

/// Why a payload is not an SDO frame this crate understands. The index and
/// sub-index are reported when the frame was long enough to carry them, so a
/// server can abort naming them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SdoDecodeError {
    /// Not 8 bytes long (CiA 301 SDO frames always are).
    BadLength(usize),
    /// A command specifier this crate does not implement (segmented, block…).
    Unsupported {
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
        /// Byte 0.
        command: u8,
    },
}

fn header(cs: u8, index: u16, sub: u8, tail: u32) -> [u8; 8] {
    let i = index.to_le_bytes();
    let t = tail.to_le_bytes();
    [cs, i[0], i[1], sub, t[0], t[1], t[2], t[3]]
}

fn split(p: &[u8]) -> Result<(u8, u16, u8, u32), SdoDecodeError> {
    let b: &[u8; 8] = p
        .try_into()
        .map_err(|_| SdoDecodeError::BadLength(p.len()))?;
    Ok((
        b[0],
        u16::from_le_bytes([b[1], b[2]]),
        b[3],
        u32::from_le_bytes([b[4], b[5], b[6], b[7]]),
    ))
}

/// Keeps the low `size` bytes of `value`.
fn truncate(value: u32, size: u8) -> u32 {
    match size {
        1 => value & 0xFF,
        2 => value & 0xFFFF,
        3 => value & 0xFF_FFFF,
        _ => value,
    }
}

impl SdoRequest {
    /// The request frame to `node`. A `Download` size outside 1..=4 is sent as 4.
    pub fn encode(&self, node: NodeId) -> CanFrame {
        let bytes = match *self {
            SdoRequest::Download {
                index,
                sub,
                value,
                size,
            } => {
                let size = if (1..=4).contains(&size) { size } else { 4 };
                let cs = 0x23 | ((4 - size) << 2);
                header(cs, index, sub, truncate(value, size))
            }
            SdoRequest::Upload { index, sub } => header(0x40, index, sub, 0),
            SdoRequest::Abort { index, sub, code } => header(0x80, index, sub, code.0),
        };
        CanFrame::fixed(node.sdo_rx(), bytes)
    }

    /// Decodes a request payload.
    pub fn decode(p: &[u8]) -> Result<Self, SdoDecodeError> {
        let (cs, index, sub, tail) = split(p)?;
        match cs {
            // Download initiate, expedited, size indicated: ccs = 1, e = 1, s = 1.
            0x23 | 0x27 | 0x2B | 0x2F => {
                let size = 4 - ((cs >> 2) & 3);
                Ok(SdoRequest::Download {
                    index,
                    sub,
                    value: truncate(tail, size),
                    size,
                })
            }
            0x40 => Ok(SdoRequest::Upload { index, sub }),
            0x80 => Ok(SdoRequest::Abort {
                index,
                sub,
                code: AbortCode(tail),
            }),
            command => Err(SdoDecodeError::Unsupported {
                index,
                sub,
                command,
            }),
        }
    }
}

impl SdoResponse {
    /// The response frame from `node`. An `Uploaded` size outside 1..=4 is sent
    /// as "size not indicated" (0x42, 4 bytes).
    pub fn encode(&self, node: NodeId) -> CanFrame {
        let bytes = match *self {
            SdoResponse::Downloaded { index, sub } => header(0x60, index, sub, 0),
            SdoResponse::Uploaded {
                index,
                sub,
                value,
                size,
            } => match size {
                Some(s @ 1..=4) => header(0x43 | ((4 - s) << 2), index, sub, truncate(value, s)),
                _ => header(0x42, index, sub, value),
            },
            SdoResponse::Abort { index, sub, code } => header(0x80, index, sub, code.0),
        };
        CanFrame::fixed(node.sdo_tx(), bytes)
    }

    /// Decodes a response payload.
    pub fn decode(p: &[u8]) -> Result<Self, SdoDecodeError> {
        let (cs, index, sub, tail) = split(p)?;
        match cs {
            0x60 => Ok(SdoResponse::Downloaded { index, sub }),
            0x43 | 0x47 | 0x4B | 0x4F => {
                let s = 4 - ((cs >> 2) & 3);
                Ok(SdoResponse::Uploaded {
                    index,
                    sub,
                    value: truncate(tail, s),
                    size: Some(s),
                })
            }
            0x42 => Ok(SdoResponse::Uploaded {
                index,
                sub,
                value: tail,
                size: None,
            }),
            0x80 => Ok(SdoResponse::Abort {
                index,
                sub,
                code: AbortCode(tail),
            }),
            command => Err(SdoDecodeError::Unsupported {
                index,
                sub,
                command,
            }),
        }
    }

    /// The object the response is about.
    pub fn object(&self) -> (u16, u8) {
        match *self {
            SdoResponse::Downloaded { index, sub }
            | SdoResponse::Uploaded { index, sub, .. }
            | SdoResponse::Abort { index, sub, .. } => (index, sub),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expedited_round_trips() {
        let n = NodeId::new(2).unwrap();
        let reqs = [
            SdoRequest::Download {
                index: 0x6060,
                sub: 0,
                value: 8,
                size: 1,
            },
            SdoRequest::Download {
                index: 0x1017,
                sub: 0,
                value: 100,
                size: 2,
            },
            SdoRequest::Download {
                index: 0x1016,
                sub: 1,
                value: 0x007F_012C,
                size: 4,
            },
            SdoRequest::Download {
                index: 0x2000,
                sub: 3,
                value: 0xABCDEF,
                size: 3,
            },
            SdoRequest::Upload {
                index: 0x6041,
                sub: 0,
            },
            SdoRequest::Abort {
                index: 0x6041,
                sub: 0,
                code: AbortCode::TIMEOUT,
            },
        ];
        for r in reqs {
            let f = r.encode(n);
            assert_eq!((f.id, f.len), (0x602, 8));
            assert_eq!(SdoRequest::decode(f.payload()), Ok(r));
        }
        let f = reqs[0].encode(n);
        assert_eq!(f.payload(), &[0x2F, 0x60, 0x60, 0, 8, 0, 0, 0]);
        let resps = [
            SdoResponse::Downloaded {
                index: 0x6060,
                sub: 0,
            },
            SdoResponse::Uploaded {
                index: 0x6061,
                sub: 0,
                value: 8,
                size: Some(1),
            },
            SdoResponse::Uploaded {
                index: 0x6064,
                sub: 0,
                value: 0xFFFF_FFFE,
                size: Some(4),
            },
            SdoResponse::Uploaded {
                index: 0x6064,
                sub: 0,
                value: 7,
                size: None,
            },
            SdoResponse::Abort {
                index: 0x1234,
                sub: 0,
                code: AbortCode::NO_OBJECT,
            },
        ];
        for r in resps {
            let f = r.encode(n);
            assert_eq!((f.id, f.len), (0x582, 8));
            assert_eq!(SdoResponse::decode(f.payload()), Ok(r));
        }
        let f = resps[4].encode(n);
        assert_eq!(f.payload(), &[0x80, 0x34, 0x12, 0, 0, 0, 0x02, 0x06]);
    }

    #[test]
    fn malformed_is_an_error_not_a_panic() {
        assert_eq!(
            SdoRequest::decode(&[0x40, 0x41]),
            Err(SdoDecodeError::BadLength(2))
        );
        assert_eq!(SdoResponse::decode(&[]), Err(SdoDecodeError::BadLength(0)));
        // Segmented download initiate (e = 0): named, not understood.
        assert_eq!(
            SdoRequest::decode(&[0x21, 0x00, 0x10, 0, 4, 0, 0, 0]),
            Err(SdoDecodeError::Unsupported {
                index: 0x1000,
                sub: 0,
                command: 0x21
            })
        );
        assert_eq!(
            AbortCode::NO_OBJECT.to_string(),
            "0x06020000 (object does not exist in the object dictionary)"
        );
    }
}
