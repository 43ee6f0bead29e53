//! Bringing a bus of AX-12As up for a gait, the same on a PC and on a
//! microcontroller: check that each servo answers and is sane, configure it from a
//! [`Profile`], and turn joint limits into goal limits in ticks that are never
//! exceeded.
//!
//! This module is `no_std` and knows nothing of the controller: a joint is a servo
//! ID and a range in radians. `play` (feature `std`) builds the host player on it;
//! firmware can call the same functions on its UART bus.
//!
//! ```
//! use core::time::Duration;
//! use servo_bus::startup::{self, GoalLimits, Profile};
//! use servo_bus::{Bus, Config, Id, PositionTicks, StepClock, virtual_bus::VirtualBus};
//!
//! let servos = VirtualBus::<_, 2>::with_linear_plant(&[1, 2]).unwrap();
//! let mut bus = Bus::new(servos, StepClock::new(Duration::from_micros(50)), Config::default());
//! let profile = Profile::default();
//! let one = Id::servo(1).unwrap();
//! let info = startup::check_servo(&mut bus, one, &profile).unwrap();
//! assert_eq!(info.model, startup::AX12_MODEL_NUMBER);
//! startup::configure_servo(&mut bus, &info, &profile).unwrap();
//!
//! // A knee that bends 0..2 rad: goals are clamped to ticks inside that range.
//! let knee = GoalLimits::from_radians(one, 0.0, 2.0).unwrap();
//! assert_eq!(knee.goal(-1.0), PositionTicks(512));
//! assert!(knee.goal(5.0).to_radians() <= 2.0);
//! ```

use core::fmt;
use core::time::Duration;

use embedded_io::{Read, ReadReady, Write};

use crate::bus::{Bus, Config, Error, ServoState, StatusReturnLevel};
use crate::packet::Id;
use crate::registers::{self, PositionTicks};
use crate::status::StatusError;
use crate::time::Clock;

/// Model Number (0) of the AX-12, AX-12+ and AX-12A: "12 (0x000C)" (e-manual,
/// AX-12A control table).
pub const AX12_MODEL_NUMBER: u16 = 12;

/// How the servos are set up for a gait, and what counts as healthy.
///
/// With the `std` feature it reads from TOML (every field optional, unknown fields
/// refused), e.g.
///
/// ```toml
/// return_delay_us = 0
/// compliance_slope = 64
/// torque_limit = 800
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "std",
    derive(serde::Deserialize, serde::Serialize),
    serde(default, deny_unknown_fields)
)]
pub struct Profile {
    /// Return Delay Time (5), µs, 0–508 in steps of 2. Default 100: shorter than the
    /// factory 500 so monitoring costs less bus time, with room left for adapters
    /// that switch direction slowly. Written only when it differs (it is EEPROM).
    pub return_delay_us: u16,
    /// CW and CCW Compliance Margin (26, 27), ticks. Default 1, the factory value.
    pub compliance_margin: u8,
    /// CW and CCW Compliance Slope (28, 29). The e-manual lists 7 levels
    /// (2, 4, 8, 16, 32, 64, 128); larger is softer. Default 32, the factory value.
    pub compliance_slope: u8,
    /// Punch (48), 32–1023. Default 32, the factory value.
    pub punch: u16,
    /// Torque Limit (34), 0–1023 of the stall torque. Default 1023.
    pub torque_limit: u16,
    /// Moving Speed (32) while the gait runs, 0–1023; 0 is "no speed control", the
    /// servo's top speed, so it follows the goal stream as the simulation assumes.
    /// Default 0.
    pub moving_speed: u16,
    /// Speed of the slow ramp from the present pose to the gait's first pose, rad/s
    /// at the joint. Also written as Moving Speed during the ramp, so even a jump
    /// (a joint found outside its limits) is slow. Default 0.5 rad/s (≈ 29°/s).
    pub ramp_speed_rad_s: f32,
    /// Shortest ramp, seconds. Default 1.
    pub min_ramp_s: f32,
    /// Lowest healthy Present Voltage, V. Default 9.0 (the AX-12A's rated 9–12 V).
    pub min_voltage_v: f32,
    /// Highest healthy Present Voltage, V. Default 12.6 (a full 3S LiPo).
    pub max_voltage_v: f32,
    /// Highest healthy Present Temperature, °C. Default 65, below the factory
    /// Temperature Limit of 70 at which the servo raises Overheating.
    pub max_temperature_c: u8,
}

impl Default for Profile {
    fn default() -> Profile {
        Profile {
            return_delay_us: 100,
            compliance_margin: 1,
            compliance_slope: 32,
            punch: 32,
            torque_limit: 1023,
            moving_speed: 0,
            ramp_speed_rad_s: 0.5,
            min_ramp_s: 1.0,
            min_voltage_v: 9.0,
            max_voltage_v: 12.6,
            max_temperature_c: 65,
        }
    }
}

