//! The bytes on the bus: every message type the runtime's processes exchange, the names and
//! settings of the services that carry them, and the validation every received message passes
//! before it is used.
//!
//! Every process (robot, simulator, supervisor, a tool started by hand) takes its payload types
//! and service settings from here, so that they all open the same services with the same
//! layout: iceoryx2 refuses to connect ports whose type names, sizes or settings differ.
//! Message types are `#[repr(C)]`, plain old data and named explicitly (`#[type_name]`),
//! because the default name contains the module path, which would make the same struct in two
//! binaries incompatible.
//!
//! This module only derives iceoryx2's `ZeroCopySend` marker; opening services is [`crate::bus`].

mod validate;

use std::time::Duration;

use iceoryx2::prelude::ZeroCopySend;

use crate::map::{Cell, CellIndex, Grid};

pub use validate::{
    validate_path, validate_status, validate_wheels, validate_world, PathContext, Rejected,
};

/// This process's incarnation: its process id, which tells apart the processes that run one
/// robot over a run (a restarted robot is a new process).
pub fn own_incarnation() -> u32 {
    std::process::id()
}

/// The services of one run. Each pub/sub service has an event service of the same name beside
/// it, on which publishers signal "new data" so that receivers can sleep in a WaitSet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Topic {
    /// Every robot's plan for an epoch (or its "no path" record): header + `[WireCell]`.
    Paths,
    /// The simulator's clock and every body's pose, once per tick: header + `[BodyPose]`.
    World,
    /// Wheel speeds from each robot to the simulator.
    Wheels,
    /// Each robot's phase, epoch, step reached and heartbeat. Sent without a wake-up: every
    /// process reads statuses on passes something else causes (see `Bus::status_reader`).
    Status,
}

impl Topic {
    pub const ALL: [Topic; 4] = [Topic::Paths, Topic::World, Topic::Wheels, Topic::Status];

    /// The service name, relative to the run (runs are told apart by the iceoryx2 prefix and
    /// root path of their config file, see [`crate::bus::RunNamespace`]).
    pub fn service_name(self) -> &'static str {
        match self {
            Topic::Paths => "fleet/paths",
            Topic::World => "fleet/world",
            Topic::Wheels => "fleet/wheels",
            Topic::Status => "fleet/status",
        }
    }
}

/// What the service settings are derived from: every process computes them from the same
/// scenario, so they agree without talking.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunShape {
    pub robots: usize,
    /// The longest path (in cells) a robot may publish; see [`max_path_len`].
    pub max_path_len: usize,
}

impl RunShape {
    pub fn new(robots: usize, grid: &Grid) -> Self {
        Self {
            robots,
            max_path_len: max_path_len(grid),
        }
    }
}

/// The length limit of a published path: twice the free cells of the map, at least 64 and at
/// most 16384 cells. A prioritized path that waits more than that is not worth running, and the
/// limit bounds the shared memory every publisher preallocates (Static allocation).
pub fn max_path_len(grid: &Grid) -> usize {
    (2 * grid.free_cell_count()).clamp(64, 16_384)
}

/// Port and queue limits of one pub/sub service and its event service. Every process must open
/// a service with identical values (iceoryx2 checks history and overflow settings on open).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServiceSettings {
    pub max_publishers: usize,
    pub max_subscribers: usize,
    pub max_nodes: usize,
    /// Samples a subscriber that joins late receives from each live publisher.
    pub history: usize,
    /// Per publisher→subscriber queue; with safe overflow the oldest sample is dropped.
    pub buffer: usize,
    /// Elements per sample for slice payloads (1 for fixed-size payloads).
    pub max_slice_len: usize,
}

/// Processes of a run that are not robots: the simulator, the supervisor, and room for tools
/// (a monitor, a by-hand observer, a restarted process whose old node is not yet cleaned up).
pub const EXTRA_NODES: usize = 8;

