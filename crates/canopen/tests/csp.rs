//! A master ([`Axis`]) and drive emulators on one memory bus, cycle by cycle in
//! lockstep: bring-up, CSP, a killed and a restarted master, timeouts, bus load.

use canopen::bus_load::{self, frame_bits_worst_case};
use canopen::emcy;
use canopen::master::MasterHeartbeat;
use canopen::pdo::Rpdo1;
use canopen::sdo::{SdoRequest, SdoResponse};
use canopen::*;

const CYCLE_US: u32 = 1000; // 1 kHz
const BITRATE: u32 = 1_000_000;
const MASTER_NODE: u8 = 0x7F;

fn node(n: u8) -> NodeId {
    NodeId::new(n).unwrap()
}

/// 2^20 counts per motor revolution, gear 50: 8.3 M counts per radian, so the
/// 32-bit position wraps after 257 rad (41 turns).
fn scale() -> PositionScale {
    PositionScale::new(1 << 20, 50.0).unwrap()
}

/// `rad` rounded to a whole count, as the drive reports and holds positions.
fn q(rad: f64) -> f64 {
    scale().to_rad(scale().to_counts(rad).unwrap())
}

/// One simulated drive with an ideal position loop: the shaft is where the setpoint
/// says at the end of each cycle; with the power stage off a brake holds it.
struct Sim {
    drive: DriveEmulator,
    port: MemoryBus,
    shaft: f64,
    alive: bool,
}

impl Sim {
    fn cycle(&mut self, k: u64) {
        if !self.alive {
            while self.port.recv().unwrap().is_some() {}
            return;
        }
        self.drive.set_actual(self.shaft);
        self.drive.poll(k);
        while let Some(f) = self.port.recv().unwrap() {
            self.drive.on_frame(&f, k);
        }
        while let Some(f) = self.drive.pop_tx() {
            self.port.send(&f).unwrap();
        }
        match self.drive.setpoint() {
            Setpoint::Track(x) | Setpoint::Hold(x) => self.shaft = x,
            Setpoint::Off => {}
        }
    }
}

/// The servo driver's side: axes, SYNC, the master heartbeat, a load meter.
struct Driver {
    axes: Vec<Axis>,
    port: MemoryBus,
    alive: bool,
    send_sync: bool,
    heartbeat: HeartbeatProducer,
    send_heartbeat: bool,
    meter: BusLoadMeter,
    loads: Vec<CycleLoad>,
}

impl Driver {
    fn cycle(&mut self, k: u64, targets: &[f64]) {
        if !self.alive {
            while self.port.recv().unwrap().is_some() {}
            return;
        }
        while let Some(f) = self.port.recv().unwrap() {
            self.meter.record(&f);
            for a in &mut self.axes {
                a.on_frame(&f, k);
            }
        }
        for (a, &t) in self.axes.iter_mut().zip(targets) {
            if let Some(f) = a.poll(k, t) {
                self.port.send(&f).unwrap();
                self.meter.record(&f);
            }
        }
        if self.send_sync {
            let s = sync_frame(None);
            self.port.send(&s).unwrap();
            self.meter.record(&s);
        }
        if let Some(f) = self.heartbeat.poll(k, NmtState::Operational) {
            if self.send_heartbeat {
                self.port.send(&f).unwrap();
                self.meter.record(&f);
            }
        }
        self.loads.push(self.meter.take());
    }
}

/// A bus with a driver, `n` drives (nodes 1..=n) and a monitor port recording
/// every frame with its cycle.
struct Rig {
    k: u64,
    driver: Driver,
    sims: Vec<Sim>,
    monitor: MemoryBus,
    log: Vec<(u64, CanFrame)>,
}

fn axis_config(n: u8) -> AxisConfig {
    let mut c = AxisConfig::new(node(n), scale(), CYCLE_US);
    c.master_heartbeat = Some(MasterHeartbeat {
        node: node(MASTER_NODE),
        consumer_ms: 50,
    });
    c
}

