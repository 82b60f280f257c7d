//! Differential-drive kinematics: body velocity ↔ wheel speeds, and exact pose integration.
//!
//! Which wheel is "left": the map is seen from above with y pointing down the page, so a
//! positive turn rate (from +x toward +y) is a right turn on the page, and the left wheel
//! runs faster in it. Hence ω = r·(left − right)/L and v = r·(left + right)/2. Both the robot
//! (which computes wheel speeds) and the simulator (which integrates them) use this one type,
//! so the convention cannot drift between them.

use nalgebra::{Isometry2, Vector2};

use super::params::BodyParams;
use super::pose::Pose;
use super::ControlError;

/// Wheel angular speeds; positive drives the body forward.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelSpeeds {
    pub left_rad_s: f64,
    pub right_rad_s: f64,
}

impl WheelSpeeds {
    /// Both wheels still.
    pub const STOP: WheelSpeeds = WheelSpeeds {
        left_rad_s: 0.0,
        right_rad_s: 0.0,
    };

    /// Left and right wheel speeds, rad/s.
    pub const fn new(left_rad_s: f64, right_rad_s: f64) -> Self {
        Self {
            left_rad_s,
            right_rad_s,
        }
    }

    /// Neither speed is NaN or infinite (a received command must be, to be applied).
    pub fn is_finite(&self) -> bool {
        self.left_rad_s.is_finite() && self.right_rad_s.is_finite()
    }

    /// The larger of the two wheel speed magnitudes.
    pub fn max_abs_rad_s(&self) -> f64 {
        self.left_rad_s.abs().max(self.right_rad_s.abs())
    }
}

/// The kinematic model of one body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiffDrive {
    wheel_radius_m: f64,
    axle_length_m: f64,
    max_wheel_speed_rad_s: f64,
}

/// The caller guarantees positive, finite parameters, as [`BodyParams::check`] does; use
/// [`DiffDrive::new`] for values from elsewhere.
impl From<&BodyParams> for DiffDrive {
    fn from(body: &BodyParams) -> Self {
        Self {
            wheel_radius_m: body.wheel_radius_m,
            axle_length_m: body.axle_length_m,
            max_wheel_speed_rad_s: body.max_wheel_speed_rad_s,
        }
    }
}

