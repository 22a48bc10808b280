//! Classic CAN frames with 11-bit identifiers, node ids, and the COB-IDs of the
//! CiA 301 predefined connection set.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Largest 11-bit identifier.
pub const MAX_ID: u16 = 0x7FF;

/// COB-ID of NMT commands (master to every node).
pub const COB_NMT: u16 = 0x000;
/// COB-ID of SYNC.
pub const COB_SYNC: u16 = 0x080;
/// EMCY base: a node's emergency object is `0x080 + node`.
pub const EMCY_BASE: u16 = 0x080;
/// TPDO1 base: a node's first transmit PDO is `0x180 + node`.
pub const TPDO1_BASE: u16 = 0x180;
/// RPDO1 base: a node's first receive PDO is `0x200 + node`.
pub const RPDO1_BASE: u16 = 0x200;
/// SDO server-to-client base: `0x580 + node` (the node's SDO responses).
pub const SDO_TX_BASE: u16 = 0x580;
/// SDO client-to-server base: `0x600 + node` (requests to the node).
pub const SDO_RX_BASE: u16 = 0x600;
/// Heartbeat / boot-up base: `0x700 + node`.
pub const HEARTBEAT_BASE: u16 = 0x700;

/// A malformed frame or node id; one line naming the bad value.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Error)]
pub enum FrameError {
    /// The identifier does not fit 11 bits.
    #[error("CAN id 0x{0:X} is above 0x7FF (11-bit identifiers only)")]
    IdOutOfRange(u16),
    /// More than 8 data bytes.
    #[error("CAN frame with {0} data bytes (classic CAN carries at most 8)")]
    TooLong(usize),
    /// A node id outside 1..=127.
    #[error("CANopen node id {0} is outside 1..=127")]
    BadNodeId(u8),
}

/// A classic CAN data frame with an 11-bit identifier.
///
/// `#[repr(C)]` and plain data, so another crate can embed it in a shared-memory
/// message (12 bytes: `id`, `len`, `data`, one trailing padding byte). The fields are
/// public for that reason; a frame built with [`CanFrame::new`] or
/// [`CanFrame::from_parts`] is valid, and a frame from elsewhere can be checked with
/// [`CanFrame::validate`]. Readers never trust `len`: [`CanFrame::payload`] clamps
/// it to 8.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[repr(C)]
pub struct CanFrame {
    /// 11-bit COB-ID.
    pub id: u16,
    /// Number of data bytes, 0..=8.
    pub len: u8,
    /// Data bytes; those past `len` are zero in frames this crate builds.
    pub data: [u8; 8],
}

impl CanFrame {
    /// A frame with identifier `id` carrying `data`.
    pub fn new(id: u16, data: &[u8]) -> Result<Self, FrameError> {
        if id > MAX_ID {
            return Err(FrameError::IdOutOfRange(id));
        }
        if data.len() > 8 {
            return Err(FrameError::TooLong(data.len()));
        }
        let mut bytes = [0u8; 8];
        bytes[..data.len()].copy_from_slice(data);
        Ok(Self {
            id,
            len: data.len() as u8,
            data: bytes,
        })
    }

    /// A frame from its raw fields (as a transport carries them), checked.
    pub fn from_parts(id: u16, len: u8, data: [u8; 8]) -> Result<Self, FrameError> {
        let f = Self { id, len, data };
        f.validate()?;
        Ok(f)
    }

    /// Checks the identifier and the length.
    pub fn validate(&self) -> Result<(), FrameError> {
        if self.id > MAX_ID {
            return Err(FrameError::IdOutOfRange(self.id));
        }
        if self.len > 8 {
            return Err(FrameError::TooLong(self.len as usize));
        }
        Ok(())
    }

    /// The data bytes, `len` clamped to 8.
    pub fn payload(&self) -> &[u8] {
        &self.data[..usize::from(self.len.min(8))]
    }

