//! `fleet bench`: the planner's benchmark suites on MovingAI instances, in one process,
//! printed as Markdown tables. Every plan is run through the checker, so a fast but wrong
//! plan shows up as such.
//!
//! - `--suite planner` (the default): fleet's configurations, one row each, with the target
//!   the README promises.
//! - `--suite lacam3`: fleet beside LaCAM3 (Kei18/lacam3, `--no-star`, one thread) on the
//!   same instances. With `--lacam3 BIN` it runs LaCAM3 too, in turn with fleet on each
//!   instance (so that both see the same load on a shared machine), checks LaCAM3's plans
//!   with the same checker, and `--save FILE` keeps every figure; `--lacam3-results FILE`
//!   takes LaCAM3's figures from such a file instead. fleet's time budget on an instance is
//!   a third of LaCAM3's median time there. docs/BENCHMARKS-PLANNING.md has the recipe.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use clap::{Args, ValueEnum};
use serde::{Deserialize, Serialize};

use crate::map::Cell;
use crate::plan::{check_solution, PlanSettings, Planner, Separation};

use super::plan::{plan_loaded, Improve, MethodArg, OrderArg, Planned, Request};
use super::validate::validate;
use super::{CliError, LoadedInstance, EXIT_FAILURE, EXIT_OK};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SuiteArg {
    /// fleet's configurations and the README's targets.
    Planner,
    /// fleet beside LaCAM3 on the instances of issue 22.
    Lacam3,
}

#[derive(Debug, Clone, Args)]
pub struct BenchArgs {
    /// Folder with maps/ and scen/ (MovingAI).
    #[arg(long, default_value = "../shared/benchmarks")]
    pub benchmarks: PathBuf,
    /// Runs per case; the tables show medians.
    #[arg(long, default_value_t = 5)]
    pub repeat: usize,
    /// Only cases whose name contains this text.
    #[arg(long)]
    pub only: Option<String>,
    #[arg(long, value_enum, default_value = "planner")]
    pub suite: SuiteArg,
    /// `--suite lacam3`: the LaCAM3 binary (`build/main` of Kei18/lacam3), run in turn with
    /// fleet.
    #[arg(long, value_name = "BIN", conflicts_with = "lacam3_results")]
    pub lacam3: Option<PathBuf>,
    /// `--suite lacam3`: LaCAM3's figures from a file that `--save` wrote.
    #[arg(long, value_name = "FILE")]
    pub lacam3_results: Option<PathBuf>,
    /// `--suite lacam3`: write every measured figure (both planners) to this JSON file.
    #[arg(long, value_name = "FILE")]
    pub save: Option<PathBuf>,
}

pub fn run(args: &BenchArgs) -> Result<u8, CliError> {
    if args.repeat == 0 {
        return Err(CliError::Usage("--repeat must be at least 1".to_string()));
    }
    if let Some(path) = &args.save {
        crate::check_output_file(path).map_err(CliError::Usage)?;
    }
    match args.suite {
        SuiteArg::Planner => run_planner_suite(args),
        SuiteArg::Lacam3 => run_lacam3_suite(args),
    }
}

fn load(benchmarks: &Path, map: &str, agents: usize) -> Result<LoadedInstance, CliError> {
    let map_path = benchmarks.join("maps").join(format!("{map}.map"));
    let scen = benchmarks.join("scen").join(format!("{map}-random-1.scen"));
    LoadedInstance::from_movingai(&map_path, &scen, Some(agents))
}

fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

fn format_ms(ms: f64) -> String {
    if ms < 10.0 {
        format!("{ms:.2} ms")
    } else if ms < 1000.0 {
        format!("{ms:.0} ms")
    } else {
        format!("{:.2} s", ms / 1e3)
    }
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

// ----- the planner suite -----

struct Case {
    map: &'static str,
    agents: usize,
    settings: PlanSettings,
    order: OrderArg,
    method: MethodArg,
    time_limit: Option<f64>,
    improve: Improve,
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
        time_limit,
        improve: Improve::No,
        target,
    };
    let by_traffic = |case: Case| Case {
        order: OrderArg::GoalTraffic,
        ..case
    };
    // LaCAM's first plan, as it always was: no guide paths (see the lacam3 suite for those),
    // no improvement.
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
        by_lacam(c("room-32-32-4", 341, default, None, "341 solved, < 1 s")),
    ]
}

