//! The fleet's reservation schedule, as the simulator hosts it: one reservation table for the
//! whole fleet, grown one path at a time in priority order, and the samples the robots plan
//! against in place (DESIGN.md, planning protocol; Open-RMF's traffic schedule is the model:
//! one writer, many readers).
//!
//! Each robot still plans its own path with its own search: the schedule only holds what the
//! robots above it reserved, so that the robot whose turn it is finds every reservation in one
//! sample instead of reserving every path above it itself (N²/2 reservations over the chain:
//! 3.7 s of CPU for 1000 robots on den520d, where planning all of them in one process takes
//! 0.66 s).
//!
//! The rounds are those of [`crate::plan::plan_in_order`], which the host follows step by
//! step: the first round in the generation's priority order; while a robot without a path is
//! crossed by a robot above it, a repair round ([`next_round`]) with kept paths, stuck robots
//! and replanned ones. So the processes publish the paths `fleet plan` computes.
//!
//! Faults (DESIGN.md, faults) begin a new *generation* ([`ScheduleHost::begin_generation`]):
//! its members halt, report the cells they rest on, and plan again from there around the
//! lost bodies' cells. A lost robot that comes back plans its way into the final plan around
//! every committed path and is added to it ([`ScheduleHost::on_rejoin`]).
//!
//! Pure: no clock, no IO. The simulator feeds it what the robots send and publishes what it
//! writes ([`ScheduleHost::write_sample`]).

pub mod footprint;

use crate::map::{CellIndex, Grid, Scenario, Task};
use crate::plan::{
    clear_table, next_round, reserve_path_in, reserve_static_in, Instance, PlanSettings,
    ReservationTable, Round, TableFull, TableMeta, TableStore,
};
use crate::protocol::{
    DirectoryEntry, EntryFlags, ReceivedPath, RunShape, ScheduleBlock, ScheduleFlags,
    ScheduleHeader, ScheduleLayout, ScheduleWriter, Stamp, WireSettings,
};

pub use footprint::{body_cells, cell_under, obstacles_from};

/// A generation after the first begins executing its plan this many steps after the step in
/// which it began: time for every robot to halt and plan.
pub const REPLAN_LEAD_STEPS: u32 = 3;

/// What a robot's turn produced, or how a lost robot came back.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// One cell per step from the plan's step 0.
    Path(Vec<CellIndex>),
    /// No path: it stands on its start cell for ever, an obstacle for everyone below.
    NoPath,
    /// A lost robot's way back into the final plan, planned with `base` rejoins before it.
    Rejoin { cells: Vec<CellIndex>, base: u32 },
}

impl Outcome {
    pub fn cells(&self) -> Option<&[CellIndex]> {
        match self {
            Outcome::Path(c) | Outcome::Rejoin { cells: c, .. } => Some(c),
            Outcome::NoPath => None,
        }
    }
}

/// Where the host is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HostPhase {
    /// Waiting for every robot to connect before the first robot plans.
    NotStarted,
    /// A new generation waits for its members to report the cells they halted on.
    WaitingForHalts,
    /// A robot has its turn.
    Planning,
    /// The stamp's plan is settled; lost robots may rejoin it.
    Final,
}

/// What changed with an event, for the simulator to act on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Advance {
    /// The robot (0-based) whose turn has come: ring its doorbell.
    pub ring: Option<usize>,
    /// The plan became final.
    pub settled: bool,
    /// A new epoch (repair round) began.
    pub new_epoch: bool,
}

