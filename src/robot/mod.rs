//! The robot agent: one robot's side of the planning protocol and its execution, as a state
//! machine that the caller feeds with received messages and steps with an explicit sim time.
//! It does no IO, so the whole protocol can be run in one test process; `fleet-robot` wires
//! it to the bus.
//!
//! Life of a robot (DESIGN.md, planning protocol):
//! 1. **Waiting for reservations**: it plans epoch E as soon as it holds an epoch-E path from
//!    every robot above it in the priority order (robot 1 plans at once), with the same
//!    reservation table, RPP rule and planner as `fleet plan`.
//! 2. **Planned**: its path (or a no-path record) is published; it waits for the paths of
//!    every robot of the epoch. With all of them it runs [`next_round`]: when a robot without
//!    a path is crossed by a robot above it, a repair round follows as epoch E+1 with the
//!    round's new order (robots above the first changed rank re-send their paths unchanged,
//!    stuck robots send a no-path record, the rest plan again). Every process computes the same rounds from the same paths, so they
//!    agree without a coordinator.
//! 3. **Executing** the final epoch's path (see [`execute`]), or **no path**: stand still.
//! 4. **Arrived** on its goal.

pub mod execute;

use std::collections::BTreeMap;

use crate::control::{Pose, WheelSpeeds};
use crate::map::{CellIndex, Grid, Scenario, Task};
use crate::plan::{
    next_round, plan_robot, reservations_for, rpp_avoid, Instance, PlanSettings, Round, Workspace,
};
use crate::protocol::{Phase, ReceivedPath, ReceivedStatus};

pub use execute::{dependencies, Dependency, Execution, Progress};

/// What the agent was built from that cannot work.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AgentError {
    #[error("robot id {id} is not one of the scenario's robots 1 to {robots}")]
    UnknownRobot { id: usize, robots: usize },
    #[error("the runtime plans one priority order; --restarts {restarts} is for `fleet plan`")]
    RestartsUnsupported { restarts: u32 },
}

/// A path the agent wants published.
#[derive(Debug, Clone, PartialEq)]
pub struct OutgoingPath {
    pub epoch: u32,
    pub t0_s: f64,
    pub cells: Vec<CellIndex>,
    pub no_path: bool,
}

/// What one step of the agent asks its caller to do.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Actions {
    pub publish: Option<OutgoingPath>,
    /// Wheel speeds for this control tick (only when a pose was given).
    pub wheels: Option<WheelSpeeds>,
    /// The status changed since the last step and should be sent.
    pub status_changed: bool,
}

/// The scenario, the way every process sees it.
#[derive(Debug, Clone)]
struct Problem {
    grid: Grid,
    tasks: Vec<Task>,
    obstacles: Vec<Vec<CellIndex>>,
    scenario: Scenario,
}

impl Problem {
    fn instance(&self) -> Instance<'_> {
        Instance {
            grid: &self.grid,
            tasks: &self.tasks,
            obstacles: &self.obstacles,
            frozen: &[],
        }
    }
}

/// One robot's agent.
pub struct Agent {
    me: usize,
    problem: Problem,
    settings: PlanSettings,
    workspace: Workspace,
    phase: Phase,
    epoch: u32,
    round: Round,
    /// Every robot's received paths by epoch.
    paths: Vec<BTreeMap<u32, ReceivedPath>>,
    /// Every robot's newest status.
    statuses: Vec<Option<ReceivedStatus>>,
    published: Option<u32>,
    execution: Option<Execution>,
    /// The epoch whose plan is being executed.
    final_epoch: Option<u32>,
    status_changed: bool,
    planned_at_s: Option<f64>,
    /// The final epoch's paths (a no-path robot: its one cell), and who stands on which cell
    /// at which step of them.
    final_cells: Vec<Vec<CellIndex>>,
    occupant: std::collections::HashMap<(CellIndex, u32), usize>,
}

