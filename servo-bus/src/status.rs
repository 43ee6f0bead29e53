//! Status packets: the servo's reply, and its error byte.

use core::fmt;

use crate::packet::{self, FrameError, Id, Packet};

/// The error byte of a status packet, as a set of flags.
///
/// Bits from the e-manual, Protocol 1.0, Status Packet, Error table. Bit 7 is
/// "always 0"; a servo (or noise with a good checksum) that sets it is kept
/// visible as [`StatusError::RESERVED`] rather than dropped.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct StatusError(u8);

impl StatusError {
    /// Bit 0, "applied voltage is out of the range of operating voltage set in the Control table".
    pub const INPUT_VOLTAGE: StatusError = StatusError(0x01);
    /// Bit 1, "Goal Position is written out of the range from CW Angle Limit to CCW Angle Limit".
    pub const ANGLE_LIMIT: StatusError = StatusError(0x02);
    /// Bit 2, "internal temperature … is out of the range of operating temperature".
    pub const OVERHEATING: StatusError = StatusError(0x04);
    /// Bit 3, "an instruction is out of the range for use".
    pub const RANGE: StatusError = StatusError(0x08);
    /// Bit 4, "the Checksum of the transmitted Instruction Packet is incorrect".
    pub const CHECKSUM: StatusError = StatusError(0x10);
    /// Bit 5, "the current load cannot be controlled by the set Torque".
    pub const OVERLOAD: StatusError = StatusError(0x20);
    /// Bit 6, "an undefined instruction or … the action instruction without the reg_write instruction".
    pub const INSTRUCTION: StatusError = StatusError(0x40);
    /// Bit 7, documented as always 0.
    pub const RESERVED: StatusError = StatusError(0x80);

    /// Every flag with its name, lowest bit first.
    pub const ALL: [(StatusError, &'static str); 8] = [
        (Self::INPUT_VOLTAGE, "input voltage"),
        (Self::ANGLE_LIMIT, "angle limit"),
        (Self::OVERHEATING, "overheating"),
        (Self::RANGE, "range"),
        (Self::CHECKSUM, "checksum"),
        (Self::OVERLOAD, "overload"),
        (Self::INSTRUCTION, "instruction"),
        (Self::RESERVED, "reserved bit 7"),
    ];

    /// No error.
    pub const fn empty() -> StatusError {
        StatusError(0)
    }

    /// The flags of an error byte; every bit is kept.
    pub const fn from_bits(bits: u8) -> StatusError {
        StatusError(bits)
    }

    /// The error byte.
    pub const fn bits(self) -> u8 {
        self.0
    }

    /// Whether no flag is set.
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// Whether every flag of `other` is set in `self`.
    pub const fn contains(self, other: StatusError) -> bool {
        self.0 & other.0 == other.0
    }

    /// The union of two sets of flags.
    pub const fn union(self, other: StatusError) -> StatusError {
        StatusError(self.0 | other.0)
    }

    /// The names of the flags that are set, lowest bit first.
    pub fn names(self) -> impl Iterator<Item = &'static str> {
        Self::ALL
            .into_iter()
            .filter(move |(flag, _)| self.contains(*flag))
            .map(|(_, name)| name)
    }
}

impl core::ops::BitOr for StatusError {
    type Output = StatusError;
    fn bitor(self, rhs: StatusError) -> StatusError {
        self.union(rhs)
    }
}

impl core::ops::BitOrAssign for StatusError {
    fn bitor_assign(&mut self, rhs: StatusError) {
        *self = self.union(rhs);
    }
}

impl fmt::Debug for StatusError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "StatusError({:#04x}: {})", self.0, self)
    }
}

impl fmt::Display for StatusError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_empty() {
            return f.write_str("no error");
        }
        for (i, name) in self.names().enumerate() {
            if i > 0 {
                f.write_str(", ")?;
            }
            f.write_str(name)?;
        }
        Ok(())
    }
}

