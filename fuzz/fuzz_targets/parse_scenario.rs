//! Arbitrary bytes as a fleet TOML scenario. A map `file` resolves against a directory that
//! does not exist, so such references must fail as errors. An accepted scenario is turned
//! into what `fleet plan` and the robots build from it (tasks, priority order, obstacle
//! paths), which must not panic or blow up either.
#![no_main]

use std::path::Path;

use fleet::cli::LoadedInstance;
use fleet::map::{parse_scenario, MAX_OBSTACLE_STEPS};
use libfuzzer_sys::fuzz_target;

const NO_DIR: &str = "/nonexistent/fleet-fuzz";

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let Ok(scenario) = parse_scenario(&text, "fuzz.toml", Path::new(NO_DIR)) else {
        return;
    };
    let grid = &scenario.grid;
    let tasks = scenario.tasks();
    assert_eq!(tasks.len(), scenario.robots.len());
    for t in &tasks {
        assert!(grid.is_free(t.start) && grid.is_free(t.goal));
    }
    let mut order = scenario.priority_order();
    order.sort_unstable();
    assert!(order.iter().copied().eq(0..tasks.len()));
    let paths = scenario.obstacle_paths();
    let scripted: usize = paths.iter().map(Vec::len).sum();
    assert!(scripted as u64 <= MAX_OBSTACLE_STEPS);
    for path in &paths {
        assert!(!path.is_empty());
        assert!(path.iter().all(|&c| grid.is_free_index(c)));
    }
    assert!(scenario.step_s > 0.0 && scenario.cell_m > 0.0);
    assert!(scenario.body.radius_m < 0.5 * scenario.cell_m);
    let loaded = LoadedInstance::from_scenario(scenario);
    assert_eq!(loaded.order.len(), loaded.tasks.len());
});
