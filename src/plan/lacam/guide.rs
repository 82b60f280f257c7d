//! Guide paths for PIBT: a space-utilisation step before the search (Han & Yu, ICRA 2022;
//! LaCAM3 runs one). Every robot gets a path without waits from its start to its goal, at
//! most a margin longer than its distance, chosen to meet as few of the other robots' guide
//! paths as it can (same cell at the same step, swaps, or crossing a goal after its robot
//! has arrived), in rounds over all robots in random orders until the meetings stop
//! falling. PIBT then tries a robot's next guide cell first whenever the robot stands on its
//! guide path, so the robots spread over the map instead of all taking the one shortest way
//! and pushing each other off it.

use std::sync::Arc;

use rustc_hash::FxHashMap;
use smallvec::SmallVec;

use crate::map::{CellIndex, DistanceTable, Grid, NO_CELL};

use super::super::rng::SplitMix64;

/// How much longer than its distance a guide path may be (LaCAM3's default margin).
pub const GUIDE_MARGIN: u32 = 10;

/// Rounds over all robots at most: the meetings fall less with each, and every round costs
/// one search per robot.
const MAX_ROUNDS: usize = 4;

/// Per robot, its guide path as (cell, next cell) pairs sorted by cell.
pub(super) struct Guides {
    next: Vec<Vec<(CellIndex, CellIndex)>>,
}

impl Guides {
    /// The next cell of `robot`'s guide path when it stands on `cell`, if that is on it.
    #[inline]
    pub(super) fn next(&self, robot: usize, cell: CellIndex) -> Option<CellIndex> {
        let pairs = &self.next[robot];
        pairs
            .binary_search_by_key(&cell, |&(c, _)| c)
            .ok()
            .map(|i| pairs[i].1)
    }
}

/// Who is where when on the guide paths.
struct Meetings {
    steps: StepTable,
    /// Per cell: the steps at which guide paths pass it.
    passes: Vec<SmallVec<[u32; 2]>>,
    /// Per cell: the arrival steps of the robots whose guide path ends there.
    ends: Vec<SmallVec<[u32; 1]>>,
}

/// (cell, step) -> the guide paths there. Dense arrays when the map times the longest guide
/// path is small enough (a lookup is an index; the guide searches do little else), a hash
/// map otherwise.
enum StepTable {
    Dense {
        horizon: u32,
        /// Per (cell, step): how many robots, and the XOR of their numbers, which names the
        /// robot when there is one (enough to see a swap).
        count: Vec<u16>,
        robots_xor: Vec<u32>,
    },
    Sparse(FxHashMap<u64, SmallVec<[u32; 2]>>),
}

/// Cells times steps up to which the step table is dense (6 bytes each).
const DENSE_LIMIT: usize = 1 << 22;

fn key(cell: CellIndex, t: u32) -> u64 {
    ((cell as u64) << 32) | t as u64
}

impl StepTable {
    fn new(cells: usize, horizon: u32) -> Self {
        let size = cells.saturating_mul(horizon as usize);
        if size <= DENSE_LIMIT {
            StepTable::Dense {
                horizon,
                count: vec![0; size],
                robots_xor: vec![0; size],
            }
        } else {
            StepTable::Sparse(FxHashMap::default())
        }
    }

    fn count(&self, cell: CellIndex, t: u32) -> u32 {
        match self {
            StepTable::Dense { horizon, count, .. } => {
                if t < *horizon {
                    count[(cell * horizon + t) as usize] as u32
                } else {
                    0
                }
            }
            StepTable::Sparse(map) => map.get(&key(cell, t)).map_or(0, |r| r.len() as u32),
        }
    }

    /// Robots that are on `from` at `t + 1` and on `to` at `t`: moving the other way.
    fn swaps(&self, from: CellIndex, to: CellIndex, t: u32) -> u32 {
        match self {
            StepTable::Dense {
                horizon,
                count,
                robots_xor,
            } => {
                if t + 1 >= *horizon {
                    return 0;
                }
                let (coming, leaving) = (
                    (from * horizon + t + 1) as usize,
                    (to * horizon + t) as usize,
                );
                // Exact when one robot is on each; where more are, the vertex meetings
                // already count them.
                u32::from(
                    count[coming] == 1
                        && count[leaving] == 1
                        && robots_xor[coming] == robots_xor[leaving],
                )
            }
            StepTable::Sparse(map) => {
                let Some(coming) = map.get(&key(from, t + 1)) else {
                    return 0;
                };
                let leaving = map.get(&key(to, t)).map_or(&[][..], |r| r.as_slice());
                coming.iter().filter(|j| leaving.contains(j)).count() as u32
            }
        }
    }

    fn add(&mut self, robot: u32, cell: CellIndex, t: u32) {
        match self {
            StepTable::Dense {
                horizon,
                count,
                robots_xor,
            } => {
                if t < *horizon {
                    let i = (cell * *horizon + t) as usize;
                    count[i] += 1;
                    robots_xor[i] ^= robot;
                }
            }
            StepTable::Sparse(map) => map.entry(key(cell, t)).or_default().push(robot),
        }
    }

