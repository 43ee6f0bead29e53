//! Steps the controller 200 times on the embedded golden genome and prints, per step,
//! `a1 a2 o0..o9 j1..j19` as hex f32 bits over semihosting: the same lines as
//! `controller/tests/golden/trace200.txt`. Exits through semihosting with status 0, or
//! prints the error and exits with 1 when the genome is refused.
#![no_std]
#![no_main]

use controller::{BIOLOID_19, BioloidController, GenomeFile};
use core::fmt::Write;
use cortex_m_rt::entry;
use cortex_m_semihosting::hio;
use panic_semihosting as _;
use qemu_trace::exit;

/// The genome, flashed unchanged: the binary form of `controller/tests/golden/genome.json`.
static GENOME: &[u8] = include_bytes!("../../../controller/tests/golden/genome.bin");

#[entry]
fn main() -> ! {
    let mut out = match hio::hstdout() {
        Ok(out) => out,
        Err(()) => exit(false),
    };
    let genome = match GenomeFile::parse_for(GENOME, &BIOLOID_19) {
        Ok(g) => g,
        Err(e) => {
            let _ = writeln!(out, "genome refused: {e}");
            exit(false)
        }
    };
    let mut c = match BioloidController::new(&genome, &BIOLOID_19) {
        Ok(c) => c,
        Err(e) => {
            let _ = writeln!(out, "controller refused: {e}");
            exit(false)
        }
    };
    let _ = writeln!(out, "BEGIN");
    for _ in 0..200 {
        c.step();
        // One line at a time keeps the semihosting calls few and the stack small.
        let mut line: heapless_line::Line = heapless_line::Line::new();
        for x in c.activation().iter().chain(c.outputs()).chain(c.targets()) {
            let _ = write!(line, "{:08x} ", x.to_bits());
        }
        let _ = writeln!(out, "{}", line.as_str().trim_end());
    }
    let _ = writeln!(out, "END");
    exit(true)
}

/// A fixed 512-byte line buffer: 31 words × 9 characters fit with room to spare.
mod heapless_line {
    pub struct Line {
        buf: [u8; 512],
        len: usize,
    }
    impl Line {
        pub const fn new() -> Self {
            Line {
                buf: [0; 512],
                len: 0,
            }
        }
        pub fn as_str(&self) -> &str {
            core::str::from_utf8(&self.buf[..self.len]).unwrap_or("")
        }
    }
    impl core::fmt::Write for Line {
        fn write_str(&mut self, s: &str) -> core::fmt::Result {
            let end = self.len + s.len();
            if end > self.buf.len() {
                return Err(core::fmt::Error);
            }
            self.buf[self.len..end].copy_from_slice(s.as_bytes());
            self.len = end;
            Ok(())
        }
    }
}
