//! The board-independent half of the walking firmware: everything between "the
//! genome bytes are in flash" and "the servos are limp again", generic over an
//! [`embedded_io`] UART (inside a [`servo_bus::Bus`]), a [`servo_bus::Clock`] and a
//! [`Ticker`]. A board supplies those three and calls [`walk`].
//!
//! The order is the host player's (`servo-bus play`), on the same `servo_bus::startup`
//! functions:
//!
//! 1. **Genome check:** the embedded bytes must parse for the layout
//!    ([`controller::GenomeFile::parse_for`]: magic, version, layout fingerprint,
//!    checksum); a corrupt genome is refused before a byte goes on the bus.
//! 2. **Check** every servo of the layout (PING, model, voltage, temperature, angle
//!    limits) with [`startup::check_servo`]; nothing is written until all pass.
//! 3. **Configure** each with [`startup::configure_servo`].
//! 4. **Hold, torque on, ramp:** goals = present positions at the slow ramp speed,
//!    torque on, then goals interpolated to the controller's step 0.
//! 5. **Run:** the profile's Moving Speed and step 0 at the first [`Ticker`] tick,
//!    then one controller step per tick, at the genome's net rate, each a SYNC_WRITE
//!    of Goal Position; between writes one servo is read (round robin) so a servo
//!    error is seen within one sweep of the layout.
//! 6. **Safe stop** on a servo error, a reading outside the profile (temperature,
//!    voltage), a silent servo or the end of the run: the last goals again, held for
//!    [`Settings::hold_s`], then torque off.
//!
//! Goals are [`GoalLimits::goal`] of the controller's targets, exactly as `play`
//! computes them, so the wire carries the same ticks as the host player.
#![doc = include_str!("../README.md")]
#![no_std]
#![warn(missing_docs)]

#[cfg(feature = "systick")]
pub mod systick;

/// The genome, flashed unchanged: `controller/tests/golden/genome.bin`, or that file
/// with one byte flipped under the `corrupt-genome` feature (see build.rs).
pub static GENOME: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/genome.bin"));

use core::fmt;

use controller::{Controller, ControllerError, GenomeFile, GenomeFileError, JointLayout};
use embedded_io::{Read, ReadReady, Write};
use servo_bus::startup::{self, GoalLimits, Health, Profile, ProfileError, Reading, StartupError};
use servo_bus::{Bus, Clock, Error, Id, PositionTicks, StatusError};

/// The board's timer that paces the controller.
pub trait Ticker {
    /// Starts ticking at `hz`; the first tick is one period from now.
    fn start(&mut self, hz: f32);
    /// Blocks until the next tick. Returns how many ticks were missed since the last
    /// call (0 when on time): a late caller does not get a burst of catch-up ticks.
    fn wait(&mut self) -> u32;
}

/// How a walk is run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    /// Servo set-up and health limits (the host player's defaults by default).
    pub profile: Profile,
    /// Net updates to run before a normal stop; `None` runs until a fault.
    pub net_updates: Option<u32>,
    /// How long step 0 is held after the ramp before the gait starts, seconds
    /// (rounded up to whole ticks; `servo-bus play`'s default, 0.5 s).
    pub settle_s: f32,
    /// How long the last goals are held before torque off at a safe stop, seconds
    /// (rounded up to whole ticks of the net rate).
    pub hold_s: f32,
    /// Consecutive unanswered monitoring reads of one servo that stop the walk.
    pub max_missed_reads: u8,
}

impl Default for Settings {
    fn default() -> Settings {
        Settings {
            profile: Profile::default(),
            net_updates: None,
            settle_s: 0.5,
            hold_s: 0.5,
            max_missed_reads: 3,
        }
    }
}

/// Why the gait stopped (a safe stop followed).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopReason {
    /// [`Settings::net_updates`] were sent.
    Finished,
    /// A servo reported error bits (Overload, Overheating, Input Voltage, …).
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
    /// A servo missed [`Settings::max_missed_reads`] reads in a row.
    Silent {
        /// The servo.
        id: Id,
    },
}

/// What a completed walk did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Report {
    /// Why it stopped.
    pub reason: StopReason,
    /// Net updates sent after step 0.
    pub net_updates: u32,
    /// Ramp ticks from the present pose to step 0.
    pub ramp_ticks: u32,
    /// Ticks the loop was late for.
    pub missed_ticks: u32,
    /// Monitoring reads that were not answered.
    pub missed_reads: u32,
}

/// The phase a bus failure happened in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Holding the present pose, torque on and the ramp.
    Ramp,
    /// The gait.
    Run,
    /// Hold and torque off.
    SafeStop,
}

/// Why the firmware refuses to walk or could not finish.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum WalkError<E> {
    /// The embedded genome is corrupt or not for this layout: nothing was sent.
    Genome(GenomeFileError),
    /// The genome parses but the controller refuses it.
    Controller(ControllerError),
    /// The profile has an unusable field.
    Profile(ProfileError),
    /// A layout joint names a servo ID the bus cannot address.
    ServoId(u8),
    /// A servo failed its check or configuration; torque was not turned on.
    Startup(StartupError<E>),
    /// The link failed; torque off was tried anyway.
    Bus {
        /// When.
        phase: Phase,
        /// What.
        error: Error<E>,
    },
}

