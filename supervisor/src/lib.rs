//! The one sequence that walks a robot of AX-12As from a genome, on a PC (the `play`
//! crate) and on a microcontroller (`firmware/walker`):
//!
//! 1. **Check** every servo of the layout ([`servo_bus::startup::check_all`]: PING, model,
//!    voltage, temperature, angle limits); nothing is written until all pass.
//! 2. **Configure** each from the [`Profile`] ([`servo_bus::startup::configure_all`]).
//! 3. **Hold, torque on:** Moving Speed slow, each goal where the servo stands,
//!    then torque on ([`servo_bus::startup::hold_and_torque_on`]).
//! 4. **Ramp** the goals from that pose to the controller's step 0 at the
//!    profile's ramp speed, then hold step 0 for [`Settings::settle_s`].
//! 5. **Run:** at the first gait slot the profile's Moving Speed, then step 0;
//!    then one controller step per net update, each a SYNC_WRITE of Goal Position
//!    (with a bus rate above the net rate, linearly interpolated goals between
//!    them). Monitoring reads ([`Monitoring`]) watch the servos between writes.
//!    A closed-loop genome reads its sensors before every net update
//!    ([`run_sensed`], [`sensing`]): the IMU (found after the servo checks, its gyro
//!    bias measured with the servos holding where they stand, before the ramp) and both ankles' Present Load.
//! 6. **Safe stop** on the end of the run, the stop flag, a servo error bit, a
//!    reading out of the profile's range, a silent servo or failed sensors: the last
//!    goals again, held for [`Settings::hold_s`], then torque off (a broadcast, then
//!    each servo).
//!
//! Every goal is [`GoalLimits::goal`] of a controller target, so a PC and a
//! Cortex-M put the same ticks on the wire for the same genome.
//!
//! Time: the bus's [`Clock`] is the only clock. Every write has a deadline on one
//! absolute schedule (slot k at `origin + k · period`, so lateness never
//! accumulates), and waiting for a deadline goes through a [`Pace`], the one thing
//! a board or a host supplies besides the bus. All durations in [`Settings`] are
//! robot time; with [`Settings::speedup`] F the schedule runs F times faster than
//! real time, for a simulated robot that runs F times faster too.
//!
//! The choices where the player and the firmware used to differ, made once here:
//!
//! - **Hold before torque off: 1.0 s** ([`Settings::default`]), the player's. The
//!   servos reach the last goal at full speed in a tenth of that; the rest keeps
//!   the robot standing long enough for a person to catch it before it goes limp.
//!   The firmware's 0.5 s saved nothing a robot needs.
//! - **A silent servo is one that missed [`Settings::max_missed_reads`] reads in a
//!   row *and* has not answered for [`Settings::silent_after_s`]**, the player's
//!   rule. Misses alone depend on how often a servo is read (a monitoring rate, a
//!   net rate, a layout size); the time makes the rule mean the same on every bus,
//!   and the count keeps one slow reply from stopping the robot.
//! - **Ramp and settle lengths are rounded up to whole bus periods**, at least one
//!   ramp slot: the ramp is never shorter (so never faster) than
//!   [`Profile::ramp_s`] asks, and no longer than needed. The firmware's
//!   `floor + 1` added a whole slot whenever the length was already whole.
#![doc = include_str!("../README.md")]
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

mod run;
pub mod sensing;

use core::fmt;
use core::time::Duration;

use controller::{ControllerError, GenomeFileError};
use servo_bus::bus::ServoState;
use servo_bus::startup::{GoalLimits, Profile, ProfileError, ServoInfo, StartupError};
use servo_bus::{Clock, Id, Instant, PositionTicks, StatusError};

use crate::sensing::{SensorFault as Fault, SensorStats as Stats};

pub use run::{run, run_file, run_file_sensed, run_sensed};
pub use sensing::{
    BusImu, GyroSum, ImuError, ImuSample, ImuSource, SensorFault, SensorStats, Sensors,
};
pub use servo_bus::startup::Reading;

/// Waits for the schedule: the one thing besides the bus that a host or a board
/// supplies. The supervisor calls it with the bus's clock before every goal write
/// and for the hold of the safe stop.
pub trait Pace {
    /// Returns once `clock` reads `deadline` or later.
    fn wait_until<C: Clock>(&mut self, clock: &mut C, deadline: Instant);
}