/// A [`Profile`] field with a value the servos or the player cannot use.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ProfileError {
    /// The field.
    pub field: &'static str,
    /// What it may be.
    pub allowed: &'static str,
}

impl fmt::Display for ProfileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "profile: {} must be {}", self.field, self.allowed)
    }
}

impl core::error::Error for ProfileError {}

impl Profile {
    /// Checks every field against the control table and common sense.
    pub fn validate(&self) -> Result<(), ProfileError> {
        let bad = |field, allowed| Err(ProfileError { field, allowed });
        if self.return_delay_us > 508 {
            return bad("return_delay_us", "0-508");
        }
        if registers::PUNCH.check_range(self.punch).is_err() {
            return bad("punch", "32-1023");
        }
        if self.torque_limit > 1023 {
            return bad("torque_limit", "0-1023");
        }
        if self.moving_speed > 1023 {
            return bad("moving_speed", "0-1023");
        }
        if !(self.ramp_speed_rad_s.is_finite() && self.ramp_speed_rad_s > 0.0) {
            return bad("ramp_speed_rad_s", "a positive number");
        }
        if !(self.min_ramp_s.is_finite() && self.min_ramp_s >= 0.0) {
            return bad("min_ramp_s", "a number >= 0");
        }
        let volts_ok = self.min_voltage_v.is_finite()
            && self.max_voltage_v.is_finite()
            && self.min_voltage_v < self.max_voltage_v;
        if !volts_ok {
            return bad("min_voltage_v/max_voltage_v", "finite with min < max");
        }
        Ok(())
    }

    /// The Return Delay Time register value: 2 µs a unit.
    pub fn return_delay_raw(&self) -> u8 {
        (self.return_delay_us / 2).min(254) as u8
    }

    /// The return delay the bus should wait for, once the servos are configured.
    pub fn return_delay(&self) -> Duration {
        Duration::from_micros(2 * u64::from(self.return_delay_raw()))
    }

    /// Moving Speed (32) for the ramp.
    pub fn ramp_moving_speed(&self) -> u16 {
        registers::moving_speed_from_radians_per_second(self.ramp_speed_rad_s)
    }

    /// Whether Present Voltage `raw` (0.1 V a unit) is within the healthy range.
    pub fn voltage_ok(&self, raw: u8) -> bool {
        let v = f32::from(raw) / 10.0;
        v >= self.min_voltage_v && v <= self.max_voltage_v
    }

    /// How long the ramp from the pose `from` to the pose `to` (rad, joint by joint)
    /// takes: the largest move at `ramp_speed_rad_s`, and at least `min_ramp_s`, s.
    pub fn ramp_s(&self, from: &[f32], to: &[f32]) -> f32 {
        let distance = from
            .iter()
            .zip(to)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        (distance / self.ramp_speed_rad_s).max(self.min_ramp_s)
    }

    /// What one monitoring read during a gait (the result of [`Bus::read_state`])
    /// says about the servo. A transport failure, or an error that is neither the
    /// servo's nor the line's, is returned as the error it is.
    pub fn judge<E>(&self, read: Result<ServoState, Error<E>>) -> Result<Health, Error<E>> {
        match read {
            Ok(state) if state.temperature.0 > self.max_temperature_c => Ok(Health::OutOfRange {
                state,
                reading: Reading::Temperature(state.temperature.0),
            }),
            Ok(state) if !self.voltage_ok(state.voltage.0) => Ok(Health::OutOfRange {
                state,
                reading: Reading::Voltage(state.voltage.0),
            }),
            Ok(state) => Ok(Health::Well(state)),
            // A Checksum bit alone: our instruction was damaged on the line.
            Err(Error::Servo { error, .. }) if error == StatusError::CHECKSUM => Ok(Health::Missed),
            Err(Error::Servo { error, .. }) => Ok(Health::Error(error)),
            Err(e) if e.is_transient() => Ok(Health::Missed),
            Err(e) => Err(e),
        }
    }
}

/// A monitored value out of the profile's range.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reading {
    /// Present Temperature, °C.
    Temperature(u8),
    /// Present Voltage, 0.1 V a unit.
    Voltage(u8),
}

/// What one monitoring read during a gait says about a servo ([`Profile::judge`]):
/// the verdict `play` and the firmware both stop on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Health {
    /// It answered, within the profile.
    Well(ServoState),
    /// It answered with a temperature or voltage outside the profile.
    OutOfRange {
        /// What it read.
        state: ServoState,
        /// The value out of range.
        reading: Reading,
    },
    /// It reports error bits (Overload, Overheating, Input Voltage, …).
    Error(StatusError),
    /// No usable answer: a timeout, a damaged reply, or a Checksum error bit alone
    /// (our instruction was damaged on the way, which is the line's fault). One miss
    /// is no fault; several in a row mean the servo is gone.
    Missed,
}

