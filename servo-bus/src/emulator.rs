//! A [`VirtualBus`] behind a pseudo-terminal, so any program that opens a
//! serial port (this crate's CLI, the DynamixelSDK, …) can talk to it.
//!
//! The pty comes from `serialport`'s `TTYPort::pair` (posix_openpt), so no
//! `unsafe` is needed here. The emulator keeps only the master side open:
//! while no client holds the slave, reads on the master fail and the
//! emulator waits; any number of clients may come and go one after another.

use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread;
use std::time::Duration;

use serialport::{SerialPort, TTYPort};

use crate::time::Instant;
use crate::virtual_bus::{LinearPlant, ServoPlant, VirtualBus};

/// Most servos an emulated bus holds: every single-servo ID.
pub const CAPACITY: usize = 254;

/// The virtual bus the emulator serves.
pub type EmulatedBus<P> = VirtualBus<P, CAPACITY>;

/// How long one read of the master waits before the emulator steps time on.
const TICK: Duration = Duration::from_millis(2);

/// A pseudo-terminal with a virtual bus on its master side.
pub struct Emulator<P> {
    master: TTYPort,
    path: PathBuf,
    bus: EmulatedBus<P>,
    origin: std::time::Instant,
}

impl Emulator<LinearPlant<CAPACITY>> {
    /// Servos with these IDs on the built-in [`LinearPlant`].
    pub fn with_ids(ids: &[u8]) -> io::Result<Self> {
        let bus = VirtualBus::new(ids, LinearPlant::default())
            .map_err(|e| io::Error::new(io::ErrorKind::InvalidInput, e))?;
        Emulator::open(bus)
    }
}

impl<P: ServoPlant> Emulator<P> {
    /// Opens a new pseudo-terminal for `bus`, with reply timing on: each reply
    /// waits for its servo's Return Delay Time and its wire time (see
    /// [`VirtualBus::set_reply_timing`]; turn it off through [`bus_mut`](Self::bus_mut)).
    pub fn open(bus: EmulatedBus<P>) -> io::Result<Self> {
        let (mut master, slave) = TTYPort::pair().map_err(io::Error::from)?;
        let path = slave
            .name()
            .map(PathBuf::from)
            .ok_or_else(|| io::Error::other("the pseudo-terminal has no name"))?;
        // Dropping our slave handle lets each client's exclusive open (TIOCEXCL)
        // end with its last close, so the next client can open it too.
        drop(slave);
        master.set_timeout(TICK).map_err(io::Error::from)?;
        let mut bus = bus;
        bus.set_reply_timing(true);
        Ok(Emulator {
            master,
            path,
            bus,
            origin: std::time::Instant::now(),
        })
    }

    /// The path clients open (`/dev/pts/N`).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The virtual bus.
    pub fn bus_mut(&mut self) -> &mut EmulatedBus<P> {
        &mut self.bus
    }

    /// Sets every servo's Baud Rate (4) register to the value nearest `bps`.
    pub fn set_servo_baud(&mut self, bps: u32) {
        let value = crate::registers::baud_register_for(bps);
        let ids: Vec<u8> = self.bus.tables().iter().map(|t| t.id()).collect();
        for id in ids {
            if let Some(t) = self.bus.servo_mut(id) {
                t.set(&crate::registers::BAUD_RATE, u16::from(value));
            }
        }
    }

    /// Serves requests until `stop` is set. Returns only on `stop` or a
    /// failure to write a reply.
    pub fn serve(&mut self, stop: &AtomicBool) -> io::Result<()> {
        let mut buf = [0u8; 512];
        while !stop.load(Ordering::Relaxed) {
            self.step_clock();
            self.flush_replies()?;
            if let Some(at) = self.bus.next_release() {
                // A reply is held for its return delay: wait for it rather
                // than for the host, as a half-duplex servo would.
                let wait = at - self.now();
                thread::sleep(wait.min(TICK));
                continue;
            }
            match self.master.read(&mut buf) {
                Ok(0) => {}
                Ok(n) => {
                    // On Linux the master reports the slave's termios, so the
                    // client's chosen rate is known and servos set to another
                    // rate stay deaf, as they would on a real bus.
                    self.bus.set_line_baud(self.master.baud_rate().ok());
                    self.step_clock();
                    self.bus.receive(&buf[..n]);
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::TimedOut
                            | io::ErrorKind::WouldBlock
                            | io::ErrorKind::Interrupted
                    ) => {}
                // No client has the slave open (EIO on Linux): wait for one.
                Err(_) => thread::sleep(Duration::from_millis(5)),
            }
        }
        Ok(())
    }

    fn now(&self) -> Instant {
        Instant::from_micros(u64::try_from(self.origin.elapsed().as_micros()).unwrap_or(u64::MAX))
    }

    fn step_clock(&mut self) {
        let now = self.now();
        self.bus.advance_to(now);
    }

    fn flush_replies(&mut self) -> io::Result<()> {
        let mut out = [0u8; 512];
        loop {
            let m = self.bus.transmit(&mut out);
            if m == 0 {
                return Ok(());
            }
            self.master.write_all(&out[..m])?;
        }
    }

    /// Serves on a background thread until the returned handle is stopped or dropped.
    pub fn spawn(mut self) -> EmulatorHandle
    where
        P: Send + 'static,
    {
        let path = self.path.clone();
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let thread = thread::spawn(move || {
            let _ = self.serve(&flag);
        });
        EmulatorHandle {
            path,
            stop,
            thread: Some(thread),
        }
    }
}

/// A running emulator thread; stopping or dropping it ends the thread.
pub struct EmulatorHandle {
    path: PathBuf,
    stop: Arc<AtomicBool>,
    thread: Option<thread::JoinHandle<()>>,
}

impl EmulatorHandle {
    /// The path clients open.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The path as a string, for `serialport::new`.
    pub fn path_str(&self) -> &str {
        self.path.to_str().unwrap_or_default()
    }

    /// Stops the thread and waits for it (at most one read tick).
    pub fn stop(mut self) {
        self.halt();
    }

    fn halt(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for EmulatorHandle {
    fn drop(&mut self) {
        self.halt();
    }
}