/// Busy-waits on the clock: for fake clocks that move when read, and boards that
/// have nothing better to do.
#[derive(Clone, Copy, Debug, Default)]
pub struct Spin;

impl Pace for Spin {
    fn wait_until<C: Clock>(&mut self, clock: &mut C, deadline: Instant) {
        while clock.now() < deadline {}
    }
}

/// When the servos are read back during the ramp and the gait, to see a fault.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Monitoring {
    /// One read right after every goal write, servo after servo, whatever the time
    /// left before the next deadline: a fault is seen within one sweep of the layout
    /// (J writes), and the bus load is fixed. For a board whose bus period is long
    /// against a read (the firmware: 19 reads of ~1 ms in a 100 ms net period).
    AfterEachWrite,
    /// Up to `sweeps_hz` sweeps (every servo read once) per robot second, only in
    /// the idle time before the next deadline: a read that would not finish before
    /// it is put off, its reply wait is cut to the time left, and it is not
    /// retried. For a host whose bus rate may leave little idle time (the player).
    Rate {
        /// Sweeps per robot second, an upper bound.
        sweeps_hz: f32,
    },
}

/// How a walk is run. Durations and rates are robot time (see `speedup`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    /// Servo set-up and health limits.
    pub profile: Profile,
    /// Goal updates per second; `None` is the genome's net update rate. Must be a
    /// whole multiple (1 to 100) of the net rate; between net updates the goals
    /// are linearly interpolated from one net update's targets to the next.
    pub bus_rate_hz: Option<f32>,
    /// How much faster than real time the robot runs: 1 for real servos, F for a
    /// simulation that runs F times faster (it must be told the same factor).
    pub speedup: f32,
    /// Net updates after step 0 before a normal stop; `None` runs until stopped.
    pub net_updates: Option<u64>,
    /// When the servos are read back.
    pub monitoring: Monitoring,
    /// Consecutive unanswered reads after which a servo counts as gone, if it has
    /// also not answered for `silent_after_s`.
    pub max_missed_reads: u8,
    /// Seconds without an answer after which a servo counts as gone, if it has also
    /// missed `max_missed_reads` reads in a row.
    pub silent_after_s: f32,
    /// How long the last goals are held before torque goes off, seconds.
    pub hold_s: f32,
    /// How long step 0 is held after the ramp, before the gait starts, seconds.
    pub settle_s: f32,
}

impl Default for Settings {
    /// The profile's defaults, the genome's net rate, real time, no end, 5 sweeps a
    /// second, silent after 3 misses and 1 s, 1 s hold, 0.5 s settle.
    fn default() -> Settings {
        Settings {
            profile: Profile::default(),
            bus_rate_hz: None,
            speedup: 1.0,
            net_updates: None,
            monitoring: Monitoring::Rate { sweeps_hz: 5.0 },
            max_missed_reads: 3,
            silent_after_s: 1.0,
            hold_s: 1.0,
            settle_s: 0.5,
        }
    }
}

/// Why the gait stopped. Every reason ends in the safe stop.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopReason {
    /// [`Settings::net_updates`] were sent.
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
    /// A servo missed [`Settings::max_missed_reads`] reads in a row and has not
    /// answered for [`Settings::silent_after_s`].
    Silent {
        /// The servo.
        id: Id,
    },
    /// A closed-loop genome's sensors failed ([`sensing`]): the IMU or an ankle load
    /// missed two reads in a row, or the IMU read garbage or reported an error.
    Sensor(Fault),
}

impl fmt::Display for StopReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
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
            StopReason::Sensor(fault) => write!(f, "sensors failed: {fault}"),
        }
    }
}

/// Where the sequence was when the bus failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Holding the present pose, torque on, the ramp and the settle.
    Ramp,
    /// The gait.
    Run,
    /// Holding and turning torque off.
    SafeStop,
}

/// Why a walk could not start or could not stop safely.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Error<E> {
    /// The genome file is corrupt or not for this layout ([`run_file`]): nothing was
    /// sent.
    Genome(GenomeFileError),
    /// The genome cannot drive this layout (made for another layout or backend):
    /// nothing was sent.
    Controller(ControllerError),
    /// A [`Settings`] value is unusable: nothing was sent.
    Settings(&'static str),
    /// A [`Profile`] value is unusable: nothing was sent.
    Profile(ProfileError),
    /// A joint of the layout names a servo ID the bus cannot address.
    ServoId(u8),
    /// A servo failed its check or configuration; torque was not turned on.
    Startup(StartupError<E>),
    /// A closed-loop genome's IMU is missing or is not an IMU ([`ImuSource::start`]);
    /// torque was not turned on.
    Sensor(Fault),
    /// The bus failed; torque off was tried and may not have reached every servo.
    Bus {
        /// When.
        phase: Phase,
        /// What.
        error: servo_bus::Error<E>,
    },
}

