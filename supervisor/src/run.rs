//! The sequence itself: [`run`] and [`run_file`].

use core::sync::atomic::{AtomicBool, AtomicI16, Ordering};
use core::time::Duration;

use controller::{Controller, Genome, GenomeFile, GyroSum, JointLayout, Sensors};
use embedded_io::{Read, ReadReady, Write};
use servo_bus::bus::{Bus, Config, ServoState};
use servo_bus::startup::{self, GoalLimits, Health, Profile, StartupError};
use servo_bus::{Clock, Id, Instant, PositionTicks, StatusError, registers};

use crate::sensing::{self, BusImu, ImuError, ImuSample, ImuSource, SensorFault, SensorStats};
use crate::{Error, Event, Monitoring, Pace, Phase, Report, Sample, Settings, StopReason};

/// [`run`] with a genome file's bytes (flash, a file): they must parse for the layout
/// ([`GenomeFile::parse_for`]: magic, version, layout fingerprint, checksum), or
/// [`Error::Genome`] before a byte goes on the bus.
pub fn run_file<T, C, P, const J: usize>(
    bus: &mut Bus<T, C>,
    genome: &[u8],
    layout: &JointLayout<J>,
    settings: &Settings,
    pace: &mut P,
    stop: &AtomicBool,
    observe: &mut dyn FnMut(Event<'_>),
) -> Result<Report<J>, Error<T::Error>>
where
    T: Read + Write + ReadReady,
    C: Clock,
    P: Pace,
{
    let genome = GenomeFile::parse_for(genome, layout).map_err(Error::Genome)?;
    run(bus, &genome, layout, settings, pace, stop, observe)
}

/// [`run_sensed`] with a genome file's bytes, checked as [`run_file`] does.
#[allow(clippy::too_many_arguments)]
pub fn run_file_sensed<T, C, P, S, const J: usize>(
    bus: &mut Bus<T, C>,
    genome: &[u8],
    layout: &JointLayout<J>,
    settings: &Settings,
    imu: &mut S,
    heading_cdeg: &AtomicI16,
    pace: &mut P,
    stop: &AtomicBool,
    observe: &mut dyn FnMut(Event<'_>),
) -> Result<Report<J>, Error<T::Error>>
where
    T: Read + Write + ReadReady,
    C: Clock,
    P: Pace,
    S: ImuSource,
{
    let genome = GenomeFile::parse_for(genome, layout).map_err(Error::Genome)?;
    run_sensed(
        bus,
        &genome,
        layout,
        settings,
        imu,
        heading_cdeg,
        pace,
        stop,
        observe,
    )
}

/// Walks `genome` on the servos of `layout`: check, configure, hold, ramp, gait, safe
/// stop (see the crate documentation). A closed-loop genome reads the bus IMU at ID 100
/// ([`BusImu`]) and walks heading 0: [`run_sensed`] with those.
///
/// Returns the report once the safe stop is done, whatever its reason; errors before
/// anything moved ([`Error::Controller`], [`Error::Startup`], …) and bus failures
/// (after which torque off is still tried) are errors. `stop` is polled before every
/// goal write: set it from a Ctrl-C handler. The bus's config gets the profile's
/// return delay once the servos are configured.
pub fn run<T, C, P, const J: usize>(
    bus: &mut Bus<T, C>,
    genome: &Genome,
    layout: &JointLayout<J>,
    settings: &Settings,
    pace: &mut P,
    stop: &AtomicBool,
    observe: &mut dyn FnMut(Event<'_>),
) -> Result<Report<J>, Error<T::Error>>
where
    T: Read + Write + ReadReady,
    C: Clock,
    P: Pace,
{
    let heading = AtomicI16::new(0);
    let mut imu = BusImu::default();
    run_sensed(
        bus, genome, layout, settings, &mut imu, &heading, pace, stop, observe,
    )
}

/// [`run`] with the sensors of a closed-loop genome from `imu` and the heading setpoint
/// (centidegrees, counterclockwise from the heading at start-up) read from
/// `heading_cdeg` at every net update, so another thread or an interrupt can change it
/// while the robot walks.
///
/// For a closed-loop genome ([`Genome::is_closed_loop`]):
///
/// - after the servo checks, [`ImuSource::start`] must find the IMU, or
///   [`Error::Sensor`] with torque never on;
/// - just after torque on, with the servos holding where they stand and before the
///   ramp, [`sensing::GYRO_BIAS_SAMPLES`] fresh IMU samples
///   [`sensing::GYRO_BIAS_SPACING_S`] apart are averaged into the gyro bias
///   ([`Controller::set_gyro_bias_raw`]); the ramp waits for them (~0.32 s). The robot
///   must be still then (standing as it is, or held): after the ramp and settle it still
///   sways, and a bias taken then is a heading drift for the whole walk;
/// - before every net update (not step 0, which is the starting pose), shortly before its
///   deadline: one IMU read, one Present Load read (registers 40–41) of each ankle-pitch
///   servo, then [`Controller::step_with`], and the goals of that very update carry its
///   targets. With a bus rate above the net rate the slots in between repeat them: the
///   next targets depend on readings not yet taken, so there is nothing to interpolate
///   towards.
///
/// **A missed read** (a timeout, a damaged reply, a stale IMU sample) **reuses the last
/// good value once**; a second miss in a row of the same device is a safe stop
/// ([`StopReason::Sensor`]). One damaged reply on a half-duplex bus happens and costs the
/// controller a reading 100 ms old, which a gait evolved with sensor noise rides out;
/// two in a row leave it blind for 200 ms, long enough to fall. Error bits, a stuck IMU
/// ([`ImuSample::is_stuck`]) or a servo error bit on a load read stop at once. A load
/// missed before any was read counts as 0 (no load).
///
/// An open-loop genome calls neither `imu` nor reads a load: its bus traffic is
/// [`run`]'s, byte for byte.
#[allow(clippy::too_many_arguments)]
pub fn run_sensed<T, C, P, S, const J: usize>(
    bus: &mut Bus<T, C>,
    genome: &Genome,
    layout: &JointLayout<J>,
    settings: &Settings,
    imu: &mut S,
    heading_cdeg: &AtomicI16,
    pace: &mut P,
    stop: &AtomicBool,
    observe: &mut dyn FnMut(Event<'_>),
) -> Result<Report<J>, Error<T::Error>>
where
    T: Read + Write + ReadReady,
    C: Clock,
    P: Pace,
    S: ImuSource,
{
    // Everything that can be refused is refused before a byte is sent.
    let mut controller = Controller::new(genome, layout).map_err(Error::Controller)?;
    let profile = settings.profile;
    profile.validate().map_err(Error::Profile)?;
    let net_rate = f64::from(controller.net_rate_hz());
    let sub = interpolation_steps(net_rate, settings).map_err(Error::Settings)?;
    let bus_rate = net_rate * sub as f64;
    let mut ids = [Id::BROADCAST; J];
    for (id, joint) in ids.iter_mut().zip(&layout.joints) {
        *id = Id::servo(joint.servo_id).map_err(|_| Error::ServoId(joint.servo_id))?;
    }
    let ankles = if controller.is_closed_loop() {
        Some(sensing::ankle_pitch_indices(layout).ok_or(Error::Settings(
            "a closed-loop genome reads the loads of the layout's l_ankle_pitch and \
             r_ankle_pitch joints, and this layout has not both",
        ))?)
    } else {
        None
    };

    // 1. Check every servo before anything is written.
    let ranges = core::array::from_fn(|k| (layout.joints[k].min_rad, layout.joints[k].max_rad));
    let checked = startup::check_all(bus, &ids, &ranges, &profile, &mut |info| {
        observe(Event::Checked(info))
    })?;
    // The IMU too, for a closed-loop genome, before anything is written to a servo.
    if ankles.is_some() {
        match imu.start(bus, &profile) {
            Ok(()) => {}
            Err(ImuError::Missed) => return Err(Error::Sensor(SensorFault::ImuSilent)),
            Err(ImuError::Fault(f)) => return Err(Error::Sensor(f)),
            Err(ImuError::Link(e)) => return Err(Error::Startup(StartupError::Bus(e))),
        }
    }
    // 2. Configure.
    startup::configure_all(bus, &checked.servos, &profile)?;
    observe(Event::Configured);

    let start = checked.start_rad();
    let step0 = *controller.targets();
    let ramp_s = profile.ramp_s(&start, &step0);
    let period = 1.0 / bus_rate;
    let ramp_slots = ceil(f64::from(ramp_s) / period).max(1);
    let settle_slots = ceil(f64::from(settings.settle_s) / period);

    let now = bus.clock_mut().now();
    let sense = ankles.map(|[left, right]| Sense {
        imu,
        heading: heading_cdeg,
        ankles: [ids[left], ids[right]],
        imu_last: ImuSample::default(),
        imu_missed: 0,
        imu_stale: false,
        loads_last: [0; 2],
        loads_missed: [0; 2],
        gyro_bias_raw: [0; 3],
        bias_samples: 0,
        updates: 0,
        reused: 0,
        min: Duration::MAX,
        max: Duration::ZERO,
        total: Duration::ZERO,
        lead: Duration::from_millis(2),
    });
    let mut w = Walk {
        bus,
        sense,
        pace,
        stop,
        observe,
        ids,
        limits: checked.limits,
        goals: [PositionTicks::CENTER; J],
        profile,
        monitoring: settings.monitoring,
        speedup: f64::from(settings.speedup),
        max_missed: settings.max_missed_reads.max(1),
        silent_after: Duration::ZERO,
        credit: 0.0,
        next_read: 0,
        missed: [0; J],
        answered: [now; J],
        read_cost: Duration::from_micros(500),
        gait_origin: Instant::ZERO,
        samples: 0,
        gait_samples: 0,
        missed_reads: 0,
        skipped: 0,
    };
    w.silent_after = w.wall(f64::from(settings.silent_after_s));

    let plan = Plan {
        start: &start,
        step0: &step0,
        ramp_s,
        ramp_slots,
        settle_slots,
        period,
        sub,
        net_updates: settings.net_updates,
    };
    let (reason, gait) = match w.walk(&mut controller, &plan) {
        Ok(x) => x,
        Err((phase, error)) => {
            // The link failed: try to leave the servos limp anyway.
            let _ = w.torque_off();
            return Err(Error::Bus { phase, error });
        }
    };
    (w.observe)(Event::Stopping(reason));
    w.safe_stop(settings.hold_s).map_err(|error| Error::Bus {
        phase: Phase::SafeStop,
        error,
    })?;
    Ok(Report {
        reason,
        servos: checked.servos,
        limits: checked.limits,
        net_updates: gait.net_updates,
        goal_writes: gait.writes,
        samples: w.samples,
        gait_samples: w.gait_samples,
        missed_reads: w.missed_reads,
        ramp_s,
        ramp_slots,
        wall: gait.wall,
        max_late: gait.max_late,
        overruns: gait.overruns,
        skipped: w.skipped,
        sensors: w.sense.as_ref().map(|s| s.stats(w.wall(1.0 / net_rate))),
    })
}

/// The smallest whole number at or above `x` (≥ 0), without `f64::ceil` (not in
/// `core`).
fn ceil(x: f64) -> u64 {
    let t = x as u64;
    t + u64::from((t as f64) < x)
}

/// How many goal writes per net update the settings' bus rate asks for, after
/// checking every setting.
fn interpolation_steps(net_rate: f64, s: &Settings) -> Result<u64, &'static str> {
    let positive = |x: f32| x.is_finite() && x > 0.0;
    let non_negative = |x: f32| x.is_finite() && x >= 0.0;
    if !positive(s.speedup) || s.speedup > 1000.0 {
        return Err("speedup must be in (0, 1000]");
    }
    if let Monitoring::Rate { sweeps_hz } = s.monitoring {
        if !positive(sweeps_hz) {
            return Err("the monitoring rate must be positive: without it no fault is noticed");
        }
    }
    if !(non_negative(s.hold_s) && non_negative(s.settle_s) && non_negative(s.silent_after_s)) {
        return Err("hold, settle and silence times must be >= 0");
    }
    let Some(bus_rate) = s.bus_rate_hz else {
        return Ok(1);
    };
    if !positive(bus_rate) {
        return Err("the bus rate must be positive");
    }
    let ratio = f64::from(bus_rate) / net_rate;
    // Round to nearest, without `f64::round` (not in `core`).
    let sub = (ratio + 0.5) as u64;
    let off = ratio - sub as f64;
    if !(1..=100).contains(&sub) || !(-1e-3..=1e-3).contains(&off) {
        return Err("the bus rate must be 1 to 100 times the genome's net update rate");
    }
    Ok(sub)
}

/// The fixed quantities of one walk.
struct Plan<'a, const J: usize> {
    start: &'a [f32; J],
    step0: &'a [f32; J],
    ramp_s: f32,
    ramp_slots: u64,
    settle_slots: u64,
    /// Bus period, robot seconds.
    period: f64,
    /// Bus writes per net update.
    sub: u64,
    net_updates: Option<u64>,
}

/// What the gait did.
struct Gait {
    net_updates: u64,
    writes: u64,
    wall: Duration,
    max_late: Duration,
    overruns: u64,
}

/// What one stretch of the schedule did.
struct Drive {
    stopped: Option<StopReason>,
    last_slot: Option<u64>,
    writes: u64,
    max_late: Duration,
    overruns: u64,
}

/// Which stretch of the schedule [`Walk::drive`] runs.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Stretch {
    /// Ramp and settle: any slot but the last may be skipped when already past.
    Ramp,
    /// The gait, `sub` writes per net update: the first slot sets the gait's Moving
    /// Speed first, lateness is measured, and only interpolated slots (k not a
    /// multiple of `sub`) may be skipped, so the net updates stay the gait's.
    Gait { sub: u64 },
}

type Failed<E> = (Phase, servo_bus::Error<E>);

/// The sensor side of a closed-loop walk.
struct Sense<'a, S> {
    imu: &'a mut S,
    heading: &'a AtomicI16,
    /// The left and right ankle-pitch servos.
    ankles: [Id; 2],
    /// The last good IMU sample, and misses in a row since.
    imu_last: ImuSample,
    imu_missed: u8,
    /// Whether the last miss was a stale sample (not a silence).
    imu_stale: bool,
    /// The last good loads, and misses in a row since, left and right.
    loads_last: [u16; 2],
    loads_missed: [u8; 2],
    gyro_bias_raw: [i16; 3],
    bias_samples: u16,
    updates: u64,
    reused: u64,
    min: Duration,
    max: Duration,
    total: Duration,
    /// How long before a net update's deadline the reads start: the longest they took
    /// so far, plus a margin, at most half a bus period.
    lead: Duration,
}

