//! The robot agent: one robot's side of the planning protocol, its execution and its part in
//! fault handling, as a state machine that the caller feeds with what arrives (world samples,
//! schedule samples) and asks for what to send. It does no IO, so the whole protocol runs in
//! one test process; `fleet-robot` wires it to the bus.
//!
//! Life of a robot (DESIGN.md, planning protocol):
//! 1. **Joining**: it waits for the first world sample, which says what generation the run
//!    is in and whether its body is free, lost (it was restarted) or driven by another
//!    process (then it stops).
//! 2. **Planning**: it waits for its turn, which the simulator rings once the schedule holds
//!    the paths of every robot above it; it plans against that table in place ([`turn`]) and
//!    publishes its path or a no-path record. It waits for the plan to settle: a repair round
//!    may give it another turn.
//! 3. **Executing** the final plan's path (see [`execute`]), or standing still without one.
//! 4. **Arrived** on its goal.
//!
//! Faults (DESIGN.md, faults). The simulator declares a robot lost when its process dies, is
//! replaced, or stays silent past the failure timeout: it freezes the body and starts a new
//! *generation*, stamped on every world sample. Every robot that sees a new generation
//! **halts** (finishes the move it is in, so it rests on a cell), reports that cell, and plans
//! the generation from there when its turn comes. A lost robot's process that comes back
//! (restarted, or woken from a long pause) **rejoins** ([`rejoin`]): once the generation's plan
//! is final it plans its way back around every committed path and sends it; the simulator adds
//! it to the final plan and hands the body back, and everyone adds it to their dependencies.

pub mod execute;
mod plan;
pub mod rejoin;
pub mod turn;
mod world;

use crate::control::{Pose, WheelSpeeds};
use crate::map::{Cell, CellIndex, Grid, Scenario};
use crate::plan::Workspace;
use crate::protocol::{Phase, Report, ScheduleView, Stamp};
use crate::schedule::cell_under;

pub use execute::{dependencies, Dependency, Execution, Progress};
pub use plan::{FinalPlan, PlanError};
pub use world::WorldView;

/// A lost robot that finds no way back tries again after this many steps.
const REJOIN_RETRY_STEPS: f64 = 2.0;

/// What the agent was built from that cannot work.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AgentError {
    #[error("robot id {id} is not one of the scenario's robots 1 to {robots}")]
    UnknownRobot { id: usize, robots: usize },
}

/// A path the agent wants published.
#[derive(Debug, Clone, PartialEq)]
pub struct OutgoingPath {
    pub stamp: Stamp,
    /// The schedule version it was planned against.
    pub version: u64,
    pub cells: Vec<CellIndex>,
    pub no_path: bool,
    pub rejoin: bool,
    /// For a rejoin: the world's rejoin count it was planned with.
    pub rejoin_base: u32,
}

/// A rejoin path sent, waiting for the simulator's word.
#[derive(Debug, Clone)]
struct PendingRejoin {
    cells: Vec<CellIndex>,
    base: u32,
}

/// A robot with a final plan: the plan, and its own execution of it (`None`: no path).
#[derive(Debug, Clone)]
struct Driving {
    plan: FinalPlan,
    execution: Option<Execution>,
}

/// Where the agent is; each state carries what it needs.
#[derive(Debug, Clone)]
enum State {
    /// No world sample yet.
    Joining,
    /// In the planning chain of `stamp`: waiting for its turn, or `published` its outcome
    /// and waiting for the plan to settle.
    Planning { stamp: Stamp, published: bool },
    /// Following its path of the final plan (or, without one, standing still on its start;
    /// after a loss such a robot looks for a way now and then, as a rejoining robot does).
    Executing {
        driving: Box<Driving>,
        next_try_s: f64,
        rejoin: Option<Box<PendingRejoin>>,
    },
    /// On its goal for good (it keeps following its last cell).
    Arrived(Box<Driving>),
    /// A robot was lost: it finishes the move it is in and rests on that cell.
    Halting { execution: Option<Box<Execution>> },
    /// Its body was declared lost; it works its way back once the plan of the generation is
    /// final (it needs that plan to plan around).
    Lost {
        plan: Option<Box<FinalPlan>>,
        next_try_s: f64,
        rejoin: Option<Box<PendingRejoin>>,
    },
    /// Its plan cannot be followed.
    Failed,
    /// Another process drives its body: this one must stop.
    Replaced { by: u32 },
}

