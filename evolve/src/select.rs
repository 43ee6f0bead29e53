//! The final choice of a run: re-evaluate the strongest candidates on fresh seeds with
//! long episodes, and keep the one that walks best there.
//!
//! With noisy fitness, the single best evaluation of a run is also its luckiest: a
//! genome that happened to meet gentle pushes. So the run keeps a short list of
//! candidates as it goes (the best distinct genomes of the whole run, the best of each
//! recent generation, and at the end CMA-ES's mean), and [`select`] runs every one of them
//! on the same fresh seeds (common random numbers, so they meet the same disturbances) for
//! `select.seconds` each. With `select.falls_only` (the default) those episodes end at a
//! fall only, not at the path's edge, and the candidate that fell on the fewest seeds
//! wins, the highest mean fitness among those; otherwise the highest mean fitness alone.
//! The winner becomes `best.json` / `best.bin`. The seeds come from a stream of their
//! own, different from the search's and from the validation's, so the validation that
//! follows is not the one the choice was made on.

use serde::{Deserialize, Serialize};

use crate::config::SelectConfig;
use crate::history::Best;
use crate::job::{EvalError, Evaluator, Job, Outcome, derive_seed};
use crate::walk::straightness;

/// The stream tag of the selection seeds (validation uses `u64::MAX`).
const STREAM_SELECT: u64 = u64::MAX - 2;

/// One candidate of the final choice.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Finalist {
    /// Where it came from: `"best 1"` (rank in the run), `"generation 199"` (that
    /// generation's best) or `"cmaes mean"`.
    pub source: String,
    /// Its genes.
    pub genes: Vec<f32>,
    /// Its fitness in the run, when it was evaluated there.
    pub run_fitness: Option<f64>,
    /// Generation it was found in (for the mean: the last).
    pub generation: u64,
    /// One outcome per selection seed.
    pub outcomes: Vec<Outcome>,
    /// Mean fitness over the selection seeds, the heading weighted as in the run: what
    /// the choice is made on.
    pub mean_fitness: f64,
    /// Mean speed over the selection seeds, m/s.
    pub mean_speed_mps: f64,
    /// Shortest time survived over the selection seeds, s.
    pub min_survived_s: f64,
    /// On how many selection seeds it fell (with `select.falls_only`; `None` otherwise,
    /// when an early end can also be the path's edge).
    #[serde(default)]
    pub falls: Option<usize>,
}

/// The result of the final choice.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Selection {
    /// Seconds per episode.
    pub seconds: f64,
    /// The seeds, the same for every finalist.
    pub seeds: Vec<u64>,
    /// Every candidate, in the order they were listed.
    pub finalists: Vec<Finalist>,
    /// Index of the chosen one in `finalists`.
    pub chosen: usize,
}

impl Selection {
    /// The chosen finalist.
    pub fn winner(&self) -> &Finalist {
        &self.finalists[self.chosen]
    }

    /// One line on the choice, as evolve prints it at the end of a run: which finalist,
    /// its figures, and how its episodes ended.
    pub fn summary(&self) -> String {
        let w = self.winner();
        let ends = match w.falls {
            Some(n) => format!("fell on {n} of them"),
            None => format!(
                "walked >= {:.1} s of {} s (to a fall or the path's edge)",
                w.min_survived_s, self.seconds
            ),
        };
        // A generation's best (`candidates` names it "generation N") says its generation
        // already; every other source gets it in brackets.
        let generation = format!("generation {}", w.generation);
        let which = if w.source == generation {
            generation
        } else {
            format!("{} ({generation})", w.source)
        };
        format!(
            "chose {which} of {} finalists: {:.3} m, {:.3} m/s on {} fresh seeds x {} s, {ends}",
            self.finalists.len(),
            w.mean_fitness,
            w.mean_speed_mps,
            self.seeds.len(),
            self.seconds,
        )
    }
}

/// The seeds of the final choice for a run seed.
pub fn selection_seeds(run_seed: u64, n: usize) -> Vec<u64> {
    (0..n as u64)
        .map(|k| derive_seed(run_seed, STREAM_SELECT, STREAM_SELECT, k))
        .collect()
}

/// Keeps `list` as the best `cap` distinct genomes by fitness, best first (ties: the
/// earlier stays ahead).
pub fn keep_in_hall(list: &mut Vec<Best>, candidate: &Best, cap: usize) {
    if cap == 0 || list.iter().any(|b| b.genes == candidate.genes) {
        return;
    }
    let at = list
        .iter()
        .position(|b| candidate.fitness > b.fitness)
        .unwrap_or(list.len());
    if at < cap {
        list.insert(at, candidate.clone());
        list.truncate(cap);
    }
}