impl<S> Sense<'_, S> {
    fn stats(&self, net_period: Duration) -> SensorStats {
        let n = u32::try_from(self.updates).unwrap_or(u32::MAX).max(1);
        SensorStats {
            gyro_bias_raw: self.gyro_bias_raw,
            bias_samples: self.bias_samples,
            updates: self.updates,
            reused: self.reused,
            min: if self.updates == 0 {
                Duration::ZERO
            } else {
                self.min
            },
            mean: self.total / n,
            max: self.max,
            net_period,
        }
    }
}

/// Misses in a row of one sensor that stop the walk: the first reuses the last reading.
const SENSOR_MISSES_TO_STOP: u8 = 2;

struct Walk<'a, T, C, P, S, const J: usize> {
    bus: &'a mut Bus<T, C>,
    /// For a closed-loop genome.
    sense: Option<Sense<'a, S>>,
    pace: &'a mut P,
    stop: &'a AtomicBool,
    observe: &'a mut dyn FnMut(Event<'_>),
    ids: [Id; J],
    limits: [GoalLimits; J],
    /// The goals last sent.
    goals: [PositionTicks; J],
    profile: Profile,
    monitoring: Monitoring,
    speedup: f64,
    max_missed: u8,
    silent_after: Duration,
    /// Reads owed to the monitoring rate, at most one sweep ([`Monitoring::Rate`]).
    credit: f64,
    next_read: usize,
    missed: [u8; J],
    /// When each servo last answered a monitoring read (or the walk began).
    answered: [Instant; J],
    /// How long a read takes, a slowly decaying maximum ([`Monitoring::Rate`]).
    read_cost: Duration,
    gait_origin: Instant,
    samples: u64,
    gait_samples: u64,
    missed_reads: u64,
    skipped: u64,
}

