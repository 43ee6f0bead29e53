//! The walking firmware (`firmware/walker`) on QEMU's lm3s6965evb, its UART0 on a Unix
//! socket whose other end is this test: 19 AX-12As on `servo_bus`'s virtual bus (factory
//! control tables, Protocol 1.0), every instruction packet recorded. The goal positions
//! the emulated Cortex-M3 puts on the wire must be, bit for bit, the ones the host
//! computes for the same genome; a corrupt genome must be refused before a byte is sent; a
//! servo error must bring a safe stop (the last goals again, then torque off).
//!
//! A closed-loop genome reads the bus IMU at ID 100 and both ankle loads before every net
//! update; the goals must be the host controller's for exactly the readings the peer
//! served, bit for bit.
//!
//! The goal rule is `servo_bus::startup::GoalLimits::goal` with the servos' factory angle
//! limits 0..=1023, restated below as an independent oracle.

use std::io::{Read, Write};
use std::os::unix::net::UnixListener;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::thread;
use std::time::Duration;

use controller::{
    BIOLOID_19, BIOLOID_JOINTS, BioloidController, Entrainment, Feedback, Genome, GyroSum, Joint,
    OSCILLATOR_INPUTS, SENSOR_INPUTS, Sensors, Steering,
};
use servo_bus::imu::{self, ImuReading};
use servo_bus::virtual_bus::{ControlTable, LinearPlant, VirtualBus};
use servo_bus::{Instant, StatusError, registers};
use test_support::wire::{BROADCAST, Sent, assert_safe_stop, gait, recorded, torque_offs_after};
use test_support::{run_with_timeout, workspace_root};

/// A servo that goes wrong mid-gait: from the `after`th goal packet on (the ramp's
/// included), servo `id` ...
#[derive(Clone, Copy, Debug)]
struct Fault {
    id: u8,
    after: usize,
    kind: FaultKind,
}

#[derive(Clone, Copy, Debug)]
enum FaultKind {
    /// ... answers with the Overload error bit.
    Overload,
    /// ... reads 66 °C, above the profile's 65 °C and below the servo's own 70 °C
    /// Temperature Limit, so no error bit: only the firmware's check can catch it.
    Hot,
}

impl FaultKind {
    fn apply(self, servo: &mut ControlTable) {
        match self {
            FaultKind::Overload => servo.set_hardware_error(StatusError::OVERLOAD),
            FaultKind::Hot => servo.set(&registers::PRESENT_TEMPERATURE, 66),
        }
    }
}

/// What the peer served to a sensor READ, in the order it was asked.
#[derive(Clone, Copy, Debug)]
enum Served {
    /// A sample of the IMU's data block.
    Imu(ImuReading),
    /// Present Load of a servo.
    Load { id: u8, raw: u16 },
    /// A goal SYNC_WRITE arrived.
    Goals,
}

/// The `k`th IMU sample the peer serves: a sample count that moves by 1 to 3 every read
/// (samples taken between reads), a gyro with a bias and a wobble, gravity on z plus a
/// wobble, and running gyro sums that grow with every count; deterministic.
fn imu_sample(k: u64) -> ImuReading {
    let w =
        |k: u64, c: u64| (((k.wrapping_mul(2_654_435_761) + c * 40_503) >> 8) % 601) as i16 - 300;
    let gyro = |n: u64, axis: usize| [41, -17, 9][axis] + w(n, axis as u64) / 10;
    let count = (0..=k).map(|n| 1 + n % 3).sum::<u64>();
    let sum = |axis: usize| (1..=count).map(|n| i64::from(gyro(n, axis))).sum::<i64>() as i32;
    ImuReading {
        gyro_sum: [sum(0), sum(1), sum(2)],
        sample_count: count as u16,
        gyro_raw: [0, 1, 2].map(|axis| gyro(count, axis)),
        accel_raw: [w(k, 3), w(k, 4), 16384 + w(k, 5)],
    }
}

