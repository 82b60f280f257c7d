//! Which robots are lost, from what the simulator has heard of them and when: pure, with the
//! time and the process check passed in.

use std::time::{Duration, Instant};

pub use crate::bus::process_alive;

/// A silent driver whose process is runnable (waiting for a CPU) is starved, not paused or
/// hung: on a loaded host hundreds of processes share a few cores, and a robot in a run
/// without a fault went unheard past the failure timeout, was declared lost and planned
/// around. Its silence is a loss only after this many failure timeouts.
pub const STARVED_TIMEOUTS: u32 = 5;

/// What the process check says of a driver's process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProcessCheck {
    /// Dead, or no such process.
    Gone,
    /// Running, or ready to run and waiting for a CPU.
    Runnable,
    /// Asleep or stopped.
    Idle,
}

/// Looks at process `pid` in /proc (one read of its state: the simulator looks at every
/// robot's process ten times a second).
pub fn check_process(pid: u32) -> ProcessCheck {
    match crate::bus::process_state(pid).filter(|&s| crate::bus::state_is_alive(s)) {
        None => ProcessCheck::Gone,
        Some('R') => ProcessCheck::Runnable,
        Some(_) => ProcessCheck::Idle,
    }
}

/// How long silence may last.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Silence {
    /// While the clock runs: a robot silent this long is lost, even if its process lives (it
    /// is paused or hung).
    pub failure_timeout: Duration,
    /// Until the plan of generation 0 is final, silence is a loss only after this long:
    /// hundreds of processes starting on a few cores go quiet for seconds. A process that
    /// dies then is still found at once (its pid), only a hung one takes longer.
    pub startup_grace: Duration,
}

/// Why a robot is lost.
#[derive(Debug, Clone, PartialEq)]
pub enum LossCause {
    ProcessDied,
    Silent(Duration),
    NeverAnnounced,
}

impl std::fmt::Display for LossCause {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LossCause::ProcessDied => f.write_str("its process died"),
            LossCause::Silent(d) => write!(f, "silent for {:.1} s", d.as_secs_f64()),
            LossCause::NeverAnnounced => f.write_str("it never announced itself"),
        }
    }
}

/// What the simulator knows of one robot's driver, for [`Liveness::verdict`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Heard {
    /// The driver's process id (0: nobody drives it yet).
    pub owner: u32,
    pub lost: bool,
    pub last_heard: Option<Instant>,
}

/// The simulator's rules for loss.
#[derive(Debug, Clone, Copy)]
pub struct Liveness {
    pub silence: Silence,
    pub started: Instant,
}

impl Liveness {
    /// Whether robot `heard` is lost at `now` (heard up to `heard_by`, when the pass began to
    /// receive), with `running` whether the clock runs, and `process` the process check.
    pub fn verdict(
        &self,
        heard: &Heard,
        now: Instant,
        heard_by: Instant,
        running: bool,
        process: &dyn Fn(u32) -> ProcessCheck,
    ) -> Option<LossCause> {
        if heard.lost {
            return None;
        }
        let grace = self.silence.failure_timeout.max(self.silence.startup_grace);
        if heard.owner == 0 {
            let never =
                heard.last_heard.is_none() && now.saturating_duration_since(self.started) > grace;
            return never.then_some(LossCause::NeverAnnounced);
        }
        let check = process(heard.owner);
        if check == ProcessCheck::Gone {
            return Some(LossCause::ProcessDied);
        }
        let limit = if running {
            self.silence.failure_timeout
        } else {
            grace
        };
        let silent = heard
            .last_heard
            .map_or(Duration::ZERO, |h| heard_by.saturating_duration_since(h));
        let starved = check == ProcessCheck::Runnable && silent <= limit * STARVED_TIMEOUTS;
        (silent > limit && !starved).then_some(LossCause::Silent(silent))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dead_process_a_silent_one_and_one_never_heard_are_lost_each_in_its_time() {
        let t0 = Instant::now();
        let s = |ms: u64| t0 + Duration::from_millis(ms);
        let l = Liveness {
            silence: Silence {
                failure_timeout: Duration::from_secs(2),
                startup_grace: Duration::from_secs(20),
            },
            started: t0,
        };
        // 13 is dead, 7 waits for a CPU, the others sleep.
        let alive = |pid: u32| match pid {
            13 => ProcessCheck::Gone,
            7 => ProcessCheck::Runnable,
            _ => ProcessCheck::Idle,
        };
        let heard = |owner, at| Heard {
            owner,
            lost: false,
            last_heard: Some(s(at)),
        };
        assert_eq!(
            l.verdict(&heard(13, 0), s(10), s(10), false, &alive),
            Some(LossCause::ProcessDied)
        );
        assert_eq!(
            l.verdict(&heard(5, 0), s(3000), s(3000), false, &alive),
            None,
            "holding: grace"
        );
        assert_eq!(
            l.verdict(&heard(5, 0), s(3000), s(3000), true, &alive),
            Some(LossCause::Silent(Duration::from_secs(3)))
        );
        // Starved of CPU: silence is a loss only after five failure timeouts.
        assert_eq!(
            l.verdict(&heard(7, 0), s(9000), s(9000), true, &alive),
            None
        );
        assert_eq!(
            l.verdict(&heard(7, 0), s(10_500), s(10_500), true, &alive),
            Some(LossCause::Silent(Duration::from_millis(10_500)))
        );
        // Silence counts up to the moment the pass began to receive.
        assert_eq!(
            l.verdict(&heard(5, 0), s(9000), s(1500), true, &alive),
            None
        );
        let nobody = Heard {
            owner: 0,
            lost: false,
            last_heard: None,
        };
        assert_eq!(l.verdict(&nobody, s(19_000), s(19_000), true, &alive), None);
        assert_eq!(
            l.verdict(&nobody, s(21_000), s(21_000), true, &alive),
            Some(LossCause::NeverAnnounced)
        );
        let lost = Heard {
            lost: true,
            ..heard(13, 0)
        };
        assert_eq!(l.verdict(&lost, s(9000), s(9000), true, &alive), None);
    }

    /// A child process that is killed and reaped when dropped, also when the test fails.
    struct Spawned(std::process::Child);

    impl Spawned {
        fn new(program: &str, args: &[&str]) -> Self {
            Self(
                std::process::Command::new(program)
                    .args(args)
                    .spawn()
                    .unwrap(),
            )
        }
    }

    impl Drop for Spawned {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }

    #[test]
    fn this_process_is_alive_and_a_pid_that_is_not_there_is_not() {
        assert!(process_alive(std::process::id()));
        assert_ne!(check_process(std::process::id()), ProcessCheck::Gone);
        assert_eq!(check_process(u32::MAX), ProcessCheck::Gone);
        // A busy loop is runnable; a sleeper is not. Each is waited for: a process just
        // spawned is neither yet.
        let busy = Spawned::new("sh", &["-c", "while :; do :; done"]);
        let sleeper = Spawned::new("sleep", &["30"]);
        let reaches = |pid: u32, state: ProcessCheck| {
            let deadline = Instant::now() + Duration::from_secs(30);
            while check_process(pid) != state && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(5));
            }
            check_process(pid) == state
        };
        assert!(reaches(busy.0.id(), ProcessCheck::Runnable));
        assert!(reaches(sleeper.0.id(), ProcessCheck::Idle));
        drop((busy, sleeper));
        assert!(!process_alive(0));
        assert!(!process_alive(u32::MAX));
    }
}
