//! A large fleet end to end, in a test binary of its own: cargo runs test binaries one after
//! another, so its 130 processes never share the two cores with the other runtime tests.
//! Beside them (tests/runtime.rs runs its tests in parallel), robots of the smaller runs went
//! unheard past the failure timeout and were replanned around, which those tests do not
//! expect of a run without faults.

mod common;

use common::{
    contacts, movingai_config, planned_paths, published_paths, repo, run_config_as, same_paths, Run,
};

/// 128 robot processes on the MovingAI warehouse, as the scaling benchmark runs them: every
/// robot arrives, nothing touches, and the processes publish `fleet plan`'s paths.
#[test]
fn warehouse_128_robot_processes_arrive_with_fleet_plans_paths() {
    const MAP: &str = "../shared/benchmarks/maps/warehouse-10-20-10-2-1.map";
    const SCEN: &str = "../shared/benchmarks/scen/warehouse-10-20-10-2-1-random-1.scen";
    let run = Run::new("warehouse128");
    let config = movingai_config(&run, MAP, SCEN, 128);
    let (code, s, run) = run_config_as(run, &config, &[]);
    assert_eq!(s["collisions"], 0, "{}", contacts(&run));
    assert_eq!(code, 0, "{s}");
    assert_eq!(s["reached"], 128);
    let planned = planned_paths(&[
        "--map",
        repo(MAP).to_str().unwrap(),
        "--scen",
        repo(SCEN).to_str().unwrap(),
        "--agents",
        "128",
    ]);
    same_paths(&published_paths(&run, 128), &planned);
}