/// A robot sends a status at least this often (wall time) while the clock runs, so that a
/// live robot is seen as live (less often in a large fleet: [`heartbeat_period`]).
pub const HEARTBEAT_RUNNING: Duration = Duration::from_millis(100);
/// The most heartbeat deliveries a second the fleet makes while the clock runs, all robots
/// together. Every heartbeat goes to every robot (and the tools), N × (N + 8) deliveries per
/// period, each a write into another process's queue and a read and a check there; unlike
/// the statuses that report progress, which come as fast as the clock lets the robots move,
/// heartbeats come on wall time, however slowly the machine runs the fleet. At 100 ms, 256
/// robots made 676,000 a second, which a slower two-core VM could not keep up with: the
/// robots fell behind the clock's ticks, were declared lost, and the run fell apart.
pub const HEARTBEAT_DELIVERIES_PER_S: usize = 100_000;
/// The heartbeat while the clock holds (planning before the run, repair rounds). The
/// simulator then counts silence as a loss only after its start-up grace (20 s or more) and
/// finds a dead process by its node, while every heartbeat goes to every robot's queue: with
/// 256 robots, 100 ms heartbeats are 650,000 deliveries a second on the cores the planning
/// chain needs.
pub const HEARTBEAT_HOLDING: Duration = Duration::from_secs(1);

/// The heartbeat period in force in a fleet of `robots`: what a robot sends at, and what the
/// simulator counts silence in. While the clock runs: 100 ms up to ~96 robots, beyond that
/// the period that keeps the fleet's heartbeats within [`HEARTBEAT_DELIVERIES_PER_S`] (174 ms
/// at 128 robots, 676 ms at 256), and never longer than the holding heartbeat.
pub fn heartbeat_period(clock_running: bool, robots: usize) -> Duration {
    if clock_running {
        let deliveries = robots as f64 * (robots + EXTRA_NODES) as f64;
        let spread = Duration::from_secs_f64(deliveries / HEARTBEAT_DELIVERIES_PER_S as f64);
        spread.clamp(HEARTBEAT_RUNNING, HEARTBEAT_HOLDING)
    } else {
        HEARTBEAT_HOLDING
    }
}

/// How many publishers that left with samples still unread a process's subscribers keep until
/// it has read them (iceoryx2's expired-connection buffer; beyond it the oldest unread samples
/// of a departed publisher are dropped, with a warning). iceoryx2's default of 128 costs a
/// subscriber ~3.6 KiB of heap for every slot, on top of one slot per possible publisher:
/// 0.45 MiB for each of a robot process's three subscribers (a tenth of its RSS at 128
/// robots). Robots leave one at a time while the run goes on (a death, a restart), and at its
/// end a robot stops reading before it leaves (`WORLD_RUN_OVER`), so a robot process keeps a
/// few; the simulator and the supervisor read everyone's last words, and keep a slot for
/// every robot.
pub fn expired_connections(robot_process: bool, shape: RunShape) -> usize {
    if robot_process {
        4
    } else {
        shape.robots + EXTRA_NODES
    }
}

/// The one place service settings come from. Paths and status keep a history of 1 so that a
/// robot that starts (or restarts) late still gets every current plan and status (paths keep
/// the last four epochs of each robot); the world
/// keeps its last sample so that a late robot learns where its body is.
pub fn service_settings(topic: Topic, shape: RunShape) -> ServiceSettings {
    let n = shape.robots + EXTRA_NODES;
    let many = ServiceSettings {
        max_publishers: n,
        max_subscribers: n,
        max_nodes: n,
        history: 1,
        buffer: 2,
        max_slice_len: 1,
    };
    match topic {
        // Four epochs per robot: a robot that joins during a repair round still gets the
        // epochs it needs to recompute the rounds (there are rarely more than two).
        Topic::Paths => ServiceSettings {
            history: 4,
            buffer: 4,
            max_slice_len: shape.max_path_len,
            ..many
        },
        Topic::World => ServiceSettings {
            max_publishers: 2,
            max_slice_len: shape.robots.max(1),
            ..many
        },
        // Every robot publishes wheel speeds, but only the simulator (and a tool that watches)
        // reads them: a port keeps a slot for every possible counterpart, so N + 8 subscribers
        // and listeners would cost each robot's publisher and notifier ~1.2 KiB of heap per
        // robot of the run for connections that never exist.
        Topic::Wheels => ServiceSettings {
            history: 0,
            max_subscribers: EXTRA_NODES,
            ..many
        },
        // A status supersedes the one before it from the same process (phase, step reached,
        // heartbeat: readers keep only the newest), so each queue holds one: a reader that
        // comes back after a while drains one sample per process, not a stale one first, and
        // the publishers' pools need a sample less per reader.
        Topic::Status => ServiceSettings { buffer: 1, ..many },
    }
}

