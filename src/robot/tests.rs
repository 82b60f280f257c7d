//! The protocol in one process: agents, the schedule host and the simulated world, with the
//! simulator's part (relaying reports, admitting bodies, generations) played by [`Harness`].

use super::*;
use crate::map::parse_scenario;
use crate::plan::{plan_in_order, Instance, PlanSettings, Workspace};
use crate::protocol::{
    ReceivedPath, RobotFlags, RobotState, RunShape, ScheduleBlock, ScheduleHeader, WorldHeader,
};
use crate::schedule::{body_cells, HostPhase, ScheduleHost};
use crate::sim::{SimSettings, World};

/// The simulator's side of a run, in the test.
struct Harness {
    scenario: Scenario,
    agents: Vec<Option<Agent>>,
    host: ScheduleHost,
    world: World,
    header: WorldHeader,
    states: Vec<RobotState>,
    /// Schedule samples, reused round robin as a publisher's pool reuses them: each sample
    /// is written over what it held before.
    pool: Vec<(ScheduleHeader, Vec<ScheduleBlock>)>,
    newest: usize,
    published: usize,
    /// Robots whose doorbell rang and who have not looked yet.
    rung: Vec<usize>,
    running: bool,
    /// Every path accepted, by robot and stamp (the trace's record).
    accepted: Vec<(usize, Stamp, Vec<CellIndex>)>,
}

impl Harness {
    fn new(scenario: &Scenario, settings: PlanSettings) -> Self {
        let n = scenario.robots.len();
        let shape = RunShape::new(n, &scenario.grid);
        // Agents start in reverse order and half of them prepare, as processes do.
        let agents = (1..=n)
            .rev()
            .map(|id| {
                let mut a = Agent::new(scenario, id, id as u32).unwrap();
                if id % 2 == 0 {
                    a.prepare();
                }
                Some(a)
            })
            .rev()
            .collect();
        let world = World::new(scenario, SimSettings::default()).unwrap();
        let states = world
            .poses()
            .iter()
            .map(|p| RobotState {
                x_m: p.x_m(),
                y_m: p.y_m(),
                heading_rad: p.heading_rad(),
                phase: Phase::Joining as u32,
                ..RobotState::default()
            })
            .collect();
        Self {
            scenario: scenario.clone(),
            agents,
            host: ScheduleHost::new(scenario, settings, shape),
            world,
            header: WorldHeader {
                robots: n as u32,
                ..WorldHeader::default()
            },
            states,
            pool: (0..3)
                .map(|_| (ScheduleHeader::default(), Vec::new()))
                .collect(),
            newest: 0,
            published: 0,
            rung: Vec::new(),
            running: false,
            accepted: Vec::new(),
        }
    }

    /// Writes the schedule into the next sample of the pool.
    fn publish_schedule(&mut self) {
        let i = (self.newest + 1) % self.pool.len();
        loop {
            let layout = self.host.layout();
            let (header, blocks) = &mut self.pool[i];
            if blocks.len() < layout.blocks() {
                // A larger sample is a fresh one.
                *blocks = vec![bytemuck::Zeroable::zeroed(); layout.blocks()];
            }
            if self.host.write_sample(header, blocks).is_ok() {
                break;
            }
        }
        self.newest = i;
        self.published += 1;
        let h = &self.pool[i].0;
        self.header.schedule_version = h.version;
        self.header.schedule_epoch = h.epoch;
        self.header.schedule_seq = h.seq;
        self.header.schedule_final = u32::from(h.is_final());
        self.header.rejoins = h.rejoins;
    }

