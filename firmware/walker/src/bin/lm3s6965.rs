//! The walker on QEMU's lm3s6965evb (TI Stellaris LM3S6965, Cortex-M3): the servo bus
//! on UART0, the controller paced by SysTick, the log and the exit status over
//! semihosting. Run it with QEMU's UART0 attached to a servo bus, e.g.
//! `-serial unix:/tmp/ax.sock` or `-serial /dev/pts/N`.
//!
//! This board is QEMU's: it uses the reset clock QEMU models and does not start the PLL.
//! Its clock is the host's (semihosting `SYS_ELAPSED`), not SysTick's count: QEMU loses
//! SysTick interrupts when the host runs it late, and that count fell 5–17 % behind the
//! host's time on a loaded machine, so the gait ran that much slower than a host peer
//! (`sim-harness serve`, whose robot runs in real time) expects. SysTick still wakes
//! the core ([`systick::SysTickPace`] sleeps until each deadline on the bus's clock).
#![no_std]
#![no_main]

use core::fmt::Write as _;
use core::sync::atomic::{AtomicBool, Ordering};
use core::time::Duration;

use controller::BIOLOID_19;
use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hio};
use panic_semihosting as _;
use servo_bus::{Bus, Config};
use walker::{Event, systick};

/// System clock after reset as QEMU models it: 5 ns × (SYSDIV + 1) with RCC's reset
/// SYSDIV of 15, i.e. 80 ns, 12.5 MHz (QEMU hw/arm/stellaris.c,
/// `ssys_calculate_system_clock`).
const SYSCLK_HZ: u32 = 12_500_000;
/// Net updates this board runs before a normal stop: a bounded run for QEMU.
const NET_UPDATES: u64 = 120;

#[entry]
fn main() -> ! {
    let mut out = hio::hstdout().ok();
    let mut log = |args: core::fmt::Arguments<'_>| {
        if let Some(out) = out.as_mut() {
            let _ = out.write_fmt(args);
            let _ = out.write_str("\n");
        }
    };
    let Some(core) = cortex_m::Peripherals::take() else {
        exit(false)
    };
    systick::start(core.SYST, SYSCLK_HZ);
    let clock: fn() -> servo_bus::Instant = if host_clock::start() {
        host_clock::now
    } else {
        log(format_args!(
            "no host clock over semihosting: SysTick's count, slow when QEMU is late"
        ));
        systick::now
    };
    let Some(uart) = uart0::Uart0::take() else {
        exit(false)
    };
    let config = Config {
        // QEMU's UART moves bytes at host speed, but the peer is a host process (and
        // QEMU's chardev a host thread) on a shared, loaded machine: more margin and
        // retries than a real bus needs.
        margin: Duration::from_millis(200),
        retries: 2,
        ..Config::default()
    };
    let mut bus = Bus::new(uart, clock, config);
    let settings = walker::settings(Some(NET_UPDATES));
    let mut pace = systick::SysTickPace::new();
    let mut checked = 0usize;
    let result = walker::walk(
        &mut bus,
        &BIOLOID_19,
        &settings,
        &mut pace,
        &mut |e| match e {
            Event::Checked(_) => checked += 1,
            Event::Configured => {
                log(format_args!("checked {checked} servos"));
                log(format_args!("configured"));
            }
            Event::Ramp { slots, .. } => log(format_args!("torque on, ramp {slots} ticks")),
            Event::Running { net_rate_hz, .. } => log(format_args!("running: {net_rate_hz} Hz")),
            Event::Stopping(r) => log(format_args!("stopping: {r:?}")),
            Event::GyroBias { raw, samples } => {
                log(format_args!("gyro bias {raw:?} from {samples} readings"))
            }
            Event::Wrote { .. } | Event::Sample(_) | Event::Sensed { .. } => {}
        },
    );
    match result {
        Ok(r) => {
            log(format_args!(
                "walked: {:?} after {} net updates; ramp {} ticks; {} reads missed",
                r.reason, r.net_updates, r.ramp_slots, r.missed_reads
            ));
            let late = pace.max_late_us();
            log(format_args!("latest tick: {late} us after its deadline"));
            exit(true)
        }
        Err(e) => {
            log(format_args!("refused: {e}"));
            exit(false)
        }
    }
}

