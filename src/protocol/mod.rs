//! The bytes on the bus: every message type the runtime's processes exchange, the names and
//! settings of the services that carry them, and the validation every received message passes
//! before it is used.
//!
//! Who talks to whom (DESIGN.md, bus): every robot process has a bounded number of ports and
//! connections, whatever the size of the fleet. The simulator is the hub: it hears each robot
//! (N → 1) and speaks to all (1 → N).
//!
//! | service | publishers → subscribers | carries |
//! |---|---|---|
//! | `fleet/world` | simulator → every robot, supervisor | clock, every body, every robot's reported progress |
//! | `fleet/schedule` | simulator → every robot, supervisor | the round's reservation table, directory and paths |
//! | `fleet/paths` | each robot → simulator | the robot's path (or no-path record, or rejoin path) |
//! | `fleet/reports` | each robot → simulator | its status and wheel speeds |
//! | `fleet/turn/<id>` | simulator → robot `id` | a wake-up: the robot's turn to plan |
//!
//! Every process takes its payload types and service settings from here, so that they all
//! open the same services with the same layout: iceoryx2 refuses to connect ports whose type
//! names, sizes or settings differ. Message types are `#[repr(C)]`, plain old data and named
//! explicitly (`#[type_name]`), because the default name contains the module path, which
//! would make the same struct in two binaries incompatible.
//!
//! This module only derives iceoryx2's `ZeroCopySend` marker; opening services is [`crate::bus`].

pub mod admission;
mod messages;
mod schedule;
mod validate;

use std::time::Duration;

use crate::map::Grid;

pub use admission::RunSecret;
pub use messages::{
    every_body_driven, unix_now_ns, PathFlags, PathHeader, Phase, ReportFlags, RobotFlags,
    RobotReport, RobotState, Stamp, WireCell, WorldFlags, WorldHeader,
};
pub use schedule::{
    DirectoryEntry, EntryFlags, LayoutError, SampleMark, ScheduleBlock, ScheduleFlags,
    ScheduleHeader, ScheduleLayout, ScheduleView, ScheduleWriter, WireSettings,
};
pub use validate::{
    validate_path, validate_report, validate_world, PathContext, ReceivedPath, Rejected, Report,
};

/// This process's incarnation: its process id, which tells apart the processes that run one
/// robot over a run (a restarted robot is a new process).
pub fn own_incarnation() -> u32 {
    std::process::id()
}

/// The run's shared services. Each robot also has a doorbell of its own ([`turn_service`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Topic {
    World,
    Schedule,
    Paths,
    Reports,
}

impl Topic {
    pub const ALL: [Topic; 4] = [Topic::World, Topic::Schedule, Topic::Paths, Topic::Reports];

    /// The service name, relative to the run (runs are told apart by the iceoryx2 prefix and
    /// root path of their config file, see [`crate::bus::RunNamespace`]).
    pub fn service_name(self) -> &'static str {
        match self {
            Topic::World => "fleet/world",
            Topic::Schedule => "fleet/schedule",
            Topic::Paths => "fleet/paths",
            Topic::Reports => "fleet/reports",
        }
    }
}

/// The name of robot `id`'s (1-based) doorbell: an event service on which the simulator
/// wakes that robot alone when its turn to plan comes.
pub fn turn_service(id: usize) -> String {
    format!("fleet/turn/{id}")
}

/// What the service settings are derived from: every process computes them from the same
/// scenario, so they agree without talking.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunShape {
    pub robots: usize,
    /// The longest path (in cells) a robot may publish; see [`max_path_len`].
    pub max_path_len: usize,
    /// The map's cells.
    pub cells: usize,
    /// The map's longer side, in cells.
    pub side: usize,
}

impl RunShape {
    pub fn new(robots: usize, grid: &Grid) -> Self {
        Self {
            robots,
            max_path_len: max_path_len(grid),
            cells: grid.len(),
            side: grid.width().max(grid.height()) as usize,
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

/// A robot reports at least this often (wall time) while the clock runs, so that a live
/// robot is seen as live (it reports on every tick anyway). Reports go to the simulator
/// alone, N a period for the whole fleet.
pub const HEARTBEAT: Duration = Duration::from_millis(200);
/// The heartbeat while the clock holds (the planning chain): the simulator counts silence
/// as a loss then only after its start-up grace (20 s or more), and finds a dead process by
/// its pid, while every wake-up of a robot that only waits for its turn takes CPU from the
/// robot whose turn it is.
pub const HEARTBEAT_HOLDING: Duration = Duration::from_secs(1);

/// Samples in the pool of the world publisher, and of the schedule publisher. iceoryx2 sizes
/// a pool for the worst case, a sample in every subscriber's queue and hands (2 × (N + 8) + 1
/// with 1000 robots: 129 MB of world samples), and every reader then maps whichever of those
/// samples the publisher cycles through. A sample supersedes the one before it and every
/// queue holds one, so only the newest, the history, and what readers hold at the moment are
/// live; a publisher whose pool is empty (readers holding every sample) tries again on its
/// next pass.
pub const HUB_POOL_SAMPLES: usize = 16;

/// The one place service settings come from.
pub fn service_settings(topic: Topic, shape: RunShape) -> ServiceSettings {
    let n = shape.robots + EXTRA_NODES;
    let one_to_all = ServiceSettings {
        max_publishers: 2,
        max_subscribers: n,
        max_nodes: n,
        history: 1,
        buffer: 1,
        max_slice_len: 1,
    };
    let all_to_one = ServiceSettings {
        max_publishers: n,
        max_subscribers: EXTRA_NODES,
        ..one_to_all
    };
    match topic {
        // The newest sample is what matters: it supersedes the one before, and a late
        // robot learns where its body is and where the schedule stands from the history.
        Topic::World => ServiceSettings {
            max_slice_len: shape.robots.max(1),
            ..one_to_all
        },
        Topic::Schedule => ServiceSettings {
            max_slice_len: ScheduleLayout::initial(shape.cells, shape.robots, shape.side).blocks(),
            ..one_to_all
        },
        // A robot sends one path a turn; the history gives a simulator that connects late
        // the path it missed.
        Topic::Paths => ServiceSettings {
            buffer: 2,
            max_slice_len: shape.max_path_len,
            ..all_to_one
        },
        // A report supersedes the one before it from the same process.
        Topic::Reports => all_to_one,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_topic_has_a_distinct_name() {
        let mut names: Vec<_> = Topic::ALL.iter().map(|t| t.service_name()).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), 4);
        assert_ne!(turn_service(1), turn_service(11));
    }

    #[test]
    fn a_robot_process_s_ports_do_not_grow_with_the_fleet() {
        // What a robot's ports keep room for: the counterparts of the services it reads
        // (publishers of world and schedule) and writes (subscribers of paths and reports).
        let grid = Grid::from_free(8, 8, vec![true; 64]);
        for topic in Topic::ALL {
            let small = service_settings(topic, RunShape::new(16, &grid));
            let large = service_settings(topic, RunShape::new(1000, &grid));
            match topic {
                Topic::World | Topic::Schedule => {
                    assert_eq!(small.max_publishers, large.max_publishers, "{topic:?}")
                }
                Topic::Paths | Topic::Reports => {
                    assert_eq!(small.max_subscribers, large.max_subscribers, "{topic:?}")
                }
            }
        }
    }
}
