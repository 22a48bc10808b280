//! The bench's own payloads: the real messages of the stack (`msgs::Sensor`,
//! `msgs::EstimateMsg`, `msgs::ServoCmd`) wrapped with the cycle number and the
//! CLOCK_MONOTONIC instant the sensor sample was published. The same bytes travel
//! over iceoryx2 (zero-copy) and as fixed-size frames over a Unix domain socket.
//!
//! The fan-out and large-sample cases send a block of `u64` words of any size instead
//! (see [`fill_block`]): a header (cycle number, publish instant) and a pattern the
//! receiver checks word by word, so that every byte is written by the sender and read
//! by the receiver over both transports.

use iceoryx2::prelude::ZeroCopySend;
use msgs::{EstimateMsg, Sensor, ServoCmd};
use std::io::{Read, Write};

/// sensor-acq → estimator: one sensor sample and the cycle's target forces.
#[derive(Clone, Copy, Debug, Default, ZeroCopySend)]
#[type_name("winch::bench::Sample.v1")]
#[repr(C)]
pub struct SampleMsg {
    /// Cycle number (warm-up cycles included).
    pub seq: u64,
    /// CLOCK_MONOTONIC at the sample's publish in sensor-acq [ns].
    pub t_pub_ns: u64,
    /// f_c for the cycle's end [N] (the controller's target).
    pub f_c: f64,
    /// f_c at the sample instant [N] (the estimator's input).
    pub f_c_at_sample: f64,
    /// The sample, as sensor-acq publishes it in the stack.
    pub sensor: Sensor,
}

/// estimator → controller: the estimate, with the sample it came from (a linear
/// pipeline: the controller needs the sample too and takes it from here).
#[derive(Clone, Copy, Debug, Default, ZeroCopySend)]
#[type_name("winch::bench::Estimate.v1")]
#[repr(C)]
pub struct EstimateStage {
    /// Cycle number.
    pub seq: u64,
    /// CLOCK_MONOTONIC at the sample's publish in sensor-acq [ns].
    pub t_pub_ns: u64,
    /// f_c for the cycle's end [N].
    pub f_c: f64,
    /// The sample the estimate was computed from.
    pub sensor: Sensor,
    /// The estimate, as the estimator publishes it in the stack.
    pub estimate: EstimateMsg,
}

/// controller → servo-driver: the shaft command.
#[derive(Clone, Copy, Debug, Default, ZeroCopySend)]
#[type_name("winch::bench::Command.v1")]
#[repr(C)]
pub struct CommandMsg {
    /// Cycle number.
    pub seq: u64,
    /// CLOCK_MONOTONIC at the sample's publish in sensor-acq [ns].
    pub t_pub_ns: u64,
    /// The command, as the controller publishes it in the stack.
    pub cmd: ServoCmd,
}

/// servo-driver → sensor-acq: "command of cycle `seq` received" (the ping-pong's
/// return path; not part of the measured latency).
#[derive(Clone, Copy, Debug, Default, ZeroCopySend)]
#[type_name("winch::bench::Ack.v1")]
#[repr(C)]
pub struct AckMsg {
    /// Cycle number.
    pub seq: u64,
    /// The measured latency of that cycle [ns].
    pub latency_ns: u64,
}

/// fan-sink → fan-source: "block `seq` received and checked by sink `sub`".
#[derive(Clone, Copy, Debug, Default, ZeroCopySend)]
#[type_name("winch::bench::FanAck.v1")]
#[repr(C)]
pub struct FanAck {
    /// Cycle number.
    pub seq: u64,
    /// Which sink.
    pub sub: u64,
    /// From the block's publish to its receipt, checked, in the sink [ns].
    pub latency_ns: u64,
}

/// Words of a block before its pattern: the cycle number and the publish instant.
pub const BLOCK_HEADER: usize = 2;

/// Word `j` (≥ [`BLOCK_HEADER`]) of the block of cycle `seq`.
#[inline(always)]
pub fn block_word(seq: u64, j: usize) -> u64 {
    seq.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ j as u64
}

/// Word `j` of the block of cycle `seq` as it is written: the cycle number, a 0 where
/// the sender stamps the publish instant last, then the pattern.
#[inline(always)]
pub fn initial_word(seq: u64, j: usize) -> u64 {
    match j {
        0 => seq,
        1 => 0,
        _ => block_word(seq, j),
    }
}

/// Writes the block of cycle `seq` (its publish instant is stamped last, by the
/// sender, in word 1).
pub fn fill_block(words: &mut [u64], seq: u64) {
    for (j, w) in words.iter_mut().enumerate() {
        *w = initial_word(seq, j);
    }
}

/// Reads every word of a block: its cycle number and publish instant if its pattern
/// is whole, else `None`.
pub fn check_block(words: &[u64]) -> Option<(u64, u64)> {
    if words.len() < BLOCK_HEADER {
        return None;
    }
    let seq = words[0];
    let bad = words
        .iter()
        .enumerate()
        .skip(BLOCK_HEADER)
        .fold(0u64, |acc, (j, &w)| acc | (w ^ block_word(seq, j)));
    (bad == 0).then_some((seq, words[1]))
}

