//! Property tests: emit → parse round trips for every packet kind, and the
//! streaming decoder against random chunking and garbage.

use proptest::collection::vec;
use proptest::prelude::*;
use servo_bus::Decoder;
use servo_bus::instruction::{BulkRead, Instruction, InstructionRepr, SyncWrite};
use servo_bus::packet::{Id, MAX_PACKET_LEN, Packet};
use servo_bus::status::{StatusError, StatusRepr};

fn any_id() -> impl Strategy<Value = Id> {
    (0u8..=254).prop_map(|raw| Id::new(raw).unwrap())
}

/// Owned parameters for one instruction, so the strategy can hand out data
/// the borrowed `Instruction` points into.
#[derive(Clone, Debug)]
enum Owned {
    Ping,
    Read(u8, u8),
    Write(u8, Vec<u8>),
    RegWrite(u8, Vec<u8>),
    Action,
    Reset,
    SyncWrite(u8, u8, Vec<u8>),
    BulkRead(Vec<u8>),
    Unknown(u8, Vec<u8>),
}

impl Owned {
    fn instruction(&self) -> Instruction<'_> {
        match self {
            Owned::Ping => Instruction::Ping,
            Owned::Read(address, count) => Instruction::Read {
                address: *address,
                count: *count,
            },
            Owned::Write(address, data) => Instruction::Write {
                address: *address,
                data,
            },
            Owned::RegWrite(address, data) => Instruction::RegWrite {
                address: *address,
                data,
            },
            Owned::Action => Instruction::Action,
            Owned::Reset => Instruction::Reset,
            Owned::SyncWrite(address, len, blocks) => {
                Instruction::SyncWrite(SyncWrite::new(*address, *len, blocks).unwrap())
            }
            Owned::BulkRead(entries) => Instruction::BulkRead(BulkRead::new(entries).unwrap()),
            Owned::Unknown(code, params) => Instruction::Unknown {
                code: *code,
                params,
            },
        }
    }

    fn broadcast_only(&self) -> bool {
        matches!(self, Owned::SyncWrite(..) | Owned::BulkRead(..))
    }
}

fn any_instruction() -> impl Strategy<Value = Owned> {
    let known = [0x01u8, 0x02, 0x03, 0x04, 0x05, 0x06, 0x83, 0x92];
    prop_oneof![
        Just(Owned::Ping),
        (any::<u8>(), any::<u8>()).prop_map(|(a, c)| Owned::Read(a, c)),
        (any::<u8>(), vec(any::<u8>(), 1..=252)).prop_map(|(a, d)| Owned::Write(a, d)),
        (any::<u8>(), vec(any::<u8>(), 1..=252)).prop_map(|(a, d)| Owned::RegWrite(a, d)),
        Just(Owned::Action),
        Just(Owned::Reset),
        (any::<u8>(), 1u8..=8, 0usize..=25).prop_flat_map(|(a, l, n)| {
            vec(any::<u8>(), n * (usize::from(l) + 1)).prop_map(move |b| Owned::SyncWrite(a, l, b))
        }),
        (0usize..=40).prop_flat_map(|n| vec(any::<u8>(), 3 * n).prop_map(Owned::BulkRead)),
        (
            any::<u8>().prop_filter("unknown code", move |c| !known.contains(c)),
            vec(any::<u8>(), 0..=253)
        )
            .prop_map(|(c, p)| Owned::Unknown(c, p)),
    ]
}

fn any_status() -> impl Strategy<Value = (Id, u8, Vec<u8>)> {
    (any_id(), any::<u8>(), vec(any::<u8>(), 0..=253))
}

proptest! {
    #[test]
    fn instruction_round_trip(id in any_id(), owned in any_instruction()) {
        let id = if owned.broadcast_only() { Id::BROADCAST } else { id };
        let repr = InstructionRepr { id, instruction: owned.instruction() };
        let mut buf = [0u8; MAX_PACKET_LEN];
        let n = repr.emit(&mut buf).unwrap();
        prop_assert_eq!(n, repr.buffer_len());
        let packet = Packet::new_checked(&buf[..n]).unwrap();
        prop_assert_eq!(InstructionRepr::parse(&packet).unwrap(), repr);
    }

    #[test]
    fn status_round_trip((id, error, params) in any_status()) {
        let repr = StatusRepr { id, error: StatusError::from_bits(error), params: &params };
        let mut buf = [0u8; MAX_PACKET_LEN];
        let n = repr.emit(&mut buf).unwrap();
        prop_assert_eq!(n, repr.buffer_len());
        let packet = Packet::new_checked(&buf[..n]).unwrap();
        prop_assert_eq!(StatusRepr::parse(&packet).unwrap(), repr);
    }

    /// Valid packets with garbage between them, cut into random chunks: the
    /// decoder finds every packet, in order, and nothing else. The garbage
    /// never holds two `FF` in a row, so it cannot start a false header.
    #[test]
    fn decoder_recovers_every_packet(
        packets in vec(any_status(), 1..12),
        garbage in vec(vec(any::<u8>(), 0..20), 12),
        cuts in vec(1usize..40, 1..200),
    ) {
        let mut stream = Vec::new();
        let mut expected = Vec::new();
        for (i, (id, error, params)) in packets.iter().enumerate() {
            let mut last = 0u8;
            for &g in &garbage[i] {
                // Break up FF FF pairs; also keep a trailing FF from forming a
                // pair with the next header (which is harmless, but keep it plain).
                let g = if g == 0xFF && last == 0xFF { 0x00 } else { g };
                stream.push(g);
                last = g;
            }
            let mut buf = [0u8; MAX_PACKET_LEN];
            let n = StatusRepr { id: *id, error: StatusError::from_bits(*error), params }.emit(&mut buf).unwrap();
            stream.extend_from_slice(&buf[..n]);
            expected.push(buf[..n].to_vec());
        }
        let mut decoder = Decoder::new();
        let mut found = Vec::new();
        let mut at = 0;
        let mut cut = cuts.iter().cycle();
        while at < stream.len() {
            let end = (at + cut.next().unwrap()).min(stream.len());
            let mut rest = &stream[at..end];
            at = end;
            loop {
                let (used, event) = decoder.feed(rest);
                rest = &rest[used..];
                match event {
                    None => { prop_assert!(rest.is_empty()); break }
                    Some(Ok(p)) => found.push(p.as_bytes().to_vec()),
                    Some(Err(_)) => {}
                }
            }
        }
        prop_assert_eq!(found, expected);
    }

    /// Arbitrary bytes in arbitrary chunks: no panic, always progress, and
    /// anything reported as a packet really is one.
    #[test]
    fn decoder_survives_noise(bytes in vec(any::<u8>(), 0..2000), cuts in vec(1usize..64, 1..50)) {
        let mut decoder = Decoder::new();
        let mut at = 0;
        let mut cut = cuts.iter().cycle();
        let mut events = 0usize;
        while at < bytes.len() {
            let end = (at + cut.next().unwrap()).min(bytes.len());
            let mut rest = &bytes[at..end];
            at = end;
            loop {
                let (used, event) = decoder.feed(rest);
                rest = &rest[used..];
                match event {
                    None => break,
                    Some(Ok(p)) => {
                        prop_assert!(Packet::new_checked(p.as_bytes()).is_ok());
                        events += 1;
                    }
                    Some(Err(_)) => events += 1,
                }
                // Each byte can end at most one frame per rescan; this bounds loops.
                prop_assert!(events <= bytes.len() * 2);
            }
        }
    }
}
