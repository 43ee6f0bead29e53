//! The host player (feature `std`): drives a bus of AX-12As from a genome.
//!
//! [`play`] runs the whole sequence on any [`Bus`]: a serial port to real servos,
//! `servo-bus emulate`, a physics-backed virtual robot, or an in-process
//! [`VirtualBus`](crate::virtual_bus::VirtualBus) in tests.
//!
//! 1. **Check** every servo of the layout ([`startup::check_servo`]).
//! 2. **Configure** it from the [`Profile`] ([`startup::configure_servo`]).
//! 3. **Torque on, holding the present pose:** Moving Speed is set to the slow ramp
//!    speed, each goal is set to where the servo is now (clamped into its limits),
//!    then torque is enabled. An AX-12 with torque off does not move, so the ramp
//!    needs torque first; this order makes enabling it a non-event.
//! 4. **Ramp** the goals from that pose to the controller's step 0 at the ramp
//!    speed, then hold it for `settle_s`.
//! 5. **Run:** one SYNC_WRITE of every goal per net update (and, with a bus rate
//!    above the net rate, linearly interpolated goals between them), on an
//!    absolute schedule; monitoring reads fill the idle time.
//! 6. **Safe stop** on the end of `seconds`, the stop flag, a servo error bit, a
//!    reading out of the profile's range, or a servo that stops answering: the
//!    last goals are sent again and held for `hold_s`, then torque is turned off.
//!
//! Time: the bus's [`Clock`] is the only clock, and waiting goes through a
//! [`Sleep`], so the whole sequence runs on a fake clock in tests. All durations in
//! [`PlayConfig`] are robot time; with `speedup` F the schedule runs F times faster
//! than real time, for a simulated robot that runs F times faster too.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use controller::{Controller, ControllerError, Genome, JointLayout};
use embedded_io::{Read, ReadReady, Write};

use crate::bus::{Bus, Config, Error, ServoState};
use crate::packet::Id;
use crate::registers::PositionTicks;
use crate::startup::{self, GoalLimits, Health, Profile, ProfileError, ServoInfo, StartupError};
use crate::status::StatusError;
use crate::time::{Clock, Instant};

/// How the player runs. Durations and rates are robot time (see `speedup`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlayConfig {
    /// Goal updates per second; `None` is the genome's net update rate. Must be a
    /// whole multiple of the net rate; between net updates the goals are linearly
    /// interpolated from one net update's targets to the next.
    pub bus_rate_hz: Option<f32>,
    /// How much faster than real time the robot runs: 1 for real servos, F for a
    /// simulation that runs F times faster (it must be told the same factor).
    pub speedup: f32,
    /// Stop after this many seconds of gait; `None` runs until stopped.
    pub seconds: Option<f32>,
    /// Monitoring sweeps (every servo read once) per second. Reads only happen in
    /// the idle time between goal updates, so this is an upper bound.
    pub monitor_hz: f32,
    /// Consecutive unanswered reads after which a servo counts as gone, if it has
    /// also not answered for `silent_after_s`.
    pub max_missed_reads: u8,
    /// Seconds without an answer after which a servo counts as gone, if it has also
    /// missed `max_missed_reads` reads in a row. Both must hold, so neither a burst
    /// of misses on a loaded host nor one slow reply stops the robot.
    pub silent_after_s: f32,
    /// How long the last pose is held before torque goes off, seconds.
    pub hold_s: f32,
    /// How long step 0 is held after the ramp, before the gait starts, seconds.
    pub settle_s: f32,
}

impl Default for PlayConfig {
    fn default() -> PlayConfig {
        PlayConfig {
            bus_rate_hz: None,
            speedup: 1.0,
            seconds: None,
            monitor_hz: 5.0,
            max_missed_reads: 3,
            silent_after_s: 1.0,
            hold_s: 1.0,
            settle_s: 0.5,
        }
    }
}

/// Waits for the schedule. The player calls it with the bus's clock.
pub trait Sleep {
    /// Returns once `clock` reads `deadline` or later.
    fn sleep_until<C: Clock>(&mut self, clock: &mut C, deadline: Instant);
}

