//! fleet's own scenario file (TOML): a map (inline ASCII or a MovingAI `.map` path), the
//! robots with start, goal and optional priority, the robots' physical parameters and
//! controller gains (used by the simulator and the robot processes), and scripted moving
//! obstacles.
//!
//! ```toml
//! name = "corridor"
//! step_s = 1.0          # simulated seconds per plan step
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
//! [body]                # optional, every field has a default
//! radius_m = 0.3
//!
//! [controller]          # optional heading PID gains and control rate
//! kp = 4.0
//!
//! [[obstacles]]         # optional: moves on a timed list of cells, top priority
//! waypoints = [[1, 1, 0], [2, 1, 5]]   # [x, y, step]
//! ```

use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;

use crate::control::{check_pace, BodyParams, ControllerGains};

use super::movingai::check_task;
use super::{Cell, Grid, MapError, Task};

/// The name and text of the scenario that runs when none is given: three robots in a maze
/// whose routes cross (configs/maze1.toml, compiled in).
pub const DEFAULT_SCENARIO_NAME: &str = "configs/maze1.toml";
pub const DEFAULT_SCENARIO_TOML: &str = include_str!("../../configs/maze1.toml");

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

/// A cell that a scripted obstacle reaches at a plan step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Waypoint {
    pub cell: Cell,
    pub step: u32,
}

/// A moving obstacle that follows a timed list of cells: it waits at each waypoint until the
/// step of the next, moves one cell in that step, and stays at the last one for ever.
/// Consecutive waypoints are 4-adjacent (or equal) with increasing steps.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ScriptedObstacle {
    pub waypoints: Vec<Waypoint>,
}

