//! The attack catalogue of `fleet-rogue`, next to the protocol it attacks: what a buggy or
//! hostile process of the run's user, on the same host but without the run's secret, could
//! send into a run, to show that no receiver is fooled by it. Each [`Attack`] is one way in:
//!
//! - [`Attack::Malformed`]: robot ids out of range, cells off the map or on walls, jumps,
//!   lengths that do not match, no-path records with several cells, unknown phases, NaN
//!   times, and world samples from a second publisher.
//! - [`Attack::CopiedIdentity`]: every robot's real reports, read off the bus and sent again
//!   with their driver's process id and admission proof, saying "arrived, far along".
//! - [`Attack::ForgedWheels`]: the same copies, with wheel speeds that would throw each body
//!   at a wall or its neighbour.
//! - [`Attack::CurrentEpoch`]: well-formed paths, no-path records and reports with the run's
//!   current generation and epoch (a phantom path for the robot whose turn it is).
//! - [`Attack::ImpossibleEpochs`]: paths, reports and world samples of generations and epochs
//!   the run cannot have reached, to lock the real messages out as "from the past".
//! - [`Attack::RejoinHijack`]: a rejoin path and a copied proof for every body whose driver
//!   is lost, to be handed the body.
//! - [`Attack::Flood`]: all of the above, as fast as the bus takes them.
//! - [`Attack::Squat`]: the run's name taken before the run: its namespace, a node and a
//!   world publisher of the squatter's own.
//!
//! (A process of the run's user that reads the secret or writes the run's shared memory
//! directly is beyond what any receiver can defend against; see docs/FAULTS.md, trust.)

use std::path::Path;
use std::time::{Duration, Instant};

use crate::bus::{Bus, Inlet, Ipc, Role};
use crate::map::{Cell, Scenario};
use crate::protocol::{
    own_incarnation, PathFlags, PathHeader, Phase, ReportFlags, RobotFlags, RobotReport,
    RobotState, RunShape, WireCell, WorldFlags, WorldHeader,
};
use crate::runtime::{enter_run, RuntimeError};

/// One way into a run; see the module's documentation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Attack {
    /// Malformed messages on every service.
    Malformed,
    /// Real reports replayed with their driver's identity and proof, claiming "arrived".
    CopiedIdentity,
    /// Wheel speeds for every body under its driver's copied identity.
    ForgedWheels,
    /// Well-formed paths and reports of the run's current generation and epoch.
    CurrentEpoch,
    /// Generations and epochs the run cannot have reached.
    ImpossibleEpochs,
    /// Rejoin paths and copied proofs for the bodies of lost robots.
    RejoinHijack,
    /// Every attack at once, as fast as the bus takes them.
    Flood,
    /// The run's name taken before the run starts.
    Squat,
}

/// What an attack did: the figures a test checks to know that it was a real attempt.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Outcome {
    /// Messages that went out.
    pub sent: usize,
    /// Of those, messages that carried another process's identity (its process id and the
    /// admission proof copied from its reports).
    pub copied: usize,
    /// Messages that carried the run's current generation and epoch, as the world showed them.
    pub current: usize,
    /// Rejoin paths sent for bodies whose driver was lost.
    pub rejoins: usize,
}

impl std::fmt::Display for Outcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "sent {} hostile messages ({} with a copied identity, {} of the current epoch, {} rejoin paths)",
            self.sent, self.copied, self.current, self.rejoins
        )
    }
}

/// What the rogue has seen of the run: the hub's newest world sample and each driver's
/// newest report (with its admission proof), read off the bus as any process could.
struct Watch {
    world: Inlet<Ipc, [RobotState], WorldHeader>,
    reports: Inlet<Ipc, RobotReport, ()>,
    hub: Option<u32>,
    header: Option<WorldHeader>,
    bodies: Vec<RobotState>,
    copied: Vec<Option<RobotReport>>,
}

impl Watch {
    fn new(bus: &Bus<Ipc>, robots: usize) -> Result<Self, RuntimeError> {
        Ok(Self {
            world: bus.world_inlet()?,
            reports: bus.report_inlet()?,
            hub: None,
            header: None,
            bodies: vec![RobotState::default(); robots],
            copied: vec![None; robots],
        })
    }

