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
//!
//! **The attitude's samples.** The chip's FIFO keeps every gyro sample (FIFO_EN = XG, YG,
//! ZG: 6 bytes a sample at the 100 Hz sample rate; 1024 bytes hold 1.7 s). Each read
//! drains it and adds the samples to running sums and a count, which the reading carries
//! (`ImuSample::gyro_sum`, `sample_count`): the controller then carries the torso's
//! attitude, and the heading with it, on all of them, as the simulation's bus IMU does,
//! not on one sample per net update. At 10 Hz a drain is about 10 samples, 60 bytes:
//! 1.6 ms of I2C at 400 kHz. An overflowed FIFO (INT_STATUS FIFO_OFLOW, or 1024 bytes)
//! has lost samples, and a drain cut short by an I2C error leaves it out of step with
//! the 6-byte samples: either way it is reset and the read is a miss.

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
/// FIFO_EN: which data the FIFO takes; bits 6, 5, 4: XG, YG, ZG_FIFO_EN.
pub const FIFO_EN: u8 = 0x23;
/// INT_STATUS: bit 4 FIFO_OFLOW_INT, cleared by the read.
pub const INT_STATUS: u8 = 0x3A;
/// USER_CTRL: bit 6 FIFO_EN (the FIFO on), bit 2 FIFO_RESET (while the FIFO is off).
pub const USER_CTRL: u8 = 0x6A;
/// FIFO_COUNTH: bytes in the FIFO, big-endian with FIFO_COUNTL (0x73).
pub const FIFO_COUNT_H: u8 = 0x72;
/// FIFO_R_W: a burst read from here drains the FIFO.
pub const FIFO_R_W: u8 = 0x74;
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
/// FIFO_EN = XG | YG | ZG_FIFO_EN: the gyro's three axes, 6 bytes a sample (X, Y, Z,
/// each big-endian, in register order).
pub const FIFO_GYRO_XYZ: u8 = 0b0111_0000;
/// Bytes of one FIFO sample.
pub const FIFO_SAMPLE_BYTES: usize = 6;
/// USER_CTRL = FIFO_RESET, the FIFO off.
pub const USER_FIFO_RESET: u8 = 1 << 2;
/// USER_CTRL = FIFO_EN.
pub const USER_FIFO_ON: u8 = 1 << 6;
/// INT_STATUS's FIFO_OFLOW_INT.
pub const FIFO_OVERFLOW: u8 = 1 << 4;
/// The FIFO's size, bytes.
pub const FIFO_BYTES: u16 = 1024;
/// The writes that empty the FIFO and start it again (FIFO_RESET works with the FIFO off).
pub const FIFO_RESTART: [(u8, u8); 2] = [(USER_CTRL, USER_FIFO_RESET), (USER_CTRL, USER_FIFO_ON)];

/// The register writes of [`Mpu6050::start`], in order: wake first (a sleeping chip
/// ignores nothing, but samples nothing either), then rate, filter and ranges, then the
/// FIFO: the gyro's axes, emptied, on.
pub const INIT: [(u8, u8); 8] = [
    (PWR_MGMT_1, WAKE_ON_GYRO_X_PLL),
    (SMPLRT_DIV, DIV_100_HZ),
    (CONFIG, DLPF_CFG_42_HZ),
    (GYRO_CONFIG, FS_SEL_250_DPS),
    (ACCEL_CONFIG, AFS_SEL_2_G),
    (FIFO_EN, FIFO_GYRO_XYZ),
    FIFO_RESTART[0],
    FIFO_RESTART[1],
];

/// Bytes of one sample: ACCEL_XOUT_H (0x3B) to GYRO_ZOUT_L (0x48).
pub const DATA_LEN: usize = 14;

/// A sample from the 14 data bytes: big-endian words, accelerometer X, Y, Z, temperature
/// (skipped), gyro X, Y, Z. The data registers have no sample counter or sum: [`Mpu6050`]
/// adds its FIFO's.
pub fn parse(data: &[u8; DATA_LEN]) -> ImuSample {
    let word = |k: usize| i16::from_be_bytes([data[2 * k], data[2 * k + 1]]);
    ImuSample {
        accel_raw: [word(0), word(1), word(2)],
        gyro_raw: [word(4), word(5), word(6)],
        sample_count: None,
        gyro_sum: None,
    }
}

/// FIFO bytes drained per I2C read: 8 samples.
const DRAIN_CHUNK: usize = 8 * FIFO_SAMPLE_BYTES;

