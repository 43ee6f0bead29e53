//! The MPI backend (feature `mpi`) against the local one, through `mpirun` and the real
//! binary: same checkpoints bit for bit, resume across backends, lost workers found.
//! Workers fail on purpose through the hidden option `--mpi-test-fault`, which exists in
//! builds with the test feature `mpi-test-faults` only (this test requires it):
//! `cargo test -p evolve --features mpi-test-faults --lib --test mpi`.
//!
//! Needs `mpirun` on the PATH (or `EVOLVE_MPIRUN`). The OpenMPI variables for running as
//! root and for more ranks than cores are set here; other MPIs ignore them. Every wait is
//! bounded: a hung `mpirun` is killed with its process group and the test fails.
#![cfg(feature = "mpi")]

use std::ffi::OsStr;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use evolve::config::{Config, ProblemKind, StrategyKind};
use evolve::run::Checkpoint;

const EVOLVE: &str = env!("CARGO_BIN_EXE_evolve");

/// A run that must finish well within this, even on a loaded 2-core machine.
const BOUND: Duration = Duration::from_secs(300);

fn sphere() -> Config {
    let mut c = Config::paper();
    c.search.problem = ProblemKind::Sphere;
    c.search.population = 16;
    c.run.generations = 12;
    c.run.seed = 5;
    c.fitness.seeds_per_genome = 2;
    c.validate.enabled = false;
    c
}

fn tiny_walk(strategy: StrategyKind) -> Config {
    Config::smoke_test(strategy)
}

/// Runs `cmd` in its own process group; kills the group if it outlives `BOUND`.
fn run_bounded(mut cmd: Command) -> Output {
    cmd.stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .process_group(0);
    let child = cmd.spawn().expect("cannot start mpirun (is it installed?)");
    let pid = child.id();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(child.wait_with_output());
    });
    match rx.recv_timeout(BOUND) {
        Ok(out) => out.expect("waiting for mpirun"),
        Err(_) => {
            // The group of the mpirun started above, by its id.
            let _ = Command::new("kill")
                .args(["-KILL", "--", &format!("-{pid}")])
                .status();
            panic!("{cmd:?} did not finish within {BOUND:?}");
        }
    }
}

fn mpirun<S: AsRef<OsStr>>(ranks: u32, args: &[S]) -> Output {
    let launcher = std::env::var("EVOLVE_MPIRUN").unwrap_or_else(|_| "mpirun".into());
    let mut cmd = Command::new(launcher);
    cmd.args(["-np", &ranks.to_string(), EVOLVE, "--backend", "mpi"])
        .args(args)
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .env("OMPI_MCA_rmaps_base_oversubscribe", "1")
        .env("PRTE_MCA_rmaps_default_mapping_policy", ":oversubscribe");
    run_bounded(cmd)
}

fn local<S: AsRef<OsStr>>(args: &[S]) -> Output {
    let mut cmd = Command::new(EVOLVE);
    cmd.args(["--backend", "local"]).args(args);
    run_bounded(cmd)
}

fn ok(out: &Output) {
    assert!(
        out.status.success(),
        "{:?}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A temporary directory with the configuration written to `cfg.toml`.
struct Setup {
    tmp: tempfile::TempDir,
}

impl Setup {
    fn new(config: &Config) -> Setup {
        let tmp = tempfile::tempdir().unwrap();
        std::fs::write(tmp.path().join("cfg.toml"), config.to_toml()).unwrap();
        Setup { tmp }
    }
    fn cfg(&self) -> String {
        self.tmp.path().join("cfg.toml").display().to_string()
    }
    fn runs(&self) -> String {
        self.tmp.path().join("runs").display().to_string()
    }
    fn dir(&self, name: &str) -> PathBuf {
        self.tmp.path().join("runs").join(name)
    }
    /// `--quiet --config cfg.toml --runs-dir runs --name NAME`, then `extra`.
    fn args(&self, name: &str, extra: &[&str]) -> Vec<String> {
        let mut v: Vec<String> = vec!["--quiet".into(), "--config".into(), self.cfg()];
        v.extend([
            "--runs-dir".into(),
            self.runs(),
            "--name".into(),
            name.into(),
        ]);
        v.extend(extra.iter().map(|a| a.to_string()));
        v
    }
}

/// The checkpoint without the wall-clock figures, the only non-reproducible ones.
fn reproducible(dir: &Path) -> Checkpoint {
    let text = std::fs::read_to_string(dir.join("checkpoint.json")).unwrap();
    let mut ck: Checkpoint = serde_json::from_str(&text).unwrap();
    for h in &mut ck.history {
        h.wall_s = 0.0;
    }
    ck
}

/// Checkpoint (less wall time), `best.bin`, `best.json` and `log.csv` (less the wall
/// column) are the same.
fn assert_same_run(a: &Path, b: &Path) {
    assert_eq!(reproducible(a), reproducible(b), "{a:?} vs {b:?}");
    for f in ["best.bin", "best.json"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f}"
        );
    }
    let log = |d: &Path| -> Vec<String> {
        std::fs::read_to_string(d.join("log.csv"))
            .unwrap()
            .lines()
            .map(|l| l.rsplit_once(',').map_or(l, |(head, _)| head).to_owned())
            .collect()
    };
    assert_eq!(log(a), log(b), "log.csv");
}

