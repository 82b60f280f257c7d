//! The `fleet-robot` process: one robot's agent on the bus.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use crate::bus::{run_until_error, Bell, Bus, Flow, Ipc, LoopEnd, Outlet};
use crate::control::Pose;
use crate::map::Scenario;
use crate::plan::PlanSettings;
use crate::protocol::{
    every_body_driven, own_incarnation, validate_path, validate_status, validate_world, PathHeader,
    Phase, RunShape, StatusMessage, WheelCommand, WireCell, BODY_LOST, PATH_NO_PATH, PATH_REJOIN,
    WORLD_CLOCK_RUNNING, WORLD_RUN_OVER,
};
use crate::robot::{Agent, BodyState, Role, WorldInfo};

use super::{enter_run, load_scenario, log_rejected, RuntimeError, Validation, WorldView};

/// Without a world sample for this long (wall time) after the first, the simulator is gone
/// (it publishes at least ten times a second, also while the clock holds).
const SIM_SILENCE: Duration = Duration::from_secs(1);
/// A silent simulator whose node still lives (a loaded machine) is given this long.
const SIM_SILENCE_ALIVE: Duration = Duration::from_secs(15);
/// How long a robot waits before listing the nodes again once it found a silent simulator's
/// node alive.
const SIM_RECHECK: Duration = Duration::from_secs(3);
/// A robot that has heard no simulator this long after it started says once that it waits
/// (started by hand before `fleet-sim`, say, or in the wrong run).
const NO_SIM_YET_NOTICE: Duration = Duration::from_secs(10);
/// A process that finds another one driving its robot's body gives up after this long (the
/// simulator may still be finding out that the other one died).
const OWNER_CONFLICT_PATIENCE: Duration = Duration::from_secs(3);
/// How often a robot that follows its plan unhindered ([`Agent::is_unhindered`]) takes in
/// others' statuses and paths when no doorbell or path wake-up asks for it. On every world
/// sample instead, 256 robots spent more than half of both cores in iceoryx2's `receive`,
/// which looks through every publisher's connection for each sample and for the empty queue.
const UNHINDERED_NEWS_EVERY: Duration = Duration::from_millis(100);
/// How often a robot that has published its path and waits for the rest of the epoch
/// ([`Agent::waits_for_epoch`]) takes in paths when no path wake-up or doorbell asks for it:
/// the epoch's last path wakes everyone. On every pass instead (world samples woke every
/// robot at once ten times a second, and its 100 ms timeouts), the robots that had
/// published took in the paths published since, all together, while the chain went on: at
/// 128 robots, 15,800 paths were taken in before the last one was out, where the chain
/// needs the 8,128 of the robots above each robot.
const EPOCH_WAIT_NEWS_EVERY: Duration = Duration::from_secs(1);
/// How often the publishers connect late subscribers (and deliver them the history).
const CONNECT_EVERY: Duration = Duration::from_millis(20);
/// The longest sleep between two looks at the clock.
const IDLE: Duration = Duration::from_millis(100);

/// Fault injection for tests and drills: `FLEET_FAULT_DELAY_PLANNING=ID:SECS` makes robot ID
/// hold off planning for SECS wall seconds after it starts (it is alive and heard, just slow),
/// so that a test can kill it while the robots below it wait for its path.
pub const FAULT_DELAY_PLANNING_ENV: &str = "FLEET_FAULT_DELAY_PLANNING";

/// The planning delay [`FAULT_DELAY_PLANNING_ENV`] asks of robot `id`, if any.
fn fault_planning_delay(id: usize) -> Option<Duration> {
    let value = std::env::var(FAULT_DELAY_PLANNING_ENV).ok()?;
    let (who, secs) = value.split_once(':')?;
    let secs: f64 = secs.parse().ok()?;
    (who.parse::<usize>().ok()? == id && secs.is_finite() && secs >= 0.0)
        .then(|| Duration::from_secs_f64(secs))
}

/// What `fleet-robot` is told.
#[derive(Debug, Clone)]
pub struct RobotOptions {
    pub run: String,
    /// `None` runs the embedded maze1.
    pub config: Option<PathBuf>,
    /// 1-based.
    pub id: usize,
    pub settings: PlanSettings,
    /// Plan only once the simulator has heard every robot (a world sample names a driver for
    /// every body): benchmarks use it to start every robot's planning at one moment, after
    /// all have connected to each other and to the simulator.
    pub wait_for_sim: bool,
}

