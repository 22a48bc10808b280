//! The in-memory CAN bus between processes: CANopen frames on an iceoryx2 topic
//! (`bus/{name}`), behind the canopen crate's `Bus` trait, so that the servo driver
//! and fake-hardware's drive emulators speak the real protocol to each other.
//!
//! Every port publishes and subscribes on the topic; a frame carries its port's
//! `sender` id (`pid << 16 | n`, `n` counting the ports of the process), and a port
//! skips its own frames, as a CAN controller does not receive what it sent. Frames
//! arrive in send order per sender; between senders in the order they were sent.
//! [`open_bus`] picks this bus for `memory:NAME` and SocketCAN for `socketcan:IFACE`.

use crate::ports::{Pub, Sub};
use canopen::{Bus, BusError, BusSpec, CanFrame, SocketCanBus};
use iceoryx2::prelude::*;
use msgs::CanFrameMsg;
use std::rc::Rc;
use std::sync::atomic::{AtomicU64, Ordering};

/// Ports opened by this process so far (the low bits of a sender id).
static PORTS: AtomicU64 = AtomicU64::new(0);

/// A sender id unique among the processes of a machine: `pid << 16 | n`.
fn next_sender() -> u64 {
    let n = PORTS.fetch_add(1, Ordering::Relaxed) & 0xFFFF;
    u64::from(std::process::id()) << 16 | n
}

/// One port of a `memory:NAME` bus: the topic `bus/NAME`.
pub struct IoxBus {
    tx: Pub<CanFrameMsg>,
    rx: Rc<Sub<CanFrameMsg>>,
    sender: u64,
    spec: String,
    malformed: u64,
    pending: std::collections::VecDeque<(CanFrame, u64)>,
    /// The frames of one receive, sorted into send order (kept: no allocation per
    /// cycle).
    batch: Vec<CanFrameMsg>,
}

impl IoxBus {
    /// Opens a port on the memory bus `name` in this node's namespace.
    pub fn open(node: &Node<ipc::Service>, name: &str) -> Result<IoxBus, String> {
        let topic = msgs::topic::can_bus(name);
        let spec = format!("memory:{name}");
        let rx = Rc::new(Sub::new(node, &topic).map_err(|e| format!("{spec}: {e}"))?);
        let tx = Pub::new(node, &topic).map_err(|e| format!("{spec}: {e}"))?;
        Ok(IoxBus {
            tx,
            rx,
            sender: next_sender(),
            spec,
            malformed: 0,
            pending: std::collections::VecDeque::with_capacity(64),
            batch: Vec::with_capacity(64),
        })
    }

    /// This port's sender id.
    pub fn sender(&self) -> u64 {
        self.sender
    }

    /// Received messages that were no valid CAN frame (skipped).
    pub fn malformed(&self) -> u64 {
        self.malformed
    }
}

impl Bus for IoxBus {
    fn send(&mut self, f: &CanFrame) -> Result<(), BusError> {
        f.validate().map_err(|err| BusError::Frame {
            spec: self.spec.clone(),
            err,
        })?;
        let m = CanFrameMsg {
            sender: self.sender,
            sent_ns: crate::clock::now_ns(),
            id: f.id,
            len: f.len,
            _pad: [0; 5],
            data: f.data,
        };
        self.tx.send(&m).map_err(|reason| BusError::Io {
            spec: self.spec.clone(),
            op: "send",
            reason,
        })
    }

    fn recv(&mut self) -> Result<Option<CanFrame>, BusError> {
        Ok(self.recv_sent()?.map(|(f, _)| f))
    }
}

impl IoxBus {
    /// The next frame and when it was sent (CLOCK_MONOTONIC, ns), in the order the
    /// frames were sent.
    pub fn recv_sent(&mut self) -> Result<Option<(CanFrame, u64)>, BusError> {
        if self.pending.is_empty() {
            // everything sent so far, in the order it was sent (a bus's order)
            self.batch.clear();
            while let Some(m) = self.rx.receive().map_err(|reason| BusError::Io {
                spec: self.spec.clone(),
                op: "recv",
                reason,
            })? {
                if m.sender != self.sender {
                    self.batch.push(m);
                }
            }
            self.batch.sort_by_key(|m| m.sent_ns);
            for m in self.batch.drain(..) {
                match CanFrame::from_parts(m.id, m.len, m.data) {
                    Ok(f) => self.pending.push_back((f, m.sent_ns)),
                    Err(_) => self.malformed += 1,
                }
            }
        }
        Ok(self.pending.pop_front())
    }
}

