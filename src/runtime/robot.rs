//! The `fleet-robot` process: one robot's agent on the bus.
//!
//! Its ports, whatever the size of the fleet: the world and the schedule (read from the
//! simulator), its path and its reports (to the simulator), and its own doorbell.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use crate::bus::{
    run_until_error, sender_pid, Bus, Flow, Inlet, Ipc, LoopEnd, Outlet, Reader, Role, Wake,
};
use crate::map::Scenario;
use crate::protocol::{
    own_incarnation, validate_world, PathFlags, PathHeader, Phase, RobotReport, RobotState,
    RunShape, ScheduleBlock, ScheduleHeader, ScheduleView, WireCell, WorldHeader, HEARTBEAT,
    HEARTBEAT_HOLDING,
};
use crate::robot::{Actions, Agent, OutgoingPath, WorldView};

use super::{enter_run, load_scenario, process_alive, robot_node_name, Rejections, RuntimeError};

/// Without a world sample for this long (wall time) after the first, the simulator may be
/// gone (it publishes at least ten times a second, also while the clock holds): the robot
/// checks its process.
const SIM_SILENCE: Duration = Duration::from_secs(1);
/// A silent simulator whose process still runs (a loaded machine) is given this long.
const SIM_SILENCE_ALIVE: Duration = Duration::from_secs(15);
/// A robot that has heard no simulator this long after it started says once that it waits
/// (started by hand before `fleet-sim`, say, or in the wrong run).
const NO_SIM_YET_NOTICE: Duration = Duration::from_secs(10);
/// A process that finds another one driving its robot's body gives up after this long (the
/// simulator may still be finding out that the other one died).
const OWNER_CONFLICT_PATIENCE: Duration = Duration::from_secs(3);
/// How often the publishers connect late subscribers (and deliver them the history).
const CONNECT_EVERY: Duration = Duration::from_millis(50);
/// How long a robot whose turn comes next watches its doorbell without sleeping: most turns
/// of a chain on random-32-32-10 or the warehouse (searches of 30-200 µs, and the simulator's
/// part of the turn) end within it. Watching for 3 ms made turns on a busy machine slower.
const ON_DECK_WATCH: Duration = Duration::from_micros(500);
/// The longest sleep between two passes. While the clock runs every world sample wakes the
/// robot; while it holds, its doorbell and the world's news do, and a pass a half-second
/// sends its heartbeat and watches the simulator.
const IDLE: Duration = Duration::from_millis(500);

/// What `fleet-robot` is told.
#[derive(Debug, Clone)]
pub struct RobotOptions {
    pub run: String,
    /// Where the run folders are (default [`crate::bus::DEFAULT_RUN_BASE`]).
    pub run_dir: Option<PathBuf>,
    /// `None` runs the embedded maze1.
    pub config: Option<PathBuf>,
    /// 1-based.
    pub id: usize,
    /// Fault injection for tests and drills: the robot holds off its turn this long (wall
    /// time) after it starts (it is alive and heard, just slow), so that a test can kill it
    /// while the robots below it wait for its path.
    pub hold_turn: Option<Duration>,
}

/// Runs one robot until the run is over. Returns the exit code: 0 when it arrived (or has no
/// path and said so: the run reports it), 1 when it failed.
pub fn run(options: &RobotOptions) -> Result<u8, RuntimeError> {
    let scenario = load_scenario(options.config.as_deref())?;
    let incarnation = own_incarnation();
    let mut agent = Agent::new(&scenario, options.id, incarnation)
        .map_err(|e| RuntimeError::Usage(e.to_string()))?;
    agent.prepare();
    super::limits::raise_robot_file_limit()?;
    let (ns, config) = enter_run(&options.run, options.run_dir.as_deref())?;
    let proof = crate::protocol::admission::proof(&ns.secret()?, options.id as u32, incarnation);
    let shape = RunShape::new(scenario.robots.len(), &scenario.grid);
    let bus = Bus::<Ipc>::join(
        &config,
        &robot_node_name(options.id, incarnation),
        shape,
        Role::Robot,
    )?;
    let world_in = bus.world_inlet()?;
    let doorbell = bus.doorbell(options.id)?;
    let mut robot = RobotProcess::new(&bus, &world_in, &scenario, agent, options)?;
    robot.proof = proof;
    robot.ns = Some(ns);
    if let Some(d) = options.hold_turn {
        tracing::warn!(
            robot = options.id,
            seconds = d.as_secs_f64(),
            "fault injection: planning held off"
        );
    }
    let end = run_until_error(
        &[world_in.listener(), doorbell.listener()],
        None,
        IDLE,
        |wake| robot.pass(wake),
    )?;
    if end == LoopEnd::Signal {
        tracing::info!(robot = options.id, "stopped by a signal");
    }
    Ok(match robot.agent.phase() {
        Phase::Arrived | Phase::NoPath => 0,
        _ => 1,
    })
}

