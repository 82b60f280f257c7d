//! The iceoryx2 adapter: the only module that opens nodes, services, ports and WaitSets.
//! Everything above it speaks in [`crate::protocol`] types and never sees iceoryx2.
//!
//! - [`RunNamespace`]: one run's prefix, root path and config file, and removal of its files.
//! - [`Bus`]: a process's node and the run's four services, opened with
//!   [`protocol::service_settings`] by one function, so every process agrees.
//! - [`Outlet`] / [`Inlet`]: a publisher with the notifier of the paired event service, and a
//!   subscriber with its listener. Senders notify after every send; receivers sleep in
//!   [`run_loop`] until a listener fires, a tick is due or a timeout passes, and then drain.
//! - Dead-node detection and cleanup ([`Bus::cleanup_dead_nodes`]).
//!
//! Generic over the iceoryx2 service kind so that unit tests run on `local::Service` in one
//! process; the binaries use [`Ipc`].

mod namespace;

use std::fmt::Debug;
use std::time::Duration;

use iceoryx2::node::{NodeState, NodeView};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::port::{LoanError, SendError};
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event as event_factory, publish_subscribe};
use iceoryx2::waitset::WaitSetRunResult;

use crate::protocol::{
    self, BodyPose, PathHeader, RunShape, StatusMessage, Topic, WheelCommand, WireCell, WorldHeader,
};

/// The iceoryx2 config a [`RunNamespace`] loads; opaque to the layers above.
pub use iceoryx2::config::Config;
pub use iceoryx2::service::ipc::Service as Ipc;
pub use iceoryx2::service::local::Service as Local;
pub use namespace::{RunNamespace, DEFAULT_RUN_BASE};

/// Every failure of the bus, with what was being done.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    #[error("`{name}` is not a run name (1 to 64 of A-Z a-z 0-9 _ -)")]
    BadRunName { name: String },
    #[error("{}: cannot prepare the run directory: {source}", path.display())]
    RunDir {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    #[error("{}: cannot load the iceoryx2 config: {reason}", path.display())]
    Config {
        path: std::path::PathBuf,
        reason: String,
    },
    #[error("cannot create the iceoryx2 node `{name}`: {reason}")]
    Node { name: String, reason: String },
    #[error("cannot open the `{service}` service: {reason}")]
    Service {
        service: &'static str,
        reason: String,
    },
    #[error("cannot create a {port} port on `{service}`: {reason}")]
    Port {
        service: &'static str,
        port: &'static str,
        reason: String,
    },
    #[error("cannot send on `{service}`: {reason}")]
    Send {
        service: &'static str,
        reason: String,
    },
    #[error("cannot receive on `{service}`: {reason}")]
    Receive {
        service: &'static str,
        reason: String,
    },
    #[error("cannot wait for events: {reason}")]
    Wait { reason: String },
}

/// The event id that the paired event services send when iceoryx2 cleans up a dead node.
pub const DEAD_NODE_EVENT: usize = 7;

type PubSub<S, P, H> = publish_subscribe::PortFactory<S, P, H>;

/// One process's presence on the run's bus.
pub struct Bus<S: iceoryx2::service::Service> {
    node: Node<S>,
    shape: RunShape,
    paths: PubSub<S, [WireCell], PathHeader>,
    world: PubSub<S, [BodyPose], WorldHeader>,
    wheels: PubSub<S, WheelCommand, ()>,
    status: PubSub<S, StatusMessage, ()>,
    events: [event_factory::PortFactory<S>; 4],
}

fn reason(e: impl Debug) -> String {
    format!("{e:?}")
}

/// The one function that sets up a pub/sub service's builder; every process uses it with the
/// settings of [`protocol::service_settings`], so the services are opened identically
/// everywhere.
fn configure<S, P, H>(
    builder: iceoryx2::service::builder::publish_subscribe::Builder<P, H, S>,
    topic: Topic,
    shape: RunShape,
) -> iceoryx2::service::builder::publish_subscribe::Builder<P, H, S>
where
    S: iceoryx2::service::Service,
    P: Debug + IceoryxSend + ?Sized + 'static,
    H: Debug + ZeroCopySend + 'static,
{
    let s = protocol::service_settings(topic, shape);
    builder
        .max_publishers(s.max_publishers)
        .max_subscribers(s.max_subscribers)
        .max_nodes(s.max_nodes)
        .history_size(s.history)
        .subscriber_max_buffer_size(s.buffer)
        .subscriber_max_borrowed_samples(1)
        .enable_safe_overflow(true)
}

fn service_name(topic: Topic) -> Result<ServiceName, BusError> {
    ServiceName::new(topic.service_name()).map_err(|e| BusError::Service {
        service: topic.service_name(),
        reason: reason(e),
    })
}

fn open_error(topic: Topic) -> impl Fn(&dyn Debug) -> BusError {
    move |e| BusError::Service {
        service: topic.service_name(),
        reason: format!("{e:?}"),
    }
}