/// What wakes a wait when frames arrive on a memory bus port: the port's
/// listener, held apart from the port so that a service can attach it to its
/// WaitSet and still use the port mutably.
pub struct BusWaker(Rc<Sub<CanFrameMsg>>);

impl BusWaker {
    /// The bell, to arm a wait with.
    pub fn listener(&self) -> Result<&crate::bell::Bell, String> {
        self.0.listener()
    }
}

/// A bus port a service can wait on: the memory bus wakes a wait through its
/// [`BusWaker`]; SocketCAN has none (poll it).
pub trait CanPort: Bus {
    /// The waker to arm a wait with, if the bus has one.
    fn waker(&self) -> Option<BusWaker>;
    /// The next frame and when it was sent, where the bus knows (CLOCK_MONOTONIC
    /// ns): a SYNC producer counts only frames sent after its last SYNC.
    fn recv_sent(&mut self) -> Result<Option<(CanFrame, Option<u64>)>, BusError> {
        Ok(self.recv()?.map(|f| (f, None)))
    }
}

impl CanPort for IoxBus {
    fn waker(&self) -> Option<BusWaker> {
        Some(BusWaker(Rc::clone(&self.rx)))
    }
    fn recv_sent(&mut self) -> Result<Option<(CanFrame, Option<u64>)>, BusError> {
        Ok(IoxBus::recv_sent(self)?.map(|(f, t)| (f, Some(t))))
    }
}

impl CanPort for SocketCanBus {
    fn waker(&self) -> Option<BusWaker> {
        None
    }
}

/// Opens the bus `spec` for a service: `memory:NAME` on this node's iceoryx2
/// namespace, `socketcan:IFACE` on the kernel's interface. The error is one line
/// naming the bus (`socketcan:can0: cannot open CAN interface: …`).
pub fn open_bus(node: &Node<ipc::Service>, spec: &BusSpec) -> Result<Box<dyn CanPort>, String> {
    match spec {
        BusSpec::Memory(name) => Ok(Box::new(IoxBus::open(node, name)?)),
        BusSpec::SocketCan(iface) => SocketCanBus::open(iface)
            .map(|b| Box::new(b) as Box<dyn CanPort>)
            .map_err(|e| e.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ports_see_each_others_frames_not_their_own() {
        let tag = format!("cantest_{}_", std::process::id());
        std::env::set_var(crate::ENV_PREFIX, &tag);
        let root = std::env::temp_dir().join(format!("winch-{tag}"));
        std::env::set_var(crate::ENV_ROOT, &root);
        let node = crate::create_node("can-test").unwrap();
        let cfg = crate::iceoryx_config().unwrap();
        let mut a = IoxBus::open(&node, "t").unwrap();
        let mut b = IoxBus::open(&node, "t").unwrap();
        assert_ne!(a.sender(), b.sender());
        let f = CanFrame::new(0x201, &[1, 2, 3, 4, 5, 6]).unwrap();
        a.send(&f).unwrap();
        a.send(&canopen::sync_frame(None)).unwrap();
        assert_eq!(a.recv().unwrap(), None);
        assert_eq!(b.recv().unwrap(), Some(f));
        assert_eq!(b.recv().unwrap(), Some(canopen::sync_frame(None)));
        assert_eq!(b.recv().unwrap(), None);
        let bad = CanFrame {
            id: 0x800,
            len: 0,
            data: [0; 8],
        };
        assert!(a.send(&bad).is_err());
        let e = open_bus(&node, &BusSpec::SocketCan("nosuchcan7".into()))
            .err()
            .unwrap();
        assert!(
            e.starts_with("socketcan:nosuchcan7: cannot open CAN interface"),
            "{e}"
        );
        assert_eq!(e.lines().count(), 1);
        drop((a, b, node));
        // and the node counter iceoryx2 keeps in /dev/shm under the test's prefix
        // SAFETY: this test's own namespace, its only node dropped
        unsafe { iceoryx2::testing::remove_global_mgmt_segment::<ipc::Service>(&cfg) }.unwrap();
        let _ = std::fs::remove_dir_all(root);
    }
}