/// Why a path was not taken.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PathRefused {
    #[error("robot {robot}'s path is for {stamp}, the schedule is at {current}")]
    WrongStamp {
        robot: usize,
        stamp: Stamp,
        current: Stamp,
    },
    #[error("robot {robot} sent a path when it was not its turn")]
    NotItsTurn { robot: usize },
    #[error("robot {robot}'s path was planned against table version {found}, not {current}")]
    StaleTable {
        robot: usize,
        found: u64,
        current: u64,
    },
    #[error("robot {robot}'s path does not start where its plan must ({x}, {y})")]
    WrongStart { robot: usize, x: u32, y: u32 },
    #[error("robot {robot}'s path crosses what robots above it reserved")]
    Conflicts { robot: usize },
    #[error("robot {robot}'s rejoin path came after {current} rejoins, planned with {base}")]
    RejoinTooLate {
        robot: usize,
        base: u32,
        current: u32,
    },
    #[error("robot {robot}'s rejoin path came before the plan of its generation was final")]
    RejoinTooEarly { robot: usize },
}

/// The sample being written has no room for the schedule; the host has grown its layout and
/// the sample must be written again into a larger one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the schedule sample was too small ({0:?}); the next is larger")]
pub struct SampleTooSmall(pub ScheduleLayout);

/// One generation's planning problem.
#[derive(Debug, Clone)]
struct Generation {
    number: u32,
    /// Robots that plan in it (not lost when it began).
    members: Vec<bool>,
    /// Cells of lost bodies, static obstacles.
    frozen: Vec<CellIndex>,
    /// The absolute step (since sim time 0) of the generation's step 0.
    step_offset: u32,
    t0_s: f64,
    /// Scripted obstacles from the generation's step 0 on.
    obstacles: Vec<Vec<CellIndex>>,
    /// Every robot's task from where it starts (known at once in generation 0, and once
    /// every member has reported the cell it halted on afterwards).
    tasks: Vec<Task>,
    halted: Vec<Option<CellIndex>>,
}

/// The schedule's host.
#[derive(Debug)]
pub struct ScheduleHost {
    grid: Grid,
    free: Vec<bool>,
    base_tasks: Vec<Task>,
    base_obstacles: Vec<Vec<CellIndex>>,
    priority: Vec<usize>,
    settings: PlanSettings,
    step_s: f64,
    generation: Generation,
    round: Round,
    epoch: u32,
    /// Names the current stamp's base (see [`ScheduleHeader::version`]).
    version: u64,
    /// Per robot its outcome in the current stamp (kept robots' from the start).
    outcomes: Vec<Option<Outcome>>,
    /// Robots whose outcomes went into the stamp after its base, in that order (rejoins
    /// included).
    log: Vec<usize>,
    /// The rank (in the round's order) whose turn it is.
    turn: Option<usize>,
    phase: HostPhase,
    rejoins: u32,
    /// The stamp's table, against which every incoming path is checked.
    table: ReservationTable,
    layout: ScheduleLayout,
}

impl ScheduleHost {
    pub fn new(scenario: &Scenario, settings: PlanSettings, shape: RunShape) -> Self {
        let grid = scenario.grid.clone();
        let n = scenario.robots.len();
        let tasks = scenario.tasks();
        let obstacles = scenario.obstacle_paths();
        let free = (0..grid.len() as u32)
            .map(|i| grid.is_free_index(i))
            .collect();
        let priority = scenario.priority_order();
        Self {
            generation: Generation {
                number: 0,
                members: vec![true; n],
                frozen: Vec::new(),
                step_offset: 0,
                t0_s: 0.0,
                obstacles: obstacles.clone(),
                tasks: tasks.clone(),
                halted: vec![None; n],
            },
            round: Round::first(&priority, n),
            epoch: 0,
            version: 0,
            outcomes: vec![None; n],
            log: Vec::new(),
            turn: None,
            phase: HostPhase::NotStarted,
            rejoins: 0,
            table: ReservationTable::new(&grid, settings.separation),
            layout: ScheduleLayout::initial(shape.cells, n, shape.side),
            grid,
            free,
            base_tasks: tasks,
            base_obstacles: obstacles,
            priority,
            settings,
            step_s: scenario.step_s,
        }
    }

    pub fn phase(&self) -> HostPhase {
        self.phase
    }

