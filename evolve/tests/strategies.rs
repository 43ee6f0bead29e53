//! CMA-ES and the GA on standard test functions in 34 dimensions, through the same
//! `Run` loop, evaluator and checkpointing that walking uses.

use evolve::config::{Config, ProblemKind, StrategyKind};
use evolve::evaluator::{LocalEvaluator, Problem};
use evolve::run::Run;

fn solve(
    strategy: StrategyKind,
    problem: ProblemKind,
    population: usize,
    max_evals: u64,
    target: f64,
) -> (f64, u64) {
    let dir = tempfile::tempdir().unwrap();
    let mut c = Config::paper();
    c.search.strategy = strategy;
    c.search.problem = problem;
    c.search.population = population;
    c.run.generations = 1_000_000;
    c.run.max_evaluations = max_evals;
    c.validate.enabled = false;
    // Test functions are deterministic: one evaluation per genome.
    c.fitness.seeds_per_genome = 1;
    c.cmaes.sigma0 = 0.5;
    c.cmaes.max_restarts = 2;
    c.ga.mutation_sigma = 0.3;
    let ev = LocalEvaluator::new(Problem::from_config(&c), 1).unwrap();
    let mut run = Run::create(&dir.path().join("r"), c).unwrap();
    let mut best = f64::NEG_INFINITY;
    while !run.is_done() {
        let s = run.step(&ev).unwrap();
        best = best.max(s.best);
        if -best <= target {
            return (-best, run.state().evaluations);
        }
    }
    (-best, run.state().evaluations)
}

#[test]
fn cmaes_solves_sphere_34() {
    let (f, evals) = solve(StrategyKind::Cmaes, ProblemKind::Sphere, 16, 20_000, 1e-10);
    println!("CMA-ES sphere-34: f = {f:.3e} after {evals} evaluations");
    assert!(f <= 1e-10, "f = {f} after {evals} evaluations");
}

#[test]
fn cmaes_solves_rosenbrock_34() {
    let (f, evals) = solve(
        StrategyKind::Cmaes,
        ProblemKind::Rosenbrock,
        16,
        200_000,
        1e-6,
    );
    println!("CMA-ES rosenbrock-34: f = {f:.3e} after {evals} evaluations");
    assert!(f <= 1e-6, "f = {f} after {evals} evaluations");
}

#[test]
fn ga_solves_sphere_34() {
    let (f, evals) = solve(StrategyKind::Ga, ProblemKind::Sphere, 50, 100_000, 1e-4);
    println!("GA sphere-34: f = {f:.3e} after {evals} evaluations");
    assert!(f <= 1e-4, "f = {f} after {evals} evaluations");
}

#[test]
fn ga_makes_progress_on_rosenbrock_34() {
    // A GA is no match for CMA-ES on Rosenbrock's curved valley; the stated tolerance is
    // what it reaches, from f(0) = 33, within the budget.
    let (f, evals) = solve(StrategyKind::Ga, ProblemKind::Rosenbrock, 50, 100_000, 1e-3);
    println!("GA rosenbrock-34: f = {f:.3e} after {evals} evaluations");
    assert!(f <= 30.0, "f = {f} after {evals} evaluations");
}
