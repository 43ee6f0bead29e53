//! What a run records of its generations: their figures ([`GenStats`], the rows of
//! `log.csv`) and their best genomes ([`Best`]), kept in the checkpoint, drawn by
//! [`crate::plot`] and chosen from by [`crate::select`].

use serde::{Deserialize, Serialize};

/// One generation's figures: a row of `log.csv`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct GenStats {
    /// Generation number, from 0.
    pub generation: u64,
    /// Episodes evaluated so far, this generation included.
    pub evaluations: u64,
    /// Best fitness of this generation.
    pub best: f64,
    /// Mean fitness of this generation.
    pub mean: f64,
    /// Worst fitness of this generation.
    pub worst: f64,
    /// Mean speed of this generation's best genome, m/s.
    pub best_speed_mps: f64,
    /// The strategy's step size after this generation.
    pub step_size: f64,
    /// Episode length used, simulated seconds.
    pub episode_s: f64,
    /// Wall time of the run so far, seconds (the only figure that is not reproducible).
    pub wall_s: f64,
    /// The fall guard started the search again after this generation
    /// (`cmaes.fall_restart_generations`).
    #[serde(default)]
    pub started_again: bool,
}

/// The best genome found so far.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Best {
    /// Its genes.
    pub genes: Vec<f32>,
    /// Its fitness when found.
    pub fitness: f64,
    /// Its mean speed when found, m/s.
    pub speed_mps: f64,
    /// The generation it was found in.
    pub generation: u64,
}

/// One probe of a run (`[probe]`): the check of the validation made during the run on one
/// generation's best genome; a row of `probes.csv`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Probe {
    /// The generation whose best genome was checked.
    pub generation: u64,
    /// The SHA-256 of that genome's binary file.
    pub genome_sha256: String,
    /// Its mean speed in the search (`log.csv`'s `best_speed_mps`), m/s.
    pub search_speed_mps: f64,
    /// Seeds of the probe that ran to their end: all of them, unless `probe.until_fall`
    /// ended a failed probe at a fall first.
    pub seeds: usize,
    /// Of them, the seeds that walked the whole time without a fall.
    pub walked: usize,
    /// Mean speed over those seeds, m/s.
    pub mean_speed_mps: f64,
    /// Every seed walked, at a mean speed of at least `probe.min_speed_mps`.
    pub passed: bool,
    /// Wall time of the probe, seconds.
    pub probe_s: f64,
    /// Wall time of the run when the probe ended, seconds: with the first probe that
    /// passed, the wall time to a walker.
    pub wall_s: f64,
}