/// Halts: semihosting exit under QEMU (a real board without a debugger would sit in
/// the loop with the servos limp or untouched).
fn exit(ok: bool) -> ! {
    debug::exit(if ok {
        debug::EXIT_SUCCESS
    } else {
        debug::EXIT_FAILURE
    });
    loop {
        cortex_m::asm::wfi();
    }
}

/// The host's monotonic clock, read over semihosting: `SYS_TICKFREQ` and `SYS_ELAPSED`
/// (Arm semihosting v2, operations 0x31 and 0x30). QEMU answers them from its host
/// clock in nanoseconds since start-up, whether or not it runs the guest on time.
mod host_clock {
    use core::cell::Cell;
    use core::sync::atomic::{AtomicU32, Ordering};

    use cortex_m::interrupt::{self, Mutex};
    use cortex_m_semihosting::{nr, syscall1};
    use servo_bus::Instant;

    /// Host ticks per microsecond, set by [`start`].
    static TICKS_PER_US: AtomicU32 = AtomicU32::new(1);
    /// The latest reading, µs: the clock never goes backwards, even if a call fails.
    static LAST_US: Mutex<Cell<u64>> = Mutex::new(Cell::new(0));

    /// Whether the host has the clock, at a whole number of ticks per microsecond.
    pub fn start() -> bool {
        // SAFETY: SYS_TICKFREQ takes no parameter block (r1 = 0) and touches no memory;
        // it returns the tick rate, or -1 if the host has none.
        let hz = unsafe { syscall1(nr::TICKFREQ, 0) };
        let Ok(hz) = u32::try_from(hz) else {
            return false;
        };
        if hz < 1_000_000 || hz % 1_000_000 != 0 {
            return false;
        }
        TICKS_PER_US.store(hz / 1_000_000, Ordering::Relaxed);
        elapsed().is_some()
    }

    /// Host ticks since QEMU started, or `None` if the call failed.
    fn elapsed() -> Option<u64> {
        let mut ticks = [0u32; 2];
        // SAFETY: SYS_ELAPSED writes two words (low, high) at the address in r1, which
        // is `ticks`: live, aligned and writable for the call. It returns 0 or -1.
        let status = unsafe { syscall1(nr::ELAPSED, ticks.as_mut_ptr() as usize) };
        (status == 0).then(|| u64::from(ticks[0]) | u64::from(ticks[1]) << 32)
    }

    /// Microseconds since QEMU started, as a `servo_bus::Clock`.
    pub fn now() -> Instant {
        let per_us = u64::from(TICKS_PER_US.load(Ordering::Relaxed).max(1));
        let read = elapsed().map(|t| t / per_us);
        interrupt::free(|cs| {
            let last = LAST_US.borrow(cs);
            let us = read.unwrap_or(0).max(last.get());
            last.set(us);
            Instant::from_micros(us)
        })
    }
}

/// UART0 of the LM3S6965, an ARM PL011 with TI's register layout (LM3S6965 data
/// sheet, ch. 12 "Universal Asynchronous Receivers/Transmitters"), polled: 8N1 with
/// the 16-byte FIFOs on. Full duplex on PA0 (U0Rx) and PA1 (U0Tx); a half-duplex
/// AX-12 line needs a direction buffer (74LS241) or `Config::echo` with the pins tied.
mod uart0 {
    use super::*;

    /// UART0 base address (data sheet, table 2-4, memory map).
    const BASE: usize = 0x4000_C000;
    /// Data (UARTDR): bits 7:0 data, 11:8 the receive errors OE, BE, PE, FE.
    const DR: usize = BASE;
    /// Flags (UARTFR): TXFF bit 5, RXFE bit 4, BUSY bit 3.
    const FR: usize = BASE + 0x018;
    const IBRD: usize = BASE + 0x024;
    const FBRD: usize = BASE + 0x028;
    const LCRH: usize = BASE + 0x02C;
    const CTL: usize = BASE + 0x030;
    const FR_TXFF: u32 = 1 << 5;
    const FR_RXFE: u32 = 1 << 4;
    const FR_BUSY: u32 = 1 << 3;
    /// LCRH: WLEN = 8 bits (6:5 = 0b11), FEN FIFOs on (bit 4).
    const LCRH_8N1_FIFO: u32 = 0b11 << 5 | 1 << 4;
    /// CTL: UARTEN (0), TXE (8), RXE (9).
    const CTL_ON: u32 = 1 | 1 << 8 | 1 << 9;
    /// System control RCGC1 (UART0 clock, bit 0) and RCGC2 (GPIOA clock, bit 0).
    const RCGC1: usize = 0x400F_E104;
    const RCGC2: usize = 0x400F_E108;
    /// GPIO port A AFSEL and DEN: PA0/PA1 to the UART.
    const GPIOA_AFSEL: usize = 0x4000_4420;
    const GPIOA_DEN: usize = 0x4000_451C;
    /// 1 Mbps with 16× oversampling: BRD = SYSCLK / (16 × 1 000 000) = 0.78125,
    /// 64ths in FBRD. Below 1 the silicon cannot do it (start the PLL first); QEMU
    /// does not model the line rate, so the value only documents the intent.
    const BRD_64THS: u32 = (SYSCLK_HZ * 4).div_ceil(1_000_000);

