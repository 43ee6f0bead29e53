//! Evaluation sits behind a trait, so a cluster backend can be added without touching the
//! search: the search hands out [`Job`]s (one episode each) and gets [`Outcome`]s back in
//! the same order.
//!
//! Every job carries its own seed, derived from (run seed, generation, genome index,
//! episode index) by [`derive_seed`], so a result never depends on which thread, process
//! or node ran it, nor in which order.

use controller::GENOME_LEN;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::{Config, Noise, ProblemKind};

/// One episode to run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Job {
    /// The genes of the genome.
    pub genes: [f32; GENOME_LEN],
    /// The episode's noise seed.
    pub seed: u64,
    /// Simulated seconds.
    pub episode_s: f64,
    /// Run the episode without noise, whatever the problem's noise level (the noise-free
    /// first generations, `fitness.quiet_generations`).
    pub quiet: bool,
    /// The episode ends at a fall only, not where the robot leaves the path (the final
    /// choice's episodes, `select.falls_only`).
    pub falls_only: bool,
}

/// What one episode gave.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct Outcome {
    /// The fitness (larger is better): for walking, min(Δy right foot, Δy left foot), m.
    pub fitness: f64,
    /// Distance walked, m.
    pub distance_m: f64,
    /// Mean speed, m/s.
    pub speed_mps: f64,
    /// Simulated seconds before the episode ended.
    pub survived_s: f64,
    /// Torso heading at the end against the walking direction, rad (0 for test functions).
    #[serde(default)]
    pub heading_rad: f64,
    /// The episode ended in a fall (torso too low or tilted), or in a simulation gone
    /// numerically unstable, which counts as one: not at the end of its time, nor at the
    /// path's edge (false for test functions).
    #[serde(default)]
    pub fell: bool,
}

/// Why an evaluation failed as a whole (a bad genome is not an error: it scores badly).
#[derive(Debug, Clone, PartialEq)]
pub enum EvalError {
    /// The backend could not run the jobs.
    Backend(String),
}

impl std::fmt::Display for EvalError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EvalError::Backend(m) => write!(f, "evaluation failed: {m}"),
        }
    }
}

impl std::error::Error for EvalError {}

/// An evaluator backend.
pub trait Evaluator {
    /// Runs every job and returns their outcomes in the same order.
    fn evaluate(&self, jobs: &[Job]) -> Result<Vec<Outcome>, EvalError>;
}

/// The seed of episode `k` of genome `index` in `generation`: SplitMix64 over the four
/// numbers, so neighbouring indices give unrelated seeds.
pub fn derive_seed(run_seed: u64, generation: u64, index: u64, k: u64) -> u64 {
    fn mix(mut z: u64) -> u64 {
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    let mut h = mix(run_seed.wrapping_add(0x9e37_79b9_7f4a_7c15));
    for x in [generation, index, k] {
        h = mix(h ^ x.wrapping_add(0x9e37_79b9_7f4a_7c15));
    }
    h
}

/// What is being evaluated, with its settings.
#[derive(Clone, Debug, PartialEq)]
pub enum Problem {
    /// The simulated Bioloid.
    Walk {
        /// Environmental noise.
        noise: Noise,
        /// The robot's backlash and servo settings.
        robot: crate::walk::Robot,
        /// Factor on the pushes' force (`fitness.push_scale`).
        push_scale: f64,
    },
    /// −Σx².
    Sphere,
    /// −Σ 100 (x_{i+1} − x_i²)² + (1 − x_i)².
    Rosenbrock,
}

impl Problem {
    /// The problem a configuration describes.
    pub fn from_config(c: &Config) -> Problem {
        match c.search.problem {
            ProblemKind::Walk => Problem::Walk {
                noise: c.fitness.noise,
                robot: c.fitness.robot(),
                push_scale: c.fitness.push_scale,
            },
            ProblemKind::Sphere => Problem::Sphere,
            ProblemKind::Rosenbrock => Problem::Rosenbrock,
        }
    }

    /// Runs one job.
    pub fn run(&self, job: &Job) -> Result<Outcome, EvalError> {
        let x: Vec<f64> = job.genes.iter().map(|g| f64::from(*g)).collect();
        let value = match self {
            Problem::Walk {
                noise,
                robot,
                push_scale,
            } => return crate::walk::episode(job, *noise, *robot, *push_scale),
            Problem::Sphere => -x.iter().map(|v| v * v).sum::<f64>(),
            Problem::Rosenbrock => -rosenbrock(&x),
        };
        Ok(Outcome {
            fitness: value,
            distance_m: 0.0,
            speed_mps: 0.0,
            survived_s: job.episode_s,
            heading_rad: 0.0,
            fell: false,
        })
    }
}

/// The Rosenbrock function; its minimum is 0 at (1, …, 1).
pub fn rosenbrock(x: &[f64]) -> f64 {
    x.windows(2)
        .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
        .sum()
}

/// The local backend: rayon across the cores of this machine.
pub struct LocalEvaluator {
    problem: Problem,
    pool: rayon::ThreadPool,
}

impl LocalEvaluator {
    /// An evaluator with `threads` workers (0 = one per core).
    pub fn new(problem: Problem, threads: usize) -> Result<LocalEvaluator, EvalError> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("evolve-eval-{i}"))
            .build()
            .map_err(|e| EvalError::Backend(format!("cannot start worker threads: {e}")))?;
        Ok(LocalEvaluator { problem, pool })
    }

    /// The worker pool, for other parallel work of the run (validation).
    pub fn pool(&self) -> &rayon::ThreadPool {
        &self.pool
    }

    /// Worker threads.
    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }
}

impl Evaluator for LocalEvaluator {
    fn evaluate(&self, jobs: &[Job]) -> Result<Vec<Outcome>, EvalError> {
        // `collect` on an indexed parallel iterator keeps the job order.
        self.pool
            .install(|| jobs.par_iter().map(|j| self.problem.run(j)).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_differ_in_every_coordinate_and_are_stable() {
        let s = derive_seed(1, 2, 3, 4);
        assert_eq!(s, derive_seed(1, 2, 3, 4));
        for other in [
            derive_seed(2, 2, 3, 4),
            derive_seed(1, 3, 3, 4),
            derive_seed(1, 2, 4, 4),
            derive_seed(1, 2, 3, 5),
            derive_seed(1, 3, 2, 4),
        ] {
            assert_ne!(s, other);
        }
    }

    #[test]
    fn rosenbrock_minimum() {
        assert_eq!(rosenbrock(&[1.0; 34]), 0.0);
        assert!(rosenbrock(&[0.0; 34]) > 30.0);
    }
}
