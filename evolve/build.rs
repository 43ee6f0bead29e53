//! With the feature `mujoco`: the rpath to the MuJoCo library, so that an `evolve` built
//! with `--features mujoco` starts without LD_LIBRARY_PATH. The logic is sim-harness's
//! (a library's build script cannot give link arguments to the binaries that use it).

include!("../sim-harness/build.rs");
