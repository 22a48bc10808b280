//! `cargo bench -p canopen --bench fuzz_frames`: fuzzing of CAN frame decoding (issue
//! 11): random frames as a bus delivers them (any 16-bit id, any length byte, any data;
//! biased towards the COB-IDs and SDO command bytes of the drive under test) through
//! every decoder (frame checks, COB-ID, SDO request and response, PDOs, EMCY, NMT,
//! heartbeat, CiA 402 words, bus-load bits), and into a master ([`Axis`]) and a drive
//! emulator brought up against each other while the frames are injected on their bus.
//! Counts inputs, panics and hangs; exits non-zero on either. `FUZZ_INPUTS`,
//! `FUZZ_SEED` override (see the harness).

#[path = "../../diagnose/benches/fuzz/mod.rs"]
mod fuzz;

use canopen::bus_load::frame_bits;
use canopen::cia402::{decode_controlword, decode_statusword};
use canopen::nmt::{decode_heartbeat, decode_nmt, NmtCommand, NmtState};
use canopen::pdo::{Rpdo1, Tpdo1};
use canopen::sdo::{SdoRequest, SdoResponse};
use canopen::units::{unwrap, wrap};
use canopen::*;
use fuzz::Rng;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// Sessions in which the master had the drive enabled at some point (the fuzzed
/// frames reached a running axis, not only a bring-up).
static ENABLED: AtomicU64 = AtomicU64::new(0);

/// One record of an input: a frame as a transport carries it (id, length byte, data)
/// and how many cycles pass before it (0..=3, or a long silence).
const RECORD: usize = 12;

const NODE: u8 = 3;

/// A random frame record, often one meant for or from the node under test.
fn record(rng: &mut Rng) -> [u8; RECORD] {
    let mut r = [0u8; RECORD];
    let bases = [0x000u16, 0x080, 0x180, 0x200, 0x580, 0x600, 0x700];
    let id: u16 = match rng.below(4) {
        0 => rng.next_u64() as u16,
        1 => (rng.next_u64() as u16) & 0x7FF,
        _ => {
            rng.pick(&bases)
                + if rng.one_in(4) {
                    rng.below(128) as u16
                } else {
                    NODE as u16
                }
        }
    };
    r[0..2].copy_from_slice(&id.to_le_bytes());
    r[2] = match rng.below(4) {
        0 => rng.next_u64() as u8,
        _ => rng.below(9) as u8,
    };
    for b in &mut r[3..11] {
        *b = rng.next_u64() as u8;
    }
    if rng.one_in(2) {
        // a plausible SDO command specifier, NMT command or heartbeat state
        r[3] = *rng.pick(&[
            0x23u8, 0x27, 0x2B, 0x2F, 0x40, 0x42, 0x43, 0x4F, 0x60, 0x80, 0x01, 0x02, 0x05, 0x7F,
            0x81, 0x82, 0x00, 0x04,
        ]);
    }
    r[11] = match rng.below(8) {
        0 => 255,
        1..=3 => 0,
        _ => rng.below(4) as u8,
    };
    r
}

/// A frame from a record, unchecked (as a transport might hand it over).
fn frame(r: &[u8]) -> CanFrame {
    let mut data = [0u8; 8];
    data.copy_from_slice(&r[3..11]);
    CanFrame {
        id: u16::from_le_bytes([r[0], r[1]]),
        len: r[2],
        data,
    }
}