impl Rig {
    fn new(n: u8, drive_cfg: impl Fn(DriveConfig) -> DriveConfig) -> Self {
        let hub = MemoryHub::new();
        let sims = (1..=n)
            .map(|i| Sim {
                drive: DriveEmulator::new(drive_cfg(DriveConfig::new(node(i), scale(), CYCLE_US))),
                port: hub.port(),
                shaft: q(0.25 * f64::from(i)),
                alive: true,
            })
            .collect();
        let mut axes: Vec<Axis> = (1..=n).map(|i| Axis::new(axis_config(i))).collect();
        for a in &mut axes {
            a.start(0);
        }
        Rig {
            k: 0,
            driver: Driver {
                axes,
                port: hub.port(),
                alive: true,
                send_sync: true,
                heartbeat: HeartbeatProducer::new(node(MASTER_NODE), 10),
                send_heartbeat: true,
                meter: BusLoadMeter::new(),
                loads: Vec::new(),
            },
            sims,
            monitor: hub.port(),
            log: Vec::new(),
        }
    }

    /// One cycle: the driver (receive, RPDOs, SYNC), then the drives.
    fn step(&mut self, targets: &[f64]) {
        self.driver.cycle(self.k, targets);
        for s in &mut self.sims {
            s.cycle(self.k);
        }
        while let Some(f) = self.monitor.recv().unwrap() {
            self.log.push((self.k, f));
        }
        self.k += 1;
    }

    /// Steps holding each shaft where it is until every axis is enabled; returns
    /// the cycles it took.
    fn enable_all(&mut self, max: u64) -> u64 {
        let start = self.k;
        while !self.driver.axes.iter().all(Axis::is_enabled) {
            assert!(
                self.k - start < max,
                "not enabled after {max} cycles: {:?}",
                self.phases()
            );
            let hold: Vec<f64> = self.sims.iter().map(|s| s.shaft).collect();
            self.step(&hold);
        }
        self.k - start
    }

    fn phases(&self) -> Vec<Phase> {
        self.driver.axes.iter().map(Axis::phase).collect()
    }

    /// Frames on the log since cycle `from` with identifier `id`.
    fn frames(&self, from: u64, id: u16) -> Vec<(u64, CanFrame)> {
        self.log
            .iter()
            .filter(|(k, f)| *k >= from && f.id == id)
            .copied()
            .collect()
    }

    fn rpdos(&self, from: u64, n: u8) -> Vec<(u64, Rpdo1)> {
        self.frames(from, node(n).rpdo1())
            .into_iter()
            .map(|(k, f)| (k, Rpdo1::decode(f.payload()).unwrap()))
            .collect()
    }

    fn emcys(&self, from: u64, n: u8) -> Vec<(u64, Emcy)> {
        self.frames(from, node(n).emcy())
            .into_iter()
            .map(|(k, f)| (k, Emcy::decode(f.payload()).unwrap()))
            .collect()
    }
}

/// Controlwords in order, consecutive repeats collapsed.
fn controlword_sequence(rpdos: &[(u64, Rpdo1)]) -> Vec<u16> {
    let mut v: Vec<u16> = rpdos.iter().map(|(_, r)| r.controlword).collect();
    v.dedup();
    v
}

