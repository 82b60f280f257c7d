//! From a plan (one cell per step from the epoch's start time t0) to the point the tracker
//! should aim at, at a given sim time.
//!
//! The plan puts the robot on `cells[k]` at time t0 + k·step_s, so the move into `cells[k]`
//! happens during the step before: the target is a "carrot" that slides from one cell centre
//! to the next from t0 + (k−1)·step_s, arrives after `travel_fraction` of a step, and rests
//! on the centre; the body, a little behind the carrot, is on the cell by its time.
//! Sliding, rather than jumping to the next centre, keeps every body on the schedule the
//! reservations were made for, and every robot follows the same profile: a robot that follows
//! another one into its cell stays a cell behind it. While the carrot rests, the target asks
//! the body to face its next move (see [`Target::facing_rad`]), so it leaves on time.
//!
//! The caller may hold the robot back: a step is only started when the caller says the
//! robot may enter its cell (the runtime's action-dependency check). A held robot waits on
//! its current cell centre, and its later steps start late by as much; a robot that is late
//! passes its plan's wait steps without waiting, so it catches up with its schedule.

use crate::map::Cell;

use super::pose::cell_centre_m;
use super::tracker::Target;
use super::ControlError;

/// The carrot crosses a cell in half a step: a body at the default top speed of 2 m/s keeps
/// up with it on 1 m cells at 1 s steps, and it has the rest of the step to settle and turn.
pub const DEFAULT_TRAVEL_FRACTION: f64 = 0.5;

/// A start this close after its due time counts as on time: the caller's ticks are not
/// aligned with the plan's steps, and a tick-late start must not shift the whole schedule.
const ON_TIME_SLACK_STEPS: f64 = 0.1;

/// One robot's progress along one plan.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanFollower {
    cells: Vec<Cell>,
    t0_s: f64,
    step_s: f64,
    cell_m: f64,
    travel_fraction: f64,
    /// The step whose cell the carrot is moving into or resting on.
    step: usize,
    /// When the carrot left `cells[step - 1]`; `None` for step 0, which it rests on from
    /// the beginning.
    segment_start_s: Option<f64>,
    /// The next step is due but the caller held the robot back at the last call.
    waiting: bool,
}

