//! Fuzz `controller::GenomeFile::parse`, the parser of the binary genome files that the
//! firmware reads from flash and the host tools from disk.
//!
//! Checks: no panic; a file that parses is canonical, so emitting the genome again gives
//! the same bytes (the reserved byte 7, which the parser ignores, aside) and parses to the
//! same genome. Random bytes almost never carry a matching CRC-32, so every input of 152
//! bytes or more is also tried with its first 152 bytes and the CRC made right, which
//! reaches the checks behind the CRC (backend code, genes, net rate).
#![no_main]

use controller::GenomeFile;
use libfuzzer_sys::fuzz_target;

/// The file's CRC: CRC-32/ISO-HDLC (zlib's) over bytes 0..152, as `GenomeFile` documents.
const CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);
/// Where the CRC starts.
const CRC_AT: usize = GenomeFile::LEN - 4;
/// The reserved byte, which the parser does not read.
const RESERVED: usize = 7;

fn check(bytes: &[u8]) {
    let Ok(genome) = GenomeFile::parse(bytes) else {
        return;
    };
    let again = GenomeFile::emit(&genome);
    assert_eq!(again[..RESERVED], bytes[..RESERVED]);
    assert_eq!(again[RESERVED + 1..CRC_AT], bytes[RESERVED + 1..CRC_AT]);
    assert_eq!(GenomeFile::parse(&again), Ok(genome));
}

fuzz_target!(|data: &[u8]| {
    check(data);
    if data.len() >= CRC_AT {
        let mut fixed = [0u8; GenomeFile::LEN];
        fixed[..CRC_AT].copy_from_slice(&data[..CRC_AT]);
        let crc = CRC32.checksum(&fixed[..CRC_AT]);
        fixed[CRC_AT..].copy_from_slice(&crc.to_le_bytes());
        check(&fixed);
    }
});
