//! The bus a master or a drive emulator talks on: one trait, an in-process
//! broadcast bus for tests, SocketCAN for real hardware, and the spec string that
//! selects one.

use crate::frame::{CanFrame, FrameError, MAX_ID};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::fmt;
use std::sync::{Arc, Mutex, MutexGuard};
use thiserror::Error;

/// A CAN bus port, non-blocking both ways.
pub trait Bus {
    /// Queues `f` for transmission to every other port.
    fn send(&mut self, f: &CanFrame) -> Result<(), BusError>;
    /// The next received frame, or `None` when nothing is waiting.
    fn recv(&mut self) -> Result<Option<CanFrame>, BusError>;
}

/// A bus failure; one line saying what and where.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum BusError {
    /// A spec string that names no bus.
    #[error("bad CAN bus {spec:?}: {why} (expected socketcan:IFACE or memory:NAME)")]
    BadSpec {
        /// The string as given.
        spec: String,
        /// What is wrong with it.
        why: &'static str,
    },
    /// The interface could not be opened.
    #[error("{spec}: cannot open CAN interface: {reason}")]
    Open {
        /// The bus, as a spec (`socketcan:can0`).
        spec: String,
        /// The operating system's reason, with a hint.
        reason: String,
    },
    /// Sending or receiving failed.
    #[error("{spec}: {op}: {reason}")]
    Io {
        /// The bus.
        spec: String,
        /// `send` or `recv`.
        op: &'static str,
        /// The operating system's reason.
        reason: String,
    },
    /// The frame is not a valid classic CAN frame.
    #[error("{spec}: cannot send: {err}")]
    Frame {
        /// The bus.
        spec: String,
        /// What is wrong with the frame.
        err: FrameError,
    },
}

/// Which bus to use, as a deployment names it: `socketcan:IFACE` or
/// `memory:NAME`. How a `memory:` name is connected across processes is the
/// caller's business (an in-process [`MemoryHub`], or a shared-memory transport
/// implementing [`Bus`]).
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum BusSpec {
    /// A Linux SocketCAN interface (`can0`, `vcan0`).
    SocketCan(String),
    /// A named memory bus.
    Memory(String),
}

impl BusSpec {
    /// Parses `socketcan:IFACE` (IFACE 1..=15 characters, no `/`, `:` or
    /// whitespace) or `memory:NAME` (NAME non-empty, no whitespace).
    pub fn parse(s: &str) -> Result<Self, BusError> {
        let bad = |why| BusError::BadSpec {
            spec: s.to_string(),
            why,
        };
        let (kind, name) = s.split_once(':').ok_or_else(|| bad("no ':'"))?;
        if name.is_empty() {
            return Err(bad("empty name after ':'"));
        }
        if name.chars().any(char::is_whitespace) {
            return Err(bad("whitespace in the name"));
        }
        match kind {
            "socketcan" => {
                if name.len() > 15 || name.contains(['/', ':']) {
                    return Err(bad("not a network interface name"));
                }
                Ok(BusSpec::SocketCan(name.to_string()))
            }
            "memory" => Ok(BusSpec::Memory(name.to_string())),
            _ => Err(bad("unknown bus kind")),
        }
    }
}

impl fmt::Display for BusSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BusSpec::SocketCan(i) => write!(f, "socketcan:{i}"),
            BusSpec::Memory(n) => write!(f, "memory:{n}"),
        }
    }
}

impl std::str::FromStr for BusSpec {
    type Err = BusError;
    fn from_str(s: &str) -> Result<Self, BusError> {
        Self::parse(s)
    }
}

impl TryFrom<String> for BusSpec {
    type Error = BusError;
    fn try_from(s: String) -> Result<Self, BusError> {
        Self::parse(&s)
    }
}

impl From<BusSpec> for String {
    fn from(s: BusSpec) -> String {
        s.to_string()
    }
}

// ---------------------------------------------------------------------------
// Memory bus

