//! A streaming frame decoder that takes bytes in any chunking and resynchronises
//! on the `FF FF` header after noise.
//!
//! Servos do the same: "The servo waits for a new `FF FF` header if the gap
//! between bytes is over 100 ms" (reference §1). The decoder has no clock, so
//! the caller calls [`Decoder::reset`] when it starts a new transaction instead.
//!
//! When a frame turns out bad (checksum or LENGTH), every byte after its first
//! `FF` is scanned again, so a good packet hidden behind a false header (noise
//! that looked like `FF FF id len`) is still found.

use core::fmt;

use crate::packet::{MAX_PACKET_LEN, MIN_LENGTH, Packet, checksum, field};

/// A frame the decoder had to throw away.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum DecodeError {
    /// LENGTH below 2.
    Length {
        /// The ID byte of the bad frame.
        id: u8,
        /// The LENGTH byte.
        length: u8,
    },
    /// The checksum byte does not match the contents.
    Checksum {
        /// The ID byte of the bad frame (servos answer a bad instruction
        /// checksum with the Checksum error bit, so it matters who it was for).
        id: u8,
        /// The checksum the contents call for.
        expected: u8,
        /// The checksum byte that arrived.
        found: u8,
    },
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DecodeError::Length { id, length } => {
                write!(f, "frame for ID {id} has LENGTH {length}, below 2")
            }
            DecodeError::Checksum {
                id,
                expected,
                found,
            } => {
                write!(
                    f,
                    "frame for ID {id} has checksum {found:#04x}, expected {expected:#04x}"
                )
            }
        }
    }
}

impl core::error::Error for DecodeError {}

/// What one [`Decoder::feed`] call produced.
pub type Event<'a> = Option<Result<Packet<&'a [u8]>, DecodeError>>;

/// Streaming Protocol 1.0 frame decoder with fixed buffers (about 520 bytes).
///
/// ```
/// use servo_bus::Decoder;
///
/// let mut decoder = Decoder::new();
/// let mut input: &[u8] = &[0x13, 0xFF, 0xFF, 0x01, 0x02, 0x00, 0xFC];
/// let mut ids = [0u8; 4];
/// let mut found = 0;
/// while !input.is_empty() {
///     let (used, event) = decoder.feed(input);
///     input = &input[used..];
///     if let Some(Ok(packet)) = event {
///         ids[found] = packet.id();
///         found += 1;
///     }
/// }
/// assert_eq!(&ids[..found], &[1]);
/// ```
#[derive(Clone, Debug)]
pub struct Decoder {
    /// The frame being collected; always starts with the header once `len >= 2`.
    frame: [u8; MAX_PACKET_LEN],
    len: usize,
    /// Set when `frame` holds a packet handed out by the last call.
    complete: bool,
    /// Bytes of a rejected frame that must be scanned again, `replay[pos..end]`.
    replay: [u8; MAX_PACKET_LEN],
    pos: usize,
    end: usize,
}

impl Default for Decoder {
    fn default() -> Decoder {
        Decoder::new()
    }
}

enum Step {
    More,
    Done,
    Bad(DecodeError),
}

impl Decoder {
    /// A decoder waiting for a header.
    pub const fn new() -> Decoder {
        Decoder {
            frame: [0; MAX_PACKET_LEN],
            len: 0,
            complete: false,
            replay: [0; MAX_PACKET_LEN],
            pos: 0,
            end: 0,
        }
    }

    /// Forgets any partial frame and pending bytes.
    pub fn reset(&mut self) {
        self.len = 0;
        self.complete = false;
        self.pos = 0;
        self.end = 0;
    }

    /// Whether the decoder holds no partial frame and no bytes to rescan.
    pub fn is_idle(&self) -> bool {
        (self.len == 0 || self.complete) && self.pos == self.end
    }

