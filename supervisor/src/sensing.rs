//! Sensor feedback for closed-loop genomes, read in one place: the IMU through an
//! [`ImuSource`] (the bus device at ID 100, [`BusImu`], or a board's own chip), the two
//! ankle-pitch servos' Present Load over the servo bus, and the heading setpoint, put
//! together as the controller's [`Sensors`] before every net update.
//!
//! An open-loop genome reads nothing: the sequence never calls an [`ImuSource`] and never
//! reads a load, so its bus traffic is byte for byte what it was before sensors existed.

use core::fmt;
use core::time::Duration;

use embedded_io::{Read, ReadReady, Write};
use servo_bus::imu::{self, ImuReading};
use servo_bus::startup::Profile;
use servo_bus::{Bus, Clock, Id, StatusError, registers};

/// Fresh IMU samples averaged for the gyro bias, with the servos holding where they stand
/// after torque on, before the ramp.
///
/// The MPU-6050's zero-rate output is only specified to ±20 °/s, so it is measured, not
/// assumed. At the simulated chip's setting (DLPF_CFG 3, 42 Hz, 100 Hz sample rate;
/// `sim-harness`'s imu.rs, the one the genomes were evolved with, and the MPU-6050 set-up
/// of `firmware/walker`) its noise is 0.005 °/s/√Hz × √42 Hz = 0.032 °/s RMS, 4.2 LSB at
/// 131 LSB/(°/s); samples [`GYRO_BIAS_SPACING_S`] apart are nearly independent (the filter's
/// time constant is 3.8 ms), so the mean of 32 is within 0.75 LSB (0.006 °/s, 0.3° of
/// heading a minute) of the bias, one standard error: about the half LSB that rounding
/// to an i16 costs anyway. 32 samples 10 ms apart take 0.32 s, which delays the ramp by
/// that much; more would buy little the rounding keeps.
pub const GYRO_BIAS_SAMPLES: u16 = 32;

/// Robot seconds between the bias readings: the simulated IMU's sample period (100 Hz), so
/// that each reading is a new sample. A reading whose sample count has not moved is not
/// counted.
pub const GYRO_BIAS_SPACING_S: f64 = 0.010;

/// The joints whose servos' Present Load is [`Sensors::foot_load_raw`], left then right,
/// by name (in `controller::BIOLOID_19` they are indices 15 and 14).
pub const ANKLE_PITCH_LEFT_RIGHT: [&str; 2] = ["l_ankle_pitch", "r_ankle_pitch"];

/// The layout indices of [`ANKLE_PITCH_LEFT_RIGHT`], if the layout has both joints.
pub fn ankle_pitch_indices<const J: usize>(
    layout: &controller::JointLayout<J>,
) -> Option<[usize; 2]> {
    let find = |name: &str| layout.joints.iter().position(|j| j.name == name);
    Some([
        find(ANKLE_PITCH_LEFT_RIGHT[0])?,
        find(ANKLE_PITCH_LEFT_RIGHT[1])?,
    ])
}

pub use controller::{GyroSum, Sensors};

/// One IMU sample, raw, as [`Sensors`] takes it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ImuSample {
    /// Gyro X, Y, Z, LSB at ±250 °/s.
    pub gyro_raw: [i16; 3],
    /// Accelerometer X, Y, Z, LSB at ±2 g.
    pub accel_raw: [i16; 3],
    /// The device's sample counter, if it has one (the bus IMU's register 36): a reading
    /// whose count has not moved since the last is stale.
    pub sample_count: Option<u16>,
    /// The running sums of every gyro sample the counter counted (X, Y, Z), wrapping, if
    /// the device keeps them (the bus IMU's registers 24–35, the MPU-6050 source's FIFO):
    /// the controller's attitude then integrates every sample, not one per net update.
    pub gyro_sum: Option<[i32; 3]>,
}

/// The gyro samples between an earlier reading `before` and `now`, as the controller
/// takes them ([`controller::GyroSum`]); none unless both readings carry sums and a
/// sample count.
pub fn gyro_sum_between(now: &ImuSample, before: &ImuSample) -> GyroSum {
    match (
        now.gyro_sum,
        now.sample_count,
        before.gyro_sum,
        before.sample_count,
    ) {
        (Some(sum), Some(count), Some(sum0), Some(count0)) => {
            GyroSum::between(sum, count, sum0, count0)
        }
        _ => GyroSum::NONE,
    }
}

impl ImuSample {
    /// Whether every gyro and accelerometer word is the same value: what a dead chip, one
    /// held in reset or a stuck data line reads (all 0x0000 or all 0xFFFF). A live
    /// accelerometer always reads gravity on some axis, and noise moves the rest.
    pub fn is_stuck(&self) -> bool {
        let first = self.gyro_raw[0];
        self.gyro_raw
            .iter()
            .chain(&self.accel_raw)
            .all(|&w| w == first)
    }
}

