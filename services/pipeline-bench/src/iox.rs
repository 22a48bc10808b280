//! The bench's iceoryx2 pieces around the stack's typed ports (`runtime::{Pub, Sub}`):
//! how a role wakes its readers after a send and blocks for its input, and ports for
//! blocks of words of any size (the fan-out and large-sample cases).
//!
//! The data always travels by iceoryx2 publish-subscribe. The wake-up is the
//! variant's:
//! - `stack`: the stack's own, a topic's bell (`runtime::bell`): `Pub::send` rings
//!   it, `runtime::Inputs::arm([sub.listener()])` + `Armed::wait` sleeps on it
//!   (`futex_waitv`).
//! - `iox-waitset`, `iox-listener`, `iox-poll`: an iceoryx2 event service the bench
//!   opens beside the data topic, with the settings the stack used before its bells
//!   (event id max 0, `runtime::ports`' port and node limits): the sender notifies
//!   after `Pub::send_quiet`, the reader waits on its listener with a WaitSet (the
//!   stack's old way), the listener's own blocking wait, or poll(2) on its socket.

use crate::Transport;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use runtime::bell::Bell;
use runtime::ports::{Payload, MAX_NODES, MAX_PORTS};
use runtime::{Armed, Inputs, Pub, Sub};
use std::fmt::Debug;
use std::time::{Duration, Instant};

/// How long a role blocks before it looks again without a wake-up: after a wait that
/// timed out the listener is drained anyway (see [`Wait::wait`]), and what the role
/// then finds is counted as a stall (a lost wake-up).
pub const SLICE: Duration = Duration::from_millis(100);

/// The largest event id of the bench's event services: only the default id 0 is
/// sent (the stack's setting: a listener's wake-up scans every id).
const EVENT_ID_MAX: usize = 0;

/// How a role blocks until its single input has news.
pub struct Wait<'a> {
    how: How<'a>,
    listener: Option<&'a Listener<ipc::Service>>,
}

