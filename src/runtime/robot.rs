//! The `fleet-robot` process: one robot's agent on the bus.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use crate::bus::{run_until_error, Bus, Flow, Ipc, LoopEnd};
use crate::control::Pose;
use crate::map::Scenario;
use crate::plan::PlanSettings;
use crate::protocol::{
    validate_path, validate_status, validate_world, PathHeader, Phase, RunShape, WheelCommand,
    WireCell, PATH_NO_PATH, WORLD_CLOCK_RUNNING, WORLD_RUN_OVER,
};
use crate::robot::Agent;

use super::{enter_run, load_scenario, log_rejected, RuntimeError, Validation, WorldView};

/// A status goes out at least this often (wall time), so that a live robot is seen as live.
const HEARTBEAT: Duration = Duration::from_millis(250);
/// Without a world sample for this long (wall time) after the first, the simulator is gone.
const SIM_SILENCE: Duration = Duration::from_secs(5);
/// How often the publishers connect late subscribers (and deliver them the history).
const CONNECT_EVERY: Duration = Duration::from_millis(20);
/// The longest sleep between two looks at the clock.
const IDLE: Duration = Duration::from_millis(100);

/// What `fleet-robot` is told.
#[derive(Debug, Clone)]
pub struct RobotOptions {
    pub run: String,
    /// `None` runs the embedded maze1.
    pub config: Option<PathBuf>,
    /// 1-based.
    pub id: usize,
    pub settings: PlanSettings,
    /// Plan only once the simulator is up (a world sample arrived): benchmarks use it to
    /// start every robot's planning at one moment, after all have connected.
    pub wait_for_sim: bool,
}

/// Runs one robot until the run is over. Returns the exit code: 0 when it arrived (or has no
/// path and said so: the run reports it), 1 when it failed.
pub fn run(options: &RobotOptions) -> Result<u8, RuntimeError> {
    let scenario = load_scenario(options.config.as_deref())?;
    let mut agent = Agent::new(&scenario, options.id, options.settings)
        .map_err(|e| RuntimeError::Usage(e.to_string()))?;
    let (_ns, config) = enter_run(&options.run)?;
    let shape = RunShape::new(scenario.robots.len(), &scenario.grid);
    let bus = Bus::<Ipc>::join(&config, &format!("robot-{}", options.id), shape)?;
    let phase = drive(&bus, &scenario, &mut agent, options)?;
    Ok(match phase {
        Phase::Arrived | Phase::NoPath => 0,
        _ => 1,
    })
}