fn run_planner_suite(args: &BenchArgs) -> Result<u8, CliError> {
    println!("| instance | N | planner | solved | SOC/LB | makespan | time (median) | expansions/agent (LaCAM: configurations) | valid | target |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let mut all_valid = true;
    for case in cases() {
        let method = match case.method {
            MethodArg::Prioritized => case.settings.planner.name(),
            MethodArg::Lacam => "lacam",
            MethodArg::Auto => "auto",
        };
        let label = format!(
            "{} {} {method}{}{}",
            case.map,
            case.agents,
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
        let loaded = load(&args.benchmarks, case.map, case.agents)?;
        let request = Request {
            order: case.order,
            method: case.method,
            time_limit: case.time_limit.map(Duration::from_secs_f64),
            improve: case.improve,
            neighbourhood: crate::plan::DEFAULT_NEIGHBOURHOOD,
            guide: false,
        };
        let mut times = Vec::new();
        let mut last = None;
        for _ in 0..args.repeat {
            let planned = plan_loaded(&loaded, &case.settings, &request);
            times.push(ms(planned.elapsed));
            last = Some(planned);
        }
        let planned = last.expect("at least one run");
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
        if let Some(r) = planned.lacam.filter(|r| r.attempts > 1) {
            flags.push_str(&format!(", {} attempts", r.attempts));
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
            format_ms(median(&mut times)),
            work,
            if problems.is_empty() { "yes" } else { "NO" },
            case.target,
        );
    }
    Ok(if all_valid { EXIT_OK } else { EXIT_FAILURE })
}

// ----- fleet beside LaCAM3 -----

/// The instances of the comparison: issue 22's table, and room-32-32-4 and maze-32-32-2 at
/// 100 robots.
const VERSUS: [(&str, usize); 9] = [
    ("random-32-32-10", 100),
    ("random-32-32-10", 400),
    ("warehouse-10-20-10-2-1", 400),
    ("warehouse-10-20-10-2-1", 1000),
    ("den520d", 1000),
    ("Berlin_1_256", 1000),
    ("room-32-32-4", 341),
    ("room-32-32-4", 100),
    ("maze-32-32-2", 100),
];

/// LaCAM3's flags: its first solution (`--no-star`) on one thread (`--no-multi-thread`),
/// seed 0, and a time limit far above what it needs, so that its space-utilisation step
/// (given half the limit) is never cut short.
const LACAM3_FLAGS: [&str; 8] = [
    "--no-star",
    "--no-multi-thread",
    "-s",
    "0",
    "-t",
    "600",
    "-v",
    "0",
];

/// What fleet runs in the comparison: `--method auto` (shortest-first prioritized planning,
/// or guided LaCAM when that fails for more than 1 % of the robots), improved until the
/// budget.
fn versus_request(time_limit: Option<Duration>) -> Request {
    Request {
        order: OrderArg::ShortestFirst,
        method: MethodArg::Auto,
        time_limit,
        improve: match time_limit {
            Some(_) => Improve::UntilTimeLimit,
            None => Improve::No,
        },
        neighbourhood: crate::plan::DEFAULT_NEIGHBOURHOOD,
        guide: true,
    }
}

/// Every figure of one instance of the comparison.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct VersusRecord {
    pub map: String,
    pub agents: usize,
    pub soc_lb: u64,
    pub lacam3: Lacam3Record,
    /// Absent in a file of LaCAM3's figures alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fleet: Option<FleetRecord>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Lacam3Record {
    /// LaCAM3's own `comp_time` of every run.
    pub times_ms: Vec<f64>,
    pub soc: u64,
    pub solved: bool,
    /// Whether every run's plan passed fleet's checker and its SOC matched LaCAM3's claim.
    pub valid: bool,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FleetRecord {
    /// How the first plan was made ("sipp" or "lacam").
    pub first_planner: String,
    pub first_times_ms: Vec<f64>,
    pub first_soc: u64,
    pub first_solved: usize,
    /// The time budget: a third of LaCAM3's median time.
    pub budget_ms: f64,
    /// Per run with the budget: the plan's sum of costs and solved robots at the end.
    pub budget_soc: Vec<u64>,
    pub budget_solved: Vec<usize>,
    /// Per run: when the plan first solved every robot at LaCAM3's sum of costs or less.
    pub to_lacam3_soc_ms: Vec<Option<f64>>,
    /// Whether every plan passed the checker.
    pub valid: bool,
}

/// The file `--save` writes.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct VersusFile {
    /// How LaCAM3 was run, and on what.
    pub lacam3_flags: String,
    pub repeat: usize,
    pub instances: Vec<VersusRecord>,
}

fn run_lacam3_suite(args: &BenchArgs) -> Result<u8, CliError> {
    let saved: Option<VersusFile> = match &args.lacam3_results {
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|source| CliError::Unreadable {
                path: path.clone(),
                source,
            })?;
            Some(
                serde_json::from_str(&text).map_err(|source| CliError::NotBenchResults {
                    path: path.clone(),
                    line: source.line(),
                    source,
                })?,
            )
        }
        None => None,
    };
    if saved.is_none() && args.lacam3.is_none() {
        return Err(CliError::Usage(
            "--suite lacam3 needs --lacam3 BIN (run LaCAM3) or --lacam3-results FILE".to_string(),
        ));
    }
    let scratch = std::env::temp_dir().join(format!("fleet-bench-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).map_err(|source| CliError::Write {
        path: scratch.clone(),
        source,
    })?;
    println!("| instance | N | LaCAM3 time | LaCAM3 SOC/LB | fleet first plan | fleet budget (⅓ LaCAM3) | fleet SOC/LB at budget | fleet to LaCAM3's SOC | valid | SOC ≤ LaCAM3 within ⅓ of its time |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let mut records = Vec::new();
    let mut all_valid = true;
    for (map, agents) in VERSUS {
        if args
            .only
            .as_deref()
            .is_some_and(|o| !format!("{map} {agents}").contains(o))
        {
            continue;
        }
        let loaded = load(&args.benchmarks, map, agents)?;
        let mut record = match &saved {
            Some(file) => file
                .instances
                .iter()
                .find(|r| r.map == map && r.agents == agents)
                .cloned()
                .ok_or_else(|| CliError::NoBaselineFigures {
                    path: args.lacam3_results.clone().unwrap_or_default(),
                    map: map.to_string(),
                    agents,
                })?,
            None => VersusRecord {
                map: map.to_string(),
                agents,
                soc_lb: 0,
                lacam3: Lacam3Record {
                    times_ms: Vec::new(),
                    soc: 0,
                    solved: true,
                    valid: true,
                },
                fleet: None,
            },
        };
        let mut fleet = FleetRecord {
            first_planner: String::new(),
            first_times_ms: Vec::new(),
            first_soc: 0,
            first_solved: 0,
            budget_ms: 0.0,
            budget_soc: Vec::new(),
            budget_solved: Vec::new(),
            to_lacam3_soc_ms: Vec::new(),
            valid: true,
        };
        let settings = PlanSettings::default();
        for run in 0..args.repeat {
            // In turn: LaCAM3, fleet's first plan, fleet with the budget.
            if let Some(bin) = &args.lacam3 {
                let out = scratch.join(format!("{map}-{agents}-{run}.txt"));
                let lacam3 = run_lacam3(bin, &args.benchmarks, map, agents, &out, &loaded)?;
                record.lacam3.times_ms.push(lacam3.ms);
                record.lacam3.soc = lacam3.soc;
                record.lacam3.solved &= lacam3.solved;
                record.lacam3.valid &= lacam3.valid;
            }
            let first = plan_loaded(&loaded, &settings, &versus_request(None));
            fleet.valid &= validate(&loaded, &first.file, Separation::VertexEdge).is_empty();
            fleet.first_times_ms.push(ms(first.elapsed));
            fleet.first_soc = first.file.soc;
            fleet.first_solved = first.file.solved;
            fleet.first_planner = first.planner.to_string();
            record.soc_lb = first.file.soc_lb;
            let budget = median(&mut record.lacam3.times_ms.clone()) / 3.0;
            fleet.budget_ms = budget;
            let planned = plan_loaded(
                &loaded,
                &settings,
                &versus_request(Some(Duration::from_secs_f64(budget / 1e3))),
            );
            fleet.valid &= validate(&loaded, &planned.file, Separation::VertexEdge).is_empty();
            fleet.budget_soc.push(planned.file.soc);
            fleet.budget_solved.push(planned.file.solved);
            fleet
                .to_lacam3_soc_ms
                .push(time_to(&planned, record.lacam3.soc, agents));
        }
        all_valid &= fleet.valid && record.lacam3.valid;
        print_versus_row(&record, &fleet);
        record.fleet = Some(fleet);
        records.push(record);
    }
    let _ = std::fs::remove_dir_all(&scratch);
    if let Some(path) = &args.save {
        let file = VersusFile {
            lacam3_flags: LACAM3_FLAGS.join(" "),
            repeat: args.repeat,
            instances: records,
        };
        let text = serde_json::to_string_pretty(&file).expect("figures serialize") + "\n";
        super::write_output(path, &text)?;
    }
    Ok(if all_valid { EXIT_OK } else { EXIT_FAILURE })
}

