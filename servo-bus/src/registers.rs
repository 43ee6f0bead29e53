//! The AX-12A control table, as data, and the units of its values.
//!
//! Rows from the e-manual AX-12A page (reference §2). Ranges come from the
//! control-table includes; where the manual gives none, the full width of the
//! field is allowed.

use core::fmt;

/// Where a register lives: EEPROM keeps its value across power cycles and is
/// write-protected by Lock (47); RAM is reset at power-on.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Area {
    /// Addresses 0–23.
    Eeprom,
    /// Addresses 24–49.
    Ram,
}

/// Whether the host may write a register.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Access {
    /// Read only.
    Read,
    /// Read and write.
    ReadWrite,
}

/// One row of the control table.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub struct Register {
    /// The name used in the manual, in snake case (`goal_position`).
    pub name: &'static str,
    /// First address.
    pub address: u8,
    /// 1 or 2 bytes, little-endian.
    pub size: u8,
    /// Read only or read-write.
    pub access: Access,
    /// EEPROM or RAM.
    pub area: Area,
    /// The factory value, if the manual gives one.
    pub default: Option<u16>,
    /// Smallest valid value.
    pub min: u16,
    /// Largest valid value.
    pub max: u16,
}

/// A row: EEPROM below address 24, RAM from there, as on every Dynamixel device of this
/// protocol (the bus IMU's table in [`crate::imu`] uses it too).
pub(crate) const fn reg(
    name: &'static str,
    address: u8,
    size: u8,
    access: Access,
    default: Option<u16>,
    min: u16,
    max: u16,
) -> Register {
    let area = if address < 24 {
        Area::Eeprom
    } else {
        Area::Ram
    };
    Register {
        name,
        address,
        size,
        access,
        area,
        default,
        min,
        max,
    }
}

use Access::{Read as R, ReadWrite as RW};

/// Model Number (0), 12 for the AX-12A.
pub const MODEL_NUMBER: Register = reg("model_number", 0, 2, R, Some(12), 0, 0xFFFF);
/// Firmware Version (2).
pub const FIRMWARE_VERSION: Register = reg("firmware_version", 2, 1, R, None, 0, 0xFF);
/// ID (3), 0–253.
pub const ID: Register = reg("id", 3, 1, RW, Some(1), 0, 253);
/// Baud Rate (4): bps = 2 000 000 / (value + 1).
pub const BAUD_RATE: Register = reg("baud_rate", 4, 1, RW, Some(1), 0, 254);
/// Return Delay Time (5), in units of 2 µs.
pub const RETURN_DELAY_TIME: Register = reg("return_delay_time", 5, 1, RW, Some(250), 0, 254);
/// CW Angle Limit (6), position ticks.
pub const CW_ANGLE_LIMIT: Register = reg("cw_angle_limit", 6, 2, RW, Some(0), 0, 1023);
/// CCW Angle Limit (8), position ticks.
pub const CCW_ANGLE_LIMIT: Register = reg("ccw_angle_limit", 8, 2, RW, Some(1023), 0, 1023);
/// Temperature Limit (11), °C. The manual warns not to change it.
pub const TEMPERATURE_LIMIT: Register = reg("temperature_limit", 11, 1, RW, Some(70), 0, 150);
/// Min Voltage Limit (12), 0.1 V, "50 to 250".
pub const MIN_VOLTAGE_LIMIT: Register = reg("min_voltage_limit", 12, 1, RW, Some(60), 50, 250);
/// Max Voltage Limit (13), 0.1 V, "50 to 250".
pub const MAX_VOLTAGE_LIMIT: Register = reg("max_voltage_limit", 13, 1, RW, Some(140), 50, 250);
/// Max Torque (14), about 0.1 %; copied into Torque Limit at power-on.
pub const MAX_TORQUE: Register = reg("max_torque", 14, 2, RW, Some(1023), 0, 1023);
/// Status Return Level (16): 0 ping only, 1 ping and read, 2 all.
pub const STATUS_RETURN_LEVEL: Register = reg("status_return_level", 16, 1, RW, Some(2), 0, 2);
/// Alarm LED (17), error bitmask.
pub const ALARM_LED: Register = reg("alarm_led", 17, 1, RW, Some(0x24), 0, 0x7F);
/// Shutdown (18), error bitmask that sets Torque Limit to 0.
pub const SHUTDOWN: Register = reg("shutdown", 18, 1, RW, Some(0x24), 0, 0x7F);
/// Torque Enable (24).
pub const TORQUE_ENABLE: Register = reg("torque_enable", 24, 1, RW, Some(0), 0, 1);
/// LED (25).
pub const LED: Register = reg("led", 25, 1, RW, Some(0), 0, 1);
/// CW Compliance Margin (26), position ticks.
pub const CW_COMPLIANCE_MARGIN: Register = reg("cw_compliance_margin", 26, 1, RW, Some(1), 0, 255);
/// CCW Compliance Margin (27), position ticks.
pub const CCW_COMPLIANCE_MARGIN: Register =
    reg("ccw_compliance_margin", 27, 1, RW, Some(1), 0, 255);
