//! A robot's physical parameters and its controller's gains, with the ranges in which a body
//! can follow a plan at all.
//!
//! Both are plain records that a scenario file carries (`[body]`, `[controller]`); this
//! file imports nothing else of the crate, so the scenario model (in [`crate::map`]) can hold
//! them without `map` and `control` importing each other's layers.
//!
//! Why ranges and not only "positive": a run whose body cannot keep up with its plan never
//! ends, it only times out (a wheel limit of 0.001 rad/s crosses a cell in hours, a
//! controller without a proportional gain never turns, a control rate of 1 MHz floods the
//! bus). Each limit below says what goes wrong past it; [`check_pace`] checks what no single
//! field shows: that a body at its top speed crosses a cell within one plan step.

#[cfg(doc)]
use super::tracker::TrackerSettings;

/// Physical parameters of a differential-drive robot body.
///
/// Ranges ([`BodyParams::check`]): `radius_m` above 0 and under half a cell (a body on its
/// cell's centre stays inside the cell); `wheel_radius_m` from 1 mm to 1 m;
/// `axle_length_m` from 1 cm to 10 m; `max_wheel_speed_rad_s` from 0.1 to 1000 rad/s
/// (1 to 9500 rpm, what wheel motors span).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyParams {
    /// Radius of the body's disc; two bodies collide when their centres are closer than the
    /// sum of their radii.
    pub radius_m: f64,
    pub wheel_radius_m: f64,
    /// Distance between the two wheels.
    pub axle_length_m: f64,
    /// Each wheel's speed is clamped to this magnitude.
    pub max_wheel_speed_rad_s: f64,
}

impl Default for BodyParams {
    fn default() -> Self {
        Self {
            radius_m: 0.3,
            wheel_radius_m: 0.05,
            axle_length_m: 0.3,
            max_wheel_speed_rad_s: 40.0,
        }
    }
}

impl BodyParams {
    /// The range [`BodyParams::check`] holds `wheel_radius_m` to.
    pub const WHEEL_RADIUS_M: Limits = Limits::new(0.001, 1.0, "m");
    /// The range [`BodyParams::check`] holds `axle_length_m` to.
    pub const AXLE_LENGTH_M: Limits = Limits::new(0.01, 10.0, "m");
    /// The range [`BodyParams::check`] holds `max_wheel_speed_rad_s` to.
    pub const MAX_WHEEL_SPEED_RAD_S: Limits = Limits::new(0.1, 1000.0, "rad/s");

    /// Checks every field against its range (see the type's documentation) for a map of
    /// `cell_m` cells. The error names the first field out of range.
    pub fn check(&self, cell_m: f64) -> Result<(), ParamError> {
        if !(self.radius_m.is_finite() && self.radius_m > 0.0) {
            return Err(ParamError::NotPositive {
                field: "radius_m",
                value: self.radius_m,
            });
        }
        if self.radius_m >= 0.5 * cell_m {
            return Err(ParamError::RadiusTooLarge {
                radius_m: self.radius_m,
                cell_m,
            });
        }
        Self::WHEEL_RADIUS_M.check("wheel_radius_m", self.wheel_radius_m)?;
        Self::AXLE_LENGTH_M.check("axle_length_m", self.axle_length_m)?;
        Self::MAX_WHEEL_SPEED_RAD_S.check("max_wheel_speed_rad_s", self.max_wheel_speed_rad_s)
    }

    /// Forward speed with both wheels at their limit.
    pub fn top_speed_m_s(&self) -> f64 {
        self.wheel_radius_m * self.max_wheel_speed_rad_s
    }
}

