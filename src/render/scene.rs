//! The drawn model: what every figure shows, built from a solution or a trace.
//!
//! Building a scene is where input is checked, so that the drawing code can index without
//! fear: every cell lies on the map, every path has at least one cell, every frame has one
//! pose per robot and only finite numbers.

use crate::map::{Cell, Grid};
use crate::solution_file::SolutionFile;
use crate::trace::{Trace, TracePlan, TRACE_VERSION};

use super::RenderError;

/// Figures cannot usefully show more than this many cells a side, and the limit keeps a
/// hostile file from asking for a gigantic image.
const MAX_SIDE: usize = 4096;

/// A plan that starts later than this many steps is treated as broken input rather than
/// padded out (the padding would be allocated).
const MAX_PLAN_START_STEP: f64 = 1_000_000.0;

/// The driven path keeps a new point only once the body has moved this far (cells), so a
/// 20 Hz trace does not turn into megabytes of SVG.
const DRIVEN_MIN_STEP_CELLS: f64 = 0.02;

/// What the time axis counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeUnit {
    /// Plan steps (a solution has no clock).
    Step,
    /// Simulated seconds (a trace).
    Second,
}

impl TimeUnit {
    pub fn label(self) -> &'static str {
        match self {
            TimeUnit::Step => "steps",
            TimeUnit::Second => "s",
        }
    }
}

/// One robot as drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneRobot {
    /// 1-based, scenario order.
    pub id: usize,
    pub start: Cell,
    /// Where it was meant to go; `None` when an unsolved robot's goal is not known.
    pub goal: Option<Cell>,
    /// Its cell at every plan step from step 0 (step k is at time k·step_s); never empty.
    /// After the last cell the robot stays there.
    pub plan: Vec<Cell>,
    /// It has no path (it stays where it is, a static obstacle for the others).
    pub stuck: bool,
    /// The body's centre over the run, in cell units (metres / cell_m; a cell's centre is at
    /// x + 0.5); empty without a trace.
    pub driven_cells: Vec<[f64; 2]>,
}

impl SceneRobot {
    /// The step at which it reaches the cell it then keeps (its plan's end without the
    /// trailing waits on that cell).
    pub fn arrival_step(&self) -> usize {
        let Some(last) = self.plan.last() else {
            return 0;
        };
        self.plan
            .iter()
            .rposition(|c| c != last)
            .map_or(0, |i| i + 1)
    }
}

/// The poses of all bodies at one instant, in cell units.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneFrame {
    pub t_s: f64,
    /// Per robot: x and y in cells (centre of cell x at x + 0.5), heading in radians from +x
    /// towards +y.
    pub poses_cells: Vec<[f64; 3]>,
    pub waiting: Vec<bool>,
}

/// Everything a figure draws. [`Scene::from_solution`] and [`Scene::from_trace`] check their
/// input and guarantee what the figures rely on: every plan has a cell, every cell lies on
/// the grid, every frame has one pose and one waiting flag per robot. A scene built by hand
/// must keep the same promises; the figures do not panic on a broken one, but may leave a
/// robot out or draw it at the origin.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    pub name: String,
    pub grid: Grid,
    /// Duration of one plan step in the time unit (1 for solutions).
    pub step: f64,
    pub time_unit: TimeUnit,
    /// Body radius in cells.
    pub radius_cells: f64,
    pub robots: Vec<SceneRobot>,
    /// Recorded poses in time order; empty for a solution.
    pub frames: Vec<SceneFrame>,
}

