//! The waypoint tracker: from a pose and a target point to wheel speeds.
//!
//! The law is the study's: heading error e = wrap(atan2(target − position) − heading), turn
//! rate from the heading PID, forward speed proportional to the distance (capped by the
//! body's top speed) and faded out as |e| grows, so a robot that faces away first turns in
//! place and then drives, instead of sweeping a wide arc through a neighbouring cell.

use std::f64::consts::FRAC_PI_3;

use nalgebra::Point2;

use super::diff_drive::{DiffDrive, WheelSpeeds};
use super::params::{BodyParams, ControllerGains};
use super::pid::Pid;
use super::pose::{wrap_angle_rad, Pose};

/// The tracker's settings beyond the PID gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerSettings {
    /// Forward speed per metre of distance to the target. Above 1/dt the discrete loop
    /// overshoots: keep it under control_hz (8 at 20 Hz moves 40 % of the gap per tick).
    pub speed_gain_per_s: f64,
    /// `None` drives up to the body's top speed (both wheels at their limit).
    pub max_speed_m_s: Option<f64>,
    /// Within this distance the target counts as reached and the body stops translating.
    pub arrive_tolerance_m: f64,
    /// The forward speed fades from full at e = 0 to zero at this heading error and stays
    /// zero above it (turn in place).
    pub turn_in_place_above_rad: f64,
    /// Clamp on the heading PID's ∫e dt (rad·s).
    pub integral_limit_rad_s: f64,
    /// A requested facing counts as reached within this angle.
    pub facing_tolerance_rad: f64,
}

impl Default for TrackerSettings {
    fn default() -> Self {
        Self {
            speed_gain_per_s: 8.0,
            max_speed_m_s: None,
            arrive_tolerance_m: 0.03,
            turn_in_place_above_rad: FRAC_PI_3,
            integral_limit_rad_s: 0.5,
            facing_tolerance_rad: 0.03,
        }
    }
}

/// Where the tracker should go, and optionally which way to face once there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    pub point_m: Point2<f64>,
    /// When set, a body that has reached `point_m` turns in place to this heading. The plan
    /// follower sets it to the direction of the next move while the body waits on a cell,
    /// so it leaves on time instead of turning first and lagging behind its schedule.
    pub facing_rad: Option<f64>,
}

