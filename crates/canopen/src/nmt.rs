//! Network management (CiA 301 §7.2.8.3): NMT commands, NMT states and their
//! heartbeat / boot-up messages, SYNC, and a heartbeat producer that counts cycles.

use crate::frame::{CanFrame, NodeId, COB_NMT, COB_SYNC};

/// An NMT command, byte 0 of a frame on COB-ID 0x000 (byte 1: node id, 0 = all).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum NmtCommand {
    /// Start remote node: to Operational (PDOs run).
    Start = 0x01,
    /// Stop remote node: to Stopped (only NMT and heartbeat).
    Stop = 0x02,
    /// Enter Pre-operational (SDO, no PDO).
    EnterPreOperational = 0x80,
    /// Reset node: the whole application, then boot-up.
    ResetNode = 0x81,
    /// Reset communication: communication parameters to defaults, then boot-up.
    ResetCommunication = 0x82,
}

impl NmtCommand {
    /// Decodes command byte `b`.
    pub fn from_byte(b: u8) -> Option<Self> {
        Some(match b {
            0x01 => Self::Start,
            0x02 => Self::Stop,
            0x80 => Self::EnterPreOperational,
            0x81 => Self::ResetNode,
            0x82 => Self::ResetCommunication,
            _ => return None,
        })
    }
}

/// The NMT command frame for `node` (`None`: every node).
pub fn nmt_frame(cmd: NmtCommand, node: Option<NodeId>) -> CanFrame {
    CanFrame::fixed(COB_NMT, [cmd as u8, node.map_or(0, NodeId::get)])
}

/// Decodes an NMT frame's payload: the command and its addressee (0 = all nodes).
/// `None` for a wrong length or an unknown command.
pub fn decode_nmt(payload: &[u8]) -> Option<(NmtCommand, u8)> {
    match *payload {
        [cmd, node] => Some((NmtCommand::from_byte(cmd)?, node)),
        _ => None,
    }
}

/// A node's NMT state as its heartbeat reports it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum NmtState {
    /// Initialising; on the wire only as the boot-up message (state byte 0).
    Initialising = 0x00,
    /// Stopped.
    Stopped = 0x04,
    /// Operational.
    Operational = 0x05,
    /// Pre-operational.
    PreOperational = 0x7F,
}

impl NmtState {
    /// Decodes a heartbeat state byte (bit 7, the node-guarding toggle, ignored).
    pub fn from_byte(b: u8) -> Option<Self> {
        Some(match b & 0x7F {
            0x00 => Self::Initialising,
            0x04 => Self::Stopped,
            0x05 => Self::Operational,
            0x7F => Self::PreOperational,
            _ => return None,
        })
    }
}

/// The heartbeat of `node` in `state` (the boot-up message when `Initialising`).
pub fn heartbeat_frame(node: NodeId, state: NmtState) -> CanFrame {
    CanFrame::fixed(node.heartbeat(), [state as u8])
}

/// Decodes a heartbeat payload; `None` for a wrong length or state byte.
pub fn decode_heartbeat(payload: &[u8]) -> Option<NmtState> {
    match *payload {
        [b] => NmtState::from_byte(b),
        _ => None,
    }
}

/// The SYNC frame: no data, or one counter byte (CiA 301 allows 1..=240, a
/// consumer configured without a counter must receive the empty form).
pub fn sync_frame(counter: Option<u8>) -> CanFrame {
    match counter {
        None => CanFrame::fixed(COB_SYNC, []),
        Some(c) => CanFrame::fixed(COB_SYNC, [c]),
    }
}

/// Converts a time in milliseconds to whole control cycles of `cycle_us`
/// microseconds, rounding up; 0 ms stays 0 (disabled), anything else is at least 1.
pub fn ms_to_cycles(ms: u32, cycle_us: u32) -> u64 {
    if ms == 0 {
        return 0;
    }
    (u64::from(ms) * 1000)
        .div_ceil(u64::from(cycle_us.max(1)))
        .max(1)
}

/// A heartbeat producer that does not own time: [`HeartbeatProducer::poll`] with
/// the cycle number returns a frame every `period_cycles` cycles (the first at the
/// first poll).
#[derive(Clone, Debug)]
pub struct HeartbeatProducer {
    node: NodeId,
    period_cycles: u64,
    next: Option<u64>,
}

impl HeartbeatProducer {
    /// Produces `node`'s heartbeat every `period_cycles` cycles (0: never).
    pub fn new(node: NodeId, period_cycles: u64) -> Self {
        Self {
            node,
            period_cycles,
            next: None,
        }
    }

    /// Changes the period; the next heartbeat goes out at the next poll.
    pub fn set_period(&mut self, period_cycles: u64) {
        self.period_cycles = period_cycles;
        self.next = None;
    }

    /// The period in cycles (0: disabled).
    pub fn period_cycles(&self) -> u64 {
        self.period_cycles
    }

    /// The heartbeat for cycle `cycle` if one is due.
    pub fn poll(&mut self, cycle: u64, state: NmtState) -> Option<CanFrame> {
        if self.period_cycles == 0 {
            return None;
        }
        match self.next {
            Some(next) if cycle < next => None,
            _ => {
                self.next = Some(cycle.saturating_add(self.period_cycles));
                Some(heartbeat_frame(self.node, state))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nmt_and_heartbeat_codec() {
        let n = NodeId::new(3).unwrap();
        let f = nmt_frame(NmtCommand::ResetCommunication, Some(n));
        assert_eq!((f.id, f.payload()), (0x000, &[0x82u8, 3][..]));
        assert_eq!(
            decode_nmt(f.payload()),
            Some((NmtCommand::ResetCommunication, 3))
        );
        assert_eq!(decode_nmt(&[0x01, 0]), Some((NmtCommand::Start, 0)));
        assert_eq!(decode_nmt(&[0x55, 0]), None);
        assert_eq!(decode_nmt(&[0x01]), None);
        for s in [
            NmtState::Initialising,
            NmtState::Stopped,
            NmtState::Operational,
            NmtState::PreOperational,
        ] {
            let f = heartbeat_frame(n, s);
            assert_eq!(f.id, 0x703);
            assert_eq!(decode_heartbeat(f.payload()), Some(s));
        }
        assert_eq!(decode_heartbeat(&[0x85]), Some(NmtState::Operational)); // toggle bit
        assert_eq!(decode_heartbeat(&[0x33]), None);
        assert_eq!(decode_heartbeat(&[]), None);
        assert_eq!(sync_frame(None).len, 0);
        assert_eq!(sync_frame(Some(7)).payload(), &[7]);
    }

    #[test]
    fn heartbeat_producer_counts_cycles() {
        let n = NodeId::new(1).unwrap();
        let mut p = HeartbeatProducer::new(n, ms_to_cycles(100, 1000));
        let due: Vec<u64> = (0..350)
            .filter(|&k| p.poll(k, NmtState::Operational).is_some())
            .collect();
        assert_eq!(due, [0, 100, 200, 300]);
        assert_eq!(ms_to_cycles(0, 1000), 0);
        assert_eq!(ms_to_cycles(1, 2000), 1);
        assert_eq!(ms_to_cycles(5, 2000), 3);
        let mut off = HeartbeatProducer::new(n, 0);
        assert!(off.poll(0, NmtState::Operational).is_none());
    }
}