/// CW Compliance Slope (28).
pub const CW_COMPLIANCE_SLOPE: Register = reg("cw_compliance_slope", 28, 1, RW, Some(32), 0, 255);
/// CCW Compliance Slope (29).
pub const CCW_COMPLIANCE_SLOPE: Register = reg("ccw_compliance_slope", 29, 1, RW, Some(32), 0, 255);
/// Goal Position (30), 0–1023 ticks over 300°.
pub const GOAL_POSITION: Register = reg("goal_position", 30, 2, RW, None, 0, 1023);
/// Moving Speed (32): joint mode 0–1023 at ≈0.111 rpm (0 = no speed control);
/// wheel mode 0–2047, bit 10 = CW.
pub const MOVING_SPEED: Register = reg("moving_speed", 32, 2, RW, None, 0, 2047);
/// Torque Limit (34), about 0.1 %.
pub const TORQUE_LIMIT: Register = reg("torque_limit", 34, 2, RW, None, 0, 1023);
/// Present Position (36), ticks.
pub const PRESENT_POSITION: Register = reg("present_position", 36, 2, R, None, 0, 1023);
/// Present Speed (38): 0–2047, bit 10 set = CW.
pub const PRESENT_SPEED: Register = reg("present_speed", 38, 2, R, None, 0, 2047);
/// Present Load (40): bits 0–9 ratio (0.1 %), bit 10 = CW load.
pub const PRESENT_LOAD: Register = reg("present_load", 40, 2, R, None, 0, 2047);
/// Present Voltage (42), 0.1 V.
pub const PRESENT_VOLTAGE: Register = reg("present_voltage", 42, 1, R, None, 0, 255);
/// Present Temperature (43), °C.
pub const PRESENT_TEMPERATURE: Register = reg("present_temperature", 43, 1, R, None, 0, 255);
/// Registered (44): 1 while a REG_WRITE waits for ACTION.
pub const REGISTERED: Register = reg("registered", 44, 1, R, Some(0), 0, 1);
/// Moving (46): 1 while moving.
pub const MOVING: Register = reg("moving", 46, 1, R, Some(0), 0, 1);
/// Lock (47): 1 locks the EEPROM until power-cycle.
pub const LOCK: Register = reg("lock", 47, 1, RW, Some(0), 0, 1);
/// Punch (48), 0x20–0x3FF.
pub const PUNCH: Register = reg("punch", 48, 2, RW, Some(32), 0x20, 0x3FF);

/// Every register, by address.
pub const TABLE: [Register; 32] = [
    MODEL_NUMBER,
    FIRMWARE_VERSION,
    ID,
    BAUD_RATE,
    RETURN_DELAY_TIME,
    CW_ANGLE_LIMIT,
    CCW_ANGLE_LIMIT,
    TEMPERATURE_LIMIT,
    MIN_VOLTAGE_LIMIT,
    MAX_VOLTAGE_LIMIT,
    MAX_TORQUE,
    STATUS_RETURN_LEVEL,
    ALARM_LED,
    SHUTDOWN,
    TORQUE_ENABLE,
    LED,
    CW_COMPLIANCE_MARGIN,
    CCW_COMPLIANCE_MARGIN,
    CW_COMPLIANCE_SLOPE,
    CCW_COMPLIANCE_SLOPE,
    GOAL_POSITION,
    MOVING_SPEED,
    TORQUE_LIMIT,
    PRESENT_POSITION,
    PRESENT_SPEED,
    PRESENT_LOAD,
    PRESENT_VOLTAGE,
    PRESENT_TEMPERATURE,
    REGISTERED,
    MOVING,
    LOCK,
    PUNCH,
];

