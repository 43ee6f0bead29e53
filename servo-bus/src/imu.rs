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
//! its present values, in one 14-byte block that one READ fetches:
//!
//! | Address | Size | Name | Access | Value |
//! |---|---|---|---|---|
//! | 0 | 2 | model_number | R | [`MODEL_NUMBER`] = 0x6050 |
//! | 2 | 1 | firmware_version | R | 1 |
//! | 3 | 1 | id | RW | 100 (0–253) |
//! | 4 | 1 | baud_rate | RW | 1 (1 Mbps), as the AX-12A |
//! | 5 | 1 | return_delay_time | RW | 250 (500 µs), as the AX-12A |
//! | 16 | 1 | status_return_level | RW | 2, as the AX-12A |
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
pub const FIRMWARE_VERSION: Register = reg("firmware_version", 2, 1, R, Some(1), 0, 255);
/// ID (3), as the AX-12A's.
pub const ID: Register = reg("id", 3, 1, RW, Some(DEFAULT_ID as u16), 0, 253);
/// Baud Rate (4), as the AX-12A's.
pub const BAUD_RATE: Register = reg("baud_rate", 4, 1, RW, Some(1), 0, 254);
/// Return Delay Time (5), 2 µs units, as the AX-12A's.
pub const RETURN_DELAY_TIME: Register = reg("return_delay_time", 5, 1, RW, Some(250), 0, 254);
/// Status Return Level (16), as the AX-12A's.
pub const STATUS_RETURN_LEVEL: Register = reg("status_return_level", 16, 1, RW, Some(2), 0, 2);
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
pub const TABLE: [Register; 13] = [
    MODEL_NUMBER,
    FIRMWARE_VERSION,
    ID,
    BAUD_RATE,
    RETURN_DELAY_TIME,
    STATUS_RETURN_LEVEL,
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
/// the sample count, the gyro and the accelerometer.
pub const DATA_ADDRESS: u8 = 36;
/// Bytes in the data block.
pub const DATA_LEN: u8 = 14;

/// One reading of the IMU's data block.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct ImuReading {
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
        Some(ImuReading {
            sample_count: word(0),
            gyro_raw: [1, 2, 3].map(|k| word(k) as i16),
            accel_raw: [4, 5, 6].map(|k| word(k) as i16),
        })
    }

    /// The data block's bytes.
    pub fn emit(&self) -> [u8; DATA_LEN as usize] {
        let mut b = [0u8; DATA_LEN as usize];
        let words = [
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
            sample_count: 65535,
            gyro_raw: [-1, i16::MIN, 131],
            accel_raw: [i16::MAX, -16384, 16384],
        };
        assert_eq!(ImuReading::parse(&r.emit()), Some(r));
        assert_eq!(&r.emit()[2..4], &[0xFF, 0xFF], "little-endian -1");
        assert_eq!(ImuReading::parse(&[0; 13]), None);
    }
}
