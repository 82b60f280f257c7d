//! What can be wrong with a scenario file. Every message is one line that starts with the
//! file and line (`configs/x.toml:12: ...`), names the field, and says what it must be:
//! these lines are shown to a person as they are (exit 2). The cause, where there is one,
//! is also kept as the error's `source()`.

use crate::control::{ParamError, Shown};
use crate::map::{Cell, MapError};

use super::MAX_OBSTACLE_STEPS;

/// Why a scenario file was refused.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("{path}: cannot read the file: {source}")]
    Unreadable {
        path: String,
        source: std::io::Error,
    },
    /// TOML syntax, a missing or unknown key, or a value of the wrong type.
    #[error("{path}:{line}: {message}")]
    Toml {
        path: String,
        line: usize,
        /// toml's own message, on one line.
        message: String,
        /// toml's error itself. Not the `source()`: its text spans several lines (a snippet
        /// of the file), and printers that walk the chain would break the one-line message.
        parsed: Box<toml::de::Error>,
    },
    #[error("{path}:{line}: {field} must be a positive number, found {}", Shown(*value))]
    NotPositive {
        path: String,
        line: usize,
        field: &'static str,
        value: f64,
    },
    #[error(
        "{path}:{line}: [map] needs exactly one of `rows` (inline ASCII) or `file` (a .map path)"
    )]
    MapKind { path: String, line: usize },
    #[error("{path}:{line}: cannot read the map file {file}: {source}")]
    MapFileUnreadable {
        path: String,
        line: usize,
        file: String,
        source: std::io::Error,
    },
    /// In the map (a `.map` file or the inline rows), or a start or goal on it; the error
    /// names its own file and line.
    #[error(transparent)]
    Map(#[from] MapError),
    #[error("{path}:{line}: the scenario has no [[robots]]")]
    NoRobots { path: String, line: usize },
    #[error("{path}:{line}: {what} must be [x, y], found {found} numbers")]
    NotACell {
        path: String,
        line: usize,
        what: &'static str,
        found: usize,
    },
    #[error("{path}:{line}: {what} [{x}, {y}] is off the {width}x{height} map")]
    CellOffMap {
        path: String,
        line: usize,
        what: &'static str,
        x: i64,
        y: i64,
        width: u32,
        height: u32,
    },
    #[error("{path}:{line}: priority must be 1 or more, found {found}")]
    BadPriority {
        path: String,
        line: usize,
        found: i64,
    },
    #[error("{path}:{line}: robot {robot} has priority {priority}, like robot {other}")]
    SamePriority {
        path: String,
        line: usize,
        robot: usize,
        priority: u32,
        other: usize,
    },
    /// A `[body]` or `[controller]` value, or `step_s`, outside the range in which a body
    /// can follow a plan.
    #[error("{path}:{line}: {table}{source}")]
    Param {
        path: String,
        line: usize,
        /// `"[body] "`, `"[controller] "` or empty for a top-level key.
        table: &'static str,
        source: ParamError,
    },
    #[error("{path}:{line}: {source}")]
    Obstacle {
        path: String,
        line: usize,
        source: ObstacleError,
    },
}

/// Why one `[[obstacles]]` entry was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ObstacleError {
    #[error("obstacle waypoint [{x}, {y}, {step}] has a value outside 0 to 4294967295")]
    OutOfRange { x: i64, y: i64, step: i64 },
    #[error("obstacle waypoint {cell} is off the map or on a wall")]
    NotFree { cell: Cell },
    #[error(
        "obstacle waypoint {cell} at step {step} does not follow {previous} at step \
         {previous_step}: steps must increase and cells be neighbours"
    )]
    DoesNotFollow {
        cell: Cell,
        step: u32,
        previous: Cell,
        previous_step: u32,
    },
    #[error(
        "obstacle waypoint {cell} at step {step} is too late: the obstacles' timelines may \
         add up to {MAX_OBSTACLE_STEPS} steps at most"
    )]
    TooLate { cell: Cell, step: u32 },
    #[error("an obstacle needs at least one waypoint")]
    NoWaypoints,
}