/// Busy-waits on the clock: for fake clocks that move when read.
#[derive(Clone, Copy, Debug, Default)]
pub struct Spin;

impl Sleep for Spin {
    fn sleep_until<C: Clock>(&mut self, clock: &mut C, deadline: Instant) {
        while clock.now() < deadline {}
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

impl Sleep for ThreadSleep {
    fn sleep_until<C: Clock>(&mut self, clock: &mut C, deadline: Instant) {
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

pub use crate::startup::Reading;

/// Why the player stopped. Every reason ends in the safe stop.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopReason {
    /// `seconds` of gait done.
    Finished,
    /// The stop flag was set (Ctrl-C).
    Interrupted,
    /// A servo answered with error bits (Overload, Overheating, Input Voltage, …).
    ServoError {
        /// The servo.
        id: Id,
        /// Its flags.
        error: StatusError,
    },
    /// A servo's temperature or voltage left the profile's range.
    OutOfRange {
        /// The servo.
        id: Id,
        /// What was read.
        reading: Reading,
    },
    /// A servo missed `max_missed_reads` reads in a row and has not answered for
    /// `silent_after_s`.
    Silent {
        /// The servo.
        id: Id,
    },
}

impl StopReason {
    /// The `servo-bus play` exit status for this reason.
    pub fn exit_code(&self) -> u8 {
        match self {
            StopReason::Finished => 0,
            StopReason::ServoError { .. } => 10,
            StopReason::Silent { .. } => 11,
            StopReason::OutOfRange { .. } => 12,
            StopReason::Interrupted => 130,
        }
    }
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StopReason::Finished => f.write_str("finished"),
            StopReason::Interrupted => f.write_str("interrupted"),
            StopReason::ServoError { id, error } => write!(f, "servo {id} reports {error}"),
            StopReason::OutOfRange {
                id,
                reading: Reading::Temperature(c),
            } => write!(f, "servo {id} is at {c} °C, above the profile's maximum"),
            StopReason::OutOfRange {
                id,
                reading: Reading::Voltage(v),
            } => write!(
                f,
                "servo {id} reads {}.{} V, outside the profile's range",
                v / 10,
                v % 10
            ),
            StopReason::Silent { id } => write!(f, "servo {id} stopped answering"),
        }
    }
}

/// Where the player was when the bus failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Start-up steps 1 and 2.
    Startup,
    /// Torque on and the ramp.
    Ramp,
    /// The gait.
    Run,
    /// Holding and turning torque off.
    SafeStop,
}

/// Why [`play`] could not run or could not stop safely.
#[derive(Debug)]
pub enum PlayError<E> {
    /// The genome cannot drive this layout (made for another layout or backend).
    Genome(ControllerError),
    /// A joint of the layout has a servo ID the bus cannot address.
    ServoId(u8),
    /// A [`PlayConfig`] value is unusable.
    Config(&'static str),
    /// A [`Profile`] value is unusable.
    Profile(ProfileError),
    /// A servo failed its check or configuration; nothing was moved.
    Startup(StartupError<E>),
    /// The bus failed; torque off was tried and may not have reached every servo.
    Bus {
        /// Where.
        phase: Phase,
        /// What happened.
        error: Error<E>,
    },
}

impl<E: std::fmt::Debug> std::fmt::Display for PlayError<E> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PlayError::Genome(ControllerError::Incompatible(e)) => {
                write!(f, "the genome cannot drive this robot: {e}")
            }
            PlayError::Genome(e) => write!(f, "the genome cannot drive this robot: {e}"),
            PlayError::ServoId(id) => write!(f, "the layout names servo ID {id}, not 0-253"),
            PlayError::Config(what) => write!(f, "{what}"),
            PlayError::Profile(e) => write!(f, "{e}"),
            PlayError::Startup(e) => write!(f, "start-up: {e}"),
            PlayError::Bus { phase, error } => write!(f, "{phase:?}: {error}"),
        }
    }
}

impl<E: std::fmt::Debug> std::error::Error for PlayError<E> {}

impl<E> From<StartupError<E>> for PlayError<E> {
    fn from(e: StartupError<E>) -> Self {
        PlayError::Startup(e)
    }
}

