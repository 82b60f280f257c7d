//! Bounded logging of rejected messages: every rejection is counted, but a sender that sends
//! nothing but garbage (or an attacker's flood) makes a line a second per kind, not a line a
//! message.

use std::collections::HashMap;
use std::time::{Duration, Instant};

/// How often one kind of rejection from one sender is logged at most.
const EVERY: Duration = Duration::from_secs(1);

/// Rejections seen, by (sender, kind).
#[derive(Debug, Default)]
pub struct Rejections {
    seen: HashMap<(u32, (&'static str, &'static str)), Count>,
    total: u64,
}

#[derive(Debug)]
struct Count {
    since_logged: u64,
    logged_at: Instant,
}

impl Rejections {
    /// Counts a rejection of kind `kind` from the process `sender` at `now`, and says whether
    /// to log it, with how many of the same went unlogged before it.
    pub fn note(
        &mut self,
        sender: u32,
        kind: (&'static str, &'static str),
        now: Instant,
    ) -> Option<u64> {
        self.total += 1;
        match self.seen.get_mut(&(sender, kind)) {
            None => {
                // A flood from many senders stays bounded too: past a few hundred, one entry.
                if self.seen.len() < 256 {
                    self.seen.insert(
                        (sender, kind),
                        Count {
                            since_logged: 0,
                            logged_at: now,
                        },
                    );
                    return Some(0);
                }
                let entry = self.seen.entry((0, kind)).or_insert(Count {
                    since_logged: 0,
                    logged_at: now,
                });
                entry.since_logged += 1;
                None
            }
            Some(c) if now.saturating_duration_since(c.logged_at) >= EVERY => {
                let skipped = c.since_logged;
                c.since_logged = 0;
                c.logged_at = now;
                Some(skipped)
            }
            Some(c) => {
                c.since_logged += 1;
                None
            }
        }
    }

    /// Counts and logs (at a bounded rate per sender and kind) a rejected message: `what`
    /// was rejected for a reason of kind `kind`.
    pub fn reject(
        &mut self,
        sender: u32,
        what: &'static str,
        kind: &'static str,
        reason: &dyn std::fmt::Display,
    ) {
        if let Some(skipped) = self.note(sender, (what, kind), Instant::now()) {
            tracing::warn!(
                message = what,
                sender,
                reason = %reason,
                skipped,
                "dropped an invalid message"
            );
        }
    }

    /// Every rejection counted so far.
    pub fn total(&self) -> u64 {
        self.total
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flood_is_logged_once_a_second_per_sender_and_kind() {
        let mut r = Rejections::default();
        let t0 = Instant::now();
        let ms = |m: u64| t0 + Duration::from_millis(m);
        let jump = ("path", "jump");
        assert_eq!(r.note(7, jump, ms(0)), Some(0));
        let logged = (1..800)
            .filter(|&i| r.note(7, jump, ms(i)).is_some())
            .count();
        assert_eq!(logged, 0, "within the second");
        assert_eq!(r.note(7, jump, ms(1000)), Some(799));
        assert_eq!(
            r.note(7, ("path", "blocked cell"), ms(1000)),
            Some(0),
            "another kind"
        );
        assert_eq!(
            r.note(7, ("report", "jump"), ms(1000)),
            Some(0),
            "another message"
        );
        assert_eq!(r.note(8, jump, ms(1000)), Some(0), "another sender");
        assert_eq!(r.total(), 804);
        // Many senders: no more than a few hundred lines however many there are.
        let lines = (100..5000)
            .filter(|&s| r.note(s, jump, ms(2000)).is_some())
            .count();
        assert!(lines <= 256, "{lines}");
    }
}
