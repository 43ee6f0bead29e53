//! `servo-bus`: talk to AX-12A servos over Dynamixel Protocol 1.0, or emulate them.

use std::io::{IsTerminal, Write};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use clap::{Parser, Subcommand, ValueEnum};
use serde_json::json;
use servo_bus::cli::{Failure, LinkArgs};
use servo_bus::emulator::Emulator;
use servo_bus::registers::{self, PositionTicks, Register};
use servo_bus::serial::SerialBus;
use servo_bus::virtual_bus::Faults;
use servo_bus::{Config, Error, Id, ServoState};

const EXIT_HELP: &str = "\
Exit status:
  0  success
  1  other error
  2  bad command line
  3  no reply from a servo (timeout)
  4  a servo answered with error bits set
  5  the port could not be opened
  6  a corrupt or unexpected reply
  7  refused before sending (read-only register, value out of range, …)

Registers are named as in the AX-12A manual, in snake case: goal_position,
moving_speed, torque_limit, present_position, status_return_level, … Run
`servo-bus registers` for the whole table.";

#[derive(Parser, Debug)]
#[command(
    name = "servo-bus",
    version,
    about = "Talk to Dynamixel AX-12A servos over Protocol 1.0, or emulate a bus of them",
    long_about = "Talk to Dynamixel AX-12A servos over Protocol 1.0 through a USB2Dynamixel, U2D2 \
                  or any serial port, or emulate a bus of them on a pseudo-terminal.\n\n\
                  Example session against the emulator:\n  \
                  servo-bus emulate --ids 1-19 --link /tmp/ax &\n  \
                  servo-bus --port /tmp/ax scan\n  \
                  servo-bus --port /tmp/ax move 3 -45\n  \
                  servo-bus --port /tmp/ax read 3 goal_position",
    after_help = EXIT_HELP
)]
struct Cli {
    #[command(flatten)]
    link: LinkArgs,
    /// Print machine-readable JSON instead of text.
    #[arg(long, global = true)]
    json: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// PING every ID in turn and list the servos that answer.
    Scan {
        /// IDs to try: `1-19`, `1,3,5-7` or `all` (0-253).
        #[arg(long, default_value = "all")]
        ids: String,
        /// Rates to try, comma-separated (default: --baud only).
        #[arg(long, value_delimiter = ',')]
        bauds: Vec<u32>,
    },
    /// PING one servo.
    Ping {
        /// Servo ID, 0-253.
        id: u8,
    },
    /// Read a register, by name.
    Read {
        /// Servo ID, 0-253.
        id: u8,
        /// Register name, e.g. present_position.
        register: String,
    },
    /// Write a register, by name (checked against the table before sending).
    Write {
        /// Servo ID, 0-253, or 254 / `all` for broadcast.
        id: String,
        /// Register name, e.g. goal_position.
        register: String,
        /// Raw value.
        value: u16,
    },
    /// Write one register of many servos in one SYNC_WRITE packet (no reply).
    SyncWrite {
        /// Register name, e.g. goal_position.
        register: String,
        /// `ID=VALUE` pairs, e.g. 1=512 2=600.
        #[arg(required = true)]
        values: Vec<String>,
    },
    /// Turn torque on or off.
    Torque {
        /// Servo ID, or `all`.
        id: String,
        /// on or off.
        state: OnOff,
    },
    /// Move a servo to an angle in degrees from the centre (-150 to +149.7).
    Move {
        /// Servo ID, or `all`.
        id: String,
        /// Angle from the centre, degrees; counter-clockwise is positive.
        #[arg(allow_hyphen_values = true)]
        angle_deg: f32,
    },
    /// Show a live table of position, load, voltage and temperature.
    Monitor {
        /// IDs to watch: `1-19`, `1,3,5-7`.
        #[arg(long, default_value = "1-19")]
        ids: String,
        /// Time between refreshes, ms.
        #[arg(long, default_value_t = 200)]
        interval_ms: u64,
        /// Stop after this many refreshes (default: until interrupted).
        #[arg(long)]
        count: Option<u64>,
    },
    /// List the AX-12A control table.
    Registers,
    /// Emulate a bus of AX-12As on a pseudo-terminal until interrupted.
    ///
    /// Prints the pty's path on the first line of stdout. The servos listen at
    /// --baud: a client whose port is set to another rate gets no answers.
    Emulate {
        /// IDs of the emulated servos: `1-19`, `1,3,5-7`.
        #[arg(long, default_value = "1-19")]
        ids: String,
        /// Make PATH a symlink to the pty (replaced if it is already a symlink).
        #[arg(long, value_name = "PATH")]
        link: Option<std::path::PathBuf>,
        /// Chance (0-1) that a reply is not sent at all.
        #[arg(long, default_value_t = 0.0)]
        drop_replies: f32,
        /// Chance (0-1) that one byte of a reply is lost.
        #[arg(long, default_value_t = 0.0)]
        drop_bytes: f32,
        /// Chance (0-1) that one bit of a reply is flipped.
        #[arg(long, default_value_t = 0.0)]
        corrupt: f32,
        /// Seed of the fault generator, so a run can be repeated.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// IDs that never answer, as if unplugged.
        #[arg(long, default_value = "")]
        silent: String,
        /// Echo every byte written, like a single-wire adapter.
        #[arg(long = "echo-bytes")]
        echo_bytes: bool,
        /// Answer at once instead of after each servo's return delay and the
        /// reply's wire time.
        #[arg(long)]
        instant: bool,
    },
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum OnOff {
    On,
    Off,
}

fn bus_failure(e: Error<std::io::Error>) -> Failure {
    Failure::from(e)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    servo_bus::cli::exit("servo-bus", cli.json, run(&cli))
}

fn open(link: &LinkArgs) -> Result<SerialBus, Failure> {
    Ok(link.open()?)
}

fn register(name: &str) -> Result<&'static Register, Failure> {
    registers::by_name(name).ok_or_else(|| {
        let names: Vec<&str> = registers::all().iter().map(|r| r.name).collect();
        Failure::new(
            2,
            format!("no register named {name:?}; known: {}", names.join(", ")),
        )
    })
}