/// What [`check_servo`] found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ServoInfo {
    /// The servo.
    pub id: Id,
    /// Model Number (0).
    pub model: u16,
    /// Firmware Version (2).
    pub firmware: u8,
    /// Return Delay Time (5) as found, 2 µs a unit.
    pub return_delay_raw: u8,
    /// CW Angle Limit (6), ticks: the lowest goal the servo accepts.
    pub cw_angle_limit: u16,
    /// CCW Angle Limit (8), ticks: the highest goal the servo accepts.
    pub ccw_angle_limit: u16,
    /// Status Return Level (16).
    pub status_return_level: StatusReturnLevel,
    /// Position, speed, load, voltage and temperature at the check.
    pub state: ServoState,
}

/// Why a servo is not ready for a gait.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StartupError<E> {
    /// No answer to PING.
    Missing {
        /// The servo.
        id: Id,
    },
    /// It answers PING but not READ: Status Return Level 0.
    NoReadReplies {
        /// The servo.
        id: Id,
    },
    /// Not an AX-12.
    WrongModel {
        /// The servo.
        id: Id,
        /// Its Model Number.
        model: u16,
    },
    /// Present Voltage outside the profile's range, 0.1 V a unit.
    Voltage {
        /// The servo.
        id: Id,
        /// Present Voltage, 0.1 V a unit.
        raw: u8,
    },
    /// Present Temperature above the profile's maximum, °C.
    Temperature {
        /// The servo.
        id: Id,
        /// Present Temperature, °C.
        celsius: u8,
    },
    /// The servo reports error bits (Input Voltage, Overheating, Overload, …).
    ServoError {
        /// The servo.
        id: Id,
        /// Its flags.
        error: StatusError,
    },
    /// CW = CCW Angle Limit = 0: the servo is in wheel mode and ignores goals.
    WheelMode {
        /// The servo.
        id: Id,
    },
    /// The joint's range and the servo's angle limits do not overlap.
    NoRange {
        /// The servo.
        id: Id,
    },
    /// Anything else on the bus (link failure, corrupt reply, refused write).
    Bus(Error<E>),
}

impl<E: fmt::Debug> fmt::Display for StartupError<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StartupError::Missing { id } => write!(
                f,
                "servo {id} does not answer: check its ID, the baud rate, power and wiring"
            ),
            StartupError::NoReadReplies { id } => write!(
                f,
                "servo {id} answers PING but not READ (status_return_level 0); set it to 1 or 2"
            ),
            StartupError::WrongModel { id, model } => write!(
                f,
                "servo {id} has model number {model}, not an AX-12 ({AX12_MODEL_NUMBER})"
            ),
            StartupError::Voltage { id, raw } => write!(
                f,
                "servo {id} reads {}.{} V, outside the profile's voltage range",
                raw / 10,
                raw % 10
            ),
            StartupError::Temperature { id, celsius } => write!(
                f,
                "servo {id} is at {celsius} °C, above the profile's maximum"
            ),
            StartupError::ServoError { id, error } => {
                write!(f, "servo {id} reports error: {error}")
            }
            StartupError::WheelMode { id } => write!(
                f,
                "servo {id} is in wheel mode (both angle limits 0) and would not hold a position"
            ),
            StartupError::NoRange { id } => write!(
                f,
                "servo {id}: its angle-limit registers leave no room inside the joint's limits"
            ),
            StartupError::Bus(e) => write!(f, "{e}"),
        }
    }
}

impl<E: fmt::Debug> core::error::Error for StartupError<E> {}

impl<E> From<Error<E>> for StartupError<E> {
    fn from(e: Error<E>) -> Self {
        match e {
            Error::Servo { id, error } => StartupError::ServoError { id, error },
            e => StartupError::Bus(e),
        }
    }
}