/// What a role waits on: its input's bell (the stack) or its listener on the event
/// service beside the input's topic (the event-service variants).
#[derive(Clone, Copy)]
pub enum Source<'a> {
    /// The topic's bell.
    Bell(&'a Bell),
    /// The event service's listener.
    Listener(&'a Listener<ipc::Service>),
}

enum How<'a> {
    /// The stack: `runtime::Inputs` armed with the input's bell; `Armed::wait` sleeps
    /// in `futex_waitv` while the bell has not rung since it last looked.
    Stack(Armed<'a>),
    /// The stack's old way: a WaitSet (epoll) with the input's listener attached; the
    /// listener is drained when the WaitSet says it fired.
    Set(&'a WaitSet<ipc::Service>),
    /// The listener's own blocking wait (`Listener::timed_wait`): a blocking receive
    /// on its socket, then the drain; no WaitSet, no epoll.
    Blocking,
    /// A leaner blocking listener: poll(2) on the listener's socket, then the
    /// listener's non-blocking drain (`Listener::try_wait`): what the WaitSet does for
    /// one listener, without its machinery, and without the blocking wait's switches
    /// of the socket between blocking and non-blocking (four fcntl and a setsockopt
    /// per wait).
    Poll,
}

impl Wait<'_> {
    /// Blocks until the input was woken or `timeout` passed, consumes the wake-up(s),
    /// and says whether it timed out. Receive from the subscriber after it.
    ///
    /// After a timeout a listener is drained too. In the fan-out runs (three sinks
    /// acking to one listener) iceoryx2 0.10's event was now and then left "notified"
    /// with no datagram in the listener's socket: every later notify then skips its
    /// datagram (it sees the listener notified already), and a wait that drains only
    /// the listeners epoll reported (the WaitSet's) returned by its timeout only,
    /// cycle after cycle. A drain resets the state. (The stack's bell has no such
    /// state: a wait compares sequence numbers.)
    pub fn wait(&self, timeout: Duration) -> Result<bool, String> {
        let timed_out = match &self.how {
            How::Stack(armed) => return Ok(!armed.wait(timeout)?),
            How::Set(waitset) => {
                // one attachment: any event is the listener's
                let mut fired = false;
                let listener = self.listener;
                waitset
                    .wait_and_process_once_with_timeout(
                        |_| {
                            fired = true;
                            if let Some(l) = listener {
                                let _ = l.try_wait(|_| {});
                            }
                            CallbackProgression::Continue
                        },
                        timeout,
                    )
                    .map_err(|e| format!("WaitSet wait failed: {e:?}"))?;
                !fired
            }
            How::Blocking => {
                // its count of drained notifications may be 0 on a real wake-up (an
                // earlier drain took the event's bit): the clock says
                let t0 = Instant::now();
                if let Some(l) = self.listener {
                    l.timed_wait(|_| {}, timeout)
                        .map_err(|e| format!("listener wait failed: {e:?}"))?;
                }
                t0.elapsed() >= timeout
            }
            How::Poll => {
                let Some(l) = self.listener else {
                    return Ok(false);
                };
                // SAFETY: only read, to poll; the listener keeps the descriptor open
                let fd = unsafe { l.file_descriptor().native_handle() };
                let mut pfd = libc::pollfd {
                    fd,
                    events: libc::POLLIN,
                    revents: 0,
                };
                let ms = timeout.as_millis().min(i32::MAX as u128) as libc::c_int;
                // SAFETY: one valid pollfd; the listener (and its socket) outlives the call
                let r = unsafe { libc::poll(&mut pfd, 1, ms) };
                if r < 0 {
                    let e = std::io::Error::last_os_error();
                    if e.kind() != std::io::ErrorKind::Interrupted {
                        return Err(format!("poll on the listener failed: {e}"));
                    }
                }
                self.drain()?;
                r == 0
            }
        };
        if timed_out {
            self.drain()?;
        }
        Ok(timed_out)
    }

    fn drain(&self) -> Result<(), String> {
        match self.listener {
            Some(l) => l
                .try_wait(|_| {})
                .map(|_| ())
                .map_err(|e| format!("listener drain failed: {e:?}")),
            None => Ok(()),
        }
    }
}

/// Runs `body` with the wait of transport `t` (an iceoryx2 one) on `source` (a bell
/// for `stack`, a listener for the others).
pub fn with_wait<R>(
    t: Transport,
    source: Source<'_>,
    body: impl FnOnce(&Wait<'_>) -> Result<R, String>,
) -> Result<R, String> {
    let plain = |how, l| Wait {
        how,
        listener: Some(l),
    };
    match (t, source) {
        (Transport::Stack, Source::Bell(bell)) => {
            // exactly as the services wait: Inputs::arm([sub.listener()])
            let inputs = Inputs::new()?;
            let armed = inputs.arm([Ok(bell)])?;
            body(&Wait {
                how: How::Stack(armed),
                listener: None,
            })
        }
        (Transport::IoxWaitSet, Source::Listener(l)) => {
            let waitset = WaitSetBuilder::new()
                .signal_handling_mode(SignalHandlingMode::Disabled)
                .create::<ipc::Service>()
                .map_err(|e| format!("cannot create a wait set: {e:?}"))?;
            // attached while the guard lives: through the body
            let _guard = waitset
                .attach_notification(l)
                .map_err(|e| format!("cannot wait on a listener: {e:?}"))?;
            body(&plain(How::Set(&waitset), l))
        }
        (Transport::IoxListener, Source::Listener(l)) => body(&plain(How::Blocking, l)),
        (Transport::IoxPoll, Source::Listener(l)) => body(&plain(How::Poll, l)),
        (t, _) => Err(format!("no wait of {} on this source", t.arg())),
    }
}

fn retry<T, E: Debug>(what: &str, mut f: impl FnMut() -> Result<T, E>) -> Result<T, String> {
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        match f() {
            Ok(v) => return Ok(v),
            Err(_) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(5)),
            Err(e) => return Err(format!("{what}: {e:?}")),
        }
    }
}

fn service_name(topic: &str) -> Result<ServiceName, String> {
    ServiceName::new(topic).map_err(|e| format!("bad service name `{topic}`: {e:?}"))
}

type EventService = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;

/// The event service beside topic `topic` (of the same name), with the stack's old
/// settings: only event id 0, `notifiers` and `listeners` ports, `MAX_NODES` nodes.
fn event_service(
    node: &Node<ipc::Service>,
    topic: &str,
    notifiers: usize,
    listeners: usize,
) -> Result<EventService, String> {
    let name = service_name(topic)?;
    retry(&format!("cannot open event service `{topic}`"), || {
        node.service_builder(&name)
            .event()
            .event_id_max_value(EVENT_ID_MAX)
            .max_notifiers(notifiers)
            .max_listeners(listeners)
            .max_nodes(MAX_NODES)
            .open_or_create()
    })
}

fn notifier(ev: &EventService, topic: &str) -> Result<Notifier<ipc::Service>, String> {
    let n = ev
        .notifier_builder()
        .create()
        .map_err(|e| format!("cannot notify on `{topic}`: {e:?}"))?;
    // connect to the listeners there are now, not in the first cycle's notify
    let _ = n.update_connections();
    Ok(n)
}

fn listener(ev: &EventService, topic: &str) -> Result<Listener<ipc::Service>, String> {
    ev.listener_builder()
        .create()
        .map_err(|e| format!("cannot listen on `{topic}`: {e:?}"))
}

