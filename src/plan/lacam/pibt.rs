//! PIBT (Okumura et al., AIJ 2022): one step for every robot at once, the configuration
//! generator of LaCAM. Robots choose in priority order; a robot that wants a cell pushes the
//! robot standing there, which inherits its priority and must move first (or the pusher tries
//! its next cell). With the swap rule of LaCAM* (Okumura, IJCAI 2023), two robots that must
//! pass each other in a corridor back off together to a place wide enough.

use std::sync::Arc;

use crate::map::{CellIndex, DistanceTable, Grid, NO_CELL};

use super::super::rng::SplitMix64;
use super::guide::Guides;
use super::NONE;

/// PIBT's working state for one search, reused for every successor it makes.
pub(super) struct Pibt<'a> {
    grid: &'a Grid,
    goals: &'a [CellIndex],
    distance: &'a [Arc<DistanceTable>],
    guides: Option<&'a Guides>,
    /// Per robot: where it stands, and where it goes (`NO_CELL`: not decided yet).
    now: Vec<CellIndex>,
    pub(super) next: Vec<CellIndex>,
    /// Per cell: the robot standing there now, and the robot going there (`NONE`).
    occupied_now: Vec<u32>,
    occupied_next: Vec<u32>,
}

impl<'a> Pibt<'a> {
    pub(super) fn new(
        grid: &'a Grid,
        goals: &'a [CellIndex],
        distance: &'a [Arc<DistanceTable>],
        guides: Option<&'a Guides>,
    ) -> Self {
        let n = goals.len();
        Self {
            grid,
            goals,
            distance,
            guides,
            now: vec![NO_CELL; n],
            next: vec![NO_CELL; n],
            occupied_now: vec![NONE; grid.len()],
            occupied_next: vec![NONE; grid.len()],
        }
    }

    /// Starts a new step from `configuration`: every robot undecided.
    pub(super) fn load(&mut self, configuration: &[CellIndex]) {
        for (robot, &cell) in configuration.iter().enumerate() {
            let before = self.now[robot];
            if before != NO_CELL && self.occupied_now[before as usize] == robot as u32 {
                self.occupied_now[before as usize] = NONE;
            }
            let planned = self.next[robot];
            if planned != NO_CELL {
                self.occupied_next[planned as usize] = NONE;
                self.next[robot] = NO_CELL;
            }
            self.now[robot] = cell;
            self.occupied_now[cell as usize] = robot as u32;
        }
    }

    /// Fixes robot `who` to move to `cell` (a low-level constraint); `false` when that
    /// collides with a robot fixed before.
    pub(super) fn fix(&mut self, who: u32, cell: CellIndex) -> bool {
        if self.occupied_next[cell as usize] != NONE {
            return false;
        }
        // The robot on the target cell must not be moving into this robot's cell.
        let from = self.now[who as usize];
        let into_from = self.occupied_next[from as usize];
        if into_from != NONE && into_from == self.occupied_now[cell as usize] {
            return false;
        }
        self.next[who as usize] = cell;
        self.occupied_next[cell as usize] = who;
        true
    }

    /// Decides every robot not fixed, in `order` (highest priority first); `false` when some
    /// robot finds no move.
    pub(super) fn step(&mut self, order: &[u32], rng: &mut SplitMix64) -> bool {
        for &robot in order {
            if self.next[robot as usize] == NO_CELL && !self.pibt(robot, rng) {
                return false;
            }
        }
        true
    }