/// Opens (or creates) a pub/sub service of fixed-size messages.
fn open_fixed<S, T>(
    node: &Node<S>,
    topic: Topic,
    shape: RunShape,
) -> Result<PubSub<S, T, ()>, BusError>
where
    S: iceoryx2::service::Service,
    T: Debug + ZeroCopySend + 'static,
{
    let builder = node
        .service_builder(&service_name(topic)?)
        .publish_subscribe::<T>();
    configure(builder, topic, shape)
        .open_or_create()
        .map_err(|e| open_error(topic)(&e))
}

/// Opens (or creates) a pub/sub service of a header and a slice.
fn open_slice<S, E, H>(
    node: &Node<S>,
    topic: Topic,
    shape: RunShape,
) -> Result<PubSub<S, [E], H>, BusError>
where
    S: iceoryx2::service::Service,
    E: Debug + ZeroCopySend + 'static,
    H: Debug + ZeroCopySend + 'static,
{
    let builder = node
        .service_builder(&service_name(topic)?)
        .publish_subscribe::<[E]>()
        .user_header::<H>();
    configure(builder, topic, shape)
        .open_or_create()
        .map_err(|e| open_error(topic)(&e))
}

/// The event service beside a pub/sub service, same name and limits.
fn open_event<S: iceoryx2::service::Service>(
    node: &Node<S>,
    topic: Topic,
    shape: RunShape,
) -> Result<event_factory::PortFactory<S>, BusError> {
    let s = protocol::service_settings(topic, shape);
    node.service_builder(&service_name(topic)?)
        .event()
        .max_notifiers(s.max_publishers)
        .max_listeners(s.max_subscribers)
        .max_nodes(s.max_nodes)
        .notifier_dead_event(EventId::new(DEAD_NODE_EVENT))
        .open_or_create()
        .map_err(|e| open_error(topic)(&e))
}

/// A subscriber of `service`, without a listener.
fn reader<S, P, H>(service: &PubSub<S, P, H>, topic: Topic) -> Result<Reader<S, P, H>, BusError>
where
    S: iceoryx2::service::Service,
    P: Debug + IceoryxSend + ?Sized + 'static,
    H: Debug + ZeroCopySend + 'static,
{
    Ok(Reader {
        topic,
        subscriber: service
            .subscriber_builder()
            .create()
            .map_err(|e| port_error(topic, "subscriber", e))?,
    })
}

impl<S: iceoryx2::service::Service> Bus<S> {
    /// Creates the node `node_name` with `config` and opens the run's services. `departing`
    /// is how many publishers may leave with samples this node has not read yet, and keep
    /// them readable ([`protocol::expired_connections`]).
    pub fn join(
        config: &Config,
        node_name: &str,
        shape: RunShape,
        departing: usize,
    ) -> Result<Self, BusError> {
        let node_error = |e: String| BusError::Node {
            name: node_name.to_string(),
            reason: e,
        };
        let name = NodeName::new(node_name).map_err(|e| node_error(reason(e)))?;
        let mut config = config.clone();
        config
            .defaults
            .publish_subscribe
            .subscriber_expired_connection_buffer = departing;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            .create::<S>()
            .map_err(|e| node_error(reason(e)))?;
        let events = [
            open_event(&node, Topic::Paths, shape)?,
            open_event(&node, Topic::World, shape)?,
            open_event(&node, Topic::Wheels, shape)?,
            open_event(&node, Topic::Status, shape)?,
        ];
        Ok(Self {
            paths: open_slice(&node, Topic::Paths, shape)?,
            world: open_slice(&node, Topic::World, shape)?,
            wheels: open_fixed(&node, Topic::Wheels, shape)?,
            status: open_fixed(&node, Topic::Status, shape)?,
            events,
            node,
            shape,
        })
    }

    pub fn shape(&self) -> RunShape {
        self.shape
    }

    fn event(&self, topic: Topic) -> &event_factory::PortFactory<S> {
        let i = Topic::ALL.iter().position(|t| *t == topic).unwrap_or(0);
        &self.events[i]
    }

    fn notifier(&self, topic: Topic) -> Result<Notifier<S>, BusError> {
        self.event(topic)
            .notifier_builder()
            .create()
            .map_err(|e| port_error(topic, "notifier", e))
    }

    fn listener(&self, topic: Topic) -> Result<Listener<S>, BusError> {
        self.event(topic)
            .listener_builder()
            .create()
            .map_err(|e| port_error(topic, "listener", e))
    }

    /// A subscriber of `service` with the listener of its event service.
    fn inlet<P, H>(
        &self,
        service: &PubSub<S, P, H>,
        topic: Topic,
    ) -> Result<Inlet<S, P, H>, BusError>
    where
        P: Debug + IceoryxSend + ?Sized + 'static,
        H: Debug + ZeroCopySend + 'static,
    {
        Ok(Inlet {
            reader: reader(service, topic)?,
            listener: self.listener(topic)?,
        })
    }