    /// Consumes a prefix of `input` and returns how many bytes it took, with a
    /// packet or an error if one was completed.
    ///
    /// When the event is `None`, all of `input` was consumed. Otherwise call
    /// again with the rest (even an empty rest: bytes saved for rescanning may
    /// still hold packets) until the event is `None`.
    pub fn feed<'a>(&'a mut self, input: &[u8]) -> (usize, Event<'a>) {
        if self.complete {
            self.complete = false;
            self.len = 0;
        }
        // Bytes of an earlier bad frame come first: they arrived first.
        while self.pos < self.end {
            let byte = self.replay[self.pos];
            self.pos += 1;
            match self.step(byte) {
                Step::More => {}
                Step::Done => return (0, Some(Ok(self.finish()))),
                Step::Bad(e) => return (0, Some(Err(e))),
            }
        }
        for (i, &byte) in input.iter().enumerate() {
            match self.step(byte) {
                Step::More => {}
                Step::Done => return (i + 1, Some(Ok(self.finish()))),
                Step::Bad(e) => return (i + 1, Some(Err(e))),
            }
        }
        (input.len(), None)
    }

    fn finish(&mut self) -> Packet<&[u8]> {
        self.complete = true;
        Packet::new_unchecked(&self.frame[..self.len])
    }

    fn step(&mut self, byte: u8) -> Step {
        match self.len {
            0 | 1 => {
                if byte == 0xFF {
                    self.frame[self.len] = byte;
                    self.len += 1;
                } else {
                    self.len = 0;
                }
                Step::More
            }
            // `FF FF FF`: ID 255 does not exist, so read it as a longer header.
            field::ID if byte == 0xFF => Step::More,
            field::ID => {
                self.frame[field::ID] = byte;
                self.len += 1;
                Step::More
            }
            field::LENGTH => {
                self.frame[field::LENGTH] = byte;
                self.len += 1;
                if byte < MIN_LENGTH {
                    let error = DecodeError::Length {
                        id: self.frame[field::ID],
                        length: byte,
                    };
                    self.reject();
                    return Step::Bad(error);
                }
                Step::More
            }
            n => {
                self.frame[n] = byte;
                self.len += 1;
                let total = 4 + usize::from(self.frame[field::LENGTH]);
                if self.len < total {
                    return Step::More;
                }
                let expected = checksum(&self.frame[field::ID..total - 1]);
                if expected == byte {
                    Step::Done
                } else {
                    let error = DecodeError::Checksum {
                        id: self.frame[field::ID],
                        expected,
                        found: byte,
                    };
                    self.reject();
                    Step::Bad(error)
                }
            }
        }
    }

    /// Drops the first header byte of the current frame and queues the rest to
    /// be scanned again, ahead of the bytes still waiting in `replay`.
    fn reject(&mut self) {
        let keep = self.len - 1;
        // The frame was built from bytes already consumed, from input or from
        // `replay[..pos]`; when replaying, `len <= pos` so the bytes fit in front.
        if self.pos == self.end {
            self.replay[..keep].copy_from_slice(&self.frame[1..self.len]);
            self.pos = 0;
            self.end = keep;
        } else {
            let start = self.pos - keep;
            self.replay[start..self.pos].copy_from_slice(&self.frame[1..self.len]);
            self.pos = start;
        }
        self.len = 0;
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use std::vec::Vec;

    use super::*;

    /// Feeds `stream` in chunks of `chunk` bytes and collects every event as
    /// `Ok(frame bytes)` or `Err(error)`.
    pub(crate) fn decode_all(stream: &[u8], chunk: usize) -> Vec<Result<Vec<u8>, DecodeError>> {
        let mut d = Decoder::new();
        let mut out = Vec::new();
        for piece in stream.chunks(chunk.max(1)) {
            let mut rest = piece;
            loop {
                let (used, event) = d.feed(rest);
                rest = &rest[used..];
                match event {
                    None => break,
                    Some(Ok(p)) => out.push(Ok(p.as_bytes().to_vec())),
                    Some(Err(e)) => out.push(Err(e)),
                }
            }
        }
        out
    }

    const PING: [u8; 6] = [0xFF, 0xFF, 0x01, 0x02, 0x01, 0xFB];
    const STATUS: [u8; 7] = [0xFF, 0xFF, 0x01, 0x03, 0x00, 0x20, 0xDB];

    #[test]
    fn byte_by_byte_and_whole() {
        let mut stream = Vec::new();
        stream.extend_from_slice(&PING);
        stream.extend_from_slice(&STATUS);
        for chunk in [1, 2, 3, 5, 100] {
            let got = decode_all(&stream, chunk);
            assert_eq!(
                got,
                [Ok(PING.to_vec()), Ok(STATUS.to_vec())],
                "chunk {chunk}"
            );
        }
    }

    #[test]
    fn skips_garbage_and_extra_ff() {
        let mut stream = std::vec![0x00, 0x13, 0xFF, 0x42, 0xFF, 0xFF, 0xFF];
        stream.extend_from_slice(&PING[2..]);
        assert_eq!(decode_all(&stream, 1), [Ok(PING.to_vec())]);
    }

    #[test]
    fn bad_checksum_is_reported_then_next_packet_found() {
        let mut bad = STATUS;
        bad[6] ^= 0x01;
        let mut stream = bad.to_vec();
        stream.extend_from_slice(&PING);
        let got = decode_all(&stream, 4);
        assert_eq!(
            got[0],
            Err(DecodeError::Checksum {
                id: 1,
                expected: 0xDB,
                found: 0xDA
            })
        );
        assert_eq!(got.last().unwrap(), &Ok(PING.to_vec()));
    }

    #[test]
    fn length_below_two_is_reported() {
        let mut stream = std::vec![0xFF, 0xFF, 0x05, 0x01];
        stream.extend_from_slice(&PING);
        let got = decode_all(&stream, 1);
        assert_eq!(
            got,
            [
                Err(DecodeError::Length { id: 5, length: 1 }),
                Ok(PING.to_vec())
            ]
        );
    }

    /// Regression: a truncated frame whose LENGTH swallows the next, good packet
    /// must not lose it; the bytes after the false header are scanned again.
    #[test]
    fn truncated_frame_does_not_swallow_next_packet() {
        let mut stream = std::vec![0xFF, 0xFF, 0x03, 0x0A, 0x00];
        stream.extend_from_slice(&PING);
        stream.extend_from_slice(&[0x00; 4]);
        stream.extend_from_slice(&STATUS);
        for chunk in [1, 3, 64] {
            let got = decode_all(&stream, chunk);
            let packets: Vec<_> = got.iter().filter_map(|e| e.clone().ok()).collect();
            assert_eq!(packets, [PING.to_vec(), STATUS.to_vec()], "chunk {chunk}");
            assert!(got[0].is_err());
        }
    }

    /// Nested false headers: a rescan that itself hits a bad frame while older
    /// bytes still wait to be rescanned.
    #[test]
    fn nested_rescans() {
        let mut stream = std::vec![0xFF, 0xFF, 0x03, 0x0F, 0xFF, 0xFF, 0x04, 0x03, 0x00];
        stream.extend_from_slice(&PING);
        stream.extend_from_slice(&[0x00; 16]);
        let got = decode_all(&stream, 2);
        let packets: Vec<_> = got.iter().filter_map(|e| e.clone().ok()).collect();
        assert_eq!(packets, [PING.to_vec()]);
    }

    #[test]
    fn longest_frame() {
        let params = [0x11u8; 253];
        let mut buf = [0u8; MAX_PACKET_LEN];
        let n = crate::packet::emit_frame(&mut buf, 3, 0x03, &params).unwrap();
        assert_eq!(n, MAX_PACKET_LEN);
        assert_eq!(decode_all(&buf, 7), [Ok(buf.to_vec())]);
    }

    #[test]
    fn reset_drops_partial_frame() {
        let mut d = Decoder::new();
        assert_eq!(d.feed(&PING[..4]).0, 4);
        assert!(!d.is_idle());
        d.reset();
        assert!(d.is_idle());
        let (_, e) = d.feed(&STATUS);
        assert_eq!(e.unwrap().unwrap().as_bytes(), &STATUS);
    }
}