    fn remove(&mut self, robot: u32, cell: CellIndex, t: u32) {
        match self {
            StepTable::Dense {
                horizon,
                count,
                robots_xor,
            } => {
                if t < *horizon {
                    let i = (cell * *horizon + t) as usize;
                    count[i] -= 1;
                    robots_xor[i] ^= robot;
                }
            }
            StepTable::Sparse(map) => {
                if let Some(list) = map.get_mut(&key(cell, t)) {
                    if let Some(i) = list.iter().position(|&r| r == robot) {
                        list.swap_remove(i);
                    }
                }
            }
        }
    }
}

impl Meetings {
    fn new(cells: usize, horizon: u32) -> Self {
        Self {
            steps: StepTable::new(cells, horizon),
            passes: vec![SmallVec::new(); cells],
            ends: vec![SmallVec::new(); cells],
        }
    }

    /// Meetings of a move `from → to` leaving at step `t`.
    fn of_move(&self, from: CellIndex, to: CellIndex, t: u32) -> u32 {
        let vertex = self.steps.count(to, t + 1);
        let swaps = self.steps.swaps(from, to, t);
        let parked = self.ends[to as usize]
            .iter()
            .filter(|&&e| e < t + 1)
            .count() as u32;
        vertex + swaps + parked
    }

    fn of_arrival(&self, goal: CellIndex, t: u32) -> u32 {
        self.passes[goal as usize]
            .iter()
            .filter(|&&s| s > t)
            .count() as u32
    }

    fn of_path(&self, path: &[CellIndex]) -> u32 {
        let moves: u32 = path
            .windows(2)
            .enumerate()
            .map(|(t, w)| self.of_move(w[0], w[1], t as u32))
            .sum();
        moves
            + path
                .last()
                .map_or(0, |&g| self.of_arrival(g, (path.len() - 1) as u32))
    }

    fn add(&mut self, robot: usize, path: &[CellIndex]) {
        for (t, &cell) in path.iter().enumerate() {
            self.steps.add(robot as u32, cell, t as u32);
            self.passes[cell as usize].push(t as u32);
        }
        if let Some(&last) = path.last() {
            self.ends[last as usize].push((path.len() - 1) as u32);
        }
    }

    fn remove(&mut self, robot: usize, path: &[CellIndex]) {
        for (t, &cell) in path.iter().enumerate() {
            self.steps.remove(robot as u32, cell, t as u32);
            let passes = &mut self.passes[cell as usize];
            if let Some(i) = passes.iter().position(|&s| s == t as u32) {
                passes.swap_remove(i);
            }
        }
        if let Some(&last) = path.last() {
            let list = &mut self.ends[last as usize];
            if let Some(i) = list.iter().position(|&e| e == (path.len() - 1) as u32) {
                list.swap_remove(i);
            }
        }
    }
}

/// The guide paths of every robot. `keep_going` can cut the rounds short (the guides are then
/// those of the last complete round, or the shortest paths of the robots not reached yet).
pub(super) fn guides(
    grid: &Grid,
    starts: &[CellIndex],
    goals: &[CellIndex],
    distance: &[Arc<DistanceTable>],
    seed: u64,
    keep_going: &mut dyn FnMut() -> bool,
) -> Guides {
    let n = starts.len();
    let mut rng = SplitMix64::new(seed);
    // A guide path is at most the margin longer than its robot's distance.
    let horizon = (0..n)
        .map(|a| distance[a].get(starts[a]).saturating_add(GUIDE_MARGIN + 1))
        .max()
        .unwrap_or(1);
    let mut meetings = Meetings::new(grid.len(), horizon);
    let mut paths: Vec<Vec<CellIndex>> = vec![Vec::new(); n];
    let mut search = GuideSearch::new(grid.len());
    let mut total = u64::MAX;
    let mut order: Vec<usize> = (0..n).collect();
    'rounds: for round in 0..MAX_ROUNDS {
        rng.shuffle(&mut order);
        for &robot in &order {
            if !keep_going() {
                break 'rounds;
            }
            meetings.remove(robot, &paths[robot]);
            if let Some(path) = search.run(
                grid,
                starts[robot],
                goals[robot],
                &distance[robot],
                &meetings,
            ) {
                paths[robot] = path;
            }
            meetings.add(robot, &paths[robot]);
        }
        // Each meeting is counted once per robot in it.
        let now: u64 = (0..n).map(|a| meetings.of_path(&paths[a]) as u64).sum();
        tracing::debug!(round, meetings = now, "guide paths");
        if now == 0 || (round > 0 && now >= total) {
            break;
        }
        total = now;
    }
    let next = paths
        .iter()
        .map(|path| {
            let mut pairs: Vec<(CellIndex, CellIndex)> =
                path.windows(2).map(|w| (w[0], w[1])).collect();
            pairs.sort_unstable();
            pairs
        })
        .collect();
    Guides { next }
}