impl Scene {
    /// A scene from a `fleet plan` solution on `grid`. `goals`, when known (from the
    /// solution's scenario or scen), gives every robot's goal in scenario order, so that an
    /// unsolved robot's figure shows where it could not go; a solved robot's goal is the end
    /// of its path either way.
    pub fn from_solution(
        file: &SolutionFile,
        grid: Grid,
        goals: Option<&[Cell]>,
    ) -> Result<Scene, RenderError> {
        check_size(&grid)?;
        let solved = file.solved_flags();
        let mut robots = Vec::with_capacity(file.paths.len());
        for (index, path) in file.cell_paths().into_iter().enumerate() {
            let id = index + 1;
            let (&start, &end) = match (path.first(), path.last()) {
                (Some(s), Some(e)) => (s, e),
                _ => return Err(RenderError::EmptyPath { robot: id }),
            };
            for &cell in &path {
                check_cell(&grid, id, "path cell", cell)?;
            }
            let stuck = !solved[index];
            let goal = match goals.and_then(|g| g.get(index)) {
                Some(&g) => Some(g),
                None if stuck => None,
                None => Some(end),
            };
            if let Some(g) = goal {
                check_cell(&grid, id, "goal", g)?;
            }
            robots.push(SceneRobot {
                id,
                start,
                goal,
                plan: path,
                stuck,
                driven_cells: Vec::new(),
            });
        }
        if robots.is_empty() {
            return Err(RenderError::NoRobots);
        }
        Ok(Scene {
            name: display_name(&file.map),
            grid,
            step: 1.0,
            time_unit: TimeUnit::Step,
            radius_cells: 0.3,
            robots,
            frames: Vec::new(),
        })
    }

    /// A scene from a run trace: each robot's plan is the plans it published, each taking
    /// over from its start time (a replan replaces the rest of the previous one), and its
    /// driven path and poses come from the frames.
    pub fn from_trace(trace: &Trace) -> Result<Scene, RenderError> {
        if trace.version != TRACE_VERSION {
            return Err(RenderError::TraceVersion {
                found: trace.version,
                expected: TRACE_VERSION,
            });
        }
        for (name, value) in [
            ("cell_m", trace.cell_m),
            ("step_s", trace.step_s),
            ("radius_m", trace.radius_m),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(RenderError::BadScale { name, value });
            }
        }
        let grid = grid_from_rows(&trace.grid_rows)?;
        let count = trace.robots.len();
        if count == 0 {
            return Err(RenderError::NoRobots);
        }
        let mut plans: Vec<Vec<&TracePlan>> = vec![Vec::new(); count];
        for plan in &trace.plans {
            match plan.robot.checked_sub(1).and_then(|i| plans.get_mut(i)) {
                Some(list) => list.push(plan),
                None => {
                    return Err(RenderError::UnknownRobot {
                        robot: plan.robot,
                        count,
                    })
                }
            }
        }
        let frames = scene_frames(trace, count)?;
        let mut robots = Vec::with_capacity(count);
        for (index, robot) in trace.robots.iter().enumerate() {
            if robot.id != index + 1 {
                return Err(RenderError::RobotIds {
                    index,
                    id: robot.id,
                });
            }
            let start = Cell::new(robot.start[0], robot.start[1]);
            let goal = Cell::new(robot.goal[0], robot.goal[1]);
            check_cell(&grid, robot.id, "start", start)?;
            check_cell(&grid, robot.id, "goal", goal)?;
            let (plan, stuck) = effective_plan(&grid, robot.id, start, &plans[index], trace)?;
            robots.push(SceneRobot {
                id: robot.id,
                start,
                goal: Some(goal),
                plan,
                stuck,
                driven_cells: driven_path(&frames, index),
            });
        }
        Ok(Scene {
            name: trace.name.clone(),
            grid,
            step: trace.step_s,
            time_unit: TimeUnit::Second,
            radius_cells: trace.radius_m / trace.cell_m,
            robots,
            frames,
        })
    }

    /// The time by which everything has happened: the last plan step or the last frame.
    pub fn horizon(&self) -> f64 {
        let plan_end = self
            .robots
            .iter()
            .map(|r| r.plan.len().saturating_sub(1))
            .max()
            .unwrap_or(0) as f64
            * self.step;
        let frame_end = self.frames.last().map_or(0.0, |f| f.t_s);
        plan_end.max(frame_end)
    }

    pub fn stuck_count(&self) -> usize {
        self.robots.iter().filter(|r| r.stuck).count()
    }

    /// One line for a figure's title: name, robots, stuck, makespan.
    pub fn caption(&self) -> String {
        let makespan = self
            .robots
            .iter()
            .filter(|r| !r.stuck)
            .map(SceneRobot::arrival_step)
            .max()
            .unwrap_or(0);
        let mut text = format!(
            "{} · {} robot{} · makespan {makespan} steps",
            self.name,
            self.robots.len(),
            if self.robots.len() == 1 { "" } else { "s" }
        );
        match self.stuck_count() {
            0 => {}
            n => text.push_str(&format!(" · {n} without a path")),
        }
        text
    }
}

