//! CAN bus load: the worst case a configuration needs, refused above capacity, and
//! the load a cycle actually measured.
//!
//! # Frame length
//!
//! A classic CAN data frame with an 11-bit identifier and `n` data bytes is, on the
//! wire, SOF 1 + identifier 11 + RTR 1 + IDE 1 + r0 1 + DLC 4 + data 8n + CRC 15 +
//! CRC delimiter 1 + ACK slot 1 + ACK delimiter 1 + EOF 7 bits, followed by the
//! 3-bit interframe space: 47 + 8n bits without stuffing (the 3 bits of
//! intermission are counted in the 47). The transmitter inserts a stuff bit after
//! five equal bits in the 34 + 8n bits from SOF to the end of the CRC; in the
//! worst case (stuff bits themselves starting new runs) that is
//! ⌊(34 + 8n − 1) / 4⌋ bits, so
//!
//! ```text
//! bits(n) = 47 + 8n + ⌊(34 + 8n − 1) / 4⌋        (55 bits for n = 0, 115 for n = 6, 135 for n = 8)
//! ```
//!
//! ([`frame_bits_worst_case`]). [`frame_bits`] counts the stuff bits a given
//! frame really has (its CRC computed), which is what [`BusLoadMeter`] adds up.
//!
//! # Cycle budget in cyclic synchronous position mode
//!
//! Per control cycle: one SYNC (0 bytes), and per axis one RPDO1 (controlword 2 B +
//! target 4 B) and one TPDO1 (statusword 2 B + position actual 4 B), 6 bytes each;
//! plus one heartbeat (1 byte) from every drive and from the master every
//! heartbeat period, amortised over the cycles of that period:
//!
//! ```text
//! cycle_bits = bits(0) + axes · 2 · bits(6) + (axes + 1) · bits(1) / (heartbeat_period · rate)
//! ```
//!
//! At 1 Mbit/s and 100 ms heartbeats: 4 axes at 1 kHz need 97.8 % and fit, 5 need
//! 120.9 %; 8 axes at 500 Hz need 95.3 %, 9 need 106.9 %.

use crate::frame::CanFrame;
use thiserror::Error;

/// Heartbeat period (s) [`check`] assumes (100 ms).
pub const DEFAULT_HEARTBEAT_PERIOD_S: f64 = 0.1;

/// Worst-case length on the wire (bits) of a classic frame with an 11-bit
/// identifier and `n` data bytes (`n` above 8 counts as 8), interframe space
/// included; see the module documentation.
pub const fn frame_bits_worst_case(n: u32) -> u32 {
    let n = if n > 8 { 8 } else { n };
    47 + 8 * n + (34 + 8 * n - 1) / 4
}

/// Worst-case bits of one control cycle with `axes` drives in CSP at `rate_hz`,
/// heartbeats of every drive and the master every `heartbeat_period_s` amortised
/// (a period of 0 or less: no heartbeats).
pub fn cycle_bits(axes: u32, rate_hz: f64, heartbeat_period_s: f64) -> f64 {
    let pdo = f64::from(frame_bits_worst_case(6));
    let mut bits = f64::from(frame_bits_worst_case(0)) + f64::from(axes) * 2.0 * pdo;
    let cycles_per_heartbeat = heartbeat_period_s * rate_hz;
    if cycles_per_heartbeat > 0.0 {
        bits += f64::from(axes + 1) * f64::from(frame_bits_worst_case(1)) / cycles_per_heartbeat;
    }
    bits
}

/// The fraction of the bus's capacity (`bitrate` bit/s) that [`cycle_bits`] needs
/// at `rate_hz` cycles per second (1.0 = full).
pub fn load(axes: u32, rate_hz: f64, bitrate: u32, heartbeat_period_s: f64) -> f64 {
    cycle_bits(axes, rate_hz, heartbeat_period_s) * rate_hz / f64::from(bitrate)
}

/// A configuration the bus cannot carry; one line naming it.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum CapacityError {
    /// Worst-case load above 100 %.
    #[error(
        "{axes} axes in CSP at {rate_hz} Hz need {pct:.1} % of a {kbit} kbit/s CAN bus \
         (worst-case bit stuffing, {hb_ms} ms heartbeats); at most 100 % fits",
        pct = load * 100.0, kbit = bitrate / 1000, hb_ms = heartbeat_period_s * 1000.0
    )]
    Overloaded {
        /// Number of drives.
        axes: u32,
        /// Control rate (Hz).
        rate_hz: f64,
        /// Bit rate (bit/s).
        bitrate: u32,
        /// Heartbeat period (s).
        heartbeat_period_s: f64,
        /// Needed fraction of the capacity.
        load: f64,
    },
    /// A rate or bit rate that is not a positive finite number.
    #[error("CAN bus load: rate {rate_hz} Hz and bit rate {bitrate} bit/s must be positive")]
    Invalid {
        /// Control rate (Hz).
        rate_hz: f64,
        /// Bit rate (bit/s).
        bitrate: u32,
    },
}