impl Target {
    /// A target to drive to, with no heading to face on arrival.
    pub const fn point(point_m: Point2<f64>) -> Self {
        Self {
            point_m,
            facing_rad: None,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    Drive,
    Face,
    Still,
}

/// Follows a target point with one body. Call [`WaypointTracker::command`] once per control
/// tick with the latest pose; it keeps the PID's state between calls.
#[derive(Debug, Clone)]
pub struct WaypointTracker {
    drive: DiffDrive,
    pid: Pid,
    settings: TrackerSettings,
    max_speed_m_s: f64,
    /// For the derivative on the measurement: the heading at the previous tick.
    previous_heading_rad: Option<f64>,
    mode: Mode,
}

impl WaypointTracker {
    /// A tracker for a body of `body`'s size and wheels, with the heading PID of `gains`.
    pub fn new(body: &BodyParams, gains: &ControllerGains, settings: TrackerSettings) -> Self {
        let drive = DiffDrive::from(body);
        let top_m_s = drive.top_speed_m_s();
        Self {
            drive,
            pid: Pid::from_gains(gains).with_integral_limit(settings.integral_limit_rad_s),
            max_speed_m_s: settings.max_speed_m_s.map_or(top_m_s, |v| v.min(top_m_s)),
            settings,
            previous_heading_rad: None,
            mode: Mode::Still,
        }
    }

    /// The body's differential drive.
    pub fn drive(&self) -> &DiffDrive {
        &self.drive
    }

    /// The tracker's settings.
    pub fn settings(&self) -> &TrackerSettings {
        &self.settings
    }

    /// True when the last command found the body within the arrive tolerance of its target.
    pub fn is_at_target(&self) -> bool {
        self.mode != Mode::Drive
    }

    /// Forgets the controller's history (PID state, previous heading), e.g. after the
    /// body was teleported or the robot restarted.
    pub fn reset(&mut self) {
        self.pid.reset();
        self.previous_heading_rad = None;
        self.mode = Mode::Still;
    }

    /// Wheel speeds that move the body at `pose` toward `target_m`, for a control period of
    /// `dt_s`. Stops within the arrive tolerance; a non-finite pose or target stops.
    pub fn command(&mut self, pose: Pose, target_m: Point2<f64>, dt_s: f64) -> WheelSpeeds {
        self.command_target(pose, Target::point(target_m), dt_s)
    }

    /// As [`WaypointTracker::command`], turning in place to `target.facing_rad` (if set)
    /// once the point is reached.
    pub fn command_target(&mut self, pose: Pose, target: Target, dt_s: f64) -> WheelSpeeds {
        let distance_m = pose.distance_m(target.point_m);
        if !(pose.is_finite() && distance_m.is_finite()) {
            self.reset();
            return WheelSpeeds::STOP;
        }
        // Derivative on the measured heading, not on the error: the bearing to the target
        // jumps when the target moves on to the next cell, and that jump must not kick.
        let heading_rate_rad_s = match self.previous_heading_rad {
            Some(previous) if dt_s > 0.0 => wrap_angle_rad(pose.heading_rad() - previous) / dt_s,
            _ => 0.0,
        };
        self.previous_heading_rad = Some(pose.heading_rad());

        if distance_m <= self.settings.arrive_tolerance_m {
            let facing_error_rad = target
                .facing_rad
                .filter(|f| f.is_finite())
                .map(|f| wrap_angle_rad(f - pose.heading_rad()))
                .filter(|e| e.abs() > self.settings.facing_tolerance_rad);
            return match facing_error_rad {
                Some(error_rad) => {
                    self.enter(Mode::Face);
                    let omega = self
                        .pid
                        .update_with_rate(error_rad, -heading_rate_rad_s, dt_s);
                    self.drive.wheels_for(0.0, omega)
                }
                None => {
                    self.enter(Mode::Still);
                    WheelSpeeds::STOP
                }
            };
        }

        self.enter(Mode::Drive);
        // The heading error is the target's bearing as the body sees it.
        let in_body_m = pose.to_body(target.point_m);
        let error_rad = in_body_m.y.atan2(in_body_m.x);
        let omega_rad_s = self
            .pid
            .update_with_rate(error_rad, -heading_rate_rad_s, dt_s);
        let v_m_s = (self.settings.speed_gain_per_s * distance_m).min(self.max_speed_m_s)
            * self.heading_fade(error_rad);
        self.drive.wheels_for(v_m_s, omega_rad_s)
    }

    /// 1 when facing the target, falling with cos e to 0 at the turn-in-place angle.
    fn heading_fade(&self, error_rad: f64) -> f64 {
        let cos_limit = self.settings.turn_in_place_above_rad.cos();
        if error_rad.abs() >= self.settings.turn_in_place_above_rad || cos_limit >= 1.0 {
            return 0.0;
        }
        ((error_rad.cos() - cos_limit) / (1.0 - cos_limit)).clamp(0.0, 1.0)
    }

    /// The PID integrates one error at a time; a new kind of error starts it afresh.
    fn enter(&mut self, mode: Mode) {
        if mode != self.mode {
            self.pid.reset();
            self.mode = mode;
        }
    }
}

#[cfg(test)]
mod tests {
    use std::f64::consts::{PI, TAU};

    use super::*;

    fn tracker() -> WaypointTracker {
        WaypointTracker::new(
            &BodyParams::default(),
            &ControllerGains::default(),
            TrackerSettings::default(),
        )
    }

    /// Drives a body toward `target_m` at the default control rate; returns the final pose
    /// and every pose on the way.
    fn drive_to(start: Pose, target_m: Point2<f64>, seconds: f64) -> (Pose, Vec<Pose>) {
        let mut t = tracker();
        let dt_s = 1.0 / ControllerGains::default().control_hz;
        let mut pose = start;
        let mut trail = vec![pose];
        for _ in 0..(seconds / dt_s).round() as usize {
            let wheels = t.command(pose, target_m, dt_s);
            assert!(wheels.max_abs_rad_s() <= t.drive().max_wheel_speed_rad_s() + 1e-9);
            pose = t.drive().integrate(pose, wheels, dt_s);
            trail.push(pose);
        }
        (pose, trail)
    }

    #[test]
    fn reaches_the_next_cell_from_any_heading_without_leaving_the_two_cells() {
        // Start at the centre of cell (1, 1), target the centre of (2, 1): the body must
        // stay inside cells (1, 1) and (2, 1) (x in [1, 3], y in [1, 2]) all the way.
        for k in 0..16 {
            let heading = -PI + TAU * k as f64 / 16.0 + 0.01;
            let goal_m = Point2::new(2.5, 1.5);
            let (end, trail) = drive_to(Pose::new(1.5, 1.5, heading), goal_m, 1.5);
            assert!(end.distance_m(goal_m) <= 0.03, "heading {heading}: {end:?}");
            for p in trail {
                assert!(
                    (1.0..=3.0).contains(&p.x_m()) && (1.0..=2.0).contains(&p.y_m()),
                    "heading {heading}: left the cells at {p:?}"
                );
                // The body disc itself must not reach into cell (3, 1).
                assert!(p.x_m() + 0.3 <= 3.0 + 1e-9, "overshoot at {p:?}");
            }
        }
    }

    #[test]
    fn faces_away_turns_in_place_first() {
        let mut t = tracker();
        let pose = Pose::new(0.5, 0.5, PI);
        let wheels = t.command(pose, Point2::new(1.5, 0.5), 0.05);
        let (v, omega) = t.drive().body_velocity(wheels);
        assert!(v.abs() < 1e-12 && omega.abs() > 1.0, "v {v}, omega {omega}");
    }

    #[test]
    fn stops_within_the_tolerance_and_faces_when_asked() {
        let mut t = tracker();
        let pose = Pose::new(0.5, 0.5, 0.0);
        assert_eq!(
            t.command(pose, Point2::new(0.51, 0.5), 0.05),
            WheelSpeeds::STOP
        );
        assert!(t.is_at_target());
        let mut p = pose;
        let target = Target {
            point_m: Point2::new(0.5, 0.5),
            facing_rad: Some(-PI / 2.0),
        };
        for _ in 0..20 {
            let w = t.command_target(p, target, 0.05);
            let (v, _) = t.drive().body_velocity(w);
            assert!(v.abs() < 1e-12, "facing turns in place");
            p = t.drive().integrate(p, w, 0.05);
        }
        assert!((p.heading_rad() + PI / 2.0).abs() <= 0.03, "{p:?}");
        assert_eq!(t.command_target(p, target, 0.05), WheelSpeeds::STOP);
    }

    #[test]
    fn a_bad_pose_stops() {
        let mut t = tracker();
        let w = t.command(Pose::new(f64::NAN, 0.5, 0.0), Point2::new(1.5, 0.5), 0.05);
        assert_eq!(w, WheelSpeeds::STOP);
    }
}
