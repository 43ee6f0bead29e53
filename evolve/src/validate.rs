//! The robustness check of the best genome at the end of a run: N noise seeds ×
//! 120 s (the paper's criterion: 120 s without falling), through sim-harness's own
//! check ([`sim_harness::run_episodes`]). With `validate.falls_only` (the default) only
//! a fall fails a seed: the episodes run on past the path's edge, and the summary says
//! how far off the line they ended.

use controller::Genome;
use serde::{Deserialize, Serialize};
use sim_harness::{
    AbortReason, EpisodeConfig, Metrics, all_survived, run_episodes, run_episodes_until_abort,
};

use crate::config::{Robot, ValidateConfig};
use crate::job::derive_seed;
use crate::walk::{episode_config, without_path_limits};

/// The result of the check.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Validation {
    /// The SHA-256 of the checked genome's binary file ([`Genome::sha256_hex`]), so the
    /// report can be matched with its genome; empty in files written before it existed.
    #[serde(default)]
    pub genome_sha256: String,
    /// True when every seed survived the whole duration.
    pub passed: bool,
    /// Only a fall ended an episode (`validate.falls_only`); `false` in files written
    /// before the key existed, when leaving the path ended one too.
    #[serde(default)]
    pub falls_only: bool,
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
    /// The transfer matrix's verdict, when it ran (`validate.transfer_seeds` > 0): then
    /// `passed` is the matrix's, and this keeps the check's own as well.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub transfer: Option<TransferVerdict>,
}

/// What `validation.json` keeps of the transfer matrix (the whole of it is
/// `transfer.json`).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct TransferVerdict {
    /// Every judged row met its target.
    pub passed: bool,
    /// The check's own verdict (every seed of `validate.seeds` walked the time).
    pub check_passed: bool,
    /// The matrix's seeds (the same for every row).
    pub seeds: Vec<u64>,
    /// The judged rows that missed their target.
    pub missed: Vec<String>,
}

impl Validation {
    /// One line on the check, as evolve prints it at the end of a run: the verdict, and
    /// how many seeds walked the whole time, fell, or left the path standing.
    pub fn summary(&self) -> String {
        let count = |f: fn(Option<AbortReason>) -> bool| {
            self.episodes.iter().filter(|m| f(m.aborted)).count()
        };
        let unstable = count(|a| a == Some(AbortReason::Unstable));
        let path = if self.falls_only {
            // No episode ended at the path's edge; say where they ended instead.
            let lateral = self.episodes.iter().map(|m| m.lateral_m.abs());
            let turned = self.episodes.iter().map(|m| m.heading_rad.abs());
            format!(
                "only falls counted; they ended {:.2}-{:.2} m off the line, turned by up to {:.0}°",
                lateral.clone().fold(f64::INFINITY, f64::min),
                lateral.fold(0.0, f64::max),
                turned.fold(0.0, f64::max).to_degrees()
            )
        } else {
            format!(
                "{} left the path",
                count(|a| a.is_some_and(AbortReason::is_path_loss))
            )
        };
        let transfer = match &self.transfer {
            None => String::new(),
            Some(t) if t.missed.is_empty() => format!(
                "; transfer matrix ({} seeds a row): every judged row met its target",
                t.seeds.len()
            ),
            Some(t) => format!(
                "; transfer matrix ({} seeds a row) missed: {}",
                t.seeds.len(),
                t.missed.join(", ")
            ),
        };
        format!(
            "{}: {} of {} seeds walked the {} s ({} fell, {path}{}); mean speed {:.3} m/s, shortest distance {:.2} m{transfer}",
            if self.passed { "PASSED" } else { "FAILED" },
            count(|a| a.is_none()),
            self.episodes.len(),
            self.seconds,
            count(|a| a.is_some_and(AbortReason::is_fall)),
            if unstable > 0 {
                format!(", {unstable} went numerically unstable")
            } else {
                String::new()
            },
            self.mean_speed_mps,
            self.min_distance_m
        )
    }
}

/// Seeds for validation: from the run seed, in a stream of their own, so they differ
/// from every seed the search used.
pub fn validation_seeds(run_seed: u64, n: usize) -> Vec<u64> {
    (0..n as u64)
        .map(|k| derive_seed(run_seed, u64::MAX, u64::MAX, k))
        .collect()
}

/// The episodes of the check: `validate.noise` and `validate.seconds` on `robot`, without
/// the path's limits when `validate.falls_only`.
pub fn validation_config(cfg: &ValidateConfig, robot: Robot) -> EpisodeConfig {
    let mut ep = episode_config(cfg.noise, robot, cfg.seconds);
    if cfg.falls_only {
        without_path_limits(&mut ep);
    }
    ep
}

/// Runs the check on `pool`'s threads, on the run's [`validation_seeds`].
pub fn validate(
    genome: &Genome,
    cfg: &ValidateConfig,
    robot: Robot,
    run_seed: u64,
    pool: &rayon::ThreadPool,
) -> Result<Validation, sim_harness::SimError> {
    check(
        genome,
        cfg,
        robot,
        validation_seeds(run_seed, cfg.seeds),
        pool,
        false,
    )
}