impl PlanFollower {
    /// A follower at step 0 of `cells`, whose step k is due at `t0_s + k·step_s`.
    pub fn new(
        cells: Vec<Cell>,
        t0_s: f64,
        step_s: f64,
        cell_m: f64,
    ) -> Result<Self, ControlError> {
        if cells.is_empty() {
            return Err(ControlError::EmptyPlan);
        }
        if !t0_s.is_finite() {
            return Err(ControlError::BadPlanStart { value: t0_s });
        }
        for (name, value) in [("step_s", step_s), ("cell_m", cell_m)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(ControlError::BadPlanTiming { name, value });
            }
        }
        Ok(Self {
            cells,
            t0_s,
            step_s,
            cell_m,
            travel_fraction: DEFAULT_TRAVEL_FRACTION,
            step: 0,
            segment_start_s: None,
            waiting: false,
        })
    }

    /// The same follower with the carrot crossing a cell in `fraction` of a step, in (0, 1].
    pub fn with_travel_fraction(mut self, fraction: f64) -> Result<Self, ControlError> {
        if !(fraction > 0.0 && fraction <= 1.0) {
            return Err(ControlError::BadTravelFraction { value: fraction });
        }
        self.travel_fraction = fraction;
        Ok(self)
    }

    /// The path, one cell per step.
    pub fn cells(&self) -> &[Cell] {
        &self.cells
    }

    /// The sim time of step 0.
    pub fn t0_s(&self) -> f64 {
        self.t0_s
    }

    /// The step whose cell the robot is moving into or standing on: the last step started.
    pub fn step(&self) -> usize {
        self.step
    }

    /// The cell of [`PlanFollower::step`].
    pub fn cell(&self) -> Cell {
        self.cells[self.step]
    }

    /// The step the robot would start next, `None` after the last one. This is the step
    /// the caller's `may_enter_next` answers for.
    pub fn next_step(&self) -> Option<usize> {
        (self.step + 1 < self.cells.len()).then_some(self.step + 1)
    }

    /// True while the next step is due and the caller holds the robot back.
    pub fn is_waiting(&self) -> bool {
        self.waiting
    }

    /// When the plan puts the robot on `cells[step]`.
    pub fn scheduled_s(&self, step: usize) -> f64 {
        self.t0_s + step as f64 * self.step_s
    }

    /// When the move into `cells[step]` is due to start: one step before its time.
    pub fn start_due_s(&self, step: usize) -> f64 {
        self.scheduled_s(step) - self.step_s
    }

    /// How much later than planned the current step started (0 when on time).
    pub fn delay_s(&self) -> f64 {
        self.segment_start_s
            .map_or(0.0, |start| (start - self.start_due_s(self.step)).max(0.0))
    }

    /// True when the last step has started and the carrot rests on its cell: from here on
    /// the robot only holds its goal.
    pub fn is_finished(&self, time_s: f64) -> bool {
        self.next_step().is_none() && time_s >= self.segment_end_s()
    }

    /// The target for `time_s`. Starts the next step when it is due and `may_enter_next`
    /// allows it (at most one step per call: the caller's answer is for
    /// [`PlanFollower::next_step`] only). Call it once per control tick with a
    /// non-decreasing time.
    pub fn target(&mut self, time_s: f64, may_enter_next: bool) -> Target {
        self.waiting = false;
        if let Some(next) = self.next_step() {
            let earliest_s = self.start_due_s(next).max(self.segment_end_s());
            if time_s >= earliest_s {
                if may_enter_next {
                    let slack_s = ON_TIME_SLACK_STEPS * self.step_s;
                    let start_s = if time_s - earliest_s <= slack_s {
                        earliest_s
                    } else {
                        time_s
                    };
                    self.step = next;
                    self.segment_start_s = Some(start_s);
                } else {
                    self.waiting = true;
                }
            }
        }
        self.target_now(time_s)
    }

    /// The target at `time_s` without starting a step.
    pub fn target_now(&self, time_s: f64) -> Target {
        let to_m = cell_centre_m(self.cells[self.step], self.cell_m);
        let progress = match self.segment_start_s {
            Some(start_s) if self.is_move(self.step) => {
                ((time_s - start_s) / self.travel_s()).clamp(0.0, 1.0)
            }
            _ => 1.0,
        };
        if progress < 1.0 {
            let from_m = cell_centre_m(self.cells[self.step - 1], self.cell_m);
            return Target::point(from_m + (to_m - from_m) * progress);
        }
        let here = self.cells[self.step];
        let facing_rad = self.cells[self.step..]
            .iter()
            .find(|c| **c != here)
            .map(|next| {
                let move_m = cell_centre_m(*next, self.cell_m) - to_m;
                move_m.y.atan2(move_m.x)
            });
        Target {
            point_m: to_m,
            facing_rad,
        }
    }

    fn travel_s(&self) -> f64 {
        self.travel_fraction * self.step_s
    }

    /// Step `step` moves to another cell (a wait step does not).
    fn is_move(&self, step: usize) -> bool {
        step > 0 && self.cells[step] != self.cells[step - 1]
    }

    /// When the carrot reaches the current step's cell. A wait step ends when it starts.
    fn segment_end_s(&self) -> f64 {
        match self.segment_start_s {
            None => f64::NEG_INFINITY,
            Some(start_s) if self.is_move(self.step) => start_s + self.travel_s(),
            Some(start_s) => start_s,
        }
    }
}

#[cfg(test)]
mod tests {
    use std::f64::consts::FRAC_PI_2;

    use nalgebra::Point2;

