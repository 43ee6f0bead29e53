//! Seeded fault injection for tests: a middleware that damages the bytes any
//! `embedded_io` link delivers, and the small generator behind it.
//!
//! Wrap the link under a [`Bus`](crate::Bus) to see how it copes with a noisy
//! line, on the host or on a board; the [`VirtualBus`](crate::virtual_bus::VirtualBus)
//! uses the same generator for its per-reply faults.

use embedded_io::{ErrorType, Read, ReadReady, Write};

/// xorshift64*: small, fast, seedable, and the same on every target.
#[derive(Clone, Copy, Debug)]
pub struct SeededRng {
    state: u64,
}

impl SeededRng {
    /// A generator for `seed`; every seed, zero included, gives a good stream.
    pub const fn new(seed: u64) -> SeededRng {
        // XOR with the golden-ratio constant keeps seed 0 away from the
        // all-zero state, where xorshift would stick.
        SeededRng {
            state: seed ^ 0x9E37_79B9_7F4A_7C15,
        }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.state;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.state = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// True with probability `p` (none at or below 0, always at or above 1).
    pub fn chance(&mut self, p: f32) -> bool {
        if p <= 0.0 {
            return false;
        }
        // 24 random bits give a uniform value in [0, 1).
        let u = (self.next_u64() >> 40) as f32 / (1u32 << 24) as f32;
        u < p
    }

    /// A value in `0..n` (0 when `n` is 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n.max(1) as u64) as usize
    }
}

/// How a [`FaultInjector`] damages the bytes it reads.
#[derive(Clone, Copy, PartialEq, Debug, Default)]
pub struct ByteFaults {
    /// Seed of the generator.
    pub seed: u64,
    /// Chance that a byte read is lost.
    pub drop: f32,
    /// Chance that a byte read has one bit flipped.
    pub corrupt: f32,
}

/// A link whose incoming bytes are dropped or corrupted at seeded random.
/// Writes pass through untouched.
#[derive(Debug)]
pub struct FaultInjector<T> {
    inner: T,
    faults: ByteFaults,
    rng: SeededRng,
    dropped: u64,
    corrupted: u64,
}

impl<T> FaultInjector<T> {
    /// Wraps `inner`.
    pub fn new(inner: T, faults: ByteFaults) -> FaultInjector<T> {
        FaultInjector {
            inner,
            faults,
            rng: SeededRng::new(faults.seed),
            dropped: 0,
            corrupted: 0,
        }
    }

    /// The wrapped link.
    pub fn inner_mut(&mut self) -> &mut T {
        &mut self.inner
    }

    /// Gives the wrapped link back.
    pub fn into_inner(self) -> T {
        self.inner
    }

    /// Bytes dropped so far.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Bytes corrupted so far.
    pub fn corrupted(&self) -> u64 {
        self.corrupted
    }
}

impl<T: ErrorType> ErrorType for FaultInjector<T> {
    type Error = T::Error;
}

impl<T: Read> Read for FaultInjector<T> {
    /// May return 0 when every byte read was dropped.
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, T::Error> {
        let n = self.inner.read(buf)?;
        let mut kept = 0;
        for i in 0..n {
            let mut b = buf[i];
            if self.rng.chance(self.faults.drop) {
                self.dropped += 1;
                continue;
            }
            if self.rng.chance(self.faults.corrupt) {
                b ^= 1 << self.rng.below(8);
                self.corrupted += 1;
            }
            buf[kept] = b;
            kept += 1;
        }
        Ok(kept)
    }
}

impl<T: ReadReady> ReadReady for FaultInjector<T> {
    fn read_ready(&mut self) -> Result<bool, T::Error> {
        self.inner.read_ready()
    }
}

impl<T: Write> Write for FaultInjector<T> {
    fn write(&mut self, buf: &[u8]) -> Result<usize, T::Error> {
        self.inner.write(buf)
    }

    fn flush(&mut self) -> Result<(), T::Error> {
        self.inner.flush()
    }
}

#[cfg(test)]
mod tests {
    use core::time::Duration;

    use super::*;
    use crate::bus::{Bus, Config, Error};
    use crate::packet::Id;
    use crate::registers;
    use crate::time::StepClock;
    use crate::virtual_bus::VirtualBus;

    #[test]
    fn rng_is_seeded_and_spread() {
        let mut a = SeededRng::new(0);
        let mut b = SeededRng::new(0);
        assert_eq!(a.next_u64(), b.next_u64());
        assert_ne!(SeededRng::new(1).next_u64(), SeededRng::new(2).next_u64());
        let hits = (0..10_000).filter(|_| a.chance(0.25)).count();
        assert!((2_200..2_800).contains(&hits), "{hits}");
        assert!(!a.chance(0.0));
        assert!(a.chance(1.0));
        assert!((0..100).all(|_| a.below(7) < 7));
    }

    /// The bus over a noisy link: with retries nearly every exchange gets
    /// through. Not all: the one-byte checksum cannot see two errors that
    /// cancel out, so a damaged reply now and then passes as good (here, once,
    /// as a false Overload bit).
    #[test]
    fn bus_over_noisy_link() {
        let vb = VirtualBus::<_, 2>::with_linear_plant(&[1, 2]).unwrap();
        let noisy = FaultInjector::new(
            vb,
            ByteFaults {
                seed: 9,
                drop: 0.01,
                corrupt: 0.02,
            },
        );
        let config = Config {
            retries: 10,
            ..Config::default()
        };
        let mut bus = Bus::new(noisy, StepClock::new(Duration::from_micros(100)), config);
        let id = Id::servo(2).unwrap();
        let mut good = 0;
        for v in 0..200u16 {
            let wrote = bus.write_register(id, &registers::GOAL_POSITION, v);
            if wrote.is_ok() && bus.read_register(id, &registers::GOAL_POSITION) == Ok(v) {
                good += 1;
            }
        }
        assert!(good >= 195, "{good} of 200");
        let t = bus.transport();
        assert!(t.dropped() > 0 && t.corrupted() > 0);

        let vb = VirtualBus::<_, 2>::with_linear_plant(&[1, 2]).unwrap();
        let noisy = FaultInjector::new(
            vb,
            ByteFaults {
                seed: 1,
                drop: 0.0,
                corrupt: 1.0,
            },
        );
        let mut bus = Bus::new(
            noisy,
            StepClock::new(Duration::from_micros(100)),
            Config::default(),
        );
        let e = bus.read_register(id, &registers::MODEL_NUMBER).unwrap_err();
        assert!(e.is_transient(), "{e:?}");
        assert!(!matches!(e, Error::Io(_) | Error::Refused(_)));
    }
}