fn drive(
    bus: &Bus<Ipc>,
    scenario: &Scenario,
    agent: &mut Agent,
    options: &RobotOptions,
) -> Result<Phase, RuntimeError> {
    let n = scenario.robots.len();
    let me = options.id;
    let validation = Validation::new(scenario, bus.shape().max_path_len);
    let paths_in = bus.path_inlet()?;
    let world_in = bus.world_inlet()?;
    let status_in = bus.status_inlet()?;
    let paths_out = bus.path_outlet()?;
    let status_out = bus.status_outlet()?;
    let wheels_out = bus.wheels_outlet()?;
    let doorbell = bus.doorbell_listener(me)?;
    let mut bells = std::collections::HashMap::new();
    // The bell of the robot after this one in the first order, opened before planning starts.
    if let Some(next) = agent.successor() {
        bells.insert(next, bus.doorbell(next + 1)?);
    }

    let control_period_s = 1.0 / scenario.controller.control_hz;
    let mut world = WorldView::default();
    let mut fresh_world = false;
    let mut last_world_wall: Option<Instant> = None;
    let mut last_control_s: Option<f64> = None;
    let mut heartbeat = 0u64;
    let mut last_status_wall: Option<Instant> = None;
    let mut last_connect: Option<Instant> = None;
    let grid = &scenario.grid;

    let end = run_until_error(
        &[paths_in.listener(), world_in.listener(), &doorbell],
        None,
        IDLE,
        |_wake| -> Result<Flow, RuntimeError> {
            // Late joiners get the history on the next call; once every 20 ms is soon
            // enough and keeps the planning chain's hops short.
            if last_connect.is_none_or(|t: Instant| t.elapsed() >= CONNECT_EVERY) {
                paths_out.update_connections()?;
                status_out.update_connections()?;
                last_connect = Some(Instant::now());
            }
            paths_in.drain(|header, cells| {
                let newest = (header.robot as usize)
                    .checked_sub(1)
                    .and_then(|r| (r < n).then(|| agent.newest_epoch_of(r)))
                    .flatten();
                match validate_path(header, cells, &validation.context(), newest) {
                    Ok(p) => agent.on_path(p),
                    Err(e) => log_rejected("path", &e),
                }
            })?;
            status_in.drain(|s| {
                let newest = (s.robot as usize)
                    .checked_sub(1)
                    .and_then(|r| (r < n).then(|| agent.newest_status_epoch_of(r)))
                    .flatten();
                match validate_status(&s, n, newest) {
                    Ok(s) => agent.on_status(s),
                    Err(e) => log_rejected("status", &e),
                }
            })?;
            world_in.drain(|header, bodies| match validate_world(header, bodies, n) {
                Ok(()) => {
                    world.header = *header;
                    world.bodies.clear();
                    world.bodies.extend_from_slice(bodies);
                    fresh_world = true;
                    last_world_wall = Some(Instant::now());
                }
                Err(e) => log_rejected("world", &e),
            })?;
            let now_s = world.header.sim_time_s;
            let running = world.header.flags & WORLD_CLOCK_RUNNING != 0;
            let due = last_control_s.is_none_or(|t| now_s - t >= 0.5 * control_period_s);
            let pose = (fresh_world && running && due).then(|| {
                let b = world.bodies[me - 1];
                Pose::new(b.x_m, b.y_m, b.heading_rad)
            });
            if pose.is_some() {
                last_control_s = Some(now_s);
                fresh_world = false;
            }
            if options.wait_for_sim && last_world_wall.is_none() {
                let heartbeat_due = last_status_wall.is_none_or(|t| t.elapsed() >= HEARTBEAT);
                if heartbeat_due {
                    heartbeat += 1;
                    status_out.send(agent.status(heartbeat, now_s).to_wire())?;
                    last_status_wall = Some(Instant::now());
                }
                return Ok(Flow::Continue);
            }
            let actions = agent.step(now_s, pose);
            if let Some(p) = &actions.publish {
                let cells: Vec<WireCell> = p
                    .cells
                    .iter()
                    .map(|&c| WireCell::from_cell(grid.cell(c)))
                    .collect();
                let header = PathHeader {
                    robot: me as u32,
                    priority: scenario.robots[me - 1].priority,
                    epoch: p.epoch,
                    len: cells.len() as u32,
                    t0_s: p.t0_s,
                    flags: if p.no_path { PATH_NO_PATH } else { 0 },
                    _reserved: 0,
                };
                paths_out.send_slice_quietly(header, &cells)?;
                match agent.successor() {
                    Some(next) => {
                        if let std::collections::hash_map::Entry::Vacant(e) = bells.entry(next) {
                            e.insert(bus.doorbell(next + 1)?);
                        }
                        bells[&next].ring()?;
                    }
                    None => paths_out.wake_all()?,
                }
                tracing::info!(
                    robot = me,
                    epoch = p.epoch,
                    cells = cells.len(),
                    no_path = p.no_path,
                    "published a path"
                );
            }
            if let Some(w) = actions.wheels {
                wheels_out.send(WheelCommand {
                    robot: me as u32,
                    _reserved: 0,
                    left_rad_s: w.left_rad_s,
                    right_rad_s: w.right_rad_s,
                    sim_time_s: now_s,
                })?;
            }
            let heartbeat_due = last_status_wall.is_none_or(|t| t.elapsed() >= HEARTBEAT);
            if actions.status_changed || heartbeat_due {
                heartbeat += 1;
                status_out.send(agent.status(heartbeat, now_s).to_wire())?;
                last_status_wall = Some(Instant::now());
            }
            if world.header.flags & WORLD_RUN_OVER != 0 {
                return Ok(Flow::Stop);
            }
            if let Some(t) = last_world_wall.filter(|t| t.elapsed() > SIM_SILENCE) {
                return Err(RuntimeError::SimulatorGone {
                    seconds: t.elapsed().as_secs_f64(),
                });
            }
            Ok(Flow::Continue)
        },
    )?;
    if end == LoopEnd::Signal {
        tracing::info!(robot = me, "stopped by a signal");
    }
    Ok(agent.phase())
}
