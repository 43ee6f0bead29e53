//! Instruction packets: what the controller asks of the servos.

use core::fmt;

use crate::packet::{self, FrameError, Id, MAX_PARAMS, Packet};

/// Instruction codes (e-manual, Protocol 1.0, Instruction table; BULK_READ
/// from the Bulk Read section).
pub mod code {
    /// "checks whether the Packet has arrived to a device with the same ID".
    pub const PING: u8 = 0x01;
    /// "read data from the Device".
    pub const READ: u8 = 0x02;
    /// "write data on the Device".
    pub const WRITE: u8 = 0x03;
    /// "registers the Instruction Packet to a standby status".
    pub const REG_WRITE: u8 = 0x04;
    /// "executes the Packet that was registered beforehand using Reg Write".
    pub const ACTION: u8 = 0x05;
    /// "resets the Control Table to its initial factory default settings".
    pub const RESET: u8 = 0x06;
    /// "write data on the same Address with the same length at once".
    pub const SYNC_WRITE: u8 = 0x83;
    /// Read several devices with one packet; MX and X series only.
    pub const BULK_READ: u8 = 0x92;
}

/// The parameters of a SYNC_WRITE: one start address and data length, then
/// `[id, d1 … dL]` for each servo.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub struct SyncWrite<'a> {
    address: u8,
    data_len: u8,
    blocks: &'a [u8],
}

impl<'a> SyncWrite<'a> {
    /// Checks that `blocks` is a whole number of `[id, data_len bytes]` blocks
    /// and that the packet fits LENGTH.
    pub fn new(address: u8, data_len: u8, blocks: &'a [u8]) -> Result<SyncWrite<'a>, EmitError> {
        let stride = usize::from(data_len) + 1;
        if data_len == 0 || blocks.len() % stride != 0 {
            return Err(EmitError::Malformed);
        }
        if blocks.len() + 2 > MAX_PARAMS {
            return Err(EmitError::TooLong);
        }
        Ok(SyncWrite {
            address,
            data_len,
            blocks,
        })
    }

    /// The first control-table address written.
    pub fn address(&self) -> u8 {
        self.address
    }

    /// Bytes written to each servo.
    pub fn data_len(&self) -> u8 {
        self.data_len
    }

    /// The raw `[id, data…]` blocks.
    pub fn blocks(&self) -> &'a [u8] {
        self.blocks
    }

    /// Each servo's ID byte and data.
    pub fn entries(&self) -> impl Iterator<Item = (u8, &'a [u8])> + 'a {
        self.blocks
            .chunks_exact(usize::from(self.data_len) + 1)
            .map(|b| (b[0], &b[1..]))
    }
}

/// The parameters of a BULK_READ: `[len, id, address]` per servo after a 0x00.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub struct BulkRead<'a> {
    entries: &'a [u8],
}

impl<'a> BulkRead<'a> {
    /// Checks that `entries` is a whole number of `[len, id, address]` triples.
    pub fn new(entries: &'a [u8]) -> Result<BulkRead<'a>, EmitError> {
        if entries.len() % 3 != 0 {
            return Err(EmitError::Malformed);
        }
        if entries.len() + 1 > MAX_PARAMS {
            return Err(EmitError::TooLong);
        }
        Ok(BulkRead { entries })
    }

    /// Each `(length, id, address)` to read.
    pub fn entries(&self) -> impl Iterator<Item = (u8, u8, u8)> + 'a {
        self.entries.chunks_exact(3).map(|e| (e[0], e[1], e[2]))
    }
}