/// Accepts `axes` drives at `rate_hz` on a `bitrate` bus with 100 ms heartbeats if
/// the worst-case load is at most 100 %, returning that load.
pub fn check(axes: u32, rate_hz: f64, bitrate: u32) -> Result<f64, CapacityError> {
    check_with(axes, rate_hz, bitrate, DEFAULT_HEARTBEAT_PERIOD_S)
}

/// [`check`] with a given heartbeat period (s).
pub fn check_with(
    axes: u32,
    rate_hz: f64,
    bitrate: u32,
    heartbeat_period_s: f64,
) -> Result<f64, CapacityError> {
    if !(rate_hz.is_finite() && rate_hz > 0.0) || bitrate == 0 {
        return Err(CapacityError::Invalid { rate_hz, bitrate });
    }
    let load = load(axes, rate_hz, bitrate, heartbeat_period_s);
    if load > 1.0 {
        return Err(CapacityError::Overloaded {
            axes,
            rate_hz,
            bitrate,
            heartbeat_period_s,
            load,
        });
    }
    Ok(load)
}

/// CRC-15/CAN (polynomial 0x4599, initial value 0) over the first `len` bits of
/// `bits` (most significant first in each `u64` word of a bit buffer).
fn crc15(bits: &BitBuf) -> u16 {
    let mut crc: u16 = 0;
    for i in 0..bits.len {
        let next = bits.get(i) ^ (crc >> 14 & 1 == 1);
        crc = (crc << 1) & 0x7FFF;
        if next {
            crc ^= 0x4599;
        }
    }
    crc
}

/// At most 34 + 64 + 15 bits: two words.
struct BitBuf {
    words: [u64; 2],
    len: usize,
}

impl BitBuf {
    fn new() -> Self {
        Self {
            words: [0; 2],
            len: 0,
        }
    }
    fn push(&mut self, value: u64, n: usize) {
        for k in (0..n).rev() {
            if value >> k & 1 == 1 {
                self.words[self.len / 64] |= 1 << (63 - self.len % 64);
            }
            self.len += 1;
        }
    }
    fn get(&self, i: usize) -> bool {
        self.words[i / 64] >> (63 - i % 64) & 1 == 1
    }
}

/// The length on the wire (bits) of this very frame, interframe space included:
/// its stuff bits counted from its identifier, data and CRC (computed), not the
/// worst case. The payload is `len` clamped to 8.
pub fn frame_bits(f: &CanFrame) -> u32 {
    let data = f.payload();
    let mut b = BitBuf::new();
    b.push(0, 1); // SOF (dominant)
    b.push(u64::from(f.id & 0x7FF), 11);
    b.push(0, 3); // RTR, IDE, r0: dominant for a standard data frame
    b.push(data.len() as u64, 4);
    for &byte in data {
        b.push(u64::from(byte), 8);
    }
    let crc = crc15(&b);
    b.push(u64::from(crc), 15);
    let mut stuff = 0;
    let mut run = 0;
    let mut last = None;
    for i in 0..b.len {
        let bit = b.get(i);
        if Some(bit) == last {
            run += 1;
        } else {
            run = 1;
            last = Some(bit);
        }
        if run == 5 {
            // The stuff bit has the opposite level and starts a new run.
            stuff += 1;
            last = Some(!bit);
            run = 1;
        }
    }
    b.len as u32 + stuff + 13
}

/// Adds up the bits of the frames a node sends and receives in one cycle, so a
/// driver can report the bus load it measured per cycle. No allocation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BusLoadMeter {
    frames: u32,
    bits: u64,
}

/// One cycle's measured traffic.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CycleLoad {
    /// Frames counted.
    pub frames: u32,
    /// Their bits on the wire (real stuffing, interframe space included).
    pub bits: u64,
}

impl CycleLoad {
    /// The fraction of a `bitrate` bus this traffic uses if it repeats at
    /// `rate_hz` cycles per second.
    pub fn fraction(&self, bitrate: u32, rate_hz: f64) -> f64 {
        self.bits as f64 * rate_hz / f64::from(bitrate.max(1))
    }
}

impl BusLoadMeter {
    /// An empty meter.
    pub fn new() -> Self {
        Self::default()
    }

    /// Counts one frame sent or received.
    pub fn record(&mut self, f: &CanFrame) {
        self.frames += 1;
        self.bits += u64::from(frame_bits(f));
    }

