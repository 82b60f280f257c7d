//! The iceoryx2 adapter: the only module that opens nodes, services, ports and WaitSets.
//! Everything above it speaks in [`crate::protocol`] types and never sees iceoryx2.
//!
//! - [`RunNamespace`]: one run's prefix, root path and config file, and removal of its files.
//! - [`Bus`]: a process's node and the run's services, opened with
//!   [`protocol::service_settings`] by one function, so every process agrees.
//! - [`ports`]: publishers with the notifier of the paired event service ([`Outlet`]),
//!   subscribers alone ([`Reader`]) or with their listener ([`Inlet`]), and the doorbells.
//! - [`SchedulePublisher`]: the simulator's schedule publisher, which writes each sample over
//!   what the loaned sample held before (see [`crate::schedule`]).
//! - [`run_loop`]: sleep in a WaitSet until a listener fires, a tick is due or a timeout
//!   passes, then step.
//! - Dead-node detection and cleanup ([`Bus::node_census`]).
//!
//! Generic over the iceoryx2 service kind so that unit tests run on `local::Service` in one
//! process; the binaries use [`Ipc`].

mod census;
mod event_loop;
mod namespace;
pub mod ports;
mod schedule;

use std::fmt::Debug;

use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event as event_factory, publish_subscribe};

use crate::protocol::{
    self, PathHeader, RobotReport, RobotState, RunShape, ScheduleBlock, ScheduleHeader, Topic,
    WireCell, WorldHeader,
};

/// The iceoryx2 config a [`RunNamespace`] loads; opaque to the layers above.
pub use iceoryx2::config::Config;
pub use iceoryx2::service::ipc::Service as Ipc;
pub use iceoryx2::service::local::Service as Local;

pub use census::{process_alive, process_state, state_is_alive, NodeCensus};
pub use event_loop::{run_loop, run_until_error, Flow, LoopEnd, Wake};
pub use namespace::{RunNamespace, DEFAULT_RUN_BASE};
pub use ports::{Bell, Doorbell, Inlet, Outlet, Reader};
pub use schedule::{Loaned, SamplePages, SchedulePublisher};

/// The process id of the process that created the port with id `origin` (a sample's origin,
/// see [`Reader::drain`]): what the transport says of a message's sender. iceoryx2's port ids
/// are made from the creating process's id, a clock reading and a counter.
pub fn sender_pid(origin: u128) -> u32 {
    use iceoryx2::unique_id_generator::unique_system_id::UniqueSystemId;
    UniqueSystemId::from(origin).pid().value() as u32
}

/// What went wrong below an operation of the bus: iceoryx2's own error, kept as the source.
pub type Cause = Box<dyn std::error::Error + Send + Sync>;

/// Every failure of the bus, with what was being done; iceoryx2's error is the source.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    #[error("`{name}` is not a run name (1 to 64 of A-Z a-z 0-9 _ -)")]
    BadRunName { name: String },
    #[error("{}: cannot prepare the run directory", path.display())]
    RunDir {
        path: std::path::PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: cannot load the iceoryx2 config", path.display())]
    Config {
        path: std::path::PathBuf,
        #[source]
        source: Cause,
    },
    #[error("the run `{name}` is in use ({processes} of its processes live): choose another --run name, or end that run")]
    RunInUse { name: String, processes: usize },
    #[error("process {pid} is the hub of this run already (its simulator, or its bridge)")]
    HubTaken { pid: u32 },
    #[error("{}: this process already runs with another iceoryx2 config", path.display())]
    ConfigInUse { path: std::path::PathBuf },
    #[error("cannot create the iceoryx2 node `{name}`")]
    Node {
        name: String,
        #[source]
        source: Cause,
    },
    #[error("cannot open the `{service}` service")]
    Service {
        service: String,
        #[source]
        source: Cause,
    },
    #[error("cannot create a {port} on `{service}`")]
    Port {
        service: String,
        port: &'static str,
        #[source]
        source: Cause,
    },
    #[error("cannot send on `{service}`")]
    Send {
        service: String,
        #[source]
        source: Cause,
    },
    #[error("cannot receive on `{service}`")]
    Receive {
        service: String,
        #[source]
        source: Cause,
    },
    #[error("cannot wait for events")]
    Wait {
        #[source]
        source: Cause,
    },
}

fn cause(e: impl std::error::Error + Send + Sync + 'static) -> Cause {
    Box::new(e)
}

/// An iceoryx2 failure that comes as a value without an error type of its own, in words.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Detail(pub String);

fn cause_of(e: impl Debug) -> Cause {
    Box::new(Detail(format!("{e:?}")))
}

