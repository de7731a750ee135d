//! IPC: the iceoryx2 services of hapticd (SPEC §9) — one node per thread, the four
//! publish-subscribe services under `<prefix>/`, and the clean-up of dead nodes.
//!
//! iceoryx2 ports of `ipc::Service` are not `Send`: every thread opens its own
//! [`Ipc`] and creates the ports it uses there.

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::sample_mut_uninit::SampleMutUninit;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use ipc_types::force::ForceSample;
use ipc_types::obstacles::ObstacleSet;
use ipc_types::services::{self, Qos};
use ipc_types::stats::LoopStats;
use ipc_types::twist::TwistSample;
use std::fmt::Debug;
use std::mem::MaybeUninit;

/// Why an iceoryx2 operation failed; the text carries iceoryx2's own error.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// The node could not be created.
    #[error("cannot create iceoryx2 node {name}: {cause}")]
    Node {
        /// The node's name.
        name: String,
        /// iceoryx2's error.
        cause: String,
    },
    /// A service could not be opened or created.
    #[error("cannot open service {service}: {cause}")]
    Service {
        /// The full service name.
        service: String,
        /// iceoryx2's error.
        cause: String,
    },
    /// A port could not be created.
    #[error("cannot create a port on {service}: {cause}")]
    Port {
        /// The full service name.
        service: String,
        /// iceoryx2's error.
        cause: String,
    },
    /// A sample could not be loaned, received or sent.
    #[error("{0}")]
    Transfer(String),
}

/// A publisher of one payload type.
pub type Pub<T> = Publisher<ipc::Service, T, ()>;
/// A subscriber of one payload type.
pub type Sub<T> = Subscriber<ipc::Service, T, ()>;

/// A publisher that keeps its next sample loaned, so the loan — at 1 kHz, with cold
/// caches and one small heap allocation in iceoryx2 0.10, about 2.5 µs here against
/// 0.9 µs for write and send (`cargo run -p hapticd --release --example
/// publish_cost`) — happens after a send, off the path from the value to the
/// subscriber.
pub struct Preloaned<T: Debug + ZeroCopySend + Copy + 'static> {
    publisher: Pub<T>,
    next: Option<SampleMutUninit<ipc::Service, MaybeUninit<T>, ()>>,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Preloaned<T> {
    /// Wraps `publisher` and loans its first sample.
    pub fn new(publisher: Pub<T>) -> Self {
        let mut p = Self {
            publisher,
            next: None,
        };
        p.prepare();
        p
    }

    /// Writes `value` into the loaned sample (loaning one now if none is) and sends it.
    pub fn send(&mut self, value: T) -> Result<(), IpcError> {
        let sample = match self.next.take() {
            Some(s) => s,
            None => self
                .publisher
                .loan_uninit()
                .map_err(|e| IpcError::Transfer(format!("loan: {e:?}")))?,
        };
        sample
            .write_payload(value)
            .send()
            .map(|_| ())
            .map_err(|e| IpcError::Transfer(format!("send: {e:?}")))
    }

    /// Loans the next sample, if none is held; call it after [`Self::send`], when
    /// nothing waits. A failed loan is retried by the next send.
    pub fn prepare(&mut self) {
        if self.next.is_none() {
            self.next = self.publisher.loan_uninit().ok();
        }
    }
}

/// The base controller's side of `<prefix>/twist`: the publisher, and the notifier of
/// the event service of the same name that wakes the daemon when a twist is out.
pub struct TwistOut {
    publisher: Pub<TwistSample>,
    notifier: Notifier<ipc::Service>,
}

impl TwistOut {
    /// Publishes one twist and wakes whoever listens. A notification that finds no
    /// listener is not an error: the daemon may not be running.
    pub fn send(&self, sample: TwistSample) -> Result<(), IpcError> {
        publish(&self.publisher, sample)?;
        self.notifier
            .notify()
            .map(|_| ())
            .map_err(|e| IpcError::Transfer(format!("notify: {e:?}")))
    }
}

/// The daemon's side of `<prefix>/twist`: the subscriber, and a listener woken by the
/// publishers' notifications.
pub struct TwistIn {
    subscriber: Sub<TwistSample>,
    listener: Listener<ipc::Service>,
}