/// Parses map rows (`.` free, `@` blocked; MovingAI's other letters are accepted too).
pub fn grid_from_rows(rows: &[String]) -> Result<Grid, RenderError> {
    let Some(first) = rows.first() else {
        return Err(RenderError::EmptyMap);
    };
    let width = first.chars().count();
    if width == 0 {
        return Err(RenderError::EmptyMap);
    }
    if width > MAX_SIDE || rows.len() > MAX_SIDE {
        return Err(RenderError::MapTooLarge {
            width,
            height: rows.len(),
        });
    }
    let mut free = Vec::with_capacity(width * rows.len());
    for (row, text) in rows.iter().enumerate() {
        let found = text.chars().count();
        if found != width {
            return Err(RenderError::RaggedRow {
                row,
                expected: width,
                found,
            });
        }
        for (column, ch) in text.chars().enumerate() {
            free.push(match ch {
                '.' | 'G' | 'S' => true,
                '@' | 'O' | 'T' | 'W' => false,
                _ => return Err(RenderError::UnknownCharacter { row, column, ch }),
            });
        }
    }
    Ok(Grid::from_free(width as u32, rows.len() as u32, free))
}

/// A short name for a figure: a map path's file stem, or the name as it is.
fn display_name(map: &str) -> String {
    std::path::Path::new(map)
        .file_stem()
        .and_then(|s| s.to_str())
        .filter(|s| !s.is_empty())
        .unwrap_or(map)
        .to_string()
}

fn check_size(grid: &Grid) -> Result<(), RenderError> {
    let (width, height) = (grid.width() as usize, grid.height() as usize);
    if width > MAX_SIDE || height > MAX_SIDE {
        return Err(RenderError::MapTooLarge { width, height });
    }
    if grid.is_empty() {
        return Err(RenderError::EmptyMap);
    }
    Ok(())
}

fn check_cell(
    grid: &Grid,
    robot: usize,
    what: &'static str,
    cell: Cell,
) -> Result<(), RenderError> {
    if grid.contains(cell) {
        Ok(())
    } else {
        Err(RenderError::OffMap {
            robot,
            what,
            x: cell.x,
            y: cell.y,
            width: grid.width(),
            height: grid.height(),
        })
    }
}

/// The cells a robot was meant to occupy per step, from all its plans in the order they were
/// published: a plan starting at step k replaces everything from step k on. An empty plan
/// ("no path") holds the robot where it is from then on. Returns the cells and whether the
/// last word was "no path" (or there was no plan at all).
fn effective_plan(
    grid: &Grid,
    robot: usize,
    start: Cell,
    plans: &[&TracePlan],
    trace: &Trace,
) -> Result<(Vec<Cell>, bool), RenderError> {
    let mut cells = vec![start];
    let mut stuck = plans.is_empty();
    for plan in plans {
        let from = plan.t0_s / trace.step_s;
        if !(from.is_finite() && (0.0..=MAX_PLAN_START_STEP).contains(&from)) {
            return Err(RenderError::BadPlanTime {
                robot,
                t0_s: plan.t0_s,
            });
        }
        let from = from.round() as usize;
        let last = cells.last().copied().unwrap_or(start);
        if plan.cells.is_empty() {
            cells.resize(from + 1, last);
            stuck = true;
            continue;
        }
        cells.resize(from, last);
        for &[x, y] in &plan.cells {
            let cell = Cell::new(x, y);
            check_cell(grid, robot, "plan cell", cell)?;
            cells.push(cell);
        }
        stuck = false;
    }
    Ok((cells, stuck))
}

