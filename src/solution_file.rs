//! The solution file: the JSON that `fleet plan` writes and `fleet validate`, `fleet render`
//! and the tests read (the contract is in DESIGN.md), and Kei18's `result.txt` text that
//! mapf-visualizer shows. (The paths themselves are a [`crate::plan::Solution`]; this module
//! is only their file format.)
//!
//! Robots are numbered from 1 in scenario order wherever a file names one (`unsolved`,
//! `order`), as everywhere else in fleet; `paths` are in scenario order.

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use crate::map::{Cell, Grid, Task};
use crate::plan::{LowerBounds, PlanSettings, Solution};

/// What `fleet plan` writes, field for field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SolutionFile {
    /// The `.map` path, or the scenario's name for an inline map.
    pub map: String,
    pub agents: usize,
    pub solved: usize,
    /// Robots without a path, numbered from 1.
    pub unsolved: Vec<usize>,
    pub soc: u64,
    pub makespan: u64,
    /// Sum over robots with a reachable goal of their distance to it.
    pub soc_lb: u64,
    /// The longest of those distances.
    #[serde(default)]
    pub makespan_lb: u64,
    pub planning_ms: f64,
    pub planner: String,
    #[serde(default)]
    pub separation: Option<String>,
    #[serde(default)]
    pub rpp: Option<bool>,
    /// The `.scen` path, for a MovingAI instance.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scen: Option<String>,
    /// The TOML scenario path, for a fleet scenario.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scenario: Option<String>,
    /// The map rows (`.` free, `@` blocked), so a figure can be drawn from the file alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grid: Option<Vec<String>>,
    /// The priority order that produced the paths, highest first, numbered from 1.
    #[serde(default)]
    pub order: Vec<usize>,
    #[serde(default)]
    pub expansions: u64,
    #[serde(default)]
    pub orders_tried: u32,
    /// One path per robot in scenario order: `[x, y]` per step from step 0.
    pub paths: Vec<Vec<[u32; 2]>>,
}

/// Where a solution's instance came from, for the file's header fields.
#[derive(Debug, Clone)]
pub struct SolutionSource {
    pub map: String,
    pub scen: Option<String>,
    pub scenario: Option<String>,
    pub grid_rows: Option<Vec<String>>,
}

impl SolutionFile {
    pub fn new(
        source: SolutionSource,
        grid: &Grid,
        tasks: &[Task],
        solution: &Solution,
        settings: &PlanSettings,
        bounds: &LowerBounds,
        planning_ms: f64,
    ) -> Self {
        Self {
            map: source.map,
            agents: tasks.len(),
            solved: solution.solved_count(),
            unsolved: solution.unsolved().iter().map(|a| a + 1).collect(),
            soc: solution.soc(),
            makespan: solution.makespan(),
            soc_lb: bounds.soc,
            makespan_lb: bounds.makespan,
            planning_ms,
            planner: settings.planner.name().to_string(),
            separation: Some(settings.separation.name().to_string()),
            rpp: Some(settings.rpp),
            scen: source.scen,
            scenario: source.scenario,
            grid: source.grid_rows,
            order: solution.order.iter().map(|a| a + 1).collect(),
            expansions: solution.expansions,
            orders_tried: solution.orders_tried,
            paths: solution
                .paths
                .iter()
                .map(|p| {
                    p.iter()
                        .map(|&i| {
                            let c = grid.cell(i);
                            [c.x, c.y]
                        })
                        .collect()
                })
                .collect(),
        }
    }

    /// The paths as cells.
    pub fn cell_paths(&self) -> Vec<Vec<Cell>> {
        self.paths
            .iter()
            .map(|p| p.iter().map(|&[x, y]| Cell::new(x, y)).collect())
            .collect()
    }

    /// `solved[i]` for robot i (0-based), from `unsolved`.
    pub fn solved_flags(&self) -> Vec<bool> {
        let mut solved = vec![true; self.paths.len()];
        for &id in &self.unsolved {
            if let Some(s) = id.checked_sub(1).and_then(|i| solved.get_mut(i)) {
                *s = false;
            }
        }
        solved
    }

    /// JSON with one field per line and one path per line: small, diffable, and the same bytes
    /// for the same solution.
    pub fn to_json(&self) -> String {
        let value = serde_json::to_value(self).expect("a solution serializes");
        let serde_json::Value::Object(fields) = value else {
            unreachable!("a struct serializes to an object")
        };
        let mut out = String::from("{\n");
        let count = fields.len();
        for (i, (key, value)) in fields.iter().enumerate() {
            let comma = if i + 1 < count { "," } else { "" };
            if key == "paths" || key == "grid" {
                let items = value.as_array().cloned().unwrap_or_default();
                let _ = writeln!(out, "  {}: [", serde_json::Value::String(key.clone()));
                for (j, item) in items.iter().enumerate() {
                    let sep = if j + 1 < items.len() { "," } else { "" };
                    let _ = writeln!(out, "    {item}{sep}");
                }
                let _ = writeln!(out, "  ]{comma}");
            } else {
                let _ = writeln!(
                    out,
                    "  {}: {value}{comma}",
                    serde_json::Value::String(key.clone())
                );
            }
        }
        out.push_str("}\n");
        out
    }

    /// Kei18's `result.txt` (lacam, lacam3), which mapf-visualizer reads: a header of
    /// `key=value` lines, then `solution=` and one line per step, `t:(x,y),(x,y),...`.
    pub fn to_lacam(&self, tasks: &[Task]) -> String {
        let mut out = String::new();
        let cells = |f: &dyn Fn(&Task) -> Cell| {
            tasks
                .iter()
                .map(|t| {
                    let c = f(t);
                    format!("({},{}),", c.x, c.y)
                })
                .collect::<String>()
        };
        let _ = writeln!(out, "agents={}", self.agents);
        let _ = writeln!(out, "map_file={}", self.map);
        let _ = writeln!(out, "solver=fleet-{}", self.planner);
        let _ = writeln!(out, "solved={}", u8::from(self.solved == self.agents));
        let _ = writeln!(out, "soc={}", self.soc);
        let _ = writeln!(out, "soc_lb={}", self.soc_lb);
        let _ = writeln!(out, "makespan={}", self.makespan);
        let _ = writeln!(out, "makespan_lb={}", self.makespan_lb);
        let _ = writeln!(out, "comp_time={:.0}", self.planning_ms);
        let _ = writeln!(out, "starts={}", cells(&|t| t.start));
        let _ = writeln!(out, "goals={}", cells(&|t| t.goal));
        let _ = writeln!(out, "solution=");
        let horizon = self.paths.iter().map(Vec::len).max().unwrap_or(1);
        for t in 0..horizon {
            let _ = write!(out, "{t}:");
            for p in &self.paths {
                let [x, y] = p[t.min(p.len() - 1)];
                let _ = write!(out, "({x},{y}),");
            }
            out.push('\n');
        }
        out
    }
}
