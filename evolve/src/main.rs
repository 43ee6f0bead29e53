//! `evolve`: evolve a walking gait for the simulated Bioloid.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Parser;
use evolve::config::{Config, StrategyKind};
use evolve::evaluator::{LocalEvaluator, Problem};
use evolve::job::Evaluator;
use evolve::run::{Run, write_atomic};
use evolve::validate::validate;
use indicatif::{ProgressBar, ProgressStyle};

/// Evolve walking gaits for the simulated 19-DoF Bioloid, as in the paper, faster.
///
/// With no arguments it runs the built-in default configuration into a new directory
/// under runs/: CMA-ES on the full AX-12 servo model with 1° backlash, 400 noise-free
/// generations, then 140 under paper noise with 1.5 times its pushes (the gait that
/// transfers best of those we know how to breed). At the end it checks the best genome for
/// 120 s on 4 noise seeds and runs the transfer matrix (20 fresh seeds a robot), whose
/// verdict is the run's. The best genome is kept as best.json and as the flashable
/// best.bin. The paper's own set-up: --config evolve/examples/paper.toml.
///
/// A run can be stopped at any time (Ctrl-C, or even kill -9) and continued with
/// --resume; the result is exactly that of an uninterrupted run.
///
/// Exit codes: 0 done (validation passed or disabled), 3 done but the best genome failed
/// validation, 4 an MPI worker died or hung (resumable), 130 interrupted (resumable),
/// 1 error, 2 bad usage.
#[derive(Parser, Debug)]
#[command(version, about, long_about)]
struct Args {
    /// A TOML configuration; missing keys take their defaults (see --print-default-config).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Print the default configuration, documented, and exit.
    #[arg(long)]
    print_default_config: bool,
    /// Continue the run in this directory from its last checkpoint (with --generations:
    /// to that many generations in all, e.g. to extend a finished run; the result is that
    /// of a run started with that many).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["config", "name", "seed", "strategy", "population"])]
    resume: Option<PathBuf>,
    /// Name of the run directory under --runs-dir (default: run-<UTC date and time>).
    #[arg(long)]
    name: Option<String>,
    /// Where run directories go.
    #[arg(long, default_value = "runs")]
    runs_dir: PathBuf,
    /// Override run.seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Override run.generations.
    #[arg(long)]
    generations: Option<u64>,
    /// Override search.strategy.
    #[arg(long, value_enum)]
    strategy: Option<StrategyArg>,
    /// Override search.population.
    #[arg(long)]
    population: Option<usize>,
    /// Start the search from this genome file (JSON or binary; its genes become
    /// search.start: CMA-ES's initial mean), e.g. to breed a known gait on for other
    /// robots with [randomize], or to close the loop around it (--feedback). Give it a
    /// small cmaes.sigma0 (0.005 for the committed walkers): at the default 0.1, or even
    /// 0.03, the first generation's samples are no longer the gait. A closed-loop genome
    /// needs --feedback (or search.feedback = true).
    #[arg(long, value_name = "GENOME", conflicts_with = "resume")]
    from: Option<PathBuf>,
    /// Closed loop (search.feedback = true): evolve the 80 sensor-coupling weights with the
    /// 34 genes, from zero, the open-loop gait of --from or of the start.
    #[arg(long, conflicts_with = "resume")]
    feedback: bool,
    /// Entrainment (search.entrainment = true, implies --feedback): the sensors reach the
    /// oscillator too, through 10 more weights (124 genes), from zero or --from's.
    #[arg(long, conflicts_with = "resume")]
    entrainment: bool,
    /// Steering gates (search.steering = true, implies --feedback): the heading error
    /// scales the output neurons' swing through 20 more gates (genome format version 4),
    /// from zero or --from's. For a search with fitness.heading_step_deg.
    #[arg(long, conflicts_with = "resume")]
    steering: bool,
    /// Override run.threads (0 = one per core). Results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Skip the validation of the best genome at the end (with --resume too).
    #[arg(long)]
    no_validate: bool,
    /// No progress output; errors only.
    #[arg(long, conflicts_with = "json")]
    quiet: bool,
    /// Machine-readable output: one JSON object per generation, then a summary object.
    #[arg(long)]
    json: bool,
    /// Where episodes run: `local` (threads of this machine) or `mpi` (start with
    /// `mpirun -np N` or `srun`: rank 0 searches, the other ranks evaluate; needs a build
    /// with `--features mpi`). Results are identical.
    #[arg(long, value_enum, default_value = "local")]
    backend: BackendArg,
    /// MPI: a worker that returns nothing for this long after it got a batch is lost and
    /// the run stops, resumable (exit 4). Default: 120 s + 30 × the simulated seconds per
    /// thread of the batch.
    #[arg(long, value_name = "SECONDS", value_parser = positive_seconds)]
    mpi_timeout: Option<f64>,
    /// MPI: jobs per batch handed to a worker (default: the worker's thread count).
    #[arg(long, value_name = "JOBS", value_parser = clap::value_parser!(u32).range(1..))]
    mpi_batch: Option<u32>,
    /// Test only (feature `mpi-test-faults`): worker RANK fails on its BATCH-th batch,
    /// exiting or hanging, for the fault tests of tests/mpi.rs.
    #[cfg(feature = "mpi-test-faults")]
    #[arg(long, hide = true, value_name = "RANK:BATCH:exit|hang")]
    mpi_test_fault: Option<evolve::mpi::InjectedFault>,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum BackendArg {
    Local,
    Mpi,
}

fn positive_seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 && v < 1e9 => Ok(v),
        _ => Err(format!("{s:?}: give a positive number of seconds")),
    }
}

