//! A genome's identity in reports: the SHA-256 of its binary file.
//!
//! The binary file ([`GenomeFile::emit`], the 156 bytes of `best.bin`) is the genome's
//! canonical form: it has one encoding per genome, while a JSON file can be laid out in
//! many ways. So a JSON file and the binary file of one genome have the same hash, and a
//! report (`validation.json`) that carries it can be checked against either.

use sha2::{Digest, Sha256};

use crate::{Genome, GenomeFile};

impl Genome {
    /// The SHA-256 of the genome's binary file ([`GenomeFile::emit`]).
    pub fn sha256(&self) -> [u8; 32] {
        Sha256::digest(GenomeFile::emit(self)).into()
    }

    /// [`Genome::sha256`] as 64 lowercase hex digits, as reports carry it.
    pub fn sha256_hex(&self) -> String {
        use core::fmt::Write;
        let mut s = String::with_capacity(64);
        for b in self.sha256() {
            // Writing to a String cannot fail.
            let _ = write!(s, "{b:02x}");
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::BIOLOID_19;

    #[test]
    fn the_hash_is_that_of_the_binary_file_whatever_the_json_layout() {
        let genes = core::array::from_fn(|k| k as f32 * 0.013 - 0.2);
        let g = Genome::for_layout(genes, &BIOLOID_19).unwrap();
        let from_json = Genome::from_json(&g.to_json()).unwrap();
        let from_bin = GenomeFile::parse(&GenomeFile::emit(&g)).unwrap();
        assert_eq!(from_json.sha256(), g.sha256());
        assert_eq!(from_bin.sha256(), g.sha256());
        let compact = g.to_json().replace(['\n', ' '], "");
        assert_eq!(
            Genome::from_json(&compact).unwrap().sha256_hex(),
            g.sha256_hex()
        );
    }

    #[test]
    fn one_gene_changes_the_hash() {
        let g = Genome::standing();
        let mut genes = *g.genes();
        genes[20] = 0.5;
        let h = Genome::for_layout(genes, &BIOLOID_19).unwrap();
        assert_ne!(h.sha256(), g.sha256());
        assert_eq!(g.sha256_hex().len(), 64);
        assert!(
            g.sha256_hex()
                .bytes()
                .all(|c| c.is_ascii_hexdigit() && !c.is_ascii_uppercase())
        );
    }
}