/// An instruction and its parameters.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Instruction<'a> {
    /// PING (0x01).
    Ping,
    /// READ (0x02) of `count` bytes from `address`.
    Read {
        /// First address.
        address: u8,
        /// Number of bytes.
        count: u8,
    },
    /// WRITE (0x03) of `data` from `address`.
    Write {
        /// First address.
        address: u8,
        /// Bytes to write, at least one.
        data: &'a [u8],
    },
    /// REG_WRITE (0x04): a WRITE held until ACTION.
    RegWrite {
        /// First address.
        address: u8,
        /// Bytes to write, at least one.
        data: &'a [u8],
    },
    /// ACTION (0x05): run the registered REG_WRITE.
    Action,
    /// RESET (0x06): factory defaults, EEPROM included.
    Reset,
    /// SYNC_WRITE (0x83), always to the broadcast ID.
    SyncWrite(SyncWrite<'a>),
    /// BULK_READ (0x92). Encoded for completeness; the AX-12A does not
    /// implement it ("Available only on Dynamixel MX / X series").
    BulkRead(BulkRead<'a>),
    /// A code this crate does not know, kept with its parameters.
    Unknown {
        /// The instruction byte.
        code: u8,
        /// The parameters.
        params: &'a [u8],
    },
}

impl Instruction<'_> {
    /// The instruction byte.
    pub fn code(&self) -> u8 {
        match self {
            Instruction::Ping => code::PING,
            Instruction::Read { .. } => code::READ,
            Instruction::Write { .. } => code::WRITE,
            Instruction::RegWrite { .. } => code::REG_WRITE,
            Instruction::Action => code::ACTION,
            Instruction::Reset => code::RESET,
            Instruction::SyncWrite(_) => code::SYNC_WRITE,
            Instruction::BulkRead(_) => code::BULK_READ,
            Instruction::Unknown { code, .. } => *code,
        }
    }

    /// Whether an AX-12A implements this instruction. BULK_READ and unknown
    /// codes are answered with the Instruction error bit.
    pub fn supported_by_ax12a(&self) -> bool {
        !matches!(self, Instruction::BulkRead(_) | Instruction::Unknown { .. })
    }

    fn params_len(&self) -> usize {
        match self {
            Instruction::Ping | Instruction::Action | Instruction::Reset => 0,
            Instruction::Read { .. } => 2,
            Instruction::Write { data, .. } | Instruction::RegWrite { data, .. } => 1 + data.len(),
            Instruction::SyncWrite(s) => 2 + s.blocks.len(),
            Instruction::BulkRead(b) => 1 + b.entries.len(),
            Instruction::Unknown { params, .. } => params.len(),
        }
    }
}

/// Why an instruction cannot be encoded.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum EmitError {
    /// The output buffer is shorter than [`InstructionRepr::buffer_len`].
    BufferTooSmall,
    /// More than 253 parameter bytes.
    TooLong,
    /// The parameters do not have the shape the instruction needs (an empty
    /// WRITE, SYNC_WRITE blocks of the wrong size, …).
    Malformed,
    /// SYNC_WRITE and BULK_READ must go to the broadcast ID.
    NotBroadcast,
}

impl fmt::Display for EmitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            EmitError::BufferTooSmall => "output buffer too small for the packet",
            EmitError::TooLong => "more than 253 parameter bytes do not fit one packet",
            EmitError::Malformed => "parameters do not fit the instruction",
            EmitError::NotBroadcast => "SYNC_WRITE and BULK_READ must use the broadcast ID",
        })
    }
}

impl core::error::Error for EmitError {}

/// Why a frame is not a valid instruction packet.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum ParseError {
    /// The frame itself is bad.
    Frame(FrameError),
    /// The parameters do not fit the instruction code.
    Malformed {
        /// The instruction byte.
        code: u8,
    },
}

impl From<FrameError> for ParseError {
    fn from(e: FrameError) -> ParseError {
        ParseError::Frame(e)
    }
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParseError::Frame(e) => e.fmt(f),
            ParseError::Malformed { code } => {
                write!(f, "parameters do not fit instruction {code:#04x}")
            }
        }
    }
}

impl core::error::Error for ParseError {}

/// The meaning of an instruction packet.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub struct InstructionRepr<'a> {
    /// Target servo, or broadcast.
    pub id: Id,
    /// What to do.
    pub instruction: Instruction<'a>,
}

