//! A software bus of AX-12A servos that answers real packet bytes.
//!
//! [`VirtualBus`] is itself an `embedded_io` link: write instruction bytes
//! into it, read status bytes out, so a [`Bus`](crate::Bus) can run on it
//! directly, and the `emulate` command puts it behind a pseudo-terminal.
//!
//! The control-table rules follow the e-manual: defaults, EEPROM writes
//! refused while Lock (47) is 1, Status Return Level and broadcast rules,
//! Range and Angle Limit errors, ACTION without REG_WRITE as an Instruction
//! error, BULK_READ unsupported, RESET to factory values (ID 1).
//!
//! Motion is delegated to a [`ServoPlant`]. [`LinearPlant`] moves each servo
//! toward its goal at its moving speed; a physics simulation can take its
//! place. Time comes in through [`VirtualBus::advance_to`]; replies are ready
//! at once, with no return delay or wire time.

use core::convert::Infallible;
use core::fmt;
use core::time::Duration;

use crate::decoder::{DecodeError, Decoder};
use crate::fault::SeededRng;
use crate::instruction::{Instruction, InstructionRepr, ParseError};
use crate::packet::{Id, MAX_PACKET_LEN};
use crate::registers::{self, Area, Register, TABLE_LEN};
use crate::status::{StatusError, StatusRepr};
use crate::time::Instant;

/// The firmware version the virtual servos report.
pub const FIRMWARE_VERSION: u8 = 24;

/// What kind of device a control table belongs to.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum DeviceKind {
    /// An AX-12A servo ([`crate::registers`]).
    Ax12,
    /// A torso IMU on the bus ([`crate::imu`]): read-only sensor data, no motor.
    Imu,
}

/// One device's control table: 50 bytes plus the hardware error flags the
/// plant raises (overload).
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub struct ControlTable {
    bytes: [u8; TABLE_LEN],
    hardware_error: StatusError,
    kind: DeviceKind,
}

impl ControlTable {
    /// Factory defaults for a servo with ID `id`, centred and at rest:
    /// 12.0 V and 32 °C.
    pub fn factory(id: u8) -> ControlTable {
        let mut t = ControlTable {
            bytes: [0; TABLE_LEN],
            hardware_error: StatusError::empty(),
            kind: DeviceKind::Ax12,
        };
        for r in registers::all() {
            if let Some(d) = r.default {
                t.set(r, d);
            }
        }
        t.set(&registers::FIRMWARE_VERSION, u16::from(FIRMWARE_VERSION));
        t.set(&registers::ID, u16::from(id));
        // "Max Torque … copied into Torque Limit at power-on".
        t.set(&registers::TORQUE_LIMIT, t.get(&registers::MAX_TORQUE));
        t.set(&registers::PRESENT_POSITION, 512);
        t.set(&registers::GOAL_POSITION, 512);
        t.set(&registers::MOVING_SPEED, 0);
        t.set(&registers::PRESENT_VOLTAGE, 120);
        t.set(&registers::PRESENT_TEMPERATURE, 32);
        t
    }

    /// The power-on table of a bus IMU with ID `id` ([`crate::imu`]): level and still.
    pub fn imu(id: u8) -> ControlTable {
        let mut t = ControlTable {
            bytes: [0; TABLE_LEN],
            hardware_error: StatusError::empty(),
            kind: DeviceKind::Imu,
        };
        for r in crate::imu::TABLE.iter() {
            if let Some(d) = r.default {
                t.set(r, d);
            }
        }
        t.set(&crate::imu::ID, u16::from(id));
        t
    }

    /// The device this table belongs to.
    pub fn kind(&self) -> DeviceKind {
        self.kind
    }

    /// Puts a sample into an IMU's data registers; does nothing to a servo's table.
    pub fn set_imu_reading(&mut self, reading: &crate::imu::ImuReading) {
        if self.kind == DeviceKind::Imu {
            let at = usize::from(crate::imu::DATA_ADDRESS);
            self.bytes[at..].copy_from_slice(&reading.emit());
        }
    }

    /// The raw bytes, addresses 0–49.
    pub fn bytes(&self) -> &[u8; TABLE_LEN] {
        &self.bytes
    }

    /// A register's value.
    pub fn get(&self, register: &Register) -> u16 {
        register.decode(0, &self.bytes).unwrap_or(0)
    }

    /// Sets a register without the host's checks: for the plant and set-up.
    /// A register that does not fit the table (a hand-made `Register` with a
    /// bad address or size) is ignored.
    pub fn set(&mut self, register: &Register, value: u16) {
        let at = usize::from(register.address);
        let b = value.to_le_bytes();
        let size = usize::from(register.size);
        if let Some(dst) = self.bytes.get_mut(at..at + size).filter(|_| size <= 2) {
            dst.copy_from_slice(&b[..size]);
        }
    }

    /// The servo's ID.
    pub fn id(&self) -> u8 {
        self.bytes[usize::from(registers::ID.address)]
    }

    /// Whether Torque Enable is 1.
    pub fn torque_enabled(&self) -> bool {
        // An IMU has no motor: its address 24 is data (`crate::imu`).
        self.kind == DeviceKind::Ax12 && self.get(&registers::TORQUE_ENABLE) != 0
    }

    /// Wheel mode: "CW = CCW = 0".
    pub fn wheel_mode(&self) -> bool {
        self.get(&registers::CW_ANGLE_LIMIT) == 0 && self.get(&registers::CCW_ANGLE_LIMIT) == 0
    }

    /// Error flags the plant reports (Overload, say); added to every status.
    pub fn hardware_error(&self) -> StatusError {
        self.hardware_error
    }

    /// Sets the plant's error flags.
    pub fn set_hardware_error(&mut self, error: StatusError) {
        self.hardware_error = error;
    }

