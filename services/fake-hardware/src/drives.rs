//! The simulated CANopen drives: one [`DriveEmulator`] per winch whose drive is on a
//! CANopen bus, one bus port per bus, speaking the frames a real CiA 402 drive
//! speaks, so the servo driver runs its real protocol against the simulation.
//!
//! * Power-on (before cycle 0): every drive boots; then the bus is serviced, one
//!   emulator cycle per SYNC the master sends, until every drive is operation
//!   enabled and the master has fallen quiet (it has seen the enable), or a timeout.
//! * Cycle k: each drive's position actual value is the simulated shaft θs, then its
//!   cycle starts (heartbeat, watchdog, fault reaction); the frames of the cycle are
//!   handled as they come. The setpoint latched at the bus's SYNC is the winch's
//!   command of the cycle: a tracked target, or (holding or off) the command at the
//!   servo input kept; without a SYNC in the cycle the drive keeps its target too.
//!   A drive whose master falls silent faults by its own watchdog (EMCY 0x8250) and
//!   holds, as a real drive does.

use canopen::{
    CanFrame, Cob, DriveConfig, DriveEmulator, NmtState, NodeId, PositionScale, Setpoint, State,
};
use runtime::can::{open_bus, BusWaker, CanPort};
use runtime::{Deployment, DriveLink, Fatal, Service};
use std::collections::BTreeMap;

/// One emulated drive.
pub struct Drive {
    /// The winch it moves.
    pub winch: usize,
    emu: DriveEmulator,
    /// The setpoint latched at this cycle's SYNC, once it came.
    latched: Option<Setpoint>,
    node: NodeId,
    state: State,
    was_enabled: bool,
}

/// One bus and the drives on it.
pub struct CanBus {
    port: Box<dyn CanPort>,
    spec: String,
    drives: Vec<Drive>,
    /// Emulator cycles so far on this bus.
    cycle: u64,
    /// A frame came in the last `service`.
    heard: bool,
}

/// Where each winch's drive is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Link {
    /// fake-hardware's typed drive messages.
    Direct,
    /// Drive `drive` of bus `bus`.
    Can {
        /// Index into [`Drives::buses`].
        bus: usize,
        /// Index into that bus's drives.
        drive: usize,
    },
}

/// Every CANopen bus of the deployment.
pub struct Drives {
    /// The buses.
    pub buses: Vec<CanBus>,
    /// Per winch.
    pub links: Vec<Link>,
}

fn fail(e: impl std::fmt::Display) -> Fatal {
    Fatal(format!("fake-hardware: {e}"))
}

impl Drives {
    /// Opens every bus of the deployment and powers its drives on (not booted yet).
    pub fn open(svc: &Service, dep: &Deployment, winches: usize) -> Result<Drives, Fatal> {
        let mut buses: Vec<CanBus> = Vec::new();
        let mut names: BTreeMap<String, usize> = BTreeMap::new();
        let mut links = vec![Link::Direct; winches];
        let mut scale: Option<PositionScale> = None;
        let cycle_us = ((dep.td() * 1e6).round() as u32).max(1);
        for (i, link) in links.iter_mut().enumerate() {
            let DriveLink::CanOpen {
                bus,
                name,
                node: id,
                ..
            } = dep
                .drive_link(i)
                .map_err(|e| fail(format!("winch {i}: {e}")))?
            else {
                continue;
            };
            let scale = match scale {
                Some(s) => s,
                None => *scale.insert(
                    dep.position_scale()
                        .map_err(|e| fail(format!("winch {i}: {e}")))?,
                ),
            };
            let b = match names.get(&name) {
                Some(&b) => b,
                None => {
                    let port =
                        open_bus(&svc.node, &bus).map_err(|e| fail(format!("winch {i}: {e}")))?;
                    buses.push(CanBus {
                        port,
                        spec: bus.to_string(),
                        drives: Vec::new(),
                        cycle: 0,
                        heard: false,
                    });
                    names.insert(name.clone(), buses.len() - 1);
                    buses.len() - 1
                }
            };
            let id = NodeId::new(id).map_err(|e| fail(format!("winch {i}: {bus}: {e}")))?;
            let emu = DriveEmulator::new(DriveConfig::new(id, scale, cycle_us));
            let drives = &mut buses[b].drives;
            drives.push(Drive {
                winch: i,
                emu,
                latched: None,
                node: id,
                state: State::NotReadyToSwitchOn,
                was_enabled: false,
            });
            *link = Link::Can {
                bus: b,
                drive: drives.len() - 1,
            };
        }
        Ok(Drives { buses, links })
    }