    pub fn stamp(&self) -> Stamp {
        Stamp::new(self.generation.number, self.epoch)
    }

    pub fn version(&self) -> u64 {
        self.version
    }

    pub fn rejoins(&self) -> u32 {
        self.rejoins
    }

    pub fn settings(&self) -> PlanSettings {
        self.settings
    }

    pub fn is_final(&self) -> bool {
        self.phase == HostPhase::Final
    }

    /// The robot (0-based) whose turn comes after the current one in this round, if any.
    pub fn on_deck(&self) -> Option<usize> {
        let rank = self.next_rank(self.turn? + 1)?;
        Some(self.round.order[rank])
    }

    /// The robot (0-based) whose turn it is.
    pub fn turn_robot(&self) -> Option<usize> {
        self.turn.and_then(|r| self.round.order.get(r).copied())
    }

    /// Every robot's outcome in the current stamp.
    pub fn outcomes(&self) -> &[Option<Outcome>] {
        &self.outcomes
    }

    /// The sample layout the next sample needs.
    pub fn layout(&self) -> ScheduleLayout {
        self.layout
    }

    /// Whether robot `r` plans in the current generation.
    pub fn is_member(&self, r: usize) -> bool {
        self.generation.members.get(r).copied().unwrap_or(false)
    }

    /// The first robot plans: every robot has connected.
    pub fn start(&mut self) -> Advance {
        if self.phase != HostPhase::NotStarted {
            return Advance::default();
        }
        self.begin_stamp(Vec::new());
        self.next_turn(self.round.keep_before)
    }

    /// A robot was lost (or a lost one is admitted again): generation `number` begins at
    /// sim time `start_s` with `members` (the others' bodies frozen on `frozen`). Its
    /// members halt and report where; planning starts once all of them have.
    pub fn begin_generation(
        &mut self,
        number: u32,
        members: Vec<bool>,
        mut frozen: Vec<CellIndex>,
        start_s: f64,
    ) {
        frozen.sort_unstable();
        frozen.dedup();
        let first_step = (start_s / self.step_s).floor().max(0.0) as u32;
        let step_offset = first_step + REPLAN_LEAD_STEPS;
        let n = members.len();
        self.generation = Generation {
            number,
            members,
            frozen,
            step_offset,
            t0_s: step_offset as f64 * self.step_s,
            obstacles: obstacles_from(&self.base_obstacles, step_offset as usize),
            tasks: self.base_tasks.clone(),
            halted: vec![None; n],
        };
        let order: Vec<usize> = self
            .priority
            .iter()
            .copied()
            .filter(|&r| self.generation.members[r])
            .collect();
        self.round = Round::first(&order, n);
        self.epoch = 0;
        self.turn = None;
        self.rejoins = 0;
        self.outcomes = vec![None; n];
        self.log.clear();
        self.phase = HostPhase::WaitingForHalts;
        // A new number for the stamp, so no sample of the generation before passes for it.
        self.version += 1;
    }

    /// Member `robot` rests on `cell` in the current generation (it reported so). Once every
    /// member has, the generation's planning starts.
    pub fn on_halted(&mut self, robot: usize, cell: CellIndex) -> Advance {
        if self.phase != HostPhase::WaitingForHalts || !self.is_member(robot) {
            return Advance::default();
        }
        self.generation.halted[robot] = Some(cell);
        let all = (0..self.generation.members.len())
            .all(|r| !self.generation.members[r] || self.generation.halted[r].is_some());
        if !all {
            return Advance::default();
        }
        for (r, cell) in self.generation.halted.iter().enumerate() {
            if let Some(&c) = cell.as_ref() {
                self.generation.tasks[r].start = self.grid.cell(c);
            }
        }
        self.begin_stamp(Vec::new());
        self.next_turn(self.round.keep_before)
    }