    /// The error bits a status packet carries from the servo's state:
    /// voltage outside the limits, temperature above its limit, and the plant's.
    pub fn state_error(&self) -> StatusError {
        let mut e = self.hardware_error;
        if self.kind == DeviceKind::Imu {
            // No voltage or temperature registers to judge.
            return e;
        }
        let v = self.get(&registers::PRESENT_VOLTAGE);
        if v < self.get(&registers::MIN_VOLTAGE_LIMIT)
            || v > self.get(&registers::MAX_VOLTAGE_LIMIT)
        {
            e |= StatusError::INPUT_VOLTAGE;
        }
        if self.get(&registers::PRESENT_TEMPERATURE) > self.get(&registers::TEMPERATURE_LIMIT) {
            e |= StatusError::OVERHEATING;
        }
        e
    }

    /// Applies a host WRITE of `data` at `address` with the servo's rules,
    /// all or nothing, and returns the error bits for the reply.
    pub fn host_write(&mut self, address: u8, data: &[u8]) -> StatusError {
        let start = usize::from(address);
        let end = start + data.len();
        if data.is_empty() || end > TABLE_LEN {
            return StatusError::RANGE;
        }
        let mut next = *self;
        next.bytes[start..end].copy_from_slice(data);
        if self.kind == DeviceKind::Imu {
            // Only the common set-up registers are writable; there is no Lock.
            for a in start..end {
                let Some(reg) = crate::imu::containing(a as u8) else {
                    return StatusError::RANGE;
                };
                if !reg.is_writable() || reg.check_range(next.get(reg)).is_err() {
                    return StatusError::RANGE;
                }
            }
            *self = next;
            return StatusError::empty();
        }
        let locked = self.get(&registers::LOCK) != 0;
        for a in start..end {
            // Fits: a < TABLE_LEN = 50.
            let Some(reg) = registers::containing(a as u8) else {
                return StatusError::RANGE;
            };
            if !reg.is_writable() || (locked && reg.area == Area::Eeprom) {
                return StatusError::RANGE;
            }
            if reg.check_range(next.get(reg)).is_err() {
                return StatusError::RANGE;
            }
        }
        // Lock "locks the EEPROM until power-cycle": it cannot be cleared.
        if locked && next.get(&registers::LOCK) == 0 {
            return StatusError::RANGE;
        }
        let goal_at = usize::from(registers::GOAL_POSITION.address);
        let touches_goal = start < goal_at + 2 && end > goal_at;
        if touches_goal && !next.wheel_mode() {
            let goal = next.get(&registers::GOAL_POSITION);
            let cw = next.get(&registers::CW_ANGLE_LIMIT);
            let ccw = next.get(&registers::CCW_ANGLE_LIMIT);
            if goal < cw || goal > ccw {
                return StatusError::ANGLE_LIMIT;
            }
        }
        if touches_goal {
            // The AX-12A turns its torque on when it is given a goal.
            next.set(&registers::TORQUE_ENABLE, 1);
        }
        *self = next;
        StatusError::empty()
    }
}

/// The motion model behind a [`VirtualBus`].
///
/// `advance` reads each table's commands (Goal Position, Moving Speed, Torque
/// Enable, Torque Limit, …) and writes its present values (Present Position,
/// Speed, Load, Moving, and optionally voltage, temperature and
/// [`ControlTable::set_hardware_error`]). Tables are in the order the bus was
/// built with, whatever their IDs are now.
pub trait ServoPlant {
    /// Moves the servos `dt` forward.
    fn advance(&mut self, servos: &mut [ControlTable], dt: Duration);
}

/// Moves each servo straight toward its goal at its Moving Speed (0 = the
/// top speed, as on the servo), only while torque is on. No load, no inertia.
#[derive(Clone, Debug)]
pub struct LinearPlant<const N: usize> {
    /// Sub-tick positions, so small steps still add up.
    positions: [Option<f32>; N],
}

impl<const N: usize> Default for LinearPlant<N> {
    fn default() -> Self {
        LinearPlant {
            positions: [None; N],
        }
    }
}

impl<const N: usize> LinearPlant<N> {
    /// Ticks per second for one Moving Speed unit: 0.111 rpm × 360°/60 s ÷ (300°/1024).
    pub const TICKS_PER_SECOND_PER_UNIT: f32 = 0.111 * 6.0 * 1024.0 / 300.0;
}

impl<const N: usize> ServoPlant for LinearPlant<N> {
    fn advance(&mut self, servos: &mut [ControlTable], dt: Duration) {
        for (table, slot) in servos.iter_mut().zip(self.positions.iter_mut()) {
            if table.kind() != DeviceKind::Ax12 {
                continue;
            }
            let present = f32::from(table.get(&registers::PRESENT_POSITION));
            // A host cannot write Present Position, so a mismatch means a
            // RESET or a plant swap; follow the table then.
            let mut pos = match *slot {
                Some(p) if registers::abs(p - present) < 1.0 => p,
                _ => present,
            };
            let goal = f32::from(table.get(&registers::GOAL_POSITION));
            let units = match table.get(&registers::MOVING_SPEED) & 0x3FF {
                0 => 1023,
                u => u,
            };
            let mut speed_raw = 0u16;
            if table.torque_enabled() && !table.wheel_mode() {
                let step = f32::from(units) * Self::TICKS_PER_SECOND_PER_UNIT * dt.as_secs_f32();
                let delta = goal - pos;
                if registers::abs(delta) <= step {
                    pos = goal;
                } else {
                    pos += if delta < 0.0 { -step } else { step };
                    speed_raw = if delta < 0.0 { units | 0x400 } else { units };
                }
            }
            *slot = Some(pos);
            table.set(&registers::PRESENT_POSITION, (pos + 0.5) as u16);
            table.set(&registers::PRESENT_SPEED, speed_raw);
            table.set(&registers::PRESENT_LOAD, 0);
            table.set(&registers::MOVING, u16::from(speed_raw != 0));
        }
    }
}

/// Faults the virtual bus injects into its replies, from a seeded generator
/// so a run can be repeated.
#[derive(Clone, Copy, PartialEq, Debug, Default)]
pub struct Faults {
    /// Seed of the fault generator.
    pub seed: u64,
    /// Chance that a whole reply is not sent.
    pub drop_reply: f32,
    /// Chance that one byte of a reply is left out.
    pub drop_byte: f32,
    /// Chance that one bit of one byte of a reply is flipped.
    pub corrupt_byte: f32,
}