/// Start-up step 1 for one servo: it answers PING, it is an AX-12, its Status
/// Return Level lets READ answer (the bus is told the level), its voltage and
/// temperature are within `profile`, and it is not in wheel mode.
pub fn check_servo<T, C>(
    bus: &mut Bus<T, C>,
    id: Id,
    profile: &Profile,
) -> Result<ServoInfo, StartupError<T::Error>>
where
    T: Read + Write + ReadReady,
    C: Clock,
{
    match bus.ping(id) {
        Ok(()) => {}
        Err(Error::Timeout { .. }) => return Err(StartupError::Missing { id }),
        Err(e) => return Err(e.into()),
    }
    // Addresses 0–9 in one READ: model, firmware, ID, baud, return delay, angle limits.
    let mut head = [0u8; 10];
    match bus.read(id, registers::MODEL_NUMBER.address, &mut head) {
        Ok(()) => {}
        Err(Error::Timeout { .. }) => return Err(StartupError::NoReadReplies { id }),
        Err(e) => return Err(e.into()),
    }
    let model = u16::from_le_bytes([head[0], head[1]]);
    if model != AX12_MODEL_NUMBER {
        return Err(StartupError::WrongModel { id, model });
    }
    let level_raw = bus.read_register(id, &registers::STATUS_RETURN_LEVEL)?;
    let status_return_level = StatusReturnLevel::from_raw(level_raw as u8).unwrap_or_default();
    bus.set_status_return_level(id, status_return_level);
    let state = bus.read_state(id)?;
    if !profile.voltage_ok(state.voltage.0) {
        return Err(StartupError::Voltage {
            id,
            raw: state.voltage.0,
        });
    }
    if state.temperature.0 > profile.max_temperature_c {
        return Err(StartupError::Temperature {
            id,
            celsius: state.temperature.0,
        });
    }
    let info = ServoInfo {
        id,
        model,
        firmware: head[2],
        return_delay_raw: head[5],
        cw_angle_limit: u16::from_le_bytes([head[6], head[7]]),
        ccw_angle_limit: u16::from_le_bytes([head[8], head[9]]),
        status_return_level,
        state,
    };
    if info.cw_angle_limit == 0 && info.ccw_angle_limit == 0 {
        return Err(StartupError::WheelMode { id });
    }
    Ok(info)
}

/// Start-up step 2 for one servo: return delay (only if it differs: it is EEPROM),
/// compliance margins and slopes, punch and torque limit from `profile`. Torque
/// stays as it is. Afterwards set the bus's `Config::return_delay` to
/// [`Profile::return_delay`].
pub fn configure_servo<T, C>(
    bus: &mut Bus<T, C>,
    info: &ServoInfo,
    profile: &Profile,
) -> Result<(), StartupError<T::Error>>
where
    T: Read + Write + ReadReady,
    C: Clock,
{
    let id = info.id;
    if info.return_delay_raw != profile.return_delay_raw() {
        bus.write_register(
            id,
            &registers::RETURN_DELAY_TIME,
            u16::from(profile.return_delay_raw()),
        )?;
    }
    let (m, s) = (profile.compliance_margin, profile.compliance_slope);
    bus.write_bytes(id, registers::CW_COMPLIANCE_MARGIN.address, &[m, m, s, s])?;
    bus.write_register(id, &registers::PUNCH, profile.punch)?;
    bus.write_register(id, &registers::TORQUE_LIMIT, profile.torque_limit)?;
    Ok(())
}

/// The servos [`check_all`] found fit for a gait.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Checked<const J: usize> {
    /// What each servo's check found.
    pub servos: [ServoInfo; J],
    /// Each servo's goal limits.
    pub limits: [GoalLimits; J],
}

impl<const J: usize> Checked<J> {
    /// Where each servo stood at its check, clamped into its goal limits, rad: where the
    /// ramp starts.
    pub fn start_rad(&self) -> [f32; J] {
        core::array::from_fn(|k| {
            self.limits[k]
                .clamp(self.servos[k].state.position)
                .to_radians()
        })
    }
}

/// Start-up step 1 for a whole layout: [`check_servo`] each of `ids` in turn, and its
/// goal limits from its joint's range (`ranges[k]`, min and max rad, for `ids[k]`) cut
/// to the servo's angle-limit registers. Nothing is written; the first servo that fails
/// stops the check. `checked` sees each servo as it passes.
pub fn check_all<T, C, const J: usize>(
    bus: &mut Bus<T, C>,
    ids: &[Id; J],
    ranges: &[(f32, f32); J],
    profile: &Profile,
    checked: &mut dyn FnMut(&ServoInfo),
) -> Result<Checked<J>, StartupError<T::Error>>
where
    T: Read + Write + ReadReady,
    C: Clock,
{
    let mut servos = heapless::Vec::<ServoInfo, J>::new();
    let mut limits = heapless::Vec::<GoalLimits, J>::new();
    for (&id, &(min_rad, max_rad)) in ids.iter().zip(ranges) {
        let info = check_servo(bus, id, profile)?;
        let l = GoalLimits::from_radians(id, min_rad, max_rad)
            .and_then(|l| l.within_angle_limits(info.cw_angle_limit, info.ccw_angle_limit))
            .ok_or(StartupError::NoRange { id })?;
        checked(&info);
        // Both hold J by construction: one push per ID.
        let _ = servos.push(info);
        let _ = limits.push(l);
    }
    match (servos.into_array(), limits.into_array()) {
        (Ok(servos), Ok(limits)) => Ok(Checked { servos, limits }),
        _ => unreachable!("one servo and one limit per ID"),
    }
}

