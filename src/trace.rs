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

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trace {
    pub version: u32,
    /// The scenario's name (e.g. "maze1").
    pub name: String,
    /// Map rows, `.` free and `@` blocked, top row first.
    pub grid_rows: Vec<String>,
    pub cell_m: f64,
    pub step_s: f64,
    /// Every robot's body radius (metres).
    pub radius_m: f64,
    pub robots: Vec<TraceRobot>,
    /// Every plan any robot published, in the order the simulator received them.
    pub plans: Vec<TracePlan>,
    /// Samples of every body's pose, in time order.
    pub frames: Vec<TraceFrame>,
    pub events: Vec<TraceEvent>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraceRobot {
    /// 1-based, scenario order.
    pub id: usize,
    pub start: [u32; 2],
    pub goal: [u32; 2],
    pub priority: u32,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TracePlan {
    pub robot: usize,
    pub epoch: u32,
    /// Sim time of the plan's step 0.
    pub t0_s: f64,
    /// One cell per step; empty for a "no path" record (the robot stays where it is).
    pub cells: Vec<[u32; 2]>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraceFrame {
    pub t_s: f64,
    /// Per robot (index = id - 1): x_m, y_m, heading_rad.
    pub poses: Vec<[f64; 3]>,
    /// Per robot: true while it holds still waiting for another robot (action dependency).
    pub waiting: Vec<bool>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraceEvent {
    pub t_s: f64,
    /// The robot concerned, if any.
    pub robot: Option<usize>,
    /// Short machine-readable kind: "planned", "no-path", "arrived", "collision",
    /// "robot-died", "robot-restarted", "replanned", "watchdog-stop", ...
    pub kind: String,
    /// Free text for people.
    pub detail: String,
}
