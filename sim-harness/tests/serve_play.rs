//! End to end: `play` drives `sim-harness serve` through a real pseudo-terminal
//! (the `serialport` path on both sides, the real binaries), and the robot walks what the
//! same genome walks in `sim-harness run` with the same settings.
//!
//! The genome is `evolve/examples/walker-paper.json` when it is committed, otherwise the built-in
//! marching gait. The tolerance is argued in the README ("Serving the robot on a bus").

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use controller::Genome;
use test_support::wait_with_timeout;

/// Robot seconds of gait.
const SECONDS: f64 = 10.0;
/// Both sides run this many times faster than real time.
const SPEEDUP: &str = "1";
/// |distance(play + serve) − distance(run)| allowed, m. `run` itself walks 0.668-0.784 m
/// (0.680 m with the default 1 s settle) when its start moves by 1 to 60 physics steps,
/// and bus delivery moves each goal by up to a step (README, "Serving the robot on a bus").
const DISTANCE_TOLERANCE_M: f64 = 0.12;

fn sim_harness() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sim-harness"))
}

/// The `play` binary of this build: next to ours in the target directory, built by
/// `cargo test --workspace` for play's own CLI tests; built here if it is missing.
fn player() -> PathBuf {
    let ours = Path::new(env!("CARGO_BIN_EXE_sim-harness"));
    let dir = ours.parent().expect("binaries live in a directory");
    let exe = dir.join("play");
    if !exe.exists() {
        let mut build = Command::new(env!("CARGO"));
        build.args(["build", "-p", "play", "--bin", "play"]);
        if dir.file_name().is_some_and(|n| n == "release") {
            build.arg("--release");
        }
        let status = build.status().expect("cargo runs");
        assert!(status.success(), "building play failed");
    }
    exe
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sim-harness-serve-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join(name)
}

/// The committed walker, or the marching gait written to a temp file.
fn genome_file() -> (PathBuf, Genome) {
    let walker = Path::new(env!("CARGO_MANIFEST_DIR")).join("../evolve/examples/walker-paper.json");
    if let Ok(bytes) = std::fs::read(&walker) {
        let g = Genome::from_file_bytes(&bytes).expect("the committed walker parses");
        return (walker, g);
    }
    let g = sim_harness::gaits::marching();
    let path = tmp("marching.json");
    std::fs::write(&path, g.to_json()).expect("write genome");
    (path, g)
}

struct Settings {
    noise: &'static str,
    seed: &'static str,
    backlash_deg: &'static str,
}

impl Settings {
    fn args(&self) -> [&'static str; 6] {
        [
            "--noise",
            self.noise,
            "--seed",
            self.seed,
            "--backlash-deg",
            self.backlash_deg,
        ]
    }
}

