//! A Cortex-M time base and a pace on SysTick, for any board: a millisecond
//! count kept by the SysTick interrupt, refined by its down-counter. Wraps after 2³²
//! ms (49 days). [`start`] once, then [`now`] is a [`servo_bus::Clock`] (a plain
//! `fn() -> Instant`) and [`SysTickPace`] waits for the supervisor's deadlines.
//!
//! The count is only as good as the interrupts: a period that ends while the last
//! one's interrupt is still pending is not counted, and the clock falls a millisecond
//! behind. On silicon that takes interrupts masked for over a millisecond (this
//! firmware masks them for microseconds at most). QEMU loses periods whenever the host
//! runs it late: on a loaded 2-core host the count ran 5–17 % slow, by a different
//! amount each run. A board can keep SysTick's wake-ups and put the deadlines on a
//! better clock: give the bus that clock; [`SysTickPace`] waits on the bus's clock.

use core::sync::atomic::{AtomicU32, Ordering};

use cortex_m::peripheral::{SYST, syst::SystClkSource};
use cortex_m_rt::exception;
use servo_bus::{Clock, Instant};
use supervisor::Pace;

static MILLIS: AtomicU32 = AtomicU32::new(0);
/// SysTick reload value, set by [`start`].
static RELOAD: AtomicU32 = AtomicU32::new(0);
/// Core clock cycles per microsecond, set by [`start`].
static CYCLES_PER_US: AtomicU32 = AtomicU32::new(1);

#[exception]
fn SysTick() {
    MILLIS.fetch_add(1, Ordering::Relaxed);
}

/// Starts the 1 kHz SysTick interrupt from the core clock of `core_hz` (at least
/// 1 MHz; SysTick's 24-bit reload limits it to 16.7 GHz).
pub fn start(mut syst: SYST, core_hz: u32) {
    let reload = (core_hz / 1000).clamp(1000, 1 << 24) - 1;
    RELOAD.store(reload, Ordering::Relaxed);
    CYCLES_PER_US.store((core_hz / 1_000_000).max(1), Ordering::Relaxed);
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(reload);
    syst.clear_current();
    syst.enable_interrupt();
    syst.enable_counter();
}

/// Microseconds since [`start`].
pub fn now() -> Instant {
    let reload = RELOAD.load(Ordering::Relaxed);
    let per_us = CYCLES_PER_US.load(Ordering::Relaxed);
    loop {
        let before = MILLIS.load(Ordering::Relaxed);
        let left = SYST::get_current();
        // The interrupt came in between: the counter reloaded, read again.
        if MILLIS.load(Ordering::Relaxed) != before {
            continue;
        }
        let sub_us = (reload - left.min(reload)) / per_us;
        return Instant::from_micros(u64::from(before) * 1000 + u64::from(sub_us));
    }
}

/// Waits for each deadline asleep (WFI); the SysTick interrupt wakes the core every
/// millisecond. The deadlines are on the bus's clock, whichever the board gives it
/// ([`now`], or a better one: a wake-up that comes late only makes that write late,
/// where a lost interrupt would slow [`now`] for good).
#[derive(Debug, Default)]
pub struct SysTickPace {
    max_late_us: u64,
}

impl SysTickPace {
    /// A pace; [`start`] SysTick first, or nothing wakes the core.
    pub fn new() -> Self {
        SysTickPace::default()
    }

    /// The latest [`Pace::wait_until`] returned after its deadline, µs: how late a goal
    /// write could have gone out.
    pub fn max_late_us(&self) -> u64 {
        self.max_late_us
    }
}

impl Pace for SysTickPace {
    fn wait_until<C: Clock>(&mut self, clock: &mut C, deadline: Instant) {
        let mut t = clock.now();
        while t < deadline {
            cortex_m::asm::wfi();
            t = clock.now();
        }
        self.max_late_us = self.max_late_us.max((t - deadline).as_micros() as u64);
    }
}