fn servo_id(raw: u8) -> Result<Id, Failure> {
    Id::servo(raw).map_err(|e| Failure::new(2, e.to_string()))
}

/// A servo ID or `all` / 254 for broadcast.
fn target_id(s: &str) -> Result<Id, Failure> {
    if s.eq_ignore_ascii_case("all") {
        return Ok(Id::BROADCAST);
    }
    let raw: u8 = s
        .parse()
        .map_err(|_| Failure::new(2, format!("{s:?} is not a servo ID (0-253) or `all`")))?;
    Id::new(raw).map_err(|e| Failure::new(2, e.to_string()))
}

/// Parses `1-19`, `1,3,5-7` or `all`.
fn id_list(s: &str) -> Result<Vec<u8>, Failure> {
    let bad = || Failure::new(2, format!("{s:?} is not an ID list like 1-19 or 1,3,5-7"));
    if s.eq_ignore_ascii_case("all") {
        return Ok((0..=Id::MAX_SERVO).collect());
    }
    let mut out = Vec::new();
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let (a, b) = match part.split_once('-') {
            Some((a, b)) => (
                a.trim().parse::<u8>().map_err(|_| bad())?,
                b.trim().parse::<u8>().map_err(|_| bad())?,
            ),
            None => {
                let v = part.parse::<u8>().map_err(|_| bad())?;
                (v, v)
            }
        };
        if a > b || b > Id::MAX_SERVO {
            return Err(bad());
        }
        out.extend(a..=b);
    }
    out.sort_unstable();
    out.dedup();
    Ok(out)
}