/// MPI, initialised, on rank 0; nothing without the feature.
#[cfg(feature = "mpi")]
type MpiSession = evolve::mpi::Mpi;
#[cfg(not(feature = "mpi"))]
type MpiSession = std::convert::Infallible;

/// `--backend mpi`: workers serve here; rank 0 goes on to the run.
#[cfg(feature = "mpi")]
fn mpi_main(args: &Args) -> Result<ExitCode> {
    let mpi = evolve::mpi::Mpi::init()?;
    if mpi.is_root() {
        return real_main(args, Some(mpi));
    }
    #[cfg(feature = "mpi-test-faults")]
    mpi.serve_with_fault(args.threads, args.mpi_test_fault)?;
    #[cfg(not(feature = "mpi-test-faults"))]
    mpi.serve(args.threads)?;
    Ok(ExitCode::SUCCESS)
}

#[cfg(not(feature = "mpi"))]
fn mpi_main(_: &Args) -> Result<ExitCode> {
    eprintln!(
        "evolve: --backend mpi: this evolve was built without MPI; build it with \
         `cargo build --release -p evolve --features mpi` (needs an MPI library, libclang \
         and pkg-config; see the MPI section of evolve/README.md)"
    );
    Ok(ExitCode::from(2))
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum StrategyArg {
    Cmaes,
    Ga,
}

/// A run directory name from the current UTC time, e.g. `run-20261212-134501`.
fn default_name() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let days = (secs / 86_400) as i64;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    let t = secs % 86_400;
    format!(
        "run-{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        t / 3600,
        t / 60 % 60,
        t % 60
    )
}