    /// What this frame is in the predefined connection set.
    pub fn cob(&self) -> Cob {
        Cob::decode(self.id)
    }

    /// Builds a frame this crate knows to be valid: `id` comes from a [`NodeId`] or a
    /// constant, and `N <= 8` is checked at compile time.
    pub(crate) fn fixed<const N: usize>(id: u16, bytes: [u8; N]) -> Self {
        const { assert!(N <= 8) };
        debug_assert!(id <= MAX_ID);
        let mut data = [0u8; 8];
        data[..N].copy_from_slice(&bytes);
        Self {
            id: id & MAX_ID,
            len: N as u8,
            data,
        }
    }
}

/// A CANopen node id, 1..=127.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "u8", into = "u8")]
pub struct NodeId(u8);

impl NodeId {
    /// Checks `id` is in 1..=127.
    pub const fn new(id: u8) -> Result<Self, FrameError> {
        if id >= 1 && id <= 127 {
            Ok(Self(id))
        } else {
            Err(FrameError::BadNodeId(id))
        }
    }

    /// The number.
    pub const fn get(self) -> u8 {
        self.0
    }

    /// This node's EMCY COB-ID.
    pub const fn emcy(self) -> u16 {
        EMCY_BASE + self.0 as u16
    }
    /// This node's TPDO1 COB-ID.
    pub const fn tpdo1(self) -> u16 {
        TPDO1_BASE + self.0 as u16
    }
    /// This node's RPDO1 COB-ID.
    pub const fn rpdo1(self) -> u16 {
        RPDO1_BASE + self.0 as u16
    }
    /// COB-ID of this node's SDO responses (server to client).
    pub const fn sdo_tx(self) -> u16 {
        SDO_TX_BASE + self.0 as u16
    }
    /// COB-ID of SDO requests to this node (client to server).
    pub const fn sdo_rx(self) -> u16 {
        SDO_RX_BASE + self.0 as u16
    }
    /// This node's heartbeat / boot-up COB-ID.
    pub const fn heartbeat(self) -> u16 {
        HEARTBEAT_BASE + self.0 as u16
    }
}

impl TryFrom<u8> for NodeId {
    type Error = FrameError;
    fn try_from(id: u8) -> Result<Self, FrameError> {
        Self::new(id)
    }
}

impl From<NodeId> for u8 {
    fn from(n: NodeId) -> u8 {
        n.0
    }
}

impl std::fmt::Display for NodeId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// The meaning of a COB-ID in the predefined connection set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cob {
    /// 0x000.
    Nmt,
    /// 0x080.
    Sync,
    /// 0x081..=0x0FF.
    Emcy(NodeId),
    /// 0x181..=0x1FF.
    Tpdo1(NodeId),
    /// 0x201..=0x27F.
    Rpdo1(NodeId),
    /// 0x581..=0x5FF: a node's SDO response.
    SdoTx(NodeId),
    /// 0x601..=0x67F: an SDO request to a node.
    SdoRx(NodeId),
    /// 0x701..=0x77F: heartbeat or boot-up.
    Heartbeat(NodeId),
    /// Anything else (other PDOs, LSS, ids above 0x7FF…).
    Other(u16),
}

impl Cob {
    /// Classifies an identifier; total (unknown ids are [`Cob::Other`]).
    pub fn decode(id: u16) -> Cob {
        match id {
            COB_NMT => return Cob::Nmt,
            COB_SYNC => return Cob::Sync,
            _ => {}
        }
        let Ok(node) = NodeId::new((id & 0x7F) as u8) else {
            return Cob::Other(id);
        };
        match id & !0x7F {
            EMCY_BASE => Cob::Emcy(node),
            TPDO1_BASE => Cob::Tpdo1(node),
            RPDO1_BASE => Cob::Rpdo1(node),
            SDO_TX_BASE => Cob::SdoTx(node),
            SDO_RX_BASE => Cob::SdoRx(node),
            HEARTBEAT_BASE => Cob::Heartbeat(node),
            _ => Cob::Other(id),
        }
    }

