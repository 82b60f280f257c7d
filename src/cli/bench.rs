//! `fleet bench`: the planner's benchmark suite on MovingAI instances, in one process, printed
//! as the Markdown table the README shows. Every plan is also run through the checker, so a
//! fast but wrong plan shows up as such.

use std::path::PathBuf;
use std::time::Duration;

use clap::Args;

use crate::plan::{PlanSettings, Planner, Separation};

use super::plan::{plan_loaded, MethodArg, OrderArg};
use super::validate::validate;
use super::{CliError, LoadedInstance, EXIT_FAILURE, EXIT_OK};

#[derive(Debug, Clone, Args)]
pub struct BenchArgs {
    /// Folder with maps/ and scen/ (MovingAI).
    #[arg(long, default_value = "../shared/benchmarks")]
    pub benchmarks: PathBuf,
    /// Runs per case; the table shows the median time.
    #[arg(long, default_value_t = 5)]
    pub repeat: usize,
    /// Only cases whose name contains this text.
    #[arg(long)]
    pub only: Option<String>,
}

struct Case {
    map: &'static str,
    agents: usize,
    settings: PlanSettings,
    order: OrderArg,
    method: MethodArg,
    time_limit: Option<Duration>,
    /// What the README promises for this case.
    target: &'static str,
}

fn cases() -> Vec<Case> {
    let default = PlanSettings::default();
    let restarts = PlanSettings {
        restarts: 1000,
        ..default
    };
    let astar = PlanSettings {
        planner: Planner::Astar,
        ..default
    };
    let seed = PlanSettings {
        separation: Separation::Seed,
        ..default
    };
    // Robots with busy goals last, and the RPP start rule: the configuration that solves
    // most; with promotions 0 it trades a few robots for fewer repair rounds.
    let ordered = PlanSettings {
        rpp: true,
        ..default
    };
    let ordered_fast = PlanSettings {
        promotions: 0,
        ..ordered
    };
    let c = |map, agents, settings, time_limit: Option<f64>, target| Case {
        map,
        agents,
        settings,
        order: OrderArg::Given,
        method: MethodArg::Prioritized,
        time_limit: time_limit.map(Duration::from_secs_f64),
        target,
    };
    let by_traffic = |case: Case| Case {
        order: OrderArg::GoalTraffic,
        ..case
    };
    let by_lacam = |case: Case| Case {
        method: MethodArg::Lacam,
        ..case
    };
    vec![
        c("random-32-32-10", 50, default, None, "all 50 solved"),
        c("random-32-32-10", 50, astar, None, "(A* reference)"),
        c("random-32-32-10", 50, seed, None, "(seed separation)"),
        c("random-32-32-10", 100, default, None, "< 5 ms"),
        c(
            "random-32-32-10",
            400,
            default,
            None,
            ">= 390 solved, < 100 ms",
        ),
        by_traffic(c(
            "random-32-32-10",
            400,
            ordered_fast,
            None,
            ">= 390 solved, < 100 ms",
        )),
        by_traffic(c("random-32-32-10", 400, ordered, None, "400 solved")),
        by_lacam(c("random-32-32-10", 400, default, None, "400 solved")),
        by_traffic(c(
            "random-32-32-10",
            400,
            restarts,
            Some(30.0),
            "400 solved",
        )),
        c(
            "warehouse-10-20-10-2-1",
            400,
            default,
            None,
            ">= 397 solved, < 300 ms",
        ),
        c(
            "warehouse-10-20-10-2-1",
            1000,
            default,
            None,
            "all solved, < 2 s",
        ),
        by_traffic(c(
            "warehouse-10-20-10-2-1",
            1000,
            ordered_fast,
            None,
            "all solved, < 2 s",
        )),
        by_lacam(c(
            "warehouse-10-20-10-2-1",
            1000,
            default,
            None,
            "all solved, < 2 s",
        )),
        c("den520d", 1000, default, None, "< 3 s"),
        by_lacam(c("den520d", 1000, default, None, "< 3 s")),
    ]
}

pub fn run(args: &BenchArgs) -> Result<u8, CliError> {
    if args.repeat == 0 {
        return Err(CliError::Usage("--repeat must be at least 1".to_string()));
    }
    println!("| instance | N | planner | solved | SOC/LB | makespan | time (median) | expansions/agent (LaCAM: configurations) | valid | target |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let mut all_valid = true;
    for case in cases() {
        let label = format!(
            "{} {} {}{}{}",
            case.map,
            case.agents,
            match case.method {
                MethodArg::Prioritized => case.settings.planner.name(),
                MethodArg::Lacam => "lacam",
            },
            if case.order == OrderArg::GoalTraffic {
                " goal-traffic"
            } else {
                ""
            },
            if case.settings.restarts > 0 {
                " restarts"
            } else {
                ""
            }
        );
        if args.only.as_deref().is_some_and(|o| !label.contains(o)) {
            continue;
        }
        let map = args
            .benchmarks
            .join("maps")
            .join(format!("{}.map", case.map));
        let scen = args
            .benchmarks
            .join("scen")
            .join(format!("{}-random-1.scen", case.map));
        let loaded = LoadedInstance::from_movingai(&map, &scen, Some(case.agents))?;
        let mut times = Vec::new();
        let mut last = None;
        for _ in 0..args.repeat {
            let request = super::plan::Request {
                order: case.order,
                method: case.method,
                time_limit: case.time_limit,
                improve: super::plan::Improve::No,
                neighbourhood: crate::plan::DEFAULT_NEIGHBOURHOOD,
                guide: false,
            };
            let planned = plan_loaded(&loaded, &case.settings, &request);
            times.push(planned.elapsed);
            last = Some(planned);
        }
        let planned = last.expect("at least one run");
        times.sort();
        let median = times[times.len() / 2];
        let problems = validate(&loaded, &planned.file, case.settings.separation);
        all_valid &= problems.is_empty();
        let mut flags = planned.planner.to_string();
        if case.settings.separation == Separation::Seed {
            flags.push_str(", seed");
        }
        if case.order == OrderArg::GoalTraffic {
            flags.push_str(", goal-traffic order");
        }
        if case.settings.rpp {
            flags.push_str(", rpp");
        }
        if case.settings.promotions != PlanSettings::default().promotions {
            flags.push_str(&format!(", promotions {}", case.settings.promotions));
        }
        if case.settings.restarts > 0 {
            flags.push_str(&format!(", {} orders", planned.solution.orders_tried));
        }
        let ratio = planned.file.soc as f64 / planned.solved_lb.max(1) as f64;
        let work = match planned.planner {
            "lacam" => planned.solution.expansions.to_string(),
            _ => format!(
                "{:.0}",
                planned.solution.expansions as f64 / case.agents as f64
            ),
        };
        println!(
            "| {}-random-1 | {} | {} | {}/{} | {:.3} | {} | {} | {} | {} | {} |",
            case.map,
            case.agents,
            flags,
            planned.file.solved,
            case.agents,
            ratio,
            planned.file.makespan,
            format_duration(median),
            work,
            if problems.is_empty() { "yes" } else { "NO" },
            case.target,
        );
    }
    Ok(if all_valid { EXIT_OK } else { EXIT_FAILURE })
}

fn format_duration(d: Duration) -> String {
    let ms = d.as_secs_f64() * 1e3;
    if ms < 10.0 {
        format!("{ms:.2} ms")
    } else if ms < 1000.0 {
        format!("{ms:.0} ms")
    } else {
        format!("{:.2} s", ms / 1e3)
    }
}