impl ScriptedObstacle {
    /// The obstacle's cell at every step from 0 to its last waypoint. Before its first
    /// waypoint's step it stands on the first waypoint.
    pub fn cells_per_step(&self) -> Vec<Cell> {
        let mut cells = Vec::new();
        let mut iter = self.waypoints.iter();
        let Some(first) = iter.next() else {
            return cells;
        };
        cells.resize(first.step as usize + 1, first.cell);
        let mut previous = first;
        for w in iter {
            cells.resize(w.step as usize, previous.cell);
            cells.push(w.cell);
            previous = w;
        }
        cells
    }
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
    pub fn obstacle_paths(&self) -> Vec<Vec<super::CellIndex>> {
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

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: Option<String>,
    step_s: Option<Spanned<f64>>,
    cell_m: Option<Spanned<f64>>,
    map: Spanned<RawMap>,
    robots: Vec<RawRobot>,
    #[serde(default)]
    body: Option<Spanned<BodyParams>>,
    #[serde(default)]
    controller: Option<Spanned<ControllerGains>>,
    #[serde(default)]
    obstacles: Vec<RawObstacle>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMap {
    rows: Option<Spanned<String>>,
    file: Option<Spanned<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRobot {
    start: Spanned<Vec<i64>>,
    goal: Spanned<Vec<i64>>,
    priority: Option<Spanned<i64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawObstacle {
    waypoints: Spanned<Vec<[i64; 3]>>,
}

/// Reads and checks a scenario file. A relative `map.file` is resolved against the scenario
/// file's directory.
pub fn read_scenario(path: &Path) -> Result<Scenario, MapError> {
    let text = std::fs::read_to_string(path).map_err(|source| MapError::Unreadable {
        path: path.display().to_string(),
        source,
    })?;
    let dir = path.parent().unwrap_or(Path::new("."));
    parse_scenario(&text, &path.display().to_string(), dir)
}

/// Parses scenario text; `origin` names it in errors and `dir` resolves a relative map file.
pub fn parse_scenario(text: &str, origin: &str, dir: &Path) -> Result<Scenario, MapError> {
    // Where each line starts, so that naming the line of an offset is a binary search: errors
    // and checks ask for two lines per robot, and counting newlines from the top each time
    // made a file of 20000 robots take seconds to check.
    let line_starts: Vec<usize> = std::iter::once(0)
        .chain(text.match_indices('\n').map(|(i, _)| i + 1))
        .collect();
    let line_of = |offset: usize| line_starts.partition_point(|&start| start <= offset);
    let error = |offset: usize, message: String| MapError::Scenario {
        path: origin.to_string(),
        line: line_of(offset),
        message,
    };
    let raw: RawScenario = toml::from_str(text).map_err(|e| {
        let offset = e.span().map(|s| s.start).unwrap_or(0);
        error(offset, e.message().trim().replace('\n', " "))
    })?;

    let positive = |value: Option<Spanned<f64>>, name: &str| -> Result<f64, MapError> {
        match value {
            None => Ok(1.0),
            Some(v) if v.get_ref().is_finite() && *v.get_ref() > 0.0 => Ok(*v.get_ref()),
            Some(v) => Err(error(
                v.span().start,
                format!("{name} must be a positive number, found {}", v.get_ref()),
            )),
        }
    };
    let step_s = positive(raw.step_s, "step_s")?;
    let cell_m = positive(raw.cell_m, "cell_m")?;

    let map_span = raw.map.span();
    let raw_map = raw.map.into_inner();
    let (grid, map_source) = match (raw_map.rows, raw_map.file) {
        (Some(rows), None) => (parse_rows(&rows, origin, &line_of)?, MapSource::Inline),
        (None, Some(file)) => {
            let path = dir.join(file.get_ref());
            let grid = match super::read_map(&path) {
                Ok(grid) => grid,
                // Name the scenario line that points at the missing file; errors inside
                // the map name the map's own line instead.
                Err(MapError::Unreadable { source, .. }) => {
                    return Err(error(
                        file.span().start,
                        format!("cannot read the map file {}: {source}", file.get_ref()),
                    ))
                }
                Err(e) => return Err(e),
            };
            (grid, MapSource::File(path))
        }
        _ => {
            return Err(error(
                map_span.start,
                "[map] needs exactly one of `rows` (inline ASCII) or `file` (a .map path)"
                    .to_string(),
            ))
        }
    };

    if raw.robots.is_empty() {
        return Err(error(
            text.len(),
            "the scenario has no [[robots]]".to_string(),
        ));
    }
    let to_cell = |v: &Spanned<Vec<i64>>, what: &str| -> Result<Cell, MapError> {
        let &[x, y] = v.get_ref().as_slice() else {
            return Err(error(
                v.span().start,
                format!("{what} must be [x, y], found {} numbers", v.get_ref().len()),
            ));
        };
        let fits = |c: i64| (0..=u32::MAX as i64).contains(&c);
        if fits(x) && fits(y) {
            Ok(Cell::new(x as u32, y as u32))
        } else {
            Err(error(
                v.span().start,
                format!(
                    "{what} [{x}, {y}] is off the {}x{} map",
                    grid.width(),
                    grid.height()
                ),
            ))
        }
    };
    let mut tasks = Vec::new();
    let mut robots: Vec<RobotSpec> = Vec::new();
    for (i, r) in raw.robots.iter().enumerate() {
        let start = to_cell(&r.start, "start")?;
        let goal = to_cell(&r.goal, "goal")?;
        tasks.push(Task { start, goal });
        check_task(
            &grid,
            &tasks,
            origin,
            (line_of(r.start.span().start), line_of(r.goal.span().start)),
        )?;
        let priority = match &r.priority {
            None => (i + 1) as u32,
            Some(p) if (1..=u32::MAX as i64).contains(p.get_ref()) => *p.get_ref() as u32,
            Some(p) => {
                return Err(error(
                    p.span().start,
                    format!("priority must be 1 or more, found {}", p.get_ref()),
                ))
            }
        };
        if let Some(other) = robots.iter().find(|o| o.priority == priority) {
            let offset = r
                .priority
                .as_ref()
                .map_or(r.start.span().start, |p| p.span().start);
            return Err(error(
                offset,
                format!(
                    "robot {} has priority {priority}, like robot {}",
                    i + 1,
                    other.id
                ),
            ));
        }
        robots.push(RobotSpec {
            id: i + 1,
            start,
            goal,
            priority,
        });
    }

    let table_error = |table: &str, span: std::ops::Range<usize>, e: crate::control::ParamError| {
        error(span.start, format!("[{table}] {e}"))
    };
    let (body, body_span) = match raw.body {
        Some(b) => (*b.get_ref(), b.span()),
        None => (BodyParams::default(), map_span.clone()),
    };
    body.check(cell_m)
        .map_err(|e| table_error("body", body_span.clone(), e))?;
    let (controller, controller_span) = match raw.controller {
        Some(c) => (*c.get_ref(), c.span()),
        None => (ControllerGains::default(), map_span.clone()),
    };
    controller
        .check()
        .map_err(|e| table_error("controller", controller_span, e))?;
    check_pace(&body, &controller, step_s, cell_m)
        .map_err(|e| table_error("body", body_span, e))?;

    let mut obstacles: Vec<ScriptedObstacle> = Vec::new();
    let mut scripted_steps = 0;
    for o in &raw.obstacles {
        let obstacle = check_obstacle(&grid, o, scripted_steps, &error)?;
        scripted_steps += timeline_len(&obstacle);
        obstacles.push(obstacle);
    }

    Ok(Scenario {
        name: raw.name.unwrap_or_else(|| {
            Path::new(origin)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "scenario".to_string())
        }),
        origin: origin.to_string(),
        grid,
        map_source,
        robots,
        step_s,
        cell_m,
        body,
        controller,
        obstacles,
    })
}

/// How many steps the obstacles' timelines may add up to. [`ScriptedObstacle::cells_per_step`]
/// holds one cell per step up to the last waypoint, and the planner and every robot process
/// build that for each obstacle, so without a bound a ten-byte waypoint like `[1, 1,
/// 4000000000]` would ask for tens of gigabytes.
pub const MAX_OBSTACLE_STEPS: u64 = 1 << 20;

/// The length of an obstacle's [`ScriptedObstacle::cells_per_step`].
fn timeline_len(obstacle: &ScriptedObstacle) -> u64 {
    obstacle
        .waypoints
        .last()
        .map_or(0, |w| u64::from(w.step) + 1)
}

/// Checks one `[[obstacles]]` entry; `steps_before` is the timeline length of the obstacles
/// before it, which counts against [`MAX_OBSTACLE_STEPS`].
fn check_obstacle(
    grid: &Grid,
    raw: &RawObstacle,
    steps_before: u64,
    error: &dyn Fn(usize, String) -> MapError,
) -> Result<ScriptedObstacle, MapError> {
    let at = raw.waypoints.span().start;
    let mut waypoints: Vec<Waypoint> = Vec::new();
    for &[x, y, step] in raw.waypoints.get_ref() {
        let in_range = |v: i64| (0..=u32::MAX as i64).contains(&v);
        if !(in_range(x) && in_range(y) && in_range(step)) {
            return Err(error(
                at,
                format!("obstacle waypoint [{x}, {y}, {step}] has a negative value"),
            ));
        }
        let w = Waypoint {
            cell: Cell::new(x as u32, y as u32),
            step: step as u32,
        };
        if !grid.is_free(w.cell) {
            return Err(error(
                at,
                format!("obstacle waypoint {} is off the map or on a wall", w.cell),
            ));
        }
        if let Some(p) = waypoints.last() {
            if w.step <= p.step || p.cell.manhattan(w.cell) > 1 {
                return Err(error(
                    at,
                    format!(
                        "obstacle waypoint {} at step {} does not follow {} at step {}: \
                         steps must increase and cells be neighbours",
                        w.cell, w.step, p.cell, p.step
                    ),
                ));
            }
        }
        if steps_before + u64::from(w.step) + 1 > MAX_OBSTACLE_STEPS {
            return Err(error(
                at,
                format!(
                    "obstacle waypoint {} at step {} is too late: the obstacles' timelines \
                     may add up to {MAX_OBSTACLE_STEPS} steps at most",
                    w.cell, w.step
                ),
            ));
        }
        waypoints.push(w);
    }
    if waypoints.is_empty() {
        return Err(error(
            at,
            "an obstacle needs at least one waypoint".to_string(),
        ));
    }
    Ok(ScriptedObstacle { waypoints })
}

/// Parses an inline ASCII map. Besides the MovingAI characters, `#` is a wall.
fn parse_rows(
    rows: &Spanned<String>,
    origin: &str,
    line_of: &dyn Fn(usize) -> usize,
) -> Result<Grid, MapError> {
    // TOML drops the newline right after an opening `"""`, so the first row is on the line
    // after the key.
    let text = rows.get_ref();
    let first_line = line_of(rows.span().start) + usize::from(!text.is_empty());
    let lines: Vec<(usize, &str)> = text
        .lines()
        .enumerate()
        .map(|(i, l)| (first_line + i, l.trim_end_matches('\r').trim()))
        .filter(|(_, l)| !l.is_empty())
        .collect();
    let Some(&(_, first)) = lines.first() else {
        return Err(MapError::Scenario {
            path: origin.to_string(),
            line: first_line,
            message: "the inline map has no rows".to_string(),
        });
    };
    let width = first.chars().count();
    let mut free = Vec::new();
    for &(line, row) in &lines {
        let found = row.chars().count();
        if found != width {
            return Err(MapError::RowLength {
                path: origin.to_string(),
                line,
                expected: width,
                found,
            });
        }
        for (column, ch) in row.chars().enumerate() {
            free.push(match ch {
                '.' | 'G' | 'S' => true,
                '@' | 'O' | 'T' | 'W' | '#' => false,
                _ => {
                    return Err(MapError::UnknownCharacter {
                        path: origin.to_string(),
                        line,
                        column: column + 1,
                        ch,
                    })
                }
            });
        }
    }
    if width > 1 << 14 || lines.len() > 1 << 14 {
        return Err(MapError::Scenario {
            path: origin.to_string(),
            line: first_line,
            message: "the inline map is larger than 16384 cells a side".to_string(),
        });
    }
    Ok(Grid::from_free(width as u32, lines.len() as u32, free))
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

    #[test]
    fn obstacle_cells_wait_then_move() {
        let o = ScriptedObstacle {
            waypoints: vec![
                Waypoint {
                    cell: Cell::new(1, 1),
                    step: 1,
                },
                Waypoint {
                    cell: Cell::new(2, 1),
                    step: 3,
                },
            ],
        };
        let c = o.cells_per_step();
        assert_eq!(
            c,
            vec![
                Cell::new(1, 1),
                Cell::new(1, 1),
                Cell::new(1, 1),
                Cell::new(2, 1)
            ]
        );
    }
}
