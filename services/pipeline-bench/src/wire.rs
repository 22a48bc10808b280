//! The bench's own payloads: the real messages of the stack (`msgs::Sensor`,
//! `msgs::EstimateMsg`, `msgs::ServoCmd`) wrapped with the cycle number and the
//! CLOCK_MONOTONIC instant the sensor sample was published. The same bytes travel
//! over iceoryx2 (zero-copy) and as fixed-size frames over a Unix domain socket.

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
}