/// Seeds of the probes during a run (`[probe]`): from the run seed, in a stream of their
/// own, apart from the search's, the final choice's, the check's and the matrix's.
pub fn probe_seeds(run_seed: u64, n: usize) -> Vec<u64> {
    (0..n as u64)
        .map(|k| derive_seed(run_seed, STREAM_PROBE, STREAM_PROBE, k))
        .collect()
}

/// The stream of [`probe_seeds`] (the search's generations are far below it, and the
/// other streams are `u64::MAX`, `u64::MAX − 1`, `u64::MAX − 2` and the common seeds'
/// `u64::MAX − 3`).
const STREAM_PROBE: u64 = u64::MAX - 4;

/// The check of `cfg` (noise, seconds, falls only; `cfg.seeds` is not used) on `seeds`,
/// on `pool`'s threads: what [`validate`] and the probes share. With `until_fall` it ends
/// at the first seed that fails ([`run_episodes_until_abort`]): the verdict is the same,
/// and when it fails, `seeds` and `episodes` are only those that ran to their end before
/// the stop (which ones depends on the threads).
pub fn check(
    genome: &Genome,
    cfg: &ValidateConfig,
    robot: Robot,
    seeds: Vec<u64>,
    pool: &rayon::ThreadPool,
    until_fall: bool,
) -> Result<Validation, sim_harness::SimError> {
    let ep = validation_config(cfg, robot);
    let (seeds, episodes, cut) = if until_fall {
        let ran = pool.install(|| run_episodes_until_abort(genome, &ep, &seeds))?;
        let cut = ran.iter().any(Option::is_none);
        let (seeds, episodes) = seeds
            .iter()
            .zip(ran)
            .filter_map(|(&s, m)| Some((s, m?)))
            .unzip();
        (seeds, episodes, cut)
    } else {
        let episodes = pool.install(|| run_episodes(genome, &ep, &seeds, || ()))?;
        (seeds, episodes, false)
    };
    let passed = !cut && all_survived(&episodes);
    let n = episodes.len().max(1) as f64;
    Ok(Validation {
        genome_sha256: genome.sha256_hex(),
        passed,
        falls_only: cfg.falls_only,
        seconds: cfg.seconds,
        mean_speed_mps: episodes.iter().map(|m| m.speed_mps).sum::<f64>() / n,
        min_distance_m: episodes
            .iter()
            .map(|m| m.distance_m)
            .fold(f64::INFINITY, f64::min),
        seeds,
        episodes,
        transfer: None,
    })
}

/// Seeds of the transfer matrix: from the run seed, in a stream of their own, apart from
/// the search's, the final choice's and the check's.
pub fn transfer_seeds(run_seed: u64, n: usize) -> Vec<u64> {
    (0..n as u64)
        .map(|k| derive_seed(run_seed, u64::MAX - 1, u64::MAX, k))
        .collect()
}

/// The nominal episode of the run's transfer matrix: sim-harness's (falls only, the path
/// watched) with `validate.noise`, `validate.seconds` and the run's nominal robot.
pub fn transfer_nominal(cfg: &ValidateConfig, robot: Robot) -> EpisodeConfig {
    let mut ep = sim_harness::transfer::nominal_config(cfg.seconds);
    let robot_ep = episode_config(cfg.noise, robot, cfg.seconds);
    ep.noise = robot_ep.noise;
    ep.sim = robot_ep.sim;
    ep
}

