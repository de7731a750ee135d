//! IPC: the iceoryx2 services of hapticd (SPEC §9) — one node per thread, the four
//! publish-subscribe services under `<prefix>/`, and the clean-up of dead nodes.
//!
//! iceoryx2 ports of `ipc::Service` are not `Send`: every thread opens its own
//! [`Ipc`] and creates the ports it uses there.
//!
//! The daemon's main thread first takes the [`claim::Claim`] on its services, then
//! opens all of them ([`Ipc::open_services`]), repairing a service left half-created
//! by a process killed while creating it, before any other thread starts.

pub mod claim;

use iceoryx2::node::{NodeCreationFailure, NodeView};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::listener::{ListenerCreateError, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::notifier::{NotifierCreateError, NotifierNotifyError};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::port::{LoanError, ReceiveError, SendError};
use iceoryx2::prelude::*;
use iceoryx2::sample_mut_uninit::SampleMutUninit;
use iceoryx2::service::builder::event::EventOpenOrCreateError;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;
use iceoryx2::service::port_factory::PortFactory as _;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use iceoryx2::service::service_name::ServiceNameError;
use ipc_types::force::ForceSample;
use ipc_types::map::MapSample;
use ipc_types::obstacles::ObstacleSet;
use ipc_types::services::{self, Qos};
use ipc_types::stats::LoopStats;
use ipc_types::twist::TwistSample;
use std::fmt::Debug;
use std::mem::MaybeUninit;

/// Why an iceoryx2 operation failed: which operation, on what, and iceoryx2's own
/// error as the source.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// `ipc.domain` is not usable as iceoryx2's file-name prefix.
    #[error("ipc.domain {domain:?} is not a valid iceoryx2 prefix")]
    Domain {
        /// The domain.
        domain: String,
        /// iceoryx2's error.
        #[source]
        source: SemanticStringError,
    },
    /// The node's name is not a valid iceoryx2 node name.
    #[error("{name:?} is not a valid iceoryx2 node name")]
    NodeName {
        /// The name.
        name: String,
        /// iceoryx2's error.
        #[source]
        source: SemanticStringError,
    },
    /// The node could not be created.
    #[error("cannot create iceoryx2 node {name}: {source}")]
    Node {
        /// The node's name.
        name: String,
        /// iceoryx2's error.
        #[source]
        source: NodeCreationFailure,
    },
    /// `<prefix>/<service>` is not a valid service name (too long, or empty).
    #[error("{service:?} is not a valid iceoryx2 service name")]
    ServiceName {
        /// The full service name.
        service: String,
        /// iceoryx2's error.
        #[source]
        source: ServiceNameError,
    },
    /// A publish-subscribe service could not be opened or created.
    #[error("cannot open service {service}: {source}")]
    Service {
        /// The full service name.
        service: String,
        /// iceoryx2's error.
        #[source]
        source: PublishSubscribeOpenOrCreateError,
    },
    /// An event service could not be opened or created.
    #[error("cannot open event service {service}: {source}")]
    Event {
        /// The full service name.
        service: String,
        /// iceoryx2's error.
        #[source]
        source: EventOpenOrCreateError,
    },
    /// A publisher could not be created.
    #[error("cannot create a publisher on {service}: {source}")]
    Publisher {
        /// The full service name.
        service: String,
        /// iceoryx2's error.
        #[source]
        source: PublisherCreateError,
    },
    /// A subscriber could not be created.
    #[error("cannot create a subscriber on {service}: {source}")]
    Subscriber {
        /// The full service name.
        service: String,
        /// iceoryx2's error.
        #[source]
        source: SubscriberCreateError,
    },
    /// A notifier could not be created.
    #[error("cannot create a notifier on {service}: {source}")]
    Notifier {
        /// The full service name.
        service: String,
        /// iceoryx2's error.
        #[source]
        source: NotifierCreateError,
    },
    /// A listener could not be created.
    #[error("cannot create a listener on {service}: {source}")]
    Listener {
        /// The full service name.
        service: String,
        /// iceoryx2's error.
        #[source]
        source: ListenerCreateError,
    },
    /// No sample could be loaned.
    #[error("cannot loan a sample: {0}")]
    Loan(#[source] LoanError),
    /// A sample could not be sent.
    #[error("cannot send a sample: {0}")]
    Send(#[source] SendError),
    /// A sample could not be received.
    #[error("cannot receive a sample: {0}")]
    Receive(#[source] ReceiveError),
    /// A notification could not be sent.
    #[error("cannot notify: {0}")]
    Notify(#[source] NotifierNotifyError),
    /// Waiting for a notification failed.
    #[error("cannot wait for a notification: {0}")]
    Wait(#[source] ListenerWaitError),
}

impl IpcError {
    /// Whether iceoryx2 found the service half-created: its creator died before it
    /// finished (iceoryx2's `HangsInCreation`).
    pub fn hangs_in_creation(&self) -> bool {
        use iceoryx2::service::builder::event::EventOpenError;
        use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError;
        matches!(
            self,
            Self::Service {
                source: PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                    PublishSubscribeOpenError::HangsInCreation
                ),
                ..
            } | Self::Event {
                source: EventOpenOrCreateError::EventOpenError(EventOpenError::HangsInCreation),
                ..
            }
        )
    }
}

/// Every service of the daemon, held open by its main thread (see
/// [`Ipc::open_services`]).
pub struct OpenServices {
    _force: (String, PortFactory<ipc::Service, ForceSample, ()>),
    _obstacles: (String, PortFactory<ipc::Service, ObstacleSet, ()>),
    _map: (String, PortFactory<ipc::Service, MapSample, ()>),
    _stats: (String, PortFactory<ipc::Service, LoopStats, ()>),
    _twist: (String, PortFactory<ipc::Service, TwistSample, ()>),
    _twist_event: (String, EventFactory),
    _command: (String, PortFactory<ipc::Service, TwistSample, ()>),
    _command_event: (String, EventFactory),
}

/// The port factory of an event service.
type EventFactory = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;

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
            None => self.publisher.loan_uninit().map_err(IpcError::Loan)?,
        };
        sample
            .write_payload(value)
            .send()
            .map(|_| ())
            .map_err(IpcError::Send)
    }

    /// Loans the next sample, if none is held; call it after [`Self::send`], when
    /// nothing waits. A failed loan is retried by the next send.
    pub fn prepare(&mut self) {
        if self.next.is_none() {
            self.next = self.publisher.loan_uninit().ok();
        }
    }
}

/// The publishing side of a twist service — the base controller's `<prefix>/twist`, or
/// the operator's `<prefix>/command`: the publisher, and the notifier of the event
/// service of the same name that wakes the daemon when a twist is out.
pub struct TwistOut {
    publisher: Pub<TwistSample>,
    notifier: Notifier<ipc::Service>,
}

impl TwistOut {
    /// Publishes one twist and wakes whoever listens. A notification that finds no
    /// listener is not an error: the daemon may not be running.
    pub fn send(&self, sample: TwistSample) -> Result<(), IpcError> {
        publish(&self.publisher, sample)?;
        self.notifier.notify().map(|_| ()).map_err(IpcError::Notify)
    }
}

/// The daemon's side of `<prefix>/map`: the publisher, and the service, whose
/// subscribers are counted so that the map is exported only while someone reads it (as
/// nav2's costmap publisher prepares its grid only for a subscription). Exporting reads
/// every cell of the window, 6.75 % of the perception thread's samples on the shipped
/// simulator (`perf record -t <hapticd-percept> -- sleep 20`), for a viewer or a ROS 2
/// bridge that may not run.
pub struct MapOut {
    publisher: Pub<MapSample>,
    service: PortFactory<ipc::Service, MapSample, ()>,
}

impl MapOut {
    /// How many subscribers the service has now: a read of its shared state, no
    /// system call.
    pub fn subscribers(&self) -> usize {
        self.service.dynamic_config().number_of_subscribers()
    }

    /// Publishes one map.
    pub fn send(&self, sample: &MapSample) -> Result<(), IpcError> {
        publish(&self.publisher, *sample)
    }
}

/// The daemon's side of a twist service (`<prefix>/twist` or `<prefix>/command`): the
/// subscriber, and a listener woken by the publishers' notifications.
pub struct TwistIn {
    subscriber: Sub<TwistSample>,
    listener: Listener<ipc::Service>,
    /// The service, whose publishers are counted.
    service: PortFactory<ipc::Service, TwistSample, ()>,
}

/// How long [`TwistIn::wait`] waits while the service has no publisher: nothing can
/// arrive then, and a notification wakes it at once; a publisher that connects and
/// does not notify is found within this. Without it, a reader polling for such
/// publishers every 5 ms woke 200 times a second for no one (`hapticd-command` on the
/// simulator, where nothing publishes commands: 0.3 % of a core).
pub const IDLE_WAIT: std::time::Duration = std::time::Duration::from_millis(250);

impl TwistIn {
    /// How many publishers the service has now.
    pub fn publishers(&self) -> usize {
        self.service.dynamic_config().number_of_publishers()
    }

    /// The wait for a notification that [`Self::wait`] makes, asked `timeout`: at least
    /// [`IDLE_WAIT`] while no publisher is connected.
    pub fn wait_for(&self, timeout: std::time::Duration) -> std::time::Duration {
        if self.publishers() == 0 {
            timeout.max(IDLE_WAIT)
        } else {
            timeout
        }
    }

    /// Waits until a publisher notifies or `timeout` passes ([`Self::wait_for`]: longer
    /// while there is no publisher), then returns the newest twist waiting, if any, and
    /// whether a notification came. A publisher that does not notify is found at the
    /// timeout.
    ///
    /// A wait cut short by a signal is an early wake-up, not an error: Linux ends
    /// such a wait with EINTR after the process was stopped and continued (SIGSTOP or
    /// Ctrl-Z, then SIGCONT) even where no handler runs (signal(7)), and a daemon
    /// that was paused must go on, not stop.
    pub fn wait(
        &self,
        timeout: std::time::Duration,
    ) -> Result<(Option<TwistSample>, bool), IpcError> {
        let mut notified = false;
        match self
            .listener
            .timed_wait(|_| notified = true, self.wait_for(timeout))
        {
            Ok(_) | Err(ListenerWaitError::InterruptSignal) => {}
            Err(e) => return Err(IpcError::Wait(e)),
        }
        Ok((receive_newest(&self.subscriber)?, notified))
    }
}

/// Removes every file and directory that iceoryx2 left of domain `domain` (its name
/// prefix `<domain>_`) in `/dev/shm` and under `/tmp/iceoryx2`, at any depth: what a
/// test or benchmark that ran under a domain of its own leaves behind (iceoryx2 keeps a
/// domain's management segment after its last node). Errors are ignored.
pub fn remove_domain(domain: &str) {
    fn remove_named(dir: &std::path::Path, prefix: &str) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for e in entries.flatten() {
            let path = e.path();
            if e.file_name().to_string_lossy().starts_with(prefix) {
                let _ = std::fs::remove_file(&path).or_else(|_| std::fs::remove_dir_all(&path));
            } else if path.is_dir() {
                remove_named(&path, prefix);
            }
        }
    }
    let mine = format!("{domain}_");
    for root in ["/dev/shm", "/tmp/iceoryx2"] {
        remove_named(std::path::Path::new(root), &mine);
    }
}

