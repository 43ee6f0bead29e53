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
#![cfg_attr(not(test), no_std)]
#![warn(missing_docs)]

pub mod mpu6050;
#[cfg(feature = "systick")]
pub mod systick;

use core::sync::atomic::{AtomicBool, AtomicI16};

use controller::JointLayout;
use embedded_io::{Read, ReadReady, Write};
use servo_bus::{Bus, Clock};
pub use supervisor::{
    BusImu, Error, Event, ImuSource, Monitoring, Pace, Report, Settings, StopReason,
};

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
/// genome is refused before a byte goes on the bus. A closed-loop genome reads the IMU
/// on the servo bus at ID 100 ([`BusImu`], as under QEMU) and walks heading 0.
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

/// Heading 0 for boards that have no way to command another.
static STRAIGHT: AtomicI16 = AtomicI16::new(0);

/// [`walk`] with the IMU of a closed-loop genome from `imu` (the board's own
/// [`mpu6050::Mpu6050`] on I2C, or [`BusImu`]) and its heading setpoint from
/// `heading_cdeg` (`None`: straight on, heading 0): [`supervisor::run_file_sensed`].
/// An open-loop genome never touches `imu`.
pub fn walk_with<T, C, P, S, const J: usize>(
    bus: &mut Bus<T, C>,
    layout: &JointLayout<J>,
    settings: &Settings,
    imu: &mut S,
    heading_cdeg: Option<&AtomicI16>,
    pace: &mut P,
    observe: &mut dyn FnMut(Event<'_>),
) -> Result<Report<J>, Error<T::Error>>
where
    T: Read + Write + ReadReady,
    C: Clock,
    P: Pace,
    S: ImuSource,
{
    supervisor::run_file_sensed(
        bus,
        GENOME,
        layout,
        settings,
        imu,
        heading_cdeg.unwrap_or(&STRAIGHT),
        pace,
        &NEVER,
        observe,
    )
}
