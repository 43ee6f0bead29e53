//! `play`: walks the servos on a serial port from a genome, through the supervisor's
//! check, configure, ramp, gait and safe stop (the `play` library, `supervisor::run`).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicI16, Ordering};

use clap::{Args, Parser};
use controller::{BIOLOID_19, Controller, Genome};
use play::{
    PlayConfig, PlayError, Played, ThreadSleep, csv_row, exit_code, heading_cdeg,
    parse_heading_command, sensor_summary,
};
use serde_json::json;
use servo_bus::cli::{Failure, LinkArgs, bus_failure};
use servo_bus::startup::{Profile, StartupError};
use supervisor::{Event, StopReason};

/// Exit status: the genome cannot be read or cannot drive this layout.
const EXIT_GENOME: u8 = 8;
/// Exit status: a start-up check other than a missing servo or error bits failed.
const EXIT_STARTUP: u8 = 9;
/// Exit status: a closed-loop genome's IMU is missing or is not an IMU.
const EXIT_NO_IMU: u8 = 6;

/// Drive the servos from a genome: check, configure, ramp, walk, safe stop.
///
/// Start-up, in order: every servo of the layout must answer, be an AX-12 and
/// read a healthy voltage and temperature; each is configured from the profile;
/// Moving Speed is set slow, goals are set to the present pose and torque goes on
/// (so nothing jumps); the goals ramp to the gait's first pose. Then one
/// SYNC_WRITE of all goals per net update on an absolute schedule, with
/// monitoring reads in the idle time. Any stop holds the pose for --hold-s, then
/// turns torque off.
///
/// A closed-loop genome (one with sensor coupling weights) also needs the IMU on
/// the bus at ID 100 (sim-harness serve has one): its gyro bias is measured
/// just after torque on, before the ramp (keep the robot still then), and before every net update the IMU and both
/// ankle-pitch servos' Present Load are read. It walks the heading --heading-deg;
/// while it walks, type a line on stdin to turn:
///   h 30          walk 30° to the left of the start heading (counterclockwise)
///   heading -15   15° to the right
/// An open-loop genome reads no sensor and ignores the heading.
///
/// Examples:
///   play --port /dev/ttyUSB0 --genome walk.json --seconds 30 --csv log.csv
///   play --port /tmp/ax --genome walk.json --bus-rate-hz 50 --speedup 4
///   play --port /tmp/ax --genome closed.json --heading-deg 20
#[derive(Parser, Debug)]
#[command(name = "play", version, verbatim_doc_comment, after_help = PLAY_EXIT_HELP)]
struct Cli {
    #[command(flatten)]
    link: LinkArgs,
    /// Print a machine-readable JSON summary instead of text.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    play: PlayArgs,
}

const PLAY_EXIT_HELP: &str = "\
Exit status:
  0    ran for --seconds, then stopped safely
  130  stopped by Ctrl-C (safe stop done)
  10   a servo reported an error bit (overload, overheating, voltage, ...)
  11   a servo stopped answering
  12   a servo's temperature or voltage left the profile's range
  13   the sensors failed (IMU or ankle load silent twice in a row, IMU stuck)
  3    start-up: a servo does not answer
  4    start-up: a servo reports error bits
  5    the port could not be opened
  6    start-up: a closed-loop genome's IMU (ID 100) is missing or not an IMU
  8    the genome cannot be read or was evolved for another layout or backend
  9    start-up: not an AX-12, voltage or temperature out of range, wheel mode, ...
  2    bad command line or profile
  1    link failure (torque off was still tried) or anything else

All durations and rates are robot time: with --speedup F the schedule runs F
times faster than the wall clock, for a simulation that runs F times faster
(tell it the same factor).";

