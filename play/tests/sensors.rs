//! `play::play` with closed-loop genomes against the in-process virtual bus with its IMU
//! at ID 100 (as `sim-harness serve` has it): the sensors are read every net update, a
//! heading change reaches the controller, a missing or silent IMU stops with its typed
//! reason, and an open-loop genome's traffic is the same with or without an IMU.

use std::cell::{Cell, RefCell};
use std::convert::Infallible;
use std::rc::Rc;
use std::sync::atomic::{AtomicBool, AtomicI16, Ordering};
use std::time::Duration;

use controller::{BIOLOID_19, Controller, Feedback, Genome, SENSOR_INPUTS, Sensors};
use play::{PlayConfig, PlayError, Played, exit_code};
use servo_bus::imu::{self, ImuReading};
use servo_bus::startup::{GoalLimits, Profile};
use servo_bus::virtual_bus::{ControlTable, DeviceKind, LinearPlant, ServoPlant, VirtualBus};
use servo_bus::{Bus, Config, Id, Instant, PositionTicks, registers};
use supervisor::sensing::GYRO_BIAS_SAMPLES;
use supervisor::{Event, SensorFault, Spin, StopReason};

const GOLDEN: &str = include_str!("../../controller/tests/golden/genome.json");

type Time = Rc<Cell<u64>>;

/// Moves 20 µs every time it is read.
struct FakeClock(Time);

impl servo_bus::Clock for FakeClock {
    fn now(&mut self) -> Instant {
        let t = self.0.get();
        self.0.set(t + 20);
        Instant::from_micros(t)
    }
}

/// The servos as [`LinearPlant`] moves them; an IMU sampling at 1 kHz that sways, and
/// ankle loads that change.
struct Plant {
    inner: LinearPlant<20>,
    elapsed: Duration,
}

impl ServoPlant for Plant {
    fn advance(&mut self, tables: &mut [ControlTable], dt: Duration) {
        self.inner.advance(tables, dt);
        self.elapsed += dt;
        let ms = self.elapsed.as_millis() as u64;
        let w = |k: u64| ((ms.wrapping_mul(2_654_435_761) + k * 40_503) >> 8) as i16 % 300;
        for t in tables.iter_mut() {
            match (t.kind(), t.id()) {
                (DeviceKind::Imu, _) => t.set_imu_reading(&ImuReading {
                    sample_count: ms as u16,
                    gyro_raw: [20 + w(0) / 10, -8 + w(1) / 10, 5 + w(2) / 10],
                    accel_raw: [w(3), w(4), 16384 + w(5)],
                }),
                (DeviceKind::Ax12, 15 | 16) => t.set(&registers::PRESENT_LOAD, (ms % 2048) as u16),
                _ => {}
            }
        }
    }
}

/// The virtual bus following the fake clock, every byte written recorded.
struct Link {
    vb: VirtualBus<Plant, 20>,
    time: Time,
    written: Rc<RefCell<Vec<u8>>>,
    /// After this many IMU READs the IMU stops answering.
    imu_answers: usize,
    imu_reads: usize,
}

impl embedded_io::ErrorType for Link {
    type Error = Infallible;
}

impl embedded_io::Write for Link {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Infallible> {
        self.vb.advance_to(Instant::from_micros(self.time.get()));
        // One packet per write: a READ (0x02) of the IMU.
        if buf.len() > 4 && buf[2] == imu::DEFAULT_ID && buf[4] == 0x02 {
            self.imu_reads += 1;
            let silent = self.imu_reads > self.imu_answers;
            self.vb.set_silent(imu::DEFAULT_ID, silent);
        }
        self.written.borrow_mut().extend_from_slice(buf);
        self.vb.write(buf)
    }
    fn flush(&mut self) -> Result<(), Infallible> {
        Ok(())
    }
}

impl embedded_io::Read for Link {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Infallible> {
        self.vb.advance_to(Instant::from_micros(self.time.get()));
        self.vb.read(buf)
    }
}

impl embedded_io::ReadReady for Link {
    fn read_ready(&mut self) -> Result<bool, Infallible> {
        self.vb.advance_to(Instant::from_micros(self.time.get()));
        self.vb.read_ready()
    }
}

