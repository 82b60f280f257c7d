//! Multi-robot planning: the reservation table, two single-robot planners (SIPP and
//! space-time A*) that agree on cost, prioritized planning with priority orders and random
//! restarts, LaCAM for the instances prioritized planning cannot finish, an improvement step
//! (large-neighbourhood search) for any complete plan, and an independent solution checker.
//!
//! Pure: no clock, no IO, no iceoryx2. The same instance, order and settings give the same
//! paths. The only outside influence is the `keep_going` callback of [`plan`],
//! [`lacam_solution`] and [`improve`], through which a caller imposes a time limit.
//!
//! # Layout
//!
//! - `instance`, `solution`, `settings`, `bounds`: what is planned, what comes out, how, and
//!   the lower bounds plans are measured against.
//! - `reservations`: the reservation table (safe intervals and reserved moves).
//! - `search`, `sipp`, `bucket_queue`, `astar`: one robot's search around the reservations.
//! - `prioritized`, `order`: robots one after another, repair rounds, restarts, orders.
//! - `lacam`: all robots one step at a time (LaCAM with PIBT), for dense instances.
//! - `improve`: the improvement step, large-neighbourhood search over a complete plan.
//! - [`check`]: the independent solution checker.
//! - `rng`: the seeded generator every random choice goes through.

mod astar;
mod bounds;
mod bucket_queue;
/// The independent checker of solutions (what `fleet validate` runs).
pub mod check;
mod improve;
mod instance;
mod lacam;
mod order;
mod prioritized;
mod reservations;
mod rng;
mod search;
#[cfg(test)]
mod search_tests;
mod settings;
mod sipp;
mod solution;

pub use astar::space_time_astar;
pub use bounds::{lower_bounds, LowerBounds};
pub use check::{check_solution, Violation};
pub use improve::{improve, ImproveReport, ImproveSettings, DEFAULT_NEIGHBOURHOOD};
pub use instance::Instance;
pub use lacam::{
    lacam, lacam_solution, LacamEnd, LacamReport, LacamRobot, LacamSettings, LACAM_MAX_STORED,
    LACAM_PATIENCE,
};
pub use order::{goal_traffic_order, shortest_first_order};
pub use prioritized::{
    expected_cost, next_round, plan, plan_in_order, plan_in_order_unless, plan_in_order_within,
    plan_robot, replan_robot, reservations_for, reserve_outcome, rpp_avoid, OrderOutcome, Round,
    DEFAULT_PROMOTIONS,
};
pub use reservations::{
    clear_table, reserve_path_in, reserve_static_in, CellSlot, Interval, ReservationTable,
    TableFull, TableMeta, TableParts, TableStore, TableView, FOREVER,
};
pub use search::{search, SearchOutcome, SearchProblem, Workspace};
pub use settings::{PlanSettings, Planner, Separation};
pub use sipp::{sipp, sipp_with, SippScratch};
pub use solution::Solution;
