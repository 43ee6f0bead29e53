//! The walking firmware's board-independent glue: the embedded genome, the
//! firmware's [`Settings`] and [`walk`], which hands both to
//! [`supervisor::run_file`], the sequence the host player runs too (genome check,
//! servo check, configure, hold, ramp, gait, safe stop; see the `supervisor` crate).
//! A board supplies a [`servo_bus::Bus`] over its UART and clock, and a
//! [`supervisor::Pace`] ([`systick::SysTickPace`] on any Cortex-M).
//!
//! The logic is not here, so it is not only tested in QEMU: `cargo test -p
//! supervisor` runs it on the host, with these settings, against the virtual AX-12A
//! bus (`supervisor/tests/firmware.rs`).
#![doc = include_str!("../README.md")]
#![no_std]
#![warn(missing_docs)]

#[cfg(feature = "systick")]
pub mod systick;

use core::sync::atomic::AtomicBool;

use controller::JointLayout;
use embedded_io::{Read, ReadReady, Write};
use servo_bus::{Bus, Clock};
pub use supervisor::{Error, Event, Monitoring, Pace, Report, Settings, StopReason};

/// The genome, flashed unchanged: `controller/tests/golden/genome.bin`, or that file
/// with one byte flipped under the `corrupt-genome` feature (see build.rs).
pub static GENOME: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/genome.bin"));

/// The firmware's settings: the supervisor's defaults (the host player's profile,
/// hold and settle times, silence rule), `net_updates` net updates (`None`: until a
/// fault), and one monitoring read after every goal write
/// ([`Monitoring::AfterEachWrite`]), so a servo's fault is seen within one sweep of
/// the layout.
pub fn settings(net_updates: Option<u64>) -> Settings {
    Settings {
        net_updates,
        monitoring: Monitoring::AfterEachWrite,
        ..Settings::default()
    }
}

/// No stop button on these boards: the walk ends at its net updates or a fault.
static NEVER: AtomicBool = AtomicBool::new(false);

/// Walks [`GENOME`] on the servos of `layout`: [`supervisor::run_file`]. A corrupt
/// genome is refused before a byte goes on the bus.
pub fn walk<T, C, P, const J: usize>(
    bus: &mut Bus<T, C>,
    layout: &JointLayout<J>,
    settings: &Settings,
    pace: &mut P,
    observe: &mut dyn FnMut(Event<'_>),
) -> Result<Report<J>, Error<T::Error>>
where
    T: Read + Write + ReadReady,
    C: Clock,
    P: Pace,
{
    supervisor::run_file(bus, GENOME, layout, settings, pace, &NEVER, observe)
}