/// One monitoring read.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Wall time since the gait started (negative during the ramp), seconds.
    pub wall_s: f64,
    /// Robot time since the gait started: `wall_s · speedup`.
    pub robot_s: f64,
    /// The servo.
    pub id: Id,
    /// The goal last sent to it.
    pub goal: PositionTicks,
    /// What it read back.
    pub state: ServoState,
}

impl Sample {
    /// The CSV header matching [`Sample::csv_row`].
    pub const CSV_HEADER: &'static str = "wall_s,robot_s,id,goal,position,position_rad,speed_raw,load_raw,load_fraction,voltage_v,temperature_c";

    /// One CSV line, without the newline.
    pub fn csv_row(&self) -> String {
        let s = &self.state;
        format!(
            "{:.6},{:.6},{},{},{},{:.5},{},{},{:.4},{:.1},{}",
            self.wall_s,
            self.robot_s,
            self.id.raw(),
            self.goal.0,
            s.position.0,
            s.position.to_radians(),
            s.speed.0,
            s.load.0,
            s.load.fraction(),
            s.voltage.volts(),
            s.temperature.0
        )
    }
}

/// What happened, as it happens.
#[derive(Clone, Copy, Debug)]
pub enum Event<'a> {
    /// A servo passed its check.
    Checked(&'a ServoInfo),
    /// Every servo is configured.
    Configured,
    /// Torque is on and the ramp to step 0 starts.
    Ramp {
        /// Its length, robot seconds.
        seconds: f32,
    },
    /// The gait starts.
    Running {
        /// Net updates per second.
        net_rate_hz: f32,
        /// Goal updates per second.
        bus_rate_hz: f32,
    },
    /// A monitoring read.
    Sample(&'a Sample),
    /// The safe stop starts.
    Stopping(StopReason),
}

/// Lateness of the goal writes against their schedule, gait only.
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
    /// Interpolated writes skipped because their slot had already passed.
    pub skipped: u64,
}

