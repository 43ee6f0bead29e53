//! The MPU-6050 on a board's I2C bus as the walk's [`ImuSource`]: for a board with the
//! chip on its own I2C pins rather than a sensor module on the servo bus. Generic over
//! `embedded_hal::i2c::I2c` (1.0), so any HAL's I2C peripheral drives it.
//!
//! Set-up ([`INIT`], register numbers and fields from the MPU-6050 register map, rev 4.2):
//! wake it from sleep on the gyro X PLL clock, sample at 100 Hz behind the 42 Hz digital
//! low-pass filter, ±250 °/s and ±2 g full scale: the chip `sim-harness` simulates and the
//! genomes were evolved with (its imu.rs: DLPF_CFG 3, 100 Hz; the controller's `Sensors`
//! takes LSB at ±250 °/s and ±2 g). A sample is one 14-byte burst read from ACCEL_XOUT_H
//! (0x3B): accelerometer, temperature, gyro, each a big-endian i16.

use embedded_hal::i2c::I2c;
use embedded_io::{Read, ReadReady, Write};
use servo_bus::startup::Profile;
use servo_bus::{Bus, Clock};
use supervisor::{ImuError, ImuSample, ImuSource, SensorFault};

/// The chip's I2C address with AD0 low (0x69 with AD0 high).
pub const ADDRESS_AD0_LOW: u8 = 0x68;
/// The chip's I2C address with AD0 high.
pub const ADDRESS_AD0_HIGH: u8 = 0x69;

/// SMPLRT_DIV: sample rate = gyro output rate / (1 + SMPLRT_DIV).
pub const SMPLRT_DIV: u8 = 0x19;
/// CONFIG: DLPF_CFG in bits 2:0.
pub const CONFIG: u8 = 0x1A;
/// GYRO_CONFIG: FS_SEL in bits 4:3.
pub const GYRO_CONFIG: u8 = 0x1B;
/// ACCEL_CONFIG: AFS_SEL in bits 4:3.
pub const ACCEL_CONFIG: u8 = 0x1C;
/// ACCEL_XOUT_H: the first of the 14 data bytes (0x3B–0x48).
pub const ACCEL_XOUT_H: u8 = 0x3B;
/// PWR_MGMT_1: resets to 0x40 (SLEEP).
pub const PWR_MGMT_1: u8 = 0x6B;
/// WHO_AM_I: the upper six bits of the address, 0x68, whatever AD0 is.
pub const WHO_AM_I: u8 = 0x75;
/// What WHO_AM_I reads.
pub const WHO_AM_I_VALUE: u8 = 0x68;

/// PWR_MGMT_1 = 0x01: SLEEP cleared, CLKSEL 1 (the gyro X PLL, which the register map
/// recommends over the internal 8 MHz oscillator).
pub const WAKE_ON_GYRO_X_PLL: u8 = 0x01;
/// DLPF_CFG 3: 44 Hz accelerometer / 42 Hz gyro bandwidth, 4.9 / 4.8 ms delay.
pub const DLPF_CFG_42_HZ: u8 = 3;
/// SMPLRT_DIV 9: with the DLPF on the gyro outputs at 1 kHz, so 1 kHz / 10 = 100 Hz.
pub const DIV_100_HZ: u8 = 9;
/// FS_SEL 0 (±250 °/s, 131 LSB per °/s) in bits 4:3.
pub const FS_SEL_250_DPS: u8 = 0 << 3;
/// AFS_SEL 0 (±2 g, 16384 LSB per g) in bits 4:3.
pub const AFS_SEL_2_G: u8 = 0 << 3;

/// The register writes of [`Mpu6050::start`], in order: wake first (a sleeping chip
/// ignores nothing, but samples nothing either), then rate, filter and ranges.
pub const INIT: [(u8, u8); 5] = [
    (PWR_MGMT_1, WAKE_ON_GYRO_X_PLL),
    (SMPLRT_DIV, DIV_100_HZ),
    (CONFIG, DLPF_CFG_42_HZ),
    (GYRO_CONFIG, FS_SEL_250_DPS),
    (ACCEL_CONFIG, AFS_SEL_2_G),
];

