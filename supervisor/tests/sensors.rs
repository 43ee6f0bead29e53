//! Closed-loop genomes on the virtual bus with its IMU at ID 100: the sensors are read
//! before every net update and what the controller steps with is what the wire carries,
//! bit for bit; the heading setpoint reaches the controller; a missing or silent IMU is a
//! typed refusal or a safe stop; one missed read reuses the last; an open-loop genome's
//! traffic does not change at all.

mod common;

use std::cell::RefCell;
use std::convert::Infallible;
use std::rc::Rc;
use std::sync::atomic::{AtomicBool, AtomicI16, Ordering};
use std::time::Duration;

use common::{expected_ticks, goal_writes, golden, packets};
use controller::{BIOLOID_19, Feedback, Genome, Sensors};
use servo_bus::imu::{self, ImuReading};
use servo_bus::virtual_bus::VirtualBus;
use servo_bus::{Bus, registers};
use supervisor::sensing::GYRO_BIAS_SAMPLES;
use supervisor::{
    BusImu, Error, Event, Monitoring, Report, SensorFault, Settings, Spin, StopReason,
};
use test_support::virtual_link::{
    FakeClock, SensorLink, SensorPlant, closed_loop, reads_of, replay_targets, sensor_bus,
};

/// The gyro's zero-rate reading in the plant, raw.
const BIAS: [i16; 3] = [37, -21, 12];

/// The plant: the gyro at [`BIAS`], the left ankle's (16) load clockwise and moving,
/// the right's (15) counter-clockwise (the direction bit, 1024, set) and moving.
fn plant() -> SensorPlant {
    SensorPlant::new(BIAS, |ms| {
        [(ms % 1024) as u16, 1024 + (ms * 7 % 1024) as u16]
    })
}

struct Rig {
    bus: Bus<SensorLink, FakeClock>,
    written: Rc<RefCell<Vec<u8>>>,
}

/// 19 servos, the IMU at 100 if `with_imu`, wire timing at 1 Mbps if `wire`.
fn rig(with_imu: bool, wire: bool) -> Rig {
    let bus = sensor_bus(plant(), with_imu, wire);
    let written = Rc::clone(&bus.transport().written);
    Rig { bus, written }
}

/// READs of the IMU at start-up: its Model Number and its Return Delay Time.
const START_READS: usize = 2;

fn settings(net_updates: u64, monitoring: Monitoring) -> Settings {
    Settings {
        net_updates: Some(net_updates),
        monitoring,
        ..Settings::default()
    }
}

/// What a run observed of the sensors.
#[derive(Default)]
struct Seen {
    bias: Option<([i16; 3], u16)>,
    sensed: Vec<Sensors>,
    reused: Vec<bool>,
    goal_writes: usize,
}

/// Runs `genome`; at the `change_at`th gait goal write the heading setpoint becomes
/// `to_cdeg`.
fn walk(
    rig: &mut Rig,
    genome: &Genome,
    s: &Settings,
    change: Option<(usize, i16)>,
) -> (Result<Report<19>, Error<Infallible>>, Seen) {
    let heading = AtomicI16::new(0);
    let mut seen = Seen::default();
    let result = supervisor::run_sensed(
        &mut rig.bus,
        genome,
        &BIOLOID_19,
        s,
        &mut BusImu::default(),
        &heading,
        &mut Spin,
        &AtomicBool::new(false),
        &mut |e| match e {
            Event::GyroBias { raw, samples } => seen.bias = Some((raw, samples)),
            Event::Sensed {
                sensors, reused, ..
            } => {
                seen.sensed.push(*sensors);
                seen.reused.push(reused);
            }
            Event::Wrote { .. } => {
                seen.goal_writes += 1;
                if let Some((at, to)) = change {
                    if seen.goal_writes == at {
                        heading.store(to, Ordering::Relaxed);
                    }
                }
            }
            _ => {}
        },
    );
    (result, seen)
}

