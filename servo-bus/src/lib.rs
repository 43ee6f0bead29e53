#![doc = include_str!("../README.md")]
#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod bus;
pub mod decoder;
pub mod fault;
pub mod imu;
pub mod instruction;
pub mod packet;
pub mod registers;
pub mod startup;
pub mod status;
pub mod time;
pub mod virtual_bus;

#[cfg(feature = "std")]
pub mod cli;
#[cfg(feature = "std")]
pub mod emulator;
#[cfg(feature = "std")]
pub mod serial;

pub use bus::{Bus, Config, Error, Refusal, ServoState, SetBaudRate, StatusReturnLevel};
pub use decoder::{DecodeError, Decoder};
pub use instruction::{Instruction, InstructionRepr};
pub use packet::{Id, Packet};
pub use registers::{PositionTicks, Register};
pub use status::{StatusError, StatusRepr};
pub use time::{Clock, Instant, StepClock};
