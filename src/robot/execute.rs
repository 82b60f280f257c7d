//! Executing a plan robustly: the plan follower's target slides along the path's cells on the
//! plan's schedule, the waypoint tracker turns it into wheel speeds, and an action-dependency rule (Hönig et al. 2019) holds the robot before a cell
//! until every robot that the plans put there earlier has left it, as reported by their
//! `status` step reached. A robot that is late therefore costs time, never a collision.

use crate::control::{
    cell_centre_m, wrap_angle_rad, BodyParams, ControlError, ControllerGains, PlanFollower, Pose,
    Target, TrackerSettings, WaypointTracker, WheelSpeeds,
};
use rustc_hash::FxHashMap;

use crate::map::{CellIndex, Grid};

/// Who must have reached which step of their path before this robot may start a move.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dependency {
    /// 0-based robot index; scripted obstacles are numbered after the robots.
    pub robot: usize,
    /// The step of that robot's path that must be reached: the first after it left the cell.
    pub step: u32,
    /// That robot leaves the cell in the very step this robot enters it (it is followed).
    /// Such a dependency also holds when the other robot is going, or is ready to go and so
    /// is everyone it follows in turn (see [`Progress::ready`]): otherwise robots that the
    /// plan rotates around a cycle of cells in one step would each wait for the next for ever.
    pub simultaneous: bool,
}

/// What a robot's status says about its progress in the current epoch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Progress {
    pub reached: u32,
    /// It is moving into its next cell, or that move is due and held back only by robots it
    /// follows in the same step (who stand on their cells).
    pub ready: bool,
}

/// For every step `k` of `mine` that enters a new cell: the dependencies that must hold
/// before the move from step `k - 1` starts. `others[r]` is robot `r`'s path (`None` for this
/// robot itself or a robot that stays put for ever, which the plan already keeps clear of).
pub fn dependencies(mine: &[CellIndex], others: &[Option<&[CellIndex]>]) -> Vec<Vec<Dependency>> {
    // Who visits this robot's cells, and when, in one pass over the other paths (each path
    // once, instead of once per step of this one: with 256 robots that scan was a robot's
    // largest cost when execution begins, and every robot begins at the same moment).
    // A bit per cell up to this robot's largest says whether the cell is one of its own, so
    // that the cells of a thousand other paths are each a bit test, and only the few it
    // shares a map lookup.
    let mut visits: FxHashMap<CellIndex, Vec<(usize, usize)>> = FxHashMap::default();
    let top = mine.iter().copied().max().unwrap_or(0) as usize;
    let mut own = vec![0u64; top / 64 + 1];
    for &c in mine {
        visits.entry(c).or_default();
        own[c as usize / 64] |= 1 << (c % 64);
    }
    let is_own = |c: CellIndex| {
        let c = c as usize;
        c <= top && own[c / 64] & (1 << (c % 64)) != 0
    };
    for (r, path) in others.iter().enumerate() {
        let Some(path) = path else { continue };
        for (t, &c) in path.iter().enumerate() {
            if !is_own(c) {
                continue;
            }
            if let Some(v) = visits.get_mut(&c) {
                v.push((r, t));
            }
        }
    }
    let mut deps = vec![Vec::new(); mine.len()];
    for k in 1..mine.len() {
        let cell = mine[k];
        if cell == mine[k - 1] {
            continue;
        }
        // By robot, then by step: the last visit of each robot before step k.
        let v = &visits[&cell];
        for (i, &(r, t)) in v.iter().enumerate() {
            let last_of_robot = v.get(i + 1).is_none_or(|&(q, u)| q != r || u >= k);
            if t >= k || !last_of_robot {
                continue;
            }
            // A robot that ends on the cell parks there for ever; the plan never sends
            // anyone after it, so there is nothing to wait for.
            let len = others[r].map_or(0, <[CellIndex]>::len);
            if t + 1 < len {
                deps[k].push(Dependency {
                    robot: r,
                    step: (t + 1) as u32,
                    simultaneous: t + 1 == k,
                });
            }
        }
    }
    deps
}

/// The cell-following half of a robot: the plan follower's moving target (held back by the
/// dependencies), the tracker's wheel speeds, and the step the body has reached.
#[derive(Debug, Clone)]
pub struct Execution {
    follower: PlanFollower,
    cells: Vec<CellIndex>,
    deps: Vec<Vec<Dependency>>,
    cell_m: f64,
    width: u32,
    /// The last step whose cell the body has reached (within [`REACH_FRACTION`] of a cell
    /// of its centre): it has then left every cell before.
    reached: u32,
    tracker: WaypointTracker,
    last_command_s: Option<f64>,
    ready: bool,
    /// No further step starts: the robot finishes the move it is in and stops there (a
    /// replan is coming, see [`Execution::halt`]).
    halted: bool,
}

