//! Plan a MovingAI benchmark instance with prioritized SIPP, then verify the paths with the
//! independent checker, which shares no code with the planner.
//!
//!     cargo run --release --example plan_movingai -- [MAP SCEN [AGENTS]]
//!
//! Without arguments: the first 100 agents of random-32-32-10-random-1 from the MovingAI
//! files in ../shared/benchmarks beside the repository.

use std::path::PathBuf;
use std::time::Instant;

use fleet::map::{self, Cell};
use fleet::plan::{self, Instance, PlanSettings, Workspace};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let benchmarks = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/benchmarks");
    let (map_path, scen_path) = match args.as_slice() {
        [map, scen, ..] => (PathBuf::from(map), PathBuf::from(scen)),
        _ => (
            benchmarks.join("maps/random-32-32-10.map"),
            benchmarks.join("scen/random-32-32-10-random-1.scen"),
        ),
    };
    let agents: usize = args.get(2).map_or(Ok(100), |n| n.parse())?;

    // Bad files are errors that name the file and line, never panics.
    let grid = map::read_map(&map_path)?;
    let tasks = map::read_scen(&scen_path, &grid, Some(agents))?;

    // SIPP, vertex and edge conflicts, robots prioritized in scen order.
    let settings = PlanSettings::default();
    let order: Vec<usize> = (0..tasks.len()).collect();
    let started = Instant::now();
    let solution = plan::plan(
        &Instance::new(&grid, &tasks),
        &settings,
        &order,
        &mut Workspace::new(),
        &mut || true, // no time limit on random restarts (there are none by default)
    );
    println!(
        "{}: {} of {} robots solved, sum of costs {}, makespan {}, {:.1} ms",
        map_path.display(),
        solution.solved_count(),
        tasks.len(),
        solution.soc(),
        solution.makespan(),
        started.elapsed().as_secs_f64() * 1e3
    );

    // The planner works on cell indices; the checker takes (x, y) cells.
    let paths: Vec<Vec<Cell>> = solution
        .paths
        .iter()
        .map(|path| path.iter().map(|&i| grid.cell(i)).collect())
        .collect();
    let violations =
        plan::check_solution(&grid, &tasks, &paths, &solution.solved, settings.separation);
    for violation in &violations {
        eprintln!("violation: {violation}");
    }
    if !violations.is_empty() {
        return Err(format!("the checker found {} violations", violations.len()).into());
    }
    println!("checked: every path stays on free cells, no two robots meet or swap cells");
    Ok(())
}