fn open_run(args: &Args) -> Result<Run> {
    if let Some(dir) = &args.resume {
        let mut run = Run::resume(dir).with_context(|| format!("resuming {}", dir.display()))?;
        if let Some(g) = args.generations {
            run.set_generations(g)
                .with_context(|| format!("extending {}", dir.display()))?;
        }
        return Ok(run);
    }
    let mut config = match &args.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            Config::from_toml(&text).with_context(|| format!("in {}", path.display()))?
        }
        None => Config::default(),
    };
    if let Some(s) = args.seed {
        config.run.seed = s;
    }
    if let Some(g) = args.generations {
        config.run.generations = g;
    }
    if let Some(s) = args.strategy {
        config.search.strategy = match s {
            StrategyArg::Cmaes => StrategyKind::Cmaes,
            StrategyArg::Ga => StrategyKind::Ga,
        };
    }
    if let Some(p) = args.population {
        config.search.population = p;
    }
    if args.no_validate {
        config.validate.enabled = false;
    }
    if args.feedback || args.entrainment || args.steering {
        config.search.feedback = true;
    }
    if args.entrainment {
        config.search.entrainment = true;
    }
    if args.steering {
        config.search.steering = true;
    }
    if let Some(path) = &args.from {
        let bytes = std::fs::read(path)
            .with_context(|| format!("--from: cannot read genome file {}", path.display()))?;
        let g = controller::Genome::from_file_bytes(&bytes)
            .map_err(|e| anyhow::anyhow!("--from {}: not a genome file: {e}", path.display()))?;
        if g.is_closed_loop() && !config.search.feedback {
            bail!(
                "--from {}: a closed-loop genome, but this search evolves the 34 open-loop \
                 genes only: add --feedback (search.feedback = true)",
                path.display()
            );
        }
        if g.is_entrained() && !config.search.entrainment {
            bail!(
                "--from {}: its oscillator weighs the sensors (entrainment), but this search \
                 does not evolve those weights: add --entrainment (search.entrainment = true)",
                path.display()
            );
        }
        if g.is_steered() && !config.search.steering {
            bail!(
                "--from {}: it has steering gates, but this search does not evolve them: add \
                 --steering (search.steering = true)",
                path.display()
            );
        }
        let genes = evolve::job::genes_of(&g, config.search.genes());
        config.search.start = Some(genes.iter().map(|v| f64::from(*v)).collect());
    }
    config.validate().context("command-line overrides")?;
    let name = args.name.clone().unwrap_or_else(default_name);
    if name.is_empty() || name.contains('/') || name == "." || name == ".." {
        bail!("--name {name:?}: give a plain directory name");
    }
    let dir = args.runs_dir.join(name);
    Ok(Run::create(&dir, config)?)
}

fn main() -> ExitCode {
    let args = Args::parse();
    let result = match args.backend {
        BackendArg::Local => real_main(&args, None),
        BackendArg::Mpi => mpi_main(&args),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("evolve: error: {e:#}");
            ExitCode::from(1)
        }
    }
}

