//! The sequence with the host player's monitoring policy ([`Monitoring::Rate`])
//! against an in-process virtual bus on a fake clock: fast and deterministic. Every
//! byte the supervisor writes is recorded and decoded, and the goals are checked
//! against an independent run of the controller.

use std::convert::Infallible;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use controller::{BIOLOID_19, BioloidController, ControllerError, Genome, GenomeFileError};
use servo_bus::startup::StartupError;
use servo_bus::{Id, PositionTicks, StatusError, registers};
use supervisor::{Error, Event, Monitoring, Settings, Spin, StopReason};

type Report = supervisor::Report<19>;

mod common;
use common::{
    Fault, Rig, all_ids, assert_torque_off, expected_ticks, goal_writes, golden, packets, rig,
};

fn run(rig: &mut Rig, genome: &Genome, settings: &Settings) -> Result<Report, Error<Infallible>> {
    let stop = AtomicBool::new(false);
    supervisor::run(
        &mut rig.bus,
        genome,
        &BIOLOID_19,
        settings,
        &mut Spin,
        &stop,
        &mut |_| {},
    )
}

/// `s` seconds of the golden genome's 10 Hz gait, the player's monitoring at 5
/// sweeps a second, a short hold.
fn seconds(s: u64) -> Settings {
    Settings {
        net_updates: Some(10 * s),
        monitoring: Monitoring::Rate { sweeps_hz: 5.0 },
        hold_s: 0.2,
        ..Settings::default()
    }
}

/// Writes before the gait: the hold at the present pose, then the ramp and settle.
fn gait_part(writes: &[Vec<(u8, u16)>], report: &Report) -> Vec<Vec<(u8, u16)>> {
    let g = report.goal_writes as usize;
    // The last write is the safe stop's hold, a copy of the gait's last.
    assert_eq!(writes[writes.len() - 1], writes[writes.len() - 2]);
    writes[writes.len() - 1 - g..writes.len() - 1].to_vec()
}

#[test]
fn every_goal_write_is_the_controllers_targets_for_that_net_update() {
    let mut rig = rig(&all_ids(), None);
    let report = run(&mut rig, &golden(), &seconds(3)).unwrap();
    assert_eq!(report.reason, StopReason::Finished);
    assert_eq!(report.net_updates, 30);
    assert_eq!(report.goal_writes, 31, "step 0 and 30 net updates");
    let writes = goal_writes(&rig.written.borrow());
    let gait = gait_part(&writes, &report);

    let mut c = BioloidController::new(&golden(), &BIOLOID_19).unwrap();
    let mut targets = *c.targets();
    for (n, sent) in gait.iter().enumerate() {
        assert_eq!(sent, &expected_ticks(&targets), "net update {n}");
        targets = *c.step();
    }
    // The gait moves: not every write is the same pose.
    assert!(gait.windows(2).any(|w| w[0] != w[1]));
}

#[test]
fn interpolated_writes_keep_the_net_updates_exact_and_lie_between_them() {
    let mut rig = rig(&all_ids(), None);
    let config = Settings {
        bus_rate_hz: Some(40.0),
        ..seconds(2)
    };
    let report = run(&mut rig, &golden(), &config).unwrap();
    assert_eq!(report.net_updates, 20);
    assert_eq!(report.goal_writes, 81);
    assert_eq!(report.skipped, 0);
    let writes = goal_writes(&rig.written.borrow());
    let gait = gait_part(&writes, &report);
    let mut c = BioloidController::new(&golden(), &BIOLOID_19).unwrap();
    let mut net = vec![expected_ticks(c.targets())];
    for _ in 0..20 {
        net.push(expected_ticks(c.step()));
    }
    for (k, sent) in gait.iter().enumerate() {
        let (n, j) = (k / 4, k % 4);
        if j == 0 {
            assert_eq!(sent, &net[n], "net update {n}");
        } else {
            for (s, (a, b)) in sent.iter().zip(net[n].iter().zip(&net[n + 1])) {
                assert!(
                    s.1 >= a.1.min(b.1) && s.1 <= a.1.max(b.1),
                    "slot {k}: {s:?}"
                );
            }
        }
    }
}

