//! The `fleet-sim` process: owns the clock and the world, hosts the fleet's reservation
//! schedule, publishes `world` every tick (every robot's pose and reported progress), applies
//! the robots' wheel speeds, records the trace, and ends the run when every robot is done.
//!
//! It is the hub of the run's bus: it hears each robot (reports and paths, N → 1) and speaks
//! to all (world and schedule, 1 → N), so no robot process needs a port per other robot.
//!
//! The clock holds at 0 until the plan of generation 0 is final and every robot follows it,
//! so that planning, however long it takes, costs no sim time and robots all start together.
//! While it holds, the world is published ten times a wall second as a sign of life, and
//! wakes the robots only when it has news for them (`WorldNews`).

use std::path::PathBuf;
use std::time::{Duration, Instant};

use serde::Serialize;

use crate::bus::{
    run_until_error, sender_pid, Bell, Bus, Flow, Inlet, Ipc, Loaned, Outlet, Reader, Role,
    SchedulePublisher,
};
use crate::control::WheelSpeeds;
use crate::map::{CellIndex, Scenario};
use crate::plan::PlanSettings;
use crate::protocol::{
    validate_path, validate_report, PathContext, PathHeader, Phase, Report, RobotFlags,
    RobotReport, RobotState, RunShape, Stamp, WireCell, WorldFlags, WorldHeader,
};
use crate::schedule::{body_cells, ScheduleHost};
use crate::sim::{write_trace, SimSettings, TraceRecorder, World, DEFAULT_FRAME_INTERVAL_S};

use super::liveness::{check_process, Heard, LossCause};
use super::{enter_run, load_scenario, Liveness, Pace, Rejections, RuntimeError, Silence};

const HOLD_PUBLISH: Duration = Duration::from_millis(100);
/// After the run is over, the last sample is re-sent this long so that every process sees it.
const LINGER: Duration = Duration::from_millis(300);
/// The clock steps in lockstep with the robots: a tick follows only when every robot still
/// driving has answered the last world sample with its wheel speeds, so a robot process that
/// the OS runs late (a loaded machine, hundreds of processes on two cores) slows the run
/// instead of drifting behind its neighbours. The clock waits for a late robot as long as the
/// robot could be silent without being declared lost (the failure timeout, at least this
/// long): had it stopped only the late body and let the others drive on, robots of a
/// rotation (each entering the next one's cell in the same step, as their plan has them)
/// would drive into a member held still.
const LOCKSTEP_GRACE_MIN: Duration = Duration::from_millis(250);
/// How often every driver's process is checked (one small read each).
const PROCESS_CHECK_EVERY: Duration = Duration::from_millis(100);
/// A robot that never announces itself is declared lost this long after the simulator
/// started (or twice the failure timeout, if longer), plus [`STARTUP_GRACE_PER_ROBOT`] for
/// every robot; should it start later, it rejoins.
const STARTUP_GRACE_MIN: Duration = Duration::from_secs(20);
/// Spawning a thousand robot processes on two cores took 16-24 s: the last ones spawned
/// were declared lost before they could announce themselves.
const STARTUP_GRACE_PER_ROBOT: Duration = Duration::from_millis(20);
/// A lost robot whose process is back gets this long to rejoin around the committed plan
/// before it is admitted into a new generation that everyone plans with it.
const REJOIN_PATIENCE: Duration = Duration::from_secs(4);
/// How often the publishers connect late subscribers (and deliver them the history).
const CONNECT_EVERY: Duration = Duration::from_millis(20);
/// A robot rung for its turn that has not answered this long is rung again, with the
/// schedule sent anew: a wake-up that found the robot before it knew the run (its first
/// world sample still on the way) or a sample it missed costs this, not the run.
const TURN_PATIENCE: Duration = Duration::from_millis(300);
/// The default failure timeout: a robot silent for this long is lost even if its process
/// lives (it is paused or hung).
pub const DEFAULT_FAILURE_TIMEOUT: Duration = Duration::from_secs(2);
/// The default time the run waits for a lost robot to rejoin before it ends without it.
pub const DEFAULT_REJOIN_WAIT: Duration = Duration::from_secs(3);

/// What `fleet-sim` is told.
#[derive(Debug, Clone)]
pub struct SimOptions {
    pub run: String,
    /// Where the run folders are (default [`crate::bus::DEFAULT_RUN_BASE`]).
    pub run_dir: Option<PathBuf>,
    pub config: Option<PathBuf>,
    /// Sim seconds per wall second.
    pub speed: f64,
    pub trace: Option<PathBuf>,
    /// Where to write the result JSON (the supervisor reads it).
    pub result: Option<PathBuf>,
    /// The run fails when it is not over after this much sim time.
    pub max_sim_time_s: f64,
    /// A robot silent this long (wall time) is declared lost.
    pub failure_timeout: Duration,
    /// Once everyone else is done, how long (wall time) the run waits for lost robots to
    /// rejoin before it ends without them.
    pub rejoin_wait: Duration,
    /// How the fleet plans: the schedule is built for these, and every robot plans with them.
    pub settings: PlanSettings,
}

/// What happened to one robot, for the summary.
#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq, Default)]
pub struct RobotRecord {
    /// 1-based.
    pub id: usize,
    /// The last phase its driving process reported (`lost` when it ended lost).
    pub phase: String,
    /// How often the simulator declared it lost.
    pub times_lost: u32,
    /// How often a process rejoined for it.
    pub rejoins: u32,
}

