//! A run directory: configuration, log, checkpoint, best genome, plot; and the loop that
//! fills it, one generation at a time, resumable after a crash or a `kill -9`.
//!
//! ```text
//! runs/<name>/
//!   config.toml      the resolved configuration
//!   log.csv          one row per generation
//!   checkpoint.json  the whole search state, written after every generation
//!   best.json        the best genome so far (JSON)
//!   best.bin         the same genome, flashable (binary SO2G)
//!   fitness.png      best/mean/worst fitness per generation
//!   finalists.json   the final choice: the strongest candidates re-evaluated, at the end
//!   probes.csv       the checks during the run ([probe]), one row per probe
//!   probe.json       the first genome that passed a probe
//!   validation.json  the robustness check of the best genome, at the end
//!   best.html        the replay of the best genome's nominal episode (sim-harness view), at the end
//!   fig4.png         the best genome's oscillator, the paper's Fig. 4, at the end
//! ```
//!
//! Every file is written atomically ([`atomic_file`]: a temporary file in the same
//! directory, synced, renamed over the old one, then the directory synced), so a kill or a
//! power cut leaves either the old or the new file.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use controller::{Genome, GenomeFile};
use serde::{Deserialize, Serialize};

use crate::config::{Aggregate, Config, ConfigError};
use crate::history::{Best, GenStats, Probe};
pub use crate::job::genome_of;
use crate::job::{EvalError, Evaluator, Job, Outcome, derive_seed};
use crate::search::Search;
use crate::select::{Candidate, Selection, candidates, keep_in_hall, keep_recent, select};
use crate::walk::{speed_capped, standing, straightness};

/// The checkpoint format version.
pub const CHECKPOINT_VERSION: u32 = 1;

/// Everything needed to continue a run exactly where it stopped.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Checkpoint {
    /// Format version, [`CHECKPOINT_VERSION`].
    pub version: u32,
    /// The next generation to run.
    pub generation: u64,
    /// Episodes evaluated so far.
    pub evaluations: u64,
    /// The strategy state.
    pub search: Search,
    /// The best genome so far.
    pub best: Option<Best>,
    /// Every generation's figures.
    pub history: Vec<GenStats>,
    /// The best distinct genomes of the run, best first (at most `select.finalists`).
    #[serde(default)]
    pub hall: Vec<Best>,
    /// The best genome of each of the last `select.finalists` generations, oldest first.
    #[serde(default)]
    pub recent: Vec<Best>,
    /// The final choice, once made ([`Run::select`]).
    #[serde(default)]
    pub selection: Option<Selection>,
    /// Generations in a row, up to the last, in which no episode lasted half its length
    /// (the fall guard, `cmaes.fall_restart_generations`).
    #[serde(default)]
    pub falling_generations: u64,
    /// The best genome of the last generation (what a probe checks).
    #[serde(default)]
    pub generation_best: Option<Best>,
    /// The probes so far (`[probe]`), oldest first: the rows of `probes.csv`.
    #[serde(default)]
    pub probes: Vec<Probe>,
    /// The first genome that passed a probe.
    #[serde(default)]
    pub probe_passed: Option<Best>,
}