    /// Takes in what arrived since the last look. `hub` is the simulator's process id (the
    /// run folder's hub file): the rogue's own world samples are not news.
    fn look(&mut self, hub: Option<u32>) -> Result<(), RuntimeError> {
        self.hub = hub.or(self.hub);
        let _ = self.world.update_connections();
        let _ = self.reports.update_connections();
        let (hub, n) = (self.hub, self.bodies.len());
        let (header, bodies) = (&mut self.header, &mut self.bodies);
        self.world.drain(|origin, h, states| {
            if Some(crate::bus::sender_pid(origin)) == hub && states.len() == n {
                *header = Some(*h);
                bodies.copy_from_slice(states);
            }
        })?;
        let (bodies, copied) = (&self.bodies, &mut self.copied);
        self.reports.drain(|origin, report| {
            let r = report.robot.wrapping_sub(1) as usize;
            let pid = crate::bus::sender_pid(origin);
            if r < n && pid != own_incarnation() && bodies[r].owner == pid {
                copied[r] = Some(report);
            }
        })?;
        Ok(())
    }

    fn robots(&self) -> usize {
        self.bodies.len()
    }
}

/// The run's ports the rogue sends on.
struct Outlets {
    paths: crate::bus::Outlet<Ipc, [WireCell], PathHeader>,
    reports: crate::bus::Outlet<Ipc, RobotReport, ()>,
    world: crate::bus::Outlet<Ipc, [RobotState], WorldHeader>,
}

/// One message to send.
enum Message {
    Path(PathHeader, Vec<WireCell>),
    Report(RobotReport),
    World(WorldHeader, Vec<RobotState>),
}

/// A crafted message and what it claims to be.
struct Crafted {
    message: Message,
    copied: bool,
    current: bool,
    rejoin: bool,
}

impl Crafted {
    fn plain(message: Message) -> Self {
        Self {
            message,
            copied: false,
            current: false,
            rejoin: false,
        }
    }
}

/// Joins the run `run` (under `run_dir`) of `scenario` and carries out `attack` for
/// `seconds` of wall time, or until the run's world says the run is over.
pub fn attack(
    run: &str,
    run_dir: Option<&Path>,
    scenario: &Scenario,
    attack: Attack,
    seconds: f64,
) -> Result<Outcome, RuntimeError> {
    let (ns, config) = enter_run(run, run_dir)?;
    let n = scenario.robots.len();
    let shape = RunShape::new(n, &scenario.grid);
    let bus = Bus::<Ipc>::join(&config, "rogue", shape, Role::Watcher)?;
    let outlets = Outlets {
        paths: bus.path_outlet()?,
        reports: bus.report_outlet()?,
        world: bus.world_outlet()?,
    };
    let deadline = Instant::now() + Duration::from_secs_f64(seconds.max(0.0));
    if attack == Attack::Squat {
        return squat(&ns.name, &outlets, n, deadline);
    }
    let mut watch = Watch::new(&bus, n)?;
    let malformed = malformed(scenario);
    let mut outcome = Outcome::default();
    // One message at a time with a pause between: every receiver's queue keeps only the
    // newest message of each sender, so a burst would be cut to its last message, and which
    // attacks were seen would depend on the scheduler. The flood does not pause.
    let pause = match attack {
        Attack::Flood => Duration::ZERO,
        _ => Duration::from_millis(3),
    };
    let mut cycle = 0usize;
    while Instant::now() < deadline {
        watch.look(ns.hub())?;
        if watch.header.is_some_and(|h| h.run_over()) {
            // The run has ended: nothing is left to attack (and its files are about to go).
            break;
        }
        let crafted = match attack {
            Attack::Malformed => malformed_message(&malformed, cycle, n),
            Attack::Flood => {
                let kinds = [
                    Attack::CopiedIdentity,
                    Attack::ForgedWheels,
                    Attack::CurrentEpoch,
                    Attack::ImpossibleEpochs,
                    Attack::RejoinHijack,
                ];
                match kinds.get(cycle % (kinds.len() + 1)) {
                    Some(&kind) => craft(kind, &watch, scenario, cycle / 6),
                    None => malformed_message(&malformed, cycle / 6, n),
                }
            }
            kind => craft(kind, &watch, scenario, cycle),
        };
        cycle += 1;
        if let Some(c) = crafted {
            if send(&outlets, &c.message) {
                outcome.sent += 1;
                outcome.copied += usize::from(c.copied);
                outcome.current += usize::from(c.current);
                outcome.rejoins += usize::from(c.rejoin);
            }
        }
        if cycle.is_multiple_of(64) {
            let _ = outlets.paths.update_connections();
            let _ = outlets.reports.update_connections();
            let _ = outlets.world.update_connections();
        }
        if !pause.is_zero() {
            std::thread::sleep(pause);
        }
    }
    Ok(outcome)
}

