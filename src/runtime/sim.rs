//! The `fleet-sim` process: owns the clock and the world, publishes `world` every tick,
//! applies `wheels`, records the trace, and ends the run when every robot is done.
//!
//! The clock holds at 0 until every robot's status says it has its final plan (or no path),
//! so that planning, however long it takes, costs no sim time and robots all start together.
//! While it holds, the world is published ten times a wall second, as a sign of life, and
//! wakes the robots only when it has news for them.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use serde::Serialize;

use crate::bus::{run_until_error, Bus, Flow, Ipc};
use crate::control::WheelSpeeds;
use crate::map::Scenario;
use crate::protocol::{
    validate_path, validate_status, validate_wheels, BodyPose, Phase, RunShape, Stamp, WorldHeader,
    BODY_LOST, BODY_WATCHDOG_STOPPED, WORLD_CLOCK_RUNNING, WORLD_RUN_OVER,
};
use crate::sim::{write_trace, SimSettings, TraceRecorder, World, DEFAULT_FRAME_INTERVAL_S};

use super::robot::robot_node_name;
use super::{enter_run, load_scenario, log_rejected, RuntimeError, Validation};

const HOLD_PUBLISH: Duration = Duration::from_millis(100);
/// After the run is over, the last sample is re-sent this long so that every process sees it.
const LINGER: Duration = Duration::from_millis(300);
/// The clock steps in lockstep with the robots: a tick follows only when every robot still
/// driving has answered the last world sample with a wheel command, so a robot process that
/// the OS runs late (a loaded machine, hundreds of processes on two cores) slows the run
/// instead of drifting behind its neighbours. The clock waits for a late robot as long as the
/// robot could be silent without being declared lost (the failure timeout, at least this
/// long): had it stopped only the late body and let the others drive on, robots of a
/// rotation (each entering the next one's cell in the same step, as their plan has them)
/// would drive into a member held still — a 256-robot run on two cores, where a process is
/// sometimes not run for more than the 250 ms this grace once was, ended with 27 collisions.
/// A robot that has not answered by then (hung or paused, and lost or about to be) no longer
/// holds the clock, and its wheels are stopped for the tick.
const LOCKSTEP_GRACE_MIN: Duration = Duration::from_millis(250);
/// A robot not heard from for this many of its heartbeat periods
/// ([`crate::protocol::heartbeat_period`]: one while the clock runs, another while it holds)
/// is suspect: the simulator looks for its process among iceoryx2's dead
/// nodes. Counted in periods of the current one, or while the clock holds every robot would
/// be suspect between its heartbeats and the nodes listed twenty times a second.
const SUSPECT_AFTER_HEARTBEATS: u32 = 2;
/// Listing the nodes costs a few milliseconds; not more often than this.
const NODE_CHECK_EVERY: Duration = Duration::from_millis(50);
/// A robot that never announces itself is declared lost this long after the simulator
/// started (or twice the failure timeout, if longer); should it start later, it rejoins.
const STARTUP_GRACE_MIN: Duration = Duration::from_secs(20);
/// A lost robot whose process is back gets this long to rejoin around the committed plan
/// before it is admitted into a new generation that everyone plans with it.
const REJOIN_PATIENCE: Duration = Duration::from_secs(4);
/// The default failure timeout: a robot silent for this long is lost even if its process
/// lives (it is paused or hung).
pub const DEFAULT_FAILURE_TIMEOUT: Duration = Duration::from_secs(2);
/// The default time the run waits for a lost robot to rejoin before it ends without it.
pub const DEFAULT_REJOIN_WAIT: Duration = Duration::from_secs(3);

/// Which world samples wake the robots. While the clock holds, a sample that says what the
/// last one that woke them said goes out without waking anyone: each wake-up of a hundred
/// robots at once is a hundred passes on two cores, and ten a second of them lay on the
/// planning chain (at 128 robots, hops of 5-24 ms behind them where the median was 0.24 ms).
/// A robot reads the world on every pass it makes (at least every 100 ms), so the sign of
/// life still reaches it; what a robot must act on (the clock, a driver, a lost body, a
/// generation, a rejoin, the run's end) wakes it.
#[derive(Debug, Default)]
struct WorldNews {
    /// The newest sample that woke the robots while the clock held.
    woken_with: Option<(WorldHeader, Vec<BodyPose>)>,
}

