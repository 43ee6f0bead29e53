//! A torso IMU as a device on the Dynamixel bus: its control table, as data.
//!
//! ROBOTIS has sold sensor modules (the AX-S1) that sit on the Dynamixel bus with their
//! own ID and control table; an IMU on the bus follows that pattern, so any Protocol 1.0
//! client reads it with a plain READ and no new instruction. The virtual robot
//! (`sim-harness serve`) puts its simulated MPU-6050 there, at [`DEFAULT_ID`] = 100.
//!
//! The table keeps the AX-12A's addresses for what every Dynamixel device has (model
//! number, firmware version, ID, baud rate, return delay time, status return level), so
//! scanning and configuring work unchanged, and puts the sensor data where an AX-12A has
//! its present values, in one 26-byte block that one READ fetches:
//!
//! | Address | Size | Name | Access | Value |
//! |---|---|---|---|---|
//! | 0 | 2 | model_number | R | [`MODEL_NUMBER`] = 0x6050 |
//! | 2 | 1 | firmware_version | R | 2 (the table's version) |
//! | 3 | 1 | id | RW | 100 (0–253) |
//! | 4 | 1 | baud_rate | RW | 1 (1 Mbps), as the AX-12A |
//! | 5 | 1 | return_delay_time | RW | 250 (500 µs), as the AX-12A |
//! | 16 | 1 | status_return_level | RW | 2, as the AX-12A |
//! | 24 | 4 | gyro_x_sum | R | Σ gyro_x over every sample since power-on, i32 wrapping (two 16-bit registers, low word first) |
//! | 28 | 4 | gyro_y_sum | R | Σ gyro_y, likewise |
//! | 32 | 4 | gyro_z_sum | R | Σ gyro_z, likewise |
//! | 36 | 2 | sample_count | R | samples since power-on, wrapping |
//! | 38 | 2 | gyro_x | R | i16 (two's complement), LSB at ±250 °/s (131 per °/s) |
//! | 40 | 2 | gyro_y | R | i16 |
//! | 42 | 2 | gyro_z | R | i16 |
//! | 44 | 2 | accel_x | R | i16, LSB at ±2 g (16384 per g) |
//! | 46 | 2 | accel_y | R | i16 |
//! | 48 | 2 | accel_z | R | i16 |
//!
//! Multi-byte values are little-endian, as every Dynamixel register (the MPU-6050's own
//! registers are big-endian; the device swaps them). Axes and units are the MPU-6050's
//! raw ones, which is what the `controller` crate's `Sensors` takes.
//!
//! **The running sums** (24–35) are what a reader at a net update's 10 Hz cannot get from
//! the data registers: the integral of each rate between two of its reads. The difference
//! of two readings of the sums and of the sample count is the sum of the samples taken in
//! between and their number (`controller::GyroSum::between`), whatever the reads' timing.
//! A sample read at 10 Hz misses the rates' impacts; the sums miss none. A bus IMU module
//! keeps them in its own microcontroller, as the firmware's MPU-6050 source keeps them
//! from the chip's FIFO. Version 1 of this table (firmware version 1) had no sums and its
//! block was the 14 bytes from 36, which are unchanged; only `sim-harness serve` ever had
//! it, and it ships with its readers.

use crate::registers::{Access, Register, reg};

/// The bus ID the virtual robot's IMU answers at.
pub const DEFAULT_ID: u8 = 100;

/// The model number the IMU reports (0x6050, after the MPU-6050; the AX-12A is 12).
pub const MODEL_NUMBER_VALUE: u16 = 0x6050;

use Access::{Read as R, ReadWrite as RW};

/// Model Number (0).
pub const MODEL_NUMBER: Register =
    reg("model_number", 0, 2, R, Some(MODEL_NUMBER_VALUE), 0, 0xFFFF);
