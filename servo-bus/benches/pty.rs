//! Full request/reply round trips over a pseudo-terminal against the emulator,
//! through the real serialport path. Return delay 0; the emulator still holds
//! each reply for its own wire time at 1 Mbps (60-140 µs here).

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use servo_bus::emulator::Emulator;
use servo_bus::serial::open_bus;
use servo_bus::{Config, Id, PositionTicks, registers};

fn run(c: &mut Criterion, group_name: &str, timed: bool) {
    let ids: Vec<u8> = (1..=19).collect();
    let mut emu = Emulator::with_ids(&ids).unwrap();
    emu.bus_mut().set_reply_timing(timed);
    let emu = emu.spawn();
    let config = Config {
        margin: Duration::from_millis(100),
        retries: 3,
        ..Config::default()
    };
    let mut bus = open_bus(emu.path_str(), config).unwrap();
    // Return delay 0, as users set it for speed (factory: 500 µs).
    bus.write_register(Id::BROADCAST, &registers::RETURN_DELAY_TIME, 0)
        .unwrap();
    bus.set_config(Config {
        return_delay: Duration::ZERO,
        ..*bus.config()
    });
    let one = Id::servo(1).unwrap();
    let mut group = c.benchmark_group(group_name);
    group.throughput(Throughput::Elements(1));
    group.bench_function("ping_round_trip", |b| {
        b.iter(|| bus.ping(black_box(one)).unwrap())
    });
    group.bench_function("read_present_state_round_trip", |b| {
        b.iter(|| black_box(bus.read_state(one).unwrap()))
    });
    let goals: Vec<(Id, PositionTicks)> = ids
        .iter()
        .map(|&i| (Id::servo(i).unwrap(), PositionTicks(500)))
        .collect();
    group.bench_function("sync_write_19_goals_then_read_1", |b| {
        b.iter(|| {
            bus.sync_write_goal_positions(black_box(&goals)).unwrap();
            black_box(bus.read_register(one, &registers::GOAL_POSITION).unwrap())
        })
    });
    group.finish();
    drop(bus);
    emu.stop();
}

/// Replies as soon as the emulator has them: the cost of the host side, pty included.
fn instant(c: &mut Criterion) {
    run(c, "pty_instant", false);
}

/// Replies held for their wire time at 1 Mbps (return delay 0), as on a real bus.
fn timed(c: &mut Criterion) {
    run(c, "pty_timed", true);
}

criterion_group!(benches, instant, timed);
criterion_main!(benches);