impl Timing {
    fn from_lateness(mut micros: Vec<u32>, overruns: u64, skipped: u64) -> Timing {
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

/// What [`play`] did.
#[derive(Clone, Debug, PartialEq)]
pub struct Report {
    /// Why it stopped.
    pub reason: StopReason,
    /// What the start-up check found, in layout order.
    pub servos: Vec<ServoInfo>,
    /// The goal limits used, in layout order.
    pub limits: Vec<GoalLimits>,
    /// Net updates sent after step 0.
    pub net_updates: u64,
    /// Goal SYNC_WRITEs of the gait (step 0 included).
    pub goal_writes: u64,
    /// Monitoring reads that answered, ramp included.
    pub samples: u64,
    /// Monitoring reads that answered during the gait.
    pub gait_samples: u64,
    /// Monitoring reads that got no usable answer.
    pub missed_reads: u64,
    /// Length of the ramp, robot seconds.
    pub ramp_s: f32,
    /// Wall time of the gait.
    pub wall: Duration,
    /// Schedule lateness of the gait's goal writes.
    pub timing: Timing,
}

impl Report {
    /// Monitoring sweeps per robot second achieved during the gait.
    pub fn sweeps_per_s(&self, speedup: f32) -> f64 {
        let robot = self.wall.as_secs_f64() * f64::from(speedup);
        if robot <= 0.0 || self.servos.is_empty() {
            return 0.0;
        }
        self.gait_samples as f64 / self.servos.len() as f64 / robot
    }
}

/// Runs a genome on the servos of `layout`: start-up, ramp, gait, safe stop.
///
/// Returns the report once the safe stop is done, whatever the reason; errors
/// before anything moved ([`PlayError::Genome`], [`PlayError::Startup`], …) and bus
/// failures (after which torque off is still tried) are errors.
///
/// `stop` is polled before every goal write: set it from a Ctrl-C handler.
#[allow(clippy::too_many_arguments)]
pub fn play<T, C, S, const J: usize>(
    bus: &mut Bus<T, C>,
    genome: &Genome,
    layout: &JointLayout<J>,
    profile: &Profile,
    config: &PlayConfig,
    sleep: &mut S,
    stop: &AtomicBool,
    observe: &mut dyn FnMut(Event<'_>),
) -> Result<Report, PlayError<T::Error>>
where
    T: Read + Write + ReadReady,
    C: Clock,
    S: Sleep,
{
    let mut controller = Controller::new(genome, layout).map_err(PlayError::Genome)?;
    profile.validate().map_err(PlayError::Profile)?;
    let net_rate = f64::from(controller.net_rate_hz());
    let sub = interpolation_steps(net_rate, config)?;
    let bus_rate = net_rate * sub as f64;
    let mut ids = [Id::BROADCAST; J];
    for (id, joint) in ids.iter_mut().zip(&layout.joints) {
        *id = Id::servo(joint.servo_id).map_err(|_| PlayError::ServoId(joint.servo_id))?;
    }

    // 1. Check every servo before anything is written.
    let ranges = core::array::from_fn(|k| (layout.joints[k].min_rad, layout.joints[k].max_rad));
    let checked = startup::check_all(bus, &ids, &ranges, profile, &mut |info| {
        observe(Event::Checked(info))
    })?;
    // 2. Configure.
    startup::configure_all(bus, &checked.servos, profile)?;
    observe(Event::Configured);

    let mut p = Player {
        bus,
        sleep,
        stop,
        observe,
        ids,
        limits: checked.limits,
        goals: [PositionTicks::CENTER; J],
        profile: *profile,
        speedup: f64::from(config.speedup),
        monitor_hz: f64::from(config.monitor_hz),
        max_missed: config.max_missed_reads.max(1),
        credit: 0.0,
        next_read: 0,
        missed: [0; J],
        answered: [Instant::ZERO; J],
        silent_after: Duration::ZERO,
        read_cost: Duration::from_micros(500),
        gait_origin: Instant::ZERO,
        samples: 0,
        gait_samples: 0,
        missed_reads: 0,
    };
    p.silent_after = p.wall(f64::from(config.silent_after_s));
    p.answered = [p.bus.clock_mut().now(); J];

    let start = checked.start_rad();
    let step0 = *controller.targets();
    let ramp_s = profile.ramp_s(&start, &step0);

    let outcome = run_all(
        &mut p,
        &mut controller,
        config,
        &start,
        &step0,
        ramp_s,
        bus_rate,
        sub,
    );
    let (reason, run) = match outcome {
        Ok(x) => x,
        Err((phase, error)) => {
            // The link failed: try to leave the servos limp anyway.
            let _ = p.torque_off();
            return Err(PlayError::Bus { phase, error });
        }
    };
    (p.observe)(Event::Stopping(reason));
    p.safe_stop(config.hold_s).map_err(|error| PlayError::Bus {
        phase: Phase::SafeStop,
        error,
    })?;
    Ok(Report {
        reason,
        servos: checked.servos.to_vec(),
        limits: checked.limits.to_vec(),
        net_updates: run.net_updates,
        goal_writes: run.writes,
        samples: p.samples,
        gait_samples: p.gait_samples,
        missed_reads: p.missed_reads,
        ramp_s,
        wall: run.wall,
        timing: run.timing,
    })
}

/// How many goal writes per net update the bus rate asks for.
fn interpolation_steps<E>(net_rate: f64, config: &PlayConfig) -> Result<u64, PlayError<E>> {
    let ok = |x: f32| x.is_finite() && x > 0.0;
    if !ok(config.speedup) || config.speedup > 1000.0 {
        return Err(PlayError::Config("speedup must be in (0, 1000]"));
    }
    if !ok(config.monitor_hz) {
        return Err(PlayError::Config(
            "the monitoring rate must be positive: without it no fault is noticed",
        ));
    }
    if config.seconds.is_some_and(|s| !(s.is_finite() && s >= 0.0)) {
        return Err(PlayError::Config("seconds must be a number >= 0"));
    }
    let non_negative = |x: f32| x.is_finite() && x >= 0.0;
    if !(non_negative(config.hold_s)
        && non_negative(config.settle_s)
        && non_negative(config.silent_after_s))
    {
        return Err(PlayError::Config("hold and settle times must be >= 0"));
    }
    let Some(bus_rate) = config.bus_rate_hz else {
        return Ok(1);
    };
    if !ok(bus_rate) {
        return Err(PlayError::Config("the bus rate must be positive"));
    }
    let ratio = f64::from(bus_rate) / net_rate;
    let sub = ratio.round();
    if !(1.0..=100.0).contains(&sub) || (ratio - sub).abs() > 1e-3 {
        return Err(PlayError::Config(
            "the bus rate must be 1 to 100 times the genome's net update rate",
        ));
    }
    Ok(sub as u64)
}

struct RunResult {
    net_updates: u64,
    writes: u64,
    wall: Duration,
    timing: Timing,
}

type Failed<E> = (Phase, Error<E>);

#[allow(clippy::too_many_arguments)]
fn run_all<T, C, S, const J: usize>(
    p: &mut Player<'_, T, C, S, J>,
    controller: &mut Controller<J>,
    config: &PlayConfig,
    start: &[f32; J],
    step0: &[f32; J],
    ramp_s: f32,
    bus_rate: f64,
    sub: u64,
) -> Result<(StopReason, RunResult), Failed<T::Error>>
where
    T: Read + Write + ReadReady,
    C: Clock,
    S: Sleep,
{
    let empty = RunResult {
        net_updates: 0,
        writes: 0,
        wall: Duration::ZERO,
        timing: Timing::default(),
    };
    // 3. Hold where the servos stand, slowly, then torque on.
    let ramp = |e| (Phase::Ramp, e);
    p.goals =
        startup::hold_and_torque_on(p.bus, &p.ids, &p.limits, start, &p.profile).map_err(ramp)?;
    (p.observe)(Event::Ramp { seconds: ramp_s });

    // 4. Ramp to step 0, then settle on it.
    let period = 1.0 / bus_rate;
    let ramp_slots = (f64::from(ramp_s) / period).ceil().max(1.0) as u64;
    let settle_slots = (f64::from(config.settle_s) / period).ceil() as u64;
    p.gait_origin = p.bus.clock_mut().now() + p.wall(period * (ramp_slots + settle_slots) as f64);
    let limits = p.limits;
    let mut ramp_goals = |k: u64| -> [PositionTicks; J] {
        let f = ((k + 1) as f32 / ramp_slots as f32).min(1.0);
        startup::ramp_goals(&limits, start, step0, f)
    };
    let phase = p
        .drive(ramp_slots + settle_slots, period, None, &mut ramp_goals)
        .map_err(ramp)?;
    if let Some(reason) = phase.stopped {
        return Ok((reason, empty));
    }
    startup::set_moving_speed(p.bus, &p.ids, p.profile.moving_speed).map_err(ramp)?;

    // 5. The gait: slot k is net update k / sub, j = k % sub interpolation steps on.
    (p.observe)(Event::Running {
        net_rate_hz: (bus_rate / sub as f64) as f32,
        bus_rate_hz: bus_rate as f32,
    });
    let slots = config
        .seconds
        .map(|s| (f64::from(s) * bus_rate / sub as f64).ceil() as u64 * sub + 1);
    let mut current = *controller.targets();
    let mut next = *controller.step();
    let mut loaded = 0u64;
    let mut gait = |k: u64| -> [PositionTicks; J] {
        let n = k / sub;
        while loaded < n {
            current = next;
            next = *controller.step();
            loaded += 1;
        }
        let f = (k % sub) as f32 / sub as f32;
        core::array::from_fn(|j| {
            let rad = if f == 0.0 {
                current[j]
            } else {
                current[j] + (next[j] - current[j]) * f
            };
            limits[j].goal(rad)
        })
    };
    let run = p
        .drive(slots.unwrap_or(u64::MAX), period, Some(sub), &mut gait)
        .map_err(|e| (Phase::Run, e))?;
    let net_updates = run.last_slot.map_or(0, |k| k / sub);
    let timing = Timing::from_lateness(run.lateness, run.overruns, run.skipped);
    Ok((
        run.stopped.unwrap_or(StopReason::Finished),
        RunResult {
            net_updates,
            writes: run.writes,
            wall: run.wall,
            timing,
        },
    ))
}

struct Drive {
    stopped: Option<StopReason>,
    last_slot: Option<u64>,
    writes: u64,
    lateness: Vec<u32>,
    overruns: u64,
    skipped: u64,
    wall: Duration,
}

struct Player<'a, T, C, S, const J: usize> {
    bus: &'a mut Bus<T, C>,
    sleep: &'a mut S,
    stop: &'a AtomicBool,
    observe: &'a mut dyn FnMut(Event<'_>),
    ids: [Id; J],
    limits: [GoalLimits; J],
    /// The goals last sent.
    goals: [PositionTicks; J],
    profile: Profile,
    speedup: f64,
    monitor_hz: f64,
    max_missed: u8,
    /// Reads owed to the monitoring rate, at most one sweep.
    credit: f64,
    next_read: usize,
    missed: [u8; J],
    /// When each servo last answered a monitoring read (or monitoring began).
    answered: [Instant; J],
    silent_after: Duration,
    /// How long a read takes, a slowly decaying maximum.
    read_cost: Duration,
    gait_origin: Instant,
    samples: u64,
    gait_samples: u64,
    missed_reads: u64,
}

impl<T, C, S, const J: usize> Player<'_, T, C, S, J>
where
    T: Read + Write + ReadReady,
    C: Clock,
    S: Sleep,
{
    /// Wall time for `robot_s` seconds of robot time.
    fn wall(&self, robot_s: f64) -> Duration {
        Duration::from_secs_f64((robot_s / self.speedup).max(0.0))
    }

    fn send(&mut self, goals: &[PositionTicks; J]) -> Result<(), Error<T::Error>> {
        startup::send_goals(self.bus, &self.ids, goals)?;
        self.goals = *goals;
        Ok(())
    }

    /// `slots` goal writes, one every `period` robot seconds on an absolute schedule
    /// from now (deadline k = start + k · period, so lateness never accumulates),
    /// goals from `goals(k)`. Monitoring reads fill the time between.
    ///
    /// `gait` is `Some(sub)` for the gait: its lateness is measured, and only the
    /// interpolated slots (k not a multiple of `sub`) may be skipped when already
    /// past; net updates are always sent, late or not, so the gait stays the same.
    /// Without it (the ramp) any slot but the last may be skipped.
    fn drive(
        &mut self,
        slots: u64,
        period: f64,
        gait: Option<u64>,
        goals: &mut dyn FnMut(u64) -> [PositionTicks; J],
    ) -> Result<Drive, Error<T::Error>> {
        let origin = self.bus.clock_mut().now();
        let mut d = Drive {
            stopped: None,
            last_slot: None,
            writes: 0,
            lateness: Vec::new(),
            overruns: 0,
            skipped: 0,
            wall: Duration::ZERO,
        };
        let bus_period = self.wall(period);
        let mut last_credit_at = origin;
        let mut k = 0u64;
        while k < slots {
            let deadline = origin + self.wall(period * k as f64);
            let next_deadline = origin + self.wall(period * (k + 1) as f64);
            // Monitoring in the idle time before this slot.
            loop {
                let now = self.bus.clock_mut().now();
                let dt = (now - last_credit_at).as_secs_f64() * self.speedup;
                last_credit_at = now;
                self.credit = (self.credit + dt * self.monitor_hz * J as f64).min(J as f64);
                if self.credit < 1.0 || now + self.read_cost >= deadline {
                    // Forget a slow read by time too, not only by later reads: one
                    // stall must not leave monitoring (and fault detection) off.
                    self.read_cost = self.read_cost.mul_f64(0.9).min(bus_period / 2);
                    break;
                }
                self.credit -= 1.0;
                if let Some(reason) = self.monitor_one(now, deadline)? {
                    d.stopped = Some(reason);
                    d.wall = self.bus.clock_mut().now() - origin;
                    return Ok(d);
                }
            }
            self.sleep.sleep_until(self.bus.clock_mut(), deadline);
            if self.stop.load(Ordering::Relaxed) {
                d.stopped = Some(StopReason::Interrupted);
                break;
            }
            let now = self.bus.clock_mut().now();
            let skippable = k + 1 < slots && gait.is_none_or(|sub| k % sub != 0);
            if skippable && now >= next_deadline {
                d.skipped += 1;
                k += 1;
                continue;
            }
            let late = now - deadline;
            if late >= bus_period {
                d.overruns += 1;
            }
            let g = goals(k);
            self.send(&g)?;
            d.writes += 1;
            d.last_slot = Some(k);
            if gait.is_some() {
                d.lateness
                    .push(u32::try_from(late.as_micros()).unwrap_or(u32::MAX));
            }
            k += 1;
        }
        d.wall = self.bus.clock_mut().now() - origin;
        Ok(d)
    }

    /// Reads the next servo in turn; a reason to stop if it is unwell or gone.
    ///
    /// The read may not hold up the goal write at `deadline` for long: its reply
    /// margin is cut to the time left (but at least twice what reads take), and it
    /// is not retried. A read that misses counts toward `max_missed_reads`.
    fn monitor_one(
        &mut self,
        started: Instant,
        deadline: Instant,
    ) -> Result<Option<StopReason>, Error<T::Error>> {
        let k = self.next_read % J.max(1);
        self.next_read = (k + 1) % J.max(1);
        let id = self.ids[k];
        let full = *self.bus.config();
        let slack = deadline - started;
        self.bus.set_config(Config {
            margin: full.margin.min(slack.max(2 * self.read_cost)),
            retries: 0,
            ..full
        });
        let result = self.bus.read_state(id);
        self.bus.set_config(full);
        let now = self.bus.clock_mut().now();
        let cost = now - started;
        // A slowly decaying maximum: one slow read makes the next few wait for
        // a wider gap, without one hiccup blocking monitoring for good.
        self.read_cost = cost.max(self.read_cost.mul_f64(0.99));
        match self.profile.judge(result)? {
            Health::Well(state) => {
                self.sample(k, now, state);
                Ok(None)
            }
            Health::OutOfRange { state, reading } => {
                self.sample(k, now, state);
                Ok(Some(StopReason::OutOfRange { id, reading }))
            }
            Health::Error(error) => Ok(Some(StopReason::ServoError { id, error })),
            Health::Missed => self.note_miss(k, now),
        }
    }

    /// Servo `k` answered at `now` with `state`: it is counted and observed.
    fn sample(&mut self, k: usize, now: Instant, state: ServoState) {
        self.missed[k] = 0;
        self.answered[k] = now;
        self.samples += 1;
        if now >= self.gait_origin {
            self.gait_samples += 1;
        }
        let wall_s = now.total_micros() as f64 / 1e6 - self.gait_origin.total_micros() as f64 / 1e6;
        let sample = Sample {
            wall_s,
            robot_s: wall_s * self.speedup,
            id: self.ids[k],
            goal: self.goals[k],
            state,
        };
        (self.observe)(Event::Sample(&sample));
    }

    fn note_miss(&mut self, k: usize, now: Instant) -> Result<Option<StopReason>, Error<T::Error>> {
        self.missed[k] = self.missed[k].saturating_add(1);
        self.missed_reads += 1;
        let gone = self.missed[k] >= self.max_missed && now - self.answered[k] >= self.silent_after;
        Ok(gone.then_some(StopReason::Silent { id: self.ids[k] }))
    }

    /// Sends the last goals again, holds them for `hold_s`, then torque off.
    fn safe_stop(&mut self, hold_s: f32) -> Result<(), Error<T::Error>> {
        let goals = self.goals;
        let held = self.send(&goals);
        let until = self.bus.clock_mut().now() + self.wall(f64::from(hold_s));
        self.sleep.sleep_until(self.bus.clock_mut(), until);
        let off = self.torque_off();
        held.and(off)
    }

    /// Torque off for every servo: [`startup::torque_off_all`].
    fn torque_off(&mut self) -> Result<(), Error<T::Error>> {
        startup::torque_off_all(self.bus, &self.ids)
    }
}