impl WorldNews {
    /// Whether this sample wakes the robots (and, if it does, remember it).
    fn wakes(
        &mut self,
        running: bool,
        over: bool,
        header: &WorldHeader,
        bodies: &[BodyPose],
    ) -> bool {
        if running {
            // Every sample wakes; so will the first one once the clock holds.
            self.woken_with = None;
            return true;
        }
        let news = over
            || self
                .woken_with
                .as_ref()
                .is_none_or(|(h, b)| h != header || b.as_slice() != bodies);
        if news {
            let (h, b) = self.woken_with.get_or_insert_with(Default::default);
            *h = *header;
            b.clear();
            b.extend_from_slice(bodies);
        }
        news
    }
}

/// What `fleet-sim` is told.
#[derive(Debug, Clone)]
pub struct SimOptions {
    pub run: String,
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
}

/// What happened to one robot, for the summary.
#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq, Default)]
pub struct RobotReport {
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
    /// Robots (1-based) whose final plan is a no-path record.
    pub unreachable: Vec<usize>,
    /// Robots (1-based) that ended the run lost.
    pub lost: Vec<usize>,
    /// Planning rounds after the first: repair rounds, and every replan after a loss.
    pub replans: u32,
    /// Fault generations: how often a robot was declared lost.
    pub generations: u32,
    pub robots: Vec<RobotReport>,
    /// Every robot reported a final phase (the run ended by itself).
    pub completed: bool,
}

/// The clock's schedule in wall time: a tick is due every `interval`, on a fixed grid of
/// deadlines, so a pass that runs a little early or late moves no later tick. (Measured
/// from the previous tick instead, with the WaitSet's periodic timer of the same interval
/// waking the simulator a hair less than an interval after it, every other tick was
/// skipped: the clock ran at about half the `--speed` asked for.)
#[derive(Debug, Clone, Copy)]
struct Pace {
    interval: Duration,
    next: Instant,
}

impl Pace {
    fn start(interval: Duration, now: Instant) -> Self {
        Self {
            interval,
            next: now + interval,
        }
    }

    /// Whether a tick is due at `now`. The timer's phase is not the schedule's, so a wake-up
    /// up to an eighth of an interval before the deadline counts as on time.
    fn due(&self, now: Instant) -> bool {
        now + self.interval / 8 >= self.next
    }

