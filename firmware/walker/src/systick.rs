//! A Cortex-M time base and net-rate ticker on SysTick, for any board: a millisecond
//! count kept by the SysTick interrupt, refined by its down-counter. Wraps after 2³²
//! ms (49 days). [`start`] once, then [`now`] is a [`servo_bus::Clock`] (a plain
//! `fn() -> Instant`) and [`SysTickTicker`] paces the controller.
//!
//! The count is only as good as the interrupts: a period that ends while the last
//! one's interrupt is still pending is not counted, and the clock falls a millisecond
//! behind. On silicon that takes interrupts masked for over a millisecond (this
//! firmware masks them for microseconds at most). QEMU loses periods whenever the host
//! runs it late: on a loaded 2-core host the count ran 5–17 % slow, by a different
//! amount each run. A board can keep SysTick's wake-ups and put the ticker's deadlines
//! on a better clock: [`SysTickTicker::with_clock`].

use core::sync::atomic::{AtomicU32, Ordering};

use cortex_m::peripheral::{SYST, syst::SystClkSource};
use cortex_m_rt::exception;
use servo_bus::Instant;

use crate::Ticker;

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

/// Deadlines every `1 / hz` seconds on the SysTick time base (or another clock),
/// sleeping (WFI) until each; the SysTick interrupt wakes the core every millisecond.
#[derive(Debug)]
pub struct SysTickTicker {
    clock: fn() -> Instant,
    period_us: u64,
    next: u64,
    max_late_us: u64,
}

impl Default for SysTickTicker {
    fn default() -> Self {
        SysTickTicker::new()
    }
}

impl SysTickTicker {
    /// A ticker on [`now`]; [`Ticker::start`] sets its rate.
    pub fn new() -> Self {
        SysTickTicker::with_clock(now)
    }

    /// A ticker whose deadlines are on `clock` (which must never go backwards), still
    /// woken by the SysTick interrupt ([`start`] it first): a wake-up that comes late
    /// only makes that tick late, where a lost interrupt would slow [`now`] for good.
    pub fn with_clock(clock: fn() -> Instant) -> Self {
        SysTickTicker {
            clock,
            period_us: 0,
            next: 0,
            max_late_us: 0,
        }
    }

    /// The latest [`Ticker::wait`] returned after its deadline, µs: how late a goal
    /// write could have gone out.
    pub fn max_late_us(&self) -> u64 {
        self.max_late_us
    }
}

impl Ticker for SysTickTicker {
    fn start(&mut self, hz: f32) {
        // The genome's net rate was validated; 50 Hz only guards a nonsense value.
        let hz = if hz.is_finite() && hz > 0.0 { hz } else { 50.0 };
        self.period_us = ((1e6 / hz) as u64).max(1);
        self.next = (self.clock)().total_micros() + self.period_us;
    }

    fn wait(&mut self) -> u32 {
        let mut t = (self.clock)().total_micros();
        while t < self.next {
            cortex_m::asm::wfi();
            t = (self.clock)().total_micros();
        }
        self.max_late_us = self.max_late_us.max(t - self.next);
        let late = ((t - self.next) / self.period_us.max(1)) as u32;
        self.next += self.period_us.max(1) * (u64::from(late) + 1);
        late
    }
}
