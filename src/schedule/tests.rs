use super::*;
use crate::map::parse_scenario;
use crate::plan::{reservations_for, Separation};
use crate::protocol::{PathFlags, ScheduleView};

fn scenario() -> Scenario {
    Scenario::default_scenario()
}

fn host(s: &Scenario) -> ScheduleHost {
    ScheduleHost::new(
        s,
        PlanSettings::default(),
        RunShape::new(s.robots.len(), &s.grid),
    )
}

fn path_of(r: usize, stamp: Stamp, version: u64, cells: Vec<CellIndex>) -> ReceivedPath {
    ReceivedPath {
        robot: r,
        stamp,
        cells,
        flags: PathFlags::empty(),
        rejoin_base: 0,
        version,
    }
}

/// Writes the host's schedule into `blocks`, growing them as a larger loan would.
fn write(host: &mut ScheduleHost, blocks: &mut Vec<ScheduleBlock>) -> ScheduleHeader {
    let mut header = ScheduleHeader::default();
    loop {
        if blocks.len() < host.layout().blocks() {
            *blocks = vec![bytemuck::Zeroable::zeroed(); host.layout().blocks()];
        }
        if host.write_sample(&mut header, blocks).is_ok() {
            return header;
        }
    }
}

/// Robot `r`'s path planned against the schedule sample `blocks`, as its turn would.
fn plan_for(
    s: &Scenario,
    blocks: &[ScheduleBlock],
    h: &ScheduleHeader,
    r: usize,
) -> Vec<CellIndex> {
    let view = ScheduleView::new(h, blocks, s.robots.len(), s.grid.len()).unwrap();
    let tasks = s.tasks();
    let instance = Instance::new(&s.grid, &tasks);
    let mut w = crate::plan::Workspace::new();
    crate::plan::plan_robot(
        &instance,
        &PlanSettings::default(),
        view.table(),
        None,
        r,
        &mut w,
    )
    .path
    .unwrap()
}

#[test]
fn the_base_is_the_table_reservations_for_makes() {
    // Scripted obstacles, frozen cells, stuck robots: the host's own writing of the base
    // must give the planner's table.
    let s = parse_scenario(
        &crate::map::DEFAULT_SCENARIO_TOML.replace(
            "[[robots]]",
            "[[obstacles]]\nwaypoints = [[3, 3, 0], [3, 4, 1], [3, 5, 2]]\n\n[[robots]]",
        ),
        "t.toml",
        std::path::Path::new("."),
    )
    .unwrap();
    assert!(!s.obstacles.is_empty());
    let mut h = host(&s);
    let frozen = vec![s.grid.index(crate::map::Cell::new(7, 1))];
    h.begin_generation(1, vec![true, false, true], frozen.clone(), 5.0);
    let mut round = h.round.clone();
    round.stuck[2] = true;
    h.round = round.clone();
    let mut mine = ReservationTable::new(&s.grid, Separation::VertexEdge);
    h.write_base(&mut mine).unwrap();
    let instance = h.instance();
    let theirs = reservations_for(
        &instance,
        &PlanSettings::default(),
        &round,
        std::iter::empty(),
    );
    for c in 0..s.grid.len() as CellIndex {
        assert_eq!(mine.intervals(c), theirs.intervals(c), "cell {c}");
    }
}

#[test]
fn a_sample_written_over_an_older_one_reads_as_one_written_anew() {
    let s = scenario();
    let mut h = host(&s);
    h.start();
    let mut old = Vec::new();
    let first = write(&mut h, &mut old);
    // Two robots plan; the old sample missed both.
    for _ in 0..2 {
        let mut fresh = Vec::new();
        let hd = write(&mut h, &mut fresh);
        let r = h.turn_robot().unwrap();
        let cells = plan_for(&s, &fresh, &hd, r);
        h.on_path(&path_of(r, h.stamp(), h.version(), cells))
            .unwrap();
    }
    let mut fresh = Vec::new();
    let a = write(&mut h, &mut old);
    let b = write(&mut h, &mut fresh);
    assert_eq!(a, b);
    assert!(a.seq > first.seq);
    let (va, vb) = (
        ScheduleView::new(&a, &old, 3, s.grid.len()).unwrap(),
        ScheduleView::new(&b, &fresh, 3, s.grid.len()).unwrap(),
    );
    for c in 0..s.grid.len() as CellIndex {
        assert_eq!(va.table().intervals(c), vb.table().intervals(c), "cell {c}");
    }
    assert_eq!(va.entries(), vb.entries());
    for r in 0..3 {
        assert_eq!(va.path(r), vb.path(r));
    }
}