/// What one event asks the caller to do.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Actions {
    pub publish: Option<OutgoingPath>,
    /// The schedule has news this robot needs: read it.
    pub read_schedule: bool,
}

/// Where a robot's turn went, for the log line of the path it published.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PlanningTime {
    pub search_us: u64,
}

/// One robot's agent.
pub struct Agent {
    me: usize,
    incarnation: u32,
    scenario: Scenario,
    goals: Vec<Cell>,
    scripted: Vec<Vec<CellIndex>>,
    workspace: Workspace,
    state: State,
    /// The generation it knows, from the world.
    generation: u32,
    /// The cell its plan of the current generation starts from.
    start_cell: CellIndex,
    /// Its own outcome of the newest stamp it planned: a repair round keeps a path that
    /// still fits.
    own: Option<(Stamp, Option<Vec<CellIndex>>)>,
    /// The newest world's rejoin count, and the rejoins its plan holds.
    world_rejoins: u32,
    changed: bool,
    last_planning: PlanningTime,
}

impl Agent {
    /// The agent of robot `id` (1-based) of `scenario`, run by the process `incarnation`.
    pub fn new(scenario: &Scenario, id: usize, incarnation: u32) -> Result<Self, AgentError> {
        let n = scenario.robots.len();
        if id == 0 || id > n {
            return Err(AgentError::UnknownRobot { id, robots: n });
        }
        let grid = &scenario.grid;
        Ok(Self {
            me: id - 1,
            incarnation,
            goals: scenario.robots.iter().map(|r| r.goal).collect(),
            scripted: scenario.obstacle_paths(),
            start_cell: grid.index(scenario.robots[id - 1].start),
            scenario: scenario.clone(),
            workspace: Workspace::new(),
            state: State::Joining,
            generation: 0,
            own: None,
            world_rejoins: 0,
            changed: true,
            last_planning: PlanningTime::default(),
        })
    }

    fn grid(&self) -> &Grid {
        &self.scenario.grid
    }

    /// What needs the scenario alone, done at start-up before the run begins: the distance
    /// table to its goal, so that its turn in the planning chain is the search alone.
    pub fn prepare(&mut self) {
        let grid = &self.scenario.grid;
        let goal = grid.index(self.goals[self.me]);
        self.workspace.distances.get(grid, goal);
    }

    /// 0-based index of this robot.
    pub fn index(&self) -> usize {
        self.me
    }

    pub fn incarnation(&self) -> u32 {
        self.incarnation
    }

    pub fn phase(&self) -> Phase {
        match &self.state {
            State::Joining => Phase::Joining,
            State::Planning {
                published: false, ..
            } => Phase::WaitingForReservations,
            State::Planning {
                published: true, ..
            } => Phase::Planned,
            State::Executing { driving, .. } if driving.execution.is_some() => Phase::Executing,
            State::Executing { .. } => Phase::NoPath,
            State::Arrived(_) => Phase::Arrived,
            State::Halting { .. } => Phase::Halting,
            State::Lost { .. } => Phase::Lost,
            State::Failed | State::Replaced { .. } => Phase::Failed,
        }
    }

    /// Another process drives its body (it must stop).
    pub fn replaced_by(&self) -> Option<u32> {
        match self.state {
            State::Replaced { by } => Some(by),
            _ => None,
        }
    }

