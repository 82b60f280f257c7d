//! The study's PID: W = Kp·e + Ki·Σe + Kd·de/dt, with the sum taken as the time integral
//! ∫e dt so that the gains mean the same at any control rate.

use super::params::ControllerGains;

/// The three terms of the last output, for logs and tests.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PidTerms {
    pub proportional: f64,
    pub integral: f64,
    pub derivative: f64,
}

impl PidTerms {
    /// The controller's output: the sum of the three terms.
    pub fn total(&self) -> f64 {
        self.proportional + self.integral + self.derivative
    }
}

/// A PID controller with a clamped integral.
#[derive(Debug, Clone, PartialEq)]
pub struct Pid {
    kp: f64,
    ki: f64,
    kd: f64,
    /// |∫e dt| never exceeds this, so a long saturation (a robot held back, a turn against
    /// the wheel limit) cannot wind the integral up into an overshoot afterwards.
    integral_limit: f64,
    integral: f64,
    /// `None` until the first update: the first derivative is taken as 0 rather than as a
    /// jump from an invented previous error.
    previous_error: Option<f64>,
    last: PidTerms,
}

impl Pid {
    /// A PID without an integral limit.
    pub fn new(kp: f64, ki: f64, kd: f64) -> Self {
        Self {
            kp,
            ki,
            kd,
            integral_limit: f64::INFINITY,
            integral: 0.0,
            previous_error: None,
            last: PidTerms::default(),
        }
    }

    /// A controller with the scenario's heading gains, at rest.
    pub fn from_gains(gains: &ControllerGains) -> Self {
        Self::new(gains.kp, gains.ki, gains.kd)
    }

    /// The same controller with |∫e dt| clamped to `limit` (a negative limit counts as 0).
    pub fn with_integral_limit(mut self, limit: f64) -> Self {
        self.integral_limit = limit.max(0.0);
        self
    }

    /// One update with the derivative taken from the error's change since the last update.
    /// The first update after construction or [`Pid::reset`] has no derivative term.
    pub fn update(&mut self, error: f64, dt_s: f64) -> f64 {
        let rate = match self.previous_error {
            Some(previous) if dt_s > 0.0 => (error - previous) / dt_s,
            _ => 0.0,
        };
        self.update_with_rate(error, rate, dt_s)
    }

    /// One update with the error's rate given by the caller. Passing the negated rate of
    /// the measurement ("derivative on measurement") avoids the kick that a jump of the
    /// setpoint would put into the derivative. A `dt_s` that is not positive and finite
    /// leaves the integral alone; a non-finite error or rate gives 0 and changes nothing.
    pub fn update_with_rate(&mut self, error: f64, error_rate_per_s: f64, dt_s: f64) -> f64 {
        if !(error.is_finite() && error_rate_per_s.is_finite()) {
            self.last = PidTerms::default();
            return 0.0;
        }
        if dt_s.is_finite() && dt_s > 0.0 {
            self.integral =
                (self.integral + error * dt_s).clamp(-self.integral_limit, self.integral_limit);
        }
        self.previous_error = Some(error);
        self.last = PidTerms {
            proportional: self.kp * error,
            integral: self.ki * self.integral,
            derivative: self.kd * error_rate_per_s,
        };
        self.last.total()
    }

    /// Forgets the integral and the previous error, e.g. when the target changes meaning.
    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.previous_error = None;
        self.last = PidTerms::default();
    }

    /// ∫e dt so far (clamped).
    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// The terms of the last update (for traces and tests).
    pub fn last_terms(&self) -> PidTerms {
        self.last
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn proportional_only() {
        let mut pid = Pid::new(2.0, 0.0, 0.0);
        assert!(close(pid.update(0.5, 0.1), 1.0));
        assert!(close(pid.update(-0.25, 0.1), -0.5));
    }

    #[test]
    fn integral_accumulates_error_times_time() {
        let mut pid = Pid::new(0.0, 3.0, 0.0);
        pid.update(1.0, 0.1);
        pid.update(1.0, 0.1);
        assert!(close(pid.integral(), 0.2));
        assert!(close(pid.update(2.0, 0.05), 3.0 * 0.3));
    }

    #[test]
    fn integral_clamp_prevents_windup() {
        let mut pid = Pid::new(0.0, 1.0, 0.0).with_integral_limit(0.5);
        for _ in 0..100 {
            pid.update(1.0, 0.1);
        }
        assert!(close(pid.integral(), 0.5));
        // Unwinding starts at once instead of after ten seconds of opposite error.
        pid.update(-1.0, 0.1);
        assert!(close(pid.integral(), 0.4));
    }

    #[test]
    fn derivative_is_zero_on_the_first_step_then_follows_the_error() {
        let mut pid = Pid::new(0.0, 0.0, 0.5);
        assert_eq!(pid.update(10.0, 0.1), 0.0);
        assert!(close(pid.update(11.0, 0.1), 0.5 * 10.0));
        assert!(close(pid.last_terms().derivative, 5.0));
        pid.reset();
        assert_eq!(pid.update(-3.0, 0.1), 0.0);
        assert!(close(pid.integral(), -0.3), "reset cleared the integral");
    }

    #[test]
    fn given_rate_and_bad_input() {
        let mut pid = Pid::new(1.0, 1.0, 0.2);
        assert!(close(pid.update_with_rate(1.0, -2.0, 0.1), 1.0 + 0.1 - 0.4));
        assert_eq!(pid.update_with_rate(f64::NAN, 0.0, 0.1), 0.0);
        assert!(close(pid.integral(), 0.1), "a NaN error is not integrated");
        pid.update(1.0, 0.0);
        assert!(close(pid.integral(), 0.1), "a zero dt is not integrated");
    }
}