#[test]
fn paths_out_of_turn_of_another_stamp_or_table_or_start_are_refused() {
    let s = scenario();
    let mut h = host(&s);
    let advance = h.start();
    let turn = advance.ring.unwrap();
    let other = (turn + 1) % 3;
    let stamp = h.stamp();
    let v = h.version();
    let start = |r: usize| s.grid.index(s.robots[r].start);
    assert!(matches!(
        h.on_path(&path_of(other, stamp, v, vec![start(other)])),
        Err(PathRefused::NotItsTurn { .. })
    ));
    assert!(matches!(
        h.on_path(&path_of(turn, Stamp::new(0, 4), v, vec![start(turn)])),
        Err(PathRefused::WrongStamp { .. })
    ));
    assert!(matches!(
        h.on_path(&path_of(turn, stamp, v + 7, vec![start(turn)])),
        Err(PathRefused::StaleTable { .. })
    ));
    assert!(matches!(
        h.on_path(&path_of(turn, stamp, v, vec![start(other)])),
        Err(PathRefused::WrongStart { .. })
    ));
    assert!(matches!(
        h.on_rejoin(&path_of(turn, stamp, v, vec![start(turn)])),
        Err(PathRefused::RejoinTooEarly { .. })
    ));
    // The robot at turn is heard; the turn moves on.
    let mut blocks = Vec::new();
    let hd = write(&mut h, &mut blocks);
    let cells = plan_for(&s, &blocks, &hd, turn);
    let next = h.on_path(&path_of(turn, stamp, v, cells.clone())).unwrap();
    assert_ne!(next.ring, Some(turn));
    assert!(matches!(
        h.on_path(&path_of(turn, stamp, v, cells)),
        Err(PathRefused::NotItsTurn { .. })
    ));
}

#[test]
fn a_path_that_crosses_the_reservations_counts_as_standing_still() {
    let s = scenario();
    let mut h = host(&s);
    let first = h.start().ring.unwrap();
    let mut blocks = Vec::new();
    let hd = write(&mut h, &mut blocks);
    let cells = plan_for(&s, &blocks, &hd, first);
    let second = h
        .on_path(&path_of(first, h.stamp(), h.version(), cells.clone()))
        .unwrap()
        .ring
        .unwrap();
    // The second robot claims a shortest path onto the first robot's goal, which the first
    // holds for ever from its arrival.
    let grid = &s.grid;
    let goal_of_first = *cells.last().unwrap();
    let to_goal = crate::map::DistanceTable::new(grid, goal_of_first);
    let mut at = grid.index(s.robots[second].start);
    let mut clash = vec![at];
    while at != goal_of_first {
        at = grid.neighbours(at).min_by_key(|&n| to_goal.get(n)).unwrap();
        clash.push(at);
    }
    clash.extend([goal_of_first; 40]);
    h.on_path(&path_of(second, h.stamp(), h.version(), clash))
        .unwrap();
    assert_eq!(h.outcomes()[second], Some(Outcome::NoPath));
}

#[test]
fn a_sample_too_small_for_the_schedule_is_refused_and_the_next_is_larger() {
    let s = scenario();
    let mut h = host(&s);
    h.start();
    h.layout.path_cells = 1;
    let small = h.layout();
    let first = h.turn_robot().unwrap();
    let mut blocks = vec![bytemuck::Zeroable::zeroed(); small.blocks()];
    let mut header = ScheduleHeader::default();
    // The first sample holds no paths yet; the one after the first path does not fit.
    h.write_sample(&mut header, &mut blocks).unwrap();
    let cells = plan_for(&s, &blocks, &header, first);
    h.on_path(&path_of(first, h.stamp(), h.version(), cells))
        .unwrap();
    assert!(h.write_sample(&mut header, &mut blocks).is_err());
    assert!(h.layout().path_cells > small.path_cells);
    let header = write(&mut h, &mut blocks);
    let view = ScheduleView::new(&header, &blocks, 3, s.grid.len()).unwrap();
    assert!(view.path(first).is_some());
}

#[test]
fn the_robot_on_deck_is_the_one_whose_turn_comes_next() {
    let s = scenario();
    let mut h = host(&s);
    assert_eq!(h.on_deck(), None, "no turn before the start");
    let first = h.start().ring.unwrap();
    let deck = h.on_deck().expect("three robots: a second comes next");
    assert_ne!(deck, first);
    let mut blocks = Vec::new();
    let hd = write(&mut h, &mut blocks);
    let cells = plan_for(&s, &blocks, &hd, first);
    let second = h
        .on_path(&path_of(first, h.stamp(), h.version(), cells))
        .unwrap()
        .ring
        .unwrap();
    assert_eq!(second, deck, "the robot on deck had the next turn");
    let last = h.on_deck().expect("the third comes after the second");
    assert!(last != first && last != second);
}