fn notify(n: &Notifier<ipc::Service>) -> Result<(), String> {
    n.notify()
        .map(|_| ())
        .map_err(|e| format!("cannot notify: {e:?}"))
}

/// A typed output of an iceoryx2 role: the stack's publisher, and for the
/// event-service variants a notifier on the event service beside its topic.
pub struct Output<T: Payload> {
    port: Pub<T>,
    notifier: Option<Notifier<ipc::Service>>,
}

impl<T: Payload> Output<T> {
    /// Opens (or creates) the topic (and, but for `stack`, its event service).
    pub fn new(node: &Node<ipc::Service>, topic: &str, t: Transport) -> Result<Self, String> {
        let port = Pub::new(node, topic)?;
        let notifier = match t.has_event_service() {
            true => Some(notifier(
                &event_service(node, topic, MAX_PORTS, MAX_PORTS)?,
                topic,
            )?),
            false => None,
        };
        Ok(Output { port, notifier })
    }

    /// Sends one sample and wakes its readers: `Pub::send` (the sample, then the
    /// bell), or `Pub::send_quiet` and the event's notify.
    pub fn send(&self, v: &T) -> Result<(), String> {
        match &self.notifier {
            None => self.port.send(v),
            Some(n) => {
                self.port.send_quiet(v)?;
                notify(n)
            }
        }
    }
}

/// A typed input of an iceoryx2 role: the stack's subscriber, and for the
/// event-service variants a listener on the event service beside its topic.
pub struct Input<T: Payload> {
    port: Sub<T>,
    listener: Option<Listener<ipc::Service>>,
}

impl<T: Payload> Input<T> {
    /// Opens (or creates) the topic (and, but for `stack`, its event service).
    pub fn new(node: &Node<ipc::Service>, topic: &str, t: Transport) -> Result<Self, String> {
        let port = Sub::new(node, topic)?;
        let listener = match t.has_event_service() {
            true => Some(listener(
                &event_service(node, topic, MAX_PORTS, MAX_PORTS)?,
                topic,
            )?),
            false => None,
        };
        Ok(Input { port, listener })
    }

    /// What to wait on: the listener, or else the subscriber's bell
    /// (`Sub::listener`).
    pub fn source(&self) -> Result<Source<'_>, String> {
        match &self.listener {
            Some(l) => Ok(Source::Listener(l)),
            None => self.port.listener().map(Source::Bell),
        }
    }

    /// Takes the next sample, if any (`Sub::receive`).
    pub fn receive(&self) -> Result<Option<T>, String> {
        self.port.receive()
    }
}

/// Samples a block subscriber holds: one block is in flight (ping-pong), so a small
/// buffer; the stack's 512 would make a 64 KiB topic's segment tens of MiB.
const BLOCK_BUFFER: usize = 2;

type BlockService =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, [u64], ()>;

fn block_service(
    node: &Node<ipc::Service>,
    topic: &str,
    subs: usize,
) -> Result<BlockService, String> {
    let name = service_name(topic)?;
    retry(&format!("cannot open topic `{topic}`"), || {
        node.service_builder(&name)
            .publish_subscribe::<[u64]>()
            .subscriber_max_buffer_size(BLOCK_BUFFER)
            .history_size(0)
            .max_publishers(1)
            .max_subscribers(subs)
            .max_nodes(MAX_NODES)
            .enable_safe_overflow(true)
            .open_or_create()
    })
}

/// How a block publisher wakes its readers.
enum Ring {
    /// The topic's bell (the stack's wake-up).
    Bell(Bell),
    /// The event service's notifier (boxed: an iceoryx2 port is over a KiB).
    Notifier(Box<Notifier<ipc::Service>>),
}

/// A publisher of blocks of `words` words, and what wakes its readers.
pub struct BlockPub {
    publisher: Publisher<ipc::Service, [u64], ()>,
    ring: Ring,
    words: usize,
}

impl BlockPub {
    /// Opens (or creates) the topic, for `subs` subscribers, with the wake-up of
    /// transport `t`: the topic's bell for `stack`, else an event service beside it.
    pub fn new(
        node: &Node<ipc::Service>,
        topic: &str,
        words: usize,
        subs: usize,
        t: Transport,
    ) -> Result<Self, String> {
        let ps = block_service(node, topic, subs)?;
        let publisher = ps
            .publisher_builder()
            .initial_max_slice_len(words)
            .allocation_strategy(AllocationStrategy::Static)
            .max_loaned_samples(1)
            .create()
            .map_err(|e| format!("cannot publish on `{topic}`: {e:?}"))?;
        let _ = publisher.update_connections();
        let ring = match t.has_event_service() {
            true => Ring::Notifier(Box::new(notifier(
                &event_service(node, topic, 1, subs)?,
                topic,
            )?)),
            false => Ring::Bell(Bell::open(topic)?),
        };
        Ok(BlockPub {
            publisher,
            ring,
            words,
        })
    }

