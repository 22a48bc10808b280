//! Typed ports: a publisher that rings its topic's bell after a send, and a
//! subscriber that can wait on it. Every topic is an iceoryx2 publish-subscribe
//! service, opened with the same settings by everyone (so that any process may come
//! first), and a bell ([`crate::bell`]): the samples travel by shared memory, the
//! wake-ups by a futex.

use crate::bell::{self, Bell};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use std::cell::{Cell, RefCell};
use std::fmt::Debug;
use std::time::{Duration, Instant};

/// What can travel on a topic.
pub trait Payload: Debug + Copy + ZeroCopySend + 'static {}
impl<T: Debug + Copy + ZeroCopySend + 'static> Payload for T {}

/// Samples a subscriber can hold before the oldest is overwritten (safe overflow):
/// enough for the logger to fall behind by this many cycles.
pub const BUFFER: usize = 512;
/// Most publishers and subscribers per topic (hot-swap and restarts need spares).
pub const MAX_PORTS: usize = 16;
/// Most nodes per service.
pub const MAX_NODES: usize = 64;
/// Ports of the deployment-wide topics every process touches: the master's clock
/// (every process reads it for its lateness) and the heartbeats (every process
/// sends them), enough for 8 winches' processes, hot-swaps and restarts.
pub const MAX_SHARED_PORTS: usize = 64;

/// Most (publishers, subscribers) and the subscriber buffer of a topic.
fn limits(topic: &str) -> (usize, usize, usize) {
    match topic {
        crate::msgs_topic::TICK => (MAX_PORTS, MAX_SHARED_PORTS, BUFFER),
        crate::msgs_topic::HEARTBEAT => (MAX_SHARED_PORTS, MAX_PORTS, BUFFER),
        _ => (MAX_PORTS, MAX_PORTS, BUFFER),
    }
}

/// The bell a topic rings: its own, but for the sensor samples of every winch,
/// which share one (sensor-acq sends a cycle's samples and rings once, one system
/// call that wakes every estimator).
pub fn bell_of(topic: &str) -> &str {
    match topic.strip_prefix("winch/").and_then(|t| t.split_once('/')) {
        Some((_, crate::msgs_topic::SENSOR)) => "winch/*/sensor",
        _ => topic,
    }
}

fn service_name(topic: &str) -> Result<ServiceName, String> {
    ServiceName::new(topic).map_err(|e| format!("bad service name `{topic}`: {e:?}"))
}

/// Retries `open_or_create` while another process is creating the same service.
fn retry<T, E: Debug>(what: &str, mut f: impl FnMut() -> Result<T, E>) -> Result<T, String> {
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        match f() {
            Ok(v) => return Ok(v),
            Err(e) if Instant::now() < deadline => {
                tracing::debug!("{what}: {e:?}, retrying");
                std::thread::sleep(Duration::from_millis(5));
            }
            Err(e) => return Err(format!("{what}: {e:?}")),
        }
    }
}

fn pubsub_service<T: Payload>(
    node: &Node<ipc::Service>,
    topic: &str,
) -> Result<
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
    String,
> {
    let name = service_name(topic)?;
    retry(&format!("cannot open topic `{topic}`"), || {
        let (publishers, subscribers, buffer) = limits(topic);
        node.service_builder(&name)
            .publish_subscribe::<T>()
            .subscriber_max_buffer_size(buffer)
            .history_size(0)
            .max_publishers(publishers)
            .max_subscribers(subscribers)
            .max_nodes(MAX_NODES)
            .enable_safe_overflow(true)
            .open_or_create()
    })
}

/// A publisher on a topic and the topic's bell.
pub struct Pub<T: Payload> {
    publisher: Publisher<ipc::Service, T, ()>,
    bell: Bell,
    topic: String,
}

impl<T: Payload> Pub<T> {
    /// Opens (or creates) the topic and its bell.
    pub fn new(node: &Node<ipc::Service>, topic: &str) -> Result<Self, String> {
        let ps = pubsub_service::<T>(node, topic)?;
        let publisher = ps
            .publisher_builder()
            .create()
            .map_err(|e| format!("cannot publish on `{topic}`: {e:?}"))?;
        // connect to the subscribers there are now, not in the first cycle's send
        let _ = publisher.update_connections();
        Ok(Pub {
            publisher,
            bell: Bell::open(bell_of(topic))?,
            topic: topic.to_string(),
        })
    }

    /// Sends one sample and wakes the subscribers.
    pub fn send(&self, value: &T) -> Result<(), String> {
        self.send_quiet(value)?;
        self.notify()
    }

    /// Sends one sample without waking anyone: one of a batch whose last sample (or
    /// another topic's) is the one its readers wait on, so that they wake once for
    /// the batch. Its subscribers find it when they next receive.
    pub fn send_quiet(&self, value: &T) -> Result<(), String> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| format!("cannot loan a sample on `{}`: {e:?}", self.topic))?;
        sample
            .write_payload(*value)
            .send()
            .map_err(|e| format!("cannot send on `{}`: {e:?}", self.topic))?;
        self.bell.count_sent();
        Ok(())
    }

    /// Wakes the processes that wait on this topic's bell (one system call if any
    /// does, none otherwise).
    pub fn notify(&self) -> Result<(), String> {
        self.bell.ring();
        Ok(())
    }

    /// The topic.
    pub fn topic(&self) -> &str {
        &self.topic
    }
}