/// When `planned` first had every robot solved at `soc` or less.
fn time_to(planned: &Planned, soc: u64, agents: usize) -> Option<f64> {
    planned
        .curve
        .iter()
        .find(|&&(_, s, solved)| solved == agents && s <= soc)
        .map(|&(t, _, _)| ms(t))
}

fn print_versus_row(record: &VersusRecord, fleet: &FleetRecord) {
    let lb = record.soc_lb.max(1) as f64;
    let lacam3_ms = median(&mut record.lacam3.times_ms.clone());
    let mut socs: Vec<f64> = fleet.budget_soc.iter().map(|&s| s as f64).collect();
    let soc = median(&mut socs);
    let all_solved = fleet.budget_solved.iter().all(|&s| s == record.agents);
    let reached: Vec<f64> = fleet.to_lacam3_soc_ms.iter().flatten().copied().collect();
    let to_target = if reached.len() == fleet.to_lacam3_soc_ms.len() {
        format_ms(median(&mut reached.clone()))
    } else {
        format!(
            "not reached in {} of {} runs",
            fleet.to_lacam3_soc_ms.len() - reached.len(),
            fleet.to_lacam3_soc_ms.len()
        )
    };
    let first = format!(
        "{} in {}, {}",
        fleet.first_planner,
        format_ms(median(&mut fleet.first_times_ms.clone())),
        if fleet.first_solved == record.agents {
            format!("{:.3}", fleet.first_soc as f64 / lb)
        } else {
            format!("{}/{} solved", fleet.first_solved, record.agents)
        }
    );
    let met = all_solved && record.lacam3.solved && soc <= record.lacam3.soc as f64;
    println!(
        "| {}-random-1 | {} | {} | {:.3} | {} | {} | {} | {} | {} | {} |",
        record.map,
        record.agents,
        format_ms(lacam3_ms),
        record.lacam3.soc as f64 / lb,
        first,
        format_ms(fleet.budget_ms),
        if all_solved {
            format!("{:.3}", soc / lb)
        } else {
            "not all solved".to_string()
        },
        to_target,
        match (record.lacam3.valid, fleet.valid) {
            (true, true) => "yes",
            (false, _) => "LaCAM3: NO",
            _ => "fleet: NO",
        },
        if met {
            "yes".to_string()
        } else {
            format!(
                "no: {:+.1} %",
                (soc / record.lacam3.soc as f64 - 1.0) * 100.0
            )
        },
    );
}

