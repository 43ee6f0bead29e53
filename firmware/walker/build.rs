//! Puts the genome to embed in OUT_DIR (the golden genome, or the file named by the
//! `WALKER_GENOME` environment variable, binary or JSON; with one byte flipped under the
//! `corrupt-genome` feature) and, for the lm3s6965 board only, memory.x
//! where the linker finds it (another board brings its own).
use std::{env, fs, path::PathBuf};

const GENOME: &str = "../../controller/tests/golden/genome.bin";

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    let path = env::var("WALKER_GENOME").unwrap_or_else(|_| GENOME.into());
    let mut genome = fs::read(&path).unwrap_or_else(|e| panic!("read genome {path}: {e}"));
    if genome.first() == Some(&b'{') {
        let json = String::from_utf8(genome).expect("a JSON genome is UTF-8");
        let g =
            controller::Genome::from_json(&json).unwrap_or_else(|e| panic!("genome {path}: {e}"));
        genome = controller::GenomeFile::emit(&g).to_vec();
    }
    if env::var_os("CARGO_FEATURE_CORRUPT_GENOME").is_some() {
        // A gene byte in the middle: only the file's checksum can notice.
        let mid = genome.len() / 2;
        genome[mid] ^= 0x01;
    }
    fs::write(out.join("genome.bin"), genome).expect("write genome.bin");
    if env::var_os("CARGO_FEATURE_BOARD_LM3S6965").is_some() {
        fs::copy("memory.x", out.join("memory.x")).expect("copy memory.x");
        println!("cargo:rustc-link-search={}", out.display());
    }
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed={path}");
    println!("cargo:rerun-if-env-changed=WALKER_GENOME");
}
