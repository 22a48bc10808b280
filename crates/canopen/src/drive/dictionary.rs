//! The drive's object dictionary and its expedited SDO server.

use super::{DriveEmulator, FaultReaction, PdoParams, DEVICE_TYPE};
use crate::nmt::ms_to_cycles;
use crate::od;
use crate::pdo::{self, Rpdo1};
use crate::sdo::{AbortCode, SdoDecodeError, SdoRequest, SdoResponse};
use crate::units::wrap;

impl DriveEmulator {
    pub(super) fn on_sdo(&mut self, p: &[u8]) {
        let resp = match SdoRequest::decode(p) {
            Ok(SdoRequest::Upload { index, sub }) => match self.read(index, sub) {
                Ok((value, size)) => SdoResponse::Uploaded {
                    index,
                    sub,
                    value,
                    size: Some(size),
                },
                Err(code) => SdoResponse::Abort { index, sub, code },
            },
            Ok(SdoRequest::Download {
                index,
                sub,
                value,
                size,
            }) => match self.write(index, sub, value, size) {
                Ok(()) => SdoResponse::Downloaded { index, sub },
                Err(code) => SdoResponse::Abort { index, sub, code },
            },
            Ok(SdoRequest::Abort { .. }) => return,
            Err(SdoDecodeError::Unsupported { index, sub, .. }) => SdoResponse::Abort {
                index,
                sub,
                code: AbortCode::COMMAND_UNKNOWN,
            },
            Err(SdoDecodeError::BadLength(_)) => {
                self.ignored += 1;
                return;
            }
        };
        self.tx.push(resp.encode(self.cfg.node));
    }

    /// Size in bytes and writability of an object.
    fn object(index: u16, sub: u8) -> Result<(u8, bool), AbortCode> {
        use od::*;
        Ok(match (index, sub) {
            (0x1000, 0) => (4, false),
            (ERROR_REGISTER, 0) => (1, false),
            (COMMUNICATION_CYCLE_PERIOD, 0) => (4, true),
            (CONSUMER_HEARTBEAT_TIME, 0) => (1, false),
            (CONSUMER_HEARTBEAT_TIME, 1) => (4, true),
            (PRODUCER_HEARTBEAT_TIME, 0) => (2, true),
            (RPDO1_COMMUNICATION | TPDO1_COMMUNICATION, 0) => (1, false),
            (RPDO1_COMMUNICATION | TPDO1_COMMUNICATION, 1) => (4, true),
            (RPDO1_COMMUNICATION | TPDO1_COMMUNICATION, 2) => (1, true),
            (od::RPDO1_MAPPING | od::TPDO1_MAPPING, 0) => (1, true),
            (od::RPDO1_MAPPING | od::TPDO1_MAPPING, 1..=8) => (4, true),
            (ERROR_CODE, 0) => (2, false),
            (CONTROLWORD, 0) => (2, true),
            (STATUSWORD, 0) => (2, false),
            (FAULT_REACTION_OPTION_CODE, 0) => (2, true),
            (MODES_OF_OPERATION, 0) => (1, true),
            (MODES_OF_OPERATION_DISPLAY, 0) => (1, false),
            (POSITION_ACTUAL_VALUE, 0) => (4, false),
            (TARGET_POSITION, 0) => (4, true),
            (
                0x1000
                | ERROR_REGISTER
                | COMMUNICATION_CYCLE_PERIOD
                | CONSUMER_HEARTBEAT_TIME
                | PRODUCER_HEARTBEAT_TIME
                | RPDO1_COMMUNICATION
                | TPDO1_COMMUNICATION
                | od::RPDO1_MAPPING
                | od::TPDO1_MAPPING
                | ERROR_CODE
                | CONTROLWORD
                | STATUSWORD
                | FAULT_REACTION_OPTION_CODE
                | MODES_OF_OPERATION
                | MODES_OF_OPERATION_DISPLAY
                | POSITION_ACTUAL_VALUE
                | TARGET_POSITION,
                _,
            ) => return Err(AbortCode::NO_SUBINDEX),
            _ => return Err(AbortCode::NO_OBJECT),
        })
    }

    fn pdo_params(&mut self, index: u16) -> (&mut PdoParams, u16) {
        if matches!(index, od::RPDO1_COMMUNICATION | od::RPDO1_MAPPING) {
            (&mut self.rpdo, self.cfg.node.rpdo1())
        } else {
            (&mut self.tpdo, self.cfg.node.tpdo1())
        }
    }