/// Heading PID gains (the study's W = Kp·e + Ki·Σe + Kd·de/dt) and the control rate.
///
/// Ranges ([`ControllerGains::check`]), with dt = 1/`control_hz`:
/// - `control_hz` from 10 to 1000 Hz: below 10 the tracker's forward-speed gain (8 per
///   second, [`TrackerSettings`]) moves the body past its target in one tick and it swings
///   about it; above 1000 every robot process sends more commands than the simulator's
///   clock can use (it ticks at this rate too).
/// - `kp` above 0 and at most `control_hz` (kp·dt ≤ 1): without it the heading never turns
///   toward the target; above it one tick turns more than the error, and with the tick of
///   delay between a pose and its command the heading swings ever wider.
/// - `ki` from 0 to kp·`control_hz`: its time constant kp/ki is at least one tick.
/// - `kd` from 0 to below 1: the derivative acts on the measured turn rate and takes back
///   kd of the last tick's turn; at 1 or more it overturns the other way every tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerGains {
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
    /// Wheel commands per simulated second.
    pub control_hz: f64,
}

impl Default for ControllerGains {
    fn default() -> Self {
        // Tuned on the kinematic body (src/control tests): with no inertia to damp, a
        // derivative term only slows the turn, so Kd stays small; Kp·dt = 0.5 at 20 Hz
        // stays stable (lightly damped) with a tick of pose delay.
        Self {
            kp: 10.0,
            ki: 0.0,
            kd: 0.05,
            control_hz: 20.0,
        }
    }
}

impl ControllerGains {
    /// The range [`ControllerGains::check`] holds `control_hz` to.
    pub const CONTROL_HZ: Limits = Limits::new(10.0, 1000.0, "Hz");

    /// Checks every field against its range (see the type's documentation). The error
    /// names the first field out of range.
    pub fn check(&self) -> Result<(), ParamError> {
        let hz = self.control_hz;
        Self::CONTROL_HZ.check("control_hz", hz)?;
        let below = |field, value: f64, max: f64, reason| {
            if value.is_finite() && (0.0..=max).contains(&value) {
                Ok(())
            } else {
                Err(ParamError::Gain {
                    field,
                    value,
                    max,
                    reason,
                })
            }
        };
        if !(self.kp.is_finite() && self.kp > 0.0) {
            return Err(ParamError::NoProportionalGain { kp: self.kp });
        }
        below(
            "kp",
            self.kp,
            hz,
            "control_hz: kp/control_hz above 1 overturns every tick",
        )?;
        below(
            "ki",
            self.ki,
            self.kp * hz,
            "kp x control_hz: its time constant kp/ki must be a tick or longer",
        )?;
        if !(self.kd.is_finite() && (0.0..1.0).contains(&self.kd)) {
            return Err(ParamError::DerivativeTooLarge { kd: self.kd });
        }
        Ok(())
    }

    /// One control period.
    pub fn period_s(&self) -> f64 {
        1.0 / self.control_hz
    }
}

/// The least number of control ticks in one plan step: the plan follower's target crosses a
/// cell in half a step, and the body must be steered while it does.
pub const MIN_TICKS_PER_STEP: f64 = 4.0;

/// Checks that a body with `body` and `gains`, whose plan moves one `cell_m` cell per
/// `step_s` step, can keep its schedule at all: at its top speed it crosses a cell within a
/// step, and the controller steers it at least [`MIN_TICKS_PER_STEP`] times a step. Call
/// it after [`BodyParams::check`] and [`ControllerGains::check`].
pub fn check_pace(
    body: &BodyParams,
    gains: &ControllerGains,
    step_s: f64,
    cell_m: f64,
) -> Result<(), ParamError> {
    let crossing_s = cell_m / body.top_speed_m_s();
    if crossing_s.is_nan() || crossing_s > step_s {
        return Err(ParamError::TooSlow {
            top_speed_m_s: body.top_speed_m_s(),
            crossing_s,
            step_s,
        });
    }
    let ticks = gains.control_hz * step_s;
    if ticks.is_nan() || ticks < MIN_TICKS_PER_STEP {
        return Err(ParamError::TooFewTicks {
            control_hz: gains.control_hz,
            step_s,
        });
    }
    Ok(())
}

/// A closed range of a parameter, with its unit for messages.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    pub min: f64,
    pub max: f64,
    pub unit: &'static str,
}