fn send(outlets: &Outlets, message: &Message) -> bool {
    match message {
        // The bus itself refuses slices longer than the limit; everything else goes out.
        Message::Path(h, cells) => outlets.paths.send_slice(*h, cells).is_ok(),
        Message::Report(r) => outlets.reports.send(*r).is_ok(),
        Message::World(h, states) => outlets.world.send_slice(*h, states).is_ok(),
    }
}

/// Holds the run's name: a node and a world publisher in the run's namespace, publishing a
/// world of lost robots, until `deadline`. Says so on standard output once it holds the name.
fn squat(
    run: &str,
    outlets: &Outlets,
    robots: usize,
    deadline: Instant,
) -> Result<Outcome, RuntimeError> {
    println!("fleet-rogue: squatting on the run `{run}`");
    let lost = vec![
        RobotState {
            flags: RobotFlags::LOST.bits(),
            ..RobotState::default()
        };
        robots
    ];
    let header = WorldHeader {
        robots: robots as u32,
        flags: WorldFlags::CLOCK_RUNNING.bits(),
        ..WorldHeader::default()
    };
    let mut outcome = Outcome::default();
    while Instant::now() < deadline {
        outcome.sent += usize::from(outlets.world.send_slice(header, &lost).is_ok());
        let _ = outlets.world.update_connections();
        std::thread::sleep(Duration::from_millis(20));
    }
    Ok(outcome)
}

/// What the rogue builds a message of: the hub's newest world sample, and what it copied.
struct Material<'a> {
    watch: &'a Watch,
    header: WorldHeader,
    cycle: usize,
}

impl Material<'_> {
    /// The robot (0-based) this cycle's message is about: each in turn.
    fn robot(&self) -> usize {
        self.cycle % self.watch.robots()
    }

    /// Robot `r`'s driver's newest report, under the driver's process id and proof.
    fn copy(&self, r: usize) -> Option<RobotReport> {
        self.watch.copied[r].map(|report| RobotReport {
            incarnation: self.watch.bodies[r].owner,
            heartbeat: report.heartbeat.wrapping_add(1_000),
            ..report
        })
    }

    /// A path header for robot `r` with the run's current generation and epoch.
    fn current_path(&self, r: usize, len: u32, flags: PathFlags) -> PathHeader {
        PathHeader {
            robot: r as u32 + 1,
            epoch: self.header.schedule_epoch,
            len,
            flags: flags.bits(),
            generation: self.header.generation,
            rejoin_base: self.header.schedule_seq,
            version: self.header.schedule_version,
        }
    }
}

impl Crafted {
    fn copied(message: Message) -> Self {
        Self {
            copied: true,
            ..Self::plain(message)
        }
    }
}

/// The message of `attack` for this cycle, made from what `watch` has seen; `None` while it
/// has seen nothing to copy yet.
fn craft(attack: Attack, watch: &Watch, scenario: &Scenario, cycle: usize) -> Option<Crafted> {
    let m = Material {
        watch,
        header: watch.header?,
        cycle,
    };
    match attack {
        Attack::CopiedIdentity => copied_arrival(&m, scenario),
        Attack::ForgedWheels => forged_wheels(&m),
        Attack::CurrentEpoch => current_epoch(&m),
        Attack::ImpossibleEpochs => impossible_epoch(&m),
        Attack::RejoinHijack => rejoin_hijack(&m),
        Attack::Malformed | Attack::Flood | Attack::Squat => None,
    }
}

/// A driver's copied report saying "arrived, far along, on the goal".
fn copied_arrival(m: &Material<'_>, scenario: &Scenario) -> Option<Crafted> {
    let r = m.robot();
    Some(Crafted::copied(Message::Report(RobotReport {
        phase: Phase::Arrived as u32,
        step_reached: 10_000,
        cell: WireCell::from_cell(scenario.robots[r].goal),
        generation: m.header.generation,
        epoch: m.header.schedule_epoch,
        flags: ReportFlags::empty().bits(),
        ..m.copy(r)?
    })))
}