/// Bytes in the control table: addresses 0–49.
pub const TABLE_LEN: usize = 50;

/// Every register, by address.
pub fn all() -> &'static [Register] {
    &TABLE
}

/// Finds a register by its manual name (`goal_position`); `-` and case are accepted too.
pub fn by_name(name: &str) -> Option<&'static Register> {
    all().iter().find(|r| {
        r.name.len() == name.len()
            && r.name.bytes().zip(name.bytes()).all(|(a, b)| {
                let b = if b == b'-' {
                    b'_'
                } else {
                    b.to_ascii_lowercase()
                };
                a == b
            })
    })
}

/// The register that starts at `address`.
pub fn by_address(address: u8) -> Option<&'static Register> {
    all().iter().find(|r| r.address == address)
}

/// The register that contains `address`, as its first or second byte.
pub fn containing(address: u8) -> Option<&'static Register> {
    all()
        .iter()
        .find(|r| address >= r.address && address < r.address + r.size)
}

/// Why a write is refused before it is sent.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum RegisterError {
    /// The register is read only.
    ReadOnly(&'static str),
    /// The value is outside the register's valid range.
    OutOfRange {
        /// The register.
        register: &'static str,
        /// The refused value.
        value: u16,
        /// Smallest valid value.
        min: u16,
        /// Largest valid value.
        max: u16,
    },
    /// The bytes start or end inside a two-byte register, or touch an
    /// address no register holds.
    Misaligned {
        /// The first address that does not fit.
        address: u8,
    },
}

impl fmt::Display for RegisterError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RegisterError::ReadOnly(name) => write!(f, "register {name} is read only"),
            RegisterError::OutOfRange {
                register,
                value,
                min,
                max,
            } => {
                write!(f, "{value} is outside {register}'s range {min}..={max}")
            }
            RegisterError::Misaligned { address } => {
                write!(
                    f,
                    "address {address} is not the start of a writable register"
                )
            }
        }
    }
}

impl core::error::Error for RegisterError {}

impl Register {
    /// Whether the host may write it.
    pub const fn is_writable(&self) -> bool {
        matches!(self.access, Access::ReadWrite)
    }

    /// Checks a value for a write: the register must be writable and the
    /// value inside its range.
    pub fn check_write(&self, value: u16) -> Result<(), RegisterError> {
        if !self.is_writable() {
            return Err(RegisterError::ReadOnly(self.name));
        }
        self.check_range(value)
    }

    /// Checks that the register is one or two bytes inside the table: always
    /// so for the ones in [`TABLE`], not for every hand-made `Register`.
    pub fn check_shape(&self) -> Result<(), RegisterError> {
        if !matches!(self.size, 1 | 2)
            || usize::from(self.address) + usize::from(self.size) > TABLE_LEN
        {
            return Err(RegisterError::Misaligned {
                address: self.address,
            });
        }
        Ok(())
    }

    /// Checks the shape and the range.
    pub fn check_range(&self, value: u16) -> Result<(), RegisterError> {
        self.check_shape()?;
        if value < self.min || value > self.max {
            return Err(RegisterError::OutOfRange {
                register: self.name,
                value,
                min: self.min,
                max: self.max,
            });
        }
        Ok(())
    }

    /// Little-endian bytes of `value`; returns how many of them the register
    /// takes (at most 2).
    pub fn encode(&self, value: u16, out: &mut [u8; 2]) -> usize {
        *out = value.to_le_bytes();
        usize::from(self.size).min(2)
    }

    /// The value of this register in a buffer that starts at `start`, or
    /// `None` if the buffer does not cover it.
    pub fn decode(&self, start: u8, bytes: &[u8]) -> Option<u16> {
        let at = usize::from(self.address.checked_sub(start)?);
        match self.size {
            1 => bytes.get(at).map(|&b| u16::from(b)),
            _ => Some(u16::from_le_bytes([*bytes.get(at)?, *bytes.get(at + 1)?])),
        }
    }
}

