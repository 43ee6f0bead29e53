//! The transaction layer: requests out, status packets back, over any
//! `embedded_io` byte link.
//!
//! The link must implement [`embedded_io::Read`], [`embedded_io::Write`] and
//! [`embedded_io::ReadReady`]: the bus only calls `read` once `read_ready`
//! says a byte is there, and checks its [`Clock`] in between, so a silent
//! servo costs one timeout and never a hang. An MCU UART HAL usually has all
//! three; on a PC use `SerialTransport` (feature `std`).

use core::fmt;
use core::time::Duration;

use embedded_io::{Read, ReadReady, Write};

use crate::decoder::{DecodeError, Decoder};
use crate::instruction::{self, EmitError, Instruction, InstructionRepr, code};
use crate::packet::{Id, MAX_PACKET_LEN, OVERHEAD};
use crate::registers::{
    self, LoadRaw, PositionTicks, Register, RegisterError, SpeedRaw, TemperatureRaw, VoltageRaw,
};
use crate::status::{StatusError, StatusRepr};
use crate::time::{Clock, Instant};

/// A link whose bit rate can be changed, for scanning over baud rates.
pub trait SetBaudRate: embedded_io::ErrorType {
    /// Switches the link to `bps` bits per second.
    fn set_baud_rate(&mut self, bps: u32) -> Result<(), Self::Error>;
}

/// Status Return Level (16): which instructions a servo answers.
///
/// "0: only PING answers. 1: PING and READ answer. 2 (default): every
/// instruction answers" (control table include `status_return_lv`). A
/// broadcast is never answered, "regardless of Status Return Level".
#[derive(Clone, Copy, PartialEq, Eq, Debug, Default)]
pub enum StatusReturnLevel {
    /// Only PING.
    PingOnly = 0,
    /// PING and READ.
    PingAndRead = 1,
    /// Every instruction (factory default).
    #[default]
    All = 2,
}

impl StatusReturnLevel {
    /// The register value's meaning, or `None` above 2.
    pub fn from_raw(raw: u8) -> Option<StatusReturnLevel> {
        match raw {
            0 => Some(StatusReturnLevel::PingOnly),
            1 => Some(StatusReturnLevel::PingAndRead),
            2 => Some(StatusReturnLevel::All),
            _ => None,
        }
    }

    /// Whether a servo at this level answers `instruction` sent to it alone.
    pub fn answers(self, instruction_code: u8) -> bool {
        match instruction_code {
            code::PING => true,
            code::READ => self != StatusReturnLevel::PingOnly,
            _ => self == StatusReturnLevel::All,
        }
    }
}

/// How the bus talks: line rate, how long to wait, whether to retry.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub struct Config {
    /// Line rate in bits per second (8N1, so 10 bits a byte). Default 1 Mbps.
    pub baud: u32,
    /// The servos' Return Delay Time. Default 500 µs, the factory 250 × 2 µs.
    pub return_delay: Duration,
    /// Added to every reply timeout for the host side: a USB adapter's
    /// latency timer adds up to 16 ms at its default (reference §4). Default 20 ms.
    pub margin: Duration,
    /// Extra attempts after a timeout or a corrupt, misaddressed or
    /// checksum-refused reply. Default 0.
    pub retries: u8,
    /// Drop our own transmitted bytes from the input first: single-wire
    /// half-duplex adapters hear themselves. Default off.
    pub echo: bool,
    /// The level assumed for servos not set with
    /// [`Bus::set_status_return_level`]. Default [`StatusReturnLevel::All`].
    pub status_return_level: StatusReturnLevel,
}

impl Default for Config {
    fn default() -> Config {
        Config {
            baud: 1_000_000,
            return_delay: Duration::from_micros(500),
            margin: Duration::from_millis(20),
            retries: 0,
            echo: false,
            status_return_level: StatusReturnLevel::All,
        }
    }
}

impl Config {
    /// Time on the wire for `bytes` at the configured rate, 10 bits a byte.
    pub fn wire_time(&self, bytes: usize) -> Duration {
        let baud = u64::from(self.baud.max(1));
        Duration::from_micros((bytes as u64 * 10 * 1_000_000).div_ceil(baud))
    }

    /// How long to wait for a reply of `rx_bytes` after sending `tx_bytes`:
    /// both transfers (the echo too, if on), the return delay and the margin.
    pub fn reply_timeout(&self, tx_bytes: usize, rx_bytes: usize) -> Duration {
        let echo = if self.echo { tx_bytes } else { 0 };
        self.wire_time(tx_bytes + echo + rx_bytes) + self.return_delay + self.margin
    }
}