/// The servos' side of the bus: `servo_bus`'s virtual AX-12As answer each instruction
/// packet from `link`, in time with the wall clock, and every packet is recorded, until
/// the firmware hangs up, with the `fault` if any. With `with_imu`, the bus IMU at ID 100
/// too: every READ of its data block gets a new [`imu_sample`], every READ of an ankle's
/// Present Load a new load, and each is logged with the goal packets in order.
fn serve_sensed(
    mut link: impl Read + Write,
    ids: &[u8],
    fault: Option<Fault>,
    with_imu: bool,
) -> (Vec<Sent>, Vec<Served>) {
    let mut vb: VirtualBus<LinearPlant<20>, 20> =
        VirtualBus::new(ids, LinearPlant::default()).expect("19 servo IDs");
    if with_imu {
        vb.add_imu(imu::DEFAULT_ID).expect("room for the IMU");
    }
    let mut served = Vec::new();
    let mut imu_reads = 0u64;
    let start = std::time::Instant::now();
    let mut sent = Vec::new();
    let mut goal_packets = 0usize;
    // Whole packets, split out to record them: FF FF ID LEN INSTR PARAMS… CHK.
    let mut rx: Vec<u8> = Vec::new();
    let mut buf = [0u8; 256];
    let mut out = [0u8; 512];
    loop {
        let n = match link.read(&mut buf) {
            Ok(0) | Err(_) => return (sent, served),
            Ok(n) => n,
        };
        rx.extend_from_slice(&buf[..n]);
        loop {
            while rx.len() >= 2 && rx[..2] != [0xFF, 0xFF] {
                rx.remove(0);
            }
            if rx.len() < 4 || rx.len() < 4 + usize::from(rx[3]) {
                break;
            }
            let packet: Vec<u8> = rx.drain(..4 + usize::from(rx[3])).collect();
            // The fault of this servo, once its time has come.
            if let Some(f) = fault.filter(|f| goal_packets >= f.after) {
                if let Some(servo) = vb.servo_mut(f.id) {
                    f.kind.apply(servo);
                }
            }
            let micros = u64::try_from(start.elapsed().as_micros()).unwrap_or(u64::MAX);
            vb.advance_to(Instant::from_micros(micros));
            let record = recorded(&packet, ids);
            if matches!(record, Some(Sent::Goals(_))) {
                goal_packets += 1;
                served.push(Served::Goals);
            }
            sent.extend(record);
            // READ (0x02): FF FF ID LEN 02 ADDRESS COUNT CHK.
            if with_imu && packet.len() == 8 && packet[4] == 0x02 {
                let (id, address) = (packet[2], packet[5]);
                if id == imu::DEFAULT_ID && address == imu::DATA_ADDRESS {
                    let r = imu_sample(imu_reads);
                    imu_reads += 1;
                    if let Some(t) = vb.servo_mut(id) {
                        t.set_imu_reading(&r);
                    }
                    served.push(Served::Imu(r));
                } else if address == registers::PRESENT_LOAD.address {
                    let raw = ((imu_reads * 37 + u64::from(id) * 500) % 2048) as u16;
                    if let Some(t) = vb.servo_mut(id) {
                        t.set(&registers::PRESENT_LOAD, raw);
                    }
                    served.push(Served::Load { id, raw });
                }
            }
            vb.receive(&packet);
            loop {
                let m = vb.transmit(&mut out);
                if m == 0 {
                    break;
                }
                if link.write_all(&out[..m]).is_err() {
                    return (sent, served);
                }
            }
        }
    }
}