/// Checks raw bytes written from `address`: they must cover whole writable
/// registers, each with a value in range.
pub fn check_write_bytes(address: u8, data: &[u8]) -> Result<(), RegisterError> {
    let mut at = 0usize;
    while at < data.len() {
        let addr = usize::from(address) + at;
        let misaligned = RegisterError::Misaligned {
            address: addr.min(255) as u8,
        };
        let reg = u8::try_from(addr)
            .ok()
            .and_then(by_address)
            .ok_or(misaligned)?;
        let size = usize::from(reg.size);
        let bytes = data.get(at..at + size).ok_or(misaligned)?;
        let value = if size == 1 {
            u16::from(bytes[0])
        } else {
            u16::from_le_bytes([bytes[0], bytes[1]])
        };
        reg.check_write(value)?;
        at += size;
    }
    Ok(())
}

/// Position in AX-12A ticks: 0–1023 over 300°, 512 at the centre.
///
/// The scale is 1024 ticks per 300° (0.293°/tick), as rustypot; pypot uses
/// 1023 (reference §2, Position units). 512 is 0 rad and counter-clockwise
/// (larger ticks) is positive.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Debug, Default)]
pub struct PositionTicks(pub u16);

impl PositionTicks {
    /// Radians per tick: 300° / 1024.
    pub const RAD_PER_TICK: f32 = 300.0 / 1024.0 * core::f32::consts::PI / 180.0;
    /// The centre, 0 rad.
    pub const CENTER: PositionTicks = PositionTicks(512);
    /// The largest position.
    pub const MAX: PositionTicks = PositionTicks(1023);

    /// The angle from the centre.
    pub fn to_radians(self) -> f32 {
        (f32::from(self.0) - 512.0) * Self::RAD_PER_TICK
    }

    /// The nearest tick to an angle, or `None` outside the 0–1023 range (or NaN).
    pub fn from_radians(rad: f32) -> Option<PositionTicks> {
        let ticks = rad / Self::RAD_PER_TICK + 512.0;
        // Half a tick of slack on each side so the end points round in.
        if ticks.is_nan() || !(-0.5..1023.5).contains(&ticks) {
            return None;
        }
        Some(PositionTicks(round_non_negative(ticks.max(0.0)) as u16))
    }

    /// The angle in degrees from the centre.
    pub fn to_degrees(self) -> f32 {
        self.to_radians() * (180.0 / core::f32::consts::PI)
    }

    /// The nearest tick to an angle in degrees, or `None` outside the range.
    pub fn from_degrees(deg: f32) -> Option<PositionTicks> {
        Self::from_radians(deg * (core::f32::consts::PI / 180.0))
    }
}

/// `f32::abs` without relying on it being in `core` (it moved there after our MSRV).
pub(crate) fn abs(x: f32) -> f32 {
    if x < 0.0 { -x } else { x }
}

fn round_non_negative(x: f32) -> u32 {
    (x + 0.5) as u32
}

/// Direction of a speed or load: bit 10 of Present Speed and Present Load.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Direction {
    /// Bit 10 clear.
    Ccw,
    /// Bit 10 set.
    Cw,
}

/// Present Speed (38): a 10-bit magnitude at ≈0.111 rpm and bit 10 for CW.
#[derive(Clone, Copy, PartialEq, Eq, Debug, Default)]
pub struct SpeedRaw(pub u16);

impl SpeedRaw {
    /// rpm per unit, "about 0.111rpm" (AX-12A Moving Speed).
    pub const RPM_PER_UNIT: f32 = 0.111;

    /// The magnitude, 0–1023.
    pub fn magnitude(self) -> u16 {
        self.0 & 0x3FF
    }

    /// The direction bit.
    pub fn direction(self) -> Direction {
        if self.0 & 0x400 != 0 {
            Direction::Cw
        } else {
            Direction::Ccw
        }
    }

    /// Signed speed in rpm, CCW positive.
    pub fn rpm(self) -> f32 {
        let m = f32::from(self.magnitude()) * Self::RPM_PER_UNIT;
        match self.direction() {
            Direction::Ccw => m,
            Direction::Cw => -m,
        }
    }