/// Why a virtual bus cannot be built.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum VirtualBusError {
    /// More servos than the bus's capacity `N`.
    TooMany,
    /// An ID above 253.
    InvalidId(u8),
    /// The same ID twice.
    Duplicate(u8),
}

impl fmt::Display for VirtualBusError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            VirtualBusError::TooMany => f.write_str("more servos than the virtual bus holds"),
            VirtualBusError::InvalidId(id) => write!(f, "{id} is not a servo ID (0-253)"),
            VirtualBusError::Duplicate(id) => write!(f, "servo ID {id} given twice"),
        }
    }
}

impl core::error::Error for VirtualBusError {}

#[derive(Clone, Debug, Default)]
struct Pending {
    address: u8,
    data: heapless::Vec<u8, TABLE_LEN>,
}

#[derive(Clone, Debug, Default)]
struct Extra {
    registered: Option<Pending>,
    silent: bool,
}

/// Bytes of replies the bus holds for reading.
pub const REPLY_CAPACITY: usize = 2048;

/// A bus of up to `N` virtual AX-12As behind plant `P`.
pub struct VirtualBus<P, const N: usize> {
    tables: heapless::Vec<ControlTable, N>,
    extra: heapless::Vec<Extra, N>,
    plant: P,
    decoder: Decoder,
    out: heapless::Deque<u8, REPLY_CAPACITY>,
    /// Bytes at the front of `out` that may be read now.
    released: usize,
    /// The rest of `out`, in order: when each piece may be read, and its size.
    held: heapless::Deque<(Instant, usize), 64>,
    timed: bool,
    now: Instant,
    faults: Faults,
    rng: SeededRng,
    echo: bool,
    requests: u64,
    line_baud: Option<u32>,
}

impl<const N: usize> VirtualBus<LinearPlant<N>, N> {
    /// Servos with these IDs on a [`LinearPlant`].
    pub fn with_linear_plant(ids: &[u8]) -> Result<Self, VirtualBusError> {
        VirtualBus::new(ids, LinearPlant::default())
    }
}

impl<P: ServoPlant, const N: usize> VirtualBus<P, N> {
    /// Servos with these IDs, at factory defaults, moved by `plant`.
    pub fn new(ids: &[u8], plant: P) -> Result<Self, VirtualBusError> {
        let mut tables = heapless::Vec::new();
        let mut extra = heapless::Vec::new();
        for (i, &id) in ids.iter().enumerate() {
            if id > Id::MAX_SERVO {
                return Err(VirtualBusError::InvalidId(id));
            }
            if ids[..i].contains(&id) {
                return Err(VirtualBusError::Duplicate(id));
            }
            tables
                .push(ControlTable::factory(id))
                .map_err(|_| VirtualBusError::TooMany)?;
            extra
                .push(Extra::default())
                .map_err(|_| VirtualBusError::TooMany)?;
        }
        Ok(VirtualBus {
            tables,
            extra,
            plant,
            decoder: Decoder::new(),
            out: heapless::Deque::new(),
            released: 0,
            held: heapless::Deque::new(),
            timed: false,
            now: Instant::ZERO,
            faults: Faults::default(),
            rng: SeededRng::new(0),
            echo: false,
            requests: 0,
            line_baud: None,
        })
    }

    /// Adds a bus IMU ([`crate::imu`]) with this ID, after the servos. Its data
    /// registers are the plant's to fill ([`ControlTable::set_imu_reading`]); a plant
    /// that moves servos leaves them alone.
    pub fn add_imu(&mut self, id: u8) -> Result<(), VirtualBusError> {
        if id > Id::MAX_SERVO {
            return Err(VirtualBusError::InvalidId(id));
        }
        if self.index_of(id).is_some() {
            return Err(VirtualBusError::Duplicate(id));
        }
        self.tables
            .push(ControlTable::imu(id))
            .map_err(|_| VirtualBusError::TooMany)?;
        self.extra
            .push(Extra::default())
            .map_err(|_| VirtualBusError::TooMany)?;
        Ok(())
    }

    /// Sets the fault injection and reseeds its generator.
    pub fn set_faults(&mut self, faults: Faults) {
        self.faults = faults;
        self.rng = SeededRng::new(faults.seed);
    }

    /// Repeats every byte written, as a single-wire half-duplex adapter does.
    pub fn set_echo(&mut self, echo: bool) {
        self.echo = echo;
    }

    /// Makes the servo with ID `id` deaf and mute, as if unplugged. Returns
    /// whether there is such a servo.
    pub fn set_silent(&mut self, id: u8, silent: bool) -> bool {
        match self.index_of(id) {
            Some(i) => {
                self.extra[i].silent = silent;
                true
            }
            None => false,
        }
    }

    /// Tells the bus the host's line rate. A servo only hears packets when its
    /// Baud Rate (4) register gives a rate within 3 % of it (UARTs tolerate
    /// a few percent; the AX-12A's 115 200 setting is really 117 647, +2.1 %).
    /// `None`, the default, lets every servo hear everything.
    pub fn set_line_baud(&mut self, bps: Option<u32>) {
        self.line_baud = bps;
    }

    /// With timing on, a reply can be read only once the servo's Return Delay
    /// Time (register 5, 2 µs a unit) and, if the line rate is known, the
    /// reply's own wire time have passed on the [`advance_to`](Self::advance_to)
    /// clock. Off by default: replies are ready at once.
    pub fn set_reply_timing(&mut self, on: bool) {
        self.timed = on;
        self.release();
    }

    /// When the next held reply becomes readable, if one is waiting.
    pub fn next_release(&self) -> Option<Instant> {
        self.held.front().map(|&(at, _)| at)
    }

    /// The current time.
    pub fn now(&self) -> Instant {
        self.now
    }

    /// Moves time to `now`, stepping the plant. Earlier times are ignored.
    pub fn advance_to(&mut self, now: Instant) {
        if now > self.now {
            let dt = now - self.now;
            self.now = now;
            self.plant.advance(&mut self.tables, dt);
        }
        self.release();
    }