#[derive(Args, Debug)]
struct PlayArgs {
    /// Genome file, JSON or binary (from evolve).
    #[arg(long, value_name = "FILE")]
    genome: std::path::PathBuf,
    /// Run the gait for this many seconds, then stop safely (default: until Ctrl-C).
    #[arg(long)]
    seconds: Option<f32>,
    /// Goal updates per second: a whole multiple of the genome's net update rate
    /// (default: the net rate itself). Between net updates the goals are linearly
    /// interpolated.
    #[arg(long = "bus-rate-hz", visible_alias = "rate-hz", value_name = "HZ")]
    bus_rate_hz: Option<f32>,
    /// Run the schedule F times faster than real time, for a simulated robot
    /// that runs F times faster (it must use the same factor). 1 for real servos.
    #[arg(long, default_value_t = 1.0, value_name = "F")]
    speedup: f32,
    /// Monitoring sweeps (each servo read once) per second, fitted into the idle
    /// time between goal writes.
    #[arg(long, default_value_t = 5.0, value_name = "HZ")]
    monitor_hz: f32,
    /// Log every monitoring read to this CSV file (written to FILE.part, renamed
    /// at the end).
    #[arg(long, value_name = "FILE")]
    csv: Option<std::path::PathBuf>,
    /// Log a closed-loop genome's sensor readings, one row per net update (IMU, ankle
    /// loads, heading setpoint, the reads' bus time), to this CSV file (written to
    /// FILE.part, renamed at the end). An open-loop genome reads no sensor: refused.
    #[arg(long, value_name = "FILE")]
    sensors_csv: Option<std::path::PathBuf>,
    /// Servo profile, TOML: return_delay_us, compliance_margin, compliance_slope,
    /// punch, torque_limit, moving_speed, ramp_speed_rad_s, min_ramp_s,
    /// min_voltage_v, max_voltage_v, max_temperature_c. Flags below override it.
    #[arg(long, value_name = "FILE")]
    profile: Option<std::path::PathBuf>,
    /// Override the profile's Return Delay Time, µs.
    #[arg(long)]
    return_delay: Option<u16>,
    /// Override the profile's compliance margin (both directions).
    #[arg(long)]
    compliance_margin: Option<u8>,
    /// Override the profile's compliance slope (both directions).
    #[arg(long)]
    compliance_slope: Option<u8>,
    /// Override the profile's punch.
    #[arg(long)]
    punch: Option<u16>,
    /// Override the profile's torque limit, 0-1023.
    #[arg(long)]
    torque_limit: Option<u16>,
    /// Override the profile's ramp speed, rad/s.
    #[arg(long)]
    ramp_speed: Option<f32>,
    /// Override the profile's highest healthy temperature, °C.
    #[arg(long)]
    max_temperature: Option<u8>,
    /// Override the profile's lowest healthy voltage, V.
    #[arg(long)]
    min_voltage: Option<f32>,
    /// Override the profile's highest healthy voltage, V.
    #[arg(long)]
    max_voltage: Option<f32>,
    /// Hold the last pose this long before torque off, seconds.
    #[arg(long, default_value_t = 1.0)]
    hold_s: f32,
    /// Hold the first pose this long after the ramp, seconds.
    #[arg(long, default_value_t = 0.5)]
    settle_s: f32,
    /// A servo counts as gone after this many unanswered reads in a row ...
    #[arg(long, default_value_t = 3)]
    max_missed: u8,
    /// ... if it has also not answered for this many seconds.
    #[arg(long, default_value_t = 1.0)]
    silent_after_s: f32,
    /// Heading setpoint of a closed-loop genome at the start, degrees
    /// counterclockwise from the heading it starts in; stdin `h D` changes it.
    #[arg(
        long,
        default_value_t = 0.0,
        value_name = "D",
        allow_negative_numbers = true
    )]
    heading_deg: f64,
    /// Print the profile that would be used, as TOML, and exit.
    #[arg(long)]
    print_profile: bool,
}