    /// The stamp of the plan it plans or follows.
    pub fn stamp(&self) -> Stamp {
        match &self.state {
            State::Planning { stamp, .. } => *stamp,
            State::Executing { driving, .. } | State::Arrived(driving) => driving.plan.stamp,
            _ => Stamp::new(self.generation, 0),
        }
    }

    fn execution(&self) -> Option<&Execution> {
        match &self.state {
            State::Executing { driving, .. } | State::Arrived(driving) => {
                driving.execution.as_ref()
            }
            State::Halting { execution } => execution.as_deref(),
            _ => None,
        }
    }

    /// The last step of its path whose cell it has reached (0 before it moves).
    pub fn step_reached(&self) -> u32 {
        match &self.state {
            State::Executing { .. } | State::Arrived(_) => {
                self.execution().map_or(0, Execution::step_reached)
            }
            _ => 0,
        }
    }

    /// It is in the planning chain and has not planned the current stamp yet.
    pub fn awaits_turn(&self) -> bool {
        matches!(
            self.state,
            State::Planning {
                published: false,
                ..
            }
        )
    }

    /// Whether the robot waits for its turn or for the plan to settle, nothing to drive: it
    /// needs no world sample but those with news.
    pub fn is_planning(&self) -> bool {
        matches!(self.state, State::Planning { .. } | State::Joining)
    }

    /// Whether the robot follows the final plan and its next move waits on nobody.
    pub fn is_unhindered(&self) -> bool {
        self.phase().has_final_plan() && !self.execution().is_some_and(Execution::is_waiting)
    }

    /// The report to send now (without wheel speeds; the caller adds them).
    pub fn report(&self, heartbeat: u64, now_s: f64) -> Report {
        let exec = self.execution();
        let following = matches!(self.state, State::Executing { .. } | State::Arrived(_));
        Report {
            robot: self.me,
            phase: self.phase(),
            stamp: self.stamp(),
            step_reached: self.step_reached(),
            waiting: following && exec.is_some_and(Execution::is_waiting),
            ready: following && exec.is_some_and(Execution::is_ready),
            cell: self.start_cell,
            heartbeat,
            sim_time_s: now_s,
            wheels: None,
            incarnation: self.incarnation,
            proof: [0; 2],
        }
    }

    /// Whether its status changed since the last call.
    pub fn take_changed(&mut self) -> bool {
        std::mem::take(&mut self.changed)
    }

    fn set_state(&mut self, state: State) {
        let before = self.phase();
        self.state = state;
        if self.phase() != before {
            self.changed = true;
        }
    }

    /// Where the last turn's search went.
    pub fn last_planning(&self) -> PlanningTime {
        self.last_planning
    }

    /// The final plan's paths, once it follows one (for tests and tools).
    pub fn final_paths(&self) -> Option<&[Vec<CellIndex>]> {
        match &self.state {
            State::Executing { driving, .. } | State::Arrived(driving) => Some(&driving.plan.paths),
            _ => None,
        }
    }

    /// Takes in a world sample: the generation, who drives which body, and whether this
    /// robot's rejoin was accepted. A lost robot (or one without a path after a loss) may
    /// plan its way back here.
    pub fn on_world(&mut self, world: &WorldView<'_>) -> Actions {
        let mut actions = Actions::default();
        let Some(body) = world.robot(self.me).copied() else {
            return actions;
        };
        let (lost, owner) = (body.is_lost(), body.owner);
        let mine = owner == 0 || owner == self.incarnation;
        let newer = world.header.generation > self.generation;
        self.world_rejoins = world.header.rejoins;
        match &self.state {
            State::Replaced { .. } | State::Failed => {}
            State::Joining => {
                if lost {
                    self.become_lost(world);
                } else if mine {
                    if world.header.generation > 0 {
                        if let Some(here) =
                            cell_under(self.grid(), world.pose(self.me), self.scenario.cell_m)
                        {
                            self.start_cell = here;
                        }
                        self.start_generation(world);
                    } else {
                        self.set_state(State::Planning {
                            stamp: Stamp::default(),
                            published: false,
                        });
                    }
                }
                // Otherwise another process drives the body: wait (the runtime gives up
                // after a while, see `Agent::owner_conflict`).
            }
            State::Lost { .. } => {
                if !lost && owner == self.incarnation {
                    self.back_in(world);
                } else if !lost && owner != 0 {
                    self.replaced(owner);
                } else if newer {
                    // A newer generation: whatever way back was planned is void.
                    self.become_lost(world);
                }
            }
            _ => {
                if lost {
                    self.become_lost(world);
                } else if !mine {
                    self.replaced(owner);
                } else if newer {
                    self.start_generation(world);
                }
            }
        }
        self.settle_rejoin(world);
        self.finish_halting();
        actions.publish = self.try_way_back(world);
        actions.read_schedule = self.needs_schedule(world);
        actions
    }

