//! `servo-bus play`: the host player's command line around `servo_bus::play`.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use controller::{BIOLOID_19, Controller, Genome};
use serde_json::json;
use servo_bus::play::{
    self, Event, PlayConfig, PlayError, Report, Sample, StopReason, ThreadSleep,
};
use servo_bus::startup::{Profile, StartupError};

use super::{Cli, Failure, PlayArgs, bus_failure, open};

/// Exit status: the genome cannot be read or cannot drive this layout.
const EXIT_GENOME: u8 = 8;
/// Exit status: a start-up check other than a missing servo or error bits failed.
const EXIT_STARTUP: u8 = 9;

pub(crate) fn run(cli: &Cli, args: &PlayArgs) -> Result<(), Failure> {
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

    let mut csv = match &args.csv {
        Some(path) => Some(CsvLog::create(path)?),
        None => None,
    };
    let mut bus = open(&cli.link)?;
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed))
        .map_err(|e| Failure::new(1, format!("cannot catch Ctrl-C: {e}")))?;

    let talk = !cli.json;
    let mut csv_error = None;
    let mut observe = |event: Event<'_>| match event {
        Event::Sample(s) => {
            if let Some(log) = csv.as_mut() {
                if let Err(e) = log.row(s) {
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
        Event::Ramp { seconds } if talk => {
            eprintln!("torque on; ramping to the first pose over {seconds:.1} s")
        }
        Event::Running {
            net_rate_hz,
            bus_rate_hz,
        } if talk => eprintln!(
            "running: net {net_rate_hz} Hz, goals {bus_rate_hz} Hz, speedup {}; Ctrl-C stops",
            config.speedup
        ),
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
        &mut observe,
    );
    if let Some(log) = csv {
        log.finish()?;
    }
    if let Some(e) = csv_error {
        return Err(Failure::new(1, format!("writing the CSV log: {e}")));
    }
    let report = result.map_err(play_failure)?;
    summary(cli.json, &report, &config);
    match report.reason {
        StopReason::Finished => Ok(()),
        reason => Err(Failure::quiet(reason.exit_code())),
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
    let code = match e {
        PlayError::Genome(_) => EXIT_GENOME,
        PlayError::ServoId(_) | PlayError::Config(_) | PlayError::Profile(_) => 2,
        PlayError::Startup(StartupError::Missing { .. }) => 3,
        PlayError::Startup(StartupError::ServoError { .. }) => 4,
        PlayError::Startup(StartupError::Bus(b)) => bus_failure(b).code,
        PlayError::Startup(_) => EXIT_STARTUP,
        PlayError::Bus { error, .. } => bus_failure(error).code,
    };
    Failure::new(code, message)
}

fn summary(json: bool, r: &Report, config: &PlayConfig) {
    let t = &r.timing;
    let us = |d: std::time::Duration| d.as_micros() as u64;
    if json {
        let v = json!({
            "reason": r.reason.to_string(),
            "exit": r.reason.exit_code(),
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
}

/// The CSV log, written to `FILE.part` and renamed to `FILE` when done, so a
/// killed run leaves a `.part` file rather than a truncated log under the real name.
struct CsvLog {
    out: BufWriter<File>,
    part: std::path::PathBuf,
    path: std::path::PathBuf,
}

impl CsvLog {
    fn create(path: &std::path::Path) -> Result<CsvLog, Failure> {
        let mut part = path.as_os_str().to_owned();
        part.push(".part");
        let part = std::path::PathBuf::from(part);
        let file = File::create(&part)
            .map_err(|e| Failure::new(1, format!("cannot create {}: {e}", part.display())))?;
        let mut out = BufWriter::new(file);
        writeln!(out, "{}", Sample::CSV_HEADER)
            .map_err(|e| Failure::new(1, format!("cannot write {}: {e}", part.display())))?;
        Ok(CsvLog {
            out,
            part,
            path: path.to_owned(),
        })
    }

    fn row(&mut self, s: &Sample) -> std::io::Result<()> {
        writeln!(self.out, "{}", s.csv_row())
    }

    fn finish(mut self) -> Result<(), Failure> {
        let fail = |e: std::io::Error| Failure::new(1, format!("CSV log: {e}"));
        self.out.flush().map_err(fail)?;
        self.out.get_ref().sync_all().map_err(fail)?;
        std::fs::rename(&self.part, &self.path).map_err(fail)
    }
}
