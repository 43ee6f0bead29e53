//! The library against the emulator over a real pseudo-terminal, through the
//! real `serialport` path. Every wait is bounded by the bus's own timeouts.

use std::time::Duration;

use servo_bus::emulator::Emulator;
use servo_bus::registers;
use servo_bus::serial::{SerialBus, open_bus};
use servo_bus::virtual_bus::Faults;
use servo_bus::{Config, Error, Id, PositionTicks, StatusError};

fn id(raw: u8) -> Id {
    Id::servo(raw).unwrap()
}

fn ids_1_to_19() -> Vec<u8> {
    (1..=19).collect()
}

fn config() -> Config {
    // Generous: on a loaded machine a thread can stall for tens of ms, and a
    // late reply is not what these tests are about.
    Config {
        margin: Duration::from_millis(150),
        ..Config::default()
    }
}

fn connect(path: &str, config: Config) -> SerialBus {
    open_bus(path, config).expect("open the emulator's pty")
}

#[test]
fn scan_19_then_sync_write_19_and_read_back() {
    let emu = Emulator::with_ids(&ids_1_to_19()).unwrap().spawn();
    let mut bus = connect(emu.path_str(), config());
    let mut found = Vec::new();
    let n = bus.scan((0..=25).map(id), |i| found.push(i.raw())).unwrap();
    assert_eq!(n, 19);
    assert_eq!(found, ids_1_to_19());

    let goals: Vec<(Id, PositionTicks)> = (1..=19)
        .map(|i| (id(i), PositionTicks(100 + 40 * u16::from(i))))
        .collect();
    bus.sync_write_goal_positions(&goals).unwrap();
    for &(i, goal) in &goals {
        assert_eq!(
            bus.read_register(i, &registers::GOAL_POSITION).unwrap(),
            goal.0,
            "servo {i}"
        );
    }
    let state = bus.read_state(id(3)).unwrap();
    assert_eq!(state.voltage.volts(), 12.0);
    emu.stop();
}

#[test]
fn silent_servo_times_out_and_the_rest_still_answer() {
    let mut emu = Emulator::with_ids(&ids_1_to_19()).unwrap();
    emu.bus_mut().set_silent(7, true);
    let emu = emu.spawn();
    let mut bus = connect(
        emu.path_str(),
        Config {
            retries: 1,
            ..config()
        },
    );
    assert!(matches!(bus.ping(id(7)), Err(Error::Timeout { id }) if id.raw() == 7));
    let mut results = Vec::new();
    bus.read_states(&[id(6), id(7), id(8)], |i, r| {
        results.push((i.raw(), r.is_ok()))
    })
    .unwrap();
    assert_eq!(results, [(6, true), (7, false), (8, true)]);
}

#[test]
fn corrupted_and_dropped_bytes_give_errors_never_hang() {
    let mut emu = Emulator::with_ids(&[1]).unwrap();
    emu.bus_mut().set_faults(Faults {
        seed: 11,
        corrupt_byte: 1.0,
        ..Faults::default()
    });
    let emu = emu.spawn();
    let mut bus = connect(emu.path_str(), config());
    for _ in 0..10 {
        let e = bus
            .read_register(id(1), &registers::MODEL_NUMBER)
            .unwrap_err();
        // One flipped bit: a checksum failure, a different ID or error byte,
        // a LENGTH that leaves the frame incomplete (timeout), or a lost header.
        assert!(
            matches!(
                e,
                Error::Corrupt(_)
                    | Error::WrongId { .. }
                    | Error::Servo { .. }
                    | Error::Timeout { .. }
                    | Error::Malformed { .. }
            ),
            "{e:?}"
        );
    }
    drop(bus);
    drop(emu);

    let mut emu = Emulator::with_ids(&[1]).unwrap();
    emu.bus_mut().set_faults(Faults {
        seed: 12,
        drop_byte: 1.0,
        ..Faults::default()
    });
    let emu = emu.spawn();
    let mut bus = connect(emu.path_str(), config());
    for _ in 0..5 {
        assert!(bus.ping(id(1)).is_err());
    }
}

#[test]
fn retries_ride_out_dropped_replies() {
    let mut emu = Emulator::with_ids(&[1, 2]).unwrap();
    emu.bus_mut().set_faults(Faults {
        seed: 5,
        drop_reply: 0.3,
        ..Faults::default()
    });
    let emu = emu.spawn();
    let mut bus = connect(
        emu.path_str(),
        Config {
            retries: 10,
            ..config()
        },
    );
    for i in 0..30u16 {
        bus.write_register(id(1), &registers::GOAL_POSITION, 500 + i)
            .unwrap();
        assert_eq!(
            bus.read_register(id(1), &registers::GOAL_POSITION).unwrap(),
            500 + i
        );
    }
}

#[test]
fn servo_error_bits_over_the_pty() {
    let emu = Emulator::with_ids(&[1]).unwrap().spawn();
    let mut bus = connect(emu.path_str(), config());
    bus.write_register(id(1), &registers::CW_ANGLE_LIMIT, 200)
        .unwrap();
    let r = bus.write_register(id(1), &registers::GOAL_POSITION, 100);
    assert!(
        matches!(
            r,
            Err(Error::Servo {
                error: StatusError::ANGLE_LIMIT,
                ..
            })
        ),
        "{r:?}"
    );
}

#[test]
fn echo_adapter() {
    let mut emu = Emulator::with_ids(&[4]).unwrap();
    emu.bus_mut().set_echo(true);
    let emu = emu.spawn();
    let mut bus = connect(
        emu.path_str(),
        Config {
            echo: true,
            ..config()
        },
    );
    bus.write_register(id(4), &registers::GOAL_POSITION, 321)
        .unwrap();
    assert_eq!(
        bus.read_register(id(4), &registers::GOAL_POSITION).unwrap(),
        321
    );
}

#[test]
fn clients_can_reconnect() {
    let emu = Emulator::with_ids(&[1]).unwrap().spawn();
    for _ in 0..3 {
        let mut bus = connect(emu.path_str(), config());
        bus.ping(id(1)).unwrap();
    }
}

#[test]
fn emulator_stop_turns_into_io_error_or_timeout() {
    let emu = Emulator::with_ids(&[1]).unwrap().spawn();
    let path = emu.path_str().to_owned();
    let mut bus = connect(&path, config());
    bus.ping(id(1)).unwrap();
    emu.stop();
    // The master is closed: the link fails rather than hanging.
    let r = bus.ping(id(1));
    assert!(
        matches!(r, Err(Error::Io(_)) | Err(Error::Timeout { .. })),
        "{r:?}"
    );
}

#[test]
fn scan_over_baud_rates_finds_servos_at_their_rate() {
    let mut emu = Emulator::with_ids(&[1, 2, 3]).unwrap();
    emu.set_servo_baud(57_600);
    let emu = emu.spawn();
    let mut bus = connect(emu.path_str(), config());
    let mut found = Vec::new();
    let n = bus
        .scan_bauds(&[1_000_000, 57_600], (0..=5).map(id), |baud, i| {
            found.push((baud, i.raw()))
        })
        .unwrap();
    assert_eq!(n, 3);
    assert_eq!(found, [(57_600, 1), (57_600, 2), (57_600, 3)]);
}