    /// Whether the newest schedule has something this robot needs: the final plan of its
    /// generation, or rejoin paths its plan lacks.
    fn needs_schedule(&self, world: &WorldView<'_>) -> bool {
        let h = world.header;
        let current = h.generation == self.generation && h.schedule_final != 0;
        match &self.state {
            State::Planning { .. } => current,
            State::Lost { plan, .. } => {
                current
                    && plan
                        .as_ref()
                        .is_none_or(|p| p.version != h.schedule_version || p.rejoins < h.rejoins)
            }
            State::Executing { driving, .. } | State::Arrived(driving) => {
                current && driving.plan.rejoins < h.rejoins
            }
            _ => false,
        }
    }

    /// The process that drives this robot's body when it is not this one (while joining).
    pub fn owner_conflict(&self, world: &WorldView<'_>) -> Option<u32> {
        if !matches!(self.state, State::Joining) {
            return None;
        }
        let body = world.robot(self.me)?;
        let other = body.owner != 0 && body.owner != self.incarnation;
        (!body.is_lost() && other).then_some(body.owner)
    }

    fn replaced(&mut self, by: u32) {
        tracing::error!(
            robot = self.me + 1,
            by,
            "another process drives this robot's body now; stopping"
        );
        self.set_state(State::Replaced { by });
    }

    fn become_lost(&mut self, world: &WorldView<'_>) {
        if !matches!(self.state, State::Lost { .. }) {
            tracing::warn!(
                robot = self.me + 1,
                generation = world.header.generation,
                "this robot's body was declared lost; working back into the plan"
            );
        }
        self.generation = world.header.generation;
        self.set_state(State::Lost {
            plan: None,
            next_try_s: f64::NEG_INFINITY,
            rejoin: None,
        });
    }

    /// The body is this process's again: its rejoin path was accepted, or it was admitted
    /// into a new generation that everyone plans with it.
    fn back_in(&mut self, world: &WorldView<'_>) {
        if let Some(here) = cell_under(self.grid(), world.pose(self.me), self.scenario.cell_m) {
            self.start_cell = here;
        }
        if world.header.generation > self.generation {
            self.start_generation(world);
            return;
        }
        let State::Lost { plan, rejoin, .. } = std::mem::replace(&mut self.state, State::Failed)
        else {
            return;
        };
        match (plan, rejoin) {
            (Some(mut plan), Some(pending)) => {
                plan.paths[self.me] = pending.cells;
                plan.stands[self.me] = None;
                self.drive(*plan);
            }
            // Handed back without a path of its own: stand still until the next generation.
            (plan, _) => {
                self.state = State::Lost {
                    plan,
                    next_try_s: f64::NEG_INFINITY,
                    rejoin: None,
                };
            }
        }
    }