/// What the simulator saw, for the supervisor's summary.
#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct SimResult {
    pub collisions: usize,
    /// `null` when fewer than two bodies ever existed.
    pub min_clearance_m: Option<f64>,
    pub sim_time_s: f64,
    /// Per robot (id − 1): the last phase it reported.
    pub phases: Vec<String>,
    /// Robots (1-based) whose final plan has no path for them.
    pub unreachable: Vec<usize>,
    /// Robots (1-based) that ended the run lost.
    pub lost: Vec<usize>,
    /// Robots (1-based) whose bodies stood still on their goal cells at the end: who
    /// arrived, as the simulator sees it.
    pub on_goal: Vec<usize>,
    /// Planning rounds after the first: repair rounds, and every replan after a loss.
    pub replans: u32,
    /// Fault generations: how often a robot was declared lost.
    pub generations: u32,
    pub robots: Vec<RobotRecord>,
    /// Every robot reported a final phase (the run ended by itself).
    pub completed: bool,
}

/// Which world samples wake the robots. While the clock holds, a sample that says what the
/// last one that woke them said goes out without waking anyone: a wake-up of every robot at
/// once is hundreds of passes on two cores. What a robot must act on wakes it: the clock, a
/// lost body, a generation, the final plan, a rejoin, the run's end. The progress
/// every robot reports during the planning chain is not news (it would wake every robot on
/// every hop).
#[derive(Debug, Default)]
struct WorldNews {
    /// What the newest sample that woke the robots said, hashed (the fields that are news).
    woken_with: Option<u64>,
}

impl WorldNews {
    fn key(header: &WorldHeader, robots: &[RobotState]) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = rustc_hash::FxHasher::default();
        (
            header.flags,
            header.generation,
            header.rejoins,
            header.schedule_final,
            header.collisions,
        )
            .hash(&mut h);
        // A driver named is no news: no robot acts on another's driver while the clock holds
        // (the simulator rings the first turn once every body has one, and a rejoin is news
        // by its plan_seq). While a thousand robots join, every sample names new drivers, and
        // waking every robot with each took the CPU the robots still starting needed.
        for r in robots {
            (r.flags & RobotFlags::LOST.bits(), r.plan_seq).hash(&mut h);
        }
        h.finish()
    }

    /// Whether this sample would wake the robots.
    fn is_news(&self, header: &WorldHeader, robots: &[RobotState]) -> bool {
        header.clock_running()
            || header.run_over()
            || self.woken_with != Some(Self::key(header, robots))
    }

    /// Whether this sample wakes the robots (and, if it does, remember it).
    fn wakes(&mut self, header: &WorldHeader, robots: &[RobotState]) -> bool {
        if header.clock_running() {
            // Every sample wakes; so will the first one once the clock holds.
            self.woken_with = None;
            return true;
        }
        let news = self.is_news(header, robots);
        if news {
            self.woken_with = Some(Self::key(header, robots));
        }
        news
    }
}

/// The simulator's view of one robot: who drives it, whether it is alive, what it reported.
#[derive(Debug, Clone, Default)]
struct Tracked {
    /// The process (as the transport names it) whose messages count for the body; 0 before
    /// anyone announced itself.
    owner: u32,
    lost: bool,
    lost_since: Option<Instant>,
    last_heard: Option<Instant>,
    /// Another process that announced itself for this robot, and when it was last heard.
    newcomer: Option<(u32, Instant)>,
    /// The driver's newest report.
    report: Option<Report>,
    times_lost: u32,
    rejoins: u32,
    /// The rejoin count at which its rejoin path was accepted in this generation (0: none).
    plan_seq: u32,
    /// The sim time of the newest wheel speeds it sent.
    answered_s: f64,
    /// Told the log that a second process claims it (once per newcomer).
    told_claim: bool,
    /// Told the log that it claims an arrival its body does not show.
    told_false_arrival: bool,
}

impl Tracked {
    fn phase(&self) -> Option<Phase> {
        self.report.map(|r| r.phase)
    }

    fn stamp(&self) -> Option<Stamp> {
        self.report.map(|r| r.stamp)
    }

    /// Done for this generation: a final phase reported in it.
    fn is_done(&self, generation: u32) -> bool {
        self.phase().is_some_and(Phase::is_final)
            && self.stamp().is_some_and(|s| s.generation == generation)
    }

    fn heard(&self) -> Heard {
        Heard {
            owner: self.owner,
            lost: self.lost,
            last_heard: self.last_heard,
        }
    }
}