fn run(cli: &Cli) -> Result<(), Failure> {
    match &cli.command {
        Command::Scan { ids, bauds } => scan(cli, &id_list(ids)?, bauds),
        Command::Ping { id } => {
            let id = servo_id(*id)?;
            let mut bus = open(&cli.link)?;
            bus.ping(id).map_err(bus_failure)?;
            print_out(
                cli.json,
                json!({ "id": id.raw(), "ok": true }),
                format!("servo {id} answered"),
            );
            Ok(())
        }
        Command::Read { id, register: name } => {
            let id = servo_id(*id)?;
            let reg = register(name)?;
            let mut bus = open(&cli.link)?;
            let value = bus.read_register(id, reg).map_err(bus_failure)?;
            let text = match described(reg, value) {
                Some(d) => format!("{value} ({d})"),
                None => value.to_string(),
            };
            print_out(
                cli.json,
                json!({ "id": id.raw(), "register": reg.name, "value": value }),
                text,
            );
            Ok(())
        }
        Command::Write {
            id,
            register: name,
            value,
        } => {
            let id = target_id(id)?;
            let reg = register(name)?;
            let mut bus = open(&cli.link)?;
            bus.write_register(id, reg, *value).map_err(bus_failure)?;
            print_out(
                cli.json,
                json!({ "id": id.raw(), "register": reg.name, "value": value, "ok": true }),
                format!("wrote {} = {value} to servo {id}", reg.name),
            );
            Ok(())
        }
        Command::SyncWrite {
            register: name,
            values,
        } => {
            let reg = register(name)?;
            let mut pairs = Vec::new();
            for v in values {
                let bad = || Failure::new(2, format!("{v:?} is not ID=VALUE"));
                let (i, x) = v.split_once('=').ok_or_else(bad)?;
                let i = servo_id(i.trim().parse().map_err(|_| bad())?)?;
                pairs.push((i, x.trim().parse::<u16>().map_err(|_| bad())?));
            }
            let mut bus = open(&cli.link)?;
            bus.sync_write(reg, &pairs).map_err(bus_failure)?;
            print_out(
                cli.json,
                json!({ "register": reg.name, "servos": pairs.len(), "ok": true }),
                format!(
                    "wrote {} to {} servo(s) in one SYNC_WRITE",
                    reg.name,
                    pairs.len()
                ),
            );
            Ok(())
        }
        Command::Torque { id, state } => {
            let id = target_id(id)?;
            let on = matches!(state, OnOff::On);
            let mut bus = open(&cli.link)?;
            bus.set_torque(id, on).map_err(bus_failure)?;
            let word = if on { "on" } else { "off" };
            print_out(
                cli.json,
                json!({ "id": id.raw(), "torque": on }),
                format!("torque {word} for servo {id}"),
            );
            Ok(())
        }
        Command::Move { id, angle_deg } => {
            let id = target_id(id)?;
            let ticks = PositionTicks::from_degrees(*angle_deg).ok_or_else(|| {
                Failure::new(
                    7,
                    format!("{angle_deg}° is outside the AX-12A's -150°..+149.7° range"),
                )
            })?;
            let mut bus = open(&cli.link)?;
            bus.write_register(id, &registers::GOAL_POSITION, ticks.0)
                .map_err(bus_failure)?;
            print_out(
                cli.json,
                json!({ "id": id.raw(), "goal_position": ticks.0, "angle_deg": ticks.to_degrees() }),
                format!(
                    "servo {id} goal {} ticks ({:.1}°)",
                    ticks.0,
                    ticks.to_degrees()
                ),
            );
            Ok(())
        }
        Command::Monitor {
            ids,
            interval_ms,
            count,
        } => monitor(cli, &id_list(ids)?, *interval_ms, *count),
        Command::Registers => {
            list_registers(cli.json);
            Ok(())
        }
        Command::Emulate {
            ids,
            link,
            drop_replies,
            drop_bytes,
            corrupt,
            seed,
            silent,
            echo_bytes,
            instant,
        } => {
            let faults = Faults {
                seed: *seed,
                drop_reply: *drop_replies,
                drop_byte: *drop_bytes,
                corrupt_byte: *corrupt,
            };
            emulate(
                cli,
                &id_list(ids)?,
                link.as_deref(),
                faults,
                &id_list(silent)?,
                *echo_bytes,
                *instant,
            )
        }
    }
}

fn print_out(json: bool, value: serde_json::Value, text: String) {
    if json {
        println!("{value}");
    } else {
        println!("{text}");
    }
}

/// A value in SI units, for registers that have them.
fn described(reg: &Register, value: u16) -> Option<String> {
    use registers::*;
    Some(match reg.name {
        "goal_position" | "present_position" | "cw_angle_limit" | "ccw_angle_limit" => {
            format!("{:.1}°", PositionTicks(value).to_degrees())
        }
        "present_speed" => format!("{:.1} rpm", SpeedRaw(value).rpm()),
        "present_load" => format!("{:.1} %", LoadRaw(value).fraction() * 100.0),
        "present_voltage" | "min_voltage_limit" | "max_voltage_limit" => {
            format!("{:.1} V", VoltageRaw(value as u8).volts())
        }
        "present_temperature" | "temperature_limit" => format!("{value} °C"),
        "baud_rate" => format!("{} bps", baud_from_register(value as u8)),
        "return_delay_time" => format!("{} µs", 2 * value),
        _ => return None,
    })
}

