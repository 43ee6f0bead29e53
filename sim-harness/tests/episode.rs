//! Whole episodes: standing, determinism across runs and thread counts, aborts, config errors.

use controller::{BIOLOID_19, Genome};
use rand_core::SeedableRng;
use rayon::prelude::*;
use sim_harness::{
    AbortReason, EpisodeConfig, Metrics, NoiseConfig, NoiseLevel, SimError, run_episode,
};

fn paper_initial(seed: u64) -> Genome {
    Genome::paper_initial(&mut rand_chacha::ChaCha8Rng::seed_from_u64(seed))
}

fn short(noise: NoiseLevel, seconds: f64) -> EpisodeConfig {
    EpisodeConfig {
        duration_s: seconds,
        ..EpisodeConfig::with_noise(noise)
    }
}

/// The paper's robustness criterion for the all-zero genome: 120 s upright with noise.
#[test]
fn standing_genome_stands_120_s_with_paper_noise() {
    let cfg = short(NoiseLevel::Paper, 120.0);
    let m = run_episode(&Genome::standing(), &cfg, 1).unwrap();
    eprintln!("{}", serde_json::to_string(&m).unwrap());
    assert_eq!(m.aborted, None);
    assert!((m.survived_s - 120.0).abs() < 0.01);
    // Pushes move it a little, it does not walk off.
    assert!(m.distance_m.abs() < 0.1, "{}", m.distance_m);
}

#[test]
fn standing_without_noise_stays_put() {
    let m = run_episode(&Genome::standing(), &short(NoiseLevel::None, 10.0), 0).unwrap();
    assert_eq!(m.aborted, None);
    assert!(m.fitness.abs() < 0.01, "{}", m.fitness);
    assert!(m.lateral_m.abs() < 0.01, "{}", m.lateral_m);
    assert!(m.energy_j > 0.0 && m.mean_torque_nm > 0.0);
}

fn same(a: &Metrics, b: &Metrics) -> bool {
    a.deterministic_bits() == b.deterministic_bits()
}

#[test]
fn same_genome_config_seed_gives_identical_bits() {
    let cfg = short(NoiseLevel::Strong, 3.0);
    let g = paper_initial(4);
    let a = run_episode(&g, &cfg, 11).unwrap();
    let b = run_episode(&g, &cfg, 11).unwrap();
    assert!(same(&a, &b), "{a:?}\n{b:?}");
    // A different seed draws different noise.
    let c = run_episode(&g, &cfg, 12).unwrap();
    assert!(!same(&a, &c));
}

/// One world per evaluation: results do not depend on how many threads run beside it.
#[test]
fn identical_bits_on_one_and_two_threads() {
    let cfg = short(NoiseLevel::Paper, 2.0);
    let jobs: Vec<(Genome, u64)> = (0..4).map(|i| (paper_initial(i), 100 + i)).collect();
    let eval = |threads: usize| -> Vec<Vec<u64>> {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                jobs.par_iter()
                    .map(|(g, s)| run_episode(g, &cfg, *s).unwrap().deterministic_bits())
                    .collect()
            })
    };
    let one = eval(1);
    let two = eval(2);
    assert_eq!(one, two);
}

#[test]
fn a_collapsing_robot_is_aborted_as_fallen() {
    // Every joint limp: the robot folds up.
    let mut cfg = short(NoiseLevel::None, 5.0);
    cfg.sim.supply_v = 0.0;
    let m = run_episode(&Genome::standing(), &cfg, 0).unwrap();
    assert!(
        matches!(
            m.aborted,
            Some(AbortReason::TorsoLow | AbortReason::TorsoTilt)
        ),
        "{m:?}"
    );
    assert!(m.survived_s < 5.0);
}

#[test]
fn bad_configs_and_genomes_are_errors_not_panics() {
    let mut cfg = EpisodeConfig::default();
    cfg.sim.dt_s = f32::NAN;
    assert!(matches!(
        run_episode(&Genome::standing(), &cfg, 0),
        Err(SimError::World(_))
    ));
    let cfg = EpisodeConfig {
        duration_s: -1.0,
        ..EpisodeConfig::default()
    };
    assert!(matches!(
        run_episode(&Genome::standing(), &cfg, 0),
        Err(SimError::BadEpisode(_))
    ));
    let cfg = EpisodeConfig {
        noise: NoiseConfig {
            servo_spread: 2.0,
            ..NoiseConfig::paper()
        },
        ..EpisodeConfig::default()
    };
    assert!(run_episode(&Genome::standing(), &cfg, 0).is_err());
    // A genome for another layout.
    let other = Genome::new(
        *Genome::standing().genes(),
        BIOLOID_19.fingerprint() ^ 1,
        Genome::standing().backend(),
        10.0,
    );
    if let Ok(g) = other {
        assert!(matches!(
            run_episode(&g, &EpisodeConfig::default(), 0),
            Err(SimError::Genome(_))
        ));
    }
}

#[test]
fn metrics_serialise_with_the_documented_fields() {
    let m = run_episode(&Genome::standing(), &short(NoiseLevel::None, 0.5), 0).unwrap();
    let v: serde_json::Value = serde_json::to_value(&m).unwrap();
    for k in [
        "fitness",
        "distance_m",
        "speed_mps",
        "survived_s",
        "aborted",
        "sim_steps",
        "wall_s",
        "energy_j",
        "mean_torque_nm",
    ] {
        assert!(v.get(k).is_some(), "{k}");
    }
    assert!(v["aborted"].is_null());
    let back: Metrics = serde_json::from_value(v).unwrap();
    assert_eq!(back, m);
}

/// What `evolve` moves between rayon threads.
#[test]
fn api_types_are_send_and_sync() {
    fn check<T: Send + Sync>() {}
    check::<EpisodeConfig>();
    check::<Metrics>();
    check::<SimError>();
    check::<Genome>();
    check::<sim_harness::Episode>();
    check::<sim_harness::RobotModel>();
}
