//! The servo model on the single-servo rig against the AX-12 datasheet and manual, through
//! the same rapier coupling (implicit armature/damping/friction, explicit drive torque,
//! backlash switch) as the robot.

use sim_harness::rig::rig_world;
use sim_harness::servo::{
    Ax12Params, DATASHEET_NO_LOAD_SPEED_RAD_S, DATASHEET_STALL_TORQUE_NM, rad_to_raw,
};
use sim_harness::{SimConfig, World};

const VERTICAL: [f32; 3] = [0.0, 0.0, 1.0];
const HORIZONTAL: [f32; 3] = [0.0, 1.0, 0.0];

fn cfg() -> SimConfig {
    SimConfig::default()
}

fn run(w: &mut World, seconds: f32) {
    let n = (seconds / w.dt_s()).round() as usize;
    for _ in 0..n {
        w.step();
    }
}

/// Mean output speed over `seconds` after `settle` s of running against `load` (opposing
/// positive motion), full duty towards +150°.
fn speed_under_load(load: f32) -> f32 {
    let p = Ax12Params::datasheet(12.0, 1f32.to_radians());
    let mut w = rig_world(VERTICAL, p, &cfg()).unwrap();
    w.set_pose(&[-2.0]);
    w.servo_mut(0).unwrap().registers.goal_position_raw = 1023;
    w.set_joint_load(0, -load);
    run(&mut w, 0.3);
    let (q0, _) = w.joint_state(0);
    run(&mut w, 0.2);
    let (q1, _) = w.joint_state(0);
    (q1 - q0) / 0.2
}

#[test]
fn no_load_speed_is_59_rpm_within_5_percent() {
    let v = speed_under_load(0.0);
    let rel = (v - DATASHEET_NO_LOAD_SPEED_RAD_S) / DATASHEET_NO_LOAD_SPEED_RAD_S;
    eprintln!(
        "no-load speed {v:.3} rad/s = {:.1} rpm ({:+.1} %)",
        v * 60.0 / core::f32::consts::TAU,
        rel * 100.0
    );
    assert!(rel.abs() < 0.05);
}

/// A dynamometer: speeds at four loads, a least-squares line, its load intercept is the
/// stall torque.
#[test]
fn stall_torque_is_1_5_nm_within_5_percent() {
    let loads = [0.3f32, 0.6, 0.9, 1.2];
    let speeds: Vec<f32> = loads.iter().map(|&l| speed_under_load(l)).collect();
    let stall = sim_harness::rig::stall_torque_from(&loads, &speeds);
    let rel = (stall - DATASHEET_STALL_TORQUE_NM) / DATASHEET_STALL_TORQUE_NM;
    eprintln!(
        "speeds {speeds:?} at loads {loads:?}: stall torque {stall:.3} N·m ({:+.1} %)",
        rel * 100.0
    );
    assert!(rel.abs() < 0.05);
    // And directly: just below the stall torque it still turns forward, just above it is
    // driven back.
    assert!(speed_under_load(0.97 * DATASHEET_STALL_TORQUE_NM) > 0.0);
    assert!(speed_under_load(1.15 * DATASHEET_STALL_TORQUE_NM) < 0.0);
}

