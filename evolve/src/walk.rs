//! The walking problem: one sim-harness episode per job.

use controller::{BIOLOID_19, Genome};
use sim_harness::{EpisodeConfig, NoiseLevel, run_episode};

use crate::evaluator::{EvalError, Job, Outcome};

/// The episode configuration evolve uses: sim-harness's defaults (full servo model) with
/// the given noise, backlash and duration.
pub fn episode_config(noise: NoiseLevel, backlash_deg: f64, duration_s: f64) -> EpisodeConfig {
    let mut cfg = EpisodeConfig::with_noise(noise);
    cfg.sim.backlash_rad = (backlash_deg as f32).to_radians();
    cfg.duration_s = duration_s;
    cfg
}

/// Runs one walking episode. A genome the simulation refuses scores −∞ rather than
/// failing the run; an invalid configuration is an error.
pub fn episode(job: &Job, noise: NoiseLevel, backlash_deg: f64) -> Result<Outcome, EvalError> {
    let genome = match Genome::for_layout(job.genes, &BIOLOID_19) {
        Ok(g) => g,
        Err(_) => {
            return Ok(Outcome {
                fitness: f64::NEG_INFINITY,
                distance_m: 0.0,
                speed_mps: 0.0,
                survived_s: 0.0,
            });
        }
    };
    let cfg = episode_config(noise, backlash_deg, job.episode_s);
    let m = run_episode(&genome, &cfg, job.seed).map_err(|e| EvalError::Backend(e.to_string()))?;
    Ok(Outcome {
        fitness: m.fitness,
        distance_m: m.distance_m,
        speed_mps: m.speed_mps,
        survived_s: m.survived_s,
    })
}