/// A request the bus refuses before anything is sent.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Refusal {
    /// The write breaks the control table's rules.
    Register(RegisterError),
    /// The operation needs a single servo's ID, not broadcast: a broadcast is
    /// never answered.
    Broadcast,
    /// The AX-12A does not implement the instruction (BULK_READ; SYNC_READ is
    /// Protocol 2.0 only).
    Unsupported,
    /// A READ outside addresses 0–49, or of no bytes.
    ReadRange {
        /// First address.
        address: u8,
        /// Bytes asked for.
        count: usize,
    },
    /// The packet cannot be encoded.
    Emit(EmitError),
    /// Data was asked for that the servo will not send: a READ of a servo at
    /// Status Return Level 0, or of the broadcast ID.
    NoReply,
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Refusal::Register(e) => e.fmt(f),
            Refusal::Broadcast => {
                f.write_str("this request needs a single servo ID, not broadcast")
            }
            Refusal::Unsupported => f.write_str("the AX-12A does not implement this instruction"),
            Refusal::ReadRange { address, count } => {
                write!(
                    f,
                    "cannot read {count} bytes from address {address}: the table is 0-49"
                )
            }
            Refusal::Emit(e) => e.fmt(f),
            Refusal::NoReply => {
                f.write_str("the servo's Status Return Level means it will not answer this")
            }
        }
    }
}

/// Why a bus operation failed.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Error<E> {
    /// The link failed.
    Io(E),
    /// No complete reply before the deadline.
    Timeout {
        /// The servo that did not answer.
        id: Id,
    },
    /// The reply was damaged: bad checksum or LENGTH.
    Corrupt(DecodeError),
    /// A well-formed reply of the wrong size for the request.
    Malformed {
        /// The servo that answered.
        id: Id,
    },
    /// A reply from another servo than the one asked.
    WrongId {
        /// The servo asked.
        expected: Id,
        /// The ID in the reply.
        found: Id,
    },
    /// The servo answered with error bits set.
    Servo {
        /// The servo.
        id: Id,
        /// Its error flags.
        error: StatusError,
    },
    /// With echo removal on, our own bytes came back altered: another device
    /// talked at the same time on the half-duplex line, or the line is noisy.
    Echo {
        /// The servo addressed.
        id: Id,
    },
    /// Refused before sending.
    Refused(Refusal),
}

impl<E> Error<E> {
    /// Whether trying again may help.
    pub fn is_transient(&self) -> bool {
        match self {
            Error::Timeout { .. }
            | Error::Corrupt(_)
            | Error::Malformed { .. }
            | Error::WrongId { .. }
            | Error::Echo { .. } => true,
            Error::Servo { error, .. } => error.contains(StatusError::CHECKSUM),
            Error::Io(_) | Error::Refused(_) => false,
        }
    }
}

impl<E> From<Refusal> for Error<E> {
    fn from(r: Refusal) -> Error<E> {
        Error::Refused(r)
    }
}

impl<E> From<RegisterError> for Error<E> {
    fn from(r: RegisterError) -> Error<E> {
        Error::Refused(Refusal::Register(r))
    }
}

impl<E> From<EmitError> for Error<E> {
    fn from(r: EmitError) -> Error<E> {
        Error::Refused(Refusal::Emit(r))
    }
}

impl<E: fmt::Debug> fmt::Display for Error<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Io(e) => write!(f, "link error: {e:?}"),
            Error::Timeout { id } => write!(f, "no reply from servo {id}"),
            Error::Corrupt(e) => write!(f, "corrupt reply: {e}"),
            Error::Malformed { id } => write!(f, "reply from servo {id} has the wrong length"),
            Error::WrongId { expected, found } => {
                write!(f, "asked servo {expected}, servo {found} answered")
            }
            Error::Servo { id, error } => write!(f, "servo {id} reports error: {error}"),
            Error::Echo { id } => {
                write!(f, "the echo of the request to servo {id} came back altered")
            }
            Error::Refused(r) => write!(f, "request refused: {r}"),
        }
    }
}

impl<E: fmt::Debug> core::error::Error for Error<E> {}

/// One servo's present state, read in one READ of addresses 36–43.
#[derive(Clone, Copy, PartialEq, Eq, Debug, Default)]
pub struct ServoState {
    /// Present Position (36).
    pub position: PositionTicks,
    /// Present Speed (38).
    pub speed: SpeedRaw,
    /// Present Load (40).
    pub load: LoadRaw,
    /// Present Voltage (42).
    pub voltage: VoltageRaw,
    /// Present Temperature (43).
    pub temperature: TemperatureRaw,
}

impl ServoState {
    /// Bytes from Present Position (36) to Present Temperature (43).
    pub const LEN: u8 = 8;

    /// Reads the eight bytes from address 36.
    pub fn from_bytes(b: &[u8; 8]) -> ServoState {
        ServoState {
            position: PositionTicks(u16::from_le_bytes([b[0], b[1]])),
            speed: SpeedRaw(u16::from_le_bytes([b[2], b[3]])),
            load: LoadRaw(u16::from_le_bytes([b[4], b[5]])),
            voltage: VoltageRaw(b[6]),
            temperature: TemperatureRaw(b[7]),
        }
    }
}

/// The Protocol 1.0 master on a byte link `T`, timed by clock `C`.
///
/// ```
/// use core::time::Duration;
/// use servo_bus::{Bus, Config, Id, StepClock, registers, virtual_bus::VirtualBus};
///
/// // Three virtual AX-12As stand in for a serial port here.
/// let servos = VirtualBus::<_, 3>::with_linear_plant(&[1, 2, 3]).unwrap();
/// let mut bus = Bus::new(servos, StepClock::new(Duration::from_micros(50)), Config::default());
/// let id = Id::servo(2).unwrap();
/// bus.ping(id).unwrap();
/// bus.write_register(id, &registers::GOAL_POSITION, 700).unwrap();
/// assert_eq!(bus.read_register(id, &registers::GOAL_POSITION).unwrap(), 700);
/// // Writes are checked against the control table before anything is sent.
/// assert!(bus.write_register(id, &registers::PRESENT_POSITION, 1).is_err());
/// ```
pub struct Bus<T, C> {
    transport: T,
    clock: C,
    config: Config,
    decoder: Decoder,
    tx: [u8; MAX_PACKET_LEN],
    levels: [StatusReturnLevel; 254],
}

