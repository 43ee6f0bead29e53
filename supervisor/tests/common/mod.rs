//! What the sequence tests share: the golden genome, a fake clock, the virtual
//! AX-12A bus as a link that records every byte and can turn a servo faulty (from a
//! time, or from the Nth goal packet), and decoders for what was written.
#![allow(dead_code)]

use std::cell::{Cell, RefCell};
use std::convert::Infallible;
use std::rc::Rc;
use std::time::Duration;

use controller::BIOLOID_19;
use servo_bus::decoder::Decoder;
use servo_bus::instruction::{Instruction, InstructionRepr};
use servo_bus::virtual_bus::{ControlTable, LinearPlant, ServoPlant, VirtualBus};
use servo_bus::{Bus, Config, Instant, PositionTicks, StatusError, registers};

pub use test_support::virtual_link::{FakeClock, Time, golden};

/// A plant that moves like [`LinearPlant`] and raises an error or a temperature
/// on one servo from a given time on.
pub struct Plant {
    inner: LinearPlant<19>,
    elapsed: Duration,
    fault: Option<(Duration, usize, Fault)>,
}

/// What goes wrong with a servo.
#[derive(Clone, Copy, Debug)]
pub enum Fault {
    /// It answers with these error bits.
    Error(StatusError),
    /// It reads this temperature, °C.
    Temperature(u8),
}

impl Fault {
    fn apply(self, servo: &mut ControlTable) {
        match self {
            Fault::Error(e) => servo.set_hardware_error(e),
            Fault::Temperature(c) => servo.set(&registers::PRESENT_TEMPERATURE, u16::from(c)),
        }
    }
}

impl ServoPlant for Plant {
    fn advance(&mut self, servos: &mut [ControlTable], dt: Duration) {
        self.inner.advance(servos, dt);
        self.elapsed += dt;
        if let Some((at, index, fault)) = self.fault {
            if self.elapsed >= at {
                fault.apply(&mut servos[index]);
            }
        }
    }
}

/// The virtual bus as a link that follows the fake clock and records every byte
/// written to it.
pub struct Link {
    pub vb: VirtualBus<Plant, 19>,
    pub time: Time,
    pub written: Rc<RefCell<Vec<u8>>>,
    /// From this time (µs) on, this servo ID does not answer.
    pub silent_from: Option<(u64, u8)>,
    /// Once, at this time, the host stalls for 300 ms (a descheduled process).
    pub stall_at: Option<u64>,
    /// From the Nth goal SYNC_WRITE on (the ramp's included), servo ID has the fault,
    /// as the QEMU test's bus peer does it.
    pub after_goals: Option<(usize, u8, Fault)>,
    /// Goal SYNC_WRITEs so far.
    pub goal_packets: usize,
    decoder: Decoder,
}

impl Link {
    fn count_goals(&mut self, mut bytes: &[u8]) {
        loop {
            let (used, event) = self.decoder.feed(bytes);
            bytes = &bytes[used..];
            let Some(Ok(p)) = event else {
                if event.is_none() {
                    return;
                }
                continue;
            };
            let goal = matches!(
                InstructionRepr::parse(&p).map(|r| r.instruction),
                Ok(Instruction::SyncWrite(s)) if s.address() == registers::GOAL_POSITION.address
            );
            if goal {
                self.goal_packets += 1;
            }
        }
    }

    fn tick(&mut self) {
        let now = self.time.get();
        if let Some((at, id)) = self.silent_from {
            if now >= at {
                self.vb.set_silent(id, true);
            }
        }
        if let Some((after, id, fault)) = self.after_goals {
            if self.goal_packets >= after {
                if let Some(servo) = self.vb.servo_mut(id) {
                    fault.apply(servo);
                }
            }
        }
        self.vb.advance_to(Instant::from_micros(now));
    }
}

impl embedded_io::ErrorType for Link {
    type Error = Infallible;
}

impl embedded_io::Write for Link {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Infallible> {
        self.tick();
        self.written.borrow_mut().extend_from_slice(buf);
        self.count_goals(buf);
        self.vb.write(buf)
    }
    fn flush(&mut self) -> Result<(), Infallible> {
        Ok(())
    }
}

