//! fleet plans and runs collision-free paths for many mobile robots on a grid.
//!
//! Robots are planned in priority order, each around the space-time paths ("reservations") of
//! the robots above it. The planner is this library and the `fleet plan` command; the
//! decentralized runtime runs one OS process per robot over iceoryx2 shared memory.
//!
//! # Start here
//!
//! The examples are the shortest way in (`cargo run --release --example NAME`):
//!
//! - `plan_movingai`: read a MovingAI map and scenario ([`map`]), plan the first agents with
//!   [`plan::plan`] and check the plan with the independent checker [`plan::check_solution`].
//! - `plan_and_render`: plan a fleet TOML scenario and draw it ([`render`]).
//! - `drive_one_robot`: one robot through the control law without processes: the plan
//!   follower, the waypoint tracker ([`control`]) and the simulated world ([`sim`]).
//! - `robot_on_the_bus`: a robot process of your own on a run's bus
//!   ([`runtime::robot::run`]), beside a `fleet-sim` started by hand.
//!
//! The runtime's protocol, faults and design decisions are in the repository's
//! `docs/PROTOCOL.md`, `docs/FAULTS.md` and `docs/DESIGN.md`.
//!
//! # Layout
//!
//! - [`map`]: grids, MovingAI `.map`/`.scen` files, fleet's TOML scenarios, BFS distances.
//! - [`plan`]: reservation table, SIPP, space-time A*, prioritized planning, LaCAM, the
//!   improvement step, the checker.
//! - [`control`]: the body's parameters, differential-drive kinematics, the heading PID and
//!   the waypoint tracker.
//! - [`sim`]: the simulated world (bodies, walls, scripted obstacles), collisions, the trace.
//! - [`protocol`]: the bytes on the bus: message types, service names and settings, validation.
//! - [`schedule`]: the fleet's reservation schedule, which the simulator hosts and robots plan against.
//! - [`bus`]: the iceoryx2 adapter (run namespace, ports, WaitSets, dead nodes); nothing else imports iceoryx2.
//! - [`robot`]: the robot agent's state machine: reservations, planning, execution.
//! - [`runtime`]: the `fleet-robot` and `fleet-sim` process loops (agent and world on the bus).
//! - [`supervise`]: `fleet up`'s supervisor: spawning, watching, the summary.
//! - [`rogue`]: the attacks `fleet-rogue` makes on a run, to show that each is harmless.
//! - [`solution_file`]: the solution file (JSON contract and Kei18's result.txt).
//! - [`trace`]: the run trace the simulator records and figures and replays read.
//! - [`render`]: map and space-time figures (SVG, PNG) and the self-contained HTML replay.
//! - [`cli`]: the `fleet` subcommands, each a function from parsed arguments to an exit code.
//! - [`output`]: one-line messages on standard error, output paths checked before the work.
//!
//! Layers only import downward, from the top:
//! `cli` → `supervise` → `rogue` → `runtime` → `robot` → `bus` → `schedule` → `protocol` →
//! `render` → `solution_file` → `sim` → `trace` → `control` → `plan` → `map` → `control::params`
//! and `output`.
//! A module may use any below it and none above; [`control::BodyParams`] and
//! [`control::ControllerGains`] sit at the bottom because a scenario (in `map`) carries them,
//! and they import nothing.

pub mod bus;
pub mod cli;
pub mod control;
pub mod map;
pub mod output;
pub mod plan;
pub mod protocol;
pub mod render;
pub mod robot;
pub mod rogue;
pub mod runtime;
pub mod schedule;
pub mod sim;
pub mod solution_file;
pub mod supervise;
pub mod trace;

/// [`output::check_output_file`] with its error as a line of text, for the callers that
/// still take one (cli/plan.rs); it goes once they take [`output::OutputError`].
pub fn check_output_file(path: &std::path::Path) -> Result<(), String> {
    output::check_output_file(path).map_err(|e| e.to_string())
}