/// Removes what is left of the dead node `id` under iceoryx2's root: the files with
/// this domain's prefix in its directory `nodes/<id>/` (then the directory, if empty),
/// and its monitor files `nodes/<prefix><id>.node_monitor*`.
fn remove_node_files(config: &Config, id: u128) {
    let nodes = std::path::PathBuf::from(config.global.node_dir().to_string());
    let prefix = config.global.prefix.to_string();
    let own = |name: &str| name.starts_with(&prefix);
    let dir = nodes.join(id.to_string());
    if let Ok(entries) = std::fs::read_dir(&dir) {
        for e in entries.flatten() {
            if own(&e.file_name().to_string_lossy()) {
                let _ = std::fs::remove_file(e.path());
            }
        }
        let _ = std::fs::remove_dir(&dir);
    }
    let monitor = format!("{prefix}{id}.node_monitor");
    if let Ok(entries) = std::fs::read_dir(&nodes) {
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().starts_with(&monitor) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

/// How old an empty node directory must be, at least, to be taken for a leftover: far
/// beyond iceoryx2's creation timeout (1 s by default), so that a node whose creator is
/// starved between making its directory and writing its details is never touched.
const EMPTY_NODE_DIR_AGE: std::time::Duration = std::time::Duration::from_secs(60);

/// Removes the node directories under `nodes` that hold nothing and are older than
/// `timeout`; returns how many.
///
/// iceoryx2 creates a node's directory first and its details and monitor after; a
/// process killed in between leaves an empty directory that no listing counts as a node
/// and nothing ever removes. They belong to no domain (the directory is named by the
/// node's id alone), hold nothing, and every start lists them all: 4252 of them on the
/// development machine made iceoryx2's node listing hold about 4 MB while the daemon
/// started. A node still being created is younger than the timeout
/// ([`EMPTY_NODE_DIR_AGE`] at least), and an empty directory cannot be anyone's data.
fn remove_empty_node_dirs(nodes: &std::path::Path, timeout: std::time::Duration) -> usize {
    let mut removed = 0;
    for e in std::fs::read_dir(nodes).into_iter().flatten().flatten() {
        let path = e.path();
        let old = e.metadata().is_ok_and(|m| {
            m.is_dir()
                && m.modified()
                    .ok()
                    .and_then(|t| t.elapsed().ok())
                    .is_some_and(|age| age >= timeout)
        });
        let empty = || {
            std::fs::read_dir(&path)
                .map(|mut d| d.next().is_none())
                .unwrap_or(false)
        };
        // `remove_dir` removes only an empty directory, whatever came in since.
        if old && empty() && std::fs::remove_dir(&path).is_ok() {
            removed += 1;
        }
    }
    removed
}

/// Removes the static configs of this domain's services that were never finished:
/// iceoryx2 creates them with mode 0600 and makes them read-only once written
/// (`iceoryx2-cal` `static_storage/file.rs`, `INIT_PERMISSIONS`), so one still 0600
/// after iceoryx2's creation timeout belongs to a creator that died. Returns how many
/// were removed.
fn remove_unfinished_static_configs(config: &Config) -> usize {
    use std::os::unix::fs::PermissionsExt;
    let dir = std::path::PathBuf::from(config.global.service_dir().to_string());
    let prefix = config.global.prefix.to_string();
    let timeout = config.global.creation_timeout;
    let mut removed = 0;
    for e in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
        let Ok(meta) = e.metadata() else { continue };
        let unfinished = e.file_name().to_string_lossy().starts_with(&prefix)
            && meta.is_file()
            && meta.permissions().mode() & 0o777 == 0o600
            && meta
                .modified()
                .ok()
                .and_then(|m| m.elapsed().ok())
                .is_some_and(|age| age >= timeout);
        if unfinished && std::fs::remove_file(e.path()).is_ok() {
            removed += 1;
        }
    }
    removed
}

/// Removes this domain's shared memory that a killed creator left unfinished, which
/// would hang or fail the node's creation
/// ([`services::remove_unfinished_shared_memory`]).
fn remove_unfinished_shared_memory(config: &Config) -> usize {
    let removed = services::remove_unfinished_shared_memory(
        std::path::Path::new(services::SHM_DIR),
        &config.global.prefix.to_string(),
        config.global.creation_timeout,
    );
    if removed > 0 {
        tracing::warn!(
            "removed {removed} unfinished iceoryx2 shared-memory segments left by a process \
             killed while creating them"
        );
    }
    removed
}

/// `full` as an iceoryx2 service name.
fn service_name(full: &str) -> Result<ServiceName, IpcError> {
    ServiceName::new(full).map_err(|source| IpcError::ServiceName {
        service: full.to_owned(),
        source,
    })
}

/// iceoryx2's root directory, where its nodes' and services' files live; the claim's
/// lock files go there too.
pub fn root_dir() -> std::path::PathBuf {
    let config = Config::default();
    std::path::PathBuf::from(config.global.root_path().to_string())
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
        let mut config = Config::default();
        if !domain.is_empty() {
            config.global.prefix =
                FileName::new(format!("{domain}_").as_bytes()).map_err(|source| {
                    IpcError::Domain {
                        domain: domain.to_owned(),
                        source,
                    }
                })?;
        }
        let node_name = NodeName::new(name).map_err(|source| IpcError::NodeName {
            name: name.to_owned(),
            source,
        })?;
        remove_unfinished_shared_memory(&config);
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|source| IpcError::Node {
                name: name.to_owned(),
                source,
            })?;
        Ok(Self {
            node,
            prefix: prefix.to_owned(),
        })
    }

    /// Removes the resources of nodes of this domain whose process died (a crashed
    /// daemon or driver), and returns how many are gone now and how many remain.
    ///
    /// iceoryx2 counts a node as cleaned when its clean-up returned, even if the node
    /// was killed before it had written its details and nothing was removed: every
    /// start logged "removed the resources of 3 dead nodes" for the same three nodes
    /// (issue 11 item 15). So the count here is of dead nodes listed before and after;
    /// what iceoryx2 leaves of a dead node (its details, its monitor files) is removed
    /// file by file, only under iceoryx2's root and with this domain's prefix.
    pub fn cleanup_dead_nodes(&self) -> (u64, u64) {
        let config = self.node.config();
        let empty = remove_empty_node_dirs(
            std::path::Path::new(&config.global.node_dir().to_string()),
            config.global.creation_timeout.max(EMPTY_NODE_DIR_AGE),
        );
        if empty > 0 {
            tracing::info!(
                "removed {empty} empty iceoryx2 node directories left by processes killed \
                 while they created their node"
            );
        }
        let before = self.dead_nodes();
        if before.is_empty() {
            return (0, 0);
        }
        let _ = self.node.try_cleanup_dead_nodes();
        for id in self.dead_nodes() {
            remove_node_files(self.node.config(), id);
        }
        let after = self.dead_nodes().len() as u64;
        let before = before.len() as u64;
        (before.saturating_sub(after), after)
    }

    /// The ids of the dead nodes of this domain.
    fn dead_nodes(&self) -> Vec<u128> {
        let mut dead = Vec::new();
        let _ = Node::<ipc::Service>::list(self.node.config(), |state| {
            if let NodeState::Dead(view) = &state {
                dead.push(view.id().value());
            }
            CallbackProgression::Continue
        });
        dead
    }

    /// Opens or creates every service under the prefix and keeps them open for as long
    /// as the returned value lives. A service that iceoryx2 finds hanging in creation
    /// (its creator was killed half-way, iceoryx2's `HangsInCreation`: it stays so
    /// forever and blocks every later opener) is removed and created again. Call it
    /// only while holding the [`claim::Claim`]: nobody else can then be creating these
    /// services, and nobody can use a half-created one, so removing it takes nothing
    /// from anyone.
    pub fn open_services(&self) -> Result<OpenServices, IpcError> {
        Ok(OpenServices {
            _force: self.repairing(services::FORCE, MessagingPattern::PublishSubscribe, || {
                self.service::<ForceSample>(services::FORCE, services::FORCE_QOS)
            })?,
            _obstacles: self.repairing(
                services::OBSTACLES,
                MessagingPattern::PublishSubscribe,
                || self.service::<ObstacleSet>(services::OBSTACLES, services::OBSTACLES_QOS),
            )?,
            _map: self.repairing(services::MAP, MessagingPattern::PublishSubscribe, || {
                self.service::<MapSample>(services::MAP, services::MAP_QOS)
            })?,
            _stats: self.repairing(services::STATS, MessagingPattern::PublishSubscribe, || {
                self.service::<LoopStats>(services::STATS, services::STATS_QOS)
            })?,
            _twist: self.repairing(services::TWIST, MessagingPattern::PublishSubscribe, || {
                self.service::<TwistSample>(services::TWIST, services::TWIST_QOS)
            })?,
            _twist_event: self.repairing(services::TWIST, MessagingPattern::Event, || {
                self.event(services::TWIST, services::TWIST_QOS)
            })?,
            _command: self.repairing(
                services::COMMAND,
                MessagingPattern::PublishSubscribe,
                || self.service::<TwistSample>(services::COMMAND, services::COMMAND_QOS),
            )?,
            _command_event: self.repairing(services::COMMAND, MessagingPattern::Event, || {
                self.event(services::COMMAND, services::COMMAND_QOS)
            })?,
        })
    }

    /// Runs `open`; when it finds the service hanging in creation, removes the
    /// half-created service `which` of `pattern` and runs it once more.
    fn repairing<R>(
        &self,
        which: &str,
        pattern: MessagingPattern,
        mut open: impl FnMut() -> Result<R, IpcError>,
    ) -> Result<R, IpcError> {
        match open() {
            Err(e) if e.hangs_in_creation() => {
                let full = services::name(&self.prefix, which);
                let name = service_name(&full)?;
                // SAFETY: iceoryx2's contract is that no other process uses the
                // service. A half-created service cannot be opened by anyone, and the
                // claim keeps any other daemon out (see `open_services`).
                let removed = unsafe { self.node.force_remove_service(&name, pattern) };
                // iceoryx2 cannot read a static config that was never finished, so it
                // may remove nothing: then the unfinished files go by hand.
                let files = remove_unfinished_static_configs(self.node.config());
                tracing::warn!(
                    "{full} ({pattern:?}) was left half-created by a process that died while \
                     creating it; removed it (iceoryx2: {removed:?}, {files} unfinished \
                     static configs) and creating it again"
                );
                open()
            }
            other => other,
        }
    }

    fn service<T: Debug + ZeroCopySend + 'static>(
        &self,
        which: &str,
        qos: Qos,
    ) -> Result<(String, PortFactory<ipc::Service, T, ()>), IpcError> {
        let full = services::name(&self.prefix, which);
        let name = service_name(&full)?;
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
            .map_err(|source| IpcError::Service {
                service: full.clone(),
                source,
            })?;
        Ok((full, factory))
    }

    fn publisher<T: Debug + ZeroCopySend + 'static>(
        &self,
        which: &str,
        qos: Qos,
    ) -> Result<Pub<T>, IpcError> {
        let (service, factory) = self.service::<T>(which, qos)?;
        publisher_of(service, &factory)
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
            .map_err(|source| IpcError::Subscriber { service, source })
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

    /// The publisher of `<prefix>/map`.
    pub fn map_publisher(&self) -> Result<MapOut, IpcError> {
        let (name, service) = self.service::<MapSample>(services::MAP, services::MAP_QOS)?;
        Ok(MapOut {
            publisher: publisher_of(name, &service)?,
            service,
        })
    }

    /// A subscriber of `<prefix>/map`.
    pub fn map_subscriber(&self) -> Result<Sub<MapSample>, IpcError> {
        self.subscriber(services::MAP, services::MAP_QOS)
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

    /// The event service `which` beside the publish-subscribe service of that name,
    /// its notifiers and listeners bounded by `q`'s publishers and subscribers.
    fn event(&self, which: &str, q: Qos) -> Result<(String, EventFactory), IpcError> {
        let full = services::name(&self.prefix, which);
        let name = service_name(&full)?;
        let factory = self
            .node
            .service_builder(&name)
            .event()
            .max_notifiers(q.publishers)
            .max_listeners(q.subscribers)
            .max_nodes(q.nodes)
            .open_or_create()
            .map_err(|source| IpcError::Event {
                service: full.clone(),
                source,
            })?;
        Ok((full, factory))
    }

    /// The publishing side of the twist service `which` (`twist` or `command`):
    /// publisher and notifier.
    fn twist_out_of(&self, which: &str, qos: Qos) -> Result<TwistOut, IpcError> {
        let publisher = self.publisher(which, qos)?;
        let (service, event) = self.event(which, qos)?;
        let notifier = event
            .notifier_builder()
            .create()
            .map_err(|source| IpcError::Notifier { service, source })?;
        Ok(TwistOut {
            publisher,
            notifier,
        })
    }

    /// The reading side of the twist service `which` (`twist` or `command`):
    /// subscriber and listener.
    fn twist_in_of(&self, which: &str, qos: Qos) -> Result<TwistIn, IpcError> {
        let (name, factory) = self.service::<TwistSample>(which, qos)?;
        let subscriber =
            factory
                .subscriber_builder()
                .create()
                .map_err(|source| IpcError::Subscriber {
                    service: name,
                    source,
                })?;
        let (service, event) = self.event(which, qos)?;
        let listener = event
            .listener_builder()
            .create()
            .map_err(|source| IpcError::Listener { service, source })?;
        Ok(TwistIn {
            subscriber,
            listener,
            service: factory,
        })
    }

    /// The base controller's side of `<prefix>/twist`: publisher and notifier.
    pub fn twist_out(&self) -> Result<TwistOut, IpcError> {
        self.twist_out_of(services::TWIST, services::TWIST_QOS)
    }

    /// The daemon's side of `<prefix>/twist`: subscriber and listener.
    pub fn twist_in(&self) -> Result<TwistIn, IpcError> {
        self.twist_in_of(services::TWIST, services::TWIST_QOS)
    }

    /// The operator's side of `<prefix>/command` (the intended twist): publisher, and
    /// the notifier of the event service of the same name. Readers also find a
    /// command published without a notification, within their fallback.
    pub fn command_out(&self) -> Result<TwistOut, IpcError> {
        self.twist_out_of(services::COMMAND, services::COMMAND_QOS)
    }

    /// The daemon's side of `<prefix>/command`: subscriber and listener.
    pub fn command_in(&self) -> Result<TwistIn, IpcError> {
        self.twist_in_of(services::COMMAND, services::COMMAND_QOS)
    }

    /// A subscriber of `<prefix>/command`.
    pub fn command_subscriber(&self) -> Result<Sub<TwistSample>, IpcError> {
        self.subscriber(services::COMMAND, services::COMMAND_QOS)
    }

    /// A subscriber of `<prefix>/twist`.
    pub fn twist_subscriber(&self) -> Result<Sub<TwistSample>, IpcError> {
        self.subscriber(services::TWIST, services::TWIST_QOS)
    }
}

/// A publisher of the service `factory` opened, named `service` in its errors.
fn publisher_of<T: Debug + ZeroCopySend + 'static>(
    service: String,
    factory: &PortFactory<ipc::Service, T, ()>,
) -> Result<Pub<T>, IpcError> {
    factory
        .publisher_builder()
        .create()
        .map_err(|source| IpcError::Publisher { service, source })
}

