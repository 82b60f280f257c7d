//! The robot agent: one robot's side of the planning protocol, its execution and its part in
//! fault handling, as a state machine that the caller feeds with received messages and steps
//! with an explicit sim time. It does no IO, so the whole protocol can be run in one test
//! process; `fleet-robot` wires it to the bus.
//!
//! Life of a robot (DESIGN.md, planning protocol):
//! 1. **Joining**: it waits for the first world sample, which says what generation the run
//!    is in and whether its body is free, lost (it was restarted) or driven by another
//!    process (then it stops).
//! 2. **Waiting for reservations**: it plans epoch E as soon as it holds an epoch-E path from
//!    every robot above it in the priority order (robot 1 plans at once), with the same
//!    reservation table, RPP rule and planner as `fleet plan`.
//! 3. **Planned**: its path (or a no-path record) is published; it waits for the paths of
//!    every robot of the epoch. With all of them it runs [`next_round`]: when a robot without
//!    a path is crossed by a robot above it, a repair round follows as epoch E+1 with the
//!    round's new order (robots above the first changed rank re-send their paths unchanged,
//!    stuck robots send a no-path record, the rest plan again). Every process computes the
//!    same rounds from the same paths, so they agree without a coordinator.
//! 4. **Executing** the final epoch's path (see [`execute`]), or **no path**: stand still.
//! 5. **Arrived** on its goal.
//!
//! Faults (DESIGN.md, faults). The simulator declares a robot lost when its process dies, is
//! replaced, or stays silent past the failure timeout: it freezes the body and starts a new
//! *generation*, stamped on every world sample. Every robot that sees a new generation
//! **halts** (finishes the move it is in, so it rests on a cell), reports that cell, and, once
//! every member has, plans the generation like epoch 0: from the cells they halted on, in
//! the same priority order, with the lost bodies' cells as static obstacles. A generation's
//! plan starts [`REPLAN_LEAD_STEPS`] steps after the generation began, a time every process
//! computes alike. A lost robot's process that comes back (restarted, or woken from a long
//! pause) **rejoins**: once the generation's plan is settled it plans from where its body
//! stands around every committed path, starting [`JOIN_MARGIN_STEPS`] steps from now, and
//! publishes that path into the same epoch; the others add it to their action dependencies
//! and the simulator hands the body back to it.

pub mod execute;

use std::time::Instant;

use crate::control::{Pose, WheelSpeeds};
use crate::map::{Cell, CellIndex, Grid, Scenario, Task};
use crate::plan::{
    next_round, plan_robot, replan_robot, reservations_for, reserve_outcome, rpp_avoid, Instance,
    PlanSettings, ReservationTable, Round, Workspace,
};
use crate::protocol::{Phase, ReceivedPath, ReceivedStatus, Stamp};

pub use execute::{dependencies, Dependency, Execution, Progress};

/// Steps between the moment a lost robot plans its way back and the first move of that
/// path: time for every other robot to receive the path and wait for it where they must.
pub const JOIN_MARGIN_STEPS: u32 = 3;
/// A generation after the first begins executing its plan this many steps after the step in
/// which it began: time for every robot to halt and plan.
pub const REPLAN_LEAD_STEPS: u32 = 3;
/// A lost robot that finds no way back tries again after this many steps.
const REJOIN_RETRY_STEPS: f64 = 2.0;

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
    pub stamp: Stamp,
    pub t0_s: f64,
    pub cells: Vec<CellIndex>,
    pub no_path: bool,
    pub rejoin: bool,
    /// For a rejoin: the world's rejoin count it was planned with.
    pub rejoin_base: u32,
}

impl OutgoingPath {
    /// The path as robot `robot` (0-based) run by `incarnation` sends it, as its receivers
    /// take it in.
    pub fn received(&self, robot: usize, incarnation: u32) -> ReceivedPath {
        ReceivedPath {
            robot,
            stamp: self.stamp,
            t0_s: self.t0_s,
            cells: self.cells.clone(),
            no_path: self.no_path,
            rejoin: self.rejoin,
            incarnation,
            rejoin_base: self.rejoin_base,
        }
    }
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

/// One body as a world sample shows it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyState {
    pub pose: Pose,
    /// Declared lost by the simulator: frozen, obeying nobody.
    pub lost: bool,
    /// The incarnation whose commands drive it (0: none).
    pub owner: u32,
    /// The rejoin count at which its rejoin path was accepted (0: none), see
    /// [`crate::protocol::BodyPose::plan_seq`].
    pub plan_seq: u32,
}

/// What the agent takes from a world sample.
#[derive(Debug, Clone, Copy)]
pub struct WorldInfo<'a> {
    pub now_s: f64,
    pub generation: u32,
    pub generation_start_s: f64,
    /// Rejoin paths accepted in this generation so far.
    pub rejoins: u32,
    /// One per robot, index = id − 1.
    pub bodies: &'a [BodyState],
}

/// The agent's standing in the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// No world sample yet.
    Joining,
    /// It plans and drives its body.
    Member,
    /// Its body is declared lost; it is working its way back (see the module doc).
    Lost,
    /// Another process drives its body: this one must stop.
    Replaced { by: u32 },
}

/// The cells a body covers: every free cell within its radius (and a small margin) of its
/// centre. A frozen body blocks these for every later plan.
pub fn body_cells(grid: &Grid, pose: Pose, radius_m: f64, cell_m: f64) -> Vec<CellIndex> {
    let reach_m = radius_m + 0.05 * cell_m;
    let cx = (pose.x_m() / cell_m).floor() as i64;
    let cy = (pose.y_m() / cell_m).floor() as i64;
    let mut cells = Vec::new();
    for y in cy - 1..=cy + 1 {
        for x in cx - 1..=cx + 1 {
            if x < 0 || y < 0 || x >= grid.width() as i64 || y >= grid.height() as i64 {
                continue;
            }
            let cell = Cell::new(x as u32, y as u32);
            if !grid.is_free(cell) {
                continue;
            }
            let (x0, y0) = (x as f64 * cell_m, y as f64 * cell_m);
            let nx = pose.x_m().clamp(x0, x0 + cell_m);
            let ny = pose.y_m().clamp(y0, y0 + cell_m);
            let inside = x == cx && y == cy;
            if inside || (pose.x_m() - nx).hypot(pose.y_m() - ny) < reach_m {
                cells.push(grid.index(cell));
            }
        }
    }
    cells
}

/// Scripted obstacles from absolute step `offset` on (each stays on its last cell after its
/// script ends).
fn obstacles_from(obstacles: &[Vec<CellIndex>], offset: usize) -> Vec<Vec<CellIndex>> {
    obstacles
        .iter()
        .map(|o| match o.get(offset..) {
            Some(rest) if !rest.is_empty() => rest.to_vec(),
            _ => o.last().map(|&c| vec![c]).unwrap_or_default(),
        })
        .collect()
}

/// One search whose result is unused, against what is reserved so far: it computes the
/// robot's distance table and touches the search's memory, so that its turn in the planning
/// chain is the search alone, not a fresh process's first page faults and allocations.
fn warm_up(
    instance: &Instance,
    settings: &PlanSettings,
    round: &Round,
    me: usize,
    table: &ReservationTable,
    workspace: &mut Workspace,
) {
    let avoid = rpp_avoid(instance, settings, round, me);
    plan_robot(instance, settings, table, avoid.as_deref(), me, workspace);
}

/// The cell whose square holds a body's centre, if it is on the map.
fn cell_under(grid: &Grid, pose: Pose, cell_m: f64) -> Option<CellIndex> {
    let (x, y) = ((pose.x_m() / cell_m).floor(), (pose.y_m() / cell_m).floor());
    if x < 0.0 || y < 0.0 || x >= grid.width() as f64 || y >= grid.height() as f64 {
        return None;
    }
    let cell = Cell::new(x as u32, y as u32);
    grid.is_free(cell).then(|| grid.index(cell))
}

/// A robot's own rejoin path: the path, the plan it joins (every robot's path), its t0 and
/// the world's rejoin count it was planned with.
type OwnRejoin = (Vec<CellIndex>, Vec<Vec<CellIndex>>, f64, u32);