pub fn run(options: &SimOptions) -> Result<SimResult, RuntimeError> {
    if !(options.speed.is_finite() && options.speed > 0.0) {
        return Err(RuntimeError::Usage(format!(
            "--speed must be a positive number, found {}",
            options.speed
        )));
    }
    for path in [&options.trace, &options.result].into_iter().flatten() {
        crate::check_output_file(path).map_err(RuntimeError::Usage)?;
    }
    let scenario = load_scenario(options.config.as_deref())?;
    // Started by hand, it needs the open files that `fleet up` would have raised the
    // limit for (about 13 a robot).
    super::limits::raise_file_limit(scenario.robots.len())?;
    let (ns, config) = enter_run(&options.run, options.run_dir.as_deref())?;
    let secret = ns.secret()?;
    let shape = RunShape::new(scenario.robots.len(), &scenario.grid);
    let bus = Bus::<Ipc>::join(&config, "sim", shape, Role::Hub)?;
    // The robots trust the world and schedule of the process the run folder names.
    ns.become_hub()?;
    let reports_in = bus.report_inlet()?;
    let mut sim = Simulator::new(&bus, &reports_in, &scenario, options)?;
    sim.secret = Some(secret);
    let outcome = run_until_error(
        &[reports_in.listener()],
        Some(sim.interval),
        sim.interval.min(HOLD_PUBLISH),
        |_| sim.pass(),
    );
    let result = sim.result();
    if let Some(path) = &options.trace {
        let trace = sim.recorder.finish(&sim.world);
        write_trace(path, &trace).map_err(|e| match e {
            crate::sim::SimError::TraceWrite { source, .. } => RuntimeError::Output {
                path: path.clone(),
                what: "trace",
                source,
            },
            other => RuntimeError::Usage(other.to_string()),
        })?;
    }
    if let Some(path) = &options.result {
        let text = serde_json::to_string_pretty(&result).unwrap_or_default();
        std::fs::write(path, text).map_err(|source| RuntimeError::Output {
            path: path.clone(),
            what: "result",
            source,
        })?;
    }
    // The trace and the result are written first, so a failed run still leaves its record.
    outcome.map(|_| result)
}

/// The simulator: the world, the schedule, the robots as it knows them, and its ports.
struct Simulator<'b> {
    bus: &'b Bus<Ipc>,
    scenario: &'b Scenario,
    options: &'b SimOptions,
    world: World,
    recorder: TraceRecorder,
    host: ScheduleHost,
    world_out: Outlet<Ipc, [RobotState], WorldHeader>,
    schedule_out: SchedulePublisher<Ipc>,
    paths_in: Reader<Ipc, [WireCell], PathHeader>,
    reports_in: &'b Inlet<Ipc, RobotReport, ()>,
    robots: Vec<Tracked>,
    bells: Vec<Option<Bell<Ipc>>>,
    /// The schedule changed and waits to be published; then these robots are rung.
    schedule_dirty: bool,
    rings: Vec<usize>,
    /// The robot whose turn it is, and when it was rung.
    rung: Option<(usize, Instant)>,
    generation: u32,
    generation_start_s: f64,
    /// Repair rounds and replans, for the summary.
    replans: u32,
    running: bool,
    over_since: Option<Instant>,
    pace: Pace,
    interval: Duration,
    tick_s: f64,
    last_step: Instant,
    last_publish: Option<Instant>,
    last_connect: Option<Instant>,
    last_process_check: Option<Instant>,
    news: WorldNews,
    /// Something a robot acts on changed since the last world sample (a driver, a loss, a
    /// generation, the final plan, a rejoin, the clock, the run's end): the next pass sends
    /// one. Other passes (most of them: every report wakes the simulator) build none.
    news_pending: bool,
    liveness: Liveness,
    rejections: Rejections,
    states: Vec<RobotState>,
    header: WorldHeader,
    /// The run's secret, which admission proofs are checked against.
    secret: Option<crate::protocol::RunSecret>,
}

impl<'b> Simulator<'b> {
    fn new(
        bus: &'b Bus<Ipc>,
        reports_in: &'b Inlet<Ipc, RobotReport, ()>,
        scenario: &'b Scenario,
        options: &'b SimOptions,
    ) -> Result<Self, RuntimeError> {
        let n = scenario.robots.len();
        let sim_error = |e: crate::sim::SimError| RuntimeError::Usage(e.to_string());
        let world = World::new(scenario, SimSettings::default()).map_err(sim_error)?;
        let recorder = TraceRecorder::new(scenario, DEFAULT_FRAME_INTERVAL_S).map_err(sim_error)?;
        let tick_s = 1.0 / scenario.controller.control_hz;
        let interval = Duration::from_secs_f64(tick_s / options.speed);
        let now = Instant::now();
        Ok(Self {
            world_out: bus.world_outlet()?,
            schedule_out: bus.schedule_outlet()?,
            paths_in: bus.path_reader()?,
            reports_in,
            host: ScheduleHost::new(scenario, options.settings, bus.shape()),
            world,
            recorder,
            robots: vec![Tracked::default(); n],
            bells: (0..n).map(|_| None).collect(),
            schedule_dirty: false,
            rings: Vec::new(),
            rung: None,
            generation: 0,
            generation_start_s: 0.0,
            replans: 0,
            running: false,
            over_since: None,
            pace: Pace::start(interval, now),
            interval,
            tick_s,
            last_step: now,
            last_publish: None,
            last_connect: None,
            last_process_check: None,
            news: WorldNews::default(),
            news_pending: true,
            liveness: Liveness {
                silence: Silence {
                    failure_timeout: options.failure_timeout,
                    startup_grace: (2 * options.failure_timeout).max(STARTUP_GRACE_MIN)
                        + STARTUP_GRACE_PER_ROBOT * n as u32,
                },
                started: now,
            },
            rejections: Rejections::default(),
            states: vec![RobotState::default(); n],
            header: WorldHeader {
                robots: n as u32,
                ..WorldHeader::default()
            },
            secret: None,
            bus,
            scenario,
            options,
        })
    }