/// `servo_bus::startup::GoalLimits` for a joint on a servo with angle limits
/// 0..=1023, and its `goal`: the nearest tick, clamped to the ticks nearest the
/// joint's limits (found by brute force).
fn goal_ticks(joint: &Joint, target_rad: f32) -> u16 {
    const RAD_PER_TICK: f32 = 300.0 / 1024.0 * core::f32::consts::PI / 180.0;
    let rad = |t: u16| (f32::from(t) - 512.0) * RAD_PER_TICK;
    let nearest_to = |limit: f32| {
        (0..=1023u16)
            .min_by(|&a, &b| (rad(a) - limit).abs().total_cmp(&(rad(b) - limit).abs()))
            .expect("ticks")
    };
    let (min, max) = (nearest_to(joint.min_rad), nearest_to(joint.max_rad));
    let (lo, hi) = (rad(min), rad(max));
    let r = if target_rad >= hi {
        hi
    } else if target_rad >= lo {
        target_rad
    } else {
        lo
    };
    let ticks = r / RAD_PER_TICK + 512.0;
    let nearest = if ticks.is_nan() || !(-0.5..1023.5).contains(&ticks) {
        min
    } else {
        (ticks.max(0.0) + 0.5) as u16
    };
    nearest.clamp(min, max)
}

fn host_goals(targets: &[f32; BIOLOID_JOINTS]) -> Vec<u16> {
    BIOLOID_19
        .joints
        .iter()
        .zip(targets)
        .map(|(j, &t)| goal_ticks(j, t))
        .collect()
}

fn build_firmware(features: &[&str]) -> PathBuf {
    build_firmware_with(features, None)
}

