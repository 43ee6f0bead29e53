//! The `servo-bus` binary against `servo-bus emulate`, over a real pty.
//! Every child process wait is bounded; a hang fails the test.

use std::process::{Command, Output, Stdio};
use std::thread;
use std::time::{Duration, Instant};

mod common;
use common::{BIN, Emulate};
use test_support::wait_with_timeout;

const LIMIT: Duration = Duration::from_secs(20);

/// Runs the CLI to completion, killing it if it runs past `LIMIT`.
fn cli(port: &str, args: &[&str]) -> Output {
    let child = Command::new(BIN)
        .args(["--port", port, "--timeout-ms", "150"])
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_with_timeout(child, LIMIT).unwrap_or_else(|e| panic!("servo-bus {args:?} hung: {e}"))
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn scan_19_sync_write_19_then_read_back() {
    let emu = Emulate::start(&["--ids", "1-19"], LIMIT);
    let out = cli(&emu.path, &["--json", "scan", "--ids", "0-30"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let found: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    let ids: Vec<u64> = found
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["id"].as_u64().unwrap())
        .collect();
    assert_eq!(ids, (1..=19).collect::<Vec<u64>>());
    assert!(found.as_array().unwrap().iter().all(|s| s["model"] == 12));

    let pairs: Vec<String> = (1..=19).map(|i| format!("{i}={}", 200 + 30 * i)).collect();
    let mut args = vec!["sync-write", "goal_position"];
    args.extend(pairs.iter().map(String::as_str));
    let out = cli(&emu.path, &args);
    assert!(out.status.success(), "{}", stderr(&out));
    for i in 1..=19u32 {
        let out = cli(
            &emu.path,
            &["--json", "read", &i.to_string(), "goal_position"],
        );
        assert!(out.status.success(), "{}", stderr(&out));
        let v: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
        assert_eq!(v["value"], 200 + 30 * i, "servo {i}");
    }
}

#[test]
fn commands_and_exit_codes() {
    let emu = Emulate::start(&["--ids", "1-3", "--silent", "2"], LIMIT);
    let out = cli(&emu.path, &["ping", "1"]);
    assert!(out.status.success());
    assert_eq!(stdout(&out).trim(), "servo 1 answered");

    let out = cli(&emu.path, &["ping", "2"]);
    assert_eq!(out.status.code(), Some(3), "silent servo: no reply");
    assert!(
        stderr(&out).contains("no reply from servo 2"),
        "{}",
        stderr(&out)
    );

    let out = cli(&emu.path, &["write", "1", "present_position", "3"]);
    assert_eq!(out.status.code(), Some(7));
    assert!(stderr(&out).contains("read only"));

    let out = cli(&emu.path, &["write", "1", "cw_angle_limit", "300"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let out = cli(&emu.path, &["move", "1", "-100"]);
    assert_eq!(out.status.code(), Some(4), "goal below the CW angle limit");
    assert!(stderr(&out).contains("angle limit"), "{}", stderr(&out));

    let out = cli(&emu.path, &["move", "3", "200"]);
    assert_eq!(out.status.code(), Some(7), "outside the servo's range");

    let out = cli(&emu.path, &["--json", "move", "3", "-45"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert_eq!(v["goal_position"], 358);

    let out = cli(&emu.path, &["torque", "all", "off"]);
    assert!(out.status.success());
    let out = cli(&emu.path, &["--json", "read", "3", "torque_enable"]);
    assert!(stdout(&out).contains("\"value\":0"), "{}", stdout(&out));

    let out = cli(
        &emu.path,
        &[
            "--json",
            "monitor",
            "--ids",
            "1-3",
            "--count",
            "2",
            "--interval-ms",
            "1",
        ],
    );
    assert!(out.status.success());
    let lines: Vec<serde_json::Value> = stdout(&out)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    assert_eq!(
        lines[1]["servos"][0]["voltage"].as_f64().unwrap().round(),
        12.0
    );
    assert!(
        lines[1]["servos"][1]["error"]
            .as_str()
            .unwrap()
            .contains("no reply")
    );

    let out = cli(&emu.path, &["read", "1", "no_such_register"]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn missing_port_is_explained() {
    let out = cli("/dev/this-port-does-not-exist", &["ping", "1"]);
    assert_eq!(out.status.code(), Some(5));
    assert!(stderr(&out).contains("no such port"), "{}", stderr(&out));
}

#[test]
fn faults_give_errors_and_never_hang() {
    let emu = Emulate::start(&["--ids", "1", "--corrupt", "1", "--seed", "3"], LIMIT);
    for _ in 0..3 {
        let out = cli(&emu.path, &["--retries", "0", "read", "1", "model_number"]);
        let code = out.status.code();
        assert!(
            matches!(code, Some(3 | 4 | 6)),
            "{code:?}: {}",
            stderr(&out)
        );
    }
    let emu = Emulate::start(&["--ids", "1", "--drop-bytes", "1", "--seed", "4"], LIMIT);
    let out = cli(&emu.path, &["--retries", "2", "ping", "1"]);
    assert!(
        matches!(out.status.code(), Some(3 | 4 | 6)),
        "{}",
        stderr(&out)
    );
    // A lossy link still works with retries.
    let emu = Emulate::start(
        &["--ids", "1", "--drop-replies", "0.3", "--seed", "5"],
        LIMIT,
    );
    for _ in 0..5 {
        let out = cli(&emu.path, &["--retries", "10", "read", "1", "model_number"]);
        assert!(out.status.success(), "{}", stderr(&out));
    }
}

#[test]
fn link_symlink_is_made_and_removed_on_interrupt() {
    let link = std::env::temp_dir().join(format!("servo-bus-test-link-{}", std::process::id()));
    let mut emu = Emulate::start(&["--ids", "5", "--link", link.to_str().unwrap()], LIMIT);
    assert_eq!(
        std::fs::read_link(&link).unwrap().to_str().unwrap(),
        emu.path
    );
    let out = cli(link.to_str().unwrap(), &["ping", "5"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let killed = Command::new("kill")
        .args(["-INT", &emu.child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let start = Instant::now();
    while emu.child.try_wait().unwrap().is_none() {
        assert!(start.elapsed() < LIMIT, "emulate ignored SIGINT");
        thread::sleep(Duration::from_millis(5));
    }
    assert!(std::fs::symlink_metadata(&link).is_err(), "symlink removed");
}

#[test]
fn scan_across_baud_rates() {
    let emu = Emulate::start(&["--ids", "1-2", "--baud", "57600"], LIMIT);
    let out = cli(
        &emu.path,
        &["--json", "scan", "--ids", "0-4", "--bauds", "1000000,57600"],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let found: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    let got: Vec<(u64, u64)> = found
        .as_array()
        .unwrap()
        .iter()
        .map(|s| (s["baud"].as_u64().unwrap(), s["id"].as_u64().unwrap()))
        .collect();
    assert_eq!(got, [(57600, 1), (57600, 2)]);
}