    /// Signed speed in rad/s, CCW positive.
    pub fn radians_per_second(self) -> f32 {
        self.rpm() * (2.0 * core::f32::consts::PI / 60.0)
    }

    /// Encodes a signed magnitude, saturating at 1023.
    pub fn from_signed(units: i32) -> SpeedRaw {
        let m = units.unsigned_abs().min(1023) as u16;
        SpeedRaw(if units < 0 { m | 0x400 } else { m })
    }
}

/// Present Load (40): bits 0–9 a ratio of ≈0.1 %, bit 10 = 1 for a CW load.
#[derive(Clone, Copy, PartialEq, Eq, Debug, Default)]
pub struct LoadRaw(pub u16);

impl LoadRaw {
    /// The ratio, 0–1023.
    pub fn magnitude(self) -> u16 {
        self.0 & 0x3FF
    }

    /// The direction bit.
    pub fn direction(self) -> Direction {
        if self.0 & 0x400 != 0 {
            Direction::Cw
        } else {
            Direction::Ccw
        }
    }

    /// Signed fraction of the maximum torque, CCW positive, in -1..=1.
    pub fn fraction(self) -> f32 {
        let m = f32::from(self.magnitude()) / 1023.0;
        match self.direction() {
            Direction::Ccw => m,
            Direction::Cw => -m,
        }
    }

    /// Encodes a signed fraction of maximum torque (CCW positive), saturating.
    pub fn from_fraction(fraction: f32) -> LoadRaw {
        let f = if fraction.is_nan() {
            0.0
        } else {
            fraction.clamp(-1.0, 1.0)
        };
        let m = round_non_negative(if f < 0.0 { -f } else { f } * 1023.0).min(1023) as u16;
        LoadRaw(if f < 0.0 { m | 0x400 } else { m })
    }
}

/// Voltage in units of 0.1 V (Present Voltage, the voltage limits).
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Debug, Default)]
pub struct VoltageRaw(pub u8);

impl VoltageRaw {
    /// Volts.
    pub fn volts(self) -> f32 {
        f32::from(self.0) * 0.1
    }
}

/// Temperature in °C (Present Temperature, Temperature Limit).
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Debug, Default)]
pub struct TemperatureRaw(pub u8);

impl TemperatureRaw {
    /// Degrees Celsius.
    pub fn celsius(self) -> f32 {
        f32::from(self.0)
    }
}

/// Moving Speed (32) units for a joint-mode speed in rad/s; 0 means "no
/// speed control" on the servo, so a requested 0 becomes 1, the slowest.
pub fn moving_speed_from_radians_per_second(rad_s: f32) -> u16 {
    let rpm =
        if rad_s.is_nan() { 0.0 } else { abs(rad_s) } * (60.0 / (2.0 * core::f32::consts::PI));
    round_non_negative(rpm / SpeedRaw::RPM_PER_UNIT).clamp(1, 1023) as u16
}

/// Baud Rate (4) register value to bits per second: 2 000 000 / (value + 1).
pub fn baud_from_register(value: u8) -> u32 {
    2_000_000 / (u32::from(value) + 1)
}