#[test]
fn bring_up_from_power_on_to_operation_enabled_in_csp() {
    let mut rig = Rig::new(1, |c| c);
    let cycles = rig.enable_all(200);
    println!("bring-up from power on to OperationEnabled: {cycles} cycles at 1 kHz");
    let d = &rig.sims[0].drive;
    assert_eq!(d.state(), State::OperationEnabled);
    assert_eq!(d.nmt_state(), NmtState::Operational);
    assert_ne!(
        d.statusword() & cia402::SW_CSP_FOLLOWING,
        0,
        "mode 8 (CSP) is active"
    );
    // The master's side of the conversation, in order: NMT reset communication,
    // the SDO configuration (every download answered, mode 8 read back), NMT start.
    let master_sdo: Vec<SdoRequest> = rig
        .frames(0, node(1).sdo_rx())
        .iter()
        .map(|(_, f)| SdoRequest::decode(f.payload()).unwrap())
        .collect();
    assert_eq!(
        master_sdo[0],
        SdoRequest::Download {
            index: 0x6060,
            sub: 0,
            value: 8,
            size: 1
        }
    );
    assert_eq!(
        master_sdo[1],
        SdoRequest::Upload {
            index: 0x6061,
            sub: 0
        }
    );
    assert!(master_sdo.contains(&SdoRequest::Download {
        index: 0x1006,
        sub: 0,
        value: 1000,
        size: 4
    }));
    assert!(master_sdo.contains(&SdoRequest::Download {
        index: 0x1017,
        sub: 0,
        value: 100,
        size: 2
    }));
    assert!(master_sdo.contains(&SdoRequest::Download {
        index: 0x1016,
        sub: 1,
        value: 0x7F_0032,
        size: 4
    }));
    assert!(master_sdo.contains(&SdoRequest::Download {
        index: 0x1600,
        sub: 2,
        value: 0x607A_0020,
        size: 4
    }));
    assert!(master_sdo.contains(&SdoRequest::Download {
        index: 0x1A00,
        sub: 2,
        value: 0x6064_0020,
        size: 4
    }));
    let answers: Vec<SdoResponse> = rig
        .frames(0, node(1).sdo_tx())
        .iter()
        .map(|(_, f)| SdoResponse::decode(f.payload()).unwrap())
        .collect();
    assert_eq!(answers.len(), master_sdo.len());
    assert!(
        answers
            .iter()
            .all(|r| !matches!(r, SdoResponse::Abort { .. })),
        "{answers:?}"
    );
    let nmt: Vec<Vec<u8>> = rig
        .frames(0, 0x000)
        .iter()
        .map(|(_, f)| f.payload().to_vec())
        .collect();
    assert_eq!(nmt, [vec![0x82, 1], vec![0x01, 1]]);
    // Boot-up twice: at power on, and after the reset communication.
    let boot: Vec<u8> = rig
        .frames(0, 0x701)
        .iter()
        .map(|(_, f)| f.data[0])
        .take(2)
        .collect();
    assert_eq!(boot, [0, 0]);
    // The controlword walk, and every target during it is the actual position.
    let rpdos = rig.rpdos(0, 1);
    assert_eq!(controlword_sequence(&rpdos), [0x0006, 0x0007, 0x000F]);
    let actual = scale().to_counts(0.25).unwrap() as i32;
    assert!(rpdos.iter().all(|(_, r)| r.target == actual), "{rpdos:?}");
    assert_eq!(rig.sims[0].shaft, q(0.25), "the shaft did not move");
    // The drive now produces its heartbeat every 100 cycles, in Operational.
    for _ in 0..250 {
        rig.step(&[0.25]);
    }
    let hb = rig.frames(rig.k - 250, 0x701);
    assert!(hb.len() == 2 || hb.len() == 3, "{hb:?}");
    assert!(hb.iter().all(|(_, f)| f.payload() == [0x05]));
    assert!(hb.windows(2).all(|w| w[1].0 - w[0].0 == 100));
}

#[test]
fn targets_are_applied_only_on_sync_and_actual_comes_back_within_one_count() {
    let mut rig = Rig::new(1, |c| c);
    rig.enable_all(200);
    let counts_per_rad = scale().counts_per_rad();
    // With SYNC withheld, RPDOs with new targets change nothing at the drive.
    rig.driver.send_sync = false;
    let before = rig.sims[0].drive.setpoint();
    for _ in 0..5 {
        rig.step(&[0.3]);
    }
    assert_eq!(rig.sims[0].drive.setpoint(), before);
    assert_eq!(rig.sims[0].shaft, q(0.25));
    // The next SYNC latches the last RPDO's target.
    rig.driver.send_sync = true;
    rig.step(&[0.3]);
    let Setpoint::Track(t) = rig.sims[0].drive.setpoint() else {
        panic!()
    };
    assert!((t - 0.3).abs() <= 0.5 / counts_per_rad, "{t}");
    // A ramp over many turns, past the 32-bit wrap of the wire position (257 rad):
    // the drive tracks every target within half a count of the command, and the
    // master reads the actual position back within one count, one cycle later.
    let mut worst_track: f64 = 0.0;
    let mut worst_actual: f64 = 0.0;
    // The shaft was at 0.25 until the end of the SYNC cycle above, 0.3 since.
    let mut shaft_history = vec![q(0.25), rig.sims[0].shaft];
    for i in 0..3000 {
        let target = 0.3 + 0.2 * f64::from(i); // 600 rad: ~95 turns
        rig.step(&[target]);
        if let Setpoint::Track(t) = rig.sims[0].drive.setpoint() {
            worst_track = worst_track.max((t - target).abs());
        }
        // The TPDO read in cycle k was sent at the SYNC of cycle k - 1 and carries
        // the position set before that SYNC: the shaft at the end of cycle k - 2.
        let a = rig.driver.axes[0].actual_rad().unwrap();
        let reported = shaft_history[shaft_history.len() - 2];
        worst_actual = worst_actual.max((a - reported).abs());
        // A real shaft is not on the count grid: put it exactly on the command.
        rig.sims[0].shaft = target;
        shaft_history.push(target);
    }
    println!(
        "tracking error {:.3} counts, actual read-back error {:.3} counts",
        worst_track * counts_per_rad,
        worst_actual * counts_per_rad
    );
    assert!(rig.sims[0].shaft > 500.0);
    assert!(worst_track <= 0.5 / counts_per_rad + 1e-12);
    assert!(worst_actual <= 1.0 / counts_per_rad);
    assert!(rig.driver.axes[0].is_enabled());
    assert_eq!(rig.sims[0].drive.state(), State::OperationEnabled);
}