/// What a robot knows of the simulator: which process it is (the run's hub, as the run
/// folder names it), and when it last heard it.
#[derive(Debug, Default)]
struct SimWatch {
    pid: Option<u32>,
    last_heard: Option<Instant>,
    last_check: Option<Instant>,
    told_waiting: bool,
}

/// One robot process: its agent and ports, and the little it keeps between passes.
struct RobotProcess<'b> {
    scenario: &'b Scenario,
    agent: Agent,
    id: usize,
    world_in: &'b Inlet<Ipc, [RobotState], WorldHeader>,
    schedule_in: Reader<Ipc, [ScheduleBlock], ScheduleHeader>,
    /// The pages of the schedule sample read on this pass, to forget at its end.
    read_pages: Option<crate::bus::SamplePages>,
    paths_out: Outlet<Ipc, [WireCell], PathHeader>,
    reports_out: Outlet<Ipc, RobotReport, ()>,
    sim: SimWatch,
    /// The run's folder, where the hub is named.
    ns: Option<crate::bus::RunNamespace>,
    /// This process's admission proof, sent in every report.
    proof: [u64; 2],
    rejections: Rejections,
    heartbeat: u64,
    last_report: Option<Instant>,
    /// The sim time of the newest world sample it answered with wheel speeds.
    answered_s: f64,
    conflict_since: Option<Instant>,
    last_connect: Option<Instant>,
    started: Instant,
    hold_turn: Option<Duration>,
    /// Rung while its turn was held off: it looks once the hold is over.
    rung_while_held: bool,
    /// It has received a schedule sample (and so mapped the schedule's samples).
    schedule_seen: bool,
    /// The newest world sample said the clock runs.
    clock_running: bool,
    /// When the current pass began, and when it had taken in the world (for the planning
    /// chain's debug lines).
    pass_started: Instant,
    world_done: Instant,
    run_over: bool,
    /// Rung as the robot whose turn comes next: it watches its doorbell until then.
    on_deck_until: Option<Instant>,
}

impl<'b> RobotProcess<'b> {
    fn new(
        bus: &'b Bus<Ipc>,
        world_in: &'b Inlet<Ipc, [RobotState], WorldHeader>,
        scenario: &'b Scenario,
        agent: Agent,
        options: &RobotOptions,
    ) -> Result<Self, RuntimeError> {
        Ok(Self {
            world_in,
            schedule_in: bus.schedule_reader()?,
            read_pages: None,
            paths_out: bus.path_outlet()?,
            reports_out: bus.report_outlet()?,
            scenario,
            agent,
            id: options.id,
            sim: SimWatch::default(),
            ns: None,
            proof: [0; 2],
            rejections: Rejections::default(),
            heartbeat: 0,
            last_report: None,
            answered_s: f64::NEG_INFINITY,
            conflict_since: None,
            last_connect: None,
            started: Instant::now(),
            hold_turn: options.hold_turn,
            rung_while_held: false,
            schedule_seen: false,
            clock_running: false,
            pass_started: Instant::now(),
            world_done: Instant::now(),
            run_over: false,
            on_deck_until: None,
        })
    }

    fn pass(&mut self, wake: Wake) -> Result<Flow, RuntimeError> {
        self.pass_started = Instant::now();
        if self
            .last_connect
            .is_none_or(|t| t.elapsed() >= CONNECT_EVERY)
        {
            // Late subscribers (a simulator started after the robots) get the history.
            self.paths_out.update_connections()?;
            self.reports_out.update_connections()?;
            self.last_connect = Some(Instant::now());
        }
        if self.sim.pid.is_none() {
            // The simulator names itself in the run folder as it starts (a robot started by
            // hand may be there first).
            self.sim.pid = self.ns.as_ref().and_then(crate::bus::RunNamespace::hub);
        }
        let (mut actions, wheels) = self.take_world()?;
        self.world_done = Instant::now();
        if let Some(p) = actions.publish.take() {
            self.publish(p)?;
        }
        let rung = wake.fired(1) || self.rung_while_held;
        let held = self.hold_turn.is_some_and(|d| self.started.elapsed() < d);
        // The first schedule sample a process receives maps the publisher's data segment
        // (tens of microseconds for its megabytes of samples): taken while the robot waits,
        // not at its turn, where it would lie on the planning chain.
        let unmapped = !self.schedule_seen && self.sim.pid.is_some() && self.agent.is_planning();
        if held && rung {
            self.rung_while_held = true;
        } else if rung || actions.read_schedule || unmapped {
            self.rung_while_held = false;
            if let Some(p) = self.take_schedule()? {
                self.publish(p)?;
            }
        }
        self.check_ownership()?;
        self.send_report(wheels)?;
        if let Some(pages) = self.read_pages.take() {
            // SAFETY: the schedule's subscriber has not been called since the sample was
            // read (only the path and report publishers were), and the agent keeps copies.
            unsafe { pages.forget() };
        }
        if self.run_over {
            return Ok(Flow::Stop);
        }
        self.watch_sim()?;
        Ok(self.on_deck(rung))
    }

