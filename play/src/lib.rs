//! The host player: [`play`] walks a genome on any [`Bus`] (a serial port to real
//! servos, `servo-bus emulate`, `sim-harness serve`, or an in-process virtual bus)
//! through [`supervisor::run`], the same sequence the firmware runs, with what a
//! host adds: a run length in seconds, the monitoring rate, `std::thread` pacing,
//! the schedule's lateness as percentiles, CSV rows of the monitoring reads and the
//! exit status of each stop. A closed-loop genome reads the bus IMU (ID 100) and the
//! ankle loads before every net update, through [`supervisor::run_sensed`], walking the
//! heading setpoint it is given (which a stdin command changes while it walks:
//! [`parse_heading_command`]). The `play` binary is its command line.
#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

use std::sync::atomic::{AtomicBool, AtomicI16};
use std::time::Duration;

use controller::{Genome, JointLayout};
use embedded_io::{Read, ReadReady, Write};
use servo_bus::startup::Profile;
use servo_bus::{Bus, Clock, Instant};
use supervisor::{
    BusImu, Event, Monitoring, Pace, Report, Sample, SensorStats, Settings, StopReason,
};

pub use supervisor::Error as PlayError;

/// How the player runs. Durations and rates are robot time (see `speedup`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlayConfig {
    /// Goal updates per second; `None` is the genome's net update rate
    /// ([`Settings::bus_rate_hz`]).
    pub bus_rate_hz: Option<f32>,
    /// How much faster than real time the robot runs ([`Settings::speedup`]).
    pub speedup: f32,
    /// Stop after this many seconds of gait, rounded up to whole net updates; `None`
    /// runs until stopped.
    pub seconds: Option<f32>,
    /// Monitoring sweeps (every servo read once) per second, in the idle time
    /// between goal writes ([`Monitoring::Rate`]).
    pub monitor_hz: f32,
    /// [`Settings::max_missed_reads`].
    pub max_missed_reads: u8,
    /// [`Settings::silent_after_s`].
    pub silent_after_s: f32,
    /// [`Settings::hold_s`].
    pub hold_s: f32,
    /// [`Settings::settle_s`].
    pub settle_s: f32,
}

impl Default for PlayConfig {
    /// The supervisor's defaults, 5 sweeps a second, until stopped.
    fn default() -> PlayConfig {
        let s = Settings::default();
        PlayConfig {
            bus_rate_hz: s.bus_rate_hz,
            speedup: s.speedup,
            seconds: None,
            monitor_hz: 5.0,
            max_missed_reads: s.max_missed_reads,
            silent_after_s: s.silent_after_s,
            hold_s: s.hold_s,
            settle_s: s.settle_s,
        }
    }
}

impl PlayConfig {
    /// The supervisor's settings for a genome of `net_rate_hz`, or why not.
    pub fn settings(&self, profile: &Profile, net_rate_hz: f32) -> Result<Settings, &'static str> {
        let net_updates = match self.seconds {
            Some(s) if !(s.is_finite() && s >= 0.0) => return Err("seconds must be a number >= 0"),
            Some(s) => Some((f64::from(s) * f64::from(net_rate_hz)).ceil() as u64),
            None => None,
        };
        Ok(Settings {
            profile: *profile,
            bus_rate_hz: self.bus_rate_hz,
            speedup: self.speedup,
            net_updates,
            monitoring: Monitoring::Rate {
                sweeps_hz: self.monitor_hz,
            },
            max_missed_reads: self.max_missed_reads,
            silent_after_s: self.silent_after_s,
            hold_s: self.hold_s,
            settle_s: self.settle_s,
        })
    }
}

/// `std::thread::sleep` until `spin` before the deadline, then yields until it:
/// `thread::sleep` alone overshoots by 50–100 µs or more on a loaded machine.
#[derive(Clone, Copy, Debug)]
pub struct ThreadSleep {
    /// How long before the deadline to stop sleeping and start yielding.
    pub spin: Duration,
}