    /// Queues bytes to be readable from `ready_at`.
    fn push_out(&mut self, bytes: &[u8], ready_at: Instant) {
        let mut n = 0;
        for &b in bytes {
            // A full queue loses bytes, as an overrun UART would.
            if self.out.push_back(b).is_ok() {
                n += 1;
            }
        }
        if n > 0 && self.held.push_back((ready_at, n)).is_err() {
            // Too many pieces in flight: release this one at once rather than lose it.
            self.released += n;
        }
        self.release();
    }

    fn release(&mut self) {
        while let Some(&(at, n)) = self.held.front() {
            if self.timed && at > self.now {
                break;
            }
            self.released += n;
            self.held.pop_front();
        }
    }

    /// The control table of the servo that has ID `id`.
    pub fn servo(&self, id: u8) -> Option<&ControlTable> {
        self.index_of(id).map(|i| &self.tables[i])
    }

    /// The control table of the servo that has ID `id`, to change behind the host's back.
    pub fn servo_mut(&mut self, id: u8) -> Option<&mut ControlTable> {
        self.index_of(id).map(|i| &mut self.tables[i])
    }

    /// Every servo's table, in construction order.
    pub fn tables(&self) -> &[ControlTable] {
        &self.tables
    }

    /// The plant.
    pub fn plant_mut(&mut self) -> &mut P {
        &mut self.plant
    }

    /// Well-formed instruction packets received so far.
    pub fn requests(&self) -> u64 {
        self.requests
    }

    /// Bytes of replies queued, readable now or later.
    pub fn pending_reply_bytes(&self) -> usize {
        self.out.len()
    }

    /// Takes instruction bytes off the line, in any chunking, and queues the replies.
    pub fn receive(&mut self, mut bytes: &[u8]) {
        if self.echo {
            self.push_out(bytes, self.now);
        }
        loop {
            let (used, event) = self.decoder.feed(bytes);
            bytes = &bytes[used..];
            let mut frame = [0u8; MAX_PACKET_LEN];
            let result = match event {
                None => break,
                Some(Ok(packet)) => {
                    let n = packet.total_len();
                    frame[..n].copy_from_slice(packet.as_bytes());
                    Ok(n)
                }
                Some(Err(e)) => Err(e),
            };
            match result {
                Ok(n) => self.handle_frame(&frame[..n]),
                Err(DecodeError::Checksum { id, .. }) => self.handle_bad_checksum(id),
                Err(DecodeError::Length { .. }) => {}
            }
        }
    }

    /// Takes the next reply bytes; returns how many were copied.
    pub fn transmit(&mut self, buf: &mut [u8]) -> usize {
        let mut n = 0;
        while n < buf.len() && self.released > 0 {
            self.released -= 1;
            match self.out.pop_front() {
                Some(b) => {
                    buf[n] = b;
                    n += 1;
                }
                None => break,
            }
        }
        n
    }

    fn index_of(&self, id: u8) -> Option<usize> {
        self.tables.iter().position(|t| t.id() == id)
    }

    fn awake_index_of(&self, id: u8) -> Option<usize> {
        self.index_of(id).filter(|&i| self.hears(i))
    }

    /// Whether servo `i` is powered and listening at the line's rate.
    fn hears(&self, i: usize) -> bool {
        if self.extra[i].silent {
            return false;
        }
        let Some(line) = self.line_baud else {
            return true;
        };
        let own = registers::baud_from_register(self.tables[i].get(&registers::BAUD_RATE) as u8);
        u64::from(own.abs_diff(line)) * 100 <= u64::from(line) * 3
    }

    fn handle_bad_checksum(&mut self, id: u8) {
        // The servo the packet named answers "Checksum Error", if it answers writes.
        if let Some(i) = self.awake_index_of(id) {
            if self.level(i) == 2 {
                self.reply(i, StatusError::CHECKSUM, &[]);
            }
        }
    }

    fn level(&self, i: usize) -> u16 {
        self.tables[i].get(&registers::STATUS_RETURN_LEVEL)
    }

    fn handle_frame(&mut self, frame: &[u8]) {
        let packet = crate::packet::Packet::new_unchecked(frame);
        let repr = match InstructionRepr::parse(&packet) {
            Ok(r) => r,
            Err(ParseError::Malformed { .. }) => {
                if let Some(i) = self.awake_index_of(packet.id()) {
                    self.reply(i, StatusError::INSTRUCTION, &[]);
                }
                return;
            }
            Err(ParseError::Frame(_)) => return,
        };
        self.requests += 1;
        if repr.id.is_broadcast() {
            for i in 0..self.tables.len() {
                if self.hears(i) {
                    self.execute(i, repr.instruction);
                }
            }
            return;
        }
        let Some(i) = self.awake_index_of(repr.id.raw()) else {
            return;
        };
        let id_before = self.tables[i].id();
        let level = self.level(i);
        let (error, reply) = match repr.instruction {
            // "ID should be transmitted as Broadcasting ID."
            Instruction::SyncWrite(_) => (StatusError::INSTRUCTION, heapless::Vec::new()),
            instruction => self.execute(i, instruction),
        };
        let answers = match repr.instruction {
            Instruction::Ping => true,
            Instruction::Read { .. } => level >= 1,
            _ => level >= 2,
        };
        if answers {
            self.reply_as(i, id_before, error, reply.as_slice());
        }
    }

