//! The virtual AX-12A bus with its IMU at ID 100 (as `sim-harness serve` has it) as an
//! `embedded-io` link on a fake clock, recording every byte written: what the sensor
//! tests of `supervisor` and `play` run closed-loop genomes against. Also the genomes
//! they run and the host controller they judge the wire by.

use std::cell::{Cell, RefCell};
use std::convert::Infallible;
use std::ops::Range;
use std::rc::Rc;
use std::time::Duration;

use controller::{BIOLOID_19, Controller, Feedback, Genome, SENSOR_INPUTS, Sensors};
use servo_bus::decoder::Decoder;
use servo_bus::imu::{self, ImuReading};
use servo_bus::instruction::{Instruction, InstructionRepr};
use servo_bus::virtual_bus::{ControlTable, DeviceKind, LinearPlant, ServoPlant, VirtualBus};
use servo_bus::{Bus, Config, Instant, registers};

/// The golden genome's JSON (`controller/tests/golden/genome.json`).
pub const GOLDEN: &str = include_str!("../../controller/tests/golden/genome.json");

/// Microseconds, shared by the clock and the link.
pub type Time = Rc<Cell<u64>>;

/// A [`servo_bus::Clock`] on a shared [`Time`] that moves 20 µs every time it is read.
pub struct FakeClock(pub Time);

impl servo_bus::Clock for FakeClock {
    fn now(&mut self) -> Instant {
        let t = self.0.get();
        self.0.set(t + 20);
        Instant::from_micros(t)
    }
}

/// A deterministic wobble of both signs in -300..=300, every channel `k` its own.
pub fn wobble(ms: u64, k: u64) -> i16 {
    let x = ms.wrapping_mul(2_654_435_761).wrapping_add(k * 40_503);
    ((x >> 8) % 601) as i16 - 300
}

/// 19 servos moving as [`LinearPlant`] and an IMU sampling at 1 kHz: a level torso that
/// sways (gyro = bias + a wobble, gravity on z plus a wobble), and ankle Present Loads
/// that move.
pub struct SensorPlant {
    inner: LinearPlant<20>,
    elapsed: Duration,
    gyro_bias_raw: [i16; 3],
    ankle_loads: fn(u64) -> [u16; 2],
    /// The millisecond of the last sample in `gyro_sum`.
    summed_ms: u64,
    /// Σ gyro x, y, z over the samples of ms 1..=summed_ms, wrapping, as the IMU's
    /// registers 24–35 keep them.
    gyro_sum: [i32; 3],
}

impl SensorPlant {
    /// The gyro's reading `k` at millisecond `ms`.
    fn gyro(&self, ms: u64, k: usize) -> i16 {
        self.gyro_bias_raw[k] + wobble(ms, k as u64) / 10
    }

    /// A plant whose gyro reads `gyro_bias_raw` plus a wobble and whose ankle pitch
    /// servos' Present Load is `ankle_loads(ms)`: `[left (16), right (15)]`, raw.
    pub fn new(gyro_bias_raw: [i16; 3], ankle_loads: fn(u64) -> [u16; 2]) -> Self {
        SensorPlant {
            inner: LinearPlant::default(),
            elapsed: Duration::ZERO,
            gyro_bias_raw,
            ankle_loads,
            summed_ms: 0,
            gyro_sum: [0; 3],
        }
    }
}

impl ServoPlant for SensorPlant {
    fn advance(&mut self, tables: &mut [ControlTable], dt: Duration) {
        self.inner.advance(tables, dt);
        self.elapsed += dt;
        let ms = self.elapsed.as_millis() as u64;
        let [left, right] = (self.ankle_loads)(ms);
        while self.summed_ms < ms {
            self.summed_ms += 1;
            for k in 0..3 {
                let g = i32::from(self.gyro(self.summed_ms, k));
                self.gyro_sum[k] = self.gyro_sum[k].wrapping_add(g);
            }
        }
        for t in tables.iter_mut() {
            match (t.kind(), t.id()) {
                (DeviceKind::Imu, _) => t.set_imu_reading(&ImuReading {
                    gyro_sum: self.gyro_sum,
                    sample_count: ms as u16,
                    gyro_raw: [0, 1, 2].map(|k| self.gyro(ms, k)),
                    accel_raw: [wobble(ms, 3), wobble(ms, 4), 16384 + wobble(ms, 5)],
                }),
                (DeviceKind::Ax12, 16) => t.set(&registers::PRESENT_LOAD, left),
                (DeviceKind::Ax12, 15) => t.set(&registers::PRESENT_LOAD, right),
                _ => {}
            }
        }
    }
}

/// The virtual bus as a link on the fake clock, recording every byte written. With
/// `wire`, writing costs the bytes' time at 1 Mbps and replies come after the Return
/// Delay and their own wire time, so clock differences are bus time.
pub struct SensorLink {
    /// The bus.
    pub vb: VirtualBus<SensorPlant, 20>,
    /// The clock's time.
    pub time: Time,
    /// Every byte written.
    pub written: Rc<RefCell<Vec<u8>>>,
    /// Whether writes cost wire time at 1 Mbps.
    pub wire: bool,
    /// READs of the IMU so far.
    pub imu_reads: usize,
    /// The IMU READs (counted from 1) that go unanswered.
    pub silent_reads: Range<usize>,
    /// What the IMU reads instead of the plant's samples, if anything.
    pub imu_override: Option<ImuReading>,
}