impl TwistIn {
    /// Waits until a publisher notifies or `timeout` passes, then returns the newest
    /// twist waiting, if any, and whether a notification came. A publisher that does
    /// not notify is found at the timeout.
    pub fn wait(
        &self,
        timeout: std::time::Duration,
    ) -> Result<(Option<TwistSample>, bool), IpcError> {
        let mut notified = false;
        self.listener
            .timed_wait(|_| notified = true, timeout)
            .map_err(|e| IpcError::Transfer(format!("wait: {e:?}")))?;
        Ok((receive_newest(&self.subscriber)?, notified))
    }
}

/// The error of a port that could not be created on `service`.
fn port_error<E: Debug>(service: String) -> impl FnOnce(E) -> IpcError {
    move |e| IpcError::Port {
        service,
        cause: format!("{e:?}"),
    }
}

/// Quiets iceoryx2's own log to warnings and errors, routed through `tracing`.
pub fn init_logging() {
    set_log_level(LogLevel::Warn);
}

/// One thread's view of the services: a node and the prefix.
pub struct Ipc {
    node: Node<ipc::Service>,
    prefix: String,
}

impl Ipc {
    /// Opens a node named `name` in iceoryx2 domain `domain` (empty: the default) for
    /// the services under `prefix`. The configuration is built in code, so no iceoryx2
    /// config file is looked for; iceoryx2's signal handling is off, as hapticd handles
    /// SIGINT, SIGTERM and SIGHUP itself.
    pub fn open(prefix: &str, domain: &str, name: &str) -> Result<Self, IpcError> {
        let err = |cause: String| IpcError::Node {
            name: name.to_owned(),
            cause,
        };
        let mut config = Config::default();
        if !domain.is_empty() {
            config.global.prefix = FileName::new(format!("{domain}_").as_bytes())
                .map_err(|e| err(format!("domain {domain:?}: {e:?}")))?;
        }
        let node_name = NodeName::new(name).map_err(|e| err(format!("{e:?}")))?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| err(format!("{e:?}")))?;
        Ok(Self {
            node,
            prefix: prefix.to_owned(),
        })
    }

    /// Removes the resources of nodes whose process died (a crashed daemon or driver),
    /// and returns how many were cleaned and how many could not be.
    pub fn cleanup_dead_nodes(&self) -> (u64, u64) {
        let state = self.node.try_cleanup_dead_nodes();
        (state.cleanups, state.failed_cleanups)
    }

    fn service<T: Debug + ZeroCopySend + 'static>(
        &self,
        which: &str,
        qos: Qos,
    ) -> Result<(String, PortFactory<ipc::Service, T, ()>), IpcError> {
        let full = services::name(&self.prefix, which);
        let err = |cause: String| IpcError::Service {
            service: full.clone(),
            cause,
        };
        let name = ServiceName::new(&full).map_err(|e| err(format!("{e:?}")))?;
        let factory = self
            .node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .history_size(qos.history)
            .subscriber_max_buffer_size(qos.buffer)
            .max_publishers(qos.publishers)
            .max_subscribers(qos.subscribers)
            .max_nodes(qos.nodes)
            .open_or_create()
            .map_err(|e| err(format!("{e:?}")))?;
        Ok((full, factory))
    }

    fn publisher<T: Debug + ZeroCopySend + 'static>(
        &self,
        which: &str,
        qos: Qos,
    ) -> Result<Pub<T>, IpcError> {
        let (service, factory) = self.service::<T>(which, qos)?;
        factory
            .publisher_builder()
            .create()
            .map_err(port_error(service))
    }

    fn subscriber<T: Debug + ZeroCopySend + 'static>(
        &self,
        which: &str,
        qos: Qos,
    ) -> Result<Sub<T>, IpcError> {
        let (service, factory) = self.service::<T>(which, qos)?;
        factory
            .subscriber_builder()
            .create()
            .map_err(port_error(service))
    }

    /// The publisher of `<prefix>/force`.
    pub fn force_publisher(&self) -> Result<Pub<ForceSample>, IpcError> {
        self.publisher(services::FORCE, services::FORCE_QOS)
    }

    /// A subscriber of `<prefix>/force`.
    pub fn force_subscriber(&self) -> Result<Sub<ForceSample>, IpcError> {
        self.subscriber(services::FORCE, services::FORCE_QOS)
    }

    /// The publisher of `<prefix>/obstacles`.
    pub fn obstacles_publisher(&self) -> Result<Pub<ObstacleSet>, IpcError> {
        self.publisher(services::OBSTACLES, services::OBSTACLES_QOS)
    }

    /// A subscriber of `<prefix>/obstacles`.
    pub fn obstacles_subscriber(&self) -> Result<Sub<ObstacleSet>, IpcError> {
        self.subscriber(services::OBSTACLES, services::OBSTACLES_QOS)
    }

    /// The publisher of `<prefix>/stats`.
    pub fn stats_publisher(&self) -> Result<Pub<LoopStats>, IpcError> {
        self.publisher(services::STATS, services::STATS_QOS)
    }

    /// A subscriber of `<prefix>/stats`.
    pub fn stats_subscriber(&self) -> Result<Sub<LoopStats>, IpcError> {
        self.subscriber(services::STATS, services::STATS_QOS)
    }

    /// A publisher of `<prefix>/twist` (the base controller's side).
    pub fn twist_publisher(&self) -> Result<Pub<TwistSample>, IpcError> {
        self.publisher(services::TWIST, services::TWIST_QOS)
    }

    fn twist_event(
        &self,
    ) -> Result<
        (
            String,
            iceoryx2::service::port_factory::event::PortFactory<ipc::Service>,
        ),
        IpcError,
    > {
        let full = services::name(&self.prefix, services::TWIST);
        let err = |cause: String| IpcError::Service {
            service: format!("{full} (event)"),
            cause,
        };
        let name = ServiceName::new(&full).map_err(|e| err(format!("{e:?}")))?;
        let q = services::TWIST_QOS;
        let factory = self
            .node
            .service_builder(&name)
            .event()
            .max_notifiers(q.publishers)
            .max_listeners(q.subscribers)
            .max_nodes(q.nodes)
            .open_or_create()
            .map_err(|e| err(format!("{e:?}")))?;
        Ok((full, factory))
    }

    /// The base controller's side of `<prefix>/twist`: publisher and notifier.
    pub fn twist_out(&self) -> Result<TwistOut, IpcError> {
        let publisher = self.twist_publisher()?;
        let (service, event) = self.twist_event()?;
        let notifier = event
            .notifier_builder()
            .create()
            .map_err(port_error(service))?;
        Ok(TwistOut {
            publisher,
            notifier,
        })
    }

    /// The daemon's side of `<prefix>/twist`: subscriber and listener.
    pub fn twist_in(&self) -> Result<TwistIn, IpcError> {
        let subscriber = self.twist_subscriber()?;
        let (service, event) = self.twist_event()?;
        let listener = event
            .listener_builder()
            .create()
            .map_err(port_error(service))?;
        Ok(TwistIn {
            subscriber,
            listener,
        })
    }

    /// A subscriber of `<prefix>/twist`.
    pub fn twist_subscriber(&self) -> Result<Sub<TwistSample>, IpcError> {
        self.subscriber(services::TWIST, services::TWIST_QOS)
    }
}

/// Publishes one sample by value: loans shared memory, writes it in place, sends; the
/// sample goes to every connected subscriber. No system call; iceoryx2 0.10's loan
/// allocates one small reference count on the heap (SPEC §8.3 exempts the publish).
pub fn publish<T: Debug + ZeroCopySend + Copy>(
    publisher: &Pub<T>,
    value: T,
) -> Result<(), IpcError> {
    let sample = publisher
        .loan_uninit()
        .map_err(|e| IpcError::Transfer(format!("loan: {e:?}")))?;
    sample
        .write_payload(value)
        .send()
        .map(|_| ())
        .map_err(|e| IpcError::Transfer(format!("send: {e:?}")))
}

/// The newest sample waiting on a subscriber, if any; older ones are consumed.
pub fn receive_newest<T: Debug + ZeroCopySend + Copy>(
    subscriber: &Sub<T>,
) -> Result<Option<T>, IpcError> {
    let mut newest = None;
    while let Some(sample) = subscriber
        .receive()
        .map_err(|e| IpcError::Transfer(format!("receive: {e:?}")))?
    {
        newest = Some(*sample);
    }
    Ok(newest)
}