/// The meaning of a status packet.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub struct StatusRepr<'a> {
    /// The replying servo.
    pub id: Id,
    /// Its error flags.
    pub error: StatusError,
    /// The data, for a READ; empty otherwise.
    pub params: &'a [u8],
}

impl<'a> StatusRepr<'a> {
    /// Reads a status packet from a checked frame.
    pub fn parse<T: AsRef<[u8]> + ?Sized>(
        packet: &Packet<&'a T>,
    ) -> Result<StatusRepr<'a>, FrameError> {
        packet.check_len()?;
        packet.check_checksum()?;
        let id = Id::new(packet.id()).map_err(|_| FrameError::Id)?;
        Ok(StatusRepr {
            id,
            error: StatusError::from_bits(packet.code()),
            params: packet.params(),
        })
    }

    /// Bytes [`emit`](Self::emit) writes.
    pub fn buffer_len(&self) -> usize {
        packet::OVERHEAD + self.params.len()
    }

    /// Writes the packet into `buffer` and returns its length, or `None` when
    /// `buffer` is too short or there are more than 253 parameters.
    pub fn emit(&self, buffer: &mut [u8]) -> Option<usize> {
        packet::emit_frame(buffer, self.id.raw(), self.error.bits(), self.params)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(bytes: &[u8]) -> Result<StatusRepr<'_>, FrameError> {
        StatusRepr::parse(&Packet::new_unchecked(bytes))
    }

    /// e-manual, Protocol 1.0, Ping: "ID 1 Status Packet".
    #[test]
    fn manual_ping_status() {
        let s = parse(&[0xFF, 0xFF, 0x01, 0x02, 0x00, 0xFC]).unwrap();
        assert_eq!(s.id, Id::new(1).unwrap());
        assert!(s.error.is_empty());
        assert!(s.params.is_empty());
    }

    /// e-manual, Protocol 1.0, Read: present temperature 32 °C.
    #[test]
    fn manual_read_status() {
        let s = parse(&[0xFF, 0xFF, 0x01, 0x03, 0x00, 0x20, 0xDB]).unwrap();
        assert_eq!(s.params, &[0x20]);
    }

    /// e-manual, Protocol 1.0, Error: "0xFF 0xFF 0x01 0x02 0x24 0xD8 … Overload and Overheating".
    #[test]
    fn manual_error_example() {
        let s = parse(&[0xFF, 0xFF, 0x01, 0x02, 0x24, 0xD8]).unwrap();
        assert_eq!(s.error, StatusError::OVERLOAD | StatusError::OVERHEATING);
        assert_eq!(
            s.error.names().collect::<heapless::Vec<_, 8>>(),
            ["overheating", "overload"]
        );
    }

    /// Every error bit on its own parses to exactly that flag and round-trips.
    #[test]
    fn each_error_bit() {
        for (bit, (flag, _name)) in StatusError::ALL.iter().enumerate() {
            let code = 1u8 << bit;
            let repr = StatusRepr {
                id: Id::new(7).unwrap(),
                error: StatusError::from_bits(code),
                params: &[],
            };
            let mut buf = [0u8; 8];
            let n = repr.emit(&mut buf).unwrap();
            assert_eq!(n, 6);
            assert_eq!(buf[4], code);
            assert_eq!(buf[5], packet::checksum(&[7, 2, code]));
            let back = parse(&buf[..n]).unwrap();
            assert_eq!(back.error, *flag);
            for (other, _) in StatusError::ALL {
                assert_eq!(back.error.contains(other), other == *flag);
            }
        }
    }

    #[test]
    fn display_lists_flags() {
        extern crate std;
        use std::string::ToString;
        assert_eq!(
            (StatusError::RANGE | StatusError::INSTRUCTION).to_string(),
            "range, instruction"
        );
        assert_eq!(StatusError::empty().to_string(), "no error");
    }
}
