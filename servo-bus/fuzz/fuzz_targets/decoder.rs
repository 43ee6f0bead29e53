//! Fuzz the streaming decoder and everything that parses what it returns.
//!
//! The first byte picks the chunk size, the rest is the byte stream. Checks:
//! no panic; every call makes progress; every packet handed out passes
//! `Packet::new_checked`; and the virtual bus survives the same bytes as
//! instructions.
#![no_main]

use libfuzzer_sys::fuzz_target;
use servo_bus::Decoder;
use servo_bus::instruction::InstructionRepr;
use servo_bus::packet::Packet;
use servo_bus::status::StatusRepr;
use servo_bus::virtual_bus::VirtualBus;

fuzz_target!(|data: &[u8]| {
    let Some((&chunk, stream)) = data.split_first() else {
        return;
    };
    let chunk = usize::from(chunk).max(1);
    let mut decoder = Decoder::new();
    let mut events = 0usize;
    for piece in stream.chunks(chunk) {
        let mut rest = piece;
        loop {
            let (used, event) = decoder.feed(rest);
            assert!(used <= rest.len());
            rest = &rest[used..];
            match event {
                None => {
                    assert!(rest.is_empty());
                    break;
                }
                Some(Ok(packet)) => {
                    let bytes = packet.as_bytes();
                    let checked =
                        Packet::new_checked(bytes).expect("decoder hands out valid frames");
                    let _ = StatusRepr::parse(&checked);
                    let _ = InstructionRepr::parse(&checked);
                }
                Some(Err(_)) => {}
            }
            events += 1;
            assert!(events <= 2 * stream.len() + 1, "decoder made no progress");
        }
    }

    let mut bus = VirtualBus::<_, 4>::with_linear_plant(&[0, 1, 2, 3]).unwrap();
    let mut sink = [0u8; 64];
    for piece in stream.chunks(chunk) {
        bus.receive(piece);
        while bus.transmit(&mut sink) > 0 {}
    }
});
