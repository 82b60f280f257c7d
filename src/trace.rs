//! The run trace: what `fleet-sim` records during a run (poses, plans, events) and what
//! `fleet render` and replays read. Written with bincode 2 (serde mode) to the file that
//! `fleet up --trace FILE` names.
//!
//! Times are simulated seconds from the start of the run; positions are metres in the world
//! frame (x right, y down, as cells: cell (x, y) has its centre at ((x+0.5)·cell_m,
//! (y+0.5)·cell_m)); headings are radians, measured from +x towards +y.

use serde::{Deserialize, Serialize};

/// Bumped whenever the layout of [`Trace`] changes; readers reject other versions.
pub const TRACE_VERSION: u32 = 1;

/// One run as the simulator saw it: the scenario in brief, every plan it received, the
/// bodies' poses at a fixed sim-time interval, and what happened. Written once, at the end of
/// the run (also of a failed one); read with [`crate::sim::read_trace`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trace {
    /// [`TRACE_VERSION`] of the fleet that wrote it.
    pub version: u32,
    /// The scenario's name (e.g. "maze1").
    pub name: String,
    /// Map rows, `.` free and `@` blocked, top row first.
    pub grid_rows: Vec<String>,
    /// A cell's side, metres.
    pub cell_m: f64,
    /// A plan step's length, sim seconds.
    pub step_s: f64,
    /// Every robot's body radius (metres).
    pub radius_m: f64,
    /// Every robot, in id order (`robots[k].id == k + 1`).
    pub robots: Vec<TraceRobot>,
    /// Every plan any robot published, in the order the simulator received them.
    pub plans: Vec<TracePlan>,
    /// Samples of every body's pose, in time order.
    pub frames: Vec<TraceFrame>,
    /// What happened, in the order it was recorded.
    pub events: Vec<TraceEvent>,
}

/// A robot's task as the scenario gives it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraceRobot {
    /// 1-based, scenario order.
    pub id: usize,
    /// Start cell, `[x, y]` (column, row).
    pub start: [u32; 2],
    /// Goal cell, `[x, y]`.
    pub goal: [u32; 2],
    /// 1 is the highest.
    pub priority: u32,
}

/// A plan as the simulator received it from a robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TracePlan {
    /// The robot's id (1-based).
    pub robot: usize,
    /// The planning epoch it belongs to (0 first; a replan has a later one).
    pub epoch: u32,
    /// Sim time of the plan's step 0.
    pub t0_s: f64,
    /// One cell per step; empty for a "no path" record (the robot stays where it is).
    pub cells: Vec<[u32; 2]>,
}

/// Every body's pose at one sim time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraceFrame {
    /// Sim time of the sample.
    pub t_s: f64,
    /// Per robot (index = id - 1): x_m, y_m, heading_rad.
    pub poses: Vec<[f64; 3]>,
    /// Per robot: true while it holds still waiting for another robot (action dependency).
    pub waiting: Vec<bool>,
}

/// Something that happened during the run, for people and viewers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraceEvent {
    /// Sim time it happened at.
    pub t_s: f64,
    /// The robot concerned, if any.
    pub robot: Option<usize>,
    /// Short machine-readable kind: "planned", "no-path", "arrived", "collision",
    /// "robot-died", "robot-restarted", "replanned", "watchdog-stop", ...
    pub kind: String,
    /// Free text for people.
    pub detail: String,
}
