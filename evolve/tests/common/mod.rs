//! A fake evaluator the evolve tests share.

use std::sync::Mutex;

use evolve::job::{EvalError, Evaluator, Job, Outcome};

/// Runs no episode: an episode's fitness is −Σx² of the genes, plus `noise` times a
/// number in [0, 1) drawn from its seed. Keeps every batch it was given.
pub struct Scorer {
    noise: f64,
    /// The jobs of each `evaluate` call, in order.
    pub batches: Mutex<Vec<Vec<Job>>>,
}

impl Scorer {
    pub fn new(noise: f64) -> Scorer {
        Scorer {
            noise,
            batches: Mutex::new(Vec::new()),
        }
    }

    /// The fitness this scorer gives `j`'s episode.
    pub fn fitness(&self, j: &Job) -> f64 {
        let sphere = -j.genes.iter().map(|g| f64::from(*g).powi(2)).sum::<f64>();
        let u = (j.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 11) as f64 / (1u64 << 53) as f64;
        sphere + self.noise * u
    }
}

impl Evaluator for Scorer {
    fn evaluate(&self, jobs: &[Job]) -> Result<Vec<Outcome>, EvalError> {
        self.batches.lock().unwrap().push(jobs.to_vec());
        Ok(jobs
            .iter()
            .map(|j| Outcome {
                fitness: self.fitness(j),
                distance_m: 0.0,
                speed_mps: 0.0,
                survived_s: j.episode_s,
                heading_rad: 0.0,
                fell: false,
            })
            .collect())
    }
}