fn port_error<'a>(service: &'a str, port: &'static str) -> impl FnOnce(Cause) -> BusError + 'a {
    move |source| BusError::Port {
        service: service.to_string(),
        port,
        source,
    }
}

/// A process's part in the run, which decides what its node keeps and who cleans up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// A robot process: bounded ports, a few expired-connection slots (it stops reading at
    /// the run's end before the others leave).
    Robot,
    /// The simulator: the hub every robot talks to. It reads everyone's last words, so it
    /// keeps an expired-connection slot for every robot, and it cleans up dead nodes.
    Hub,
    /// The supervisor or a tool that watches the run.
    Watcher,
}

type PubSub<S, P, H> = publish_subscribe::PortFactory<S, P, H>;

/// One process's presence on the run's bus.
pub struct Bus<S: iceoryx2::service::Service> {
    node: Node<S>,
    shape: RunShape,
    role: Role,
    world: PubSub<S, [RobotState], WorldHeader>,
    schedule: PubSub<S, [ScheduleBlock], ScheduleHeader>,
    paths: PubSub<S, [WireCell], PathHeader>,
    reports: PubSub<S, RobotReport, ()>,
    world_event: event_factory::PortFactory<S>,
    reports_event: event_factory::PortFactory<S>,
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

fn service_name(name: &str) -> Result<ServiceName, BusError> {
    ServiceName::new(name).map_err(|e| BusError::Service {
        service: name.to_string(),
        source: cause(e),
    })
}

fn open_error(service: &str) -> impl FnOnce(Cause) -> BusError + '_ {
    move |source| BusError::Service {
        service: service.to_string(),
        source,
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
    let name = topic.service_name();
    let builder = node
        .service_builder(&service_name(name)?)
        .publish_subscribe::<T>();
    configure(builder, topic, shape)
        .open_or_create()
        .map_err(|e| open_error(name)(cause(e)))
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
    let name = topic.service_name();
    let builder = node
        .service_builder(&service_name(name)?)
        .publish_subscribe::<[E]>()
        .user_header::<H>();
    configure(builder, topic, shape)
        .open_or_create()
        .map_err(|e| open_error(name)(cause(e)))
}

/// The event service beside a pub/sub service, same name and limits.
fn open_event<S: iceoryx2::service::Service>(
    node: &Node<S>,
    topic: Topic,
    shape: RunShape,
) -> Result<event_factory::PortFactory<S>, BusError> {
    let s = protocol::service_settings(topic, shape);
    let name = topic.service_name();
    node.service_builder(&service_name(name)?)
        .event()
        .max_notifiers(s.max_publishers)
        .max_listeners(s.max_subscribers)
        .max_nodes(s.max_nodes)
        .open_or_create()
        .map_err(|e| open_error(name)(cause(e)))
}

impl<S: iceoryx2::service::Service> Bus<S> {
    /// Creates the node `node_name` with `config` and opens the run's services.
    ///
    /// No process scans for dead nodes when it creates its node or opens a service
    /// (iceoryx2's default): with every process listing every other one's node, connecting
    /// N processes takes N² (measured: 1000 processes in 9.2 s without the scans, 256 in
    /// 8.2 s with them). The simulator finds dead robots and removes what they left
    /// ([`Bus::node_census`]), and so does the supervisor when a child dies.
    pub fn join(
        config: &Config,
        node_name: &str,
        shape: RunShape,
        role: Role,
    ) -> Result<Self, BusError> {
        let name = NodeName::new(node_name).map_err(|e| BusError::Node {
            name: node_name.to_string(),
            source: cause(e),
        })?;
        let mut config = config.clone();
        config.global.node.cleanup_dead_nodes_on_creation = false;
        config.global.node.cleanup_dead_nodes_on_destruction = false;
        config.global.service.cleanup_dead_nodes_on_open = false;
        // How many publishers that left with samples still unread a subscriber keeps until
        // it has read them (iceoryx2's default of 128 costs ~3.6 KiB of heap a slot, for
        // every subscriber). A robot reads publishers that stay (the simulator); the hub
        // and the watchers read everyone's last words.
        config
            .defaults
            .publish_subscribe
            .subscriber_expired_connection_buffer = match role {
            Role::Robot => 2,
            Role::Hub | Role::Watcher => shape.robots + protocol::EXTRA_NODES,
        };
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            .create::<S>()
            .map_err(|e| BusError::Node {
                name: node_name.to_string(),
                source: cause(e),
            })?;
        Ok(Self {
            world_event: open_event(&node, Topic::World, shape)?,
            reports_event: open_event(&node, Topic::Reports, shape)?,
            world: open_slice(&node, Topic::World, shape)?,
            schedule: open_slice(&node, Topic::Schedule, shape)?,
            paths: open_slice(&node, Topic::Paths, shape)?,
            reports: open_fixed(&node, Topic::Reports, shape)?,
            node,
            shape,
            role,
        })
    }