/// Why a run cannot go on.
#[derive(Debug)]
pub enum RunError {
    /// A file of the run directory could not be read or written.
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        error: std::io::Error,
    },
    /// The configuration is invalid.
    Config(ConfigError),
    /// The checkpoint is unreadable or from another version.
    Checkpoint {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The directory already holds a run (use resume).
    Exists(PathBuf),
    /// Another process is running in the directory (its lock is held).
    Busy(PathBuf),
    /// The evaluator failed.
    Eval(EvalError),
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Io { path, error } => write!(f, "{}: {error}", path.display()),
            RunError::Config(e) => write!(f, "{e}"),
            RunError::Checkpoint { path, message } => {
                write!(f, "{}: unusable checkpoint: {message}", path.display())
            }
            RunError::Exists(p) => write!(
                f,
                "{} already holds a run; continue it with `evolve --resume {}` or choose another --name",
                p.display(),
                p.display()
            ),
            RunError::Busy(p) => write!(
                f,
                "{} is in use by another evolve process; let it finish or stop it (Ctrl-C) first",
                p.display()
            ),
            RunError::Eval(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for RunError {}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> RunError + '_ {
    move |error| RunError::Io {
        path: path.to_path_buf(),
        error,
    }
}

/// Writes `bytes` to `path` atomically and durably ([`atomic_file::write`]: temp file in
/// the same directory, fsync, rename, fsync of the directory).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), RunError> {
    atomic_file::write(path, bytes).map_err(io(path))
}

/// Takes the run directory's lock, the file `lock` in it: an exclusive advisory lock
/// (`flock`), held while the [`Run`] lives. The system drops it when the process ends,
/// however it ends, so a run killed with `kill -9` resumes without clean-up. Two
/// processes stepping one run would both write its checkpoint.
fn lock(dir: &Path) -> Result<std::fs::File, RunError> {
    let path = dir.join("lock");
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(io(&path))?;
    match file.try_lock() {
        Ok(()) => Ok(file),
        Err(std::fs::TryLockError::WouldBlock) => Err(RunError::Busy(dir.to_path_buf())),
        Err(std::fs::TryLockError::Error(error)) => Err(RunError::Io { path, error }),
    }
}

/// A run in its directory.
pub struct Run {
    dir: PathBuf,
    /// The directory's [`lock`], held until the run is dropped.
    _lock: std::fs::File,
    config: Config,
    state: Checkpoint,
    started: Instant,
    wall_before: f64,
    last_plot: Option<Instant>,
}

/// The plot is redrawn at most this often (and always after the last generation): drawing
/// a PNG costs more than a generation of a test function.
const PLOT_INTERVAL_S: f64 = 2.0;

/// The genome index whose seeds every genome of a generation meets with
/// `fitness.common_seeds` (far above any population).
const COMMON_SEEDS: u64 = u64::MAX - 3;

impl Run {
    /// Starts a new run in `dir` (created if missing; refused if it already holds a
    /// checkpoint). Writes the resolved configuration.
    pub fn create(dir: &Path, config: Config) -> Result<Run, RunError> {
        config.validate().map_err(RunError::Config)?;
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let lock = lock(dir)?;
        Run::create_locked(dir, config, lock)
    }

    /// [`Run::create`] with the directory's lock taken.
    fn create_locked(dir: &Path, config: Config, lock: std::fs::File) -> Result<Run, RunError> {
        if dir.join("checkpoint.json").exists() {
            return Err(RunError::Exists(dir.to_path_buf()));
        }
        write_atomic(&dir.join("config.toml"), config.to_toml().as_bytes())?;
        write_atomic(&dir.join("log.csv"), log_csv(&[]).as_bytes())?;
        let state = Checkpoint {
            version: CHECKPOINT_VERSION,
            generation: 0,
            evaluations: 0,
            search: Search::new(&config),
            best: None,
            history: Vec::new(),
            hall: Vec::new(),
            recent: Vec::new(),
            selection: None,
            falling_generations: 0,
            generation_best: None,
            probes: Vec::new(),
            probe_passed: None,
        };
        Ok(Run {
            dir: dir.to_path_buf(),
            _lock: lock,
            config,
            state,
            started: Instant::now(),
            wall_before: 0.0,
            last_plot: None,
        })
    }