/// A slow load reversal (±0.1 N·m at 1 Hz, above the motor's dry friction) on a holding
/// servo. The output-side sensor keeps the output near the goal, so the play shows where it
/// is on the real servo: between the motor side and the output (the flanks part by exactly
/// the configured dead band) and as extra output travel at each reversal.
#[test]
fn load_reversal_shows_the_configured_dead_band() {
    let probe = |backlash_deg: f32| -> (f32, f32, f32) {
        let b = backlash_deg.to_radians();
        let mut w = rig_world(VERTICAL, Ax12Params::datasheet(12.0, b), &cfg()).unwrap();
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        let mut plus = Vec::new();
        let mut minus = Vec::new();
        let steps = (6.0 / w.dt_s()) as usize;
        for i in 0..steps {
            let t = i as f32 * w.dt_s();
            w.set_joint_load(0, 0.1 * (core::f32::consts::TAU * t).sin());
            w.step();
            if t > 2.0 {
                let (q, _) = w.joint_state(0);
                lo = lo.min(q);
                hi = hi.max(q);
                let g = w.gear(0).unwrap();
                let phase = t % 1.0;
                if g.engaged && (phase - 0.25).abs() < 0.03 {
                    plus.push((q, g.motor_rad));
                }
                if g.engaged && (phase - 0.75).abs() < 0.03 {
                    minus.push((q, g.motor_rad));
                }
            }
        }
        let mean = |v: &[(f32, f32)], f: fn(&(f32, f32)) -> f32| {
            v.iter().map(f).sum::<f32>() / v.len() as f32
        };
        let d_out = mean(&plus, |x| x.0) - mean(&minus, |x| x.0);
        let d_motor = mean(&plus, |x| x.1) - mean(&minus, |x| x.1);
        (
            (hi - lo).to_degrees(),
            d_out.to_degrees(),
            (d_out - d_motor).to_degrees(),
        )
    };
    let (pp0, _, band0) = probe(0.0);
    let (pp1, out1, band1) = probe(1.0);
    let (pp2, out2, band2) = probe(2.0);
    eprintln!(
        "output p-p {pp0:.2}° / {pp1:.2}° / {pp2:.2}° with 0 / 1 / 2° backlash; \
         output between load peaks {out1:.2}° / {out2:.2}°; motor-output band {band0:.3}° / {band1:.3}° / {band2:.3}°"
    );
    assert!(band0.abs() < 1e-3);
    assert!((band1 - 1.0).abs() < 0.01, "{band1}");
    assert!((band2 - 2.0).abs() < 0.01, "{band2}");
    // The output travels further than without play: at least half the band more.
    assert!(pp1 > pp0 + 0.5, "{pp0} {pp1}");
    assert!(pp2 > pp0 + 1.0, "{pp0} {pp2}");
}

/// Margin 5, slope 16, punch 10 (the manual's example): after a 40-unit step the servo stops
/// inside the margin, and its holding stiffness under a load follows the slope.
#[test]
fn compliance_margin_and_slope_on_the_rig() {
    let mut w = rig_world(VERTICAL, Ax12Params::datasheet(12.0, 0.0), &cfg()).unwrap();
    {
        let r = &mut w.servo_mut(0).unwrap().registers;
        r.cw_compliance_margin = 5;
        r.ccw_compliance_margin = 5;
        r.cw_compliance_slope = 16;
        r.ccw_compliance_slope = 16;
        r.punch_raw = 10;
        r.goal_position_raw = 552;
    }
    run(&mut w, 1.0);
    let (q, v) = w.joint_state(0);
    let err = 552 - i32::from(rad_to_raw(q));
    eprintln!("after the step: error {err} units, speed {v:.4}");
    assert!(err.abs() <= 5, "{err}");
    assert!(v.abs() < 0.01);
    // 0.75 N·m of load needs ≈ half duty: the error grows to the margin plus about half the slope.
    w.set_joint_load(0, -0.75);
    run(&mut w, 1.0);
    let (q, _) = w.joint_state(0);
    let err = 552 - i32::from(rad_to_raw(q));
    eprintln!("under 0.75 N·m: error {err} units");
    assert!((5 + 6..=5 + 11).contains(&err), "{err}");
}

/// Torque off: the servo is limp; gravity swings a horizontal arm down. Torque on: it holds.
#[test]
fn torque_off_is_limp() {
    let p = Ax12Params::datasheet(12.0, 1f32.to_radians());
    let mut w = rig_world(HORIZONTAL, p, &cfg()).unwrap();
    run(&mut w, 1.0);
    let (held, _) = w.joint_state(0);
    eprintln!("held at {:.2}°", held.to_degrees());
    assert!(held.abs() < 2f32.to_radians());
    w.servo_mut(0).unwrap().registers.torque_enable = false;
    run(&mut w, 1.0);
    let (q, _) = w.joint_state(0);
    eprintln!("limp: {:.1}°", q.to_degrees());
    // +y axis: gravity turns the +x arm towards −z, a positive rotation.
    assert!(q > 60f32.to_radians(), "{}", q.to_degrees());
    assert_eq!(w.servo(0).unwrap().duty(), 0.0);
}