/// The trace's frames in cell units, checked.
fn scene_frames(trace: &Trace, count: usize) -> Result<Vec<SceneFrame>, RenderError> {
    let mut frames = Vec::with_capacity(trace.frames.len());
    for (index, frame) in trace.frames.iter().enumerate() {
        if frame.poses.len() != count {
            return Err(RenderError::FrameSize {
                frame: index,
                what: "poses",
                expected: count,
                found: frame.poses.len(),
            });
        }
        // An empty waiting list means nobody waits; any other length is a broken trace.
        if !frame.waiting.is_empty() && frame.waiting.len() != count {
            return Err(RenderError::FrameSize {
                frame: index,
                what: "waiting flags",
                expected: count,
                found: frame.waiting.len(),
            });
        }
        let finite = frame.t_s.is_finite() && frame.poses.iter().flatten().all(|v| v.is_finite());
        if !finite {
            return Err(RenderError::NotFinite { frame: index });
        }
        frames.push(SceneFrame {
            t_s: frame.t_s,
            poses_cells: frame
                .poses
                .iter()
                .map(|&[x, y, h]| [x / trace.cell_m, y / trace.cell_m, h])
                .collect(),
            waiting: if frame.waiting.is_empty() {
                vec![false; count]
            } else {
                frame.waiting.clone()
            },
        });
    }
    frames.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    Ok(frames)
}

