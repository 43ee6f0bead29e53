// With the feature `mujoco`: an rpath to the directory of the MuJoCo library that
// `MUJOCO_DYNAMIC_LINK_DIR/libmujoco.so` points at (the PyPI wheel's, see `mujoco-env.sh`),
// so this package's binaries and tests find `libmujoco.so.<version>` without
// LD_LIBRARY_PATH. Without the feature it does nothing. evolve's build.rs includes this
// file (plain comments, not `//!`, so that it can).

fn main() {
    println!("cargo:rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    println!("cargo:rerun-if-env-changed=CARGO_FEATURE_MUJOCO");
    if std::env::var_os("CARGO_FEATURE_MUJOCO").is_none() {
        return;
    }
    let Some(dir) = std::env::var_os("MUJOCO_DYNAMIC_LINK_DIR") else {
        return;
    };
    let lib = std::path::Path::new(&dir).join("libmujoco.so");
    // The symlink's target directory holds the versioned file the loader asks for.
    if let Some(real_dir) = std::fs::canonicalize(&lib)
        .ok()
        .and_then(|p| p.parent().map(|d| d.to_path_buf()))
    {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{}", real_dir.display());
    }
}