impl<E: fmt::Debug> fmt::Display for WalkError<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            WalkError::Genome(e) => write!(f, "embedded genome refused: {e}"),
            WalkError::Controller(e) => write!(f, "controller refused the genome: {e}"),
            WalkError::Profile(e) => write!(f, "{e}"),
            WalkError::ServoId(id) => write!(f, "layout names servo {id}, not a servo ID"),
            WalkError::Startup(e) => write!(f, "start-up: {e}"),
            WalkError::Bus { phase, error } => write!(f, "bus failed during {phase:?}: {error}"),
        }
    }
}

impl<E: fmt::Debug> core::error::Error for WalkError<E> {}

/// What happens, as it happens, for a board's log.
#[derive(Clone, Copy, Debug)]
pub enum Event {
    /// The genome passed; the controller runs at this net rate.
    GenomeOk {
        /// Net updates per second.
        net_rate_hz: f32,
    },
    /// Every servo answered and passed its check.
    Checked {
        /// How many.
        servos: usize,
    },
    /// Every servo is configured.
    Configured,
    /// Torque is on; the ramp takes this many ticks.
    Ramp {
        /// Ticks.
        ticks: u32,
    },
    /// The gait starts.
    Running,
    /// The gait stopped; the safe stop follows.
    Stopping(StopReason),
}

/// Walks: genome check, servo check and configuration, ramp, gait, safe stop.
///
/// `genome` is the embedded genome file; `layout` the joints and their servos. The
/// bus's config is updated to the profile's return delay after configuration.
pub fn walk<T, C, K, const J: usize>(
    bus: &mut Bus<T, C>,
    genome: &[u8],
    layout: &JointLayout<J>,
    settings: &Settings,
    ticker: &mut K,
    observe: &mut dyn FnMut(Event),
) -> Result<Report, WalkError<T::Error>>
where
    T: Read + Write + ReadReady,
    C: Clock,
    K: Ticker,
{
    // 1. The genome, before anything is sent.
    let genome = GenomeFile::parse_for(genome, layout).map_err(WalkError::Genome)?;
    let mut controller = Controller::new(&genome, layout).map_err(WalkError::Controller)?;
    let profile = settings.profile;
    profile.validate().map_err(WalkError::Profile)?;
    let net_rate_hz = controller.net_rate_hz();
    observe(Event::GenomeOk { net_rate_hz });
    let mut ids = [Id::BROADCAST; J];
    for (id, joint) in ids.iter_mut().zip(&layout.joints) {
        *id = Id::servo(joint.servo_id).map_err(|_| WalkError::ServoId(joint.servo_id))?;
    }

    // 2. Check every servo before anything is written.
    let ranges = core::array::from_fn(|k| (layout.joints[k].min_rad, layout.joints[k].max_rad));
    let checked = startup::check_all(bus, &ids, &ranges, &profile, &mut |_| {})
        .map_err(WalkError::Startup)?;
    observe(Event::Checked { servos: J });
    // 3. Configure.
    startup::configure_all(bus, &checked.servos, &profile).map_err(WalkError::Startup)?;
    observe(Event::Configured);

    let start = checked.start_rad();
    let step0 = *controller.targets();
    let ramp_s = profile.ramp_s(&start, &step0);
    let ramp_ticks = (ramp_s * net_rate_hz) as u32 + 1;

    let mut w = Walk {
        bus,
        ticker,
        ids,
        limits: checked.limits,
        goals: [PositionTicks::CENTER; J],
        missed: [0; J],
        next_read: 0,
        settings: *settings,
        missed_reads: 0,
        missed_ticks: 0,
    };
    let outcome = w.run(&mut controller, &start, &step0, ramp_ticks, observe);
    let (reason, net_updates) = match outcome {
        Ok(x) => x,
        Err((phase, error)) => {
            let _ = w.torque_off();
            return Err(WalkError::Bus { phase, error });
        }
    };
    observe(Event::Stopping(reason));
    let hold_ticks = (settings.hold_s.max(0.0) * net_rate_hz) as u32 + 1;
    w.safe_stop(hold_ticks).map_err(|error| WalkError::Bus {
        phase: Phase::SafeStop,
        error,
    })?;
    Ok(Report {
        reason,
        net_updates,
        ramp_ticks,
        missed_ticks: w.missed_ticks,
        missed_reads: w.missed_reads,
    })
}

type Failed<E> = (Phase, Error<E>);

struct Walk<'a, T, C, K, const J: usize> {
    bus: &'a mut Bus<T, C>,
    ticker: &'a mut K,
    ids: [Id; J],
    limits: [GoalLimits; J],
    goals: [PositionTicks; J],
    missed: [u8; J],
    next_read: usize,
    settings: Settings,
    missed_reads: u32,
    missed_ticks: u32,
}