/// A grid cell on the wire. MovingAI maps are at most 16384 cells a side, so `u16` holds every
/// coordinate and halves the size of a path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("fleet::WireCell")]
#[repr(C)]
pub struct WireCell {
    pub x: u16,
    pub y: u16,
}

impl WireCell {
    pub fn from_cell(cell: Cell) -> Self {
        Self {
            x: cell.x as u16,
            y: cell.y as u16,
        }
    }

    pub fn cell(self) -> Cell {
        Cell::new(self.x as u32, self.y as u32)
    }
}

/// `PathHeader::flags`: the robot found no path and stands on its one cell for ever, an
/// obstacle for everyone below it.
pub const PATH_NO_PATH: u32 = 1;
/// `PathHeader::flags`: a robot whose body was declared lost comes back: the path is planned
/// around every committed path of the generation, from where the body stands, and joins
/// that generation's final epoch (see [`crate::robot`], faults).
pub const PATH_REJOIN: u32 = 2;

/// Where a message belongs in the run's history: the fault generation (one more every time
/// the simulator declares a robot lost, which makes every robot replan) and the planning
/// round within it. Ordered by generation first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Stamp {
    pub generation: u32,
    pub epoch: u32,
}

impl Stamp {
    pub const fn new(generation: u32, epoch: u32) -> Self {
        Self { generation, epoch }
    }
}

impl std::fmt::Display for Stamp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "generation {} epoch {}", self.generation, self.epoch)
    }
}

/// The user header of a `paths` sample; the cells follow as the slice payload, one per step
/// from the epoch's step 0.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("fleet::PathHeader")]
#[repr(C)]
pub struct PathHeader {
    /// 1-based robot id (scenario order).
    pub robot: u32,
    pub priority: u32,
    /// Planning round within the generation: 0 first, one more for every repair round.
    pub epoch: u32,
    /// Number of cells in the payload (equal to the slice length).
    pub len: u32,
    /// The sim time the publisher knew when it planned. In generation 0 the epoch's execution
    /// starts at the latest `t0_s` of all its paths, which every process computes alike.
    pub t0_s: f64,
    pub flags: u32,
    /// The fault generation the path belongs to (see [`Stamp`]).
    pub generation: u32,
    /// The publishing process's incarnation (see [`StatusMessage::incarnation`]).
    pub incarnation: u32,
    /// For a [`PATH_REJOIN`] path: the world's [`WorldHeader::rejoins`] it was planned with.
    /// The simulator accepts one rejoin at a time, planned around every one before it.
    pub rejoin_base: u32,
}

/// `WorldHeader::flags`: the clock is running (it holds at 0 until every robot is ready).
pub const WORLD_CLOCK_RUNNING: u32 = 1;
/// `WorldHeader::flags`: every robot has arrived or given up; processes finish and exit.
pub const WORLD_RUN_OVER: u32 = 2;

/// The user header of a `world` sample; one [`BodyPose`] per robot (index = id - 1) follows.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("fleet::WorldHeader")]
#[repr(C)]
pub struct WorldHeader {
    pub sim_time_s: f64,
    pub tick: u64,
    /// Smallest distance between two bodies' edges (or a body and a wall) so far, metres.
    pub min_clearance_m: f64,
    /// The sim time at which the current fault generation began (0 for generation 0).
    pub generation_start_s: f64,
    pub robots: u32,
    pub flags: u32,
    /// Collisions detected so far (body–body and body–wall).
    pub collisions: u32,
    /// The fault generation: one more every time a robot is declared lost. The bodies with
    /// [`BODY_LOST`] in the first sample of a generation are the ones it plans around.
    pub generation: u32,
    /// Rejoin paths the simulator accepted in this generation so far.
    pub rejoins: u32,
    pub _reserved: u32,
}

/// `BodyPose::flags`: the watchdog stopped this body because its commands stopped arriving.
pub const BODY_WATCHDOG_STOPPED: u32 = 1;
/// `BodyPose::flags`: this body is in a collision now.
pub const BODY_COLLIDING: u32 = 2;
/// `BodyPose::flags`: the simulator declared this robot lost (its process died, was replaced
/// or stayed silent past the failure timeout). The body is frozen where it stands and obeys
/// no wheel command until a process rejoins with a [`PATH_REJOIN`] path.
pub const BODY_LOST: u32 = 4;