impl<'a> InstructionRepr<'a> {
    /// Reads an instruction packet. Unknown codes become [`Instruction::Unknown`];
    /// known codes with parameters of the wrong shape are refused.
    pub fn parse<T: AsRef<[u8]> + ?Sized>(
        packet: &Packet<&'a T>,
    ) -> Result<InstructionRepr<'a>, ParseError> {
        packet.check_len()?;
        packet.check_checksum()?;
        let id = Id::new(packet.id()).map_err(|_| FrameError::Id)?;
        let params = packet.params();
        let code = packet.code();
        let malformed = ParseError::Malformed { code };
        let instruction = match code {
            code::PING | code::ACTION | code::RESET if !params.is_empty() => return Err(malformed),
            code::PING => Instruction::Ping,
            code::ACTION => Instruction::Action,
            code::RESET => Instruction::Reset,
            code::READ => match params {
                &[address, count] => Instruction::Read { address, count },
                _ => return Err(malformed),
            },
            code::WRITE | code::REG_WRITE => match params {
                [address, data @ ..] if !data.is_empty() => {
                    if code == code::WRITE {
                        Instruction::Write {
                            address: *address,
                            data,
                        }
                    } else {
                        Instruction::RegWrite {
                            address: *address,
                            data,
                        }
                    }
                }
                _ => return Err(malformed),
            },
            code::SYNC_WRITE => match params {
                &[address, data_len, ref blocks @ ..] => Instruction::SyncWrite(
                    SyncWrite::new(address, data_len, blocks).map_err(|_| malformed)?,
                ),
                _ => return Err(malformed),
            },
            code::BULK_READ => match params {
                [0, entries @ ..] => {
                    Instruction::BulkRead(BulkRead::new(entries).map_err(|_| malformed)?)
                }
                _ => return Err(malformed),
            },
            code => Instruction::Unknown { code, params },
        };
        Ok(InstructionRepr { id, instruction })
    }

    /// Bytes [`emit`](Self::emit) writes.
    pub fn buffer_len(&self) -> usize {
        packet::OVERHEAD + self.instruction.params_len()
    }

    /// Writes the packet into `buffer` and returns its length.
    pub fn emit(&self, buffer: &mut [u8]) -> Result<usize, EmitError> {
        let params_len = self.instruction.params_len();
        if params_len > MAX_PARAMS {
            return Err(EmitError::TooLong);
        }
        match self.instruction {
            Instruction::Write { data, .. } | Instruction::RegWrite { data, .. }
                if data.is_empty() =>
            {
                return Err(EmitError::Malformed);
            }
            Instruction::SyncWrite(_) | Instruction::BulkRead(_) if !self.id.is_broadcast() => {
                return Err(EmitError::NotBroadcast);
            }
            _ => {}
        }
        let total = self.buffer_len();
        let buffer = buffer.get_mut(..total).ok_or(EmitError::BufferTooSmall)?;
        let mut packet = Packet::new_unchecked(buffer);
        packet.set_header();
        packet.set_id(self.id.raw());
        // Fits: params_len <= 253 was checked above.
        packet.set_length((params_len + 2) as u8);
        packet.set_code(self.instruction.code());
        let out = packet.params_mut();
        match self.instruction {
            Instruction::Ping | Instruction::Action | Instruction::Reset => {}
            Instruction::Read { address, count } => out.copy_from_slice(&[address, count]),
            Instruction::Write { address, data } | Instruction::RegWrite { address, data } => {
                out[0] = address;
                out[1..].copy_from_slice(data);
            }
            Instruction::SyncWrite(s) => {
                out[0] = s.address;
                out[1] = s.data_len;
                out[2..].copy_from_slice(s.blocks);
            }
            Instruction::BulkRead(b) => {
                out[0] = 0;
                out[1..].copy_from_slice(b.entries);
            }
            Instruction::Unknown { params, .. } => out.copy_from_slice(params),
        }
        packet.fill_checksum();
        Ok(total)
    }
}