    /// A publisher of paths; each sample holds up to `shape.max_path_len` cells.
    pub fn path_outlet(&self) -> Result<Outlet<S, [WireCell], PathHeader>, BusError> {
        let publisher = self
            .paths
            .publisher_builder()
            .initial_max_slice_len(self.shape.max_path_len)
            .allocation_strategy(AllocationStrategy::Static)
            .create()
            .map_err(|e| port_error(Topic::Paths, "publisher", e))?;
        Ok(Outlet {
            topic: Topic::Paths,
            publisher,
            notifier: Some(self.notifier(Topic::Paths)?),
        })
    }

    pub fn path_inlet(&self) -> Result<Inlet<S, [WireCell], PathHeader>, BusError> {
        self.inlet(&self.paths, Topic::Paths)
    }

    /// The world publisher (the simulator's); each sample holds one pose per robot.
    pub fn world_outlet(&self) -> Result<Outlet<S, [BodyPose], WorldHeader>, BusError> {
        let publisher = self
            .world
            .publisher_builder()
            .initial_max_slice_len(self.shape.robots.max(1))
            .allocation_strategy(AllocationStrategy::Static)
            .create()
            .map_err(|e| port_error(Topic::World, "publisher", e))?;
        Ok(Outlet {
            topic: Topic::World,
            publisher,
            notifier: Some(self.notifier(Topic::World)?),
        })
    }

    pub fn world_inlet(&self) -> Result<Inlet<S, [BodyPose], WorldHeader>, BusError> {
        self.inlet(&self.world, Topic::World)
    }

    pub fn wheels_outlet(&self) -> Result<Outlet<S, WheelCommand, ()>, BusError> {
        Ok(Outlet {
            topic: Topic::Wheels,
            publisher: self
                .wheels
                .publisher_builder()
                .create()
                .map_err(|e| port_error(Topic::Wheels, "publisher", e))?,
            notifier: Some(self.notifier(Topic::Wheels)?),
        })
    }

    pub fn wheels_inlet(&self) -> Result<Inlet<S, WheelCommand, ()>, BusError> {
        self.inlet(&self.wheels, Topic::Wheels)
    }

    /// Statuses go out without wake-ups (see [`Bus::status_reader`]), so the outlet has no
    /// notifier: `send` and `send_quietly` are the same. Its pool holds
    /// [`STATUS_POOL_SAMPLES`] samples, not the worst case; send with
    /// [`Outlet::offer_quietly`], which tells when the pool had none free.
    pub fn status_outlet(&self) -> Result<Outlet<S, StatusMessage, ()>, BusError> {
        Ok(Outlet {
            topic: Topic::Status,
            publisher: self
                .status
                .publisher_builder()
                .override_sample_preallocation(|_| STATUS_POOL_SAMPLES)
                .create()
                .map_err(|e| port_error(Topic::Status, "publisher", e))?,
            notifier: None,
        })
    }

    /// Statuses, without wake-ups: every process takes them in on passes that something else
    /// causes (its ticks, world samples, doorbells), and statuses go out quietly. A listener
    /// on the status service would cost every sender a system call per status: with one in
    /// every robot, 256 robots made hundreds of thousands a second that nobody slept on.
    pub fn status_reader(&self) -> Result<Reader<S, StatusMessage, ()>, BusError> {
        reader(&self.status, Topic::Status)
    }

    /// Robot `robot`'s doorbell service. Only its own robot creates it (`create`); the others
    /// only open it, and get `None` while it does not exist yet: a process killed in the
    /// middle of creating a service leaves it "hanging in creation" for good, so a robot
    /// that creates others' doorbells and dies at the wrong moment would make their owners
    /// unable to start.
    fn doorbell_factory(
        &self,
        robot: usize,
        create: bool,
    ) -> Result<Option<event_factory::PortFactory<S>>, BusError> {
        let service = "fleet/doorbell";
        let name =
            ServiceName::new(&format!("{service}/{robot}")).map_err(|e| BusError::Service {
                service,
                reason: reason(e),
            })?;
        let n = self.shape.robots + protocol::EXTRA_NODES;
        let builder = self
            .node
            .service_builder(&name)
            .event()
            .max_notifiers(n)
            .max_listeners(protocol::EXTRA_NODES)
            .max_nodes(n);
        let failed = |e: &dyn Debug| BusError::Service {
            service,
            reason: reason(e),
        };
        if create {
            return builder.open_or_create().map(Some).map_err(|e| failed(&e));
        }
        match builder.open() {
            Ok(factory) => Ok(Some(factory)),
            Err(iceoryx2::service::builder::event::EventOpenError::DoesNotExist) => Ok(None),
            Err(e) => Err(failed(&e)),
        }
    }