    /// A tick was taken at `now`. After the clock was held back (lockstep, waiting for a
    /// robot) by more than an interval, the schedule starts afresh instead of racing through
    /// the ticks it missed.
    fn ticked(&mut self, now: Instant) {
        self.next += self.interval;
        if self.next + self.interval < now {
            self.next = now + self.interval;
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
    let (_ns, config) = enter_run(&options.run)?;
    let shape = RunShape::new(scenario.robots.len(), &scenario.grid);
    let bus = Bus::<Ipc>::join(
        &config,
        "sim",
        shape,
        crate::protocol::expired_connections(false, shape),
    )?;
    let result = simulate(&bus, &scenario, options)?;
    if let Some(path) = &options.result {
        let text = serde_json::to_string_pretty(&result).unwrap_or_default();
        std::fs::write(path, text).map_err(|e| RuntimeError::Output {
            path: path.clone(),
            message: e.to_string(),
        })?;
    }
    Ok(result)
}

/// The simulator's view of one robot: who drives it, whether it is alive, where it is.
#[derive(Debug, Clone, Default)]
struct Tracked {
    /// The incarnation whose commands drive the body; 0 before anyone announced itself.
    owner: u32,
    lost: bool,
    lost_since: Option<Instant>,
    last_heard: Option<Instant>,
    /// Another process that announced itself for this robot, and when it was last heard.
    newcomer: Option<(u32, Instant)>,
    phase: Option<Phase>,
    stamp: Option<Stamp>,
    path_stamp: Option<Stamp>,
    no_path: bool,
    times_lost: u32,
    rejoins: u32,
    /// The generation's rejoin count at which its rejoin path was accepted (0: none).
    plan_seq: u32,
}

impl Tracked {
    /// Takes `incarnation` as the body's driver if nobody drives it yet.
    fn claim(&mut self, incarnation: u32) {
        if self.owner == 0 && !self.lost && incarnation != 0 {
            self.owner = incarnation;
            self.last_heard = Some(Instant::now());
        }
    }

    fn is_owner(&self, incarnation: u32) -> bool {
        !self.lost && self.owner != 0 && self.owner == incarnation
    }

    /// Done for this generation: a final phase reported in it.
    fn is_done(&self, generation: u32) -> bool {
        self.phase.is_some_and(Phase::is_final)
            && self.stamp.is_some_and(|s| s.generation == generation)
    }
}

/// The run's liveness bookkeeping: generations and who is lost.
struct Liveness {
    robots: Vec<Tracked>,
    generation: u32,
    generation_start_s: f64,
    /// Per generation, the highest epoch any path had.
    epochs: std::collections::BTreeMap<u32, u32>,
    /// Rejoin paths accepted in the current generation.
    rejoins: u32,
}

impl Liveness {
    /// A new generation begins now: every robot replans, and no rejoin is accepted yet.
    fn begin_generation(&mut self, world: &World) {
        self.generation += 1;
        self.rejoins = 0;
        for t in &mut self.robots {
            t.plan_seq = 0;
        }
        self.generation_start_s = world.time_s();
    }

    fn declare_lost(&mut self, r: usize, world: &mut World, why: &str) {
        let t = &mut self.robots[r];
        if t.lost {
            return;
        }
        t.lost = true;
        t.owner = 0;
        t.lost_since = Some(Instant::now());
        t.times_lost += 1;
        world.freeze(r);
        self.begin_generation(world);
        tracing::warn!(
            robot = r + 1,
            generation = self.generation,
            t = world.time_s(),
            "robot lost ({why}); its body is frozen and the others replan"
        );
    }

    /// A lost robot's process is back but found no way around the committed plan: it joins
    /// a new generation, which everyone plans again with it in its own priority.
    fn admit(&mut self, r: usize, incarnation: u32, world: &mut World) {
        let t = &mut self.robots[r];
        t.lost = false;
        t.lost_since = None;
        t.owner = incarnation;
        t.last_heard = Some(Instant::now());
        t.newcomer = None;
        t.rejoins += 1;
        world.release(r);
        self.begin_generation(world);
        tracing::warn!(
            robot = r + 1,
            generation = self.generation,
            t = world.time_s(),
            "robot back without a way around the plan; everyone replans with it"
        );
    }
}

fn simulate(
    bus: &Bus<Ipc>,
    scenario: &Scenario,
    options: &SimOptions,
) -> Result<SimResult, RuntimeError> {
    let n = scenario.robots.len();
    let sim_error = |e: crate::sim::SimError| RuntimeError::Usage(e.to_string());
    let mut world = World::new(scenario, SimSettings::default()).map_err(sim_error)?;
    let mut recorder = TraceRecorder::new(scenario, DEFAULT_FRAME_INTERVAL_S).map_err(sim_error)?;
    let validation = Validation::new(scenario, bus.shape().max_path_len);
    let world_out = bus.world_outlet()?;
    let wheels_in = bus.wheels_inlet()?;
    let status_in = bus.status_reader()?;
    let paths_in = bus.path_inlet()?;

    let tick_s = 1.0 / scenario.controller.control_hz;
    let interval = Duration::from_secs_f64(tick_s / options.speed);
    let mut live = Liveness {
        robots: vec![Tracked::default(); n],
        generation: 0,
        generation_start_s: 0.0,
        epochs: std::collections::BTreeMap::new(),
        rejoins: 0,
    };
    let mut running = false;
    let mut last_publish: Option<Instant> = None;
    let mut world_news = WorldNews::default();
    let mut over_since: Option<Instant> = None;
    let mut bodies = vec![BodyPose::default(); n];
    // Per robot: the sim time of the newest wheel command it sent.
    let mut answered_s = vec![f64::NEG_INFINITY; n];
    let mut last_step = Instant::now();
    let mut pace = Pace::start(interval, last_step);
    let mut last_node_check: Option<Instant> = None;
    let sim_started = Instant::now();
    let startup_grace = (2 * options.failure_timeout).max(STARTUP_GRACE_MIN);
    let lockstep_grace = options.failure_timeout.max(LOCKSTEP_GRACE_MIN);

    let outcome = run_until_error(
        &[paths_in.listener(), wheels_in.listener()],
        Some(interval),
        interval.min(HOLD_PUBLISH),
        |_wake| -> Result<Flow, RuntimeError> {
            // Silence is measured up to the moment this pass began to receive: with hundreds
            // of robots the simulator's first passes (connecting to every publisher) take
            // seconds, and a robot heard at the start of such a pass is not silent at its end.
            let heard_by = Instant::now();
            let silence = |t: &Tracked| t.last_heard.map(|h| heard_by.saturating_duration_since(h));
            world_out.update_connections()?;
            let mut publish_now = false;
            let generation = live.generation;
            paths_in.drain(|header, cells| {
                let newest = (header.robot as usize)
                    .checked_sub(1)
                    .and_then(|r| live.robots.get(r))
                    .and_then(|t| t.path_stamp);
                let p = match validate_path(header, cells, &validation.context(), newest) {
                    Ok(p) => p,
                    Err(e) => return log_rejected("path", &e),
                };
                let current_rejoins = live.rejoins;
                let t = &mut live.robots[p.robot];
                // A first claim needs no sample of its own: a body nobody drives yet accepts anyone,
                // and the next sample (at most HOLD_PUBLISH away) names the driver. A sample per
                // claim would wake every robot again and again while the run starts.
                t.claim(p.incarnation);
                if p.rejoin && (t.lost || t.is_owner(p.incarnation)) {
                    // One rejoin at a time, each planned around every one accepted before it.
                    if p.stamp.generation != live.generation || p.rejoin_base != current_rejoins {
                        tracing::info!(
                            robot = p.robot + 1,
                            "a rejoin path came too late (another was accepted first); it plans again"
                        );
                        return;
                    }
                    live.rejoins += 1;
                    live.robots[p.robot].plan_seq = live.rejoins;
                    publish_now = true;
                }
                let t = &mut live.robots[p.robot];
                if p.rejoin && t.lost {
                    t.lost = false;
                    t.lost_since = None;
                    t.owner = p.incarnation;
                    t.last_heard = Some(Instant::now());
                    t.rejoins += 1;
                    t.newcomer = None;
                    world.release(p.robot);
                    publish_now = true;
                    tracing::info!(
                        robot = p.robot + 1,
                        incarnation = p.incarnation,
                        "robot rejoined"
                    );
                } else if !t.is_owner(p.incarnation) {
                    tracing::warn!(
                        robot = p.robot + 1,
                        incarnation = p.incarnation,
                        "dropped a path from a process that does not drive that robot"
                    );
                    return;
                }
                t.path_stamp = Some(p.stamp);
                t.no_path = p.no_path;
                let e = live.epochs.entry(p.stamp.generation).or_default();
                *e = (*e).max(p.stamp.epoch);
                let cells: Vec<_> = if p.no_path {
                    Vec::new()
                } else {
                    p.cells.iter().map(|&c| scenario.grid.cell(c)).collect()
                };
                recorder.record_plan(p.robot + 1, p.stamp.epoch, p.t0_s, &cells);
            })?;
            let mut check_nodes = false;
            status_in.drain(|s| {
                let Some(t) = (s.robot as usize)
                    .checked_sub(1)
                    .and_then(|r| live.robots.get_mut(r))
                else {
                    return log_rejected(
                        "status",
                        &crate::protocol::Rejected::UnknownRobot {
                            robot: s.robot,
                            robots: n,
                        },
                    );
                };
                if let Err(e) = validate_status(&s, &scenario.grid, n, None) {
                    return log_rejected("status", &e);
                }
                t.claim(s.incarnation);
                if !t.is_owner(s.incarnation) {
                    // A restarted process announcing itself, or a second one for the robot.
                    if t.newcomer.is_none() {
                        tracing::info!(
                            robot = s.robot,
                            incarnation = s.incarnation,
                            "a new process announced itself for a robot"
                        );
                    }
                    t.newcomer = Some((s.incarnation, Instant::now()));
                    check_nodes |= !t.lost;
                    return;
                }
                match validate_status(&s, &scenario.grid, n, t.stamp) {
                    Ok(s) => {
                        if t.phase != Some(s.phase) {
                            tracing::info!(
                                robot = s.robot + 1,
                                phase = s.phase.name(),
                                t = world.time_s(),
                                "robot phase"
                            );
                        }
                        t.last_heard = Some(Instant::now());
                        t.phase = Some(s.phase);
                        t.stamp = Some(s.stamp);
                        recorder.set_waiting(s.robot, s.waiting);
                    }
                    Err(e) => log_rejected("status", &e),
                }
            })?;
            wheels_in.drain(|w| match validate_wheels(&w, n) {
                Ok(r) => {
                    if !live.robots[r].is_owner(w.incarnation) {
                        return;
                    }
                    live.robots[r].last_heard = Some(Instant::now());
                    answered_s[r] = answered_s[r].max(w.sim_time_s);
                    let speeds = WheelSpeeds::new(w.left_rad_s, w.right_rad_s);
                    if let Err(e) = world.set_wheels(r, speeds, w.sim_time_s) {
                        tracing::warn!(error = %e, "ignored a wheel command");
                    }
                }
                Err(e) => log_rejected("wheels", &e),
            })?;

            // Who is lost: a dead process (iceoryx2 keeps its node until it is cleaned up),
            // or one silent past the failure timeout.
            let suspect_after =
                SUSPECT_AFTER_HEARTBEATS * crate::protocol::heartbeat_period(running, n);
            let suspect = live
                .robots
                .iter()
                .any(|t| t.owner != 0 && !t.lost && silence(t).is_some_and(|d| d > suspect_after));
            // Once the run is over the robots leave; that is no loss.
            let over = over_since.is_some();
            if !over
                && (suspect || check_nodes)
                && last_node_check.is_none_or(|c: Instant| c.elapsed() >= NODE_CHECK_EVERY)
            {
                last_node_check = Some(Instant::now());
                let census = bus.node_census();
                let alive: std::collections::HashSet<&str> =
                    census.alive.iter().map(String::as_str).collect();
                for r in 0..n {
                    let t = &live.robots[r];
                    let suspect =
                        silence(t).is_some_and(|d| d > suspect_after) || t.newcomer.is_some();
                    if t.owner == 0 || t.lost || !suspect {
                        continue;
                    }
                    // Its node is dead, or gone: a process that starts removes the nodes of
                    // dead ones (the restarted robot may have done so already).
                    if !alive.contains(robot_node_name(r + 1, t.owner).as_str()) {
                        live.declare_lost(r, &mut world, "its process died");
                    } else if let Some((other, _)) = live.robots[r].newcomer.take() {
                        tracing::warn!(
                            robot = r + 1,
                            incarnation = other,
                            "a second process claims a robot whose driver lives; ignored"
                        );
                    }
                }
            }
            // Until every robot has its first plan, silence alone is not a loss before the
            // start-up grace: hundreds of processes still connecting to each other on a few
            // cores go quiet for seconds. A process that dies then is still found at once
            // (its node), only a hung one takes longer.
            let silence_limit = if running {
                options.failure_timeout
            } else {
                options.failure_timeout.max(startup_grace)
            };
            for r in 0..n {
                let t = &live.robots[r];
                let silent = silence(t).unwrap_or(Duration::ZERO);
                if !over && t.owner != 0 && !t.lost && silent > silence_limit {
                    let why = format!("silent for {:.1} s", silent.as_secs_f64());
                    live.declare_lost(r, &mut world, &why);
                }
            }
            // A robot whose process never announced itself (it died at start-up, or was
            // never started) must not hold up the others for ever either.
            if !over && sim_started.elapsed() > startup_grace {
                for r in 0..n {
                    let t = &live.robots[r];
                    if t.owner == 0 && !t.lost && t.last_heard.is_none() {
                        live.declare_lost(r, &mut world, "it never announced itself");
                    }
                }
            }
            // A lost robot whose process is back but has not found a way around the
            // committed plan for a while (parked robots may wall it in for good): admit it
            // into a new generation instead.
            if !over {
                for r in 0..n {
                    let t = &live.robots[r];
                    let back = t
                        .newcomer
                        .filter(|(_, h)| h.elapsed() < options.failure_timeout);
                    let waited = t.lost_since.is_some_and(|l| l.elapsed() > REJOIN_PATIENCE);
                    if let (true, true, Some((incarnation, _))) = (t.lost, waited, back) {
                        live.admit(r, incarnation, &mut world);
                    }
                }
            }
            publish_now |= live.generation != generation;

            let mut just_started = false;
            let generation = live.generation;
            let planned = |t: &Tracked| {
                t.lost
                    || (t.phase.is_some_and(Phase::has_final_plan)
                        && t.stamp.is_some_and(|s| s.generation == generation))
            };
            if !running && live.robots.iter().all(planned) {
                running = true;
                just_started = true;
                // The robots answer the first running sample; the grace counts from it.
                last_step = Instant::now();
                pace = Pace::start(interval, last_step);
                tracing::info!(robots = n, "every robot has its plan; the clock starts");
            }
            let finished = |t: &Tracked| {
                if t.lost {
                    let waited = t
                        .lost_since
                        .is_some_and(|l| l.elapsed() >= options.rejoin_wait);
                    let coming = t
                        .newcomer
                        .is_some_and(|(_, h)| h.elapsed() < options.failure_timeout);
                    waited && !coming
                } else {
                    t.is_done(generation)
                }
            };
            if live.robots.iter().all(finished) && over_since.is_none() {
                over_since = Some(Instant::now());
            }
            let driving = |i: usize| {
                let t = &live.robots[i];
                t.owner != 0 && !t.lost && t.phase.is_some_and(|p| !p.is_final())
            };
            let all_answered =
                (0..n).all(|i| !driving(i) || answered_s[i] >= world.time_s() - 1e-9);
            let since_step = last_step.elapsed();
            let step_now = running
                && over_since.is_none()
                && pace.due(Instant::now())
                && (all_answered || since_step >= lockstep_grace);
            if step_now {
                // A driving robot that has not answered the last sample within the grace
                // (paused or hung) must not drive on its old command: stop its wheels for
                // this tick. Its next command drives it again.
                for i in (0..n).filter(|&i| driving(i)) {
                    if answered_s[i] < world.time_s() - 1e-9 {
                        tracing::warn!(
                            robot = i + 1,
                            waited_s = since_step.as_secs_f64(),
                            "no wheel command within the lockstep grace; the clock goes on \
                             with this robot's wheels stopped"
                        );
                        world.stop(i);
                    }
                }
                last_step = Instant::now();
                pace.ticked(last_step);
                let now_s = world.time_s();
                let events = world.step(tick_s);
                for e in &events {
                    if e.is_collision() {
                        tracing::warn!(event = ?e.kind, t = now_s, "collision");
                    }
                }
                recorder.record_sim_events(&events);
                recorder.offer_frame(&world);
            }
            let hold_due = last_publish.is_none_or(|t| t.elapsed() >= HOLD_PUBLISH);
            if step_now || just_started || hold_due || publish_now || over_since.is_some() {
                for (i, (b, p)) in bodies.iter_mut().zip(world.poses()).enumerate() {
                    let t = &live.robots[i];
                    *b = BodyPose {
                        x_m: p.x_m(),
                        y_m: p.y_m(),
                        heading_rad: p.heading_rad(),
                        flags: if world.is_stopped_by_watchdog(i) {
                            BODY_WATCHDOG_STOPPED
                        } else {
                            0
                        } | if t.lost { BODY_LOST } else { 0 },
                        owner: t.owner,
                        plan_seq: t.plan_seq,
                        _reserved: 0,
                    };
                }
                let clearance = world.min_clearance_m();
                let header = WorldHeader {
                    sim_time_s: world.time_s(),
                    tick: world.tick(),
                    min_clearance_m: if clearance.is_finite() {
                        clearance
                    } else {
                        -1.0
                    },
                    generation_start_s: live.generation_start_s,
                    robots: n as u32,
                    flags: (u32::from(running) * WORLD_CLOCK_RUNNING)
                        | (u32::from(over_since.is_some()) * WORLD_RUN_OVER),
                    collisions: world.collisions() as u32,
                    generation: live.generation,
                    rejoins: live.rejoins,
                    _reserved: 0,
                };
                if world_news.wakes(running, over_since.is_some(), &header, &bodies) {
                    world_out.send_slice(header, &bodies)?;
                } else {
                    world_out.send_slice_quietly(header, &bodies)?;
                }
                last_publish = Some(Instant::now());
            }
            if over_since.is_some_and(|t| t.elapsed() >= LINGER) {
                return Ok(Flow::Stop);
            }
            if world.time_s() > options.max_sim_time_s {
                return Err(RuntimeError::SimTimeLimit {
                    seconds: options.max_sim_time_s,
                });
            }
            Ok(Flow::Continue)
        },
    );
    let completed = over_since.is_some();
    let phase_name = |t: &Tracked| {
        if t.lost {
            Phase::Lost.name()
        } else {
            t.phase.map_or("unknown", Phase::name)
        }
    };
    let result = SimResult {
        collisions: world.collisions(),
        min_clearance_m: Some(world.min_clearance_m()).filter(|c| c.is_finite()),
        sim_time_s: world.time_s(),
        phases: live
            .robots
            .iter()
            .map(|t| phase_name(t).to_string())
            .collect(),
        unreachable: (0..n)
            .filter(|&r| {
                let t = &live.robots[r];
                !t.lost && t.no_path && t.phase == Some(Phase::NoPath)
            })
            .map(|r| r + 1)
            .collect(),
        lost: (0..n)
            .filter(|&r| live.robots[r].lost)
            .map(|r| r + 1)
            .collect(),
        replans: live.epochs.values().sum::<u32>() + live.generation,
        generations: live.generation,
        robots: live
            .robots
            .iter()
            .enumerate()
            .map(|(r, t)| RobotReport {
                id: r + 1,
                phase: phase_name(t).to_string(),
                times_lost: t.times_lost,
                rejoins: t.rejoins,
            })
            .collect(),
        completed,
    };
    if let Some(path) = &options.trace {
        let trace = recorder.finish(&world);
        write_trace(path, &trace).map_err(|e| RuntimeError::Output {
            path: path.clone(),
            // The path once, in front.
            message: match e {
                crate::sim::SimError::TraceWrite { source, .. } => {
                    format!("cannot write the trace: {source}")
                }
                other => other.to_string(),
            },
        })?;
    }
    // The trace is written first, so a failed run still leaves its record.
    outcome.map(|_| result)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_clock_ticks_once_per_timer_wake_up_that_comes_a_hair_early() {
        // The WaitSet's timer fires every interval, a little before each deadline (its
        // phase is not the schedule's); every wake-up must take a tick.
        let interval = Duration::from_millis(50);
        let t0 = Instant::now();
        let mut pace = Pace::start(interval, t0);
        let mut ticks = 0;
        for k in 1..=200u32 {
            let wake = t0 + interval * k - Duration::from_micros(200);
            if pace.due(wake) {
                pace.ticked(wake + Duration::from_micros(300));
                ticks += 1;
            }
        }
        assert_eq!(ticks, 200);
        // The deadlines stay on their grid: no drift from the passes' own timing.
        assert!(!pace.due(t0 + interval * 200));
        assert!(pace.due(t0 + interval * 201));
    }

    #[test]
    fn the_clock_held_back_for_long_resumes_its_pace_without_racing() {
        let interval = Duration::from_millis(50);
        let t0 = Instant::now();
        let mut pace = Pace::start(interval, t0);
        assert!(!pace.due(t0 + Duration::from_millis(30)));
        // Held for ten intervals (lockstep waiting for a robot): one tick now, then the
        // next an interval later, not the nine it missed at once.
        let late = t0 + interval * 11;
        assert!(pace.due(late));
        pace.ticked(late);
        assert!(!pace.due(late + Duration::from_millis(10)));
        assert!(pace.due(late + interval));
        // Late by less than an interval: the next deadline keeps its place on the grid.
        let mut pace = Pace::start(interval, t0);
        let a_bit_late = t0 + interval + Duration::from_millis(20);
        pace.ticked(a_bit_late);
        assert!(pace.due(t0 + interval * 2));
    }

    #[test]
    fn while_the_clock_holds_only_a_sample_with_news_wakes_the_robots() {
        let mut news = WorldNews::default();
        let header = WorldHeader::default();
        let mut bodies = vec![BodyPose::default(); 3];
        assert!(
            news.wakes(false, false, &header, &bodies),
            "the first sample"
        );
        assert!(
            !news.wakes(false, false, &header, &bodies),
            "the same again"
        );
        bodies[1].owner = 7;
        assert!(news.wakes(false, false, &header, &bodies), "a driver named");
        assert!(!news.wakes(false, false, &header, &bodies));
        bodies[2].flags |= BODY_LOST;
        assert!(news.wakes(false, false, &header, &bodies), "a lost body");
        let next_generation = WorldHeader {
            generation: 1,
            ..header
        };
        assert!(news.wakes(false, false, &next_generation, &bodies));
        assert!(!news.wakes(false, false, &next_generation, &bodies));
        assert!(
            news.wakes(false, true, &next_generation, &bodies),
            "the run is over"
        );
        // While the clock runs every sample wakes, and so does the first once it holds.
        assert!(news.wakes(true, false, &next_generation, &bodies));
        assert!(news.wakes(true, false, &next_generation, &bodies));
        assert!(news.wakes(false, false, &next_generation, &bodies));
        assert!(!news.wakes(false, false, &next_generation, &bodies));
    }
}