/// Writes a block as its bytes.
pub fn write_words(w: &mut impl Write, words: &[u64]) -> std::io::Result<()> {
    // SAFETY: u64 has no padding and any alignment-1 view of it is valid
    let b = unsafe { std::slice::from_raw_parts(words.as_ptr().cast::<u8>(), words.len() * 8) };
    w.write_all(b)
}

/// Reads a block of `words.len()` words (blocking until all its bytes are here).
pub fn read_words(r: &mut impl Read, words: &mut [u64]) -> std::io::Result<()> {
    // SAFETY: any bytes make valid u64s, and the slice covers exactly `words`
    let b =
        unsafe { std::slice::from_raw_parts_mut(words.as_mut_ptr().cast::<u8>(), words.len() * 8) };
    r.read_exact(b)
}

/// A payload that may be sent as its raw bytes: `#[repr(C)]`, no implicit padding
/// (checked below), and every bit pattern valid (only integers and floats).
///
/// # Safety
/// Implement only for types with those three properties.
pub unsafe trait Frame: Copy + Default {}
// SAFETY: repr(C), u64/f64/u8 fields only, sizes asserted to be padding-free below
unsafe impl Frame for SampleMsg {}
// SAFETY: as above
unsafe impl Frame for EstimateStage {}
// SAFETY: as above
unsafe impl Frame for CommandMsg {}
// SAFETY: as above
unsafe impl Frame for AckMsg {}
// SAFETY: as above
unsafe impl Frame for FanAck {}

const _: () = {
    use std::mem::size_of;
    // the msgs payloads carry explicit padding: their sizes are their field sums
    assert!(size_of::<Sensor>() == 4 * 8 + 8);
    assert!(size_of::<EstimateMsg>() == 4 * 8 + 7 * 8 + 2 * 4 * 8 + 2 * 8 + 8);
    assert!(size_of::<ServoCmd>() == 5 * 8 + 8 + 8);
    assert!(size_of::<SampleMsg>() == 4 * 8 + size_of::<Sensor>());
    assert!(size_of::<EstimateStage>() == 3 * 8 + size_of::<Sensor>() + size_of::<EstimateMsg>());
    assert!(size_of::<CommandMsg>() == 2 * 8 + size_of::<ServoCmd>());
    assert!(size_of::<AckMsg>() == 2 * 8);
    assert!(size_of::<FanAck>() == 3 * 8);
};

fn bytes<T: Frame>(v: &T) -> &[u8] {
    // SAFETY: T is Frame: no padding, so every byte is initialised
    unsafe { std::slice::from_raw_parts((v as *const T).cast::<u8>(), std::mem::size_of::<T>()) }
}

/// Writes one frame (the payload's bytes).
pub fn write_frame<T: Frame>(w: &mut impl Write, v: &T) -> std::io::Result<()> {
    w.write_all(bytes(v))
}

/// Reads one frame (blocking until all its bytes are here).
pub fn read_frame<T: Frame>(r: &mut impl Read) -> std::io::Result<T> {
    let mut v = T::default();
    // SAFETY: T is Frame: any bytes make a valid T, and the slice covers exactly v
    let buf = unsafe {
        std::slice::from_raw_parts_mut((&mut v as *mut T).cast::<u8>(), std::mem::size_of::<T>())
    };
    r.read_exact(buf)?;
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_round_trips() {
        let m = CommandMsg {
            seq: 7,
            t_pub_ns: 123,
            cmd: ServoCmd {
                stamp: 7,
                theta_c: 1.5,
                held: 1,
                ..ServoCmd::default()
            },
        };
        let mut buf = Vec::new();
        write_frame(&mut buf, &m).unwrap();
        assert_eq!(buf.len(), std::mem::size_of::<CommandMsg>());
        let back: CommandMsg = read_frame(&mut buf.as_slice()).unwrap();
        assert_eq!(back.seq, 7);
        assert_eq!(back.cmd, m.cmd);
    }

    #[test]
    fn a_block_round_trips_and_a_changed_word_is_found() {
        let mut w = vec![0u64; 512];
        fill_block(&mut w, 41);
        w[1] = 1234;
        let mut buf = Vec::new();
        write_words(&mut buf, &w).unwrap();
        assert_eq!(buf.len(), 4096);
        let mut back = vec![0u64; 512];
        read_words(&mut buf.as_slice(), &mut back).unwrap();
        assert_eq!(check_block(&back), Some((41, 1234)));
        back[300] ^= 1 << 17;
        assert_eq!(check_block(&back), None);
        assert_eq!(check_block(&back[..1]), None);
        // the smallest block is its header
        let mut h = [0u64; 2];
        fill_block(&mut h, 3);
        assert_eq!(check_block(&h), Some((3, 0)));
    }
}
