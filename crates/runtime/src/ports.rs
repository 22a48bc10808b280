//! Typed ports: a publisher with the notifier that wakes its subscribers, and a
//! subscriber with the listener it wakes on. Every topic is a publish-subscribe
//! service and an event service of the same name, opened with the same settings by
//! everyone (so that any process may come first).

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use std::cell::OnceCell;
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
/// The largest event id of a topic's event: only the default id 0 is sent. A
/// listener's wake-up scans every id (iceoryx2's default is 255), so fewer is
/// cheaper.
const EVENT_ID_MAX: usize = 0;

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

fn event_service(node: &Node<ipc::Service>, topic: &str) -> Result<EventFactory, String> {
    let name = service_name(topic)?;
    retry(&format!("cannot open event service `{topic}`"), || {
        let (publishers, subscribers, _) = limits(topic);
        node.service_builder(&name)
            .event()
            .event_id_max_value(EVENT_ID_MAX)
            .max_notifiers(publishers)
            .max_listeners(subscribers)
            .max_nodes(MAX_NODES)
            .open_or_create()
    })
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

/// A publisher on a topic and the notifier that wakes its subscribers.
pub struct Pub<T: Payload> {
    publisher: Publisher<ipc::Service, T, ()>,
    notifier: Notifier<ipc::Service>,
    topic: String,
}

impl<T: Payload> Pub<T> {
    /// Opens (or creates) the topic and its event.
    pub fn new(node: &Node<ipc::Service>, topic: &str) -> Result<Self, String> {
        let ps = pubsub_service::<T>(node, topic)?;
        let ev = event_service(node, topic)?;
        let publisher = ps
            .publisher_builder()
            .create()
            .map_err(|e| format!("cannot publish on `{topic}`: {e:?}"))?;
        let notifier = ev
            .notifier_builder()
            .create()
            .map_err(|e| format!("cannot notify on `{topic}`: {e:?}"))?;
        // connect to the subscribers there are now, not in the first cycle's send
        let _ = publisher.update_connections();
        let _ = notifier.update_connections();
        Ok(Pub {
            publisher,
            notifier,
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
        Ok(())
    }

    /// Wakes the subscribers that wait on this topic (a system call per listener;
    /// none without listeners).
    pub fn notify(&self) -> Result<(), String> {
        self.notifier
            .notify()
            .map_err(|e| format!("cannot notify on `{}`: {e:?}", self.topic))?;
        Ok(())
    }

    /// The topic.
    pub fn topic(&self) -> &str {
        &self.topic
    }
}

/// A subscriber on a topic, and the listener it wakes on once it is waited on.
///
/// The listener is made only when [`Sub::listener`] is first called (to arm an
/// [`Inputs`] wait): a subscriber that is only polled has none, so its publisher
/// does not signal it and its receive costs no system call.
pub struct Sub<T: Payload> {
    subscriber: Subscriber<ipc::Service, T, ()>,
    events: EventFactory,
    listener: OnceCell<Listener<ipc::Service>>,
    topic: String,
    buffer: usize,
}

type EventFactory = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;

impl<T: Payload> Sub<T> {
    /// Opens (or creates) the topic and its event.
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
        let events = event_service(node, topic)?;
        let subscriber = ps
            .subscriber_builder()
            .buffer_size(buffer)
            .create()
            .map_err(|e| format!("cannot subscribe to `{topic}`: {e:?}"))?;
        // connect to the publishers there are now, not in the first cycle's receive
        let _ = subscriber.update_connections();
        Ok(Sub {
            subscriber,
            events,
            listener: OnceCell::new(),
            topic: topic.to_string(),
            buffer,
        })
    }

    /// How many samples its queue holds.
    pub fn buffer(&self) -> usize {
        self.buffer
    }

    /// The listener that wakes on this topic's samples, to arm an [`Inputs`] wait
    /// (made on the first call).
    pub fn listener(&self) -> Result<&Listener<ipc::Service>, String> {
        if let Some(l) = self.listener.get() {
            return Ok(l);
        }
        let l = self
            .events
            .listener_builder()
            .create()
            .map_err(|e| format!("cannot listen on `{}`: {e:?}", self.topic))?;
        Ok(self.listener.get_or_init(|| l))
    }

    /// Takes the next sample, if any (shared memory only: the wait that woke on it
    /// has consumed its wake-up).
    pub fn receive(&self) -> Result<Option<T>, String> {
        match self.subscriber.receive() {
            Ok(Some(s)) => Ok(Some(*s.payload())),
            Ok(None) => Ok(None),
            Err(e) => Err(format!("cannot receive on `{}`: {e:?}", self.topic)),
        }
    }

    /// The topic.
    pub fn topic(&self) -> &str {
        &self.topic
    }
}

/// What a service waits on: a wait set, armed with listeners by [`Inputs::arm`].
pub struct Inputs {
    waitset: WaitSet<ipc::Service>,
}

/// An [`Inputs`] armed with listeners: [`Armed::wait`] blocks until one fires and
/// consumes the wake-ups of those that fired, so a wake-up left unread never makes
/// the next wait return at once (a spin), and a sample that arrives after the wait
/// still wakes the next one. Receive from the subscribers after the wait.
pub struct Armed<'a> {
    waitset: &'a WaitSet<ipc::Service>,
    attached: Vec<(
        WaitSetGuard<'a, 'a, ipc::Service>,
        &'a Listener<ipc::Service>,
    )>,
}

impl Inputs {
    /// An empty wait set.
    pub fn new() -> Result<Self, String> {
        let waitset = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| format!("cannot create a wait set: {e:?}"))?;
        Ok(Inputs { waitset })
    }

    /// Arms the wait with `listeners` (each a [`Sub::listener`] or a bus waker's).
    pub fn arm<'a>(
        &'a self,
        listeners: impl IntoIterator<Item = Result<&'a Listener<ipc::Service>, String>>,
    ) -> Result<Armed<'a>, String> {
        let mut attached = Vec::new();
        for l in listeners {
            let l = l?;
            let guard = self
                .waitset
                .attach_notification(l)
                .map_err(|e| format!("cannot wait on a listener: {e:?}"))?;
            attached.push((guard, l));
        }
        Ok(Armed {
            waitset: &self.waitset,
            attached,
        })
    }
}

impl Armed<'_> {
    /// Blocks until any listener fires or `timeout` passes, and consumes the
    /// wake-ups of the listeners that fired.
    pub fn wait(&self, timeout: Duration) -> Result<(), String> {
        self.waitset
            .wait_and_process_once_with_timeout(
                |id| {
                    for (guard, listener) in &self.attached {
                        if id.has_event_from(guard) {
                            let _ = listener.try_wait(|_| {});
                        }
                    }
                    CallbackProgression::Continue
                },
                timeout,
            )
            .map(|_| ())
            .map_err(|e| format!("wait failed: {e:?}"))
    }
}