/// The gait's goal writes: the last `1 + net_updates` before the safe stop's repeat.
fn gait_part(rig: &Rig, report: &Report<19>) -> Vec<Vec<(u8, u16)>> {
    let writes = goal_writes(&rig.written.borrow());
    let n = report.goal_writes as usize;
    writes[writes.len() - 1 - n..writes.len() - 1].to_vec()
}

/// The host controller fed what the run says it read: its targets as ticks.
fn replay(genome: &Genome, bias: [i16; 3], sensed: &[Sensors]) -> Vec<Vec<(u8, u16)>> {
    replay_targets(genome, bias, sensed)
        .iter()
        .map(expected_ticks)
        .collect()
}

#[test]
fn a_closed_loop_genome_reads_the_imu_and_both_loads_before_every_net_update() {
    for monitoring in [
        Monitoring::AfterEachWrite,
        Monitoring::Rate { sweeps_hz: 5.0 },
    ] {
        let mut rig = rig(true, false);
        let g = closed_loop();
        let (result, seen) = walk(&mut rig, &g, &settings(40, monitoring), None);
        let report = result.unwrap();
        assert_eq!(report.reason, StopReason::Finished, "{monitoring:?}");
        let stats = report.sensors.expect("closed loop reports its sensors");
        assert_eq!(stats.updates, 40);
        assert_eq!(stats.reused, 0);
        assert_eq!(seen.sensed.len(), 40);

        // The bias: 32 samples standing still, the plant's bias within the wobble's mean.
        let (bias, samples) = seen.bias.unwrap();
        assert_eq!(samples, GYRO_BIAS_SAMPLES);
        assert_eq!(stats.gyro_bias_raw, bias);
        for k in 0..3 {
            assert!((bias[k] - BIAS[k]).abs() <= 5, "{bias:?} against {BIAS:?}");
        }

        // One IMU read per net update after the calibration, one load read per ankle.
        let bytes = rig.written.borrow();
        assert_eq!(reads_of(&bytes, 100, imu::MODEL_NUMBER.address), 1);
        let imu_reads = reads_of(&bytes, 100, imu::DATA_ADDRESS);
        assert_eq!(imu_reads, usize::from(GYRO_BIAS_SAMPLES) + 40);
        assert_eq!(reads_of(&bytes, 15, registers::PRESENT_LOAD.address), 40);
        assert_eq!(reads_of(&bytes, 16, registers::PRESENT_LOAD.address), 40);
        drop(bytes);

        // The readings move (fresh samples, both loads with their direction bits) ...
        assert!(
            seen.sensed
                .windows(2)
                .all(|w| w[0].gyro_raw != w[1].gyro_raw)
        );
        assert!(seen.sensed.iter().all(|s| s.foot_load_raw[0] < 1024));
        assert!(seen.sensed.iter().all(|s| s.foot_load_raw[1] >= 1024));
        // ... and the wire carries the host controller's targets for exactly them.
        let wire = gait_part(&rig, &report);
        assert_eq!(wire, replay(&g, bias, &seen.sensed), "{monitoring:?}");
        // The controller does feel them: open-loop targets differ.
        let open = replay(
            &g.with_feedback(Feedback::NONE).unwrap(),
            bias,
            &seen.sensed,
        );
        assert_ne!(wire, open);
    }
}

#[test]
fn a_heading_change_mid_walk_reaches_the_controller() {
    let mut rig = rig(true, false);
    let g = closed_loop();
    let s = settings(30, Monitoring::AfterEachWrite);
    // From the 11th gait write (net update 10) on, walk 30° to the left.
    let (result, seen) = walk(&mut rig, &g, &s, Some((11, 3000)));
    let report = result.unwrap();
    assert_eq!(report.reason, StopReason::Finished);
    let headings: Vec<i16> = seen
        .sensed
        .iter()
        .map(|s| s.heading_setpoint_cdeg)
        .collect();
    assert_eq!(&headings[..10], &[0; 10]);
    assert_eq!(&headings[10..], &[3000; 20]);
    let bias = seen.bias.unwrap().0;
    let wire = gait_part(&rig, &report);
    assert_eq!(wire, replay(&g, bias, &seen.sensed));
    // Without the change the targets after it would have been others.
    let unchanged: Vec<Sensors> = seen
        .sensed
        .iter()
        .map(|s| Sensors {
            heading_setpoint_cdeg: 0,
            ..*s
        })
        .collect();
    let straight = replay(&g, bias, &unchanged);
    assert_eq!(wire[..11], straight[..11]);
    assert_ne!(wire[11..], straight[11..]);
}

