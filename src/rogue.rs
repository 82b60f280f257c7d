//! The attack catalogue of `fleet-rogue`, next to the protocol it attacks: what a buggy or
//! hostile process on the same host could send into a run, to show that every receiver
//! rejects it. Robot ids out of range, cells off the map or on walls, jumps, lengths that
//! do not match, no-path records with several cells, impossible phases, NaN times and wheel
//! speeds, well-formed messages for a robot it does not drive, and world and schedule samples
//! from a second publisher.
//!
//! (A process that can write the run's shared memory directly is beyond what any receiver
//! can defend against; see DESIGN.md, trust.)

use std::path::Path;
use std::time::{Duration, Instant};

use crate::bus::{Bus, Ipc, Role};
use crate::map::{Cell, Scenario};
use crate::protocol::{
    own_incarnation, PathFlags, PathHeader, Phase, ReportFlags, RobotFlags, RobotReport,
    RobotState, RunShape, WireCell, WorldFlags, WorldHeader,
};
use crate::runtime::{enter_run, RuntimeError};

/// The malformed and foreign paths, for robot 1 mostly.
fn path_attacks(scenario: &Scenario) -> Vec<(PathHeader, Vec<WireCell>)> {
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
fn report_attacks(scenario: &Scenario) -> Vec<RobotReport> {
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

/// Joins the run `run` (under `run_dir`) of `scenario` and sends every attack in turn for
/// `seconds`; returns how many messages went out.
pub fn attack(
    run: &str,
    run_dir: Option<&Path>,
    scenario: &Scenario,
    seconds: f64,
) -> Result<usize, RuntimeError> {
    let (_ns, config) = enter_run(run, run_dir)?;
    let n = scenario.robots.len();
    let shape = RunShape::new(n, &scenario.grid);
    let bus = Bus::<Ipc>::join(&config, "rogue", shape, Role::Watcher)?;
    let paths = bus.path_outlet()?;
    let reports = bus.report_outlet()?;
    let world = bus.world_outlet()?;
    let path_attacks = path_attacks(scenario);
    let report_attacks = report_attacks(scenario);
    let lost_everyone = vec![
        RobotState {
            flags: RobotFlags::LOST.bits(),
            ..RobotState::default()
        };
        n
    ];
    let fake_world = WorldHeader {
        sim_time_s: 1e6,
        tick: u64::MAX,
        robots: n as u32,
        flags: (WorldFlags::CLOCK_RUNNING | WorldFlags::RUN_OVER).bits(),
        generation: 1_000,
        ..WorldHeader::default()
    };
    let nan_world = vec![
        RobotState {
            x_m: f64::NAN,
            ..RobotState::default()
        };
        n
    ];
    let short_world = WorldHeader {
        robots: n as u32 + 1,
        ..fake_world
    };
    let deadline = Instant::now() + Duration::from_secs_f64(seconds.max(0.0));
    let mut sent = 0;
    // One attack of each kind per cycle, in turn: a burst of several messages on one service
    // would overflow the receivers' small queues (they keep the newest), so which attacks
    // they saw would depend on the scheduler.
    let mut cycle = 0usize;
    while Instant::now() < deadline {
        let (h, cells) = &path_attacks[cycle % path_attacks.len()];
        // The bus itself refuses slices longer than the limit; everything else goes out.
        sent += usize::from(paths.send_slice(*h, cells).is_ok());
        sent += usize::from(
            reports
                .send(report_attacks[cycle % report_attacks.len()])
                .is_ok(),
        );
        sent += usize::from(match cycle % 3 {
            0 => world.send_slice(fake_world, &lost_everyone).is_ok(),
            1 => world.send_slice(fake_world, &nan_world).is_ok(),
            _ => world
                .send_slice(short_world, &lost_everyone[..n.saturating_sub(1)])
                .is_ok(),
        });
        cycle += 1;
        let _ = paths.update_connections();
        let _ = world.update_connections();
        std::thread::sleep(Duration::from_millis(50));
    }
    Ok(sent)
}
