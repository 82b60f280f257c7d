//! Loading what a command plans on: a fleet TOML scenario or a MovingAI map and scen.

use std::path::Path;

use crate::map::{self, CellIndex, Grid, MapSource, Scenario, Task};
use crate::solution_file::SolutionSource;

use super::CliError;

/// A planning instance with its priority order and where it came from.
pub struct LoadedInstance {
    pub grid: Grid,
    pub tasks: Vec<Task>,
    /// Highest priority first, indices into `tasks`.
    pub order: Vec<usize>,
    /// Scripted obstacles as cell indices per step.
    pub obstacles: Vec<Vec<CellIndex>>,
    pub source: SolutionSource,
    /// The scenario, when the instance came from a TOML file.
    pub scenario: Option<Scenario>,
}

impl LoadedInstance {
    pub fn from_scenario(scenario: Scenario) -> Self {
        let grid = scenario.grid.clone();
        let obstacles = scenario.obstacle_paths();
        let map = match &scenario.map_source {
            MapSource::File(p) => p.display().to_string(),
            MapSource::Inline => scenario.name.clone(),
        };
        Self {
            tasks: scenario.tasks(),
            order: scenario.priority_order(),
            obstacles,
            source: SolutionSource {
                map,
                scen: None,
                scenario: Some(scenario.origin.clone()),
                grid_rows: Some(grid.to_rows()),
            },
            grid,
            scenario: Some(scenario),
        }
    }

    pub fn from_movingai(
        map_path: &Path,
        scen_path: &Path,
        agents: Option<usize>,
    ) -> Result<Self, CliError> {
        let grid = map::read_map(map_path)?;
        if agents == Some(0) {
            return Err(CliError::Usage("--agents must be at least 1".to_string()));
        }
        let tasks = map::read_scen(scen_path, &grid, agents)?;
        Ok(Self {
            order: (0..tasks.len()).collect(),
            tasks,
            obstacles: Vec::new(),
            source: SolutionSource {
                map: map_path.display().to_string(),
                scen: Some(scen_path.display().to_string()),
                scenario: None,
                grid_rows: None,
            },
            grid,
            scenario: None,
        })
    }
}

/// Loads a TOML scenario when `scenario` is given, else the MovingAI pair, else the embedded
/// default scenario (maze1).
pub fn load_instance(
    scenario: Option<&Path>,
    map_path: Option<&Path>,
    scen_path: Option<&Path>,
    agents: Option<usize>,
) -> Result<LoadedInstance, CliError> {
    match (scenario, map_path, scen_path) {
        (Some(path), None, None) => {
            if agents.is_some() {
                return Err(CliError::Usage(
                    "--agents goes with --map and --scen, not with a scenario file".to_string(),
                ));
            }
            Ok(LoadedInstance::from_scenario(map::read_scenario(path)?))
        }
        (None, Some(m), Some(s)) => LoadedInstance::from_movingai(m, s, agents),
        (None, None, None) => {
            if agents.is_some() {
                return Err(CliError::Usage(
                    "--agents goes with --map and --scen".to_string(),
                ));
            }
            Ok(LoadedInstance::from_scenario(Scenario::default_scenario()))
        }
        (Some(_), _, _) => Err(CliError::Usage(
            "give either a scenario file or --map and --scen, not both".to_string(),
        )),
        (None, Some(_), None) => Err(CliError::Usage("--map needs --scen".to_string())),
        (None, None, Some(_)) => Err(CliError::Usage("--scen needs --map".to_string())),
    }
}