    /// A robot was lost: halt, and wait for the new generation's turn.
    fn start_generation(&mut self, world: &WorldView<'_>) {
        self.generation = world.header.generation;
        tracing::info!(
            robot = self.me + 1,
            generation = self.generation,
            "a robot was lost: halting to replan"
        );
        let state = std::mem::replace(&mut self.state, State::Failed);
        let execution = match state {
            State::Executing { driving, .. } | State::Arrived(driving) => {
                driving.execution.map(Box::new)
            }
            State::Halting { execution } => execution,
            _ => None,
        };
        let execution = execution.map(|mut e| {
            e.halt();
            self.start_cell = e.current_cell();
            e
        });
        self.own = None;
        self.state = State::Joining;
        self.set_state(State::Halting { execution });
    }

    /// Halting ends when the body rests on the cell of the move it was in.
    fn finish_halting(&mut self) {
        let State::Halting { execution } = &self.state else {
            return;
        };
        if execution.as_ref().is_some_and(|e| !e.is_settled()) {
            return;
        }
        self.set_state(State::Planning {
            stamp: Stamp::new(self.generation, 0),
            published: false,
        });
    }

    /// A rejoin path it sent was accepted (its body's `plan_seq` says so) or overtaken by
    /// another rejoin or a new generation (plan again). A lost robot's acceptance comes with
    /// its body ([`Agent::back_in`]); here a robot without a path that found one follows it.
    fn settle_rejoin(&mut self, world: &WorldView<'_>) {
        let Some(body) = world.robot(self.me).copied() else {
            return;
        };
        let base = match &self.state {
            State::Lost {
                rejoin: Some(p), ..
            }
            | State::Executing {
                rejoin: Some(p), ..
            } => p.base,
            _ => return,
        };
        let fresh = world.header.generation == self.generation;
        if fresh && body.plan_seq == base + 1 {
            let state = std::mem::replace(&mut self.state, State::Failed);
            match state {
                State::Executing {
                    driving,
                    rejoin: Some(pending),
                    ..
                } => {
                    let mut plan = driving.plan;
                    plan.paths[self.me] = pending.cells;
                    plan.stands[self.me] = None;
                    self.drive(plan);
                }
                other => self.state = other,
            }
        } else if !fresh || world.header.rejoins > base {
            if let State::Lost {
                rejoin, next_try_s, ..
            }
            | State::Executing {
                rejoin, next_try_s, ..
            } = &mut self.state
            {
                *rejoin = None;
                *next_try_s = f64::NEG_INFINITY;
            }
        }
    }

    /// Follows its path of `plan` (or stands still without one).
    fn drive(&mut self, plan: FinalPlan) {
        let mine = plan.paths[self.me].clone();
        if mine.is_empty() {
            self.set_state(State::Executing {
                driving: Box::new(Driving {
                    plan,
                    execution: None,
                }),
                next_try_s: f64::NEG_INFINITY,
                rejoin: None,
            });
            return;
        }
        let deps = plan.dependencies_of(self.me);
        let s = &self.scenario;
        let execution = Execution::new(
            mine,
            deps,
            plan.t0_s,
            &s.grid,
            s.step_s,
            s.cell_m,
            &s.body,
            &s.controller,
        );
        match execution {
            Ok(execution) => self.set_state(State::Executing {
                driving: Box::new(Driving {
                    plan,
                    execution: Some(execution),
                }),
                next_try_s: f64::NEG_INFINITY,
                rejoin: None,
            }),
            Err(e) => {
                tracing::error!(robot = self.me + 1, error = %e, "cannot follow the plan");
                self.set_state(State::Failed);
            }
        }
    }

