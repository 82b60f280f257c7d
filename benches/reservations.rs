//! What a robot process spends taking in the paths above it: every robot of the planning
//! chain reserves the path of every robot before it in its own table, so the chain costs
//! N²/2 path reservations where in-process planning costs N. This bench plans the first N
//! agents of a MovingAI instance in process and times building one reservation table from
//! all their paths.
//!
//!     cargo bench --bench reservations [-- N]      (default 128, warehouse-10-20-10-2-1)

use std::path::Path;
use std::time::Instant;

use fleet::map::{read_map, read_scen};
use fleet::plan::{plan_in_order, Instance, PlanSettings, ReservationTable, Workspace};

fn main() {
    let n: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(128);
    let shared = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/benchmarks");
    let grid = read_map(&shared.join("maps/warehouse-10-20-10-2-1.map")).expect("map");
    let tasks = read_scen(
        &shared.join("scen/warehouse-10-20-10-2-1-random-1.scen"),
        &grid,
        Some(n),
    )
    .expect("scenario");
    let settings = PlanSettings::default();
    let instance = Instance {
        grid: &grid,
        tasks: &tasks,
        obstacles: &[],
        frozen: &[],
    };
    let order: Vec<usize> = (0..tasks.len()).collect();
    let outcome = plan_in_order(&instance, &order, &settings, &mut Workspace::new());
    let paths: Vec<&[u32]> = outcome.paths.iter().flatten().map(Vec::as_slice).collect();
    let cells: usize = paths.iter().map(|p| p.len()).sum();
    // The tables are made before the clock starts: a robot process makes its own while it
    // starts, before the run begins. This machine is shared, so the table time is the best of
    // several rounds (the median is printed beside it).
    let (rounds, reps) = (15, 20);
    let mut per_table: Vec<f64> = (0..rounds)
        .map(|_| {
            let mut tables = vec![ReservationTable::new(&grid, settings.separation); reps];
            let started = Instant::now();
            for table in &mut tables {
                for path in &paths {
                    table.reserve_path(path);
                }
                std::hint::black_box(&table);
            }
            started.elapsed().as_secs_f64() / reps as f64
        })
        .collect();
    per_table.sort_by(f64::total_cmp);
    let (best, median) = (per_table[0], per_table[rounds / 2]);
    println!(
        "{} paths, {cells} cells: {:.1} us per table (median {:.1}), {:.2} us per path, {:.0} ns per cell",
        paths.len(),
        best * 1e6,
        median * 1e6,
        best * 1e6 / paths.len() as f64,
        best * 1e9 / cells as f64
    );
}
