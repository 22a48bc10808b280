//! Emergency objects (CiA 301 §7.2.7): 8 bytes on COB-ID `0x080 + node`: the
//! error code (`u16`, little endian), the error register (object 0x1001) and five
//! manufacturer-specific bytes.

use crate::frame::{CanFrame, NodeId};

/// Error code 0x0000: error reset or no error (sent when a fault is reset).
pub const NO_ERROR: u16 = 0x0000;
/// Error code 0x8100: communication, generic (here: the NMT state left Operational
/// while the power stage was enabled).
pub const COMMUNICATION: u16 = 0x8100;
/// Error code 0x8130: life guard error or heartbeat error (here: the master's
/// heartbeat timed out).
pub const HEARTBEAT_ERROR: u16 = 0x8130;
/// Error code 0x8250: RPDO timeout (here: no RPDO, or no SYNC to act on one, for the
/// configured number of cycles).
pub const RPDO_TIMEOUT: u16 = 0x8250;
/// Error code 0x8611 (CiA 402): following error (here: a latched target stepped
/// further than the drive allows in one cycle).
pub const FOLLOWING_ERROR: u16 = 0x8611;

/// Error register (0x1001) bit 0: generic error (set while any error is present).
pub const REG_GENERIC: u8 = 0x01;
/// Error register bit 4: communication error.
pub const REG_COMMUNICATION: u8 = 0x10;
/// Error register bit 5: device profile specific.
pub const REG_PROFILE: u8 = 0x20;

/// One emergency message.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Emcy {
    /// Emergency error code.
    pub code: u16,
    /// Error register (0x1001).
    pub register: u8,
    /// Manufacturer-specific bytes.
    pub vendor: [u8; 5],
}

impl Emcy {
    /// The frame from `node`.
    pub fn encode(&self, node: NodeId) -> CanFrame {
        let c = self.code.to_le_bytes();
        let v = self.vendor;
        CanFrame::fixed(
            node.emcy(),
            [c[0], c[1], self.register, v[0], v[1], v[2], v[3], v[4]],
        )
    }

    /// Decodes an EMCY payload; `None` unless it is 8 bytes.
    pub fn decode(p: &[u8]) -> Option<Self> {
        let b: &[u8; 8] = p.try_into().ok()?;
        Some(Self {
            code: u16::from_le_bytes([b[0], b[1]]),
            register: b[2],
            vendor: [b[3], b[4], b[5], b[6], b[7]],
        })
    }

    /// A short name for the codes this crate sends.
    pub fn description(&self) -> &'static str {
        match self.code {
            NO_ERROR => "error reset / no error",
            COMMUNICATION => "communication error",
            HEARTBEAT_ERROR => "life guard / heartbeat error",
            RPDO_TIMEOUT => "RPDO timeout",
            FOLLOWING_ERROR => "following error",
            _ => "device-specific error",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn emcy_round_trip() {
        let n = NodeId::new(9).unwrap();
        let e = Emcy {
            code: RPDO_TIMEOUT,
            register: REG_GENERIC | REG_COMMUNICATION,
            vendor: [1, 2, 3, 4, 5],
        };
        let f = e.encode(n);
        assert_eq!(
            (f.id, f.payload()),
            (0x089, &[0x50u8, 0x82, 0x11, 1, 2, 3, 4, 5][..])
        );
        assert_eq!(Emcy::decode(f.payload()), Some(e));
        assert_eq!(Emcy::decode(&f.payload()[..7]), None);
        assert_eq!(e.description(), "RPDO timeout");
    }
}