/// Bytes of one sample: ACCEL_XOUT_H (0x3B) to GYRO_ZOUT_L (0x48).
pub const DATA_LEN: usize = 14;

/// A sample from the 14 data bytes: big-endian words, accelerometer X, Y, Z, temperature
/// (skipped), gyro X, Y, Z. The chip has no sample counter.
pub fn parse(data: &[u8; DATA_LEN]) -> ImuSample {
    let word = |k: usize| i16::from_be_bytes([data[2 * k], data[2 * k + 1]]);
    ImuSample {
        accel_raw: [word(0), word(1), word(2)],
        gyro_raw: [word(4), word(5), word(6)],
        sample_count: None,
    }
}

/// An MPU-6050 at `address` on `i2c`.
#[derive(Debug)]
pub struct Mpu6050<I> {
    i2c: I,
    address: u8,
}

impl<I: I2c> Mpu6050<I> {
    /// The chip at `address` ([`ADDRESS_AD0_LOW`] or [`ADDRESS_AD0_HIGH`]); nothing is
    /// sent until [`ImuSource::start`].
    pub fn new(i2c: I, address: u8) -> Mpu6050<I> {
        Mpu6050 { i2c, address }
    }

    /// Gives the I2C bus back.
    pub fn release(self) -> I {
        self.i2c
    }
}

impl<I: I2c> ImuSource for Mpu6050<I> {
    /// WHO_AM_I must read 0x68 (no answer: [`SensorFault::ImuSilent`]; another value:
    /// [`SensorFault::NotAnImu`]), then the [`INIT`] writes. The servo bus is not used.
    fn start<T, C>(
        &mut self,
        _bus: &mut Bus<T, C>,
        _profile: &Profile,
    ) -> Result<(), ImuError<T::Error>>
    where
        T: Read + Write + ReadReady,
        C: Clock,
    {
        let silent = |_| ImuError::Fault(SensorFault::ImuSilent);
        let mut who = [0u8; 1];
        self.i2c
            .write_read(self.address, &[WHO_AM_I], &mut who)
            .map_err(silent)?;
        if who[0] != WHO_AM_I_VALUE {
            return Err(ImuError::Fault(SensorFault::NotAnImu {
                model: u16::from(who[0]),
            }));
        }
        for (register, value) in INIT {
            self.i2c
                .write(self.address, &[register, value])
                .map_err(silent)?;
        }
        Ok(())
    }

    /// One burst read of the 14 data bytes. Any I2C error (a NACK, a bus error, lost
    /// arbitration, an overrun) is a miss: the sequence reuses the last sample once and
    /// stops on a second miss in a row.
    fn read<T, C>(&mut self, _bus: &mut Bus<T, C>) -> Result<ImuSample, ImuError<T::Error>>
    where
        T: Read + Write + ReadReady,
        C: Clock,
    {
        let mut data = [0u8; DATA_LEN];
        self.i2c
            .write_read(self.address, &[ACCEL_XOUT_H], &mut data)
            .map_err(|_| ImuError::Missed)?;
        Ok(parse(&data))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::time::Duration;
    use embedded_hal::i2c::{ErrorKind, ErrorType, NoAcknowledgeSource, Operation};
    use servo_bus::virtual_bus::{LinearPlant, VirtualBus};
    use servo_bus::{Config, StepClock};

    /// A chip's register file behind a fake I2C bus: a write sets the register pointer
    /// (and, with a second byte, writes it), a read continues from the pointer. Records
    /// every write; can NACK everything.
    struct FakeI2c {
        address: u8,
        registers: [u8; 128],
        pointer: usize,
        writes: std::vec::Vec<(u8, u8)>,
        nack: bool,
    }

    #[derive(Debug)]
    struct Nack;

    impl embedded_hal::i2c::Error for Nack {
        fn kind(&self) -> ErrorKind {
            ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address)
        }
    }

    impl ErrorType for FakeI2c {
        type Error = Nack;
    }

