//! `fleet-robot`: one robot of a run. Joins the run's bus, plans when the paths of every robot
//! above it have arrived, publishes its own, and drives its body in `fleet-sim`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use fleet::cli::plan::PlanningArgs;
use fleet::runtime::robot::{run, RobotOptions};
use fleet::runtime::RuntimeError;

#[derive(Parser)]
#[command(name = "fleet-robot", version, about = "One robot of a fleet run")]
struct Args {
    /// The run's name: every process of one run is started with the same one.
    #[arg(long)]
    run: String,
    /// The scenario (.toml); without one, the embedded maze1.
    #[arg(long)]
    config: Option<PathBuf>,
    /// This robot's id (1-based, scenario order).
    #[arg(long)]
    id: usize,
    /// Plan only once the simulator has heard every robot (for benchmarks that start all
    /// robots first and time the planning chain from one moment).
    #[arg(long)]
    wait_for_sim: bool,
    #[command(flatten)]
    planning: PlanningArgs,
}

fn run_robot(args: Args) -> Result<ExitCode, (usize, RuntimeError)> {
    let options = RobotOptions {
        run: args.run,
        config: args.config,
        id: args.id,
        settings: args.planning.settings(),
        wait_for_sim: args.wait_for_sim,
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
            fleet::output::eprint_line(&format!("fleet-robot {id}: {e}"));
            ExitCode::from(e.exit_code())
        }
    }
}