fn bus(with_imu: bool) -> Bus<Link, FakeClock> {
    let ids: Vec<u8> = (1..=19).collect();
    let plant = Plant {
        inner: LinearPlant::default(),
        elapsed: Duration::ZERO,
    };
    let mut vb = VirtualBus::new(&ids, plant).unwrap();
    if with_imu {
        vb.add_imu(imu::DEFAULT_ID).unwrap();
    }
    let time: Time = Rc::new(Cell::new(0));
    let link = Link {
        vb,
        time: Rc::clone(&time),
        written: Rc::default(),
        imu_answers: usize::MAX,
        imu_reads: 0,
    };
    let config = Config {
        margin: Duration::from_millis(2),
        ..Config::default()
    };
    Bus::new(link, FakeClock(time), config)
}

fn golden() -> Genome {
    Genome::from_json(GOLDEN).unwrap()
}

fn closed_loop() -> Genome {
    let mut f = Feedback::NONE;
    for (j, row) in f.weights.iter_mut().enumerate() {
        for (k, w) in row.iter_mut().enumerate() {
            *w = ((j * SENSOR_INPUTS + k) as f32 * 0.37).sin() * 0.8;
        }
    }
    golden().with_feedback(f).unwrap()
}

/// What a run saw.
#[derive(Default)]
struct Seen {
    bias: [i16; 3],
    sensed: Vec<Sensors>,
    writes: usize,
}

/// 3 s of gait; at the `at`th gait write the heading becomes `to` (centidegrees).
fn walk(
    bus: &mut Bus<Link, FakeClock>,
    genome: &Genome,
    start_cdeg: i16,
    change: Option<(usize, i16)>,
) -> (Result<Played<19>, PlayError<Infallible>>, Seen) {
    let config = PlayConfig {
        seconds: Some(3.0),
        ..PlayConfig::default()
    };
    let heading = AtomicI16::new(start_cdeg);
    let mut seen = Seen::default();
    let result = play::play(
        bus,
        genome,
        &BIOLOID_19,
        &Profile::default(),
        &config,
        &mut Spin,
        &AtomicBool::new(false),
        &heading,
        &mut |e| match e {
            Event::GyroBias { raw, .. } => seen.bias = raw,
            Event::Sensed { sensors, .. } => seen.sensed.push(*sensors),
            Event::Wrote { .. } => {
                seen.writes += 1;
                if let Some((at, to)) = change {
                    if seen.writes == at {
                        heading.store(to, Ordering::Relaxed);
                    }
                }
            }
            _ => {}
        },
    );
    (result, seen)
}

/// The goal SYNC_WRITEs' ticks, in order.
fn goal_packets(bytes: &[u8]) -> Vec<Vec<u16>> {
    let mut out = Vec::new();
    let mut rest = bytes;
    while rest.len() > 4 {
        let len = usize::from(rest[3]) + 4;
        let p = &rest[..len];
        // SYNC_WRITE (0x83) of Goal Position, 2 bytes a servo.
        if p[2] == 0xFE && p[4] == 0x83 && p[5] == registers::GOAL_POSITION.address && p[6] == 2 {
            out.push(
                p[7..len - 1]
                    .chunks(3)
                    .map(|b| u16::from_le_bytes([b[1], b[2]]))
                    .collect(),
            );
        }
        rest = &rest[len..];
    }
    out
}

fn reads_to(bytes: &[u8], id: u8, address: u8) -> usize {
    let mut n = 0;
    let mut rest = bytes;
    while rest.len() > 4 {
        let len = usize::from(rest[3]) + 4;
        n += usize::from(rest[2] == id && rest[4] == 0x02 && rest[5] == address);
        rest = &rest[len..];
    }
    n
}

/// The host controller's targets as goals for what the run read (the servos' factory
/// angle limits, so `GoalLimits` of the joint range).
fn replay(genome: &Genome, bias: [i16; 3], sensed: &[Sensors]) -> Vec<Vec<u16>> {
    let limits: Vec<GoalLimits> = BIOLOID_19
        .joints
        .iter()
        .map(|j| {
            GoalLimits::from_radians(Id::servo(j.servo_id).unwrap(), j.min_rad, j.max_rad).unwrap()
        })
        .collect();
    let goals = |t: &[f32; 19]| -> Vec<u16> {
        t.iter()
            .zip(&limits)
            .map(|(&r, l)| {
                let PositionTicks(x) = l.goal(r);
                x
            })
            .collect()
    };
    let mut c = Controller::new(genome, &BIOLOID_19).unwrap();
    c.set_gyro_bias_raw(bias);
    let mut out = vec![goals(c.targets())];
    for s in sensed {
        out.push(goals(c.step_with(s)));
    }
    out
}

