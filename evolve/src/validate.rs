//! The robustness check of the best genome at the end of a run: N noise seeds ×
//! 120 s (the paper's criterion: 120 s without falling), through sim-harness's own
//! check ([`sim_harness::run_episodes`]).

use controller::Genome;
use serde::{Deserialize, Serialize};
use sim_harness::{Metrics, all_survived, run_episodes};

use crate::config::ValidateConfig;
use crate::evaluator::derive_seed;
use crate::walk::episode_config;

/// The result of the check.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Validation {
    /// True when every seed survived the whole duration.
    pub passed: bool,
    /// Seconds per seed.
    pub seconds: f64,
    /// The seeds used.
    pub seeds: Vec<u64>,
    /// The metrics per seed.
    pub episodes: Vec<Metrics>,
    /// Mean speed over the seeds, m/s.
    pub mean_speed_mps: f64,
    /// Smallest distance over the seeds, m.
    pub min_distance_m: f64,
}

/// Seeds for validation: from the run seed, in a stream of their own, so they differ
/// from every seed the search used.
pub fn validation_seeds(run_seed: u64, n: usize) -> Vec<u64> {
    (0..n as u64)
        .map(|k| derive_seed(run_seed, u64::MAX, u64::MAX, k))
        .collect()
}

/// Runs the check on `pool`'s threads.
pub fn validate(
    genome: &Genome,
    cfg: &ValidateConfig,
    backlash_deg: f64,
    run_seed: u64,
    pool: &rayon::ThreadPool,
) -> Result<Validation, sim_harness::SimError> {
    let seeds = validation_seeds(run_seed, cfg.seeds);
    let ep = episode_config(cfg.noise, backlash_deg, cfg.seconds);
    let episodes = pool.install(|| run_episodes(genome, &ep, &seeds, || ()))?;
    let passed = all_survived(&episodes);
    let n = episodes.len().max(1) as f64;
    Ok(Validation {
        passed,
        seconds: cfg.seconds,
        mean_speed_mps: episodes.iter().map(|m| m.speed_mps).sum::<f64>() / n,
        min_distance_m: episodes
            .iter()
            .map(|m| m.distance_m)
            .fold(f64::INFINITY, f64::min),
        seeds,
        episodes,
    })
}
