//! The event loop every process sleeps in: a WaitSet on its listeners (and a timer), and a
//! step after every wake-up.

use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;

use super::{cause, BusError};

/// Why [`run_loop`] called its step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Wake {
    /// The interval given to [`run_loop`] elapsed.
    pub ticked: bool,
    /// A listener fired (data may be waiting).
    pub notified: bool,
    /// Which of the listeners given to [`run_loop`] fired: bit `i` for `listeners[i]`
    /// (the first 64).
    pub fired: u64,
}

impl Wake {
    /// Whether `listeners[index]` of [`run_loop`] fired.
    pub fn fired(&self, index: usize) -> bool {
        index < 64 && self.fired & (1 << index) != 0
    }

    fn mark_fired(&mut self, index: usize) {
        self.notified = true;
        if index < 64 {
            self.fired |= 1 << index;
        }
    }
}

/// What the step of [`run_loop`] wants next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    Continue,
    Stop,
    /// Watch the listeners without sleeping for up to this long, giving the CPU away
    /// between looks, and sleep as usual if nothing fired by then: for a process that
    /// expects a notification within a fraction of a millisecond.
    Watch(Duration),
}

/// Why [`run_loop`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopEnd {
    /// The step returned [`Flow::Stop`].
    Stopped,
    /// SIGINT or SIGTERM arrived (iceoryx2's WaitSet catches them).
    Signal,
}

/// Sleeps in a WaitSet on `listeners` (and on a timer every `interval`, if given) and calls
/// `step` after every wake-up, and at least every `idle` when nothing happens. Pending events
/// are consumed before `step` runs, so `step` must drain the inlets it cares about. It
/// busy-waits only when the step asks to ([`Flow::Watch`]), and then yields the CPU between
/// looks.
pub fn run_loop<S: iceoryx2::service::Service>(
    listeners: &[&Listener<S>],
    interval: Option<Duration>,
    idle: Duration,
    mut step: impl FnMut(Wake) -> Flow,
) -> Result<LoopEnd, BusError>
where
    Listener<S>: SynchronousMultiplexing,
{
    let wait_error = |e| BusError::Wait { source: e };
    let waitset = WaitSetBuilder::new()
        .create::<S>()
        .map_err(|e| wait_error(cause(e)))?;
    let mut guards = Vec::with_capacity(listeners.len());
    for l in listeners {
        guards.push(
            waitset
                .attach_notification(*l)
                .map_err(|e| wait_error(cause(e)))?,
        );
    }
    let tick = match interval {
        Some(i) => Some(
            waitset
                .attach_interval(i)
                .map_err(|e| wait_error(cause(e)))?,
        ),
        None => None,
    };
    // A WaitSet with nothing attached refuses to wait; the idle timeout still applies.
    let keepalive = match (listeners.is_empty(), &tick) {
        (true, None) => Some(
            waitset
                .attach_interval(idle)
                .map_err(|e| wait_error(cause(e)))?,
        ),
        _ => None,
    };
    let mut watch_until = None;
    loop {
        let mut wake = Wake::default();
        let watched = watch_until
            .take()
            .is_some_and(|until| watch(listeners, until, &mut wake));
        if !watched {
            let result = waitset
                .wait_and_process_once_with_timeout(
                    |id| {
                        if tick.as_ref().is_some_and(|t| id.has_event_from(t)) {
                            wake.ticked = true;
                        } else if let Some(i) = guards.iter().position(|g| id.has_event_from(g)) {
                            wake.mark_fired(i);
                        }
                        CallbackProgression::Continue
                    },
                    idle,
                )
                .map_err(|e| wait_error(cause(e)))?;
            // Any signal interrupts the wait (SIGCONT after a pause too); only SIGINT and
            // SIGTERM end the loop, which the next wait reports as a termination request.
            if result == WaitSetRunResult::TerminationRequest {
                return Ok(LoopEnd::Signal);
            }
            // Consuming the pending events counts as their listener firing too: an event
            // that arrived after the wait returned is taken here, and the step must know of
            // it.
            take_pending(listeners, &mut wake);
        }
        match step(wake) {
            Flow::Stop => {
                drop(keepalive);
                return Ok(LoopEnd::Stopped);
            }
            Flow::Watch(d) => watch_until = Some(std::time::Instant::now() + d),
            Flow::Continue => {}
        }
    }
}

/// Consumes the events pending on `listeners`, marking in `wake` those that had any.
fn take_pending<S: iceoryx2::service::Service>(listeners: &[&Listener<S>], wake: &mut Wake) {
    for (i, l) in listeners.iter().enumerate() {
        let _ = l.try_wait(|_| wake.mark_fired(i));
    }
}

/// Looks at `listeners` until one fires or `until` passes, yielding the CPU between looks
/// (a process that wants it, the simulator say, gets it at once). Returns whether one fired.
fn watch<S: iceoryx2::service::Service>(
    listeners: &[&Listener<S>],
    until: std::time::Instant,
    wake: &mut Wake,
) -> bool {
    loop {
        take_pending(listeners, wake);
        if wake.notified {
            return true;
        }
        if std::time::Instant::now() >= until {
            return false;
        }
        std::thread::yield_now();
    }
}

/// [`run_loop`] with a step that can fail: the loop stops at the step's first error and
/// returns it, so every process loop handles its errors in one place.
pub fn run_until_error<S: iceoryx2::service::Service, E: From<BusError>>(
    listeners: &[&Listener<S>],
    interval: Option<Duration>,
    idle: Duration,
    mut step: impl FnMut(Wake) -> Result<Flow, E>,
) -> Result<LoopEnd, E>
where
    Listener<S>: SynchronousMultiplexing,
{
    let mut failure = None;
    let end = run_loop(listeners, interval, idle, |wake| match step(wake) {
        Ok(flow) => flow,
        Err(e) => {
            failure = Some(e);
            Flow::Stop
        }
    })?;
    failure.map_or(Ok(end), Err)
}