    /// Continues the run in `dir` from its last checkpoint (or from the start, if it was
    /// killed before its first generation ended).
    pub fn resume(dir: &Path) -> Result<Run, RunError> {
        let cfg_path = dir.join("config.toml");
        let text = std::fs::read_to_string(&cfg_path).map_err(io(&cfg_path))?;
        let config = Config::from_toml(&text).map_err(RunError::Config)?;
        let lock = lock(dir)?;
        let ck_path = dir.join("checkpoint.json");
        if !ck_path.exists() {
            std::fs::remove_file(&cfg_path).map_err(io(&cfg_path))?;
            return Run::create_locked(dir, config, lock);
        }
        let text = std::fs::read_to_string(&ck_path).map_err(io(&ck_path))?;
        let state: Checkpoint = serde_json::from_str(&text).map_err(|e| RunError::Checkpoint {
            path: ck_path.clone(),
            message: e.to_string(),
        })?;
        if state.version != CHECKPOINT_VERSION {
            return Err(RunError::Checkpoint {
                path: ck_path,
                message: format!(
                    "version {} (this build reads {CHECKPOINT_VERSION})",
                    state.version
                ),
            });
        }
        write_atomic(&dir.join("log.csv"), log_csv(&state.history).as_bytes())?;
        if !state.probes.is_empty() {
            write_atomic(
                &dir.join("probes.csv"),
                probes_csv(&state.probes).as_bytes(),
            )?;
        }
        let wall_before = state.history.last().map_or(0.0, |h| h.wall_s);
        Ok(Run {
            dir: dir.to_path_buf(),
            _lock: lock,
            config,
            state,
            started: Instant::now(),
            wall_before,
            last_plot: None,
        })
    }

    /// Changes the generation budget of the run (to extend a finished run, or shorten
    /// one), and rewrites `config.toml`. Refused below the generations already run. Nothing
    /// in the search depends on the budget, so the result equals that of a run created
    /// with it.
    pub fn set_generations(&mut self, generations: u64) -> Result<(), RunError> {
        if generations < self.state.generation {
            return Err(RunError::Config(ConfigError::Range {
                key: "run.generations",
                message: format!(
                    "the run has already done {} generations, cannot end at {generations}",
                    self.state.generation
                ),
            }));
        }
        let mut config = self.config.clone();
        config.run.generations = generations;
        config.validate().map_err(RunError::Config)?;
        write_atomic(&self.dir.join("config.toml"), config.to_toml().as_bytes())?;
        self.config = config;
        Ok(())
    }

    /// The configuration.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The run directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The state, as in the last checkpoint.
    pub fn state(&self) -> &Checkpoint {
        &self.state
    }

    /// Whether the run has reached its generation or evaluation budget, or ended at a
    /// probe that passed (`probe.stop`).
    pub fn is_done(&self) -> bool {
        let max_eval = self.config.run.max_evaluations;
        self.state.generation >= self.config.run.generations
            || (max_eval > 0 && self.state.evaluations >= max_eval)
            || self.stopped_by_probe()
    }

    /// The run ended at a probe that passed (`probe.stop`).
    pub fn stopped_by_probe(&self) -> bool {
        self.config.probe.stop && self.state.probe_passed.is_some()
    }

    /// The best genome: the final choice once it is made, else the genome of the probe the
    /// run stopped at, else the best evaluation so far.
    pub fn best_genome(&self) -> Option<Genome> {
        if let Some(s) = &self.state.selection {
            return genome_of(&s.winner().genes);
        }
        let b = if self.stopped_by_probe() {
            self.state.probe_passed.as_ref()?
        } else {
            self.state.best.as_ref()?
        };
        genome_of(&b.genes)
    }

    /// The genome a probe should check now (`[probe]`): the last generation's best, when
    /// that generation is an `every`-th one from `from_generation` on, its search speed is
    /// at least `min_search_speed_mps`, it has not been probed yet, and no probe has ended
    /// the run.
    pub fn probe_due(&self) -> Option<&Best> {
        let p = &self.config.probe;
        // `Config::validate` refuses probes of a problem other than walking.
        if p.every == 0 || self.stopped_by_probe() {
            return None;
        }
        let b = self.state.generation_best.as_ref()?;
        let due = (b.generation + 1) % p.every == 0
            && b.generation >= p.from_generation
            && b.speed_mps >= p.min_search_speed_mps
            && self
                .state
                .probes
                .last()
                .is_none_or(|q| q.generation < b.generation);
        due.then_some(b)
    }