    /// The listener of robot `robot`'s own doorbell (an event service of its own), which the
    /// robot before it in the order rings after publishing its path: waking only the next
    /// planner instead of every robot keeps each hop of the planning chain to one wake-up.
    pub fn doorbell_listener(&self, robot: usize) -> Result<Listener<S>, BusError> {
        self.doorbell_factory(robot, true)?
            .expect("created")
            .listener_builder()
            .create()
            .map_err(|e| port_error(Topic::Paths, "doorbell listener", e))
    }

    /// A bell that rings robot `robot`'s doorbell; `None` while that robot's process has not
    /// created its doorbell yet.
    pub fn doorbell(&self, robot: usize) -> Result<Option<Bell<S>>, BusError> {
        let Some(factory) = self.doorbell_factory(robot, false)? else {
            return Ok(None);
        };
        Ok(Some(Bell {
            notifier: factory
                .notifier_builder()
                .create()
                .map_err(|e| port_error(Topic::Paths, "doorbell notifier", e))?,
        }))
    }

    /// Finds the nodes of this run whose processes died, removes what they left behind (which
    /// wakes every listener of the paired event services with [`DEAD_NODE_EVENT`]), and
    /// returns their node names. Listing is not free (~16 ms for 128 nodes), so one process
    /// (the supervisor) calls it, not every robot on every tick.
    pub fn cleanup_dead_nodes(&self) -> Vec<String> {
        self.node_census().dead
    }

    /// The names of the run's live nodes, and of its dead ones (whose leftovers it removes,
    /// as [`Bus::cleanup_dead_nodes`]). A process that was alive and is in neither list has
    /// died and was cleaned up by someone else (creating a node removes dead nodes' files).
    pub fn node_census(&self) -> NodeCensus {
        let mut census = NodeCensus::default();
        let _ = Node::<S>::list(self.node.config(), |state| {
            match state {
                NodeState::Alive(view) => {
                    if let Some(d) = view.details() {
                        census.alive.push(d.name().to_string());
                    }
                }
                NodeState::Dead(view) => {
                    let name = view
                        .details()
                        .as_ref()
                        .map(|d| d.name().to_string())
                        .unwrap_or_default();
                    if view.try_remove_stale_resources().is_ok() {
                        census.dead.push(name);
                    }
                }
                _ => {}
            }
            CallbackProgression::Continue
        });
        census
    }
}

/// What [`Bus::node_census`] found.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct NodeCensus {
    pub alive: Vec<String>,
    pub dead: Vec<String>,
}

fn port_error(topic: Topic, port: &'static str, e: impl Debug) -> BusError {
    BusError::Port {
        service: topic.service_name(),
        port,
        reason: reason(e),
    }
}

/// A publisher and the notifier that wakes the receivers after each send.
pub struct Outlet<
    S: iceoryx2::service::Service,
    P: Debug + IceoryxSend + ?Sized + 'static,
    H: Debug + ZeroCopySend,
> {
    topic: Topic,
    publisher: Publisher<S, P, H>,
    /// `None` for statuses, which wake nobody (see [`Bus::status_reader`]): a notifier keeps a
    /// slot (~1.2 KiB of heap) for every possible listener, 160 KiB per robot process at 128
    /// robots for listeners that never exist.
    notifier: Option<Notifier<S>>,
}

impl<S, P, H> Outlet<S, P, H>
where
    S: iceoryx2::service::Service,
    P: Debug + IceoryxSend + ?Sized + 'static,
    H: Debug + ZeroCopySend + 'static,
{
    /// Connects subscribers that joined since the last call and delivers them this
    /// publisher's history. Long-lived publishers call it every cycle: without it a late
    /// joiner gets nothing until the next send.
    pub fn update_connections(&self) -> Result<(), BusError> {
        self.publisher
            .update_connections()
            .map_err(|e| self.send_error(e))
    }

    fn send_error(&self, e: impl Debug) -> BusError {
        BusError::Send {
            service: self.topic.service_name(),
            reason: reason(e),
        }
    }

    /// Wakes every receiver.
    pub fn wake_all(&self) -> Result<(), BusError> {
        self.notify()
    }

    fn notify(&self) -> Result<(), BusError> {
        match &self.notifier {
            Some(notifier) => notifier
                .notify()
                .map(|_| ())
                .map_err(|e| self.send_error(e)),
            None => Ok(()),
        }
    }
}

impl<S, T> Outlet<S, T, ()>
where
    S: iceoryx2::service::Service,
    T: Debug + ZeroCopySend + Copy + 'static,
{
    /// Sends one fixed-size message and wakes the receivers.
    pub fn send(&self, value: T) -> Result<(), BusError> {
        self.send_quietly(value)?;
        self.notify()
    }

    /// Sends without waking the receivers: they take it in when they next wake.
    pub fn send_quietly(&self, value: T) -> Result<(), BusError> {
        self.publisher
            .send_copy(value)
            .map(|_| ())
            .map_err(|e| self.send_error(e))
    }

    /// Like [`Outlet::send_quietly`], for a message that the sender's next one supersedes:
    /// `Ok(false)` when the publisher's pool has no sample free (every one still in
    /// readers' hands), and the caller sends again later.
    pub fn offer_quietly(&self, value: T) -> Result<bool, BusError> {
        match self.publisher.send_copy(value) {
            Ok(_) => Ok(true),
            Err(SendError::LoanError(LoanError::OutOfMemory)) => Ok(false),
            Err(e) => Err(self.send_error(e)),
        }
    }
}