#[test]
fn goals_are_clamped_to_the_ticks_nearest_the_layout_limits_and_to_the_angle_limits() {
    // Every output neuron saturated at +1: 1 rad on each joint, beyond several limits.
    let mut genes = *golden().genes();
    for j in 0..10 {
        genes[4 + 3 * j] = 0.0;
        genes[5 + 3 * j] = 0.0;
        genes[6 + 3 * j] = 100.0;
    }
    let genome = Genome::for_layout(genes, &BIOLOID_19).unwrap();
    let mut rig = rig(&all_ids(), None);
    // The right knee's servo allows no more than 600 ticks (0.45 rad).
    rig.bus
        .transport_mut()
        .vb
        .servo_mut(13)
        .unwrap()
        .set(&registers::CCW_ANGLE_LIMIT, 600);
    let report = run(&mut rig, &genome, &seconds(1)).unwrap();
    assert_eq!(report.reason, StopReason::Finished);
    let writes = goal_writes(&rig.written.borrow());
    for w in &writes {
        for (&(id, ticks), joint) in w.iter().zip(&BIOLOID_19.joints) {
            assert_eq!(id, joint.servo_id);
            // Within half a tick of the joint's range: its limits' nearest ticks.
            let r = PositionTicks(ticks).to_radians();
            let half_tick = PositionTicks::RAD_PER_TICK / 2.0;
            assert!(
                r >= joint.min_rad - half_tick && r <= joint.max_rad + half_tick,
                "{}: {ticks}",
                joint.name
            );
        }
        assert!(w[12].1 <= 600, "angle limit of servo 13: {}", w[12].1);
    }
    let last = writes.last().unwrap();
    // r_hip_yaw: 0.5 rad is 609.8 ticks, so its limit is tick 610 (0.5011 rad), the
    // tick the simulation sends for a target at the limit.
    assert_eq!(last[6], (7, 610));
    assert_eq!(last[12], (13, 600));
    assert_eq!(report.limits[12].max, PositionTicks(600));
}

#[test]
fn a_genome_for_another_layout_is_refused_before_any_byte_is_sent() {
    let mut other = BIOLOID_19;
    other.joints[12].max_rad = 1.9;
    let genome = Genome::for_layout(*golden().genes(), &other).unwrap();
    let mut rig = rig(&all_ids(), None);
    let e = run(&mut rig, &genome, &seconds(1)).unwrap_err();
    match &e {
        Error::Controller(ControllerError::Incompatible(GenomeFileError::LayoutMismatch {
            expected,
            found,
        })) => {
            assert_eq!(*expected, BIOLOID_19.fingerprint());
            assert_eq!(*found, other.fingerprint());
        }
        other => panic!("{other:?}"),
    }
    assert!(e.to_string().contains("layout"), "{e}");
    assert!(rig.written.borrow().is_empty());
}

/// No goal, no torque: nothing that could move a servo was written.
fn nothing_moved(rig: &Rig) {
    for (code, bytes, sync) in packets(&rig.written.borrow()) {
        assert!(sync.is_none(), "a SYNC_WRITE was sent");
        if code == 0x03 {
            let address = bytes[5];
            assert!(
                address != registers::TORQUE_ENABLE.address
                    && address != registers::GOAL_POSITION.address,
                "wrote address {address}"
            );
        }
    }
    for t in rig.bus.transport().vb.tables() {
        assert!(!t.torque_enabled());
    }
}

#[test]
fn start_up_fails_on_a_missing_servo() {
    let ids: Vec<u8> = (1..=18).collect();
    let mut rig = rig(&ids, None);
    let e = run(&mut rig, &golden(), &seconds(1)).unwrap_err();
    assert!(
        matches!(e, Error::Startup(StartupError::Missing { id }) if id.raw() == 19),
        "{e:?}"
    );
    assert!(e.to_string().contains("servo 19"), "{e}");
    nothing_moved(&rig);
}

#[test]
fn start_up_fails_on_a_servo_that_is_not_an_ax12() {
    let mut rig = rig(&all_ids(), None);
    let vb = &mut rig.bus.transport_mut().vb;
    vb.servo_mut(7).unwrap().set(&registers::MODEL_NUMBER, 29); // an MX-28
    let e = run(&mut rig, &golden(), &seconds(1)).unwrap_err();
    assert!(
        matches!(e, Error::Startup(StartupError::WrongModel { id, model: 29 }) if id.raw() == 7),
        "{e:?}"
    );
    nothing_moved(&rig);
}

