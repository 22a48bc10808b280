//! The two process data objects of cyclic synchronous position mode, with the
//! fixed mapping this crate uses (and the master writes to a drive):
//!
//! | PDO | COB-ID | bytes 0–1 | bytes 2–5 |
//! |---|---|---|---|
//! | RPDO1 (master → drive) | `0x200 + node` | controlword 0x6040 (`u16`) | target position 0x607A (`i32`) |
//! | TPDO1 (drive → master) | `0x180 + node` | statusword 0x6041 (`u16`) | position actual value 0x6064 (`i32`) |
//!
//! All little endian, 6 bytes each, transmission type 1 (synchronous: an RPDO is
//! acted on at the next SYNC, a TPDO is sent on every SYNC).

use crate::frame::{CanFrame, NodeId};

/// RPDO1 mapping entries (0x1600:01, :02): object index << 16 | sub << 8 | bits.
pub const RPDO1_MAPPING: [u32; 2] = [0x6040_0010, 0x607A_0020];
/// TPDO1 mapping entries (0x1A00:01, :02).
pub const TPDO1_MAPPING: [u32; 2] = [0x6041_0010, 0x6064_0020];
/// Transmission type: synchronous, every SYNC.
pub const TRANSMISSION_SYNC: u8 = 1;
/// Bit 31 of a PDO COB-ID entry (0x1400:01, 0x1800:01): the PDO is not valid.
pub const COB_INVALID: u32 = 0x8000_0000;

/// RPDO1: what the master commands each cycle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rpdo1 {
    /// Controlword (0x6040).
    pub controlword: u16,
    /// Target position (0x607A) (counts).
    pub target: i32,
}

/// TPDO1: what the drive reports on each SYNC.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tpdo1 {
    /// Statusword (0x6041).
    pub statusword: u16,
    /// Position actual value (0x6064) (counts).
    pub position: i32,
}

fn pack(word: u16, value: i32) -> [u8; 6] {
    let w = word.to_le_bytes();
    let v = value.to_le_bytes();
    [w[0], w[1], v[0], v[1], v[2], v[3]]
}

fn unpack(p: &[u8]) -> Option<(u16, i32)> {
    let b: &[u8; 6] = p.try_into().ok()?;
    Some((
        u16::from_le_bytes([b[0], b[1]]),
        i32::from_le_bytes([b[2], b[3], b[4], b[5]]),
    ))
}

impl Rpdo1 {
    /// The frame to `node`.
    pub fn encode(&self, node: NodeId) -> CanFrame {
        CanFrame::fixed(node.rpdo1(), pack(self.controlword, self.target))
    }
    /// Decodes a payload; `None` unless it is 6 bytes.
    pub fn decode(p: &[u8]) -> Option<Self> {
        unpack(p).map(|(controlword, target)| Self {
            controlword,
            target,
        })
    }
}

impl Tpdo1 {
    /// The frame from `node`.
    pub fn encode(&self, node: NodeId) -> CanFrame {
        CanFrame::fixed(node.tpdo1(), pack(self.statusword, self.position))
    }
    /// Decodes a payload; `None` unless it is 6 bytes.
    pub fn decode(p: &[u8]) -> Option<Self> {
        unpack(p).map(|(statusword, position)| Self {
            statusword,
            position,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pdo_round_trips() {
        let n = NodeId::new(4).unwrap();
        let r = Rpdo1 {
            controlword: 0x000F,
            target: -123_456,
        };
        let f = r.encode(n);
        assert_eq!((f.id, f.len), (0x204, 6));
        assert_eq!(f.payload(), &[0x0F, 0, 0xC0, 0x1D, 0xFE, 0xFF]);
        assert_eq!(Rpdo1::decode(f.payload()), Some(r));
        let t = Tpdo1 {
            statusword: 0x1237,
            position: i32::MIN,
        };
        let f = t.encode(n);
        assert_eq!((f.id, f.len), (0x184, 6));
        assert_eq!(Tpdo1::decode(f.payload()), Some(t));
        assert_eq!(Tpdo1::decode(&[0; 5]), None);
        assert_eq!(Rpdo1::decode(&[0; 8]), None);
    }
}