/// Start-up step 2 for every servo: [`configure_servo`] each, then the bus is told the
/// profile's return delay ([`Profile::return_delay`]).
pub fn configure_all<T, C>(
    bus: &mut Bus<T, C>,
    servos: &[ServoInfo],
    profile: &Profile,
) -> Result<(), StartupError<T::Error>>
where
    T: Read + Write + ReadReady,
    C: Clock,
{
    for info in servos {
        configure_servo(bus, info, profile)?;
    }
    let config = *bus.config();
    bus.set_config(Config {
        return_delay: profile.return_delay(),
        ..config
    });
    Ok(())
}

/// Start-up step 3, torque on where the servos stand: Moving Speed set to the slow
/// ramp speed ([`Profile::ramp_moving_speed`]), each goal set to `start_rad` (within
/// its limits), then torque enabled, servo by servo. An AX-12 with torque off does
/// not move, so the ramp needs torque first; this order makes enabling it a
/// non-event. Returns the goals sent.
pub fn hold_and_torque_on<T, C, const J: usize>(
    bus: &mut Bus<T, C>,
    ids: &[Id; J],
    limits: &[GoalLimits; J],
    start_rad: &[f32; J],
    profile: &Profile,
) -> Result<[PositionTicks; J], Error<T::Error>>
where
    T: Read + Write + ReadReady,
    C: Clock,
{
    set_moving_speed(bus, ids, profile.ramp_moving_speed())?;
    let hold: [PositionTicks; J] = core::array::from_fn(|k| limits[k].goal(start_rad[k]));
    send_goals(bus, ids, &hold)?;
    for &id in ids {
        bus.set_torque(id, true)?;
    }
    Ok(hold)
}

/// Goal Position (30) of every servo in `ids`, `goals[k]` for `ids[k]`, in one
/// SYNC_WRITE.
pub fn send_goals<T, C, const J: usize>(
    bus: &mut Bus<T, C>,
    ids: &[Id; J],
    goals: &[PositionTicks; J],
) -> Result<(), Error<T::Error>>
where
    T: Read + Write + ReadReady,
    C: Clock,
{
    let pairs: [(Id, PositionTicks); J] = core::array::from_fn(|k| (ids[k], goals[k]));
    bus.sync_write_goal_positions(&pairs)
}

/// Moving Speed (32) of every servo in `ids`, in one SYNC_WRITE.
pub fn set_moving_speed<T, C, const J: usize>(
    bus: &mut Bus<T, C>,
    ids: &[Id; J],
    speed: u16,
) -> Result<(), Error<T::Error>>
where
    T: Read + Write + ReadReady,
    C: Clock,
{
    let speeds: [(Id, u16); J] = core::array::from_fn(|k| (ids[k], speed));
    bus.sync_write(&registers::MOVING_SPEED, &speeds)
}

/// The goals a fraction `f` (0 to 1) of the way along the ramp from the pose `from` to
/// the pose `to` (rad), each within its limits ([`GoalLimits::goal`]).
pub fn ramp_goals<const J: usize>(
    limits: &[GoalLimits; J],
    from: &[f32; J],
    to: &[f32; J],
    f: f32,
) -> [PositionTicks; J] {
    core::array::from_fn(|k| limits[k].goal(from[k] + (to[k] - from[k]) * f))
}

/// Torque off for `ids`: one broadcast, which reaches servos that cannot answer, then
/// each servo on its own, so one that missed the broadcast gets a second try. Only a
/// transport failure stops the per-servo writes early. The safe stop of `play` and of
/// the firmware.
pub fn torque_off_all<T, C>(bus: &mut Bus<T, C>, ids: &[Id]) -> Result<(), Error<T::Error>>
where
    T: Read + Write + ReadReady,
    C: Clock,
{
    let broadcast = bus.set_torque(Id::BROADCAST, false);
    for &id in ids {
        if let Err(Error::Io(e)) = bus.set_torque(id, false) {
            return Err(Error::Io(e));
        }
    }
    broadcast
}

/// The goals one servo may be sent, in ticks: the ticks nearest the joint's limits, cut
/// to the servo's angle-limit registers.
///
/// Each limit is quantised like any goal, to the nearest tick, so a goal at a joint
/// limit may lie up to half a tick (0.15°) beyond it: r_hip_yaw's 0.5 rad is 609.8
/// ticks, and its limit is tick 610 (0.5011 rad). That is less than the AX-12's
/// factory compliance margin of one tick (e-manual, addresses 26–27), inside which the
/// servo does not push at all. It is the rule every gait in this project was bred
/// with, so the simulation (`sim-harness`), the host player and the firmware send the
/// same tick for the same target, at a limit too.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GoalLimits {
    /// The servo.
    pub id: Id,
    /// Lowest goal.
    pub min: PositionTicks,
    /// Highest goal.
    pub max: PositionTicks,
}

