//! `play::play` with closed-loop genomes against the in-process virtual bus with its IMU
//! at ID 100 (as `sim-harness serve` has it): the sensors are read every net update, a
//! heading change reaches the controller, a missing or silent IMU stops with its typed
//! reason, and an open-loop genome's traffic is the same with or without an IMU.

use std::convert::Infallible;
use std::sync::atomic::{AtomicBool, AtomicI16, Ordering};
use std::time::Duration;

use controller::{BIOLOID_19, Genome, Sensors};
use play::{PlayConfig, PlayError, Played, exit_code};
use servo_bus::imu;
use servo_bus::startup::{GoalLimits, Profile};
use servo_bus::{Bus, Id, PositionTicks, registers};
use supervisor::sensing::GYRO_BIAS_SAMPLES;
use supervisor::{Event, SensorFault, Spin, StopReason};
use test_support::virtual_link::{
    FakeClock, SensorLink, SensorPlant, closed_loop, golden, reads_of, replay_targets, sensor_bus,
};
use test_support::wire::{Sent, record_all};

/// The virtual bus of 19 servos, the IMU at 100 if `with_imu`: a gyro bias of
/// (20, -8, 5) raw and both ankles' loads running through 0..2048.
fn bus(with_imu: bool) -> Bus<SensorLink, FakeClock> {
    let plant = SensorPlant::new([20, -8, 5], |ms| [(ms % 2048) as u16; 2]);
    sensor_bus(plant, with_imu, false)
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
    bus: &mut Bus<SensorLink, FakeClock>,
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
    let ids: Vec<u8> = BIOLOID_19.joints.iter().map(|j| j.servo_id).collect();
    record_all(bytes, &ids)
        .into_iter()
        .filter_map(|s| match s {
            Sent::Goals(g) => Some(g),
            _ => None,
        })
        .collect()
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
    replay_targets(genome, bias, sensed)
        .iter()
        .map(goals)
        .collect()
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
        reads_of(&bytes, 100, imu::DATA_ADDRESS),
        usize::from(GYRO_BIAS_SAMPLES) + 30
    );
    assert_eq!(reads_of(&bytes, 15, registers::PRESENT_LOAD.address), 30);
    assert_eq!(reads_of(&bytes, 16, registers::PRESENT_LOAD.address), 30);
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
    let answered = 2 + usize::from(GYRO_BIAS_SAMPLES) + 10;
    silent.transport_mut().silent_reads = answered + 1..usize::MAX;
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
        reads_of(&with.transport().written.borrow(), 100, imu::DATA_ADDRESS),
        0
    );
}