#[test]
fn killed_master_faults_the_drive_and_a_restarted_master_resumes_without_a_jump() {
    // A drive that faults on any latched step above 100 counts (12 µrad): a first
    // target other than the actual position would fault it.
    let mut rig = Rig::new(1, |mut c| {
        c.max_step_counts = Some(100);
        c
    });
    rig.enable_all(200);
    for i in 1..=100 {
        rig.step(&[0.25 + 1e-6 * f64::from(i)]);
    }
    let held = rig.sims[0].shaft;
    assert!((held - 0.2501).abs() < 1e-6);

    // The servo driver is killed: no RPDO, no SYNC, no heartbeat.
    rig.driver.alive = false;
    let killed = rig.k;
    for _ in 0..30 {
        rig.step(&[]);
    }
    let emcys = rig.emcys(killed, 1);
    assert_eq!(emcys.len(), 1, "{emcys:?}");
    let (at, e) = emcys[0];
    assert_eq!((e.code, e.register), (emcy::RPDO_TIMEOUT, 0x11));
    assert_eq!(
        at,
        killed + 10,
        "10 silent cycles tolerated, the 11th faults"
    );
    let d = &rig.sims[0].drive;
    assert_eq!(d.state(), State::Fault);
    assert_eq!(d.error_code(), 0x8250);
    assert_eq!(d.setpoint(), Setpoint::Hold(held));
    assert_eq!(rig.sims[0].shaft, held, "the shaft holds where it was");

    // A new servo driver: fresh axis state, same bus. Its caller asks for 5 rad
    // from the start (a stale or wrong command): nothing of it may reach the
    // drive before the axis is enabled and has sent the actual position once.
    rig.driver.alive = true;
    rig.driver.axes = vec![Axis::new(axis_config(1))];
    let restart = rig.k;
    rig.driver.axes[0].start(restart);
    while !rig.driver.axes[0].is_enabled() {
        assert!(rig.k - restart < 200, "{:?}", rig.phases());
        rig.step(&[5.0]);
    }
    println!(
        "restarted master: fault reset and enabled in {} cycles",
        rig.k - restart
    );
    // Reset edge (0 then 0x80), then the walk to OperationEnabled.
    let rpdos = rig.rpdos(restart, 1);
    assert_eq!(
        controlword_sequence(&rpdos),
        [0x0000, 0x0080, 0x0006, 0x0007, 0x000F]
    );
    let resets: Vec<u16> = rig.emcys(restart, 1).iter().map(|(_, e)| e.code).collect();
    assert_eq!(resets, [emcy::NO_ERROR], "the fault reset is announced");
    // Every target so far, the first one of the enabled phase (the last here)
    // included, is the actual position.
    let held_counts = scale().to_counts(held).unwrap();
    assert!(
        rpdos
            .iter()
            .all(|(_, r)| i64::from(r.target) == held_counts),
        "{rpdos:?}"
    );
    assert_eq!(rig.driver.axes[0].actual_counts(), Some(held_counts));
    assert_eq!(rig.driver.axes[0].last_target_rad(), Some(held));
    assert_eq!(rig.sims[0].shaft, held);
    // The caller seeds its command from the actual position and moves on.
    let from = rig.driver.axes[0].actual_rad().unwrap();
    for i in 1..=50 {
        rig.step(&[from + 1e-6 * f64::from(i)]);
    }
    assert_eq!(
        rig.sims[0].drive.state(),
        State::OperationEnabled,
        "no following error"
    );
    assert!((rig.sims[0].shaft - (held + 50e-6)).abs() < 1e-6);
}