fn scan(cli: &Cli, ids: &[u8], bauds: &[u32]) -> Result<(), Failure> {
    let ids: Vec<Id> = ids.iter().filter_map(|&i| Id::servo(i).ok()).collect();
    let bauds = if bauds.is_empty() {
        vec![cli.link.baud]
    } else {
        bauds.to_vec()
    };
    let mut bus = open(&cli.link)?;
    let mut found = Vec::new();
    let progress = !cli.json && std::io::stderr().is_terminal();
    for &baud in &bauds {
        use servo_bus::SetBaudRate;
        bus.transport_mut()
            .set_baud_rate(baud)
            .map_err(|e| Failure::new(1, format!("cannot set {baud} bps: {e}")))?;
        bus.set_config(Config {
            baud,
            ..*bus.config()
        });
        for (n, &id) in ids.iter().enumerate() {
            if progress {
                eprint!(
                    "\rscanning {baud} bps: ID {id:>3} ({}/{})",
                    n + 1,
                    ids.len()
                );
            }
            match bus.ping(id) {
                Ok(()) | Err(Error::Servo { .. }) => {
                    let model = bus.read_register(id, &registers::MODEL_NUMBER).ok();
                    found.push((baud, id, model));
                }
                Err(Error::Io(e)) => return Err(Failure::new(1, format!("link error: {e}"))),
                Err(_) => {}
            }
        }
        if progress {
            eprintln!();
        }
    }
    if cli.json {
        let list: Vec<_> = found
            .iter()
            .map(|&(baud, id, model)| json!({ "id": id.raw(), "baud": baud, "model": model }))
            .collect();
        println!("{}", serde_json::Value::Array(list));
    } else {
        for &(baud, id, model) in &found {
            let model = match model {
                Some(12) => "AX-12A".to_owned(),
                Some(m) => format!("model {m}"),
                None => "model unknown".to_owned(),
            };
            println!("ID {:>3}  {baud} bps  {model}", id.raw());
        }
        println!("{} servo(s) found", found.len());
    }
    Ok(())
}

fn monitor(cli: &Cli, ids: &[u8], interval_ms: u64, count: Option<u64>) -> Result<(), Failure> {
    let ids: Vec<Id> = ids.iter().filter_map(|&i| Id::servo(i).ok()).collect();
    let mut bus = open(&cli.link)?;
    let redraw = !cli.json && std::io::stdout().is_terminal();
    let mut sweep = 0u64;
    loop {
        let mut rows: Vec<(Id, Result<ServoState, String>)> = Vec::new();
        bus.read_states(&ids, |id, r| rows.push((id, r.map_err(|e| e.to_string()))))
            .map_err(bus_failure)?;
        let mut out = std::io::stdout().lock();
        if cli.json {
            let list: Vec<_> = rows
                .iter()
                .map(|(id, r)| match r {
                    Ok(s) => json!({
                        "id": id.raw(),
                        "position": s.position.0,
                        "angle_deg": s.position.to_degrees(),
                        "load": s.load.fraction(),
                        "voltage": s.voltage.volts(),
                        "temperature": s.temperature.celsius(),
                    }),
                    Err(e) => json!({ "id": id.raw(), "error": e }),
                })
                .collect();
            let _ = writeln!(out, "{}", json!({ "sweep": sweep, "servos": list }));
        } else {
            if redraw {
                let _ = write!(out, "\x1b[H\x1b[2J");
            }
            let _ = writeln!(out, " ID  position   angle    load   voltage  temp");
            for (id, r) in &rows {
                let _ = match r {
                    Ok(s) => writeln!(
                        out,
                        "{:>3}  {:>8}  {:>6.1}°  {:>5.1}%  {:>6.1} V  {:>3} °C",
                        id.raw(),
                        s.position.0,
                        s.position.to_degrees(),
                        s.load.fraction() * 100.0,
                        s.voltage.volts(),
                        s.temperature.0
                    ),
                    Err(e) => writeln!(out, "{:>3}  {e}", id.raw()),
                };
            }
        }
        let _ = out.flush();
        sweep += 1;
        if count.is_some_and(|c| sweep >= c) {
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(interval_ms));
    }
}

