//! What the command-line tools on a serial bus share (feature `std`): the link
//! options (`--port`, `--baud`, `--timeout-ms`, …) and the exit status of a bus error.
//! The `servo-bus` CLI and the `play` crate's player both take them.

use std::time::Duration;

use clap::Args;

use crate::bus::{Config, Error};
use crate::serial::{OpenError, SerialBus, open_bus};

/// The serial link, as command-line options (all global, so they may follow the
/// subcommand).
#[derive(Args, Debug, Clone)]
pub struct LinkArgs {
    /// Serial port of the adapter (or the emulator's pty).
    #[arg(
        long,
        short,
        global = true,
        env = "SERVO_BUS_PORT",
        default_value = "/dev/ttyUSB0"
    )]
    pub port: String,
    /// Line rate in bits per second (the AX-12A factory rate is 1000000).
    #[arg(long, short, global = true, default_value_t = 1_000_000)]
    pub baud: u32,
    /// Extra wait for each reply, in ms, on top of the wire time and return
    /// delay: USB adapters add latency (FTDI's default latency timer is 16 ms).
    #[arg(long, global = true, default_value_t = 20)]
    pub timeout_ms: u64,
    /// Servos' Return Delay Time in µs (factory 500).
    #[arg(long, global = true, default_value_t = 500)]
    pub return_delay_us: u64,
    /// Attempts after a timeout or a corrupt reply.
    #[arg(long, global = true, default_value_t = 1)]
    pub retries: u8,
    /// Drop our own bytes from the input (single-wire adapters echo them).
    #[arg(long, global = true)]
    pub echo: bool,
}

impl LinkArgs {
    /// The bus configuration these options ask for.
    pub fn config(&self) -> Config {
        Config {
            baud: self.baud,
            return_delay: Duration::from_micros(self.return_delay_us),
            margin: Duration::from_millis(self.timeout_ms),
            retries: self.retries,
            echo: self.echo,
            ..Config::default()
        }
    }

    /// Opens the port as a bus.
    pub fn open(&self) -> Result<SerialBus, OpenError> {
        open_bus(&self.port, self.config())
    }
}

/// Exit status: the port could not be opened.
pub const EXIT_OPEN: u8 = 5;

/// The exit status of a bus error and a message for people: 3 no reply, 4 error
/// bits, 6 a corrupt or unexpected reply, 7 refused before sending, 1 the link.
pub fn bus_failure(e: &Error<std::io::Error>) -> (u8, String) {
    let code = match e {
        Error::Timeout { .. } => 3,
        Error::Servo { .. } => 4,
        Error::Corrupt(_)
        | Error::Malformed { .. }
        | Error::WrongId { .. }
        | Error::Echo { .. } => 6,
        Error::Refused(_) => 7,
        Error::Io(_) => 1,
    };
    let message = match e {
        Error::Io(io) => format!("link error: {io}"),
        Error::Timeout { id } => format!(
            "no reply from servo {id}: check the ID, the baud rate, power and wiring (or raise --timeout-ms)"
        ),
        _ => e.to_string(),
    };
    (code, message)
}

/// A command-line tool's error, with the exit status it maps to.
#[derive(Debug)]
pub struct Failure {
    /// The exit status.
    pub code: u8,
    /// What went wrong; empty when the tool has already said why.
    pub message: String,
}

impl Failure {
    /// A failure with its message.
    pub fn new(code: u8, message: impl Into<String>) -> Failure {
        Failure {
            code,
            message: message.into(),
        }
    }

    /// An exit status whose reason is already printed.
    pub fn quiet(code: u8) -> Failure {
        Failure::new(code, String::new())
    }
}

impl From<OpenError> for Failure {
    fn from(e: OpenError) -> Failure {
        Failure::new(EXIT_OPEN, e.to_string())
    }
}

impl From<Error<std::io::Error>> for Failure {
    fn from(e: Error<std::io::Error>) -> Failure {
        let (code, message) = bus_failure(&e);
        Failure::new(code, message)
    }
}

/// The exit of a tool named `tool`: success, or the failure's status with its message
/// (unless empty) as `{"error", "exit"}` JSON on stdout when `json`, else as
/// `tool: message` on stderr.
pub fn exit(tool: &str, json: bool, result: Result<(), Failure>) -> std::process::ExitCode {
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(f) => {
            if !f.message.is_empty() {
                if json {
                    println!(
                        "{}",
                        serde_json::json!({ "error": f.message, "exit": f.code })
                    );
                } else {
                    eprintln!("{tool}: {}", f.message);
                }
            }
            std::process::ExitCode::from(f.code)
        }
    }
}