impl Limits {
    /// The closed range from `min` to `max`, in `unit`.
    pub const fn new(min: f64, max: f64, unit: &'static str) -> Self {
        Self { min, max, unit }
    }

    /// `Ok` when `value` lies in the range (a non-finite value never does).
    pub fn check(&self, field: &'static str, value: f64) -> Result<(), ParamError> {
        if value.is_finite() && (self.min..=self.max).contains(&value) {
            Ok(())
        } else {
            Err(ParamError::OutOfRange {
                field,
                value,
                limits: *self,
            })
        }
    }
}

/// Why a body or controller cannot follow a plan. Each names the field (as the scenario
/// file spells it) and the range it must lie in.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ParamError {
    #[error("{field} is {}, but it must be a positive number", Shown(*value))]
    NotPositive { field: &'static str, value: f64 },
    #[error(
        "{field} is {}, but it must be from {} to {} {}",
        Shown(*value), Shown(limits.min), Shown(limits.max), limits.unit
    )]
    OutOfRange {
        field: &'static str,
        value: f64,
        limits: Limits,
    },
    #[error(
        "radius_m {} does not fit in a cell of {} m (it must be under half)",
        Shown(*radius_m), Shown(*cell_m)
    )]
    RadiusTooLarge { radius_m: f64, cell_m: f64 },
    #[error(
        "kp is {}, but it must be above 0: without it the heading never turns",
        Shown(*kp)
    )]
    NoProportionalGain { kp: f64 },
    #[error("{field} is {}, but it must be from 0 to {} ({reason})", Shown(*value), Shown(*max))]
    Gain {
        field: &'static str,
        value: f64,
        max: f64,
        reason: &'static str,
    },
    #[error(
        "kd is {}, but it must be from 0 to below 1: at 1 or more the derivative \
         overturns the heading every tick",
        Shown(*kd)
    )]
    DerivativeTooLarge { kd: f64 },
    #[error(
        "the body's top speed (wheel_radius_m x max_wheel_speed_rad_s) is {} m/s, which \
         crosses a cell in {} s, longer than a step (step_s {}): it could never keep its plan",
        Shown(*top_speed_m_s), Shown(*crossing_s), Shown(*step_s)
    )]
    TooSlow {
        top_speed_m_s: f64,
        crossing_s: f64,
        step_s: f64,
    },
    #[error(
        "control_hz {} steers fewer than {MIN_TICKS_PER_STEP} times in a step of step_s {}",
        Shown(*control_hz), Shown(*step_s)
    )]
    TooFewTicks { control_hz: f64, step_s: f64 },
}

/// A number as a person writes it: `1e300`, not three hundred digits; `0.001`, `40`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shown(pub f64);

impl std::fmt::Display for Shown {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let magnitude = self.0.abs();
        if self.0.is_finite() && self.0 != 0.0 && !(1e-4..1e6).contains(&magnitude) {
            write!(f, "{:e}", self.0)
        } else {
            write!(f, "{}", self.0)
        }
    }
}