#[test]
fn a_missing_imu_is_refused_before_torque_goes_on() {
    let mut rig = rig(false, false);
    let (result, _) = walk(
        &mut rig,
        &closed_loop(),
        &settings(10, Monitoring::AfterEachWrite),
        None,
    );
    assert_eq!(result.unwrap_err(), Error::Sensor(SensorFault::ImuSilent));
    let bytes = rig.written.borrow();
    assert!(goal_writes(&bytes).is_empty(), "goals were sent");
    for t in rig.bus.transport().vb.tables() {
        assert!(!t.torque_enabled());
    }
}

#[test]
fn a_servo_where_the_imu_should_be_is_refused() {
    // Servo 19 answers at ID 100's place: a 20th AX-12A with ID 100.
    let mut rig = rig(false, false);
    let ids: Vec<u8> = (1..=19).chain([100]).collect();
    rig.bus.transport_mut().vb = VirtualBus::new(&ids, plant()).unwrap();
    let (result, _) = walk(
        &mut rig,
        &closed_loop(),
        &settings(10, Monitoring::AfterEachWrite),
        None,
    );
    assert_eq!(
        result.unwrap_err(),
        Error::Sensor(SensorFault::NotAnImu { model: 12 })
    );
}

#[test]
fn an_imu_that_goes_silent_mid_gait_stops_safely() {
    let mut rig = rig(true, false);
    // Silent from the 30th net update's read on, for good.
    let from = START_READS + usize::from(GYRO_BIAS_SAMPLES) + 30;
    rig.bus.transport_mut().silent_reads = from..usize::MAX;
    let (result, seen) = walk(
        &mut rig,
        &closed_loop(),
        &settings(200, Monitoring::AfterEachWrite),
        None,
    );
    let report = result.unwrap();
    assert_eq!(report.reason, StopReason::Sensor(SensorFault::ImuSilent));
    // The first miss reused the last reading; the second stopped before its write.
    assert_eq!(seen.reused.last(), Some(&true));
    assert_eq!(report.sensors.unwrap().reused, 1);
    let writes = goal_writes(&rig.written.borrow());
    let n = writes.len();
    assert_eq!(
        writes[n - 1],
        writes[n - 2],
        "the safe stop repeats the last goals"
    );
    for t in rig.bus.transport().vb.tables() {
        assert!(!t.torque_enabled(), "{} still has torque", t.id());
    }
}

#[test]
fn one_missed_imu_read_reuses_the_last_reading_and_walks_on() {
    let mut rig = rig(true, false);
    // The 30th net update's IMU read goes unanswered.
    let k = START_READS + usize::from(GYRO_BIAS_SAMPLES) + 30;
    rig.bus.transport_mut().silent_reads = k..k + 1;
    let g = closed_loop();
    let (result, seen) = walk(
        &mut rig,
        &g,
        &settings(60, Monitoring::AfterEachWrite),
        None,
    );
    let report = result.unwrap();
    assert_eq!(report.reason, StopReason::Finished);
    assert_eq!(report.sensors.unwrap().reused, 1);
    let k = seen.reused.iter().position(|&r| r).unwrap();
    assert_eq!(k, 29);
    let (now, before) = (seen.sensed[k], seen.sensed[k - 1]);
    assert_eq!(
        (now.gyro_raw, now.accel_raw),
        (before.gyro_raw, before.accel_raw)
    );
    let wire = gait_part(&rig, &report);
    assert_eq!(wire, replay(&g, seen.bias.unwrap().0, &seen.sensed));
}