impl Default for ThreadSleep {
    fn default() -> ThreadSleep {
        ThreadSleep {
            spin: Duration::from_micros(300),
        }
    }
}

impl Pace for ThreadSleep {
    fn wait_until<C: Clock>(&mut self, clock: &mut C, deadline: Instant) {
        loop {
            let now = clock.now();
            if now >= deadline {
                return;
            }
            let left = deadline - now;
            if left > self.spin {
                std::thread::sleep(left - self.spin);
            } else {
                std::thread::yield_now();
            }
        }
    }
}

/// The `play` exit status for a stop reason: 0 finished, 10 a servo error, 11 a
/// silent servo, 12 out of range, 13 failed sensors, 130 interrupted.
pub fn exit_code(reason: &StopReason) -> u8 {
    match reason {
        StopReason::Finished => 0,
        StopReason::ServoError { .. } => 10,
        StopReason::Silent { .. } => 11,
        StopReason::OutOfRange { .. } => 12,
        StopReason::Sensor(_) => 13,
        StopReason::Interrupted => 130,
    }
}

/// A heading in degrees (counterclockwise seen from above, 0 the heading at start-up)
/// as the supervisor's setpoint: centidegrees in (−180°, 180°], rounded to the nearest.
/// 190 is −170: the controller wraps the heading error anyway.
pub fn heading_cdeg(degrees: f64) -> Result<i16, &'static str> {
    if !degrees.is_finite() {
        return Err("the heading must be a number of degrees");
    }
    let mut d = degrees % 360.0;
    if d > 180.0 {
        d -= 360.0;
    } else if d <= -180.0 {
        d += 360.0;
    }
    // Within ±18000 after the wrap.
    Ok((d * 100.0).round() as i16)
}

/// One line of the heading commands `play` reads on stdin while it walks: `h D` or
/// `heading D`, D in degrees ([`heading_cdeg`]); blank lines are `Ok(None)`.
pub fn parse_heading_command(line: &str) -> Result<Option<i16>, String> {
    let mut words = line.split_whitespace();
    let Some(command) = words.next() else {
        return Ok(None);
    };
    if command != "h" && command != "heading" {
        return Err(format!(
            "unknown command {command:?}: `h DEGREES` or `heading DEGREES`"
        ));
    }
    let (Some(value), None) = (words.next(), words.next()) else {
        return Err("`heading` takes one number of degrees".into());
    };
    let degrees: f64 = value
        .parse()
        .map_err(|_| format!("{value:?} is not a number of degrees"))?;
    heading_cdeg(degrees).map(Some).map_err(String::from)
}

/// The CSV header matching [`csv_row`].
pub const CSV_HEADER: &str = "wall_s,robot_s,id,goal,position,position_rad,speed_raw,load_raw,load_fraction,voltage_v,temperature_c";

/// One monitoring read as a CSV line, without the newline.
pub fn csv_row(sample: &Sample) -> String {
    let s = &sample.state;
    format!(
        "{:.6},{:.6},{},{},{},{:.5},{},{},{:.4},{:.1},{}",
        sample.wall_s,
        sample.robot_s,
        sample.id.raw(),
        sample.goal.0,
        s.position.0,
        s.position.to_radians(),
        s.speed.0,
        s.load.0,
        s.load.fraction(),
        s.voltage.volts(),
        s.temperature.0
    )
}

/// The CSV header matching [`sensors_csv_row`].
pub const SENSORS_CSV_HEADER: &str = "update,wall_s,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z,load_left_raw,load_right_raw,heading_setpoint_cdeg,gyro_x_sum,gyro_y_sum,gyro_z_sum,gyro_samples,bus_time_us,reused";