    fn pass(&mut self) -> Result<Flow, RuntimeError> {
        // Silence is measured up to the moment this pass began to receive: with hundreds of
        // robots a pass can take a while, and a robot heard at its start is not silent at
        // its end.
        let heard_by = Instant::now();
        if self
            .last_connect
            .is_none_or(|t| t.elapsed() >= CONNECT_EVERY)
        {
            self.world_out.update_connections()?;
            self.schedule_out.update_connections()?;
            self.last_connect = Some(Instant::now());
        }
        self.take_reports()?;
        self.take_paths()?;
        let over = self.over_since.is_some();
        if !over {
            self.find_losses(heard_by);
            self.admit_returning();
            self.start_planning();
        }
        self.start_clock();
        self.check_finished();
        self.ring_again();
        let stepped = self.step_if_due();
        // The world first: a robot rung for its turn has then seen the sample that made it a
        // member of the run.
        self.publish_world(stepped)?;
        self.publish_schedule()?;
        if self.news_pending {
            // The schedule's news (the plan is final, a rejoin) goes out in a world sample
            // now, not at the next pass: that waited for the next tick or report, up to a
            // tick's wall time (5 ms at --speed 10, 25 ms at --speed 2), before any robot
            // learned that the plan is final.
            self.publish_world(false)?;
        }
        if self.over_since.is_some_and(|t| t.elapsed() >= LINGER) {
            return Ok(Flow::Stop);
        }
        if self.world.time_s() > self.options.max_sim_time_s {
            return Err(RuntimeError::SimTimeLimit {
                seconds: self.options.max_sim_time_s,
            });
        }
        Ok(Flow::Continue)
    }

    /// Reports: every robot's status and wheel speeds, from the process that drives its body.
    fn take_reports(&mut self) -> Result<(), RuntimeError> {
        let mut reports = Vec::new();
        let grid = &self.scenario.grid;
        let n = self.robots.len();
        let rejections = &mut self.rejections;
        let draining = Instant::now();
        let taken = self.reports_in.drain(|origin, wire| {
            let pid = sender_pid(origin);
            match validate_report(&wire, grid, n) {
                Ok(r) => reports.push((pid, r)),
                Err(e) => rejections.reject(pid, "report", e.kind(), &e),
            }
        })?;
        tracing::trace!(target: "fleet::chain", taken, drain_us = draining.elapsed().as_micros() as u64, "reports drained");
        for (pid, report) in reports {
            self.on_report(pid, report)?;
        }
        Ok(())
    }

    fn on_report(&mut self, pid: u32, report: Report) -> Result<(), RuntimeError> {
        let r = report.robot;
        let admitted = self.secret.as_ref().is_some_and(|secret| {
            crate::protocol::admission::admits(secret, r as u32 + 1, pid, report.proof)
        });
        let t = &mut self.robots[r];
        if t.owner != pid && !admitted {
            // Not the driver, and no proof that it may become one: heard, and ignored.
            self.rejections.reject(
                pid,
                "report",
                "not admitted",
                &format_args!(
                    "a report for robot {} from a process that may not drive it",
                    r + 1
                ),
            );
            return Ok(());
        }
        if report.stamp.generation > self.generation {
            self.rejections.reject(
                pid,
                "report",
                "future generation",
                &format_args!(
                    "robot {}'s report is of generation {}, the run is at {}",
                    r + 1,
                    report.stamp.generation,
                    self.generation
                ),
            );
            return Ok(());
        }
        if t.owner == 0 && !t.lost {
            // The first process heard for a body nobody drives drives it.
            t.owner = pid;
            self.news_pending = true;
            tracing::info!(robot = r + 1, process = pid, "robot announced itself");
        }
        if t.owner != pid {
            // A restarted process announcing itself, or a second one for the robot.
            if t.newcomer.is_none_or(|(p, _)| p != pid) {
                t.told_claim = false;
                tracing::info!(
                    robot = r + 1,
                    process = pid,
                    "a new process announced itself for a robot"
                );
            }
            t.newcomer = Some((pid, Instant::now()));
            return Ok(());
        }
        if self.bells[r].is_none() {
            self.bells[r] = self.bus.bell(r + 1)?;
        }
        t.last_heard = Some(Instant::now());
        if t.phase() != Some(report.phase) {
            tracing::info!(
                robot = r + 1,
                phase = report.phase.name(),
                t = self.world.time_s(),
                "robot phase"
            );
        }
        t.report = Some(report);
        self.recorder.set_waiting(r, report.waiting);
        if let Some((left, right)) = report.wheels {
            t.answered_s = t.answered_s.max(report.sim_time_s);
            let speeds = WheelSpeeds::new(left, right);
            if let Err(e) = self.world.set_wheels(r, speeds, report.sim_time_s) {
                self.rejections.reject(pid, "wheels", "not applied", &e);
            }
        }
        let halted = !matches!(report.phase, Phase::Halting | Phase::Joining | Phase::Lost);
        if halted && report.stamp.generation == self.generation {
            let advance = self.host.on_halted(r, report.cell);
            self.after(advance);
        }
        Ok(())
    }

    /// Paths: the outcome of a robot's turn, or a lost robot's way back.
    fn take_paths(&mut self) -> Result<(), RuntimeError> {
        let mut paths = Vec::new();
        let context = PathContext {
            grid: &self.scenario.grid,
            robots: self.robots.len(),
            max_path_len: self.bus.shape().max_path_len,
        };
        let rejections = &mut self.rejections;
        let draining = Instant::now();
        let taken = self.paths_in.drain(|origin, header, cells| {
            let pid = sender_pid(origin);
            match validate_path(header, cells, &context) {
                Ok(p) => paths.push((pid, p)),
                Err(e) => rejections.reject(pid, "path", e.kind(), &e),
            }
        })?;
        if taken > 0 {
            tracing::debug!(target: "fleet::chain", taken, drain_us = draining.elapsed().as_micros() as u64, "paths drained");
        }
        for (pid, path) in paths {
            self.on_path(pid, path);
        }
        Ok(())
    }