/// A progress bar of `len` steps drawn with `template`, or a hidden one when the output
/// is not for a person (`--quiet`, `--json`).
fn progress_bar(human: bool, len: u64, template: &str) -> ProgressBar {
    if !human {
        return ProgressBar::hidden();
    }
    let b = ProgressBar::new(len);
    b.set_style(
        ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    b
}

fn real_main(args: &Args, mpi: Option<MpiSession>) -> Result<ExitCode> {
    if args.print_default_config {
        print!("{}", Config::documented_default());
        return Ok(ExitCode::SUCCESS);
    }
    let mut run = open_run(args)?;
    let threads = args.threads.unwrap_or(run.config().run.threads);
    let evaluator = LocalEvaluator::new(Problem::from_config(run.config()), threads)?;
    #[cfg(feature = "mpi")]
    let mpi = match mpi {
        Some(m) => {
            let options = evolve::mpi::MpiOptions {
                timeout: args.mpi_timeout.map(std::time::Duration::from_secs_f64),
                batch: args.mpi_batch.map(|b| b as usize),
            };
            Some(m.evaluator(run.config(), options, threads)?)
        }
        None => None,
    };
    #[cfg(feature = "mpi")]
    let (backend, placement): (&dyn Evaluator, String) = match &mpi {
        Some(m) if m.workers() > 0 => (
            m,
            format!("{} MPI workers, {} threads", m.workers(), m.threads()),
        ),
        Some(m) => (m, format!("1 MPI rank, {} threads", m.threads())),
        None => (&evaluator, format!("{} threads", evaluator.threads())),
    };
    #[cfg(not(feature = "mpi"))]
    let (backend, placement): (&dyn Evaluator, String) = {
        let _ = mpi;
        (&evaluator, format!("{} threads", evaluator.threads()))
    };
    let dir = run.dir().to_path_buf();
    let mut config = run.config().clone();
    // On --resume too: the check at the end does not change the run, so it can be skipped
    // on a run that was started with it.
    if args.no_validate {
        config.validate.enabled = false;
    }

    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        // If the handler cannot be installed, Ctrl-C simply kills the process; the
        // checkpoint of the last generation is still there.
        let _ = ctrlc::set_handler(move || stop.store(true, Ordering::SeqCst));
    }

    let human = !args.quiet && !args.json;
    if human {
        eprintln!(
            "evolve: {} on {}, population {}, {} generations, seed {}, {} -> {}",
            match config.search.strategy {
                StrategyKind::Cmaes => "CMA-ES",
                StrategyKind::Ga => "GA",
            },
            format!("{:?}", config.search.problem).to_lowercase(),
            config.search.population,
            config.run.generations,
            config.run.seed,
            placement,
            dir.display()
        );
        if run.state().generation > 0 {
            eprintln!("evolve: resuming at generation {}", run.state().generation);
        }
    }
    // The bar counts work (simulated seconds per genome, in tenths), not generations: the
    // episodes grow over the schedule, and an ETA by generations said 5 min for a 40 min
    // run (issue 23).
    let work = |g: u64| (10.0 * config.cost_before_s(g)).round() as u64;
    let bar = progress_bar(
        human,
        work(config.run.generations),
        "{bar:30} {prefix} | {msg} | {elapsed_precise} ETA {eta_precise}",
    );
    bar.set_position(work(run.state().generation));
    bar.set_prefix(format!(
        "gen {}/{}",
        run.state().generation,
        config.run.generations
    ));

    let t0 = Instant::now();
    let evals0 = run.state().evaluations;
    while !run.is_done() {
        if stop.load(Ordering::SeqCst) {
            bar.abandon();
            eprintln!(
                "evolve: interrupted after generation {}; continue with: evolve --resume {}",
                run.state().generation,
                dir.display()
            );
            return Ok(ExitCode::from(130));
        }
        let s = match run.step(backend) {
            Ok(s) => s,
            Err(e) => {
                #[cfg(feature = "mpi")]
                if let Some(m) = &mpi
                    && let Some(code) = m.fault_exit_code()
                {
                    bar.abandon();
                    eprintln!(
                        "evolve: error: {e}\nevolve: generation {} did not finish; the checkpoint of \
                         the one before is intact: continue with `evolve --resume {}` (any backend)",
                        run.state().generation,
                        dir.display()
                    );
                    m.abort(code);
                }
                return Err(e.into());
            }
        };
        let rate = (s.evaluations - evals0) as f64 / t0.elapsed().as_secs_f64().max(1e-9);
        bar.set_position((10.0 * config.cost_before_s(s.generation + 1)).round() as u64);
        bar.set_prefix(format!(
            "gen {}/{}",
            s.generation + 1,
            config.run.generations
        ));
        let best = run.state().best.as_ref();
        bar.set_message(format!(
            "best {:.3} m ({:.3} m/s) | gen best {:.3} | {:.1} eval/s | σ {:.3}",
            best.map_or(f64::NAN, |b| b.fitness),
            best.map_or(f64::NAN, |b| b.speed_mps),
            s.best,
            rate,
            s.step_size
        ));
        if s.started_again && human {
            // --json says it in the generation's object (`started_again`).
            bar.suspend(|| {
                eprintln!(
                    "evolve: generation {}: no episode lasted half its {} s in {} generations in \
                     a row (a gait that tips over); the search starts again from the start",
                    s.generation, s.episode_s, config.cmaes.fall_restart_generations
                )
            });
        }
        if args.json {
            println!("{}", serde_json::to_string(&s)?);
        }
        // Does nothing unless a probe is due (`Run::probe_due`).
        if let Some(p) = run.probe(evaluator.pool())?.cloned()
            && human
        {
            bar.suspend(|| eprintln!("evolve: {}", probe_line(&p, &config)));
        }
    }
    bar.finish();
    if run.stopped_by_probe() && human {
        eprintln!(
            "evolve: the run ends at its first probe that passed (probe.stop): {} is that \
             genome, with no final choice",
            dir.join("best.json").display()
        );
    }

    if run.choice_due() && human {
        eprintln!(
            "evolve: choosing the best genome: the strongest candidates x {} fresh seeds x {} s",
            config.select.seeds, config.select.seconds
        );
    }
    if let Err(e) = run.select(backend) {
        #[cfg(feature = "mpi")]
        if let Some(m) = &mpi
            && let Some(code) = m.fault_exit_code()
        {
            eprintln!(
                "evolve: error: {e}\nevolve: the final choice did not finish; the checkpoint is \
                 intact: continue with `evolve --resume {}` (any backend)",
                dir.display()
            );
            m.abort(code);
        }
        return Err(e.into());
    }

    let best = run.state().best.clone();
    let genome = run.best_genome();
    let mut code = ExitCode::SUCCESS;
    let mut validation = None;
    if let (true, Some(g), evolve::config::ProblemKind::Walk) =
        (config.validate.enabled, &genome, config.search.problem)
    {
        if human {
            eprintln!(
                "evolve: validating the best genome: {} seeds x {} s, noise {:?}, {}",
                config.validate.seeds,
                config.validate.seconds,
                config.validate.noise,
                if config.validate.falls_only {
                    "a fall fails a seed"
                } else {
                    "a fall or leaving the path fails a seed"
                }
            );
        }
        let mut v = validate(
            g,
            &config.validate,
            config.fitness.robot_of_record(),
            config.run.seed,
            evaluator.pool(),
        )?;
        if config.validate.transfer_seeds > 0 {
            let conditions = sim_harness::default_conditions().len();
            if human {
                eprintln!(
                    "evolve: the transfer matrix: {conditions} conditions x {} seeds x {} s",
                    config.validate.transfer_seeds, config.validate.seconds
                );
            }
            let matrix_bar = progress_bar(
                human,
                (conditions * config.validate.transfer_seeds) as u64,
                "{bar:30} {pos}/{len} episodes | {elapsed_precise} ETA {eta_precise}",
            );
            let m = evolve::validate::transfer(
                g,
                &config.validate,
                config.fitness.robot_of_record(),
                config.run.seed,
                evaluator.pool(),
                &mut v,
                || matrix_bar.inc(1),
            )?;
            matrix_bar.finish_and_clear();
            write_atomic(
                &dir.join("transfer.json"),
                serde_json::to_string(&m)?.as_bytes(),
            )?;
            write_atomic(&dir.join("transfer.md"), m.markdown().as_bytes())?;
            let png = dir.join("transfer.png");
            let tmp = dir.join("transfer.tmp.png");
            m.draw_png(
                &tmp,
                &format!("transfer matrix of {}", dir.join("best.json").display()),
            )
            .map_err(|e| anyhow::anyhow!("cannot draw {}: {e}", png.display()))?;
            std::fs::rename(&tmp, &png)
                .with_context(|| format!("cannot rename to {}", png.display()))?;
        }
        write_atomic(
            &dir.join("validation.json"),
            serde_json::to_string_pretty(&v)?.as_bytes(),
        )?;
        if !v.passed {
            code = ExitCode::from(3);
        }
        validation = Some(v);
    }
    if let (Some(g), evolve::config::ProblemKind::Walk) = (&genome, config.search.problem) {
        // best.html (the replay of the best genome's nominal episode: the fitness episode
        // without noise) and fig4.png (its oscillator, the paper's Fig. 4).
        let cfg = evolve::walk::episode_config(
            sim_harness::NoiseLevel::None,
            config.fitness.robot_of_record(),
            config.fitness.episode_end_s,
        );
        if let Err(e) = sim_harness::figures::write_run_figures(g, &cfg, &dir) {
            eprintln!("evolve: warning: no best.html or fig4.png: {e}");
        }
    }
    report(args, &dir, &run, best.as_ref(), validation.as_ref(), t0)?;
    Ok(code)
}

