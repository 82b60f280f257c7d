//! One robot through the control law, without processes or a bus: plan its cells, then
//! close the loop in one thread. The plan follower slides a target along the cells on the
//! plan's schedule, the waypoint tracker (heading PID, forward speed from the distance)
//! turns it into wheel speeds, and the simulated world moves the differential-drive body.
//!
//!     cargo run --example drive_one_robot

use std::path::Path;

use fleet::control::{cell_containing, PlanFollower, TrackerSettings, WaypointTracker};
use fleet::map;
use fleet::plan::{self, Instance, PlanSettings, Workspace};
use fleet::sim::{SimSettings, World};

/// An L-shaped corridor: the robot drives right, then down.
const SCENARIO: &str = r#"
name = "corner"
[map]
rows = """
@@@@@@
@....@
@@@@.@
@@@@.@
@@@@@@
"""
[[robots]]
start = [1, 1]
goal = [4, 3]
"#;

/// 50 Hz control, as a robot process runs it.
const CONTROL_PERIOD_S: f64 = 0.02;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let scenario = map::parse_scenario(SCENARIO, "corner.toml", Path::new("."))?;
    let tasks = scenario.tasks();
    let grid = &scenario.grid;
    let solution = plan::plan(
        &Instance::new(grid, &tasks),
        &PlanSettings::default(),
        &[0],
        &mut Workspace::new(),
        &mut || true,
    );
    let cells: Vec<_> = solution.paths[0].iter().map(|&i| grid.cell(i)).collect();
    println!("plan: {} steps of {} s", cells.len() - 1, scenario.step_s);

    let mut world = World::new(&scenario, SimSettings::default())?;
    let mut follower = PlanFollower::new(cells, 0.0, scenario.step_s, scenario.cell_m)?;
    let settings = TrackerSettings::default();
    let mut tracker = WaypointTracker::new(&scenario.body, &scenario.controller, settings);
    let deadline_s = 3.0 * follower.scheduled_s(follower.cells().len());
    while !(follower.is_finished(world.time_s()) && tracker.is_at_target()) {
        if world.time_s() > deadline_s {
            return Err("the robot did not settle on its goal in time".into());
        }
        let pose = world.poses()[0];
        // `true`: no other robot to wait for (the runtime asks the action dependencies).
        let target = follower.target(world.time_s(), true);
        let wheels = tracker.command_target(pose, target, CONTROL_PERIOD_S);
        world.set_wheels(0, wheels, world.time_s())?;
        for event in world.step(CONTROL_PERIOD_S) {
            println!("{:.2} s: {:?}", event.time_s, event.kind);
        }
        if world.tick() % 25 == 0 {
            let (x, y) = (pose.x_m(), pose.y_m());
            println!(
                "{:5.2} s  x {x:.2} m  y {y:.2} m  heading {:6.1}°  plan step {}",
                world.time_s(),
                pose.heading_rad().to_degrees(),
                follower.step()
            );
        }
    }
    let cell = cell_containing(world.poses()[0].position_m(), scenario.cell_m)
        .map_or("off the map".to_string(), |c| c.to_string());
    println!(
        "settled at {:.2} s on cell {cell} (goal {}), {} collisions",
        world.time_s(),
        tasks[0].goal,
        world.collisions()
    );
    Ok(())
}