/// One body's pose in the world frame (x right, y down, metres; heading from +x towards +y).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("fleet::BodyPose")]
#[repr(C)]
pub struct BodyPose {
    pub x_m: f64,
    pub y_m: f64,
    pub heading_rad: f64,
    pub flags: u32,
    /// The incarnation of the process whose wheel commands drive this body (0: none yet,
    /// or lost).
    pub owner: u32,
    /// The [`WorldHeader::rejoins`] count at which this body's rejoin path was accepted in
    /// this generation (0: none): what tells every robot that the path now binds.
    pub plan_seq: u32,
    pub _reserved: u32,
}

/// Whether a world sample names a driver for every body: the simulator has heard the process
/// of every robot. The benchmarks' planning gate (`fleet-robot --wait-for-sim`) opens with
/// the first such sample, and `fleet up --timings` measures from it.
pub fn every_body_driven(bodies: &[BodyPose]) -> bool {
    bodies.iter().all(|b| b.owner != 0)
}

/// A robot's wheel speeds for its own body.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("fleet::WheelCommand")]
#[repr(C)]
pub struct WheelCommand {
    pub robot: u32,
    /// The sender's incarnation: the simulator obeys only the body's owner.
    pub incarnation: u32,
    pub left_rad_s: f64,
    pub right_rad_s: f64,
    /// The sim time of the world sample the command was computed from.
    pub sim_time_s: f64,
}

/// Where a robot is in its life (see [`crate::robot`]). Not ordered: the wire numbers are
/// not a progression (faults add phases), so code asks [`Phase::is_final`] and friends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum Phase {
    /// Waiting for the paths of every robot above it in the current epoch.
    WaitingForReservations = 0,
    /// Its path is published; waiting for the rest of the epoch.
    Planned = 1,
    /// Following its path.
    Executing = 2,
    /// On its goal for good.
    Arrived = 3,
    /// No path to its goal: it stands still as an obstacle.
    NoPath = 4,
    /// Something went wrong that it cannot recover from.
    Failed = 5,
    /// A robot was lost: it finishes the move it is in, stops on that cell and waits for
    /// every robot to do the same, to replan the new generation from there.
    Halting = 6,
    /// Its body was declared lost; it waits to rejoin around the committed paths.
    Lost = 7,
    /// Started, waiting for the first world sample to learn the run's state.
    Joining = 8,
}

impl Phase {
    pub fn from_wire(value: u32) -> Option<Phase> {
        Some(match value {
            0 => Phase::WaitingForReservations,
            1 => Phase::Planned,
            2 => Phase::Executing,
            3 => Phase::Arrived,
            4 => Phase::NoPath,
            5 => Phase::Failed,
            6 => Phase::Halting,
            7 => Phase::Lost,
            8 => Phase::Joining,
            _ => return None,
        })
    }

    /// Arrived, no path or failed: the robot will not move on its own any more.
    pub fn is_final(self) -> bool {
        matches!(self, Phase::Arrived | Phase::NoPath | Phase::Failed)
    }

    /// It holds the final plan of its generation (executing it, or done with it).
    pub fn has_final_plan(self) -> bool {
        matches!(
            self,
            Phase::Executing | Phase::Arrived | Phase::NoPath | Phase::Failed
        )
    }

    pub fn name(self) -> &'static str {
        match self {
            Phase::WaitingForReservations => "waiting",
            Phase::Planned => "planned",
            Phase::Executing => "moving",
            Phase::Arrived => "arrived",
            Phase::NoPath => "no-path",
            Phase::Failed => "failed",
            Phase::Halting => "halting",
            Phase::Lost => "lost",
            Phase::Joining => "joining",
        }
    }
}

/// A robot's status, published on every change and as a heartbeat.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("fleet::StatusMessage")]
#[repr(C)]
pub struct StatusMessage {
    pub robot: u32,
    /// A [`Phase`] as `u32`.
    pub phase: u32,
    pub epoch: u32,
    /// The last step of its current path whose cell it has reached (0 before it moves): the
    /// others' action dependencies wait on it.
    pub step_reached: u32,
    /// Counts up with every status the robot sends, so that a stale robot shows.
    pub heartbeat: u64,
    pub sim_time_s: f64,
    pub flags: u32,
    /// The fault generation of `epoch` (see [`Stamp`]).
    pub generation: u32,
    /// Tells apart the processes that have run this robot (the process id): the simulator
    /// obeys one of them, and a process that finds another one in charge stops.
    pub incarnation: u32,
    /// The cell its current generation's plan starts from (where it halted for a replan).
    pub cell: WireCell,
}