/// One net update's sensor readings (a closed-loop genome's `Event::Sensed`) as a CSV
/// line, without the newline: the update's number from 1, the host's seconds since the
/// player started (before the servo check), the raw readings as the controller gets them
/// (with the gyro samples since the last update, summed per axis, and their number), the reads'
/// bus time, and whether a missed read was filled with its last good value (1)
/// or not (0).
pub fn sensors_csv_row(
    update: u64,
    wall_s: f64,
    sensors: &controller::Sensors,
    bus_time: std::time::Duration,
    reused: bool,
) -> String {
    let [gx, gy, gz] = sensors.gyro_raw;
    let [ax, ay, az] = sensors.accel_raw;
    let [ll, lr] = sensors.foot_load_raw;
    let [sx, sy, sz] = sensors.gyro_sum.sum_raw;
    format!(
        "{update},{wall_s:.6},{gx},{gy},{gz},{ax},{ay},{az},{ll},{lr},{},{sx},{sy},{sz},{},{},{}",
        sensors.heading_setpoint_cdeg,
        sensors.gyro_sum.samples,
        bus_time.as_micros(),
        u8::from(reused)
    )
}

/// Lateness of the gait's goal writes against their schedule.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Timing {
    /// Goal writes measured.
    pub slots: u64,
    /// Median lateness.
    pub p50: Duration,
    /// 99th percentile.
    pub p99: Duration,
    /// Worst.
    pub max: Duration,
    /// Mean lateness of the first tenth of the slots.
    pub first_tenth_mean: Duration,
    /// Mean lateness of the last tenth: if the schedule drifted, this grows.
    pub last_tenth_mean: Duration,
    /// Writes later than one whole bus period.
    pub overruns: u64,
    /// Interpolated or ramp writes skipped because their slot had already passed.
    pub skipped: u64,
}

impl Timing {
    /// The figures of `micros`, the lateness of each write in order, µs.
    pub fn from_lateness(mut micros: Vec<u32>, overruns: u64, skipped: u64) -> Timing {
        let n = micros.len();
        if n == 0 {
            return Timing {
                overruns,
                skipped,
                ..Timing::default()
            };
        }
        let tenth = n.div_ceil(10);
        let mean = |s: &[u32]| {
            let sum: u64 = s.iter().map(|&x| u64::from(x)).sum();
            Duration::from_micros(sum / s.len().max(1) as u64)
        };
        let first_tenth_mean = mean(&micros[..tenth]);
        let last_tenth_mean = mean(&micros[n - tenth..]);
        micros.sort_unstable();
        let at =
            |q: f64| Duration::from_micros(u64::from(micros[((n as f64 * q) as usize).min(n - 1)]));
        Timing {
            slots: n as u64,
            p50: at(0.50),
            p99: at(0.99),
            max: Duration::from_micros(u64::from(micros[n - 1])),
            first_tenth_mean,
            last_tenth_mean,
            overruns,
            skipped,
        }
    }
}

/// The sensor reads' bus time in one line: `imu+loads 1.04 ms/update (min 1.04, max
/// 1.06) = 1.0 % of the 100 ms net period, bias [..] from 32 readings, 0 reused`.
pub fn sensor_summary(s: &SensorStats) -> String {
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    format!(
        "imu+loads {:.2} ms/update (min {:.2}, max {:.2}) = {:.1} % of the {:.0} ms net period; \
         gyro bias {:?} from {} readings; {} updates, {} reused a missed read",
        ms(s.mean),
        ms(s.min),
        ms(s.max),
        100.0 * s.mean_fraction(),
        ms(s.net_period),
        s.gyro_bias_raw,
        s.bias_samples,
        s.updates,
        s.reused
    )
}

/// What [`play`] did: the supervisor's report and the schedule's lateness.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Played<const J: usize> {
    /// The supervisor's report.
    pub report: Report<J>,
    /// Lateness of the gait's goal writes.
    pub timing: Timing,
}