/// Runs one robot until the run is over. Returns the exit code: 0 when it arrived (or has no
/// path and said so: the run reports it), 1 when it failed.
pub fn run(options: &RobotOptions) -> Result<u8, RuntimeError> {
    let scenario = load_scenario(options.config.as_deref())?;
    let incarnation = own_incarnation();
    let mut agent = Agent::new(&scenario, options.id, options.settings, incarnation)
        .map_err(|e| RuntimeError::Usage(e.to_string()))?;
    agent.prepare();
    let (_ns, config) = enter_run(&options.run)?;
    let shape = RunShape::new(scenario.robots.len(), &scenario.grid);
    let bus = Bus::<Ipc>::join(
        &config,
        &robot_node_name(options.id, incarnation),
        shape,
        crate::protocol::expired_connections(true, shape),
    )?;
    let phase = drive(&bus, &scenario, &mut agent, options)?;
    Ok(match phase {
        Phase::Arrived | Phase::NoPath => 0,
        _ => 1,
    })
}

/// A robot's statuses between passes: the heartbeat counter, when one last went out, and
/// whether the last one found the publisher's pool empty (every sample still in readers'
/// hands, `bus::STATUS_POOL_SAMPLES`). A refused status is due again on the next pass; a
/// run of refusals is logged at debug level, and with a warning once it has gone on for
/// [`Statuses::WARN_AFTER`] (the others would soon suspect this robot of silence).
#[derive(Default)]
struct Statuses {
    heartbeat: u64,
    last_sent: Option<Instant>,
    refused_since: Option<Instant>,
    warned: bool,
}

impl Statuses {
    const WARN_AFTER: Duration = Duration::from_secs(1);

    /// A status is due: the last one was refused, or went out `every` ago or more.
    fn due(&self, every: Duration) -> bool {
        self.refused_since.is_some() || self.last_sent.is_none_or(|t| t.elapsed() >= every)
    }

    /// Sends `status(heartbeat)` with the next heartbeat, without a wake-up.
    fn send(
        &mut self,
        outlet: &Outlet<Ipc, StatusMessage, ()>,
        robot: usize,
        status: impl FnOnce(u64) -> StatusMessage,
    ) -> Result<(), RuntimeError> {
        self.heartbeat += 1;
        let sent = outlet.offer_quietly(status(self.heartbeat))?;
        self.note(robot, sent, Instant::now());
        Ok(())
    }

    /// Notes a status sent, or refused, at `now`; true when this call warned.
    fn note(&mut self, robot: usize, sent: bool, now: Instant) -> bool {
        if sent {
            *self = Self {
                heartbeat: self.heartbeat,
                last_sent: Some(now),
                ..Self::default()
            };
            return false;
        }
        tracing::debug!(robot, "status pool empty; the status goes on the next pass");
        let since = *self.refused_since.get_or_insert(now);
        let refusing = now.saturating_duration_since(since);
        if self.warned || refusing < Self::WARN_AFTER {
            return false;
        }
        self.warned = true;
        tracing::warn!(
            robot,
            seconds = refusing.as_secs_f64(),
            "every status sample is still held by readers; statuses are not going out"
        );
        true
    }
}

/// Now, in microseconds since the Unix epoch: a clock every process of the machine shares.
fn unix_micros() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

/// The iceoryx2 node name of robot `id` run by process `incarnation`: the simulator tells a
/// dead process of a robot from its live successor by it.
pub fn robot_node_name(id: usize, incarnation: u32) -> String {
    format!("robot-{id}-{incarnation}")
}

/// The robot id and incarnation of a robot node name.
pub fn parse_robot_node_name(name: &str) -> Option<(usize, u32)> {
    let rest = name.strip_prefix("robot-")?;
    let (id, incarnation) = rest.split_once('-')?;
    Some((id.parse().ok()?, incarnation.parse().ok()?))
}

/// Whether a message that claims to be from robot `r` comes from the process that drives its
/// body, as the newest world sample says (anything goes before the first sample, and for a
/// body nobody drives yet).
fn from_owner(world: &WorldView, r: usize, incarnation: u32) -> bool {
    match world.bodies.get(r) {
        None => true,
        Some(b) if b.flags & BODY_LOST != 0 => false,
        Some(b) => b.owner == 0 || b.owner == incarnation,
    }
}

