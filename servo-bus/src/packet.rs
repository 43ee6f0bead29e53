//! The Protocol 1.0 frame, shared by instruction and status packets.
//!
//! ```text
//! +------+------+----+--------+-------------+---------+-----+---------+----------+
//! | 0xFF | 0xFF | ID | LENGTH | INST or ERR | PARAM 1 | ... | PARAM N | CHECKSUM |
//! +------+------+----+--------+-------------+---------+-----+---------+----------+
//! ```
//!
//! "Length = number of Parameters + 2" and "Checksum = ~(ID + Length +
//! Instruction + Parameter1 + ... Parameter N)", "use only lower bytes"
//! (e-manual, Protocol 1.0, Instruction Packet). The status packet has the
//! same layout with the error byte in place of the instruction.

use core::fmt;

/// Byte offsets of the frame fields.
pub mod field {
    /// The two `0xFF` header bytes.
    pub const HEADER: core::ops::Range<usize> = 0..2;
    /// Packet ID.
    pub const ID: usize = 2;
    /// LENGTH = number of parameters + 2.
    pub const LENGTH: usize = 3;
    /// Instruction (instruction packet) or error byte (status packet).
    pub const CODE: usize = 4;
    /// First parameter byte.
    pub const PARAMS: usize = 5;
}

/// The header that starts every packet.
pub const HEADER: [u8; 2] = [0xFF, 0xFF];
/// Bytes in a packet that are not parameters: header, ID, LENGTH, code, checksum.
pub const OVERHEAD: usize = 6;
/// The smallest legal LENGTH: a packet with no parameters.
pub const MIN_LENGTH: u8 = 2;
/// Most parameters one packet can carry (LENGTH is one byte).
pub const MAX_PARAMS: usize = u8::MAX as usize - 2;
/// The longest packet on the wire: LENGTH 255, so 4 + 255 bytes.
pub const MAX_PACKET_LEN: usize = 4 + u8::MAX as usize;

/// A servo ID: 0–253, or 254 for broadcast.
///
/// "Range : 0 ~ 253 (0x00 ~ 0xFD) … Broadcast ID : 254 (0xFE)" (e-manual,
/// Protocol 1.0, Packet ID). 255 never names a device (it would be read as a
/// header byte), so it cannot be represented.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Debug)]
pub struct Id(u8);

impl Id {
    /// The broadcast ID, 254: every servo executes the instruction and none answers.
    pub const BROADCAST: Id = Id(0xFE);
    /// The largest ID a single servo can have.
    pub const MAX_SERVO: u8 = 0xFD;

    /// Makes an ID from its wire byte, refusing 255.
    pub const fn new(raw: u8) -> Result<Id, InvalidId> {
        if raw <= 0xFE {
            Ok(Id(raw))
        } else {
            Err(InvalidId(raw))
        }
    }

    /// Makes the ID of a single servo (0–253), refusing broadcast and 255.
    pub const fn servo(raw: u8) -> Result<Id, InvalidId> {
        if raw <= Self::MAX_SERVO {
            Ok(Id(raw))
        } else {
            Err(InvalidId(raw))
        }
    }

    /// The wire byte.
    pub const fn raw(self) -> u8 {
        self.0
    }

    /// Whether this is the broadcast ID.
    pub const fn is_broadcast(self) -> bool {
        self.0 == Self::BROADCAST.0
    }
}

impl fmt::Display for Id {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_broadcast() {
            f.write_str("broadcast")
        } else {
            write!(f, "{}", self.0)
        }
    }
}

/// A byte that is not a valid [`Id`] for the use it was given.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub struct InvalidId(pub u8);

impl fmt::Display for InvalidId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} is not a servo ID (0-253, 254 = broadcast)", self.0)
    }
}

impl core::error::Error for InvalidId {}

/// The Protocol 1.0 checksum of the bytes from ID up to the last parameter.
pub fn checksum(body: &[u8]) -> u8 {
    !body.iter().fold(0u8, |sum, &b| sum.wrapping_add(b))
}

/// Why a buffer is not a well-formed frame.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum FrameError {
    /// The buffer is shorter than the frame says it is.
    Truncated,
    /// The buffer does not start with `FF FF`.
    Header,
    /// LENGTH is below 2, the size of an empty frame.
    Length(u8),
    /// The ID byte is 255.
    Id,
    /// The checksum byte does not match the contents.
    Checksum {
        /// The checksum the contents call for.
        expected: u8,
        /// The checksum byte that arrived.
        found: u8,
    },
}

