//! The `sim-harness` binary: JSON output, exit codes, errors on bad files, record → filmstrip.

use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sim-harness"))
}

/// Runs the command and returns its output; a failure shows its stderr.
fn succeed(cmd: &mut Command) -> std::process::Output {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// `sim-harness run --genome G --seconds S EXTRA --json`, its metrics.
fn run_json(genome: &str, seconds: &str, extra: &[&str]) -> serde_json::Value {
    let out = succeed(
        bin()
            .args(["run", "--genome", genome, "--seconds", seconds])
            .args(extra)
            .arg("--json"),
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// The path's limits off, so that only a fall ends a `run`.
const NO_PATH_LIMITS: [&str; 4] = ["--max-lateral-m", "inf", "--max-heading-deg", "inf"];

/// Runs `sim-harness ARGS`, which must be a usage error (exit code 2); its stderr.
fn usage_error(args: &[&str]) -> String {
    let out = bin().args(args).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "{args:?}");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("sim-harness-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn run_json_has_the_documented_fields() {
    let out = succeed(bin().args(["run", "--standing", "--seconds", "0.5", "--json"]));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for k in [
        "fitness",
        "distance_m",
        "speed_mps",
        "survived_s",
        "aborted",
        "sim_steps",
        "wall_s",
    ] {
        assert!(v.get(k).is_some(), "{k}");
    }
    assert!(v["aborted"].is_null());
}

#[test]
fn bad_genome_files_are_clear_errors_with_exit_code_2() {
    let missing = bin()
        .args(["run", "--genome", "/nonexistent/g.json"])
        .output()
        .unwrap();
    assert_eq!(missing.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&missing.stderr).contains("cannot read genome file"));

    let junk = tmp("junk.bin");
    std::fs::write(&junk, b"SO2G\x01\x00garbage").unwrap();
    let out = bin().args(["run", "--genome"]).arg(&junk).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a genome file"));

    let both = bin()
        .args(["run", "--standing", "--marching"])
        .output()
        .unwrap();
    assert_eq!(both.status.code(), Some(2));
}

#[test]
fn a_json_genome_file_runs() {
    let path = tmp("g.json");
    std::fs::write(&path, sim_harness::gaits::marching().to_json()).unwrap();
    succeed(
        bin()
            .args(["run", "--seconds", "0.3", "--json", "--genome"])
            .arg(&path),
    );
}

#[test]
fn record_then_filmstrip_writes_a_png() {
    let rec = tmp("rec.json");
    let png = tmp("strip.png");
    succeed(
        bin()
            .args([
                "run",
                "--marching",
                "--seconds",
                "1",
                "--record-every",
                "0.1",
                "--record",
            ])
            .arg(&rec),
    );
    let r = sim_harness::Recording::from_json(&std::fs::read_to_string(&rec).unwrap()).unwrap();
    // 1 s settle + 1 s run at 0.1 s, plus the first frame.
    assert_eq!(r.frames.len(), 21);
    assert_eq!(r.links.len(), 20);
    succeed(
        bin()
            .args(["filmstrip", "--frames", "4", "--record"])
            .arg(&rec)
            .arg("--out")
            .arg(&png),
    );
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");

    let bad = tmp("bad-rec.json");
    std::fs::write(&bad, "{\"format\": \"something\"}").unwrap();
    let out = bin()
        .args(["filmstrip", "--record"])
        .arg(&bad)
        .arg("--out")
        .arg(&png)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn validate_gives_a_verdict_and_an_exit_code() {
    let ok = bin()
        .args([
            "validate",
            "--standing",
            "--seeds",
            "2",
            "--seconds",
            "1",
            "--threads",
            "1",
            "--json",
        ])
        .output()
        .unwrap();
    assert_eq!(
        ok.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&ok.stdout).unwrap();
    assert_eq!(v["robust"], true);
    // The report names the genome it checked.
    assert_eq!(
        v["genome_sha256"],
        controller::Genome::standing().sha256_hex().as_str()
    );
    // Without power the robot folds: not robust.
    let bad = bin()
        .args([
            "validate",
            "--standing",
            "--seeds",
            "1",
            "--seconds",
            "3",
            "--voltage",
            "0",
        ])
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&bad.stdout).contains("NOT ROBUST"));
}

#[test]
fn push_scale_makes_the_pushes_harder_and_refuses_bad_factors() {
    let run = |extra: &[&str]| {
        let out = succeed(
            bin()
                .args([
                    "run",
                    "--marching",
                    "--seconds",
                    "4",
                    "--seed",
                    "7",
                    "--noise",
                    "paper",
                    "--json",
                ])
                .args(extra),
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        (
            v["distance_m"].as_f64().unwrap(),
            v["heading_rad"].as_f64().unwrap(),
        )
    };
    let paper = run(&[]);
    assert_eq!(run(&["--push-scale", "1"]), paper);
    assert_ne!(run(&["--push-scale", "3"]), paper);
    for bad in ["nan", "-1", "11", "x"] {
        let out = bin()
            .args(["run", "--marching", "--seconds", "1", "--push-scale", bad])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{bad}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains("--push-scale"),
            "{bad}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

/// `--compliance-slope` reaches the servos: the committed walker, evolved at the factory
/// slope 32, walks 20 s there (falls only, no noise) and tips over at 64 (softer) within
/// 4 s. `serve` refuses it, naming the player's flag; a slope beyond the register's 0–255
/// is a usage error.
#[test]
fn compliance_slope_sets_the_servos_and_serve_leaves_it_to_the_bus() {
    let walker = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../evolve/examples/walker-paper.json"
    );
    let run = |slope: &str| {
        run_json(
            walker,
            "20",
            &[&NO_PATH_LIMITS[..], &["--compliance-slope", slope]].concat(),
        )["aborted"]
            .clone()
    };
    assert!(run("32").is_null());
    assert_eq!(run("64"), "torso_tilt");
    let link = tmp("never-made");
    let out = bin()
        .args(["serve", "--compliance-slope", "16", "--link"])
        .arg(&link)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("play --compliance-slope 16"), "{err}");
    assert!(!link.exists());
    let err = usage_error(&["run", "--standing", "--compliance-slope", "300"]);
    assert!(err.contains("--compliance-slope"), "{err}");
}

/// `--pgs-iterations` reaches rapier's contact solver: the gait bred in MuJoCo walks the
/// first 10 s at the default (8) and tips over at 6.95 s with rapier's own default of one
/// iteration (`docs/experiments.md`, 2026-12-22 (evening)), both measured without friction
/// in the position correction, as then. 0 and 65 are refused.
#[test]
fn pgs_iterations_reach_the_contact_solver_and_bad_counts_are_refused() {
    let gait = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../docs/transfer/runs/fw5-mj-best.json"
    );
    let run = |extra: &[&str]| {
        run_json(gait, "10", &[&NO_PATH_LIMITS[..], extra].concat())["aborted"].clone()
    };
    let before = ["--friction-in-bias-pass", "false"];
    assert!(run(&before).is_null());
    assert!(run(&[&before[..], &["--pgs-iterations", "1"]].concat()).is_string());
    for bad in ["0", "65"] {
        let err = usage_error(&[
            "run",
            "--standing",
            "--seconds",
            "1",
            "--pgs-iterations",
            bad,
        ]);
        assert!(
            err.contains("PGS iterations must be 1..=64"),
            "{bad}: {err}"
        );
    }
}

/// `--friction-in-bias-pass` reaches rapier's solver: without it the feet of the committed
/// fast walker slide more than twice as far in 10 s (`docs/experiments.md`, 2026-12-24),
/// and a value that is not a boolean is refused.
#[test]
fn friction_in_the_position_correction_reaches_rapier_and_bad_values_are_refused() {
    let gait = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../evolve/examples/fast-walker-5.json"
    );
    let slide = |value: &str| {
        run_json(gait, "10", &["--friction-in-bias-pass", value])["foot_slide_m"]
            .as_f64()
            .unwrap()
    };
    let (on, off) = (slide("true"), slide("false"));
    assert!(on > 0.0 && off > 2.0 * on, "with {on} m, without {off} m");
    let err = usage_error(&[
        "run",
        "--standing",
        "--seconds",
        "1",
        "--friction-in-bias-pass",
        "maybe",
    ]);
    assert!(err.contains("friction-in-bias-pass"), "{err}");
}