    fn schedule_view(&self) -> ScheduleView<'_> {
        let (h, blocks) = &self.pool[self.newest];
        let n = self.scenario.robots.len();
        ScheduleView::new(h, blocks, n, self.scenario.grid.len()).unwrap()
    }

    fn incarnation(&self, r: usize) -> u32 {
        self.agents[r].as_ref().map_or(0, Agent::incarnation)
    }

    /// A path the agent of robot `r` sent, as the simulator takes it.
    fn take_path(&mut self, r: usize, p: OutgoingPath) {
        let received = ReceivedPath {
            robot: r,
            stamp: p.stamp,
            cells: p.cells.clone(),
            flags: if p.no_path {
                crate::protocol::PathFlags::NO_PATH
            } else if p.rejoin {
                crate::protocol::PathFlags::REJOIN
            } else {
                crate::protocol::PathFlags::empty()
            },
            rejoin_base: p.rejoin_base,
            version: p.version,
        };
        if p.rejoin {
            let lost = self.states[r].is_lost();
            if let Ok(seq) = self.host.on_rejoin(&received) {
                self.states[r].plan_seq = seq;
                if lost {
                    self.states[r].flags &= !RobotFlags::LOST.bits();
                    self.states[r].owner = self.incarnation(r);
                    self.world.release(r);
                }
                self.publish_schedule();
            }
            return;
        }
        let advance = self.host.on_path(&received).expect("a path at its turn");
        if !p.no_path {
            self.accepted.push((r, p.stamp, p.cells));
        }
        self.publish_schedule();
        self.rung.extend(advance.ring);
    }

    fn view_of<'a>(header: &'a WorldHeader, states: &'a [RobotState]) -> WorldView<'a> {
        WorldView {
            header,
            robots: states,
        }
    }

    /// One pass of every live agent: the world sample, the schedule when it asks, its
    /// doorbell, its report, and (while the clock runs) its wheels.
    fn pass(&mut self, paused: &dyn Fn(usize, f64) -> bool) {
        let n = self.scenario.robots.len();
        let now = self.world.time_s();
        self.header.sim_time_s = now;
        for (i, p) in self.world.poses().to_vec().into_iter().enumerate() {
            self.states[i].x_m = p.x_m();
            self.states[i].y_m = p.y_m();
            self.states[i].heading_rad = p.heading_rad();
        }
        let header = self.header;
        let states = self.states.clone();
        let view = Self::view_of(&header, &states);
        let mut wheels = Vec::new();
        let mut reports = Vec::new();
        for r in 0..n {
            if self.agents[r].is_none() || paused(r, now) {
                continue;
            }
            let actions = self.agents[r].as_mut().unwrap().on_world(&view);
            if let Some(p) = actions.publish {
                self.take_path(r, p);
            }
            if actions.read_schedule || self.rung.contains(&r) {
                self.rung.retain(|&x| x != r);
                let out = {
                    let (h, blocks) = &self.pool[self.newest];
                    let view = ScheduleView::new(h, blocks, n, self.scenario.grid.len()).unwrap();
                    self.agents[r].as_mut().unwrap().on_schedule(&view)
                };
                if let Some(p) = out.publish {
                    self.take_path(r, p);
                }
            }
            if self.running {
                let w = self.agents[r].as_mut().unwrap().control(&view);
                wheels.push((r, w));
            }
            reports.push(self.agents[r].as_ref().unwrap().report(0, now));
        }
        // The chain runs within the pass: every rung robot looks at once.
        while let Some(&r) = self.rung.first() {
            self.rung.remove(0);
            let Some(agent) = self.agents[r].as_mut() else {
                continue;
            };
            let out = {
                let (h, blocks) = &self.pool[self.newest];
                let view = ScheduleView::new(h, blocks, n, self.scenario.grid.len()).unwrap();
                agent.on_schedule(&view)
            };
            if let Some(p) = out.publish {
                self.take_path(r, p);
            }
            if let Some(a) = self.agents[r].as_ref() {
                reports.push(a.report(0, now));
            }
        }
        for rep in reports {
            self.relay(rep);
        }
        for (r, w) in wheels {
            let _ = self.world.set_wheels(r, w, now);
        }
        // Once every robot has joined, the first one plans.
        let joined = (0..n)
            .all(|r| self.states[r].is_lost() || self.states[r].phase != Phase::Joining as u32);
        if joined && self.host.phase() == HostPhase::NotStarted {
            let advance = self.host.start();
            self.publish_schedule();
            self.rung.extend(advance.ring);
        }
        let planned = (0..n).all(|r| {
            self.states[r].is_lost()
                || self.states[r].phase().is_some_and(Phase::has_final_plan)
                    && self.states[r].generation == self.header.generation
        });
        if !self.running && self.host.is_final() && planned {
            self.running = true;
            self.header.flags = crate::protocol::WorldFlags::CLOCK_RUNNING.bits();
        }
    }

    /// A report, as the simulator relays it into the world and hands halts to the host.
    fn relay(&mut self, rep: crate::protocol::Report) {
        let r = rep.robot;
        let s = &mut self.states[r];
        if s.owner == 0 && !s.is_lost() {
            s.owner = rep.incarnation;
        }
        if s.owner != rep.incarnation {
            return;
        }
        s.phase = rep.phase as u32;
        s.generation = rep.stamp.generation;
        s.epoch = rep.stamp.epoch;
        s.step_reached = rep.step_reached;
        let mut flags = s.flags() & RobotFlags::LOST;
        flags.set(RobotFlags::READY, rep.ready);
        flags.set(RobotFlags::WAITING, rep.waiting);
        s.flags = flags.bits();
        s.cell = crate::protocol::WireCell::from_index(&self.scenario.grid, rep.cell);
        let halted = !matches!(rep.phase, Phase::Halting | Phase::Joining | Phase::Lost);
        if halted && rep.stamp.generation == self.header.generation {
            let advance = self.host.on_halted(r, rep.cell);
            if advance.ring.is_some() || advance.settled {
                self.publish_schedule();
            }
            self.rung.extend(advance.ring);
        }
    }

    /// Robot `r`'s process dies: its body freezes and a new generation begins.
    fn kill(&mut self, r: usize) {
        self.agents[r] = None;
        let s = &mut self.states[r];
        s.flags |= RobotFlags::LOST.bits();
        s.owner = 0;
        s.plan_seq = 0;
        self.world.freeze(r);
        self.header.generation += 1;
        self.header.generation_start_s = self.world.time_s();
        self.header.rejoins = 0;
        for s in &mut self.states {
            s.plan_seq = 0;
        }
        let members: Vec<bool> = self.states.iter().map(|s| !s.is_lost()).collect();
        let sc = &self.scenario;
        let frozen: Vec<CellIndex> = (0..members.len())
            .filter(|&i| !members[i])
            .flat_map(|i| body_cells(&sc.grid, self.world.poses()[i], sc.body.radius_m, sc.cell_m))
            .collect();
        self.host
            .begin_generation(self.header.generation, members, frozen, self.world.time_s());
        self.publish_schedule();
    }

    fn phases(&self) -> Vec<Phase> {
        self.agents
            .iter()
            .map(|a| a.as_ref().map_or(Phase::Lost, Agent::phase))
            .collect()
    }
}

