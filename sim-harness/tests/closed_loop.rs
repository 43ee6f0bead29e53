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
fn the_gyro_bias_is_the_mean_of_the_last_samples_of_the_settle_as_the_player_takes_it() {
    // The closed-loop walker committed before the fix (feedback-steer-best.json), paper
    // noise but an ideal IMU, whose true bias is 0. The robot still turns while it
    // settles onto its feet, so a mean over the whole settle (the rule before) read that
    // turn as a bias; the player and the firmware take the last 32 samples before step 1
    // (`supervisor::sensing`).
    let genome = Genome::from_json(include_str!(
        "../../docs/transfer/runs/feedback-steer-best.json"
    ))
    .expect("the walker committed before the fix");
    let mut cfg = EpisodeConfig {
        duration_s: 0.2,
        ..EpisodeConfig::with_noise(NoiseLevel::Paper)
    };
    cfg.noise.imu = sim_harness::imu::ImuSpec::ideal();
    let mut e = Episode::new(&genome, &cfg, 8501).unwrap();
    let mut samples: Vec<[i16; 3]> = Vec::new();
    let mut last = 0;
    while e.controller().tick() == 0 && !e.is_done() {
        let s = e.sensors().expect("closed loop").imu().sample();
        if s.count != last {
            last = s.count;
            samples.push(s.gyro_raw);
        }
        e.step();
    }
    let n = sim_harness::sensing::GYRO_BIAS_SAMPLES;
    assert_eq!(n, 32);
    assert!(
        samples.len() > 2 * n,
        "{} samples in the settle",
        samples.len()
    );
    let sum = |from: &[[i16; 3]]| {
        from.iter().fold([0i32; 3], |mut acc, g| {
            for (a, x) in acc.iter_mut().zip(g) {
                *a += i32::from(*x);
            }
            acc
        })
    };
    let tail = &samples[samples.len() - n..];
    let bias = e.sensors().unwrap().gyro_bias_raw();
    assert_eq!(
        bias,
        supervisor::sensing::bias_from_sum(sum(tail), n as u16)
    );
    // The whole settle's mean is the turn of settling: 611 LSB (4.7 °/s) of yaw rate
    // here, a heading off by 280° a minute; the last 32 samples give a tenth of it.
    let whole = supervisor::sensing::bias_from_sum(sum(&samples), samples.len() as u16);
    assert!(whole[2].abs() > 400, "whole settle: {whole:?}");
    assert!(bias[2].abs() < 80, "last samples: {bias:?}");
}