    fn on_path(&mut self, pid: u32, path: crate::protocol::ReceivedPath) {
        let r = path.robot;
        let t = &self.robots[r];
        let returning = t.lost && t.newcomer.is_some_and(|(p, _)| p == pid);
        let driver = t.owner == pid && !t.lost;
        if !(driver || path.rejoin() && returning) {
            self.rejections.reject(
                pid,
                "path",
                "not the driver",
                &format_args!(
                    "robot {}'s path from a process that does not drive it",
                    r + 1
                ),
            );
            return;
        }
        if path.rejoin() {
            match self.host.on_rejoin(&path) {
                Ok(seq) => {
                    let t = &mut self.robots[r];
                    t.plan_seq = seq;
                    t.rejoins += 1;
                    if t.lost {
                        t.lost = false;
                        t.lost_since = None;
                        t.owner = pid;
                        t.last_heard = Some(Instant::now());
                        t.newcomer = None;
                        self.world.release(r);
                        tracing::info!(robot = r + 1, process = pid, "robot rejoined");
                    }
                    self.record(r, &path.cells);
                    self.schedule_dirty = true;
                    self.news_pending = true;
                }
                Err(e) => {
                    tracing::info!(robot = r + 1, reason = %e, "a rejoin path was not taken; it plans again")
                }
            }
            return;
        }
        tracing::debug!(target: "fleet::chain", robot = r + 1, "path in");
        match self.host.on_path(&path) {
            Ok(advance) => self.after(advance),
            Err(e) => self.rejections.reject(pid, "path", "refused", &e),
        }
    }

    /// What the host decided: publish the schedule, ring whose turn it is, count rounds, and
    /// record a final plan in the trace.
    fn after(&mut self, advance: crate::schedule::Advance) {
        if advance == crate::schedule::Advance::default() {
            return;
        }
        self.schedule_dirty = true;
        self.rings.extend(advance.ring);
        if advance.new_epoch {
            self.replans += 1;
        }
        if advance.settled {
            let outcomes: Vec<(usize, Vec<CellIndex>)> = self
                .host
                .outcomes()
                .iter()
                .enumerate()
                .filter(|(r, _)| self.host.is_member(*r))
                .map(|(r, o)| {
                    let cells = o.as_ref().and_then(|o| o.cells()).map(<[_]>::to_vec);
                    (r, cells.unwrap_or_default())
                })
                .collect();
            for (r, cells) in outcomes {
                self.record(r, &cells);
            }
            tracing::info!(
                generation = self.generation,
                epoch = self.host.stamp().epoch,
                "the plan is final"
            );
        }
    }

    /// Records robot `r`'s path of the current stamp in the trace (empty: no path).
    fn record(&mut self, r: usize, cells: &[CellIndex]) {
        let grid = &self.scenario.grid;
        let cells: Vec<_> = cells.iter().map(|&c| grid.cell(c)).collect();
        let stamp = self.host.stamp();
        let t0 = self.host_t0();
        self.recorder.record_plan(r + 1, stamp.epoch, t0, &cells);
    }

    fn host_t0(&self) -> f64 {
        if self.generation == 0 {
            0.0
        } else {
            let step = (self.generation_start_s / self.scenario.step_s)
                .floor()
                .max(0.0);
            (step + crate::schedule::REPLAN_LEAD_STEPS as f64) * self.scenario.step_s
        }
    }

    /// Who is lost: a dead process, one silent past the failure timeout, or one that never
    /// announced itself.
    fn find_losses(&mut self, heard_by: Instant) {
        let due = self
            .last_process_check
            .is_none_or(|c| c.elapsed() >= PROCESS_CHECK_EVERY);
        if !due {
            return;
        }
        self.last_process_check = Some(Instant::now());
        let now = Instant::now();
        let running = self.running;
        let mut losses: Vec<(usize, LossCause)> = Vec::new();
        for (r, t) in self.robots.iter().enumerate() {
            let verdict = self
                .liveness
                .verdict(&t.heard(), now, heard_by, running, &check_process);
            if let Some(cause) = verdict {
                losses.push((r, cause));
            }
        }
        if losses.is_empty() {
            return;
        }
        for (r, cause) in &losses {
            let t = &mut self.robots[*r];
            t.lost = true;
            t.owner = 0;
            t.lost_since = Some(Instant::now());
            t.times_lost += 1;
            self.world.freeze(*r);
            tracing::warn!(
                robot = r + 1,
                generation = self.generation + 1,
                t = self.world.time_s(),
                "robot lost ({cause}); its body is frozen and the others replan"
            );
        }
        // What the dead left behind goes: the samples they held, their port slots.
        if losses.iter().any(|(_, c)| *c == LossCause::ProcessDied) {
            let census = self.bus.node_census();
            tracing::debug!(removed = census.dead.len(), "removed dead nodes' resources");
        }
        self.begin_generation();
    }

    /// A new generation: every robot not lost plans again, around the lost bodies.
    fn begin_generation(&mut self) {
        self.generation += 1;
        self.replans += 1;
        self.generation_start_s = self.world.time_s();
        for t in &mut self.robots {
            t.plan_seq = 0;
        }
        let members: Vec<bool> = self.robots.iter().map(|t| !t.lost).collect();
        let s = self.scenario;
        let frozen: Vec<CellIndex> = (0..members.len())
            .filter(|&r| !members[r])
            .flat_map(|r| body_cells(&s.grid, self.world.poses()[r], s.body.radius_m, s.cell_m))
            .collect();
        self.host
            .begin_generation(self.generation, members, frozen, self.generation_start_s);
        self.schedule_dirty = true;
        self.news_pending = true;
        self.rings.clear();
    }