/// Firmware Version (2).
pub const FIRMWARE_VERSION: Register = reg("firmware_version", 2, 1, R, Some(2), 0, 255);
/// ID (3), as the AX-12A's.
pub const ID: Register = reg("id", 3, 1, RW, Some(DEFAULT_ID as u16), 0, 253);
/// Baud Rate (4), as the AX-12A's.
pub const BAUD_RATE: Register = reg("baud_rate", 4, 1, RW, Some(1), 0, 254);
/// Return Delay Time (5), 2 µs units, as the AX-12A's.
pub const RETURN_DELAY_TIME: Register = reg("return_delay_time", 5, 1, RW, Some(250), 0, 254);
/// Status Return Level (16), as the AX-12A's.
pub const STATUS_RETURN_LEVEL: Register = reg("status_return_level", 16, 1, RW, Some(2), 0, 2);
/// Gyro X Sum, low word (24): bits 0–15 of Σ gyro_x since power-on (i32, wrapping).
pub const GYRO_X_SUM_LOW: Register = reg("gyro_x_sum_low", 24, 2, R, Some(0), 0, 0xFFFF);
/// Gyro X Sum, high word (26): bits 16–31.
pub const GYRO_X_SUM_HIGH: Register = reg("gyro_x_sum_high", 26, 2, R, Some(0), 0, 0xFFFF);
/// Gyro Y Sum, low word (28).
pub const GYRO_Y_SUM_LOW: Register = reg("gyro_y_sum_low", 28, 2, R, Some(0), 0, 0xFFFF);
/// Gyro Y Sum, high word (30).
pub const GYRO_Y_SUM_HIGH: Register = reg("gyro_y_sum_high", 30, 2, R, Some(0), 0, 0xFFFF);
/// Gyro Z Sum, low word (32).
pub const GYRO_Z_SUM_LOW: Register = reg("gyro_z_sum_low", 32, 2, R, Some(0), 0, 0xFFFF);
/// Gyro Z Sum, high word (34).
pub const GYRO_Z_SUM_HIGH: Register = reg("gyro_z_sum_high", 34, 2, R, Some(0), 0, 0xFFFF);
/// Sample Count (36): samples since power-on, wrapping at 65536.
pub const SAMPLE_COUNT: Register = reg("sample_count", 36, 2, R, Some(0), 0, 0xFFFF);
/// Gyro X (38): roll rate, i16.
pub const GYRO_X: Register = reg("gyro_x", 38, 2, R, Some(0), 0, 0xFFFF);
/// Gyro Y (40): pitch rate, i16.
pub const GYRO_Y: Register = reg("gyro_y", 40, 2, R, Some(0), 0, 0xFFFF);
/// Gyro Z (42): yaw rate, i16.
pub const GYRO_Z: Register = reg("gyro_z", 42, 2, R, Some(0), 0, 0xFFFF);
/// Accel X (44), i16.
pub const ACCEL_X: Register = reg("accel_x", 44, 2, R, Some(0), 0, 0xFFFF);
/// Accel Y (46), i16.
pub const ACCEL_Y: Register = reg("accel_y", 46, 2, R, Some(0), 0, 0xFFFF);
/// Accel Z (48), i16; 16384 (1 g) at power-on, as a level chip reads.
pub const ACCEL_Z: Register = reg("accel_z", 48, 2, R, Some(16384), 0, 0xFFFF);

/// Every register of the IMU's table, by address.
pub const TABLE: [Register; 19] = [
    MODEL_NUMBER,
    FIRMWARE_VERSION,
    ID,
    BAUD_RATE,
    RETURN_DELAY_TIME,
    STATUS_RETURN_LEVEL,
    GYRO_X_SUM_LOW,
    GYRO_X_SUM_HIGH,
    GYRO_Y_SUM_LOW,
    GYRO_Y_SUM_HIGH,
    GYRO_Z_SUM_LOW,
    GYRO_Z_SUM_HIGH,
    SAMPLE_COUNT,
    GYRO_X,
    GYRO_Y,
    GYRO_Z,
    ACCEL_X,
    ACCEL_Y,
    ACCEL_Z,
];

/// The register that holds `address`, if any.
pub fn containing(address: u8) -> Option<&'static Register> {
    TABLE
        .iter()
        .find(|r| address >= r.address && address < r.address + r.size)
}

/// The first address of the data block: one READ of [`DATA_LEN`] bytes from here gets
/// the running gyro sums, the sample count, the gyro and the accelerometer.
pub const DATA_ADDRESS: u8 = 24;
/// Bytes in the data block.
pub const DATA_LEN: u8 = 26;