#[test]
fn a_jump_on_enable_would_have_faulted_the_drive() {
    // The counter-test of the one above: the same drive, a target 1 mrad away from
    // the actual position latched while enabled → following error, EMCY 0x8611.
    let mut rig = Rig::new(1, |mut c| {
        c.max_step_counts = Some(100);
        c
    });
    rig.enable_all(200);
    rig.step(&[0.25]);
    let k = rig.k;
    rig.step(&[0.251]);
    let e: Vec<u16> = rig.emcys(k, 1).iter().map(|(_, e)| e.code).collect();
    assert_eq!(e, [emcy::FOLLOWING_ERROR]);
    assert_eq!(rig.sims[0].drive.setpoint(), Setpoint::Hold(q(0.25)));
    rig.step(&[0.251]);
    assert_eq!(rig.driver.axes[0].phase(), Phase::Disabled);
    assert!(rig.driver.axes[0].is_faulted());
    assert_eq!(
        rig.driver.axes[0].last_emcy().unwrap().code,
        emcy::FOLLOWING_ERROR
    );
}

#[test]
fn fault_reaction_disable_turns_the_power_stage_off() {
    let mut rig = Rig::new(1, |mut c| {
        c.fault_reaction = FaultReaction::Disable;
        c
    });
    rig.enable_all(200);
    rig.driver.alive = false;
    for _ in 0..11 {
        rig.step(&[]);
    }
    assert_eq!(rig.sims[0].drive.state(), State::FaultReactionActive);
    assert_eq!(rig.sims[0].drive.setpoint(), Setpoint::Off);
    rig.step(&[]);
    assert_eq!(rig.sims[0].drive.state(), State::Fault);
    assert_eq!(rig.sims[0].drive.setpoint(), Setpoint::Off);
}

#[test]
fn drive_faults_when_the_master_heartbeat_stops() {
    let mut rig = Rig::new(1, |c| c);
    rig.enable_all(200);
    // RPDOs and SYNC keep coming, the master's heartbeat (every 10 cycles,
    // consumer time 50 ms) stops.
    rig.driver.send_heartbeat = false;
    let k = rig.k;
    for _ in 0..80 {
        rig.step(&[0.25]);
    }
    let e = rig.emcys(k, 1);
    assert_eq!(e.len(), 1);
    assert_eq!(e[0].1.code, emcy::HEARTBEAT_ERROR);
    let last_hb = rig.frames(0, 0x77F).last().unwrap().0;
    assert_eq!(e[0].0, last_hb + 51, "faults at the first cycle past 50 ms");
    assert_eq!(rig.sims[0].drive.state(), State::Fault);
    assert_eq!(rig.driver.axes[0].phase(), Phase::Disabled);
    // The master keeps sending controlword 0 and the actual position; the caller
    // decides when to enable again, and the axis does (fault reset first).
    rig.driver.send_heartbeat = true;
    rig.driver.axes[0].enable(rig.k);
    rig.enable_all(50);
    assert_eq!(rig.sims[0].drive.state(), State::OperationEnabled);
}

#[test]
fn master_detects_a_missing_drive_heartbeat() {
    let mut rig = Rig::new(1, |c| c);
    rig.enable_all(200);
    rig.sims[0].alive = false; // the drive (or its cable) is gone
    let gone = rig.k;
    let mut ages = Vec::new();
    while rig.driver.axes[0].error().is_none() {
        assert!(rig.k - gone < 1000);
        rig.step(&[0.25]);
        ages.push(rig.driver.axes[0].heartbeat_age(rig.k - 1).unwrap());
    }
    let err = rig.driver.axes[0].error().unwrap();
    println!("{err}");
    let AxisError::HeartbeatTimeout {
        age_cycles,
        timeout_cycles,
        ..
    } = err
    else {
        panic!("{err:?}")
    };
    assert_eq!(timeout_cycles, 350);
    assert_eq!(age_cycles, 351);
    assert!(
        ages.windows(2).all(|w| w[1] == w[0] + 1),
        "the age grows by one a cycle"
    );
    assert_eq!(
        err.to_string(),
        "drive node 1: heartbeat missing for 351 cycles (timeout 350)"
    );
    assert!(!rig.driver.axes[0].is_enabled());
    assert_eq!(
        rig.driver.axes[0].poll(rig.k, 0.25),
        None,
        "a failed axis sends nothing"
    );
}

