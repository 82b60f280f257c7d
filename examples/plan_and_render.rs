//! Plan a fleet scenario (TOML) and draw the solution as an SVG figure: the map, every
//! robot's start, goal and path in its own colour.
//!
//!     cargo run --example plan_and_render -- [SCENARIO.toml [OUT.svg]]
//!
//! Without arguments: configs/maze1.toml, drawn to maze1.svg in the temporary folder.

use std::path::PathBuf;

use fleet::map::{self, Cell};
use fleet::plan::{self, Instance, PlanSettings, Workspace};
use fleet::render::{self, Scene};
use fleet::solution_file::{SolutionFile, SolutionSource};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    let scenario_path = args
        .first()
        .cloned()
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs/maze1.toml"));
    let scenario = map::read_scenario(&scenario_path)?;
    let out = args
        .get(1)
        .cloned()
        .unwrap_or_else(|| std::env::temp_dir().join(format!("{}.svg", scenario.name)));

    // The scenario gives the tasks, the priority order and any scripted moving obstacles.
    let tasks = scenario.tasks();
    let obstacles = scenario.obstacle_paths();
    let instance = Instance {
        obstacles: &obstacles,
        ..Instance::new(&scenario.grid, &tasks)
    };
    let settings = PlanSettings::default();
    let mut workspace = Workspace::new();
    let solution = plan::plan(
        &instance,
        &settings,
        &scenario.priority_order(),
        &mut workspace,
        &mut || true,
    );
    let bounds = plan::lower_bounds(&scenario.grid, &tasks, &mut workspace.distances);

    // The same solution file `fleet plan` writes; every figure is drawn from it.
    let source = SolutionSource {
        map: scenario.name.clone(),
        scen: None,
        scenario: Some(scenario.origin.clone()),
        grid_rows: Some(scenario.grid.to_rows()),
    };
    let file = SolutionFile::new(
        source,
        &scenario.grid,
        &tasks,
        &solution,
        &settings,
        &bounds,
        0.0,
    );
    let goals: Vec<Cell> = tasks.iter().map(|t| t.goal).collect();
    let scene = Scene::from_solution(&file, scenario.grid.clone(), Some(&goals))?;
    std::fs::write(&out, render::render_map_svg(&scene))?;
    println!(
        "{}: {} of {} robots solved, sum of costs {} (lower bound {}); drawn to {}",
        scenario.name,
        file.solved,
        file.agents,
        file.soc,
        file.soc_lb,
        out.display()
    );
    Ok(())
}