#[test]
fn plot_oscillator_draws_the_papers_fig4_and_refuses_three_weights() {
    let out = tmp("fig4.png");
    succeed(
        bin()
            .args([
                "plot-oscillator",
                "--weights",
                "1.17,0.61,-0.47,0.83",
                "--out",
            ])
            .arg(&out),
    );
    let png = std::fs::read(&out).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let bad = bin()
        .args(["plot-oscillator", "--weights", "1,2,3", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("four numbers"));
}

#[test]
fn view_writes_one_html_file_and_refuses_a_file_that_is_not_a_recording() {
    let (rec, html) = (tmp("view.json"), tmp("view.html"));
    succeed(
        bin()
            .args(["run", "--standing", "--seconds", "0.3", "--record"])
            .arg(&rec),
    );
    succeed(
        bin()
            .arg("view")
            .arg("--record")
            .arg(&rec)
            .arg("--compare")
            .arg(&rec)
            .arg("--out")
            .arg(&html),
    );
    let page = std::fs::read_to_string(&html).unwrap();
    let data = sim_harness::view::read_page(&page).unwrap();
    assert_eq!(data.tracks.len(), 2);
    std::fs::write(&rec, "{\"format\": \"something-else\"}").unwrap();
    let bad = bin()
        .arg("view")
        .arg("--record")
        .arg(&rec)
        .arg("--out")
        .arg(&html)
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("view.json"));
}