    /// Takes in a schedule sample: its turn to plan (the outcome to publish), a new repair
    /// round, the final plan, or rejoin paths that joined the final plan.
    pub fn on_schedule(&mut self, view: &ScheduleView<'_>) -> Actions {
        let mut actions = Actions::default();
        let h = *view.header();
        if h.generation != self.generation {
            return actions;
        }
        let grid = &self.scenario.grid;
        match &mut self.state {
            State::Planning { stamp, published } => {
                if h.stamp() != *stamp {
                    *stamp = h.stamp();
                    *published = false;
                    self.changed = true;
                }
                if h.is_final() {
                    match FinalPlan::from_view(view, grid, &self.scripted) {
                        Ok(plan) => self.drive(plan),
                        Err(e) => {
                            tracing::error!(robot = self.me + 1, error = %e, "the final plan cannot be followed");
                            self.set_state(State::Failed);
                        }
                    }
                } else if h.turn() == Some(self.me) && !*published {
                    *published = true;
                    self.changed = true;
                    actions.publish = Some(self.plan_turn(view));
                }
            }
            State::Executing { driving, .. } | State::Arrived(driving) => {
                if !h.is_final() || h.stamp() != driving.plan.stamp {
                    return actions;
                }
                match driving.plan.take_rejoins(view, grid) {
                    Ok(joined) if !joined.is_empty() => {
                        let deps = driving.plan.dependencies_of(self.me);
                        if let Some(exec) = driving.execution.as_mut() {
                            exec.set_dependencies(deps);
                        }
                        for r in joined.into_iter().filter(|&r| r != self.me) {
                            tracing::info!(
                                robot = self.me + 1,
                                rejoined = r + 1,
                                "a lost robot rejoined the plan"
                            );
                        }
                    }
                    Ok(_) => {}
                    Err(e) => {
                        tracing::warn!(robot = self.me + 1, error = %e, "ignored a rejoin path")
                    }
                }
            }
            State::Lost { plan, .. } => {
                if !h.is_final() {
                    return actions;
                }
                match FinalPlan::from_view(view, grid, &self.scripted) {
                    Ok(p) => *plan = Some(Box::new(p)),
                    Err(e) => {
                        tracing::warn!(robot = self.me + 1, error = %e, "ignored a final plan")
                    }
                }
            }
            _ => {}
        }
        actions
    }

    /// Its turn: the search against the schedule's table.
    fn plan_turn(&mut self, view: &ScheduleView<'_>) -> OutgoingPath {
        let h = view.header();
        let stamp = h.stamp();
        let previous = self
            .own
            .as_ref()
            .filter(|(s, _)| s.generation == stamp.generation && s.epoch + 1 == stamp.epoch)
            .and_then(|(_, p)| p.clone());
        let grid = &self.scenario.grid;
        let path = turn::plan_turn(
            view,
            grid,
            &self.goals,
            self.me,
            previous.as_deref(),
            &mut self.workspace,
        );
        if let Some(e) = view.entry(self.me) {
            if (e.start as usize) < grid.len() {
                self.start_cell = e.start;
            }
        }
        self.own = Some((stamp, path.clone()));
        OutgoingPath {
            stamp,
            version: h.version,
            no_path: path.is_none(),
            cells: path.unwrap_or_else(|| vec![self.start_cell]),
            rejoin: false,
            rejoin_base: 0,
        }
    }

    /// One control tick with the world sample `world` (while the clock runs): the wheel
    /// speeds for its body.
    pub fn control(&mut self, world: &WorldView<'_>) -> WheelSpeeds {
        let now_s = world.now_s();
        let pose = world.pose(self.me);
        let wheels = match &mut self.state {
            State::Executing { driving, .. } | State::Arrived(driving) => {
                let Driving { plan, execution } = driving.as_mut();
                match execution.as_mut() {
                    Some(exec) => {
                        let before = (exec.step_reached(), exec.is_waiting(), exec.is_ready());
                        let wheels =
                            control_step(exec, plan, world, self.me, &self.scenario, now_s, pose);
                        if (exec.step_reached(), exec.is_waiting(), exec.is_ready()) != before {
                            self.changed = true;
                        }
                        wheels
                    }
                    None => WheelSpeeds::STOP,
                }
            }
            State::Halting {
                execution: Some(exec),
            } => {
                let nobody = |_: usize| Progress::default();
                exec.control(now_s, pose, &nobody, &|_, _| false).wheels
            }
            _ => WheelSpeeds::STOP,
        };
        let arrived = matches!(&self.state, State::Executing { driving, .. }
            if driving.execution.as_ref().is_some_and(|e| e.is_done(now_s)));
        if arrived {
            if let State::Executing { driving, .. } =
                std::mem::replace(&mut self.state, State::Failed)
            {
                self.state = State::Arrived(driving);
                self.changed = true;
            }
        }
        self.finish_halting();
        wheels
    }