    /// A lost robot whose process is back but has not found a way around the committed plan
    /// for a while (parked robots may wall it in for good): admitted into a new generation.
    fn admit_returning(&mut self) {
        let timeout = self.options.failure_timeout;
        let admitted: Vec<(usize, u32)> = self
            .robots
            .iter()
            .enumerate()
            .filter_map(|(r, t)| {
                let back = t.newcomer.filter(|(_, h)| h.elapsed() < timeout)?;
                let waited = t.lost_since.is_some_and(|l| l.elapsed() > REJOIN_PATIENCE);
                (t.lost && waited).then_some((r, back.0))
            })
            .collect();
        if admitted.is_empty() {
            return;
        }
        for &(r, pid) in &admitted {
            let t = &mut self.robots[r];
            t.lost = false;
            t.lost_since = None;
            t.owner = pid;
            t.last_heard = Some(Instant::now());
            t.newcomer = None;
            t.rejoins += 1;
            self.world.release(r);
            tracing::warn!(
                robot = r + 1,
                generation = self.generation + 1,
                "robot back without a way around the plan; everyone replans with it"
            );
        }
        self.begin_generation();
    }

    /// The first robot plans once every robot has joined (it reported since it saw the
    /// world) or is lost.
    fn start_planning(&mut self) {
        if self.host.phase() != crate::schedule::HostPhase::NotStarted {
            return;
        }
        let joined = self
            .robots
            .iter()
            .all(|t| t.lost || (t.owner != 0 && t.phase().is_some_and(|p| p != Phase::Joining)));
        if joined {
            tracing::info!(
                robots = self.robots.len(),
                "every robot has joined; planning starts"
            );
            let advance = self.host.start();
            self.header.planning_began_unix_ns = crate::protocol::unix_now_ns();
            self.news_pending = true;
            self.after(advance);
            self.schedule_dirty = true;
        }
    }

    /// The clock starts once the plan is final and every robot follows it.
    fn start_clock(&mut self) {
        if self.running || !self.host.is_final() {
            return;
        }
        let generation = self.generation;
        let planned = self.robots.iter().all(|t| {
            t.lost
                || (t.phase().is_some_and(Phase::has_final_plan)
                    && t.stamp().is_some_and(|s| s.generation == generation))
        });
        if planned {
            self.running = true;
            self.news_pending = true;
            // The robots answer the first running sample; the grace counts from it.
            self.last_step = Instant::now();
            self.pace = Pace::start(self.interval, self.last_step);
            tracing::info!(
                robots = self.robots.len(),
                "every robot has its plan; the clock starts"
            );
        }
    }

    fn check_finished(&mut self) {
        if self.over_since.is_some() {
            return;
        }
        let generation = self.generation;
        let timeout = self.options.failure_timeout;
        let rejoin_wait = self.options.rejoin_wait;
        let mut finished = true;
        for r in 0..self.robots.len() {
            let t = &self.robots[r];
            let done = if t.lost {
                let waited = t.lost_since.is_some_and(|l| l.elapsed() >= rejoin_wait);
                let coming = t.newcomer.is_some_and(|(_, h)| h.elapsed() < timeout);
                waited && !coming
            } else if t.is_done(generation) && t.phase() == Some(Phase::Arrived) {
                // What the simulator sees is the truth: a robot has arrived when its body
                // stands on its goal, whatever its process says.
                let on_goal = self.on_goal(r);
                if !on_goal && !t.told_false_arrival {
                    let p = self.world.poses()[r];
                    let goal = self.scenario.robots[r].goal;
                    tracing::warn!(
                        robot = r + 1,
                        x_m = p.x_m(),
                        y_m = p.y_m(),
                        goal_x = goal.x,
                        goal_y = goal.y,
                        "a robot reports that it arrived, but its body is not on its goal; \
                         ignored"
                    );
                    self.robots[r].told_false_arrival = true;
                }
                // And stopped there: a body still settling on its goal has not arrived.
                self.reached(r)
            } else {
                t.is_done(generation)
            };
            finished &= done;
        }
        if finished {
            self.over_since = Some(Instant::now());
            self.news_pending = true;
        }
    }

    /// One tick of the world, if one is due and every driving robot has answered the last
    /// sample (or the lockstep grace has passed).
    fn step_if_due(&mut self) -> bool {
        if !self.running || self.over_since.is_some() || !self.pace.due(Instant::now()) {
            return false;
        }
        let now_s = self.world.time_s();
        // The clock waits for every robot that drives its body: one that follows its plan,
        // and one that is done (arrived, or without a path) while its body still moves.
        let world = &self.world;
        let driving = |r: usize, t: &Tracked| {
            t.owner != 0
                && !t.lost
                && (t.phase().is_some_and(|p| !p.is_final()) || !world.is_at_rest(r))
        };
        let all_answered = self
            .robots
            .iter()
            .enumerate()
            .all(|(r, t)| !driving(r, t) || t.answered_s >= now_s - 1e-9);
        let since_step = self.last_step.elapsed();
        let grace = self.options.failure_timeout.max(LOCKSTEP_GRACE_MIN);
        if !all_answered && since_step < grace {
            return false;
        }
        // A driving robot that has not answered within the grace (paused, hung, or starved
        // of CPU) must not drive on its old command: its wheels stop for this tick. (An
        // arrived robot's body still settling on its goal was not waited for once, and,
        // driven on its last command while its process waited for a CPU, ran 0.3 m past the
        // goal into a wall.)
        let late: Vec<usize> = (0..self.robots.len())
            .filter(|&r| {
                let t = &self.robots[r];
                driving(r, t) && t.answered_s < now_s - 1e-9
            })
            .collect();
        for r in late {
            tracing::warn!(
                robot = r + 1,
                waited_s = since_step.as_secs_f64(),
                "no wheel command within the lockstep grace; the clock goes on \
                 with this robot's wheels stopped"
            );
            self.world.stop(r);
        }
        self.last_step = Instant::now();
        self.pace.ticked(self.last_step);
        let events = self.world.step(self.tick_s);
        for e in &events {
            if e.is_collision() {
                tracing::warn!(t = now_s, "collision: {}", e.kind);
            }
        }
        self.recorder.record_sim_events(&events);
        self.recorder.offer_frame(&self.world);
        true
    }