    fn read(&mut self, index: u16, sub: u8) -> Result<(u32, u8), AbortCode> {
        let (size, _) = Self::object(index, sub)?;
        let value = match (index, sub) {
            (0x1000, _) => DEVICE_TYPE,
            (od::ERROR_REGISTER, _) => u32::from(self.error_register),
            (od::COMMUNICATION_CYCLE_PERIOD, _) => self.comm_cycle_us,
            (od::CONSUMER_HEARTBEAT_TIME, 0) => 1,
            (od::CONSUMER_HEARTBEAT_TIME, _) => self.consumer,
            (od::PRODUCER_HEARTBEAT_TIME, _) => u32::from(self.producer_ms),
            (od::RPDO1_COMMUNICATION | od::TPDO1_COMMUNICATION, s) => {
                let (p, cob) = self.pdo_params(index);
                match s {
                    0 => 2,
                    1 => u32::from(cob) | if p.valid { 0 } else { pdo::COB_INVALID },
                    _ => u32::from(p.transmission),
                }
            }
            (od::RPDO1_MAPPING | od::TPDO1_MAPPING, s) => {
                let (p, _) = self.pdo_params(index);
                if s == 0 {
                    u32::from(p.count)
                } else {
                    p.map[usize::from(s - 1)]
                }
            }
            (od::ERROR_CODE, _) => u32::from(self.error_code),
            (od::CONTROLWORD, _) => u32::from(self.controlword),
            (od::STATUSWORD, _) => u32::from(self.statusword()),
            (od::FAULT_REACTION_OPTION_CODE, _) => match self.reaction {
                FaultReaction::Disable => 0,
                FaultReaction::HoldPosition => 2,
            },
            (od::MODES_OF_OPERATION | od::MODES_OF_OPERATION_DISPLAY, _) => {
                u32::from(self.mode as u8)
            }
            (od::POSITION_ACTUAL_VALUE, _) => wrap(self.actual) as u32,
            _ => wrap(self.target) as u32, // TARGET_POSITION
        };
        Ok((value, size))
    }

