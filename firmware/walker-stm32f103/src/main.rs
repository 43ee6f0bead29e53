//! The walker on an STM32F103 (ROBOTIS OpenCM9.04): 8 MHz crystal, 72 MHz core,
//! the AX-12A bus on USART1 (PA9 TX, PA10 RX) at 1 Mbps through the board's
//! tri-state buffer, whose direction is `DIR_PIN` (high: transmit). A closed-loop genome
//! reads an MPU-6050 on I2C1 (PB6 SCL, PB7 SDA, 400 kHz, AD0 low: address 0x68) and the
//! ankle loads over the servo bus. The walk itself is [`walker::walk_with`] (the
//! `supervisor` crate's sequence); this file only binds it to the chip.
//!
//! A refused genome or a failed start-up halts with nothing (or torque off) sent; the
//! user LED stays off. After a safe stop the core sleeps.
#![no_std]
#![no_main]

use core::convert::Infallible;
use core::time::Duration;

use controller::BIOLOID_19;
use cortex_m_rt::entry;
use embedded_hal::digital::OutputPin;
use servo_bus::{Bus, Config};
use stm32f1xx_hal::i2c::{DutyCycle, Mode};
use stm32f1xx_hal::{pac, prelude::*, rcc, serial};
use walker::mpu6050::{ADDRESS_AD0_LOW, Mpu6050};
use walker::systick;

/// The core clock: HSE 8 MHz × PLL 9 (RM0008 §7.2: 72 MHz is the F103's maximum).
const SYSCLK_HZ: u32 = 72_000_000;
/// The AX-12A's factory line rate.
const BAUD: u32 = 1_000_000;
/// I2C timeouts: a 14-byte read at 400 kHz takes ~0.45 ms, so 1 ms per phase only ever
/// ends a stuck bus (the supervisor then counts a missed read), never a working one.
const I2C_TIMEOUT_US: u32 = 1_000;

#[entry]
fn main() -> ! {
    let (Some(dp), Some(core)) = (pac::Peripherals::take(), cortex_m::Peripherals::take()) else {
        halt()
    };
    let mut flash = dp.FLASH.constrain();
    let mut rcc = dp.RCC.freeze(
        rcc::Config::hse(8.MHz())
            .sysclk(SYSCLK_HZ.Hz())
            .pclk1(36.MHz()),
        &mut flash.acr,
    );
    systick::start(core.SYST, SYSCLK_HZ);

    let mut gpioa = dp.GPIOA.split(&mut rcc);
    let mut gpiob = dp.GPIOB.split(&mut rcc);
    let tx = gpioa.pa9.into_alternate_push_pull(&mut gpioa.crh);
    let rx = gpioa.pa10;
    // DIR_PIN: PB5 drives the buffer's direction on the OpenCM9.04 (ROBOTIS
    // schematic, "DXL_DIR"); low = receive, so the line is released at reset.
    let mut dir = gpiob.pb5.into_push_pull_output(&mut gpiob.crl);
    dir.set_low();
    let usart = dp.USART1.serial(
        (tx, rx),
        serial::Config::default().baudrate(BAUD.bps()),
        &mut rcc,
    );
    let (tx, rx) = usart.split();
    let port = DxlPort::new(tx, rx, dir);
    // The MPU-6050, touched only for a closed-loop genome. The blocking driver times out
    // instead of waiting forever on a bus a dead chip holds low.
    let i2c = dp.I2C1.blocking_i2c(
        (gpiob.pb6, gpiob.pb7),
        Mode::fast(400.kHz(), DutyCycle::Ratio2to1),
        &mut rcc,
        I2C_TIMEOUT_US,
        3,
        I2C_TIMEOUT_US,
        I2C_TIMEOUT_US,
    );
    let mut imu = Mpu6050::new(i2c, ADDRESS_AD0_LOW);
    let config = Config {
        // The MCU has no USB latency timer: the servos' own timing is the bound.
        margin: Duration::from_millis(2),
        retries: 1,
        // A direction buffer does not echo; set true for a single wire with TX and RX
        // tied (the bus then drops our own bytes first).
        echo: false,
        ..Config::default()
    };
    let mut bus = Bus::new(port, systick::now, config);
    let mut pace = systick::SysTickPace::new();
    let _ = walker::walk_with(
        &mut bus,
        &BIOLOID_19,
        &walker::settings(None),
        &mut imu,
        None,
        &mut pace,
        &mut |_| {},
    );
    halt()
}

