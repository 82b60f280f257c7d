//! `fleet`: plan, validate and benchmark multi-robot paths (and run fleets, see `fleet up`).

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use fleet::cli::{self, CliError};

#[derive(Parser)]
#[command(
    name = "fleet",
    version,
    about = "Collision-free paths for many mobile robots"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Plan a scenario (.toml) or a MovingAI instance and write the solution.
    Plan(cli::plan::PlanArgs),
    /// Check a solution with the independent checker.
    Validate(cli::validate::ValidateArgs),
    /// Run the planner benchmark suite and print the README table.
    Bench(cli::bench::BenchArgs),
    /// Draw a solution or a run trace: map or space-time figure (SVG/PNG), HTML replay.
    Render(cli::render::RenderArgs),
    /// Run the fleet: the simulator and one process per robot, until all arrive.
    Up(cli::up::UpArgs),
}

fn run(cli: Cli) -> Result<ExitCode, CliError> {
    let code = match cli.command {
        Command::Plan(args) => cli::plan::run(&args),
        Command::Validate(args) => cli::validate::run(&args),
        Command::Bench(args) => cli::bench::run(&args),
        Command::Render(args) => cli::render::run(&args),
        Command::Up(args) => cli::up::run(&args),
    }?;
    Ok(ExitCode::from(code))
}

fn main() -> ExitCode {
    cli::init_logging();
    match cli::parse_args::<Cli>("fleet").map(run) {
        Ok(Ok(code)) | Err(code) => code,
        Ok(Err(e)) => {
            let line = match &e {
                CliError::Run(e) => fleet::runtime::failure_line(e),
                e => e.to_string(),
            };
            fleet::output::eprint_line(&format!("fleet: {line}"));
            ExitCode::from(e.exit_code())
        }
    }
}