#[test]
fn start_up_fails_on_a_low_voltage() {
    let mut rig = rig(&all_ids(), None);
    let vb = &mut rig.bus.transport_mut().vb;
    vb.servo_mut(11)
        .unwrap()
        .set(&registers::PRESENT_VOLTAGE, 84);
    let e = run(&mut rig, &golden(), &seconds(1)).unwrap_err();
    assert!(
        matches!(e, Error::Startup(StartupError::Voltage { id, raw: 84 }) if id.raw() == 11),
        "{e:?}"
    );
    assert!(e.to_string().contains("8.4 V"), "{e}");
    nothing_moved(&rig);
}

#[test]
fn torque_goes_on_holding_the_present_pose_then_the_ramp_starts_from_it() {
    let mut rig = rig(&all_ids(), None);
    let vb = &mut rig.bus.transport_mut().vb;
    // Servo 1 found at 300 ticks, servo 13 (knee, 0..2 rad) found bent backward.
    vb.servo_mut(1)
        .unwrap()
        .set(&registers::PRESENT_POSITION, 300);
    vb.servo_mut(13)
        .unwrap()
        .set(&registers::PRESENT_POSITION, 400);
    let report = run(
        &mut rig,
        &golden(),
        &Settings {
            net_updates: Some(5),
            ..seconds(1)
        },
    )
    .unwrap();
    let all = packets(&rig.written.borrow());
    let first_goal = all
        .iter()
        .position(|(_, _, s)| s.as_ref().is_some_and(|s| s.0 == 30))
        .unwrap();
    let first_torque = all
        .iter()
        .position(|(code, b, _)| *code == 0x03 && b[5] == registers::TORQUE_ENABLE.address)
        .unwrap();
    let slow = all
        .iter()
        .position(|(_, _, s)| s.as_ref().is_some_and(|s| s.0 == 32))
        .unwrap();
    assert!(slow < first_goal && first_goal < first_torque);
    let writes = goal_writes(&rig.written.borrow());
    assert_eq!(writes[0][0], (1, 300), "hold where it stands");
    assert_eq!(writes[0][12], (13, 512), "clamped into the knee's 0..2 rad");
    // The ramp moves servo 1 monotonically from 300 to its step-0 goal.
    let step0 = expected_ticks(
        BioloidController::new(&golden(), &BIOLOID_19)
            .unwrap()
            .targets(),
    );
    let ramp: Vec<u16> = writes.iter().map(|w| w[0].1).collect();
    let end = writes.len() - 1 - report.goal_writes as usize;
    assert!(ramp[..end].windows(2).all(|w| w[0] <= w[1]));
    assert_eq!(writes[end - 1], step0, "the ramp ends at step 0");
    // 1 s minimum, or the ramp speed: (512 - 300) ticks ≈ 1.08 rad at 0.5 rad/s.
    assert!(
        report.ramp_s > 2.0 && report.ramp_s < 2.4,
        "{}",
        report.ramp_s
    );
}

#[test]
fn overload_stops_safely() {
    let fault = Some((
        Duration::from_secs(4),
        4,
        Fault::Error(StatusError::OVERLOAD),
    ));
    let mut rig = rig(&all_ids(), fault);
    let report = run(&mut rig, &golden(), &seconds(20)).unwrap();
    let id5 = Id::servo(5).unwrap();
    assert_eq!(
        report.reason,
        StopReason::ServoError {
            id: id5,
            error: StatusError::OVERLOAD
        }
    );
    assert!(report.net_updates < 40, "{}", report.net_updates);
    assert_torque_off(&rig);
}

#[test]
fn overheating_reading_stops_safely() {
    let fault = Some((Duration::from_secs(4), 8, Fault::Temperature(67)));
    let mut rig = rig(&all_ids(), fault);
    let report = run(&mut rig, &golden(), &seconds(20)).unwrap();
    assert!(
        matches!(report.reason, StopReason::OutOfRange { id, .. } if id.raw() == 9),
        "{:?}",
        report.reason
    );
    assert_torque_off(&rig);
}

#[test]
fn a_servo_that_stops_answering_stops_safely() {
    let mut rig = rig(&all_ids(), None);
    rig.bus.transport_mut().silent_from = Some((4_000_000, 9));
    let report = run(&mut rig, &golden(), &seconds(20)).unwrap();
    assert_eq!(
        report.reason,
        StopReason::Silent {
            id: Id::servo(9).unwrap()
        }
    );
    // Read every 0.2 s: three misses in a row, then on until a second without answer.
    assert!(
        (5..=7).contains(&report.missed_reads),
        "{}",
        report.missed_reads
    );
    // The silent servo cannot be reached, but the broadcast reaches the rest.
    for t in rig.bus.transport().vb.tables() {
        if t.id() != 9 {
            assert!(!t.torque_enabled(), "servo {}", t.id());
        }
    }
}

