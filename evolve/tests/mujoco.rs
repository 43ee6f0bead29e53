//! A search in MuJoCo (`[fitness] engine = "mujoco"`, feature `mujoco`; `source
//! sim-harness/mujoco-env.sh` first): reproducible across thread counts like a rapier
//! one, really in the other engine, and judged in rapier.
#![cfg(feature = "mujoco")]

use evolve::config::{Config, StrategyKind};
use evolve::evaluator::{LocalEvaluator, Problem};
use evolve::run::Run;

fn run_to_end(dir: &std::path::Path, config: Config, threads: usize) -> evolve::run::Checkpoint {
    let ev = LocalEvaluator::new(Problem::from_config(&config), threads).unwrap();
    let mut run = Run::create(dir, config).unwrap();
    while !run.is_done() {
        run.step(&ev).unwrap();
    }
    run.select(&ev).unwrap();
    let mut ck = run.state().clone();
    for h in &mut ck.history {
        h.wall_s = 0.0;
    }
    ck
}

#[test]
fn a_mujoco_search_is_reproducible_and_differs_from_rapier_s() {
    let tmp = tempfile::tempdir().unwrap();
    let mut mujoco = Config::smoke_test(StrategyKind::Cmaes);
    mujoco.fitness.engine = sim_harness::EngineKind::Mujoco;
    let a = run_to_end(&tmp.path().join("m1"), mujoco.clone(), 1);
    let b = run_to_end(&tmp.path().join("m2"), mujoco.clone(), 2);
    assert_eq!(a, b, "1 vs 2 threads");
    let r = run_to_end(
        &tmp.path().join("r"),
        Config::smoke_test(StrategyKind::Cmaes),
        2,
    );
    // The same genomes in generation 0 (same seed), other fitness: another engine.
    assert_ne!(a.history[0].best, r.history[0].best);
    // The validation robot is rapier's whatever the search's engine.
    assert_eq!(
        mujoco.fitness.robot_of_record().engine,
        sim_harness::EngineKind::Rapier
    );
    let ep =
        evolve::validate::validation_config(&mujoco.validate, mujoco.fitness.robot_of_record());
    assert_eq!(ep.sim.engine, sim_harness::EngineKind::Rapier);
}