impl Agent {
    /// The agent of robot `id` (1-based) of `scenario`.
    pub fn new(scenario: &Scenario, id: usize, settings: PlanSettings) -> Result<Self, AgentError> {
        let n = scenario.robots.len();
        if id == 0 || id > n {
            return Err(AgentError::UnknownRobot { id, robots: n });
        }
        if settings.restarts > 0 {
            return Err(AgentError::RestartsUnsupported {
                restarts: settings.restarts,
            });
        }
        let grid = scenario.grid.clone();
        let obstacles = scenario.obstacle_paths();
        Ok(Self {
            me: id - 1,
            problem: Problem {
                tasks: scenario.tasks(),
                grid,
                obstacles,
                scenario: scenario.clone(),
            },
            settings,
            workspace: Workspace::new(),
            phase: Phase::WaitingForReservations,
            epoch: 0,
            round: Round::first(&scenario.priority_order(), n),
            paths: vec![BTreeMap::new(); n],
            statuses: vec![None; n],
            published: None,
            execution: None,
            final_epoch: None,
            status_changed: true,
            planned_at_s: None,
            final_cells: Vec::new(),
            occupant: std::collections::HashMap::new(),
        })
    }

    /// 0-based index of this robot.
    pub fn index(&self) -> usize {
        self.me
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    pub fn epoch(&self) -> u32 {
        self.epoch
    }

    /// The step of its current path the robot has reached (0 before it moves).
    pub fn step_reached(&self) -> u32 {
        self.execution.as_ref().map_or(0, Execution::step_reached)
    }

    /// True while the next move waits on another robot.
    pub fn is_waiting(&self) -> bool {
        self.execution.as_ref().is_some_and(Execution::is_waiting)
    }

    /// The newest epoch received from `robot`, for validating what it sends next.
    pub fn newest_epoch_of(&self, robot: usize) -> Option<u32> {
        self.paths[robot].keys().next_back().copied()
    }

    pub fn newest_status_epoch_of(&self, robot: usize) -> Option<u32> {
        self.statuses[robot].map(|s| s.epoch)
    }

    /// Takes in a validated path (its own included, as it comes back over the bus).
    pub fn on_path(&mut self, path: ReceivedPath) {
        if path.robot < self.paths.len() {
            self.paths[path.robot].insert(path.epoch, path);
        }
    }

    /// Takes in a validated status.
    pub fn on_status(&mut self, status: ReceivedStatus) {
        if let Some(slot) = self.statuses.get_mut(status.robot) {
            *slot = Some(status);
        }
    }

    /// Robot `r`'s path for `epoch`, if received.
    fn path_of(&self, r: usize, epoch: u32) -> Option<&ReceivedPath> {
        self.paths[r].get(&epoch)
    }

    fn set_phase(&mut self, phase: Phase) {
        if self.phase != phase {
            self.phase = phase;
            self.status_changed = true;
        }
    }

    /// Advances the protocol at sim time `now_s`. `pose` is this robot's body pose from the
    /// newest world sample when a control tick is due, `None` otherwise.
    pub fn step(&mut self, now_s: f64, pose: Option<Pose>) -> Actions {
        let mut actions = Actions::default();
        if self.final_epoch.is_none() {
            actions.publish = self.plan_if_ready(now_s);
            self.settle_epoch();
        }
        if let (Some(exec), Some(pose)) = (self.execution.as_mut(), pose) {
            let final_epoch = self.final_epoch.unwrap_or(0);
            let statuses = &self.statuses;
            let n = statuses.len();
            let obstacles_start = n;
            let step_s = self.problem.scenario.step_s;
            let progress_of = |r: usize| -> Progress {
                if r >= obstacles_start {
                    // Scripted obstacles keep their schedule from sim time 0.
                    let reached = (now_s / step_s).floor().max(0.0) as u32;
                    return Progress {
                        reached,
                        ready: false,
                    };
                }
                match statuses[r] {
                    Some(s) if s.epoch == final_epoch => Progress {
                        reached: s.step_reached,
                        ready: s.ready,
                    },
                    Some(s) if s.epoch > final_epoch => Progress {
                        reached: u32::MAX,
                        ready: false,
                    },
                    _ => Progress::default(),
                }
            };
            let me = self.me;
            let occupant = &self.occupant;
            let paths = &self.final_cells;
            // Walks the chain of robots that each follow the next in step k. Only a chain that
            // comes back to this robot (the plan rotates robots around a cycle of cells) may
            // move together, once every member is going or ready; any other followed robot
            // must have left the cell first, as distance is what keeps followers safe.
            let followed_goes = |first: usize, k: u32| -> bool {
                let mut r = first;
                for _ in 0..=n {
                    let p = progress_of(r);
                    if !(p.ready && p.reached + 1 == k) {
                        return false;
                    }
                    let Some(&into) = paths[r].get(k as usize) else {
                        return false;
                    };
                    match occupant.get(&(into, k - 1)) {
                        Some(&q) if q == me => return true,
                        Some(&q) if paths[q].get(k as usize).is_some_and(|&c| c != into) => r = q,
                        _ => return false,
                    }
                }
                false
            };
            let before = (exec.step_reached(), exec.is_waiting(), exec.is_ready());
            let command = exec.control(now_s, pose, &progress_of, &followed_goes);
            actions.wheels = Some(command.wheels);
            if (exec.step_reached(), exec.is_waiting(), exec.is_ready()) != before {
                self.status_changed = true;
            }
            if exec.is_done(now_s) && self.phase == Phase::Executing {
                self.set_phase(Phase::Arrived);
            }
        } else if pose.is_some() {
            // No plan to follow yet (or no path): hold still.
            actions.wheels = Some(WheelSpeeds::STOP);
        }
        actions.status_changed = std::mem::take(&mut self.status_changed);
        actions
    }

    /// Plans (or re-sends, or declares itself stuck) for the current epoch once every robot
    /// above has its epoch-E path in.
    fn plan_if_ready(&mut self, now_s: f64) -> Option<OutgoingPath> {
        if self.published == Some(self.epoch) {
            return None;
        }
        let epoch = self.epoch;
        // The order is the round's: a crossed robot that found no path moves up in a repair
        // round, exactly as in `plan_in_order`.
        let my_rank = self.round.order.iter().position(|&a| a == self.me)?;
        let start = self.problem.grid.index(self.problem.tasks[self.me].start);
        let outgoing = if epoch > 0 && my_rank < self.round.keep_before {
            // Kept from the round before: the same path again, under the new epoch.
            let previous = self.path_of(self.me, epoch - 1)?;
            OutgoingPath {
                epoch,
                t0_s: now_s,
                cells: previous.cells.clone(),
                no_path: previous.no_path,
            }
        } else if self.round.stuck[self.me] {
            OutgoingPath {
                epoch,
                t0_s: now_s,
                cells: vec![start],
                no_path: true,
            }
        } else {
            let above = &self.round.order[..my_rank];
            let keep = self.round.keep_before;
            let mut reserved = Vec::with_capacity(above.len());
            for (rank, &a) in above.iter().enumerate() {
                // Mirrors `plan_in_order`: kept robots are reserved as they are (a stuck one
                // as its start); of the rest, stuck robots are already static in the table.
                if rank >= keep && self.round.stuck[a] {
                    continue;
                }
                let p = self.path_of(a, epoch)?;
                reserved.push((a, (!p.no_path).then_some(p.cells.as_slice())));
            }
            let instance = self.problem.instance();
            let table = reservations_for(&instance, &self.settings, &self.round, reserved);
            let avoid = rpp_avoid(&instance, &self.settings, &self.round, self.me);
            let outcome = plan_robot(
                &instance,
                &self.settings,
                &table,
                avoid.as_deref(),
                self.me,
                &mut self.workspace,
            );
            match outcome.path {
                Some(cells) => OutgoingPath {
                    epoch,
                    t0_s: now_s,
                    cells,
                    no_path: false,
                },
                None => OutgoingPath {
                    epoch,
                    t0_s: now_s,
                    cells: vec![start],
                    no_path: true,
                },
            }
        };
        self.published = Some(epoch);
        self.planned_at_s = Some(now_s);
        self.set_phase(Phase::Planned);
        // Its own path counts as received at once; the bus echo is then a duplicate.
        self.on_path(ReceivedPath {
            robot: self.me,
            epoch,
            t0_s: outgoing.t0_s,
            cells: outgoing.cells.clone(),
            no_path: outgoing.no_path,
        });
        Some(outgoing)
    }

    /// With every epoch-E path in: either a repair round follows, or epoch E is final and
    /// execution begins.
    fn settle_epoch(&mut self) {
        let n = self.paths.len();
        let epoch = self.epoch;
        if self.published != Some(epoch) {
            return;
        }
        let Some(all): Option<Vec<&ReceivedPath>> =
            (0..n).map(|r| self.path_of(r, epoch)).collect()
        else {
            return;
        };
        let outcomes: Vec<Option<Vec<CellIndex>>> = all
            .iter()
            .map(|p| (!p.no_path).then(|| p.cells.clone()))
            .collect();
        let t0_s = all.iter().map(|p| p.t0_s).fold(0.0, f64::max);
        let instance = self.problem.instance();
        match next_round(&instance, &self.settings, &self.round, &outcomes) {
            Some(round) => {
                self.round = round;
                self.epoch += 1;
                self.set_phase(Phase::WaitingForReservations);
            }
            None => self.begin_execution(epoch, t0_s, &outcomes),
        }
    }

    fn begin_execution(&mut self, epoch: u32, t0_s: f64, outcomes: &[Option<Vec<CellIndex>>]) {
        self.final_epoch = Some(epoch);
        self.final_cells = (0..outcomes.len())
            .map(|r| {
                self.path_of(r, epoch)
                    .map(|p| p.cells.clone())
                    .unwrap_or_default()
            })
            .collect();
        for (r, cells) in self.final_cells.iter().enumerate() {
            for (t, &c) in cells.iter().enumerate() {
                self.occupant.insert((c, t as u32), r);
            }
        }
        let Some(mine) = outcomes[self.me].clone() else {
            self.set_phase(Phase::NoPath);
            return;
        };
        let mut others: Vec<Option<&[CellIndex]>> = outcomes
            .iter()
            .enumerate()
            .map(|(r, p)| if r == self.me { None } else { p.as_deref() })
            .collect();
        others.extend(self.problem.obstacles.iter().map(|o| Some(o.as_slice())));
        let deps = dependencies(&mine, &others);
        let s = &self.problem.scenario;
        match Execution::new(
            mine,
            deps,
            t0_s,
            &self.problem.grid,
            s.step_s,
            s.cell_m,
            &s.body,
            &s.controller,
        ) {
            Ok(execution) => {
                self.execution = Some(execution);
                self.set_phase(Phase::Executing);
            }
            Err(e) => {
                tracing::error!(robot = self.me + 1, error = %e, "cannot follow the plan");
                self.set_phase(Phase::Failed);
            }
        }
    }

    /// Whom to wake after publishing the path of the current epoch: `Some(robot)` when it
    /// planned and the next robot in the round's order is the only one that can act on it
    /// now; `None` to wake everyone (the last planner, whose path completes the epoch, and
    /// re-sent or stuck records of a repair round, which arrive in any order).
    pub fn successor(&self) -> Option<usize> {
        let order = &self.round.order;
        let rank = order.iter().position(|&a| a == self.me)?;
        let kept = self.epoch > 0 && rank < self.round.keep_before;
        if kept || self.round.stuck[self.me] {
            return None;
        }
        order.get(rank + 1).copied()
    }

    /// The status to publish now.
    pub fn status(&self, heartbeat: u64, now_s: f64) -> ReceivedStatus {
        ReceivedStatus {
            robot: self.me,
            phase: self.phase,
            epoch: self.final_epoch.unwrap_or(self.epoch),
            step_reached: self.step_reached(),
            heartbeat,
            sim_time_s: now_s,
            waiting: self.is_waiting(),
            ready: self.execution.as_ref().is_some_and(Execution::is_ready),
        }
    }

    /// The final epoch's path of every robot, once execution has begun (for tests and tools).
    pub fn final_paths(&self) -> Option<Vec<Vec<CellIndex>>> {
        let e = self.final_epoch?;
        (0..self.paths.len())
            .map(|r| self.path_of(r, e).map(|p| p.cells.clone()))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::parse_scenario;
    use crate::plan::plan_in_order;

    /// Runs the agents of a scenario in one process, delivering every published path to all
    /// of them in a scrambled order, and returns each robot's final path.
    fn run_protocol(scenario: &Scenario, settings: PlanSettings) -> Vec<Option<Vec<CellIndex>>> {
        let n = scenario.robots.len();
        // Start the agents in reverse priority order so that late planners are exercised.
        let mut agents: Vec<Agent> = (1..=n)
            .map(|id| Agent::new(scenario, id, settings).unwrap())
            .collect();
        let mut inbox: Vec<ReceivedPath> = Vec::new();
        for _round in 0..(4 * n + 8) {
            for i in (0..n).rev() {
                let actions = agents[i].step(0.0, None);
                if let Some(p) = actions.publish {
                    inbox.push(ReceivedPath {
                        robot: i,
                        epoch: p.epoch,
                        t0_s: p.t0_s,
                        cells: p.cells,
                        no_path: p.no_path,
                    });
                }
            }
            for p in inbox.drain(..) {
                for a in agents.iter_mut() {
                    a.on_path(p.clone());
                }
            }
            if agents.iter().all(|a| a.final_epoch.is_some()) {
                break;
            }
        }
        let finals: Vec<_> = agents.iter().map(|a| a.final_paths().unwrap()).collect();
        assert!(finals.windows(2).all(|w| w[0] == w[1]), "agents disagree");
        (0..n)
            .map(|r| {
                let e = agents[r].final_epoch.unwrap();
                agents[r]
                    .path_of(r, e)
                    .and_then(|p| (!p.no_path).then(|| p.cells.clone()))
            })
            .collect()
    }

    fn reference(scenario: &Scenario, settings: PlanSettings) -> Vec<Option<Vec<CellIndex>>> {
        let tasks = scenario.tasks();
        let obstacles: Vec<Vec<CellIndex>> = scenario
            .obstacles
            .iter()
            .map(|o| {
                o.cells_per_step()
                    .iter()
                    .map(|&c| scenario.grid.index(c))
                    .collect()
            })
            .collect();
        let instance = Instance {
            grid: &scenario.grid,
            tasks: &tasks,
            obstacles: &obstacles,
            frozen: &[],
        };
        plan_in_order(
            &instance,
            &scenario.priority_order(),
            &settings,
            &mut Workspace::new(),
        )
        .paths
    }

    #[test]
    fn the_protocol_reproduces_plan_in_order_on_maze1() {
        let s = Scenario::default_scenario();
        let settings = PlanSettings::default();
        assert_eq!(run_protocol(&s, settings), reference(&s, settings));
    }

    #[test]
    fn a_crossed_stuck_robot_triggers_a_repair_round_that_matches_plan_in_order() {
        // Robot 2 (below) is walled in, so it finds no path; robot 1's shortest route runs
        // through robot 2's start, so a repair round must route robot 1 around it.
        let text = r#"
[map]
rows = """
#########
#.....#.#
#.###.###
#.....###
#########
"""
[[robots]]
start = [1, 1]
goal = [5, 1]
[[robots]]
start = [3, 1]
goal = [7, 1]
"#;
        let s = parse_scenario(text, "t.toml", std::path::Path::new(".")).unwrap();
        let settings = PlanSettings::default();
        let expected = reference(&s, settings);
        assert_eq!(
            expected[0].as_ref().map(Vec::len),
            Some(9),
            "robot 1 detours"
        );
        assert_eq!(expected[1], None);
        assert_eq!(run_protocol(&s, settings), expected);
    }

    #[test]
    fn rpp_and_priorities_from_the_file_are_honoured() {
        let text = crate::map::DEFAULT_SCENARIO_TOML
            .replace(
                "start = [1, 1]\ngoal = [9, 7]",
                "start = [1, 1]\ngoal = [9, 7]\npriority = 3",
            )
            .replace(
                "start = [5, 3]\ngoal = [5, 5]",
                "start = [5, 3]\ngoal = [5, 5]\npriority = 1",
            )
            .replace(
                "start = [9, 1]\ngoal = [1, 7]",
                "start = [9, 1]\ngoal = [1, 7]\npriority = 2",
            );
        let s = parse_scenario(&text, "t.toml", std::path::Path::new(".")).unwrap();
        let settings = PlanSettings {
            rpp: true,
            ..PlanSettings::default()
        };
        assert_eq!(run_protocol(&s, settings), reference(&s, settings));
    }

    /// Plans with the protocol, then drives every body in a [`crate::sim::World`] at the
    /// control rate; `paused(robot, t)` freezes a robot's controller (its body coasts to a
    /// stop by the watchdog), as a slow or stalled process would. Returns (collisions, time).
    fn drive(scenario: &Scenario, paused: &dyn Fn(usize, f64) -> bool) -> (usize, f64) {
        use crate::sim::{SimSettings, World};
        let n = scenario.robots.len();
        let settings = PlanSettings::default();
        let mut agents: Vec<Agent> = (1..=n)
            .map(|id| Agent::new(scenario, id, settings).unwrap())
            .collect();
        for _ in 0..(4 * n + 8) {
            let mut sent = Vec::new();
            for (i, a) in agents.iter_mut().enumerate() {
                if let Some(p) = a.step(0.0, None).publish {
                    sent.push(ReceivedPath {
                        robot: i,
                        epoch: p.epoch,
                        t0_s: p.t0_s,
                        cells: p.cells,
                        no_path: p.no_path,
                    });
                }
            }
            for p in sent {
                agents.iter_mut().for_each(|a| a.on_path(p.clone()));
            }
        }
        let mut world = World::new(scenario, SimSettings::default()).unwrap();
        let dt = 1.0 / scenario.controller.control_hz;
        let mut heartbeat = 0;
        while world.time_s() < 200.0 {
            let now = world.time_s();
            let poses = world.poses().to_vec();
            let mut statuses = Vec::new();
            for (i, a) in agents.iter_mut().enumerate() {
                if paused(i, now) {
                    continue;
                }
                let actions = a.step(now, Some(poses[i]));
                if let Some(w) = actions.wheels {
                    world.set_wheels(i, w, now).unwrap();
                }
                heartbeat += 1;
                statuses.push(a.status(heartbeat, now));
            }
            for st in statuses {
                agents.iter_mut().for_each(|a| a.on_status(st));
            }
            if agents.iter().all(|a| a.phase().is_final()) {
                break;
            }
            world.step(dt);
        }
        let reached: Vec<u32> = agents.iter().map(Agent::step_reached).collect();
        let stuck: Vec<String> = agents
            .iter()
            .filter(|a| a.phase() != Phase::Arrived)
            .map(|a| {
                let open: Vec<_> = a
                    .execution
                    .as_ref()
                    .map(|e| e.pending_dependencies().to_vec())
                    .unwrap_or_default()
                    .into_iter()
                    .filter(|d| reached[d.robot] < d.step || d.simultaneous)
                    .map(|d| (d.robot, d.step, reached[d.robot]))
                    .collect();
                format!(
                    "robot index {} {:?} reached {} waits for (robot index, step, reached) {open:?}",
                    a.me,
                    a.phase(),
                    a.step_reached(),
                )
            })
            .collect();
        assert!(stuck.is_empty(), "{stuck:#?}");
        for e in world.collision_events().iter().take(6) {
            eprintln!("{e:?}");
        }
        (world.collisions(), world.time_s())
    }

    #[test]
    fn maze1_robots_drive_to_their_goals_without_contact() {
        let (collisions, t) = drive(&Scenario::default_scenario(), &|_, _| false);
        assert_eq!(collisions, 0);
        assert!(t < 40.0, "took {t} s");
    }

    #[test]
    fn warehouse_64_robots_drive_to_their_goals_without_contact() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/warehouse-64.toml");
        let s = crate::map::read_scenario(std::path::Path::new(path)).unwrap();
        let (collisions, _) = drive(&s, &|_, _| false);
        assert_eq!(collisions, 0);
    }

    #[test]
    fn a_stalled_robot_costs_time_not_a_collision() {
        // Robot 1 (highest priority, crossing the middle) freezes for 6 s early on: everyone
        // whose plan follows it through a cell must wait for it.
        let stalled = |r: usize, t: f64| r == 0 && (2.0..8.0).contains(&t);
        let (collisions, t_stalled) = drive(&Scenario::default_scenario(), &stalled);
        assert_eq!(collisions, 0);
        let (_, t_free) = drive(&Scenario::default_scenario(), &|_, _| false);
        assert!(t_stalled > t_free);
    }
}