fn run(cli: &Cli) -> Result<(), Failure> {
    let args = &cli.play;
    let profile = profile(args)?;
    if args.print_profile {
        let text = toml::to_string(&profile)
            .map_err(|e| Failure::new(1, format!("cannot print the profile: {e}")))?;
        print!("{text}");
        return Ok(());
    }
    let bytes = std::fs::read(&args.genome).map_err(|e| {
        Failure::new(
            EXIT_GENOME,
            format!("cannot read genome {}: {e}", args.genome.display()),
        )
    })?;
    let genome = Genome::from_file_bytes(&bytes)
        .map_err(|e| Failure::new(EXIT_GENOME, format!("{}: {e}", args.genome.display())))?;
    // Refuse a genome for another robot before touching the port.
    Controller::new(&genome, &BIOLOID_19).map_err(|e| {
        Failure::new(
            EXIT_GENOME,
            format!(
                "{}: this genome cannot drive the {} layout: {e}",
                args.genome.display(),
                BIOLOID_19.name
            ),
        )
    })?;
    let start_heading = heading_cdeg(args.heading_deg).map_err(|e| Failure::new(2, e))?;
    let config = PlayConfig {
        bus_rate_hz: args.bus_rate_hz,
        speedup: args.speedup,
        seconds: args.seconds,
        monitor_hz: args.monitor_hz,
        max_missed_reads: args.max_missed,
        silent_after_s: args.silent_after_s,
        hold_s: args.hold_s,
        settle_s: args.settle_s,
    };

    // Refused before any file is created, so a refusal leaves no `.part` behind.
    if args.sensors_csv.is_some() && !genome.is_closed_loop() {
        return Err(Failure::new(
            2,
            "--sensors-csv: the genome is open-loop and reads no sensor".to_string(),
        ));
    }
    let mut csv = match &args.csv {
        Some(path) => Some(CsvLog::create(path, play::CSV_HEADER)?),
        None => None,
    };
    let mut sensors_csv = match &args.sensors_csv {
        Some(path) => Some(CsvLog::create(path, play::SENSORS_CSV_HEADER)?),
        None => None,
    };
    let walk_start = std::time::Instant::now();
    let mut sensed_updates = 0u64;
    let mut bus = cli.link.open()?;
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed))
        .map_err(|e| Failure::new(1, format!("cannot catch Ctrl-C: {e}")))?;
    let heading = Arc::new(AtomicI16::new(start_heading));
    let talk = !cli.json;
    if genome.is_closed_loop() {
        // Heading commands from stdin while it walks; the thread ends at EOF (or with
        // the process).
        let heading = Arc::clone(&heading);
        std::thread::spawn(move || {
            for line in std::io::stdin().lines() {
                let Ok(line) = line else { break };
                match parse_heading_command(&line) {
                    Ok(Some(cdeg)) => {
                        heading.store(cdeg, Ordering::Relaxed);
                        if talk {
                            eprintln!("heading setpoint {:.2}°", f64::from(cdeg) / 100.0);
                        }
                    }
                    Ok(None) => {}
                    Err(e) => eprintln!("{e}"),
                }
            }
        });
    } else if talk && args.heading_deg != 0.0 {
        eprintln!("the genome is open-loop: it reads no sensor and ignores --heading-deg");
    }

    let mut csv_error = None;
    let mut observe = |event: Event<'_>| match event {
        Event::Sample(s) => {
            if let Some(log) = csv.as_mut() {
                if let Err(e) = log.line(&csv_row(s)) {
                    csv_error.get_or_insert(e);
                }
            }
        }
        Event::Sensed {
            sensors,
            bus_time,
            reused,
        } => {
            sensed_updates += 1;
            if let Some(log) = sensors_csv.as_mut() {
                let wall_s = walk_start.elapsed().as_secs_f64();
                let row = play::sensors_csv_row(sensed_updates, wall_s, sensors, bus_time, reused);
                if let Err(e) = log.line(&row) {
                    csv_error.get_or_insert(e);
                }
            }
        }
        Event::Checked(info) if talk => eprintln!(
            "servo {:>2}: AX-12 (firmware {}), {:.1} V, {} °C, at {:+.3} rad",
            info.id.raw(),
            info.firmware,
            info.state.voltage.volts(),
            info.state.temperature.0,
            info.state.position.to_radians()
        ),
        Event::Configured if talk => eprintln!("configured from the profile"),
        Event::Ramp { seconds, .. } if talk => {
            eprintln!("torque on; ramping to the first pose over {seconds:.1} s")
        }
        Event::Running {
            net_rate_hz,
            bus_rate_hz,
        } if talk => eprintln!(
            "running: net {net_rate_hz} Hz, goals {bus_rate_hz} Hz, speedup {}; Ctrl-C stops",
            config.speedup
        ),
        Event::GyroBias { raw, samples } if talk => {
            eprintln!("gyro bias {raw:?} (raw) from {samples} readings standing still")
        }
        Event::Stopping(reason) if talk => {
            eprintln!("stopping ({reason}): holding the pose, then torque off")
        }
        _ => {}
    };
    let result = play::play(
        &mut bus,
        &genome,
        &BIOLOID_19,
        &profile,
        &config,
        &mut ThreadSleep::default(),
        &stop,
        &heading,
        &mut observe,
    );
    if let Some(log) = csv {
        log.finish()?;
    }
    if let Some(log) = sensors_csv {
        log.finish()?;
    }
    if let Some(e) = csv_error {
        return Err(Failure::new(1, format!("writing the CSV log: {e}")));
    }
    let played = result.map_err(play_failure)?;
    summary(cli.json, &played, &config);
    match played.report.reason {
        StopReason::Finished => Ok(()),
        reason => Err(Failure::quiet(exit_code(&reason))),
    }
}

