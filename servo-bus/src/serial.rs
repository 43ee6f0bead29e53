//! The PC side: a `serialport` port as an `embedded_io` link, and a clock.

use std::fmt;
use std::io;
use std::time::Duration;

use serialport::SerialPort;

use crate::bus::{Bus, Config, SetBaudRate};
use crate::time::{Clock, Instant};

/// How long [`SerialTransport`]'s `read_ready` blocks waiting for a byte
/// before it says "not ready", so the bus can look at its clock.
pub const DEFAULT_POLL: Duration = Duration::from_millis(1);

/// A serial port (USB2Dynamixel, U2D2, a pty) as an `embedded_io` link.
///
/// `read_ready` answers at once the first time it is asked. Asked again with
/// no I/O in between (the bus is waiting for a reply), it waits up to the poll
/// interval for a byte and keeps it. So the stale-input check before a request
/// costs nothing, and a wait for a reply neither spins nor overruns its deadline
/// by more than one poll interval.
pub struct SerialTransport {
    port: Box<dyn SerialPort>,
    buf: [u8; 256],
    start: usize,
    end: usize,
    poll: Duration,
    /// The last `read_ready` said no, and nothing happened since.
    was_idle: bool,
}

impl fmt::Debug for SerialTransport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("SerialTransport")
            .field("port", &self.port.name())
            .field("buffered", &(self.end - self.start))
            .finish()
    }
}

/// Why a port could not be opened, worded for the person at the keyboard.
#[derive(Debug)]
pub enum OpenError {
    /// The path does not exist.
    NotFound(String),
    /// The user may not open it.
    PermissionDenied(String),
    /// Another program holds it.
    Busy(String),
    /// Anything else the OS said.
    Other {
        /// The port.
        path: String,
        /// The OS's words.
        message: String,
    },
}

impl fmt::Display for OpenError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            OpenError::NotFound(p) => write!(
                f,
                "no such port {p}: is the adapter plugged in? (try `ls /dev/ttyUSB* /dev/ttyACM*`)"
            ),
            OpenError::PermissionDenied(p) => {
                write!(
                    f,
                    "permission denied opening {p}: add yourself to the `dialout` group (then log in again) or fix the udev rule"
                )
            }
            OpenError::Busy(p) => write!(f, "port {p} is in use by another program"),
            OpenError::Other { path, message } => write!(f, "cannot open {path}: {message}"),
        }
    }
}

impl std::error::Error for OpenError {}

impl SerialTransport {
    /// Opens `path` at `baud`, 8N1, exclusively.
    pub fn open(path: &str, baud: u32) -> Result<SerialTransport, OpenError> {
        if !std::path::Path::new(path).exists() {
            return Err(OpenError::NotFound(path.to_owned()));
        }
        let port = serialport::new(path, baud)
            .data_bits(serialport::DataBits::Eight)
            .parity(serialport::Parity::None)
            .stop_bits(serialport::StopBits::One)
            .flow_control(serialport::FlowControl::None)
            .timeout(DEFAULT_POLL)
            .open()
            .map_err(|e| match e.kind() {
                serialport::ErrorKind::Io(io::ErrorKind::NotFound) => {
                    OpenError::NotFound(path.to_owned())
                }
                serialport::ErrorKind::Io(io::ErrorKind::PermissionDenied) => {
                    OpenError::PermissionDenied(path.to_owned())
                }
                serialport::ErrorKind::NoDevice => OpenError::Busy(path.to_owned()),
                _ => OpenError::Other {
                    path: path.to_owned(),
                    message: e.description,
                },
            })?;
        Ok(SerialTransport::from_port(port))
    }

    /// Wraps a port opened elsewhere.
    pub fn from_port(port: Box<dyn SerialPort>) -> SerialTransport {
        SerialTransport {
            port,
            buf: [0; 256],
            start: 0,
            end: 0,
            poll: DEFAULT_POLL,
            was_idle: false,
        }
    }

    /// Changes how long `read_ready` waits for a byte.
    pub fn set_poll_interval(&mut self, poll: Duration) {
        self.poll = poll;
    }

    /// The port.
    pub fn port_mut(&mut self) -> &mut dyn SerialPort {
        self.port.as_mut()
    }

    /// Waits up to `timeout` for bytes and buffers them; `Ok(false)` if none came.
    fn fill(&mut self, timeout: Duration) -> io::Result<bool> {
        if self.start < self.end {
            return Ok(true);
        }
        self.port.set_timeout(timeout).map_err(io::Error::from)?;
        match self.port.read(&mut self.buf) {
            Ok(0) => Ok(false),
            Ok(n) => {
                self.start = 0;
                self.end = n;
                Ok(true)
            }
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::TimedOut
                        | io::ErrorKind::WouldBlock
                        | io::ErrorKind::Interrupted
                ) =>
            {
                Ok(false)
            }
            Err(e) => Err(e),
        }
    }
}

impl embedded_io::ErrorType for SerialTransport {
    type Error = io::Error;
}

impl embedded_io::ReadReady for SerialTransport {
    fn read_ready(&mut self) -> Result<bool, io::Error> {
        if self.start == self.end
            && !self.was_idle
            && self.port.bytes_to_read().map_err(io::Error::from)? == 0
        {
            self.was_idle = true;
            return Ok(false);
        }
        let ready = self.fill(self.poll)?;
        self.was_idle = !ready;
        Ok(ready)
    }
}

impl embedded_io::Read for SerialTransport {
    /// Blocks until at least one byte arrives, as `embedded_io` asks.
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, io::Error> {
        if buf.is_empty() {
            return Ok(0);
        }
        while !self.fill(Duration::from_millis(100))? {}
        let n = buf.len().min(self.end - self.start);
        buf[..n].copy_from_slice(&self.buf[self.start..self.start + n]);
        self.start += n;
        Ok(n)
    }
}

impl embedded_io::Write for SerialTransport {
    fn write(&mut self, buf: &[u8]) -> Result<usize, io::Error> {
        self.was_idle = false;
        io::Write::write(&mut self.port, buf)
    }

    fn flush(&mut self) -> Result<(), io::Error> {
        io::Write::flush(&mut self.port)
    }
}

impl SetBaudRate for SerialTransport {
    fn set_baud_rate(&mut self, bps: u32) -> Result<(), io::Error> {
        self.start = 0;
        self.end = 0;
        self.port.set_baud_rate(bps).map_err(io::Error::from)
    }
}

/// [`std::time::Instant`] as the bus clock, with its origin at creation.
#[derive(Clone, Copy, Debug)]
pub struct StdClock {
    origin: std::time::Instant,
}

impl Default for StdClock {
    fn default() -> StdClock {
        StdClock::new()
    }
}

impl StdClock {
    /// A clock whose origin is now.
    pub fn new() -> StdClock {
        StdClock {
            origin: std::time::Instant::now(),
        }
    }
}

impl Clock for StdClock {
    fn now(&mut self) -> Instant {
        Instant::from_micros(u64::try_from(self.origin.elapsed().as_micros()).unwrap_or(u64::MAX))
    }
}

/// A bus on a serial port.
pub type SerialBus = Bus<SerialTransport, StdClock>;

/// Opens `path` at `config.baud` and puts a bus on it.
pub fn open_bus(path: &str, config: Config) -> Result<SerialBus, OpenError> {
    let transport = SerialTransport::open(path, config.baud)?;
    Ok(Bus::new(transport, StdClock::new(), config))
}