impl<E: fmt::Debug> fmt::Display for Error<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Genome(e) => write!(f, "embedded genome refused: {e}"),
            Error::Controller(e) => write!(f, "the genome cannot drive this robot: {e}"),
            Error::Settings(what) => f.write_str(what),
            Error::Profile(e) => write!(f, "{e}"),
            Error::ServoId(id) => write!(f, "the layout names servo ID {id}, not 0-253"),
            Error::Startup(e) => write!(f, "start-up: {e}"),
            Error::Sensor(e) => write!(f, "start-up: {e}"),
            Error::Bus { phase, error } => write!(f, "bus failed during {phase:?}: {error}"),
        }
    }
}

impl<E: fmt::Debug> core::error::Error for Error<E> {}

impl<E> From<StartupError<E>> for Error<E> {
    fn from(e: StartupError<E>) -> Self {
        Error::Startup(e)
    }
}

/// One monitoring read that was answered.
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

/// What happens, as it happens.
#[derive(Clone, Copy, Debug)]
pub enum Event<'a> {
    /// A servo passed its check.
    Checked(&'a ServoInfo),
    /// Every servo is configured.
    Configured,
    /// Torque is on and the ramp to step 0 starts.
    Ramp {
        /// Its length, robot seconds ([`Profile::ramp_s`]).
        seconds: f32,
        /// Bus periods it takes, rounded up.
        slots: u64,
    },
    /// The gait starts.
    Running {
        /// Net updates per second.
        net_rate_hz: f32,
        /// Goal updates per second.
        bus_rate_hz: f32,
    },
    /// A gait goal write went out this long after its deadline.
    Wrote {
        /// Lateness against the schedule, wall time.
        late: Duration,
    },
    /// A monitoring read was answered.
    Sample(&'a Sample),
    /// The gyro bias was measured (closed-loop genomes), with the servos holding where
    /// they stand, just after torque on and before the ramp.
    GyroBias {
        /// The bias given to the controller, raw.
        raw: [i16; 3],
        /// Readings averaged.
        samples: u16,
    },
    /// The sensors were read for a net update (closed-loop genomes): what the
    /// controller steps with next.
    Sensed {
        /// The readings, heading setpoint included.
        sensors: &'a Sensors,
        /// Bus time of the reads.
        bus_time: Duration,
        /// Whether a read missed and its last good value was used instead.
        reused: bool,
    },
    /// The gait stopped; the safe stop follows.
    Stopping(StopReason),
}

/// What a walk did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Report<const J: usize> {
    /// Why it stopped.
    pub reason: StopReason,
    /// What the start-up check found, in layout order.
    pub servos: [ServoInfo; J],
    /// The goal limits used, in layout order.
    pub limits: [GoalLimits; J],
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
    /// Length of the ramp, robot seconds ([`Profile::ramp_s`]).
    pub ramp_s: f32,
    /// Bus periods of the ramp.
    pub ramp_slots: u64,
    /// Wall time of the gait.
    pub wall: Duration,
    /// The latest gait goal write, against its deadline.
    pub max_late: Duration,
    /// Gait goal writes later than one whole bus period.
    pub overruns: u64,
    /// Interpolated or ramp writes skipped because their slot had already passed
    /// (net updates are always sent, late or not).
    pub skipped: u64,
    /// The sensor reads, for a closed-loop genome; `None` for an open-loop one, which
    /// reads no sensor.
    pub sensors: Option<Stats>,
}

impl<const J: usize> Report<J> {
    /// Monitoring sweeps per robot second achieved during the gait.
    pub fn sweeps_per_s(&self, speedup: f32) -> f64 {
        let robot = self.wall.as_secs_f64() * f64::from(speedup);
        if robot <= 0.0 || J == 0 {
            return 0.0;
        }
        self.gait_samples as f64 / J as f64 / robot
    }
}