    /// PIBT for one robot: the next cell of its guide path when it stands on it, else the
    /// free move closest to its goal (random among equals), pushing a robot that stands there
    /// to move first; `false` when every move is taken.
    ///
    /// With the swap rule: when this robot and a robot in its way must pass each other in a
    /// corridor, where pushing alone would shuttle them back and forth, it instead backs off
    /// (its moves in reverse order) and pulls the other robot behind it, until they reach a
    /// place wide enough to pass.
    fn pibt(&mut self, robot: u32, rng: &mut SplitMix64) -> bool {
        let r = robot as usize;
        let from = self.now[r];
        let mut moves = [(0f32, NO_CELL); 5];
        let mut count = 0;
        let around = self.grid.adjacency()[from as usize];
        let guided = self.guides.and_then(|g| g.next(r, from));
        for cell in around.into_iter().chain([from]) {
            if cell != NO_CELL {
                let jitter = (rng.next_u64() >> 40) as f32 / (1u64 << 24) as f32;
                let key = if guided == Some(cell) {
                    -1.0
                } else {
                    self.distance[r].get(cell) as f32 + jitter
                };
                moves[count] = (key, cell);
                count += 1;
            }
        }
        moves[..count].sort_by(|a, b| a.0.total_cmp(&b.0));
        let partner = self.swap_partner(robot, moves[0].1);
        if partner != NONE {
            moves[..count].reverse();
        }
        for (k, &(_, cell)) in moves[..count].iter().enumerate() {
            if self.occupied_next[cell as usize] != NONE {
                continue;
            }
            let there = self.occupied_now[cell as usize];
            // No swap with a robot already moving into this robot's cell.
            if there != NONE && self.next[there as usize] == from {
                continue;
            }
            self.occupied_next[cell as usize] = robot;
            self.next[r] = cell;
            if there != NONE
                && there != robot
                && self.next[there as usize] == NO_CELL
                && !self.pibt(there, rng)
            {
                continue;
            }
            if k == 0
                && partner != NONE
                && self.next[partner as usize] == NO_CELL
                && self.occupied_next[from as usize] == NONE
            {
                self.next[partner as usize] = from;
                self.occupied_next[from as usize] = partner;
            }
            return true;
        }
        self.occupied_next[from as usize] = robot;
        self.next[r] = from;
        false
    }

    /// The robot that `robot` should pull behind it instead of pushing, if any: the robot on
    /// its best move when the two must swap and can (case a/b of LaCAM*), or a robot next to
    /// it that can only get past by following it towards its best move (case c).
    fn swap_partner(&self, robot: u32, best: CellIndex) -> u32 {
        let from = self.now[robot as usize];
        if best == from {
            return NONE;
        }
        let ahead = self.occupied_now[best as usize];
        if ahead != NONE
            && self.next[ahead as usize] == NO_CELL
            && self.swap_required(robot, ahead, from, best)
            && self.swap_possible(best, from)
        {
            return ahead;
        }
        for cell in self.grid.neighbours(from) {
            let beside = self.occupied_now[cell as usize];
            if beside == NONE || cell == best {
                continue;
            }
            if self.swap_required(beside, robot, from, best) && self.swap_possible(best, from) {
                return beside;
            }
        }
        NONE
    }

    /// The ways on from `cell` other than back to `came_from`, not counting dead ends where a
    /// robot sits on its own goal: how many, and one of them.
    fn ways_on(&self, cell: CellIndex, came_from: CellIndex) -> (usize, CellIndex) {
        let mut ways = 0;
        let mut one = NO_CELL;
        for next in self.grid.neighbours(cell) {
            let parked = self.grid.neighbours(next).count() == 1 && {
                let on = self.occupied_now[next as usize];
                on != NONE && self.goals[on as usize] == next
            };
            if next != came_from && !parked {
                ways += 1;
                one = next;
            }
        }
        (ways, one)
    }

    /// Whether `pusher` (at `pusher_at`) heading through `puller_at` must swap with the robot
    /// there, `puller`: true when the corridor ahead has no place to step aside before the
    /// pusher would have passed, and each robot wants to be where the other is.
    fn swap_required(
        &self,
        pusher: u32,
        puller: u32,
        pusher_at: CellIndex,
        puller_at: CellIndex,
    ) -> bool {
        let to_pusher_goal = &self.distance[pusher as usize];
        let to_puller_goal = &self.distance[puller as usize];
        let (mut behind, mut ahead) = (pusher_at, puller_at);
        while to_pusher_goal.get(ahead) < to_pusher_goal.get(behind) {
            let (ways, one) = self.ways_on(ahead, behind);
            if ways >= 2 {
                return false;
            }
            if ways == 0 {
                break;
            }
            (behind, ahead) = (ahead, one);
        }
        to_puller_goal.get(behind) < to_puller_goal.get(ahead)
            && (to_pusher_goal.get(behind) == 0
                || to_pusher_goal.get(ahead) < to_pusher_goal.get(behind))
    }

    /// Whether backing from `puller_at` away from `pusher_at` reaches a cell with room to
    /// pass (two ways on) before a dead end or a loop back.
    fn swap_possible(&self, pusher_at: CellIndex, puller_at: CellIndex) -> bool {
        let (mut behind, mut ahead) = (pusher_at, puller_at);
        for _ in 0..self.grid.len() {
            if ahead == pusher_at {
                return false;
            }
            let (ways, one) = self.ways_on(ahead, behind);
            if ways >= 2 {
                return true;
            }
            if ways == 0 {
                return false;
            }
            (behind, ahead) = (ahead, one);
        }
        false
    }
}