    /// Runs the probe that is due ([`Run::probe_due`]) on `pool`'s threads: the check of
    /// `[validate]` (its noise, falls only) with `probe.seeds` × `probe.seconds` on the
    /// probe seeds, in the engine of record. Appends it to `probes.csv` and the
    /// checkpoint; the first that passes is written to `probe.json` (and, with
    /// `probe.stop`, to `best.json`: the run is then done). `None` when none is due.
    pub fn probe(&mut self, pool: &rayon::ThreadPool) -> Result<Option<&Probe>, RunError> {
        let Some(b) = self.probe_due().cloned() else {
            return Ok(None);
        };
        let p = self.config.probe.clone();
        let genome = genome_of(&b.genes).ok_or_else(|| RunError::Checkpoint {
            path: self.dir.join("checkpoint.json"),
            message: format!(
                "generation {}'s best has {} genes",
                b.generation,
                b.genes.len()
            ),
        })?;
        let cfg = crate::config::ValidateConfig {
            seeds: p.seeds,
            seconds: p.seconds,
            transfer_seeds: 0,
            ..self.config.validate.clone()
        };
        let t = Instant::now();
        let v = crate::validate::check(
            &genome,
            &cfg,
            self.config.fitness.robot_of_record(),
            crate::validate::probe_seeds(self.config.run.seed, p.seeds),
            pool,
            p.until_fall,
        )
        .map_err(|e| RunError::Eval(EvalError::Sim(e)))?;
        let walked = v.episodes.iter().filter(|m| m.aborted.is_none()).count();
        let passed = v.passed && v.mean_speed_mps >= p.min_speed_mps;
        let probe = Probe {
            generation: b.generation,
            genome_sha256: v.genome_sha256,
            search_speed_mps: b.speed_mps,
            seeds: v.episodes.len(),
            walked,
            mean_speed_mps: v.mean_speed_mps,
            passed,
            probe_s: t.elapsed().as_secs_f64(),
            wall_s: self.wall_before + self.started.elapsed().as_secs_f64(),
        };
        let first_pass = passed && self.state.probe_passed.is_none();
        if first_pass {
            write_atomic(&self.dir.join("probe.json"), genome.to_json().as_bytes())?;
            self.state.probe_passed = Some(b);
        }
        self.state.probes.push(probe);
        let path = self.dir.join("probes.csv");
        write_atomic(&path, probes_csv(&self.state.probes).as_bytes())?;
        // best.json follows the genome the run now ends with.
        self.save(first_pass && self.stopped_by_probe(), false)?;
        Ok(self.state.probes.last())
    }

    /// The run makes a final choice: `select.finalists` > 0, the search is done, and it did
    /// not end at a probe (that run keeps the genome that passed it).
    fn makes_a_choice(&self) -> bool {
        self.config.select.finalists > 0 && self.is_done() && !self.stopped_by_probe()
    }

    /// [`Run::select`] has a choice to make that is not yet stored (after a resume of a
    /// chosen run it has none): what `evolve` announces before calling it.
    pub fn choice_due(&self) -> bool {
        self.makes_a_choice() && self.state.selection.is_none()
    }