/// Frames a memory port buffers by default before it drops (and counts) new ones.
pub const DEFAULT_PORT_CAPACITY: usize = 1024;

#[derive(Debug)]
struct Port {
    queue: VecDeque<CanFrame>,
    dropped: u64,
}

#[derive(Debug)]
struct Hub {
    ports: Vec<Option<Port>>,
    capacity: usize,
}

fn lock(hub: &Mutex<Hub>) -> MutexGuard<'_, Hub> {
    // A panic elsewhere while holding the lock leaves queues of plain frames,
    // still consistent: keep going.
    hub.lock().unwrap_or_else(|e| e.into_inner())
}

/// An in-process broadcast bus: every port receives every frame the other ports
/// send, in send order (a frame is not echoed to its sender, as on CAN). A port's
/// queue is bounded; when it is full, new frames for it are dropped and counted
/// ([`MemoryBus::dropped`]), as a CAN controller's receive FIFO overruns.
#[derive(Clone, Debug)]
pub struct MemoryHub {
    hub: Arc<Mutex<Hub>>,
}

impl Default for MemoryHub {
    fn default() -> Self {
        Self::new()
    }
}

impl MemoryHub {
    /// A hub whose ports buffer [`DEFAULT_PORT_CAPACITY`] frames.
    pub fn new() -> Self {
        Self::with_capacity(DEFAULT_PORT_CAPACITY)
    }

    /// A hub whose ports buffer `capacity` frames (at least 1).
    pub fn with_capacity(capacity: usize) -> Self {
        Self {
            hub: Arc::new(Mutex::new(Hub {
                ports: Vec::new(),
                capacity: capacity.max(1),
            })),
        }
    }

    /// A new port; it receives frames sent from now on.
    pub fn port(&self) -> MemoryBus {
        let mut h = lock(&self.hub);
        let port = Port {
            queue: VecDeque::with_capacity(h.capacity),
            dropped: 0,
        };
        let index = match h.ports.iter().position(Option::is_none) {
            Some(i) => {
                h.ports[i] = Some(port);
                i
            }
            None => {
                h.ports.push(Some(port));
                h.ports.len() - 1
            }
        };
        MemoryBus {
            hub: Arc::clone(&self.hub),
            index,
        }
    }
}

/// One port of a [`MemoryHub`]. Dropping it detaches it from the hub.
#[derive(Debug)]
pub struct MemoryBus {
    hub: Arc<Mutex<Hub>>,
    index: usize,
}

impl MemoryBus {
    /// Two ports of a new hub.
    pub fn pair() -> (MemoryBus, MemoryBus) {
        let hub = MemoryHub::new();
        (hub.port(), hub.port())
    }

    /// Another port on this port's hub.
    pub fn port(&self) -> MemoryBus {
        MemoryHub {
            hub: Arc::clone(&self.hub),
        }
        .port()
    }

    /// Frames dropped because this port's queue was full.
    pub fn dropped(&self) -> u64 {
        lock(&self.hub).ports[self.index]
            .as_ref()
            .map_or(0, |p| p.dropped)
    }

    /// Frames waiting in this port's queue.
    pub fn pending(&self) -> usize {
        lock(&self.hub).ports[self.index]
            .as_ref()
            .map_or(0, |p| p.queue.len())
    }
}

impl Bus for MemoryBus {
    fn send(&mut self, f: &CanFrame) -> Result<(), BusError> {
        f.validate().map_err(|err| BusError::Frame {
            spec: "memory".into(),
            err,
        })?;
        let mut h = lock(&self.hub);
        let capacity = h.capacity;
        for (i, port) in h.ports.iter_mut().enumerate() {
            if let (true, Some(p)) = (i != self.index, port) {
                if p.queue.len() < capacity {
                    p.queue.push_back(*f);
                } else {
                    p.dropped += 1;
                }
            }
        }
        Ok(())
    }

    fn recv(&mut self) -> Result<Option<CanFrame>, BusError> {
        Ok(lock(&self.hub).ports[self.index]
            .as_mut()
            .and_then(|p| p.queue.pop_front()))
    }
}