/// A subscriber on a topic, and the topic's bell it waits on.
pub struct Sub<T: Payload> {
    subscriber: Subscriber<ipc::Service, T, ()>,
    bell: Bell,
    topic: String,
    buffer: usize,
    /// The bell's count of samples sent when the queue was last found empty.
    empty_at: Cell<Option<u32>>,
}

impl<T: Payload> Sub<T> {
    /// Opens (or creates) the topic and its bell.
    pub fn new(node: &Node<ipc::Service>, topic: &str) -> Result<Self, String> {
        Self::with_buffer(node, topic, limits(topic).2)
    }

    /// Opens the topic with a queue of `buffer` samples (at most [`BUFFER`]): when
    /// more come between two receives, the oldest are overwritten.
    pub fn with_buffer(
        node: &Node<ipc::Service>,
        topic: &str,
        buffer: usize,
    ) -> Result<Self, String> {
        if buffer == 0 || buffer > limits(topic).2 {
            return Err(format!(
                "`{topic}`: a queue of {buffer} samples; 1 to {} can be had",
                limits(topic).2
            ));
        }
        let ps = pubsub_service::<T>(node, topic)?;
        let subscriber = ps
            .subscriber_builder()
            .buffer_size(buffer)
            .create()
            .map_err(|e| format!("cannot subscribe to `{topic}`: {e:?}"))?;
        // connect to the publishers there are now, not in the first cycle's receive
        let _ = subscriber.update_connections();
        Ok(Sub {
            subscriber,
            bell: Bell::open(bell_of(topic))?,
            topic: topic.to_string(),
            buffer,
            empty_at: Cell::new(None),
        })
    }

    /// How many samples its queue holds.
    pub fn buffer(&self) -> usize {
        self.buffer
    }

    /// The bell this topic's samples ring, to arm an [`Inputs`] wait with.
    pub fn listener(&self) -> Result<&Bell, String> {
        Ok(&self.bell)
    }

    /// Takes the next sample, if any (shared memory only; no look into the queue
    /// while nothing was sent since it was found empty).
    pub fn receive(&self) -> Result<Option<T>, String> {
        let sent = self.bell.sent();
        if self.empty_at.get() == Some(sent) {
            return Ok(None);
        }
        match self.subscriber.receive() {
            Ok(Some(s)) => Ok(Some(*s.payload())),
            Ok(None) => {
                self.empty_at.set(Some(sent));
                Ok(None)
            }
            Err(e) => Err(format!("cannot receive on `{}`: {e:?}", self.topic)),
        }
    }

    /// The topic.
    pub fn topic(&self) -> &str {
        &self.topic
    }
}

/// What a service waits on, armed with bells by [`Inputs::arm`].
pub struct Inputs {
    _private: (),
}

/// An [`Inputs`] armed with bells: [`Armed::wait`] sleeps until one rings and takes
/// in the rings it saw, so a ring already seen never makes the next wait return at
/// once (a spin), and a sample sent after the wait rings the next one awake.
/// Receive from the subscribers after the wait.
pub struct Armed<'a> {
    bells: Vec<&'a Bell>,
    seen: RefCell<Vec<u32>>,
}

impl Inputs {
    /// Nothing to wait on yet.
    pub fn new() -> Result<Self, String> {
        Ok(Inputs { _private: () })
    }

    /// Arms the wait with `bells` (each a [`Sub::listener`] or a bus waker's).
    pub fn arm<'a>(
        &'a self,
        bells: impl IntoIterator<Item = Result<&'a Bell, String>>,
    ) -> Result<Armed<'a>, String> {
        let bells = bells.into_iter().collect::<Result<Vec<_>, _>>()?;
        if bells.len() > bell::MAX_BELLS {
            return Err(format!(
                "a wait on {} topics; at most {}",
                bells.len(),
                bell::MAX_BELLS
            ));
        }
        // as if each had rung once: the first wait returns at once, so a sample
        // that came before the wait was armed is looked for
        let seen = bells.iter().map(|b| b.seq().wrapping_sub(1)).collect();
        Ok(Armed {
            bells,
            seen: RefCell::new(seen),
        })
    }
}

impl Armed<'_> {
    /// Sleeps until a bell rings or `timeout` passes (at once if one rang since the
    /// last wait, and at the first wait); with no bell, sleeps `timeout`. Says
    /// whether a bell rang.
    pub fn wait(&self, timeout: Duration) -> Result<bool, String> {
        bell::wait(&self.bells, &mut self.seen.borrow_mut(), timeout)
            .map_err(|e| format!("wait failed: {e}"))
    }
}
