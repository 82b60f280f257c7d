//! fleet's own scenario file (TOML): a map (inline ASCII or a MovingAI `.map` path), the
//! robots with start, goal and optional priority, the robots' physical parameters and
//! controller gains (used by the simulator and the robot processes), and scripted moving
//! obstacles.
//!
//! ```toml
//! name = "corridor"
//! step_s = 1.0          # simulated seconds per plan step (0.01 to 600)
//! cell_m = 1.0          # cell width in metres
//!
//! [map]
//! rows = """
//! @@@@@
//! @...@
//! @@@@@
//! """                   # or: file = "maps/x.map", relative to this file
//!
//! [[robots]]
//! start = [1, 1]        # [x, y]: x is the column, y the row, from the top-left
//! goal = [3, 1]
//! priority = 1          # optional; 1 is the highest; default: position in the file
//!
//! [body]                # optional, every field has a default (ranges: control::BodyParams)
//! radius_m = 0.3
//!
//! [controller]          # optional heading PID gains and control rate (ranges:
//! kp = 4.0              # control::ControllerGains)
//!
//! [[obstacles]]         # optional: moves on a timed list of cells, top priority
//! waypoints = [[1, 1, 0], [2, 1, 5]]   # [x, y, step]
//! ```
//!
//! One concept a file: this one is the model; [`schema`] the TOML as written, [`parse`] the
//! checks from it to the model, [`rows`] the inline ASCII map, [`obstacle`] the scripted
//! obstacles' timelines, [`error`] what can be wrong.

mod error;
mod obstacle;
mod parse;
mod rows;
mod schema;

use std::path::{Path, PathBuf};

use crate::control::{BodyParams, ControllerGains, Limits};

use super::{Cell, CellIndex, Grid, Task};

pub use error::{ObstacleError, ScenarioError};
pub use obstacle::{ScriptedObstacle, Waypoint, MAX_OBSTACLE_STEPS};
pub use parse::parse_scenario;

/// The name and text of the scenario that runs when none is given: three robots in a maze
/// whose routes cross (configs/maze1.toml, compiled in).
pub const DEFAULT_SCENARIO_NAME: &str = "configs/maze1.toml";
/// The embedded default scenario (configs/maze1.toml) that `fleet plan` and `fleet up` run
/// without a file.
pub const DEFAULT_SCENARIO_TOML: &str = include_str!("../../../configs/maze1.toml");

/// The range of a plan step: from 10 ms (a few control ticks at the fastest rate) to ten
/// minutes (a run of a few dozen steps would outlast every time limit of `fleet up`).
pub const STEP_S: Limits = Limits::new(0.01, 600.0, "s");

/// Where the map of a scenario came from; a solution records it so that a figure can be drawn
/// without naming the map again.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum MapSource {
    Inline,
    File(PathBuf),
}

/// One robot of a scenario. `id` is its 1-based position in the file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RobotSpec {
    pub id: usize,
    pub start: Cell,
    pub goal: Cell,
    /// 1 is the highest priority; unique within a scenario.
    pub priority: u32,
}

/// A parsed and checked scenario file.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub name: String,
    /// The file it was read from (or [`DEFAULT_SCENARIO_NAME`] for the embedded one).
    pub origin: String,
    pub grid: Grid,
    pub map_source: MapSource,
    pub robots: Vec<RobotSpec>,
    pub step_s: f64,
    pub cell_m: f64,
    pub body: BodyParams,
    pub controller: ControllerGains,
    pub obstacles: Vec<ScriptedObstacle>,
}

impl Scenario {
    /// The least clearance between two bodies of robots that a plan rotates round a 2 x 2
    /// block in one step, moving at the same speed: each passes the one ahead (a cell away,
    /// going at right angles) within `cell_m / sqrt(2) - 2 radius_m` halfway. At or below 0
    /// they touch; `vertex-edge` separation allows rotations, `seed` does not.
    pub fn rotation_clearance_m(&self) -> f64 {
        self.cell_m / std::f64::consts::SQRT_2 - 2.0 * self.body.radius_m
    }