    /// The identifier.
    pub fn id(self) -> u16 {
        match self {
            Cob::Nmt => COB_NMT,
            Cob::Sync => COB_SYNC,
            Cob::Emcy(n) => n.emcy(),
            Cob::Tpdo1(n) => n.tpdo1(),
            Cob::Rpdo1(n) => n.rpdo1(),
            Cob::SdoTx(n) => n.sdo_tx(),
            Cob::SdoRx(n) => n.sdo_rx(),
            Cob::Heartbeat(n) => n.heartbeat(),
            Cob::Other(id) => id,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constructors_validate() {
        assert_eq!(
            CanFrame::new(0x800, &[]),
            Err(FrameError::IdOutOfRange(0x800))
        );
        assert_eq!(CanFrame::new(0x100, &[0; 9]), Err(FrameError::TooLong(9)));
        let f = CanFrame::new(0x7FF, &[1, 2, 3]).unwrap();
        assert_eq!((f.id, f.len, f.payload()), (0x7FF, 3, &[1u8, 2, 3][..]));
        assert_eq!(f.data, [1, 2, 3, 0, 0, 0, 0, 0]);
        assert_eq!(
            CanFrame::from_parts(0x123, 8, [7; 8]).unwrap().payload(),
            &[7; 8]
        );
        assert_eq!(
            CanFrame::from_parts(0x123, 9, [7; 8]),
            Err(FrameError::TooLong(9))
        );
        // A bad frame from elsewhere never panics a reader.
        let bad = CanFrame {
            id: 0xFFFF,
            len: 200,
            data: [1; 8],
        };
        assert_eq!(bad.payload().len(), 8);
        assert_eq!(bad.cob(), Cob::Other(0xFFFF));
        assert!(bad.validate().is_err());
    }

    #[test]
    fn node_ids() {
        assert_eq!(NodeId::new(0), Err(FrameError::BadNodeId(0)));
        assert_eq!(NodeId::new(128), Err(FrameError::BadNodeId(128)));
        assert_eq!(NodeId::new(127).unwrap().get(), 127);
        assert_eq!(
            FrameError::BadNodeId(0).to_string(),
            "CANopen node id 0 is outside 1..=127"
        );
    }

    #[test]
    fn cob_ids_round_trip() {
        let n = NodeId::new(5).unwrap();
        assert_eq!(
            [
                n.emcy(),
                n.tpdo1(),
                n.rpdo1(),
                n.sdo_tx(),
                n.sdo_rx(),
                n.heartbeat()
            ],
            [0x085, 0x185, 0x205, 0x585, 0x605, 0x705]
        );
        for id in 0..=0x7FFu16 {
            assert_eq!(Cob::decode(id).id(), id);
        }
        assert_eq!(Cob::decode(0x080), Cob::Sync);
        assert_eq!(Cob::decode(0x000), Cob::Nmt);
        assert_eq!(Cob::decode(0x185), Cob::Tpdo1(n));
        assert_eq!(Cob::decode(0x180), Cob::Other(0x180));
        assert_eq!(Cob::decode(0x285), Cob::Other(0x285)); // TPDO2: not modelled
    }

    #[test]
    fn serde_and_layout() {
        assert_eq!(std::mem::size_of::<CanFrame>(), 12);
        let f = CanFrame::new(0x205, &[0x0F, 0, 1, 2, 3, 4]).unwrap();
        let text = serde_json::to_string(&f).unwrap();
        assert_eq!(serde_json::from_str::<CanFrame>(&text).unwrap(), f);
        assert_eq!(serde_json::from_str::<NodeId>("5").unwrap().get(), 5);
        assert!(serde_json::from_str::<NodeId>("0").is_err());
        assert!(serde_json::from_str::<NodeId>("128").is_err());
    }
}
