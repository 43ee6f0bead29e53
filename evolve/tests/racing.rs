//! Racing (`fitness.racing`): in a noisy generation only the better half of the genomes,
//! by their first episode, runs the other seeds.

mod common;

use std::collections::HashMap;

use common::Scorer;
use evolve::config::{Config, StrategyKind};
use evolve::run::{Checkpoint, Run};

/// A 4-generation run of 8 genomes with 3 seeds each, noisy throughout.
fn config(strategy: StrategyKind, racing: bool) -> Config {
    let mut c = Config::smoke_test(strategy);
    c.search.population = 8;
    c.fitness.seeds_per_genome = 3;
    c.fitness.quiet_generations = 0;
    c.fitness.racing = racing;
    c.select.finalists = 0;
    c
}

fn run(config: Config, ev: &Scorer) -> Checkpoint {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("r");
    let mut run = Run::create(&dir, config).unwrap();
    while !run.is_done() {
        run.step(ev).unwrap();
    }
    let text = std::fs::read_to_string(dir.join("checkpoint.json")).unwrap();
    let mut ck: Checkpoint = serde_json::from_str(&text).unwrap();
    for h in &mut ck.history {
        h.wall_s = 0.0;
    }
    ck
}

/// `a` and `b` are the same JSON, numbers equal within 1e-12 relative.
fn close(a: &serde_json::Value, b: &serde_json::Value, at: &str) {
    use serde_json::Value;
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert!(
                (x - y).abs() <= 1e-12 * x.abs().max(1.0),
                "{at}: {x} against {y}"
            );
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{at}");
            for (n, (x, y)) in x.iter().zip(y).enumerate() {
                close(x, y, &format!("{at}[{n}]"));
            }
        }
        (Value::Object(x), Value::Object(y)) => {
            assert_eq!(x.len(), y.len(), "{at}");
            for (k, v) in x {
                close(v, &y[k], &format!("{at}.{k}"));
            }
        }
        _ => assert_eq!(a, b, "{at}"),
    }
}

#[test]
fn where_the_first_episode_ranks_the_genomes_as_all_do_racing_is_the_same_search_on_fewer_episodes()
{
    for strategy in [StrategyKind::Cmaes, StrategyKind::Ga] {
        let (full, raced) = (Scorer::new(0.0), Scorer::new(0.0));
        let mut a = run(config(strategy, false), &full);
        let mut b = run(config(strategy, true), &raced);
        // 8 genomes × 3 seeds, against 8 first episodes + 4 × 2 more, in 4 generations.
        assert_eq!(a.evaluations, 4 * 24, "{strategy:?}");
        assert_eq!(b.evaluations, 4 * (8 + 8), "{strategy:?}");
        // The one-episode genomes' fitness is their episode's, not the mean of three
        // equal episodes, which can differ in the last bit (the figures over every
        // genome: the generation's mean and worst, CMA-ES's median): equal to rounding.
        for (x, y) in a.history.iter_mut().zip(&mut b.history) {
            (x.evaluations, y.evaluations) = (0, 0);
        }
        b.evaluations = a.evaluations;
        close(
            &serde_json::to_value(&a).unwrap(),
            &serde_json::to_value(&b).unwrap(),
            &format!("{strategy:?}"),
        );
        assert_eq!(raced.batches.lock().unwrap().len(), 2 * 4);
    }
}

#[test]
fn the_better_half_by_its_first_episode_runs_the_other_seeds_and_the_parents_ran_them_all() {
    let full = Scorer::new(0.0);
    run(config(StrategyKind::Cmaes, false), &full);
    let raced = Scorer::new(0.5);
    let ck = run(config(StrategyKind::Cmaes, true), &raced);
    let full = full.batches.into_inner().unwrap();
    let raced = raced.batches.into_inner().unwrap();
    assert_eq!(raced.len(), 8);
    for (g, pair) in raced.chunks(2).enumerate() {
        let (first, rest) = (&pair[0], &pair[1]);
        assert_eq!(first.len(), 8);
        assert_eq!(rest.len(), 4 * 2);
        // The first seeds are those the full run's genomes had (genome-major, 3 each).
        let full_seeds: Vec<u64> = full[g].iter().map(|j| j.seed).collect();
        for (i, j) in first.iter().enumerate() {
            assert_eq!(j.seed, full_seeds[3 * i], "generation {g} genome {i}");
        }
        // The genomes that ran on: the 4 best first episodes, each on its seeds 2 and 3.
        let score = Scorer::new(0.5);
        let mut by_first: Vec<usize> = (0..8).collect();
        by_first.sort_by(|&x, &y| {
            score
                .fitness(&first[y])
                .total_cmp(&score.fitness(&first[x]))
        });
        let mut better: Vec<usize> = by_first[..4].to_vec();
        better.sort_unstable();
        for (n, &i) in better.iter().enumerate() {
            for e in 1..3 {
                let j = &rest[2 * n + e - 1];
                assert_eq!(j.genes, first[i].genes, "generation {g}");
                assert_eq!(j.seed, full_seeds[3 * i + e], "generation {g} genome {i}");
            }
        }
        // The generation's best ran every seed: it is one of the better half, with the
        // mean of its three episodes.
        let h = &ck.history[g];
        let means: HashMap<usize, f64> = better
            .iter()
            .enumerate()
            .map(|(n, &i)| {
                let f = score.fitness(&first[i])
                    + score.fitness(&rest[2 * n])
                    + score.fitness(&rest[2 * n + 1]);
                (i, f / 3.0)
            })
            .collect();
        let best = means.values().copied().fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(h.best, best, "generation {g}");
        // No genome that ran one seed ranks above the lowest of those that ran three.
        let floor = means.values().copied().fold(f64::INFINITY, f64::min);
        assert!(h.worst <= floor, "generation {g}");
    }
}
