//! The problems a search can evaluate ([`Problem`]) and the local backend that runs them
//! ([`LocalEvaluator`], rayon on this machine). The trait and the job types they share
//! with the other backends are in [`crate::job`].

use rayon::prelude::*;

use crate::config::{Config, Noise, ProblemKind, Robot};
use crate::job::{EvalError, Evaluator, Job, Outcome};

/// What is being evaluated, with its settings.
#[derive(Clone, Debug, PartialEq)]
pub enum Problem {
    /// The simulated Bioloid.
    Walk {
        /// Environmental noise.
        noise: Noise,
        /// The robot's backlash and servo settings.
        robot: Robot,
        /// Factor on the pushes' force (`fitness.push_scale`).
        push_scale: f64,
        /// The steering episodes (`fitness.heading_*`).
        steering: crate::walk::Steering,
        /// Metres of fitness per radian of load-weighted foot twist
        /// (`fitness.twist_cost_m_per_rad`).
        twist_cost: f64,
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
                robot: c.robot(),
                push_scale: c.fitness.push_scale,
                steering: c.steering(),
                twist_cost: c.fitness.twist_cost_m_per_rad,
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
                steering,
                twist_cost,
            } => {
                return crate::walk::steered_episode(
                    job,
                    *noise,
                    *robot,
                    *push_scale,
                    steering,
                    *twist_cost,
                );
            }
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
            .map_err(|e| EvalError::Threads(e.to_string()))?;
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
    fn rosenbrock_minimum() {
        assert_eq!(rosenbrock(&[1.0; 34]), 0.0);
        assert!(rosenbrock(&[0.0; 34]) > 30.0);
    }
}