impl fmt::Display for FrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FrameError::Truncated => f.write_str("packet truncated"),
            FrameError::Header => f.write_str("packet does not start with FF FF"),
            FrameError::Length(l) => write!(f, "packet LENGTH {l} is below 2"),
            FrameError::Id => f.write_str("packet ID 255 is invalid"),
            FrameError::Checksum { expected, found } => {
                write!(f, "checksum {found:#04x}, expected {expected:#04x}")
            }
        }
    }
}

impl core::error::Error for FrameError {}

/// A zero-copy view of one frame in a byte buffer.
///
/// After [`Packet::new_checked`] succeeds no accessor panics.
///
/// # Panics
///
/// On a view made with [`Packet::new_unchecked`], accessors and setters panic
/// when the buffer is shorter than the frame its LENGTH byte announces.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub struct Packet<T: AsRef<[u8]>> {
    buffer: T,
}

impl<T: AsRef<[u8]>> Packet<T> {
    /// Wraps a buffer without checking it; accessors may panic on a short buffer.
    pub const fn new_unchecked(buffer: T) -> Packet<T> {
        Packet { buffer }
    }

    /// Wraps a buffer after [`check_len`](Self::check_len) and the header, ID and
    /// checksum checks. Bytes past the frame's end are allowed and ignored.
    pub fn new_checked(buffer: T) -> Result<Packet<T>, FrameError> {
        let packet = Packet::new_unchecked(buffer);
        packet.check_len()?;
        let data = packet.buffer.as_ref();
        if data[field::HEADER] != HEADER {
            return Err(FrameError::Header);
        }
        if data[field::ID] == 0xFF {
            return Err(FrameError::Id);
        }
        packet.check_checksum()?;
        Ok(packet)
    }

    /// Checks that the buffer holds the whole frame that LENGTH announces.
    pub fn check_len(&self) -> Result<(), FrameError> {
        let data = self.buffer.as_ref();
        if data.len() < field::PARAMS {
            return Err(FrameError::Truncated);
        }
        let length = data[field::LENGTH];
        if length < MIN_LENGTH {
            return Err(FrameError::Length(length));
        }
        if data.len() < 4 + usize::from(length) {
            return Err(FrameError::Truncated);
        }
        Ok(())
    }

    /// Checks the checksum byte against the contents.
    pub fn check_checksum(&self) -> Result<(), FrameError> {
        let expected = self.compute_checksum();
        let found = self.checksum();
        if expected == found {
            Ok(())
        } else {
            Err(FrameError::Checksum { expected, found })
        }
    }

    /// Gives the buffer back.
    pub fn into_inner(self) -> T {
        self.buffer
    }

    /// The frame's bytes, from the header to the checksum.
    pub fn as_bytes(&self) -> &[u8] {
        &self.buffer.as_ref()[..self.total_len()]
    }

    /// The ID byte.
    pub fn id(&self) -> u8 {
        self.buffer.as_ref()[field::ID]
    }

    /// The LENGTH byte: parameters + 2.
    pub fn length(&self) -> u8 {
        self.buffer.as_ref()[field::LENGTH]
    }

    /// The instruction byte of an instruction packet, or the error byte of a status packet.
    pub fn code(&self) -> u8 {
        self.buffer.as_ref()[field::CODE]
    }

    /// The checksum byte.
    pub fn checksum(&self) -> u8 {
        self.buffer.as_ref()[self.total_len() - 1]
    }

    /// The length of the whole frame on the wire: LENGTH + 4.
    pub fn total_len(&self) -> usize {
        4 + usize::from(self.length())
    }

    /// The checksum the ID, LENGTH, code and parameters call for.
    pub fn compute_checksum(&self) -> u8 {
        checksum(&self.buffer.as_ref()[field::ID..self.total_len() - 1])
    }
}

impl<'a, T: AsRef<[u8]> + ?Sized> Packet<&'a T> {
    /// The parameter bytes, borrowed from the underlying buffer.
    pub fn params(&self) -> &'a [u8] {
        let end = self.total_len() - 1;
        &self.buffer.as_ref()[field::PARAMS..end]
    }
}

impl<T: AsRef<[u8]> + AsMut<[u8]>> Packet<T> {
    /// Writes the `FF FF` header.
    pub fn set_header(&mut self) {
        self.buffer.as_mut()[field::HEADER].copy_from_slice(&HEADER);
    }