impl Drop for MemoryBus {
    fn drop(&mut self) {
        lock(&self.hub).ports[self.index] = None;
    }
}

// ---------------------------------------------------------------------------
// SocketCAN

/// Linux `EAFNOSUPPORT`: the kernel has no `AF_CAN`.
const EAFNOSUPPORT: i32 = 97;
/// Linux `ENODEV`: no such network interface.
const ENODEV: i32 = 19;

/// The OS error text without the trailing ` (os error N)`.
fn os_reason(e: &std::io::Error) -> String {
    let s = e.to_string();
    match s.rfind(" (os error ") {
        Some(i) => s[..i].to_string(),
        None => s,
    }
}

/// A raw SocketCAN socket bound to one interface, non-blocking. Receives the
/// frames of every other socket and node on the interface (not its own), classic
/// data frames with 11-bit identifiers only: remote, error and extended frames are
/// skipped and counted ([`SocketCanBus::skipped`]).
pub struct SocketCanBus {
    socket: socketcan::CanSocket,
    spec: String,
    skipped: u64,
}

impl fmt::Debug for SocketCanBus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("SocketCanBus")
            .field("spec", &self.spec)
            .field("skipped", &self.skipped)
            .finish()
    }
}

impl SocketCanBus {
    /// Opens interface `iface` (`can0`).
    pub fn open(iface: &str) -> Result<Self, BusError> {
        use socketcan::{CanAddr, Socket};
        let spec = format!("socketcan:{iface}");
        let fail = |e: &std::io::Error| {
            let hint = match e.raw_os_error() {
                Some(EAFNOSUPPORT) => " (this kernel has no SocketCAN)",
                Some(ENODEV) => " (no network interface of that name; `ip link` lists them)",
                _ => "",
            };
            BusError::Open {
                spec: spec.clone(),
                reason: format!("{}{hint}", os_reason(e)),
            }
        };
        let addr = match CanAddr::from_iface(iface) {
            Ok(a) => a,
            Err(e) => {
                // No such interface: say so, unless the kernel has no CAN at all,
                // which is the more useful thing to know.
                return Err(match socketcan::CanSocket::open_addr(&CanAddr::new(0)) {
                    Err(probe) if probe.raw_os_error() == Some(EAFNOSUPPORT) => fail(&probe),
                    _ => fail(&e),
                });
            }
        };
        let socket = socketcan::CanSocket::open_addr(&addr).map_err(|e| fail(&e))?;
        socket.set_nonblocking(true).map_err(|e| fail(&e))?;
        Ok(Self {
            socket,
            spec,
            skipped: 0,
        })
    }

    /// Received frames skipped: remote, error, extended-id or malformed frames.
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    fn io(&self, op: &'static str, e: &std::io::Error) -> BusError {
        BusError::Io {
            spec: self.spec.clone(),
            op,
            reason: os_reason(e),
        }
    }
}

impl Bus for SocketCanBus {
    /// A full transmit queue (`EAGAIN`/`ENOBUFS`) is an error: the caller decides
    /// whether to drop the frame or retry next cycle.
    fn send(&mut self, f: &CanFrame) -> Result<(), BusError> {
        use socketcan::{EmbeddedFrame, Socket, StandardId};
        let frame_err = |err| BusError::Frame {
            spec: self.spec.clone(),
            err,
        };
        f.validate().map_err(frame_err)?;
        let id = StandardId::new(f.id).ok_or_else(|| frame_err(FrameError::IdOutOfRange(f.id)))?;
        let frame = socketcan::CanDataFrame::new(id, f.payload())
            .ok_or_else(|| frame_err(FrameError::TooLong(f.payload().len())))?;
        self.socket
            .write_frame(&frame)
            .map_err(|e| self.io("send", &e))
    }