    impl I2c for FakeI2c {
        fn transaction(
            &mut self,
            address: u8,
            operations: &mut [Operation<'_>],
        ) -> Result<(), Nack> {
            if self.nack || address != self.address {
                return Err(Nack);
            }
            for op in operations {
                match op {
                    Operation::Write(bytes) => {
                        if let Some((&first, rest)) = bytes.split_first() {
                            self.pointer = usize::from(first);
                            for &b in rest {
                                self.writes.push((self.pointer as u8, b));
                                self.registers[self.pointer] = b;
                                self.pointer += 1;
                            }
                        }
                    }
                    Operation::Read(buf) => {
                        for b in buf.iter_mut() {
                            *b = self.registers[self.pointer];
                            self.pointer += 1;
                        }
                    }
                }
            }
            Ok(())
        }
    }

    fn chip() -> FakeI2c {
        let mut registers = [0u8; 128];
        registers[usize::from(PWR_MGMT_1)] = 0x40;
        registers[usize::from(WHO_AM_I)] = WHO_AM_I_VALUE;
        FakeI2c {
            address: ADDRESS_AD0_LOW,
            registers,
            pointer: 0,
            writes: std::vec::Vec::new(),
            nack: false,
        }
    }

    type NoServos = VirtualBus<LinearPlant<1>, 1>;

    fn servo_bus() -> Bus<NoServos, StepClock> {
        let vb = NoServos::with_linear_plant(&[]).unwrap();
        Bus::new(
            vb,
            StepClock::new(Duration::from_micros(10)),
            Config::default(),
        )
    }

    #[test]
    fn start_checks_who_am_i_then_wakes_and_configures_as_simulated() {
        let mut imu = Mpu6050::new(chip(), ADDRESS_AD0_LOW);
        let mut bus = servo_bus();
        imu.start(&mut bus, &Profile::default()).unwrap();
        let chip = imu.release();
        assert_eq!(
            chip.writes,
            [(0x6B, 0x01), (0x19, 9), (0x1A, 3), (0x1B, 0), (0x1C, 0)]
        );
        // The servo bus was not touched.
        assert_eq!(bus.transport().requests(), 0);
    }

    #[test]
    fn a_missing_chip_or_another_one_is_a_typed_fault() {
        let mut bus = servo_bus();
        let mut absent = Mpu6050::new(chip(), ADDRESS_AD0_HIGH);
        assert_eq!(
            absent.start(&mut bus, &Profile::default()),
            Err(ImuError::Fault(SensorFault::ImuSilent))
        );
        let mut other = chip();
        // An MPU-9250 answers 0x71.
        other.registers[usize::from(WHO_AM_I)] = 0x71;
        let mut imu = Mpu6050::new(other, ADDRESS_AD0_LOW);
        assert_eq!(
            imu.start(&mut bus, &Profile::default()),
            Err(ImuError::Fault(SensorFault::NotAnImu { model: 0x71 }))
        );
        assert!(imu.release().writes.is_empty(), "wrote to a stranger");
    }

    #[test]
    fn a_sample_is_the_14_big_endian_bytes_from_0x3b() {
        let mut c = chip();
        // Datasheet layout: ACCEL X/Y/Z, TEMP, GYRO X/Y/Z, high byte first.
        let words: [i16; 7] = [-16384, 2, 16384, -521, 131, -1, i16::MIN];
        for (k, w) in words.iter().enumerate() {
            let at = usize::from(ACCEL_XOUT_H) + 2 * k;
            c.registers[at..at + 2].copy_from_slice(&w.to_be_bytes());
        }
        let mut imu = Mpu6050::new(c, ADDRESS_AD0_LOW);
        let mut bus = servo_bus();
        let s = imu.read(&mut bus).unwrap();
        assert_eq!(s.accel_raw, [-16384, 2, 16384]);
        assert_eq!(s.gyro_raw, [131, -1, i16::MIN]);
        assert_eq!(s.sample_count, None);
        assert!(!s.is_stuck());
    }

    #[test]
    fn an_i2c_error_on_a_read_is_a_miss() {
        let mut c = chip();
        c.nack = true;
        let mut imu = Mpu6050::new(c, ADDRESS_AD0_LOW);
        let mut bus = servo_bus();
        assert_eq!(imu.read(&mut bus), Err(ImuError::Missed));
    }
}