    static TAKEN: AtomicBool = AtomicBool::new(false);

    /// A receive error reported in UARTDR.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub struct LineError(pub u8);

    impl core::fmt::Display for LineError {
        fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
            // Bits 11:8 of UARTDR shifted down: OE 3, BE 2, PE 1, FE 0.
            write!(f, "UART0 receive error bits {:#06b} (OE BE PE FE)", self.0)
        }
    }

    impl core::error::Error for LineError {}

    impl embedded_io::Error for LineError {
        fn kind(&self) -> embedded_io::ErrorKind {
            embedded_io::ErrorKind::Other
        }
    }

    /// The one handle to UART0.
    pub struct Uart0 {
        _private: (),
    }

    fn read(addr: usize) -> u32 {
        // SAFETY: `addr` is one of the constant register addresses above, all in the
        // LM3S6965's always-mapped peripheral space, 4-aligned; a volatile read of a
        // device register creates no Rust reference and has no side effect other than
        // the hardware's (UARTDR pops the FIFO, which only `Uart0` does, and only one
        // `Uart0` exists: `take`).
        unsafe { core::ptr::read_volatile(addr as *const u32) }
    }

    fn write(addr: usize, value: u32) {
        // SAFETY: as in `read`; writes only reach UART0, GPIOA's alternate-function
        // bits for PA0/PA1 and clock gates, which nothing else in this firmware uses.
        unsafe { core::ptr::write_volatile(addr as *mut u32, value) }
    }

    impl Uart0 {
        /// Clocks and configures UART0 once; `None` if it was already taken.
        pub fn take() -> Option<Uart0> {
            if TAKEN.swap(true, Ordering::AcqRel) {
                return None;
            }
            write(RCGC1, read(RCGC1) | 1);
            write(RCGC2, read(RCGC2) | 1);
            write(GPIOA_AFSEL, read(GPIOA_AFSEL) | 0b11);
            write(GPIOA_DEN, read(GPIOA_DEN) | 0b11);
            write(CTL, 0);
            write(IBRD, BRD_64THS / 64);
            write(FBRD, BRD_64THS % 64);
            write(LCRH, LCRH_8N1_FIFO);
            write(CTL, CTL_ON);
            Some(Uart0 { _private: () })
        }
    }

    impl embedded_io::ErrorType for Uart0 {
        type Error = LineError;
    }

    impl embedded_io::ReadReady for Uart0 {
        fn read_ready(&mut self) -> Result<bool, LineError> {
            Ok(read(FR) & FR_RXFE == 0)
        }
    }

    impl embedded_io::Read for Uart0 {
        /// Blocks for the first byte, then takes what the FIFO holds.
        fn read(&mut self, buf: &mut [u8]) -> Result<usize, LineError> {
            if buf.is_empty() {
                return Ok(0);
            }
            while read(FR) & FR_RXFE != 0 {}
            let mut n = 0;
            while n < buf.len() && read(FR) & FR_RXFE == 0 {
                let d = read(DR);
                let errors = ((d >> 8) & 0xF) as u8;
                if errors != 0 {
                    return Err(LineError(errors));
                }
                buf[n] = d as u8;
                n += 1;
            }
            Ok(n)
        }
    }

    impl embedded_io::Write for Uart0 {
        fn write(&mut self, buf: &[u8]) -> Result<usize, LineError> {
            for &b in buf {
                while read(FR) & FR_TXFF != 0 {}
                write(DR, u32::from(b));
            }
            Ok(buf.len())
        }

        fn flush(&mut self) -> Result<(), LineError> {
            while read(FR) & FR_BUSY != 0 {}
            Ok(())
        }
    }
}
