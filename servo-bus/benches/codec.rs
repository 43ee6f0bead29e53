//! Codec speed: encoding a 19-servo SYNC_WRITE and decoding a byte stream.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use servo_bus::Decoder;
use servo_bus::instruction::emit_sync_write;
use servo_bus::packet::{Id, MAX_PACKET_LEN};
use servo_bus::status::{StatusError, StatusRepr};

fn encode_sync_write(c: &mut Criterion) {
    let goals: Vec<(Id, [u8; 2])> = (1..=19)
        .map(|i| {
            (
                Id::servo(i).unwrap(),
                (300 + 20 * u16::from(i)).to_le_bytes(),
            )
        })
        .collect();
    let mut buf = [0u8; MAX_PACKET_LEN];
    let mut group = c.benchmark_group("encode");
    group.throughput(Throughput::Elements(1));
    group.bench_function("sync_write_19_goals", |b| {
        b.iter(|| {
            let n = emit_sync_write(
                &mut buf,
                30,
                2,
                black_box(&goals).iter().map(|(id, d)| (*id, d)),
            )
            .unwrap();
            assert_eq!(n, 65);
            black_box(&buf);
        })
    });
    group.finish();
}

fn decode_stream(c: &mut Criterion) {
    // 19-servo state reads: 8 data bytes per reply, 14 bytes on the wire.
    let mut stream = Vec::new();
    let mut frame = [0u8; MAX_PACKET_LEN];
    for k in 0..5000u32 {
        let id = Id::servo((k % 19 + 1) as u8).unwrap();
        let params = k.to_le_bytes();
        let p = [params[0], params[1], 0, 0, 0, 0, 120, 32];
        let n = StatusRepr {
            id,
            error: StatusError::empty(),
            params: &p,
        }
        .emit(&mut frame)
        .unwrap();
        stream.extend_from_slice(&frame[..n]);
    }
    let mut group = c.benchmark_group("decode");
    group.throughput(Throughput::Bytes(stream.len() as u64));
    group.bench_function("status_stream_64B_chunks", |b| {
        let mut decoder = Decoder::new();
        b.iter(|| {
            let mut count = 0usize;
            for chunk in black_box(&stream).chunks(64) {
                let mut rest = chunk;
                loop {
                    let (used, event) = decoder.feed(rest);
                    rest = &rest[used..];
                    match event {
                        None => break,
                        Some(_) => count += 1,
                    }
                }
            }
            assert_eq!(count, 5000);
        })
    });
    group.finish();
}

criterion_group!(benches, encode_sync_write, decode_stream);
criterion_main!(benches);