#[test]
fn the_stop_flag_stops_safely() {
    let mut rig = rig(&all_ids(), None);
    let stop = AtomicBool::new(false);
    let mut gait_samples = 0;
    let report = supervisor::run(
        &mut rig.bus,
        &golden(),
        &BIOLOID_19,
        &seconds(20),
        &mut Spin,
        &stop,
        &mut |e| {
            if let Event::Sample(s) = e {
                if s.robot_s > 1.0 {
                    gait_samples += 1;
                    stop.store(true, Ordering::Relaxed);
                }
            }
        },
    )
    .unwrap();
    assert_eq!(report.reason, StopReason::Interrupted);
    assert!(gait_samples >= 1);
    assert!(
        (10..=12).contains(&report.net_updates),
        "{}",
        report.net_updates
    );
    assert_torque_off(&rig);
}

#[test]
fn monitoring_reads_every_servo_and_the_fake_schedule_is_on_time() {
    let mut rig = rig(&all_ids(), None);
    let mut seen = [0u32; 20];
    let stop = AtomicBool::new(false);
    let report = supervisor::run(
        &mut rig.bus,
        &golden(),
        &BIOLOID_19,
        &seconds(4),
        &mut Spin,
        &stop,
        &mut |e| {
            if let Event::Sample(s) = e {
                if s.robot_s >= 0.0 {
                    seen[usize::from(s.id.raw())] += 1;
                }
            }
        },
    )
    .unwrap();
    // 5 sweeps a second for 4 s: each servo read about 20 times.
    for (id, &n) in seen.iter().enumerate().skip(1) {
        assert!((18..=22).contains(&n), "servo {id}: {n} reads");
    }
    assert!((4.5..=5.5).contains(&report.sweeps_per_s(1.0)));
    // The fake clock moves 20 µs a reading: lateness is a few readings at most.
    assert!(
        report.max_late < Duration::from_micros(200),
        "{:?}",
        report.max_late
    );
    assert_eq!(report.overruns, 0);
}

#[test]
fn speedup_shortens_the_wall_schedule_not_the_gait() {
    let mut rig = rig(&all_ids(), None);
    let config = Settings {
        speedup: 4.0,
        ..seconds(4)
    };
    let report = run(&mut rig, &golden(), &config).unwrap();
    assert_eq!(report.net_updates, 40);
    let wall = report.wall.as_secs_f64();
    assert!((0.99..1.02).contains(&wall), "{wall}");
}

#[test]
fn bad_settings_are_refused() {
    for config in [
        Settings {
            bus_rate_hz: Some(15.0),
            ..seconds(1)
        },
        Settings {
            speedup: 0.0,
            ..seconds(1)
        },
        Settings {
            monitoring: Monitoring::Rate { sweeps_hz: 0.0 },
            ..seconds(1)
        },
        Settings {
            hold_s: f32::NAN,
            ..seconds(1)
        },
    ] {
        let mut rig = rig(&all_ids(), None);
        let e = run(&mut rig, &golden(), &config).unwrap_err();
        assert!(matches!(e, Error::Settings(_)), "{e:?}");
        assert!(rig.written.borrow().is_empty());
    }
}

#[test]
fn monitoring_resumes_after_one_stalled_read() {
    // Regression: a read that took longer than a bus period made the estimated read
    // cost exceed every idle gap, and monitoring (so fault detection) stopped for good.
    let mut rig = rig(&all_ids(), None);
    rig.bus.transport_mut().stall_at = Some(5_000_000);
    let stop = AtomicBool::new(false);
    let mut last_read = 0.0f64;
    let report = supervisor::run(
        &mut rig.bus,
        &golden(),
        &BIOLOID_19,
        &seconds(8),
        &mut Spin,
        &stop,
        &mut |e| {
            if let Event::Sample(s) = e {
                last_read = last_read.max(s.robot_s);
            }
        },
    )
    .unwrap();
    assert_eq!(report.reason, StopReason::Finished);
    assert!(report.overruns >= 1, "the stall is seen as lateness");
    assert!(last_read > 7.5, "last monitoring read at {last_read} s");
}