/// An MPU-6050 at `address` on `i2c`.
#[derive(Debug)]
pub struct Mpu6050<I> {
    i2c: I,
    address: u8,
    /// Gyro samples drained from the FIFO since start, wrapping.
    count: u16,
    /// Their sums, X, Y, Z, wrapping.
    sum: [i32; 3],
}

impl<I: I2c> Mpu6050<I> {
    /// The chip at `address` ([`ADDRESS_AD0_LOW`] or [`ADDRESS_AD0_HIGH`]); nothing is
    /// sent until [`ImuSource::start`].
    pub fn new(i2c: I, address: u8) -> Mpu6050<I> {
        Mpu6050 {
            i2c,
            address,
            count: 0,
            sum: [0; 3],
        }
    }

    /// Drains the FIFO into the running sums and count. `Err(())` on an I2C error or an
    /// overflow; the FIFO is then reset (its samples are lost either way, and a drain cut
    /// short would leave it out of step with the samples).
    fn drain(&mut self) -> Result<(), ()> {
        let drained = self.drain_whole_samples();
        if drained.is_err() {
            for (register, value) in FIFO_RESTART {
                // Best effort: a chip that does not answer is a miss already.
                let _ = self.i2c.write(self.address, &[register, value]);
            }
        }
        drained
    }