    /// Makes the final choice (once the run is done; again after a resume it is the stored
    /// one): the hall, the recent generations' bests and CMA-ES's mean are re-evaluated on
    /// the same fresh seeds, and the best mean becomes `best.json` / `best.bin`. Writes
    /// `finalists.json` and the checkpoint. Does nothing with `select.finalists = 0`.
    pub fn select(&mut self, evaluator: &dyn Evaluator) -> Result<Option<&Selection>, RunError> {
        let cfg = self.config.select.clone();
        if !self.makes_a_choice() {
            return Ok(None);
        }
        if self.choice_due() {
            let generation = self.state.generation.saturating_sub(1);
            let extra = self
                .state
                .search
                .mean_genes()
                .map(|genes| Candidate {
                    source: "cmaes mean".into(),
                    genes,
                    run_fitness: None,
                    generation,
                })
                .into_iter()
                .collect();
            let list = candidates(&self.state.hall, &self.state.recent, extra);
            let chosen = select(
                list,
                &cfg,
                self.config.fitness.heading_weight,
                self.config.run.seed,
                evaluator,
            )
            .map_err(RunError::Eval)?;
            let Some(chosen) = chosen else {
                return Ok(None);
            };
            self.state.selection = Some(chosen);
            let path = self.dir.join("finalists.json");
            let text = serde_json::to_string_pretty(&self.state.selection).map_err(|e| {
                RunError::Checkpoint {
                    path: path.clone(),
                    message: e.to_string(),
                }
            })?;
            write_atomic(&path, text.as_bytes())?;
            self.save(true, false)?;
        }
        Ok(self.state.selection.as_ref())
    }