/// A body this close to a cell's centre (in cells) is on that cell.
pub const REACH_FRACTION: f64 = 0.15;

/// A robot held before a move faces it within this angle (rad, about 6°; the tracker turns
/// it to within 0.03): its forward speed then starts at nearly full, as every robot's does.
const READY_FACING_RAD: f64 = 0.1;

/// What one control tick decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    pub wheels: WheelSpeeds,
    /// The next move is due but waits on a dependency.
    pub waiting: bool,
}

impl Execution {
    /// Follows `cells` (one per step from sim time `t0_s`), with `deps` from [`dependencies`].
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        cells: Vec<CellIndex>,
        deps: Vec<Vec<Dependency>>,
        t0_s: f64,
        grid: &Grid,
        step_s: f64,
        cell_m: f64,
        body: &BodyParams,
        gains: &ControllerGains,
    ) -> Result<Self, ControlError> {
        let follower = PlanFollower::new(
            cells.iter().map(|&c| grid.cell(c)).collect(),
            t0_s,
            step_s,
            cell_m,
        )?;
        Ok(Self {
            follower,
            cells,
            deps,
            cell_m,
            width: grid.width(),
            reached: 0,
            tracker: WaypointTracker::new(body, gains, TrackerSettings::default()),
            last_command_s: None,
            ready: false,
            halted: false,
        })
    }

    /// Starts no further step: the robot completes the move it is in (it was allowed to
    /// enter that cell) and rests on it.
    pub fn halt(&mut self) {
        self.halted = true;
    }

    /// The step whose cell the robot is moving into or resting on.
    pub fn current_step(&self) -> u32 {
        self.follower.step() as u32
    }

    /// The cell of [`Execution::current_step`]: where a halted robot comes to rest.
    pub fn current_cell(&self) -> CellIndex {
        self.cells[self.follower.step()]
    }

    /// The body has reached the cell of its current step (and, once halted, rests there).
    pub fn is_settled(&self) -> bool {
        self.reached == self.follower.step() as u32
    }

    pub fn cells(&self) -> &[CellIndex] {
        &self.cells
    }

    /// Replaces the dependencies (another robot's path joined the plan).
    pub fn set_dependencies(&mut self, deps: Vec<Vec<Dependency>>) {
        if deps.len() == self.cells.len() {
            self.deps = deps;
        }
    }

    pub fn step_reached(&self) -> u32 {
        self.reached
    }

    /// The dependencies of the next move (for diagnostics).
    pub fn pending_dependencies(&self) -> &[Dependency] {
        self.follower.next_step().map_or(&[], |k| &self.deps[k])
    }

    pub fn is_waiting(&self) -> bool {
        self.follower.is_waiting()
    }

    /// The body has reached the last step's cell and the schedule is over.
    pub fn is_done(&self, now_s: f64) -> bool {
        self.reached as usize + 1 >= self.cells.len() && self.follower.is_finished(now_s)
    }

    fn centre_m(&self, cell: CellIndex) -> nalgebra::Point2<f64> {
        let c = crate::map::Cell::new(cell % self.width, cell / self.width);
        cell_centre_m(c, self.cell_m)
    }

    /// Moves `reached` up to the last step, up to the current one, whose cell centre the body
    /// is near. Every step since the last one reached is looked at, not only the current
    /// one: a late robot starts each move as soon as its carrot arrives, a quarter of a cell
    /// ahead of its body, so its body passes the centres of its cells while the next step is
    /// already current. Looking at the current step alone, such a robot's `reached` stayed
    /// where its lateness began (in a 1000-robot run on den520d, 27 steps behind its body)
    /// and held back everyone waiting on it: the run took 2,071 s of sim time for a plan of
    /// 402 steps, and 401.6 s with this.
    fn note_reached(&mut self, pose: Pose) {
        let near_m = REACH_FRACTION * self.cell_m;
        let first = self.reached as usize + 1;
        if let Some(j) = (first..=self.follower.step())
            .rev()
            .find(|&j| pose.distance_m(self.centre_m(self.cells[j])) <= near_m)
        {
            self.reached = j as u32;
        }
    }

    /// True while the next move is due and held back only by robots it follows in the same
    /// step (who are on their cells): what others that follow it may go on.
    pub fn is_ready(&self) -> bool {
        self.ready
    }

    /// One control tick at sim time `now_s` with the body at `pose`. `progress_of(r)` is what
    /// robot `r`'s status says about the current epoch; `followed_goes(r, k)` says whether a
    /// robot `r` that this one follows in step `k` is going or will go (see
    /// [`Dependency::simultaneous`]).
    pub fn control(
        &mut self,
        now_s: f64,
        pose: Pose,
        progress_of: &dyn Fn(usize) -> Progress,
        followed_goes: &dyn Fn(usize, u32) -> bool,
    ) -> Command {
        self.note_reached(pose);
        // A move made together with the robots round a cycle waits until this robot faces it
        // (the follower turns a held robot towards its next move), and so does its being
        // ready for the others: they then all set off at once at the same speed and keep
        // their distance, where one that went while the robot ahead still turned in place
        // drove up to it (four robots rotating round a 2 x 2 block came within 0.3 mm).
        let faces = |t: Target| {
            t.facing_rad
                .is_none_or(|f| wrap_angle_rad(f - pose.heading_rad()).abs() <= READY_FACING_RAD)
        };
        let (mut may_enter, mut only_followed) = (!self.halted, !self.halted);
        if let Some(k) = self.follower.next_step().filter(|_| !self.halted) {
            let mut together = false;
            for d in &self.deps[k] {
                let other = progress_of(d.robot);
                if other.reached >= d.step {
                    continue;
                }
                if d.simultaneous {
                    only_followed &= other.reached + 1 == d.step;
                    may_enter &= followed_goes(d.robot, d.step);
                    together = true;
                } else {
                    only_followed = false;
                    may_enter = false;
                }
            }
            if together {
                // It goes when it was ready in the last tick, which is what the others see of
                // it in this world sample: every member then decides on the same readiness
                // of all, and all set off in the same tick. Going as soon as it faced its
                // move, the last member to turn set off a tick before the others, which came
                // within 0.036 m of each other at best and collided in a 1000-robot run.
                may_enter &= self.ready;
            }
        }
        let target = self.follower.target(now_s, may_enter);
        let moving_on = self.cells[self.follower.step()] != self.cells[self.reached as usize];
        // Held, the target is the resting one, which faces the next move.
        self.ready = moving_on || (self.follower.is_waiting() && only_followed && faces(target));
        let dt_s = match self.last_command_s {
            Some(t) if now_s > t => now_s - t,
            _ => 0.0,
        };
        self.last_command_s = Some(now_s);
        Command {
            wheels: self.tracker.command_target(pose, target, dt_s),
            waiting: self.follower.is_waiting(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_follower_waits_until_the_leader_has_left_the_cell() {
        // Leader: 1 -> 2 -> 3 at steps 0..2. Follower: 0 -> 1 -> 2 one step behind.
        let leader = vec![1, 2, 3];
        let follower = vec![0, 1, 2, 3 + 10];
        let deps = dependencies(&follower, &[None, Some(&leader)]);
        assert_eq!(
            deps[1],
            vec![Dependency {
                robot: 1,
                step: 1,
                simultaneous: true
            }]
        );
        assert_eq!(
            deps[2],
            vec![Dependency {
                robot: 1,
                step: 2,
                simultaneous: true
            }]
        );
        assert!(deps[3].is_empty());
    }

    #[test]
    fn a_robot_goes_together_with_a_cycle_only_once_it_faces_its_move() {
        // Robot 0 moves 1 -> 2 as robot 1 leaves 2 in the same step, and the chain of robots
        // ahead comes back to it (`followed_goes`): it may go, but not while it still faces
        // away from its move, or it would drive up to robots that set off facing theirs; and
        // not in the tick it comes to face it, which the others learn of only in the next.
        let grid = crate::map::test_grid(&["...."]);
        let s = crate::map::Scenario::default_scenario();
        let mine = vec![1, 2];
        let deps = dependencies(&mine, &[None, Some(&[2, 3])]);
        assert!(deps[1][0].simultaneous);
        let mut exec =
            Execution::new(mine, deps, 0.0, &grid, 1.0, 1.0, &s.body, &s.controller).unwrap();
        let ahead_ready = |_: usize| Progress {
            reached: 0,
            ready: true,
        };
        let west = Pose::new(1.5, 0.5, std::f64::consts::PI);
        let command = exec.control(0.0, west, &ahead_ready, &|_, _| true);
        assert!(command.waiting, "it set off facing away from its move");
        assert_eq!(exec.current_step(), 0);
        assert!(
            !exec.is_ready(),
            "it told the others it was ready facing away"
        );
        let east = Pose::new(1.5, 0.5, 0.02);
        let command = exec.control(0.05, east, &ahead_ready, &|_, _| true);
        assert!(
            command.waiting,
            "it set off before the others knew it was ready"
        );
        assert_eq!(exec.current_step(), 0);
        assert!(exec.is_ready(), "facing its move, it is ready");
        let command = exec.control(0.1, east, &ahead_ready, &|_, _| true);
        assert!(!command.waiting);
        assert_eq!(exec.current_step(), 1);
        assert!(exec.is_ready());
    }

    #[test]
    fn a_late_robot_reaches_the_cells_its_body_passes_while_its_carrot_is_ahead() {
        // Held 3 s at its start, the robot is late: each move starts as soon as the carrot
        // arrives, and the body passes each centre while the carrot is already in the next
        // cell. Cell 2's centre, passed while step 2 is current, counts as reached.
        let grid = crate::map::test_grid(&["......"]);
        let s = crate::map::Scenario::default_scenario();
        let mine = vec![0, 1, 2, 3, 4];
        let deps = vec![Vec::new(); mine.len()];
        let mut exec =
            Execution::new(mine, deps, 0.0, &grid, 1.0, 1.0, &s.body, &s.controller).unwrap();
        let nobody = |_: usize| Progress::default();
        let no = |_: usize, _: u32| false;
        let east = |x: f64| Pose::new(x, 0.5, 0.0);
        exec.control(3.0, east(0.5), &nobody, &no);
        exec.control(3.5, east(1.3), &nobody, &no);
        exec.control(3.55, east(1.5), &nobody, &no);
        assert_eq!(exec.current_step(), 2, "the carrot has moved on");
        assert_eq!(exec.step_reached(), 1);
        exec.control(4.0, east(2.2), &nobody, &no);
        exec.control(4.05, east(2.45), &nobody, &no);
        assert_eq!(exec.current_step(), 3);
        assert_eq!(
            exec.step_reached(),
            2,
            "its body is on cell 2, and it never counted"
        );
    }

    #[test]
    fn waits_and_parked_robots_add_no_dependency() {
        let parked = vec![5, 5];
        let mine = vec![4, 4, 3];
        let deps = dependencies(&mine, &[None, Some(&parked)]);
        assert!(deps.iter().all(Vec::is_empty));
    }

    /// The rule written out directly: for every step that enters a new cell, every other
    /// robot's last visit of that cell before the step, unless the robot parks there.
    fn dependencies_by_scanning(
        mine: &[CellIndex],
        others: &[Option<&[CellIndex]>],
    ) -> Vec<Vec<Dependency>> {
        let mut deps = vec![Vec::new(); mine.len()];
        for k in 1..mine.len() {
            if mine[k] == mine[k - 1] {
                continue;
            }
            for (r, path) in others.iter().enumerate() {
                let Some(path) = path else { continue };
                let before = &path[..k.min(path.len())];
                if let Some(last) = before.iter().rposition(|&c| c == mine[k]) {
                    if last + 1 < path.len() {
                        deps[k].push(Dependency {
                            robot: r,
                            step: (last + 1) as u32,
                            simultaneous: last + 1 == k,
                        });
                    }
                }
            }
        }
        deps
    }

    #[test]
    fn dependencies_match_the_rule_on_random_walks() {
        // Random walks (with waits) of 12 robots on a 5 x 5 grid, so that cells are
        // revisited, shared and parked on.
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = |n: u64| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed % n
        };
        for _ in 0..200 {
            let walks: Vec<Vec<CellIndex>> = (0..12)
                .map(|_| {
                    let len = 1 + next(30) as usize;
                    let mut cell = next(25) as CellIndex;
                    (0..len)
                        .map(|_| {
                            let (x, y) = (cell % 5, cell / 5);
                            cell = match next(5) {
                                0 if x > 0 => cell - 1,
                                1 if x < 4 => cell + 1,
                                2 if y > 0 => cell - 5,
                                3 if y < 4 => cell + 5,
                                _ => cell,
                            };
                            cell
                        })
                        .collect()
                })
                .collect();
            let others: Vec<Option<&[CellIndex]>> =
                walks.iter().map(|w| Some(w.as_slice())).collect();
            for (me, mine) in walks.iter().enumerate() {
                let mut others = others.clone();
                others[me] = None;
                assert_eq!(
                    dependencies(mine, &others),
                    dependencies_by_scanning(mine, &others)
                );
            }
        }
    }

    #[test]
    fn a_robot_crossing_a_cell_later_does_not_hold_an_earlier_one() {
        let later = vec![9, 9, 9, 1];
        let mine = vec![0, 1, 2];
        let deps = dependencies(&mine, &[None, Some(&later)]);
        assert!(deps[1].is_empty());
    }
}