    /// Whether any winch is on a CANopen bus.
    pub fn any(&self) -> bool {
        !self.buses.is_empty()
    }

    /// What wakes a WaitSet on bus traffic (memory buses).
    pub fn wakers(&self) -> Vec<BusWaker> {
        self.buses.iter().filter_map(|b| b.port.waker()).collect()
    }

    /// Whether every drive is operation enabled.
    pub fn all_enabled(&self) -> bool {
        self.drives()
            .all(|(_, d)| d.emu.state() == State::OperationEnabled)
    }

    fn drives(&self) -> impl Iterator<Item = (&CanBus, &Drive)> {
        self.buses
            .iter()
            .flat_map(|b| b.drives.iter().map(move |d| (b, d)))
    }

    /// One line on the drives that are not enabled (for a power-on timeout).
    pub fn not_enabled(&self) -> String {
        self.drives()
            .filter(|(_, d)| d.emu.state() != State::OperationEnabled)
            .map(|(b, d)| {
                format!(
                    "winch {}: drive node {} on {} is {:?} (NMT {:?})",
                    d.winch,
                    d.node,
                    b.spec,
                    d.emu.state(),
                    d.emu.nmt_state()
                )
            })
            .collect::<Vec<_>>()
            .join("; ")
    }

    /// Power-on: every drive boots (its first poll).
    pub fn boot(&mut self, shaft: impl Fn(usize) -> f64) -> Result<(), Fatal> {
        for b in &mut self.buses {
            for d in &mut b.drives {
                d.emu.set_actual(shaft(d.winch));
                // commissioning: the SYNC producer ticks while the other drives come
                // up; cyclic operation (and its RPDO watchdog) starts at cycle 0
                d.emu.arm_watchdog(false);
                d.emu.poll(0);
            }
            b.flush()?;
        }
        Ok(())
    }

    /// Power-on: handles what came on every bus, one emulator cycle per SYNC.
    /// Returns whether any frame came.
    pub fn power_on_service(&mut self, shaft: impl Fn(usize) -> f64) -> Result<bool, Fatal> {
        let mut heard = false;
        for b in &mut self.buses {
            b.service(Some(&shaft))?;
            heard |= b.heard;
        }
        Ok(heard)
    }

    /// Start of control cycle `k`: every drive's actual position is its winch's
    /// shaft, then its cycle begins.
    pub fn start_cycle(&mut self, k: u64, shaft: impl Fn(usize) -> f64) -> Result<(), Fatal> {
        for b in &mut self.buses {
            if k == 0 {
                b.cycle += 1; // the run's cycles follow the power-on's
            }
            let c = b.cycle + k;
            for d in &mut b.drives {
                d.emu.set_actual(shaft(d.winch));
                d.emu.poll(c);
                if k == 0 {
                    d.emu.arm_watchdog(true);
                }
                d.latched = None;
            }
            b.note_states();
            b.flush()?;
        }
        Ok(())
    }

    /// Handles what came on every bus during control cycle `k`.
    pub fn service(&mut self, k: u64) -> Result<(), Fatal> {
        for b in &mut self.buses {
            let c = b.cycle;
            b.service_at(c + k)?;
        }
        Ok(())
    }

    /// The setpoint latched at winch `i`'s bus's SYNC in this cycle, if it came
    /// (`None` for a winch on the direct bus).
    pub fn latched(&self, i: usize) -> Option<Setpoint> {
        match self.links.get(i)? {
            Link::Direct => None,
            Link::Can { bus, drive } => self.buses[*bus].drives[*drive].latched,
        }
    }