#[test]
fn an_open_loop_genome_reads_no_sensor_and_its_traffic_is_unchanged() {
    let g = golden();
    assert!(!g.is_closed_loop());
    let s = settings(30, Monitoring::Rate { sweeps_hz: 5.0 });
    // Without an IMU on the bus, through `run`: the traffic as before sensors existed.
    let mut plain = rig(false, false);
    let report = supervisor::run(
        &mut plain.bus,
        &g,
        &BIOLOID_19,
        &s,
        &mut Spin,
        &AtomicBool::new(false),
        &mut |_| {},
    )
    .unwrap();
    assert!(report.sensors.is_none());
    // With an IMU on the bus and a heading change, through `run_sensed`.
    let mut sensed = rig(true, false);
    let (result, seen) = walk(&mut sensed, &g, &s, Some((5, 4500)));
    let again = result.unwrap();
    assert!(seen.sensed.is_empty() && seen.bias.is_none());
    assert_eq!(
        *plain.written.borrow(),
        *sensed.written.borrow(),
        "bytes differ"
    );
    assert_eq!(report.goal_writes, again.goal_writes);
    assert_eq!(
        reads_of(&sensed.written.borrow(), 100, imu::DATA_ADDRESS),
        0
    );
    assert!(
        packets(&sensed.written.borrow())
            .iter()
            .all(|(_, raw, _)| raw[2] != 100),
        "a packet to the IMU"
    );
}

/// The bus time of the sensor reads at 1 Mbps, with the profile's 100 µs Return Delay:
/// an IMU READ is 8 bytes out and 6 + 26 back, 400 µs on the wire; each load READ 8 and
/// 6 + 2, 160 µs; plus three return delays, 1 020 µs in all, against the 100 ms net
/// period. (The fake clock adds 20 µs of polling.)
#[test]
fn sensor_reads_take_about_a_millisecond_of_each_100_ms_net_period_at_1_mbps() {
    let mut rig = rig(true, true);
    let (result, _) = walk(
        &mut rig,
        &closed_loop(),
        &settings(50, Monitoring::AfterEachWrite),
        None,
    );
    let report = result.unwrap();
    assert_eq!(report.reason, StopReason::Finished);
    let s = report.sensors.unwrap();
    println!(
        "sensor reads per net update: min {} µs, mean {} µs, max {} µs of {} ms ({:.2} %)",
        s.min.as_micros(),
        s.mean.as_micros(),
        s.max.as_micros(),
        s.net_period.as_millis(),
        100.0 * s.mean_fraction()
    );
    assert_eq!(s.net_period, Duration::from_millis(100));
    assert!(s.min >= Duration::from_micros(1020), "{s:?}");
    assert!(s.max < Duration::from_micros(1100), "{s:?}");
    // The writes stay on time: the reads are done before the deadline.
    assert!(report.max_late < Duration::from_micros(200), "{report:?}");
}

#[test]
fn a_frozen_or_dead_imu_stops_before_the_gait() {
    for (reading, fault) in [
        // A level chip whose sample counter never moves.
        (
            ImuReading {
                gyro_sum: [7; 3],
                sample_count: 7,
                gyro_raw: [3, -2, 1],
                accel_raw: [0, 0, 16384],
            },
            SensorFault::ImuStale,
        ),
        // A dead one: every word zero.
        (ImuReading::default(), SensorFault::ImuStuck),
    ] {
        let mut rig = rig(true, false);
        rig.bus.transport_mut().imu_override = Some(reading);
        let (result, seen) = walk(
            &mut rig,
            &closed_loop(),
            &settings(20, Monitoring::AfterEachWrite),
            None,
        );
        let report = result.unwrap();
        assert_eq!(report.reason, StopReason::Sensor(fault));
        assert_eq!(report.net_updates, 0);
        assert!(seen.bias.is_none() && seen.sensed.is_empty());
        for t in rig.bus.transport().vb.tables() {
            assert!(!t.torque_enabled());
        }
    }
}