impl<T, C, P, S, const J: usize> Walk<'_, T, C, P, S, J>
where
    T: Read + Write + ReadReady,
    C: Clock,
    P: Pace,
    S: ImuSource,
{
    /// Wall time for `robot_s` seconds of robot time.
    fn wall(&self, robot_s: f64) -> Duration {
        let s = robot_s / self.speedup;
        if s > 0.0 {
            Duration::from_secs_f64(s)
        } else {
            Duration::ZERO
        }
    }

    /// Steps 3 to 5: hold, torque on, ramp, settle, gait, on one schedule.
    fn walk(
        &mut self,
        controller: &mut Controller<J>,
        plan: &Plan<'_, J>,
    ) -> Result<(StopReason, Gait), Failed<T::Error>> {
        let mut gait = Gait {
            net_updates: 0,
            writes: 0,
            wall: Duration::ZERO,
            max_late: Duration::ZERO,
            overruns: 0,
        };
        // 3. Hold where the servos stand, slowly, then torque on.
        let ramp = |e| (Phase::Ramp, e);
        self.goals = startup::hold_and_torque_on(
            self.bus,
            &self.ids,
            &self.limits,
            plan.start,
            &self.profile,
        )
        .map_err(ramp)?;
        // A closed-loop genome: the gyro bias, with the servos holding where they stand,
        // before anything moves. After the ramp and settle the robot still sways and
        // creeps (in the simulation by up to 2.6 °/s of yaw after 1 s, and 0.4 °/s after
        // 5 s: docs/experiments.md, 2026-12-22), which a bias taken then would keep as a
        // heading drift for the whole walk.
        if self.sense.is_some() {
            let bias = self.calibrate().map_err(ramp)?;
            match bias {
                Ok(raw) => controller.set_gyro_bias_raw(raw),
                Err(reason) => return Ok((reason, gait)),
            }
        }
        (self.observe)(Event::Ramp {
            seconds: plan.ramp_s,
            slots: plan.ramp_slots,
        });

        // 4. Ramp to step 0, then settle on it: slots 1 ..= ramp + settle of the
        // schedule (slot 0 is the hold just sent).
        let origin = self.bus.clock_mut().now();
        let ramp_end = plan.ramp_slots + plan.settle_slots;
        self.gait_origin = origin + self.wall(plan.period * (ramp_end + 1) as f64);
        let limits = self.limits;
        let (start, step0, ramp_slots) = (plan.start, plan.step0, plan.ramp_slots);
        let mut ramp_goals = |i: u64, _: Option<&Sensors>| -> [PositionTicks; J] {
            let f = ((i + 1) as f32 / ramp_slots as f32).min(1.0);
            startup::ramp_goals(&limits, start, step0, f)
        };
        let d = self
            .drive(
                origin,
                1,
                ramp_end + 1,
                plan.period,
                Stretch::Ramp,
                &mut ramp_goals,
            )
            .map_err(ramp)?;
        if let Some(reason) = d.stopped {
            return Ok((reason, gait));
        }

        // 5. The gait, from the next slot: slot k is net update k / sub, k % sub
        // interpolation steps on. Step 0 first, then one controller step per net update.
        (self.observe)(Event::Running {
            net_rate_hz: (1.0 / (plan.period * plan.sub as f64)) as f32,
            bus_rate_hz: (1.0 / plan.period) as f32,
        });
        let sub = plan.sub;
        let slots = plan
            .net_updates
            .map_or(u64::MAX, |n| n.saturating_mul(sub) + 1);
        let closed = self.sense.is_some();
        let mut current = *controller.targets();
        // Open loop: one net update ahead, to interpolate towards it.
        let mut next = if closed { current } else { *controller.step() };
        let mut loaded = 0u64;
        let mut gait_goals = |k: u64, sensed: Option<&Sensors>| -> [PositionTicks; J] {
            if closed {
                // Each net update's targets from the readings taken just before it; the
                // slots in between repeat them.
                if let Some(s) = sensed {
                    current = *controller.step_with(s);
                }
                return core::array::from_fn(|j| limits[j].goal(current[j]));
            }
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
        let started = self.gait_origin;
        let d = self
            .drive(
                started,
                0,
                slots,
                plan.period,
                Stretch::Gait { sub },
                &mut gait_goals,
            )
            .map_err(|e| (Phase::Run, e))?;
        gait.net_updates = d.last_slot.map_or(0, |k| k / sub);
        gait.writes = d.writes;
        gait.wall = self.bus.clock_mut().now() - started;
        gait.max_late = d.max_late;
        gait.overruns = d.overruns;
        Ok((d.stopped.unwrap_or(StopReason::Finished), gait))
    }

    /// Slots `first..end` of a schedule whose slot k is due at `origin + k · period`
    /// (robot seconds), goals from `goals(k - first)`. Monitoring fills the time
    /// between the writes.
    fn drive(
        &mut self,
        origin: Instant,
        first: u64,
        end: u64,
        period: f64,
        stretch: Stretch,
        goals: &mut dyn FnMut(u64, Option<&Sensors>) -> [PositionTicks; J],
    ) -> Result<Drive, servo_bus::Error<T::Error>> {
        let mut d = Drive {
            stopped: None,
            last_slot: None,
            writes: 0,
            max_late: Duration::ZERO,
            overruns: 0,
        };
        let bus_period = self.wall(period);
        let mut last_credit_at = self.bus.clock_mut().now();
        let mut k = first;
        while k < end {
            let deadline = origin + self.wall(period * k as f64);
            let next_deadline = origin + self.wall(period * (k + 1) as f64);
            let i = k - first;
            // A closed-loop net update (not step 0) reads the sensors first, `lead` before
            // its deadline, so that its write stays on time.
            let sense_slot = match (stretch, &self.sense) {
                (Stretch::Gait { sub }, Some(_)) => i > 0 && i % sub == 0,
                _ => false,
            };
            let busy_from = match &self.sense {
                Some(sense) if sense_slot => Instant::from_micros(
                    deadline
                        .total_micros()
                        .saturating_sub(u64::try_from(sense.lead.as_micros()).unwrap_or(0)),
                ),
                _ => deadline,
            };
            if let Monitoring::Rate { sweeps_hz } = self.monitoring {
                if let Some(reason) =
                    self.monitor_rate(sweeps_hz, &mut last_credit_at, busy_from, bus_period)?
                {
                    d.stopped = Some(reason);
                    return Ok(d);
                }
            }
            let mut sensed = None;
            if sense_slot {
                self.pace.wait_until(self.bus.clock_mut(), busy_from);
                match self.read_sensors(bus_period)? {
                    Ok(s) => sensed = Some(s),
                    Err(reason) => {
                        d.stopped = Some(reason);
                        return Ok(d);
                    }
                }
            }
            self.pace.wait_until(self.bus.clock_mut(), deadline);
            if self.stop.load(Ordering::Relaxed) {
                d.stopped = Some(StopReason::Interrupted);
                return Ok(d);
            }
            let now = self.bus.clock_mut().now();
            let skippable = k + 1 < end
                && match stretch {
                    Stretch::Ramp => true,
                    Stretch::Gait { sub } => i % sub != 0,
                };
            if skippable && now >= next_deadline {
                self.skipped += 1;
                k += 1;
                continue;
            }
            let late = now - deadline;
            let g = goals(i, sensed.as_ref());
            if let Stretch::Gait { .. } = stretch {
                if i == 0 {
                    startup::set_moving_speed(self.bus, &self.ids, self.profile.moving_speed)?;
                }
                if late >= bus_period {
                    d.overruns += 1;
                }
                d.max_late = d.max_late.max(late);
                (self.observe)(Event::Wrote { late });
            }
            self.send(&g)?;
            d.writes += 1;
            d.last_slot = Some(i);
            k += 1;
            if self.monitoring == Monitoring::AfterEachWrite {
                let now = self.bus.clock_mut().now();
                if let Some(reason) = self.monitor_one(now, None)? {
                    d.stopped = Some(reason);
                    return Ok(d);
                }
            }
        }
        Ok(d)
    }

    /// The gyro bias: the rounded mean of [`sensing::GYRO_BIAS_SAMPLES`] fresh IMU
    /// samples, read [`sensing::GYRO_BIAS_SPACING_S`] apart (a reading whose sample count
    /// did not move is not counted), or why the IMU cannot give them: two misses in a
    /// row, a fault, or a count that did not move for 4 × that many reads.
    fn calibrate(&mut self) -> Result<Result<[i16; 3], StopReason>, servo_bus::Error<T::Error>> {
        let spacing = self.wall(sensing::GYRO_BIAS_SPACING_S);
        let Some(sense) = self.sense.as_mut() else {
            return Ok(Ok([0; 3]));
        };
        let mut sum = [0i32; 3];
        let mut n = 0u16;
        let mut missed = 0u8;
        let mut attempts = 0u32;
        let mut last_count = None;
        while n < sensing::GYRO_BIAS_SAMPLES {
            if attempts >= 4 * u32::from(sensing::GYRO_BIAS_SAMPLES) {
                return Ok(Err(StopReason::Sensor(SensorFault::ImuStale)));
            }
            attempts += 1;
            let next = self.bus.clock_mut().now() + spacing;
            match sense.imu.read(self.bus) {
                Ok(s) if s.is_stuck() => return Ok(Err(StopReason::Sensor(SensorFault::ImuStuck))),
                Ok(s) => {
                    missed = 0;
                    let fresh = s.sample_count.is_none() || s.sample_count != last_count;
                    if fresh {
                        for (acc, g) in sum.iter_mut().zip(s.gyro_raw) {
                            *acc += i32::from(g);
                        }
                        n += 1;
                        last_count = s.sample_count;
                        sense.imu_last = s;
                    }
                }
                Err(ImuError::Missed) => {
                    missed += 1;
                    if missed >= SENSOR_MISSES_TO_STOP {
                        return Ok(Err(StopReason::Sensor(SensorFault::ImuSilent)));
                    }
                }
                Err(ImuError::Fault(f)) => return Ok(Err(StopReason::Sensor(f))),
                Err(ImuError::Link(e)) => return Err(e),
            }
            if n < sensing::GYRO_BIAS_SAMPLES {
                self.pace.wait_until(self.bus.clock_mut(), next);
            }
        }
        let bias = sensing::bias_from_sum(sum, n);
        sense.gyro_bias_raw = bias;
        sense.bias_samples = n;
        (self.observe)(Event::GyroBias {
            raw: bias,
            samples: n,
        });
        Ok(Ok(bias))
    }

    /// One net update's readings: the IMU, then each ankle's Present Load, with the
    /// heading setpoint of now (see [`run_sensed`] for the rule on misses).
    fn read_sensors(
        &mut self,
        bus_period: Duration,
    ) -> Result<Result<Sensors, StopReason>, servo_bus::Error<T::Error>> {
        let Some(sense) = self.sense.as_mut() else {
            return Ok(Ok(Sensors::LEVEL));
        };
        let started = self.bus.clock_mut().now();
        let mut reused = false;
        let mut gyro_sum = GyroSum::NONE;
        let fresh = match sense.imu.read(self.bus) {
            Ok(s) if s.is_stuck() => return Ok(Err(StopReason::Sensor(SensorFault::ImuStuck))),
            Ok(s) if s.sample_count.is_some() && s.sample_count == sense.imu_last.sample_count => {
                sense.imu_stale = true;
                false
            }
            Ok(s) => {
                // The samples since the last good one: since the last update's, or the
                // calibration's last at the first update.
                gyro_sum = sensing::gyro_sum_between(&s, &sense.imu_last);
                sense.imu_last = s;
                true
            }
            Err(ImuError::Missed) => {
                sense.imu_stale = false;
                false
            }
            Err(ImuError::Fault(f)) => return Ok(Err(StopReason::Sensor(f))),
            Err(ImuError::Link(e)) => return Err(e),
        };
        if fresh {
            sense.imu_missed = 0;
        } else {
            sense.imu_missed += 1;
            reused = true;
            if sense.imu_missed >= SENSOR_MISSES_TO_STOP {
                let fault = if sense.imu_stale {
                    SensorFault::ImuStale
                } else {
                    SensorFault::ImuSilent
                };
                return Ok(Err(StopReason::Sensor(fault)));
            }
        }
        for k in 0..2 {
            let id = sense.ankles[k];
            match self.bus.read_register(id, &registers::PRESENT_LOAD) {
                Ok(raw) => {
                    sense.loads_last[k] = raw;
                    sense.loads_missed[k] = 0;
                }
                Err(servo_bus::Error::Servo { error, .. }) if error != StatusError::CHECKSUM => {
                    return Ok(Err(StopReason::ServoError { id, error }));
                }
                Err(e) if e.is_transient() => {
                    sense.loads_missed[k] += 1;
                    reused = true;
                    if sense.loads_missed[k] >= SENSOR_MISSES_TO_STOP {
                        return Ok(Err(StopReason::Sensor(SensorFault::LoadSilent { id })));
                    }
                }
                Err(e) => return Err(e),
            }
        }
        let sensors = Sensors {
            gyro_raw: sense.imu_last.gyro_raw,
            accel_raw: sense.imu_last.accel_raw,
            foot_load_raw: sense.loads_last,
            heading_setpoint_cdeg: sense.heading.load(Ordering::Relaxed),
            gyro_sum,
        };
        let took = self.bus.clock_mut().now() - started;
        sense.updates += 1;
        sense.reused += u64::from(reused);
        sense.min = sense.min.min(took);
        sense.max = sense.max.max(took);
        sense.total += took;
        sense.lead = (sense.max + Duration::from_micros(500)).min(bus_period / 2);
        (self.observe)(Event::Sensed {
            sensors: &sensors,
            bus_time: took,
            reused,
        });
        Ok(Ok(sensors))
    }

    fn send(&mut self, goals: &[PositionTicks; J]) -> Result<(), servo_bus::Error<T::Error>> {
        startup::send_goals(self.bus, &self.ids, goals)?;
        self.goals = *goals;
        Ok(())
    }

    /// [`Monitoring::Rate`]: reads owed to the rate, while one still fits before
    /// `deadline`.
    fn monitor_rate(
        &mut self,
        sweeps_hz: f32,
        last_credit_at: &mut Instant,
        deadline: Instant,
        bus_period: Duration,
    ) -> Result<Option<StopReason>, servo_bus::Error<T::Error>> {
        let reads_hz = f64::from(sweeps_hz) * J as f64;
        loop {
            let now = self.bus.clock_mut().now();
            let dt = (now - *last_credit_at).as_secs_f64() * self.speedup;
            *last_credit_at = now;
            self.credit = (self.credit + dt * reads_hz).min(J as f64);
            if self.credit < 1.0 || now + self.read_cost >= deadline {
                // Forget a slow read by time too, not only by later reads: one stall
                // must not leave monitoring (and fault detection) off.
                self.read_cost = self.read_cost.mul_f64(0.9).min(bus_period / 2);
                return Ok(None);
            }
            self.credit -= 1.0;
            if let Some(reason) = self.monitor_one(now, Some(deadline))? {
                return Ok(Some(reason));
            }
        }
    }

    /// Reads the next servo in turn ([`Profile::judge`]); a reason to stop if it is
    /// unwell or gone.
    ///
    /// With a `deadline` ([`Monitoring::Rate`]) the read may not hold up that goal
    /// write for long: its reply margin is cut to the time left (but at least twice
    /// what reads take), and it is not retried.
    fn monitor_one(
        &mut self,
        started: Instant,
        deadline: Option<Instant>,
    ) -> Result<Option<StopReason>, servo_bus::Error<T::Error>> {
        if J == 0 {
            return Ok(None);
        }
        let k = self.next_read;
        self.next_read = (k + 1) % J;
        let id = self.ids[k];
        let result = match deadline {
            Some(deadline) => {
                let full = *self.bus.config();
                let slack = deadline - started;
                self.bus.set_config(Config {
                    margin: full.margin.min(slack.max(2 * self.read_cost)),
                    retries: 0,
                    ..full
                });
                let result = self.bus.read_state(id);
                self.bus.set_config(full);
                result
            }
            None => self.bus.read_state(id),
        };
        let now = self.bus.clock_mut().now();
        // A slowly decaying maximum: one slow read makes the next few wait for a
        // wider gap, without one hiccup blocking monitoring for good.
        self.read_cost = (now - started).max(self.read_cost.mul_f64(0.99));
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
            Health::Missed => {
                self.missed[k] = self.missed[k].saturating_add(1);
                self.missed_reads += 1;
                let gone = self.missed[k] >= self.max_missed
                    && now - self.answered[k] >= self.silent_after;
                Ok(gone.then_some(StopReason::Silent { id }))
            }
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
        let us = |t: Instant| t.total_micros() as f64 / 1e6;
        let wall_s = us(now) - us(self.gait_origin);
        let sample = Sample {
            wall_s,
            robot_s: wall_s * self.speedup,
            id: self.ids[k],
            goal: self.goals[k],
            state,
        };
        (self.observe)(Event::Sample(&sample));
    }

    /// Sends the last goals again, holds them for `hold_s`, then torque off.
    fn safe_stop(&mut self, hold_s: f32) -> Result<(), servo_bus::Error<T::Error>> {
        let goals = self.goals;
        let held = self.send(&goals);
        let until = self.bus.clock_mut().now() + self.wall(f64::from(hold_s));
        self.pace.wait_until(self.bus.clock_mut(), until);
        let off = self.torque_off();
        held.and(off)
    }

    /// Torque off for every servo: [`startup::torque_off_all`].
    fn torque_off(&mut self) -> Result<(), servo_bus::Error<T::Error>> {
        startup::torque_off_all(self.bus, &self.ids)
    }
}