/// A register value checked against the control table (writable, in range) and encoded
/// little-endian: the bytes and how many of them the register takes.
fn checked_value(register: &Register, value: u16) -> Result<([u8; 2], usize), RegisterError> {
    register.check_write(value)?;
    let mut bytes = [0u8; 2];
    let n = register.encode(value, &mut bytes);
    Ok((bytes, n))
}

/// Most stale bytes thrown away before a request; a line that babbles more
/// than this gets its request sent anyway and its reply judged on arrival.
const MAX_STALE_BYTES: usize = 4 * MAX_PACKET_LEN;

impl<T, C> Bus<T, C>
where
    T: Read + Write + ReadReady,
    C: Clock,
{
    /// A bus on `transport`, timed by `clock`.
    pub fn new(transport: T, clock: C, config: Config) -> Bus<T, C> {
        Bus {
            transport,
            clock,
            config,
            decoder: Decoder::new(),
            tx: [0; MAX_PACKET_LEN],
            levels: [config.status_return_level; 254],
        }
    }

    /// The configuration.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// Changes the configuration. Per-servo status return levels are kept.
    pub fn set_config(&mut self, config: Config) {
        self.config = config;
    }

    /// The link.
    pub fn transport(&self) -> &T {
        &self.transport
    }

    /// The link, for changes the bus does not make.
    pub fn transport_mut(&mut self) -> &mut T {
        &mut self.transport
    }

    /// The clock.
    pub fn clock_mut(&mut self) -> &mut C {
        &mut self.clock
    }

    /// Gives back the link and the clock.
    pub fn into_parts(self) -> (T, C) {
        (self.transport, self.clock)
    }

    /// Tells the bus what Status Return Level a servo has, so it does not
    /// wait for replies that will not come. Writes of register 16 through the
    /// bus update this by themselves.
    pub fn set_status_return_level(&mut self, id: Id, level: StatusReturnLevel) {
        if id.is_broadcast() {
            self.levels = [level; 254];
        } else {
            self.levels[usize::from(id.raw())] = level;
        }
    }

    /// The Status Return Level the bus assumes for `id`.
    pub fn status_return_level(&self, id: Id) -> StatusReturnLevel {
        self.levels
            .get(usize::from(id.raw()))
            .copied()
            .unwrap_or(self.config.status_return_level)
    }

    /// PING one servo.
    pub fn ping(&mut self, id: Id) -> Result<(), Error<T::Error>> {
        single(id)?;
        self.request(id, Instruction::Ping, &mut [])
    }

    /// PINGs every ID in `ids` in turn (Protocol 1.0 has no broadcast ping)
    /// and calls `found` for each that answers, even with error bits set.
    /// Returns how many answered. Stops only on a link error.
    pub fn scan(
        &mut self,
        ids: impl IntoIterator<Item = Id>,
        mut found: impl FnMut(Id),
    ) -> Result<usize, Error<T::Error>> {
        let mut count = 0;
        for id in ids {
            if id.is_broadcast() {
                continue;
            }
            match self.ping(id) {
                Ok(()) | Err(Error::Servo { .. }) => {
                    count += 1;
                    found(id);
                }
                Err(Error::Io(e)) => return Err(Error::Io(e)),
                Err(_) => {}
            }
        }
        Ok(count)
    }

    /// [`scan`](Self::scan) at each rate in `bauds`, calling `found(baud, id)`.
    /// Leaves the link and the configuration at the last rate tried.
    pub fn scan_bauds<I>(
        &mut self,
        bauds: &[u32],
        ids: I,
        mut found: impl FnMut(u32, Id),
    ) -> Result<usize, Error<T::Error>>
    where
        T: SetBaudRate,
        I: IntoIterator<Item = Id> + Clone,
    {
        let mut count = 0;
        for &baud in bauds {
            self.transport.set_baud_rate(baud).map_err(Error::Io)?;
            self.config.baud = baud;
            count += self.scan(ids.clone(), |id| found(baud, id))?;
        }
        Ok(count)
    }

    /// READ `buf.len()` bytes from `address`.
    pub fn read(&mut self, id: Id, address: u8, buf: &mut [u8]) -> Result<(), Error<T::Error>> {
        single(id)?;
        let count = buf.len();
        if count == 0 || usize::from(address) + count > registers::TABLE_LEN {
            return Err(Refusal::ReadRange { address, count }.into());
        }
        // Fits: count <= TABLE_LEN.
        self.request(
            id,
            Instruction::Read {
                address,
                count: count as u8,
            },
            buf,
        )
    }

    /// READ a bus IMU's data block ([`crate::imu`]): sample count, gyro and
    /// accelerometer in one 14-byte READ.
    pub fn read_imu(&mut self, id: Id) -> Result<crate::imu::ImuReading, Error<T::Error>> {
        let mut buf = [0u8; crate::imu::DATA_LEN as usize];
        self.read(id, crate::imu::DATA_ADDRESS, &mut buf)?;
        // Fits: `read` filled exactly DATA_LEN bytes.
        Ok(crate::imu::ImuReading::parse(&buf).unwrap_or_default())
    }

    /// READ one register's value.
    pub fn read_register(&mut self, id: Id, register: &Register) -> Result<u16, Error<T::Error>> {
        register.check_shape()?;
        let mut buf = [0u8; 2];
        let buf = &mut buf[..usize::from(register.size)];
        self.read(id, register.address, buf)?;
        Ok(register.decode(register.address, buf).unwrap_or(0))
    }

    /// WRITE a register, after checking it is writable and `value` in range.
    /// A broadcast writes every servo and waits for nothing.
    pub fn write_register(
        &mut self,
        id: Id,
        register: &Register,
        value: u16,
    ) -> Result<(), Error<T::Error>> {
        let (bytes, n) = checked_value(register, value)?;
        self.write_bytes(id, register.address, &bytes[..n])
    }

    /// WRITE raw bytes from `address`; they must cover whole writable
    /// registers with values in range.
    pub fn write_bytes(&mut self, id: Id, address: u8, data: &[u8]) -> Result<(), Error<T::Error>> {
        registers::check_write_bytes(address, data)?;
        self.request(id, Instruction::Write { address, data }, &mut [])?;
        self.note_write(id, address, data);
        Ok(())
    }

    /// REG_WRITE a register: the servo holds it until [`action`](Self::action).
    pub fn reg_write_register(
        &mut self,
        id: Id,
        register: &Register,
        value: u16,
    ) -> Result<(), Error<T::Error>> {
        let (bytes, n) = checked_value(register, value)?;
        self.request(
            id,
            Instruction::RegWrite {
                address: register.address,
                data: &bytes[..n],
            },
            &mut [],
        )
    }

    /// ACTION: run the registered writes, usually with [`Id::BROADCAST`].
    pub fn action(&mut self, id: Id) -> Result<(), Error<T::Error>> {
        self.request(id, Instruction::Action, &mut [])
    }

    /// RESET a servo to factory defaults, EEPROM and ID included (the ID becomes 1).
    pub fn factory_reset(&mut self, id: Id) -> Result<(), Error<T::Error>> {
        self.request(id, Instruction::Reset, &mut [])?;
        let level = StatusReturnLevel::All;
        self.set_status_return_level(id, level);
        self.set_status_return_level(Id::new(1).unwrap_or(Id::BROADCAST), level);
        Ok(())
    }

    /// Sends any instruction the AX-12A implements and copies the reply's
    /// parameters into `reply`, whose length must be what the servo sends.
    pub fn transact(
        &mut self,
        id: Id,
        instruction: Instruction<'_>,
        reply: &mut [u8],
    ) -> Result<(), Error<T::Error>> {
        self.request(id, instruction, reply)
    }

    /// Turns torque on or off, for one servo or all with [`Id::BROADCAST`].
    pub fn set_torque(&mut self, id: Id, on: bool) -> Result<(), Error<T::Error>> {
        self.write_register(id, &registers::TORQUE_ENABLE, u16::from(on))
    }

    /// SYNC_WRITE one register to many servos in one packet; no servo answers.
    pub fn sync_write(
        &mut self,
        register: &Register,
        values: &[(Id, u16)],
    ) -> Result<(), Error<T::Error>> {
        for &(_, v) in values {
            register.check_write(v)?;
        }
        let size = usize::from(register.size);
        let entries = values.iter().map(|&(id, v)| (id, Le::new(&[v], size)));
        let len =
            instruction::emit_sync_write(&mut self.tx, register.address, register.size, entries)?;
        self.send(len)
    }

    /// SYNC_WRITE Goal Position (30) to many servos: 8 + 3N bytes, no reply.
    pub fn sync_write_goal_positions(
        &mut self,
        goals: &[(Id, PositionTicks)],
    ) -> Result<(), Error<T::Error>> {
        for &(_, p) in goals {
            registers::GOAL_POSITION.check_write(p.0)?;
        }
        let entries = goals.iter().map(|&(id, p)| (id, Le::new(&[p.0], 2)));
        let len = instruction::emit_sync_write(
            &mut self.tx,
            registers::GOAL_POSITION.address,
            2,
            entries,
        )?;
        self.send(len)
    }

    /// SYNC_WRITE Goal Position (30) and Moving Speed (32) together: 8 + 5N
    /// bytes, no reply. Each entry is `(id, goal, moving_speed)`.
    pub fn sync_write_positions_speeds(
        &mut self,
        entries: &[(Id, PositionTicks, u16)],
    ) -> Result<(), Error<T::Error>> {
        for &(_, p, s) in entries {
            registers::GOAL_POSITION.check_write(p.0)?;
            registers::MOVING_SPEED.check_write(s)?;
        }
        let blocks = entries
            .iter()
            .map(|&(id, p, s)| (id, Le::new(&[p.0, s], 4)));
        let len = instruction::emit_sync_write(
            &mut self.tx,
            registers::GOAL_POSITION.address,
            4,
            blocks,
        )?;
        self.send(len)
    }

    /// BULK_READ is refused: the AX-12A does not implement it (reference §1).
    pub fn bulk_read(&mut self, _entries: &[(Id, &Register)]) -> Result<(), Error<T::Error>> {
        Err(Refusal::Unsupported.into())
    }

    /// Reads position, speed, load, voltage and temperature of one servo in one READ.
    pub fn read_state(&mut self, id: Id) -> Result<ServoState, Error<T::Error>> {
        let mut b = [0u8; ServoState::LEN as usize];
        self.read(id, registers::PRESENT_POSITION.address, &mut b)?;
        Ok(ServoState::from_bytes(&b))
    }

    /// [`read_state`](Self::read_state) for each of `ids`, handing each result
    /// to `each` so one silent servo does not cost the others' values. Stops
    /// early only on a link error.
    pub fn read_states(
        &mut self,
        ids: &[Id],
        mut each: impl FnMut(Id, Result<ServoState, Error<T::Error>>),
    ) -> Result<(), Error<T::Error>> {
        for &id in ids {
            match self.read_state(id) {
                Err(Error::Io(e)) => return Err(Error::Io(e)),
                r => each(id, r),
            }
        }
        Ok(())
    }

    /// Keeps the per-servo Status Return Level in step with writes of register 16.
    fn note_write(&mut self, id: Id, address: u8, data: &[u8]) {
        let at = registers::STATUS_RETURN_LEVEL.address;
        if let Some(&raw) = at
            .checked_sub(address)
            .and_then(|i| data.get(usize::from(i)))
        {
            if let Some(level) = StatusReturnLevel::from_raw(raw) {
                self.set_status_return_level(id, level);
            }
        }
    }

    /// Encodes `instruction`, sends it, and if the servo will answer, waits for
    /// the answer and copies its parameters into `reply`. Retries transient
    /// failures `config.retries` times.
    fn request(
        &mut self,
        id: Id,
        instruction: Instruction<'_>,
        reply: &mut [u8],
    ) -> Result<(), Error<T::Error>> {
        if !instruction.supported_by_ax12a() {
            return Err(Refusal::Unsupported.into());
        }
        let repr = InstructionRepr { id, instruction };
        let len = repr.emit(&mut self.tx)?;
        let answers =
            !id.is_broadcast() && self.status_return_level(id).answers(instruction.code());
        if !answers && !reply.is_empty() {
            return Err(Refusal::NoReply.into());
        }
        let mut attempt = 0;
        loop {
            self.send(len)?;
            if !answers {
                return Ok(());
            }
            match self.receive(id, len, reply) {
                Err(e) if e.is_transient() && attempt < self.config.retries => attempt += 1,
                r => return r,
            }
        }
    }

    /// Drops stale input, then writes the first `len` bytes of `tx`.
    fn send(&mut self, len: usize) -> Result<(), Error<T::Error>> {
        let mut scratch = [0u8; 64];
        let mut dropped = 0;
        while dropped < MAX_STALE_BYTES && self.transport.read_ready().map_err(Error::Io)? {
            dropped += self.transport.read(&mut scratch).map_err(Error::Io)?.max(1);
        }
        self.transport
            .write_all(&self.tx[..len])
            .map_err(Error::Io)?;
        self.transport.flush().map_err(Error::Io)
    }

    /// Waits for the status packet of `id`, bounded by the reply timeout.
    fn receive(&mut self, id: Id, tx_len: usize, reply: &mut [u8]) -> Result<(), Error<T::Error>> {
        let timeout = self.config.reply_timeout(tx_len, OVERHEAD + reply.len());
        let deadline: Instant = self.clock.now() + timeout;
        self.decoder.reset();
        let mut echo_left = if self.config.echo { tx_len } else { 0 };
        let mut corrupt = None;
        let mut chunk = [0u8; 64];
        loop {
            if self.clock.now() >= deadline {
                return Err(corrupt.map_or(Error::Timeout { id }, Error::Corrupt));
            }
            if !self.transport.read_ready().map_err(Error::Io)? {
                continue;
            }
            let n = self.transport.read(&mut chunk).map_err(Error::Io)?;
            let mut data = &chunk[..n];
            let skip = echo_left.min(data.len());
            let echo_at = tx_len - echo_left;
            if data[..skip] != self.tx[echo_at..echo_at + skip] {
                return Err(Error::Echo { id });
            }
            echo_left -= skip;
            data = &data[skip..];
            loop {
                let (used, event) = self.decoder.feed(data);
                data = &data[used..];
                match event {
                    None => break,
                    Some(Err(e)) => corrupt = Some(e),
                    Some(Ok(packet)) => {
                        let status =
                            StatusRepr::parse(&packet).map_err(|_| Error::Malformed { id })?;
                        if status.id != id {
                            return Err(Error::WrongId {
                                expected: id,
                                found: status.id,
                            });
                        }
                        if !status.error.is_empty() {
                            return Err(Error::Servo {
                                id,
                                error: status.error,
                            });
                        }
                        if status.params.len() != reply.len() {
                            return Err(Error::Malformed { id });
                        }
                        reply.copy_from_slice(status.params);
                        return Ok(());
                    }
                }
            }
            // A damaged frame with nothing after it that could still be the
            // reply: give up now rather than at the deadline.
            if let Some(e) = corrupt {
                if self.decoder.is_idle() {
                    return Err(Error::Corrupt(e));
                }
            }
        }
    }
}