    use super::*;

    fn cells(list: &[(u32, u32)]) -> Vec<Cell> {
        list.iter().map(|&(x, y)| Cell::new(x, y)).collect()
    }

    fn close(a: Point2<f64>, b: (f64, f64)) -> bool {
        (a - Point2::new(b.0, b.1)).norm() < 1e-9
    }

    #[test]
    fn the_carrot_slides_on_schedule_and_rests_facing_the_next_move() {
        let mut f = PlanFollower::new(cells(&[(1, 1), (2, 1), (2, 2)]), 10.0, 1.0, 1.0).unwrap();
        let before = f.target(9.0, true);
        assert!(close(before.point_m, (1.5, 1.5)));
        assert_eq!(before.facing_rad, Some(0.0));
        assert_eq!(f.step(), 0);
        f.target(10.0, true);
        assert!(close(f.target(10.25, true).point_m, (2.0, 1.5)));
        assert_eq!(f.step(), 1);
        assert_eq!(f.target(10.25, true).facing_rad, None, "moving: no facing");
        let resting = f.target(10.75, true);
        assert!(close(resting.point_m, (2.5, 1.5)));
        assert_eq!(
            resting.facing_rad,
            Some(FRAC_PI_2),
            "next move is down (+y)"
        );
        f.target(11.0, true);
        assert!(close(f.target(11.5, true).point_m, (2.5, 2.5)));
        assert!(f.is_finished(11.5));
        assert_eq!(f.target(20.0, true).facing_rad, None);
        assert_eq!(f.delay_s(), 0.0);
    }

    #[test]
    fn a_tick_late_start_keeps_the_schedule() {
        let mut f = PlanFollower::new(cells(&[(0, 0), (1, 0)]), 0.0, 1.0, 1.0).unwrap();
        let t = f.target(0.05, true);
        assert!(close(t.point_m, (0.5 + 0.1, 0.5)), "{t:?}");
        assert_eq!(f.delay_s(), 0.0);
    }

    #[test]
    fn a_held_robot_waits_on_its_cell_then_starts_late() {
        let mut f =
            PlanFollower::new(cells(&[(0, 0), (1, 0), (1, 0), (2, 0)]), 0.0, 1.0, 1.0).unwrap();
        for t in [0.0, 0.5, 1.0] {
            assert!(close(f.target(t, false).point_m, (0.5, 0.5)));
            assert!(f.is_waiting());
            assert_eq!(f.next_step(), Some(1));
        }
        f.target(1.5, true);
        assert!(!f.is_waiting());
        assert_eq!(f.step(), 1);
        assert!((f.delay_s() - 1.5).abs() < 1e-9);
        assert!(close(f.target_now(1.75).point_m, (1.0, 0.5)));
        // Late, it passes the wait step as soon as it has arrived ...
        f.target(2.0, true);
        assert_eq!(f.step(), 2);
        // ... and starts its last move on the next call, counted from when it was due.
        f.target(2.05, true);
        assert_eq!(f.step(), 3);
        assert!(close(f.target_now(2.3).point_m, (2.1, 0.5)));
    }

    #[test]
    fn bad_plans_are_errors() {
        assert_eq!(
            PlanFollower::new(Vec::new(), 0.0, 1.0, 1.0),
            Err(ControlError::EmptyPlan)
        );
        assert!(matches!(
            PlanFollower::new(cells(&[(0, 0)]), 0.0, 0.0, 1.0),
            Err(ControlError::BadPlanTiming { name: "step_s", .. })
        ));
        assert!(matches!(
            PlanFollower::new(cells(&[(0, 0)]), f64::NAN, 1.0, 1.0),
            Err(ControlError::BadPlanStart { .. })
        ));
        let f = PlanFollower::new(cells(&[(0, 0)]), 0.0, 1.0, 1.0).unwrap();
        assert!(f.with_travel_fraction(1.5).is_err());
    }
}