impl<S, E, H> Outlet<S, [E], H>
where
    S: iceoryx2::service::Service,
    E: Debug + ZeroCopySend + Copy + 'static,
    H: Debug + ZeroCopySend + Copy + Default + 'static,
{
    /// Sends `header` and `items` as one sample and wakes the receivers. Fails when `items` is
    /// longer than the outlet's slice limit.
    pub fn send_slice(&self, header: H, items: &[E]) -> Result<(), BusError> {
        self.send_slice_quietly(header, items)?;
        self.notify()
    }

    /// Sends without waking the receivers (the caller wakes whom it must, see
    /// [`Bus::doorbell`] and [`Outlet::wake_all`]).
    pub fn send_slice_quietly(&self, header: H, items: &[E]) -> Result<(), BusError> {
        let mut sample = self
            .publisher
            .loan_slice_uninit(items.len())
            .map_err(|e| self.send_error(e))?;
        *sample.user_header_mut() = header;
        sample
            .write_from_slice(items)
            .send()
            .map_err(|e| self.send_error(e))?;
        Ok(())
    }
}

/// Samples in the pool of a status publisher. iceoryx2 preallocates for the worst case, a
/// sample in every reader's queue and one in its hands (2 × (N + 8) + 3: 531 samples, 13
/// pages, with 256 robots), and every reader then maps each of those pages that the
/// publisher has touched. A status supersedes the one before it, so every reader's
/// queue (one deep) and the history hold the newest one; others live only while a reader
/// copies one out, or until the publisher takes back what a departed reader held. With 16
/// the pool, its header and its free list fit in one page, and a reader maps one page of
/// each robot's statuses instead of two or three.
pub const STATUS_POOL_SAMPLES: usize = 16;

/// Rings one robot's doorbell.
pub struct Bell<S: iceoryx2::service::Service> {
    notifier: Notifier<S>,
}

impl<S: iceoryx2::service::Service> Bell<S> {
    pub fn ring(&self) -> Result<(), BusError> {
        self.notifier
            .notify()
            .map(|_| ())
            .map_err(|e| BusError::Send {
                service: "fleet/doorbell",
                reason: reason(e),
            })
    }
}

/// A subscriber alone: a process that reads a service on its own schedule and is never woken
/// by it. Every publisher's notifier rings each listener of its event service, one system
/// call per listener, so a listener nobody sleeps on costs every sender.
pub struct Reader<
    S: iceoryx2::service::Service,
    P: Debug + IceoryxSend + ?Sized + 'static,
    H: Debug + ZeroCopySend,
> {
    topic: Topic,
    subscriber: Subscriber<S, P, H>,
}

/// A subscriber and the listener of the paired event service: a [`Reader`] that can sleep
/// until a publisher signals new data (it dereferences to the reader for the draining).
pub struct Inlet<
    S: iceoryx2::service::Service,
    P: Debug + IceoryxSend + ?Sized + 'static,
    H: Debug + ZeroCopySend,
> {
    reader: Reader<S, P, H>,
    listener: Listener<S>,
}

impl<S, P, H> Inlet<S, P, H>
where
    S: iceoryx2::service::Service,
    P: Debug + IceoryxSend + ?Sized + 'static,
    H: Debug + ZeroCopySend + 'static,
{
    /// The listener to sleep on (see [`run_loop`]).
    pub fn listener(&self) -> &Listener<S> {
        &self.listener
    }
}

impl<S, P, H> std::ops::Deref for Inlet<S, P, H>
where
    S: iceoryx2::service::Service,
    P: Debug + IceoryxSend + ?Sized + 'static,
    H: Debug + ZeroCopySend + 'static,
{
    type Target = Reader<S, P, H>;

    fn deref(&self) -> &Reader<S, P, H> {
        &self.reader
    }
}

impl<S, P, H> Reader<S, P, H>
where
    S: iceoryx2::service::Service,
    P: Debug + IceoryxSend + ?Sized + 'static,
    H: Debug + ZeroCopySend + 'static,
{
    fn receive_error(&self, e: impl Debug) -> BusError {
        BusError::Receive {
            service: self.topic.service_name(),
            reason: reason(e),
        }
    }

    /// Connects to publishers that joined since the last call, mapping their data segments,
    /// without taking anything off the queue. Receiving does it too; a process that leaves
    /// its samples queued for a while calls it so that the connecting (hundreds of shared
    /// memory opens with hundreds of robots) is not all left to the moment it drains.
    pub fn update_connections(&self) -> Result<(), BusError> {
        self.subscriber
            .update_connections()
            .map_err(|e| self.receive_error(e))
    }
}

