//! Probes (`[probe]`): the validation's check made during a run on every n-th
//! generation's best genome, which can end the run at the first walker that passes it.

use std::path::Path;

use evolve::config::{Config, StrategyKind};
use evolve::evaluator::{LocalEvaluator, Problem};
use evolve::run::{Checkpoint, Run};

/// The smoke-test run (4 generations of 4 genomes, episodes of 0.5–1 s), started close
/// around `fast-walker-5.json` so that its genomes walk forward from their first second
/// (a probe is due only when the generation's best moved forward in the search), with
/// probes of 2 seeds × 3 s after every second generation. Not `walker.json`: the default
/// run's gait changes when the default does, and today's steps back in its first second.
fn config(min_speed_mps: f64, stop: bool) -> Config {
    let walker =
        controller::Genome::from_json(include_str!("../examples/fast-walker-5.json")).unwrap();
    let mut c = Config::smoke_test(StrategyKind::Cmaes);
    c.search.start = Some(walker.genes().iter().map(|v| f64::from(*v)).collect());
    c.cmaes.sigma0 = 0.005;
    c.probe.every = 2;
    c.probe.seeds = 2;
    c.probe.seconds = 3.0;
    c.probe.min_speed_mps = min_speed_mps;
    c.probe.stop = stop;
    c
}

/// Steps the run as `evolve` does: a generation, then the probe if one is due.
fn run_to_end(dir: &Path, config: Config) -> Run {
    let ev = LocalEvaluator::new(Problem::from_config(&config), 2).unwrap();
    let mut run = Run::create(dir, config).unwrap();
    while !run.is_done() {
        run.step(&ev).unwrap();
        if run.probe_due().is_some() {
            assert!(run.probe(ev.pool()).unwrap().is_some());
        }
    }
    run.select(&ev).unwrap();
    run
}

fn checkpoint(dir: &Path) -> Checkpoint {
    let text = std::fs::read_to_string(dir.join("checkpoint.json")).unwrap();
    let mut ck: Checkpoint = serde_json::from_str(&text).unwrap();
    for h in &mut ck.history {
        h.wall_s = 0.0;
    }
    ck
}

#[test]
fn probes_check_every_second_generation_and_leave_the_search_as_it_was() {
    let tmp = tempfile::tempdir().unwrap();
    let (plain, probed) = (tmp.path().join("plain"), tmp.path().join("probed"));
    let mut without = config(0.0, false);
    without.probe.every = 0;
    run_to_end(&plain, without);
    // No probe can pass at 10 m/s, so this run goes to its end although it would stop.
    let run = run_to_end(&probed, config(10.0, true));
    assert!(!run.stopped_by_probe());
    let (a, b) = (checkpoint(&plain), checkpoint(&probed));
    assert_eq!(a.history, b.history, "a probe changed the search");
    assert_eq!(a.search, b.search);
    assert_eq!(a.selection, b.selection);
    assert!(a.probes.is_empty() && !plain.join("probes.csv").exists());
    let generations: Vec<u64> = b.probes.iter().map(|p| p.generation).collect();
    assert_eq!(generations, [1, 3]);
    for p in &b.probes {
        assert!(!p.passed, "{p:?}");
        assert_eq!(p.seeds, 2);
        // The walker's neighbours walk the 3 s: too slow, not fallen.
        assert!(p.walked == 2 && p.mean_speed_mps < 10.0, "{p:?}");
        assert_eq!(p.genome_sha256.len(), 64);
    }
    assert!(b.probe_passed.is_none() && !probed.join("probe.json").exists());
    let csv = std::fs::read_to_string(probed.join("probes.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows.len(), 3, "{csv}");
    assert!(rows[0].starts_with("generation,genome_sha256,"));
    assert!(rows[1].starts_with("1,") && rows[2].starts_with("3,"));
    assert!(rows[1].contains(",false,"));
}

#[test]
fn no_probe_comes_before_its_first_generation() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("r");
    let mut c = config(10.0, false);
    c.probe.from_generation = 2;
    run_to_end(&dir, c);
    let generations: Vec<u64> = checkpoint(&dir)
        .probes
        .iter()
        .map(|p| p.generation)
        .collect();
    assert_eq!(generations, [3]);
}

#[test]
fn with_stop_the_run_ends_at_the_first_probe_that_passes_and_keeps_its_genome() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("r");
    // At 0.01 m/s a probe of the walker's neighbours passes when both seeds walk 3 s.
    let run = run_to_end(&dir, config(0.01, true));
    assert!(run.stopped_by_probe());
    let ck = checkpoint(&dir);
    assert_eq!(ck.generation, 2, "the run went on past its probe");
    assert_eq!(ck.probes.len(), 1);
    assert!(ck.probes[0].passed && ck.probes[0].walked == 2);
    assert!(
        ck.selection.is_none(),
        "a run that stopped at a probe chose again"
    );
    let passed = ck.probe_passed.as_ref().unwrap();
    assert_eq!(passed.generation, 1);
    assert_eq!(
        std::fs::read(dir.join("probe.json")).unwrap(),
        std::fs::read(dir.join("best.json")).unwrap()
    );
    let genome = run.best_genome().unwrap();
    assert_eq!(genome.sha256_hex(), ck.probes[0].genome_sha256);
    drop(run);
    // Resumed, the run is done and keeps the genome.
    let run = Run::resume(&dir).unwrap();
    assert!(run.is_done() && run.probe_due().is_none());
    assert_eq!(run.best_genome().unwrap(), genome);
}