#[test]
fn a_closed_loop_genome_reads_the_imu_and_the_loads_every_net_update() {
    let mut bus = bus(true);
    let g = closed_loop();
    let (result, seen) = walk(&mut bus, &g, 0, None);
    let played = result.unwrap();
    let r = &played.report;
    assert_eq!(r.reason, StopReason::Finished);
    assert_eq!(r.net_updates, 30);
    let s = r.sensors.unwrap();
    assert_eq!((s.updates, s.reused), (30, 0));
    assert_eq!(s.net_period, Duration::from_millis(100));
    assert!(s.max < s.net_period / 10, "{s:?}");
    let bytes = bus.transport().written.borrow();
    assert_eq!(
        reads_to(&bytes, 100, imu::DATA_ADDRESS),
        usize::from(GYRO_BIAS_SAMPLES) + 30
    );
    assert_eq!(reads_to(&bytes, 15, registers::PRESENT_LOAD.address), 30);
    assert_eq!(reads_to(&bytes, 16, registers::PRESENT_LOAD.address), 30);
    let goals = goal_packets(&bytes);
    let gait = &goals[goals.len() - 32..goals.len() - 1];
    assert_eq!(gait, replay(&g, seen.bias, &seen.sensed).as_slice());
    println!("{}", play::sensor_summary(&s));
}

#[test]
fn a_heading_command_mid_walk_reaches_the_controller() {
    let mut bus = bus(true);
    let g = closed_loop();
    // Start at 20°, then `h -45` at net update 15.
    let to = play::parse_heading_command("h -45").unwrap().unwrap();
    let (result, seen) = walk(&mut bus, &g, 2000, Some((16, to)));
    let played = result.unwrap();
    assert_eq!(played.report.reason, StopReason::Finished);
    let headings: Vec<i16> = seen
        .sensed
        .iter()
        .map(|s| s.heading_setpoint_cdeg)
        .collect();
    assert_eq!(headings[..15], [2000; 15]);
    assert_eq!(headings[15..], [-4500; 15]);
    let bytes = bus.transport().written.borrow();
    let goals = goal_packets(&bytes);
    let gait = &goals[goals.len() - 32..goals.len() - 1];
    assert_eq!(gait, replay(&g, seen.bias, &seen.sensed).as_slice());
    let kept: Vec<Sensors> = seen
        .sensed
        .iter()
        .map(|s| Sensors {
            heading_setpoint_cdeg: 2000,
            ..*s
        })
        .collect();
    assert_ne!(
        gait[16..],
        replay(&g, seen.bias, &kept)[16..],
        "the change did nothing"
    );
}

#[test]
fn a_missing_imu_is_a_typed_refusal_and_a_silent_one_a_safe_stop() {
    let mut absent = bus(false);
    let (result, _) = walk(&mut absent, &closed_loop(), 0, None);
    assert_eq!(
        result.unwrap_err(),
        PlayError::Sensor(SensorFault::ImuSilent)
    );
    assert!(goal_packets(&absent.transport().written.borrow()).is_empty());
    assert!(
        absent
            .transport()
            .vb
            .tables()
            .iter()
            .all(|t| !t.torque_enabled())
    );

    let mut silent = bus(true);
    // Answers the start-up reads, the bias and 10 net updates, then nothing.
    silent.transport_mut().imu_answers = 2 + usize::from(GYRO_BIAS_SAMPLES) + 10;
    let (result, seen) = walk(&mut silent, &closed_loop(), 0, None);
    let r = result.unwrap().report;
    assert_eq!(r.reason, StopReason::Sensor(SensorFault::ImuSilent));
    assert_eq!(exit_code(&r.reason), 13);
    assert_eq!(seen.sensed.len(), 11, "10 fresh and one reused");
    assert!(
        silent
            .transport()
            .vb
            .tables()
            .iter()
            .all(|t| !t.torque_enabled())
    );
}

#[test]
fn an_open_loop_genome_puts_the_same_bytes_on_the_bus_with_or_without_an_imu() {
    let mut without = bus(false);
    let mut with = bus(true);
    let (a, seen_a) = walk(&mut without, &golden(), 0, None);
    let (b, seen_b) = walk(&mut with, &golden(), 3000, Some((5, -1000)));
    assert_eq!(a.unwrap().report.sensors, None);
    assert_eq!(b.unwrap().report.sensors, None);
    assert!(seen_a.sensed.is_empty() && seen_b.sensed.is_empty());
    assert_eq!(
        *without.transport().written.borrow(),
        *with.transport().written.borrow()
    );
    assert_eq!(
        reads_to(&with.transport().written.borrow(), 100, imu::DATA_ADDRESS),
        0
    );
}
