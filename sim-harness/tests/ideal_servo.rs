//! `--servo ideal`: no dead band, no speed limit, on the single-servo rig; and the AX-12
//! on the same rig for contrast.

use sim_harness::rig::rig_world;
use sim_harness::servo::{Ax12Params, DATASHEET_NO_LOAD_SPEED_RAD_S};
use sim_harness::{ServoModel, SimConfig, World};

/// The arm swings in the vertical plane, so gravity loads the joint (0.2 kg at 5 cm,
/// 0.098 N·m).
const HORIZONTAL: [f32; 3] = [0.0, 1.0, 0.0];

/// A 30° step from 0: the largest |error| (degrees) at and after `after_s`, until 1 s, and
/// the peak speed (rad/s).
fn step_30(servo: ServoModel) -> (f32, f32) {
    let cfg = SimConfig {
        servo,
        ..SimConfig::default()
    };
    let mut w: World = rig_world(
        HORIZONTAL,
        Ax12Params::datasheet(12.0, 1f32.to_radians()),
        &cfg,
    )
    .unwrap();
    for _ in 0..60 {
        w.step();
    }
    w.servo_mut(0)
        .unwrap()
        .registers
        .set_goal_rad(30f32.to_radians());
    let goal = w.servo(0).unwrap().registers.goal_rad();
    let dt = w.dt_s();
    let mut worst_after = 0.0f32;
    let mut peak = 0.0f32;
    let after_s = 0.1;
    for k in 1..=(1.0 / dt).round() as usize {
        w.step();
        let (q, v) = w.joint_state(0);
        peak = peak.max(v.abs());
        if k as f32 * dt >= after_s {
            worst_after = worst_after.max((q - goal).abs().to_degrees());
        }
    }
    (worst_after, peak)
}

/// The ideal servo is within 0.1° of a 30° step from 0.1 s on (the tick of the goal is
/// 0.29°, the AX-12's dead band at margin 1 is ±0.29° plus the slope's sag), and moves
/// faster than the AX-12 can (59 rpm, 6.18 rad/s).
#[test]
fn the_ideal_servo_follows_a_30_degree_step_with_no_dead_band_and_no_speed_limit() {
    let (err, peak) = step_30(ServoModel::Ideal);
    eprintln!("ideal: error after 0.1 s <= {err:.4} deg, peak speed {peak:.1} rad/s");
    assert!(err < 0.1, "{err}");
    assert!(peak > 2.0 * DATASHEET_NO_LOAD_SPEED_RAD_S, "{peak}");
    // The AX-12 cannot: at 59 rpm the 30° take 85 ms of travel alone, and it holds
    // the goal only within its compliance dead band and sag.
    let (err, peak) = step_30(ServoModel::Ax12);
    eprintln!("AX-12: error after 0.1 s <= {err:.4} deg, peak speed {peak:.2} rad/s");
    assert!(err > 0.1, "{err}");
    assert!(peak < 1.1 * DATASHEET_NO_LOAD_SPEED_RAD_S, "{peak}");
}