impl DiffDrive {
    /// A checked model: every value must be positive and finite.
    pub fn new(
        wheel_radius_m: f64,
        axle_length_m: f64,
        max_wheel_speed_rad_s: f64,
    ) -> Result<Self, ControlError> {
        for (name, value) in [
            ("wheel_radius_m", wheel_radius_m),
            ("axle_length_m", axle_length_m),
            ("max_wheel_speed_rad_s", max_wheel_speed_rad_s),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(ControlError::BadBody { name, value });
            }
        }
        Ok(Self {
            wheel_radius_m,
            axle_length_m,
            max_wheel_speed_rad_s,
        })
    }

    /// The magnitude each wheel's speed is clamped to.
    pub fn max_wheel_speed_rad_s(&self) -> f64 {
        self.max_wheel_speed_rad_s
    }

    /// Forward speed with both wheels at their limit.
    pub fn top_speed_m_s(&self) -> f64 {
        self.wheel_radius_m * self.max_wheel_speed_rad_s
    }

    /// Turn rate in place with the wheels at their limit in opposite directions.
    pub fn top_turn_rate_rad_s(&self) -> f64 {
        2.0 * self.wheel_radius_m * self.max_wheel_speed_rad_s / self.axle_length_m
    }

    /// The wheel speeds that give forward speed `v_m_s` and turn rate `omega_rad_s`, scaled
    /// down together when either wheel would pass its limit, so the path's curvature (the
    /// turn ratio) survives and only the pace drops. A non-finite request gives
    /// [`WheelSpeeds::STOP`]: a controller fault must never become a runaway.
    pub fn wheels_for(&self, v_m_s: f64, omega_rad_s: f64) -> WheelSpeeds {
        if !(v_m_s.is_finite() && omega_rad_s.is_finite()) {
            return WheelSpeeds::STOP;
        }
        let half_track_m_s = omega_rad_s * self.axle_length_m / 2.0;
        self.clamp(WheelSpeeds::new(
            (v_m_s + half_track_m_s) / self.wheel_radius_m,
            (v_m_s - half_track_m_s) / self.wheel_radius_m,
        ))
    }

    /// `wheels` scaled down together so that neither passes the limit (see
    /// [`DiffDrive::wheels_for`]); non-finite speeds become [`WheelSpeeds::STOP`].
    pub fn clamp(&self, wheels: WheelSpeeds) -> WheelSpeeds {
        if !wheels.is_finite() {
            return WheelSpeeds::STOP;
        }
        let largest = wheels.max_abs_rad_s();
        if largest <= self.max_wheel_speed_rad_s {
            return wheels;
        }
        let scale = self.max_wheel_speed_rad_s / largest;
        WheelSpeeds::new(wheels.left_rad_s * scale, wheels.right_rad_s * scale)
    }

    /// Each wheel cut to the limit on its own, as a saturated motor does; unlike
    /// [`DiffDrive::clamp`] this changes the turn ratio. Non-finite speeds become zero.
    pub fn saturate(&self, wheels: WheelSpeeds) -> WheelSpeeds {
        let limit = self.max_wheel_speed_rad_s;
        let cut = |w: f64| {
            if w.is_finite() {
                w.clamp(-limit, limit)
            } else {
                0.0
            }
        };
        WheelSpeeds::new(cut(wheels.left_rad_s), cut(wheels.right_rad_s))
    }

    /// `(v_m_s, omega_rad_s)` for the given wheel speeds.
    pub fn body_velocity(&self, wheels: WheelSpeeds) -> (f64, f64) {
        let r = self.wheel_radius_m;
        (
            r * (wheels.left_rad_s + wheels.right_rad_s) / 2.0,
            r * (wheels.left_rad_s - wheels.right_rad_s) / self.axle_length_m,
        )
    }

    /// The pose after driving `wheels` (held constant, used as given: clamp first) for
    /// `dt_s`. Constant wheel speeds trace a circular arc (or a line), which this follows
    /// exactly, so the result does not depend on how finely the caller steps time.
    pub fn integrate(&self, pose: Pose, wheels: WheelSpeeds, dt_s: f64) -> Pose {
        let (v_m_s, omega_rad_s) = self.body_velocity(wheels);
        let turn_rad = omega_rad_s * dt_s;
        // The move in the body's frame at the start: along the chord of the arc, which
        // leaves at half the turn. Below this turn the arc's radius v/ω loses precision to
        // cancellation, and the chord of a line is the line.
        let chord_m: Vector2<f64> = if turn_rad.abs() < 1e-9 {
            let half = turn_rad / 2.0;
            Vector2::new(half.cos(), half.sin()) * (v_m_s * dt_s)
        } else {
            let radius_m = v_m_s / omega_rad_s;
            Vector2::new(turn_rad.sin(), 1.0 - turn_rad.cos()) * radius_m
        };
        let mut moved = pose.in_world * Isometry2::new(chord_m, turn_rad);
        // Products of unit complex numbers drift off the unit circle by a rounding error
        // each; over a long run that would scale every later move.
        moved.rotation.renormalize_fast();
        Pose { in_world: moved }
    }
}

#[cfg(test)]
mod tests {
    use std::f64::consts::{FRAC_PI_2, PI};

    use super::*;