impl<T, C, K, const J: usize> Walk<'_, T, C, K, J>
where
    T: Read + Write + ReadReady,
    C: Clock,
    K: Ticker,
{
    fn run(
        &mut self,
        controller: &mut Controller<J>,
        start: &[f32; J],
        step0: &[f32; J],
        ramp_ticks: u32,
        observe: &mut dyn FnMut(Event),
    ) -> Result<(StopReason, u32), Failed<T::Error>> {
        let ramp = |e| (Phase::Ramp, e);
        // 4. Hold where the servos stand, slowly, then torque on.
        let profile = self.settings.profile;
        self.goals =
            startup::hold_and_torque_on(self.bus, &self.ids, &self.limits, start, &profile)
                .map_err(ramp)?;
        observe(Event::Ramp { ticks: ramp_ticks });
        self.ticker.start(controller.net_rate_hz());
        let limits = self.limits;
        // Whole ticks, rounded up (no `ceil` in core).
        let settle = self.settings.settle_s.max(0.0) * controller.net_rate_hz();
        let settle_ticks = settle as u32 + u32::from((settle as u32 as f32) < settle);
        for k in 0..ramp_ticks + settle_ticks {
            let f = ((k + 1) as f32 / ramp_ticks as f32).min(1.0);
            let goals = startup::ramp_goals(&limits, start, step0, f);
            if let Some(reason) = self.tick(&goals).map_err(ramp)? {
                return Ok((reason, 0));
            }
        }

        // 5. The gait: at the next tick the profile's Moving Speed, then step 0 (the pose
        // held), as `play` does, so the first new targets come one period after the
        // speed changes; then one controller step per tick.
        observe(Event::Running);
        let run = |e| (Phase::Run, e);
        self.wait();
        startup::set_moving_speed(self.bus, &self.ids, profile.moving_speed).map_err(ramp)?;
        let goals = core::array::from_fn(|j| limits[j].goal(step0[j]));
        if let Some(reason) = self.write_and_monitor(&goals).map_err(run)? {
            return Ok((reason, 0));
        }
        let mut n = 0u32;
        while self.settings.net_updates.is_none_or(|max| n < max) {
            let targets = controller.step();
            let goals = core::array::from_fn(|j| limits[j].goal(targets[j]));
            n += 1;
            if let Some(reason) = self.tick(&goals).map_err(run)? {
                return Ok((reason, n));
            }
        }
        Ok((StopReason::Finished, n))
    }

    /// Waits for the timer, sends `goals`, then reads one servo's state.
    fn tick(&mut self, goals: &[PositionTicks; J]) -> Result<Option<StopReason>, Error<T::Error>> {
        self.wait();
        self.write_and_monitor(goals)
    }

    /// Waits for the timer.
    fn wait(&mut self) {
        let late = self.ticker.wait();
        self.missed_ticks = self.missed_ticks.saturating_add(late);
    }

    /// Sends `goals`, then reads one servo's state.
    fn write_and_monitor(
        &mut self,
        goals: &[PositionTicks; J],
    ) -> Result<Option<StopReason>, Error<T::Error>> {
        self.send(goals)?;
        self.monitor_one()
    }

    fn send(&mut self, goals: &[PositionTicks; J]) -> Result<(), Error<T::Error>> {
        startup::send_goals(self.bus, &self.ids, goals)?;
        self.goals = *goals;
        Ok(())
    }

    /// One monitoring READ, judged as `play` judges it ([`Profile::judge`]): error
    /// bits or a reading outside the profile stop at once; a timeout or a damaged
    /// reply counts as a miss, and enough misses in a row stop too.
    fn monitor_one(&mut self) -> Result<Option<StopReason>, Error<T::Error>> {
        let k = self.next_read;
        self.next_read = (k + 1) % J;
        let id = self.ids[k];
        let read = self.bus.read_state(id);
        let health = self.settings.profile.judge(read)?;
        if !matches!(health, Health::Missed) {
            self.missed[k] = 0;
        }
        match health {
            Health::Well(_) => Ok(None),
            Health::OutOfRange { reading, .. } => Ok(Some(StopReason::OutOfRange { id, reading })),
            Health::Error(error) => Ok(Some(StopReason::ServoError { id, error })),
            Health::Missed => {
                self.missed_reads = self.missed_reads.saturating_add(1);
                self.missed[k] = self.missed[k].saturating_add(1);
                let gone = self.missed[k] >= self.settings.max_missed_reads.max(1);
                Ok(gone.then_some(StopReason::Silent { id }))
            }
        }
    }

    /// The last goals again, held for `hold_ticks`, then torque off.
    fn safe_stop(&mut self, hold_ticks: u32) -> Result<(), Error<T::Error>> {
        let goals = self.goals;
        let held = self.send(&goals);
        for _ in 0..hold_ticks {
            self.ticker.wait();
        }
        let off = self.torque_off();
        held.and(off)
    }

    /// Torque off for every servo: [`startup::torque_off_all`].
    fn torque_off(&mut self) -> Result<(), Error<T::Error>> {
        startup::torque_off_all(self.bus, &self.ids)
    }
}
