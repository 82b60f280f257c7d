//! `fleet-robot`: one robot of a run. Joins the run's bus, plans when the simulator rings its
//! turn (the schedule then holds the paths of every robot above it), publishes its path, and
//! drives its body in `fleet-sim`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use fleet::runtime::robot::{run, RobotOptions};
use fleet::runtime::RuntimeError;

#[derive(Parser)]
#[command(name = "fleet-robot", version, about = "One robot of a fleet run")]
struct Args {
    /// The run's name: every process of one run is started with the same one.
    #[arg(long)]
    run: String,
    /// Where the run folders are; default /tmp/fleet-runs.
    #[arg(long, value_name = "DIR", env = "FLEET_RUN_DIR")]
    run_dir: Option<PathBuf>,
    /// The scenario (.toml); without one, the embedded maze1.
    #[arg(long)]
    config: Option<PathBuf>,
    /// This robot's id (1-based, scenario order).
    #[arg(long)]
    id: usize,
    /// Fault injection for tests and drills: `ID:SECS` makes robot ID hold off its turn to
    /// plan for SECS wall seconds after it starts (it is alive and heard, just slow).
    #[arg(long, value_name = "ID:SECS", env = "FLEET_FAULT_DELAY_PLANNING", value_parser = fleet::cli::parse_robot_seconds)]
    fault_hold_turn: Option<(usize, f64)>,
}

fn run_robot(args: Args) -> Result<ExitCode, (usize, RuntimeError)> {
    fleet::runtime::limits::explain_bus_errors(&format!("fleet-robot {}", args.id));
    let options = RobotOptions {
        run: args.run,
        run_dir: args.run_dir,
        config: args.config,
        id: args.id,
        hold_turn: args
            .fault_hold_turn
            .filter(|(id, _)| *id == args.id)
            .map(|(_, secs)| std::time::Duration::from_secs_f64(secs)),
    };
    run(&options)
        .map(ExitCode::from)
        .map_err(|e| (options.id, e))
}

fn main() -> ExitCode {
    fleet::cli::init_logging();
    match fleet::cli::parse_args::<Args>("fleet-robot").map(run_robot) {
        Ok(Ok(code)) | Err(code) => code,
        Ok(Err((id, e))) => {
            let line = fleet::runtime::failure_line(&e);
            fleet::output::eprint_line(&format!("fleet-robot {id}: {line}"));
            ExitCode::from(e.exit_code())
        }
    }
}