/// Publishes one sample by value: loans shared memory, writes it in place, sends; the
/// sample goes to every connected subscriber. No system call; iceoryx2 0.10's loan
/// allocates one small reference count on the heap (SPEC §8.3 exempts the publish;
/// the haptic loop's thread recycles it, [`crate::rt::heap`]).
pub fn publish<T: Debug + ZeroCopySend + Copy>(
    publisher: &Pub<T>,
    value: T,
) -> Result<(), IpcError> {
    let sample = publisher.loan_uninit().map_err(IpcError::Loan)?;
    sample
        .write_payload(value)
        .send()
        .map(|_| ())
        .map_err(IpcError::Send)
}

/// The newest sample waiting on a subscriber, if any; older ones are consumed.
pub fn receive_newest<T: Debug + ZeroCopySend + Copy>(
    subscriber: &Sub<T>,
) -> Result<Option<T>, IpcError> {
    let mut newest = None;
    while let Some(sample) = subscriber.receive().map_err(IpcError::Receive)? {
        newest = Some(*sample);
    }
    Ok(newest)
}

#[cfg(test)]
mod tests {
    use super::remove_empty_node_dirs;
    use std::time::{Duration, SystemTime};

    #[test]
    fn a_twist_reader_waits_long_only_while_no_one_publishes() {
        // A domain of this test's own, removed at the end.
        struct Domain(String);
        impl Drop for Domain {
            fn drop(&mut self) {
                super::remove_domain(&self.0);
            }
        }
        let domain = Domain(format!("twistidle{}", std::process::id()));
        let ipc = super::Ipc::open(&format!("{}/hapticd", domain.0), &domain.0, "twist-idle")
            .expect("node");
        let input = ipc.command_in().expect("reader");
        let fallback = Duration::from_millis(5);
        assert_eq!(input.publishers(), 0);
        assert_eq!(input.wait_for(fallback), super::IDLE_WAIT);
        assert_eq!(
            input.wait_for(Duration::from_secs(1)),
            Duration::from_secs(1)
        );
        let out = ipc.command_out().expect("publisher");
        assert_eq!(input.publishers(), 1);
        assert_eq!(input.wait_for(fallback), fallback);
        // Published without a notification: found when the (short) wait ends.
        let twist = ipc_types::twist::TwistSample {
            vx_mps: 0.3,
            ..Default::default()
        };
        super::publish(&out.publisher, twist).expect("published");
        let (got, notified) = input.wait(fallback).expect("waited");
        assert_eq!((got.map(|t| t.vx_mps), notified), (Some(0.3), false));
        drop(out);
        assert_eq!(input.publishers(), 0);
    }