/// One generation's planning problem and progress.
#[derive(Debug, Clone)]
struct Generation {
    number: u32,
    /// When its plan's step 0 is due; `None` in generation 0, whose paths say it.
    t0_s: Option<f64>,
    /// Robots that plan in it (not lost when it began).
    members: Vec<bool>,
    /// Cells of lost bodies, static obstacles.
    frozen: Vec<CellIndex>,
    /// Scripted obstacles from the generation's step 0 on.
    obstacles: Vec<Vec<CellIndex>>,
    /// The absolute step (since sim time 0) of the generation's step 0.
    step_offset: u32,
    /// Every member's task from where it starts; known in generation 0, and once every
    /// member has reported the cell it halted on afterwards.
    tasks: Option<Vec<Task>>,
    round: Round,
    epoch: u32,
}

impl Generation {
    fn stamp(&self) -> Stamp {
        Stamp::new(self.number, self.epoch)
    }
}

/// One robot's agent.
pub struct Agent {
    me: usize,
    incarnation: u32,
    grid: Grid,
    scenario: Scenario,
    base_tasks: Vec<Task>,
    base_obstacles: Vec<Vec<CellIndex>>,
    settings: PlanSettings,
    workspace: Workspace,
    phase: Phase,
    role: Role,
    gen: Generation,
    /// Every robot's received paths by stamp.
    paths: Vec<StampedPaths>,
    /// Every robot's newest status.
    statuses: Vec<Option<ReceivedStatus>>,
    published: Option<Stamp>,
    execution: Option<Execution>,
    /// The stamp whose plan `execution` follows.
    final_stamp: Option<Stamp>,
    /// The cell this robot's plan of the current generation starts from.
    start_cell: CellIndex,
    status_changed: bool,
    /// The plan being executed: every robot's cells (empty for robots outside it). Who stands
    /// on a cell at a step is found by looking through them: it is asked only while a robot
    /// waits on a chain of robots moving in the same step, and an index of every (cell, step)
    /// cost 0.27 MiB per robot process at 128 robots for the whole run.
    final_cells: Vec<Vec<CellIndex>>,
    /// The newest world sample's bodies.
    bodies: Vec<BodyState>,
    /// The newest world's rejoin count.
    world_rejoins: u32,
    next_rejoin_s: f64,
    /// Others' rejoin paths, until the simulator accepts them.
    pending_rejoins: Vec<ReceivedPath>,
    /// This robot's own rejoin, published and awaiting the simulator's word.
    my_rejoin: Option<OwnRejoin>,
    /// The table this robot will plan the current stamp against, with the robots above it
    /// reserved so far.
    partial_table: Option<PartialTable>,
    /// Whether the process has run its warm-up search (see `plan_if_ready`).
    warmed_up: bool,
    /// Where the planning step of the last path this robot planned went.
    last_planning: PlanningTime,
}

/// Where a robot's planning step went, for the log line of the path it published: taking in
/// the paths above it that were still unreserved at its turn, and its own search.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PlanningTime {
    /// Paths reserved in the step that planned (the rest were taken in while waiting).
    pub reserved_at_turn: u32,
    pub reserve_us: u64,
    pub search_us: u64,
}

/// One robot's received paths, oldest stamp first: a handful, one per epoch it planned. A
/// sorted `Vec`, not a `BTreeMap`, whose first node alone keeps room for eleven (0.1 MiB per
/// robot process at 128 robots, for maps that mostly hold one path).
#[derive(Debug, Clone, Default)]
struct StampedPaths(Vec<ReceivedPath>);

impl StampedPaths {
    fn newest_stamp(&self) -> Option<Stamp> {
        self.0.last().map(|p| p.stamp)
    }

    fn get(&self, stamp: &Stamp) -> Option<&ReceivedPath> {
        let i = self.0.binary_search_by_key(stamp, |p| p.stamp).ok()?;
        Some(&self.0[i])
    }

    /// Stores `path`, in place of one of the same stamp.
    fn insert(&mut self, path: ReceivedPath) {
        match self.0.binary_search_by_key(&path.stamp, |p| p.stamp) {
            Ok(i) => self.0[i] = path,
            Err(i) => self.0.insert(i, path),
        }
    }
}

/// A reservation table under construction for one stamp.
struct PartialTable {
    stamp: Stamp,
    table: ReservationTable,
    /// Per robot: its path (or start) of `stamp` is in the table.
    reserved: Vec<bool>,
}

impl PartialTable {
    /// The table of `stamp` with nothing of the robots reserved yet.
    fn empty(stamp: Stamp, instance: &Instance, settings: &PlanSettings, round: &Round) -> Self {
        Self {
            stamp,
            table: reservations_for(instance, settings, round, []),
            reserved: vec![false; instance.tasks.len()],
        }
    }
}

impl Agent {
    /// The agent of robot `id` (1-based) of `scenario`, run by the process `incarnation`.
    pub fn new(
        scenario: &Scenario,
        id: usize,
        settings: PlanSettings,
        incarnation: u32,
    ) -> Result<Self, AgentError> {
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
        let tasks = scenario.tasks();
        let obstacles = scenario.obstacle_paths();
        let start_cell = grid.index(tasks[id - 1].start);
        Ok(Self {
            me: id - 1,
            incarnation,
            gen: Generation {
                number: 0,
                t0_s: None,
                members: vec![true; n],
                frozen: Vec::new(),
                obstacles: obstacles.clone(),
                step_offset: 0,
                tasks: Some(tasks.clone()),
                round: Round::first(&scenario.priority_order(), n),
                epoch: 0,
            },
            grid,
            scenario: scenario.clone(),
            base_tasks: tasks,
            base_obstacles: obstacles,
            settings,
            workspace: Workspace::new(),
            phase: Phase::Joining,
            role: Role::Joining,
            paths: vec![StampedPaths::default(); n],
            statuses: vec![None; n],
            published: None,
            execution: None,
            final_stamp: None,
            start_cell,
            status_changed: true,
            final_cells: Vec::new(),
            bodies: Vec::new(),
            world_rejoins: 0,
            next_rejoin_s: f64::NEG_INFINITY,
            pending_rejoins: Vec::new(),
            my_rejoin: None,
            partial_table: None,
            warmed_up: false,
            last_planning: PlanningTime::default(),
        })
    }

    /// What needs the scenario alone, done at start-up before the run begins: the table this
    /// robot plans the first epoch against (nothing reserved yet) and the warm-up search, so
    /// that the moment the run starts, a hundred robots are not all computing their distance
    /// tables on the cores the head of the planning chain needs.
    pub fn prepare(&mut self) {
        let stamp = self.gen.stamp();
        let Some(tasks) = self.gen.tasks.as_deref() else {
            return;
        };
        if self.warmed_up || self.partial_table.is_some() {
            return;
        }
        let instance = Instance {
            grid: &self.grid,
            tasks,
            obstacles: &self.gen.obstacles,
            frozen: &self.gen.frozen,
        };
        let round = &self.gen.round;
        let partial = PartialTable::empty(stamp, &instance, &self.settings, round);
        warm_up(
            &instance,
            &self.settings,
            round,
            self.me,
            &partial.table,
            &mut self.workspace,
        );
        self.warmed_up = true;
        self.partial_table = Some(partial);
    }

