//! Full request/reply round trips over a pseudo-terminal against the emulator,
//! through the real serialport path: what the host side costs per transaction.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use servo_bus::emulator::Emulator;
use servo_bus::serial::open_bus;
use servo_bus::{Config, Id, PositionTicks, registers};

fn round_trips(c: &mut Criterion) {
    let ids: Vec<u8> = (1..=19).collect();
    let emu = Emulator::with_ids(&ids).unwrap().spawn();
    let mut bus = open_bus(
        emu.path_str(),
        Config {
            margin: Duration::from_millis(100),
            retries: 3,
            ..Config::default()
        },
    )
    .unwrap();
    let one = Id::servo(1).unwrap();
    let mut group = c.benchmark_group("pty");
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

criterion_group!(benches, round_trips);
criterion_main!(benches);