    /// What was counted since the last call, and starts a new cycle.
    pub fn take(&mut self) -> CycleLoad {
        let c = CycleLoad {
            frames: self.frames,
            bits: self.bits,
        };
        *self = Self::default();
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn worst_case_frame_lengths() {
        assert_eq!(frame_bits_worst_case(0), 55);
        assert_eq!(frame_bits_worst_case(1), 65);
        assert_eq!(frame_bits_worst_case(6), 115);
        assert_eq!(frame_bits_worst_case(8), 135);
        assert_eq!(frame_bits_worst_case(200), 135);
    }

    #[test]
    fn capacity_limits_at_1_mbit() {
        let l4 = check(4, 1000.0, 1_000_000).unwrap();
        let e5 = check(5, 1000.0, 1_000_000).unwrap_err();
        let l8 = check(8, 500.0, 1_000_000).unwrap();
        let e9 = check(9, 500.0, 1_000_000).unwrap_err();
        println!(
            "1 Mbit/s, 100 ms heartbeats: 4 axes @ 1 kHz = {:.2} % (accepted)",
            l4 * 100.0
        );
        println!("  {e5}");
        println!("1 Mbit/s: 8 axes @ 500 Hz = {:.2} % (accepted)", l8 * 100.0);
        println!("  {e9}");
        assert!((l4 - 0.97825).abs() < 1e-9, "{l4}");
        assert!((l8 - 0.953_35).abs() < 1e-9, "{l8}");
        assert!((cycle_bits(4, 1000.0, 0.1) - 978.25).abs() < 1e-9);
        assert_eq!(
            e5.to_string(),
            "5 axes in CSP at 1000 Hz need 120.9 % of a 1000 kbit/s CAN bus \
             (worst-case bit stuffing, 100 ms heartbeats); at most 100 % fits"
        );
        let CapacityError::Overloaded { load: l9, .. } = e9 else {
            panic!("{e9:?}")
        };
        assert!((l9 - 1.069).abs() < 1e-9, "{l9}");
        assert!(matches!(
            check(1, 0.0, 1_000_000),
            Err(CapacityError::Invalid { .. })
        ));
        assert!(matches!(
            check(1, f64::NAN, 1_000_000),
            Err(CapacityError::Invalid { .. })
        ));
        assert!(matches!(
            check(1, 1000.0, 0),
            Err(CapacityError::Invalid { .. })
        ));
        // 500 kbit/s at 1 kHz: 500 bits a cycle, one axis (287 bits) fits, two
        // (517) do not.
        assert!(check(1, 1000.0, 500_000).is_ok());
        assert!(check(2, 1000.0, 500_000).is_err());
    }

    #[test]
    fn crc15_check_value() {
        let mut b = BitBuf::new();
        for &c in b"123456789" {
            b.push(u64::from(c), 8);
        }
        assert_eq!(crc15(&b), 0x059E);
    }

    #[test]
    fn exact_bits_lie_between_unstuffed_and_worst_case() {
        let mut seed = 0x0123_4567_89AB_CDEF_u64;
        for _ in 0..2000 {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            let n = (seed % 9) as usize;
            let id = (seed >> 8) as u16 & 0x7FF;
            let data = (seed >> 20).to_le_bytes();
            let f = CanFrame::new(id, &data[..n]).unwrap();
            let bits = frame_bits(&f);
            assert!(bits >= 47 + 8 * n as u32, "{f:?}: {bits}");
            assert!(bits <= frame_bits_worst_case(n as u32), "{f:?}: {bits}");
        }
        // Long runs of equal bits stuff a lot: id 0 with zero data has a stuff bit
        // in every 4 bits after the first 5.
        let zeros = CanFrame::new(0, &[0; 8]).unwrap();
        assert!(frame_bits(&zeros) > 47 + 64 + 15, "{}", frame_bits(&zeros));
    }

    #[test]
    fn meter_adds_a_cycle() {
        let mut m = BusLoadMeter::new();
        let sync = CanFrame::new(0x080, &[]).unwrap();
        let pdo = CanFrame::new(0x201, &[0x0F, 0, 1, 2, 3, 4]).unwrap();
        m.record(&sync);
        m.record(&pdo);
        let c = m.take();
        assert_eq!(c.frames, 2);
        assert_eq!(c.bits, u64::from(frame_bits(&sync) + frame_bits(&pdo)));
        assert!(c.bits <= 55 + 115);
        assert_eq!(m.take(), CycleLoad::default());
        assert!(
            (CycleLoad {
                frames: 1,
                bits: 500
            }
            .fraction(1_000_000, 1000.0)
                - 0.5)
                .abs()
                < 1e-12
        );
    }
}