fn list_registers(json: bool) {
    if json {
        let list: Vec<_> = registers::all()
            .iter()
            .map(|r| {
                json!({
                    "name": r.name, "address": r.address, "size": r.size,
                    "access": if r.is_writable() { "RW" } else { "R" },
                    "area": format!("{:?}", r.area), "default": r.default, "min": r.min, "max": r.max,
                })
            })
            .collect();
        println!("{}", serde_json::Value::Array(list));
        return;
    }
    println!("addr size access area    default  range        name");
    for r in registers::all() {
        let default = r.default.map_or("-".to_owned(), |d| d.to_string());
        let access = if r.is_writable() { "RW" } else { "R" };
        println!(
            "{:>4} {:>4} {:<6} {:<7} {:>7}  {:<11}  {}",
            r.address,
            r.size,
            access,
            format!("{:?}", r.area),
            default,
            format!("{}-{}", r.min, r.max),
            r.name
        );
    }
}

fn emulate(
    cli: &Cli,
    ids: &[u8],
    link: Option<&std::path::Path>,
    faults: Faults,
    silent: &[u8],
    echo: bool,
    instant: bool,
) -> Result<(), Failure> {
    for p in [faults.drop_reply, faults.drop_byte, faults.corrupt_byte] {
        if !(0.0..=1.0).contains(&p) {
            return Err(Failure::new(
                2,
                format!("fault chance {p} is not between 0 and 1"),
            ));
        }
    }
    let mut emu = Emulator::with_ids(ids).map_err(|e| Failure::new(2, e.to_string()))?;
    emu.set_servo_baud(cli.link.baud);
    emu.bus_mut().set_faults(faults);
    emu.bus_mut().set_echo(echo);
    emu.bus_mut().set_reply_timing(!instant);
    for &id in silent {
        if !emu.bus_mut().set_silent(id, true) {
            return Err(Failure::new(
                2,
                format!("--silent {id}: no emulated servo has that ID"),
            ));
        }
    }
    if let Some(link) = link {
        if let Ok(meta) = std::fs::symlink_metadata(link) {
            if !meta.file_type().is_symlink() {
                return Err(Failure::new(
                    1,
                    format!(
                        "{} exists and is not a symlink; not replacing it",
                        link.display()
                    ),
                ));
            }
            std::fs::remove_file(link)
                .map_err(|e| Failure::new(1, format!("cannot replace {}: {e}", link.display())))?;
        }
        std::os::unix::fs::symlink(emu.path(), link)
            .map_err(|e| Failure::new(1, format!("cannot link {}: {e}", link.display())))?;
    }
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed))
        .map_err(|e| Failure::new(1, format!("cannot catch Ctrl-C: {e}")))?;
    let path = emu.path().display().to_string();
    if cli.json {
        println!(
            "{}",
            json!({ "pty": path, "link": link.map(|l| l.display().to_string()), "ids": ids, "baud": cli.link.baud })
        );
    } else {
        println!("{path}");
        eprintln!(
            "emulating {} AX-12A servo(s) on {path}{}; Ctrl-C to stop",
            ids.len(),
            link.map(|l| format!(" (linked from {})", l.display()))
                .unwrap_or_default()
        );
    }
    let _ = std::io::stdout().flush();
    let served = emu.serve(&stop);
    if let Some(link) = link {
        let _ = std::fs::remove_file(link);
    }
    served.map_err(|e| Failure::new(1, format!("emulator stopped: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn id_lists() {
        assert_eq!(id_list("1-3,7").ok(), Some(vec![1, 2, 3, 7]));
        assert_eq!(id_list("").ok(), Some(vec![]));
        assert_eq!(id_list("all").map(|v| v.len()).ok(), Some(254));
        assert!(id_list("3-1").is_err());
        assert!(id_list("1-254").is_err());
        assert!(id_list("x").is_err());
        assert_eq!(target_id("all").ok(), Some(Id::BROADCAST));
        assert!(target_id("255").is_err());
    }

    #[test]
    fn cli_is_consistent() {
        use clap::CommandFactory;
        Cli::command().debug_assert();
    }
}