/// One reading of the IMU's data block.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct ImuReading {
    /// Σ gyro X, Y, Z over every sample since power-on, wrapping.
    pub gyro_sum: [i32; 3],
    /// Samples since power-on, wrapping.
    pub sample_count: u16,
    /// Gyro X, Y, Z, raw.
    pub gyro_raw: [i16; 3],
    /// Accelerometer X, Y, Z, raw.
    pub accel_raw: [i16; 3],
}

impl ImuReading {
    /// Parses the data block (the [`DATA_LEN`] bytes read at [`DATA_ADDRESS`]); `None`
    /// for any other length.
    pub fn parse(bytes: &[u8]) -> Option<ImuReading> {
        if bytes.len() != usize::from(DATA_LEN) {
            return None;
        }
        let word = |k: usize| u16::from_le_bytes([bytes[2 * k], bytes[2 * k + 1]]);
        let long = |k: usize| (u32::from(word(k)) | u32::from(word(k + 1)) << 16) as i32;
        Some(ImuReading {
            gyro_sum: [long(0), long(2), long(4)],
            sample_count: word(6),
            gyro_raw: [7, 8, 9].map(|k| word(k) as i16),
            accel_raw: [10, 11, 12].map(|k| word(k) as i16),
        })
    }

    /// The data block's bytes.
    pub fn emit(&self) -> [u8; DATA_LEN as usize] {
        let mut b = [0u8; DATA_LEN as usize];
        let [x, y, z] = self.gyro_sum.map(|s| s as u32);
        let words = [
            x as u16,
            (x >> 16) as u16,
            y as u16,
            (y >> 16) as u16,
            z as u16,
            (z >> 16) as u16,
            self.sample_count,
            self.gyro_raw[0] as u16,
            self.gyro_raw[1] as u16,
            self.gyro_raw[2] as u16,
            self.accel_raw[0] as u16,
            self.accel_raw[1] as u16,
            self.accel_raw[2] as u16,
        ];
        for (k, w) in words.iter().enumerate() {
            b[2 * k..2 * k + 2].copy_from_slice(&w.to_le_bytes());
        }
        b
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_fits_the_dynamixel_table_and_shares_the_common_addresses() {
        for r in TABLE {
            assert!(usize::from(r.address) + usize::from(r.size) <= crate::registers::TABLE_LEN);
        }
        for (ours, ax) in [
            (ID, crate::registers::ID),
            (BAUD_RATE, crate::registers::BAUD_RATE),
            (RETURN_DELAY_TIME, crate::registers::RETURN_DELAY_TIME),
            (STATUS_RETURN_LEVEL, crate::registers::STATUS_RETURN_LEVEL),
        ] {
            assert_eq!(
                (ours.address, ours.size),
                (ax.address, ax.size),
                "{}",
                ours.name
            );
        }
        assert_eq!(
            usize::from(DATA_ADDRESS) + usize::from(DATA_LEN),
            crate::registers::TABLE_LEN
        );
        // No two registers overlap.
        for a in 0..50u8 {
            assert!(
                TABLE
                    .iter()
                    .filter(|r| a >= r.address && a < r.address + r.size)
                    .count()
                    <= 1
            );
        }
    }

    #[test]
    fn readings_round_trip_with_signs() {
        let r = ImuReading {
            gyro_sum: [-2, 70_000, i32::MAX],
            sample_count: 65535,
            gyro_raw: [-1, i16::MIN, 131],
            accel_raw: [i16::MAX, -16384, 16384],
        };
        assert_eq!(ImuReading::parse(&r.emit()), Some(r));
        assert_eq!(
            &r.emit()[0..4],
            &[0xFE, 0xFF, 0xFF, 0xFF],
            "little-endian -2"
        );
        assert_eq!(
            &r.emit()[4..8],
            &[0x70, 0x11, 0x01, 0x00],
            "70 000, low word first"
        );
        assert_eq!(&r.emit()[14..16], &[0xFF, 0xFF], "little-endian -1");
        let big = ImuReading {
            gyro_sum: [i32::MIN + 0x1234, -1, 0],
            ..r
        };
        assert_eq!(ImuReading::parse(&big.emit()), Some(big));
        assert_eq!(ImuReading::parse(&[0; 25]), None);
    }
}