fn single(id: Id) -> Result<(), Refusal> {
    if id.is_broadcast() {
        Err(Refusal::Broadcast)
    } else {
        Ok(())
    }
}

/// Up to two 16-bit values as little-endian bytes, lent to the SYNC_WRITE encoder.
struct Le {
    bytes: [u8; 4],
    len: usize,
}

impl Le {
    fn new(values: &[u16], len: usize) -> Le {
        let mut bytes = [0u8; 4];
        for (i, v) in values.iter().take(2).enumerate() {
            bytes[2 * i..2 * i + 2].copy_from_slice(&v.to_le_bytes());
        }
        Le {
            bytes,
            len: len.min(4),
        }
    }
}

impl AsRef<[u8]> for Le {
    fn as_ref(&self) -> &[u8] {
        &self.bytes[..self.len]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::time::StepClock;
    use crate::virtual_bus::{Faults, LinearPlant, VirtualBus};

    type Vb = VirtualBus<LinearPlant<19>, 19>;

    fn id(raw: u8) -> Id {
        Id::servo(raw).unwrap()
    }

    fn bus_with(ids: &[u8], config: Config) -> Bus<Vb, StepClock> {
        let vb = VirtualBus::with_linear_plant(ids).unwrap();
        Bus::new(vb, StepClock::new(Duration::from_micros(100)), config)
    }

    fn bus(ids: &[u8]) -> Bus<Vb, StepClock> {
        bus_with(ids, Config::default())
    }

    /// A link that answers every write with the same canned bytes: a slice as test double.
    struct Canned(&'static [u8], usize);

    impl embedded_io::ErrorType for Canned {
        type Error = core::convert::Infallible;
    }
    impl Read for Canned {
        fn read(&mut self, buf: &mut [u8]) -> Result<usize, Self::Error> {
            let n = buf.len().min(self.0.len() - self.1);
            buf[..n].copy_from_slice(&self.0[self.1..self.1 + n]);
            self.1 += n;
            Ok(n)
        }
    }
    impl ReadReady for Canned {
        fn read_ready(&mut self) -> Result<bool, Self::Error> {
            Ok(self.1 < self.0.len())
        }
    }
    impl Write for Canned {
        fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
            self.1 = 0;
            Ok(buf.len())
        }
        fn flush(&mut self) -> Result<(), Self::Error> {
            Ok(())
        }
    }

    #[test]
    fn timeout_budget_follows_the_reference() {
        let c = Config {
            margin: Duration::ZERO,
            ..Config::default()
        };
        // 8 bytes out + 8 back at 1 Mbps = 160 µs, plus the 500 µs default delay.
        assert_eq!(c.reply_timeout(8, 8), Duration::from_micros(660));
        let echo = Config { echo: true, ..c };
        assert_eq!(echo.reply_timeout(8, 8), Duration::from_micros(740));
        let slow = Config { baud: 57_600, ..c };
        assert_eq!(slow.wire_time(1), Duration::from_micros(174));
        assert_eq!(c.wire_time(65), Duration::from_micros(650));
    }

    #[test]
    fn scan_finds_exactly_the_servos() {
        let ids: heapless::Vec<u8, 19> = (1..=19).collect();
        let mut b = bus(&ids);
        b.transport_mut().set_silent(7, true);
        let mut found = heapless::Vec::<u8, 32>::new();
        let n = b
            .scan((0..=30).map(id), |i| found.push(i.raw()).unwrap())
            .unwrap();
        assert_eq!(n, 18);
        let expected: heapless::Vec<u8, 32> = (1..=19).filter(|&i| i != 7).collect();
        assert_eq!(found, expected);
    }

    #[test]
    fn sync_write_19_goals_then_read_back() {
        let ids: heapless::Vec<u8, 19> = (1..=19).collect();
        let mut b = bus(&ids);
        let goals: heapless::Vec<(Id, PositionTicks), 19> = ids
            .iter()
            .map(|&i| (id(i), PositionTicks(300 + 20 * u16::from(i))))
            .collect();
        b.sync_write_goal_positions(&goals).unwrap();
        assert_eq!(b.transport().requests(), 1);
        for &(i, p) in &goals {
            assert_eq!(b.read_register(i, &registers::GOAL_POSITION).unwrap(), p.0);
        }
        let with_speed: heapless::Vec<(Id, PositionTicks, u16), 19> = goals
            .iter()
            .map(|&(i, p)| (i, PositionTicks(1023 - p.0), 200))
            .collect();
        b.sync_write_positions_speeds(&with_speed).unwrap();
        assert_eq!(
            b.read_register(id(5), &registers::MOVING_SPEED).unwrap(),
            200
        );
        assert_eq!(
            b.read_register(id(5), &registers::GOAL_POSITION).unwrap(),
            1023 - 400
        );
    }

    #[test]
    fn motion_and_state() {
        let mut b = bus(&[1, 2]);
        b.write_register(id(1), &registers::MOVING_SPEED, 1023)
            .unwrap();
        b.write_register(id(1), &registers::GOAL_POSITION, 1000)
            .unwrap();
        b.transport_mut().advance_to(Instant::from_millis(1000));
        let mut seen = 0;
        b.read_states(&[id(1), id(2), id(3)], |i, r| {
            seen += 1;
            match i.raw() {
                1 => assert_eq!(r.unwrap().position, PositionTicks(1000)),
                2 => {
                    let s = r.unwrap();
                    assert_eq!(s.position, PositionTicks(512));
                    assert_eq!(s.voltage.volts(), 12.0);
                    assert_eq!(s.temperature.celsius(), 32.0);
                }
                _ => assert!(matches!(r, Err(Error::Timeout { .. }))),
            }
        })
        .unwrap();
        assert_eq!(seen, 3);
    }

    #[test]
    fn refusals_send_nothing() {
        let mut b = bus(&[1]);
        assert_eq!(
            b.write_register(id(1), &registers::PRESENT_POSITION, 3),
            Err(Error::Refused(Refusal::Register(RegisterError::ReadOnly(
                "present_position"
            ))))
        );
        assert!(matches!(
            b.write_register(id(1), &registers::GOAL_POSITION, 2000),
            Err(Error::Refused(Refusal::Register(
                RegisterError::OutOfRange { .. }
            )))
        ));
        assert_eq!(
            b.ping(Id::BROADCAST),
            Err(Error::Refused(Refusal::Broadcast))
        );
        assert_eq!(
            b.read(id(1), 45, &mut [0; 6]),
            Err(Error::Refused(Refusal::ReadRange {
                address: 45,
                count: 6
            }))
        );
        assert_eq!(
            b.bulk_read(&[(id(1), &registers::GOAL_POSITION)]),
            Err(Error::Refused(Refusal::Unsupported))
        );
        assert!(
            b.sync_write_goal_positions(&[(id(1), PositionTicks(1024))])
                .is_err()
        );
        assert_eq!(b.transport().requests(), 0);
    }

    #[test]
    fn servo_error_bits_come_back_per_bit() {
        let mut b = bus(&[1]);
        b.write_register(id(1), &registers::CCW_ANGLE_LIMIT, 600)
            .unwrap();
        assert_eq!(
            b.write_register(id(1), &registers::GOAL_POSITION, 700),
            Err(Error::Servo {
                id: id(1),
                error: StatusError::ANGLE_LIMIT
            })
        );
        assert_eq!(
            b.action(id(1)),
            Err(Error::Servo {
                id: id(1),
                error: StatusError::INSTRUCTION
            })
        );
        b.transport_mut()
            .servo_mut(1)
            .unwrap()
            .set(&registers::PRESENT_TEMPERATURE, 80);
        assert_eq!(
            b.ping(id(1)),
            Err(Error::Servo {
                id: id(1),
                error: StatusError::OVERHEATING
            })
        );
    }

    #[test]
    fn reg_write_and_action() {
        let mut b = bus(&[1, 2]);
        b.reg_write_register(id(1), &registers::GOAL_POSITION, 100)
            .unwrap();
        b.reg_write_register(id(2), &registers::GOAL_POSITION, 900)
            .unwrap();
        assert_eq!(b.read_register(id(1), &registers::REGISTERED).unwrap(), 1);
        assert_eq!(
            b.read_register(id(1), &registers::GOAL_POSITION).unwrap(),
            512
        );
        b.action(Id::BROADCAST).unwrap();
        assert_eq!(
            b.read_register(id(1), &registers::GOAL_POSITION).unwrap(),
            100
        );
        assert_eq!(
            b.read_register(id(2), &registers::GOAL_POSITION).unwrap(),
            900
        );
        assert_eq!(b.read_register(id(2), &registers::REGISTERED).unwrap(), 0);
    }

    #[test]
    fn torque_on_off_broadcast() {
        let mut b = bus(&[1, 2]);
        b.set_torque(Id::BROADCAST, true).unwrap();
        assert_eq!(
            b.read_register(id(2), &registers::TORQUE_ENABLE).unwrap(),
            1
        );
        b.set_torque(id(2), false).unwrap();
        assert_eq!(
            b.read_register(id(2), &registers::TORQUE_ENABLE).unwrap(),
            0
        );
        assert_eq!(
            b.read_register(id(1), &registers::TORQUE_ENABLE).unwrap(),
            1
        );
    }

    #[test]
    fn status_return_level_is_honoured() {
        let mut b = bus(&[1]);
        b.write_register(id(1), &registers::STATUS_RETURN_LEVEL, 0)
            .unwrap();
        assert_eq!(b.status_return_level(id(1)), StatusReturnLevel::PingOnly);
        // No reply comes and none is waited for: a write returns at once.
        let before = b.clock_mut().now();
        b.write_register(id(1), &registers::LED, 1).unwrap();
        assert!(b.clock_mut().now() - before < Duration::from_millis(1));
        // A READ at level 0 would not be answered, so it is not sent.
        assert_eq!(
            b.read_register(id(1), &registers::LED),
            Err(Error::Refused(Refusal::NoReply))
        );
        b.set_status_return_level(id(1), StatusReturnLevel::PingAndRead);
        assert_eq!(
            b.read_register(id(1), &registers::LED),
            Err(Error::Timeout { id: id(1) })
        );
        b.ping(id(1)).unwrap();
        // Had the bus not known, it would have timed out on the write.
        b.set_status_return_level(id(1), StatusReturnLevel::All);
        assert_eq!(
            b.write_register(id(1), &registers::LED, 0),
            Err(Error::Timeout { id: id(1) })
        );
    }

    #[test]
    fn echo_is_removed() {
        let mut b = bus_with(
            &[1],
            Config {
                echo: true,
                ..Config::default()
            },
        );
        b.transport_mut().set_echo(true);
        b.ping(id(1)).unwrap();
        b.write_register(id(1), &registers::GOAL_POSITION, 800)
            .unwrap();
        assert_eq!(
            b.read_register(id(1), &registers::GOAL_POSITION).unwrap(),
            800
        );
        assert!(!b.transport_mut().read_ready().unwrap());
    }

    #[test]
    fn altered_echo_is_reported() {
        // The echo of PING 1 with one byte changed, then a good status.
        let mut b = Bus::new(
            Canned(
                &[
                    0xFF, 0xFF, 0x01, 0x02, 0x01, 0xFA, 0xFF, 0xFF, 0x01, 0x02, 0x00, 0xFC,
                ],
                0,
            ),
            StepClock::new(Duration::from_micros(10)),
            Config {
                echo: true,
                ..Config::default()
            },
        );
        assert_eq!(b.ping(id(1)), Err(Error::Echo { id: id(1) }));
        let mut b = Bus::new(
            Canned(
                &[
                    0xFF, 0xFF, 0x01, 0x02, 0x01, 0xFB, 0xFF, 0xFF, 0x01, 0x02, 0x00, 0xFC,
                ],
                0,
            ),
            StepClock::new(Duration::from_micros(10)),
            Config {
                echo: true,
                ..Config::default()
            },
        );
        assert_eq!(b.ping(id(1)), Ok(()));
    }

    #[test]
    fn faults_give_errors_and_retries_recover() {
        let mut b = bus(&[1]);
        b.transport_mut().set_faults(Faults {
            seed: 1,
            corrupt_byte: 1.0,
            ..Faults::default()
        });
        let e = b.ping(id(1)).unwrap_err();
        assert!(
            matches!(
                e,
                Error::Corrupt(_)
                    | Error::WrongId { .. }
                    | Error::Servo { .. }
                    | Error::Timeout { .. }
            ),
            "{e:?}"
        );
        b.transport_mut().set_faults(Faults {
            seed: 2,
            drop_reply: 1.0,
            ..Faults::default()
        });
        assert_eq!(b.ping(id(1)), Err(Error::Timeout { id: id(1) }));
        b.transport_mut().set_faults(Faults {
            seed: 3,
            drop_byte: 1.0,
            ..Faults::default()
        });
        assert!(b.ping(id(1)).is_err());

        // Half the replies lost: with 8 retries, 100 reads all succeed (seeded, so not flaky).
        let mut b = bus_with(
            &[1],
            Config {
                retries: 8,
                ..Config::default()
            },
        );
        b.transport_mut().set_faults(Faults {
            seed: 4,
            drop_reply: 0.3,
            corrupt_byte: 0.2,
            drop_byte: 0.0,
        });
        for _ in 0..100 {
            assert_eq!(b.read_register(id(1), &registers::MODEL_NUMBER), Ok(12));
        }
    }

    #[test]
    fn wrong_id_and_malformed_replies() {
        // The status of servo 2 where servo 1 was asked.
        let mut b = Bus::new(
            Canned(&[0xFF, 0xFF, 0x02, 0x02, 0x00, 0xFB], 0),
            StepClock::new(Duration::from_micros(10)),
            Config::default(),
        );
        assert_eq!(
            b.ping(id(1)),
            Err(Error::WrongId {
                expected: id(1),
                found: id(2)
            })
        );
        // One data byte where two were asked.
        let mut b = Bus::new(
            Canned(&[0xFF, 0xFF, 0x01, 0x03, 0x00, 0x20, 0xDB], 0),
            StepClock::new(Duration::from_micros(10)),
            Config::default(),
        );
        assert_eq!(
            b.read_register(id(1), &registers::GOAL_POSITION),
            Err(Error::Malformed { id: id(1) })
        );
        // A corrupt reply ends the wait at once.
        let mut b = Bus::new(
            Canned(&[0xFF, 0xFF, 0x01, 0x02, 0x00, 0xFD], 0),
            StepClock::new(Duration::from_micros(10)),
            Config::default(),
        );
        assert_eq!(
            b.ping(id(1)),
            Err(Error::Corrupt(DecodeError::Checksum {
                id: 1,
                expected: 0xFC,
                found: 0xFD
            }))
        );
        // Noise that looks like a header before the real reply is skipped.
        let mut b = Bus::new(
            Canned(
                &[
                    0x00, 0xFF, 0xFF, 0x01, 0x03, 0x13, 0xFF, 0xFF, 0x01, 0x02, 0x00, 0xFC,
                ],
                0,
            ),
            StepClock::new(Duration::from_micros(10)),
            Config::default(),
        );
        assert_eq!(b.ping(id(1)), Ok(()));
    }
}