impl GoalLimits {
    /// The ticks from the one nearest `min_rad` to the one nearest `max_rad`
    /// ([`PositionTicks::from_radians`]); a limit beyond the servo's range stops at its
    /// end. `None` if a limit is not finite, `min_rad > max_rad`, or the range lies
    /// wholly beyond one end of the servo's.
    pub fn from_radians(id: Id, min_rad: f32, max_rad: f32) -> Option<GoalLimits> {
        if !(min_rad.is_finite() && max_rad.is_finite()) || min_rad > max_rad {
            return None;
        }
        let min =
            PositionTicks::from_radians(min_rad).or((min_rad < 0.0).then_some(PositionTicks(0)))?;
        let max = PositionTicks::from_radians(max_rad)
            .or((max_rad > 0.0).then_some(PositionTicks::MAX))?;
        (min <= max).then_some(GoalLimits { id, min, max })
    }

    /// These limits cut to a servo's CW/CCW Angle Limit registers (6, 8): goals
    /// outside them raise the servo's Angle Limit error and are not carried out.
    pub fn within_angle_limits(self, cw: u16, ccw: u16) -> Option<GoalLimits> {
        let min = self.min.max(PositionTicks(cw));
        let max = self.max.min(PositionTicks(ccw));
        (min <= max).then_some(GoalLimits { min, max, ..self })
    }

    /// A tick clamped into these limits.
    pub fn clamp(&self, ticks: PositionTicks) -> PositionTicks {
        ticks.max(self.min).min(self.max)
    }