impl embedded_io::Read for Link {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Infallible> {
        // Only reads of replies stall, so the stall lands inside a monitoring read.
        if let Some(at) = self.stall_at {
            if self.time.get() >= at {
                self.time.set(self.time.get() + 300_000);
                self.stall_at = None;
            }
        }
        self.tick();
        self.vb.read(buf)
    }
}

impl embedded_io::ReadReady for Link {
    fn read_ready(&mut self) -> Result<bool, Infallible> {
        self.tick();
        self.vb.read_ready()
    }
}

pub struct Rig {
    pub bus: Bus<Link, FakeClock>,
    pub written: Rc<RefCell<Vec<u8>>>,
}

/// Servos `ids` on the virtual bus, `fault` (from a time on, servo index) if any.
pub fn rig(ids: &[u8], fault: Option<(Duration, usize, Fault)>) -> Rig {
    let plant = Plant {
        inner: LinearPlant::default(),
        elapsed: Duration::ZERO,
        fault,
    };
    let time: Time = Rc::new(Cell::new(0));
    let written = Rc::new(RefCell::new(Vec::new()));
    let link = Link {
        vb: VirtualBus::new(ids, plant).unwrap(),
        time: Rc::clone(&time),
        written: Rc::clone(&written),
        silent_from: None,
        stall_at: None,
        after_goals: None,
        goal_packets: 0,
        decoder: Decoder::new(),
    };
    let config = Config {
        margin: Duration::from_millis(2),
        ..Config::default()
    };
    Rig {
        bus: Bus::new(link, FakeClock(time), config),
        written,
    }
}

pub fn all_ids() -> Vec<u8> {
    (1..=19).collect()
}

/// A SYNC_WRITE's start address, data length per servo and blocks.
pub type Sync = (u8, u8, Vec<u8>);

/// Every instruction packet written, decoded: code, bytes, SYNC_WRITE content.
pub fn packets(bytes: &[u8]) -> Vec<(u8, Vec<u8>, Option<Sync>)> {
    let mut out = Vec::new();
    let mut d = Decoder::new();
    let mut rest = bytes;
    loop {
        let (used, event) = d.feed(rest);
        rest = &rest[used..];
        match event {
            None => break,
            Some(Ok(p)) => {
                let repr = InstructionRepr::parse(&p).unwrap();
                let sync = match repr.instruction {
                    Instruction::SyncWrite(s) => {
                        Some((s.address(), s.data_len(), s.blocks().to_vec()))
                    }
                    _ => None,
                };
                out.push((p.code(), p.as_bytes().to_vec(), sync));
            }
            Some(Err(e)) => panic!("the player wrote a bad packet: {e:?}"),
        }
    }
    out
}

/// The goal SYNC_WRITEs, each as 19 (id, ticks).
pub fn goal_writes(bytes: &[u8]) -> Vec<Vec<(u8, u16)>> {
    packets(bytes)
        .into_iter()
        .filter_map(|(_, _, s)| s)
        .filter(|(address, _, _)| *address == registers::GOAL_POSITION.address)
        .map(|(_, len, blocks)| {
            assert_eq!(len, 2);
            blocks
                .chunks(3)
                .map(|b| (b[0], u16::from_le_bytes([b[1], b[2]])))
                .collect()
        })
        .collect()
}

/// Independent of the player: the tick nearest the target, clamped between the ticks
/// nearest the joint's limits (found by brute force).
pub fn expected_ticks(targets: &[f32; 19]) -> Vec<(u8, u16)> {
    let nearest_to = |limit: f32| {
        (0..=1023u16)
            .min_by(|&a, &b| {
                let d = |x: u16| (PositionTicks(x).to_radians() - limit).abs();
                d(a).total_cmp(&d(b))
            })
            .unwrap_or(512)
    };
    BIOLOID_19
        .joints
        .iter()
        .zip(targets)
        .map(|(j, &t)| {
            let (lo, hi) = (nearest_to(j.min_rad), nearest_to(j.max_rad));
            let nearest = PositionTicks::from_radians(t).unwrap().0;
            (j.servo_id, nearest.clamp(lo, hi))
        })
        .collect()
}

/// No servo has torque on.
pub fn assert_torque_off(rig: &Rig) {
    for t in rig.bus.transport().vb.tables() {
        assert!(!t.torque_enabled(), "servo {} still has torque", t.id());
    }
}