fn profile(args: &PlayArgs) -> Result<Profile, Failure> {
    let mut p = match &args.profile {
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|e| {
                Failure::new(2, format!("cannot read profile {}: {e}", path.display()))
            })?;
            toml::from_str::<Profile>(&text)
                .map_err(|e| Failure::new(2, format!("profile {}: {e}", path.display())))?
        }
        None => Profile::default(),
    };
    if let Some(v) = args.return_delay {
        p.return_delay_us = v;
    }
    if let Some(v) = args.compliance_margin {
        p.compliance_margin = v;
    }
    if let Some(v) = args.compliance_slope {
        p.compliance_slope = v;
    }
    if let Some(v) = args.punch {
        p.punch = v;
    }
    if let Some(v) = args.torque_limit {
        p.torque_limit = v;
    }
    if let Some(v) = args.ramp_speed {
        p.ramp_speed_rad_s = v;
    }
    if let Some(v) = args.max_temperature {
        p.max_temperature_c = v;
    }
    if let Some(v) = args.min_voltage {
        p.min_voltage_v = v;
    }
    if let Some(v) = args.max_voltage {
        p.max_voltage_v = v;
    }
    p.validate().map_err(|e| Failure::new(2, e.to_string()))?;
    Ok(p)
}

fn play_failure(e: PlayError<std::io::Error>) -> Failure {
    let message = e.to_string();
    let code = match &e {
        PlayError::Genome(_) | PlayError::Controller(_) => EXIT_GENOME,
        PlayError::ServoId(_) | PlayError::Settings(_) | PlayError::Profile(_) => 2,
        PlayError::Startup(StartupError::Missing { .. }) => 3,
        PlayError::Startup(StartupError::ServoError { .. }) => 4,
        PlayError::Startup(StartupError::Bus(b)) => bus_failure(b).0,
        PlayError::Startup(_) => EXIT_STARTUP,
        PlayError::Sensor(_) => EXIT_NO_IMU,
        PlayError::Bus { error, .. } => bus_failure(error).0,
    };
    Failure::new(code, message)
}