/// Plans a scenario with the protocol; every agent ends up with the same final plan.
fn run_protocol(scenario: &Scenario, settings: PlanSettings) -> Vec<Option<Vec<CellIndex>>> {
    let mut h = Harness::new(scenario, settings);
    for _ in 0..10 {
        h.pass(&|_, _| false);
        if h.agents.iter().flatten().all(|a| a.final_paths().is_some()) {
            break;
        }
    }
    let finals: Vec<_> = h
        .agents
        .iter()
        .map(|a| a.as_ref().unwrap().final_paths().unwrap().to_vec())
        .collect();
    assert!(finals.windows(2).all(|w| w[0] == w[1]), "agents disagree");
    finals[0]
        .iter()
        .map(|p| (!p.is_empty()).then(|| p.clone()))
        .collect()
}

fn reference(scenario: &Scenario, settings: PlanSettings) -> Vec<Option<Vec<CellIndex>>> {
    let tasks = scenario.tasks();
    let obstacles = scenario.obstacle_paths();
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
    // Without promotions, the crossed robot is stuck in the repair round at once, and the
    // host settles a round in which nobody is left to plan.
    let settings = PlanSettings {
        promotions: 0,
        ..settings
    };
    assert_eq!(run_protocol(&s, settings), reference(&s, settings));
}

/// The benchmark instances live beside the repository.
fn benchmark_scenario(map: &str, scen: &str, agents: usize) -> Scenario {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/benchmarks");
    let map = root.join("maps").join(map);
    let grid = crate::map::read_map(&map).expect("../shared/benchmarks is beside the repo");
    let tasks = crate::map::read_scen(&root.join("scen").join(scen), &grid, Some(agents)).unwrap();
    let mut text = format!("[map]\nfile = {:?}\n", map.display().to_string());
    for t in &tasks {
        text.push_str(&format!(
            "[[robots]]\nstart = [{}, {}]\ngoal = [{}, {}]\n",
            t.start.x, t.start.y, t.goal.x, t.goal.y
        ));
    }
    parse_scenario(&text, "bench.toml", std::path::Path::new(".")).unwrap()
}