    /// Runs one generation: ask, evaluate, tell, then checkpoint and write the outputs.
    pub fn step(&mut self, evaluator: &dyn Evaluator) -> Result<GenStats, RunError> {
        let gen_no = self.state.generation;
        let seed = self.config.run.seed;
        // Noise-free generations need one episode per genome: the others would repeat it.
        let quiet_generations = self.config.fitness.quiet_generations;
        let quiet = gen_no < quiet_generations;
        let k = if quiet {
            1
        } else {
            self.config.fitness.seeds_per_genome
        };
        if gen_no == quiet_generations && gen_no > 0 {
            // Noise-free fitness is not comparable with noisy fitness (it is higher): the
            // best so far and the hall of the final choice start again with the noise.
            self.state.best = None;
            self.state.hall.clear();
        }
        let episode_s = self.config.episode_seconds(gen_no);
        let genomes = self.state.search.ask(seed, gen_no);
        let common = self.config.fitness.common_seeds;
        let falls_only = !quiet && self.config.fitness.falls_only;
        // Genome i's episode e: the same seed whether or not the generation races.
        let job = |i: usize, e: usize| Job {
            genes: genomes[i].clone(),
            // Common seeds come from an index no genome has.
            seed: derive_seed(
                seed,
                gen_no,
                if common { COMMON_SEEDS } else { i as u64 },
                e as u64,
            ),
            episode_s,
            quiet,
            falls_only,
        };
        let evaluate = |jobs: &[Job]| -> Result<Vec<Outcome>, RunError> {
            let outcomes = evaluator.evaluate(jobs).map_err(RunError::Eval)?;
            if outcomes.len() != jobs.len() {
                return Err(RunError::Eval(EvalError::Count {
                    jobs: jobs.len(),
                    outcomes: outcomes.len(),
                }));
            }
            Ok(outcomes)
        };
        let heading_weight = self.config.heading_weight(gen_no);
        let fall_weight = if falls_only {
            self.config.fitness.fall_weight
        } else {
            0.0
        };
        let speed_cap = if quiet {
            0.0
        } else {
            self.config.fitness.speed_cap_mps
        };
        let shaped = |o: &Outcome| {
            let f = straightness(o.fitness, o.heading_rad, heading_weight);
            speed_capped(standing(f, o, episode_s, fall_weight), o, speed_cap)
        };
        let aggregate = self.config.fitness.aggregate;
        let genome_fitness = |episodes: &[Outcome]| {
            let f = episodes.iter().map(shaped);
            match aggregate {
                Aggregate::Mean => f.sum::<f64>() / episodes.len() as f64,
                Aggregate::Min => f.fold(f64::INFINITY, f64::min),
            }
        };
        let race = self.config.fitness.racing && !quiet && k > 1;
        // Each genome's episodes, in seed order.
        let episodes: Vec<Vec<Outcome>> = if race {
            let first: Vec<Job> = (0..genomes.len()).map(|i| job(i, 0)).collect();
            let mut episodes: Vec<Vec<Outcome>> =
                evaluate(&first)?.into_iter().map(|o| vec![o]).collect();
            let first_fitness: Vec<f64> = episodes.iter().map(|e| shaped(&e[0])).collect();
            let mut order: Vec<usize> = (0..genomes.len()).collect();
            // Best first; ties (and NaN, which no episode gives) in index order.
            order.sort_by(|&a, &b| first_fitness[b].total_cmp(&first_fitness[a]));
            let mut kept = order[..genomes.len().div_ceil(2)].to_vec();
            kept.sort_unstable();
            let rest: Vec<Job> = kept
                .iter()
                .flat_map(|&i| (1..k).map(move |e| job(i, e)))
                .collect();
            let mut more = evaluate(&rest)?.into_iter();
            for &i in &kept {
                episodes[i].extend(more.by_ref().take(k - 1));
            }
            episodes
        } else {
            let all: Vec<Job> = (0..genomes.len())
                .flat_map(|i| (0..k).map(move |e| job(i, e)))
                .collect();
            let mut outcomes = evaluate(&all)?.into_iter();
            (0..genomes.len())
                .map(|_| outcomes.by_ref().take(k).collect())
                .collect()
        };
        let mut fitness: Vec<f64> = episodes.iter().map(|e| genome_fitness(e)).collect();
        if race {
            // The genomes that ran one seed rank below every one that ran them all.
            let floor = episodes
                .iter()
                .zip(&fitness)
                .filter(|(e, _)| e.len() == k)
                .map(|(_, f)| *f)
                .fold(f64::INFINITY, f64::min);
            for (e, f) in episodes.iter().zip(fitness.iter_mut()) {
                if e.len() < k {
                    *f = f.min(floor);
                }
            }
        }
        let speed: Vec<f64> = episodes
            .iter()
            .map(|e| e.iter().map(|o| o.speed_mps).sum::<f64>() / e.len() as f64)
            .collect();
        let outcomes: Vec<Outcome> = episodes.into_iter().flatten().collect();
        self.state.search.tell(&fitness);
        let started_again = self.fall_guard(&outcomes, episode_s);

        let (mut bi, mut wi) = (0, 0);
        for i in 0..fitness.len() {
            if fitness[i] > fitness[bi] {
                bi = i;
            }
            if fitness[i] < fitness[wi] {
                wi = i;
            }
        }
        let improved = self
            .state
            .best
            .as_ref()
            .is_none_or(|b| fitness[bi] > b.fitness);
        let gen_best = Best {
            genes: genomes[bi].clone(),
            fitness: fitness[bi],
            speed_mps: speed[bi],
            generation: gen_no,
        };
        let cap = self.config.select.finalists;
        keep_recent(&mut self.state.recent, &gen_best, cap);
        keep_in_hall(&mut self.state.hall, &gen_best, cap);
        if improved {
            self.state.best = Some(gen_best.clone());
        }
        self.state.generation_best = Some(gen_best);
        self.state.evaluations += outcomes.len() as u64;
        self.state.generation += 1;
        // A run continued past its end (more generations) chooses again at its new end.
        self.state.selection = None;
        let stats = GenStats {
            generation: gen_no,
            evaluations: self.state.evaluations,
            best: fitness[bi],
            mean: fitness.iter().sum::<f64>() / fitness.len() as f64,
            worst: fitness[wi],
            best_speed_mps: speed[bi],
            step_size: self.state.search.step_size(),
            episode_s,
            wall_s: self.wall_before + self.started.elapsed().as_secs_f64(),
            started_again,
        };
        self.state.history.push(stats.clone());
        self.save(improved, true)?;
        Ok(stats)
    }