/// `StatusMessage::flags`: the robot holds still because its next move waits on another robot.
pub const STATUS_WAITING: u32 = 1;
/// `StatusMessage::flags`: the robot's next move is due and held back only by robots it follows
/// in the same step; a robot following it may go (see [`crate::robot::Dependency`]).
pub const STATUS_READY: u32 = 2;

/// A path as received and validated: 0-based robot index and grid cell indices.
#[derive(Debug, Clone, PartialEq)]
pub struct ReceivedPath {
    pub robot: usize,
    pub stamp: Stamp,
    pub t0_s: f64,
    /// One cell per step; a no-path record has exactly one cell (where the robot stands).
    pub cells: Vec<CellIndex>,
    pub no_path: bool,
    /// A lost robot's way back (see [`PATH_REJOIN`]).
    pub rejoin: bool,
    pub incarnation: u32,
    pub rejoin_base: u32,
}

/// A status as received and validated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReceivedStatus {
    pub robot: usize,
    pub phase: Phase,
    pub stamp: Stamp,
    pub step_reached: u32,
    pub heartbeat: u64,
    pub sim_time_s: f64,
    pub waiting: bool,
    pub ready: bool,
    pub incarnation: u32,
    /// Where its current generation's plan starts.
    pub cell: CellIndex,
}

impl ReceivedStatus {
    pub fn to_wire(&self, grid: &Grid) -> StatusMessage {
        StatusMessage {
            robot: self.robot as u32 + 1,
            phase: self.phase as u32,
            epoch: self.stamp.epoch,
            step_reached: self.step_reached,
            heartbeat: self.heartbeat,
            sim_time_s: self.sim_time_s,
            flags: (u32::from(self.waiting) * STATUS_WAITING)
                | (u32::from(self.ready) * STATUS_READY),
            generation: self.stamp.generation,
            incarnation: self.incarnation,
            cell: WireCell::from_cell(grid.cell(self.cell)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_running_heartbeat_slows_with_the_fleet_so_its_deliveries_stay_bounded() {
        for robots in [1, 8, 64] {
            assert_eq!(
                heartbeat_period(true, robots),
                HEARTBEAT_RUNNING,
                "{robots}"
            );
        }
        let mut last = HEARTBEAT_RUNNING;
        for robots in [128, 256, 300] {
            let period = heartbeat_period(true, robots);
            assert!(period > last, "{robots}: {period:?}");
            let per_s = (robots * (robots + EXTRA_NODES)) as f64 / period.as_secs_f64();
            assert!(
                per_s <= HEARTBEAT_DELIVERIES_PER_S as f64 * 1.001,
                "{robots}: {per_s}"
            );
            last = period;
        }
        assert_eq!(heartbeat_period(true, 10_000), HEARTBEAT_HOLDING);
        assert_eq!(heartbeat_period(false, 8), HEARTBEAT_HOLDING);
    }

    #[test]
    fn phase_round_trips_through_the_wire() {
        for v in 0..9 {
            assert_eq!(Phase::from_wire(v).map(|p| p as u32), Some(v));
        }
        assert_eq!(Phase::from_wire(9), None);
    }

    #[test]
    fn every_topic_has_a_distinct_name() {
        let mut names: Vec<_> = Topic::ALL.iter().map(|t| t.service_name()).collect();
        names.dedup();
        assert_eq!(names.len(), 4);
    }

    #[test]
    fn payloads_have_no_implicit_padding() {
        assert_eq!(std::mem::size_of::<PathHeader>(), 40);
        assert_eq!(std::mem::size_of::<WorldHeader>(), 56);
        assert_eq!(std::mem::size_of::<BodyPose>(), 40);
        assert_eq!(std::mem::size_of::<WheelCommand>(), 32);
        assert_eq!(std::mem::size_of::<StatusMessage>(), 48);
        assert_eq!(std::mem::size_of::<WireCell>(), 4);
    }
}