    /// The robot whose turn it is has not answered for a while: the schedule goes out again
    /// and it is rung again.
    fn ring_again(&mut self) {
        let turn = self.host.turn_robot();
        match self.rung {
            Some((r, at)) if Some(r) == turn && at.elapsed() >= TURN_PATIENCE => {
                tracing::debug!(
                    robot = r + 1,
                    "no path yet from the robot whose turn it is; ringing again"
                );
                self.schedule_dirty = true;
                self.rings.push(r);
                self.rung = None;
            }
            Some((r, _)) if Some(r) != turn => self.rung = None,
            _ => {}
        }
    }

    /// Writes the schedule into the next sample and, once it is out, rings whose turn it is.
    fn publish_schedule(&mut self) -> Result<(), RuntimeError> {
        if !self.schedule_dirty {
            return Ok(());
        }
        for _ in 0..4 {
            let blocks = self.host.layout().blocks();
            let host = &mut self.host;
            let mut full = false;
            let loaned = self.schedule_out.publish(blocks, |header, sample| {
                full = host.write_sample(header, sample).is_err();
                !full
            })?;
            match loaned {
                Loaned::Sent => {
                    self.schedule_dirty = false;
                    break;
                }
                // Readers hold every sample: the next pass tries again.
                Loaned::PoolEmpty => return Ok(()),
                // The host grew its layout: the next loan is larger.
                Loaned::Unsent => continue,
            }
        }
        if self.schedule_dirty {
            return Ok(());
        }
        let h = &mut self.header;
        let final_now = u32::from(self.host.is_final());
        // The robots act on a final plan and on rejoins: those are news. A path of the chain
        // is news only to the robot whose turn comes next, which its doorbell tells.
        if h.schedule_final != final_now || h.rejoins != self.host.rejoins() {
            self.news_pending = true;
        }
        h.schedule_version = self.host.version();
        h.schedule_epoch = self.host.stamp().epoch;
        h.schedule_final = final_now;
        h.rejoins = self.host.rejoins();
        let rang = !self.rings.is_empty();
        for r in std::mem::take(&mut self.rings) {
            tracing::debug!(target: "fleet::chain", robot = r + 1, "ring");
            self.rung = Some((r, Instant::now()));
            match &self.bells[r] {
                Some(bell) => bell.ring()?,
                None => {
                    tracing::warn!(
                        robot = r + 1,
                        "no doorbell to ring; it finds its turn on its next pass"
                    );
                }
            }
        }
        // The robot whose turn comes next is rung too: it finds that the turn is not yet
        // its own, and watches its doorbell without sleeping until its turn comes, so that
        // the ring of its turn does not have to wake it (40-100 µs a turn on this machine).
        if rang {
            if let Some(bell) = self.host.on_deck().and_then(|d| self.bells[d].as_ref()) {
                bell.ring()?;
            }
        }
        Ok(())
    }

    /// Publishes the world after a tick, with news, and ten times a second as a sign of life.
    fn publish_world(&mut self, stepped: bool) -> Result<(), RuntimeError> {
        let hold_due = self
            .last_publish
            .is_none_or(|t| t.elapsed() >= HOLD_PUBLISH);
        if !(stepped || hold_due || self.news_pending) {
            return Ok(());
        }
        self.fill_states();
        let clearance = self.world.min_clearance_m();
        let mut flags = WorldFlags::empty();
        flags.set(WorldFlags::CLOCK_RUNNING, self.running);
        flags.set(WorldFlags::RUN_OVER, self.over_since.is_some());
        self.header = WorldHeader {
            sim_time_s: self.world.time_s(),
            tick: self.world.tick(),
            min_clearance_m: if clearance.is_finite() {
                clearance
            } else {
                -1.0
            },
            generation_start_s: self.generation_start_s,
            robots: self.robots.len() as u32,
            flags: flags.bits(),
            collisions: self.world.collisions() as u32,
            generation: self.generation,
            published_unix_ns: crate::protocol::unix_now_ns(),
            ..self.header
        };
        if !self.world_out.offer_slice(self.header, &self.states)? {
            // Readers hold every sample of the pool: the next pass sends.
            return Ok(());
        }
        self.last_publish = Some(Instant::now());
        self.news_pending = false;
        if self.news.wakes(&self.header, &self.states) {
            self.world_out.notify()?;
        }
        Ok(())
    }