#[test]
fn mpi_runs_equal_the_local_run_for_any_rank_count() {
    let s = Setup::new(&sphere());
    ok(&local(&s.args("local", &["--threads", "2"])));
    for (name, ranks, extra) in [
        ("np1", 1, vec![]),
        ("np3", 3, vec!["--threads", "1"]),
        ("np4_batch5", 4, vec!["--threads", "1", "--mpi-batch", "5"]),
    ] {
        ok(&mpirun(ranks, &s.args(name, &extra)));
        assert_same_run(&s.dir("local"), &s.dir(name));
    }
}

#[test]
fn mpi_walk_equals_the_local_walk() {
    for strategy in [StrategyKind::Ga, StrategyKind::Cmaes] {
        let s = Setup::new(&tiny_walk(strategy));
        ok(&local(&s.args("local", &["--threads", "1"])));
        // Batches of 3 episodes: genomes' episodes split across workers.
        let args = s.args("mpi", &["--threads", "1", "--mpi-batch", "3"]);
        ok(&mpirun(3, &args));
        assert_same_run(&s.dir("local"), &s.dir("mpi"));
        let h = &reproducible(&s.dir("mpi")).history[0];
        assert!(h.best > h.worst, "{strategy:?}: {h:?}");
    }
}

#[test]
fn hung_worker_stops_the_run_resumable_with_the_local_backend() {
    let s = Setup::new(&sphere());
    ok(&local(&s.args("straight", &[])));
    // Rank 2 gets about 16 one-job batches per generation: it hangs in generation 2.
    let args = s.args(
        "hung",
        &[
            "--threads",
            "1",
            "--mpi-timeout",
            "2",
            "--mpi-test-fault",
            "2:40:hang",
        ],
    );
    let t0 = Instant::now();
    let out = mpirun(3, &args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(evolve::mpi::EXIT_WORKER_LOST),
        "{err}"
    );
    assert!(t0.elapsed() < Duration::from_secs(60), "{:?}", t0.elapsed());
    assert!(
        err.contains("worker rank 2") && err.contains("--resume"),
        "{err}"
    );
    let at = reproducible(&s.dir("hung")).generation;
    assert!((1..12).contains(&at), "stopped at generation {at}");

    let dir = s.dir("hung").display().to_string();
    ok(&local(&["--quiet", "--resume", &dir]));
    assert_same_run(&s.dir("straight"), &s.dir("hung"));
}

#[test]
fn dead_worker_ends_the_job_resumable_with_mpi() {
    let s = Setup::new(&sphere());
    ok(&local(&s.args("straight", &[])));
    let args = s.args(
        "dead",
        &[
            "--threads",
            "1",
            "--mpi-timeout",
            "2",
            "--mpi-test-fault",
            "1:40:exit",
        ],
    );
    let out = mpirun(3, &args);
    // mpirun itself ends the job when a rank exits without MPI_Finalize (exit code of that
    // rank); with other launchers rank 0's timeout does (exit 4). Either way: not success.
    assert!(
        !out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let at = reproducible(&s.dir("dead")).generation;
    assert!((1..12).contains(&at), "stopped at generation {at}");

    let dir = s.dir("dead").display().to_string();
    ok(&mpirun(3, &["--quiet", "--threads", "1", "--resume", &dir]));
    assert_same_run(&s.dir("straight"), &s.dir("dead"));
}

#[test]
fn an_error_on_rank_0_releases_the_workers() {
    let s = Setup::new(&sphere());
    let missing = s.dir("missing").display().to_string();
    let out = mpirun(3, &["--quiet", "--resume", &missing]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("missing"), "{err}");
}
