//! One goal-tick conversion for the simulation and the player: a joint target becomes
//! `servo_bus::startup::GoalLimits::goal` of the joint's limits in both, so a target at
//! a joint limit is the same tick in `sim-harness run` as on the wire from `play` or the
//! firmware (the nearest tick moved inward), at both limits of every joint.

use controller::BIOLOID_19;
use servo_bus::startup::GoalLimits;
use servo_bus::{Id, PositionTicks};
use sim_harness::model::RobotModel;
use sim_harness::servo::{Ax12Params, rad_to_raw};
use sim_harness::world::{SimConfig, World};

fn world() -> World {
    let model = RobotModel::bioloid();
    let params = vec![Ax12Params::datasheet(12.0, 0.0); model.servos().len()];
    World::new(model, &SimConfig::default(), &params, 0.0005, false).expect("the Bioloid builds")
}

/// The goal the world's servo `k` holds after a target of `rad` was delivered.
fn simulated_goal(w: &mut World, k: usize, rad: f32) -> u16 {
    w.send_goals(&[(k, rad)]);
    // Delivered after the bus latency, at a step.
    for _ in 0..20 {
        w.step();
    }
    w.servo(k).expect("servo").registers.goal_position_raw
}

#[test]
fn a_target_at_either_joint_limit_is_the_players_tick_inside_the_limit() {
    let mut w = world();
    let mut outward = 0;
    for (k, joint) in BIOLOID_19.joints.iter().enumerate() {
        let id = Id::servo(joint.servo_id).unwrap();
        let limits = GoalLimits::from_radians(id, joint.min_rad, joint.max_rad).unwrap();
        for rad in [joint.min_rad, joint.max_rad] {
            let sim = simulated_goal(&mut w, k, rad);
            assert_eq!(sim, limits.goal(rad).0, "{} at {rad} rad", joint.name);
            let back = PositionTicks(sim).to_radians();
            assert!(
                back >= joint.min_rad && back <= joint.max_rad,
                "{}: tick {sim} is {back} rad, outside {}..{}",
                joint.name,
                joint.min_rad,
                joint.max_rad
            );
            // Where the nearest tick lies beyond the limit, the two rules differ.
            if rad_to_raw(rad) != sim {
                outward += 1;
            }
        }
    }
    // The layout has limits whose nearest tick is outside them (r_hip_yaw's 0.5 rad is
    // 609.8 ticks): without them this test would not tell the rules apart.
    assert!(outward > 0, "no joint limit rounds outward");
}

#[test]
fn inside_the_limits_the_goal_is_the_nearest_tick() {
    let mut w = world();
    for (k, joint) in BIOLOID_19.joints.iter().enumerate() {
        let mid = 0.5 * (joint.min_rad + joint.max_rad);
        assert_eq!(
            simulated_goal(&mut w, k, mid),
            rad_to_raw(mid),
            "{}",
            joint.name
        );
    }
}