    /// Sets a path's modification time `ago` in the past.
    fn age(path: &std::path::Path, ago: Duration) {
        let t = SystemTime::now() - ago;
        std::fs::File::open(path)
            .and_then(|f| f.set_modified(t))
            .expect("set the time");
    }

    #[test]
    fn only_old_empty_node_directories_are_removed() {
        let root = std::env::temp_dir().join(format!("hapticd-nodes-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let dir = |name: &str| {
            let d = root.join(name);
            std::fs::create_dir_all(&d).expect("mkdir");
            d
        };
        let old_empty = dir("1001");
        let new_empty = dir("1002");
        let old_full = dir("1003");
        std::fs::write(old_full.join("iox2_node.details"), b"x").expect("write");
        let file = root.join("iox2_1004.node_monitor");
        std::fs::write(&file, b"").expect("write");
        let hour = Duration::from_secs(3600);
        for p in [&old_empty, &old_full, &file] {
            age(p, hour);
        }
        assert_eq!(remove_empty_node_dirs(&root, Duration::from_secs(60)), 1);
        assert!(!old_empty.exists());
        assert!(new_empty.exists(), "a node still being created is kept");
        assert!(old_full.join("iox2_node.details").exists());
        assert!(file.exists(), "only directories are removed");
        let _ = std::fs::remove_dir_all(&root);
    }
}
