//! Without the `mpi` feature, `--backend mpi` is refused with a message that says how to
//! get it.
#![cfg(not(feature = "mpi"))]

use std::process::Command;

#[test]
fn backend_mpi_without_the_feature_is_a_usage_error() {
    let tmp = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_evolve"))
        .args(["--backend", "mpi", "--quiet", "--runs-dir"])
        .arg(tmp.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--features mpi"), "{err}");
    // Nothing was started.
    assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 0);
}
