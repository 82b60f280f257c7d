//! The messages on the bus, as plain `#[repr(C)]` data. Flag words travel as `u32` (plain
//! data is what shared memory holds) and are read and written through the `bitflags` types
//! beside them.

use bitflags::bitflags;
use iceoryx2::prelude::ZeroCopySend;

use crate::map::{Cell, Grid};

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

    /// The cell of grid index `index` on `grid`.
    pub fn from_index(grid: &Grid, index: crate::map::CellIndex) -> Self {
        Self::from_cell(grid.cell(index))
    }
}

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

/// Where a robot is in its life (see [`crate::robot`]). Not ordered: the wire numbers are
/// not a progression (faults add phases), so code asks [`Phase::is_final`] and friends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum Phase {
    /// Waiting for its turn in the planning chain of the current epoch.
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

bitflags! {
    /// [`PathHeader::flags`].
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub struct PathFlags: u32 {
        /// The robot found no path and stands on its one cell for ever, an obstacle for
        /// everyone below it.
        const NO_PATH = 1;
        /// A robot whose body was declared lost comes back: the path is planned around every
        /// committed path of the generation, from where the body stands, and joins that
        /// generation's final plan (see [`crate::robot`], faults).
        const REJOIN = 2;
    }
}

/// The user header of a `paths` sample (robot → simulator); the cells follow as the slice
/// payload, one per step from the epoch's step 0.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("fleet::PathHeader")]
#[repr(C)]
pub struct PathHeader {
    /// 1-based robot id (scenario order).
    pub robot: u32,
    /// Planning round within the generation: 0 first, one more for every repair round.
    pub epoch: u32,
    /// Number of cells in the payload (equal to the slice length).
    pub len: u32,
    /// [`PathFlags`].
    pub flags: u32,
    /// The fault generation the path belongs to (see [`Stamp`]).
    pub generation: u32,
    /// For a rejoin path: the world's [`WorldHeader::rejoins`] it was planned with. The
    /// simulator accepts one rejoin at a time, planned around every one before it.
    pub rejoin_base: u32,
    /// The schedule [`ScheduleHeader::version`](super::ScheduleHeader) the path was planned
    /// against: a path planned against anything but the newest table of its turn is void.
    pub version: u64,
}

impl PathHeader {
    pub fn flags(&self) -> PathFlags {
        PathFlags::from_bits_truncate(self.flags)
    }

    pub fn stamp(&self) -> Stamp {
        Stamp::new(self.generation, self.epoch)
    }
}

bitflags! {
    /// [`WorldHeader::flags`].
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub struct WorldFlags: u32 {
        /// The clock is running (it holds at 0 until every robot has its plan).
        const CLOCK_RUNNING = 1;
        /// Every robot has arrived or given up; processes finish and exit.
        const RUN_OVER = 2;
    }
}

/// The user header of a `world` sample; one [`RobotState`] per robot (index = id − 1) follows.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("fleet::WorldHeader")]
#[repr(C)]
pub struct WorldHeader {
    pub sim_time_s: f64,
    pub tick: u64,
    /// Smallest distance between two bodies' edges (or a body and a wall) so far, metres
    /// (negative: none measured yet).
    pub min_clearance_m: f64,
    /// The sim time at which the current fault generation began (0 for generation 0).
    pub generation_start_s: f64,
    pub robots: u32,
    /// [`WorldFlags`].
    pub flags: u32,
    /// Collisions detected so far (body–body and body–wall).
    pub collisions: u32,
    /// The fault generation: one more every time a robot is declared lost. The bodies with
    /// [`RobotFlags::LOST`] in the first sample of a generation are the ones it plans around.
    pub generation: u32,
    /// Rejoin paths the simulator accepted in this generation so far.
    pub rejoins: u32,
    /// The newest schedule's epoch, sequence and whether it is final: a robot reads the
    /// schedule when these change and it needs it (see [`super::ScheduleHeader`]).
    pub schedule_epoch: u32,
    pub schedule_seq: u32,
    pub schedule_final: u32,
    /// The newest schedule's version (see [`super::ScheduleHeader::version`]).
    pub schedule_version: u64,
    /// When the simulator published this sample: nanoseconds since the Unix epoch (the
    /// machine's real-time clock), for tools that time a run from its samples, which they
    /// may read well after they were published.
    pub published_unix_ns: u64,
    /// When every robot had joined and the first turn of the run was rung (ns since the Unix
    /// epoch; 0 before): where the planning pipeline begins.
    pub planning_began_unix_ns: u64,
}

/// Now on the machine's real-time clock, nanoseconds since the Unix epoch (0 before it).
pub fn unix_now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

impl WorldHeader {
    pub fn flags(&self) -> WorldFlags {
        WorldFlags::from_bits_truncate(self.flags)
    }

    pub fn clock_running(&self) -> bool {
        self.flags().contains(WorldFlags::CLOCK_RUNNING)
    }

    pub fn run_over(&self) -> bool {
        self.flags().contains(WorldFlags::RUN_OVER)
    }
}