/// One robot's body positions, thinned to points at least `DRIVEN_MIN_STEP_CELLS` apart
/// (the last one is always kept).
fn driven_path(frames: &[SceneFrame], index: usize) -> Vec<[f64; 2]> {
    let mut points: Vec<[f64; 2]> = Vec::new();
    for frame in frames {
        let Some(&[x, y, _]) = frame.poses_cells.get(index) else {
            continue;
        };
        match points.last() {
            Some(&[px, py]) if (x - px).hypot(y - py) < DRIVEN_MIN_STEP_CELLS => {}
            _ => points.push([x, y]),
        }
    }
    let final_pose = frames.last().and_then(|f| f.poses_cells.get(index));
    if let (Some(&[x, y, _]), Some(&last)) = (final_pose, points.last()) {
        if [x, y] != last {
            points.push([x, y]);
        }
    }
    points
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::trace::{TraceFrame, TraceRobot};

    pub(crate) fn rows(text: &str) -> Vec<String> {
        text.lines().map(str::to_string).collect()
    }

    /// A 5x3 corridor map with two robots: robot 1 drives right along row 1 waiting once,
    /// robot 2 has no path.
    pub(crate) fn small_trace() -> Trace {
        let cells = vec![[1, 1], [2, 1], [2, 1], [3, 1]];
        let mut frames = Vec::new();
        for k in 0..=6 {
            let t_s = k as f64 * 0.5;
            let x = 1.5 + (t_s / 1.5).min(2.0);
            frames.push(TraceFrame {
                t_s,
                poses: vec![[x, 1.5, 0.0], [0.5, 1.5, 0.0]],
                waiting: vec![k == 3, false],
            });
        }
        Trace {
            version: TRACE_VERSION,
            name: "corridor".to_string(),
            grid_rows: rows("@@@@@\n.....\n@@@@@"),
            cell_m: 1.0,
            step_s: 1.0,
            radius_m: 0.3,
            robots: vec![
                TraceRobot {
                    id: 1,
                    start: [1, 1],
                    goal: [3, 1],
                    priority: 1,
                },
                TraceRobot {
                    id: 2,
                    start: [0, 1],
                    goal: [4, 1],
                    priority: 2,
                },
            ],
            plans: vec![
                TracePlan {
                    robot: 1,
                    epoch: 0,
                    t0_s: 0.0,
                    cells,
                },
                TracePlan {
                    robot: 2,
                    epoch: 0,
                    t0_s: 0.0,
                    cells: Vec::new(),
                },
            ],
            frames,
            events: Vec::new(),
        }
    }

    #[test]
    fn rows_parse_into_a_grid() {
        let grid = grid_from_rows(&rows("@.@\n...")).unwrap();
        assert_eq!((grid.width(), grid.height()), (3, 2));
        assert!(!grid.is_free(Cell::new(0, 0)));
        assert!(grid.is_free(Cell::new(1, 0)));
    }

    #[test]
    fn ragged_and_unknown_rows_are_errors() {
        assert!(matches!(
            grid_from_rows(&rows("...\n..")),
            Err(RenderError::RaggedRow { row: 1, .. })
        ));
        assert!(matches!(
            grid_from_rows(&rows("..x")),
            Err(RenderError::UnknownCharacter { column: 2, .. })
        ));
        assert!(matches!(grid_from_rows(&[]), Err(RenderError::EmptyMap)));
    }

    #[test]
    fn trace_scene_has_plans_driven_paths_and_stuck_robot() {
        let scene = Scene::from_trace(&small_trace()).unwrap();
        assert_eq!(scene.robots[0].plan.len(), 4);
        assert_eq!(scene.robots[0].arrival_step(), 3);
        assert!(!scene.robots[0].stuck);
        assert!(scene.robots[1].stuck);
        assert_eq!(scene.robots[1].plan, vec![Cell::new(0, 1)]);
        assert_eq!(scene.robots[0].driven_cells.first(), Some(&[1.5, 1.5]));
        assert_eq!(scene.robots[0].driven_cells.last(), Some(&[3.5, 1.5]));
        assert_eq!(scene.horizon(), 3.0);
    }

    #[test]
    fn a_replan_replaces_the_rest_of_the_plan() {
        let mut trace = small_trace();
        trace.plans.push(TracePlan {
            robot: 1,
            epoch: 1,
            t0_s: 1.0,
            cells: vec![[2, 1], [2, 1], [2, 1], [3, 1]],
        });
        let scene = Scene::from_trace(&trace).unwrap();
        let xs: Vec<u32> = scene.robots[0].plan.iter().map(|c| c.x).collect();
        assert_eq!(xs, vec![1, 2, 2, 2, 3]);
    }

    #[test]
    fn broken_traces_are_errors_not_panics() {
        let mut t = small_trace();
        t.version = 99;
        assert!(matches!(
            Scene::from_trace(&t),
            Err(RenderError::TraceVersion { found: 99, .. })
        ));
        let mut t = small_trace();
        t.frames[2].poses.pop();
        assert!(matches!(
            Scene::from_trace(&t),
            Err(RenderError::FrameSize { frame: 2, .. })
        ));
        let mut t = small_trace();
        t.plans[0].cells.push([40, 1]);
        assert!(matches!(
            Scene::from_trace(&t),
            Err(RenderError::OffMap { x: 40, .. })
        ));
        let mut t = small_trace();
        t.plans[0].robot = 7;
        assert!(matches!(
            Scene::from_trace(&t),
            Err(RenderError::UnknownRobot { robot: 7, .. })
        ));
        let mut t = small_trace();
        t.frames[1].poses[0][0] = f64::NAN;
        assert!(matches!(
            Scene::from_trace(&t),
            Err(RenderError::NotFinite { frame: 1 })
        ));
        let mut t = small_trace();
        t.plans[0].t0_s = f64::INFINITY;
        assert!(matches!(
            Scene::from_trace(&t),
            Err(RenderError::BadPlanTime { robot: 1, .. })
        ));
        let mut t = small_trace();
        t.cell_m = 0.0;
        assert!(matches!(
            Scene::from_trace(&t),
            Err(RenderError::BadScale { name: "cell_m", .. })
        ));
    }
}
