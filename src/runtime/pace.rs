//! The simulator's clock in wall time: a tick every interval, on a fixed grid of deadlines.

use std::time::{Duration, Instant};

/// The clock's schedule in wall time: a tick is due every `interval`, on a fixed grid of
/// deadlines, so a pass that runs a little early or late moves no later tick. (Measured
/// from the previous tick instead, with the WaitSet's periodic timer of the same interval
/// waking the simulator a hair less than an interval after it, every other tick was
/// skipped: the clock ran at about half the `--speed` asked for.)
#[derive(Debug, Clone, Copy)]
pub struct Pace {
    interval: Duration,
    next: Instant,
}

impl Pace {
    pub fn start(interval: Duration, now: Instant) -> Self {
        Self {
            interval,
            next: now + interval,
        }
    }

    /// Whether a tick is due at `now`. The timer's phase is not the schedule's, so a wake-up
    /// up to an eighth of an interval before the deadline counts as on time.
    pub fn due(&self, now: Instant) -> bool {
        now + self.interval / 8 >= self.next
    }

    /// A tick was taken at `now`. After the clock was held back (lockstep, waiting for a
    /// robot) by more than an interval, the schedule starts afresh instead of racing through
    /// the ticks it missed.
    pub fn ticked(&mut self, now: Instant) {
        self.next += self.interval;
        if self.next + self.interval < now {
            self.next = now + self.interval;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_clock_ticks_once_per_timer_wake_up_that_comes_a_hair_early() {
        // The WaitSet's timer fires every interval, a little before each deadline (its
        // phase is not the schedule's); every wake-up must take a tick.
        let interval = Duration::from_millis(50);
        let t0 = Instant::now();
        let mut pace = Pace::start(interval, t0);
        let mut ticks = 0;
        for k in 1..=200u32 {
            let wake = t0 + interval * k - Duration::from_micros(200);
            if pace.due(wake) {
                pace.ticked(wake + Duration::from_micros(300));
                ticks += 1;
            }
        }
        assert_eq!(ticks, 200);
        // The deadlines stay on their grid: no drift from the passes' own timing.
        assert!(!pace.due(t0 + interval * 200));
        assert!(pace.due(t0 + interval * 201));
    }

    #[test]
    fn the_clock_held_back_for_long_resumes_its_pace_without_racing() {
        let interval = Duration::from_millis(50);
        let t0 = Instant::now();
        let mut pace = Pace::start(interval, t0);
        assert!(!pace.due(t0 + Duration::from_millis(30)));
        // Held for ten intervals (lockstep waiting for a robot): one tick now, then the
        // next an interval later, not the nine it missed at once.
        let late = t0 + interval * 11;
        assert!(pace.due(late));
        pace.ticked(late);
        assert!(!pace.due(late + Duration::from_millis(10)));
        assert!(pace.due(late + interval));
        // Late by less than an interval: the next deadline keeps its place on the grid.
        let mut pace = Pace::start(interval, t0);
        let a_bit_late = t0 + interval + Duration::from_millis(20);
        pace.ticked(a_bit_late);
        assert!(pace.due(t0 + interval * 2));
    }
}