    /// The fall guard: counts the generations in a row in which no episode lasted half its
    /// length, and after `cmaes.fall_restart_generations` of them starts the search again
    /// (returns true). A search that settles on a gait that tips over, such as a forward
    /// dive (which walks a little before it falls, and so beats standing still), does not
    /// get out by itself; a walker, or a genome that stands, lasts its episodes.
    fn fall_guard(&mut self, outcomes: &[Outcome], episode_s: f64) -> bool {
        let limit = self.config.cmaes.fall_restart_generations;
        if limit == 0 {
            return false;
        }
        if outcomes.iter().any(|o| o.survived_s >= 0.5 * episode_s) {
            self.state.falling_generations = 0;
            return false;
        }
        self.state.falling_generations += 1;
        if self.state.falling_generations < limit {
            return false;
        }
        self.state.falling_generations = 0;
        self.state.search.start_again();
        true
    }

    fn save(&mut self, best_changed: bool, new_row: bool) -> Result<(), RunError> {
        let ck = serde_json::to_vec(&self.state).map_err(|e| RunError::Checkpoint {
            path: self.dir.join("checkpoint.json"),
            message: e.to_string(),
        })?;
        // The best genome first: a kill between the two leaves a checkpoint that is one
        // generation older, which resume repeats exactly.
        if best_changed && let Some(g) = self.best_genome() {
            write_atomic(&self.dir.join("best.json"), g.to_json().as_bytes())?;
            write_atomic(&self.dir.join("best.bin"), &GenomeFile::emit(&g))?;
        }
        write_atomic(&self.dir.join("checkpoint.json"), &ck)?;
        // Appended, not rewritten: a kill can leave the log one row short or long of the
        // checkpoint, and `resume` rewrites it from the checkpoint's history.
        if let Some(last) = self.state.history.last().filter(|_| new_row) {
            let path = self.dir.join("log.csv");
            let mut f = std::fs::OpenOptions::new()
                .append(true)
                .create(true)
                .open(&path)
                .map_err(io(&path))?;
            f.write_all(log_row(last).as_bytes()).map_err(io(&path))?;
        }
        let due = self
            .last_plot
            .is_none_or(|t| t.elapsed().as_secs_f64() >= PLOT_INTERVAL_S);
        if due || self.is_done() {
            // The plot is a convenience: a failure to draw it must not stop the run.
            let _ = crate::plot::fitness_png(&self.dir.join("fitness.png"), &self.state.history);
            self.last_plot = Some(Instant::now());
        }
        Ok(())
    }
}

/// `log.csv` for a history.
pub fn log_csv(history: &[GenStats]) -> String {
    let mut s = String::from(
        "generation,evaluations,best_fitness,mean_fitness,worst_fitness,best_speed_mps,step_size,episode_s,wall_s\n",
    );
    for h in history {
        s.push_str(&log_row(h));
    }
    s
}

/// `probes.csv` for the probes of a run.
pub fn probes_csv(probes: &[Probe]) -> String {
    let mut s = String::from(
        "generation,genome_sha256,search_speed_mps,seeds,walked,mean_speed_mps,passed,probe_s,wall_s\n",
    );
    for p in probes {
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{:.3},{:.3}\n",
            p.generation,
            p.genome_sha256,
            p.search_speed_mps,
            p.seeds,
            p.walked,
            p.mean_speed_mps,
            p.passed,
            p.probe_s,
            p.wall_s
        ));
    }
    s
}

/// One row of `log.csv`.
pub fn log_row(h: &GenStats) -> String {
    format!(
        "{},{},{},{},{},{},{},{},{:.3}\n",
        h.generation,
        h.evaluations,
        h.best,
        h.mean,
        h.worst,
        h.best_speed_mps,
        h.step_size,
        h.episode_s,
        h.wall_s
    )
}