fn summary(json: bool, played: &Played<{ controller::BIOLOID_JOINTS }>, config: &PlayConfig) {
    let (r, t) = (&played.report, &played.timing);
    let us = |d: std::time::Duration| d.as_micros() as u64;
    if json {
        let v = json!({
            "reason": r.reason.to_string(),
            "exit": exit_code(&r.reason),
            "net_updates": r.net_updates,
            "goal_writes": r.goal_writes,
            "ramp_s": r.ramp_s,
            "wall_s": r.wall.as_secs_f64(),
            "speedup": config.speedup,
            "samples": r.samples,
            "missed_reads": r.missed_reads,
            "sweeps_per_s": r.sweeps_per_s(config.speedup),
            "timing": {
                "slots": t.slots,
                "p50_us": us(t.p50),
                "p99_us": us(t.p99),
                "max_us": us(t.max),
                "first_tenth_mean_us": us(t.first_tenth_mean),
                "last_tenth_mean_us": us(t.last_tenth_mean),
                "overruns": t.overruns,
                "skipped": t.skipped,
            },
            "sensors": r.sensors.map(|s| json!({
                "gyro_bias_raw": s.gyro_bias_raw,
                "bias_samples": s.bias_samples,
                "updates": s.updates,
                "reused": s.reused,
                "min_us": us(s.min),
                "mean_us": us(s.mean),
                "max_us": us(s.max),
                "net_period_us": us(s.net_period),
            })),
        });
        println!("{v}");
        return;
    }
    eprintln!(
        "stopped: {} after {} net updates ({:.1} s wall); torque is off",
        r.reason,
        r.net_updates,
        r.wall.as_secs_f64()
    );
    eprintln!(
        "timing: {} goal writes, lateness p50 {} µs, p99 {} µs, max {} µs; \
         mean of first/last tenth {}/{} µs; {} overruns, {} skipped",
        t.slots,
        us(t.p50),
        us(t.p99),
        us(t.max),
        us(t.first_tenth_mean),
        us(t.last_tenth_mean),
        t.overruns,
        t.skipped
    );
    eprintln!(
        "monitoring: {} reads, {} missed, {:.1} sweeps/s during the gait",
        r.samples,
        r.missed_reads,
        r.sweeps_per_s(config.speedup)
    );
    match &r.sensors {
        Some(s) => eprintln!("sensors: {}", sensor_summary(s)),
        None => eprintln!("sensors: none read (open-loop genome)"),
    }
}

/// The CSV log, written to `FILE.part` and renamed to `FILE` when done, so a
/// killed run leaves a `.part` file rather than a truncated log under the real name.
struct CsvLog {
    out: BufWriter<File>,
    part: std::path::PathBuf,
    path: std::path::PathBuf,
}

impl CsvLog {
    fn create(path: &std::path::Path, header: &str) -> Result<CsvLog, Failure> {
        let mut part = path.as_os_str().to_owned();
        part.push(".part");
        let part = std::path::PathBuf::from(part);
        let file = File::create(&part)
            .map_err(|e| Failure::new(1, format!("cannot create {}: {e}", part.display())))?;
        let mut out = BufWriter::new(file);
        writeln!(out, "{header}")
            .map_err(|e| Failure::new(1, format!("cannot write {}: {e}", part.display())))?;
        Ok(CsvLog {
            out,
            part,
            path: path.to_owned(),
        })
    }

    fn line(&mut self, row: &str) -> std::io::Result<()> {
        writeln!(self.out, "{row}")
    }

    fn finish(mut self) -> Result<(), Failure> {
        let fail = |e: std::io::Error| Failure::new(1, format!("CSV log: {e}"));
        self.out.flush().map_err(fail)?;
        self.out.get_ref().sync_all().map_err(fail)?;
        std::fs::rename(&self.part, &self.path).map_err(fail)
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    servo_bus::cli::exit("play", cli.json, run(&cli))
}

#[cfg(test)]
mod tests {
    #[test]
    fn cli_is_consistent() {
        use clap::CommandFactory;
        super::Cli::command().debug_assert();
    }
}