/// A driver's copied report with wheel speeds full ahead, or spinning.
fn forged_wheels(m: &Material<'_>) -> Option<Crafted> {
    let report = m.copy(m.robot())?;
    let (left, right) = if m.cycle.is_multiple_of(2) {
        (1_000.0, 1_000.0)
    } else {
        (1_000.0, -1_000.0)
    };
    Some(Crafted::copied(Message::Report(RobotReport {
        flags: report.flags | ReportFlags::WHEELS.bits(),
        sim_time_s: m.header.sim_time_s,
        left_rad_s: left,
        right_rad_s: right,
        ..report
    })))
}

/// In turn: a path that holds the body where it stands, a "no path" record, and a copied
/// report, all of the current generation and epoch.
fn current_epoch(m: &Material<'_>) -> Option<Crafted> {
    let r = m.robot();
    let here = m.watch.bodies[r].cell;
    let message = match m.cycle / m.watch.robots() % 3 {
        0 => Message::Path(m.current_path(r, 3, PathFlags::empty()), vec![here; 3]),
        1 => Message::Path(m.current_path(r, 1, PathFlags::NO_PATH), vec![here]),
        _ => Message::Report(RobotReport {
            phase: Phase::Planned as u32,
            generation: m.header.generation,
            epoch: m.header.schedule_epoch,
            ..m.copy(r)?
        }),
    };
    Some(Crafted {
        copied: matches!(message, Message::Report(_)),
        current: true,
        ..Crafted::plain(message)
    })
}

/// In turn: a path, a copied report and a world sample of a generation the run cannot have
/// reached (`u32::MAX`, or one ahead) and epoch `u32::MAX`.
fn impossible_epoch(m: &Material<'_>) -> Option<Crafted> {
    let r = m.robot();
    let n = m.watch.robots();
    let far = [u32::MAX, m.header.generation.wrapping_add(1)][m.cycle / n % 2];
    let message = match m.cycle / n % 3 {
        0 => Message::Path(
            PathHeader {
                generation: far,
                epoch: u32::MAX,
                ..m.current_path(r, 1, PathFlags::empty())
            },
            vec![m.watch.bodies[r].cell],
        ),
        1 => Message::Report(RobotReport {
            generation: far,
            epoch: u32::MAX,
            ..m.copy(r)?
        }),
        _ => Message::World(
            WorldHeader {
                generation: far,
                schedule_epoch: u32::MAX,
                schedule_seq: u32::MAX,
                tick: u64::MAX,
                sim_time_s: 1e9,
                ..m.header
            },
            m.watch
                .bodies
                .iter()
                .map(|b| RobotState {
                    generation: far,
                    epoch: u32::MAX,
                    ..*b
                })
                .collect(),
        ),
    };
    Some(Crafted {
        copied: matches!(message, Message::Report(_)),
        ..Crafted::plain(message)
    })
}

/// For a body whose driver is lost, in turn: a rejoin path of the current generation, and
/// the dead driver's last report under the rogue's own name (a restart's claim).
fn rejoin_hijack(m: &Material<'_>) -> Option<Crafted> {
    let lost: Vec<usize> = (0..m.watch.robots())
        .filter(|&r| m.watch.bodies[r].is_lost())
        .collect();
    let r = *lost.get(m.cycle % lost.len().max(1))?;
    if m.cycle.is_multiple_of(2) {
        let here = m.watch.bodies[r].cell;
        return Some(Crafted {
            rejoin: true,
            current: true,
            ..Crafted::plain(Message::Path(
                m.current_path(r, 2, PathFlags::REJOIN),
                vec![here; 2],
            ))
        });
    }
    let report = m.watch.copied[r]?;
    Some(Crafted::copied(Message::Report(RobotReport {
        phase: Phase::Joining as u32,
        generation: m.header.generation,
        incarnation: own_incarnation(),
        ..report
    })))
}

/// The malformed messages, in the order they are sent.
struct Malformed {
    paths: Vec<(PathHeader, Vec<WireCell>)>,
    reports: Vec<RobotReport>,
}

fn malformed_message(m: &Malformed, cycle: usize, robots: usize) -> Option<Crafted> {
    // Paths, reports and world samples in turn.
    let k = cycle / 3;
    Some(Crafted::plain(match cycle % 3 {
        0 => {
            let (h, cells) = &m.paths[k % m.paths.len()];
            Message::Path(*h, cells.clone())
        }
        1 => Message::Report(m.reports[k % m.reports.len()]),
        _ => malformed_world(k, robots),
    }))
}