    /// The robots' tasks in file order.
    pub fn tasks(&self) -> Vec<Task> {
        self.robots
            .iter()
            .map(|r| Task {
                start: r.start,
                goal: r.goal,
            })
            .collect()
    }

    /// The scripted obstacles as cell indices per step, as the planners reserve them.
    pub fn obstacle_paths(&self) -> Vec<Vec<CellIndex>> {
        self.obstacles
            .iter()
            .map(|o| {
                o.cells_per_step()
                    .iter()
                    .map(|&c| self.grid.index(c))
                    .collect()
            })
            .collect()
    }

    /// Robot indices (0-based, file order) from the highest priority to the lowest.
    pub fn priority_order(&self) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.robots.len()).collect();
        order.sort_by_key(|&i| self.robots[i].priority);
        order
    }

    /// The embedded default scenario (maze1).
    pub fn default_scenario() -> Self {
        parse_scenario(DEFAULT_SCENARIO_TOML, DEFAULT_SCENARIO_NAME, Path::new("."))
            .expect("the embedded default scenario is valid")
    }
}

/// Reads and checks a scenario file. A relative `map.file` is resolved against the scenario
/// file's directory.
pub fn read_scenario(path: &Path) -> Result<Scenario, ScenarioError> {
    let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Unreadable {
        path: path.display().to_string(),
        source,
    })?;
    let dir = path.parent().unwrap_or(Path::new("."));
    parse_scenario(&text, &path.display().to_string(), dir)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rotation_leaves_cell_over_root_two_less_two_radii() {
        let mut s = Scenario::default_scenario();
        assert_eq!((s.cell_m, s.body.radius_m), (1.0, 0.3));
        assert!((s.rotation_clearance_m() - 0.10711).abs() < 1e-4);
        s.body.radius_m = 0.4;
        assert!(s.rotation_clearance_m() < 0.0);
        s.cell_m = 2.0;
        assert!(s.rotation_clearance_m() > 0.0);
    }

    const CORRIDOR: &str = r#"