/// Keeps `list` as the last `cap` entries.
pub fn keep_recent(list: &mut Vec<Best>, candidate: &Best, cap: usize) {
    list.push(candidate.clone());
    if list.len() > cap {
        let extra = list.len() - cap;
        list.drain(..extra);
    }
}

/// A candidate before its evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    /// See [`Finalist::source`].
    pub source: String,
    /// Its genes ([`crate::job::Job::genes`]).
    pub genes: Vec<f32>,
    /// See [`Finalist::run_fitness`].
    pub run_fitness: Option<f64>,
    /// See [`Finalist::generation`].
    pub generation: u64,
}

/// The candidates of a run: the hall (best first), then the recent generations' bests
/// (newest first), then the extra ones (CMA-ES's mean); each genome once.
pub fn candidates(hall: &[Best], recent: &[Best], extra: Vec<Candidate>) -> Vec<Candidate> {
    let mut out: Vec<Candidate> = Vec::new();
    let from_best = |source: String, b: &Best| Candidate {
        source,
        genes: b.genes.clone(),
        run_fitness: Some(b.fitness),
        generation: b.generation,
    };
    let listed = hall
        .iter()
        .enumerate()
        .map(|(i, b)| from_best(format!("best {}", i + 1), b))
        .chain(
            recent
                .iter()
                .rev()
                .map(|b| from_best(format!("generation {}", b.generation), b)),
        )
        .chain(extra);
    for c in listed {
        if !out.iter().any(|o| o.genes == c.genes) {
            out.push(c);
        }
    }
    out
}