    /// A ring that was not its turn says that its turn comes next (see the simulator's
    /// rings): it watches its doorbell for a while instead of sleeping, so that the ring of
    /// its turn finds it awake.
    fn on_deck(&mut self, rung: bool) -> Flow {
        if !self.agent.awaits_turn() {
            self.on_deck_until = None;
            return Flow::Continue;
        }
        // Only with a CPU to spare: on a busy machine the watching process takes CPU time
        // from the robot planning and from the simulator, and turns took longer (1.1 ms a
        // hop on random-32-32-10 beside two busy processes, against 0.8 ms sleeping).
        let now = Instant::now();
        if rung && super::limits::cpu_to_spare() == Some(true) {
            self.on_deck_until = Some(now + ON_DECK_WATCH);
        }
        match self.on_deck_until {
            Some(until) if until > now => Flow::Watch(until - now),
            _ => {
                self.on_deck_until = None;
                Flow::Continue
            }
        }
    }

    /// Drains the world: every sample from the simulator goes to the agent; while the clock
    /// runs, the newest one not answered yet gets wheel speeds.
    fn take_world(
        &mut self,
    ) -> Result<(Actions, Option<crate::control::WheelSpeeds>), RuntimeError> {
        let mut actions = Actions::default();
        let mut wheels = None;
        let n = self.scenario.robots.len();
        let Self {
            world_in,
            agent,
            sim,
            rejections,
            answered_s,
            run_over,
            conflict_since,
            clock_running,
            ..
        } = self;
        world_in.drain(|origin, header, robots| {
            let pid = sender_pid(origin);
            if sim.pid != Some(pid) {
                rejections.reject(
                    pid,
                    "world",
                    "second publisher",
                    &"a world sample from a second world publisher, not the run's simulator",
                );
                return;
            }
            if let Err(e) = validate_world(header, robots, n) {
                rejections.reject(pid, "world", e.kind(), &e);
                return;
            }
            sim.last_heard = Some(Instant::now());
            let view = WorldView { header, robots };
            let more = agent.on_world(&view);
            actions.read_schedule |= more.read_schedule;
            if more.publish.is_some() {
                actions.publish = more.publish;
            }
            if header.clock_running() && header.sim_time_s > *answered_s {
                *answered_s = header.sim_time_s;
                wheels = Some(agent.control(&view));
            }
            match agent.owner_conflict(&view) {
                Some(_) => {
                    conflict_since.get_or_insert_with(Instant::now);
                }
                None => *conflict_since = None,
            }
            *run_over |= header.run_over();
            *clock_running = header.clock_running();
        })?;
        Ok((actions, wheels))
    }

    /// Drains the schedule (the simulator's samples only) into the agent; returns the path
    /// it planned, if it was its turn.
    fn take_schedule(&mut self) -> Result<Option<OutgoingPath>, RuntimeError> {
        let mut out = None;
        let n = self.scenario.robots.len();
        let cells = self.scenario.grid.len();
        let Self {
            schedule_in,
            agent,
            sim,
            rejections,
            id,
            pass_started,
            world_done,
            schedule_seen,
            read_pages,
            ..
        } = self;
        let drain_started = Instant::now();
        schedule_in.drain(|origin, header, blocks| {
            let pid = sender_pid(origin);
            if sim.pid != Some(pid) {
                rejections.reject(
                    pid,
                    "schedule",
                    "second publisher",
                    &"a schedule sample not from the simulator",
                );
                return;
            }
            *schedule_seen = true;
            let received = Instant::now();
            let view = match ScheduleView::new(header, blocks, n, cells) {
                Ok(view) => view,
                Err(e) => return rejections.reject(pid, "schedule", "layout", &e),
            };
            let started = Instant::now();
            let actions = agent.on_schedule(&view);
            // What the agent needs of the sample it has copied out: the table's pages its
            // search touched need not stay resident (they go once the turn's answer is out).
            *read_pages = crate::bus::SamplePages::of(blocks);
            if let Some(p) = actions.publish {
                tracing::debug!(
                    target: "fleet::chain",
                    robot = *id,
                    to_turn_us = (started - *pass_started).as_micros() as u64,
                    world_us = (*world_done - *pass_started).as_micros() as u64,
                    receive_us = (received - drain_started).as_micros() as u64,
                    view_us = (started - received).as_micros() as u64,
                    search_us = started.elapsed().as_micros() as u64,
                    "turn"
                );
                out = Some(p);
            }
        })?;
        Ok(out)
    }