/// Every decoder on one frame; results are checked for what they promise.
fn decode_all(f: &CanFrame) {
    let checked = CanFrame::from_parts(f.id, f.len, f.data);
    assert_eq!(checked.is_ok(), f.validate().is_ok());
    if let Err(e) = checked {
        assert!(!e.to_string().contains('\n'));
    }
    let p = f.payload();
    assert!(p.len() <= 8);
    let _ = f.cob();
    let _ = Cob::decode(f.id).id();
    if let Ok(r) = SdoRequest::decode(p) {
        // what decodes re-encodes to the same payload's meaning
        let again = SdoRequest::decode(r.encode(NodeId::new(NODE).unwrap()).payload());
        assert_eq!(again, Ok(r));
    }
    if let Ok(r) = SdoResponse::decode(p) {
        let again = SdoResponse::decode(r.encode(NodeId::new(NODE).unwrap()).payload());
        assert_eq!(again, Ok(r));
        let _ = r.object();
    }
    if let Some(r) = Rpdo1::decode(p) {
        assert_eq!(
            Rpdo1::decode(r.encode(NodeId::new(NODE).unwrap()).payload()),
            Some(r)
        );
    }
    let _ = Tpdo1::decode(p);
    if let Some(e) = emcy::Emcy::decode(p) {
        let _ = e.description();
    }
    let _ = decode_nmt(p);
    let _ = decode_heartbeat(p);
    let _ = NmtCommand::from_byte(f.data[0]);
    let _ = NmtState::from_byte(f.data[0]);
    let w = u16::from_le_bytes([f.data[0], f.data[1]]);
    let _ = decode_statusword(w);
    let _ = decode_controlword(u16::from_le_bytes([f.data[2], f.data[3]]), w);
    let raw = i32::from_le_bytes([f.data[4], f.data[5], f.data[6], f.data[7]]);
    let prev = i64::from_le_bytes(f.data);
    let _ = unwrap(Some(prev), raw);
    let _ = wrap(prev);
    if f.validate().is_ok() {
        assert!(frame_bits(f) <= 160, "a classic frame has at most 160 bits");
    }
}

fn scale() -> PositionScale {
    PositionScale::new(1 << 20, 50.0).unwrap()
}

/// A master and a drive emulator on one bus, the input's frames injected between
/// them, each delivered to both; a record's last byte is the cycles before it (255: a
/// silence of 400 cycles, past the heartbeat timeout).
fn bus_session(input: &[u8]) {
    let node = NodeId::new(NODE).unwrap();
    let mut axis = Axis::new(AxisConfig::new(node, scale(), 1000));
    let mut drive = DriveEmulator::new(DriveConfig::new(node, scale(), 1000));
    axis.start(0);
    let mut k = 0u64;
    let mut shaft = 0.25;
    let mut to_drive: Vec<CanFrame> = Vec::new();
    let mut enabled = false;
    let mut step = |k: u64, injected: Option<&CanFrame>, to_drive: &mut Vec<CanFrame>| {
        enabled |= axis.is_enabled();
        drive.set_actual(shaft);
        drive.poll(k);
        for f in to_drive.drain(..).chain(injected.copied()) {
            drive.on_frame(&f, k);
        }
        if let Some(f) = injected {
            axis.on_frame(f, k);
        }
        while let Some(f) = drive.pop_tx() {
            axis.on_frame(&f, k);
        }
        match drive.setpoint() {
            Setpoint::Track(x) | Setpoint::Hold(x) => shaft = x,
            Setpoint::Off => {}
        }
        let target = if k.is_multiple_of(97) {
            f64::NAN
        } else {
            0.25 + 1e-3 * (k as f64).sin()
        };
        if let Some(f) = axis.poll(k, target) {
            to_drive.push(f);
        }
        to_drive.push(canopen::sync_frame(None));
    };
    for r in input.chunks_exact(RECORD) {
        let gap = if r[11] == 255 { 400 } else { u64::from(r[11]) };
        for _ in 0..gap {
            step(k, None, &mut to_drive);
            k += 1;
        }
        decode_all(&frame(r));
        step(k, Some(&frame(r)), &mut to_drive);
        k += 1;
    }
    if enabled {
        ENABLED.fetch_add(1, Ordering::Relaxed);
    }
    let _ = (
        axis.phase(),
        axis.error(),
        axis.actual_rad(),
        axis.ignored(),
    );
    let _ = (drive.state(), drive.statusword(), drive.ignored());
}

fn main() {
    let bound = Duration::from_secs(1);
    let mut out = Vec::new();
    out.push(fuzz::run(
        "canopen-decode",
        fuzz::count(2_000_000),
        bound,
        |rng| record(rng).to_vec(),
        |input| {
            decode_all(&frame(input));
            Ok(())
        },
    ));
    out.push(fuzz::run(
        "canopen-bus",
        fuzz::count(50_000),
        bound,
        |rng| {
            let n = 1 + rng.below(64);
            (0..n).flat_map(|_| record(rng)).collect()
        },
        |input| {
            bus_session(input);
            Ok(())
        },
    ));
    println!(
        "  canopen-bus: the axis was enabled in {} of {} sessions",
        ENABLED.load(Ordering::Relaxed),
        out[1].inputs
    );
    fuzz::finish(&out);
}