    /// The goal for a joint target in radians: the nearest tick
    /// ([`PositionTicks::from_radians`]), clamped into these limits. NaN maps to
    /// the lower limit. Never outside `min..=max`.
    pub fn goal(&self, target_rad: f32) -> PositionTicks {
        let (lo, hi) = (self.min.to_radians(), self.max.to_radians());
        // Written out rather than `f32::clamp`, which keeps NaN.
        let r = if target_rad >= hi {
            hi
        } else if target_rad >= lo {
            target_rad
        } else {
            lo
        };
        self.clamp(PositionTicks::from_radians(r).unwrap_or(self.min))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::time::StepClock;
    use crate::virtual_bus::{LinearPlant, VirtualBus};

    type Vb = VirtualBus<LinearPlant<4>, 4>;

    fn id(raw: u8) -> Id {
        Id::servo(raw).unwrap()
    }

    fn bus() -> Bus<Vb, StepClock> {
        let vb = VirtualBus::with_linear_plant(&[1, 2, 3]).unwrap();
        Bus::new(
            vb,
            StepClock::new(Duration::from_micros(50)),
            Config::default(),
        )
    }

    #[test]
    fn goal_limits_are_the_nearest_ticks_to_the_joint_limits() {
        // -2.5 rad is 23.07 ticks and 2.5 rad 1000.93: the nearest ticks lie 0.0004 rad
        // beyond the limits, well within half a tick.
        let l = GoalLimits::from_radians(id(1), -2.5, 2.5).unwrap();
        assert_eq!((l.min, l.max), (PositionTicks(23), PositionTicks(1001)));
        let half_tick = PositionTicks::RAD_PER_TICK / 2.0;
        assert!(l.min.to_radians() < -2.5 && l.min.to_radians() > -2.5 - half_tick);
        assert!(l.max.to_radians() > 2.5 && l.max.to_radians() < 2.5 + half_tick);
        // 0.8 rad is 668.4 ticks: the nearest tick is inside.
        let h = GoalLimits::from_radians(id(1), -0.8, 0.8).unwrap();
        assert_eq!((h.min, h.max), (PositionTicks(356), PositionTicks(668)));
        // A target at or beyond a limit gets the limit's tick, the nearest tick to it.
        for lim in [l, h] {
            let (lo, hi) = (lim.min.to_radians(), lim.max.to_radians());
            for t in [lo - 1.0, lo - 1e-4, lo, lo + 1e-4] {
                let want = PositionTicks::from_radians(t.max(lo)).unwrap();
                assert_eq!(lim.goal(t), want, "{t}");
            }
            for t in [hi + 1.0, hi + 1e-4, hi, hi - 1e-4] {
                let want = PositionTicks::from_radians(t.min(hi)).unwrap();
                assert_eq!(lim.goal(t), want, "{t}");
            }
        }
        assert_eq!(h.goal(0.8), PositionTicks(668));
        assert_eq!(h.goal(-0.8), PositionTicks(356));
        assert_eq!(l.goal(-3.0), l.min);
        assert_eq!(l.goal(f32::NAN), l.min);
        assert_eq!(l.goal(f32::INFINITY), l.max);
        assert_eq!(l.goal(0.0), PositionTicks::CENTER);
        // Beyond the servo's own range the limits stop at its ends.
        let wide = GoalLimits::from_radians(id(1), -9.0, 9.0).unwrap();
        assert_eq!((wide.min, wide.max), (PositionTicks(0), PositionTicks::MAX));
        assert!(GoalLimits::from_radians(id(1), 1.0, 0.9).is_none());
        assert!(GoalLimits::from_radians(id(1), f32::NAN, 0.9).is_none());
        // A range wholly past one end of the servo's has no tick.
        assert!(GoalLimits::from_radians(id(1), 3.0, 4.0).is_none());
        assert!(GoalLimits::from_radians(id(1), -4.0, -3.0).is_none());
        let cut = l.within_angle_limits(500, 600).unwrap();
        assert_eq!((cut.min.0, cut.max.0), (500, 600));
        assert!(l.within_angle_limits(1002, 1023).is_none());
    }

    #[test]
    fn check_and_configure_a_virtual_servo() {
        let mut bus = bus();
        let p = Profile::default();
        let info = check_servo(&mut bus, id(2), &p).unwrap();
        assert_eq!(info.model, 12);
        assert_eq!(info.return_delay_raw, 250);
        assert_eq!((info.cw_angle_limit, info.ccw_angle_limit), (0, 1023));
        configure_servo(&mut bus, &info, &p).unwrap();
        let t = bus.transport().servo(2).unwrap();
        assert_eq!(t.get(&registers::RETURN_DELAY_TIME), 50);
        assert_eq!(t.get(&registers::CCW_COMPLIANCE_SLOPE), 32);
        assert_eq!(t.get(&registers::TORQUE_LIMIT), 1023);
        assert!(!t.torque_enabled());
    }

    #[test]
    fn check_refuses_what_is_not_ready() {
        let mut bus = bus();
        let p = Profile::default();
        assert_eq!(
            check_servo(&mut bus, id(9), &p),
            Err(StartupError::Missing { id: id(9) })
        );
        let vb = bus.transport_mut();
        vb.servo_mut(1).unwrap().set(&registers::MODEL_NUMBER, 18);
        vb.servo_mut(2)
            .unwrap()
            .set(&registers::PRESENT_VOLTAGE, 85);
        vb.servo_mut(3)
            .unwrap()
            .set(&registers::PRESENT_TEMPERATURE, 66);
        assert_eq!(
            check_servo(&mut bus, id(1), &p),
            Err(StartupError::WrongModel {
                id: id(1),
                model: 18
            })
        );
        let e = check_servo(&mut bus, id(2), &p).unwrap_err();
        assert_eq!(e, StartupError::Voltage { id: id(2), raw: 85 });
        assert!(e.to_string().contains("8.5 V"), "{e}");
        assert_eq!(
            check_servo(&mut bus, id(3), &p),
            Err(StartupError::Temperature {
                id: id(3),
                celsius: 66
            })
        );
    }

    #[test]
    fn a_whole_layout_is_checked_then_configured_and_torque_comes_on_where_it_stands() {
        let mut bus = bus();
        let p = Profile::default();
        bus.transport_mut()
            .servo_mut(2)
            .unwrap()
            .set(&registers::PRESENT_POSITION, 900);
        let ids = [id(1), id(2), id(3)];
        // Servo 2 stands beyond its joint's 0..1 rad: the ramp starts at the limit.
        let ranges = [(-1.0, 1.0), (0.0, 1.0), (-2.0, 0.0)];
        let mut seen = 0;
        let c = check_all(&mut bus, &ids, &ranges, &p, &mut |info| {
            assert_eq!(info.id, ids[seen]);
            seen += 1;
        })
        .unwrap();
        assert_eq!(seen, 3);
        assert!(
            bus.transport()
                .tables()
                .iter()
                .all(|t| t.get(&registers::RETURN_DELAY_TIME) == 250)
        );
        assert_eq!(
            c.limits[1],
            GoalLimits::from_radians(id(2), 0.0, 1.0).unwrap()
        );
        let start = c.start_rad();
        assert_eq!(start[0], 0.0);
        assert_eq!(start[1], c.limits[1].max.to_radians());
        configure_all(&mut bus, &c.servos, &p).unwrap();
        assert_eq!(bus.config().return_delay, p.return_delay());
        assert!(
            bus.transport()
                .tables()
                .iter()
                .all(|t| t.get(&registers::RETURN_DELAY_TIME) == 50)
        );
        let held = hold_and_torque_on(&mut bus, &ids, &c.limits, &start, &p).unwrap();
        assert_eq!(
            held,
            [PositionTicks(512), c.limits[1].max, PositionTicks(512)]
        );
        for (t, goal) in bus.transport().tables().iter().zip(held) {
            assert!(t.torque_enabled());
            assert_eq!(t.get(&registers::GOAL_POSITION), goal.0);
            assert_eq!(t.get(&registers::MOVING_SPEED), p.ramp_moving_speed());
        }
        set_moving_speed(&mut bus, &ids, 0).unwrap();
        assert!(
            bus.transport()
                .tables()
                .iter()
                .all(|t| t.get(&registers::MOVING_SPEED) == 0)
        );
    }

    #[test]
    fn check_all_stops_at_the_first_servo_that_fails_or_has_no_range() {
        let mut bus = bus();
        let p = Profile::default();
        let e = check_all(
            &mut bus,
            &[id(1), id(9)],
            &[(-1.0, 1.0); 2],
            &p,
            &mut |_| {},
        );
        assert_eq!(e, Err(StartupError::Missing { id: id(9) }));
        bus.transport_mut()
            .servo_mut(2)
            .unwrap()
            .set(&registers::CW_ANGLE_LIMIT, 1000);
        let e = check_all(&mut bus, &[id(2)], &[(-1.0, 1.0)], &p, &mut |_| {});
        assert_eq!(e, Err(StartupError::NoRange { id: id(2) }));
    }

    #[test]
    fn the_ramp_is_the_largest_move_at_the_ramp_speed_and_ends_on_its_pose() {
        let p = Profile::default();
        assert_eq!(p.ramp_s(&[0.0, 1.0], &[0.5, -1.0]), 4.0);
        assert_eq!(p.ramp_s(&[0.0, 1.0], &[0.1, 1.0]), p.min_ramp_s);
        let l = [GoalLimits::from_radians(id(1), -1.0, 1.0).unwrap(); 2];
        let (from, to) = ([0.0, 0.5], [0.8, -3.0]);
        assert_eq!(
            ramp_goals(&l, &from, &to, 0.0),
            [PositionTicks(512), l[0].goal(0.5)]
        );
        assert_eq!(ramp_goals(&l, &from, &to, 1.0), [l[0].goal(0.8), l[0].min]);
        assert_eq!(ramp_goals(&l, &from, &to, 0.5)[0], l[0].goal(0.4));
    }

    #[test]
    fn a_monitoring_read_is_judged_against_the_profile() {
        type E = Error<core::convert::Infallible>;
        let p = Profile::default();
        let well = ServoState {
            voltage: crate::registers::VoltageRaw(110),
            temperature: crate::registers::TemperatureRaw(40),
            ..ServoState::default()
        };
        let judge = |r: Result<ServoState, E>| p.judge(r);
        assert_eq!(judge(Ok(well)), Ok(Health::Well(well)));
        let hot = ServoState {
            temperature: crate::registers::TemperatureRaw(66),
            ..well
        };
        assert_eq!(
            judge(Ok(hot)),
            Ok(Health::OutOfRange {
                state: hot,
                reading: Reading::Temperature(66)
            })
        );
        let flat = ServoState {
            voltage: crate::registers::VoltageRaw(85),
            ..well
        };
        assert_eq!(
            judge(Ok(flat)),
            Ok(Health::OutOfRange {
                state: flat,
                reading: Reading::Voltage(85)
            })
        );
        let servo = |error| Err(Error::Servo { id: id(1), error });
        assert_eq!(
            judge(servo(StatusError::OVERLOAD)),
            Ok(Health::Error(StatusError::OVERLOAD))
        );
        // Checksum alone is the line's fault; with another bit it is the servo's.
        assert_eq!(judge(servo(StatusError::CHECKSUM)), Ok(Health::Missed));
        let both = StatusError::CHECKSUM | StatusError::OVERHEATING;
        assert_eq!(judge(servo(both)), Ok(Health::Error(both)));
        let timeout = Err(Error::Timeout { id: id(1) });
        assert_eq!(judge(timeout), Ok(Health::Missed));
    }

    #[test]
    fn profile_validation_names_the_field() {
        assert_eq!(Profile::default().validate(), Ok(()));
        let p = Profile {
            punch: 5,
            ..Profile::default()
        };
        assert_eq!(p.validate().unwrap_err().field, "punch");
        let p = Profile {
            ramp_speed_rad_s: 0.0,
            ..Profile::default()
        };
        assert_eq!(p.validate().unwrap_err().field, "ramp_speed_rad_s");
        assert_eq!(
            Profile {
                return_delay_us: 0,
                ..Profile::default()
            }
            .return_delay(),
            Duration::ZERO
        );
    }
}