/// Runs `genome` on the servos of `layout` through [`supervisor::run_sensed`] with
/// [`Monitoring::Rate`], measuring the lateness of every gait goal write. `stop` is
/// polled before every goal write: set it from a Ctrl-C handler. A closed-loop genome
/// reads the bus IMU at ID 100 ([`BusImu`]) and walks the heading in `heading_cdeg`,
/// read at every net update (store a new one from another thread to turn).
#[allow(clippy::too_many_arguments)]
pub fn play<T, C, P, const J: usize>(
    bus: &mut Bus<T, C>,
    genome: &Genome,
    layout: &JointLayout<J>,
    profile: &Profile,
    config: &PlayConfig,
    pace: &mut P,
    stop: &AtomicBool,
    heading_cdeg: &AtomicI16,
    observe: &mut dyn FnMut(Event<'_>),
) -> Result<Played<J>, PlayError<T::Error>>
where
    T: Read + Write + ReadReady,
    C: Clock,
    P: Pace,
{
    let settings = config
        .settings(profile, genome.net_rate_hz())
        .map_err(PlayError::Settings)?;
    let mut lateness = Vec::new();
    let mut imu = BusImu::default();
    let report = supervisor::run_sensed(
        bus,
        genome,
        layout,
        &settings,
        &mut imu,
        heading_cdeg,
        pace,
        stop,
        &mut |e| {
            if let Event::Wrote { late } = e {
                lateness.push(u32::try_from(late.as_micros()).unwrap_or(u32::MAX));
            }
            observe(e);
        },
    )?;
    let timing = Timing::from_lateness(lateness, report.overruns, report.skipped);
    Ok(Played { report, timing })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lateness_figures_are_percentiles_and_tenths() {
        let t = Timing::from_lateness((1..=100).collect(), 2, 1);
        assert_eq!(t.slots, 100);
        assert_eq!(t.p50, Duration::from_micros(51));
        assert_eq!(t.p99, Duration::from_micros(100));
        assert_eq!(t.max, Duration::from_micros(100));
        assert_eq!(t.first_tenth_mean, Duration::from_micros(5));
        assert_eq!(t.last_tenth_mean, Duration::from_micros(95));
        assert_eq!((t.overruns, t.skipped), (2, 1));
        assert_eq!(Timing::from_lateness(Vec::new(), 0, 3).skipped, 3);
    }

    #[test]
    fn heading_commands_parse_and_wrap() {
        assert_eq!(parse_heading_command("h 30"), Ok(Some(3000)));
        assert_eq!(parse_heading_command("  heading -12.345 "), Ok(Some(-1235)));
        assert_eq!(parse_heading_command("h 190"), Ok(Some(-17000)));
        assert_eq!(parse_heading_command("h -180"), Ok(Some(18000)));
        assert_eq!(parse_heading_command("h 720.5"), Ok(Some(50)));
        assert_eq!(parse_heading_command(""), Ok(None));
        assert!(parse_heading_command("h").is_err());
        assert!(parse_heading_command("h 1 2").is_err());
        assert!(parse_heading_command("h north").is_err());
        assert!(parse_heading_command("h NaN").is_err());
        assert!(parse_heading_command("turn 30").is_err());
        assert_eq!(
            heading_cdeg(f64::INFINITY),
            Err("the heading must be a number of degrees")
        );
    }

    #[test]
    fn seconds_become_whole_net_updates() {
        let p = Profile::default();
        let c = PlayConfig {
            seconds: Some(1.05),
            ..PlayConfig::default()
        };
        assert_eq!(c.settings(&p, 10.0).unwrap().net_updates, Some(11));
        let c = PlayConfig {
            seconds: Some(-1.0),
            ..c
        };
        assert!(c.settings(&p, 10.0).is_err());
        assert_eq!(
            PlayConfig::default()
                .settings(&p, 10.0)
                .unwrap()
                .net_updates,
            None
        );
    }
}
