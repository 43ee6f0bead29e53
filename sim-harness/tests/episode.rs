//! Whole episodes: standing, determinism across runs and thread counts, aborts, config errors.

use controller::{BIOLOID_19, Genome};
use rand_core::SeedableRng;
use rayon::prelude::*;
use sim_harness::{
    AbortReason, Episode, EpisodeConfig, Metrics, NoiseConfig, NoiseLevel, SimError, all_survived,
    run_episode, run_episodes, run_episodes_until_abort,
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
        pool(threads).install(|| {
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

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

#[test]
fn run_while_stops_where_it_is_told_and_goes_on_from_there() {
    let cfg = short(NoiseLevel::Paper, 2.0);
    let mut e = Episode::new(&Genome::standing(), &cfg, 3).unwrap();
    let mut steps = 0;
    assert!(!e.run_while(|| {
        steps += 1;
        steps <= 10
    }));
    assert!(!e.is_done());
    // Asked before each step: ten steps were made, the eleventh was refused.
    assert_eq!(steps, 11);
    assert!(e.run_while(|| true) && e.is_done());
    let whole = run_episode(&Genome::standing(), &cfg, 3).unwrap();
    assert!(same(&e.metrics(), &whole), "a pause changed the episode");
}

/// The check that stops at the first abort gives the verdict of the whole check.
#[test]
fn the_check_until_an_abort_stops_there_with_the_same_verdict() {
    let seeds = [7, 8, 9, 10];
    // Every joint limp: every seed falls. On one thread the seeds run in order, and the
    // first fall ends the check.
    let mut limp = short(NoiseLevel::None, 5.0);
    limp.sim.supply_v = 0.0;
    let g = Genome::standing();
    let cut = pool(1)
        .install(|| run_episodes_until_abort(&g, &limp, &seeds))
        .unwrap();
    assert!(
        cut[0].as_ref().is_some_and(|m| m.aborted.is_some()),
        "{cut:?}"
    );
    assert!(cut[1..].iter().all(Option::is_none), "{cut:?}");
    let whole = pool(1)
        .install(|| run_episodes(&g, &limp, &seeds, || ()))
        .unwrap();
    assert!(!all_survived(&whole));
    // On two threads the stop may come later, never without a fall among what ran.
    let cut = pool(2)
        .install(|| run_episodes_until_abort(&g, &limp, &seeds))
        .unwrap();
    assert!(cut.iter().flatten().any(|m| m.aborted.is_some()), "{cut:?}");
    // Nothing aborts: every episode runs, and its metrics are the whole check's.
    let cfg = short(NoiseLevel::Paper, 2.0);
    let whole = pool(2)
        .install(|| run_episodes(&g, &cfg, &seeds, || ()))
        .unwrap();
    assert!(all_survived(&whole));
    for threads in [1, 2] {
        let all = pool(threads)
            .install(|| run_episodes_until_abort(&g, &cfg, &seeds))
            .unwrap();
        assert_eq!(all.len(), seeds.len());
        for (a, b) in all.iter().zip(&whole) {
            assert!(a.as_ref().is_some_and(|a| same(a, b)), "{a:?}\n{b:?}");
        }
    }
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
