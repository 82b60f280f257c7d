//! Grids, the files they come from, and distances on them.
//!
//! This layer owns everything about *where* robots may be: the occupancy [`Grid`], MovingAI
//! `.map`/`.scen` files, fleet's own TOML [`Scenario`] files, and [`DistanceTable`]s (backward
//! BFS from a goal) that the planners use as their heuristic. It knows nothing about time.
//!
//! Every parse error names the file and line and reads as one sentence, because these errors
//! are shown to a person as they are (`fleet plan` exits 2 with exactly this line).

mod distance;
mod grid;
mod movingai;
mod scenario;

pub use distance::{DistanceCache, DistanceTable, UNREACHABLE};
pub use grid::{Cell, CellIndex, Grid, NO_CELL};
pub use movingai::{parse_map, parse_scen, read_map, read_scen};
#[cfg(test)]
pub(crate) use movingai::{test_grid, test_task};
pub use scenario::{
    parse_scenario, read_scenario, MapSource, ObstacleError, RobotSpec, Scenario, ScenarioError,
    ScriptedObstacle, Waypoint, DEFAULT_SCENARIO_NAME, DEFAULT_SCENARIO_TOML, MAX_OBSTACLE_STEPS,
    STEP_S,
};

/// One robot's job: go from `start` to `goal` and stay there.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Task {
    pub start: Cell,
    pub goal: Cell,
}

/// Everything that can be wrong with a map (a MovingAI `.map`, a scenario's inline rows) or a
/// MovingAI `.scen` on it.
#[derive(Debug, thiserror::Error)]
pub enum MapError {
    #[error("{path}: cannot read the file: {source}")]
    Unreadable {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: the file ends before the header line `{expected}`")]
    MissingHeader {
        path: String,
        expected: &'static str,
    },
    #[error("{path}:{line}: expected the header line `{expected}`, found `{found}`")]
    BadHeader {
        path: String,
        line: usize,
        expected: &'static str,
        found: String,
    },
    #[error("{path}:{line}: {key} {value} is out of range (1 to 16384)")]
    BadDimension {
        path: String,
        line: usize,
        key: &'static str,
        value: u32,
    },
    #[error("{path}:{line}: the row has {found} cells, the header says width {expected}")]
    RowLength {
        path: String,
        line: usize,
        expected: usize,
        found: usize,
    },
    #[error(
        "{path}:{line}:{column}: unknown map character {ch:?} (free: . G S, blocked: @ O T W)"
    )]
    UnknownCharacter {
        path: String,
        line: usize,
        column: usize,
        ch: char,
    },
    #[error("{path}: the header says height {expected} but the map has only {found} rows")]
    TooFewRows {
        path: String,
        expected: u32,
        found: u32,
    },
    #[error("{path}:{line}: the map has more rows than its height {height}")]
    TooManyRows {
        path: String,
        line: usize,
        height: u32,
    },
    #[error("{path}:{line}: expected 9 tab-separated fields, found {found}")]
    ScenFieldCount {
        path: String,
        line: usize,
        found: usize,
    },
    #[error("{path}:{line}: field {field} is not a whole number: `{found}`")]
    ScenBadNumber {
        path: String,
        line: usize,
        field: &'static str,
        found: String,
    },
    #[error(
        "{path}:{line}: the scenario is for a {}x{} map, but the map is {}x{}",
        scen.0, scen.1, map.0, map.1
    )]
    ScenMapSize {
        path: String,
        line: usize,
        scen: (u32, u32),
        map: (u32, u32),
    },
    #[error("{path}: {asked} agents asked for, but the file holds only {found}")]
    NotEnoughAgents {
        path: String,
        asked: usize,
        found: usize,
    },
    #[error("{path}: the file holds no agents")]
    NoAgents { path: String },
    #[error("{path}:{line}: {what} {cell} is off the {width}x{height} map")]
    OffMap {
        path: String,
        line: usize,
        what: &'static str,
        cell: Cell,
        width: u32,
        height: u32,
    },
    #[error("{path}:{line}: {what} {cell} is on a wall")]
    OnWall {
        path: String,
        line: usize,
        what: &'static str,
        cell: Cell,
    },
    #[error("{path}:{line}: robot {robot} has the same {what} {cell} as robot {other}")]
    SharedCell {
        path: String,
        line: usize,
        what: &'static str,
        cell: Cell,
        robot: usize,
        other: usize,
    },
    #[error("{path}:{line}: the inline map has no rows")]
    NoRows { path: String, line: usize },
    #[error("{path}:{line}: the inline map is {width}x{height} cells, more than 16384 a side")]
    InlineTooLarge {
        path: String,
        line: usize,
        width: usize,
        height: usize,
    },
}