    fn recv(&mut self) -> Result<Option<CanFrame>, BusError> {
        use socketcan::{EmbeddedFrame, Id, Socket};
        loop {
            match self.socket.read_frame() {
                Ok(socketcan::CanFrame::Data(d)) => {
                    let frame = match d.id() {
                        Id::Standard(id) if id.as_raw() <= MAX_ID => {
                            CanFrame::new(id.as_raw(), d.data()).ok()
                        }
                        _ => None,
                    };
                    match frame {
                        Some(f) => return Ok(Some(f)),
                        None => self.skipped += 1,
                    }
                }
                Ok(_) => self.skipped += 1,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => return Ok(None),
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(self.io("recv", &e)),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f(id: u16, b: u8) -> CanFrame {
        CanFrame::new(id, &[b]).unwrap()
    }

    #[test]
    fn memory_bus_broadcasts_to_the_other_ports_in_order() {
        let hub = MemoryHub::new();
        let (mut a, mut b, mut c) = (hub.port(), hub.port(), hub.port());
        a.send(&f(0x100, 1)).unwrap();
        b.send(&f(0x200, 2)).unwrap();
        a.send(&f(0x100, 3)).unwrap();
        let drain = |p: &mut MemoryBus| {
            let mut v = Vec::new();
            while let Some(x) = p.recv().unwrap() {
                v.push(x.data[0]);
            }
            v
        };
        assert_eq!(drain(&mut a), [2]);
        assert_eq!(drain(&mut b), [1, 3]);
        assert_eq!(drain(&mut c), [1, 2, 3]);
        assert_eq!(a.recv().unwrap(), None);
        // A dropped port is detached; a new one only sees later frames.
        drop(c);
        let mut d = a.port();
        b.send(&f(0x200, 4)).unwrap();
        assert_eq!(drain(&mut d), [4]);
        assert_eq!(drain(&mut a), [4]);
        // An invalid frame is refused, not broadcast.
        let bad = CanFrame {
            id: 0x800,
            len: 0,
            data: [0; 8],
        };
        assert!(matches!(a.send(&bad), Err(BusError::Frame { .. })));
        assert_eq!(b.pending(), 0);
    }

    #[test]
    fn memory_port_overrun_drops_and_counts() {
        let hub = MemoryHub::with_capacity(2);
        let (mut a, mut b) = (hub.port(), hub.port());
        for i in 0..5 {
            a.send(&f(0x100, i)).unwrap();
        }
        assert_eq!((b.pending(), b.dropped()), (2, 3));
        assert_eq!(b.recv().unwrap().unwrap().data[0], 0);
        let (mut p, mut q) = MemoryBus::pair();
        p.send(&f(1, 9)).unwrap();
        assert_eq!(q.recv().unwrap(), Some(f(1, 9)));
    }

    #[test]
    fn bus_specs() {
        assert_eq!(
            BusSpec::parse("socketcan:can0").unwrap(),
            BusSpec::SocketCan("can0".into())
        );
        assert_eq!(
            BusSpec::parse("memory:winch-bus").unwrap(),
            BusSpec::Memory("winch-bus".into())
        );
        assert_eq!(BusSpec::parse("memory:a").unwrap().to_string(), "memory:a");
        for bad in [
            "can0",
            "socketcan:",
            "tcp:can0",
            "socketcan:a/b",
            "memory:a b",
            "socketcan:0123456789abcdef",
        ] {
            let e = BusSpec::parse(bad).unwrap_err().to_string();
            assert!(e.contains(&format!("{bad:?}")), "{e}");
            assert!(!e.contains('\n'));
        }
        assert_eq!(
            BusSpec::parse("tcp:x").unwrap_err().to_string(),
            "bad CAN bus \"tcp:x\": unknown bus kind (expected socketcan:IFACE or memory:NAME)"
        );
        let s: BusSpec = serde_json::from_str("\"socketcan:vcan0\"").unwrap();
        assert_eq!(serde_json::to_string(&s).unwrap(), "\"socketcan:vcan0\"");
        assert!(serde_json::from_str::<BusSpec>("\"nope\"").is_err());
    }
}