    fn instance(&self) -> Instance<'_> {
        Instance {
            grid: &self.grid,
            tasks: &self.generation.tasks,
            obstacles: &self.generation.obstacles,
            frozen: &self.generation.frozen,
        }
    }

    /// A new stamp (a generation's first round or a repair round) with `kept` outcomes of
    /// the round before.
    fn begin_stamp(&mut self, kept: Vec<(usize, Option<Outcome>)>) {
        self.version += 1;
        self.phase = HostPhase::Planning;
        self.log.clear();
        self.outcomes = vec![None; self.generation.members.len()];
        for (r, o) in kept {
            self.outcomes[r] = o;
        }
        let mut table = ReservationTable::new(&self.grid, self.settings.separation);
        let _ = self.write_base(&mut table);
        self.table = table;
    }

    /// The stamp's base into `store`: scripted obstacles, frozen cells, the round's stuck
    /// robots and the kept robots, as [`crate::plan::reservations_for`] makes it.
    fn write_base<S: TableStore + ?Sized>(&self, store: &mut S) -> Result<(), TableFull> {
        let instance = self.instance();
        for o in instance.obstacles {
            reserve_path_in(store, &self.free, o)?;
        }
        for &f in instance.frozen {
            reserve_static_in(store, &self.free, f);
        }
        let stuck = self.round.stuck.iter().enumerate().filter(|(_, s)| **s);
        for (a, _) in stuck {
            reserve_static_in(store, &self.free, self.grid.index(instance.tasks[a].start));
        }
        for &a in &self.round.order[..self.round.keep_before] {
            self.reserve(store, a)?;
        }
        Ok(())
    }

    /// Reserves robot `a`'s outcome in `store` (its path, or its start for ever).
    fn reserve<S: TableStore + ?Sized>(&self, store: &mut S, a: usize) -> Result<(), TableFull> {
        let start = self.grid.index(self.generation.tasks[a].start);
        reserve_outcome_in(store, &self.free, start, self.outcomes[a].as_ref())
    }

    /// The turn passes to the first robot from rank `from` on that plans (stuck robots are
    /// in the base); with none left the round settles.
    /// The first rank of the round's order from `from` on whose robot is not stuck.
    fn next_rank(&self, from: usize) -> Option<usize> {
        let order = &self.round.order;
        (from..order.len()).find(|&r| !self.round.stuck[order[r]])
    }

    fn next_turn(&mut self, from: usize) -> Advance {
        match self.next_rank(from) {
            Some(rank) => {
                self.turn = Some(rank);
                Advance {
                    ring: Some(self.round.order[rank]),
                    ..Advance::default()
                }
            }
            None => self.settle(),
        }
    }

    /// Every robot of the round is in: a repair round follows, or the plan is final.
    fn settle(&mut self) -> Advance {
        self.turn = None;
        let paths: Vec<Option<Vec<CellIndex>>> = self
            .outcomes
            .iter()
            .map(|o| {
                o.as_ref()
                    .and_then(Outcome::cells)
                    .map(<[CellIndex]>::to_vec)
            })
            .collect();
        match next_round(&self.instance(), &self.settings, &self.round, &paths) {
            Some(round) => {
                let kept: Vec<(usize, Option<Outcome>)> = round.order[..round.keep_before]
                    .iter()
                    .map(|&a| (a, self.outcomes[a].take()))
                    .collect();
                self.round = round;
                self.epoch += 1;
                self.begin_stamp(kept);
                let advance = self.next_turn(self.round.keep_before);
                Advance {
                    new_epoch: true,
                    ..advance
                }
            }
            None => {
                self.phase = HostPhase::Final;
                Advance {
                    settled: true,
                    ..Advance::default()
                }
            }
        }
    }

    /// The outcome robot `path.robot` sent at its turn (its owner sent it: the caller checked
    /// the sender). A path that does not fit the table counts as a no-path record, so that a
    /// robot that planned wrong stands still instead of driving into the robots above it.
    pub fn on_path(&mut self, path: &ReceivedPath) -> Result<Advance, PathRefused> {
        let robot = path.robot;
        let id = robot + 1;
        if path.rejoin() {
            return self.on_rejoin(path).map(|_| Advance::default());
        }
        if path.stamp != self.stamp() || self.phase != HostPhase::Planning {
            return Err(PathRefused::WrongStamp {
                robot: id,
                stamp: path.stamp,
                current: self.stamp(),
            });
        }
        if self.turn_robot() != Some(robot) {
            return Err(PathRefused::NotItsTurn { robot: id });
        }
        if path.version != self.version {
            return Err(PathRefused::StaleTable {
                robot: id,
                found: path.version,
                current: self.version,
            });
        }
        let start = self.grid.index(self.generation.tasks[robot].start);
        if path.cells.first() != Some(&start) {
            let c = self.grid.cell(start);
            return Err(PathRefused::WrongStart {
                robot: id,
                x: c.x,
                y: c.y,
            });
        }
        let outcome = if path.no_path() {
            Outcome::NoPath
        } else if self.table.admits(&path.cells) {
            Outcome::Path(path.cells.clone())
        } else {
            tracing::error!(
                robot = id,
                "a path crosses what robots above it reserved; it stands still instead"
            );
            Outcome::NoPath
        };
        let start = self.grid.index(self.generation.tasks[robot].start);
        // A heap table grows its arenas: it is never full.
        let _ = reserve_outcome_in(&mut self.table, &self.free, start, Some(&outcome));
        self.outcomes[robot] = Some(outcome);
        self.log.push(robot);
        let rank = self.turn.unwrap_or(0);
        Ok(self.next_turn(rank + 1))
    }

    /// A lost robot's way back (or a robot without a path that found one after a loss),
    /// planned around every committed path with `base` rejoins before it. Returns the rejoin
    /// count at which it was accepted (its body's `plan_seq`).
    pub fn on_rejoin(&mut self, path: &ReceivedPath) -> Result<u32, PathRefused> {
        let id = path.robot + 1;
        if self.phase != HostPhase::Final || path.stamp.generation != self.generation.number {
            return Err(PathRefused::RejoinTooEarly { robot: id });
        }
        if path.rejoin_base != self.rejoins {
            return Err(PathRefused::RejoinTooLate {
                robot: id,
                base: path.rejoin_base,
                current: self.rejoins,
            });
        }
        self.rejoins += 1;
        self.outcomes[path.robot] = Some(Outcome::Rejoin {
            cells: path.cells.clone(),
            base: path.rejoin_base,
        });
        self.log.push(path.robot);
        Ok(self.rejoins)
    }

    /// Writes the schedule as it stands into `blocks` (a loaned sample holding whatever it
    /// held before) and `header`. A sample that holds the same stamp's table up to some
    /// outcome is brought up to date with the outcomes after it; any other is written anew.
    pub fn write_sample(
        &mut self,
        header: &mut ScheduleHeader,
        blocks: &mut [ScheduleBlock],
    ) -> Result<(), SampleTooSmall> {
        let layout = self.layout;
        let Some(mut w) = ScheduleWriter::new(&layout, blocks) else {
            return Err(SampleTooSmall(layout));
        };
        let written = self.bring_up_to_date(&mut w);
        if written.is_err() {
            // Whatever it holds now is half a table: the next use writes it anew.
            w.mark.version = 0;
            self.layout = layout.grown(0, 0, 0);
            return Err(SampleTooSmall(layout));
        }
        *header = ScheduleHeader {
            version: self.version,
            t0_s: self.generation.t0_s,
            generation: self.generation.number,
            epoch: self.epoch,
            seq: self.log.len() as u32,
            flags: if self.is_final() {
                ScheduleFlags::FINAL.bits()
            } else {
                0
            },
            robots: self.generation.members.len() as u32,
            turn: self.turn_robot().map_or(0, |r| r as u32 + 1),
            rejoins: self.rejoins,
            step_offset: self.generation.step_offset,
            settings: WireSettings::from_settings(&self.settings),
            ..ScheduleHeader::default()
        };
        layout.describe(header);
        Ok(())
    }

    fn bring_up_to_date(&self, w: &mut ScheduleWriter<'_>) -> Result<(), TableFull> {
        let fresh = w.mark.version != self.version || w.mark.seq as usize > self.log.len();
        tracing::trace!(
            target: "fleet::chain",
            fresh,
            behind = self.log.len() as u64 - w.mark.seq.min(self.log.len() as u64),
            "schedule sample"
        );
        if fresh {
            w.mark.version = 0;
            w.mark.seq = 0;
            w.mark.path_cells_used = 0;
            clear_table(w, TableMeta::new(&self.grid, self.settings.separation));
            self.write_base(w)?;
            for r in 0..self.generation.members.len() {
                w.directory[r] = self.entry(r, false);
            }
            for &a in &self.round.order[..self.round.keep_before] {
                self.append_cells(w, a)?;
            }
        }
        for &r in &self.log[w.mark.seq as usize..] {
            if !matches!(self.outcomes[r], Some(Outcome::Rejoin { .. })) {
                self.reserve(w, r)?;
            }
            w.directory[r] = self.entry(r, true);
            self.append_cells(w, r)?;
            w.mark.seq += 1;
        }
        w.mark.version = self.version;
        Ok(())
    }

    fn append_cells(&self, w: &mut ScheduleWriter<'_>, r: usize) -> Result<(), TableFull> {
        if let Some(cells) = self.outcomes[r].as_ref().and_then(Outcome::cells) {
            if !w.append_path(r, cells) {
                return Err(TableFull {
                    intervals: 0,
                    departures: 0,
                });
            }
        }
        Ok(())
    }

    /// Robot `r`'s directory entry; `done` once its outcome of the stamp is in.
    fn entry(&self, r: usize, done: bool) -> DirectoryEntry {
        let rank = self.round.order.iter().position(|&a| a == r);
        let mut flags = EntryFlags::empty();
        flags.set(EntryFlags::MEMBER, self.is_member(r));
        flags.set(
            EntryFlags::STUCK,
            self.round.stuck.get(r).copied().unwrap_or(false),
        );
        let kept = rank.is_some_and(|k| k < self.round.keep_before);
        flags.set(EntryFlags::KEPT, kept);
        let outcome = self.outcomes[r].as_ref();
        if done || kept {
            flags.set(EntryFlags::DONE, outcome.is_some() || kept);
            flags.set(
                EntryFlags::NO_PATH,
                outcome.is_none_or(|o| o.cells().is_none()),
            );
            flags.set(
                EntryFlags::REJOIN,
                matches!(outcome, Some(Outcome::Rejoin { .. })),
            );
        }
        DirectoryEntry {
            rank: rank.map_or(DirectoryEntry::NOT_A_MEMBER, |k| k as u32),
            flags: flags.bits(),
            start: self.grid.index(self.generation.tasks[r].start),
            cells_at: 0,
            cells_len: 0,
            rejoin_base: match outcome {
                Some(Outcome::Rejoin { base, .. }) => *base,
                _ => 0,
            },
            _reserved: [0; 2],
        }
    }
}

/// Reserves an outcome in `store`: its path, or (none, or no path) its `start` for ever, as
/// [`crate::plan::reserve_outcome`] does.
fn reserve_outcome_in<S: TableStore + ?Sized>(
    store: &mut S,
    free: &[bool],
    start: CellIndex,
    outcome: Option<&Outcome>,
) -> Result<(), TableFull> {
    match outcome.and_then(Outcome::cells) {
        Some(cells) => reserve_path_in(store, free, cells),
        None => {
            reserve_static_in(store, free, start);
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests;