/// The doorbell of robot `robot` (0-based) from `bells`, opened first if need be; `None`
/// until that robot's process has created it (try again later).
fn open_bell<'b>(
    bus: &Bus<Ipc>,
    bells: &'b mut std::collections::HashMap<usize, Bell<Ipc>>,
    robot: usize,
) -> Result<Option<&'b Bell<Ipc>>, RuntimeError> {
    if let std::collections::hash_map::Entry::Vacant(e) = bells.entry(robot) {
        if let Some(bell) = bus.doorbell(robot + 1)? {
            e.insert(bell);
        }
    }
    Ok(bells.get(&robot))
}

fn drive(
    bus: &Bus<Ipc>,
    scenario: &Scenario,
    agent: &mut Agent,
    options: &RobotOptions,
) -> Result<Phase, RuntimeError> {
    let n = scenario.robots.len();
    let me = options.id;
    let incarnation = own_incarnation();
    let validation = Validation::new(scenario, bus.shape().max_path_len);
    let paths_in = bus.path_inlet()?;
    let world_in = bus.world_inlet()?;
    let status_in = bus.status_reader()?;
    let paths_out = bus.path_outlet()?;
    let status_out = bus.status_outlet()?;
    let wheels_out = bus.wheels_outlet()?;
    let doorbell = bus.doorbell_listener(me)?;
    // Doorbells of the robots after this one, by robot: each opened while this robot waits
    // for its turn, since opening one (an event service and a port, files on disk) takes
    // milliseconds that would otherwise lie on the planning chain's critical path.
    let mut bells = std::collections::HashMap::new();

    let control_period_s = 1.0 / scenario.controller.control_hz;
    let mut world = WorldView::default();
    let mut fresh_world = false;
    let mut last_world_wall: Option<Instant> = None;
    let mut last_control_s: Option<f64> = None;
    let mut statuses = Statuses::default();
    let mut last_connect: Option<Instant> = None;
    let mut last_news: Option<Instant> = None;
    let mut conflict_since: Option<Instant> = None;
    // The simulator's world publisher: the first one heard; any other is an impostor.
    let mut world_source: Option<u128> = None;
    let mut last_sim_check: Option<Instant> = None;
    let mut sim_alive = true;
    let mut told_no_sim = false;
    let started = Instant::now();
    let planning_delay = fault_planning_delay(me);
    if let Some(d) = planning_delay {
        tracing::warn!(
            robot = me,
            seconds = d.as_secs_f64(),
            "fault injection: planning held off"
        );
    }
    let mut body_states: Vec<BodyState> = Vec::with_capacity(n);
    // Whether planning may begin: at once, or with `wait_for_sim` once the simulator has
    // heard every robot.
    let mut gate_open = !options.wait_for_sim;
    let grid = &scenario.grid;

    let end = run_until_error(
        &[paths_in.listener(), world_in.listener(), &doorbell],
        None,
        IDLE,
        |wake| -> Result<Flow, RuntimeError> {
            let pass_started = Instant::now();
            let mut paths_taken = 0u32;
            let mut take_in_us = 0u64;
            // Below the head of the round, the gate's opening changes nothing by itself: the
            // robot still waits for the paths above it (and its doorbell).
            let awaited_paths = agent.awaits_paths() && (gate_open || !agent.heads_the_round());
            // Late joiners get the history on the next call; once every 20 ms is soon
            // enough and keeps the planning chain's hops short.
            if last_connect.is_none_or(|t: Instant| t.elapsed() >= CONNECT_EVERY) {
                paths_out.update_connections()?;
                status_out.update_connections()?;
                if world.bodies.is_empty() {
                    // Paths and statuses stay queued until the first world sample (below),
                    // but the connections to their publishers are made now: left to the
                    // first drain, every robot would open them all at the moment the run
                    // starts, on the cores the first robot needs to plan.
                    paths_in.update_connections()?;
                    status_in.update_connections()?;
                }
                last_connect = Some(Instant::now());
            }
            world_in.drain_with_origin(|origin, header, bodies| {
                match validate_world(header, bodies, n) {
                    Ok(()) if *world_source.get_or_insert(origin) != origin => {
                        tracing::warn!("dropped a world sample from a second world publisher");
                    }
                    Ok(()) => {
                        world.header = *header;
                        world.bodies.clear();
                        world.bodies.extend_from_slice(bodies);
                        fresh_world = true;
                        last_world_wall = Some(Instant::now());
                    }
                    Err(e) => log_rejected("world", &e),
                }
            })?;
            if fresh_world {
                body_states.clear();
                body_states.extend(world.bodies.iter().map(|b| BodyState {
                    pose: Pose::new(b.x_m, b.y_m, b.heading_rad),
                    lost: b.flags & BODY_LOST != 0,
                    owner: b.owner,
                    plan_seq: b.plan_seq,
                }));
                agent.on_world(&WorldInfo {
                    now_s: world.header.sim_time_s,
                    generation: world.header.generation,
                    generation_start_s: world.header.generation_start_s,
                    rejoins: world.header.rejoins,
                    bodies: &body_states,
                });
            }
            // A robot that waits for its turn and was woken by a world sample alone (a sample
            // with news wakes every robot at once) takes in nothing else: with a
            // hundred robots, all of them draining paths and statuses at that moment would
            // stall the robot whose turn it is. Its doorbell wakes it when there is
            // something to take in; a timeout pass picks up anything else.
            let woken_by_world_alone = wake.notified && !wake.fired(0) && !wake.fired(2);
            // (While the clock runs, every sample wants a wheel command back: never light.)
            let clock_running = world.header.flags & WORLD_CLOCK_RUNNING != 0;
            let light =
                woken_by_world_alone && awaited_paths && agent.awaits_paths() && !clock_running;
            // Paths and statuses wait in their queues until the first world sample says who
            // drives which body and what generation the run is in.
            let world_known = !world.bodies.is_empty();
            let generation = world.header.generation;
            // Once the run is over nothing more is read: the other robots are leaving, and a
            // drain would find their departures with their last samples unread (which the
            // few expired-connection slots of a robot process cannot hold for everyone).
            let run_over = world.header.flags & WORLD_RUN_OVER != 0;
            // Woken by a doorbell or a path wake-up (a rejoin, the end of an epoch), a robot
            // always looks. One that follows its plan unhindered, or has published its path
            // and waits for the rest of the epoch while the clock holds, looks on other
            // passes only now and then.
            let looks_every = if agent.waits_for_epoch() && !clock_running {
                Some(EPOCH_WAIT_NEWS_EVERY)
            } else if agent.is_unhindered() {
                Some(UNHINDERED_NEWS_EVERY)
            } else {
                None
            };
            let news_due = wake.fired(0)
                || wake.fired(2)
                || looks_every.is_none_or(|every| last_news.is_none_or(|t| t.elapsed() >= every));
            let take_news = world_known && !light && !run_over && news_due;
            if take_news {
                last_news = Some(Instant::now());
                paths_in.drain(|header, cells| {
                    paths_taken += 1;
                    let r = (header.robot as usize).wrapping_sub(1);
                    let newest = (r < n).then(|| agent.newest_stamp_of(r)).flatten();
                    match validate_path(header, cells, &validation.context(), newest) {
                        Ok(p) => {
                            let lost_rejoining = p.rejoin
                                && world
                                    .bodies
                                    .get(r)
                                    .is_some_and(|b| b.flags & BODY_LOST != 0);
                            let future = p.stamp.generation > generation;
                            if !future && (lost_rejoining || from_owner(&world, r, p.incarnation)) {
                                agent.on_path(p);
                            } else {
                                tracing::warn!(
                                    robot = r + 1,
                                    incarnation = p.incarnation,
                                    "dropped a path from a process that does not drive that robot"
                                );
                            }
                        }
                        Err(e) => log_rejected("path", &e),
                    }
                })?;
                take_in_us = last_news.map_or(0, |t| t.elapsed().as_micros() as u64);
            }
            // Statuses matter for driving and for a new generation's start cells; a robot
            // that waits only for paths (its turn, or the rest of the epoch) leaves them
            // queued (the queues keep the newest).
            if take_news && agent.needs_statuses() {
                status_in.drain(|s| {
                    // First the message itself, then who sent it, then whether it is news.
                    let status = match validate_status(&s, grid, n, None) {
                        Ok(status) => status,
                        Err(e) => return log_rejected("status", &e),
                    };
                    let r = status.robot;
                    if !from_owner(&world, r, status.incarnation) || s.generation > generation {
                        // A restarted process announcing itself, a stale one, or one claiming a
                        // generation the simulator has not begun: not the driver.
                        return;
                    }
                    match agent
                        .newest_status_stamp_of(r)
                        .filter(|&c| status.stamp < c)
                    {
                        Some(current) => log_rejected(
                            "status",
                            &crate::protocol::Rejected::EpochFromThePast {
                                robot: r,
                                stamp: status.stamp,
                                current,
                            },
                        ),
                        None => agent.on_status(status),
                    }
                })?;
            }
            match agent.role() {
                Role::Replaced { by } => {
                    return Err(RuntimeError::Replaced {
                        robot: me,
                        by,
                        incarnation,
                    })
                }
                _ => match agent.owner_conflict() {
                    Some(by) => {
                        let since = *conflict_since.get_or_insert_with(Instant::now);
                        if since.elapsed() > OWNER_CONFLICT_PATIENCE {
                            return Err(RuntimeError::Replaced {
                                robot: me,
                                by,
                                incarnation,
                            });
                        }
                    }
                    None => conflict_since = None,
                },
            }
            let now_s = world.header.sim_time_s;
            let running = world.header.flags & WORLD_CLOCK_RUNNING != 0;
            let heartbeat_every = crate::protocol::heartbeat_period(running, n);
            let due = last_control_s.is_none_or(|t| now_s - t >= 0.5 * control_period_s);
            let pose = (fresh_world && running && due).then(|| {
                let b = world.bodies[me - 1];
                Pose::new(b.x_m, b.y_m, b.heading_rad)
            });
            if pose.is_some() {
                last_control_s = Some(now_s);
                fresh_world = false;
            }
            for next in agent.woken_on_publish() {
                open_bell(bus, &mut bells, next)?;
            }
            let held_off = planning_delay.is_some_and(|d| started.elapsed() < d);
            if !gate_open {
                gate_open = world_known && every_body_driven(&world.bodies);
            }
            if held_off || !gate_open {
                if statuses.due(heartbeat_every) {
                    statuses.send(&status_out, me, |hb| agent.status(hb, now_s).to_wire(grid))?;
                }
                return Ok(Flow::Continue);
            }
            let stepped = Instant::now();
            let actions = if light {
                crate::robot::Actions::default()
            } else {
                agent.step(now_s, pose)
            };
            let step_us = stepped.elapsed().as_micros() as u64;
            let logs_chain = tracing::enabled!(target: "fleet::chain", tracing::Level::DEBUG);
            if logs_chain && (paths_taken > 0 || actions.publish.is_some()) {
                // The planning chain's passes, one line each (`RUST_LOG=fleet::chain=debug`;
                // scripts/planning-chain.py reads them): when the pass began, on a clock all
                // processes share, and where its time went.
                let began_unix_us =
                    unix_micros().saturating_sub(pass_started.elapsed().as_micros() as u64);
                tracing::debug!(
                    target: "fleet::chain",
                    robot = me,
                    began_unix_us,
                    to_step_us = (stepped - pass_started).as_micros() as u64,
                    paths_taken,
                    take_in_us,
                    step_us,
                    published = actions.publish.is_some(),
                    doorbell = wake.fired(2),
                    "pass"
                );
            }
            if let Some(p) = &actions.publish {
                let cells: Vec<WireCell> = p
                    .cells
                    .iter()
                    .map(|&c| WireCell::from_cell(grid.cell(c)))
                    .collect();
                let header = PathHeader {
                    robot: me as u32,
                    priority: scenario.robots[me - 1].priority,
                    epoch: p.stamp.epoch,
                    len: cells.len() as u32,
                    t0_s: p.t0_s,
                    flags: if p.no_path { PATH_NO_PATH } else { 0 }
                        | if p.rejoin { PATH_REJOIN } else { 0 },
                    generation: p.stamp.generation,
                    incarnation,
                    rejoin_base: p.rejoin_base,
                };
                paths_out.send_slice_quietly(header, &cells)?;
                // A rejoin concerns everyone, and so does a path no planner comes after.
                let targets = match agent.role() {
                    Role::Member => agent.woken_on_publish(),
                    _ => Vec::new(),
                };
                let mut rung = false;
                for (i, &r) in targets.iter().enumerate() {
                    match open_bell(bus, &mut bells, r)? {
                        Some(bell) => bell.ring()?,
                        None => continue,
                    }
                    rung |= i == 0;
                }
                if !rung {
                    // Nobody plans after it, or the next planner's process has no doorbell
                    // yet (it takes the path in when it starts): wake everyone.
                    paths_out.wake_all()?;
                }
                tracing::info!(
                    robot = me,
                    generation = p.stamp.generation,
                    epoch = p.stamp.epoch,
                    cells = cells.len(),
                    no_path = p.no_path,
                    planning_us = step_us,
                    reserved_at_turn = agent.last_planning().reserved_at_turn,
                    reserve_us = agent.last_planning().reserve_us,
                    search_us = agent.last_planning().search_us,
                    "published a path"
                );
            }
            if let Some(w) = actions.wheels {
                wheels_out.send(WheelCommand {
                    robot: me as u32,
                    incarnation,
                    left_rad_s: w.left_rad_s,
                    right_rad_s: w.right_rad_s,
                    sim_time_s: now_s,
                })?;
            }
            if actions.status_changed || statuses.due(heartbeat_every) {
                // Without a wake-up: nobody sleeps on statuses. The simulator reads them on
                // every tick (and every 100 ms while the clock holds), the supervisor on its
                // passes (world samples, and every 100 ms), robots on their own passes; a
                // wake-up of both per status cost the planning chain as much as a search, and
                // while the fleet drives a pass of each per status (thousands a second with
                // 256 robots).
                statuses.send(&status_out, me, |hb| agent.status(hb, now_s).to_wire(grid))?;
            }
            if run_over {
                return Ok(Flow::Stop);
            }
            if last_world_wall.is_none()
                && !options.wait_for_sim
                && !told_no_sim
                && started.elapsed() > NO_SIM_YET_NOTICE
            {
                told_no_sim = true;
                tracing::warn!(
                    robot = me,
                    run = %options.run,
                    seconds = started.elapsed().as_secs(),
                    "no world sample from a simulator yet; waiting for fleet-sim of this run"
                );
            }
            if let Some(t) = last_world_wall.filter(|t| t.elapsed() > SIM_SILENCE) {
                // Gone for sure when its node is; a live but silent one gets longer.
                // Listing the nodes costs tens of ms with hundreds of them; once the simulator
                // was found alive, look again only now and then, or a slow simulator (long
                // passes with hundreds of robots) makes every robot list nodes four times a
                // second, which saturates the machine and slows the simulator further.
                let check_due = last_sim_check.is_none_or(|c: Instant| c.elapsed() > SIM_RECHECK);
                if check_due {
                    last_sim_check = Some(Instant::now());
                    sim_alive = bus.node_census().alive.iter().any(|name| name == "sim");
                }
                if !sim_alive || t.elapsed() > SIM_SILENCE_ALIVE {
                    return Err(RuntimeError::SimulatorGone {
                        seconds: t.elapsed().as_secs_f64(),
                    });
                }
            }
            Ok(Flow::Continue)
        },
    )?;
    if end == LoopEnd::Signal {
        tracing::info!(robot = me, "stopped by a signal");
    }
    Ok(agent.phase())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refused_statuses_stay_due_and_warn_once_after_a_second_in_a_row() {
        let t0 = Instant::now();
        let at = |ms: u64| t0 + Duration::from_millis(ms);
        let hour = Duration::from_secs(3600);
        let mut s = Statuses::default();
        assert!(s.due(hour), "the first status is due at once");
        assert!(!s.note(1, true, at(0)));
        assert!(!s.due(hour), "sent: due only after its period");
        assert!(!s.note(1, false, at(10)));
        assert!(s.due(hour), "refused: due again on the next pass");
        assert!(!s.note(1, false, at(900)), "not a second yet");
        assert!(s.note(1, false, at(1010)), "a second of refusals warns");
        assert!(!s.note(1, false, at(5000)), "once");
        assert!(!s.note(1, true, at(5001)));
        assert!(!s.note(1, false, at(5002)));
        assert!(
            !s.note(1, false, at(5900)),
            "counted again from the new first refusal"
        );
        assert!(s.note(1, false, at(6002)));
    }
}