#[test]
fn sdo_abort_for_an_unknown_object() {
    // The emulator refuses an object it does not have, with CiA 301's code...
    let (mut client, mut server) = MemoryBus::pair();
    let mut d = DriveEmulator::new(DriveConfig::new(node(3), scale(), CYCLE_US));
    d.poll(0);
    client
        .send(
            &SdoRequest::Upload {
                index: 0x2100,
                sub: 0,
            }
            .encode(node(3)),
        )
        .unwrap();
    client
        .send(
            &SdoRequest::Download {
                index: 0x6041,
                sub: 1,
                value: 0,
                size: 2,
            }
            .encode(node(3)),
        )
        .unwrap();
    while let Some(f) = server.recv().unwrap() {
        d.on_frame(&f, 0);
    }
    while let Some(f) = d.pop_tx() {
        server.send(&f).unwrap();
    }
    let mut answers = Vec::new();
    while let Some(f) = client.recv().unwrap() {
        if f.id == node(3).sdo_tx() {
            answers.push(SdoResponse::decode(f.payload()).unwrap());
        }
    }
    assert_eq!(
        answers,
        [
            SdoResponse::Abort {
                index: 0x2100,
                sub: 0,
                code: AbortCode(0x0602_0000)
            },
            SdoResponse::Abort {
                index: 0x6041,
                sub: 1,
                code: AbortCode(0x0609_0011)
            },
        ]
    );
    // ...and a master whose drive aborts a configuration download fails the
    // bring-up naming the object and the code. Here a drive without 0x1006.
    let mut a = Axis::new(axis_config(3));
    a.start(0);
    let mut k = 0;
    let reset = a.poll(k, 0.0).unwrap();
    assert_eq!(reset.payload(), [0x82, 3]);
    a.on_frame(&CanFrame::new(0x703, &[0]).unwrap(), k);
    while a.error().is_none() {
        k += 1;
        assert!(k < 20);
        let Some(f) = a.poll(k, 0.0) else { continue };
        let reply = match SdoRequest::decode(f.payload()).unwrap() {
            SdoRequest::Download {
                index: 0x1006, sub, ..
            } => SdoResponse::Abort {
                index: 0x1006,
                sub,
                code: AbortCode::NO_OBJECT,
            },
            SdoRequest::Download { index, sub, .. } => SdoResponse::Downloaded { index, sub },
            SdoRequest::Upload { index, sub } => SdoResponse::Uploaded {
                index,
                sub,
                value: 8,
                size: Some(1),
            },
            other => panic!("{other:?}"),
        };
        a.on_frame(&reply.encode(node(3)), k);
    }
    let err = a.error().unwrap();
    assert_eq!(
        err,
        AxisError::SdoAbort {
            node: node(3),
            index: 0x1006,
            sub: 0,
            code: AbortCode::NO_OBJECT
        }
    );
    assert_eq!(
        err.to_string(),
        "drive node 3: SDO abort on 0x1006:00: 0x06020000 (object does not exist in the object dictionary)"
    );
    assert_eq!(a.poll(k + 1, 0.0), None);
}

#[test]
fn sdo_timeout_and_boot_timeout() {
    let mut a = Axis::new(axis_config(2));
    a.start(0);
    assert!(a.poll(0, 0.0).is_some());
    for k in 1..=1001 {
        assert_eq!(a.poll(k, 0.0), None);
    }
    assert!(matches!(
        a.error(),
        Some(AxisError::BootTimeout { ms: 1000, .. })
    ));
    a.start(2000);
    a.poll(2000, 0.0);
    a.on_frame(&CanFrame::new(0x702, &[0]).unwrap(), 2000);
    assert!(a.poll(2001, 0.0).is_some()); // the first SDO, never answered
    for k in 2002..=2101 {
        assert_eq!(a.poll(k, 0.0), None);
    }
    assert_eq!(
        a.error().unwrap().to_string(),
        "drive node 2: no SDO response for 0x6060:00 within 100 ms"
    );
}