#[test]
fn a_probe_that_a_kill_cut_off_is_made_after_the_resume() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("r");
    let config = config(0.01, true);
    let ev = LocalEvaluator::new(Problem::from_config(&config), 1).unwrap();
    let mut run = Run::create(&dir, config).unwrap();
    run.step(&ev).unwrap();
    assert!(
        run.probe_due().is_none(),
        "generation 0 is not a second one"
    );
    run.step(&ev).unwrap();
    assert_eq!(run.probe_due().map(|b| b.generation), Some(1));
    // Killed before the probe: the checkpoint has generation 1's best.
    drop(run);
    let mut run = Run::resume(&dir).unwrap();
    assert_eq!(run.probe_due().map(|b| b.generation), Some(1));
    assert!(run.probe(ev.pool()).unwrap().unwrap().passed);
    assert!(run.is_done() && run.probe_due().is_none());
}

/// `probe.until_fall`: a probe ends at its first fall with the verdict of the whole check.
#[test]
fn a_check_until_the_first_fall_has_the_whole_checks_verdict() {
    use evolve::config::{Robot, ValidateConfig};
    use evolve::validate::{check, probe_seeds};
    let walker =
        controller::Genome::from_json(include_str!("../examples/fast-walker-5.json")).unwrap();
    // The walker's oscillator with every neuron weight at 1: the joints swing far past
    // the gait's range and the robot throws itself over.
    let mut genes = *walker.genes();
    genes[4..].fill(1.0);
    let wild = controller::Genome::for_layout(genes, &controller::BIOLOID_19).unwrap();
    let cfg = ValidateConfig {
        seconds: 3.0,
        ..ValidateConfig::default()
    };
    let seeds = probe_seeds(5, 6);
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let whole = check(&wild, &cfg, Robot::default(), seeds.clone(), &pool, false).unwrap();
        let cut = check(&wild, &cfg, Robot::default(), seeds.clone(), &pool, true).unwrap();
        assert!(!whole.passed && !cut.passed);
        assert_eq!(whole.episodes.len(), 6);
        assert!(cut.episodes.len() < 6, "{threads} threads: every seed ran");
        assert_eq!(cut.seeds.len(), cut.episodes.len());
        assert!(cut.episodes.iter().any(|m| m.aborted.is_some()));
        // What ran is the whole check's, seed for seed.
        for (s, m) in cut.seeds.iter().zip(&cut.episodes) {
            let k = seeds.iter().position(|x| x == s).unwrap();
            assert_eq!(
                m.deterministic_bits(),
                whole.episodes[k].deterministic_bits()
            );
        }
        // A genome that does not fall is checked on every seed, as the whole check does.
        let a = check(&walker, &cfg, Robot::default(), seeds.clone(), &pool, true).unwrap();
        let b = check(&walker, &cfg, Robot::default(), seeds.clone(), &pool, false).unwrap();
        assert!(a.passed && b.passed);
        assert_eq!(a.seeds, b.seeds);
        assert_eq!(a.mean_speed_mps.to_bits(), b.mean_speed_mps.to_bits());
    }
}

/// `evolve` itself: a run that ends at a probe says so, prints the probe's line, and does
/// not claim a final choice it does not make.
#[test]
fn the_cli_reports_the_probe_that_ended_the_run_and_no_final_choice() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg_path = tmp.path().join("probe.toml");
    std::fs::write(&cfg_path, config(0.01, true).to_toml()).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_evolve"))
        .args(["--threads", "2", "--name", "r", "--config"])
        .arg(&cfg_path)
        .arg("--runs-dir")
        .arg(tmp.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("probe of generation 1's best") && err.contains("PASSED"),
        "{err}"
    );
    assert!(
        err.contains("the run ends at its first probe that passed"),
        "{err}"
    );
    assert!(!err.contains("choosing the best genome"), "{err}");
    assert!(
        err.contains("the first walker that passed a probe"),
        "{err}"
    );
    let ck = checkpoint(&tmp.path().join("r"));
    assert!(ck.selection.is_none() && ck.probe_passed.is_some());
}