impl ParamError {
    /// The scenario field the error is about (the first one, for checks across fields).
    pub fn field(&self) -> &'static str {
        match self {
            ParamError::NotPositive { field, .. }
            | ParamError::OutOfRange { field, .. }
            | ParamError::Gain { field, .. } => field,
            ParamError::RadiusTooLarge { .. } => "radius_m",
            ParamError::NoProportionalGain { .. } => "kp",
            ParamError::DerivativeTooLarge { .. } => "kd",
            ParamError::TooSlow { .. } => "max_wheel_speed_rad_s",
            ParamError::TooFewTicks { .. } => "control_hz",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::TrackerSettings;

    #[test]
    fn the_defaults_lie_in_every_range() {
        let (body, gains) = (BodyParams::default(), ControllerGains::default());
        assert_eq!(body.check(1.0), Ok(()));
        assert_eq!(gains.check(), Ok(()));
        assert_eq!(check_pace(&body, &gains, 1.0, 1.0), Ok(()));
    }

    #[test]
    fn numbers_are_shown_short() {
        let shown = |v: f64| Shown(v).to_string();
        assert_eq!(shown(1e300), "1e300");
        assert_eq!(shown(1e6), "1e6");
        assert_eq!(shown(0.001), "0.001");
        assert_eq!(shown(40.0), "40");
        assert_eq!(shown(-1.0), "-1");
        assert_eq!(shown(2.5e-7), "2.5e-7");
        assert_eq!(shown(f64::NAN), "NaN");
    }

    #[test]
    fn the_slowest_control_rate_is_above_the_trackers_speed_gain() {
        assert!(TrackerSettings::default().speed_gain_per_s < ControllerGains::CONTROL_HZ.min);
    }

    #[test]
    fn bodies_out_of_range_name_the_field() {
        let with = |f: fn(&mut BodyParams)| {
            let mut b = BodyParams::default();
            f(&mut b);
            b.check(1.0).map_err(|e| e.field())
        };
        assert_eq!(with(|b| b.radius_m = 0.0), Err("radius_m"));
        assert_eq!(with(|b| b.radius_m = 0.5), Err("radius_m"));
        assert_eq!(with(|b| b.wheel_radius_m = f64::NAN), Err("wheel_radius_m"));
        assert_eq!(with(|b| b.axle_length_m = 1e300), Err("axle_length_m"));
        assert_eq!(
            with(|b| b.max_wheel_speed_rad_s = 0.001),
            Err("max_wheel_speed_rad_s")
        );
        let e = BodyParams {
            max_wheel_speed_rad_s: 0.001,
            ..BodyParams::default()
        }
        .check(1.0)
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "max_wheel_speed_rad_s is 0.001, but it must be from 0.1 to 1000 rad/s"
        );
    }

    #[test]
    fn gains_that_cannot_steer_are_refused() {
        let with = |f: fn(&mut ControllerGains)| {
            let mut g = ControllerGains::default();
            f(&mut g);
            g.check().map_err(|e| e.field())
        };
        assert_eq!(
            with(|g| {
                g.kp = 0.0;
                g.kd = 0.0
            }),
            Err("kp")
        );
        assert_eq!(with(|g| g.kp = 21.0), Err("kp"), "kp·dt above 1 at 20 Hz");
        assert_eq!(with(|g| g.kp = 20.0), Ok(()));
        assert_eq!(with(|g| g.ki = -1.0), Err("ki"));
        assert_eq!(with(|g| g.ki = 201.0), Err("ki"));
        assert_eq!(with(|g| g.kd = 1.0), Err("kd"));
        assert_eq!(with(|g| g.control_hz = 0.001), Err("control_hz"));
        assert_eq!(with(|g| g.control_hz = 1e6), Err("control_hz"));
        assert_eq!(with(|g| g.control_hz = f64::INFINITY), Err("control_hz"));
    }

    #[test]
    fn a_body_that_cannot_cross_a_cell_in_a_step_is_refused() {
        let (body, gains) = (BodyParams::default(), ControllerGains::default());
        // 2 m/s top speed: a 1 m cell takes 0.5 s.
        assert_eq!(check_pace(&body, &gains, 0.5, 1.0), Ok(()));
        assert!(matches!(
            check_pace(&body, &gains, 0.4, 1.0),
            Err(ParamError::TooSlow { .. })
        ));
        assert!(matches!(
            check_pace(&body, &gains, 1.0, 3.0),
            Err(ParamError::TooSlow { .. })
        ));
        // 20 Hz: four ticks take 0.2 s.
        let fast = BodyParams {
            max_wheel_speed_rad_s: 1000.0,
            ..body
        };
        assert_eq!(check_pace(&fast, &gains, 0.2, 1.0), Ok(()));
        assert!(matches!(
            check_pace(&fast, &gains, 0.15, 1.0),
            Err(ParamError::TooFewTicks { .. })
        ));
    }
}