/// Sleeps forever: after a refusal nothing was sent, after a stop torque is off.
fn halt() -> ! {
    loop {
        cortex_m::asm::wfi();
    }
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    halt()
}

/// A half-duplex Dynamixel TTL port: a USART and the direction pin of the buffer
/// between it and the single data line. Direction is "transmit" from the first
/// byte written until `flush` sees Transmission Complete (the stop bit of the last
/// byte has left), then "receive", in time for the reply after the Return Delay.
struct DxlPort<U: serial::Instance, D> {
    tx: serial::Tx<U>,
    rx: serial::Rx<U>,
    dir: D,
    /// A byte `read_ready` took from the USART to see if one was there.
    peeked: Option<u8>,
}

/// A USART receive error: framing, noise, overrun or parity (RM0008 §27.6.1).
#[derive(Debug)]
struct PortError(serial::Error);

impl core::fmt::Display for PortError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "USART error: {:?}", self.0)
    }
}

impl core::error::Error for PortError {}

impl embedded_io::Error for PortError {
    fn kind(&self) -> embedded_io::ErrorKind {
        embedded_io::ErrorKind::Other
    }
}

impl<U: serial::Instance, D: OutputPin<Error = Infallible>> DxlPort<U, D> {
    fn new(tx: serial::Tx<U>, rx: serial::Rx<U>, dir: D) -> Self {
        DxlPort {
            tx,
            rx,
            dir,
            peeked: None,
        }
    }

    fn try_byte(&mut self) -> Result<Option<u8>, PortError> {
        if let Some(b) = self.peeked.take() {
            return Ok(Some(b));
        }
        match self.rx.read() {
            Ok(b) => Ok(Some(b)),
            Err(nb::Error::WouldBlock) => Ok(None),
            Err(nb::Error::Other(e)) => Err(PortError(e)),
        }
    }
}

impl<U: serial::Instance, D> embedded_io::ErrorType for DxlPort<U, D> {
    type Error = PortError;
}

impl<U: serial::Instance, D: OutputPin<Error = Infallible>> embedded_io::ReadReady
    for DxlPort<U, D>
{
    fn read_ready(&mut self) -> Result<bool, PortError> {
        if self.peeked.is_none() {
            self.peeked = self.try_byte()?;
        }
        Ok(self.peeked.is_some())
    }
}

impl<U: serial::Instance, D: OutputPin<Error = Infallible>> embedded_io::Read for DxlPort<U, D> {
    /// Blocks for the first byte (the bus calls it only after `read_ready`), then
    /// takes what has arrived.
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, PortError> {
        let mut n = 0;
        while n < buf.len() {
            match self.try_byte()? {
                Some(b) => {
                    buf[n] = b;
                    n += 1;
                }
                None if n > 0 => break,
                None => {}
            }
        }
        Ok(n)
    }
}

impl<U: serial::Instance, D: OutputPin<Error = Infallible>> embedded_io::Write for DxlPort<U, D> {
    fn write(&mut self, buf: &[u8]) -> Result<usize, PortError> {
        let Ok(()) = self.dir.set_high();
        for &b in buf {
            nb::block!(self.tx.write_u8(b)).map_err(PortError)?;
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> Result<(), PortError> {
        let done = nb::block!(self.tx.flush()).map_err(PortError);
        let Ok(()) = self.dir.set_low();
        done
    }
}