/// Many repair rounds, in which most robots keep the path of the round before, with the
/// schedule written over recycled samples: still exactly `plan_in_order`.
#[test]
fn repair_rounds_on_a_dense_benchmark_instance_match_plan_in_order() {
    let s = benchmark_scenario("random-32-32-10.map", "random-32-32-10-random-1.scen", 330);
    let settings = PlanSettings::default();
    let tasks = s.tasks();
    let instance = Instance::new(&s.grid, &tasks);
    let order: Vec<usize> = (0..tasks.len()).collect();
    let rounds = plan_in_order(&instance, &order, &settings, &mut Workspace::new()).rounds;
    assert!(rounds >= 3, "only {rounds} rounds: pick a denser instance");
    assert_eq!(run_protocol(&s, settings), reference(&s, settings));
}

#[test]
fn rpp_seed_separation_and_priorities_from_the_file_are_honoured() {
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
    for settings in [
        PlanSettings {
            rpp: true,
            ..PlanSettings::default()
        },
        PlanSettings {
            separation: crate::plan::Separation::Seed,
            ..PlanSettings::default()
        },
    ] {
        assert_eq!(run_protocol(&s, settings), reference(&s, settings));
    }
}

/// Plans with the protocol, then drives every body at the control rate; `paused(robot, t)`
/// freezes a robot's process (its body coasts to a stop by the watchdog), as a slow or
/// stalled process would. Returns (collisions, time, the least clearance between bodies).
fn drive(scenario: &Scenario, paused: &dyn Fn(usize, f64) -> bool) -> (usize, f64, f64) {
    drive_for(scenario, paused, 200.0)
}

/// [`drive`] for up to `limit_s` of sim time.
fn drive_for(
    scenario: &Scenario,
    paused: &dyn Fn(usize, f64) -> bool,
    limit_s: f64,
) -> (usize, f64, f64) {
    let mut h = Harness::new(scenario, PlanSettings::default());
    let dt = 1.0 / scenario.controller.control_hz;
    while h.world.time_s() < limit_s {
        h.pass(paused);
        if h.running && h.phases().iter().all(|p| p.is_final()) {
            break;
        }
        if h.running {
            h.world.step(dt);
        }
    }
    let stuck: Vec<String> = h
        .agents
        .iter()
        .flatten()
        .filter(|a| a.phase() != Phase::Arrived)
        .map(|a| {
            format!(
                "robot {} {:?} reached {}",
                a.me + 1,
                a.phase(),
                a.step_reached()
            )
        })
        .collect();
    assert!(stuck.is_empty(), "{stuck:#?}");
    for e in h.world.collision_events().iter().take(6) {
        eprintln!("{e:?}");
    }
    (
        h.world.collisions(),
        h.world.time_s(),
        h.world.min_clearance_m(),
    )
}

/// A whole run with a loss: robot `victim`'s process dies at `lost_at_s`, its body freezes
/// and a new generation begins; at `back_at_s` a new process (another incarnation) starts
/// for it and rejoins. Returns (collisions, phases at the end, rejoined).
fn drive_with_loss(
    scenario: &Scenario,
    victim: usize,
    lost_at_s: f64,
    back_at_s: f64,
) -> (usize, Vec<Phase>, bool) {
    let mut h = Harness::new(scenario, PlanSettings::default());
    let dt = 1.0 / scenario.controller.control_hz;
    let mut killed = false;
    let mut rejoined = false;
    while h.world.time_s() < 300.0 {
        let now = h.world.time_s();
        if h.running && now >= lost_at_s && !killed {
            killed = true;
            h.kill(victim);
        }
        if killed && now >= back_at_s && h.agents[victim].is_none() {
            h.agents[victim] = Some(Agent::new(scenario, victim + 1, 99).unwrap());
        }
        h.pass(&|_, _| false);
        rejoined |= killed && h.states[victim].owner == 99 && !h.states[victim].is_lost();
        let phases = h.phases();
        if h.running && rejoined && phases.iter().all(|p| *p == Phase::Arrived) {
            return (h.world.collisions(), phases, rejoined);
        }
        if h.running {
            h.world.step(dt);
        }
    }
    (h.world.collisions(), h.phases(), rejoined)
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
        assert_eq!(collisions, 0, "robot {} lost at {lost_at} s", victim + 1);
        assert!(rejoined, "robot {} came back", victim + 1);
        assert!(
            phases.iter().all(|p| *p == Phase::Arrived),
            "robot {} lost at {lost_at} s: {phases:?}",
            victim + 1
        );
    }
}