bitflags! {
    /// [`RobotState::flags`].
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub struct RobotFlags: u32 {
        /// The watchdog stopped this body because its commands stopped arriving.
        const WATCHDOG_STOPPED = 1;
        /// This body is in a collision now.
        const COLLIDING = 2;
        /// The simulator declared this robot lost (its process died, was replaced or stayed
        /// silent past the failure timeout). The body is frozen where it stands and obeys no
        /// wheel command until a process rejoins with a [`PathFlags::REJOIN`] path.
        const LOST = 4;
        /// Its driver reports: it holds still because its next move waits on another robot.
        const WAITING = 8;
        /// Its driver reports: its next move is due and held back only by robots it follows
        /// in the same step; a robot following it may go (see [`crate::robot::Dependency`]).
        const READY = 16;
    }
}

/// One robot as the simulator sees it, in every world sample: its body's pose in the world
/// frame (x right, y down, metres; heading from +x towards +y), who drives it, and the
/// progress its driver last reported, relayed so that every robot learns the others'
/// progress from one sample instead of from everyone.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("fleet::RobotState")]
#[repr(C)]
pub struct RobotState {
    pub x_m: f64,
    pub y_m: f64,
    pub heading_rad: f64,
    /// [`RobotFlags`].
    pub flags: u32,
    /// The incarnation (process id) of the process whose wheel commands drive this body
    /// (0: none yet, or lost).
    pub owner: u32,
    /// The [`WorldHeader::rejoins`] count at which this body's rejoin path was accepted in
    /// this generation (0: none): what tells every robot that the path now binds.
    pub plan_seq: u32,
    /// The driver's reported [`Phase`].
    pub phase: u32,
    /// The stamp of the plan its progress refers to.
    pub generation: u32,
    pub epoch: u32,
    /// The last step of its current path whose cell it has reached (0 before it moves): the
    /// others' action dependencies wait on it.
    pub step_reached: u32,
    /// The cell its current generation's plan starts from (where it halted for a replan).
    pub cell: WireCell,
    pub _reserved: [u32; 2],
}

impl RobotState {
    pub fn flags(&self) -> RobotFlags {
        RobotFlags::from_bits_truncate(self.flags)
    }

    pub fn is_lost(&self) -> bool {
        self.flags().contains(RobotFlags::LOST)
    }

    pub fn stamp(&self) -> Stamp {
        Stamp::new(self.generation, self.epoch)
    }

    pub fn phase(&self) -> Option<Phase> {
        Phase::from_wire(self.phase)
    }
}

/// Whether a world sample names a driver for every body: the simulator has heard the process
/// of every robot. The planning chain starts with the first such sample, and `fleet up
/// --timings` measures from it.
pub fn every_body_driven(robots: &[RobotState]) -> bool {
    robots.iter().all(|b| b.owner != 0)
}

bitflags! {
    /// [`RobotReport::flags`].
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub struct ReportFlags: u32 {
        /// See [`RobotFlags::WAITING`].
        const WAITING = 1;
        /// See [`RobotFlags::READY`].
        const READY = 2;
        /// The report carries wheel speeds for the world sample of `sim_time_s`.
        const WHEELS = 4;
    }
}

/// What a robot tells the simulator: its status (phase, stamp, progress, the cell its plan
/// starts from) and, while it drives, its wheel speeds for the newest world sample. Sent on
/// every control tick, on every change, and as a heartbeat.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("fleet::RobotReport")]
#[repr(C)]
pub struct RobotReport {
    /// 1-based robot id.
    pub robot: u32,
    /// A [`Phase`] as `u32`.
    pub phase: u32,
    pub generation: u32,
    pub epoch: u32,
    /// See [`RobotState::step_reached`].
    pub step_reached: u32,
    /// [`ReportFlags`].
    pub flags: u32,
    /// See [`RobotState::cell`].
    pub cell: WireCell,
    /// The sender's process id as it says; what the simulator trusts is the transport's
    /// word (the publisher's port), this only names the process in log lines.
    pub incarnation: u32,
    /// Counts up with every report the robot sends, so that a stale robot shows.
    pub heartbeat: u64,
    /// The sim time of the world sample the wheel speeds were computed from.
    pub sim_time_s: f64,
    pub left_rad_s: f64,
    pub right_rad_s: f64,
    /// That this process may drive this robot (see [`super::admission`]); the simulator
    /// checks it when it admits a process for a body.
    pub proof: [u64; 2],
}

impl RobotReport {
    pub fn flags(&self) -> ReportFlags {
        ReportFlags::from_bits_truncate(self.flags)
    }

    pub fn stamp(&self) -> Stamp {
        Stamp::new(self.generation, self.epoch)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phase_round_trips_through_the_wire() {
        for v in 0..9 {
            assert_eq!(Phase::from_wire(v).map(|p| p as u32), Some(v));
        }
        assert_eq!(Phase::from_wire(9), None);
    }

    #[test]
    fn payloads_have_no_implicit_padding() {
        assert_eq!(std::mem::size_of::<PathHeader>(), 32);
        assert_eq!(std::mem::size_of::<WorldHeader>(), 88);
        assert_eq!(std::mem::size_of::<RobotState>(), 64);
        assert_eq!(std::mem::size_of::<RobotReport>(), 80);
        assert_eq!(std::mem::size_of::<WireCell>(), 4);
    }
}