#[test]
fn malformed_and_foreign_frames_are_ignored_and_counted() {
    let mut rig = Rig::new(2, |c| c);
    rig.enable_all(200);
    let junk = [
        CanFrame::new(0x181, &[0x27]).unwrap(),    // TPDO too short
        CanFrame::new(0x701, &[0x05, 0]).unwrap(), // heartbeat too long
        CanFrame::new(0x081, &[1, 2, 3]).unwrap(), // EMCY too short
        CanFrame::new(0x581, &[0x60]).unwrap(),    // SDO too short
        CanFrame::new(0x201, &[0x0F, 0, 0, 0]).unwrap(), // RPDO too short
        CanFrame::new(0x601, &[0x40, 0x00]).unwrap(), // SDO request too short
        CanFrame::new(0x000, &[0x99, 1]).unwrap(), // unknown NMT command
        CanFrame::new(0x385, &[1, 2, 3, 4, 5, 6, 7, 8]).unwrap(), // TPDO2 of someone else
        CanFrame::new(0x7E5, &[]).unwrap(),        // LSS
        CanFrame {
            id: 0xFFFF,
            len: 0xFF,
            data: [0xFF; 8],
        }, // nonsense from elsewhere
    ];
    let a = &mut rig.driver.axes[0];
    let d = &mut rig.sims[0].drive;
    for f in &junk {
        a.on_frame(f, rig.k);
        d.on_frame(f, rig.k);
    }
    assert_eq!(a.ignored(), 4);
    assert_eq!(d.ignored(), 3);
    assert!(a.is_enabled());
    assert_eq!(d.state(), State::OperationEnabled);
    // A NaN target repeats the last one instead of sending 0.
    rig.step(&[f64::NAN, 0.5]);
    assert_eq!(rig.driver.axes[0].rejected_targets(), 1);
    let r = rig.rpdos(rig.k - 1, 1);
    assert_eq!(i64::from(r[0].1.target), scale().to_counts(0.25).unwrap());
    // The other axis on the bus was not disturbed.
    assert!(rig.driver.axes[1].is_enabled());
    assert!((rig.sims[1].shaft - 0.5).abs() < 1e-6);
}

#[test]
fn four_axes_at_1_khz_share_one_bus_within_the_computed_load() {
    let mut rig = Rig::new(4, |c| c);
    let cycles = rig.enable_all(300);
    println!("4 axes enabled in {cycles} cycles");
    let targets: Vec<f64> = (1..=4).map(|i| 0.25 * f64::from(i)).collect();
    let steady = rig.driver.loads.len();
    for _ in 0..1000 {
        rig.step(&targets);
    }
    let loads = &rig.driver.loads[steady..];
    let frames: u32 = loads.iter().map(|l| l.frames).sum();
    let bits: u64 = loads.iter().map(|l| l.bits).sum();
    let worst = loads
        .iter()
        .map(|l| l.fraction(BITRATE, 1000.0))
        .fold(0.0, f64::max);
    let mean = bits as f64 / loads.len() as f64 * 1000.0 / f64::from(BITRATE);
    let bound = bus_load::check(4, 1000.0, BITRATE).unwrap();
    println!(
        "4 axes @ 1 kHz, 1 Mbit/s: measured mean {:.1} %, worst cycle {:.1} %, worst-case bound {:.1} %",
        mean * 100.0,
        worst * 100.0,
        bound * 100.0
    );
    // Per cycle: 4 RPDOs, SYNC, 4 TPDOs; heartbeats (4 drives every 100 cycles,
    // the master every 10) on top.
    assert_eq!(frames, 1000 * 9 + 4 * 10 + 100);
    assert!(loads.iter().all(|l| l.frames >= 9));
    assert!(mean < bound);
    // Every cycle without a heartbeat stays under the worst case of its frames.
    let plain = u64::from(frame_bits_worst_case(0) + 8 * frame_bits_worst_case(6));
    assert!(loads
        .iter()
        .filter(|l| l.frames == 9)
        .all(|l| l.bits <= plain));
    for (s, t) in rig.sims.iter().zip(&targets) {
        assert!((s.shaft - t).abs() < 1e-6);
    }
}