/// Runs the transfer matrix (sim-harness's default conditions) on `pool`'s threads, on
/// `validate.transfer_seeds` seeds of [`transfer_seeds`], and folds its verdict into `v`.
/// `on_episode` is called after each of its episodes (for a progress bar), from any thread.
pub fn transfer<F: Fn() + Sync + Send>(
    genome: &Genome,
    cfg: &ValidateConfig,
    robot: Robot,
    run_seed: u64,
    pool: &rayon::ThreadPool,
    v: &mut Validation,
    on_episode: F,
) -> Result<sim_harness::TransferMatrix, sim_harness::SimError> {
    let seeds = transfer_seeds(run_seed, cfg.transfer_seeds);
    let nominal = transfer_nominal(cfg, robot);
    let m = pool.install(|| {
        sim_harness::run_matrix(
            genome,
            &nominal,
            &sim_harness::default_conditions(),
            &seeds,
            &sim_harness::AbortThresholds::default(),
            on_episode,
        )
    })?;
    v.transfer = Some(TransferVerdict {
        passed: m.passed,
        check_passed: v.passed,
        seeds,
        missed: m
            .rows
            .iter()
            .filter(|r| !r.passed)
            .map(|r| r.condition.name.clone())
            .collect(),
    });
    v.passed = m.passed;
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::walk::tests::metrics;
    use sim_harness::NoiseConfig;

    #[test]
    fn falls_only_lifts_the_path_limits_and_nothing_else() {
        let robot = Robot::default();
        let strict = ValidateConfig {
            falls_only: false,
            ..ValidateConfig::default()
        };
        let paper = validation_config(&strict, robot);
        assert_eq!(paper.abort.max_lateral_m, 0.5);
        assert_eq!(paper.abort.max_heading_rad, 45f32.to_radians());
        assert_eq!(paper.duration_s, 120.0);
        let loose = validation_config(&ValidateConfig::default(), robot);
        assert!(ValidateConfig::default().falls_only);
        assert_eq!(loose.abort.max_lateral_m, f32::INFINITY);
        assert_eq!(loose.abort.max_heading_rad, f32::INFINITY);
        // The fall thresholds, the noise and the robot are the same.
        assert_eq!(loose.abort.max_tilt_rad, paper.abort.max_tilt_rad);
        assert_eq!(
            loose.abort.min_torso_height_m,
            paper.abort.min_torso_height_m
        );
        assert_eq!(loose.noise, paper.noise);
        assert_eq!(loose.sim, paper.sim);
        assert_eq!(paper.noise, NoiseConfig::paper());
    }

    #[test]
    fn the_transfer_matrix_decides_the_verdict_on_seeds_of_its_own() {
        let genome = Genome::from_json(include_str!("../examples/walker-paper.json")).unwrap();
        let cfg = ValidateConfig {
            seeds: 1,
            seconds: 1.0,
            transfer_seeds: 1,
            ..ValidateConfig::default()
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let mut v = validate(&genome, &cfg, Robot::default(), 5, &pool).unwrap();
        // A 1 s walk stands, but it is far below the nominal row's 0.20 m/s.
        assert!(v.passed);
        let episodes = std::sync::atomic::AtomicUsize::new(0);
        let m = transfer(&genome, &cfg, Robot::default(), 5, &pool, &mut v, || {
            episodes.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        })
        .unwrap();
        // The progress callback saw every episode of the matrix, one seed a row.
        assert_eq!(episodes.into_inner(), m.rows.len());
        let t = v.transfer.clone().unwrap();
        assert_eq!(t.seeds, transfer_seeds(5, 1));
        assert!(!t.seeds.iter().any(|s| v.seeds.contains(s)));
        assert!(t.check_passed);
        assert!(!m.passed && !v.passed);
        let missed: Vec<String> = m
            .rows
            .iter()
            .filter(|r| !r.passed)
            .map(|r| r.condition.name.clone())
            .collect();
        assert_eq!(t.missed, missed);
        assert_eq!(t.missed[0], "nominal (paper noise)");
        assert_eq!(m.rows.len(), sim_harness::default_conditions().len());
        assert!(
            v.summary()
                .contains("transfer matrix (1 seeds a row) missed: nominal"),
            "{}",
            v.summary()
        );
        // The matrix's nominal row is the check's robot and noise.
        assert_eq!(
            transfer_nominal(&cfg, Robot::default()).sim,
            validation_config(&cfg, Robot::default()).sim
        );
    }

    #[test]
    fn the_summary_tells_falls_from_leaving_the_path() {
        let mut v = Validation {
            genome_sha256: String::new(),
            passed: false,
            falls_only: false,
            seconds: 120.0,
            seeds: vec![1, 2, 3, 4],
            episodes: vec![
                metrics(None, 120.0),
                metrics(Some(AbortReason::TorsoTilt), 30.0),
                metrics(Some(AbortReason::LateralDeviation), 60.0),
                metrics(Some(AbortReason::HeadingDeviation), 90.0),
            ],
            mean_speed_mps: 0.1234,
            min_distance_m: 3.456,
            transfer: None,
        };
        assert_eq!(
            v.summary(),
            "FAILED: 1 of 4 seeds walked the 120 s (1 fell, 2 left the path); \
             mean speed 0.123 m/s, shortest distance 3.46 m"
        );
        v.episodes[1].aborted = Some(AbortReason::Unstable);
        assert!(
            v.summary()
                .contains("(0 fell, 2 left the path, 1 went numerically unstable)"),
            "{}",
            v.summary()
        );
        v.passed = true;
        v.episodes = vec![metrics(None, 120.0); 4];
        assert!(
            v.summary()
                .starts_with("PASSED: 4 of 4 seeds walked the 120 s (0 fell, 0 left"),
            "{}",
            v.summary()
        );
        // Falls only: no episode ends at the path's edge, so the summary says how far
        // off the line they ended, whichever side.
        v.falls_only = true;
        v.passed = false;
        v.episodes[0].lateral_m = -0.8;
        v.episodes[1].lateral_m = 0.25;
        v.episodes[1].heading_rad = -1.0;
        v.episodes[2].aborted = Some(AbortReason::TorsoLow);
        assert_eq!(
            v.summary(),
            "FAILED: 3 of 4 seeds walked the 120 s (1 fell, only falls counted; they ended \
             0.00-0.80 m off the line, turned by up to 57°); mean speed 0.123 m/s, shortest \
             distance 3.46 m"
        );
    }
}