    /// Every robot's state as the world sample carries it: its body and its driver's newest
    /// report.
    fn fill_states(&mut self) {
        let grid = &self.scenario.grid;
        for (r, (s, p)) in self.states.iter_mut().zip(self.world.poses()).enumerate() {
            let t = &self.robots[r];
            let mut flags = RobotFlags::empty();
            flags.set(
                RobotFlags::WATCHDOG_STOPPED,
                self.world.is_stopped_by_watchdog(r),
            );
            flags.set(RobotFlags::LOST, t.lost);
            let report = t.report.filter(|_| !t.lost);
            if let Some(rep) = report {
                flags.set(RobotFlags::WAITING, rep.waiting);
                flags.set(RobotFlags::READY, rep.ready);
            }
            *s = RobotState {
                x_m: p.x_m(),
                y_m: p.y_m(),
                heading_rad: p.heading_rad(),
                flags: flags.bits(),
                owner: t.owner,
                plan_seq: t.plan_seq,
                phase: match (t.lost, report) {
                    (true, _) => Phase::Lost as u32,
                    (false, Some(rep)) => rep.phase as u32,
                    (false, None) => Phase::Joining as u32,
                },
                generation: report.map_or(0, |rep| rep.stamp.generation),
                epoch: report.map_or(0, |rep| rep.stamp.epoch),
                step_reached: report.map_or(0, |rep| rep.step_reached),
                cell: report.map_or_else(WireCell::default, |rep| {
                    WireCell::from_index(grid, rep.cell)
                }),
                _reserved: [0; 2],
            };
        }
    }

    /// Whether robot `r` has no path in the final plan (the schedule says so, not the robot;
    /// before the plan is final, what it reported).
    fn has_no_path(&self, r: usize) -> bool {
        if self.host.is_final() {
            let outcome = self.host.outcomes().get(r).and_then(Option::as_ref);
            self.host.is_member(r) && outcome.is_none_or(|o| o.cells().is_none())
        } else {
            self.robots[r].phase() == Some(Phase::NoPath)
        }
    }

    /// Whether robot `r`'s body has reached its goal: it stands on its goal cell (within a
    /// quarter cell of its centre) and stands still.
    fn reached(&self, r: usize) -> bool {
        self.on_goal(r) && self.world.is_at_rest(r)
    }

    /// Whether robot `r`'s body stands on its goal cell (within a quarter cell of its centre).
    fn on_goal(&self, r: usize) -> bool {
        let s = self.scenario;
        crate::control::stands_on(
            self.world.poses()[r].position_m(),
            s.robots[r].goal,
            s.cell_m,
        )
    }

    fn result(&self) -> SimResult {
        let phase_name = |t: &Tracked| {
            if t.lost {
                Phase::Lost.name()
            } else {
                t.phase().map_or("unknown", Phase::name)
            }
        };
        let n = self.robots.len();
        SimResult {
            collisions: self.world.collisions(),
            min_clearance_m: Some(self.world.min_clearance_m()).filter(|c| c.is_finite()),
            sim_time_s: self.world.time_s(),
            phases: self
                .robots
                .iter()
                .map(|t| phase_name(t).to_string())
                .collect(),
            unreachable: (0..n)
                .filter(|&r| !self.robots[r].lost && self.has_no_path(r))
                .map(|r| r + 1)
                .collect(),
            lost: (0..n)
                .filter(|&r| self.robots[r].lost)
                .map(|r| r + 1)
                .collect(),
            on_goal: (0..n).filter(|&r| self.reached(r)).map(|r| r + 1).collect(),
            replans: self.replans,
            generations: self.generation,
            robots: self
                .robots
                .iter()
                .enumerate()
                .map(|(r, t)| RobotRecord {
                    id: r + 1,
                    phase: phase_name(t).to_string(),
                    times_lost: t.times_lost,
                    rejoins: t.rejoins,
                })
                .collect(),
            completed: self.over_since.is_some(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn while_the_clock_holds_only_a_sample_with_news_wakes_the_robots() {
        let mut news = WorldNews::default();
        let header = WorldHeader::default();
        let mut robots = vec![RobotState::default(); 3];
        assert!(news.wakes(&header, &robots), "the first sample");
        assert!(!news.wakes(&header, &robots), "the same again");
        robots[1].owner = 7;
        assert!(!news.wakes(&header, &robots), "a driver named is no news");
        // Progress reported along the planning chain is not news.
        robots[2].phase = Phase::Planned as u32;
        robots[2].epoch = 1;
        assert!(!news.wakes(&header, &robots));
        robots[2].flags |= RobotFlags::LOST.bits();
        assert!(news.wakes(&header, &robots), "a lost body");
        let final_plan = WorldHeader {
            schedule_final: 1,
            ..header
        };
        assert!(news.wakes(&final_plan, &robots), "the plan is final");
        let next_generation = WorldHeader {
            generation: 1,
            ..final_plan
        };
        assert!(news.wakes(&next_generation, &robots));
        assert!(!news.wakes(&next_generation, &robots));
        let over = WorldHeader {
            flags: WorldFlags::RUN_OVER.bits(),
            ..next_generation
        };
        assert!(news.wakes(&over, &robots), "the run is over");
        // While the clock runs every sample wakes, and so does the first once it holds.
        let running = WorldHeader {
            flags: WorldFlags::CLOCK_RUNNING.bits(),
            ..next_generation
        };
        assert!(news.wakes(&running, &robots));
        assert!(news.wakes(&running, &robots));
        assert!(news.wakes(&next_generation, &robots));
        assert!(!news.wakes(&next_generation, &robots));
    }
}