/// One LaCAM3 run and what fleet's checker says of its plan.
struct Lacam3Run {
    ms: f64,
    soc: u64,
    solved: bool,
    valid: bool,
}

fn run_lacam3(
    bin: &Path,
    benchmarks: &Path,
    map: &str,
    agents: usize,
    out: &Path,
    loaded: &LoadedInstance,
) -> Result<Lacam3Run, CliError> {
    let status = Command::new(bin)
        .arg("-m")
        .arg(benchmarks.join("maps").join(format!("{map}.map")))
        .arg("-i")
        .arg(benchmarks.join("scen").join(format!("{map}-random-1.scen")))
        .args(["-N", &agents.to_string()])
        .args(LACAM3_FLAGS)
        .arg("-o")
        .arg(out)
        .status()
        .map_err(|source| CliError::BaselineNotStarted {
            bin: bin.to_path_buf(),
            source,
        })?;
    if !status.success() {
        return Err(CliError::BaselineFailed {
            bin: bin.to_path_buf(),
            map: map.to_string(),
            agents,
            status,
        });
    }
    let text = std::fs::read_to_string(out).map_err(|e| CliError::BadBaselineResult {
        path: out.to_path_buf(),
        reason: format!("cannot read the file: {e}"),
    })?;
    parse_lacam3_result(&text, loaded).map_err(|reason| CliError::BadBaselineResult {
        path: out.to_path_buf(),
        reason,
    })
}