impl From<ImuReading> for ImuSample {
    fn from(r: ImuReading) -> ImuSample {
        ImuSample {
            gyro_raw: r.gyro_raw,
            accel_raw: r.accel_raw,
            sample_count: Some(r.sample_count),
            gyro_sum: Some(r.gyro_sum),
        }
    }
}

/// Why the sensors cannot be trusted: the reason of a safe stop
/// ([`crate::StopReason::Sensor`]) or of a refusal at start-up ([`crate::Error::Sensor`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SensorFault {
    /// The IMU did not answer: at start-up, or two net updates in a row.
    ImuSilent,
    /// The device where the IMU should be reports another model (a bus device's Model
    /// Number, an I2C chip's WHO_AM_I).
    NotAnImu {
        /// What it reported.
        model: u16,
    },
    /// The bus IMU answered with error bits.
    ImuError(StatusError),
    /// Every gyro and accelerometer word read the same value ([`ImuSample::is_stuck`]).
    ImuStuck,
    /// The IMU's sample counter did not move for two net updates in a row: it is frozen.
    ImuStale,
    /// An ankle-pitch servo did not answer a Present Load read two net updates in a row.
    LoadSilent {
        /// The servo.
        id: Id,
    },
}

impl fmt::Display for SensorFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SensorFault::ImuSilent => f.write_str("the IMU does not answer"),
            SensorFault::NotAnImu { model } => {
                write!(
                    f,
                    "the device at the IMU's address is model {model:#06x}, not an IMU"
                )
            }
            SensorFault::ImuError(e) => write!(f, "the IMU reports {e}"),
            SensorFault::ImuStuck => f.write_str("the IMU reads the same value on every axis"),
            SensorFault::ImuStale => f.write_str("the IMU's samples stopped changing"),
            SensorFault::LoadSilent { id } => {
                write!(f, "ankle servo {id} does not answer its Present Load read")
            }
        }
    }
}

impl core::error::Error for SensorFault {}

/// What went wrong with one IMU read.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ImuError<E> {
    /// No usable answer this time (a timeout, a damaged reply, an I2C NACK, a stale
    /// sample): the next net update may do better. The sequence reuses the last reading
    /// once, and stops on a second miss in a row.
    Missed,
    /// The IMU answered but cannot be trusted: stop now.
    Fault(SensorFault),
    /// The servo bus's link failed.
    Link(servo_bus::Error<E>),
}

/// Where the IMU's readings come from. The sequence calls [`ImuSource::start`] once, after
/// every servo passed its check and before anything is written, and [`ImuSource::read`]
/// before every net update of a closed-loop genome (never for an open-loop one). Both get
/// the servo bus, which a source on another bus (I2C) ignores.
pub trait ImuSource {
    /// Finds the IMU and sets it up for the profile; a fault refuses the walk before
    /// torque goes on.
    fn start<T, C>(
        &mut self,
        bus: &mut Bus<T, C>,
        profile: &Profile,
    ) -> Result<(), ImuError<T::Error>>
    where
        T: Read + Write + ReadReady,
        C: Clock;

    /// One sample, now.
    fn read<T, C>(&mut self, bus: &mut Bus<T, C>) -> Result<ImuSample, ImuError<T::Error>>
    where
        T: Read + Write + ReadReady,
        C: Clock;
}

/// The IMU as a device on the servo bus ([`servo_bus::imu`]): the virtual robot's
/// (`sim-harness serve`), or a sensor module with the same control table. One 14-byte
/// READ per sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BusImu {
    /// Its bus ID.
    pub id: Id,
}

impl Default for BusImu {
    /// ID 100, [`servo_bus::imu::DEFAULT_ID`].
    fn default() -> BusImu {
        BusImu {
            id: Id::servo(imu::DEFAULT_ID).unwrap_or(Id::BROADCAST),
        }
    }
}

/// A bus result as an IMU read's outcome: transient failures are misses, error bits a
/// fault, a link failure the link's.
fn classify<E>(e: servo_bus::Error<E>) -> ImuError<E> {
    match e {
        servo_bus::Error::Servo { error, .. } if error != StatusError::CHECKSUM => {
            ImuError::Fault(SensorFault::ImuError(error))
        }
        e if e.is_transient() => ImuError::Missed,
        e => ImuError::Link(e),
    }
}

impl ImuSource for BusImu {
    /// Reads the Model Number (it must be [`servo_bus::imu::MODEL_NUMBER_VALUE`]), then
    /// writes the profile's Return Delay Time if the device has another, as the servos
    /// get: the factory 500 µs would make every read 400 µs longer.
    fn start<T, C>(
        &mut self,
        bus: &mut Bus<T, C>,
        profile: &Profile,
    ) -> Result<(), ImuError<T::Error>>
    where
        T: Read + Write + ReadReady,
        C: Clock,
    {
        let silent = |e| match classify(e) {
            ImuError::Missed => ImuError::Fault(SensorFault::ImuSilent),
            other => other,
        };
        let model = bus
            .read_register(self.id, &imu::MODEL_NUMBER)
            .map_err(silent)?;
        if model != imu::MODEL_NUMBER_VALUE {
            return Err(ImuError::Fault(SensorFault::NotAnImu { model }));
        }
        let delay = u16::from(profile.return_delay_raw());
        let now = bus
            .read_register(self.id, &imu::RETURN_DELAY_TIME)
            .map_err(silent)?;
        if now != delay {
            bus.write_register(self.id, &registers::RETURN_DELAY_TIME, delay)
                .map_err(silent)?;
        }
        Ok(())
    }