/// Encodes a SYNC_WRITE straight from `(id, data)` pairs, without building the
/// block list first, and returns the packet length. Every `data` must be
/// `data_len` bytes long.
pub fn emit_sync_write<D: AsRef<[u8]>>(
    buffer: &mut [u8],
    address: u8,
    data_len: u8,
    entries: impl IntoIterator<Item = (Id, D)>,
) -> Result<usize, EmitError> {
    if data_len == 0 {
        return Err(EmitError::Malformed);
    }
    let stride = usize::from(data_len) + 1;
    let start = packet::field::PARAMS + 2;
    let mut at = start;
    for (id, data) in entries {
        let data = data.as_ref();
        if data.len() != usize::from(data_len) || id.is_broadcast() {
            return Err(EmitError::Malformed);
        }
        if at - packet::field::PARAMS + stride > MAX_PARAMS {
            return Err(EmitError::TooLong);
        }
        let block = buffer
            .get_mut(at..at + stride)
            .ok_or(EmitError::BufferTooSmall)?;
        block[0] = id.raw();
        block[1..].copy_from_slice(data);
        at += stride;
    }
    let params_len = at - packet::field::PARAMS;
    let total = params_len + packet::OVERHEAD;
    let buffer = buffer.get_mut(..total).ok_or(EmitError::BufferTooSmall)?;
    let mut packet = Packet::new_unchecked(buffer);
    packet.set_header();
    packet.set_id(Id::BROADCAST.raw());
    // Fits: the loop keeps params_len <= 253.
    packet.set_length((params_len + 2) as u8);
    packet.set_code(code::SYNC_WRITE);
    let params = packet.params_mut();
    params[0] = address;
    params[1] = data_len;
    packet.fill_checksum();
    Ok(total)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn id(raw: u8) -> Id {
        Id::new(raw).unwrap()
    }

    fn emit(repr: InstructionRepr<'_>) -> heapless::Vec<u8, 260> {
        let mut buf = [0u8; 260];
        let n = repr.emit(&mut buf).unwrap();
        assert_eq!(n, repr.buffer_len());
        heapless::Vec::from_slice(&buf[..n]).unwrap()
    }

    fn check_fixture(repr: InstructionRepr<'_>, wire: &[u8]) {
        assert_eq!(&emit(repr)[..], wire, "emit {repr:?}");
        let packet = Packet::new_checked(wire).unwrap();
        assert_eq!(
            InstructionRepr::parse(&packet).unwrap(),
            repr,
            "parse {wire:02X?}"
        );
    }

    // Fixtures: the worked examples of the e-manual, Protocol 1.0, byte for byte.

    #[test]
    fn manual_ping() {
        check_fixture(
            InstructionRepr {
                id: id(1),
                instruction: Instruction::Ping,
            },
            &[0xFF, 0xFF, 0x01, 0x02, 0x01, 0xFB],
        );
    }

    #[test]
    fn manual_read_present_temperature() {
        check_fixture(
            InstructionRepr {
                id: id(1),
                instruction: Instruction::Read {
                    address: 0x2B,
                    count: 1,
                },
            },
            &[0xFF, 0xFF, 0x01, 0x04, 0x02, 0x2B, 0x01, 0xCC],
        );
    }

    #[test]
    fn manual_checksum_example_write() {
        check_fixture(
            InstructionRepr {
                id: id(1),
                instruction: Instruction::Write {
                    address: 0x0C,
                    data: &[0x64, 0xAA],
                },
            },
            &[0xFF, 0xFF, 0x01, 0x05, 0x03, 0x0C, 0x64, 0xAA, 0xDC],
        );
    }

    #[test]
    fn manual_write_broadcast_id() {
        check_fixture(
            InstructionRepr {
                id: Id::BROADCAST,
                instruction: Instruction::Write {
                    address: 0x03,
                    data: &[0x01],
                },
            },
            &[0xFF, 0xFF, 0xFE, 0x04, 0x03, 0x03, 0x01, 0xF6],
        );
    }

    #[test]
    fn manual_reg_write_goal_500() {
        check_fixture(
            InstructionRepr {
                id: id(1),
                instruction: Instruction::RegWrite {
                    address: 0x1E,
                    data: &[0xF4, 0x01],
                },
            },
            &[0xFF, 0xFF, 0x01, 0x05, 0x04, 0x1E, 0xF4, 0x01, 0xE2],
        );
    }

    #[test]
    fn manual_action() {
        check_fixture(
            InstructionRepr {
                id: Id::BROADCAST,
                instruction: Instruction::Action,
            },
            &[0xFF, 0xFF, 0xFE, 0x02, 0x05, 0xFA],
        );
    }

    #[test]
    fn manual_factory_reset() {
        check_fixture(
            InstructionRepr {
                id: id(0),
                instruction: Instruction::Reset,
            },
            &[0xFF, 0xFF, 0x00, 0x02, 0x06, 0xF7],
        );
    }

    const MANUAL_SYNC_WRITE: [u8; 18] = [
        0xFF, 0xFF, 0xFE, 0x0E, 0x83, 0x1E, 0x04, 0x00, 0x10, 0x00, 0x50, 0x01, 0x01, 0x20, 0x02,
        0x60, 0x03, 0x67,
    ];

    #[test]
    fn manual_sync_write() {
        let blocks = [0x00, 0x10, 0x00, 0x50, 0x01, 0x01, 0x20, 0x02, 0x60, 0x03];
        let sync = SyncWrite::new(0x1E, 4, &blocks).unwrap();
        check_fixture(
            InstructionRepr {
                id: Id::BROADCAST,
                instruction: Instruction::SyncWrite(sync),
            },
            &MANUAL_SYNC_WRITE,
        );
        let entries: heapless::Vec<(u8, &[u8]), 4> = sync.entries().collect();
        assert_eq!(&entries[..], &[(0, &blocks[1..5]), (1, &blocks[6..10])]);

        let mut buf = [0u8; 32];
        let n = emit_sync_write(
            &mut buf,
            0x1E,
            4,
            [
                (id(0), &[0x10, 0x00, 0x50, 0x01][..]),
                (id(1), &[0x20, 0x02, 0x60, 0x03][..]),
            ],
        )
        .unwrap();
        assert_eq!(&buf[..n], &MANUAL_SYNC_WRITE);
    }

    #[test]
    fn manual_bulk_read() {
        let entries = [0x02, 0x01, 0x1E, 0x02, 0x02, 0x24];
        let bulk = BulkRead::new(&entries).unwrap();
        let repr = InstructionRepr {
            id: Id::BROADCAST,
            instruction: Instruction::BulkRead(bulk),
        };
        check_fixture(
            repr,
            &[
                0xFF, 0xFF, 0xFE, 0x09, 0x92, 0x00, 0x02, 0x01, 0x1E, 0x02, 0x02, 0x24, 0x1D,
            ],
        );
        assert!(!repr.instruction.supported_by_ax12a());
        let e: heapless::Vec<_, 2> = bulk.entries().collect();
        assert_eq!(&e[..], &[(2, 1, 0x1E), (2, 2, 0x24)]);
    }

    /// The reference's SYNC_WRITE size: 8 + 3N bytes for goal positions; 65 for 19 servos.
    #[test]
    fn sync_write_size_for_19_servos() {
        let mut buf = [0u8; 100];
        let data = [0x00u8, 0x02];
        let n = emit_sync_write(&mut buf, 30, 2, (1..=19).map(|i| (id(i), &data[..]))).unwrap();
        assert_eq!(n, 8 + 3 * 19);
        assert_eq!(n, 65);
        assert_eq!(buf[3], 3 * 19 + 4);
    }

    #[test]
    fn refusals() {
        let mut buf = [0u8; 300];
        let w = InstructionRepr {
            id: id(1),
            instruction: Instruction::Write {
                address: 3,
                data: &[],
            },
        };
        assert_eq!(w.emit(&mut buf), Err(EmitError::Malformed));
        let sync = SyncWrite::new(30, 2, &[1, 0, 0]).unwrap();
        let s = InstructionRepr {
            id: id(1),
            instruction: Instruction::SyncWrite(sync),
        };
        assert_eq!(s.emit(&mut buf), Err(EmitError::NotBroadcast));
        assert_eq!(SyncWrite::new(30, 2, &[1, 0]), Err(EmitError::Malformed));
        assert_eq!(SyncWrite::new(30, 0, &[]), Err(EmitError::Malformed));
        let big = [0u8; 254];
        let u = InstructionRepr {
            id: id(1),
            instruction: Instruction::Unknown {
                code: 0x55,
                params: &big,
            },
        };
        assert_eq!(u.emit(&mut buf), Err(EmitError::TooLong));
        let p = InstructionRepr {
            id: id(1),
            instruction: Instruction::Ping,
        };
        assert_eq!(p.emit(&mut buf[..5]), Err(EmitError::BufferTooSmall));
        // 84 two-byte blocks need 254 parameter bytes: one too many.
        let data = [0u8; 2];
        assert_eq!(
            emit_sync_write(&mut buf, 30, 2, (0..84).map(|i| (id(i), &data[..]))),
            Err(EmitError::TooLong)
        );
        assert!(emit_sync_write(&mut buf, 30, 2, (0..83).map(|i| (id(i), &data[..]))).is_ok());
    }

    #[test]
    fn unknown_codes_are_kept() {
        let wire = [
            0xFF,
            0xFF,
            0x01,
            0x03,
            0x08,
            0x01,
            packet::checksum(&[1, 3, 8, 1]),
        ];
        let packet = Packet::new_checked(&wire[..]).unwrap();
        let repr = InstructionRepr::parse(&packet).unwrap();
        assert_eq!(
            repr.instruction,
            Instruction::Unknown {
                code: 0x08,
                params: &[1]
            }
        );
        assert!(!repr.instruction.supported_by_ax12a());
    }

    #[test]
    fn malformed_known_codes_are_refused() {
        let wire = [
            0xFF,
            0xFF,
            0x01,
            0x03,
            0x02,
            0x2B,
            packet::checksum(&[1, 3, 2, 0x2B]),
        ];
        let packet = Packet::new_checked(&wire[..]).unwrap();
        assert_eq!(
            InstructionRepr::parse(&packet),
            Err(ParseError::Malformed { code: 2 })
        );
    }
}