    /// Whether winch `i`'s drive is on a CANopen bus.
    pub fn is_can(&self, i: usize) -> bool {
        matches!(self.links.get(i), Some(Link::Can { .. }))
    }
}

impl CanBus {
    fn flush(&mut self) -> Result<(), Fatal> {
        for d in &mut self.drives {
            while let Some(f) = d.emu.pop_tx() {
                self.port
                    .send(&f)
                    .map_err(|e| fail(format!("{}: {e}", self.spec)))?;
            }
        }
        Ok(())
    }

    fn recv(&mut self) -> Result<Option<CanFrame>, Fatal> {
        self.port
            .recv()
            .map_err(|e| fail(format!("{}: {e}", self.spec)))
    }

    /// Power-on: each SYNC starts an emulator cycle.
    fn service(&mut self, shaft: Option<&dyn Fn(usize) -> f64>) -> Result<(), Fatal> {
        self.heard = false;
        while let Some(f) = self.recv()? {
            self.heard = true;
            if f.cob() == Cob::Sync {
                self.cycle += 1;
                for d in &mut self.drives {
                    if let Some(s) = shaft {
                        d.emu.set_actual(s(d.winch));
                    }
                    d.emu.poll(self.cycle);
                }
            }
            self.deliver(&f, self.cycle);
            self.flush()?;
        }
        self.note_states();
        Ok(())
    }

    /// The run: every frame at emulator cycle `c`.
    fn service_at(&mut self, c: u64) -> Result<(), Fatal> {
        self.heard = false;
        while let Some(f) = self.recv()? {
            self.heard = true;
            self.deliver(&f, c);
            self.flush()?;
        }
        self.note_states();
        Ok(())
    }

    fn deliver(&mut self, f: &CanFrame, c: u64) {
        let sync = f.cob() == Cob::Sync;
        for d in &mut self.drives {
            let sp = d.emu.on_frame(f, c);
            if sync && d.emu.nmt_state() == NmtState::Operational {
                d.latched = sp.or(Some(d.emu.setpoint()));
            }
        }
    }

    /// Warns once per transition into Fault and back into operation enabled.
    fn note_states(&mut self) {
        for d in &mut self.drives {
            let s = d.emu.state();
            if s == d.state {
                continue;
            }
            d.state = s;
            match s {
                State::FaultReactionActive => tracing::warn!(
                    "winch {}: drive node {} on {} faulted (EMCY {:#06X}{}): {}",
                    d.winch,
                    d.node,
                    self.spec,
                    d.emu.error_code(),
                    meaning(d.emu.error_code()),
                    match d.emu.setpoint() {
                        Setpoint::Off => "power stage off",
                        _ => "holding position",
                    }
                ),
                State::OperationEnabled => {
                    if d.was_enabled {
                        tracing::warn!(
                            "winch {}: drive node {} on {}: operation enabled again",
                            d.winch,
                            d.node,
                            self.spec
                        );
                    }
                    d.was_enabled = true;
                }
                _ => {}
            }
        }
    }
}

fn meaning(code: u16) -> &'static str {
    match code {
        canopen::emcy::RPDO_TIMEOUT => ", RPDO timeout",
        canopen::emcy::HEARTBEAT_ERROR => ", heartbeat error",
        canopen::emcy::COMMUNICATION => ", communication",
        canopen::emcy::FOLLOWING_ERROR => ", following error",
        _ => "",
    }
}

/// The command a latched setpoint gives the simulated servo: its target, or the
/// command at the servo input kept (`last`: holding, or the power stage off).
pub fn command_of(sp: Setpoint, last: f64) -> f64 {
    match sp {
        Setpoint::Track(theta) if theta.is_finite() => theta,
        _ => last,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_holding_or_disabled_drive_keeps_the_servo_input() {
        assert_eq!(command_of(Setpoint::Track(1.5), 0.25), 1.5);
        assert_eq!(command_of(Setpoint::Track(f64::NAN), 0.25), 0.25);
        assert_eq!(command_of(Setpoint::Hold(1.0), 0.25), 0.25);
        assert_eq!(command_of(Setpoint::Off, 0.25), 0.25);
    }
}