/// The Baud Rate (4) value whose rate is nearest `bps`.
pub fn baud_register_for(bps: u32) -> u8 {
    let bps = bps.max(1);
    let v = (2_000_000 + bps / 2) / bps;
    v.saturating_sub(1).min(254) as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_is_ordered_without_overlaps_and_fits() {
        let regs = all();
        for pair in regs.windows(2) {
            assert!(
                pair[0].address + pair[0].size <= pair[1].address,
                "{:?}",
                pair
            );
        }
        let last = regs.last().unwrap();
        assert_eq!(usize::from(last.address + last.size), TABLE_LEN);
        for r in regs {
            assert!(r.size == 1 || r.size == 2);
            assert_eq!(r.area == Area::Eeprom, r.address < 24, "{}", r.name);
            if let Some(d) = r.default {
                assert!(
                    r.check_range(d).is_ok(),
                    "{} default {d} out of its own range",
                    r.name
                );
            }
        }
    }

    #[test]
    fn lookup() {
        assert_eq!(by_name("goal_position"), Some(&GOAL_POSITION));
        assert_eq!(by_name("Moving-Speed"), Some(&MOVING_SPEED));
        assert_eq!(by_name("goal"), None);
        assert_eq!(by_address(30), Some(&GOAL_POSITION));
        assert_eq!(by_address(31), None);
        assert_eq!(containing(31), Some(&GOAL_POSITION));
        assert_eq!(containing(10), None);
    }

    #[test]
    fn write_checks() {
        assert_eq!(
            PRESENT_POSITION.check_write(3),
            Err(RegisterError::ReadOnly("present_position"))
        );
        assert!(GOAL_POSITION.check_write(1023).is_ok());
        assert_eq!(
            GOAL_POSITION.check_write(1024),
            Err(RegisterError::OutOfRange {
                register: "goal_position",
                value: 1024,
                min: 0,
                max: 1023
            })
        );
        assert!(check_write_bytes(30, &[0x00, 0x02, 0x40, 0x00]).is_ok());
        assert_eq!(
            check_write_bytes(31, &[0x00]),
            Err(RegisterError::Misaligned { address: 31 })
        );
        assert_eq!(
            check_write_bytes(30, &[0x00]),
            Err(RegisterError::Misaligned { address: 30 })
        );
        assert_eq!(
            check_write_bytes(36, &[0, 0]),
            Err(RegisterError::ReadOnly("present_position"))
        );
        assert!(matches!(
            check_write_bytes(30, &[0x00, 0x04]),
            Err(RegisterError::OutOfRange { .. })
        ));
        assert!(check_write_bytes(250, &[0, 0, 0, 0, 0, 0, 0, 0]).is_err());
        let odd = Register {
            size: 3,
            ..GOAL_POSITION
        };
        assert_eq!(
            odd.check_write(1),
            Err(RegisterError::Misaligned { address: 30 })
        );
        let past = Register {
            address: 49,
            ..GOAL_POSITION
        };
        assert_eq!(
            past.check_shape(),
            Err(RegisterError::Misaligned { address: 49 })
        );
    }

    #[test]
    fn positions() {
        assert_eq!(PositionTicks(512).to_radians(), 0.0);
        assert_eq!(PositionTicks::from_radians(0.0), Some(PositionTicks(512)));
        // 150° either side of the centre reaches the ends of the range.
        assert_eq!(PositionTicks::from_degrees(-150.0), Some(PositionTicks(0)));
        assert_eq!(
            PositionTicks::from_degrees(149.7),
            Some(PositionTicks(1023))
        );
        assert_eq!(PositionTicks::from_degrees(151.0), None);
        assert_eq!(PositionTicks::from_radians(f32::NAN), None);
        for t in [0u16, 1, 100, 511, 512, 513, 1000, 1023] {
            assert_eq!(
                PositionTicks::from_radians(PositionTicks(t).to_radians()),
                Some(PositionTicks(t))
            );
        }
        assert!((PositionTicks(1023).to_degrees() - 149.707).abs() < 1e-3);
    }

    #[test]
    fn speeds_loads_and_units() {
        assert_eq!(SpeedRaw(0x400 | 100).direction(), Direction::Cw);
        assert!((SpeedRaw(0x400 | 100).rpm() + 11.1).abs() < 1e-4);
        assert_eq!(SpeedRaw::from_signed(-100), SpeedRaw(0x400 | 100));
        assert_eq!(SpeedRaw::from_signed(5000), SpeedRaw(1023));
        assert_eq!(LoadRaw(0x400 | 1023).fraction(), -1.0);
        assert_eq!(LoadRaw::from_fraction(-1.0), LoadRaw(0x400 | 1023));
        assert_eq!(LoadRaw::from_fraction(0.5), LoadRaw(512));
        assert_eq!(VoltageRaw(120).volts(), 12.0);
        assert_eq!(TemperatureRaw(32).celsius(), 32.0);
        assert_eq!(moving_speed_from_radians_per_second(0.0), 1);
        // 114 rpm is about the top speed, 1023 units.
        assert_eq!(moving_speed_from_radians_per_second(200.0), 1023);
        assert_eq!(baud_from_register(1), 1_000_000);
        assert_eq!(baud_from_register(16), 117_647);
        assert_eq!(baud_register_for(1_000_000), 1);
        assert_eq!(baud_register_for(57_600), 34);
        assert_eq!(baud_register_for(9_600), 207);
    }
}