/// The metrics of `sim-harness run`, of serve, and play's summary.
fn both_ways(
    genome: &Path,
    net_period_s: f64,
    s: &Settings,
) -> (serde_json::Value, serde_json::Value, serde_json::Value) {
    let seconds = SECONDS.to_string();
    let run = sim_harness()
        .args(["run", "--genome"])
        .arg(genome)
        .args(["--seconds", &seconds, "--json"])
        .args(s.args())
        .output()
        .expect("run starts");
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let reference: serde_json::Value =
        serde_json::from_slice(&run.stdout).expect("run prints JSON");

    // serve starts the run one net period after play's gait begins (its first write
    // repeats the held pose), where `run` sends its first targets.
    let delay = net_period_s.to_string();
    // play's start mirrors the episode's: from standing straight to step 0 in one
    // write at top speed, then step 0 held so that the first new targets come 1 s after
    // the release, as after `run`'s 1 s settle (one slot of ramp, 0.8 s of settle, the
    // gait's repeat of step 0).
    let profile = tmp("episode-like.toml");
    std::fs::write(&profile, "ramp_speed_rad_s = 100.0\nmin_ramp_s = 0.0\n").expect("profile");
    let settle = (1.0 - 2.0 * net_period_s).to_string();
    let link = tmp(&format!("robot-{}-{}", s.noise, s.seed));
    let mut serve = sim_harness()
        .args(["serve", "--link"])
        .arg(&link)
        .args(["--speedup", SPEEDUP, "--seconds", &seconds, "--json"])
        .args(["--start-delay", &delay])
        .args(s.args())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("serve starts");
    let stdout = serve.stdout.take().expect("piped stdout");
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let first = rx.recv_timeout(Duration::from_secs(20));
    let Ok(Ok(first)) = first else {
        let _ = serve.kill();
        panic!("serve printed no pty line within 20 s");
    };
    let hello: serde_json::Value = serde_json::from_str(&first).expect("JSON pty line");
    assert!(
        hello["pty"]
            .as_str()
            .is_some_and(|p| p.starts_with("/dev/"))
    );

    let play = Command::new(player())
        .arg("--port")
        .arg(&link)
        .args(["--json", "--genome"])
        .arg(genome)
        .args(["--speedup", SPEEDUP, "--seconds", &seconds])
        .args(["--settle-s", &settle, "--profile"])
        .arg(&profile)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("play starts");
    let played = wait_with_timeout(play, Duration::from_secs(60));
    let served = wait_with_timeout(serve, Duration::from_secs(20));
    let played = played.expect("play ends");
    assert_eq!(
        played.status.code(),
        Some(0),
        "play: {}",
        String::from_utf8_lossy(&played.stderr)
    );
    let served = served.expect("serve ends when play turns torque off");
    assert!(
        served.status.success(),
        "serve: {}",
        String::from_utf8_lossy(&served.stderr)
    );
    let last = rx
        .recv_timeout(Duration::from_secs(5))
        .expect("serve prints metrics")
        .expect("a line");
    let metrics: serde_json::Value = serde_json::from_str(&last).expect("metrics JSON");
    assert!(!link.exists(), "the link is removed on exit");
    let report = String::from_utf8_lossy(&played.stdout)
        .lines()
        .rev()
        .find_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .expect("play prints a JSON summary");
    (reference, metrics, report)
}

fn check(s: &Settings) {
    let (genome, g) = genome_file();
    let net_period_s = 1.0 / f64::from(g.net_rate_hz());
    // A goal write a whole net period late, by play (an overrun) or by serve not reading
    // the bus for a period (a scheduling stall of the host: the machine this runs on is
    // shared), is a beat of the gait missed; such an attempt says nothing about the
    // simulation, so it is repeated.
    let mut attempts = Vec::new();
    let (run, served) = loop {
        let (run, served, report) = both_ways(&genome, net_period_s, s);
        let overruns = report["timing"]["overruns"]
            .as_u64()
            .expect("play reports timing");
        let gap_ms = served["longest_bus_gap_ms"]
            .as_f64()
            .expect("serve reports its longest bus gap");
        if overruns == 0 && gap_ms < net_period_s * 1e3 {
            break (run, served);
        }
        eprintln!(
            "retrying: play's goal writes overran ({}) or serve stalled ({gap_ms} ms)",
            report["timing"]
        );
        attempts.push((report["timing"].clone(), gap_ms));
        assert!(
            attempts.len() < 4,
            "every attempt had goal writes a net period late (host too loaded): {attempts:?}"
        );
    };
    let d_run = run["distance_m"].as_f64().expect("distance");
    let d_served = served["distance_m"].as_f64().expect("distance");
    eprintln!(
        "{} noise, seed {}: run {d_run:+.4} m, play+serve {d_served:+.4} m (fitness {:+.4} / {:+.4}, survived {} / {}, longest bus gap {} ms)",
        s.noise,
        s.seed,
        run["fitness"],
        served["fitness"],
        run["survived_s"],
        served["survived_s"],
        served["longest_bus_gap_ms"]
    );
    assert_eq!(
        run["aborted"], served["aborted"],
        "same fate: {run} vs {served}"
    );
    let survived = served["survived_s"].as_f64().expect("survived");
    assert!(
        (survived - SECONDS).abs() < 0.02 || !served["aborted"].is_null(),
        "served run lasted {survived} s"
    );
    assert!(
        (d_served - d_run).abs() <= DISTANCE_TOLERANCE_M,
        "play + serve walked {d_served:+.4} m, run {d_run:+.4} m: more than {DISTANCE_TOLERANCE_M} m apart"
    );
}

#[test]
fn play_against_serve_walks_like_run_without_noise() {
    check(&Settings {
        noise: "none",
        seed: "0",
        backlash_deg: "1",
    });
}