impl<S, T> Reader<S, T, ()>
where
    S: iceoryx2::service::Service,
    T: Debug + ZeroCopySend + Copy + 'static,
{
    /// Hands every queued message to `f`, oldest first, until the queue is empty.
    /// Notifications coalesce, so a receiver drains on every wake-up.
    pub fn drain(&self, mut f: impl FnMut(T)) -> Result<usize, BusError> {
        let mut count = 0;
        while let Some(sample) = self
            .subscriber
            .receive()
            .map_err(|e| self.receive_error(e))?
        {
            // Copied out and handed back before `f` runs, so that a publisher's pool
            // (`STATUS_POOL_SAMPLES`) has it back at once.
            let value = *sample.payload();
            drop(sample);
            f(value);
            count += 1;
        }
        Ok(count)
    }
}

impl<S, E, H> Reader<S, [E], H>
where
    S: iceoryx2::service::Service,
    E: Debug + ZeroCopySend + Copy + 'static,
    H: Debug + ZeroCopySend + Copy + 'static,
{
    /// Hands every queued sample's header and items to `f`, oldest first.
    pub fn drain(&self, mut f: impl FnMut(&H, &[E])) -> Result<usize, BusError> {
        self.drain_with_origin(|_, h, items| f(h, items))
    }

    /// [`Reader::drain`] that also tells which publisher sent each sample (an id unique on
    /// the host), so that a receiver can stick to one source.
    pub fn drain_with_origin(&self, mut f: impl FnMut(u128, &H, &[E])) -> Result<usize, BusError> {
        let mut count = 0;
        while let Some(sample) = self
            .subscriber
            .receive()
            .map_err(|e| self.receive_error(e))?
        {
            f(
                sample.origin().value(),
                sample.user_header(),
                sample.payload(),
            );
            count += 1;
        }
        Ok(count)
    }
}

/// Why [`run_loop`] called its step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Wake {
    /// The interval given to [`run_loop`] elapsed.
    pub ticked: bool,
    /// A listener fired (data may be waiting).
    pub notified: bool,
    /// Which of the listeners given to [`run_loop`] fired: bit `i` for `listeners[i]`
    /// (the first 64).
    pub fired: u64,
}

impl Wake {
    /// Whether `listeners[index]` of [`run_loop`] fired.
    pub fn fired(&self, index: usize) -> bool {
        index < 64 && self.fired & (1 << index) != 0
    }

    fn mark_fired(&mut self, index: usize) {
        self.notified = true;
        if index < 64 {
            self.fired |= 1 << index;
        }
    }
}

/// What the step of [`run_loop`] wants next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    Continue,
    Stop,
}

/// Why [`run_loop`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopEnd {
    /// The step returned [`Flow::Stop`].
    Stopped,
    /// SIGINT or SIGTERM arrived (iceoryx2's WaitSet catches them).
    Signal,
}

/// Sleeps in a WaitSet on `listeners` (and on a timer every `interval`, if given) and calls
/// `step` after every wake-up, and at least every `idle` when nothing happens. Pending events
/// are consumed before `step` runs, so `step` must drain the inlets it cares about. Never
/// busy-waits.
pub fn run_loop<S: iceoryx2::service::Service>(
    listeners: &[&Listener<S>],
    interval: Option<Duration>,
    idle: Duration,
    mut step: impl FnMut(Wake) -> Flow,
) -> Result<LoopEnd, BusError>
where
    Listener<S>: SynchronousMultiplexing,
{
    let wait_error = |e: String| BusError::Wait { reason: e };
    let waitset = WaitSetBuilder::new()
        .create::<S>()
        .map_err(|e| wait_error(reason(e)))?;
    let mut guards = Vec::with_capacity(listeners.len());
    for l in listeners {
        guards.push(
            waitset
                .attach_notification(*l)
                .map_err(|e| wait_error(reason(e)))?,
        );
    }
    let tick = match interval {
        Some(i) => Some(
            waitset
                .attach_interval(i)
                .map_err(|e| wait_error(reason(e)))?,
        ),
        None => None,
    };
    // A WaitSet with nothing attached refuses to wait; the idle timeout still applies.
    let keepalive = match (listeners.is_empty(), &tick) {
        (true, None) => Some(
            waitset
                .attach_interval(idle)
                .map_err(|e| wait_error(reason(e)))?,
        ),
        _ => None,
    };
    loop {
        let mut wake = Wake::default();
        let result = waitset
            .wait_and_process_once_with_timeout(
                |id| {
                    if tick.as_ref().is_some_and(|t| id.has_event_from(t)) {
                        wake.ticked = true;
                    } else if let Some(i) = guards.iter().position(|g| id.has_event_from(g)) {
                        wake.mark_fired(i);
                    }
                    CallbackProgression::Continue
                },
                idle,
            )
            .map_err(|e| wait_error(reason(e)))?;
        // Any signal interrupts the wait (SIGCONT after a pause too); only SIGINT and
        // SIGTERM end the loop, which the next wait reports as a termination request.
        if result == WaitSetRunResult::TerminationRequest {
            return Ok(LoopEnd::Signal);
        }
        // Consuming the pending events counts as their listener firing too: an event that
        // arrived after the wait returned is taken here, and the step must know of it.
        for (i, l) in listeners.iter().enumerate() {
            let _ = l.try_wait(|_| wake.mark_fired(i));
        }
        if step(wake) == Flow::Stop {
            drop(keepalive);
            return Ok(LoopEnd::Stopped);
        }
    }
}

