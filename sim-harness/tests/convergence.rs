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
