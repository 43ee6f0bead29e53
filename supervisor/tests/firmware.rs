//! The firmware's sequence on the host: `firmware/walker`'s settings (one monitoring
//! read after every goal write, 120 net updates) and the paths its QEMU tests
//! (`tests/tests/walker_firmware.rs`) check on the emulated Cortex-M3, here on the
//! virtual AX-12A bus and a fake clock: the gait's goal packets are the host
//! controller's bit for bit, the safe stop repeats the last goals and turns torque
//! off; a corrupt embedded genome is refused with nothing sent; Overload or 66 °C on a
//! servo mid-gait stop within one sweep of the layout; a silent servo stops too.

use std::convert::Infallible;
use std::sync::atomic::AtomicBool;

use controller::{BIOLOID_19, BioloidController, Genome, GenomeFile, GenomeFileError};
use servo_bus::{Id, StatusError};
use supervisor::{Error, Monitoring, Settings, Spin, StopReason};
use test_support::wire::{BROADCAST, Sent, assert_safe_stop, gait, record_all, torque_offs_after};

mod common;
use common::{Fault, Rig, all_ids, assert_torque_off, expected_ticks, golden, rig};

type Report = supervisor::Report<19>;

/// `walker::settings(Some(120))` (firmware/walker/src/lib.rs), restated: the
/// supervisor's defaults with a read after each write, as the lm3s6965 board runs.
fn firmware_settings() -> Settings {
    Settings {
        net_updates: Some(120),
        monitoring: Monitoring::AfterEachWrite,
        ..Settings::default()
    }
}

fn sent(rig: &Rig) -> Vec<Sent> {
    record_all(&rig.written.borrow(), &all_ids())
}

/// The firmware's embedded genome: the golden genome's binary file.
fn embedded() -> Vec<u8> {
    GenomeFile::emit(&golden()).to_vec()
}

fn walk(rig: &mut Rig, genome: &[u8]) -> Result<Report, Error<Infallible>> {
    supervisor::run_file(
        &mut rig.bus,
        genome,
        &BIOLOID_19,
        &firmware_settings(),
        &mut Spin,
        &AtomicBool::new(false),
        &mut |_| {},
    )
}

fn ticks(targets: &[f32; 19]) -> Vec<u16> {
    expected_ticks(targets)
        .into_iter()
        .map(|(_, t)| t)
        .collect()
}

#[test]
fn the_gait_goals_are_the_hosts_bit_for_bit_then_hold_and_torque_off() {
    let mut rig = rig(&all_ids(), None);
    let report = walk(&mut rig, &embedded()).unwrap();
    assert_eq!(report.reason, StopReason::Finished);
    assert_eq!(report.net_updates, 120);
    let sent = sent(&rig);
    let wire = gait(&sent);
    // Step 0, 120 net updates, then the safe stop's repeat of the last goals.
    assert_eq!(wire.len(), 122);
    let mut c = BioloidController::new(&golden(), &BIOLOID_19).unwrap();
    assert_eq!(wire[0], ticks(c.targets()), "step 0");
    for (n, goals) in wire[1..121].iter().enumerate() {
        assert_eq!(*goals, ticks(c.step()), "net update {}", n + 1);
    }
    assert_eq!(wire[121], wire[120], "the safe stop holds the last goals");
    let last = sent
        .iter()
        .rposition(|s| matches!(s, Sent::Goals(_)))
        .unwrap();
    let offs = torque_offs_after(&sent, last);
    assert_eq!(offs.first(), Some(&BROADCAST), "torque off broadcast first");
    assert_eq!(offs.len(), 1 + 19, "then each servo");
    assert_torque_off(&rig);
    // One read after every write: the ramp's, step 0's and the 120 updates'.
    let writes = report.ramp_slots + 1 + report.goal_writes;
    assert!(
        report.samples >= writes - 1,
        "{} reads, {writes} writes",
        report.samples
    );
}

#[test]
fn a_corrupt_embedded_genome_is_refused_before_the_bus_is_touched() {
    let mut bytes = embedded();
    // One byte in the middle flipped, as the `corrupt-genome` feature's build.rs does.
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x01;
    let mut rig = rig(&all_ids(), None);
    let e = walk(&mut rig, &bytes).unwrap_err();
    assert!(
        matches!(e, Error::Genome(GenomeFileError::BadCrc { .. })),
        "{e:?}"
    );
    assert!(e.to_string().contains("embedded genome refused"), "{e}");
    assert!(rig.written.borrow().is_empty(), "packets sent");
    // A genome file for another layout is refused as well.
    let mut other = BIOLOID_19;
    other.joints[3].max_rad = 1.0;
    let g = Genome::for_layout(*golden().genes(), &other).unwrap();
    let e = walk(&mut rig, &GenomeFile::emit(&g)).unwrap_err();
    assert!(matches!(e, Error::Genome(_)), "{e:?}");
    assert!(rig.written.borrow().is_empty(), "packets sent");
}

/// With `fault` on servo 5 from the 30th goal packet on, the walk stops for a reason
/// `matches` accepts within one sweep of the 19 servos, holds the last goals, then
/// turns torque off.
fn stops_safely_on(fault: Fault, matches: impl Fn(&StopReason) -> bool) {
    let mut rig = rig(&all_ids(), None);
    rig.bus.transport_mut().after_goals = Some((30, 5, fault));
    let report = walk(&mut rig, &embedded()).unwrap();
    assert!(matches(&report.reason), "{:?}", report.reason);
    assert_safe_stop(&sent(&rig), 30 + 19 + 1);
    assert_torque_off(&rig);
}

#[test]
fn overload_on_a_servo_mid_gait_holds_then_torques_off() {
    let five = Id::servo(5).unwrap();
    stops_safely_on(Fault::Error(StatusError::OVERLOAD), |r| {
        *r == StopReason::ServoError {
            id: five,
            error: StatusError::OVERLOAD,
        }
    });
}

#[test]
fn a_servo_hotter_than_the_profile_mid_gait_holds_then_torques_off() {
    stops_safely_on(
        Fault::Temperature(66),
        |r| matches!(r, StopReason::OutOfRange { id, .. } if id.raw() == 5),
    );
}

#[test]
fn a_servo_that_stops_answering_mid_gait_stops_the_walk() {
    let mut rig = rig(&all_ids(), None);
    // Servo 9 falls silent 6 s in (the ramp takes about 2.5 s of that).
    rig.bus.transport_mut().silent_from = Some((6_000_000, 9));
    let report = walk(&mut rig, &embedded()).unwrap();
    assert_eq!(
        report.reason,
        StopReason::Silent {
            id: Id::servo(9).unwrap()
        }
    );
    // Read once per sweep of 19 writes at 10 Hz, 1.9 s apart: the third miss in a row
    // is also over a second without an answer.
    assert_eq!(report.missed_reads, 3);
    assert!(report.net_updates < 120);
    for t in rig.bus.transport().vb.tables() {
        if t.id() != 9 {
            assert!(!t.torque_enabled(), "servo {}", t.id());
        }
    }
}