/// Reads Kei18's result.txt (`key=value` lines, then `solution=` and `t:(x,y),...` per
/// step) and checks its plan with fleet's checker, with SOC counted as fleet counts it.
fn parse_lacam3_result(text: &str, loaded: &LoadedInstance) -> Result<Lacam3Run, String> {
    let value = |key: &str| {
        text.lines()
            .find_map(|l| l.strip_prefix(key).and_then(|r| r.strip_prefix('=')))
            .ok_or_else(|| format!("no {key}= line"))
    };
    let ms: f64 = value("comp_time")?
        .trim()
        .parse()
        .map_err(|e| format!("comp_time: {e}"))?;
    let soc: u64 = value("soc")?
        .trim()
        .parse()
        .map_err(|e| format!("soc: {e}"))?;
    let solved = value("solved")?.trim() == "1";
    let steps: Vec<Vec<Cell>> = text
        .lines()
        .skip_while(|l| *l != "solution=")
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|line| {
            let (_, cells) = line.split_once(':').ok_or("a step without ':'")?;
            cells
                .split("),")
                .filter(|c| !c.trim().is_empty())
                .map(|c| {
                    let (x, y) = c
                        .trim_start_matches('(')
                        .split_once(',')
                        .ok_or("a cell without ','")?;
                    let x = x.trim().parse().map_err(|_| "a bad x")?;
                    let y = y
                        .trim()
                        .trim_end_matches(')')
                        .parse()
                        .map_err(|_| "a bad y")?;
                    Ok(Cell::new(x, y))
                })
                .collect::<Result<Vec<Cell>, &str>>()
        })
        .collect::<Result<_, &str>>()
        .map_err(|e| format!("solution: {e}"))?;
    let robots = loaded.tasks.len();
    if !solved || steps.is_empty() {
        return Ok(Lacam3Run {
            ms,
            soc,
            solved: false,
            valid: true,
        });
    }
    if steps.iter().any(|s| s.len() != robots) {
        return Err(format!("a step without {robots} cells"));
    }
    // Per robot, up to its final arrival (SOC does not count the waiting after it).
    let paths: Vec<Vec<Cell>> = (0..robots)
        .map(|a| {
            let goal = loaded.tasks[a].goal;
            let arrival = steps
                .iter()
                .rposition(|s| s[a] != goal)
                .map_or(0, |t| t + 1);
            steps[..=arrival.min(steps.len() - 1)]
                .iter()
                .map(|s| s[a])
                .collect()
        })
        .collect();
    let counted: u64 = paths.iter().map(|p| (p.len() - 1) as u64).sum();
    let violations = check_solution(
        &loaded.grid,
        &loaded.tasks,
        &paths,
        &vec![true; robots],
        Separation::VertexEdge,
    );
    Ok(Lacam3Run {
        ms,
        soc,
        solved,
        valid: violations.is_empty() && counted == soc,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lacam3_result_is_read_and_checked() {
        let scenario = crate::map::parse_scenario(
            "[map]\nrows = \"\"\"\n...\n...\n\"\"\"\n[[robots]]\nstart = [0, 0]\ngoal = [2, 0]\n\
             [[robots]]\nstart = [0, 1]\ngoal = [2, 1]\n",
            "t.toml",
            Path::new("."),
        )
        .unwrap();
        let loaded = LoadedInstance::from_scenario(scenario);
        let result = |soc: u64, step_1: &str| {
            format!(
                "agents=2\nmap_file=t\nsolved=1\nsoc={soc}\ncomp_time=4.5\nsolution=\n\
                 0:(0,0),(0,1),\n1:{step_1}\n2:(2,0),(2,1),\n3:(2,0),(2,1),\n"
            )
        };
        let run = parse_lacam3_result(&result(4, "(1,0),(1,1),"), &loaded).unwrap();
        assert!(run.valid && run.solved);
        assert_eq!((run.ms, run.soc), (4.5, 4));
        // A claimed SOC that is not what the paths cost, and two robots on one cell.
        assert!(
            !parse_lacam3_result(&result(5, "(1,0),(1,1),"), &loaded)
                .unwrap()
                .valid
        );
        assert!(
            !parse_lacam3_result(&result(4, "(1,0),(1,0),"), &loaded)
                .unwrap()
                .valid
        );
        let unsolved = "agents=2\nsolved=0\nsoc=0\ncomp_time=1\nsolution=\n";
        let run = parse_lacam3_result(unsolved, &loaded).unwrap();
        assert!(!run.solved && run.valid);
        assert!(parse_lacam3_result("soc=1\n", &loaded).is_err());
        assert!(parse_lacam3_result(&result(4, "(1,0)"), &loaded).is_err());
    }
}