impl SensorLink {
    fn tick(&mut self) {
        self.vb.advance_to(Instant::from_micros(self.time.get()));
        if let (Some(r), Some(t)) = (self.imu_override, self.vb.servo_mut(imu::DEFAULT_ID)) {
            t.set_imu_reading(&r);
        }
    }

    /// Counts a READ of the IMU (the bus writes one packet per call) and makes the IMU
    /// deaf for it if it is one of `silent_reads`.
    fn count_imu_read(&mut self, packet: &[u8]) {
        if packet.len() > 4 && packet[2] == imu::DEFAULT_ID && packet[4] == 0x02 {
            self.imu_reads += 1;
            let silent = self.silent_reads.contains(&self.imu_reads);
            self.vb.set_silent(imu::DEFAULT_ID, silent);
        }
    }
}

impl embedded_io::ErrorType for SensorLink {
    type Error = Infallible;
}

impl embedded_io::Write for SensorLink {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Infallible> {
        if self.wire {
            // 10 bits a byte at 1 Mbps: the servo hears the packet once it is all out.
            self.time.set(self.time.get() + 10 * buf.len() as u64);
        }
        self.tick();
        self.count_imu_read(buf);
        self.written.borrow_mut().extend_from_slice(buf);
        self.vb.write(buf)
    }
    fn flush(&mut self) -> Result<(), Infallible> {
        Ok(())
    }
}

impl embedded_io::Read for SensorLink {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Infallible> {
        self.tick();
        self.vb.read(buf)
    }
}

impl embedded_io::ReadReady for SensorLink {
    fn read_ready(&mut self) -> Result<bool, Infallible> {
        self.tick();
        self.vb.read_ready()
    }
}

/// Servos 1 to 19 on `plant`, the IMU at 100 if `with_imu`, wire timing at 1 Mbps if
/// `wire`, on a bus with a 2 ms margin.
///
/// # Panics
///
/// If the virtual bus refuses the IDs (it does not).
pub fn sensor_bus(plant: SensorPlant, with_imu: bool, wire: bool) -> Bus<SensorLink, FakeClock> {
    let ids: Vec<u8> = (1..=19).collect();
    let mut vb = VirtualBus::new(&ids, plant).unwrap();
    if with_imu {
        vb.add_imu(imu::DEFAULT_ID).unwrap();
    }
    if wire {
        vb.set_reply_timing(true);
        vb.set_line_baud(Some(1_000_000));
    }
    let time: Time = Rc::new(Cell::new(0));
    let link = SensorLink {
        vb,
        time: Rc::clone(&time),
        written: Rc::default(),
        wire,
        imu_reads: 0,
        silent_reads: 0..0,
        imu_override: None,
    };
    let config = Config {
        margin: Duration::from_millis(2),
        ..Config::default()
    };
    Bus::new(link, FakeClock(time), config)
}

/// READ instructions to `id` at `address` in a byte stream of instruction packets.
///
/// # Panics
///
/// On a damaged packet: a bus master must never send one.
pub fn reads_of(mut bytes: &[u8], id: u8, address: u8) -> usize {
    let mut d = Decoder::new();
    let mut n = 0;
    loop {
        let (used, event) = d.feed(bytes);
        bytes = &bytes[used..];
        match event {
            None => return n,
            Some(Ok(p)) => {
                n += usize::from(
                    p.id() == id
                        && matches!(
                            InstructionRepr::parse(&p).unwrap().instruction,
                            Instruction::Read { address: a, .. } if a == address
                        ),
                );
            }
            Some(Err(e)) => panic!("a bad packet on the bus: {e:?}"),
        }
    }
}

/// The golden genome (`controller/tests/golden/genome.json`), open loop.
///
/// # Panics
///
/// If the golden file does not parse.
pub fn golden() -> Genome {
    Genome::from_json(GOLDEN).unwrap()
}

/// The golden gait with every coupling weight set (as `controller/tests/feedback.rs`
/// builds one): a genome that feels every input.
///
/// # Panics
///
/// If the golden file does not parse.
pub fn closed_loop() -> Genome {
    let mut f = Feedback::NONE;
    for (j, row) in f.weights.iter_mut().enumerate() {
        for (k, w) in row.iter_mut().enumerate() {
            *w = ((j * SENSOR_INPUTS + k) as f32 * 0.37).sin() * 0.8;
        }
    }
    golden().with_feedback(f).unwrap()
}

/// The host controller fed what a run says it read: its targets (radians) before the
/// first net update and after each.
///
/// # Panics
///
/// If `genome` does not fit [`BIOLOID_19`].
pub fn replay_targets(
    genome: &Genome,
    gyro_bias_raw: [i16; 3],
    sensed: &[Sensors],
) -> Vec<[f32; 19]> {
    let mut c = Controller::new(genome, &BIOLOID_19).unwrap();
    c.set_gyro_bias_raw(gyro_bias_raw);
    let mut out = vec![*c.targets()];
    for s in sensed {
        out.push(*c.step_with(s));
    }
    out
}