/// [`run_loop`] with a step that can fail: the loop stops at the step's first error and
/// returns it, so every process loop handles its errors in one place.
pub fn run_until_error<S: iceoryx2::service::Service, E: From<BusError>>(
    listeners: &[&Listener<S>],
    interval: Option<Duration>,
    idle: Duration,
    mut step: impl FnMut(Wake) -> Result<Flow, E>,
) -> Result<LoopEnd, E>
where
    Listener<S>: SynchronousMultiplexing,
{
    let mut failure = None;
    let end = run_loop(listeners, interval, idle, |wake| match step(wake) {
        Ok(flow) => flow,
        Err(e) => {
            failure = Some(e);
            Flow::Stop
        }
    })?;
    failure.map_or(Ok(end), Err)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::PATH_NO_PATH;

    fn config(name: &str) -> Config {
        let base = std::env::temp_dir().join("fleet-bus-unit");
        RunNamespace::in_base(&base, name)
            .unwrap()
            .config()
            .unwrap()
    }

    const SHAPE: RunShape = RunShape {
        robots: 3,
        max_path_len: 8,
    };

    #[test]
    fn a_path_sent_by_one_node_wakes_and_reaches_another() {
        let cfg = config(&format!("unit-path-{}", std::process::id()));
        let a = Bus::<Local>::join(&cfg, "robot-1", SHAPE, 4).unwrap();
        let b = Bus::<Local>::join(&cfg, "robot-2", SHAPE, 4).unwrap();
        let inlet = b.path_inlet().unwrap();
        let outlet = a.path_outlet().unwrap();
        let cells = [WireCell { x: 1, y: 1 }, WireCell { x: 2, y: 1 }];
        let header = PathHeader {
            robot: 1,
            len: 2,
            flags: PATH_NO_PATH,
            ..PathHeader::default()
        };
        outlet.send_slice(header, &cells).unwrap();
        let mut got = Vec::new();
        let end = run_loop(&[inlet.listener()], None, Duration::from_secs(5), |wake| {
            assert!(wake.notified);
            inlet.drain(|h, c| got.push((*h, c.to_vec()))).unwrap();
            Flow::Stop
        })
        .unwrap();
        assert_eq!(end, LoopEnd::Stopped);
        assert_eq!(got, vec![(header, cells.to_vec())]);
    }

    #[test]
    fn a_wake_says_which_listener_fired() {
        let cfg = config(&format!("unit-fired-{}", std::process::id()));
        let a = Bus::<Local>::join(&cfg, "robot-1", SHAPE, 4).unwrap();
        let b = Bus::<Local>::join(&cfg, "robot-2", SHAPE, 4).unwrap();
        let paths = b.path_inlet().unwrap();
        let doorbell = b.doorbell_listener(2).unwrap();
        a.doorbell(2)
            .unwrap()
            .expect("created by robot 2")
            .ring()
            .unwrap();
        let mut wakes = Vec::new();
        run_loop(
            &[paths.listener(), &doorbell],
            None,
            Duration::from_secs(5),
            |wake| {
                wakes.push(wake);
                Flow::Stop
            },
        )
        .unwrap();
        assert_eq!(wakes.len(), 1);
        assert!(wakes[0].notified);
        assert!(wakes[0].fired(1), "the doorbell fired: {:?}", wakes[0]);
        assert!(
            !wakes[0].fired(0),
            "the paths listener did not: {:?}",
            wakes[0]
        );
    }

    #[test]
    fn a_late_subscriber_gets_the_history_after_update_connections() {
        let cfg = config(&format!("unit-late-{}", std::process::id()));
        let a = Bus::<Local>::join(&cfg, "robot-1", SHAPE, 4).unwrap();
        let outlet = a.status_outlet().unwrap();
        let status = StatusMessage {
            robot: 1,
            heartbeat: 9,
            ..StatusMessage::default()
        };
        outlet.send(status).unwrap();
        let b = Bus::<Local>::join(&cfg, "robot-2", SHAPE, 4).unwrap();
        let reader = b.status_reader().unwrap();
        outlet.update_connections().unwrap();
        let mut got = Vec::new();
        reader.drain(|s| got.push(s)).unwrap();
        assert_eq!(got, vec![status]);
    }

    #[test]
    fn statuses_flow_without_a_listener_or_a_notifier() {
        let cfg = config(&format!("unit-reader-{}", std::process::id()));
        let a = Bus::<Local>::join(&cfg, "robot-1", SHAPE, 4).unwrap();
        let b = Bus::<Local>::join(&cfg, "robot-2", SHAPE, 4).unwrap();
        let listeners = |topic| a.event(topic).dynamic_config().number_of_listeners();
        let notifiers = |topic| a.event(topic).dynamic_config().number_of_notifiers();
        let reader = b.status_reader().unwrap();
        assert_eq!(listeners(Topic::Status), 0, "a reader adds no listener");
        let outlet = a.status_outlet().unwrap();
        assert_eq!(
            notifiers(Topic::Status),
            0,
            "a status outlet adds no notifier"
        );
        let status = StatusMessage {
            robot: 1,
            heartbeat: 3,
            ..StatusMessage::default()
        };
        outlet.send(status).unwrap();
        let mut got = Vec::new();
        reader.drain(|s| got.push(s)).unwrap();
        assert_eq!(got, vec![status]);
        let _inlet = b.path_inlet().unwrap();
        assert_eq!(listeners(Topic::Paths), 1, "an inlet does");
    }

    #[test]
    fn the_small_status_pool_serves_a_reader_that_never_reads_and_says_when_it_is_empty() {
        let cfg = config(&format!("unit-pool-{}", std::process::id()));
        // Room for the readers that empty the pool below.
        let shape = RunShape {
            robots: STATUS_POOL_SAMPLES,
            ..SHAPE
        };
        let a = Bus::<Local>::join(&cfg, "robot-1", shape, 4).unwrap();
        let b = Bus::<Local>::join(&cfg, "robot-2", shape, 4).unwrap();
        let outlet = a.status_outlet().unwrap();
        let _idle_reader = b.status_reader().unwrap();
        let reader = b.status_reader().unwrap();
        outlet.update_connections().unwrap();
        let status = |heartbeat| StatusMessage {
            robot: 1,
            heartbeat,
            ..StatusMessage::default()
        };
        // A queue one deep gives back the status it held when the next one comes, so a
        // reader that never reads pins nothing.
        for heartbeat in 0..(10 * STATUS_POOL_SAMPLES as u64) {
            assert!(
                outlet.offer_quietly(status(heartbeat)).unwrap(),
                "{heartbeat}"
            );
        }
        let mut got = Vec::new();
        reader.drain(|s| got.push(s.heartbeat)).unwrap();
        assert_eq!(
            got,
            vec![10 * STATUS_POOL_SAMPLES as u64 - 1],
            "the newest only"
        );

        // Readers that hold on to samples they received can empty the pool; the outlet then
        // says so instead of failing, and sends again once they let go.
        // A reader may borrow one sample at a time (`configure`).
        let holders: Vec<_> = (0..STATUS_POOL_SAMPLES)
            .map(|_| b.status.subscriber_builder().create().unwrap())
            .collect();
        outlet.update_connections().unwrap();
        let mut held = Vec::new();
        let mut refused_at = None;
        for round in 0..(4 * STATUS_POOL_SAMPLES) {
            if !outlet.offer_quietly(status(round as u64)).unwrap() {
                refused_at = Some(round);
                break;
            }
            if let Ok(Some(sample)) = holders[round % holders.len()].receive() {
                held.push(sample);
            }
        }
        assert!(
            refused_at.is_some_and(|r| r >= STATUS_POOL_SAMPLES - 1),
            "refused at {refused_at:?}, holding {}",
            held.len()
        );
        held.clear();
        assert!(outlet.offer_quietly(status(999)).unwrap());
    }

    #[test]
    fn a_path_longer_than_the_limit_is_refused() {
        let cfg = config(&format!("unit-long-{}", std::process::id()));
        let a = Bus::<Local>::join(&cfg, "robot-1", SHAPE, 4).unwrap();
        let outlet = a.path_outlet().unwrap();
        let cells = [WireCell::default(); 9];
        assert!(outlet.send_slice(PathHeader::default(), &cells).is_err());
    }

    #[test]
    fn the_idle_timeout_calls_the_step_without_events() {
        let cfg = config(&format!("unit-idle-{}", std::process::id()));
        let a = Bus::<Local>::join(&cfg, "sim", SHAPE, 4).unwrap();
        let inlet = a.wheels_inlet().unwrap();
        let mut calls = 0;
        run_loop(
            &[inlet.listener()],
            Some(Duration::from_millis(1)),
            Duration::from_millis(1),
            |_| {
                calls += 1;
                if calls == 3 {
                    Flow::Stop
                } else {
                    Flow::Continue
                }
            },
        )
        .unwrap();
        assert_eq!(calls, 3);
    }
}
