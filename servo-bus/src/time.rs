//! Time, passed in from outside: the library never reads a clock itself.

use core::ops::{Add, Sub};
use core::time::Duration;

/// A point on a monotonic microsecond timeline whose origin the caller picks.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Debug, Default)]
pub struct Instant {
    micros: u64,
}

impl Instant {
    /// The origin.
    pub const ZERO: Instant = Instant { micros: 0 };

    /// `micros` after the origin.
    pub const fn from_micros(micros: u64) -> Instant {
        Instant { micros }
    }

    /// `millis` after the origin.
    pub const fn from_millis(millis: u64) -> Instant {
        Instant {
            micros: millis.saturating_mul(1000),
        }
    }

    /// Microseconds since the origin.
    pub const fn total_micros(self) -> u64 {
        self.micros
    }

    /// Time from `earlier` to `self`, or zero if `earlier` is later.
    pub fn saturating_since(self, earlier: Instant) -> Duration {
        Duration::from_micros(self.micros.saturating_sub(earlier.micros))
    }
}

impl Add<Duration> for Instant {
    type Output = Instant;
    /// Saturates at the end of time rather than overflowing.
    fn add(self, d: Duration) -> Instant {
        let d = u64::try_from(d.as_micros()).unwrap_or(u64::MAX);
        Instant {
            micros: self.micros.saturating_add(d),
        }
    }
}

impl Sub<Instant> for Instant {
    type Output = Duration;
    /// Saturates at zero.
    fn sub(self, earlier: Instant) -> Duration {
        self.saturating_since(earlier)
    }
}

/// A monotonic clock the bus reads to bound its waits.
///
/// On a PC this is `std::time::Instant` (see `StdClock` with the `std`
/// feature); on a microcontroller, a hardware timer. Any `FnMut() -> Instant`
/// is a clock.
pub trait Clock {
    /// The current time. Must never go backwards.
    fn now(&mut self) -> Instant;
}

impl<F: FnMut() -> Instant> Clock for F {
    fn now(&mut self) -> Instant {
        self()
    }
}

/// A fake clock that moves forward by a fixed step each time it is read, so a
/// wait for a reply that never comes still ends. For tests and examples.
#[derive(Clone, Copy, Debug)]
pub struct StepClock {
    now: Instant,
    step: Duration,
}

impl StepClock {
    /// Starts at the origin and advances `step` per reading.
    pub const fn new(step: Duration) -> StepClock {
        StepClock {
            now: Instant::ZERO,
            step,
        }
    }
}

impl Clock for StepClock {
    fn now(&mut self) -> Instant {
        let t = self.now;
        self.now = self.now + self.step;
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arithmetic_saturates() {
        let t = Instant::from_millis(2);
        assert_eq!(t.total_micros(), 2000);
        assert_eq!((t + Duration::from_micros(5)).total_micros(), 2005);
        assert_eq!(Instant::ZERO - t, Duration::ZERO);
        assert_eq!(t - Instant::ZERO, Duration::from_millis(2));
        assert_eq!(
            (Instant::from_micros(u64::MAX) + Duration::from_secs(1)).total_micros(),
            u64::MAX
        );
    }

    #[test]
    fn step_clock_advances() {
        let mut c = StepClock::new(Duration::from_micros(10));
        assert_eq!(c.now(), Instant::ZERO);
        assert_eq!(c.now(), Instant::from_micros(10));
    }
}