    /// Runs an instruction on servo `i`; returns the error bits and any data.
    fn execute(
        &mut self,
        i: usize,
        instruction: Instruction<'_>,
    ) -> (StatusError, heapless::Vec<u8, TABLE_LEN>) {
        let mut data = heapless::Vec::new();
        let table = &mut self.tables[i];
        let error = match instruction {
            Instruction::Ping => StatusError::empty(),
            Instruction::Read { address, count } => {
                let start = usize::from(address);
                let end = start + usize::from(count);
                if count == 0 || end > TABLE_LEN {
                    StatusError::RANGE
                } else {
                    // Fits: end - start <= TABLE_LEN.
                    let _ = data.extend_from_slice(&table.bytes[start..end]);
                    StatusError::empty()
                }
            }
            Instruction::Write { address, data } => table.host_write(address, data),
            Instruction::RegWrite {
                address,
                data: bytes,
            } => {
                // Checked now, so the error reaches the host; applied on ACTION.
                let mut trial = *table;
                let e = trial.host_write(address, bytes);
                if e.is_empty() {
                    let mut pending = Pending {
                        address,
                        data: heapless::Vec::new(),
                    };
                    // Fits: host_write accepted it, so it is inside the table.
                    let _ = pending.data.extend_from_slice(bytes);
                    self.extra[i].registered = Some(pending);
                    table.set(&registers::REGISTERED, 1);
                }
                e
            }
            Instruction::Action => match self.extra[i].registered.take() {
                Some(p) => {
                    let e = table.host_write(p.address, &p.data);
                    table.set(&registers::REGISTERED, 0);
                    e
                }
                None => StatusError::INSTRUCTION,
            },
            Instruction::Reset => {
                // The reply still comes from the old ID (see handle_frame).
                *table = match table.kind {
                    DeviceKind::Ax12 => ControlTable::factory(1),
                    DeviceKind::Imu => ControlTable::imu(crate::imu::DEFAULT_ID),
                };
                self.extra[i].registered = None;
                StatusError::empty()
            }
            Instruction::SyncWrite(sync) => {
                // Reached only by broadcast (see handle_frame); the first block
                // with this servo's ID is its.
                let mine = table.id();
                match sync.entries().find(|&(id, _)| id == mine) {
                    Some((_, bytes)) => table.host_write(sync.address(), bytes),
                    None => StatusError::empty(),
                }
            }
            Instruction::BulkRead(_) | Instruction::Unknown { .. } => StatusError::INSTRUCTION,
        };
        (error | self.tables[i].state_error(), data)
    }

    fn reply(&mut self, i: usize, error: StatusError, params: &[u8]) {
        let id = self.tables[i].id();
        self.reply_as(i, id, error, params);
    }

    fn reply_as(&mut self, i: usize, id: u8, error: StatusError, params: &[u8]) {
        let Ok(id) = Id::new(id) else { return };
        let mut buf = [0u8; MAX_PACKET_LEN];
        let Some(mut n) = (StatusRepr { id, error, params }).emit(&mut buf) else {
            return;
        };
        if self.rng.chance(self.faults.drop_reply) {
            return;
        }
        if self.rng.chance(self.faults.drop_byte) {
            let at = self.rng.below(n);
            buf.copy_within(at + 1..n, at);
            n -= 1;
        }
        if self.rng.chance(self.faults.corrupt_byte) {
            let at = self.rng.below(n);
            let bit = self.rng.below(8);
            buf[at] ^= 1 << bit;
        }
        let delay =
            Duration::from_micros(2 * u64::from(self.tables[i].get(&registers::RETURN_DELAY_TIME)));
        let wire = match self.line_baud {
            Some(bps) if bps > 0 => {
                Duration::from_micros((n as u64 * 10 * 1_000_000).div_ceil(u64::from(bps)))
            }
            _ => Duration::ZERO,
        };
        let ready_at = self.now + delay + wire;
        self.push_out(&buf[..n], ready_at);
    }
}

impl<P, const N: usize> embedded_io::ErrorType for VirtualBus<P, N> {
    type Error = Infallible;
}

impl<P: ServoPlant, const N: usize> embedded_io::Write for VirtualBus<P, N> {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Infallible> {
        self.receive(buf);
        Ok(buf.len())
    }

    fn flush(&mut self) -> Result<(), Infallible> {
        Ok(())
    }
}

impl<P: ServoPlant, const N: usize> embedded_io::Read for VirtualBus<P, N> {
    /// Returns 0 when no reply is waiting, rather than blocking: nothing
    /// more will arrive until the host writes again.
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Infallible> {
        Ok(self.transmit(buf))
    }
}