/// [`build_firmware`] with `genome` (a JSON file) embedded instead of the golden one, in
/// its own target directory `target/<name>`.
fn build_firmware_with(features: &[&str], genome: Option<(&Path, &str)>) -> PathBuf {
    let fw = workspace_root().join("firmware/walker");
    // Each feature set in its own target dir, so the two builds do not evict each other.
    let target = match (genome, features.is_empty()) {
        (Some((_, name)), _) => fw.join("target").join(name),
        (None, true) => fw.join("target"),
        (None, false) => fw.join("target/corrupt"),
    };
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut cmd = Command::new(&cargo);
    if let Some((path, _)) = genome {
        cmd.env("WALKER_GENOME", path);
    }
    cmd.args(["build", "--release", "--quiet", "--bin", "walker-lm3s6965"]);
    if !features.is_empty() {
        cmd.args(["--features", &features.join(",")]);
    }
    let build = run_with_timeout(
        cmd.current_dir(&fw)
            .env("CARGO_TARGET_DIR", &target)
            .env_remove("RUSTFLAGS"),
        Duration::from_secs(900),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert!(
        build.status.success(),
        "building the walker firmware failed (is the thumbv7m-none-eabi target installed?):\n{}",
        String::from_utf8_lossy(&build.stderr)
    );
    target.join("thumbv7m-none-eabi/release/walker-lm3s6965")
}

/// Runs `elf` in QEMU with UART0 on a Unix socket served by [`serve_sensed`], no IMU.
fn run_in_qemu(elf: &Path, fault: Option<Fault>, name: &str) -> (Output, Vec<Sent>) {
    let (out, sent, _) = run_in_qemu_sensed(elf, fault, name, false);
    (out, sent)
}

/// [`run_in_qemu`] with the peer [`serve_sensed`].
fn run_in_qemu_sensed(
    elf: &Path,
    fault: Option<Fault>,
    name: &str,
    with_imu: bool,
) -> (Output, Vec<Sent>, Vec<Served>) {
    let dir = std::env::temp_dir().join(format!("walker-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let sock = dir.join("uart0.sock");
    let _ = std::fs::remove_file(&sock);
    let listener = UnixListener::bind(&sock).expect("bind the UART socket");
    let ids: Vec<u8> = BIOLOID_19.joints.iter().map(|j| j.servo_id).collect();
    let peer = thread::spawn(move || {
        let (link, _) = listener.accept().expect("QEMU connects to the UART socket");
        serve_sensed(link, &ids, fault, with_imu)
    });
    let out = run_with_timeout(
        Command::new("qemu-system-arm")
            .args(["-cpu", "cortex-m3", "-machine", "lm3s6965evb", "-nographic"])
            .args(["-monitor", "none"])
            .args(["-semihosting-config", "enable=on,target=native"])
            .arg("-serial")
            .arg(format!("unix:{}", sock.display()))
            .arg("-kernel")
            .arg(elf),
        Duration::from_secs(120),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let (sent, served) = peer.join().expect("bus peer thread");
    let _ = std::fs::remove_dir_all(&dir);
    (out, sent, served)
}

fn golden_genome() -> Genome {
    let json =
        std::fs::read_to_string(workspace_root().join("controller/tests/golden/genome.json"))
            .expect("golden genome.json");
    Genome::from_json(&json).expect("golden genome parses")
}

#[test]
fn goals_on_the_wire_from_qemu_are_the_hosts_bit_for_bit() {
    let elf = build_firmware(&[]);
    let (out, sent) = run_in_qemu(&elf, None, "gait");
    let stdout = String::from_utf8_lossy(&out.stdout);
    print!("{stdout}");
    assert!(
        out.status.success(),
        "firmware failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("checked 19 servos"), "{stdout}");

    let g = golden_genome();
    let mut c = BioloidController::new(&g, &BIOLOID_19).expect("golden genome fits");
    let wire = gait(&sent);
    // Step 0, 120 net updates, then the safe stop's repeat of the last goals.
    assert_eq!(wire.len(), 122, "{stdout}");
    assert_eq!(wire[0], host_goals(c.targets()), "step 0 differs");
    for (n, goals) in wire[1..121].iter().enumerate() {
        assert_eq!(*goals, host_goals(c.step()), "net update {} differs", n + 1);
    }
    assert_eq!(
        wire[121], wire[120],
        "safe stop does not hold the last goals"
    );
    let last_goals = sent.iter().rposition(|s| matches!(s, Sent::Goals(_)));
    let offs = torque_offs_after(&sent, last_goals.expect("goals were sent"));
    assert_eq!(offs.first(), Some(&BROADCAST), "no torque off broadcast");
    assert_eq!(
        offs.len(),
        1 + BIOLOID_JOINTS,
        "torque off per servo missing"
    );
    println!("121 goal packets x 19 servos: Cortex-M3 (QEMU lm3s6965evb) == host, bit for bit");
}

/// The golden gait with every coupling weight, every entrainment weight and every
/// steering gate set (as controller/tests/feedback.rs builds them): a genome (format
/// version 4) that feels every input in its output neurons and in its oscillator, and
/// whose heading error scales every neuron's swing.
fn closed_loop_genome() -> Genome {
    let mut f = Feedback::NONE;
    for (j, row) in f.weights.iter_mut().enumerate() {
        for (k, w) in row.iter_mut().enumerate() {
            *w = ((j * SENSOR_INPUTS + k) as f32 * 0.37).sin() * 0.8;
        }
    }
    let mut e = Entrainment::NONE;
    for (i, row) in e.weights.iter_mut().enumerate() {
        for (k, w) in row.iter_mut().enumerate() {
            *w = ((i * OSCILLATOR_INPUTS + k) as f32 * 0.61 + 0.3).cos() * 0.2;
        }
    }
    let mut s = Steering::NONE;
    for (j, row) in s.gates.iter_mut().enumerate() {
        for (l, g) in row.iter_mut().enumerate() {
            *g = ((2 * j + l) as f32 * 0.83 + 0.1).sin() * 0.4;
        }
    }
    golden_genome()
        .with_feedback(f)
        .and_then(|g| g.with_entrainment(e))
        .and_then(|g| g.with_steering(s))
        .expect("a closed-loop genome")
}

/// Readings the supervisor averages for the gyro bias (`supervisor::sensing`).
const GYRO_BIAS_SAMPLES: usize = 32;

#[test]
fn a_closed_loop_genome_on_qemu_steps_with_the_served_readings_bit_for_bit() {
    let g = closed_loop_genome();
    let dir = std::env::temp_dir().join(format!("walker-closed-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let json = dir.join("closed-loop.json");
    std::fs::write(&json, g.to_json()).expect("write the genome");
    let elf = build_firmware_with(&[], Some((&json, "closed-loop")));
    let (out, sent, served) = run_in_qemu_sensed(&elf, None, "closed", true);
    let _ = std::fs::remove_dir_all(&dir);
    let stdout = String::from_utf8_lossy(&out.stdout);
    print!("{stdout}");
    assert!(out.status.success(), "firmware failed:\n{stdout}");
    assert!(
        stdout.contains("Finished after 120 net updates"),
        "{stdout}"
    );

    // The bias: the rounded mean (half away from zero, as sim-harness rounds its own) of
    // the samples served before any load was read, but the last, which is the first net
    // update's.
    let first_load = served
        .iter()
        .position(|s| matches!(s, Served::Load { .. }))
        .expect("loads were read");
    let mut calibration: Vec<ImuReading> = served[..first_load]
        .iter()
        .filter_map(|s| match s {
            Served::Imu(r) => Some(*r),
            _ => None,
        })
        .collect();
    assert!(
        matches!(served[first_load - 1], Served::Imu(_)),
        "{served:?}"
    );
    calibration.pop();
    assert_eq!(calibration.len(), GYRO_BIAS_SAMPLES, "{served:?}");
    let bias: [i16; 3] = core::array::from_fn(|k| {
        let sum: i64 = calibration.iter().map(|r| i64::from(r.gyro_raw[k])).sum();
        (sum as f64 / GYRO_BIAS_SAMPLES as f64).round() as i16
    });
    assert!(
        stdout.contains(&format!(
            "gyro bias {bias:?} from {GYRO_BIAS_SAMPLES} readings"
        )),
        "{stdout}"
    );

    // Each net update's readings: the last IMU sample and the last load of each ankle
    // (16 left, 15 right) served since the previous goal packet.
    // The gyro sums of each are the running sums' change since the sample before it
    // (the calibration's last at the first update): the samples taken in between.
    let mut readings = Vec::new();
    let (mut imu_now, mut left, mut right) = (None, None, None);
    let mut imu_before = *calibration.last().expect("calibrated");
    for s in &served[first_load - 1..] {
        match *s {
            Served::Imu(r) => {
                let sum = GyroSum::between(
                    r.gyro_sum,
                    r.sample_count,
                    imu_before.gyro_sum,
                    imu_before.sample_count,
                );
                imu_before = r;
                imu_now = Some((r, sum));
            }
            Served::Load { id: 16, raw } => left = Some(raw),
            Served::Load { id: 15, raw } => right = Some(raw),
            Served::Load { .. } => panic!("a load read of another servo: {s:?}"),
            Served::Goals => {
                if let (Some((r, sum)), Some(l), Some(rr)) =
                    (imu_now.take(), left.take(), right.take())
                {
                    readings.push(Sensors {
                        gyro_raw: r.gyro_raw,
                        accel_raw: r.accel_raw,
                        foot_load_raw: [l, rr],
                        heading_setpoint_cdeg: 0,
                        gyro_sum: sum,
                    });
                }
            }
        }
    }
    assert_eq!(readings.len(), 120, "one set of readings per net update");

    let mut c = BioloidController::new(&g, &BIOLOID_19).expect("the genome fits");
    c.set_gyro_bias_raw(bias);
    let wire = gait(&sent);
    assert_eq!(wire.len(), 122, "{stdout}");
    assert_eq!(wire[0], host_goals(c.targets()), "step 0 differs");
    let mut open = BioloidController::new(&golden_genome(), &BIOLOID_19).expect("fits");
    let mut differs = 0;
    for (n, (goals, s)) in wire[1..121].iter().zip(&readings).enumerate() {
        let host = host_goals(c.step_with(s));
        assert_eq!(*goals, host, "net update {} differs", n + 1);
        differs += usize::from(host != host_goals(open.step()));
    }
    assert!(differs > 100, "the readings changed only {differs} updates");
    assert_eq!(
        wire[121], wire[120],
        "safe stop does not hold the last goals"
    );
    println!(
        "closed loop: 121 goal packets x 19 servos from 120 served readings: Cortex-M3 == host"
    );
}

#[test]
fn corrupt_embedded_genome_is_refused_before_the_bus_is_touched() {
    let elf = build_firmware(&["corrupt-genome"]);
    let (out, sent) = run_in_qemu(&elf, None, "corrupt");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("embedded genome refused"), "{stdout}");
    assert!(
        sent.is_empty(),
        "packets sent despite the corrupt genome: {sent:?}"
    );
}

/// Runs the firmware with `fault` (from the 30th goal packet on) and checks that it
/// stops for `reason` within one sweep of the 19 servos, holds the last goals, then
/// turns torque off.
fn stops_safely_on(kind: FaultKind, reason: &str, name: &str) {
    let elf = build_firmware(&[]);
    // Servo 5 is read once per sweep of the 19 servos.
    let fault = Fault {
        id: 5,
        after: 30,
        kind,
    };
    let (out, sent) = run_in_qemu(&elf, Some(fault), name);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    assert!(stdout.contains(reason), "{stdout}");
    assert_safe_stop(&sent, 30 + 19 + 1);
}

#[test]
fn overload_on_a_servo_mid_gait_holds_then_torques_off() {
    stops_safely_on(FaultKind::Overload, "ServoError", "overload");
}

#[test]
fn a_servo_hotter_than_the_profile_mid_gait_holds_then_torques_off() {
    stops_safely_on(FaultKind::Hot, "OutOfRange", "hot");
}

/// A number field of a one-line JSON object, without a JSON parser.
fn json_number(line: &str, key: &str) -> Option<f64> {
    let at = line.find(&format!("\"{key}\":"))? + key.len() + 3;
    let rest = &line[at..];
    let end = rest.find([',', '}']).unwrap_or(rest.len());
    rest[..end].trim().parse().ok()
}

/// |distance on the MCU − distance in `sim-harness run`| allowed, m: `run` itself walks
/// 0.668–0.784 m (0.680 m at its default 1 s settle) when only its start moves by 1 to
/// 60 physics steps, and over the bus each goal lands up to a physics step early or late
/// (the same bound as `sim-harness/tests/serve_play.rs`).
const DISTANCE_TOLERANCE_M: f64 = 0.12;

/// The evolved walker on the emulated MCU against `sim-harness serve`, and the same
/// genome in `sim-harness run`, both 10 s of gait: both walk the whole 10 s, and the
/// distances agree within [`DISTANCE_TOLERANCE_M`]. Measured (firmware README): run 0.680
/// m; the MCU 0.643–0.761 m in 6 runs. QEMU's tty backend sets the pty to 115200 bit/s and
/// its PL011 does not change it, so `serve` is told `--baud 115200` (its servos would
/// otherwise ignore a line at another rate than their Baud Rate register).
#[test]
fn the_emulated_mcu_walks_the_virtual_robot_as_far_as_sim_harness_run() {
    let root = workspace_root();
    let walker = root.join("evolve/examples/walker-paper.json");
    let fw = root.join("firmware/walker");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let target = fw.join("target/walker-genome");
    let build = run_with_timeout(
        Command::new(&cargo)
            .args(["build", "--release", "--quiet", "--bin", "walker-lm3s6965"])
            .current_dir(&fw)
            .env("CARGO_TARGET_DIR", &target)
            .env("WALKER_GENOME", &walker)
            .env_remove("RUSTFLAGS"),
        Duration::from_secs(900),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert!(
        build.status.success(),
        "{}",
        String::from_utf8_lossy(&build.stderr)
    );
    let elf = target.join("thumbv7m-none-eabi/release/walker-lm3s6965");
    let build = run_with_timeout(
        Command::new(&cargo)
            .args([
                "build",
                "--quiet",
                "-p",
                "sim-harness",
                "--bin",
                "sim-harness",
            ])
            .current_dir(&root),
        Duration::from_secs(1800),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert!(
        build.status.success(),
        "{}",
        String::from_utf8_lossy(&build.stderr)
    );
    // Where that build put it: CARGO_TARGET_DIR (relative to the root, as cargo reads it)
    // if set, else the workspace's target/.
    let sim = std::env::var_os("CARGO_TARGET_DIR")
        .map_or_else(|| root.join("target"), |d| root.join(d))
        .join("debug/sim-harness");

    let seconds = "10";
    let run = run_with_timeout(
        Command::new(&sim)
            .args(["run", "--json", "--seconds", seconds, "--genome"])
            .arg(&walker),
        Duration::from_secs(300),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let run_out = String::from_utf8_lossy(&run.stdout).to_string();
    let run_m = json_number(&run_out, "distance_m").expect("run prints distance_m");

    let session = |attempt: usize| -> (String, String) {
        let dir =
            std::env::temp_dir().join(format!("walker-serve-{}-{attempt}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let link = dir.join("ax");
        let mut serve = Command::new(&sim)
            .args([
                "serve",
                "--json",
                "--seconds",
                seconds,
                "--baud",
                "115200",
                "--link",
            ])
            .arg(&link)
            .stdout(std::process::Stdio::piped())
            .spawn()
            .expect("start sim-harness serve");
        let mut stdout = serve.stdout.take().expect("serve stdout");
        let mut first = Vec::new();
        let mut byte = [0u8; 1];
        while stdout.read(&mut byte).map(|n| n == 1).unwrap_or(false) && byte[0] != b'\n' {
            first.push(byte[0]);
        }
        let pty = std::fs::canonicalize(&link).expect("serve links its pty");
        let mcu = run_with_timeout(
            Command::new("qemu-system-arm")
                .args(["-cpu", "cortex-m3", "-machine", "lm3s6965evb", "-nographic"])
                .args([
                    "-monitor",
                    "none",
                    "-semihosting-config",
                    "enable=on,target=native",
                ])
                .arg("-serial")
                .arg(&pty)
                .arg("-kernel")
                .arg(&elf),
            Duration::from_secs(120),
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let mut rest = String::new();
        let _ = stdout.read_to_string(&mut rest);
        let _ = serve.wait();
        let _ = std::fs::remove_dir_all(&dir);
        let mcu_log = String::from_utf8_lossy(&mcu.stdout);
        assert!(mcu.status.success(), "{mcu_log}");
        (
            rest.lines().last().unwrap_or("").to_string(),
            mcu_log.to_string(),
        )
    };
    // A host stall that keeps serve from reading the bus for a whole net period is a beat
    // of the gait missed, which says nothing about the firmware: such an attempt is
    // repeated, at most 3 times.
    let mut stalls = Vec::new();
    let (served, mcu_log) = loop {
        let (served, mcu_log) = session(stalls.len());
        let gap = json_number(&served, "longest_bus_gap_ms").unwrap_or_else(|| panic!("{served}"));
        if gap < 100.0 {
            break (served, mcu_log);
        }
        eprintln!("retrying: serve did not read the bus for {gap} ms");
        stalls.push(gap);
        assert!(stalls.len() < 3, "every attempt stalled: {stalls:?} ms");
    };
    let serve_m = json_number(&served, "distance_m").unwrap_or_else(|| panic!("{served}"));
    println!("{mcu_log}sim-harness run: {run_out}\nserve (QEMU MCU): {served}");
    assert!(
        run_out.contains("\"aborted\":null"),
        "the walker walks its 10 s in run: {run_out}"
    );
    assert!(
        served.contains("\"aborted\":null"),
        "and on the MCU: {served}"
    );
    assert!(
        (serve_m - run_m).abs() <= DISTANCE_TOLERANCE_M,
        "the MCU walked {serve_m:.3} m, sim-harness run {run_m:.3} m"
    );
}