/// A* over cells (a path without waits, so a cell's step is its distance from the start
/// along the path): fewest meetings first, then shortest, then deepest; each cell taken once.
/// Meetings only grow along a path and f = g + h never falls (the distance is consistent), so
/// the open list is a bucket queue on (meetings, f) that is only ever read forwards; each
/// bucket is a stack, which takes the deepest of equals first.
struct GuideSearch {
    parent: Vec<CellIndex>,
    touched: Vec<CellIndex>,
    /// `open[m][f - f_start]`: (g, cell, parent) in push order.
    open: Vec<Vec<Vec<(u32, CellIndex, CellIndex)>>>,
}

impl GuideSearch {
    fn new(cells: usize) -> Self {
        Self {
            parent: vec![NO_CELL; cells],
            touched: Vec::new(),
            open: Vec::new(),
        }
    }

    fn push(&mut self, met: u32, f_offset: u32, entry: (u32, CellIndex, CellIndex)) {
        let m = met as usize;
        if m >= self.open.len() {
            self.open
                .resize_with(m + 1, || vec![Vec::new(); GUIDE_MARGIN as usize + 1]);
        }
        self.open[m][f_offset as usize].push(entry);
    }

    fn run(
        &mut self,
        grid: &Grid,
        start: CellIndex,
        goal: CellIndex,
        distance: &DistanceTable,
        meetings: &Meetings,
    ) -> Option<Vec<CellIndex>> {
        let f_start = distance.get(start);
        let bound = f_start.saturating_add(GUIDE_MARGIN);
        self.push(0, 0, (0, start, start));
        let (mut m, mut fo) = (0usize, 0usize);
        let mut found = false;
        loop {
            let Some((g, cell, parent)) = self.open.get_mut(m).and_then(|b| b[fo].pop()) else {
                fo += 1;
                if fo > GUIDE_MARGIN as usize {
                    fo = 0;
                    m += 1;
                    if m >= self.open.len() {
                        break;
                    }
                }
                continue;
            };
            if self.parent[cell as usize] != NO_CELL {
                continue;
            }
            self.parent[cell as usize] = parent;
            self.touched.push(cell);
            if cell == goal {
                found = true;
                break;
            }
            for next in grid.neighbours(cell) {
                let h = distance.get(next);
                if next == start || self.parent[next as usize] != NO_CELL || g + 1 + h > bound {
                    continue;
                }
                let met = m as u32 + meetings.of_move(cell, next, g);
                self.push(met, g + 1 + h - f_start, (g + 1, next, cell));
            }
        }
        for buckets in &mut self.open {
            buckets.iter_mut().for_each(Vec::clear);
        }
        let path = found.then(|| {
            let mut path = vec![goal];
            let mut at = goal;
            while at != start {
                at = self.parent[at as usize];
                path.push(at);
            }
            path.reverse();
            path
        });
        for &c in &self.touched {
            self.parent[c as usize] = NO_CELL;
        }
        self.touched.clear();
        path
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::{test_grid, Cell};

    /// A robot's guide path, from its start along `next`.
    fn follow(guides: &Guides, robot: usize, start: CellIndex, goal: CellIndex) -> Vec<CellIndex> {
        let mut path = vec![start];
        while let Some(next) = guides.next(robot, *path.last().unwrap()) {
            path.push(next);
            assert!(path.len() < 50, "a guide path ends");
        }
        assert_eq!(path.last(), Some(&goal));
        path
    }

    #[test]
    fn two_robots_crossing_in_the_middle_get_guides_that_never_meet() {
        // Both shortest ways cross the centre (2, 2) at step 2; one of them goes round.
        let grid = test_grid(&[".....", ".....", ".....", ".....", "....."]);
        let cell = |x, y| grid.index(Cell::new(x, y));
        let starts = [cell(0, 2), cell(2, 0)];
        let goals = [cell(4, 2), cell(2, 4)];
        let distance: Vec<_> = goals
            .iter()
            .map(|&g| Arc::new(DistanceTable::new(&grid, g)))
            .collect();
        let guides = guides(&grid, &starts, &goals, &distance, 0, &mut || true);
        let a = follow(&guides, 0, starts[0], goals[0]);
        let b = follow(&guides, 1, starts[1], goals[1]);
        for t in 0..a.len().max(b.len()) {
            let at = |p: &[CellIndex]| p[t.min(p.len() - 1)];
            assert_ne!(at(&a), at(&b), "both on one cell at step {t}: {a:?} {b:?}");
        }
        assert!(a.len() + b.len() <= 5 + 5 + 2 * GUIDE_MARGIN as usize);
        // Off its guide path a robot has no guide cell.
        assert_eq!(guides.next(0, cell(0, 0)), None);
    }
}
