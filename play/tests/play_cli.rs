//! The `play` binary end to end against `servo-bus`'s emulator (in this process, on
//! a real pty). Every child process wait is bounded; no assertion depends on
//! wall-clock timing.

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};
use std::sync::mpsc;
use std::thread;
use std::time::Duration;

use controller::{BIOLOID_19, BioloidController, Genome};
use servo_bus::emulator::{Emulator, EmulatorHandle};
use servo_bus::startup::GoalLimits;
use servo_bus::{Config, Id, PositionTicks, registers};
use test_support::wait_with_timeout;

/// The `play` binary of this build.
const BIN: &str = env!("CARGO_BIN_EXE_play");

const LIMIT: Duration = Duration::from_secs(60);
const GOLDEN: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../controller/tests/golden/genome.json"
);

fn spawn(port: &str, args: &[&str]) -> Child {
    Command::new(BIN)
        .args(["--port", port, "--timeout-ms", "150"])
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits for the child, killing it if it runs past `LIMIT`.
fn finish(child: Child, what: &str) -> Output {
    wait_with_timeout(child, LIMIT).unwrap_or_else(|e| panic!("play {what} hung: {e}"))
}

/// Servos 1-19 on a pty, those in `silent` never answering.
fn emulate(silent: &[u8]) -> EmulatorHandle {
    let ids: Vec<u8> = (1..=19).collect();
    let mut emu = Emulator::with_ids(&ids).expect("a pty");
    for &id in silent {
        assert!(emu.bus_mut().set_silent(id, true));
    }
    emu.spawn()
}

fn cli(port: &str, args: &[&str]) -> Output {
    finish(spawn(port, args), &format!("{args:?}"))
}

/// A 1 s walk of `genome` at twice real time after a 0.2 s hold, reported as JSON, with
/// the flags `extra`.
fn short_walk(port: &str, genome: &str, extra: &[&str]) -> Output {
    let mut args = vec![
        "--json",
        "--genome",
        genome,
        "--seconds",
        "1",
        "--speedup",
        "2",
        "--hold-s",
        "0.2",
    ];
    args.extend_from_slice(extra);
    cli(port, &args)
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("play-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// A register of servo `id`, read through the library on its own connection.
fn read(port: &str, id: u8, register: &str) -> u64 {
    let config = Config {
        margin: Duration::from_millis(150),
        ..Config::default()
    };
    let mut bus = servo_bus::serial::open_bus(port, config).expect("open the pty");
    let reg = registers::by_name(register).expect("a register name");
    let id = Id::servo(id).unwrap();
    u64::from(bus.read_register(id, reg).expect("the servo answers"))
}

#[test]
fn plays_the_golden_genome_then_leaves_the_last_goals_and_torque_off() {
    let emu = emulate(&[]);
    let csv = scratch("log.csv");
    let csv_arg = csv.to_str().unwrap();
    let out = short_walk(
        emu.path_str(),
        GOLDEN,
        &["--monitor-hz", "10", "--csv", csv_arg],
    );
    assert!(out.status.success(), "{}\n{}", stdout(&out), stderr(&out));
    let v: serde_json::Value = serde_json::from_str(stdout(&out).trim()).unwrap();
    assert_eq!(v["reason"], "finished");
    assert_eq!(v["exit"], 0);
    assert_eq!(v["net_updates"], 10);
    assert_eq!(v["goal_writes"], 11);
    assert_eq!(v["timing"]["slots"], 11);
    for key in ["p50_us", "p99_us", "max_us"] {
        assert!(v["timing"][key].is_u64(), "{key}");
    }

    // The last goals on the servos are net update 10's targets, converted
    // independently of the player.
    let genome = Genome::from_file_bytes(&std::fs::read(GOLDEN).unwrap()).unwrap();
    let mut c = BioloidController::new(&genome, &BIOLOID_19).unwrap();
    for _ in 0..10 {
        c.step();
    }
    for (joint, &t) in BIOLOID_19.joints.iter().zip(c.targets()) {
        let id = Id::servo(joint.servo_id).unwrap();
        let limits = GoalLimits::from_radians(id, joint.min_rad, joint.max_rad).unwrap();
        let nearest = PositionTicks::from_radians(t).unwrap();
        let expected = limits.clamp(nearest).0;
        assert_eq!(
            read(emu.path_str(), joint.servo_id, "goal_position"),
            u64::from(expected),
            "{}",
            joint.name
        );
        assert_eq!(read(emu.path_str(), joint.servo_id, "torque_enable"), 0);
    }
    // The profile was applied: 100 µs return delay, written once.
    assert_eq!(read(emu.path_str(), 3, "return_delay_time"), 50);

    let log = std::fs::read_to_string(&csv).unwrap();
    let mut lines = log.lines();
    assert_eq!(lines.next(), Some(play::CSV_HEADER));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert!(rows.len() >= 19, "{} rows", rows.len());
    assert!(rows.iter().all(|r| r.len() == 11));
    for id in 1..=19 {
        assert!(
            rows.iter().any(|r| r[2] == id.to_string()),
            "servo {id} never read"
        );
    }
    assert!(!scratch("log.csv.part").exists());
}

#[test]
fn start_up_failures_have_their_exit_codes() {
    let emu = emulate(&[19]);
    let out = cli(emu.path_str(), &["--genome", GOLDEN, "--seconds", "1"]);
    assert_eq!(out.status.code(), Some(3), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("servo 19 does not answer"),
        "{}",
        stderr(&out)
    );
    assert_eq!(
        read(emu.path_str(), 1, "torque_enable"),
        0,
        "nothing was moved"
    );

    // A genome for another layout: refused before the port is opened.
    let mut other = BIOLOID_19;
    other.joints[0].max_rad = 2.0;
    let genome = Genome::standing();
    let moved = Genome::new(*genome.genes(), other.fingerprint(), genome.backend(), 10.0).unwrap();
    let file = scratch("other.json");
    std::fs::write(&file, moved.to_json()).unwrap();
    let out = cli(
        "/dev/null-no-such-port",
        &["--genome", file.to_str().unwrap()],
    );
    assert_eq!(out.status.code(), Some(8), "{}", stderr(&out));
    assert!(stderr(&out).contains("layout"), "{}", stderr(&out));

    let out = cli(emu.path_str(), &["--genome", GOLDEN, "--punch", "3"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("punch"), "{}", stderr(&out));

    let profile = scratch("bad.toml");
    std::fs::write(&profile, "compliance_slop = 64\n").unwrap();
    let out = cli(
        emu.path_str(),
        &["--genome", GOLDEN, "--profile", profile.to_str().unwrap()],
    );
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("compliance_slop"), "{}", stderr(&out));
}

#[test]
fn ctrl_c_stops_safely_with_exit_130() {
    let emu = emulate(&[]);
    let mut child = spawn(emu.path_str(), &["--genome", GOLDEN, "--hold-s", "0.1"]);
    let pid = child.id().to_string();
    let pipe = child.stderr.take().unwrap();
    let (tx, rx) = mpsc::channel();
    let reader = thread::spawn(move || {
        let mut all = String::new();
        for line in BufReader::new(pipe).lines().map_while(Result::ok) {
            if line.starts_with("running") {
                let _ = tx.send(());
            }
            all.push_str(&line);
            all.push('\n');
        }
        all
    });
    rx.recv_timeout(LIMIT).expect("play reached the gait");
    let sent = Command::new("kill").args(["-INT", &pid]).status().unwrap();
    assert!(sent.success());
    let out = finish(child, "play");
    let text = reader.join().unwrap();
    assert_eq!(out.status.code(), Some(130), "{text}");
    assert!(text.contains("stopping (interrupted)"), "{text}");
    for id in [1, 10, 19] {
        assert_eq!(read(emu.path_str(), id, "torque_enable"), 0);
    }
}

/// A closed-loop genome: the golden genome with some coupling weights.
fn closed_loop_genome() -> PathBuf {
    let genome = Genome::from_file_bytes(&std::fs::read(GOLDEN).unwrap()).unwrap();
    let mut fb = controller::Feedback::NONE;
    fb.weights[3][7] = 0.05;
    fb.weights[5][1] = -0.02;
    let g = genome.with_feedback(fb).unwrap();
    let path = scratch("closed.json");
    std::fs::write(&path, g.to_json()).unwrap();
    path
}

/// The emulator's servos, and a bus IMU whose sample counter runs (a stuck counter is a
/// dead IMU to the supervisor) with fixed rates and accelerations.
struct ImuPlant {
    servos: servo_bus::virtual_bus::LinearPlant<{ servo_bus::emulator::CAPACITY }>,
    count: u16,
}

impl servo_bus::virtual_bus::ServoPlant for ImuPlant {
    fn advance(&mut self, tables: &mut [servo_bus::virtual_bus::ControlTable], dt: Duration) {
        self.servos.advance(tables, dt);
        self.count = self.count.wrapping_add(1);
        let reading = servo_bus::imu::ImuReading {
            // Every sample reads (12, -34, 56), so the running sums grow by that per count
            // (the test ends long before the count wraps).
            gyro_sum: [12, -34, 56].map(|g| i32::from(self.count) * g),
            sample_count: self.count,
            gyro_raw: [12, -34, 56],
            accel_raw: [-100, 200, 16300],
        };
        for t in tables.iter_mut() {
            t.set_imu_reading(&reading);
        }
    }
}

#[test]
fn a_closed_loop_walk_logs_its_sensor_readings_per_net_update() {
    let ids: Vec<u8> = (1..=19).collect();
    let plant = ImuPlant {
        servos: Default::default(),
        count: 0,
    };
    let mut bus = servo_bus::virtual_bus::VirtualBus::new(&ids, plant).unwrap();
    bus.add_imu(servo_bus::imu::DEFAULT_ID).unwrap();
    let emu = Emulator::open(bus).expect("a pty").spawn();
    let genome = closed_loop_genome();
    let log = scratch("sensors.csv");
    let out = short_walk(
        emu.path_str(),
        genome.to_str().unwrap(),
        &[
            "--heading-deg",
            "12.5",
            "--sensors-csv",
            log.to_str().unwrap(),
        ],
    );
    assert!(out.status.success(), "{}\n{}", stdout(&out), stderr(&out));
    let v: serde_json::Value = serde_json::from_str(stdout(&out).trim()).unwrap();
    let updates = v["net_updates"].as_u64().unwrap();
    assert_eq!(updates, 10);
    let text = std::fs::read_to_string(&log).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(play::SENSORS_CSV_HEADER));
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect();
    assert_eq!(rows.len() as u64, updates, "{text}");
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r.len(), 17, "{r:?}");
        assert_eq!(r[0], (k + 1).to_string());
        // The device's registers, as the controller gets them; the heading in cdeg.
        assert_eq!(&r[2..8], ["12", "-34", "56", "-100", "200", "16300"]);
        assert_eq!(r[10], "1250");
        // The samples since the last update, every one of them (12, -34, 56).
        let samples: i32 = r[14].parse().unwrap();
        assert!(samples > 0, "{r:?}");
        for (k, g) in [12, -34, 56].into_iter().enumerate() {
            assert_eq!(r[11 + k].parse::<i32>().unwrap(), g * samples, "{r:?}");
        }
        assert!(r[15].parse::<u64>().unwrap() > 0, "{r:?}");
        assert_eq!(r[16], "0");
    }
    assert!(!scratch("sensors.csv.part").exists());

    // An open-loop genome has no sensors to log: a usage error, before the bus and
    // before any log file is begun.
    let plain = scratch("refused.csv");
    let out = cli(
        emu.path_str(),
        &[
            "--genome",
            GOLDEN,
            "--sensors-csv",
            log.to_str().unwrap(),
            "--csv",
            plain.to_str().unwrap(),
        ],
    );
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("--sensors-csv"), "{}", stderr(&out));
    assert!(!scratch("refused.csv.part").exists());
    assert!(!plain.exists());
}