    fn write(&mut self, index: u16, sub: u8, value: u32, size: u8) -> Result<(), AbortCode> {
        let (expected, writable) = Self::object(index, sub)?;
        if !writable {
            return Err(AbortCode::READ_ONLY);
        }
        if size != expected {
            return Err(AbortCode::LENGTH_MISMATCH);
        }
        match (index, sub) {
            (od::COMMUNICATION_CYCLE_PERIOD, _) => self.comm_cycle_us = value,
            (od::CONSUMER_HEARTBEAT_TIME, _) => {
                if value & 0xFF80_0000 != 0 {
                    return Err(AbortCode::INVALID_VALUE);
                }
                self.consumer = value;
                self.last_master_hb = None;
            }
            (od::PRODUCER_HEARTBEAT_TIME, _) => {
                self.producer_ms = value as u16;
                let period = ms_to_cycles(value, self.cfg.cycle_us);
                self.heartbeat.set_period(period);
            }
            (od::RPDO1_COMMUNICATION | od::TPDO1_COMMUNICATION, 1) => {
                let (p, cob) = self.pdo_params(index);
                // Bits 0-28: the COB-ID (this drive: the default one only); bit 29
                // (extended frame) must be clear; bit 30 (RTR) is ignored.
                if value & 0x3FFF_FFFF != u32::from(cob) {
                    return Err(AbortCode::INVALID_VALUE);
                }
                p.valid = value & pdo::COB_INVALID == 0;
            }
            (od::RPDO1_COMMUNICATION | od::TPDO1_COMMUNICATION, _) => {
                if value != u32::from(pdo::TRANSMISSION_SYNC) {
                    return Err(AbortCode::INVALID_VALUE);
                }
            }
            (od::RPDO1_MAPPING | od::TPDO1_MAPPING, s) => {
                let supported = if index == od::RPDO1_MAPPING {
                    pdo::RPDO1_MAPPING
                } else {
                    pdo::TPDO1_MAPPING
                };
                let (p, _) = self.pdo_params(index);
                if p.valid {
                    return Err(AbortCode::DEVICE_STATE); // CiA 301: invalidate the PDO first
                }
                if s == 0 {
                    match value {
                        0 => p.count = 0,
                        2 if p.map[..2] == supported => p.count = 2,
                        _ => return Err(AbortCode::CANNOT_MAP),
                    }
                } else {
                    if p.count != 0 {
                        return Err(AbortCode::DEVICE_STATE); // CiA 301: sub 0 = 0 first
                    }
                    p.map[usize::from(s - 1)] = value;
                }
            }
            (od::CONTROLWORD, _) => self.apply_controlword(value as u16),
            (od::FAULT_REACTION_OPTION_CODE, _) => {
                self.reaction = match value as u16 as i16 {
                    0 => FaultReaction::Disable,
                    1 | 2 => FaultReaction::HoldPosition,
                    _ => return Err(AbortCode::INVALID_VALUE),
                }
            }
            (od::MODES_OF_OPERATION, _) => match value as u8 as i8 {
                m @ (0 | od::MODE_CSP) => self.mode = m,
                _ => return Err(AbortCode::INVALID_VALUE),
            },
            _ => {
                // TARGET_POSITION: latched at the next SYNC like an RPDO's.
                self.pending = Some(Rpdo1 {
                    controlword: self.controlword,
                    target: value as i32,
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::drive::DriveConfig;
    use crate::frame::{CanFrame, NodeId};
    use crate::units::PositionScale;

    fn drive() -> DriveEmulator {
        let node = NodeId::new(1).unwrap();
        let scale = PositionScale::from_counts_per_rad(1000.0).unwrap();
        DriveEmulator::new(DriveConfig::new(node, scale, 1000))
    }

    fn sdo(d: &mut DriveEmulator, req: SdoRequest) -> SdoResponse {
        let node = NodeId::new(1).unwrap();
        d.on_frame(&req.encode(node), 0);
        let f = d.pop_tx().expect("an SDO response");
        assert_eq!(f.id, 0x581);
        SdoResponse::decode(f.payload()).unwrap()
    }

    #[test]
    fn sdo_server_aborts_with_the_right_codes() {
        let mut d = drive();
        d.poll(0);
        d.pop_tx();
        use SdoRequest::*;
        let cases = [
            (
                Upload {
                    index: 0x2345,
                    sub: 0,
                },
                Some(AbortCode::NO_OBJECT),
            ),
            (
                Upload {
                    index: 0x6041,
                    sub: 3,
                },
                Some(AbortCode::NO_SUBINDEX),
            ),
            (
                Download {
                    index: 0x6041,
                    sub: 0,
                    value: 0,
                    size: 2,
                },
                Some(AbortCode::READ_ONLY),
            ),
            (
                Download {
                    index: 0x6060,
                    sub: 0,
                    value: 8,
                    size: 4,
                },
                Some(AbortCode::LENGTH_MISMATCH),
            ),
            (
                Download {
                    index: 0x6060,
                    sub: 0,
                    value: 3,
                    size: 1,
                },
                Some(AbortCode::INVALID_VALUE),
            ),
            (
                Download {
                    index: 0x605E,
                    sub: 0,
                    value: 9,
                    size: 2,
                },
                Some(AbortCode::INVALID_VALUE),
            ),
            (
                Download {
                    index: 0x1600,
                    sub: 1,
                    value: 0x6040_0010,
                    size: 4,
                },
                Some(AbortCode::DEVICE_STATE),
            ),
            (
                Download {
                    index: 0x1400,
                    sub: 1,
                    value: 0x8000_0201,
                    size: 4,
                },
                None,
            ),
            (
                Download {
                    index: 0x1600,
                    sub: 0,
                    value: 0,
                    size: 1,
                },
                None,
            ),
            (
                Download {
                    index: 0x1600,
                    sub: 1,
                    value: 0x6041_0010,
                    size: 4,
                },
                None,
            ),
            (
                Download {
                    index: 0x1600,
                    sub: 0,
                    value: 2,
                    size: 1,
                },
                Some(AbortCode::CANNOT_MAP),
            ),
            (
                Download {
                    index: 0x1600,
                    sub: 1,
                    value: 0x6040_0010,
                    size: 4,
                },
                None,
            ),
            (
                Download {
                    index: 0x1600,
                    sub: 0,
                    value: 2,
                    size: 1,
                },
                None,
            ),
            (
                Download {
                    index: 0x1400,
                    sub: 1,
                    value: 0x0000_0202,
                    size: 4,
                },
                Some(AbortCode::INVALID_VALUE),
            ),
            (
                Download {
                    index: 0x1400,
                    sub: 1,
                    value: 0x0000_0201,
                    size: 4,
                },
                None,
            ),
            (
                Download {
                    index: 0x6060,
                    sub: 0,
                    value: 8,
                    size: 1,
                },
                None,
            ),
        ];
        for (req, abort) in cases {
            let resp = sdo(&mut d, req);
            match abort {
                Some(code) => assert!(
                    matches!(resp, SdoResponse::Abort { code: c, .. } if c == code),
                    "{req:?} → {resp:?}, wanted {code}"
                ),
                None => assert!(
                    matches!(resp, SdoResponse::Downloaded { .. }),
                    "{req:?} → {resp:?}"
                ),
            }
        }
        let resp = sdo(
            &mut d,
            Upload {
                index: 0x6061,
                sub: 0,
            },
        );
        assert_eq!(
            resp,
            SdoResponse::Uploaded {
                index: 0x6061,
                sub: 0,
                value: 8,
                size: Some(1)
            }
        );
        // Segmented download: refused by name, not ignored.
        let node = NodeId::new(1).unwrap();
        d.on_frame(
            &CanFrame::new(0x601, &[0x21, 0x00, 0x10, 0, 9, 0, 0, 0]).unwrap(),
            0,
        );
        let f = d.pop_tx().unwrap();
        assert_eq!(
            SdoResponse::decode(f.payload()).unwrap(),
            SdoResponse::Abort {
                index: 0x1000,
                sub: 0,
                code: AbortCode::COMMAND_UNKNOWN
            }
        );
        // A short SDO frame is counted, not answered.
        d.on_frame(&CanFrame::new(node.sdo_rx(), &[0x40, 0x41]).unwrap(), 0);
        assert_eq!((d.pop_tx(), d.ignored()), (None, 1));
    }
}
