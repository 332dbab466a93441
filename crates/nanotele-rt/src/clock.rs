//! The clock of the real-time engine, injected: a monotonic clock for sessions, a mock that
//! tests and replays advance by hand. Times are nanoseconds from an arbitrary origin.

use std::cell::Cell;
use std::time::Instant;

/// A monotonic time source.
pub trait Clock {
    /// Nanoseconds since the clock's origin; never decreases.
    fn now_ns(&self) -> u64;

    /// Called on every turn of a busy-wait: the real clock issues a spin-loop hint, the mock
    /// advances itself by 1 us so that a busy-wait on it ends.
    fn relax(&self);
}

/// The operating system's monotonic clock (`std::time::Instant`).
#[derive(Debug, Clone, Copy)]
pub struct MonotonicClock {
    origin: Instant,
}

impl MonotonicClock {
    /// A clock whose origin is now.
    pub fn new() -> Self {
        Self {
            origin: Instant::now(),
        }
    }
}

impl Default for MonotonicClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for MonotonicClock {
    #[inline]
    fn now_ns(&self) -> u64 {
        self.origin.elapsed().as_nanos() as u64
    }

    #[inline]
    fn relax(&self) {
        std::hint::spin_loop();
    }
}

/// A clock that only moves when told to.
#[derive(Debug, Default)]
pub struct MockClock {
    now: Cell<u64>,
}

impl MockClock {
    /// A mock clock at `t` [ns].
    pub fn at(t: u64) -> Self {
        Self { now: Cell::new(t) }
    }

    /// Move to `t` [ns] (never backwards).
    pub fn set(&self, t: u64) {
        self.now.set(self.now.get().max(t));
    }

    /// Move forward by `dt` [ns].
    pub fn advance(&self, dt: u64) {
        self.now.set(self.now.get() + dt);
    }
}

impl Clock for MockClock {
    fn now_ns(&self) -> u64 {
        self.now.get()
    }

    fn relax(&self) {
        self.advance(1_000);
    }
}

/// Ask the kernel for 1 ns timer slack on the calling thread (Linux; elsewhere a no-op).
/// Ordinary threads get 50 us by default, which every sleep and poll timeout adds to its
/// wake-up; the engine's deadlines need better. Returns the slack in force [ns], if known.
pub fn tighten_timer_slack() -> Option<u64> {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: prctl with PR_SET_TIMERSLACK / PR_GET_TIMERSLACK takes integer arguments
        // only and changes nothing but the calling thread's timer slack.
        unsafe {
            libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0);
            let r = libc::prctl(libc::PR_GET_TIMERSLACK, 0, 0, 0, 0);
            (r >= 0).then_some(r as u64)
        }
    }
    #[cfg(not(target_os = "linux"))]
    {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mock_moves_only_forward_and_when_told() {
        let c = MockClock::at(10);
        assert_eq!(c.now_ns(), 10);
        c.set(5);
        assert_eq!(c.now_ns(), 10);
        c.advance(7);
        c.relax();
        assert_eq!(c.now_ns(), 1_017);
    }

    #[test]
    fn monotonic_clock_does_not_go_back() {
        let c = MonotonicClock::new();
        let mut last = c.now_ns();
        for _ in 0..1000 {
            let t = c.now_ns();
            assert!(t >= last);
            last = t;
        }
    }

    #[test]
    fn timer_slack_can_be_tightened() {
        if cfg!(target_os = "linux") {
            assert_eq!(tighten_timer_slack(), Some(1));
        }
    }
}
