//! `fleet-rogue`: a fault-injection tool that joins a run's bus and carries out one attack on
//! it (the catalogue is [`fleet::rogue`]), to show that no receiver is fooled.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;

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
    /// Where the run folders are; default /tmp/fleet-runs.
    #[arg(long, value_name = "DIR", env = "FLEET_RUN_DIR")]
    run_dir: Option<PathBuf>,
    /// The run's scenario (.toml); without one, the embedded maze1.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Keep sending for this many wall seconds.
    #[arg(long, default_value_t = 3.0)]
    seconds: f64,
    /// What to send (see `fleet::rogue`); `squat` takes the run's name before the run.
    #[arg(long, value_enum, default_value = "malformed")]
    attack: fleet::rogue::Attack,
}

fn main() -> ExitCode {
    fleet::cli::init_logging();
    let args = match fleet::cli::parse_args::<Args>("fleet-rogue") {
        Ok(args) => args,
        Err(code) => return code,
    };
    let sent = fleet::runtime::load_scenario(args.config.as_deref())
        .map_err(fleet::runtime::RuntimeError::from)
        .and_then(|s| {
            fleet::rogue::attack(
                &args.run,
                args.run_dir.as_deref(),
                &s,
                args.attack,
                args.seconds,
            )
        });
    match sent {
        Ok(outcome) => {
            eprintln!("fleet-rogue: {outcome}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            fleet::output::eprint_line(&format!(
                "fleet-rogue: {}",
                fleet::runtime::error_chain(&e)
            ));
            ExitCode::from(e.exit_code())
        }
    }
}