name = "corridor"
[map]
rows = """
#####
#...#
#####
"""
[[robots]]
start = [1, 1]
goal = [3, 1]
"#;

    #[test]
    fn parses_inline_map_and_defaults() {
        let s = parse_scenario(CORRIDOR, "c.toml", Path::new(".")).unwrap();
        assert_eq!((s.grid.width(), s.grid.height()), (5, 3));
        assert_eq!(s.robots[0].priority, 1);
        assert_eq!(s.body, BodyParams::default());
        assert_eq!(s.map_source, MapSource::Inline);
    }

    #[test]
    fn start_on_wall_names_the_robot_line() {
        let text = CORRIDOR.replace("start = [1, 1]", "start = [0, 1]");
        let err = parse_scenario(&text, "c.toml", Path::new("."))
            .unwrap_err()
            .to_string();
        assert_eq!(err, "c.toml:10: start (0, 1) is on a wall");
    }

    #[test]
    fn short_inline_row_names_its_line() {
        let text = CORRIDOR.replace("#...#", "#..#");
        let err = parse_scenario(&text, "c.toml", Path::new("."))
            .unwrap_err()
            .to_string();
        assert_eq!(
            err,
            "c.toml:6: the row has 4 cells, the header says width 5"
        );
    }

    #[test]
    fn unknown_key_is_reported() {
        let text = CORRIDOR.replace("name =", "nmae =");
        let err = parse_scenario(&text, "c.toml", Path::new("."))
            .unwrap_err()
            .to_string();
        assert!(err.starts_with("c.toml:2: "), "{err}");
    }

    #[test]
    fn obstacle_timelines_are_bounded_in_total() {
        let half = MAX_OBSTACLE_STEPS / 2;
        let with = |steps: &[u64]| {
            let mut text = CORRIDOR.to_string();
            for step in steps {
                text.push_str(&format!("[[obstacles]]\nwaypoints = [[2, 1, {step}]]\n"));
            }
            parse_scenario(&text, "c.toml", Path::new("."))
        };
        // Two timelines of half the budget each fill it exactly.
        let s = with(&[half - 1, half - 1]).unwrap();
        let total: usize = s.obstacle_paths().iter().map(Vec::len).sum();
        assert_eq!(total as u64, MAX_OBSTACLE_STEPS);
        // One more step of any obstacle is over, and names the obstacle's line.
        let err = with(&[half - 1, half - 1, 0]).unwrap_err().to_string();
        assert_eq!(
            err,
            format!(
                "c.toml:17: obstacle waypoint (2, 1) at step 0 is too late: the obstacles' \
                 timelines may add up to {MAX_OBSTACLE_STEPS} steps at most"
            )
        );
        let err = with(&[4_000_000_000]).unwrap_err().to_string();
        assert!(
            err.starts_with("c.toml:13: obstacle waypoint (2, 1) at step 4000000000 is too late"),
            "{err}"
        );
    }

    /// The error line for CORRIDOR with `extra` appended.
    fn refusal(extra: &str) -> String {
        let text = format!("step_s = 1.0\ncell_m = 1.0\n{CORRIDOR}{extra}");
        parse_scenario(&text, "c.toml", Path::new("."))
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn configs_that_could_never_finish_are_refused_on_the_line_of_the_field() {
        // CORRIDOR takes lines 3 to 13 here; `extra` starts on line 14.
        assert_eq!(
            refusal("[controller]\nkp = 0.0\nkd = 0.0\n"),
            "c.toml:15: [controller] kp is 0, but it must be above 0: without it the \
             heading never turns"
        );
        assert_eq!(
            refusal("[body]\nmax_wheel_speed_rad_s = 0.001\n"),
            "c.toml:15: [body] max_wheel_speed_rad_s is 0.001, but it must be from 0.1 to \
             1000 rad/s"
        );
        assert_eq!(
            refusal("[controller]\nkp = 1.0\ncontrol_hz = 0.001\n"),
            "c.toml:16: [controller] control_hz is 0.001, but it must be from 10 to 1000 Hz"
        );
        assert!(refusal("[controller]\ncontrol_hz = 1e6\n")
            .starts_with("c.toml:15: [controller] control_hz is 1e6, but it must be"));
        // A field left at its default is named where the table starts.
        assert!(refusal("[body]\nwheel_radius_m = 0.001\n")
            .starts_with("c.toml:14: [body] the body's top speed"));
        let text = CORRIDOR.replace("name =", "step_s = 1e300\nname =");
        let err = parse_scenario(&text, "c.toml", Path::new("."))
            .unwrap_err()
            .to_string();
        assert_eq!(
            err,
            "c.toml:2: step_s is 1e300, but it must be from 0.01 to 600 s"
        );
        // Without a [body], a step too short for the default body names step_s.
        let text = CORRIDOR.replace("name =", "step_s = 0.1\nname =");
        let err = parse_scenario(&text, "c.toml", Path::new("."))
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("c.toml:2: [body] the body's top speed"),
            "{err}"
        );
    }

    #[test]
    fn every_refusal_keeps_its_cause() {
        use std::error::Error;
        let err = parse_scenario("[map", "c.toml", Path::new(".")).unwrap_err();
        assert!(matches!(err, ScenarioError::Toml { line: 1, .. }), "{err}");
        assert!(err.source().is_none(), "toml's own text spans lines");
        let err = read_scenario(Path::new("/no/such/scenario.toml")).unwrap_err();
        assert!(err.source().is_some());
        // The message already ends with its cause's words, which printers of the chain
        // (runtime::error_chain) then leave out.
        let cause = err.source().unwrap().to_string();
        assert!(err.to_string().ends_with(&cause), "{err}");
        let err = refusal("[body]\nradius_m = 0.6\n");
        assert!(
            err.contains("radius_m 0.6 does not fit in a cell of 1 m"),
            "{err}"
        );
        let err = parse_scenario(
            &CORRIDOR.replace("[map]", "[body]\nradius_m = -1.0\n[map]"),
            "c.toml",
            Path::new("."),
        )
        .unwrap_err();
        let ScenarioError::Param {
            line: 4, source, ..
        } = &err
        else {
            panic!("{err:?}");
        };
        assert_eq!(source.field(), "radius_m");
        assert!(err.source().is_some());
    }
}
