//! Driving one robot body: its parameters and the ranges they must lie in ([`BodyParams`],
//! [`ControllerGains`]), differential-drive kinematics, the heading PID, the waypoint
//! tracker and the helper that turns a plan into a moving target point.
//!
//! This layer is pure: no clock, no IO, no iceoryx2. Every function takes the sim time or the
//! time step it works for, so the robot process, the simulator and the tests all drive it the
//! same way. The robot process uses [`PlanFollower`] and [`WaypointTracker`] to compute wheel
//! speeds; the simulator uses [`DiffDrive::integrate`] to move bodies with them, so both ends
//! agree on the kinematics by construction.
//!
//! Frames: world x to the right, y downward (rows), metres; cell (x, y) has its centre at
//! ((x+0.5)·cell_m, (y+0.5)·cell_m); headings are radians from +x toward +y, normalised to
//! (-π, π]. In this frame the usual unicycle equations x' = v cos θ, y' = v sin θ, θ' = ω hold.
//! A pose is an `Isometry2` (the body's frame in the world), a position a `Point2` and a
//! move or velocity a `Vector2` (nalgebra), so that a point is never used as a vector.

mod diff_drive;
mod params;
mod pid;
mod plan_follower;
mod pose;
mod tracker;

pub use diff_drive::{DiffDrive, WheelSpeeds};
pub use params::{
    check_pace, BodyParams, ControllerGains, Limits, ParamError, Shown, MIN_TICKS_PER_STEP,
};
pub use pid::{Pid, PidTerms};
pub use plan_follower::{PlanFollower, DEFAULT_TRAVEL_FRACTION};
pub use pose::{
    cell_centre_m, cell_containing, hold_point_m, stands_on, wrap_angle_rad, Pose,
    STANDS_ON_FRACTION,
};
pub use tracker::{Target, TrackerSettings, WaypointTracker};

/// Everything that can be wrong with the values this layer is built from.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    #[error("the body's {name} is {value}, but it must be a positive number")]
    BadBody { name: &'static str, value: f64 },
    #[error("the plan has no cells; a robot without a plan holds its cell instead")]
    EmptyPlan,
    #[error("the plan's {name} is {value}, but it must be a positive number")]
    BadPlanTiming { name: &'static str, value: f64 },
    #[error("the plan's start time t0_s is {value}, but it must be a finite number")]
    BadPlanStart { value: f64 },
    #[error("the travel fraction is {value}, but it must be above 0 and at most 1")]
    BadTravelFraction { value: f64 },
}

#[cfg(test)]
mod closed_loop_tests {
    use super::*;
    use crate::map::Cell;
    use nalgebra::{Point2, Vector2};

    /// Distance from `p` to the segment a–b.
    fn to_segment_m(p: Point2<f64>, a: Point2<f64>, b: Point2<f64>) -> f64 {
        let along: Vector2<f64> = b - a;
        let length2 = along.norm_squared();
        let s = if length2 == 0.0 {
            0.0
        } else {
            ((p - a).dot(&along) / length2).clamp(0.0, 1.0)
        };
        nalgebra::distance(&p, &(a + along * s))
    }

    #[test]
    fn a_body_follows_an_l_shaped_plan_on_the_default_gains_and_arrives_on_time() {
        // Right along row 1, a wait, then down column 4, then right again.
        let cells: Vec<Cell> = [
            (1, 1),
            (2, 1),
            (3, 1),
            (4, 1),
            (4, 1),
            (4, 2),
            (4, 3),
            (5, 3),
        ]
        .iter()
        .map(|&(x, y)| Cell::new(x, y))
        .collect();
        let (t0_s, step_s, cell_m) = (1.0, 1.0, 1.0);
        let body = BodyParams::default();
        let gains = ControllerGains::default();
        let dt_s = 1.0 / gains.control_hz;
        let mut follower = PlanFollower::new(cells.clone(), t0_s, step_s, cell_m).unwrap();
        let mut tracker = WaypointTracker::new(&body, &gains, TrackerSettings::default());
        let drive = DiffDrive::from(&body);
        let centres: Vec<Point2<f64>> = cells.iter().map(|c| cell_centre_m(*c, cell_m)).collect();
        let mut pose = Pose::at_cell(cells[0], cell_m);
        let mut worst_off_path_m: f64 = 0.0;
        let mut worst_on_time_m: f64 = 0.0;
        let ticks = (12.0 / dt_s) as usize;
        for tick in 0..ticks {
            let time_s = tick as f64 * dt_s;
            // The plan puts the robot on cells[k] at t0 + k·step_s: check it is there.
            let k = ((time_s - t0_s) / step_s).round();
            if (time_s - (t0_s + k * step_s)).abs() < dt_s / 2.0 && k >= 0.0 {
                let centre = centres[(k as usize).min(cells.len() - 1)];
                worst_on_time_m = worst_on_time_m.max(pose.distance_m(centre));
            }
            let target = follower.target(time_s, true);
            let wheels = tracker.command_target(pose, target, dt_s);
            assert!(wheels.max_abs_rad_s() <= body.max_wheel_speed_rad_s + 1e-9);
            pose = drive.integrate(pose, wheels, dt_s);
            let off_m = centres
                .windows(2)
                .map(|w| to_segment_m(pose.position_m(), w[0], w[1]))
                .fold(f64::INFINITY, f64::min);
            worst_off_path_m = worst_off_path_m.max(off_m);
        }
        assert!(
            worst_off_path_m <= 0.25,
            "strayed {worst_off_path_m} m off the path"
        );
        assert!(
            worst_on_time_m <= 0.05,
            "at a step's time the body was {worst_on_time_m} m from the plan's cell"
        );
        let goal_m = centres[centres.len() - 1];
        assert!(pose.distance_m(goal_m) <= 0.03, "ended at {pose:?}");
        assert!(follower.is_finished(12.0));
        assert_eq!(follower.delay_s(), 0.0);
    }
}