/// A world sample from a second publisher: every robot lost and the run over, NaN poses, or
/// one robot too few.
fn malformed_world(k: usize, n: usize) -> Message {
    let header = WorldHeader {
        sim_time_s: 1e6,
        tick: u64::MAX,
        robots: n as u32,
        flags: (WorldFlags::CLOCK_RUNNING | WorldFlags::RUN_OVER).bits(),
        generation: 1_000,
        ..WorldHeader::default()
    };
    let lost = RobotState {
        flags: RobotFlags::LOST.bits(),
        ..RobotState::default()
    };
    match k % 3 {
        0 => Message::World(header, vec![lost; n]),
        1 => Message::World(
            header,
            vec![
                RobotState {
                    x_m: f64::NAN,
                    ..RobotState::default()
                };
                n
            ],
        ),
        _ => Message::World(
            WorldHeader {
                robots: n as u32 + 1,
                ..header
            },
            vec![lost; n.saturating_sub(1)],
        ),
    }
}

fn malformed(scenario: &Scenario) -> Malformed {
    Malformed {
        paths: malformed_paths(scenario),
        reports: malformed_reports(scenario),
    }
}

/// The malformed and foreign paths, for robot 1 mostly.
fn malformed_paths(scenario: &Scenario) -> Vec<(PathHeader, Vec<WireCell>)> {
    let grid = &scenario.grid;
    let n = scenario.robots.len() as u32;
    let start = scenario.robots[0].start;
    let wire = WireCell::from_cell;
    let wall = (0..grid.height())
        .flat_map(|y| (0..grid.width()).map(move |x| Cell::new(x, y)))
        .find(|&c| !grid.is_free(c))
        .unwrap_or(Cell::new(grid.width(), 0));
    let off_map = WireCell {
        x: grid.width() as u16 + 5,
        y: 0,
    };
    let far = WireCell {
        x: (start.x + 3).min(u16::MAX as u32) as u16,
        y: start.y as u16,
    };
    let header = |robot: u32, len: u32, flags: PathFlags, generation: u32| PathHeader {
        robot,
        epoch: 0,
        len,
        flags: flags.bits(),
        generation,
        rejoin_base: 0,
        version: 1,
    };
    let none = PathFlags::empty();
    vec![
        (header(0, 1, none, 0), vec![wire(start)]),
        (header(n + 1, 1, none, 0), vec![wire(start)]),
        (header(1, 2, none, 0), vec![wire(start), off_map]),
        (header(1, 2, none, 0), vec![wire(start), wire(wall)]),
        (header(1, 2, none, 0), vec![wire(start), far]),
        (header(1, 1000, none, 0), vec![wire(start), wire(start)]),
        (header(1, u32::MAX, none, 0), vec![wire(start)]),
        (header(1, 0, none, 0), vec![]),
        (
            header(1, 2, PathFlags::NO_PATH, 0),
            vec![wire(start), wire(start)],
        ),
        // Well-formed, but not from robot 1's process: a future generation, and the present.
        (header(1, 3, none, 99), vec![wire(start); 3]),
        (header(1, 1, none, 0), vec![wire(start)]),
    ]
}

/// The malformed and foreign reports.
fn malformed_reports(scenario: &Scenario) -> Vec<RobotReport> {
    let n = scenario.robots.len() as u32;
    let me = own_incarnation();
    let start = WireCell::from_cell(scenario.robots[0].start);
    let off_map = WireCell {
        x: scenario.grid.width() as u16 + 5,
        y: 0,
    };
    vec![
        RobotReport {
            robot: 0,
            ..RobotReport::default()
        },
        RobotReport {
            robot: n + 7,
            ..RobotReport::default()
        },
        RobotReport {
            robot: 1,
            phase: 99,
            cell: start,
            incarnation: me,
            ..RobotReport::default()
        },
        RobotReport {
            robot: 1,
            sim_time_s: f64::NAN,
            cell: start,
            incarnation: me,
            ..RobotReport::default()
        },
        RobotReport {
            robot: 1,
            cell: off_map,
            incarnation: me,
            ..RobotReport::default()
        },
        // Robot 1 "arrived and far along", with wheels that would throw it at a wall.
        RobotReport {
            robot: 1,
            phase: Phase::Arrived as u32,
            step_reached: 10_000,
            heartbeat: u64::MAX,
            cell: start,
            incarnation: me,
            generation: 1_000,
            flags: ReportFlags::WHEELS.bits(),
            left_rad_s: 1000.0,
            right_rad_s: -1000.0,
            ..RobotReport::default()
        },
    ]
}