    pub fn shape(&self) -> RunShape {
        self.shape
    }

    pub fn role(&self) -> Role {
        self.role
    }

    /// The world publisher (the simulator's); each sample holds one state per robot.
    pub fn world_outlet(&self) -> Result<Outlet<S, [RobotState], WorldHeader>, BusError> {
        let name = Topic::World.service_name();
        let publisher = self
            .world
            .publisher_builder()
            .initial_max_slice_len(self.shape.robots.max(1))
            .allocation_strategy(AllocationStrategy::Static)
            .override_sample_preallocation(|_| protocol::HUB_POOL_SAMPLES)
            .create()
            .map_err(|e| port_error(name, "publisher")(cause(e)))?;
        Outlet::new(
            name,
            publisher,
            Some(ports::notifier(&self.world_event, name)?),
        )
    }

    pub fn world_inlet(&self) -> Result<Inlet<S, [RobotState], WorldHeader>, BusError> {
        let name = Topic::World.service_name();
        Inlet::new(
            Reader::new(name, &self.world)?,
            ports::listener(&self.world_event, name)?,
        )
    }

    /// The schedule publisher (the simulator's).
    pub fn schedule_outlet(&self) -> Result<SchedulePublisher<S>, BusError> {
        SchedulePublisher::new(&self.schedule, self.shape)
    }

    /// The schedule, read on the robot's own passes (its doorbell, the world's news).
    pub fn schedule_reader(&self) -> Result<Reader<S, [ScheduleBlock], ScheduleHeader>, BusError> {
        Reader::new(Topic::Schedule.service_name(), &self.schedule)
    }

    /// A robot's path publisher; each sample holds up to `shape.max_path_len` cells. It wakes
    /// nobody: the report that follows every path (its phase changed) wakes the simulator,
    /// which takes in paths on every pass; an event service of its own would cost every
    /// robot process a service and a port more.
    pub fn path_outlet(&self) -> Result<Outlet<S, [WireCell], PathHeader>, BusError> {
        let name = Topic::Paths.service_name();
        let publisher = self
            .paths
            .publisher_builder()
            .initial_max_slice_len(self.shape.max_path_len)
            .allocation_strategy(AllocationStrategy::Static)
            .create()
            .map_err(|e| port_error(name, "publisher")(cause(e)))?;
        Outlet::new(name, publisher, None)
    }

    /// The paths, read on the simulator's passes (every report wakes it).
    pub fn path_reader(&self) -> Result<Reader<S, [WireCell], PathHeader>, BusError> {
        Reader::new(Topic::Paths.service_name(), &self.paths)
    }

    /// A robot's report publisher, whose notifier wakes the simulator.
    pub fn report_outlet(&self) -> Result<Outlet<S, RobotReport, ()>, BusError> {
        let name = Topic::Reports.service_name();
        let publisher = self
            .reports
            .publisher_builder()
            .create()
            .map_err(|e| port_error(name, "publisher")(cause(e)))?;
        Outlet::new(
            name,
            publisher,
            Some(ports::notifier(&self.reports_event, name)?),
        )
    }

    pub fn report_inlet(&self) -> Result<Inlet<S, RobotReport, ()>, BusError> {
        let name = Topic::Reports.service_name();
        Inlet::new(
            Reader::new(name, &self.reports)?,
            ports::listener(&self.reports_event, name)?,
        )
    }

    /// Robot `id`'s (1-based) own doorbell, which it creates and listens on.
    pub fn doorbell(&self, id: usize) -> Result<Doorbell<S>, BusError> {
        ports::doorbell(&self.node, id)
    }

    /// A bell that rings robot `id`'s doorbell; `None` while that robot's process has not
    /// created it yet.
    pub fn bell(&self, id: usize) -> Result<Option<Bell<S>>, BusError> {
        ports::bell(&self.node, id)
    }

    /// The names of the run's live nodes, and of its dead ones, whose leftovers it removes.
    /// Listing is not free (~16 ms for 128 nodes), so only the simulator and the supervisor
    /// call it, and only when a process is suspect.
    pub fn node_census(&self) -> NodeCensus {
        census::take::<S>(self.node.config())
    }
}
