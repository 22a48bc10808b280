//! Object dictionary indices this crate reads and writes (CiA 301 communication
//! profile, CiA 402 drive profile).

/// 0x1001 error register (`u8`).
pub const ERROR_REGISTER: u16 = 0x1001;
/// 0x1006 communication cycle period (µs) (`u32`).
pub const COMMUNICATION_CYCLE_PERIOD: u16 = 0x1006;
/// 0x1016 consumer heartbeat time: sub 1.. = `node << 16 | time_ms` (`u32`).
pub const CONSUMER_HEARTBEAT_TIME: u16 = 0x1016;
/// 0x1017 producer heartbeat time (ms) (`u16`).
pub const PRODUCER_HEARTBEAT_TIME: u16 = 0x1017;
/// 0x1400 RPDO1 communication parameter (sub 1 COB-ID, sub 2 transmission type).
pub const RPDO1_COMMUNICATION: u16 = 0x1400;
/// 0x1600 RPDO1 mapping parameter (sub 0 count, sub 1.. entries).
pub const RPDO1_MAPPING: u16 = 0x1600;
/// 0x1800 TPDO1 communication parameter.
pub const TPDO1_COMMUNICATION: u16 = 0x1800;
/// 0x1A00 TPDO1 mapping parameter.
pub const TPDO1_MAPPING: u16 = 0x1A00;

/// 0x603F error code (`u16`): the last fault's code.
pub const ERROR_CODE: u16 = 0x603F;
/// 0x6040 controlword (`u16`).
pub const CONTROLWORD: u16 = 0x6040;
/// 0x6041 statusword (`u16`).
pub const STATUSWORD: u16 = 0x6041;
/// 0x605A quick stop option code (`i16`).
pub const QUICK_STOP_OPTION_CODE: u16 = 0x605A;
/// 0x605E fault reaction option code (`i16`).
pub const FAULT_REACTION_OPTION_CODE: u16 = 0x605E;
/// 0x6060 modes of operation (`i8`).
pub const MODES_OF_OPERATION: u16 = 0x6060;
/// 0x6061 modes of operation display (`i8`).
pub const MODES_OF_OPERATION_DISPLAY: u16 = 0x6061;
/// 0x6064 position actual value (counts) (`i32`).
pub const POSITION_ACTUAL_VALUE: u16 = 0x6064;
/// 0x607A target position (counts) (`i32`).
pub const TARGET_POSITION: u16 = 0x607A;

/// Mode of operation 8: cyclic synchronous position (CSP).
pub const MODE_CSP: i8 = 8;