impl<P: ServoPlant, const N: usize> embedded_io::ReadReady for VirtualBus<P, N> {
    fn read_ready(&mut self) -> Result<bool, Infallible> {
        Ok(self.released > 0)
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use std::vec::Vec;

    use super::*;
    use crate::instruction::{BulkRead, SyncWrite};
    use crate::packet::checksum;

    type Vb = VirtualBus<LinearPlant<4>, 4>;

    fn bus(ids: &[u8]) -> Vb {
        VirtualBus::with_linear_plant(ids).unwrap()
    }

    fn request(vb: &mut Vb, id: u8, instruction: Instruction<'_>) -> Vec<u8> {
        let mut buf = [0u8; MAX_PACKET_LEN];
        let n = InstructionRepr {
            id: Id::new(id).unwrap(),
            instruction,
        }
        .emit(&mut buf)
        .unwrap();
        vb.receive(&buf[..n]);
        let mut out = [0u8; REPLY_CAPACITY];
        let m = vb.transmit(&mut out);
        out[..m].to_vec()
    }

    fn error_of(reply: &[u8]) -> StatusError {
        assert!(reply.len() >= 6, "no reply: {reply:02X?}");
        StatusError::from_bits(reply[4])
    }

    const GOAL: u8 = 30;

    #[test]
    fn answers_the_manual_examples() {
        let mut vb = bus(&[1]);
        assert_eq!(
            request(&mut vb, 1, Instruction::Ping),
            [0xFF, 0xFF, 0x01, 0x02, 0x00, 0xFC]
        );
        // Present Temperature is 32 °C, as in the manual's READ example.
        let reply = request(
            &mut vb,
            1,
            Instruction::Read {
                address: 0x2B,
                count: 1,
            },
        );
        assert_eq!(reply, [0xFF, 0xFF, 0x01, 0x03, 0x00, 0x20, 0xDB]);
        let reply = request(
            &mut vb,
            1,
            Instruction::RegWrite {
                address: 0x1E,
                data: &[0xF4, 0x01],
            },
        );
        assert_eq!(reply, [0xFF, 0xFF, 0x01, 0x02, 0x00, 0xFC]);
        assert_eq!(request(&mut vb, 0xFE, Instruction::Action), [0u8; 0]);
        assert_eq!(vb.servo(1).unwrap().get(&registers::GOAL_POSITION), 500);
    }

    #[test]
    fn the_bus_imu_answers_ping_read_and_errors_like_a_servo() {
        use crate::imu::{self, ImuReading};
        let mut vb = bus(&[1, 2]);
        vb.add_imu(imu::DEFAULT_ID).unwrap();
        assert_eq!(vb.add_imu(2), Err(VirtualBusError::Duplicate(2)));
        assert_eq!(vb.add_imu(254), Err(VirtualBusError::InvalidId(254)));
        // PING: an empty status, as a servo's.
        assert_eq!(
            request(&mut vb, 100, Instruction::Ping),
            [0xFF, 0xFF, 100, 0x02, 0x00, 0xFF - 100 - 2]
        );
        // The model number says what it is.
        let reply = request(
            &mut vb,
            100,
            Instruction::Read {
                address: 0,
                count: 2,
            },
        );
        assert_eq!(&reply[5..7], &[0x50, 0x60]);
        let sample = ImuReading {
            gyro_sum: [-70_000, 3, 1 << 20],
            sample_count: 7,
            gyro_raw: [-131, 0, 1310],
            accel_raw: [12, -34, 16384],
        };
        vb.servo_mut(100).unwrap().set_imu_reading(&sample);
        // The servos' plant runs and leaves the IMU's registers alone.
        vb.advance_to(Instant::ZERO + Duration::from_millis(50));
        let reply = request(
            &mut vb,
            100,
            Instruction::Read {
                address: imu::DATA_ADDRESS,
                count: imu::DATA_LEN,
            },
        );
        assert_eq!(error_of(&reply), StatusError::empty());
        assert_eq!(ImuReading::parse(&reply[5..5 + 26]), Some(sample));
        // Its data is read only, and its table ends where a servo's does.
        let e = request(
            &mut vb,
            100,
            Instruction::Write {
                address: 38,
                data: &[0, 0],
            },
        );
        assert_eq!(error_of(&e), StatusError::RANGE);
        let e = request(
            &mut vb,
            100,
            Instruction::Read {
                address: 45,
                count: 6,
            },
        );
        assert_eq!(error_of(&e), StatusError::RANGE);
        // Nothing a servo has beyond the common registers: no Torque Enable to write.
        let e = request(
            &mut vb,
            100,
            Instruction::Write {
                address: 24,
                data: &[1],
            },
        );
        assert_eq!(error_of(&e), StatusError::RANGE);
        // Its ID is set like a servo's, and RESET brings it back to 100, still an IMU.
        let ok = request(
            &mut vb,
            100,
            Instruction::Write {
                address: 3,
                data: &[101],
            },
        );
        assert_eq!(error_of(&ok), StatusError::empty());
        assert!(request(&mut vb, 100, Instruction::Ping).is_empty());
        assert_eq!(request(&mut vb, 101, Instruction::Ping).len(), 6);
        request(&mut vb, 101, Instruction::Reset);
        let t = vb.servo(100).unwrap();
        assert_eq!(t.kind(), DeviceKind::Imu);
        assert_eq!(t.get(&imu::ACCEL_Z), 16384);
        // The servos next to it still work.
        assert_eq!(vb.servo(1).unwrap().kind(), DeviceKind::Ax12);
        assert_eq!(request(&mut vb, 1, Instruction::Ping).len(), 6);
    }

    #[test]
    fn factory_defaults() {
        let vb = bus(&[7]);
        let t = vb.servo(7).unwrap();
        assert_eq!(t.get(&registers::MODEL_NUMBER), 12);
        assert_eq!(t.get(&registers::RETURN_DELAY_TIME), 250);
        assert_eq!(t.get(&registers::CCW_ANGLE_LIMIT), 1023);
        assert_eq!(t.get(&registers::STATUS_RETURN_LEVEL), 2);
        assert_eq!(t.get(&registers::TORQUE_LIMIT), 1023);
        assert_eq!(t.get(&registers::ALARM_LED), 0x24);
        assert!(!t.torque_enabled());
        assert!(t.state_error().is_empty());
    }

    #[test]
    fn range_errors_leave_the_table_alone() {
        let mut vb = bus(&[1]);
        let before = *vb.servo(1).unwrap();
        for (address, data) in [
            (36u8, &[0u8, 0][..]),     // Present Position is read only
            (GOAL, &[0x00, 0x04][..]), // 1024 > 1023
            (16, &[3][..]),            // Status Return Level 0–2
            (48, &[0x10, 0x00][..]),   // Punch below 0x20
            (10, &[0][..]),            // reserved address
            (49, &[0, 0][..]),         // runs past the table
        ] {
            let reply = request(&mut vb, 1, Instruction::Write { address, data });
            assert_eq!(
                error_of(&reply),
                StatusError::RANGE,
                "write {address} {data:?}"
            );
        }
        assert_eq!(*vb.servo(1).unwrap(), before);
        let reply = request(
            &mut vb,
            1,
            Instruction::Read {
                address: 45,
                count: 10,
            },
        );
        assert_eq!(error_of(&reply), StatusError::RANGE);
    }

    #[test]
    fn angle_limit_error() {
        let mut vb = bus(&[1]);
        assert!(
            error_of(&request(
                &mut vb,
                1,
                Instruction::Write {
                    address: 8,
                    data: &[0x00, 0x02]
                }
            ))
            .is_empty()
        );
        let reply = request(
            &mut vb,
            1,
            Instruction::Write {
                address: GOAL,
                data: &[0x01, 0x02],
            },
        );
        assert_eq!(error_of(&reply), StatusError::ANGLE_LIMIT);
        assert_eq!(vb.servo(1).unwrap().get(&registers::GOAL_POSITION), 512);
        let reply = request(
            &mut vb,
            1,
            Instruction::Write {
                address: GOAL,
                data: &[0x00, 0x02],
            },
        );
        assert!(error_of(&reply).is_empty());
        // A goal turns the torque on.
        assert!(vb.servo(1).unwrap().torque_enabled());
    }

    #[test]
    fn lock_protects_eeprom_until_power_cycle() {
        let mut vb = bus(&[1]);
        assert!(
            error_of(&request(
                &mut vb,
                1,
                Instruction::Write {
                    address: 47,
                    data: &[1]
                }
            ))
            .is_empty()
        );
        assert_eq!(
            error_of(&request(
                &mut vb,
                1,
                Instruction::Write {
                    address: 5,
                    data: &[0]
                }
            )),
            StatusError::RANGE
        );
        assert_eq!(
            error_of(&request(
                &mut vb,
                1,
                Instruction::Write {
                    address: 47,
                    data: &[0]
                }
            )),
            StatusError::RANGE
        );
        // RAM stays writable.
        assert!(
            error_of(&request(
                &mut vb,
                1,
                Instruction::Write {
                    address: 25,
                    data: &[1]
                }
            ))
            .is_empty()
        );
    }

    #[test]
    fn status_return_level() {
        let mut vb = bus(&[1]);
        request(
            &mut vb,
            1,
            Instruction::Write {
                address: 16,
                data: &[1],
            },
        );
        assert_eq!(
            request(
                &mut vb,
                1,
                Instruction::Write {
                    address: 25,
                    data: &[1]
                }
            ),
            [0u8; 0]
        );
        assert_eq!(
            request(
                &mut vb,
                1,
                Instruction::Read {
                    address: 25,
                    count: 1
                }
            )
            .len(),
            7
        );
        request(
            &mut vb,
            1,
            Instruction::Write {
                address: 16,
                data: &[0],
            },
        );
        assert_eq!(
            request(
                &mut vb,
                1,
                Instruction::Read {
                    address: 25,
                    count: 1
                }
            ),
            [0u8; 0]
        );
        // "Even if Status Return Level(16) is 0, Dynamixel returns Status Packet all the time for Ping".
        assert_eq!(request(&mut vb, 1, Instruction::Ping).len(), 6);
    }

    #[test]
    fn broadcast_rules() {
        let mut vb = bus(&[1, 2]);
        assert_eq!(
            request(
                &mut vb,
                0xFE,
                Instruction::Write {
                    address: 25,
                    data: &[1]
                }
            ),
            [0u8; 0]
        );
        assert_eq!(vb.servo(1).unwrap().get(&registers::LED), 1);
        assert_eq!(vb.servo(2).unwrap().get(&registers::LED), 1);
        assert_eq!(request(&mut vb, 0xFE, Instruction::Ping), [0u8; 0]);
        let blocks = [1, 0x00, 0x01, 2, 0x00, 0x03];
        let sync = SyncWrite::new(GOAL, 2, &blocks).unwrap();
        assert_eq!(
            request(&mut vb, 0xFE, Instruction::SyncWrite(sync)),
            [0u8; 0]
        );
        assert_eq!(vb.servo(1).unwrap().get(&registers::GOAL_POSITION), 0x100);
        assert_eq!(vb.servo(2).unwrap().get(&registers::GOAL_POSITION), 0x300);
        // SYNC_WRITE addressed to one servo is refused.
        let mut params = [GOAL, 2, 0, 0, 0, 0, 0, 0];
        params[2..].copy_from_slice(&blocks);
        let mut buf = [0u8; 32];
        let n =
            crate::packet::emit_frame(&mut buf, 1, crate::instruction::code::SYNC_WRITE, &params)
                .unwrap();
        vb.receive(&buf[..n]);
        let mut out = [0u8; 16];
        let m = vb.transmit(&mut out);
        assert_eq!(error_of(&out[..m]), StatusError::INSTRUCTION);
    }

    #[test]
    fn instruction_errors() {
        let mut vb = bus(&[1]);
        assert_eq!(
            error_of(&request(&mut vb, 1, Instruction::Action)),
            StatusError::INSTRUCTION
        );
        let entries = [2, 1, 30];
        let bulk = InstructionRepr {
            id: Id::BROADCAST,
            instruction: Instruction::BulkRead(BulkRead::new(&entries).unwrap()),
        };
        let mut buf = [0u8; 32];
        let n = bulk.emit(&mut buf).unwrap();
        vb.receive(&buf[..n]);
        assert_eq!(
            vb.pending_reply_bytes(),
            0,
            "broadcast BULK_READ gets no answer from an AX"
        );
        assert_eq!(
            error_of(&request(
                &mut vb,
                1,
                Instruction::Unknown {
                    code: 0x08,
                    params: &[]
                }
            )),
            StatusError::INSTRUCTION
        );
    }

    #[test]
    fn bad_checksum_gets_checksum_error() {
        let mut vb = bus(&[1]);
        vb.receive(&[0xFF, 0xFF, 0x01, 0x02, 0x01, 0xFA]);
        let mut out = [0u8; 16];
        let n = vb.transmit(&mut out);
        assert_eq!(
            &out[..n],
            &[0xFF, 0xFF, 0x01, 0x02, 0x10, checksum(&[1, 2, 0x10])]
        );
    }

    #[test]
    fn factory_reset_returns_to_id_1() {
        let mut vb = bus(&[9]);
        request(
            &mut vb,
            9,
            Instruction::Write {
                address: 5,
                data: &[0],
            },
        );
        let reply = request(&mut vb, 9, Instruction::Reset);
        assert_eq!(reply[2], 9, "the reply comes from the old ID");
        assert!(vb.servo(9).is_none());
        assert_eq!(vb.servo(1).unwrap().get(&registers::RETURN_DELAY_TIME), 250);
    }

    #[test]
    fn id_change_replies_from_old_id() {
        let mut vb = bus(&[1]);
        let reply = request(
            &mut vb,
            1,
            Instruction::Write {
                address: 3,
                data: &[5],
            },
        );
        assert_eq!(reply[2], 1);
        assert!(vb.servo(5).is_some());
    }

    #[test]
    fn linear_plant_moves_toward_goal_at_moving_speed() {
        let mut vb = bus(&[1]);
        // Moving Speed 100 ≈ 227 ticks/s; goal 712 is 200 ticks away.
        request(
            &mut vb,
            1,
            Instruction::Write {
                address: GOAL,
                data: &[0xC8, 0x02, 100, 0],
            },
        );
        vb.advance_to(Instant::from_millis(500));
        let t = vb.servo(1).unwrap();
        let p = t.get(&registers::PRESENT_POSITION);
        assert_eq!(
            p,
            512 + (0.5 * 100.0 * LinearPlant::<4>::TICKS_PER_SECOND_PER_UNIT + 0.5) as u16
        );
        assert_eq!(t.get(&registers::MOVING), 1);
        assert_eq!(t.get(&registers::PRESENT_SPEED), 100);
        vb.advance_to(Instant::from_millis(1000));
        assert_eq!(vb.servo(1).unwrap().get(&registers::PRESENT_POSITION), 712);
        assert_eq!(vb.servo(1).unwrap().get(&registers::MOVING), 0);
        // Small steps add up to the same motion as one large one.
        let mut vb2 = bus(&[1]);
        request(
            &mut vb2,
            1,
            Instruction::Write {
                address: GOAL,
                data: &[0xC8, 0x02, 100, 0],
            },
        );
        for ms in 1..=500 {
            vb2.advance_to(Instant::from_millis(ms));
        }
        assert!(
            vb2.servo(1)
                .unwrap()
                .get(&registers::PRESENT_POSITION)
                .abs_diff(p)
                <= 1
        );
    }

    #[test]
    fn no_motion_without_torque() {
        let mut vb = bus(&[1]);
        request(
            &mut vb,
            1,
            Instruction::Write {
                address: GOAL,
                data: &[0x00, 0x03],
            },
        );
        request(
            &mut vb,
            1,
            Instruction::Write {
                address: 24,
                data: &[0],
            },
        );
        vb.advance_to(Instant::from_millis(1000));
        assert_eq!(vb.servo(1).unwrap().get(&registers::PRESENT_POSITION), 512);
    }

    #[test]
    fn echo_and_silence() {
        let mut vb = bus(&[1, 2]);
        vb.set_echo(true);
        let reply = request(&mut vb, 1, Instruction::Ping);
        assert_eq!(
            reply,
            [0xFF, 0xFF, 1, 2, 1, 0xFB, 0xFF, 0xFF, 1, 2, 0, 0xFC]
        );
        vb.set_echo(false);
        assert!(vb.set_silent(2, true));
        assert_eq!(request(&mut vb, 2, Instruction::Ping), [0u8; 0]);
        assert!(!vb.set_silent(3, true));
    }

    #[test]
    fn faults_are_seeded() {
        let run = |seed| {
            let mut vb = bus(&[1]);
            vb.set_faults(Faults {
                seed,
                drop_reply: 0.2,
                drop_byte: 0.2,
                corrupt_byte: 0.2,
            });
            (0..50)
                .map(|_| request(&mut vb, 1, Instruction::Ping))
                .collect::<Vec<_>>()
        };
        let a = run(7);
        assert_eq!(a, run(7));
        assert_ne!(a, run(8));
        let good = [0xFF, 0xFF, 0x01, 0x02, 0x00, 0xFC];
        assert!(a.iter().any(|r| r.is_empty()), "some replies dropped");
        assert!(a.iter().any(|r| r.len() == 5), "some replies lose a byte");
        assert!(
            a.iter().any(|r| r.len() == 6 && r[..] != good),
            "some replies corrupted"
        );
        assert!(a.iter().any(|r| r[..] == good), "some replies intact");
    }

    #[test]
    fn servos_hear_only_their_baud_rate() {
        let mut vb = bus(&[1, 2]);
        request(
            &mut vb,
            2,
            Instruction::Write {
                address: 4,
                data: &[34],
            },
        );
        vb.set_line_baud(Some(1_000_000));
        assert_eq!(request(&mut vb, 1, Instruction::Ping).len(), 6);
        assert_eq!(request(&mut vb, 2, Instruction::Ping), [0u8; 0]);
        vb.set_line_baud(Some(57_600));
        assert_eq!(request(&mut vb, 1, Instruction::Ping), [0u8; 0]);
        assert_eq!(request(&mut vb, 2, Instruction::Ping).len(), 6);
    }

    #[test]
    fn reply_timing_honours_return_delay() {
        let mut vb = bus(&[1]);
        vb.set_reply_timing(true);
        vb.set_line_baud(Some(1_000_000));
        let ping = [0xFF, 0xFF, 0x01, 0x02, 0x01, 0xFB];
        vb.receive(&ping);
        let mut out = [0u8; 16];
        assert_eq!(vb.transmit(&mut out), 0);
        // Factory Return Delay Time 250 × 2 µs, then 6 bytes at 10 µs each.
        assert_eq!(vb.next_release(), Some(Instant::from_micros(560)));
        vb.advance_to(Instant::from_micros(559));
        assert_eq!(vb.transmit(&mut out), 0);
        vb.advance_to(Instant::from_micros(560));
        assert_eq!(vb.transmit(&mut out), 6);
        // Return delay 0: only the wire time.
        request(
            &mut vb,
            1,
            Instruction::Write {
                address: 5,
                data: &[0],
            },
        );
        vb.advance_to(Instant::from_millis(10));
        vb.transmit(&mut out);
        vb.receive(&ping);
        assert_eq!(vb.next_release(), Some(Instant::from_micros(10_060)));
    }

    #[test]
    fn construction_errors() {
        assert_eq!(
            VirtualBus::<_, 2>::with_linear_plant(&[1, 2, 3]).err(),
            Some(VirtualBusError::TooMany)
        );
        assert_eq!(
            VirtualBus::<_, 2>::with_linear_plant(&[254]).err(),
            Some(VirtualBusError::InvalidId(254))
        );
        assert_eq!(
            VirtualBus::<_, 2>::with_linear_plant(&[3, 3]).err(),
            Some(VirtualBusError::Duplicate(3))
        );
    }
}