    /// A lost robot's way back (or, after a loss, a way for a robot without a path): once
    /// the final plan of the generation is known, now and then until one is found.
    fn try_way_back(&mut self, world: &WorldView<'_>) -> Option<OutgoingPath> {
        let now_s = world.now_s();
        let after_a_loss = self.generation > 0;
        let (plan, next_try_s) = match &mut self.state {
            State::Lost {
                plan: Some(plan),
                next_try_s,
                rejoin: None,
            } => ((**plan).clone(), next_try_s),
            State::Executing {
                driving,
                next_try_s,
                rejoin: None,
            } if driving.execution.is_none() && after_a_loss => (driving.plan.clone(), next_try_s),
            _ => return None,
        };
        if now_s < *next_try_s {
            return None;
        }
        let settings = plan.settings;
        let Some(way) = rejoin::plan_way_back(
            &self.scenario,
            &settings,
            &plan,
            world,
            self.me,
            &mut self.workspace,
        ) else {
            tracing::debug!(
                robot = self.me + 1,
                "no way into the committed plan yet; trying again shortly"
            );
            *next_try_s = now_s + REJOIN_RETRY_STEPS * self.scenario.step_s;
            return None;
        };
        let base = world.header.rejoins;
        if let State::Lost { rejoin, .. } | State::Executing { rejoin, .. } = &mut self.state {
            *rejoin = Some(Box::new(PendingRejoin {
                cells: way.cells.clone(),
                base,
            }));
        }
        self.start_cell = way.here;
        tracing::info!(
            robot = self.me + 1,
            generation = self.generation,
            from_step = way.from_step,
            "planned a way back into the plan"
        );
        Some(OutgoingPath {
            stamp: plan.stamp,
            version: plan.version,
            cells: way.cells,
            no_path: false,
            rejoin: true,
            rejoin_base: base,
        })
    }
}

/// One control tick of a robot following `plan`: the action dependencies read from the
/// others' progress in the world sample, and the chains of robots it follows into cells they
/// leave in the same step.
fn control_step(
    exec: &mut Execution,
    plan: &FinalPlan,
    world: &WorldView<'_>,
    me: usize,
    scenario: &Scenario,
    now_s: f64,
    pose: Pose,
) -> WheelSpeeds {
    let n = plan.paths.len();
    let stamp = plan.stamp;
    let progress_of = |r: usize| -> Progress {
        if r >= n {
            // Scripted obstacles keep their schedule from sim time 0.
            let absolute = (now_s / scenario.step_s).floor().max(0.0) as u32;
            return Progress {
                reached: absolute.saturating_sub(plan.step_offset),
                ready: false,
            };
        }
        world.progress(r, stamp)
    };
    let paths = &plan.paths;
    // Walks the chain of robots that each follow the next in step k. Only a chain that comes
    // back to this robot (the plan rotates robots around a cycle of cells) may move together,
    // once every member is going or ready; any other followed robot must have left the cell
    // first, as distance is what keeps followers safe.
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
            match plan.occupant(into, k - 1) {
                Some(q) if q == me => return true,
                Some(q) if paths[q].get(k as usize).is_some_and(|&c| c != into) => r = q,
                _ => return false,
            }
        }
        false
    };
    exec.control(now_s, pose, &progress_of, &followed_goes)
        .wheels
}

#[cfg(test)]
mod tests;
