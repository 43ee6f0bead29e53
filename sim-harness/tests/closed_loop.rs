//! Closed-loop episodes: a genome with sensor coupling gets the torso IMU and the ankle
//! loads; an open-loop genome gets nothing and runs as before.

use controller::{Feedback, Genome};
use sim_harness::{Episode, EpisodeConfig, NoiseLevel};

/// The standing genome with a coupling too small to move a joint by a tick: closed loop
/// in form, standing still in effect.
fn standing_closed_loop() -> Genome {
    let mut f = Feedback::NONE;
    f.weights[0][3] = 1e-6;
    Genome::standing().with_feedback(f).unwrap()
}

fn run(genome: &Genome, cfg: &EpisodeConfig, seed: u64) -> Episode {
    let mut e = Episode::new(genome, cfg, seed).unwrap();
    e.run_to_end();
    e
}

#[test]
fn a_standing_robot_feels_one_g_and_no_rate() {
    let cfg = EpisodeConfig {
        duration_s: 3.0,
        ..EpisodeConfig::default()
    };
    let mut e = Episode::new(&standing_closed_loop(), &cfg, 1).unwrap();
    let (mut gyro, mut accel, mut n) = ([0f64; 3], 0f64, 0f64);
    let mut last = 0;
    while !e.is_done() {
        e.step();
        let s = e
            .sensors()
            .expect("a closed-loop genome has sensors")
            .imu()
            .sample();
        if s.count != last && e.world().time_s() > 2.0 {
            last = s.count;
            for (sum, g) in gyro.iter_mut().zip(s.gyro_raw) {
                *sum += f64::from(g);
            }
            accel += s
                .accel_raw
                .iter()
                .map(|&a| f64::from(a).powi(2))
                .sum::<f64>()
                .sqrt();
            n += 1.0;
        }
    }
    assert!(n > 150.0, "{n} samples");
    // The ideal IMU of a noise-free episode on a torso standing still (it trembles a
    // little on its servos): on average 1 g (16384 LSB) and no rotation.
    let g = accel / n;
    assert!((g - 16384.0).abs() < 150.0, "mean |a| = {g} LSB");
    for (k, sum) in gyro.iter().enumerate() {
        let mean_dps = sum / n / 131.0;
        assert!(mean_dps.abs() < 0.5, "gyro {k}: {mean_dps} °/s");
    }
    // Tilt as the controller sees it: a few degrees at most.
    let x = e.controller().inputs();
    assert!(x[3].abs() < 0.1 && x[4].abs() < 0.1, "{x:?}");
    assert!(e.metrics().aborted.is_none());
}

#[test]
fn closed_loop_episodes_repeat_bit_for_bit_with_sensor_noise() {
    let cfg = EpisodeConfig {
        duration_s: 3.0,
        ..EpisodeConfig::with_noise(NoiseLevel::Paper)
    };
    let g = standing_closed_loop();
    let a = run(&g, &cfg, 7);
    let b = run(&g, &cfg, 7);
    assert_eq!(
        a.metrics().deterministic_bits(),
        b.metrics().deterministic_bits()
    );
    let (sa, sb) = (a.sensors().unwrap(), b.sensors().unwrap());
    assert_eq!(sa.imu().sample(), sb.imu().sample());
    assert_eq!(sa.gyro_bias_raw(), sb.gyro_bias_raw());
    // With the datasheet's ±20 °/s zero-rate tolerance the bias is measured, not zero.
    let c = run(&g, &cfg, 8);
    assert_ne!(sa.gyro_bias_raw(), c.sensors().unwrap().gyro_bias_raw());
}

#[test]
fn open_loop_genomes_get_no_sensors() {
    let cfg = EpisodeConfig {
        duration_s: 0.5,
        ..EpisodeConfig::default()
    };
    let e = run(&Genome::standing(), &cfg, 1);
    assert!(e.sensors().is_none());
}

#[test]
fn the_gyro_bias_is_taken_still_before_the_robot_moves_as_the_player_takes_it() {
    // The closed-loop walker, paper noise. The player and the firmware take the bias with
    // the servos holding where they stand, before the ramp (`supervisor::sensing`); the
    // simulation takes it from the IMU at rest before the physics begins. Taken from the
    // settle instead (the rule until 2026-12-22), it read the robot's own swaying as bias:
    // up to 345 LSB of yaw rate on seeds 7000-7007 (2.6 °/s, a heading off by 160° a
    // minute).
    let genome = Genome::from_json(include_str!("../../evolve/examples/walker-feedback.json"))
        .expect("the committed walker");
    let mut cfg = EpisodeConfig {
        duration_s: 0.2,
        ..EpisodeConfig::with_noise(NoiseLevel::Paper)
    };
    for seed in 7000..7008 {
        let e = Episode::new(&genome, &cfg, seed).unwrap();
        let rig = e.sensors().expect("closed loop");
        let truth = rig.imu().gyro_bias_dps().map(|b| b * 131.0);
        let bias = rig.gyro_bias_raw();
        // The mean of 32 samples of 4.2 LSB RMS noise, rounded: within 3 LSB (0.02 °/s).
        for k in 0..3 {
            assert!(
                (f32::from(bias[k]) - truth[k]).abs() < 3.0,
                "seed {seed} axis {k}: {bias:?} against {truth:?}"
            );
        }
        // The samples were taken: the counter moved by the 32 of them.
        assert_eq!(
            rig.imu().sample().count as usize,
            sim_harness::sensing::GYRO_BIAS_SAMPLES
        );
    }
    // An ideal IMU reads no bias at all.
    cfg.noise.imu = sim_harness::imu::ImuSpec::ideal();
    let e = Episode::new(&genome, &cfg, 7001).unwrap();
    assert_eq!(e.sensors().unwrap().gyro_bias_raw(), [0; 3]);
}