    fn read<T, C>(&mut self, bus: &mut Bus<T, C>) -> Result<ImuSample, ImuError<T::Error>>
    where
        T: Read + Write + ReadReady,
        C: Clock,
    {
        bus.read_imu(self.id).map(ImuSample::from).map_err(classify)
    }
}

/// The rounded mean of `n` readings summed in `sum`, per axis (half away from zero): the
/// gyro bias. `sim-harness` takes its simulated bias with this too, over the last
/// [`GYRO_BIAS_SAMPLES`] samples of its settle.
pub fn bias_from_sum(sum: [i32; 3], n: u16) -> [i16; 3] {
    let n = i32::from(n.max(1));
    sum.map(|s| {
        let half = if s < 0 { -n / 2 } else { n / 2 };
        // Within i16: the mean of i16 values, rounded.
        ((s + half) / n).clamp(i32::from(i16::MIN), i32::from(i16::MAX)) as i16
    })
}

/// What the sensor reads of a closed-loop walk did ([`crate::Report::sensors`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorStats {
    /// The gyro bias measured at start-up and given to the controller.
    pub gyro_bias_raw: [i16; 3],
    /// IMU readings averaged for it ([`GYRO_BIAS_SAMPLES`], fewer if some were missed).
    pub bias_samples: u16,
    /// Net updates that read the sensors.
    pub updates: u64,
    /// Net updates where a read (the IMU or a load) missed and its last good value was
    /// used instead.
    pub reused: u64,
    /// Bus time of one net update's sensor reads (the IMU and both loads), shortest.
    pub min: Duration,
    /// Mean.
    pub mean: Duration,
    /// Longest.
    pub max: Duration,
    /// The net period it is spent from, wall time (100 ms at 10 Hz without speed-up).
    pub net_period: Duration,
}

impl SensorStats {
    /// The mean sensor time as a fraction of the net period.
    pub fn mean_fraction(&self) -> f64 {
        let p = self.net_period.as_secs_f64();
        if p > 0.0 {
            self.mean.as_secs_f64() / p
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bias_is_the_mean_rounded_half_away_from_zero() {
        assert_eq!(bias_from_sum([64 * 5, -64 * 5, 0], 64), [5, -5, 0]);
        assert_eq!(bias_from_sum([32, -32, 31], 64), [1, -1, 0]);
        assert_eq!(
            bias_from_sum([i32::from(i16::MIN) * 64, 0, 0], 64)[0],
            i16::MIN
        );
        assert_eq!(bias_from_sum([7, 0, 0], 0), [7, 0, 0], "n = 0 counts as 1");
    }

    #[test]
    fn a_dead_chip_reads_stuck_a_live_one_does_not() {
        let zero = ImuSample::default();
        assert!(zero.is_stuck());
        let ones = ImuSample {
            gyro_raw: [-1; 3],
            accel_raw: [-1; 3],
            sample_count: None,
            gyro_sum: None,
        };
        assert!(ones.is_stuck());
        let level = ImuSample {
            accel_raw: [0, 0, 16384],
            ..zero
        };
        assert!(!level.is_stuck());
    }

    #[test]
    fn the_samples_between_two_readings_need_a_sum_and_a_count_in_both() {
        let at = |sum, count| ImuSample {
            gyro_sum: Some([sum, -sum, 1]),
            sample_count: Some(count),
            ..ImuSample::default()
        };
        assert_eq!(
            gyro_sum_between(&at(5, 2), &at(i32::MAX, 65535)),
            GyroSum {
                sum_raw: [i32::MIN + 6, i32::MAX - 5, 0],
                samples: 3
            }
        );
        let no_sum = ImuSample {
            gyro_sum: None,
            ..at(5, 2)
        };
        assert_eq!(gyro_sum_between(&no_sum, &at(0, 0)), GyroSum::NONE);
        assert_eq!(gyro_sum_between(&at(5, 2), &no_sum), GyroSum::NONE);
        assert_eq!(
            gyro_sum_between(&at(5, 2), &ImuSample::default()),
            GyroSum::NONE,
            "the first reading has nothing before it"
        );
    }

    #[test]
    fn the_ankle_joints_are_indices_15_and_14_of_the_bioloid() {
        // The indices the simulation reads its loads from (sim-harness's sensing.rs).
        assert_eq!(ankle_pitch_indices(&controller::BIOLOID_19), Some([15, 14]));
    }
}