/// Moving Speed 200 = 22.2 rpm: a long move runs at that speed, not at 59 rpm.
#[test]
fn moving_speed_register_limits_the_speed() {
    let mut w = rig_world(
        VERTICAL,
        Ax12Params::datasheet(12.0, 1f32.to_radians()),
        &cfg(),
    )
    .unwrap();
    w.set_pose(&[-2.0]);
    {
        let r = &mut w.servo_mut(0).unwrap().registers;
        r.moving_speed_raw = 200;
        r.goal_position_raw = 1000;
    }
    run(&mut w, 0.3);
    let (q0, _) = w.joint_state(0);
    run(&mut w, 0.5);
    let (q1, _) = w.joint_state(0);
    let v = (q1 - q0) / 0.5;
    let expected = 200.0 * sim_harness::servo::SPEED_RAD_S_PER_UNIT;
    eprintln!("moving speed 200: {v:.3} rad/s (register {expected:.3})");
    assert!((v - expected).abs() / expected < 0.05);
}

/// Goals sent on the bus reach the servo after the bus latency, not before.
#[test]
fn goals_arrive_after_the_bus_latency() {
    let c = SimConfig {
        bus_latency_s: 0.05,
        ..cfg()
    };
    let mut w = rig_world(VERTICAL, Ax12Params::datasheet(12.0, 0.0), &c).unwrap();
    w.send_goals(&[(0, servo_bus::PositionTicks::from_radians(0.5).unwrap())]);
    let steps = (0.05 / w.dt_s()).ceil() as usize;
    for _ in 0..steps {
        w.step();
        assert_eq!(w.servo(0).unwrap().registers.goal_position_raw, 512);
    }
    w.step();
    assert_eq!(
        w.servo(0).unwrap().registers.goal_position_raw,
        rad_to_raw(0.5)
    );
    // And the present-value registers follow the output.
    run(&mut w, 1.0);
    let s = w.servo(0).unwrap();
    assert!((i32::from(s.present_position_raw()) - i32::from(rad_to_raw(0.5))).abs() <= 2);
    assert!(s.present_speed_raw() & 0x3FF < 5);
}

/// `SimConfig::compliance_slope` sets every servo's slope when the world is built, and the
/// holding stiffness follows it: under 0.75 N·m (about half the 1.5 N·m stall torque, so
/// about half duty) the error is about the margin (1) plus half the effective slope.
#[test]
fn the_configured_compliance_slope_sets_the_holding_stiffness() {
    let sag = |slope: u8| {
        let c = SimConfig {
            compliance_slope: slope,
            ..cfg()
        };
        let mut w = rig_world(VERTICAL, Ax12Params::datasheet(12.0, 0.0), &c).unwrap();
        let r = &w.servo(0).unwrap().registers;
        assert_eq!(
            (r.cw_compliance_slope, r.ccw_compliance_slope),
            (slope, slope)
        );
        w.set_joint_load(0, -0.75);
        run(&mut w, 1.0);
        let (q, _) = w.joint_state(0);
        512 - i32::from(rad_to_raw(q))
    };
    let (e16, e32, e64) = (sag(16), sag(32), sag(64));
    eprintln!("under 0.75 N·m: error {e16} / {e32} / {e64} units at slope 16 / 32 / 64");
    assert!((1 + 8 - 3..=1 + 8 + 3).contains(&e16), "{e16}");
    assert!((1 + 16 - 4..=1 + 16 + 4).contains(&e32), "{e32}");
    assert!((1 + 32 - 6..=1 + 32 + 6).contains(&e64), "{e64}");
}