    fn drain_whole_samples(&mut self) -> Result<(), ()> {
        let mut status = [0u8; 1];
        self.i2c
            .write_read(self.address, &[INT_STATUS], &mut status)
            .map_err(|_| ())?;
        let mut n = [0u8; 2];
        self.i2c
            .write_read(self.address, &[FIFO_COUNT_H], &mut n)
            .map_err(|_| ())?;
        let bytes = u16::from_be_bytes(n);
        if status[0] & FIFO_OVERFLOW != 0 || bytes >= FIFO_BYTES {
            return Err(());
        }
        // Whole samples only; the bytes of a sample being written wait for the next drain.
        let bytes = usize::from(bytes);
        let mut left = bytes - bytes % FIFO_SAMPLE_BYTES;
        let mut chunk = [0u8; DRAIN_CHUNK];
        while left > 0 {
            let take = left.min(DRAIN_CHUNK);
            let buf = &mut chunk[..take];
            self.i2c
                .write_read(self.address, &[FIFO_R_W], buf)
                .map_err(|_| ())?;
            for sample in buf.chunks_exact(FIFO_SAMPLE_BYTES) {
                for (k, sum) in self.sum.iter_mut().enumerate() {
                    let g = i16::from_be_bytes([sample[2 * k], sample[2 * k + 1]]);
                    *sum = sum.wrapping_add(i32::from(g));
                }
                self.count = self.count.wrapping_add(1);
            }
            left -= take;
        }
        Ok(())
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

    /// One burst read of the 14 data bytes, then the FIFO drained into the running gyro
    /// sums and count the sample carries. Any I2C error (a NACK, a bus error, lost
    /// arbitration, an overrun) or an overflowed FIFO is a miss: the sequence reuses the
    /// last sample once and stops on a second miss in a row. A drain that finds no new
    /// sample leaves the count where it was, which the sequence takes as a stale
    /// reading.
    fn read<T, C>(&mut self, _bus: &mut Bus<T, C>) -> Result<ImuSample, ImuError<T::Error>>
    where
        T: Read + Write + ReadReady,
        C: Clock,
    {
        let mut data = [0u8; DATA_LEN];
        self.i2c
            .write_read(self.address, &[ACCEL_XOUT_H], &mut data)
            .map_err(|_| ImuError::Missed)?;
        self.drain().map_err(|()| ImuError::Missed)?;
        Ok(ImuSample {
            sample_count: Some(self.count),
            gyro_sum: Some(self.sum),
            ..parse(&data)
        })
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
    /// (and, with a second byte, writes it), a read continues from the pointer, except
    /// that reads of FIFO_R_W drain the FIFO and FIFO_COUNT and INT_STATUS say what it
    /// holds. Records every write; can NACK everything.
    struct FakeI2c {
        address: u8,
        registers: [u8; 128],
        pointer: usize,
        writes: std::vec::Vec<(u8, u8)>,
        nack: bool,
        fifo: std::collections::VecDeque<u8>,
        overflowed: bool,
    }

    impl FakeI2c {
        /// Gyro samples into the FIFO, as the chip puts them: X, Y, Z, big-endian.
        fn push(&mut self, samples: &[[i16; 3]]) {
            for g in samples {
                for axis in g {
                    self.fifo.extend(axis.to_be_bytes());
                }
            }
            while self.fifo.len() > usize::from(FIFO_BYTES) {
                self.fifo.pop_front();
                self.overflowed = true;
            }
        }

        fn read_byte(&mut self) -> u8 {
            let at = self.pointer;
            let n = self.fifo.len() as u16;
            let b = match at as u8 {
                FIFO_R_W => return self.fifo.pop_front().unwrap_or(0),
                FIFO_COUNT_H => (n >> 8) as u8,
                0x73 => n as u8,
                INT_STATUS => {
                    let b = if self.overflowed { FIFO_OVERFLOW } else { 0 };
                    self.overflowed = false;
                    b
                }
                _ => self.registers[at],
            };
            self.pointer += 1;
            b
        }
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
                                if self.pointer == usize::from(USER_CTRL)
                                    && b & USER_FIFO_RESET != 0
                                {
                                    self.fifo.clear();
                                }
                                self.pointer += 1;
                            }
                        }
                    }
                    Operation::Read(buf) => {
                        for b in buf.iter_mut() {
                            *b = self.read_byte();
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
            fifo: std::collections::VecDeque::new(),
            overflowed: false,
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
            [
                (0x6B, 0x01),
                (0x19, 9),
                (0x1A, 3),
                (0x1B, 0),
                (0x1C, 0),
                (0x23, 0x70),
                (0x6A, 0x04),
                (0x6A, 0x40)
            ]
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
        assert_eq!(s.sample_count, Some(0), "an empty FIFO");
        assert_eq!(s.gyro_sum, Some([0; 3]));
        assert!(!s.is_stuck());
    }

    #[test]
    fn every_gyro_sample_of_the_fifo_joins_the_running_sums() {
        let mut c = chip();
        c.registers[usize::from(ACCEL_XOUT_H) + 4] = 0x40; // accel z 1 g: not stuck
        // 25 samples, more than one drain chunk, and the first 4 bytes of a 26th.
        let first: std::vec::Vec<[i16; 3]> = (0..25).map(|k| [k * 300 - 3000, -k, 7 * k]).collect();
        c.push(&first);
        c.fifo.extend([0x7F, 0x00, 0x00, 0x01]);
        let mut imu = Mpu6050::new(c, ADDRESS_AD0_LOW);
        let mut bus = servo_bus();
        let s = imu.read(&mut bus).unwrap();
        assert_eq!(s.sample_count, Some(25));
        let sum = |axis: usize| first.iter().map(|g| i32::from(g[axis])).sum::<i32>();
        assert_eq!(s.gyro_sum, Some([sum(0), sum(1), sum(2)]));
        // The partial sample waited: with its last 2 bytes it is (0x7F00, 1, -5).
        let mut c = imu.release();
        c.fifo.extend((-5i16).to_be_bytes());
        c.push(&[[i16::MIN, 2, 3], [-5, -6, -7]]);
        let mut imu = Mpu6050::new(c, ADDRESS_AD0_LOW);
        imu.count = 25;
        imu.sum = s.gyro_sum.unwrap();
        let t = imu.read(&mut bus).unwrap();
        let between = supervisor::sensing::gyro_sum_between(&t, &s);
        assert_eq!(
            between,
            supervisor::GyroSum {
                sum_raw: [0x7F00 + i32::from(i16::MIN) - 5, 1 + 2 - 6, -5 + 3 - 7],
                samples: 3
            }
        );
        // A drain that finds nothing moves no count: the sequence sees a stale reading.
        assert_eq!(imu.read(&mut bus).unwrap().sample_count, Some(28));
    }

    #[test]
    fn an_overflowed_fifo_is_reset_and_the_read_is_a_miss() {
        let mut c = chip();
        c.push(&[[1, 2, 3]; 200]);
        assert!(c.overflowed);
        let mut imu = Mpu6050::new(c, ADDRESS_AD0_LOW);
        let mut bus = servo_bus();
        assert_eq!(imu.read(&mut bus), Err(ImuError::Missed));
        let mut c = imu.release();
        assert!(c.fifo.is_empty(), "reset");
        assert_eq!(
            &c.writes[c.writes.len() - 2..],
            &[(0x6A, 0x04), (0x6A, 0x40)]
        );
        // Afterwards it counts from the reset on.
        c.push(&[[7, 8, 9], [1, 1, 1]]);
        let mut imu = Mpu6050::new(c, ADDRESS_AD0_LOW);
        let s = imu.read(&mut bus).unwrap();
        assert_eq!((s.sample_count, s.gyro_sum), (Some(2), Some([8, 9, 10])));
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