    fn publish(&mut self, p: OutgoingPath) -> Result<(), RuntimeError> {
        let grid = &self.scenario.grid;
        let cells: Vec<WireCell> = p
            .cells
            .iter()
            .map(|&c| WireCell::from_index(grid, c))
            .collect();
        let mut flags = PathFlags::empty();
        flags.set(PathFlags::NO_PATH, p.no_path);
        flags.set(PathFlags::REJOIN, p.rejoin);
        let header = PathHeader {
            robot: self.id as u32,
            epoch: p.stamp.epoch,
            len: cells.len() as u32,
            flags: flags.bits(),
            generation: p.stamp.generation,
            rejoin_base: p.rejoin_base,
            version: p.version,
        };
        // Quietly: the report that follows (its phase changed) wakes the simulator.
        if !self.paths_out.offer_slice(header, &cells)? {
            return Err(RuntimeError::PathNotSent { robot: self.id });
        }
        tracing::info!(
            robot = self.id,
            generation = p.stamp.generation,
            epoch = p.stamp.epoch,
            cells = cells.len(),
            no_path = p.no_path,
            rejoin = p.rejoin,
            "published a path"
        );
        Ok(())
    }

    /// Reports on every change, with every wheel command, and as a heartbeat. Only a report
    /// the simulator must act on wakes it.
    fn send_report(
        &mut self,
        wheels: Option<crate::control::WheelSpeeds>,
    ) -> Result<(), RuntimeError> {
        let changed = self.agent.take_changed();
        let heartbeat = if self.clock_running {
            HEARTBEAT
        } else {
            HEARTBEAT_HOLDING
        };
        let due = self.last_report.is_none_or(|t| t.elapsed() >= heartbeat);
        if !(changed || due || wheels.is_some()) {
            return Ok(());
        }
        self.heartbeat += 1;
        let mut report = self.agent.report(self.heartbeat, self.answered_s.max(0.0));
        report.wheels = wheels.map(|w| (w.left_rad_s, w.right_rad_s));
        report.proof = self.proof;
        let wire = report.to_wire(&self.scenario.grid);
        if changed || wheels.is_some() {
            self.reports_out.send(wire)?;
        } else {
            self.reports_out.send_quietly(wire)?;
        }
        self.last_report = Some(Instant::now());
        Ok(())
    }

    fn check_ownership(&self) -> Result<(), RuntimeError> {
        let by = match self.agent.replaced_by() {
            Some(by) => by,
            None => match self.conflict_since {
                Some(since) if since.elapsed() > OWNER_CONFLICT_PATIENCE => 0,
                _ => return Ok(()),
            },
        };
        Err(RuntimeError::Replaced {
            robot: self.id,
            by,
            incarnation: self.agent.incarnation(),
        })
    }

    /// A simulator that has gone silent: gone for sure when its process is, otherwise given
    /// a while (a loaded machine).
    fn watch_sim(&mut self) -> Result<(), RuntimeError> {
        let Some(last) = self.sim.last_heard else {
            if !self.sim.told_waiting && self.started.elapsed() > NO_SIM_YET_NOTICE {
                self.sim.told_waiting = true;
                tracing::warn!(
                    robot = self.id,
                    seconds = self.started.elapsed().as_secs(),
                    "no world sample from a simulator yet; waiting for fleet-sim of this run"
                );
            }
            return Ok(());
        };
        let silent = last.elapsed();
        if silent < SIM_SILENCE {
            return Ok(());
        }
        let check_due = self
            .sim
            .last_check
            .is_none_or(|c| c.elapsed() >= Duration::from_millis(250));
        if !check_due {
            return Ok(());
        }
        self.sim.last_check = Some(Instant::now());
        let alive = self.sim.pid.is_some_and(process_alive);
        if !alive || silent > SIM_SILENCE_ALIVE {
            return Err(RuntimeError::SimulatorGone {
                seconds: silent.as_secs_f64(),
            });
        }
        Ok(())
    }
}
