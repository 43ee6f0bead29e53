//! A generational genetic algorithm: tournament selection, elitism, uniform crossover and
//! Gaussian mutation with a self-adaptive (log-normal, per genome) or scheduled step size.
//!
//! It maximises. Elites are copied unchanged but evaluated again in the next generation,
//! so that a genome lucky with its noise seed does not stay on top for ever.

use rand_core::Rng;
use rand_distr::{Distribution, StandardNormal, Uniform};
use serde::{Deserialize, Serialize};

use crate::config::GaConfig;

/// One member of the population.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Individual {
    /// The genes.
    pub genes: Vec<f64>,
    /// Its own mutation step (self-adaptive mode).
    pub sigma: f64,
}

/// The full GA state: enough to resume it exactly.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Ga {
    settings: GaConfig,
    size: usize,
    generation: u64,
    /// The population of the last `ask`.
    population: Vec<Individual>,
    /// Its fitness, after `tell`.
    fitness: Option<Vec<f64>>,
}

fn uniform01<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    // [0, 1) from 53 random bits.
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

fn below<R: Rng + ?Sized>(rng: &mut R, n: usize) -> usize {
    match Uniform::new(0, n) {
        Ok(u) => u.sample(rng),
        Err(_) => 0,
    }
}

impl Ga {
    /// A GA whose first generation is `initial` (the paper's initial population).
    pub fn new(settings: GaConfig, initial: Vec<Vec<f64>>) -> Ga {
        let sigma = settings.mutation_sigma;
        Ga {
            size: initial.len(),
            generation: 0,
            population: initial
                .into_iter()
                .map(|genes| Individual { genes, sigma })
                .collect(),
            fitness: None,
            settings,
        }
    }

    /// The current step size: the median σ of the population (self-adaptive), or the
    /// scheduled σ.
    pub fn step_size(&self) -> f64 {
        if self.settings.self_adaptive {
            let mut s: Vec<f64> = self.population.iter().map(|i| i.sigma).collect();
            s.sort_by(f64::total_cmp);
            s.get(s.len() / 2)
                .copied()
                .unwrap_or(self.settings.mutation_sigma)
        } else {
            self.scheduled_sigma()
        }
    }

    fn scheduled_sigma(&self) -> f64 {
        (self.settings.mutation_sigma * self.settings.mutation_decay.powf(self.generation as f64))
            .max(self.settings.min_sigma)
    }

    fn tournament<R: Rng + ?Sized>(&self, fitness: &[f64], rng: &mut R) -> usize {
        let mut best = below(rng, self.size);
        for _ in 1..self.settings.tournament {
            let c = below(rng, self.size);
            if fitness[c].total_cmp(&fitness[best]).is_gt() {
                best = c;
            }
        }
        best
    }

    /// The genomes to evaluate this generation.
    pub fn ask<R: Rng + ?Sized>(&mut self, rng: &mut R) -> Vec<Vec<f64>> {
        if let Some(fitness) = self.fitness.take() {
            let fitness: Vec<f64> = fitness
                .iter()
                .map(|f| if f.is_nan() { f64::NEG_INFINITY } else { *f })
                .collect();
            let mut order: Vec<usize> = (0..self.size).collect();
            order.sort_by(|&a, &b| fitness[b].total_cmp(&fitness[a]));
            let mut next: Vec<Individual> = order[..self.settings.elitism]
                .iter()
                .map(|&i| self.population[i].clone())
                .collect();
            self.generation += 1;
            let tau = 1.0 / (self.population[0].genes.len() as f64).sqrt();
            while next.len() < self.size {
                let a = &self.population[self.tournament(&fitness, rng)];
                let mut child = a.clone();
                if uniform01(rng) < self.settings.crossover_rate {
                    let b = &self.population[self.tournament(&fitness, rng)];
                    for (g, bg) in child.genes.iter_mut().zip(&b.genes) {
                        if rng.next_u32() & 1 == 1 {
                            *g = *bg;
                        }
                    }
                    child.sigma = (a.sigma * b.sigma).sqrt();
                }
                let sigma = if self.settings.self_adaptive {
                    let z: f64 = StandardNormal.sample(rng);
                    (child.sigma * (tau * z).exp()).max(self.settings.min_sigma)
                } else {
                    self.scheduled_sigma()
                };
                child.sigma = sigma;
                for g in child.genes.iter_mut() {
                    let z: f64 = StandardNormal.sample(rng);
                    *g += sigma * z;
                }
                next.push(child);
            }
            self.population = next;
        }
        self.population.iter().map(|i| i.genes.clone()).collect()
    }

    /// The fitness of the genomes of the last `ask` (larger is better).
    ///
    /// # Panics
    /// If `fitness.len()` is not the population size.
    pub fn tell(&mut self, fitness: &[f64]) {
        assert_eq!(
            fitness.len(),
            self.size,
            "tell needs one fitness per genome"
        );
        self.fitness = Some(fitness.to_vec());
    }
}