/// Runs every candidate on the same `cfg.seeds` fresh seeds for `cfg.seconds` and chooses
/// the one with the highest mean fitness, the heading weighted by `heading_weight`
/// ([`straightness`]; ties: the one listed first); with `cfg.falls_only`, among those that
/// fell on the fewest seeds, the episodes ending at a fall only. `None` when there are no
/// candidates.
pub fn select(
    candidates: Vec<Candidate>,
    cfg: &SelectConfig,
    heading_weight: f64,
    run_seed: u64,
    evaluator: &dyn Evaluator,
) -> Result<Option<Selection>, EvalError> {
    if candidates.is_empty() {
        return Ok(None);
    }
    let seeds = selection_seeds(run_seed, cfg.seeds);
    let jobs: Vec<Job> = candidates
        .iter()
        .flat_map(|c| {
            seeds.iter().map(|&seed| Job {
                genes: c.genes.clone(),
                seed,
                episode_s: cfg.seconds,
                quiet: false,
                falls_only: cfg.falls_only,
            })
        })
        .collect();
    let outcomes = evaluator.evaluate(&jobs)?;
    if outcomes.len() != jobs.len() {
        return Err(EvalError::Count {
            jobs: jobs.len(),
            outcomes: outcomes.len(),
        });
    }
    let k = seeds.len();
    let finalists: Vec<Finalist> = candidates
        .into_iter()
        .zip(outcomes.chunks(k))
        .map(|(c, o)| {
            let n = o.len().max(1) as f64;
            let mean = |f: fn(&Outcome) -> f64| o.iter().map(f).sum::<f64>() / n;
            Finalist {
                mean_fitness: o
                    .iter()
                    .map(|x| straightness(x.fitness, x.heading_rad, heading_weight))
                    .sum::<f64>()
                    / n,
                mean_speed_mps: mean(|x| x.speed_mps),
                min_survived_s: o.iter().map(|x| x.survived_s).fold(f64::INFINITY, f64::min),
                falls: cfg.falls_only.then(|| o.iter().filter(|x| x.fell).count()),
                source: c.source,
                genes: c.genes,
                run_fitness: c.run_fitness,
                generation: c.generation,
                outcomes: o.to_vec(),
            }
        })
        .collect();
    let mut chosen = 0;
    for (i, f) in finalists.iter().enumerate() {
        let c = &finalists[chosen];
        // Fewer falls win (`None` when not counted: equal); then the mean. NaN never wins.
        if f.falls < c.falls
            || (f.falls == c.falls && (f.mean_fitness > c.mean_fitness || c.mean_fitness.is_nan()))
        {
            chosen = i;
        }
    }
    Ok(Some(Selection {
        seconds: cfg.seconds,
        seeds,
        finalists,
        chosen,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use controller::GENOME_LEN;

    fn best(tag: f32, fitness: f64, generation: u64) -> Best {
        Best {
            genes: vec![tag; GENOME_LEN],
            fitness,
            speed_mps: 0.0,
            generation,
        }
    }

    #[test]
    fn hall_keeps_the_best_distinct_genomes_in_order() {
        let mut hall = Vec::new();
        for (i, f) in [1.0, 3.0, 2.0, 5.0, 0.5, 4.0].iter().enumerate() {
            keep_in_hall(&mut hall, &best(i as f32, *f, i as u64), 3);
        }
        let f: Vec<f64> = hall.iter().map(|b| b.fitness).collect();
        assert_eq!(f, vec![5.0, 4.0, 3.0]);
        // The same genes again, even with a better fitness, are not listed twice.
        keep_in_hall(&mut hall, &best(3.0, 9.0, 7), 3);
        assert_eq!(hall.len(), 3);
        assert_eq!(hall[0].fitness, 5.0);
        // A tie stays behind the earlier entry.
        keep_in_hall(&mut hall, &best(10.0, 4.0, 8), 3);
        assert_eq!(hall[1].generation, 5);
        assert_eq!(hall[2].generation, 8);
    }

    #[test]
    fn recent_keeps_the_last_entries() {
        let mut r = Vec::new();
        for g in 0..10 {
            keep_recent(&mut r, &best(g as f32, 0.0, g), 4);
        }
        let g: Vec<u64> = r.iter().map(|b| b.generation).collect();
        assert_eq!(g, vec![6, 7, 8, 9]);
    }

    #[test]
    fn candidates_are_listed_once_each() {
        let hall = vec![best(1.0, 3.0, 5), best(2.0, 2.0, 9)];
        let recent = vec![best(2.0, 2.0, 9), best(3.0, 1.0, 10)];
        let extra = vec![Candidate {
            source: "cmaes mean".into(),
            genes: vec![1.0; GENOME_LEN],
            run_fitness: None,
            generation: 10,
        }];
        let c = candidates(&hall, &recent, extra);
        let names: Vec<&str> = c.iter().map(|c| c.source.as_str()).collect();
        assert_eq!(names, vec!["best 1", "best 2", "generation 10"]);
    }

    /// Scores a genome by its first gene, with a seed-dependent disturbance, so the test
    /// can check that the choice is made on the selection seeds; its heading is the
    /// second gene.
    struct FirstGene;
    impl Evaluator for FirstGene {
        fn evaluate(&self, jobs: &[Job]) -> Result<Vec<Outcome>, EvalError> {
            Ok(jobs
                .iter()
                .map(|j| Outcome {
                    fitness: f64::from(j.genes[0]) + (j.seed % 7) as f64 * 1e-3,
                    distance_m: 0.0,
                    speed_mps: 0.0,
                    survived_s: j.episode_s,
                    heading_rad: f64::from(j.genes[1]),
                    fell: false,
                })
                .collect())
        }
    }

    #[test]
    fn the_best_mean_on_fresh_seeds_wins_not_the_best_run_fitness() {
        // "best 1" was luckiest in the run but is worse on the selection seeds.
        let hall = vec![best(1.0, 9.0, 3), best(2.0, 5.0, 4)];
        let cfg = SelectConfig {
            finalists: 2,
            seeds: 3,
            seconds: 7.0,
            falls_only: true,
        };
        let s = select(
            candidates(&hall, &[], Vec::new()),
            &cfg,
            0.0,
            42,
            &FirstGene,
        )
        .unwrap()
        .unwrap();
        assert_eq!(s.winner().source, "best 2");
        assert_eq!(s.seeds, selection_seeds(42, 3));
        assert_eq!(s.finalists[0].outcomes.len(), 3);
        assert!(s.finalists.iter().all(|f| f.min_survived_s == 7.0));
        // The selection seeds are not the validation's.
        let v = crate::validate::validation_seeds(42, 3);
        assert!(s.seeds.iter().all(|x| !v.contains(x)));
        assert!(
            select(Vec::new(), &cfg, 0.0, 42, &FirstGene)
                .unwrap()
                .is_none()
        );
    }

    #[test]
    fn with_a_heading_weight_the_straighter_walker_wins() {
        // "best 2" goes further but ends turned by 30 of the 45 degrees of the path limit.
        let mut turning = best(2.0, 9.0, 3);
        turning.genes[1] = 30f32.to_radians();
        let mut straight = best(1.5, 5.0, 4);
        straight.genes[1] = 0.0;
        let hall = vec![straight, turning];
        let cfg = SelectConfig {
            finalists: 2,
            seeds: 2,
            seconds: 7.0,
            falls_only: true,
        };
        let choose = |w: f64| {
            let s = select(candidates(&hall, &[], Vec::new()), &cfg, w, 42, &FirstGene);
            s.unwrap().unwrap().winner().source.clone()
        };
        assert_eq!(choose(0.0), "best 2");
        assert_eq!(choose(1.0), "best 1");
    }

    /// Walks as [`FirstGene`] scores, but falls at `genes[2]` seconds when that is
    /// positive, and leaves the path at `genes[3]` seconds when that is positive and the
    /// job keeps the path's limits.
    struct Falls;
    impl Evaluator for Falls {
        fn evaluate(&self, jobs: &[Job]) -> Result<Vec<Outcome>, EvalError> {
            Ok(jobs
                .iter()
                .map(|j| {
                    let at = |g: f32| if g > 0.0 { f64::from(g) } else { f64::INFINITY };
                    let fall = at(j.genes[2]);
                    let path = if j.falls_only {
                        f64::INFINITY
                    } else {
                        at(j.genes[3])
                    };
                    let end = j.episode_s.min(fall).min(path);
                    Outcome {
                        fitness: f64::from(j.genes[0]) * end / j.episode_s,
                        distance_m: 0.0,
                        speed_mps: 0.0,
                        survived_s: end,
                        heading_rad: 0.0,
                        fell: fall < j.episode_s && fall <= path,
                    }
                })
                .collect())
        }
    }

    fn walker(speed: f32, falls_at: f32, leaves_path_at: f32, generation: u64) -> Best {
        let mut b = best(0.0, 1.0, generation);
        b.genes[0] = speed;
        b.genes[2] = falls_at;
        b.genes[3] = leaves_path_at;
        b
    }

    #[test]
    fn falls_only_ranks_the_fewest_falls_first_and_ignores_the_path() {
        // "best 1" goes furthest until it falls at 80 s; "best 2" never falls but leaves
        // the path at 10 s; "best 3" is the slowest and keeps the path.
        let hall = vec![
            walker(9.0, 80.0, 0.0, 1),
            walker(6.0, 0.0, 10.0, 2),
            walker(5.0, 0.0, 0.0, 3),
        ];
        let mut cfg = SelectConfig {
            finalists: 3,
            seeds: 2,
            seconds: 100.0,
            falls_only: true,
        };
        let s = select(candidates(&hall, &[], Vec::new()), &cfg, 0.0, 1, &Falls)
            .unwrap()
            .unwrap();
        let falls: Vec<Option<usize>> = s.finalists.iter().map(|f| f.falls).collect();
        assert_eq!(falls, vec![Some(2), Some(0), Some(0)]);
        // The path's edge did not end "best 2"'s episodes: it walked the whole 100 s.
        assert_eq!(s.finalists[1].min_survived_s, 100.0);
        assert_eq!(s.winner().source, "best 2");

        // With the path's limits, its episodes end at 10 s and the mean alone decides:
        // the walker that falls wins.
        cfg.falls_only = false;
        let s = select(candidates(&hall, &[], Vec::new()), &cfg, 0.0, 1, &Falls)
            .unwrap()
            .unwrap();
        assert!(s.finalists.iter().all(|f| f.falls.is_none()));
        assert_eq!(s.finalists[1].min_survived_s, 10.0);
        assert_eq!(s.winner().source, "best 1");
    }

    #[test]
    fn the_summary_says_how_the_chosen_finalist_ended() {
        let finalist = |source: &str, falls| Finalist {
            source: source.to_owned(),
            genes: vec![0.0; GENOME_LEN],
            run_fitness: None,
            generation: 537,
            outcomes: Vec::new(),
            mean_fitness: 14.876,
            mean_speed_mps: 0.12345,
            min_survived_s: 61.25,
            falls,
        };
        let mut s = Selection {
            seconds: 120.0,
            seeds: vec![1, 2, 3, 4],
            finalists: vec![
                finalist("best 1", Some(3)),
                finalist("generation 537", Some(0)),
            ],
            chosen: 1,
        };
        assert_eq!(
            s.summary(),
            "chose generation 537 of 2 finalists: 14.876 m, 0.123 m/s \
             on 4 fresh seeds x 120 s, fell on 0 of them"
        );
        s.chosen = 0;
        s.finalists[0].falls = None;
        assert!(
            s.summary()
                .starts_with("chose best 1 (generation 537) of 2"),
            "{}",
            s.summary()
        );
        assert!(
            s.summary()
                .ends_with("walked >= 61.2 s of 120 s (to a fall or the path's edge)"),
            "{}",
            s.summary()
        );
    }
}
