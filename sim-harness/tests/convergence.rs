//! The physics step is converged: a fixed gait gives the same metrics at dt and dt/2 within
//! the tolerances the README states.

use sim_harness::world::DEFAULT_DT_S;
use sim_harness::{EpisodeConfig, gaits, run_episode};

#[test]
fn marching_agrees_at_dt_and_half_dt() {
    let run = |dt: f32| {
        let mut cfg = EpisodeConfig::default();
        cfg.sim.dt_s = dt;
        run_episode(&gaits::marching(), &cfg, 0).unwrap()
    };
    let a = run(DEFAULT_DT_S);
    let b = run(DEFAULT_DT_S / 2.0);
    eprintln!(
        "dt:   {}\ndt/2: {}",
        serde_json::to_string(&a).unwrap(),
        serde_json::to_string(&b).unwrap()
    );
    assert_eq!(a.aborted, None);
    assert_eq!(b.aborted, None);
    assert!(
        (a.fitness - b.fitness).abs() < 0.02,
        "fitness {} vs {}",
        a.fitness,
        b.fitness
    );
    assert!((a.distance_m - b.distance_m).abs() < 0.02);
    assert!((a.lateral_m - b.lateral_m).abs() < 0.02);
    let rel = |x: f64, y: f64| (x - y).abs() / y.abs();
    assert!(
        rel(a.energy_j, b.energy_j) < 0.2,
        "energy {} vs {}",
        a.energy_j,
        b.energy_j
    );
    assert!(rel(a.mean_torque_nm, b.mean_torque_nm) < 0.2);
}

/// The contact solver is converged at the default step (`DEFAULT_PGS_ITERATIONS`): a gait
/// bred in MuJoCo (`docs/transfer/runs/fw5-mj-best.json`, issue 24) walks 20 s without a
/// fall in rapier at 1/120 s and at 1/240 s, the same distance within 5 %. With rapier's
/// own default of one Gauss–Seidel iteration it tipped over at 7 s at 1/120 s (and walked at
/// 1/240 s): the step error that made rapier's nominal step the outlier of the
/// convergence study (`docs/experiments.md`, 2026-12-22).
#[test]
fn a_gait_bred_in_the_other_engine_walks_at_the_default_step_and_at_half() {
    use sim_harness::world::DEFAULT_PGS_ITERATIONS;
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../docs/transfer/runs/fw5-mj-best.json"
    );
    let bytes = std::fs::read(path).unwrap();
    let genome = controller::Genome::from_file_bytes(&bytes).unwrap();
    let run = |dt: f32, pgs: usize| {
        let mut cfg = EpisodeConfig::default();
        cfg.abort = cfg.abort.falls_only();
        cfg.sim.dt_s = dt;
        cfg.sim.pgs_iterations = pgs;
        run_episode(&genome, &cfg, 0).unwrap()
    };
    let a = run(DEFAULT_DT_S, DEFAULT_PGS_ITERATIONS);
    let b = run(DEFAULT_DT_S / 2.0, DEFAULT_PGS_ITERATIONS);
    assert_eq!(a.aborted, None, "{a:?}");
    assert_eq!(b.aborted, None, "{b:?}");
    assert!(a.distance_m > 3.0, "{}", a.distance_m);
    assert!(
        (a.distance_m - b.distance_m).abs() < 0.05 * b.distance_m,
        "distance {} at dt, {} at dt/2",
        a.distance_m,
        b.distance_m
    );
    let one = run(DEFAULT_DT_S, 1);
    assert!(one.aborted.is_some(), "one PGS iteration: {one:?}");
}