    /// 0-based index of this robot.
    pub fn index(&self) -> usize {
        self.me
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    pub fn role(&self) -> Role {
        self.role
    }

    /// The generation and epoch it is planning or executing.
    pub fn stamp(&self) -> Stamp {
        match self.final_stamp {
            Some(f) if f.generation == self.gen.number => f,
            _ => self.gen.stamp(),
        }
    }

    /// The step of its current path the robot has reached (0 before it moves, and while it
    /// has no plan of its current stamp).
    pub fn step_reached(&self) -> u32 {
        if self.final_stamp != Some(self.stamp()) {
            return 0;
        }
        self.execution.as_ref().map_or(0, Execution::step_reached)
    }

    /// True while the next move waits on another robot.
    pub fn is_waiting(&self) -> bool {
        self.execution.as_ref().is_some_and(Execution::is_waiting)
    }

    /// The newest stamp received from `robot`, for validating what it sends next.
    pub fn newest_stamp_of(&self, robot: usize) -> Option<Stamp> {
        self.paths[robot].newest_stamp()
    }

    pub fn newest_status_stamp_of(&self, robot: usize) -> Option<Stamp> {
        self.statuses[robot].map(|s| s.stamp)
    }

    /// Takes in a validated path (its own included, as it comes back over the bus).
    pub fn on_path(&mut self, path: ReceivedPath) {
        if path.robot >= self.paths.len() {
            return;
        }
        if path.rejoin && path.robot != self.me {
            // It binds once the simulator has accepted it (see `on_world`).
            self.pending_rejoins.push(path.clone());
        }
        self.paths[path.robot].insert(path);
    }

    /// Takes in a validated status.
    pub fn on_status(&mut self, status: ReceivedStatus) {
        if let Some(slot) = self.statuses.get_mut(status.robot) {
            *slot = Some(status);
        }
    }

    /// Takes in a validated world sample: the run's generation and who drives which body.
    pub fn on_world(&mut self, world: &WorldInfo) {
        let Some(&body) = world.bodies.get(self.me) else {
            return;
        };
        self.bodies.clear();
        self.bodies.extend_from_slice(world.bodies);
        self.world_rejoins = world.rejoins;
        if let Some((_, _, _, base)) = self.my_rejoin {
            let fresh = world.generation == self.gen.number;
            if fresh && body.plan_seq == base + 1 {
                // Accepted: the path binds, for this robot as for every other.
                if let Some((cells, plan, t0_s, _)) = self.my_rejoin.take() {
                    let stamp = self.published.unwrap_or_default();
                    self.begin_execution(stamp, t0_s, plan, Some(cells));
                }
            } else if !fresh || world.rejoins > base {
                // Another rejoin came first (or a new generation): plan again around it.
                self.my_rejoin = None;
                self.published = None;
                self.next_rejoin_s = f64::NEG_INFINITY;
            }
        }
        let mine = body.owner == 0 || body.owner == self.incarnation;
        match self.role {
            Role::Replaced { .. } => {}
            Role::Joining => {
                if body.lost {
                    self.become_lost(world);
                } else if mine {
                    self.role = Role::Member;
                    if world.generation > 0 {
                        self.start_generation(world);
                    } else {
                        self.set_phase(Phase::WaitingForReservations);
                    }
                }
                // Otherwise another process drives the body: wait (the runtime gives up
                // after a while, see `Agent::owner_conflict`).
            }
            Role::Member => {
                if body.lost {
                    self.become_lost(world);
                } else if !mine {
                    self.replaced(body.owner);
                } else if world.generation > self.gen.number {
                    self.start_generation(world);
                }
            }
            Role::Lost => {
                if !body.lost && body.owner == self.incarnation {
                    // The simulator took the rejoin path (or admitted it into a new
                    // generation): the body is this process's again.
                    self.role = Role::Member;
                    if self.execution.is_none() {
                        let s = &self.scenario;
                        if let Some(here) = cell_under(&self.grid, body.pose, s.cell_m) {
                            self.start_cell = here;
                        }
                    }
                    if self.execution.is_some() {
                        self.set_phase(Phase::Executing);
                    }
                    if world.generation > self.gen.number {
                        self.start_generation(world);
                    }
                } else if !body.lost && body.owner != 0 {
                    self.replaced(body.owner);
                } else if world.generation > self.gen.number {
                    // A newer generation: whatever way back was planned is void.
                    self.become_lost(world);
                }
            }
        }
        self.apply_accepted_rejoins();
    }

    /// Others' rejoin paths that the simulator has accepted join the plan being executed.
    fn apply_accepted_rejoins(&mut self) {
        let mut pending = std::mem::take(&mut self.pending_rejoins);
        pending.retain(|p| p.stamp.generation >= self.gen.number);
        let mut waiting = Vec::new();
        for p in pending {
            let accepted = self
                .bodies
                .get(p.robot)
                .is_some_and(|b| b.plan_seq == p.rejoin_base + 1 && !b.lost);
            if !accepted {
                waiting.push(p);
                continue;
            }
            let joins = Some(p.stamp) == self.final_stamp
                && self.final_cells.get(p.robot).is_some_and(|c| c.len() <= 1);
            if joins {
                self.add_to_plan(p.robot, &p.cells);
            }
        }
        self.pending_rejoins = waiting;
    }

    /// The process that drives this robot's body when it is not this one (while joining).
    pub fn owner_conflict(&self) -> Option<u32> {
        if self.role != Role::Joining {
            return None;
        }
        let body = self.bodies.get(self.me)?;
        (!body.lost && body.owner != 0 && body.owner != self.incarnation).then_some(body.owner)
    }

    fn replaced(&mut self, by: u32) {
        tracing::error!(
            robot = self.me + 1,
            by,
            "another process drives this robot's body now; stopping"
        );
        self.role = Role::Replaced { by };
        self.execution = None;
        self.set_phase(Phase::Failed);
    }

    fn become_lost(&mut self, world: &WorldInfo) {
        if self.role != Role::Lost {
            tracing::warn!(
                robot = self.me + 1,
                generation = world.generation,
                "this robot's body was declared lost; working back into the plan"
            );
        }
        self.role = Role::Lost;
        self.execution = None;
        self.final_stamp = None;
        self.published = None;
        self.my_rejoin = None;
        self.final_cells.clear();
        self.gen.number = world.generation;
        self.next_rejoin_s = f64::NEG_INFINITY;
        self.set_phase(Phase::Lost);
    }

    /// A robot was lost: halt, and set up the new generation's planning problem.
    fn start_generation(&mut self, world: &WorldInfo) {
        let n = self.paths.len();
        let s = &self.scenario;
        let hold = match &mut self.execution {
            Some(exec) => {
                exec.halt();
                exec.current_cell()
            }
            None => self.start_cell,
        };
        let members: Vec<bool> = world.bodies.iter().map(|b| !b.lost).collect();
        let mut frozen: Vec<CellIndex> = world
            .bodies
            .iter()
            .filter(|b| b.lost)
            .flat_map(|b| body_cells(&self.grid, b.pose, s.body.radius_m, s.cell_m))
            .collect();
        frozen.sort_unstable();
        frozen.dedup();
        let first_step = (world.generation_start_s / s.step_s).floor().max(0.0) as u32;
        let step_offset = first_step + REPLAN_LEAD_STEPS;
        let obstacles = obstacles_from(&self.base_obstacles, step_offset as usize);
        let order: Vec<usize> = s
            .priority_order()
            .into_iter()
            .filter(|&r| members[r])
            .collect();
        tracing::info!(
            robot = self.me + 1,
            generation = world.generation,
            lost = members.iter().filter(|m| !**m).count(),
            "a robot was lost: halting to replan"
        );
        self.gen = Generation {
            number: world.generation,
            t0_s: Some(step_offset as f64 * s.step_s),
            members,
            frozen,
            obstacles,
            step_offset,
            tasks: None,
            round: Round::first(&order, n),
            epoch: 0,
        };
        self.start_cell = hold;
        self.published = None;
        self.my_rejoin = None;
        self.set_phase(Phase::Halting);
    }

    /// Robot `r`'s path for `stamp`, if received.
    fn path_of(&self, r: usize, stamp: Stamp) -> Option<&ReceivedPath> {
        self.paths[r].get(&stamp)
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
        match self.role {
            Role::Joining | Role::Replaced { .. } => {
                actions.wheels = pose.map(|_| WheelSpeeds::STOP);
                actions.status_changed = std::mem::take(&mut self.status_changed);
                return actions;
            }
            Role::Lost => {
                if self.execution.is_none() && self.my_rejoin.is_none() {
                    actions.publish = self.try_rejoin(now_s);
                }
            }
            Role::Member => {
                if self.phase == Phase::Halting {
                    self.finish_halting();
                }
                let planning = self
                    .final_stamp
                    .is_none_or(|f| f.generation < self.gen.number);
                if self.phase != Phase::Halting && planning {
                    actions.publish = self.plan_if_ready(now_s);
                    self.settle_epoch();
                } else if self.phase == Phase::NoPath
                    && self.gen.number > 0
                    && self.my_rejoin.is_none()
                {
                    // After a loss, what blocked its goal may be a frozen body that comes
                    // back and moves away: look for a way around the committed paths again
                    // now and then, as a rejoining robot does.
                    actions.publish = self.try_rejoin(now_s);
                }
            }
        }
        if let (Some(exec), Some(pose)) = (self.execution.as_mut(), pose) {
            let final_stamp = self.final_stamp.unwrap_or_default();
            let statuses = &self.statuses;
            let n = statuses.len();
            let step_s = self.scenario.step_s;
            let offset = self.gen.step_offset;
            let progress_of = |r: usize| -> Progress {
                if r >= n {
                    // Scripted obstacles keep their schedule from sim time 0.
                    let absolute = (now_s / step_s).floor().max(0.0) as u32;
                    return Progress {
                        reached: absolute.saturating_sub(offset),
                        ready: false,
                    };
                }
                match statuses[r] {
                    Some(s) if s.stamp == final_stamp => Progress {
                        reached: s.step_reached,
                        ready: s.ready,
                    },
                    // A status of another plan says nothing about this one.
                    _ => Progress::default(),
                }
            };
            let me = self.me;
            let paths = &self.final_cells;
            let occupant = |cell: CellIndex, t: u32| {
                paths.iter().position(|p| p.get(t as usize) == Some(&cell))
            };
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
                    let Some(&into) = paths.get(r).and_then(|p| p.get(k as usize)) else {
                        return false;
                    };
                    match occupant(into, k - 1) {
                        Some(q) if q == me => return true,
                        Some(q) if paths[q].get(k as usize).is_some_and(|&c| c != into) => r = q,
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
            // No plan to follow (yet, or no path, or lost): hold still.
            actions.wheels = Some(WheelSpeeds::STOP);
        }
        actions.status_changed = std::mem::take(&mut self.status_changed);
        actions
    }

    /// Halting ends when the body rests on the cell of the move it was in.
    fn finish_halting(&mut self) {
        if self.execution.as_ref().is_some_and(|e| !e.is_settled()) {
            return;
        }
        self.execution = None;
        self.final_stamp = None;
        self.final_cells.clear();
        self.set_phase(Phase::WaitingForReservations);
    }

    /// The generation's tasks: from where every member starts. Known at once in generation
    /// 0; afterwards once every member reported the cell it halted on.
    fn generation_tasks(&mut self) -> Option<()> {
        if self.gen.tasks.is_some() {
            return Some(());
        }
        let mut tasks = self.base_tasks.clone();
        for (r, task) in tasks.iter_mut().enumerate() {
            if !self.gen.members[r] {
                continue;
            }
            let start = if r == self.me {
                self.start_cell
            } else {
                let s = self.statuses[r]?;
                let halted = !matches!(s.phase, Phase::Halting | Phase::Joining | Phase::Lost);
                if s.stamp.generation != self.gen.number || !halted {
                    return None;
                }
                s.cell
            };
            task.start = self.grid.cell(start);
        }
        self.gen.tasks = Some(tasks);
        Some(())
    }

    /// Plans (or re-sends, or declares itself stuck) for the current epoch once every robot
    /// above has its path of the epoch in.
    fn plan_if_ready(&mut self, now_s: f64) -> Option<OutgoingPath> {
        let stamp = self.gen.stamp();
        if self.published == Some(stamp) {
            return None;
        }
        self.generation_tasks()?;
        let epoch = self.gen.epoch;
        let t0_s = self.gen.t0_s.unwrap_or(now_s);
        let round = &self.gen.round;
        // The order is the round's: a crossed robot that found no path moves up in a repair
        // round, exactly as in `plan_in_order`.
        let my_rank = round.order.iter().position(|&a| a == self.me)?;
        let start = self.start_cell;
        let outgoing = if epoch > 0 && my_rank < round.keep_before {
            // Kept from the round before: the same path again, under the new epoch.
            let previous = self.path_of(self.me, Stamp::new(stamp.generation, epoch - 1))?;
            OutgoingPath {
                stamp,
                t0_s,
                cells: previous.cells.clone(),
                no_path: previous.no_path,
                rejoin: false,
                rejoin_base: 0,
            }
        } else if round.stuck[self.me] {
            OutgoingPath {
                stamp,
                t0_s,
                cells: vec![start],
                no_path: true,
                rejoin: false,
                rejoin_base: 0,
            }
        } else {
            let above = &round.order[..my_rank];
            let keep = round.keep_before;
            let tasks = self.gen.tasks.as_deref().unwrap_or(&self.base_tasks);
            let instance = Instance {
                grid: &self.grid,
                tasks,
                obstacles: &self.gen.obstacles,
                frozen: &self.gen.frozen,
            };
            // The table grows as the paths above arrive, so that when the last one comes in
            // only that one is still to reserve: the planning chain then costs each robot
            // its search, as in `plan_in_order`, not a rebuild from every path above it.
            let partial = match &mut self.partial_table {
                Some(p) if p.stamp == stamp => p,
                slot => slot.insert(PartialTable::empty(stamp, &instance, &self.settings, round)),
            };
            let mut complete = true;
            let reserving = Instant::now();
            let mut reserved_now = 0;
            for (rank, &a) in above.iter().enumerate() {
                // Mirrors `plan_in_order`: kept robots are reserved as they are (a stuck one
                // as its start); of the rest, stuck robots are already static in the table.
                if (rank >= keep && round.stuck[a]) || partial.reserved[a] {
                    continue;
                }
                match self.paths[a].get(&stamp) {
                    Some(p) => {
                        let cells = (!p.no_path).then_some(p.cells.as_slice());
                        reserve_outcome(&mut partial.table, &instance, a, cells);
                        partial.reserved[a] = true;
                        reserved_now += 1;
                    }
                    None => complete = false,
                }
            }
            if !complete {
                if !self.warmed_up {
                    self.warmed_up = true;
                    warm_up(
                        &instance,
                        &self.settings,
                        round,
                        self.me,
                        &partial.table,
                        &mut self.workspace,
                    );
                }
                return None;
            }
            let reserve_us = reserving.elapsed().as_micros() as u64;
            let searching = Instant::now();
            let table = &partial.table;
            let avoid = rpp_avoid(&instance, &self.settings, round, self.me);
            // As in `plan_in_order`: a repair round keeps the round before's path when it
            // still fits.
            let previous = (epoch > 0)
                .then(|| self.paths[self.me].get(&Stamp::new(stamp.generation, epoch - 1)))
                .flatten()
                .filter(|p| !p.no_path)
                .map(|p| p.cells.clone());
            let outcome = replan_robot(
                &instance,
                &self.settings,
                table,
                avoid.as_deref(),
                self.me,
                previous.as_deref(),
                &mut self.workspace,
            );
            self.last_planning = PlanningTime {
                reserved_at_turn: reserved_now,
                reserve_us,
                search_us: searching.elapsed().as_micros() as u64,
            };
            match outcome.path {
                Some(cells) => OutgoingPath {
                    stamp,
                    t0_s,
                    cells,
                    no_path: false,
                    rejoin: false,
                    rejoin_base: 0,
                },
                None => OutgoingPath {
                    stamp,
                    t0_s,
                    cells: vec![start],
                    no_path: true,
                    rejoin: false,
                    rejoin_base: 0,
                },
            }
        };
        self.published = Some(stamp);
        self.set_phase(Phase::Planned);
        // Its own path counts as received at once; the bus echo is then a duplicate.
        self.on_path(outgoing.received(self.me, self.incarnation));
        Some(outgoing)
    }

    /// With every member's path of the epoch in: either a repair round follows, or the epoch
    /// is final and execution begins.
    fn settle_epoch(&mut self) {
        let stamp = self.gen.stamp();
        if self.published != Some(stamp) {
            return;
        }
        let n = self.paths.len();
        let mut outcomes: Vec<Option<Vec<CellIndex>>> = vec![None; n];
        let mut t0_s: f64 = 0.0;
        for r in (0..n).filter(|&r| self.gen.members[r]) {
            let Some(p) = self.path_of(r, stamp) else {
                return;
            };
            outcomes[r] = (!p.no_path).then(|| p.cells.clone());
            t0_s = t0_s.max(p.t0_s);
        }
        let t0_s = self.gen.t0_s.unwrap_or(t0_s);
        let tasks = self.gen.tasks.as_deref().unwrap_or(&self.base_tasks);
        let instance = Instance {
            grid: &self.grid,
            tasks,
            obstacles: &self.gen.obstacles,
            frozen: &self.gen.frozen,
        };
        match next_round(&instance, &self.settings, &self.gen.round, &outcomes) {
            Some(round) => {
                self.gen.round = round;
                self.gen.epoch += 1;
                self.set_phase(Phase::WaitingForReservations);
            }
            None => {
                let plan: Vec<Vec<CellIndex>> = (0..n)
                    .map(|r| {
                        self.path_of(r, stamp)
                            .filter(|_| self.gen.members[r])
                            .map(|p| p.cells.clone())
                            .unwrap_or_default()
                    })
                    .collect();
                self.begin_execution(stamp, t0_s, plan, outcomes[self.me].clone());
            }
        }
    }

    /// Follows `mine` (or stands still without one) in the plan `plan` of `stamp`.
    fn begin_execution(
        &mut self,
        stamp: Stamp,
        t0_s: f64,
        plan: Vec<Vec<CellIndex>>,
        mine: Option<Vec<CellIndex>>,
    ) {
        self.final_stamp = Some(stamp);
        self.final_cells = plan;
        // The planning table served its stamp's search only (a later stamp starts a table of
        // its own): a robot should not carry 64 bytes per map cell (0.6 MiB on a 161 x 63
        // warehouse) through the run. Freed here rather than right after the search, where
        // returning its pages would have delayed the path that the next planner waits for.
        self.partial_table = None;
        let Some(mine) = mine else {
            self.execution = None;
            self.set_phase(Phase::NoPath);
            return;
        };
        let deps = self.dependencies_of(&mine);
        let s = &self.scenario;
        match Execution::new(
            mine,
            deps,
            t0_s,
            &self.grid,
            s.step_s,
            s.cell_m,
            &s.body,
            &s.controller,
        ) {
            Ok(execution) => {
                self.execution = Some(execution);
                if self.role == Role::Member {
                    self.set_phase(Phase::Executing);
                }
            }
            Err(e) => {
                tracing::error!(robot = self.me + 1, error = %e, "cannot follow the plan");
                self.set_phase(Phase::Failed);
            }
        }
    }

    /// The action dependencies of `mine` on every other path of the plan being executed and
    /// on the scripted obstacles.
    fn dependencies_of(&self, mine: &[CellIndex]) -> Vec<Vec<Dependency>> {
        let mut others: Vec<Option<&[CellIndex]>> = self
            .final_cells
            .iter()
            .enumerate()
            .map(|(r, p)| (r != self.me && p.len() > 1).then_some(p.as_slice()))
            .collect();
        others.extend(self.gen.obstacles.iter().map(|o| Some(o.as_slice())));
        dependencies(mine, &others)
    }

    /// A rejoining robot's path joins the plan being executed.
    fn add_to_plan(&mut self, robot: usize, cells: &[CellIndex]) {
        self.final_cells[robot] = cells.to_vec();
        if let Some(mine) = self.execution.as_ref().map(|e| e.cells().to_vec()) {
            let deps = self.dependencies_of(&mine);
            if let Some(exec) = self.execution.as_mut() {
                exec.set_dependencies(deps);
            }
        }
        tracing::info!(
            robot = self.me + 1,
            rejoined = robot + 1,
            "a lost robot rejoined the plan"
        );
    }

    /// A lost robot's way back: once every robot that is not lost holds its final plan of
    /// the generation, plan from where the body stands around all of them (and the other
    /// lost bodies), starting [`JOIN_MARGIN_STEPS`] steps from now, into the same epoch.
    fn try_rejoin(&mut self, now_s: f64) -> Option<OutgoingPath> {
        if now_s < self.next_rejoin_s || self.bodies.len() != self.paths.len() {
            return None;
        }
        let n = self.paths.len();
        let s = &self.scenario;
        let generation = self.gen.number;
        let mut frozen = Vec::new();
        let mut committed: Vec<(usize, ReceivedPath)> = Vec::new();
        let mut epoch = 0;
        let mut reached = 0;
        for r in (0..n).filter(|&r| r != self.me) {
            let body = self.bodies[r];
            if body.lost {
                frozen.extend(body_cells(&self.grid, body.pose, s.body.radius_m, s.cell_m));
                continue;
            }
            let status = self.statuses[r]?;
            if status.stamp.generation != generation || !status.phase.has_final_plan() {
                return None;
            }
            committed.push((r, self.path_of(r, status.stamp)?.clone()));
            epoch = epoch.max(status.stamp.epoch);
            reached = reached.max(status.step_reached);
        }
        let here = cell_under(&self.grid, self.bodies[self.me].pose, s.cell_m)?;
        let t0_s = committed
            .iter()
            .map(|(_, p)| p.t0_s)
            .fold(self.gen.t0_s.unwrap_or(0.0), f64::max);
        let now_step = ((now_s - t0_s) / s.step_s).ceil().max(0.0) as u32;
        let join = now_step.max(reached) + JOIN_MARGIN_STEPS;
        let mut table = ReservationTable::new(&self.grid, self.settings.separation);
        let absolute = (t0_s / s.step_s).round().max(0.0) as usize + join as usize;
        for o in obstacles_from(&self.base_obstacles, absolute) {
            table.reserve_path(&o);
        }
        for &f in &frozen {
            table.reserve_static(f);
        }
        for (_, p) in &committed {
            if p.no_path {
                table.reserve_static(p.cells[0]);
            } else {
                let from = (join as usize).min(p.cells.len() - 1);
                table.reserve_path(&p.cells[from..]);
            }
        }
        let mut tasks = self.base_tasks.clone();
        tasks[self.me].start = self.grid.cell(here);
        let instance = Instance::new(&self.grid, &tasks);
        let outcome = plan_robot(
            &instance,
            &self.settings,
            &table,
            None,
            self.me,
            &mut self.workspace,
        );
        let limit = crate::protocol::max_path_len(&self.grid);
        let route = match outcome.path {
            Some(route) if join as usize + route.len() <= limit => route,
            _ => {
                tracing::debug!(
                    robot = self.me + 1,
                    "no way into the committed plan yet; trying again shortly"
                );
                self.next_rejoin_s = now_s + REJOIN_RETRY_STEPS * s.step_s;
                return None;
            }
        };
        let mut cells = vec![here; join as usize];
        cells.extend_from_slice(&route);
        let stamp = Stamp::new(generation, epoch);
        let mut plan = vec![Vec::new(); n];
        for (r, p) in &committed {
            plan[*r] = p.cells.clone();
        }
        plan[self.me] = cells.clone();
        self.start_cell = here;
        self.published = Some(stamp);
        // The plan's step 0 is at t0: scripted obstacles from that step on.
        let offset = (t0_s / s.step_s).round().max(0.0) as usize;
        self.gen.step_offset = offset as u32;
        self.gen.obstacles = obstacles_from(&self.base_obstacles, offset);
        self.my_rejoin = Some((cells.clone(), plan, t0_s, self.world_rejoins));
        tracing::info!(
            robot = self.me + 1,
            generation,
            epoch,
            from_step = join,
            "planned a way back into the plan"
        );
        Some(OutgoingPath {
            stamp,
            t0_s,
            cells,
            no_path: false,
            rejoin: true,
            rejoin_base: self.world_rejoins,
        })
    }

    /// The robots this one wakes when it publishes its path of the current epoch: the next
    /// two in the round's order that plan (kept and stuck robots of a round send their
    /// records without waiting for anyone). The first plans next; the second takes in this
    /// path while the first plans (on the other core), so that its own turn finds one path
    /// left to take in. Empty when no robot after this one plans: this path may complete
    /// the epoch, and every robot must hear of it (the caller then wakes everyone, as it
    /// does for rejoins).
    ///
    /// A robot kept from the round before wakes the first planners of the round: with one
    /// wake-up for everyone per record instead, a repair round of 256 robots began with
    /// 256 x 256 wake-ups at once. A stuck robot (not kept) wakes everyone: nobody waits for
    /// its record, so it may come after the last planner's path and complete the epoch
    /// (there are few of them). Waking more robots ahead (1, 2, 4, 8, ... places on)
    /// spreads the taking-in further but costs a wake-up each (a pass costs ~0.1 ms on cold
    /// caches); measured on the warehouse it made the chain slower (32 robots: 9.5 ms
    /// against 7.5 ms; 128: 150 ms against 80 ms), and so did 1, 2, 8 (and 32) places on.
    pub fn woken_on_publish(&self) -> Vec<usize> {
        let round = &self.gen.round;
        let Some(rank) = round.order.iter().position(|&a| a == self.me) else {
            return Vec::new();
        };
        let kept = |r: usize| self.gen.epoch > 0 && r < round.keep_before;
        if round.stuck[self.me] && !kept(rank) {
            return Vec::new();
        }
        round
            .order
            .iter()
            .enumerate()
            .skip(rank + 1)
            .filter(|&(r, &a)| !kept(r) && !round.stuck[a])
            .map(|(_, &a)| a)
            .take(2)
            .collect()
    }

    /// Where the planning step of the last path this robot planned went.
    pub fn last_planning(&self) -> PlanningTime {
        self.last_planning
    }

    /// Whether this robot plans first in the current round (nobody's path to wait for).
    pub fn heads_the_round(&self) -> bool {
        self.gen.round.order.first() == Some(&self.me)
    }

    /// True while the robot waits for nothing but the paths of robots above it in the
    /// current epoch (nothing to drive, the generation's starts known): until its turn it
    /// needs no statuses, and wakes only to take in paths.
    pub fn awaits_paths(&self) -> bool {
        self.phase == Phase::WaitingForReservations && self.nothing_driven_yet()
    }

    /// The generation's starts are known and no plan has been driven, or is being driven.
    fn nothing_driven_yet(&self) -> bool {
        self.gen.tasks.is_some() && self.execution.is_none() && self.final_stamp.is_none()
    }

    /// Whether the robot has published its path of the epoch and waits for the rest of it,
    /// nothing driven yet: what it still needs comes with the last path or record of the
    /// epoch, whose publisher wakes everyone ([`Agent::woken_on_publish`] is empty for it).
    pub fn waits_for_epoch(&self) -> bool {
        self.phase == Phase::Planned && self.nothing_driven_yet()
    }

    /// Whether the robot has anything to take from others' statuses now. Not while it waits
    /// for the paths above it, nor once it has published its path of the epoch and waits for
    /// the rest of the epoch (the generation's starts known, nothing to drive): statuses
    /// matter for driving and for a new generation's start cells, and the queues keep the
    /// newest of each robot. With 256 robots, draining everyone's heartbeats on every pass
    /// while the epoch completes was the robots' largest cost (iceoryx2 looks through every
    /// publisher's connection for each sample taken).
    pub fn needs_statuses(&self) -> bool {
        let waits_for_paths = matches!(self.phase, Phase::WaitingForReservations | Phase::Planned);
        !(waits_for_paths && self.nothing_driven_yet())
    }

    /// Whether others' news can wait: the robot follows the final plan (or is done with it)
    /// and its next move waits on nobody. Others' statuses only ever tell it that they got
    /// further, so an older one holds it back at worst, and the moment its next move does
    /// wait on someone it is no longer unhindered.
    pub fn is_unhindered(&self) -> bool {
        self.phase.has_final_plan() && !self.is_waiting()
    }

    /// The status to publish now.
    pub fn status(&self, heartbeat: u64, now_s: f64) -> ReceivedStatus {
        let current = self.final_stamp == Some(self.stamp());
        ReceivedStatus {
            robot: self.me,
            phase: self.phase,
            stamp: self.stamp(),
            step_reached: self.step_reached(),
            heartbeat,
            sim_time_s: now_s,
            waiting: current && self.is_waiting(),
            ready: current && self.execution.as_ref().is_some_and(Execution::is_ready),
            incarnation: self.incarnation,
            cell: self.start_cell,
        }
    }

    /// The final epoch's path of every robot, once execution has begun (for tests and tools).
    pub fn final_paths(&self) -> Option<Vec<Vec<CellIndex>>> {
        let f = self.final_stamp?;
        (0..self.paths.len())
            .map(|r| self.path_of(r, f).map(|p| p.cells.clone()))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::parse_scenario;
    use crate::plan::plan_in_order;

    /// A generation-0 world in which nobody owns a body yet.
    fn join_all(agents: &mut [Agent], scenario: &Scenario) {
        let bodies: Vec<BodyState> = scenario
            .robots
            .iter()
            .map(|r| BodyState {
                pose: Pose::at_cell(r.start, scenario.cell_m),
                lost: false,
                owner: 0,
                plan_seq: 0,
            })
            .collect();
        let world = WorldInfo {
            now_s: 0.0,
            generation: 0,
            generation_start_s: 0.0,
            rejoins: 0,
            bodies: &bodies,
        };
        for a in agents.iter_mut() {
            a.on_world(&world);
        }
    }

    /// Runs the agents of a scenario in one process, delivering every published path to all
    /// of them in a scrambled order, and returns each robot's final path.
    /// Steps every agent (last first) and hands every path published to all of them, for at
    /// most `rounds` rounds or until every agent's epoch is final.
    fn exchange_until_final(agents: &mut [Agent], rounds: usize) {
        exchange_watching(agents, rounds, |_, _| {});
    }

    /// [`exchange_until_final`], showing `published` each agent that has just published,
    /// with its index.
    fn exchange_watching(
        agents: &mut [Agent],
        rounds: usize,
        mut published: impl FnMut(&Agent, usize),
    ) {
        let mut inbox: Vec<ReceivedPath> = Vec::new();
        for _round in 0..rounds {
            for i in (0..agents.len()).rev() {
                if let Some(p) = agents[i].step(0.0, None).publish {
                    published(&agents[i], i);
                    inbox.push(p.received(i, i as u32 + 1));
                }
            }
            for p in inbox.drain(..) {
                for a in agents.iter_mut() {
                    a.on_path(p.clone());
                }
            }
            if agents.iter().all(|a| a.final_stamp.is_some()) {
                break;
            }
        }
    }

    fn run_protocol(scenario: &Scenario, settings: PlanSettings) -> Vec<Option<Vec<CellIndex>>> {
        let n = scenario.robots.len();
        // Start the agents in reverse priority order so that late planners are exercised.
        // Every other one prepares as a robot process does at start-up (table, warm-up
        // search): that must not change what it plans.
        let mut agents: Vec<Agent> = (1..=n)
            .map(|id| {
                let mut agent = Agent::new(scenario, id, settings, id as u32).unwrap();
                if id % 2 == 0 {
                    agent.prepare();
                }
                agent
            })
            .collect();
        join_all(&mut agents, scenario);
        exchange_until_final(&mut agents, 4 * n + 8);
        let finals: Vec<_> = agents.iter().map(|a| a.final_paths().unwrap()).collect();
        assert!(finals.windows(2).all(|w| w[0] == w[1]), "agents disagree");
        assert!(
            agents.iter().all(|a| a.partial_table.is_none()),
            "a robot keeps no reservation table once it has planned"
        );
        (0..n)
            .map(|r| {
                let e = agents[r].final_stamp.unwrap();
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
    fn a_frozen_body_blocks_the_cells_it_overlaps() {
        let grid = crate::map::test_grid(&["....", "....", "...."]);
        let centre = Pose::new(1.5, 1.5, 0.0);
        assert_eq!(
            body_cells(&grid, centre, 0.3, 1.0),
            vec![grid.index(Cell::new(1, 1))]
        );
        // Halfway between (1, 1) and (2, 1): both cells, nothing above or below.
        let between = Pose::new(2.0, 1.5, 0.0);
        let mut cells = body_cells(&grid, between, 0.3, 1.0);
        cells.sort_unstable();
        assert_eq!(
            cells,
            vec![grid.index(Cell::new(1, 1)), grid.index(Cell::new(2, 1))]
        );
        assert_eq!(
            cell_under(&grid, between, 1.0),
            Some(grid.index(Cell::new(2, 1)))
        );
        assert_eq!(cell_under(&grid, Pose::new(-0.5, 0.5, 0.0), 1.0), None);
    }

    #[test]
    fn a_robot_wakes_the_next_two_in_the_order_and_waits_only_for_paths() {
        let s = Scenario::default_scenario();
        let n = s.robots.len();
        assert!(n >= 3, "maze1 has {n} robots");
        let settings = PlanSettings::default();
        let mut agents: Vec<Agent> = (1..=n)
            .map(|id| Agent::new(&s, id, settings, id as u32).unwrap())
            .collect();
        // Before the first world sample nothing is awaited yet.
        assert!(agents.iter().all(|a| !a.awaits_paths()));
        join_all(&mut agents, &s);
        let order = agents[0].gen.round.order.clone();
        let head = order[0];
        assert!(agents[head].heads_the_round());
        assert!(!agents[order[1]].heads_the_round());
        assert_eq!(agents[head].woken_on_publish(), order[1..3].to_vec());
        assert_eq!(agents[order[n - 2]].woken_on_publish(), vec![order[n - 1]]);
        assert!(agents[order[n - 1]].woken_on_publish().is_empty());
        assert!(agents.iter().all(Agent::awaits_paths));
        assert!(agents.iter().all(|a| !a.needs_statuses()));
        // Once it has published its path it waits for the epoch, no longer for paths, and
        // still needs no statuses: nothing to drive yet.
        let published = agents[head].step(0.0, None).publish;
        assert!(published.is_some());
        assert!(!agents[head].awaits_paths());
        assert!(agents[head].waits_for_epoch());
        assert!(
            !agents[order[1]].waits_for_epoch(),
            "it has not planned yet"
        );
        assert!(!agents[head].needs_statuses());
        // With every path in, the epoch is final and the robots drive: statuses matter.
        let first = published.unwrap().received(head, head as u32 + 1);
        for a in agents.iter_mut() {
            a.on_path(first.clone());
        }
        exchange_until_final(&mut agents, 2 * n + 4);
        assert!(agents.iter().all(|a| a.final_stamp.is_some()));
        assert!(agents.iter().all(Agent::needs_statuses));
        assert!(agents.iter().all(|a| !a.waits_for_epoch()));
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
        // through robot 2's start, so a repair round must route robot 1 around it. Robot 3
        // plans after both, in a corridor of its own.
        let text = r#"
[map]
rows = """
#########
#.....#.#
#.###.###
#.....###
#########
#.......#
#########
"""
[[robots]]
start = [1, 1]
goal = [5, 1]
[[robots]]
start = [3, 1]
goal = [7, 1]
[[robots]]
start = [1, 5]
goal = [7, 5]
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
        assert!(expected[2].is_some());
        assert_eq!(run_protocol(&s, settings), expected);

        // Nobody waits for a stuck robot's record, so it may be the last of its epoch:
        // publishing it wakes everyone (an empty list; the caller then wakes all). Without
        // promotions, the crossed robot is stuck in the repair round at once.
        let settings = PlanSettings {
            promotions: 0,
            ..settings
        };
        assert_eq!(run_protocol(&s, settings), reference(&s, settings));
        let mut agents: Vec<Agent> = (1..=3)
            .map(|id| Agent::new(&s, id, settings, id as u32).unwrap())
            .collect();
        join_all(&mut agents, &s);
        let mut stuck_records = 0;
        exchange_watching(&mut agents, 16, |a, i| {
            let rank = a.gen.round.order.iter().position(|&r| r == i).unwrap();
            let kept = a.gen.epoch > 0 && rank < a.gen.round.keep_before;
            if a.gen.round.stuck[i] && !kept {
                stuck_records += 1;
                assert!(
                    a.woken_on_publish().is_empty(),
                    "stuck robot {i} rang a few"
                );
            }
        });
        assert!(
            stuck_records > 0,
            "no round had a stuck robot that was not kept"
        );
    }

    /// Many repair rounds, in which most robots keep the path of the round before and each
    /// process builds its table path by path: still exactly `plan_in_order`.
    #[test]
    fn repair_rounds_on_a_dense_benchmark_instance_match_plan_in_order() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/benchmarks");
        let map = root.join("maps/random-32-32-10.map");
        let grid = crate::map::read_map(&map).expect("../shared/benchmarks is beside the repo");
        let scen = root.join("scen/random-32-32-10-random-1.scen");
        let tasks = crate::map::read_scen(&scen, &grid, Some(330)).unwrap();
        let mut text = format!("[map]\nfile = {:?}\n", map.display().to_string());
        for t in &tasks {
            text.push_str(&format!(
                "[[robots]]\nstart = [{}, {}]\ngoal = [{}, {}]\n",
                t.start.x, t.start.y, t.goal.x, t.goal.y
            ));
        }
        let s = parse_scenario(&text, "dense.toml", std::path::Path::new(".")).unwrap();
        let settings = PlanSettings::default();
        let instance = Instance::new(&s.grid, &tasks);
        let order: Vec<usize> = (0..tasks.len()).collect();
        let rounds = plan_in_order(&instance, &order, &settings, &mut Workspace::new()).rounds;
        assert!(rounds >= 3, "only {rounds} rounds: pick a denser instance");
        assert_eq!(run_protocol(&s, settings), reference(&s, settings));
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
    /// stop by the watchdog), as a slow or stalled process would. A robot that
    /// [`Agent::is_unhindered`] takes in the others' newest statuses only every
    /// `news_every` ticks (as the runtime does), any other on every tick. Returns
    /// (collisions, time, the least clearance between two bodies).
    fn drive(
        scenario: &Scenario,
        paused: &dyn Fn(usize, f64) -> bool,
        news_every: usize,
    ) -> (usize, f64, f64) {
        use crate::sim::{SimSettings, World};
        let n = scenario.robots.len();
        let settings = PlanSettings::default();
        let mut agents: Vec<Agent> = (1..=n)
            .map(|id| Agent::new(scenario, id, settings, id as u32).unwrap())
            .collect();
        join_all(&mut agents, scenario);
        for _ in 0..(4 * n + 8) {
            let mut sent = Vec::new();
            for (i, a) in agents.iter_mut().enumerate() {
                if let Some(p) = a.step(0.0, None).publish {
                    sent.push(p.received(i, i as u32 + 1));
                }
            }
            for p in sent {
                agents.iter_mut().for_each(|a| a.on_path(p.clone()));
            }
        }
        let mut world = World::new(scenario, SimSettings::default()).unwrap();
        let dt = 1.0 / scenario.controller.control_hz;
        let mut heartbeat = 0;
        // The newest status of every robot, as the bus's queues keep it.
        let mut newest: Vec<Option<ReceivedStatus>> = vec![None; n];
        let mut tick = 0usize;
        while world.time_s() < 200.0 {
            let now = world.time_s();
            let poses = world.poses().to_vec();
            for (i, a) in agents.iter_mut().enumerate() {
                if paused(i, now) {
                    continue;
                }
                if !a.is_unhindered() || tick.is_multiple_of(news_every) {
                    newest.iter().flatten().for_each(|st| a.on_status(*st));
                }
                let actions = a.step(now, Some(poses[i]));
                if let Some(w) = actions.wheels {
                    world.set_wheels(i, w, now).unwrap();
                }
                heartbeat += 1;
                newest[i] = Some(a.status(heartbeat, now));
            }
            tick += 1;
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
        (world.collisions(), world.time_s(), world.min_clearance_m())
    }

    /// A whole run in one process, with the simulator's side of a loss played by the test:
    /// robot `victim` stops at `lost_at_s` (its process dies), its body freezes and a new
    /// generation begins; at `back_at_s` a new agent (another incarnation) starts for it and
    /// rejoins. Returns (collisions, phases at the end, rejoined).
    fn drive_with_loss(
        scenario: &Scenario,
        victim: usize,
        lost_at_s: f64,
        back_at_s: f64,
    ) -> (usize, Vec<Phase>, bool) {
        use crate::sim::{SimSettings, World};
        let n = scenario.robots.len();
        let settings = PlanSettings::default();
        let mut agents: Vec<Agent> = (1..=n)
            .map(|id| Agent::new(scenario, id, settings, id as u32).unwrap())
            .collect();
        let mut owner: Vec<u32> = (1..=n as u32).collect();
        let mut lost = vec![false; n];
        let mut alive = vec![true; n];
        let (mut generation, mut generation_start_s) = (0, 0.0);
        let mut rejoined = false;
        let mut rejoins = 0;
        let mut plan_seq = vec![0u32; n];
        let mut history: Vec<ReceivedPath> = Vec::new();
        let mut world = World::new(scenario, SimSettings::default()).unwrap();
        let dt = 1.0 / scenario.controller.control_hz;
        let mut heartbeat = 0;
        let mut running = false;
        while world.time_s() < 300.0 {
            let now = world.time_s();
            if running && now >= lost_at_s && alive[victim] && !lost[victim] && !rejoined {
                alive[victim] = false;
                lost[victim] = true;
                owner[victim] = 0;
                world.freeze(victim);
                generation += 1;
                generation_start_s = now;
                rejoins = 0;
                plan_seq.iter_mut().for_each(|s| *s = 0);
            }
            if now >= back_at_s && !alive[victim] {
                // A new process: it gets the paths from the bus's history.
                let mut fresh = Agent::new(scenario, victim + 1, settings, 99).unwrap();
                history.iter().for_each(|p| fresh.on_path(p.clone()));
                agents[victim] = fresh;
                alive[victim] = true;
            }
            let bodies: Vec<BodyState> = (0..n)
                .map(|i| BodyState {
                    pose: world.poses()[i],
                    lost: lost[i],
                    owner: owner[i],
                    plan_seq: plan_seq[i],
                })
                .collect();
            let info = WorldInfo {
                now_s: now,
                generation,
                generation_start_s,
                rejoins,
                bodies: &bodies,
            };
            let mut sent = Vec::new();
            let mut statuses = Vec::new();
            for (i, a) in agents.iter_mut().enumerate().filter(|(i, _)| alive[*i]) {
                a.on_world(&info);
                let actions = a.step(now, running.then(|| world.poses()[i]));
                if let Some(w) = actions.wheels {
                    let _ = world.set_wheels(i, w, now);
                }
                if let Some(p) = actions.publish {
                    sent.push(p.received(i, a.incarnation));
                }
                heartbeat += 1;
                statuses.push(a.status(heartbeat, now));
            }
            for p in sent {
                if p.rejoin && p.rejoin_base == rejoins && p.stamp.generation == generation {
                    rejoins += 1;
                    plan_seq[p.robot] = rejoins;
                }
                if p.rejoin && lost[p.robot] && plan_seq[p.robot] == p.rejoin_base + 1 {
                    lost[p.robot] = false;
                    owner[p.robot] = p.incarnation;
                    world.release(p.robot);
                    rejoined = true;
                }
                for (i, a) in agents.iter_mut().enumerate() {
                    if alive[i] {
                        a.on_path(p.clone());
                    }
                }
                history.push(p);
            }
            for st in statuses {
                // Only the driver's statuses count, as in the runtime.
                if st.incarnation == owner[st.robot] {
                    agents.iter_mut().for_each(|a| a.on_status(st));
                }
            }
            let phases: Vec<Phase> = agents.iter().map(Agent::phase).collect();
            if !running
                && phases
                    .iter()
                    .enumerate()
                    .all(|(i, p)| lost[i] || p.has_final_plan())
            {
                running = true;
            }
            if running && (0..n).all(|i| !lost[i] && phases[i].is_final()) {
                return (world.collisions(), phases, rejoined);
            }
            if running {
                world.step(dt);
            } else {
                // Planning costs no sim time; only a loss during planning would need it.
                world.step(0.0);
            }
        }
        let phases = agents.iter().map(Agent::phase).collect();
        (world.collisions(), phases, rejoined)
    }

    /// The repository's 64-robot warehouse config.
    fn warehouse_64() -> Scenario {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/warehouse-64.toml");
        crate::map::read_scenario(std::path::Path::new(path)).unwrap()
    }

    #[test]
    fn a_lost_robot_is_planned_around_and_its_restart_rejoins_without_contact() {
        let s = warehouse_64();
        for (victim, lost_at, back_at) in [(0, 4.0, 9.0), (20, 7.3, 8.0), (40, 2.0, 20.0)] {
            let (collisions, phases, rejoined) = drive_with_loss(&s, victim, lost_at, back_at);
            assert_eq!(collisions, 0, "robot {victim} lost at {lost_at} s");
            assert!(rejoined, "robot {victim} came back");
            assert!(
                phases.iter().all(|p| *p == Phase::Arrived),
                "robot {victim} lost at {lost_at} s: {phases:?}"
            );
        }
    }

    #[test]
    fn maze1_robots_drive_to_their_goals_without_contact() {
        let (collisions, t, _) = drive(&Scenario::default_scenario(), &|_, _| false, 1);
        assert_eq!(collisions, 0);
        assert!(t < 40.0, "took {t} s");
    }

    #[test]
    fn warehouse_64_robots_drive_to_their_goals_without_contact() {
        let s = warehouse_64();
        let (collisions, _, _) = drive(&s, &|_, _| false, 1);
        assert_eq!(collisions, 0);
    }

    #[test]
    fn robots_that_take_in_statuses_only_when_hindered_still_drive_without_contact() {
        // Unhindered robots read the others' statuses once a sim second (20 ticks): old news
        // only ever holds a robot back, so each still waits wherever its plan follows another
        // robot, and gets there.
        let s = warehouse_64();
        let (collisions, t_rare, _) = drive(&s, &|_, _| false, 20);
        assert_eq!(collisions, 0);
        // A robot whose next move waits reads on every tick, so the fleet is not later than
        // with everyone reading every tick (a robot that waited on old news would be: 77 s
        // against 40.5 s when every robot read once a second regardless).
        let (_, t_every, _) = drive(&s, &|_, _| false, 1);
        assert!(t_rare <= t_every + 1.0, "{t_rare} s against {t_every} s");
        let stalled = |r: usize, t: f64| r == 0 && (2.0..8.0).contains(&t);
        let (collisions, _, _) = drive(&Scenario::default_scenario(), &stalled, 20);
        assert_eq!(collisions, 0);
    }

    #[test]
    fn four_robots_rotating_round_a_block_in_one_step_go_together() {
        // Every cell of a 2 x 2 block is taken and each robot's goal is the next cell round:
        // the plan moves all four in step 1, each into the cell of the robot ahead. Waiting
        // for the one ahead to leave first would hold all four for ever; the chain of robots
        // ahead comes back to each, so they go together.
        let mut text = String::from(
            "name = \"ring\"\nstep_s = 1.0\ncell_m = 1.0\n[map]\nrows = \"\"\"\n@@@@\n@..@\n@..@\n@@@@\n\"\"\"\n",
        );
        let ring = [(1, 1), (2, 1), (2, 2), (1, 2)];
        for (i, (x, y)) in ring.iter().enumerate() {
            let (gx, gy) = ring[(i + 1) % 4];
            text.push_str(&format!(
                "[[robots]]\nstart = [{x}, {y}]\ngoal = [{gx}, {gy}]\n"
            ));
        }
        let s = parse_scenario(&text, "ring.toml", std::path::Path::new(".")).unwrap();
        let paths = reference(&s, PlanSettings::default());
        assert!(
            paths
                .iter()
                .all(|p| p.as_ref().is_some_and(|p| p.len() == 2)),
            "not a one-step rotation: {paths:?}"
        );
        let (collisions, t, clearance_m) = drive(&s, &|_, _| false, 1);
        assert_eq!(collisions, 0);
        assert!(t < 20.0, "the ring took {t} s: it waited on itself");
        // Round a block, neighbours close in however they move: at equal speeds two 0.3 m
        // bodies a cell apart, one going east and the one ahead going south, pass within
        // 1/sqrt(2) - 0.6 = 0.107 m of each other halfway, and 0.036 m if one leads by one
        // control tick's worth of its carrot (0.1 m). A robot that went while the one ahead
        // still turned to face its move came within 0.3 mm.
        assert!(
            clearance_m > 0.02,
            "the ring's bodies came within {clearance_m} m"
        );
    }

    #[test]
    fn a_stalled_robot_costs_time_not_a_collision() {
        // Robot 1 (highest priority, crossing the middle) freezes for 6 s early on: everyone
        // whose plan follows it through a cell must wait for it.
        let stalled = |r: usize, t: f64| r == 0 && (2.0..8.0).contains(&t);
        let (collisions, t_stalled, _) = drive(&Scenario::default_scenario(), &stalled, 1);
        assert_eq!(collisions, 0);
        let (_, t_free, _) = drive(&Scenario::default_scenario(), &|_, _| false, 1);
        assert!(t_stalled > t_free);
    }
}