#[test]
fn maze1_robots_drive_to_their_goals_without_contact() {
    let (collisions, t, _) = drive(&Scenario::default_scenario(), &|_, _| false);
    assert_eq!(collisions, 0);
    assert!(t < 40.0, "took {t} s");
}

#[test]
fn warehouse_64_robots_drive_to_their_goals_without_contact() {
    let (collisions, _, _) = drive(&warehouse_64(), &|_, _| false);
    assert_eq!(collisions, 0);
}

#[test]
fn four_robots_rotating_round_a_block_in_one_step_go_together() {
    // Every cell of a 2 x 2 block is taken and each robot's goal is the next cell round:
    // the plan moves all four in step 1, each into the cell of the robot ahead. Waiting for
    // the one ahead to leave first would hold all four for ever; the chain of robots ahead
    // comes back to each, so they go together.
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
    let (collisions, t, clearance_m) = drive(&s, &|_, _| false);
    assert_eq!(collisions, 0);
    assert!(t < 20.0, "the ring took {t} s: it waited on itself");
    // Round a block, neighbours close in however they move: at equal speeds two 0.3 m bodies
    // a cell apart pass within 1/sqrt(2) - 0.6 = 0.107 m of each other halfway, and 0.036 m if
    // one leads by one control tick's worth of its carrot (which the member that turned last
    // did, before the members set off on the readiness they all see). A robot that went while
    // the one ahead still turned to face its move came within 0.3 mm.
    assert!(
        clearance_m > 0.09,
        "the ring's bodies came within {clearance_m} m"
    );
}

#[test]
fn a_stalled_robot_costs_time_not_a_collision() {
    // Robot 1 (highest priority, crossing the middle) freezes for 6 s early on: everyone
    // whose plan follows it through a cell must wait for it.
    let stalled = |r: usize, t: f64| r == 0 && (2.0..8.0).contains(&t);
    let (collisions, t_stalled, _) = drive(&Scenario::default_scenario(), &stalled);
    assert_eq!(collisions, 0);
    let (_, t_free, _) = drive(&Scenario::default_scenario(), &|_, _| false);
    assert!(t_stalled > t_free);
}

#[test]
fn a_robot_plans_only_at_its_turn_and_only_once() {
    let s = Scenario::default_scenario();
    let mut h = Harness::new(&s, PlanSettings::default());
    h.pass(&|_, _| false);
    // Everyone has joined and the head of the order was rung; a robot that reads the same
    // schedule without being at turn publishes nothing.
    let view_turn = h.schedule_view().header().turn();
    let head = s.priority_order()[0];
    assert!(view_turn == Some(head) || h.host.is_final());
    for r in 0..s.robots.len() {
        if Some(r) == view_turn {
            continue;
        }
        let out = {
            let (hd, blocks) = &h.pool[h.newest];
            let view = ScheduleView::new(hd, blocks, 3, s.grid.len()).unwrap();
            h.agents[r].as_mut().unwrap().on_schedule(&view)
        };
        assert!(out.publish.is_none(), "robot {} planned out of turn", r + 1);
    }
    assert!(h.published >= 1);
}

#[test]
fn crowded_benchmark_fleets_keep_to_their_plans_schedule() {
    // Each robot is late behind others at times and catches up; nobody may stay late. When
    // a late robot's reached step lagged behind its body, everyone waiting on it waited on,
    // and the delays added up along the plan: den520d with 300 robots ended at 1,766 s of
    // sim time for a plan of 402 steps, random-32-32-10 with 150 at 71 s for 52.
    for (map, n) in [("random-32-32-10", 150), ("den520d", 300)] {
        let s = benchmark_scenario(&format!("{map}.map"), &format!("{map}-random-1.scen"), n);
        let paths = reference(&s, PlanSettings::default());
        let makespan = paths.iter().flatten().map(Vec::len).max().unwrap() - 1;
        let (collisions, t, _) = drive_for(&s, &|_, _| false, 3.0 * makespan as f64);
        assert_eq!(collisions, 0, "{map}, {n} robots");
        let late_s = t - makespan as f64 * s.step_s;
        assert!(
            late_s <= 2.0 * s.step_s,
            "{map}, {n} robots: all arrived at {t:.1} s for a makespan of {makespan} steps"
        );
    }
}
