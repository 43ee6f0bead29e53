//! One goal-tick rule for the simulation, the host player and the firmware: a joint
//! target becomes `servo_bus::startup::GoalLimits::goal` of the limits that start-up
//! (`servo_bus::startup::check_all`) gives a factory AX-12. Checked at both limits of
//! every joint, and in a running episode.

use std::time::Duration;

use controller::{BIOLOID_19, BIOLOID_JOINTS, Genome};
use servo_bus::startup::{self, GoalLimits, Profile};
use servo_bus::virtual_bus::VirtualBus;
use servo_bus::{Bus, Config, Id, PositionTicks, StepClock};
use sim_harness::servo::goal_limits;
use sim_harness::{Episode, EpisodeConfig, NoiseLevel};

/// The goal limits the player and the firmware take at start-up, from 19 factory servos
/// (angle limits 0..=1023) on the virtual bus.
fn player_limits() -> [GoalLimits; BIOLOID_JOINTS] {
    let servo_ids: Vec<u8> = BIOLOID_19.joints.iter().map(|j| j.servo_id).collect();
    let vb = VirtualBus::<_, BIOLOID_JOINTS>::with_linear_plant(&servo_ids).unwrap();
    let mut bus = Bus::new(
        vb,
        StepClock::new(Duration::from_micros(50)),
        Config::default(),
    );
    let ids = core::array::from_fn(|k| Id::servo(servo_ids[k]).unwrap());
    let ranges =
        core::array::from_fn(|k| (BIOLOID_19.joints[k].min_rad, BIOLOID_19.joints[k].max_rad));
    startup::check_all(&mut bus, &ids, &ranges, &Profile::default(), &mut |_| {})
        .unwrap()
        .limits
}

/// The tick nearest an angle, by brute force over all 1024.
fn nearest_tick(rad: f32) -> PositionTicks {
    let d = |t: u16| (PositionTicks(t).to_radians() - rad).abs();
    PositionTicks(
        (0..=1023u16)
            .min_by(|&a, &b| d(a).total_cmp(&d(b)))
            .unwrap(),
    )
}

#[test]
fn the_simulation_takes_the_goal_limits_of_the_players_start_up() {
    assert_eq!(goal_limits(&BIOLOID_19).unwrap(), player_limits());
}

#[test]
fn a_target_at_or_beyond_either_limit_of_every_joint_is_the_tick_nearest_that_limit() {
    let limits = goal_limits(&BIOLOID_19).unwrap();
    let mut beyond = 0;
    for (l, j) in limits.iter().zip(&BIOLOID_19.joints) {
        let (lo, hi) = (nearest_tick(j.min_rad), nearest_tick(j.max_rad));
        assert_eq!((l.min, l.max), (lo, hi), "{}", j.name);
        for t in [
            j.min_rad,
            j.min_rad - 1e-3,
            j.min_rad - 1.0,
            f32::NEG_INFINITY,
        ] {
            assert_eq!(l.goal(t), lo, "{} at {t}", j.name);
        }
        for t in [j.max_rad, j.max_rad + 1e-3, j.max_rad + 1.0, f32::INFINITY] {
            assert_eq!(l.goal(t), hi, "{} at {t}", j.name);
        }
        // Inside the range a goal is the nearest tick, as for any target.
        let mid = 0.5 * (j.min_rad + j.max_rad) + 0.01;
        assert_eq!(l.goal(mid), nearest_tick(mid), "{}", j.name);
        let half_tick = PositionTicks::RAD_PER_TICK / 2.0;
        for (tick, limit) in [(lo, j.min_rad), (hi, j.max_rad)] {
            let off = (tick.to_radians() - limit).abs();
            assert!(off <= half_tick, "{}: {off} rad", j.name);
            beyond += usize::from(
                (limit == j.min_rad && tick.to_radians() < limit)
                    || (limit == j.max_rad && tick.to_radians() > limit),
            );
        }
    }
    // The layout has such limits (shoulder pitch and roll, hip yaw): a rule that kept
    // goals strictly inside the radian range would differ there by one tick.
    assert_eq!(beyond, 12);
}

/// A standing genome whose shoulder-roll and hip-yaw neurons (1 and 3) are saturated at
/// `sign` (their bias θ = ±100): those joints are driven 1 rad from 0, past the hip
/// yaws' ±0.5 rad and, at +1, the shoulder rolls' 0.1 rad. The robot stands on it.
fn saturated(sign: f32) -> Genome {
    let mut genes = [0.0f32; 34];
    genes[0] = 1.0;
    for j in [1, 3] {
        genes[6 + 3 * j] = 100.0 * sign;
    }
    Genome::for_layout(genes, &BIOLOID_19).unwrap()
}

#[test]
fn an_episode_sends_the_players_goal_ticks_at_the_limits() {
    let player = player_limits();
    for sign in [1.0, -1.0] {
        let cfg = EpisodeConfig {
            duration_s: 0.5,
            ..EpisodeConfig::with_noise(NoiseLevel::None)
        };
        let mut e = Episode::new(&saturated(sign), &cfg, 0).unwrap();
        let mut at_limit = 0;
        let mut check = |e: &Episode, when: &str| {
            let targets = e.controller().targets();
            for (k, j) in BIOLOID_19.joints.iter().enumerate() {
                let goal = e.world().servo(k).unwrap().registers.goal_position_raw;
                assert_eq!(goal, player[k].goal(targets[k]).0, "{} {when}", j.name);
                at_limit += usize::from(goal == player[k].min.0 || goal == player[k].max.0);
            }
        };
        check(&e, "at the start");
        while !e.is_done() {
            e.step();
        }
        let m = e.metrics();
        assert!(m.survived_s > 0.3, "{m:?}");
        check(&e, "after the run");
        // Both hip yaws sit at a limit whose tick lies past the radian limit: right at
        // +0.5 rad (tick 610), left at -0.5 rad (tick 414), or the other way round.
        let hip_yaw = |k: usize| e.world().servo(k).unwrap().registers.goal_position_raw;
        let want = if sign > 0.0 { (610, 414) } else { (414, 610) };
        assert_eq!((hip_yaw(6), hip_yaw(7)), want);
        // The hip yaws, the straight knees (0 rad is their lower limit) and at +1 the
        // shoulder rolls, at the start and after the run.
        assert_eq!(at_limit, if sign > 0.0 { 2 * 6 } else { 2 * 4 });
    }
}