    /// Loans a block in shared memory, writes word `j` as `word(j)`, then `stamp`s it
    /// (the last thing before the send), sends it and wakes the readers.
    pub fn send(
        &self,
        word: impl FnMut(usize) -> u64,
        stamp: impl FnOnce(&mut [u64]),
    ) -> Result<(), String> {
        let sample = self
            .publisher
            .loan_slice_uninit(self.words)
            .map_err(|e| format!("cannot loan a block: {e:?}"))?;
        let mut sample = sample.write_from_fn(word);
        stamp(sample.payload_mut());
        sample
            .send()
            .map_err(|e| format!("cannot send a block: {e:?}"))?;
        match &self.ring {
            Ring::Bell(b) => b.ring(),
            Ring::Notifier(n) => notify(n)?,
        }
        Ok(())
    }
}

/// What a block subscriber waits on.
enum Awake {
    /// The topic's bell (the stack's wake-up).
    Bell(Bell),
    /// A listener on the event service beside the topic (boxed, as above).
    Listener(Box<Listener<ipc::Service>>),
}

/// A subscriber of blocks and what it waits on.
pub struct BlockSub {
    subscriber: Subscriber<ipc::Service, [u64], ()>,
    awake: Awake,
}

impl BlockSub {
    /// Opens (or creates) the topic, of `subs` subscribers, with the wake-up of
    /// transport `t` (as [`BlockPub::new`]).
    pub fn new(
        node: &Node<ipc::Service>,
        topic: &str,
        subs: usize,
        t: Transport,
    ) -> Result<Self, String> {
        let ps = block_service(node, topic, subs)?;
        let subscriber = ps
            .subscriber_builder()
            .create()
            .map_err(|e| format!("cannot subscribe to `{topic}`: {e:?}"))?;
        let _ = subscriber.update_connections();
        let awake = match t.has_event_service() {
            true => Awake::Listener(Box::new(listener(
                &event_service(node, topic, 1, subs)?,
                topic,
            )?)),
            false => Awake::Bell(Bell::open(topic)?),
        };
        Ok(BlockSub { subscriber, awake })
    }

    /// What to wait on.
    pub fn source(&self) -> Source<'_> {
        match &self.awake {
            Awake::Bell(b) => Source::Bell(b),
            Awake::Listener(l) => Source::Listener(l),
        }
    }

    /// The next block, read in place by `read`, if any.
    pub fn receive<R>(&self, read: impl FnOnce(&[u64]) -> R) -> Result<Option<R>, String> {
        match self.subscriber.receive() {
            Ok(Some(s)) => Ok(Some(read(s.payload()))),
            Ok(None) => Ok(None),
            Err(e) => Err(format!("cannot receive a block: {e:?}")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The stack's wait as the roles use it: a timeout says so, a ring (from "another
    /// process": a second bell on the topic) ends it at once and is consumed.
    #[test]
    fn a_stack_wait_times_out_wakes_on_a_ring_and_consumes_it() {
        // this test binary's own bell table (no other test here touches bells)
        let prefix = format!("pbench_unit_{}_", std::process::id());
        std::env::set_var(runtime::ENV_PREFIX, &prefix);
        let table = runtime::bell::table_path();
        assert!(table.to_string_lossy().contains(&prefix), "{table:?}");
        let mine = Bell::open("bench/unit").unwrap();
        let theirs = Bell::open("bench/unit").unwrap();
        let r = with_wait(Transport::Stack, Source::Bell(&mine), |wait| {
            // a freshly armed wait returns at once (a sample may have come before)
            assert!(!wait.wait(Duration::from_secs(5))?, "the first wait looks");
            assert!(wait.wait(Duration::from_millis(5))?, "no ring: a timeout");
            theirs.ring();
            let t0 = Instant::now();
            assert!(!wait.wait(Duration::from_secs(5))?, "rung");
            assert!(t0.elapsed() < Duration::from_secs(1));
            // the ring was consumed: the next wait sleeps again
            assert!(wait.wait(Duration::from_millis(5))?);
            Ok(())
        });
        // a listener is no stack source, a bell no event-service one
        let wrong = with_wait(Transport::IoxPoll, Source::Bell(&mine), |_| Ok(()));
        runtime::bell::remove_table().unwrap();
        r.unwrap();
        assert!(wrong.is_err());
        assert!(!table.exists());
    }
}
