//! What a bus master put on an AX-12 bus, as the firmware tests check it: the QEMU
//! tests (`tests/tests/walker_firmware.rs`, the emulated Cortex-M3) and the host tests
//! of the same sequence (`supervisor/tests/firmware.rs`) record the same packets and
//! judge them by the same rules here.

use servo_bus::decoder::Decoder;
use servo_bus::instruction::{Instruction, InstructionRepr};
use servo_bus::registers;

/// WRITE (Protocol 1.0 instruction 0x03).
const WRITE: u8 = 0x03;
/// The broadcast ID.
pub const BROADCAST: u8 = 0xFE;

/// One packet the firmware tests care about.
#[derive(Clone, Debug, PartialEq)]
pub enum Sent {
    /// SYNC_WRITE Moving Speed, in layout order.
    Speeds(Vec<u16>),
    /// SYNC_WRITE Goal Position, in layout order.
    Goals(Vec<u16>),
    /// WRITE Torque Enable.
    Torque {
        /// The servo, or [`BROADCAST`].
        id: u8,
        /// On or off.
        on: bool,
    },
}

/// What one whole instruction packet was, if it is one the tests record; `ids` is the
/// layout's order. Panics on a damaged packet (bad checksum, bad frame): the firmware
/// must never send one.
pub fn recorded(packet: &[u8], ids: &[u8]) -> Option<Sent> {
    let mut d = Decoder::new();
    let p = match d.feed(packet).1 {
        Some(Ok(p)) => p,
        Some(Err(e)) => panic!("bad packet from the firmware ({e:?}): {packet:02x?}"),
        None => return None,
    };
    match InstructionRepr::parse(&p).ok()?.instruction {
        Instruction::SyncWrite(s) => {
            let mut values = vec![0u16; ids.len()];
            for block in s.blocks().chunks(usize::from(s.data_len()) + 1) {
                if let Some(k) = ids.iter().position(|&id| id == block[0]) {
                    values[k] = u16::from_le_bytes([block[1], block[2]]);
                }
            }
            match s.address() {
                a if a == registers::GOAL_POSITION.address => Some(Sent::Goals(values)),
                a if a == registers::MOVING_SPEED.address => Some(Sent::Speeds(values)),
                _ => None,
            }
        }
        _ if p.code() == WRITE && packet[5] == registers::TORQUE_ENABLE.address => {
            Some(Sent::Torque {
                id: packet[2],
                on: packet[6] != 0,
            })
        }
        _ => None,
    }
}

/// Every recorded packet of a byte stream of whole instruction packets.
pub fn record_all(mut bytes: &[u8], ids: &[u8]) -> Vec<Sent> {
    let mut out = Vec::new();
    while bytes.len() >= 4 {
        let len = 4 + usize::from(bytes[3]);
        let (packet, rest) = bytes.split_at(len.min(bytes.len()));
        out.extend(recorded(packet, ids));
        bytes = rest;
    }
    out
}

/// The gait's goal packets: those after the Moving Speed write that ends the ramp.
pub fn gait(sent: &[Sent]) -> Vec<Vec<u16>> {
    let speed_writes: Vec<usize> = sent
        .iter()
        .enumerate()
        .filter(|(_, s)| matches!(s, Sent::Speeds(_)))
        .map(|(i, _)| i)
        .collect();
    assert!(speed_writes.len() >= 2, "no ramp and gait speeds: {sent:?}");
    sent[speed_writes[1]..]
        .iter()
        .filter_map(|s| match s {
            Sent::Goals(g) => Some(g.clone()),
            _ => None,
        })
        .collect()
}

/// The servos turned off from packet `i` on, in order.
pub fn torque_offs_after(sent: &[Sent], i: usize) -> Vec<u8> {
    sent[i..]
        .iter()
        .filter_map(|s| match s {
            Sent::Torque { id, on: false } => Some(*id),
            _ => None,
        })
        .collect()
}

/// A safe stop after a fault: at most `max_goal_packets` goal packets in all, the last
/// a repeat of the one before (the hold), then torque off, broadcast first.
pub fn assert_safe_stop(sent: &[Sent], max_goal_packets: usize) {
    let goals: Vec<usize> = sent
        .iter()
        .enumerate()
        .filter(|(_, s)| matches!(s, Sent::Goals(_)))
        .map(|(i, _)| i)
        .collect();
    assert!(
        goals.len() <= max_goal_packets,
        "the gait went on: {} goal packets",
        goals.len()
    );
    let (hold, before) = (goals[goals.len() - 1], goals[goals.len() - 2]);
    assert_eq!(
        sent[hold], sent[before],
        "the safe stop does not hold the last goals"
    );
    let offs = torque_offs_after(sent, hold);
    assert_eq!(
        offs.first(),
        Some(&BROADCAST),
        "no torque off after the hold"
    );
}