    /// Sets the ID byte.
    pub fn set_id(&mut self, id: u8) {
        self.buffer.as_mut()[field::ID] = id;
    }

    /// Sets the LENGTH byte.
    pub fn set_length(&mut self, length: u8) {
        self.buffer.as_mut()[field::LENGTH] = length;
    }

    /// Sets the instruction or error byte.
    pub fn set_code(&mut self, code: u8) {
        self.buffer.as_mut()[field::CODE] = code;
    }

    /// The parameter bytes, for writing. LENGTH must already be set.
    pub fn params_mut(&mut self) -> &mut [u8] {
        let end = self.total_len() - 1;
        &mut self.buffer.as_mut()[field::PARAMS..end]
    }

    /// Computes and stores the checksum. LENGTH must already be set.
    pub fn fill_checksum(&mut self) {
        let sum = self.compute_checksum();
        let at = self.total_len() - 1;
        self.buffer.as_mut()[at] = sum;
    }
}

/// Writes a whole frame (header, ID, LENGTH, code, parameters, checksum) into
/// `buffer` and returns its length, or `None` if it does not fit.
pub(crate) fn emit_frame(buffer: &mut [u8], id: u8, code: u8, params: &[u8]) -> Option<usize> {
    if params.len() > MAX_PARAMS {
        return None;
    }
    let total = OVERHEAD + params.len();
    let buffer = buffer.get_mut(..total)?;
    let mut packet = Packet::new_unchecked(buffer);
    packet.set_header();
    packet.set_id(id);
    // Fits: params.len() <= 253 was checked above.
    packet.set_length((params.len() + 2) as u8);
    packet.set_code(code);
    packet.params_mut().copy_from_slice(params);
    packet.fill_checksum();
    Some(total)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// e-manual, Protocol 1.0, Instruction Checksum: the worked example.
    const MANUAL_CHECKSUM_EXAMPLE: [u8; 9] = [0xFF, 0xFF, 0x01, 0x05, 0x03, 0x0C, 0x64, 0xAA, 0xDC];

    #[test]
    fn manual_checksum_example() {
        assert_eq!(checksum(&[0x01, 0x05, 0x03, 0x0C, 0x64, 0xAA]), 0xDC);
        let p = Packet::new_checked(&MANUAL_CHECKSUM_EXAMPLE[..]).unwrap();
        assert_eq!(p.id(), 1);
        assert_eq!(p.length(), 5);
        assert_eq!(p.code(), 3);
        assert_eq!(p.params(), &[0x0C, 0x64, 0xAA]);
        assert_eq!(p.checksum(), 0xDC);
        assert_eq!(p.total_len(), 9);
    }

    #[test]
    fn emit_reproduces_manual_example() {
        let mut buf = [0u8; 16];
        let n = emit_frame(&mut buf, 1, 3, &[0x0C, 0x64, 0xAA]).unwrap();
        assert_eq!(&buf[..n], &MANUAL_CHECKSUM_EXAMPLE);
    }

    #[test]
    fn checked_rejects_bad_frames() {
        let mut bad = MANUAL_CHECKSUM_EXAMPLE;
        bad[8] = 0xDD;
        assert_eq!(
            Packet::new_checked(&bad[..]),
            Err(FrameError::Checksum {
                expected: 0xDC,
                found: 0xDD
            })
        );
        assert_eq!(
            Packet::new_checked(&MANUAL_CHECKSUM_EXAMPLE[..8]),
            Err(FrameError::Truncated)
        );
        assert_eq!(
            Packet::new_checked(&[0xFF, 0xFF, 1, 1, 0, 0][..]),
            Err(FrameError::Length(1))
        );
        assert_eq!(
            Packet::new_checked(&[0xFF, 0xFE, 1, 2, 0, 0][..]),
            Err(FrameError::Header)
        );
        assert_eq!(
            Packet::new_checked(&[0xFF, 0xFF, 0xFF, 2, 0, 0][..]),
            Err(FrameError::Id)
        );
        assert_eq!(Packet::new_checked(&[][..]), Err(FrameError::Truncated));
    }

    #[test]
    fn ids() {
        assert!(Id::new(254).unwrap().is_broadcast());
        assert_eq!(Id::new(255), Err(InvalidId(255)));
        assert_eq!(Id::servo(254), Err(InvalidId(254)));
        assert_eq!(Id::servo(253).unwrap().raw(), 253);
    }
}