/// One line on a probe, as the run prints it.
fn probe_line(p: &evolve::history::Probe, config: &evolve::config::Config) -> String {
    format!(
        "probe of generation {}'s best ({:.3} m/s in the search): {} of {} seeds walked {} s{}, \
         {:.3} m/s: {} (at {:.0} s of the run, the probe {:.0} s)",
        p.generation,
        p.search_speed_mps,
        p.walked,
        p.seeds,
        config.probe.seconds,
        if p.seeds < config.probe.seeds {
            format!(" (of {}: it ended at a fall)", config.probe.seeds)
        } else {
            String::new()
        },
        p.mean_speed_mps,
        if p.passed {
            "PASSED"
        } else if p.walked < p.seeds {
            "failed"
        } else {
            "too slow"
        },
        p.wall_s,
        p.probe_s
    )
}

fn report(
    args: &Args,
    dir: &Path,
    run: &Run,
    best: Option<&evolve::history::Best>,
    v: Option<&evolve::validate::Validation>,
    t0: Instant,
) -> Result<()> {
    let wall = run.state().history.last().map_or(0.0, |h| h.wall_s);
    if args.json {
        let summary = serde_json::json!({
            "run_dir": dir,
            "generations": run.state().generation,
            "evaluations": run.state().evaluations,
            "wall_s": wall,
            "best": best,
            "chosen": run.state().selection.as_ref().map(|s| {
                let w = s.winner();
                serde_json::json!({
                    "source": w.source,
                    "generation": w.generation,
                    "mean_fitness": w.mean_fitness,
                    "mean_speed_mps": w.mean_speed_mps,
                    "min_survived_s": w.min_survived_s,
                    "falls": w.falls,
                })
            }),
            "first_probe_passed": run.state().probes.iter().find(|p| p.passed),
            "validation": v.map(|v| serde_json::json!({
                "genome_sha256": v.genome_sha256,
                "passed": v.passed,
                "falls_only": v.falls_only,
                "seconds": v.seconds,
                "seeds": v.seeds.len(),
                "mean_speed_mps": v.mean_speed_mps,
                "min_distance_m": v.min_distance_m,
            })),
        });
        println!("{summary}");
        return Ok(());
    }
    if args.quiet {
        return Ok(());
    }
    eprintln!(
        "evolve: {} generations, {} episodes, {:.0} s wall ({:.0} s this session)",
        run.state().generation,
        run.state().evaluations,
        wall,
        t0.elapsed().as_secs_f64()
    );
    let first_pass = run.state().probes.iter().find(|p| p.passed);
    if let Some(p) = first_pass {
        eprintln!(
            "evolve: the first walker that passed a probe: generation {}'s best, at {:.0} s of \
             the run ({}): {}",
            p.generation,
            p.wall_s,
            dir.join("probes.csv").display(),
            dir.join("probe.json").display()
        );
    }
    if let Some(s) = &run.state().selection {
        eprintln!(
            "evolve: {}: {}",
            s.summary(),
            dir.join("best.json").display()
        );
    } else if run.stopped_by_probe() {
        // Said above: best.json is the genome that passed the probe.
    } else if let Some(b) = best {
        eprintln!(
            "evolve: best fitness {:.3} m at {:.3} m/s (generation {}): {}",
            b.fitness,
            b.speed_mps,
            b.generation,
            dir.join("best.json").display()
        );
    }
    if let Some(v) = v {
        eprintln!("evolve: validation {}", v.summary());
    }
    let slope = run.config().fitness.compliance_slope;
    if slope != evolve::config::Robot::default().compliance_slope {
        eprintln!(
            "evolve: evolved for servos at compliance slope {slope}: \
             set the robot the same (`play --compliance-slope {slope}`)"
        );
    }
    Ok(())
}