    fn body() -> DiffDrive {
        DiffDrive::from(&BodyParams::default())
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn equal_wheels_drive_straight_along_the_heading() {
        let d = body();
        let w = d.wheels_for(1.0, 0.0);
        assert!(close(w.left_rad_s, w.right_rad_s));
        let p = d.integrate(Pose::new(1.0, 2.0, FRAC_PI_2), w, 0.5);
        // Heading +π/2 points down the rows (+y).
        assert!(close(p.x_m(), 1.0) && close(p.y_m(), 2.5) && close(p.heading_rad(), FRAC_PI_2));
    }

    #[test]
    fn opposite_wheels_turn_in_place() {
        let d = body();
        let w = d.wheels_for(0.0, 2.0);
        assert!(close(w.left_rad_s, -w.right_rad_s));
        assert!(
            w.left_rad_s > 0.0,
            "a turn toward +y runs the left wheel forward"
        );
        let p = d.integrate(Pose::new(1.0, 1.0, 0.0), w, 0.25);
        assert!(close(p.x_m(), 1.0) && close(p.y_m(), 1.0) && close(p.heading_rad(), 0.5));
        assert_eq!(d.body_velocity(w), (0.0, 2.0));
    }

    #[test]
    fn constant_wheels_trace_the_exact_arc() {
        let d = body();
        // Radius 1 m: a quarter circle from (0, 0) heading +x ends at (1, 1) heading +y.
        let w = d.wheels_for(1.0, 1.0);
        let p = d.integrate(Pose::new(0.0, 0.0, 0.0), w, FRAC_PI_2);
        assert!(close(p.x_m(), 1.0) && close(p.y_m(), 1.0) && close(p.heading_rad(), FRAC_PI_2));
        // Many small steps land on the same point as one big one.
        let mut q = Pose::new(0.0, 0.0, 0.0);
        for _ in 0..1000 {
            q = d.integrate(q, w, FRAC_PI_2 / 1000.0);
        }
        assert!(q.distance_m(p.position_m()) < 1e-9);
    }

    #[test]
    fn a_long_turn_keeps_the_rotation_a_rotation() {
        let d = body();
        let w = d.wheels_for(0.5, 3.0);
        let mut p = Pose::new(0.0, 0.0, 0.0);
        for _ in 0..200_000 {
            p = d.integrate(p, w, 0.01);
        }
        assert!((p.in_world.rotation.norm() - 1.0).abs() < 1e-12);
        // 2000 s on a circle of radius 1/6 m round (0, 1/6): still on it.
        let centre_m = nalgebra::Point2::new(0.0, 0.5 / 3.0);
        assert!((p.distance_m(centre_m) - 0.5 / 3.0).abs() < 1e-9, "{p:?}");
    }

    #[test]
    fn heading_is_normalised() {
        let d = body();
        let p = d.integrate(Pose::new(0.0, 0.0, 3.0), d.wheels_for(0.0, 1.0), 1.0);
        assert!(close(p.heading_rad(), 4.0 - 2.0 * PI));
    }

    #[test]
    fn body_velocity_inverts_wheels_for() {
        let d = body();
        let (v, omega) = d.body_velocity(d.wheels_for(0.7, -1.3));
        assert!(close(v, 0.7) && close(omega, -1.3));
    }

    #[test]
    fn clamping_scales_both_wheels_and_keeps_the_turn_ratio() {
        let d = body();
        let free = WheelSpeeds::new((5.0 + 3.0 * 0.15) / 0.05, (5.0 - 3.0 * 0.15) / 0.05);
        let w = d.wheels_for(5.0, 3.0);
        assert!(close(w.max_abs_rad_s(), d.max_wheel_speed_rad_s()));
        assert!(close(
            w.left_rad_s / w.right_rad_s,
            free.left_rad_s / free.right_rad_s
        ));
        let (v, omega) = d.body_velocity(w);
        assert!(close(omega / v, 3.0 / 5.0), "curvature survives clamping");
        assert!(close(d.wheels_for(100.0, 0.0).left_rad_s, 40.0));
        assert_eq!(d.wheels_for(f64::NAN, 0.0), WheelSpeeds::STOP);
        assert_eq!(
            d.saturate(WheelSpeeds::new(90.0, -f64::INFINITY)),
            WheelSpeeds::new(40.0, 0.0)
        );
    }

    #[test]
    fn limits_follow_from_the_body() {
        let d = body();
        assert!(close(d.top_speed_m_s(), 2.0));
        assert!(close(d.top_turn_rate_rad_s(), 2.0 * 0.05 * 40.0 / 0.3));
        assert!(matches!(
            DiffDrive::new(0.05, 0.0, 40.0),
            Err(ControlError::BadBody {
                name: "axle_length_m",
                ..
            })
        ));
    }
}
