//! `fleet-rogue`: a fault-injection tool that joins a run's bus and publishes malformed and
//! hostile messages on every service, to show that every receiver rejects them: robot ids
//! out of range or not its own, cells off the map or on walls, jumps, lengths that do not
//! match, no-path records with several cells, old and future epochs, impossible phases,
//! NaN times and wheel speeds, and world samples from a second publisher.
//!
//! It is what a buggy or compromised process on the same host could send. (A process that
//! can write the run's shared memory directly is beyond what any receiver can defend
//! against; see the README's fault model.)

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::Parser;
use fleet::bus::{Bus, Ipc, RunNamespace};
use fleet::map::Cell;
use fleet::protocol::{
    own_incarnation, BodyPose, PathHeader, Phase, RunShape, StatusMessage, WheelCommand, WireCell,
    WorldHeader, BODY_LOST, PATH_NO_PATH, WORLD_CLOCK_RUNNING, WORLD_RUN_OVER,
};

#[derive(Parser)]
#[command(
    name = "fleet-rogue",
    version,
    about = "Publish malformed and hostile messages into a fleet run (fault injection)"
)]
struct Args {
    /// The run to attack.
    #[arg(long)]
    run: String,
    /// The run's scenario (.toml); without one, the embedded maze1.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Keep sending for this many wall seconds.
    #[arg(long, default_value_t = 3.0)]
    seconds: f64,
}

fn main() -> ExitCode {
    fleet::cli::init_logging();
    let args = Args::parse();
    match attack(&args) {
        Ok(sent) => {
            eprintln!("fleet-rogue: sent {sent} hostile messages");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("fleet-rogue: {e}");
            ExitCode::from(1)
        }
    }
}

fn attack(args: &Args) -> Result<usize, String> {
    let scenario =
        fleet::runtime::load_scenario(args.config.as_deref()).map_err(|e| e.to_string())?;
    let ns = RunNamespace::for_run(&args.run).map_err(|e| e.to_string())?;
    let config = ns.enter().map_err(|e| e.to_string())?;
    let n = scenario.robots.len();
    let grid = &scenario.grid;
    let shape = RunShape::new(n, grid);
    let bus = Bus::<Ipc>::join(
        &config,
        "rogue",
        shape,
        fleet::protocol::expired_connections(true, shape),
    )
    .map_err(|e| e.to_string())?;
    let paths = bus.path_outlet().map_err(|e| e.to_string())?;
    let status = bus.status_outlet().map_err(|e| e.to_string())?;
    let wheels = bus.wheels_outlet().map_err(|e| e.to_string())?;
    let world = bus.world_outlet().map_err(|e| e.to_string())?;
    let me = own_incarnation();
    let start = scenario.robots[0].start;
    let wire = |c: Cell| WireCell::from_cell(c);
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
    let header = |robot: u32, len: u32, flags: u32, generation: u32, epoch: u32| PathHeader {
        robot,
        priority: 1,
        epoch,
        len,
        t0_s: 0.0,
        flags,
        generation,
        incarnation: me,
        rejoin_base: 0,
    };
    let path_attacks: Vec<(PathHeader, Vec<WireCell>)> = vec![
        (header(0, 1, 0, 0, 0), vec![wire(start)]),
        (header(n as u32 + 1, 1, 0, 0, 0), vec![wire(start)]),
        (header(1, 2, 0, 0, 0), vec![wire(start), off_map]),
        (header(1, 2, 0, 0, 0), vec![wire(start), wire(wall)]),
        (header(1, 2, 0, 0, 0), vec![wire(start), far]),
        (header(1, 1000, 0, 0, 0), vec![wire(start), wire(start)]),
        (header(1, u32::MAX, 0, 0, 0), vec![wire(start)]),
        (header(1, 0, 0, 0, 0), vec![]),
        (
            header(1, 2, PATH_NO_PATH, 0, 0),
            vec![wire(start), wire(start)],
        ),
        // Well-formed, but not from robot 1's process: a future generation, and the past.
        (header(1, 3, 0, 99, 0), vec![wire(start); 3]),
        (header(1, 1, 0, 0, 0), vec![wire(start)]),
    ];
    let status_attacks = [
        StatusMessage {
            robot: 0,
            ..StatusMessage::default()
        },
        StatusMessage {
            robot: n as u32 + 7,
            ..StatusMessage::default()
        },
        StatusMessage {
            robot: 1,
            phase: 99,
            cell: wire(start),
            incarnation: me,
            ..StatusMessage::default()
        },
        StatusMessage {
            robot: 1,
            sim_time_s: f64::NAN,
            cell: wire(start),
            incarnation: me,
            ..StatusMessage::default()
        },
        StatusMessage {
            robot: 1,
            cell: off_map,
            incarnation: me,
            ..StatusMessage::default()
        },
        // Robot 1 "arrived and far along": would release everyone who waits for it.
        StatusMessage {
            robot: 1,
            phase: Phase::Arrived as u32,
            step_reached: 10_000,
            heartbeat: u64::MAX,
            cell: wire(start),
            incarnation: me,
            generation: 1_000,
            ..StatusMessage::default()
        },
    ];
    let wheel_attacks = [
        WheelCommand {
            robot: n as u32 + 1,
            incarnation: me,
            left_rad_s: 1.0,
            right_rad_s: 1.0,
            sim_time_s: 0.0,
        },
        WheelCommand {
            robot: 1,
            incarnation: me,
            left_rad_s: f64::NAN,
            right_rad_s: 1.0,
            sim_time_s: 0.0,
        },
        WheelCommand {
            robot: 1,
            incarnation: me,
            left_rad_s: 1000.0,
            right_rad_s: -1000.0,
            sim_time_s: 1e9,
        },
    ];
    let lost_everyone = vec![
        BodyPose {
            flags: BODY_LOST,
            ..BodyPose::default()
        };
        n
    ];
    let fake_world = WorldHeader {
        sim_time_s: 1e6,
        tick: u64::MAX,
        robots: n as u32,
        flags: WORLD_CLOCK_RUNNING | WORLD_RUN_OVER,
        generation: 1_000,
        ..WorldHeader::default()
    };
    let nan_world = vec![
        BodyPose {
            x_m: f64::NAN,
            ..BodyPose::default()
        };
        n
    ];
    let short_world = WorldHeader {
        robots: n as u32 + 1,
        ..fake_world
    };
    let deadline = Instant::now() + Duration::from_secs_f64(args.seconds.max(0.0));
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
            status
                .send(status_attacks[cycle % status_attacks.len()])
                .is_ok(),
        );
        sent += usize::from(
            wheels
                .send(wheel_attacks[cycle % wheel_attacks.len()])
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
