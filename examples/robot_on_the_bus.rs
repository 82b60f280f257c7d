//! A robot process of your own on a run's bus: the simulator hosts the run, and this program
//! drives one robot of it, as `fleet-robot` does. It joins the run's namespace, proves who it
//! is with the run's secret, waits for its turn, plans against the schedule in place, and
//! drives its body until it arrives.
//!
//! In one shell, the simulator of a run named `demo` with maze1's three robots, waiting for
//! them:
//!
//!     cargo build --release --bins
//!     target/release/fleet-sim --run demo --run-dir /tmp/fleet-demo --config configs/maze1.toml
//!
//! and in three more (robots 2 and 3 may be `fleet-robot`s, or this example again):
//!
//!     cargo run --release --example robot_on_the_bus -- demo configs/maze1.toml 1
//!     target/release/fleet-robot --run demo --run-dir /tmp/fleet-demo --config configs/maze1.toml --id 2
//!     target/release/fleet-robot --run demo --run-dir /tmp/fleet-demo --config configs/maze1.toml --id 3
//!
//! Processes started by hand leave the run's folder and its last shared-memory file to whoever
//! started them (`fleet up` removes both): `rm -rf /tmp/fleet-demo /dev/shm/$PREFIX*`, with
//! the prefix from `/tmp/fleet-demo/demo/iceoryx2.toml`, as `scripts/run-by-hand.sh` does.

use std::path::PathBuf;
use std::process::ExitCode;

use fleet::runtime::robot::{run, RobotOptions};
use fleet::runtime::{error_chain, RuntimeError};

fn main() -> ExitCode {
    fleet::cli::init_logging();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [run_name, config, id] = args.as_slice() else {
        eprintln!("usage: robot_on_the_bus RUN CONFIG ID   (see the example's comment)");
        return ExitCode::from(2);
    };
    let Ok(id) = id.parse::<usize>() else {
        eprintln!("robot_on_the_bus: the robot id must be a whole number, not `{id}`");
        return ExitCode::from(2);
    };
    let options = RobotOptions {
        run: run_name.clone(),
        run_dir: Some(PathBuf::from("/tmp/fleet-demo")),
        config: Some(PathBuf::from(config)),
        id,
        hold_turn: None,
    };
    // 0 once the body stands on its goal (or the robot has no path and said so), 1 if it
    // failed; errors (no such run, a bad config) are one line.
    match run(&options) {
        Ok(code) => {
            println!("robot {id}: done, exit {code}");
            ExitCode::from(code)
        }
        Err(e) => {
            let e: RuntimeError = e;
            eprintln!("robot_on_the_bus: {}", error_chain(&e));
            ExitCode::from(e.exit_code())
        }
    }
}
